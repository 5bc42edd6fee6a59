//! `POST /id`, `/gravity`, `/mass-matrix`, `/nle`, `/fd` as a user calls them: against
//! Pinocchio's answers, against each other, in degrees and in batches, and with bad input.

use serde_json::{json, Value};

use crate::helpers::{expect_problem, fixture, spawn_app, TestApp};

fn numbers(v: &Value) -> Vec<f64> {
    v.as_array()
        .unwrap_or_else(|| panic!("not an array: {v}"))
        .iter()
        .map(|x| x.as_f64().unwrap())
        .collect()
}

fn rows(v: &Value) -> Vec<f64> {
    v.as_array().unwrap().iter().flat_map(numbers).collect()
}

fn assert_close(got: &[f64], want: &[f64], tolerance: f64, what: &str) {
    assert_eq!(got.len(), want.len(), "{what}");
    let scale = want.iter().fold(1.0f64, |m, v| m.max(v.abs()));
    for (i, (g, w)) in got.iter().zip(want).enumerate() {
        assert!((g - w).abs() <= tolerance * scale, "{what}[{i}]: {g} vs {w}");
    }
}

/// The 422 problem `path` answers to `body`, with its code checked.
async fn refused(app: &TestApp, path: &str, body: Value, code: &str) -> Value {
    expect_problem(app.post_json(path, &body).await, 422, code).await
}

async fn post(app: &TestApp, path: &str, body: Value) -> Value {
    let response = app.post_json(path, &body).await;
    let status = response.status();
    let answer: Value = response.json().await.unwrap();
    assert_eq!(status, 200, "{path}: {answer}");
    answer
}

/// Every reference case of the course cobot and Panda, through every endpoint.
#[tokio::test]
async fn every_endpoint_agrees_with_pinocchio_for_uploaded_robots_too() {
    let (app, _dir) = spawn_app().await;
    let panda: Value = app.post_urdf(fixture("panda.urdf")).await.json().await.unwrap();
    let panda_id = panda["id"].as_str().unwrap().to_string();
    let reference: Value = serde_json::from_str(&fixture("dynamics/reference.json")).unwrap();
    let mut checked = 0;
    for case in reference["cases"].as_array().unwrap() {
        let robot = match case["urdf"].as_str().unwrap() {
            "src/store/Cobot.urdf" => "cobot".to_string(),
            "tests/fixtures/panda.urdf" => panda_id.clone(),
            _ => continue,
        };
        let name = case["name"].as_str().unwrap();
        let mut common = json!({"robot": robot, "base": case["base"], "tip": case["tip"], "q": case["q"],
            "gravity": case["gravity"]});
        if !case["payload"].is_null() {
            common["payload"] = case["payload"].clone();
        }
        let with = |extra: Value| {
            let mut body = common.clone();
            body.as_object_mut().unwrap().extend(extra.as_object().unwrap().clone());
            body
        };
        let id = post(&app, "/id", with(json!({"qd": case["qd"], "qdd": case["qdd"]}))).await;
        assert_eq!(id["joints"], case["joints"], "{name}");
        let endpoints = [
            ("/id", id.clone(), "tau", "tau"),
            (
                "/gravity",
                post(&app, "/gravity", with(json!({}))).await,
                "tau",
                "gravity_torques",
            ),
            (
                "/mass-matrix",
                post(&app, "/mass-matrix", with(json!({}))).await,
                "mass_matrix",
                "mass_matrix",
            ),
            (
                "/nle",
                post(&app, "/nle", with(json!({"qd": case["qd"]}))).await,
                "nle",
                "nle",
            ),
            (
                "/fd",
                post(&app, "/fd", with(json!({"qd": case["qd"], "tau": case["fd_tau"]}))).await,
                "qdd",
                "fd_qdd",
            ),
        ];
        for (path, answer, field, reference) in endpoints {
            let flat = |v: &Value| if field == "mass_matrix" { rows(v) } else { numbers(v) };
            assert_close(
                &flat(&answer[field]),
                &flat(&case[reference]),
                1e-9,
                &format!("{name} {path}"),
            );
        }
        // And the endpoints agree with each other: fd(q, qd, id(q, qd, qdd)) = qdd.
        let back = post(&app, "/fd", with(json!({"qd": case["qd"], "tau": id["tau"]}))).await;
        assert_close(
            &numbers(&back["qdd"]),
            &numbers(&case["qdd"]),
            1e-8,
            &format!("{name} fd(id)"),
        );
        checked += 1;
    }
    assert!(checked >= 30, "{checked} cases");
    app.stop().await;
}

