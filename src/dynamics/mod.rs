//! Rigid-body dynamics of a chain: inverse dynamics, gravity, the joint-space inertia
//! matrix, forward dynamics and energies.
//!
//! Names and structure follow Featherstone's *Rigid Body Dynamics Algorithms* (RBDA) and
//! Pinocchio: [`rnea`] is the recursive Newton–Euler algorithm, [`crba`] the
//! composite-rigid-body algorithm, [`aba`] the articulated-body algorithm, and
//! [`forward_dynamics`] takes ABA where it applies, else solves `M(q)·q̈ = τ − h(q, q̇)` by a
//! Cholesky factorisation of `M` ([`forward_dynamics_crba`]). As in Pinocchio, the model (a
//! [`Chain`] with the inertias it carries, precomputed when it is built; see
//! [`crate::kinematics::bodies`]) is
//! immutable and shared, and everything an algorithm writes lives in a [`Data`] the caller
//! owns and reuses, so a call allocates nothing.
//!
//! Conventions:
//! - Each moving step's frame is its joint frame rotated so the joint axis is local Z, moving
//!   with the joint; spatial vectors are `(angular; linear)` at that frame's origin, in its
//!   axes.
//! - Gravity is the acceleration of free fall in the chain's base frame (`[0, 0, −9.81]`
//!   for a robot standing on a Z-up floor); the base does not move.
//! - `τ` is N·m for rotational joints, N for prismatic ones; a mimic joint's torque adds to
//!   its leader's entry times its multiplier (virtual work), its inertia likewise to `M`.
//! - A [`Payload`] is a rigid body attached to the tip frame.

pub mod aba;
mod crba;
mod rnea;
#[cfg(test)]
mod tests;

use nalgebra::{DMatrix, IsometryMatrix3, Matrix3, Vector3};
use thiserror::Error;

pub use aba::aba;
pub use crba::crba;
pub use rnea::{rnea, JointState};

use crate::kinematics::chain::{Motion, Source, Step};
use crate::kinematics::Chain;
use crate::model::RigidBodyInertia;

/// Standard gravity in a Z-up base frame (m/s²).
pub const STANDARD_GRAVITY: [f64; 3] = [0.0, 0.0, -9.81];

/// Why a dynamics question has no answer.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum DynamicsError {
    /// `M(q)` is singular (to double precision): joint `index` of `q` is the first whose
    /// motion needs no torque that the joints before it do not already supply, so no torque
    /// determines its acceleration. `moves_nothing`: its own diagonal entry is zero (it moves
    /// no mass at all); otherwise it moves only as a combination of earlier joints does at
    /// this configuration (aligned axes around a massless link), or the inertias span more
    /// than 13 orders of magnitude.
    #[error("the joint-space inertia matrix is singular at joint {index}")]
    SingularMassMatrix { index: usize, moves_nothing: bool },
}

/// A rigid body carried by the tip: a tool, or the object in a gripper.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Payload {
    /// Mass (kg), >= 0.
    pub mass: f64,
    /// Centre of mass in the tip frame (m).
    pub com: Vector3<f64>,
    /// Rotational inertia about the centre of mass, in the tip frame's axes (kg·m²).
    pub inertia: Matrix3<f64>,
}

/// A chain's dynamics in one environment: its gravity and what its tip carries. Cheap to
/// build per request; the chain's own inertias were computed when it was built.
#[derive(Debug, Clone, Copy)]
pub struct Dynamics<'a> {
    /// The chain, with its inertias.
    pub chain: &'a Chain,
    /// Free-fall acceleration in the base frame (m/s²).
    pub gravity: Vector3<f64>,
    /// The payload, expressed in the last path step's moving frame.
    payload: Option<RigidBodyInertia>,
    /// No joint of the chain is a mimic, on its path or off it: [`aba`] applies.
    independent: bool,
}

impl<'a> Dynamics<'a> {
    /// The chain under `gravity` (base frame) with an optional `payload` on its tip.
    pub fn new(chain: &'a Chain, gravity: Vector3<f64>, payload: Option<&Payload>) -> Self {
        let payload = payload
            .filter(|_| !chain.steps.is_empty())
            .map(|p| RigidBodyInertia::from_com(p.mass, p.com, p.inertia).transformed(&chain.tail));
        let independent =
            chain.branches.is_empty() && chain.steps.iter().all(|s| matches!(s.source, Source::Independent(_)));
        Dynamics {
            chain,
            gravity,
            payload,
            independent,
        }
    }

    /// Number of moving bodies: path steps, then branches.
    #[inline]
    pub(crate) fn bodies(&self) -> usize {
        self.chain.steps.len() + self.chain.branches.len()
    }

    /// Body `b`'s step and its parent body (`None`: the base).
    #[inline]
    pub(crate) fn body(&self, b: usize) -> (&'a Step, Option<usize>) {
        let path = self.chain.steps.len();
        if b < path {
            (&self.chain.steps[b], b.checked_sub(1))
        } else {
            let branch = &self.chain.branches[b - path];
            (&branch.step, Some(branch.parent))
        }
    }

