//! Workers: claim jobs under leases, run their protocols on K kernel threads, checkpoint,
//! and report back.
//!
//! Threads: K OS threads run kernels (one job each at a time); the tokio runtime only does
//! database calls (blocked on from the kernel threads, each through the one
//! [`RetryPolicy`](super::retry)) and one heartbeat task that renews every TTL/3 the leases
//! of jobs a live thread runs, requeues expired leases (by the store's clock), reclaims at
//! once the jobs of provably dead `work` processes (same host, boot and PID namespace, no
//! process with that pid and start time; any other worker is left to lease expiry), and
//! checkpoints the WAL. A job whose lease is lost (expired, reclaimed, or cancelled) is
//! abandoned at its next unit of work; every acknowledgement carries the lease epoch it was
//! claimed with, so a stale one is refused. A job requeued after its worker died beside other
//! jobs runs alone next time, so only a poison job is charged its crashes.
//!
//! Protocols join through [`protocol_for`], the one match from [`JobKind`] to a
//! [`JobProtocol`]: it builds the initial state machine from the job's parameters and input
//! files, drives it with [`drive_job`] (resume from the job's checkpoint, save every
//! `checkpoint_interval`, stop on SIGINT/SIGTERM with a final checkpoint), writes the result
//! file and returns the scalars stored in the database. A failed job is recorded and the
//! thread moves on; a panic is caught and recorded as a failure.

use super::graph::JobKind;
pub use super::host::{boot_id, environmental_fault, hostname, pid_namespace, process_alive, process_start};
use super::retry::{retry, retry_noting, transient, RetryPolicy};
use super::store::{Ack, ClaimedJob, Completion, Failure, JobStore, Lease, Scope, StoreError, WorkerInfo};
use crate::io::checkpoint::{self, CheckpointError};
use crate::io::records::{Record, RecordError};
use crate::io::results::{AttemptClock, Provenance};
use crate::protocol::{Advance, ParameterError, Parameters, ProtocolError, StateMachine};
use std::collections::HashMap;
use std::marker::PhantomData;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, AtomicI32, AtomicU64, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};
use thiserror::Error;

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

/// What kind of failure ended a job (stored as [`ErrorKind::as_str`] in the job's row).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ErrorKind {
    /// The kernel failed (FIRE hit its cap, an eigensolver did not converge …).
    Kernel,
    /// The job's parameters are out of range.
    InvalidParameter,
    /// Reading or writing a file failed (retryable).
    Io,
    /// An input job's result file is missing or malformed.
    Input,
    /// The protocol panicked.
    Panic,
    /// This build cannot run the job's kind.
    Unsupported,
}

impl ErrorKind {
    /// The name stored in the database and printed in logs.
    pub fn as_str(self) -> &'static str {
        match self {
            ErrorKind::Kernel => "kernel",
            ErrorKind::InvalidParameter => "invalid_parameter",
            ErrorKind::Io => "io",
            ErrorKind::Input => "input",
            ErrorKind::Panic => "panic",
            ErrorKind::Unsupported => "unsupported",
        }
    }
}

impl std::fmt::Display for ErrorKind {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.as_str())
    }
}

/// Why a job failed.
#[derive(Clone, Debug)]
pub struct JobError {
    pub kind: ErrorKind,
    /// One line.
    pub message: String,
    /// Whether a retry may succeed.
    pub retryable: bool,
}

impl JobError {
    /// A failure no retry can mend.
    fn fatal(kind: ErrorKind, message: impl std::fmt::Display) -> Self {
        Self { kind, message: message.to_string(), retryable: false }
    }
    fn io(message: impl std::fmt::Display) -> Self {
        Self { kind: ErrorKind::Io, message: message.to_string(), retryable: true }
    }
    fn input(message: impl std::fmt::Display) -> Self {
        Self::fatal(ErrorKind::Input, message)
    }
}

impl From<RecordError> for JobError {
    fn from(e: RecordError) -> Self {
        match e {
            RecordError::Input(m) => JobError::input(m),
            RecordError::Analysis(m) => JobError::fatal(ErrorKind::Kernel, m),
            RecordError::Write(m) => JobError::io(m),
        }
    }
}

impl From<ParameterError> for JobError {
    fn from(e: ParameterError) -> Self {
        JobError::fatal(ErrorKind::InvalidParameter, e)
    }
}

impl From<ProtocolError> for JobError {
    fn from(e: ProtocolError) -> Self {
        match e {
            ProtocolError::Kernel { .. } | ProtocolError::Modes(_) => JobError::fatal(ErrorKind::Kernel, e),
            ProtocolError::InvalidParameter(_) | ProtocolError::NoJammingPoint { .. } => {
                JobError::fatal(ErrorKind::InvalidParameter, e)
            }
        }
    }
}

/// How a run of a job ended.
pub enum JobRun {
    /// Finished: the scalars to store (the result file is written).
    Done(Vec<(String, f64)>),
    /// Stopped by a signal after a checkpoint.
    Interrupted,
    /// The lease was lost; abandoned.
    Lost,
}

/// Reports from running jobs (the CLI draws progress bars from them).
pub trait WorkerEvents: Send + Sync {
    /// A log line.
    fn log(&self, line: &str);
    /// Thread `slot` started `job`.
    fn started(&self, _slot: usize, _job: &ClaimedJob) {}
    /// Progress of the job on `slot`.
    fn progress(&self, _slot: usize, _done: u64, _total: u64, _message: &str) {}
    /// The job on `slot` ended, as `end` says.
    fn finished(&self, _slot: usize, _job: &ClaimedJob, _end: JobEnd) {}
}

/// How a job's run on a worker ended (for [`WorkerEvents::finished`]).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum JobEnd {
    /// Its result is recorded.
    Succeeded,
    /// It failed (recorded as a failure; retried if retryable).
    Failed,
    /// Stopped and checkpointed (a signal, or a data directory that takes no writes).
    Interrupted,
    /// Its lease was lost: abandoned.
    Lost,
}

impl JobEnd {
    /// The word for it: succeeded, failed, interrupted, lost.
    pub fn as_str(self) -> &'static str {
        match self {
            JobEnd::Succeeded => "succeeded",
            JobEnd::Failed => "failed",
            JobEnd::Interrupted => "interrupted",
            JobEnd::Lost => "lost",
        }
    }
}

/// Logs to stderr.
pub struct StderrEvents;

impl WorkerEvents for StderrEvents {
    /// A closed stderr (the reader of a pipe went away) loses the line, never panics.
    fn log(&self, line: &str) {
        use std::io::Write;
        let _ = writeln!(std::io::stderr().lock(), "{line}");
    }
}

