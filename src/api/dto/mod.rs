//! Wire types: what the JSON API reads and writes, with their OpenAPI schemas, one module
//! per resource.
//!
//! Matrices are row-major arrays of rows; quaternions are `{"w","x","y","z"}`; RPY is
//! `[roll, pitch, yaw]` with `R = Rz(yaw)·Ry(pitch)·Rx(roll)`. Units: m, rad (or degrees
//! with `"angle_unit": "deg"`), kg.

pub mod batch;
pub mod dynamics;
pub mod fk;
pub mod grade;
pub mod ik;
pub mod input;
pub mod jacobian;
pub mod read;
pub mod robots;
pub mod whole;
pub mod write;

use nalgebra::{IsometryMatrix3, UnitQuaternion};
use serde::{Deserialize, Serialize};
use utoipa::openapi::schema::Schema;
use utoipa::openapi::RefOr;
use utoipa::{PartialSchema, ToSchema};

use crate::kinematics::Chain;

/// A 4×4 homogeneous transform, row-major (`pose[0]` is the first row).
pub type Matrix4Rows = [[f64; 4]; 4];

/// A schema written as JSON, for the shapes the derives cannot say (unions of arrays and
/// numbers, fixed-size matrices, exactly-one-of). It must be one that utoipa's types hold
/// whole: every object names its `type` (no `not`, no `const`); debug builds check that it
/// reads back unchanged.
pub(crate) fn json_schema(value: serde_json::Value) -> RefOr<Schema> {
    let schema: RefOr<Schema> = serde_json::from_value(value.clone())
        .unwrap_or_else(|e| panic!("not an OpenAPI schema utoipa can hold ({e}): {value}"));
    if cfg!(debug_assertions) {
        let back = serde_json::to_value(&schema).map(|v| integral(&v)).ok();
        assert_eq!(
            back,
            Some(integral(&value)),
            "a hand-written schema does not survive utoipa's types"
        );
    }
    schema
}

/// `value` with integral floats as integers (utoipa writes `1e6` as `1000000`).
fn integral(value: &serde_json::Value) -> serde_json::Value {
    use serde_json::Value;
    match value {
        Value::Number(n) => match n.as_f64() {
            Some(f) if n.is_f64() && f.fract() == 0.0 && f.abs() < 9.0e15 => Value::from(f as i64),
            _ => value.clone(),
        },
        Value::Array(items) => Value::Array(items.iter().map(integral).collect()),
        Value::Object(map) => Value::Object(map.iter().map(|(k, v)| (k.clone(), integral(v))).collect()),
        other => other.clone(),
    }
}

/// A `[x, y, z]` of numbers, each within `bound` when one is given.
pub(crate) fn vec3_json(description: &str, bound: Option<f64>) -> serde_json::Value {
    let mut number = serde_json::json!({"type": "number", "format": "double"});
    if let Some(bound) = bound {
        number["minimum"] = serde_json::json!(-bound);
        number["maximum"] = serde_json::json!(bound);
    }
    serde_json::json!({"type": "array", "description": description, "minItems": 3, "maxItems": 3, "items": number})
}

/// 4 rows of 4 numbers, as JSON.
pub(crate) fn matrix4_json() -> serde_json::Value {
    serde_json::json!({
        "type": "array",
        "description": "A 4×4 homogeneous transform, row-major: 4 rows of 4 numbers.",
        "minItems": 4,
        "maxItems": 4,
        "items": {
            "type": "array",
            "minItems": 4,
            "maxItems": 4,
            "items": {"type": "number", "format": "double"}
        }
    })
}

/// The schema of a 4×4 row-major matrix: 4 rows of 4 numbers (schema only).
pub struct Matrix4Schema;

impl PartialSchema for Matrix4Schema {
    fn schema() -> RefOr<Schema> {
        json_schema(matrix4_json())
    }
}

impl ToSchema for Matrix4Schema {
    fn name() -> std::borrow::Cow<'static, str> {
        "Matrix4".into()
    }
}

/// A unit quaternion, always written as an object: an array would be ambiguous (ROS and
/// SciPy order it x, y, z, w; Eigen and nalgebra w, x, y, z).
#[derive(Debug, Clone, Copy, Serialize, ToSchema, PartialEq)]
// For the schema (`additionalProperties: false`): the reader below refuses other fields.
#[serde(deny_unknown_fields)]
pub struct Quaternion {
    pub w: f64,
    pub x: f64,
    pub y: f64,
    pub z: f64,
}

