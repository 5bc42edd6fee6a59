//! `POST /grade`: verdicts on students' FK, IK and dynamics answers.

use axum::extract::{FromRequest, State};
use axum::http::{header, HeaderMap};
use axum::response::{IntoResponse, Response};
use nalgebra::{Matrix4, Vector3};
use serde_json::value::RawValue;
use serde_json::Value;

use crate::api::auth::Action;
use crate::api::batch::{check_batch_len, check_response_bytes, in_parts, read_item, serialized, threads_for, Reply};
use crate::api::dto::batch::ItemError;
use crate::api::dto::grade::{
    Exercise, ExercisesRequest, ExercisesResponse, GradeItem, GradeKind, GradeRequest, GradeResponse, MissingDto,
    ReferenceDto, RowVerdictDto, Submission, Submitted, ToleranceUsed, Verdict,
};
use crate::api::dto::ik::BranchDto;
use crate::api::dto::input::JointValues;
use crate::api::dto::AngleUnit;
use crate::api::error::{ApiError, Problem};
use crate::api::extract::{batch_room, in_element_of, parse_json, ApiJson, JsonBody, RequestHints, INLINE_PARSE_BYTES};
use crate::api::grade_formats::{self, render, GradeFormat};
use crate::api::routes::dynamics::{overflow, overflow_culprit};
use crate::api::routes::{BodyProblems, BusyProblems};
use crate::api::AppState;
use crate::dynamics::{self, Data, Dynamics, JointState, Payload};
use crate::grading::ik::ReferenceCache;
use crate::grading::{self, Tolerance};
use crate::kinematics::ik::numeric::Orientation;
use crate::kinematics::prepared::ChainNames;
use crate::kinematics::PreparedChain;
use crate::model::Robot;
use crate::store::COBOT_ID;

impl RequestHints for GradeRequest {
    fn unknown_field_hint(field: &str) -> Option<&'static str> {
        match field {
            "answer" | "answers" | "solution" | "solutions" | "pose" => Some("the answer graded is \"submitted\""),
            "targets" | "qs" | "batch" => Some("a batch is \"submissions\": [{\"id\", …, \"submitted\"}, …]"),
            _ => None,
        }
    }

    fn wrong_type_hint(path: &str, found: &str) -> Option<&'static str> {
        match (path, found) {
            ("kind", "nothing") => {
                Some("what \"submitted\" answers: \"fk\", \"ik\", \"id\", \"gravity\" or \"mass_matrix\"")
            }
            (path, "an array") if in_element_of(path, &["q", "qd", "qdd"]) => {
                Some("one question's values are numbers; a batch is \"submissions\": [{\"id\", …, \"submitted\"}, …]")
            }
            _ => None,
        }
    }
}

/// Bytes of one verdict in JSON, roughly (an IK verdict with 8 rows and 8 references): the
/// estimate that refuses a batch before any work.
const VERDICT_JSON_BYTES: usize = 4096;

/// Bytes a number takes in JSON, at most (`-1.2345678901234567e-300` and a comma).
const NUMBER_JSON_BYTES: usize = 26;

/// Bytes of a verdict's fixed fields (`pass`, the error summaries, key names and braces).
const VERDICT_FIXED_JSON_BYTES: usize = 320;

/// The bytes a request's answer may take, spent by its verdicts as each is made (on any
/// thread, before the names a verdict lists are copied): the up-front estimate cannot bound
/// an answer whose size follows the rows submitted and the robot's names (an IK answer of 256
/// rows on a 400-joint arm with long joint names lists megabytes of names), so a request
/// whose verdicts outgrow the limit stops there and is refused.
struct AnswerBudget {
    max: usize,
    spent: std::sync::atomic::AtomicUsize,
}

impl AnswerBudget {
    fn new(max: usize) -> Self {
        AnswerBudget {
            max,
            spent: std::sync::atomic::AtomicUsize::new(0),
        }
    }

    /// Takes `bytes`, or says the answer is over the limit.
    fn spend(&self, field: &str, bytes: usize) -> Result<(), ApiError> {
        use std::sync::atomic::Ordering::Relaxed;
        // Only ever added to (verdicts are far smaller than the address space), so once over
        // the limit it stays over for every thread.
        let before = self.spent.fetch_add(bytes, Relaxed);
        if before + bytes <= self.max {
            return Ok(());
        }
        Err(self.too_large(field))
    }

    /// Whether a verdict has found the answer over the limit.
    fn is_spent(&self) -> bool {
        self.spent.load(std::sync::atomic::Ordering::Relaxed) > self.max
    }

    fn too_large(&self, field: &str) -> ApiError {
        ApiError::ResponseTooLarge {
            field: if field.starts_with("submissions") { "submissions" } else { "submitted" },
            detail: format!(
                "the verdicts would answer more than {} KiB, the limit per response (they list the joints at fault by name, for every row submitted); split the request",
                self.max >> 10
            ),
        }
    }
}

/// What a request asks, before it is bound to its chain.
#[derive(Debug, Clone, Copy)]
struct Settings {
    kind: GradeKind,
    unit: AngleUnit,
    tolerance: Tolerance,
    require_all: bool,
    with_reference: bool,
    gravity: [f64; 3],
}

