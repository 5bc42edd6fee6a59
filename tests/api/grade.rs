//! `POST /grade` as a grader calls it: each verdict case, batches with ids, bad input.

use std::f64::consts::TAU;

use serde_json::{json, Value};

use crate::helpers::{expect_problem, fixture, spawn_app_with_grader, TestApp, GRADER_TOKEN};

const COURSE_Q: [f64; 6] = [0.5, 1.0, -0.8, 0.2, -0.4, 0.6];

/// Posts as the grader (the token matters only where answers are asked for).
async fn post(app: &TestApp, path: &str, body: Value) -> Value {
    let response = app
        .client
        .post(app.url(path))
        .bearer_auth(GRADER_TOKEN)
        .json(&body)
        .send()
        .await
        .unwrap();
    let status = response.status();
    let answer: Value = response.json().await.unwrap();
    assert_eq!(status, 200, "{path}: {answer}");
    answer
}

fn rounded(v: &Value, decimals: i32) -> Value {
    let scale = 10f64.powi(decimals);
    match v {
        Value::Array(items) => Value::Array(items.iter().map(|x| rounded(x, decimals)).collect()),
        Value::Number(n) => json!((n.as_f64().unwrap() * scale).round() / scale),
        other => other.clone(),
    }
}

#[tokio::test]
async fn fk_answers_pass_at_four_decimals_and_slips_are_named() {
    let (app, _dir) = spawn_app_with_grader().await;
    let fk = post(&app, "/fk", json!({"q": COURSE_Q})).await;
    let pose = rounded(&fk["pose"], 4);
    let verdict = post(&app, "/grade", json!({"kind": "fk", "q": COURSE_Q, "submitted": pose})).await;
    assert_eq!(verdict["pass"], true, "{verdict}");
    assert_eq!(verdict["robot"], "cobot");
    assert_eq!(verdict["tolerance"]["position_m"], 1e-3);
    assert!(verdict["service_version"].is_string());
    // Transposed.
    let rows: Vec<Vec<f64>> = serde_json::from_value(pose.clone()).unwrap();
    let transposed: Vec<Vec<f64>> = (0..4).map(|c| (0..4).map(|r| rows[r][c]).collect()).collect();
    let verdict = post(
        &app,
        "/grade",
        json!({"kind": "fk", "q": COURSE_Q, "submitted": transposed}),
    )
    .await;
    assert_eq!(verdict["pass"], false);
    assert!(verdict["findings"].to_string().contains("transposed"), "{verdict}");
    // Degrees: the pose of q read as degrees.
    let degrees: Vec<f64> = COURSE_Q.iter().map(|v| v.to_radians()).collect();
    let slip = post(&app, "/fk", json!({"q": degrees})).await;
    let verdict = post(
        &app,
        "/grade",
        json!({"kind": "fk", "q": COURSE_Q, "submitted": rounded(&slip["pose"], 4)}),
    )
    .await;
    assert!(verdict["findings"].to_string().contains("read as degrees"), "{verdict}");
    // Entries far from a rotation answer at once, as "not rigid" (this once spun for ever).
    for huge in [1e4, 1e155, 1e308] {
        let mut wild = rows.clone();
        wild[0][0] = huge;
        let verdict = post(&app, "/grade", json!({"kind": "fk", "q": COURSE_Q, "submitted": wild})).await;
        assert_eq!(verdict["pass"], false);
        assert_eq!(verdict["rigid"], false, "{verdict}");
    }
    // Not a rigid transform.
    let mut sheared = rows.clone();
    sheared[0][1] += 0.02;
    let verdict = post(
        &app,
        "/grade",
        json!({"kind": "fk", "q": COURSE_Q, "submitted": sheared}),
    )
    .await;
    assert_eq!(verdict["rigid"], false);
    assert!(
        verdict["findings"].to_string().contains("RᵀR differs from I"),
        "{verdict}"
    );
    app.stop().await;
}

