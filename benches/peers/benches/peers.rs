//! urdfkin vs ik-geo on UR5 (`base_link` → `tool0`): all solutions of one pose, neither
//! checking residuals. ik-geo is given the same axes and points, read from urdfkin's chain.

use std::hint::black_box;

use criterion::{criterion_group, criterion_main, Criterion};
use ik_geo::robot::IKSolver;
use ik_geo::inverse_kinematics::auxiliary::Matrix3x7;
use ik_geo::nalgebra as na32;
use urdfkin::kinematics::ik::{self, IkOptions, LimitsMode, Solver};
use urdfkin::kinematics::RobotKinematics;
use urdfkin::model::{urdf, ScanLimits};

fn bench_peers(c: &mut Criterion) {
    let text = std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/../../tests/fixtures/ur5_robot.urdf")).expect("fixture");
    let kin = RobotKinematics::new(urdf::parse(text.as_bytes(), &ScanLimits::default()).expect("valid"));
    let chain = kin.chain(Some("base_link"), Some("tool0")).expect("chain");
    let Solver::ThreeParallel(solver) = &chain.ik else { panic!("not in the family") };
    let options = IkOptions { residual: false, ..IkOptions::default() };
    let q = [0.3, -1.2, 1.0, -0.5, 1.1, 0.4];
    let target = chain.tip_pose(&q);

    // ik-geo's kinematic form: h (3×6) and p (3×7: p01, p12, …, p6T), tool rotation identity.
    let (axes, m) = ik::zero_axes(&chain).expect("six revolute joints");
    let mut h = na32::Matrix3x6::zeros();
    let mut p = Matrix3x7::zeros();
    let mut previous = nalgebra::Vector3::zeros();
    for (i, (axis, point)) in axes.iter().enumerate() {
        h.set_column(i, &na32::Vector3::new(axis.x, axis.y, axis.z));
        let d = point - previous;
        p.set_column(i, &na32::Vector3::new(d.x, d.y, d.z));
        previous = *point;
    }
    let last = m.translation.vector - previous;
    p.set_column(6, &na32::Vector3::new(last.x, last.y, last.z));
    let peer = ik_geo::robot::three_parallel_two_intersecting(h, p);
    let r = target.rotation.matrix() * m.rotation.matrix().transpose();
    let rot = na32::Matrix3::from_iterator(r.iter().copied());
    let t = target.translation.vector;
    let translation = na32::Vector3::new(t.x, t.y, t.z);

    let ours = ik::solve(&chain, &target, None, LimitsMode::Flag, &options).expect("solvable");
    let theirs = peer.ik(rot, translation);
    let exact = theirs.iter().filter(|(_, least_squares)| !least_squares).count();
    println!("UR5 pose: urdfkin {} solutions, ik-geo {} ({} exact)", ours.solutions.len(), theirs.len(), exact);

    let mut group = c.benchmark_group("peers_ur5_all_solutions");
    group.bench_function("urdfkin_raw", |b| b.iter(|| solver.solve(black_box(&target), 0.0, 0.0, &options.tolerances)));
    group.bench_function("urdfkin_solve", |b| {
        b.iter(|| ik::solve(&chain, black_box(&target), None, LimitsMode::Flag, &options).expect("solvable"))
    });
    group.bench_function("ik_geo", |b| b.iter(|| peer.ik(black_box(rot), black_box(translation))));
    group.finish();
}

criterion_group!(benches, bench_peers);
criterion_main!(benches);
