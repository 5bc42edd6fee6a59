//! `POST /grade`: a student's answer (or a batch of them) against the service's own.

use std::sync::Arc;

use serde::{Deserialize, Serialize};
use utoipa::openapi::schema::Schema;
use utoipa::openapi::RefOr;
use utoipa::{PartialSchema, ToSchema};

use super::batch::ItemError;
use super::dynamics::PayloadDto;
use super::ik::BranchDto;
use super::input::{JointValues, Target};
use super::{json_schema, whole, AngleUnit, Matrix4Schema};

/// What is graded.
#[derive(Debug, Clone, Copy, Deserialize, Serialize, ToSchema, PartialEq, Eq)]
#[serde(rename_all = "snake_case")]
pub enum GradeKind {
    /// `submitted` is the 4×4 tip pose at `q`.
    Fk,
    /// `submitted` is every IK solution for `target`, one row each.
    Ik,
    /// `submitted` is the joint torques for `q`, `qd`, `qdd` (inverse dynamics).
    Id,
    /// `submitted` is the gravity torques at `q`.
    Gravity,
    /// `submitted` is the n×n mass matrix at `q`, as rows.
    MassMatrix,
}

impl GradeKind {
    /// The wire name.
    pub fn as_str(self) -> &'static str {
        match self {
            GradeKind::Fk => "fk",
            GradeKind::Ik => "ik",
            GradeKind::Id => "id",
            GradeKind::Gravity => "gravity",
            GradeKind::MassMatrix => "mass_matrix",
        }
    }

    /// Whether it reads `q`, `qd`, `qdd`, `target`.
    pub fn reads(self) -> [bool; 4] {
        match self {
            GradeKind::Fk | GradeKind::Gravity | GradeKind::MassMatrix => [true, false, false, false],
            GradeKind::Ik => [false, false, false, true],
            GradeKind::Id => [true, true, true, false],
        }
    }
}

/// Tolerances; each defaults to 1e-3 (hand-computed work at 4 decimals).
#[derive(Debug, Clone, Copy, Default, Deserialize, Serialize, ToSchema)]
#[serde(deny_unknown_fields)]
pub struct ToleranceDto {
    /// Position error (m), for `fk` and `ik`; positive.
    #[schema(exclusive_minimum = 0)]
    pub position_m: Option<f64>,
    /// Rotation error (rad), for `fk` and `ik`; positive.
    #[schema(exclusive_minimum = 0)]
    pub rotation_rad: Option<f64>,
    /// Error per entry (N·m, N, or kg·m² for the mass matrix), for `id`, `gravity`,
    /// `mass_matrix`; positive, default 1e-3.
    #[schema(exclusive_minimum = 0)]
    pub torque: Option<f64>,
    /// Relative error per entry, 0 to 1, for `id`, `gravity`, `mass_matrix`: an entry passes
    /// when `|submitted − expected| ≤ torque + relative·|expected|` (numpy's `isclose`);
    /// default 1e-3, so 75.8812 N·m written as 75.88 passes. 0 makes `torque` alone decide.
    #[schema(minimum = 0, maximum = 1)]
    pub relative: Option<f64>,
}

/// The schema of a submission's `id`: text, or a whole number (schema only).
pub struct SubmissionId;

impl PartialSchema for SubmissionId {
    fn schema() -> RefOr<Schema> {
        json_schema(serde_json::json!({
            "type": ["string", "integer", "null"],
            "description": "The grader's name for it (a student id), echoed in the verdict. A whole number is taken \
                as its decimal text."
        }))
    }
}

impl ToSchema for SubmissionId {}

/// One submission: the question (`q`, `qd`, `qdd` or `target`) and the answer (`submitted`).
/// Documented as [`SubmissionObject`] (a batch reads each on its own) and as the fields of
/// [`GradeRequest`].
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Submission {
    /// The grader's name for it (a student id), echoed in the verdict. A whole number is
    /// taken as its decimal text.
    #[serde(default, deserialize_with = "id_text")]
    pub id: Option<String>,
    /// Joint values (for `fk`, `id`, `gravity`, `mass_matrix`), in `angle_unit`.
    pub q: Option<JointValues>,
    /// Joint velocities (for `id`).
    pub qd: Option<JointValues>,
    /// Joint accelerations (for `id`).
    pub qdd: Option<JointValues>,
    /// The IK target (for `ik`), in any of `POST /ik`'s forms with a full orientation.
    pub target: Option<Target>,
    /// The answer: a 4×4 matrix as rows (`fk`), rows of joint values in `angle_unit` (`ik`),
    /// a vector (`id`, `gravity`) or an n×n matrix as rows (`mass_matrix`).
    pub submitted: Submitted,
}

