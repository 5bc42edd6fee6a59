//! `POST /id`, `/gravity`, `/mass-matrix`, `/nle`, `/fd`: one handler shape, five quantities.

use std::sync::Arc;

use axum::extract::State;
use nalgebra::{Matrix3, SymmetricEigen, Vector3};

use crate::api::batch::{check_batch_len, check_response_bytes, per_item, read_item, reply, Reply};
use crate::api::dto::dynamics::{
    DynamicsAnswer, DynamicsRequest, DynamicsResponse, DynamicsSample, PayloadDto, MAX_GRAVITY, MAX_PAYLOAD_DISTANCE,
    MAX_PAYLOAD_INERTIA, MAX_PAYLOAD_MASS,
};
use crate::api::dto::input::JointValues;
use crate::api::dto::AngleUnit;
use crate::api::error::{clip, ApiError, Problem, SingularCause};
use crate::api::extract::{in_element_of, ApiJson, RequestHints};
use crate::api::routes::fk::{limit_warnings, MAX_WARNINGS};
use crate::api::routes::{BodyProblems, BusyProblems};
use crate::api::AppState;
use crate::dynamics::{self, Data, Dynamics, DynamicsError, JointState, Payload};
use crate::kinematics::{Chain, PreparedChain};
use crate::model::Robot;

impl RequestHints for DynamicsRequest {
    fn unknown_field_hint(field: &str) -> Option<&'static str> {
        match field {
            "target" | "targets" | "seed" => Some("did you mean POST /ik?"),
            "qs" => Some("a batch of states is \"samples\": [{\"q\": […], …}, …]"),
            "v" | "a" | "dq" | "ddq" | "velocity" | "velocities" | "acceleration" | "accelerations" | "qdot"
            | "qddot" | "q_dot" | "q_ddot" | "acc" | "accel" | "vel" => {
                Some("velocities are \"qd\", accelerations \"qdd\"")
            }
            "torque" | "torques" | "effort" => Some("torques are \"tau\""),
            "g" => Some("gravity is \"gravity\": [gx, gy, gz]"),
            _ => None,
        }
    }

    fn wrong_type_hint(path: &str, found: &str) -> Option<&'static str> {
        (found == "an array" && in_element_of(path, &["q", "qd", "qdd", "tau"]))
            .then_some("one state's values are numbers; a batch of states is \"samples\": [{\"q\": […], …}, …]")
    }
}

/// Most work one request may ask for, in floating-point operations (about two seconds of one
/// core): beyond it the request is refused before any work, as an answer over the size limit
/// is.
const MAX_WORK: f64 = 2e9;

/// Refuses a request whose computation would exceed [`MAX_WORK`], saying how to split it.
fn check_work(chain: &Chain, quantity: Quantity, samples: usize) -> Result<(), ApiError> {
    let bodies = (chain.steps.len() + chain.branches.len()) as f64;
    let n = chain.dof() as f64;
    let per_sample = match quantity {
        Quantity::InverseDynamics | Quantity::Gravity | Quantity::NonlinearEffects => 300.0 * bodies,
        Quantity::MassMatrix => 300.0 * bodies + 20.0 * bodies * bodies,
        Quantity::ForwardDynamics => 600.0 * bodies + 20.0 * bodies * bodies + n * n * n / 3.0,
    };
    let total = per_sample * samples as f64;
    if total <= MAX_WORK {
        return Ok(());
    }
    let fits = (MAX_WORK / per_sample).floor() as usize;
    let (field, advice) = if samples > 1 && fits >= 1 {
        ("samples", format!("split it into batches of at most {fits} samples"))
    } else {
        ("q", "this chain is too long for one request of this kind".to_string())
    };
    Err(ApiError::TooMuchWork {
        field,
        detail: format!(
            "this request would need about {total:.1e} operations ({} joints, {samples} sample{}), over the limit of \
             {MAX_WORK:.0e} per request; {advice}",
            chain.dof(),
            if samples == 1 { "" } else { "s" }
        ),
    })
}

/// Longest chain whose mass matrix a single request computes on the async runtime (a few
/// microseconds); longer ones go to the blocking pool.
const INLINE_MASS_MATRIX_DOF: usize = 32;

/// What an endpoint computes.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Quantity {
    InverseDynamics,
    Gravity,
    MassMatrix,
    NonlinearEffects,
    ForwardDynamics,
}

