//! The kernel thread: one of K OS threads of a worker, each claiming a job under a lease,
//! running it ([`run_one`]) and settling how its run ended with the store (its result, its
//! release, or its failure), one job at a time. The store calls are blocked on, each waited
//! out through the one retry policy.

use super::errors::{ErrorKind, JobError, WorkerError};
use super::events::{JobEnd, WorkerEvents};
use super::files::{checkpoint_file, result_file};
use super::options::WorkerOptions;
use super::runner::{run_one, JobContext, JobRun};
use super::WorkSummary;
use crate::engine::graph::JobKind;
use crate::engine::host::environmental_fault;
use crate::engine::retry::{retry, retry_noting, RetryPolicy};
use crate::engine::store::{Ack, ClaimedJob, Completion, Failure, JobStore, Lease, Scope, StoreError};
use crate::io::checkpoint;
use crate::io::results::AttemptClock;
use std::collections::HashMap;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

/// A job named in the log: its kind and the first 12 characters of its key.
fn job_name(job: &ClaimedJob) -> String {
    format!("{} {}", job.kind, &job.key[..12])
}

/// The provenance of a job's result as the store records it (JSON).
fn provenance(job: &ClaimedJob, worker: &str, host: &str, wall: f64, cpu: f64) -> String {
    let params: serde_json::Value = serde_json::from_str(&job.parameters).unwrap_or(serde_json::Value::Null);
    let mut provenance = serde_json::json!({
        "crate_version": env!("CARGO_PKG_VERSION"),
        "git_commit": crate::io::results::build_git_commit(),
        "kernel_version": crate::KERNEL_VERSION,
        "kind": job.kind.as_str(),
        "key": job.key,
        "seed": job.seed,
        "parameters": params,
        "inputs": job.inputs.iter().map(|i| i.key.clone()).collect::<Vec<_>>(),
        "host": host,
        "worker": worker,
        "pid": std::process::id(),
        "wall_seconds": wall,
        "cpu_seconds": cpu,
        "attempts": job.attempts,
        "finished_at_ms": crate::engine::store::now_ms(),
    });
    for (axis, x) in job.point.coordinates() {
        provenance[axis.field()] = serde_json::json!(x);
    }
    provenance.to_string()
}

/// A job a live kernel thread runs: what the heartbeat renews.
pub(super) struct Running {
    pub(super) lease: Lease,
    pub(super) abort: Arc<AtomicBool>,
    /// Set once the job's run has ended and its thread acknowledges it: a lease the store no
    /// longer holds is then the acknowledgement's own doing (or its own report), not a loss
    /// for the heartbeat to announce.
    pub(super) settling: Arc<AtomicBool>,
}

/// What the kernel threads and the heartbeat of one worker share.
#[derive(Default)]
pub(super) struct Shared {
    /// Jobs of live threads, by id.
    pub(super) held: Mutex<HashMap<i64, Running>>,
    /// One claim at a time, so "nothing else runs" is true when a job that must run alone is claimed.
    pub(super) claiming: Mutex<()>,
    /// A job that must run alone runs: claim nothing beside it.
    pub(super) exclusive: AtomicBool,
    /// Why the worker stops early (the first reason).
    pub(super) halt: Mutex<Option<WorkerError>>,
    /// A store call is being waited out (said once, until the store answers again).
    pub(super) waiting: AtomicBool,
}

