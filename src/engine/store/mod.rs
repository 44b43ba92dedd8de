//! The job store: where campaigns, jobs, leases and scalar results live. [`JobStore`] is the
//! narrow interface the worker and the CLI use (submit a graph, claim, heartbeat, complete,
//! fail, release, reclaim, status); [`sqlite::SqliteStore`] implements it on one SQLite file
//! (WAL, one writer connection + a read pool, `BEGIN IMMEDIATE` writes, claims in one
//! `UPDATE … RETURNING`). A PostgreSQL store for multi-node runs would implement the same
//! trait (`FOR UPDATE SKIP LOCKED` claims); nothing outside this module names SQLite.
//!
//! States: pending → running → succeeded | failed (retryable → pending) | dead (crash limit)
//! | blocked (an input failed) | cancelled. See docs/engine.md.

pub mod sqlite;

use super::campaign::Campaign;
use super::graph::{JobKind, JobSpec};
use serde::Serialize;
use std::collections::BTreeMap;
use std::future::Future;
use std::time::Duration;
use thiserror::Error;

/// Failures of the store.
#[derive(Debug, Error)]
pub enum StoreError {
    /// The database failed.
    #[error("database: {0}")]
    Sqlx(#[from] sqlx::Error),
    /// A migration failed.
    #[error("database migration: {0}")]
    Migrate(#[from] sqlx::migrate::MigrateError),
    /// The database lies on a network file system (SQLite locking is unreliable there).
    #[error("{path}: the database is on a network file system ({fs}); SQLite locking is not reliable there — put it on a local disk (--db or JAMRHEO_DB)")]
    NetworkFileSystem { path: String, fs: String },
    /// Anything else (bad argument, inconsistent row).
    #[error("{0}")]
    Invalid(String),
}

/// Job states as stored.
pub const STATES: [&str; 7] = ["pending", "running", "succeeded", "failed", "dead", "blocked", "cancelled"];

/// An input of a claimed job.
#[derive(Clone, Debug)]
pub struct InputRef {
    /// Its key.
    pub key: String,
    /// Its kind.
    pub kind: JobKind,
    /// Its result file, relative to the data directory.
    pub result_path: Option<String>,
}

/// A job handed to a worker under a lease.
#[derive(Clone, Debug)]
pub struct ClaimedJob {
    pub id: i64,
    pub key: String,
    pub kind: JobKind,
    pub seed: u64,
    pub dphi: Option<f64>,
    pub gamma: Option<f64>,
    pub omega: Option<f64>,
    /// Canonical JSON of the parameters.
    pub parameters: String,
    /// Times claimed, this claim included.
    pub attempts: i64,
    /// Its inputs (all succeeded).
    pub inputs: Vec<InputRef>,
}

/// What a successful job reports.
#[derive(Clone, Debug)]
pub struct Completion {
    /// Scalar results (name, value).
    pub scalars: Vec<(String, f64)>,
    /// Result file, relative to the data directory.
    pub result_path: String,
    /// Provenance JSON.
    pub provenance: String,
    /// Wall time of this attempt (s).
    pub wall_seconds: f64,
}

/// What a failed attempt reports.
#[derive(Clone, Debug)]
pub struct Failure {
    /// Error kind (kernel, invalid_parameter, io, input, panic).
    pub kind: String,
    /// One-line message.
    pub message: String,
    /// Whether a retry may succeed.
    pub retryable: bool,
    /// Wall time of this attempt (s).
    pub wall_seconds: f64,
}

/// Whether an acknowledgement applied: it only does while the caller still holds the lease.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Ack {
    /// The job changed state.
    Applied,
    /// The lease was lost (expired and reclaimed, or the job was cancelled): nothing changed.
    LeaseLost,
}

/// A `work` process.
#[derive(Clone, Debug)]
pub struct WorkerInfo {
    pub id: String,
    pub host: String,
    pub pid: i64,
    /// Process start time (clock ticks since boot), to tell a reused pid apart.
    pub process_start: i64,
    pub threads: i64,
}

/// Result of a submission.
#[derive(Clone, Debug, Serialize)]
pub struct SubmitReport {
    /// Campaign name.
    pub campaign: String,
    /// Jobs in the campaign's graph.
    pub jobs: usize,
    /// Jobs that were new to the database.
    pub new_jobs: usize,
}

/// One failure group in a status report.
#[derive(Clone, Debug, Serialize)]
pub struct FailureGroup {
    pub kind: String,
    pub state: String,
    pub error_kind: String,
    pub message: String,
    pub count: i64,
}

/// `jamrheo status`.
#[derive(Clone, Debug, Serialize)]
pub struct StatusReport {
    /// Campaign filter, if any.
    pub campaign: Option<String>,
    /// Counts per state (every state present, zero or not).
    pub states: BTreeMap<String, i64>,
    /// Counts per kind and state.
    pub kinds: BTreeMap<String, BTreeMap<String, i64>>,
    /// Mean wall time of succeeded jobs per kind (s).
    pub mean_job_seconds: BTreeMap<String, f64>,
    /// Jobs succeeded in the last hour.
    pub succeeded_last_hour: i64,
    /// Jobs per hour over the last 10 minutes, extrapolated.
    pub throughput_per_hour: f64,
    /// Kernel threads of live workers.
    pub active_threads: i64,
    /// Seconds until the pending and running jobs are done, from measured job times.
    pub eta_seconds: Option<f64>,
    /// Failed, dead and blocked jobs grouped by message.
    pub failures: Vec<FailureGroup>,
}

/// A scalar result row of a campaign (for the aggregated table).
#[derive(Clone, Debug)]
pub struct ResultRow {
    pub kind: JobKind,
    pub seed: u64,
    pub dphi: Option<f64>,
    pub gamma: Option<f64>,
    pub omega: Option<f64>,
    pub name: String,
    pub value: f64,
}

/// The store interface of the engine.
pub trait JobStore: Send + Sync + 'static {
    /// Adds a campaign and its graph; jobs already present (same key) are shared.
    fn submit(&self, campaign: &Campaign, jobs: &[JobSpec]) -> impl Future<Output = Result<SubmitReport, StoreError>> + Send;
    /// Registers a worker process.
    fn register_worker(&self, worker: &WorkerInfo) -> impl Future<Output = Result<(), StoreError>> + Send;
    /// Removes a worker process.
    fn unregister_worker(&self, worker: &str) -> impl Future<Output = Result<(), StoreError>> + Send;
    /// Claims up to `n` ready jobs of `kinds` with a lease of `ttl`.
    fn claim(&self, worker: &str, kinds: &[JobKind], n: usize, ttl: Duration) -> impl Future<Output = Result<Vec<ClaimedJob>, StoreError>> + Send;
    /// Renews the leases of `jobs`; returns the ids whose lease is no longer held.
    fn heartbeat(&self, worker: &str, jobs: &[i64], ttl: Duration) -> impl Future<Output = Result<Vec<i64>, StoreError>> + Send;
    /// Marks a job succeeded and stores its scalars (only while `worker` holds the lease).
    fn complete(&self, worker: &str, job: i64, completion: &Completion) -> impl Future<Output = Result<Ack, StoreError>> + Send;
    /// Records a failed attempt: back to pending if retryable and under `max_failures`,
    /// else failed, and its dependants blocked.
    fn fail(&self, worker: &str, job: i64, failure: &Failure, max_failures: i64) -> impl Future<Output = Result<Ack, StoreError>> + Send;
    /// Returns an interrupted job to pending without counting a failure.
    fn release(&self, worker: &str, job: i64, wall_seconds: f64) -> impl Future<Output = Result<Ack, StoreError>> + Send;
    /// Requeues jobs whose lease expired (crash + 1; dead at `max_crashes`).
    fn expire_leases(&self, max_crashes: i64) -> impl Future<Output = Result<usize, StoreError>> + Send;
    /// Workers registered on `host`: (id, pid, process start).
    fn local_workers(&self, host: &str) -> impl Future<Output = Result<Vec<(String, i64, i64)>, StoreError>> + Send;
    /// Requeues at once every job leased by the given (dead) workers and forgets them.
    fn reclaim_workers(&self, workers: &[String], max_crashes: i64) -> impl Future<Output = Result<usize, StoreError>> + Send;
    /// Pending and running jobs of `kinds` (a worker stops when none remain).
    fn remaining(&self, kinds: &[JobKind]) -> impl Future<Output = Result<i64, StoreError>> + Send;
    /// Counts, throughput, ETA and failures.
    fn status(&self, campaign: Option<&str>) -> impl Future<Output = Result<StatusReport, StoreError>> + Send;
    /// Requeues retryable failures (`jamrheo resume`).
    fn requeue_retryable(&self) -> impl Future<Output = Result<usize, StoreError>> + Send;
    /// Requeues every failed and dead job (optionally of one campaign) and unblocks dependants.
    fn retry_failed(&self, campaign: Option<&str>) -> impl Future<Output = Result<usize, StoreError>> + Send;
    /// Cancels the unfinished jobs of a campaign (or all) that no live campaign shares.
    fn cancel(&self, campaign: Option<&str>) -> impl Future<Output = Result<usize, StoreError>> + Send;
    /// Scalar results of a campaign's succeeded jobs.
    fn campaign_results(&self, campaign: &str) -> impl Future<Output = Result<Vec<ResultRow>, StoreError>> + Send;
    /// Folds the WAL back into the database (passive: never blocks readers or writers).
    fn checkpoint_wal(&self) -> impl Future<Output = Result<(), StoreError>> + Send;
}

