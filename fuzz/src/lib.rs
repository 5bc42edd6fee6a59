//! What the fuzz targets share: the request paths of the HTTP handlers, called through the
//! library's public items with the server's default limits, and checks of what they build.
//!
//! Each path mirrors its handler step by step (the handler's own code is async and bound to
//! the app state, so it is not called directly). Where a handler step is private to the
//! library, it is re-created here from the public items it uses; those places say so.
//!
//! Every error ends as the handler ends it: [`ApiError::into_response`], so the problem
//! document (its `clip`s, its messages) is built and serialised too.

use std::sync::mpsc;
use std::sync::{Arc, Mutex, OnceLock};

use axum::response::IntoResponse;
use serde::de::DeserializeOwned;
use serde_json::value::RawValue;
use serde_json::Value;

use urdfkin::api::batch::read_item;
use urdfkin::api::dto::dynamics::{DynamicsRequest, DynamicsSample};
use urdfkin::api::dto::fk::FkRequest;
use urdfkin::api::dto::grade::{ExercisesRequest, GradeRequest, Submission};
use urdfkin::api::dto::ik::IkRequest;
use urdfkin::api::dto::input::Target;
use urdfkin::api::dto::jacobian::JacobianRequest;
use urdfkin::api::dto::robots::{RobotSummary, UploadRobot};
use urdfkin::api::extract::{parse_json, RequestHints};
use urdfkin::api::grade_formats::{self, GradeFormat};
use urdfkin::api::routes::grade::grade_request;
use urdfkin::api::routes::ik as ik_route;
use urdfkin::api::ApiError;
use urdfkin::kinematics::{ChainCache, RobotKinematics};
use urdfkin::model::{urdf, Geometry, JointKind, Robot};
use urdfkin::store::{content_id, StoreError, StoreLimits, StoredRobot, COBOT_URDF};

/// `--max-urdf-bytes`' default (`app::Config`).
pub const MAX_URDF_BYTES: usize = 1 << 20;
/// `--chain-cache-bytes`' default.
pub const CHAIN_CACHE_BYTES: usize = 64 << 20;
/// The stack of the threads where the server parses bodies and URDFs: tokio's workers and
/// the upload and batch pools' threads (`api::pools`), all at the 2 MiB default (neither
/// the binary nor the pools set a size). `URDFKIN_FUZZ_STACK_KIB` overrides it
/// (address sanitizer frames are larger than a release build's, so an overflow found at
/// 2 MiB is to be confirmed on a build without it: `cargo fuzz run -s none`).
pub const SERVER_STACK_BYTES: usize = 2 << 20;

type Job = (Vec<u8>, fn(&[u8]), mpsc::SyncSender<()>);

/// Runs `work(data)` on a thread with the server's stack size (see [`SERVER_STACK_BYTES`]),
/// not on libFuzzer's 8 MiB main thread, so that recursion that overflows in the server
/// overflows here too. One long-lived thread: spawning one per input would cost more than
/// most inputs take. A panic there aborts the process (libfuzzer-sys' panic hook), and a
/// stack overflow is a deadly signal: both are reported as crashes of the input.
pub fn on_server_stack(data: &[u8], work: fn(&[u8])) {
    if skipped(data) {
        return;
    }
    static WORKER: OnceLock<Mutex<mpsc::Sender<Job>>> = OnceLock::new();
    let worker = WORKER.get_or_init(|| {
        let stack = std::env::var("URDFKIN_FUZZ_STACK_KIB")
            .ok()
            .and_then(|v| v.parse::<usize>().ok())
            .map_or(SERVER_STACK_BYTES, |kib| kib << 10);
        let (tx, rx) = mpsc::channel::<Job>();
        std::thread::Builder::new()
            .name("server-stack".into())
            .stack_size(stack)
            .spawn(move || {
                for (data, work, done) in rx {
                    work(&data);
                    let _ = done.send(());
                }
            })
            .expect("spawn the worker thread");
        Mutex::new(tx)
    });
    let (done_tx, done_rx) = mpsc::sync_channel(1);
    worker
        .lock()
        .unwrap()
        .send((data.to_vec(), work, done_tx))
        .expect("worker alive");
    done_rx.recv().expect("worker finished the input");
}

