//! The verdicts a grader relies on, on the course cobot and Panda.

use std::f64::consts::{PI, TAU};

use nalgebra::Matrix4;

use super::{fk, grade_vector, ik, Tolerance};
use crate::kinematics::testing::load;
use crate::kinematics::RobotKinematics;
use crate::model::{urdf, ScanLimits};

const COURSE_Q: [f64; 6] = [0.5, 1.0, -0.8, 0.2, -0.4, 0.6];

fn cobot() -> RobotKinematics {
    RobotKinematics::new(urdf::parse(crate::store::COBOT_URDF.as_bytes(), &ScanLimits::default()).unwrap())
}

fn rounded(m: &Matrix4<f64>, decimals: i32) -> Matrix4<f64> {
    let scale = 10f64.powi(decimals);
    m.map(|v| (v * scale).round() / scale)
}

#[test]
fn a_correct_fk_answer_passes_at_four_decimals_and_a_wrong_one_fails() {
    let kin = cobot();
    let chain = kin.default_chain().unwrap();
    let expected = chain.tip_pose(&COURSE_Q).to_homogeneous();
    let verdict = fk::grade(chain, &COURSE_Q, &rounded(&expected, 4), &Tolerance::default());
    assert!(verdict.pass && verdict.rigid, "{verdict:?}");
    assert!(verdict.max_element_error <= 5e-5 + 1e-12);
    let mut wrong = rounded(&expected, 4);
    wrong[(0, 3)] += 0.01;
    let verdict = fk::grade(chain, &COURSE_Q, &wrong, &Tolerance::default());
    assert!(!verdict.pass && verdict.rigid);
    assert!((verdict.position_error_m - 0.01).abs() < 1e-4, "{verdict:?}");
    assert!(
        verdict.findings.is_empty(),
        "no slip explains a plain error: {:?}",
        verdict.findings
    );
}

#[test]
fn the_usual_fk_slips_are_named() {
    let kin = cobot();
    let chain = kin.default_chain().unwrap();
    let expected = chain.tip_pose(&COURSE_Q).to_homogeneous();
    let tolerance = Tolerance::default();
    let named = |m: &Matrix4<f64>, words: &str| {
        let verdict = fk::grade(chain, &COURSE_Q, m, &tolerance);
        assert!(!verdict.pass, "{words}");
        assert!(
            verdict.findings.iter().any(|f| f.contains(words)),
            "{words}: {:?}",
            verdict.findings
        );
    };
    named(&expected.transpose(), "transposed: rows must be rows");
    let mut rotation = expected;
    let r = expected.fixed_view::<3, 3>(0, 0).transpose();
    rotation.fixed_view_mut::<3, 3>(0, 0).copy_from(&r);
    named(&rotation, "the rotation is transposed");
    named(&expected.try_inverse().unwrap(), "inverse transform");
    let in_degrees: Vec<f64> = COURSE_Q.iter().map(|v| v.to_radians()).collect();
    named(&chain.tip_pose(&in_degrees).to_homogeneous(), "read as degrees");
    // Not a rigid transform: how far off, in words.
    let mut sheared = expected;
    sheared[(0, 1)] += 0.02;
    named(&sheared, "RᵀR differs from I by");
    let mut reflected = expected;
    for r in 0..3 {
        reflected[(r, 0)] = -reflected[(r, 0)];
    }
    named(&reflected, "a reflection");
    let mut millimetres = rounded(&expected, 4);
    for r in 0..3 {
        millimetres[(r, 3)] *= 1000.0;
    }
    named(&millimetres, "millimetres");
}

