//! `jamrheo modes PACKING [--step STEP_RESULT] [--omega LIST] --out FILE [--json]`: the
//! vibrational analysis of issue 6 (Appendix B of the paper).
//!
//! Without `--step` the packing itself is analysed. With `--step` (a step-strain result file,
//! kind `"step"`) the analysed configuration is the step's `relaxed` one, `r_eq` (the packing
//! supplies the potential and must have the same particles), and the step's mode weights `A`,
//! `B` and harmonic predictions are stored beside its simulated `ΔG(t)`, `ΔE(t)`.
//!
//! Output: a result file (kind `"modes"`, `docs/modes.md` lists every attribute and series);
//! `--json` prints `{"n_modes", "n_zero_modes", "lowest_nonzero", "g_aff", "g_qs",
//! "g_star": [{"omega", "g_prime", "g_double_prime"}]}`.

use anyhow::{bail, Context, Result};
use jamrheo::io::{read_packing, read_results, write_results, ResultFile};
use jamrheo::kernel::Rattlers;
use jamrheo::protocol::modes::{ModeParameters, Propagator, StepData, VibrationalAnalysis};
use std::path::PathBuf;

/// Resolved flags of `modes`.
pub struct Options {
    pub packing: PathBuf,
    pub step: Option<PathBuf>,
    pub omega: Vec<f64>,
    pub out: PathBuf,
    pub eigenvectors: bool,
    pub keep_rattlers: bool,
    pub bins_per_decade: u32,
    pub zero_tolerance: f64,
    pub threads: usize,
    pub json: bool,
}

