//! `POST /robots`, `GET /robots`, `GET /robots/{id}`: robot summaries and uploads.

use std::sync::Arc;

use serde::{Deserialize, Serialize};
use utoipa::ToSchema;

use super::ik::IkSummary;
use crate::kinematics::prepared::ChainNames;
use crate::kinematics::{ChainCache, PreparedChain, RobotKinematics};
use crate::model::{Geometry, JointKind};
use crate::store::{Entry, StoredRobot};

/// URDF joint type.
#[derive(Debug, Clone, Copy, Serialize, ToSchema)]
#[serde(rename_all = "lowercase")]
pub enum JointType {
    Fixed,
    Revolute,
    Continuous,
    Prismatic,
    Floating,
    Planar,
    Spherical,
}

impl From<JointKind> for JointType {
    fn from(k: JointKind) -> Self {
        match k {
            JointKind::Fixed => JointType::Fixed,
            JointKind::Revolute => JointType::Revolute,
            JointKind::Continuous => JointType::Continuous,
            JointKind::Prismatic => JointType::Prismatic,
            JointKind::Floating => JointType::Floating,
            JointKind::Planar => JointType::Planar,
            JointKind::Spherical => JointType::Spherical,
        }
    }
}

/// An `<origin>`.
#[derive(Debug, Clone, Serialize, ToSchema)]
pub struct OriginDto {
    /// Translation in metres.
    pub xyz: [f64; 3],
    /// Roll, pitch, yaw in radians.
    pub rpy: [f64; 3],
}

/// Limits of a moving joint.
#[derive(Debug, Clone, Serialize, ToSchema)]
pub struct LimitsDto {
    /// Lower position limit (rad or m); `null` when unlimited.
    pub lower: Option<f64>,
    /// Upper position limit (rad or m); `null` when unlimited.
    pub upper: Option<f64>,
    /// Maximum effort (N·m or N); `null` when unbounded.
    pub effort: Option<f64>,
    /// Maximum velocity (rad/s or m/s); `null` when unbounded.
    pub velocity: Option<f64>,
}

/// A `<mimic>` relation: `q = multiplier·q_joint + offset`.
#[derive(Debug, Clone, Serialize, ToSchema)]
pub struct MimicDto {
    /// The joint followed.
    pub joint: String,
    pub multiplier: f64,
    pub offset: f64,
}

/// A joint of the robot.
#[derive(Debug, Clone, Serialize, ToSchema)]
pub struct JointSummary {
    pub name: String,
    #[serde(rename = "type")]
    pub joint_type: JointType,
    pub parent: String,
    pub child: String,
    pub origin: OriginDto,
    /// Unit motion axis in the joint frame.
    pub axis: [f64; 3],
    /// `null` for fixed, floating, planar and spherical joints.
    pub limits: Option<LimitsDto>,
    pub mimic: Option<MimicDto>,
}

/// A visual primitive of a link, for drawing.
#[derive(Debug, Clone, Serialize, ToSchema)]
#[serde(tag = "type", rename_all = "lowercase")]
pub enum GeometryDto {
    /// Box with full side lengths (m).
    Box { size: [f64; 3] },
    /// Cylinder along local Z.
    Cylinder { radius: f64, length: f64 },
    /// Capsule along local Z.
    Capsule { radius: f64, length: f64 },
    /// Sphere.
    Sphere { radius: f64 },
    /// Mesh file reference (never opened by the service).
    Mesh { filename: String, scale: [f64; 3] },
}

impl From<&Geometry> for GeometryDto {
    fn from(g: &Geometry) -> Self {
        match g {
            Geometry::Box { size } => GeometryDto::Box { size: *size },
            Geometry::Cylinder { radius, length } => GeometryDto::Cylinder {
                radius: *radius,
                length: *length,
            },
            Geometry::Capsule { radius, length } => GeometryDto::Capsule {
                radius: *radius,
                length: *length,
            },
            Geometry::Sphere { radius } => GeometryDto::Sphere { radius: *radius },
            Geometry::Mesh { filename, scale } => GeometryDto::Mesh {
                filename: filename.clone(),
                scale: *scale,
            },
        }
    }
}

