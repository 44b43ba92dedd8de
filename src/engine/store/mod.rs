//! The job store: where campaigns, jobs, leases and scalar results live. [`JobStore`] is the
//! narrow interface the worker and the CLI use (submit a graph, claim, heartbeat, complete,
//! fail, release, reclaim, status), [`Operations`] the rest (diagnostics, reads, shards,
//! repairs, backups); [`open_store`] picks the backend from the database location
//! (`postgres://…` or a file path) and returns a [`Store`], on which every operation is
//! called; nothing outside this module names sqlx.
//!
//! Layout:
//! - `sql/`: every statement, one per file (`sql/sqlite/`, `sql/postgres/`: the dialects'
//!   own), embedded by `include_str!` (`sql.rs` lists the shared ones).
//! - [`backend`]: the [`backend::Backend`] trait — the pools and what a dialect does
//!   differently (write transaction, graph lock, claim, clock, WAL, batch pause, share locks);
//!   its documentation is the contract a backend meets.
//! - `shared.rs`: [`SqlStore`], every operation written once over any backend (its
//!   [`JobStore`] and [`Operations`] impls).
//! - `rows.rs`: the rows the statements return, by column name (`sqlx::FromRow`), beside
//!   the public row types here; `state.rs`: [`JobState`].
//! - [`sqlite`]: [`sqlite::SqliteBackend`] on one SQLite file (WAL, one writer connection + a
//!   read pool, `BEGIN IMMEDIATE` writes, claims in one `UPDATE … RETURNING`, creation and
//!   migrations under a file lock); [`postgres`]: [`postgres::PgBackend`] on a PostgreSQL
//!   server for multi-node runs (claims with `FOR UPDATE SKIP LOCKED`, an advisory lock for
//!   whole-graph updates). [`sqlite::SqliteStore`] and [`postgres::PgStore`] are
//!   [`SqlStore`] on each.
//! - Here: the types, the operations ([`JobStore`], the worker's; [`Operations`], the rest),
//!   and [`Store`]: the [`SqlStore`] of the backend chosen at run time, behind one `dyn`
//!   object (the operations return boxed futures, [`Call`], so that they can be called
//!   through it), so an operation is declared once and written once.
//!
//! Whole-graph updates (submit, retry, cancel, resume, shard merge) write in short batches,
//! each its own transaction (inputs before dependants, so a partial update is a consistent
//! graph and repeating the command finishes it): no writer holds SQLite's lock for more than
//! a fraction of a second beside running workers.
//!
//! States: pending → running → succeeded | failed (retryable → pending) | dead (crash limit)
//! | blocked (an input failed) | cancelled. See docs/engine.md.

pub mod backend;
pub mod postgres;
mod rows;
mod shared;
mod sql;
pub mod sqlite;
mod state;
mod transient;

pub use shared::SqlStore;
pub use state::JobState;
pub use transient::transient_code;

use super::campaign::Campaign;
use super::graph::{JobKind, JobSpec};
pub use super::revision::Revise;
use crate::protocol::{Axis, GridPoint};
use serde::Serialize;
use std::collections::{BTreeMap, HashMap};
use std::future::Future;
use std::pin::Pin;
use std::sync::Arc;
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
    /// PostgreSQL refused the connection or the URL is malformed.
    #[error("{url}: cannot connect to PostgreSQL: {message}")]
    Connect { url: String, message: String },
    /// The database lies on a network file system (SQLite locking is unreliable there).
    #[error("{path}: the database is on a network file system ({fs}); SQLite locking is not reliable there — put it on a local disk (--db or JAMRHEO_DB)")]
    NetworkFileSystem { path: String, fs: String },
    /// An SQLite database that does not exist, given to a command that does not create one.
    #[error("{path}: no such database (check --db or JAMRHEO_DB; `jamrheo submit` creates one)")]
    NoDatabase { path: String },
    /// A directory given as the SQLite file (SQLite itself only says "unable to open
    /// database file").
    #[error("{path}: a directory, not a database file (check --db or JAMRHEO_DB)")]
    Directory { path: String },
    /// A resubmission that would change the campaign's jobs beyond an extension, refused.
    #[error("campaign {campaign:?} differs from its current revision {revision}: {summary}; submit it under a new name, or with --replace to make it the current revision (pending jobs that leave are cancelled; finished ones keep their files but leave the campaign's results)")]
    Revision { campaign: String, revision: i64, summary: String },
    /// A submission whose revision another submission of the same campaign replaced while it
    /// was writing its jobs: it stopped, and the other one's revision is current.
    #[error("campaign {campaign:?}: revision {revision} was replaced by revision {by}, submitted at the same time; this submission stopped (check `jamrheo status --campaign {campaign}`, then submit again if it is still wanted)")]
    Superseded { campaign: String, revision: i64, by: i64 },
    /// A campaign whose current revision's submission did not finish (interrupted, or still
    /// running): its jobs are a mixture of two definitions until it is finished.
    #[error("campaign {campaign:?}: revision {revision} is incomplete (its submission was interrupted or is still running); submit the same file again to finish it{hint}")]
    Incomplete { campaign: String, revision: i64, hint: &'static str },
    /// A store call that got no answer within its retry budget.
    #[error("the database gave no answer within {seconds:.0} s")]
    Stalled { seconds: f64 },
    /// A database that is not one of jamrheo's: left as it is.
    #[error("{path}: not a jamrheo database ({what}); nothing was changed (check --db or JAMRHEO_DB)")]
    Foreign { path: String, what: String },
    /// A jamrheo database whose schema this build cannot read without migrating it, or at all.
    #[error("{path}: {message}")]
    Schema { path: String, message: String },
    /// A database that lost what it recorded: no jobs, while its data directory holds results.
    #[error("{path} holds no jobs, but the data directory {data} holds {files} result files of jobs recorded before: the database was lost or replaced (a deleted {path}-wal, a copy of the file alone); restore it from its backup (`jamrheo backup`, docs/engine.md), or give another --data")]
    Lost { path: String, data: String, files: usize },
    /// The database's files were deleted or replaced under an open connection.
    #[error("{path}: {what} was deleted or replaced while this process had the database open; what was recorded since the last checkpoint exists only in this process's open files, so it stops (restore from a backup, docs/engine.md)")]
    Vanished { path: String, what: String },
    /// Anything else (bad argument, inconsistent row).
    #[error("{0}")]
    Invalid(String),
}

