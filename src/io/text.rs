//! What the text formats of configurations share ([`super::lammps`], [`super::xyz`]): the
//! [`Frame`] they read and write (one configuration with the metadata a text file can carry),
//! its conversion to and from a [`PackingFile`], the one-line [`TextFileError`], numbers in
//! their shortest round-trip form, and the `key=value` words of a comment line.
//!
//! Metadata travels as `key=value` words: `shear_strain` (the accumulated strain `γ`, whose
//! history the tilt alone does not keep), `alpha`, `epsilon`, `phi_j`, `dphi`, `seed` and, in a
//! file of several frames, `frame` (the configuration's name in its result file).

use std::path::{Path, PathBuf};

use thiserror::Error;

use super::packing::{PackingFile, ParameterValue};
use crate::kernel::{Configuration, Interaction, SoftSpherePotential};

/// Metadata key of the accumulated shear strain `γ`.
pub const SHEAR_STRAIN: &str = "shear_strain";
/// Metadata key of the pair-potential exponent `α`.
pub const ALPHA: &str = "alpha";
/// Metadata key of the energy scale `ε`.
pub const EPSILON: &str = "epsilon";
/// Metadata key of the jamming packing fraction `φJ`.
pub const PHI_J: &str = "phi_j";
/// Metadata key of the offset `Δφ = φ − φJ`.
pub const DPHI: &str = "dphi";
/// Metadata key of the seed of the random initial configuration.
pub const SEED: &str = "seed";
/// Metadata key of a frame's name (a configuration of a result file).
pub const FRAME: &str = "frame";

/// What a text file may say about a configuration beyond positions, diameters and box: each
/// `None` where the file does not say it.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Metadata {
    /// Pair-potential exponent `α`.
    pub alpha: Option<f64>,
    /// Energy scale `ε`.
    pub epsilon: Option<f64>,
    /// Jamming packing fraction `φJ`.
    pub phi_j: Option<f64>,
    /// Offset `Δφ = φ − φJ`.
    pub dphi: Option<f64>,
    /// Seed of the random initial configuration.
    pub seed: Option<u64>,
}

impl Metadata {
    /// `self` with every field that `other` has replaced by `other`'s (flags over the file).
    pub fn overridden_by(&self, other: &Metadata) -> Metadata {
        Metadata {
            alpha: other.alpha.or(self.alpha),
            epsilon: other.epsilon.or(self.epsilon),
            phi_j: other.phi_j.or(self.phi_j),
            dphi: other.dphi.or(self.dphi),
            seed: other.seed.or(self.seed),
        }
    }

    /// The `key=value` words of the fields present, in a fixed order.
    pub fn words(&self) -> Vec<(&'static str, String)> {
        let mut out = Vec::new();
        let mut real = |key, v: Option<f64>| {
            if let Some(v) = v {
                out.push((key, number(v)));
            }
        };
        real(ALPHA, self.alpha);
        real(EPSILON, self.epsilon);
        real(PHI_J, self.phi_j);
        real(DPHI, self.dphi);
        if let Some(s) = self.seed {
            out.push((SEED, s.to_string()));
        }
        out
    }
}

/// One configuration as a text format holds it: positions, diameters, box (side `L` and strain
/// `γ`), its name in a file of several, and its [`Metadata`].
#[derive(Clone, Debug, PartialEq)]
pub struct Frame {
    /// Positions (wrapped into `[0, L)²`), diameters and the Lees-Edwards box.
    pub configuration: Configuration,
    /// The configuration's name (`final`, `relaxed`, …), where it has one.
    pub name: Option<String>,
    /// Potential and jamming metadata.
    pub metadata: Metadata,
}

impl Frame {
    /// The frame of a packing file: its configuration, potential, `φJ`, `Δφ` and seed.
    pub fn from_packing(p: &PackingFile) -> Frame {
        Frame {
            configuration: p.configuration.clone(),
            name: None,
            metadata: Metadata {
                alpha: Some(p.potential.alpha),
                epsilon: Some(p.potential.epsilon),
                phi_j: p.phi_j,
                dphi: p.dphi,
                seed: p.seed,
            },
        }
    }

