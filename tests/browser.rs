//! The dashboard in real headless Chromium, driven over WebDriver (chromedriver).
//!
//! Ignored in a plain `cargo test` (a fresh machine has no Chromium); `.ci/run` installs
//! Debian's `chromium` and `chromium-driver` and runs it with `--include-ignored`.
//! Screenshots are saved under `target/screenshots/`.
//!
//! The tests share one lock, so only one browser runs at a time.

#[path = "api/helpers.rs"]
#[allow(dead_code, reason = "shared with the API tests, which use more of it")]
mod helpers;

use std::net::TcpListener as StdListener;
use std::path::PathBuf;
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use fantoccini::key::Key;
use fantoccini::{Client, ClientBuilder, Locator};
use serde_json::{json, Value};

const COURSE_Q: [f64; 6] = [0.5, 1.0, -0.8, 0.2, -0.4, 0.6];
#[rustfmt::skip]
const COURSE_MATRIX: [[f64; 4]; 4] = [
    [0.2674, -0.5970, 0.7563, 1.0555],
    [0.5123, -0.5767, -0.6363, 0.3742],
    [0.8161, 0.5577, 0.1516, 0.7578],
    [0.0, 0.0, 0.0, 1.0],
];

/// One browser at a time: the tests are heavy, and their timings are generous but finite.
static BROWSER: tokio::sync::Mutex<()> = tokio::sync::Mutex::const_new(());

/// UR5's start pose in the dashboard, 0.4·(1 + 0.25·i): inside every limit, not singular.
const GENERIC_Q: [f64; 6] = [0.4, 0.5, 0.6, 0.7, 0.8, 0.9];

/// chromedriver, in a process group of its own with the browsers it starts: dropping it
/// (a failed test included) ends them all, not only chromedriver.
struct Driver(Child);