/// An input of a claimed job.
#[derive(Clone, Debug, sqlx::FromRow)]
pub struct InputRef {
    /// Its key.
    pub key: String,
    /// Its kind.
    pub kind: JobKind,
    /// Its result file, relative to the data directory.
    pub result_path: Option<String>,
}

/// A job handed to a worker under a lease.
#[derive(Clone, Debug, sqlx::FromRow)]
pub struct ClaimedJob {
    pub id: i64,
    pub key: String,
    pub kind: JobKind,
    #[sqlx(try_from = "rows::Seed")]
    pub seed: u64,
    /// Where it sits in its campaign's grid.
    #[sqlx(flatten)]
    pub point: GridPoint,
    /// Canonical JSON of the parameters.
    pub parameters: String,
    /// Times claimed, this claim included.
    pub attempts: i64,
    /// The lease epoch of this claim (every acknowledgement presents it; see [`Lease`]).
    pub epoch: i64,
    /// Whether the job must run alone in its worker (a worker died holding it beside others).
    pub isolate: bool,
    /// Its inputs (all succeeded).
    #[sqlx(skip)]
    pub inputs: Vec<InputRef>,
}

impl ClaimedJob {
    /// The lease this claim holds.
    pub fn lease(&self) -> Lease {
        Lease { job: self.id, epoch: self.epoch }
    }
}

/// A lease as an acknowledgement presents it: the job and the epoch it was claimed with. Each
/// claim increments the job's epoch, so a holder whose lease expired and was claimed again
/// (by another worker, or by another thread of the same one) is refused — a fencing token.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub struct Lease {
    /// Job id.
    pub job: i64,
    /// The job's lease epoch at the claim.
    pub epoch: i64,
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

/// A `work` process and its identity: host, boot, PID namespace, pid and process start
/// time. A worker is provably dead only to an observer on the same host, boot and PID
/// namespace that finds no process with that pid and start time (or to one on the same host
/// after a reboot); any other worker is left to its leases' expiry.
#[derive(Clone, Debug, PartialEq, Eq, sqlx::FromRow)]
pub struct WorkerInfo {
    pub id: String,
    pub host: String,
    pub pid: i64,
    /// Process start time (clock ticks since boot), to tell a reused pid apart.
    pub process_start: i64,
    pub threads: i64,
    /// The kernel's boot id (`/proc/sys/kernel/random/boot_id`; empty when unknown).
    pub boot_id: String,
    /// The PID namespace (`/proc/self/ns/pid`, e.g. `pid:[4026531836]`; empty when unknown).
    pub pid_namespace: String,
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
    /// The campaign's current revision after the submission.
    pub revision: i64,
    /// new | unchanged | extension | replacement.
    pub change: &'static str,
    /// Jobs that joined the campaign.
    pub joined: usize,
    /// Jobs that left it (a replacement).
    pub left: usize,
    /// Of those, the unfinished ones cancelled (no other live campaign lists them).
    pub cancelled: usize,
}

/// One failure group in a status report.
#[derive(Clone, Debug, Serialize, sqlx::FromRow)]
pub struct FailureGroup {
    pub kind: String,
    pub state: JobState,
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
    /// With a campaign: its current revision.
    pub revision: Option<i64>,
    /// With a campaign: its revisions so far.
    pub revisions: Option<i64>,
    /// With a campaign: jobs that left it through replaced revisions, per current state.
    pub superseded: BTreeMap<String, i64>,
    /// With a campaign: whether its current revision's submission finished (false while an
    /// interrupted or running submission has written only part of its jobs).
    pub revision_complete: Option<bool>,
}

impl StatusReport {
    /// The jobs in `state`.
    pub fn count(&self, state: JobState) -> i64 {
        self.states.get(state.as_str()).copied().unwrap_or(0)
    }

    /// The jobs of `kind` in `state`.
    pub fn count_of(&self, kind: &str, state: JobState) -> i64 {
        self.kinds.get(kind).and_then(|c| c.get(state.as_str())).copied().unwrap_or(0)
    }
}

/// Jobs of a scope that did not succeed and cannot run on their own (what decides the exit
/// status of `work` and `run`).
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct Unsuccessful {
    pub failed: i64,
    pub dead: i64,
    pub blocked: i64,
    /// The first failure in claim order: `kind key: message` of a failed or dead job, else
    /// of a blocked one.
    pub first_error: Option<String>,
}

impl Unsuccessful {
    /// Whether every job is succeeded, runnable or cancelled.
    pub fn is_empty(&self) -> bool {
        self.failed + self.dead + self.blocked == 0
    }
}

/// A scalar result row of a campaign (for the aggregated table).
#[derive(Clone, Debug, sqlx::FromRow)]
pub struct ResultRow {
    pub kind: JobKind,
    #[sqlx(try_from = "rows::Seed")]
    pub seed: u64,
    /// Where it sits in its campaign's grid.
    #[sqlx(flatten)]
    pub point: GridPoint,
    pub name: String,
    #[sqlx(try_from = "rows::Scalar")]
    pub value: f64,
}

/// A job as listed for diagnostics: key, kind, state, attempts and result file.
#[derive(Clone, Debug, PartialEq, sqlx::FromRow)]
pub struct JobListing {
    pub key: String,
    pub kind: JobKind,
    pub state: JobState,
    /// Times claimed.
    pub attempts: i64,
    /// Result file, relative to the data directory (succeeded jobs).
    pub result_path: Option<String>,
}

