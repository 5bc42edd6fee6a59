//! One request through the whole router, every layer on (access log formatted as JSON into a
//! sink, metrics, rate limits, request ids), in process: what a request costs the server's
//! code, without the kernel and the client that `scripts/load.sh` also measures.
//! `cargo bench --bench router` prints each endpoint's time and its ratio to `GET /healthz`.

use std::net::SocketAddr;
use std::time::{Duration, Instant};

use axum::body::Body;
use axum::extract::ConnectInfo;
use axum::http::{header, Request};
use axum::Router;
use criterion::{criterion_group, criterion_main, Criterion};
use tower::ServiceExt;
use urdfkin::app::{build_app, build_state, Config};

const FK: &str = r#"{"q":[0.5,1,-0.8,0.2,-0.4,0.6]}"#;
const IK: &str = r#"{"target":{"position":[1.0555,0.3742,0.7578],"rpy":[1.3053,-0.9546,1.0897]}}"#;

fn request(path: &str, body: Option<&'static str>) -> Request<Body> {
    let builder = Request::builder().uri(path);
    let mut request = match body {
        None => builder.body(Body::empty()).unwrap(),
        Some(json) => builder
            .method("POST")
            .header(header::CONTENT_TYPE, "application/json")
            .body(Body::from(json))
            .unwrap(),
    };
    // The client's address, as the server's listener gives it (the rate limits read it).
    request
        .extensions_mut()
        .insert(ConnectInfo(SocketAddr::from(([127, 0, 0, 1], 40_000))));
    request
}

/// One request answered and its body read; panics on anything but 200.
async fn answer(app: &Router, path: &str, body: Option<&'static str>) -> usize {
    let response = app.clone().oneshot(request(path, body)).await.unwrap();
    assert_eq!(response.status(), 200, "{path}");
    axum::body::to_bytes(response.into_body(), usize::MAX)
        .await
        .unwrap()
        .len()
}

fn router(c: &mut Criterion) {
    // The server's JSON log, into a sink.
    tracing::subscriber::set_global_default(urdfkin::app::json_log_subscriber(
        tracing_subscriber::EnvFilter::new("info"),
        std::io::sink,
    ))
    .unwrap();
    let dir = tempfile::tempdir().unwrap();
    let config = Config::with_data_dir(dir.path());
    let runtime = tokio::runtime::Builder::new_current_thread()
        .enable_all()
        .build()
        .unwrap();
    let app = runtime.block_on(async { build_app(build_state(&config).unwrap(), &config) });

    let cases = [
        ("GET /healthz", "/healthz", None),
        ("POST /fk", "/fk", Some(FK)),
        ("POST /ik", "/ik", Some(IK)),
    ];
    let mut group = c.benchmark_group("router");
    for (name, path, body) in cases {
        group.bench_function(name, |b| b.iter(|| runtime.block_on(answer(&app, path, body))));
    }
    group.finish();

    // The ratios of one interleaved run (criterion's figures above are separate runs).
    let mut totals = [Duration::ZERO; 3];
    for _ in 0..20 {
        for (total, (_, path, body)) in totals.iter_mut().zip(cases) {
            let start = Instant::now();
            for _ in 0..2_000 {
                runtime.block_on(answer(&app, path, body));
            }
            *total += start.elapsed();
        }
    }
    let per = |t: Duration| t.as_secs_f64() * 1e6 / 40_000.0;
    for ((name, _, _), total) in cases.iter().zip(totals) {
        println!(
            "{name:14} {:7.2} µs per request, {:.2}× of /healthz's time",
            per(total),
            per(total) / per(totals[0])
        );
    }
}

criterion_group!(benches, router);
criterion_main!(benches);
