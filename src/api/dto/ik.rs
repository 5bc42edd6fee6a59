//! `POST /ik`, and the IK part of a chain's summary.

use std::borrow::Cow;
use std::sync::Arc;

use serde::{Deserialize, Serialize, Serializer};
use utoipa::openapi::schema::Schema;
use utoipa::openapi::RefOr;
use utoipa::ToSchema;

use super::batch::ItemError;
use super::input::{JointValues, Target};
use super::{whole, AngleUnit};
use crate::kinematics::ik::{BranchLabels, IkAnswer, IkSolution, JointVector, MissingBranch, OutsideLimits, Solver};
use crate::kinematics::prepared::ChainNames;
use crate::kinematics::{Chain, PreparedChain};
use crate::model::Robot;

/// What to do with IK solutions outside the joint limits.
#[derive(Debug, Clone, Copy, Deserialize, ToSchema, Default, PartialEq, Eq)]
#[serde(rename_all = "lowercase")]
pub enum LimitsModeDto {
    /// Return them with `within_limits: false`.
    #[default]
    Flag,
    /// Drop them (and move the others by 2π into the limits where needed).
    Enforce,
}

/// How to solve: `auto` (default: the closed form where one applies, else numeric),
/// `analytic` (the closed form only, else 422) or `numeric`.
#[derive(Debug, Clone, Copy, Deserialize, ToSchema, Default, PartialEq, Eq)]
#[serde(rename_all = "lowercase")]
pub enum MethodDto {
    #[default]
    Auto,
    Analytic,
    Numeric,
}

/// `POST /ik`: give exactly one of `target` and `targets`.
#[derive(Debug, Clone, Deserialize, ToSchema)]
#[serde(deny_unknown_fields)]
#[schema(example = json!({"robot": "cobot", "target": [[0.2674, -0.597, 0.7563, 1.0555], [0.5123, -0.5767, -0.6363, 0.3742], [0.8161, 0.5577, 0.1516, 0.7578], [0.0, 0.0, 0.0, 1.0]]}))]
pub struct IkRequest {
    /// Robot id (from `POST /robots` or `GET /robots`); default `cobot`.
    pub robot: Option<String>,
    /// The tip pose in the base frame.
    pub target: Option<Target>,
    /// A batch of targets, each answered on its own (see `results`); a target of the wrong
    /// shape fails the request. A single 4×4 matrix is accepted as one target.
    #[schema(value_type = Option<TargetsSchema>)]
    pub targets: Option<crate::api::batch::Entries>,
    /// Base link; default the root link.
    pub base: Option<String>,
    /// Tip link; default the robot's default tip.
    pub tip: Option<String>,
    /// Joint values to stay near (in `angle_unit`): each angle is moved by multiples of 2π
    /// toward the seed where the limits allow, and joints left free by a singularity take
    /// the seed's value.
    pub seed: Option<JointValues>,
    /// `flag` (default) or `enforce`.
    #[serde(default)]
    pub limits: LimitsModeDto,
    /// `rad` (default) or `deg`, for `seed`, a target's `rpy` and the returned solutions.
    #[serde(default)]
    #[schema(value_type = Option<AngleUnit>)]
    pub angle_unit: AngleUnit,
    /// `auto` (default), `analytic` or `numeric`.
    #[serde(default)]
    pub method: MethodDto,
    /// Numeric method: most distinct solutions returned (1 to 64, default 8).
    #[serde(default, deserialize_with = "whole::max_solutions_opt")]
    #[schema(minimum = 1, maximum = 64)]
    pub max_solutions: Option<usize>,
    /// Numeric method: weights of the position error (per m) and the rotation error (per
    /// rad) in the least squares. They decide which compromise `least_squares` is for a target
    /// no configuration meets (e.g. a full pose for a 5-joint arm); exact solutions meet both
    /// tolerances whatever the weights. Default: rotation 1, position 3 over the chain's length.
    pub weights: Option<WeightsDto>,
    /// Numeric method: tolerances and budgets, each optional.
    pub numeric: Option<NumericOptionsDto>,
    /// Whether each solution comes with its `details` (branch, limits, singularity, FK
    /// residual). Default `true`; `false` leaves them out, and a batch's answer is then about
    /// 40% of the size. Every solution is checked by FK either way.
    #[serde(default = "yes")]
    #[schema(default = true)]
    pub details: bool,
}

