//! `jamrheo plan FILE [-j K] [--format table|csv|json]` (and `submit --dry-run`): what a campaign
//! would cost before it is submitted. Validates the file, expands its job graph, compares it
//! with the job store (opened read-only; a database that does not exist is not created) and
//! prints per protocol the jobs of the expansion, those already done, those shared with other
//! campaigns and those new; the estimated core-hours, the wall time on K kernel threads and
//! the memory per job, from `engine::cost` (coefficients fitted to the store's measured job
//! times where it has enough, else the built-in calibration). Writes nothing.

use super::db::{self, DbArgs};
use anyhow::Result;
use jamrheo::engine::campaign;
use jamrheo::engine::plan::{oversubscription_warning, render, Plan};
use jamrheo::engine::store::{JobSummary, StoreError};
use jamrheo::protocol::step::names::FORCE_EVALUATIONS;
use std::collections::HashMap;
use std::path::Path;

/// `jamrheo plan` flags.
#[derive(clap::Args, Clone, Debug)]
pub struct PlanArgs {
    /// Campaign file (TOML, version = 1; see campaigns/).
    pub file: std::path::PathBuf,
    #[command(flatten)]
    pub db: DbArgs,
    /// Kernel threads the campaign would run on (1 … 1024; default: all cores).
    #[arg(short = 'j', long)]
    pub threads: Option<usize>,
    #[command(flatten)]
    pub output: super::style::FormatArgs,
}

/// What a store measured: its jobs, their force evaluations by job key, and the database's name.
type Recorded = (Vec<JobSummary>, HashMap<String, f64>, Option<String>);

/// What the store at `db` measured (nothing, and no name, where it does not exist; opened
/// read-only).
fn recorded(db_args: &DbArgs) -> Result<Recorded> {
    if !db_args.exists() {
        return Ok((Vec::new(), HashMap::new(), None));
    }
    let rt = db::runtime()?;
    let store = db_args.open(&rt, db::Access::ReadOnly)?;
    let read = rt.block_on(async { Ok::<_, StoreError>((store.job_summaries().await?, store.all_results().await?)) });
    rt.block_on(store.close());
    let (summaries, results) = read?;
    let evaluations = results.into_iter().filter(|r| r.name == FORCE_EVALUATIONS).map(|r| (r.key, r.value)).collect();
    Ok((summaries, evaluations, Some(db_args.display())))
}

/// Builds the plan of `file` against the store at `db` (read-only; absent is fine).
pub fn plan(file: &Path, db_args: &DbArgs, threads: usize) -> Result<Plan> {
    let (summaries, evaluations, database) = recorded(db_args)?;
    Ok(jamrheo::engine::plan::plan(&campaign::load(file)?, &summaries, &evaluations, database, threads))
}

/// `jamrheo plan`.
pub fn run(a: &PlanArgs) -> Result<()> {
    let threads = super::style::threads(a.threads)?;
    let cores = std::thread::available_parallelism().map(|n| n.get()).unwrap_or(1);
    if let Some(w) = oversubscription_warning(threads, cores) {
        eprintln!("{w}");
    }
    let p = plan(&a.file, &a.db, threads)?;
    super::style::print(a.output.get(), &p, || print!("{}", render(&p)))
}
