//! Hostile uploads against the real binary in its own process: the process must survive
//! (same pid, still answering) and every upload must get a 4xx problem document.

use std::process::Command;
use std::time::Instant;

use reqwest::Client;

use crate::helpers::{start_binary_with, BinaryServer};

fn start_binary(data_dir: &std::path::Path) -> BinaryServer {
    let mut command = Command::new(env!("CARGO_BIN_EXE_urdfkin"));
    command.args(["--addr", "127.0.0.1:0", "--data-dir"]).arg(data_dir);
    start_binary_with(command)
}

fn nested(depth: usize, closed: bool) -> String {
    let mut s = String::with_capacity(depth * 7 + 64);
    s.push_str("<robot name='deep'>");
    for _ in 0..depth {
        s.push_str("<a>");
    }
    if closed {
        for _ in 0..depth {
            s.push_str("</a>");
        }
        s.push_str("</robot>");
    }
    s
}

#[tokio::test]
async fn the_server_survives_the_depth_ladder() {
    let dir = tempfile::tempdir().unwrap();
    let server = start_binary(dir.path());
    let pid = server.child.id();
    let client = Client::new();
    let mut bodies: Vec<(&str, String)> = vec![
        ("depth 1k", nested(1_000, true)),
        ("depth 5k (35 KB)", nested(5_000, true)),
        ("depth 100k", nested(100_000, true)),
        ("depth 1M", nested(1_000_000, true)),
        ("unclosed 100k", nested(100_000, false)),
    ];
    bodies.push((
        "5k attributes",
        format!(
            "<robot name='r'><link name='a' {}/></robot>",
            (0..5_000).map(|i| format!("a{i}='1' ")).collect::<String>()
        ),
    ));
    bodies.push(("billion laughs", "<?xml version='1.0'?><!DOCTYPE lolz [<!ENTITY lol 'lol'><!ENTITY lol2 '&lol;&lol;&lol;'>]><robot name='&lol2;'/>".into()));
    for (name, body) in bodies {
        let started = Instant::now();
        let response = client
            .post(format!("{}/robots", server.base))
            .header("content-type", "application/xml")
            .body(body)
            .send()
            .await
            .unwrap_or_else(|e| panic!("{name}: the server did not answer: {e}"));
        let status = response.status().as_u16();
        let content_type = response.headers()["content-type"].to_str().unwrap().to_string();
        let problem: serde_json::Value = response.json().await.unwrap();
        println!("{name}: {status} {} in {:?}", problem["code"], started.elapsed());
        assert!((400..500).contains(&status), "{name}: status {status}");
        assert_eq!(content_type, "application/problem+json");
    }
    let health = client.get(format!("{}/healthz", server.base)).send().await.unwrap();
    assert_eq!(health.status(), 200);
    assert_eq!(server.child.id(), pid);
    let mut server = server;
    assert!(server.child.try_wait().unwrap().is_none(), "the server process exited");
}

