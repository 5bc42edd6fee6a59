//! Inverse kinematics per call: all eight solutions of the course cobot and of UR5.
//!
//! Run with `cargo bench --bench ik`. `raw` is the closed-form solver alone (solutions on the
//! stack, no residual); `solve` adds limits, seeds and the wire-ready solution list; with
//! `residual` it also checks every solution by forward kinematics, as the service does.

use std::hint::black_box;

use criterion::{criterion_group, criterion_main, Criterion};
use urdfkin::kinematics::ik::{IkOptions, LimitsMode, Solver};
use urdfkin::kinematics::RobotKinematics;
use urdfkin::model::{urdf, ScanLimits};

fn load(text: &str) -> RobotKinematics {
    RobotKinematics::new(urdf::parse(text.as_bytes(), &ScanLimits::default()).expect("valid URDF"))
}

fn bench_ik(c: &mut Criterion) {
    let ur5 = std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/tests/fixtures/ur5_robot.urdf"))
        .expect("fixture");
    let cases = [
        ("cobot", load(urdfkin::store::COBOT_URDF), None),
        ("ur5_base_link_tool0", load(&ur5), Some(("base_link", "tool0"))),
    ];
    let mut group = c.benchmark_group("ik");
    for (name, kin, ends) in &cases {
        let chain = match ends {
            Some((base, tip)) => kin.chain(Some(base), Some(tip)).expect("chain"),
            None => kin.default_chain().expect("chain").clone(),
        };
        let Solver::ThreeParallel(solver) = chain.ik() else {
            panic!("{name}: not in the family")
        };
        let options = IkOptions::default();
        // A pose that all eight branches reach.
        let target = [[0.5, 1.0, -0.8, 0.2, -0.4, 0.6], [0.3, -1.2, 1.0, -0.5, 1.1, 0.4]]
            .iter()
            .map(|q| chain.tip_pose(q))
            .find(|t| solver.solve(t, 0.0, 0.0, &options.tolerances).as_slice().len() == 8)
            .expect("a pose with eight solutions");
        group.bench_function(format!("{name}/raw_all8"), |b| {
            b.iter(|| solver.solve(black_box(&target), 0.0, 0.0, &options.tolerances))
        });
        let without = IkOptions {
            residual: false,
            ..options
        };
        group.bench_function(format!("{name}/solve_all8"), |b| {
            b.iter(|| {
                chain
                    .solve_ik(black_box(&target), None, LimitsMode::Flag, &without)
                    .expect("solvable")
            })
        });
        group.bench_function(format!("{name}/solve_all8_with_residual"), |b| {
            b.iter(|| {
                chain
                    .solve_ik(black_box(&target), None, LimitsMode::Flag, &options)
                    .expect("solvable")
            })
        });
    }
    group.finish();
}

criterion_group!(benches, bench_ik);
criterion_main!(benches);