impl Quantity {
    fn endpoint(self) -> &'static str {
        match self {
            Quantity::InverseDynamics => "POST /id",
            Quantity::Gravity => "POST /gravity",
            Quantity::MassMatrix => "POST /mass-matrix",
            Quantity::NonlinearEffects => "POST /nle",
            Quantity::ForwardDynamics => "POST /fd",
        }
    }

    /// Whether it reads `qd`, `qdd`, `tau`.
    fn reads(self) -> [bool; 3] {
        match self {
            Quantity::InverseDynamics => [true, true, false],
            Quantity::Gravity | Quantity::MassMatrix => [false, false, false],
            Quantity::NonlinearEffects => [true, false, false],
            Quantity::ForwardDynamics => [true, false, true],
        }
    }

    /// The fields it takes, for messages.
    fn fields(self) -> &'static str {
        match self {
            Quantity::InverseDynamics => "q, qd and qdd",
            Quantity::Gravity | Quantity::MassMatrix => "q alone",
            Quantity::NonlinearEffects => "q and qd",
            Quantity::ForwardDynamics => "q, qd and tau",
        }
    }

    /// Bytes of one answer in JSON, roughly.
    fn answer_bytes(self, n: usize) -> usize {
        match self {
            Quantity::MassMatrix => 24 * n * n + 8 * n + 32,
            _ => 24 * n + 32,
        }
    }

    /// Whether it builds `M(q)`.
    fn uses_mass_matrix(self) -> bool {
        matches!(self, Quantity::MassMatrix | Quantity::ForwardDynamics)
    }

    /// Whether its answer is torques the motors must produce (to compare with effort limits).
    fn answers_torques(self) -> bool {
        matches!(
            self,
            Quantity::InverseDynamics | Quantity::Gravity | Quantity::NonlinearEffects
        )
    }
}

/// One joint state as sent, before units and lengths are checked.
struct Sent {
    q: Option<JointValues>,
    qd: Option<JointValues>,
    qdd: Option<JointValues>,
    tau: Option<JointValues>,
}

/// A joint state with the fields the endpoint reads, in SI units (rad, m).
struct StateValues {
    q: Vec<f64>,
    qd: Vec<f64>,
    qdd: Vec<f64>,
    tau: Vec<f64>,
}

/// What every state of a request is evaluated in.
struct Context<'a> {
    robot: &'a Robot,
    chain: &'a Chain,
    dynamics: Dynamics<'a>,
    quantity: Quantity,
    unit: AngleUnit,
}

/// The fields the endpoint reads, present, and none it does not; `prefix` is `""` or
/// `samples[i].`.
fn take_fields(quantity: Quantity, prefix: &str, sent: Sent) -> Result<Sent, ApiError> {
    if sent.q.is_none() {
        let message = if prefix.is_empty() {
            format!(
                "missing: {} takes {} (or \"samples\", a list of them)",
                quantity.endpoint(),
                quantity.fields()
            )
        } else {
            "missing: every sample needs its joint values".to_string()
        };
        return Err(ApiError::invalid(format!("{prefix}q"), message));
    }
    let reads = quantity.reads();
    for ((name, given), wanted) in [
        ("qd", sent.qd.is_some()),
        ("qdd", sent.qdd.is_some()),
        ("tau", sent.tau.is_some()),
    ]
    .into_iter()
    .zip(reads)
    {
        let message = match (wanted, given) {
            (true, false) => {
                let what = match name {
                    "qd" => "joint velocities (zeros for a chain at rest)",
                    "qdd" => "joint accelerations",
                    _ => "joint torques",
                };
                format!(
                    "missing: {} takes {}; give the {what}",
                    quantity.endpoint(),
                    quantity.fields()
                )
            }
            (false, true) => {
                let instead = match name {
                    "tau" => "POST /fd takes q, qd, tau (forward dynamics)",
                    _ => "POST /id takes q, qd, qdd; POST /nle takes q, qd",
                };
                format!(
                    "{} takes {}, not {name}; {instead}",
                    quantity.endpoint(),
                    quantity.fields()
                )
            }
            _ => continue,
        };
        return Err(ApiError::invalid(format!("{prefix}{name}"), message));
    }
    Ok(sent)
}

/// Joint values in SI units, checked against the chain's length and for finite values.
fn values(ctx: &Context, field: (&str, &str), sent: Option<JointValues>, convert: bool) -> Result<Vec<f64>, ApiError> {
    let Some(JointValues(mut v)) = sent else {
        return Ok(vec![0.0; ctx.chain.dof()]);
    };
    if convert {
        ctx.unit.q_to_rad(ctx.chain, &mut v);
    }
    ctx.chain
        .check_q(&v)
        .map_err(|e| ApiError::joint_values(format!("{}{}", field.0, field.1), ctx.robot, ctx.chain, e))?;
    Ok(v)
}

fn read_state(ctx: &Context, prefix: &str, sent: Sent) -> Result<StateValues, ApiError> {
    let sent = take_fields(ctx.quantity, prefix, sent)?;
    Ok(StateValues {
        q: values(ctx, (prefix, "q"), sent.q, true)?,
        qd: values(ctx, (prefix, "qd"), sent.qd, true)?,
        qdd: values(ctx, (prefix, "qdd"), sent.qdd, true)?,
        tau: values(ctx, (prefix, "tau"), sent.tau, false)?,
    })
}

