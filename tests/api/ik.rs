use serde_json::{json, Value};

use crate::helpers::{expect_problem, fixture, matrix, max_abs_diff, spawn_app, Lcg, TestApp};

const COURSE_Q: [f64; 6] = [0.5, 1.0, -0.8, 0.2, -0.4, 0.6];

#[rustfmt::skip]
const COURSE_TABLE: [[f64; 6]; 8] = [
    [0.5000, -0.0185, 0.8937, 2.6664, 0.4000, -2.5416],
    [0.5000, 0.8619, -0.8937, -2.7098, 0.4000, -2.5416],
    [0.5000, 0.2117, 0.8000, -0.6117, -0.4000, 0.6000],
    [0.5000, 1.0000, -0.8000, 0.2000, -0.4000, 0.6000],
    [-2.8544, 2.1720, 0.7444, 3.0954, 2.5402, 0.7459],
    [-2.8544, 2.9056, -0.7444, -2.4325, 2.5402, 0.7459],
    [-2.8544, 2.2547, 0.9425, -0.3269, -2.5402, -2.3957],
    [-2.8544, -3.1002, -0.9425, 0.6297, -2.5402, -2.3957],
];

/// The course's 4-decimal matrix (§3).
fn course_rounded_matrix() -> Value {
    json!([
        [0.2674, -0.5970, 0.7563, 1.0555],
        [0.5123, -0.5767, -0.6363, 0.3742],
        [0.8161, 0.5577, 0.1516, 0.7578],
        [0, 0, 0, 1]
    ])
}

fn angle_diff(a: f64, b: f64) -> f64 {
    let d = (a - b).rem_euclid(std::f64::consts::TAU);
    d.min(std::f64::consts::TAU - d)
}

fn rows(value: &Value) -> Vec<Vec<f64>> {
    value
        .as_array()
        .unwrap()
        .iter()
        .map(|r| r.as_array().unwrap().iter().map(|v| v.as_f64().unwrap()).collect())
        .collect()
}

async fn fk(app: &TestApp, body: Value) -> Value {
    let response = app.post_json("/fk", &body).await;
    assert_eq!(response.status(), 200);
    response.json().await.unwrap()
}

async fn ik(app: &TestApp, body: Value) -> Value {
    let response = app.post_json("/ik", &body).await;
    assert_eq!(response.status(), 200);
    response.json().await.unwrap()
}

/// Every solution's FK (through the API) reproduces `target` to `tol`.
async fn assert_solutions_reproduce(
    app: &TestApp,
    robot: &str,
    base: &str,
    tip: &str,
    answer: &Value,
    target: &[[f64; 4]; 4],
    tol: f64,
) {
    let solutions = rows(&answer["solutions"]);
    if solutions.is_empty() {
        return;
    }
    let poses = fk(app, json!({"robot": robot, "base": base, "tip": tip, "qs": solutions})).await;
    for (i, pose) in poses["poses"].as_array().unwrap().iter().enumerate() {
        let err = max_abs_diff(&matrix(&pose["pose"]), target);
        assert!(err < tol, "solution {i} misses the target by {err:e}");
        let residual = &answer["details"][i]["residual"];
        assert!(residual["position_m"].as_f64().unwrap() < tol && residual["rotation_rad"].as_f64().unwrap() < tol);
    }
}

