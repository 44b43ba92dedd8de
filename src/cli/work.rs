//! `jamrheo work [-j K] [--campaign C …]`: run jobs from the database (of the named
//! campaigns, else all) until none remain, with progress bars. Exit 0 when every job of the
//! scope succeeded, 1 (one summary line) when one failed, died or is blocked. SIGINT, SIGTERM
//! and SIGUSR1 checkpoint the running jobs and release their leases: exit 130 after SIGINT, 0
//! after SIGTERM or SIGUSR1 (how Slurm stops a task); a second signal releases them and exits
//! 130 at once. A job whose outcome cannot be recorded, or a data directory that takes no
//! writes, stops (pauses) the worker: exit 1 with one line.

use super::db::{self, DbArgs};
use super::{progress, style};
use anyhow::{bail, Context, Result};
use indicatif::{HumanDuration, MultiProgress, ProgressBar};
use jamrheo::engine::store::{ClaimedJob, JobState, Unsuccessful};
use jamrheo::engine::worker::{self, JobEnd, WorkSummary, WorkerEvents, WorkerOptions};
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::Arc;
use std::time::Duration;

/// Flags of `work` (and `run`).
#[derive(clap::Args, Clone, Debug)]
pub struct WorkArgs {
    #[command(flatten)]
    pub db: DbArgs,
    /// Kernel threads, 1 … 1024 (default: all cores).
    #[arg(short = 'j', long)]
    pub threads: Option<usize>,
    /// Seconds between checkpoints of a running job (> 0; 0 = after every unit of work).
    #[arg(long, env = "JAMRHEO_CHECKPOINT_INTERVAL", hide_env_values = true, default_value_t = 30.0)]
    pub checkpoint_interval: f64,
    /// Lease time to live in seconds (1 … 60), renewed every third of it.
    #[arg(long, env = "JAMRHEO_LEASE_TTL", hide_env_values = true, default_value_t = 30.0)]
    pub lease_ttl: f64,
    /// Times a job may lose its worker (crash, kill -9) before it is dead.
    #[arg(long, env = "JAMRHEO_MAX_CRASHES", hide_env_values = true, default_value_t = 5)]
    pub max_crashes: i64,
    /// Claim no new job after this many seconds (≥ 0; e.g. a Slurm task's walltime minus a
    /// margin); running jobs go on until done or SIGTERM/SIGINT.
    #[arg(long, env = "JAMRHEO_STOP_CLAIMING_AFTER", hide_env_values = true)]
    pub stop_claiming_after: Option<f64>,
    /// Run only the jobs of this campaign (its current revision, with the inputs it shares
    /// with other campaigns); repeatable. Without it: every campaign.
    #[arg(long = "campaign", value_name = "NAME")]
    pub campaigns: Vec<String>,
}

/// Progress bars: one per kernel thread, labelled by the job's protocol and parameters, under
/// a total with the failures counted; the log above them (with `--verbose`, a line per job).
pub struct Bars {
    multi: MultiProgress,
    slots: Vec<ProgressBar>,
    total: ProgressBar,
    failed: AtomicU64,
}

impl Bars {
    pub fn new(threads: usize, remaining: u64) -> Self {
        let multi = MultiProgress::with_draw_target(progress::draw_target());
        let total = multi.add(ProgressBar::new(remaining));
        total.set_style(progress::style("jobs [{elapsed}] {wide_bar:.cyan/blue} {pos}/{len} eta {eta} {msg}"));
        total.set_message("0 failed");
        let slots = (0..threads)
            .map(|_| {
                let b = multi.add(ProgressBar::new(1));
                b.set_style(progress::style("  {prefix:<44} {bar:30.cyan/blue} {pos}/{len} {msg}"));
                b
            })
            .collect();
        Self { multi, slots, total, failed: AtomicU64::new(0) }
    }

    pub fn finish(&self) {
        for s in &self.slots {
            s.finish_and_clear();
        }
        self.total.finish_and_clear();
    }
}

impl WorkerEvents for Bars {
    fn log(&self, line: &str) {
        if self.multi.is_hidden() {
            eprintln!("{line}");
        } else {
            let _ = self.multi.println(line);
        }
    }
    fn started(&self, slot: usize, job: &ClaimedJob) {
        let label = progress::job_label(job);
        if style::verbose() {
            self.log(&format!("started {label}"));
        }
        if let Some(b) = self.slots.get(slot) {
            b.set_prefix(label);
            b.reset();
        }
    }
    fn progress(&self, slot: usize, done: u64, total: u64, message: &str) {
        if let Some(b) = self.slots.get(slot) {
            b.set_length(total.max(1));
            b.set_position(done);
            b.set_message(message.to_string());
        }
    }
    fn finished(&self, slot: usize, job: &ClaimedJob, end: JobEnd) {
        match end {
            JobEnd::Succeeded => self.total.inc(1),
            JobEnd::Failed => {
                let failed = self.failed.fetch_add(1, Ordering::Relaxed) + 1;
                self.total.set_message(format!("{failed} failed"));
            }
            JobEnd::Interrupted | JobEnd::Lost => {}
        }
        if style::verbose() {
            let took =
                self.slots.get(slot).map(|b| format!(" after {:#}", HumanDuration(b.elapsed()))).unwrap_or_default();
            self.log(&format!("{} {}{took}", end.as_str(), progress::job_label(job)));
        }
    }
}