/// A submission's id: text, or a whole number (a student number) as its decimal text.
pub(crate) fn id_text<'de, D: serde::Deserializer<'de>>(deserializer: D) -> Result<Option<String>, D::Error> {
    struct IdVisitor;
    impl<'de> serde::de::Visitor<'de> for IdVisitor {
        type Value = Option<String>;
        fn expecting(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
            f.write_str("a string or a whole number")
        }
        fn visit_str<E: serde::de::Error>(self, v: &str) -> Result<Self::Value, E> {
            Ok(Some(v.to_string()))
        }
        fn visit_string<E: serde::de::Error>(self, v: String) -> Result<Self::Value, E> {
            Ok(Some(v))
        }
        fn visit_u64<E: serde::de::Error>(self, v: u64) -> Result<Self::Value, E> {
            Ok(Some(v.to_string()))
        }
        fn visit_i64<E: serde::de::Error>(self, v: i64) -> Result<Self::Value, E> {
            Ok(Some(v.to_string()))
        }
        // A whole number written as a float (`1042.0`, as JavaScript may): its integer's text.
        // Beyond 2^53 a float no longer holds every whole number, and one beyond u64 (which
        // is read exactly) arrives here rounded: echoing it would name another submission.
        fn visit_f64<E: serde::de::Error>(self, v: f64) -> Result<Self::Value, E> {
            if v.fract() != 0.0 {
                return Err(E::invalid_value(serde::de::Unexpected::Float(v), &self));
            }
            if v.abs() >= 9_007_199_254_740_992.0 {
                return Err(E::custom(format_args!(
                    "a number id this large is read rounded (to {v:e}), so it could not be echoed as sent: send it \
                     as a string"
                )));
            }
            Ok(Some((v as i64).to_string()))
        }
        fn visit_unit<E: serde::de::Error>(self) -> Result<Self::Value, E> {
            Ok(None)
        }
    }
    deserializer.deserialize_any(IdVisitor)
}

/// A submitted answer as sent: numbers, or rows of numbers. Which one a kind needs, and its
/// size, is checked against the chain.
#[derive(Debug, Clone, PartialEq)]
pub enum Submitted {
    /// `[a, b, …]`: a vector (`id`, `gravity`), or one IK solution.
    Vector(Vec<f64>),
    /// `[[a, b, …], …]`: a matrix (`fk`, `mass_matrix`) or IK solutions, as rows.
    Rows(Vec<Vec<f64>>),
}

/// Two branches that never both match: `[]` is rows (none), a vector has a number.
impl PartialSchema for Submitted {
    fn schema() -> RefOr<Schema> {
        let number = serde_json::json!({"type": "number", "format": "double"});
        json_schema(serde_json::json!({
            "description": "Numbers, or rows of numbers.",
            "oneOf": [
                {"type": "array", "description": "`[a, b, …]`: a vector (`id`, `gravity`), or one IK solution.",
                    "minItems": 1, "items": number},
                {"type": "array", "description": "`[[a, b, …], …]`: a matrix (`fk`, `mass_matrix`) or IK solutions, \
                    as rows.", "items": {"type": "array", "items": number}}
            ]
        }))
    }
}

impl ToSchema for Submitted {}

impl Submitted {
    /// Its shape in words, for a message saying it is not the one expected.
    pub fn describe(&self) -> String {
        match self {
            Submitted::Vector(v) => format!("an array of {} numbers", v.len()),
            Submitted::Rows(rows) => match rows.first() {
                Some(first) if rows.iter().all(|r| r.len() == first.len()) => {
                    format!("{} rows of {} numbers", rows.len(), first.len())
                }
                Some(_) => format!("{} rows of different lengths", rows.len()),
                None => "an empty array".into(),
            },
        }
    }
}