/// What one job run needs besides its parameters.
pub struct JobContext<'a> {
    /// The job.
    pub job: &'a ClaimedJob,
    /// Data directory.
    pub data_dir: &'a Path,
    /// Where the result goes (absolute).
    pub result_path: PathBuf,
    /// The job's checkpoint file.
    pub checkpoint_path: PathBuf,
    /// Checkpoint period.
    pub checkpoint_interval: Duration,
    /// Set on SIGINT/SIGTERM: checkpoint and stop.
    pub stop: &'a AtomicBool,
    /// Set when the lease is lost: stop without saving.
    pub abort: &'a AtomicBool,
    /// Progress and logs.
    pub events: &'a dyn WorkerEvents,
    /// The kernel thread's slot (for progress).
    pub slot: usize,
    /// Start, wall and CPU time of this attempt (provenance).
    pub clock: AttemptClock,
    /// Campaigns listing the job, comma-separated (provenance).
    pub campaigns: String,
    /// Current revision of the first of them (provenance; 1 when none lists it).
    pub campaign_revision: i64,
}

impl JobContext<'_> {
    /// The result file of input `i` (absolute).
    pub fn input_path(&self, i: usize) -> Result<PathBuf, JobError> {
        let input =
            self.job.inputs.get(i).ok_or_else(|| JobError::input(format!("job {} has no input {i}", self.job.key)))?;
        let rel = input
            .result_path
            .as_ref()
            .ok_or_else(|| JobError::input(format!("input {} {} has no result file", input.kind, &input.key[..12])))?;
        Ok(self.data_dir.join(rel))
    }
}

/// A protocol as the worker runs it.
pub trait JobProtocol: Sync {
    /// Runs `ctx.job` to completion (or interruption), writing `ctx.result_path`.
    fn run(&self, ctx: &JobContext) -> Result<JobRun, JobError>;
}

/// The one runner of every protocol `P`: parse and validate the job's stored parameters,
/// start `P`'s state machine from its input's result file (or resume it from the job's
/// checkpoint), drive it with checkpoints ([`drive_job`]; a stop or a lost lease ends it
/// early), write its record tagged with the job's provenance, and return its scalar results.
pub struct Runner<P>(PhantomData<fn() -> P>);

impl<P: Record> JobProtocol for Runner<P> {
    fn run(&self, ctx: &JobContext) -> Result<JobRun, JobError> {
        let parameters: P::Parameters = serde_json::from_str(&ctx.job.parameters)
            .map_err(|e| JobError::fatal(ErrorKind::InvalidParameter, format!("stored parameters: {e}")))?;
        parameters.validate()?;
        let input = match P::INPUT {
            Some(_) => Some(ctx.input_path(0)?),
            None => None,
        };
        // an input that cannot be read: the failure names its file and the command that
        // recomputes a damaged one (with this job)
        let read_input = || {
            P::read_input(input.as_deref()).map_err(|e| {
                let mut e = JobError::from(e);
                if let (ErrorKind::Input, Some(i), Some(path)) = (e.kind, ctx.job.inputs.first(), input.as_deref()) {
                    e.message = format!(
                        "input {} {} ({}): {}; if that file is damaged, `jamrheo verify --repair` recomputes it \
                         and the jobs that used it",
                        i.kind,
                        &i.key[..12.min(i.key.len())],
                        path.display(),
                        e.message
                    );
                }
                e
            })
        };
        let output = match drive_job(ctx, || Ok(P::start(parameters, read_input()?)))? {
            Ok(output) => output,
            Err(run) => return Ok(run),
        };
        // a lease lost during the last unit of work (a mode job's one decomposition) writes nothing
        if ctx.abort.load(Ordering::SeqCst) {
            return Ok(JobRun::Lost);
        }
        P::record(&output, job_provenance(ctx))?.write(&ctx.result_path)?;
        Ok(JobRun::Done(P::scalars(&output).into_iter().map(|(name, v)| (name.to_string(), v)).collect()))
    }
}

macro_rules! runners {
    ($($name:ident $variant:ident: $p:ty),*) => {
        /// The runner of every protocol, in the registry's order (that of [`JobKind::ALL`]).
        static RUNNERS: &[&dyn JobProtocol] = &[$(&Runner::<$p>(PhantomData)),*];
    };
}
crate::with_protocols!(runners);

/// The one place a protocol joins the engine: the runner of `kind`'s protocol, or `None` when
/// this build has none (those jobs stay pending until a build that has it runs).
pub fn protocol_for(kind: JobKind) -> Option<&'static dyn JobProtocol> {
    RUNNERS.get(kind as usize).copied()
}

/// The kinds this build can run.
pub fn supported_kinds() -> Vec<JobKind> {
    JobKind::ALL.into_iter().filter(|k| protocol_for(*k).is_some()).collect()
}

/// Drives a state machine for a job: resume from its checkpoint (a corrupt or mismatching
/// one is logged, deleted, and the job starts over; one that cannot be opened is kept and the
/// attempt fails as a retryable I/O error), save every `checkpoint_interval`, stop
/// with a checkpoint when `stop` is set, abandon when `abort` is set.
pub fn drive_job<S: StateMachine>(
    ctx: &JobContext,
    initial: impl FnOnce() -> Result<S, JobError>,
) -> Result<Result<S::Output, JobRun>, JobError> {
    let key = ctx.job.key.as_str();
    let identity = format!("{} job={key}", S::NAME);
    let path = &ctx.checkpoint_path;
    let mut state = match checkpoint::load_for_job::<S>(path, &identity, Some(key)) {
        Ok(Some(s)) => {
            ctx.events.log(&format!("resuming {} {} from its checkpoint", ctx.job.kind, &key[..12]));
            s
        }
        Ok(None) => initial()?,
        // deleted only when the file itself is wrong (checksum, identity, unreadable state);
        // an error opening or reading it (EIO, EACCES, …) keeps it for the next attempt
        Err(
            e @ (CheckpointError::Corrupt { .. } | CheckpointError::Mismatch { .. } | CheckpointError::State { .. }),
        ) => {
            ctx.events.log(&format!(
                "warning: discarding corrupt checkpoint of {} {}: {e}; restarting the job from its start",
                ctx.job.kind,
                &key[..12]
            ));
            checkpoint::remove(path).map_err(JobError::io)?;
            initial()?
        }
        Err(e @ CheckpointError::Io { .. }) => return Err(JobError::io(format!("{e} (kept for the next attempt)"))),
    };
    let mut last_save = Instant::now();
    loop {
        if ctx.abort.load(Ordering::SeqCst) {
            return Ok(Err(JobRun::Lost));
        }
        if ctx.stop.load(Ordering::SeqCst) {
            checkpoint::save_for_job(path, &identity, Some(key), &state).map_err(JobError::io)?;
            return Ok(Err(JobRun::Interrupted));
        }
        let step = state.advance()?;
        let (done, total) = state.progress();
        ctx.events.progress(ctx.slot, done, total, &state.describe());
        match step {
            Advance::Done(out) => return Ok(Ok(out)),
            Advance::Continue => {
                if last_save.elapsed() >= ctx.checkpoint_interval {
                    checkpoint::save_for_job(path, &identity, Some(key), &state).map_err(JobError::io)?;
                    last_save = Instant::now();
                }
            }
        }
    }
}

