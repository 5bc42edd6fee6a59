//! Three replicas on one PostgreSQL behind haproxy, started by `deploy/local.sh` (the runnable
//! example of `deploy/`), used as a lab would use them.
//!
//! 1. A robot uploaded through replica 1 is served and solved by replicas 2 and 3; its
//!    deletion through replica 3 reaches the others within the documented bound.
//! 2. Replica 2 is killed (SIGKILL) under load through haproxy and started again: no
//!    request fails.
//! 3. PostgreSQL is restarted: robots in memory go on being served, and the replicas take
//!    uploads, fetches and deletions again without being restarted.
//!
//! Needs Debian's `postgresql` and `haproxy`, so it is `#[ignore]`d in a plain `cargo test`;
//! `.ci/run` installs both and runs it.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::Command;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use reqwest::Client;
use serde_json::{json, Value};

const ADMIN_TOKEN: &str = "replica-test-admin-token";
/// `--sync-interval-ms` of the replicas (their default).
const SYNC_INTERVAL: Duration = Duration::from_millis(1000);

/// The deployment in a temporary directory; stopped when dropped.
struct Deployment {
    dir: tempfile::TempDir,
    lb: String,
    replicas: Vec<String>,
}

impl Deployment {
    fn script() -> PathBuf {
        Path::new(env!("CARGO_MANIFEST_DIR")).join("deploy/local.sh")
    }

    /// `deploy/local.sh up` on free ports, with the test binary and an admin token.
    fn up() -> Deployment {
        let dir = tempfile::tempdir().unwrap();
        let token = dir.path().join("admin-token");
        std::fs::write(&token, ADMIN_TOKEN).unwrap();
        let (lb_port, pg_port) = free_ports();
        let args = format!(
            "--admin-token-file {} --uploads-per-minute 0 --batches-per-minute 0",
            token.display()
        );
        let output = Command::new(Self::script())
            .args(["up"])
            .arg(dir.path())
            .env("URDFKIN_BIN", env!("CARGO_BIN_EXE_urdfkin"))
            .env("URDFKIN_LB_PORT", lb_port.to_string())
            .env("URDFKIN_PG_PORT", pg_port.to_string())
            .env("URDFKIN_REPLICA_ARGS", args)
            .output()
            .expect("run deploy/local.sh");
        let deployment = Deployment {
            lb: format!("http://127.0.0.1:{lb_port}"),
            replicas: (1..=3).map(|i| format!("http://127.0.0.1:{}", lb_port + i)).collect(),
            dir,
        };
        assert!(
            output.status.success(),
            "deploy/local.sh up failed: {}{}\n{}",
            String::from_utf8_lossy(&output.stdout),
            String::from_utf8_lossy(&output.stderr),
            deployment.logs()
        );
        deployment
    }

    /// Another subcommand of the script.
    fn run(&self, args: &[&str]) {
        let output = Command::new(Self::script())
            .arg(args[0])
            .arg(self.dir.path())
            .args(&args[1..])
            .output()
            .unwrap();
        assert!(
            output.status.success(),
            "deploy/local.sh {args:?} failed: {}",
            String::from_utf8_lossy(&output.stderr)
        );
    }

    /// The warnings and errors the replicas logged.
    fn logs(&self) -> String {
        (1..=3)
            .map(|n| {
                let log = std::fs::read_to_string(self.dir.path().join(format!("replica-{n}.log"))).unwrap_or_default();
                let notes: Vec<&str> = log
                    .lines()
                    .filter(|l| l.contains("\"WARN\"") || l.contains("\"ERROR\""))
                    .collect();
                format!("replica {n}: {}", notes.join("\n  "))
            })
            .collect::<Vec<_>>()
            .join("\n")
    }
}

impl Drop for Deployment {
    fn drop(&mut self) {
        let _ = Command::new(Self::script()).arg("down").arg(self.dir.path()).output();
    }
}

/// A base port with the next three free, and a free port for PostgreSQL.
fn free_ports() -> (u16, u16) {
    let free = |port: u16| std::net::TcpListener::bind(("127.0.0.1", port)).is_ok();
    let mut seed = std::process::id() as u64 ^ Instant::now().elapsed().as_nanos() as u64;
    loop {
        seed = seed.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
        let base = 20_000 + (seed >> 33) as u16 % 30_000;
        if (base..base + 4).all(free) && free(base + 10) {
            return (base, base + 10);
        }
    }
}