#[tokio::test]
async fn course_pose_returns_the_course_table_in_order() {
    let (app, _dir) = spawn_app().await;
    let pose = fk(&app, json!({ "q": COURSE_Q })).await;
    let answer = ik(&app, json!({ "target": pose["pose"] })).await;
    assert_eq!(answer["method"], "analytic");
    assert_eq!(answer["family"], "three_parallel_two_intersecting");
    assert_eq!(
        answer["joints"],
        json!(["joint_0", "joint_1", "joint_2", "joint_3", "joint_4", "joint_5"])
    );
    let solutions = rows(&answer["solutions"]);
    assert_eq!(solutions.len(), 8);
    for (i, (got, want)) in solutions.iter().zip(COURSE_TABLE).enumerate() {
        for j in 0..6 {
            assert!(
                angle_diff(got[j], want[j]) < 1e-4,
                "row {} joint {}: {} vs {}",
                i + 1,
                j + 1,
                got[j],
                want[j]
            );
            assert!(got[j] > -std::f64::consts::PI && got[j] <= std::f64::consts::PI);
        }
        let detail = &answer["details"][i];
        let branch = json!({
            "shoulder": if i < 4 { "front" } else { "back" },
            "wrist": if i % 4 < 2 { "positive" } else { "negative" },
            "elbow": if i % 2 == 0 { "positive" } else { "negative" },
        });
        assert_eq!(detail["branch"], branch);
        assert_eq!(detail["within_limits"], true);
        assert_eq!(detail["singular"], Value::Null);
    }
    for j in 0..6 {
        assert!(angle_diff(solutions[3][j], COURSE_Q[j]) < 1e-9);
    }
    assert_solutions_reproduce(
        &app,
        "cobot",
        "base_link",
        "link_6",
        &answer,
        &matrix(&pose["pose"]),
        1e-9,
    )
    .await;
    app.stop().await;
}

#[tokio::test]
async fn the_rounded_course_matrix_gives_the_same_rows() {
    let (app, _dir) = spawn_app().await;
    let answer = ik(&app, json!({ "robot": "cobot", "target": course_rounded_matrix() })).await;
    let solutions = rows(&answer["solutions"]);
    assert_eq!(solutions.len(), 8);
    for (i, (got, want)) in solutions.iter().zip(COURSE_TABLE).enumerate() {
        for j in 0..6 {
            assert!(
                angle_diff(got[j], want[j]) < 2e-3,
                "row {} joint {}: {} vs {}",
                i + 1,
                j + 1,
                got[j],
                want[j]
            );
        }
    }
    app.stop().await;
}

#[tokio::test]
async fn target_forms_agree() {
    let (app, _dir) = spawn_app().await;
    let pose = fk(&app, json!({ "q": COURSE_Q })).await;
    let by_matrix = ik(&app, json!({ "target": pose["pose"] })).await;
    let by_quaternion = ik(
        &app,
        json!({ "target": {"position": pose["position"], "quaternion": pose["quaternion"]} }),
    )
    .await;
    let by_rpy = ik(
        &app,
        json!({ "target": {"position": pose["position"], "rpy": pose["rpy"]} }),
    )
    .await;
    for other in [&by_quaternion, &by_rpy] {
        let (a, b) = (rows(&by_matrix["solutions"]), rows(&other["solutions"]));
        assert_eq!(a.len(), b.len());
        for (x, y) in a.iter().zip(&b) {
            assert!(
                x.iter().zip(y).all(|(p, q)| angle_diff(*p, *q) < 1e-9),
                "{x:?} vs {y:?}"
            );
        }
    }
    let batch = ik(
        &app,
        json!({ "targets": [pose["pose"], {"position": [3.0, 0.0, 0.5], "rpy": [0, 0, 0]}, {"position": [0.5, 0.2, 0.6]}] }),
    )
    .await;
    let results = batch["results"].as_array().unwrap();
    assert_eq!(results.len(), 3);
    assert_eq!(results[0]["solutions"], by_matrix["solutions"]);
    assert_eq!(results[1]["solutions"], json!([]));
    assert!(results[1]["reason"].as_str().unwrap().contains("out of reach"));
    // Each item names the method that solved it: a position alone goes to the numeric solver.
    assert_eq!(
        results
            .iter()
            .map(|r| r["method"].as_str().unwrap())
            .collect::<Vec<_>>(),
        ["analytic", "analytic", "numeric"]
    );
    assert!(!results[2]["solutions"].as_array().unwrap().is_empty());
    assert!(results[2]["attempts"].as_u64().unwrap() >= 1 && results[2]["budget_exhausted"].is_boolean());
    assert!(results[0].get("attempts").is_none());
    // An RPY in degrees sent as radians in a batch is warned about, naming the first target.
    let degrees = ik(
        &app,
        json!({"targets": [{"position": [0.5, 0.2, 0.6], "rpy": [0, 0, 0]}, {"position": [0.5, 0.2, 0.6], "rpy": [90, 0, 45]}]}),
    )
    .await;
    let warnings = degrees["warnings"].as_array().unwrap();
    assert!(
        warnings[0].as_str().unwrap().contains("targets[1].rpy has an angle"),
        "{degrees}"
    );
    // Several: the first, and how many more (one warning, not one per target).
    let several = ik(
        &app,
        json!({"targets": [{"position": [0.5, 0.2, 0.6], "rpy": [0, 0, 0]}, {"position": [0.5, 0.2, 0.6], "rpy": [90, 0, 45]},
            {"position": [0.5, 0.2, 0.6], "rpy": [0, 0, -180]}, {"position": [0.5, 0.2, 0.6], "rpy": [0, 3, 0]}]}),
    )
    .await;
    let warnings = several["warnings"].as_array().unwrap();
    assert_eq!(warnings.len(), 1, "{several}");
    assert!(
        warnings[0]
            .as_str()
            .unwrap()
            .contains("targets[1].rpy (and 1 more target) has an angle beyond 2π rad"),
        "{several}"
    );
    app.stop().await;
}

