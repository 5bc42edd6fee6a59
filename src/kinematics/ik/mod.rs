//! Inverse kinematics: every solution of `T_base_tip(q) = target`.
//!
//! [`Solver::detect`] chooses a chain's solver from its geometry alone (never from names):
//! the closed-form [`three_parallel`] solver when axes 2 ∥ 3 ∥ 4 and axes 5 and 6 intersect,
//! the closed-form [`spherical_wrist`] solver when axes 4, 5 and 6 meet in a point, else none
//! (with the reason; the [`numeric`] solver then applies). The choice is cached beside the chain
//! ([`super::PreparedChain`]), not in it. [`solve`] returns every branch with its quality
//! (branch labels, singularity, residual, limits) and says why each absent branch is absent;
//! an empty answer is data, not an error.
//!
//! Branch labels and singularity kinds belong to the family that defines them; here they
//! are generic: a branch is a list of `(label, value)` pairs, a singularity a name.

pub mod branches;
pub mod numeric;
pub mod spherical_wrist;
pub mod subproblems;
pub mod three_parallel;

use std::f64::consts::TAU;
use std::fmt::Write as _;

use nalgebra::{IsometryMatrix3, Matrix3, Matrix4, Quaternion, Rotation3, Translation3, UnitQuaternion, Vector3};
pub use smallvec::SmallVec;

use super::chain::{Chain, Motion};
use super::fk::SharedSteps;
use super::geometry::{rotation_distance, wrap};
use super::KinematicsError;
use branches::{Choices, LabelTable, Solutions};
use spherical_wrist::SphericalWrist;
use subproblems::RootTolerances;
use three_parallel::{SolveTolerances, ThreeParallel};

/// A solution's branch as its family names it: `(label, value)` pairs in the family's order,
/// e.g. `[("shoulder", "front"), ("wrist", "positive"), ("elbow", "positive")]`.
pub type BranchLabels = &'static [(&'static str, &'static str)];

/// The branch labels of every closed-form family: every [`BranchLabels`] a solver gives is
/// a row of one of these.
pub static FAMILY_BRANCH_LABELS: [&LabelTable; 2] = [&three_parallel::BRANCH_LABELS, &spherical_wrist::BRANCH_LABELS];

/// The IK solver of a chain, chosen from its geometry.
#[derive(Debug, Clone)]
pub enum Solver {
    /// Closed form for axes 2 ∥ 3 ∥ 4 with axes 5 and 6 intersecting.
    ThreeParallel(Box<ThreeParallel>),
    /// Closed form for axes 4, 5 and 6 meeting in a point.
    SphericalWrist(Box<SphericalWrist>),
    /// No analytic solver applies; the reason says which test failed and by how much.
    None { reason: String },
}

impl Solver {
    /// Upper bound of a solver's size in bytes, for cache weights.
    pub const MAX_SIZE_BYTES: usize = std::mem::size_of::<Solver>()
        + if std::mem::size_of::<ThreeParallel>() > std::mem::size_of::<SphericalWrist>() {
            std::mem::size_of::<ThreeParallel>()
        } else {
            std::mem::size_of::<SphericalWrist>()
        }
        + 512;

    /// Picks the solver for `chain`: the UR family's first, then the spherical wrist's.
    pub fn detect(chain: &Chain, tolerances: &three_parallel::DetectTolerances) -> Solver {
        let (axes, m) = match zero_axes(chain) {
            Err(reason) => return Solver::None { reason },
            Ok(zero) => zero,
        };
        let not_three_parallel = match ThreeParallel::detect(&axes, &m, tolerances) {
            Ok(solver) => return Solver::ThreeParallel(Box::new(solver)),
            Err(reason) => reason,
        };
        match SphericalWrist::detect(&axes, &m, tolerances) {
            Ok(solver) => Solver::SphericalWrist(Box::new(solver)),
            Err(not_spherical) => Solver::None {
                reason: format!("not a UR-style arm: {not_three_parallel}; not a spherical-wrist arm: {not_spherical}"),
            },
        }
    }

