//! [`JobStore`] on one SQLite file through sqlx.
//!
//! Connections: one writer (a pool of exactly one connection, so this process never contends
//! with itself) and a read pool (`read_only`). Every connection gets its pragmas from the
//! connect options (`busy_timeout` 10 s, `synchronous = NORMAL`, `foreign_keys`); WAL is set
//! once, when the file is created. Every write is a `BEGIN IMMEDIATE` transaction, so a
//! read-then-write never fails to upgrade its lock; other processes wait on `busy_timeout`.
//! A claim is one `UPDATE … WHERE id IN (SELECT … LIMIT n) RETURNING …`; acknowledgements
//! only apply while the lease owner still matches (the SQL shared with PostgreSQL is in
//! `common.rs`). The schema is `migrations/sqlite/` (run by
//! `sqlx::migrate!` on open, under an exclusive `flock` on `<db>-lock`, so many processes
//! may open a new file at once). Whole-graph updates run in short batches (see `common.rs`). Files on NFS/CIFS/SMB/Lustre/GPFS/… are refused.

use super::common::*;
use super::*;
use crate::engine::graph::JobKind;
use sqlx::sqlite::{SqliteConnectOptions, SqliteJournalMode, SqlitePoolOptions, SqliteSynchronous};
use sqlx::{AssertSqlSafe, QueryBuilder, Row, Sqlite, SqlitePool, Transaction};
use std::collections::HashMap;
use std::path::{Path, PathBuf};

/// The schema, embedded at build time.
pub static MIGRATOR: sqlx::migrate::Migrator = sqlx::migrate!("migrations/sqlite");

/// Busy timeout of every connection (≥ 10 s: longer than any batch of writes holds the lock).
pub const BUSY_TIMEOUT: Duration = Duration::from_secs(10);

/// The SQLite job store.
#[derive(Clone)]
pub struct SqliteStore {
    writer: SqlitePool,
    reader: SqlitePool,
    path: PathBuf,
}

/// Magic numbers (`statfs.f_type`) of network and cluster file systems on Linux.
pub const NETWORK_FILE_SYSTEMS: [(i64, &str); 14] = [
    (0x6969, "NFS"),
    (0x517B, "SMB"),
    (0xFF53_4D42, "CIFS"),
    (0xFE53_4D42, "SMB2"),
    (0x0BD0_0BD0, "Lustre"),
    (0x4750_4653, "GPFS"),
    (0x00C3_6400, "CephFS"),
    (0x5346_414F, "AFS"),
    (0x0102_1997, "9P"),
    (0x7375_7245, "Coda"),
    (0x564C, "NCP"),
    (0x0116_1970, "GFS2"),
    (0x1983_0326, "BeeGFS"),
    (0xAAD7_AAEA, "PanFS"),
];

/// The network file system `f_type` names, if it is one.
pub fn network_file_system(f_type: i64) -> Option<&'static str> {
    NETWORK_FILE_SYSTEMS.iter().find(|(m, _)| *m == f_type).map(|(_, n)| *n)
}

/// The network file system `dir` lies on, if any (Linux `statfs`; elsewhere none).
pub fn network_file_system_of(dir: &Path) -> Option<&'static str> {
    #[cfg(target_os = "linux")]
    {
        use std::os::unix::ffi::OsStrExt;
        let c = std::ffi::CString::new(dir.as_os_str().as_bytes()).ok()?;
        let mut s: libc::statfs = unsafe { std::mem::zeroed() };
        // SAFETY: `c` is a valid NUL-terminated path and `s` a writable statfs.
        let rc = unsafe { libc::statfs(c.as_ptr(), &mut s) };
        if rc == 0 {
            #[allow(clippy::unnecessary_cast)]
            let f_type = (s.f_type as i64) & 0xFFFF_FFFF;
            return network_file_system(f_type);
        }
    }
    let _ = dir;
    None
}

/// Refuses a database directory on a network file system.
pub fn check_local_file_system(dir: &Path) -> Result<(), StoreError> {
    if dir.as_os_str().as_encoded_bytes().contains(&0) {
        return Err(StoreError::Invalid(format!("{}: path contains a NUL byte", dir.display())));
    }
    match network_file_system_of(dir) {
        Some(fs) => Err(StoreError::NetworkFileSystem { path: dir.display().to_string(), fs: fs.to_string() }),
        None => Ok(()),
    }
}

impl SqliteStore {
    /// Opens (creating and migrating if needed) the database at `path`.
    pub async fn open(path: &Path) -> Result<Self, StoreError> {
        let dir = match path.parent() {
            Some(p) if !p.as_os_str().is_empty() => p.to_path_buf(),
            _ => PathBuf::from("."),
        };
        if !dir.is_dir() {
            return Err(StoreError::Invalid(format!("{}: directory {} does not exist", path.display(), dir.display())));
        }
        check_local_file_system(&dir)?;
        let base = SqliteConnectOptions::new()
            .filename(path)
            .busy_timeout(BUSY_TIMEOUT)
            .synchronous(SqliteSynchronous::Normal)
            .foreign_keys(true)
            .pragma("temp_store", "memory")
            // 64 MiB page cache: a 10⁵-job submission touches several key indexes at random
            .pragma("cache_size", "-65536");
        // creation and migrations under an exclusive lock on `<db>-lock`, so processes that
        // start at once on a new file wait for the first one instead of racing its schema
        let lock = MigrationLock::acquire(path).await?;
        if !path.exists() {
            // WAL is a property of the file: set once, at creation
            let create = base.clone().create_if_missing(true).journal_mode(SqliteJournalMode::Wal);
            let pool = SqlitePoolOptions::new().max_connections(1).connect_with(create).await?;
            pool.close().await;
        }
        let writer = SqlitePoolOptions::new()
            .max_connections(1)
            .acquire_timeout(Duration::from_secs(120))
            .connect_with(base.clone())
            .await?;
        MIGRATOR.run(&writer).await?;
        drop(lock);
        let reader = SqlitePoolOptions::new()
            .max_connections(4)
            .acquire_timeout(Duration::from_secs(120))
            .connect_with(base.read_only(true))
            .await?;
        Ok(Self { writer, reader, path: path.to_path_buf() })
    }

