//! `jamrheo cancel (--campaign C … | --all)`: cancel unfinished jobs that no other live
//! campaign shares (running ones are abandoned at their next heartbeat).

use super::db::{self, DbArgs};
use anyhow::{bail, Result};

/// `jamrheo cancel`.
pub fn run(db_args: &DbArgs, campaigns: &[String], all: bool) -> Result<()> {
    if campaigns.is_empty() && !all {
        bail!("cancel needs --campaign NAME or --all");
    }
    let rt = db::runtime()?;
    let store = db_args.open(&rt, super::db::Access::Existing)?;
    let n = if all {
        rt.block_on(store.cancel(None))?
    } else {
        db::each_campaign(&rt, campaigns, |c| store.cancel(Some(c)))?
    };
    rt.block_on(store.close());
    println!("cancelled {n} jobs");
    Ok(())
}
