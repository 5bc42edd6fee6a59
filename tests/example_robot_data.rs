//! Every URDF of example-robot-data 6.0.0 (tests/fixtures/example-robot-data): each file
//! that Pinocchio loads loads here too, the leniencies that take are reported as warnings,
//! forward kinematics matches Pinocchio's on one long chain per robot (`reference.json`,
//! written by `make_reference.py`), and on those chains forward dynamics by ABA matches the
//! CRBA-and-Cholesky route.

use std::collections::BTreeSet;
use std::path::Path;

use serde_json::Value;
use urdfkin::kinematics::Chain;
use urdfkin::model::{urdf, Robot, ScanLimits, UrdfError};

const DIR: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/tests/fixtures/example-robot-data");
/// Largest accepted difference from Pinocchio, per element of the 4×4 pose.
const FK_TOLERANCE: f64 = 1e-9;
/// The one file of the package that has no robot name (Pinocchio refuses it too).
const NAMELESS: &str = "robots/ur_description/urdf/ur3.urdf";

/// `robots/...` paths of every URDF of the package, sorted.
fn urdf_files() -> Vec<String> {
    fn walk(dir: &Path, out: &mut Vec<String>) {
        for entry in std::fs::read_dir(dir).unwrap() {
            let path = entry.unwrap().path();
            if path.is_dir() {
                walk(&path, out);
            } else if path.extension().is_some_and(|e| e == "urdf") {
                let relative = path.strip_prefix(DIR).unwrap();
                out.push(relative.to_str().unwrap().replace('\\', "/"));
            }
        }
    }
    let mut files = Vec::new();
    walk(&Path::new(DIR).join("robots"), &mut files);
    files.sort();
    files
}

fn load(file: &str) -> Result<Robot, UrdfError> {
    let bytes = std::fs::read(Path::new(DIR).join(file)).unwrap();
    urdf::parse(&bytes, &ScanLimits::default())
}

fn reference() -> Value {
    let text = std::fs::read_to_string(Path::new(DIR).join("reference.json")).unwrap();
    serde_json::from_str(&text).unwrap()
}

fn robots(reference: &Value) -> &serde_json::Map<String, Value> {
    reference["robots"].as_object().unwrap()
}

/// The files refused before the model layer's leniencies, with warnings each must now carry.
const FORMERLY_REFUSED: [(&str, &[&str]); 11] = [
    (
        "robots/alex_description/urdf/alex_psyonic_hands.urdf",
        &[
            "joint 'Left_index_q2': mimics missing joint 'index_q1'; treated as an independent joint",
            "joint 'Right_pinky_q2': mimics missing joint 'pinky_q1'; treated as an independent joint",
        ],
    ),
    (
        "robots/icub_description/robots/icub.urdf",
        &[
            "link 'chest': <texture> without filename ignored",
            "link 'r_hip_2': <texture> without filename ignored",
        ],
    ),
    (
        "robots/icub_description/robots/icub_reduced.urdf",
        &["link 'chest': <texture> without filename ignored"],
    ),
    (
        "robots/romeo_description/urdf/romeo_laas_small.urdf",
        &[
            "material 'LightGrey': <texture> without filename ignored",
            "link 'torso': <texture> without filename ignored",
            "link 'body': inertia is not positive semi-definite (smallest principal moment -2.135e-2 kg·m², trace 1.297e-1 kg·m²); its negative principal moments are set to zero",
        ],
    ),
    (
        "robots/talos_data/robots/talos_left_arm.urdf",
        &["joint 'gripper_left_inner_double_joint': a fixed joint cannot mimic joint 'gripper_left_joint'; mimic ignored"],
    ),
    (
        "robots/talos_data/robots/talos_reduced.urdf",
        &[
            "joint 'gripper_left_inner_double_joint': a fixed joint cannot mimic joint 'gripper_left_joint'; mimic ignored",
            "joint 'gripper_right_fingertip_3_joint': a fixed joint cannot mimic joint 'gripper_right_joint'; mimic ignored",
        ],
    ),
    (
        "robots/talos_data/robots/talos_reduced_box.urdf",
        &["joint 'gripper_left_inner_double_joint': a fixed joint cannot mimic joint 'gripper_left_joint'; mimic ignored"],
    ),
    (
        "robots/talos_data/robots/talos_reduced_corrected.urdf",
        &["joint 'gripper_left_inner_double_joint': a fixed joint cannot mimic joint 'gripper_left_joint'; mimic ignored"],
    ),
    (
        "robots/tiago_description/robots/tiago.urdf",
        &[
            "link 'base_antenna_left_link': inertia is not positive semi-definite (smallest principal moment -3.535e-8 kg·m², trace 9.053e-8 kg·m²); its negative principal moments are set to zero",
            "link 'base_antenna_right_link': inertia is not positive semi-definite (smallest principal moment -3.535e-8 kg·m², trace 9.053e-8 kg·m²); its negative principal moments are set to zero",
        ],
    ),
    (
        "robots/tiago_description/robots/tiago_dual.urdf",
        &["link 'base_antenna_left_link': inertia is not positive semi-definite (smallest principal moment -3.535e-8 kg·m², trace 9.053e-8 kg·m²); its negative principal moments are set to zero"],
    ),
    (
        "robots/tiago_description/robots/tiago_no_hand.urdf",
        &["link 'base_antenna_right_link': inertia is not positive semi-definite (smallest principal moment -3.535e-8 kg·m², trace 9.053e-8 kg·m²); its negative principal moments are set to zero"],
    ),
];

