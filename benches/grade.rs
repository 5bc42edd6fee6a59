//! Grading a batch of 10,000 IK submissions on the course cobot (each the closed form's
//! solutions for a random pose, rounded to 5 decimals as students write them): parsing the
//! request, and grading it with the code `POST /grade` runs, on one thread and on every core.
//! Two batches: 10,000 distinct targets (the worst case: every reference solved), and 100
//! students answering the same 100 exercises.
//!
//! Run with `cargo bench --bench grade`.

use std::hint::black_box;

use criterion::{criterion_group, criterion_main, Criterion};
use urdfkin::api::dto::grade::GradeRequest;
use urdfkin::api::extract::parse_json;
use urdfkin::api::routes::grade::grade_request;
use urdfkin::kinematics::ik::LimitsMode;
use urdfkin::kinematics::RobotKinematics;
use urdfkin::model::{urdf, ScanLimits};

const SUBMISSIONS: usize = 10_000;

fn rounded(v: f64) -> f64 {
    (v * 1e5).round() / 1e5
}

/// The request body, as a grader would send it, with `targets` distinct targets.
fn body(kin: &RobotKinematics, targets: usize) -> String {
    let chain = kin.default_chain().expect("chain");
    let mut state = 0x2545_F491_4F6C_DD1Du64;
    let mut unit = move || {
        state ^= state << 13;
        state ^= state >> 7;
        state ^= state << 17;
        (state >> 11) as f64 / (1u64 << 53) as f64
    };
    let configurations: Vec<Vec<f64>> = (0..targets)
        .map(|_| (0..6).map(|_| 6.0 * unit() - 3.0).collect())
        .collect();
    let submissions: Vec<serde_json::Value> = (0..SUBMISSIONS)
        .map(|i| {
            let q = &configurations[i % targets];
            let pose = chain.tip_pose(q);
            let solutions = chain
                .solve_ik(&pose, None, LimitsMode::Flag, &Default::default())
                .expect("solved")
                .solutions;
            let h = pose.to_homogeneous();
            let target: Vec<Vec<f64>> = (0..4).map(|r| (0..4).map(|c| rounded(h[(r, c)])).collect()).collect();
            let rows: Vec<Vec<f64>> = solutions
                .iter()
                .map(|s| s.q.iter().map(|&v| rounded(v)).collect())
                .collect();
            serde_json::json!({"id": format!("student-{i}"), "target": target, "submitted": rows})
        })
        .collect();
    serde_json::json!({"kind": "ik", "submissions": submissions}).to_string()
}

fn bench_grade(c: &mut Criterion) {
    let kin =
        RobotKinematics::new(urdf::parse(urdfkin::store::COBOT_URDF.as_bytes(), &ScanLimits::default()).expect("URDF"));
    let chain = kin.default_chain().expect("chain");
    let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
    let mut group = c.benchmark_group("grade");
    group.sample_size(10);
    for (batch, targets) in [("distinct_targets", SUBMISSIONS), ("100_shared_targets", 100)] {
        let text = body(&kin, targets);
        if targets == SUBMISSIONS {
            group.bench_function("parse/ik_10000", |b| {
                b.iter(|| black_box(parse_json::<GradeRequest>(text.as_bytes()).expect("parsed")))
            });
        }
        for workers in [1, cores] {
            group.bench_function(
                format!("parse_grade_serialize/ik_10000/{batch}/{workers}_threads"),
                |b| {
                    b.iter(|| {
                        let request = parse_json::<GradeRequest>(text.as_bytes()).expect("parsed");
                        let response = grade_request(kin.robot(), chain, "cobot", request, None, usize::MAX, workers)
                            .expect("graded");
                        black_box(urdfkin::api::grade_formats::json(response, workers))
                    })
                },
            );
        }
    }
    group.finish();
}

criterion_group!(benches, bench_grade);
criterion_main!(benches);
