//! Grading a forward-kinematics answer: a 4×4 pose against the chain's.
//!
//! The verdict measures the position and rotation errors and the largest entry error. A
//! submitted matrix that is not a rigid transform says how far off it is; a wrong answer is
//! checked against the usual slips (a transposed matrix or rotation, the inverse transform,
//! angles read in the wrong unit), and a slip that explains it is named.

use nalgebra::{Matrix3, Matrix4, Rotation3};

use super::Tolerance;
use crate::kinematics::geometry::rotation_distance;
use crate::kinematics::Chain;

/// Largest deviation of `RᵀR` from the identity (and of the bottom row from `[0, 0, 0, 1]`)
/// for a matrix to count as a rigid transform: rounding to 4 decimals stays well inside.
pub const RIGID_TOLERANCE: f64 = 1e-3;

/// The verdict on one FK answer.
#[derive(Debug, Clone, PartialEq)]
pub struct FkVerdict {
    /// Rigid, and within the tolerance in position and rotation.
    pub pass: bool,
    /// Distance between the submitted and expected positions (m).
    pub position_error_m: f64,
    /// Angle between the submitted rotation (projected onto the nearest rotation) and the
    /// expected one (rad); π for a reflection.
    pub rotation_error_rad: f64,
    /// Largest `|submitted − expected|` entry.
    pub max_element_error: f64,
    /// Whether the submitted matrix is a rigid transform (within [`RIGID_TOLERANCE`]).
    pub rigid: bool,
    /// The expected pose.
    pub expected: Matrix4<f64>,
    /// What is wrong with it, in plain words: rigidity defects, then a slip that explains
    /// the answer, if one does.
    pub findings: Vec<String>,
}

/// Errors of `m` against `expected`, and its rigidity defects.
fn compare(m: &Matrix4<f64>, expected: &Matrix4<f64>) -> (f64, f64, Vec<String>) {
    let mut defects = Vec::new();
    let bottom = [m[(3, 0)], m[(3, 1)], m[(3, 2)], m[(3, 3)]];
    let bottom_off = bottom[0]
        .abs()
        .max(bottom[1].abs())
        .max(bottom[2].abs())
        .max((bottom[3] - 1.0).abs());
    if bottom_off > RIGID_TOLERANCE {
        defects.push(format!(
            "the bottom row is [{}, {}, {}, {}], not [0, 0, 0, 1]",
            bottom[0], bottom[1], bottom[2], bottom[3]
        ));
    }
    let r: Matrix3<f64> = m.fixed_view::<3, 3>(0, 0).into_owned();
    let det = r.determinant();
    let orthonormal = (r.transpose() * r - Matrix3::identity()).abs().max();
    let rotation_error = if det <= 0.0 {
        defects.push(if det.abs() < 1e-6 {
            "det R = 0: the rotation part is singular, not a rotation (a column of zeros?)".to_string()
        } else {
            format!("det R = {det:.3}: a reflection, not a rotation (a sign lost, or two columns swapped?)")
        });
        std::f64::consts::PI
    } else {
        if orthonormal > RIGID_TOLERANCE {
            defects.push(format!(
                "the rotation is not orthonormal: RᵀR differs from I by {orthonormal:.2e}; is a row transposed or a \
                 sign lost?"
            ));
        }
        // Bounded: nalgebra's unbounded iteration never ends on a matrix far from a
        // rotation (entries of 1e4 and up); it converges in a few steps near one.
        let nearest = Rotation3::from_matrix_eps(&r, 1e-12, 64, Rotation3::identity());
        let want = Rotation3::from_matrix_unchecked(expected.fixed_view::<3, 3>(0, 0).into_owned());
        rotation_distance(&nearest, &want)
    };
    let position_error = (m.fixed_view::<3, 1>(0, 3) - expected.fixed_view::<3, 1>(0, 3)).norm();
    (position_error, rotation_error, defects)
}

/// Whether `m` is within the tolerance of `expected`, as a rigid transform.
fn matches(m: &Matrix4<f64>, expected: &Matrix4<f64>, tolerance: &Tolerance) -> bool {
    let (p, r, defects) = compare(m, expected);
    defects.is_empty() && p <= tolerance.position_m && r <= tolerance.rotation_rad
}

/// Grades `submitted` as the tip pose of `chain` at `q` (radians; checked by the caller).
pub fn grade(chain: &Chain, q: &[f64], submitted: &Matrix4<f64>, tolerance: &Tolerance) -> FkVerdict {
    let pose = chain.tip_pose(q);
    let expected = pose.to_homogeneous();
    let (position_error_m, rotation_error_rad, mut findings) = compare(submitted, &expected);
    let rigid = findings.is_empty();
    let pass = rigid && position_error_m <= tolerance.position_m && rotation_error_rad <= tolerance.rotation_rad;
    if !pass {
        if let Some(slip) = slip(chain, q, submitted, &expected, tolerance) {
            findings.push(slip);
        }
    }
    FkVerdict {
        pass,
        position_error_m,
        rotation_error_rad,
        max_element_error: (submitted - expected).abs().max(),
        rigid,
        expected,
        findings,
    }
}

/// The usual slip that explains a wrong answer, if one does.
fn slip(
    chain: &Chain,
    q: &[f64],
    submitted: &Matrix4<f64>,
    expected: &Matrix4<f64>,
    tolerance: &Tolerance,
) -> Option<String> {
    if matches(&submitted.transpose(), expected, tolerance) {
        return Some(
            "the matrix is transposed: rows must be rows, the translation in the last column and [0, 0, 0, 1] at the \
             bottom"
                .into(),
        );
    }
    let mut rotation_transposed = *submitted;
    let r = submitted.fixed_view::<3, 3>(0, 0).transpose();
    rotation_transposed.fixed_view_mut::<3, 3>(0, 0).copy_from(&r);
    if matches(&rotation_transposed, expected, tolerance) {
        return Some(
            "the rotation is transposed (the translation is right): R is the tip's axes in the base frame, as columns"
                .into(),
        );
    }
    if let Some(inverse) = expected.try_inverse() {
        if matches(submitted, &inverse, tolerance) {
            return Some(
                "this is the inverse transform: the base's pose in the tip frame, not the tip's in the base frame"
                    .into(),
            );
        }
    }
    let scaled = |factor: f64| -> Vec<f64> {
        q.iter()
            .zip(&chain.rotational)
            .map(|(&v, &rotational)| if rotational { v * factor } else { v })
            .collect()
    };
    // The rotation right and the translation 1000× too large: millimetres.
    let mut metres = *submitted;
    for r in 0..3 {
        metres[(r, 3)] /= 1000.0;
    }
    if matches(&metres, expected, tolerance) {
        return Some(
            "the translation is in millimetres (1000× the expected one; the rotation is right): give metres".into(),
        );
    }
    let degrees = std::f64::consts::PI / 180.0;
    for (factor, words) in [
        (
            degrees,
            "the joint angles read as degrees (each × π/180): was a calculator in degree mode?",
        ),
        (
            1.0 / degrees,
            "the joint angles converted to degrees and then used as radians (each × 180/π)",
        ),
    ] {
        let other = chain.tip_pose(&scaled(factor)).to_homogeneous();
        if matches(submitted, &other, tolerance) {
            return Some(format!("it is the pose of {words}"));
        }
    }
    None
}
