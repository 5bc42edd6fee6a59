//! Crash test of the stores: `kill -9` of the real binary while uploads are being written
//! must never lose an acknowledged robot, nor leave a half-written one behind. The directory
//! store is tested below step by step; the PostgreSQL store
//! (`uploads_to_postgres_survive_kill_9`, which needs PostgreSQL) goes through the same
//! procedure with the database in place of the directory: what is checked on disk is checked
//! through the API instead (every robot listed is served with bytes some client sent, under
//! their content id).
//!
//! Procedure (`uploads_survive_kill_9_at_random_moments`):
//!
//! 1. Start the binary (`CARGO_BIN_EXE_urdfkin --addr 127.0.0.1:0 --uploads-per-minute 0`) on
//!    a fresh temporary data directory and read the listening address from its log.
//! 2. Four client tasks upload distinct, valid URDFs without pause (`POST /robots`,
//!    `application/xml`): serial chains of 2 to 6 links with a unique robot name and
//!    pseudo-random origins, padded to between ~1 KiB and ~200 KiB (log-uniform; 1 to 16 KiB
//!    once 3 MiB were sent, since every start loads the whole store) either with comments or
//!    with up to 200 fixed links, so that some writes take a while. Every upload
//!    answered 2xx is recorded with its exact bytes and the id it was given. Connection errors
//!    and resets around a kill are expected; a failed upload is sometimes retried with the
//!    same bytes (which may then answer `200`: it was stored before the kill, unacknowledged).
//! 3. After a random delay (5–150 ms, seeded xorshift; `CRASH_SEED` overrides the seed) the
//!    server is killed with SIGKILL (`Child::kill`) and restarted on the same data directory;
//!    40 kills in all. At each restart, before the clients see the new address, the data
//!    directory must hold no temporary file (`.*.tmp` are removed at start) and only complete
//!    `<id>.urdf` files, and every upload acknowledged so far must be listed.
//! 4. After the last kill the clients stop and the server is started once more. Then: every
//!    acknowledged upload is served (`GET /robots/{id}`: 200, same name) with byte-identical
//!    source (`GET /robots/{id}/urdf`), and its file `<id>.urdf` in the data directory is
//!    byte-identical too; the directory holds nothing but `<id>.urdf` files, each named by the
//!    SHA-256 of its bytes and identical to bytes some client sent; `GET /robots` lists
//!    exactly those files (so every file on disk loads); every listed robot answers `POST /fk`.
//!
//! Note that SIGKILL does not lose data already in the page cache, so this exercises the
//! write-temp-then-rename protocol and the cleanup at start, not the fsyncs (which only matter
//! for a power loss or a kernel crash).

use std::collections::{BTreeMap, BTreeSet, HashMap};
use std::io::{BufRead, BufReader};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::sync::atomic::{AtomicBool, AtomicU64, AtomicUsize, Ordering};
use std::sync::{Arc, Mutex, RwLock};
use std::time::{Duration, Instant};

use reqwest::Client;
use serde_json::{json, Value};
use sha2::{Digest, Sha256};

const KILLS: usize = 40;
const CLIENTS: usize = 4;
const DEFAULT_SEED: u64 = 0x5EED_C0FF_EE15_BAD5;
/// Bytes sent with sizes up to 200 KiB; beyond, uploads are 1 to 16 KiB. Every start loads
/// the whole store, which a debug build does at a few MB/s: without a bound the starts alone
/// would take most of a minute.
const LARGE_BUDGET: u64 = 3 << 20;

/// xorshift64*: small, seeded, good enough to pick delays and shapes.
#[derive(Clone)]
struct Rng(u64);

impl Rng {
    fn new(seed: u64) -> Rng {
        Rng(seed.max(1))
    }
    fn next(&mut self) -> u64 {
        let mut x = self.0;
        x ^= x >> 12;
        x ^= x << 25;
        x ^= x >> 27;
        self.0 = x;
        x.wrapping_mul(0x2545_F491_4F6C_DD1D)
    }
    /// Uniform in `lo..=hi`.
    fn range(&mut self, lo: u64, hi: u64) -> u64 {
        lo + self.next() % (hi - lo + 1)
    }
    /// Uniform in `[0, 1)`.
    fn unit(&mut self) -> f64 {
        (self.next() >> 11) as f64 / (1u64 << 53) as f64
    }
    fn coord(&mut self) -> f64 {
        (self.unit() - 0.5) * 0.8
    }
}

