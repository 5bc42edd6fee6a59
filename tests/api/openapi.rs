use serde_json::Value;

use crate::helpers::spawn_app;

const REGENERATE: &str = "cargo run --quiet -- openapi > openapi/openapi.json";

#[tokio::test]
async fn committed_openapi_matches_the_generated_one() {
    let generated: Value = serde_json::to_value(urdfkin::api::openapi::document()).unwrap();
    let committed = std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/openapi/openapi.json"))
        .unwrap_or_else(|_| panic!("openapi/openapi.json is missing; regenerate it with `{REGENERATE}`"));
    let committed: Value = serde_json::from_str(&committed).unwrap();
    assert!(
        generated == committed,
        "openapi/openapi.json is stale; regenerate it with `{REGENERATE}`"
    );

    let (app, _dir) = spawn_app().await;
    let served: Value = app.get("/openapi.json").await.json().await.unwrap();
    assert_eq!(served, generated);
    for path in [
        "/robots",
        "/robots/{id}",
        "/robots/{id}/urdf",
        "/fk",
        "/ik",
        "/id",
        "/gravity",
        "/mass-matrix",
        "/nle",
        "/fd",
        "/healthz",
    ] {
        assert!(served["paths"][path].is_object(), "{path} is not documented");
    }
    assert_eq!(served["paths"]["/fk"]["post"]["operationId"], "compute_fk");
    assert_eq!(served["paths"]["/robots"]["post"]["operationId"], "create_robot");
    app.stop().await;
}

#[tokio::test]
async fn swagger_ui_is_served_without_external_assets() {
    let (app, _dir) = spawn_app().await;
    let page = app.get("/docs/").await;
    assert_eq!(page.status(), 200);
    let html = page.text().await.unwrap();
    assert!(html.contains("swagger-ui"));
    for asset in [
        "/docs/swagger-ui.css",
        "/docs/swagger-ui-bundle.js",
        "/docs/swagger-initializer.js",
    ] {
        let response = app.get(asset).await;
        assert_eq!(response.status(), 200, "{asset}");
    }
    let init = app.get("/docs/swagger-initializer.js").await.text().await.unwrap();
    assert!(init.contains("/openapi.json"));
    for text in [&html, &init] {
        assert!(
            !text.contains("unpkg.com") && !text.contains("cdn."),
            "an external asset is referenced"
        );
    }
    // A file Swagger UI does not have is a problem document, as every other 404.
    let problem = crate::helpers::expect_problem(app.get("/docs/nonexistent.js").await, 404, "not_found").await;
    assert!(
        problem["detail"].as_str().unwrap().contains("Swagger UI is at /docs/"),
        "{problem}"
    );
    app.stop().await;
}

/// The worked examples of `POST /ik` in the spec (one per family) run as written, once the
/// fixtures they name are uploaded, and answer with the family they announce.
#[tokio::test]
async fn the_ik_examples_in_the_spec_work() {
    let dir = tempfile::tempdir().unwrap();
    let mut config = urdfkin::app::Config::with_data_dir(dir.path());
    config.ik_time_budget_ms = 60_000;
    let app = crate::helpers::spawn_app_with(config).await;
    for file in ["irb120.urdf", "panda.urdf"] {
        assert!(app.post_urdf(crate::helpers::fixture(file)).await.status().is_success());
    }
    let spec: Value = app.get("/openapi.json").await.json().await.unwrap();
    let examples = spec["paths"]["/ik"]["post"]["requestBody"]["content"]["application/json"]["examples"]
        .as_object()
        .expect("examples of POST /ik");
    assert!(examples.len() >= 4);
    for (name, example) in examples {
        let answer: Value = app.post_json("/ik", &example["value"]).await.json().await.unwrap();
        let solutions = answer["solutions"]
            .as_array()
            .unwrap_or_else(|| panic!("{name}: {answer}"));
        assert!(!solutions.is_empty(), "{name}: {answer}");
        let summary = example["summary"].as_str().unwrap();
        let named = match answer["family"].as_str() {
            Some(family) => summary.contains(family),
            None => summary.contains("numeric"),
        };
        assert!(
            named,
            "{name}: the summary does not name {}: {summary}",
            answer["family"]
        );
        // A solution outside the limits names the joints outside.
        for d in answer["details"].as_array().unwrap() {
            let outside = d.get("outside_limits").and_then(Value::as_array).map_or(0, Vec::len);
            assert_eq!(d["within_limits"] == false, outside > 0, "{name}: {d}");
        }
        if name == "spherical_wrist_irb120" {
            assert_eq!(
                answer["details"][2]["outside_limits"],
                serde_json::json!(["joint_3"]),
                "{answer}"
            );
        }
    }
    app.stop().await;
}

/// The examples of the dynamics endpoints in the spec run as written.
#[tokio::test]
async fn the_dynamics_examples_in_the_spec_work() {
    let (app, _dir) = spawn_app().await;
    let spec: Value = app.get("/openapi.json").await.json().await.unwrap();
    let mut ran = 0;
    for (path, field) in [
        ("/id", "tau"),
        ("/gravity", "tau"),
        ("/mass-matrix", "mass_matrix"),
        ("/nle", "nle"),
        ("/fd", "qdd"),
    ] {
        let content = &spec["paths"][path]["post"]["requestBody"]["content"]["application/json"];
        let mut bodies: Vec<Value> = content["examples"]
            .as_object()
            .map(|e| e.values().map(|x| x["value"].clone()).collect())
            .unwrap_or_default();
        if !content["example"].is_null() {
            bodies.push(content["example"].clone());
        }
        assert!(!bodies.is_empty(), "{path} has no example");
        for body in bodies {
            let response = app.post_json(path, &body).await;
            assert_eq!(response.status(), 200, "{path} {body}");
            let answer: Value = response.json().await.unwrap();
            let has = answer[field].is_array() || answer["results"].as_array().is_some_and(|r| r[0][field].is_array());
            assert!(has, "{path}: no {field} in {answer}");
            ran += 1;
        }
    }
    assert!(ran >= 6);
    app.stop().await;
}