fn yes() -> bool {
    true
}

/// The schema of `targets`: a list of targets, or one 4×4 matrix (schema only).
pub struct TargetsSchema;

impl utoipa::PartialSchema for TargetsSchema {
    fn schema() -> RefOr<Schema> {
        let mut matrix = super::matrix4_json();
        matrix["description"] = serde_json::json!("One 4×4 matrix: one target (MATLAB's shape for a batch of one).");
        super::json_schema(serde_json::json!({
            "description": "Targets, each in any of `target`'s forms; or one 4×4 matrix, one target.",
            "anyOf": [
                {"type": "array", "maxItems": super::input::MAX_BATCH_DOCUMENTED,
                    "items": {"$ref": "#/components/schemas/Target"}},
                matrix
            ]
        }))
    }
}

impl ToSchema for TargetsSchema {
    fn name() -> std::borrow::Cow<'static, str> {
        "Targets".into()
    }

    fn schemas(schemas: &mut Vec<(String, RefOr<Schema>)>) {
        schemas.push((Target::name().into(), <Target as utoipa::PartialSchema>::schema()));
        <Target as ToSchema>::schemas(schemas);
    }
}

/// Options of the numeric method (defaults in brackets).
#[derive(Debug, Clone, Copy, Default, Deserialize, ToSchema)]
#[serde(deny_unknown_fields)]
#[schema(example = json!({"tolerance": 1e-10, "attempts": 64, "time_budget_ms": 20}))]
pub struct NumericOptionsDto {
    /// Convergence: position error (m) and rotation error (rad) both at most this, 1e-12 to
    /// 1e-3 [1e-10].
    #[schema(minimum = 1e-12, maximum = 1e-3)]
    pub tolerance: Option<f64>,
    /// Steps per attempt, 1 to 1000 [200].
    #[serde(default, deserialize_with = "whole::max_iterations_opt")]
    #[schema(minimum = 1, maximum = 1000)]
    pub max_iterations: Option<usize>,
    /// Starts: the seed, then restarts drawn by a generator seeded from the request, 1 to
    /// 256 [64].
    #[serde(default, deserialize_with = "whole::attempts_opt")]
    #[schema(minimum = 1, maximum = 256)]
    pub attempts: Option<usize>,
    /// No restart starts after this, in ms: 1 to the server's cap (`--ik-max-time-budget-ms`,
    /// default 1000, the maximum stated here) [the server's `--ik-time-budget-ms`, default 20].
    #[serde(default, deserialize_with = "whole::milliseconds_opt")]
    #[schema(minimum = 1, maximum = 1000)]
    pub time_budget_ms: Option<u64>,
}

/// Weights of the numeric least squares (both positive, position over rotation from 1e-6 to
/// 1e6).
#[derive(Debug, Clone, Copy, Deserialize, ToSchema)]
#[serde(deny_unknown_fields, try_from = "serde_json::Map<String, serde_json::Value>")]
#[schema(example = json!({"position": 10.0, "rotation": 1.0}))]
pub struct WeightsDto {
    /// Per metre of position error.
    #[schema(exclusive_minimum = 0)]
    pub position: f64,
    /// Per radian of rotation error.
    #[schema(exclusive_minimum = 0)]
    pub rotation: f64,
}

/// The fields of [`WeightsDto`], read from an object only (serde would take an array too,
/// where the order is a guess).
#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct WeightsFields {
    position: f64,
    rotation: f64,
}