    /// The packing file of this frame: the potential from the metadata (the file's, or
    /// `overrides`' where given), the observables recomputed with it, the parameter
    /// `converted_from` = `source`. `Err` names the metadata a packing file needs and the
    /// frame lacks (`alpha`, `epsilon`).
    pub fn to_packing(&self, overrides: &Metadata, source: &str) -> Result<PackingFile, String> {
        let m = self.metadata.overridden_by(overrides);
        let missing: Vec<&str> =
            [(ALPHA, m.alpha.is_none()), (EPSILON, m.epsilon.is_none())].iter().filter(|x| x.1).map(|x| x.0).collect();
        if !missing.is_empty() {
            return Err(format!(
                "a packing file needs {} and the input does not say {} (give --{})",
                missing.join(" and "),
                if missing.len() == 1 { "it" } else { "them" },
                missing.join(" and --")
            ));
        }
        let potential = SoftSpherePotential { alpha: m.alpha.unwrap_or(2.0), epsilon: m.epsilon.unwrap_or(1.0) };
        let mut parameters = std::collections::BTreeMap::new();
        parameters.insert("converted_from".to_string(), ParameterValue::Text(source.to_string()));
        // the observables of a configuration the potential accepts; a refused potential is
        // reported by the packing writer, which checks it before anything else
        let observables = (potential.alpha.is_finite()
            && potential.alpha > 1.0
            && potential.epsilon.is_finite()
            && potential.epsilon > 0.0)
            .then(|| Interaction::new(potential).observables(&self.configuration));
        Ok(PackingFile {
            configuration: self.configuration.clone(),
            potential,
            phi_j: m.phi_j,
            dphi: m.dphi,
            seed: m.seed,
            observables,
            parameters,
        })
    }
}

/// Why a text file of configurations could not be read or written. The message is one line:
/// `{format} file {path}: line {n}: {what}` (no line where the whole file is at fault).
#[derive(Clone, Debug, Error, PartialEq)]
#[error("{format} file {}: {}{message}", .path.display(), .line.map(|l| format!("line {l}: ")).unwrap_or_default())]
pub struct TextFileError {
    /// `LAMMPS data` or `extended XYZ`.
    pub format: &'static str,
    /// The file.
    pub path: PathBuf,
    /// The line at fault (1-based), where there is one.
    pub line: Option<usize>,
    /// What is wrong, naming the field.
    pub message: String,
}

/// Builds the errors of one file.
#[derive(Clone, Copy)]
pub(crate) struct Ctx<'a> {
    pub format: &'static str,
    pub path: &'a Path,
}

impl Ctx<'_> {
    /// An error at line `line` (`0`: the whole file).
    pub fn at(&self, line: usize, message: impl Into<String>) -> TextFileError {
        TextFileError {
            format: self.format,
            path: self.path.to_path_buf(),
            line: (line > 0).then_some(line),
            message: message.into(),
        }
    }

    /// A field that is not a finite number.
    pub fn real(&self, line: usize, field: &str, word: &str) -> Result<f64, TextFileError> {
        match word.parse::<f64>() {
            Ok(v) if v.is_finite() => Ok(v),
            _ => Err(self.at(line, format!("{field} = {word:?} is not a finite number"))),
        }
    }

    /// A field that is not an integer.
    pub fn integer<T: std::str::FromStr>(&self, line: usize, field: &str, word: &str) -> Result<T, TextFileError> {
        word.parse::<T>().map_err(|_| self.at(line, format!("{field} = {word:?} is not an integer in range")))
    }

    /// Reads the whole file.
    pub fn read(&self) -> Result<String, TextFileError> {
        std::fs::read_to_string(self.path).map_err(|e| match e.kind() {
            std::io::ErrorKind::NotFound => self.at(0, "no such file"),
            std::io::ErrorKind::InvalidData => self.at(0, "is not UTF-8 text"),
            _ => self.at(0, format!("cannot read: {e}")),
        })
    }

    /// Writes `text` atomically (temporary sibling, sync, rename; [`super::atomic`]).
    pub fn write(&self, text: &str) -> Result<(), TextFileError> {
        super::atomic::replace_atomically(self.path, |tmp| std::fs::write(tmp, text))
            .map_err(|e| self.at(0, format!("cannot write: {e}")))
    }
}

/// `x` in its shortest form that reads back to the same `f64` (Rust's float formatting is
/// round-trip exact), with an exponent only for very small or large magnitudes.
pub fn number(x: f64) -> String {
    format!("{x:?}")
}

/// The `key=value` words of a comment line, in order: a value may be double-quoted (holding
/// spaces; `\"` and `\\` inside), a word without `=` is a key with the value `T`. `Err` names
/// the first malformed word.
pub fn key_values(line: &str) -> Result<Vec<(String, String)>, String> {
    let mut out = Vec::new();
    let mut chars = line.chars().peekable();
    loop {
        while chars.peek().is_some_and(|c| c.is_whitespace()) {
            chars.next();
        }
        if chars.peek().is_none() {
            return Ok(out);
        }
        let mut key = String::new();
        while let Some(&c) = chars.peek() {
            if c == '=' || c.is_whitespace() {
                break;
            }
            key.push(c);
            chars.next();
        }
        if chars.peek() != Some(&'=') {
            out.push((key, "T".to_string()));
            continue;
        }
        chars.next();
        let mut value = String::new();
        if chars.peek() == Some(&'"') {
            chars.next();
            let mut closed = false;
            while let Some(c) = chars.next() {
                match c {
                    '"' => {
                        closed = true;
                        break;
                    }
                    '\\' => value.extend(chars.next()),
                    c => value.push(c),
                }
            }
            if !closed {
                return Err(format!("the value of {key} has no closing quote"));
            }
        } else {
            while let Some(&c) = chars.peek() {
                if c.is_whitespace() {
                    break;
                }
                value.push(c);
                chars.next();
            }
        }
        if key.is_empty() {
            return Err(format!("a value ({value:?}) without a key"));
        }
        out.push((key, value));
    }
}

