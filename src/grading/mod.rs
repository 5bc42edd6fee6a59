//! Grading students' answers against the service's own: forward kinematics (with the usual
//! slips named), inverse kinematics (each row judged by its own forward kinematics, then
//! matched to a reference branch), and dynamics (per-joint errors).
//!
//! Pure logic on the kinematics and dynamics cores; the API layer reads submissions and
//! shapes verdicts.

pub mod exercises;
pub mod fk;
pub mod ik;
#[cfg(test)]
mod tests;

/// How far an answer may be from the reference and still pass. The defaults suit
/// hand-computed work (4 decimals).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Tolerance {
    /// Position error (m).
    pub position_m: f64,
    /// Rotation error, the angle between the orientations (rad).
    pub rotation_rad: f64,
    /// Torque error, per joint (N·m, N for prismatic joints; kg·m² for mass-matrix entries).
    pub torque: f64,
    /// Relative torque error, added to `torque` in proportion to each expected entry: an
    /// entry passes when `|submitted − expected| ≤ torque + relative·|expected|` (as numpy's
    /// `isclose`), so a large torque written to 4 significant figures passes.
    pub relative: f64,
}

impl Default for Tolerance {
    fn default() -> Self {
        Tolerance {
            position_m: 1e-3,
            rotation_rad: 1e-3,
            torque: 1e-3,
            relative: 1e-3,
        }
    }
}

/// A vector (or flattened matrix) answer compared entry by entry.
#[derive(Debug, Clone, PartialEq)]
pub struct VectorVerdict {
    /// Whether every entry is within the tolerance.
    pub pass: bool,
    /// `|submitted − expected|` per entry.
    pub errors: Vec<f64>,
    /// The largest of `errors`.
    pub max_error: f64,
    /// Entries beyond the tolerance, by index.
    pub wrong: Vec<usize>,
}

/// Compares `submitted` with `expected` entry by entry (same lengths, checked by the caller):
/// an entry passes within `absolute + relative·|expected|`.
pub fn grade_vector(expected: &[f64], submitted: &[f64], absolute: f64, relative: f64) -> VectorVerdict {
    let errors: Vec<f64> = expected.iter().zip(submitted).map(|(e, s)| (s - e).abs()).collect();
    // NaN is never within the tolerance.
    let wrong: Vec<usize> = (0..errors.len())
        .filter(|&i| errors[i].is_nan() || errors[i] > absolute + relative * expected[i].abs())
        .collect();
    VectorVerdict {
        pass: wrong.is_empty(),
        max_error: errors.iter().copied().fold(0.0, f64::max),
        errors,
        wrong,
    }
}