impl Settings {
    fn context<'a>(
        self,
        robot: &'a Robot,
        chain: &'a PreparedChain,
        payload: Option<&Payload>,
        budget: &'a AnswerBudget,
    ) -> Context<'a> {
        Context {
            robot,
            chain,
            budget,
            kind: self.kind,
            unit: self.unit,
            tolerance: self.tolerance,
            require_all: self.require_all,
            with_reference: self.with_reference,
            dynamics: Dynamics::new(chain, Vector3::from(self.gravity), payload),
        }
    }
}

/// What every submission of a request is graded in.
struct Context<'a> {
    robot: &'a Robot,
    chain: &'a PreparedChain,
    budget: &'a AnswerBudget,
    kind: GradeKind,
    unit: AngleUnit,
    tolerance: Tolerance,
    require_all: bool,
    with_reference: bool,
    dynamics: Dynamics<'a>,
}

impl Context<'_> {
    fn joint_name(&self, i: usize) -> String {
        self.robot.joints[self.chain.joints[i]].name.clone()
    }

    /// Bytes of the name of the chain's joint `i`.
    fn joint_name_len(&self, i: usize) -> usize {
        self.robot.joints[self.chain.joints[i]].name.len()
    }

    /// Bytes the names of the chain's joints `indices` take in a JSON list.
    fn names_json_bytes(&self, indices: &[usize]) -> usize {
        indices.iter().map(|&i| self.joint_name_len(i) + 3).sum()
    }

    /// Joint values of a question, in radians, checked.
    fn joint_values(&self, field: String, values: Option<JointValues>) -> Result<Vec<f64>, ApiError> {
        let JointValues(mut q) = values.ok_or_else(|| {
            ApiError::invalid(&field, format!("missing: grading \"{}\" needs it", self.kind.as_str()))
        })?;
        if !field.ends_with("tau") {
            self.unit.q_to_rad(self.chain, &mut q);
        }
        self.chain
            .check_q(&q)
            .map_err(|e| ApiError::joint_values(field, self.robot, self.chain, e))?;
        Ok(q)
    }
}

/// `submitted` as a matrix of `rows` × `cols`, or a 422 saying what shape it must have.
fn matrix(field: &str, submitted: Submitted, rows: usize, cols: usize) -> Result<Vec<Vec<f64>>, ApiError> {
    match submitted {
        Submitted::Rows(m) if m.len() == rows && m.iter().all(|r| r.len() == cols) => Ok(m),
        other => Err(ApiError::invalid(
            field,
            format!(
                "expected a {rows}×{cols} matrix as {rows} rows of {cols} numbers, got {}",
                other.describe()
            ),
        )),
    }
}

/// Refuses the question fields the kind does not read.
fn unused(prefix: &str, kind: GradeKind, s: &Submission) -> Result<(), ApiError> {
    let given = [s.q.is_some(), s.qd.is_some(), s.qdd.is_some(), s.target.is_some()];
    let names = ["q", "qd", "qdd", "target"];
    match (0..4).find(|&i| given[i] && !kind.reads()[i]) {
        Some(i) => Err(ApiError::invalid(
            format!("{prefix}{}", names[i]),
            format!("grading \"{}\" does not read {}", kind.as_str(), names[i]),
        )),
        None => Ok(()),
    }
}

/// A vector answer's verdict: errors per entry, the wrong ones named (`name`, in
/// `name_bytes` bytes), the expected answer still to add.
fn vector_verdict(
    ctx: &Context,
    prefix: &str,
    expected: &[f64],
    submitted: &[f64],
    name: impl Fn(usize) -> String,
    name_bytes: impl Fn(usize) -> usize,
) -> Result<Verdict, ApiError> {
    let v = grading::grade_vector(expected, submitted, ctx.tolerance.torque, ctx.tolerance.relative);
    let names: usize = v.wrong.iter().map(|&i| name_bytes(i) + 3).sum();
    ctx.budget.spend(
        prefix,
        VERDICT_FIXED_JSON_BYTES + 2 * expected.len() * NUMBER_JSON_BYTES + names,
    )?;
    Ok(Verdict {
        pass: v.pass,
        max_error: Some(v.max_error),
        wrong: Some(v.wrong.iter().map(|&i| name(i)).collect()),
        errors: Some(v.errors),
        ..Verdict::default()
    })
}

/// One grading thread's reusable state.
struct Workspace {
    data: Data,
    references: ReferenceCache,
}

impl Workspace {
    fn new(chain: &PreparedChain) -> Self {
        Workspace {
            data: Data::new(chain),
            references: ReferenceCache::new(REFERENCE_CACHE_TARGETS),
        }
    }
}

/// Most rows in one IK answer: far above any arm's solution count, and a bound on the verdict.
const MAX_IK_ROWS: usize = 256;

/// Distinct IK targets whose reference solutions one grading thread keeps (about 1 KB each).
const REFERENCE_CACHE_TARGETS: usize = 4096;

/// Submissions below which a batch is graded on one thread: spawning costs more than it saves.
const SUBMISSIONS_PER_THREAD: usize = 64;