/// Adds `warning` unless the answer already has [`MAX_WARNINGS`] (then says so once).
fn push_warning(out: &mut Vec<String>, warning: impl FnOnce() -> String) {
    if out.len() < MAX_WARNINGS {
        out.push(warning());
    } else if out.len() == MAX_WARNINGS {
        out.push(format!(
            "… and more (only the first {MAX_WARNINGS} warnings are listed)"
        ));
    }
}

/// A number for a warning: 6 decimals, or scientific beyond a million.
fn shown(v: f64) -> String {
    if v.abs() < 1e6 {
        format!("{v:.6}")
    } else {
        format!("{v:.3e}")
    }
}

/// Velocities beyond the URDF's velocity limits, and torques beyond its effort limits.
fn rate_and_effort_warnings(
    ctx: &Context,
    prefix: &str,
    state: &StateValues,
    tau: Option<&[f64]>,
    out: &mut Vec<String>,
) {
    let limits = |i: usize| ctx.robot.joints[ctx.chain.joints[i]].limits;
    let name = |i: usize| clip(&ctx.robot.joints[ctx.chain.joints[i]].name, 80);
    if ctx.quantity.reads()[0] {
        for (i, &v) in state.qd.iter().enumerate() {
            if let Some(max) = limits(i)
                .and_then(|l| l.velocity)
                .filter(|&max| v.abs() > max && max > 0.0)
            {
                let (value, max, unit) = if ctx.chain.rotational[i] {
                    (
                        ctx.unit.from_rad(v),
                        ctx.unit.from_rad(max),
                        format!("{}/s", ctx.unit.as_str()),
                    )
                } else {
                    (v, max, "m/s".to_string())
                };
                push_warning(out, || {
                    format!(
                        "{prefix}qd[{i}] = {} {unit} is beyond joint '{}' velocity limit {} {unit}",
                        shown(value),
                        name(i),
                        shown(max)
                    )
                });
            }
        }
    }
    let Some(tau) = tau else { return };
    // Torques the request sent are named by their field; torques answered by the answer's
    // field (tau or nle), after the sample they belong to.
    let label = if ctx.quantity.answers_torques() {
        let field = if ctx.quantity == Quantity::NonlinearEffects {
            "nle"
        } else {
            "tau"
        };
        match prefix.strip_suffix('.') {
            Some(sample) => format!("{sample}: the answer's {field}"),
            None => format!("the answer's {field}"),
        }
    } else {
        format!("{prefix}tau")
    };
    for (i, &t) in tau.iter().enumerate() {
        if let Some(max) = limits(i)
            .and_then(|l| l.effort)
            .filter(|&max| t.abs() > max && max > 0.0)
        {
            let unit = if ctx.chain.rotational[i] { "N·m" } else { "N" };
            push_warning(out, || {
                format!(
                    "{label}[{i}] = {} {unit} is beyond joint '{}' effort limit {} {unit}",
                    shown(t),
                    name(i),
                    shown(max)
                )
            });
        }
    }
}

/// The endpoint's quantity at one state; `prefix` names the state's fields in messages.
fn evaluate(
    ctx: &Context,
    prefix: &str,
    sent: Sent,
    data: &mut Data,
    warnings: &mut Vec<String>,
) -> Result<DynamicsAnswer, ApiError> {
    let state = read_state(ctx, prefix, sent)?;
    let n = ctx.chain.dof();
    let d = &ctx.dynamics;
    let mut answer = DynamicsAnswer::default();
    let mut out = vec![0.0; n];
    match ctx.quantity {
        Quantity::InverseDynamics => {
            let motion = JointState {
                q: &state.q,
                qd: Some(&state.qd),
                qdd: Some(&state.qdd),
            };
            dynamics::rnea(d, data, motion, &mut out);
            answer.tau = Some(out);
        }
        Quantity::Gravity => {
            dynamics::gravity_torques(d, data, &state.q, &mut out);
            answer.tau = Some(out);
        }
        Quantity::NonlinearEffects => {
            dynamics::nonlinear_effects(d, data, &state.q, &state.qd, &mut out);
            answer.nle = Some(out);
        }
        Quantity::MassMatrix => {
            dynamics::crba(d, data, &state.q);
            answer.mass_matrix = Some(
                data.mass_matrix
                    .row_iter()
                    .map(|r| r.iter().copied().collect())
                    .collect(),
            );
        }
        Quantity::ForwardDynamics => {
            dynamics::forward_dynamics(d, data, &state.q, &state.qd, &state.tau, &mut out)
                .map_err(|e| singular(ctx, e))?;
            ctx.unit.q_from_rad(ctx.chain, &mut out);
            answer.qdd = Some(out);
        }
    }
    if !answer.is_finite() {
        let reads = ctx.quantity.reads();
        fn read(on: bool, v: &[f64]) -> &[f64] {
            if on {
                v
            } else {
                &[]
            }
        }
        let culprit = overflow_culprit(
            ctx.chain,
            &state.q,
            read(reads[0], &state.qd),
            read(reads[1], &state.qdd),
            read(reads[2], &state.tau),
        );
        return Err(overflow(prefix, culprit));
    }
    limit_warnings(
        ctx.robot,
        ctx.chain,
        &state.q,
        ctx.unit,
        format_args!("{prefix}q"),
        warnings,
    );
    let torques = if ctx.quantity.answers_torques() {
        answer.tau.as_deref().or(answer.nle.as_deref())
    } else if ctx.quantity == Quantity::ForwardDynamics {
        Some(&state.tau[..])
    } else {
        None
    };
    rate_and_effort_warnings(ctx, prefix, &state, torques, warnings);
    Ok(answer)
}

