//! The heartbeat of a worker, a task on the tokio runtime: it renews the leases of the jobs
//! its live threads run, requeues expired leases and the jobs of provably dead workers
//! ([`reclaim`]), checkpoints SQLite's WAL, and after a second signal releases the leases and
//! quits the process.

use super::errors::WorkerError;
use super::events::WorkerEvents;
use super::kernel::Shared;
use super::signals::{force_quit_requested, FORCED_EXIT_CODE};
use crate::engine::host::{boot_id, pid_namespace, process_alive};
use crate::engine::retry::{retry, transient, RetryPolicy};
use crate::engine::store::{Ack, JobStore, Lease, StoreError, WorkerInfo};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::Duration;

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
pub(super) struct Heartbeat<S: ?Sized> {
    pub(super) store: Arc<S>,
    pub(super) shared: Arc<Shared>,
    pub(super) done: Arc<AtomicBool>,
    /// The worker's stop flag (set when the database's files vanish under it).
    pub(super) stop: Arc<AtomicBool>,
    pub(super) id: String,
    pub(super) host: String,
    pub(super) events: Arc<dyn WorkerEvents>,
    pub(super) ttl: Duration,
    pub(super) max_crashes: i64,
}

impl<S: JobStore + ?Sized> Heartbeat<S> {
    pub(super) async fn run(self) {
        let period = self.ttl / 3;
        let policy = RetryPolicy::within(period);
        let mut beats = 0u64;
        let mut next = tokio::time::Instant::now() + period;
        while !self.done.load(Ordering::SeqCst) {
            tokio::time::sleep(Duration::from_millis(100)).await;
            if force_quit_requested() {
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::engine::host::{hostname, process_start};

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
