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

use std::collections::HashMap;
use std::sync::Arc;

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
    /// without a closed form. Shared with the other answers to the same target.
    pub reference: Arc<[Reference]>,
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

/// Largest joint-wise difference, modulo 2π on rotational joints, or `None` once it exceeds
/// `bound` (the nearest so far, when searching).
fn joint_distance(chain: &Chain, a: &[f64], b: &[f64], bound: f64) -> Option<f64> {
    let mut largest = 0.0_f64;
    for ((x, y), &rotational) in a.iter().zip(b).zip(&chain.rotational) {
        let d = if rotational { wrap(x - y).abs() } else { (x - y).abs() };
        largest = largest.max(d);
        if largest > bound {
            return None;
        }
    }
    Some(largest)
}

/// The solution of `set` nearest `row` (joint-wise, modulo 2π) and its distance.
fn nearest(chain: &Chain, set: &[Reference], row: &[f64]) -> Option<(usize, f64)> {
    let mut best: Option<(usize, f64)> = None;
    for (i, r) in set.iter().enumerate() {
        let bound = best.map_or(f64::INFINITY, |(_, d)| d);
        if let Some(d) = joint_distance(chain, &r.q, row, bound) {
            if best.is_none_or(|(_, b)| d < b) {
                best = Some((i, d));
            }
        }
    }
    best
}