impl<'de> Deserialize<'de> for Submitted {
    // Read in one pass, straight into numbers: a batch of 10,000 submissions is most of its
    // request's text.
    fn deserialize<D: serde::Deserializer<'de>>(deserializer: D) -> Result<Self, D::Error> {
        use serde::de::{DeserializeSeed, Error, SeqAccess, Visitor};
        use std::fmt;

        /// One element of the outer array.
        enum Entry {
            Number(f64),
            Row(Vec<f64>),
        }
        /// Reads an entry; `Some(rows)` once the first entry has said whether entries are rows,
        /// so a mismatch is refused in its own place (its path names it).
        struct EntrySeed(Option<bool>);
        impl<'de> DeserializeSeed<'de> for EntrySeed {
            type Value = Entry;
            fn deserialize<D: serde::Deserializer<'de>>(self, deserializer: D) -> Result<Entry, D::Error> {
                deserializer.deserialize_any(self)
            }
        }
        impl EntrySeed {
            fn number<E: Error>(self, v: f64) -> Result<Entry, E> {
                match self.0 {
                    Some(true) => Err(E::custom("a number where the entries before it are rows")),
                    _ => Ok(Entry::Number(v)),
                }
            }
        }
        impl<'de> Visitor<'de> for EntrySeed {
            type Value = Entry;
            fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
                f.write_str(match self.0 {
                    None => "a number or a row of numbers",
                    Some(true) => "a row of numbers",
                    Some(false) => "a number",
                })
            }
            fn visit_f64<E: Error>(self, v: f64) -> Result<Entry, E> {
                self.number(v)
            }
            fn visit_i64<E: Error>(self, v: i64) -> Result<Entry, E> {
                self.number(v as f64)
            }
            fn visit_u64<E: Error>(self, v: u64) -> Result<Entry, E> {
                self.number(v as f64)
            }
            fn visit_seq<A: SeqAccess<'de>>(self, mut seq: A) -> Result<Entry, A::Error> {
                if self.0 == Some(false) {
                    return Err(A::Error::custom("a row where the entries before it are numbers"));
                }
                let mut row = Vec::with_capacity(seq.size_hint().unwrap_or(8));
                while let Some(v) = seq.next_element::<f64>()? {
                    row.push(v);
                }
                Ok(Entry::Row(row))
            }
        }
        struct SubmittedVisitor;
        impl<'de> Visitor<'de> for SubmittedVisitor {
            type Value = Submitted;
            fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
                f.write_str("an array of numbers, or of rows of numbers")
            }
            fn visit_seq<A: SeqAccess<'de>>(self, mut seq: A) -> Result<Submitted, A::Error> {
                let mut answer = match seq.next_element_seed(EntrySeed(None))? {
                    None => return Ok(Submitted::Rows(Vec::new())),
                    Some(Entry::Number(v)) => Submitted::Vector(vec![v]),
                    Some(Entry::Row(row)) => Submitted::Rows(vec![row]),
                };
                let rows = matches!(answer, Submitted::Rows(_));
                while let Some(entry) = seq.next_element_seed(EntrySeed(Some(rows)))? {
                    match (&mut answer, entry) {
                        (Submitted::Vector(v), Entry::Number(x)) => v.push(x),
                        (Submitted::Rows(r), Entry::Row(row)) => r.push(row),
                        // The seed has refused the other shape already.
                        _ => return Err(A::Error::custom("an array mixing numbers and rows")),
                    }
                }
                Ok(answer)
            }
        }
        deserializer.deserialize_seq(SubmittedVisitor)
    }
}

/// `POST /grade`: one submission (its fields at the top level) or `submissions`.
#[derive(Debug, Deserialize, ToSchema)]
#[serde(deny_unknown_fields)]
#[schema(example = json!({"kind": "fk", "q": [0.5, 1.0, -0.8, 0.2, -0.4, 0.6],
    "submitted": [[0.2674, -0.597, 0.7563, 1.0555], [0.5123, -0.5767, -0.6363, 0.3742], [0.8161, 0.5577, 0.1516, 0.7578], [0, 0, 0, 1]]}))]
