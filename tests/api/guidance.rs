//! Answers a student can act on: field paths in plain words, hints for the usual mistakes,
//! degrees, MATLAB's shapes, per-item batch errors, missing-branch reasons, default tips.

use serde_json::{json, Value};

use crate::helpers::{expect_problem, fixture, matrix, max_abs_diff, spawn_app, TestApp};

const COURSE_Q: [f64; 6] = [0.5, 1.0, -0.8, 0.2, -0.4, 0.6];

async fn upload_text(app: &TestApp, text: String) -> String {
    let response = app.post_urdf(text).await;
    assert!(response.status().is_success(), "{}", response.status());
    response.json::<Value>().await.unwrap()["id"]
        .as_str()
        .unwrap()
        .to_string()
}

/// The one entry of `errors` of a 422 `invalid_request`, as (name, reason).
async fn invalid_field(app: &TestApp, path: &str, body: Value) -> (String, String) {
    let problem = expect_problem(app.post_json(path, &body).await, 422, "invalid_request").await;
    let error = &problem["errors"][0];
    (
        error["name"].as_str().unwrap().to_string(),
        error["reason"].as_str().unwrap().to_string(),
    )
}

#[tokio::test]
async fn wrong_shapes_name_the_field_in_plain_words() {
    let (app, _dir) = spawn_app().await;
    let (name, reason) = invalid_field(&app, "/fk", json!({"q": ["0.5", 1, -0.8, 0.2, -0.4, 0.6]})).await;
    assert_eq!(name, "q[0]");
    assert_eq!(reason, "expected a number, got the string \"0.5\"");
    // Nested arrays: the path goes down to the entry (in a batch too: a row that is not
    // numbers fails the request, naming it).
    let (name, reason) = invalid_field(&app, "/fk", json!({"qs": [COURSE_Q, [0, 0, "x", 0, 0, 0]]})).await;
    assert_eq!(name, "qs[1][2]");
    assert_eq!(reason, "expected a number, got the string \"x\"");
    let (name, reason) = invalid_field(&app, "/fk", json!({"qs": [COURSE_Q, [0, 0, true, 0, 0, 0]]})).await;
    assert_eq!(
        (name.as_str(), reason.as_str()),
        ("qs[1][2]", "expected a number, got true")
    );
    let (name, _) = invalid_field(&app, "/fk", json!({"qs": [false]})).await;
    assert_eq!(name, "qs[0]");
    let (name, reason) = invalid_field(
        &app,
        "/ik",
        json!({"target": [[1, 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, "x"], [0, 0, 0, 1]]}),
    )
    .await;
    assert_eq!(name, "target[2][3]");
    assert_eq!(reason, "expected a number, got the string \"x\"");
    // null is what MATLAB's jsonencode writes for NaN.
    let (name, reason) = invalid_field(&app, "/fk", json!({"q": [null, 1, 1, 1, 1, 1]})).await;
    assert_eq!(name, "q[0]");
    assert!(
        reason.starts_with("expected a number, got null") && reason.contains("MATLAB"),
        "{reason}"
    );
    // A bare array is not a request object.
    let (name, reason) = invalid_field(&app, "/fk", json!(COURSE_Q)).await;
    assert_eq!(name, "body");
    assert!(
        reason.contains("expected a JSON object") && reason.contains("got an array"),
        "{reason}"
    );
    // Target fields too, and no Rust type names anywhere.
    let (name, reason) = invalid_field(&app, "/ik", json!({"target": {"position": [1, 2], "rpy": [0, 0, 0]}})).await;
    assert_eq!(name, "target.position");
    assert_eq!(reason, "expected an array of 3 numbers, got 2 values");
    let (_, reason) = invalid_field(&app, "/fk", json!({"q": {"a": 1}})).await;
    assert!(
        !reason.contains("f64") && !reason.contains("struct") && !reason.contains("line "),
        "{reason}"
    );
    app.stop().await;
}