/// The store's content id: the first 16 hex digits of the SHA-256 of the bytes.
fn content_id(bytes: &[u8]) -> String {
    hex::encode(&Sha256::digest(bytes)[..8])
}

/// A valid URDF named `name`: a serial chain of 2 to 6 links, padded to about `target` bytes
/// with comments or (when `fixed_padding`) with fixed leaf links off the base.
fn urdf(name: &str, rng: &mut Rng, target: usize) -> String {
    let links = rng.range(2, 6) as usize;
    let fixed_padding = rng.next().is_multiple_of(2);
    let mut s = String::with_capacity(target + 1024);
    s.push_str(&format!("<?xml version=\"1.0\"?>\n<robot name=\"{name}\">\n"));
    for i in 0..links {
        s.push_str(&format!(
            "  <link name=\"l{i}\"><inertial><mass value=\"{:.4}\"/><origin xyz=\"0 0 {:.4}\"/>\
             <inertia ixx=\"0.01\" ixy=\"0\" ixz=\"0\" iyy=\"0.01\" iyz=\"0\" izz=\"0.01\"/></inertial></link>\n",
            0.5 + rng.unit() * 3.0,
            rng.unit() * 0.2
        ));
    }
    for i in 1..links {
        let axis = ["1 0 0", "0 1 0", "0 0 1"][(rng.next() % 3) as usize];
        s.push_str(&format!(
            "  <joint name=\"j{i}\" type=\"revolute\"><parent link=\"l{}\"/><child link=\"l{i}\"/>\
             <origin xyz=\"{:.5} {:.5} {:.5}\" rpy=\"{:.5} {:.5} {:.5}\"/><axis xyz=\"{axis}\"/>\
             <limit lower=\"-3.1\" upper=\"3.1\" effort=\"10\" velocity=\"2\"/></joint>\n",
            i - 1,
            rng.coord(),
            rng.coord(),
            0.1 + rng.unit() * 0.4,
            rng.coord(),
            rng.coord(),
            rng.coord()
        ));
    }
    let mut k = 0;
    // Up to 200 fixed links (about 25 KiB: each costs the server far more to load than a
    // comment does, and a debug build must still store many uploads between kills);
    // comments fill the rest.
    while s.len() + 16 < target {
        if fixed_padding && k < 200 {
            s.push_str(&format!(
                "  <link name=\"pad{k}\"/><joint name=\"padj{k}\" type=\"fixed\"><parent link=\"l0\"/>\
                 <child link=\"pad{k}\"/><origin xyz=\"{:.6} {:.6} {:.6}\"/></joint>\n",
                rng.coord(),
                rng.coord(),
                rng.coord()
            ));
            k += 1;
        } else {
            let n = (target - s.len()).clamp(16, 4096) - 10;
            let pad: String = (0..n)
                .map(|j| (b'a' + ((j as u64 + rng.next() % 7) % 26) as u8) as char)
                .collect();
            s.push_str(&format!("<!-- {pad} -->\n"));
        }
    }
    s.push_str("</robot>\n");
    s
}

/// One run of the binary.
struct Server {
    child: Child,
    base: String,
    /// Its log lines that are worth reporting (warnings about the store).
    notes: Arc<Mutex<Vec<String>>>,
}

