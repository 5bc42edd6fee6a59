//! Numeric IK through the API: every chain gets solutions, each reproducing its target.

use serde_json::{json, Value};

use crate::helpers::{fixture, matrix, max_abs_diff, spawn_app_with, Lcg, TestApp};

/// A server whose numeric time budget suits a debug build (the default 20 ms is for
/// release builds; a budget that runs out is the only source of non-determinism).
async fn spawn_app() -> (TestApp, tempfile::TempDir) {
    let dir = tempfile::tempdir().unwrap();
    let mut config = urdfkin::app::Config::with_data_dir(dir.path());
    config.ik_time_budget_ms = 60_000;
    // One client uploading every fixture at once.
    config.uploads_per_minute = 0;
    (spawn_app_with(config).await, dir)
}

async fn upload(app: &TestApp, name: &str) -> String {
    let response = app.post_urdf(fixture(name)).await;
    assert!(response.status().is_success());
    response.json::<Value>().await.unwrap()["id"]
        .as_str()
        .unwrap()
        .to_string()
}

/// SO-100 uploaded, its 5-joint chain to `gripper`, and FK's answer at a fixed q.
async fn so100_pose(app: &TestApp) -> (String, Value, Value) {
    let so100 = upload(app, "example-robot-data/robots/so_arm_description/urdf/so100.urdf").await;
    let chain = json!({"robot": so100, "tip": "gripper"});
    let mut fk = chain.clone();
    fk["q"] = json!([0.3, -0.5, 0.8, 0.4, -0.2]);
    let pose = app.post_json("/fk", &fk).await.json::<Value>().await.unwrap();
    (so100, chain, pose)
}

/// For each of `count` configurations drawn within the chain's limits: FK, then IK of that
/// pose (by `method`, or what `auto` picks when `method` is `None`); every solution must
/// reproduce the pose (checked by FK again) to 1e-9. `expect` is the method the answer names.
async fn round_trips(
    app: &TestApp,
    chain: Value,
    method: Option<&str>,
    expect: &str,
    count: usize,
    rng: &mut Lcg,
) -> usize {
    // The chain's joints (an empty batch answers them), and their limits from the summary.
    let mut names = chain.clone();
    names["qs"] = json!([]);
    let names: Value = app.post_json("/fk", &names).await.json().await.unwrap();
    let robot = chain["robot"].as_str().unwrap();
    let info: Value = app.get(&format!("/robots/{robot}")).await.json().await.unwrap();
    let limits: Vec<(f64, f64)> = names["joints"]
        .as_array()
        .unwrap()
        .iter()
        .map(|name| {
            let joint = info["joints"]
                .as_array()
                .unwrap()
                .iter()
                .find(|j| &j["name"] == name)
                .unwrap();
            let lower = joint["limits"]["lower"].as_f64().unwrap_or(-3.0);
            let upper = joint["limits"]["upper"].as_f64().unwrap_or(3.0);
            (lower, upper)
        })
        .collect();
    assert!(!limits.is_empty());
    let mut solved = 0;
    for _ in 0..count {
        let q: Vec<f64> = limits.iter().map(|&(lo, hi)| rng.uniform(lo, hi)).collect();
        let mut fk = chain.clone();
        fk["q"] = json!(q);
        let pose = app.post_json("/fk", &fk).await.json::<Value>().await.unwrap()["pose"].clone();
        let mut ik = chain.clone();
        ik["target"] = pose.clone();
        ik["max_solutions"] = json!(2);
        if let Some(method) = method {
            ik["method"] = json!(method);
        }
        let answer: Value = app.post_json("/ik", &ik).await.json().await.unwrap();
        assert_eq!(answer["method"], expect, "{answer}");
        let solutions = answer["solutions"].as_array().unwrap();
        if expect == "numeric" {
            assert!(solutions.len() <= 2);
        }
        for s in solutions {
            let mut check = chain.clone();
            check["q"] = s.clone();
            let again = app.post_json("/fk", &check).await.json::<Value>().await.unwrap();
            let err = max_abs_diff(&matrix(&again["pose"]), &matrix(&pose));
            assert!(err < 1e-9, "solution {s} misses the target by {err:e}");
        }
        solved += usize::from(!solutions.is_empty());
    }
    solved
}

