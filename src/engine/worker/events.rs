//! Reports from running jobs ([`WorkerEvents`]; the CLI draws progress bars from them).

use crate::engine::store::ClaimedJob;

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
