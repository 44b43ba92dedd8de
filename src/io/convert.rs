//! Conversions between the files that hold configurations: packing files ([`super::packing`]),
//! LAMMPS data files ([`super::lammps`]), extended XYZ files ([`super::xyz`]), and the
//! configurations of result files ([`super::results`], read only). Formats come from the file
//! extension (`.h5`/`.hdf5`, `.data`/`.lmp`, `.xyz`/`.extxyz`) or are named. What the formats
//! share is a [`Frame`]: positions, diameters, box `L`, strain `γ` and the [`Metadata`] of a
//! packing file (`α`, `ε`, `φJ`, `Δφ`, seed); observables are recomputed when a packing file is
//! written. docs/packing-format.md, "Other formats", states the conventions.

use std::fmt;
use std::path::{Path, PathBuf};

use thiserror::Error;

use super::packing::{read_packing, write_packing, PackingError, PackingFile, ParameterValue};
use super::results::{read_results, ResultFileError};
use super::text::{Frame, Metadata, TextFileError};
use super::{lammps, xyz};

/// A file format of configurations.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Format {
    /// The HDF5 packing file (`.h5`, `.hdf5`).
    Packing,
    /// A LAMMPS data file, `atom_style sphere` (`.data`, `.lmp`).
    Lammps,
    /// Extended XYZ (`.xyz`, `.extxyz`).
    Xyz,
    /// The configurations of an HDF5 result file (read only; `.h5` files that are no packing).
    Results,
}

