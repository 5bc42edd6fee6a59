//! Request inputs that accept the shapes clients actually send: a scalar for a one-joint
//! `q`, a flat list for a one-row `qs` (MATLAB's `jsonencode` writes both), and a target in
//! any of its five forms, parsed by serde into one typed enum whose schema is the one the
//! OpenAPI document shows.

use std::fmt;

use nalgebra::{IsometryMatrix3, Matrix4};
use serde::de::{self, Deserializer, MapAccess, SeqAccess, Visitor};
use serde::{Deserialize, Serialize};
use utoipa::openapi::schema::Schema;
use utoipa::openapi::RefOr;
use utoipa::ToSchema;

use super::{json_schema, matrix4_json, vec3_json, AngleUnit, Matrix4Rows, Quaternion};
use crate::kinematics::ik::numeric::Orientation;
use crate::kinematics::{ik, KinematicsError};

/// Joint values: an array of numbers, or one number for a one-joint chain.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct JointValues(pub Vec<f64>);

impl<'de> Deserialize<'de> for JointValues {
    fn deserialize<D: Deserializer<'de>>(deserializer: D) -> Result<Self, D::Error> {
        match Row::deserialize(deserializer)? {
            Row::Scalar(v) => Ok(JointValues(vec![v])),
            Row::Values(v) => Ok(JointValues(v)),
        }
    }
}

/// One entry of a list of joint rows: a number or an array of numbers.
enum Row {
    Scalar(f64),
    Values(Vec<f64>),
}

impl<'de> Deserialize<'de> for Row {
    fn deserialize<D: Deserializer<'de>>(deserializer: D) -> Result<Self, D::Error> {
        struct RowVisitor;
        impl<'de> Visitor<'de> for RowVisitor {
            type Value = Row;
            fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
                f.write_str("a number or an array of numbers")
            }
            fn visit_f64<E: de::Error>(self, v: f64) -> Result<Row, E> {
                Ok(Row::Scalar(v))
            }
            fn visit_i64<E: de::Error>(self, v: i64) -> Result<Row, E> {
                Ok(Row::Scalar(v as f64))
            }
            fn visit_u64<E: de::Error>(self, v: u64) -> Result<Row, E> {
                Ok(Row::Scalar(v as f64))
            }
            fn visit_seq<A: SeqAccess<'de>>(self, mut seq: A) -> Result<Row, A::Error> {
                let mut values = Vec::with_capacity(seq.size_hint().unwrap_or(8).min(64));
                while let Some(v) = seq.next_element::<f64>()? {
                    values.push(v);
                }
                Ok(Row::Values(values))
            }
        }
        deserializer.deserialize_any(RowVisitor)
    }
}

/// A batch of configurations: an array of arrays, or (MATLAB's shape for one row, or for a
/// one-joint chain) a flat array of numbers. A row that is not an array of numbers fails the
/// request, naming its path (`qs[3][2]`); a row of the wrong length is answered on its own.
#[derive(Debug)]
pub enum JointRows {
    Rows(Vec<Vec<f64>>),
    Flat(Vec<f64>),
    /// The rows of a large body as the structural split found them, each its JSON text, to be
    /// read on the batch threads (serde has not read them: they may not even be JSON).
    Unread(crate::api::batch::Entries),
}

impl JointRows {
    /// The rows for a chain of `dof` joints: a flat list is one row, or one row per number
    /// for a one-joint chain. `Err` gives back unread rows, which the caller reads.
    pub fn into_rows(self, dof: usize) -> Result<Vec<Vec<f64>>, crate::api::batch::Entries> {
        match self {
            JointRows::Rows(rows) => Ok(rows),
            JointRows::Flat(values) if dof == 1 => Ok(values.into_iter().map(|v| vec![v]).collect()),
            JointRows::Flat(values) => Ok(vec![values]),
            JointRows::Unread(entries) => Err(entries),
        }
    }

