//! Paden–Kahan subproblems in the form of Elias & Wen, "IK-Geo: Unified robot inverse
//! kinematics using subproblem decomposition" (2022/2024).
//!
//! `rot(k, θ)` is the rotation by `θ` about the unit vector `k` (right-handed). Vectors
//! are in one common frame; `k` must be a unit vector.

use nalgebra::Vector3;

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
    let a = p1 - k * k.dot(p1);
    let b = p2 - k * k.dot(p2);
    if a.norm() < degenerate || b.norm() < degenerate {
        return None;
    }
    Some(k.dot(&a.cross(&b)).atan2(a.dot(&b)))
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

/// Subproblem 4: every θ with `hᵀ·rot(k, θ)·p = d`.
#[inline]
pub fn sp4(h: &Vector3<f64>, k: &Vector3<f64>, p: &Vector3<f64>, d: f64, tol: &RootTolerances) -> Roots {
    let kp = k.dot(p);
    // hᵀ rot(k,θ) p = (hᵀk)(kᵀp) + cosθ·hᵀ(p − k kᵀp) + sinθ·hᵀ(k × p)
    let a = h.dot(&k.cross(p));
    let b = h.dot(&(p - k * kp));
    let c = d - h.dot(k) * kp;
    let r = a.hypot(b);
    if r < tol.degenerate {
        return if c.abs() < tol.degenerate {
            Roots::Any
        } else {
            Roots::None
        };
    }
    let phi = a.atan2(b);
    let gap = (r - c.abs()) / r;
    if gap < -tol.clamp {
        return Roots::None;
    }
    if gap <= tol.snap {
        let alpha = if c > 0.0 { 0.0 } else { std::f64::consts::PI };
        return Roots::Double(phi + alpha);
    }
    // α = acos(c / r), computed from both sides for accuracy near ±1.
    let alpha = ((r - c) * (r + c)).sqrt().atan2(c);
    Roots::Two(phi + alpha, phi - alpha)
}

/// Subproblem 3: every θ with `‖rot(k, θ)·p1 − p2‖ = d`, given `d²`.
#[inline]
pub fn sp3(k: &Vector3<f64>, p1: &Vector3<f64>, p2: &Vector3<f64>, d_squared: f64, tol: &RootTolerances) -> Roots {
    // ‖R p1 − p2‖² = ‖p1‖² + ‖p2‖² − 2 p2ᵀ R p1
    let target = 0.5 * (p1.norm_squared() + p2.norm_squared() - d_squared);
    sp4(p2, k, p1, target, tol)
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
}