/// Milliseconds since the Unix epoch.
pub fn now_ms() -> i64 {
    std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map(|d| d.as_millis() as i64)
        .unwrap_or(0)
}

/// One job of a campaign with its state and scalar results (the aggregation query, issue 8).
#[derive(Clone, Debug)]
pub struct JobRecord {
    pub kind: JobKind,
    pub seed: u64,
    pub dphi: Option<f64>,
    pub gamma: Option<f64>,
    pub omega: Option<f64>,
    /// One of [`STATES`].
    pub state: String,
    /// Result file, relative to the data directory (succeeded jobs).
    pub result_path: Option<String>,
    /// Scalar results (succeeded jobs).
    pub scalars: BTreeMap<String, f64>,
}

/// Fields a query may filter on (`--where dphi=1e-4,omega=1e-2`).
pub const FILTER_FIELDS: [&str; 4] = ["dphi", "gamma", "omega", "seed"];

/// Filters of a campaign query: every value is bound as a parameter, never spliced into SQL.
/// Grid values match within a relative 1e-9 (a campaign's `1e-4` and the user's `0.0001`).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct JobFilter {
    pub kind: Option<JobKind>,
    pub dphi: Option<f64>,
    pub gamma: Option<f64>,
    pub omega: Option<f64>,
    pub seed: Option<u64>,
}