impl Shared {
    /// Stops the worker for `e` (the first reason is kept).
    pub(super) fn halt(&self, stop: &AtomicBool, e: WorkerError) {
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
pub(super) struct Halted;

/// One kernel thread's view of its worker: it claims a job, runs it ([`run_one`]) and settles
/// the outcome with the store, one job at a time.
pub(super) struct KernelThread<'a, S: ?Sized> {
    pub(super) store: &'a S,
    pub(super) shared: &'a Shared,
    pub(super) options: &'a WorkerOptions,
    pub(super) stop: &'a AtomicBool,
    pub(super) events: &'a dyn WorkerEvents,
    pub(super) summary: &'a Mutex<WorkSummary>,
    pub(super) id: &'a str,
    pub(super) host: &'a str,
    pub(super) kinds: &'a [JobKind],
    pub(super) campaigns: &'a Scope,
    pub(super) handle: tokio::runtime::Handle,
    pub(super) policy: RetryPolicy,
    pub(super) ttl: Duration,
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
    pub(super) fn run(&self, slot: usize) {
        while let Some((job, abort, settling)) = self.next_job() {
            let _held = HeldGuard { shared: self.shared, job: job.id, isolate: job.isolate };
            self.events.started(slot, &job);
            let ctx = self.context(&job, &abort, slot);
            let t0 = Instant::now();
            let outcome = run_one(&job, &ctx);
            settling.store(true, Ordering::SeqCst);
            if self.settle(&ctx, outcome, t0.elapsed().as_secs_f64()).is_err() {
                return;
            }
        }
    }

    /// The next job this thread runs, with its abort and settling flags; `None` when the
    /// thread ends (a stop, the claim deadline, no job left, or a store failure).
    fn next_job(&self) -> Option<(ClaimedJob, Arc<AtomicBool>, Arc<AtomicBool>)> {
        loop {
            if self.stop.load(Ordering::SeqCst) || self.options.claim_deadline.is_some_and(|d| Instant::now() >= d) {
                return None;
            }
            if self.shared.exclusive.load(Ordering::SeqCst) {
                std::thread::sleep(self.options.poll);
                continue;
            }
            match self.claim() {
                Claim::Job(job, abort, settling) => return Some((job, abort, settling)),
                Claim::Again => continue,
                Claim::Halted => return None,
                Claim::Empty if self.more_to_come() => continue,
                Claim::Empty => return None,
            }
        }
    }

    /// After a claim found nothing: whether jobs remain for this worker (pending ones wait for
    /// their inputs, running ones may fail and come back), after a poll period; `false` also
    /// when counting failed (a failure for good stops the worker).
    fn more_to_come(&self) -> bool {
        match self.wait_for("count the remaining jobs", true, || self.store.remaining(self.kinds, self.campaigns)) {
            Ok(0) => false,
            Ok(_) => {
                std::thread::sleep(self.options.poll);
                true
            }
            Err(_) if self.stop.load(Ordering::SeqCst) => false,
            Err(e) => {
                self.stop_worker(&format!("counting the remaining jobs failed: {e}"));
                false
            }
        }
    }

    /// What the run of `job` on `slot` needs: its files, flags, clock and provenance.
    fn context<'j>(&'j self, job: &'j ClaimedJob, abort: &'j AtomicBool, slot: usize) -> JobContext<'j> {
        let listing = self.handle.block_on(self.store.job_campaigns(&job.key)).unwrap_or_default();
        JobContext {
            job,
            data_dir: &self.options.data_dir,
            result_path: self.options.data_dir.join(result_file(&job.key, job.epoch)),
            checkpoint_path: self.options.data_dir.join(checkpoint_file(&job.key)),
            checkpoint_interval: self.options.checkpoint_interval,
            stop: self.stop,
            abort,
            events: self.events,
            slot,
            clock: AttemptClock::start(),
            campaign_revision: listing.first().map(|c| c.revision).unwrap_or(1),
            campaigns: listing.into_iter().map(|c| c.name).collect::<Vec<_>>().join(","),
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
        match outcome {
            Ok(JobRun::Done(scalars)) => self.record_result(ctx, scalars, wall),
            Ok(JobRun::Interrupted) => self.release_interrupted(ctx, wall),
            Ok(JobRun::Lost) => {
                self.count(|s| s.lost += 1);
                self.events.finished(ctx.slot, ctx.job, JobEnd::Lost);
                Ok(())
            }
            Err(e) => self.record_failure(ctx, e, wall),
        }
    }

    /// Adds one job's end to the worker's summary.
    fn count(&self, f: fn(&mut WorkSummary)) {
        f(&mut self.summary.lock().expect("summary"))
    }