/// Grades one submission; `prefix` is `""` or `submissions[i].`.
fn grade_one(ctx: &Context, prefix: &str, s: Submission, ws: &mut Workspace) -> Result<Verdict, ApiError> {
    let data = &mut ws.data;
    let field = |name: &str| format!("{prefix}{name}");
    let n = ctx.chain.dof();
    unused(prefix, ctx.kind, &s)?;
    let mut verdict = match ctx.kind {
        GradeKind::Fk => {
            let q = ctx.joint_values(field("q"), s.q)?;
            let rows = matrix(&field("submitted"), s.submitted, 4, 4)?;
            let m = Matrix4::from_fn(|r, c| rows[r][c]);
            let v = grading::fk::grade(ctx.chain, &q, &m, &ctx.tolerance);
            ctx.budget.spend(
                prefix,
                VERDICT_FIXED_JSON_BYTES + 16 * NUMBER_JSON_BYTES + strings_json_bytes(&v.findings),
            )?;
            Verdict {
                pass: v.pass,
                position_error_m: Some(v.position_error_m),
                rotation_error_rad: Some(v.rotation_error_rad),
                max_element_error: Some(v.max_element_error),
                rigid: Some(v.rigid),
                expected: Some(Value::from(
                    (0..4)
                        .map(|r| (0..4).map(|c| v.expected[(r, c)]).collect::<Vec<f64>>())
                        .collect::<Vec<_>>(),
                )),
                findings: v.findings,
                ..Verdict::default()
            }
        }
        GradeKind::Ik => {
            let target = s
                .target
                .ok_or_else(|| ApiError::invalid(field("target"), "missing: grading \"ik\" needs the target"))?;
            if !matches!(target.orientation(), Ok(Orientation::Full)) {
                return Err(ApiError::invalid(
                    field("target"),
                    "grading needs a full target (a 4×4, or a position with a quaternion or rpy)",
                ));
            }
            let pose = target
                .to_isometry(ctx.unit)
                .map_err(|e| ApiError::in_field(field("target"), e))?;
            let mut rows = match s.submitted {
                Submitted::Rows(rows) => rows,
                // One row of numbers is one solution.
                Submitted::Vector(row) => vec![row],
            };
            if rows.len() > MAX_IK_ROWS {
                return Err(ApiError::invalid(
                    field("submitted"),
                    format!(
                        "{} rows; an IK answer has at most {MAX_IK_ROWS} (a 6-joint arm has at most 16 solutions)",
                        rows.len()
                    ),
                ));
            }
            for (i, row) in rows.iter_mut().enumerate() {
                ctx.unit.q_to_rad(ctx.chain, row);
                ctx.chain
                    .check_q(row)
                    .map_err(|e| ApiError::joint_values(format!("{prefix}submitted[{i}]"), ctx.robot, ctx.chain, e))?;
            }
            let reference = ws.references.get(ctx.chain, &pose, &ctx.tolerance);
            let v = grading::ik::grade_against(ctx.chain, &pose, reference, &rows, &ctx.tolerance, ctx.require_all);
            let rows_bytes: usize = v
                .rows
                .iter()
                .map(|r| 160 + ctx.names_json_bytes(&r.outside_limits))
                .sum();
            let references_bytes = if ctx.with_reference {
                v.reference.len() * (60 + n * NUMBER_JSON_BYTES)
            } else {
                0
            };
            ctx.budget.spend(
                prefix,
                VERDICT_FIXED_JSON_BYTES
                    + rows_bytes
                    + references_bytes
                    + (v.missing.len() + v.duplicates.len()) * 40
                    + strings_json_bytes(&v.notes),
            )?;
            let to_unit = |q: &[f64]| {
                let mut q = q.to_vec();
                ctx.unit.q_from_rad(ctx.chain, &mut q);
                q
            };
            Verdict {
                pass: v.pass,
                rows: Some(
                    v.rows
                        .iter()
                        .map(|r| RowVerdictDto {
                            valid: r.valid,
                            position_error_m: r.position_error_m,
                            rotation_error_rad: r.rotation_error_rad,
                            outside_limits: r.outside_limits.iter().map(|&i| ctx.joint_name(i)).collect(),
                            matched: r.matched,
                            branch: r.matched.and_then(|m| v.reference[m].branch).map(BranchDto),
                            duplicate_of: r.duplicate_of,
                        })
                        .collect(),
                ),
                reference: ctx.with_reference.then(|| {
                    v.reference
                        .iter()
                        .map(|r| ReferenceDto {
                            q: to_unit(&r.q),
                            branch: r.branch.map(BranchDto),
                        })
                        .collect()
                }),
                missing: Some(
                    v.missing
                        .iter()
                        .map(|&index| MissingDto {
                            index,
                            branch: v.reference[index].branch.map(BranchDto),
                        })
                        .collect(),
                ),
                duplicates: Some(v.duplicates),
                score: Some(v.score),
                complete_reference: Some(v.complete_reference),
                findings: v.notes,
                ..Verdict::default()
            }
        }
        GradeKind::Id | GradeKind::Gravity => {
            let id = ctx.kind == GradeKind::Id;
            let q = ctx.joint_values(field("q"), s.q)?;
            let mut expected = vec![0.0; n];
            // The field an overflowing answer is blamed on, as `POST /id` names it.
            let mut culprit = overflow_culprit(ctx.chain, &q, &[], &[], &[]);
            if id {
                let qd = ctx.joint_values(field("qd"), s.qd)?;
                let qdd = ctx.joint_values(field("qdd"), s.qdd)?;
                culprit = overflow_culprit(ctx.chain, &q, &qd, &qdd, &[]);
                let state = JointState {
                    q: &q,
                    qd: Some(&qd),
                    qdd: Some(&qdd),
                };
                dynamics::rnea(&ctx.dynamics, data, state, &mut expected);
            } else {
                dynamics::gravity_torques(&ctx.dynamics, data, &q, &mut expected);
            }
            if !expected.iter().all(|t| t.is_finite()) {
                return Err(overflow(prefix, culprit));
            }
            let submitted = match s.submitted {
                Submitted::Vector(v) => v,
                other => {
                    return Err(ApiError::invalid(
                        field("submitted"),
                        format!("expected an array of {n} joint torques, got {}", other.describe()),
                    ))
                }
            };
            ctx.chain
                .check_q(&submitted)
                .map_err(|e| ApiError::joint_values(field("submitted"), ctx.robot, ctx.chain, e))?;
            let mut v = vector_verdict(
                ctx,
                prefix,
                &expected,
                &submitted,
                |i| ctx.joint_name(i),
                |i| ctx.joint_name_len(i),
            )?;
            v.expected = Some(Value::from(expected));
            v
        }
        GradeKind::MassMatrix => {
            let q = ctx.joint_values(field("q"), s.q)?;
            dynamics::crba(&ctx.dynamics, data, &q);
            if !data.mass_matrix.iter().all(|m| m.is_finite()) {
                return Err(overflow(prefix, overflow_culprit(ctx.chain, &q, &[], &[], &[])));
            }
            let rows = matrix(&field("submitted"), s.submitted, n, n)?;
            let expected: Vec<f64> = (0..n * n).map(|k| data.mass_matrix[(k / n, k % n)]).collect();
            let flat: Vec<f64> = rows.into_iter().flatten().collect();
            let mut v = vector_verdict(
                ctx,
                prefix,
                &expected,
                &flat,
                |k| format!("{},{}", k / n, k % n),
                |k| decimal_len(k / n) + 1 + decimal_len(k % n),
            )?;
            v.expected = Some(Value::from(
                (0..n)
                    .map(|r| expected[r * n..(r + 1) * n].to_vec())
                    .collect::<Vec<_>>(),
            ));
            v
        }
    };
    verdict.id = s.id;
    Ok(verdict)
}