#[test]
fn the_fixtures_are_the_whole_package_and_its_reference() {
    let files = urdf_files();
    assert_eq!(files.len(), 69, "{files:?}");
    let reference = reference();
    assert_eq!(reference["package"], "example-robot-data 6.0.0");
    let loaded: BTreeSet<&str> = robots(&reference).keys().map(String::as_str).collect();
    let refused: BTreeSet<&str> = reference["refused_by_pinocchio"]
        .as_object()
        .unwrap()
        .keys()
        .map(String::as_str)
        .collect();
    assert_eq!(loaded.len(), 68);
    assert_eq!(refused, BTreeSet::from([NAMELESS]));
    let all: BTreeSet<&str> = loaded.union(&refused).copied().collect();
    assert_eq!(all, files.iter().map(String::as_str).collect());
}

#[test]
fn every_file_that_pinocchio_loads_loads() {
    let reference = reference();
    let failures: Vec<String> = robots(&reference)
        .keys()
        .filter_map(|file| load(file).err().map(|e| format!("{file}: {e}")))
        .collect();
    assert!(failures.is_empty(), "refused:\n{}", failures.join("\n"));
}

#[test]
fn the_file_without_a_robot_name_is_refused() {
    match load(NAMELESS) {
        Err(UrdfError::Invalid { element, message }) => {
            assert_eq!(element, "robot");
            assert!(message.contains("no name"), "{message}");
        }
        other => panic!("expected a refusal, got {other:?}"),
    }
}

