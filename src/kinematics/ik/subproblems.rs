//! Paden–Kahan subproblems in the form of Elias & Wen, "IK-Geo: Unified robot inverse
//! kinematics using subproblem decomposition" (2022/2024).
//!
//! `rot(k, θ)` is the rotation by `θ` about the unit vector `k` (right-handed). Vectors
//! are in one common frame; `k` must be a unit vector.

use nalgebra::Vector3;

use crate::kinematics::geometry::{atan2, sin_cos};

/// Roots of a subproblem with up to two solutions.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Roots {
    /// No real solution (beyond the boundary tolerance).
    None,
    /// Two distinct solutions, in the order `φ + α`, `φ − α`.
    Two(f64, f64),
    /// The two solutions coincide (the argument was on, or clamped to, the boundary).
    Double(f64),
    /// Every angle is a solution (the equation does not depend on θ).
    Any,
}

pub use crate::kinematics::geometry::rotate;

/// Subproblem 1: the θ with `rot(k, θ)·p1 = p2` (least squares: the angle between the
/// projections of `p1` and `p2` on the plane normal to `k`). `None` when either projection
/// is shorter than `degenerate` (θ is then arbitrary).
#[inline]
pub fn sp1(k: &Vector3<f64>, p1: &Vector3<f64>, p2: &Vector3<f64>, degenerate: f64) -> Option<f64> {
    sp1_angle(k, p1, p2, degenerate).map(|a| a.theta)
}

/// Tolerances of the subproblems with two roots.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RootTolerances {
    /// Relative amount by which `|c| / r` may exceed 1 and still count as a double root
    /// (a target just past the boundary keeps its solution).
    pub clamp: f64,
    /// Relative gap `1 − |c| / r` below which the two roots are merged into a double root.
    /// Within it the roots differ by less than `sqrt(2·snap)` and only by rounding noise.
    pub snap: f64,
    /// Absolute size of `r` below which the equation does not depend on θ.
    pub degenerate: f64,
}

/// Subproblem 4: every θ with `hᵀ·rot(k, θ)·p = d` (see [`sp4_angle`]).
#[inline]
pub fn sp4(h: &Vector3<f64>, k: &Vector3<f64>, p: &Vector3<f64>, d: f64, tol: &RootTolerances) -> Roots {
    sp4_angle(h, k, p, d, tol).into()
}

/// Subproblem 4 for unit vectors, exact at the double root: every θ with
/// `hᵀ·rot(k, θ)·p = hᵀ·y`, where `y` is a unit vector known to be at the same angle from `k`
/// as `p` (e.g. `p` turned by the joints that are solved for).
///
/// Like [`sp4`], but the sine of the half-angle comes from `y`'s component normal to `h`
/// rather than from `1 − cos²`, so the roots stay exact where they coincide (a wrist
/// singularity): roots closer than `snap` (rad) merge into a double root, and `|cos|` may
/// exceed 1 by `clamp`.
pub fn sp4_unit(
    h: &Vector3<f64>,
    k: &Vector3<f64>,
    p: &Vector3<f64>,
    y: &Vector3<f64>,
    clamp: f64,
    snap: f64,
) -> Roots {
    AngleRoots::from(sp4_unit_cos_sin(h, k, p, y, clamp, snap)).into()
}

/// Subproblem 3: every θ with `‖rot(k, θ)·p1 − p2‖ = d`, given `d²`.
#[inline]
pub fn sp3(k: &Vector3<f64>, p1: &Vector3<f64>, p2: &Vector3<f64>, d_squared: f64, tol: &RootTolerances) -> Roots {
    sp3_angle(k, p1, p2, d_squared, tol).into()
}

/// An angle with its cosine and sine, so that rotations by it need no `sin_cos`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Angle {
    /// In (−π, π] when it comes from a subproblem.
    pub theta: f64,
    pub cos: f64,
    pub sin: f64,
}

impl Angle {
    /// The angle `theta`.
    #[inline]
    pub fn new(theta: f64) -> Angle {
        let (sin, cos) = sin_cos(theta);
        Angle { theta, cos, sin }
    }