impl JobFilter {
    /// Parses `field=value,field=value`; an unknown field is an error listing the valid ones.
    pub fn parse_where(text: &str) -> Result<Self, StoreError> {
        let mut f = Self::default();
        for part in text.split(',').map(str::trim).filter(|p| !p.is_empty()) {
            let (k, v) = part
                .split_once('=')
                .ok_or_else(|| StoreError::Invalid(format!("--where: {part:?} is not field=value")))?;
            let (k, v) = (k.trim(), v.trim());
            let num = || {
                v.parse::<f64>()
                    .ok()
                    .filter(|x| x.is_finite())
                    .ok_or_else(|| StoreError::Invalid(format!("--where: {k} = {v:?} is not a finite number")))
            };
            match k {
                "dphi" => f.dphi = Some(num()?),
                "gamma" => f.gamma = Some(num()?),
                "omega" => f.omega = Some(num()?),
                "seed" => {
                    f.seed = Some(v.parse().map_err(|_| StoreError::Invalid(format!("--where: seed = {v:?} is not an integer")))?)
                }
                _ => {
                    return Err(StoreError::Invalid(format!(
                        "--where: unknown field {k:?}; valid fields: {}",
                        FILTER_FIELDS.join(", ")
                    )))
                }
            }
        }
        Ok(f)
    }
}
