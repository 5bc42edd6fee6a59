//! The shared backend: robots in PostgreSQL, for several replicas behind one balancer.
//!
//! The content id is the primary key, so an upload through any replica is an idempotent
//! `INSERT … ON CONFLICT DO NOTHING`. Every upload and deletion takes one advisory lock
//! for its transaction and draws its number from one sequence: changes commit in the
//! order of their numbers, so a replica that reads "everything after number N" never
//! skips one that commits late. Deletions leave a row in `urdfkin_deletions`, which other
//! replicas read when they poll ([`super::Store::sync`]).
//!
//! The schema is migrated at open, under a lock, so replicas may start together.

use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use postgres::{Client, NoTls, Transaction};
use r2d2::{Pool, PooledConnection};
use r2d2_postgres::PostgresConnectionManager;

use super::backend::{Backend, Change, Entry, Quota, SyncCursor};
use super::StoreError;

/// The schema, one migration per version, applied in order.
const MIGRATIONS: &[&str] = &[
    // 1: robots by content id, deletions, and the one sequence ordering both.
    "CREATE SEQUENCE urdfkin_changes;
     CREATE TABLE urdfkin_robots (
         id text PRIMARY KEY,
         seq bigint NOT NULL UNIQUE,
         name text NOT NULL,
         links integer NOT NULL,
         joints integer NOT NULL,
         dof integer NOT NULL,
         size bigint NOT NULL,
         urdf bytea NOT NULL,
         stored_at timestamptz NOT NULL DEFAULT now()
     );
     CREATE TABLE urdfkin_deletions (
         seq bigint PRIMARY KEY,
         id text NOT NULL,
         deleted_at timestamptz NOT NULL DEFAULT now()
     );",
];

/// The advisory lock every write and migration takes ("urdfkin" in ASCII).
const WRITE_LOCK: i64 = 0x75_72_64_66_6b_69_6e;

/// A pool of connections to one database.
pub struct PostgresBackend {
    /// Always `Some` but in `drop`, which moves it to a plain thread.
    pool: Option<Pool<PostgresConnectionManager<NoTls>>>,
    /// Host and database, never the password: what logs and errors may show.
    target: String,
    /// While the database is known to be unreachable: until when (milliseconds since
    /// `opened`, 0 when it is reachable). Requests then fail at once, and one caller at a
    /// time tries again, rather than every request holding a pool thread while it waits
    /// for a connection that will not come.
    unreachable_until: AtomicU64,
    opened: Instant,
}

/// How long a failed connection attempt stands for the next callers.
const UNREACHABLE_MS: u64 = 1000;

impl Drop for PostgresBackend {
    fn drop(&mut self) {
        // Dropping a blocking client inside an async runtime panics, and the server drops
        // its store there at shutdown: the connections are closed on a thread of their own.
        if let Some(pool) = self.pool.take() {
            let _ = std::thread::spawn(move || drop(pool)).join();
        }
    }
}

impl std::fmt::Debug for PostgresBackend {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("PostgresBackend").field("target", &self.target).finish()
    }
}