#[tokio::test]
async fn ik_answers_are_judged_by_their_own_forward_kinematics_and_matched_by_branch() {
    let (app, _dir) = spawn_app_with_grader().await;
    let fk = post(&app, "/fk", json!({"q": COURSE_Q})).await;
    let target = fk["pose"].clone();
    let ik = post(&app, "/ik", json!({"target": target})).await;
    let solutions: Vec<Vec<f64>> = serde_json::from_value(ik["solutions"].clone()).unwrap();
    assert_eq!(solutions.len(), 8);
    // Another order, in [0, 2π), 4 decimals: passes.
    let shifted: Vec<Vec<f64>> = solutions
        .iter()
        .rev()
        .map(|q| q.iter().map(|v| (v.rem_euclid(TAU) * 1e4).round() / 1e4).collect())
        .collect();
    let verdict = post(
        &app,
        "/grade",
        json!({"kind": "ik", "target": target, "submitted": shifted}),
    )
    .await;
    assert_eq!(verdict["pass"], true, "{verdict}");
    assert_eq!(verdict["score"], 1.0);
    assert_eq!(verdict["family"], "three_parallel_two_intersecting");
    // A wrong row fails and is the one named.
    let mut wrong = shifted.clone();
    wrong[5][2] += 0.1;
    let verdict = post(
        &app,
        "/grade",
        json!({"kind": "ik", "target": target, "submitted": wrong}),
    )
    .await;
    assert_eq!(verdict["pass"], false);
    let invalid: Vec<usize> = (0..8).filter(|&i| verdict["rows"][i]["valid"] == false).collect();
    assert_eq!(invalid, vec![5]);
    // Two missing: score 0.75, a fail unless not all are required.
    let six = &solutions[..6];
    let verdict = post(
        &app,
        "/grade",
        json!({"kind": "ik", "target": target, "submitted": six}),
    )
    .await;
    assert_eq!(
        (verdict["pass"].clone(), verdict["score"].clone()),
        (json!(false), json!(0.75))
    );
    assert_eq!(verdict["missing"].as_array().unwrap().len(), 2);
    let lenient = post(
        &app,
        "/grade",
        json!({"kind": "ik", "target": target, "submitted": six, "require_all": false}),
    )
    .await;
    assert_eq!(lenient["pass"], true);
    // A wrist singularity: another free q6 passes.
    let singular_q = [0.5, 1.0, -0.8, 0.2, 0.0, 0.6];
    let singular = post(&app, "/fk", json!({"q": singular_q})).await;
    let mut seed = singular_q;
    seed[5] += 0.9;
    let other = post(&app, "/ik", json!({"target": singular["pose"], "seed": seed})).await;
    let verdict = post(
        &app,
        "/grade",
        json!({"kind": "ik", "target": singular["pose"], "submitted": other["solutions"]}),
    )
    .await;
    assert_eq!(verdict["pass"], true, "{verdict}");
    app.stop().await;
}

