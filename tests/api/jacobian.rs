//! `POST /jacobian` as a user calls it.

use serde_json::{json, Value};

use crate::helpers::{expect_problem, spawn_app};

#[tokio::test]
async fn the_jacobian_predicts_small_motions_and_flags_singularities() {
    let (app, _dir) = spawn_app().await;
    let q = [0.5, 1.0, -0.8, 0.2, -0.4, 0.6];
    let answer: Value = app.post_json("/jacobian", &json!({"q": q})).await.json().await.unwrap();
    assert_eq!(answer["frame"], "base");
    let j = answer["jacobian"].as_array().unwrap();
    assert_eq!(j.len(), 6);
    assert!(j.iter().all(|row| row.as_array().unwrap().len() == 6));
    // A small step dq moves the tip by about J·dq (checked through POST /fk).
    let dq = [1e-6, -2e-6, 1.5e-6, 0.5e-6, -1e-6, 2e-6];
    let moved: Vec<f64> = q.iter().zip(dq).map(|(a, b)| a + b).collect();
    let fk = |q: Vec<f64>| {
        let app = &app;
        async move {
            app.post_json("/fk", &json!({"q": q}))
                .await
                .json::<Value>()
                .await
                .unwrap()
        }
    };
    let (before, after) = (fk(q.to_vec()).await, fk(moved).await);
    for r in 0..3 {
        let predicted: f64 = (0..6).map(|c| j[r][c].as_f64().unwrap() * dq[c]).sum();
        let actual = after["position"][r].as_f64().unwrap() - before["position"][r].as_f64().unwrap();
        assert!((predicted - actual).abs() < 1e-10, "row {r}: {predicted} vs {actual}");
    }
    let sv: Vec<f64> = answer["singular_values"]
        .as_array()
        .unwrap()
        .iter()
        .map(|v| v.as_f64().unwrap())
        .collect();
    assert_eq!(sv.len(), 6);
    assert!(sv.windows(2).all(|w| w[0] >= w[1]) && sv[5] > 0.0);
    assert!(answer["condition_number"].as_f64().unwrap() >= 1.0);
    assert!(answer["manipulability"].as_f64().unwrap() > 0.0);
    // At the wrist singularity (q5 = 0) the manipulability vanishes.
    let singular: Value = app
        .post_json(
            "/jacobian",
            &json!({"q": [0.5, 1.0, -0.8, 0.2, 0.0, 0.6], "frame": "tip"}),
        )
        .await
        .json()
        .await
        .unwrap();
    assert_eq!(singular["frame"], "tip");
    assert!(singular["manipulability"].as_f64().unwrap().abs() < 1e-12, "{singular}");
    // Mistakes are named like everywhere else.
    let problem = expect_problem(
        app.post_json("/jacobian", &json!({"q": [0, 0]})).await,
        422,
        "dimension_mismatch",
    )
    .await;
    assert_eq!(problem["errors"][0]["name"], "q");
    expect_problem(
        app.post_json("/jacobian", &json!({"q": q, "frame": "world"})).await,
        422,
        "invalid_request",
    )
    .await;
    app.stop().await;
}
