//! Round trips, singular poses and an independent count (a many-seed numeric search) for the
//! spherical-wrist solver, on the IRB 120 and on synthetic arms of each layout with rotated
//! bases, tilted axes and tool frames.

use std::time::Duration;

use nalgebra::IsometryMatrix3;

use super::*;
use crate::kinematics::chain::Chain;
use crate::kinematics::geometry::rotation_distance;
use crate::kinematics::ik::numeric::{self, NumericOptions};
use crate::kinematics::ik::{IkAnswer, IkOptions, LimitsMode, Solver};
use crate::kinematics::testing;
use crate::kinematics::RobotKinematics;
use crate::model::{urdf, ScanLimits};

/// A 6R arm: `joints[i] = (xyz, rpy)` of joint i's origin (axis z in its frame), a rotated
/// base and a tool frame.
fn arm(joints: [([f64; 3], [f64; 3]); 6]) -> RobotKinematics {
    let mut text = String::from(
        r#"<robot name="arm"><link name="world"/><link name="base"/>
        <joint name="mount" type="fixed"><parent link="world"/><child link="base"/>
        <origin xyz="0.1 -0.2 0.3" rpy="0.2 -0.1 0.4"/></joint>"#,
    );
    let mut parent = "base".to_string();
    for (i, (xyz, rpy)) in joints.iter().enumerate() {
        let child = format!("l{}", i + 1);
        text += &format!(
            r#"<link name="{child}"/><joint name="j{}" type="continuous"><parent link="{parent}"/>
            <child link="{child}"/><origin xyz="{} {} {}" rpy="{} {} {}"/><axis xyz="0 0 1"/></joint>"#,
            i + 1,
            xyz[0],
            xyz[1],
            xyz[2],
            rpy[0],
            rpy[1],
            rpy[2]
        );
        parent = child;
    }
    text += r#"<link name="tool0"/><joint name="tool" type="fixed"><parent link="l6"/><child link="tool0"/>
        <origin xyz="0.01 0.02 0.1" rpy="0.1 0.2 0.3"/></joint></robot>"#;
    RobotKinematics::new(urdf::parse(text.as_bytes(), &ScanLimits::default()).unwrap())
}

/// The wrist shared by the synthetic arms: axis 5 through a point of axis 4, axis 6 through
/// the same point, both 1.2 rad (not a right angle) from axis 5, so axes 4 and 6 align at
/// q5 = 0.
const WRIST: [([f64; 3], [f64; 3]); 3] = [
    ([0.05, 0.02, 0.3], [0.3, 0.2, 0.1]),
    ([0.0, 0.0, 0.25], [1.2, 0.0, 0.0]),
    ([0.0, 0.0, 0.0], [-1.2, 0.0, 0.0]),
];

fn with_wrist(first: [([f64; 3], [f64; 3]); 3]) -> RobotKinematics {
    arm([first[0], first[1], first[2], WRIST[0], WRIST[1], WRIST[2]])
}

/// Axes 2 ∥ 3, with offsets along them (as the PUMA 560's shoulder).
fn two_parallel() -> RobotKinematics {
    with_wrist([
        ([0.0, 0.0, 0.3], [0.0, 0.0, 0.0]),
        ([0.05, 0.02, 0.1], [1.3, 0.2, 0.1]),
        ([0.4, 0.03, 0.01], [0.0, 0.0, 0.0]),
    ])
}

/// Axes 1 and 2 meet; axis 3 is tilted.
fn two_intersecting() -> RobotKinematics {
    with_wrist([
        ([0.0, 0.0, 0.3], [0.0, 0.0, 0.0]),
        ([0.0, 0.0, 0.1], [1.3, 0.2, 0.1]),
        ([0.4, 0.03, 0.01], [0.1, -0.25, 0.05]),
    ])
}

