//! `jamrheo modes PACKING [--step STEP_RESULT] [--omega LIST] -o FILE [--format table|csv|json]`: the
//! vibrational analysis of the paper's Appendix B.
//!
//! Without `--step` the packing itself is analysed. With `--step` (a step-strain result file,
//! kind `"step"`) the analysed configuration is the step's `relaxed` one, `r_eq` (the packing
//! supplies the potential and must have the same particles), and the step's mode weights `A`,
//! `B` and harmonic predictions are stored beside its simulated `ΔG(t)`, `ΔE(t)`.
//!
//! Output: a result file (kind `"modes"`, `docs/modes.md` lists every attribute and series);
//! `--format json` prints `{"n_modes", "n_zero_modes", "lowest_nonzero", "g_aff", "g_qs",
//! "g_star": [{"omega", "g_prime", "g_double_prime"}]}`.

use anyhow::{bail, Context, Result};
use jamrheo::io::records::modes_record;
use jamrheo::io::{read_packing, read_results, write_results};
use jamrheo::kernel::{Configuration, Rattlers};
use jamrheo::protocol::modes::{ModeParameters, StepData, VibrationalAnalysis};
use std::path::PathBuf;

/// Resolved flags of `modes`.
#[derive(clap::Args)]
pub struct Options {
    /// Packing file (its potential is used; analysed itself unless --step is given).
    pub packing: PathBuf,
    /// Step-strain result file (kind "step"): its relaxed configuration is analysed.
    #[arg(long)]
    pub step: Option<PathBuf>,
    /// Angular frequencies ω for G*(ω), comma-separated, each ≥ 0 (units 1/t0).
    #[arg(long, value_delimiter = ',')]
    pub omega: Vec<f64>,
    /// Output result file (HDF5, written atomically).
    #[arg(short, long)]
    pub out: PathBuf,
    /// Also store the eigenvectors (2N'×2N' floats).
    #[arg(long)]
    pub eigenvectors: bool,
    /// Keep rattlers in the dynamical matrix (default: removed with their contacts).
    #[arg(long)]
    pub keep_rattlers: bool,
    /// Log bins per decade for ρ(λ), D(Ω), A(λ), B(λ) (1 … 100).
    #[arg(long, default_value_t = 10)]
    pub bins_per_decade: u32,
    /// |λ| below this is a zero mode (units ε/D_S²).
    #[arg(long, default_value_t = 1e-10)]
    pub zero_tolerance: f64,
    /// Eigensolver threads, 1 … 1024 (default 1, unlike other commands: the eigenvalues' last
    /// bits depend on the thread count, and one thread gives the same bits on every machine).
    #[arg(short = 'j', long)]
    pub threads: Option<usize>,
    #[command(flatten)]
    pub output: super::style::FormatArgs,
}

/// The step result of `--step`, checked against the packing's particles.
fn step_data(o: &Options, packing: &Configuration) -> Result<Option<StepData>> {
    let Some(path) = &o.step else { return Ok(None) };
    let r = read_results(path)?;
    let d = StepData::from_result_file(&r).with_context(|| format!("reading {}", path.display()))?;
    if d.relaxed.len() != packing.len() || d.relaxed.diameters != packing.diameters {
        bail!(
            "{}: the step's configurations have {} particles or other diameters than the packing {} ({})",
            path.display(),
            d.relaxed.len(),
            o.packing.display(),
            packing.len()
        );
    }
    Ok(Some(d))
}

/// Prints the analysis: its counts, moduli and `G*(ω)`.
fn print(o: &Options, analysis: &VibrationalAnalysis) -> Result<()> {
    let g_star: Vec<(f64, f64, f64)> = o
        .omega
        .iter()
        .map(|&w| {
            let (gp, gpp) = analysis.complex_modulus(w);
            (w, gp, gpp)
        })
        .collect();
    let nan_to_null = |x: f64| if x.is_finite() { serde_json::json!(x) } else { serde_json::Value::Null };
    let v = serde_json::json!({
        "n_modes": analysis.n_modes(),
        "n_zero_modes": analysis.n_zero_modes(),
        "lowest_nonzero": nan_to_null(analysis.lowest_nonzero()),
        "g_aff": analysis.affine_modulus(),
        "g_qs": analysis.quasi_static_modulus(),
        "g_star": g_star
            .iter()
            .map(|&(w, gp, gpp)| serde_json::json!({"omega": w, "g_prime": gp, "g_double_prime": gpp}))
            .collect::<Vec<_>>(),
    });
    super::style::print(o.output.get(), &v, || {
        println!("n_modes         {}", analysis.n_modes());
        println!("n_zero_modes    {}", analysis.n_zero_modes());
        println!("lowest_nonzero  {:.6e}", analysis.lowest_nonzero());
        println!("g_aff           {:.8e}", analysis.affine_modulus());
        println!("g_qs            {:.8e}", analysis.quasi_static_modulus());
        for (w, gp, gpp) in &g_star {
            println!("G*({w:.3e})    {gp:.8e} + i {gpp:.8e}");
        }
        println!("-> {}", o.out.display());
    })
}

/// Runs the analysis and writes the result file.
pub fn run(o: &Options) -> Result<()> {
    if let Some(w) = o.omega.iter().find(|w| !(w.is_finite() && **w >= 0.0)) {
        bail!("--omega = {w} is out of range (allowed: finite ω ≥ 0)");
    }
    let mut parameters = ModeParameters {
        zero_tolerance: o.zero_tolerance,
        rattlers: if o.keep_rattlers { Rattlers::Keep } else { Rattlers::Remove },
        bins_per_decade: o.bins_per_decade,
        threads: super::style::threads(Some(o.threads.unwrap_or(1)))?,
        ..ModeParameters::default()
    };
    parameters.validate().map_err(|e| {
        super::flag_error(e, &[("bins_per_decade", "--bins-per-decade"), ("zero_tolerance", "--zero-tolerance")])
    })?;
    let packing = read_packing(&o.packing)?;
    parameters.potential = packing.potential;
    let step = step_data(o, &packing.configuration)?;
    let cfg = step.as_ref().map(|s| &s.relaxed).unwrap_or(&packing.configuration);
    let analysis =
        VibrationalAnalysis::new(cfg, parameters).with_context(|| format!("analysing {}", o.packing.display()))?;
    let mut r = modes_record(&analysis, cfg, step.as_ref(), &o.omega, o.eigenvectors)?;
    r.text("packing", &o.packing.display().to_string());
    write_results(&o.out, &r)?;
    print(o, &analysis)
}