/// Digits of `k` in decimal.
fn decimal_len(k: usize) -> usize {
    k.checked_ilog10().map_or(1, |d| d as usize + 1)
}

/// Bytes `strings` take in a JSON list (before any escaping).
fn strings_json_bytes(strings: &[String]) -> usize {
    strings.iter().map(|s| s.len() + 3).sum()
}

/// The id of a submission that could not be read, when it has one.
fn submission_id(raw: &serde_json::value::RawValue) -> Option<String> {
    // Only the id is read: whatever made the submission unreadable (a number beyond f64, a
    // field of the wrong type) is skipped unread.
    #[derive(serde::Deserialize)]
    struct IdOnly {
        #[serde(default, deserialize_with = "crate::api::dto::grade::id_text")]
        id: Option<String>,
    }
    serde_json::from_str::<IdOnly>(raw.get()).ok()?.id
}

/// One submission of a batch as sent.
fn read_submission(i: usize, raw: &serde_json::value::RawValue) -> Result<Submission, ApiError> {
    read_item(
        "submissions",
        i,
        raw,
        "a submission is an object, {\"id\", …, \"submitted\"}",
        GradeRequest::unknown_field_hint,
    )
}

/// Grades a submission, or every one of `submissions`, against the service's own answer.
///
/// - `fk`: `q` and a 4×4 `submitted`. Position and rotation errors, the largest entry error;
///   a matrix that is not a rigid transform says how far off it is, and a wrong answer
///   explained by a transposed matrix or rotation, the inverse transform, or angles in the
///   wrong unit has that slip named in `findings`.
/// - `ik`: `target` and `submitted` rows. Each row is judged by its own forward kinematics
///   (so any free angle at a singular pose passes), then matched to a reference solution by
///   branch, modulo 2π, in any order: `rows`, `missing`, `duplicates`, `score`, `pass`. Without
///   a closed form (a redundant arm), validity alone decides.
/// - `id`, `gravity`, `mass_matrix`: the joint state and `submitted`; errors per entry.
///
/// Tolerances default to 1e-3 (m, rad, N·m). Every answer states the robot, chain,
/// tolerance and service version, so a grade can be reproduced.
#[utoipa::path(post, path = "/grade", operation_id = "grade", tag = "grading",
    request_body(content = GradeRequest, content_type = "application/json"),
    responses(
        (status = 200, description = "The verdict (one submission) or `results` (a batch); with `format`, Gradescope's `results.json`, JUnit XML or CSV",
            content(
                (GradeResponse = "application/json"),
                (String = "application/xml"),
                (String = "text/csv"),
            )),
        (status = 400, description = "Malformed JSON or an empty body", body = Problem, content_type = "application/problem+json"),
        (status = 404, description = "Unknown robot or link", body = Problem, content_type = "application/problem+json"),
        (status = 413, description = "Body larger than the configured limit", body = Problem, content_type = "application/problem+json"),
        (status = 415, description = "Not JSON", body = Problem, content_type = "application/problem+json"),
        (status = 422, description = "A field named by its path: missing, unused by the kind, of the wrong shape or length, non-finite; both or neither of one submission and `submissions`; an entry of `submissions` that is not an object; verdicts over the answer size limit (`response_too_large`)",
            body = Problem, content_type = "application/problem+json"),
        BodyProblems,
        BusyProblems,
    ))]
