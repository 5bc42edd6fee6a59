//! Robots: where their bytes live, and the parsed ones in memory.
//!
//! An uploaded URDF is kept under its content id, the first 16 hex digits of the SHA-256 of
//! its bytes, by a [`Backend`]: a local data directory ([`DirectoryBackend`], the default)
//! or a PostgreSQL database that several replicas share ([`PostgresBackend`]). Content
//! never changes, so a parsed robot never goes stale: each process keeps the ones in use in
//! a byte-bounded cache, and parses a robot again when it was evicted or stored by another
//! replica.
//!
//! The built-in course robot (`cobot`) and the administrator's preloaded robots (each
//! `NAME.urdf` of a directory, served as `NAME`) are always in memory, never written to a
//! backend: those names are reserved, never stored or deleted through the API.
//!
//! Readers lock nothing on a hit: the index is swapped as a whole on each (rare) change, and
//! the cache is sharded. Uploads are counted against quotas (robots and bytes) by the
//! backend, atomically with the write; a full store or a full disk is [`StoreError::Full`].

mod backend;
mod directory;
mod postgres;

use std::collections::HashMap;
use std::fs;
use std::io;
use std::path::Path;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::{Arc, Mutex};

use arc_swap::ArcSwap;
use quick_cache::sync::{Cache, DefaultLifecycle};
use quick_cache::{DefaultHashBuilder, OptionsBuilder, Weighter};
use sha2::{Digest, Sha256};
use thiserror::Error;

pub use backend::{Backend, Change, Entry, Quota, SyncCursor};
pub use directory::DirectoryBackend;
pub use postgres::PostgresBackend;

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
    /// The database is unreachable or refused the operation; nothing was changed.
    #[error("{0}")]
    Unavailable(String),
}