pub struct GradeRequest {
    pub kind: GradeKind,
    /// Robot id; default `cobot`.
    pub robot: Option<String>,
    /// Base link; default the root link.
    pub base: Option<String>,
    /// Tip link; default the robot's default tip.
    pub tip: Option<String>,
    /// `rad` (default) or `deg`, for `q`, `qd`, `qdd`, a target's `rpy` and IK rows.
    #[serde(default)]
    #[schema(value_type = Option<AngleUnit>)]
    pub angle_unit: AngleUnit,
    pub tolerance: Option<ToleranceDto>,
    /// For `ik`: whether every reference solution must be submitted to pass (default true;
    /// with false, missing ones only lower the score).
    pub require_all: Option<bool>,
    /// For `ik`: also answer the reference solutions themselves (`reference`); default false
    /// (verdicts name the branches).
    #[serde(default)]
    pub with_reference: bool,
    /// For `id` and `gravity`: gravity in the base frame, default `[0, 0, -9.81]`.
    #[schema(schema_with = super::dynamics::gravity_schema)]
    pub gravity: Option<[f64; 3]>,
    /// For `id`, `gravity`, `mass_matrix`: a payload on the tip.
    pub payload: Option<PayloadDto>,
    /// The grader's name for a single submission (text, or a whole number).
    #[serde(default, deserialize_with = "id_text")]
    #[schema(schema_with = SubmissionId::schema)]
    pub id: Option<String>,
    /// Joint values (for `fk`, `id`, `gravity`, `mass_matrix`), in `angle_unit`.
    pub q: Option<JointValues>,
    /// Joint velocities (for `id`).
    pub qd: Option<JointValues>,
    /// Joint accelerations (for `id`).
    pub qdd: Option<JointValues>,
    /// The IK target (for `ik`), in any of `POST /ik`'s forms with a full orientation.
    pub target: Option<Target>,
    /// The answer: a 4×4 matrix as rows (`fk`), rows of joint values in `angle_unit` (`ik`),
    /// a vector (`id`, `gravity`) or an n×n matrix as rows (`mass_matrix`).
    pub submitted: Option<Submitted>,
    /// `json` (default), `gradescope` (Gradescope's `results.json`), `junit` (JUnit XML) or
    /// `csv`; without it, an `Accept` of `text/csv` or `application/xml` chooses.
    #[schema(value_type = Option<GradeFormatDto>)]
    pub format: Option<String>,
    /// A batch: one verdict per submission, in order. Each submission is an object with the
    /// single submission's fields (`id`, `q`, `qd`, `qdd`, `target`, `submitted`), read and
    /// graded on its own: one that cannot be read or graded answers its own problem; an
    /// entry that is not an object fails the request.
    #[schema(value_type = Option<Vec<SubmissionObject>>, max_items = 10000)]
    pub submissions: Option<Vec<Box<serde_json::value::RawValue>>>,
}

// Schema only: the server also reads these in any case, and `xml` for `junit`.
/// The output formats of `POST /grade`.
#[derive(ToSchema)]
#[schema(as = GradeFormat)]
#[serde(rename_all = "lowercase")]
#[allow(dead_code)]
pub enum GradeFormatDto {
    Json,
    Gradescope,
    Junit,
    Csv,
}

/// The schema of one entry of `submissions` (schema only): an object, read and graded on
/// its own.
pub struct SubmissionObject;

impl PartialSchema for SubmissionObject {
    fn schema() -> RefOr<Schema> {
        json_schema(serde_json::json!({
            "type": "object",
            "description": "A submission: the single-submission fields (`id`, `q`, `qd`, `qdd`, `target`, \
                `submitted`); each is read and graded on its own, and one that cannot be answers its own problem."
        }))
    }
}

impl ToSchema for SubmissionObject {
    fn name() -> std::borrow::Cow<'static, str> {
        "SubmissionEntry".into()
    }
}

/// One submitted IK row's verdict.
#[derive(Debug, Clone, Serialize, ToSchema)]
pub struct RowVerdictDto {
    /// Its forward kinematics reproduces the target within the tolerance.
    pub valid: bool,
    pub position_error_m: f64,
    pub rotation_error_rad: f64,
    /// Joints outside the URDF's limits even with 2π turns, by name.
    pub outside_limits: Vec<String>,
    /// The reference solution this row covers (an index into the reference set, which
    /// `"with_reference": true` answers), or null.
    pub matched: Option<usize>,
    /// The branch of the reference solution it covers.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub branch: Option<BranchDto>,
    /// An earlier row covering the same reference solution.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub duplicate_of: Option<usize>,
}