    /// The angle whose cosine and sine are proportional to `c` and `s` (not both 0).
    #[inline]
    pub fn from_cos_sin(c: f64, s: f64) -> Angle {
        let r = (c * c + s * s).sqrt();
        Angle {
            theta: atan2(s, c),
            cos: c / r,
            sin: s / r,
        }
    }

    /// `θ + other`, its cosine and sine by the angle-sum formulas.
    #[inline]
    pub fn plus(&self, other: &Angle) -> Angle {
        Angle {
            theta: self.theta + other.theta,
            cos: self.cos * other.cos - self.sin * other.sin,
            sin: self.sin * other.cos + self.cos * other.sin,
        }
    }

    /// `sin(θ − other)`.
    #[inline]
    pub fn sin_minus(&self, other: &Angle) -> f64 {
        self.sin * other.cos - self.cos * other.sin
    }

    /// `rot(k, θ)` as a matrix (`k` a unit vector), by Rodrigues' formula.
    #[inline]
    pub fn rotation(&self, k: &Vector3<f64>) -> nalgebra::Matrix3<f64> {
        crate::kinematics::geometry::rodrigues_cos_sin(k, self.cos, self.sin)
    }

    /// `rot(k, θ)·p` without forming the matrix.
    #[inline]
    pub fn rotate(&self, k: &Vector3<f64>, p: &Vector3<f64>) -> Vector3<f64> {
        crate::kinematics::geometry::rotate_cos_sin(k, self.cos, self.sin, p)
    }
}

impl std::ops::Neg for Angle {
    type Output = Angle;

    /// `−θ`.
    #[inline]
    fn neg(self) -> Angle {
        Angle {
            theta: -self.theta,
            cos: self.cos,
            sin: -self.sin,
        }
    }
}

/// An angle given by a cosine and sine up to a common positive factor, before its value is
/// computed (the `atan2` a root costs is paid only for the roots that are used).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CosSin {
    pub c: f64,
    pub s: f64,
}

impl CosSin {
    /// The angle, with its cosine and sine normalised.
    #[inline]
    pub fn angle(self) -> Angle {
        Angle::from_cos_sin(self.c, self.s)
    }
}

/// Roots of a subproblem with up to two solutions, as [`CosSin`]s.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum CosSinRoots {
    None,
    /// In the order `φ + α`, `φ − α`.
    Two(CosSin, CosSin),
    Double(CosSin),
}

impl From<CosSinRoots> for AngleRoots {
    fn from(roots: CosSinRoots) -> AngleRoots {
        match roots {
            CosSinRoots::None => AngleRoots::None,
            CosSinRoots::Two(a, b) => AngleRoots::Two(a.angle(), b.angle()),
            CosSinRoots::Double(a) => AngleRoots::Double(a.angle()),
        }
    }
}

/// Roots of a subproblem with up to two solutions, as [`Angle`]s.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum AngleRoots {
    None,
    /// In the order `φ + α`, `φ − α`.
    Two(Angle, Angle),
    Double(Angle),
    Any,
}

impl From<AngleRoots> for Roots {
    fn from(roots: AngleRoots) -> Roots {
        match roots {
            AngleRoots::None => Roots::None,
            AngleRoots::Two(a, b) => Roots::Two(a.theta, b.theta),
            AngleRoots::Double(a) => Roots::Double(a.theta),
            AngleRoots::Any => Roots::Any,
        }
    }
}

/// [`sp1`] with the angle's cosine and sine.
#[inline]
pub fn sp1_angle(k: &Vector3<f64>, p1: &Vector3<f64>, p2: &Vector3<f64>, degenerate: f64) -> Option<Angle> {
    let a = p1 - k * k.dot(p1);
    let b = p2 - k * k.dot(p2);
    if a.norm_squared() < degenerate * degenerate || b.norm_squared() < degenerate * degenerate {
        return None;
    }
    Some(Angle::from_cos_sin(a.dot(&b), k.dot(&a.cross(&b))))
}

/// `φ ± α` from `r·(cos φ, sin φ) = (b, a)` and `r·(cos α, sin α) = (c, √(r² − c²))`.
#[inline]
fn plus_minus(a: f64, b: f64, c: f64, sin_alpha_r: f64, r: f64) -> (Angle, Angle) {
    let (plus, minus) = plus_minus_cos_sin(a, b, c, sin_alpha_r, r);
    (plus.angle(), minus.angle())
}

