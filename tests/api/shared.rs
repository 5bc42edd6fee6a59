//! A lab-wide shared server: who may change what (tokens, reserved names), quotas, paging,
//! start-up hygiene and readiness.

use reqwest::header::{AUTHORIZATION, WWW_AUTHENTICATE};
use serde_json::{json, Value};
use urdfkin::app::Config;

use crate::helpers::{expect_problem, fixture, spawn_app, spawn_app_with, TestApp};

const UPLOAD: &str = "upload-token-0123456789abcdef";
const ADMIN: &str = "admin-token-0123456789abcdef";

/// A server with upload and admin tokens, from files.
async fn locked_app() -> (TestApp, tempfile::TempDir) {
    let dir = tempfile::tempdir().unwrap();
    let upload = dir.path().join("upload.token");
    let admin = dir.path().join("admin.token");
    std::fs::write(&upload, UPLOAD).unwrap();
    std::fs::write(&admin, format!("{ADMIN}\n")).unwrap();
    let mut config = Config::with_data_dir(dir.path().join("data"));
    config.upload_token_file = Some(upload);
    config.admin_token_file = Some(admin);
    (spawn_app_with(config).await, dir)
}

fn tiny_urdf(name: &str) -> String {
    format!(
        r#"<robot name="{name}"><link name="a"/><link name="b"/><joint name="j" type="revolute"><parent link="a"/><child link="b"/><axis xyz="0 0 1"/><limit lower="-1" upper="1" effort="1" velocity="1"/></joint></robot>"#
    )
}

async fn total(app: &TestApp) -> u64 {
    let list: Value = app.get("/robots").await.json().await.unwrap();
    list["total"].as_u64().unwrap()
}

/// `None`: no header; `Some(t)`: `Bearer t`.
async fn upload(app: &TestApp, urdf: &str, token: Option<&str>) -> reqwest::Response {
    let mut request = app
        .client
        .post(app.url("/robots"))
        .header("content-type", "application/xml")
        .body(urdf.to_string());
    if let Some(t) = token {
        request = request.bearer_auth(t);
    }
    request.send().await.unwrap()
}

async fn delete(app: &TestApp, id: &str, token: Option<&str>) -> reqwest::Response {
    let mut request = app.client.delete(app.url(&format!("/robots/{id}")));
    if let Some(t) = token {
        request = request.bearer_auth(t);
    }
    request.send().await.unwrap()
}

async fn answers(app: &TestApp, token: Option<&str>) -> reqwest::Response {
    let mut request = app
        .client
        .post(app.url("/exercises"))
        .json(&json!({"kind": "fk", "count": 2, "seed": 1, "with_answers": true}));
    if let Some(t) = token {
        request = request.bearer_auth(t);
    }
    request.send().await.unwrap()
}

#[tokio::test]
async fn the_auth_matrix_holds_and_no_refusal_changes_the_registry() {
    let (app, _dir) = locked_app().await;
    let before = total(&app).await;
    // Upload: none and wrong are 401 (with the challenge); the upload and admin tokens work.
    let none = upload(&app, &tiny_urdf("one"), None).await;
    assert_eq!(
        none.headers().get(WWW_AUTHENTICATE).unwrap(),
        "Bearer realm=\"urdfkin\""
    );
    expect_problem(none, 401, "unauthorized").await;
    let wrong = upload(&app, &tiny_urdf("one"), Some("not-the-token-at-all-0000")).await;
    assert!(wrong
        .headers()
        .get(WWW_AUTHENTICATE)
        .unwrap()
        .to_str()
        .unwrap()
        .contains("invalid_token"));
    expect_problem(wrong, 401, "unauthorized").await;
    assert_eq!(total(&app).await, before, "a refused upload stores nothing");
    let stored: Value = upload(&app, &tiny_urdf("one"), Some(UPLOAD))
        .await
        .json()
        .await
        .unwrap();
    let id = stored["id"].as_str().unwrap().to_string();
    assert_eq!(total(&app).await, before + 1);
    assert_eq!(upload(&app, &tiny_urdf("two"), Some(ADMIN)).await.status(), 201);
    assert_eq!(total(&app).await, before + 2);
    // Delete: none and wrong are 401, the upload token 403 (known, but not allowed this);
    // the admin token deletes.
    for token in [None, Some("not-the-token-at-all-0000")] {
        expect_problem(delete(&app, &id, token).await, 401, "unauthorized").await;
        assert_eq!(total(&app).await, before + 2, "{token:?}");
    }
    let lesser = delete(&app, &id, Some(UPLOAD)).await;
    assert!(lesser
        .headers()
        .get(WWW_AUTHENTICATE)
        .unwrap()
        .to_str()
        .unwrap()
        .contains("insufficient_scope"));
    expect_problem(lesser, 403, "insufficient_scope").await;
    assert_eq!(total(&app).await, before + 2);
    assert_eq!(delete(&app, &id, Some(ADMIN)).await.status(), 204);
    assert_eq!(total(&app).await, before + 1);
    expect_problem(app.get(&format!("/robots/{id}")).await, 404, "robot_not_found").await;
    expect_problem(delete(&app, &id, Some(ADMIN)).await, 404, "robot_not_found").await;
    // The built-in robot is the server's own.
    expect_problem(delete(&app, "cobot", Some(ADMIN)).await, 409, "reserved_robot").await;
    // Answers: none and wrong are 401; the admin token gets them.
    expect_problem(answers(&app, None).await, 401, "unauthorized").await;
    expect_problem(
        answers(&app, Some("not-the-token-at-all-0000")).await,
        401,
        "unauthorized",
    )
    .await;
    let set: Value = answers(&app, Some(ADMIN)).await.json().await.unwrap();
    assert!(set["exercises"][0]["answer"].is_array(), "{set}");
    // Questions without answers need nothing.
    let questions = app
        .post_json("/exercises", &json!({"kind": "fk", "count": 2, "seed": 1}))
        .await;
    assert_eq!(questions.status(), 200);
    // A malformed header is refused as such.
    let basic = app
        .client
        .delete(app.url("/robots/0000000000000000"))
        .header(AUTHORIZATION, format!("Basic {ADMIN}"))
        .send()
        .await
        .unwrap();
    // Not Bearer credentials: the challenge names no error (RFC 6750).
    assert_eq!(
        basic.headers().get(WWW_AUTHENTICATE).unwrap(),
        "Bearer realm=\"urdfkin\""
    );
    let problem = expect_problem(basic, 401, "unauthorized").await;
    assert!(problem["detail"].as_str().unwrap().contains("Bearer"), "{problem}");
    app.stop().await;
}