#[tokio::test]
async fn every_arm_is_solved_by_the_method_auto_picks_and_numerically_on_request() {
    let (app, _dir) = spawn_app().await;
    let mut rng = Lcg(42);
    let panda = upload(&app, "panda.urdf").await;
    let irb = upload(&app, "irb120.urdf").await;
    let chains = [
        (json!({"robot": panda}), None, "numeric"),
        (
            json!({"robot": irb, "base": "base_link", "tip": "tool0"}),
            None,
            "analytic",
        ),
        (
            json!({"robot": irb, "base": "world", "tip": "flange"}),
            None,
            "analytic",
        ),
        (
            json!({"robot": irb, "base": "base_link", "tip": "tool0"}),
            Some("numeric"),
            "numeric",
        ),
    ];
    for (chain, method, expect) in chains {
        let solved = round_trips(&app, chain.clone(), method, expect, 12, &mut rng).await;
        assert_eq!(solved, 12, "{chain}: solved {solved} of 12");
    }
    app.stop().await;
}

#[tokio::test]
async fn numeric_answers_are_deterministic_and_agree_with_the_closed_form() {
    let (app, _dir) = spawn_app().await;
    let q = [0.5, 1.0, -0.8, 0.2, -0.4, 0.6];
    let pose = app
        .post_json("/fk", &json!({"q": q}))
        .await
        .json::<Value>()
        .await
        .unwrap()["pose"]
        .clone();
    let numeric = json!({"target": pose, "method": "numeric", "max_solutions": 3});
    let a: Value = app.post_json("/ik", &numeric).await.json().await.unwrap();
    let b: Value = app.post_json("/ik", &numeric).await.json().await.unwrap();
    assert_eq!(a, b, "the same request must give the same answer");
    assert_eq!(a["method"], "numeric");
    assert_eq!(a["family"], Value::Null);
    assert!(a["attempts"].as_u64().unwrap() >= 1);
    assert_eq!(a["budget_exhausted"], false);
    let closed: Value = app
        .post_json("/ik", &json!({"target": pose}))
        .await
        .json()
        .await
        .unwrap();
    assert_eq!(closed["method"], "analytic");
    let closed = closed["solutions"].as_array().unwrap();
    let numeric = a["solutions"].as_array().unwrap();
    assert!(!numeric.is_empty());
    assert!(a["details"][0]["branch"].is_null());
    assert_within_closed_form(numeric, closed, "the cobot");
    app.stop().await;
}

#[tokio::test]
async fn position_only_targets_are_solved_numerically() {
    let (app, _dir) = spawn_app().await;
    let (_, chain, pose) = so100_pose(&app).await;
    let mut ik = chain.clone();
    ik["target"] = json!({"position": pose["position"]});
    let answer: Value = app.post_json("/ik", &ik).await.json().await.unwrap();
    assert_eq!(answer["method"], "numeric", "{answer}");
    let solutions = answer["solutions"].as_array().unwrap();
    assert!(!solutions.is_empty(), "{answer}");
    for s in solutions {
        let mut check = chain.clone();
        check["q"] = s.clone();
        let reached = app.post_json("/fk", &check).await.json::<Value>().await.unwrap();
        for k in 0..3 {
            let d = reached["position"][k].as_f64().unwrap() - pose["position"][k].as_f64().unwrap();
            assert!(d.abs() < 1e-9, "{s}: off by {d:e}");
        }
    }
    // On a chain with a closed form, a position-only target still goes to the numeric
    // solver; insisting on the closed form is refused, saying why.
    let target = json!({"position": [0.5, 0.2, 0.6]});
    let answer: Value = app
        .post_json("/ik", &json!({"target": target}))
        .await
        .json()
        .await
        .unwrap();
    assert_eq!(answer["method"], "numeric");
    assert!(!answer["solutions"].as_array().unwrap().is_empty());
    let problem = crate::helpers::expect_problem(
        app.post_json("/ik", &json!({"target": target, "method": "analytic"}))
            .await,
        422,
        "invalid_target",
    )
    .await;
    assert!(problem["detail"].as_str().unwrap().contains("position-only"));
    app.stop().await;
}

