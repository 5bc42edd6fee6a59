//! `POST /id`, `/gravity`, `/mass-matrix`, `/nle` and `/fd`: one request shape, each
//! endpoint reading the joint state it needs.

use std::fmt;
use std::sync::Arc;

use nalgebra::Matrix3;
use serde::de::{self, Deserializer, MapAccess, SeqAccess, Visitor};
use serde::{Deserialize, Serialize};
use utoipa::openapi::schema::Schema;
use utoipa::openapi::RefOr;
use utoipa::ToSchema;

use super::batch::ItemError;
use super::input::JointValues;
use super::AngleUnit;
use crate::kinematics::prepared::ChainNames;
use crate::kinematics::PreparedChain;

/// A dynamics request: one joint state (`q` and, per endpoint, `qd`, `qdd` or `tau`) or a
/// batch of them in `samples`.
///
/// | endpoint | fields |
/// |---|---|
/// | `POST /id` | `q`, `qd`, `qdd` |
/// | `POST /gravity` | `q` |
/// | `POST /mass-matrix` | `q` |
/// | `POST /nle` | `q`, `qd` |
/// | `POST /fd` | `q`, `qd`, `tau` |
///
/// Rotational joints are in `angle_unit` (rad, rad/s, rad/s², or degrees), prismatic ones
/// in m, m/s, m/s². Torques are N·m (N for prismatic joints) whatever the unit.
#[derive(Debug, Deserialize, ToSchema)]
#[serde(deny_unknown_fields)]
#[schema(example = json!({"robot": "cobot", "q": [0.5, 1.0, -0.8, 0.2, -0.4, 0.6],
    "qd": [0.1, 0.0, 0.0, 0.0, 0.0, 0.0], "qdd": [0.0, 0.5, 0.0, 0.0, 0.0, 0.0]}))]
pub struct DynamicsRequest {
    /// Robot id (from `POST /robots` or `GET /robots`); default `cobot`.
    pub robot: Option<String>,
    /// Base link; default the root link. It does not move; joints above it are held at zero.
    pub base: Option<String>,
    /// Tip link; default the robot's default tip. Bodies beyond it are carried by the last
    /// joint.
    pub tip: Option<String>,
    /// Joint values, base to tip (see `joints` in the answer).
    #[schema(example = json!([0.5, 1.0, -0.8, 0.2, -0.4, 0.6]))]
    pub q: Option<JointValues>,
    /// Joint velocities (for `/id`, `/nle`, `/fd`).
    pub qd: Option<JointValues>,
    /// Joint accelerations (for `/id`).
    pub qdd: Option<JointValues>,
    /// Joint torques, N·m or N (for `/fd`).
    pub tau: Option<JointValues>,
    /// A batch of joint states instead of one (a trajectory), each answered on its own in
    /// `results`; a sample that cannot be read (not an object, a field of the wrong type, an
    /// unknown field) fails the request, named by its path.
    // Kept as raw text: each sample is parsed on its own straight into its type, without
    // building a JSON tree first.
    #[schema(value_type = Option<Vec<DynamicsSample>>, max_items = 10000)]
    pub samples: Option<Vec<Box<serde_json::value::RawValue>>>,
    /// The acceleration of free fall in the base frame, m/s²; default `[0, 0, -9.81]` (a
    /// robot standing on a Z-up floor).
    #[schema(schema_with = gravity_schema)]
    pub gravity: Option<[f64; 3]>,
    /// A rigid body carried by the tip (a tool, or the object in the gripper).
    pub payload: Option<PayloadDto>,
    /// `rad` (default) or `deg`, for rotational joints' `q`, `qd`, `qdd` (and `/fd`'s answer).
    #[serde(default)]
    #[schema(value_type = Option<AngleUnit>)]
    pub angle_unit: AngleUnit,
}

/// Largest gravity component accepted (m/s²).
pub const MAX_GRAVITY: f64 = 1e6;
/// Largest payload mass accepted (kg).
pub const MAX_PAYLOAD_MASS: f64 = 1e6;
/// Largest payload centre-of-mass coordinate accepted (m).
pub const MAX_PAYLOAD_DISTANCE: f64 = 1e3;
/// Largest payload inertia entry accepted (kg·m²).
pub const MAX_PAYLOAD_INERTIA: f64 = 1e9;

/// The schema of a request's `gravity`: 3 numbers, each within bounds, or `null`.
pub fn gravity_schema() -> RefOr<Schema> {
    let mut schema = super::vec3_json(
        "The acceleration of free fall in the base frame, m/s², each component within ±1e6; default \
         `[0, 0, -9.81]` (a robot standing on a Z-up floor).",
        Some(MAX_GRAVITY),
    );
    schema["type"] = serde_json::json!(["array", "null"]);
    super::json_schema(schema)
}

/// One joint state of a batch; the fields each endpoint reads are those of a single request
/// (a field the endpoint does not read, or one it needs and lacks, is that sample's own
/// problem).
#[derive(Debug, Deserialize, ToSchema)]
#[serde(deny_unknown_fields)]
pub struct DynamicsSample {
    /// Joint values.
    pub q: JointValues,
    /// Joint velocities (for `/id`, `/nle`, `/fd`).
    pub qd: Option<JointValues>,
    /// Joint accelerations (for `/id`).
    pub qdd: Option<JointValues>,
    /// Joint torques (for `/fd`).
    pub tau: Option<JointValues>,
}

