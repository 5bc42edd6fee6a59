use std::path::Path;

use reqwest::{Client, Response};
use serde_json::Value;
use tokio::net::TcpListener;
use tokio::sync::oneshot;
use tokio::task::JoinHandle;
use urdfkin::app::{self, Config};

/// A server running in this process.
pub struct TestApp {
    pub base: String,
    pub client: Client,
    shutdown: Option<oneshot::Sender<()>>,
    handle: Option<JoinHandle<()>>,
}

impl TestApp {
    pub fn url(&self, path: &str) -> String {
        format!("{}{}", self.base, path)
    }

    pub async fn post_json(&self, path: &str, body: &Value) -> Response {
        self.client
            .post(self.url(path))
            .json(body)
            .send()
            .await
            .expect("request failed")
    }

    /// A JSON body sent as written (malformed, huge, or in another encoding).
    pub async fn post_text(&self, path: &str, body: impl Into<reqwest::Body>) -> Response {
        self.client
            .post(self.url(path))
            .header("content-type", "application/json")
            .body(body)
            .send()
            .await
            .expect("request failed")
    }

    /// The status, content type and body of `path`'s answer to `body`, for answers compared
    /// to the byte.
    pub async fn answer_to(&self, path: &str, body: String) -> (u16, String, String) {
        let response = self.post_text(path, body).await;
        let content_type = response.headers()["content-type"].to_str().unwrap().to_string();
        (response.status().as_u16(), content_type, response.text().await.unwrap())
    }

    /// `body` POSTed to `path` with `Transfer-Encoding: chunked` in `pieces` chunks, each written
    /// and flushed on its own after a pause, so that the server reads them one at a time. The
    /// status and the body of the answer.
    pub async fn post_chunked(&self, path: &str, content_type: &str, body: &[u8], pieces: usize) -> (u16, String) {
        use tokio::io::{AsyncReadExt, AsyncWriteExt};
        let addr = self.base.trim_start_matches("http://");
        let mut stream = tokio::net::TcpStream::connect(addr).await.unwrap();
        let head = format!(
            "POST {path} HTTP/1.1\r\nHost: x\r\nContent-Type: {content_type}\r\nTransfer-Encoding: chunked\r\nConnection: close\r\n\r\n"
        );
        stream.write_all(head.as_bytes()).await.unwrap();
        for piece in body.chunks(body.len().div_ceil(pieces)) {
            let mut chunk = format!("{:x}\r\n", piece.len()).into_bytes();
            chunk.extend_from_slice(piece);
            chunk.extend_from_slice(b"\r\n");
            // The server may answer 413 and close before the last pieces: later writes may fail.
            if stream.write_all(&chunk).await.is_err() || stream.flush().await.is_err() {
                break;
            }
            tokio::time::sleep(std::time::Duration::from_millis(3)).await;
        }
        let _ = stream.write_all(b"0\r\n\r\n").await;
        let mut answer = Vec::new();
        let _ = stream.read_to_end(&mut answer).await;
        let answer = String::from_utf8_lossy(&answer).to_string();
        let status = answer.get(9..12).and_then(|s| s.parse().ok()).unwrap_or(0);
        let body = answer
            .split_once("\r\n\r\n")
            .map_or(String::new(), |(_, b)| b.to_string());
        (status, body)
    }

    pub async fn post_urdf(&self, urdf: impl Into<reqwest::Body>) -> Response {
        self.client
            .post(self.url("/robots"))
            .header("content-type", "application/xml")
            .body(urdf)
            .send()
            .await
            .expect("request failed")
    }

    pub async fn get(&self, path: &str) -> Response {
        self.client.get(self.url(path)).send().await.expect("request failed")
    }

    /// Stops the server and waits until it has drained.
    pub async fn stop(mut self) {
        if let Some(tx) = self.shutdown.take() {
            let _ = tx.send(());
        }
        if let Some(handle) = self.handle.take() {
            handle.await.expect("server task panicked");
        }
    }
}

/// Starts the server on an ephemeral port with `data_dir`.
pub async fn spawn_app_in(data_dir: &Path) -> TestApp {
    spawn_app_with(Config::with_data_dir(data_dir)).await
}

pub async fn spawn_app_with(config: Config) -> TestApp {
    let listener = TcpListener::bind("127.0.0.1:0").await.expect("bind");
    let addr = listener.local_addr().unwrap();
    let (tx, rx) = oneshot::channel::<()>();
    let handle = tokio::spawn(async move {
        app::serve(listener, config, async {
            let _ = rx.await;
        })
        .await
        .expect("server failed");
    });
    TestApp {
        base: format!("http://{addr}"),
        client: Client::new(),
        shutdown: Some(tx),
        handle: Some(handle),
    }
}