/// Neither: the general case, solved through the quartic.
fn general() -> RobotKinematics {
    with_wrist([
        ([0.0, 0.0, 0.3], [0.0, 0.0, 0.0]),
        ([0.05, 0.02, 0.1], [1.3, 0.2, 0.1]),
        ([0.4, 0.03, 0.01], [0.1, -0.25, 0.05]),
    ])
}

fn irb120() -> RobotKinematics {
    testing::load("tests/fixtures/irb120.urdf")
}

fn solver_of(chain: &Chain) -> SphericalWrist {
    match Solver::detect(chain, &DetectTolerances::default()) {
        Solver::SphericalWrist(s) => *s,
        other => panic!("not a spherical wrist: {other:?}"),
    }
}

struct Rng(u64);

impl Rng {
    fn uniform(&mut self) -> f64 {
        self.0 ^= self.0 << 13;
        self.0 ^= self.0 >> 7;
        self.0 ^= self.0 << 17;
        (self.0 >> 11) as f64 / (1u64 << 53) as f64
    }

    fn q(&mut self, chain: &Chain) -> [f64; 6] {
        let mut q = [0.0; 6];
        for (value, limits) in q.iter_mut().zip(&chain.limits) {
            let (lo, hi) = limits.unwrap_or((-std::f64::consts::PI, std::f64::consts::PI));
            *value = lo + (hi - lo) * self.uniform();
        }
        q
    }
}

fn q_distance(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| wrap(x - y).abs()).fold(0.0, f64::max)
}

/// Distance from `q` to the nearest solution (max over joints, modulo 2π).
fn nearest(answer: &IkAnswer, q: &[f64]) -> f64 {
    answer
        .solutions
        .iter()
        .map(|s| q_distance(&s.q, q))
        .fold(f64::MAX, f64::min)
}

fn residual(chain: &Chain, q: &[f64], target: &IsometryMatrix3<f64>) -> f64 {
    let pose = chain.tip_pose(q);
    (pose.translation.vector - target.translation.vector)
        .norm()
        .max(rotation_distance(&pose.rotation, &target.rotation))
}

fn solve(chain: &Chain, target: &IsometryMatrix3<f64>, seed: Option<&[f64]>) -> IkAnswer {
    crate::kinematics::ik::solve(
        chain,
        &Solver::detect(chain, &DetectTolerances::default()),
        target,
        seed,
        LimitsMode::Flag,
        &IkOptions::default(),
    )
    .unwrap()
}

fn cases() -> Vec<(&'static str, RobotKinematics, &'static str, &'static str)> {
    vec![
        ("irb120", irb120(), "base_link", "link_6"),
        (
            "irb120_reframed",
            testing::load("tests/fixtures/irb120_reframed.urdf"),
            "world",
            "tool0",
        ),
        (
            "puma560",
            testing::load("tests/fixtures/puma560.urdf"),
            "base_link",
            "tool0",
        ),
        (
            "kuka_kr6r900sixx",
            testing::load("tests/fixtures/kuka_kr6r900sixx.urdf"),
            "base_link",
            "tool0",
        ),
        ("two_parallel", two_parallel(), "world", "tool0"),
        ("two_intersecting", two_intersecting(), "world", "tool0"),
        ("general", general(), "world", "tool0"),
    ]
}

#[test]
fn each_layout_is_detected_as_its_family() {
    let want = [
        FAMILY_TWO_PARALLEL,
        FAMILY_TWO_PARALLEL,
        FAMILY_TWO_PARALLEL,
        FAMILY_TWO_PARALLEL,
        FAMILY_TWO_PARALLEL,
        FAMILY_TWO_INTERSECTING,
        FAMILY_GENERAL,
    ];
    let cases = cases();
    assert_eq!(cases.len(), want.len());
    for ((name, kin, base, tip), family) in cases.into_iter().zip(want) {
        let chain = kin.chain(Some(base), Some(tip)).unwrap();
        assert_eq!(chain.ik().family(), Some(family), "{name}");
        assert_eq!(chain.ik().method(), Some("analytic"), "{name}");
    }
}

