//! Inverse kinematics per call: all eight solutions of the course cobot, UR5 and the IRB 120
//! (spherical wrist), and the numeric solver's first solution on Panda (`numeric/panda_first`: 1,000 targets from FK of
//! configurations drawn within the limits, cycled; the setup prints the success rate and the
//! median and p99 latency over them).
//!
//! Run with `cargo bench --bench ik`. `raw` is the closed-form solver alone (solutions on the
//! stack, no residual); `solve` adds limits, seeds and the wire-ready solution list; with
//! `residual` it also checks every solution by forward kinematics, as the service does.

use std::hint::black_box;

use criterion::{criterion_group, criterion_main, Criterion};
use urdfkin::kinematics::ik::numeric::{self, NumericOptions};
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
    // The spherical wrist (axes 2 ∥ 3, the OPW layout): IRB 120.
    let irb120 = load(
        &std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/tests/fixtures/irb120.urdf")).expect("fixture"),
    );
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

fn bench_numeric(c: &mut Criterion) {
    let panda =
        std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/tests/fixtures/panda.urdf")).expect("fixture");
    let kin = load(&panda);
    let chain = kin.chain(Some("panda_link0"), Some("panda_hand_tcp")).expect("chain");
    let mut state = 0x2545_F491_4F6C_DD1Du64;
    let mut uniform = || {
        state ^= state << 13;
        state ^= state >> 7;
        state ^= state << 17;
        (state >> 11) as f64 / (1u64 << 53) as f64
    };
    let targets: Vec<_> = (0..1000)
        .map(|_| {
            let q: Vec<f64> = chain
                .limits
                .iter()
                .map(|l| {
                    let (lo, hi) = l.unwrap_or((-3.0, 3.0));
                    lo + (hi - lo) * uniform()
                })
                .collect();
            chain.tip_pose(&q)
        })
        .collect();
    let options = NumericOptions {
        max_solutions: 1,
        ..NumericOptions::default()
    };
    let mut times = Vec::with_capacity(targets.len());
    let mut solved = 0;
    for t in &targets {
        let start = std::time::Instant::now();
        let answer = numeric::solve(&chain, t, None, &options);
        times.push(start.elapsed().as_secs_f64() * 1e6);
        solved += usize::from(!answer.answer.solutions.is_empty());
    }
    times.sort_by(f64::total_cmp);
    eprintln!(
        "numeric/panda_first: solved {solved} of {}; median {:.1} µs, p99 {:.1} µs",
        targets.len(),
        times[times.len() / 2],
        times[times.len() * 99 / 100]
    );
    let mut i = 0;
    c.bench_function("numeric/panda_first", |b| {
        b.iter(|| {
            i = (i + 1) % targets.len();
            numeric::solve(&chain, black_box(&targets[i]), None, &options)
        })
    });
}

criterion_group!(benches, bench_ik, bench_numeric);
criterion_main!(benches);
