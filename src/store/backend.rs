//! Where URDF bytes live: the [`Backend`] trait, and what it trades in.
//!
//! A backend keeps each uploaded robot's bytes under its content id, with an [`Entry`]
//! (its name and sizes, for listings) beside them. It knows nothing of parsing: the
//! [`super::Store`] above it validates before it writes, and parses what it reads.
//!
//! Every method blocks (files, or a database round trip): call them off the async runtime.

use std::fmt::Debug;
use std::sync::Arc;

use super::StoreError;

/// What a listing shows of a stored robot without parsing it.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Entry {
    /// Content id (or a reserved name).
    pub id: String,
    /// The `<robot name>`.
    pub name: String,
    /// Whether this is the server's own robot (built in, or preloaded).
    pub builtin: bool,
    /// Links in the URDF.
    pub links: usize,
    /// Joints in the URDF.
    pub joints: usize,
    /// Degrees of freedom of the default chain (0 when there is none).
    pub dof: usize,
    /// Size of the URDF, in bytes.
    pub bytes: u64,
}

/// The quotas an upload is checked against, with the usage they count.
#[derive(Debug, Clone, Copy)]
pub struct Quota {
    /// Most uploaded robots.
    pub max_robots: usize,
    /// Most bytes of uploaded URDFs, all together.
    pub max_total_bytes: u64,
}

impl Quota {
    /// Whether one more robot of `bytes` fits beside `robots` robots holding `used` bytes;
    /// [`StoreError::Full`] naming the limit when not.
    pub fn check(&self, robots: usize, used: u64, bytes: u64) -> Result<(), StoreError> {
        if robots >= self.max_robots {
            return Err(StoreError::Full(format!(
                "the store holds {robots} uploaded robots, its limit: nothing was stored (an administrator can \
                 delete robots, or raise --max-robots)"
            )));
        }
        if used + bytes > self.max_total_bytes {
            return Err(StoreError::Full(format!(
                "the store holds {used} bytes of URDFs and this one ({bytes} bytes) would pass its limit of {} \
                 bytes: nothing was stored (an administrator can delete robots, or raise --max-store-bytes)",
                self.max_total_bytes
            )));
        }
        Ok(())
    }
}

/// Where a replica is in the stream of other replicas' uploads and deletions.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct SyncCursor(pub u64);

/// One change made through another replica, in the order they were made.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Change {
    /// A robot was stored.
    Stored(Entry),
    /// A robot was deleted.
    Deleted(String),
}

/// Storage for URDF bytes by content id.
pub trait Backend: Send + Sync + Debug {
    /// Every stored robot's entry, and the cursor to follow changes from.
    fn entries(&self) -> Result<(Vec<Entry>, SyncCursor), StoreError>;

    /// Stores `bytes` under `entry.id` unless they are there already, after checking
    /// `quota` atomically with the write. Returns whether they were new.
    fn put(&self, entry: &Entry, bytes: &[u8], quota: &Quota) -> Result<bool, StoreError>;

    /// The bytes stored under `id`, if any.
    fn get(&self, id: &str) -> Result<Option<Arc<[u8]>>, StoreError>;

    /// Deletes the robot `id`. Returns whether it was there.
    fn delete(&self, id: &str) -> Result<bool, StoreError>;

    /// Whether a write would succeed now (for `/readyz`).
    fn check_writable(&self) -> Result<(), StoreError>;

    /// Whether other processes write here too, so that [`Backend::changes`] has news.
    fn shared(&self) -> bool {
        false
    }

    /// Changes made since `cursor` (by any process), oldest first; moves the cursor.
    fn changes(&self, _cursor: &mut SyncCursor) -> Result<Vec<Change>, StoreError> {
        Ok(Vec::new())
    }
}
