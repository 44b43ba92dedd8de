//! Checkpoints: the complete state of a protocol's state machine in an HDF5 file, written
//! atomically (temporary file + rename), so an interrupted run resumes exactly.
//!
//! Layout (HDF5): dataset `state` (u8, the state serialised as JSON with round-trip-exact
//! floats, so every f64 comes back bitwise), dataset `identity` (u8, UTF-8: what the state
//! belongs to — protocol name, parameters and kernel version — compared on load, so a
//! checkpoint is never resumed into a different job), attribute `format_version` = 2.
//! Since version 2 also: dataset `checksum` (u8, hex SHA-256 of the `state` bytes) and, for
//! engine jobs, dataset `job_key` (u8, the job's key). A checkpoint whose checksum or key does
//! not match is [`CheckpointError::Corrupt`] / [`CheckpointError::Mismatch`]. Version-1 files
//! (no checksum) still load.
//!
//! **The one policy for a checkpoint that cannot be resumed** ([`Checkpoint::resume`], for
//! the standalone commands and the engine's jobs alike):
//! - damaged — a checksum that does not match, bytes the operating system reads but HDF5
//!   cannot ([`CheckpointError::Corrupt`]), a state that does not deserialise
//!   ([`CheckpointError::State`]) — it is logged ("discarding corrupt checkpoint …"), deleted,
//!   and the run starts from its start: its results are those of a run never interrupted;
//! - of another identity ([`CheckpointError::Mismatch`]): an engine job's checkpoint is named
//!   by the job's key, so one of another identity there is stale (another kernel version) and
//!   is discarded the same way; a standalone command's checkpoint sits beside an output the
//!   user named, which may be another run's, so it is refused (the error says to remove it);
//! - unreadable by the operating system ([`CheckpointError::Io`]: EIO, EACCES, …): kept, and
//!   the run fails (the engine retries the job as an I/O failure): the file may be sound.
//!
//! The drive loop itself is [`crate::protocol::drive`]; [`Checkpoint`] is where it saves, and
//! [`run_resumable`] resumes, drives and removes a standalone command's checkpoint.

use crate::io::atomic::replace_atomically;
use crate::protocol::{self, Checkpoints, Control, Driven, ProgressSink, ProtocolError, StateMachine};
use serde::de::DeserializeOwned;
use serde::Serialize;
use std::path::{Path, PathBuf};
use std::time::Duration;
use thiserror::Error;

/// Version of the checkpoint layout.
pub const CHECKPOINT_FORMAT_VERSION: i64 = 2;

/// Failures reading or writing a checkpoint.
#[derive(Debug, Error)]
pub enum CheckpointError {
    /// HDF5 failed.
    #[error("checkpoint {path}: {message}")]
    Io { path: PathBuf, message: String },
    /// The checkpoint belongs to another job.
    #[error("checkpoint {path} belongs to another job ({found}); remove it or choose another output")]
    Mismatch { path: PathBuf, found: String },
    /// The state bytes do not match their checksum (a torn or tampered file).
    #[error("checkpoint {path} is corrupt: {message}")]
    Corrupt { path: PathBuf, message: String },
    /// The state could not be (de)serialised.
    #[error("checkpoint {path}: state is unreadable: {message}")]
    State { path: PathBuf, message: String },
}

fn io_err(path: &Path, e: impl std::fmt::Display) -> CheckpointError {
    CheckpointError::Io { path: path.to_path_buf(), message: e.to_string() }
}

/// A failure of HDF5 on the checkpoint `path`, told apart by whether the operating system
/// reads the file: if it reads every byte, the file itself is damaged (truncated, torn,
/// overwritten) and [`CheckpointError::Corrupt`] (the engine discards it and starts the job
/// over); if the reading fails (EIO, EACCES, …), [`CheckpointError::Io`] (the file may be
/// sound: it is kept for the next attempt).
fn hdf5_err(path: &Path, e: hdf5::Error) -> CheckpointError {
    let message = crate::io::one_line(&e.to_string());
    let readable = std::fs::File::open(path).and_then(|mut f| std::io::copy(&mut f, &mut std::io::sink()));
    match readable {
        Ok(_) => CheckpointError::Corrupt {
            path: path.to_path_buf(),
            message: format!("not a readable checkpoint ({message})"),
        },
        Err(os) => CheckpointError::Io { path: path.to_path_buf(), message: format!("{message}: {os}") },
    }
}

/// Hex SHA-256 of `bytes`.
pub fn sha256_hex(bytes: &[u8]) -> String {
    use sha2::Digest;
    hex::encode(sha2::Sha256::digest(bytes))
}

/// Writes `state` for `identity` to `path` atomically.
pub fn save<S: Serialize>(path: &Path, identity: &str, state: &S) -> Result<(), CheckpointError> {
    save_for_job(path, identity, None, state)
}