/// A scalar result of a job.
#[derive(Clone, Debug, PartialEq, sqlx::FromRow)]
pub struct StoredScalar {
    /// The job's key.
    pub key: String,
    pub name: String,
    /// The value (NaN where it was not finite and the database has no NaN).
    #[sqlx(try_from = "rows::Scalar")]
    pub value: f64,
}

/// An entry of the event log.
#[derive(Clone, Debug, PartialEq, Eq, sqlx::FromRow)]
pub struct JobEvent {
    /// The job's key.
    pub key: String,
    /// claimed, succeeded, failed, released, expired, reclaimed, charged, requeued, merged.
    pub event: String,
    /// The worker, where one did it.
    pub worker: Option<String>,
    /// When, in ms since the Unix epoch.
    pub at: i64,
}

/// A campaign listing a job, with the campaign's current revision.
#[derive(Clone, Debug, PartialEq, Eq, sqlx::FromRow)]
pub struct CampaignListing {
    pub name: String,
    pub revision: i64,
}

/// A submitted Slurm job of a campaign (PostgreSQL stores only).
#[derive(Clone, Debug, PartialEq, Eq, sqlx::FromRow)]
pub struct SlurmJob {
    pub slurm_job_id: String,
    pub array_spec: String,
}

/// The jobs a worker takes: every job, or those of some campaigns — the jobs of their current
/// revisions, which include every input those jobs need (an expansion lists its inputs, so a
/// prepare job shared with another campaign belongs to both). Resolved from campaign names by
/// [`JobStore::scope`]; the SQL it adds names only integer ids.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct Scope {
    /// Campaign ids; `None` is every job.
    ids: Option<Vec<i64>>,
}

impl Scope {
    /// Every job in the database.
    pub fn all() -> Self {
        Self { ids: None }
    }

    /// The jobs of the campaigns with these ids.
    pub(crate) fn campaigns(ids: Vec<i64>) -> Self {
        Self { ids: Some(ids) }
    }

    /// Whether this is every job.
    pub fn is_all(&self) -> bool {
        self.ids.is_none()
    }

    /// `AND key IN (…)` restricting a `jobs` query to the scope (empty for every job).
    pub(crate) fn sql(&self) -> String {
        match &self.ids {
            None => String::new(),
            Some(ids) => {
                let list = if ids.is_empty() {
                    "NULL".to_string()
                } else {
                    ids.iter().map(i64::to_string).collect::<Vec<_>>().join(",")
                };
                format!(" AND key IN (SELECT job_key FROM campaign_jobs WHERE campaign_id IN ({list}))")
            }
        }
    }
}

/// What a store operation returns: a boxed future, so that a [`Store`] can call the
/// operations of either backend through one `dyn` object.
pub type Call<'a, T> = Pin<Box<dyn Future<Output = Result<T, StoreError>> + Send + 'a>>;