/// The metadata, strain and frame name among `key=value` words (other keys are ignored); `Err`
/// names the key whose value is malformed.
pub fn metadata_of(words: &[(String, String)]) -> Result<(Metadata, Option<f64>, Option<String>), String> {
    let mut m = Metadata::default();
    let mut strain = None;
    let mut name = None;
    let real = |key: &str, v: &str| -> Result<f64, String> {
        v.parse::<f64>().ok().filter(|x| x.is_finite()).ok_or_else(|| format!("{key} = {v:?} is not a finite number"))
    };
    for (key, value) in words {
        match key.as_str() {
            SHEAR_STRAIN => strain = Some(real(key, value)?),
            ALPHA => m.alpha = Some(real(key, value)?),
            EPSILON => m.epsilon = Some(real(key, value)?),
            PHI_J => m.phi_j = Some(real(key, value)?),
            DPHI => m.dphi = Some(real(key, value)?),
            SEED => {
                m.seed =
                    Some(value.parse::<u64>().map_err(|_| format!("seed = {value:?} is not an integer in [0, 2^64)"))?)
            }
            FRAME => name = Some(value.clone()),
            _ => {}
        }
    }
    Ok((m, strain, name))
}

/// The strain of a box whose upper image is shifted by `tilt` in x: `stated` (the file's
/// `shear_strain`) when its image offset is `tilt` (to 10⁻⁹ L), else `Err`; `tilt / L` when the
/// file states none.
pub fn strain_of_tilt(tilt: f64, length: f64, stated: Option<f64>) -> Result<f64, String> {
    match stated {
        None => Ok(tilt / length),
        Some(g) => {
            let offset = (g - g.round()) * length;
            // equal modulo L: the tilts L/2 and −L/2 are one box
            let d = (offset - tilt) / length;
            if (d - d.round()).abs() <= 1e-9 {
                Ok(g)
            } else {
                Err(format!(
                    "shear_strain = {} has the image offset {} but the tilt is {} (they must agree modulo L = {})",
                    number(g),
                    number(offset),
                    number(tilt),
                    number(length)
                ))
            }
        }
    }
}

/// The size classes of a configuration: the distinct diameters, ascending, and each particle's
/// class (1-based).
pub fn size_classes(diameters: &[f64]) -> (Vec<f64>, Vec<usize>) {
    let mut distinct: Vec<f64> = diameters.to_vec();
    distinct.sort_by(f64::total_cmp);
    distinct.dedup_by(|a, b| a.to_bits() == b.to_bits());
    let class = diameters.iter().map(|d| distinct.binary_search_by(|x| x.total_cmp(d)).map_or(1, |i| i + 1)).collect();
    (distinct, class)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn numbers_read_back_exactly() {
        for x in [0.1, 1.0 / 3.0, 4.5, -0.0, 1e-300, 6.02214076e23, f64::MIN_POSITIVE, 5e-324, 1234.5678901234567] {
            let s = number(x);
            assert_eq!(s.parse::<f64>().unwrap().to_bits(), x.to_bits(), "{s}");
        }
        assert_eq!(number(4.5), "4.5");
    }

    #[test]
    fn comment_words_with_quotes() {
        let w = key_values(r#"Lattice="1 0 0 0 1 0 0 0 1" pbc="T T F" frame=final flag note="a \"b\"""#).unwrap();
        assert_eq!(w[0], ("Lattice".to_string(), "1 0 0 0 1 0 0 0 1".to_string()));
        assert_eq!(w[1], ("pbc".to_string(), "T T F".to_string()));
        assert_eq!(w[2], ("frame".to_string(), "final".to_string()));
        assert_eq!(w[3], ("flag".to_string(), "T".to_string()));
        assert_eq!(w[4], ("note".to_string(), "a \"b\"".to_string()));
        assert!(key_values("x=\"open").unwrap_err().contains("x has no closing quote"));
    }

    #[test]
    fn a_stated_strain_must_match_the_tilt() {
        assert_eq!(strain_of_tilt(0.45, 4.5, None), Ok(0.1));
        assert_eq!(strain_of_tilt(0.45, 4.5, Some(2.1)), Ok(2.1));
        assert_eq!(strain_of_tilt(-2.25, 4.5, Some(0.5)), Ok(0.5), "the tilts ±L/2 are one box");
        let e = strain_of_tilt(0.45, 4.5, Some(0.2)).unwrap_err();
        assert!(e.starts_with("shear_strain = 0.2 has the image offset 0.9"), "{e}");
    }

    #[test]
    fn size_classes_are_ranks_of_distinct_diameters() {
        let (d, c) = size_classes(&[1.4, 1.0, 1.4, 1.0, 1.0]);
        assert_eq!(d, vec![1.0, 1.4]);
        assert_eq!(c, vec![2, 1, 2, 1, 1]);
    }
}