#[tokio::test]
async fn without_tokens_uploads_are_open_and_deleting_and_answers_are_off() {
    let (app, _dir) = spawn_app().await;
    let stored: Value = upload(&app, &tiny_urdf("open"), None).await.json().await.unwrap();
    let id = stored["id"].as_str().unwrap();
    let problem = expect_problem(delete(&app, id, None).await, 403, "forbidden").await;
    assert!(
        problem["detail"].as_str().unwrap().contains("--admin-token-file"),
        "{problem}"
    );
    expect_problem(
        answers(&app, Some("anything-anything-anything")).await,
        403,
        "forbidden",
    )
    .await;
    assert!(app.get(&format!("/robots/{id}")).await.status().is_success());
    app.stop().await;
}

#[tokio::test]
async fn preloaded_robots_are_served_by_name_and_reserved() {
    let dir = tempfile::tempdir().unwrap();
    let robots = dir.path().join("robots");
    std::fs::create_dir(&robots).unwrap();
    std::fs::write(robots.join("irb120.urdf"), fixture("irb120.urdf")).unwrap();
    let token = dir.path().join("admin.token");
    std::fs::write(&token, ADMIN).unwrap();
    let mut config = Config::with_data_dir(dir.path().join("data"));
    config.robots_dir = Some(robots.clone());
    config.admin_token_file = Some(token);
    let app = spawn_app_with(config).await;
    let list: Value = app.get("/robots").await.json().await.unwrap();
    assert_eq!(list["robots"][0]["id"], "cobot");
    assert!(list["robots"]
        .as_array()
        .unwrap()
        .iter()
        .any(|r| r["id"] == "irb120" && r["builtin"] == true));
    let fk = app
        .post_json("/fk", &json!({"robot": "irb120", "q": [0, 0, 0, 0, 0, 0]}))
        .await;
    assert_eq!(fk.status(), 200);
    // The same bytes uploaded get their content id; the name stays the lab's.
    let uploaded: Value = upload(&app, &fixture("irb120.urdf"), None).await.json().await.unwrap();
    assert_ne!(uploaded["id"], "irb120");
    expect_problem(delete(&app, "irb120", Some(ADMIN)).await, 409, "reserved_robot").await;
    assert!(app.get("/robots/irb120").await.status().is_success());
    app.stop().await;
    // A preloaded file whose name an upload could take, or that does not load, stops the start.
    std::fs::write(robots.join("0123456789abcdef.urdf"), tiny_urdf("x")).unwrap();
    let mut config = Config::with_data_dir(dir.path().join("data"));
    config.robots_dir = Some(robots.clone());
    let error = urdfkin::app::build_state(&config).unwrap_err().to_string();
    assert!(
        error.contains("0123456789abcdef.urdf") && error.contains("hex"),
        "{error}"
    );
    std::fs::remove_file(robots.join("0123456789abcdef.urdf")).unwrap();
    std::fs::write(robots.join("broken.urdf"), "<robot").unwrap();
    let error = urdfkin::app::build_state(&config).unwrap_err().to_string();
    assert!(error.contains("broken.urdf"), "{error}");
}

#[tokio::test]
async fn quotas_answer_507_and_store_nothing() {
    let dir = tempfile::tempdir().unwrap();
    let mut config = Config::with_data_dir(dir.path());
    config.max_robots = 2;
    let app = spawn_app_with(config).await;
    for name in ["a", "b"] {
        assert_eq!(upload(&app, &tiny_urdf(name), None).await.status(), 201);
    }
    // The same bytes again are no new robot: still fine when full.
    assert_eq!(upload(&app, &tiny_urdf("a"), None).await.status(), 200);
    let problem = expect_problem(upload(&app, &tiny_urdf("c"), None).await, 507, "insufficient_storage").await;
    assert!(
        problem["detail"].as_str().unwrap().contains("--max-robots"),
        "{problem}"
    );
    assert_eq!(total(&app).await, 3);
    app.stop().await;
    let dir = tempfile::tempdir().unwrap();
    let mut config = Config::with_data_dir(dir.path());
    config.max_store_bytes = 300;
    let app = spawn_app_with(config).await;
    assert_eq!(upload(&app, &tiny_urdf("a"), None).await.status(), 201);
    expect_problem(upload(&app, &tiny_urdf("b"), None).await, 507, "insufficient_storage").await;
    let files = std::fs::read_dir(dir.path()).unwrap().count();
    assert_eq!(files, 1, "only the first robot's file");
    app.stop().await;
}