#[tokio::test]
async fn ur5_is_solved_from_its_urdf_alone() {
    let (app, _dir) = spawn_app().await;
    let response = app.post_urdf(fixture("ur5_robot.urdf")).await;
    let summary: Value = response.json().await.unwrap();
    let id = summary["id"].as_str().unwrap().to_string();
    let ik_summary = &summary["default_chain"]["ik"];
    assert_eq!(ik_summary["family"], "three_parallel_two_intersecting");
    assert!((ik_summary["parameters"]["a2"].as_f64().unwrap() - 0.425).abs() < 1e-9);
    let mut rng = Lcg(7);
    for (base, tip) in [("base_link", "tool0"), ("base_link", "ee_link"), ("base", "tool0")] {
        for _ in 0..5 {
            let q: Vec<f64> = (0..6).map(|_| rng.uniform(-3.0, 3.0)).collect();
            let pose = fk(&app, json!({"robot": id, "base": base, "tip": tip, "q": q})).await;
            let answer = ik(
                &app,
                json!({"robot": id, "base": base, "tip": tip, "target": pose["pose"]}),
            )
            .await;
            let solutions = rows(&answer["solutions"]);
            assert!(
                matches!(solutions.len(), 2 | 4 | 6 | 8),
                "{base}->{tip}: {} solutions",
                solutions.len()
            );
            let found = solutions
                .iter()
                .any(|s| s.iter().zip(&q).all(|(a, b)| angle_diff(*a, *b) < 1e-9));
            assert!(found, "{base}->{tip}: q {q:?} not among the solutions");
            assert_solutions_reproduce(&app, &id, base, tip, &answer, &matrix(&pose["pose"]), 1e-9).await;
        }
    }
    app.stop().await;
}

#[tokio::test]
async fn seed_limits_and_singularities_over_http() {
    let (app, _dir) = spawn_app().await;
    let q = [0.4, -1.1, 1.3, 0.5, 0.3, 0.9];
    let pose = fk(&app, json!({ "q": q })).await;
    let seed = [
        0.4 - std::f64::consts::TAU,
        -1.1,
        1.3,
        0.5,
        0.3,
        0.9 - std::f64::consts::TAU,
    ];
    let answer = ik(&app, json!({ "target": pose["pose"], "seed": seed })).await;
    let solutions = rows(&answer["solutions"]);
    assert!(
        solutions
            .iter()
            .any(|s| (s[0] - seed[0]).abs() < 1e-9 && (s[5] - seed[5]).abs() < 1e-9),
        "{solutions:?}"
    );
    let enforced = ik(&app, json!({ "target": pose["pose"], "limits": "enforce" })).await;
    assert_eq!(
        enforced["solutions"].as_array().unwrap().len(),
        solutions.len(),
        "the cobot allows ±2π everywhere"
    );
    // The wrist singularity: q5 = 0 (this URDF's singular q5 is within 4e-9 of it).
    let singular = fk(&app, json!({ "q": [0.4, -1.1, 1.3, 0.5, 0.0, 0.9] })).await;
    let answer = ik(
        &app,
        json!({ "target": singular["pose"], "seed": [0.4, -1.1, 1.3, 0.5, 0.0, 0.9] }),
    )
    .await;
    let flagged: Vec<&Value> = answer["details"]
        .as_array()
        .unwrap()
        .iter()
        .filter(|d| d["singular"] == "wrist")
        .collect();
    assert!(!flagged.is_empty(), "{answer}");
    app.stop().await;
}