impl StoreError {
    /// An I/O error, or [`StoreError::Full`] when the disk is full.
    pub(crate) fn from_io(e: io::Error) -> Self {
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
    /// Memory for parsed uploaded robots, in bytes (least used ones are evicted, and parsed
    /// again when asked for).
    pub cache_bytes: u64,
}

impl Default for StoreLimits {
    fn default() -> Self {
        StoreLimits {
            scan: ScanLimits::default(),
            max_robot_bytes: 16 << 20,
            max_robots: 10_000,
            max_total_bytes: 1 << 30,
            cache_bytes: 256 << 20,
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

/// Parsed robots, weighed by the memory they hold.
#[derive(Debug, Clone, Copy)]
struct ByBytes;

impl Weighter<String, Arc<StoredRobot>> for ByBytes {
    fn weight(&self, _id: &String, robot: &Arc<StoredRobot>) -> u64 {
        robot.size_bytes() as u64
    }
}

/// The robot store: reserved robots, an index of every stored one, a cache of parsed ones,
/// and the backend behind them.
pub struct Store {
    backend: Box<dyn Backend>,
    limits: StoreLimits,
    /// The built-in and preloaded robots, always in memory.
    reserved: HashMap<String, Arc<StoredRobot>>,
    /// Every robot known here (reserved ones too), for listings, names and counts.
    index: ArcSwap<HashMap<String, Arc<Entry>>>,
    /// Parsed uploaded robots, bounded by bytes.
    cache: Cache<String, Arc<StoredRobot>, ByBytes>,
    /// Where this process is in the backend's changes (shared backends only).
    cursor: Mutex<SyncCursor>,
    /// Deletions applied here so far (this process's and other replicas'), so that a read
    /// or write that raced one can tell.
    deletions: AtomicU64,
}

impl std::fmt::Debug for Store {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Store")
            .field("backend", &self.backend)
            .field("robots", &self.index.load().len())
            .field("cached_bytes", &self.cache.weight())
            .finish()
    }
}

/// The content id of URDF bytes: the first 16 hex digits of their SHA-256.
pub fn content_id(bytes: &[u8]) -> String {
    let digest = Sha256::digest(bytes);
    hex::encode(&digest[..8])
}

/// Whether `s` has the form of a content id (16 lower-case hex digits).
pub fn is_content_id(s: &str) -> bool {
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

/// What a listing shows of a loaded robot.
fn entry_of(robot: &StoredRobot) -> Entry {
    let model = robot.kinematics.robot();
    Entry {
        id: robot.id.clone(),
        name: model.name.clone(),
        builtin: robot.builtin,
        links: model.links.len(),
        joints: model.joints.len(),
        dof: robot.kinematics.default_chain().map_or(0, |c| c.dof()),
        bytes: robot.urdf.len() as u64,
    }
}

/// Why a cache miss found nothing.
enum Miss {
    Absent,
    Failed(StoreError),
}

impl Store {
    /// Opens (creating if needed) the data directory and loads every stored robot.
    pub fn open(dir: &Path, limits: StoreLimits) -> Result<Store, StoreError> {
        Store::open_with(dir, None, limits)
    }

    /// [`Store::open`], with the administrator's robots from `preload` (each `NAME.urdf`
    /// served as `NAME`). A preloaded file that does not load, or a name that is not usable,
    /// stops the start: the administrator should hear of it at once.
    ///
    /// Every stored robot is parsed at open (a file that no longer loads is logged and
    /// skipped); the cache keeps as many as fit.
    pub fn open_with(dir: &Path, preload: Option<&Path>, limits: StoreLimits) -> Result<Store, StoreError> {
        let reserved = reserved_robots(preload, &limits)?;
        let cache = robot_cache(&limits);
        let backend = DirectoryBackend::open(dir, |id, bytes| match load(id.to_string(), false, bytes, &limits) {
            Ok(robot) => {
                let entry = entry_of(&robot);
                cache.insert(id.to_string(), Arc::new(robot));
                Some(entry)
            }
            Err(e) => {
                tracing::warn!(dir = %dir.display(), %id, error = %e, "skipping stored robot that no longer loads");
                None
            }
        })?;
        tracing::info!(dir = %dir.display(), "data directory opened");
        Store::assemble(Box::new(backend), reserved, cache, limits)
    }

    /// A store on a PostgreSQL database (`url`) shared with other replicas, with at most
    /// `connections` connections and the administrator's robots from `preload`. Robots are
    /// parsed when first asked for. Blocks: call it from a plain thread, not an async task.
    pub fn open_database(
        url: &str,
        connections: u32,
        preload: Option<&Path>,
        limits: StoreLimits,
    ) -> Result<Store, StoreError> {
        let reserved = reserved_robots(preload, &limits)?;
        let backend = PostgresBackend::open(url, connections)?;
        Store::assemble(Box::new(backend), reserved, robot_cache(&limits), limits)
    }

    fn assemble(
        backend: Box<dyn Backend>,
        reserved: HashMap<String, Arc<StoredRobot>>,
        cache: Cache<String, Arc<StoredRobot>, ByBytes>,
        limits: StoreLimits,
    ) -> Result<Store, StoreError> {
        let (entries, cursor) = backend.entries()?;
        let mut index: HashMap<String, Arc<Entry>> = reserved
            .values()
            .map(|r| (r.id.clone(), Arc::new(entry_of(r))))
            .collect();
        for entry in entries {
            if !reserved.contains_key(&entry.id) {
                index.insert(entry.id.clone(), Arc::new(entry));
            }
        }
        tracing::info!(robots = index.len(), parsed = cache.len(), "robot store opened");
        Ok(Store {
            backend,
            limits,
            reserved,
            index: ArcSwap::from_pointee(index),
            cache,
            cursor: Mutex::new(cursor),
            deletions: AtomicU64::new(0),
        })
    }

    /// The robot with this id if it is in memory: a reserved one, or a cached upload. Never
    /// blocks; on `None`, [`Store::get`] (off the async runtime) may still find it.
    pub fn cached(&self, id: &str) -> Option<Arc<StoredRobot>> {
        self.reserved.get(id).cloned().or_else(|| self.cache.get(id))
    }

    /// Whether [`Store::get`] could find a robot [`Store::cached`] did not have: the id has
    /// the form of a content id, and the index knows it or another replica may have stored it.
    pub fn might_hold(&self, id: &str) -> bool {
        is_content_id(id) && (self.backend.shared() || self.index.load().contains_key(id))
    }

    /// The robot with this id, from memory or else read from the backend and parsed (then
    /// cached). Blocks on a miss: call it off the async runtime.
    pub fn get(&self, id: &str) -> Result<Option<Arc<StoredRobot>>, StoreError> {
        if let Some(robot) = self.cached(id) {
            return Ok(Some(robot));
        }
        if !self.might_hold(id) {
            return Ok(None);
        }
        let epoch = self.deletions.load(Ordering::SeqCst);
        // Concurrent misses on one id wait for one read and one parse.
        let fetched = self.cache.get_or_insert_with(id, || {
            let bytes = match self.backend.get(id) {
                Ok(Some(bytes)) => bytes,
                Ok(None) => return Err(Miss::Absent),
                Err(e) => return Err(Miss::Failed(e)),
            };
            if content_id(&bytes) != id {
                tracing::warn!(%id, "stored robot's bytes do not match its id; not serving it");
                return Err(Miss::Absent);
            }
            match load(id.to_string(), false, bytes, &self.limits) {
                Ok(robot) => Ok(Arc::new(robot)),
                Err(e) => {
                    tracing::warn!(%id, error = %e, "stored robot no longer loads; not serving it");
                    Err(Miss::Absent)
                }
            }
        });
        // (Listed once this replica syncs: the index follows the backend's order of changes.)
        match fetched {
            Ok(robot) if self.still_stored(id, epoch)? => Ok(Some(robot)),
            Ok(_) => Ok(None),
            Err(Miss::Absent) => Ok(None),
            Err(Miss::Failed(e)) => Err(e),
        }
    }

    /// Ids of the robots whose `<robot name>` is `name` (ignoring case), at most 8.
    pub fn ids_named(&self, name: &str) -> Vec<String> {
        let mut ids: Vec<String> = self
            .index
            .load()
            .values()
            .filter(|e| e.name.eq_ignore_ascii_case(name))
            .map(|e| e.id.clone())
            .collect();
        ids.sort();
        ids.truncate(8);
        ids
    }

    /// Number of robots, the built-in one included.
    pub fn len(&self) -> usize {
        self.index.load().len()
    }

    /// Never true: the built-in robot is always there.
    pub fn is_empty(&self) -> bool {
        self.index.load().is_empty()
    }

    /// Every robot's entry: the built-in and preloaded ones first, then by name and id.
    pub fn entries(&self) -> Vec<Arc<Entry>> {
        let mut all: Vec<_> = self.index.load().values().cloned().collect();
        all.sort_by(|a, b| (!a.builtin, &a.name, &a.id).cmp(&(!b.builtin, &b.name, &b.id)));
        all
    }

    /// Memory held by parsed uploaded robots, in bytes, and how many there are.
    pub fn cached_bytes(&self) -> (u64, usize) {
        (self.cache.weight(), self.cache.len())
    }

    /// Validates and stores URDF bytes. Returns the robot and whether it is new (`false`
    /// when the same bytes were stored before). CPU- and I/O-bound: call it off the async
    /// runtime.
    pub fn insert(&self, bytes: &[u8]) -> Result<(Arc<StoredRobot>, bool), StoreError> {
        let id = content_id(bytes);
        // In memory is not stored: another replica may have deleted it since. The backend
        // is always asked, and parsing is skipped.
        let (robot, parsed) = match self.cache.get(&id) {
            Some(cached) => (cached, false),
            None => (Arc::new(load(id.clone(), false, Arc::from(bytes), &self.limits)?), true),
        };
        let entry = entry_of(&robot);
        let quota = Quota {
            max_robots: self.limits.max_robots,
            max_total_bytes: self.limits.max_total_bytes,
        };
        let epoch = self.deletions.load(Ordering::SeqCst);
        let created = self.backend.put(&entry, bytes, &quota)?;
        if parsed {
            self.cache.insert(id.clone(), robot.clone());
        }
        self.index_insert(entry);
        // Deleted through another replica right after the write: an answer that it was
        // stored is still true, but this replica must not keep it.
        self.still_stored(&id, epoch)?;
        Ok((robot, created))
    }

    /// Deletes an uploaded robot. Returns its parsed copy if this process had one (so that
    /// what was built from it can be dropped too). Built-in and preloaded robots are refused.
    /// I/O-bound: call it off the async runtime.
    pub fn remove(&self, id: &str) -> Result<Option<Arc<StoredRobot>>, StoreError> {
        if self.reserved.contains_key(id) {
            return Err(StoreError::Reserved(id.to_string()));
        }
        let deleted = is_content_id(id) && self.backend.delete(id)?;
        let cached = self.forget(id);
        if deleted {
            Ok(cached)
        } else {
            Err(StoreError::NotFound(id.to_string()))
        }
    }

    /// Whether the backend takes a write now: what `/readyz` reports.
    pub fn check_writable(&self) -> Result<(), StoreError> {
        self.backend.check_writable()
    }

    /// Whether other replicas write to this store's backend (then call [`Store::sync`]
    /// every so often).
    pub fn shared(&self) -> bool {
        self.backend.shared()
    }

    /// Applies the changes other replicas made since the last call: their uploads join the
    /// index, their deletions leave it and the cache. Returns the parsed robots dropped.
    /// Blocks: call it off the async runtime.
    pub fn sync(&self) -> Result<Vec<Arc<StoredRobot>>, StoreError> {
        let mut cursor = self.cursor.lock().unwrap_or_else(|poisoned| poisoned.into_inner());
        let mut dropped = Vec::new();
        for change in self.backend.changes(&mut cursor)? {
            match change {
                Change::Stored(entry) if !self.reserved.contains_key(&entry.id) => self.index_insert(entry),
                Change::Stored(_) => {}
                Change::Deleted(id) => dropped.extend(self.forget(&id)),
            }
        }
        Ok(dropped)
    }

    /// Lists `entry`, unless it is listed already (the common case: a robot uploaded again,
    /// or this replica's own upload coming back through [`Store::sync`]): the index is
    /// copied whole on each change.
    fn index_insert(&self, entry: Entry) {
        if self.index.load().get(&entry.id).is_some_and(|known| **known == entry) {
            return;
        }
        let entry = Arc::new(entry);
        self.index.rcu(|current| {
            let mut next = HashMap::clone(current);
            next.insert(entry.id.clone(), entry.clone());
            next
        });
    }

    /// Whether `id`, just put in memory, is still stored: when a deletion was applied here
    /// since `epoch` (while it was read or written), the backend is asked again, and a robot
    /// deleted meanwhile leaves memory again. Without this, a deletion applied between a
    /// read and its insertion into the cache would leave a deleted robot served here.
    fn still_stored(&self, id: &str, epoch: u64) -> Result<bool, StoreError> {
        if self.deletions.load(Ordering::SeqCst) == epoch || self.backend.get(id)?.is_some() {
            return Ok(true);
        }
        self.forget(id);
        Ok(false)
    }

    /// Drops `id` from the index and the cache; returns the parsed copy if there was one.
    fn forget(&self, id: &str) -> Option<Arc<StoredRobot>> {
        self.deletions.fetch_add(1, Ordering::SeqCst);
        if self.index.load().contains_key(id) {
            self.index.rcu(|current| {
                let mut next = HashMap::clone(current);
                next.remove(id);
                next
            });
        }
        self.cache.remove(id).map(|(_, robot)| robot)
    }
}

/// The built-in robot, and the administrator's from `preload`.
fn reserved_robots(
    preload: Option<&Path>,
    limits: &StoreLimits,
) -> Result<HashMap<String, Arc<StoredRobot>>, StoreError> {
    let mut robots = HashMap::new();
    let cobot = load(COBOT_ID.to_string(), true, Arc::from(COBOT_URDF.as_bytes()), limits)?;
    robots.insert(COBOT_ID.to_string(), Arc::new(cobot));
    let Some(preload) = preload else {
        return Ok(robots);
    };
    // An administrator's `ARM.URDF` is as much a URDF as `arm.urdf`.
    let files =
        directory::urdf_files(preload, true).map_err(|e| StoreError::Preload(format!("{}: {e}", preload.display())))?;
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
        let robot = load(name.clone(), true, Arc::from(bytes), limits)
            .map_err(|e| StoreError::Preload(format!("{}: {e}", path.display())))?;
        robots.insert(name, Arc::new(robot));
    }
    Ok(robots)
}

/// Robots of about 64 KiB in memory are typical; the index is sized for those.
const TYPICAL_ROBOT_BYTES: u64 = 64 << 10;

fn robot_cache(limits: &StoreLimits) -> Cache<String, Arc<StoredRobot>, ByBytes> {
    let items = (limits.cache_bytes / TYPICAL_ROBOT_BYTES).clamp(16, 1 << 16) as usize;
    // Each shard holds its share of the budget, and admits no robot over that share: keep
    // shards big enough for the largest robot allowed.
    let largest = (limits.max_robot_bytes as u64).max(1);
    let shards = (limits.cache_bytes / largest / 2).clamp(1, 16);
    let options = OptionsBuilder::new()
        .estimated_items_capacity(items)
        .weight_capacity(limits.cache_bytes)
        .shards(1 << shards.ilog2())
        .build()
        .unwrap_or_else(|_| unreachable!("capacities and shards are set"));
    Cache::with_options(
        options,
        ByBytes,
        DefaultHashBuilder::default(),
        DefaultLifecycle::default(),
    )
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
        assert_eq!(store.entries().len(), 1);
        let text = r#"<robot name="r"><link name="a"/></robot>"#;
        let (robot, created) = store.insert(text.as_bytes()).unwrap();
        assert!(created);
        let (again, created) = store.insert(text.as_bytes()).unwrap();
        assert!(!created);
        assert_eq!(robot.id, again.id);
        assert!(store.insert(b"<robot/>").is_err());
        fs::write(dir.path().join("0000000000000000.urdf"), "not xml").unwrap();
        let reopened = Store::open(dir.path(), StoreLimits::default()).unwrap();
        assert_eq!(reopened.entries().len(), 2);
        assert_eq!(&*reopened.get(&robot.id).unwrap().unwrap().urdf, text.as_bytes());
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
        assert!(store.cached("arm").is_some());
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

    #[test]
    fn an_evicted_robot_is_parsed_again_and_a_deleted_one_is_gone() {
        let dir = tempfile::tempdir().unwrap();
        // Room for two or three small robots in memory (about 2.5 KB each); the course
        // robot, reserved, is always in memory and needs more.
        let limits = StoreLimits {
            cache_bytes: 6_000,
            max_robot_bytes: 25_000,
            ..StoreLimits::default()
        };
        let store = Store::open(dir.path(), limits).unwrap();
        let ids: Vec<String> = (0..20)
            .map(|i| {
                let text = format!(r#"<robot name="r{i}"><link name="a"/></robot>"#);
                store.insert(text.as_bytes()).unwrap().0.id.clone()
            })
            .collect();
        let (bytes, parsed) = store.cached_bytes();
        assert!(
            bytes <= 6_000 && parsed < 20,
            "{bytes} bytes, {parsed} robots in memory"
        );
        assert_eq!(store.len(), 21, "every robot stays listed");
        let evicted = ids
            .iter()
            .find(|id| store.cached(id).is_none())
            .expect("one was evicted");
        assert!(store.might_hold(evicted));
        let again = store.get(evicted).unwrap().expect("read from disk and parsed");
        assert_eq!(&again.id, evicted);
        // Deleting drops it from disk, index and cache, evicted or not.
        store.remove(evicted).unwrap();
        assert!(store.get(evicted).unwrap().is_none());
        assert!(!store.might_hold(evicted));
        assert!(matches!(store.remove(evicted), Err(StoreError::NotFound(_))));
        assert!(matches!(store.remove(COBOT_ID), Err(StoreError::Reserved(_))));
        assert_eq!(store.len(), 20);
    }

    #[test]
    fn quotas_count_robots_and_bytes() {
        let dir = tempfile::tempdir().unwrap();
        let limits = StoreLimits {
            max_robots: 2,
            ..StoreLimits::default()
        };
        let store = Store::open(dir.path(), limits).unwrap();
        let robot = |i: usize| format!(r#"<robot name="r{i}"><link name="a"/></robot>"#);
        store.insert(robot(1).as_bytes()).unwrap();
        store.insert(robot(2).as_bytes()).unwrap();
        let err = store.insert(robot(3).as_bytes()).unwrap_err();
        assert!(
            matches!(err, StoreError::Full(_)) && err.to_string().contains("--max-robots"),
            "{err}"
        );
        // The same bytes again are no new robot, and pass.
        assert!(!store.insert(robot(2).as_bytes()).unwrap().1);
        let quota = Quota {
            max_robots: 10,
            max_total_bytes: 100,
        };
        assert!(quota.check(9, 60, 40).is_ok());
        assert!(quota
            .check(9, 61, 40)
            .unwrap_err()
            .to_string()
            .contains("--max-store-bytes"));
        assert!(quota.check(10, 0, 1).is_err());
    }

    /// A shared backend in memory, numbered like the PostgreSQL one: two stores on it are
    /// two replicas.
    #[derive(Default)]
    struct SharedMemory {
        state: Mutex<SharedState>,
        /// Run inside the next read, after the bytes are taken: another replica's deletion
        /// landing while this one reads.
        during_next_get: Mutex<Option<Box<dyn FnOnce() + Send>>>,
    }

    impl std::fmt::Debug for SharedMemory {
        fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
            f.debug_struct("SharedMemory").finish_non_exhaustive()
        }
    }

    #[derive(Debug, Default)]
    struct SharedState {
        seq: u64,
        robots: HashMap<String, (u64, Entry, Arc<[u8]>)>,
        deletions: Vec<(u64, String)>,
    }

    #[derive(Debug, Clone)]
    struct Replica(Arc<SharedMemory>);

    impl Backend for Replica {
        fn entries(&self) -> Result<(Vec<Entry>, SyncCursor), StoreError> {
            let state = self.0.state.lock().unwrap();
            let entries = state.robots.values().map(|(_, e, _)| e.clone()).collect();
            Ok((entries, SyncCursor(state.seq)))
        }
        fn put(&self, entry: &Entry, bytes: &[u8], quota: &Quota) -> Result<bool, StoreError> {
            let mut state = self.0.state.lock().unwrap();
            if state.robots.contains_key(&entry.id) {
                return Ok(false);
            }
            let used = state.robots.values().map(|(_, e, _)| e.bytes).sum();
            quota.check(state.robots.len(), used, bytes.len() as u64)?;
            state.seq += 1;
            let seq = state.seq;
            state
                .robots
                .insert(entry.id.clone(), (seq, entry.clone(), Arc::from(bytes)));
            Ok(true)
        }
        fn get(&self, id: &str) -> Result<Option<Arc<[u8]>>, StoreError> {
            let bytes = self.0.state.lock().unwrap().robots.get(id).map(|(_, _, b)| b.clone());
            let hook = self.0.during_next_get.lock().unwrap().take();
            if let Some(hook) = hook {
                hook();
            }
            Ok(bytes)
        }
        fn delete(&self, id: &str) -> Result<bool, StoreError> {
            let mut state = self.0.state.lock().unwrap();
            if state.robots.remove(id).is_none() {
                return Ok(false);
            }
            state.seq += 1;
            let seq = state.seq;
            state.deletions.push((seq, id.to_string()));
            Ok(true)
        }
        fn check_writable(&self) -> Result<(), StoreError> {
            Ok(())
        }
        fn shared(&self) -> bool {
            true
        }
        fn changes(&self, cursor: &mut SyncCursor) -> Result<Vec<Change>, StoreError> {
            let state = self.0.state.lock().unwrap();
            let mut changes: Vec<(u64, Change)> = state
                .robots
                .values()
                .filter(|(seq, _, _)| *seq > cursor.0)
                .map(|(seq, e, _)| (*seq, Change::Stored(e.clone())))
                .chain(
                    state
                        .deletions
                        .iter()
                        .filter(|(seq, _)| *seq > cursor.0)
                        .map(|(seq, id)| (*seq, Change::Deleted(id.clone()))),
                )
                .collect();
            changes.sort_by_key(|(seq, _)| *seq);
            cursor.0 = state.seq;
            Ok(changes.into_iter().map(|(_, c)| c).collect())
        }
    }

    fn replica(shared: &Arc<SharedMemory>) -> Store {
        let limits = StoreLimits::default();
        let reserved = reserved_robots(None, &limits).unwrap();
        Store::assemble(
            Box::new(Replica(shared.clone())),
            reserved,
            robot_cache(&limits),
            limits,
        )
        .unwrap()
    }

    #[test]
    fn replicas_serve_each_others_uploads_and_follow_deletions_in_order() {
        let shared = Arc::new(SharedMemory::default());
        let (a, b) = (replica(&shared), replica(&shared));
        let text = r#"<robot name="shared"><link name="a"/></robot>"#;
        let (robot, created) = a.insert(text.as_bytes()).unwrap();
        assert!(created);
        // B has never seen it: not in memory, but found in the backend and parsed.
        assert!(b.cached(&robot.id).is_none() && b.might_hold(&robot.id));
        assert_eq!(b.get(&robot.id).unwrap().unwrap().kinematics.robot().name, "shared");
        assert!(
            !b.insert(text.as_bytes()).unwrap().1,
            "the same bytes through B are no new robot"
        );
        // A robot B never asked for is listed once B syncs.
        let (other, _) = a.insert(br#"<robot name="other"><link name="a"/></robot>"#).unwrap();
        assert!(b.entries().iter().all(|e| e.id != other.id));
        b.sync().unwrap();
        assert!(b.entries().iter().any(|e| e.id == other.id && e.name == "other"));
        // Deleted through A: B drops its parsed copy at its next sync.
        a.remove(&robot.id).unwrap();
        assert!(b.cached(&robot.id).is_some());
        let dropped = b.sync().unwrap();
        assert_eq!(dropped.len(), 1);
        assert!(b.cached(&robot.id).is_none() && b.get(&robot.id).unwrap().is_none());
        // Deleted and uploaded again between two syncs: applied in order, so it stays.
        a.remove(&other.id).unwrap();
        a.insert(br#"<robot name="other"><link name="a"/></robot>"#).unwrap();
        b.sync().unwrap();
        assert!(b.entries().iter().any(|e| e.id == other.id));
        // Uploaded and deleted between two syncs: gone.
        let (brief, _) = a.insert(br#"<robot name="brief"><link name="a"/></robot>"#).unwrap();
        a.remove(&brief.id).unwrap();
        b.sync().unwrap();
        assert!(b.entries().iter().all(|e| e.id != brief.id));
        // Deleting through B what A stored: refused nowhere, gone everywhere.
        b.remove(&other.id).unwrap();
        a.sync().unwrap();
        assert_eq!(a.len(), 1);
        assert_eq!(b.len(), 1);
    }

    #[test]
    fn a_robot_in_memory_but_deleted_elsewhere_is_stored_again_and_a_racing_read_is_dropped() {
        let shared = Arc::new(SharedMemory::default());
        let (a, b) = (replica(&shared), Arc::new(replica(&shared)));
        let text = br#"<robot name="raced"><link name="a"/></robot>"#;
        let (robot, _) = a.insert(text).unwrap();
        // Deleted through B; A has not synced and still holds it. Uploading it again
        // through A stores it again: answering from memory would lose it.
        b.remove(&robot.id).unwrap();
        assert!(a.cached(&robot.id).is_some());
        assert!(a.insert(text).unwrap().1, "stored again, not answered from memory");
        assert!(Replica(shared.clone()).get(&robot.id).unwrap().is_some());
        // B reads it while A deletes it and B applies that deletion: B must not keep the
        // copy it was parsing.
        let (late, id) = (Arc::downgrade(&b), robot.id.clone());
        let deleter = Replica(shared.clone());
        *shared.during_next_get.lock().unwrap() = Some(Box::new(move || {
            deleter.delete(&id).unwrap();
            late.upgrade().unwrap().sync().unwrap();
        }));
        assert!(b.get(&robot.id).unwrap().is_none(), "deleted while read");
        assert!(b.cached(&robot.id).is_none(), "not kept in memory");
        assert!(b.entries().iter().all(|e| e.id != robot.id), "not listed");
    }
}
