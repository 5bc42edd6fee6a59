//! Small geometric helpers shared by the chain builder and every IK solver: angle wrapping,
//! rotations about an axis (Rodrigues), lines in space, distances between rotations.

use std::f64::consts::{PI, TAU};

use nalgebra::{Matrix3, Rotation3, Vector3};

/// Angle in (−π, π].
#[inline]
pub fn wrap(x: f64) -> f64 {
    // Most angles (from atan2, or one step from it) are already in range: skip the division.
    if -PI < x && x <= PI {
        return x;
    }
    // One turn out (a sum of two wrapped angles): ±2π, without the division and exact there
    // (Sterbenz's lemma).
    if PI < x && x <= 3.0 * PI {
        return x - TAU;
    }
    if -3.0 * PI < x && x <= -PI {
        return x + TAU;
    }
    let y = x.rem_euclid(TAU);
    if y > PI {
        y - TAU
    } else {
        y
    }
}

/// `rot(k, θ)` as a matrix, by Rodrigues' formula (`k` a unit vector). Cheaper than going
/// through nalgebra's quaternion-based constructor on the IK hot path.
#[inline]
pub fn rodrigues(k: &Vector3<f64>, theta: f64) -> Matrix3<f64> {
    let (s, c) = theta.sin_cos();
    rodrigues_cos_sin(k, c, s)
}

/// `rot(k, θ)` from `cos θ` and `sin θ`.
#[inline]
pub fn rodrigues_cos_sin(k: &Vector3<f64>, c: f64, s: f64) -> Matrix3<f64> {
    let t = 1.0 - c;
    let (x, y, z) = (k.x, k.y, k.z);
    Matrix3::new(
        t * x * x + c,
        t * x * y - s * z,
        t * x * z + s * y,
        t * x * y + s * z,
        t * y * y + c,
        t * y * z - s * x,
        t * x * z - s * y,
        t * y * z + s * x,
        t * z * z + c,
    )
}

/// `rot(k, θ)·p` without forming the matrix.
#[inline]
pub fn rotate(k: &Vector3<f64>, theta: f64, p: &Vector3<f64>) -> Vector3<f64> {
    let (s, c) = theta.sin_cos();
    rotate_cos_sin(k, c, s, p)
}

/// `rot(k, θ)·p` from `cos θ` and `sin θ`.
#[inline]
pub fn rotate_cos_sin(k: &Vector3<f64>, c: f64, s: f64, p: &Vector3<f64>) -> Vector3<f64> {
    let along = k * k.dot(p);
    along + (p - along) * c + k.cross(p) * s
}

/// The part of `v` normal to the unit `axis`.
#[inline]
pub fn perpendicular_part(v: &Vector3<f64>, axis: &Vector3<f64>) -> Vector3<f64> {
    v - axis * axis.dot(v)
}

/// Angle between two lines' directions, ignoring their sense, in [0, π/2].
pub fn line_angle(a: &Vector3<f64>, b: &Vector3<f64>) -> f64 {
    a.cross(b).norm().atan2(a.dot(b).abs())
}

/// Closest points of the lines `p + t·u` and `q + s·v` (unit, non-parallel directions).
pub fn closest_points(
    p: &Vector3<f64>,
    u: &Vector3<f64>,
    q: &Vector3<f64>,
    v: &Vector3<f64>,
) -> (Vector3<f64>, Vector3<f64>) {
    let w0 = p - q;
    let b = u.dot(v);
    let (d, e) = (u.dot(&w0), v.dot(&w0));
    let denom = 1.0 - b * b;
    let t = (b * e - d) / denom;
    let s = (e - b * d) / denom;
    (p + u * t, q + v * s)
}

/// Angle between two rotations, accurate for tiny angles: `‖Ra − Rb‖_F = 2√2·sin(θ/2)`.
pub fn rotation_distance(a: &Rotation3<f64>, b: &Rotation3<f64>) -> f64 {
    let frobenius = (a.matrix() - b.matrix()).norm();
    2.0 * (frobenius / (2.0 * std::f64::consts::SQRT_2)).min(1.0).asin()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn wrap_lands_in_the_half_open_interval() {
        assert_eq!(wrap(PI), PI);
        assert_eq!(wrap(-PI), PI);
        assert!((wrap(3.0 * PI / 2.0) + PI / 2.0).abs() < 1e-15);
        assert_eq!(wrap(0.25), 0.25);
    }

    #[test]
    fn rodrigues_and_rotate_match_nalgebra() {
        let k = Vector3::new(1.0, -2.0, 0.5).normalize();
        let p = Vector3::new(0.3, 0.7, -1.1);
        for theta in [-2.5, -0.3, 0.0, 1.0, 3.1] {
            let reference = Rotation3::from_axis_angle(&nalgebra::Unit::new_unchecked(k), theta);
            assert!((rodrigues(&k, theta) - reference.matrix()).abs().max() < 1e-15);
            assert!((rotate(&k, theta, &p) - reference * p).norm() < 1e-15);
        }
    }

    #[test]
    fn closest_points_of_skew_lines() {
        let (a, b) = closest_points(
            &Vector3::new(0.0, 0.0, 0.0),
            &Vector3::x(),
            &Vector3::new(0.0, 1.0, 2.0),
            &Vector3::y(),
        );
        assert_eq!(a, Vector3::zeros());
        assert_eq!(b, Vector3::new(0.0, 0.0, 2.0));
        assert!((line_angle(&Vector3::x(), &-Vector3::x())).abs() < 1e-15);
    }
}
