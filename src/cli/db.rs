//! Shared pieces of the engine subcommands: the `--db` flag (env `JAMRHEO_DB`: an SQLite file
//! or a `postgres://` URL), the data directory (`--data`, env `JAMRHEO_DATA`; beside an
//! SQLite file by default), the tokio runtime (database and heartbeats only), and opening
//! the store through the library's factory.

use anyhow::{bail, Context, Result};
use jamrheo::engine::store::{open_existing_store, open_store, open_store_read_only, Location, Store};
use std::path::PathBuf;

/// The job database.
#[derive(clap::Args, Clone, Debug)]
pub struct DbArgs {
    /// Job database: an SQLite file on a local disk, or postgres://user@host[:port]/db for
    /// workers on many nodes.
    #[arg(long, env = "JAMRHEO_DB", hide_env_values = true, default_value = "jamrheo.db")]
    pub db: String,
    /// Directory of result and checkpoint files (default: `<db stem>.data/` beside an SQLite
    /// file; required with PostgreSQL, on a file system every worker sees).
    #[arg(long, env = "JAMRHEO_DATA", hide_env_values = true)]
    pub data: Option<PathBuf>,
}

impl DbArgs {
    /// Where the store lives.
    pub fn location(&self) -> Location {
        Location::parse(&self.db)
    }

    /// The data directory: `--data`, else beside the SQLite file (`./jamrheo.db` → `./jamrheo.data`).
    pub fn data_dir(&self) -> Result<PathBuf> {
        match (&self.data, self.location().default_data_dir()) {
            (Some(d), _) => Ok(d.clone()),
            (None, Some(d)) => Ok(d),
            (None, None) => {
                bail!("--data is required with a PostgreSQL database (a directory every worker sees; env JAMRHEO_DATA)")
            }
        }
    }

    /// Whether the database exists (a server is assumed to).
    pub fn exists(&self) -> bool {
        self.location().exists()
    }

    /// For messages (no password).
    pub fn display(&self) -> String {
        self.location().display()
    }
}

/// A small runtime: the kernels run on their own OS threads.
pub fn runtime() -> Result<tokio::runtime::Runtime> {
    tokio::runtime::Builder::new_multi_thread()
        .worker_threads(2)
        .enable_all()
        .build()
        .context("starting the tokio runtime")
}

/// Opens an existing store (migrating it if needed); an SQLite file that does not exist is
/// an error naming the path (every command but `submit` and `run`).
pub fn open(rt: &tokio::runtime::Runtime, db: &DbArgs) -> Result<Store> {
    refuse_directory(db)?;
    if !db.exists() {
        bail!("{}: no such database (check --db or JAMRHEO_DB; `jamrheo submit` creates one)", db.display());
    }
    let store = rt.block_on(open_existing_store(&db.db)).with_context(|| format!("opening {}", db.display()))?;
    recorded(rt, db, store)
}

/// Opens an existing store to read only (`status`, `query`, `report`, `validate`): nothing is
/// created or migrated; a file that is not a jamrheo database is an error, left unchanged.
pub fn open_read(rt: &tokio::runtime::Runtime, db: &DbArgs) -> Result<Store> {
    refuse_directory(db)?;
    let store = rt.block_on(open_store_read_only(&db.db)).with_context(|| format!("opening {}", db.display()))?;
    recorded(rt, db, store)
}

/// Opens the store, creating and migrating an SQLite file that does not exist yet
/// (`submit`, and `run` through it).
pub fn open_or_create(rt: &tokio::runtime::Runtime, db: &DbArgs) -> Result<Store> {
    refuse_directory(db)?;
    let store = rt.block_on(open_store(&db.db)).with_context(|| format!("opening {}", db.display()))?;
    recorded(rt, db, store)
}

/// `store`, unless it holds no jobs while the data directory holds results (a lost database).
fn recorded(rt: &tokio::runtime::Runtime, db: &DbArgs, store: Store) -> Result<Store> {
    if let Ok(data) = db.data_dir() {
        if let Err(e) = rt.block_on(store.check_recorded(&data)) {
            rt.block_on(store.close());
            return Err(e.into());
        }
    }
    Ok(store)
}

/// A directory given as the SQLite file: said as such (SQLite only says "unable to open
/// database file").
pub fn refuse_directory(db: &DbArgs) -> Result<()> {
    if let Location::Sqlite(p) = db.location() {
        if p.is_dir() {
            bail!("{}: a directory, not a database file (check --db or JAMRHEO_DB)", p.display());
        }
    }
    Ok(())
}

/// Applies a store update to each of `campaigns` in turn; returns the jobs changed in all.
pub fn each_campaign<'a, F, Fut>(rt: &tokio::runtime::Runtime, campaigns: &'a [String], mut update: F) -> Result<usize>
where
    F: FnMut(&'a str) -> Fut,
    Fut: std::future::Future<Output = Result<usize, jamrheo::engine::store::StoreError>>,
{
    let mut n = 0;
    for c in campaigns {
        n += rt.block_on(update(c))?;
    }
    Ok(n)
}