pub async fn grade(State(state): State<AppState>, request: axum::extract::Request) -> Result<Response, ApiError> {
    batch_room(&state, request.headers())?;
    let headers = request.headers().clone();
    let JsonBody(body) = JsonBody::from_request(request, &state).await?;
    let deadline = std::time::Instant::now() + state.limits.request_timeout;
    let accept = headers
        .get(header::ACCEPT)
        .and_then(|v| v.to_str().ok())
        .map(str::to_string);
    let (content_type, answer) = if body.len() <= INLINE_PARSE_BYTES {
        let request: GradeRequest = parse_json(&body)?;
        let stored = state.robot(request.robot.as_deref().unwrap_or(COBOT_ID)).await?;
        let job = Job::new(&state, stored, request, accept.as_deref())?;
        if job.request.submissions.is_none() {
            job.run(None, 1)?
        } else {
            // Graded and serialised on the pool: 10,000 verdicts are megabytes of JSON.
            state
                .pools
                .batches
                .run_on_free_threads(move |width| job.run(Some(deadline), width))
                .await??
        }
    } else {
        // A large body is parsed on the pool too (10,000 submissions take tens of
        // milliseconds to read), not on the async runtime's threads.
        let pool_state = state.clone();
        state
            .pools
            .batches
            .run_on_free_threads(move |width| {
                let request: GradeRequest = parse_json(&body)?;
                let stored = pool_state.robot_blocking(request.robot.as_deref().unwrap_or(COBOT_ID))?;
                Job::new(&pool_state, stored, request, accept.as_deref())?.run(Some(deadline), width)
            })
            .await??
    };
    Ok(([(header::CONTENT_TYPE, content_type)], answer).into_response())
}

/// A grading request bound to its robot, chain and output format, its batch size checked.
struct Job {
    format: GradeFormat,
    robot: std::sync::Arc<Robot>,
    chain: std::sync::Arc<PreparedChain>,
    id: String,
    request: GradeRequest,
    max_answer_bytes: usize,
}

impl Job {
    /// `stored` is the robot `request.robot` names, already found.
    fn new(
        state: &AppState,
        stored: std::sync::Arc<crate::store::StoredRobot>,
        request: GradeRequest,
        accept: Option<&str>,
    ) -> Result<Job, ApiError> {
        let format =
            GradeFormat::choose(request.format.as_deref(), accept).map_err(|e| ApiError::invalid("format", e))?;
        let chain = stored
            .kinematics
            .chain_in(&state.chains, request.base.as_deref(), request.tip.as_deref())?;
        if let Some(submissions) = &request.submissions {
            check_batch_len(state, "submissions", submissions.len())?;
            check_response_bytes(
                state.limits.max_response_bytes,
                "submissions",
                submissions.len().saturating_mul(VERDICT_JSON_BYTES),
                "this batch",
            )?;
        }
        Ok(Job {
            format,
            robot: stored.kinematics.robot().clone(),
            chain,
            id: stored.id.clone(),
            request,
            max_answer_bytes: state.limits.max_response_bytes,
        })
    }

    /// Grades on up to `width` threads; the answer's media type and bytes.
    fn run(self, deadline: Option<std::time::Instant>, width: usize) -> Result<(&'static str, Vec<u8>), ApiError> {
        let max = self.max_answer_bytes;
        let response = grade_request(&self.robot, &self.chain, &self.id, self.request, deadline, max, width)?;
        let bytes = match self.format {
            GradeFormat::Json => grade_formats::json(response, width),
            other => render(&response, other).into_bytes(),
        };
        // The verdicts' estimate bounds what is built; this bounds what is sent, whatever
        // the format.
        check_response_bytes(max, "submissions", bytes.len(), "this grading request")?;
        Ok((self.format.content_type(), bytes))
    }
}

/// One submission of a batch: its verdict, or its error with its index (and id, when it
/// could be read).
fn grade_item(
    ctx: &Context,
    index: usize,
    raw: &RawValue,
    ws: &mut Workspace,
    deadline: Option<std::time::Instant>,
    cancel: Option<&std::sync::atomic::AtomicBool>,
) -> GradeItem {
    let failed = |id: Option<String>, e: ApiError| GradeItem::Error {
        id,
        error: ItemError {
            index,
            error: e.problem(),
        },
    };
    let gone = cancel.is_some_and(|c| c.load(std::sync::atomic::Ordering::Relaxed));
    if gone || deadline.is_some_and(|d| std::time::Instant::now() > d) {
        return failed(None, ApiError::Timeout);
    }
    if ctx.budget.is_spent() {
        // The request is refused whole: the rest is not graded.
        return failed(None, ctx.budget.too_large("submissions"));
    }
    match read_submission(index, raw) {
        Ok(s) => {
            let id = s.id.clone();
            match grade_one(ctx, &format!("submissions[{index}]."), s, ws) {
                Ok(v) => GradeItem::Verdict(v),
                Err(e) => failed(id, e),
            }
        }
        Err(e) => failed(submission_id(raw), e),
    }
}

