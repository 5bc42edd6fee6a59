//! Rigid-body dynamics per call on the course cobot's 6-joint chain and Panda's 7: RNEA
//! (inverse dynamics), gravity torques, CRBA (the mass matrix), and forward dynamics by ABA,
//! by CRBA and Cholesky, and as `/fd` chooses.
//!
//! Run with `cargo bench --bench dynamics`.

use std::hint::black_box;

use criterion::{criterion_group, criterion_main, Criterion};
use nalgebra::Vector3;
use urdfkin::dynamics::{self, Data, Dynamics, JointState};
use urdfkin::kinematics::RobotKinematics;
use urdfkin::model::{urdf, ScanLimits};

fn load(text: &str) -> RobotKinematics {
    RobotKinematics::new(urdf::parse(text.as_bytes(), &ScanLimits::default()).expect("valid URDF"))
}

fn bench_dynamics(c: &mut Criterion) {
    let panda =
        std::fs::read_to_string(format!("{}/tests/fixtures/panda.urdf", env!("CARGO_MANIFEST_DIR"))).expect("fixture");
    let cases = [
        ("cobot_6dof", load(urdfkin::store::COBOT_URDF), None, "link_6"),
        ("panda_7dof", load(&panda), Some("panda_link0"), "panda_link8"),
    ];
    let mut group = c.benchmark_group("dynamics");
    for (name, kin, base, tip) in &cases {
        let chain = kin.chain(*base, Some(tip)).expect("chain");
        let n = chain.dof();
        let q: Vec<f64> = (0..n).map(|i| 0.3 + 0.1 * i as f64).collect();
        let qd: Vec<f64> = (0..n).map(|i| 0.5 - 0.2 * i as f64).collect();
        let qdd: Vec<f64> = (0..n).map(|i| 1.0 - 0.3 * i as f64).collect();
        let d = Dynamics::new(&chain, Vector3::from(dynamics::STANDARD_GRAVITY), None);
        let mut data = Data::new(&chain);
        let mut out = vec![0.0; n];
        group.bench_function(format!("rnea/{name}"), |b| {
            b.iter(|| {
                let state = JointState {
                    q: black_box(&q),
                    qd: Some(black_box(&qd)),
                    qdd: Some(black_box(&qdd)),
                };
                dynamics::rnea(&d, &mut data, state, &mut out);
                black_box(&out);
            })
        });
        group.bench_function(format!("gravity/{name}"), |b| {
            b.iter(|| {
                dynamics::gravity_torques(&d, &mut data, black_box(&q), &mut out);
                black_box(&out);
            })
        });
        group.bench_function(format!("crba/{name}"), |b| {
            b.iter(|| {
                dynamics::crba(&d, &mut data, black_box(&q));
                black_box(&data.mass_matrix);
            })
        });
        let tau = out.clone();
        // The two routes on their own, then what `/fd` runs (ABA here: no mimic joint).
        group.bench_function(format!("aba/{name}"), |b| {
            b.iter(|| {
                dynamics::aba(&d, &mut data, black_box(&q), black_box(&qd), black_box(&tau), &mut out)
                    .expect("regular");
                black_box(&out);
            })
        });
        group.bench_function(format!("forward_dynamics_crba/{name}"), |b| {
            b.iter(|| {
                dynamics::forward_dynamics_crba(
                    &d,
                    &mut data,
                    black_box(&q),
                    black_box(&qd),
                    black_box(&tau),
                    &mut out,
                )
                .expect("regular");
                black_box(&out);
            })
        });
        group.bench_function(format!("forward_dynamics/{name}"), |b| {
            b.iter(|| {
                dynamics::forward_dynamics(&d, &mut data, black_box(&q), black_box(&qd), black_box(&tau), &mut out)
                    .expect("regular");
                black_box(&out);
            })
        });
    }
    group.finish();
}

criterion_group!(benches, bench_dynamics);
criterion_main!(benches);
