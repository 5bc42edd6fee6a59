//! A load generator against the real binary in its own process: clients that each send one
//! kind of request in a loop, every answer checked against the statuses that request may
//! get, latencies kept per route, and the server's resident memory sampled.
//!
//! Used by the load test (`tests/load`, a mixed minute) and the load bench (`benches/load.rs`,
//! release build, for the figures in the README).

#![allow(dead_code)]

use std::collections::BTreeMap;
use std::io::{BufRead, BufReader};
use std::process::{Child, Command, Stdio};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use serde_json::{json, Value};
use tokio::io::{AsyncReadExt, AsyncWriteExt};

/// The grader token the server under load is started with (for `DELETE`).
pub const GRADER_TOKEN: &str = "load-generator-grader-token-0123456789";

/// The server binary in its own process, killed when dropped.
pub struct Server {
    child: Child,
    pub base: String,
    pub addr: String,
    _data: tempfile::TempDir,
}

impl Drop for Server {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

impl Server {
    /// Starts `binary` on an ephemeral port with a fresh data directory and `args`.
    pub fn start(binary: &str, args: &[&str]) -> Server {
        let data = tempfile::tempdir().expect("a temporary data directory");
        let mut child = Command::new(binary)
            .args(["--addr", "127.0.0.1:0", "--data-dir"])
            .arg(data.path())
            .args(args)
            .env("URDFKIN_GRADER_TOKEN", GRADER_TOKEN)
            .env("RUST_LOG", "warn,urdfkin=info")
            // glibc gives threads new arenas up to 8 per core, each keeping what was freed in
            // it: with the batch threads that come and go, resident memory then creeps up for
            // minutes by chance, not by a leak (the same binary grew 2.5% and 16% in two
            // runs). Two arenas let the memory check see leaks rather than that.
            .env("MALLOC_ARENA_MAX", "2")
            .stdout(Stdio::piped())
            .stderr(Stdio::null())
            .spawn()
            .expect("start the server binary");
        let stdout = child.stdout.take().expect("the server's stdout");
        let mut lines = BufReader::new(stdout).lines();
        let addr = loop {
            let line = lines
                .next()
                .expect("the server exited before listening")
                .expect("a log line");
            if line.contains("listening") {
                if let Some(rest) = line.split("addr=").nth(1) {
                    break rest.split_whitespace().next().expect("an address").to_string();
                }
            }
        };
        // Keep draining the log so the server never blocks on a full pipe.
        std::thread::spawn(move || for _ in lines {});
        Server {
            child,
            base: format!("http://{addr}"),
            addr,
            _data: data,
        }
    }

    /// The server's resident set size, in KiB (Linux), or 0 where unknown.
    pub fn rss_kib(&self) -> u64 {
        let status = std::fs::read_to_string(format!("/proc/{}/status", self.child.id())).unwrap_or_default();
        status
            .lines()
            .find_map(|l| l.strip_prefix("VmRSS:"))
            .and_then(|v| v.split_whitespace().next()?.parse().ok())
            .unwrap_or(0)
    }

    /// The bytes the server's allocator has handed out and not had back, from its `/metrics`
    /// (`urdfkin_heap_in_use_bytes`), or `None` where the server does not report it.
    pub async fn heap_in_use_bytes(&self) -> Option<u64> {
        let mut bytes = None;
        // Twice: a scrape folds the latency samples kept since the last one, after it has read
        // the gauge, so the second reading is of the folded state.
        for _ in 0..2 {
            let text = reqwest::get(format!("{}/metrics", self.base))
                .await
                .ok()?
                .text()
                .await
                .ok()?;
            bytes = text
                .lines()
                .find_map(|l| l.strip_prefix("urdfkin_heap_in_use_bytes "))
                .and_then(|v| v.trim().parse::<f64>().ok())
                .map(|v| v as u64);
        }
        bytes
    }