impl Drop for Server {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

/// Where the server under test keeps its robots.
#[derive(Clone)]
enum Storage {
    Directory(PathBuf),
    Database(String),
}

impl Storage {
    fn dir(&self) -> Option<&Path> {
        match self {
            Storage::Directory(dir) => Some(dir),
            Storage::Database(_) => None,
        }
    }
}

/// Starts the binary on `storage` and waits until it listens (blocking).
fn start(storage: &Storage) -> Server {
    let mut command = Command::new(env!("CARGO_BIN_EXE_urdfkin"));
    command.args(["--addr", "127.0.0.1:0", "--uploads-per-minute", "0"]);
    match storage {
        Storage::Directory(dir) => command.arg("--data-dir").arg(dir),
        Storage::Database(url) => command.env("URDFKIN_DATABASE_URL", url),
    };
    let mut child = command
        .env("RUST_LOG", "info")
        .env("URDFKIN_LOG_FORMAT", "text")
        .stdout(Stdio::piped())
        .stderr(Stdio::inherit())
        .spawn()
        .expect("start the server binary");
    let stdout = child.stdout.take().unwrap();
    let mut lines = BufReader::new(stdout).lines();
    let notes = Arc::new(Mutex::new(Vec::new()));
    let keep = |line: &str| line.contains("WARN") || line.contains("ERROR");
    let addr = loop {
        let line = match lines.next() {
            Some(Ok(line)) => line,
            _ => panic!("server exited before listening: {:?}", child.try_wait()),
        };
        if keep(&line) {
            notes.lock().unwrap().push(line.clone());
        }
        if line.contains("listening") {
            if let Some(rest) = line.split("addr=").nth(1) {
                break rest.split_whitespace().next().unwrap().to_string();
            }
        }
    };
    // Keep draining the log so the server never blocks on a full pipe.
    let sink = notes.clone();
    std::thread::spawn(move || {
        for line in lines.map_while(Result::ok) {
            if keep(&line) {
                sink.lock().unwrap().push(line);
            }
        }
    });
    Server {
        child,
        base: format!("http://{addr}"),
        notes,
    }
}

async fn start_async(storage: &Storage) -> Server {
    let storage = storage.clone();
    tokio::task::spawn_blocking(move || start(&storage)).await.unwrap()
}

/// An upload answered 2xx.
#[derive(Clone)]
struct Ack {
    id: String,
    name: String,
    bytes: Arc<Vec<u8>>,
    status: u16,
    /// How many kills had happened when it was sent.
    epoch: usize,
}

/// A body sent: its robot's name and its bytes.
type Sent = (String, Arc<Vec<u8>>);

#[derive(Default)]
struct Shared {
    /// The server's address while it is up (`None` while it is down).
    base: RwLock<Option<String>>,
    stop: AtomicBool,
    epoch: AtomicUsize,
    seq: AtomicU64,
    /// Bytes of the distinct bodies sent.
    sent_bytes: AtomicU64,
    /// Every body sent, by content id (acknowledged or not).
    sent: Mutex<HashMap<String, Sent>>,
    acks: Mutex<Vec<Ack>>,
    errors: AtomicU64,
    other_status: Mutex<BTreeMap<u16, u64>>,
}

async fn client_loop(index: usize, seed: u64, shared: Arc<Shared>) {
    let client = Client::builder()
        .timeout(Duration::from_secs(10))
        .pool_max_idle_per_host(1)
        .build()
        .unwrap();
    let mut rng = Rng::new(seed ^ (0x9E37_79B9_7F4A_7C15u64.wrapping_mul(index as u64 + 1)));
    let mut pending: Option<Sent> = None;
    while !shared.stop.load(Ordering::SeqCst) {
        let Some(base) = shared.base.read().unwrap().clone() else {
            tokio::time::sleep(Duration::from_millis(2)).await;
            continue;
        };
        let (name, bytes) = match pending.take() {
            Some(p) => p,
            None => {
                let seq = shared.seq.fetch_add(1, Ordering::SeqCst);
                let name = format!("crash_c{index}_n{seq}");
                // Log-uniform from 1 KiB to 200 KiB (to 16 KiB once the budget is spent).
                let top = if shared.sent_bytes.load(Ordering::SeqCst) < LARGE_BUDGET {
                    200f64
                } else {
                    16f64
                };
                let target = (1024.0 * top.powf(rng.unit())) as usize;
                let text = urdf(&name, &mut rng, target);
                (name, Arc::new(text.into_bytes()))
            }
        };
        let id = content_id(&bytes);
        let first = shared
            .sent
            .lock()
            .unwrap()
            .insert(id.clone(), (name.clone(), bytes.clone()))
            .is_none();
        if first {
            shared.sent_bytes.fetch_add(bytes.len() as u64, Ordering::SeqCst);
        }
        let epoch = shared.epoch.load(Ordering::SeqCst);
        let result = client
            .post(format!("{base}/robots"))
            .header("content-type", "application/xml")
            .body(bytes.to_vec())
            .send()
            .await;
        let response = match result {
            Ok(r) => r,
            Err(_) => {
                shared.errors.fetch_add(1, Ordering::Relaxed);
                if rng.next().is_multiple_of(2) {
                    pending = Some((name, bytes));
                }
                continue;
            }
        };
        let status = response.status().as_u16();
        // The body too must arrive: a reset before it is no acknowledgement.
        let body = match response.bytes().await {
            Ok(b) => b,
            Err(_) => {
                shared.errors.fetch_add(1, Ordering::Relaxed);
                continue;
            }
        };
        if status == 200 || status == 201 {
            let answer: Value = serde_json::from_slice(&body).expect("a 2xx upload answers JSON");
            assert_eq!(
                answer["id"].as_str(),
                Some(id.as_str()),
                "the returned id is the content id of the bytes sent"
            );
            shared.acks.lock().unwrap().push(Ack {
                id,
                name,
                bytes,
                status,
                epoch,
            });
        } else {
            *shared.other_status.lock().unwrap().entry(status).or_default() += 1;
            assert!(
                status == 503 || status == 408,
                "unexpected upload answer {status}: {}",
                String::from_utf8_lossy(&body)
            );
        }
    }
}

/// What the data directory holds: the names of its `<id>.urdf` files by id, and every
/// other name.
fn scan_names(dir: &Path) -> (BTreeMap<String, u64>, Vec<String>) {
    let mut files = BTreeMap::new();
    let mut stray = Vec::new();
    for entry in std::fs::read_dir(dir).unwrap() {
        let entry = entry.unwrap();
        let name = entry.file_name().to_string_lossy().into_owned();
        let stem = name.strip_suffix(".urdf");
        let is_robot = stem.is_some_and(|s| s.len() == 16 && s.bytes().all(|b| b.is_ascii_hexdigit()))
            && entry.file_type().unwrap().is_file();
        if is_robot {
            files.insert(stem.unwrap().to_string(), entry.metadata().unwrap().len());
        } else {
            stray.push(name);
        }
    }
    stray.sort();
    (files, stray)
}

/// What the data directory holds: `<id>.urdf` files (their bytes) by id, and every other name.
fn scan_dir(dir: &Path) -> (BTreeMap<String, Vec<u8>>, Vec<String>) {
    let (names, stray) = scan_names(dir);
    let files = names
        .into_keys()
        .map(|id| {
            let bytes = std::fs::read(dir.join(format!("{id}.urdf"))).unwrap();
            (id, bytes)
        })
        .collect();
    (files, stray)
}

/// Every robot of `GET /robots`, through its pages: id → (builtin, dof).
async fn list_all(client: &Client, base: &str) -> BTreeMap<String, (bool, usize)> {
    let mut all = BTreeMap::new();
    let mut url = format!("{base}/robots?limit=1000");
    loop {
        let response = client.get(&url).send().await.unwrap();
        assert_eq!(response.status(), 200);
        let page: Value = response.json().await.unwrap();
        for r in page["robots"].as_array().unwrap() {
            all.insert(
                r["id"].as_str().unwrap().to_string(),
                (r["builtin"].as_bool().unwrap(), r["dof"].as_u64().unwrap() as usize),
            );
        }
        match page["next"].as_str() {
            Some(next) => url = format!("{base}{next}"),
            None => {
                assert_eq!(page["total"].as_u64().unwrap() as usize, all.len());
                return all;
            }
        }
    }
}

/// The source every listed upload is served with (`GET /robots/{id}/urdf`), by id.
async fn served_sources(
    http: &Client,
    base: &str,
    listed: &BTreeMap<String, (bool, usize)>,
) -> BTreeMap<String, Vec<u8>> {
    let mut sources = BTreeMap::new();
    for (id, _) in listed.iter().filter(|(_, (builtin, _))| !builtin) {
        let response = http.get(format!("{base}/robots/{id}/urdf")).send().await.unwrap();
        if response.status() == 200 {
            sources.insert(id.clone(), response.bytes().await.unwrap().to_vec());
        }
    }
    sources
}

/// Why an acknowledged robot is missing: what the directory holds for it.
fn describe_on_disk(dir: &Path, ack: &Ack) -> String {
    let file = dir.join(format!("{}.urdf", ack.id));
    let temp = dir.join(format!(".{}.urdf.tmp", ack.id));
    let show = |p: &Path| match std::fs::read(p) {
        Ok(b) => format!(
            "{} bytes (sent {}), identical: {}, content id {}",
            b.len(),
            ack.bytes.len(),
            b == *ack.bytes,
            content_id(&b)
        ),
        Err(e) => format!("absent ({e})"),
    };
    format!(
        "robot {} ('{}', {} bytes, answered {}, sent after kill {}): {}.urdf: {}; temp file: {}",
        ack.id,
        ack.name,
        ack.bytes.len(),
        ack.status,
        ack.epoch,
        ack.id,
        show(&file),
        show(&temp)
    )
}

#[tokio::test(flavor = "multi_thread", worker_threads = 4)]
async fn uploads_survive_kill_9_at_random_moments() {
    let temp = tempfile::tempdir().unwrap();
    let dir = temp.path().join("data");
    println!("crash test: data dir {}", dir.display());
    crash_test(Storage::Directory(dir), temp).await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 4)]