#[tokio::test]
async fn ik_errors_are_problem_documents() {
    let (app, _dir) = spawn_app().await;
    let mut bad_row = course_rounded_matrix();
    bad_row[3] = json!([0, 0, 1, 1]);
    let body = expect_problem(
        app.post_json("/ik", &json!({"target": bad_row})).await,
        422,
        "invalid_target",
    )
    .await;
    assert!(body["detail"].as_str().unwrap().contains("bottom row"));
    let skewed = json!([[1.0, 0.1, 0, 0], [0, 1, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1]]);
    let body = expect_problem(
        app.post_json("/ik", &json!({"target": skewed})).await,
        422,
        "invalid_target",
    )
    .await;
    assert!(body["detail"].as_str().unwrap().contains("not orthonormal"));
    expect_problem(
        app.post_json("/ik", &json!({"target": [[1, 0, 0], [0, 1, 0]]})).await,
        422,
        "invalid_request",
    )
    .await;
    // A position alone is a partial target (issue 8), solved numerically, not an error.
    let partial = app.post_json("/ik", &json!({"target": {"position": [0, 0, 1]}})).await;
    assert_eq!(partial.status(), 200);
    assert_eq!(partial.json::<Value>().await.unwrap()["method"], "numeric");
    expect_problem(
        app.post_json(
            "/ik",
            &json!({"target": {"position": [0, 0, 1], "quaternion": {"w": 2, "x": 0, "y": 0, "z": 0}}}),
        )
        .await,
        422,
        "invalid_target",
    )
    .await;
    expect_problem(app.post_json("/ik", &json!({})).await, 422, "invalid_request").await;
    expect_problem(
        app.post_json("/ik", &json!({"target": course_rounded_matrix(), "seed": [0, 0]}))
            .await,
        422,
        "dimension_mismatch",
    )
    .await;
    expect_problem(
        app.post_json(
            "/ik",
            &json!({"target": course_rounded_matrix(), "limits": "sometimes"}),
        )
        .await,
        422,
        "invalid_request",
    )
    .await;
    let raw = app
        .post_text(
            "/ik",
            r#"{"target": [[1e400, 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1]]}"#,
        )
        .await;
    expect_problem(raw, 422, "non_finite").await;
    let panda: Value = app.post_urdf(fixture("panda.urdf")).await.json().await.unwrap();
    let id = panda["id"].as_str().unwrap();
    // No closed form: `auto` solves numerically, an explicit `analytic` is refused.
    assert_eq!(panda["default_chain"]["ik"]["method"], "numeric");
    let body = expect_problem(
        app.post_json(
            "/ik",
            &json!({"robot": id, "tip": "panda_hand_tcp", "method": "analytic", "target": course_rounded_matrix()}),
        )
        .await,
        422,
        "no_analytic_solver",
    )
    .await;
    assert!(body["detail"].as_str().unwrap().contains("7 degrees of freedom"));
    let far = ik(&app, json!({"target": {"position": [3.0, 0.0, 0.5], "rpy": [0, 0, 0]}})).await;
    assert_eq!(far["solutions"], json!([]));
    assert!(far["reason"].is_string());
    app.stop().await;
}

