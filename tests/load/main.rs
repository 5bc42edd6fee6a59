//! The load test: for a minute, many clients mix single FK and IK, batches, uploads and
//! deletes, bad requests and slowloris connections against the real binary. Every answer
//! must be one its request may get (a bad request its 4xx, a batch 200 or 503 `busy`), the
//! server must survive, slowloris connections must be closed, and its memory must not grow:
//! the heap in use by under 512 KiB from the warm-up's end to the run's, the resident size by
//! under half. p99 per route is printed.
//!
//! Ignored by a plain `cargo test` (it takes 80 s); CI runs it with `--include-ignored`.
//! `cargo bench --bench load` runs the same generator on a release build.

mod generator;

use std::time::Duration;

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
#[ignore = "a minute of load; CI runs it with --include-ignored"]
async fn a_minute_of_mixed_load_gets_only_expected_answers_and_memory_stays_flat() {
    let seconds = std::env::var("URDFKIN_LOAD_SECONDS")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(60);
    let outcome = generator::run(
        env!("CARGO_BIN_EXE_urdfkin"),
        generator::Scenario::Mixed,
        // Long enough for the allocator to reach the size this load needs.
        Duration::from_secs(40),
        Duration::from_secs(seconds),
    )
    .await;
    println!("{}", outcome.report);
    println!(
        "RSS after warm-up {} KiB, at the end {} KiB; heap in use after warm-up {:?} bytes, at the end {:?} bytes, over {} requests; slowloris connections closed by the server: {}",
        outcome.rss_after_warm_up_kib,
        outcome.rss_at_end_kib,
        outcome.heap_after_warm_up_bytes,
        outcome.heap_at_end_bytes,
        outcome.requests,
        outcome.slowloris_closed
    );
    assert!(outcome.alive, "the server died under load");
    assert_eq!(outcome.unexpected, 0, "unexpected answers:\n{}", outcome.report);
    assert!(outcome.slowloris_closed > 0, "no slowloris connection was closed");
    // A leak shows in the heap in use: what live allocations hold, which the server reports
    // where glibc is its allocator. Over this minute it grew 130–160 KiB (about 1.5 bytes a
    // request, from buffers that reach a new peak); the 15 bytes a request that histogram
    // samples once piled up would be 1.4 MB.
    let heaps = (outcome.heap_after_warm_up_bytes, outcome.heap_at_end_bytes);
    if cfg!(all(target_os = "linux", target_env = "gnu")) {
        assert!(
            matches!(heaps, (Some(_), Some(_))),
            "no heap in use at /metrics: {heaps:?}"
        );
    }
    if let (Some(before), Some(after)) = heaps {
        let growth = after as i64 - before as i64;
        assert!(
            growth < 512 << 10,
            "the heap in use grew {growth} bytes after the warm-up ({before} → {after}), {:.1} bytes a request",
            growth as f64 / outcome.requests.max(1) as f64
        );
    }
    // The resident size also counts what the allocator keeps for reuse, which moves with how
    // the arenas happened to fill: from −16% to +18% with the heap level. A bound on it
    // catches memory outside the heap (thread stacks, mappings) running away.
    if outcome.rss_after_warm_up_kib > 0 {
        let growth = outcome.rss_at_end_kib as f64 / outcome.rss_after_warm_up_kib as f64 - 1.0;
        assert!(
            growth <= 0.5,
            "resident memory grew {:.1}% after the warm-up ({} → {} KiB)",
            growth * 100.0,
            outcome.rss_after_warm_up_kib,
            outcome.rss_at_end_kib
        );
    }
}
