//! Robots on disk and in memory.
//!
//! Each uploaded URDF is kept as `<id>.urdf` in the data directory, where the id is the
//! first 16 hex digits of the SHA-256 of its bytes. Files are written atomically
//! (temporary file, fsync, rename, fsync of the directory) and reloaded at start; a file
//! that no longer loads is logged and skipped. The built-in course robot is always
//! present as `cobot` and is never written to disk.
//!
//! Readers never lock: the map is swapped as a whole on each (rare) upload.

use std::collections::HashMap;
use std::fs;
use std::io::{self, Write};
use std::path::{Path, PathBuf};
use std::sync::{Arc, Mutex};

use arc_swap::ArcSwap;
use sha2::{Digest, Sha256};
use thiserror::Error;

use crate::kinematics::RobotKinematics;
use crate::model::{urdf, ScanLimits, UrdfError};

/// The course robot's URDF, compiled into the binary.
pub const COBOT_URDF: &str = include_str!("Cobot.urdf");
/// Id of the built-in course robot.
pub const COBOT_ID: &str = "cobot";

/// Why a robot could not be stored.
#[derive(Debug, Error)]
pub enum StoreError {
    /// The URDF was refused.
    #[error(transparent)]
    Urdf(#[from] UrdfError),
    /// The robot would hold more memory than one robot may.
    #[error(
        "the robot would need about {} KiB in memory, over the limit of {} KiB per robot",
        bytes.div_ceil(1024),
        limit / 1024
    )]
    OverBudget { bytes: usize, limit: usize },
    /// The data directory could not be read or written.
    #[error("storage I/O failed: {0}")]
    Io(#[from] io::Error),
}

/// What the store accepts.
#[derive(Debug, Clone, Copy)]
pub struct StoreLimits {
    /// The URDF pre-scan limits.
    pub scan: ScanLimits,
    /// Most memory one loaded robot may hold (its model and default chain), in bytes.
    pub max_robot_bytes: usize,
}

impl Default for StoreLimits {
    fn default() -> Self {
        StoreLimits {
            scan: ScanLimits::default(),
            max_robot_bytes: 16 << 20,
        }
    }
}

/// A loaded robot with the bytes it was loaded from.
#[derive(Debug)]
pub struct StoredRobot {
    /// Content id (or `cobot`).
    pub id: String,
    /// Whether this is the built-in robot.
    pub builtin: bool,
    /// The URDF bytes as uploaded.
    pub urdf: Arc<[u8]>,
    /// The validated robot and its default chain.
    pub kinematics: RobotKinematics,
}

impl StoredRobot {
    fn new(id: String, builtin: bool, urdf: Arc<[u8]>, kinematics: RobotKinematics) -> Self {
        StoredRobot {
            id,
            builtin,
            urdf,
            kinematics,
        }
    }

    /// Approximate memory held for this robot (its bytes, model and default chain).
    pub fn size_bytes(&self) -> usize {
        self.urdf.len() + self.kinematics.size_bytes() + std::mem::size_of::<Self>()
    }
}

/// Parses URDF bytes into a robot within the memory budget.
fn load(id: String, builtin: bool, bytes: Arc<[u8]>, limits: &StoreLimits) -> Result<StoredRobot, StoreError> {
    let robot = urdf::parse(&bytes, &limits.scan)?;
    let stored = StoredRobot::new(id, builtin, bytes, RobotKinematics::new(robot));
    let bytes = stored.size_bytes();
    if bytes > limits.max_robot_bytes {
        return Err(StoreError::OverBudget {
            bytes,
            limit: limits.max_robot_bytes,
        });
    }
    Ok(stored)
}

/// The robot store.
#[derive(Debug)]
pub struct Store {
    dir: PathBuf,
    limits: StoreLimits,
    robots: ArcSwap<HashMap<String, Arc<StoredRobot>>>,
    /// Serialises uploads so two writers never race on the map or a file.
    write: Mutex<()>,
}

