use serde_json::{json, Value};
use sha2::{Digest, Sha256};

use crate::helpers::{fixture, spawn_app, spawn_app_in};

fn expected_id(bytes: &[u8]) -> String {
    hex::encode(&Sha256::digest(bytes)[..8])
}

#[tokio::test]
#[expect(
    clippy::approx_constant,
    reason = "the file's own rounded 2π is what the summary must echo"
)]
async fn upload_is_idempotent_and_content_addressed() {
    let (app, _dir) = spawn_app().await;
    let text = fixture("ur5_robot.urdf");
    let id = expected_id(text.as_bytes());

    let response = app.post_urdf(text.clone()).await;
    assert_eq!(response.status(), 201);
    assert_eq!(response.headers()["location"], format!("/robots/{id}"));
    let summary: Value = response.json().await.unwrap();
    assert_eq!(summary["id"], id);
    assert_eq!(summary["name"], "ur5");
    assert_eq!(summary["root"], "world");
    assert_eq!(summary["default_chain"]["base"], "world");
    // The default tip is the REP 199 tool frame rigidly attached to the arm's end.
    assert_eq!(summary["default_chain"]["tip"], "tool0");
    assert_eq!(summary["default_chain"]["dof"], 6);
    assert_eq!(
        summary["default_chain"]["joints"],
        json!([
            "shoulder_pan_joint",
            "shoulder_lift_joint",
            "elbow_joint",
            "wrist_1_joint",
            "wrist_2_joint",
            "wrist_3_joint"
        ])
    );
    // Candidate tips: the default first, then the leaves, each with its IK method.
    let tips: Vec<(&str, u64, bool, Option<&str>)> = summary["candidate_tips"]
        .as_array()
        .unwrap()
        .iter()
        .map(|t| {
            (
                t["link"].as_str().unwrap(),
                t["dof"].as_u64().unwrap(),
                t["default"].as_bool().unwrap(),
                t["ik"].as_str(),
            )
        })
        .collect();
    assert_eq!(
        tips,
        [
            ("tool0", 6, true, Some("analytic")),
            ("ee_link", 6, false, Some("analytic")),
            ("base", 0, false, None)
        ]
    );
    let shoulder_lift = summary["joints"]
        .as_array()
        .unwrap()
        .iter()
        .find(|j| j["name"] == "shoulder_lift_joint")
        .unwrap();
    assert_eq!(shoulder_lift["type"], "revolute");
    assert_eq!(shoulder_lift["parent"], "shoulder_link");
    assert_eq!(shoulder_lift["child"], "upper_arm_link");
    assert_eq!(shoulder_lift["axis"], json!([0.0, 1.0, 0.0]));
    assert_eq!(shoulder_lift["origin"]["xyz"], json!([0.0, 0.13585, 0.0]));
    assert_eq!(shoulder_lift["limits"]["lower"], json!(-6.28318530718));
    assert_eq!(shoulder_lift["limits"]["effort"], json!(150.0));

    // Same bytes again, as XML and as JSON: 200 and the same robot.
    let again = app.post_urdf(text.clone()).await;
    assert_eq!(again.status(), 200);
    assert!(again.headers().get("location").is_none());
    let as_json = app.post_json("/robots", &json!({ "urdf": text })).await;
    assert_eq!(as_json.status(), 200);
    assert_eq!(as_json.json::<Value>().await.unwrap()["id"], id);

    let with_text_xml = app
        .client
        .post(app.url("/robots"))
        .header("content-type", "text/xml; charset=utf-8")
        .body(fixture("irb120.urdf"))
        .send()
        .await
        .unwrap();
    assert_eq!(with_text_xml.status(), 201);

    let list: Value = app.get("/robots").await.json().await.unwrap();
    let ids: Vec<&str> = list["robots"]
        .as_array()
        .unwrap()
        .iter()
        .map(|r| r["id"].as_str().unwrap())
        .collect();
    assert_eq!(ids.len(), 3);
    assert_eq!(ids[0], "cobot");
    assert!(ids.contains(&id.as_str()));

    let urdf = app.get(&format!("/robots/{id}/urdf")).await;
    assert_eq!(urdf.status(), 200);
    assert_eq!(urdf.headers()["content-type"], "text/plain; charset=utf-8");
    assert_eq!(urdf.text().await.unwrap(), text);
    app.stop().await;
}

#[tokio::test]
async fn builtin_robot_is_always_there() {
    let (app, _dir) = spawn_app().await;
    let summary: Value = app.get("/robots/cobot").await.json().await.unwrap();
    assert_eq!(summary["builtin"], true);
    assert_eq!(summary["name"], "cobot");
    assert_eq!(summary["links"].as_array().unwrap().len(), 9);
    assert_eq!(summary["default_chain"]["base"], "base_link");
    assert_eq!(summary["default_chain"]["tip"], "link_6");
    assert_eq!(summary["warnings"], json!([]));
    let link2 = &summary["links"][4];
    assert_eq!(link2["name"], "link_2");
    assert_eq!(
        link2["visuals"][0]["geometry"],
        json!({"type": "cylinder", "radius": 0.05, "length": 0.694})
    );
    let urdf = app.get("/robots/cobot/urdf").await.text().await.unwrap();
    assert_eq!(urdf, urdfkin::store::COBOT_URDF);
    let health: Value = app.get("/healthz").await.json().await.unwrap();
    assert_eq!(health["status"], "ok");
    assert_eq!(health["robots"], 1);
    app.stop().await;
}

#[tokio::test]
async fn restart_with_the_same_data_dir_keeps_robots() {
    let dir = tempfile::tempdir().unwrap();
    let app = spawn_app_in(dir.path()).await;
    let panda: Value = app.post_urdf(fixture("panda.urdf")).await.json().await.unwrap();
    let id = panda["id"].as_str().unwrap().to_string();
    app.stop().await;
    // A damaged file in the data directory is skipped, not fatal.
    std::fs::write(dir.path().join("ffffffffffffffff.urdf"), "<robot name='broken'>").unwrap();

    let app = spawn_app_in(dir.path()).await;
    let summary = app.get(&format!("/robots/{id}")).await;
    assert_eq!(summary.status(), 200);
    let summary: Value = summary.json().await.unwrap();
    assert_eq!(summary["name"], "panda");
    let finger = summary["joints"]
        .as_array()
        .unwrap()
        .iter()
        .find(|j| j["name"] == "panda_finger_joint2")
        .unwrap();
    assert_eq!(
        finger["mimic"],
        json!({"joint": "panda_finger_joint1", "multiplier": 1.0, "offset": 0.0})
    );
    assert_eq!(
        app.get("/robots").await.json::<Value>().await.unwrap()["robots"]
            .as_array()
            .unwrap()
            .len(),
        2
    );
    app.stop().await;
}

#[tokio::test]
async fn solidworks_style_zero_limits_are_accepted_with_a_warning() {
    let (app, _dir) = spawn_app().await;
    let urdf = r#"<robot name="sw"><link name="a"/><link name="b"/>
        <joint name="free" type="revolute"><parent link="a"/><child link="b"/><axis xyz="0 0 1"/>
        <limit lower="0" upper="0" effort="0" velocity="0"/></joint></robot>"#;
    let response = app.post_urdf(urdf).await;
    assert_eq!(response.status(), 201);
    let summary: Value = response.json().await.unwrap();
    assert_eq!(summary["joints"][0]["limits"]["lower"], Value::Null);
    let warnings = summary["warnings"].as_array().unwrap();
    assert_eq!(warnings.len(), 1);
    assert!(warnings[0].as_str().unwrap().contains("joint 'free'"));
    app.stop().await;
}