impl Drop for Driver {
    fn drop(&mut self) {
        #[cfg(unix)]
        let _ = Command::new("kill")
            .args(["-TERM", "--", &format!("-{}", self.0.id())])
            .stderr(Stdio::null())
            .status();
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

fn free_port() -> u16 {
    StdListener::bind("127.0.0.1:0").unwrap().local_addr().unwrap().port()
}

fn find(program: &str, candidates: &[&str]) -> String {
    candidates
        .iter()
        .find(|c| std::path::Path::new(c).exists())
        .map(|c| c.to_string())
        .unwrap_or_else(|| program.to_string())
}

async fn start_browser() -> (Driver, Client) {
    let port = free_port();
    let chromedriver = find("chromedriver", &["/usr/bin/chromedriver"]);
    let mut command = Command::new(&chromedriver);
    #[cfg(unix)]
    std::os::unix::process::CommandExt::process_group(&mut command, 0);
    let child = command
        .arg(format!("--port={port}"))
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .unwrap_or_else(|e| panic!("cannot start {chromedriver} (install chromium-driver): {e}"));
    let driver = Driver(child);
    let profile = tempfile::tempdir().unwrap().keep();
    let capabilities = json!({
        "browserName": "chrome",
        "goog:chromeOptions": {
            "binary": find("chromium", &["/usr/bin/chromium"]),
            "args": [
                "--headless=new", "--no-sandbox", "--disable-dev-shm-usage", "--window-size=1280,800",
                "--use-angle=swiftshader", "--enable-unsafe-swiftshader", "--ignore-gpu-blocklist",
                "--disable-background-networking", "--disable-component-update", "--disable-sync",
                "--disable-quic", "--no-first-run", format!("--user-data-dir={}", profile.display()),
            ]
        }
    });
    let capabilities = match capabilities {
        serde_json::Value::Object(map) => map,
        _ => unreachable!(),
    };
    let deadline = Instant::now() + Duration::from_secs(20);
    loop {
        let connector = hyper_util::client::legacy::connect::HttpConnector::new();
        match ClientBuilder::new(connector)
            .capabilities(capabilities.clone())
            .connect(&format!("http://127.0.0.1:{port}"))
            .await
        {
            Ok(client) => {
                // Measured now, at the size the browser started with, before any resize.
                window_frame(&client).await;
                return (driver, client);
            }
            Err(e) if Instant::now() < deadline => {
                let _ = e;
                tokio::time::sleep(Duration::from_millis(200)).await;
            }
            Err(e) => panic!("cannot connect to chromedriver: {e}"),
        }
    }
}

async fn wait_for<F, Fut>(what: &str, mut check: F)
where
    F: FnMut() -> Fut,
    Fut: std::future::Future<Output = bool>,
{
    let deadline = Instant::now() + Duration::from_secs(20);
    while !check().await {
        assert!(Instant::now() < deadline, "timed out waiting for {what}");
        tokio::time::sleep(Duration::from_millis(100)).await;
    }
}

async fn text(client: &Client, css: &str) -> String {
    client.find(Locator::Css(css)).await.unwrap().text().await.unwrap()
}

async fn number(client: &Client, css: &str) -> f64 {
    text(client, css)
        .await
        .trim()
        .parse()
        .unwrap_or_else(|_| panic!("{css} is not a number"))
}

async fn input_value(client: &Client, css: &str) -> f64 {
    let element = client.find(Locator::Css(css)).await.unwrap();
    element.prop("value").await.unwrap().unwrap().parse().unwrap()
}

fn screenshots_dir() -> PathBuf {
    let dir = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("target/screenshots");
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

async fn screenshot(client: &Client, name: &str) {
    let png = client.screenshot().await.unwrap();
    let path = screenshots_dir().join(name);
    std::fs::write(&path, png).unwrap();
    println!("saved {}", path.display());
}

/// Picks a file in the dashboard's upload input, as a user would.
async fn choose_file(client: &Client, path: &str) {
    client
        .find(Locator::Id("urdf-file"))
        .await
        .unwrap()
        .send_keys(path)
        .await
        .unwrap();
}

/// Chooses the option with `value` in the `<select id=…>`.
async fn select_value(client: &Client, id: &str, value: &str) {
    let select = client.find(Locator::Id(id)).await.unwrap();
    select.select_by_value(value).await.unwrap();
}

/// Chooses the option at `index` in the `<select id=…>`.
async fn select_index(client: &Client, id: &str, index: usize) {
    let select = client.find(Locator::Id(id)).await.unwrap();
    select.select_by_index(index).await.unwrap();
}

async fn click(client: &Client, locator: Locator<'_>) {
    client.find(locator).await.unwrap().click().await.unwrap();
}

async fn solution_rows(client: &Client) -> usize {
    client
        .find_all(Locator::Css("#solutions tbody tr"))
        .await
        .map(|r| r.len())
        .unwrap_or(0)
}

/// Runs `script` in the page and answers its value.
async fn js(client: &Client, script: &str, args: Vec<Value>) -> Value {
    client.execute(script, args).await.unwrap()
}

/// The `textContent` of every element `css` matches.
async fn texts(client: &Client, css: &str) -> Vec<String> {
    let value = js(
        client,
        "return [...document.querySelectorAll(arguments[0])].map((e) => e.textContent)",
        vec![json!(css)],
    )
    .await;
    serde_json::from_value(value).unwrap()
}

async fn prop(client: &Client, css: &str, name: &str) -> String {
    let element = client.find(Locator::Css(css)).await.unwrap();
    element.prop(name).await.unwrap().unwrap_or_default()
}

async fn has_class(client: &Client, css: &str, class: &str) -> bool {
    js(
        client,
        "return document.querySelector(arguments[0]).classList.contains(arguments[1])",
        vec![json!(css), json!(class)],
    )
    .await
        == json!(true)
}

/// `s` as an XPath string literal, whatever quotes it holds.
fn xpath_literal(s: &str) -> String {
    if !s.contains('\'') {
        format!("'{s}'")
    } else if !s.contains('"') {
        format!("\"{s}\"")
    } else {
        let parts: Vec<String> = s.split('\'').map(|p| format!("'{p}'")).collect();
        format!("concat({})", parts.join(", \"'\", "))
    }
}

async fn wait_ready(client: &Client) {
    wait_for("the dashboard to load", || async {
        client
            .execute("return document.body.dataset.ready === 'true'", vec![])
            .await
            .map(|v| v == json!(true))
            .unwrap_or(false)
    })
    .await;
}

/// Records every Content Security Policy violation from now on (none is expected).
async fn watch_csp(client: &Client) {
    js(
        client,
        "window.__csp = []; document.addEventListener('securitypolicyviolation', \
         (e) => window.__csp.push(`${e.violatedDirective} ${e.blockedURI}`)); return true",
        vec![],
    )
    .await;
}

async fn assert_no_csp_violations(client: &Client) {
    let violations = js(client, "return window.__csp", vec![]).await;
    assert_eq!(violations, json!([]), "the page broke its Content Security Policy");
}

/// How much larger the browser's window is than its page (its own bars), once measured.
static WINDOW_FRAME: std::sync::OnceLock<(i64, i64)> = std::sync::OnceLock::new();

async fn window_frame(client: &Client) -> (i64, i64) {
    if let Some(frame) = WINDOW_FRAME.get() {
        return *frame;
    }
    let sizes = js(
        client,
        "return [window.outerWidth - window.innerWidth, window.outerHeight - window.innerHeight]",
        vec![],
    )
    .await;
    *WINDOW_FRAME.get_or_init(|| (sizes[0].as_i64().unwrap(), sizes[1].as_i64().unwrap()))
}

/// Sets the page's viewport (not the window) to `width` × `height` CSS pixels.
async fn set_viewport(client: &Client, width: u32, height: u32) {
    let (dw, dh) = window_frame(client).await;
    client
        .set_window_size(width + dw as u32, height + dh as u32)
        .await
        .unwrap();
    // The page learns its new size a little later (later still when it draws a lot).
    wait_for(&format!("a viewport of {width}×{height}"), || async {
        js(client, "return [window.innerWidth, window.innerHeight]", vec![]).await == json!([width, height])
    })
    .await;
    tokio::time::sleep(Duration::from_millis(300)).await;
}

/// Makes the viewport as tall as the page at `width`, for a screenshot of all of it.
async fn fit_page_height(client: &Client, width: u32) {
    for _ in 0..4 {
        let height = js(client, "return document.documentElement.scrollHeight", vec![]).await;
        let height = height.as_u64().unwrap().min(4000) as u32;
        let inner = js(client, "return window.innerHeight", vec![]).await;
        if inner == json!(height) {
            return;
        }
        set_viewport(client, width, height).await;
    }
}

/// The page fits `width`: nothing sticks out sideways, the header's controls included.
async fn assert_fits(client: &Client, width: u32) {
    let overflow = js(
        client,
        "return [document.documentElement.scrollWidth, \
         ...[...document.querySelectorAll('header.bar > *')].map((e) => Math.ceil(e.getBoundingClientRect().right))]",
        vec![],
    )
    .await;
    for (i, right) in overflow.as_array().unwrap().iter().enumerate() {
        let right = right.as_u64().unwrap() as u32;
        assert!(right <= width, "at {width} px, item {i} reaches {right} px: {overflow}");
    }
}

/// The 3D view's size in CSS pixels.
async fn viewport_size(client: &Client) -> (f64, f64) {
    let size = js(
        client,
        "const r = document.getElementById('viewport').getBoundingClientRect(); return [r.width, r.height]",
        vec![],
    )
    .await;
    (size[0].as_f64().unwrap(), size[1].as_f64().unwrap())
}

/// Clicks a copy button and answers what the page copied, once it says "copied".
async fn copied(client: &Client, button: &str) -> String {
    js(client, "delete document.body.dataset.copied; return true", vec![]).await;
    click(client, Locator::Id(button)).await;
    wait_for("the copy feedback", || async {
        js(client, "return document.body.dataset.copied !== undefined", vec![]).await == json!(true)
            && text(client, &format!("#{button}")).await == "copied"
    })
    .await;
    let by = js(client, "return document.body.dataset.copiedBy", vec![]).await;
    assert_eq!(by, json!(button));
    js(client, "return document.body.dataset.copied", vec![])
        .await
        .as_str()
        .unwrap()
        .to_string()
}

/// The rows of a MATLAB matrix literal `name = [a b; c d];`.
fn parse_matlab(text: &str, name: &str) -> Vec<Vec<f64>> {
    let inner = text
        .strip_prefix(&format!("{name} = ["))
        .and_then(|t| t.strip_suffix("];"))
        .unwrap_or_else(|| panic!("not a MATLAB matrix {name}: {text}"));
    inner
        .split("; ")
        .map(|row| {
            row.split(' ')
                .map(|v| v.parse().unwrap_or_else(|_| panic!("{v:?} in {text}")))
                .collect()
        })
        .collect()
}

fn rows(value: &Value) -> Vec<Vec<f64>> {
    serde_json::from_value(value.clone()).unwrap()
}

fn assert_rows_close(got: &[Vec<f64>], want: &[Vec<f64>], tolerance: f64, what: &str) {
    assert_eq!(got.len(), want.len(), "{what}: rows");
    for (r, (g, w)) in got.iter().zip(want).enumerate() {
        assert_eq!(g.len(), w.len(), "{what}: row {r}");
        for (c, (g, w)) in g.iter().zip(w).enumerate() {
            assert!((g - w).abs() <= tolerance, "{what}[{r}][{c}] = {g}, want {w}");
        }
    }
}

async fn upload(app: &helpers::TestApp, urdf: String) -> Value {
    let response = app.post_urdf(urdf).await;
    let status = response.status().as_u16();
    let body: Value = response.json().await.unwrap();
    assert_eq!(status, 201, "upload refused: {body}");
    body
}

/// Chooses the robot `id` in the dashboard's robot list and waits until it is shown.
async fn choose_robot(client: &Client, id: &str, chain_starts: &str) {
    select_value(client, "robot-select", id).await;
    wait_for("the robot to load", || async {
        text(client, "#chain-label").await.starts_with(chain_starts)
    })
    .await;
}

async fn ik_rows(client: &Client) -> Vec<Vec<f64>> {
    let value = js(
        client,
        "return [...document.querySelectorAll('#solutions tbody tr')].map((tr) => \
         [...tr.cells].slice(1, 7).map((td) => Number(td.textContent)))",
        vec![],
    )
    .await;
    rows(&value)
}

async fn xss_fired(client: &Client) -> bool {
    js(
        client,
        "return window.__xss !== undefined || window.parent.__xss !== undefined",
        vec![],
    )
    .await
        != json!(false)
}

#[tokio::test]
#[ignore = "needs Chromium and chromedriver: run by .ci/run with --include-ignored"]
async fn dashboard_shows_the_course_robot_solves_ik_and_uploads() {
    let _one_browser = BROWSER.lock().await;
    let (app, _dir) = helpers::spawn_app().await;

    // The page and its scripts come with the strict policy.
    for path in ["/", "/js/main.js", "/vendor/three/three.module.js"] {
        let response = app.get(path).await;
        assert_eq!(response.status().as_u16(), 200, "{path}");
        let header = |name: &str| {
            response
                .headers()
                .get(name)
                .and_then(|v| v.to_str().ok())
                .unwrap_or_default()
                .to_string()
        };
        assert_eq!(
            header("content-security-policy"),
            urdfkin::web::CONTENT_SECURITY_POLICY,
            "{path}"
        );
        let csp = header("content-security-policy");
        for directive in [
            "default-src 'self'",
            "style-src 'self'",
            "connect-src 'self'",
            "object-src 'none'",
            "frame-ancestors 'none'",
        ] {
            assert!(csp.split(';').any(|d| d.trim() == directive), "{path}: {csp}");
        }
        assert!(
            csp.contains("script-src 'self'") && !csp.contains("unsafe"),
            "{path}: {csp}"
        );
        assert_eq!(header("x-content-type-options"), "nosniff", "{path}");
        assert_eq!(header("referrer-policy"), "no-referrer", "{path}");
        if path.ends_with(".js") {
            assert_eq!(header("content-type"), "text/javascript; charset=utf-8", "{path}");
        }
    }

    let (_driver, client) = start_browser().await;
    client.goto(&app.url("/")).await.unwrap();
    wait_ready(&client).await;
    watch_csp(&client).await;
    assert!(
        !client
            .find(Locator::Id("warnings"))
            .await
            .unwrap()
            .is_displayed()
            .await
            .unwrap(),
        "the course robot has no warnings"
    );

    // The 4×4 shown is the course's matrix.
    for (r, row) in COURSE_MATRIX.iter().enumerate() {
        for (c, want) in row.iter().enumerate() {
            let got = number(&client, &format!("#pose-{r}-{c}")).await;
            assert!((got - want).abs() < 1.5e-4, "pose[{r}][{c}] = {got}, course {want}");
        }
    }
    let webgl = client
        .execute("return !!document.querySelector('#viewport canvas')", vec![])
        .await
        .unwrap();
    assert_eq!(webgl, json!(true), "the 3D view did not start");
    screenshot(&client, "dashboard.png").await;

    // Solve IK: eight rows, the fourth is the course q.
    click(&client, Locator::Id("solve-ik")).await;
    wait_for("eight IK solutions", || async { solution_rows(&client).await == 8 }).await;
    for (j, want) in COURSE_Q.iter().enumerate() {
        let got = number(
            &client,
            &format!("#solutions tbody tr:nth-child(4) td:nth-child({})", j + 2),
        )
        .await;
        assert!((got - want).abs() < 1e-4, "row 4, q{} = {got}", j + 1);
    }
    assert_eq!(
        text(&client, "#solutions tbody tr:nth-child(1) td:nth-child(8)").await,
        "front + +"
    );
    assert_eq!(
        text(&client, "#solutions tbody tr:nth-child(8) td:nth-child(8)").await,
        "back − −"
    );
    // Without a seed the table is the course's, q1 of the back branch included.
    assert!((number(&client, "#solutions tbody tr:nth-child(5) td:nth-child(2)").await + 2.8544).abs() < 1e-4);

    // Clicking a row poses the robot: the sliders move to that solution.
    let mut row2 = Vec::new();
    for j in 0..6 {
        row2.push(
            number(
                &client,
                &format!("#solutions tbody tr:nth-child(2) td:nth-child({})", j + 2),
            )
            .await,
        );
    }
    client
        .find(Locator::Css("#solutions tbody tr:nth-child(2) button"))
        .await
        .unwrap()
        .click()
        .await
        .unwrap();
    wait_for("the sliders to follow the solution", || async {
        let mut all = true;
        for (j, want) in row2.iter().enumerate() {
            all &= (input_value(&client, &format!("#q-{j}")).await - want).abs() < 1e-3;
        }
        all
    })
    .await;
    // The pose stays the course's: every solution reaches the same target.
    wait_for("the pose to be recomputed", || async {
        (number(&client, "#pose-0-3").await - 1.0555).abs() < 1.5e-4
    })
    .await;

    // Show all: every solution overlaid, labelled.
    click(&client, Locator::Id("show-all")).await;
    wait_for("eight labels", || async {
        client
            .find_all(Locator::Css(".ghost-label"))
            .await
            .map(|l| l.len() == 8)
            .unwrap_or(false)
    })
    .await;
    tokio::time::sleep(Duration::from_millis(500)).await;
    screenshot(&client, "dashboard-all-solutions.png").await;
    // The same at 1400 px, the picture in the documentation.
    set_viewport(&client, 1400, 860).await;
    screenshot(&client, "dashboard-all-solutions-1400.png").await;
    client.set_window_size(1280, 800).await.unwrap();

    // A bad upload shows the service's problem message.
    let bad = std::env::temp_dir().join(format!("urdfkin-bad-{}.urdf", std::process::id()));
    std::fs::write(&bad, "<robot name='bad'><link name='a'/><link name='a'/></robot>").unwrap();
    choose_file(&client, bad.to_str().unwrap()).await;
    wait_for("the upload error", || async {
        let t = text(&client, "#error").await;
        t.contains("duplicate link name")
    })
    .await;

    // Upload ur5_robot.urdf: its joints appear.
    let ur5 = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures/ur5_robot.urdf");
    choose_file(&client, ur5.to_str().unwrap()).await;
    wait_for("the UR5 joints", || async {
        text(&client, "#joints").await.contains("shoulder_pan_joint")
    })
    .await;
    assert!(text(&client, "#tree").await.contains("wrist_3_link"));
    assert!(text(&client, "#chain-label").await.starts_with("world → tool0"));
    // A new robot starts at a generic pose, not at q = 0 (singular for UR5), and the IK
    // target boxes follow it.
    wait_for("the UR5 pose", || async {
        let mut all = true;
        for (j, want) in GENERIC_Q.iter().enumerate() {
            all &= (input_value(&client, &format!("#qn-{j}")).await - want).abs() < 1e-9;
        }
        all
    })
    .await;
    let x = number(&client, "#pose-0-3").await;
    assert!(
        (input_value(&client, "#target-x").await - x).abs() < 1e-4,
        "the IK target was not reset"
    );
    assert!((x - 1.0555).abs() > 1e-3, "the pose is still the course robot's");
    click(&client, Locator::Id("solve-ik")).await;
    wait_for("eight UR5 solutions at the start pose", || async {
        solution_rows(&client).await == 8
    })
    .await;

    // Choose another end link, and show a link's frame from the tree.
    select_value(&client, "tip-select", "tool0").await;
    wait_for("the chain to change", || async {
        text(&client, "#chain-label").await.starts_with("world → tool0")
    })
    .await;
    click(&client, Locator::Css("#tree button[data-link='forearm_link']")).await;
    wait_for("the frame readout", || async {
        text(&client, "#frame-title").await.contains("forearm_link")
    })
    .await;
    click(&client, Locator::Id("solve-ik")).await;
    wait_for("UR5 solutions", || async { solution_rows(&client).await >= 2 }).await;
    assert_eq!(
        solution_rows(&client).await,
        8,
        "UR5 at its start pose has eight solutions"
    );
    wait_for("the frame label", || async {
        texts(&client, ".frame-label").await == ["forearm_link"]
    })
    .await;
    tokio::time::sleep(Duration::from_millis(500)).await;
    screenshot(&client, "dashboard-ur5.png").await;

    // Back to the course robot: no label of the UR5's links stays, the target is the cobot's.
    select_value(&client, "robot-select", "cobot").await;
    wait_for("the course robot", || async {
        text(&client, "#chain-label").await.starts_with("base_link → link_6")
    })
    .await;
    assert_eq!(texts(&client, ".frame-label").await, Vec::<String>::new());
    assert_eq!(texts(&client, ".ghost-label").await, Vec::<String>::new());
    assert!((input_value(&client, "#target-x").await - 1.0555).abs() < 1e-4);
    for (j, want) in COURSE_Q.iter().enumerate() {
        assert!((input_value(&client, &format!("#qn-{j}")).await - want).abs() < 1e-9);
    }
    assert_no_csp_violations(&client).await;

    client.close().await.unwrap();
    app.stop().await;
}

/// A UR5-like arm (so that IK answers) whose robot, link and joint names are script payloads.
struct Hostile {
    robot: String,
    links: Vec<String>,
    joints: Vec<String>,
    urdf: String,
}

const PAYLOADS: [&str; 6] = [
    r#"<img src=x onerror="window.__xss=1">"#,
    r#""><svg onload=window.__xss=1>"#,
    r#"<script>window.__xss=1</script>"#,
    r#"'><img src=x onerror='window.__xss=1'>"#,
    r#"<iframe srcdoc="<script>parent.__xss=1</script>"></iframe>"#,
    r#"&lt;b&gt;not bold&lt;/b&gt; <style>*{display:none}</style>"#,
];

/// Breaks out of a double-quoted HTML attribute (a `title="…"` built from a string, say).
const BREAKOUT: &str = r#"" autofocus onfocus="window.__xss=1" x=""#;

/// `value` as a quoted XML attribute value: single quotes when it holds double quotes only,
/// so that such a value needs no character reference at all.
fn xml_attr(value: &str) -> String {
    let text = value.replace('&', "&amp;").replace('<', "&lt;");
    if value.contains('"') && !value.contains('\'') {
        format!("'{text}'")
    } else {
        format!("\"{}\"", text.replace('"', "&quot;"))
    }
}

fn hostile_robot() -> Hostile {
    // Eight links (base, six moving, tool) and seven joints (six moving, one fixed).
    let links: Vec<String> = (0..8)
        .map(|i| match PAYLOADS.get(i) {
            Some(p) => p.to_string(),
            None => format!("{} link {i}", PAYLOADS[i % PAYLOADS.len()]),
        })
        .collect();
    let mut joints: Vec<String> = (1..=5).map(|i| format!("{} j{i}", PAYLOADS[i])).collect();
    joints.push(BREAKOUT.to_string());
    joints.push(format!("{} j7", PAYLOADS[0]));
    let half_pi = std::f64::consts::FRAC_PI_2;
    // UR5's geometry. Joints 1, 3, 4 and 5 are continuous; joint 2 is revolute with ±2π
    // limits (a `<`-payload name on a joint that needs a <limit>, which entity decoding in
    // the pre-scan must match); the sixth is revolute with lower = upper = 0 (free, with a
    // warning that quotes its name).
    let specs: [(&str, [f64; 3], [f64; 3], &str); 7] = [
        ("continuous", [0.0, 0.0, 0.089159], [0.0; 3], "0 0 1"),
        ("revolute", [0.0, 0.13585, 0.0], [0.0, half_pi, 0.0], "0 1 0"),
        ("continuous", [0.0, -0.1197, 0.425], [0.0; 3], "0 1 0"),
        ("continuous", [0.0, 0.0, 0.39225], [0.0, half_pi, 0.0], "0 1 0"),
        ("continuous", [0.0, 0.093, 0.0], [0.0; 3], "0 0 1"),
        ("revolute", [0.0, 0.0, 0.09465], [0.0; 3], "0 1 0"),
        ("fixed", [0.0, 0.0823, 0.0], [-half_pi, 0.0, 0.0], ""),
    ];
    let mut urdf = format!("<?xml version=\"1.0\"?>\n<robot name={}>\n", xml_attr(PAYLOADS[0]));
    urdf += &format!(
        "  <link name={}><visual><origin xyz=\"0 0 0.03\"/><geometry><cylinder radius=\"0.08\" length=\"0.06\"/></geometry></visual></link>\n",
        xml_attr(&links[0])
    );
    for link in &links[1..] {
        urdf += &format!("  <link name={}/>\n", xml_attr(link));
    }
    for (i, (kind, xyz, rpy, axis)) in specs.iter().enumerate() {
        let f = |v: &[f64; 3]| v.map(|x| x.to_string()).join(" ");
        urdf += &format!(
            "  <joint name={} type=\"{kind}\">\n    <parent link={}/>\n    <child link={}/>\n    <origin xyz=\"{}\" rpy=\"{}\"/>\n",
            xml_attr(&joints[i]),
            xml_attr(&links[i]),
            xml_attr(&links[i + 1]),
            f(xyz),
            f(rpy),
        );
        if !axis.is_empty() {
            urdf += &format!("    <axis xyz=\"{axis}\"/>\n");
        }
        if *kind == "revolute" {
            let range = if i == 1 { "-6.2831 6.2831" } else { "0 0" };
            let (lower, upper) = range.split_once(' ').unwrap();
            urdf += &format!("    <limit lower=\"{lower}\" upper=\"{upper}\" effort=\"28\" velocity=\"3.2\"/>\n");
        }
        urdf += "  </joint>\n";
    }
    urdf += "</robot>\n";
    Hostile {
        robot: PAYLOADS[0].to_string(),
        links,
        joints,
        urdf,
    }
}

#[tokio::test]
#[ignore = "needs Chromium and chromedriver: run by .ci/run with --include-ignored"]
async fn names_from_a_urdf_are_shown_as_text_and_never_run() {
    let _one_browser = BROWSER.lock().await;
    let (app, _dir) = helpers::spawn_app().await;
    let hostile = hostile_robot();
    let summary = upload(&app, hostile.urdf.clone()).await;
    let id = summary["id"].as_str().unwrap().to_string();
    assert_eq!(summary["name"], json!(hostile.robot));
    assert_eq!(summary["links"].as_array().unwrap().len(), hostile.links.len());
    let tip = hostile.links.last().unwrap().clone();
    assert_eq!(summary["default_chain"]["tip"], json!(tip), "{summary}");
    let warnings: Vec<String> = serde_json::from_value(summary["warnings"].clone()).unwrap();
    assert_eq!(warnings.len(), 1, "{warnings:?}");
    assert!(warnings[0].contains(&hostile.joints[5]), "{warnings:?}");

    let (_driver, client) = start_browser().await;
    client.goto(&app.url("/")).await.unwrap();
    wait_ready(&client).await;
    watch_csp(&client).await;
    let robot_options = texts(&client, "#robot-select option").await;
    assert!(
        robot_options
            .iter()
            .any(|o| o.starts_with(&format!("{} · ", hostile.robot))),
        "{robot_options:?}"
    );
    choose_robot(&client, &id, &hostile.links[0]).await;
    assert!(text(&client, "#status")
        .await
        .starts_with(&format!("{}: ", hostile.robot)));

    // Joint rows: the names, each in an element of its own, as text.
    let names = texts(&client, "#joints .name").await;
    assert_eq!(names, hostile.joints[..6], "the joint rows");
    let labels = js(
        &client,
        "return [...document.querySelectorAll('#joints input[type=number]')].map((e) => e.getAttribute('aria-label'))",
        vec![],
    )
    .await;
    for (i, name) in hostile.joints[..6].iter().enumerate() {
        assert_eq!(labels[i], json!(format!("q{} {name} value (rad)", i + 1)));
    }
    assert_eq!(
        text(&client, "#chain-label").await,
        format!("{} → {tip}: 6 joints", hostile.links[0])
    );

    // The kinematic tree: one button per link, the joints' labels.
    assert_eq!(texts(&client, "#tree button").await, hostile.links, "the tree");
    let joint_labels = texts(&client, "#tree .joint-label").await;
    for (i, name) in hostile.joints.iter().enumerate() {
        let kind = match i {
            1 | 5 => "revolute",
            6 => "fixed",
            _ => "continuous",
        };
        assert!(
            joint_labels.contains(&format!("{name} ({kind})")),
            "{name} in {joint_labels:?}"
        );
    }

    // Base and tip lists.
    assert_eq!(texts(&client, "#base-select option").await, hostile.links);
    let tips = texts(&client, "#tip-select option").await;
    // The service names each tip's IK method.
    assert!(tips.contains(&format!("{tip} (end link, analytic IK)")), "{tips:?}");
    for link in &hostile.links[..7] {
        assert!(tips.contains(link), "{link} in {tips:?}");
    }

    // The warnings panel: the warning, as text.
    assert!(client
        .find(Locator::Id("warnings"))
        .await
        .unwrap()
        .is_displayed()
        .await
        .unwrap());
    assert_eq!(texts(&client, "#warnings-list li").await, warnings);

    // A link's frame and its label in the 3D view.
    for (i, link) in [3usize, 1, 4].iter().map(|&i| (i, &hostile.links[i])) {
        let button = format!("//div[@id='tree']//button[.={}]", xpath_literal(link));
        click(&client, Locator::XPath(&button)).await;
        wait_for("the frame readout", || async {
            text(&client, "#frame-title").await == format!("Frame of {link} in {}", hostile.links[0])
        })
        .await;
        wait_for(&format!("the label of link {i}"), || async {
            texts(&client, ".frame-label").await.contains(link)
        })
        .await;
    }
    assert_eq!(texts(&client, ".frame-label").await.len(), 3);

    // Choose another tip from the list (by position: the names hold quotes), then back.
    let index = tips.iter().position(|t| t == &hostile.links[6]).unwrap();
    select_index(&client, "tip-select", index).await;
    wait_for("the shorter chain", || async {
        text(&client, "#chain-label").await == format!("{} → {}: 6 joints", hostile.links[0], hostile.links[6])
    })
    .await;
    let index = tips
        .iter()
        .position(|t| t == &format!("{tip} (end link, analytic IK)"))
        .unwrap();
    select_index(&client, "tip-select", index).await;
    wait_for("the whole chain", || async {
        text(&client, "#chain-label").await == format!("{} → {tip}: 6 joints", hostile.links[0])
    })
    .await;
    // The chosen frames survive a change of chain.
    wait_for("three frame labels", || async {
        let mut labels = texts(&client, ".frame-label").await;
        labels.sort();
        let mut want = vec![
            hostile.links[1].clone(),
            hostile.links[3].clone(),
            hostile.links[4].clone(),
        ];
        want.sort();
        labels == want
    })
    .await;

    // IK: eight solutions; the joint names are the columns' titles; labels of every solution.
    click(&client, Locator::Id("solve-ik")).await;
    wait_for("eight solutions", || async { solution_rows(&client).await == 8 }).await;
    let titles = js(
        &client,
        "return [...document.querySelectorAll('#solutions thead th')].map((th) => th.title)",
        vec![],
    )
    .await;
    for (i, name) in hostile.joints[..6].iter().enumerate() {
        assert_eq!(titles[i + 1], json!(format!("{name} (rad)")));
    }
    click(&client, Locator::Id("show-all")).await;
    wait_for("eight labels", || async {
        texts(&client, ".ghost-label").await.len() == 8
    })
    .await;
    let copied = copied(&client, "copy-ik-json").await;
    let copied: Value = serde_json::from_str(&copied).unwrap();
    assert_eq!(copied["joints"], json!(hostile.joints[..6]));
    tokio::time::sleep(Duration::from_millis(500)).await;
    js(&client, "window.scrollTo(0, 0); return true", vec![]).await;
    fit_page_height(&client, 1280).await;
    screenshot(&client, "dashboard-hostile-names.png").await;
    set_viewport(&client, 1280, 720).await;

    // Nothing ran, nothing was parsed as HTML: no element the payloads would create.
    assert!(!xss_fired(&client).await, "a payload ran");
    let foreign = js(
        &client,
        "return [document.querySelectorAll('img, svg, iframe, object, embed, style, b').length, \
         document.scripts.length]",
        vec![],
    )
    .await;
    // One script: the page's module (no inline script at all).
    assert_eq!(
        foreign,
        json!([0, 1]),
        "elements from the payloads (or scripts) appeared"
    );
    for payload in PAYLOADS.iter().chain([&BREAKOUT]) {
        let shown = js(
            &client,
            "return document.body.textContent.includes(arguments[0])",
            vec![json!(payload)],
        )
        .await;
        assert_eq!(shown, json!(true), "{payload} is not shown as text");
    }

    // Another robot: no label of these links stays, the IK target follows.
    let x = number(&client, "#pose-0-3").await;
    click(&client, Locator::Css("input[name=target-mode][value=rpy]")).await;
    assert!((input_value(&client, "#target-x").await - x).abs() < 1e-4);
    choose_robot(&client, "cobot", "base_link → link_6").await;
    assert_eq!(texts(&client, ".frame-label").await, Vec::<String>::new());
    assert_eq!(texts(&client, ".ghost-label").await, Vec::<String>::new());
    assert!((input_value(&client, "#target-x").await - 1.0555).abs() < 1e-4);
    assert!(!client
        .find(Locator::Id("warnings"))
        .await
        .unwrap()
        .is_displayed()
        .await
        .unwrap());
    let viewport_text = text(&client, "#viewport").await;
    assert!(viewport_text.trim().is_empty(), "left in the 3D view: {viewport_text}");
    assert!(!xss_fired(&client).await, "a payload ran");
    assert_no_csp_violations(&client).await;

    // Fields the API may gain (an IK method per candidate tip, FK warnings, absent branches
    // with a reason, no branch at all) are shown, as text, when they come; the page is fed
    // them by wrapping its fetch.
    js(
        &client,
        r#"const [warning, reason] = arguments;
        const original = window.fetch;
        window.fetch = async (path, init) => {
          const response = await original(path, init);
          const url = String(path);
          if (!response.ok || !/^\/(fk|ik|robots\/)/.test(url)) return response;
          const data = await response.json();
          if (url.startsWith('/robots/')) data.candidate_tips.forEach((t, i) => (t.ik = i === 0 ? 'analytic' : null));
          if (url === '/fk' && data.pose) data.warnings = [warning];
          if (url === '/ik') {
            data.missing = [{ branch: { shoulder: 'front', wrist: 'negative', elbow: 'positive' }, reason }];
            data.details[1].branch = null;
            delete data.details[2].branch;
          }
          return new Response(JSON.stringify(data), { status: response.status, headers: { 'content-type': 'application/json' } });
        };
        return true"#,
        vec![json!(PAYLOADS[2]), json!(PAYLOADS[3])],
    )
    .await;
    click(&client, Locator::Css("input[name=target-mode][value=current]")).await;
    choose_robot(&client, &id, &hostile.links[0]).await;
    let tips = texts(&client, "#tip-select option").await;
    assert!(tips.contains(&format!("{tip} (end link, analytic IK)")), "{tips:?}");
    wait_for("the FK warning", || async {
        texts(&client, "#fk-warnings li").await == [PAYLOADS[2]]
    })
    .await;
    assert!(client
        .find(Locator::Id("fk-warnings"))
        .await
        .unwrap()
        .is_displayed()
        .await
        .unwrap());
    click(&client, Locator::Id("solve-ik")).await;
    wait_for("eight solutions", || async { solution_rows(&client).await == 8 }).await;
    let branches = texts(&client, "#solutions tbody td:nth-child(8)").await;
    assert_eq!(branches[..3], ["front + +", "—", "—"], "{branches:?}");
    assert_eq!(
        texts(&client, "#ik-missing-list li").await,
        [format!(
            "front − + (shoulder front, wrist negative, elbow positive): {}",
            PAYLOADS[3]
        )]
    );
    assert!(client
        .find(Locator::Id("ik-missing"))
        .await
        .unwrap()
        .is_displayed()
        .await
        .unwrap());
    assert!(!xss_fired(&client).await, "a payload ran");
    let foreign = js(
        &client,
        "return document.querySelectorAll('img, svg, iframe, script:not([src])').length",
        vec![],
    )
    .await;
    assert_eq!(foreign, json!(0));
    assert_no_csp_violations(&client).await;

    client.close().await.unwrap();
    app.stop().await;
}

/// UR5 with its last joint's limits written as 0, 0 (a warning: exporters write free joints so).
fn ur5_with_a_free_wrist() -> String {
    let urdf = helpers::fixture("ur5_robot.urdf");
    let wrist = urdf.find("<joint name=\"wrist_3_joint\"").unwrap();
    let start = wrist + urdf[wrist..].find("<limit").unwrap();
    let end = start + urdf[start..].find("/>").unwrap() + 2;
    let urdf = format!(
        "{}<limit effort=\"28.0\" lower=\"0\" upper=\"0\" velocity=\"3.2\"/>{}",
        &urdf[..start],
        &urdf[end..]
    );
    urdf.replacen("<robot name=\"ur5\"", "<robot name=\"ur5 (free wrist 3)\"", 1)
}

#[tokio::test]
#[ignore = "needs Chromium and chromedriver: run by .ci/run with --include-ignored"]
async fn dashboard_copies_flags_limits_shows_degrees_and_fits_every_width() {
    let _one_browser = BROWSER.lock().await;
    let (app, _dir) = helpers::spawn_app().await;
    let summary = upload(&app, ur5_with_a_free_wrist()).await;
    let id = summary["id"].as_str().unwrap().to_string();
    let tip = summary["default_chain"]["tip"].as_str().unwrap().to_string();
    let base = summary["default_chain"]["base"].as_str().unwrap().to_string();
    let warnings: Vec<String> = serde_json::from_value(summary["warnings"].clone()).unwrap();
    assert_eq!(warnings.len(), 1, "{warnings:?}");

    let (_driver, client) = start_browser().await;
    set_viewport(&client, 1400, 900).await;
    client.goto(&app.url("/")).await.unwrap();
    wait_ready(&client).await;
    watch_csp(&client).await;
    choose_robot(&client, &id, &format!("{base} → {tip}")).await;
    assert_eq!(texts(&client, "#warnings-list li").await, warnings);
    assert!(warnings[0].contains("wrist_3_joint"));

    // The start pose is generic, inside the limits: no box is flagged, IK has eight solutions.
    for (j, want) in GENERIC_Q.iter().enumerate() {
        assert!((input_value(&client, &format!("#qn-{j}")).await - want).abs() < 1e-9);
        assert!(!has_class(&client, &format!("#qn-{j}"), "out-of-limits").await);
    }
    let fk = app
        .post_json("/fk", &json!({"robot": id, "base": base, "tip": tip, "q": GENERIC_Q}))
        .await
        .json::<Value>()
        .await
        .unwrap();
    let pose = rows(&fk["pose"]);
    let ik = app
        .post_json(
            "/ik",
            &json!({"robot": id, "base": base, "tip": tip, "target": fk["pose"]}),
        )
        .await
        .json::<Value>()
        .await
        .unwrap();
    let solutions = rows(&ik["solutions"]);
    assert_eq!(solutions.len(), 8, "UR5 at the start pose has eight IK solutions: {ik}");
    click(&client, Locator::Id("solve-ik")).await;
    wait_for("eight solutions", || async { solution_rows(&client).await == 8 }).await;
    assert_rows_close(&ik_rows(&client).await, &solutions, 5.1e-5, "the IK table (rad)");

    // Copy as MATLAB and as JSON, at full precision.
    let matlab = copied(&client, "copy-pose-matlab").await;
    assert!(
        matlab.starts_with("T = [") && matlab.ends_with("];") && matlab.matches("; ").count() == 3,
        "{matlab}"
    );
    assert_rows_close(&parse_matlab(&matlab, "T"), &pose, 1e-12, "the copied pose");
    assert!(
        matlab
            .split(['[', ' ', ';', ']'])
            .any(|v| v.trim_start_matches('-').len() > 12),
        "the pose is copied rounded: {matlab}"
    );
    assert_eq!(
        js(&client, "return document.body.dataset.copiedVia", vec![])
            .await
            .as_str()
            .map(|v| v != "failed"),
        Some(true)
    );
    let json_pose: Value = serde_json::from_str(&copied(&client, "copy-pose-json").await).unwrap();
    assert_rows_close(&rows(&json_pose), &pose, 1e-12, "the pose copied as JSON");
    let q_matlab = copied(&client, "copy-ik-matlab").await;
    assert!(
        q_matlab.starts_with("Q = [") && q_matlab.matches("; ").count() == 7,
        "{q_matlab}"
    );
    assert_rows_close(&parse_matlab(&q_matlab, "Q"), &solutions, 1e-12, "the copied solutions");
    let q_json: Value = serde_json::from_str(&copied(&client, "copy-ik-json").await).unwrap();
    assert_eq!(q_json["joints"], ik["joints"]);
    assert_rows_close(
        &rows(&q_json["solutions"]),
        &solutions,
        1e-12,
        "the solutions copied as JSON",
    );

    // Without the clipboard API (an insecure page, say) the selected-textarea fallback copies.
    js(
        &client,
        "Object.defineProperty(Navigator.prototype, 'clipboard', { get: () => undefined, configurable: true }); return true",
        vec![],
    )
    .await;
    let again = copied(&client, "copy-pose-matlab").await;
    assert_eq!(again, matlab);
    assert_eq!(
        js(&client, "return document.body.dataset.copiedVia", vec![]).await,
        json!("textarea")
    );
    assert_eq!(
        texts(&client, "#copy-buffer").await.len(),
        0,
        "the fallback textarea is removed"
    );

    // Degrees: the boxes, the sliders and the table show degrees; q stays in radians.
    click(&client, Locator::Id("unit-deg")).await;
    wait_for("degrees", || async {
        (input_value(&client, "#qn-0").await - GENERIC_Q[0].to_degrees()).abs() < 1e-3
    })
    .await;
    // The slider moves in steps of 0.01°.
    assert!((input_value(&client, "#q-0").await - GENERIC_Q[0].to_degrees()).abs() < 0.0051);
    assert!(text(&client, "#joints .joint:nth-child(1) label")
        .await
        .ends_with("(revolute, deg)"));
    let in_degrees: Vec<Vec<f64>> = solutions
        .iter()
        .map(|r| r.iter().map(|v| v.to_degrees()).collect())
        .collect();
    assert_rows_close(&ik_rows(&client).await, &in_degrees, 5.1e-4, "the IK table (deg)");
    assert_rows_close(
        &parse_matlab(&copied(&client, "copy-ik-matlab").await, "Q"),
        &solutions,
        1e-12,
        "copied in radians",
    );

    // A value outside the limits (elbow: ±180°) is flagged, and sent in radians.
    let elbow = client.find(Locator::Css("#qn-2")).await.unwrap();
    elbow.clear().await.unwrap();
    elbow.send_keys(&format!("200{}", char::from(Key::Tab))).await.unwrap();
    wait_for("the limit flag", || async {
        has_class(&client, "#qn-2", "out-of-limits").await
    })
    .await;
    assert!(prop(&client, "#qn-2", "title")
        .await
        .starts_with("Outside the joint limits [-180.000, 180.000] deg"));
    assert_eq!(prop(&client, "#qn-2", "ariaInvalid").await, "true");
    for j in [0, 1, 3, 4, 5] {
        assert!(
            !has_class(&client, &format!("#qn-{j}"), "out-of-limits").await,
            "q{}",
            j + 1
        );
    }
    let mut q = GENERIC_Q;
    q[2] = 200f64.to_radians();
    let fk200 = app
        .post_json("/fk", &json!({"robot": id, "base": base, "tip": tip, "q": q}))
        .await
        .json::<Value>()
        .await
        .unwrap();
    let want = fk200["pose"][0][3].as_f64().unwrap();
    wait_for("the pose at q3 = 200°", || async {
        (number(&client, "#pose-0-3").await - want).abs() < 1.5e-4
    })
    .await;
    click(&client, Locator::Id("solve-ik")).await;
    wait_for("the solutions at q3 = 200°", || async {
        text(&client, "#ik-summary").await.contains("joint values in deg")
    })
    .await;
    click(&client, Locator::Css("#tree button[data-link='forearm_link']")).await;

    // Every width: nothing sticks out, the 3D view is usable, the header is whole.
    for (width, height) in [(1400, 900), (1024, 768), (390, 844)] {
        set_viewport(&client, width, height).await;
        assert_fits(&client, width).await;
        let (w, h) = viewport_size(&client).await;
        let min_width = if width < 700 {
            f64::from(width) - 60.0
        } else {
            0.45 * f64::from(width)
        };
        assert!(w >= min_width, "3D view {w} px wide at {width}");
        assert!(h >= 0.5 * f64::from(height), "3D view {h} px high at {width}×{height}");
        let header = js(
            &client,
            "return document.querySelector('header.bar').getBoundingClientRect().bottom",
            vec![],
        )
        .await;
        assert!(
            header.as_f64().unwrap() < f64::from(height) * 0.4,
            "the header fills the screen at {width}"
        );
        // The whole page, with the copy feedback on show.
        fit_page_height(&client, width).await;
        assert_fits(&client, width).await;
        let t = parse_matlab(&copied(&client, "copy-pose-matlab").await, "T");
        assert_rows_close(&t, &rows(&fk200["pose"]), 1e-12, "the pose at q3 = 200°");
        screenshot(&client, &format!("dashboard-{width}.png")).await;
    }
    assert_no_csp_violations(&client).await;

    client.close().await.unwrap();
    app.stop().await;
}

#[tokio::test]
#[ignore = "needs Chromium and chromedriver: run by .ci/run with --include-ignored"]
async fn panda_is_solved_numerically_and_the_irb120_in_closed_form_in_the_dashboard() {
    let _one_browser = BROWSER.lock().await;
    let dir = tempfile::tempdir().unwrap();
    let mut config = urdfkin::app::Config::with_data_dir(dir.path());
    // Debug builds are slow; the default 20 ms budget is for release builds.
    config.ik_time_budget_ms = 10_000;
    let app = helpers::spawn_app_with(config).await;
    let (_driver, client) = start_browser().await;
    set_viewport(&client, 1400, 900).await;
    client.goto(&app.url("/")).await.unwrap();
    wait_ready(&client).await;
    watch_csp(&client).await;
    // Panda (7 joints) has no closed form; the IRB 120 (spherical wrist) has one, with branches.
    for (file, shot, method) in [
        ("panda.urdf", "dashboard-panda-numeric.png", "numeric"),
        (
            "irb120.urdf",
            "dashboard-irb120-analytic.png",
            "spherical_wrist_two_parallel",
        ),
    ] {
        let summary = upload(&app, helpers::fixture(file)).await;
        let id = summary["id"].as_str().unwrap().to_string();
        let chain = &summary["default_chain"];
        let numeric = method == "numeric";
        assert_eq!(
            chain["ik"]["method"],
            if numeric { "numeric" } else { "analytic" },
            "{file}"
        );
        client.refresh().await.unwrap();
        wait_ready(&client).await;
        watch_csp(&client).await;
        let (base, tip) = (chain["base"].as_str().unwrap(), chain["tip"].as_str().unwrap());
        choose_robot(&client, &id, &format!("{base} → {tip}")).await;
        click(&client, Locator::Id("solve-ik")).await;
        wait_for("IK solutions", || async { solution_rows(&client).await > 0 }).await;
        let status = text(&client, "#status").await;
        assert!(status.contains(&format!("({method})")), "{file}: {status}");
        // One row per solution (the API checks each reproduces the pose); branches only
        // where the family has them.
        let rows = ik_rows(&client).await;
        let dof = chain["dof"].as_u64().unwrap() as usize;
        assert!(rows.iter().all(|r| r.len() == dof.min(6)), "{file}: {rows:?}");
        let table = text(&client, "#solutions tbody").await;
        if numeric {
            assert!(table.contains('—'), "no branch for numeric solutions");
        } else {
            assert!(
                table.contains("front up no flip"),
                "{file}: branch labels missing: {table}"
            );
            screenshot(&client, shot).await;
            // The method selector: the same target numerically, as a cross-check.
            select_value(&client, "ik-method", "numeric").await;
            click(&client, Locator::Id("solve-ik")).await;
            wait_for("numeric solutions", || async {
                text(&client, "#status").await.contains("(numeric)")
            })
            .await;
            assert!(solution_rows(&client).await > 0);
            select_value(&client, "ik-method", "auto").await;
        }
        assert!(!xss_fired(&client).await);
        if numeric {
            screenshot(&client, shot).await;
        }
    }
    // A position-only target (the orientation free) from the dashboard's own form.
    click(&client, Locator::Css("input[name=target-mode][value=position]")).await;
    assert!(
        js(
            &client,
            "return document.getElementById('target-angles').hidden",
            vec![]
        )
        .await
            == json!(true),
        "the angles stay hidden for a position-only target"
    );
    click(&client, Locator::Id("solve-ik")).await;
    wait_for("position-only solutions", || async {
        text(&client, "#status").await.contains("(numeric)") && solution_rows(&client).await > 0
    })
    .await;
    // A position and a tool axis (the tip's z pointing down), the roll free.
    click(&client, Locator::Css("input[name=target-mode][value=direction]")).await;
    let shown = js(
        &client,
        "return [document.getElementById('target-direction').hidden, document.getElementById('target-angles').hidden]",
        vec![],
    )
    .await;
    assert_eq!(shown, json!([false, true]), "the direction replaces the angles");
    click(&client, Locator::Id("solve-ik")).await;
    wait_for("tool-axis solutions", || async {
        text(&client, "#status").await.contains("(numeric)") && solution_rows(&client).await > 0
    })
    .await;
    // Out of reach: no solution, and the closest configuration listed as not a solution.
    click(&client, Locator::Css("input[name=target-mode][value=position]")).await;
    js(&client, "document.getElementById('target-x').value = '5'", vec![]).await;
    click(&client, Locator::Id("solve-ik")).await;
    wait_for("the closest configuration", || async {
        js(
            &client,
            "return document.querySelectorAll('#solutions tbody tr.closest').length",
            vec![],
        )
        .await
            == json!(1)
    })
    .await;
    assert!(text(&client, "#ik-summary").await.contains("No solution"));
    assert!(text(&client, "#solutions tbody").await.contains("not a solution"));
    screenshot(&client, "dashboard-closest.png").await;
    assert_no_csp_violations(&client).await;
    app.stop().await;
}

/// A three-joint arm with masses: a shoulder whose effort limit (0.5 N·m) its own weight
/// exceeds, an elbow without a limit (continuous, no `<limit>`) and a prismatic slide.
/// `inertial` false leaves out every `<inertial>` (a chain that moves no mass).
fn weak_arm(name: &str, inertial: bool) -> String {
    let mass = |kg: f64, x: f64| {
        if inertial {
            format!(
                "<inertial><origin xyz=\"{x} 0 0\"/><mass value=\"{kg}\"/>\
                 <inertia ixx=\"0.01\" iyy=\"0.01\" izz=\"0.01\" ixy=\"0\" ixz=\"0\" iyz=\"0\"/></inertial>"
            )
        } else {
            String::new()
        }
    };
    format!(
        r#"<?xml version="1.0"?>
<robot name="{name}">
  <link name="base"/>
  <link name="upper">{}</link>
  <link name="lower">{}</link>
  <link name="carriage">{}</link>
  <joint name="shoulder" type="revolute"><parent link="base"/><child link="upper"/>
    <axis xyz="0 1 0"/><limit lower="-3" upper="3" effort="0.5" velocity="1"/></joint>
  <joint name="elbow" type="continuous"><parent link="upper"/><child link="lower"/>
    <origin xyz="0.5 0 0"/><axis xyz="0 1 0"/></joint>
  <joint name="slide" type="prismatic"><parent link="lower"/><child link="carriage"/>
    <origin xyz="0.4 0 0"/><axis xyz="0 0 1"/><limit lower="-0.1" upper="0.1" effort="100" velocity="1"/></joint>
</robot>
"#,
        mass(2.0, 0.25),
        mass(1.0, 0.2),
        mass(0.5, 0.0)
    )
}

/// `v` as the dashboard shows a torque: three decimals, no "-0.000".
fn torque_text(v: f64, unit: &str) -> String {
    let s = format!("{v:.3}");
    let s = if s == "-0.000" { "0.000".to_string() } else { s };
    format!("{s} {unit}")
}

/// What the dynamics panel shows, row by row (the bars' widths and the ticks' offsets in
/// percent of the track, as the browser keeps them: to about six digits).
async fn torque_rows(client: &Client) -> Vec<Value> {
    let value = js(
        client,
        "return [...document.querySelectorAll('#torques li.torque')].map((li) => ({ \
           joint: li.dataset.joint, tau: Number(li.dataset.tau), title: li.title, \
           name: li.querySelector('.name').textContent, \
           value: li.querySelector('.torque-value').textContent, \
           limit: li.querySelector('.torque-limit').textContent, \
           over: li.classList.contains('over-limit'), \
           bar: parseFloat(li.querySelector('.torque-bar').style.width), \
           negative: li.querySelector('.torque-bar').classList.contains('negative'), \
           marks: [...li.querySelectorAll('.effort-mark')].map((m) => parseFloat(m.style.left)) }))",
        vec![],
    )
    .await;
    value.as_array().unwrap().clone()
}

fn floats(value: &Value) -> Vec<f64> {
    serde_json::from_value(value.clone()).unwrap()
}

async fn gravity(app: &helpers::TestApp, robot: &str, q: &[f64]) -> Value {
    let response = app.post_json("/gravity", &json!({"robot": robot, "q": q})).await;
    assert_eq!(response.status().as_u16(), 200);
    response.json().await.unwrap()
}

/// Waits until the panel shows `answer`'s torques, rounded as the dashboard rounds them.
async fn wait_for_torques(client: &Client, answer: &Value, units: &[&str], what: &str) {
    let tau: Vec<f64> = serde_json::from_value(answer["tau"].clone()).unwrap();
    let want: Vec<String> = tau.iter().zip(units).map(|(&t, u)| torque_text(t, u)).collect();
    wait_for(what, || async { texts(client, "#torques .torque-value").await == want }).await;
    let rows = torque_rows(client).await;
    for (i, row) in rows.iter().enumerate() {
        assert_eq!(row["joint"], answer["joints"][i], "{what}: row {i}");
        assert_eq!(row["name"], answer["joints"][i], "{what}: row {i}");
        // The full value rides along with the rounded one.
        assert_eq!(row["tau"].as_f64().unwrap(), tau[i], "{what}: row {i}");
    }
}

#[tokio::test]
#[ignore = "needs Chromium and chromedriver: run by .ci/run with --include-ignored"]
async fn dashboard_shows_gravity_torques_against_the_effort_limits() {
    let _one_browser = BROWSER.lock().await;
    let (app, _dir) = helpers::spawn_app().await;
    let summary = upload(&app, weak_arm("weak arm", true)).await;
    let weak = summary["id"].as_str().unwrap().to_string();
    assert_eq!(summary["default_chain"]["tip"], json!("carriage"), "{summary}");
    let summary = upload(&app, weak_arm("massless arm", false)).await;
    let massless = summary["id"].as_str().unwrap().to_string();

    let (_driver, client) = start_browser().await;
    set_viewport(&client, 1400, 900).await;
    client.goto(&app.url("/")).await.unwrap();
    wait_ready(&client).await;
    watch_csp(&client).await;

    // The course cobot: one bar per joint, the values /gravity answers for the same q.
    wait_for("six torque bars", || async { torque_rows(&client).await.len() == 6 }).await;
    let cobot_units = ["N·m"; 6];
    let answer = gravity(&app, "cobot", &COURSE_Q).await;
    wait_for_torques(&client, &answer, &cobot_units, "the torques at the course pose").await;
    assert_eq!(
        js(
            &client,
            "return document.getElementById('dynamics-warnings').hidden",
            vec![]
        )
        .await,
        json!(true),
        "no warning at the course pose: {answer}"
    );
    // Every cobot joint has an effort limit (150 N·m for the first three, 28 for the wrist):
    // ticks at ±limit, the bar |τ| against 1.25 × the limit.
    let tau: Vec<f64> = serde_json::from_value(answer["tau"].clone()).unwrap();
    for (i, row) in torque_rows(&client).await.iter().enumerate() {
        let effort = if i < 3 { 150.0 } else { 28.0 };
        let share = (100.0 * tau[i].abs() / effort).round();
        assert_eq!(row["limit"], json!(format!("limit ±{effort} N·m · {share} %")), "{row}");
        assert_eq!(floats(&row["marks"]), [10.0, 90.0], "{row}");
        assert_eq!(row["over"], json!(false), "{row}");
        let bar = row["bar"].as_f64().unwrap();
        assert!((bar - 40.0 * tau[i].abs() / effort).abs() < 1e-3, "{row}");
        assert_eq!(row["negative"], json!(tau[i] < 0.0), "{row}");
        assert!(row["title"].as_str().unwrap().contains("of its effort limit"), "{row}");
    }
    assert!(
        tau.iter().any(|t| t.abs() > 1.0),
        "the course pose loads the joints: {answer}"
    );

    // A slider moves: the torques follow. (It snaps to its steps from its minimum, so q is
    // what it holds, not quite 0.3.)
    let mut q = COURSE_Q;
    let held = js(
        &client,
        "const s = document.getElementById('q-1'); s.value = '0.3'; \
         s.dispatchEvent(new Event('input', { bubbles: true })); return s.value",
        vec![],
    )
    .await;
    q[1] = held.as_str().unwrap().parse().unwrap();
    assert!((q[1] - 0.3).abs() < 1e-4, "{held}");
    let moved = gravity(&app, "cobot", &q).await;
    assert_ne!(moved["tau"], answer["tau"]);
    wait_for_torques(&client, &moved, &cobot_units, "the torques after the slider").await;

    // A number box: the same.
    q[2] = -0.5;
    let elbow = client.find(Locator::Css("#qn-2")).await.unwrap();
    elbow.clear().await.unwrap();
    elbow.send_keys(&format!("-0.5{}", char::from(Key::Tab))).await.unwrap();
    let typed = gravity(&app, "cobot", &q).await;
    wait_for_torques(&client, &typed, &cobot_units, "the torques after the number box").await;

    // Choosing an IK solution poses the robot there: its torques.
    let fk = app
        .post_json("/fk", &json!({"robot": "cobot", "q": q}))
        .await
        .json::<Value>()
        .await
        .unwrap();
    let ik = app
        .post_json("/ik", &json!({"robot": "cobot", "target": fk["pose"]}))
        .await
        .json::<Value>()
        .await
        .unwrap();
    let solutions = rows(&ik["solutions"]);
    assert!(solutions.len() >= 2, "{ik}");
    click(&client, Locator::Id("solve-ik")).await;
    wait_for("the IK solutions", || async {
        solution_rows(&client).await == solutions.len()
    })
    .await;
    click(&client, Locator::Css("#solutions tbody tr:nth-child(2) button")).await;
    let chosen = gravity(&app, "cobot", &solutions[1]).await;
    wait_for_torques(&client, &chosen, &cobot_units, "the torques of solution 2").await;
    screenshot(&client, "dashboard-dynamics.png").await;

    // A joint beyond its effort limit is flagged; one without a limit says so and scales to
    // the largest torque; a prismatic joint's force is in N.
    choose_robot(&client, &weak, "base → carriage").await;
    wait_for("three torque bars", || async { torque_rows(&client).await.len() == 3 }).await;
    // The dashboard's start pose for a new robot (the slide's inside its ±0.1 m).
    let start = [0.4, 0.5, -0.1 + 0.2 * 0.62];
    let answer = gravity(&app, &weak, &start).await;
    let weak_units = ["N·m", "N·m", "N"];
    wait_for_torques(&client, &answer, &weak_units, "the weak arm's torques").await;
    let tau: Vec<f64> = serde_json::from_value(answer["tau"].clone()).unwrap();
    assert!(tau[0].abs() > 0.5 && tau[2].abs() < 100.0 && tau[2] != 0.0, "{answer}");
    let rows = torque_rows(&client).await;
    let (shoulder, elbow, slide) = (&rows[0], &rows[1], &rows[2]);
    assert_eq!(shoulder["over"], json!(true), "{shoulder}");
    assert!(has_class(&client, "#torques li.torque[data-joint=shoulder]", "over-limit").await);
    let title = shoulder["title"].as_str().unwrap();
    assert!(title.contains("beyond its effort limit of ±0.5 N·m"), "{title}");
    assert!(
        shoulder["limit"]
            .as_str()
            .unwrap()
            .starts_with("over the limit ±0.5 N·m"),
        "{shoulder}"
    );
    // Its bar fills its half of the track, the ticks inside it.
    assert_eq!(shoulder["bar"].as_f64(), Some(50.0), "{shoulder}");
    let inner = 50.0 * 0.5 / tau[0].abs();
    for (mark, want) in floats(&shoulder["marks"]).iter().zip([50.0 - inner, 50.0 + inner]) {
        assert!((mark - want).abs() < 1e-3, "{shoulder}");
    }
    assert_eq!(elbow["over"], json!(false));
    assert_eq!(elbow["limit"], json!("no effort limit"));
    assert_eq!(elbow["marks"], json!([]));
    let largest = tau.iter().fold(0.0f64, |m, t| m.max(t.abs()));
    assert!(
        (elbow["bar"].as_f64().unwrap() - 50.0 * tau[1].abs() / largest).abs() < 1e-3,
        "{elbow}"
    );
    assert_eq!(slide["over"], json!(false));
    assert!(
        slide["limit"].as_str().unwrap().starts_with("limit ±100 N · "),
        "{slide}"
    );
    // The service's warning about it, in the panel.
    let warnings: Vec<String> = serde_json::from_value(answer["warnings"].clone()).unwrap();
    assert!(
        warnings
            .iter()
            .any(|w| w.contains("beyond joint 'shoulder' effort limit")),
        "{warnings:?}"
    );
    assert_eq!(texts(&client, "#dynamics-warnings li").await, warnings);
    screenshot(&client, "dashboard-dynamics-over-limit.png").await;

    // A chain that moves no mass: zero torques, and the service's warning.
    choose_robot(&client, &massless, "base → carriage").await;
    let answer = gravity(&app, &massless, &start).await;
    wait_for_torques(&client, &answer, &weak_units, "the massless arm's torques").await;
    let warnings: Vec<String> = serde_json::from_value(answer["warnings"].clone()).unwrap();
    assert!(
        warnings
            .iter()
            .any(|w| w.contains("no link this chain moves has an <inertial>")),
        "{warnings:?}"
    );
    wait_for("the massless warning", || async {
        texts(&client, "#dynamics-warnings li").await == warnings
    })
    .await;
    assert!(torque_rows(&client)
        .await
        .iter()
        .all(|r| r["bar"].as_f64() == Some(0.0) && r["over"] == json!(false)));

    // A chain without joints: no bar, a line saying why.
    select_value(&client, "tip-select", "base").await;
    wait_for("the empty chain", || async {
        text(&client, "#chain-label").await == "base → base: no moving joints"
    })
    .await;
    wait_for("the empty state", || async {
        torque_rows(&client).await.is_empty()
            && client
                .find(Locator::Id("dynamics-empty"))
                .await
                .unwrap()
                .is_displayed()
                .await
                .unwrap()
    })
    .await;
    assert_eq!(
        text(&client, "#dynamics-empty").await,
        "base → base has no moving joints: there is no torque to show."
    );
    assert_eq!(texts(&client, "#dynamics-warnings li").await, Vec::<String>::new());
    assert_eq!(
        js(
            &client,
            "return document.getElementById('dynamics-error').hidden",
            vec![]
        )
        .await,
        json!(true)
    );
    assert_no_csp_violations(&client).await;

    client.close().await.unwrap();
    app.stop().await;
}