/// Every URDF fixture, every candidate tip (the chain from the root): IK of FK poses gets
/// solutions by the method the summary announces, each reproducing its pose to 1e-9; where a
/// closed form applies, the numeric solver's solutions belong to the closed-form set.
#[tokio::test]
async fn every_chain_of_every_fixture_is_solved() {
    let (app, _dir) = spawn_app().await;
    let root = concat!(env!("CARGO_MANIFEST_DIR"), "/tests/fixtures");
    let mut files: Vec<String> = [
        "ur5_robot.urdf",
        "panda.urdf",
        "irb120.urdf",
        "irb120_reframed.urdf",
        "puma560.urdf",
        "kuka_kr6r900sixx.urdf",
    ]
    .iter()
    .map(|f| f.to_string())
    .collect();
    let mut stack = vec![format!("{root}/example-robot-data/robots")];
    while let Some(dir) = stack.pop() {
        for entry in std::fs::read_dir(&dir).unwrap() {
            let path = entry.unwrap().path();
            if path.is_dir() {
                stack.push(path.display().to_string());
            } else if path.extension().is_some_and(|e| e == "urdf") {
                files.push(
                    path.strip_prefix(root)
                        .unwrap()
                        .display()
                        .to_string()
                        .trim_start_matches('/')
                        .to_string(),
                );
            }
        }
    }
    files.sort();
    assert!(files.len() >= 70, "{} files", files.len());
    let mut rng = Lcg(7);
    let (mut chains, mut analytic, mut refused) = (0, 0, Vec::new());
    for file in &files {
        let response = app.post_urdf(fixture(file)).await;
        if !response.status().is_success() {
            refused.push(file.clone());
            continue;
        }
        let summary: Value = response.json().await.unwrap();
        let id = summary["id"].as_str().unwrap();
        for tip in summary["candidate_tips"].as_array().unwrap() {
            let Some(method) = tip["ik"].as_str() else { continue };
            let chain = json!({"robot": id, "tip": tip["link"]});
            let solved = round_trips(&app, chain.clone(), None, method, 2, &mut rng).await;
            assert_eq!(solved, 2, "{file}: {chain}: solved {solved} of 2");
            chains += 1;
            if method == "analytic" {
                analytic += 1;
                let solved = round_trips(&app, chain.clone(), Some("numeric"), "numeric", 1, &mut rng).await;
                assert_eq!(solved, 1, "{file}: {chain}: numeric");
                numeric_within_closed_form(&app, &chain, &mut rng).await;
            }
        }
    }
    eprintln!(
        "{} files, {chains} chains ({analytic} analytic), refused: {refused:?}",
        files.len()
    );
    // The one file without a robot name is refused, with a 4xx (tested elsewhere).
    assert!(refused.len() <= 1, "refused: {refused:?}");
    assert!(chains >= 100 && analytic >= 10, "{chains} chains, {analytic} analytic");
    app.stop().await;
}

/// Every numeric solution is one of the closed-form set, modulo 2π.
fn assert_within_closed_form(numeric: &[Value], closed: &[Value], what: &str) {
    let wrap = |x: f64| (x + std::f64::consts::PI).rem_euclid(std::f64::consts::TAU) - std::f64::consts::PI;
    for s in numeric {
        let s = s.as_array().unwrap();
        let found = closed.iter().any(|c| {
            let c = c.as_array().unwrap();
            c.len() == s.len()
                && c.iter()
                    .zip(s)
                    .all(|(a, b)| wrap(a.as_f64().unwrap() - b.as_f64().unwrap()).abs() < 1e-6)
        });
        assert!(
            found,
            "{what}: numeric solution {s:?} is not in the closed-form set {closed:?}"
        );
    }
}