/// The provenance attributes of the file a job attempt writes (io::results::Provenance).
fn job_provenance(ctx: &JobContext) -> Provenance {
    let j = ctx.job;
    let mut p = Provenance::for_job(&j.key, &ctx.campaigns, &j.parameters, j.seed, &hostname(), j.attempts, &ctx.clock);
    p.campaign_revision = ctx.campaign_revision;
    p
}

/// The result file of one attempt at a job (relative to the data directory): named by the
/// job's key and the lease epoch of the claim (`ab/abcd….e3.h5`), so each attempt writes its
/// own file and `complete` records which one. A fenced-out holder (its lease expired and the
/// job claimed again) can only ever rename its own attempt's file into place, never touch
/// the bytes another attempt recorded.
pub fn result_file(key: &str, epoch: i64) -> String {
    format!("{}/{key}.e{epoch}.h5", &key[..2])
}

/// Whether `rel` is the name [`result_file`] gives an attempt at job `key` (any epoch), or the
/// name of the files of earlier versions (`ab/abcd….h5`, one per job).
pub fn is_result_file_of(key: &str, rel: &str) -> bool {
    if key.len() < 2 || !key.bytes().all(|b| b.is_ascii_alphanumeric()) {
        return false;
    }
    let Some(name) = rel.strip_prefix(&key[..2]).and_then(|r| r.strip_prefix('/')) else { return false };
    let Some(rest) = name.strip_prefix(key) else { return false };
    match rest.strip_prefix(".e").and_then(|r| r.strip_suffix(".h5")) {
        Some(epoch) => !epoch.is_empty() && epoch.bytes().all(|b| b.is_ascii_digit()) && !epoch.starts_with('0'),
        None => rest == ".h5",
    }
}

/// The checkpoint of a job (relative to the data directory).
pub fn checkpoint_file(key: &str) -> String {
    format!("{}/{key}.checkpoint.h5", &key[..2])
}

/// Removes what a succeeded job left beside its recorded result in `data_dir`: its
/// checkpoint, the temporaries of checkpoint or result writes (a worker killed between
/// recording a result and cleaning up, or while writing), and the result files of its other
/// attempts (a fenced-out holder's). `recorded` gives a succeeded job's recorded result path
/// (relative), `None` for any other job, whose files are never touched (a live writer may own
/// them). Returns the count.
pub fn remove_leftovers_of_succeeded(data_dir: &Path, recorded: impl Fn(&str) -> Option<String>) -> usize {
    let mut removed = 0;
    let Ok(shards) = std::fs::read_dir(data_dir) else { return 0 };
    for shard in shards.flatten().filter(|e| e.file_type().is_ok_and(|t| t.is_dir())) {
        let Ok(files) = std::fs::read_dir(shard.path()) else { continue };
        let prefix = shard.file_name().to_string_lossy().into_owned();
        for file in files.flatten() {
            let name = file.file_name().to_string_lossy().into_owned();
            let key = name.trim_start_matches('.').split('.').next().unwrap_or_default();
            let Some(kept) = recorded(key) else { continue };
            let rel = format!("{prefix}/{name}");
            let leftover = name.ends_with(".checkpoint.h5")
                || name.contains(".tmp-")
                || (is_result_file_of(key, &rel) && rel != kept);
            if leftover && std::fs::remove_file(file.path()).is_ok() {
                removed += 1;
            }
        }
    }
    removed
}

/// Whether worker `w` is provably dead to an observer on `host`, `boot` and PID namespace
/// `namespace`: only on the same host, boot and namespace, where no process has its pid and
/// start time. A worker in another container or PID namespace, on a host of the same name, or
/// registered without its identity is never judged from here: its leases expire instead.
pub fn provably_dead(w: &WorkerInfo, host: &str, boot: &str, namespace: &str) -> bool {
    let same = w.host == host
        && !boot.is_empty()
        && w.boot_id == boot
        && !namespace.is_empty()
        && w.pid_namespace == namespace;
    same && !process_alive(w.pid, w.process_start)
}

/// Summary of a worker run.
#[derive(Clone, Debug, Default)]
pub struct WorkSummary {
    pub succeeded: u64,
    pub failed: u64,
    pub interrupted: u64,
    pub lost: u64,
}

