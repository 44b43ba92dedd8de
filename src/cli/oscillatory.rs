//! `jamrheo oscillatory PACKING --omega W --amplitude G [--dt DT] [--max-cycles K]
//! [--integrator euler|rkc] [--tolerance TOL] -o FILE [--format table|csv|json]`:
//! oscillatory shear to the stationary state (section III), `G'`, `G''`, harmonics, class.
//!
//! Resumable: the state machine is checkpointed to `.<FILE name>.checkpoint.h5` next to `FILE`
//! at most every `--checkpoint-interval` seconds; rerunning the same command resumes from it
//! bitwise identically. The result (HDF5, docs/oscillatory.md) is written atomically at the end.

use super::progress::Bar;
use anyhow::{bail, Result};
use jamrheo::io::checkpoint::{run_resumable, CheckpointPolicy};
use jamrheo::io::records::oscillatory_record;
use jamrheo::io::{read_packing, write_results};
use jamrheo::kernel::Configuration;
use jamrheo::protocol::oscillatory::{OscillatoryParameters, OscillatoryResult, OscillatoryState, RKC_NODES_PER_CYCLE};
use jamrheo::protocol::parameters::Integrator;
use jamrheo::protocol::{identity, Parameters, StateMachine};
use std::path::PathBuf;
use std::time::Duration;

/// Resolved flags of `oscillatory`.
#[derive(clap::Args)]
pub struct Options {
    /// Input packing file.
    pub file: PathBuf,
    /// Angular frequency ω (units 1/t0), in [1e-7, 100].
    #[arg(long)]
    pub omega: f64,
    /// Strain amplitude γ0, in (0, 10].
    #[arg(long = "amplitude", alias = "gamma")]
    pub gamma: f64,
    /// Largest Euler step, in (0, 0.2]; the cycle gets ⌈2π/(ω dt)⌉ ≥ 512 steps (default 0.1).
    #[arg(long)]
    pub dt: Option<f64>,
    /// Cycle cap, in [3, 1e7].
    #[arg(long, default_value_t = 100)]
    pub max_cycles: u64,
    #[command(flatten)]
    pub integrator: super::step::IntegratorArgs,
    /// Skip the quasi-static reference G_qs(γ0) (then delta_storage_modulus is null).
    #[arg(long)]
    pub no_quasi_static: bool,
    /// Seconds of wall time between checkpoints (> 0).
    #[arg(long, default_value_t = 30.0)]
    pub checkpoint_interval: f64,
    /// Result file (HDF5, docs/oscillatory.md; written atomically).
    #[arg(short, long)]
    pub out: PathBuf,
    #[command(flatten)]
    pub output: super::style::FormatArgs,
}

/// The flags of the protocol's fields, for its messages.
const FLAGS: &[(&str, &str)] = &[
    ("angular_frequency", "--omega"),
    ("amplitude", "--amplitude"),
    ("dt", "--dt"),
    ("steps_per_cycle", "steps per cycle ⌈2π/(ω·dt)⌉ of --dt"),
    ("max_cycles", "--max-cycles"),
    ("tolerance", "--tolerance"),
];

/// Builds the parameters; the protocol checks them (each message names the flag and its range).
fn parameters(o: &Options) -> Result<OscillatoryParameters> {
    if !(o.checkpoint_interval.is_finite() && o.checkpoint_interval > 0.0) {
        bail!("--checkpoint-interval = {} is out of range (allowed: > 0 seconds)", o.checkpoint_interval);
    }
    let mut p = OscillatoryParameters::new(o.gamma, o.omega);
    if let Some(dt) = o.dt {
        p = p.with_time_step(dt).map_err(|e| super::flag_error(e, FLAGS))?;
    }
    p.max_cycles = o.max_cycles;
    p.quasi_static_reference = !o.no_quasi_static;
    match o.integrator.integrator()? {
        Integrator::Rkc => {
            if o.dt.is_some() {
                bail!("--dt is Euler's step (with --integrator rkc the error controller sets the steps and the stress is read at {RKC_NODES_PER_CYCLE} nodes per cycle)");
            }
            p = p.with_rkc(o.integrator.tolerance);
        }
        Integrator::Euler => p.tolerance = o.integrator.tolerance,
    }
    p.validate().map_err(|e| super::flag_error(e, FLAGS))?;
    Ok(p)
}