#[inline]
fn plus_minus_cos_sin(a: f64, b: f64, c: f64, sin_alpha_r: f64, r: f64) -> (CosSin, CosSin) {
    let (cp, sp) = (b / r, a / r);
    let (ca, sa) = (c / r, sin_alpha_r / r);
    (
        CosSin {
            c: cp * ca - sp * sa,
            s: sp * ca + cp * sa,
        },
        CosSin {
            c: cp * ca + sp * sa,
            s: sp * ca - cp * sa,
        },
    )
}

/// [`sp4`] with the roots' cosines and sines.
#[inline]
pub fn sp4_angle(h: &Vector3<f64>, k: &Vector3<f64>, p: &Vector3<f64>, d: f64, tol: &RootTolerances) -> AngleRoots {
    let kp = k.dot(p);
    let a = h.dot(&k.cross(p));
    let b = h.dot(&(p - k * kp));
    let c = d - h.dot(k) * kp;
    sp4_roots(a, b, a.hypot(b), c, tol)
}

/// The roots of `a·sin θ + b·cos θ = c`, with `r = √(a² + b²)`.
#[inline]
fn sp4_roots(a: f64, b: f64, r: f64, c: f64, tol: &RootTolerances) -> AngleRoots {
    if r < tol.degenerate {
        return if c.abs() < tol.degenerate {
            AngleRoots::Any
        } else {
            AngleRoots::None
        };
    }
    let gap = (r - c.abs()) / r;
    if gap < -tol.clamp {
        return AngleRoots::None;
    }
    if gap <= tol.snap {
        let sign = if c > 0.0 { 1.0 } else { -1.0 };
        return AngleRoots::Double(Angle::from_cos_sin(sign * b, sign * a));
    }
    let (plus, minus) = plus_minus(a, b, c, ((r - c) * (r + c)).sqrt(), r);
    AngleRoots::Two(plus, minus)
}

/// [`sp3`] with the roots' cosines and sines.
#[inline]
pub fn sp3_angle(
    k: &Vector3<f64>,
    p1: &Vector3<f64>,
    p2: &Vector3<f64>,
    d_squared: f64,
    tol: &RootTolerances,
) -> AngleRoots {
    Sp3::new(k, p1, p2).solve(d_squared, tol)
}

/// Subproblem 3 of one axis `k` and points `p1`, `p2`, for any distance: what depends on
/// them alone (the equation's coefficients and their norm) is computed once, at load. A
/// solve gives bit for bit the roots of [`sp3_angle`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Sp3 {
    norms_squared: f64,
    /// `a·sin θ + b·cos θ = c − offset` is subproblem 4 of `h = p2`, `p = p1`.
    a: f64,
    b: f64,
    r: f64,
    offset: f64,
}

impl Sp3 {
    pub fn new(k: &Vector3<f64>, p1: &Vector3<f64>, p2: &Vector3<f64>) -> Sp3 {
        let kp = k.dot(p1);
        let a = p2.dot(&k.cross(p1));
        let b = p2.dot(&(p1 - k * kp));
        Sp3 {
            norms_squared: p1.norm_squared() + p2.norm_squared(),
            a,
            b,
            r: a.hypot(b),
            offset: p2.dot(k) * kp,
        }
    }

    /// Every θ with `‖rot(k, θ)·p1 − p2‖² = d_squared`.
    #[inline]
    pub fn solve(&self, d_squared: f64, tol: &RootTolerances) -> AngleRoots {
        // ‖R p1 − p2‖² = ‖p1‖² + ‖p2‖² − 2 p2ᵀ R p1
        let target = 0.5 * (self.norms_squared - d_squared);
        sp4_roots(self.a, self.b, self.r, target - self.offset, tol)
    }
}

/// [`sp4_unit`] with the roots' cosines and sines, before their angles are computed
/// (`AngleRoots::from` computes them).
pub fn sp4_unit_cos_sin(
    h: &Vector3<f64>,
    k: &Vector3<f64>,
    p: &Vector3<f64>,
    y: &Vector3<f64>,
    clamp: f64,
    snap: f64,
) -> CosSinRoots {
    Sp4Unit::new(h, k, p).solve(y, clamp, snap)
}

