//! `jamrheo backup OUT`: a consistent copy of the SQLite job database in the new file OUT,
//! taken beside running workers (SQLite's `VACUUM INTO`: one read snapshot). Restore by
//! putting it in the database's place while no process has the database open
//! (docs/engine.md).

use super::db::{self, DbArgs};
use anyhow::{Context, Result};
use std::path::Path;

/// `jamrheo backup`.
pub fn run(db_args: &DbArgs, out: &Path) -> Result<()> {
    let rt = db::runtime()?;
    let store = db_args.open(&rt, super::db::Access::ReadOnly)?;
    let done = rt.block_on(store.backup(out)).with_context(|| format!("backing up {}", db_args.display()));
    rt.block_on(store.close());
    done?;
    println!("backed up {} to {}", db_args.display(), out.display());
    Ok(())
}