    /// Whether the process is still running.
    pub fn alive(&mut self) -> bool {
        matches!(self.child.try_wait(), Ok(None))
    }
}

/// Latencies and unexpected answers of one route.
#[derive(Default)]
pub struct RouteStats {
    pub latencies_us: Vec<u64>,
    /// Answers with an expected status other than the first one listed (e.g. 503 `busy`).
    pub expected_other: BTreeMap<u16, u64>,
    pub unexpected: u64,
    pub first_unexpected: Vec<String>,
}

impl RouteStats {
    /// The `p`-th percentile latency in milliseconds.
    pub fn percentile_ms(&self, p: f64) -> f64 {
        if self.latencies_us.is_empty() {
            return f64::NAN;
        }
        let mut sorted = self.latencies_us.clone();
        sorted.sort_unstable();
        let rank = ((p / 100.0) * sorted.len() as f64).ceil() as usize;
        sorted[rank.clamp(1, sorted.len()) - 1] as f64 / 1000.0
    }
}

/// Every route's statistics, shared by the clients.
#[derive(Default, Clone)]
pub struct Recorder(Arc<Mutex<BTreeMap<String, RouteStats>>>);

impl Recorder {
    fn record(&self, route: &str, elapsed: Duration, status: u16, expected: &[u16], detail: impl FnOnce() -> String) {
        let mut all = self.0.lock().unwrap();
        let stats = all.entry(route.to_string()).or_default();
        stats.latencies_us.push(elapsed.as_micros() as u64);
        if expected.first() == Some(&status) {
            return;
        }
        if expected.contains(&status) {
            *stats.expected_other.entry(status).or_default() += 1;
        } else {
            stats.unexpected += 1;
            if stats.first_unexpected.len() < 5 {
                stats.first_unexpected.push(format!("{status}: {}", detail()));
            }
        }
    }

    fn failed(&self, route: &str, error: String) {
        let mut all = self.0.lock().unwrap();
        let stats = all.entry(route.to_string()).or_default();
        stats.unexpected += 1;
        if stats.first_unexpected.len() < 5 {
            stats.first_unexpected.push(error);
        }
    }

    /// Total unexpected answers, all routes.
    pub fn unexpected(&self) -> u64 {
        self.0.lock().unwrap().values().map(|s| s.unexpected).sum()
    }

    /// Requests answered since the last [`Recorder::reset_latencies`], all routes.
    pub fn requests(&self) -> u64 {
        self.0
            .lock()
            .unwrap()
            .values()
            .map(|s| s.latencies_us.len() as u64)
            .sum()
    }

    /// Forgets the latencies so far (after the warm-up), keeping the unexpected answers.
    pub fn reset_latencies(&self) {
        for stats in self.0.lock().unwrap().values_mut() {
            stats.latencies_us.clear();
        }
    }

    /// A table of requests, p50, p99 and max per route, and what was unexpected.
    pub fn report(&self, seconds: f64) -> String {
        let all = self.0.lock().unwrap();
        let mut out = format!(
            "{:<28} {:>8} {:>8} {:>9} {:>9} {:>9}  other expected / unexpected\n",
            "route", "requests", "per s", "p50 ms", "p99 ms", "max ms"
        );
        for (route, s) in all.iter() {
            out.push_str(&format!(
                "{:<28} {:>8} {:>8.1} {:>9.2} {:>9.2} {:>9.2}  {:?} / {}\n",
                route,
                s.latencies_us.len(),
                s.latencies_us.len() as f64 / seconds,
                s.percentile_ms(50.0),
                s.percentile_ms(99.0),
                s.percentile_ms(100.0),
                s.expected_other,
                s.unexpected
            ));
            for e in &s.first_unexpected {
                out.push_str(&format!("    unexpected: {e}\n"));
            }
        }
        out
    }
}

/// One request a client repeats, and the statuses it may get (the first is the usual one).
#[derive(Clone)]
pub struct Call {
    pub route: &'static str,
    pub method: reqwest::Method,
    pub path: String,
    pub content_type: Option<&'static str>,
    pub body: Vec<u8>,
    pub token: bool,
    pub expected: Vec<u16>,
}

impl Call {
    pub fn get(route: &'static str, path: &str) -> Call {
        Call {
            route,
            method: reqwest::Method::GET,
            path: path.to_string(),
            content_type: None,
            body: Vec::new(),
            token: false,
            expected: vec![200],
        }
    }