/// [`sp4_unit`] of fixed unit vectors `h`, `k` and `p`, for any `y`: the frame of `k` and
/// `p` is computed once, at load. A solve gives bit for bit the roots of
/// [`sp4_unit_cos_sin`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Sp4Unit {
    h: Vector3<f64>,
    /// `p`'s part along `k`, its distance `rho` from `k`, and the unit `e1` of `h`'s part
    /// normal to `k`; `None` when either part vanishes (no root for any `y`).
    frame: Option<Sp4UnitFrame>,
}

#[derive(Debug, Clone, Copy, PartialEq)]
struct Sp4UnitFrame {
    o: Vector3<f64>,
    e1: Vector3<f64>,
    rho: f64,
    /// `rho·(cos φ, sin φ)`: `p`'s part normal to `k` in the frame of `e1` and `k × e1`.
    b: f64,
    a: f64,
    r: f64,
    h_o: f64,
}

impl Sp4Unit {
    pub fn new(h: &Vector3<f64>, k: &Vector3<f64>, p: &Vector3<f64>) -> Sp4Unit {
        let o = k * k.dot(p);
        let p_perp = p - o;
        let rho = p_perp.norm();
        let h_perp = h - k * k.dot(h);
        let eta = h_perp.norm();
        let frame = (rho * eta >= 1e-12).then(|| {
            let e1 = h_perp / eta;
            // r·(cos φ, sin φ) = (b, a) with r = ρ.
            let (b, a) = (e1.dot(&p_perp), e1.dot(&k.cross(&p_perp)));
            Sp4UnitFrame {
                o,
                e1,
                rho,
                b,
                a,
                r: rho * eta,
                h_o: h.dot(&o),
            }
        });
        Sp4Unit { h: *h, frame }
    }

    /// Every θ with `hᵀ·rot(k, θ)·p = hᵀ·y`, as cosines and sines.
    #[inline]
    pub fn solve(&self, y: &Vector3<f64>, clamp: f64, snap: f64) -> CosSinRoots {
        let Some(Sp4UnitFrame {
            o,
            e1,
            rho,
            b,
            a,
            r,
            h_o,
        }) = self.frame
        else {
            return CosSinRoots::None;
        };
        let h = &self.h;
        let cos_alpha = (h.dot(y) - h_o) / r;
        if cos_alpha.abs() > 1.0 + clamp {
            return CosSinRoots::None;
        }
        let cos_alpha = cos_alpha.clamp(-1.0, 1.0);
        let g = o + e1 * (rho * cos_alpha);
        let g_perp = g - h * h.dot(&g);
        let y_perp = y - h * h.dot(y);
        let sin_alpha = ((y_perp.norm_squared() - g_perp.norm_squared()) / (rho * rho))
            .max(0.0)
            .sqrt();
        // α within `snap` of 0 or π (tan α ≈ α there), without computing α.
        let merged = sin_alpha <= snap * cos_alpha.abs();
        if merged && cos_alpha > 0.0 {
            CosSinRoots::Double(CosSin { c: b, s: a })
        } else if merged {
            CosSinRoots::Double(CosSin { c: -b, s: -a })
        } else {
            // Here ρ·(cos φ, sin φ) = (b, a): scale α's cosine and sine by ρ alike.
            let (plus, minus) = plus_minus_cos_sin(a, b, cos_alpha * rho, sin_alpha * rho, rho);
            CosSinRoots::Two(plus, minus)
        }
    }
}

