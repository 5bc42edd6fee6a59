use std::future::Future;
use std::sync::Arc;

use axum::extract::State;

use crate::api::batch::{
    after_lookup, check_batch_len, check_response_bytes, in_parts, one_or_batch, per_item_serialized, read_entry,
    serialized_with, threads_for, Answer, Entries, NamesChain, OneOrBatch, Reply,
};
use crate::api::dto::ik::{
    IkBatchItem, IkOutcome, IkRequest, IkResponse, IkWireForm, LimitsModeDto, MethodDto, NumericRun,
};
use crate::api::dto::input::{JointValues, Target, TARGET_SHAPES};
use crate::api::dto::{read, write, AngleUnit};
use crate::api::error::{ApiError, Problem};
use crate::api::extract::{in_element_of, parse_json, ApiJson, RequestHints};
use crate::api::routes::{BodyProblems, BusyProblems};
use crate::api::{AppState, IkMethod, IkMethodChoice};
use crate::kinematics::ik::numeric::{self, NumericOptions, Orientation};
use crate::kinematics::ik::{self, IkOptions, LimitsMode};
use crate::kinematics::{Chain, PreparedChain};
use crate::model::Robot;
use crate::store::StoredRobot;

impl RequestHints for IkRequest {
    fn unknown_field_hint(field: &str) -> Option<&'static str> {
        matches!(field, "q" | "qs" | "frames")
            .then_some("did you mean POST /fk? (/ik takes target or targets, tip poses)")
    }

    /// A list of poses sent as `target`: 4×4s (an array where a row's number goes) or
    /// objects (one where a row goes).
    fn wrong_type_hint(path: &str, found: &str) -> Option<&'static str> {
        (matches!(found, "an array" | "an object") && in_element_of(path, &["target"]))
            .then_some("target is one pose; send several as \"targets\": [pose, …]")
    }

    const BATCH_ENTRIES: Option<&'static str> = Some("targets");

    fn set_batch_entries(&mut self, entries: Entries) {
        self.targets = Some(entries);
    }

    /// `{"target": {"position": […], "rpy": […]}}`, with or without `"robot": "…"`.
    fn read_plain(body: &[u8]) -> Option<Self> {
        let text = std::str::from_utf8(body).ok()?;
        let (
            [Some(read::FlatValue::Object), robot],
            [Some(read::FlatValue::Numbers(position)), Some(read::FlatValue::Numbers(rpy))],
        ) = read::object_in_object(text, ["target", "robot"], ["position", "rpy"])?
        else {
            return None;
        };
        Some(IkRequest {
            robot: read::optional_string(robot)?,
            target: Some(Target::PositionRpy {
                position: position.try_into().ok()?,
                rpy: rpy.try_into().ok()?,
            }),
            targets: None,
            base: None,
            tip: None,
            seed: None,
            limits: LimitsModeDto::default(),
            angle_unit: AngleUnit::default(),
            method: MethodDto::default(),
            max_solutions: None,
            weights: None,
            numeric: None,
            details: true,
        })
    }
}

/// Bytes of one target's answer in JSON (8 solutions with details and reasons), roughly.
const ANSWER_JSON_BYTES: usize = 6 << 10;

/// The targets of a batch as sent: one per entry, or one for a bare 4×4 matrix (MATLAB's
/// shape).
pub fn batch_targets(values: Entries) -> Entries {
    let is_row = |v: &str| serde_json::from_str::<[f64; 4]>(v).is_ok();
    if values.len() == 4 && values.iter().all(is_row) {
        let rows: Vec<&str> = values.iter().collect();
        Entries::from_texts([format!("[{}]", rows.join(",")).as_str()])
    } else {
        values
    }
}

/// Bytes of a single target's answer to reserve: 8 solutions with details, and the names.
const SINGLE_ANSWER_BYTES: usize = 4 << 10;

/// Targets per thread below which reading them is not worth a thread of its own (about half
/// a microsecond each).
const TARGETS_PER_READER: usize = 1024;

/// The warning for an RPY beyond 2π read as radians.
const DEGREES_HINT: &str = "{field} has an angle beyond 2π rad: is it in degrees? send \"angle_unit\": \"deg\"";