/// A `<visual>` of a link.
#[derive(Debug, Clone, Serialize, ToSchema)]
pub struct VisualDto {
    /// Pose of the geometry in the link frame.
    pub origin: OriginDto,
    pub geometry: GeometryDto,
    /// RGBA in [0, 1], from the material; `null` when none is given.
    pub color: Option<[f64; 4]>,
}

/// A link of the robot.
#[derive(Debug, Clone, Serialize, ToSchema)]
pub struct LinkSummary {
    pub name: String,
    /// The joint whose child this link is; `null` for the root.
    pub parent_joint: Option<String>,
    /// Mass in kg, when the URDF gives an inertial.
    pub mass: Option<f64>,
    pub visuals: Vec<VisualDto>,
}

/// A chain from `base` to `tip`.
#[derive(Debug, Clone, Serialize, ToSchema)]
pub struct ChainSummary {
    #[schema(value_type = String)]
    pub base: Arc<str>,
    #[schema(value_type = String)]
    pub tip: Arc<str>,
    /// Names of the joints that make up `q`, base to tip.
    #[schema(value_type = Vec<String>)]
    pub joints: Arc<[Arc<str>]>,
    pub dof: usize,
    /// The inverse kinematics solver chosen for this chain's geometry.
    pub ik: IkSummary,
}

impl ChainSummary {
    /// Describes `chain`.
    pub fn new(chain: &PreparedChain) -> Self {
        let ChainNames { base, tip, joints } = chain.names().clone();
        ChainSummary {
            base,
            tip,
            joints,
            dof: chain.dof(),
            ik: IkSummary::new(chain),
        }
    }
}

/// A candidate tip: the default tip, then every leaf link.
#[derive(Debug, Clone, Serialize, ToSchema)]
pub struct TipSummary {
    pub link: String,
    /// Independent moving joints from the root to the link.
    pub dof: usize,
    /// Whether this is the default tip.
    pub default: bool,
    /// The IK method `POST /ik` picks for the chain from the root: `"analytic"` where a
    /// closed form applies, else `"numeric"`; `null` for a chain without joints.
    #[schema(example = "analytic")]
    pub ik: Option<&'static str>,
    /// The closed form's family, when `ik` is `"analytic"` (e.g. `spherical_wrist_two_parallel`).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub ik_family: Option<&'static str>,
    /// Why no closed form applies (so `auto` picks `numeric`); absent when one does.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub ik_reason: Option<String>,
}

/// Everything a client needs to know about a robot.
#[derive(Debug, Clone, Serialize, ToSchema)]
pub struct RobotSummary {
    /// `cobot` for the built-in robot, else the first 16 hex digits of the SHA-256 of the URDF.
    #[schema(example = "cobot")]
    pub id: String,
    #[schema(example = "cobot")]
    pub name: String,
    pub builtin: bool,
    /// Root link.
    pub root: String,
    pub links: Vec<LinkSummary>,
    pub joints: Vec<JointSummary>,
    /// The default chain (root → the default tip: the end of the arm with the most moving
    /// joints, before a gripper, preferring a REP 199 tool frame such as `tool0`), `null`
    /// when it cannot be built (the reason is in `warnings`).
    pub default_chain: Option<ChainSummary>,
    /// The default tip, then the leaf links in document order, each with its IK method.
    pub candidate_tips: Vec<TipSummary>,
    /// Things accepted but worth knowing.
    pub warnings: Vec<String>,
}

fn origin_dto(o: &crate::model::Origin) -> OriginDto {
    OriginDto { xyz: o.xyz, rpy: o.rpy }
}