impl PostgresBackend {
    /// Connects to `url` (`postgres://user:password@host:port/database`, or the key=value
    /// form), with at most `connections` connections, and migrates the schema.
    ///
    /// Uses the blocking `postgres` client: call it from a plain thread, not from inside an
    /// async runtime.
    pub fn open(url: &str, connections: u32) -> Result<PostgresBackend, StoreError> {
        let mut config: postgres::Config = url.parse().map_err(|e| {
            StoreError::Preload(format!(
                "--database-url is not a PostgreSQL URL ({e}): expected postgres://USER:PASSWORD@HOST:PORT/DATABASE, \
                 with @, : and / in the password written %40, %3A and %2F"
            ))
        })?;
        let has_at = |host: &postgres::config::Host| matches!(host, postgres::config::Host::Tcp(h) if h.contains('@'));
        if config.get_hosts().iter().any(has_at) {
            // Part of the password would be taken for the host, and logged as such.
            return Err(StoreError::Preload(
                "--database-url has more than one '@': write an @ in the password as %40".into(),
            ));
        }
        let target = describe(&config);
        if config.get_connect_timeout().is_none() {
            config.connect_timeout(Duration::from_secs(3));
        }
        if config.get_application_name().is_none() {
            config.application_name("urdfkin");
        }
        if config.get_options().is_none() {
            // No statement may hold a pool thread for long, whatever the database is doing.
            config.options("-c statement_timeout=10000 -c lock_timeout=5000");
        }
        // A database host that vanished is noticed within seconds, not at TCP's leisure.
        config.keepalives_idle(Duration::from_secs(10));
        config.tcp_user_timeout(Duration::from_secs(10));
        let probe = config.clone();
        let pool = Pool::builder()
            .error_handler(Box::new(LogConnectionErrors::default()))
            .max_size(connections.max(2))
            .min_idle(Some(1))
            .connection_timeout(Duration::from_secs(1))
            .build(PostgresConnectionManager::new(config, NoTls))
            .map_err(|e| {
                // The pool says only that it timed out: one more attempt says why.
                let cause = match probe.connect(NoTls) {
                    Err(e) => explain(&e),
                    Ok(_) => e.to_string(),
                };
                StoreError::Unavailable(format!("cannot connect to PostgreSQL at {target}: {cause}"))
            })?;
        let backend = PostgresBackend {
            pool: Some(pool),
            target,
            unreachable_until: AtomicU64::new(0),
            opened: Instant::now(),
        };
        backend.migrate()?;
        tracing::info!(database = %backend.target, "PostgreSQL store opened");
        Ok(backend)
    }

    fn client(&self) -> Result<PooledConnection<PostgresConnectionManager<NoTls>>, StoreError> {
        let now = self.opened.elapsed().as_millis() as u64 + 1;
        let until = self.unreachable_until.load(Ordering::SeqCst);
        let unreachable = || {
            StoreError::Unavailable(format!(
                "PostgreSQL at {} could not be reached within the last second",
                self.target
            ))
        };
        // Known unreachable: fail at once, but for the one caller that claims the next try.
        if until != 0
            && (now < until
                || self
                    .unreachable_until
                    .compare_exchange(until, now + UNREACHABLE_MS, Ordering::SeqCst, Ordering::SeqCst)
                    .is_err())
        {
            return Err(unreachable());
        }
        let pool = self.pool.as_ref().ok_or_else(unreachable)?;
        match pool.get() {
            Ok(client) => {
                self.unreachable_until.store(0, Ordering::SeqCst);
                Ok(client)
            }
            Err(e) => {
                let now = self.opened.elapsed().as_millis() as u64 + 1;
                self.unreachable_until.store(now + UNREACHABLE_MS, Ordering::SeqCst);
                Err(StoreError::Unavailable(format!(
                    "no connection to PostgreSQL at {}: {e}",
                    self.target
                )))
            }
        }
    }

    fn failed(&self, e: postgres::Error) -> StoreError {
        StoreError::Unavailable(format!("PostgreSQL at {}: {}", self.target, explain(&e)))
    }

    fn migrate(&self) -> Result<(), StoreError> {
        let mut client = self.client()?;
        let mut tx = client.transaction().map_err(|e| self.failed(e))?;
        lock(&mut tx).map_err(|e| self.failed(e))?;
        // (Quietly: a second replica would be told that the table exists.)
        tx.batch_execute(
            "SET LOCAL client_min_messages = warning;
             CREATE TABLE IF NOT EXISTS urdfkin_schema (version integer NOT NULL)",
        )
        .map_err(|e| self.failed(e))?;
        let version: i32 = tx
            .query_one("SELECT coalesce(max(version), 0) FROM urdfkin_schema", &[])
            .map_err(|e| self.failed(e))?
            .get(0);
        let known = MIGRATIONS.len() as i32;
        if version > known {
            return Err(StoreError::Preload(format!(
                "the database's schema is version {version}, newer than this server's {known}: upgrade the server"
            )));
        }
        for (i, migration) in MIGRATIONS.iter().enumerate().skip(version as usize) {
            tx.batch_execute(migration).map_err(|e| self.failed(e))?;
            tx.execute("INSERT INTO urdfkin_schema (version) VALUES ($1)", &[&(i as i32 + 1)])
                .map_err(|e| self.failed(e))?;
            tracing::info!(version = i + 1, "database schema migrated");
        }
        tx.commit().map_err(|e| self.failed(e))
    }

