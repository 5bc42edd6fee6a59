//! The hostile URDF corpus (`tests/fixtures/hostile/`, made by its `generate.py`) against the
//! real binary in its own process, so that a crash or a hang shows as such.
//!
//! Every file is uploaded in the order of `expected.tsv` and its answer checked against the
//! manifest: the status, the problem type, and for each refusal a problem document with a
//! non-empty detail. A few cases too large to commit (bodies of 1 MiB, 50,000 elements,
//! trees of 1,000 links) are generated here and follow the corpus. Then: no answer was a
//! 5xx, the same process still answers `/healthz`, the robot listing holds exactly the
//! accepted uploads, names carrying script are data (verbatim in JSON, never in the
//! dashboard's HTML), and no mesh, XInclude or entity URL was ever fetched.
//!
//! Durations are recorded and the slowest printed, not asserted (a debug build on a shared
//! machine is no measure of speed). `URDFKIN_HOSTILE_BIN=/path/to/urdfkin` runs the corpus
//! against another binary (a release build, to measure those durations).

use std::collections::BTreeSet;
use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::{Duration, Instant};

use reqwest::Client;

use crate::helpers::{start_binary_with, BinaryServer};
use serde_json::Value;

fn binary() -> PathBuf {
    std::env::var_os("URDFKIN_HOSTILE_BIN")
        .map(PathBuf::from)
        .unwrap_or_else(|| PathBuf::from(env!("CARGO_BIN_EXE_urdfkin")))
}

/// The binary on an ephemeral port with its default limits, but no upload rate limit (the
/// corpus is uploaded by one client as fast as it is answered).
fn start_binary(data_dir: &Path) -> BinaryServer {
    let mut command = Command::new(binary());
    command
        .args([
            "--addr",
            "127.0.0.1:0",
            "--uploads-per-minute",
            "0",
            "--batches-per-minute",
            "0",
        ])
        .arg("--data-dir")
        .arg(data_dir)
        .env_remove("URDFKIN_UPLOAD_TOKEN")
        .env_remove("URDFKIN_GRADER_TOKEN")
        .env_remove("URDFKIN_ADMIN_TOKEN");
    start_binary_with(command)
}

fn corpus_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures/hostile")
}

/// One upload and the answer it must get.
struct Case {
    name: String,
    body: Vec<u8>,
    status: u16,
    /// Problem type suffix (`/problems/{code}`), `-` for a success.
    code: String,
    description: String,
}