#[tokio::test]
async fn a_batch_without_details_has_the_same_solutions_and_is_smaller() {
    let (app, _dir) = spawn_app().await;
    let mut rng = Lcg(7);
    let qs: Vec<Vec<f64>> = (0..20)
        .map(|_| (0..6).map(|_| rng.uniform(-2.5, 2.5)).collect())
        .collect();
    let poses = fk(&app, json!({"qs": qs})).await;
    let targets: Vec<Value> = poses["poses"]
        .as_array()
        .unwrap()
        .iter()
        .map(|p| p["pose"].clone())
        .collect();
    let full = app.post_json("/ik", &json!({"targets": targets})).await;
    let full_bytes = full.bytes().await.unwrap();
    let full: Value = serde_json::from_slice(&full_bytes).unwrap();
    let lean = app
        .post_json("/ik", &json!({"targets": targets, "details": false}))
        .await;
    assert_eq!(lean.status(), 200);
    let lean_bytes = lean.bytes().await.unwrap();
    let lean: Value = serde_json::from_slice(&lean_bytes).unwrap();
    for (i, (a, b)) in full["results"]
        .as_array()
        .unwrap()
        .iter()
        .zip(lean["results"].as_array().unwrap())
        .enumerate()
    {
        assert_eq!(a["solutions"], b["solutions"], "target {i}");
        assert!(a["details"].is_array() && b.get("details").is_none(), "target {i}: {b}");
        // Every solution of the lean answer reproduces its target.
        let target = matrix(&targets[i]);
        let solved = fk(&app, json!({"qs": b["solutions"]})).await;
        for pose in solved["poses"].as_array().unwrap() {
            assert!(max_abs_diff(&matrix(&pose["pose"]), &target) < 1e-9);
        }
    }
    assert!(
        lean_bytes.len() * 2 < full_bytes.len(),
        "{} bytes without details, {} with",
        lean_bytes.len(),
        full_bytes.len()
    );
    // A single target too; the default stays `true`.
    let single = ik(&app, json!({"target": targets[0], "details": false})).await;
    assert!(single.get("details").is_none() && single["solutions"].is_array());
    assert!(ik(&app, json!({"target": targets[0]})).await["details"].is_array());
}

/// Batches long enough to be answered on several threads keep every item in its place: each
/// FK row's pose is the one of that row, a bad row's problem and a limit warning name their
/// own index, and each IK result solves its own target (every solution reproduces it).
#[tokio::test]
async fn a_long_batch_is_answered_in_item_order_on_several_threads() {
    let (app, _dir) = spawn_app().await;
    let mut rng = Lcg(11);
    let mut qs: Vec<Vec<f64>> = (0..1200)
        .map(|_| (0..6).map(|_| rng.uniform(-2.5, 2.5)).collect())
        .collect();
    qs[700].pop();
    qs[950][0] = 7.0;
    let poses = fk(&app, json!({"qs": qs})).await;
    let items = poses["poses"].as_array().unwrap();
    assert_eq!(items.len(), qs.len());
    let problem = &items[700]["error"];
    assert!(problem.to_string().contains("qs[700]"), "{problem}");
    let warnings = poses["warnings"].as_array().unwrap();
    assert_eq!(warnings.len(), 1, "{warnings:?}");
    assert!(
        warnings[0].as_str().unwrap().starts_with("qs[950][0] = 7.000000 rad"),
        "{warnings:?}"
    );
    // Each pose against the same configuration asked alone.
    for i in [0, 299, 300, 599, 600, 899, 900, 1199] {
        let alone = fk(&app, json!({"q": qs[i]})).await;
        assert_eq!(items[i]["pose"], alone["pose"], "row {i}");
    }

    let targets: Vec<Value> = items
        .iter()
        .filter(|p| p.get("pose").is_some())
        .map(|p| p["pose"].clone())
        .collect();
    let answer = app
        .post_json("/ik", &json!({"targets": targets, "details": false}))
        .await;
    assert_eq!(answer.status(), 200);
    let answer: Value = answer.json().await.unwrap();
    let results = answer["results"].as_array().unwrap();
    assert_eq!(results.len(), targets.len());
    let every: Vec<Value> = results
        .iter()
        .flat_map(|r| r["solutions"].as_array().unwrap().clone())
        .collect();
    let owners: Vec<usize> = results
        .iter()
        .enumerate()
        .flat_map(|(i, r)| std::iter::repeat_n(i, r["solutions"].as_array().unwrap().len()))
        .collect();
    assert!(
        every.len() >= targets.len(),
        "{} solutions for {} targets",
        every.len(),
        targets.len()
    );
    let solved = app.post_json("/fk", &json!({"qs": every})).await;
    let solved: Value = solved.json().await.unwrap();
    for (pose, &i) in solved["poses"].as_array().unwrap().iter().zip(&owners) {
        let d = max_abs_diff(&matrix(&pose["pose"]), &matrix(&targets[i]));
        assert!(d < 1e-9, "target {i}: a solution misses it by {d:e}");
    }
}

