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
//! NFS/CIFS/SMB/Lustre/GPFS/… are refused. Lease times come from the host's boot clock
//! (CLOCK_BOOTTIME from a base per boot recorded in `lease_clock`), never from a process's
//! wall clock, so a step of the wall clock steals no lease. Only jamrheo's databases (or
//! empty ones) are opened to write; [`SqliteStore::open_read_only`] never migrates.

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

/// Writes a consistent copy of the database (one read snapshot) into the new file $1.
const VACUUM_INTO: &str = include_str!("sql/sqlite/vacuum_into.sql");

/// Puts a database into WAL mode (a copy made by `VACUUM INTO` is not).
const SET_WAL: &str = include_str!("sql/sqlite/set_wal.sql");

/// Records the lease clock's base of boot $1 as $2 unless one is recorded.
const BOOT_BASE: &str = include_str!("sql/sqlite/boot_base.sql");

/// The lease clock's base of boot $1.
const READ_BOOT_BASE: &str = include_str!("sql/sqlite/read_boot_base.sql");

/// This boot's id (read once).
fn this_boot() -> &'static str {
    static BOOT: std::sync::OnceLock<String> = std::sync::OnceLock::new();
    BOOT.get_or_init(crate::engine::host::boot_id)
}

/// The names of the database's tables.
const TABLES: &str = include_str!("sql/sqlite/tables.sql");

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
    /// The database file and its WAL as this process opened them (device, inode), where it
    /// writes: a file deleted or replaced under the open connections is a lost database.
    files: std::sync::Arc<std::sync::Mutex<OpenFiles>>,
}

/// The database file and its `-wal` as first seen.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
struct OpenFiles {
    db: Option<FileId>,
    wal: Option<FileId>,
    /// Whether to check them (a writing process; a read-only one keeps no WAL of its own).
    watch: bool,
}

/// A file as the file system names it: its device and inode.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
struct FileId {
    device: u64,
    inode: u64,
}

/// The device and inode of a file, if it exists.
fn file_id(p: &Path) -> Option<FileId> {
    use std::os::unix::fs::MetadataExt;
    std::fs::metadata(p).ok().map(|m| FileId { device: m.dev(), inode: m.ino() })
}

/// `<db>` with `suffix` appended (`-wal`, `-shm`, `-lock`).
fn beside(db: &Path, suffix: &str) -> PathBuf {
    let mut name = db.as_os_str().to_os_string();
    name.push(suffix);
    PathBuf::from(name)
}

/// What the SQLite file at `path` holds, read through a read-only connection (nothing is
/// created or written; a file that is not SQLite at all is foreign).
pub(crate) async fn contents(path: &Path) -> Result<Contents, StoreError> {
    use sqlx::ConnectOptions;
    let options = SqliteConnectOptions::new().filename(path).busy_timeout(BUSY_TIMEOUT).read_only(true);
    let not_sqlite = |e: &sqlx::Error| match e {
        sqlx::Error::Database(d) => d.code().is_some_and(|c| c == "26") || d.message().contains("not a database"),
        _ => false,
    };
    let mut conn = match options.connect().await {
        Ok(c) => c,
        Err(e) if not_sqlite(&e) => return Ok(Contents::Foreign("not an SQLite database file".into())),
        Err(e) => return Err(e.into()),
    };
    let tables = sqlx::query_scalar::<_, String>(TABLES).fetch_all(&mut conn).await;
    let _ = sqlx::Connection::close(conn).await;
    match tables {
        Ok(t) => Ok(Contents::of(&t)),
        Err(e) if not_sqlite(&e) => Ok(Contents::Foreign("not an SQLite database file".into())),
        Err(e) => Err(e.into()),
    }
}

