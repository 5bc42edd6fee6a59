//! Batches answered in process: `POST /fk` with 10,000 configurations and `POST /ik` with
//! 10,000 targets (with and without details), from the request's bytes to the answer's
//! bytes through the whole router and every layer, without a socket (`scripts/load.sh`
//! times the same requests over loopback with curl). The server's batch pool answers each
//! on its threads, as it would a client's.
//!
//! `cargo bench --bench batch`

use std::net::SocketAddr;
use std::time::Duration;

use axum::body::{to_bytes, Body, Bytes};
use axum::extract::ConnectInfo;
use axum::http::{header, Request, StatusCode};
use criterion::{criterion_group, criterion_main, Criterion};
use tower::ServiceExt;
use urdfkin::app::{build_app, build_state, Config};
use urdfkin::kinematics::RobotKinematics;
use urdfkin::model::{urdf, ScanLimits};

/// 10,000 configurations in [−3, 3] rad to 6 decimals (a fixed xorshift sequence), and the
/// poses of the course cobot there as 4×4 matrices: every target is reachable, most by 8
/// branches.
fn bodies() -> (Bytes, Bytes, Bytes) {
    let kinematics = RobotKinematics::new(
        urdf::parse(urdfkin::store::COBOT_URDF.as_bytes(), &ScanLimits::default()).expect("the course cobot"),
    );
    let chain = kinematics.default_chain().expect("its chain");
    let mut state = 0x2545_f491_4f6c_dd1d_u64;
    let mut uniform = move || {
        state ^= state << 13;
        state ^= state >> 7;
        state ^= state << 17;
        ((state >> 11) as f64 / (1u64 << 53) as f64 * 6e6 - 3e6).round() / 1e6
    };
    let qs: Vec<Vec<f64>> = (0..10_000).map(|_| (0..6).map(|_| uniform()).collect()).collect();
    let targets: Vec<[[f64; 4]; 4]> = qs
        .iter()
        .map(|q| {
            let h = chain.tip_pose(q).to_homogeneous();
            std::array::from_fn(|r| std::array::from_fn(|c| h[(r, c)]))
        })
        .collect();
    let json = |v: serde_json::Value| Bytes::from(serde_json::to_vec(&v).unwrap());
    (
        json(serde_json::json!({ "qs": qs })),
        json(serde_json::json!({ "targets": targets })),
        json(serde_json::json!({ "targets": targets, "details": false })),
    )
}

fn bench_batches(c: &mut Criterion) {
    let dir = tempfile::tempdir().unwrap();
    let mut config = Config::with_data_dir(dir.path().join("data"));
    config.batches_per_minute = 0;
    let runtime = tokio::runtime::Builder::new_multi_thread()
        .worker_threads(2)
        .enable_all()
        .build()
        .unwrap();
    // The state's pools and caches belong to the runtime that serves them.
    let app = runtime.block_on(async { build_app(build_state(&config).expect("state"), &config) });
    let answer = |path: &'static str, body: Bytes| {
        let app = app.clone();
        async move {
            let mut request = Request::post(path)
                .header(header::CONTENT_TYPE, "application/json")
                .header(header::CONTENT_LENGTH, body.len())
                .body(Body::from(body))
                .unwrap();
            request
                .extensions_mut()
                .insert(ConnectInfo(SocketAddr::from(([127, 0, 0, 1], 40_000))));
            let response = app.oneshot(request).await.unwrap();
            assert_eq!(response.status(), StatusCode::OK);
            to_bytes(response.into_body(), usize::MAX).await.unwrap().len()
        }
    };
    let (fk, ik, ik_lean) = bodies();
    let mut group = c.benchmark_group("batch");
    group.sample_size(20).measurement_time(Duration::from_secs(8));
    for (name, path, body) in [
        ("fk_10000_configurations", "/fk", fk),
        ("ik_10000_targets", "/ik", ik),
        ("ik_10000_targets_without_details", "/ik", ik_lean),
    ] {
        let bytes = runtime.block_on(answer(path, body.clone()));
        println!("{name}: request {} KB, answer {} KB", body.len() / 1000, bytes / 1000);
        group.bench_function(name, |b| b.iter(|| runtime.block_on(answer(path, body.clone()))));
    }
    group.finish();
}

criterion_group!(benches, bench_batches);
criterion_main!(benches);