/// Whether `data` holds one of the byte strings of `URDFKIN_FUZZ_SKIP` (separated by `|`):
/// a way to keep fuzzing past a known, not yet fixed finding (e.g.
/// `URDFKIN_FUZZ_SKIP='xmlns:xmlns'`) instead of rediscovering it every run. Unset: nothing
/// is skipped.
fn skipped(data: &[u8]) -> bool {
    static SKIP: OnceLock<Vec<Vec<u8>>> = OnceLock::new();
    let skip = SKIP.get_or_init(|| {
        std::env::var("URDFKIN_FUZZ_SKIP")
            .map(|v| {
                v.split('|')
                    .filter(|s| !s.is_empty())
                    .map(|s| s.as_bytes().to_vec())
                    .collect()
            })
            .unwrap_or_default()
    });
    skip.iter()
        .any(|needle| data.windows(needle.len()).any(|w| w == needle.as_slice()))
}

/// The answer a handler sends for `e`: its problem document, serialised.
pub fn respond(e: ApiError) {
    let _ = e.into_response();
}

// ---------------------------------------------------------------------------------------
// POST /robots

/// `POST /robots` with an XML body (`create_robot`): its checks on the bytes, in its order,
/// then what `Store::insert` does before it writes the file (the private `store::load`:
/// `urdf::parse` with the default scan limits, `RobotKinematics::new`, the per-robot memory
/// budget), then the answer (`RobotSummary::new`, serialised). Nothing touches the disk.
pub fn upload_body(urdf: &[u8]) {
    if urdf.iter().all(u8::is_ascii_whitespace) {
        return respond(ApiError::EmptyBody("empty".into()));
    }
    if urdf.len() > MAX_URDF_BYTES {
        return respond(ApiError::BodyTooLarge { limit: MAX_URDF_BYTES });
    }
    let text = String::from_utf8_lossy(&urdf[..urdf.len().min(512)]);
    if !text.contains('<') && (text.ends_with(".urdf") || text.ends_with(".xml") || text.contains('/')) {
        return respond(ApiError::invalid("urdf", "looks like a file path"));
    }
    store_load(urdf);
}

/// `Store::insert` up to the write: the private `store::load`, re-created.
fn store_load(bytes: &[u8]) {
    let limits = StoreLimits::default();
    let robot = match urdf::parse(bytes, &limits.scan) {
        Ok(robot) => robot,
        Err(e) => return respond(StoreError::Urdf(e).into()),
    };
    check_robot(&robot);
    let stored = StoredRobot {
        id: content_id(bytes),
        builtin: false,
        urdf: Arc::from(bytes),
        kinematics: RobotKinematics::new(robot),
    };
    let size = stored.size_bytes();
    if size > limits.max_robot_bytes {
        return respond(
            StoreError::OverBudget {
                bytes: size,
                limit: limits.max_robot_bytes,
            }
            .into(),
        );
    }
    // The handler answers with the summary; `Json` would turn a serialisation failure into
    // a 500, which no valid robot should get.
    let chains = ChainCache::new(CHAIN_CACHE_BYTES);
    let summary = RobotSummary::new(&stored, &chains);
    serde_json::to_vec(&summary).expect("a stored robot's summary serialises");
}