/// Resolves the flags into worker options.
pub fn options(a: &WorkArgs) -> Result<WorkerOptions> {
    if !(a.checkpoint_interval.is_finite() && a.checkpoint_interval >= 0.0) {
        bail!("--checkpoint-interval = {} is out of range (allowed: ≥ 0 seconds)", a.checkpoint_interval);
    }
    if !(a.lease_ttl.is_finite() && (1.0..=60.0).contains(&a.lease_ttl)) {
        bail!("--lease-ttl = {} is out of range (allowed: 1 … 60 seconds)", a.lease_ttl);
    }
    if a.max_crashes < 1 {
        bail!("--max-crashes = {} is out of range (allowed: ≥ 1)", a.max_crashes);
    }
    let threads = style::threads(a.threads)?;
    if let Some(t) = a.stop_claiming_after {
        if !(t.is_finite() && t >= 0.0) {
            bail!("--stop-claiming-after = {t} is out of range (allowed: ≥ 0 seconds)");
        }
    }
    let mut o = WorkerOptions::new(a.db.data_dir()?);
    o.claim_deadline = a.stop_claiming_after.map(|t| std::time::Instant::now() + Duration::from_secs_f64(t));
    o.threads = threads;
    o.checkpoint_interval = Duration::from_secs_f64(a.checkpoint_interval);
    o.lease_ttl = Duration::from_secs_f64(a.lease_ttl);
    o.max_crashes = a.max_crashes;
    o.campaigns = a.campaigns.clone();
    Ok(o)
}

/// Runs a worker on an open runtime until no runnable job remains; returns its summary and
/// the jobs of its scope that failed, died or are blocked.
pub fn work(rt: &tokio::runtime::Runtime, a: &WorkArgs) -> Result<(WorkSummary, Unsuccessful)> {
    let o = options(a)?;
    if o.data_dir.exists() && !o.data_dir.is_dir() {
        bail!(
            "--data {}: not a directory (the data directory of result and checkpoint files; env JAMRHEO_DATA)",
            o.data_dir.display()
        );
    }
    std::fs::create_dir_all(&o.data_dir)
        .with_context(|| format!("--data {}: creating the data directory", o.data_dir.display()))?;
    let store = a.db.open(rt, super::db::Access::Existing)?;
    let scope = rt.block_on(store.scope(&o.campaigns))?;
    super::style::info(scope_line(&o.campaigns));
    let remaining = rt.block_on(store.remaining(&worker::supported_kinds(), &scope))?;
    let bars = Arc::new(Bars::new(o.threads, remaining.max(0) as u64));
    let stop = Arc::new(AtomicBool::new(false));
    worker::install_signal_handlers(rt, stop.clone(), bars.clone());
    let summary = worker::run_worker(store.handle(), rt, &o, stop, bars.clone())?;
    bars.finish();
    if let Ok(jobs) = rt.block_on(store.jobs()) {
        let recorded: std::collections::HashMap<String, String> = jobs
            .into_iter()
            .filter(|j| j.state == JobState::Succeeded)
            .map(|j| (j.key, j.result_path.unwrap_or_default()))
            .collect();
        worker::remove_leftovers_of_succeeded(&o.data_dir, |key| recorded.get(key).cloned());
    }
    let unsuccessful = rt.block_on(store.unsuccessful(&scope))?;
    rt.block_on(store.close());
    Ok((summary, unsuccessful))
}

/// The exit status of `work` and `run` (README, "Exit codes"): after SIGINT 130 (the running
/// jobs checkpointed and released); after SIGTERM or SIGUSR1 0 (the same, as Slurm stops a
/// task); else 1 with one summary line when a job of the scope failed, died or is blocked,
/// 0 when none did.
pub fn verdict(unsuccessful: &Unsuccessful) -> Result<()> {
    match worker::stop_signal() {
        Some(libc::SIGINT) => {
            let message =
                "interrupted (SIGINT): running jobs checkpointed and released; `jamrheo work` continues them".into();
            return Err(super::ExitWith { code: 130, message }.into());
        }
        Some(_) => return Ok(()),
        None => {}
    }
    let u = unsuccessful;
    if u.is_empty() {
        return Ok(());
    }
    bail!(
        "{} failed, {} dead, {} blocked jobs; first error: {} (`jamrheo status` lists them, `jamrheo retry --failed` requeues)",
        u.failed,
        u.dead,
        u.blocked,
        u.first_error.as_deref().unwrap_or("?")
    )
}

/// The first line of `work`: which jobs it runs.
fn scope_line(campaigns: &[String]) -> String {
    if campaigns.is_empty() {
        "work: every campaign in the database (no --campaign given)".into()
    } else {
        format!("work: campaign {} only (with the inputs it shares)", campaigns.join(", "))
    }
}

/// `jamrheo work`.
pub fn run(a: &WorkArgs) -> Result<()> {
    let rt = db::runtime()?;
    let (s, unsuccessful) = work(&rt, a)?;
    super::style::info(format!(
        "work: {} succeeded, {} failed, {} interrupted, {} lost leases",
        s.succeeded, s.failed, s.interrupted, s.lost
    ));
    verdict(&unsuccessful)
}
