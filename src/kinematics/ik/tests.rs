//! Tests of the closed-form solver against the course's table, the course's own
//! equations (an independent solver for the cobot), and FK round trips.

use std::f64::consts::PI;

use nalgebra::{IsometryMatrix3, Matrix4};
use proptest::prelude::*;

use super::three_parallel::{wrap, Singularity};
use super::*;
use crate::kinematics::RobotKinematics;
use crate::model::{urdf, ScanLimits};

const COBOT: &str = include_str!("../../store/Cobot.urdf");
const COURSE_Q: [f64; 6] = [0.5, 1.0, -0.8, 0.2, -0.4, 0.6];

#[rustfmt::skip]
const COURSE_TABLE: [[f64; 6]; 8] = [
    [0.5000, -0.0185, 0.8937, 2.6664, 0.4000, -2.5416],
    [0.5000, 0.8619, -0.8937, -2.7098, 0.4000, -2.5416],
    [0.5000, 0.2117, 0.8000, -0.6117, -0.4000, 0.6000],
    [0.5000, 1.0000, -0.8000, 0.2000, -0.4000, 0.6000],
    [-2.8544, 2.1720, 0.7444, 3.0954, 2.5402, 0.7459],
    [-2.8544, 2.9056, -0.7444, -2.4325, 2.5402, 0.7459],
    [-2.8544, 2.2547, 0.9425, -0.3269, -2.5402, -2.3957],
    [-2.8544, -3.1002, -0.9425, 0.6297, -2.5402, -2.3957],
];

fn load(text: &str) -> RobotKinematics {
    RobotKinematics::new(urdf::parse(text.as_bytes(), &ScanLimits::default()).unwrap())
}

fn ur5() -> RobotKinematics {
    load(&std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/tests/fixtures/ur5_robot.urdf")).unwrap())
}

fn angle_diff(a: f64, b: f64) -> f64 {
    wrap(a - b).abs()
}

fn q_distance(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| angle_diff(*x, *y)).fold(0.0, f64::max)
}

/// How far `q` may be from its recovered solution: 1e-9, looser within a hair of the elbow
/// (sin q3 = 0) or wrist (sin q5 = 0) boundaries, where the pose fixes q3 or q5 only to
/// about the rounding of the position (~1e-15 m) divided by the arm length times that sine.
fn recovery_tolerance(q: &[f64; 6]) -> f64 {
    let conditioning = q[2].sin().abs().min(q[4].sin().abs());
    1e-9f64.max(1e-14 / conditioning)
}

/// Distance from `q` to the nearest solution (max over joints, modulo 2π).
fn nearest_solution(answer: &IkAnswer, q: &[f64]) -> f64 {
    answer
        .solutions
        .iter()
        .map(|s| q_distance(&s.q, q))
        .fold(f64::MAX, f64::min)
}

/// Checks that every solution reproduces the target by forward kinematics.
fn assert_reproduces(chain: &Chain, target: &IsometryMatrix3<f64>, answer: &IkAnswer, tol: f64) {
    for s in &answer.solutions {
        let pose = chain.tip_pose(&s.q);
        let dp = (pose.translation.vector - target.translation.vector).norm();
        let dr = rotation_distance(&pose.rotation, &target.rotation);
        assert!(
            dp < tol && dr < tol,
            "solution {:?} misses the target by {dp:e} m, {dr:e} rad",
            s.q
        );
        let reported = s.residual.unwrap();
        assert!((reported.position_m - dp).abs() < 1e-15 && (reported.rotation_rad - dr).abs() < 1e-15);
    }
}