    pub fn json(route: &'static str, path: &str, body: &Value, expected: &[u16]) -> Call {
        Call {
            route,
            method: reqwest::Method::POST,
            path: path.to_string(),
            content_type: Some("application/json"),
            body: serde_json::to_vec(body).unwrap(),
            token: false,
            expected: expected.to_vec(),
        }
    }

    pub fn raw(route: &'static str, path: &str, content_type: &'static str, body: &[u8], expected: &[u16]) -> Call {
        Call {
            route,
            method: reqwest::Method::POST,
            path: path.to_string(),
            content_type: Some(content_type),
            body: body.to_vec(),
            token: false,
            expected: expected.to_vec(),
        }
    }
}

/// Sends `call` once and records its answer; the answer's body when it came.
pub async fn send(client: &reqwest::Client, base: &str, call: &Call, recorder: &Recorder) -> Option<axum::body::Bytes> {
    let mut request = client.request(call.method.clone(), format!("{base}{}", call.path));
    if let Some(ct) = call.content_type {
        request = request.header("content-type", ct).body(call.body.clone());
    }
    if call.token {
        request = request.bearer_auth(GRADER_TOKEN);
    }
    let started = Instant::now();
    match request.send().await {
        Ok(response) => {
            let status = response.status().as_u16();
            let body = response.bytes().await;
            let elapsed = started.elapsed();
            match body {
                Ok(body) => {
                    recorder.record(call.route, elapsed, status, &call.expected, || {
                        String::from_utf8_lossy(&body[..body.len().min(300)]).into_owned()
                    });
                    Some(body)
                }
                Err(e) => {
                    recorder.failed(call.route, format!("reading the body: {e}"));
                    None
                }
            }
        }
        Err(e) => {
            // With its causes: "error sending request" alone does not say what happened.
            let mut text = format!("sending: {e}");
            let mut source = std::error::Error::source(&e);
            while let Some(cause) = source {
                text.push_str(&format!(": {cause}"));
                source = cause.source();
            }
            recorder.failed(call.route, text);
            None
        }
    }
}

/// Repeats `calls` in turn until `until`, pausing `pause` between requests.
pub async fn client_loop(base: String, calls: Vec<Call>, pause: Duration, until: Instant, recorder: Recorder) {
    let client = reqwest::Client::builder()
        .timeout(Duration::from_secs(60))
        // Closed well before the server's idle timeout (2 s in the mixed scenario): a
        // connection the server is closing as it is reused fails the request, which would
        // be this client's race, not the server's error.
        .pool_idle_timeout(Duration::from_millis(1000))
        .build()
        .unwrap();
    let mut i = 0;
    while Instant::now() < until {
        send(&client, &base, &calls[i % calls.len()], &recorder).await;
        i += 1;
        if !pause.is_zero() {
            tokio::time::sleep(pause).await;
        }
    }
}

/// Uploads a new robot and deletes it, in a loop: the registry grows and shrinks.
pub async fn upload_delete_loop(base: String, pause: Duration, until: Instant, recorder: Recorder, salt: u64) {
    let client = reqwest::Client::new();
    let mut n = 0u64;
    while Instant::now() < until {
        let urdf = distinct_urdf(salt * 1_000_000 + n);
        let upload = Call::raw("POST /robots", "/robots", "application/xml", urdf.as_bytes(), &[201]);
        if let Some(body) = send(&client, &base, &upload, &recorder).await {
            if let Some(id) = serde_json::from_slice::<Value>(&body)
                .ok()
                .and_then(|v| v["id"].as_str().map(str::to_string))
            {
                let mut delete = Call::get("DELETE /robots/{id}", &format!("/robots/{id}"));
                delete.method = reqwest::Method::DELETE;
                delete.token = true;
                delete.expected = vec![204];
                send(&client, &base, &delete, &recorder).await;
            }
        }
        n += 1;
        tokio::time::sleep(pause).await;
    }
}

/// Connections that send a request's headers a byte at a time, slower than the header
/// timeout allows: each should be closed by the server, and is then reopened. Returns how
/// many the server closed.
pub async fn slowloris_loop(addr: String, byte_every: Duration, until: Instant) -> u64 {
    let mut closed = 0;
    while Instant::now() < until {
        let Ok(mut stream) = tokio::net::TcpStream::connect(&addr).await else {
            tokio::time::sleep(Duration::from_millis(100)).await;
            continue;
        };
        let _ = stream.write_all(b"GET /healthz HTTP/1.1\r\nHost: x\r\n").await;
        let mut buf = [0u8; 256];
        loop {
            if Instant::now() >= until {
                return closed;
            }
            match tokio::time::timeout(byte_every, stream.read(&mut buf)).await {
                // The server closed it (or answered 408 and closed): expected.
                Ok(Ok(0)) | Ok(Err(_)) => {
                    closed += 1;
                    break;
                }
                Ok(Ok(_)) => {}
                Err(_) => {
                    if stream.write_all(b"X").await.is_err() {
                        closed += 1;
                        break;
                    }
                }
            }
        }
    }
    closed
}

/// A small valid robot, different for every `n` (so every upload is new).
pub fn distinct_urdf(n: u64) -> String {
    format!(
        r#"<robot name="load-{n}">
  <link name="base"/><link name="arm"/><link name="tool"/>
  <joint name="j1" type="revolute"><parent link="base"/><child link="arm"/>
    <origin xyz="0 0 0.{n}"/><axis xyz="0 0 1"/><limit lower="-3" upper="3" effort="1" velocity="1"/></joint>
  <joint name="j2" type="revolute"><parent link="arm"/><child link="tool"/>
    <origin xyz="0.5 0 0"/><axis xyz="0 1 0"/><limit lower="-3" upper="3" effort="1" velocity="1"/></joint>
</robot>"#
    )
}

/// A pseudo-random stream (SplitMix64), so every run draws the same configurations.
pub struct Draws(pub u64);

impl Draws {
    pub fn next_f64(&mut self) -> f64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        ((z ^ (z >> 31)) >> 11) as f64 / (1u64 << 53) as f64
    }