    /// Records a finished job's result; once the store has it, removes its checkpoint and
    /// what killed writers left of it or of the result.
    fn record_result(&self, ctx: &JobContext, scalars: Vec<(String, f64)>, wall: f64) -> Result<(), Halted> {
        let (job, slot, name) = (ctx.job, ctx.slot, job_name(ctx.job));
        let c = Completion {
            scalars,
            result_path: result_file(&job.key, job.epoch),
            provenance: provenance(job, self.id, self.host, wall, ctx.clock.cpu_seconds()),
            wall_seconds: wall,
        };
        let what = format!("record the result of {name}");
        match self.wait_for(&what, false, || self.store.complete(self.id, job.lease(), &c)) {
            Ok(Ack::Applied) => {
                let _ = checkpoint::remove(&ctx.checkpoint_path);
                let _ = crate::io::atomic::remove_temporaries(&ctx.result_path);
                self.count(|s| s.succeeded += 1);
                self.events.finished(slot, job, JobEnd::Succeeded);
            }
            Ok(Ack::LeaseLost) => {
                self.count(|s| s.lost += 1);
                self.events.log(&format!("lease of {name} lost before its result was recorded: abandoned"));
                self.events.finished(slot, job, JobEnd::Lost);
            }
            Err(e) => return Err(self.give_up(job, &format!("job {name}: recording its result failed: {e}"), wall)),
        }
        Ok(())
    }

    /// Releases the lease of a job stopped with a checkpoint (it resumes from it).
    fn release_interrupted(&self, ctx: &JobContext, wall: f64) -> Result<(), Halted> {
        let (job, name) = (ctx.job, job_name(ctx.job));
        self.count(|s| s.interrupted += 1);
        self.events.log(&format!("interrupted {name} (checkpointed)"));
        self.events.finished(ctx.slot, job, JobEnd::Interrupted);
        match self.handle.block_on(retry(&self.policy, || self.store.release(self.id, job.lease(), wall))) {
            Ok(Ack::Applied) => Ok(()),
            Ok(Ack::LeaseLost) => {
                self.count(|s| s.lost += 1);
                Ok(())
            }
            Err(e) => {
                self.stop_worker(&format!("job {name}: releasing its lease failed: {e}; its lease is left to expire"));
                Err(Halted)
            }
        }
    }

    /// Records a job's failure (retried if retryable), or pauses the worker when the failure
    /// is the file system's ([`environmental_fault`]), not the job's.
    fn record_failure(&self, ctx: &JobContext, e: JobError, wall: f64) -> Result<(), Halted> {
        let (job, slot, name) = (ctx.job, ctx.slot, job_name(ctx.job));
        let message = crate::io::one_line(&e.message);
        let environmental =
            matches!(e.kind, ErrorKind::Io | ErrorKind::Input).then(|| environmental_fault(&message)).flatten();
        if let Some(cause) = environmental {
            return Err(self.pause(ctx, &cause, &message, wall));
        }
        let f =
            Failure { kind: e.kind.to_string(), message: message.clone(), retryable: e.retryable, wall_seconds: wall };
        let what = format!("record the failure of {name}");
        match self.wait_for(&what, false, || self.store.fail(self.id, job.lease(), &f, self.options.max_failures)) {
            // counted as failed only once the store has it: a fenced-out worker's job
            // may have succeeded elsewhere
            Ok(Ack::Applied) => {
                self.count(|s| s.failed += 1);
                self.events.log(&format!("{name} failed ({}): {message}", e.kind));
                self.events.finished(slot, job, JobEnd::Failed);
            }
            Ok(Ack::LeaseLost) => {
                self.count(|s| s.lost += 1);
                self.events.log(&format!("{name} failed ({}) after its lease was lost: not recorded", e.kind));
                self.events.finished(slot, job, JobEnd::Lost);
            }
            Err(e) => return Err(self.give_up(job, &format!("job {name}: recording its failure failed: {e}"), wall)),
        }
        Ok(())
    }

    /// The file system, not the job, failed (`cause`): the job is released uncharged, and so
    /// are the jobs of the other threads (they stop at their next unit of work); the worker pauses.
    fn pause(&self, ctx: &JobContext, cause: &str, message: &str, wall: f64) -> Halted {
        let (job, name) = (ctx.job, job_name(ctx.job));
        let released = self.release_briefly(job, wall);
        self.events.finished(ctx.slot, job, JobEnd::Interrupted);
        let pause = format!(
            "{cause}: job {name}: {message}: worker paused — no new claims, the running jobs {} with their \
             failures uncharged; free space or fix the file system under {}, then run `jamrheo work` again",
            if released { "released" } else { "left to their leases" },
            self.options.data_dir.display(),
        );
        self.shared.halt(self.stop, WorkerError::Paused(pause));
        Halted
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
    pub(super) fn stop_worker(&self, what: &str) -> Halted {
        let line = format!("{what}; this worker stops (no new claims; running jobs checkpoint and release)");
        self.shared.halt(self.stop, WorkerError::Stopped(line));
        Halted
    }
}