/// The invariants `model::Robot` documents (src/model/mod.rs) and nothing downstream
/// re-checks: a violation is a validation bug, even if no later step panics on it today.
pub fn check_robot(robot: &Robot) {
    assert!(!robot.name.is_empty(), "empty robot name");
    assert!(!robot.links.is_empty(), "no links");
    let finite = |v: &[f64]| v.iter().all(|x| x.is_finite());
    for (i, link) in robot.links.iter().enumerate() {
        assert_eq!(
            robot.link_id(&link.name),
            Some(i),
            "link names unique and indexed: {:?}",
            link.name
        );
        match link.parent_joint {
            None => assert_eq!(i, robot.root, "link {:?} has no parent but is not the root", link.name),
            Some(j) => {
                assert!(j < robot.joints.len());
                assert_eq!(robot.joints[j].child, i, "link {:?}: parent joint's child", link.name);
            }
        }
        for &j in &link.child_joints {
            assert_eq!(robot.joints[j].parent, i, "link {:?}: child joint's parent", link.name);
        }
        if let Some(inertial) = &link.inertial {
            assert!(
                inertial.mass.is_finite() && inertial.mass >= 0.0,
                "mass {}",
                inertial.mass
            );
            assert!(finite(&inertial.origin.xyz) && finite(&inertial.origin.rpy));
            let m = &inertial.inertia;
            assert!(m.iter().all(|x| x.is_finite()), "inertia not finite: {m}");
            let scale = m[(0, 0)].abs() + m[(1, 1)].abs() + m[(2, 2)].abs();
            assert!(
                (m - m.transpose()).abs().max() <= 1e-9 * scale + 1e-12,
                "inertia not symmetric: {m}"
            );
            let eigen = nalgebra::SymmetricEigen::new(*m);
            let floor = -(1e-6 * scale + 1e-12);
            assert!(
                eigen.eigenvalues.iter().all(|&e| e >= floor),
                "inertia not PSD: eigenvalues {:?} of {m}",
                eigen.eigenvalues.as_slice()
            );
        }
        for visual in &link.visuals {
            assert!(finite(&visual.origin.xyz) && finite(&visual.origin.rpy));
            let positive = |v: f64| v.is_finite() && v > 0.0;
            match &visual.geometry {
                Geometry::Box { size } => assert!(size.iter().all(|&s| positive(s)), "box {size:?}"),
                Geometry::Cylinder { radius, length } | Geometry::Capsule { radius, length } => {
                    assert!(
                        positive(*radius) && positive(*length),
                        "radius {radius}, length {length}"
                    )
                }
                Geometry::Sphere { radius } => assert!(positive(*radius), "sphere {radius}"),
                Geometry::Mesh { scale, .. } => assert!(finite(scale), "mesh scale {scale:?}"),
            }
            if let Some(c) = visual.color {
                assert!(c.iter().all(|v| (0.0..=1.0).contains(v)), "colour {c:?}");
            }
        }
    }
    let mut seen = vec![false; robot.joints.len()];
    for &j in robot.joints_top_down() {
        let parent_joint = robot.links[robot.joints[j].parent].parent_joint;
        if let Some(p) = parent_joint {
            assert!(seen[p], "joints_top_down: joint {j} before its parent joint {p}");
        }
        assert!(!seen[j], "joints_top_down: joint {j} twice");
        seen[j] = true;
    }
    assert!(seen.iter().all(|&s| s), "joints_top_down misses joints");
    for (j, joint) in robot.joints.iter().enumerate() {
        assert_eq!(
            robot.joint_id(&joint.name),
            Some(j),
            "joint names unique and indexed: {:?}",
            joint.name
        );
        assert!(joint.parent < robot.links.len() && joint.child < robot.links.len());
        assert_eq!(
            robot.links[joint.child].parent_joint,
            Some(j),
            "joint {:?}: child's parent",
            joint.name
        );
        assert!(
            finite(&joint.origin.xyz) && finite(&joint.origin.rpy),
            "joint {:?} origin",
            joint.name
        );
        assert!(
            joint.origin.transform.to_homogeneous().iter().all(|x| x.is_finite()),
            "joint {:?} transform",
            joint.name
        );
        let axis = joint.axis.into_inner();
        assert!(
            finite(axis.as_slice()) && (axis.norm() - 1.0).abs() < 1e-9,
            "joint {:?} axis {axis:?} not a unit vector",
            joint.name
        );
        if !joint.kind.is_single_dof() {
            assert!(
                joint.limits.is_none(),
                "joint {:?}: limits on a {:?} joint",
                joint.name,
                joint.kind
            );
        }
        if let Some(limits) = joint.limits {
            if let Some((lower, upper)) = limits.position {
                assert!(
                    lower.is_finite() && upper.is_finite() && lower <= upper,
                    "joint {:?}: {lower} > {upper}",
                    joint.name
                );
                assert!(
                    joint.kind != JointKind::Continuous,
                    "continuous joint {:?} with position limits",
                    joint.name
                );
            }
            for v in [limits.effort, limits.velocity].into_iter().flatten() {
                assert!(v >= 0.0 && !v.is_nan(), "joint {:?}: effort/velocity {v}", joint.name);
            }
        }
        if let Some(mimic) = joint.mimic {
            assert!(joint.kind != JointKind::Fixed, "mimic on fixed joint {:?}", joint.name);
            assert!(
                mimic.leader < robot.joints.len() && mimic.leader != j,
                "joint {:?}: mimic leader",
                joint.name
            );
            assert!(
                robot.joints[mimic.leader].kind != JointKind::Fixed,
                "joint {:?} mimics a fixed joint",
                joint.name
            );
            assert!(mimic.multiplier.is_finite() && mimic.offset.is_finite());
        }
    }
    // Mimic relations are acyclic: every chain of leaders ends within joints.len() steps.
    for j in 0..robot.joints.len() {
        let mut current = j;
        let mut steps = 0;
        while let Some(m) = robot.joints[current].mimic {
            current = m.leader;
            steps += 1;
            assert!(steps <= robot.joints.len(), "mimic cycle through joint {j}");
        }
    }
}