#[test]
fn round_trips_find_the_original_q_with_tiny_residuals() {
    for (name, kin, base, tip) in cases() {
        let chain = kin.chain(Some(base), Some(tip)).unwrap();
        let mut rng = Rng(0x9E37_79B9_7F4A_7C15);
        let mut worst = 0.0f64;
        for _ in 0..500 {
            let q = rng.q(&chain);
            let target = chain.tip_pose(&q);
            let answer = solve(&chain, &target, None);
            for s in &answer.solutions {
                let r = residual(&chain, &s.q, &target);
                worst = worst.max(r);
                assert!(r <= 1e-10, "{name}: q {q:?} -> {:?} misses by {r:e}", s.q);
            }
            let nearest = nearest(&answer, &q);
            assert!(
                nearest < 1e-7,
                "{name}: q {q:?} not recovered (nearest {nearest:e}): {answer:?}"
            );
            // Labels are distinct where the layout has the 2 × 2 × 2 structure.
            if name != "general" {
                let mut labels: Vec<_> = answer.solutions.iter().map(|s| s.branch.unwrap()).collect();
                labels.dedup();
                assert_eq!(labels.len(), answer.solutions.len(), "{name}: {answer:?}");
            }
        }
        eprintln!("{name}: worst residual {worst:e}");
    }
}

#[test]
fn the_count_matches_a_many_seed_numeric_search() {
    let options = NumericOptions {
        attempts: 400,
        max_solutions: 16,
        time_budget: Duration::from_secs(60),
        ..NumericOptions::default()
    };
    for (name, kin, base, tip) in cases() {
        let chain = kin.chain(Some(base), Some(tip)).unwrap();
        // Without limits, so both solvers search the same space.
        let mut free = (*chain).clone();
        free.limits.iter_mut().for_each(|l| *l = None);
        let mut rng = Rng(0x2545_F491_4F6C_DD1D);
        for _ in 0..6 {
            let q = rng.q(&chain);
            let target = free.tip_pose(&q);
            let closed = solve(&free, &target, None);
            let search = numeric::solve(&free, &target, None, &options);
            let found = &search.answer.solutions;
            for s in found {
                let nearest = closed
                    .solutions
                    .iter()
                    .map(|c| q_distance(&c.q, &s.q))
                    .fold(f64::MAX, f64::min);
                assert!(
                    nearest < 1e-6,
                    "{name}: numeric {:?} is not in the closed-form set {closed:?}",
                    s.q
                );
            }
            assert_eq!(
                found.len(),
                closed.solutions.len(),
                "{name}: the numeric search found {} distinct solutions, the closed form {}",
                found.len(),
                closed.solutions.len()
            );
        }
    }
}

#[test]
fn exactly_singular_wrists_are_exact_and_follow_the_seed() {
    for (name, kin, base, tip) in cases() {
        let chain = kin.chain(Some(base), Some(tip)).unwrap();
        let solver = solver_of(&chain);
        let (axes, _) = crate::kinematics::ik::zero_axes(&chain).unwrap();
        let mut rng = Rng(0xD1B5_4A32_D192_ED03);
        let mut singular_q5s = 0;
        for flip in [0.0, std::f64::consts::PI] {
            let q5 = wrap(solver.wrist_singular_q5() + flip);
            // Axes 4 and 6 (after q5, before q4: in the frame of joint 4) in line or not.
            let turned6 = crate::kinematics::geometry::rodrigues(&axes[4].0, q5) * axes[5].0;
            if axes[3].0.cross(&turned6).norm() > 1e-12 {
                continue;
            }
            singular_q5s += 1;
            for _ in 0..20 {
                let mut q = rng.q(&chain);
                q[4] = q5;
                let target = chain.tip_pose(&q);
                let answer = solve(&chain, &target, Some(&q));
                assert!(!answer.solutions.is_empty(), "{name}: no solution at q5 = {}", q[4]);
                for s in &answer.solutions {
                    let r = residual(&chain, &s.q, &target);
                    assert!(r <= 1e-12, "{name}: solution misses by {r:e}");
                    // The arm of q puts axes 4 and 6 in line; other arms need not.
                    if q_distance(&s.q[..3], &q[..3]) < 1e-9 {
                        assert_eq!(s.singular, Some("wrist"), "{name}: {s:?}");
                    }
                }
                let nearest = nearest(&answer, &q);
                assert!(
                    nearest < 1e-9,
                    "{name}: seeded with q, the split of q4/q6 is off by {nearest:e}"
                );
                // (In the general layout two arms may share labels, so the merged branch can be
                // filled by another arm.)
                if name != "general" {
                    let coincide = answer.missing.iter().filter(|m| m.reason.contains("wrist singularity"));
                    assert!(coincide.count() > 0, "{name}: the merged wrist branches are not listed");
                }
            }
        }
        assert!(singular_q5s > 0, "{name}: no singular q5 tested");
    }
}

