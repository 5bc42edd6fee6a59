//! The load test: for a minute, many clients mix single FK and IK, batches, uploads and
//! deletes, bad requests and slowloris connections against the real binary. Every answer
//! must be one its request may get (a bad request its 4xx, a batch 200 or 503 `busy`), the
//! server must survive, slowloris connections must be closed, and its resident memory at the
//! end must be within 10% of what it was after the warm-up. p99 per route is printed.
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
        "RSS after warm-up {} KiB, at the end {} KiB; slowloris connections closed by the server: {}",
        outcome.rss_after_warm_up_kib, outcome.rss_at_end_kib, outcome.slowloris_closed
    );
    assert!(outcome.alive, "the server died under load");
    assert_eq!(outcome.unexpected, 0, "unexpected answers:\n{}", outcome.report);
    assert!(outcome.slowloris_closed > 0, "no slowloris connection was closed");
    if outcome.rss_after_warm_up_kib > 0 {
        let growth = outcome.rss_at_end_kib as f64 / outcome.rss_after_warm_up_kib as f64 - 1.0;
        assert!(
            growth <= 0.10,
            "resident memory grew {:.1}% after the warm-up ({} → {} KiB)",
            growth * 100.0,
            outcome.rss_after_warm_up_kib,
            outcome.rss_at_end_kib
        );
    }
}