/// Why a worker stopped before its work was done.
#[derive(Debug, Error)]
pub enum WorkerError {
    /// The store failed before any job was claimed.
    #[error(transparent)]
    Store(#[from] StoreError),
    /// A kernel thread could not go on (a store call failed for good): the worker stopped
    /// claiming, checkpointed and released what it ran, and exits. One line naming the job
    /// and the cause.
    #[error("{0}")]
    Stopped(String),
    /// The data directory takes no writes (full, read-only, over quota, no permission): the
    /// worker paused — no new claims, jobs released with their failures uncharged.
    #[error("{0}")]
    Paused(String),
}

static WORKER_COUNTER: AtomicU64 = AtomicU64::new(0);

/// Set by a second SIGINT/SIGTERM: release the running jobs' leases and exit at once.
static FORCE_QUIT: AtomicBool = AtomicBool::new(false);

/// Exit status after a second signal (128 + SIGINT).
pub const FORCED_EXIT_CODE: i32 = 130;

/// The signal that stopped the worker (0: none yet).
static STOP_SIGNAL: AtomicI32 = AtomicI32::new(0);

/// The signal (SIGINT, SIGTERM or SIGUSR1) that asked this process's worker to stop, if any.
pub fn stop_signal() -> Option<i32> {
    Some(STOP_SIGNAL.load(Ordering::SeqCst)).filter(|s| *s != 0)
}

/// Requeues the jobs of provably dead workers (charged) and expired leases (by the store's
/// clock; charged only when the holder is known dead); returns how many.
pub async fn reclaim<S: JobStore + ?Sized>(
    store: &S,
    host: &str,
    max_crashes: i64,
    me: Option<&str>,
) -> Result<usize, StoreError> {
    // the provably dead first: their jobs are charged; an expired lease of a holder not known
    // dead (frozen, suspended, cut off) is requeued uncharged
    let (boot, namespace) = (boot_id(), pid_namespace());
    let dead: Vec<String> = store
        .local_workers(host)
        .await?
        .into_iter()
        .filter(|w| Some(w.id.as_str()) != me && provably_dead(w, host, &boot, &namespace))
        .map(|w| w.id)
        .collect();
    let mut n = store.reclaim_workers(&dead, max_crashes).await?;
    n += store.expire_leases(max_crashes).await?;
    Ok(n)
}

fn provenance(job: &ClaimedJob, worker: &str, host: &str, wall: f64, cpu: f64) -> String {
    let params: serde_json::Value = serde_json::from_str(&job.parameters).unwrap_or(serde_json::Value::Null);
    serde_json::json!({
        "crate_version": env!("CARGO_PKG_VERSION"),
        "git_commit": crate::io::results::build_git_commit(),
        "kernel_version": crate::KERNEL_VERSION,
        "kind": job.kind.as_str(),
        "key": job.key,
        "seed": job.seed,
        "dphi": job.dphi,
        "gamma": job.gamma,
        "omega": job.omega,
        "parameters": params,
        "inputs": job.inputs.iter().map(|i| i.key.clone()).collect::<Vec<_>>(),
        "host": host,
        "worker": worker,
        "pid": std::process::id(),
        "wall_seconds": wall,
        "cpu_seconds": cpu,
        "attempts": job.attempts,
        "finished_at_ms": super::store::now_ms(),
    })
    .to_string()
}

/// Runs one job: its protocol under `catch_unwind`. A job claimed after a stop or an abort
/// is not started (every protocol obeys both before its first unit of work).
pub fn run_one(job: &ClaimedJob, ctx: &JobContext) -> Result<JobRun, JobError> {
    if ctx.abort.load(Ordering::SeqCst) {
        return Ok(JobRun::Lost);
    }
    if ctx.stop.load(Ordering::SeqCst) {
        return Ok(JobRun::Interrupted);
    }
    let Some(protocol) = protocol_for(job.kind) else {
        return Err(JobError::fatal(ErrorKind::Unsupported, format!("this build cannot run {} jobs", job.kind)));
    };
    if let Some(dir) = ctx.result_path.parent() {
        std::fs::create_dir_all(dir).map_err(|e| JobError::io(format!("creating {}: {e}", dir.display())))?;
    }
    match std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| protocol.run(ctx))) {
        Ok(r) => r,
        Err(p) => {
            let msg = p
                .downcast_ref::<&str>()
                .map(|s| s.to_string())
                .or_else(|| p.downcast_ref::<String>().cloned())
                .unwrap_or_else(|| "panic".into());
            Err(JobError::fatal(ErrorKind::Panic, msg))
        }
    }
}

/// A job a live kernel thread runs: what the heartbeat renews.
struct Running {
    lease: Lease,
    abort: Arc<AtomicBool>,
    /// Set once the job's run has ended and its thread acknowledges it: a lease the store no
    /// longer holds is then the acknowledgement's own doing (or its own report), not a loss
    /// for the heartbeat to announce.
    settling: Arc<AtomicBool>,
}

/// What the kernel threads and the heartbeat of one worker share.
#[derive(Default)]
struct Shared {
    /// Jobs of live threads, by id.
    held: Mutex<HashMap<i64, Running>>,
    /// One claim at a time, so "nothing else runs" is true when a job that must run alone is claimed.
    claiming: Mutex<()>,
    /// A job that must run alone runs: claim nothing beside it.
    exclusive: AtomicBool,
    /// Why the worker stops early (the first reason).
    halt: Mutex<Option<WorkerError>>,
    /// A store call is being waited out (said once, until the store answers again).
    waiting: AtomicBool,
}

impl Shared {
    fn halt(&self, stop: &AtomicBool, e: WorkerError) {
        self.halt.lock().expect("halt").get_or_insert(e);
        stop.store(true, Ordering::SeqCst);
    }
}

/// Removes a thread's job from the held set however the thread leaves it (a panic included),
/// so the heartbeat never renews a lease no thread runs.
struct HeldGuard<'a> {
    shared: &'a Shared,
    job: i64,
    isolate: bool,
}

impl Drop for HeldGuard<'_> {
    fn drop(&mut self) {
        if let Ok(mut h) = self.shared.held.lock() {
            h.remove(&self.job);
        }
        if self.isolate {
            self.shared.exclusive.store(false, Ordering::SeqCst);
        }
    }
}

/// Releases the running jobs' leases (best effort, ~2 s) and exits with
/// [`FORCED_EXIT_CODE`] without running exit handlers (kernel threads may be inside HDF5).
async fn force_quit<S: JobStore + ?Sized>(store: &S, worker: &str, shared: &Shared, events: &dyn WorkerEvents) {
    let leases: Vec<Lease> = shared.held.lock().map(|h| h.values().map(|r| r.lease).collect()).unwrap_or_default();
    let policy = RetryPolicy::within(Duration::from_secs(1));
    let mut released = 0;
    let _ = tokio::time::timeout(Duration::from_secs(2), async {
        for l in &leases {
            if let Ok(Ack::Applied) = retry(&policy, || store.release(worker, *l, 0.0)).await {
                released += 1;
            }
        }
        let _ = store.unregister_worker(worker).await;
    })
    .await;
    events.log(&format!(
        "second signal: exiting now; {released} of {} running jobs released (they resume from their last checkpoint)",
        leases.len()
    ));
    // SAFETY: _exit ends the process at once; nothing after it runs.
    unsafe { libc::_exit(FORCED_EXIT_CODE) };
}

/// The heartbeat of one worker, a task on the tokio runtime: every TTL/3 it renews the leases
/// of the jobs its live threads run (a lease the store no longer grants is abandoned), reclaims
/// the jobs of dead or expired workers, and every tenth beat checkpoints SQLite's WAL; after a
/// second signal it releases the leases and quits the process ([`force_quit`]).
struct Heartbeat<S: ?Sized> {
    store: Arc<S>,
    shared: Arc<Shared>,
    done: Arc<AtomicBool>,
    /// The worker's stop flag (set when the database's files vanish under it).
    stop: Arc<AtomicBool>,
    id: String,
    host: String,
    events: Arc<dyn WorkerEvents>,
    ttl: Duration,
    max_crashes: i64,
}