/// For one FK pose of `chain`: every numeric solution is in the closed-form set (modulo 2π).
async fn numeric_within_closed_form(app: &TestApp, chain: &Value, rng: &mut Lcg) {
    let mut names = chain.clone();
    names["qs"] = json!([]);
    let dof = app.post_json("/fk", &names).await.json::<Value>().await.unwrap()["joints"]
        .as_array()
        .unwrap()
        .len();
    let q: Vec<f64> = (0..dof).map(|_| rng.uniform(-1.5, 1.5)).collect();
    let mut fk = chain.clone();
    fk["q"] = json!(q);
    let pose = app.post_json("/fk", &fk).await.json::<Value>().await.unwrap()["pose"].clone();
    let mut ik = chain.clone();
    ik["target"] = pose;
    let closed: Value = app.post_json("/ik", &ik).await.json().await.unwrap();
    ik["method"] = json!("numeric");
    let numeric: Value = app.post_json("/ik", &ik).await.json().await.unwrap();
    let closed = closed["solutions"].as_array().unwrap();
    assert_within_closed_form(numeric["solutions"].as_array().unwrap(), closed, &chain.to_string());
}

/// Partial targets and the least-squares best: a 5-joint arm meets a position and a tool
/// axis exactly; a full pose it cannot meet answers no solution, a reason and the closest
/// configuration, which weights steer; bad partial targets are 4xx naming the field.
#[tokio::test]
async fn tool_axis_targets_and_the_least_squares_best() {
    let (app, _dir) = spawn_app().await;
    let (so100, chain, pose) = so100_pose(&app).await;
    let m = matrix(&pose["pose"]);
    // The tip's x axis (first column) as the direction, with an explicit tool axis.
    let direction = [m[0][0], m[1][0], m[2][0]];
    let mut ik = chain.clone();
    ik["target"] = json!({"position": pose["position"], "direction": direction, "axis": [1, 0, 0]});
    let answer: Value = app.post_json("/ik", &ik).await.json().await.unwrap();
    assert_eq!(answer["method"], "numeric", "{answer}");
    let solutions = answer["solutions"].as_array().unwrap();
    assert!(!solutions.is_empty(), "{answer}");
    for s in solutions {
        let mut check = chain.clone();
        check["q"] = s.clone();
        let reached = matrix(&app.post_json("/fk", &check).await.json::<Value>().await.unwrap()["pose"]);
        for k in 0..3 {
            assert!((reached[k][3] - m[k][3]).abs() < 1e-9, "{s}: position");
            assert!((reached[k][0] - direction[k]).abs() < 1e-9, "{s}: tool axis");
        }
    }
    assert!(answer.get("least_squares").is_none());

    // The full pose turned about its own x axis by 0.2 rad: a roll five joints lack.
    let (c, s) = (0.2f64.cos(), 0.2f64.sin());
    let turned: Vec<Vec<f64>> = (0..4)
        .map(|r| {
            let row = &m[r];
            vec![row[0], row[1] * c + row[2] * s, -row[1] * s + row[2] * c, row[3]]
        })
        .collect();
    let mut full = chain.clone();
    full["target"] = json!(turned);
    let answer: Value = app.post_json("/ik", &full).await.json().await.unwrap();
    assert_eq!(answer["solutions"], json!([]), "{answer}");
    let reason = answer["reason"].as_str().unwrap();
    assert!(
        reason.contains("5 degrees of freedom") && reason.contains("least_squares"),
        "{reason}"
    );
    let closest = &answer["least_squares"];
    assert_eq!(closest["q"].as_array().unwrap().len(), 5, "{answer}");
    let miss = |a: &Value| {
        (
            a["residual"]["position_m"].as_f64().unwrap(),
            a["residual"]["rotation_rad"].as_f64().unwrap(),
        )
    };
    let mut weighted = full.clone();
    weighted["weights"] = json!({"position": 1000, "rotation": 1});
    let position_first: Value = app.post_json("/ik", &weighted).await.json().await.unwrap();
    weighted["weights"] = json!({"position": 1, "rotation": 1000});
    let rotation_first: Value = app.post_json("/ik", &weighted).await.json().await.unwrap();
    let (p1, r1) = miss(&position_first["least_squares"]);
    let (p2, r2) = miss(&rotation_first["least_squares"]);
    assert!(p1 < p2 && r1 > r2, "weights do not steer: {p1} {r1} vs {p2} {r2}");

    // Mistakes: a zero direction, an axis without a direction, a closed form for a partial
    // target, a weight that is not positive.
    let cases = [
        (
            json!({"robot": so100, "target": {"position": [0.1, 0, 0.1], "direction": [0, 0, 0]}}),
            "invalid_target",
            "direction",
        ),
        (
            json!({"robot": so100, "target": {"position": [0.1, 0, 0.1], "axis": [0, 0, 1]}}),
            "invalid_request",
            "needs \"direction\"",
        ),
        (
            json!({"target": {"position": [0.5, 0.2, 0.6], "direction": [0, 0, -1]}, "method": "analytic"}),
            "invalid_target",
            "no closed form",
        ),
        (
            json!({"robot": so100, "target": {"position": [0.1, 0, 0.1]}, "weights": {"position": 0, "rotation": 1}}),
            "invalid_request",
            "weights.position",
        ),
    ];
    for (body, code, words) in cases {
        let problem = crate::helpers::expect_problem(app.post_json("/ik", &body).await, 422, code).await;
        let detail = problem["detail"].as_str().unwrap();
        assert!(detail.contains(words), "{body}: {detail}");
    }
    app.stop().await;
}

