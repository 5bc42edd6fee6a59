//! Helpers for the kinematics unit tests.

use crate::kinematics::RobotKinematics;
use crate::model::{urdf, ScanLimits};

/// The robot of a URDF file, by its path from the crate root.
pub fn load(path: &str) -> RobotKinematics {
    let text = std::fs::read_to_string(format!("{}/{path}", env!("CARGO_MANIFEST_DIR"))).unwrap();
    RobotKinematics::new(urdf::parse(text.as_bytes(), &ScanLimits::default()).unwrap())
}