/// Grades a request's submission or submissions on `chain` of `robot` (stored as `id`): the
/// endpoint's work, and the command line's. A batch is spread over up to `workers` threads
/// (in order, whatever the count). Past `deadline`, a batch starts no further submissions;
/// verdicts that would answer more than `max_answer_bytes` (in JSON) refuse the request.
pub fn grade_request(
    robot: &Robot,
    chain: &PreparedChain,
    id: &str,
    request: GradeRequest,
    deadline: Option<std::time::Instant>,
    max_answer_bytes: usize,
    workers: usize,
) -> Result<GradeResponse, ApiError> {
    let t = request.tolerance.unwrap_or_default();
    let defaults = Tolerance::default();
    let tolerance = Tolerance {
        position_m: t.position_m.unwrap_or(defaults.position_m),
        rotation_rad: t.rotation_rad.unwrap_or(defaults.rotation_rad),
        torque: t.torque.unwrap_or(defaults.torque),
        relative: t.relative.unwrap_or(defaults.relative),
    };
    for (name, value) in [
        ("tolerance.position_m", tolerance.position_m),
        ("tolerance.rotation_rad", tolerance.rotation_rad),
        ("tolerance.torque", tolerance.torque),
    ] {
        if value.is_nan() || value <= 0.0 {
            return Err(ApiError::invalid(
                name,
                format!("a tolerance must be positive, got {value:?}"),
            ));
        }
    }
    // Infinite tolerances would pass anything; a relative one of 1 already allows 100 %.
    for (name, value) in [
        ("tolerance.position_m", tolerance.position_m),
        ("tolerance.rotation_rad", tolerance.rotation_rad),
        ("tolerance.torque", tolerance.torque),
    ] {
        if value.is_infinite() {
            return Err(ApiError::invalid(name, "a tolerance must be finite"));
        }
    }
    if !(0.0..=1.0).contains(&tolerance.relative) {
        return Err(ApiError::invalid(
            "tolerance.relative",
            format!(
                "a relative tolerance is from 0 to 1 (1e-3 is 0.1 %), got {:?}",
                tolerance.relative
            ),
        ));
    }
    let payload = match &request.payload {
        Some(p) => Some(crate::api::routes::dynamics::payload(p)?),
        None => None,
    };
    let gravity = crate::api::routes::dynamics::gravity_of(request.gravity)?;
    let ChainNames { base, tip, joints } = chain.names().clone();
    let mut response = GradeResponse {
        kind: request.kind,
        robot: id.to_string(),
        base,
        tip,
        joints,
        angle_unit: request.angle_unit,
        tolerance: ToleranceUsed {
            position_m: tolerance.position_m,
            rotation_rad: tolerance.rotation_rad,
            torque: tolerance.torque,
            relative: tolerance.relative,
        },
        family: (request.kind == GradeKind::Ik).then(|| chain.ik().family()).flatten(),
        service_version: env!("CARGO_PKG_VERSION"),
        verdict: None,
        results: None,
    };
    let settings = Settings {
        kind: request.kind,
        unit: request.angle_unit,
        tolerance,
        require_all: request.require_all.unwrap_or(true),
        with_reference: request.with_reference,
        gravity,
    };
    let budget = AnswerBudget::new(max_answer_bytes);
    let ctx = settings.context(robot, chain, payload.as_ref(), &budget);
    match request.submissions {
        None => {
            let submitted = request.submitted.ok_or_else(|| {
                ApiError::invalid(
                    "submitted",
                    "missing: the answer to grade (or \"submissions\", a list of them)",
                )
            })?;
            let submission = Submission {
                id: request.id,
                q: request.q,
                qd: request.qd,
                qdd: request.qdd,
                target: request.target,
                submitted,
            };
            response.verdict = Some(grade_one(&ctx, "", submission, &mut Workspace::new(chain))?);
        }
        Some(submissions) => {
            let given = [
                ("id", request.id.is_some()),
                ("q", request.q.is_some()),
                ("qd", request.qd.is_some()),
                ("qdd", request.qdd.is_some()),
                ("target", request.target.is_some()),
                ("submitted", request.submitted.is_some()),
            ];
            if let Some((name, _)) = given.iter().find(|(_, g)| *g) {
                return Err(ApiError::invalid(
                    *name,
                    "give either one submission (its fields at the top level) or \"submissions\", not both",
                ));
            }
            // A submission's fields are read and graded on its own (one student's slip does
            // not fail the class), but an entry that is not even an object is the grader's
            // programming error: it fails the request.
            if let Some(i) = submissions
                .iter()
                .position(|raw| !raw.get().trim_start().starts_with('{'))
            {
                return Err(ApiError::invalid(
                    format!("submissions[{i}]"),
                    "a submission is an object, {\"id\", …, \"submitted\"}",
                ));
            }
            // Read here, on the pool thread: the threads spawned below check it too.
            let cancel = crate::api::pools::cancel_flag();
            let grade_from = |first: usize, chunk: &[Box<RawValue>]| -> Vec<GradeItem> {
                let mut ws = Workspace::new(chain);
                chunk
                    .iter()
                    .enumerate()
                    .map(|(offset, raw)| grade_item(&ctx, first + offset, raw, &mut ws, deadline, cancel.as_deref()))
                    .collect()
            };
            let threads = threads_for(workers, submissions.len(), SUBMISSIONS_PER_THREAD);
            // Contiguous chunks, one per thread, joined back in order.
            let results = in_parts(&submissions, threads, grade_from);
            if budget.is_spent() {
                return Err(budget.too_large("submissions"));
            }
            response.results = Some(results);
        }
    }
    Ok(response)
}

impl RequestHints for ExercisesRequest {
    fn wrong_type_hint(path: &str, found: &str) -> Option<&'static str> {
        match (path, found) {
            ("kind", "nothing") => Some("\"fk\", \"ik\" or \"id\""),
            ("count", "nothing") => Some("how many exercises, 1 to 1000"),
            ("seed", "nothing") => Some("any whole number from 0: the same seed gives the same set"),
            _ => None,
        }
    }
}

/// Most exercises in one set.
const MAX_EXERCISES: usize = 1000;