/// Values up to this size (qd², qdd, tau, prismatic q) cannot overflow an answer on their
/// own: with them, the robot's masses, inertias or lengths did.
const MODEST_VALUES: f64 = 1e6;

/// The field whose size most likely overflowed an answer: the rates and torques scale it
/// (squared, for `qd`), prismatic positions move lever arms; gravity and the payload were
/// bounded when read. Fields an endpoint does not read are empty. `None` when every value is
/// modest: the robot's own numbers overflowed (a URDF may give masses up to 1.8e308 kg).
pub(crate) fn overflow_culprit(chain: &Chain, q: &[f64], qd: &[f64], qdd: &[f64], tau: &[f64]) -> Option<&'static str> {
    let largest = |v: &[f64]| v.iter().fold(0.0f64, |m, x| m.max(x.abs()));
    let prismatic = q
        .iter()
        .zip(&chain.rotational)
        .filter(|(_, &r)| !r)
        .fold(0.0f64, |m, (x, _)| m.max(x.abs()));
    let candidates = [
        ("qd", largest(qd).powi(2)),
        ("qdd", largest(qdd)),
        ("tau", largest(tau)),
        ("q", prismatic),
    ];
    let (name, size) = candidates.iter().fold(
        ("q", 0.0),
        |best, &(name, size)| if size > best.1 { (name, size) } else { best },
    );
    (size > MODEST_VALUES).then_some(name)
}

/// The problem of an answer that overflowed: the field `culprit` names (after `prefix`, an
/// entry's path in a batch), or the robot.
pub(crate) fn overflow(prefix: impl std::fmt::Display, culprit: Option<&str>) -> ApiError {
    match culprit {
        Some(field) => ApiError::invalid(
            format!("{prefix}{field}"),
            "the values are so large that the answer overflows",
        ),
        None => ApiError::invalid(
            "robot",
            "the robot's masses, inertias or link lengths are so large that the answer overflows, even at these \
             modest values: check the URDF's <inertial> elements and origins",
        ),
    }
}

/// A singular `M` as the problem naming its joint and the likely cause.
fn singular(ctx: &Context, e: DynamicsError) -> ApiError {
    let DynamicsError::SingularMassMatrix { index, moves_nothing } = e;
    let cause = if !ctx.dynamics.moves_mass() {
        SingularCause::ChainMovesNoMass
    } else if moves_nothing {
        SingularCause::JointMovesNoMass
    } else {
        SingularCause::Configuration
    };
    ApiError::SingularMassMatrix {
        joint: ctx.robot.joints[ctx.chain.joints[index]].name.clone(),
        index,
        cause,
    }
}

// The largest payload mass (kg), centre-of-mass distance (m) and inertia entry (kg·m²), and
// the largest gravity (m/s²) accepted, are the document's (`dto::dynamics`): far beyond any
// robot's payload, and small enough that no answer overflows.