    /// `("analytic", family)` when a closed form applies, else why not.
    pub fn method_and_family(&self) -> Result<(&'static str, &'static str), KinematicsError> {
        match self {
            Solver::ThreeParallel(_) => Ok(("analytic", three_parallel::FAMILY)),
            Solver::SphericalWrist(solver) => Ok(("analytic", solver.family())),
            Solver::None { reason } => Err(Solver::unavailable(reason)),
        }
    }

    /// `"analytic"` when a closed form applies.
    pub fn method(&self) -> Option<&'static str> {
        self.method_and_family().ok().map(|(method, _)| method)
    }

    /// The geometry family's name.
    pub fn family(&self) -> Option<&'static str> {
        self.method_and_family().ok().map(|(_, family)| family)
    }

    fn unavailable(reason: &str) -> KinematicsError {
        KinematicsError::NoAnalyticSolver {
            reason: reason.to_string(),
            alternatives: Vec::new(),
        }
    }
}

/// "1 degree of freedom", "7 degrees of freedom".
pub fn degrees_of_freedom(n: usize) -> String {
    if n == 1 {
        "1 degree of freedom".into()
    } else {
        format!("{n} degrees of freedom")
    }
}

/// Unit axis `h_i` and a point `p_i` on it for each of six joints (base frame, q = 0).
pub type ZeroAxes = [(Vector3<f64>, Vector3<f64>); 6];

/// Axes `h_i` and points `p_i` of the chain's joints at q = 0 in the base frame, and the tip's zero
/// pose, for a chain of six independent rotational joints.
pub fn zero_axes(chain: &Chain) -> Result<(ZeroAxes, IsometryMatrix3<f64>), String> {
    if chain.dof() != 6 {
        return Err(format!(
            "the chain has {}; the closed forms need 6 revolute joints",
            degrees_of_freedom(chain.dof())
        ));
    }
    if chain.steps.len() != 6 {
        return Err("the chain has mimic joints; the closed forms need 6 independent revolute joints".into());
    }
    if let Some(i) = chain.steps.iter().position(|s| s.motion != Motion::Rotation) {
        return Err(format!(
            "joint {} of the chain is prismatic; the closed forms need 6 revolute joints",
            i + 1
        ));
    }
    let mut frame = IsometryMatrix3::identity();
    let mut axes = [(Vector3::zeros(), Vector3::zeros()); 6];
    for (axis, step) in axes.iter_mut().zip(&chain.steps) {
        frame *= *step.pre;
        *axis = (frame.rotation * Vector3::z(), frame.translation.vector);
    }
    Ok((axes, frame * *chain.tail))
}

/// Where zero-configuration axes `i` and `j` (1-based) meet, and how far apart they pass; the
/// error says they are parallel or miss each other by more than `tolerance_m`.
pub fn meeting_point(axes: &ZeroAxes, i: usize, j: usize, tolerance_m: f64) -> Result<(Vector3<f64>, f64), String> {
    let ((hi, pi), (hj, pj)) = (axes[i - 1], axes[j - 1]);
    if super::geometry::line_angle(&hi, &hj) < 1e-6 {
        return Err(format!("axes {i} and {j} are parallel, so they do not intersect"));
    }
    let (on_i, on_j) = super::geometry::closest_points(&pi, &hi, &pj, &hj);
    let distance = (on_i - on_j).norm();
    if distance > tolerance_m {
        return Err(format!(
            "axes {i} and {j} do not intersect (they pass {distance:.3e} m apart; tolerance {tolerance_m:.0e} m)"
        ));
    }
    Ok(((on_i + on_j) * 0.5, distance))
}

/// What to do with solutions outside the URDF's position limits.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum LimitsMode {
    /// Return them, flagged `within_limits: false`.
    #[default]
    Flag,
    /// Drop them; the others are moved by 2π into the limits where needed.
    Enforce,
}

