//! Measurement protocols. Each protocol is one module with one entry function from typed
//! parameters and an input state to a typed result; internally it is a [`StateMachine`] whose
//! state is complete (configuration, counters, recorded curves), so [`drive`] can checkpoint
//! it between bounded units of work and a resumed run continues bitwise identically.
//!
//! Determinism rule: every unit of work starts from the state alone — a fresh neighbour list
//! and a FIRE started from rest — so it cannot depend on whether the run was interrupted.

pub mod aqs;
pub mod oscillatory;
pub mod modes;
pub mod prepare;
pub mod step;

use crate::engine::checkpoint::{self, CheckpointError};
use crate::error::KernelError;
use serde::de::DeserializeOwned;
use serde::Serialize;
use std::path::PathBuf;
use std::time::{Duration, Instant};
use thiserror::Error;

/// Failures of a protocol run.
#[derive(Debug, Error)]
pub enum ProtocolError {
    /// The kernel failed (e.g. FIRE hit its cap) in a named stage.
    #[error("{stage}: {source}")]
    Kernel {
        stage: String,
        #[source]
        source: KernelError,
    },
    /// Parameters out of range (field, value, allowed range in the message).
    #[error("{0}")]
    InvalidParameter(String),
    /// Checkpoint I/O failed.
    #[error(transparent)]
    Checkpoint(#[from] CheckpointError),
}

/// One bounded unit of work done, or the result.
pub enum Advance<R> {
    /// More work remains.
    Continue,
    /// The protocol finished.
    Done(R),
}

/// A protocol as a resumable state machine.
pub trait StateMachine: Serialize + DeserializeOwned {
    /// The typed result.
    type Output;
    /// Name used in checkpoints and job keys (`"prepare"`, `"aqs"`, …).
    const NAME: &'static str;
    /// Does one bounded unit of work (typically one minimisation or a block of steps).
    fn advance(&mut self) -> Result<Advance<Self::Output>, ProtocolError>;
    /// Progress as (done, expected total) units, for progress bars; the total may be a guess.
    fn progress(&self) -> (u64, u64);
    /// A short line for progress displays (e.g. the current φ).
    fn describe(&self) -> String {
        String::new()
    }
}

/// Receives progress reports from [`drive`] (the CLI implements it with indicatif).
pub trait ProgressSink {
    /// Called after every unit of work.
    fn report(&mut self, done: u64, total: u64, message: &str);
}

/// A sink that ignores progress.
pub struct NoProgress;

impl ProgressSink for NoProgress {
    fn report(&mut self, _done: u64, _total: u64, _message: &str) {}
}

/// Where and how often [`drive`] checkpoints.
#[derive(Clone, Debug)]
pub struct CheckpointPolicy {
    /// The checkpoint file (HDF5).
    pub path: PathBuf,
    /// Identity of the job (protocol, parameters, kernel version); a checkpoint with another
    /// identity is refused.
    pub identity: String,
    /// Minimum wall time between saves (the preparation issue asks for ≤ 30 s).
    pub interval: Duration,
}

/// Runs a state machine to completion, resuming from `policy`'s checkpoint when one exists and
/// saving at most every `policy.interval`; the checkpoint is removed when the run finishes.
pub fn drive<S: StateMachine>(
    initial: impl FnOnce() -> S,
    policy: Option<&CheckpointPolicy>,
    progress: &mut dyn ProgressSink,
) -> Result<S::Output, ProtocolError> {
    let mut state = match policy {
        Some(p) => checkpoint::load::<S>(&p.path, &p.identity)?.unwrap_or_else(initial),
        None => initial(),
    };
    let mut last_save = Instant::now();
    loop {
        let step = state.advance()?;
        let (done, total) = state.progress();
        progress.report(done, total, &state.describe());
        match step {
            Advance::Done(output) => {
                if let Some(p) = policy {
                    checkpoint::remove(&p.path)?;
                }
                return Ok(output);
            }
            Advance::Continue => {
                if let Some(p) = policy {
                    if last_save.elapsed() >= p.interval {
                        checkpoint::save(&p.path, &p.identity, &state)?;
                        last_save = Instant::now();
                    }
                }
            }
        }
    }
}

/// Identity string of a job: protocol name, kernel version and the canonical JSON of its
/// parameters.
pub fn identity<P: Serialize>(name: &str, parameters: &P) -> String {
    format!(
        "{name} kernel={} {}",
        crate::KERNEL_VERSION,
        serde_json::to_string(parameters).unwrap_or_default()
    )
}
