//! The per-call paths allocate nothing once their inputs exist: a counting global allocator
//! (the `allocation-counter` crate, linked into this test alone) sees no allocation during
//! forward kinematics and the Jacobian, closed-form IK with every solution checked by FK
//! (the whole answer, not only the raw solver), and the dynamics algorithms (RNEA, gravity,
//! nonlinear effects, CRBA, forward dynamics and the energies) on the cobot and on Panda's
//! finger chain (with its mimic branch), payload included. A whole request through the
//! router allocates, but within a budget per endpoint.

use nalgebra::{Matrix3, Vector3};
use urdfkin::dynamics::{self, Data, Dynamics, JointState, Payload};
use urdfkin::kinematics::ik::{IkOptions, LimitsMode};
use urdfkin::kinematics::jacobian::tip_pose_and_jacobian;
use urdfkin::kinematics::RobotKinematics;
use urdfkin::model::{urdf, ScanLimits};

fn fixture(name: &str) -> String {
    std::fs::read_to_string(format!("{}/tests/fixtures/{name}", env!("CARGO_MANIFEST_DIR"))).unwrap()
}

fn load(text: &str) -> RobotKinematics {
    RobotKinematics::new(urdf::parse(text.as_bytes(), &ScanLimits::default()).unwrap())
}

#[test]
fn forward_kinematics_and_the_jacobian_allocate_nothing() {
    let cases = [
        (urdfkin::store::COBOT_URDF.to_string(), "base_link", "link_6"),
        (fixture("ur5_robot.urdf"), "base_link", "tool0"),
        (fixture("panda.urdf"), "panda_link0", "panda_hand_tcp"),
    ];
    for (text, base, tip) in cases {
        let kin = load(&text);
        let chain = kin.chain(Some(base), Some(tip)).unwrap();
        let q: Vec<f64> = (0..chain.dof()).map(|i| 0.2 + 0.3 * i as f64).collect();
        let mut columns = vec![[0.0; 6]; chain.dof()];
        let mut sum = 0.0;
        let counted = allocation_counter::measure(|| {
            for _ in 0..100 {
                sum += chain.tip_pose(std::hint::black_box(&q)).translation.x;
                sum += tip_pose_and_jacobian(&chain, &q, &mut columns).translation.y;
            }
        });
        assert_eq!(
            counted.count_total, 0,
            "{tip}: {} allocations in 100 rounds",
            counted.count_total
        );
        assert!(sum.is_finite());
    }
}

#[test]
fn closed_form_ik_allocates_nothing_and_every_solution_reproduces_its_target() {
    let cases = [
        (urdfkin::store::COBOT_URDF.to_string(), "base_link", "link_6", 8),
        (fixture("ur5_robot.urdf"), "base_link", "tool0", 8),
        (fixture("irb120.urdf"), "base_link", "link_6", 8),
    ];
    for (text, base, tip, expected) in cases {
        let kin = load(&text);
        let chain = kin.chain(Some(base), Some(tip)).unwrap();
        let q = [0.3, -1.2, 1.0, -0.5, 1.1, 0.4];
        let target = chain.tip_pose(&q);
        let seed = [0.1; 6];
        let options = IkOptions::default();
        assert!(options.residual, "the default checks every solution by FK");
        // The first call detects the chain's family (once per chain, at load in the service).
        let first = chain
            .solve_ik(&target, Some(&seed), LimitsMode::Flag, &options)
            .unwrap();
        let mut found = 0;
        let counted = allocation_counter::measure(|| {
            for _ in 0..100 {
                let answer = chain
                    .solve_ik(std::hint::black_box(&target), Some(&seed), LimitsMode::Flag, &options)
                    .unwrap();
                found = answer.solutions.len();
            }
        });
        assert_eq!(
            counted.count_total, 0,
            "{tip}: {} allocations in 100 solves",
            counted.count_total
        );
        assert_eq!(found, expected, "{tip}");
        for s in &first.solutions {
            let pose = chain.tip_pose(&s.q);
            let d = (pose.to_homogeneous() - target.to_homogeneous()).abs().max();
            assert!(d < 1e-9, "{tip}: {:?} misses the target by {d:e}", s.q);
            assert!(s.residual.unwrap().position_m < 1e-9);
        }
    }
}

