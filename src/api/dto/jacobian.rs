//! `POST /jacobian`.

use std::sync::Arc;

use serde::{Deserialize, Serialize};
use utoipa::ToSchema;

use super::input::JointValues;
use super::AngleUnit;

/// The frame of the Jacobian's rows.
#[derive(Debug, Clone, Copy, Deserialize, Serialize, ToSchema, Default, PartialEq, Eq)]
#[serde(rename_all = "lowercase")]
pub enum FrameDto {
    /// The chain's base frame (default).
    #[default]
    Base,
    /// The tip frame (same reference point, the tip's origin).
    Tip,
}

/// `POST /jacobian`.
#[derive(Debug, Deserialize, ToSchema)]
#[serde(deny_unknown_fields)]
#[schema(example = json!({"q": [0.5, 1.0, -0.8, 0.2, -0.4, 0.6]}))]
pub struct JacobianRequest {
    /// Robot id; default `cobot`.
    pub robot: Option<String>,
    /// Base link; default the root link.
    pub base: Option<String>,
    /// Tip link; default the robot's default tip.
    pub tip: Option<String>,
    /// The configuration, base to tip (in `angle_unit`; m for prismatic joints).
    pub q: JointValues,
    /// `base` (default) or `tip`.
    #[serde(default)]
    pub frame: FrameDto,
    /// `rad` (default) or `deg`, for `q`. The Jacobian itself is always per radian.
    #[serde(default)]
    #[schema(value_type = Option<AngleUnit>)]
    pub angle_unit: AngleUnit,
}

/// `POST /jacobian` answer.
#[derive(Debug, Serialize, ToSchema)]
pub struct JacobianResponse {
    pub robot: String,
    #[schema(value_type = String)]
    pub base: Arc<str>,
    #[schema(value_type = String)]
    pub tip: Arc<str>,
    /// Names of the joints of `q` (the Jacobian's columns), base to tip.
    #[schema(value_type = Vec<String>)]
    pub joints: Arc<[Arc<str>]>,
    pub frame: FrameDto,
    /// The 6×n geometric Jacobian, row-major: rows vx, vy, vz (m/s), wx, wy, wz (rad/s) of
    /// the tip frame's origin per unit joint velocity (rad/s or m/s).
    pub jacobian: Vec<Vec<f64>>,
    /// Singular values, largest first (min(6, n) of them).
    pub singular_values: Vec<f64>,
    /// Yoshikawa's manipulability: the product of the singular values.
    pub manipulability: f64,
    /// Largest over smallest singular value; `null` at a singular configuration.
    pub condition_number: Option<f64>,
    /// Joint values outside the URDF limits (degrees sent as radians?), as `/fk` warns.
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub warnings: Vec<String>,
}
