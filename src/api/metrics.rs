//! Prometheus metrics at `/metrics`: requests, latency and errors per route, robots stored,
//! the pool's saturation, rejected requests by reason, and the process's memory.
//!
//! One recorder per process (the `metrics` crate's is global); servers in one process (the
//! tests') share it.

use std::sync::OnceLock;
use std::time::Duration;

use axum::extract::State;
use axum::http::{header, Method};
use axum::response::{IntoResponse, Response};
use metrics_exporter_prometheus::{Matcher, PrometheusBuilder, PrometheusHandle};

use super::AppState;

/// Latency buckets (seconds): 100 µs to 30 s.
const BUCKETS: [f64; 14] = [
    0.0001, 0.00025, 0.0005, 0.001, 0.0025, 0.005, 0.01, 0.025, 0.05, 0.1, 0.25, 1.0, 5.0, 30.0,
];

/// The process's recorder, installed on first use.
pub fn handle() -> &'static PrometheusHandle {
    static HANDLE: OnceLock<PrometheusHandle> = OnceLock::new();
    HANDLE.get_or_init(|| {
        let builder = PrometheusBuilder::new()
            .set_buckets_for_metric(Matcher::Full("urdfkin_request_duration_seconds".into()), &BUCKETS)
            .unwrap_or_else(|_| PrometheusBuilder::new());
        let recorder = builder.build_recorder();
        let handle = recorder.handle();
        // Another recorder already installed (an embedding program's) keeps its place.
        let _ = metrics::set_global_recorder(recorder);
        describe();
        // Histogram samples are kept raw until folded into their buckets, which a scrape
        // does; without scrapes they would pile up (about 15 bytes a request). Fold them
        // every few seconds whoever scrapes.
        let upkeep = handle.clone();
        let _ = std::thread::Builder::new()
            .name("urdfkin-metrics-upkeep".into())
            .spawn(move || loop {
                std::thread::sleep(std::time::Duration::from_secs(5));
                upkeep.run_upkeep();
            });
        handle
    })
}

/// Each metric's `# HELP` line.
fn describe() {
    use metrics::{describe_counter, describe_gauge, describe_histogram, Unit};
    describe_counter!(
        "urdfkin_requests_total",
        "Requests answered, by route template, method and status class."
    );
    describe_histogram!(
        "urdfkin_request_duration_seconds",
        Unit::Seconds,
        "Time from a request's head to its answer's head, by route template."
    );
    describe_counter!(
        "urdfkin_rejected_total",
        "Requests refused by a limit or a check, by reason."
    );
    describe_gauge!(
        "urdfkin_unread_answer_bytes",
        Unit::Bytes,
        "Bytes of answers of 64 KiB or more held for clients that have not read them yet."
    );
    describe_gauge!(
        "urdfkin_robots_stored",
        "Robots in the store, the built-in ones included."
    );
    describe_gauge!(
        "urdfkin_robots_parsed",
        "Uploaded robots held parsed in this process's memory."
    );
    describe_gauge!(
        "urdfkin_robots_parsed_bytes",
        Unit::Bytes,
        "Memory held by the uploaded robots held parsed in this process."
    );
    describe_gauge!("urdfkin_pool_threads", "Threads of a worker pool.");
    describe_gauge!("urdfkin_pool_permits_free", "Tasks a worker pool could start now.");
    describe_gauge!("urdfkin_pool_queued", "Tasks waiting for a worker pool.");
    describe_gauge!(
        "process_resident_memory_bytes",
        Unit::Bytes,
        "The process's resident set size."
    );
    describe_gauge!(
        "urdfkin_heap_in_use_bytes",
        Unit::Bytes,
        "Bytes the allocator has handed out and not had back (glibc only); a leak shows here."
    );
}

/// The route a path belongs to, as a bounded label (never the raw path: ids would make a
/// series per robot).
fn route(path: &str) -> &'static str {
    match path {
        "/robots" => "/robots",
        "/fk" => "/fk",
        "/ik" => "/ik",
        "/jacobian" => "/jacobian",
        "/id" => "/id",
        "/gravity" => "/gravity",
        "/mass-matrix" => "/mass-matrix",
        "/nle" => "/nle",
        "/fd" => "/fd",
        "/grade" => "/grade",
        "/exercises" => "/exercises",
        "/healthz" => "/healthz",
        "/readyz" => "/readyz",
        "/metrics" => "/metrics",
        "/openapi.json" => "/openapi.json",
        p if p.starts_with("/robots/") && p.ends_with("/urdf") => "/robots/{id}/urdf",
        p if p.starts_with("/robots/") => "/robots/{id}",
        p if p.starts_with("/docs") => "/docs",
        _ => "other",
    }
}

/// Counts a rejection (a limit or a refusal) by its reason.
pub fn rejected(reason: &'static str) {
    metrics::counter!("urdfkin_rejected_total", "reason" => reason).increment(1);
}