/// The payload in core units, checked: mass >= 0, inertia symmetric positive semi-definite,
/// all of it within bounds no real payload reaches.
pub(crate) fn payload(dto: &PayloadDto) -> Result<Payload, ApiError> {
    if dto.mass < 0.0 {
        return Err(ApiError::invalid(
            "payload.mass",
            format!("a mass must not be negative, got {} kg", shown(dto.mass)),
        ));
    }
    if dto.mass > MAX_PAYLOAD_MASS {
        return Err(ApiError::invalid(
            "payload.mass",
            format!(
                "{} kg is beyond any payload (at most {MAX_PAYLOAD_MASS:.0e} kg are accepted); the mass is in kg",
                shown(dto.mass)
            ),
        ));
    }
    let distance = Vector3::from(dto.com).amax();
    if distance > MAX_PAYLOAD_DISTANCE {
        return Err(ApiError::invalid(
            "payload.com",
            format!(
                "the centre of mass is {} m from the tip along an axis (at most {MAX_PAYLOAD_DISTANCE:.0e} m are accepted); it is in m, in the tip frame",
                shown(distance)
            ),
        ));
    }
    let inertia = dto.inertia.map_or(Matrix3::zeros(), |i| i.0);
    let scale = inertia.abs().max();
    if scale > MAX_PAYLOAD_INERTIA {
        return Err(ApiError::invalid(
            "payload.inertia",
            format!(
                "an entry of {} kg·m² is beyond any payload (at most {MAX_PAYLOAD_INERTIA:.0e})",
                shown(scale)
            ),
        ));
    }
    if (inertia - inertia.transpose()).abs().max() > 1e-6 * scale.max(1e-12) {
        return Err(ApiError::invalid(
            "payload.inertia",
            "the inertia tensor must be symmetric (ixy in row 0 equal to ixy in row 1, and so on)",
        ));
    }
    let smallest = SymmetricEigen::new(inertia).eigenvalues.min();
    if smallest < -1e-9 * scale.max(1e-12) {
        return Err(ApiError::invalid(
            "payload.inertia",
            format!(
                "the inertia tensor must be positive semi-definite (its smallest principal moment is {smallest:.3e} kg·m²)"
            ),
        ));
    }
    Ok(Payload {
        mass: dto.mass,
        com: Vector3::from(dto.com),
        inertia,
    })
}

/// Warnings about the request as a whole: a chain without mass, a gravity that points up or
/// looks like it is in the wrong unit.
fn request_warnings(ctx: &Context, gravity: &Vector3<f64>, payload: Option<&Payload>, out: &mut Vec<String>) {
    if ctx.chain.dof() > 0 && !ctx.dynamics.moves_mass() {
        out.push(
            "no link this chain moves has an <inertial> (and there is no payload): every torque is zero; \
             add <inertial> elements to the URDF, or a \"payload\""
                .into(),
        );
    }
    let magnitude = gravity.norm();
    if gravity.z > 0.0 && gravity.z >= 0.9 * magnitude {
        out.push(format!(
            "gravity [{:?}, {:?}, {:?}] points up the base's Z axis: it is the acceleration of free fall, [0, 0, -9.81] for a \
             robot standing on a Z-up floor (ignore this for a robot hanging from a ceiling)",
            gravity.x, gravity.y, gravity.z
        ));
    }
    // About a thousand times the Earth's: millimetres.
    if (5e3..2e4).contains(&magnitude) {
        out.push(format!(
            "gravity of {} m/s² is {:.0} times the Earth's: is it in mm/s²? gravity is in m/s²",
            shown(magnitude),
            magnitude / 9.81
        ));
    }
    let n = ctx.chain.dof();
    if n == 0 {
        out.push(format!(
            "the chain from '{}' to '{}' has no moving joints: there is nothing to answer",
            clip(&ctx.robot.links[ctx.chain.base].name, 80),
            clip(&ctx.robot.links[ctx.chain.tip].name, 80)
        ));
    }
    let above: Vec<&str> = ctx
        .robot
        .path_from_root(ctx.chain.base)
        .into_iter()
        .filter(|&j| ctx.robot.joints[j].kind.is_single_dof())
        .map(|j| ctx.robot.joints[j].name.as_str())
        .collect();
    if !above.is_empty() {
        out.push(format!(
            "the base '{}' is below moving joints ({}): they are held at zero, and gravity is taken in the base's own \
             frame; for the whole arm, leave \"base\" out",
            clip(&ctx.robot.links[ctx.chain.base].name, 80),
            clip(&above.join(", "), 200)
        ));
    }
    if let Some(p) = payload {
        let moved = ctx.dynamics.moving_mass();
        if p.mass > 20.0 && p.mass > 10.0 * moved {
            out.push(format!(
                "a payload of {} kg is more than ten times the mass this chain moves ({} kg): is it in grams? the \
                 mass is in kg",
                shown(p.mass),
                shown(moved)
            ));
        }
        if p.com.norm() > 5.0 {
            out.push(format!(
                "the payload's centre of mass is {} m from the tip: is it in mm? it is in m, in the tip frame",
                shown(p.com.norm())
            ));
        }
        let moments = SymmetricEigen::new(p.inertia).eigenvalues;
        let trace = moments.sum();
        if moments.iter().any(|&m| m > 0.5 * trace * (1.0 + 1e-9)) {
            out.push(
                "the payload's inertia breaks the triangle inequality (a principal moment larger than the other two \
                 together), which no rigid body has; is it about the centre of mass, in kg·m²?"
                    .into(),
            );
        }
    }
}