    /// `count` configurations of the course robot, each joint in [-2.5, 2.5] rad.
    pub fn configurations(&mut self, count: usize) -> Vec<Vec<f64>> {
        (0..count)
            .map(|_| (0..6).map(|_| self.next_f64() * 5.0 - 2.5).collect())
            .collect()
    }
}

/// IK targets of the course robot: the poses of `count` configurations, asked of the
/// server's own FK.
pub async fn targets(base: &str, count: usize, seed: u64) -> Vec<Value> {
    let qs = Draws(seed).configurations(count);
    let answer: Value = reqwest::Client::new()
        .post(format!("{base}/fk"))
        .json(&json!({ "qs": qs }))
        .send()
        .await
        .expect("FK of the targets")
        .json()
        .await
        .expect("FK's answer");
    answer["poses"]
        .as_array()
        .expect("poses")
        .iter()
        .map(|p| json!({ "position": p["position"], "rpy": p["rpy"] }))
        .collect()
}

/// Requests a client gets wrong, each with the status it must get.
pub fn bad_requests() -> Vec<Call> {
    let bad =
        |body: &str, expected: u16| Call::raw("bad requests", "/fk", "application/json", body.as_bytes(), &[expected]);
    vec![
        bad("{\"q\":[0,0,0", 400),
        bad("{\"q\":[0,0,0,0,0]}", 422),
        bad("{\"q\":[0,0,0,0,0,0],\"robot\":\"nope\"}", 404),
        bad("{\"qs\":[[0,0,0,0,0,0]],\"q\":[0,0,0,0,0,0]}", 422),
        bad("{\"q\":[1e999,0,0,0,0,0]}", 422),
        Call::raw("bad requests", "/fk", "text/plain", b"q=0", &[415]),
        Call::raw(
            "bad requests",
            "/robots",
            "application/xml",
            b"<robot name='x'><link name='a'/>",
            &[400, 422],
        ),
        Call::raw(
            "bad requests",
            "/robots",
            "application/xml",
            b"<!DOCTYPE r [<!ENTITY a 'aaaa'>]><robot/>",
            &[400, 422],
        ),
        Call::get("bad requests", "/robots/0000000000000000"),
        Call::json(
            "bad requests",
            "/ik",
            &json!({"target": {"position": [9, 9, 9], "rpy": [0, 0, 0]}}),
            &[200],
        ),
    ]
    .into_iter()
    .map(|mut c| {
        if c.path == "/robots/0000000000000000" {
            c.expected = vec![404];
        }
        c
    })
    .collect()
}