/// Counts a request by route, method and status class (an abandoned one's, 499, is 4xx),
/// and records its latency (called by [`super::observe`]).
pub fn record(path: &str, method: &Method, status: u16, latency: Duration) {
    let route = route(path);
    // A bounded label without an allocation per request.
    let method = match *method {
        Method::GET => "GET",
        Method::POST => "POST",
        Method::DELETE => "DELETE",
        Method::HEAD => "HEAD",
        _ => "other",
    };
    let class = match status {
        200..=299 => "2xx",
        300..=399 => "3xx",
        400..=499 => "4xx",
        _ => "5xx",
    };
    metrics::counter!("urdfkin_requests_total", "route" => route, "method" => method, "status" => class).increment(1);
    metrics::histogram!("urdfkin_request_duration_seconds", "route" => route).record(latency.as_secs_f64());
}

/// Prometheus text: the counters above, and the gauges read now.
#[utoipa::path(get, path = "/metrics", operation_id = "get_metrics", tag = "service",
    responses((status = 200, description = "Prometheus text exposition", body = String, content_type = "text/plain")))]
pub async fn get_metrics(State(state): State<AppState>) -> Response {
    metrics::gauge!("urdfkin_robots_stored").set(state.store.len() as f64);
    let (cached_bytes, cached) = state.store.cached_bytes();
    metrics::gauge!("urdfkin_robots_parsed").set(cached as f64);
    metrics::gauge!("urdfkin_robots_parsed_bytes").set(cached_bytes as f64);
    for kind in crate::api::pools::PoolKind::ALL {
        let pool = state.pools.get(kind);
        metrics::gauge!("urdfkin_pool_threads", "pool" => kind.name()).set(pool.threads() as f64);
        metrics::gauge!("urdfkin_pool_permits_free", "pool" => kind.name()).set(pool.free() as f64);
        metrics::gauge!("urdfkin_pool_queued", "pool" => kind.name()).set(pool.queued() as f64);
    }
    if let Some(bytes) = resident_bytes() {
        metrics::gauge!("process_resident_memory_bytes").set(bytes as f64);
    }
    if let Some(bytes) = heap_in_use_bytes() {
        metrics::gauge!("urdfkin_heap_in_use_bytes").set(bytes as f64);
    }
    (
        [(header::CONTENT_TYPE, "text/plain; version=0.0.4; charset=utf-8")],
        handle().render(),
    )
        .into_response()
}

/// The process's resident set size (`VmRSS` in Linux's `/proc/self/status`), or `None`
/// elsewhere.
fn resident_bytes() -> Option<u64> {
    let status = std::fs::read_to_string("/proc/self/status").ok()?;
    let kib: u64 = status
        .lines()
        .find_map(|l| l.strip_prefix("VmRSS:"))?
        .split_whitespace()
        .next()?
        .parse()
        .ok()?;
    Some(kib * 1024)
}

/// The bytes the allocator has handed out and not yet had back (from glibc's `malloc_info`:
/// what the arenas took from the system less what is free in them, plus mmapped blocks), or
/// `None` with another allocator.
///
/// Unlike the resident size, this does not count memory the allocator keeps for reuse, so it
/// is what shows a leak: it stays level when a load repeats, where the resident size can move
/// by a tenth as arenas grow and give memory back.
fn heap_in_use_bytes() -> Option<u64> {
    #[cfg(all(target_os = "linux", target_env = "gnu"))]
    {
        use malloc_info::info::{SystemType, TotalType};
        // It locks each arena while it walks its free lists, and writes XML: per scrape,
        // never per request.
        let info = malloc_info::malloc_info().ok()?;
        let system: usize = info
            .system
            .iter()
            .filter(|s| s.r#type == SystemType::Current)
            .map(|s| s.size)
            .sum();
        let total = |kind: TotalType| -> usize { info.total.iter().filter(|t| t.r#type == kind).map(|t| t.size).sum() };
        // `rest` includes each arena's top chunk, so this is what live allocations hold.
        let in_use = system.checked_sub(total(TotalType::Fast) + total(TotalType::Rest))?;
        Some((in_use + total(TotalType::Mmap)) as u64)
    }
    #[cfg(not(all(target_os = "linux", target_env = "gnu")))]
    {
        None
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    #[cfg(all(target_os = "linux", target_env = "gnu"))]
    fn heap_in_use_follows_what_is_held() {
        const HELD: usize = 64 << 20;
        // Other tests allocate and free on their threads meanwhile: a margin of a quarter,
        // and three tries, of which one must see the block come and go.
        let margin = (HELD / 4) as u64;
        let mut seen = Vec::new();
        for _ in 0..3 {
            let before = heap_in_use_bytes().expect("glibc's statistics");
            let block = vec![1u8; HELD];
            let with = heap_in_use_bytes().expect("glibc's statistics");
            drop(std::hint::black_box(block));
            let after = heap_in_use_bytes().expect("glibc's statistics");
            if with > before + HELD as u64 - margin && with > after + HELD as u64 - margin {
                return;
            }
            seen.push((before, with, after));
        }
        panic!("holding {HELD} bytes, the heap in use went (before, with, after): {seen:?}");
    }

    #[test]
    fn resident_size_is_read_in_bytes() {
        if cfg!(target_os = "linux") {
            let bytes = resident_bytes().expect("/proc/self/status");
            // More than a megabyte, less than a terabyte: KiB taken for bytes would fail one.
            assert!((1 << 20..1 << 40).contains(&bytes), "{bytes}");
        }
    }
}