/// The store interface of the engine.
pub trait JobStore: Send + Sync + 'static {
    /// Adds a campaign and its graph (jobs already present, same key, are shared) as a new
    /// revision where its content changed: identical content is a no-op, a pure extension a
    /// new revision; anything else is refused ([`StoreError::Revision`]) unless `revise` is
    /// [`Revise::Replace`] (module `engine::revision`).
    fn submit_as<'a>(&'a self, campaign: &'a Campaign, jobs: &'a [JobSpec], revise: Revise) -> Call<'a, SubmitReport>;
    /// [`JobStore::submit_as`] refusing anything but identical content or an extension.
    fn submit<'a>(&'a self, campaign: &'a Campaign, jobs: &'a [JobSpec]) -> Call<'a, SubmitReport> {
        self.submit_as(campaign, jobs, Revise::Extend)
    }
    /// Registers a worker process.
    fn register_worker<'a>(&'a self, worker: &'a WorkerInfo) -> Call<'a, ()>;
    /// Removes a worker process.
    fn unregister_worker<'a>(&'a self, worker: &'a str) -> Call<'a, ()>;
    /// Resolves campaign names into a [`Scope`] (none: every job); an unknown name is an error
    /// naming it.
    fn scope<'a>(&'a self, campaigns: &'a [String]) -> Call<'a, Scope>;
    /// Claims up to `n` ready jobs of `kinds` in `scope` with a lease of `ttl` (lease times
    /// from the store's clock). Jobs marked to run alone are claimed only when `alone` (the
    /// caller runs nothing else).
    fn claim_jobs<'a>(
        &'a self,
        worker: &'a str,
        kinds: &'a [JobKind],
        scope: &'a Scope,
        n: usize,
        ttl: Duration,
        alone: bool,
    ) -> Call<'a, Vec<ClaimedJob>>;
    /// [`JobStore::claim_jobs`] of any job, for a caller that runs nothing else.
    fn claim<'a>(
        &'a self,
        worker: &'a str,
        kinds: &'a [JobKind],
        n: usize,
        ttl: Duration,
    ) -> Call<'a, Vec<ClaimedJob>> {
        Box::pin(async move { self.claim_jobs(worker, kinds, &Scope::all(), n, ttl, true).await })
    }
    /// Renews `leases` (taking back one whose expiry requeued it from `worker` while no one
    /// claimed it since); returns the job ids whose lease is no longer held (or whose epoch
    /// moved on). Fails with [`StoreError::Vanished`] when the database's files were deleted
    /// or replaced under this process.
    fn heartbeat<'a>(&'a self, worker: &'a str, leases: &'a [Lease], ttl: Duration) -> Call<'a, Vec<i64>>;
    /// Marks a job succeeded and stores its scalars (only while `worker` holds `lease` at its
    /// epoch). Non-finite scalars are stored as such (NaN is SQL NULL on SQLite) and read back.
    fn complete<'a>(&'a self, worker: &'a str, lease: Lease, completion: &'a Completion) -> Call<'a, Ack>;
    /// Records a failed attempt: back to pending if retryable and under `max_failures` (not
    /// claimed again before a back-off of 2^(failures−1) s, at most 60 s), else failed, and
    /// its dependants blocked.
    fn fail<'a>(&'a self, worker: &'a str, lease: Lease, failure: &'a Failure, max_failures: i64) -> Call<'a, Ack>;
    /// Returns an interrupted job to pending without counting a failure.
    fn release<'a>(&'a self, worker: &'a str, lease: Lease, wall_seconds: f64) -> Call<'a, Ack>;
    /// Requeues jobs whose lease expired by the store's clock. Only a holder known dead (not
    /// registered, or its heartbeat silent for [`DEAD_AFTER`]) is charged: a job it held alone
    /// is charged a crash (dead at `max_crashes`), one held beside others is requeued
    /// uncharged, to run alone next time. The job of a holder not known dead (frozen, cut off)
    /// is requeued uncharged and remembers it: its heartbeat may take the lease back while no
    /// one claimed the job, and the job is charged if the holder later turns out dead.
    fn expire_leases(&self, max_crashes: i64) -> Call<'_, usize>;
    /// Workers registered on `host`.
    fn local_workers<'a>(&'a self, host: &'a str) -> Call<'a, Vec<WorkerInfo>>;
    /// Requeues at once every job leased by the given (dead) workers, charged as
    /// [`JobStore::expire_leases`] charges, and forgets them.
    fn reclaim_workers<'a>(&'a self, workers: &'a [String], max_crashes: i64) -> Call<'a, usize>;
    /// Pending and running jobs of `kinds` in `scope` (a worker stops when none remain).
    fn remaining<'a>(&'a self, kinds: &'a [JobKind], scope: &'a Scope) -> Call<'a, i64>;
    /// Counts, throughput, ETA and failures.
    fn status<'a>(&'a self, campaign: Option<&'a str>) -> Call<'a, StatusReport>;
    /// Requeues retryable failures (optionally of one campaign; `jamrheo resume`).
    fn requeue_retryable<'a>(&'a self, campaign: Option<&'a str>) -> Call<'a, usize>;
    /// Requeues every failed and dead job (optionally of one campaign) and unblocks dependants.
    fn retry_failed<'a>(&'a self, campaign: Option<&'a str>) -> Call<'a, usize>;
    /// Cancels the unfinished jobs of a campaign (or all) that no live campaign shares.
    fn cancel<'a>(&'a self, campaign: Option<&'a str>) -> Call<'a, usize>;
    /// Scalar results of a campaign's succeeded jobs.
    fn campaign_results<'a>(&'a self, campaign: &'a str) -> Call<'a, Vec<ResultRow>>;
    /// Folds the WAL back into the database (passive: never blocks readers or writers).
    fn checkpoint_wal(&self) -> Call<'_, ()>;
    /// The campaigns listing job `key`, with their current revisions (the provenance of its
    /// files).
    fn job_campaigns<'a>(&'a self, key: &'a str) -> Call<'a, Vec<CampaignListing>>;
}

/// Every operation of a store beyond the worker's [`JobStore`]: diagnostics, the reads of
/// the commands and the analysis, shards, repairs and backups. [`SqlStore`] implements it once
/// for both backends; a [`Store`] is one behind a `dyn` object.
pub trait Operations: JobStore {
    /// Closes the connections.
    fn close(&self) -> Pin<Box<dyn Future<Output = ()> + Send + '_>>;
    /// Writes a consistent copy of an SQLite database to the new file `to`
    /// ([`backend::Backend::backup`]); a PostgreSQL database is backed up with the server's
    /// own tools.
    fn backup<'a>(&'a self, to: &'a std::path::Path) -> Call<'a, ()>;
    /// Refuses a database with no jobs whose data directory `data` holds result files (lost
    /// or replaced, not new).
    fn check_recorded<'a>(&'a self, data: &'a std::path::Path) -> Call<'a, ()>;
    /// Every job with its state, attempts and result file — diagnostics and tests.
    fn jobs(&self) -> Call<'_, Vec<JobListing>>;
    /// Every scalar result, by job key and name — diagnostics and tests.
    fn all_results(&self) -> Call<'_, Vec<StoredScalar>>;
    /// The event log — diagnostics and tests.
    fn events(&self) -> Call<'_, Vec<JobEvent>>;
    /// The provenance JSON of a job.
    fn provenance<'a>(&'a self, key: &'a str) -> Call<'a, Option<String>>;
    /// The current revision of a campaign.
    fn campaign_revision<'a>(&'a self, campaign: &'a str) -> Call<'a, i64>;
    /// Failed, dead and blocked jobs of `scope`, with the first error.
    fn unsuccessful<'a>(&'a self, scope: &'a Scope) -> Call<'a, Unsuccessful>;
    /// Every job of `campaign` matching `filter`, with its state and scalars.
    fn campaign_jobs<'a>(&'a self, campaign: &'a str, filter: &'a JobFilter) -> Call<'a, Vec<JobRecord>>;
    /// The campaign's TOML definition and the file it was submitted from.
    fn campaign_definition<'a>(&'a self, campaign: &'a str) -> Call<'a, CampaignRow>;
    /// Unfinished (pending or running) jobs as pending, their succeeded inputs, and the
    /// campaigns listing them — the content of shards.
    fn export_unfinished(&self) -> Call<'_, Export>;
    /// Succeeded jobs of the database, with their scalars (what a shard merges back).
    fn export_succeeded(&self) -> Call<'_, Vec<JobRow>>;
    /// Marks the given succeeded jobs succeeded here where they are not (nor running), with
    /// their scalars; returns how many changed. Merging the same rows twice changes nothing.
    fn merge_succeeded<'a>(&'a self, jobs: &'a [JobRow]) -> Call<'a, usize>;
    /// Returns the jobs `keys` (key, why: their result files are damaged) and every finished
    /// job that used them, transitively, to pending without results; returns how many changed.
    fn requeue_damaged<'a>(&'a self, keys: &'a [(String, String)]) -> Call<'a, usize>;
    /// Makes every runnable job's count of unfinished inputs and its blocked state agree with
    /// its inputs' states, in short batches, safe beside running workers (run by `resume`, and
    /// after retry, cancel, revival and shard merge); returns the rows it changed.
    fn repair_inputs(&self) -> Call<'_, usize>;
    /// Records a submitted Slurm job (PostgreSQL only: Slurm arrays need a shared server).
    fn record_slurm_job<'a>(
        &'a self,
        campaign: &'a str,
        slurm_job_id: &'a str,
        array_spec: &'a str,
        script: &'a str,
    ) -> Call<'a, ()>;
    /// Recorded Slurm jobs of a campaign, oldest first (none on SQLite).
    fn slurm_jobs<'a>(&'a self, campaign: &'a str) -> Call<'a, Vec<SlurmJob>>;
    /// Every job with its measured times and campaigns.
    fn job_summaries(&self) -> Call<'_, Vec<JobSummary>>;
    /// Every job of `campaign` with its key.
    fn campaign_export<'a>(&'a self, campaign: &'a str) -> Call<'a, Vec<KeyedJob>>;
    /// Names of every campaign.
    fn campaign_names(&self) -> Call<'_, Vec<String>>;
}