#[tokio::test]
async fn usual_mistakes_get_hints() {
    let (app, _dir) = spawn_app().await;
    // An empty body (curl --data-binary @wrong/path sends one).
    for path in ["/fk", "/ik"] {
        let response = app.post_text(path, "").await;
        let problem = expect_problem(response, 400, "empty_body").await;
        assert!(problem["detail"]
            .as_str()
            .unwrap()
            .contains("the request body is empty"));
    }
    let problem = expect_problem(app.post_urdf("").await, 400, "empty_body").await;
    assert!(problem["detail"]
        .as_str()
        .unwrap()
        .starts_with("the request body is empty"));

    // A transposed matrix.
    let pose = app
        .post_json("/fk", &json!({"q": COURSE_Q}))
        .await
        .json::<Value>()
        .await
        .unwrap()["pose"]
        .clone();
    let m = matrix(&pose);
    let transposed: Vec<Vec<f64>> = (0..4).map(|c| (0..4).map(|r| m[r][c]).collect()).collect();
    let problem = expect_problem(
        app.post_json("/ik", &json!({"target": transposed})).await,
        422,
        "invalid_target",
    )
    .await;
    assert!(problem["detail"]
        .as_str()
        .unwrap()
        .contains("this looks transposed: rows are rows"));

    // A q of the wrong length names the field and the chain's joints.
    let problem = expect_problem(
        app.post_json("/fk", &json!({"q": [0, 0, 0, 0, 0, 0, 0]})).await,
        422,
        "dimension_mismatch",
    )
    .await;
    assert_eq!(problem["errors"][0]["name"], "q");
    assert!(
        problem["errors"][0]["reason"]
            .as_str()
            .unwrap()
            .contains("joint_0, joint_1"),
        "{problem}"
    );

    // A robot's name used as its id.
    let ur5 = upload_text(&app, fixture("ur5_robot.urdf")).await;
    let problem = expect_problem(
        app.post_json("/fk", &json!({"robot": "ur5", "q": [0, 0, 0, 0, 0, 0]}))
            .await,
        404,
        "robot_not_found",
    )
    .await;
    let detail = problem["detail"].as_str().unwrap();
    assert!(
        detail.contains(&format!("id '{ur5}'")) && detail.contains("GET /robots"),
        "{detail}"
    );
    let problem = expect_problem(app.get("/robots/nope").await, 404, "robot_not_found").await;
    assert!(problem["detail"].as_str().unwrap().contains("GET /robots"));

    // An unknown link lists the candidates.
    let problem = expect_problem(
        app.post_json("/fk", &json!({"robot": ur5, "tip": "tool", "q": [0, 0, 0, 0, 0, 0]}))
            .await,
        404,
        "link_not_found",
    )
    .await;
    let detail = problem["detail"].as_str().unwrap();
    assert!(
        detail.starts_with("tip: no link named 'tool'; candidates: tool0"),
        "{detail}"
    );
    assert!(detail.contains("ee_link"), "{detail}");

    // An unknown base says it is the base, and offers the root.
    let problem = expect_problem(
        app.post_json("/fk", &json!({"base": "world", "q": COURSE_Q})).await,
        404,
        "link_not_found",
    )
    .await;
    assert_eq!(problem["detail"], "base: no link named 'world'; candidates: base_link");
    // A file path sent instead of the file.
    let response = app
        .post_text("/robots", r#"{"urdf": "tests/fixtures/ur5_robot.urdf"}"#)
        .await;
    let problem = expect_problem(response, 422, "invalid_request").await;
    assert!(problem["detail"].as_str().unwrap().contains("looks like a file path"));
    // Valid JSON of the wrong type is the field's fault (a 422), never "malformed JSON".
    let (name, reason) = invalid_field(&app, "/fk", json!({"q": COURSE_Q, "angle_unit": 5})).await;
    assert_eq!(name, "angle_unit");
    assert!(reason.contains("\"rad\" or \"deg\""), "{reason}");
    // As for every optional field, null is the default.
    let answer: Value = app
        .post_json("/fk", &json!({"q": COURSE_Q, "angle_unit": null}))
        .await
        .json()
        .await
        .unwrap();
    assert_eq!(answer["angle_unit"], "rad");

    // q sent to /ik, target sent to /fk.
    let (name, reason) = invalid_field(&app, "/ik", json!({"q": COURSE_Q})).await;
    assert_eq!(name, "q");
    assert!(
        reason.starts_with("unknown field \"q\"") && reason.contains("did you mean POST /fk?"),
        "{reason}"
    );
    let (_, reason) = invalid_field(&app, "/fk", json!({"target": [[1, 0, 0, 0]]})).await;
    assert!(reason.contains("did you mean POST /ik?"), "{reason}");

    // A batch sent in the single input's field points to the batch's.
    let (name, reason) = invalid_field(&app, "/fk", json!({"q": [COURSE_Q, COURSE_Q]})).await;
    assert_eq!(name, "q[0]");
    assert_eq!(
        reason,
        "expected a number, got an array; q is one configuration; send several as \"qs\": [[…], …]"
    );
    let pose = json!([[1, 0, 0, 0.5], [0, 1, 0, 0], [0, 0, 1, 0.5], [0, 0, 0, 1]]);
    let position_rpy = json!({"position": [0.5, 0, 0.5], "rpy": [0, 0, 0]});
    for (target, field) in [(json!([pose]), "target[0][0]"), (json!([position_rpy]), "target[0]")] {
        let (name, reason) = invalid_field(&app, "/ik", json!({ "target": target })).await;
        assert_eq!(name, field);
        assert!(reason.ends_with("; send several as \"targets\": [pose, …]"), "{reason}");
    }
    let zeros = [0.0; 6];
    let (name, reason) = invalid_field(&app, "/id", json!({"q": zeros, "qd": [zeros], "qdd": zeros})).await;
    assert_eq!(name, "qd[0]");
    assert!(reason.contains("\"samples\": [{\"q\": […], …}, …]"), "{reason}");
    // Other wrong types get no such hint: a batch row with an array in it, a string in q.
    let (name, reason) = invalid_field(&app, "/fk", json!({"qs": [[COURSE_Q]]})).await;
    assert_eq!(
        (name.as_str(), reason.as_str()),
        ("qs[0][0]", "expected a number, got an array")
    );
    // /jacobian has no batch: it says so.
    let (_, reason) = invalid_field(&app, "/jacobian", json!({"q": [COURSE_Q]})).await;
    assert!(reason.contains("/jacobian takes one configuration"), "{reason}");
    // A required field left out is named by its own path, with what it takes.
    let (name, reason) = invalid_field(&app, "/grade", json!({"q": COURSE_Q, "submitted": [[1, 0, 0, 0]]})).await;
    assert_eq!(name, "kind");
    assert!(
        reason.starts_with("this field is required; ") && reason.contains("\"mass_matrix\""),
        "{reason}"
    );
    let body = json!({"kind": "fk", "q": [COURSE_Q], "submitted": [[1, 0, 0, 0]]});
    let (name, reason) = invalid_field(&app, "/grade", body).await;
    assert_eq!(name, "q[0]");
    assert!(
        reason.ends_with("a batch is \"submissions\": [{\"id\", …, \"submitted\"}, …]"),
        "{reason}"
    );
    let (name, reason) = invalid_field(&app, "/exercises", json!({"kind": "fk", "count": 2})).await;
    assert_eq!(
        (name.as_str(), reason.as_str()),
        (
            "seed",
            "this field is required; any whole number from 0: the same seed gives the same set"
        )
    );
    let (name, reason) = invalid_field(&app, "/ik", json!({"target": {"rpy": [0, 0, 0]}})).await;
    assert_eq!(
        (name.as_str(), reason.as_str()),
        ("target.position", "this field is required")
    );
    // Numbers a message echoes are written short: 1e308, not its 309 digits.
    let body = json!({"method": "numeric", "target": {"position": [0.5, 0, 0.5]}, "numeric": {"tolerance": 1e308}});
    let (_, reason) = invalid_field(&app, "/ik", body).await;
    assert_eq!(reason, "must be 1e-12 to 1e-3, got 1e308");
    // Nesting beyond serde_json's depth is said to be that, not a wrong type.
    let mut weights = json!(1);
    for _ in 0..200 {
        weights = json!({ "x": weights });
    }
    let (_, reason) = invalid_field(
        &app,
        "/ik",
        json!({"target": {"position": [0.5, 0, 0.5]}, "weights": weights}),
    )
    .await;
    assert_eq!(
        reason,
        "nested too deeply: JSON is read to 127 levels of arrays and objects"
    );
    // GET /robots' limit, named, with its range.
    let problem = expect_problem(app.get("/robots?limit=abc").await, 422, "invalid_request").await;
    assert_eq!(problem["errors"][0]["name"], "limit");
    assert_eq!(
        problem["errors"][0]["reason"],
        "a whole number of robots per page, from 1 to 1000; got 'abc'"
    );
    // An id with white space around it.
    let problem = expect_problem(
        app.post_json("/fk", &json!({"robot": "cobot ", "q": COURSE_Q})).await,
        404,
        "robot_not_found",
    )
    .await;
    assert!(
        problem["detail"]
            .as_str()
            .unwrap()
            .contains("without the white space around it, 'cobot' is a robot's id"),
        "{problem}"
    );
    // A URDF sent as JSON, and JSON sent as XML.
    let json_urdf = r#"{"urdf": "<robot name='a'><link name='b'/></robot>"}"#.to_string();
    for (content_type, body, status, code, says) in [
        (
            "application/json",
            crate::helpers::fixture("irb120.urdf"),
            400,
            "malformed_json",
            "content-type: application/xml",
        ),
        (
            "application/xml",
            json_urdf,
            422,
            "invalid_request",
            "the body is JSON but was sent as XML",
        ),
    ] {
        let response = app
            .client
            .post(app.url("/robots"))
            .header("content-type", content_type)
            .body(body)
            .send()
            .await
            .unwrap();
        let problem = expect_problem(response, status, code).await;
        assert!(problem["detail"].as_str().unwrap().contains(says), "{problem}");
    }

    // 415 says what was received and what is accepted.
    let response = app
        .client
        .post(app.url("/fk"))
        .header("content-type", "application/x-www-form-urlencoded")
        .body("{}")
        .send()
        .await
        .unwrap();
    let problem = expect_problem(response, 415, "unsupported_media_type").await;
    let detail = problem["detail"].as_str().unwrap();
    assert!(
        detail.contains("application/json")
            && detail.contains("got 'application/x-www-form-urlencoded'")
            && detail.contains("curl -d"),
        "{detail}"
    );
    let response = app.client.post(app.url("/ik")).body("{}").send().await.unwrap();
    let problem = expect_problem(response, 415, "unsupported_media_type").await;
    assert!(problem["detail"].as_str().unwrap().contains("got no content type"));

    // Echoed values are clipped: a 60 KB robot id does not come back whole.
    let long = "x".repeat(60_000);
    let problem = expect_problem(
        app.post_json("/fk", &json!({"robot": long, "q": [0, 0, 0, 0, 0, 0]}))
            .await,
        404,
        "robot_not_found",
    )
    .await;
    assert!(problem["detail"].as_str().unwrap().len() < 400);
    app.stop().await;
}

#[tokio::test]
async fn degrees_are_opt_in_and_stated_and_limits_are_warned() {
    let (app, _dir) = spawn_app().await;
    let radians: Value = app
        .post_json("/fk", &json!({"q": COURSE_Q}))
        .await
        .json()
        .await
        .unwrap();
    assert_eq!(radians["angle_unit"], "rad");
    assert!(radians.get("warnings").is_none());
    let degrees: Vec<f64> = COURSE_Q.iter().map(|q| q.to_degrees()).collect();
    // Degrees sent as radians: answered, with a warning per joint outside its limits.
    let answer: Value = app.post_json("/fk", &json!({"q": degrees})).await.json().await.unwrap();
    let warnings = answer["warnings"].as_array().unwrap();
    assert!(!warnings.is_empty());
    assert!(
        warnings
            .iter()
            .any(|w| w.as_str().unwrap().contains("is it in degrees?")),
        "{warnings:?}"
    );
    // /jacobian warns alike, and not in degrees.
    let jacobian: Value = app
        .post_json("/jacobian", &json!({"q": degrees}))
        .await
        .json()
        .await
        .unwrap();
    assert_eq!(jacobian["warnings"], answer["warnings"]);
    let jacobian: Value = app
        .post_json("/jacobian", &json!({"q": degrees, "angle_unit": "deg"}))
        .await
        .json()
        .await
        .unwrap();
    assert!(jacobian.get("warnings").is_none(), "{jacobian}");
    // With angle_unit deg, the same pose, RPY in degrees.
    let answer: Value = app
        .post_json("/fk", &json!({"q": degrees, "angle_unit": "deg"}))
        .await
        .json()
        .await
        .unwrap();
    assert_eq!(answer["angle_unit"], "deg");
    assert!(answer.get("warnings").is_none(), "{answer}");
    assert!(max_abs_diff(&matrix(&answer["pose"]), &matrix(&radians["pose"])) < 1e-12);
    for i in 0..3 {
        let (d, r) = (answer["rpy"][i].as_f64().unwrap(), radians["rpy"][i].as_f64().unwrap());
        assert!((d - r.to_degrees()).abs() < 1e-9);
    }
    // IK with an RPY in degrees sent as radians: answered, with a warning.
    let wrong = json!({"position": radians["position"], "rpy": answer["rpy"]});
    let ik: Value = app
        .post_json("/ik", &json!({"target": wrong}))
        .await
        .json()
        .await
        .unwrap();
    assert!(
        ik["warnings"][0].as_str().unwrap().contains("is it in degrees?"),
        "{ik}"
    );
    // IK in degrees: rpy target and solutions in degrees, the same solutions.
    let target = json!({"position": radians["position"], "rpy": answer["rpy"]});
    let ik: Value = app
        .post_json("/ik", &json!({"target": target, "angle_unit": "deg"}))
        .await
        .json()
        .await
        .unwrap();
    assert_eq!(ik["angle_unit"], "deg");
    let ik_rad: Value = app
        .post_json("/ik", &json!({"target": radians["pose"]}))
        .await
        .json()
        .await
        .unwrap();
    let (deg, rad) = (
        ik["solutions"].as_array().unwrap(),
        ik_rad["solutions"].as_array().unwrap(),
    );
    assert_eq!(deg.len(), 8);
    assert_eq!(deg.len(), rad.len());
    for (d, r) in deg.iter().zip(rad) {
        for j in 0..6 {
            let (d, r) = (d[j].as_f64().unwrap(), r[j].as_f64().unwrap());
            assert!((d - r.to_degrees()).abs() < 1e-7, "{d} vs {r}");
        }
    }
    app.stop().await;
}

/// A target in millimetres sent as metres is out of any reach, and the answer says so and
/// asks whether it is in millimetres (a batch's, naming the first such target); a target
/// merely out of reach, or within it, is not told that.
#[tokio::test]
async fn a_target_in_millimetres_is_warned() {
    let (app, _dir) = spawn_app().await;
    let ik = |position: Value| {
        let app = &app;
        async move {
            let body = json!({"target": {"position": position, "rpy": [0.0, 0.0, 0.0]}});
            let answer = app.post_json("/ik", &body).await;
            assert_eq!(answer.status(), 200);
            answer.json::<Value>().await.unwrap()
        }
    };
    let millimetres = ik(json!([400.0, 200.0, 500.0])).await;
    assert_eq!(millimetres["solutions"].as_array().unwrap().len(), 0, "{millimetres}");
    let warnings = millimetres["warnings"].as_array().expect("warnings");
    assert!(
        warnings.iter().any(|w| {
            let w = w.as_str().unwrap();
            w.starts_with("target.position is 670.8 m from the base") && w.contains("is it in millimetres?")
        }),
        "{millimetres}"
    );
    // Out of reach in metres and in millimetres alike (5 km), and within reach: no such hint.
    for position in [
        json!([5000.0, 0.0, 0.0]),
        json!([5.0, 0.0, 0.0]),
        json!([0.4, 0.2, 0.5]),
    ] {
        let answer = ik(position).await;
        assert!(answer.get("warnings").is_none(), "{answer}");
    }
    // A batch names its first such target and counts the others.
    let target = |x: f64| json!({"position": [x, 200.0, 500.0], "rpy": [0.0, 0.0, 0.0]});
    let reachable = json!({"position": [0.4, 0.2, 0.5], "rpy": [0.0, 0.0, 0.0]});
    let targets = json!([reachable, target(400.0), target(300.0), target(350.0)]);
    let batch: Value = app
        .post_json("/ik", &json!({"targets": targets}))
        .await
        .json()
        .await
        .unwrap();
    let warnings = batch["warnings"].as_array().expect("warnings");
    assert_eq!(warnings.len(), 1, "{batch}");
    let warning = warnings[0].as_str().unwrap();
    assert!(
        warning.starts_with("targets[1].position (and 2 more targets) is 670.8 m from the base")
            && warning.contains("is it in millimetres?"),
        "{warning}"
    );
    app.stop().await;
}

#[tokio::test]
async fn matlab_shapes_are_accepted() {
    let (app, _dir) = spawn_app().await;
    let one_joint = r#"<robot name="pendulum"><link name="a"/><link name="b"/>
        <joint name="j" type="continuous"><parent link="a"/><child link="b"/><origin xyz="0 0 1"/><axis xyz="0 1 0"/></joint></robot>"#;
    let id = upload_text(&app, one_joint.to_string()).await;
    // A scalar for a one-joint q.
    let scalar: Value = app
        .post_json("/fk", &json!({"robot": id, "q": 0.3}))
        .await
        .json()
        .await
        .unwrap();
    let array: Value = app
        .post_json("/fk", &json!({"robot": id, "q": [0.3]}))
        .await
        .json()
        .await
        .unwrap();
    assert_eq!(scalar["pose"], array["pose"]);
    // A flat qs for a one-joint chain: one configuration per number.
    let flat: Value = app
        .post_json("/fk", &json!({"robot": id, "qs": [0.1, 0.2, 0.3]}))
        .await
        .json()
        .await
        .unwrap();
    assert_eq!(flat["poses"].as_array().unwrap().len(), 3);
    assert_eq!(flat["poses"][2]["pose"], array["pose"]);
    // A flat qs of dof numbers is one row.
    let row: Value = app
        .post_json("/fk", &json!({"qs": COURSE_Q}))
        .await
        .json()
        .await
        .unwrap();
    let single: Value = app
        .post_json("/fk", &json!({"q": COURSE_Q}))
        .await
        .json()
        .await
        .unwrap();
    assert_eq!(row["poses"].as_array().unwrap().len(), 1);
    assert_eq!(row["poses"][0]["pose"], single["pose"]);
    // A single 4×4 in targets is one target.
    let ik: Value = app
        .post_json("/ik", &json!({"targets": single["pose"]}))
        .await
        .json()
        .await
        .unwrap();
    let results = ik["results"].as_array().unwrap();
    assert_eq!(results.len(), 1);
    assert_eq!(results[0]["solutions"].as_array().unwrap().len(), 8);
    app.stop().await;
}

#[tokio::test]
async fn batch_items_answer_their_own_problems() {
    let (app, _dir) = spawn_app().await;
    let pose = app
        .post_json("/fk", &json!({"q": COURSE_Q}))
        .await
        .json::<Value>()
        .await
        .unwrap()["pose"]
        .clone();
    // Targets of the right shape that no pose is, or no arm reaches, answer on their own.
    let targets = json!([
        pose,
        [[2, 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1]],
        {"position": [0.5, 0.2, 0.4], "quaternion": {"w": 0, "x": 0, "y": 0, "z": 0}},
        {"position": [9, 0, 0], "rpy": [0, 0, 0]},
    ]);
    let response = app.post_json("/ik", &json!({"targets": targets})).await;
    assert_eq!(response.status(), 200);
    let answer: Value = response.json().await.unwrap();
    let results = answer["results"].as_array().unwrap();
    assert_eq!(results.len(), 4);
    assert_eq!(results[0]["solutions"].as_array().unwrap().len(), 8);
    let error = |i: usize| (&results[i]["index"], &results[i]["error"]);
    let (index, e) = error(1);
    assert_eq!((index, &e["code"]), (&json!(1), &json!("invalid_target")));
    assert!(e["detail"].as_str().unwrap().contains("not orthonormal"));
    let (_, e) = error(2);
    assert_eq!(e["code"], "invalid_target");
    assert!(e["detail"].as_str().unwrap().contains("quaternion's norm is 0"));
    // A target of the wrong shape is a programming error: the request fails, naming it.
    for (target, name, words) in [
        (
            json!([[1, 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, 0]]),
            "targets[1]",
            "4 rows, got 3",
        ),
        (
            json!({"position": [0.5, 0.2, "x"], "rpy": [0, 0, 0]}),
            "targets[1].position[2]",
            "the string",
        ),
        (
            json!({"position": [0.5, 0.2, 0.4], "x": 1}),
            "targets[1].x",
            "unknown field",
        ),
        // A quaternion as an array is ambiguous (x, y, z, w or w, x, y, z?): refused, saying so.
        (
            json!({"position": [0.5, 0.2, 0.4], "quaternion": [0, 0, 0, 1]}),
            "targets[1].quaternion",
            "ambiguous",
        ),
    ] {
        let problem = expect_problem(
            app.post_json("/ik", &json!({"targets": [pose, target]})).await,
            422,
            "invalid_request",
        )
        .await;
        assert_eq!(problem["errors"][0]["name"], name, "{problem}");
        assert!(problem["detail"].as_str().unwrap().contains(words), "{problem}");
    }
    // In an FK batch too: a row of the wrong length is its own problem, a row that is not
    // numbers (MATLAB's null for NaN) fails the request.
    let response = app.post_json("/fk", &json!({"qs": [COURSE_Q, [0, 0], COURSE_Q]})).await;
    assert_eq!(response.status(), 200);
    let answer: Value = response.json().await.unwrap();
    let poses = answer["poses"].as_array().unwrap();
    assert!(poses[0]["pose"].is_array() && poses[2]["pose"].is_array());
    assert_eq!(poses[1]["index"], 1);
    assert_eq!(poses[1]["error"]["code"], "dimension_mismatch");
    let problem = expect_problem(
        app.post_json("/fk", &json!({"qs": [COURSE_Q, [null, 0, 0, 0, 0, 0], COURSE_Q]}))
            .await,
        422,
        "invalid_request",
    )
    .await;
    assert_eq!(problem["errors"][0]["name"], "qs[1][0]");
    assert!(problem["detail"].as_str().unwrap().contains("MATLAB"));
    // Unreachable is an answer, not an error.
    assert_eq!(results[3]["solutions"], json!([]));
    assert!(results[3]["reason"].as_str().unwrap().contains("out of reach"));
    // A request-level fault still fails the whole request.
    expect_problem(
        app.post_json("/ik", &json!({"robot": "nope", "targets": [pose]})).await,
        404,
        "robot_not_found",
    )
    .await;
    app.stop().await;
}

#[tokio::test]
async fn missing_branches_are_explained() {
    let (app, _dir) = spawn_app().await;
    let ur5 = upload_text(&app, fixture("ur5_robot.urdf")).await;
    let chain = json!({"robot": ur5, "base": "base_link", "tip": "tool0"});
    let mut fk = chain.clone();
    fk["q"] = json!([0.1, 0.1, 0.1, 0.1, 0.1, 0.1]);
    let pose = app.post_json("/fk", &fk).await.json::<Value>().await.unwrap()["pose"].clone();
    let mut ik = chain.clone();
    ik["target"] = pose;
    let answer: Value = app.post_json("/ik", &ik).await.json().await.unwrap();
    assert_eq!(answer["solutions"].as_array().unwrap().len(), 6);
    let missing = answer["missing"].as_array().unwrap();
    assert_eq!(missing.len(), 2, "{missing:?}");
    for m in missing {
        assert_eq!(m["branch"]["shoulder"], "back", "{m}");
        let reason = m["reason"].as_str().unwrap();
        assert!(
            reason.contains("the elbow cannot reach") && reason.contains("beyond a2 + a3 = 0.8173 m"),
            "{reason}"
        );
    }
    // Every returned branch is absent from `missing`, and together they are the full set.
    let mut branches: Vec<Value> = answer["details"]
        .as_array()
        .unwrap()
        .iter()
        .map(|d| d["branch"].clone())
        .collect();
    branches.extend(missing.iter().map(|m| m["branch"].clone()));
    branches.sort_by_key(|b| b.to_string());
    branches.dedup();
    assert_eq!(branches.len(), 8);
    app.stop().await;
}

#[tokio::test]
async fn default_tips_mean_the_arm_and_closed_forms_are_named() {
    let (app, _dir) = spawn_app().await;
    let summary = |id: String| {
        let app = &app;
        async move { app.get(&format!("/robots/{id}")).await.json::<Value>().await.unwrap() }
    };
    let ur5 = summary(upload_text(&app, fixture("ur5_robot.urdf")).await).await;
    assert_eq!(ur5["default_chain"]["tip"], "tool0");
    assert_eq!(ur5["default_chain"]["ik"]["method"], "analytic");
    let panda = summary(upload_text(&app, fixture("panda.urdf")).await).await;
    assert_eq!(panda["default_chain"]["tip"], "panda_hand_tcp");
    assert_eq!(panda["default_chain"]["dof"], 7);
    // A five-fingered hand: the palm, not a finger.
    let tiago = summary(
        upload_text(
            &app,
            fixture("example-robot-data/robots/tiago_description/robots/tiago.urdf"),
        )
        .await,
    )
    .await;
    assert_eq!(tiago["default_chain"]["tip"], "hand_palm_link");
    assert_eq!(tiago["default_chain"]["dof"], 8);
    let z1_text = fixture("example-robot-data/robots/z1_description/urdf/z1.urdf");
    let z1_id = upload_text(&app, z1_text).await;
    let z1 = summary(z1_id.clone()).await;
    assert_eq!(z1["default_chain"]["dof"], 6);
    assert_eq!(z1["default_chain"]["tip"], "gripperStator");
    assert_eq!(z1["default_chain"]["ik"]["method"], "analytic");
    let tips = z1["candidate_tips"].as_array().unwrap();
    let gripper = tips.iter().find(|t| t["link"] == "gripperMover").unwrap();
    assert_eq!(
        (gripper["dof"].as_u64(), gripper["ik"].as_str()),
        (Some(7), Some("numeric"))
    );
    assert!(
        gripper["ik_reason"].as_str().unwrap().contains("7 degrees of freedom"),
        "{gripper}"
    );
    let stator = tips.iter().find(|t| t["link"] == "gripperStator").unwrap();
    assert!(stator.get("ik_reason").is_none(), "{stator}");
    // Why `auto` picks the closed form: its family.
    assert!(stator["ik_family"].as_str().is_some_and(|f| !f.is_empty()), "{stator}");
    assert!(gripper.get("ik_family").is_none(), "{gripper}");
    // Closed-form IK asked for on the 7-joint gripper chain names the tips that have one.
    let problem = expect_problem(
        app.post_json(
            "/ik",
            &json!({"robot": z1_id, "tip": "gripperMover", "method": "analytic", "target": {"position": [0.3, 0, 0.3], "rpy": [0, 0, 0]}}),
        )
        .await,
        422,
        "no_analytic_solver",
    )
    .await;
    let detail = problem["detail"].as_str().unwrap();
    assert!(detail.contains("have a closed form: gripperStator"), "{detail}");
    app.stop().await;
}

#[tokio::test]
async fn enforced_limits_say_which_joint_in_the_request_unit() {
    let (app, _dir) = spawn_app().await;
    // UR5 with the elbow limited to [0, 3] rad: the negative-elbow branches are dropped.
    let text = fixture("ur5_robot.urdf").replace(
        r#"<limit effort="150.0" lower="-3.14159265359" upper="3.14159265359" velocity="3.15"/>"#,
        r#"<limit effort="150.0" lower="0" upper="3" velocity="3.15"/>"#,
    );
    let id = upload_text(&app, text).await;
    let q = [0.3, -0.9, 1.2, -0.6, 0.8, 0.4];
    let fk: Value = app
        .post_json("/fk", &json!({"robot": id, "q": q}))
        .await
        .json()
        .await
        .unwrap();
    let body = json!({"robot": id, "target": fk["pose"], "limits": "enforce", "angle_unit": "deg"});
    let answer: Value = app.post_json("/ik", &body).await.json().await.unwrap();
    let solutions = answer["solutions"].as_array().unwrap();
    let missing = answer["missing"].as_array().unwrap();
    assert_eq!(solutions.len() + missing.len(), 8, "{answer}");
    assert!(!missing.is_empty() && !solutions.is_empty());
    for m in missing {
        let reason = m["reason"].as_str().unwrap();
        assert!(
            reason.starts_with("outside the joint limits: joint 'elbow_joint' (q[2]) would be -")
                && reason.contains("outside [0.0000, 171.8873] deg even with 360° turns"),
            "{reason}"
        );
    }
    for s in solutions {
        let elbow = s[2].as_f64().unwrap();
        assert!((0.0..=3f64.to_degrees()).contains(&elbow), "{elbow}");
    }
    app.stop().await;
}