#[tokio::test]
async fn degrees_convert_positions_rates_and_the_answer_of_fd() {
    let (app, _dir) = spawn_app().await;
    let q = [0.5, 1.0, -0.8, 0.2, -0.4, 0.6];
    let qd = [0.3, -0.2, 0.5, 1.0, -0.7, 0.4];
    let qdd = [1.0, 0.5, -0.5, 2.0, 0.0, -1.0];
    let deg = |v: &[f64]| v.iter().map(|x| x.to_degrees()).collect::<Vec<_>>();
    let rad = post(&app, "/id", json!({"q": q, "qd": qd, "qdd": qdd})).await;
    let degrees = post(
        &app,
        "/id",
        json!({"q": deg(&q), "qd": deg(&qd), "qdd": deg(&qdd), "angle_unit": "deg"}),
    )
    .await;
    assert_eq!(degrees["angle_unit"], "deg");
    assert_close(&numbers(&degrees["tau"]), &numbers(&rad["tau"]), 1e-12, "tau");
    assert!(degrees.get("warnings").is_none(), "{degrees}");
    let fd = post(
        &app,
        "/fd",
        json!({"q": deg(&q), "qd": deg(&qd), "tau": rad["tau"], "angle_unit": "deg"}),
    )
    .await;
    assert_close(&numbers(&fd["qdd"]), &deg(&qdd), 1e-9, "qdd in deg/s²");
    // Degrees sent as radians: the q warnings say so.
    let wrong = post(&app, "/gravity", json!({"q": deg(&q)})).await;
    let warnings = wrong["warnings"].to_string();
    assert!(warnings.contains("angle_unit"), "{warnings}");
    app.stop().await;
}

