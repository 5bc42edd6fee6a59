//! The binary's subcommands as a grader runs them: `grade` without a server, `openapi`, and
//! `serve` staying the default.

use std::process::Command;

use serde_json::Value;

/// Exit status, standard output and standard error.
fn run(args: &[&str]) -> (Option<i32>, String, String) {
    let output = Command::new(env!("CARGO_BIN_EXE_urdfkin")).args(args).output().unwrap();
    (
        output.status.code(),
        String::from_utf8(output.stdout).unwrap(),
        String::from_utf8(output.stderr).unwrap(),
    )
}

fn urdfkin(args: &[&str]) -> (bool, String, String) {
    let (code, out, err) = run(args);
    (code == Some(0), out, err)
}

const SUBMISSIONS: &str = r#"{"kind": "fk", "submissions": [
 {"id": "alice", "q": [0.5, 1, -0.8, 0.2, -0.4, 0.6], "submitted": [[0.2674,-0.5970,0.7563,1.0555],[0.5123,-0.5767,-0.6363,0.3742],[0.8161,0.5577,0.1516,0.7578],[0,0,0,1]]},
 {"id": "bob", "q": [0.5, 1, -0.8, 0.2, -0.4, 0.6], "submitted": [[0.2674,0.5123,0.8161,0],[-0.5970,-0.5767,0.5577,0],[0.7563,-0.6363,0.1516,0],[1.0555,0.3742,0.7578,1]]}
]}"#;

#[test]
fn grade_runs_without_a_server_in_every_format() {
    let dir = tempfile::tempdir().unwrap();
    let file = dir.path().join("submissions.json");
    std::fs::write(&file, SUBMISSIONS).unwrap();
    let path = file.to_str().unwrap();
    // Exit status 1: graded, and one submission fails (as a test runner would say).
    let (code, table, _) = run(&["grade", "--submissions", path]);
    assert_eq!(code, Some(1));
    assert!(table.contains("alice") && table.contains("1 of 2 pass"), "{table}");
    assert!(table.contains("transposed"), "{table}");
    let (code, json, _) = run(&["grade", "--submissions", path, "--format", "gradescope"]);
    assert_eq!(code, Some(1));
    let results: Value = serde_json::from_str(&json).unwrap();
    assert_eq!(results["tests"].as_array().unwrap().len(), 2);
    // The same verdicts as the endpoint's code gives.
    let (code, json, _) = run(&["grade", "--submissions", path, "--format", "json"]);
    assert_eq!(code, Some(1));
    let verdicts: Value = serde_json::from_str(&json).unwrap();
    assert_eq!(verdicts["results"][0]["pass"], true);
    assert_eq!(verdicts["results"][1]["pass"], false);
    // Another robot from a file, and a bad submissions file named.
    let ur5 = format!("{}/tests/fixtures/ur5_robot.urdf", env!("CARGO_MANIFEST_DIR"));
    std::fs::write(
        &file,
        r#"{"kind": "fk", "q": [0, 0, 0, 0, 0, 0], "submitted": [[1, 0]]}"#,
    )
    .unwrap();
    let (ok, _, error) = urdfkin(&["grade", "--robot", &ur5, "--submissions", path]);
    assert!(!ok);
    assert!(error.contains("submitted") && error.contains("4×4"), "{error}");
}

#[test]
fn openapi_prints_the_committed_document_and_serve_stays_the_default() {
    let (ok, printed, _) = urdfkin(&["openapi"]);
    assert!(ok);
    let committed = std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/openapi/openapi.json")).unwrap();
    assert_eq!(
        serde_json::from_str::<Value>(&printed).unwrap(),
        serde_json::from_str::<Value>(&committed).unwrap()
    );
    let (ok, help, _) = urdfkin(&["--help"]);
    assert!(ok);
    for word in ["serve", "grade", "openapi", "--addr"] {
        assert!(help.contains(word), "{word} in {help}");
    }
}

#[test]
fn grade_reads_csv_and_exits_zero_when_every_submission_passes() {
    let dir = tempfile::tempdir().unwrap();
    // A quiz export: ids with leading zeros, the answer as MATLAB's mat2str writes it, and
    // one as JSON.
    let file = dir.path().join("quiz.csv");
    std::fs::write(
        &file,
        "Id,q,submitted\n\
         00042,\"[0.5, 1, -0.8, 0.2, -0.4, 0.6]\",[0.2674 -0.597 0.7563 1.0555;0.5123 -0.5767 -0.6363 0.3742;0.8161 0.5577 0.1516 0.7578;0 0 0 1]\n\
         00043,\"[0.5, 1, -0.8, 0.2, -0.4, 0.6]\",\"[[0.2674,-0.5970,0.7563,1.0555],[0.5123,-0.5767,-0.6363,0.3742],[0.8161,0.5577,0.1516,0.7578],[0,0,0,1]]\"\n",
    )
    .unwrap();
    let path = file.to_str().unwrap();
    let (code, json, error) = run(&["grade", "--submissions", path, "--kind", "fk", "--format", "json"]);
    assert_eq!(code, Some(0), "{error}");
    let verdicts: Value = serde_json::from_str(&json).unwrap();
    assert_eq!(verdicts["kind"], "fk");
    assert_eq!(verdicts["results"][0]["id"], "00042");
    assert_eq!(verdicts["results"][0]["pass"], true);
    assert_eq!(verdicts["results"][1]["pass"], true);
    // Without a kind the file cannot be graded: status 2, and the flag is named.
    let (code, _, error) = run(&["grade", "--submissions", path]);
    assert_eq!(code, Some(2));
    assert!(error.contains("--kind"), "{error}");
    // A flag that contradicts a JSON file is refused rather than silently winning.
    let json_file = dir.path().join("one.json");
    std::fs::write(&json_file, SUBMISSIONS).unwrap();
    let (code, _, error) = run(&["grade", "--submissions", json_file.to_str().unwrap(), "--kind", "ik"]);
    assert_eq!(code, Some(2));
    assert!(error.contains("--kind") && error.contains("\"fk\""), "{error}");
    // A row the grader cannot read fails alone, named by its line.
    std::fs::write(&file, "q,submitted\n\"[0, 0, 0, 0, 0, 0]\",[1 0]\n").unwrap();
    let (code, table, _) = run(&["grade", "--submissions", path, "--kind", "fk"]);
    assert_eq!(code, Some(1));
    assert!(table.contains("row 2") && table.contains("4×4"), "{table}");
}