#[test]
fn course_pose_gives_the_course_table_in_order() {
    let kin = load(COBOT);
    let chain = kin.default_chain().unwrap();
    assert_eq!(chain.ik().family(), Some(three_parallel::FAMILY));
    let target = chain.tip_pose(&COURSE_Q);
    let answer = chain
        .solve_ik(&target, None, LimitsMode::Flag, &IkOptions::default())
        .unwrap();
    assert_eq!(answer.solutions.len(), 8);
    for (row, (solution, want)) in answer.solutions.iter().zip(COURSE_TABLE).enumerate() {
        assert!(
            q_distance(&solution.q, &want) < 1e-4,
            "row {}: {:?} vs {want:?}",
            row + 1,
            solution.q
        );
        assert!(solution.within_limits);
        assert_eq!(solution.singular, None);
        let want = three_parallel::Branch {
            shoulder_front: row < 4,
            wrist_positive: row % 4 < 2,
            elbow_positive: row % 2 == 0,
        };
        assert_eq!(solution.branch, Some(want.labels()));
    }
    assert!(q_distance(&answer.solutions[3].q, &COURSE_Q) < 1e-12);
    assert_reproduces(chain, &target, &answer, 1e-12);
}

#[test]
fn course_parameters_are_derived_from_the_urdf() {
    let kin = load(COBOT);
    let Solver::ThreeParallel(solver) = &kin.default_chain().unwrap().ik() else {
        panic!("not detected")
    };
    let p = solver.course.expect("UR layout");
    let want = [0.056 + 0.0799, 0.694, 0.675, 0.1155, 0.1155, 0.0675];
    let got = [p.d1, p.a2, p.a3, p.d4, p.d5, p.d6];
    for (g, w) in got.iter().zip(want) {
        assert!((g - w).abs() < 1e-8, "{got:?} vs {want:?}");
    }
    assert_eq!(solver.checks.parallel_2_3_rad, 0.0);
    assert!(solver.checks.distance_5_6_m < 1e-12);
}

#[test]
fn ur5_chains_are_detected_from_geometry() {
    let kin = ur5();
    for (base, tip) in [
        ("base_link", "tool0"),
        ("base_link", "ee_link"),
        ("base", "tool0"),
        ("world", "wrist_3_link"),
    ] {
        let chain = kin.chain(Some(base), Some(tip)).unwrap();
        assert_eq!(chain.ik().family(), Some(three_parallel::FAMILY), "{base}->{tip}");
    }
    let chain = kin.chain(Some("base_link"), Some("tool0")).unwrap();
    let Solver::ThreeParallel(solver) = chain.ik() else {
        unreachable!()
    };
    let p = solver.course.unwrap();
    // UR5 DH: d1 = 0.089159, a2 = 0.425, a3 = 0.39225, d4 = 0.10915, d5 = 0.09465, d6 = 0.0823.
    let want = [0.089159, 0.425, 0.39225, 0.10915, 0.09465, 0.0823];
    for (g, w) in [p.d1, p.a2, p.a3, p.d4, p.d5, p.d6].iter().zip(want) {
        assert!((g - w).abs() < 1e-9, "{p:?}");
    }
}