/// The numeric options of a request: honoured within their ranges, refused outside, naming
/// the field and the range.
#[tokio::test]
async fn numeric_options_are_honoured_and_checked() {
    let (app, _dir) = spawn_app().await;
    let panda = upload(&app, "panda.urdf").await;
    let target = json!({"position": [0.4, 0.1, 0.5], "quaternion": {"w": 0, "x": 1, "y": 0, "z": 0}});
    let body = json!({"robot": panda, "target": target, "max_solutions": 1,
        "numeric": {"tolerance": 1e-4, "max_iterations": 50, "attempts": 3, "time_budget_ms": 1000}});
    let answer: Value = app.post_json("/ik", &body).await.json().await.unwrap();
    assert!(answer["attempts"].as_u64().unwrap() <= 3, "{answer}");
    for d in answer["details"].as_array().unwrap() {
        assert!(d["residual"]["position_m"].as_f64().unwrap() <= 1e-4, "{d}");
    }
    let cases = [
        (json!({"tolerance": 0.0}), "numeric.tolerance"),
        (json!({"max_iterations": 0}), "numeric.max_iterations"),
        (json!({"attempts": 100000}), "numeric.attempts"),
        (json!({"time_budget_ms": 3_600_000}), "numeric.time_budget_ms"),
    ];
    for (numeric, field) in cases {
        let body = json!({"robot": panda, "target": target, "numeric": numeric});
        let problem = crate::helpers::expect_problem(app.post_json("/ik", &body).await, 422, "invalid_request").await;
        assert!(problem["detail"].as_str().unwrap().contains(field), "{problem}");
    }
    app.stop().await;
}