#[test]
fn leniencies_are_reported_as_warnings_naming_their_element() {
    let reference = reference();
    for (file, expected) in FORMERLY_REFUSED {
        let robot = load(file).unwrap_or_else(|e| panic!("{file}: {e}"));
        for warning in expected {
            assert!(
                robot.warnings.iter().any(|w| w == warning),
                "{file}: missing warning\n  {warning}\nin\n  {}",
                robot.warnings.join("\n  ")
            );
        }
    }
    // Counts of each kind, for the files above.
    let count = |file: &str, fragment: &str| {
        load(file)
            .unwrap()
            .warnings
            .iter()
            .filter(|w| w.contains(fragment))
            .count()
    };
    assert_eq!(count(FORMERLY_REFUSED[0].0, "mimics missing joint"), 8);
    assert_eq!(
        count("robots/icub_description/robots/icub.urdf", "<texture> without filename"),
        28
    );
    assert_eq!(count("robots/talos_data/robots/talos_left_arm.urdf", "cannot mimic"), 6);
    assert_eq!(count("robots/talos_data/robots/talos_reduced.urdf", "cannot mimic"), 12);
    assert_eq!(
        count(
            "robots/tiago_description/robots/tiago.urdf",
            "not positive semi-definite"
        ),
        2
    );

    // Every warning names its element first; files that loaded before get no new leniency
    // (their only one is the zero-range revolute joint).
    let formerly_refused: BTreeSet<&str> = FORMERLY_REFUSED.iter().map(|(f, _)| *f).collect();
    for file in robots(&reference).keys() {
        let robot = load(file).unwrap();
        for warning in &robot.warnings {
            assert!(
                ["joint '", "link '", "material '"]
                    .iter()
                    .any(|p| warning.starts_with(p)),
                "{file}: {warning}"
            );
            if !formerly_refused.contains(file.as_str()) {
                assert!(warning.contains("lower = upper = 0"), "{file}: {warning}");
            }
        }
        if formerly_refused.contains(file.as_str()) {
            assert!(!robot.warnings.is_empty(), "{file}");
        }
    }
}

/// Compares one chain of the reference with this crate's forward kinematics; `Err` says how
/// it differs.
fn check_chain(robot: &Robot, chain_ref: &Value) -> Result<f64, String> {
    let name = |v: &Value| v.as_str().unwrap().to_string();
    let (root, tip) = (name(&chain_ref["root"]), name(&chain_ref["tip"]));
    let base = robot.link_id(&root).ok_or(format!("no link '{root}'"))?;
    if base != robot.root {
        return Err(format!("'{root}' is not the root link"));
    }
    let tip_id = robot.link_id(&tip).ok_or(format!("no link '{tip}'"))?;
    let chain = Chain::between(robot, base, tip_id).map_err(|e| format!("{root} → {tip}: {e}"))?;
    let independent: Vec<String> = chain_ref["independent"].as_array().unwrap().iter().map(name).collect();
    let joints: Vec<String> = chain.joints.iter().map(|&j| robot.joints[j].name.clone()).collect();
    if joints != independent {
        return Err(format!(
            "{root} → {tip}: joints {joints:?}, Pinocchio's reference has {independent:?}"
        ));
    }
    let q: Vec<f64> = joints.iter().map(|j| chain_ref["q"][j].as_f64().unwrap()).collect();
    let pose = chain.tip_pose(&q).to_homogeneous();
    let expected = &chain_ref["pose"];
    let mut worst = 0.0f64;
    for row in 0..4 {
        for col in 0..4 {
            let e = expected[row][col].as_f64().unwrap();
            worst = worst.max((pose[(row, col)] - e).abs());
        }
    }
    if worst <= FK_TOLERANCE {
        Ok(worst)
    } else {
        Err(format!(
            "{root} → {tip}: pose differs from Pinocchio's by {worst:.3e}\nours {pose}\nPinocchio {expected}"
        ))
    }
}

#[test]
fn forward_kinematics_matches_pinocchio() {
    let reference = reference();
    let mut failures = Vec::new();
    let mut chains = 0;
    let mut moving_joints = 0;
    for (file, entry) in robots(&reference) {
        let robot = load(file).unwrap_or_else(|e| panic!("{file}: {e}"));
        let extra = entry["extra_chains"].as_array().unwrap();
        for chain_ref in std::iter::once(entry).chain(extra) {
            chains += 1;
            moving_joints += chain_ref["joints"].as_array().unwrap().len();
            if let Err(e) = check_chain(&robot, chain_ref) {
                failures.push(format!("{file}: {e}"));
            }
        }
    }
    assert!(
        failures.is_empty(),
        "{} chain(s) differ:\n{}",
        failures.len(),
        failures.join("\n")
    );
    // The reference covers every robot, and long chains.
    assert_eq!(chains, 68 + 3);
    assert!(moving_joints > 400, "{moving_joints}");
}

