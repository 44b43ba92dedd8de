//! `jamrheo retry --failed [--campaign C …]`: requeue failed and dead jobs (counters reset) and
//! unblock their dependants.

use super::db::{self, DbArgs};
use anyhow::{bail, Result};

/// `jamrheo retry`.
pub fn run(db_args: &DbArgs, failed: bool, campaigns: &[String]) -> Result<()> {
    if !failed {
        bail!("retry needs --failed (requeue failed and dead jobs)");
    }
    let rt = db::runtime()?;
    let store = db_args.open(&rt, super::db::Access::Existing)?;
    let n = if campaigns.is_empty() {
        rt.block_on(store.retry_failed(None))?
    } else {
        db::each_campaign(&rt, campaigns, |c| store.retry_failed(Some(c)))?
    };
    rt.block_on(store.close());
    println!("requeued {n} failed or dead jobs");
    Ok(())
}