/// The gravity vector, bounded.
pub(crate) fn gravity_of(request: Option<[f64; 3]>) -> Result<[f64; 3], ApiError> {
    let gravity = request.unwrap_or(dynamics::STANDARD_GRAVITY);
    // The largest component, not the norm: the norm of huge components overflows.
    let magnitude = Vector3::from(gravity).amax();
    if magnitude > MAX_GRAVITY {
        return Err(ApiError::invalid(
            "gravity",
            format!(
                "{} m/s² is beyond any gravity (at most {MAX_GRAVITY:.0e} m/s² are accepted); it is in m/s²",
                shown(magnitude)
            ),
        ));
    }
    Ok(gravity)
}

/// One sample of a batch as sent.
fn read_sample(i: usize, raw: &serde_json::value::RawValue) -> Result<Sent, ApiError> {
    // The common case fast; a bad sample is read again to name the path at fault.
    let sample = match serde_json::from_str::<DynamicsSample>(raw.get()) {
        Ok(sample) => sample,
        Err(_) => read_sample_with_path(i, raw)?,
    };
    Ok(Sent {
        q: Some(sample.q),
        qd: sample.qd,
        qdd: sample.qdd,
        tau: sample.tau,
    })
}

fn read_sample_with_path(i: usize, raw: &serde_json::value::RawValue) -> Result<DynamicsSample, ApiError> {
    read_item(
        "samples",
        i,
        raw,
        "a sample is an object, {\"q\": […], \"qd\": […], …}",
        DynamicsRequest::unknown_field_hint,
    )
}

/// The shared handler: reads the request, evaluates one state or every sample.
async fn answer(
    state: AppState,
    request: DynamicsRequest,
    quantity: Quantity,
) -> Result<Reply<DynamicsResponse>, ApiError> {
    // Past the request's timeout its client has had a 503: work stops starting then, counted
    // from the request's arrival, not from when a CPU permit freed up.
    let deadline = std::time::Instant::now() + state.limits.request_timeout;
    let (stored, chain) = state
        .robot_chain(
            request.robot.as_deref(),
            request.base.as_deref(),
            request.tip.as_deref(),
        )
        .await?;
    let robot = stored.kinematics.robot().clone();
    let gravity = gravity_of(request.gravity)?;
    let payload = request.payload.as_ref().map(payload).transpose()?;
    let unit = request.angle_unit;
    let mut response = DynamicsResponse::new(&stored.id, &chain, unit, gravity);
    let sent = Sent {
        q: request.q,
        qd: request.qd,
        qdd: request.qdd,
        tau: request.tau,
    };
    let n = chain.dof();
    let batch = request.samples.is_some();
    match request.samples {
        None => {
            check_response_bytes(
                state.limits.max_response_bytes,
                "q",
                quantity.answer_bytes(n),
                "this answer",
            )?;
            let mut warnings = std::mem::take(&mut response.warnings);
            check_work(&chain, quantity, 1)?;
            let single = move || {
                if std::time::Instant::now() > deadline {
                    return Err(ApiError::Timeout);
                }
                let ctx = context(&robot, &chain, gravity, payload.as_ref(), quantity, unit);
                request_warnings(&ctx, &Vector3::from(gravity), payload.as_ref(), &mut warnings);
                let mut data = Data::new(&chain);
                evaluate(&ctx, "", sent, &mut data, &mut warnings).map(|answer| (answer, warnings))
            };
            // M costs O(n²) and its factorisation O(n³): on a long chain that is CPU work for
            // the blocking pool, not for the async runtime.
            let (answer, warnings) = if quantity.uses_mass_matrix() && n > INLINE_MASS_MATRIX_DOF {
                state.pools.singles.run(single).await??
            } else {
                single()?
            };
            (response.answer, response.warnings) = (answer, warnings);
        }
        Some(samples) => {
            for (name, given) in [("q", &sent.q), ("qd", &sent.qd), ("qdd", &sent.qdd), ("tau", &sent.tau)] {
                if given.is_some() {
                    return Err(ApiError::invalid(
                        name,
                        format!("give either one state ({}) or \"samples\", not both", quantity.fields()),
                    ));
                }
            }
            check_batch_len(&state, "samples", samples.len())?;
            check_response_bytes(
                state.limits.max_response_bytes,
                "samples",
                samples.len().saturating_mul(quantity.answer_bytes(n)),
                "this batch",
            )?;
            check_work(&chain, quantity, samples.len())?;
            let warnings = std::mem::take(&mut response.warnings);
            let (results, warnings) = state
                .pools
                .batches
                .run(move || {
                    // A sample that cannot be read is the client's programming error: it fails
                    // the request, named by its path. What a readable sample lacks or has too
                    // much of is its own answer.
                    let samples = samples
                        .iter()
                        .enumerate()
                        .map(|(i, raw)| read_sample(i, raw).map(|sent| std::cell::Cell::new(Some(sent))))
                        .collect::<Result<Vec<_>, ApiError>>()?;
                    let ctx = context(&robot, &chain, gravity, payload.as_ref(), quantity, unit);
                    let mut warnings = warnings;
                    request_warnings(&ctx, &Vector3::from(gravity), payload.as_ref(), &mut warnings);
                    let mut data = Data::new(&chain);
                    let results = per_item(&samples, |i, sent| {
                        if std::time::Instant::now() > deadline {
                            return Err(ApiError::Timeout);
                        }
                        let sent = sent.take().expect("each sample is evaluated once");
                        evaluate(&ctx, &format!("samples[{i}]."), sent, &mut data, &mut warnings)
                    });
                    Ok::<_, ApiError>((results, warnings))
                })
                .await??;
            (response.results, response.warnings) = (Some(results), warnings);
        }
    }
    reply(&state, response, batch).await
}