/// Tolerances and switches of [`solve`], with documented defaults.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct IkOptions {
    /// Of the closed-form solver.
    pub tolerances: SolveTolerances,
    /// Compute each solution's residual by forward kinematics.
    pub residual: bool,
    /// Solutions whose residual exceeds this (m or rad) are dropped: every returned
    /// solution reproduces its target.
    pub max_residual: f64,
}

impl Default for IkOptions {
    fn default() -> Self {
        IkOptions {
            tolerances: SolveTolerances {
                roots: RootTolerances {
                    clamp: 1e-9,
                    snap: 1e-13,
                    degenerate: 1e-9,
                },
                wrist_snap: 1e-12,
                singular: 1e-9,
            },
            residual: true,
            max_residual: 1e-6,
        }
    }
}

/// How far the FK of a solution is from the target.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Residual {
    /// Distance between the positions (m).
    pub position_m: f64,
    /// Angle of the rotation between the orientations (rad).
    pub rotation_rad: f64,
}

/// Joint values of one solution: inline up to eight joints (every closed-form family and
/// most arms), so that an answer of those costs no allocation.
pub type JointVector = SmallVec<[f64; 8]>;

/// One IK solution.
#[derive(Debug, Clone, PartialEq)]
pub struct IkSolution {
    /// Joint values, base to tip (rad).
    pub q: JointVector,
    /// The branch, for families that have branches.
    pub branch: Option<BranchLabels>,
    /// Whether `q` (up to multiples of 2π per joint) is within the URDF's position limits.
    pub within_limits: bool,
    /// The kind of singularity (family-defined, e.g. `"wrist"`), if the solution is singular.
    pub singular: Option<&'static str>,
    /// `None` when not computed.
    pub residual: Option<Residual>,
}

/// A branch of the family's full set that this answer lacks, and why.
#[derive(Debug, Clone, PartialEq)]
pub struct MissingBranch {
    pub branch: BranchLabels,
    /// Plain words with the numbers behind them.
    pub reason: String,
    /// When the branch was dropped by [`LimitsMode::Enforce`]: the first joint outside.
    pub outside_limits: Option<OutsideLimits>,
}

/// A joint value outside its limits even with 2π turns.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct OutsideLimits {
    /// Index in `q`.
    pub index: usize,
    /// The value (rad or m).
    pub value: f64,
    pub lower: f64,
    pub upper: f64,
}

/// All solutions for one target; `reason` says why there are none, `missing` why each
/// absent branch is absent.
#[derive(Debug, Clone, PartialEq)]
pub struct IkAnswer {
    /// Inline up to the eight of a closed-form family.
    pub solutions: SmallVec<[IkSolution; 8]>,
    pub reason: Option<String>,
    pub missing: Vec<MissingBranch>,
}

/// Largest deviation of `RᵀR` from the identity accepted in a target.
pub const ORTHONORMAL_TOLERANCE: f64 = 1e-3;

/// A target pose from a 4×4 homogeneous matrix: the bottom row must be `[0 0 0 1]` and the
/// rotation orthonormal within [`ORTHONORMAL_TOLERANCE`] (it is then projected onto the
/// nearest rotation), else the error names the defect.
pub fn target_from_matrix(m: &Matrix4<f64>) -> Result<IsometryMatrix3<f64>, KinematicsError> {
    if m.iter().any(|v| !v.is_finite()) {
        return Err(KinematicsError::InvalidTarget(
            "the target has a non-finite number".into(),
        ));
    }
    let bottom = [m[(3, 0)], m[(3, 1)], m[(3, 2)], m[(3, 3)]];
    let is_unit_row = |v: [f64; 4]| (v[0].abs() + v[1].abs() + v[2].abs() + (v[3] - 1.0).abs()) <= 1e-9;
    if !is_unit_row(bottom) {
        let last_column = [m[(0, 3)], m[(1, 3)], m[(2, 3)], m[(3, 3)]];
        let hint = if is_unit_row(last_column) {
            "; this looks transposed: rows are rows (the translation goes in the last column, \
             the bottom row is [0, 0, 0, 1])"
        } else {
            ""
        };
        return Err(KinematicsError::InvalidTarget(format!(
            "the bottom row must be [0, 0, 0, 1], got {bottom:?}{hint}"
        )));
    }
    let rotation = nearest_rotation(&m.fixed_view::<3, 3>(0, 0).into_owned())?;
    Ok(IsometryMatrix3::from_parts(
        Translation3::new(m[(0, 3)], m[(1, 3)], m[(2, 3)]),
        rotation,
    ))
}