#[test]
fn an_ik_row_in_degrees_is_named() {
    let kin = cobot();
    let (target, reference) = course_reference(&kin);
    let chain = kin.default_chain().unwrap();
    let mut rows = reference.clone();
    rows[2] = rows[2].iter().map(|v| v.to_degrees()).collect();
    let verdict = ik::grade(chain, &target, &rows, &Tolerance::default(), true);
    assert!(!verdict.pass && !verdict.rows[2].valid);
    assert!(
        verdict
            .notes
            .iter()
            .any(|n| n.starts_with("row 2 reaches the target once its angles are read as degrees")),
        "{:?}",
        verdict.notes
    );
    // A plain wrong row is not called degrees.
    let mut wrong = reference;
    wrong[0][1] += 0.3;
    let verdict = ik::grade(chain, &target, &wrong, &Tolerance::default(), true);
    assert!(
        !verdict.notes.iter().any(|n| n.contains("degrees")),
        "{:?}",
        verdict.notes
    );
}

/// The course cobot's reference solutions for the course pose.
fn course_reference(kin: &RobotKinematics) -> (nalgebra::IsometryMatrix3<f64>, Vec<Vec<f64>>) {
    let chain = kin.default_chain().unwrap();
    let target = chain.tip_pose(&COURSE_Q);
    let verdict = ik::grade(chain, &target, &[], &Tolerance::default(), true);
    assert_eq!(verdict.reference.len(), 8);
    (target, verdict.reference.iter().map(|r| r.q.clone()).collect())
}

#[test]
fn ik_rows_pass_in_any_order_and_any_turn_and_a_wrong_row_is_named() {
    let kin = cobot();
    let chain = kin.default_chain().unwrap();
    let (target, reference) = course_reference(&kin);
    let tolerance = Tolerance::default();
    // Reversed, shifted into [0, 2π), rounded to 4 decimals.
    let submitted: Vec<Vec<f64>> = reference
        .iter()
        .rev()
        .map(|q| q.iter().map(|v| (v.rem_euclid(TAU) * 1e4).round() / 1e4).collect())
        .collect();
    let verdict = ik::grade(chain, &target, &submitted, &tolerance, true);
    assert!(verdict.pass, "{verdict:?}");
    assert_eq!(verdict.score, 1.0);
    assert!(verdict.missing.is_empty() && verdict.duplicates.is_empty());
    let matched: std::collections::BTreeSet<usize> = verdict.rows.iter().filter_map(|r| r.matched).collect();
    assert_eq!(matched.len(), 8, "each row covers its own reference");
    // One wrong row: it fails, and it is the one named.
    let mut wrong = submitted.clone();
    wrong[3][1] += 0.05;
    let verdict = ik::grade(chain, &target, &wrong, &tolerance, true);
    assert!(!verdict.pass);
    let invalid: Vec<usize> = (0..8).filter(|&i| !verdict.rows[i].valid).collect();
    assert_eq!(invalid, vec![3]);
    assert_eq!(verdict.missing.len(), 1);
}

#[test]
fn missing_solutions_lower_the_score_and_duplicates_are_flagged() {
    let kin = cobot();
    let chain = kin.default_chain().unwrap();
    let (target, reference) = course_reference(&kin);
    let tolerance = Tolerance::default();
    let six = &reference[..6];
    let verdict = ik::grade(chain, &target, six, &tolerance, true);
    assert!(!verdict.pass);
    assert_eq!(verdict.score, 0.75);
    assert_eq!(verdict.missing.len(), 2);
    let lenient = ik::grade(chain, &target, six, &tolerance, false);
    assert!(lenient.pass && lenient.score == 0.75, "{lenient:?}");
    let mut repeated = six.to_vec();
    repeated.push(six[2].iter().map(|v| v + TAU).collect());
    let verdict = ik::grade(chain, &target, &repeated, &tolerance, true);
    assert_eq!(verdict.duplicates, vec![6]);
    assert_eq!(verdict.rows[6].duplicate_of, Some(2));
}