/// How long a registered worker's heartbeat may be silent before it counts as dead (its
/// expired leases are then charged as crashes): far longer than any lease, so a worker frozen
/// past its lease (SIGSTOP, a suspend, an outage of the store) is not taken for a crashed one.
pub const DEAD_AFTER: Duration = Duration::from_secs(600);

/// Milliseconds since the Unix epoch by this process's wall clock (shifted by
/// `JAMRHEO_TEST_CLOCK_OFFSET_MS` where a test sets it, as a stepped clock would be). No lease
/// time comes from here.
pub fn host_clock_ms() -> i64 {
    static OFFSET: std::sync::OnceLock<i64> = std::sync::OnceLock::new();
    let offset =
        *OFFSET.get_or_init(|| std::env::var(CLOCK_OFFSET_ENV).ok().and_then(|v| v.trim().parse().ok()).unwrap_or(0));
    let wall =
        std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).map(|d| d.as_millis() as i64).unwrap_or(0);
    wall + offset
}

/// Milliseconds since this host booted, suspends included (CLOCK_BOOTTIME): one clock for
/// every process of a boot, never stepped with the wall clock.
pub fn boot_clock_ms() -> i64 {
    let mut t = libc::timespec { tv_sec: 0, tv_nsec: 0 };
    // SAFETY: `t` is a valid, writable timespec.
    let rc = unsafe { libc::clock_gettime(libc::CLOCK_BOOTTIME, &mut t) };
    if rc != 0 {
        return 0;
    }
    t.tv_sec * 1000 + t.tv_nsec / 1_000_000
}

/// Test-only: milliseconds added to this process's own clock ([`now_ms`]).
pub const CLOCK_OFFSET_ENV: &str = "JAMRHEO_TEST_CLOCK_OFFSET_MS";

/// Milliseconds since the Unix epoch by this process's own clock ([`host_clock_ms`], shifted
/// by `JAMRHEO_TEST_CLOCK_OFFSET_MS` where a test sets it, to show that clock skew and steps
/// are harmless). Lease times never come from here: a store takes them from its own clock
/// (the server's on PostgreSQL; on SQLite the host's boot clock, [`boot_clock_ms`]).
pub fn now_ms() -> i64 {
    host_clock_ms()
}

/// One job of a campaign with its state and scalar results (the aggregation query).
#[derive(Clone, Debug, sqlx::FromRow)]
pub struct JobRecord {
    pub kind: JobKind,
    #[sqlx(try_from = "rows::Seed")]
    pub seed: u64,
    /// Where it sits in its campaign's grid.
    #[sqlx(flatten)]
    pub point: GridPoint,
    pub state: JobState,
    /// Result file, relative to the data directory (succeeded jobs).
    pub result_path: Option<String>,
    /// Scalar results (succeeded jobs).
    #[sqlx(skip)]
    pub scalars: BTreeMap<String, f64>,
}

/// A job of a campaign's export: its key and its record.
#[derive(Clone, Debug, sqlx::FromRow)]
pub struct KeyedJob {
    pub key: String,
    #[sqlx(flatten)]
    pub job: JobRecord,
}

/// Fields a query may filter on (`--where dphi=1e-4,omega=1e-2`): the grid's axes
/// ([`Axis::field`]) and the seed.
pub fn filter_fields() -> Vec<&'static str> {
    Axis::ALL.iter().map(|a| a.field()).chain(["seed"]).collect()
}

/// Filters of a campaign query: every value is bound as a parameter, never spliced into SQL.
/// Grid values match within a relative 1e-9 (a campaign's `1e-4` and the user's `0.0001`).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct JobFilter {
    pub kind: Option<JobKind>,
    /// The coordinates to match (within a relative 1e-9); one it lacks matches any.
    pub point: GridPoint,
    pub seed: Option<u64>,
}

impl JobFilter {
    /// The selection of `--protocol` (a job kind's name, or none) and `--where` (as
    /// [`Self::parse_where`]), as the command line and the Python package take it.
    pub fn select(protocol: Option<&str>, filter: &str) -> Result<Self, StoreError> {
        let mut f = Self::parse_where(filter)?;
        if let Some(p) = protocol {
            f.kind = Some(p.parse().map_err(|e| StoreError::Invalid(format!("--protocol: {e}")))?);
        }
        Ok(f)
    }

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
            if let Some(axis) = Axis::from_field(k) {
                *f.point.get_mut(axis) = Some(num()?);
                continue;
            }
            match k {
                "seed" => {
                    f.seed = Some(
                        v.parse()
                            .map_err(|_| StoreError::Invalid(format!("--where: seed = {v:?} is not an integer")))?,
                    )
                }
                _ => {
                    return Err(StoreError::Invalid(format!(
                        "--where: unknown field {k:?}; valid fields: {}",
                        filter_fields().join(", ")
                    )))
                }
            }
        }
        Ok(f)
    }
}

