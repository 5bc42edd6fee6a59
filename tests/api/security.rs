//! Headers that keep a shared server's stored data from running in a browser.

use serde_json::json;

use crate::helpers::spawn_app;

#[tokio::test]
async fn stored_urdfs_are_plain_text_and_every_answer_is_nosniff() {
    let (app, _dir) = spawn_app().await;
    // A URDF may carry foreign elements; this one would run script if rendered as XML.
    let hostile = r#"<robot name="r" xmlns:h="http://www.w3.org/1999/xhtml"><link name="a"/><h:script>window.pwned = 1</h:script></robot>"#;
    let response = app.post_urdf(hostile).await;
    assert_eq!(response.status(), 201);
    let id = response.json::<serde_json::Value>().await.unwrap()["id"]
        .as_str()
        .unwrap()
        .to_string();
    let urdf = app.get(&format!("/robots/{id}/urdf")).await;
    assert_eq!(urdf.status(), 200);
    let headers = urdf.headers();
    assert_eq!(headers["content-type"], "text/plain; charset=utf-8");
    assert_eq!(headers["x-content-type-options"], "nosniff");
    assert!(headers["content-security-policy"]
        .to_str()
        .unwrap()
        .starts_with("sandbox"));
    assert_eq!(urdf.text().await.unwrap(), hostile);

    // API answers, problems included: nosniff and a sandboxing CSP.
    for response in [
        app.get("/robots").await,
        app.get("/robots/cobot").await,
        app.get("/healthz").await,
        app.get("/openapi.json").await,
        app.get("/robots/nope").await,
        app.post_json("/fk", &json!({"q": [0, 0, 0, 0, 0, 0]})).await,
        app.post_json("/ik", &json!({})).await,
    ] {
        let url = response.url().to_string();
        let headers = response.headers();
        assert_eq!(headers["x-content-type-options"], "nosniff", "{url}");
        let csp = headers["content-security-policy"].to_str().unwrap();
        assert!(csp.starts_with("sandbox"), "{url}: {csp}");
    }
    // The dashboard has a strict policy of its own (no inline script), Swagger UI one that
    // lets its own scripts run.
    for path in ["/", "/js/main.js"] {
        let response = app.get(path).await;
        let csp = response.headers()["content-security-policy"]
            .to_str()
            .unwrap()
            .to_string();
        assert!(
            csp.contains("default-src 'self'") && !csp.contains("script-src 'unsafe-inline'"),
            "{path}: {csp}"
        );
        assert_eq!(response.headers()["x-content-type-options"], "nosniff");
    }
    let docs = app.get("/docs/").await;
    assert_eq!(docs.status(), 200);
    let csp = docs.headers()["content-security-policy"].to_str().unwrap();
    assert!(!csp.contains("sandbox") && csp.contains("default-src 'self'"), "{csp}");
    app.stop().await;
}