async fn upload(client: &Client, base: &str, urdf: &[u8]) -> reqwest::Response {
    client
        .post(format!("{base}/robots"))
        .header("content-type", "application/xml")
        .body(urdf.to_vec())
        .send()
        .await
        .unwrap()
}

async fn post_json(client: &Client, url: String, body: Value) -> Value {
    let response = client.post(&url).json(&body).send().await.unwrap();
    assert_eq!(response.status(), 200, "{url}");
    response.json().await.unwrap()
}

fn matrix(value: &Value) -> Vec<f64> {
    value
        .as_array()
        .unwrap()
        .iter()
        .flat_map(|row| row.as_array().unwrap().iter().map(|x| x.as_f64().unwrap()))
        .collect()
}

/// Polls `url` until it answers `status`; the time it took.
async fn until_status(client: &Client, url: &str, status: u16, within: Duration) -> Duration {
    let started = Instant::now();
    loop {
        if let Ok(r) = client.get(url).send().await {
            if r.status() == status {
                return started.elapsed();
            }
        }
        assert!(
            started.elapsed() < within,
            "{url} did not answer {status} within {within:?}"
        );
        tokio::time::sleep(Duration::from_millis(20)).await;
    }
}

/// Polls `GET /robots` of `base` until it lists `id` (within three sync intervals); the
/// time it took.
async fn until_listed(client: &Client, base: &str, id: &str) -> Duration {
    let started = Instant::now();
    loop {
        let list: Value = client
            .get(format!("{base}/robots"))
            .send()
            .await
            .unwrap()
            .json()
            .await
            .unwrap();
        if list["robots"].as_array().unwrap().iter().any(|r| r["id"] == id) {
            return started.elapsed();
        }
        assert!(started.elapsed() < 3 * SYNC_INTERVAL, "{base} does not list {id}");
        tokio::time::sleep(Duration::from_millis(20)).await;
    }
}