impl<'de> Deserialize<'de> for Quaternion {
    fn deserialize<D: serde::Deserializer<'de>>(deserializer: D) -> Result<Self, D::Error> {
        #[derive(Deserialize)]
        #[serde(deny_unknown_fields)]
        struct Wxyz {
            w: f64,
            x: f64,
            y: f64,
            z: f64,
        }
        struct ObjectOnly;
        impl<'de> serde::de::Visitor<'de> for ObjectOnly {
            type Value = Quaternion;
            fn expecting(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
                f.write_str("an object {\"w\", \"x\", \"y\", \"z\"}")
            }
            fn visit_seq<A: serde::de::SeqAccess<'de>>(self, _: A) -> Result<Quaternion, A::Error> {
                Err(serde::de::Error::custom(
                    "give the quaternion as an object {\"w\", \"x\", \"y\", \"z\"}: an array is ambiguous \
                     (ROS and SciPy write x, y, z, w)",
                ))
            }
            fn visit_map<A: serde::de::MapAccess<'de>>(self, map: A) -> Result<Quaternion, A::Error> {
                let Wxyz { w, x, y, z } = Wxyz::deserialize(serde::de::value::MapAccessDeserializer::new(map))?;
                Ok(Quaternion { w, x, y, z })
            }
        }
        deserializer.deserialize_any(ObjectOnly)
    }
}

/// The unit of angles in a request and its answer: joint values of rotational joints, seeds,
/// RPY. Prismatic joints stay in metres; residuals stay in radians. Also read: `radian`,
/// `radians`, `degree`, `degrees`, in any case; in a request `null` is the default.
#[derive(Debug, Clone, Copy, Serialize, ToSchema, Default, PartialEq, Eq)]
pub enum AngleUnit {
    /// Radians (the default).
    #[default]
    #[serde(rename = "rad")]
    Rad,
    /// Degrees.
    #[serde(rename = "deg")]
    Deg,
}

impl<'de> Deserialize<'de> for AngleUnit {
    fn deserialize<D: serde::Deserializer<'de>>(deserializer: D) -> Result<Self, D::Error> {
        struct UnitName;
        impl serde::de::Visitor<'_> for UnitName {
            type Value = AngleUnit;
            fn expecting(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
                f.write_str("\"rad\" or \"deg\"")
            }
            fn visit_str<E: serde::de::Error>(self, v: &str) -> Result<AngleUnit, E> {
                match v.to_ascii_lowercase().as_str() {
                    "rad" | "radian" | "radians" => Ok(AngleUnit::Rad),
                    "deg" | "degree" | "degrees" => Ok(AngleUnit::Deg),
                    _ => Err(E::custom(format!(
                        "unknown angle unit \"{}\"; expected \"rad\" or \"deg\"",
                        crate::model::clip(v, 40)
                    ))),
                }
            }
            fn visit_unit<E: serde::de::Error>(self) -> Result<AngleUnit, E> {
                Ok(AngleUnit::Rad)
            }
        }
        deserializer.deserialize_any(UnitName)
    }
}

impl AngleUnit {
    /// An angle in this unit, in radians.
    pub fn to_rad(self, angle: f64) -> f64 {
        match self {
            AngleUnit::Rad => angle,
            AngleUnit::Deg => angle.to_radians(),
        }
    }

    /// An angle in radians, in this unit.
    pub fn from_rad(self, angle: f64) -> f64 {
        match self {
            AngleUnit::Rad => angle,
            AngleUnit::Deg => angle.to_degrees(),
        }
    }

    /// Joint values in this unit → radians (rotational joints only; prismatic stay in m).
    pub fn q_to_rad(self, chain: &Chain, q: &mut [f64]) {
        if self == AngleUnit::Deg {
            for (v, &rotational) in q.iter_mut().zip(&chain.rotational) {
                if rotational {
                    *v = v.to_radians();
                }
            }
        }
    }

    /// Joint values in radians → this unit (rotational joints only).
    pub fn q_from_rad(self, chain: &Chain, q: &mut [f64]) {
        if self == AngleUnit::Deg {
            for (v, &rotational) in q.iter_mut().zip(&chain.rotational) {
                if rotational {
                    *v = v.to_degrees();
                }
            }
        }
    }

    /// The wire name.
    pub fn as_str(self) -> &'static str {
        match self {
            AngleUnit::Rad => "rad",
            AngleUnit::Deg => "deg",
        }
    }
}

