//! urdfkin against peers, in one run.
//!
//! Forward kinematics, q → tip pose (each setup checks that the peer's pose equals urdfkin's):
//!
//! - UR5 (`base_link` → `tool0`) and Panda (`panda_link0` → `panda_hand_tcp`): openrr's `k`
//!   (`SerialChain::set_joint_positions_unchecked` and `end_transform`, from the same URDF);
//! - UR5: ik-geo's `Robot::fk` (product of exponentials on the same axes and points).
//!
//! Closed-form IK, all solutions of one pose, no residual checks on either side:
//!
//! - UR5 (`base_link` → `tool0`): ik-geo's `three_parallel_two_intersecting`;
//! - ABB IRB 120 (`base_link` → `link_6`): ik-geo's `spherical_two_parallel` and
//!   rs-opw-kinematics (OPW parameters of the IRB 120; the setup checks that its forward
//!   kinematics equals the URDF's up to a fixed flange frame, so both solve the same problem).
//!
//! ik-geo is given the same axes and points, read from urdfkin's chain.

use std::hint::black_box;

use criterion::{criterion_group, criterion_main, Criterion};
use ik_geo::inverse_kinematics::auxiliary::Matrix3x7;
use ik_geo::nalgebra as na32;
use ik_geo::robot::IKSolver;
use nalgebra::{IsometryMatrix3, Rotation3, Translation3, UnitQuaternion};
use rs_opw_kinematics::glam::{DQuat, DVec3};
use rs_opw_kinematics::kinematic_traits::{Kinematics, Pose};
use rs_opw_kinematics::kinematics_impl::OPWKinematics;
use rs_opw_kinematics::parameters::opw_kinematics::Parameters;
use urdfkin::kinematics::ik::{self, IkOptions, LimitsMode, Solver};
use urdfkin::kinematics::{PreparedChain, RobotKinematics};
use urdfkin::model::{urdf, ScanLimits};

fn load(file: &str) -> RobotKinematics {
    let path = format!("{}/../../tests/fixtures/{file}", env!("CARGO_MANIFEST_DIR"));
    let text = std::fs::read_to_string(path).expect("fixture");
    RobotKinematics::new(urdf::parse(text.as_bytes(), &ScanLimits::default()).expect("valid"))
}

/// ik-geo's kinematic form of `chain`: h (3×6) and p (3×7: p01, p12, …, p6T); the tip's zero
/// rotation is returned to turn targets into ik-geo's (tool rotation identity).
fn ik_geo_form(chain: &PreparedChain) -> (na32::Matrix3x6<f64>, Matrix3x7<f64>, Rotation3<f64>) {
    let (axes, m) = ik::zero_axes(chain).expect("six revolute joints");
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
    (h, p, m.rotation)
}

fn ik_geo_target(
    target: &IsometryMatrix3<f64>,
    zero_rotation: &Rotation3<f64>,
) -> (na32::Matrix3<f64>, na32::Vector3<f64>) {
    let r = target.rotation.matrix() * zero_rotation.matrix().transpose();
    let t = target.translation.vector;
    (
        na32::Matrix3::from_iterator(r.iter().copied()),
        na32::Vector3::new(t.x, t.y, t.z),
    )
}

fn to_glam(pose: &IsometryMatrix3<f64>) -> Pose {
    let q = UnitQuaternion::from_rotation_matrix(&pose.rotation);
    let t = pose.translation.vector;
    Pose::from_parts(DVec3::new(t.x, t.y, t.z), DQuat::from_xyzw(q.i, q.j, q.k, q.w))
}

fn from_glam(pose: &Pose) -> IsometryMatrix3<f64> {
    let (t, r) = (pose.translation, pose.rotation);
    let q = UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(r.w, r.x, r.y, r.z));
    IsometryMatrix3::from_parts(Translation3::new(t.x, t.y, t.z), q.to_rotation_matrix())
}

fn pose_distance(a: &IsometryMatrix3<f64>, b: &IsometryMatrix3<f64>) -> f64 {
    (a.to_homogeneous() - b.to_homogeneous()).abs().max()
}