fn fixture(name: &str) -> Vec<u8> {
    std::fs::read(Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures").join(name)).unwrap()
}

/// A small valid robot, distinct for each `n`.
fn small_robot(n: usize) -> Vec<u8> {
    format!(
        r#"<robot name="replica_test_{n}"><link name="a"/><link name="b"/>
           <joint name="j" type="revolute"><parent link="a"/><child link="b"/>
           <origin xyz="0 0 0.{n}"/><axis xyz="0 0 1"/>
           <limit lower="-3" upper="3" effort="1" velocity="1"/></joint></robot>"#
    )
    .into_bytes()
}

#[tokio::test(flavor = "multi_thread", worker_threads = 4)]
#[ignore = "needs PostgreSQL and haproxy (apt-get install postgresql haproxy); .ci/run installs them"]
async fn three_replicas_on_one_database_serve_as_one() {
    let deployment = Deployment::up();
    let client = Client::builder().timeout(Duration::from_secs(30)).build().unwrap();
    let [r1, r2, r3] = [0, 1, 2].map(|i| deployment.replicas[i].clone());

    // 1. Upload through replica 1, solve through 2, read back through 3.
    let ur5 = fixture("ur5_robot.urdf");
    let response = upload(&client, &r1, &ur5).await;
    assert_eq!(response.status(), 201);
    let id = response.json::<Value>().await.unwrap()["id"]
        .as_str()
        .unwrap()
        .to_string();
    let q = [0.3, -1.1, 1.4, -0.6, 1.2, 0.4];
    let fk = post_json(&client, format!("{r3}/fk"), json!({"robot": id, "q": q})).await;
    let ik = post_json(&client, format!("{r2}/ik"), json!({"robot": id, "target": fk["pose"]})).await;
    let solutions = ik["solutions"].as_array().unwrap();
    assert!(!solutions.is_empty(), "{ik}");
    let target = matrix(&fk["pose"]);
    for solution in solutions {
        // Every solution replica 2 returns reproduces the target, computed by replica 1.
        let pose = post_json(&client, format!("{r1}/fk"), json!({"robot": id, "q": solution})).await;
        let error = matrix(&pose["pose"])
            .iter()
            .zip(&target)
            .map(|(a, b)| (a - b).abs())
            .fold(0.0, f64::max);
        assert!(error < 1e-9, "solution {solution} misses the target by {error}");
    }
    let source = client.get(format!("{r3}/robots/{id}/urdf")).send().await.unwrap();
    assert_eq!(source.status(), 200);
    assert_eq!(
        source.bytes().await.unwrap()[..],
        ur5[..],
        "byte-identical through another replica"
    );
    // The same bytes through another replica are no new robot.
    assert_eq!(upload(&client, &r2, &ur5).await.status(), 200);
    // Listed by a replica that was never asked for it, once it has polled.
    let other = upload(&client, &r1, &small_robot(0)).await;
    assert_eq!(other.status(), 201);
    let other_id = other.json::<Value>().await.unwrap()["id"].as_str().unwrap().to_string();
    let listed_after = until_listed(&client, &r2, &other_id).await;
    // Deleted through replica 3: gone from 1 (which parsed it at upload) and 2 (which
    // fetched it) within the sync interval and a poll's time.
    let deleted = client
        .delete(format!("{r3}/robots/{id}"))
        .bearer_auth(ADMIN_TOKEN)
        .send()
        .await
        .unwrap();
    assert_eq!(deleted.status(), 204);
    let gone_1 = until_status(&client, &format!("{r1}/robots/{id}"), 404, 3 * SYNC_INTERVAL).await;
    let gone_2 = until_status(&client, &format!("{r2}/robots/{id}"), 404, 3 * SYNC_INTERVAL).await;
    println!(
        "replicas: an upload through replica 1 listed by replica 2 after {listed_after:?}; deletion seen by replica 1 after {gone_1:?}, by \
         replica 2 after {gone_2:?} (sync interval {SYNC_INTERVAL:?})"
    );

    // 2. Kill replica 2 under load through haproxy, then start it again.
    let response = upload(&client, &deployment.lb, &ur5).await;
    assert_eq!(response.status(), 201, "uploaded again after its deletion");
    // Every replica lists it again (its deletion and new upload are applied in order).
    for replica in &deployment.replicas {
        until_listed(&client, replica, &id).await;
    }
    let load = Load::start(&deployment.lb, &id, 8);
    tokio::time::sleep(Duration::from_secs(2)).await;
    deployment.run(&["kill-replica", "2"]);
    let killed_at = load.sent();
    tokio::time::sleep(Duration::from_secs(3)).await;
    deployment.run(&["start-replica", "2"]);
    tokio::time::sleep(Duration::from_secs(3)).await;
    let (sent, failures) = load.stop().await;
    println!(
        "replicas: {sent} requests through haproxy, replica 2 killed after {killed_at} and restarted; failures: \
         {failures:?}"
    );
    assert!(
        failures.is_empty(),
        "requests failed around the kill: {failures:?}\n{}",
        deployment.logs()
    );
    assert!(sent > 500, "too few requests to mean much: {sent}");

    // 3. Restart PostgreSQL while clients use robots the replicas hold in memory.
    for replica in &deployment.replicas {
        until_status(&client, &format!("{replica}/robots/{id}"), 200, Duration::from_secs(5)).await;
    }
    let load = Load::start(&deployment.lb, &id, 4);
    tokio::time::sleep(Duration::from_millis(500)).await;
    let restart = Instant::now();
    deployment.run(&["restart-db"]);
    let restarted_in = restart.elapsed();
    // Each replica takes an upload again, without a restart of its own.
    let mut recovered = Vec::new();
    for (n, replica) in deployment.replicas.iter().enumerate() {
        let robot = small_robot(n + 1);
        let started = Instant::now();
        loop {
            let status = upload(&client, replica, &robot).await.status().as_u16();
            if status == 201 {
                break;
            }
            assert_eq!(status, 503, "during the outage an upload is refused as unavailable");
            assert!(
                started.elapsed() < Duration::from_secs(15),
                "replica {} never recovered",
                n + 1
            );
            tokio::time::sleep(Duration::from_millis(100)).await;
        }
        recovered.push(restart.elapsed());
        until_status(&client, &format!("{replica}/readyz"), 200, Duration::from_secs(5)).await;
    }
    tokio::time::sleep(Duration::from_millis(500)).await;
    let (sent, failures) = load.stop().await;
    println!(
        "replicas: PostgreSQL restarted in {restarted_in:?}; uploads accepted again after {recovered:?}; {sent} \
         requests on robots in memory meanwhile, failures: {failures:?}"
    );
    assert!(
        failures.is_empty(),
        "robots in memory failed during the restart: {failures:?}"
    );
    // And they follow each other again: replica 1's upload is fetched by 3, 3's deletion
    // reaches 1.
    let small = small_robot(1);
    let small_id = upload(&client, &r1, &small).await.json::<Value>().await.unwrap()["id"]
        .as_str()
        .unwrap()
        .to_string();
    until_status(&client, &format!("{r3}/robots/{small_id}"), 200, Duration::from_secs(2)).await;
    let deleted = client
        .delete(format!("{r3}/robots/{small_id}"))
        .bearer_auth(ADMIN_TOKEN)
        .send()
        .await
        .unwrap();
    assert_eq!(deleted.status(), 204);
    until_status(&client, &format!("{r1}/robots/{small_id}"), 404, 3 * SYNC_INTERVAL).await;

    // 4. haproxy counts one client's uploads across the replicas (each replica alone would
    // allow its own quota): at most 60 a minute get through.
    let (mut accepted, mut refused) = (0, None);
    for n in 100..170 {
        let response = upload(&client, &deployment.lb, &small_robot(n)).await;
        match response.status().as_u16() {
            200 | 201 => accepted += 1,
            429 => {
                let retry = response.headers().get("retry-after").cloned();
                let problem: Value = response.json().await.unwrap();
                refused = Some((retry, problem));
                break;
            }
            other => panic!("upload through haproxy answered {other}"),
        }
    }
    let (retry, problem) = refused.expect("haproxy limits uploads");
    assert!(accepted <= 60, "{accepted} uploads accepted in a minute");
    assert_eq!(problem["code"], "rate_limited", "{problem}");
    assert_eq!(retry.unwrap(), "60");
    println!("replicas: haproxy refused an upload after {accepted} in the minute");
    println!("replicas: logged warnings and errors:\n{}", deployment.logs());
}

/// Clients sending FK, IK and robot lookups through haproxy, counting what fails.
struct Load {
    stop: Arc<AtomicBool>,
    sent: Arc<std::sync::atomic::AtomicU64>,
    failures: Arc<Mutex<BTreeMap<String, u64>>>,
    tasks: Vec<tokio::task::JoinHandle<()>>,
}

impl Load {
    fn start(lb: &str, robot: &str, clients: usize) -> Load {
        let stop = Arc::new(AtomicBool::new(false));
        let sent = Arc::new(std::sync::atomic::AtomicU64::new(0));
        let failures = Arc::new(Mutex::new(BTreeMap::new()));
        let tasks = (0..clients)
            .map(|c| {
                let (stop, sent, failures) = (stop.clone(), sent.clone(), failures.clone());
                let (lb, robot) = (lb.to_string(), robot.to_string());
                tokio::spawn(async move {
                    let client = Client::builder().timeout(Duration::from_secs(30)).build().unwrap();
                    let mut i = c;
                    while !stop.load(Ordering::SeqCst) {
                        i += 1;
                        let x = (i % 100) as f64 / 100.0;
                        let request = match i % 4 {
                            0 => client
                                .post(format!("{lb}/fk"))
                                .json(&json!({"q": [x, -1.0, 1.2, 0.0, x, 0.0]})),
                            1 => client
                                .post(format!("{lb}/fk"))
                                .json(&json!({"robot": robot, "q": [x, 0.5, -0.5, 0.2, 0.1, x]})),
                            2 => client.post(format!("{lb}/ik")).json(&json!({"target": {
                                "position": [0.3, 0.1 + x / 10.0, 0.4], "rpy": [3.1, 0.0, 0.2]}})),
                            _ => client.get(format!("{lb}/robots/{robot}")),
                        };
                        let outcome = match request.send().await {
                            Ok(r) if r.status().is_success() => r.bytes().await.err().map(|e| format!("body: {e}")),
                            Ok(r) => Some(format!("status {}", r.status())),
                            Err(e) => Some(format!("error: {e}")),
                        };
                        sent.fetch_add(1, Ordering::Relaxed);
                        if let Some(failure) = outcome {
                            *failures.lock().unwrap().entry(failure).or_default() += 1;
                        }
                    }
                })
            })
            .collect();
        Load {
            stop,
            sent,
            failures,
            tasks,
        }
    }

    fn sent(&self) -> u64 {
        self.sent.load(Ordering::Relaxed)
    }

    async fn stop(self) -> (u64, BTreeMap<String, u64>) {
        self.stop.store(true, Ordering::SeqCst);
        for task in self.tasks {
            task.await.unwrap();
        }
        let failures = self.failures.lock().unwrap().clone();
        (self.sent.load(Ordering::Relaxed), failures)
    }
}
