//! The dashboard in real headless Chromium, driven over WebDriver (chromedriver).
//!
//! Ignored in a plain `cargo test` (a fresh machine has no Chromium); `.ci/run` installs
//! Debian's `chromium` and `chromium-driver` and runs it with `--include-ignored`.
//! Screenshots are saved under `target/screenshots/`.

#[path = "api/helpers.rs"]
#[allow(dead_code, reason = "shared with the API tests, which use more of it")]
mod helpers;

use std::net::TcpListener as StdListener;
use std::path::PathBuf;
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use fantoccini::{Client, ClientBuilder, Locator};
use serde_json::json;

const COURSE_Q: [f64; 6] = [0.5, 1.0, -0.8, 0.2, -0.4, 0.6];
#[rustfmt::skip]
const COURSE_MATRIX: [[f64; 4]; 4] = [
    [0.2674, -0.5970, 0.7563, 1.0555],
    [0.5123, -0.5767, -0.6363, 0.3742],
    [0.8161, 0.5577, 0.1516, 0.7578],
    [0.0, 0.0, 0.0, 1.0],
];

struct Driver(Child);

impl Drop for Driver {
    fn drop(&mut self) {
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
    let child = Command::new(&chromedriver)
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
            Ok(client) => return (driver, client),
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

#[tokio::test]
#[ignore = "needs Chromium and chromedriver: run by .ci/run with --include-ignored"]
async fn dashboard_shows_the_course_robot_solves_ik_and_uploads() {
    let (app, _dir) = helpers::spawn_app().await;
    let (_driver, client) = start_browser().await;
    client.goto(&app.url("/")).await.unwrap();
    wait_for("the dashboard to load", || async {
        client
            .execute("return document.body.dataset.ready === 'true'", vec![])
            .await
            .map(|v| v == json!(true))
            .unwrap_or(false)
    })
    .await;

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
    assert!(text(&client, "#chain-label").await.starts_with("world → ee_link"));

    // Choose another end link, and show a link's frame from the tree.
    client
        .find(Locator::Id("tip-select"))
        .await
        .unwrap()
        .select_by_value("tool0")
        .await
        .unwrap();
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
    tokio::time::sleep(Duration::from_millis(500)).await;
    screenshot(&client, "dashboard-ur5.png").await;

    client.close().await.unwrap();
    app.stop().await;
}
