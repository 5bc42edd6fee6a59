//! Grading an inverse-kinematics answer: a list of joint vectors for one target.
//!
//! Each submitted row is judged by its own forward kinematics against the target, never by
//! comparing joint vectors, so a correct answer at a singular pose passes whatever free
//! angle it chose. Each valid row is then matched to a reference solution of the closed
//! form: the closed form is solved again seeded by the row (so at a singularity the free
//! angles follow the row), and the branch of the seeded solution nearest the row, modulo 2π,
//! names the reference it covers. Order and 2π turns do not matter.
//!
//! Without a closed form (a redundant arm, or a 6-joint chain outside every family) there is
//! no complete reference set: validity alone decides, and the verdict says so.

use nalgebra::IsometryMatrix3;

use super::Tolerance;
use crate::kinematics::geometry::{rotation_distance, wrap};
use crate::kinematics::ik::{self, BranchLabels, IkOptions, LimitsMode};
use crate::kinematics::{Chain, PreparedChain};

/// The verdict on one submitted row.
#[derive(Debug, Clone, PartialEq)]
pub struct RowVerdict {
    /// Its forward kinematics reproduces the target within the tolerance.
    pub valid: bool,
    /// Position error of its forward kinematics (m).
    pub position_error_m: f64,
    /// Rotation error of its forward kinematics (rad).
    pub rotation_error_rad: f64,
    /// Entries outside the URDF's position limits even with 2π turns (indices into `q`).
    pub outside_limits: Vec<usize>,
    /// The reference solution it covers (index into [`IkVerdict::reference`]), for a valid row
    /// when the reference is complete.
    pub matched: Option<usize>,
    /// An earlier row that covers the same reference solution.
    pub duplicate_of: Option<usize>,
}

/// A reference solution.
#[derive(Debug, Clone, PartialEq)]
pub struct Reference {
    /// Joint values (rad or m).
    pub q: Vec<f64>,
    /// Its branch, for families with branches.
    pub branch: Option<BranchLabels>,
}

/// The verdict on one IK answer.
#[derive(Debug, Clone, PartialEq)]
pub struct IkVerdict {
    /// Every row valid and, when all are required and the reference is complete, no
    /// reference solution missing.
    pub pass: bool,
    /// Per submitted row, in order.
    pub rows: Vec<RowVerdict>,
    /// The reference solutions (the closed form's, every branch, limits ignored); empty
    /// without a closed form.
    pub reference: Vec<Reference>,
    /// Whether `reference` is the complete solution set (a closed form applies).
    pub complete_reference: bool,
    /// The closed form's family, if one applies.
    pub family: Option<&'static str>,
    /// Reference solutions no valid row covers.
    pub missing: Vec<usize>,
    /// Rows that repeat a reference solution an earlier row covers.
    pub duplicates: Vec<usize>,
    /// Reference solutions covered / reference count (with a complete reference); valid rows
    /// / rows otherwise.
    pub score: f64,
    /// How the verdict was reached, in plain words.
    pub notes: Vec<String>,
}

/// Largest joint-wise difference, modulo 2π on rotational joints.
fn joint_distance(chain: &Chain, a: &[f64], b: &[f64]) -> f64 {
    a.iter()
        .zip(b)
        .zip(&chain.rotational)
        .map(|((x, y), &rotational)| if rotational { wrap(x - y).abs() } else { (x - y).abs() })
        .fold(0.0, f64::max)
}

/// The closed form's solutions for `target`, seeded by `seed`, limits ignored.
fn closed_form(chain: &PreparedChain, target: &IsometryMatrix3<f64>, seed: Option<&[f64]>) -> Vec<Reference> {
    chain
        .solve_ik(target, seed, LimitsMode::Flag, &IkOptions::default())
        .map(|answer| {
            answer
                .solutions
                .into_iter()
                .map(|s| Reference {
                    q: s.q,
                    branch: s.branch,
                })
                .collect()
        })
        .unwrap_or_default()
}

/// A valid row this close to a reference solution (rad or m, every joint) covers it without
/// further question; farther ones (at and near singular poses) are settled by a seeded
/// re-solve.
const SAME_BRANCH: f64 = 0.05;

