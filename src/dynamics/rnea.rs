//! The recursive Newton–Euler algorithm (RBDA §5.3): inverse dynamics in two sweeps.
//!
//! Down the bodies, each one's spatial velocity and acceleration from its parent's and its
//! joint's motion, with gravity entering as an upward acceleration of the base; then up,
//! each body's force (inertia times acceleration plus the velocity-product term) is
//! projected on its joint axis and passed to its parent.
//!
//! Every joint moves along its frame's local Z, so the motion subspace `S` is `(ẑ; 0)` for
//! a rotation and `(0; ẑ)` for a translation, and the products with it are read off
//! components rather than multiplied.

use nalgebra::{Matrix3, Vector3};

use super::{rate_source, step_transform, Data, Dynamics};
use crate::kinematics::chain::Motion;

/// A joint state: positions, and velocities and accelerations (`None`: zero).
#[derive(Debug, Clone, Copy)]
pub struct JointState<'a> {
    /// Joint values (rad or m), one per entry of the chain's `q`.
    pub q: &'a [f64],
    /// Joint velocities (rad/s or m/s).
    pub qd: Option<&'a [f64]>,
    /// Joint accelerations (rad/s² or m/s²).
    pub qdd: Option<&'a [f64]>,
}

/// One moving body's state in its own frame during a sweep.
#[derive(Debug, Clone, Copy)]
pub(crate) struct BodyState {
    /// Orientation of this frame in the parent's.
    pub rotation: Matrix3<f64>,
    /// Origin of this frame in the parent's.
    pub position: Vector3<f64>,
    /// Spatial velocity: angular, linear (at this frame's origin).
    pub w: Vector3<f64>,
    pub v: Vector3<f64>,
    /// Spatial acceleration (gravity included as an acceleration of the base).
    pub dw: Vector3<f64>,
    pub dv: Vector3<f64>,
    /// Spatial force transmitted by the joint: moment, force.
    pub n: Vector3<f64>,
    pub f: Vector3<f64>,
}

impl Default for BodyState {
    fn default() -> Self {
        BodyState {
            rotation: Matrix3::identity(),
            position: Vector3::zeros(),
            w: Vector3::zeros(),
            v: Vector3::zeros(),
            dw: Vector3::zeros(),
            dv: Vector3::zeros(),
            n: Vector3::zeros(),
            f: Vector3::zeros(),
        }
    }
}

/// `v × ẑ`.
#[inline(always)]
pub(super) fn cross_z(v: &Vector3<f64>) -> Vector3<f64> {
    Vector3::new(v.y, -v.x, 0.0)
}

/// `Rᵀ·v` without forming the transpose.
#[inline(always)]
fn tr_mul(r: &Matrix3<f64>, v: &Vector3<f64>) -> Vector3<f64> {
    r.tr_mul(v)
}

/// Each body's pose in its parent and spatial velocity at `q`, `qd` (the first sweep of
/// RNEA without accelerations; for energies).
pub(crate) fn forward_velocities(dynamics: &Dynamics, data: &mut Data, q: &[f64], qd: &[f64]) {
    for b in 0..dynamics.bodies() {
        let (step, parent) = dynamics.body(b);
        let t = step_transform(step, q);
        let (index, factor) = rate_source(&step.source);
        let rate = factor * qd[index];
        let (rotation, position) = (*t.rotation.matrix(), t.translation.vector);
        let (wp, vp) = match parent {
            Some(p) => (data.bodies[p].w, data.bodies[p].v),
            None => (Vector3::zeros(), Vector3::zeros()),
        };
        let mut w = tr_mul(&rotation, &wp);
        let mut v = tr_mul(&rotation, &(vp + wp.cross(&position)));
        match step.motion {
            Motion::Rotation => w.z += rate,
            Motion::Translation => v.z += rate,
        }
        let s = &mut data.bodies[b];
        (s.rotation, s.position, s.w, s.v) = (rotation, position, w, v);
    }
}

/// Inverse dynamics: `τ = M(q)·q̈ + C(q, q̇)·q̇ + g(q)`, written to `tau` (dim `q`).
///
/// The state is checked by the caller (lengths, finite values); the chain's own inertias,
/// the payload and gravity come from `dynamics`.
pub fn rnea(dynamics: &Dynamics, data: &mut Data, state: JointState, tau: &mut [f64]) {
    let JointState { q, qd, qdd } = state;
    let bodies = dynamics.bodies();
    let gravity = -dynamics.gravity;
    for b in 0..bodies {
        let (step, parent) = dynamics.body(b);
        let t = step_transform(step, q);
        let (index, factor) = rate_source(&step.source);
        let rate = qd.map_or(0.0, |qd| factor * qd[index]);
        let accel = qdd.map_or(0.0, |qdd| factor * qdd[index]);
        let (rotation, position) = (*t.rotation.matrix(), t.translation.vector);
        let (wp, vp, dwp, dvp) = match parent {
            Some(p) => {
                let s = &data.bodies[p];
                (s.w, s.v, s.dw, s.dv)
            }
            None => (Vector3::zeros(), Vector3::zeros(), Vector3::zeros(), gravity),
        };
        let mut w = tr_mul(&rotation, &wp);
        let mut v = tr_mul(&rotation, &(vp + wp.cross(&position)));
        let mut dw = tr_mul(&rotation, &dwp);
        let mut dv = tr_mul(&rotation, &(dvp + dwp.cross(&position)));
        match step.motion {
            Motion::Rotation => {
                w.z += rate;
                dw.z += accel;
                // v × S·q̇ with S = (ẑ; 0).
                dw += cross_z(&w) * rate;
                dv += cross_z(&v) * rate;
            }
            Motion::Translation => {
                v.z += rate;
                dv.z += accel;
                dv += cross_z(&w) * rate;
            }
        }
        // f = I·a + v ×* I·v.
        let i = dynamics.inertia(b, step);
        let h = &i.first_moment;
        let nv = i.rotational * w + h.cross(&v);
        let fv = v * i.mass - h.cross(&w);
        let n = i.rotational * dw + h.cross(&dv) + w.cross(&nv) + v.cross(&fv);
        let f = dv * i.mass - h.cross(&dw) + w.cross(&fv);
        data.bodies[b] = super::rnea::BodyState {
            rotation,
            position,
            w,
            v,
            dw,
            dv,
            n,
            f,
        };
    }
    tau.fill(0.0);
    for b in (0..bodies).rev() {
        let (step, parent) = dynamics.body(b);
        let s = data.bodies[b];
        let (index, factor) = rate_source(&step.source);
        tau[index] += factor
            * match step.motion {
                Motion::Rotation => s.n.z,
                Motion::Translation => s.f.z,
            };
        if let Some(p) = parent {
            let f = s.rotation * s.f;
            let n = s.rotation * s.n + s.position.cross(&f);
            let parent = &mut data.bodies[p];
            parent.f += f;
            parent.n += n;
        }
    }
}
