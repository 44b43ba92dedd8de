//! `jamrheo validate FILE… [--out DIR]`: runs (or resumes) the validation campaigns — one per
//! system size N, e.g. validation.toml (N = 256) and the finite-size members — then
//! regenerates `DIR/VALIDATION.md`: the table of `analysis::validation` with every row's value
//! at each N and its bootstrap SE and 68 % interval, the verdict at the largest N that measured
//! the row and the trend in N beside it; every figure of the first campaign (as
//! `DIR/validation/fig-ID.svg`); each campaign's size, completion and cost. It appends
//! `DIR/validation-notes.md` (the hand-written discussion) verbatim. With `--analyse-only` no
//! job runs: the page is made from whatever results exist, and a campaign's unfinished jobs are
//! counted in its line.

use super::db;
use super::plot;
use super::query;
use super::work::WorkArgs;
use anyhow::{anyhow, bail, Context, Result};
use jamrheo::analysis::bootstrap::Bootstrap;
use jamrheo::analysis::figures::{self, Selection, FIGURES};
use jamrheo::analysis::validation;
use jamrheo::engine::store::{JobFilter, JobState};
use std::fmt::Write as _;
use std::path::{Path, PathBuf};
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

fn write(path: &Path, bytes: &[u8]) -> Result<()> {
    jamrheo::io::atomic::replace_atomically(path, |tmp| std::fs::write(tmp, bytes))
        .map_err(|m| anyhow!("{}: {m}", path.display()))
}

