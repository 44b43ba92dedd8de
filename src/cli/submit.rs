//! `jamrheo submit FILE [--replace]`: validate a campaign (before touching the database), check
//! that its largest job fits the memory limit, expand its job graph and add the jobs that are
//! new — as a new revision of the campaign where its content changed (identical content: a
//! no-op; a pure extension: accepted; anything else refused unless `--replace`).

use super::db::{self, DbArgs};
use super::style::Format;
use anyhow::Result;
use jamrheo::engine::campaign;
use jamrheo::engine::graph;
use jamrheo::engine::store::{Revise, SubmitReport};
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

/// How a resubmission may change a campaign (`submit`, `run`, `slurm submit`).
#[derive(clap::Args, Clone, Debug, Default)]
pub struct ReviseArgs {
    /// Make this file the campaign's current revision even where it is not an extension of
    /// it: pending jobs that leave are cancelled, finished ones keep their files but leave the
    /// campaign's results.
    #[arg(long)]
    pub replace: bool,
}

impl ReviseArgs {
    pub fn revise(&self) -> Revise {
        if self.replace {
            Revise::Replace
        } else {
            Revise::Extend
        }
    }
}

/// Validates and submits `file` under the default memory limit; returns the report.
pub fn submit(
    rt: &tokio::runtime::Runtime,
    file: &Path,
    db_args: &DbArgs,
) -> Result<(campaign::Campaign, SubmitReport)> {
    submit_within(rt, file, db_args, &MemoryArgs::default(), Revise::Extend)
}

/// One line on what a submission did to its campaign.
pub fn report_line(r: &SubmitReport) -> String {
    let change = match r.change {
        "new" => "new".to_string(),
        "unchanged" => "unchanged".to_string(),
        "extension" => format!("+{} jobs", r.joined),
        _ => format!("replaced: +{} jobs, {} left ({} cancelled)", r.joined, r.left, r.cancelled),
    };
    format!("campaign {} revision {} ({change}): {} jobs, {} new", r.campaign, r.revision, r.jobs, r.new_jobs)
}

/// Validates `file`, refuses it if a job would exceed the memory limit, and submits it.
pub fn submit_within(
    rt: &tokio::runtime::Runtime,
    file: &Path,
    db_args: &DbArgs,
    memory: &MemoryArgs,
    revise: Revise,
) -> Result<(campaign::Campaign, SubmitReport)> {
    let c = campaign::load(file)?;
    c.check_memory(&campaign::MemoryLimit::resolve(memory.memory_limit.as_deref())?)?;
    let jobs = graph::expand(&c);
    // a campaign on packing files: the data directory is known before the store is created
    let data = c.packings.as_ref().map(|_| db_args.data_dir()).transpose()?;
    let store = db_args.open(rt, super::db::Access::Create)?;
    if let Some(data) = data {
        // staged before any job names them; a failure leaves the store without the campaign
        if let Err(e) = campaign::packings::stage(&c, &data) {
            rt.block_on(store.close());
            return Err(e.into());
        }
    }
    let report = rt.block_on(store.submit_as(&c, &jobs, revise));
    rt.block_on(store.close());
    Ok((c, report?))
}

/// `jamrheo submit`.
pub fn run(file: &Path, db_args: &DbArgs, memory: &MemoryArgs, revise: &ReviseArgs, format: Format) -> Result<()> {
    let rt = db::runtime()?;
    let (_, r) = submit_within(&rt, file, db_args, memory, revise.revise())?;
    super::style::print(format, &r, || println!("{}", report_line(&r)))
}