impl<S: JobStore + ?Sized> Heartbeat<S> {
    async fn run(self) {
        let period = self.ttl / 3;
        let policy = RetryPolicy::within(period);
        let mut beats = 0u64;
        let mut next = tokio::time::Instant::now() + period;
        while !self.done.load(Ordering::SeqCst) {
            tokio::time::sleep(Duration::from_millis(100)).await;
            if FORCE_QUIT.load(Ordering::SeqCst) {
                force_quit(&*self.store, &self.id, &self.shared, &*self.events).await;
            }
            if tokio::time::Instant::now() < next {
                continue;
            }
            next = tokio::time::Instant::now() + period;
            self.renew(&policy).await;
            let (store, host, id) = (&*self.store, &self.host, &self.id);
            match retry(&policy, || reclaim(store, host, self.max_crashes, Some(id))).await {
                Err(e) if !(transient(&e) && self.shared.waiting.load(Ordering::SeqCst)) => {
                    self.events.log(&format!("warning: reclaim failed: {e}"))
                }
                _ => {}
            }
            beats += 1;
            if beats.is_multiple_of(10) {
                let _ = self.store.checkpoint_wal().await;
            }
        }
    }

    /// Renews the leases of the held jobs; one the store no longer grants, and that its thread
    /// is not already settling, is abandoned (its thread's abort flag is set).
    async fn renew(&self, policy: &RetryPolicy) {
        let leases: Vec<Lease> = self.shared.held.lock().expect("held").values().map(|r| r.lease).collect();
        match retry(policy, || self.store.heartbeat(&self.id, &leases, self.ttl)).await {
            Ok(lost) => {
                if self.shared.waiting.swap(false, Ordering::SeqCst) {
                    self.events.log("the store answers again: going on");
                }
                let held = self.shared.held.lock().expect("held");
                for l in lost {
                    if let Some(r) = held.get(&l).filter(|r| !r.settling.load(Ordering::SeqCst)) {
                        self.events
                            .log(&format!("lease of job {l} lost (expired, reclaimed or cancelled): abandoning it"));
                        r.abort.store(true, Ordering::SeqCst);
                    }
                }
            }
            Err(e @ StoreError::Vanished { .. }) => {
                let line = format!("{e}; this worker stops (no new claims; running jobs checkpoint)");
                self.shared.halt(&self.stop, WorkerError::Stopped(line));
            }
            Err(e) if transient(&e) => {
                if !self.shared.waiting.swap(true, Ordering::SeqCst) {
                    self.events.log(&format!(
                        "waiting for the store to renew the leases ({e}); finished results are kept and recorded \
                         when it answers"
                    ));
                }
            }
            Err(e) => self.events.log(&format!("warning: heartbeat failed: {e}")),
        }
    }
}

/// What claiming a job gave.
enum Claim {
    /// A job, with its abort and settling flags (also held in [`Shared::held`]).
    Job(ClaimedJob, Arc<AtomicBool>, Arc<AtomicBool>),
    /// Nothing to claim now.
    Empty,
    /// Another thread's job must run alone, or a stop came while waiting for the turn: look again.
    Again,
    /// The claim failed for good: the worker stops.
    Halted,
}

/// The thread has to end: the worker stops or pauses ([`Shared::halt`] holds why).
struct Halted;

/// One kernel thread's view of its worker: it claims a job, runs it ([`run_one`]) and settles
/// the outcome with the store, one job at a time.
struct KernelThread<'a, S: ?Sized> {
    store: &'a S,
    shared: &'a Shared,
    options: &'a WorkerOptions,
    stop: &'a AtomicBool,
    events: &'a dyn WorkerEvents,
    summary: &'a Mutex<WorkSummary>,
    id: &'a str,
    host: &'a str,
    kinds: &'a [JobKind],
    campaigns: &'a Scope,
    handle: tokio::runtime::Handle,
    policy: RetryPolicy,
    ttl: Duration,
}