#[test]
fn at_a_wrist_singularity_any_free_angle_passes() {
    let kin = cobot();
    let chain = kin.default_chain().unwrap();
    // q5 = 0: joint 6's axis lines up with joints 2, 3 and 4, and q6 is free (the others
    // follow it).
    let q = [0.5, 1.0, -0.8, 0.2, 0.0, 0.6];
    let target = chain.tip_pose(&q);
    let tolerance = Tolerance::default();
    let reference = ik::grade(chain, &target, &[], &tolerance, true).reference;
    assert!(!reference.is_empty());
    // What a student with another free angle writes: the closed form with q6 moved by 0.7.
    let mut seed = q;
    seed[5] += 0.7;
    let other: Vec<Vec<f64>> = chain
        .solve_ik(
            &target,
            Some(&seed),
            crate::kinematics::ik::LimitsMode::Flag,
            &Default::default(),
        )
        .unwrap()
        .solutions
        .into_iter()
        .map(|s| s.q.into_vec())
        .collect();
    assert_eq!(other.len(), reference.len());
    // The singular rows (q5 = 0) took the other free angle; the others are the reference's.
    let singular: Vec<&Vec<f64>> = other.iter().filter(|row| row[4].abs() < 1e-9).collect();
    assert!(!singular.is_empty());
    for row in singular {
        let nearest = reference
            .iter()
            .filter(|r| r.q[4].abs() < 1e-9)
            .map(|r| (row[5] - r.q[5]).abs())
            .fold(f64::INFINITY, f64::min);
        assert!(nearest > 0.5, "{row:?} takes q6 from the seed");
    }
    let verdict = ik::grade(chain, &target, &other, &tolerance, true);
    assert!(verdict.rows.iter().all(|r| r.valid), "{verdict:?}");
    assert!(verdict.pass, "{verdict:?}");
    assert_eq!(verdict.score, 1.0);
}

#[test]
fn a_redundant_arm_is_graded_by_validity_alone() {
    let kin = load("tests/fixtures/panda.urdf");
    let chain = kin.chain(Some("panda_link0"), Some("panda_link8")).unwrap();
    let q = [0.1, -0.3, 0.2, -1.8, 0.1, 1.6, 0.4];
    let target = chain.tip_pose(&q);
    let mut other = q;
    other[0] += 0.3;
    let verdict = ik::grade(
        &chain,
        &target,
        &[q.to_vec(), other.to_vec()],
        &Tolerance::default(),
        true,
    );
    assert!(!verdict.complete_reference && verdict.reference.is_empty());
    assert!(verdict.rows[0].valid && !verdict.rows[1].valid);
    assert!(!verdict.pass);
    assert_eq!(verdict.score, 0.5);
    assert!(verdict.notes[0].contains("validity alone decides"));
    let verdict = ik::grade(&chain, &target, &[q.to_vec()], &Tolerance::default(), true);
    assert!(verdict.pass);
}

#[test]
fn vectors_are_compared_entry_by_entry() {
    let verdict = grade_vector(&[1.0, 2.0, 3.0], &[1.0005, 2.01, 3.0], 1e-3, 0.0);
    assert!(!verdict.pass);
    assert_eq!(verdict.wrong, vec![1]);
    assert!((verdict.max_error - 0.01).abs() < 1e-12);
    assert!(grade_vector(&[PI], &[PI + 5e-4], 1e-3, 0.0).pass);
    assert!(!grade_vector(&[0.0], &[f64::NAN], 1e-3, 1e-3).pass);
    // 75.8812 N·m written as 75.88: beyond 1e-3 absolute, within 1e-3 relative; a small
    // torque gains almost nothing from the relative part.
    assert!(!grade_vector(&[75.8812], &[75.88], 1e-3, 0.0).pass);
    assert!(grade_vector(&[75.8812], &[75.88], 1e-3, 1e-3).pass);
    assert!(!grade_vector(&[0.01], &[0.0125], 1e-3, 1e-3).pass);
}