#[test]
fn chains_outside_the_family_say_why() {
    let panda =
        load(&std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/tests/fixtures/panda.urdf")).unwrap());
    let chain = panda.chain(Some("panda_link0"), Some("panda_hand_tcp")).unwrap();
    match &chain.ik() {
        Solver::None { reason } => assert!(reason.contains("7 degrees of freedom"), "{reason}"),
        other => panic!("{other:?}"),
    }
    // The IRB 120 is outside this family but has a spherical wrist.
    let irb =
        load(&std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/tests/fixtures/irb120.urdf")).unwrap());
    let chain = irb.chain(Some("base_link"), Some("tool0")).unwrap();
    assert_eq!(chain.ik().family(), Some(spherical_wrist::FAMILY_TWO_PARALLEL));
    // A cobot with a slightly tilted elbow is outside the tolerance, and the reason gives the number.
    let tilted = COBOT.replace(
        r#"<origin xyz="0.694 0 0" rpy="0 0 0"/>"#,
        r#"<origin xyz="0.694 0 0" rpy="0.00001 0 0"/>"#,
    );
    let kin = load(&tilted);
    let chain = kin.default_chain().unwrap();
    match &chain.ik() {
        Solver::None { reason } => assert!(
            reason.contains("axes 2 and 3 are not parallel")
                && reason.contains("1.000e-5")
                && reason.contains("the wrist is not spherical"),
            "{reason}"
        ),
        other => panic!("{other:?}"),
    }
    let target = chain.tip_pose(&[0.0; 6]);
    assert!(matches!(
        chain.solve_ik(&target, None, LimitsMode::Flag, &IkOptions::default()),
        Err(KinematicsError::NoAnalyticSolver { .. })
    ));
}

/// The cobot as Denavit–Hartenberg parameters `(d, a, α)` (θ offsets are zero): the
/// cobot's URDF equals this model up to its 8-digit π/2 (checked below).
const COURSE_DH: [(f64, f64, f64); 6] = [
    (0.056 + 0.0799, 0.0, PI / 2.0),
    (0.0, 0.694, 0.0),
    (0.0, 0.675, 0.0),
    (0.1155, 0.0, PI / 2.0),
    (0.1155, 0.0, -PI / 2.0),
    (0.0675, 0.0, 0.0),
];

fn dh(theta: f64, (d, a, alpha): (f64, f64, f64)) -> Matrix4<f64> {
    let (st, ct) = theta.sin_cos();
    let (sa, ca) = alpha.sin_cos();
    #[rustfmt::skip]
    let m = Matrix4::new(
        ct, -st * ca, st * sa, a * ct,
        st, ct * ca, -ct * sa, a * st,
        0.0, sa, ca, d,
        0.0, 0.0, 0.0, 1.0,
    );
    m
}

fn dh_fk(q: &[f64; 6]) -> Matrix4<f64> {
    (0..6).fold(Matrix4::identity(), |t, i| t * dh(q[i], COURSE_DH[i]))
}

/// The course's closed-form equations (§4) on its DH frames, with the planar elbow solved on
/// the position of frame 4: an independent solver for the cobot. Candidates are kept when
/// the DH forward kinematics reproduces the target.
fn course_equations(t: &Matrix4<f64>) -> Vec<[f64; 6]> {
    let (d4, d6) = (COURSE_DH[3].0, COURSE_DH[5].0);
    let (a2, a3) = (COURSE_DH[1].1, COURSE_DH[2].1);
    let (px, py) = (t[(0, 3)], t[(1, 3)]);
    let p05 = [px - d6 * t[(0, 2)], py - d6 * t[(1, 2)]];
    let r = p05[0].hypot(p05[1]);
    let mut out = Vec::new();
    if r < d4 {
        return out;
    }
    for s1 in [1.0, -1.0] {
        let th1 = p05[1].atan2(p05[0]) + s1 * (d4 / r).acos() + PI / 2.0;
        let (s, c) = th1.sin_cos();
        let arg5 = ((px * s - py * c - d4) / d6).clamp(-1.0, 1.0);
        for s5 in [1.0, -1.0] {
            let th5 = s5 * arg5.acos();
            let sin5 = th5.sin();
            let th6 = ((-t[(0, 1)] * s + t[(1, 1)] * c) / sin5).atan2(-(-t[(0, 0)] * s + t[(1, 0)] * c) / sin5);
            let t14 = dh(th1, COURSE_DH[0]).try_inverse().unwrap()
                * t
                * dh(th6, COURSE_DH[5]).try_inverse().unwrap()
                * dh(th5, COURSE_DH[4]).try_inverse().unwrap()
                * dh(0.0, COURSE_DH[3]).try_inverse().unwrap();
            let (x, y) = (t14[(0, 3)], t14[(1, 3)]);
            let big_d = (x * x + y * y - a2 * a2 - a3 * a3) / (2.0 * a2 * a3);
            if big_d.abs() > 1.0 {
                continue;
            }
            let th234 = t14[(1, 0)].atan2(t14[(0, 0)]);
            for s3 in [1.0, -1.0] {
                let th3 = (s3 * (1.0 - big_d * big_d).sqrt()).atan2(big_d);
                let th2 = y.atan2(x) - (a3 * th3.sin()).atan2(a2 + a3 * th3.cos());
                let q = [th1, th2, th3, th234 - th2 - th3, th5, th6].map(wrap);
                if (dh_fk(&q) - t).abs().max() < 1e-6 {
                    out.push(q);
                }
            }
        }
    }
    out
}

#[test]
fn the_cobot_urdf_is_the_course_dh_model() {
    let kin = load(COBOT);
    let chain = kin.default_chain().unwrap();
    for q in [COURSE_Q, [0.0; 6], [3.0, -2.0, 1.0, -0.5, 2.5, -3.0]] {
        let err = (chain.tip_pose(&q).to_homogeneous() - dh_fk(&q)).abs().max();
        assert!(err < 1e-8, "{err:e}");
    }
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 4000, ..ProptestConfig::default() })]

    /// FK → IK on the cobot: the original q is among the solutions, every solution
    /// reproduces the target, and the count equals the course equations' count.
    #[test]
    fn cobot_round_trip(q in proptest::array::uniform6(-PI..PI)) {
        let kin = load_cached_cobot();
        let chain = kin.default_chain().unwrap();
        let target = chain.tip_pose(&q);
        let answer = chain.solve_ik(&target, None, LimitsMode::Flag, &IkOptions::default()).unwrap();
        let nearest = nearest_solution(&answer, &q);
        prop_assert!(
            nearest < recovery_tolerance(&q), "q {q:?} not recovered (nearest {nearest:e})");
        assert_reproduces(chain, &target, &answer, 1e-9);
        // 8, 6, 4 or 2, unless two branches merged at a singularity (then flagged).
        let merged = answer.solutions.iter().any(|s| s.singular.is_some());
        prop_assert!(matches!(answer.solutions.len(), 2 | 4 | 6 | 8) || merged, "{} solutions", answer.solutions.len());
        // The course's equations assume an exact π/2 where the URDF says 1.57079633, so their
        // solutions differ by ~1e-8, amplified up to 1e-4 within a few degrees of the shoulder,
        // wrist or elbow boundaries: compare away from those.
        let q1s: Vec<f64> = answer.solutions.iter().map(|s| s.q[0]).collect();
        let shoulders_apart = q1s.iter().all(|a| q1s.iter().all(|b| angle_diff(*a, *b) < 1e-9 || angle_diff(*a, *b) > 0.05));
        let clear = shoulders_apart
            && answer.solutions.iter().all(|s| s.q[4].sin().abs() > 0.05 && s.q[2].sin().abs() > 0.05);
        if clear {
            let independent = course_equations(&target.to_homogeneous());
            prop_assert_eq!(answer.solutions.len(), independent.len(), "q {:?}", q);
            for other in &independent {
                let nearest = nearest_solution(&answer, other);
                prop_assert!(nearest < 1e-4, "course solution {other:?} missing (nearest {nearest:e})");
            }
        }
    }

    /// FK → IK on UR5 for several base/tip choices (including a base turned by π).
    #[test]
    fn ur5_round_trip(q in proptest::array::uniform6(-PI..PI), ends in 0usize..4) {
        let (base, tip) = [("base_link", "tool0"), ("base_link", "ee_link"), ("base", "tool0"), ("world", "wrist_3_link")][ends];
        let kin = load_cached_ur5();
        let chain = kin.chain(Some(base), Some(tip)).unwrap();
        let target = chain.tip_pose(&q);
        let answer = chain.solve_ik(&target, None, LimitsMode::Flag, &IkOptions::default()).unwrap();
        let nearest = nearest_solution(&answer, &q);
        prop_assert!(
            nearest < recovery_tolerance(&q), "{base}->{tip} q {q:?} not recovered (nearest {nearest:e})");
        assert_reproduces(&chain, &target, &answer, 1e-9);
        prop_assert!(matches!(answer.solutions.len(), 2 | 4 | 6 | 8));
        // Solutions are distinct and in branch order.
        let keys: Vec<_> = answer.solutions.iter().map(|s| three_parallel::Branch::index_of_labels(s.branch.unwrap())).collect();
        prop_assert!(keys.windows(2).all(|w| w[0] < w[1]));
    }
}