    /// The database file.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// Closes both pools.
    pub async fn close(&self) {
        self.writer.close().await;
        self.reader.close().await;
    }

    async fn write(&self) -> Result<Transaction<'static, Sqlite>, StoreError> {
        Ok(self.writer.begin_with("BEGIN IMMEDIATE").await?)
    }

    /// Nothing to add to a look-up: `BEGIN IMMEDIATE` already holds the write lock.
    const SHARE_LOCK: &'static str = "";

    /// Nothing to lock: `BEGIN IMMEDIATE` already holds the write lock.
    const LOCK_INPUTS: Option<&'static str> = None;

    /// Pause between the transactions of a batched whole-graph update. SQLite's busy handler
    /// polls a waiting writer at most every 100 ms, so a gap longer than that lets a waiting
    /// worker's claim, heartbeat or acknowledgement in between two batches.
    const WRITE_GAP: Duration = Duration::from_millis(110);

    /// Whole-graph updates need no extra lock: `BEGIN IMMEDIATE` already holds the write lock.
    async fn lock_graph(_tx: &mut Transaction<'static, Sqlite>) -> Result<(), StoreError> {
        Ok(())
    }

    /// The claim: one `UPDATE … RETURNING` through the ready index, under the write lock
    /// (parameters: worker, lease end, now, n, alone). Each claim increments the lease epoch;
    /// a job backing off after a retryable failure waits for `retry_after`.
    fn claim_sql(kinds: &str, scope: &str) -> String {
        format!(
            "UPDATE jobs SET state = 'running', lease_owner = $1, lease_expires_at = $2, attempts = attempts + 1, \
               lease_epoch = lease_epoch + 1, started_at = $3 \
             WHERE id IN (SELECT id FROM jobs INDEXED BY jobs_ready \
                          WHERE state = 'pending' AND deps_left = 0 AND kind IN ({kinds}) \
                            AND (retry_after IS NULL OR retry_after <= $3) AND (NOT isolate OR $5){scope} \
                          ORDER BY id LIMIT $4) \
             RETURNING id, key, kind, seed, dphi, gamma, omega, parameters, attempts, lease_epoch, isolate"
        )
    }

    /// The store's clock for lease times: this host's (one host shares an SQLite file), read
    /// once per statement — never a client's own, possibly offset, clock.
    async fn clock<'e, E: sqlx::Executor<'e, Database = Sqlite>>(_on: E) -> Result<i64, StoreError> {
        Ok(host_clock_ms())
    }

    /// Folds the WAL back into the database (passive: never blocks readers or writers).
    async fn fold_wal(&self) -> Result<(), StoreError> {
        sqlx::query("PRAGMA wal_checkpoint(PASSIVE)").execute(&self.writer).await?;
        Ok(())
    }

    fn describe(&self) -> String {
        self.path.display().to_string()
    }
}

shared_store!(SqliteStore, Sqlite);

/// An exclusive `flock` on `<db>-lock` beside the database, held while the file is created
/// and migrated (released on drop). Where the directory is read-only and the database
/// exists, nothing can be created or migrated there, so none is needed.
struct MigrationLock(Option<std::fs::File>);

impl MigrationLock {
    async fn acquire(db: &Path) -> Result<Self, StoreError> {
        let mut name = db.as_os_str().to_os_string();
        name.push("-lock");
        let lock_path = PathBuf::from(name);
        let file = match std::fs::OpenOptions::new().create(true).truncate(false).write(true).open(&lock_path) {
            Ok(f) => f,
            Err(_) if db.exists() => return Ok(Self(None)),
            Err(e) => {
                return Err(StoreError::Invalid(format!(
                    "{}: cannot create the migration lock: {e}",
                    lock_path.display()
                )))
            }
        };
        let file = tokio::task::spawn_blocking(move || file.lock().map(|_| file))
            .await
            .map_err(|e| StoreError::Invalid(format!("{}: {e}", lock_path.display())))?
            .map_err(|e| StoreError::Invalid(format!("{}: cannot lock: {e}", lock_path.display())))?;
        Ok(Self(Some(file)))
    }
}

impl Drop for MigrationLock {
    fn drop(&mut self) {
        if let Some(f) = &self.0 {
            let _ = f.unlock();
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn network_file_systems_are_recognised() {
        assert_eq!(network_file_system(0x6969), Some("NFS"));
        assert_eq!(network_file_system(0xFF53_4D42), Some("CIFS"));
        assert_eq!(network_file_system(0xEF53), None, "ext4 is local");
        assert_eq!(network_file_system(0x0102_1994), None, "tmpfs is local");
        check_local_file_system(Path::new(".")).unwrap();
    }
}

shared_reads!(SqliteStore);

impl SqliteStore {
    /// Opens an existing database read-only: no creation, no migration, no write.
    pub async fn open_read_only(path: &Path) -> Result<Self, StoreError> {
        let options = SqliteConnectOptions::new().filename(path).busy_timeout(BUSY_TIMEOUT).read_only(true);
        let reader = SqlitePoolOptions::new().max_connections(1).connect_with(options).await?;
        Ok(Self { writer: reader.clone(), reader, path: path.to_path_buf() })
    }
}
