use serde_json::json;

use crate::helpers::{expect_problem, fixture, spawn_app, spawn_app_with};

#[tokio::test]
async fn each_error_class_is_a_problem_document() {
    let (app, _dir) = spawn_app().await;
    let fk = |body: &'static str| {
        app.client
            .post(app.url("/fk"))
            .header("content-type", "application/json")
            .body(body)
            .send()
    };

    // 400: malformed JSON and XML.
    expect_problem(fk("{\"q\": [1, 2").await.unwrap(), 400, "malformed_json").await;
    expect_problem(
        app.post_urdf("<robot name='r'><link name='a'></robot>").await,
        400,
        "malformed_xml",
    )
    .await;
    expect_problem(app.post_urdf(vec![0xffu8, 0xfe, 0x00]).await, 400, "malformed_xml").await;

    // 404: unknown robot, link, route.
    expect_problem(
        app.post_json("/fk", &json!({"robot": "nope", "q": []})).await,
        404,
        "robot_not_found",
    )
    .await;
    expect_problem(app.get("/robots/nope").await, 404, "robot_not_found").await;
    expect_problem(app.get("/robots/nope/urdf").await, 404, "robot_not_found").await;
    let body = expect_problem(
        app.post_json("/fk", &json!({"tip": "link_9", "q": [0, 0, 0, 0, 0, 0]}))
            .await,
        404,
        "link_not_found",
    )
    .await;
    assert!(body["detail"].as_str().unwrap().contains("link_9"));
    expect_problem(app.get("/nowhere").await, 404, "not_found").await;

    // 405.
    expect_problem(
        app.client.delete(app.url("/fk")).send().await.unwrap(),
        405,
        "method_not_allowed",
    )
    .await;

    // 415: wrong content types.
    let form = app
        .client
        .post(app.url("/robots"))
        .header("content-type", "application/x-www-form-urlencoded")
        .body("x=1")
        .send();
    expect_problem(form.await.unwrap(), 415, "unsupported_media_type").await;
    let text = app
        .client
        .post(app.url("/fk"))
        .header("content-type", "text/plain")
        .body("{}")
        .send();
    expect_problem(text.await.unwrap(), 415, "unsupported_media_type").await;

    // 422: invalid URDF names the element.
    let bad = r#"<robot name="r"><link name="a"/><joint name="j" type="revolute"><parent link="a"/><child link="b"/></joint></robot>"#;
    let body = expect_problem(app.post_urdf(bad).await, 422, "invalid_urdf").await;
    assert_eq!(body["errors"][0]["name"], "joint 'j'");
    let body = expect_problem(
        app.post_urdf(r#"<robot name="r"><link name="a"><visual><origin xyz="1 foo 2 3"/><geometry><sphere radius="1"/></geometry></visual></link></robot>"#).await,
        422,
        "invalid_urdf",
    )
    .await;
    assert_eq!(body["errors"][0]["name"], "link 'a' <origin>");
    expect_problem(
        app.post_urdf("<!DOCTYPE r [<!ENTITY x 'y'>]><robot name='r'/>").await,
        422,
        "urdf_forbidden",
    )
    .await;
    expect_problem(
        app.post_json(
            "/robots",
            &json!({"urdf": "<robot name='r'><xacro:include filename='a'/></robot>"}),
        )
        .await,
        422,
        "urdf_forbidden",
    )
    .await;
    expect_problem(
        app.post_json("/robots", &json!({"text": "x"})).await,
        422,
        "invalid_request",
    )
    .await;

    // 422: bad requests.
    let body = expect_problem(
        app.post_json("/fk", &json!({"q": [1, 2, 3]})).await,
        422,
        "dimension_mismatch",
    )
    .await;
    assert_eq!(body["detail"], "expected 6 joint values, got 3");
    // In a batch the bad item answers its own problem; the others are answered.
    let response = app.post_json("/fk", &json!({"qs": [[0, 0, 0, 0, 0, 0], [1]]})).await;
    assert_eq!(response.status(), 200);
    let body: serde_json::Value = response.json().await.unwrap();
    assert!(body["poses"][0]["pose"].is_array());
    assert_eq!(body["poses"][1]["index"], 1);
    assert_eq!(body["poses"][1]["error"]["code"], "dimension_mismatch");
    assert_eq!(body["poses"][1]["error"]["status"], 422);
    assert_eq!(body["poses"][1]["error"]["detail"], "expected 6 joint values, got 1");
    expect_problem(app.post_json("/fk", &json!({})).await, 422, "invalid_request").await;
    expect_problem(
        app.post_json("/fk", &json!({"q": [0, 0, 0, 0, 0, 0], "qs": []})).await,
        422,
        "invalid_request",
    )
    .await;
    expect_problem(
        app.post_json("/fk", &json!({"q": "zero"})).await,
        422,
        "invalid_request",
    )
    .await;
    expect_problem(
        app.post_json("/fk", &json!({"q": [0, 0, 0, 0, 0, 0], "tipp": "x"}))
            .await,
        422,
        "invalid_request",
    )
    .await;
    expect_problem(fk(r#"{"q": [1e400, 0, 0, 0, 0, 0]}"#).await.unwrap(), 422, "non_finite").await;
    expect_problem(fk(r#"{"q": [NaN, 0, 0, 0, 0, 0]}"#).await.unwrap(), 422, "non_finite").await;
    expect_problem(
        fk(r#"{"q": [-Infinity, 0, 0, 0, 0, 0]}"#).await.unwrap(),
        422,
        "non_finite",
    )
    .await;
    // In a batch entry (read from its own text): named by its path, the position the entry's.
    let ik = app.post_text("/ik", "{\"targets\": [\n{\"position\": [0.5, 0.2, 0.6]},\n {\"position\": [0.5, 0.2, 0.6], \"rpy\": [0, 0, 1e400]}]}").await;
    let body = expect_problem(ik, 422, "non_finite").await;
    assert_eq!(body["errors"][0]["name"], "targets[1].rpy[2]", "{body}");
    assert!(
        body["detail"]
            .as_str()
            .unwrap()
            .ends_with("(line 1 column 49 of targets[1])"),
        "{body}"
    );
    let body = expect_problem(
        app.post_json("/fk", &json!({"base": "link_6", "tip": "base_link", "q": []}))
            .await,
        422,
        "invalid_chain",
    )
    .await;
    assert!(body["detail"].as_str().unwrap().contains("not above"));
    let floating = r#"<robot name="f"><link name="w"/><link name="b"/><link name="c"/>
        <joint name="free" type="floating"><parent link="w"/><child link="b"/></joint>
        <joint name="j" type="continuous"><parent link="b"/><child link="c"/></joint></robot>"#;
    let id = app.post_urdf(floating).await.json::<serde_json::Value>().await.unwrap()["id"]
        .as_str()
        .unwrap()
        .to_string();
    expect_problem(
        app.post_json("/fk", &json!({"robot": id, "q": [0]})).await,
        422,
        "unsupported_joint",
    )
    .await;
    let ok = app
        .post_json("/fk", &json!({"robot": id, "base": "b", "q": [0.5]}))
        .await;
    assert_eq!(ok.status(), 200, "a floating joint elsewhere in the tree is fine");

    // Finite joint values whose pose overflows f64 are the client's mistake, not a 500.
    let slides = r#"<robot name="s"><link name="a"/><link name="b"/><link name="c"/>
        <joint name="j1" type="prismatic"><parent link="a"/><child link="b"/><limit lower="0" upper="1" effort="1" velocity="1"/></joint>
        <joint name="j2" type="prismatic"><parent link="b"/><child link="c"/><limit lower="0" upper="1" effort="1" velocity="1"/></joint></robot>"#;
    let slides: serde_json::Value = app.post_urdf(slides).await.json().await.unwrap();
    let body = expect_problem(
        app.post_json("/fk", &json!({"robot": slides["id"], "q": [1e308, 1e308]}))
            .await,
        422,
        "invalid_request",
    )
    .await;
    assert!(body["detail"].as_str().unwrap().contains("overflows"), "{body}");
    app.stop().await;
}

#[tokio::test]
async fn bodies_over_the_limits_get_413() {
    let dir = tempfile::tempdir().unwrap();
    let mut config = urdfkin::app::Config::with_data_dir(dir.path());
    config.max_urdf_bytes = 4096;
    config.max_json_bytes = 64 * 1024;
    let app = spawn_app_with(config).await;
    let big_urdf = format!("<robot name='r'><link name='a'/><!-- {} --></robot>", "x".repeat(5000));
    let body = expect_problem(app.post_urdf(big_urdf.clone()).await, 413, "body_too_large").await;
    assert!(body["detail"].as_str().unwrap().contains("4096"));
    expect_problem(
        app.post_json("/robots", &json!({"urdf": big_urdf})).await,
        413,
        "body_too_large",
    )
    .await;
    let huge = json!({"qs": vec![vec![0.0; 6]; 5000]});
    expect_problem(app.post_json("/fk", &huge).await, 413, "body_too_large").await;
    expect_problem(app.post_urdf(fixture("ur5_robot.urdf")).await, 413, "body_too_large").await;

    // Sent chunked, a piece at a time (no length declared, so read to its end): a body
    // under the limit is answered as when sent whole, one over it gets the same 413.
    let fk = json!({"q": [0.5, 1.0, -0.8, 0.2, -0.4, 0.6]}).to_string();
    let whole: serde_json::Value = app
        .post_json("/fk", &serde_json::from_str::<serde_json::Value>(&fk).unwrap())
        .await
        .json()
        .await
        .unwrap();
    let (status, answer) = app.post_chunked("/fk", "application/json", fk.as_bytes(), 7).await;
    assert_eq!(status, 200, "{answer}");
    assert_eq!(serde_json::from_str::<serde_json::Value>(&answer).unwrap(), whole);
    let huge = huge.to_string();
    let (status, answer) = app.post_chunked("/fk", "application/json", huge.as_bytes(), 40).await;
    assert_eq!(status, 413, "{answer}");
    assert!(
        answer.contains("body_too_large") && answer.contains("65536"),
        "{answer}"
    );
    // A URDF sent as XML is held to the URDF limit as it arrives, not to the JSON one.
    let (status, answer) = app
        .post_chunked("/robots", "application/xml", big_urdf.as_bytes(), 5)
        .await;
    assert_eq!(status, 413, "{answer}");
    assert!(answer.contains("4096"), "{answer}");
    app.stop().await;
}

/// Text in another encoding (a Latin-1 "café" from a Windows tool) is the body's fault, said
/// so, not a field "of the wrong type".
#[tokio::test]
async fn a_body_that_is_not_utf8_is_told_so() {
    let (app, _dir) = spawn_app().await;
    for (path, body) in [
        (
            "/fk",
            b"{\"q\": [0.5, 1, -0.8, 0.2, -0.4, 0.6], \"robot\": \"caf\xe9\"}".to_vec(),
        ),
        (
            "/ik",
            b"{\"target\": {\"position\": [0.4, 0.1, 0.5], \"rpy\": [0, 0, 0]}, \"tip\": \"\xff\"}".to_vec(),
        ),
    ] {
        let response = app.post_text(path, body).await;
        let problem = expect_problem(response, 400, "malformed_json").await;
        let detail = problem["detail"].as_str().unwrap();
        assert!(
            detail.contains("not UTF-8") && detail.contains("line 1 column"),
            "{detail}"
        );
    }
    app.stop().await;
}