/// "Exactly one of" a single input and a batch is `oneOf` in the document, each branch
/// requiring its field and allowing the other only as `null`; and the server refuses both,
/// and neither, as the document says.
#[tokio::test]
async fn exactly_one_of_is_stated_and_enforced() {
    let (app, _dir) = spawn_app().await;
    let spec: Value = app.get("/openapi.json").await.json().await.unwrap();
    let schemas = &spec["components"]["schemas"];
    let q = serde_json::json!([0.5, 1.0, -0.8, 0.2, -0.4, 0.6]);
    let zeros = serde_json::json!([0, 0, 0, 0, 0, 0]);
    let pose = serde_json::json!([[1, 0, 0, 0.5], [0, 1, 0, 0], [0, 0, 1, 0.5], [0, 0, 0, 1]]);
    let cases = [
        (
            "/fk",
            "FkRequest",
            "q",
            "qs",
            serde_json::json!({"q": q, "qs": [q]}),
            serde_json::json!({}),
        ),
        (
            "/ik",
            "IkRequest",
            "target",
            "targets",
            serde_json::json!({"target": pose, "targets": [pose]}),
            serde_json::json!({}),
        ),
        (
            "/gravity",
            "GravityRequest",
            "q",
            "samples",
            serde_json::json!({"q": q, "samples": [{"q": q}]}),
            serde_json::json!({}),
        ),
        (
            "/fd",
            "ForwardDynamicsRequest",
            "tau",
            "samples",
            serde_json::json!({"tau": zeros, "samples": [{"q": q}]}),
            serde_json::json!({"qd": zeros, "tau": zeros}),
        ),
        (
            "/grade",
            "GradeRequest",
            "submitted",
            "submissions",
            serde_json::json!({"kind": "fk", "q": q, "submitted": pose, "submissions": []}),
            serde_json::json!({"kind": "fk", "q": q}),
        ),
    ];
    for (path, name, single, batch, both, neither) in cases {
        let ref_ = &spec["paths"][path]["post"]["requestBody"]["content"]["application/json"]["schema"]["$ref"];
        assert_eq!(ref_, &format!("#/components/schemas/{name}"), "{path}");
        let branches = schemas[name]["oneOf"]
            .as_array()
            .unwrap_or_else(|| panic!("{name} is not oneOf"));
        assert_eq!(branches.len(), 2, "{name}");
        let required = |b: &Value, field: &str| b["required"].as_array().unwrap().contains(&Value::from(field));
        assert!(
            required(&branches[0], single) && !required(&branches[0], batch),
            "{name}"
        );
        assert!(
            required(&branches[1], batch) && !required(&branches[1], single),
            "{name}"
        );
        assert_eq!(branches[0]["properties"][batch]["type"], "null", "{name}");
        assert_eq!(branches[1]["properties"][single]["type"], "null", "{name}");
        for body in [both, neither] {
            let response = app.post_json(path, &body).await;
            assert_eq!(response.status(), 422, "{path} {body}");
        }
    }
    // Each dynamics endpoint documents only the state fields it reads.
    let gravity = &schemas["GravityRequest"]["oneOf"][0]["properties"];
    assert!(gravity["qd"].is_null() && gravity["tau"].is_null(), "{gravity}");
    let id = &schemas["InverseDynamicsRequest"]["oneOf"][0];
    assert_eq!(id["required"], serde_json::json!(["q", "qd", "qdd"]));
    app.stop().await;
}

/// Every status the server may answer is documented: 408 and 429 (with `Retry-After`) on
/// every operation that reads a body, 413 wherever a body can be too large, 503 where work
/// runs on the pools.
#[tokio::test]
async fn the_statuses_the_server_answers_are_documented() {
    let spec: Value = serde_json::to_value(urdfkin::api::openapi::document()).unwrap();
    let mut with_body = 0;
    for (path, item) in spec["paths"].as_object().unwrap() {
        for (method, operation) in item.as_object().unwrap() {
            let responses = &operation["responses"];
            if operation["requestBody"].is_null() {
                continue;
            }
            with_body += 1;
            for status in ["400", "408", "413", "415", "422", "429"] {
                assert!(
                    responses[status].is_object(),
                    "{method} {path} does not document {status}"
                );
            }
            assert!(
                responses["429"]["headers"]["Retry-After"].is_object(),
                "{method} {path}: 429 without Retry-After"
            );
        }
    }
    assert_eq!(with_body, 11);
    for path in [
        "/robots",
        "/fk",
        "/ik",
        "/id",
        "/gravity",
        "/mass-matrix",
        "/nle",
        "/fd",
        "/grade",
    ] {
        let unavailable = &spec["paths"][path]["post"]["responses"]["503"];
        assert!(
            unavailable["headers"]["Retry-After"].is_object(),
            "{path}: {unavailable}"
        );
    }
    // Answers that are numbers or rows of numbers say so.
    let schemas = &spec["components"]["schemas"];
    let submitted = serde_json::json!({"$ref": "#/components/schemas/Submitted"});
    assert_eq!(
        schemas["Exercise"]["properties"]["answer"]["oneOf"][1]["$ref"],
        submitted["$ref"]
    );
    assert_eq!(
        schemas["Verdict"]["properties"]["expected"]["oneOf"][1]["$ref"],
        submitted["$ref"]
    );
    assert_eq!(schemas["GradeResponse"]["oneOf"].as_array().map(Vec::len), Some(3));
}
