//! The articulated-body algorithm (RBDA §7.3): forward dynamics in three sweeps, O(n).
//!
//! Down the bodies, each one's velocity, its velocity-product acceleration `c` and its bias
//! force `v ×* I·v`; up, each body's articulated inertia `Iᴬ` (itself and everything it
//! carries, with its joint free) and bias force `pᴬ`, its joint's share removed and the rest
//! passed to its parent; down again, each joint's acceleration from its parent's.
//!
//! It applies to chains whose every step is an entry of `q` of its own: a mimic joint couples
//! two entries, which the recursion cannot carry, so [`super::forward_dynamics`] takes the
//! composite-rigid-body route for those.
//!
//! A spatial inertia here is the 6×6 symmetric `[[A, B], [Bᵀ, C]]` mapping a motion
//! `(ω; v)` to a force `(n; f)`: for one rigid body `A = Ī` (about the frame origin),
//! `B = ĥ` (the first moment's cross-product matrix) and `C = m·1`. A joint moves along its
//! frame's local Z, so `S` is `(ẑ; 0)` or `(0; ẑ)` and `U = Iᴬ·S` is a column of the blocks.

use nalgebra::{Matrix3, Vector3};

use super::rnea::{cross_z, BodyState};
use super::{largest_diagonal, negligible, rate_source, step_transform, Data, Dynamics, DynamicsError, SINGULAR_RATIO};
use crate::kinematics::chain::Motion;
use crate::model::inertia::skew;

/// One body's articulated-body inertia and its joint's projections of it.
#[derive(Debug, Clone, Copy, Default)]
pub(crate) struct ArticulatedBody {
    /// The inertia's blocks: moment from angular motion, moment from linear motion, force
    /// from linear motion.
    a: Matrix3<f64>,
    b: Matrix3<f64>,
    c: Matrix3<f64>,
    /// `U = Iᴬ·S`: moment, force.
    un: Vector3<f64>,
    uf: Vector3<f64>,
    /// `D = Sᵀ·Iᴬ·S`, the inertia the joint itself feels.
    d: f64,
    /// `1 / D`.
    inv_d: f64,
    /// `u = τ − Sᵀ·pᴬ`.
    u: f64,
}

/// Whether [`aba`] applies to the chain: no mimic joint on it or off it.
pub fn applies(dynamics: &Dynamics) -> bool {
    dynamics.independent
}

/// The entry of `q` a step is (chains [`applies`] accepts have no mimic step).
#[inline(always)]
fn entry(step: &super::Step) -> usize {
    rate_source(&step.source).0
}

/// Forward dynamics by the articulated-body algorithm: the joint accelerations `q̈` that `τ`
/// produces at `(q, q̇)`, written to `qdd`. The chain must be one [`applies`] accepts.
///
/// Fails when a joint's articulated inertia `D` is at most 1e-13 of the largest joint's (or
/// not a number): with the joints outboard of it free, moving it takes (almost) no force,
/// and `M(q)` is singular or nearly so. The joint named is found from the tip, the first
/// whose `D` is that small beside the largest met so far, else from the base, the first
/// that small beside the largest of all (`moves_nothing` as its diagonal entry of `M`
/// says). It can differ from the one the Cholesky route names, which eliminates from the
/// base.
///
/// # Panics
///
/// On a chain with a mimic joint ([`applies`] is false): use
/// [`super::forward_dynamics`], which takes the Cholesky route for it.
pub fn aba(
    dynamics: &Dynamics,
    data: &mut Data,
    q: &[f64],
    qd: &[f64],
    tau: &[f64],
    qdd: &mut [f64],
) -> Result<(), DynamicsError> {
    assert!(applies(dynamics), "aba: the chain has a mimic joint");
    sweeps(dynamics, data, (q, qd, tau), qdd).map_err(|b| {
        // Rare: whether the joint moves any mass at all is its diagonal entry of M.
        super::crba(dynamics, data, q);
        let index = entry(&dynamics.chain.steps[b]);
        let m = &data.mass_matrix;
        DynamicsError::SingularMassMatrix {
            index,
            moves_nothing: negligible(m[(index, index)], largest_diagonal(m)),
        }
    })
}

