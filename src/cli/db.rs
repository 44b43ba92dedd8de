//! Shared pieces of the engine subcommands: the `--db` flag (env `JAMRHEO_DB`: an SQLite file
//! or a `postgres://` URL, parsed once into a `Location`), the data directory (`--data`, env
//! `JAMRHEO_DATA`; beside an SQLite file by default), the tokio runtime (database and
//! heartbeats only), and opening the store (`Store::open`).

use anyhow::{bail, Context, Result};
pub use jamrheo::engine::store::Access;
use jamrheo::engine::store::{Location, Store};
use std::path::PathBuf;

/// `--db`'s value parser: every value is a location (one that cannot be opened is refused
/// when it is, without showing it).
fn location(db: &str) -> Result<Location, std::convert::Infallible> {
    db.parse()
}

/// The job database.
#[derive(clap::Args, Clone, Debug)]
pub struct DbArgs {
    /// Job database: an SQLite file on a local disk, or postgres://user@host[:port]/db for
    /// workers on many nodes.
    #[arg(long, env = "JAMRHEO_DB", hide_env_values = true, default_value = "jamrheo.db", value_parser = location)]
    pub db: Location,
    /// Directory of result and checkpoint files (default: `<db stem>.data/` beside an SQLite
    /// file; required with PostgreSQL, on a file system every worker sees).
    #[arg(long, env = "JAMRHEO_DATA", hide_env_values = true)]
    pub data: Option<PathBuf>,
}

impl DbArgs {
    /// The data directory: `--data`, else beside the SQLite file (`./jamrheo.db` → `./jamrheo.data`).
    pub fn data_dir(&self) -> Result<PathBuf> {
        match (&self.data, self.db.default_data_dir()) {
            (Some(d), _) => Ok(d.clone()),
            (None, Some(d)) => Ok(d),
            (None, None) => {
                bail!("--data is required with a PostgreSQL database (a directory every worker sees; env JAMRHEO_DATA)")
            }
        }
    }

    /// Whether the database exists (a server is assumed to).
    pub fn exists(&self) -> bool {
        self.db.exists()
    }

    /// For messages (no password).
    pub fn display(&self) -> String {
        self.db.display()
    }

    /// Opens the store for `access`, unless it holds no jobs while the data directory holds
    /// results (a lost database).
    pub fn open(&self, rt: &tokio::runtime::Runtime, access: Access) -> Result<Store> {
        let store =
            rt.block_on(Store::open(&self.db, access)).with_context(|| format!("opening {}", self.display()))?;
        if let Ok(data) = self.data_dir() {
            if let Err(e) = rt.block_on(store.check_recorded(&data)) {
                rt.block_on(store.close());
                return Err(e.into());
            }
        }
        Ok(store)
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
