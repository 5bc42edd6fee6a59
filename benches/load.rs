//! The load bench: the load test's generator on a release build, for the figures in the
//! README. `cargo bench --bench load -- [batches|mixed] [SECONDS]`: `batches` (the default)
//! has 8 clients send 10,000-target IK batches while probes time `/healthz` and single FK and
//! IK; `mixed` is the load test's minute.

#[path = "../tests/load/generator.rs"]
mod generator;

use std::time::Duration;

fn main() {
    // `cargo bench` passes `--bench`; the scenario and duration are the other arguments.
    let args: Vec<String> = std::env::args().skip(1).filter(|a| !a.starts_with("--")).collect();
    let scenario = match args.first().map(String::as_str) {
        None | Some("batches") => generator::Scenario::Batches,
        Some("mixed") => generator::Scenario::Mixed,
        Some(other) => {
            eprintln!("unknown scenario {other:?}: batches or mixed");
            std::process::exit(2);
        }
    };
    let seconds = args.get(1).and_then(|s| s.parse().ok()).unwrap_or(30);
    let runtime = tokio::runtime::Builder::new_multi_thread()
        .enable_all()
        .build()
        .unwrap();
    let outcome = runtime.block_on(generator::run(
        env!("CARGO_BIN_EXE_urdfkin"),
        scenario,
        Duration::from_secs(5),
        Duration::from_secs(seconds),
    ));
    println!("scenario {scenario:?}, {seconds} s after a 5 s warm-up");
    println!("{}", outcome.report);
    println!(
        "RSS after warm-up {} KiB, at the end {} KiB; heap in use {:?} → {:?} bytes; slowloris connections closed: {}; unexpected answers: {}",
        outcome.rss_after_warm_up_kib,
        outcome.rss_at_end_kib,
        outcome.heap_after_warm_up_bytes,
        outcome.heap_at_end_bytes,
        outcome.slowloris_closed,
        outcome.unexpected
    );
    if outcome.unexpected > 0 || !outcome.alive {
        std::process::exit(1);
    }
}