/// Writes `state` for `identity` (and the engine job `key`, if any) atomically, with a
/// SHA-256 checksum of the state bytes.
pub fn save_for_job<S: Serialize>(
    path: &Path,
    identity: &str,
    key: Option<&str>,
    state: &S,
) -> Result<(), CheckpointError> {
    let json = serde_json::to_vec(state)
        .map_err(|e| CheckpointError::State { path: path.to_path_buf(), message: e.to_string() })?;
    replace_atomically(path, |tmp| -> hdf5::Result<()> {
        let file = hdf5::File::create(tmp)?;
        file.new_attr::<i64>().create("format_version")?.write_scalar(&CHECKPOINT_FORMAT_VERSION)?;
        file.new_dataset_builder().with_data(&json[..]).create("state")?;
        file.new_dataset_builder().with_data(identity.as_bytes()).create("identity")?;
        file.new_dataset_builder().with_data(sha256_hex(&json).as_bytes()).create("checksum")?;
        if let Some(k) = key {
            file.new_dataset_builder().with_data(k.as_bytes()).create("job_key")?;
        }
        file.flush()?;
        file.close()
    })
    .map_err(|message| CheckpointError::Io { path: path.to_path_buf(), message })
}

/// Reads the state saved for `identity`; `Ok(None)` when there is no checkpoint at `path`.
pub fn load<S: DeserializeOwned>(path: &Path, identity: &str) -> Result<Option<S>, CheckpointError> {
    load_for_job(path, identity, None)
}

/// Reads the state saved for `identity` and, when given, the engine job `key`; verifies the
/// checksum. `Ok(None)` when there is no checkpoint at `path`.
pub fn load_for_job<S: DeserializeOwned>(
    path: &Path,
    identity: &str,
    key: Option<&str>,
) -> Result<Option<S>, CheckpointError> {
    if !path.exists() {
        return Ok(None);
    }
    let file = hdf5::File::open(path).map_err(|e| hdf5_err(path, e))?;
    let read = |name: &str| -> Result<Vec<u8>, CheckpointError> {
        file.dataset(name).and_then(|d| d.read_raw::<u8>()).map_err(|e| hdf5_err(path, e))
    };
    let found = String::from_utf8_lossy(&read("identity")?).into_owned();
    if found != identity {
        return Err(CheckpointError::Mismatch { path: path.to_path_buf(), found });
    }
    if let Some(k) = key {
        let found =
            file.dataset("job_key").and_then(|d| d.read_raw::<u8>()).map(|b| String::from_utf8_lossy(&b).into_owned());
        match found {
            Ok(f) if f == k => {}
            Ok(f) => return Err(CheckpointError::Mismatch { path: path.to_path_buf(), found: format!("job {f}") }),
            Err(_) => return Err(CheckpointError::Mismatch { path: path.to_path_buf(), found: "no job key".into() }),
        }
    }
    let bytes = read("state")?;
    if let Ok(sum) = file.dataset("checksum").and_then(|d| d.read_raw::<u8>()) {
        let actual = sha256_hex(&bytes);
        if sum != actual.as_bytes() {
            return Err(CheckpointError::Corrupt {
                path: path.to_path_buf(),
                message: format!(
                    "SHA-256 of the state is {actual}, the file records {}",
                    String::from_utf8_lossy(&sum)
                ),
            });
        }
    } else if key.is_some() {
        return Err(CheckpointError::Corrupt { path: path.to_path_buf(), message: "no checksum".into() });
    }
    let state = serde_json::from_slice(&bytes)
        .map_err(|e| CheckpointError::State { path: path.to_path_buf(), message: e.to_string() })?;
    Ok(Some(state))
}

/// Removes the checkpoint once its job is done (missing files are fine), and the temporaries
/// of saves that a killed process left half-written beside it.
pub fn remove(path: &Path) -> Result<(), CheckpointError> {
    match std::fs::remove_file(path) {
        Ok(()) => {}
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => {}
        Err(e) => return Err(io_err(path, e)),
    }
    crate::io::atomic::remove_temporaries(path).map_err(|e| io_err(path, e))
}

/// Where and how often [`drive`] checkpoints.
#[derive(Clone, Debug)]
pub struct CheckpointPolicy {
    /// The checkpoint file (HDF5).
    pub path: PathBuf,
    /// Identity of the job (protocol, parameters, kernel version); a checkpoint with another
    /// identity is refused.
    pub identity: String,
    /// Minimum wall time between saves.
    pub interval: Duration,
}