#[test]
fn no_algorithm_allocates_per_call() {
    let panda = std::fs::read_to_string(format!("{}/tests/fixtures/panda.urdf", env!("CARGO_MANIFEST_DIR"))).unwrap();
    let cases = [
        (urdfkin::store::COBOT_URDF.to_string(), "link_6"),
        (panda, "panda_leftfinger"),
    ];
    for (text, tip) in cases {
        let kin = RobotKinematics::new(urdf::parse(text.as_bytes(), &ScanLimits::default()).unwrap());
        let chain = kin.chain(None, Some(tip)).unwrap();
        let n = chain.dof();
        let payload = Payload {
            mass: 1.0,
            com: Vector3::new(0.0, 0.0, 0.1),
            inertia: Matrix3::identity() * 1e-3,
        };
        let d = Dynamics::new(&chain, Vector3::new(0.0, 0.0, -9.81), Some(&payload));
        let mut data = Data::new(&chain);
        let q: Vec<f64> = (0..n).map(|i| 0.01 + 0.1 * i as f64).collect();
        let (qd, qdd) = (vec![0.3; n], vec![-0.2; n]);
        let (mut out, mut tau) = (vec![0.0; n], vec![0.0; n]);
        let counted = allocation_counter::measure(|| {
            for _ in 0..100 {
                let state = JointState {
                    q: &q,
                    qd: Some(&qd),
                    qdd: Some(&qdd),
                };
                dynamics::rnea(&d, &mut data, state, &mut tau);
                dynamics::gravity_torques(&d, &mut data, &q, &mut out);
                dynamics::nonlinear_effects(&d, &mut data, &q, &qd, &mut out);
                dynamics::crba(&d, &mut data, &q);
                dynamics::forward_dynamics_crba(&d, &mut data, &q, &qd, &tau, &mut out).unwrap();
                if dynamics::aba::applies(&d) {
                    dynamics::aba(&d, &mut data, &q, &qd, &tau, &mut out).unwrap();
                }
                dynamics::forward_dynamics(&d, &mut data, &q, &qd, &tau, &mut out).unwrap();
                std::hint::black_box(dynamics::kinetic_energy(&d, &mut data, &q, &qd));
                std::hint::black_box(dynamics::potential_energy(&d, &mut data, &q));
            }
        });
        assert_eq!(
            counted.count_total, 0,
            "{tip}: {} allocations in 100 rounds",
            counted.count_total
        );
        // And the answer is the one asked for: fd(rnea) = qdd.
        assert!(out.iter().zip(&qdd).all(|(a, b)| (a - b).abs() < 1e-9), "{out:?}");
    }
}

/// One request through the whole router in process, every layer on, the JSON access log
/// formatted (into a sink): what a request allocates in the server's own code. Not zero
/// (headers, extensions, the log line's formatting, the answer's buffer), but bounded: the
/// layers once cost 261 allocations per `GET /healthz`, each boxed on its own and cloned on
/// every request; applied as one stack they cost 57.
#[test]
fn a_request_through_every_layer_allocates_within_its_budget() {
    use axum::body::Body;
    use axum::extract::ConnectInfo;
    use axum::http::{header, Request};
    use tower::ServiceExt;
    use urdfkin::app::{build_app, build_state, json_log_subscriber, Config};

    let _log = tracing::subscriber::set_default(json_log_subscriber(
        tracing_subscriber::EnvFilter::new("info"),
        std::io::sink,
    ));
    let dir = tempfile::tempdir().unwrap();
    let config = Config::with_data_dir(dir.path());
    let runtime = tokio::runtime::Builder::new_current_thread()
        .enable_all()
        .build()
        .unwrap();
    let app = runtime.block_on(async { build_app(build_state(&config).unwrap(), &config) });
    let request = |path: &str, body: Option<&'static str>| {
        let builder = Request::builder().uri(path);
        let mut request = match body {
            None => builder.body(Body::empty()).unwrap(),
            Some(json) => builder
                .method("POST")
                .header(header::CONTENT_TYPE, "application/json")
                .body(Body::from(json))
                .unwrap(),
        };
        request
            .extensions_mut()
            .insert(ConnectInfo(std::net::SocketAddr::from(([127, 0, 0, 1], 40_000))));
        request
    };
    // Budgets about a half over today's counts (50, 53 and 54), so that a dependency's
    // update passes and a layer boxed per request again does not.
    let cases = [
        ("/healthz", None, 75),
        ("/fk", Some(r#"{"q":[0.5,1,-0.8,0.2,-0.4,0.6]}"#), 80),
        (
            "/ik",
            Some(r#"{"target":{"position":[1.0555,0.3742,0.7578],"rpy":[1.3053,-0.9546,1.0897]}}"#),
            82,
        ),
    ];
    for (path, body, budget) in cases {
        let answer = |request: Request<Body>| {
            runtime.block_on(async {
                let response = app.clone().oneshot(request).await.unwrap();
                assert_eq!(response.status(), 200, "{path}");
                response.into_body()
            })
        };
        // Warm: the chain cache, the metrics' series, the log's thread-local buffer.
        for _ in 0..3 {
            drop(answer(request(path, body)));
        }
        let requests: Vec<_> = (0..100).map(|_| request(path, body)).collect();
        let mut bodies = Vec::with_capacity(100);
        let counted = allocation_counter::measure(|| {
            for request in requests {
                bodies.push(answer(request));
            }
        });
        let per_request = counted.count_total as f64 / 100.0;
        // What the README's table reports (`-- --nocapture` shows it).
        eprintln!("{path}: {per_request} allocations per request (budget {budget})");
        assert!(
            per_request <= budget as f64,
            "{path}: {per_request} allocations per request, over its budget of {budget}"
        );
        assert!(
            per_request >= 10.0,
            "{path}: {per_request} allocations per request: not measured?"
        );
        // And the answers are whole ones.
        let bytes = runtime
            .block_on(axum::body::to_bytes(bodies.pop().unwrap(), 1 << 20))
            .unwrap();
        assert!(serde_json::from_slice::<serde_json::Value>(&bytes).is_ok(), "{path}");
    }
}