impl TryFrom<serde_json::Map<String, serde_json::Value>> for WeightsDto {
    type Error = String;

    fn try_from(object: serde_json::Map<String, serde_json::Value>) -> Result<Self, String> {
        let WeightsFields { position, rotation } = serde_json::from_value(serde_json::Value::Object(object))
            .map_err(|e| format!("give {{\"position\": per m, \"rotation\": per rad}}: {e}").replace('`', "\""))?;
        Ok(WeightsDto { position, rotation })
    }
}

/// The closest configuration to a target no configuration meets: not a solution.
#[derive(Debug, Clone, Serialize, ToSchema)]
pub struct LeastSquaresDto {
    /// Joint values (in `angle_unit`; m for prismatic joints), within the limits.
    pub q: Vec<f64>,
    /// How far it is from the target.
    pub residual: ResidualDto,
}

/// A solution's branch: labels as the solver family defines them, in its order (keys are
/// written in that order). For UR-style arms (`three_parallel_two_intersecting`):
/// `shoulder` (`front`/`back`: the wrist centre lies on the side the upper arm points to at
/// q = 0, or not), `wrist` (`positive` when sin q5 ≥ 0, measured from the wrist singularity)
/// and `elbow` (`positive` when sin q3 ≥ 0, measured from full stretch). For spherical-wrist
/// arms (`spherical_wrist*`): `shoulder` (`front`/`back`: the wrist centre on the side of the
/// plane through axis 1 and axis 2's direction that it is on at q = 0, or not), `elbow`
/// (`up`/`down`: sin(q3 − q3 at full stretch) with the sign it has at q = 0, or not) and
/// `wrist` (`no_flip`/`flip`: sin(q5 − q5 at the wrist singularity) ≥ 0, or not).
#[derive(Debug, Clone, Copy, ToSchema)]
#[schema(value_type = std::collections::HashMap<String, String>, example = json!({"shoulder": "front", "wrist": "positive", "elbow": "positive"}))]
pub struct BranchDto(pub BranchLabels);

impl Serialize for BranchDto {
    fn serialize<S: Serializer>(&self, serializer: S) -> Result<S::Ok, S::Error> {
        serializer.collect_map(self.0.iter().copied())
    }
}

/// How far the FK of a solution is from the target.
#[derive(Debug, Clone, Serialize, ToSchema)]
pub struct ResidualDto {
    /// Distance between the positions (m).
    pub position_m: f64,
    /// Angle between the orientations (rad, whatever the `angle_unit`).
    pub rotation_rad: f64,
}

impl ResidualDto {
    /// What a solution without a computed residual reports.
    pub const ZERO: ResidualDto = ResidualDto {
        position_m: 0.0,
        rotation_rad: 0.0,
    };
}

impl From<crate::kinematics::ik::Residual> for ResidualDto {
    fn from(r: crate::kinematics::ik::Residual) -> Self {
        ResidualDto {
            position_m: r.position_m,
            rotation_rad: r.rotation_rad,
        }
    }
}

/// Quality of one solution.
#[derive(Debug, Clone, Serialize, ToSchema)]
pub struct IkDetail {
    /// The branch, for families that have branches.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub branch: Option<BranchDto>,
    /// Whether every joint (up to multiples of 2π) is within its URDF limits.
    pub within_limits: bool,
    /// When not: the joints outside, by name.
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub outside_limits: Vec<String>,
    /// `null`, or the kind of singularity (for UR-style arms `"wrist"`, `"shoulder"` or
    /// `"elbow"`).
    #[schema(value_type = Option<String>, example = json!(null))]
    pub singular: Option<&'static str>,
    pub residual: ResidualDto,
}

/// A branch of the family's full set that the answer lacks, and why.
#[derive(Debug, Clone, Serialize, ToSchema)]
pub struct MissingBranchDto {
    pub branch: BranchDto,
    /// Plain words with the numbers behind them.
    #[schema(
        example = "the target is out of reach: the elbow cannot reach, the wrist centre is 0.8298 m from the shoulder, beyond a2 + a3 = 0.8173 m"
    )]
    pub reason: String,
}

