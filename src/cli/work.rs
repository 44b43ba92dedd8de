//! `jamrheo work [--threads K]`: run jobs from the database until none remain, with progress
//! bars; SIGINT/SIGTERM checkpoint the running jobs, release their leases and exit 0; a second
//! signal releases them and exits 130 at once. A job whose outcome cannot be recorded, or a
//! data directory that takes no writes, stops (pauses) the worker: exit 1 with one line.

use super::db::{self, DbArgs};
use anyhow::{bail, Result};
use indicatif::{MultiProgress, ProgressBar, ProgressStyle};
use jamrheo::engine::store::{ClaimedJob, JobStore};
use jamrheo::engine::worker::{self, WorkSummary, WorkerEvents, WorkerOptions};
use std::sync::atomic::AtomicBool;
use std::sync::Arc;
use std::time::Duration;

/// Flags of `work` (and `run`).
#[derive(clap::Args, Clone, Debug)]
pub struct WorkArgs {
    #[command(flatten)]
    pub db: DbArgs,
    /// Kernel threads (default: the number of cores).
    #[arg(long)]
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

/// Progress bars: one per kernel thread plus the log above them.
pub struct Bars {
    multi: MultiProgress,
    slots: Vec<ProgressBar>,
    total: ProgressBar,
}

impl Bars {
    pub fn new(threads: usize, remaining: u64) -> Self {
        let multi = MultiProgress::new();
        let total = multi.add(ProgressBar::new(remaining));
        total.set_style(
            ProgressStyle::with_template("jobs [{elapsed_precise}] {wide_bar} {pos}/{len} eta {eta}")
                .expect("static template")
                .progress_chars("=> "),
        );
        let slots = (0..threads)
            .map(|_| {
                let b = multi.add(ProgressBar::new(1));
                b.set_style(
                    ProgressStyle::with_template("  {prefix:<24} {bar:30} {pos}/{len} {msg}")
                        .expect("static template")
                        .progress_chars("=> "),
                );
                b
            })
            .collect();
        Self { multi, slots, total }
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
        if let Some(b) = self.slots.get(slot) {
            b.set_prefix(format!("{} {}", job.kind, &job.key[..8]));
            b.set_position(0);
        }
    }
    fn progress(&self, slot: usize, done: u64, total: u64, message: &str) {
        if let Some(b) = self.slots.get(slot) {
            b.set_length(total.max(1));
            b.set_position(done);
            b.set_message(message.to_string());
        }
    }
    fn finished(&self, _slot: usize, _job: &ClaimedJob, ok: bool) {
        if ok {
            self.total.inc(1);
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
    let threads = a.threads.unwrap_or_else(|| std::thread::available_parallelism().map(|n| n.get()).unwrap_or(1));
    if !(1..=1024).contains(&threads) {
        bail!("--threads = {threads} is out of range (allowed: 1 … 1024)");
    }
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
    if let Ok(jobs) = rt.block_on(store.jobs()) {
        let succeeded: std::collections::HashSet<String> =
            jobs.into_iter().filter(|j| j.2 == "succeeded").map(|j| j.0).collect();
        worker::remove_leftovers_of_succeeded(&o.data_dir, |key| succeeded.contains(key));
    }
    rt.block_on(store.close());
    Ok(summary)
}

/// `jamrheo work`.
pub fn run(a: &WorkArgs) -> Result<()> {
    let rt = db::runtime()?;
    let s = work(&rt, a)?;
    eprintln!(
        "work: {} succeeded, {} failed, {} interrupted, {} lost leases",
        s.succeeded, s.failed, s.interrupted, s.lost
    );
    Ok(())
}