/// The warning for target positions that no configuration of `chain` reaches in metres but
/// that would be within its reach in millimetres (only beyond 10 m, where no arm reaches):
/// `field` names the first (`{i}` its index in a batch), `distances` give each one's
/// distance from the base (m).
fn millimetres_warning(field: &str, distances: impl Iterator<Item = f64>, chain: &Chain) -> Option<String> {
    let mut far = distances.enumerate().filter(|(_, d)| *d > 10.0).peekable();
    far.peek()?;
    let reach = chain.reach_bound();
    let mut flagged = far.filter(|(_, d)| *d > reach && *d / 1000.0 <= reach);
    let (first, distance) = flagged.next()?;
    let field = and_more_targets(field.replace("{i}", &first.to_string()), flagged.count());
    Some(format!(
        "{field} is {distance:.1} m from the base, and no configuration of this chain reaches beyond {reach:.3} m: \
         is it in millimetres? positions are in metres"
    ))
}

/// Reads `targets[index]`, naming the field path of any defect.
pub fn read_target(index: usize, raw: &str) -> Result<Target, ApiError> {
    // Most batches send matrices: read by hand, else by serde (which explains a mistake).
    if let Some(rows) = read::matrix4(raw) {
        return Ok(Target::Matrix(rows));
    }
    read_entry("targets", index, raw, |_| None)
}

/// Every target of a batch, read on up to `width` threads; the first that cannot be read
/// fails the request, named by its path. When the targets were found in the body by the
/// structural split, which reads only brackets, that body may not even be JSON: it is then
/// read whole, as it would have been without the split, for the same answer.
fn read_targets(targets: &Entries, width: usize) -> Result<Vec<Target>, ApiError> {
    let read = |targets: &Entries, width: usize| {
        in_parts(
            targets.spans(),
            threads_for(width, targets.len(), TARGETS_PER_READER),
            |first, part| {
                part.iter()
                    .enumerate()
                    .map(|(offset, span)| read_target(first + offset, targets.text(span)))
                    .collect::<Vec<_>>()
            },
        )
        .into_iter()
        .collect::<Result<Vec<Target>, ApiError>>()
    };
    read(targets, width).map_err(|e| match targets.body() {
        None => e,
        Some(body) => match parse_json::<IkRequest>(body.as_bytes()) {
            Err(whole) => whole,
            Ok(request) => match request.targets.map(batch_targets) {
                Some(again) => read(&again, 1).err().unwrap_or(e),
                None => e,
            },
        },
    })
}

/// The pose of `target` (the request field `field()`) and how to solve it: partial targets (a
/// position alone, or with a tool axis) go to the numeric method with the rest of the
/// orientation free (no closed form solves them), full poses as the request chose. Errors
/// name the field (written only then: batches have thousands of targets).
fn for_target(
    target: &Target,
    field: impl Fn() -> String,
    how: Solve,
    requested: IkMethod,
) -> Result<(nalgebra::IsometryMatrix3<f64>, Solve), ApiError> {
    let in_field = |e| ApiError::in_field(field(), e);
    let orientation = target.orientation().map_err(in_field)?;
    let pose = target.to_isometry(how.unit).map_err(in_field)?;
    let kind = match orientation {
        Orientation::Full => return Ok((pose, how)),
        Orientation::Free => "a position-only target",
        Orientation::Axis { .. } => "a position-and-direction target",
    };
    if requested == IkMethod::Analytic {
        return Err(in_field(crate::kinematics::KinematicsError::InvalidTarget(format!(
            "{kind} has no closed form: use \"method\": \"auto\" or \"numeric\""
        ))));
    }
    let how = Solve {
        method: IkMethodChoice::Numeric,
        numeric: NumericOptions {
            orientation,
            ..how.numeric
        },
        ..how
    };
    Ok((pose, how))
}

