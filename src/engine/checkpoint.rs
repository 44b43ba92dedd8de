//! Checkpoints: the complete state of a protocol's state machine in an HDF5 file, written
//! atomically (temporary file + rename), so an interrupted run resumes exactly.
//!
//! Layout (HDF5): dataset `state` (u8, the state serialised as JSON with round-trip-exact
//! floats, so every f64 comes back bitwise), dataset `identity` (u8, UTF-8: what the state
//! belongs to — protocol name, parameters and kernel version — compared on load, so a
//! checkpoint is never resumed into a different job), attribute `format_version` = 1.

use crate::io::atomic::replace_atomically;
use serde::de::DeserializeOwned;
use serde::Serialize;
use std::path::{Path, PathBuf};
use thiserror::Error;

/// Version of the checkpoint layout.
pub const CHECKPOINT_FORMAT_VERSION: i64 = 1;

/// Failures reading or writing a checkpoint.
#[derive(Debug, Error)]
pub enum CheckpointError {
    /// HDF5 failed.
    #[error("checkpoint {path}: {message}")]
    Io { path: PathBuf, message: String },
    /// The checkpoint belongs to another job.
    #[error("checkpoint {path} belongs to another job ({found}); remove it or choose another output")]
    Mismatch { path: PathBuf, found: String },
    /// The state could not be (de)serialised.
    #[error("checkpoint {path}: state is unreadable: {message}")]
    State { path: PathBuf, message: String },
}

fn io_err(path: &Path, e: impl std::fmt::Display) -> CheckpointError {
    CheckpointError::Io { path: path.to_path_buf(), message: e.to_string() }
}

/// Writes `state` for `identity` to `path` atomically.
pub fn save<S: Serialize>(path: &Path, identity: &str, state: &S) -> Result<(), CheckpointError> {
    let json = serde_json::to_vec(state)
        .map_err(|e| CheckpointError::State { path: path.to_path_buf(), message: e.to_string() })?;
    replace_atomically(path, |tmp| -> hdf5::Result<()> {
        let file = hdf5::File::create(tmp)?;
        file.new_attr::<i64>().create("format_version")?.write_scalar(&CHECKPOINT_FORMAT_VERSION)?;
        file.new_dataset_builder().with_data(&json[..]).create("state")?;
        file.new_dataset_builder().with_data(identity.as_bytes()).create("identity")?;
        file.flush()?;
        file.close()
    })
    .map_err(|message| CheckpointError::Io { path: path.to_path_buf(), message })
}

/// Reads the state saved for `identity`; `Ok(None)` when there is no checkpoint at `path`.
pub fn load<S: DeserializeOwned>(path: &Path, identity: &str) -> Result<Option<S>, CheckpointError> {
    if !path.exists() {
        return Ok(None);
    }
    let file = hdf5::File::open(path).map_err(|e| io_err(path, e))?;
    let read = |name: &str| -> Result<Vec<u8>, CheckpointError> {
        file.dataset(name).and_then(|d| d.read_raw::<u8>()).map_err(|e| io_err(path, e))
    };
    let found = String::from_utf8_lossy(&read("identity")?).into_owned();
    if found != identity {
        return Err(CheckpointError::Mismatch { path: path.to_path_buf(), found });
    }
    let state = serde_json::from_slice(&read("state")?)
        .map_err(|e| CheckpointError::State { path: path.to_path_buf(), message: e.to_string() })?;
    Ok(Some(state))
}

/// Removes the checkpoint once its job is done (missing files are fine).
pub fn remove(path: &Path) -> Result<(), CheckpointError> {
    match std::fs::remove_file(path) {
        Ok(()) => Ok(()),
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => Ok(()),
        Err(e) => Err(io_err(path, e)),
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
        assert!(load::<S>(&dir.path().join("none.h5"), "job-1").unwrap().is_none());
        remove(&p).unwrap();
        assert!(!p.exists());
        assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 0, "no temporary left");
    }
}