fn load_cached_cobot() -> &'static RobotKinematics {
    static KIN: std::sync::OnceLock<RobotKinematics> = std::sync::OnceLock::new();
    KIN.get_or_init(|| load(COBOT))
}

fn load_cached_ur5() -> &'static RobotKinematics {
    static KIN: std::sync::OnceLock<RobotKinematics> = std::sync::OnceLock::new();
    KIN.get_or_init(ur5)
}

#[test]
fn wrist_singularity_returns_q6_from_the_seed() {
    let kin = load(COBOT);
    let chain = kin.default_chain().unwrap();
    let Solver::ThreeParallel(solver) = &chain.ik() else {
        unreachable!()
    };
    // The exact singularity of this URDF (its 8-digit π/2 puts it 3e-9 rad from q5 = 0).
    let q5 = solver.wrist_singular_q5();
    assert!(q5.abs() < 1e-8);
    let q = [0.4, -1.1, 1.3, 0.5, q5, 0.9];
    let target = chain.tip_pose(&q);
    let answer = chain
        .solve_ik(&target, Some(&q), LimitsMode::Flag, &IkOptions::default())
        .unwrap();
    // On the shoulder branch of q the two wrist branches coincide (2 solutions, one per
    // elbow); the other shoulder branch is not singular (4 solutions).
    assert_eq!(answer.solutions.len(), 6);
    let singular: Vec<_> = answer
        .solutions
        .iter()
        .filter(|s| s.singular == Some(Singularity::Wrist.as_str()))
        .collect();
    assert_eq!(singular.len(), 2);
    assert!(
        singular
            .iter()
            .all(|s| (s.q[5] - 0.9).abs() < 1e-12 && (s.q[0] - 0.4).abs() < 1e-12),
        "q6 comes from the seed"
    );
    let nearest = nearest_solution(&answer, &q);
    assert!(nearest < 1e-9, "{nearest:e}");
    assert_reproduces(chain, &target, &answer, 1e-9);
    // Without a seed q6 = 0 and q4 takes up the rest.
    let answer = chain
        .solve_ik(&target, None, LimitsMode::Flag, &IkOptions::default())
        .unwrap();
    assert!(answer
        .solutions
        .iter()
        .filter(|s| s.singular == Some(Singularity::Wrist.as_str()))
        .all(|s| s.q[5] == 0.0));
    assert_reproduces(chain, &target, &answer, 1e-9);
}