/// The numeric method's options of a request, each checked against its range.
fn numeric_options(
    state: &AppState,
    asked: crate::api::dto::ik::NumericOptionsDto,
    max_solutions: usize,
    weights: Option<crate::api::dto::ik::WeightsDto>,
) -> Result<NumericOptions, ApiError> {
    let defaults = NumericOptions::default();
    let weights = match weights {
        None => None,
        Some(w) => {
            for (name, value) in [("weights.position", w.position), ("weights.rotation", w.rotation)] {
                if !(value.is_finite() && value > 0.0) {
                    return Err(ApiError::invalid(
                        name,
                        format!("must be a positive number, got {value:?}"),
                    ));
                }
            }
            // Only the ratio matters; beyond these the least squares ignore one error entirely.
            let ratio = w.position / w.rotation;
            if !(1e-6..=1e6).contains(&ratio) {
                return Err(ApiError::invalid(
                    "weights",
                    format!(
                        "position / rotation must be 1e-6 to 1e6 (per m over per rad), got {ratio:e}: beyond that one \
                         error is ignored entirely; for a position alone send {{\"position\"}} as the target"
                    ),
                ));
            }
            Some((ratio, 1.0))
        }
    };

    let tolerance = match asked.tolerance {
        None => defaults.tolerance,
        Some(t) if (1e-12..=1e-3).contains(&t) => t,
        Some(t) => {
            return Err(ApiError::invalid(
                "numeric.tolerance",
                format!("must be 1e-12 to 1e-3, got {t:?}"),
            ))
        }
    };
    let in_range = |name: &str, value: Option<usize>, default: usize, max: usize| match value {
        None => Ok(default),
        Some(v) if (1..=max).contains(&v) => Ok(v),
        Some(v) => Err(ApiError::invalid(name, format!("must be 1 to {max}, got {v}"))),
    };
    let max_iterations = in_range(
        "numeric.max_iterations",
        asked.max_iterations,
        defaults.max_iterations,
        1000,
    )?;
    let attempts = in_range("numeric.attempts", asked.attempts, defaults.attempts, 256)?;
    let cap = state.limits.ik_max_time_budget;
    let time_budget = match asked.time_budget_ms {
        None => state.limits.ik_time_budget,
        Some(ms) if ms >= 1 && u128::from(ms) <= cap.as_millis() => std::time::Duration::from_millis(ms),
        Some(ms) => {
            return Err(ApiError::invalid(
                "numeric.time_budget_ms",
                format!("must be 1 to {} (this server's cap), got {ms}", cap.as_millis()),
            ))
        }
    };
    Ok(NumericOptions {
        tolerance,
        max_iterations,
        attempts,
        max_solutions,
        time_budget,
        weights,
        ..defaults
    })
}

/// The warning for a batch's targets whose RPY goes beyond a turn in radians, naming the
/// first and counting the others.
fn degrees_warning(targets: &[Target], unit: AngleUnit) -> Option<String> {
    let mut flagged = (0..targets.len()).filter(|&i| targets[i].rpy_looks_like_degrees(unit));
    let first = flagged.next()?;
    let field = and_more_targets(format!("targets[{first}].rpy"), flagged.count());
    Some(DEGREES_HINT.replace("{field}", &field))
}

/// A batch warning's field, the first target's, with how many more targets it applies to.
fn and_more_targets(first: String, more: usize) -> String {
    match more {
        0 => first,
        1 => format!("{first} (and 1 more target)"),
        more => format!("{first} (and {more} more targets)"),
    }
}

/// How one request solves each of its targets (with its seed).
#[derive(Clone, Copy)]
struct Solve {
    method: IkMethodChoice,
    limits: LimitsMode,
    unit: AngleUnit,
    numeric: NumericOptions,
    /// Whether answers carry each solution's details.
    details: bool,
}

/// Wall-clock budget of a whole numeric batch: targets not started by then answer a
/// `timeout` problem each, so that no request holds a core for minutes.
const NUMERIC_BATCH_BUDGET: std::time::Duration = std::time::Duration::from_secs(10);

/// One target's answer, naming its method (numeric: with the attempts it took and whether the
/// time budget ran out).
fn solve_one(
    chain: &PreparedChain,
    target: &nalgebra::IsometryMatrix3<f64>,
    seed: Option<&[f64]>,
    how: Solve,
) -> Result<IkOutcome, ApiError> {
    let method = how.method.names().0;
    Ok(match how.method {
        IkMethodChoice::Analytic { .. } => IkOutcome {
            method,
            answer: chain.solve_ik(target, seed, how.limits, &IkOptions::default())?,
            numeric: None,
        },
        IkMethodChoice::Numeric => {
            let n = numeric::solve(chain, target, seed, &how.numeric);
            IkOutcome {
                method,
                answer: n.answer,
                numeric: Some(NumericRun {
                    attempts: n.attempts,
                    budget_exhausted: n.budget_exhausted,
                    closest: n.closest,
                }),
            }
        }
    })
}

