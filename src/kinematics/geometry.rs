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
    wrap_turns(x)
}

/// [`wrap`] of an angle more than a turn out. A call of its own: the remainder is a pure
/// operation, and inlined the compiler computed it ahead of the tests above, on every
/// solution of a closed-form solve (about 60 instructions each), to spare a branch.
#[cold]
#[inline(never)]
fn wrap_turns(x: f64) -> f64 {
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

/// The arguments [`sin_cos`] reduces itself (beyond, and for NaN, it takes the standard
/// library's): on them it is odd and even to the bit, `sin_cos(-x) == (-sin x, cos x)`, since
/// every step of it is a correctly rounded operation that commutes with negation (the
/// nearest multiple of π/2 included, rounded half to even). A unit test checks it.
pub const SIN_COS_ODD: std::ops::RangeInclusive<f64> = -1e6..=1e6;

/// `(sin x, cos x)` within one unit in the last place of the standard library's, and the same
/// double about 94% of the time, for FK, which takes one per joint (the closed-form IK's check
/// of its solutions takes 48 per target), and the IK solvers. It has no branch on the
/// argument's range, which varied angles mispredict in the standard library's: about a fifth
/// less time per call where many are computed together (README, Performance). `x` is reduced by the nearest multiple of π/2, carried in three parts of which the
/// first two have 33 bits (so their products with a multiple below 2^20 are exact), with the
/// rounding errors of the reduction kept as a tail; then sin and cos of the remainder
/// (|r| ≤ π/4) by their Taylor series to the 17th and 18th powers, whose truncation error is
/// under 1e-19 relative. Below 2^-27 the answer is (x, 1); beyond ±1e6, and infinities and
/// NaN, go to the standard library.
#[inline]
pub fn sin_cos(x: f64) -> (f64, f64) {
    // NaN is outside too.
    if !SIN_COS_ODD.contains(&x) {
        return x.sin_cos();
    }
    // sin x = x and cos x = 1 once rounded (x²/2 is under half an ulp of 1), and −0 stays −0.
    if x.abs() < SIN_COS_TINY {
        return (x, 1.0);
    }
    reduced_sin_cos(x)
}

/// Below it, [`sin_cos`] answers `(x, 1)`: 2^-27.
const SIN_COS_TINY: f64 = 1.0 / 134_217_728.0;

/// [`sin_cos`] of each of `x`, the same doubles, with no branch between one lane and the
/// next, so that the compiler computes two lanes at once in one vector register (SSE2), where
/// [`sin_cos`]'s tests of its argument kept each call on its own. FK takes one per step: a
/// UR5 pose took 1,457 instructions with a call per step, 1,294 in lanes (README, Performance).
#[inline(always)]
pub(crate) fn sin_cos_lanes<const N: usize>(x: &[f64; N]) -> ([f64; N], [f64; N]) {
    let mut sin = [0.0; N];
    let mut cos = [0.0; N];
    let mut outside = false;
    for i in 0..N {
        let v = x[i];
        // As `sin_cos`'s two tests, taken after the fact: a select rather than a branch.
        outside |= !SIN_COS_ODD.contains(&v);
        let (s, c) = reduced_sin_cos(v);
        let tiny = v.abs() < SIN_COS_TINY;
        sin[i] = if tiny { v } else { s };
        cos[i] = if tiny { 1.0 } else { c };
    }
    if outside {
        // Cold: a lane beyond ±1e6, infinite or NaN.
        for i in 0..N {
            if !SIN_COS_ODD.contains(&x[i]) {
                (sin[i], cos[i]) = x[i].sin_cos();
            }
        }
    }
    (sin, cos)
}

/// [`sin_cos_lanes`] of the first `len` of `x`, in as few lanes as hold them: 4, 6 or 8 (a
/// 6-joint chain's FK took 1,422 instructions in 8, 1,283 in 6). What follows the first `len`
/// is of no meaning.
#[inline(always)]
pub(crate) fn sin_cos_first(x: &[f64; 8], len: usize) -> ([f64; 8], [f64; 8]) {
    #[inline(always)]
    fn padded<const N: usize>(x: &[f64; 8]) -> ([f64; 8], [f64; 8]) {
        let mut head = [0.0; N];
        head.copy_from_slice(&x[..N]);
        let (s, c) = sin_cos_lanes(&head);
        let (mut sin, mut cos) = ([0.0; 8], [1.0; 8]);
        sin[..N].copy_from_slice(&s);
        cos[..N].copy_from_slice(&c);
        (sin, cos)
    }
    match len {
        0..=4 => padded::<4>(x),
        5..=6 => padded::<6>(x),
        _ => sin_cos_lanes(x),
    }
}

/// [`sin_cos`] for `2^-27 ≤ |x| ≤ 1e6`, without a branch; any other `x` gives doubles of no
/// meaning, which its callers replace.
#[inline(always)]
fn reduced_sin_cos(x: f64) -> (f64, f64) {
    // π/2 = PIO2_1 + PIO2_2 + PIO2_3 to about 2^-119.
    const PIO2_1: f64 = f64::from_bits(0x3ff9_21fb_5440_0000);
    const PIO2_2: f64 = f64::from_bits(0x3dd0_b461_1a60_0000);
    const PIO2_3: f64 = f64::from_bits(0x3ba3_198a_2e03_7073);
    // Adding and subtracting 1.5·2^52 rounds to the nearest integer (ties to even).
    const ROUND: f64 = 6_755_399_441_055_744.0;
    // sin r = r + r³·(S[0] + r²·(S[1] + …)), cos r = 1 − r²/2 + r⁴·(C[0] + r²·(C[1] + …)).
    const S: [f64; 8] = [
        -1.0 / 6.0,
        1.0 / 120.0,
        -1.0 / 5_040.0,
        1.0 / 362_880.0,
        -1.0 / 39_916_800.0,
        1.0 / 6_227_020_800.0,
        -1.0 / 1_307_674_368_000.0,
        1.0 / 355_687_428_096_000.0,
    ];
    const C: [f64; 8] = [
        1.0 / 24.0,
        -1.0 / 720.0,
        1.0 / 40_320.0,
        -1.0 / 3_628_800.0,
        1.0 / 479_001_600.0,
        -1.0 / 87_178_291_200.0,
        1.0 / 20_922_789_888_000.0,
        -1.0 / 6_402_373_705_728_000.0,
    ];
    // The sum and its rounding error (Knuth's two-sum: no condition on the magnitudes).
    let two_sum = |a: f64, b: f64| {
        let s = a + b;
        let b_part = s - a;
        (s, (a - (s - b_part)) + (b - b_part))
    };
    let shifted = x * std::f64::consts::FRAC_2_PI + ROUND;
    let k = shifted - ROUND;
    // The quadrant, k mod 4: the low bits of the shifted sum are k's (two's complement).
    let quadrant = shifted.to_bits() & 3;
    // Exact: k·PIO2_1 has at most 53 bits, and x is within a factor of two of it (Sterbenz).
    let t = x - k * PIO2_1;
    let (t, e1) = two_sum(t, -(k * PIO2_2));
    let (r, e2) = two_sum(t, -(k * PIO2_3));
    let tail = e1 + e2;
    let z = r * r;
    // Estrin's scheme: pairs, then pairs of pairs, for a short chain of dependent steps.
    let (z2, z4) = (z * z, (z * z) * (z * z));
    let estrin =
        |p: &[f64; 8]| (p[0] + z * p[1]) + z2 * (p[2] + z * p[3]) + z4 * ((p[4] + z * p[5]) + z2 * (p[6] + z * p[7]));
    let (s_poly, c_poly) = (estrin(&S), estrin(&C));
    // sin(r + tail) ≈ sin r + tail·cos r, cos(r + tail) ≈ cos r − tail·r.
    let sin = r + (r * z * s_poly + tail * (1.0 - 0.5 * z));
    // 1 − z/2 rounded, and what that rounding lost, added back with the series' rest.
    let half_z = 0.5 * z;
    let w = 1.0 - half_z;
    let cos = w + (((1.0 - w) - half_z) + (z2 * c_poly - r * tail));
    // Quadrants 0 to 3: (sin, cos), (cos, −sin), (−sin, −cos), (−cos, sin), without a
    // branch on the quadrant (which varies from call to call): a swap, and two sign bits.
    let (sin, cos) = if quadrant & 1 == 0 { (sin, cos) } else { (cos, sin) };
    let sin_sign = (quadrant & 2) << 62;
    let cos_sign = ((quadrant + 1) & 2) << 62;
    (
        f64::from_bits(sin.to_bits() ^ sin_sign),
        f64::from_bits(cos.to_bits() ^ cos_sign),
    )
}

/// `rot(k, θ)` as a matrix, by Rodrigues' formula (`k` a unit vector). Cheaper than going
/// through nalgebra's quaternion-based constructor on the IK hot path.
#[inline]
pub fn rodrigues(k: &Vector3<f64>, theta: f64) -> Matrix3<f64> {
    let (s, c) = sin_cos(theta);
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
    let (s, c) = sin_cos(theta);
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
    use std::f64::consts::{FRAC_PI_2, FRAC_PI_4};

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

    /// Uniform numbers in [0, 1) from `seed` (xorshift64), the same on every run.
    fn uniform(mut state: u64) -> impl FnMut() -> f64 {
        move || {
            state ^= state << 13;
            state ^= state >> 7;
            state ^= state << 17;
            (state >> 11) as f64 / (1u64 << 53) as f64
        }
    }

    #[test]
    fn atan2_is_the_standard_librarys_within_one_ulp() {
        let mut next = uniform(0x9e37_79b9_7f4a_7c15);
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
    fn sin_cos_is_the_standard_librarys_within_one_ulp() {
        let mut next = uniform(0x2545_f491_4f6c_dd1d);
        let (mut worst, mut same) = ((0, 0.0), 0);
        let n = 2_000_000;
        for i in 0..n {
            let mut x = match i % 5 {
                // Joint angles.
                0 => next() * 2.0 * PI,
                // Around the reduction's boundaries, odd multiples of π/4.
                1 => (i / 5 % 16) as f64 * FRAC_PI_4 * (1.0 + (next() - 0.5) * 1e-9),
                // Next to multiples of π/2 (where the remainder cancels most), a few ulps off.
                2 => {
                    let x = (i / 5 % 2_000) as f64 * FRAC_PI_2;
                    f64::from_bits(x.to_bits() + (next() * 8.0) as u64)
                }
                // Magnitudes from 1e-300 to the reduction's limit.
                3 => 10f64.powf(next() * 306.0 - 300.0),
                // Many turns.
                _ => next() * 1e4,
            };
            if next() < 0.5 {
                x = -x;
            }
            let (s, c) = sin_cos(x);
            let (std_s, std_c) = x.sin_cos();
            // Odd and even to the bit (`SIN_COS_ODD`: FK's checks of IK rely on it).
            let (minus_s, minus_c) = sin_cos(-x);
            assert!(
                minus_s.to_bits() == (-s).to_bits() && minus_c.to_bits() == c.to_bits(),
                "sin_cos(−{x:e}) = ({minus_s:e}, {minus_c:e}), sin_cos({x:e}) = ({s:e}, {c:e})"
            );
            let d = ulps(s, std_s).max(ulps(c, std_c));
            if d > worst.0 {
                worst = (d, x);
            }
            same += usize::from(d == 0);
        }
        assert!(worst.0 <= 1, "{} ulps at sin_cos({:e})", worst.0, worst.1);
        // Most results are the very same double, so answers barely move.
        assert!(same as f64 > 0.9 * n as f64, "{same} of {n} the same");
        for x in [0.0, 5e-324, 1.0 / 134_217_728.0, FRAC_PI_4, 1e6] {
            assert!(SIN_COS_ODD.contains(&x) && SIN_COS_ODD.contains(&-x));
            let ((s, c), (minus_s, minus_c)) = (sin_cos(x), sin_cos(-x));
            assert_eq!(
                (minus_s.to_bits(), minus_c.to_bits()),
                ((-s).to_bits(), c.to_bits()),
                "at ±{x:e}"
            );
        }
        // Signed zeros, tiny numbers, the limit, beyond it, infinities and NaN.
        for x in [
            0.0,
            -0.0,
            5e-324,
            -1e-300,
            1e6,
            -1e6,
            1.0000001e6,
            1e300,
            f64::INFINITY,
            f64::NAN,
        ] {
            let ((s, c), (std_s, std_c)) = (sin_cos(x), x.sin_cos());
            let close = |a: f64, b: f64| a.to_bits() == b.to_bits() || ulps(a, b) <= 1 || (a.is_nan() && b.is_nan());
            assert!(
                close(s, std_s) && close(c, std_c),
                "sin_cos({x}) = ({s}, {c}), not ({std_s}, {std_c})"
            );
        }
        assert_eq!(sin_cos(-0.0).0.to_bits(), (-0.0f64).to_bits(), "sin(−0) is −0");
    }

    #[test]
    fn sin_cos_in_lanes_is_sin_cos_to_the_bit() {
        // Joint angles, and every case `sin_cos` takes apart, mixed in the same lanes.
        let special = [
            0.0,
            -0.0,
            5e-324,
            -1e-300,
            1.0 / 134_217_728.0,
            -0.9 / 134_217_728.0,
            1e6,
            -1e6,
            1.0000001e6,
            -1e300,
            f64::INFINITY,
            f64::NEG_INFINITY,
            f64::NAN,
        ];
        let mut next = uniform(0x9e37_79b9_7f4a_7c15);
        let mut angle = |i: usize| {
            if i % 7 == 3 {
                special[(next() * special.len() as f64) as usize]
            } else {
                (next() - 0.5) * 4.0 * PI
            }
        };
        let same = |x: f64, (s, c): (f64, f64)| {
            let (want_s, want_c) = sin_cos(x);
            let bits = |v: f64| if v.is_nan() { u64::MAX } else { v.to_bits() };
            assert_eq!((bits(s), bits(c)), (bits(want_s), bits(want_c)), "at {x:e}");
        };
        for round in 0..50_000 {
            let x: [f64; 8] = std::array::from_fn(|i| angle(round * 8 + i));
            let (s, c) = sin_cos_lanes(&x);
            for i in 0..8 {
                same(x[i], (s[i], c[i]));
            }
            let len = round % 9;
            let (s, c) = sin_cos_first(&x, len);
            for i in 0..len {
                same(x[i], (s[i], c[i]));
            }
        }
    }

    #[test]
    fn the_parts_of_half_pi_are_half_pi() {
        // The first two parts have 33 significant bits, so k·part is exact for k < 2^20.
        for bits in [0x3ff9_21fb_5440_0000_u64, 0x3dd0_b461_1a60_0000] {
            assert_eq!(bits & 0xf_ffff, 0);
        }
        let (p1, p2, p3) = (
            f64::from_bits(0x3ff9_21fb_5440_0000),
            f64::from_bits(0x3dd0_b461_1a60_0000),
            f64::from_bits(0x3ba3_198a_2e03_7073),
        );
        assert_eq!(p1 + (p2 + p3), FRAC_PI_2);
        // π/2's low part as a double (what FRAC_PI_2 leaves out): 6.123233995736766e-17.
        let low = (p1 - FRAC_PI_2) + p2 + p3;
        assert!((low - 6.123233995736766e-17).abs() < 2e-32, "{low:e}");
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