/// At the exact wrist singularity q6 also turns the wrist centre's offset about axis 4, so a
/// q6 of 0 (no seed) can leave the elbow out of reach of a pose the arm takes: q6 is then
/// moved until the elbow reaches. Every configuration with the wrist exactly singular is
/// solved on its own shoulder branch, by solutions that reproduce it, on the cobot and UR5.
#[test]
fn at_the_wrist_singularity_q6_is_chosen_so_that_the_elbow_reaches() {
    let cobot = load(COBOT);
    let ur5 = load_cached_ur5();
    let chains = [
        cobot.default_chain().unwrap().clone(),
        ur5.chain(Some("base_link"), Some("tool0")).unwrap(),
    ];
    for chain in &chains {
        let Solver::ThreeParallel(solver) = &chain.ik() else {
            unreachable!()
        };
        let q5 = solver.wrist_singular_q5();
        let mut state = 0x2545_f491_4f6c_dd1du64;
        let mut next = || {
            state ^= state << 13;
            state ^= state >> 7;
            state ^= state << 17;
            (state >> 11) as f64 / (1u64 << 53) as f64 * 2.0 * PI - PI
        };
        for _ in 0..300 {
            let q = [next(), next(), next(), next(), q5, next()];
            let target = chain.tip_pose(&q);
            let answer = chain
                .solve_ik(&target, None, LimitsMode::Flag, &IkOptions::default())
                .unwrap();
            assert_reproduces(chain, &target, &answer, 1e-9);
            assert!(
                answer.solutions.iter().any(|s| angle_diff(s.q[0], q[0]) < 1e-9),
                "{q:?}: no solution on its own shoulder branch ({} solutions, {:?})",
                answer.solutions.len(),
                answer.reason
            );
        }
    }
    // The case first found, on the cobot: before, "out of reach" and no solution.
    let chain = cobot.default_chain().unwrap();
    let q = [2.8229, 0.3745, 0.1966, 1.7067, 0.0, 1.8137];
    let target = chain.tip_pose(&q);
    let answer = chain
        .solve_ik(&target, None, LimitsMode::Flag, &IkOptions::default())
        .unwrap();
    assert!(!answer.solutions.is_empty(), "{:?}", answer.reason);
    assert_reproduces(chain, &target, &answer, 1e-9);
}

