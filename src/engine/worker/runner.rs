//! The runners: [`protocol_for`], the one match from [`JobKind`] to the [`JobProtocol`] that
//! runs its jobs ([`Runner`], one for every protocol), the drive of a job's state machine
//! ([`run_machine`]), and [`run_one`], which runs one claimed job under `catch_unwind`.

use super::errors::{ErrorKind, JobError};
use super::events::WorkerEvents;
use crate::engine::graph::JobKind;
use crate::engine::store::ClaimedJob;
use crate::io::checkpoint::{Checkpoint, CheckpointPolicy};
use crate::io::records::Record;
use crate::io::results::{AttemptClock, Provenance};
use crate::protocol::{self, Control, Driven, Parameters, ProgressSink, StateMachine};
use std::marker::PhantomData;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Duration;

/// How a run of a job ended.
pub enum JobRun {
    /// Finished: the scalars to store (the result file is written).
    Done(Vec<(String, f64)>),
    /// Stopped by a signal after a checkpoint.
    Interrupted,
    /// The lease was lost; abandoned.
    Lost,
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
/// checkpoint), drive it with checkpoints ([`run_machine`]; a stop or a lost lease ends it
/// early), write its record tagged with the job's provenance, and return its scalar results.
pub struct Runner<P>(PhantomData<fn() -> P>);

impl<P: Record> JobProtocol for Runner<P> {
    fn run(&self, ctx: &JobContext) -> Result<JobRun, JobError> {
        let parameters: P::Parameters = serde_json::from_str(&ctx.job.parameters)
            .map_err(|e| JobError::fatal(ErrorKind::InvalidParameter, format!("stored parameters: {e}")))?;
        parameters.validate()?;
        let input = match P::INPUT {
            Some(_) => Some(ctx.input_path(0)?),
            None => P::staged(ctx.data_dir, &parameters),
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
        let output = match run_machine(ctx, || Ok(P::start(parameters, read_input()?)))? {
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
        const RUNNERS: &[&dyn JobProtocol] = &[$(&Runner::<$p>(PhantomData)),*];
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

/// Drives a state machine for a job with [`protocol::drive`], the one drive loop: resume
/// from the job's checkpoint under the one policy for one that cannot be resumed
/// (`io::checkpoint`: a damaged one, or one of another identity, is logged, deleted, and the
/// job starts over; one the system cannot read is kept and the attempt fails as a retryable
/// I/O error), save every `checkpoint_interval`, stop with a checkpoint when `stop` is set
/// ([`JobRun::Interrupted`]), abandon when `abort` is set ([`JobRun::Lost`]).
pub fn run_machine<S: StateMachine>(
    ctx: &JobContext,
    initial: impl FnOnce() -> Result<S, JobError>,
) -> Result<Result<S::Output, JobRun>, JobError> {
    let key = ctx.job.key.as_str();
    let policy = CheckpointPolicy {
        path: ctx.checkpoint_path.clone(),
        identity: format!("{} job={key}", S::NAME),
        interval: ctx.checkpoint_interval,
    };
    let mut checkpoint = Checkpoint { policy: &policy, key: Some(key) };
    let state = match resume(ctx, &checkpoint)? {
        Some(state) => state,
        None => initial()?,
    };
    let mut progress = SlotProgress { events: ctx.events, slot: ctx.slot };
    match protocol::drive(state, Control::new(ctx.stop, ctx.abort), &mut checkpoint, &mut progress)? {
        Driven::Done(output) => Ok(Ok(output)),
        Driven::Stopped => Ok(Err(JobRun::Interrupted)),
        Driven::Aborted => Ok(Err(JobRun::Lost)),
    }
}

/// The job's saved state, if it has one to resume (said in the log, as is a discarded one).
fn resume<S: StateMachine>(ctx: &JobContext, checkpoint: &Checkpoint) -> Result<Option<S>, JobError> {
    let (kind, key) = (ctx.job.kind, &ctx.job.key[..12]);
    let resumed = checkpoint.resume(|e| {
        ctx.events.log(&format!(
            "warning: discarding corrupt checkpoint of {kind} {key}: {e}; restarting the job from its start"
        ))
    });
    match resumed {
        Ok(Some(state)) => {
            ctx.events.log(&format!("resuming {kind} {key} from its checkpoint"));
            Ok(Some(state))
        }
        Ok(None) => Ok(None),
        Err(e) => Err(JobError::io(format!("{e} (kept for the next attempt)"))),
    }
}

/// A kernel thread's progress, as a drive reports it.
struct SlotProgress<'a> {
    events: &'a dyn WorkerEvents,
    slot: usize,
}

impl ProgressSink for SlotProgress<'_> {
    fn report(&mut self, done: u64, total: u64, message: &str) {
        self.events.progress(self.slot, done, total, message);
    }
    fn log(&mut self, line: &str) {
        self.events.log(line);
    }
}

/// The provenance attributes of the file a job attempt writes (io::results::Provenance): its
/// parameters named as the campaign names them (`protocol::parameters::in_campaign_names`).
fn job_provenance(ctx: &JobContext) -> Provenance {
    let j = ctx.job;
    let mut p = Provenance::for_job(
        &j.key,
        &ctx.campaigns,
        &crate::protocol::parameters::in_campaign_names(&j.parameters),
        j.seed,
        &crate::engine::host::hostname(),
        j.attempts,
        &ctx.clock,
    );
    p.campaign_revision = ctx.campaign_revision;
    p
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::engine::worker::events::StderrEvents;
    use crate::engine::worker::files::{checkpoint_file, result_file};
    use crate::protocol::prepare::PrepareState;
    use crate::protocol::GridPoint;

    fn job(kind: JobKind) -> ClaimedJob {
        ClaimedJob {
            id: 1,
            key: "0123456789abcdef0123456789abcdef".into(),
            kind,
            seed: 1,
            point: GridPoint::default(),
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
    fn a_damaged_checkpoint_is_discarded_and_one_the_system_cannot_read_is_kept() {
        let dir = tempfile::tempdir().unwrap();
        let j = job(JobKind::Prepare);
        let (no, no2) = (AtomicBool::new(false), AtomicBool::new(false));
        let ctx = context(&j, dir.path(), &no, &no2);
        std::fs::create_dir_all(ctx.checkpoint_path.parent().unwrap()).unwrap();
        // bytes the system reads but HDF5 cannot: damaged, discarded, the job starts over
        std::fs::write(&ctx.checkpoint_path, b"not an HDF5 file").unwrap();
        let r = run_machine::<PrepareState>(&ctx, || Err(JobError::input("started from the input")));
        assert_eq!(r.err().expect("the initial state is asked for").message, "started from the input");
        assert!(!ctx.checkpoint_path.exists(), "discarded");
        // a path the system cannot read as a file (here a directory: EISDIR): kept
        std::fs::create_dir(&ctx.checkpoint_path).unwrap();
        let r = run_machine::<PrepareState>(&ctx, || Err(JobError::input("the initial state is not reached")));
        let e = r.err().expect("the attempt fails");
        assert_eq!((e.kind, e.retryable), (ErrorKind::Io, true), "{}", e.message);
        assert!(ctx.checkpoint_path.exists(), "kept for the next attempt");
    }
}