#[tokio::test]
async fn a_redundant_arm_and_the_dynamics_kinds_are_graded() {
    let (app, _dir) = spawn_app_with_grader().await;
    let panda: Value = app.post_urdf(fixture("panda.urdf")).await.json().await.unwrap();
    let id = panda["id"].as_str().unwrap();
    let q = [0.1, -0.3, 0.2, -1.8, 0.1, 1.6, 0.4];
    let chain = json!({"robot": id, "base": "panda_link0", "tip": "panda_link8"});
    let mut fk_body = chain.clone();
    fk_body["q"] = json!(q);
    let fk = post(&app, "/fk", fk_body).await;
    let mut body = chain.clone();
    body["kind"] = json!("ik");
    body["target"] = fk["pose"].clone();
    body["submitted"] = json!([q]);
    let verdict = post(&app, "/grade", body).await;
    assert_eq!(verdict["pass"], true, "{verdict}");
    assert_eq!(verdict["complete_reference"], false);
    assert!(verdict["findings"].to_string().contains("validity alone"));
    // Inverse dynamics, gravity and the mass matrix of the cobot against the service's own.
    let (qd, qdd) = ([0.1, 0.0, 0.2, 0.0, 0.0, 0.3], [0.5, -0.2, 0.0, 0.1, 0.0, 0.0]);
    let tau = post(&app, "/id", json!({"q": COURSE_Q, "qd": qd, "qdd": qdd})).await;
    let verdict = post(
        &app,
        "/grade",
        json!({"kind": "id", "q": COURSE_Q, "qd": qd, "qdd": qdd, "submitted": rounded(&tau["tau"], 4)}),
    )
    .await;
    assert_eq!(verdict["pass"], true, "{verdict}");
    let mut off: Vec<f64> = serde_json::from_value(tau["tau"].clone()).unwrap();
    off[1] += 0.5;
    let verdict = post(
        &app,
        "/grade",
        json!({"kind": "id", "q": COURSE_Q, "qd": qd, "qdd": qdd, "submitted": off}),
    )
    .await;
    assert_eq!(verdict["pass"], false);
    assert_eq!(verdict["wrong"], json!(["joint_1"]));
    let g = post(&app, "/gravity", json!({"q": COURSE_Q})).await;
    let verdict = post(
        &app,
        "/grade",
        json!({"kind": "gravity", "q": COURSE_Q, "submitted": g["tau"]}),
    )
    .await;
    assert_eq!(verdict["pass"], true);
    assert_eq!(verdict["tolerance"]["relative"], 1e-3);
    // Gravity torques by hand, to 4 significant figures (the shoulder's 75.881… as 75.88):
    // within the default relative tolerance, not within 1e-3 N·m alone.
    let tau: Vec<f64> = serde_json::from_value(g["tau"].clone()).unwrap();
    let by_hand: Vec<f64> = tau
        .iter()
        .map(|&t| {
            let scale = 10f64.powi(3 - t.abs().max(1e-300).log10().floor() as i32);
            (t * scale).round() / scale
        })
        .collect();
    assert!((by_hand[1] - 75.88).abs() < 1e-9, "{by_hand:?}");
    let verdict = post(
        &app,
        "/grade",
        json!({"kind": "gravity", "q": COURSE_Q, "submitted": by_hand}),
    )
    .await;
    assert_eq!(verdict["pass"], true, "{verdict}");
    let verdict = post(
        &app,
        "/grade",
        json!({"kind": "gravity", "q": COURSE_Q, "submitted": by_hand, "tolerance": {"relative": 0}}),
    )
    .await;
    assert_eq!(verdict["pass"], false, "{verdict}");
    assert!(verdict["wrong"].as_array().is_some_and(|w| !w.is_empty()));
    let m = post(&app, "/mass-matrix", json!({"q": COURSE_Q})).await;
    let verdict = post(
        &app,
        "/grade",
        json!({"kind": "mass_matrix", "q": COURSE_Q, "submitted": rounded(&m["mass_matrix"], 4)}),
    )
    .await;
    assert_eq!(verdict["pass"], true, "{verdict}");
    app.stop().await;
}

#[tokio::test]
async fn a_batch_echoes_ids_and_fails_bad_submissions_alone() {
    let (app, _dir) = spawn_app_with_grader().await;
    let fk = post(&app, "/fk", json!({"q": COURSE_Q})).await;
    let good = rounded(&fk["pose"], 4);
    let answer = post(
        &app,
        "/grade",
        json!({"kind": "fk", "submissions": [
            {"id": "student-1", "q": COURSE_Q, "submitted": good},
            {"id": "student-2", "q": [0.5, 1.0], "submitted": good},
            {"id": "student-3", "q": COURSE_Q, "submitted": [[1, 0], [0, 1]]},
            {"id": "student-4", "q": COURSE_Q, "submitted": good, "qd": [0]},
            {"id": "student-5", "q": COURSE_Q, "submitted": [[false]]},
            {"id": 1042, "q": COURSE_Q, "submitted": good},
            {"id": 1043.0, "q": COURSE_Q, "submitted": good}
        ]}),
    )
    .await;
    let results = answer["results"].as_array().unwrap();
    assert_eq!(results.len(), 7);
    // A student number as the id is its decimal text (written as a float too).
    assert_eq!(results[5]["id"], "1042");
    assert_eq!(results[5]["pass"], true);
    assert_eq!(results[6]["id"], "1043");
    assert_eq!(results[0]["id"], "student-1");
    assert_eq!(results[0]["pass"], true);
    assert_eq!(results[1]["id"], "student-2");
    assert_eq!(results[1]["error"]["errors"][0]["name"], "submissions[1].q");
    assert_eq!(results[2]["error"]["errors"][0]["name"], "submissions[2].submitted");
    assert!(results[2]["error"]["detail"].as_str().unwrap().contains("4×4"));
    assert_eq!(results[3]["error"]["errors"][0]["name"], "submissions[3].qd");
    // A submission whose fields cannot be read fails alone too: one student's slip does not
    // fail the class.
    assert_eq!(results[4]["index"], 4);
    assert_eq!(results[4]["id"], "student-5");
    assert_eq!(
        results[4]["error"]["errors"][0]["name"],
        "submissions[4].submitted[0][0]"
    );
    // An entry that is not an object is the grader's programming error: the request fails.
    let problem = crate::helpers::expect_problem(
        app.post_json(
            "/grade",
            &json!({"kind": "fk", "submissions": [{"q": COURSE_Q, "submitted": good}, 7]}),
        )
        .await,
        422,
        "invalid_request",
    )
    .await;
    assert_eq!(problem["errors"][0]["name"], "submissions[1]", "{problem}");

    // Whole numbers up to u64 are read exactly; beyond, a number is read rounded, and its
    // submission fails alone rather than being echoed as another id.
    let good = serde_json::to_string(&good).unwrap();
    let q = serde_json::to_string(&json!(COURSE_Q)).unwrap();
    let body = format!(
        r#"{{"kind": "fk", "submissions": [
            {{"id": 18446744073709551615, "q": {q}, "submitted": {good}}},
            {{"id": 123456789012345678901234, "q": {q}, "submitted": {good}}},
            {{"id": 1e20, "q": {q}, "submitted": {good}}},
            {{"id": -9007199254740991.0, "q": {q}, "submitted": {good}}}
        ]}}"#
    );
    let answer = app.post_text("/grade", body).await;
    assert_eq!(answer.status(), 200);
    let answer: Value = answer.json().await.unwrap();
    let results = answer["results"].as_array().unwrap();
    assert_eq!(results[0]["id"], "18446744073709551615");
    assert_eq!(results[0]["pass"], true);
    for rounded in &results[1..3] {
        assert_eq!(rounded["id"], Value::Null, "{rounded}");
        let error = &rounded["error"];
        assert!(
            error["detail"].as_str().unwrap().contains("send it as a string"),
            "{error}"
        );
        assert_eq!(
            error["errors"][0]["name"],
            format!("submissions[{}].id", rounded["index"])
        );
    }
    assert_eq!(results[3]["id"], "-9007199254740991");
    app.stop().await;
}