fn corpus() -> Vec<Case> {
    let dir = corpus_dir();
    let manifest = std::fs::read_to_string(dir.join("expected.tsv")).expect("read expected.tsv");
    let mut cases = Vec::new();
    for line in manifest.lines().filter(|l| !l.starts_with('#') && !l.trim().is_empty()) {
        let fields: Vec<&str> = line.split('\t').collect();
        assert_eq!(fields.len(), 4, "expected.tsv: four tab-separated fields in {line:?}");
        let name = fields[0].to_string();
        let body = std::fs::read(dir.join(&name)).unwrap_or_else(|e| panic!("{name}: {e}"));
        cases.push(Case {
            body,
            status: fields[1]
                .parse()
                .unwrap_or_else(|_| panic!("{name}: status {:?}", fields[1])),
            code: fields[2].to_string(),
            description: fields[3].to_string(),
            name,
        });
    }
    // Every corpus file is in the manifest, and the other way round.
    let listed: BTreeSet<&str> = cases.iter().map(|c| c.name.as_str()).collect();
    let on_disk: BTreeSet<String> = std::fs::read_dir(&dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .filter(|n| n.ends_with(".urdf"))
        .collect();
    let on_disk: BTreeSet<&str> = on_disk.iter().map(String::as_str).collect();
    assert_eq!(listed, on_disk, "expected.tsv and the .urdf files of {}", dir.display());
    assert_eq!(listed.len(), cases.len(), "a file listed twice in expected.tsv");
    cases
}

fn generated(name: &str, body: String, status: u16, code: &str, description: &str) -> Case {
    Case {
        name: name.to_string(),
        body: body.into_bytes(),
        status,
        code: code.to_string(),
        description: description.to_string(),
    }
}

/// A tree of `n` links named by number; link `i > 0` hangs from `parent_of(i)` by a
/// continuous joint.
fn tree(name: &str, n: usize, parent_of: impl Fn(usize) -> usize) -> String {
    let mut s = format!("<robot name=\"{name}\">\n<link name=\"0\"/>\n");
    for i in 1..n {
        s.push_str(&format!(
            "<link name=\"{i}\"/><joint name=\"j{i}\" type=\"continuous\"><parent link=\"{}\"/><child link=\"{i}\"/></joint>\n",
            parent_of(i)
        ));
    }
    s + "</robot>\n"
}

/// A serial chain of `n` links, joint `i` of type `kind(i)`.
fn chain(name: &str, n: usize, kind: impl Fn(usize) -> &'static str) -> String {
    let mut s = format!("<robot name=\"{name}\">\n<link name=\"l0\"/>\n");
    for i in 1..n {
        let k = kind(i);
        let limit = if k == "revolute" || k == "prismatic" {
            r#"<limit lower="-1" upper="1" effort="1" velocity="1"/>"#
        } else {
            ""
        };
        s.push_str(&format!(
            r#"<link name="l{i}"/><joint name="j{i}" type="{k}"><origin xyz="0 0 0.1"/><parent link="l{}"/><child link="l{i}"/><axis xyz="0 0 1"/>{limit}</joint>"#,
            i - 1
        ));
        s.push('\n');
    }
    s + "</robot>\n"
}

/// A valid one-link robot padded with a comment to exactly `len` bytes.
fn padded(name: &str, len: usize) -> String {
    let head = format!("<robot name=\"{name}\"><link name=\"a\"/><!--");
    let tail = "--></robot>";
    let pad = len - head.len() - tail.len();
    format!("{head}{}{tail}", "p".repeat(pad))
}

/// Cases too large to commit as files.
fn large_cases() -> Vec<Case> {
    const MIB: usize = 1 << 20;
    let comb = |i: usize| {
        if i.is_multiple_of(2) {
            i.saturating_sub(2)
        } else {
            i - 1
        }
    };
    let elements = |n: usize| {
        format!(
            "<robot name=\"elements_{n}\"><link name=\"a\"/>{}</robot>",
            "<x/>".repeat(n - 2)
        )
    };
    vec![
        generated(
            "gen:body_1mib",
            padded("body_1mib", MIB),
            201,
            "-",
            "a valid URDF of exactly 1 MiB (the limit)",
        ),
        generated(
            "gen:body_over_1mib",
            padded("body_over_1mib", MIB + 1),
            413,
            "body_too_large",
            "1 MiB + 1 byte",
        ),
        generated(
            "gen:body_8mib",
            padded("body_8mib", 8 * MIB),
            413,
            "body_too_large",
            "an 8 MiB URDF",
        ),
        generated(
            "gen:body_9mib",
            padded("body_9mib", 9 * MIB),
            413,
            "body_too_large",
            "a 9 MiB URDF, over the JSON body limit too (its detail names that 8 MiB limit, not the 1 MiB one)",
        ),
        generated(
            "gen:elements_50000",
            elements(50_000),
            201,
            "-",
            "50,000 elements (the limit)",
        ),
        generated(
            "gen:elements_50001",
            elements(50_001),
            422,
            "urdf_too_complex",
            "50,001 elements",
        ),
        generated(
            "gen:depth_100000",
            format!(
                "<robot name='deep'>{}{}</robot>",
                "<a>".repeat(100_000),
                "</a>".repeat(100_000)
            ),
            422,
            "urdf_too_complex",
            "100,000 nested elements, closed",
        ),
        generated(
            "gen:binary_tree_1000",
            tree("binary_tree_1000", 1000, |i| (i - 1) / 2),
            201,
            "-",
            "a binary tree of 1000 links (the limit)",
        ),
        generated(
            "gen:binary_tree_1001",
            tree("binary_tree_1001", 1001, |i| (i - 1) / 2),
            422,
            "urdf_too_complex",
            "a binary tree of 1001 links",
        ),
        generated(
            "gen:comb_1000",
            tree("comb_1000", 1000, comb),
            201,
            "-",
            "a comb of 1000 links",
        ),
        generated(
            "gen:comb_1001",
            tree("comb_1001", 1001, comb),
            422,
            "urdf_too_complex",
            "a comb of 1001 links",
        ),
        generated(
            "gen:star_1000",
            tree("star_1000", 1000, |_| 0),
            201,
            "-",
            "999 leaves on one root",
        ),
        generated(
            "gen:chain_999_joints",
            chain("chain_999_joints", 1000, |_| "revolute"),
            201,
            "-",
            "a serial chain of 999 revolute joints (1000 links)",
        ),
        generated(
            "gen:chain_1000_joints",
            chain("chain_1000_joints", 1001, |_| "revolute"),
            422,
            "urdf_too_complex",
            "a serial chain of 1000 revolute joints needs 1001 links: over the limit",
        ),
        generated(
            "gen:chain_1000_links_mostly_fixed",
            chain("chain_1000_links_mostly_fixed", 1000, |i| {
                if i % 100 == 0 {
                    "revolute"
                } else {
                    "fixed"
                }
            }),
            201,
            "-",
            "1000 links, 9 of the 999 joints moving",
        ),
    ]
}

/// What the server answered to one case.
struct Answer {
    status: u16,
    code: String,
    content_type: String,
    location: Option<String>,
    body: Value,
    text: String,
    elapsed: Duration,
}

/// Uploads `body`; `Err` when no answer came (the connection failed or was closed).
async fn upload(client: &Client, base: &str, body: Vec<u8>) -> Result<Answer, String> {
    let started = Instant::now();
    let response = client
        .post(format!("{base}/robots"))
        .header("content-type", "application/xml")
        .body(body)
        .send()
        .await
        .map_err(|e| format!("no answer: {e} ({:?})", std::error::Error::source(&e)))?;
    let status = response.status().as_u16();
    let header = |h: &str| {
        response
            .headers()
            .get(h)
            .and_then(|v| v.to_str().ok())
            .map(str::to_string)
    };
    let content_type = header("content-type").unwrap_or_default();
    let location = header("location");
    let text = response
        .text()
        .await
        .map_err(|e| format!("the answer broke off: {e}"))?;
    let elapsed = started.elapsed();
    let body: Value = serde_json::from_str(&text).unwrap_or(Value::Null);
    let code = if status >= 400 {
        body["code"].as_str().unwrap_or("?").to_string()
    } else {
        "-".to_string()
    };
    Ok(Answer {
        status,
        code,
        content_type,
        location,
        body,
        text,
        elapsed,
    })
}

/// Uploads `body`; no answer is recorded as a failure, and a server that died ends the test.
async fn upload_case(
    client: &Client,
    server: &mut BinaryServer,
    name: &str,
    body: Vec<u8>,
    failures: &mut Vec<String>,
) -> Option<Answer> {
    match upload(client, &server.base, body).await {
        Ok(answer) => Some(answer),
        Err(e) => {
            if let Some(exit) = server.child.try_wait().unwrap() {
                panic!("{name}: the server died ({exit}): {e}\nfailures before: {failures:#?}");
            }
            failures.push(format!("{name}: {e}"));
            None
        }
    }
}

/// Problems with the shape of one answer, whatever the manifest says about it.
fn shape_problems(answer: &Answer) -> Vec<String> {
    let mut problems = Vec::new();
    if answer.status >= 500 {
        problems.push(format!("a {} answer", answer.status));
    }
    if answer.status >= 400 {
        if answer.content_type != "application/problem+json" {
            problems.push(format!(
                "content type {:?} for a {}",
                answer.content_type, answer.status
            ));
        }
        let b = &answer.body;
        if b["status"] != answer.status || b["type"] != format!("/problems/{}", answer.code) {
            problems.push(format!(
                "problem document with status {} type {}",
                b["status"], b["type"]
            ));
        }
        if b["title"].as_str().is_none_or(|t| t.is_empty()) {
            problems.push("no title".into());
        }
        match b["detail"].as_str() {
            Some(d) if !d.trim().is_empty() && d.len() <= 1300 => {}
            other => problems.push(format!("detail {other:?}")),
        }
    } else {
        if !answer.content_type.starts_with("application/json") {
            problems.push(format!(
                "content type {:?} for a {}",
                answer.content_type, answer.status
            ));
        }
        let id = answer.body["id"].as_str().unwrap_or("");
        if id.len() != 16 || !id.bytes().all(|c| c.is_ascii_hexdigit()) {
            problems.push(format!("id {id:?}"));
        }
        if answer.status == 201 && answer.location.as_deref() != Some(&format!("/robots/{id}")) {
            problems.push(format!("Location {:?}", answer.location));
        }
    }
    // Nothing from the machine's files ever comes back (no entity, XInclude or mesh resolved).
    if answer.text.contains("root:x:0:0") || answer.text.contains("/bin/bash") {
        problems.push("the answer holds the contents of /etc/passwd".into());
    }
    problems
}

/// Values the stored summary must carry verbatim: (case, JSON pointer, value).
fn verbatim() -> Vec<(&'static str, &'static str, Value)> {
    use serde_json::json;
    vec![
        ("n_script_robot_name.urdf", "/name", json!("<script>alert(1)</script>")),
        (
            "n_img_onerror_link_name.urdf",
            "/links/0/name",
            json!("\"><img src=x onerror=alert(1)>"),
        ),
        (
            "n_script_joint_name.urdf",
            "/joints/0/name",
            json!("<svg onload=alert(document.domain)>"),
        ),
        ("n_javascript_url_name.urdf", "/name", json!("javascript:alert(1)//")),
        ("n_sql_injection_name.urdf", "/name", json!("'; DROP TABLE robots; --")),
        ("n_path_traversal_name.urdf", "/name", json!("../../data/evil")),
        (
            "n_path_traversal_name.urdf",
            "/links/0/name",
            json!("../../../../etc/passwd"),
        ),
        (
            "n_crlf_header_injection.urdf",
            "/name",
            json!("r\r\nSet-Cookie: pwned=1"),
        ),
        ("n_template_injection.urdf", "/links/0/name", json!("{{7*7}}")),
        (
            "n_json_breaking_name.urdf",
            "/links/0/name",
            json!("a\\\"},{\"id\":\"x"),
        ),
        ("n_robot_named_cobot.urdf", "/name", json!("cobot")),
        ("n_robot_named_cobot.urdf", "/builtin", json!(false)),
        ("ok_entities_in_names.urdf", "/name", json!("ok_entities_\"quoted\"")),
        ("ok_entities_in_names.urdf", "/links/0/name", json!("a&b")),
        ("ok_entities_in_names.urdf", "/links/1/name", json!("\u{263a}\u{2603}")),
        ("ok_entities_in_names.urdf", "/joints/0/name", json!("<j>")),
        ("enc_unicode_names.urdf", "/name", json!("enc_unicode_names_ロボット")),
        ("enc_unicode_names.urdf", "/joints/0/name", json!("関節")),
        ("enc_rtl_override_name.urdf", "/links/0/name", json!("a\u{202e}gpj.exe")),
        (
            "m_package_traversal.urdf",
            "/links/0/visuals/0/geometry/filename",
            json!("package://../../etc/passwd"),
        ),
        (
            "m_file_etc_shadow.urdf",
            "/links/0/visuals/0/geometry/filename",
            json!("file:///etc/shadow"),
        ),
        (
            "m_absolute_path.urdf",
            "/links/0/visuals/0/geometry/filename",
            json!("/proc/self/environ"),
        ),
        (
            "m_http_metadata.urdf",
            "/links/0/visuals/0/geometry/filename",
            json!("http://169.254.169.254/latest/meta-data/iam/security-credentials/"),
        ),
        (
            "m_unc_path.urdf",
            "/links/0/visuals/0/geometry/filename",
            json!("\\\\evil.example\\share\\m.stl"),
        ),
        (
            "m_dev_zero.urdf",
            "/links/0/visuals/0/geometry/filename",
            json!("file:///dev/zero"),
        ),
        (
            "m_javascript_filename.urdf",
            "/links/0/visuals/0/geometry/filename",
            json!("javascript:alert(1)"),
        ),
        (
            "xa_substitution_arg.urdf",
            "/links/0/visuals/0/geometry/filename",
            json!("$(find my_pkg)/meshes/a.stl"),
        ),
        ("v_axis_not_unit.urdf", "/joints/0/axis", json!([0.0, 0.0, 1.0])),
        ("v_axis_missing.urdf", "/joints/0/axis", json!([1.0, 0.0, 0.0])),
        ("v_axis_zero_fixed.urdf", "/joints/0/axis", json!([1.0, 0.0, 0.0])),
        ("v_revolute_zero_limits.urdf", "/joints/0/limits/lower", Value::Null),
        ("xml_cdata_in_robot.urdf", "/links/0/name", json!("a")),
        ("xml_cdata_in_robot.urdf", "/links/1", Value::Null),
        ("ok_comments_everywhere.urdf", "/joints/1", Value::Null),
        ("ok_minimal_again.urdf", "/name", json!("minimal")),
    ]
}

/// Accepted cases whose summary must carry a warning holding this text.
const WARNED: &[(&str, &str)] = &[
    ("v_revolute_zero_limits.urdf", "treated as unlimited"),
    ("v_inertia_indefinite.urdf", "not positive semi-definite"),
    ("v_quaternion_urdf10_ignored.urdf", "quat_xyzw is ignored"),
    ("v_mimic_missing_joint.urdf", "mimics missing joint 'ghost'"),
    ("v_mimic_of_fixed.urdf", "which is fixed"),
    ("m_mesh_without_filename.urdf", "has no filename"),
    ("ok_visual_without_geometry.urdf", "has no <geometry>"),
    ("s_floating_base.urdf", "floating joint"),
];

/// A listener that counts the connections made to it: the service must never make one.
fn canary() -> (String, std::sync::Arc<std::sync::atomic::AtomicUsize>) {
    use std::sync::atomic::{AtomicUsize, Ordering};
    let listener = std::net::TcpListener::bind("127.0.0.1:0").unwrap();
    let addr = listener.local_addr().unwrap().to_string();
    let hits = std::sync::Arc::new(AtomicUsize::new(0));
    let counter = hits.clone();
    std::thread::spawn(move || {
        for stream in listener.incoming() {
            counter.fetch_add(1, Ordering::SeqCst);
            drop(stream);
        }
    });
    (addr, hits)
}

#[tokio::test]
async fn every_hostile_upload_gets_its_expected_answer_and_the_server_survives() {
    let started = Instant::now();
    let dir = tempfile::tempdir().unwrap();
    let mut server = start_binary(dir.path());
    let pid = server.child.id();
    let client = Client::new();
    let base = server.base.clone();

    let files = corpus();
    assert!(files.len() >= 110, "the corpus has {} files", files.len());
    let file_count = files.len();
    let mut cases = files;
    cases.extend(large_cases());
    let generated_count = cases.len() - file_count + 2;

    let mut failures: Vec<String> = Vec::new();
    let mut durations: Vec<(Duration, String)> = Vec::new();
    let mut accepted: BTreeSet<String> = BTreeSet::new();
    let mut summaries: std::collections::HashMap<String, Value> = std::collections::HashMap::new();
    let mut server_errors = 0;

    for case in cases {
        let Some(answer) = upload_case(&client, &mut server, &case.name, case.body, &mut failures).await else {
            continue;
        };
        durations.push((answer.elapsed, case.name.clone()));
        if answer.status >= 500 {
            server_errors += 1;
        }
        for problem in shape_problems(&answer) {
            failures.push(format!("{}: {problem} ({})", case.name, clip(&answer.text)));
        }
        let got = (answer.status, answer.code.clone());
        if got != (case.status, case.code.clone()) {
            failures.push(format!(
                "{}: expected {} {}, got {} {} — {} — {}",
                case.name,
                case.status,
                case.code,
                got.0,
                got.1,
                case.description,
                clip(&answer.text)
            ));
        }
        if answer.status < 300 {
            if let Some(id) = answer.body["id"].as_str() {
                accepted.insert(id.to_string());
            }
            summaries.insert(case.name.clone(), answer.body);
        }
    }

    // Script in names is data: verbatim in the JSON of the upload, of GET /robots/{id} and of
    // the listing; the dashboard is static HTML that carries none of it.
    let listing: Value = client
        .get(format!("{base}/robots?limit=1000"))
        .send()
        .await
        .expect("the listing")
        .json()
        .await
        .unwrap();
    for (file, pointer, value) in verbatim() {
        let Some(summary) = summaries.get(file) else {
            failures.push(format!("{file}: not accepted, so {pointer} cannot be checked"));
            continue;
        };
        let found = summary.pointer(pointer).cloned().unwrap_or(Value::Null);
        if found != value {
            failures.push(format!("{file}: {pointer} is {found}, expected {value}"));
        }
        let id = summary["id"].as_str().unwrap_or_default();
        if pointer == "/name" {
            let fetched: Value = client
                .get(format!("{base}/robots/{id}"))
                .send()
                .await
                .unwrap()
                .json()
                .await
                .unwrap();
            let listed = listing["robots"]
                .as_array()
                .and_then(|robots| robots.iter().find(|r| r["id"] == id))
                .map(|r| r["name"].clone());
            if fetched["name"] != value || listed.as_ref() != Some(&value) {
                failures.push(format!(
                    "{file}: the name is {} in GET /robots/{id} and {listed:?} in the listing, expected {value}",
                    fetched["name"]
                ));
            }
        }
    }
    for (file, text) in WARNED {
        let warnings = summaries
            .get(*file)
            .map(|s| s["warnings"].to_string())
            .unwrap_or_default();
        if !warnings.contains(text) {
            failures.push(format!("{file}: no warning with {text:?} in {warnings}"));
        }
    }
    // Mesh paths are kept as strings (the summary clips a long one; see the manifest).
    if let Some(summary) = summaries.get("m_long_filename.urdf") {
        let filename = summary["links"][0]["visuals"][0]["geometry"]["filename"]
            .as_str()
            .unwrap_or("");
        if !filename.starts_with("package://p/ddd") {
            failures.push(format!("m_long_filename.urdf: mesh filename {filename:?}"));
        }
    }
    if let Some(summary) = summaries.get("xml_long_attribute_value_ok.urdf") {
        let name = summary["links"][0]["name"].as_str().unwrap_or("");
        if name != "n".repeat(4000) {
            failures.push(format!(
                "xml_long_attribute_value_ok.urdf: link name of {} bytes",
                name.len()
            ));
        }
    }
    let dashboard = client.get(format!("{base}/")).send().await.unwrap();
    let csp = dashboard
        .headers()
        .get("content-security-policy")
        .and_then(|v| v.to_str().ok())
        .unwrap_or_default()
        .to_string();
    let html = dashboard.text().await.unwrap();
    if !html.contains("<html") || html.contains("alert(") || html.contains("onerror") {
        failures.push("the dashboard's HTML reflects an uploaded name (or is not the dashboard)".into());
    }
    if !csp.contains("script-src 'self'") {
        failures.push(format!("the dashboard's policy is {csp:?}"));
    }
    if let Some(summary) = summaries.get("n_script_robot_name.urdf") {
        let id = summary["id"].as_str().unwrap_or_default();
        let urdf = client.get(format!("{base}/robots/{id}/urdf")).send().await.unwrap();
        let header = |h: &str| {
            urdf.headers()
                .get(h)
                .and_then(|v| v.to_str().ok())
                .unwrap_or("")
                .to_string()
        };
        if !header("content-type").starts_with("text/plain")
            || header("x-content-type-options") != "nosniff"
            || !header("content-security-policy").contains("sandbox")
        {
            failures.push(format!(
                "GET /robots/{id}/urdf of a robot named <script>: served as {:?}, {:?}, {:?}",
                header("content-type"),
                header("x-content-type-options"),
                header("content-security-policy")
            ));
        }
    }

    // URLs in meshes, textures, XIncludes and entities are never fetched: aim them at a
    // listener of this test and count the connections.
    let (canary_addr, hits) = canary();
    let url = format!("http://{canary_addr}/probe");
    let remote = [
        (
            "gen:mesh_and_texture_urls",
            format!(
                r#"<robot name="canary"><link name="a"><visual><geometry><mesh filename="{url}/m.stl"/></geometry><material name="t"><texture filename="{url}/t.png"/></material></visual></link>
                <xi:include xmlns:xi="http://www.w3.org/2001/XInclude" href="{url}/x.xml"/></robot>"#
            ),
            201,
        ),
        (
            "gen:external_entity_url",
            format!(
                r#"<?xml version="1.0"?><!DOCTYPE robot [<!ENTITY % p SYSTEM "{url}/p.dtd"> %p; <!ENTITY e SYSTEM "{url}/e">]><robot name="&e;"><link name="a"/></robot>"#
            ),
            422,
        ),
    ];
    for (name, body, status) in remote {
        let Some(answer) = upload_case(&client, &mut server, name, body.into_bytes(), &mut failures).await else {
            continue;
        };
        durations.push((answer.elapsed, name.to_string()));
        if answer.status != status {
            failures.push(format!(
                "{name}: expected {status}, got {} — {}",
                answer.status,
                clip(&answer.text)
            ));
        }
        if answer.status < 300 {
            if let Some(id) = answer.body["id"].as_str() {
                accepted.insert(id.to_string());
            }
        }
    }
    // Whatever the service would fetch, it would have fetched by now; give it a moment more.
    tokio::time::sleep(Duration::from_millis(300)).await;
    let connections = hits.load(std::sync::atomic::Ordering::SeqCst);
    if connections != 0 {
        failures.push(format!(
            "the service connected {connections} time(s) to a URL in an upload"
        ));
    }

    // Only the accepted uploads were stored.
    let listing: Value = client
        .get(format!("{base}/robots?limit=1000"))
        .send()
        .await
        .expect("the listing")
        .json()
        .await
        .unwrap();
    let robots = listing["robots"].as_array().expect("robots in the listing");
    let stored: BTreeSet<String> = robots
        .iter()
        .filter(|r| r["builtin"] == false)
        .filter_map(|r| r["id"].as_str().map(str::to_string))
        .collect();
    let builtin = robots.iter().filter(|r| r["builtin"] == true).count();
    if stored != accepted {
        failures.push(format!(
            "the listing's uploaded robots differ from the accepted ones: listed only {:?}, accepted only {:?}",
            stored.difference(&accepted).collect::<Vec<_>>(),
            accepted.difference(&stored).collect::<Vec<_>>()
        ));
    }
    if listing["total"] != stored.len() + builtin {
        failures.push(format!("the listing's total is {}", listing["total"]));
    }

    // The same process still answers.
    let health = client
        .get(format!("{base}/healthz"))
        .send()
        .await
        .expect("the server answers /healthz after the corpus");
    assert_eq!(health.status(), 200);
    assert_eq!(server.child.id(), pid);
    assert!(server.child.try_wait().unwrap().is_none(), "the server process exited");

    durations.sort_by_key(|d| std::cmp::Reverse(d.0));
    println!(
        "hostile corpus: {file_count} files and {} generated cases, {} accepted, in {:.1?}",
        generated_count,
        accepted.len(),
        started.elapsed()
    );
    println!("slowest answers (not asserted):");
    for (elapsed, name) in durations.iter().take(5) {
        println!("  {name}: {elapsed:.1?}");
    }
    assert_eq!(server_errors, 0, "5xx answers: {failures:#?}");
    assert!(
        failures.is_empty(),
        "{} failures:\n{}",
        failures.len(),
        failures.join("\n")
    );
}

fn clip(text: &str) -> String {
    urdfkin::model::clip(text, 300)
}