#[test]
fn limits_count_extra_turns() {
    // IRB 120's joint 6 spans ±400°: a solution's q6 moved by 2π is within its limits.
    let kin = irb120();
    let chain = kin.chain(Some("base_link"), Some("link_6")).unwrap();
    let q = [0.3, 0.2, -0.4, 0.5, 0.7, 6.5];
    let target = chain.tip_pose(&q);
    let answer = solve(&chain, &target, Some(&q));
    let nearest = answer
        .solutions
        .iter()
        .map(|s| s.q.iter().zip(&q).map(|(a, b)| (a - b).abs()).fold(0.0, f64::max))
        .fold(f64::MAX, f64::min);
    assert!(nearest < 1e-9, "q6 = 6.5 not recovered as such: {answer:?}");
    let enforced = crate::kinematics::ik::solve(
        &chain,
        chain.ik(),
        &target,
        None,
        LimitsMode::Enforce,
        &IkOptions::default(),
    )
    .unwrap();
    for s in &enforced.solutions {
        for (value, limits) in s.q.iter().zip(&chain.limits) {
            let (lo, hi) = limits.unwrap();
            assert!(lo <= *value && *value <= hi, "{:?} outside the limits", s.q);
        }
    }
}

#[test]
fn out_of_reach_says_why() {
    let kin = irb120();
    let chain = kin.chain(Some("base_link"), Some("link_6")).unwrap();
    let target = IsometryMatrix3::translation(2.0, 0.0, 0.5);
    let answer = solve(&chain, &target, None);
    assert!(answer.solutions.is_empty());
    let reason = answer.reason.unwrap();
    assert!(
        reason.contains("out of reach") && reason.contains("m from the shoulder"),
        "{reason}"
    );
    assert_eq!(answer.missing.len(), 8);
}

#[test]
fn irb120_home_is_elbow_up_shoulder_front() {
    let kin = irb120();
    let chain = kin.chain(Some("base_link"), Some("link_6")).unwrap();
    let q = [0.1, 0.2, 0.3, 0.4, 0.5, 0.6];
    let answer = solve(&chain, &chain.tip_pose(&q), None);
    assert_eq!(answer.solutions.len(), 8);
    let own = answer.solutions.iter().find(|s| q_distance(&s.q, &q) < 1e-9).unwrap();
    assert_eq!(
        own.branch.unwrap(),
        &[("shoulder", "front"), ("elbow", "up"), ("wrist", "no_flip")]
    );
    assert_eq!(
        answer.solutions[0].branch, own.branch,
        "canonical order starts with front/up/no_flip"
    );
}

