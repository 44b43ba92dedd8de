//! `jamrheo prepare --n N --seed S --dphi LIST -o DIR [--format table|csv|json]`: mechanical
//! training of one sample (JSON: {"phi_j", "seed", "n", "packings": [{"dphi", "path"}]}).
//!
//! Resumable: the state machine is checkpointed to `DIR/.prepare-seed{S}.checkpoint.h5` at
//! most every `--checkpoint-interval` seconds; rerunning the same command after a crash or
//! `kill -9` resumes from it and produces bitwise-identical packings. Outputs are written only
//! when training has finished, each atomically: `DIR/seed{S}_dphi{δφ}.h5` per offset and
//! `DIR/seed{S}_training.csv` (the whole `E(φ)` path).

use super::progress::Bar;
use anyhow::{bail, Context, Result};
use jamrheo::io::atomic::replace_atomically;
use jamrheo::io::checkpoint::{run_resumable, CheckpointPolicy};
use jamrheo::io::{write_packing, PackingFile, ParameterValue};
use jamrheo::kernel::Interaction;
use jamrheo::protocol::prepare::{PrepareParameters, PrepareState, PreparedSample};
use jamrheo::protocol::{identity, Parameters, StateMachine};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::time::Duration;

/// Resolved flags of `prepare`.
#[derive(clap::Args)]
pub struct Options {
    /// Number of particles N (16 … 4194304).
    #[arg(long)]
    pub n: usize,
    /// Sample seed (PCG-64).
    #[arg(long)]
    pub seed: u64,
    /// Offsets δφ = φ − φJ, comma-separated, each in [−0.2, 0.2] (e.g. 1e-3,1e-2,-1e-3).
    #[arg(long, value_delimiter = ',', allow_hyphen_values = true, required = true)]
    pub dphi: Vec<f64>,
    /// Output directory (created if missing).
    #[arg(short, long)]
    pub out: PathBuf,
    /// Pair-potential exponent α (> 1; 2 = harmonic).
    #[arg(long, default_value_t = 2.0)]
    pub alpha: f64,
    /// Seconds of wall time between checkpoints (> 0).
    #[arg(long, default_value_t = 30.0)]
    pub checkpoint_interval: f64,
    #[command(flatten)]
    pub output: super::style::FormatArgs,
}

/// Runs (or resumes) the training and writes the packings.
pub fn run(o: &Options) -> Result<()> {
    if !(o.checkpoint_interval.is_finite() && o.checkpoint_interval > 0.0) {
        bail!("--checkpoint-interval = {} is out of range (allowed: > 0 seconds)", o.checkpoint_interval);
    }
    let mut parameters = PrepareParameters::paper(o.n, o.seed, o.dphi.clone());
    parameters.potential.alpha = o.alpha;
    parameters.validate().map_err(|e| anyhow::anyhow!("--{e}"))?;
    std::fs::create_dir_all(&o.out).with_context(|| format!("creating output directory {}", o.out.display()))?;
    let policy = CheckpointPolicy {
        path: o.out.join(format!(".prepare-seed{}.checkpoint.h5", o.seed)),
        identity: identity(PrepareState::NAME, &parameters),
        interval: Duration::from_secs_f64(o.checkpoint_interval),
    };
    let mut bar = Bar::new(&format!("prepare seed {}", o.seed));
    let sample = run_resumable(|| PrepareState::new(parameters), &policy, &mut bar)?;
    bar.finish();
    let paths = write_sample(&sample, &o.out)?;
    let packings: Vec<_> = sample
        .packings
        .iter()
        .zip(&paths)
        .map(|(p, path)| serde_json::json!({"dphi": p.dphi, "path": path.display().to_string()}))
        .collect();
    let summary = serde_json::json!({"phi_j": sample.phi_j, "seed": o.seed, "n": o.n, "packings": packings});
    super::style::print(o.output.get(), &summary, || {
        println!("seed {}: phi_j = {:.8} after {} minimisations", o.seed, sample.phi_j, sample.path.len());
        for (p, path) in sample.packings.iter().zip(&paths) {
            println!("  dphi = {:+e} -> {}", p.dphi, path.display());
        }
    })
}

/// Writes every packing and the training path; returns the packing paths in `dphi` order.
pub fn write_sample(sample: &PreparedSample, dir: &Path) -> Result<Vec<PathBuf>> {
    let p = &sample.parameters;
    let mut parameters = BTreeMap::new();
    parameters.insert("protocol".to_string(), ParameterValue::Text("prepare".into()));
    for (k, v) in [
        ("phi_start", p.phi_start),
        ("compression_step", p.compression_step),
        ("phi_max", p.phi_max),
        ("coarse_decompression_step", p.coarse_decompression_step),
        ("fine_decompression_step", p.fine_decompression_step),
        ("fine_energy_threshold", p.fine_energy_threshold),
        ("jamming_energy_threshold", p.jamming_energy_threshold),
        ("mean_force_tolerance", p.fire.mean_force_tolerance),
        ("offset_relative_step", p.schedule.relative_step),
        ("offset_min_step", p.schedule.min_step),
        ("offset_max_step", p.schedule.max_step),
        ("size_ratio", p.mixture.size_ratio),
        ("large_fraction", p.mixture.large_fraction),
    ] {
        parameters.insert(k.to_string(), ParameterValue::Number(v));
    }
    let mut interaction = Interaction::new(p.potential);
    let mut paths = Vec::new();
    for packing in &sample.packings {
        let path = dir.join(format!("seed{}_dphi{:e}.h5", p.seed, packing.dphi));
        let file = PackingFile {
            configuration: packing.configuration.clone(),
            potential: p.potential,
            phi_j: Some(sample.phi_j),
            dphi: Some(packing.dphi),
            seed: Some(p.seed),
            observables: Some(interaction.observables(&packing.configuration)),
            parameters: parameters.clone(),
        };
        write_packing(&path, &file)?;
        paths.push(path);
    }
    let csv = dir.join(format!("seed{}_training.csv", p.seed));
    let mut records =
        vec![["stage", "phi", "energy_per_particle", "pressure", "shear_stress", "shear_strain", "iterations"]
            .map(String::from)];
    for q in &sample.path {
        records.push([
            serde_json::to_value(q.stage)?.as_str().unwrap_or("?").to_string(),
            format!("{:e}", q.phi),
            format!("{:e}", q.energy_per_particle),
            format!("{:e}", q.pressure),
            format!("{:e}", q.shear_stress),
            format!("{:e}", q.shear_strain),
            q.iterations.to_string(),
        ]);
    }
    let text = jamrheo::io::csv_text(records);
    replace_atomically(&csv, |tmp| std::fs::write(tmp, text.as_bytes()))
        .map_err(|e| anyhow::anyhow!("writing {}: {e}", csv.display()))?;
    Ok(paths)
}
