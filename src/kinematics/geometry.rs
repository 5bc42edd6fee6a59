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

/// `atan2(y, x)` within one unit in the last place of the standard library's, for the
/// closed-form IK solvers, which take a score of these per target. It is fdlibm's `atan`
/// (under one unit of error): a reduction to |t| ≤ 7/16 about atan 0.5, π/4, atan 1.5 or π/2,
/// those constants carried in two parts, and an odd polynomial of degree 23. The reduced
/// argument comes from `x` and `y` in one division rather than two (t = y/x, then its
/// reduction); a zero, a tiny or huge argument, and infinities and NaN go to the standard
/// library.
#[inline]
pub fn atan2(y: f64, x: f64) -> f64 {
    const ATAN_HI: [f64; 4] = [
        0.4636476090008061,
        std::f64::consts::FRAC_PI_4,
        0.982793723247329,
        std::f64::consts::FRAC_PI_2,
    ];
    const ATAN_LO: [f64; 4] = [
        2.2698777452961687e-17,
        3.061616997868383e-17,
        1.3903311031230998e-17,
        6.123233995736766e-17,
    ];
    const AT: [f64; 11] = [
        0.3333333333333293,
        -0.19999999999876483,
        0.14285714272503466,
        -0.11111110405462356,
        0.09090887133436507,
        -0.0769187620504483,
        0.06661073137387531,
        -0.058335701337905735,
        0.049768779946159324,
        -0.036531572744216916,
        0.016285820115365782,
    ];
    // π's low part: π = PI + PI_LO to twice the precision.
    const PI_LO: f64 = 1.2246467991473532e-16;
    let (ay, ax) = (y.abs(), x.abs());
    // Away from zero, subnormals and overflow, where the reduction's products are exact
    // enough (NaN fails the test too).
    const NORMAL: std::ops::RangeInclusive<f64> = 1e-290..=1e290;
    if !(NORMAL.contains(&ay) && NORMAL.contains(&ax)) {
        return y.atan2(x);
    }
    // atan(ay/ax) = atan(c) + atan(t) with t = (ay − c·ax)/(ax + c·ay), c from the ratio's range.
    let (range, t) = if ay < 0.4375 * ax {
        (None, ay / ax)
    } else if ay < 0.6875 * ax {
        (Some(0), (2.0 * ay - ax) / (2.0 * ax + ay))
    } else if ay < 1.1875 * ax {
        (Some(1), (ay - ax) / (ay + ax))
    } else if ay < 2.4375 * ax {
        (Some(2), (ay - 1.5 * ax) / (ax + 1.5 * ay))
    } else {
        (Some(3), -ax / ay)
    };
    let z = t * t;
    let w = z * z;
    let odd = z * (AT[0] + w * (AT[2] + w * (AT[4] + w * (AT[6] + w * (AT[8] + w * AT[10])))));
    let even = w * (AT[1] + w * (AT[3] + w * (AT[5] + w * (AT[7] + w * AT[9]))));
    let angle = match range {
        None => t - t * (odd + even),
        Some(k) => ATAN_HI[k] - ((t * (odd + even) - ATAN_LO[k]) - t),
    };
    match (x < 0.0, y < 0.0) {
        (false, false) => angle,
        (false, true) => -angle,
        (true, false) => PI - (angle - PI_LO),
        (true, true) => (angle - PI_LO) - PI,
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

    /// Units in the last place between two doubles (adjacent doubles are 1 apart).
    fn ulps(a: f64, b: f64) -> u64 {
        let key = |v: f64| {
            let bits = v.to_bits() as i64;
            if bits < 0 {
                i64::MIN - bits
            } else {
                bits
            }
        };
        key(a).abs_diff(key(b))
    }

    #[test]
    fn atan2_is_the_standard_librarys_within_one_ulp() {
        let mut state = 0x9e37_79b9_7f4a_7c15_u64;
        let mut next = move || {
            state ^= state << 13;
            state ^= state >> 7;
            state ^= state << 17;
            (state >> 11) as f64 / (1u64 << 53) as f64
        };
        let boundaries = [0.4375, 0.6875, 1.1875, 2.4375, 1.0, 0.5, 1.5];
        let mut worst = (0, 0.0, 0.0);
        for i in 0..2_000_000 {
            let (mut y, mut x) = match i % 4 {
                // Ordinary: the unit square.
                0 => (next() * 2.0 - 1.0, next() * 2.0 - 1.0),
                // Magnitudes from 1e-300 to 1e300, any ratio.
                1 => (10f64.powf(next() * 600.0 - 300.0), 10f64.powf(next() * 600.0 - 300.0)),
                // Ratios near the reduction's boundaries and the constants' arguments.
                2 => {
                    let x = next() + 0.1;
                    let c = boundaries[i / 4 % boundaries.len()];
                    (x * c * (1.0 + (next() - 0.5) * 1e-9), x)
                }
                // Near the axes.
                _ => (next() * 1e-12, next() + 0.5),
            };
            if next() < 0.5 {
                y = -y;
            }
            if next() < 0.5 {
                x = -x;
            }
            let d = ulps(atan2(y, x), y.atan2(x));
            if d > worst.0 {
                worst = (d, y, x);
            }
        }
        assert!(worst.0 <= 1, "{} ulps at atan2({:e}, {:e})", worst.0, worst.1, worst.2);
        // Zeros, signed zeros, infinities and NaN: the standard library's answers.
        let special = [0.0, -0.0, 1.0, -1.0, f64::INFINITY, f64::NEG_INFINITY, f64::NAN, 5e-324];
        for &y in &special {
            for &x in &special {
                let (ours, std) = (atan2(y, x), y.atan2(x));
                assert!(
                    ours.to_bits() == std.to_bits() || ulps(ours, std) <= 1 || (ours.is_nan() && std.is_nan()),
                    "atan2({y}, {x}) = {ours}, not {std}"
                );
            }
        }
    }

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