    /// Number of rows before [`JointRows::into_rows`] (a flat list counts its numbers).
    pub fn len(&self) -> usize {
        match self {
            JointRows::Rows(rows) => rows.len(),
            JointRows::Flat(values) => values.len(),
            JointRows::Unread(entries) => entries.len(),
        }
    }

    /// Whether there is no row.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Number of rows [`JointRows::into_rows`] gives for a chain of `dof` joints.
    pub fn rows(&self, dof: usize) -> usize {
        match self {
            JointRows::Flat(_) if dof != 1 => 1,
            other => other.len(),
        }
    }
}

impl<'de> Deserialize<'de> for JointRows {
    fn deserialize<D: Deserializer<'de>>(deserializer: D) -> Result<Self, D::Error> {
        struct RowsVisitor;
        impl<'de> Visitor<'de> for RowsVisitor {
            type Value = JointRows;
            fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
                f.write_str("an array of joint-value arrays")
            }
            fn visit_seq<A: SeqAccess<'de>>(self, mut seq: A) -> Result<JointRows, A::Error> {
                let mut rows = Vec::new();
                let mut flat = Vec::new();
                // Each entry read in place, so that a wrong one is named by its path.
                while let Some(entry) = seq.next_element::<Row>()? {
                    match entry {
                        Row::Scalar(v) if rows.is_empty() => flat.push(v),
                        Row::Values(row) if flat.is_empty() => rows.push(row),
                        _ => {
                            return Err(de::Error::custom(
                                "mixes numbers and arrays: give an array of rows, [[q1, q2, …], …]",
                            ))
                        }
                    }
                }
                Ok(if flat.is_empty() {
                    JointRows::Rows(rows)
                } else {
                    JointRows::Flat(flat)
                })
            }
        }
        deserializer.deserialize_seq(RowsVisitor)
    }
}

/// The schema of joint values: numbers in an array, or a bare number.
fn joint_values_json() -> serde_json::Value {
    serde_json::json!({"type": "array", "items": {"type": "number", "format": "double"}})
}

impl utoipa::PartialSchema for JointValues {
    fn schema() -> RefOr<Schema> {
        json_schema(serde_json::json!({
            "description": "Joint values, base to tip: an array of numbers, or one number for a one-joint chain.",
            "anyOf": [joint_values_json(), {"type": "number", "format": "double"}]
        }))
    }
}

impl ToSchema for JointValues {}

/// Most entries of a batch the document states (the server's `--max-batch` default).
pub const MAX_BATCH_DOCUMENTED: usize = 10_000;

impl utoipa::PartialSchema for JointRows {
    fn schema() -> RefOr<Schema> {
        json_schema(serde_json::json!({
            "description": "Configurations, each an array of joint values; or a flat array of numbers: one \
                configuration, or one per number for a one-joint chain.",
            "anyOf": [
                {"type": "array", "maxItems": MAX_BATCH_DOCUMENTED, "items": joint_values_json()},
                {"type": "array", "maxItems": MAX_BATCH_DOCUMENTED, "items": {"type": "number", "format": "double"}}
            ]
        }))
    }
}

impl ToSchema for JointRows {}

/// A target pose, in one of five forms (the shape tells which): a 4×4 matrix, or an object
/// with `position` and a quaternion, an RPY, a tool axis `direction`, or nothing more.
#[derive(Debug, Clone, Serialize, PartialEq)]
#[serde(untagged)]
pub enum Target {
    /// A 4×4 homogeneous transform, row-major; the bottom row must be `[0, 0, 0, 1]` and the
    /// rotation orthonormal within 1e-3 (it is projected onto the nearest rotation).
    Matrix(Matrix4Rows),
    /// Position (m) and unit quaternion (norm within 1e-3 of 1; it is normalised).
    PositionQuaternion { position: [f64; 3], quaternion: Quaternion },
    /// Position (m) and `[roll, pitch, yaw]` in the request's `angle_unit`.
    PositionRpy { position: [f64; 3], rpy: [f64; 3] },
    /// Position (m) and a direction (base frame) for the tool axis `axis` (tip frame,
    /// default `[0, 0, 1]`), the rotation about it free: solved by the numeric method (5
    /// conditions, so 5-joint arms can meet it; IKFast's TranslationDirection5D).
    PositionDirection {
        position: [f64; 3],
        direction: [f64; 3],
        #[serde(skip_serializing_if = "Option::is_none")]
        axis: Option<[f64; 3]>,
    },
    /// Position (m) alone, any orientation: solved by the numeric method (for arms with
    /// fewer than 6 joints, or where only the point matters).
    Position { position: [f64; 3] },
}

