//! `jamrheo work [-j K]`: run jobs from the database until none remain, with progress
//! bars; SIGINT/SIGTERM checkpoint the running jobs, release their leases and exit 0; a second
//! signal releases them and exits 130 at once. A job whose outcome cannot be recorded, or a
//! data directory that takes no writes, stops (pauses) the worker: exit 1 with one line.

use super::db::{self, DbArgs};
use super::{progress, style};
use anyhow::{bail, Result};
use indicatif::{HumanDuration, MultiProgress, ProgressBar};
use jamrheo::engine::store::{ClaimedJob, JobStore};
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
    #[arg(long, env = "JAMRHEO_CHECKPOINT_INTERVAL", default_value_t = 30.0)]
    pub checkpoint_interval: f64,
    /// Lease time to live in seconds (1 … 60), renewed every third of it.
    #[arg(long, env = "JAMRHEO_LEASE_TTL", default_value_t = 30.0)]
    pub lease_ttl: f64,
    /// Times a job may lose its worker (crash, kill -9) before it is dead.
    #[arg(long, env = "JAMRHEO_MAX_CRASHES", default_value_t = 5)]
    pub max_crashes: i64,
    /// Claim no new job after this many seconds (≥ 0; e.g. a Slurm task's walltime minus a
    /// margin); running jobs go on until done or SIGTERM/SIGINT.
    #[arg(long, env = "JAMRHEO_STOP_CLAIMING_AFTER")]
    pub stop_claiming_after: Option<f64>,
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
            let took = self.slots.get(slot).map(|b| format!(" after {:#}", HumanDuration(b.elapsed()))).unwrap_or_default();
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
    Ok(o)
}

/// Runs a worker on an open runtime until no runnable job remains.
pub fn work(rt: &tokio::runtime::Runtime, a: &WorkArgs) -> Result<WorkSummary> {
    let o = options(a)?;
    std::fs::create_dir_all(&o.data_dir)?;
    let store = Arc::new(db::open(rt, &a.db)?);
    let remaining = rt.block_on(store.remaining(&worker::supported_kinds()))?;
    let bars = Arc::new(Bars::new(o.threads, remaining.max(0) as u64));
    let stop = Arc::new(AtomicBool::new(false));
    worker::install_signal_handlers(rt, stop.clone(), bars.clone());
    let summary = worker::run_worker(store.clone(), rt, &o, stop, bars.clone())?;
    bars.finish();
    rt.block_on(store.close());
    Ok(summary)
}

/// `jamrheo work`.
pub fn run(a: &WorkArgs) -> Result<()> {
    let rt = db::runtime()?;
    let s = work(&rt, a)?;
    super::style::info(format!(
        "work: {} succeeded, {} failed, {} interrupted, {} lost leases",
        s.succeeded, s.failed, s.interrupted, s.lost
    ));
    Ok(())
}
