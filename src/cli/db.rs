//! Shared pieces of the engine subcommands: the `--db` flag (env `JAMRHEO_DB`), the data
//! directory beside the database, the tokio runtime (database and heartbeats only), and
//! opening the store.

use anyhow::{Context, Result};
use jamrheo::engine::store::sqlite::SqliteStore;
use std::path::{Path, PathBuf};

/// The job database.
#[derive(clap::Args, Clone, Debug)]
pub struct DbArgs {
    /// Job database (SQLite, on a local disk); result files go to `<db stem>.data/` beside it.
    #[arg(long, env = "JAMRHEO_DB", default_value = "jamrheo.db")]
    pub db: PathBuf,
}

/// `./jamrheo.db` → `./jamrheo.data`.
pub fn data_dir(db: &Path) -> PathBuf {
    db.with_extension("data")
}

/// A small runtime: the kernels run on their own OS threads.
pub fn runtime() -> Result<tokio::runtime::Runtime> {
    tokio::runtime::Builder::new_multi_thread()
        .worker_threads(2)
        .enable_all()
        .build()
        .context("starting the tokio runtime")
}

/// Opens (creating and migrating) the store.
pub fn open(rt: &tokio::runtime::Runtime, db: &Path) -> Result<SqliteStore> {
    rt.block_on(SqliteStore::open(db)).with_context(|| format!("opening {}", db.display()))
}
