//! Helpers for the kinematics unit tests.

use crate::kinematics::RobotKinematics;
use crate::model::{urdf, ScanLimits};

/// The robot of a URDF file, by its path from the crate root.
pub fn load(path: &str) -> RobotKinematics {
    let text = std::fs::read_to_string(format!("{}/{path}", env!("CARGO_MANIFEST_DIR"))).unwrap();
    RobotKinematics::new(urdf::parse(text.as_bytes(), &ScanLimits::default()).unwrap())
}

/// A deterministic xorshift64 generator, for reproducible test states.
pub struct XorShift(pub u64);

impl XorShift {
    /// Uniform in [0, 1).
    pub fn unit(&mut self) -> f64 {
        let mut x = self.0;
        x ^= x << 13;
        x ^= x >> 7;
        x ^= x << 17;
        self.0 = x;
        (x >> 11) as f64 / (1u64 << 53) as f64
    }
}
