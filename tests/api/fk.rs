use serde_json::{json, Value};

use crate::helpers::{fixture, matrix, max_abs_diff, spawn_app, Lcg};
use crate::reference::Reference;

const COURSE_Q: [f64; 6] = [0.5, 1.0, -0.8, 0.2, -0.4, 0.6];

#[rustfmt::skip]
const COURSE_TABLE: [[f64; 4]; 4] = [
    [0.2674, -0.5970, 0.7563, 1.0555],
    [0.5123, -0.5767, -0.6363, 0.3742],
    [0.8161, 0.5577, 0.1516, 0.7578],
    [0.0, 0.0, 0.0, 1.0],
];

/// Checks that the quaternion and RPY of an answer describe its matrix.
fn assert_pose_forms_agree(answer: &Value) {
    let m = matrix(&answer["pose"]);
    let q = &answer["quaternion"];
    let (w, x, y, z) = (
        q["w"].as_f64().unwrap(),
        q["x"].as_f64().unwrap(),
        q["y"].as_f64().unwrap(),
        q["z"].as_f64().unwrap(),
    );
    assert!(w >= 0.0);
    #[rustfmt::skip]
    let from_q = [
        [1.0 - 2.0 * (y * y + z * z), 2.0 * (x * y - w * z), 2.0 * (x * z + w * y)],
        [2.0 * (x * y + w * z), 1.0 - 2.0 * (x * x + z * z), 2.0 * (y * z - w * x)],
        [2.0 * (x * z - w * y), 2.0 * (y * z + w * x), 1.0 - 2.0 * (x * x + y * y)],
    ];
    let rpy: Vec<f64> = answer["rpy"]
        .as_array()
        .unwrap()
        .iter()
        .map(|v| v.as_f64().unwrap())
        .collect();
    let (sr, cr) = rpy[0].sin_cos();
    let (sp, cp) = rpy[1].sin_cos();
    let (sy, cy) = rpy[2].sin_cos();
    #[rustfmt::skip]
    let from_rpy = [
        [cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
        [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
        [-sp, cp * sr, cp * cr],
    ];
    for r in 0..3 {
        for c in 0..3 {
            assert!(
                (from_q[r][c] - m[r][c]).abs() < 1e-12,
                "quaternion disagrees with the matrix"
            );
            assert!(
                (from_rpy[r][c] - m[r][c]).abs() < 1e-12,
                "rpy disagrees with the matrix"
            );
        }
        assert_eq!(answer["position"][r].as_f64().unwrap(), m[r][3]);
    }
}

#[tokio::test]
async fn course_fk_returns_the_course_matrix() {
    let (app, _dir) = spawn_app().await;
    let response = app.post_json("/fk", &json!({ "q": COURSE_Q })).await;
    assert_eq!(response.status(), 200);
    let answer: Value = response.json().await.unwrap();
    assert_eq!(answer["robot"], "cobot");
    assert_eq!(answer["base"], "base_link");
    assert_eq!(answer["tip"], "link_6");
    assert_eq!(
        answer["joints"],
        json!(["joint_0", "joint_1", "joint_2", "joint_3", "joint_4", "joint_5"])
    );
    let pose = matrix(&answer["pose"]);
    assert!(max_abs_diff(&pose, &COURSE_TABLE) < 1e-4);
    let cobot = Reference::new(urdfkin::store::COBOT_URDF);
    assert!(max_abs_diff(&pose, &cobot.fk("base_link", "link_6", &COURSE_Q)) < 1e-12);
    assert_pose_forms_agree(&answer);
    app.stop().await;
}

async fn upload(app: &crate::helpers::TestApp, name: &str) -> String {
    let response = app.post_urdf(fixture(name)).await;
    assert_eq!(response.status(), 201, "{name}");
    let summary: Value = response.json().await.unwrap();
    summary["id"].as_str().unwrap().to_string()
}

/// FK of (base, tip) at random q, one by one and as a batch, against the reference.
async fn check_against_reference(
    app: &crate::helpers::TestApp,
    robot: &str,
    text: &str,
    base: &str,
    tip: &str,
    seed: u64,
) {
    let reference = Reference::new(text);
    let joints = reference.moving_joints(base, tip);
    let mut rng = Lcg(seed);
    let qs: Vec<Vec<f64>> = (0..25)
        .map(|_| joints.iter().map(|_| rng.uniform(-3.0, 3.0)).collect())
        .collect();
    for q in qs.iter().take(5) {
        let response = app
            .post_json("/fk", &json!({"robot": robot, "base": base, "tip": tip, "q": q}))
            .await;
        assert_eq!(response.status(), 200);
        let answer: Value = response.json().await.unwrap();
        assert_eq!(answer["joints"], json!(joints));
        let err = max_abs_diff(&matrix(&answer["pose"]), &reference.fk(base, tip, q));
        assert!(err < 1e-9, "{robot} {base}->{tip} q={q:?}: error {err:e}");
        assert_pose_forms_agree(&answer);
    }
    let response = app
        .post_json("/fk", &json!({"robot": robot, "base": base, "tip": tip, "qs": qs}))
        .await;
    assert_eq!(response.status(), 200);
    let answer: Value = response.json().await.unwrap();
    let poses = answer["poses"].as_array().unwrap();
    assert_eq!(poses.len(), qs.len());
    assert!(answer.get("pose").is_none());
    for (q, pose) in qs.iter().zip(poses) {
        let err = max_abs_diff(&matrix(&pose["pose"]), &reference.fk(base, tip, q));
        assert!(err < 1e-9, "{robot} batch {base}->{tip}: error {err:e}");
    }
}

#[tokio::test]
async fn fk_of_real_urdfs_matches_an_independent_product() {
    let (app, _dir) = spawn_app().await;
    let ur5 = upload(&app, "ur5_robot.urdf").await;
    let panda = upload(&app, "panda.urdf").await;
    let irb = upload(&app, "irb120.urdf").await;
    let ur5_text = fixture("ur5_robot.urdf");
    let panda_text = fixture("panda.urdf");
    let irb_text = fixture("irb120.urdf");
    for (base, tip) in [
        ("world", "ee_link"),
        ("base_link", "tool0"),
        ("shoulder_link", "wrist_2_link"),
    ] {
        check_against_reference(&app, &ur5, &ur5_text, base, tip, 1).await;
    }
    for (base, tip) in [
        ("panda_link0", "panda_hand_tcp"),
        ("panda_link0", "panda_leftfinger"),
        ("panda_link3", "panda_link7"),
    ] {
        check_against_reference(&app, &panda, &panda_text, base, tip, 2).await;
    }
    for (base, tip) in [("world", "tool0"), ("base_link", "flange")] {
        check_against_reference(&app, &irb, &irb_text, base, tip, 3).await;
    }
    app.stop().await;
}

#[tokio::test]
async fn default_chain_of_a_real_urdf_and_mimic_fingers() {
    let (app, _dir) = spawn_app().await;
    let panda = upload(&app, "panda.urdf").await;
    // The default chain is the arm, not a finger: root → the hand's TCP, 7 joints.
    let response = app
        .post_json(
            "/fk",
            &json!({"robot": panda, "q": [0.1, -0.2, 0.3, -1.5, 0.2, 1.8, 0.4]}),
        )
        .await;
    assert_eq!(response.status(), 200);
    let answer: Value = response.json().await.unwrap();
    assert_eq!(answer["tip"], "panda_hand_tcp");
    assert_eq!(answer["joints"].as_array().unwrap().len(), 7);
    // The chain to the left finger has the finger joint too; the right finger mimics it.
    let q = [0.1, -0.2, 0.3, -1.5, 0.2, 1.8, 0.4, 0.02];
    let response = app
        .post_json(
            "/fk",
            &json!({"robot": panda, "tip": "panda_leftfinger", "q": q, "frames": true}),
        )
        .await;
    assert_eq!(response.status(), 200);
    let answer: Value = response.json().await.unwrap();
    assert_eq!(answer["base"], "panda_link0");
    assert_eq!(answer["tip"], "panda_leftfinger");
    let frames = answer["frames"].as_array().unwrap();
    assert_eq!(frames.len(), 13);
    let frame = |name: &str| matrix(&frames.iter().find(|f| f["link"] == name).unwrap()["pose"]);
    // The tip's frame is the answer's pose, to the last digit.
    let tip = frames.iter().find(|f| f["link"] == "panda_leftfinger").unwrap();
    for field in ["pose", "position", "quaternion", "rpy"] {
        assert_eq!(tip[field], answer[field], "{field}");
    }
    // The right finger mimics the left one: same opening, opposite axis, so the fingers are 2·q apart.
    let (l, r) = (frame("panda_leftfinger"), frame("panda_rightfinger"));
    let gap = ((0..3).map(|i| (l[i][3] - r[i][3]).powi(2)).sum::<f64>()).sqrt();
    assert!((gap - 2.0 * q[7]).abs() < 1e-12, "gap {gap}");
    app.stop().await;
}

/// A large body's rows are found by a scan of its brackets and read on the batch threads;
/// a top-level key written with an escape turns that scan off. Every answer must be the same
/// either way, to the byte: poses, warnings, and the problem of a body that is not JSON or
/// has a row of the wrong shape.
#[tokio::test]
async fn a_large_batch_is_answered_alike_with_and_without_the_bracket_scan() {
    let (app, _dir) = spawn_app().await;
    let mut rng = Lcg(17);
    // Written as clients write them: shortest digits, a few decimals, integers, exponents.
    let rows: Vec<String> = (0..2000)
        .map(|i| {
            let q: Vec<String> = (0..6)
                .map(|j| {
                    let v = rng.uniform(-3.0, 3.0);
                    match (i + j) % 4 {
                        0 => format!("{v}"),
                        1 => format!("{v:.4}"),
                        2 => format!("{}", v.round()),
                        _ => format!("{:e}", v),
                    }
                })
                .collect();
            format!("[{}]", q.join(", "))
        })
        .collect();
    let body_with = |rows: &[String], extra: &str, escaped: bool| {
        // The key that differs comes last, so that every position in a message is the same.
        let robot = if escaped { r#""r\u006fbot""# } else { r#""robot""# };
        format!("{{\"qs\": [{}]{extra}, {robot}: \"cobot\"}}", rows.join(",\n "))
    };
    let with_row = |i: usize, text: &str| {
        let mut r = rows.clone();
        r[i] = text.into();
        r
    };
    let cases: Vec<(&str, Vec<String>, &str, u16)> = vec![
        ("valid", rows.clone(), "", 200),
        ("valid, in degrees", rows.clone(), r#", "angle_unit": "deg""#, 200),
        ("with frames", rows[..1200].to_vec(), r#", "frames": true"#, 200),
        ("a short row and an empty one", with_row(9, "[1, 2]"), "", 200),
        ("an empty row", with_row(9, "[ ]"), "", 200),
        ("outside the limits", with_row(3, "[100, 0, 0, 0, 0, 0]"), "", 200),
        ("1e300 in a row", with_row(3, "[1e300, 0, 0, 0, 0, 0]"), "", 200),
        (
            "long digits",
            with_row(3, "[0.12345678901234567890123, 0, 0, 0, 0, 12345678901234567890]"),
            "",
            200,
        ),
        ("a string in a row", with_row(700, r#"[1, "a", 3, 4, 5, 6]"#), "", 422),
        ("a row in a row", with_row(700, "[1, [2], 3, 4, 5, 6]"), "", 422),
        ("an object for a row", with_row(700, r#"{"q": [1]}"#), "", 422),
        ("a number for a row", with_row(0, "1"), "", 422),
        ("1e400", with_row(1999, "[1e400, 0, 0, 0, 0, 0]"), "", 422),
        ("NaN", with_row(3, "[NaN, 0, 0, 0, 0, 0]"), "", 422),
        ("a leading zero", with_row(3, "[01, 0, 0, 0, 0, 0]"), "", 400),
        ("two commas", with_row(3, "[1,, 0, 0, 0, 0]"), "", 400),
        (
            "a bracket closed by a brace",
            with_row(3, "[1, 0, 0, 0, 0, 0}"),
            "",
            400,
        ),
        ("a wrong top-level type", rows.clone(), r#", "frames": 5"#, 422),
        ("an unknown top-level field", rows.clone(), r#", "target": [1]"#, 422),
        ("both q and qs", rows.clone(), r#", "q": [0, 0, 0, 0, 0, 0]"#, 422),
        ("a string cut short", rows.clone(), r#", "tip": "link_6}"#, 400),
    ];
    for (name, rows, extra, status) in cases {
        let mut answers = Vec::new();
        for escaped in [false, true] {
            let body = body_with(&rows, extra, escaped);
            assert!(body.len() > 64 << 10, "{name}: the body must be read on the batch pool");
            answers.push(app.answer_to("/fk", body).await);
        }
        assert_eq!(
            answers[0].0,
            status,
            "{name}: {}",
            &answers[0].2[..answers[0].2.len().min(300)]
        );
        assert!(
            answers[0] == answers[1],
            "{name}: {:.300} against {:.300}",
            answers[0].2,
            answers[1].2
        );
    }
    // The answers are the poses, not only alike: each row's, against the single /fk.
    let answer: Value = app
        .post_text("/fk", body_with(&rows, "", false))
        .await
        .json()
        .await
        .unwrap();
    let poses = answer["poses"].as_array().unwrap();
    assert_eq!(poses.len(), rows.len());
    for i in [0, 1, 2, 3, 1234, 1999] {
        let q: Value = serde_json::from_str(&rows[i]).unwrap();
        let single: Value = app.post_json("/fk", &json!({"q": q})).await.json().await.unwrap();
        assert_eq!(poses[i]["pose"], single["pose"], "row {i}");
    }
    app.stop().await;
}
