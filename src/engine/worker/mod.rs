//! Workers: claim jobs under leases, run their protocols on K kernel threads, checkpoint,
//! and report back.
//!
//! Threads: K OS threads run kernels (one job each at a time); the tokio runtime only does
//! database calls (blocked on from the kernel threads, each through the one
//! [`RetryPolicy`](crate::engine::retry)) and one heartbeat task that renews every TTL/3 the
//! leases of jobs a live thread runs, requeues expired leases (by the store's clock), reclaims
//! at once the jobs of provably dead `work` processes (same host, boot and PID namespace, no
//! process with that pid and start time; any other worker is left to lease expiry), and
//! checkpoints the WAL. A job whose lease is lost (expired, reclaimed, or cancelled) is
//! abandoned at its next unit of work; every acknowledgement carries the lease epoch it was
//! claimed with, so a stale one is refused. A job requeued after its worker died beside other
//! jobs runs alone next time, so only a poison job is charged its crashes.
//!
//! Protocols join through [`protocol_for`], the one match from [`JobKind`] to a
//! [`JobProtocol`]: it builds the initial state machine from the job's parameters and input
//! files, drives it with [`run_machine`] (the program's one drive loop,
//! [`crate::protocol::drive`]: resume from the job's checkpoint, save every
//! `checkpoint_interval`, stop on SIGINT/SIGTERM with a final checkpoint, abandon on a lost
//! lease), writes the result file and returns the scalars stored in the database. A failed job
//! is recorded and the thread moves on; a panic is caught and recorded as a failure.
//!
//! Parts:
//! - here: [`run_worker`], the loop — register, start the heartbeat and the kernel threads,
//!   wait for them, unregister;
//! - [`options`]: [`WorkerOptions`]; [`errors`]: [`JobError`], [`WorkerError`];
//!   [`events`]: [`WorkerEvents`];
//! - [`runner`]: [`protocol_for`], [`Runner`], [`run_machine`], [`run_one`];
//! - [`files`]: the names of a job's result and checkpoint files, and the clean-up of leftovers;
//! - `kernel`: the kernel thread (claim, run, settle);
//! - [`heartbeat`]: lease renewal and [`reclaim`];
//! - [`signals`]: the first signal stops, a second quits (the one process-wide static).
//!
//! Host identity and the environmental faults of a job's errors are `engine::host`'s.

pub mod errors;
pub mod events;
pub mod files;
pub mod heartbeat;
mod kernel;
pub mod options;
pub mod runner;
pub mod signals;

pub use self::errors::{ErrorKind, JobError, WorkerError};
pub use self::events::{JobEnd, StderrEvents, WorkerEvents};
pub use self::files::{checkpoint_file, is_result_file_of, remove_leftovers_of_succeeded, result_file};
pub use self::heartbeat::{provably_dead, reclaim};
pub use self::options::{WorkerOptions, STORE_WAIT};
/// The drive of a job's state machine under its earlier name.
pub use self::runner::run_machine as drive_job;
pub use self::runner::{protocol_for, run_machine, run_one, supported_kinds, JobContext, JobProtocol, JobRun, Runner};
pub use self::signals::{install_signal_handlers, stop_signal, FORCED_EXIT_CODE};
pub use crate::engine::host::{boot_id, environmental_fault, hostname, pid_namespace, process_alive, process_start};

use self::heartbeat::Heartbeat;
use self::kernel::{KernelThread, Shared};
use crate::engine::graph::JobKind;
use crate::engine::host;
use crate::engine::retry::{retry, RetryPolicy};
use crate::engine::store::{JobStore, Scope, StoreError, WorkerInfo};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};
use std::time::Duration;