/// A reproducible exercise set: `count` questions of `kind` (`fk`, `ik`, `id`) from `seed`,
/// cycling through the `include`d categories. The same robot, chain, kind, seed and
/// categories give the same set on every server of the same major version (a golden test pins
/// it). Answers only with `"with_answers": true`, which needs a grader or admin token
/// (`Authorization: Bearer …`).
#[utoipa::path(post, path = "/exercises", operation_id = "exercises", tag = "grading",
    request_body(content = ExercisesRequest, content_type = "application/json"),
    responses(
        (status = 200, description = "The exercises", body = ExercisesResponse),
        (status = 400, description = "Malformed JSON or an empty body", body = Problem, content_type = "application/problem+json"),
        (status = 404, description = "Unknown robot or link", body = Problem, content_type = "application/problem+json"),
        (status = 401, description = "`with_answers` without a grader or admin token, or with a wrong one", body = Problem, content_type = "application/problem+json"),
        (status = 403, description = "`with_answers` on a server without grader or admin tokens", body = Problem, content_type = "application/problem+json"),
        (status = 413, description = "Body larger than the configured limit", body = Problem, content_type = "application/problem+json"),
        (status = 415, description = "Not JSON", body = Problem, content_type = "application/problem+json"),
        (status = 422, description = "An unknown kind or category, `unreachable` for a kind other than `ik`, a count out of range, an invalid chain, a set whose answer would exceed the size limit (`response_too_large`), a robot whose limits or origins (near ±1e308) make an exercise overflow", body = Problem, content_type = "application/problem+json"),
        BodyProblems,
        BusyProblems,
    ),
    security((), ("bearer" = [])))]
pub async fn exercises(
    State(state): State<AppState>,
    headers: HeaderMap,
    ApiJson(request): ApiJson<ExercisesRequest>,
) -> Result<Reply<ExercisesResponse>, ApiError> {
    use crate::grading::exercises::Category;
    if request.with_answers {
        state.tokens.authorize(&headers, Action::Answers)?;
    }
    if !matches!(request.kind.as_str(), "fk" | "ik" | "id") {
        return Err(ApiError::invalid(
            "kind",
            format!(
                "unknown kind \"{}\"; expected \"fk\", \"ik\" or \"id\"",
                crate::model::clip(&request.kind, 40)
            ),
        ));
    }
    if request.count == 0 || request.count > MAX_EXERCISES {
        return Err(ApiError::invalid(
            "count",
            format!("from 1 to {MAX_EXERCISES} exercises, got {}", request.count),
        ));
    }
    let names = request.include.clone().unwrap_or_else(|| vec!["generic".into()]);
    let mut categories = Vec::new();
    for (i, name) in names.iter().enumerate() {
        match Category::parse(name) {
            Some(Category::Unreachable) if request.kind != "ik" => {
                return Err(ApiError::invalid(
                    format!("include[{i}]"),
                    "\"unreachable\" is for IK exercises",
                ))
            }
            Some(c) => categories.push(c),
            None => {
                return Err(ApiError::invalid(
                    format!("include[{i}]"),
                    format!(
                        "unknown category \"{}\"; expected generic, near_singular, singular, unreachable or boundary",
                        crate::model::clip(name, 40)
                    ),
                ))
            }
        }
    }
    if categories.is_empty() {
        return Err(ApiError::invalid("include", "give at least one category"));
    }
    let (stored, chain) = state
        .robot_chain(
            request.robot.as_deref(),
            request.base.as_deref(),
            request.tip.as_deref(),
        )
        .await?;
    let n = chain.dof();
    let numbers = match (request.kind.as_str(), request.with_answers) {
        ("fk", answers) => n + if answers { 16 } else { 0 },
        // A 6R arm has at most 16 solutions; the closed forms here give at most 8.
        ("ik", answers) => 16 + if answers { 16 * n } else { 0 },
        (_, answers) => 3 * n + if answers { n } else { 0 },
    };
    check_response_bytes(
        state.limits.max_response_bytes,
        "count",
        request.count.saturating_mul(120 + numbers * NUMBER_JSON_BYTES),
        "this exercise set",
    )?;
    // Generating a set (and its answers: IK solutions, inverse dynamics) and writing its
    // megabytes of JSON is the work of a batch: on the batch pool, off the threads that
    // answer everyone else.
    let id = stored.id.clone();
    state
        .pools
        .batches
        .run(move || serialized(&exercise_set(id, &chain, request, &categories)?))
        .await?
}

