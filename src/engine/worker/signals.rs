//! Signals: the first SIGINT, SIGTERM or SIGUSR1 stops the worker (the running jobs checkpoint
//! and release); a second one quits at once. The one process-wide static of the worker is
//! here: the signal flag, which a signal handler has to reach without being handed anything.

use super::events::WorkerEvents;
use std::sync::atomic::{AtomicBool, AtomicI32, Ordering};
use std::sync::Arc;
#[cfg(unix)]
use std::time::Duration;

/// Exit status after a second signal (128 + SIGINT).
pub const FORCED_EXIT_CODE: i32 = 130;

/// The signal flag: the number of the signal that stopped the worker (0: none yet), with
/// [`FORCE_QUIT`] set by a second signal.
static SIGNALS: AtomicI32 = AtomicI32::new(0);

/// The bit of [`SIGNALS`] a second signal sets: release the running jobs' leases and exit at once.
const FORCE_QUIT: i32 = 1 << 16;

/// The signal (SIGINT, SIGTERM or SIGUSR1) that asked this process's worker to stop, if any.
pub fn stop_signal() -> Option<i32> {
    Some(SIGNALS.load(Ordering::SeqCst) & (FORCE_QUIT - 1)).filter(|s| *s != 0)
}

/// Whether a second signal asked the process to quit at once.
pub(super) fn force_quit_requested() -> bool {
    SIGNALS.load(Ordering::SeqCst) & FORCE_QUIT != 0
}

/// Records the first signal and sets `stop` (the flags first: logging may fail or block, on a
/// terminal or pipe that went away).
fn stop_on(signal: i32, stop: &AtomicBool) {
    SIGNALS.fetch_or(signal, Ordering::SeqCst);
    stop.store(true, Ordering::SeqCst);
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
            stop_on(first, &stop);
            events.log("signal received: checkpointing running jobs and releasing their leases (a second signal quits at once)");
            tokio::select! {
                _ = term.recv() => {},
                _ = int.recv() => {},
                _ = usr1.recv() => {},
            }
            SIGNALS.fetch_or(FORCE_QUIT, Ordering::SeqCst);
            // the heartbeat releases the leases and exits; without a running worker, exit here
            tokio::time::sleep(Duration::from_secs(3)).await;
            events.log("second signal: exiting now");
            // SAFETY: _exit ends the process at once; nothing after it runs.
            unsafe { libc::_exit(FORCED_EXIT_CODE) };
        }
        #[cfg(not(unix))]
        {
            let _ = tokio::signal::ctrl_c().await;
            stop_on(2, &stop);
            events.log("signal received: checkpointing running jobs and releasing their leases");
        }
    });
}