impl Format {
    /// Every format, by the name `--from`/`--to` take.
    pub const NAMES: [(&'static str, Format); 4] =
        [("packing", Format::Packing), ("lammps", Format::Lammps), ("xyz", Format::Xyz), ("results", Format::Results)];

    /// The format a file's extension names (case-insensitive); `.h5` is a packing file.
    pub fn of_extension(path: &Path) -> Option<Format> {
        let ext = path.extension()?.to_str()?.to_ascii_lowercase();
        match ext.as_str() {
            "h5" | "hdf5" => Some(Format::Packing),
            "data" | "lmp" => Some(Format::Lammps),
            "xyz" | "extxyz" => Some(Format::Xyz),
            _ => None,
        }
    }

    /// The format of a name (`packing`, `lammps`, `xyz`, `results`).
    pub fn of_name(name: &str) -> Option<Format> {
        Self::NAMES.iter().find(|(n, _)| *n == name).map(|(_, f)| *f)
    }
}

impl fmt::Display for Format {
    fn fmt(&self, f: &mut fmt::Formatter) -> fmt::Result {
        let name = Self::NAMES.iter().find(|(_, g)| g == self).map_or("?", |(n, _)| n);
        f.write_str(name)
    }
}

/// Why a conversion failed: one line naming the file and what is wrong.
#[derive(Debug, Error)]
pub enum ConvertError {
    /// A packing file could not be read or written.
    #[error(transparent)]
    Packing(#[from] PackingError),
    /// A text file could not be read or written.
    #[error(transparent)]
    Text(#[from] TextFileError),
    /// A result file could not be read.
    #[error(transparent)]
    Results(#[from] ResultFileError),
    /// Neither the extension nor a flag says the format.
    #[error("{}: cannot tell the format from the extension (.h5, .data, .lmp, .xyz, .extxyz); give {flag}", .path.display())]
    UnknownFormat {
        /// The file.
        path: PathBuf,
        /// `--from` or `--to`.
        flag: &'static str,
    },
    /// The output exists and may not be replaced.
    #[error("{}: exists (give --force to replace it)", .path.display())]
    Exists {
        /// The output.
        path: PathBuf,
    },
    /// The input does not have what the output needs (one configuration, `α`, …).
    #[error("{}: {message}", .path.display())]
    Input {
        /// The input.
        path: PathBuf,
        /// What is missing or ambiguous.
        message: String,
    },
}

/// What to convert.
#[derive(Clone, Debug, Default)]
pub struct Request {
    /// The input file.
    pub input: PathBuf,
    /// The output file.
    pub output: PathBuf,
    /// The input's format (`None`: from its extension).
    pub from: Option<Format>,
    /// The output's format (`None`: from its extension).
    pub to: Option<Format>,
    /// The one configuration to take from an input of several (its name: a result file's
    /// configuration, an XYZ frame's `frame=`; or its 0-based index).
    pub frame: Option<String>,
    /// Metadata that replaces the input's (flags `--alpha`, `--epsilon`, `--phi-j`, `--dphi`,
    /// `--seed`).
    pub overrides: Metadata,
    /// Replace an existing output.
    pub force: bool,
}

/// What a conversion wrote.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct Report {
    /// Input format.
    pub from: String,
    /// Output format.
    pub to: String,
    /// Frames written, in order.
    pub frames: Vec<FrameSummary>,
}

/// One frame written.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct FrameSummary {
    /// Its name (empty for an unnamed one).
    pub name: String,
    /// Its number of particles.
    pub n: usize,
}

/// The frames of `path` read as `format` (`Packing`: a packing file, or the configurations of
/// a result file where it is none); returns the format read.
pub fn read_frames(path: &Path, format: Format) -> Result<(Format, Vec<Frame>), ConvertError> {
    match format {
        Format::Packing => match read_packing(path) {
            Ok(p) => Ok((Format::Packing, vec![Frame::from_packing(&p)])),
            Err(packing_error) => match read_result_frames(path) {
                // an HDF5 file that is no packing but a result file with configurations
                Ok(frames) if !frames.is_empty() => Ok((Format::Results, frames)),
                _ => Err(packing_error.into()),
            },
        },
        Format::Results => Ok((Format::Results, read_result_frames(path)?)),
        Format::Lammps => Ok((Format::Lammps, vec![lammps::read_lammps(path)?])),
        Format::Xyz => Ok((Format::Xyz, xyz::read_xyz(path)?)),
    }
}

/// The configurations of a result file, one frame each, named, in name order; `α`, `ε`, `φJ`
/// and `Δφ` from its attributes where it has them.
fn read_result_frames(path: &Path) -> Result<Vec<Frame>, ResultFileError> {
    let r = read_results(path)?;
    let number = |k: &str| match r.attributes.get(k) {
        Some(ParameterValue::Number(x)) if x.is_finite() => Some(*x),
        _ => None,
    };
    let metadata = Metadata {
        alpha: number("alpha"),
        epsilon: number("epsilon"),
        phi_j: number("phi_j"),
        dphi: number("dphi"),
        seed: r.provenance.as_ref().filter(|p| !p.job_key.is_empty()).map(|p| p.seed),
    };
    Ok(r.configurations
        .iter()
        .map(|(name, c)| Frame { configuration: c.clone(), name: Some(name.clone()), metadata: metadata.clone() })
        .collect())
}

/// The frame `wanted` names (a name or an index), or the only frame.
fn pick(path: &Path, frames: Vec<Frame>, wanted: Option<&str>) -> Result<Frame, ConvertError> {
    let names =
        || frames.iter().enumerate().map(|(i, f)| f.name.clone().unwrap_or_else(|| i.to_string())).collect::<Vec<_>>();
    let input = |message: String| ConvertError::Input { path: path.to_path_buf(), message };
    match wanted {
        None if frames.len() == 1 => Ok(frames.into_iter().next().expect("one frame")),
        None => Err(input(format!(
            "holds {} configurations ({}); give --frame NAME to take one",
            frames.len(),
            names().join(", ")
        ))),
        Some(w) => {
            let by_name = frames.iter().position(|f| f.name.as_deref() == Some(w));
            let at = by_name.or_else(|| w.parse::<usize>().ok().filter(|&i| i < frames.len()));
            match at {
                Some(i) => Ok(frames.into_iter().nth(i).expect("index in range")),
                None => Err(input(format!("has no configuration {w:?} (it has: {})", names().join(", ")))),
            }
        }
    }
}

/// The packing file of the one configuration of `path` (any format; see [`read_frames`]),
/// with `overrides` over its metadata: what a campaign's `packings` and `convert` to `.h5` read.
pub fn read_packing_any(
    path: &Path,
    format: Option<Format>,
    overrides: &Metadata,
) -> Result<PackingFile, ConvertError> {
    let format = format
        .or_else(|| Format::of_extension(path))
        .ok_or_else(|| ConvertError::UnknownFormat { path: path.to_path_buf(), flag: "the format" })?;
    let (read, frames) = read_frames(path, format)?;
    if read == Format::Packing && *overrides == Metadata::default() {
        // the packing file as it is, parameters and stored observables kept
        return Ok(read_packing(path)?);
    }
    let frame = pick(path, frames, None)?;
    let source = path.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
    frame.to_packing(overrides, &source).map_err(|message| ConvertError::Input { path: path.to_path_buf(), message })
}

/// Converts `request.input` into `request.output`: a packing, LAMMPS or extended XYZ file
/// from any of them or from a result file's configurations (every configuration into one
/// XYZ file, one frame each; one, `--frame`, into the others). Refuses an existing output
/// unless `force`; writes atomically.
pub fn convert(request: &Request) -> Result<Report, ConvertError> {
    let (input, output) = (&request.input, &request.output);
    let from = request
        .from
        .or_else(|| Format::of_extension(input))
        .ok_or_else(|| ConvertError::UnknownFormat { path: input.clone(), flag: "--from" })?;
    let to = request
        .to
        .or_else(|| Format::of_extension(output))
        .ok_or_else(|| ConvertError::UnknownFormat { path: output.clone(), flag: "--to" })?;
    if to == Format::Results {
        return Err(ConvertError::Input {
            path: output.clone(),
            message: "result files are written by the protocols, not by convert (--to packing, lammps or xyz)".into(),
        });
    }
    if !request.force && std::fs::symlink_metadata(output).is_ok() {
        return Err(ConvertError::Exists { path: output.clone() });
    }
    let (read, mut frames) = read_frames(input, from)?;
    if to != Format::Xyz || request.frame.is_some() {
        frames = vec![pick(input, frames, request.frame.as_deref())?];
    }
    for f in frames.iter_mut() {
        f.metadata = f.metadata.overridden_by(&request.overrides);
    }
    match to {
        Format::Packing => {
            let packing = if read == Format::Packing && request.overrides == Metadata::default() {
                read_packing(input)?
            } else {
                let source = input.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
                frames[0]
                    .to_packing(&Metadata::default(), &source)
                    .map_err(|message| ConvertError::Input { path: input.clone(), message })?
            };
            write_packing(output, &packing)?;
        }
        Format::Lammps => lammps::write_lammps(output, &frames[0])?,
        Format::Xyz => xyz::write_xyz(output, &frames)?,
        // refused above, before anything was read
        Format::Results => {}
    }
    Ok(Report {
        from: read.to_string(),
        to: to.to_string(),
        frames: frames
            .iter()
            .map(|f| FrameSummary { name: f.name.clone().unwrap_or_default(), n: f.configuration.len() })
            .collect(),
    })
}

/// The content hash of a packing (hex SHA-256): of what determines every measurement on it,
/// the positions, diameters, box side `L`, strain `γ` and the potential's `α` and `ε`, as
/// the bits of their f64s in a fixed order. The same configuration read from any format has
/// the same hash; metadata (`φJ`, `Δφ`, seed, parameters) and stored observables do not enter.
pub fn content_hash(p: &PackingFile) -> String {
    use sha2::{Digest, Sha256};
    let cfg = &p.configuration;
    let mut h = Sha256::new();
    h.update(b"jamrheo-packing-v1\0");
    h.update((cfg.len() as u64).to_le_bytes());
    for x in [cfg.cell.length(), cfg.cell.strain(), p.potential.alpha, p.potential.epsilon] {
        h.update(x.to_bits().to_le_bytes());
    }
    for (q, d) in cfg.positions.iter().zip(&cfg.diameters) {
        h.update(q[0].to_bits().to_le_bytes());
        h.update(q[1].to_bits().to_le_bytes());
        h.update(d.to_bits().to_le_bytes());
    }
    hex::encode(h.finalize())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::kernel::{Configuration, LeesEdwardsBox, SoftSpherePotential};

    fn packing() -> PackingFile {
        PackingFile {
            configuration: Configuration::new(
                vec![[0.5, 0.25], [2.0, 1.5], [3.5, 4.0]],
                vec![1.0, 1.4, 1.0],
                LeesEdwardsBox::new(4.5, 0.1),
            ),
            potential: SoftSpherePotential::default(),
            phi_j: None,
            dphi: None,
            seed: None,
            observables: None,
            parameters: Default::default(),
        }
    }

    #[test]
    fn the_content_hash_follows_the_configuration_not_the_format_or_labels() {
        let p = packing();
        let h = content_hash(&p);
        assert_eq!(h.len(), 64);
        let dir = tempfile::tempdir().unwrap();
        let data = dir.path().join("p.data");
        lammps::write_lammps(&data, &Frame::from_packing(&p)).unwrap();
        let q = read_packing_any(&data, None, &Metadata { seed: Some(3), ..Metadata::default() }).unwrap();
        assert_eq!(content_hash(&q), h, "the same configuration from a LAMMPS file, a seed added");
        let mut moved = p.clone();
        moved.configuration.positions[2][0] = f64::from_bits(3.5f64.to_bits() + 1);
        assert_ne!(content_hash(&moved), h, "one ulp of one coordinate");
        let mut hertz = p.clone();
        hertz.potential.alpha = 2.5;
        assert_ne!(content_hash(&hertz), h);
        let mut sheared = p;
        sheared.configuration.cell = LeesEdwardsBox::new(4.5, 1.1);
        assert_ne!(content_hash(&sheared), h, "the same box geometry, another strain history");
    }
}