impl Solve {
    /// How an answer of `robot`'s `chain` solved this way is written.
    fn wire_form<'a>(&self, robot: &'a Robot, chain: &'a Chain) -> IkWireForm<'a> {
        IkWireForm {
            robot,
            chain,
            unit: self.unit,
            details: self.details,
        }
    }
}

/// Inverse kinematics: every closed-form solution for a tip pose, or numeric solutions.
///
/// `method: "auto"` (default) solves in closed form where one applies, else numerically;
/// `"analytic"` and `"numeric"` force one. Two closed forms, detected from the URDF's
/// geometry: 6R arms whose axes 2, 3, 4 are parallel and whose axes 5 and 6 intersect (family
/// `three_parallel_two_intersecting`: the course cobot, the Universal Robots), and 6R arms with
/// a spherical wrist, axes 4, 5 and 6 meeting in a point (families `spherical_wrist_two_parallel`
/// for axes 2 ∥ 3, the OPW arms such as ABB, KUKA, Fanuc, Stäubli and the PUMA 560;
/// `spherical_wrist_two_intersecting` for axes 1 and 2 meeting; `spherical_wrist` otherwise).
/// The numeric method (damped least squares with deterministic restarts) works on any chain
/// and returns distinct solutions within the limits, nearest to the seed (default:
/// mid-limits) first, without branches. Closed-form solutions come in branch order: for
/// UR-style arms shoulder `front` before `back`, then wrist `positive` before `negative`, then
/// elbow `positive` before `negative` (the course's order); for spherical wrists shoulder
/// `front`/`back`, then elbow `up`/`down`, then wrist `no_flip`/`flip`. Angles are in (−π, π],
/// moved by 2π toward `seed` where the limits allow. At a wrist singularity the free angles
/// are split from the seed (or q6 = 0 for UR-style arms, q4 = 0 for spherical wrists), flagged
/// `singular: "wrist"`; likewise q1 when the wrist centre is on axis 1 (`"shoulder"`); at full
/// stretch the elbow branches coincide (`"elbow"`).
/// Branches that coincide are returned once; `missing` says why each absent branch is
/// absent. Every solution reproduces the target: its residual is reported. An unreachable
/// target is a `200` with no solutions and a `reason`. In a batch each target is answered on
/// its own, an invalid pose with its own problem; a target of the wrong shape fails the
/// request.
#[utoipa::path(post, path = "/ik", operation_id = "solve_ik", tag = "kinematics",
    request_body(content = IkRequest, content_type = "application/json", examples(
        ("ur_style_course_cobot" = (
            summary = "UR-style arm (closed form, family three_parallel_two_intersecting): the course's 4×4 gives its 8×6 table",
            value = json!({"target": [[0.2674, -0.5970, 0.7563, 1.0555], [0.5123, -0.5767, -0.6363, 0.3742], [0.8161, 0.5577, 0.1516, 0.7578], [0, 0, 0, 1]]}))),
        ("spherical_wrist_irb120" = (
            summary = "Spherical-wrist arm (closed form, spherical_wrist_two_parallel): ABB IRB 120, 8 solutions labelled shoulder/elbow/wrist",
            description = "`robot` is the id that `POST /robots` answers for the IRB 120's URDF (the project's `tests/fixtures/irb120.urdf` gives this one); the default chain is world → tool0.",
            value = json!({"robot": "6b789e09446a6af2", "target": {"position": [0.3734, 0.1388, 0.6543], "rpy": [2.0, 0.4, 2.4]}}))),
        ("numeric_panda" = (
            summary = "7-joint arm (numeric): Franka Panda, up to 4 solutions nearest to the seed",
            description = "`robot` is the id of `tests/fixtures/panda.urdf` after `POST /robots`; `method` may be left out (`auto` picks numeric for 7 joints).",
            value = json!({"robot": "63792d2679f22c4e", "tip": "panda_hand_tcp", "target": {"position": [0.4, 0.1, 0.5], "quaternion": {"w": 0, "x": 1, "y": 0, "z": 0}}, "max_solutions": 4}))),
        ("position_only" = (
            summary = "Position only (numeric, orientation free): any arm, here the course cobot",
            value = json!({"target": {"position": [0.5, 0.2, 0.6]}}))),
    )),
    responses(
        (status = 200, description = "Every solution (possibly none, with a `reason`)", body = IkResponse),
        (status = 400, description = "Malformed JSON or an empty body", body = Problem, content_type = "application/problem+json"),
        (status = 404, description = "Unknown robot or link", body = Problem, content_type = "application/problem+json"),
        (status = 413, description = "Body larger than the configured limit", body = Problem, content_type = "application/problem+json"),
        (status = 415, description = "Not JSON", body = Problem, content_type = "application/problem+json"),
        (status = 422, description = "Invalid target (bottom row, orthonormality, non-finite numbers), a field of the wrong shape (a batch's target too, named by its path), both or neither of `target` and `targets`, seed of the wrong length, an option out of range, or a chain outside every analytic family (the detail names tips that have one)",
            body = Problem, content_type = "application/problem+json"),
        BodyProblems,
        BusyProblems,
    ))]