#[ignore = "needs PostgreSQL (apt-get install postgresql); .ci/run installs it"]
async fn uploads_to_postgres_survive_kill_9() {
    let temp = tempfile::tempdir().unwrap();
    let database = Database::start();
    println!("crash test: PostgreSQL store");
    crash_test(Storage::Database(database.url.clone()), temp).await;
}

/// A throwaway PostgreSQL cluster from `deploy/local.sh db-up`, stopped when dropped. Its
/// directory is its own, removed only after the cluster is stopped (`down` on a directory
/// already gone would leave the cluster running).
struct Database {
    dir: tempfile::TempDir,
    url: String,
}

impl Database {
    fn script() -> PathBuf {
        Path::new(env!("CARGO_MANIFEST_DIR")).join("deploy/local.sh")
    }

    fn start() -> Database {
        let dir = tempfile::tempdir().unwrap();
        let port = (20_000..60_000)
            .step_by(7)
            .skip(std::process::id() as usize % 5000)
            .find(|&p| std::net::TcpListener::bind(("127.0.0.1", p as u16)).is_ok())
            .unwrap();
        let output = Command::new(Self::script())
            .arg("db-up")
            .arg(dir.path())
            .env("URDFKIN_BIN", env!("CARGO_BIN_EXE_urdfkin"))
            .env("URDFKIN_PG_PORT", port.to_string())
            .output()
            .unwrap();
        assert!(
            output.status.success(),
            "deploy/local.sh db-up: {}",
            String::from_utf8_lossy(&output.stderr)
        );
        let url = String::from_utf8(output.stdout).unwrap().trim().to_string();
        Database { dir, url }
    }
}