#[test]
fn nearly_singular_wrists_keep_their_exact_solutions() {
    // Within 1e-9 of the wrist singularity the solution is flagged, yet read from the
    // geometry: residuals stay at rounding level on both closed forms.
    let ur5 = testing::load("tests/fixtures/ur5_robot.urdf");
    let arms = [(irb120(), "base_link", "link_6"), (ur5, "base_link", "tool0")];
    for (kin, base, tip) in &arms {
        let chain = kin.chain(Some(base), Some(tip)).unwrap();
        let q5_singular = match chain.ik() {
            Solver::SphericalWrist(s) => s.wrist_singular_q5(),
            Solver::ThreeParallel(s) => s.wrist_singular_q5(),
            Solver::None { reason } => panic!("{reason}"),
        };
        for offset in [5e-10, -5e-10, 1e-7, -1e-7] {
            let q = [0.3, 0.2, -0.3, 0.5, q5_singular + offset, 0.4];
            let target = chain.tip_pose(&q);
            let answer = solve(&chain, &target, None);
            assert!(!answer.solutions.is_empty());
            for s in &answer.solutions {
                let r = residual(&chain, &s.q, &target);
                assert!(r <= 1e-12, "{tip}: q5 offset {offset:e}: {:?} misses by {r:e}", s.q);
            }
            let own = answer
                .solutions
                .iter()
                .min_by(|a, b| q_distance(&a.q, &q).total_cmp(&q_distance(&b.q, &q)))
                .unwrap();
            assert_eq!(
                own.singular == Some("wrist"),
                offset.abs() < 1e-9,
                "{tip}: offset {offset:e}: {own:?}"
            );
        }
    }
}

/// Where axis 5 is normal to axis 4 and axis 6 lies along it, the other wrist solution is
/// taken as `(q4 + π, −q5, q6 + π)`, and where axis 3 lies along axis 2, R_2·R_3 is one
/// rotation; the solutions must be those the geometry gives without either, to rounding,
/// with the same branch and singularity, at random and at near-singular wrists (where q4
/// and q6 alone are ill-conditioned: rounding grows as 1/sin q5, and only the residual is
/// exact).
#[test]
fn the_wrist_shortcuts_give_the_solutions_read_from_the_geometry() {
    let tol = IkOptions::default().tolerances;
    let mut qualifying = Vec::new();
    for (name, kin, base, tip) in cases() {
        let chain = kin.chain(Some(base), Some(tip)).unwrap();
        let solver = solver_of(&chain);
        let shortcuts = (solver.wrist_half_turn, solver.axis_3_along_2.is_some());
        if shortcuts == (false, false) {
            continue;
        }
        qualifying.push((name, shortcuts));
        let direct = SphericalWrist {
            wrist_half_turn: false,
            axis_3_along_2: None,
            ..solver.clone()
        };
        let mut rng = Rng(0x2545_F491_4F6C_DD1D);
        let mut worst = 0.0f64;
        for i in 0..500 {
            let mut q = rng.q(&chain);
            if i % 5 == 0 {
                q[4] = solver.wrist_singular_q5() + 1e-7 * (rng.uniform() - 0.5);
            }
            let target = chain.tip_pose(&q);
            let (ours, theirs) = (solver.solve(&target, None, &tol), direct.solve(&target, None, &tol));
            assert_eq!(ours.as_slice().len(), theirs.as_slice().len(), "{name}: {q:?}");
            for (a, b) in ours.as_slice().iter().zip(theirs.as_slice()) {
                assert_eq!((a.branch, a.singular), (b.branch, b.singular), "{name}: {q:?}");
                let d = q_distance(&a.q, &b.q);
                let conditioning = (a.q[4] - solver.wrist_singular_q5()).sin().abs();
                worst = worst.max(d * conditioning);
                assert!(
                    d < 1e-9f64.max(1e-14 / conditioning),
                    "{name}: {q:?}: {:?} vs {:?}",
                    a.q,
                    b.q
                );
                assert!(residual(&chain, &a.q, &target) <= 1e-10, "{name}: {q:?}: {:?}", a.q);
            }
        }
        eprintln!("{name}: largest difference × sin q5 {worst:e} rad");
    }
    eprintln!("{qualifying:?}");
    assert_eq!(
        qualifying,
        [
            ("irb120", (true, true)),
            ("irb120_reframed", (true, true)),
            ("puma560", (true, true)),
            ("kuka_kr6r900sixx", (true, true)),
            ("two_parallel", (false, true)),
        ]
    );
}