#[tokio::test]
async fn robots_are_listed_a_page_at_a_time() {
    let (app, _dir) = spawn_app().await;
    for i in 0..7 {
        assert_eq!(upload(&app, &tiny_urdf(&format!("r{i}")), None).await.status(), 201);
    }
    let mut seen = Vec::new();
    let mut next = Some("/robots?limit=3".to_string());
    while let Some(path) = next {
        let page: Value = app.get(&path).await.json().await.unwrap();
        assert_eq!(page["total"], 8);
        let robots = page["robots"].as_array().unwrap();
        assert!(robots.len() <= 3);
        seen.extend(robots.iter().map(|r| r["id"].as_str().unwrap().to_string()));
        next = page["next"].as_str().map(str::to_string);
    }
    assert_eq!(seen.len(), 8);
    assert_eq!(seen[0], "cobot");
    let mut unique = seen.clone();
    unique.sort();
    unique.dedup();
    assert_eq!(unique.len(), 8, "{seen:?}");
    let problem = expect_problem(app.get("/robots?limit=0").await, 422, "invalid_request").await;
    assert_eq!(problem["errors"][0]["name"], "limit");
    expect_problem(app.get("/robots?after=ffffffffffffffff").await, 422, "invalid_request").await;
    // Malformed queries and paths are problems too, not plain text.
    expect_problem(app.get("/robots?limit=abc").await, 422, "invalid_request").await;
    expect_problem(app.get("/robots/%FF").await, 422, "invalid_request").await;
    app.stop().await;
}

#[tokio::test]
async fn stale_temp_files_are_removed_and_readiness_follows_the_disk() {
    let dir = tempfile::tempdir().unwrap();
    let data = dir.path().join("data");
    std::fs::create_dir(&data).unwrap();
    // What a write killed half-way leaves behind.
    std::fs::write(data.join(".0123456789abcdef.urdf.tmp"), "<robot name=\"half").unwrap();
    let app = spawn_app_with(Config::with_data_dir(&data)).await;
    let ready: Value = app.get("/readyz").await.json().await.unwrap();
    assert_eq!(ready["status"], "ready");
    // Answering means the store has opened, and removed it.
    assert!(!data.join(".0123456789abcdef.urdf.tmp").exists());
    // The directory gone (a lost mount): not ready, while still alive.
    std::fs::remove_dir_all(&data).unwrap();
    expect_problem(app.get("/readyz").await, 503, "not_ready").await;
    assert_eq!(app.get("/healthz").await.status(), 200);
    app.stop().await;
}

/// A server with 1-second header and body timeouts, 3 connections per client, a 1-second grace.
async fn strict_app() -> (TestApp, tempfile::TempDir) {
    let dir = tempfile::tempdir().unwrap();
    let mut config = Config::with_data_dir(dir.path());
    config.header_timeout_secs = 1;
    config.body_timeout_secs = 1;
    config.max_connections_per_client = 3;
    config.shutdown_grace_secs = 1;
    (spawn_app_with(config).await, dir)
}

/// Whether the server has closed `stream` within `within` (a read returns end of file).
async fn closed_within(stream: &mut tokio::net::TcpStream, within: std::time::Duration) -> bool {
    use tokio::io::AsyncReadExt;
    let mut buf = [0u8; 4096];
    let deadline = tokio::time::Instant::now() + within;
    loop {
        match tokio::time::timeout_at(deadline, stream.read(&mut buf)).await {
            Err(_) => return false,
            Ok(Ok(0)) | Ok(Err(_)) => return true,
            Ok(Ok(_)) => continue,
        }
    }
}

#[tokio::test]
async fn slow_and_idle_clients_are_cut_off_and_none_takes_every_connection() {
    use std::time::Duration;
    use tokio::io::AsyncWriteExt;
    use tokio::net::TcpStream;
    let (app, _dir) = strict_app().await;
    let addr = app.base.trim_start_matches("http://").to_string();
    // Slowloris: headers that never end are closed after the header timeout.
    let mut slow = TcpStream::connect(&addr).await.unwrap();
    slow.write_all(b"POST /fk HTTP/1.1\r\nHost: x\r\nX-Slow: ")
        .await
        .unwrap();
    assert!(
        closed_within(&mut slow, Duration::from_secs(3)).await,
        "slowloris kept open"
    );
    // An idle keep-alive connection is closed too.
    let mut idle = TcpStream::connect(&addr).await.unwrap();
    idle.write_all(b"GET /healthz HTTP/1.1\r\nHost: x\r\n\r\n")
        .await
        .unwrap();
    assert!(
        closed_within(&mut idle, Duration::from_secs(3)).await,
        "idle keep-alive kept open"
    );
    // A body that stops arriving: 408, the client's fault, not a 5xx.
    let mut stalled = TcpStream::connect(&addr).await.unwrap();
    stalled
        .write_all(
            b"POST /fk HTTP/1.1\r\nHost: x\r\nContent-Type: application/json\r\nContent-Length: 100\r\n\r\n{\"q\":",
        )
        .await
        .unwrap();
    let mut answer = Vec::new();
    let _ = tokio::time::timeout(
        Duration::from_secs(3),
        tokio::io::AsyncReadExt::read_to_end(&mut stalled, &mut answer),
    )
    .await;
    let text = String::from_utf8_lossy(&answer);
    assert!(text.starts_with("HTTP/1.1 408"), "{text}");
    // Three connections per client: a fourth is closed at once while they stay open.
    let mut held = Vec::new();
    for _ in 0..3 {
        held.push(TcpStream::connect(&addr).await.unwrap());
    }
    let mut fourth = TcpStream::connect(&addr).await.unwrap();
    let _ = fourth.write_all(b"GET /healthz HTTP/1.1\r\nHost: x\r\n\r\n").await;
    assert!(
        closed_within(&mut fourth, Duration::from_millis(500)).await,
        "over the per-client cap"
    );
    drop(held);
    tokio::time::sleep(Duration::from_millis(100)).await;
    assert_eq!(app.get("/healthz").await.status(), 200, "served again once they closed");
    // Shutdown does not wait past its grace for a client that never finishes.
    let mut hanging = TcpStream::connect(&addr).await.unwrap();
    hanging
        .write_all(b"POST /fk HTTP/1.1\r\nHost: x\r\nContent-Type: application/json\r\nContent-Length: 100\r\n\r\n{")
        .await
        .unwrap();
    let started = std::time::Instant::now();
    app.stop().await;
    assert!(started.elapsed() < Duration::from_secs(4), "{:?}", started.elapsed());
}