/// A reference solution no valid row covers.
#[derive(Debug, Clone, Serialize, ToSchema)]
pub struct MissingDto {
    /// Its index in the reference set.
    pub index: usize,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub branch: Option<BranchDto>,
}

/// A reference IK solution.
#[derive(Debug, Clone, Serialize, ToSchema)]
pub struct ReferenceDto {
    /// In `angle_unit`.
    pub q: Vec<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub branch: Option<BranchDto>,
}

/// A verdict; the fields present depend on the kind.
#[derive(Debug, Clone, Default, Serialize, ToSchema)]
pub struct Verdict {
    /// The submission's id, when it has one.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub id: Option<String>,
    pub pass: bool,
    /// `fk`: distance between the positions (m).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub position_error_m: Option<f64>,
    /// `fk`: angle between the orientations (rad).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub rotation_error_rad: Option<f64>,
    /// `fk`: largest entry error.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub max_element_error: Option<f64>,
    /// `fk`: whether the submitted matrix is a rigid transform.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub rigid: Option<bool>,
    /// `fk`, `id`, `gravity`, `mass_matrix`: the expected answer (rows for `fk` and
    /// `mass_matrix`, a vector for `id` and `gravity`).
    #[serde(skip_serializing_if = "Option::is_none")]
    #[schema(value_type = Option<Submitted>)]
    pub expected: Option<serde_json::Value>,
    /// `id`, `gravity`, `mass_matrix`: `|submitted − expected|` per entry (rows for the
    /// mass matrix, flattened).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub errors: Option<Vec<f64>>,
    /// `id`, `gravity`, `mass_matrix`: the largest of `errors`.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub max_error: Option<f64>,
    /// `id`, `gravity`: joints beyond the tolerance, by name; `mass_matrix`: entries as
    /// `"row,column"`.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub wrong: Option<Vec<String>>,
    /// `ik`: per submitted row.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub rows: Option<Vec<RowVerdictDto>>,
    /// `ik`: the reference solutions (every branch of the closed form, limits ignored).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub reference: Option<Vec<ReferenceDto>>,
    /// `ik`: reference solutions no valid row covers, by index and branch.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub missing: Option<Vec<MissingDto>>,
    /// `ik`: rows repeating a solution an earlier row covers.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub duplicates: Option<Vec<usize>>,
    /// `ik`: reference solutions covered / reference count; valid rows / rows without a
    /// complete reference.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub score: Option<f64>,
    /// `ik`: whether a closed form gives the complete solution set (else validity alone
    /// decides).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub complete_reference: Option<bool>,
    /// What is wrong, in plain words (`fk`: rigidity defects and the slip that explains the
    /// answer; `ik`: how the verdict was reached).
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub findings: Vec<String>,
}

/// One item of `results`: a verdict, or the submission's own problem.
#[derive(Debug, Clone, Serialize, ToSchema)]
#[serde(untagged)]
pub enum GradeItem {
    Verdict(Verdict),
    Error {
        #[serde(skip_serializing_if = "Option::is_none")]
        id: Option<String>,
        #[serde(flatten)]
        error: ItemError,
    },
}

/// The tolerances used, in full.
#[derive(Debug, Clone, Copy, Serialize, ToSchema)]
pub struct ToleranceUsed {
    pub position_m: f64,
    pub rotation_rad: f64,
    pub torque: f64,
    pub relative: f64,
}

/// `POST /grade` answer: what was graded against (to reproduce it), and the verdict (for
/// one submission) or `results` (for `submissions`).
#[derive(Debug, Clone, Serialize)]
pub struct GradeResponse {
    pub kind: GradeKind,
    pub robot: String,
    pub base: Arc<str>,
    pub tip: Arc<str>,
    pub joints: Arc<[Arc<str>]>,
    pub angle_unit: AngleUnit,
    pub tolerance: ToleranceUsed,
    /// The closed-form family the IK reference comes from, if any.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub family: Option<&'static str>,
    /// The service's version: the same version grades the same way.
    pub service_version: &'static str,
    #[serde(flatten, skip_serializing_if = "Option::is_none")]
    pub verdict: Option<Verdict>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub results: Option<Vec<GradeItem>>,
}