/// Runs (or resumes) oscillatory shear and writes the result file.
pub fn run(o: &Options) -> Result<()> {
    let mut p = parameters(o)?;
    let packing = read_packing(&o.file)?;
    p.potential = packing.potential;
    p.validate().map_err(|e| super::flag_error(e, FLAGS))?;
    let name = o.out.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
    let checkpoint = o.out.with_file_name(format!(".{name}.checkpoint.h5"));
    // the job is the parameters and the exact input configuration (by a hash of its bits)
    let policy = CheckpointPolicy {
        path: checkpoint,
        identity: identity(OscillatoryState::NAME, &(&p, fingerprint(&packing.configuration))),
        interval: Duration::from_secs_f64(o.checkpoint_interval),
    };
    let mut bar = Bar::new(&format!("oscillatory γ0={:e} ω={:e}", o.gamma, o.omega));
    let configuration = packing.configuration.clone();
    let result = run_resumable(|| OscillatoryState::new(p, configuration), &policy, &mut bar)?;
    bar.finish();
    let mut record = oscillatory_record(&result);
    record.text("packing", &o.file.display().to_string());
    write_results(&o.out, &record)?;
    super::style::print(o.output.get(), &summary(&result), || {
        println!(
            "G' = {:.6e} ± {:.1e}, G'' = {:.6e} ± {:.1e}, delta G' = {}, I3/I1 = {:.3e}",
            result.storage_modulus,
            result.storage_modulus_spread,
            result.loss_modulus,
            result.loss_modulus_spread,
            result.delta_storage_modulus.map(|d| format!("{d:.6e}")).unwrap_or("-".into()),
            result.third_harmonic_ratio
        );
        println!(
            "{} cycles of {} steps (dt = {:.5}), stationary: {}, reversibility: {} -> {}",
            result.cycles,
            result.parameters.steps_per_cycle,
            result.dt,
            result.stationary,
            result.reversibility.class.as_str(),
            o.out.display()
        );
    })
}

/// FNV-1a (64 bit) of every bit of a configuration: positions, diameters, box side and strain.
fn fingerprint(c: &Configuration) -> String {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    let cell = [c.cell.length(), c.cell.strain()];
    for v in c.positions.iter().flatten().chain(&c.diameters).chain(&cell) {
        for b in v.to_bits().to_le_bytes() {
            h = (h ^ b as u64).wrapping_mul(0x0100_0000_01b3);
        }
    }
    format!("n={} fnv1a={h:016x}", c.len())
}

/// The JSON summary (keys documented in docs/oscillatory.md).
pub fn summary(r: &OscillatoryResult) -> serde_json::Value {
    let h = |i: usize| {
        serde_json::json!({
            "order": r.harmonics[i].order,
            "amplitude": r.harmonics[i].amplitude(),
            "phase": r.harmonics[i].phase(),
        })
    };
    serde_json::json!({
        "storage_modulus": r.storage_modulus,
        "loss_modulus": r.loss_modulus,
        "storage_modulus_spread": r.storage_modulus_spread,
        "loss_modulus_spread": r.loss_modulus_spread,
        "delta_storage_modulus": r.delta_storage_modulus,
        "quasi_static_modulus": r.quasi_static_modulus,
        "harmonics": {
            "first": h(0),
            "third": h(1),
            "fifth": h(2),
            "i3_over_i1": r.third_harmonic_ratio,
            "i5_over_i1": r.fifth_harmonic_ratio,
        },
        "cycles": r.cycles,
        "stationary": r.stationary,
        "transient_cycles": r.transient_cycles,
        "reversibility": r.reversibility.class.as_str(),
        "stroboscopic_displacement": r.reversibility.stroboscopic_displacement,
        "nonaffine_excursion": r.reversibility.nonaffine_excursion,
        "contact_changes": r.reversibility.contact_changes,
        "msd_growth_per_cycle": r.reversibility.msd_growth_per_cycle,
        "omega": r.parameters.omega,
        "gamma": r.parameters.gamma,
        "dt": r.dt,
        "steps_per_cycle": r.parameters.steps_per_cycle,
        "integrator": r.parameters.integrator.as_str(),
        "tolerance": r.parameters.tolerance(),
        "force_evaluations": r.force_evaluations,
    })
}