/// A target pose from a position and a quaternion `(w, x, y, z)` whose norm is within
/// [`ORTHONORMAL_TOLERANCE`] of 1 (it is then normalised).
pub fn target_from_quaternion(position: [f64; 3], wxyz: [f64; 4]) -> Result<IsometryMatrix3<f64>, KinematicsError> {
    let [w, x, y, z] = wxyz;
    let quaternion = Quaternion::new(w, x, y, z);
    let norm = quaternion.norm();
    if !norm.is_finite() || (norm - 1.0).abs() > ORTHONORMAL_TOLERANCE {
        return Err(KinematicsError::InvalidTarget(format!(
            "the quaternion's norm is {norm:.6}, not 1 (tolerance {ORTHONORMAL_TOLERANCE:.0e})"
        )));
    }
    let rotation = UnitQuaternion::new_normalize(quaternion).to_rotation_matrix();
    Ok(IsometryMatrix3::from_parts(Translation3::from(position), rotation))
}

/// A target pose from a position and `[roll, pitch, yaw]` (`R = Rz(yaw)·Ry(pitch)·Rx(roll)`).
pub fn target_from_rpy(position: [f64; 3], rpy: [f64; 3]) -> IsometryMatrix3<f64> {
    let [roll, pitch, yaw] = rpy;
    IsometryMatrix3::from_parts(
        Translation3::from(position),
        Rotation3::from_euler_angles(roll, pitch, yaw),
    )
}

/// The rotation nearest to `r` (its orthogonal polar factor, the `U·Vᵀ` of its SVD), when `r`
/// is orthonormal within [`ORTHONORMAL_TOLERANCE`].
pub fn nearest_rotation(r: &Matrix3<f64>) -> Result<Rotation3<f64>, KinematicsError> {
    if r.iter().any(|v| !v.is_finite()) {
        return Err(KinematicsError::InvalidTarget(
            "the rotation has a non-finite number".into(),
        ));
    }
    let defect = (r.transpose() * r - Matrix3::identity()).abs().max();
    if defect > ORTHONORMAL_TOLERANCE {
        return Err(KinematicsError::InvalidTarget(format!(
            "the rotation is not orthonormal: RᵀR differs from the identity by {defect:.2e} (tolerance {ORTHONORMAL_TOLERANCE:.0e})"
        )));
    }
    if r.determinant() <= 0.0 {
        return Err(KinematicsError::InvalidTarget(
            "the rotation is a reflection (determinant < 0)".into(),
        ));
    }
    if defect == 0.0 {
        return Ok(Rotation3::from_matrix_unchecked(*r));
    }
    polar_factor(r)
        .map(Rotation3::from_matrix_unchecked)
        .ok_or_else(|| KinematicsError::InvalidTarget("the rotation could not be projected".into()))
}

/// The orthogonal polar factor of a nonsingular `r` by Newton's iteration `X ← (X + X⁻ᵀ)/2`
/// (Higham, *Functions of Matrices*, §8.3): it converges quadratically, so a matrix within
/// 1e-3 of orthonormal takes three or four steps of a closed-form 3×3 inverse, a fraction of
/// an SVD's cost.
fn polar_factor(r: &Matrix3<f64>) -> Option<Matrix3<f64>> {
    let mut x = *r;
    for _ in 0..32 {
        let next = (x + x.try_inverse()?.transpose()) * 0.5;
        let step = (next - x).abs().max();
        x = next;
        // Quadratic convergence: a step this small leaves an error of about half its square,
        // below rounding.
        if step <= 1e-9 {
            return Some(x);
        }
    }
    None
}