/// A large body's targets are found by a scan of its brackets and read on the batch threads;
/// a top-level key written with an escape turns that scan off. Every answer must be the same
/// either way, to the byte: solutions, and the problem of a body that is not JSON or has a
/// target of the wrong shape.
#[tokio::test]
async fn a_large_batch_is_answered_alike_with_and_without_the_bracket_scan() {
    let (app, _dir) = spawn_app().await;
    let mut rng = Lcg(31);
    // 600 targets: over the 64 KB above which a body is read on the batch pool.
    let mut targets: Vec<String> = (0..600)
        .map(|_| {
            let p: Vec<f64> = (0..3).map(|_| rng.uniform(-0.8, 0.8)).collect();
            let r: Vec<f64> = (0..3).map(|_| rng.uniform(-3.0, 3.0)).collect();
            format!(
                r#"{{"position": [{}, {}, {}], "rpy": [{}, {}, {}]}}"#,
                p[0], p[1], p[2], r[0], r[1], r[2]
            )
        })
        .collect();
    targets[7] = r#"{"position": [0.4, 0.1, 0.5], "quaternion": {"w": 1, "x": 0, "y": 0, "z": 0}}"#.into();
    let body_with = |targets: &[String], extra: &str, escaped: bool| {
        // The key that differs comes last, so that every position in a message is the same.
        let robot = if escaped { r#""r\u006fbot""# } else { r#""robot""# };
        format!(
            "{{\"targets\": [{}], \"details\": true{extra}, {robot}: \"cobot\"}}",
            targets.join(",\n ")
        )
    };
    let with_target = |i: usize, text: &str| {
        let mut t = targets.clone();
        t[i] = text.into();
        t
    };
    // Target 300 with its position (up to the `rpy` field) as given.
    let broken_position =
        |position: &str| with_target(300, &format!(r#"{{"position": [{position}, "rpy": [0, 0, 0]}}"#));
    let wide_matrix = format!(
        "[1, 0, 0, 0.4],{}[0, 1, 0, 0.1], [0, 0, 1, 0.5], [0, 0, 0, 1]",
        " ".repeat(70_000)
    );
    let cases: Vec<(&str, Vec<String>, &str, u16)> = vec![
        ("valid", targets.clone(), "", 200),
        ("valid, in degrees", targets.clone(), r#", "angle_unit": "deg""#, 200),
        ("a bare 4×4 matrix", vec![wide_matrix], "", 200),
        ("two commas", broken_position("0.4,, 0.1, 0.5]"), "", 400),
        (
            "a bracket closed by a brace",
            broken_position("0.4, 0.1, 0.5}"),
            "",
            400,
        ),
        ("NaN", broken_position("NaN, 0.1, 0.5]"), "", 422),
        ("1e400", broken_position("1e400, 0.1, 0.5]"), "", 422),
        ("a short position", broken_position("0.4, 0.1]"), "", 422),
        (
            "an unknown field with brackets in its string",
            with_target(599, r#"{"position": [0.4, 0.1, 0.5], "note": "]}["}"#),
            "",
            422,
        ),
        ("a string for a target", with_target(5, r#""[[1]]""#), "", 422),
        ("a wrong top-level type", targets.clone(), r#", "angle_unit": 5"#, 422),
        ("an unknown top-level field", targets.clone(), r#", "q": [1]"#, 422),
        ("a string cut short", targets.clone(), r#", "tip": "link_6}"#, 400),
    ];
    for (name, targets, extra, status) in cases {
        let mut answers = Vec::new();
        for escaped in [false, true] {
            answers.push(app.answer_to("/ik", body_with(&targets, extra, escaped)).await);
        }
        assert_eq!(answers[0].0, status, "{name}: {}", answers[0].2);
        assert_eq!(answers[0], answers[1], "{name}");
    }
    // The answers are the solutions, not only alike.
    let answer: Value = app
        .post_text("/ik", body_with(&targets, "", false))
        .await
        .json()
        .await
        .unwrap();
    let results = answer["results"].as_array().unwrap();
    assert_eq!(results.len(), 600);
    assert!(
        results
            .iter()
            .filter(|r| !r["solutions"].as_array().unwrap().is_empty())
            .count()
            > 100
    );
    app.stop().await;
}