// Schema only: the fields of `GradeResponse` but the verdict and `results`.
/// What every JSON answer of `POST /grade` states, so that a grade can be reproduced.
#[derive(ToSchema)]
#[allow(dead_code)]
pub struct GradeContext {
    kind: GradeKind,
    robot: String,
    base: String,
    tip: String,
    joints: Vec<String>,
    angle_unit: AngleUnit,
    tolerance: ToleranceUsed,
    /// The closed-form family the IK reference comes from, if any.
    family: Option<String>,
    /// The service's version: the same version grades the same way.
    service_version: String,
}

// Schema only.
/// The answer to a batch: `results`, one per submission.
#[derive(ToSchema)]
#[allow(dead_code)]
pub struct GradeResults {
    /// One item per submission, in order: its verdict, or its own problem.
    results: Vec<GradeItem>,
}

// Schema only: `grade_formats` writes it.
/// Gradescope's `results.json` (`"format": "gradescope"`).
#[derive(ToSchema)]
#[allow(dead_code)]
pub struct GradescopeResults {
    /// The sum of the tests' scores.
    score: f64,
    /// One test per submission, each worth 1 point.
    tests: Vec<GradescopeTest>,
}

// Schema only.
/// One Gradescope test: a submission.
#[derive(ToSchema)]
#[allow(dead_code)]
pub struct GradescopeTest {
    name: String,
    /// 0 to 1.
    score: f64,
    max_score: f64,
    /// The verdict in plain words.
    output: String,
    #[schema(value_type = GradescopeVisibility)]
    visibility: String,
}

// Schema only.
/// Who sees a Gradescope test.
#[derive(ToSchema)]
#[serde(rename_all = "lowercase")]
#[allow(dead_code)]
pub enum GradescopeVisibility {
    Visible,
}

/// Three shapes that never overlap: one verdict (with `pass`), a batch (with `results`), and
/// Gradescope's `results.json` (with `tests`).
impl PartialSchema for GradeResponse {
    fn schema() -> RefOr<Schema> {
        let context = serde_json::json!({"$ref": "#/components/schemas/GradeContext"});
        json_schema(serde_json::json!({
            "description": "`POST /grade` answer: what was graded against (to reproduce it), and the verdict (for one \
                submission) or `results` (for `submissions`); with `\"format\": \"gradescope\"`, Gradescope's \
                `results.json`.",
            "oneOf": [
                {"allOf": [context, {"$ref": "#/components/schemas/Verdict"}],
                    "description": "One submission: its verdict."},
                {"allOf": [context, {"$ref": "#/components/schemas/GradeResults"}],
                    "description": "`submissions`: one verdict or problem each."},
                {"$ref": "#/components/schemas/GradescopeResults"}
            ]
        }))
    }
}

impl ToSchema for GradeResponse {
    fn schemas(schemas: &mut Vec<(String, RefOr<Schema>)>) {
        fn add<T: ToSchema>(schemas: &mut Vec<(String, RefOr<Schema>)>) {
            schemas.push((T::name().into(), T::schema()));
            T::schemas(schemas);
        }
        add::<GradeContext>(schemas);
        add::<Verdict>(schemas);
        add::<GradeResults>(schemas);
        add::<GradescopeResults>(schemas);
    }
}

impl GradeResponse {
    /// Whether every submission was graded and passed.
    pub fn all_pass(&self) -> bool {
        self.verdict.as_ref().is_some_and(|v| v.pass)
            || self.results.as_ref().is_some_and(|results| {
                results
                    .iter()
                    .all(|item| matches!(item, GradeItem::Verdict(v) if v.pass))
            })
    }
}