// The service writes this form's bytes from an `IkOutcome` without building one (the doc
// comment below is the OpenAPI document's description).
/// Solutions for one target.
#[derive(Debug, Clone, Serialize, ToSchema)]
pub struct IkResult {
    /// In `results`: the method that solved this target (`numeric` for a partial target in a
    /// batch otherwise solved in closed form).
    #[serde(skip_serializing_if = "Option::is_none")]
    #[schema(example = "analytic")]
    pub method: Option<&'static str>,
    /// In `results`, numeric method: how many starts were tried.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub attempts: Option<usize>,
    /// In `results`, numeric method: whether the time budget stopped the restarts.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub budget_exhausted: Option<bool>,
    /// Joint vectors (in `angle_unit`; m for prismatic joints), base to tip, in branch order.
    #[schema(value_type = Vec<Vec<f64>>)]
    pub solutions: Vec<JointVector>,
    /// One entry per solution (absent with `"details": false`).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub details: Option<Vec<IkDetail>>,
    /// Why there is no solution (only when `solutions` is empty).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub reason: Option<String>,
    /// Branches of the family's full set that are absent, each with the reason.
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub missing: Vec<MissingBranchDto>,
    /// Numeric method, no solution: the closest configuration found (the least-squares best),
    /// flagged by being here and not in `solutions`.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub least_squares: Option<LeastSquaresDto>,
}

impl IkResult {
    /// The wire form of `outcome` in `form`.
    pub fn new(outcome: &IkOutcome, form: IkWireForm<'_>) -> Self {
        let answer = &outcome.answer;
        let numeric = outcome.numeric.as_ref();
        IkResult {
            method: Some(outcome.method),
            attempts: numeric.map(|n| n.attempts),
            budget_exhausted: numeric.map(|n| n.budget_exhausted),
            solutions: answer.solutions.iter().map(|s| form.q(&s.q)).collect(),
            details: form
                .details
                .then(|| answer.solutions.iter().map(|s| form.detail(s)).collect()),
            reason: answer.reason.clone(),
            missing: answer
                .missing
                .iter()
                .map(|m| MissingBranchDto {
                    branch: BranchDto(m.branch),
                    reason: form.missing_reason(m).into_owned(),
                })
                .collect(),
            least_squares: numeric.and_then(|n| form.least_squares(n.closest.as_ref())),
        }
    }
}

/// What a numeric solve tells beyond its answer.
#[derive(Debug, Clone)]
pub struct NumericRun {
    /// Starts tried: the seed, then restarts.
    pub attempts: usize,
    /// Whether the time budget stopped the restarts.
    pub budget_exhausted: bool,
    /// No solution: the closest configuration found, with its residual.
    pub closest: Option<IkSolution>,
}

/// One target's answer as the solver gave it (radians), and the method that found it.
/// Answers are written from it directly ([`super::write::ik_outcome`]) rather than through
/// an [`IkResult`], which is the same answer as a value: what the OpenAPI document
/// describes, and what tests compare the writer's bytes with.
#[derive(Debug, Clone)]
pub struct IkOutcome {
    /// `analytic` or `numeric`.
    pub method: &'static str,
    pub answer: IkAnswer,
    /// For the numeric method.
    pub numeric: Option<NumericRun>,
}

/// What the wire form of an [`IkOutcome`] needs besides it.
#[derive(Debug, Clone, Copy)]
pub struct IkWireForm<'a> {
    /// The robot, for the names of joints outside their limits.
    pub robot: &'a Robot,
    /// The chain solved: its limits, and which of its joints rotate.
    pub chain: &'a Chain,
    /// The unit of the answer's angles.
    pub unit: AngleUnit,
    /// Whether each solution's details are included.
    pub details: bool,
}