/// Assembles a status report from the backend's counts (shared by both backends).
pub(crate) fn status_report(
    campaign: Option<&str>,
    rows: &[rows::KindStateCount],
    succeeded_last_hour: i64,
    last_10min: i64,
    active_threads: i64,
    failures: Vec<FailureGroup>,
) -> StatusReport {
    let every = || JobState::ALL.iter().map(|s| (s.as_str().to_string(), 0)).collect::<BTreeMap<String, i64>>();
    let mut states = every();
    let mut kinds: BTreeMap<String, BTreeMap<String, i64>> = BTreeMap::new();
    let mut time: BTreeMap<String, (i64, f64)> = BTreeMap::new();
    let mut remaining: BTreeMap<String, i64> = BTreeMap::new();
    for r in rows {
        let state = r.state.as_str();
        *states.entry(state.to_string()).or_default() += r.jobs;
        *kinds.entry(r.kind.clone()).or_insert_with(every).entry(state.to_string()).or_default() += r.jobs;
        if r.state == JobState::Succeeded {
            time.insert(r.kind.clone(), (r.jobs, r.wall_seconds));
        }
        if r.state.is_unfinished() {
            *remaining.entry(r.kind.clone()).or_default() += r.jobs;
        }
    }
    let mean_job_seconds: BTreeMap<String, f64> =
        time.iter().filter(|(_, (n, _))| *n > 0).map(|(k, (n, s))| (k.clone(), s / *n as f64)).collect();
    let overall_mean = {
        let (n, s) = time.values().fold((0i64, 0.0), |a, b| (a.0 + b.0, a.1 + b.1));
        (n > 0).then(|| s / n as f64)
    };
    let eta_seconds = if remaining.values().sum::<i64>() == 0 {
        Some(0.0)
    } else {
        let mut total = 0.0;
        let mut known = true;
        for (k, n) in &remaining {
            match mean_job_seconds.get(k).copied().or(overall_mean) {
                Some(t) => total += t * *n as f64,
                None => known = false,
            }
        }
        known.then(|| total / active_threads.max(1) as f64)
    };
    StatusReport {
        campaign: campaign.map(str::to_string),
        states,
        kinds,
        mean_job_seconds,
        succeeded_last_hour,
        throughput_per_hour: last_10min as f64 * 6.0,
        active_threads,
        eta_seconds,
        failures,
        revision: None,
        revisions: None,
        superseded: BTreeMap::new(),
        revision_complete: None,
    }
}

/// A job of a submission that is new to the database.
pub(crate) struct NewJob<'a> {
    pub job: &'a JobSpec,
    /// Inputs not yet succeeded.
    pub deps_left: i64,
    /// Why it starts blocked (an input failed, died, was blocked or cancelled).
    pub blocked: Option<String>,
}

/// The jobs of `jobs` not in `existing` (by key), with their counters (inputs must come
/// before their dependants).
pub(crate) fn plan_submission<'a>(
    jobs: &'a [JobSpec],
    existing: &HashMap<String, rows::Member>,
) -> Result<Vec<NewJob<'a>>, StoreError> {
    let mut fresh: Vec<NewJob> = Vec::new();
    let mut fresh_state: HashMap<&str, bool> = HashMap::new(); // key → blocked
    for j in jobs {
        if existing.contains_key(&j.key) || fresh_state.contains_key(j.key.as_str()) {
            continue;
        }
        let mut deps_left = 0;
        let mut blocked = None;
        for i in &j.inputs {
            match (existing.get(i), fresh_state.get(i.as_str())) {
                (Some(m), _) => {
                    if m.state != JobState::Succeeded {
                        deps_left += 1;
                    }
                    if (m.state.is_unsuccessful() || m.state == JobState::Cancelled) && blocked.is_none() {
                        blocked = Some(format!("input {} {} is {}", m.kind.as_str(), &i[..12], m.state));
                    }
                }
                (None, Some(b)) => {
                    deps_left += 1;
                    if *b && blocked.is_none() {
                        blocked = Some(format!("input {} is blocked", &i[..12]));
                    }
                }
                (None, None) => return Err(StoreError::Invalid(format!("job {} lists input {i} before it", j.key))),
            }
        }
        fresh_state.insert(j.key.as_str(), blocked.is_some());
        fresh.push(NewJob { job: j, deps_left, blocked });
    }
    Ok(fresh)
}

/// A campaign as exported to a shard.
#[derive(Clone, Debug, PartialEq, sqlx::FromRow)]
pub struct CampaignRow {
    pub name: String,
    pub file: String,
    pub definition: String,
}

/// What a shard holds: campaigns and their jobs.
#[derive(Clone, Debug, PartialEq)]
pub struct Export {
    pub campaigns: Vec<CampaignRow>,
    pub jobs: Vec<JobRow>,
}

/// A job with everything a self-contained shard (or a merge back) needs.
#[derive(Clone, Debug, PartialEq, sqlx::FromRow)]
pub struct JobRow {
    pub key: String,
    pub kind: String,
    pub seed: i64,
    /// Where it sits in its campaign's grid.
    #[sqlx(flatten)]
    pub point: GridPoint,
    pub parameters: String,
    /// Pending (to run) or succeeded (an input, with its result).
    pub state: JobState,
    pub attempts: i64,
    pub wall_seconds: f64,
    pub result_path: Option<String>,
    pub provenance: Option<String>,
    /// Input keys.
    #[sqlx(skip)]
    pub inputs: Vec<String>,
    /// Names of the campaigns that list it.
    #[sqlx(skip)]
    pub campaigns: Vec<String>,
    /// Scalar results (succeeded jobs).
    #[sqlx(skip)]
    pub scalars: Vec<(String, f64)>,
}