/// Failures of a checkpointed run.
#[derive(Debug, Error)]
pub enum DriveError {
    /// The protocol failed.
    #[error(transparent)]
    Protocol(#[from] ProtocolError),
    /// Reading or writing its checkpoint failed.
    #[error(transparent)]
    Checkpoint(#[from] CheckpointError),
}

/// One run's checkpoint as the drive loop uses it: its file, identity and interval, and for
/// an engine job its key (saved with the state and checked on resume).
#[derive(Clone, Copy, Debug)]
pub struct Checkpoint<'a> {
    /// Where and how often.
    pub policy: &'a CheckpointPolicy,
    /// The engine job's key (`None`: a standalone run).
    pub key: Option<&'a str>,
}

impl Checkpoint<'_> {
    /// The saved state, under the one policy for a checkpoint that cannot be resumed (module
    /// documentation): `Ok(None)` when there is none or it was discarded (then `on_discard`
    /// is told why, before the file is deleted); an error for a checkpoint kept (unreadable
    /// by the system, or a standalone run's of another identity) or one that could not be deleted.
    pub fn resume<S: DeserializeOwned>(
        &self,
        on_discard: impl FnOnce(&CheckpointError),
    ) -> Result<Option<S>, CheckpointError> {
        let path = &self.policy.path;
        match load_for_job(path, &self.policy.identity, self.key) {
            Ok(state) => Ok(state),
            Err(e) if self.discards(&e) => {
                on_discard(&e);
                remove(path)?;
                Ok(None)
            }
            Err(e) => Err(e),
        }
    }

    /// Whether the policy discards a checkpoint that failed to load with `e`.
    fn discards(&self, e: &CheckpointError) -> bool {
        match e {
            CheckpointError::Corrupt { .. } | CheckpointError::State { .. } => true,
            CheckpointError::Mismatch { .. } => self.key.is_some(),
            CheckpointError::Io { .. } => false,
        }
    }
}

impl<S: Serialize> Checkpoints<S> for Checkpoint<'_> {
    type Error = DriveError;
    fn interval(&self) -> Duration {
        self.policy.interval
    }
    fn save(&mut self, state: &S) -> Result<(), DriveError> {
        Ok(save_for_job(&self.policy.path, &self.policy.identity, self.key, state)?)
    }
}

/// Runs a state machine to completion with checkpoints (the standalone commands): resumes from
/// `policy`'s checkpoint when one exists (under the one policy; a discarded one is told to
/// `progress`), drives it ([`protocol::drive`]) saving at most every `policy.interval`, and
/// removes the checkpoint when the run finishes.
pub fn run_resumable<S: StateMachine>(
    initial: impl FnOnce() -> S,
    policy: &CheckpointPolicy,
    progress: &mut dyn ProgressSink,
) -> Result<S::Output, DriveError> {
    let mut checkpoint = Checkpoint { policy, key: None };
    let mut discarded = None;
    let resumed = checkpoint.resume::<S>(|e| discarded = Some(discard_line(e, "the run")))?;
    if let Some(line) = discarded {
        progress.log(&line);
    }
    let state = resumed.unwrap_or_else(initial);
    match protocol::drive(state, Control::NONE, &mut checkpoint, progress)? {
        Driven::Done(output) => {
            remove(&policy.path)?;
            Ok(output)
        }
        Driven::Stopped | Driven::Aborted => unreachable!("a drive without control runs to its end"),
    }
}

/// The line that says a checkpoint was discarded under the policy (`run`: what starts over).
fn discard_line(e: &CheckpointError, run: &str) -> String {
    format!("warning: discarding corrupt checkpoint: {e}; restarting {run} from its start")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[derive(Serialize, serde::Deserialize, PartialEq, Debug)]
    struct S {
        x: Vec<f64>,
        phase: String,
    }

    #[test]
    fn round_trip_is_bitwise_and_identity_is_checked() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("c.h5");
        let s = S { x: vec![0.1, 1.0 / 3.0, 1e-300, -2.5e-17, f64::MIN_POSITIVE], phase: "a".into() };
        save(&p, "job-1", &s).unwrap();
        let back: S = load(&p, "job-1").unwrap().unwrap();
        assert_eq!(back, s);
        for (a, b) in back.x.iter().zip(&s.x) {
            assert_eq!(a.to_bits(), b.to_bits());
        }
        assert!(matches!(load::<S>(&p, "job-2"), Err(CheckpointError::Mismatch { .. })));
        save_for_job(&p, "job-1", Some("k1"), &s).unwrap();
        assert_eq!(load_for_job::<S>(&p, "job-1", Some("k1")).unwrap().unwrap(), s);
        assert!(matches!(load_for_job::<S>(&p, "job-1", Some("k2")), Err(CheckpointError::Mismatch { .. })));
        assert!(load::<S>(&dir.path().join("none.h5"), "job-1").unwrap().is_none());
        // a save killed between its temporary and the rename leaves `.c.h5.tmp-…`
        std::fs::write(dir.path().join(".c.h5.tmp-999999-7"), b"half").unwrap();
        std::fs::write(dir.path().join(".other.h5.tmp-999999-7"), b"not ours").unwrap();
        remove(&p).unwrap();
        assert!(!p.exists());
        std::fs::remove_file(dir.path().join(".other.h5.tmp-999999-7")).expect("another file's temporary is kept");
        assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 0, "no temporary left");
    }
}