/// Runs the analysis and writes the result file.
pub fn run(o: &Options) -> Result<()> {
    for &w in &o.omega {
        if !(w.is_finite() && w >= 0.0) {
            bail!("--omega = {w} is out of range (allowed: finite ω ≥ 0)");
        }
    }
    if !(1..=100).contains(&o.bins_per_decade) {
        bail!("--bins-per-decade = {} is out of range (allowed: 1 … 100)", o.bins_per_decade);
    }
    if !(o.zero_tolerance > 0.0 && o.zero_tolerance < 1.0) {
        bail!("--zero-tolerance = {} is out of range (allowed: 0 < tolerance < 1)", o.zero_tolerance);
    }
    let packing = read_packing(&o.packing)?;
    let step = match &o.step {
        Some(path) => {
            let r = read_results(path)?;
            let d = StepData::from_result_file(&r).with_context(|| format!("reading {}", path.display()))?;
            let c = &packing.configuration;
            if d.relaxed.len() != c.len() || d.relaxed.diameters != c.diameters {
                bail!(
                    "{}: the step's configurations have {} particles or other diameters than the packing {} ({})",
                    path.display(),
                    d.relaxed.len(),
                    o.packing.display(),
                    c.len()
                );
            }
            Some(d)
        }
        None => None,
    };
    let parameters = ModeParameters {
        potential: packing.potential,
        zero_tolerance: o.zero_tolerance,
        rattlers: if o.keep_rattlers { Rattlers::Keep } else { Rattlers::Remove },
        bins_per_decade: o.bins_per_decade,
        threads: o.threads,
    };
    let cfg = step.as_ref().map(|s| &s.relaxed).unwrap_or(&packing.configuration);
    let analysis = VibrationalAnalysis::new(cfg, parameters)
        .with_context(|| format!("analysing {}", o.packing.display()))?;

    let mut r = ResultFile::new("modes");
    let e = &analysis.expansion;
    r.text("source", if step.is_some() { "step relaxed" } else { "packing" })
        .text("packing", &o.packing.display().to_string())
        .number("n_particles", e.n_particles as f64)
        .number("n_backbone", e.n_included() as f64)
        .number("n_contacts", e.n_contacts as f64)
        .number("rattlers_removed", if o.keep_rattlers { 0.0 } else { 1.0 })
        .number("zero_tolerance", o.zero_tolerance)
        .number("bins_per_decade", o.bins_per_decade as f64)
        .number("n_modes", analysis.n_modes() as f64)
        .number("n_zero_modes", analysis.n_zero_modes() as f64)
        .number("n_negative_modes", analysis.n_negative_modes() as f64)
        .number("translation_mode_0", analysis.translation_modes[0] as f64)
        .number("translation_mode_1", analysis.translation_modes[1] as f64)
        .number("lowest_nonzero", analysis.lowest_nonzero())
        .number("g_aff", analysis.affine_modulus())
        .number("g_aff_all_contacts", analysis.affine_modulus_all_contacts())
        .number("g_qs", analysis.quasi_static_modulus())
        .number("d2u_dgamma2", e.born);
    r.curve("eigenvalues", analysis.eigenvalues.clone())
        .curve("xi_projections", analysis.projections.clone())
        .curve("affine_force", e.affine_force.clone());
    if o.eigenvectors {
        r.curve("eigenvectors", analysis.eigenvectors.clone());
    }
    let spectra = analysis.spectra();
    let rho = &spectra.eigenvalue_density;
    let dos = &spectra.density_of_states;
    r.curve("lambda_edges", rho.edges.clone())
        .curve("lambda_centers", rho.centers.clone())
        .curve("rho_lambda", rho.values.clone())
        .curve("omega_edges", dos.edges.clone())
        .curve("omega_centers", dos.centers.clone())
        .curve("dos_omega", dos.values.clone());
    let g_star: Vec<(f64, f64, f64)> = o
        .omega
        .iter()
        .map(|&w| {
            let (gp, gpp) = analysis.complex_modulus(w);
            (w, gp, gpp)
        })
        .collect();
    if !g_star.is_empty() {
        r.curve("omega", g_star.iter().map(|g| g.0).collect())
            .curve("g_prime", g_star.iter().map(|g| g.1).collect())
            .curve("g_double_prime", g_star.iter().map(|g| g.2).collect());
    }
    r.configuration("analysed", cfg);
    if let Some(step) = &step {
        let s = analysis.step_analysis(step)?;
        r.number("gamma", step.gamma)
            .number("u0_norm", s.displacement_norm.0)
            .number("u0_norm_active", s.displacement_norm.1);
        let lambdas: Vec<f64> = analysis.active_modes().map(|k| analysis.eigenvalues[k]).collect();
        r.curve("mode_amplitudes", s.amplitudes.clone())
            .curve("lambda_k", lambdas)
            .curve("a_k", s.a.clone())
            .curve("b_k", s.b.clone())
            .curve("a_lambda", s.a_binned.values.clone())
            .curve("b_lambda", s.b_binned.values.clone())
            .curve("time", s.time.clone())
            .curve("dg_simulated", s.dg_simulated.clone())
            .curve("de_simulated", s.de_simulated.clone())
            .curve("dg_harmonic", s.dg_harmonic.clone())
            .curve("de_harmonic", s.de_harmonic.clone())
            .curve(
                "g_t_modes",
                s.time.iter().map(|&t| analysis.relaxation_modulus(t, Propagator::Continuous)).collect(),
            );
        if let (Some(g), Some(e), Some(dt)) = (&s.dg_harmonic_euler, &s.de_harmonic_euler, step.dt) {
            r.number("dt", dt).curve("dg_harmonic_euler", g.clone()).curve("de_harmonic_euler", e.clone());
        }
        r.configuration("post_step", &step.post_step);
    }
    write_results(&o.out, &r)?;

    if o.json {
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
        println!("{v}");
    } else {
        println!("n_modes         {}", analysis.n_modes());
        println!("n_zero_modes    {}", analysis.n_zero_modes());
        println!("lowest_nonzero  {:.6e}", analysis.lowest_nonzero());
        println!("g_aff           {:.8e}", analysis.affine_modulus());
        println!("g_qs            {:.8e}", analysis.quasi_static_modulus());
        for (w, gp, gpp) in &g_star {
            println!("G*({w:.3e})    {gp:.8e} + i {gpp:.8e}");
        }
        println!("-> {}", o.out.display());
    }
    Ok(())
}