#[test]
fn full_stretch_merges_the_elbow_branches() {
    let kin = load(COBOT);
    let chain = kin.default_chain().unwrap();
    let Solver::ThreeParallel(solver) = &chain.ik() else {
        unreachable!()
    };
    let q3 = solver.elbow_straight_q3();
    assert!(q3.abs() < 1e-15);
    let q = [0.3, -0.7, q3, 0.4, 1.2, -0.5];
    let target = chain.tip_pose(&q);
    let answer = chain
        .solve_ik(&target, None, LimitsMode::Flag, &IkOptions::default())
        .unwrap();
    let elbow: Vec<_> = answer
        .solutions
        .iter()
        .filter(|s| s.singular == Some(Singularity::Elbow.as_str()))
        .collect();
    assert!(!elbow.is_empty());
    let nearest = nearest_solution(&answer, &q);
    assert!(nearest < 1e-9, "{nearest:e}");
    assert_reproduces(chain, &target, &answer, 1e-9);
}

/// A cobot whose offsets along axes 2–4 cancel (d4 = 0), so that its wrist centre can reach
/// axis 1, and with exact π/2 rolls so that the singularity is exact.
fn cobot_without_shoulder_offset() -> RobotKinematics {
    load(
        &COBOT
            .replace(
                r#"<origin xyz="0.675 0 0.1155" rpy="0 0 0"/>"#,
                r#"<origin xyz="0.675 0 0" rpy="0 0 0"/>"#,
            )
            .replace("1.57079633", "1.5707963267948966"),
    )
}

#[test]
fn wrist_centre_on_axis_1_frees_q1() {
    let kin = cobot_without_shoulder_offset();
    let chain = kin.default_chain().unwrap();
    // Upper arm and forearm straight up (q2 = π/2, q3 = 0) with the wrist offset d5 vertical
    // too (q2 + q3 + q4 = 0) put the wrist centre on axis 1.
    let q = [0.7, PI / 2.0, 0.0, -PI / 2.0, 0.8, 0.2];
    let target = chain.tip_pose(&q);
    let answer = chain
        .solve_ik(&target, Some(&q), LimitsMode::Flag, &IkOptions::default())
        .unwrap();
    assert!(!answer.solutions.is_empty());
    assert!(answer
        .solutions
        .iter()
        .all(|s| s.singular == Some(Singularity::Shoulder.as_str())));
    assert!(
        answer.solutions.iter().all(|s| (s.q[0] - 0.7).abs() < 1e-12),
        "q1 comes from the seed"
    );
    assert_reproduces(chain, &target, &answer, 1e-9);
    let nearest = nearest_solution(&answer, &q);
    assert!(nearest < 1e-9, "{nearest:e}");
}