impl<S: JobStore + ?Sized> KernelThread<'_, S> {
    /// A store call of this thread, waited out: a transient failure is retried for up to
    /// [`WorkerOptions::store_wait`], and the first one says — once for the whole worker,
    /// until the store answers again — what the worker waits for. With `interruptible`, a
    /// stop ends the wait (nothing is lost: a claim or a count).
    fn wait_for<T, F, Fut>(&self, what: &str, interruptible: bool, mut op: F) -> Result<T, StoreError>
    where
        F: FnMut() -> Fut,
        Fut: std::future::Future<Output = Result<T, StoreError>>,
    {
        let policy = RetryPolicy::within(self.options.store_wait.max(self.ttl));
        let (shared, events, stop) = (self.shared, self.events, self.stop);
        let note = |e: &StoreError| {
            if !shared.waiting.swap(true, Ordering::SeqCst) {
                events.log(&format!(
                    "waiting for the store to {what} ({e}); finished results are kept and recorded when it \
                     answers (this worker waits up to {} s)",
                    policy.budget.as_secs()
                ));
            }
        };
        let attempt = || {
            let stopped = interruptible && stop.load(Ordering::SeqCst);
            let call = (!stopped).then(&mut op);
            async move {
                match call {
                    Some(c) => c.await,
                    None => Err(StoreError::Invalid("stopped while waiting for the store".into())),
                }
            }
        };
        let r = self.handle.block_on(retry_noting(&policy, Duration::from_secs(1), note, attempt));
        if r.is_ok() && shared.waiting.swap(false, Ordering::SeqCst) {
            events.log("the store answers again: going on");
        }
        r
    }

    /// Runs jobs until none remain, a stop, the claim deadline, or a store failure.
    fn run(&self, slot: usize) {
        loop {
            if self.stop.load(Ordering::SeqCst) || self.options.claim_deadline.is_some_and(|d| Instant::now() >= d) {
                return;
            }
            if self.shared.exclusive.load(Ordering::SeqCst) {
                std::thread::sleep(self.options.poll);
                continue;
            }
            let (job, abort, settling) = match self.claim() {
                Claim::Job(job, abort, settling) => (job, abort, settling),
                Claim::Again => continue,
                Claim::Halted => return,
                Claim::Empty => {
                    match self
                        .wait_for("count the remaining jobs", true, || self.store.remaining(self.kinds, self.campaigns))
                    {
                        Ok(0) => return,
                        Ok(_) => {
                            std::thread::sleep(self.options.poll);
                            continue;
                        }
                        Err(_) if self.stop.load(Ordering::SeqCst) => return,
                        Err(e) => {
                            self.stop_worker(&format!("counting the remaining jobs failed: {e}"));
                            return;
                        }
                    }
                }
            };
            let _held = HeldGuard { shared: self.shared, job: job.id, isolate: job.isolate };
            self.events.started(slot, &job);
            let listing = self.handle.block_on(self.store.job_campaigns(&job.key)).unwrap_or_default();
            let ctx = JobContext {
                job: &job,
                data_dir: &self.options.data_dir,
                result_path: self.options.data_dir.join(result_file(&job.key, job.epoch)),
                checkpoint_path: self.options.data_dir.join(checkpoint_file(&job.key)),
                checkpoint_interval: self.options.checkpoint_interval,
                stop: self.stop,
                abort: &abort,
                events: self.events,
                slot,
                clock: AttemptClock::start(),
                campaign_revision: listing.first().map(|c| c.revision).unwrap_or(1),
                campaigns: listing.into_iter().map(|c| c.name).collect::<Vec<_>>().join(","),
            };
            let t0 = Instant::now();
            let outcome = run_one(&job, &ctx);
            settling.store(true, Ordering::SeqCst);
            if self.settle(&ctx, outcome, t0.elapsed().as_secs_f64()).is_err() {
                return;
            }
        }
    }

    /// Claims one job (one thread at a time, so "nothing else runs" holds for a job that must
    /// run alone) and records it as held.
    fn claim(&self) -> Claim {
        let _turn = self.shared.claiming.lock().expect("claim turn");
        if self.shared.exclusive.load(Ordering::SeqCst) || self.stop.load(Ordering::SeqCst) {
            return Claim::Again;
        }
        let alone = self.shared.held.lock().expect("held").is_empty();
        let claimed = self.wait_for("claim a job", true, || {
            self.store.claim_jobs(self.id, self.kinds, self.campaigns, 1, self.ttl, alone)
        });
        match claimed {
            Ok(v) => match v.into_iter().next() {
                Some(job) => {
                    let (abort, settling) = (Arc::new(AtomicBool::new(false)), Arc::new(AtomicBool::new(false)));
                    if job.isolate {
                        self.shared.exclusive.store(true, Ordering::SeqCst);
                    }
                    let running = Running { lease: job.lease(), abort: abort.clone(), settling: settling.clone() };
                    self.shared.held.lock().expect("held").insert(job.id, running);
                    Claim::Job(job, abort, settling)
                }
                None => Claim::Empty,
            },
            Err(_) if self.stop.load(Ordering::SeqCst) => Claim::Again,
            Err(e) => {
                self.stop_worker(&format!("claiming a job failed: {e}"));
                Claim::Halted
            }
        }
    }

    /// Acknowledges how the job's run ended — its result, its release, or its failure — and
    /// counts it. An acknowledgement that cannot be written stops the worker, with the job
    /// released if the store lets us, else left to its lease: never orphaned.
    fn settle(&self, ctx: &JobContext, outcome: Result<JobRun, JobError>, wall: f64) -> Result<(), Halted> {
        let (job, slot) = (ctx.job, ctx.slot);
        let name = format!("{} {}", job.kind, &job.key[..12]);
        let count = |f: fn(&mut WorkSummary)| f(&mut self.summary.lock().expect("summary"));
        match outcome {
            Ok(JobRun::Done(scalars)) => {
                let c = Completion {
                    scalars,
                    result_path: result_file(&job.key, job.epoch),
                    provenance: provenance(job, self.id, self.host, wall, ctx.clock.cpu_seconds()),
                    wall_seconds: wall,
                };
                let what = format!("record the result of {name}");
                match self.wait_for(&what, false, || self.store.complete(self.id, job.lease(), &c)) {
                    Ok(Ack::Applied) => {
                        // the checkpoint and what killed writers left of it or of the result
                        let _ = checkpoint::remove(&ctx.checkpoint_path);
                        let _ = crate::io::atomic::remove_temporaries(&ctx.result_path);
                        count(|s| s.succeeded += 1);
                        self.events.finished(slot, job, JobEnd::Succeeded);
                    }
                    Ok(Ack::LeaseLost) => {
                        count(|s| s.lost += 1);
                        self.events.log(&format!("lease of {name} lost before its result was recorded: abandoned"));
                        self.events.finished(slot, job, JobEnd::Lost);
                    }
                    Err(e) => {
                        return Err(self.give_up(job, &format!("job {name}: recording its result failed: {e}"), wall))
                    }
                }
            }
            Ok(JobRun::Interrupted) => {
                count(|s| s.interrupted += 1);
                self.events.log(&format!("interrupted {name} (checkpointed)"));
                self.events.finished(slot, job, JobEnd::Interrupted);
                match self.handle.block_on(retry(&self.policy, || self.store.release(self.id, job.lease(), wall))) {
                    Ok(Ack::Applied) => {}
                    Ok(Ack::LeaseLost) => count(|s| s.lost += 1),
                    Err(e) => {
                        self.stop_worker(&format!(
                            "job {name}: releasing its lease failed: {e}; its lease is left to expire"
                        ));
                        return Err(Halted);
                    }
                }
            }
            Ok(JobRun::Lost) => {
                count(|s| s.lost += 1);
                self.events.finished(slot, job, JobEnd::Lost);
            }
            Err(e) => {
                let message = crate::io::one_line(&e.message);
                let environmental =
                    matches!(e.kind, ErrorKind::Io | ErrorKind::Input).then(|| environmental_fault(&message)).flatten();
                if let Some(cause) = environmental {
                    // the file system, not the job: released uncharged, and so are the jobs of
                    // the other threads (they stop at their next unit of work)
                    let released = self.release_briefly(job, wall);
                    self.events.finished(slot, job, JobEnd::Interrupted);
                    let pause = format!(
                        "{cause}: job {name}: {message}: worker paused — no new claims, the running jobs {} with \
                         their failures uncharged; free space or fix the file system under {}, then run `jamrheo work` \
                         again",
                        if released { "released" } else { "left to their leases" },
                        self.options.data_dir.display(),
                    );
                    self.shared.halt(self.stop, WorkerError::Paused(pause));
                    return Err(Halted);
                }
                let f = Failure {
                    kind: e.kind.to_string(),
                    message: message.clone(),
                    retryable: e.retryable,
                    wall_seconds: wall,
                };
                let what = format!("record the failure of {name}");
                match self
                    .wait_for(&what, false, || self.store.fail(self.id, job.lease(), &f, self.options.max_failures))
                {
                    // counted as failed only once the store has it: a fenced-out worker's job
                    // may have succeeded elsewhere
                    Ok(Ack::Applied) => {
                        count(|s| s.failed += 1);
                        self.events.log(&format!("{name} failed ({}): {message}", e.kind));
                        self.events.finished(slot, job, JobEnd::Failed);
                    }
                    Ok(Ack::LeaseLost) => {
                        count(|s| s.lost += 1);
                        self.events.log(&format!("{name} failed ({}) after its lease was lost: not recorded", e.kind));
                        self.events.finished(slot, job, JobEnd::Lost);
                    }
                    Err(e) => {
                        return Err(self.give_up(job, &format!("job {name}: recording its failure failed: {e}"), wall))
                    }
                }
            }
        }
        Ok(())
    }

    /// Releases the job's lease within a third of the TTL; whether the store took it.
    fn release_briefly(&self, job: &ClaimedJob, wall: f64) -> bool {
        let short = RetryPolicy::within(self.ttl / 3);
        matches!(
            self.handle.block_on(retry(&short, || self.store.release(self.id, job.lease(), wall))),
            Ok(Ack::Applied)
        )
    }

    /// An acknowledgement that cannot be written: the job is released if the store lets us,
    /// else left to its lease, and the worker stops with one line naming the job and the cause.
    fn give_up(&self, job: &ClaimedJob, what: &str, wall: f64) -> Halted {
        let lease =
            if self.release_briefly(job, wall) { "its lease was released" } else { "its lease is left to expire" };
        self.stop_worker(&format!("{what}; {lease}"))
    }

    /// Stops the worker for `what`: no new claims; the running jobs checkpoint and release.
    fn stop_worker(&self, what: &str) -> Halted {
        let line = format!("{what}; this worker stops (no new claims; running jobs checkpoint and release)");
        self.shared.halt(self.stop, WorkerError::Stopped(line));
        Halted
    }
}