#[tokio::test]
async fn bad_grade_requests_are_422_naming_the_field() {
    let (app, _dir) = spawn_app_with_grader().await;
    let cases = [
        (json!({"kind": "fk", "q": COURSE_Q}), "submitted", "invalid_request"),
        (
            json!({"kind": "fk", "submitted": [[1, 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1]]}),
            "q",
            "invalid_request",
        ),
        (
            json!({"kind": "ik", "submitted": [COURSE_Q]}),
            "target",
            "invalid_request",
        ),
        (
            json!({"kind": "ik", "target": {"position": [0.5, 0, 0.5]}, "submitted": [COURSE_Q]}),
            "target",
            "invalid_request",
        ),
        (
            json!({"kind": "ik", "target": {"position": [0.5, 0, 0.5], "rpy": [0, 0, 0]}, "submitted": [[0, 0]]}),
            "submitted[0]",
            "dimension_mismatch",
        ),
        (
            json!({"kind": "gravity", "q": COURSE_Q, "submitted": [1, 2]}),
            "submitted",
            "dimension_mismatch",
        ),
        (
            json!({"kind": "fk", "q": COURSE_Q, "submitted": [], "tolerance": {"position_m": -1}}),
            "tolerance.position_m",
            "invalid_request",
        ),
        (
            json!({"kind": "gravity", "q": COURSE_Q, "submitted": [0, 0, 0, 0, 0, 0], "tolerance": {"relative": 5}}),
            "tolerance.relative",
            "invalid_request",
        ),
        (
            json!({"kind": "id", "q": COURSE_Q, "qd": [1e160, 0, 0, 0, 0, 0], "qdd": [0, 0, 0, 0, 0, 0], "submitted": [0, 0, 0, 0, 0, 0]}),
            "qd",
            "invalid_request",
        ),
        (
            json!({"kind": "id", "q": COURSE_Q, "qd": [0, 0, 0, 0, 0, 0], "qdd": [1e308, 1e308, 0, 0, 0, 0], "submitted": [0, 0, 0, 0, 0, 0]}),
            "qdd",
            "invalid_request",
        ),
        (
            json!({"kind": "ik", "target": {"position": [0.5, 0, 0.5], "rpy": [0, 0, 0]}, "submitted": vec![COURSE_Q; 257]}),
            "submitted",
            "invalid_request",
        ),
        (
            json!({"kind": "dance", "q": COURSE_Q, "submitted": []}),
            "kind",
            "invalid_request",
        ),
        (
            json!({"kind": "fk", "q": COURSE_Q, "answer": []}),
            "answer",
            "invalid_request",
        ),
    ];
    for (body, field, code) in cases {
        let problem = expect_problem(app.post_json("/grade", &body).await, 422, code).await;
        let name = problem["errors"][0]["name"].as_str().unwrap_or("");
        assert!(name.starts_with(field), "{body}: {name} in {problem}");
    }
    app.stop().await;
}