pub fn solve_ik(
    State(state): State<AppState>,
    ApiJson(request): ApiJson<IkRequest>,
) -> impl Future<Output = Result<Reply<IkResponse>, ApiError>> {
    // Not an `async fn`: the router boxes this future for every request (see [`Answer`]).
    after_lookup(state, request, answer_ik)
}

impl NamesChain for IkRequest {
    fn chain_names(&self) -> (Option<&str>, Option<&str>, Option<&str>) {
        (self.robot.as_deref(), self.base.as_deref(), self.tip.as_deref())
    }
}

/// [`solve_ik`] once the robot is found: a closed-form single target at once, a numeric one
/// and a batch as work for a pool. (Outside the handler, so that its locals are not part of
/// the handler's future, which the router boxes for every request: see [`Answer`].)
fn answer_ik<'a>(
    state: &'a AppState,
    stored: &StoredRobot,
    chain: Arc<PreparedChain>,
    request: IkRequest,
) -> Result<Answer<'a, IkResponse>, ApiError> {
    // An explicit `analytic` on a chain outside every family is refused before any target is read.
    let requested = match request.method {
        MethodDto::Auto => IkMethod::Auto,
        MethodDto::Analytic => IkMethod::Analytic,
        MethodDto::Numeric => IkMethod::Numeric,
    };
    let method = state.ik_method(stored, &chain, requested)?;
    let max_solutions = match request.max_solutions {
        None => NumericOptions::default().max_solutions,
        Some(n @ 1..=64) => n,
        Some(n) => return Err(ApiError::invalid("max_solutions", format!("must be 1 to 64, got {n}"))),
    };
    let limits = match request.limits {
        LimitsModeDto::Flag => LimitsMode::Flag,
        LimitsModeDto::Enforce => LimitsMode::Enforce,
    };
    let unit = request.angle_unit;
    let seed = match request.seed {
        Some(JointValues(mut seed)) => {
            ik::check_seed(&chain, &seed)
                .map_err(|e| ApiError::joint_values("seed", stored.kinematics.robot(), &chain, e))?;
            unit.q_to_rad(&chain, &mut seed);
            Some(seed)
        }
        None => None,
    };
    let mut response = IkResponse::new(&stored.id, &chain, method.names(), unit);
    if let Some(seed) = &seed {
        super::fk::limit_warnings(
            stored.kinematics.robot(),
            &chain,
            seed,
            unit,
            "seed",
            &mut response.warnings,
        );
    }
    let numeric_only = [
        ("max_solutions", request.max_solutions.is_some()),
        ("weights", request.weights.is_some()),
        ("numeric", request.numeric.is_some()),
    ]
    .iter()
    .filter_map(|(name, given)| given.then_some(*name))
    .collect::<Vec<_>>();
    let numeric = numeric_options(
        state,
        request.numeric.unwrap_or_default(),
        max_solutions,
        request.weights,
    )?;
    let request_how = Solve {
        method,
        limits,
        unit,
        numeric,
        details: request.details,
    };
    match one_or_batch(request.target, request.targets, ("target", "targets"), TARGET_SHAPES)? {
        OneOrBatch::One(target) => {
            if target.rpy_looks_like_degrees(unit) {
                response.warnings.push(DEGREES_HINT.replace("{field}", "target.rpy"));
            }
            let (target, how) = for_target(&target, || "target".into(), request_how, requested)?;
            response.warnings.extend(millimetres_warning(
                "target.position",
                std::iter::once(target.translation.vector.norm()),
                &chain,
            ));
            (response.method, response.family) = how.method.names();
            match how.method {
                // Microseconds: answered on the async runtime.
                IkMethodChoice::Analytic { .. } => {
                    let outcome = solve_one(&chain, &target, seed.as_deref(), how)?;
                    if !numeric_only.is_empty() {
                        response.warnings.push(format!(
                            "ignored: {} apply to the numeric method, and this target was solved in closed form \
                             (every solution is returned); send \"method\": \"numeric\" to use them",
                            numeric_only.join(", ")
                        ));
                    }
                    single_answer(&response, &outcome, how.wire_form(stored.kinematics.robot(), &chain))
                        .map(Answer::Ready)
                }
                // Restarts may take milliseconds: off the runtime, with bounded concurrency.
                IkMethodChoice::Numeric => {
                    let robot = stored.kinematics.robot().clone();
                    Ok(Answer::OnPool(Box::pin(async move {
                        let solving = chain.clone();
                        let outcome = state
                            .pools
                            .singles
                            .run(move || solve_one(&solving, &target, seed.as_deref(), how))
                            .await??;
                        single_answer(&response, &outcome, how.wire_form(&robot, &chain))
                    })))
                }
            }
        }
        OneOrBatch::Batch(values) => {
            let targets = batch_targets(values);
            check_batch_len(state, "targets", targets.len())?;
            let per_target = if request_how.details {
                ANSWER_JSON_BYTES
            } else {
                ANSWER_JSON_BYTES / 2
            };
            let estimate = targets.len().saturating_mul(per_target);
            check_response_bytes(state.limits.max_response_bytes, "targets", estimate, "this batch")?;
            let robot = stored.kinematics.robot().clone();
            // Past the request's timeout its client has had a 503: stop starting targets.
            let budget = NUMERIC_BATCH_BUDGET.min(state.limits.request_timeout);
            // Solved and serialised in one task on the pool, on as many of its threads as
            // are free.
            Ok(Answer::OnPool(Box::pin(async move {
                state
                    .pools
                    .batches
                    .run_on_free_threads(move |width| {
                        let deadline = std::time::Instant::now() + budget;
                        // A target of the wrong shape is the client's programming error: it fails
                        // the request, named by its path; a pose no arm can take is its own answer.
                        let targets = read_targets(&targets, width)?;
                        if let Some(warning) = degrees_warning(&targets, unit) {
                            response.warnings.push(warning);
                        }
                        let distances = targets.iter().map(|t| nalgebra::Vector3::from(t.position()).norm());
                        response
                            .warnings
                            .extend(millimetres_warning("targets[{i}].position", distances, &chain));
                        let results =
                            per_item_serialized::<_, _, IkBatchItem>(&targets, width, per_target, |i, target| {
                                let (target, how) =
                                    for_target(target, || format!("targets[{i}]"), request_how, requested)?;
                                if how.method == IkMethodChoice::Numeric && std::time::Instant::now() > deadline {
                                    return Err(ApiError::Timeout);
                                }
                                let outcome = solve_one(&chain, &target, seed.as_deref(), how)?;
                                Ok((outcome, how.wire_form(&robot, &chain)))
                            })?;
                        serialized_with(&response, "results", results)
                    })
                    .await?
            })))
        }
    }
}