    /// A transaction whose reads all see one snapshot.
    fn snapshot<'a>(&self, client: &'a mut Client) -> Result<Transaction<'a>, StoreError> {
        client
            .build_transaction()
            .isolation_level(postgres::IsolationLevel::RepeatableRead)
            .read_only(true)
            .start()
            .map_err(|e| self.failed(e))
    }
}

/// The error with its causes: `postgres::Error` alone says only "db error".
fn explain(e: &postgres::Error) -> String {
    let mut text = e.to_string();
    let mut source = std::error::Error::source(e);
    while let Some(cause) = source {
        text.push_str(": ");
        text.push_str(&cause.to_string());
        source = cause.source();
    }
    text
}

/// Logs the pool's failures to (re)connect, with their causes, as warnings, at most one
/// every 30 s (the pool retries several times a second while the database is down); the
/// requests that needed a connection answer 503 themselves.
#[derive(Debug, Default)]
struct LogConnectionErrors {
    last: Mutex<Option<Instant>>,
    unlogged: AtomicU64,
}

impl r2d2::HandleError<postgres::Error> for LogConnectionErrors {
    fn handle_error(&self, error: postgres::Error) {
        let mut last = self.last.lock().unwrap_or_else(|poisoned| poisoned.into_inner());
        if last.is_some_and(|at| at.elapsed() < Duration::from_secs(30)) {
            self.unlogged.fetch_add(1, Ordering::Relaxed);
            return;
        }
        *last = Some(Instant::now());
        let since_last = self.unlogged.swap(0, Ordering::Relaxed);
        tracing::warn!(
            error = %explain(&error),
            failures_since_last_logged = since_last,
            "cannot connect to PostgreSQL; retrying (logged at most every 30 s)"
        );
    }
}

/// Takes the write lock until the transaction ends.
fn lock(tx: &mut Transaction<'_>) -> Result<(), postgres::Error> {
    tx.execute("SELECT pg_advisory_xact_lock($1)", &[&WRITE_LOCK]).map(drop)
}

/// `host:port/database` of a configuration, for logs.
fn describe(config: &postgres::Config) -> String {
    let host = match config.get_hosts().first() {
        Some(postgres::config::Host::Tcp(host)) => host.clone(),
        Some(postgres::config::Host::Unix(path)) => path.display().to_string(),
        None => "(no host)".to_string(),
    };
    let port = config.get_ports().first().copied().unwrap_or(5432);
    format!("{host}:{port}/{}", config.get_dbname().unwrap_or("(default database)"))
}

fn entry_from(row: &postgres::Row, first: usize) -> Entry {
    let count = |i: usize| row.get::<_, i32>(first + i).max(0) as usize;
    Entry {
        id: row.get(first),
        name: row.get(first + 1),
        builtin: false,
        links: count(2),
        joints: count(3),
        dof: count(4),
        bytes: row.get::<_, i64>(first + 5).max(0) as u64,
    }
}

const ENTRY_COLUMNS: &str = "id, name, links, joints, dof, size";

impl Backend for PostgresBackend {
    fn entries(&self) -> Result<(Vec<Entry>, SyncCursor), StoreError> {
        let mut client = self.client()?;
        let mut tx = self.snapshot(&mut client)?;
        let rows = tx
            .query(&format!("SELECT {ENTRY_COLUMNS} FROM urdfkin_robots"), &[])
            .map_err(|e| self.failed(e))?;
        let last: i64 = tx
            .query_one(
                "SELECT greatest((SELECT max(seq) FROM urdfkin_robots), (SELECT max(seq) FROM urdfkin_deletions), 0)",
                &[],
            )
            .map_err(|e| self.failed(e))?
            .get(0);
        tx.commit().map_err(|e| self.failed(e))?;
        Ok((rows.iter().map(|r| entry_from(r, 0)).collect(), SyncCursor(last as u64)))
    }

