//! Inverse kinematics per call: all eight solutions of the course cobot, UR5 and the IRB 120
//! (spherical wrist), and the numeric solver.
//!
//! Numeric: the first solution on Panda, xArm7, Kinova's 6-DOF arm and SO-100's 5-DOF arm
//! (`numeric/<arm>_first`: 10,000 targets from FK of configurations drawn within the limits,
//! no seed, cycled), and up to 8 solutions from 64 seeds on UR5 (`numeric/ur5_all8`: 1,000
//! targets) compared with the closed-form set. Before each, the setup prints the strict
//! success rate (a solution within 1e-6 m and 1e-6 rad of the target by FK, within the
//! limits) or the share of the closed-form set found, and the median, p99 and mean latency.
//!
//! Run with `cargo bench --bench ik` (`cargo bench --bench ik -- numeric` for the numeric
//! solver alone). `raw` is the closed-form solver alone (solutions on the stack, no residual);
//! `solve` adds limits, seeds and the wire-ready solution list; with `residual` it also checks
//! every solution by forward kinematics, as the service does.

use std::hint::black_box;
use std::time::Instant;

use criterion::{criterion_group, criterion_main, Criterion};
use nalgebra::IsometryMatrix3;
use urdfkin::kinematics::geometry::{rotation_distance, wrap};
use urdfkin::kinematics::ik::numeric::{self, NumericOptions};
use urdfkin::kinematics::ik::{IkOptions, LimitsMode, Solver};
use urdfkin::kinematics::{Chain, RobotKinematics};
use urdfkin::model::{urdf, ScanLimits};

fn load(text: &str) -> RobotKinematics {
    RobotKinematics::new(urdf::parse(text.as_bytes(), &ScanLimits::default()).expect("valid URDF"))
}

/// A file's text, by its path from the crate root.
fn fixture(path: &str) -> String {
    std::fs::read_to_string(format!("{}/{path}", env!("CARGO_MANIFEST_DIR"))).expect("fixture")
}

fn bench_ik(c: &mut Criterion) {
    let ur5 = fixture("tests/fixtures/ur5_robot.urdf");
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
    // The spherical wrist (axes 2 ∥ 3, the OPW layout): IRB 120.
    let irb120 = load(&fixture("tests/fixtures/irb120.urdf"));
    let chain = irb120.chain(Some("base_link"), Some("tool0")).expect("chain");
    let Solver::SphericalWrist(solver) = chain.ik() else {
        panic!("irb120: not a spherical wrist")
    };
    let options = IkOptions::default();
    let target = [[0.3, 0.2, -0.4, 0.5, 0.7, 0.6], [0.5, -0.3, 0.2, 1.0, -0.8, 0.3]]
        .iter()
        .map(|q| chain.tip_pose(q))
        .find(|t| solver.solve(t, None, &options.tolerances).as_slice().len() == 8)
        .expect("a pose with eight solutions");
    group.bench_function("irb120_base_link_tool0/raw_all8", |b| {
        b.iter(|| solver.solve(black_box(&target), None, &options.tolerances))
    });
    group.bench_function("irb120_base_link_tool0/solve_all8_with_residual", |b| {
        b.iter(|| {
            chain
                .solve_ik(black_box(&target), None, LimitsMode::Flag, &options)
                .expect("solvable")
        })
    });
    group.finish();
}

/// Uniform numbers in [0, 1) from a fixed xorshift seed: the same targets on every run.
struct Uniform(u64);

impl Uniform {
    fn next(&mut self) -> f64 {
        self.0 ^= self.0 << 13;
        self.0 ^= self.0 >> 7;
        self.0 ^= self.0 << 17;
        (self.0 >> 11) as f64 / (1u64 << 53) as f64
    }
}

/// A configuration drawn uniformly within the limits (±π for an unlimited joint).
fn random_q(chain: &Chain, uniform: &mut Uniform) -> Vec<f64> {
    chain
        .limits
        .iter()
        .map(|l| {
            let (lo, hi) = l.unwrap_or((-std::f64::consts::PI, std::f64::consts::PI));
            lo + (hi - lo) * uniform.next()
        })
        .collect()
}

/// Median, p99 and mean of latencies in µs.
fn latency(times: &mut [f64]) -> (f64, f64, f64) {
    times.sort_by(f64::total_cmp);
    let mean = times.iter().sum::<f64>() / times.len() as f64;
    (times[times.len() / 2], times[times.len() * 99 / 100], mean)
}

/// Strict success: reproduces the target within 1e-6 m and 1e-6 rad by our own FK, inside
/// the limits.
fn strict(chain: &Chain, target: &IsometryMatrix3<f64>, q: &[f64]) -> bool {
    let pose = chain.tip_pose(q);
    let position = (pose.translation.vector - target.translation.vector).norm();
    let rotation = rotation_distance(&pose.rotation, &target.rotation);
    position <= 1e-6 && rotation <= 1e-6 && chain.outside_limits(q).next().is_none()
}

/// A chain's base and tip links.
type Ends = (&'static str, &'static str);

/// Targets for the numeric benches: the FK of configurations drawn within the limits.
const NUMERIC_TARGETS: usize = 10_000;