/// The entries of `q` outside their joint's limits, even with 2π turns for rotational joints.
pub fn joints_outside_limits(chain: &Chain, q: &[f64]) -> Vec<usize> {
    (0..q.len().min(chain.limits.len()))
        .filter(|&i| {
            let limits = chain.limits[i];
            let turned_within = chain.rotational[i] && limits.and_then(|l| equivalent_within(l, q[i])).is_some();
            !(within(limits, q[i]) || turned_within)
        })
        .collect()
}

fn within(limits: Option<(f64, f64)>, value: f64) -> bool {
    limits.is_none_or(|(lower, upper)| lower <= value && value <= upper)
}

/// The 2π-equivalent of `value` within `limits` nearest to `value` (which is outside them),
/// if there is one.
fn equivalent_within(limits: (f64, f64), value: f64) -> Option<f64> {
    let (lower, upper) = limits;
    let candidate = if value < lower {
        value + TAU * ((lower - value) / TAU).ceil()
    } else {
        value - TAU * ((value - upper) / TAU).ceil()
    };
    within(Some(limits), candidate).then_some(candidate)
}

/// Checks that a seed has one finite value per degree of freedom of `chain`.
pub fn check_seed(chain: &Chain, seed: &[f64]) -> Result<(), KinematicsError> {
    chain.check_q(seed).map_err(|e| match e {
        KinematicsError::DimensionMismatch { expected, got } => KinematicsError::SeedMismatch { expected, got },
        other => other,
    })
}

/// Every solution of `chain` for `target` (the tip pose in the base frame), by `solver`
/// (the chain's own, from [`Solver::detect`]).
///
/// `seed` (dim [`Chain::dof`]) moves each angle by multiples of 2π toward it where the
/// joint's limits allow, and gives the free joints at singularities their values (0
/// without a seed). Branches of the family's full set that are absent are listed in
/// [`IkAnswer::missing`] with the reason.
pub fn solve(
    chain: &Chain,
    solver: &Solver,
    target: &IsometryMatrix3<f64>,
    seed: Option<&[f64]>,
    limits: LimitsMode,
    options: &IkOptions,
) -> Result<IkAnswer, KinematicsError> {
    if let Some(seed) = seed {
        check_seed(chain, seed)?;
    }
    let tol = &options.tolerances;
    match solver {
        Solver::ThreeParallel(solver) => {
            let (free_q1, free_q6) = seed.map_or((0.0, 0.0), |s| (wrap(s[0]), wrap(s[5])));
            let raw = solver.solve(target, free_q1, free_q6, tol);
            Ok(finish(
                chain,
                &raw,
                &three_parallel::BRANCH_LABELS,
                target,
                seed,
                limits,
                options,
            ))
        }
        Solver::SphericalWrist(solver) => {
            let raw = solver.solve(target, seed, tol);
            Ok(finish(
                chain,
                &raw,
                &spherical_wrist::BRANCH_LABELS,
                target,
                seed,
                limits,
                options,
            ))
        }
        Solver::None { reason } => Err(Solver::unavailable(reason)),
    }
}

/// Room for an absent branch's reason: the longest take about 150 bytes.
const REASON_CAPACITY: usize = 192;