/// Targets a hostile or careless client sends: refused with a 4xx naming the field, never a
/// NaN in an answer.
#[tokio::test]
async fn implausible_targets_are_refused_naming_the_field() {
    let (app, _dir) = spawn_app().await;
    let cases = [
        (
            json!({"target": {"position": [1e155, 0, 0.5], "rpy": [0, 0, 0]}}),
            "invalid_target",
            "target",
        ),
        (
            json!({"target": {"position": [1e308, 0, 0.5]}}),
            "invalid_target",
            "target",
        ),
        (
            json!({"target": {"position": [0.5, 0, 0.5], "rpy": null}}),
            "invalid_request",
            "target",
        ),
        (
            json!({"target": {"position": [0.5, 0, 0.5], "direction": [0, 0, 0]}}),
            "invalid_target",
            "target",
        ),
        (
            json!({"target": {"position": [0.5, 0, 0.5]}, "weights": {"position": 1e-8, "rotation": 1}}),
            "invalid_request",
            "weights",
        ),
        (
            json!({"target": {"position": [0.5, 0, 0.5]}, "weights": [1, 2]}),
            "invalid_request",
            "weights",
        ),
        (
            json!({"target": [[0, 0, 0, 1], [0, 1, 0, 0], [0, 0, 1, 0], [0.5, 0, 0, 1]]}),
            "invalid_target",
            "target",
        ),
    ];
    for (body, code, field) in cases {
        let problem = crate::helpers::expect_problem(app.post_json("/ik", &body).await, 422, code).await;
        assert_eq!(problem["errors"][0]["name"], field, "{body}: {problem}");
    }
    // In a batch, the item's own error names its index.
    let batch: Value = app
        .post_json(
            "/ik",
            &json!({"targets": [{"position": [0.5, 0.2, 0.6]}, {"position": [0, 0, 1e9]}]}),
        )
        .await
        .json()
        .await
        .unwrap();
    let item = &batch["results"][1]["error"];
    assert_eq!(item["errors"][0]["name"], "targets[1]", "{batch}");
    assert!(
        !batch["results"][0]["solutions"].as_array().unwrap().is_empty(),
        "{batch}"
    );
    // Whole numbers written as floats (to JSON Schema, 2.0 is an integer) are read as such;
    // a fraction is refused, naming the field and its range.
    let position = json!({"position": [0.5, 0.2, 0.6]});
    let response = app
        .post_json(
            "/ik",
            &json!({"target": position, "max_solutions": 2.0,
                "numeric": {"attempts": 8.0, "max_iterations": 100.0, "time_budget_ms": 50.0}}),
        )
        .await;
    assert_eq!(response.status(), 200);
    for (body, field) in [
        (json!({"target": position, "max_solutions": 2.5}), "max_solutions"),
        (
            json!({"target": position, "numeric": {"attempts": -1}}),
            "numeric.attempts",
        ),
    ] {
        let problem = crate::helpers::expect_problem(app.post_json("/ik", &body).await, 422, "invalid_request").await;
        assert_eq!(problem["errors"][0]["name"], field, "{body}: {problem}");
        assert!(
            problem["detail"].as_str().unwrap().contains("a whole number from 1 to"),
            "{problem}"
        );
    }
    app.stop().await;
}

/// Options that do nothing on a closed form, and a seed in degrees sent as radians, are
/// answered with a warning rather than silently.
#[tokio::test]
async fn ignored_options_and_a_seed_in_degrees_are_warned_about() {
    let (app, _dir) = spawn_app().await;
    let pose = app
        .post_json("/fk", &json!({"q": [0.5, 1.0, -0.8, 0.2, -0.4, 0.6]}))
        .await
        .json::<Value>()
        .await
        .unwrap();
    let body = json!({"target": pose["pose"], "max_solutions": 3, "weights": {"position": 1, "rotation": 1},
        "seed": [28.6, 57.3, -45.8, 11.5, -22.9, 34.4]});
    let answer: Value = app.post_json("/ik", &body).await.json().await.unwrap();
    assert_eq!(answer["solutions"].as_array().unwrap().len(), 8, "{answer}");
    let warnings = answer["warnings"].as_array().unwrap();
    let said = |words: &str| warnings.iter().any(|w| w.as_str().unwrap().contains(words));
    assert!(said("ignored: max_solutions, weights"), "{warnings:?}");
    assert!(said("seed[0]") && said("is it in degrees?"), "{warnings:?}");
    app.stop().await;
}