/// The arms of the numeric measurement: (name, URDF path from the crate root, base and tip;
/// `None` for the default chain). SO-100's arm ends at `gripper` (5 DOF): its default tip is
/// `jaw`, past the jaw's joint.
const NUMERIC_ARMS: [(&str, &str, Option<Ends>); 4] = [
    (
        "panda",
        "tests/fixtures/panda.urdf",
        Some(("panda_link0", "panda_hand_tcp")),
    ),
    (
        "xarm7",
        "tests/fixtures/example-robot-data/robots/xarm_description/urdf/xarm7.urdf",
        None,
    ),
    (
        "kinova",
        "tests/fixtures/example-robot-data/robots/kinova_description/robots/kinova.urdf",
        None,
    ),
    (
        "so100",
        "tests/fixtures/example-robot-data/robots/so_arm_description/urdf/so100.urdf",
        Some(("base", "gripper")),
    ),
];

fn bench_numeric(c: &mut Criterion) {
    let options = NumericOptions {
        max_solutions: 1,
        ..NumericOptions::default()
    };
    let mut group = c.benchmark_group("numeric");
    for (name, path, ends) in NUMERIC_ARMS {
        let kin = load(&fixture(path));
        let chain = match ends {
            Some((base, tip)) => kin.chain(Some(base), Some(tip)).expect("chain"),
            None => kin.default_chain().expect("chain").clone(),
        };
        let links = &kin.robot().links;
        let mut uniform = Uniform(0x2545_F491_4F6C_DD1D);
        let targets: Vec<_> = (0..NUMERIC_TARGETS)
            .map(|_| chain.tip_pose(&random_q(&chain, &mut uniform)))
            .collect();
        let mut times = Vec::with_capacity(targets.len());
        let mut solved = 0;
        for t in &targets {
            let start = Instant::now();
            let answer = numeric::solve(&chain, t, None, &options);
            times.push(start.elapsed().as_secs_f64() * 1e6);
            solved += usize::from(answer.answer.solutions.first().is_some_and(|s| strict(&chain, t, &s.q)));
        }
        let (median, p99, mean) = latency(&mut times);
        eprintln!(
            "numeric/{name}_first ({} → {}, {} DOF): strict success {solved}/{} = {:.2}%; median {median:.1} µs, \
             p99 {p99:.1} µs, mean {mean:.1} µs",
            links[chain.base].name,
            links[chain.tip].name,
            chain.dof(),
            targets.len(),
            100.0 * solved as f64 / targets.len() as f64,
        );
        let mut i = 0;
        group.bench_function(format!("{name}_first"), |b| {
            b.iter(|| {
                i = (i + 1) % targets.len();
                numeric::solve(&chain, black_box(&targets[i]), None, &options)
            })
        });
    }
    group.finish();
}

/// Targets of the UR5 multi-solution measurement.
const UR5_TARGETS: usize = 1000;

/// Numeric multi-solution on UR5 (8 solutions at most, 64 seeds) against its closed form:
/// the mean fraction of the closed-form set found (modulo 2π, within 1e-6 per joint).
fn bench_numeric_multi(c: &mut Criterion) {
    let kin = load(&fixture("tests/fixtures/ur5_robot.urdf"));
    let chain = kin.chain(Some("base_link"), Some("tool0")).expect("chain");
    let options = NumericOptions {
        max_solutions: 8,
        attempts: 64,
        ..NumericOptions::default()
    };
    let same = |a: &[f64], b: &[f64]| a.iter().zip(b).all(|(x, y)| wrap(x - y).abs() <= 1e-6);
    let mut uniform = Uniform(0x9E37_79B9_7F4A_7C15);
    let targets: Vec<_> = (0..UR5_TARGETS)
        .map(|_| chain.tip_pose(&random_q(&chain, &mut uniform)))
        .collect();
    let mut times = Vec::with_capacity(targets.len());
    let (mut coverage, mut complete, mut extra) = (0.0, 0, 0);
    for t in &targets {
        let closed = chain
            .solve_ik(t, None, LimitsMode::Flag, &IkOptions::default())
            .expect("closed form");
        let start = Instant::now();
        let answer = numeric::solve(&chain, t, None, &options);
        times.push(start.elapsed().as_secs_f64() * 1e6);
        let numeric = &answer.answer.solutions;
        let found = closed
            .solutions
            .iter()
            .filter(|c| numeric.iter().any(|n| same(&c.q, &n.q)))
            .count();
        coverage += found as f64 / closed.solutions.len().max(1) as f64;
        complete += usize::from(found == closed.solutions.len());
        extra += numeric
            .iter()
            .filter(|n| !closed.solutions.iter().any(|c| same(&c.q, &n.q)))
            .count();
    }
    let (median, p99, mean) = latency(&mut times);
    eprintln!(
        "numeric/ur5_all8: closed-form set found {:.2}% on average, all of it for {complete}/{}; \
         {extra} numeric solutions outside it; median {median:.1} µs, p99 {p99:.1} µs, mean {mean:.1} µs",
        100.0 * coverage / targets.len() as f64,
        targets.len(),
    );
    let mut i = 0;
    c.bench_function("numeric/ur5_all8", |b| {
        b.iter(|| {
            i = (i + 1) % targets.len();
            numeric::solve(&chain, black_box(&targets[i]), None, &options)
        })
    });
}

criterion_group!(benches, bench_ik, bench_numeric, bench_numeric_multi);
criterion_main!(benches);