/// A pose in four equivalent forms.
#[derive(Debug, Clone, Serialize, ToSchema)]
pub struct Pose {
    /// 4×4 homogeneous transform, row-major.
    #[schema(value_type = Matrix4Schema, example = json!([[0.2674, -0.597, 0.7563, 1.0555], [0.5123, -0.5767, -0.6363, 0.3742], [0.8161, 0.5577, 0.1516, 0.7578], [0.0, 0.0, 0.0, 1.0]]))]
    pub pose: Matrix4Rows,
    /// Translation `[x, y, z]` in metres.
    #[schema(min_items = 3, max_items = 3)]
    pub position: [f64; 3],
    /// Rotation as a unit quaternion with `w >= 0`.
    pub quaternion: Quaternion,
    /// Rotation as `[roll, pitch, yaw]` (URDF convention), in the request's `angle_unit`.
    #[schema(min_items = 3, max_items = 3)]
    pub rpy: [f64; 3],
}

impl Pose {
    /// The pose of `t`, with RPY in `unit`.
    pub fn new(t: &IsometryMatrix3<f64>, unit: AngleUnit) -> Self {
        let h = t.to_homogeneous();
        let mut pose = [[0.0; 4]; 4];
        for (r, row) in pose.iter_mut().enumerate() {
            for (c, v) in row.iter_mut().enumerate() {
                *v = h[(r, c)];
            }
        }
        let q = UnitQuaternion::from_rotation_matrix(&t.rotation);
        let sign = if q.w < 0.0 { -1.0 } else { 1.0 };
        let (roll, pitch, yaw) = t.rotation.euler_angles();
        // `+ 0.0` turns a −0 into 0 (and leaves every other number as it is): nalgebra's
        // pitch is `-asin(r₂₀)`, so `r₂₀ = 0` gave `"rpy": [.., -0.0, ..]`, and the sign
        // flip gave −0 quaternion parts. The pose itself never has −0 (FK clears them).
        let z = |v: f64| v + 0.0;
        let p = t.translation.vector;
        Pose {
            pose,
            position: [p.x, p.y, p.z],
            quaternion: Quaternion {
                w: z(sign * q.w),
                x: z(sign * q.i),
                y: z(sign * q.j),
                z: z(sign * q.k),
            },
            rpy: [z(unit.from_rad(roll)), z(unit.from_rad(pitch)), z(unit.from_rad(yaw))],
        }
    }

    /// Whether every number is finite (a non-finite output is never sent).
    pub fn is_finite(&self) -> bool {
        self.pose.iter().flatten().all(|v| v.is_finite())
    }
}

/// `GET /healthz`.
#[derive(Debug, Clone, Serialize, ToSchema)]
pub struct Health {
    #[schema(example = "ok")]
    pub status: &'static str,
    /// Number of robots loaded (including the built-in one).
    pub robots: usize,
    #[schema(example = "0.1.0")]
    pub version: &'static str,
}

/// `GET /readyz`.
#[derive(Debug, Clone, Serialize, ToSchema)]
pub struct Ready {
    #[schema(example = "ready")]
    pub status: &'static str,
    /// Number of robots loaded (including the built-in and preloaded ones).
    pub robots: usize,
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{Rotation3, Translation3, Vector3};

    /// No part of a pose is −0: clients that compare text, or print signs, see `0.0`.
    /// Rotations where nalgebra's RPY or the quaternion's sign flip gave −0 are among them.
    #[test]
    fn poses_have_no_negative_zero() {
        let rotations = [
            Rotation3::identity(),
            Rotation3::from_axis_angle(&Vector3::x_axis(), std::f64::consts::FRAC_PI_2),
            Rotation3::from_axis_angle(&Vector3::x_axis(), std::f64::consts::PI),
            Rotation3::from_axis_angle(&Vector3::y_axis(), std::f64::consts::PI),
            Rotation3::from_axis_angle(&Vector3::z_axis(), -std::f64::consts::PI),
            Rotation3::from_axis_angle(&Vector3::z_axis(), -2.5),
        ];
        for rotation in rotations {
            for unit in [AngleUnit::Rad, AngleUnit::Deg] {
                let t = IsometryMatrix3::from_parts(Translation3::new(0.0, 1.0, 0.0), rotation);
                let pose = Pose::new(&t, unit);
                let q = &pose.quaternion;
                let numbers = pose.pose.iter().flatten().chain(&pose.position).chain(&pose.rpy);
                for v in numbers.chain([&q.w, &q.x, &q.y, &q.z]) {
                    assert!(!(*v == 0.0 && v.is_sign_negative()), "−0 in {pose:?}");
                }
            }
        }
    }
}
