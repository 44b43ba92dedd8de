//! `jamrheo validate FILE… [--out DIR]`: runs (or resumes) the validation campaigns — one per
//! system size N, e.g. validation.toml (N = 256) and the finite-size members — then
//! regenerates `DIR/VALIDATION.md` (`analysis::validation_page`). With `--analyse-only` no
//! job runs: the page is made from whatever results exist, and a campaign's unfinished jobs are
//! counted in its line.

use super::db;
use super::query;
use super::work::WorkArgs;
use anyhow::Result;
use jamrheo::analysis::bootstrap::Bootstrap;
use jamrheo::analysis::validation_page::{self, Provenance, SizeCampaign};
use jamrheo::engine::campaign::Campaign;
use jamrheo::engine::store::{JobFilter, JobState};
use std::path::PathBuf;
use std::time::Instant;

/// `jamrheo validate` flags.
#[derive(clap::Args, Clone, Debug)]
pub struct ValidateArgs {
    /// The validation campaigns, one per N (campaigns/validation.toml and the finite-size
    /// members campaigns/validation-large*.toml).
    #[arg(required = true)]
    pub files: Vec<PathBuf>,
    /// Directory of VALIDATION.md and its figures (validation/).
    #[arg(short, long, default_value = "docs")]
    pub out: PathBuf,
    /// Make the page from the results that exist, running no job.
    #[arg(long)]
    pub analyse_only: bool,
    /// Bootstrap resamples over seeds per campaign (the uncertainty of every row), 100 … 100000.
    #[arg(long, default_value_t = 1000)]
    pub resamples: usize,
    /// Seed of the bootstrap.
    #[arg(long, default_value_t = 1)]
    pub bootstrap_seed: u64,
    #[command(flatten)]
    pub work: WorkArgs,
}

/// Runs the campaigns' jobs (unless `--analyse-only`); `false` when a signal interrupted them.
fn work(rt: &tokio::runtime::Runtime, a: &ValidateArgs, campaigns: &[Campaign]) -> Result<bool> {
    if a.analyse_only {
        return Ok(true);
    }
    let mut scoped = a.work.clone();
    scoped.campaigns.extend(campaigns.iter().map(|c| c.name.clone()).filter(|n| !a.work.campaigns.contains(n)));
    let (summary, _) = super::work::work(rt, &scoped)?;
    if summary.interrupted > 0 {
        eprintln!("interrupted: {} jobs checkpointed; `jamrheo validate` again continues", summary.interrupted);
        return Ok(false);
    }
    Ok(true)
}

/// What the page reads of each campaign, from the store in one connection, then the files.
fn read(rt: &tokio::runtime::Runtime, a: &ValidateArgs, campaigns: Vec<Campaign>) -> Result<Vec<SizeCampaign>> {
    let store = a.work.db.open(rt, super::db::Access::ReadOnly)?;
    let read = rt.block_on(async {
        let summaries = store.job_summaries().await?;
        let mut reads = Vec::new();
        for c in campaigns {
            let jobs = store.campaign_jobs(&c.name, &JobFilter::default()).await?;
            let status = store.status(Some(&c.name)).await?;
            reads.push((c, jobs, status));
        }
        Ok::<_, jamrheo::engine::store::StoreError>((summaries, reads))
    });
    rt.block_on(store.close());
    let (summaries, reads) = read?;
    let mut out = Vec::new();
    for (c, jobs, status) in reads {
        let succeeded: Vec<_> =
            summaries.iter().filter(|j| j.state == JobState::Succeeded && j.campaigns.contains(&c.name)).collect();
        out.push(SizeCampaign {
            dataset: query::dataset(&a.work.db, jobs)?,
            status,
            wall_seconds: succeeded.iter().map(|j| j.wall_seconds).sum(),
            cpu_seconds: succeeded.iter().filter_map(|j| j.cpu_seconds).sum(),
            seeds: c.seeds.len(),
            n: c.n,
            file: c.file,
            name: c.name,
        });
    }
    Ok(out)
}

/// `jamrheo validate`.
pub fn run(a: &ValidateArgs) -> Result<()> {
    let bootstrap = Bootstrap::new(a.resamples, a.bootstrap_seed)?;
    let rt = db::runtime()?;
    let mut campaigns = Vec::new();
    for file in &a.files {
        let (campaign, report) = super::submit::submit(&rt, file, &a.work.db)?;
        super::style::info(format!(
            "campaign {}: N = {}, {} jobs, {} new",
            report.campaign, campaign.n, report.jobs, report.new_jobs
        ));
        campaigns.push(campaign);
    }
    let started = Instant::now();
    if !work(&rt, a, &campaigns)? {
        return Ok(());
    }
    let files: Vec<String> = a.files.iter().map(|f| f.display().to_string()).collect();
    let provenance = Provenance { files: &files, wall_seconds: started.elapsed().as_secs_f64() };
    let sizes = read(&rt, a, campaigns)?;
    let (page, k) = validation_page::write(&a.out, &provenance, &sizes, &bootstrap, |c| {
        super::style::info(format!("campaign {}: bootstrap over seeds, {} resamples", c.name, a.resamples))
    })?;
    super::style::info(format!(
        "validation: {} agree, {} disagree, {} not testable, {} not measured, {} rows → {}",
        k.agree,
        k.disagree,
        k.untestable,
        k.unmeasured,
        k.rows,
        page.display()
    ));
    Ok(())
}