#[tokio::test]
async fn a_trajectory_batch_answers_per_sample_with_paths_for_bad_ones() {
    let (app, _dir) = spawn_app().await;
    // A 10,000-sample trajectory, each state with its own answer.
    let samples: Vec<Value> = (0..10_000)
        .map(|k| {
            let t = k as f64 * 1e-3;
            let q: Vec<f64> = (0..6).map(|i| (t * (1.0 + i as f64)).sin()).collect();
            let qd: Vec<f64> = (0..6)
                .map(|i| (1.0 + i as f64) * (t * (1.0 + i as f64)).cos())
                .collect();
            let qdd: Vec<f64> = (0..6)
                .map(|i| -(1.0 + i as f64).powi(2) * (t * (1.0 + i as f64)).sin())
                .collect();
            json!({"q": q, "qd": qd, "qdd": qdd})
        })
        .collect();
    let answer = post(&app, "/id", json!({"samples": samples})).await;
    let results = answer["results"].as_array().unwrap();
    assert_eq!(results.len(), 10_000);
    // Each result is the single request's answer.
    for k in [0, 4321, 9999] {
        let single = post(&app, "/id", samples[k].clone()).await;
        assert_eq!(results[k]["tau"], single["tau"], "sample {k}");
    }
    // Samples the endpoint cannot answer (the wrong length, a field it does not read, one it
    // needs and lacks) fail alone, named by path.
    let answer = post(
        &app,
        "/gravity",
        json!({"samples": [{"q": [0, 0, 0, 0, 0, 0]}, {"q": [0, 0]},
            {"q": [0, 0, 0, 0, 0, 0], "qd": [0, 0, 0, 0, 0, 0]}, {"q": [0, 0, 0, 0, 0, 0]}]}),
    )
    .await;
    let results = answer["results"].as_array().unwrap();
    assert_eq!(numbers(&results[0]["tau"]).len(), 6);
    assert_eq!(numbers(&results[3]["tau"]).len(), 6);
    let field = |i: usize| {
        results[i]["error"]["errors"][0]["name"]
            .as_str()
            .unwrap_or("")
            .to_string()
    };
    assert_eq!(results[1]["error"]["code"], "dimension_mismatch");
    assert_eq!(field(1), "samples[1].q");
    assert_eq!(field(2), "samples[2].qd");
    assert!(results[2]["error"]["detail"]
        .as_str()
        .unwrap()
        .contains("POST /gravity takes q alone"));
    assert_eq!(results[2]["index"], 2);
    let answer = post(
        &app,
        "/id",
        json!({"samples": [{"q": [0, 0, 0, 0, 0, 0], "qd": [0, 0, 0, 0, 0, 0]}]}),
    )
    .await;
    assert!(
        answer["results"][0]["error"]["detail"]
            .as_str()
            .unwrap()
            .contains("missing"),
        "{answer}"
    );
    // A sample that cannot be read (a value of the wrong type, an unknown field, not an
    // object) is a programming error: the request fails, naming it.
    let ok = json!({"q": [0, 0, 0, 0, 0, 0]});
    for (bad, name) in [
        (json!({"q": [0, 0, 0, 0, 0, "x"]}), "samples[1].q[5]"),
        (json!({"q": [0, 0, 0, 0, 0, 0], "qd": ["x"]}), "samples[1].qd[0]"),
        (json!({"qq": 1}), "samples[1].qq"),
        (json!(7), "samples[1]"),
    ] {
        let problem = crate::helpers::expect_problem(
            app.post_json("/gravity", &json!({"samples": [ok, bad]})).await,
            422,
            "invalid_request",
        )
        .await;
        assert_eq!(problem["errors"][0]["name"], name, "{problem}");
    }
    app.stop().await;
}