/// The schema of [`Target`]: one branch per form, objects without other fields (the reader
/// refuses them, and a `null` orientation).
impl utoipa::PartialSchema for Target {
    fn schema() -> RefOr<Schema> {
        use serde_json::json;
        let position = || {
            vec3_json(
                "Position (m) in the base frame, within 1e6 m of the base.",
                Some(MAX_TARGET_DISTANCE_M),
            )
        };
        let object = |description: &str, fields: serde_json::Value| {
            let mut properties = json!({"position": position()});
            let mut required = vec![json!("position")];
            for (name, schema) in fields.as_object().into_iter().flatten() {
                properties[name] = schema.clone();
                if name != "axis" {
                    required.push(json!(name));
                }
            }
            json!({"type": "object", "description": description, "required": required,
                "properties": properties, "additionalProperties": false})
        };
        let mut matrix = matrix4_json();
        matrix["description"] = json!(
            "A 4×4 homogeneous transform, row-major; the bottom row must be `[0, 0, 0, 1]` and the rotation \
             orthonormal within 1e-3 (it is projected onto the nearest rotation)."
        );
        json_schema(json!({
            "description": "A target pose, in one of five forms (the shape tells which): a 4×4 matrix, or an object \
                with `position` and a quaternion, an RPY, a tool axis `direction`, or nothing more.",
            "oneOf": [
                matrix,
                object(
                    "Position (m) and unit quaternion (norm within 1e-3 of 1; it is normalised).",
                    json!({"quaternion": {"$ref": "#/components/schemas/Quaternion"}}),
                ),
                object(
                    "Position (m) and `[roll, pitch, yaw]` in the request's `angle_unit`.",
                    json!({"rpy": vec3_json("`[roll, pitch, yaw]`.", None)}),
                ),
                object(
                    "Position (m) and a direction (base frame) for the tool axis `axis` (tip frame, default \
                     `[0, 0, 1]`), the rotation about it free: solved by the numeric method (5 conditions, so \
                     5-joint arms can meet it; IKFast's TranslationDirection5D).",
                    json!({
                        "direction": vec3_json("Where the tool axis must point (base frame), non-zero.", None),
                        "axis": vec3_json("The tool axis (tip frame), non-zero; default `[0, 0, 1]`.", None)
                    }),
                ),
                object(
                    "Position (m) alone, any orientation: solved by the numeric method (for arms with fewer than 6 \
                     joints, or where only the point matters).",
                    json!({}),
                ),
            ],
            "example": [[0.2674, -0.597, 0.7563, 1.0555], [0.5123, -0.5767, -0.6363, 0.3742],
                [0.8161, 0.5577, 0.1516, 0.7578], [0.0, 0.0, 0.0, 1.0]]
        }))
    }
}

impl ToSchema for Target {
    fn schemas(schemas: &mut Vec<(String, RefOr<Schema>)>) {
        schemas.push((
            Quaternion::name().into(),
            <Quaternion as utoipa::PartialSchema>::schema(),
        ));
        <Quaternion as ToSchema>::schemas(schemas);
    }
}

