//! `jamrheo run FILE`: submit + work until done + the campaign's summary (`analysis::summary`:
//! its jobs by state and the aggregated moduli, the numbers of `jamrheo query moduli`).

use super::db;
use super::work::WorkArgs;
use anyhow::Result;
use jamrheo::analysis::summary;
use jamrheo::engine::store::JobFilter;
use std::path::Path;

/// `jamrheo run FILE`.
pub fn run(
    file: &Path,
    a: &WorkArgs,
    memory: &super::submit::MemoryArgs,
    revise: &super::submit::ReviseArgs,
) -> Result<()> {
    let rt = db::runtime()?;
    let (c, report) = super::submit::submit_within(&rt, file, &a.db, memory, revise.revise())?;
    super::style::info(super::submit::report_line(&report));
    let mut scoped = a.clone();
    if !scoped.campaigns.contains(&c.name) {
        scoped.campaigns.push(c.name.clone());
    }
    let (summary, unsuccessful) = super::work::work(&rt, &scoped)?;
    let store = a.db.open(&rt, super::db::Access::Existing)?;
    let jobs = rt.block_on(store.campaign_jobs(&c.name, &JobFilter::default()))?;
    let status = rt.block_on(store.status(Some(&c.name)))?;
    rt.block_on(store.close());
    if summary.interrupted > 0 {
        eprintln!(
            "interrupted: {} jobs checkpointed; `jamrheo run` again (or `jamrheo work`) continues",
            summary.interrupted
        );
    }
    print!("{}", summary::campaign(&c.name, &jobs, &status));
    super::work::verdict(&unsuccessful)
}
