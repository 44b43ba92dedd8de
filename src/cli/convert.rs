//! `jamrheo convert IN OUT [--from F] [--to F] [--frame NAME] [--force] [--alpha A] …`:
//! configurations between packing files, LAMMPS data files and extended XYZ, and out of
//! result files (`jamrheo::io::convert`; docs/packing-format.md, "Other formats").

use super::style::{self, Format};
use anyhow::{bail, Result};
use jamrheo::io::convert::{convert, Format as FileFormat, Request};
use jamrheo::io::text::Metadata;
use std::path::PathBuf;

/// Flags of `convert`.
#[derive(clap::Args)]
pub struct Options {
    /// Input: a packing file (.h5), a result file's configurations (.h5), a LAMMPS data file
    /// (.data, .lmp) or extended XYZ (.xyz, .extxyz).
    pub input: PathBuf,
    /// Output: a packing file (.h5), a LAMMPS data file (.data, .lmp) or extended XYZ (.xyz,
    /// .extxyz; every configuration of a result file, one frame each). Written atomically.
    pub output: PathBuf,
    /// The input's format where its extension does not say it: packing, results, lammps, xyz.
    #[arg(long, value_name = "FORMAT")]
    pub from: Option<String>,
    /// The output's format where its extension does not say it: packing, lammps, xyz.
    #[arg(long, value_name = "FORMAT")]
    pub to: Option<String>,
    /// The configuration to take from an input of several (its name, e.g. relaxed, or its
    /// 0-based index).
    #[arg(long, value_name = "NAME")]
    pub frame: Option<String>,
    /// Replace OUT if it exists.
    #[arg(long)]
    pub force: bool,
    /// Pair-potential exponent α of the packing (over the input's; required for a packing
    /// file where the input does not say it).
    #[arg(long)]
    pub alpha: Option<f64>,
    /// Energy scale ε (over the input's; required as α is).
    #[arg(long)]
    pub epsilon: Option<f64>,
    /// Jamming packing fraction φJ (over the input's).
    #[arg(long = "phi-j")]
    pub phi_j: Option<f64>,
    /// Offset Δφ = φ − φJ (over the input's).
    #[arg(long, allow_negative_numbers = true)]
    pub dphi: Option<f64>,
    /// Seed of the random initial configuration (over the input's).
    #[arg(long)]
    pub seed: Option<u64>,
    #[command(flatten)]
    pub output_format: style::FormatArgs,
}

fn format(flag: &str, name: &Option<String>) -> Result<Option<FileFormat>> {
    match name {
        None => Ok(None),
        Some(n) => match FileFormat::of_name(n) {
            Some(f) => Ok(Some(f)),
            None => bail!("{flag} = {n:?} is not a format (allowed: packing, results, lammps, xyz)"),
        },
    }
}

/// Converts and prints what was written.
pub fn run(o: &Options) -> Result<()> {
    let request = Request {
        input: o.input.clone(),
        output: o.output.clone(),
        from: format("--from", &o.from)?,
        to: format("--to", &o.to)?,
        frame: o.frame.clone(),
        overrides: Metadata { alpha: o.alpha, epsilon: o.epsilon, phi_j: o.phi_j, dphi: o.dphi, seed: o.seed },
        force: o.force,
    };
    let report = convert(&request)?;
    let fmt: Format = o.output_format.get();
    style::print(fmt, &report, || {
        let frames: Vec<String> = report
            .frames
            .iter()
            .map(|f| if f.name.is_empty() { format!("N = {}", f.n) } else { format!("{} (N = {})", f.name, f.n) })
            .collect();
        println!(
            "{} ({}) -> {} ({}): {}",
            o.input.display(),
            report.from,
            o.output.display(),
            report.to,
            frames.join(", ")
        );
    })
}