#[test]
fn exercise_sets_are_reproducible_and_pinned() {
    use super::exercises::{generate, Category};
    let kin = cobot();
    let chain = kin.default_chain().unwrap();
    let all = [
        Category::Generic,
        Category::NearSingular,
        Category::Singular,
        Category::Unreachable,
        Category::Boundary,
    ];
    let a = generate(chain, "ik", 42, 10, &all);
    assert_eq!(a, generate(chain, "ik", 42, 10, &all));
    assert_ne!(a[0].q, generate(chain, "ik", 43, 1, &all)[0].q);
    assert_ne!(
        a[0].q,
        generate(chain, "fk", 42, 1, &all)[0].q,
        "kinds have their own streams"
    );
    assert_eq!(a[0].id, "ik-42-0000");
    assert_eq!(a[2].q[4], 0.0);
    assert_eq!(a[1].q[4].abs(), 1e-3);
    let limits: Vec<(f64, f64)> = chain.limits.iter().map(|l| l.unwrap()).collect();
    assert!(a[4].q.iter().zip(&limits).any(|(v, (lo, hi))| v == lo || v == hi));
    // The unreachable target has no solution; the others have the question's q among theirs.
    let none = chain
        .solve_ik(
            a[3].target.as_ref().unwrap(),
            None,
            crate::kinematics::ik::LimitsMode::Flag,
            &Default::default(),
        )
        .unwrap();
    assert!(none.solutions.is_empty());
    // Golden: the first generic FK question of seed 42, bit for bit (a change here changes
    // every published exercise set).
    let fk = generate(chain, "fk", 42, 1, &[Category::Generic]);
    let bits: Vec<u64> = fk[0].q.iter().map(|v| v.to_bits()).collect();
    assert_eq!(bits, GOLDEN_FK_42, "{:?}", fk[0].q);
}
/// `generate(cobot, "fk", 42, 1, generic)[0].q` as bits: [-0.9479713763621511,
/// 4.715935784723387, 0.35218441633253583, -2.316672669507707, -1.5034755565694873,
/// 0.6839169823613256].
const GOLDEN_FK_42: [u64; 6] = [
    13830085823474737184,
    4616995690088083762,
    4600016010342549536,
    13835771138740360377,
    13832821907983749712,
    4604335396079106056,
];

#[test]
fn a_rounded_target_near_a_wrist_singularity_takes_the_singular_answers() {
    let kin = cobot();
    let chain = kin.default_chain().unwrap();
    let q = [0.5, 1.0, -0.8, 0.2, 0.0, 0.6];
    let exact = chain.tip_pose(&q);
    // The target as the course prints it, to 4 decimals: no longer exactly singular.
    let printed = rounded(&exact.to_homogeneous(), 4);
    let r = nalgebra::Matrix3::from_fn(|i, j| printed[(i, j)]);
    let svd = r.svd(true, true);
    let rotation = nalgebra::Rotation3::from_matrix_unchecked(svd.u.unwrap() * svd.v_t.unwrap());
    let target = nalgebra::IsometryMatrix3::from_parts(
        nalgebra::Translation3::new(printed[(0, 3)], printed[(1, 3)], printed[(2, 3)]),
        rotation,
    );
    let solve = |t: &nalgebra::IsometryMatrix3<f64>| -> Vec<Vec<f64>> {
        chain
            .solve_ik(t, None, crate::kinematics::ik::LimitsMode::Flag, &Default::default())
            .unwrap()
            .solutions
            .into_iter()
            .map(|s| s.q.into_vec())
            .collect()
    };
    let singular_answers = solve(&exact);
    let near_answers = solve(&target);
    assert!(
        singular_answers.len() < near_answers.len(),
        "the exact pose merges the wrist branches ({} and {})",
        singular_answers.len(),
        near_answers.len()
    );
    let tolerance = Tolerance::default();
    // A student who solved the exact (singular) pose, and one who solved the printed one:
    // both are right against the printed target.
    for (who, rows) in [("singular", &singular_answers), ("near-singular", &near_answers)] {
        let verdict = ik::grade(chain, &target, rows, &tolerance, true);
        assert!(verdict.pass, "{who}: {verdict:?}");
        assert_eq!(verdict.score, 1.0, "{who}");
        assert!(
            verdict.rows.iter().all(|r| r.valid && r.matched.is_some()),
            "{who}: {verdict:?}"
        );
    }
    // With a tolerance tighter than the rounding, the wrist branches are two answers again.
    let tight = Tolerance {
        position_m: 1e-6,
        rotation_rad: 1e-6,
        ..Tolerance::default()
    };
    assert_eq!(ik::reference(chain, &target, &tight).len(), near_answers.len());
}
