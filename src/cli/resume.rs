//! `jamrheo resume [--campaign C …]`: requeue expired leases, jobs of dead workers on this host,
//! and retryable failures (of the given campaigns only, if any), and repair every runnable job's count of unfinished inputs and blocked
//! state (then `jamrheo work` continues them from their checkpoints).

use super::db::{self, DbArgs};
use anyhow::Result;
use jamrheo::engine::worker;

/// `jamrheo resume`.
pub fn run(db_args: &DbArgs, max_crashes: i64, campaigns: &[String]) -> Result<()> {
    let rt = db::runtime()?;
    let store = db_args.open(&rt, super::db::Access::Existing)?;
    let leases = rt.block_on(worker::reclaim(&*store, &worker::hostname(), max_crashes, None))?;
    let retried = if campaigns.is_empty() {
        rt.block_on(store.requeue_retryable(None))?
    } else {
        db::each_campaign(&rt, campaigns, |c| store.requeue_retryable(Some(c)))?
    };
    let repaired = rt.block_on(store.repair_inputs())?;
    rt.block_on(store.close());
    println!("requeued {leases} jobs with expired or dead leases and {retried} retryable failures; repaired {repaired} jobs (unfinished-input counts, blocks)");
    Ok(())
}