/// The grader token of [`spawn_app_with_grader`].
pub const GRADER_TOKEN: &str = "grader-token-for-tests-0123456789";

/// Starts the server with a fresh data directory and [`GRADER_TOKEN`] as its grader token
/// (read from a file, as an administrator configures it).
pub async fn spawn_app_with_grader() -> (TestApp, tempfile::TempDir) {
    let dir = tempfile::tempdir().unwrap();
    let token_file = dir.path().join("grader.token");
    std::fs::write(&token_file, format!("{GRADER_TOKEN}\n")).unwrap();
    let mut config = Config::with_data_dir(dir.path().join("data"));
    config.grader_token_file = Some(token_file);
    (spawn_app_with(config).await, dir)
}

/// Starts the server with a fresh temporary data directory (kept alive by the returned guard).
pub async fn spawn_app() -> (TestApp, tempfile::TempDir) {
    let dir = tempfile::tempdir().unwrap();
    (spawn_app_in(dir.path()).await, dir)
}

pub fn fixture(name: &str) -> String {
    std::fs::read_to_string(format!("{}/tests/fixtures/{name}", env!("CARGO_MANIFEST_DIR"))).unwrap()
}

/// Asserts a problem document with `status` and `code`, and returns it.
pub async fn expect_problem(response: Response, status: u16, code: &str) -> Value {
    assert_eq!(response.status().as_u16(), status, "status for expected code {code}");
    let content_type = response
        .headers()
        .get("content-type")
        .map(|v| v.to_str().unwrap().to_string());
    assert_eq!(content_type.as_deref(), Some("application/problem+json"));
    let body: Value = response.json().await.unwrap();
    assert_eq!(body["status"], status);
    assert_eq!(body["code"], code, "{body}");
    assert_eq!(body["type"], format!("/problems/{code}"));
    assert!(body["title"].is_string());
    let detail = body["detail"].as_str().unwrap();
    assert!(!detail.is_empty() && detail.len() < 600, "{detail}");
    body
}

/// A 4×4 from JSON rows.
pub fn matrix(value: &Value) -> [[f64; 4]; 4] {
    let mut m = [[0.0; 4]; 4];
    for (r, row) in m.iter_mut().enumerate() {
        for (c, v) in row.iter_mut().enumerate() {
            *v = value[r][c].as_f64().unwrap();
        }
    }
    m
}

pub fn max_abs_diff(a: &[[f64; 4]; 4], b: &[[f64; 4]; 4]) -> f64 {
    let mut worst: f64 = 0.0;
    for r in 0..4 {
        for c in 0..4 {
            worst = worst.max((a[r][c] - b[r][c]).abs());
        }
    }
    worst
}

/// A small deterministic generator for test configurations.
pub struct Lcg(pub u64);

impl Lcg {
    pub fn next_f64(&mut self) -> f64 {
        self.0 = self
            .0
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        (self.0 >> 11) as f64 / (1u64 << 53) as f64
    }

    pub fn uniform(&mut self, lo: f64, hi: f64) -> f64 {
        lo + (hi - lo) * self.next_f64()
    }
}

/// The server binary in its own process (so that a crash shows as one), killed when dropped.
pub struct BinaryServer {
    pub child: std::process::Child,
    pub base: String,
}

impl Drop for BinaryServer {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

/// Starts `command` (the binary with its flags, `--addr 127.0.0.1:0` among them) and waits
/// until its log says where it listens.
pub fn start_binary_with(mut command: std::process::Command) -> BinaryServer {
    use std::io::{BufRead, BufReader};
    let mut child = command
        .env("RUST_LOG", "info")
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::null())
        .spawn()
        .expect("start the server binary");
    let stdout = child.stdout.take().unwrap();
    let mut lines = BufReader::new(stdout).lines();
    let addr = loop {
        let line = lines.next().expect("server exited before listening").unwrap();
        if let Some(rest) = line.split("addr=").nth(1) {
            if line.contains("listening") {
                break rest.split_whitespace().next().unwrap().to_string();
            }
        }
    };
    // Keep draining the log so the server never blocks on a full pipe.
    std::thread::spawn(move || for _ in lines {});
    BinaryServer {
        child,
        base: format!("http://{addr}"),
    }
}
