//! Import: a packing the user brings (a campaign's `[packings]` table) as the root of a
//! campaign's jobs, in place of training (`prepare`) and the offset walk (`packing`).
//!
//! A job's parameters are the packing's content hash (`crate::io::convert::content_hash`: the
//! SHA-256 of positions, diameters, box side `L`, strain `γ`, `α` and `ε`) and its `N`, so the
//! job key follows the configuration alone: an edited file is a new job, the same packing in
//! two campaigns (or two formats) is one. Submitting the campaign stages the packing, as a
//! packing file named by its hash, in the data directory; the job reads that staged file,
//! checks it is the packing its key names (its hash, its `N`, `α` within `1 < α ≤ 10`) and
//! records it as its result, a packing file like a `packing` job's (docs/packing-format.md),
//! which the measurements (aqs, step, oscillatory, and modes through step) start from.
//! `δφ`, `φJ` and the seed are carried over where the file records them (not part of the key).

use super::parameters::{Count, ParameterError, Parameters};
use super::prepare::{packing_scalars, PrepareParameters, ALPHA, PACKING_SCALARS, PARTICLES};
use super::{Advance, Axes, CampaignRole, Cost, Example, GridPoint, Protocol, ProtocolError, StateMachine};
use crate::kernel::{Configuration, SoftSpherePotential};
use serde::{Deserialize, Serialize};

/// The parameters of an import job: which packing, by content.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ImportParameters {
    /// The packing's content hash (64 lower-case hex digits).
    pub content_hash: String,
    /// Its number of particles `N` (the cost model's size; checked against the packing).
    pub n: usize,
}

const PARTICLE_COUNT: Count = PARTICLES;

impl Parameters for ImportParameters {
    fn validate(&self) -> Result<(), ParameterError> {
        let hex =
            self.content_hash.len() == 64 && self.content_hash.bytes().all(|b| matches!(b, b'0'..=b'9' | b'a'..=b'f'));
        if !hex {
            return Err(ParameterError::rule(
                "content_hash",
                format!("{:?}", self.content_hash),
                "64 lower-case hex digits (a SHA-256)",
            ));
        }
        PARTICLE_COUNT.check("n", self.n as u64)?;
        Ok(())
    }
}

/// A packing as the import job reads it from its staged file.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ImportedPacking {
    /// Positions, diameters, box side and strain.
    pub configuration: Configuration,
    /// The pair potential the file names (`α`, `ε`).
    pub potential: SoftSpherePotential,
    /// `φJ`, where the file records it.
    pub phi_j: Option<f64>,
    /// `δφ = φ − φJ`, where the file records it.
    pub dphi: Option<f64>,
    /// The seed, where the file records it.
    pub seed: Option<u64>,
    /// The content hash of the file read (checked against the job's).
    pub content_hash: String,
}

/// The import job's state: its parameters and the packing read (one unit of work: the checks).
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct ImportState {
    /// The job's parameters.
    pub parameters: ImportParameters,
    /// What the staged file holds.
    pub packing: ImportedPacking,
}

impl StateMachine for ImportState {
    type Output = ImportedPacking;
    const NAME: &'static str = "import";

    fn advance(&mut self) -> Result<Advance<ImportedPacking>, ProtocolError> {
        let (p, q) = (&self.parameters, &self.packing);
        if q.content_hash != p.content_hash {
            let e = ParameterError::rule(
                "content_hash",
                q.content_hash.clone(),
                format!("{} (the job's packing)", p.content_hash),
            );
            return Err(e.into());
        }
        if q.configuration.len() != p.n {
            let e =
                ParameterError::rule("n", q.configuration.len().to_string(), format!("{} (the job's packing)", p.n));
            return Err(e.into());
        }
        ALPHA.check("alpha", q.potential.alpha)?;
        Ok(Advance::Done(q.clone()))
    }

    fn progress(&self) -> (u64, u64) {
        (0, 1)
    }
}

/// `[packings]` of a campaign file: the packing files it starts from, relative to the campaign
/// file (any format `jamrheo convert` reads: `.h5`, `.data`/`.lmp`, `.xyz`/`.extxyz`).
#[derive(Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PackingsTable {
    /// The files, in order (a file's index is its jobs' seed).
    pub files: Vec<String>,
}