fn bench_ur5(c: &mut Criterion) {
    let kin = load("ur5_robot.urdf");
    let chain = kin.chain(Some("base_link"), Some("tool0")).expect("chain");
    let Solver::ThreeParallel(solver) = chain.ik() else {
        panic!("UR5: not in the family")
    };
    let options = IkOptions {
        residual: false,
        ..IkOptions::default()
    };
    let target = chain.tip_pose(&[0.3, -1.2, 1.0, -0.5, 1.1, 0.4]);
    let (h, p, zero_rotation) = ik_geo_form(&chain);
    let peer = ik_geo::robot::three_parallel_two_intersecting(h, p);
    let (rot, translation) = ik_geo_target(&target, &zero_rotation);
    let ours = chain
        .solve_ik(&target, None, LimitsMode::Flag, &options)
        .expect("solvable");
    let theirs = peer.ik(rot, translation);
    let exact = theirs.iter().filter(|(_, least_squares)| !least_squares).count();
    println!(
        "UR5 pose: urdfkin {} solutions, ik-geo {} ({exact} exact)",
        ours.solutions.len(),
        theirs.len()
    );

    let mut group = c.benchmark_group("peers_ur5_all_solutions");
    group.bench_function("urdfkin_raw", |b| {
        b.iter(|| solver.solve(black_box(&target), 0.0, 0.0, &options.tolerances))
    });
    group.bench_function("urdfkin_solve", |b| {
        b.iter(|| {
            chain
                .solve_ik(black_box(&target), None, LimitsMode::Flag, &options)
                .expect("solvable")
        })
    });
    group.bench_function("ik_geo", |b| b.iter(|| peer.ik(black_box(rot), black_box(translation))));
    group.finish();
}

/// The IRB 120's OPW parameters (ABB's product specification: 290 mm shoulder height, 270 mm
/// upper arm, 70 mm elbow offset, 302 mm forearm, 72 mm flange), in ROS-Industrial joint
/// coordinates as rs-opw-kinematics writes its other ABB arms.
fn irb120_opw() -> Parameters {
    Parameters {
        a1: 0.0,
        a2: -0.070,
        b: 0.0,
        c1: 0.290,
        c2: 0.270,
        c3: 0.302,
        c4: 0.072,
        offsets: [0.0, 0.0, -std::f64::consts::FRAC_PI_2, 0.0, 0.0, 0.0],
        sign_corrections: [1; 6],
        ..Parameters::new()
    }
}

fn bench_irb120(c: &mut Criterion) {
    let kin = load("irb120.urdf");
    let chain = kin.chain(Some("base_link"), Some("link_6")).expect("chain");
    let Solver::SphericalWrist(solver) = chain.ik() else {
        panic!("IRB 120: not a spherical wrist")
    };
    let options = IkOptions {
        residual: false,
        ..IkOptions::default()
    };
    let q = [0.3, 0.2, -0.4, 0.5, 0.7, 0.6];
    let target = chain.tip_pose(&q);

    let opw = OPWKinematics::new(irb120_opw());
    // The URDF's link_6 frame is OPW's end frame times a fixed rotation: find it at q = 0 and
    // check it at other configurations, or the comparison would be of different problems.
    let flange = from_glam(&opw.forward(&[0.0; 6])).inverse() * chain.tip_pose(&[0.0; 6]);
    for q in [q, [-1.0, 0.4, 0.3, -2.0, 1.2, 2.5], [2.0, -0.5, 0.9, 1.0, -0.3, -1.5]] {
        let d = pose_distance(&(from_glam(&opw.forward(&q)) * flange), &chain.tip_pose(&q));
        assert!(
            d < 1e-9,
            "rs-opw-kinematics' IRB 120 differs from the URDF by {d:e} at {q:?}"
        );
    }
    let opw_target = to_glam(&(target * flange.inverse()));
    let theirs = opw.inverse(&opw_target);
    let ours = chain
        .solve_ik(&target, None, LimitsMode::Flag, &options)
        .expect("solvable");
    let (h, p, zero_rotation) = ik_geo_form(&chain);
    let geo = ik_geo::robot::spherical_two_parallel(h, p);
    let (rot, translation) = ik_geo_target(&target, &zero_rotation);
    let geo_solutions = geo.ik(rot, translation);
    println!(
        "IRB 120 pose: urdfkin {} solutions, rs-opw-kinematics {}, ik-geo {}",
        ours.solutions.len(),
        theirs.len(),
        geo_solutions.len()
    );

    let mut group = c.benchmark_group("peers_irb120_all_solutions");
    group.bench_function("urdfkin_raw", |b| {
        b.iter(|| solver.solve(black_box(&target), None, &options.tolerances))
    });
    group.bench_function("urdfkin_solve", |b| {
        b.iter(|| {
            chain
                .solve_ik(black_box(&target), None, LimitsMode::Flag, &options)
                .expect("solvable")
        })
    });
    group.bench_function("rs_opw_kinematics", |b| b.iter(|| opw.inverse(black_box(&opw_target))));
    group.bench_function("ik_geo", |b| b.iter(|| geo.ik(black_box(rot), black_box(translation))));
    group.finish();
}