/// 10,000 configurations with every frame: tens of megabytes, far more than the socket
/// buffers hold.
fn huge_fk_body() -> String {
    let rows = vec!["[0.1,0.2,0.3,0.4,0.5,0.6]"; 10_000].join(",");
    format!(r#"{{"qs":[{rows}],"frames":true}}"#)
}

/// A connection with a small receive buffer that has sent `body` to `/fk` and read nothing.
async fn ask_without_reading(app: &TestApp, body: &str) -> tokio::net::TcpStream {
    use tokio::io::AsyncWriteExt;
    let addr: std::net::SocketAddr = app.base.trim_start_matches("http://").parse().unwrap();
    let socket = tokio::net::TcpSocket::new_v4().unwrap();
    socket.set_recv_buffer_size(4096).unwrap();
    let mut stream = socket.connect(addr).await.unwrap();
    let head = format!(
        "POST /fk HTTP/1.1\r\nHost: x\r\nContent-Type: application/json\r\nContent-Length: {}\r\n\r\n",
        body.len()
    );
    stream.write_all(head.as_bytes()).await.unwrap();
    stream.write_all(body.as_bytes()).await.unwrap();
    stream
}

#[tokio::test]
async fn a_client_that_reads_none_of_a_large_answer_is_cut_off() {
    use std::time::Duration;
    use tokio::io::AsyncReadExt;
    let dir = tempfile::tempdir().unwrap();
    let mut config = Config::with_data_dir(dir.path());
    config.send_timeout_secs = 1;
    let app = spawn_app_with(config).await;
    let send_timeouts = || async {
        let metrics = app.get("/metrics").await.text().await.unwrap();
        metrics
            .lines()
            .find_map(|l| l.strip_prefix("urdfkin_rejected_total{reason=\"send_timeout\"} "))
            .map_or(0, |n| n.parse::<u64>().unwrap())
    };
    let before = send_timeouts().await;
    let body = huge_fk_body();
    let mut stream = ask_without_reading(&app, &body).await;
    // The answer takes seconds to make in a debug build on a busy machine: wait for the
    // server to give up (the only server here with so short a deadline), however long.
    let waited = std::time::Instant::now();
    while send_timeouts().await == before {
        assert!(waited.elapsed() < Duration::from_secs(120), "never cut off");
        tokio::time::sleep(Duration::from_millis(200)).await;
    }
    // What was buffered arrives, then the end.
    let mut answer = Vec::new();
    let read = tokio::time::timeout(Duration::from_secs(10), stream.read_to_end(&mut answer)).await;
    assert!(read.is_ok(), "still open after {} bytes", answer.len());
    let text = String::from_utf8_lossy(&answer[..answer.len().min(4096)]).into_owned();
    assert!(text.starts_with("HTTP/1.1 200"), "{text}");
    let length: usize = text
        .lines()
        .find_map(|l| {
            l.to_ascii_lowercase()
                .strip_prefix("content-length: ")
                .map(|v| v.parse().unwrap())
        })
        .unwrap_or_else(|| panic!("{text}"));
    assert!(length > 10_000_000, "{length}");
    assert!(answer.len() < length, "the whole answer ({length} bytes) was sent");
    // A client that reads gets the same answer whole.
    let answer = app
        .client
        .post(app.url("/fk"))
        .header("content-type", "application/json")
        .body(body)
        .send()
        .await
        .unwrap();
    assert_eq!(answer.status(), 200);
    assert_eq!(answer.bytes().await.unwrap().len(), length);
    app.stop().await;
}

#[tokio::test]
async fn answers_a_client_has_not_read_are_bounded_per_client_and_in_all() {
    use std::time::Duration;
    use tokio::io::AsyncReadExt;
    let dir = tempfile::tempdir().unwrap();
    let mut config = Config::with_data_dir(dir.path());
    config.max_unread_bytes = 2_000_000;
    config.max_unread_bytes_per_client = 1_000_000;
    config.batches_per_minute = 0;
    let app = spawn_app_with(config).await;
    // A client that reads all of its answer but the last 3 MB: the rest stays in the
    // server, and with it the whole answer's buffer (its parts are slices of it), all counted.
    let mut unread = ask_without_reading(&app, &huge_fk_body()).await;
    let mut received = Vec::new();
    let mut buffer = vec![0u8; 1 << 16];
    let length = loop {
        let n = unread.read(&mut buffer).await.unwrap();
        assert!(n > 0, "closed after {} bytes", received.len());
        received.extend_from_slice(&buffer[..n]);
        if let Some(end) = received.windows(4).position(|w| w == b"\r\n\r\n") {
            let head = String::from_utf8_lossy(&received[..end]).to_ascii_lowercase();
            assert!(head.starts_with("http/1.1 200"), "{head}");
            let length: usize = head
                .lines()
                .find_map(|l| l.strip_prefix("content-length: "))
                .unwrap()
                .parse()
                .unwrap();
            break end + 4 + length;
        }
    };
    while received.len() < length - 3_000_000 {
        let n = unread.read(&mut buffer).await.unwrap();
        assert!(n > 0, "closed after {} bytes", received.len());
        received.extend_from_slice(&buffer[..n]);
    }

    // About 0.5 MB: counted, where the per-client share is 1 MB and the total 2 MB.
    let rows = vec!["[0.1,0.2,0.3,0.4,0.5,0.6]"; 1_000].join(",");
    let batch = format!(r#"{{"qs":[{rows}]}}"#);
    let refused = app.post_text("/fk", batch.clone()).await;
    assert_eq!(refused.status(), 429);
    assert_eq!(refused.headers()["retry-after"], "1");
    // The security headers of every answer.
    assert_eq!(refused.headers()["x-content-type-options"], "nosniff");
    assert!(refused.headers().contains_key("content-security-policy"));
    let problem: Value = refused.json().await.unwrap();
    assert_eq!(problem["code"], "unread_answers", "{problem}");
    let detail = problem["detail"].as_str().unwrap();
    assert!(
        detail.contains("has not yet read") && detail.contains("other clients are not affected"),
        "{detail}"
    );
    // A small answer is not counted.
    let small = app
        .post_json("/fk", &json!({"q": [0.1, 0.2, 0.3, 0.4, 0.5, 0.6]}))
        .await;
    assert_eq!(small.status(), 200);

    // Another client is held to the total, which the first fills alone.
    let other = reqwest::Client::builder()
        .local_address(std::net::IpAddr::from([127, 0, 0, 2]))
        .build()
        .unwrap();
    let send_other = || {
        other
            .post(app.url("/fk"))
            .header("content-type", "application/json")
            .body(batch.clone())
            .send()
    };
    let busy = send_other().await.unwrap();
    assert_eq!(busy.status(), 503);
    assert_eq!(busy.headers()["retry-after"], "1");
    let problem: Value = busy.json().await.unwrap();
    assert_eq!(problem["code"], "unread_answers", "{problem}");
    assert!(
        problem["detail"].as_str().unwrap().contains("try again shortly"),
        "{problem}"
    );

    // Once the first client goes away, its answer is no longer held.
    drop(unread);
    let waited = std::time::Instant::now();
    loop {
        let answer = send_other().await.unwrap();
        if answer.status() == 200 {
            let body: Value = answer.json().await.unwrap();
            assert_eq!(body["poses"].as_array().unwrap().len(), 1_000);
            break;
        }
        assert_eq!(answer.status(), 503);
        assert!(waited.elapsed() < Duration::from_secs(30), "still held");
        tokio::time::sleep(Duration::from_millis(100)).await;
    }
    assert_eq!(app.post_text("/fk", batch).await.status(), 200);
    app.stop().await;
}

/// Bytes queued in the kernel to send from local port `port` (IPv4), per socket: the
/// `tx_queue` column of `/proc/net/tcp`.
#[cfg(target_os = "linux")]
fn send_queues(port: u16) -> Vec<u64> {
    let table = std::fs::read_to_string("/proc/net/tcp").unwrap();
    table
        .lines()
        .skip(1)
        .filter_map(|line| {
            let fields: Vec<&str> = line.split_whitespace().collect();
            let local_port = u16::from_str_radix(fields[1].rsplit(':').next()?, 16).ok()?;
            let tx_queue = u64::from_str_radix(fields[4].split(':').next()?, 16).ok()?;
            (local_port == port).then_some(tx_queue)
        })
        .collect()
}

#[cfg(target_os = "linux")]
#[tokio::test]
async fn a_client_that_does_not_read_holds_little_in_the_kernel() {
    use std::time::Duration;
    let dir = tempfile::tempdir().unwrap();
    let config = Config::with_data_dir(dir.path());
    let bound = 2 * config.send_buffer_bytes as u64;
    assert!(bound > 0);
    let app = spawn_app_with(config).await;
    let port: u16 = app.base.rsplit(':').next().unwrap().parse().unwrap();
    let _unread = ask_without_reading(&app, &huge_fk_body()).await;
    // Until the answer is made (seconds in a debug build), then while the kernel fills the
    // send buffer: its largest queue is what a client that never reads holds there. The
    // kernel's own autotuning lets it grow to 4 MB.
    let waited = std::time::Instant::now();
    let mut largest = 0;
    while waited.elapsed() < Duration::from_secs(120) {
        largest = largest.max(send_queues(port).into_iter().max().unwrap_or(0));
        if largest > 0 && waited.elapsed() > Duration::from_secs(3) {
            tokio::time::sleep(Duration::from_secs(1)).await;
            largest = largest.max(send_queues(port).into_iter().max().unwrap_or(0));
            break;
        }
        tokio::time::sleep(Duration::from_millis(100)).await;
    }
    assert!(largest > 0, "the answer never reached the kernel");
    assert!(largest <= bound, "{largest} bytes queued, above {bound}");
    app.stop().await;
}

/// Against the binary in its own process: in-process, the answer was written before the
/// server read on and saw the end of the request, so the test passed either way.
#[test]
fn a_request_followed_by_a_half_close_is_answered() {
    use std::io::{Read, Write};
    let dir = tempfile::tempdir().unwrap();
    let mut command = std::process::Command::new(env!("CARGO_BIN_EXE_urdfkin"));
    command.args(["--addr", "127.0.0.1:0", "--data-dir"]).arg(dir.path());
    let server = crate::helpers::start_binary_with(command);
    let addr = server.base.trim_start_matches("http://").to_string();
    let requests = [
        "GET /healthz HTTP/1.1\r\nHost: x\r\n\r\n".to_string(),
        format!(
            "POST /fk HTTP/1.1\r\nHost: x\r\nContent-Type: application/json\r\nContent-Length: 29\r\n\r\n{}",
            r#"{"q":[0.5,1,-0.8,0.2,-0.4,0]}"#
        ),
        // Pipelined, then the end of the client's side: every request is answered.
        "GET /healthz HTTP/1.1\r\nHost: x\r\n\r\n".repeat(5),
    ];
    // Without half-closes allowed, about half of these went unanswered.
    for round in 0..20 {
        for request in &requests {
            let mut stream = std::net::TcpStream::connect(&addr).unwrap();
            stream
                .set_read_timeout(Some(std::time::Duration::from_secs(5)))
                .unwrap();
            stream.write_all(request.as_bytes()).unwrap();
            stream.shutdown(std::net::Shutdown::Write).unwrap();
            let mut answer = Vec::new();
            stream.read_to_end(&mut answer).expect("closed after answering");
            let text = String::from_utf8_lossy(&answer);
            let expected = request.matches("HTTP/1.1\r\n").count();
            assert_eq!(
                text.matches("HTTP/1.1 200 OK").count(),
                expected,
                "round {round}, {request:?}:\n{text}"
            );
        }
    }
}

#[tokio::test]
async fn a_client_over_its_upload_rate_gets_429_and_others_do_not() {
    let dir = tempfile::tempdir().unwrap();
    let mut config = Config::with_data_dir(dir.path());
    // 4 a minute, in bursts of 1; clients told apart by X-Forwarded-For (behind a proxy).
    config.uploads_per_minute = 4;
    config.trust_proxy = true;
    let app = spawn_app_with(config).await;
    let post = |name: &'static str, client: &'static str| {
        let request = app
            .client
            .post(app.url("/robots"))
            .header("content-type", "application/xml")
            .header("x-forwarded-for", client)
            .body(tiny_urdf(name));
        async move { request.send().await.unwrap() }
    };
    assert_eq!(post("a", "10.0.0.1").await.status(), 201);
    let limited = post("b", "10.0.0.1").await;
    let retry: u64 = limited.headers()["retry-after"].to_str().unwrap().parse().unwrap();
    assert!((1..=60).contains(&retry), "{retry}");
    expect_problem(limited, 429, "rate_limited").await;
    assert_eq!(post("c", "10.0.0.2").await.status(), 201, "another client");
    // Reading and computing are never limited.
    for _ in 0..20 {
        assert_eq!(app.get("/robots").await.status(), 200);
    }
    assert_eq!(total(&app).await, 3);
    app.stop().await;
    // A batch sent chunked (its length unknown) counts as a large request.
    let dir = tempfile::tempdir().unwrap();
    let mut config = Config::with_data_dir(dir.path());
    config.batches_per_minute = 4;
    let app = spawn_app_with(config).await;
    let mut statuses = Vec::new();
    for _ in 0..2 {
        let body = r#"{"q":[0,0,0,0,0,0]}"#;
        let (status, _) = app.post_chunked("/fk", "application/json", body.as_bytes(), 1).await;
        statuses.push(status.to_string());
    }
    assert_eq!(statuses, ["200", "429"]);
    app.stop().await;
}

#[tokio::test]
async fn heavy_requests_beyond_the_queue_get_503_at_once_and_light_ones_go_on() {
    let dir = tempfile::tempdir().unwrap();
    let mut config = Config::with_data_dir(dir.path());
    config.max_queued = 0;
    config.batches_per_minute = 0;
    let app = spawn_app_with(config).await;
    // A grading batch of 10,000 distinct targets (tens of milliseconds of work each).
    let qs: Vec<Vec<f64>> = (0..10_000)
        .map(|i| (0..6).map(|j| ((i * 7 + j * 13) % 97) as f64 / 31.0 - 1.5).collect())
        .collect();
    let fk: Value = app.post_json("/fk", &json!({"qs": qs})).await.json().await.unwrap();
    let submissions: Vec<Value> = fk["poses"]
        .as_array()
        .unwrap()
        .iter()
        .map(|p| json!({"target": p["pose"], "submitted": [[0, 0, 0, 0, 0, 0]]}))
        .collect();
    let body = json!({"kind": "ik", "submissions": submissions}).to_string();
    // More at once than there are cores: with no queue, the ones that find every core busy
    // are told so at once; none waits, and none fails otherwise.
    let mut sent = Vec::new();
    for _ in 0..8 {
        let request = app
            .client
            .post(app.url("/grade"))
            .header("content-type", "application/json")
            .body(body.clone());
        sent.push(tokio::spawn(async move {
            let response = request.send().await.unwrap();
            let retry = response
                .headers()
                .get("retry-after")
                .map(|v| v.to_str().unwrap().to_string());
            (response.status().as_u16(), retry)
        }));
    }
    let mut busy = 0;
    for handle in sent {
        match handle.await.unwrap() {
            (200, _) => {}
            (503, Some(retry)) if retry == "1" => busy += 1,
            other => panic!("{other:?}"),
        }
    }
    assert!(busy > 0, "8 batches at once on a pool without a queue");
    // Health is never heavy.
    assert_eq!(app.get("/healthz").await.status(), 200);
    app.stop().await;
}

#[tokio::test]
async fn metrics_count_requests_by_route_and_rejections_by_reason() {
    let (app, _dir) = locked_app().await;
    assert_eq!(
        app.post_json("/fk", &json!({"q": [0.5, 1, -0.8, 0.2, -0.4, 0.6]}))
            .await
            .status(),
        200
    );
    assert_eq!(app.get("/robots/cobot").await.status(), 200);
    expect_problem(upload(&app, &tiny_urdf("m"), None).await, 401, "unauthorized").await;
    let response = app.get("/metrics").await;
    assert_eq!(response.status(), 200);
    assert!(response.headers()["content-type"]
        .to_str()
        .unwrap()
        .starts_with("text/plain"));
    let text = response.text().await.unwrap();
    for expected in [
        "urdfkin_requests_total{route=\"/fk\",method=\"POST\",status=\"2xx\"}",
        "urdfkin_requests_total{route=\"/robots/{id}\",method=\"GET\",status=\"2xx\"}",
        "urdfkin_request_duration_seconds_bucket{route=\"/fk\",le=\"0.001\"}",
        "urdfkin_rejected_total{reason=\"unauthorized\"}",
        "urdfkin_robots_stored",
        "urdfkin_pool_permits_free",
        "urdfkin_pool_queued",
    ] {
        assert!(text.contains(expected), "{expected} in:\n{text}");
    }
    // Robot ids never become labels.
    assert!(!text.contains("cobot"), "{text}");
    assert!(text.contains("# HELP urdfkin_requests_total "), "{text}");
    assert!(text.contains("# HELP urdfkin_heap_in_use_bytes "), "{text}");
    // The memory gauges (this process's: the test's servers run in it).
    let gauge = |name: &str| -> f64 {
        text.lines()
            .find_map(|l| l.strip_prefix(name)?.strip_prefix(' '))
            .unwrap_or_else(|| panic!("{name} in:\n{text}"))
            .parse()
            .unwrap()
    };
    let resident = gauge("process_resident_memory_bytes");
    let heap = gauge("urdfkin_heap_in_use_bytes");
    assert!(resident > 1e6, "resident {resident} bytes");
    // (Mmapped blocks count whole in the heap but only their touched pages are resident.)
    assert!(
        heap > 1e5 && heap < 2.0 * resident,
        "heap in use {heap} bytes, resident {resident}"
    );
    app.stop().await;
}

/// The status line and headers of the answer read from `stream`, within `within`.
async fn answer_head(stream: &mut tokio::net::TcpStream, within: std::time::Duration) -> String {
    use tokio::io::AsyncReadExt;
    let mut head = Vec::new();
    let mut buf = [0u8; 4096];
    let deadline = tokio::time::Instant::now() + within;
    while !head.windows(4).any(|w| w == b"\r\n\r\n") {
        match tokio::time::timeout_at(deadline, stream.read(&mut buf)).await {
            Ok(Ok(n)) if n > 0 => head.extend_from_slice(&buf[..n]),
            _ => break,
        }
    }
    String::from_utf8_lossy(&head).into_owned()
}

#[tokio::test]
async fn an_upload_without_its_token_is_refused_before_its_body_is_sent() {
    use tokio::io::AsyncWriteExt;
    let (app, _dir) = locked_app().await;
    let before = total(&app).await;
    // Headers announcing a large body, and no body: the 401 comes at once, not after the
    // body timeout, and says the connection ends (the body was never read).
    let mut stream = tokio::net::TcpStream::connect(app.base.trim_start_matches("http://"))
        .await
        .unwrap();
    stream
        .write_all(
            b"POST /robots HTTP/1.1\r\nHost: x\r\nContent-Type: application/xml\r\nContent-Length: 900000\r\n\r\n",
        )
        .await
        .unwrap();
    let head = answer_head(&mut stream, std::time::Duration::from_secs(3)).await;
    assert!(head.starts_with("HTTP/1.1 401"), "{head}");
    assert!(head.to_ascii_lowercase().contains("connection: close"), "{head}");
    // A client waiting for `100 Continue` is answered without sending its body either.
    let mut stream = tokio::net::TcpStream::connect(app.base.trim_start_matches("http://"))
        .await
        .unwrap();
    stream
        .write_all(
            b"POST /robots HTTP/1.1\r\nHost: x\r\nContent-Type: application/xml\r\nContent-Length: 900000\r\nExpect: 100-continue\r\n\r\n",
        )
        .await
        .unwrap();
    let head = answer_head(&mut stream, std::time::Duration::from_secs(3)).await;
    assert!(head.starts_with("HTTP/1.1 401"), "{head}");
    assert_eq!(total(&app).await, before);
    app.stop().await;
}

#[tokio::test]
async fn a_client_still_sending_its_body_gets_the_early_answer() {
    let (app, _dir) = locked_app().await;
    // Each of these is answered before the body is read; the client, still writing
    // megabytes, must see the answer rather than a reset connection.
    let big = vec![b' '; 4 << 20];
    let wrong_type = app
        .client
        .post(app.url("/fk"))
        .header("content-type", "text/plain")
        .body(big.clone())
        .send()
        .await
        .expect("the 415 reaches the client");
    expect_problem(wrong_type, 415, "unsupported_media_type").await;
    let no_token = app
        .client
        .post(app.url("/robots"))
        .header("content-type", "application/xml")
        .body(vec![b' '; 900_000])
        .send()
        .await
        .expect("the 401 reaches the client");
    expect_problem(no_token, 401, "unauthorized").await;
    // The server goes on.
    assert_eq!(app.get("/healthz").await.status(), 200);
    app.stop().await;
}

#[tokio::test]
// An optimised build answers the batch within the second: the timeout is not reached.
#[cfg_attr(not(debug_assertions), ignore = "needs a debug build, where the batch takes seconds")]
async fn a_batch_whose_request_timed_out_stops_computing() {
    let dir = tempfile::tempdir().unwrap();
    let mut config = Config::with_data_dir(dir.path());
    config.request_timeout_secs = 1;
    config.max_batch = 100_000;
    config.max_json_bytes = 64 << 20;
    config.max_response_bytes = 1 << 30;
    config.batches_per_minute = 0;
    let app = spawn_app_with(config).await;
    // 100,000 FK configurations with every link frame: many seconds of work in a debug build.
    let qs: Vec<[f64; 6]> = (0..100_000)
        .map(|i| [i as f64 * 1e-5, 0.5, -0.8, 0.2, -0.4, 0.6])
        .collect();
    let started = std::time::Instant::now();
    let response = app.post_json("/fk", &json!({"qs": qs, "frames": true})).await;
    expect_problem(response, 503, "timeout").await;
    // Once its client has had the 503 the work stops between items: the batch pool's
    // permits are all free again long before the batch would have finished.
    let free = |text: &str| -> Option<(f64, f64)> {
        let value = |name: &str| {
            text.lines()
                .find(|l| l.starts_with(name) && l.contains("pool=\"batches\""))
                .and_then(|l| l.rsplit(' ').next()?.parse::<f64>().ok())
        };
        Some((value("urdfkin_pool_permits_free")?, value("urdfkin_pool_threads")?))
    };
    loop {
        let metrics = app.get("/metrics").await.text().await.unwrap();
        let (free, threads) = free(&metrics).expect("the pool gauges");
        if free == threads {
            break;
        }
        assert!(
            started.elapsed() < std::time::Duration::from_secs(4),
            "the timed-out batch still holds the pool: {free} of {threads} permits free"
        );
        tokio::time::sleep(std::time::Duration::from_millis(50)).await;
    }
    app.stop().await;
}

#[tokio::test]
async fn a_batch_finding_the_pool_full_is_refused_before_its_body_is_sent() {
    use tokio::io::AsyncWriteExt;
    let dir = tempfile::tempdir().unwrap();
    let mut config = Config::with_data_dir(dir.path());
    config.max_queued = 0;
    config.batches_per_minute = 0;
    config.max_batch = 100_000;
    config.max_json_bytes = 64 << 20;
    config.max_response_bytes = 1 << 30;
    let app = spawn_app_with(config).await;
    let gauge = |text: &str, name: &str| -> f64 {
        text.lines()
            .find(|l| l.starts_with(name) && l.contains("pool=\"batches\""))
            .and_then(|l| l.rsplit(' ').next()?.parse().ok())
            .expect("the pool gauge")
    };
    let metrics = app.get("/metrics").await.text().await.unwrap();
    let threads = gauge(&metrics, "urdfkin_pool_threads") as usize;
    // As many long batches as the pool has threads (seconds each in a debug build).
    let qs: Vec<[f64; 6]> = (0..100_000)
        .map(|i| [i as f64 * 1e-5, 0.5, -0.8, 0.2, -0.4, 0.6])
        .collect();
    let body = json!({"qs": qs, "frames": true}).to_string();
    let mut running = Vec::new();
    for _ in 0..threads {
        let request = app
            .client
            .post(app.url("/fk"))
            .header("content-type", "application/json")
            .body(body.clone());
        running.push(tokio::spawn(request.send()));
    }
    let started = std::time::Instant::now();
    while gauge(
        &app.get("/metrics").await.text().await.unwrap(),
        "urdfkin_pool_permits_free",
    ) > 0.0
    {
        assert!(
            started.elapsed() < std::time::Duration::from_secs(30),
            "the batches never filled the pool"
        );
        tokio::time::sleep(std::time::Duration::from_millis(20)).await;
    }
    // Headers announcing a batch, and no body: 503 at once, not a 408 twenty seconds on.
    let mut stream = tokio::net::TcpStream::connect(app.base.trim_start_matches("http://"))
        .await
        .unwrap();
    stream
        .write_all(b"POST /fk HTTP/1.1\r\nHost: x\r\nContent-Type: application/json\r\nContent-Length: 900000\r\n\r\n")
        .await
        .unwrap();
    let head = answer_head(&mut stream, std::time::Duration::from_secs(3)).await;
    assert!(head.starts_with("HTTP/1.1 503"), "{head}");
    assert!(head.to_ascii_lowercase().contains("retry-after: 1"), "{head}");
    // A small request is not a batch, and is answered.
    assert_eq!(
        app.post_json("/fk", &json!({"q": [0.5, 1, -0.8, 0.2, -0.4, 0.6]}))
            .await
            .status(),
        200
    );
    for request in running {
        request.abort();
    }
    app.stop().await;
}