/// The content id of URDF bytes: the first 16 hex digits of their SHA-256.
pub fn content_id(bytes: &[u8]) -> String {
    let digest = Sha256::digest(bytes);
    hex::encode(&digest[..8])
}

fn is_content_id(s: &str) -> bool {
    s.len() == 16 && s.bytes().all(|b| b.is_ascii_digit() || (b'a'..=b'f').contains(&b))
}

impl Store {
    /// Opens (creating if needed) the data directory and loads every stored robot.
    pub fn open(dir: &Path, limits: StoreLimits) -> Result<Store, StoreError> {
        fs::create_dir_all(dir)?;
        let mut robots = HashMap::new();
        let cobot = load(COBOT_ID.to_string(), true, Arc::from(COBOT_URDF.as_bytes()), &limits)?;
        robots.insert(COBOT_ID.to_string(), Arc::new(cobot));
        let mut entries: Vec<PathBuf> = fs::read_dir(dir)?
            .filter_map(|e| e.ok().map(|e| e.path()))
            .filter(|p| p.extension().is_some_and(|e| e == "urdf"))
            .collect();
        entries.sort();
        for path in entries {
            let bytes = match fs::read(&path) {
                Ok(bytes) => bytes,
                Err(e) => {
                    tracing::warn!(path = %path.display(), error = %e, "skipping unreadable stored robot");
                    continue;
                }
            };
            let id = content_id(&bytes);
            if path.file_stem().and_then(|s| s.to_str()) != Some(id.as_str()) {
                tracing::warn!(path = %path.display(), %id, "stored robot's name does not match its content; loading it under its content id");
            }
            match load(id.clone(), false, Arc::from(bytes), &limits) {
                Ok(robot) => {
                    robots.insert(id, Arc::new(robot));
                }
                Err(e) => {
                    tracing::warn!(path = %path.display(), error = %e, "skipping stored robot that no longer loads")
                }
            }
        }
        tracing::info!(dir = %dir.display(), robots = robots.len(), "robot store opened");
        Ok(Store {
            dir: dir.to_path_buf(),
            limits,
            robots: ArcSwap::from_pointee(robots),
            write: Mutex::new(()),
        })
    }

    /// The robot with this id.
    pub fn get(&self, id: &str) -> Option<Arc<StoredRobot>> {
        self.robots.load().get(id).cloned()
    }

    /// Ids of the robots whose `<robot name>` is `name` (ignoring case), at most 8.
    pub fn ids_named(&self, name: &str) -> Vec<String> {
        let mut ids: Vec<String> = self
            .robots
            .load()
            .values()
            .filter(|r| r.kinematics.robot().name.eq_ignore_ascii_case(name))
            .map(|r| r.id.clone())
            .collect();
        ids.sort();
        ids.truncate(8);
        ids
    }

    /// Number of robots, the built-in one included.
    pub fn len(&self) -> usize {
        self.robots.load().len()
    }

    /// Never true: the built-in robot is always there.
    pub fn is_empty(&self) -> bool {
        self.robots.load().is_empty()
    }

    /// All robots: the built-in one first, then by name and id.
    pub fn list(&self) -> Vec<Arc<StoredRobot>> {
        let mut all: Vec<_> = self.robots.load().values().cloned().collect();
        all.sort_by(|a, b| {
            (!a.builtin, &a.kinematics.robot().name, &a.id).cmp(&(!b.builtin, &b.kinematics.robot().name, &b.id))
        });
        all
    }

    /// Validates and stores URDF bytes. Returns the robot and whether it is new (`false`
    /// when the same bytes were stored before). CPU- and I/O-bound: call it off the async
    /// runtime.
    pub fn insert(&self, bytes: &[u8]) -> Result<(Arc<StoredRobot>, bool), StoreError> {
        let id = content_id(bytes);
        if let Some(existing) = self.get(&id) {
            return Ok((existing, false));
        }
        let stored = Arc::new(load(id.clone(), false, Arc::from(bytes), &self.limits)?);
        let _guard = self.write.lock().unwrap_or_else(|poisoned| poisoned.into_inner());
        if let Some(existing) = self.get(&id) {
            return Ok((existing, false));
        }
        self.write_atomically(&id, bytes)?;
        self.robots.rcu(|current| {
            let mut next = HashMap::clone(current);
            next.insert(id.clone(), stored.clone());
            next
        });
        Ok((stored, true))
    }

