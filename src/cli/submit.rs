//! `jamrheo submit FILE`: validate a campaign (before touching the database), check that its
//! largest job fits the memory limit, expand its job graph and add the jobs that are new.

use super::db::{self, DbArgs};
use super::style::Format;
use anyhow::Result;
use jamrheo::engine::campaign;
use jamrheo::engine::graph;
use jamrheo::engine::store::{JobStore, SubmitReport};
use std::path::Path;

/// The memory limit of one job (`submit`, `run`).
#[derive(clap::Args, Clone, Debug, Default)]
pub struct MemoryArgs {
    /// Largest memory one job may need, by its estimate from N (docs/CLUSTER.md): bytes with
    /// K/M/G/T (powers of 1024) or a percentage of the physical memory; a campaign with a
    /// larger job is refused [env: JAMRHEO_MEMORY_LIMIT; default: 50%].
    #[arg(long, value_name = "BYTES|PERCENT")]
    pub memory_limit: Option<String>,
}

/// Validates and submits `file` under the default memory limit; returns the report.
pub fn submit(rt: &tokio::runtime::Runtime, file: &Path, db_args: &DbArgs) -> Result<(campaign::Campaign, SubmitReport)> {
    submit_within(rt, file, db_args, &MemoryArgs::default())
}

/// Validates `file`, refuses it if a job would exceed the memory limit, and submits it.
pub fn submit_within(
    rt: &tokio::runtime::Runtime,
    file: &Path,
    db_args: &DbArgs,
    memory: &MemoryArgs,
) -> Result<(campaign::Campaign, SubmitReport)> {
    let c = campaign::load(file)?;
    c.check_memory(&campaign::MemoryLimit::resolve(memory.memory_limit.as_deref())?)?;
    let jobs = graph::expand(&c);
    let store = db::open_or_create(rt, db_args)?;
    let report = rt.block_on(store.submit(&c, &jobs))?;
    rt.block_on(store.close());
    Ok((c, report))
}

/// `jamrheo submit`.
pub fn run(file: &Path, db_args: &DbArgs, memory: &MemoryArgs, format: Format) -> Result<()> {
    let rt = db::runtime()?;
    let (_, r) = submit_within(&rt, file, db_args, memory)?;
    let summary = serde_json::json!({"campaign": r.campaign, "jobs": r.jobs, "new_jobs": r.new_jobs});
    super::style::print(format, &summary, || println!("campaign {}: {} jobs, {} new", r.campaign, r.jobs, r.new_jobs))
}