/// A rigid body attached to the tip frame.
#[derive(Debug, Clone, Deserialize, ToSchema)]
#[serde(deny_unknown_fields)]
#[schema(as = Payload, example = json!({"mass": 1.5, "com": [0.0, 0.0, 0.05]}))]
pub struct PayloadDto {
    /// Mass, kg (0 to 1e6).
    #[schema(minimum = 0, maximum = 1e6)]
    pub mass: f64,
    /// Centre of mass in the tip frame, m (each coordinate within ±1e3).
    #[schema(schema_with = com_schema)]
    pub com: [f64; 3],
    /// Inertia tensor about the centre of mass in the tip frame's axes, kg·m²: 3 rows
    /// `[[ixx, ixy, ixz], [ixy, iyy, iyz], [ixz, iyz, izz]]` or, as URDF writes it,
    /// `{"ixx", "ixy", "ixz", "iyy", "iyz", "izz"}`; symmetric positive semi-definite, each
    /// entry within ±1e9; default zero (a point mass).
    pub inertia: Option<InertiaDto>,
}

/// The schema of a payload's `com`.
fn com_schema() -> RefOr<Schema> {
    super::json_schema(super::vec3_json(
        "Centre of mass in the tip frame, m (each coordinate within ±1e3).",
        Some(MAX_PAYLOAD_DISTANCE),
    ))
}

/// An inertia tensor as 3 rows of 3 numbers, or URDF's six components.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct InertiaDto(pub Matrix3<f64>);

impl<'de> Deserialize<'de> for InertiaDto {
    fn deserialize<D: Deserializer<'de>>(deserializer: D) -> Result<Self, D::Error> {
        const SHAPE: &str = "a 3×3 matrix as 3 rows, [[ixx, ixy, ixz], [ixy, iyy, iyz], [ixz, iyz, izz]], or \
                             {\"ixx\", \"ixy\", \"ixz\", \"iyy\", \"iyz\", \"izz\"}";
        #[derive(Deserialize)]
        #[serde(deny_unknown_fields)]
        struct Urdf {
            ixx: f64,
            #[serde(default)]
            ixy: f64,
            #[serde(default)]
            ixz: f64,
            iyy: f64,
            #[serde(default)]
            iyz: f64,
            izz: f64,
        }
        struct Tensor;
        impl<'de> Visitor<'de> for Tensor {
            type Value = InertiaDto;
            fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
                f.write_str(SHAPE)
            }
            fn visit_seq<A: SeqAccess<'de>>(self, mut seq: A) -> Result<InertiaDto, A::Error> {
                let mut rows = Vec::with_capacity(3);
                while let Some(row) = seq.next_element::<serde_json::Value>()? {
                    let row: [f64; 3] =
                        serde_json::from_value(row).map_err(|_| de::Error::custom(format!("expected {SHAPE}")))?;
                    rows.push(row);
                    if rows.len() > 3 {
                        break;
                    }
                }
                if rows.len() != 3 {
                    return Err(de::Error::custom(format!("expected {SHAPE}")));
                }
                Ok(InertiaDto(Matrix3::from_fn(|r, c| rows[r][c])))
            }
            fn visit_map<A: MapAccess<'de>>(self, map: A) -> Result<InertiaDto, A::Error> {
                let u = Urdf::deserialize(de::value::MapAccessDeserializer::new(map))?;
                Ok(InertiaDto(Matrix3::new(
                    u.ixx, u.ixy, u.ixz, u.ixy, u.iyy, u.iyz, u.ixz, u.iyz, u.izz,
                )))
            }
        }
        deserializer.deserialize_any(Tensor)
    }
}

impl utoipa::PartialSchema for InertiaDto {
    fn schema() -> RefOr<Schema> {
        use serde_json::json;
        let entry = json!({"type": "number", "format": "double", "minimum": -MAX_PAYLOAD_INERTIA,
            "maximum": MAX_PAYLOAD_INERTIA});
        let row = json!({"type": "array", "minItems": 3, "maxItems": 3, "items": entry});
        let mut components = serde_json::Map::new();
        for name in ["ixx", "ixy", "ixz", "iyy", "iyz", "izz"] {
            components.insert(name.into(), entry.clone());
        }
        super::json_schema(json!({
            "description": "An inertia tensor about the centre of mass, kg·m²: 3 rows, or URDF's six components \
                (`ixy`, `ixz`, `iyz` default 0); symmetric positive semi-definite.",
            "anyOf": [
                {"type": "array", "minItems": 3, "maxItems": 3, "items": row},
                {"type": "object", "required": ["ixx", "iyy", "izz"], "properties": components,
                    "additionalProperties": false}
            ]
        }))
    }
}

impl ToSchema for InertiaDto {
    fn name() -> std::borrow::Cow<'static, str> {
        "Inertia".into()
    }
}

