//! Robots on disk and in memory.
//!
//! Each uploaded URDF is kept as `<id>.urdf` in the data directory, where the id is the
//! first 16 hex digits of the SHA-256 of its bytes. Files are written atomically
//! (temporary file, fsync, rename, fsync of the directory) and reloaded at start; a file
//! that no longer loads is logged and skipped. The built-in course robot is always
//! present as `cobot` and is never written to disk.
//!
//! Readers never lock: the map is swapped as a whole on each (rare) upload or deletion.
//!
//! The directory belongs to one server process: another pointed at it would not see this
//! one's uploads until it restarts, and its start-up clean-up could remove a write in
//! progress.
//!
//! Robots preloaded by the administrator from a directory (`NAME.urdf`) are served under
//! `NAME`, like `cobot`: those names are reserved, never written or deleted through the API.
//! Uploads are counted against quotas (robots and bytes); a full store or a full disk is
//! [`StoreError::Full`].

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
    /// A quota is reached, or the disk is full.
    #[error("{0}")]
    Full(String),
    /// A reserved robot (built in, or preloaded by the administrator) cannot be deleted.
    #[error("robot '{0}' is the server's own (built in or preloaded), and cannot be deleted")]
    Reserved(String),
    /// No robot has this id.
    #[error("no robot '{0}'")]
    NotFound(String),
    /// A preloaded robot's file or name is not usable (at start only).
    #[error("{0}")]
    Preload(String),
    /// The data directory could not be read or written.
    #[error("storage I/O failed: {0}")]
    Io(#[from] io::Error),
}

impl StoreError {
    /// An I/O error, or [`StoreError::Full`] when the disk is full.
    fn from_io(e: io::Error) -> Self {
        if e.kind() == io::ErrorKind::StorageFull || e.kind() == io::ErrorKind::QuotaExceeded {
            StoreError::Full(format!("the server's disk is full ({e}); nothing was stored"))
        } else {
            StoreError::Io(e)
        }
    }
}

/// What the store accepts.
#[derive(Debug, Clone, Copy)]
pub struct StoreLimits {
    /// The URDF pre-scan limits.
    pub scan: ScanLimits,
    /// Most memory one loaded robot may hold (its model and default chain), in bytes.
    pub max_robot_bytes: usize,
    /// Most uploaded robots stored (the built-in and preloaded ones not counted).
    pub max_robots: usize,
    /// Most bytes of uploaded URDFs stored, all together.
    pub max_total_bytes: u64,
}

impl Default for StoreLimits {
    fn default() -> Self {
        StoreLimits {
            scan: ScanLimits::default(),
            max_robot_bytes: 16 << 20,
            max_robots: 10_000,
            max_total_bytes: 1 << 30,
        }
    }
}

/// A loaded robot with the bytes it was loaded from.
#[derive(Debug)]
pub struct StoredRobot {
    /// Content id (or `cobot`).
    pub id: String,
    /// Whether this is the server's own robot: the built-in one, or one preloaded by the
    /// administrator. Its name is reserved, and it is never deleted.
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

/// Whether `name` may name a preloaded robot: 1 to 64 letters, digits, `-` and `_`, not a
/// content id (so that it can never be taken by an upload).
fn is_reserved_name(name: &str) -> bool {
    // Compared without case too: `COBOT` or an id in capitals would only confuse.
    (1..=64).contains(&name.len())
        && name
            .bytes()
            .all(|b| b.is_ascii_alphanumeric() || b == b'-' || b == b'_')
        && !is_content_id(&name.to_ascii_lowercase())
        && !name.eq_ignore_ascii_case(COBOT_ID)
}

/// Temporary files of a write that never finished (the process was killed mid-write).
fn is_temp_file(name: &str) -> bool {
    name.starts_with('.') && name.ends_with(".tmp")
}

/// The usage counted against the quotas: uploaded robots and their bytes.
#[derive(Debug, Clone, Copy, Default)]
struct Usage {
    robots: usize,
    bytes: u64,
}

impl Store {
    /// Opens (creating if needed) the data directory and loads every stored robot.
    pub fn open(dir: &Path, limits: StoreLimits) -> Result<Store, StoreError> {
        Store::open_with(dir, None, limits)
    }

