//! Workers: claim jobs under leases, run their protocols on K kernel threads, checkpoint,
//! and report back.
//!
//! Threads: K OS threads run kernels (one job each at a time); the tokio runtime only does
//! database calls (blocked on from the kernel threads) and one heartbeat task that renews
//! leases every TTL/3, requeues expired leases, reclaims at once the jobs of dead `work`
//! processes on this host (pid + process start time), and checkpoints the WAL. A job whose
//! lease is lost (reclaimed, or cancelled) is abandoned at its next unit of work.
//!
//! Protocols join through [`protocol_for`], the one match from [`JobKind`] to a
//! [`JobProtocol`]: it builds the initial state machine from the job's parameters and input
//! files, drives it with [`drive_job`] (resume from the job's checkpoint, save every
//! `checkpoint_interval`, stop on SIGINT/SIGTERM with a final checkpoint), writes the result
//! file and returns the scalars stored in the database. A failed job is recorded and the
//! thread moves on; a panic is caught and recorded as a failure.

use super::checkpoint;
use super::graph::{JobKind, JobParameters};
use super::store::{Ack, ClaimedJob, Completion, Failure, JobStore, WorkerInfo};
use crate::io::packing::{read_packing, write_packing, PackingFile, ParameterValue};
use crate::io::results::{read_results, write_results, AttemptClock, Provenance, ResultFile};
use crate::kernel::{Configuration, Interaction};
use crate::protocol::aqs::AqsState;
use crate::protocol::prepare::PrepareState;
use crate::io::records::{aqs_record, modes_record, oscillatory_record, step_record};
use crate::protocol::modes::{ModeParameters, StepData, VibrationalAnalysis};
use crate::protocol::oscillatory::OscillatoryState;
use crate::protocol::step::StepState;
use crate::protocol::{Advance, ProtocolError, StateMachine};
use std::collections::{BTreeMap, HashMap};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::{Arc, Mutex};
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
}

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
        }
    }
}

/// Why a job failed.
#[derive(Clone, Debug)]
pub struct JobError {
    /// kernel | invalid_parameter | io | input | panic | unsupported
    pub kind: &'static str,
    /// One line.
    pub message: String,
    /// Whether a retry may succeed.
    pub retryable: bool,
}

impl JobError {
    fn io(message: impl std::fmt::Display) -> Self {
        Self { kind: "io", message: message.to_string(), retryable: true }
    }
    fn input(message: impl std::fmt::Display) -> Self {
        Self { kind: "input", message: message.to_string(), retryable: false }
    }
}