#[tokio::test]
async fn bad_input_is_a_422_naming_the_field() {
    let (app, _dir) = spawn_app().await;
    let q = json!([0.5, 1.0, -0.8, 0.2, -0.4, 0.6]);
    let zeros = json!([0, 0, 0, 0, 0, 0]);
    let cases = [
        (
            "/id",
            json!({"q": q, "qd": [0, 0, 0, 0, 0], "qdd": zeros}),
            "dimension_mismatch",
            "qd",
        ),
        ("/id", json!({"q": q, "qdd": zeros}), "invalid_request", "qd"),
        ("/id", json!({"q": q, "qd": zeros}), "invalid_request", "qdd"),
        ("/gravity", json!({"qd": zeros}), "invalid_request", "q"),
        ("/mass-matrix", json!({"q": q, "tau": zeros}), "invalid_request", "tau"),
        ("/fd", json!({"q": q, "qd": zeros}), "invalid_request", "tau"),
        (
            "/nle",
            json!({"q": q, "qd": zeros, "qdd": zeros}),
            "invalid_request",
            "qdd",
        ),
        (
            "/gravity",
            json!({"q": q, "payload": {"mass": -2.0, "com": [0, 0, 0]}}),
            "invalid_request",
            "payload.mass",
        ),
        (
            "/gravity",
            json!({"q": q, "payload": {"mass": 1.0, "com": [0, 0, 0], "inertia": [[1, 0.5, 0], [0, 1, 0], [0, 0, 1]]}}),
            "invalid_request",
            "payload.inertia",
        ),
        (
            "/gravity",
            json!({"q": q, "payload": {"mass": 1.0, "com": [0, 0, 0], "inertia": [[1, 0, 0], [0, -1, 0], [0, 0, 1]]}}),
            "invalid_request",
            "payload.inertia",
        ),
        (
            "/gravity",
            json!({"q": q, "payload": {"mass": 1.0}}),
            "invalid_request",
            "payload",
        ),
        (
            "/gravity",
            json!({"q": q, "gravity": [0, -9.81]}),
            "invalid_request",
            "gravity",
        ),
        (
            "/gravity",
            json!({"q": q, "samples": [{"q": q}]}),
            "invalid_request",
            "q",
        ),
        (
            "/id",
            json!({"q": q, "qdot": zeros, "qdd": zeros}),
            "invalid_request",
            "qdot",
        ),
        (
            "/id",
            json!({"q": q, "qd": zeros, "qdd": zeros, "tip": "nope"}),
            "link_not_found",
            "",
        ),
    ];
    for (path, body, code, field) in cases {
        let problem = expect_problem(
            app.post_json(path, &body).await,
            if code == "link_not_found" { 404 } else { 422 },
            code,
        )
        .await;
        if !field.is_empty() {
            let name = problem["errors"][0]["name"].as_str().unwrap_or("");
            assert!(name.starts_with(field), "{path} {body}: {name} in {problem}");
        }
    }
    // The unknown field says what it is called here.
    let problem = refused(
        &app,
        "/id",
        json!({"q": q, "qdot": zeros, "qdd": zeros}),
        "invalid_request",
    )
    .await;
    assert!(problem["detail"].as_str().unwrap().contains("\"qd\""), "{problem}");
    // A number beyond f64 is refused as such.
    let response = app.post_text("/gravity", r#"{"q": [1e999, 0, 0, 0, 0, 0]}"#).await;
    expect_problem(response, 422, "non_finite").await;
    // Huge finite values overflow: a 422, never a 500 or a non-finite number.
    let problem = refused(
        &app,
        "/id",
        json!({"q": q, "qd": [1e200, 0, 0, 0, 0, 0], "qdd": zeros}),
        "invalid_request",
    )
    .await;
    assert!(problem["detail"].as_str().unwrap().contains("overflows"), "{problem}");
    assert_eq!(problem["errors"][0]["name"], "qd", "{problem}");
    // With modest values, an overflow is the robot's: masses near f64's largest.
    let heavy = r#"<robot name="heavy"><link name="a"/>
      <link name="b"><inertial><mass value="1.7e308"/><origin xyz="0 0 0.5"/>
        <inertia ixx="1" iyy="1" izz="1" ixy="0" ixz="0" iyz="0"/></inertial></link>
      <link name="c"><inertial><mass value="1.7e308"/><origin xyz="0 0 0.5"/>
        <inertia ixx="1" iyy="1" izz="1" ixy="0" ixz="0" iyz="0"/></inertial></link>
      <joint name="j1" type="revolute"><parent link="a"/><child link="b"/><axis xyz="0 1 0"/>
        <limit lower="-3" upper="3" effort="10" velocity="1"/></joint>
      <joint name="j2" type="revolute"><parent link="b"/><child link="c"/><origin xyz="0 0 1"/>
        <axis xyz="0 1 0"/><limit lower="-3" upper="3" effort="10" velocity="1"/></joint></robot>"#;
    let uploaded = app.post_urdf(heavy).await;
    assert_eq!(uploaded.status(), 201);
    let id = uploaded.json::<Value>().await.unwrap()["id"]
        .as_str()
        .unwrap()
        .to_string();
    for (path, body) in [
        (
            "/id",
            json!({"robot": id, "q": [0.3, 0.2], "qd": [1, 1], "qdd": [1, 1]}),
        ),
        ("/gravity", json!({"robot": id, "q": [0.3, 0.2]})),
        ("/mass-matrix", json!({"robot": id, "q": [0.3, 0.2]})),
    ] {
        let problem = refused(&app, path, body, "invalid_request").await;
        assert_eq!(problem["errors"][0]["name"], "robot", "{path}: {problem}");
        assert!(
            problem["detail"].as_str().unwrap().contains("<inertial>"),
            "{path}: {problem}"
        );
    }
    app.stop().await;
}

#[tokio::test]
async fn a_massless_chain_is_a_warning_and_its_forward_dynamics_a_422_naming_the_joint() {
    let (app, _dir) = spawn_app().await;
    let ghost = r#"<robot name="ghost"><link name="a"/><link name="b"/><link name="c"/>
      <joint name="j1" type="continuous"><parent link="a"/><child link="b"/><axis xyz="0 0 1"/></joint>
      <joint name="j2" type="continuous"><parent link="b"/><child link="c"/><origin xyz="1 0 0"/><axis xyz="0 1 0"/></joint>
    </robot>"#;
    let created: Value = app.post_urdf(ghost).await.json().await.unwrap();
    let id = created["id"].as_str().unwrap();
    let answer = post(&app, "/gravity", json!({"robot": id, "q": [0.1, 0.2]})).await;
    assert_eq!(numbers(&answer["tau"]), vec![0.0, 0.0]);
    assert!(
        answer["warnings"][0].as_str().unwrap().contains("<inertial>"),
        "{answer}"
    );
    let problem = refused(
        &app,
        "/fd",
        json!({"robot": id, "q": [0.1, 0.2], "qd": [0, 0], "tau": [1, 1]}),
        "singular_mass_matrix",
    )
    .await;
    assert!(problem["detail"].as_str().unwrap().contains("'j1'"), "{problem}");
    // With mass on the first link only, the second joint is the one named.
    let half = ghost.replace(
        r#"<link name="b"/>"#,
        r#"<link name="b"><inertial><origin xyz="0.5 0 0"/><mass value="1"/><inertia ixx="0.1" ixy="0" ixz="0" iyy="0.1" iyz="0" izz="0.1"/></inertial></link>"#,
    );
    let created: Value = app.post_urdf(half).await.json().await.unwrap();
    let id = created["id"].as_str().unwrap();
    let problem = refused(
        &app,
        "/fd",
        json!({"robot": id, "q": [0.1, 0.2], "qd": [0, 0], "tau": [1, 1]}),
        "singular_mass_matrix",
    )
    .await;
    assert!(problem["detail"].as_str().unwrap().contains("'j2' (q[1])"), "{problem}");
    app.stop().await;
}

#[tokio::test]
async fn limits_and_gravity_mistakes_are_warned() {
    let (app, _dir) = spawn_app().await;
    let q = [0.5, 1.0, -0.8, 0.2, -0.4, 0.6];
    // 100 kg at the tool: beyond the shoulder's effort limit.
    let heavy = post(
        &app,
        "/gravity",
        json!({"q": q, "payload": {"mass": 100.0, "com": [0, 0, 0.1]}}),
    )
    .await;
    let warnings = heavy["warnings"].to_string();
    assert!(warnings.contains("effort limit"), "{warnings}");
    // Velocities beyond the URDF's velocity limit.
    let fast = post(&app, "/nle", json!({"q": q, "qd": [100, 0, 0, 0, 0, 0]})).await;
    assert!(fast["warnings"].to_string().contains("velocity limit"), "{fast}");
    // Gravity pointing up, and gravity in mm/s².
    let up = post(&app, "/gravity", json!({"q": q, "gravity": [0, 0, 9.81]})).await;
    assert!(up["warnings"].to_string().contains("points up"), "{up}");
    let mm = post(&app, "/gravity", json!({"q": q, "gravity": [0, 0, -9810]})).await;
    assert!(mm["warnings"].to_string().contains("mm/s²"), "{mm}");
    // Gravity reverses the gravity torques exactly.
    let down = post(&app, "/gravity", json!({"q": q})).await;
    let (a, b) = (numbers(&up["tau"]), numbers(&down["tau"]));
    assert_close(&a, &b.iter().map(|v| -v).collect::<Vec<_>>(), 1e-12, "reversed gravity");
    app.stop().await;
}

/// A snake of `n` revolute joints, each link 0.1 m and 1 kg.
fn snake(n: usize) -> String {
    let mut urdf = String::from(r#"<robot name="snake"><link name="l0"/>"#);
    for i in 1..=n {
        urdf.push_str(&format!(
            r#"<link name="l{i}"><inertial><origin xyz="0.05 0 0"/><mass value="1"/><inertia ixx="0.001" ixy="0" ixz="0" iyy="0.001" iyz="0" izz="0.001"/></inertial></link>
            <joint name="j{i}" type="revolute"><parent link="l{}"/><child link="l{i}"/><origin xyz="0.1 0 0"/><axis xyz="0 {} 1"/><limit lower="-3" upper="3" effort="1000" velocity="10"/></joint>"#,
            i - 1,
            i % 2
        ));
    }
    urdf.push_str("</robot>");
    urdf
}

#[tokio::test]
async fn requests_beyond_the_work_limit_are_refused_before_any_work_with_the_batch_that_fits() {
    let (app, _dir) = spawn_app().await;
    let created: Value = app.post_urdf(snake(999)).await.json().await.unwrap();
    let id = created["id"].as_str().unwrap();
    let zeros = vec![0.0; 999];
    let sample = json!({"q": zeros, "qd": zeros, "tau": zeros});
    let samples: Vec<Value> = (0..10).map(|_| sample.clone()).collect();
    let started = std::time::Instant::now();
    let problem = refused(&app, "/fd", json!({"robot": id, "samples": samples}), "too_much_work").await;
    assert!(started.elapsed() < std::time::Duration::from_secs(5));
    let detail = problem["detail"].as_str().unwrap();
    assert!(detail.contains("batches of at most 5 samples"), "{detail}");
    assert_eq!(problem["errors"][0]["name"], "samples");
    // The same trajectory's gravity torques are cheap: answered.
    let light: Vec<Value> = (0..10).map(|_| json!({"q": zeros})).collect();
    let answer = post(&app, "/gravity", json!({"robot": id, "samples": light})).await;
    assert_eq!(answer["results"].as_array().unwrap().len(), 10);
    app.stop().await;
}

#[tokio::test]
async fn messages_name_the_field_at_fault_and_unit_mistakes_are_hinted() {
    let (app, _dir) = spawn_app().await;
    let q = json!([0.5, 1.0, -0.8, 0.2, -0.4, 0.6]);
    let zeros = json!([0, 0, 0, 0, 0, 0]);
    // Overflow blames the field that caused it.
    for (body, field) in [
        (json!({"q": q, "qd": [1e200, 0, 0, 0, 0, 0], "qdd": zeros}), "qd"),
        (
            json!({"q": q, "qd": zeros, "qdd": [1e308, 1e308, 1e308, 1e308, 1e308, 1e308]}),
            "qdd",
        ),
    ] {
        let problem = expect_problem(app.post_json("/id", &body).await, 422, "invalid_request").await;
        assert_eq!(problem["errors"][0]["name"], field, "{problem}");
    }
    // Bounds on what no robot meets.
    for (body, field) in [
        (json!({"q": q, "gravity": [0, 0, -1e300]}), "gravity"),
        (
            json!({"q": q, "payload": {"mass": 1e300, "com": [0, 0, 0]}}),
            "payload.mass",
        ),
        (
            json!({"q": q, "payload": {"mass": 1, "com": [1e160, 0, 0]}}),
            "payload.com",
        ),
        (
            json!({"q": q, "payload": {"mass": 1, "com": [0, 0, 0], "inertia": [0.1, 0.1, 0.1, 0, 0, 0]}}),
            "payload.inertia",
        ),
    ] {
        let problem = expect_problem(app.post_json("/gravity", &body).await, 422, "invalid_request").await;
        assert!(
            problem["errors"][0]["name"].as_str().unwrap().starts_with(field),
            "{problem}"
        );
        assert!(!problem.to_string().contains("inf"), "{problem}");
    }
    let flat = refused(
        &app,
        "/gravity",
        json!({"q": q, "payload": {"mass": 1, "com": [0, 0, 0], "inertia": [0.1, 0.1, 0.1, 0, 0, 0]}}),
        "invalid_request",
    )
    .await;
    assert!(flat["detail"].as_str().unwrap().contains("3 rows"), "{flat}");
    // URDF's six components are the same tensor as its rows.
    let rows = post(&app, "/id", json!({"q": q, "qd": zeros, "qdd": [1, 1, 1, 1, 1, 1],
        "payload": {"mass": 1.2, "com": [0.01, 0, 0.05], "inertia": [[0.02, 0.001, 0], [0.001, 0.03, 0.002], [0, 0.002, 0.025]]}})).await;
    let urdf = post(&app, "/id", json!({"q": q, "qd": zeros, "qdd": [1, 1, 1, 1, 1, 1],
        "payload": {"mass": 1.2, "com": [0.01, 0, 0.05], "inertia": {"ixx": 0.02, "ixy": 0.001, "iyy": 0.03, "iyz": 0.002, "izz": 0.025}}})).await;
    assert_eq!(rows["tau"], urdf["tau"]);
    // Warnings in batches name the sample, and /nle's its own field.
    let batch = post(
        &app,
        "/id",
        json!({"samples": [{"q": q, "qd": zeros, "qdd": [0, 500, 0, 0, 0, 0]}]}),
    )
    .await;
    let warnings = batch["warnings"].to_string();
    assert!(warnings.contains("samples[0]: the answer's tau[1]"), "{warnings}");
    let nle = post(&app, "/nle", json!({"q": q, "qd": [0, 50, 0, 0, 0, 0]})).await;
    assert!(nle["warnings"].to_string().contains("the answer's nle["), "{nle}");
    // Grams, millimetres, a base below moving joints, a chain without joints.
    let grams = post(
        &app,
        "/gravity",
        json!({"q": q, "payload": {"mass": 2000, "com": [0, 0, 50]}}),
    )
    .await;
    let warnings = grams["warnings"].to_string();
    assert!(warnings.contains("grams") && warnings.contains("in mm"), "{warnings}");
    let below = post(&app, "/gravity", json!({"base": "link_2", "q": [0.2, -0.4, 0.6, 0.1]})).await;
    assert!(below["warnings"].to_string().contains("held at zero"), "{below}");
    let none = post(&app, "/gravity", json!({"base": "link_6", "tip": "link_6", "q": []})).await;
    assert!(none["warnings"].to_string().contains("no moving joints"), "{none}");
    // Angle units in any case, null as the default.
    let upper = post(
        &app,
        "/gravity",
        json!({"q": [28.6, 57.3, -45.8, 11.5, -22.9, 34.4], "angle_unit": "DEG"}),
    )
    .await;
    assert_eq!(upper["angle_unit"], "deg");
    let null = post(&app, "/gravity", json!({"q": q, "angle_unit": null})).await;
    assert_eq!(null["angle_unit"], "rad");
    // A sample that is not an object says what one is.
    let problem = crate::helpers::expect_problem(
        app.post_json("/gravity", &json!({"samples": [[0, 0, 0, 0, 0, 0]]}))
            .await,
        422,
        "invalid_request",
    )
    .await;
    let detail = problem["detail"].as_str().unwrap();
    assert!(detail.contains("a sample is an object"), "{detail}");
    app.stop().await;
}

#[tokio::test]
async fn a_singular_configuration_is_told_apart_from_a_joint_without_mass() {
    let (app, _dir) = spawn_app().await;
    // Two coaxial joints with nothing between them.
    let coaxial = r#"<robot name="coaxial"><link name="a"/><link name="b"/>
      <link name="c"><inertial><origin xyz="0.5 0 0"/><mass value="1"/><inertia ixx="0.1" ixy="0" ixz="0" iyy="0.1" iyz="0" izz="0.1"/></inertial></link>
      <joint name="j1" type="continuous"><parent link="a"/><child link="b"/><axis xyz="0 0 1"/></joint>
      <joint name="j2" type="continuous"><parent link="b"/><child link="c"/><axis xyz="0 0 1"/></joint>
    </robot>"#;
    let created: Value = app.post_urdf(coaxial).await.json().await.unwrap();
    let problem = refused(
        &app,
        "/fd",
        json!({"robot": created["id"], "q": [0.1, 0.2], "qd": [0, 0], "tau": [1, 1]}),
        "singular_mass_matrix",
    )
    .await;
    let detail = problem["detail"].as_str().unwrap();
    assert!(
        detail.contains("'j2'") && detail.contains("at this configuration"),
        "{detail}"
    );
    assert!(!detail.contains("moves no mass"), "{detail}");
    // A joint whose mass is real but 30 orders of magnitude below what the joint before it
    // moves: its entry of M is nothing beside the largest, and the answer says so.
    let lopsided = r#"<robot name="lopsided"><link name="a"/>
      <link name="b"><inertial><origin xyz="0.5 0 0"/><mass value="1e30"/><inertia ixx="1e30" ixy="0" ixz="0" iyy="1e30" iyz="0" izz="1e30"/></inertial></link>
      <link name="c"><inertial><origin xyz="0.5 0 0"/><mass value="1"/><inertia ixx="0.1" ixy="0" ixz="0" iyy="0.1" iyz="0" izz="0.1"/></inertial></link>
      <joint name="j1" type="continuous"><parent link="a"/><child link="b"/><axis xyz="0 0 1"/></joint>
      <joint name="j2" type="revolute"><parent link="b"/><child link="c"/><origin xyz="1 0 0"/><axis xyz="0 1 0"/><limit lower="-1" upper="1" effort="1" velocity="1"/></joint>
    </robot>"#;
    let created: Value = app.post_urdf(lopsided).await.json().await.unwrap();
    let problem = refused(
        &app,
        "/fd",
        json!({"robot": created["id"], "q": [0.3, -0.2], "qd": [0.1, 0.2], "tau": [1, 1]}),
        "singular_mass_matrix",
    )
    .await;
    let detail = problem["detail"].as_str().unwrap();
    assert!(
        detail.contains("'j2'") && detail.contains("13 orders of magnitude"),
        "{detail}"
    );
    app.stop().await;
}

#[tokio::test]
async fn a_declared_body_over_the_limit_is_refused_before_it_is_sent() {
    use std::io::{Read, Write};
    let (app, _dir) = spawn_app().await;
    let address = app
        .url("")
        .trim_start_matches("http://")
        .trim_end_matches('/')
        .to_string();
    let (answer, read) = tokio::task::spawn_blocking(move || {
        let mut stream = std::net::TcpStream::connect(address).unwrap();
        stream.set_read_timeout(Some(std::time::Duration::from_secs(5))).unwrap();
        stream
            .write_all(b"POST /gravity HTTP/1.1\r\nHost: x\r\nContent-Type: application/json\r\nContent-Length: 999999999\r\n\r\n{\"q\": [")
            .unwrap();
        let mut answer = vec![0u8; 4096];
        // Answered at once, not after the request timeout (the read would time out).
        let read = stream.read(&mut answer).expect("an answer within 5 s");
        (answer, read)
    })
    .await
    .unwrap();
    let head = String::from_utf8_lossy(&answer[..read]);
    assert!(head.starts_with("HTTP/1.1 413"), "{head}");
    app.stop().await;
}