/// What a run found.
pub struct Outcome {
    pub report: String,
    pub unexpected: u64,
    pub rss_after_warm_up_kib: u64,
    pub rss_at_end_kib: u64,
    /// The server's heap in use at the same two quiet moments (see
    /// [`Server::heap_in_use_bytes`]).
    pub heap_after_warm_up_bytes: Option<u64>,
    pub heap_at_end_bytes: Option<u64>,
    /// Requests answered in the measured run (after the warm-up).
    pub requests: u64,
    pub slowloris_closed: u64,
    pub alive: bool,
}

/// The scenarios.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Scenario {
    /// 8 clients sending 10,000-target IK batches, while probes time `/healthz` and single
    /// FK and IK.
    Batches,
    /// Everything at once: single FK and IK, batches, uploads and deletes, bad requests and
    /// slowloris connections.
    Mixed,
}

/// Runs `scenario` against `binary` for `warm_up` then `duration`.
pub async fn run(binary: &str, scenario: Scenario, warm_up: Duration, duration: Duration) -> Outcome {
    let args: &[&str] = match scenario {
        Scenario::Batches => &["--batches-per-minute", "0"],
        Scenario::Mixed => &[
            "--uploads-per-minute",
            "0",
            "--batches-per-minute",
            "0",
            "--header-timeout-secs",
            "2",
            "--body-timeout-secs",
            "2",
        ],
    };
    let mut server = Server::start(binary, args);
    let base = server.base.clone();
    let recorder = Recorder::default();
    // The batch clients stand for other machines: they run on a thread of their own, at a
    // lower priority, so that reading their megabytes of answers does not delay the probes
    // in this process (a probe's latency is then the server's, not this generator's).
    let heavy_clients = tokio::runtime::Builder::new_multi_thread()
        .worker_threads(1)
        .thread_name("batch-clients")
        .on_thread_start(|| {
            #[cfg(target_os = "linux")]
            let _ = rustix::process::nice(10);
        })
        .enable_all()
        .build()
        .expect("a runtime for the batch clients");
    let q = json!({"q": [0.5, 1.0, -0.8, 0.2, -0.4, 0.6]});
    let target = json!({"target": {"position": [1.0555, 0.3742, 0.7578], "rpy": [1.3053, -0.9546, 1.0897]}});
    let probes = [
        Call::get("GET /healthz", "/healthz"),
        Call::json("POST /fk (one q)", "/fk", &q, &[200]),
        Call::json("POST /ik (one target)", "/ik", &target, &[200]),
    ];
    let (ik_batch, fk_batch) = match scenario {
        Scenario::Batches => (json!({ "targets": targets(&base, 10_000, 1).await }), Value::Null),
        Scenario::Mixed => (
            json!({ "targets": targets(&base, 1_000, 2).await }),
            json!({ "qs": Draws(3).configurations(1_000) }),
        ),
    };
    // Two phases, the warm-up then the measured run, each ending once every client has had
    // its last answer: memory is compared at those two quiet moments, not while batches
    // happen to be in flight.
    let mut rss_after_warm_up_kib = 0;
    let mut heap_after_warm_up_bytes = None;
    let mut slowloris_closed = 0;
    for (phase, length) in [warm_up, duration].into_iter().enumerate() {
        let until = Instant::now() + length;
        let mut tasks = Vec::new();
        let mut slowloris = Vec::new();
        let spawn_loop = |calls: Vec<Call>, pause: Duration| {
            tokio::spawn(client_loop(base.clone(), calls, pause, until, recorder.clone()))
        };
        let spawn_heavy = |calls: Vec<Call>| {
            heavy_clients.spawn(client_loop(
                base.clone(),
                calls,
                Duration::ZERO,
                until,
                recorder.clone(),
            ))
        };
        match scenario {
            Scenario::Batches => {
                for _ in 0..8 {
                    tasks.push(spawn_heavy(vec![Call::json(
                        "POST /ik (10,000 targets)",
                        "/ik",
                        &ik_batch,
                        &[200, 503],
                    )]));
                }
                for probe in &probes {
                    tasks.push(spawn_loop(vec![probe.clone()], Duration::from_millis(5)));
                }
            }
            Scenario::Mixed => {
                for probe in &probes {
                    for _ in 0..3 {
                        tasks.push(spawn_loop(vec![probe.clone()], Duration::from_millis(2)));
                    }
                }
                for _ in 0..2 {
                    tasks.push(spawn_heavy(vec![Call::json(
                        "POST /fk (1,000 qs)",
                        "/fk",
                        &fk_batch,
                        &[200, 503],
                    )]));
                    tasks.push(spawn_heavy(vec![Call::json(
                        "POST /ik (1,000 targets)",
                        "/ik",
                        &ik_batch,
                        &[200, 503],
                    )]));
                    tasks.push(spawn_loop(bad_requests(), Duration::from_millis(5)));
                }
                tasks.push(spawn_loop(
                    vec![Call::get("GET /robots", "/robots?limit=100")],
                    Duration::from_millis(20),
                ));
                for salt in 1..=2 {
                    tasks.push(tokio::spawn(upload_delete_loop(
                        base.clone(),
                        Duration::from_millis(10),
                        until,
                        recorder.clone(),
                        salt + 2 * phase as u64,
                    )));
                }
                for _ in 0..16 {
                    slowloris.push(tokio::spawn(slowloris_loop(
                        server.addr.clone(),
                        Duration::from_millis(500),
                        until,
                    )));
                }
            }
        }
        for task in tasks {
            let _ = task.await;
        }
        for task in slowloris {
            slowloris_closed += task.await.unwrap_or(0);
        }
        if phase == 0 {
            recorder.reset_latencies();
            rss_after_warm_up_kib = server.rss_kib();
            heap_after_warm_up_bytes = server.heap_in_use_bytes().await;
        }
    }
    let rss_at_end_kib = server.rss_kib();
    let heap_at_end_bytes = server.heap_in_use_bytes().await;
    let requests = recorder.requests();
    // The server must still answer once the load is gone.
    let healthz = reqwest::get(format!("{base}/healthz"))
        .await
        .map(|r| r.status().as_u16())
        .unwrap_or(0);
    if healthz != 200 {
        recorder.failed("GET /healthz (after)", format!("answered {healthz}"));
    }
    // (A runtime may not be dropped inside another; its clients have all finished.)
    heavy_clients.shutdown_background();
    Outcome {
        report: recorder.report(duration.as_secs_f64()),
        unexpected: recorder.unexpected(),
        rss_after_warm_up_kib,
        rss_at_end_kib,
        heap_after_warm_up_bytes,
        heap_at_end_bytes,
        requests,
        slowloris_closed,
        alive: server.alive(),
    }
}