impl From<ProtocolError> for JobError {
    fn from(e: ProtocolError) -> Self {
        match e {
            ProtocolError::Kernel { .. } => JobError { kind: "kernel", message: e.to_string(), retryable: false },
            ProtocolError::InvalidParameter(m) => JobError { kind: "invalid_parameter", message: m, retryable: false },
            ProtocolError::Checkpoint(c) => JobError::io(c),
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
    /// The job on `slot` ended (`ok` when it succeeded).
    fn finished(&self, _slot: usize, _job: &ClaimedJob, _ok: bool) {}
}

/// Logs to stderr.
pub struct StderrEvents;

impl WorkerEvents for StderrEvents {
    fn log(&self, line: &str) {
        eprintln!("{line}");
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
}

impl JobContext<'_> {
    /// The result file of input `i` (absolute).
    pub fn input_path(&self, i: usize) -> Result<PathBuf, JobError> {
        let input = self.job.inputs.get(i).ok_or_else(|| JobError::input(format!("job {} has no input {i}", self.job.key)))?;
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

/// The one place a protocol joins the engine: the protocol that runs jobs of `kind`, or
/// `None` when this build has none (those jobs stay pending until one that has it runs).
pub fn protocol_for(kind: JobKind) -> Option<&'static dyn JobProtocol> {
    match kind {
        JobKind::Prepare => Some(&PrepareJob),
        JobKind::Packing => Some(&PackingJob),
        JobKind::Aqs => Some(&AqsJob),
        JobKind::Step => Some(&StepJob),
        JobKind::Oscillatory => Some(&OscillatoryJob),
        JobKind::Modes => Some(&ModesJob),
    }
}

/// The kinds this build can run.
pub fn supported_kinds() -> Vec<JobKind> {
    JobKind::ALL.into_iter().filter(|k| protocol_for(*k).is_some()).collect()
}

/// Drives a state machine for a job: resume from its checkpoint (a corrupt or mismatching
/// one is logged, deleted, and the job starts over), save every `checkpoint_interval`, stop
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
        Err(e) => {
            ctx.events.log(&format!(
                "warning: discarding corrupt checkpoint of {} {}: {e}; restarting the job from its start",
                ctx.job.kind,
                &key[..12]
            ));
            checkpoint::remove(path).map_err(JobError::io)?;
            initial()?
        }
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

fn parameters(job: &ClaimedJob) -> Result<JobParameters, JobError> {
    JobParameters::from_json(job.kind, &job.parameters)
        .map_err(|e| JobError { kind: "invalid_parameter", message: format!("stored parameters: {e}"), retryable: false })
}

/// The provenance attributes of the file a job attempt writes (io::results::Provenance).
fn job_provenance(ctx: &JobContext) -> Provenance {
    let j = ctx.job;
    Provenance::for_job(&j.key, &ctx.campaigns, &j.parameters, j.seed, &hostname(), j.attempts, &ctx.clock)
}

fn tag(r: &mut ResultFile, ctx: &JobContext) {
    r.provenance = Some(job_provenance(ctx));
}

fn read_packing_input(ctx: &JobContext) -> Result<Configuration, JobError> {
    let p = ctx.input_path(0)?;
    Ok(read_packing(&p).map_err(JobError::input)?.configuration)
}

/// prepare(seed): training to `φJ`; result `prepare` file with the jamming configuration.
pub struct PrepareJob;

impl JobProtocol for PrepareJob {
    fn run(&self, ctx: &JobContext) -> Result<JobRun, JobError> {
        let JobParameters::Prepare(p) = parameters(ctx.job)? else { unreachable!("kind checked") };
        p.validate()?;
        let sample = match drive_job(ctx, || Ok(PrepareState::new(p)))? {
            Ok(s) => s,
            Err(run) => return Ok(run),
        };
        let mut r = ResultFile::new("prepare");
        tag(&mut r, ctx);
        r.number("phi_j", sample.phi_j).number("n", sample.parameters.n as f64);
        let col = |f: fn(&crate::protocol::prepare::PathPoint) -> f64| sample.path.iter().map(f).collect::<Vec<f64>>();
        r.curve("training_phi", col(|q| q.phi))
            .curve("training_energy_per_particle", col(|q| q.energy_per_particle))
            .curve("training_pressure", col(|q| q.pressure))
            .curve("training_shear_stress", col(|q| q.shear_stress))
            .curve("training_shear_strain", col(|q| q.shear_strain))
            .curve("training_iterations", col(|q| q.iterations as f64));
        r.configuration("jamming", &sample.jamming_configuration);
        write_results(&ctx.result_path, &r).map_err(JobError::io)?;
        Ok(JobRun::Done(vec![
            ("phi_j".into(), sample.phi_j),
            ("minimisations".into(), sample.path.len() as f64),
        ]))
    }
}

/// packing(seed, δφ): the walk from the jamming configuration to `φJ + δφ`; result a packing
/// file (docs/packing-format.md).
pub struct PackingJob;

impl JobProtocol for PackingJob {
    fn run(&self, ctx: &JobContext) -> Result<JobRun, JobError> {
        let JobParameters::Packing(p) = parameters(ctx.job)? else { unreachable!("kind checked") };
        p.validate()?;
        let input = read_results(&ctx.input_path(0)?).map_err(JobError::input)?;
        let phi_j = match input.attributes.get("phi_j") {
            Some(ParameterValue::Number(x)) => *x,
            _ => return Err(JobError::input("prepare result has no phi_j")),
        };
        let jammed = input.configurations.get("jamming").cloned().ok_or_else(|| JobError::input("prepare result has no jamming configuration"))?;
        let potential = p.potential;
        let seed = p.seed;
        let sample = match drive_job(ctx, || Ok(PrepareState::from_jamming_point(p, phi_j, jammed)))? {
            Ok(s) => s,
            Err(run) => return Ok(run),
        };
        let packing = sample.packings.first().ok_or_else(|| JobError::input("offset walk produced no packing"))?;
        let observables = Interaction::new(potential).observables(&packing.configuration);
        let mut parameters = BTreeMap::new();
        parameters.insert("protocol".to_string(), ParameterValue::Text("packing".into()));
        // provenance; the seed is the format's own attribute
        parameters.extend(job_provenance(ctx).attributes().into_iter().filter(|(k, _)| k != "seed"));
        let file = PackingFile {
            configuration: packing.configuration.clone(),
            potential,
            phi_j: Some(phi_j),
            dphi: Some(packing.dphi),
            seed: Some(seed),
            observables: Some(observables),
            parameters,
        };
        write_packing(&ctx.result_path, &file).map_err(JobError::io)?;
        Ok(JobRun::Done(vec![
            ("phi".into(), observables.phi),
            ("pressure".into(), observables.pressure),
            ("energy_per_particle".into(), observables.energy_per_particle),
            ("z".into(), observables.z),
            ("z_iso".into(), crate::kernel::interaction::isostatic_z(observables.n - observables.n_rattlers)),
            ("n_rattlers".into(), observables.n_rattlers as f64),
        ]))
    }
}

/// aqs(seed, δφ): quasi-static shear of the packing.
pub struct AqsJob;

impl JobProtocol for AqsJob {
    fn run(&self, ctx: &JobContext) -> Result<JobRun, JobError> {
        let JobParameters::Aqs(p) = parameters(ctx.job)? else { unreachable!("kind checked") };
        p.validate()?;
        let packing = read_packing_input(ctx)?;
        let res = match drive_job(ctx, || Ok(AqsState::new(p, packing)))? {
            Ok(s) => s,
            Err(run) => return Ok(run),
        };
        let mut r = aqs_record(&res);
        tag(&mut r, ctx);
        write_results(&ctx.result_path, &r).map_err(JobError::io)?;
        let first = res.points.first().map(|q| q.modulus).unwrap_or(f64::NAN);
        Ok(JobRun::Done(vec![
            ("g_qs_first".into(), first),
            ("gamma_first".into(), res.points.first().map(|q| q.strain).unwrap_or(f64::NAN)),
            ("g_qs_last".into(), res.points.last().map(|q| q.modulus).unwrap_or(f64::NAN)),
            ("stress_drops".into(), res.drops.len() as f64),
        ]))
    }
}

/// step(seed, δφ, γ): step-strain relaxation of the packing.
pub struct StepJob;

impl JobProtocol for StepJob {
    fn run(&self, ctx: &JobContext) -> Result<JobRun, JobError> {
        let JobParameters::Step(p) = parameters(ctx.job)? else { unreachable!("kind checked") };
        p.validate()?;
        let packing = read_packing_input(ctx)?;
        let res = match drive_job(ctx, || Ok(StepState::new(p, packing)))? {
            Ok(s) => s,
            Err(run) => return Ok(run),
        };
        let mut r = step_record(&res);
        tag(&mut r, ctx);
        let ex = res.exponents();
        let mut scalars = vec![
            ("g_0".to_string(), res.samples[0].modulus),
            ("g_inf".to_string(), res.terminal().modulus),
            ("converged".to_string(), if res.converged { 1.0 } else { 0.0 }),
            ("steps".to_string(), res.steps as f64),
        ];
        for (name, fit) in [("beta_g", ex.modulus), ("beta_e", ex.energy), ("beta_f", ex.mean_force), ("beta_dr", ex.displacement)] {
            if let Some(f) = fit {
                scalars.push((name.to_string(), if name == "beta_dr" { f.slope } else { -f.slope }));
            }
        }
        write_results(&ctx.result_path, &r).map_err(JobError::io)?;
        Ok(JobRun::Done(scalars))
    }
}

/// oscillatory(seed, δφ, ω, γ): oscillatory shear of the packing to the stationary state.
pub struct OscillatoryJob;

impl JobProtocol for OscillatoryJob {
    fn run(&self, ctx: &JobContext) -> Result<JobRun, JobError> {
        let JobParameters::Oscillatory(p) = parameters(ctx.job)? else { unreachable!("kind checked") };
        p.validate()?;
        let packing = read_packing_input(ctx)?;
        let res = match drive_job(ctx, || Ok(OscillatoryState::new(p, packing)))? {
            Ok(s) => s,
            Err(run) => return Ok(run),
        };
        let mut r = oscillatory_record(&res);
        tag(&mut r, ctx);
        write_results(&ctx.result_path, &r).map_err(JobError::io)?;
        let mut scalars = vec![
            ("storage_modulus".to_string(), res.storage_modulus),
            ("loss_modulus".to_string(), res.loss_modulus),
            ("stationary".to_string(), if res.stationary { 1.0 } else { 0.0 }),
            ("cycles".to_string(), res.cycles as f64),
            ("i3_over_i1".to_string(), res.third_harmonic_ratio),
        ];
        if let Some(d) = res.delta_storage_modulus {
            scalars.push(("delta_storage_modulus".to_string(), d));
        }
        Ok(JobRun::Done(scalars))
    }
}

/// modes(seed, δφ, γ): vibrational analysis of the step job's relaxed configuration, with its
/// mode weights and harmonic predictions (Appendix B). One computation, no checkpoint.
pub struct ModesJob;

impl JobProtocol for ModesJob {
    fn run(&self, ctx: &JobContext) -> Result<JobRun, JobError> {
        let JobParameters::Modes(p) = parameters(ctx.job)? else { unreachable!("kind checked") };
        let step_file = read_results(&ctx.input_path(0)?).map_err(JobError::input)?;
        let step = StepData::from_result_file(&step_file).map_err(JobError::input)?;
        let parameters = ModeParameters { potential: p.potential, ..ModeParameters::default() };
        let analysis = VibrationalAnalysis::new(&step.relaxed, parameters)
            .map_err(|e| JobError { kind: "kernel", message: e.to_string(), retryable: false })?;
        let mut r = modes_record(&analysis, &step.relaxed, Some(&step), &[], false)
            .map_err(|e| JobError { kind: "kernel", message: e.to_string(), retryable: false })?;
        tag(&mut r, ctx);
        write_results(&ctx.result_path, &r).map_err(JobError::io)?;
        Ok(JobRun::Done(vec![
            ("g_aff".to_string(), analysis.affine_modulus()),
            ("g_qs_modes".to_string(), analysis.quasi_static_modulus()),
            ("lowest_nonzero".to_string(), analysis.lowest_nonzero()),
            ("n_zero_modes".to_string(), analysis.n_zero_modes() as f64),
        ]))
    }
}

/// Result and checkpoint file names of a job (relative to the data directory).
pub fn result_file(key: &str) -> String {
    format!("{}/{key}.h5", &key[..2])
}

/// The checkpoint of a job (relative to the data directory).
pub fn checkpoint_file(key: &str) -> String {
    format!("{}/{key}.checkpoint.h5", &key[..2])
}

/// Removes temporary files a killed writer left for job `key` in `dir` (`.{key}….tmp-…`).
pub fn remove_stale_temporaries(dir: &Path, key: &str) {
    let prefix = format!(".{key}.");
    if let Ok(rd) = std::fs::read_dir(dir) {
        for e in rd.flatten() {
            let name = e.file_name().to_string_lossy().into_owned();
            if name.starts_with(&prefix) && name.contains(".tmp-") {
                let _ = std::fs::remove_file(e.path());
            }
        }
    }
}

/// This host's name.
pub fn hostname() -> String {
    let mut buf = [0u8; 256];
    // SAFETY: buf is writable for its length.
    let rc = unsafe { libc::gethostname(buf.as_mut_ptr() as *mut libc::c_char, buf.len()) };
    if rc != 0 {
        return "unknown".into();
    }
    let end = buf.iter().position(|&b| b == 0).unwrap_or(buf.len());
    String::from_utf8_lossy(&buf[..end]).into_owned()
}

/// Start time of process `pid` in clock ticks since boot (`/proc/pid/stat` field 22), or
/// `None` when no such process exists.
pub fn process_start(pid: i64) -> Option<i64> {
    let stat = std::fs::read_to_string(format!("/proc/{pid}/stat")).ok()?;
    // the command name (field 2) is parenthesised and may contain spaces
    let rest = &stat[stat.rfind(')')? + 2..];
    rest.split_whitespace().nth(19)?.parse().ok()
}

/// Whether the worker process (pid, start time) is still alive on this host.
pub fn process_alive(pid: i64, start: i64) -> bool {
    if !Path::new("/proc/self/stat").exists() {
        return true; // cannot tell: rely on lease expiry
    }
    process_start(pid) == Some(start)
}

/// Summary of a worker run.
#[derive(Clone, Debug, Default)]
pub struct WorkSummary {
    pub succeeded: u64,
    pub failed: u64,
    pub interrupted: u64,
    pub lost: u64,
}

static WORKER_COUNTER: AtomicU64 = AtomicU64::new(0);

/// Requeues expired leases and the jobs of dead local workers; returns how many.
pub async fn reclaim<S: JobStore>(store: &S, host: &str, max_crashes: i64, me: Option<&str>) -> Result<usize, super::store::StoreError> {
    let mut n = store.expire_leases(max_crashes).await?;
    let dead: Vec<String> = store
        .local_workers(host)
        .await?
        .into_iter()
        .filter(|(id, pid, start)| Some(id.as_str()) != me && !process_alive(*pid, *start))
        .map(|(id, _, _)| id)
        .collect();
    n += store.reclaim_workers(&dead, max_crashes).await?;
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

fn run_one(job: &ClaimedJob, ctx: &JobContext) -> Result<JobRun, JobError> {
    let Some(protocol) = protocol_for(job.kind) else {
        return Err(JobError { kind: "unsupported", message: format!("this build cannot run {} jobs", job.kind), retryable: false });
    };
    if let Some(dir) = ctx.result_path.parent() {
        std::fs::create_dir_all(dir).map_err(|e| JobError::io(format!("creating {}: {e}", dir.display())))?;
    }
    match std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| protocol.run(ctx))) {
        Ok(r) => r,
        Err(p) => {
            let msg = p.downcast_ref::<&str>().map(|s| s.to_string()).or_else(|| p.downcast_ref::<String>().cloned()).unwrap_or_else(|| "panic".into());
            Err(JobError { kind: "panic", message: msg, retryable: false })
        }
    }
}

/// Runs jobs until none of the supported kinds remain pending or running (or `stop` is set):
/// K kernel threads, one heartbeat task on `rt`.
pub fn run_worker<S: JobStore>(
    store: Arc<S>,
    rt: &tokio::runtime::Runtime,
    options: &WorkerOptions,
    stop: Arc<AtomicBool>,
    events: Arc<dyn WorkerEvents>,
) -> Result<WorkSummary, super::store::StoreError> {
    let host = hostname();
    let pid = std::process::id() as i64;
    let start = process_start(pid).unwrap_or(0);
    let id = format!(
        "{host}-{pid}-{start}-{}-{}",
        WORKER_COUNTER.fetch_add(1, Ordering::Relaxed),
        super::store::now_ms() % 1_000_000
    );
    let kinds = supported_kinds();
    rt.block_on(async {
        store
            .register_worker(&WorkerInfo { id: id.clone(), host: host.clone(), pid, process_start: start, threads: options.threads as i64 })
            .await?;
        let n = reclaim(&*store, &host, options.max_crashes, Some(&id)).await?;
        if n > 0 {
            events.log(&format!("requeued {n} jobs of dead or expired workers"));
        }
        Ok::<_, super::store::StoreError>(())
    })?;
    let held: Arc<Mutex<HashMap<i64, Arc<AtomicBool>>>> = Arc::default();
    let done = Arc::new(AtomicBool::new(false));
    // heartbeat: renew leases, abandon lost ones, reclaim, checkpoint the WAL
    let heartbeat = {
        let (store, held, done, id, host, events) = (store.clone(), held.clone(), done.clone(), id.clone(), host.clone(), events.clone());
        let ttl = options.lease_ttl;
        let max_crashes = options.max_crashes;
        rt.spawn(async move {
            let period = ttl / 3;
            let mut beats = 0u64;
            let mut next = tokio::time::Instant::now() + period;
            while !done.load(Ordering::SeqCst) {
                tokio::time::sleep(Duration::from_millis(100)).await;
                if tokio::time::Instant::now() < next {
                    continue;
                }
                next = tokio::time::Instant::now() + period;
                let ids: Vec<i64> = held.lock().expect("held").keys().copied().collect();
                match store.heartbeat(&id, &ids, ttl).await {
                    Ok(lost) => {
                        for l in lost {
                            if let Some(flag) = held.lock().expect("held").get(&l) {
                                events.log(&format!("lease of job {l} lost (reclaimed or cancelled): abandoning it"));
                                flag.store(true, Ordering::SeqCst);
                            }
                        }
                    }
                    Err(e) => events.log(&format!("warning: heartbeat failed: {e}")),
                }
                if let Err(e) = reclaim(&*store, &host, max_crashes, Some(&id)).await {
                    events.log(&format!("warning: reclaim failed: {e}"));
                }
                beats += 1;
                if beats % 10 == 0 {
                    let _ = store.checkpoint_wal().await;
                }
            }
        })
    };
    let summary = Arc::new(Mutex::new(WorkSummary::default()));
    let mut first_error: Option<super::store::StoreError> = None;
    std::thread::scope(|scope| {
        let mut handles = Vec::new();
        for slot in 0..options.threads.max(1) {
            let (store, held, stop, events, summary, id, host, kinds) =
                (store.clone(), held.clone(), stop.clone(), events.clone(), summary.clone(), id.clone(), host.clone(), kinds.clone());
            let handle = rt.handle().clone();
            handles.push(scope.spawn(move || -> Result<(), super::store::StoreError> {
                loop {
                    if stop.load(Ordering::SeqCst) || options.claim_deadline.is_some_and(|d| Instant::now() >= d) {
                        return Ok(());
                    }
                    let claimed = handle.block_on(store.claim(&id, &kinds, 1, options.lease_ttl))?;
                    let Some(job) = claimed.into_iter().next() else {
                        if handle.block_on(store.remaining(&kinds))? == 0 {
                            return Ok(());
                        }
                        std::thread::sleep(options.poll);
                        continue;
                    };
                    let abort = Arc::new(AtomicBool::new(false));
                    held.lock().expect("held").insert(job.id, abort.clone());
                    events.started(slot, &job);
                    let campaigns = handle.block_on(store.job_campaigns(&job.key)).unwrap_or_default().join(",");
                    let ctx = JobContext {
                        job: &job,
                        data_dir: &options.data_dir,
                        result_path: options.data_dir.join(result_file(&job.key)),
                        checkpoint_path: options.data_dir.join(checkpoint_file(&job.key)),
                        checkpoint_interval: options.checkpoint_interval,
                        stop: &stop,
                        abort: &abort,
                        events: &*events,
                        slot,
                        clock: AttemptClock::start(),
                        campaigns,
                    };
                    let t0 = Instant::now();
                    let outcome = run_one(&job, &ctx);
                    let wall = t0.elapsed().as_secs_f64();
                    let ack = match outcome {
                        Ok(JobRun::Done(scalars)) => {
                            let c = Completion {
                                scalars,
                                result_path: result_file(&job.key),
                                provenance: provenance(&job, &id, &host, wall, ctx.clock.cpu_seconds()),
                                wall_seconds: wall,
                            };
                            let ack = handle.block_on(store.complete(&id, job.id, &c))?;
                            if ack == Ack::Applied {
                                let _ = checkpoint::remove(&ctx.checkpoint_path);
                                if let Some(dir) = ctx.checkpoint_path.parent() {
                                    remove_stale_temporaries(dir, &job.key);
                                }
                                summary.lock().expect("summary").succeeded += 1;
                            }
                            events.finished(slot, &job, ack == Ack::Applied);
                            ack
                        }
                        Ok(JobRun::Interrupted) => {
                            summary.lock().expect("summary").interrupted += 1;
                            events.log(&format!("interrupted {} {} (checkpointed)", job.kind, &job.key[..12]));
                            events.finished(slot, &job, false);
                            handle.block_on(store.release(&id, job.id, wall))?
                        }
                        Ok(JobRun::Lost) => Ack::LeaseLost,
                        Err(e) => {
                            summary.lock().expect("summary").failed += 1;
                            events.log(&format!("{} {} failed ({}): {}", job.kind, &job.key[..12], e.kind, e.message));
                            events.finished(slot, &job, false);
                            let f = Failure { kind: e.kind.to_string(), message: e.message, retryable: e.retryable, wall_seconds: wall };
                            handle.block_on(store.fail(&id, job.id, &f, options.max_failures))?
                        }
                    };
                    if ack == Ack::LeaseLost {
                        summary.lock().expect("summary").lost += 1;
                    }
                    held.lock().expect("held").remove(&job.id);
                }
            }));
        }
        for h in handles {
            match h.join() {
                Ok(Ok(())) => {}
                Ok(Err(e)) => {
                    stop.store(true, Ordering::SeqCst);
                    first_error.get_or_insert(e);
                }
                Err(_) => {
                    stop.store(true, Ordering::SeqCst);
                }
            }
        }
    });
    done.store(true, Ordering::SeqCst);
    let _ = rt.block_on(heartbeat);
    rt.block_on(async {
        let _ = store.unregister_worker(&id).await;
        let _ = store.checkpoint_wal().await;
    });
    if let Some(e) = first_error {
        return Err(e);
    }
    let s = summary.lock().expect("summary").clone();
    Ok(s)
}

/// Sets `stop` on SIGINT or SIGTERM (the running jobs then checkpoint and release).
pub fn install_signal_handlers(rt: &tokio::runtime::Runtime, stop: Arc<AtomicBool>, events: Arc<dyn WorkerEvents>) {
    rt.spawn(async move {
        #[cfg(unix)]
        {
            use tokio::signal::unix::{signal, SignalKind};
            let (Ok(mut term), Ok(mut int)) = (signal(SignalKind::terminate()), signal(SignalKind::interrupt())) else {
                return;
            };
            tokio::select! {
                _ = term.recv() => {},
                _ = int.recv() => {},
            }
        }
        #[cfg(not(unix))]
        {
            let _ = tokio::signal::ctrl_c().await;
        }
        events.log("signal received: checkpointing running jobs and releasing their leases");
        stop.store(true, Ordering::SeqCst);
    });
}