// ---------------------------------------------------------------------------------------
// JSON request bodies

/// `parse_json::<T>` as the handlers call it (`ApiJson<T>`, or `parse_json` on a
/// `JsonBody`), its error answered.
pub fn decode<T: DeserializeOwned + RequestHints>(body: &[u8]) -> Option<T> {
    match parse_json::<T>(body) {
        Ok(value) => Some(value),
        Err(e) => {
            respond(e);
            None
        }
    }
}

/// The built-in robot, loaded once as the server loads it.
pub fn cobot() -> &'static RobotKinematics {
    static COBOT: OnceLock<RobotKinematics> = OnceLock::new();
    COBOT.get_or_init(|| {
        RobotKinematics::new(urdf::parse(COBOT_URDF.as_bytes(), &StoreLimits::default().scan).expect("cobot loads"))
    })
}

/// Every JSON request body: decoded as each endpoint's request type (the same bytes, so
/// that libFuzzer's mutations stay meaningful to all of them), then the per-item decoding
/// the handlers do on batches, and `POST /grade` all the way to its rendered answer.
pub fn json_requests(body: &[u8]) {
    if let Some(request) = decode::<FkRequest>(body) {
        fk(request);
    }
    if let Some(request) = decode::<IkRequest>(body) {
        ik(request);
    }
    if let Some(request) = decode::<JacobianRequest>(body) {
        let _ = request.q.0.len();
    }
    if let Some(request) = decode::<DynamicsRequest>(body) {
        dynamics(request);
    }
    if let Some(request) = decode::<GradeRequest>(body) {
        grade(request);
    }
    let _ = decode::<ExercisesRequest>(body);
    // `POST /robots` with `application/json`: the `urdf` string goes where an XML body goes.
    if let Some(upload) = decode::<UploadRobot>(body) {
        upload_body(upload.urdf.as_bytes());
    }
}

fn fk(request: FkRequest) {
    let chain = cobot().default_chain().expect("cobot's default chain").clone();
    match urdfkin::api::batch::one_or_batch(request.q, request.qs, ("q", "qs"), "an array of joint values") {
        Ok(urdfkin::api::batch::OneOrBatch::One(mut q)) => request.angle_unit.q_to_rad(&chain, &mut q.0),
        Ok(urdfkin::api::batch::OneOrBatch::Batch(qs)) => {
            let _ = qs.len();
            for mut q in qs.into_rows(chain.joints.len()) {
                request.angle_unit.q_to_rad(&chain, &mut q);
            }
        }
        Err(e) => respond(e),
    }
}

fn target(target: &Target, unit: urdfkin::api::dto::AngleUnit) {
    let _ = target.rpy_looks_like_degrees(unit);
    let _ = target.orientation();
    let _ = target.to_isometry(unit);
}