/// Where a job store lives: a PostgreSQL URL or an SQLite file.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum Location {
    /// `postgres://…` or `postgresql://…`.
    Postgres(String),
    /// A file path (or `sqlite://PATH`).
    Sqlite(std::path::PathBuf),
}

impl std::str::FromStr for Location {
    type Err = std::convert::Infallible;

    /// A `--db` value: `postgres://…` or `postgresql://…` is PostgreSQL, anything else an
    /// SQLite file (`sqlite://PATH` or a path). Never fails: a value that is neither a URL
    /// jamrheo reads nor a path is refused when opened ([`Store::open`]), without showing it.
    fn from_str(db: &str) -> Result<Self, Self::Err> {
        Ok(if db.starts_with("postgres://") || db.starts_with("postgresql://") {
            Location::Postgres(db.to_string())
        } else {
            Location::Sqlite(std::path::PathBuf::from(db.strip_prefix("sqlite://").unwrap_or(db)))
        })
    }
}

/// How a command opens the store.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Access {
    /// Creates and migrates an SQLite file that does not exist yet (`submit`, `run`).
    Create,
    /// An existing database, migrated if needed: a mistyped `--db` is an error, not a report
    /// of 0 jobs (every command that changes the store but `submit` and `run`).
    Existing,
    /// An existing database, to read only: nothing is created, migrated or written; a file
    /// that is not jamrheo's, or whose schema is not this build's, is an error naming it.
    ReadOnly,
}

impl Location {
    /// The data directory beside an SQLite file (`X.db` → `X.data`); none for a server.
    pub fn default_data_dir(&self) -> Option<std::path::PathBuf> {
        match self {
            Location::Sqlite(p) => Some(p.with_extension("data")),
            Location::Postgres(_) => None,
        }
    }

    /// Whether the database already exists (a server is assumed to).
    pub fn exists(&self) -> bool {
        match self {
            Location::Sqlite(p) => p.exists(),
            Location::Postgres(_) => true,
        }
    }

    /// For messages: the path, or the URL without its password; a value that is neither (a
    /// libpq `key=value` string, a mistyped scheme, [`Store::open`] refuses it) is not shown.
    pub fn display(&self) -> String {
        match self {
            Location::Sqlite(_) if refuse_misread(self).is_err() => "the --db value (not shown)".to_string(),
            Location::Sqlite(p) => p.display().to_string(),
            Location::Postgres(u) => postgres::redact(u),
        }
    }
}

/// An open job store of either backend: the backend is chosen once, when it is opened
/// ([`open_store`]); every operation is a method of [`Operations`] (and [`JobStore`]) on it.
#[derive(Clone)]
pub struct Store(Arc<dyn Operations>);

/// Opens (creating and migrating) the store at `db` ([`Store::open`] with [`Access::Create`]).
pub async fn open_store(db: &str) -> Result<Store, StoreError> {
    let Ok(location) = db.parse::<Location>();
    Store::open(&location, Access::Create).await
}

/// What a database holds, judged from its tables before anything is written to it.
#[derive(Clone, Debug, PartialEq, Eq)]
pub(crate) enum Contents {
    /// No table at all, or only the migrations' ledger: a new (or empty) database, which a
    /// creating command may set up.
    Empty,
    /// jamrheo's schema.
    Jamrheo,
    /// Something else: a one-line description of it.
    Foreign(String),
}

impl Contents {
    /// Judges a database by the names of its tables: jamrheo's schema has the migrations'
    /// ledger, `jobs` and `campaigns`.
    pub(crate) fn of(tables: &[String]) -> Contents {
        let has = |t: &str| tables.iter().any(|n| n == t);
        // the migrations' ledger alone is a jamrheo database another process is setting up
        // (sqlx creates the ledger before the first migration's transaction)
        if tables.iter().all(|n| n == "_sqlx_migrations" || n == "sqlite_sequence") {
            Contents::Empty
        } else if has("_sqlx_migrations") && has("jobs") && has("campaigns") {
            Contents::Jamrheo
        } else {
            let shown: Vec<&str> = tables.iter().take(5).map(String::as_str).collect();
            let more = if tables.len() > 5 { format!(", … {} in all", tables.len()) } else { String::new() };
            Contents::Foreign(format!("its tables are {}{more}", shown.join(", ")))
        }
    }
}

/// Checks that a database read without migrating has this build's schema: migrations applied
/// up to `latest` (the last of this build), no newer one.
pub(crate) fn check_schema(path: &str, applied: i64, latest: i64) -> Result<(), StoreError> {
    if applied < latest {
        return Err(StoreError::Schema {
            path: path.to_string(),
            message: format!(
                "the database's schema is at migration {applied}, this jamrheo's at {latest}; a command that only \
                 reads never migrates — run `jamrheo resume` (or any command that writes) once to migrate it"
            ),
        });
    }
    if applied > latest {
        return Err(StoreError::Schema {
            path: path.to_string(),
            message: format!(
                "the database's schema is at migration {applied}, newer than this jamrheo's ({latest}); use a newer jamrheo"
            ),
        });
    }
    Ok(())
}

/// Result files (`<2 hex>/<key>.h5`, checkpoints aside) under a data directory, up to `limit`.
pub fn result_files(data: &std::path::Path, limit: usize) -> usize {
    let mut n = 0;
    let Ok(top) = std::fs::read_dir(data) else { return 0 };
    for d in top.flatten() {
        let name = d.file_name();
        let name = name.to_string_lossy();
        if name.len() != 2 || !name.bytes().all(|b| b.is_ascii_hexdigit()) {
            continue;
        }
        let Ok(files) = std::fs::read_dir(d.path()) else { continue };
        for f in files.flatten() {
            let f = f.file_name();
            let f = f.to_string_lossy();
            if is_result_name(&f) {
                n += 1;
                if n >= limit {
                    return n;
                }
            }
        }
    }
    n
}

