//! The composite-rigid-body algorithm (RBDA §6.2): the joint-space inertia matrix `M(q)`.
//!
//! Up the bodies, each one's composite inertia (itself and everything it carries) is
//! added to its parent's; then for each body the force its composite needs for a unit
//! acceleration of its joint, `F = I_c·S`, is carried up through its ancestors, and each
//! ancestor's projection `Sⱼᵀ·F` is an entry of `M`.

use nalgebra::Vector3;

use super::{rate_source, step_transform, Data, Dynamics};
use crate::kinematics::chain::Motion;
use crate::model::RigidBodyInertia;

/// `I·S` for a unit rate along local Z: (moment, force).
#[inline(always)]
fn unit_force(i: &RigidBodyInertia, motion: Motion) -> (Vector3<f64>, Vector3<f64>) {
    let h = &i.first_moment;
    match motion {
        // I·(ẑ; 0) = (Ī·ẑ; −h × ẑ).
        Motion::Rotation => (i.rotational.column(2).into_owned(), Vector3::new(-h.y, h.x, 0.0)),
        // I·(0; ẑ) = (h × ẑ; m·ẑ).
        Motion::Translation => (Vector3::new(h.y, -h.x, 0.0), Vector3::new(0.0, 0.0, i.mass)),
    }
}

/// `Sᵀ·F` for a force `(n; f)` in the joint's frame.
#[inline(always)]
fn project(motion: Motion, n: &Vector3<f64>, f: &Vector3<f64>) -> f64 {
    match motion {
        Motion::Rotation => n.z,
        Motion::Translation => f.z,
    }
}

/// `M(q)`, written to `data.mass_matrix` (n×n, symmetric positive semi-definite).
pub fn crba(dynamics: &Dynamics, data: &mut Data, q: &[f64]) {
    let bodies = dynamics.bodies();
    for b in 0..bodies {
        let (step, _) = dynamics.body(b);
        let t = step_transform(step, q);
        let s = &mut data.bodies[b];
        (s.rotation, s.position) = (*t.rotation.matrix(), t.translation.vector);
        data.composite[b] = dynamics.inertia(b, step);
    }
    for b in (0..bodies).rev() {
        if let (_, Some(p)) = dynamics.body(b) {
            let s = &data.bodies[b];
            let pose = nalgebra::IsometryMatrix3::from_parts(
                s.position.into(),
                nalgebra::Rotation3::from_matrix_unchecked(s.rotation),
            );
            let carried = data.composite[b].transformed(&pose);
            data.composite[p] += carried;
        }
    }
    let m = &mut data.mass_matrix;
    m.fill(0.0);
    for b in 0..bodies {
        let (step, mut parent) = dynamics.body(b);
        let (row, row_factor) = rate_source(&step.source);
        let (mut n, mut f) = unit_force(&data.composite[b], step.motion);
        m[(row, row)] += row_factor * row_factor * project(step.motion, &n, &f);
        let mut child = b;
        while let Some(p) = parent {
            let s = &data.bodies[child];
            f = s.rotation * f;
            n = s.rotation * n + s.position.cross(&f);
            let (ancestor, above) = dynamics.body(p);
            let (column, column_factor) = rate_source(&ancestor.source);
            let value = row_factor * column_factor * project(ancestor.motion, &n, &f);
            m[(row, column)] += value;
            m[(column, row)] += value;
            (child, parent) = (p, above);
        }
    }
}