impl IkWireForm<'_> {
    /// Joint values `q` (rad) in the answer's unit.
    pub fn q(&self, q: &[f64]) -> JointVector {
        let mut q = JointVector::from_slice(q);
        self.unit.q_from_rad(self.chain, &mut q);
        q
    }

    /// A solution's details.
    pub fn detail(&self, s: &IkSolution) -> IkDetail {
        IkDetail {
            branch: s.branch.map(BranchDto),
            within_limits: s.within_limits,
            outside_limits: if s.within_limits {
                Vec::new()
            } else {
                self.outside_limits(&s.q)
            },
            singular: s.singular,
            residual: s.residual.map_or(ResidualDto::ZERO, ResidualDto::from),
        }
    }

    /// The joints of `q` (rad) outside their limits even with turns of 2π, by name.
    pub fn outside_limits(&self, q: &[f64]) -> Vec<String> {
        crate::kinematics::ik::joints_outside_limits(self.chain, q)
            .into_iter()
            .map(|i| crate::api::error::clip(&self.robot.joints[self.chain.joints[i]].name, 80))
            .collect()
    }

    /// Why a branch is missing: the solver's words, or the joint outside its limits named
    /// with its value in the answer's unit.
    pub fn missing_reason<'m>(&self, m: &'m MissingBranch) -> Cow<'m, str> {
        match m.outside_limits {
            Some(outside) => Cow::Owned(outside_limits_reason(self.robot, self.chain, self.unit, outside)),
            None => Cow::Borrowed(&m.reason),
        }
    }

    /// The closest configuration of a numeric answer without solutions, when it has one
    /// with a residual.
    pub fn least_squares(&self, closest: Option<&IkSolution>) -> Option<LeastSquaresDto> {
        closest.and_then(|c| {
            Some(LeastSquaresDto {
                residual: c.residual?.into(),
                q: self.q(&c.q).into_vec(),
            })
        })
    }
}

/// Why a branch was dropped by `"limits": "enforce"`, with the joint's name, in `unit`.
fn outside_limits_reason(robot: &Robot, chain: &Chain, unit: AngleUnit, o: OutsideLimits) -> String {
    let name = crate::api::error::clip(&robot.joints[chain.joints[o.index]].name, 80);
    let (scale, unit_name, turn) = match (chain.rotational[o.index], unit) {
        (false, _) => (1.0, "m", ""),
        (true, AngleUnit::Rad) => (1.0, "rad", " even with 2π turns"),
        (true, AngleUnit::Deg) => (1f64.to_degrees(), "deg", " even with 360° turns"),
    };
    format!(
        "outside the joint limits: joint '{name}' (q[{}]) would be {:.4} {unit_name}, outside [{:.4}, {:.4}] {unit_name}{turn}",
        o.index,
        o.value * scale,
        o.lower * scale,
        o.upper * scale
    )
}

/// One item of `results`: the solutions, or the item's own problem.
#[derive(Debug, Clone, Serialize, ToSchema)]
#[serde(untagged)]
pub enum IkItem {
    Result(IkResult),
    Error(ItemError),
}

/// An item of `results` as it is written: [`IkItem`]'s bytes, from the outcome.
#[derive(Debug)]
#[expect(
    clippy::large_enum_variant,
    reason = "each item is made and written at once, one at a time: a box would be an allocation per target"
)]
pub enum IkBatchItem<'a> {
    Result(IkOutcome, IkWireForm<'a>),
    Error(ItemError),
}

impl<'a> crate::api::batch::BatchItem<(IkOutcome, IkWireForm<'a>)> for IkBatchItem<'a> {
    fn ok((outcome, form): (IkOutcome, IkWireForm<'a>)) -> Self {
        IkBatchItem::Result(outcome, form)
    }
    fn failed(error: ItemError) -> Self {
        IkBatchItem::Error(error)
    }
    fn write_json(&self, out: &mut Vec<u8>) -> serde_json::Result<()> {
        match self {
            IkBatchItem::Result(outcome, form) => super::write::ik_outcome(out, outcome, *form),
            IkBatchItem::Error(e) => serde_json::to_writer(out, e),
        }
    }
}