/// Runs jobs until none of the supported kinds remain pending or running (or `stop` is set):
/// K kernel threads, one heartbeat task on `rt`. Every store call goes through the one
/// [`RetryPolicy`] (budget: the lease TTL). A thread whose store call fails for good stops
/// the worker: no new claims, the running jobs checkpoint and release at their next unit of
/// work, the job whose acknowledgement failed is released (or left to its lease), and the
/// worker returns [`WorkerError::Stopped`] naming the job. An environmental I/O error of
/// the data directory pauses the worker ([`WorkerError::Paused`]) instead of failing jobs.
pub fn run_worker<S: JobStore + ?Sized>(
    store: Arc<S>,
    rt: &tokio::runtime::Runtime,
    options: &WorkerOptions,
    stop: Arc<AtomicBool>,
    events: Arc<dyn WorkerEvents>,
) -> Result<WorkSummary, WorkerError> {
    let host = hostname();
    let pid = std::process::id() as i64;
    let start = process_start(pid).unwrap_or(0);
    let namespace = pid_namespace();
    let ns_inode: String = namespace.chars().filter(|c| c.is_ascii_digit()).collect();
    let id = format!(
        "{host}-{ns_inode}-{pid}-{start}-{}-{}",
        WORKER_COUNTER.fetch_add(1, Ordering::Relaxed),
        super::store::host_clock_ms() % 1_000_000
    );
    let kinds = supported_kinds();
    let ttl = options.lease_ttl;
    let policy = RetryPolicy::within(ttl);
    let info = WorkerInfo {
        id: id.clone(),
        host: host.clone(),
        pid,
        process_start: start,
        threads: options.threads as i64,
        boot_id: boot_id(),
        pid_namespace: namespace,
    };
    let campaigns = rt.block_on(retry(&policy, || store.scope(&options.campaigns)))?;
    rt.block_on(async {
        retry(&policy, || store.register_worker(&info)).await?;
        let n = retry(&policy, || reclaim(&*store, &host, options.max_crashes, Some(&id))).await?;
        if n > 0 {
            events.log(&format!("requeued {n} jobs of dead or expired workers"));
        }
        Ok::<_, StoreError>(())
    })?;
    let shared = Arc::new(Shared::default());
    let done = Arc::new(AtomicBool::new(false));
    let heartbeat = rt.spawn(
        Heartbeat {
            store: store.clone(),
            shared: shared.clone(),
            done: done.clone(),
            stop: stop.clone(),
            id: id.clone(),
            host: host.clone(),
            events: events.clone(),
            ttl,
            max_crashes: options.max_crashes,
        }
        .run(),
    );
    let summary = Mutex::new(WorkSummary::default());
    let thread = KernelThread {
        store: &*store,
        shared: &shared,
        options,
        stop: &stop,
        events: &*events,
        summary: &summary,
        id: &id,
        host: &host,
        kinds: &kinds,
        campaigns: &campaigns,
        handle: rt.handle().clone(),
        policy,
        ttl,
    };
    std::thread::scope(|scope| {
        let thread = &thread;
        let handles: Vec<_> = (0..options.threads.max(1)).map(|slot| scope.spawn(move || thread.run(slot))).collect();
        for h in handles {
            if h.join().is_err() {
                thread.stop_worker("a kernel thread panicked outside a job");
            }
        }
    });
    done.store(true, Ordering::SeqCst);
    let _ = rt.block_on(heartbeat);
    rt.block_on(async {
        let short = RetryPolicy::within(ttl / 3);
        let _ = retry(&short, || store.unregister_worker(&id)).await;
        let _ = store.checkpoint_wal().await;
    });
    if let Some(e) = shared.halt.lock().expect("halt").take() {
        return Err(e);
    }
    let s = summary.lock().expect("summary").clone();
    Ok(s)
}