    /// The inertia body `b` carries, the payload included.
    #[inline]
    pub(crate) fn inertia(&self, b: usize, step: &Step) -> RigidBodyInertia {
        match self.payload {
            Some(p) if b + 1 == self.chain.steps.len() => step.inertia + p,
            _ => step.inertia,
        }
    }

    /// The mass the chain's joints move, the payload excluded (kg).
    pub fn moving_mass(&self) -> f64 {
        (0..self.bodies()).map(|b| self.body(b).0.inertia.mass).sum()
    }

    /// Number of moving bodies (path steps and branches), for cost estimates.
    pub fn body_count(&self) -> usize {
        self.bodies()
    }

    /// Whether any joint of the chain moves any mass (or rotational inertia).
    pub fn moves_mass(&self) -> bool {
        (0..self.bodies()).any(|b| {
            let (step, _) = self.body(b);
            !self.inertia(b, step).is_zero()
        })
    }
}

/// The entry of `q` a step follows and the factor on its rate: 1, or a mimic's multiplier.
#[inline]
pub(crate) fn rate_source(source: &Source) -> (usize, f64) {
    match *source {
        Source::Independent(i) => (i, 1.0),
        Source::Mimic { index, multiplier, .. } => (index, multiplier),
    }
}

/// The pose of a step's moving frame in its parent body's frame at `q`.
#[inline]
pub(crate) fn step_transform(step: &Step, q: &[f64]) -> IsometryMatrix3<f64> {
    let mut t = *step.pre;
    let value = step.source.value(q);
    match step.motion {
        Motion::Rotation => crate::kinematics::fk::rotate_z(&mut t, value),
        Motion::Translation => crate::kinematics::fk::translate_z(&mut t, value),
    }
    t
}

/// What the algorithms write, sized for one chain and reused across calls.
#[derive(Debug, Clone)]
pub struct Data {
    pub(crate) bodies: Vec<rnea::BodyState>,
    pub(crate) composite: Vec<RigidBodyInertia>,
    pub(crate) articulated: Vec<aba::ArticulatedBody>,
    /// Each body's pose in the base frame (for the potential energy).
    poses: Vec<IsometryMatrix3<f64>>,
    /// `M(q)` after [`crba`] (n×n, symmetric).
    pub mass_matrix: DMatrix<f64>,
    /// The upper Cholesky factor of `M` after [`forward_dynamics`].
    factor: DMatrix<f64>,
    rhs: Vec<f64>,
}

impl Data {
    /// Workspace for `chain`.
    pub fn new(chain: &Chain) -> Self {
        let bodies = chain.steps.len() + chain.branches.len();
        let n = chain.dof();
        Data {
            bodies: vec![rnea::BodyState::default(); bodies],
            composite: vec![RigidBodyInertia::zero(); bodies],
            articulated: vec![aba::ArticulatedBody::default(); bodies],
            poses: vec![IsometryMatrix3::identity(); bodies],
            mass_matrix: DMatrix::zeros(n, n),
            factor: DMatrix::zeros(n, n),
            rhs: vec![0.0; n],
        }
    }
}

/// The gravity torques `g(q)`: what holds the chain still at `q`.
pub fn gravity_torques(dynamics: &Dynamics, data: &mut Data, q: &[f64], tau: &mut [f64]) {
    rnea(dynamics, data, JointState { q, qd: None, qdd: None }, tau);
}

/// The nonlinear effects `h(q, q̇) = C(q, q̇)·q̇ + g(q)`: Coriolis, centrifugal and gravity
/// torques.
pub fn nonlinear_effects(dynamics: &Dynamics, data: &mut Data, q: &[f64], qd: &[f64], out: &mut [f64]) {
    rnea(
        dynamics,
        data,
        JointState {
            q,
            qd: Some(qd),
            qdd: None,
        },
        out,
    );
}

/// Forward dynamics: the joint accelerations `q̈` that `τ` produces at `(q, q̇)`, written to
/// `qdd`. By [`aba`] (O(n)) on a chain without mimic joints whose every joint moves mass
/// with the joints outboard of it free; otherwise, and for its diagnosis when ABA finds a
/// joint that moves (almost) nothing, by [`forward_dynamics_crba`].
///
/// Fails when `M(q)` is singular (a Cholesky pivot at most 1e-13 of the largest diagonal
/// entry): some joint moves no mass, or none that earlier joints do not already move.
pub fn forward_dynamics(
    dynamics: &Dynamics,
    data: &mut Data,
    q: &[f64],
    qd: &[f64],
    tau: &[f64],
    qdd: &mut [f64],
) -> Result<(), DynamicsError> {
    if aba::applies(dynamics) && aba::sweeps(dynamics, data, (q, qd, tau), qdd).is_ok() {
        return Ok(());
    }
    forward_dynamics_crba(dynamics, data, q, qd, tau, qdd)
}