#[tokio::test]
async fn verdicts_come_as_gradescope_junit_and_csv_with_hostile_ids_escaped() {
    let (app, _dir) = spawn_app_with_grader().await;
    let fk = post(&app, "/fk", json!({"q": COURSE_Q})).await;
    let good = rounded(&fk["pose"], 4);
    let hostile = "=HYPERLINK(\"x\")<script>&'";
    let body = |format: &str| {
        json!({"kind": "fk", "format": format, "submissions": [
            {"id": "student-1", "q": COURSE_Q, "submitted": good},
            {"id": hostile, "q": COURSE_Q, "submitted": [[1, 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1]]},
            {"id": "student-3", "q": [1], "submitted": good}
        ]})
    };
    // Gradescope: tests[] with its documented fields.
    let response = app.post_json("/grade", &body("gradescope")).await;
    assert_eq!(response.status(), 200);
    let results: Value = response.json().await.unwrap();
    let tests = results["tests"].as_array().unwrap();
    assert_eq!(tests.len(), 3);
    for t in tests {
        for field in ["name", "score", "max_score", "output", "visibility"] {
            assert!(!t[field].is_null(), "{field} in {t}");
        }
    }
    assert_eq!(tests[0]["score"], 1.0);
    assert_eq!(tests[1]["score"], 0.0);
    assert_eq!(results["score"], 1.0);
    // JUnit: well-formed XML, one test case per submission, a failure and an error.
    let response = app.post_json("/grade", &body("junit")).await;
    assert!(response.headers()["content-type"]
        .to_str()
        .unwrap()
        .starts_with("application/xml"));
    let xml = response.text().await.unwrap();
    let mut reader = quick_xml::Reader::from_str(&xml);
    let (mut cases, mut failures, mut errors, mut names) = (0, 0, 0, Vec::new());
    loop {
        match reader.read_event().expect("well-formed XML") {
            quick_xml::events::Event::Start(e) | quick_xml::events::Event::Empty(e) => match e.name().into_inner() {
                "testcase" => {
                    cases += 1;
                    let name = e.try_get_attribute("name").unwrap().unwrap();
                    names.push(
                        name.normalized_value(quick_xml::XmlVersion::Explicit1_0)
                            .unwrap()
                            .to_string(),
                    );
                }
                "failure" => failures += 1,
                "error" => errors += 1,
                _ => {}
            },
            quick_xml::events::Event::Eof => break,
            _ => {}
        }
    }
    assert_eq!((cases, failures, errors), (3, 1, 1), "{xml}");
    assert_eq!(names[1], hostile, "the id survives escaping intact");
    // CSV: a header and a line per submission; the formula-like id is text.
    let response = app
        .client
        .post(app.url("/grade"))
        .header("content-type", "application/json")
        .header("accept", "text/csv")
        .body(body("x").to_string().replace("\"format\":\"x\",", ""))
        .send()
        .await
        .unwrap();
    assert!(response.headers()["content-type"]
        .to_str()
        .unwrap()
        .starts_with("text/csv"));
    let csv = response.text().await.unwrap();
    let lines: Vec<&str> = csv.lines().collect();
    assert_eq!(lines[0], "id,kind,pass,score,detail");
    assert_eq!(lines.len(), 4, "{csv}");
    assert!(lines[2].starts_with("\"'=HYPERLINK(\"\"x\"\")"), "{}", lines[2]);
    // An unknown format names the field.
    let problem = expect_problem(app.post_json("/grade", &body("pdf")).await, 422, "invalid_request").await;
    assert_eq!(problem["errors"][0]["name"], "format");
    app.stop().await;
}