impl Drop for Database {
    fn drop(&mut self) {
        let _ = Command::new(Self::script()).arg("down").arg(self.dir.path()).output();
    }
}

/// The procedure of the module's doc on `storage`; `temp` holds it (kept on failure).
async fn crash_test(storage: Storage, temp: tempfile::TempDir) {
    let seed = std::env::var("CRASH_SEED")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(DEFAULT_SEED);
    println!("crash test: seed {seed}");
    let started = Instant::now();
    let shared = Arc::new(Shared::default());
    let clients: Vec<_> = (0..CLIENTS)
        .map(|i| tokio::spawn(client_loop(i, seed, shared.clone())))
        .collect();
    let http = Client::builder().timeout(Duration::from_secs(30)).build().unwrap();
    let mut rng = Rng::new(seed);
    let mut failures: Vec<String> = Vec::new();
    let mut temp_seen_before_start = 0;
    let mut notes: Vec<String> = Vec::new();
    let mut start_times = Vec::new();
    let mut check_time = Duration::ZERO;
    let mut budget_spent_at = None;
    let mut whole: HashMap<String, u64> = HashMap::new();

    for kill in 0..=KILLS {
        // Before this start: what the killed server left behind.
        if let Some(dir) = storage.dir().filter(|dir| dir.exists()) {
            let (_, stray) = scan_names(dir);
            temp_seen_before_start += stray.iter().filter(|n| n.ends_with(".tmp")).count();
        }
        let t = Instant::now();
        let mut server = start_async(&storage).await;
        start_times.push(t.elapsed());
        let t = Instant::now();
        // Nothing has reached this server yet: the directory must be clean. (Files already
        // found whole at an earlier start, with the same size, are not hashed again here;
        // the final checks read every file.)
        let (names, stray) = storage.dir().map(scan_names).unwrap_or_default();
        if !stray.is_empty() {
            failures.push(format!("after start {kill}: stray files in the data dir: {stray:?}"));
        }
        for (id, len) in &names {
            if whole.get(id) == Some(len) {
                continue;
            }
            let dir = storage.dir().unwrap();
            let bytes = std::fs::read(dir.join(format!("{id}.urdf"))).unwrap();
            if content_id(&bytes) == *id {
                whole.insert(id.clone(), *len);
            } else {
                failures.push(format!(
                    "after start {kill}: {id}.urdf ({} bytes) does not hold the bytes of its id (content id {})",
                    bytes.len(),
                    content_id(&bytes)
                ));
            }
        }
        let listed = list_all(&http, &server.base).await;
        let acks: Vec<(String, usize)> = shared
            .acks
            .lock()
            .unwrap()
            .iter()
            .map(|a| (a.id.clone(), a.epoch))
            .collect();
        for (id, epoch) in &acks {
            if !listed.contains_key(id) {
                failures.push(format!(
                    "after start {kill}: acknowledged robot {id} (sent after kill {epoch}) is not listed"
                ));
            }
        }
        check_time += t.elapsed();
        if kill == KILLS {
            // The final start: stop the clients first so that nothing writes while checking.
            shared.stop.store(true, Ordering::SeqCst);
            for c in clients {
                c.await.unwrap();
            }
            notes.extend(server.notes.lock().unwrap().drain(..));
            failures.extend(final_checks(&http, &server, &storage, &shared, &listed).await);
            break;
        }
        *shared.base.write().unwrap() = Some(server.base.clone());
        let delay = rng.range(5, 150);
        tokio::time::sleep(Duration::from_millis(delay)).await;
        *shared.base.write().unwrap() = None;
        server.child.kill().expect("SIGKILL the server");
        let status = server.child.wait().unwrap();
        assert!(status.code().is_none(), "the server was killed, not exited: {status}");
        shared.epoch.store(kill + 1, Ordering::SeqCst);
        if budget_spent_at.is_none() && shared.sent_bytes.load(Ordering::SeqCst) >= LARGE_BUDGET {
            budget_spent_at = Some(kill + 1);
        }
        notes.extend(server.notes.lock().unwrap().drain(..));
    }

    let acks = shared.acks.lock().unwrap();
    let created = acks.iter().filter(|a| a.status == 201).count();
    let bytes: usize = acks.iter().map(|a| a.bytes.len()).sum();
    let removed_temp = notes.iter().filter(|n| n.contains("removed temporary files")).count();
    println!(
        "crash test: {KILLS} kills in {:?}; {} uploads sent, {} acknowledged ({created} new, {} already stored), \
         {:.1} MiB acknowledged; {} client errors, other statuses {:?}",
        started.elapsed(),
        shared.sent.lock().unwrap().len(),
        acks.len(),
        acks.len() - created,
        bytes as f64 / (1 << 20) as f64,
        shared.errors.load(Ordering::Relaxed),
        shared.other_status.lock().unwrap(),
    );
    println!(
        "crash test: temp files left by kills {temp_seen_before_start}, starts that removed temp files \
         {removed_temp}; starts took {:?} in all (min {:?}, max {:?}), checks at each start {check_time:?}",
        start_times.iter().sum::<Duration>(),
        start_times.iter().min().unwrap(),
        start_times.iter().max().unwrap()
    );
    println!(
        "crash test: {:.1} MiB sent; uploads up to 200 KiB until kill {budget_spent_at:?}, then up to 16 KiB",
        shared.sent_bytes.load(Ordering::SeqCst) as f64 / (1 << 20) as f64
    );
    for n in notes.iter().filter(|n| !n.contains("removed temporary files")) {
        println!("server: {n}");
    }
    if !failures.is_empty() {
        // The same broken file is reported at every later start: show the first ones.
        const SHOWN: usize = 60;
        let more = failures.len().saturating_sub(SHOWN);
        let kept = temp.keep();
        panic!(
            "FINDING: {} problem(s) (seed {seed}, data dir kept at {}):\n{}{}",
            failures.len(),
            kept.display(),
            failures[..failures.len().min(SHOWN)].join("\n"),
            if more > 0 {
                format!("\n... and {more} more")
            } else {
                String::new()
            }
        );
    }
    // Not the point of the test, but a harness whose uploads all fail proves nothing. How
    // many complete between kills depends on the machine's load, hence the low bars.
    assert!(
        acks.len() >= KILLS / 2,
        "too few uploads acknowledged to mean much: {}",
        acks.len()
    );
    assert!(bytes > (256 << 10), "too few bytes acknowledged to mean much: {bytes}");
}