/// The closed form's solutions for `target`, seeded by `seed`, limits ignored.
fn closed_form(
    chain: &PreparedChain,
    target: &IsometryMatrix3<f64>,
    seed: Option<&[f64]>,
    options: &IkOptions,
) -> Vec<Reference> {
    chain
        .solve_ik(target, seed, LimitsMode::Flag, options)
        .map(|answer| {
            answer
                .solutions
                .into_iter()
                .map(|s| Reference {
                    q: s.q.into_vec(),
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
fn cover(
    chain: &PreparedChain,
    target: &IsometryMatrix3<f64>,
    reference: &[Reference],
    row: &[f64],
    options: &IkOptions,
) -> Option<usize> {
    let direct = nearest(chain, reference, row);
    if let Some((i, distance)) = direct {
        if distance <= SAME_BRANCH {
            return Some(i);
        }
    }
    let seeded = closed_form(chain, target, Some(row), options);
    let closest = &seeded[nearest(chain, &seeded, row)?.0];
    match closest.branch {
        Some(branch) => reference.iter().position(|r| r.branch == Some(branch)),
        None => direct.map(|(i, _)| i),
    }
}

/// The closed form's options for grading at `tolerance`: wrist roots closer than the rotation
/// tolerance are one solution, and a solution counts when it reproduces the target within the
/// tolerance. A target within the tolerance of a wrist singularity (a singular pose written
/// to 4 decimals) then has the singular pose's solutions, whichever side of it the rounding
/// fell: the two wrist branches that nearly meet are one answer to a student, not two.
pub fn options(tolerance: &Tolerance) -> IkOptions {
    let mut options = IkOptions::default();
    let rotation = tolerance.rotation_rad.min(0.1);
    options.tolerances.wrist_snap = options.tolerances.wrist_snap.max(rotation);
    options.max_residual = options.max_residual.max(tolerance.position_m.min(rotation));
    options
}

/// The reference solutions for `target` at `tolerance` (see [`options`]): the closed
/// form's, every branch, limits ignored; empty without a closed form.
pub fn reference(chain: &PreparedChain, target: &IsometryMatrix3<f64>, tolerance: &Tolerance) -> Arc<[Reference]> {
    if chain.ik().family().is_some() {
        closed_form(chain, target, None, &options(tolerance)).into()
    } else {
        Arc::from([])
    }
}

/// Reference solutions already solved, by target, for a batch whose answers share targets
/// (every student answering the same exercises). Holds at most `capacity` targets; beyond
/// that, targets are solved each time.
#[derive(Debug)]
pub struct ReferenceCache {
    solved: HashMap<[u64; 12], Arc<[Reference]>>,
    capacity: usize,
}

impl ReferenceCache {
    /// An empty cache for up to `capacity` targets.
    pub fn new(capacity: usize) -> Self {
        ReferenceCache {
            solved: HashMap::new(),
            capacity,
        }
    }

    /// The reference solutions for `target` on `chain` at `tolerance` (the same chain and
    /// tolerance on every call).
    pub fn get(
        &mut self,
        chain: &PreparedChain,
        target: &IsometryMatrix3<f64>,
        tolerance: &Tolerance,
    ) -> Arc<[Reference]> {
        // The exact bits: targets given the same way parse to the same pose.
        let r = target.rotation.matrix();
        let t = target.translation.vector;
        let key: [u64; 12] = std::array::from_fn(|k| if k < 9 { r[k] } else { t[k - 9] }.to_bits());
        if let Some(found) = self.solved.get(&key) {
            return found.clone();
        }
        let solved = reference(chain, target, tolerance);
        if self.solved.len() < self.capacity {
            self.solved.insert(key, solved.clone());
        }
        solved
    }
}

/// Whether `q` reaches `target` within the tolerance.
fn reaches(chain: &Chain, target: &IsometryMatrix3<f64>, q: &[f64], tolerance: &Tolerance) -> bool {
    let pose = chain.tip_pose(q);
    (pose.translation.vector - target.translation.vector).norm() <= tolerance.position_m
        && rotation_distance(&pose.rotation, &target.rotation) <= tolerance.rotation_rad
}

/// `q` with its rotational joints' values read as degrees.
fn as_degrees(chain: &Chain, q: &[f64]) -> Vec<f64> {
    q.iter()
        .zip(&chain.rotational)
        .map(|(&v, &rotational)| if rotational { v.to_radians() } else { v })
        .collect()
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
    grade_against(
        chain,
        target,
        reference(chain, target, tolerance),
        submitted,
        tolerance,
        require_all,
    )
}

/// [`grade`] with the reference solutions already solved (by [`reference`] for this
/// `target`, or a [`ReferenceCache`]).
pub fn grade_against(
    chain: &PreparedChain,
    target: &IsometryMatrix3<f64>,
    reference: Arc<[Reference]>,
    submitted: &[Vec<f64>],
    tolerance: &Tolerance,
    require_all: bool,
) -> IkVerdict {
    let family = chain.ik().family();
    let complete_reference = family.is_some();
    let solve_options = options(tolerance);
    let mut rows: Vec<RowVerdict> = Vec::with_capacity(submitted.len());
    let mut covered_by: Vec<Option<usize>> = vec![None; reference.len()];
    let mut duplicates = Vec::new();
    for (r, q) in submitted.iter().enumerate() {
        let pose = chain.tip_pose(q);
        let position_error_m = (pose.translation.vector - target.translation.vector).norm();
        let rotation_error_rad = rotation_distance(&pose.rotation, &target.rotation);
        let valid = position_error_m <= tolerance.position_m && rotation_error_rad <= tolerance.rotation_rad;
        let matched = (valid && complete_reference)
            .then(|| cover(chain, target, &reference, q, &solve_options))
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
    // The commonest slip: angles in degrees. An invalid row that reaches the target once its
    // angles are read as degrees is named.
    let in_degrees: Vec<usize> = (0..rows.len())
        .filter(|&r| !rows[r].valid && reaches(chain, target, &as_degrees(chain, &submitted[r]), tolerance))
        .collect();
    if !in_degrees.is_empty() {
        notes.push(format!(
            "{} {} {} the target once {} angles are read as degrees (× π/180): were they in degrees?",
            if in_degrees.len() == 1 { "row" } else { "rows" },
            in_degrees.iter().map(usize::to_string).collect::<Vec<_>>().join(", "),
            if in_degrees.len() == 1 { "reaches" } else { "reach" },
            if in_degrees.len() == 1 { "its" } else { "their" }
        ));
    }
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