/// A user's packing as a [`Protocol`]: from its staged file to the packing a measurement
/// starts from.
pub struct Import;

impl Protocol for Import {
    const NAME: &'static str = "import";
    const REVISION: u32 = 1;
    const INPUT: Option<&'static str> = None;
    const SUMMARY: &'static str = "a packing file of the user's, checked and staged as a measurement's input";
    const SERIES: &'static [super::Series] = &[];
    const SCALARS: &'static [&'static str] = PACKING_SCALARS;
    type Parameters = ImportParameters;
    type Input = ImportedPacking;
    type Machine = ImportState;

    fn start(parameters: ImportParameters, packing: ImportedPacking) -> ImportState {
        ImportState { parameters, packing }
    }

    fn scalars(p: &ImportedPacking) -> Vec<(&'static str, f64)> {
        packing_scalars(p.potential, &p.configuration)
    }
}

impl CampaignRole for Import {
    const TABLE: &'static str = "packings";
    const DEFAULTS: &'static str = "the user's packing files the campaign starts from (1 … 100000), in place of n, alpha, seeds, [prepare] and [packing] (see \"Campaigns on packing files\")";
    const AXES: Axes = Axes::NONE;

    /// The parameters of one file (a campaign makes one per file, not from the table).
    type Template = ImportParameters;

    fn at(template: &ImportParameters, _: GridPoint, _: u64) -> ImportParameters {
        template.clone()
    }

    type Table = PackingsTable;

    /// A placeholder of `N` particles and no hash: a campaign sets each file's parameters
    /// from the file (`crate::engine::campaign::packings`).
    fn template(_: &PackingsTable, training: &PrepareParameters) -> Result<ImportParameters, ParameterError> {
        Ok(ImportParameters { content_hash: "0".repeat(64), n: training.n })
    }
}

impl Cost for Import {
    /// `N`: one read, one hash and one write of the packing.
    fn work(_: &ImportParameters, n: usize, _: GridPoint) -> f64 {
        n.max(1) as f64
    }

    const SECONDS_PER_WORK: f64 = 2.0e-6;

    fn particles(p: &ImportParameters) -> Option<usize> {
        Some(p.n)
    }
}

impl Example for Import {
    const EXAMPLE_INPUT: Option<&'static str> = Some(super::prepare::Packing::NAME);

    fn example(packing: &ImportedPacking) -> ImportParameters {
        ImportParameters { content_hash: packing.content_hash.clone(), n: packing.configuration.len() }
    }

    fn out_of_range(example: ImportParameters) -> (ImportParameters, &'static str) {
        (ImportParameters { n: 8, ..example }, "n")
    }

    fn campaign_job(example: &ImportParameters) -> (ImportParameters, GridPoint, u64) {
        (example.clone(), GridPoint::default(), 7)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn packing(hash: &str) -> ImportedPacking {
        ImportedPacking {
            configuration: Configuration::new(
                vec![[0.5, 0.5]; 16],
                vec![1.0; 16],
                crate::kernel::LeesEdwardsBox::new(10.0, 0.0),
            ),
            potential: SoftSpherePotential::default(),
            phi_j: None,
            dphi: Some(1e-3),
            seed: None,
            content_hash: hash.into(),
        }
    }

    #[test]
    fn the_job_accepts_only_the_packing_its_key_names() {
        let h = "ab".repeat(32);
        let p = ImportParameters { content_hash: h.clone(), n: 16 };
        p.validate().unwrap();
        let mut ok = Import::start(p.clone(), packing(&h));
        assert!(matches!(ok.advance(), Ok(Advance::Done(q)) if q.dphi == Some(1e-3)));
        let mut other = Import::start(p.clone(), packing(&"cd".repeat(32)));
        let e = match other.advance() {
            Err(e) => e.to_string(),
            Ok(_) => panic!("another packing is refused"),
        };
        assert!(e.contains("content_hash"), "{e}");
        let mut bigger = Import::start(ImportParameters { n: 17, ..p }, packing(&h));
        assert!(bigger.advance().is_err(), "another N is refused");
        let bad = ImportParameters { content_hash: "AB".repeat(32), n: 16 };
        assert_eq!(bad.validate().unwrap_err().field, "content_hash");
        assert_eq!(ImportParameters { content_hash: h, n: 8 }.validate().unwrap_err().field, "n");
    }
}