impl RobotSummary {
    /// Describes `stored`; chains to candidate tips come from (and go to) `cache`.
    pub fn new(stored: &StoredRobot, cache: &ChainCache) -> Self {
        let kin: &RobotKinematics = &stored.kinematics;
        let robot = kin.robot();
        let links = robot
            .links
            .iter()
            .map(|l| LinkSummary {
                name: l.name.clone(),
                parent_joint: l.parent_joint.map(|j| robot.joints[j].name.clone()),
                mass: l.inertial.as_ref().map(|i| i.mass),
                visuals: l
                    .visuals
                    .iter()
                    .map(|v| VisualDto {
                        origin: origin_dto(&v.origin),
                        geometry: (&v.geometry).into(),
                        color: v.color,
                    })
                    .collect(),
            })
            .collect();
        let joints = robot
            .joints
            .iter()
            .map(|j| JointSummary {
                name: j.name.clone(),
                joint_type: j.kind.into(),
                parent: robot.links[j.parent].name.clone(),
                child: robot.links[j.child].name.clone(),
                origin: origin_dto(&j.origin),
                axis: [j.axis.x, j.axis.y, j.axis.z],
                limits: j.limits.map(|l| LimitsDto {
                    lower: l.position.map(|p| p.0),
                    upper: l.position.map(|p| p.1),
                    effort: l.effort,
                    velocity: l.velocity,
                }),
                mimic: j.mimic.map(|m| MimicDto {
                    joint: robot.joints[m.leader].name.clone(),
                    multiplier: m.multiplier,
                    offset: m.offset,
                }),
            })
            .collect();
        let mut warnings = robot.warnings.clone();
        let default_chain = match kin.default_chain() {
            Ok(chain) => Some(ChainSummary::new(chain)),
            Err(e) => {
                warnings.push(format!("no default chain: {e}"));
                None
            }
        };
        RobotSummary {
            id: stored.id.clone(),
            name: robot.name.clone(),
            builtin: stored.builtin,
            root: robot.links[robot.root].name.clone(),
            links,
            joints,
            default_chain,
            candidate_tips: kin
                .candidate_tips()
                .into_iter()
                .map(|(l, dof)| {
                    let crate::kinematics::TipIk {
                        method: ik,
                        family: ik_family,
                        reason: ik_reason,
                    } = kin.ik_method_to(l, cache);
                    TipSummary {
                        link: robot.links[l].name.clone(),
                        dof,
                        default: l == kin.default_tip(),
                        ik,
                        ik_family,
                        ik_reason,
                    }
                })
                .collect(),
            warnings,
        }
    }
}

/// One line of `GET /robots`.
#[derive(Debug, Clone, Serialize, ToSchema)]
pub struct RobotListItem {
    #[schema(example = "cobot")]
    pub id: String,
    #[schema(example = "cobot")]
    pub name: String,
    pub builtin: bool,
    pub links: usize,
    pub joints: usize,
    /// Degrees of freedom of the default chain (0 when there is none).
    pub dof: usize,
}

impl From<&Entry> for RobotListItem {
    fn from(entry: &Entry) -> Self {
        RobotListItem {
            id: entry.id.clone(),
            name: entry.name.clone(),
            builtin: entry.builtin,
            links: entry.links,
            joints: entry.joints,
            dof: entry.dof,
        }
    }
}

/// `GET /robots`: a page of robots, the built-in and preloaded ones first, then by name and id.
#[derive(Debug, Clone, Serialize, ToSchema)]
pub struct RobotList {
    pub robots: Vec<RobotListItem>,
    /// Robots stored in all.
    pub total: usize,
    /// The next page (`/robots?after=…&limit=…`), or null on the last one.
    pub next: Option<String>,
}

/// `GET /robots` paging.
#[derive(Debug, Clone, Deserialize, utoipa::IntoParams)]
#[into_params(parameter_in = Query)]
pub struct RobotPage {
    /// Robots per page, 1 to 1000 (default 100).
    #[param(minimum = 1, maximum = 1000)]
    pub limit: Option<usize>,
    /// The id of the last robot of the previous page (the `next` link carries it).
    pub after: Option<String>,
}

/// `POST /robots` with `content-type: application/json`.
#[derive(Debug, Clone, Deserialize, ToSchema)]
#[serde(deny_unknown_fields)]
pub struct UploadRobot {
    /// The URDF document as a string (not blank).
    #[schema(
        example = "<robot name=\"one\"><link name=\"base\"/></robot>",
        min_length = 1,
        pattern = "\\S"
    )]
    pub urdf: String,
}
