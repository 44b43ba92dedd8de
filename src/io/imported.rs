//! The files of imported packings (a campaign's `[packings]`, `crate::protocol::import`): the
//! staged copy of a user's packing in the data directory, `packings/<content hash>.h5` (a
//! packing file, docs/packing-format.md), written when the campaign is submitted so no job
//! depends on the user's file staying in place; and the import job's file role ([`Record`]):
//! its input is the staged file, its result a packing file like a `packing` job's.

use super::convert::content_hash;
use super::packing::{read_packing, write_packing, PackingError, PackingFile, ParameterValue};
use super::records::{packing_parameters, Output, Record, RecordError, Recorded};
use super::results::Provenance;
use crate::kernel::Interaction;
use crate::protocol::import::{Import, ImportParameters, ImportedPacking};
use crate::protocol::Protocol;
use std::path::{Path, PathBuf};

/// The folder of staged packings in a data directory.
pub const STAGED_DIR: &str = "packings";

/// Where the packing of content hash `hash` is staged in data directory `data`.
pub fn staged_path(data: &Path, hash: &str) -> PathBuf {
    data.join(STAGED_DIR).join(format!("{hash}.h5"))
}

/// Stages `packing` in `data` (atomically; kept where a file of its hash is already staged
/// and holds it); returns its path.
pub fn stage(data: &Path, packing: &PackingFile) -> Result<PathBuf, PackingError> {
    let hash = content_hash(packing);
    let path = staged_path(data, &hash);
    if read_packing(&path).is_ok_and(|p| content_hash(&p) == hash) {
        return Ok(path);
    }
    if let Some(dir) = path.parent() {
        std::fs::create_dir_all(dir).map_err(|e| PackingError {
            path: dir.to_path_buf(),
            kind: super::packing::PackingErrorKind::Io {
                context: "creating the folder".into(),
                message: e.to_string(),
            },
        })?;
    }
    write_packing(&path, packing)?;
    Ok(path)
}

impl Record for Import {
    /// The staged packing, with the hash of what it holds (the job checks it is its own).
    fn read_input(input: Option<&Path>) -> Result<ImportedPacking, RecordError> {
        let path = input.ok_or_else(|| RecordError::Input("no staged packing".into()))?;
        let p = read_packing(path)
            .map_err(|e| RecordError::Input(format!("staged {e} (submitting the campaign again stages it)")))?;
        Ok(ImportedPacking {
            content_hash: content_hash(&p),
            configuration: p.configuration,
            potential: p.potential,
            phi_j: p.phi_j,
            dphi: p.dphi,
            seed: p.seed,
        })
    }

    fn staged(data: &Path, parameters: &ImportParameters) -> Option<PathBuf> {
        Some(staged_path(data, &parameters.content_hash))
    }

    fn record(p: &Output<Import>, provenance: Provenance) -> Result<Recorded, RecordError> {
        let mut parameters = packing_parameters(Import::NAME, provenance);
        parameters.insert("content_hash".to_string(), ParameterValue::Text(p.content_hash.clone()));
        Ok(Recorded::Packing(PackingFile {
            configuration: p.configuration.clone(),
            potential: p.potential,
            phi_j: p.phi_j,
            dphi: p.dphi,
            seed: p.seed,
            observables: Some(Interaction::new(p.potential).observables(&p.configuration)),
            parameters,
        }))
    }
}