    fn write_atomically(&self, id: &str, bytes: &[u8]) -> io::Result<()> {
        debug_assert!(is_content_id(id));
        let final_path = self.dir.join(format!("{id}.urdf"));
        let temp_path = self.dir.join(format!(".{id}.urdf.tmp"));
        let result = (|| {
            let mut file = fs::File::create(&temp_path)?;
            file.write_all(bytes)?;
            file.sync_all()?;
            drop(file);
            fs::rename(&temp_path, &final_path)?;
            // Persist the rename itself.
            fs::File::open(&self.dir)?.sync_all()
        })();
        if result.is_err() {
            let _ = fs::remove_file(&temp_path);
        }
        result
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn content_id_is_sixteen_hex_digits_of_sha256() {
        // SHA-256("") = e3b0c44298fc1c14...
        assert_eq!(content_id(b""), "e3b0c44298fc1c14");
        assert!(is_content_id(&content_id(COBOT_URDF.as_bytes())));
    }

    #[test]
    fn stores_reloads_and_skips_broken_files() {
        let dir = tempfile::tempdir().unwrap();
        let store = Store::open(dir.path(), StoreLimits::default()).unwrap();
        assert_eq!(store.list().len(), 1);
        let text = r#"<robot name="r"><link name="a"/></robot>"#;
        let (robot, created) = store.insert(text.as_bytes()).unwrap();
        assert!(created);
        let (again, created) = store.insert(text.as_bytes()).unwrap();
        assert!(!created);
        assert_eq!(robot.id, again.id);
        assert!(store.insert(b"<robot/>").is_err());
        fs::write(dir.path().join("0000000000000000.urdf"), "not xml").unwrap();
        let reopened = Store::open(dir.path(), StoreLimits::default()).unwrap();
        assert_eq!(reopened.list().len(), 2);
        assert_eq!(&*reopened.get(&robot.id).unwrap().urdf, text.as_bytes());
        // No temporary file is left behind.
        let names: Vec<_> = fs::read_dir(dir.path())
            .unwrap()
            .map(|e| e.unwrap().file_name())
            .collect();
        assert!(
            names.iter().all(|n| !n.to_string_lossy().ends_with(".tmp")),
            "{names:?}"
        );
    }

    #[test]
    fn robots_over_their_memory_budget_are_refused_and_skipped_at_start() {
        let dir = tempfile::tempdir().unwrap();
        let ur5 = std::fs::read(concat!(env!("CARGO_MANIFEST_DIR"), "/tests/fixtures/ur5_robot.urdf")).unwrap();
        let store = Store::open(dir.path(), StoreLimits::default()).unwrap();
        let (robot, _) = store.insert(&ur5).unwrap();
        let needed = robot.size_bytes();
        assert!(needed > ur5.len() && needed < 40 * ur5.len(), "{needed}");
        // A smaller budget refuses it at upload, naming the limit, and skips it at start.
        let tight = StoreLimits {
            max_robot_bytes: needed - 1,
            ..StoreLimits::default()
        };
        let other = tempfile::tempdir().unwrap();
        let small = Store::open(other.path(), tight).unwrap();
        let err = small.insert(&ur5).unwrap_err();
        assert!(
            matches!(err, StoreError::OverBudget { limit, .. } if limit == needed - 1),
            "{err}"
        );
        assert!(err.to_string().contains("KiB per robot"));
        let reopened = Store::open(dir.path(), tight).unwrap();
        assert_eq!(reopened.len(), 1, "only the built-in robot loads");
    }
}
