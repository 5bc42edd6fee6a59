//! `POST /grade`: a student's answer (or a batch of them) against the service's own.

use serde::{Deserialize, Serialize};
use utoipa::ToSchema;

use super::batch::ItemError;
use super::dynamics::PayloadDto;
use super::ik::BranchDto;
use super::input::{JointValues, Target};
use super::AngleUnit;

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
    /// Position error (m), for `fk` and `ik`.
    pub position_m: Option<f64>,
    /// Rotation error (rad), for `fk` and `ik`.
    pub rotation_rad: Option<f64>,
    /// Error per entry (N·m, N, or kg·m² for the mass matrix), for `id`, `gravity`,
    /// `mass_matrix`; default 1e-3.
    pub torque: Option<f64>,
    /// Relative error per entry, for `id`, `gravity`, `mass_matrix`: an entry passes when
    /// `|submitted − expected| ≤ torque + relative·|expected|` (numpy's `isclose`); default
    /// 1e-3, so 75.8812 N·m written as 75.88 passes. 0 makes `torque` alone decide.
    pub relative: Option<f64>,
}

/// One submission: the question (`q`, `qd`, `qdd` or `target`) and the answer (`submitted`).
#[derive(Debug, Deserialize, ToSchema)]
#[serde(deny_unknown_fields)]
pub struct Submission {
    /// The grader's name for it (a student id), echoed in the verdict. A whole number is
    /// taken as its decimal text.
    #[serde(default, deserialize_with = "id_text")]
    #[schema(value_type = Option<String>)]
    pub id: Option<String>,
    /// Joint values (for `fk`, `id`, `gravity`, `mass_matrix`), in `angle_unit`.
    #[schema(value_type = Option<Vec<f64>>)]
    pub q: Option<JointValues>,
    /// Joint velocities (for `id`).
    #[schema(value_type = Option<Vec<f64>>)]
    pub qd: Option<JointValues>,
    /// Joint accelerations (for `id`).
    #[schema(value_type = Option<Vec<f64>>)]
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
        fn visit_unit<E: serde::de::Error>(self) -> Result<Self::Value, E> {
            Ok(None)
        }
    }
    deserializer.deserialize_any(IdVisitor)
}

/// A submitted answer as sent: numbers, or rows of numbers. Which one a kind needs, and its
/// size, is checked against the chain.
#[derive(Debug, Clone, PartialEq, ToSchema)]
#[serde(untagged)]
pub enum Submitted {
    /// `[a, b, …]`: a vector (`id`, `gravity`), or one IK solution.
    Vector(Vec<f64>),
    /// `[[a, b, …], …]`: a matrix (`fk`, `mass_matrix`) or IK solutions, as rows.
    Rows(Vec<Vec<f64>>),
}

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
    pub gravity: Option<[f64; 3]>,
    /// For `id`, `gravity`, `mass_matrix`: a payload on the tip.
    pub payload: Option<PayloadDto>,
    /// The grader's name for a single submission (text, or a whole number).
    #[serde(default, deserialize_with = "id_text")]
    #[schema(value_type = Option<String>)]
    pub id: Option<String>,
    #[schema(value_type = Option<Vec<f64>>)]
    pub q: Option<JointValues>,
    #[schema(value_type = Option<Vec<f64>>)]
    pub qd: Option<JointValues>,
    #[schema(value_type = Option<Vec<f64>>)]
    pub qdd: Option<JointValues>,
    pub target: Option<Target>,
    pub submitted: Option<Submitted>,
    /// `json` (default), `gradescope` (Gradescope's `results.json`), `junit` (JUnit XML) or
    /// `csv`; without it, an `Accept` of `text/csv` or `application/xml` chooses.
    pub format: Option<String>,
    /// A batch: one verdict per submission, in order, each with its own errors.
    #[schema(value_type = Option<Vec<Submission>>, max_items = 10000)]
    pub submissions: Option<Vec<Box<serde_json::value::RawValue>>>,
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
    /// `fk`, `id`, `gravity`, `mass_matrix`: the expected answer.
    #[serde(skip_serializing_if = "Option::is_none")]
    #[schema(value_type = Option<Object>)]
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
#[derive(Debug, Clone, Serialize, ToSchema)]
pub struct GradeResponse {
    pub kind: GradeKind,
    pub robot: String,
    pub base: String,
    pub tip: String,
    pub joints: Vec<String>,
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
    pub kind: String,
    /// How many, 1 to 1000.
    pub count: usize,
    /// The seed: the same seed, robot, chain, kind and categories give the same set.
    pub seed: u64,
    /// Categories, cycled through in order: `generic` (default), `near_singular`,
    /// `singular`, `unreachable` (IK), `boundary`.
    pub include: Option<Vec<String>>,
    /// Also answer each exercise (for the grader).
    #[serde(default)]
    pub with_answers: bool,
    /// `rad` (default) or `deg`, for the questions' joint values and the answers.
    #[serde(default)]
    pub angle_unit: AngleUnit,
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
    #[schema(value_type = Option<Vec<Vec<f64>>>)]
    pub target: Option<[[f64; 4]; 4]>,
    /// With `with_answers`: the 4×4 (`fk`), every solution (`ik`), the torques (`id`).
    #[serde(skip_serializing_if = "Option::is_none")]
    #[schema(value_type = Option<Object>)]
    pub answer: Option<serde_json::Value>,
}

/// `POST /exercises` answer.
#[derive(Debug, Clone, Serialize, ToSchema)]
pub struct ExercisesResponse {
    pub robot: String,
    pub base: String,
    pub tip: String,
    pub joints: Vec<String>,
    pub kind: String,
    pub seed: u64,
    pub angle_unit: AngleUnit,
    pub service_version: &'static str,
    pub exercises: Vec<Exercise>,
    /// How the answers were made, where it matters (a chain without a closed form).
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub notes: Vec<String>,
}