#[test]
fn unreachable_targets_are_empty_answers_with_a_reason() {
    let kin = load(COBOT);
    let chain = kin.default_chain().unwrap();
    let far = IsometryMatrix3::translation(3.0, 0.0, 0.5);
    let answer = chain
        .solve_ik(&far, None, LimitsMode::Flag, &IkOptions::default())
        .unwrap();
    assert!(answer.solutions.is_empty());
    assert!(answer.reason.unwrap().contains("out of reach"));
    let near_axis = IsometryMatrix3::translation(0.0, 0.0, 0.5);
    let answer = chain
        .solve_ik(&near_axis, None, LimitsMode::Flag, &IkOptions::default())
        .unwrap();
    assert!(answer.solutions.is_empty());
    assert!(answer.reason.unwrap().contains("closer to axis 1"));
}

#[test]
fn seeds_and_limits() {
    let kin = ur5();
    let chain = kin.chain(Some("base_link"), Some("tool0")).unwrap();
    let q = [0.5, -1.0, 1.2, -0.8, 1.1, 0.4];
    let target = chain.tip_pose(&q);
    // UR5 joints allow ±2π (the elbow ±π): a seed near −2π moves q1 and q6 there, while
    // q2 + 2π would leave the limits and stays.
    let seed = [0.5 - 2.0 * PI, -1.0 + 2.0 * PI, 1.2, -0.8, 1.1, 0.4 - 2.0 * PI];
    let answer = chain
        .solve_ik(&target, Some(&seed), LimitsMode::Flag, &IkOptions::default())
        .unwrap();
    let best = answer
        .solutions
        .iter()
        .min_by(|a, b| q_distance(&a.q, &q).total_cmp(&q_distance(&b.q, &q)))
        .unwrap();
    assert!(
        (best.q[0] - seed[0]).abs() < 1e-9 && (best.q[5] - seed[5]).abs() < 1e-9,
        "{:?}",
        best.q
    );
    assert!(
        (best.q[1] - seed[1]).abs() < 1e-9,
        "q2 + 2π = 5.28 is within ±2π: {:?}",
        best.q
    );
    assert_reproduces(&chain, &target, &answer, 1e-9);
    // Narrow limits on a copy of the cobot: enforce drops what is outside, flag keeps it.
    let narrow = COBOT.replace(
        r#"<limit lower="-6.283185307179586" upper="6.283185307179586" effort="150" velocity="3.15"/>
  </joint>
  <joint name="joint_1""#,
        r#"<limit lower="0" upper="1" effort="150" velocity="3.15"/>
  </joint>
  <joint name="joint_1""#,
    );
    assert_ne!(narrow, COBOT);
    let kin = load(&narrow);
    let chain = kin.default_chain().unwrap();
    let target = chain.tip_pose(&COURSE_Q);
    let flagged = chain
        .solve_ik(&target, None, LimitsMode::Flag, &IkOptions::default())
        .unwrap();
    assert_eq!(flagged.solutions.len(), 8);
    assert_eq!(flagged.solutions.iter().filter(|s| s.within_limits).count(), 4);
    let enforced = chain
        .solve_ik(&target, None, LimitsMode::Enforce, &IkOptions::default())
        .unwrap();
    assert_eq!(enforced.solutions.len(), 4);
    assert!(enforced.solutions.iter().all(|s| (0.0..=1.0).contains(&s.q[0])));
}

#[test]
fn targets_are_checked_and_projected() {
    let mut m = Matrix4::identity();
    m[(3, 0)] = 0.1;
    assert!(matches!(target_from_matrix(&m), Err(KinematicsError::InvalidTarget(e)) if e.contains("bottom row")));
    let mut m = Matrix4::identity();
    m[(0, 0)] = 1.1;
    assert!(matches!(target_from_matrix(&m), Err(KinematicsError::InvalidTarget(e)) if e.contains("not orthonormal")));
    let mut m = Matrix4::identity();
    m[(2, 2)] = -1.0;
    assert!(matches!(target_from_matrix(&m), Err(KinematicsError::InvalidTarget(e)) if e.contains("reflection")));
    let mut m = Matrix4::identity();
    m[(0, 1)] = 2e-4;
    let projected = target_from_matrix(&m).unwrap();
    let r = projected.rotation.matrix();
    assert!((r.transpose() * r - nalgebra::Matrix3::identity()).abs().max() < 1e-15);
    assert!((r - m.fixed_view::<3, 3>(0, 0)).abs().max() < 2e-4);
}