/// Forward dynamics by ABA against the CRBA-and-Cholesky route on every reference chain
/// without mimic joints (real inertias, axes and origins of every kind), and against RNEA:
/// `rnea(q, q̇, ABA's q̈)` gives back `τ`.
#[test]
fn forward_dynamics_by_aba_agrees_with_the_crba_route_on_every_robot() {
    use urdfkin::dynamics::{self, Data, Dynamics, JointState};
    let reference = reference();
    let (mut compared, mut singular, mut worst) = (0, 0, 0.0f64);
    let mut failures = Vec::new();
    for (file, entry) in robots(&reference) {
        let robot = load(file).unwrap_or_else(|e| panic!("{file}: {e}"));
        let extra = entry["extra_chains"].as_array().unwrap();
        for chain_ref in std::iter::once(entry).chain(extra) {
            let link = |key: &str| robot.link_id(chain_ref[key].as_str().unwrap()).unwrap();
            let chain = Chain::between(&robot, link("root"), link("tip")).unwrap();
            let d = Dynamics::new(&chain, nalgebra::Vector3::new(0.0, 0.0, -9.81), None);
            if !dynamics::aba::applies(&d) || !d.moves_mass() {
                continue;
            }
            let n = chain.dof();
            let q: Vec<f64> = chain
                .joints
                .iter()
                .map(|&j| chain_ref["q"][&robot.joints[j].name].as_f64().unwrap())
                .collect();
            let qd: Vec<f64> = (0..n).map(|i| 0.5 * (1.3 * i as f64).sin()).collect();
            let tau: Vec<f64> = (0..n).map(|i| (0.7 * i as f64).cos()).collect();
            let mut data = Data::new(&chain);
            let (mut by_aba, mut by_crba) = (vec![0.0; n], vec![0.0; n]);
            let crba = dynamics::forward_dynamics_crba(&d, &mut data, &q, &qd, &tau, &mut by_crba);
            let aba = dynamics::aba(&d, &mut data, &q, &qd, &tau, &mut by_aba);
            let name = format!("{file} {} → {}", chain_ref["root"], chain_ref["tip"]);
            match (crba, aba) {
                (Ok(()), Ok(())) => {}
                // A finger that moves nothing: both name it.
                (Err(a), Err(b)) if a == b => {
                    singular += 1;
                    continue;
                }
                (crba, aba) => {
                    failures.push(format!("{name}: CRBA route {crba:?}, ABA {aba:?}"));
                    continue;
                }
            }
            compared += 1;
            let scale = by_crba.iter().fold(1.0f64, |m, v| m.max(v.abs()));
            let difference = by_aba
                .iter()
                .zip(&by_crba)
                .fold(0.0f64, |m, (a, b)| m.max((a - b).abs()))
                / scale;
            worst = worst.max(difference);
            if difference > 1e-9 {
                failures.push(format!("{name}: ABA {by_aba:?}, CRBA route {by_crba:?}"));
            }
            let mut back = vec![0.0; n];
            let state = JointState {
                q: &q,
                qd: Some(&qd),
                qdd: Some(&by_aba),
            };
            dynamics::rnea(&d, &mut data, state, &mut back);
            let residual = back.iter().zip(&tau).fold(0.0f64, |m, (a, b)| m.max((a - b).abs()));
            if residual > 1e-9 {
                failures.push(format!("{name}: rnea(ABA's q̈) is off τ by {residual:e}"));
            }
        }
    }
    println!("{compared} chains compared, largest relative difference {worst:e}; {singular} singular by both");
    assert!(failures.is_empty(), "{}", failures.join("\n"));
    assert!(compared >= 40, "{compared}");
}
