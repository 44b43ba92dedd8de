//! Recorded result files, checked: `jamrheo verify [--campaign C] [--repair]` and the checks
//! of `shard merge`.
//!
//! A succeeded job's file is sound when it is a regular file (no symbolic link, FIFO, device
//! or directory) that opens whole — every dataset read back (a packing file through
//! [`read_packing`], a result file through [`read_results`]) — and whose `job_key` attribute
//! is the job's key. A damaged one (truncated, overwritten, removed, another job's) is found
//! here, not by the analysis that would average over it; [`verify`] lists them, and
//! `Store::requeue_damaged` returns them and every job that used them (transitively) to
//! pending, so `jamrheo work` computes them again.

use super::store::{JobListing, JobState, Store, StoreError};
use crate::io::{read_packing, read_results, ParameterValue};
use crate::protocol::{import::Import, prepare::Packing, Protocol};
use std::collections::HashSet;
use std::path::Path;

/// Why the result file `path` of job `key` (of kind `kind`, its protocol's name) is not sound,
/// or `Ok`. Never opens anything but a regular file (a FIFO would block).
pub fn check_result_file(path: &Path, kind: &str, key: &str) -> Result<(), String> {
    let meta = std::fs::symlink_metadata(path).map_err(|e| crate::io::one_line(&e.to_string()))?;
    if !meta.file_type().is_file() {
        return Err("not a regular file (a symbolic link, FIFO, device or directory)".into());
    }
    // the packings' and the imports' results are packing files
    let found = if kind == Packing::NAME || kind == Import::NAME {
        let p = read_packing(path).map_err(|e| format!("unreadable: {}", crate::io::one_line(&e.to_string())))?;
        match p.parameters.get("job_key") {
            Some(ParameterValue::Text(k)) => k.clone(),
            _ => return Err("no job_key attribute".into()),
        }
    } else {
        let r = read_results(path).map_err(|e| format!("unreadable: {}", crate::io::one_line(&e.to_string())))?;
        match r.provenance {
            Some(p) => p.job_key,
            None => return Err("no job_key attribute".into()),
        }
    };
    if found != key {
        return Err(format!("it is the file of job {}", &found[..12.min(found.len())]));
    }
    Ok(())
}

/// A succeeded job whose recorded file is not sound.
#[derive(Clone, Debug, serde::Serialize)]
pub struct Damaged {
    pub key: String,
    pub kind: String,
    /// The recorded result path (relative to the data directory), if any.
    pub result_path: Option<String>,
    /// What is wrong with it.
    pub why: String,
}

/// What [`verify`] found.
#[derive(Clone, Debug, serde::Serialize)]
pub struct Verification {
    /// Succeeded jobs whose files were checked.
    pub checked: usize,
    /// Those whose files are damaged.
    pub damaged: Vec<Damaged>,
}

/// Checks the recorded file of every succeeded job (of `campaign`, with the inputs it shares,
/// or of the whole store) in `data_dir`.
pub async fn verify(store: &Store, data_dir: &Path, campaign: Option<&str>) -> Result<Verification, StoreError> {
    let wanted: Option<HashSet<String>> = match campaign {
        Some(c) => Some(store.campaign_export(c).await?.into_iter().map(|j| j.key).collect()),
        None => None,
    };
    let mut v = Verification { checked: 0, damaged: Vec::new() };
    for JobListing { key, kind, state, result_path: path, .. } in store.jobs().await? {
        let kind = kind.as_str().to_string();
        if state != JobState::Succeeded || wanted.as_ref().is_some_and(|w| !w.contains(&key)) {
            continue;
        }
        v.checked += 1;
        let why = match &path {
            None => Err("no result file recorded".to_string()),
            Some(rel) => check_result_file(&data_dir.join(rel), &kind, &key),
        };
        if let Err(why) = why {
            v.damaged.push(Damaged { key, kind, result_path: path, why });
        }
    }
    Ok(v)
}