/// A single target's answer.
fn single_answer(
    response: &IkResponse,
    outcome: &IkOutcome,
    form: IkWireForm<'_>,
) -> Result<Reply<IkResponse>, ApiError> {
    Reply::written(SINGLE_ANSWER_BYTES, |out| {
        write::ik_response(out, response, outcome, form)
    })
}

#[cfg(test)]
mod tests {
    use proptest::prelude::*;

    use super::*;

    /// What a reader read: the robot, and the target's form and its numbers' bits.
    type Read = Option<(Option<String>, (&'static str, Vec<u64>))>;

    /// A target as what to compare: its form, and its numbers' bits.
    fn target_bits(target: &Target) -> (&'static str, Vec<u64>) {
        let bits = |numbers: &[f64]| numbers.iter().map(|v| v.to_bits()).collect();
        match target {
            Target::PositionRpy { position, rpy } => ("position_rpy", bits(&[&position[..], &rpy[..]].concat())),
            other => ("other", bits(&[serde_json::to_string(other).unwrap().len() as f64])),
        }
    }

    /// What serde reads: the robot and the target, when every other field is its default.
    fn by_serde(body: &str) -> Read {
        let request: IkRequest = serde_json::from_str(body).ok()?;
        let plain = request.targets.is_none()
            && request.base.is_none()
            && request.tip.is_none()
            && request.seed.is_none()
            && request.limits == LimitsModeDto::default()
            && request.angle_unit == AngleUnit::default()
            && request.method == MethodDto::default()
            && request.max_solutions.is_none()
            && request.weights.is_none()
            && request.numeric.is_none()
            && request.details;
        plain.then(|| {
            (
                request.robot,
                request.target.as_ref().map_or(("none", Vec::new()), target_bits),
            )
        })
    }

    fn by_plain_reader(body: &str) -> Read {
        let request = IkRequest::read_plain(body.as_bytes())?;
        assert!(request.targets.is_none() && request.seed.is_none() && request.details);
        Some((request.robot, target_bits(&request.target?)))
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(4_096))]

        /// The plain reader of `/ik` bodies takes `{"target": {"position": […], "rpy": […]}}`
        /// with or without a robot, in any order, in any JSON whitespace, and reads what serde
        /// reads, to the bit; with one byte replaced, whatever it still takes is what serde
        /// reads too.
        #[test]
        fn the_plain_reader_reads_what_serde_reads(
            numbers in proptest::collection::vec(
                prop_oneof![
                    any::<f64>().prop_filter_map("finite", |v| v.is_finite().then(|| serde_json::to_string(&v).unwrap())),
                    "-?(0|[1-9][0-9]{0,3})(\\.[0-9]{1,18})?([eE][+-]?[0-9]{1,3})?",
                ],
                6,
            ),
            counts in (prop_oneof![Just(3usize), 0..5usize], prop_oneof![Just(3usize), 0..5usize]),
            robot in prop_oneof![Just(None), "[a-z0-9_-]{0,12}".prop_map(Some), "[^\"]{0,6}".prop_map(Some)],
            (robot_first, rpy_first) in (any::<bool>(), any::<bool>()),
            inner_extra in prop_oneof![Just(""), Just(r#""axis": [0, 0, 1]"#), Just(r#""rpy": [0, 0, 0]"#), Just(r#""quaternion": {"w": 1}"#)],
            extra in prop_oneof![Just(""), Just(r#""tip": "x""#), Just(r#""details": false"#), Just(r#""details": true"#), Just(r#""target": {}"#)],
            space in proptest::collection::vec("[ \t\n\r]{0,2}", 16),
            replace in (any::<prop::sample::Index>(), prop::sample::select(
                b"\"\\,:[]{} e-0.\tx\x01\xc3".to_vec()
            )),
        ) {
            let s = |i: usize| space[i].as_str();
            let array = |name: &str, values: &[String], at: usize| {
                format!(r#""{name}"{}:{}[{}{}]"#, s(at), s(at + 1), s(at + 2), values.join(&format!("{},{}", s(at + 3), s(at + 4))))
            };
            let mut position = array("position", &numbers[..counts.0.min(3)], 0);
            let mut rpy = array("rpy", &numbers[3..3 + counts.1.min(3)], 5);
            // A fourth number where the count is 4.
            for (text, count) in [(&mut position, counts.0), (&mut rpy, counts.1)] {
                if count > 3 {
                    text.insert_str(text.len() - 1, ",7");
                }
            }
            let mut inner = if rpy_first { vec![rpy, position] } else { vec![position, rpy] };
            if !inner_extra.is_empty() {
                inner.push(inner_extra.to_string());
            }
            let target = format!(r#""target"{}:{}{{{}}}"#, s(10), s(11), inner.join(&format!("{},{}", s(12), s(13))));
            let mut members = vec![target];
            if let Some(robot) = &robot {
                let robot = format!(r#""robot"{}:{}"{robot}""#, s(14), s(15));
                if robot_first { members.insert(0, robot) } else { members.push(robot) }
            }
            if !extra.is_empty() {
                members.push(extra.to_string());
            }
            let body = format!("{}{{{}{}{}}}{}", s(7), s(8), members.join(&format!("{},{}", s(9), s(10))), s(11), s(0));
            let serde = by_serde(&body);
            match by_plain_reader(&body) {
                Some(plain) => prop_assert_eq!(Some(plain), serde.clone(), "{}", body),
                // The plain shape (a robot id of plain characters, three numbers each, no other
                // field) is taken whenever serde takes it.
                None => prop_assert!(
                    serde.is_none()
                        || !extra.is_empty()
                        || !inner_extra.is_empty()
                        || counts != (3, 3)
                        || robot.as_deref().is_some_and(|r| r.contains(|c: char| c == '\\' || c < ' ')),
                    "not taken: {}", body
                ),
            }
            let mut bytes = body.clone().into_bytes();
            bytes[replace.0.index(body.len())] = replace.1;
            if let Ok(mutated) = std::str::from_utf8(&bytes) {
                if let Some(plain) = by_plain_reader(mutated) {
                    prop_assert_eq!(Some(plain), by_serde(mutated), "{}", mutated);
                }
            }
        }
    }

    #[test]
    fn only_the_plain_shape_is_taken() {
        for body in [
            r#"{"target": {"position": [1.0555, 0.3742, 0.7578], "rpy": [1.3053, -0.9546, 1.0897]}}"#,
            r#" {"robot":"ur5-1a2b","target":{"rpy":[0,0,0],"position":[1,2,3e-1]}} "#,
            r#"{"target":{"position":[0,0,0],"rpy":[0,0,0]},"robot":"é"}"#,
        ] {
            assert!(IkRequest::read_plain(body.as_bytes()).is_some(), "{body}");
            assert_eq!(by_plain_reader(body), by_serde(body), "{body}");
        }
        for body in [
            r#"{}"#,
            r#"{"target": {"position": [0, 0, 0]}}"#,
            r#"{"target": {"position": [0, 0], "rpy": [0, 0, 0]}}"#,
            r#"{"target": {"position": [0, 0, 0], "rpy": [0, 0, 0, 0]}}"#,
            r#"{"target": {"position": [0, 0, 0], "rpy": [0, 0, 0], "rpy": [0, 0, 0]}}"#,
            r#"{"target": {"position": [0, 0, 0], "rpy": [0, 0, 0]}, "target": {}}"#,
            r#"{"target": {"position": [0, 0, 0], "quaternion": {"w": 1, "x": 0, "y": 0, "z": 0}}}"#,
            r#"{"target": {"position": [0, 0, 0], "rpy": [0, 0, 0], "x": "}"}}"#,
            r#"{"target": {"position": [0, 0, 0], "rpy": [0, 0, 0], "x": "\"}"}}"#,
            r#"{"target": {"position": [0, 0, 0], "r\u0070y": [0, 0, 0]}}"#,
            r#"{"target": {"position": [0, 0, 0], "rpy": [0, 0, 0]}"#,
            r#"{"target": {"position": [0, 0, 0], "rpy": [0, 0, 1e400]}}"#,
            r#"{"target": [[1, 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1]]}"#,
            r#"{"target": {"position": [0, 0, 0], "rpy": [0, 0, 0]}, "angle_unit": "deg"}"#,
            r#"{"robot": "a\"b", "target": {"position": [0, 0, 0], "rpy": [0, 0, 0]}}"#,
            r#"{"target": {"position": [0, 0, 0], "rpy": [0, 0, 0]}} x"#,
            "\u{feff}{\"target\": {\"position\": [0, 0, 0], \"rpy\": [0, 0, 0]}}",
        ] {
            assert!(IkRequest::read_plain(body.as_bytes()).is_none(), "{body}");
        }
    }
}
