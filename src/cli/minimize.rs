//! `jamrheo minimize FILE --out OUT [--shear-stabilize]`: FIRE to mean |F| < tolerance.

use anyhow::{bail, Context, Result};
use jamrheo::io::{read_packing, write_packing, ParameterValue};
use jamrheo::kernel::{Fire, FireParameters, Interaction};
use std::path::PathBuf;

/// Resolved flags of `minimize`.
#[derive(clap::Args)]
pub struct Options {
    /// Input packing file.
    pub file: PathBuf,
    /// Output packing file (written atomically).
    #[arg(short, long)]
    pub out: PathBuf,
    /// Treat the shear strain as a degree of freedom (Appendix A): residual stress → 0.
    #[arg(long)]
    pub shear_stabilize: bool,
    /// Convergence threshold on the mean |F| (units ε/D_S), in (0, 1].
    #[arg(long, default_value_t = 1e-14)]
    pub tolerance: f64,
    /// Iteration cap, ≥ 1.
    #[arg(long, default_value_t = 20_000_000)]
    pub max_iterations: u64,
    #[command(flatten)]
    pub output: super::style::FormatArgs,
}

/// Minimises the packing and writes it (atomically) with recomputed observables.
pub fn run(o: &Options) -> Result<()> {
    if !(o.tolerance > 0.0 && o.tolerance <= 1.0) {
        bail!("--tolerance = {} is out of range (allowed: 0 < tolerance ≤ 1)", o.tolerance);
    }
    if o.max_iterations == 0 {
        bail!("--max-iterations = 0 is out of range (allowed: ≥ 1)");
    }
    let mut packing = read_packing(&o.file)?;
    let params = FireParameters {
        shear_stabilization: o.shear_stabilize,
        mean_force_tolerance: o.tolerance,
        shear_stress_tolerance: o.tolerance,
        max_iterations: o.max_iterations,
        ..FireParameters::default()
    };
    let mut interaction = Interaction::new(packing.potential);
    let minimum = Fire::new()
        .minimize(&mut interaction, &mut packing.configuration, &params)
        .with_context(|| format!("minimizing {}", o.file.display()))?;
    let observables = interaction.observables(&packing.configuration);
    packing.observables = Some(observables);
    packing.parameters.insert("protocol".into(), ParameterValue::Text("minimize".into()));
    packing.parameters.insert("fire_iterations".into(), ParameterValue::Number(minimum.iterations as f64));
    packing
        .parameters
        .insert("shear_stabilization".into(), ParameterValue::Number(if o.shear_stabilize { 1.0 } else { 0.0 }));
    write_packing(&o.out, &packing)?;
    let mut v = serde_json::to_value(observables)?;
    v["iterations"] = minimum.iterations.into();
    v["path"] = o.out.display().to_string().into();
    super::style::print(o.output.get(), &v, || {
        println!("converged in {} FIRE iterations -> {}", minimum.iterations, o.out.display());
        super::print_observables(&observables);
    })
}