/// The object forms of [`Target`], as read.
#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct TargetObject {
    position: [f64; 3],
    #[serde(default, deserialize_with = "present")]
    quaternion: Option<Option<Quaternion>>,
    #[serde(default, deserialize_with = "present")]
    rpy: Option<Option<[f64; 3]>>,
    #[serde(default, deserialize_with = "present")]
    direction: Option<Option<[f64; 3]>>,
    #[serde(default, deserialize_with = "present")]
    axis: Option<Option<[f64; 3]>>,
}

/// A field that is present: `Some(None)` for an explicit `null`, so that a `null` orientation
/// is refused rather than read as "no orientation" (absent fields default to `None`).
fn present<'de, D: Deserializer<'de>, T: Deserialize<'de>>(deserializer: D) -> Result<Option<Option<T>>, D::Error> {
    Option::<T>::deserialize(deserializer).map(Some)
}

/// Largest distance of a target position from the base accepted (m): beyond it no robot
/// reaches, and squared distances would lose all precision.
pub const MAX_TARGET_DISTANCE_M: f64 = 1e6;

/// The forms a target may take, for messages.
pub const TARGET_SHAPES: &str = "a 4×4 matrix (an array of 4 rows), {\"position\", \"quaternion\"}, \
     {\"position\", \"rpy\"}, {\"position\", \"direction\"} (a tool axis, optionally with \"axis\") or \
     {\"position\"} alone";

impl<'de> Deserialize<'de> for Target {
    fn deserialize<D: Deserializer<'de>>(deserializer: D) -> Result<Self, D::Error> {
        struct TargetVisitor;
        impl<'de> Visitor<'de> for TargetVisitor {
            type Value = Target;
            fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
                f.write_str(TARGET_SHAPES)
            }
            fn visit_seq<A: SeqAccess<'de>>(self, mut seq: A) -> Result<Target, A::Error> {
                let mut rows = [[0.0; 4]; 4];
                let mut n = 0;
                while let Some(row) = seq.next_element::<[f64; 4]>()? {
                    if n < 4 {
                        rows[n] = row;
                    }
                    n += 1;
                }
                if n != 4 {
                    return Err(de::Error::custom(format!("a 4×4 matrix needs 4 rows, got {n}")));
                }
                Ok(Target::Matrix(rows))
            }
            fn visit_map<A: MapAccess<'de>>(self, map: A) -> Result<Target, A::Error> {
                let object = TargetObject::deserialize(de::value::MapAccessDeserializer::new(map))?;
                let position = object.position;
                for (name, value) in [
                    ("quaternion", object.quaternion.is_some_and(|v| v.is_none())),
                    ("rpy", object.rpy.is_some_and(|v| v.is_none())),
                    ("direction", object.direction.is_some_and(|v| v.is_none())),
                    ("axis", object.axis.is_some_and(|v| v.is_none())),
                ] {
                    if value {
                        return Err(de::Error::custom(format!(
                            "`{name}` is null: give its numbers, or leave it out (a position alone leaves the \
                             orientation free)"
                        )));
                    }
                }
                let (quaternion, rpy, direction, axis) = (
                    object.quaternion.flatten(),
                    object.rpy.flatten(),
                    object.direction.flatten(),
                    object.axis.flatten(),
                );
                match (quaternion, rpy, direction) {
                    (Some(_), Some(_), _) => Err(de::Error::custom("give either `quaternion` or `rpy`, not both")),
                    (Some(_), _, Some(_)) | (_, Some(_), Some(_)) => Err(de::Error::custom(
                        "give either a full orientation (`quaternion` or `rpy`) or a tool axis `direction`, not both",
                    )),
                    (_, _, None) if axis.is_some() => Err(de::Error::custom(
                        "`axis` (the tool axis in the tip frame) needs `direction` (where it must point)",
                    )),
                    (Some(quaternion), None, None) => Ok(Target::PositionQuaternion { position, quaternion }),
                    (None, Some(rpy), None) => Ok(Target::PositionRpy { position, rpy }),
                    (None, None, Some(direction)) => Ok(Target::PositionDirection {
                        position,
                        direction,
                        axis,
                    }),
                    (None, None, None) => Ok(Target::Position { position }),
                }
            }
        }
        deserializer.deserialize_any(TargetVisitor)
    }
}