/// A result file's name: `<job key>.h5` (earlier versions) or `<job key>.e<attempt epoch>.h5`.
fn is_result_name(name: &str) -> bool {
    let Some(stem) = name.strip_suffix(".h5") else { return false };
    if stem.len() < 64 || !stem.is_char_boundary(64) {
        return false;
    }
    let (key, rest) = stem.split_at(64);
    key.bytes().all(|b| b.is_ascii_hexdigit())
        && (rest.is_empty()
            || rest.strip_prefix(".e").is_some_and(|d| !d.is_empty() && d.bytes().all(|b| b.is_ascii_digit())))
}

/// A `--db` value that is neither a URL jamrheo reads nor a file path (a libpq `key=value`
/// string, a mistyped scheme) is refused before anything is opened or created, without showing
/// it ([`crate::engine::secrets::misread_location`]).
fn refuse_misread(location: &Location) -> Result<(), StoreError> {
    let Location::Sqlite(path) = location else { return Ok(()) };
    let db = path.to_string_lossy();
    crate::engine::secrets::misread_location(&db).map_or(Ok(()), |m| Err(StoreError::Invalid(m)))
}

/// A job as `plan` sees it: its state, parameters, measured times and campaigns.
#[derive(Clone, Debug, PartialEq, sqlx::FromRow)]
pub struct JobSummary {
    pub key: String,
    pub kind: JobKind,
    pub state: JobState,
    /// Canonical JSON of the parameters.
    pub parameters: String,
    /// Compute wall time summed over attempts (s).
    pub wall_seconds: f64,
    /// CPU time of the finishing attempt (s), where the provenance records it.
    #[sqlx(skip)]
    pub cpu_seconds: Option<f64>,
    /// Where it sits in its campaign's grid.
    #[sqlx(flatten)]
    pub point: GridPoint,
    /// Names of the campaigns listing it.
    #[sqlx(skip)]
    pub campaigns: Vec<String>,
    /// Keys of its inputs.
    #[sqlx(skip)]
    pub inputs: Vec<String>,
}

impl Store {
    /// The store on an open backend.
    pub fn new(store: impl Operations) -> Self {
        Store(Arc::new(store))
    }

    /// Opens the store at `location` for `access`; the backend is chosen here, once. A value
    /// that is neither a URL jamrheo reads nor a path, a directory given as the SQLite file,
    /// and (but with [`Access::Create`]) an SQLite file that does not exist are errors naming
    /// the database, before anything is opened or created.
    pub async fn open(location: &Location, access: Access) -> Result<Store, StoreError> {
        refuse_misread(location)?;
        if let Location::Sqlite(path) = location {
            if path.is_dir() {
                return Err(StoreError::Directory { path: location.display() });
            }
            if access != Access::Create && !path.exists() {
                return Err(StoreError::NoDatabase { path: location.display() });
            }
        }
        Ok(match (location, access) {
            (Location::Postgres(url), Access::ReadOnly) => Store::new(postgres::PgStore::open_read_only(url).await?),
            (Location::Postgres(url), _) => Store::new(postgres::PgStore::open(url).await?),
            (Location::Sqlite(path), Access::ReadOnly) => Store::new(sqlite::SqliteStore::open_read_only(path).await?),
            (Location::Sqlite(path), _) => Store::new(sqlite::SqliteStore::open(path).await?),
        })
    }

    /// The operations, shared (what a worker's threads hold).
    pub fn handle(&self) -> Arc<dyn Operations> {
        self.0.clone()
    }
}

impl std::ops::Deref for Store {
    type Target = dyn Operations;
    fn deref(&self) -> &(dyn Operations + 'static) {
        &*self.0
    }
}

#[cfg(test)]
mod scope_tests {
    use super::Scope;

    #[test]
    fn a_scope_restricts_by_integer_campaign_ids_only() {
        assert_eq!(Scope::all().sql(), "");
        assert!(Scope::all().is_all());
        assert_eq!(
            Scope::campaigns(vec![3, 7]).sql(),
            " AND key IN (SELECT job_key FROM campaign_jobs WHERE campaign_id IN (3,7))"
        );
        assert!(Scope::campaigns(vec![]).sql().ends_with("IN (NULL))"), "no campaign: no job");
    }
}

#[cfg(test)]
mod contents_tests {
    use super::Contents;

    fn of(tables: &[&str]) -> Contents {
        Contents::of(&tables.iter().map(|t| t.to_string()).collect::<Vec<_>>())
    }

    #[test]
    fn a_database_is_judged_by_its_tables() {
        assert_eq!(of(&[]), Contents::Empty);
        // another process has created the ledger and not yet applied the first migration
        assert_eq!(of(&["_sqlx_migrations"]), Contents::Empty);
        assert_eq!(of(&["_sqlx_migrations", "campaigns", "jobs"]), Contents::Jamrheo);
        assert!(matches!(of(&["users"]), Contents::Foreign(w) if w == "its tables are users"));
        assert!(matches!(of(&["_sqlx_migrations", "users"]), Contents::Foreign(_)));
    }

    #[test]
    fn result_files_are_told_by_their_names() {
        let key = "ab".repeat(32);
        assert!(super::is_result_name(&format!("{key}.h5")));
        assert!(super::is_result_name(&format!("{key}.e12.h5")));
        for bad in [format!("{key}.checkpoint.h5"), format!("{key}.e.h5"), format!("{key}.e1.h5.tmp"), "x.h5".into()] {
            assert!(!super::is_result_name(&bad), "{bad}");
        }
    }
}