    /// [`Store::open`], with the administrator's robots from `preload` (each `NAME.urdf`
    /// served as `NAME`). A preloaded file that does not load, or a name that is not usable,
    /// stops the start: the administrator should hear of it at once.
    pub fn open_with(dir: &Path, preload: Option<&Path>, limits: StoreLimits) -> Result<Store, StoreError> {
        fs::create_dir_all(dir)?;
        let mut robots = HashMap::new();
        let cobot = load(COBOT_ID.to_string(), true, Arc::from(COBOT_URDF.as_bytes()), &limits)?;
        robots.insert(COBOT_ID.to_string(), Arc::new(cobot));
        if let Some(preload) = preload {
            // An administrator's `ARM.URDF` is as much a URDF as `arm.urdf`.
            let files =
                urdf_files(preload, true).map_err(|e| StoreError::Preload(format!("{}: {e}", preload.display())))?;
            for path in files {
                let name = path
                    .file_stem()
                    .and_then(|s| s.to_str())
                    .unwrap_or_default()
                    .to_string();
                if !is_reserved_name(&name) || robots.contains_key(&name) {
                    return Err(StoreError::Preload(format!(
                        "{}: a preloaded robot's file name must be 1 to 64 letters, digits, '-' or '_', not 16 hex \
                         digits (an upload's id), and not '{COBOT_ID}'",
                        path.display()
                    )));
                }
                let bytes = fs::read(&path).map_err(|e| StoreError::Preload(format!("{}: {e}", path.display())))?;
                let robot = load(name.clone(), true, Arc::from(bytes), &limits)
                    .map_err(|e| StoreError::Preload(format!("{}: {e}", path.display())))?;
                robots.insert(name, Arc::new(robot));
            }
        }
        let mut stale = 0;
        for entry in fs::read_dir(dir)?.filter_map(Result::ok) {
            if entry.file_name().to_str().is_some_and(is_temp_file) && fs::remove_file(entry.path()).is_ok() {
                stale += 1;
            }
        }
        if stale > 0 {
            tracing::warn!(dir = %dir.display(), files = stale, "removed temporary files of unfinished writes");
        }
        for path in urdf_files(dir, false)? {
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
        let usage = self.usage();
        if usage.robots >= self.limits.max_robots {
            return Err(StoreError::Full(format!(
                "the store holds {} uploaded robots, its limit: nothing was stored (an administrator can delete \
                 robots, or raise --max-robots)",
                usage.robots
            )));
        }
        if usage.bytes + bytes.len() as u64 > self.limits.max_total_bytes {
            return Err(StoreError::Full(format!(
                "the store holds {} bytes of URDFs and this one ({} bytes) would pass its limit of {} bytes: nothing \
                 was stored (an administrator can delete robots, or raise --max-store-bytes)",
                usage.bytes,
                bytes.len(),
                self.limits.max_total_bytes
            )));
        }
        self.write_atomically(&id, bytes).map_err(StoreError::from_io)?;
        self.robots.rcu(|current| {
            let mut next = HashMap::clone(current);
            next.insert(id.clone(), stored.clone());
            next
        });
        Ok((stored, true))
    }

    /// Deletes an uploaded robot (its file, then its entry). Built-in and preloaded robots
    /// are refused. CPU- and I/O-bound: call it off the async runtime.
    pub fn remove(&self, id: &str) -> Result<Arc<StoredRobot>, StoreError> {
        let _guard = self.write.lock().unwrap_or_else(|poisoned| poisoned.into_inner());
        let stored = self.get(id).ok_or_else(|| StoreError::NotFound(id.to_string()))?;
        if stored.builtin {
            return Err(StoreError::Reserved(id.to_string()));
        }
        match fs::remove_file(self.dir.join(format!("{}.urdf", stored.id))) {
            Ok(()) => fs::File::open(&self.dir)?.sync_all()?,
            Err(e) if e.kind() == io::ErrorKind::NotFound => {}
            Err(e) => return Err(e.into()),
        }
        self.robots.rcu(|current| {
            let mut next = HashMap::clone(current);
            next.remove(&stored.id);
            next
        });
        Ok(stored)
    }

    /// Whether the data directory takes a write now (a probe file, written, synced and
    /// removed): what `/readyz` reports.
    pub fn check_writable(&self) -> Result<(), StoreError> {
        let probe = self.dir.join(".readyz.tmp");
        let result = (|| {
            let mut file = fs::File::create(&probe)?;
            file.write_all(b"ok")?;
            file.sync_all()
        })();
        let _ = fs::remove_file(&probe);
        result.map_err(StoreError::from_io)
    }

    /// Uploaded robots and their bytes, for the quotas.
    fn usage(&self) -> Usage {
        self.robots
            .load()
            .values()
            .filter(|r| !r.builtin)
            .fold(Usage::default(), |u, r| Usage {
                robots: u.robots + 1,
                bytes: u.bytes + r.urdf.len() as u64,
            })
    }

    fn write_atomically(&self, id: &str, bytes: &[u8]) -> io::Result<()> {
        debug_assert!(is_content_id(id));
        let final_path = self.dir.join(format!("{id}.urdf"));
        // Unique per process: two servers pointed at one directory never write one file.
        let temp_path = self.dir.join(format!(".{id}.{}.urdf.tmp", std::process::id()));
        let result = (|| {
            let mut file = match fs::File::create(&temp_path) {
                // The directory was removed under the running server: make it again rather
                // than fail every upload until a restart.
                Err(e) if e.kind() == io::ErrorKind::NotFound => {
                    tracing::warn!(dir = %self.dir.display(), "the data directory was gone; made it again");
                    fs::create_dir_all(&self.dir)?;
                    fs::File::create(&temp_path)?
                }
                other => other?,
            };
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

/// The `*.urdf` files of a directory (with `any_case`, `*.URDF` too), sorted.
fn urdf_files(dir: &Path, any_case: bool) -> io::Result<Vec<PathBuf>> {
    let mut files: Vec<PathBuf> = fs::read_dir(dir)?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| {
            p.extension()
                .and_then(|e| e.to_str())
                .is_some_and(|e| e == "urdf" || any_case && e.eq_ignore_ascii_case("urdf"))
        })
        .collect();
    files.sort();
    Ok(files)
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

    #[test]
    fn preloaded_names_are_checked_whatever_their_case() {
        let text = r#"<robot name="r"><link name="a"/></robot>"#;
        let refused = |file: &str| {
            let preload = tempfile::tempdir().unwrap();
            fs::write(preload.path().join(file), text).unwrap();
            let data = tempfile::tempdir().unwrap();
            Store::open_with(data.path(), Some(preload.path()), StoreLimits::default()).is_err()
        };
        assert!(refused("COBOT.urdf"));
        assert!(refused("ABCDEF0123456789.urdf"));
        assert!(!refused("Arm-2.urdf"));
        // An upper-case extension is a URDF too.
        let preload = tempfile::tempdir().unwrap();
        fs::write(preload.path().join("arm.URDF"), text).unwrap();
        let data = tempfile::tempdir().unwrap();
        let store = Store::open_with(data.path(), Some(preload.path()), StoreLimits::default()).unwrap();
        assert!(store.get("arm").is_some());
    }

    #[test]
    fn an_upload_makes_a_vanished_data_directory_again() {
        let parent = tempfile::tempdir().unwrap();
        let dir = parent.path().join("data");
        let store = Store::open(&dir, StoreLimits::default()).unwrap();
        fs::remove_dir_all(&dir).unwrap();
        let text = r#"<robot name="r"><link name="a"/></robot>"#;
        let (robot, created) = store.insert(text.as_bytes()).unwrap();
        assert!(created);
        assert_eq!(
            fs::read(dir.join(format!("{}.urdf", robot.id))).unwrap(),
            text.as_bytes()
        );
    }
}