/// Summary of a worker run.
#[derive(Clone, Debug, Default)]
pub struct WorkSummary {
    pub succeeded: u64,
    pub failed: u64,
    pub interrupted: u64,
    pub lost: u64,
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
    let info = identify(options);
    let kinds = supported_kinds();
    let policy = RetryPolicy::within(options.lease_ttl);
    let campaigns = rt.block_on(retry(&policy, || store.scope(&options.campaigns)))?;
    rt.block_on(register(&*store, &info, options.max_crashes, &policy, &*events))?;
    let shared = Arc::new(Shared::default());
    let done = Arc::new(AtomicBool::new(false));
    let heartbeat = rt.spawn(
        Heartbeat {
            store: store.clone(),
            shared: shared.clone(),
            done: done.clone(),
            stop: stop.clone(),
            id: info.id.clone(),
            host: info.host.clone(),
            events: events.clone(),
            ttl: options.lease_ttl,
            max_crashes: options.max_crashes,
        }
        .run(),
    );
    let summary = Mutex::new(WorkSummary::default());
    let crew = Crew { store: &*store, shared: &shared, options, stop: &stop, events: &*events, summary: &summary };
    run_threads(&crew, &info, &kinds, &campaigns, rt.handle().clone(), policy);
    done.store(true, Ordering::SeqCst);
    let _ = rt.block_on(heartbeat);
    rt.block_on(unregister(&*store, &info.id, options.lease_ttl));
    if let Some(e) = shared.halt.lock().expect("halt").take() {
        return Err(e);
    }
    let s = summary.lock().expect("summary").clone();
    Ok(s)
}

/// This worker as the store registers it. Its id names the host, the PID namespace's inode,
/// the pid and start time of the process (so `reclaim` can judge it), then a nonce and the
/// clock's milliseconds, so the workers of one process differ
/// (`host-namespace-pid-start-nonce-ms`).
fn identify(options: &WorkerOptions) -> WorkerInfo {
    let host = host::hostname();
    let pid = std::process::id() as i64;
    let start = host::process_start(pid).unwrap_or(0);
    let namespace = host::pid_namespace();
    let ns_inode: String = namespace.chars().filter(|c| c.is_ascii_digit()).collect();
    let id = format!(
        "{host}-{ns_inode}-{pid}-{start}-{}-{}",
        host::nonce() as u32,
        crate::engine::store::host_clock_ms() % 1_000_000
    );
    WorkerInfo {
        id,
        host,
        pid,
        process_start: start,
        threads: options.threads as i64,
        boot_id: host::boot_id(),
        pid_namespace: namespace,
    }
}

/// Registers the worker and requeues the jobs of dead or expired workers.
async fn register<S: JobStore + ?Sized>(
    store: &S,
    info: &WorkerInfo,
    max_crashes: i64,
    policy: &RetryPolicy,
    events: &dyn WorkerEvents,
) -> Result<(), StoreError> {
    retry(policy, || store.register_worker(info)).await?;
    let n = retry(policy, || reclaim(store, &info.host, max_crashes, Some(&info.id))).await?;
    if n > 0 {
        events.log(&format!("requeued {n} jobs of dead or expired workers"));
    }
    Ok(())
}

/// Unregisters the worker (briefly: a third of the TTL) and checkpoints the WAL.
async fn unregister<S: JobStore + ?Sized>(store: &S, id: &str, ttl: Duration) {
    let short = RetryPolicy::within(ttl / 3);
    let _ = retry(&short, || store.unregister_worker(id)).await;
    let _ = store.checkpoint_wal().await;
}

/// What every kernel thread of a worker shares with the loop.
struct Crew<'a, S: ?Sized> {
    store: &'a S,
    shared: &'a Shared,
    options: &'a WorkerOptions,
    stop: &'a AtomicBool,
    events: &'a dyn WorkerEvents,
    summary: &'a Mutex<WorkSummary>,
}

/// Runs `options.threads` kernel threads (at least one) to their end; a thread that panics
/// outside a job stops the worker.
fn run_threads<S: JobStore + ?Sized>(
    crew: &Crew<S>,
    info: &WorkerInfo,
    kinds: &[JobKind],
    campaigns: &Scope,
    handle: tokio::runtime::Handle,
    policy: RetryPolicy,
) {
    let thread = KernelThread {
        store: crew.store,
        shared: crew.shared,
        options: crew.options,
        stop: crew.stop,
        events: crew.events,
        summary: crew.summary,
        id: &info.id,
        host: &info.host,
        kinds,
        campaigns,
        handle,
        policy,
        ttl: crew.options.lease_ttl,
    };
    std::thread::scope(|scope| {
        let thread = &thread;
        let threads = crew.options.threads.max(1);
        let handles: Vec<_> = (0..threads).map(|slot| scope.spawn(move || thread.run(slot))).collect();
        for h in handles {
            if h.join().is_err() {
                thread.stop_worker("a kernel thread panicked outside a job");
            }
        }
    });
}