/// `POST /ik` answer. For `target` the fields `solutions`, `details` (with `reason` and
/// `missing`) are present; for `targets`, `results`.
#[derive(Debug, Clone, Serialize, ToSchema)]
pub struct IkResponse {
    pub robot: String,
    #[schema(value_type = String)]
    pub base: Arc<str>,
    #[schema(value_type = String)]
    pub tip: Arc<str>,
    /// Names of the joints of each solution, base to tip.
    #[schema(value_type = Vec<String>)]
    pub joints: Arc<[Arc<str>]>,
    /// `analytic` or `numeric`. For `targets`, the method of full poses; each item of
    /// `results` names the method that solved it (partial targets are always numeric).
    #[schema(example = "analytic")]
    pub method: &'static str,
    /// The closed form's geometry family; `null` for the numeric method.
    #[schema(example = "three_parallel_two_intersecting")]
    pub family: Option<&'static str>,
    /// Numeric method, single target: how many starts (the seed, then restarts) were tried.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub attempts: Option<usize>,
    /// Numeric method, single target: whether the time budget (`--ik-time-budget-ms`) stopped the restarts.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub budget_exhausted: Option<bool>,
    /// The unit of the solutions' angles.
    pub angle_unit: AngleUnit,
    /// For `target`: the joint vectors, in branch order.
    #[serde(skip_serializing_if = "Option::is_none")]
    #[schema(value_type = Option<Vec<Vec<f64>>>)]
    pub solutions: Option<Vec<JointVector>>,
    /// For `target`: one entry per solution.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub details: Option<Vec<IkDetail>>,
    /// For `target`: why there is no solution (only when `solutions` is empty).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub reason: Option<String>,
    /// For `target`: branches of the family's full set that are absent, with the reason.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub missing: Option<Vec<MissingBranchDto>>,
    /// For `target`, numeric method, no solution: the closest configuration found.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub least_squares: Option<LeastSquaresDto>,
    /// For `targets`: one item per target, in order; a target that cannot be answered has
    /// `{"index", "error"}` instead.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub results: Option<Vec<IkItem>>,
    /// Things worth knowing, e.g. an RPY that looks like degrees sent as radians.
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub warnings: Vec<String>,
    /// `robot`, `base`, `tip` and `joints` as the direct writer writes them, kept with the
    /// chain; not a field of the answer.
    #[serde(skip)]
    pub head: Option<Arc<super::write::ChainHead>>,
}

impl IkResponse {
    /// An answer naming the robot, chain and solver, without solutions yet.
    pub fn new(
        id: &str,
        chain: &PreparedChain,
        (method, family): (&'static str, Option<&'static str>),
        angle_unit: AngleUnit,
    ) -> Self {
        IkResponse::named(
            id.to_string(),
            chain.names().clone(),
            (method, family),
            angle_unit,
            super::write::chain_head(id, chain),
        )
    }

    /// [`IkResponse::new`] from the names themselves, and the writer's head of them if any.
    pub(crate) fn named(
        robot: String,
        ChainNames { base, tip, joints }: ChainNames,
        (method, family): (&'static str, Option<&'static str>),
        angle_unit: AngleUnit,
        head: Option<Arc<super::write::ChainHead>>,
    ) -> Self {
        IkResponse {
            robot,
            base,
            tip,
            joints,
            method,
            family,
            attempts: None,
            budget_exhausted: None,
            angle_unit,
            solutions: None,
            details: None,
            reason: None,
            missing: None,
            least_squares: None,
            results: None,
            warnings: Vec::new(),
            head,
        }
    }

