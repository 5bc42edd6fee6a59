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
