//! How a job fails ([`ErrorKind`], [`JobError`], from the failures of records, parameters,
//! protocols and their drive) and why a worker stops before its work is done ([`WorkerError`]).

use crate::engine::store::StoreError;
use crate::io::checkpoint::DriveError;
use crate::io::records::RecordError;
use crate::protocol::{ParameterError, ProtocolError};
use thiserror::Error;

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
    pub(crate) fn fatal(kind: ErrorKind, message: impl std::fmt::Display) -> Self {
        Self { kind, message: message.to_string(), retryable: false }
    }
    /// A failure to read or write a file (retryable).
    pub(crate) fn io(message: impl std::fmt::Display) -> Self {
        Self { kind: ErrorKind::Io, message: message.to_string(), retryable: true }
    }
    /// An input's result file missing or malformed.
    pub(crate) fn input(message: impl std::fmt::Display) -> Self {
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

/// A drive's failure: the protocol's, or a checkpoint save's (an I/O failure, retryable).
impl From<DriveError> for JobError {
    fn from(e: DriveError) -> Self {
        match e {
            DriveError::Protocol(e) => JobError::from(e),
            DriveError::Checkpoint(e) => JobError::io(e),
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