proptest! {
    /// The projection is the SVD's `U·Vᵀ` (the reference definition of the nearest
    /// rotation), for rotations perturbed by up to the tolerance in every entry.
    #[test]
    fn projection_is_the_svd_polar_factor(
        rpy in prop::array::uniform3(-PI..PI),
        noise in prop::array::uniform9(-1.0f64..1.0),
        size in prop::sample::select(vec![1e-14, 1e-9, 1e-6, 1e-4, 3e-4]),
    ) {
        let [roll, pitch, yaw] = rpy;
        let r = *nalgebra::Rotation3::from_euler_angles(roll, pitch, yaw).matrix()
            + nalgebra::Matrix3::from_row_slice(&noise) * size;
        let projected = nearest_rotation(&r).unwrap();
        let svd = r.svd(true, true);
        let reference = svd.u.unwrap() * svd.v_t.unwrap();
        let p = projected.matrix();
        prop_assert!((p - reference).abs().max() < 1e-14, "{p} vs {reference}");
        prop_assert!((p.transpose() * p - nalgebra::Matrix3::identity()).abs().max() < 1e-15);
    }
}

#[test]
fn missing_branches_of_ur5_at_a_tenth_say_why_with_numbers() {
    // UR5 base_link→tool0 at q = [0.1]×6 has 6 solutions (an independent numeric search finds
    // the same 6): the two back-shoulder, positive-wrist branches cannot reach.
    let kin = ur5();
    let chain = kin.chain(Some("base_link"), Some("tool0")).unwrap();
    let target = chain.tip_pose(&[0.1; 6]);
    let answer = chain
        .solve_ik(&target, None, LimitsMode::Flag, &IkOptions::default())
        .unwrap();
    assert_eq!(answer.solutions.len(), 6);
    assert_eq!(answer.missing.len(), 2, "{:?}", answer.missing);
    let present: Vec<usize> = answer
        .solutions
        .iter()
        .map(|s| three_parallel::Branch::index_of_labels(s.branch.unwrap()))
        .collect();
    for m in &answer.missing {
        let index = three_parallel::Branch::index_of_labels(m.branch);
        assert!(index < 8 && !present.contains(&index), "{m:?}");
        assert!(m.reason.contains("elbow cannot reach"), "{}", m.reason);
        // a2 + a3 of UR5 = 0.425 + 0.39225.
        assert!(m.reason.contains("a2 + a3 = 0.8173 m"), "{}", m.reason);
    }
    // A generic pose has all eight and nothing missing.
    let target = chain.tip_pose(&[0.3, -0.9, 1.2, -0.6, 0.8, 0.4]);
    let answer = chain
        .solve_ik(&target, None, LimitsMode::Flag, &IkOptions::default())
        .unwrap();
    assert_eq!(answer.solutions.len(), 8);
    assert!(answer.missing.is_empty(), "{:?}", answer.missing);
}

#[test]
fn coinciding_branches_are_listed_as_missing() {
    // At the course's wrist singularity (q5 = 0) the wrist branches coincide.
    let kin = load(COBOT);
    let chain = kin.default_chain().unwrap();
    let q = [0.5, 1.0, -0.8, 0.2, 0.0, 0.6];
    let answer = chain
        .solve_ik(&chain.tip_pose(&q), Some(&q), LimitsMode::Flag, &IkOptions::default())
        .unwrap();
    assert_eq!(answer.solutions.len() + answer.missing.len(), 8, "{:?}", answer.missing);
    assert!(
        answer.missing.iter().all(|m| m.reason.contains("wrist singularity")),
        "{:?}",
        answer.missing
    );
}
