//! The SQLite backend: one SQLite file through sqlx.
//!
//! Connections: one writer (a pool of exactly one connection, so this process never contends
//! with itself) and a read pool (`read_only`). Every connection gets its pragmas from the
//! connect options (`busy_timeout` 10 s, `synchronous = NORMAL`, `foreign_keys`); WAL is set
//! once, when the file is created. Every write is a `BEGIN IMMEDIATE` transaction, so a
//! read-then-write never fails to upgrade its lock; other processes wait on `busy_timeout`.
//! A claim is one `UPDATE … WHERE id IN (SELECT … LIMIT n) RETURNING …` (`sql/sqlite/claim.sql`);
//! acknowledgements only apply while the lease owner still matches (the statements shared
//! with PostgreSQL are in `sql/`, the operations around them in `shared.rs`). The schema is
//! `migrations/sqlite/` (run by `sqlx::migrate!` on open, under an exclusive `flock` on
//! `<db>-lock`, so many processes may open a new file at once). Whole-graph updates run in
//! short batches, with a pause between them ([`Backend::WRITE_GAP`]). Files on
//! NFS/CIFS/SMB/Lustre/GPFS/… are refused.

use super::backend::Backend;
use super::shared::SqlStore;
use super::*;
use sqlx::sqlite::{SqliteConnectOptions, SqliteJournalMode, SqlitePoolOptions, SqliteSynchronous};
use sqlx::{Pool, Sqlite, SqliteConnection, SqlitePool, Transaction};
use std::path::{Path, PathBuf};

/// The claim (see [`Backend::claim`]): one `UPDATE … RETURNING` through the ready index, under
/// the write lock.
pub(crate) const CLAIM: &str = include_str!("sql/sqlite/claim.sql");

/// Begins a write transaction holding the write lock from the start.
const BEGIN_IMMEDIATE: &str = include_str!("sql/sqlite/begin_immediate.sql");

/// Folds the WAL back into the database, never blocking readers or writers.
const WAL_CHECKPOINT: &str = include_str!("sql/sqlite/wal_checkpoint.sql");

/// The schema, embedded at build time.
pub static MIGRATOR: sqlx::migrate::Migrator = sqlx::migrate!("migrations/sqlite");

/// Busy timeout of every connection (≥ 10 s: longer than any batch of writes holds the lock).
pub const BUSY_TIMEOUT: Duration = Duration::from_secs(10);

/// The SQLite backend: its pools and its file.
#[derive(Clone)]
pub struct SqliteBackend {
    writer: SqlitePool,
    reader: SqlitePool,
    path: PathBuf,
}

/// The SQLite job store.
pub type SqliteStore = SqlStore<SqliteBackend>;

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
        Ok(SqlStore::new(SqliteBackend { writer, reader, path: path.to_path_buf() }))
    }

    /// The database file.
    pub fn path(&self) -> &Path {
        &self.backend.path
    }

    /// Opens an existing database read-only: no creation, no migration, no write.
    pub async fn open_read_only(path: &Path) -> Result<Self, StoreError> {
        let options = SqliteConnectOptions::new().filename(path).busy_timeout(BUSY_TIMEOUT).read_only(true);
        let reader = SqlitePoolOptions::new().max_connections(1).connect_with(options).await?;
        Ok(SqlStore::new(SqliteBackend { writer: reader.clone(), reader, path: path.to_path_buf() }))
    }
}

impl Backend for SqliteBackend {
    type Db = Sqlite;

    /// Nothing to add to a look-up: `BEGIN IMMEDIATE` already holds the write lock.
    const SHARE_LOCK: &'static str = "";

    /// Nothing to lock: `BEGIN IMMEDIATE` already holds the write lock.
    const LOCK_INPUTS: Option<&'static str> = None;

    /// SQLite's busy handler polls a waiting writer at most every 100 ms, so a gap longer than
    /// that lets a waiting worker's claim, heartbeat or acknowledgement in between two batches.
    const WRITE_GAP: Duration = Duration::from_millis(110);

    fn writer(&self) -> &Pool<Sqlite> {
        &self.writer
    }

    fn reader(&self) -> &Pool<Sqlite> {
        &self.reader
    }

    /// `BEGIN IMMEDIATE`: the write lock from the start, so a read-then-write never fails to
    /// upgrade.
    async fn write(&self) -> Result<Transaction<'static, Sqlite>, StoreError> {
        Ok(self.writer.begin_with(BEGIN_IMMEDIATE).await?)
    }

    /// Whole-graph updates need no extra lock: `BEGIN IMMEDIATE` already holds the write lock.
    async fn lock_graph(_tx: &mut Transaction<'static, Sqlite>) -> Result<(), StoreError> {
        Ok(())
    }

    fn claim(kinds: &str, scope: &str) -> String {
        super::sql::fill(CLAIM, &[("kinds", kinds), ("scope", scope)])
    }

    /// This host's clock (one host shares an SQLite file), read once per statement — never a
    /// client's own, possibly offset, clock.
    async fn clock(_on: &mut SqliteConnection) -> Result<i64, StoreError> {
        Ok(host_clock_ms())
    }

    async fn fold_wal(&self) -> Result<(), StoreError> {
        sqlx::query(WAL_CHECKPOINT).execute(&self.writer).await?;
        Ok(())
    }

    fn describe(&self) -> String {
        self.path.display().to_string()
    }

    async fn close(&self) {
        self.writer.close().await;
        self.reader.close().await;
    }
}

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