/// One joint state's answer: the field its endpoint computes.
#[derive(Debug, Clone, Default, Serialize, ToSchema)]
pub struct DynamicsAnswer {
    /// `/id`: the joint torques that produce the motion; `/gravity`: those that hold the
    /// pose at rest. N·m (N for prismatic joints), one per joint.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub tau: Option<Vec<f64>>,
    /// `/nle`: Coriolis, centrifugal and gravity torques, `C(q, q̇)·q̇ + g(q)`.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub nle: Option<Vec<f64>>,
    /// `/mass-matrix`: the joint-space inertia matrix `M(q)`, n×n rows, symmetric positive
    /// definite, in SI units whatever `angle_unit` (kg·m² between rotational joints, kg
    /// between prismatic ones, kg·m across).
    #[serde(skip_serializing_if = "Option::is_none")]
    #[schema(value_type = Option<Vec<Vec<f64>>>)]
    pub mass_matrix: Option<Vec<Vec<f64>>>,
    /// `/fd`: the joint accelerations `τ` produces, in `angle_unit` per second squared (m/s²
    /// for prismatic joints).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub qdd: Option<Vec<f64>>,
}

impl DynamicsAnswer {
    /// Whether every number is finite.
    pub fn is_finite(&self) -> bool {
        let finite = |v: &Option<Vec<f64>>| v.iter().flatten().all(|x| x.is_finite());
        finite(&self.tau)
            && finite(&self.nle)
            && finite(&self.qdd)
            && self.mass_matrix.iter().flatten().flatten().all(|x| x.is_finite())
    }
}

/// One item of `results`: the answer, or the item's own problem.
#[derive(Debug, Clone, Serialize)]
#[serde(untagged)]
pub enum DynamicsItem {
    Answer(DynamicsAnswer),
    Error(ItemError),
}

/// Two branches that never both match: an answer is the endpoint's one field and nothing
/// else (its own schema, not [`DynamicsAnswer`]'s, which is flattened into the response and
/// must allow the response's other fields), an error is `{"index", "error"}`.
impl utoipa::PartialSchema for DynamicsItem {
    fn schema() -> RefOr<Schema> {
        let mut answer =
            serde_json::to_value(<DynamicsAnswer as utoipa::PartialSchema>::schema()).expect("a schema is JSON");
        answer["description"] = serde_json::json!("The answer: the endpoint's field.");
        answer["additionalProperties"] = serde_json::json!(false);
        answer["minProperties"] = serde_json::json!(1);
        answer["maxProperties"] = serde_json::json!(1);
        super::json_schema(serde_json::json!({
            "description": "One item of `results`: the answer, or the item's own problem.",
            "oneOf": [answer, {"$ref": "#/components/schemas/ItemError"}]
        }))
    }
}

impl ToSchema for DynamicsItem {
    fn schemas(schemas: &mut Vec<(String, RefOr<Schema>)>) {
        schemas.push((ItemError::name().into(), <ItemError as utoipa::PartialSchema>::schema()));
        <ItemError as ToSchema>::schemas(schemas);
    }
}

impl crate::api::batch::BatchItem<DynamicsAnswer> for DynamicsItem {
    fn ok(answer: DynamicsAnswer) -> Self {
        DynamicsItem::Answer(answer)
    }
    fn failed(error: ItemError) -> Self {
        DynamicsItem::Error(error)
    }
    fn write_json(&self, out: &mut Vec<u8>) -> serde_json::Result<()> {
        serde_json::to_writer(out, self)
    }
}

/// The answer of every dynamics endpoint. For a single state its field (`tau`, `nle`,
/// `mass_matrix` or `qdd`) is present; for `samples`, `results` is.
#[derive(Debug, Clone, Serialize, ToSchema)]
pub struct DynamicsResponse {
    pub robot: String,
    #[schema(value_type = String)]
    pub base: Arc<str>,
    #[schema(value_type = String)]
    pub tip: Arc<str>,
    /// Names of the joints, base to tip: the order of every vector and of `M`'s rows.
    #[schema(value_type = Vec<String>)]
    pub joints: Arc<[Arc<str>]>,
    pub angle_unit: AngleUnit,
    /// The gravity used, m/s² in the base frame.
    pub gravity: [f64; 3],
    #[serde(flatten)]
    pub answer: DynamicsAnswer,
    /// For `samples`: one answer per state, in order; a state that cannot be answered has
    /// `{"index", "error"}` instead.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub results: Option<Vec<DynamicsItem>>,
    /// Things worth knowing: values beyond the URDF's position, velocity or effort limits, a
    /// chain that moves no mass, gravity pointing up.
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub warnings: Vec<String>,
}

impl DynamicsResponse {
    /// An answer naming the robot and chain, without results yet.
    pub fn new(id: &str, chain: &PreparedChain, angle_unit: AngleUnit, gravity: [f64; 3]) -> Self {
        let ChainNames { base, tip, joints } = chain.names().clone();
        DynamicsResponse {
            robot: id.to_string(),
            base,
            tip,
            joints,
            angle_unit,
            gravity,
            answer: DynamicsAnswer::default(),
            results: None,
            warnings: Vec::new(),
        }
    }
}