    fn put(&self, entry: &Entry, bytes: &[u8], quota: &Quota) -> Result<bool, StoreError> {
        let mut client = self.client()?;
        let mut tx = client.transaction().map_err(|e| self.failed(e))?;
        lock(&mut tx).map_err(|e| self.failed(e))?;
        let present = tx
            .query_opt("SELECT 1 FROM urdfkin_robots WHERE id = $1", &[&entry.id])
            .map_err(|e| self.failed(e))?
            .is_some();
        if present {
            return Ok(false);
        }
        let usage = tx
            .query_one(
                "SELECT count(*), coalesce(sum(size), 0)::bigint FROM urdfkin_robots",
                &[],
            )
            .map_err(|e| self.failed(e))?;
        let (robots, used): (i64, i64) = (usage.get(0), usage.get(1));
        quota.check(robots as usize, used as u64, bytes.len() as u64)?;
        let small = |n: usize| i32::try_from(n).unwrap_or(i32::MAX);
        let inserted = tx
            .execute(
                "INSERT INTO urdfkin_robots (id, seq, name, links, joints, dof, size, urdf)
                 VALUES ($1, nextval('urdfkin_changes'), $2, $3, $4, $5, $6, $7)
                 ON CONFLICT (id) DO NOTHING",
                &[
                    &entry.id,
                    &entry.name,
                    &small(entry.links),
                    &small(entry.joints),
                    &small(entry.dof),
                    &(bytes.len() as i64),
                    &bytes,
                ],
            )
            .map_err(|e| self.failed(e))?;
        tx.commit().map_err(|e| self.failed(e))?;
        Ok(inserted == 1)
    }

    fn get(&self, id: &str) -> Result<Option<Arc<[u8]>>, StoreError> {
        let mut client = self.client()?;
        let row = client
            .query_opt("SELECT urdf FROM urdfkin_robots WHERE id = $1", &[&id])
            .map_err(|e| self.failed(e))?;
        Ok(row.map(|row| Arc::from(row.get::<_, Vec<u8>>(0))))
    }

    fn delete(&self, id: &str) -> Result<bool, StoreError> {
        let mut client = self.client()?;
        let mut tx = client.transaction().map_err(|e| self.failed(e))?;
        lock(&mut tx).map_err(|e| self.failed(e))?;
        let deleted = tx
            .execute("DELETE FROM urdfkin_robots WHERE id = $1", &[&id])
            .map_err(|e| self.failed(e))?;
        if deleted == 1 {
            tx.execute(
                "INSERT INTO urdfkin_deletions (seq, id) VALUES (nextval('urdfkin_changes'), $1)",
                &[&id],
            )
            .map_err(|e| self.failed(e))?;
        }
        tx.commit().map_err(|e| self.failed(e))?;
        Ok(deleted == 1)
    }

    /// Reachable, and not a standby or read-only.
    fn check_writable(&self) -> Result<(), StoreError> {
        let mut client = self.client()?;
        let writable: bool = client
            .query_one(
                "SELECT NOT pg_is_in_recovery() AND current_setting('transaction_read_only') = 'off'",
                &[],
            )
            .map_err(|e| self.failed(e))?
            .get(0);
        if writable {
            Ok(())
        } else {
            Err(StoreError::Unavailable(format!(
                "PostgreSQL at {} takes no writes (a standby, or read-only)",
                self.target
            )))
        }
    }

    fn shared(&self) -> bool {
        true
    }

    fn changes(&self, cursor: &mut SyncCursor) -> Result<Vec<Change>, StoreError> {
        let mut client = self.client()?;
        let mut tx = self.snapshot(&mut client)?;
        let after = cursor.0 as i64;
        let stored = tx
            .query(
                &format!("SELECT seq, {ENTRY_COLUMNS} FROM urdfkin_robots WHERE seq > $1"),
                &[&after],
            )
            .map_err(|e| self.failed(e))?;
        let deleted = tx
            .query("SELECT seq, id FROM urdfkin_deletions WHERE seq > $1", &[&after])
            .map_err(|e| self.failed(e))?;
        tx.commit().map_err(|e| self.failed(e))?;
        let mut changes: Vec<(i64, Change)> = stored
            .iter()
            .map(|r| (r.get(0), Change::Stored(entry_from(r, 1))))
            .chain(deleted.iter().map(|r| (r.get(0), Change::Deleted(r.get(1)))))
            .collect();
        changes.sort_by_key(|(seq, _)| *seq);
        if let Some((last, _)) = changes.last() {
            cursor.0 = *last as u64;
        }
        Ok(changes.into_iter().map(|(_, change)| change).collect())
    }
}
