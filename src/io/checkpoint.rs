//! Checkpoints: the complete state of a protocol's state machine in an HDF5 file, written
//! atomically (temporary file + rename), so an interrupted run resumes exactly.
//!
//! Layout (HDF5): dataset `state` (u8, the state serialised as JSON with round-trip-exact
//! floats, so every f64 comes back bitwise), dataset `identity` (u8, UTF-8: what the state
//! belongs to — protocol name, parameters and kernel version — compared on load, so a
//! checkpoint is never resumed into a different job), attribute `format_version` = 2.
//! Since version 2 also: dataset `checksum` (u8, hex SHA-256 of the `state` bytes) and, for
//! engine jobs, dataset `job_key` (u8, the job's key). A checkpoint whose checksum or key does
//! not match is [`CheckpointError::Corrupt`] / [`CheckpointError::Mismatch`]; the engine logs
//! it, deletes it and restarts the job from its start. Version-1 files (no checksum) still load.
//!
//! [`drive`] runs a protocol's state machine with checkpoints (the standalone commands use it;
//! the engine's worker has its own loop, which also obeys stop and abort flags).

use crate::io::atomic::replace_atomically;
use crate::protocol::{Advance, ProgressSink, ProtocolError, StateMachine};
use serde::de::DeserializeOwned;
use serde::Serialize;
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};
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
    sha2::Sha256::digest(bytes).iter().map(|b| format!("{b:02x}")).collect()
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

/// Runs a state machine to completion, resuming from `policy`'s checkpoint when one exists and
/// saving at most every `policy.interval`; the checkpoint is removed when the run finishes.
pub fn drive<S: StateMachine>(
    initial: impl FnOnce() -> S,
    policy: &CheckpointPolicy,
    progress: &mut dyn ProgressSink,
) -> Result<S::Output, DriveError> {
    let mut state = load::<S>(&policy.path, &policy.identity)?.unwrap_or_else(initial);
    let mut last_save = Instant::now();
    loop {
        let step = state.advance()?;
        let (done, total) = state.progress();
        progress.report(done, total, &state.describe());
        match step {
            Advance::Done(output) => {
                remove(&policy.path)?;
                return Ok(output);
            }
            Advance::Continue if last_save.elapsed() >= policy.interval => {
                save(&policy.path, &policy.identity, &state)?;
                last_save = Instant::now();
            }
            Advance::Continue => {}
        }
    }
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