/// `POST /exercises`: a reproducible set of questions.
#[derive(Debug, Deserialize, ToSchema)]
#[serde(deny_unknown_fields)]
#[schema(example = json!({"kind": "ik", "count": 4, "seed": 42, "include": ["generic", "singular"], "with_answers": true}))]
pub struct ExercisesRequest {
    /// Robot id; default `cobot`.
    pub robot: Option<String>,
    pub base: Option<String>,
    pub tip: Option<String>,
    /// `fk`, `ik` or `id`.
    #[schema(value_type = ExerciseKind)]
    pub kind: String,
    /// How many, 1 to 1000.
    #[serde(deserialize_with = "whole::count")]
    #[schema(minimum = 1, maximum = 1000)]
    pub count: usize,
    /// The seed: the same seed, robot, chain, kind and categories give the same set.
    #[serde(deserialize_with = "whole::seed")]
    #[schema(schema_with = whole::seed_schema)]
    pub seed: u64,
    /// Categories, cycled through in order: `generic` (default), `near_singular`,
    /// `singular`, `unreachable` (IK only), `boundary`.
    #[schema(value_type = Option<Vec<ExerciseCategory>>, min_items = 1)]
    pub include: Option<Vec<String>>,
    /// Also answer each exercise (for the grader).
    #[serde(default)]
    pub with_answers: bool,
    /// `rad` (default) or `deg`, for the questions' joint values and the answers.
    #[serde(default)]
    #[schema(value_type = Option<AngleUnit>)]
    pub angle_unit: AngleUnit,
}

// Schema only: `kind` is read as text.
/// What an exercise set asks.
#[derive(ToSchema)]
#[serde(rename_all = "lowercase")]
#[allow(dead_code)]
pub enum ExerciseKind {
    Fk,
    Ik,
    Id,
}

// Schema only: categories are read as text.
/// A category of exercises; `unreachable` is for `ik` only.
#[derive(ToSchema)]
#[serde(rename_all = "snake_case")]
#[allow(dead_code)]
pub enum ExerciseCategory {
    Generic,
    NearSingular,
    Singular,
    Unreachable,
    Boundary,
}

/// One exercise.
#[derive(Debug, Clone, Serialize, ToSchema)]
pub struct Exercise {
    /// Stable: `{kind}-{seed}-{index}`.
    pub id: String,
    pub category: &'static str,
    /// `fk`, `id`: the joint values.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub q: Option<Vec<f64>>,
    /// `id`: velocities and accelerations.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub qd: Option<Vec<f64>>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub qdd: Option<Vec<f64>>,
    /// `ik`: the target, a 4×4 as rows.
    #[serde(skip_serializing_if = "Option::is_none")]
    #[schema(value_type = Option<Matrix4Schema>)]
    pub target: Option<[[f64; 4]; 4]>,
    /// With `with_answers`: the 4×4 (`fk`, rows), every solution (`ik`, rows, none for an
    /// unreachable target), the torques (`id`, a vector).
    #[serde(skip_serializing_if = "Option::is_none")]
    #[schema(value_type = Option<Submitted>)]
    pub answer: Option<serde_json::Value>,
}

impl Exercise {
    /// Whether every number is finite: JSON would write the others as `null` (in an answer,
    /// which holds numbers only, a `null` is one of them).
    pub fn is_finite(&self) -> bool {
        fn no_null(v: &serde_json::Value) -> bool {
            match v {
                serde_json::Value::Null => false,
                serde_json::Value::Array(items) => items.iter().all(no_null),
                _ => true,
            }
        }
        let finite = |v: &Vec<f64>| v.iter().all(|x| x.is_finite());
        self.q.as_ref().is_none_or(finite)
            && self.qd.as_ref().is_none_or(finite)
            && self.qdd.as_ref().is_none_or(finite)
            && self.target.is_none_or(|t| t.iter().flatten().all(|x| x.is_finite()))
            && self.answer.as_ref().is_none_or(no_null)
    }
}

/// `POST /exercises` answer.
#[derive(Debug, Clone, Serialize, ToSchema)]
pub struct ExercisesResponse {
    pub robot: String,
    #[schema(value_type = String)]
    pub base: Arc<str>,
    #[schema(value_type = String)]
    pub tip: Arc<str>,
    #[schema(value_type = Vec<String>)]
    pub joints: Arc<[Arc<str>]>,
    pub kind: String,
    #[schema(schema_with = whole::seed_schema)]
    pub seed: u64,
    pub angle_unit: AngleUnit,
    pub service_version: &'static str,
    pub exercises: Vec<Exercise>,
    /// How the answers were made, where it matters (a chain without a closed form).
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub notes: Vec<String>,
}