/// Sets `stop` on SIGINT, SIGTERM or SIGUSR1 (the running jobs then checkpoint and release;
/// [`stop_signal`] tells which came); a second signal quits at once: the running jobs' leases
/// are released (they resume from their last checkpoint) and the process exits with
/// [`FORCED_EXIT_CODE`].
pub fn install_signal_handlers(rt: &tokio::runtime::Runtime, stop: Arc<AtomicBool>, events: Arc<dyn WorkerEvents>) {
    rt.spawn(async move {
        #[cfg(unix)]
        {
            use tokio::signal::unix::{signal, SignalKind};
            let (Ok(mut term), Ok(mut int), Ok(mut usr1)) =
                (signal(SignalKind::terminate()), signal(SignalKind::interrupt()), signal(SignalKind::user_defined1()))
            else {
                return;
            };
            let first = tokio::select! {
                _ = term.recv() => libc::SIGTERM,
                _ = int.recv() => libc::SIGINT,
                _ = usr1.recv() => libc::SIGUSR1,
            };
            // the flags first: logging may fail or block (a terminal or pipe that went away)
            STOP_SIGNAL.store(first, Ordering::SeqCst);
            stop.store(true, Ordering::SeqCst);
            events.log("signal received: checkpointing running jobs and releasing their leases (a second signal quits at once)");
            tokio::select! {
                _ = term.recv() => {},
                _ = int.recv() => {},
                _ = usr1.recv() => {},
            }
            FORCE_QUIT.store(true, Ordering::SeqCst);
            // the heartbeat releases the leases and exits; without a running worker, exit here
            tokio::time::sleep(Duration::from_secs(3)).await;
            events.log("second signal: exiting now");
            // SAFETY: _exit ends the process at once; nothing after it runs.
            unsafe { libc::_exit(FORCED_EXIT_CODE) };
        }
        #[cfg(not(unix))]
        {
            let _ = tokio::signal::ctrl_c().await;
            STOP_SIGNAL.store(2, Ordering::SeqCst);
            stop.store(true, Ordering::SeqCst);
            events.log("signal received: checkpointing running jobs and releasing their leases");
        }
    });
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::protocol::prepare::PrepareState;

    fn job(kind: JobKind) -> ClaimedJob {
        ClaimedJob {
            id: 1,
            key: "0123456789abcdef0123456789abcdef".into(),
            kind,
            seed: 1,
            dphi: None,
            gamma: None,
            omega: None,
            parameters: "{}".into(),
            attempts: 1,
            epoch: 1,
            isolate: false,
            inputs: Vec::new(),
        }
    }

    fn context<'a>(job: &'a ClaimedJob, dir: &'a Path, stop: &'a AtomicBool, abort: &'a AtomicBool) -> JobContext<'a> {
        JobContext {
            job,
            data_dir: dir,
            result_path: dir.join(result_file(&job.key, job.epoch)),
            checkpoint_path: dir.join(checkpoint_file(&job.key)),
            checkpoint_interval: Duration::ZERO,
            stop,
            abort,
            events: &StderrEvents,
            slot: 0,
            clock: AttemptClock::start(),
            campaigns: String::new(),
            campaign_revision: 1,
        }
    }

    #[test]
    fn every_job_kind_obeys_stop_and_abort_before_it_starts() {
        let dir = tempfile::tempdir().unwrap();
        for kind in JobKind::ALL {
            let j = job(kind);
            let (yes, no) = (AtomicBool::new(true), AtomicBool::new(false));
            assert!(matches!(run_one(&j, &context(&j, dir.path(), &yes, &no)), Ok(JobRun::Interrupted)), "{kind} stop");
            assert!(matches!(run_one(&j, &context(&j, dir.path(), &no, &yes)), Ok(JobRun::Lost)), "{kind} abort");
        }
        assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 0, "nothing written");
    }

    #[test]
    fn leftovers_of_succeeded_jobs_are_removed_and_nothing_else() {
        let dir = tempfile::tempdir().unwrap();
        let (done, running) = ("ab".repeat(32), "ac".repeat(32));
        let shard = dir.path().join("ab");
        std::fs::create_dir_all(&shard).unwrap();
        let files = [
            format!("{done}.checkpoint.h5"),
            format!(".{done}.checkpoint.h5.tmp-4242-15"),
            format!(".{done}.e2.h5.tmp-4242-16"),
            format!("{done}.e3.h5"),
            format!("{running}.checkpoint.h5"),
            format!(".{running}.checkpoint.h5.tmp-4242-17"),
            format!("{done}.e2.h5"),
            format!("{running}.e1.h5"),
        ];
        for f in &files {
            std::fs::write(shard.join(f), b"x").unwrap();
        }
        let recorded = result_file(&done, 3);
        assert_eq!(remove_leftovers_of_succeeded(dir.path(), |k| (k == done).then(|| recorded.clone())), 4);
        let mut left: Vec<String> =
            std::fs::read_dir(&shard).unwrap().map(|e| e.unwrap().file_name().to_string_lossy().into_owned()).collect();
        left.sort();
        assert_eq!(left, vec![files[5].clone(), files[3].clone(), files[4].clone(), files[7].clone()]);
    }

    #[test]
    fn result_files_are_named_per_attempt() {
        let key = "ab".repeat(32);
        assert_eq!(result_file(&key, 7), format!("ab/{key}.e7.h5"));
        assert!(is_result_file_of(&key, &result_file(&key, 7)));
        assert!(is_result_file_of(&key, &format!("ab/{key}.h5")), "the one name of earlier versions");
        let other = "ac".repeat(32);
        for bad in [
            result_file(&other, 7),
            format!("ab/{key}.e.h5"),
            format!("ab/{key}.e07.h5"),
            format!("ab/{key}.e7.h5.tmp-1-2"),
            format!("ab/{key}.checkpoint.h5"),
            format!("ac/{key}.e7.h5"),
            format!("ab/x/{key}.e7.h5"),
            format!("ab/{key}.e7.h5/x"),
        ] {
            assert!(!is_result_file_of(&key, &bad), "{bad}");
        }
    }

    #[test]
    fn a_damaged_checkpoint_is_discarded_and_one_the_system_cannot_read_is_kept() {
        let dir = tempfile::tempdir().unwrap();
        let j = job(JobKind::Prepare);
        let (no, no2) = (AtomicBool::new(false), AtomicBool::new(false));
        let ctx = context(&j, dir.path(), &no, &no2);
        std::fs::create_dir_all(ctx.checkpoint_path.parent().unwrap()).unwrap();
        // bytes the system reads but HDF5 cannot: damaged, discarded, the job starts over
        std::fs::write(&ctx.checkpoint_path, b"not an HDF5 file").unwrap();
        let r = drive_job::<PrepareState>(&ctx, || Err(JobError::input("started from the input")));
        assert_eq!(r.err().expect("the initial state is asked for").message, "started from the input");
        assert!(!ctx.checkpoint_path.exists(), "discarded");
        // a path the system cannot read as a file (here a directory: EISDIR): kept
        std::fs::create_dir(&ctx.checkpoint_path).unwrap();
        let r = drive_job::<PrepareState>(&ctx, || Err(JobError::input("the initial state is not reached")));
        let e = r.err().expect("the attempt fails");
        assert_eq!((e.kind, e.retryable), (ErrorKind::Io, true), "{}", e.message);
        assert!(ctx.checkpoint_path.exists(), "kept for the next attempt");
    }

    #[test]
    fn only_a_worker_of_this_host_boot_and_pid_namespace_can_be_judged_dead() {
        let me = WorkerInfo {
            id: "w".into(),
            host: hostname(),
            pid: std::process::id() as i64,
            process_start: process_start(std::process::id() as i64).unwrap(),
            threads: 1,
            boot_id: boot_id(),
            pid_namespace: pid_namespace(),
        };
        let (host, boot, ns) = (me.host.clone(), me.boot_id.clone(), me.pid_namespace.clone());
        assert!(!provably_dead(&me, &host, &boot, &ns), "alive");
        let gone = WorkerInfo { process_start: me.process_start + 1, ..me.clone() };
        assert!(provably_dead(&gone, &host, &boot, &ns), "same pid, another start: gone");
        for other in [
            WorkerInfo { pid_namespace: "pid:[1]".into(), ..gone.clone() },
            WorkerInfo { boot_id: "another boot".into(), ..gone.clone() },
            WorkerInfo { host: "elsewhere".into(), ..gone.clone() },
            WorkerInfo { boot_id: String::new(), pid_namespace: String::new(), ..gone.clone() },
        ] {
            assert!(!provably_dead(&other, &host, &boot, &ns), "{other:?}: left to lease expiry");
        }
    }
}