/// [`aba`]'s three sweeps; `Err(b)`: body `b`'s `D` is too small (which body: see [`aba`]).
pub(super) fn sweeps(
    dynamics: &Dynamics,
    data: &mut Data,
    (q, qd, tau): (&[f64], &[f64], &[f64]),
    qdd: &mut [f64],
) -> Result<(), usize> {
    debug_assert!(applies(dynamics));
    let bodies = dynamics.bodies();
    // Down: velocities, velocity-product accelerations (in `dw`, `dv`) and bias forces (in
    // `n`, `f`).
    for b in 0..bodies {
        let (step, parent) = dynamics.body(b);
        let t = step_transform(step, q);
        let rate = qd[entry(step)];
        let (rotation, position) = (*t.rotation.matrix(), t.translation.vector);
        let (wp, vp) = match parent {
            Some(p) => (data.bodies[p].w, data.bodies[p].v),
            None => (Vector3::zeros(), Vector3::zeros()),
        };
        let mut w = rotation.tr_mul(&wp);
        let mut v = rotation.tr_mul(&(vp + wp.cross(&position)));
        let (cw, cv) = match step.motion {
            Motion::Rotation => {
                w.z += rate;
                (cross_z(&w) * rate, cross_z(&v) * rate)
            }
            Motion::Translation => {
                v.z += rate;
                (Vector3::zeros(), cross_z(&w) * rate)
            }
        };
        let i = dynamics.inertia(b, step);
        let h = &i.first_moment;
        let nv = i.rotational * w + h.cross(&v);
        let fv = v * i.mass - h.cross(&w);
        data.bodies[b] = BodyState {
            rotation,
            position,
            w,
            v,
            dw: cw,
            dv: cv,
            n: w.cross(&nv) + v.cross(&fv),
            f: w.cross(&fv),
        };
        data.articulated[b] = ArticulatedBody {
            a: i.rotational,
            b: skew(h),
            c: Matrix3::from_diagonal_element(i.mass),
            ..ArticulatedBody::default()
        };
    }
    // Up: each joint's share of its body's articulated inertia, the rest carried to the
    // parent.
    let mut largest = 0.0f64;
    for b in (0..bodies).rev() {
        let (step, parent) = dynamics.body(b);
        let body = &mut data.articulated[b];
        let s = &data.bodies[b];
        let (un, uf, d, bias) = match step.motion {
            Motion::Rotation => (
                body.a.column(2).into_owned(),
                body.b.row(2).transpose(),
                body.a[(2, 2)],
                s.n.z,
            ),
            Motion::Translation => (
                body.b.column(2).into_owned(),
                body.c.column(2).into_owned(),
                body.c[(2, 2)],
                s.f.z,
            ),
        };
        let u = tau[entry(step)] - bias;
        (body.un, body.uf, body.d, body.u) = (un, uf, d, u);
        // Dividing by it would carry no number up to the parent.
        largest = largest.max(d);
        if negligible(d, largest) {
            return Err(b);
        }
        // One division per joint; the third sweep multiplies by it too.
        let inv_d = 1.0 / d;
        body.inv_d = inv_d;
        let Some(p) = parent else { continue };
        // Iᵃ = Iᴬ − U·D⁻¹·Uᵀ and pᵃ = pᴬ + Iᵃ·c + U·D⁻¹·u, in this body's frame.
        let (un_d, uf_d) = (un * inv_d, uf * inv_d);
        let (a, bb, c) = (
            body.a - un * un_d.transpose(),
            body.b - un * uf_d.transpose(),
            body.c - uf * uf_d.transpose(),
        );
        let pn = s.n + a * s.dw + bb * s.dv + un_d * u;
        let pf = s.f + bb.tr_mul(&s.dw) + c * s.dv + uf_d * u;
        // To the parent's frame: rotate every block, then move the reference point from
        // this origin to the parent's (`P = p̂`, `Pᵀ = −P`): A − B·P + P·Bᵀ − P·C·P, B + P·C,
        // C, where P·Bᵀ = −(B·P)ᵀ.
        let r = &s.rotation;
        let (a, bb, c) = (r * a * r.transpose(), r * bb * r.transpose(), r * c * r.transpose());
        let skew_p = skew(&s.position);
        let pc = skew_p * c;
        let b_p = bb * skew_p;
        let parent_a = a - b_p - b_p.transpose() - pc * skew_p;
        let parent_b = bb + pc;
        let f = r * pf;
        let n = r * pn + s.position.cross(&f);
        let up = &mut data.articulated[p];
        up.a += parent_a;
        up.b += parent_b;
        up.c += c;
        let sp = &mut data.bodies[p];
        sp.n += n;
        sp.f += f;
    }
    // A joint nearer the tip than the largest `D`, checked against it.
    if let Some(b) = data.articulated[..bodies]
        .iter()
        .position(|x| x.d <= largest * SINGULAR_RATIO)
    {
        return Err(b);
    }
    // Down again: each joint's acceleration from its parent's (gravity as an upward
    // acceleration of the base); the bodies' accelerations replace their `c`.
    let gravity = -dynamics.gravity;
    for b in 0..bodies {
        let (step, parent) = dynamics.body(b);
        let (dwp, dvp) = match parent {
            Some(p) => (data.bodies[p].dw, data.bodies[p].dv),
            None => (Vector3::zeros(), gravity),
        };
        let s = &data.bodies[b];
        let mut dw = s.rotation.tr_mul(&dwp) + s.dw;
        let mut dv = s.rotation.tr_mul(&(dvp + dwp.cross(&s.position))) + s.dv;
        let x = &data.articulated[b];
        let accel = (x.u - x.un.dot(&dw) - x.uf.dot(&dv)) * x.inv_d;
        match step.motion {
            Motion::Rotation => dw.z += accel,
            Motion::Translation => dv.z += accel,
        }
        qdd[entry(step)] = accel;
        let s = &mut data.bodies[b];
        (s.dw, s.dv) = (dw, dv);
    }
    Ok(())
}