#[tokio::test]
async fn answers_that_would_be_huge_are_refused_before_the_work() {
    let (app, _dir) = crate::helpers::spawn_app().await;
    // A robot with 400 links, and an 18 KB request asking for every frame 2,000 times:
    // about 600 MB of JSON. Refused with a 422 naming the limit, before any pose is computed.
    let mut urdf = String::from(r#"<robot name="wide"><link name="base"/>"#);
    for i in 0..400 {
        urdf.push_str(&format!(
            r#"<link name="leaf_with_a_long_name_{i}"/><joint name="j{i}" type="fixed"><parent link="base"/><child link="leaf_with_a_long_name_{i}"/></joint>"#
        ));
    }
    urdf.push_str("</robot>");
    let response = app.post_urdf(urdf).await;
    assert_eq!(response.status(), 201);
    let id = response.json::<serde_json::Value>().await.unwrap()["id"].clone();
    let qs: Vec<Vec<f64>> = vec![vec![]; 2000];
    let body = serde_json::json!({"robot": id, "qs": qs, "frames": true});
    let problem = crate::helpers::expect_problem(app.post_json("/fk", &body).await, 422, "response_too_large").await;
    let detail = problem["detail"].as_str().unwrap();
    assert!(
        detail.contains("KiB per response") && detail.contains("frames"),
        "{detail}"
    );
    // Without frames the same batch is small and answered.
    let body = serde_json::json!({"robot": id, "qs": vec![Vec::<f64>::new(); 2000]});
    let response = app.post_json("/fk", &body).await;
    assert_eq!(response.status(), 200);
    app.stop().await;
}

/// A chain of `joints` revolute joints limited to ±0.1 rad, each named with `name_len`
/// characters, each link of 1 kg.
fn long_named_chain(joints: usize, name_len: usize) -> String {
    let name = |prefix: &str, i: usize| format!("{prefix}{i}_{}", "n".repeat(name_len));
    let mut urdf = format!(r#"<robot name="long_names"><link name="{}"/>"#, name("l", 0));
    for i in 0..joints {
        urdf.push_str(&format!(
            r#"<link name="{child}"><inertial><mass value="1"/><inertia ixx="1" iyy="1" izz="1" ixy="0" ixz="0" iyz="0"/></inertial></link><joint name="{joint}" type="revolute"><parent link="{parent}"/><child link="{child}"/><origin xyz="0 0 0.1"/><axis xyz="0 0 1"/><limit lower="-0.1" upper="0.1" effort="1" velocity="1"/></joint>"#,
            child = name("l", i + 1),
            parent = name("l", i),
            joint = name("j", i),
        ));
    }
    urdf.push_str("</robot>");
    urdf
}

/// Verdicts list the joints at fault by name, per submission and per IK row: the answer a
/// small body asks for grows with the robot's names, beyond any estimate made before
/// grading. Whatever the kind, the answer stays within `--max-response-bytes`.
#[tokio::test]
async fn verdicts_and_exercise_sets_stay_within_the_response_limit() {
    use serde_json::{json, Value};
    let dir = tempfile::tempdir().unwrap();
    let mut config = urdfkin::app::Config::with_data_dir(dir.path());
    config.max_response_bytes = 2 << 20;
    let app = crate::helpers::spawn_app_with(config).await;
    let response = app.post_urdf(long_named_chain(60, 400)).await;
    assert_eq!(response.status(), 201);
    let id = response.json::<Value>().await.unwrap()["id"].clone();
    // Every torque wrong: each verdict names all 60 joints (about 27 KB).
    let zeros = vec![0.0; 60];
    let submissions = |count: usize| -> Value {
        (0..count)
            .map(|i| json!({"id": i.to_string(), "q": zeros, "qd": zeros, "qdd": zeros, "submitted": vec![1.0; 60]}))
            .collect()
    };
    let body = json!({"robot": id, "kind": "id", "submissions": submissions(100)});
    let problem = crate::helpers::expect_problem(app.post_json("/grade", &body).await, 422, "response_too_large").await;
    assert_eq!(problem["errors"][0]["name"], "submissions", "{problem}");
    assert!(problem["detail"].as_str().unwrap().contains("2048 KiB"), "{problem}");
    // Half as many fit, and are all there.
    let body = json!({"robot": id, "kind": "id", "submissions": submissions(50)});
    let response = app.post_json("/grade", &body).await;
    assert_eq!(response.status(), 200);
    let answer = response.bytes().await.unwrap();
    assert!(
        answer.len() > 1 << 20 && answer.len() <= 2 << 20,
        "{} bytes",
        answer.len()
    );
    let answer: Value = serde_json::from_slice(&answer).unwrap();
    let results = answer["results"].as_array().unwrap();
    assert_eq!(results.len(), 50);
    assert_eq!(results[49]["wrong"].as_array().unwrap().len(), 60, "{}", results[49]);
    // An exercise set whose answer would be too large is refused before it is made.
    let body = json!({"robot": id, "kind": "id", "seed": 1, "count": 1000});
    let problem =
        crate::helpers::expect_problem(app.post_json("/exercises", &body).await, 422, "response_too_large").await;
    assert_eq!(problem["errors"][0]["name"], "count", "{problem}");
    let body = json!({"robot": id, "kind": "id", "seed": 1, "count": 100});
    let response = app.post_json("/exercises", &body).await;
    assert_eq!(response.status(), 200);
    let set: Value = response.json().await.unwrap();
    assert_eq!(set["exercises"].as_array().unwrap().len(), 100);
    // One IK submission of 256 rows, each outside every limit: 256 verdict rows naming 60
    // joints each, about 6 MB; 8 rows fit.
    let fk: Value = app
        .post_json("/fk", &json!({"robot": id, "q": zeros}))
        .await
        .json()
        .await
        .unwrap();
    let grade =
        |rows: usize| json!({"robot": id, "kind": "ik", "target": fk["pose"], "submitted": vec![vec![0.5; 60]; rows]});
    let problem =
        crate::helpers::expect_problem(app.post_json("/grade", &grade(256)).await, 422, "response_too_large").await;
    assert_eq!(problem["errors"][0]["name"], "submitted", "{problem}");
    let response = app.post_json("/grade", &grade(8)).await;
    assert_eq!(response.status(), 200);
    let verdict: Value = response.json().await.unwrap();
    let rows = verdict["rows"].as_array().unwrap();
    assert_eq!(rows.len(), 8);
    assert_eq!(rows[0]["outside_limits"].as_array().unwrap().len(), 60, "{verdict}");
    app.stop().await;
}

#[tokio::test]
async fn a_robot_over_its_memory_budget_is_a_422_naming_the_limit() {
    let dir = tempfile::tempdir().unwrap();
    let mut config = urdfkin::app::Config::with_data_dir(dir.path());
    config.max_robot_bytes = 24 << 10;
    let app = crate::helpers::spawn_app_with(config).await;
    let response = app.post_urdf(crate::helpers::fixture("panda.urdf")).await;
    let problem = crate::helpers::expect_problem(response, 422, "urdf_too_complex").await;
    let detail = problem["detail"].as_str().unwrap();
    assert!(detail.contains("over the limit of 24 KiB per robot"), "{detail}");
    // Nothing was stored.
    let robots: serde_json::Value = app.get("/robots").await.json().await.unwrap();
    assert_eq!(robots["robots"].as_array().unwrap().len(), 1);
    app.stop().await;
}

#[tokio::test]
async fn a_request_that_times_out_gets_a_problem_document() {
    use std::io::{Read, Write};
    let dir = tempfile::tempdir().unwrap();
    let mut config = urdfkin::app::Config::with_data_dir(dir.path());
    config.request_timeout_secs = 1;
    let app = crate::helpers::spawn_app_with(config).await;
    let addr = app.base.trim_start_matches("http://").to_string();
    let text = tokio::task::spawn_blocking(move || {
        // Headers promising a body that never comes.
        let mut stream = std::net::TcpStream::connect(addr).unwrap();
        stream
            .set_read_timeout(Some(std::time::Duration::from_secs(10)))
            .unwrap();
        stream
            .write_all(
                b"POST /fk HTTP/1.1\r\nhost: x\r\ncontent-type: application/json\r\ncontent-length: 100\r\n\r\n{",
            )
            .unwrap();
        let mut answer = Vec::new();
        let mut buf = [0u8; 4096];
        while let Ok(n) = stream.read(&mut buf) {
            answer.extend_from_slice(&buf[..n]);
            if n == 0 || String::from_utf8_lossy(&answer).contains("\"code\":\"timeout\"") {
                break;
            }
        }
        String::from_utf8_lossy(&answer).into_owned()
    })
    .await
    .unwrap();
    assert!(text.starts_with("HTTP/1.1 503"), "{text}");
    assert!(
        text.contains("application/problem+json") && text.contains("\"code\":\"timeout\""),
        "{text}"
    );
    app.stop().await;
}

/// A URDF whose limits reach ±1e308 uploads (they are numbers), and its exercises are numbers
/// too: drawn without overflowing, or refused by name when a pose would overflow, never
/// answered with `null`s nobody could solve.
#[tokio::test]
async fn exercises_of_a_robot_with_limits_near_f64_max_are_numbers_or_refused() {
    let (app, _dir) = crate::helpers::spawn_app().await;
    let urdf = r#"<robot name="huge"><link name="a"/><link name="b"/>
        <joint name="slide" type="prismatic"><parent link="a"/><child link="b"/><axis xyz="0 0 1"/>
        <limit lower="-1e308" upper="1e308" effort="1" velocity="1"/></joint></robot>"#;
    let response = app.post_urdf(urdf).await;
    assert!(response.status().is_success(), "{}", response.status());
    let id = response.json::<serde_json::Value>().await.unwrap()["id"]
        .as_str()
        .unwrap()
        .to_string();
    for kind in ["fk", "ik", "id"] {
        let body =
            serde_json::json!({"kind": kind, "robot": id, "count": 6, "seed": 1, "include": ["generic", "boundary"]});
        let response = app.post_json("/exercises", &body).await;
        assert_eq!(response.status(), 200, "{kind}");
        let text = response.text().await.unwrap();
        assert!(!text.contains("null"), "{kind}: {text}");
    }
    // Twice the reach is beyond f64: refused, naming the exercise.
    let body = serde_json::json!({"kind": "ik", "robot": id, "count": 2, "seed": 1, "include": ["unreachable"]});
    let problem =
        crate::helpers::expect_problem(app.post_json("/exercises", &body).await, 422, "invalid_request").await;
    let detail = problem["detail"].as_str().unwrap();
    assert!(detail.contains("exercise ik-1-0000 overflows"), "{detail}");
    app.stop().await;
}