#[tokio::test]
async fn exercise_sets_are_reproducible_and_their_answers_check_out() {
    let (app, _dir) = spawn_app_with_grader().await;
    let body = json!({"kind": "ik", "count": 10, "seed": 7, "with_answers": true,
        "include": ["generic", "near_singular", "singular", "unreachable", "boundary"]});
    let first = post(&app, "/exercises", body.clone()).await;
    let again = post(&app, "/exercises", body.clone()).await;
    assert_eq!(first["exercises"], again["exercises"]);
    let exercises = first["exercises"].as_array().unwrap();
    assert_eq!(exercises.len(), 10);
    assert_eq!(exercises[3]["category"], "unreachable");
    for e in exercises {
        // Every answer passes the grader, the unreachable one as "no solution".
        let verdict = post(
            &app,
            "/grade",
            json!({"kind": "ik", "target": e["target"], "submitted": e["answer"]}),
        )
        .await;
        assert_eq!(verdict["pass"], true, "{e}: {verdict}");
    }
    // Without answers, none is sent.
    let mut bare = body.clone();
    bare["with_answers"] = json!(false);
    let bare = post(&app, "/exercises", bare).await;
    assert!(bare["exercises"][0].get("answer").is_none());
    assert_eq!(bare["exercises"][0]["id"], "ik-7-0000");
    // FK and dynamics answers agree with the endpoints.
    let fk = post(
        &app,
        "/exercises",
        json!({"kind": "fk", "count": 2, "seed": 7, "with_answers": true}),
    )
    .await;
    let e = &fk["exercises"][1];
    // (JSON's decimal text rounds the q sent back by an ulp or so: equal to 1e-12.)
    fn flat(v: &Value) -> Vec<f64> {
        match v {
            Value::Array(items) => items.iter().flat_map(flat).collect(),
            other => vec![other.as_f64().unwrap()],
        }
    }
    let close = |a: &Value, b: &Value| flat(a).iter().zip(flat(b)).all(|(x, y)| (x - y).abs() < 1e-12);
    let pose = post(&app, "/fk", json!({"q": e["q"]})).await;
    assert!(close(&pose["pose"], &e["answer"]), "{pose} vs {e}");
    let id = post(
        &app,
        "/exercises",
        json!({"kind": "id", "count": 1, "seed": 7, "with_answers": true}),
    )
    .await;
    let e = &id["exercises"][0];
    let tau = post(&app, "/id", json!({"q": e["q"], "qd": e["qd"], "qdd": e["qdd"]})).await;
    assert!(close(&tau["tau"], &e["answer"]), "{tau} vs {e}");
    // Bad requests name the field.
    for (body, field) in [
        (json!({"kind": "xk", "count": 1, "seed": 1}), "kind"),
        (json!({"kind": "fk", "count": 0, "seed": 1}), "count"),
        (json!({"kind": "fk", "count": 1001, "seed": 1}), "count"),
        (
            json!({"kind": "fk", "count": 1, "seed": 1, "include": ["unreachable"]}),
            "include[0]",
        ),
        (
            json!({"kind": "fk", "count": 1, "seed": 1, "include": ["weird"]}),
            "include[0]",
        ),
        (json!({"kind": "fk", "count": 1, "seed": -1}), "seed"),
        (json!({"kind": "fk", "count": 2.5, "seed": 1}), "count"),
        (json!({"kind": "fk", "count": 1, "seed": 1.8446744073709552e19}), "seed"),
    ] {
        let problem = expect_problem(app.post_json("/exercises", &body).await, 422, "invalid_request").await;
        assert_eq!(problem["errors"][0]["name"], field, "{body}");
    }
    let problem = expect_problem(
        app.post_json("/exercises", &json!({"kind": "fk", "count": -3, "seed": 1}))
            .await,
        422,
        "invalid_request",
    )
    .await;
    assert!(
        problem["detail"].as_str().unwrap().contains("from 1 to 1000"),
        "{problem}"
    );
    // Whole numbers as JSON Schema counts them (3.0 is an integer), and every u64 seed.
    let set = post(
        &app,
        "/exercises",
        json!({"kind": "fk", "count": 3.0, "seed": 18446744073709551615u64}),
    )
    .await;
    assert_eq!(set["exercises"].as_array().map(Vec::len), Some(3), "{set}");
    assert_eq!(set["seed"], json!(18446744073709551615u64));
    app.stop().await;
}