/// A closed-form family's raw solutions made into an answer: turns toward the seed, limits,
/// residuals, and the reasons of absent branches.
fn finish<A: Copy + PartialEq + std::fmt::Display>(
    chain: &Chain,
    raw: &Solutions<A>,
    labels: &'static LabelTable,
    target: &IsometryMatrix3<f64>,
    seed: Option<&[f64]>,
    limits: LimitsMode,
    options: &IkOptions,
) -> IkAnswer {
    let mut solutions = SmallVec::new();
    let mut missing: Vec<(usize, MissingBranch)> = Vec::new();
    let mut shared = SharedSteps::new();
    for s in raw.as_slice() {
        let mut q = JointVector::from_slice(&s.q);
        let mut within_limits = true;
        let mut outside = None;
        for (i, value) in q.iter_mut().enumerate() {
            let joint_limits = chain.limits[i];
            if let Some(seed) = seed {
                let toward = *value + TAU * ((seed[i] - *value) / TAU).round();
                if within(joint_limits, toward) {
                    *value = toward;
                }
            }
            if !within(joint_limits, *value) {
                match joint_limits.and_then(|l| equivalent_within(l, *value)) {
                    Some(inside) if limits == LimitsMode::Enforce => *value = inside,
                    Some(_) => {}
                    None => {
                        within_limits = false;
                        if outside.is_none() {
                            outside = joint_limits.map(|l| (i, *value, l));
                        }
                    }
                }
            }
        }
        let index = s.branch.index();
        let branch: BranchLabels = &labels[index];
        if let (Some((i, value, (lower, upper))), LimitsMode::Enforce) = (outside, limits) {
            missing.push((
                index,
                MissingBranch {
                    branch,
                    reason: format!(
                        "outside the joint limits: q[{i}] would be {value:.6}, outside [{lower}, {upper}] even with 2π turns"
                    ),
                    outside_limits: Some(OutsideLimits {
                        index: i,
                        value,
                        lower,
                        upper,
                    }),
                },
            ));
            continue;
        }
        let residual = if options.residual {
            let pose = chain.tip_pose_sharing(&q, &mut shared);
            let residual = Residual {
                position_m: (pose.translation.vector - target.translation.vector).norm(),
                rotation_rad: rotation_distance(&pose.rotation, &target.rotation),
            };
            if !(residual.position_m <= options.max_residual && residual.rotation_rad <= options.max_residual) {
                missing.push((
                    index,
                    MissingBranch {
                        branch,
                        reason: format!(
                            "the candidate did not reproduce the target (off by {:.2e} m, {:.2e} rad; tolerance {:.0e})",
                            residual.position_m, residual.rotation_rad, options.max_residual
                        ),
                        outside_limits: None,
                    },
                ));
                continue;
            }
            Some(residual)
        } else {
            None
        };
        solutions.push(IkSolution {
            q,
            branch: Some(branch),
            within_limits,
            singular: s.singular.map(|k| k.as_str()),
            residual,
        });
    }
    // Absent branches often share one reason (a shoulder out of reach takes its four), and
    // formatting one with its numbers costs about twenty times a copy: the last one is kept.
    let mut last_reason: Option<(A, &str)> = None;
    for (choices, absence) in raw.absent() {
        let index = Choices::index(choices);
        let reason = match last_reason {
            Some((last, reason)) if last == absence => reason.to_owned(),
            _ => {
                // A reason takes 80 to 150 bytes, which `to_string` reaches by growing its
                // string three or four times.
                let mut text = String::with_capacity(REASON_CAPACITY);
                // Writing to a String cannot fail.
                let _ = write!(text, "{absence}");
                text
            }
        };
        missing.push((
            index,
            MissingBranch {
                branch: &labels[index],
                reason,
                outside_limits: None,
            },
        ));
        last_reason = missing.last().map(|(_, m)| (absence, m.reason.as_str()));
    }
    missing.sort_by_key(|(index, _)| *index);
    let reason = solutions.is_empty().then(|| match raw.unreachable() {
        Some(absence) => absence.to_string(),
        None if limits == LimitsMode::Enforce => "every solution is outside the joint limits".to_string(),
        None => "no solution reproduces the target within tolerance".to_string(),
    });
    IkAnswer {
        solutions,
        reason,
        missing: missing.into_iter().map(|(_, m)| m).collect(),
    }
}

#[cfg(test)]
mod tests;
