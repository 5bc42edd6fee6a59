//! The default backend: one file per robot in a local data directory.
//!
//! Each robot is `<id>.urdf`. Files are written atomically (temporary file, fsync, rename,
//! fsync of the directory); temporary files a killed process left behind are removed at
//! open. The directory belongs to one server process: another pointed at it would not see
//! this one's uploads until it restarts, and its start-up clean-up could remove a write in
//! progress. Several replicas share a database instead ([`super::postgres`]).

use std::collections::HashMap;
use std::fs;
use std::io::{self, Write};
use std::path::{Path, PathBuf};
use std::sync::{Arc, Mutex};

use super::backend::{Backend, Entry, Quota, SyncCursor};
use super::{content_id, is_content_id, StoreError};

/// URDF files in a directory.
#[derive(Debug)]
pub struct DirectoryBackend {
    dir: PathBuf,
    /// What is stored, for listings and quotas; also serialises writers.
    entries: Mutex<HashMap<String, Entry>>,
}

impl DirectoryBackend {
    /// Opens (creating if needed) `dir`, removes stale temporary files, and reads every
    /// stored robot through `summarize`, which validates it (`None`: skip the file, logged
    /// by the caller). Files are read and summarised on every core: start-up time is
    /// parsing time, and a thousand robots should not keep a restarted server down.
    pub fn open(
        dir: &Path,
        summarize: impl Fn(&str, Arc<[u8]>) -> Option<Entry> + Sync,
    ) -> Result<DirectoryBackend, StoreError> {
        fs::create_dir_all(dir)?;
        let mut stale = 0;
        for entry in fs::read_dir(dir)?.filter_map(Result::ok) {
            if entry.file_name().to_str().is_some_and(is_temp_file) && fs::remove_file(entry.path()).is_ok() {
                stale += 1;
            }
        }
        if stale > 0 {
            tracing::warn!(dir = %dir.display(), files = stale, "removed temporary files of unfinished writes");
        }
        let paths = urdf_files(dir, false)?;
        let read_one = |path: &PathBuf| -> Option<(String, Entry)> {
            let bytes = match fs::read(path) {
                Ok(bytes) => bytes,
                Err(e) => {
                    tracing::warn!(path = %path.display(), error = %e, "skipping unreadable stored robot");
                    return None;
                }
            };
            let id = content_id(&bytes);
            if path.file_stem().and_then(|s| s.to_str()) != Some(id.as_str()) {
                tracing::warn!(path = %path.display(), %id, "stored robot's name does not match its content; loading it under its content id");
            }
            summarize(&id, Arc::from(bytes)).map(|entry| (id, entry))
        };
        let workers = std::thread::available_parallelism()
            .map_or(1, |n| n.get())
            .min(paths.len().div_ceil(16))
            .max(1);
        let next = std::sync::atomic::AtomicUsize::new(0);
        let entries: HashMap<String, Entry> = std::thread::scope(|scope| {
            let handles: Vec<_> = (0..workers)
                .map(|_| {
                    scope.spawn(|| {
                        let mut found = Vec::new();
                        loop {
                            let i = next.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
                            let Some(path) = paths.get(i) else { break found };
                            found.extend(read_one(path));
                        }
                    })
                })
                .collect();
            handles
                .into_iter()
                .flat_map(|h| h.join().unwrap_or_else(|panic| std::panic::resume_unwind(panic)))
                .collect()
        });
        Ok(DirectoryBackend {
            dir: dir.to_path_buf(),
            entries: Mutex::new(entries),
        })
    }

    fn path(&self, id: &str) -> PathBuf {
        self.dir.join(format!("{id}.urdf"))
    }

    fn lock(&self) -> std::sync::MutexGuard<'_, HashMap<String, Entry>> {
        self.entries.lock().unwrap_or_else(|poisoned| poisoned.into_inner())
    }

    fn write_atomically(&self, id: &str, bytes: &[u8]) -> io::Result<()> {
        debug_assert!(is_content_id(id));
        let final_path = self.path(id);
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

impl Backend for DirectoryBackend {
    fn entries(&self) -> Result<(Vec<Entry>, SyncCursor), StoreError> {
        Ok((self.lock().values().cloned().collect(), SyncCursor::default()))
    }

    fn put(&self, entry: &Entry, bytes: &[u8], quota: &Quota) -> Result<bool, StoreError> {
        let mut entries = self.lock();
        if entries.contains_key(&entry.id) {
            return Ok(false);
        }
        let used = entries.values().map(|e| e.bytes).sum();
        quota.check(entries.len(), used, bytes.len() as u64)?;
        self.write_atomically(&entry.id, bytes).map_err(StoreError::from_io)?;
        entries.insert(entry.id.clone(), entry.clone());
        Ok(true)
    }

    fn get(&self, id: &str) -> Result<Option<Arc<[u8]>>, StoreError> {
        if !is_content_id(id) {
            return Ok(None);
        }
        match fs::read(self.path(id)) {
            Ok(bytes) => Ok(Some(Arc::from(bytes))),
            Err(e) if e.kind() == io::ErrorKind::NotFound => Ok(None),
            Err(e) => Err(e.into()),
        }
    }

    fn delete(&self, id: &str) -> Result<bool, StoreError> {
        let mut entries = self.lock();
        if !entries.contains_key(id) {
            return Ok(false);
        }
        match fs::remove_file(self.path(id)) {
            Ok(()) => fs::File::open(&self.dir)?.sync_all()?,
            Err(e) if e.kind() == io::ErrorKind::NotFound => {}
            Err(e) => return Err(e.into()),
        }
        entries.remove(id);
        Ok(true)
    }

    /// A probe file, written, synced and removed.
    fn check_writable(&self) -> Result<(), StoreError> {
        let probe = self.dir.join(".readyz.tmp");
        let result = (|| {
            let mut file = fs::File::create(&probe)?;
            file.write_all(b"ok")?;
            file.sync_all()
        })();
        let _ = fs::remove_file(&probe);
        result.map_err(StoreError::from_io)
    }
}

/// Temporary files of a write that never finished (the process was killed mid-write).
fn is_temp_file(name: &str) -> bool {
    name.starts_with('.') && name.ends_with(".tmp")
}

/// The `*.urdf` files of a directory (with `any_case`, `*.URDF` too), sorted.
pub(super) fn urdf_files(dir: &Path, any_case: bool) -> io::Result<Vec<PathBuf>> {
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