impl Target {
    /// Whether the target's RPY looks like degrees sent as radians (an angle beyond 2π).
    pub fn rpy_looks_like_degrees(&self, unit: AngleUnit) -> bool {
        match self {
            Target::PositionRpy { rpy, .. } => {
                unit == AngleUnit::Rad && rpy.iter().any(|a| a.abs() > std::f64::consts::TAU)
            }
            _ => false,
        }
    }

    /// What of the orientation the target asks for; the error names a zero or non-finite
    /// direction or axis.
    pub fn orientation(&self) -> Result<Orientation, KinematicsError> {
        let unit = |name: &str, v: [f64; 3]| {
            let v = nalgebra::Vector3::from(v);
            let norm = v.norm();
            if !norm.is_finite() || norm < 1e-9 {
                return Err(KinematicsError::InvalidTarget(format!(
                    "the {name} must be a non-zero vector of finite numbers, got {:?}",
                    v.as_slice()
                )));
            }
            Ok(v / norm)
        };
        Ok(match self {
            Target::Position { .. } => Orientation::Free,
            Target::PositionDirection { direction, axis, .. } => Orientation::Axis {
                tool: unit("tool axis", axis.unwrap_or([0.0, 0.0, 1.0]))?,
                direction: unit("direction", *direction)?,
            },
            _ => Orientation::Full,
        })
    }

    /// The position asked for (m), in any of the forms.
    pub fn position(&self) -> [f64; 3] {
        match self {
            Target::Matrix(rows) => [rows[0][3], rows[1][3], rows[2][3]],
            Target::PositionQuaternion { position, .. }
            | Target::PositionRpy { position, .. }
            | Target::PositionDirection { position, .. }
            | Target::Position { position } => *position,
        }
    }

    /// The rigid transform, with RPY read in `unit`; the error names the defect.
    pub fn to_isometry(&self, unit: AngleUnit) -> Result<IsometryMatrix3<f64>, KinematicsError> {
        let pose = self.to_isometry_unchecked(unit)?;
        // Scaled, so that a position near f64::MAX is named by its size, not as inf.
        let v = pose.translation.vector;
        let scale = v.amax();
        let distance = if scale > 0.0 { scale * (v / scale).norm() } else { 0.0 };
        if distance > MAX_TARGET_DISTANCE_M {
            return Err(KinematicsError::InvalidTarget(format!(
                "the position is {distance:.3e} m from the base; positions beyond {MAX_TARGET_DISTANCE_M:.0e} m are refused \
                 (is it in mm, or garbage?)"
            )));
        }
        Ok(pose)
    }

    fn to_isometry_unchecked(&self, unit: AngleUnit) -> Result<IsometryMatrix3<f64>, KinematicsError> {
        match self {
            Target::Matrix(rows) => {
                let m = Matrix4::from_fn(|r, c| rows[r][c]);
                ik::target_from_matrix(&m)
            }
            Target::PositionQuaternion { position, quaternion } => {
                let Quaternion { w, x, y, z } = *quaternion;
                ik::target_from_quaternion(*position, [w, x, y, z])
            }
            Target::PositionRpy { position, rpy } => Ok(ik::target_from_rpy(*position, rpy.map(|a| unit.to_rad(a)))),
            Target::Position { position } | Target::PositionDirection { position, .. } => {
                if position.iter().any(|v| !v.is_finite()) {
                    return Err(KinematicsError::InvalidTarget(
                        "the position has a non-finite number".into(),
                    ));
                }
                Ok(ik::target_from_rpy(*position, [0.0; 3]))
            }
        }
    }
}