#[tokio::test]
async fn a_large_batch_is_graded_in_order_each_as_if_alone() {
    // Enough submissions to be spread over threads, with targets shared between students
    // (as a class answering one exercise set) and bad submissions interleaved.
    let (app, _dir) = spawn_app_with_grader().await;
    let set = post(
        &app,
        "/exercises",
        json!({"kind": "ik", "count": 12, "seed": 7, "include": ["generic", "singular", "unreachable"], "with_answers": true}),
    )
    .await;
    let exercises = set["exercises"].as_array().unwrap();
    let mut submissions = Vec::new();
    for i in 0..300 {
        let exercise = &exercises[i % exercises.len()];
        let mut rows: Vec<Vec<f64>> = serde_json::from_value(rounded(&exercise["answer"], 5)).unwrap();
        // Some students drop a solution, some get one wrong.
        if i % 5 == 1 && !rows.is_empty() {
            rows.pop();
        }
        if i % 7 == 2 && !rows.is_empty() {
            rows[0][1] += 0.3;
        }
        submissions.push(json!({"id": format!("s{i:03}"), "target": exercise["target"], "submitted": rows}));
    }
    let mut texts: Vec<String> = submissions.iter().map(Value::to_string).collect();
    // Unreadable submissions keep their id and fail alone with their path: a number beyond
    // f64, a string where a number belongs, rows mixed with numbers.
    texts[13] = r#"{"id": "s013", "target": [[1,0,0,0.5],[0,1,0,0],[0,0,1,0.5],[0,0,0,1]], "submitted": [[1e999, 0, 0, 0, 0, 0]]}"#.into();
    texts[140] = r#"{"id": "s140", "target": [[1,0,0,0.5],[0,1,0,0],[0,0,1,0.5],[0,0,0,1]], "submitted": [[0, 0, "x", 0, 0, 0]]}"#.into();
    texts[299] = r#"{"id": "s299", "target": [[1,0,0,0.5],[0,1,0,0],[0,0,1,0.5],[0,0,0,1]], "submitted": [[0, 0, 0, 0, 0, 0], 1]}"#.into();
    let body = format!(r#"{{"kind": "ik", "submissions": [{}]}}"#, texts.join(","));
    let response = app.post_text("/grade", body).await;
    assert_eq!(response.status(), 200);
    let answer: Value = response.json().await.unwrap();
    let results = answer["results"].as_array().unwrap();
    assert_eq!(results.len(), 300);
    for (i, expected_name) in [(13, "submitted[0][0]"), (140, "submitted[0][2]"), (299, "submitted[1]")] {
        assert_eq!(results[i]["id"], format!("s{i:03}"), "{}", results[i]);
        assert_eq!(results[i]["index"], i);
        let name = results[i]["error"]["errors"][0]["name"].as_str().unwrap_or_default();
        assert_eq!(name, format!("submissions[{i}].{expected_name}"), "{}", results[i]);
    }
    // Every other verdict is the one its submission gets on its own.
    let mut passed = 0;
    for (i, submission) in submissions.iter().enumerate() {
        if [13, 140, 299].contains(&i) {
            continue;
        }
        let mut single = submission.clone();
        single["kind"] = json!("ik");
        let alone = post(&app, "/grade", single).await;
        let mut batched = results[i].clone();
        assert_eq!(batched["id"], format!("s{i:03}"));
        batched.as_object_mut().unwrap().remove("id");
        let mut alone_verdict = alone.clone();
        for key in [
            "kind",
            "robot",
            "base",
            "tip",
            "joints",
            "angle_unit",
            "tolerance",
            "family",
            "service_version",
            "id",
        ] {
            alone_verdict.as_object_mut().unwrap().remove(key);
        }
        assert_eq!(batched, alone_verdict, "submission {i}");
        passed += usize::from(batched["pass"] == true);
    }
    // The mix above: not all pass, not all fail.
    assert!(passed > 100 && passed < 290, "{passed} passed");
    // A large body is read off the async runtime, with the same problems as a small one.
    let cut = format!(r#"{{"kind": "ik", "submissions": [{}"#, texts.join(","));
    assert!(cut.len() > 100_000);
    let response = app.post_text("/grade", cut).await;
    expect_problem(response, 400, "malformed_json").await;
    let big_kind = format!(r#"{{"kind": "ikk", "submissions": [{}]}}"#, texts.join(","));
    let response = app.post_text("/grade", big_kind).await;
    let problem = expect_problem(response, 422, "invalid_request").await;
    assert_eq!(problem["errors"][0]["name"], "kind", "{problem}");
    app.stop().await;
}