/// Subproblem 2: every `(θ1, θ2)` with `rot(k1, θ1)·p1 = rot(k2, θ2)·p2`, for `‖p1‖ = ‖p2‖`
/// and axes that are not parallel. Up to two pairs, in the order of the sign of the common
/// point's component along `k1 × k2` (positive first). An angle is `None` where it is free
/// (its vector lies on its axis).
pub fn sp2(
    k1: &Vector3<f64>,
    p1: &Vector3<f64>,
    k2: &Vector3<f64>,
    p2: &Vector3<f64>,
    tol: &RootTolerances,
) -> Sp2Roots {
    let c12 = k1.dot(k2);
    let n = k1.cross(k2);
    let n2 = n.norm_squared();
    let (alpha, beta) = (k1.dot(p1), k2.dot(p2));
    let a = (alpha - c12 * beta) / n2;
    let b = (beta - c12 * alpha) / n2;
    let norm2 = 0.5 * (p1.norm_squared() + p2.norm_squared());
    let gamma2 = (norm2 - (a * a + b * b + 2.0 * a * b * c12)) / n2;
    let scale = norm2.max(1e-300) / n2;
    if gamma2 < -tol.clamp * scale {
        return Sp2Roots::None;
    }
    let angles = |v: &Vector3<f64>| {
        (
            sp1_angle(k1, p1, v, tol.degenerate),
            sp1_angle(k2, p2, v, tol.degenerate),
        )
    };
    let base = k1 * a + k2 * b;
    if gamma2 <= tol.snap * scale {
        return Sp2Roots::Double(angles(&base));
    }
    let gamma = gamma2.sqrt();
    Sp2Roots::Two(angles(&(base + n * gamma)), angles(&(base - n * gamma)))
}

/// The roots of [`sp2`]: angle pairs, `None` for a free angle.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Sp2Roots {
    None,
    Two((Option<Angle>, Option<Angle>), (Option<Angle>, Option<Angle>)),
    Double((Option<Angle>, Option<Angle>)),
}

/// A trigonometric polynomial of degree 2:
/// `c0 + c1·cos θ + s1·sin θ + c2·cos 2θ + s2·sin 2θ`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TrigQuadratic {
    pub c0: f64,
    pub c1: f64,
    pub s1: f64,
    pub c2: f64,
    pub s2: f64,
}

impl TrigQuadratic {
    /// The value at `theta`.
    pub fn at(&self, theta: f64) -> f64 {
        let (s, c) = sin_cos(theta);
        let (s2, c2) = (2.0 * s * c, c * c - s * s);
        self.c0 + self.c1 * c + self.s1 * s + self.c2 * c2 + self.s2 * s2
    }

    /// The derivative at `theta`.
    fn slope(&self, theta: f64) -> f64 {
        let (s, c) = sin_cos(theta);
        let (s2, c2) = (2.0 * s * c, c * c - s * s);
        -self.c1 * s + self.s1 * c - 2.0 * self.c2 * s2 + 2.0 * self.s2 * c2
    }

    /// The polynomial of `θ ↦ P(θ + offset)`.
    fn shifted(&self, offset: f64) -> TrigQuadratic {
        let (s, c) = sin_cos(offset);
        let (s2, c2) = (2.0 * s * c, c * c - s * s);
        TrigQuadratic {
            c0: self.c0,
            c1: self.c1 * c + self.s1 * s,
            s1: self.s1 * c - self.c1 * s,
            c2: self.c2 * c2 + self.s2 * s2,
            s2: self.s2 * c2 - self.c2 * s2,
        }
    }

