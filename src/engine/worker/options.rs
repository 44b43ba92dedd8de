//! The settings of a worker process.

use std::path::PathBuf;
use std::time::{Duration, Instant};

/// Settings of a worker process.
#[derive(Clone, Debug)]
pub struct WorkerOptions {
    /// Kernel threads.
    pub threads: usize,
    /// Lease time to live (≤ 60 s; renewed every TTL/3).
    pub lease_ttl: Duration,
    /// Minimum wall time between checkpoints of a running job (default 30 s).
    pub checkpoint_interval: Duration,
    /// Failures after which a retryable error is final.
    pub max_failures: i64,
    /// Crashes (lost workers) after which a job is dead.
    pub max_crashes: i64,
    /// Where result and checkpoint files go (beside the database).
    pub data_dir: PathBuf,
    /// Sleep between claims when nothing is ready.
    pub poll: Duration,
    /// No new claims after this instant (a Slurm task's walltime minus a margin); running
    /// jobs go on until they finish or a signal stops them.
    pub claim_deadline: Option<Instant>,
    /// Campaigns whose jobs (inputs included) this worker runs; empty: every job.
    pub campaigns: Vec<String>,
    /// How long a kernel thread waits out a store that does not answer (a lock held by
    /// another process, a server down or cut off) before the worker stops: finished results
    /// are kept meanwhile and recorded when it answers. Default [`STORE_WAIT`].
    pub store_wait: Duration,
}

/// How long a worker waits out a store that does not answer (15 min).
pub const STORE_WAIT: Duration = Duration::from_secs(900);

impl WorkerOptions {
    /// Defaults for `data_dir`: 1 thread, TTL 30 s, checkpoints every 30 s.
    pub fn new(data_dir: PathBuf) -> Self {
        Self {
            threads: 1,
            lease_ttl: Duration::from_secs(30),
            checkpoint_interval: Duration::from_secs(30),
            max_failures: 3,
            max_crashes: 5,
            data_dir,
            poll: Duration::from_millis(250),
            claim_deadline: None,
            campaigns: Vec::new(),
            store_wait: STORE_WAIT,
        }
    }
}