/// The reference solution a valid `row` covers.
fn cover(chain: &PreparedChain, target: &IsometryMatrix3<f64>, reference: &[Reference], row: &[f64]) -> Option<usize> {
    let nearest = |set: &[Reference]| {
        set.iter()
            .enumerate()
            .map(|(i, r)| (i, joint_distance(chain, &r.q, row)))
            .min_by(|a, b| a.1.total_cmp(&b.1))
    };
    if let Some((i, distance)) = nearest(reference) {
        if distance <= SAME_BRANCH {
            return Some(i);
        }
    }
    let seeded = closed_form(chain, target, Some(row));
    let closest = &seeded[nearest(&seeded)?.0];
    match closest.branch {
        Some(branch) => reference.iter().position(|r| r.branch == Some(branch)),
        None => nearest(reference).map(|(i, _)| i),
    }
}

/// Grades `submitted` (rows of joint values, radians, lengths checked by the caller) as every
/// IK solution of `chain` for `target`. With `require_all`, a complete reference must be
/// covered in full to pass.
pub fn grade(
    chain: &PreparedChain,
    target: &IsometryMatrix3<f64>,
    submitted: &[Vec<f64>],
    tolerance: &Tolerance,
    require_all: bool,
) -> IkVerdict {
    let family = chain.ik().family();
    let complete_reference = family.is_some();
    let reference = if complete_reference {
        closed_form(chain, target, None)
    } else {
        Vec::new()
    };
    let mut rows: Vec<RowVerdict> = Vec::with_capacity(submitted.len());
    let mut covered_by: Vec<Option<usize>> = vec![None; reference.len()];
    let mut duplicates = Vec::new();
    for (r, q) in submitted.iter().enumerate() {
        let pose = chain.tip_pose(q);
        let position_error_m = (pose.translation.vector - target.translation.vector).norm();
        let rotation_error_rad = rotation_distance(&pose.rotation, &target.rotation);
        let valid = position_error_m <= tolerance.position_m && rotation_error_rad <= tolerance.rotation_rad;
        let matched = (valid && complete_reference)
            .then(|| cover(chain, target, &reference, q))
            .flatten();
        let duplicate_of = matched.and_then(|m| covered_by[m]);
        match (matched, duplicate_of) {
            (Some(_), Some(_)) => duplicates.push(r),
            (Some(m), None) => covered_by[m] = Some(r),
            _ => {}
        }
        rows.push(RowVerdict {
            valid,
            position_error_m,
            rotation_error_rad,
            outside_limits: ik::joints_outside_limits(chain, q),
            matched,
            duplicate_of,
        });
    }
    let missing: Vec<usize> = (0..reference.len()).filter(|&i| covered_by[i].is_none()).collect();
    let all_valid = rows.iter().all(|r| r.valid);
    let mut notes = Vec::new();
    let (score, pass) = if complete_reference {
        let covered = reference.len() - missing.len();
        if reference.is_empty() {
            // Rows that reach the target within the tolerance are right even where the exact
            // target is just out of reach (a rounded target at the edge of the workspace).
            let pass = submitted.is_empty() || all_valid;
            notes.push(if submitted.is_empty() || !all_valid {
                "the target is out of reach: the right answer is no solution at all".to_string()
            } else {
                "the target is just out of reach, but every row reaches it within the tolerance".to_string()
            });
            (if pass { 1.0 } else { 0.0 }, pass)
        } else {
            let score = covered as f64 / reference.len() as f64;
            let pass = all_valid && !submitted.is_empty() && (!require_all || missing.is_empty());
            (score, pass)
        }
    } else {
        notes.push(format!(
            "no closed form applies to this chain ({}), so there is no complete set of solutions to compare \
             with: validity alone decides (each row's forward kinematics against the target)",
            ik::degrees_of_freedom(chain.dof())
        ));
        let valid = rows.iter().filter(|r| r.valid).count();
        let score = if submitted.is_empty() {
            0.0
        } else {
            valid as f64 / submitted.len() as f64
        };
        (score, all_valid && !submitted.is_empty())
    };
    if complete_reference && !require_all && !missing.is_empty() {
        notes.push("\"require_all\": false: missing solutions lower the score but do not fail".to_string());
    }
    IkVerdict {
        pass,
        rows,
        reference,
        complete_reference,
        family,
        missing,
        duplicates,
        score,
        notes,
    }
}