fn context<'a>(
    robot: &'a Arc<Robot>,
    chain: &'a Arc<PreparedChain>,
    gravity: [f64; 3],
    payload: Option<&Payload>,
    quantity: Quantity,
    unit: AngleUnit,
) -> Context<'a> {
    Context {
        robot,
        chain,
        dynamics: Dynamics::new(chain, Vector3::from(gravity), payload),
        quantity,
        unit,
    }
}

/// The problems every dynamics endpoint may answer (for the OpenAPI document; never built).
#[derive(utoipa::IntoResponses)]
#[allow(dead_code)]
enum DynamicsProblems {
    #[response(
        status = 400,
        description = "Malformed JSON or an empty body",
        content_type = "application/problem+json"
    )]
    Malformed(Problem),
    #[response(
        status = 404,
        description = "Unknown robot or link",
        content_type = "application/problem+json"
    )]
    NotFound(Problem),
    #[response(
        status = 413,
        description = "Body larger than the configured limit",
        content_type = "application/problem+json"
    )]
    TooLarge(Problem),
    #[response(status = 415, description = "Not JSON", content_type = "application/problem+json")]
    NotJson(Problem),
    #[response(
        status = 422,
        description = "A field named by its path: missing or unused for this endpoint, of the wrong shape or length \
                       (a sample's too, down to its entry), non-finite, a negative or impossible payload, gravity \
                       beyond bounds; both or neither of one state and `samples`; an invalid chain; \
                       `singular_mass_matrix` (`/fd`); `too_much_work` (the batch size that fits is named); an answer \
                       over the size limit",
        content_type = "application/problem+json"
    )]
    Invalid(Problem),
}

/// Inverse dynamics: the joint torques that produce the motion `(q, qd, qdd)`.
///
/// Recursive Newton–Euler on the chain's links' `<inertial>` elements: `τ = M(q)·q̈ +
/// C(q, q̇)·q̇ + g(q)`, in N·m (N for prismatic joints). Bodies hanging off the chain (a
/// gripper's fingers, tools, links beyond the tip) are carried rigidly by the joint they hang
/// from, with the joints between at zero and mimic joints following their leaders; the base
/// does not move. Give `samples` for a trajectory (each state answered on its own in
/// `results`; a sample that cannot be read fails the request). Torques beyond the URDF's effort limits, and velocities beyond its velocity
/// limits, are answered with `warnings`.
#[utoipa::path(post, path = "/id", operation_id = "inverse_dynamics", tag = "dynamics",
    request_body(content = DynamicsRequest, content_type = "application/json",
        examples(
            ("one_state" = (summary = "The course cobot, accelerating its shoulder",
                value = json!({"q": [0.5, 1.0, -0.8, 0.2, -0.4, 0.6], "qd": [0.1, 0.0, 0.0, 0.0, 0.0, 0.0],
                    "qdd": [0.0, 0.5, 0.0, 0.0, 0.0, 0.0]}))),
            ("trajectory_with_payload" = (summary = "Two samples of a trajectory, carrying 2 kg",
                value = json!({"payload": {"mass": 2.0, "com": [0.0, 0.0, 0.05]}, "samples": [
                    {"q": [0.0, 0.0, 0.0, 0.0, 0.0, 0.0], "qd": [0.0, 0.0, 0.0, 0.0, 0.0, 0.0], "qdd": [1.0, 0.0, 0.0, 0.0, 0.0, 0.0]},
                    {"q": [0.01, 0.0, 0.0, 0.0, 0.0, 0.0], "qd": [0.1, 0.0, 0.0, 0.0, 0.0, 0.0], "qdd": [1.0, 0.0, 0.0, 0.0, 0.0, 0.0]}]}))),
        )),
    responses(
        (status = 200, description = "The torques (`tau`), or one result per sample (`results`)", body = DynamicsResponse),
        DynamicsProblems,
        BodyProblems,
        BusyProblems,
    ))]