/// Forward dynamics by the composite-rigid-body route: `h(q, q̇)` by [`rnea`], `M(q)` by
/// [`crba`], then `M(q)·q̈ = τ − h(q, q̇)` solved by Cholesky. Any chain, mimic joints
/// included. `qdd` receives the answer.
///
/// Fails when `M(q)` is singular (a pivot at most 1e-13 of the largest diagonal entry):
/// some joint moves no mass.
pub fn forward_dynamics_crba(
    dynamics: &Dynamics,
    data: &mut Data,
    q: &[f64],
    qd: &[f64],
    tau: &[f64],
    qdd: &mut [f64],
) -> Result<(), DynamicsError> {
    let n = dynamics.chain.dof();
    let mut rhs = std::mem::take(&mut data.rhs);
    nonlinear_effects(dynamics, data, q, qd, &mut rhs);
    for (r, t) in rhs.iter_mut().zip(tau) {
        *r = t - *r;
    }
    crba(dynamics, data, q);
    let result = cholesky_solve(&data.mass_matrix, &mut data.factor, &mut rhs);
    qdd[..n].copy_from_slice(&rhs);
    data.rhs = rhs;
    result
}

/// A pivot (of Cholesky, or ABA's `D`) at most this fraction of the largest is taken as
/// zero: `M(q)` is singular to double precision.
pub(crate) const SINGULAR_RATIO: f64 = 1e-13;

/// Whether `x` is nothing beside `largest` (or not a number, or everything is zero).
#[inline]
pub(crate) fn negligible(x: f64, largest: f64) -> bool {
    x.is_nan() || x <= largest * SINGULAR_RATIO || largest == 0.0
}

/// The largest diagonal entry of `m` (0 for an empty or non-positive one).
pub(crate) fn largest_diagonal(m: &DMatrix<f64>) -> f64 {
    (0..m.nrows()).map(|i| m[(i, i)]).fold(0.0f64, f64::max)
}

/// Solves `M·x = b` in place (`b` becomes `x`) through `M = Uᵀ·U`, `u` receiving the upper
/// factor `U = Lᵀ`: nalgebra stores columns contiguously, so column `j` of `U` (row `j` of
/// `L`) is one slice and every inner product below runs over contiguous memory.
fn cholesky_solve(m: &DMatrix<f64>, u: &mut DMatrix<f64>, b: &mut [f64]) -> Result<(), DynamicsError> {
    let n = m.nrows();
    let largest = largest_diagonal(m);
    let dot = |a: &[f64], b: &[f64]| a.iter().zip(b).map(|(x, y)| x * y).sum::<f64>();
    let us = u.as_mut_slice();
    for j in 0..n {
        let d = m[(j, j)] - {
            let column = &us[j * n..j * n + j];
            dot(column, column)
        };
        if negligible(d, largest) {
            return Err(DynamicsError::SingularMassMatrix {
                index: j,
                moves_nothing: negligible(m[(j, j)], largest),
            });
        }
        let d = d.sqrt();
        us[j * n + j] = d;
        for i in j + 1..n {
            // U[j][i] = (M[j][i] − Σₖ U[k][j]·U[k][i]) / U[j][j], k < j.
            let (left, right) = us.split_at_mut(i * n);
            let s = m[(j, i)] - dot(&left[j * n..j * n + j], &right[..j]);
            right[j] = s / d;
        }
    }
    // Uᵀ·y = b, then U·x = y.
    for i in 0..n {
        let s = b[i] - dot(&us[i * n..i * n + i], &b[..i]);
        b[i] = s / us[i * n + i];
    }
    for i in (0..n).rev() {
        let mut s = b[i];
        for k in i + 1..n {
            s -= us[k * n + i] * b[k];
        }
        b[i] = s / us[i * n + i];
    }
    Ok(())
}

/// Kinetic energy `½·q̇ᵀ·M(q)·q̇` (J), summed over the moving bodies.
pub fn kinetic_energy(dynamics: &Dynamics, data: &mut Data, q: &[f64], qd: &[f64]) -> f64 {
    rnea::forward_velocities(dynamics, data, q, qd);
    (0..dynamics.bodies())
        .map(|b| {
            let (step, _) = dynamics.body(b);
            let i = dynamics.inertia(b, step);
            let s = &data.bodies[b];
            let n = i.rotational * s.w + i.first_moment.cross(&s.v);
            let f = s.v * i.mass - i.first_moment.cross(&s.w);
            0.5 * (s.w.dot(&n) + s.v.dot(&f))
        })
        .sum()
}

/// Potential energy `−Σ m·gᵀ·c` (J) of the moving bodies, with `c` their centres of mass
/// in the base frame (zero at the base origin).
pub fn potential_energy(dynamics: &Dynamics, data: &mut Data, q: &[f64]) -> f64 {
    let poses = &mut data.poses;
    let mut energy = 0.0;
    for b in 0..dynamics.bodies() {
        let (step, parent) = dynamics.body(b);
        let local = step_transform(step, q);
        let pose = match parent {
            Some(p) => poses[p] * local,
            None => local,
        };
        let i = dynamics.inertia(b, step);
        let moment = pose.rotation * i.first_moment + pose.translation.vector * i.mass;
        energy -= dynamics.gravity.dot(&moment);
        poses[b] = pose;
    }
    energy
}