/// `jamrheo validate`.
pub fn run(a: &ValidateArgs) -> Result<()> {
    if !(100..=100_000).contains(&a.resamples) {
        bail!("--resamples = {} is out of range (allowed: 100 … 100000)", a.resamples);
    }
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
    if !a.analyse_only {
        let mut scoped = a.work.clone();
        scoped.campaigns.extend(campaigns.iter().map(|c| c.name.clone()).filter(|n| !a.work.campaigns.contains(n)));
        let (summary, _) = super::work::work(&rt, &scoped)?;
        if summary.interrupted > 0 {
            eprintln!("interrupted: {} jobs checkpointed; `jamrheo validate` again continues", summary.interrupted);
            return Ok(());
        }
    }
    let wall = started.elapsed().as_secs_f64();
    let bootstrap = Bootstrap { resamples: a.resamples, seed: a.bootstrap_seed };
    let mut tables = Vec::new();
    let mut lines = String::new();
    let mut first_dataset = None;
    // everything the page reads from the store, in one connection, before the analysis
    let store = db::open_read(&rt, &a.work.db)?;
    let summaries = rt.block_on(store.job_summaries())?;
    let mut reads = Vec::new();
    for campaign in &campaigns {
        let jobs = rt.block_on(store.campaign_jobs(&campaign.name, &JobFilter::default()))?;
        reads.push((campaign, jobs, rt.block_on(store.status(Some(&campaign.name)))?));
    }
    rt.block_on(store.close());
    for (campaign, jobs, status) in reads {
        let ds = query::dataset(&a.work.db, jobs)?;
        super::style::info(format!("campaign {}: bootstrap over seeds, {} resamples", campaign.name, a.resamples));
        let rows = validation::with_bootstrap(&ds, &bootstrap);
        let count = |state| status.count(state);
        // the succeeded jobs' wall time (all attempts) and CPU time (finishing attempts)
        let succeeded: Vec<_> = summaries
            .iter()
            .filter(|j| j.state == JobState::Succeeded && j.campaigns.contains(&campaign.name))
            .collect();
        let job_wall: f64 = succeeded.iter().map(|j| j.wall_seconds).sum();
        let cpu: f64 = succeeded.iter().filter_map(|j| j.cpu_seconds).sum();
        let _ = writeln!(
            lines,
            "- `{name}` (`{file}`): N = {n}, {seeds} seeds, {jobs} jobs: {ok} succeeded, {failed} failed, {dead} dead, {blocked} blocked, \
             {pending} pending or running. Succeeded jobs: {cpu:.0} s of CPU time ({hours:.2} core-hours; \
             a resumed job counts its last attempt), {job_wall:.0} s of wall time.",
            name = campaign.name,
            file = campaign.file.display(),
            n = campaign.n,
            seeds = campaign.seeds.len(),
            jobs = status.states.values().sum::<i64>(),
            ok = count(JobState::Succeeded),
            failed = count(JobState::Failed),
            dead = count(JobState::Dead),
            blocked = count(JobState::Blocked),
            pending = count(JobState::Pending) + count(JobState::Running),
            hours = cpu / 3600.0,
        );
        tables.push(validation::SizeTable { n: campaign.n, campaign: campaign.name.clone(), rows });
        if first_dataset.is_none() {
            first_dataset = Some(ds);
        }
    }
    let merged = validation::merge(&tables);
    let count = |f: &dyn Fn(validation::Verdict) -> bool| merged.iter().filter(|r| f(r.verdict)).count();
    use validation::Verdict as V;
    let agree = count(&|v| v.agrees());
    let by_floor = count(&|v| v == V::AgreesByFloor);
    let disagree = count(&|v| v == V::Disagrees);
    let untestable = count(&|v| v == V::NotTestable);
    let indicative = count(&|v| v == V::Indicative);
    let unchecked = count(&|v| matches!(v, V::Unchecked { .. }));
    let derived = count(&|v| v == V::Derived);
    let unmeasured = count(&|v| v == V::NotMeasured);
    let files: Vec<String> = a.files.iter().map(|f| f.display().to_string()).collect();
    let mut md = String::new();
    let _ = writeln!(
        md,
        "# Validation: the paper's findings at reduced scale\n\n\
         Generated by `jamrheo validate {files} --out {out}` (jamrheo {version}, kernel {kernel}); wall time of the run \
         that produced this file: {wall:.0} s. Do not edit by hand: rerun the command (the discussion is \
         `{out}/validation-notes.md`, the history of each row's estimator `{out}/validation-log.md`).\n\n{lines}\n\
         Counted, at the largest N that measured each row: {agree} rows agree ({by_floor} of them only by the floor), \
         {disagree} disagree. Not counted: {untestable} not testable on their grid, {indicative} indicative (fewer than \
         {min_points} points), {unchecked} whose estimator has no synthetic recovery yet, {derived} derived from other rows, \
         {unmeasured} not measured. Every SE is the bootstrap over seeds of the whole estimate ({resamples} resamples): the \
         half-width of the 68 % percentile interval (in brackets), with the count of the resamples that gave a value and a \
         flag where their mean lies more than 0.5 SE from the estimate. An exponent agrees when |ours − paper| ≤ max(2 SE, \
         floor), the floor the largest error of the row's estimator on synthetic data made on that campaign's grid \
         (`src/analysis/recovery.rs`), stated in the row; `|Δ|/SE` says how close. Fit windows are chosen by the rules in \
         `src/numerics/fits.rs` and `docs/analysis.md`; which of them changed after they had met a campaign, and what the \
         rows said before, is in `{out}/validation-log.md`.\n",
        files = files.join(" "),
        out = a.out.display(),
        version = env!("CARGO_PKG_VERSION"),
        kernel = jamrheo::KERNEL_VERSION,
        resamples = a.resamples,
        min_points = validation::MIN_POINTS,
    );
    md.push_str("## Table\n\n");
    md.push_str(&validation::markdown_by_n(&merged));
    let figure_dir = a.out.join("validation");
    std::fs::create_dir_all(&figure_dir).with_context(|| format!("creating {}", figure_dir.display()))?;
    if let (Some(ds), Some(first)) = (&first_dataset, campaigns.first()) {
        let curves = jamrheo::analysis::derived::curves(ds);
        let _ = writeln!(md, "\n## Figures\n\nCampaign `{}` (N = {}): means over seeds ± one standard error; dashed lines are the paper's power laws.\n", first.name, first.n);
        for id in FIGURES {
            let figure = figures::figure(id, ds, &curves, Selection::default())?;
            let (svg, n) = plot::svg(&figure)?;
            let name = format!("fig-{id}.svg");
            write(&figure_dir.join(&name), svg.as_bytes())?;
            let _ =
                writeln!(md, "### {}\n\n![{}](validation/{name})\n\n{n} data points.\n", figure.title, figure.title);
        }
    }
    let notes = a.out.join("validation-notes.md");
    if let Ok(text) = std::fs::read_to_string(&notes) {
        md.push('\n');
        md.push_str(&text);
    }
    let page = a.out.join("VALIDATION.md");
    write(&page, md.as_bytes())?;
    super::style::info(format!(
        "validation: {agree} agree, {disagree} disagree, {untestable} not testable, {unmeasured} not measured, {} rows → {}",
        merged.len(),
        page.display()
    ));
    Ok(())
}