pub async fn inverse_dynamics(
    State(state): State<AppState>,
    ApiJson(request): ApiJson<DynamicsRequest>,
) -> Result<Reply<DynamicsResponse>, ApiError> {
    answer(state, request, Quantity::InverseDynamics).await
}

/// Gravity torques: the joint torques that hold the chain still at `q`, `g(q)`.
///
/// What gravity compensation sends to the motors, and `/id` at rest. Gravity is in the base
/// frame, default `[0, 0, -9.81]`.
#[utoipa::path(post, path = "/gravity", operation_id = "gravity_torques", tag = "dynamics",
    request_body(content = DynamicsRequest, content_type = "application/json",
        example = json!({"q": [0.5, 1.0, -0.8, 0.2, -0.4, 0.6]})),
    responses(
        (status = 200, description = "The gravity torques (`tau`), or one result per sample", body = DynamicsResponse),
        DynamicsProblems,
        BodyProblems,
        BusyProblems,
    ))]
pub async fn gravity_torques(
    State(state): State<AppState>,
    ApiJson(request): ApiJson<DynamicsRequest>,
) -> Result<Reply<DynamicsResponse>, ApiError> {
    answer(state, request, Quantity::Gravity).await
}

/// The joint-space inertia matrix `M(q)` (composite-rigid-body algorithm).
///
/// n×n, symmetric positive definite when every joint moves some mass, rows and columns in
/// the order of `joints`, in SI units whatever `angle_unit`.
#[utoipa::path(post, path = "/mass-matrix", operation_id = "mass_matrix", tag = "dynamics",
    request_body(content = DynamicsRequest, content_type = "application/json",
        example = json!({"q": [0.5, 1.0, -0.8, 0.2, -0.4, 0.6]})),
    responses(
        (status = 200, description = "`mass_matrix`, or one result per sample", body = DynamicsResponse),
        DynamicsProblems,
        BodyProblems,
        BusyProblems,
    ))]
pub async fn mass_matrix(
    State(state): State<AppState>,
    ApiJson(request): ApiJson<DynamicsRequest>,
) -> Result<Reply<DynamicsResponse>, ApiError> {
    answer(state, request, Quantity::MassMatrix).await
}

/// Nonlinear effects: Coriolis, centrifugal and gravity torques `C(q, q̇)·q̇ + g(q)`.
///
/// `/id` with `qdd = 0`; with `/mass-matrix`, the two terms of the equation of motion.
#[utoipa::path(post, path = "/nle", operation_id = "nonlinear_effects", tag = "dynamics",
    request_body(content = DynamicsRequest, content_type = "application/json",
        example = json!({"q": [0.5, 1.0, -0.8, 0.2, -0.4, 0.6], "qd": [0.5, -0.3, 0.2, 0.0, 0.1, 0.0]})),
    responses(
        (status = 200, description = "`nle`, or one result per sample", body = DynamicsResponse),
        DynamicsProblems,
        BodyProblems,
        BusyProblems,
    ))]
pub async fn nonlinear_effects(
    State(state): State<AppState>,
    ApiJson(request): ApiJson<DynamicsRequest>,
) -> Result<Reply<DynamicsResponse>, ApiError> {
    answer(state, request, Quantity::NonlinearEffects).await
}

/// Forward dynamics: the joint accelerations that torques `tau` produce at `(q, qd)`.
///
/// The `q̈` of `M(q)·q̈ = τ − C(q, q̇)·q̇ − g(q)`, for simulating a trajectory: by the
/// articulated-body algorithm, or on a chain with mimic joints by a Cholesky solve of `M`.
/// A joint that moves no mass makes `M` singular: the answer is a 422 naming it.
#[utoipa::path(post, path = "/fd", operation_id = "forward_dynamics", tag = "dynamics",
    request_body(content = DynamicsRequest, content_type = "application/json",
        example = json!({"q": [0.5, 1.0, -0.8, 0.2, -0.4, 0.6], "qd": [0.0, 0.0, 0.0, 0.0, 0.0, 0.0],
            "tau": [0.0, 0.0, 0.0, 0.0, 0.0, 0.0]})),
    responses(
        (status = 200, description = "`qdd`, or one result per sample", body = DynamicsResponse),
        DynamicsProblems,
        BodyProblems,
        BusyProblems,
    ))]
pub async fn forward_dynamics(
    State(state): State<AppState>,
    ApiJson(request): ApiJson<DynamicsRequest>,
) -> Result<Reply<DynamicsResponse>, ApiError> {
    answer(state, request, Quantity::ForwardDynamics).await
}