    /// Sets the single target's answer (the answer [`super::write::ik_response`] writes).
    pub fn set_single(&mut self, result: IkResult) {
        self.solutions = Some(result.solutions);
        self.details = result.details;
        self.reason = result.reason;
        self.missing = Some(result.missing);
        self.least_squares = result.least_squares;
        self.attempts = result.attempts;
        self.budget_exhausted = result.budget_exhausted;
    }
}

/// The course's parameters of a UR-style arm (m).
#[derive(Debug, Clone, Serialize, ToSchema)]
pub struct CourseParametersDto {
    pub d1: f64,
    pub a2: f64,
    pub a3: f64,
    pub d4: f64,
    pub d5: f64,
    pub d6: f64,
}

/// How far the URDF is from the family's ideal geometry: the angles between axes that
/// should be parallel and the distances between axes that should meet. Each family reports
/// its own tests.
#[derive(Debug, Clone, Default, Serialize, ToSchema)]
pub struct FamilyChecksDto {
    /// UR-style arms: the angle between axes 2 and 3.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub parallel_2_3_rad: Option<f64>,
    /// UR-style arms: the angle between axes 2 and 4.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub parallel_2_4_rad: Option<f64>,
    /// UR-style arms: the distance between axes 5 and 6.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub distance_5_6_m: Option<f64>,
    /// Spherical wrists: the distance between axes 4 and 5.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub distance_4_5_m: Option<f64>,
    /// Spherical wrists: the distance from the point where axes 4 and 5 meet to axis 6.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub distance_wrist_centre_6_m: Option<f64>,
}

/// The IK solver of a chain.
#[derive(Debug, Clone, Serialize, ToSchema)]
pub struct IkSummary {
    /// What `POST /ik` uses by default: `"analytic"` where a closed form applies, else
    /// `"numeric"` (`null` for a chain without joints).
    pub method: Option<&'static str>,
    /// The geometry family, e.g. `three_parallel_two_intersecting`.
    pub family: Option<&'static str>,
    /// Why no closed form applies (which test failed, by how much).
    pub reason: Option<String>,
    /// The course's d1…d6, where they apply.
    pub parameters: Option<CourseParametersDto>,
    pub checks: Option<FamilyChecksDto>,
}

impl IkSummary {
    /// The summary of `chain`'s solver.
    pub fn new(chain: &crate::kinematics::PreparedChain) -> Self {
        let mut summary = IkSummary::from(chain.ik());
        if summary.method.is_none() && chain.dof() > 0 {
            summary.method = Some(crate::kinematics::ik::numeric::METHOD);
        }
        summary
    }
}

impl From<&Solver> for IkSummary {
    fn from(solver: &Solver) -> Self {
        match solver {
            Solver::ThreeParallel(s) => IkSummary {
                method: solver.method(),
                family: solver.family(),
                reason: None,
                parameters: s.course.map(|p| CourseParametersDto {
                    d1: p.d1,
                    a2: p.a2,
                    a3: p.a3,
                    d4: p.d4,
                    d5: p.d5,
                    d6: p.d6,
                }),
                checks: Some(FamilyChecksDto {
                    parallel_2_3_rad: Some(s.checks.parallel_2_3_rad),
                    parallel_2_4_rad: Some(s.checks.parallel_2_4_rad),
                    distance_5_6_m: Some(s.checks.distance_5_6_m),
                    ..FamilyChecksDto::default()
                }),
            },
            Solver::SphericalWrist(s) => IkSummary {
                method: solver.method(),
                family: solver.family(),
                reason: None,
                parameters: None,
                checks: Some(FamilyChecksDto {
                    distance_4_5_m: Some(s.checks.distance_4_5_m),
                    distance_wrist_centre_6_m: Some(s.checks.distance_c_6_m),
                    ..FamilyChecksDto::default()
                }),
            },
            Solver::None { reason } => IkSummary {
                method: None,
                family: None,
                reason: Some(reason.clone()),
                parameters: None,
                checks: None,
            },
        }
    }
}