/// The last migration of this build.
fn latest_migration() -> i64 {
    MIGRATOR.iter().map(|m| m.version).max().unwrap_or(0)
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
        // only jamrheo's databases (or empty ones) are opened to write: a foreign file is left
        // byte for byte as it was, with no `-lock` file beside it
        if path.exists() {
            if let Contents::Foreign(what) = contents(path).await? {
                return Err(StoreError::Foreign { path: path.display().to_string(), what });
            }
        }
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
        if !path.exists() || contents(path).await? == Contents::Empty {
            // WAL is a property of the file: set once, at creation
            let create = base.clone().create_if_missing(true).journal_mode(SqliteJournalMode::Wal);
            let pool = SqlitePoolOptions::new().max_connections(1).connect_with(create).await?;
            pool.close().await;
        }
        // the one writer connection lives as long as the process: while it is open, SQLite
        // never deletes the WAL, so a WAL that vanishes was deleted by someone else
        let writer = SqlitePoolOptions::new()
            .max_connections(1)
            .min_connections(1)
            .idle_timeout(None)
            .max_lifetime(None)
            .acquire_timeout(Duration::from_secs(120))
            .connect_with(base.clone())
            .await?;
        MIGRATOR.run(&writer).await?;
        drop(lock);
        // the lease clock of this boot: the first process of the boot fixes its base
        sqlx::query(BOOT_BASE).bind(this_boot()).bind(host_clock_ms() - boot_clock_ms()).execute(&writer).await?;
        let reader = SqlitePoolOptions::new()
            .max_connections(4)
            .acquire_timeout(Duration::from_secs(120))
            .connect_with(base.read_only(true))
            .await?;
        let files = OpenFiles { db: file_id(path), wal: file_id(&beside(path, "-wal")), watch: true };
        let files = std::sync::Arc::new(std::sync::Mutex::new(files));
        Ok(SqlStore::new(SqliteBackend { writer, reader, path: path.to_path_buf(), files }))
    }

    /// The database file.
    pub fn path(&self) -> &Path {
        &self.backend.path
    }

    /// Opens an existing database read-only: no creation, no migration, no write. A file that
    /// is not jamrheo's, or whose schema is not this build's, is an error naming it.
    pub async fn open_read_only(path: &Path) -> Result<Self, StoreError> {
        let shown = path.display().to_string();
        match contents(path).await? {
            Contents::Jamrheo => {}
            Contents::Empty => return Err(StoreError::Foreign { path: shown, what: "an empty database".into() }),
            Contents::Foreign(what) => return Err(StoreError::Foreign { path: shown, what }),
        }
        let options = SqliteConnectOptions::new().filename(path).busy_timeout(BUSY_TIMEOUT).read_only(true);
        let reader = SqlitePoolOptions::new().max_connections(1).connect_with(options).await?;
        let applied: i64 = sqlx::query_scalar(super::sql::APPLIED_MIGRATIONS).fetch_one(&reader).await?;
        if let Err(e) = check_schema(&shown, applied, latest_migration()) {
            reader.close().await;
            return Err(e);
        }
        let files = std::sync::Arc::new(std::sync::Mutex::new(OpenFiles::default()));
        Ok(SqlStore::new(SqliteBackend { writer: reader.clone(), reader, path: path.to_path_buf(), files }))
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
        super::sql::grid(&super::sql::fill(CLAIM, &[("kinds", kinds), ("scope", scope)]))
    }

    /// The host's boot clock (one host shares an SQLite file) on the wall-clock scale: the
    /// boot's base, recorded by its first process, plus CLOCK_BOOTTIME — the same in every
    /// process of the boot, counting suspends, and never stepped with the wall clock.
    async fn clock(on: &mut SqliteConnection) -> Result<i64, StoreError> {
        let base: Option<i64> = sqlx::query_scalar(READ_BOOT_BASE).bind(this_boot()).fetch_optional(&mut *on).await?;
        let boot = boot_clock_ms();
        Ok(base.unwrap_or_else(|| host_clock_ms() - boot) + boot)
    }

    async fn fold_wal(&self) -> Result<(), StoreError> {
        sqlx::query(WAL_CHECKPOINT).execute(&self.writer).await?;
        Ok(())
    }

    fn describe(&self) -> String {
        self.path.display().to_string()
    }

    /// The database file and its WAL must be the ones this process opened: SQLite does not
    /// notice a `-wal` deleted under its open connections, and what it held since the last
    /// checkpoint would be lost to every other process (which would see an older database).
    fn check_files(&self) -> Result<(), StoreError> {
        let mut f = self.files.lock().map_err(|_| StoreError::Invalid("file check poisoned".into()))?;
        if !f.watch {
            return Ok(());
        }
        let wal_path = beside(&self.path, "-wal");
        let (db, wal) = (file_id(&self.path), file_id(&wal_path));
        let vanished = |what: String| Err(StoreError::Vanished { path: self.path.display().to_string(), what });
        if db != f.db {
            return vanished(format!("the database file {}", self.path.display()));
        }
        match (f.wal, wal) {
            (None, w) => f.wal = w,
            (Some(a), Some(b)) if a == b => {}
            (Some(_), _) => return vanished(format!("its write-ahead log {}", wal_path.display())),
        }
        Ok(())
    }

    /// SQLite's `VACUUM INTO`: one read snapshot, taken beside running workers, which it does
    /// not block, in WAL mode like the original; `to` must not exist. Restoring is putting the
    /// copy in the database's place (with no `-wal` or `-shm` beside it) while no process has
    /// it open.
    async fn backup(&self, to: &Path) -> Result<(), StoreError> {
        if to.exists() {
            return Err(StoreError::Invalid(format!("{}: exists; a backup is written to a new file", to.display())));
        }
        let target = to.to_str().ok_or_else(|| StoreError::Invalid(format!("{}: not UTF-8", to.display())))?;
        sqlx::query(VACUUM_INTO).bind(target).execute(&self.reader).await?;
        let copy = SqliteConnectOptions::new().filename(to).busy_timeout(BUSY_TIMEOUT);
        let pool = SqlitePoolOptions::new().max_connections(1).connect_with(copy).await?;
        sqlx::query(SET_WAL).execute(&pool).await?;
        pool.close().await;
        Ok(())
    }

    async fn record_slurm_job(&self, _: &str, _: &str, _: &str, _: &str) -> Result<(), StoreError> {
        Err(StoreError::Invalid("Slurm jobs are recorded in a PostgreSQL store only".into()))
    }

    async fn slurm_jobs(&self, _: &str) -> Result<Vec<SlurmJob>, StoreError> {
        Ok(Vec::new())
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
        let lock_path = beside(db, "-lock");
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
