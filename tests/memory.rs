//! Memory bounds of a shared server, measured on the process's resident set: a 1 MB "comb"
//! (a spine with one leaf per link) and a 1 MB binary tree cost at most about 20× their
//! bytes per stored robot, and requests for hundreds of distinct chains on one long robot
//! stay within the chain cache's budget.
//!
//! One test in its own binary, so that nothing else allocates while it measures.

#[path = "api/helpers.rs"]
#[allow(dead_code, reason = "shared with the API tests, which use more of it")]
mod helpers;

use std::time::Instant;

use serde_json::{json, Value};
use urdfkin::app::Config;

/// Resident set size of this process, in bytes (Linux).
fn rss_bytes() -> usize {
    let status = std::fs::read_to_string("/proc/self/status").expect("/proc/self/status");
    let line = status.lines().find(|l| l.starts_with("VmRSS:")).expect("VmRSS");
    let kib: usize = line.split_whitespace().nth(1).unwrap().parse().unwrap();
    kib * 1024
}

const JOINT: &str = r#"<origin xyz="0 0.01 0.1" rpy="0 0 0.1"/><axis xyz="0 0 1"/><limit lower="-1" upper="1" effort="1" velocity="1"/>"#;

/// A spine `s0 … s{n}` with a leaf `l{i}` on every spine link, about `bytes` long; `variant`
/// makes the bytes (and so the id) differ.
fn comb(bytes: usize, variant: usize) -> String {
    let mut out = format!("<robot name=\"comb\"><!-- {variant} --><link name=\"s0\"/>");
    let mut i = 1;
    while out.len() < bytes {
        out.push_str(&format!(
            "<link name=\"s{i}\"/><link name=\"l{i}\"/>\
             <joint name=\"js{i}\" type=\"revolute\"><parent link=\"s{p}\"/><child link=\"s{i}\"/>{JOINT}</joint>\
             <joint name=\"jl{i}\" type=\"fixed\"><parent link=\"s{i}\"/><child link=\"l{i}\"/></joint>",
            p = i - 1
        ));
        i += 1;
    }
    out.push_str("</robot>");
    out
}

/// A complete binary tree of revolute joints, about `bytes` long.
fn binary_tree(bytes: usize, variant: usize) -> String {
    let mut out = format!("<robot name=\"tree\"><!-- {variant} --><link name=\"n1\"/>");
    let mut i = 2;
    while out.len() < bytes {
        out.push_str(&format!(
            "<link name=\"n{i}\"/><joint name=\"j{i}\" type=\"revolute\"><parent link=\"n{p}\"/><child link=\"n{i}\"/>{JOINT}</joint>",
            p = i / 2
        ));
        i += 1;
    }
    out.push_str("</robot>");
    out
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn memory_per_robot_and_per_chain_is_bounded() {
    // The default link cap refuses such trees outright, naming the limit.
    let dir = tempfile::tempdir().unwrap();
    let app = helpers::spawn_app_in(dir.path()).await;
    let problem: Value = {
        let response = app.post_urdf(comb(1_000_000, 0)).await;
        assert_eq!(response.status(), 422);
        response.json().await.unwrap()
    };
    assert_eq!(problem["code"], "urdf_too_complex");
    assert!(problem["detail"].as_str().unwrap().contains("1000 links"), "{problem}");
    app.stop().await;

    // With the cap raised, the per-robot memory budget and the bound on chains do the work.
    let dir = tempfile::tempdir().unwrap();
    let mut config = Config::with_data_dir(dir.path());
    config.max_links = 100_000;
    config.max_xml_elements = 1_000_000;
    config.chain_cache_bytes = 8 << 20;
    let app = helpers::spawn_app_with(config).await;

    for (shape, make) in [
        ("comb", comb as fn(usize, usize) -> String),
        ("binary tree", binary_tree),
    ] {
        let texts: Vec<String> = (1..=4).map(|v| make(1_000_000, v)).collect();
        let bytes = texts[0].len();
        let mut rss = Vec::new();
        let mut upload_ms = Vec::new();
        for text in texts {
            let start = Instant::now();
            let response = app.post_urdf(text).await;
            upload_ms.push(start.elapsed().as_secs_f64() * 1e3);
            assert_eq!(response.status(), 201, "{shape}: {}", response.text().await.unwrap());
            rss.push(rss_bytes());
        }
        // The first upload warms allocator arenas; the later ones show what a robot keeps.
        let per_robot = (rss[3] as f64 - rss[0] as f64) / 3.0;
        println!(
            "{shape}: {bytes} bytes of URDF; resident memory per robot {:.1} MB ({:.1}× its bytes); upload {:.0} ms (median of 4)",
            per_robot / 1e6,
            per_robot / bytes as f64,
            {
                upload_ms.sort_by(f64::total_cmp);
                (upload_ms[1] + upload_ms[2]) / 2.0
            }
        );
        assert!(
            per_robot <= 20.0 * bytes as f64,
            "{shape}: {per_robot} bytes per robot for {bytes} bytes"
        );
    }

    // 300 distinct tips on one long robot: chains are built, cached within their budget.
    let text = comb(1_000_000, 99);
    let response = app.post_urdf(text).await;
    let summary: Value = response.json().await.unwrap();
    let id = summary["id"].as_str().unwrap().to_string();
    let spine = summary["links"].as_array().unwrap().len() / 2;
    let before = rss_bytes();
    for k in 0..300 {
        let i = spine - 1 - k * (spine / 2) / 300;
        let q = vec![0.01; i];
        let response = app
            .post_json("/fk", &json!({"robot": id, "tip": format!("l{i}"), "q": q}))
            .await;
        assert_eq!(response.status(), 200, "tip l{i}");
    }
    let growth = rss_bytes() as f64 - before as f64;
    println!(
        "300 distinct tips (chains of {}..{} joints): resident memory grew {:.1} MB (chain cache budget 8 MB)",
        spine / 2,
        spine - 1,
        growth / 1e6
    );
    assert!(growth <= 24e6, "300 chains grew memory by {growth} bytes");
    app.stop().await;
}
