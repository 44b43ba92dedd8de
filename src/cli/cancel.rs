//! `jamrheo cancel (--campaign C | --all)`: cancel unfinished jobs that no other live
//! campaign shares (running ones are abandoned at their next heartbeat).

use super::db::{self, DbArgs};
use anyhow::{bail, Result};
use jamrheo::engine::store::JobStore;

/// `jamrheo cancel`.
pub fn run(db_args: &DbArgs, campaign: Option<&str>, all: bool) -> Result<()> {
    if campaign.is_none() && !all {
        bail!("cancel needs --campaign NAME or --all");
    }
    let rt = db::runtime()?;
    let store = db::open(&rt, db_args)?;
    let n = rt.block_on(store.cancel(campaign))?;
    rt.block_on(store.close());
    println!("cancelled {n} jobs");
    Ok(())
}
