//! Measurement protocols. Each protocol is one module with one entry function from typed
//! parameters and an input state to a typed result; internally it is a [`StateMachine`] whose
//! state is complete (configuration, counters, recorded curves), so a driver can checkpoint it
//! between bounded units of work and a resumed run continues bitwise identically: [`run`]
//! drives one to its end in memory, [`crate::io::checkpoint::drive`] with checkpoints.
//!
//! Determinism rule: every unit of work starts from the state alone — a fresh neighbour list
//! and a FIRE started from rest — so it cannot depend on whether the run was interrupted.

pub mod aqs;
pub mod modes;
pub mod oscillatory;
pub mod prepare;
pub mod step;

use crate::error::KernelError;
use serde::de::DeserializeOwned;
use serde::Serialize;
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

/// Receives progress reports from a driver (the CLI implements it with indicatif).
pub trait ProgressSink {
    /// Called after every unit of work.
    fn report(&mut self, done: u64, total: u64, message: &str);
}

/// A sink that ignores progress.
pub struct NoProgress;

impl ProgressSink for NoProgress {
    fn report(&mut self, _done: u64, _total: u64, _message: &str) {}
}

/// Runs a state machine to its end in memory (no checkpoints), reporting progress after every
/// unit of work.
pub fn run<S: StateMachine>(mut state: S, progress: &mut dyn ProgressSink) -> Result<S::Output, ProtocolError> {
    loop {
        let step = state.advance()?;
        let (done, total) = state.progress();
        progress.report(done, total, &state.describe());
        if let Advance::Done(output) = step {
            return Ok(output);
        }
    }
}

/// Identity string of a job: protocol name, kernel version and the canonical JSON of its
/// parameters.
pub fn identity<P: Serialize>(name: &str, parameters: &P) -> String {
    format!("{name} kernel={} {}", crate::KERNEL_VERSION, serde_json::to_string(parameters).unwrap_or_default())
}