fn ik(request: IkRequest) {
    match urdfkin::api::batch::one_or_batch(request.target, request.targets, ("target", "targets"), "a pose") {
        Ok(urdfkin::api::batch::OneOrBatch::One(t)) => target(&t, request.angle_unit),
        Ok(urdfkin::api::batch::OneOrBatch::Batch(values)) => {
            for (i, value) in ik_route::batch_targets(values).iter().enumerate() {
                match ik_route::read_target(i, value) {
                    Ok(t) => target(&t, request.angle_unit),
                    Err(e) => respond(e),
                }
            }
        }
        Err(e) => respond(e),
    }
}

/// `POST /id` and the others: each sample as the private `read_sample` reads it (the fast
/// path, then `read_item` for the message).
fn dynamics(request: DynamicsRequest) {
    for (i, raw) in request.samples.iter().flatten().enumerate() {
        if serde_json::from_str::<DynamicsSample>(raw.get()).is_err() {
            if let Err(e) = read_item::<DynamicsSample>(
                "samples",
                i,
                raw,
                "a sample is an object, {\"q\": […], \"qd\": […], …}",
                DynamicsRequest::unknown_field_hint,
            ) {
                respond(e);
            }
        }
    }
}

fn read_submission(i: usize, raw: &RawValue) {
    if let Err(e) = read_item::<Submission>(
        "submissions",
        i,
        raw,
        "a submission is an object, {\"id\", …, \"submitted\"}",
        GradeRequest::unknown_field_hint,
    ) {
        respond(e);
    }
}

/// `POST /grade` (the private `Job::new` and `Job::run`, re-created) on the built-in robot:
/// the format, the chain, `grade_request` on one thread without deadline, the rendering.
pub fn grade(request: GradeRequest) {
    for (i, raw) in request.submissions.iter().flatten().enumerate() {
        read_submission(i, raw);
    }
    let format = match GradeFormat::choose(request.format.as_deref(), None) {
        Ok(format) => format,
        Err(e) => return respond(ApiError::invalid("format", e)),
    };
    let kinematics = cobot();
    let chains = ChainCache::new(1 << 20);
    let chain = match kinematics.chain_in(&chains, request.base.as_deref(), request.tip.as_deref()) {
        Ok(chain) => chain,
        Err(e) => return respond(e.into()),
    };
    match grade_request(kinematics.robot(), &chain, "cobot", request, None, 1) {
        Ok(response) => {
            let _ = match format {
                GradeFormat::Json => grade_formats::json(response, 1),
                other => grade_formats::render(&response, other).into_bytes(),
            };
        }
        Err(e) => respond(e),
    }
}

// ---------------------------------------------------------------------------------------
// `urdfkin grade --submissions FILE.csv`

/// The settings a first byte selects: the flags `urdfkin grade` may add (`--kind`, `--tip`,
/// `--angle-unit`), as `main.rs`' `settings` builds them.
pub fn csv_settings(selector: u8) -> serde_json::Map<String, Value> {
    let mut settings = serde_json::Map::new();
    let kind = ["", "fk", "ik", "id", "gravity", "mass_matrix", "fk", "ik"][usize::from(selector & 7)];
    if !kind.is_empty() {
        settings.insert("kind".into(), Value::from(kind));
    }
    if selector & 8 != 0 {
        settings.insert("angle_unit".into(), Value::from("deg"));
    }
    if selector & 16 != 0 {
        settings.insert("tip".into(), Value::from("link_6"));
    }
    settings
}

/// `urdfkin grade` on a CSV file: `grade_csv::request_body`, its JSON text, `parse_json`
/// into `GradeRequest`, and the grading (as `POST /grade` does it).
pub fn grade_csv(data: &[u8]) {
    let Some((&selector, text)) = data.split_first() else {
        return;
    };
    let body = match urdfkin::api::grade_csv::request_body(text, csv_settings(selector)) {
        Ok(body) => body.to_string().into_bytes(),
        Err(message) => {
            let _ = message.len();
            return;
        }
    };
    if let Some(request) = decode::<GradeRequest>(&body) {
        grade(request);
    }
}