/// The exercise set `request` asks of `chain` (of the robot stored as `id`), in `categories`;
/// refused when an exercise's numbers overflow (a URDF's limits or origins near ±1e308),
/// since nobody could answer or grade it.
fn exercise_set(
    id: String,
    chain: &PreparedChain,
    request: ExercisesRequest,
    categories: &[crate::grading::exercises::Category],
) -> Result<ExercisesResponse, ApiError> {
    use crate::grading::exercises::{generate, Category};
    let ChainNames { base, tip, joints } = chain.names().clone();
    let unit = request.angle_unit;
    let in_unit = |q: &[f64]| {
        let mut q = q.to_vec();
        unit.q_from_rad(chain, &mut q);
        q
    };
    let rows = |t: &nalgebra::IsometryMatrix3<f64>| {
        let h = t.to_homogeneous();
        let mut m = [[0.0; 4]; 4];
        for (r, row) in m.iter_mut().enumerate() {
            for (c, v) in row.iter_mut().enumerate() {
                *v = h[(r, c)];
            }
        }
        m
    };
    let mut notes = Vec::new();
    let closed_form = chain.ik().family().is_some();
    if request.kind == "ik" && request.with_answers && !closed_form {
        notes.push(
            "no closed form applies to this chain: each IK answer is the one configuration the target was made from, \
             among infinitely many (or the several a numeric search finds)"
                .to_string(),
        );
    }
    let gravity = nalgebra::Vector3::from(dynamics::STANDARD_GRAVITY);
    let d = Dynamics::new(chain, gravity, None);
    let mut data = Data::new(chain);
    let questions = generate(chain, &request.kind, request.seed, request.count, categories);
    let exercises = questions
        .into_iter()
        .map(|question| {
            let answer = request.with_answers.then(|| match request.kind.as_str() {
                "fk" => Value::from(
                    rows(&chain.tip_pose(&question.q))
                        .iter()
                        .map(|r| r.to_vec())
                        .collect::<Vec<_>>(),
                ),
                "ik" => {
                    let solutions: Vec<Vec<f64>> = if let (true, Some(target)) = (closed_form, &question.target) {
                        chain
                            .solve_ik(
                                target,
                                None,
                                crate::kinematics::ik::LimitsMode::Flag,
                                &Default::default(),
                            )
                            .map(|a| a.solutions.into_iter().map(|s| in_unit(&s.q)).collect())
                            .unwrap_or_default()
                    } else if question.category == Category::Unreachable {
                        Vec::new()
                    } else {
                        vec![in_unit(&question.q)]
                    };
                    Value::from(solutions)
                }
                _ => {
                    let mut tau = vec![0.0; chain.dof()];
                    let state = JointState {
                        q: &question.q,
                        qd: Some(&question.qd),
                        qdd: Some(&question.qdd),
                    };
                    dynamics::rnea(&d, &mut data, state, &mut tau);
                    Value::from(tau)
                }
            });
            let (q, target) = match request.kind.as_str() {
                "ik" => (None, question.target.as_ref().map(rows)),
                _ => (Some(in_unit(&question.q)), None),
            };
            let id = request.kind == "id";
            let exercise = Exercise {
                id: question.id,
                category: question.category.as_str(),
                q,
                qd: id.then(|| in_unit(&question.qd)),
                qdd: id.then(|| in_unit(&question.qdd)),
                target,
                answer,
            };
            if exercise.is_finite() {
                Ok(exercise)
            } else {
                Err(ApiError::invalid(
                    "robot",
                    format!(
                        "exercise {} overflows: this robot's joint limits or origins are too large (near ±1e308) \
                         for its joint values, poses or torques to be numbers",
                        exercise.id
                    ),
                ))
            }
        })
        .collect::<Result<_, _>>()?;
    Ok(ExercisesResponse {
        robot: id,
        base,
        tip,
        joints,
        kind: request.kind,
        seed: request.seed,
        angle_unit: unit,
        service_version: env!("CARGO_PKG_VERSION"),
        exercises,
        notes,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::kinematics::RobotKinematics;
    use crate::model::{urdf, ScanLimits};

    #[test]
    fn a_decimal_length_is_that_of_the_written_number() {
        for k in (0..2000).chain([usize::MAX / 10, usize::MAX]) {
            assert_eq!(decimal_len(k), k.to_string().len(), "{k}");
        }
    }

    fn graded(body: &str, max_answer_bytes: usize) -> Result<GradeResponse, ApiError> {
        let kin =
            RobotKinematics::new(urdf::parse(crate::store::COBOT_URDF.as_bytes(), &ScanLimits::default()).unwrap());
        let chain = kin.default_chain().unwrap();
        let request: GradeRequest = parse_json(body.as_bytes()).unwrap();
        grade_request(kin.robot(), chain, COBOT_ID, request, None, max_answer_bytes, 2)
    }

    #[test]
    fn verdicts_beyond_the_answer_budget_refuse_the_request() {
        let pose = "[[1,0,0,0.5],[0,1,0,0.1],[0,0,1,0.4],[0,0,0,1]]";
        let q = "[0.1,0.2,0.3,0.4,0.5,0.6]";
        let fk_batch = |count: usize| {
            let one = format!(r#"{{"q":{q},"submitted":{pose}}}"#);
            format!(r#"{{"kind":"fk","submissions":[{}]}}"#, vec![one; count].join(","))
        };
        // About 740 bytes a verdict: 100 take about 74 KB.
        let answer = graded(&fk_batch(100), 100_000).unwrap();
        // The estimate is above what is written, and not far.
        let written = serde_json::to_vec(&answer.results).unwrap().len();
        assert!((40_000..=73_600).contains(&written), "{written} bytes");
        assert_eq!(answer.results.unwrap().len(), 100);
        let refused = graded(&fk_batch(100), 50_000).unwrap_err();
        assert!(
            matches!(
                refused,
                ApiError::ResponseTooLarge {
                    field: "submissions",
                    ..
                }
            ),
            "{refused:?}"
        );
        // One IK answer of 256 rows: each row's verdict counts.
        let rows = vec![q; 256].join(",");
        let ik = format!(r#"{{"kind":"ik","target":{pose},"submitted":[{rows}]}}"#);
        assert!(graded(&ik, 200_000).is_ok());
        let refused = graded(&ik, 20_000).unwrap_err();
        assert!(
            matches!(refused, ApiError::ResponseTooLarge { field: "submitted", .. }),
            "{refused:?}"
        );
    }
}