fn k_chain(file: &str, base_joint: &str, tip_link: &str) -> k::SerialChain<f64> {
    let path = format!("{}/../../tests/fixtures/{file}", env!("CARGO_MANIFEST_DIR"));
    let tree = k::Chain::<f64>::from_urdf_file(path).expect("k loads the URDF");
    let end = tree.find_link(tip_link).expect("tip link");
    let root = tree.find(base_joint).expect("first joint");
    k::SerialChain::new_unchecked(k::Chain::from_end_to_root(end, root))
}

fn k_pose(chain: &k::SerialChain<f64>) -> [[f64; 4]; 4] {
    let m = chain.end_transform().to_homogeneous();
    std::array::from_fn(|r| std::array::from_fn(|c| m[(r, c)]))
}

fn assert_same_pose(who: &str, theirs: [[f64; 4]; 4], ours: &IsometryMatrix3<f64>) {
    let ours = ours.to_homogeneous();
    let d = (0..16)
        .map(|i| (theirs[i / 4][i % 4] - ours[(i / 4, i % 4)]).abs())
        .fold(0.0, f64::max);
    assert!(d < 1e-12, "{who}'s pose differs from urdfkin's by {d:e}");
}

fn bench_fk(c: &mut Criterion) {
    let mut group = c.benchmark_group("peers_fk");
    let cases = [
        (
            "ur5",
            "ur5_robot.urdf",
            ("base_link", "shoulder_pan_joint", "tool0"),
            vec![0.3, -1.2, 1.0, -0.5, 1.1, 0.4],
        ),
        (
            "panda",
            "panda.urdf",
            ("panda_link0", "panda_joint1", "panda_hand_tcp"),
            vec![0.1, -0.2, 0.3, -1.5, 0.2, 1.8, 0.4],
        ),
    ];
    for (name, file, (base, first_joint, tip), q) in cases {
        let kin = load(file);
        let chain = kin.chain(Some(base), Some(tip)).expect("chain");
        let peer = k_chain(file, first_joint, tip);
        assert_eq!(peer.dof(), q.len(), "{name}: k's chain has the same joints");
        peer.set_joint_positions_unchecked(&q);
        assert_same_pose("k", k_pose(&peer), &chain.tip_pose(&q));
        group.bench_function(format!("{name}/urdfkin"), |b| b.iter(|| chain.tip_pose(black_box(&q))));
        group.bench_function(format!("{name}/k"), |b| {
            b.iter(|| {
                peer.set_joint_positions_unchecked(black_box(&q));
                peer.end_transform()
            })
        });
        if name == "ur5" {
            let (h, p, zero_rotation) = ik_geo_form(&chain);
            let geo = ik_geo::robot::three_parallel_two_intersecting(h, p);
            let q6: [f64; 6] = q.clone().try_into().expect("six joints");
            let (r, t) = geo.fk(&q6);
            let r = nalgebra::Matrix3::from_iterator(r.iter().copied()) * zero_rotation.matrix();
            assert_same_pose(
                "ik-geo",
                std::array::from_fn(|i| match i {
                    3 => [0.0, 0.0, 0.0, 1.0],
                    _ => [r[(i, 0)], r[(i, 1)], r[(i, 2)], t[i]],
                }),
                &chain.tip_pose(&q),
            );
            group.bench_function(format!("{name}/ik_geo"), |b| b.iter(|| geo.fk(black_box(&q6))));
        }
    }
    group.finish();
}

criterion_group!(benches, bench_fk, bench_ur5, bench_irb120);
criterion_main!(benches);
