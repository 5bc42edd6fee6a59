//! Forward kinematics per call: the course cobot's 6-joint chain, UR5 and Panda.
//!
//! Run with `cargo bench --bench fk`.

use std::hint::black_box;

use criterion::{criterion_group, criterion_main, Criterion};
use urdfkin::kinematics::RobotKinematics;
use urdfkin::model::{urdf, ScanLimits};

fn load(text: &str) -> RobotKinematics {
    RobotKinematics::new(urdf::parse(text.as_bytes(), &ScanLimits::default()).expect("valid URDF"))
}

fn fixture(name: &str) -> String {
    std::fs::read_to_string(format!("{}/tests/fixtures/{name}", env!("CARGO_MANIFEST_DIR"))).expect("fixture")
}

fn bench_fk(c: &mut Criterion) {
    let mut group = c.benchmark_group("fk");
    let cases = [
        (
            "cobot_6dof",
            urdfkin::store::COBOT_URDF.to_string(),
            None,
            vec![0.5, 1.0, -0.8, 0.2, -0.4, 0.6],
        ),
        (
            "ur5_6dof_base_link_tool0",
            fixture("ur5_robot.urdf"),
            Some(("base_link", "tool0")),
            vec![0.5, 1.0, -0.8, 0.2, -0.4, 0.6],
        ),
        (
            "panda_7dof_hand_tcp",
            fixture("panda.urdf"),
            Some(("panda_link0", "panda_hand_tcp")),
            vec![0.1, -0.2, 0.3, -1.5, 0.2, 1.8, 0.4],
        ),
    ];
    for (name, text, ends, q) in cases {
        let kin = load(&text);
        let chain = match ends {
            Some((base, tip)) => kin.chain(Some(base), Some(tip)).expect("chain"),
            None => kin.default_chain().expect("default chain").clone(),
        };
        chain.check_q(&q).expect("q fits");
        group.bench_function(name, |b| b.iter(|| chain.tip_pose(black_box(&q))));
    }
    group.finish();
}

fn bench_parse(c: &mut Criterion) {
    let text = fixture("ur5_robot.urdf");
    c.bench_function("parse/ur5_robot_urdf", |b| {
        b.iter(|| urdf::parse(black_box(text.as_bytes()), &ScanLimits::default()).expect("valid"))
    });
}

criterion_group!(benches, bench_fk, bench_parse);
criterion_main!(benches);