/// The checks after the last start, with no client running. Returns the problems.
async fn final_checks(
    http: &Client,
    server: &Server,
    storage: &Storage,
    shared: &Shared,
    listed: &BTreeMap<String, (bool, usize)>,
) -> Vec<String> {
    let base = &server.base;
    let mut failures = Vec::new();
    // What the store holds: the directory's files, or what the database serves for every
    // robot listed.
    let (files, stray) = match storage {
        Storage::Directory(dir) => scan_dir(dir),
        Storage::Database(_) => (served_sources(http, base, listed).await, Vec::new()),
    };
    let describe = |ack: &Ack| match storage {
        Storage::Directory(dir) => describe_on_disk(dir, ack),
        Storage::Database(_) => format!(
            "robot {} ('{}', answered {}, sent after kill {}) is not served from the database",
            ack.id, ack.name, ack.status, ack.epoch
        ),
    };
    if !stray.is_empty() {
        failures.push(format!("after the final start: stray files in the data dir: {stray:?}"));
    }
    let sent = shared.sent.lock().unwrap().clone();
    // Every file is complete: named by its content, and bytes some client sent.
    for (id, bytes) in &files {
        match sent.get(id) {
            Some((_, b)) if **b == *bytes => {}
            Some((_, b)) => failures.push(format!(
                "{id}.urdf holds {} bytes, not the {} bytes sent under that id",
                bytes.len(),
                b.len()
            )),
            None => failures.push(format!(
                "{id}.urdf ({} bytes, content id {}) is no body any client sent",
                bytes.len(),
                content_id(bytes)
            )),
        }
    }
    // The listing is exactly the built-in robot and the files (every file loads).
    let uploaded: BTreeSet<&String> = listed.iter().filter(|(_, (b, _))| !b).map(|(id, _)| id).collect();
    let on_disk: BTreeSet<&String> = files.keys().collect();
    if uploaded != on_disk {
        failures.push(format!(
            "GET /robots lists {} uploaded robots, the data dir holds {} files; on disk only: {:?}; listed only: {:?}",
            uploaded.len(),
            on_disk.len(),
            on_disk.difference(&uploaded).collect::<Vec<_>>(),
            uploaded.difference(&on_disk).collect::<Vec<_>>()
        ));
    }
    // Every acknowledged upload: served, byte-identical, and on disk byte-identical.
    let acks = shared.acks.lock().unwrap().clone();
    let mut verified = 0;
    for ack in acks.iter() {
        let before = failures.len();
        let response = http.get(format!("{base}/robots/{}", ack.id)).send().await.unwrap();
        if response.status() != 200 {
            failures.push(format!(
                "GET /robots/{} answered {}: {}",
                ack.id,
                response.status(),
                describe(ack)
            ));
            continue;
        }
        let summary: Value = response.json().await.unwrap();
        if summary["id"] != ack.id.as_str() || summary["name"] != ack.name.as_str() {
            failures.push(format!(
                "GET /robots/{} describes {} '{}', not '{}'",
                ack.id, summary["id"], summary["name"], ack.name
            ));
        }
        let response = http.get(format!("{base}/robots/{}/urdf", ack.id)).send().await.unwrap();
        let status = response.status();
        let source = response.bytes().await.unwrap();
        if status != 200 || source[..] != ack.bytes[..] {
            failures.push(format!(
                "GET /robots/{}/urdf answered {status} with {} bytes, not the {} bytes sent",
                ack.id,
                source.len(),
                ack.bytes.len()
            ));
        }
        match files.get(&ack.id) {
            Some(b) if *b == *ack.bytes => {}
            _ => failures.push(format!("in the store: {}", describe(ack))),
        }
        if failures.len() == before {
            verified += 1;
        }
    }
    // Nothing half-written is served: every listed robot computes a pose.
    let mut fk = 0;
    for (id, (_, dof)) in listed {
        let response = http
            .post(format!("{base}/fk"))
            .json(&json!({"robot": id, "q": vec![0.1; *dof]}))
            .send()
            .await
            .unwrap();
        let status = response.status();
        if status != 200 {
            failures.push(format!(
                "POST /fk on {id} ({dof} dof) answered {status}: {}",
                response.text().await.unwrap_or_default()
            ));
        } else {
            fk += 1;
        }
    }
    println!(
        "crash test: final start: {} files on disk, {} robots listed, {verified}/{} acknowledged uploads verified \
         (served, source and file byte-identical), FK answered on {fk} robots",
        files.len(),
        listed.len(),
        acks.len()
    );
    failures
}