    /// Every real root in (−π, π] (at most four, ascending), polished by Newton's method.
    /// Roots closer than `merge` (rad) count once. Empty when the polynomial vanishes
    /// identically (every angle is a root) or has no real root.
    ///
    /// With `t = tan(θ/2)` the equation is a quartic in `t`, solved as the eigenvalues of its
    /// companion matrix; the variable is first turned so that no root sits at `t = ∞`.
    pub fn roots(&self, merge: f64) -> ([f64; 4], usize) {
        let mut out = ([0.0; 4], 0);
        let scale = self.c0.abs() + self.c1.abs() + self.s1.abs() + self.c2.abs() + self.s2.abs();
        if scale == 0.0 || !scale.is_finite() {
            return out;
        }
        // θ = π + offset maps to t = ∞: pick the offset where |P| is largest there.
        let offset = (0..8)
            .map(|i| f64::from(i) * std::f64::consts::FRAC_PI_4)
            .max_by(|a, b| {
                self.at(a + std::f64::consts::PI)
                    .abs()
                    .total_cmp(&self.at(b + std::f64::consts::PI).abs())
            })
            .unwrap_or(0.0);
        let p = self.shifted(offset);
        // (1 + t²)²·P in powers of t.
        let coefficients = [
            p.c0 + p.c1 + p.c2,
            2.0 * p.s1 + 4.0 * p.s2,
            2.0 * p.c0 - 6.0 * p.c2,
            2.0 * p.s1 - 4.0 * p.s2,
            p.c0 - p.c1 + p.c2,
        ];
        let lead = coefficients[4];
        if lead.abs() <= 1e-12 * scale {
            return out;
        }
        let mut companion = nalgebra::Matrix4::<f64>::zeros();
        for i in 0..3 {
            companion[(i + 1, i)] = 1.0;
        }
        for i in 0..4 {
            companion[(i, 3)] = -coefficients[i] / lead;
        }
        let Some(schur) = nalgebra::linalg::Schur::try_new(companion, f64::EPSILON, 200) else {
            return out;
        };
        for t in schur.complex_eigenvalues().iter() {
            // Near-double roots come out as conjugate pairs with a small imaginary part:
            // take their real part and let Newton's method and the caller's check decide.
            if t.im.abs() > 1e-5 * (1.0 + t.re.abs()) {
                continue;
            }
            let mut theta = 2.0 * t.re.atan() + offset;
            for _ in 0..4 {
                let slope = self.slope(theta);
                if slope == 0.0 {
                    break;
                }
                let step = self.at(theta) / slope;
                if !step.is_finite() || step.abs() > 0.1 {
                    break;
                }
                theta -= step;
                if step.abs() < 1e-15 {
                    break;
                }
            }
            let theta = crate::kinematics::geometry::wrap(theta);
            let (roots, len) = &mut out;
            let close = |r: &f64| crate::kinematics::geometry::wrap(r - theta).abs() < merge;
            if *len < 4 && !roots[..*len].iter().any(close) {
                roots[*len] = theta;
                *len += 1;
            }
        }
        let (roots, len) = &mut out;
        roots[..*len].sort_by(f64::total_cmp);
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const TOL: RootTolerances = RootTolerances {
        clamp: 1e-9,
        snap: 1e-13,
        degenerate: 1e-12,
    };

    fn unit(x: f64, y: f64, z: f64) -> Vector3<f64> {
        Vector3::new(x, y, z).normalize()
    }

    #[test]
    fn rotate_matches_nalgebra() {
        let k = unit(0.3, -0.4, 0.8);
        let p = Vector3::new(0.2, 1.5, -0.7);
        let want = nalgebra::Rotation3::from_axis_angle(&nalgebra::Unit::new_normalize(k), 0.9) * p;
        assert!((rotate(&k, 0.9, &p) - want).norm() < 1e-15);
    }

    #[test]
    fn sp1_recovers_the_angle() {
        let k = unit(1.0, 2.0, -0.5);
        let p1 = Vector3::new(0.4, -0.3, 0.9);
        for theta in [-3.0, -1.0, 0.0, 0.5, 2.9] {
            let got = sp1(&k, &p1, &rotate(&k, theta, &p1), 1e-12).unwrap();
            assert!((got - theta).abs() < 1e-14, "{theta} -> {got}");
        }
        assert_eq!(sp1(&k, &(k * 2.0), &p1, 1e-12), None);
    }

    #[test]
    fn sp4_finds_both_roots_and_only_them() {
        let (h, k, p) = (unit(0.2, 0.9, 0.1), unit(0.0, 0.3, 1.0), Vector3::new(1.0, -0.5, 0.25));
        let theta = 1.1;
        let d = h.dot(&rotate(&k, theta, &p));
        match sp4(&h, &k, &p, d, &TOL) {
            Roots::Two(a, b) => {
                for root in [a, b] {
                    assert!((h.dot(&rotate(&k, root, &p)) - d).abs() < 1e-14);
                }
                let near = |x: f64| {
                    ((x - theta + std::f64::consts::PI).rem_euclid(std::f64::consts::TAU) - std::f64::consts::PI).abs()
                        < 1e-12
                };
                assert!(near(a) || near(b));
            }
            other => panic!("{other:?}"),
        }
        assert_eq!(sp4(&h, &k, &p, 100.0, &TOL), Roots::None);
        assert_eq!(sp4(&k, &k, &(k * 2.0), 2.0, &TOL), Roots::Any);
    }

    #[test]
    fn sp4_clamps_just_past_the_boundary() {
        let (h, k, p) = (Vector3::x(), Vector3::z(), Vector3::x());
        // hᵀ rot(z,θ) x = cos θ: d = 1 + 1e-12 is a double root at 0, 1 + 1e-6 has none.
        assert_eq!(sp4(&h, &k, &p, 1.0 + 1e-12, &TOL), Roots::Double(0.0));
        assert_eq!(sp4(&h, &k, &p, 1.0 + 1e-6, &TOL), Roots::None);
        match sp4(&h, &k, &p, -1.0, &TOL) {
            Roots::Double(x) => assert!((x.abs() - std::f64::consts::PI).abs() < 1e-15),
            other => panic!("{other:?}"),
        }
    }

    #[test]
    fn sp3_matches_the_distance() {
        let k = unit(0.1, 0.2, 1.0);
        let p1 = Vector3::new(0.7, 0.1, 0.2);
        let p2 = Vector3::new(-0.3, 0.5, 0.1);
        let theta = -2.2;
        let d2 = (rotate(&k, theta, &p1) - p2).norm_squared();
        match sp3(&k, &p1, &p2, d2, &TOL) {
            Roots::Two(a, b) => {
                for root in [a, b] {
                    assert!(((rotate(&k, root, &p1) - p2).norm_squared() - d2).abs() < 1e-14);
                }
            }
            other => panic!("{other:?}"),
        }
    }

    #[test]
    fn sp2_finds_both_pairs() {
        let (k1, k2) = (unit(0.1, 0.2, 1.0), unit(1.0, -0.3, 0.2));
        let p2 = Vector3::new(0.3, 0.8, -0.4);
        let (t1, t2) = (0.7, -1.9);
        // rot(k1, t1)·p1 = rot(k2, t2)·p2 for p1 = rot(k1, −t1)·rot(k2, t2)·p2.
        let p1 = rotate(&k1, -t1, &rotate(&k2, t2, &p2));
        let Sp2Roots::Two(a, b) = sp2(&k1, &p1, &k2, &p2, &TOL) else {
            panic!("two pairs expected")
        };
        let mut found = false;
        for (x, y) in [a, b] {
            let (x, y) = (x.unwrap().theta, y.unwrap().theta);
            assert!((rotate(&k1, x, &p1) - rotate(&k2, y, &p2)).norm() < 1e-14);
            found |= (x - t1).abs() < 1e-12 && (y - t2).abs() < 1e-12;
        }
        assert!(found);
    }

    #[test]
    fn trig_quadratic_roots_are_every_real_root() {
        // Built from four chosen roots: P(θ) = Π sin((θ − r_i)/2)·… is degree 2 when written as
        // (cos θ − cos r1)(cos θ − cos r2) for roots ±r1, ±r2.
        let (r1, r2) = (0.4_f64, 2.5_f64);
        // (c − a)(c − b) = c² − (a + b)c + ab with c² = (1 + cos 2θ)/2.
        let (a, b) = (r1.cos(), r2.cos());
        let p = TrigQuadratic {
            c0: 0.5 + a * b,
            c1: -(a + b),
            s1: 0.0,
            c2: 0.5,
            s2: 0.0,
        };
        for shift in [0.0, 0.3, -2.0, std::f64::consts::PI] {
            let q = p.shifted(-shift);
            let (roots, n) = q.roots(1e-9);
            assert_eq!(n, 4, "shift {shift}: {roots:?}");
            let mut want: Vec<f64> = [r1, -r1, r2, -r2]
                .iter()
                .map(|r| crate::kinematics::geometry::wrap(r + shift))
                .collect();
            want.sort_by(f64::total_cmp);
            for (got, want) in roots[..n].iter().zip(&want) {
                assert!(
                    crate::kinematics::geometry::wrap(got - want).abs() < 1e-13,
                    "{got} vs {want}"
                );
            }
        }
        // No real root: P = 2 + cos θ.
        let none = TrigQuadratic {
            c0: 2.0,
            c1: 1.0,
            s1: 0.0,
            c2: 0.0,
            s2: 0.0,
        };
        assert_eq!(none.roots(1e-9).1, 0);
    }
}
