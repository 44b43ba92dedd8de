//! Protocol results as result files ([`super::results::ResultFile`]): the one place that
//! names the datasets and attributes of each protocol's output, shared by the CLI and the
//! engine.

use super::results::ResultFile;
use crate::kernel::{Configuration, Rattlers};
use crate::protocol::aqs::AqsResult;
use crate::protocol::modes::{ModesError, Propagator, StepData, VibrationalAnalysis};
use crate::protocol::oscillatory::OscillatoryResult;
use crate::protocol::step::{Observable, StepResult};

/// `aqs` result: series `strain`, `shear_stress`, `energy_per_particle`, `z`, `g_qs`,
/// `iterations`, `drop_strain`, `drop_size`, `drop_energy`; attribute `g_qs_linear` (`G_qs` at
/// the smallest strain), the parameters; configuration `final`.
pub fn aqs_record(r: &AqsResult) -> ResultFile {
    let mut f = ResultFile::new("aqs");
    let col = |get: fn(&crate::protocol::aqs::AqsPoint) -> f64| r.points.iter().map(get).collect();
    f.curve("strain", col(|p| p.strain))
        .curve("shear_stress", col(|p| p.shear_stress))
        .curve("energy_per_particle", col(|p| p.energy_per_particle))
        .curve("z", col(|p| p.z))
        .curve("g_qs", col(|p| p.modulus))
        .curve("iterations", col(|p| p.iterations as f64))
        .curve("drop_strain", r.drops.iter().map(|d| d.strain).collect())
        .curve("drop_size", r.drops.iter().map(|d| d.size).collect())
        .curve("drop_energy", r.drops.iter().map(|d| d.energy_drop).collect())
        .number("g_qs_linear", r.points.first().map(|p| p.modulus).unwrap_or(f64::NAN))
        .number("initial_shear_stress", r.initial.shear_stress)
        .number("initial_energy_per_particle", r.initial.energy_per_particle)
        .number("gamma_max", r.parameters.gamma_max)
        .number("gamma_first", r.parameters.gamma_first)
        .number("gamma_log_end", r.parameters.gamma_log_end)
        .number("points_per_decade", r.parameters.points_per_decade as f64)
        .number("linear_increment", r.parameters.linear_increment)
        .number("mean_force_tolerance", r.parameters.fire.mean_force_tolerance)
        .configuration("final", &r.final_configuration);
    f
}

/// `step` result: series `time`, `g_t`, `energy_t`, `force_t`, `dr_t`, `shear_stress_t`, and
/// `delta_g_t`, `delta_energy_t`, `f_g_t`, `f_energy_t` (all but the terminal sample);
/// attributes `gamma`, `g0`, `g_inf`, `beta_g`, `beta_e`, `beta_f`, `beta_dr` with their
/// standard errors and fit windows; configurations `post_step` and `relaxed`.
pub fn step_record(r: &StepResult) -> ResultFile {
    let mut f = ResultFile::new("step");
    let s = &r.samples;
    let col = |o: Observable| s.iter().map(|x| x.get(o)).collect();
    let second = |v: Vec<(f64, f64)>| v.into_iter().map(|p| p.1).collect();
    f.curve("time", s.iter().map(|x| x.time).collect())
        .curve("shear_stress_t", s.iter().map(|x| x.shear_stress).collect())
        .curve("g_t", col(Observable::Modulus))
        .curve("energy_t", col(Observable::Energy))
        .curve("force_t", col(Observable::MeanForce))
        .curve("dr_t", col(Observable::Displacement))
        .curve("delta_g_t", second(r.delta(Observable::Modulus)))
        .curve("delta_energy_t", second(r.delta(Observable::Energy)))
        .curve("f_g_t", second(r.normalized(Observable::Modulus)))
        .curve("f_energy_t", second(r.normalized(Observable::Energy)))
        .number("gamma", r.parameters.strain)
        .number("dt", r.parameters.dt)
        .number("t_max", r.parameters.t_max)
        .number("mean_force_tolerance", r.parameters.mean_force_tolerance)
        .number("g0", s[0].modulus)
        .number("g_inf", r.terminal().modulus)
        .number("energy_before", r.energy_before)
        .number("stress_before", r.stress_before)
        .number("steps", r.steps as f64)
        .number("converged", if r.converged { 1.0 } else { 0.0 })
        .number("terminal_by_minimization", if r.terminal_by_minimization { 1.0 } else { 0.0 })
        .configuration("post_step", &r.post_step)
        .configuration("relaxed", &r.relaxed);
    let ex = r.exponents();
    for (name, fit, sign) in [
        ("beta_g", ex.modulus, -1.0),
        ("beta_e", ex.energy, -1.0),
        ("beta_f", ex.mean_force, -1.0),
        ("beta_dr", ex.displacement, 1.0),
    ] {
        let (beta, se, lo, hi) = fit.map(|x| (sign * x.slope, x.slope_standard_error, x.t_min, x.t_max)).unwrap_or((
            f64::NAN,
            f64::NAN,
            f64::NAN,
            f64::NAN,
        ));
        f.number(name, beta)
            .number(&format!("{name}_se"), se)
            .number(&format!("{name}_t_min"), lo)
            .number(&format!("{name}_t_max"), hi);
    }
    f
}

/// `oscillatory` result (docs/oscillatory.md): parameters and summary as attributes, the last cycle and the per-cycle
/// record as series, the final configuration.
pub fn oscillatory_record(r: &OscillatoryResult) -> ResultFile {
    let p = &r.parameters;
    let mut f = ResultFile::new("oscillatory");
    f.number("omega", p.angular_frequency)
        .number("gamma", p.amplitude)
        .number("dt", r.dt)
        .number("steps_per_cycle", p.steps_per_cycle as f64)
        .number("max_cycles", p.max_cycles as f64)
        .number("averaging_cycles", p.averaging_cycles as f64)
        .number("displacement_tolerance", p.displacement_tolerance)
        .number("modulus_tolerance", p.modulus_tolerance)
        .number("point_tolerance", p.point_tolerance)
        .number("samples_per_cycle", p.samples_per_cycle as f64)
        .number("storage_modulus", r.storage_modulus)
        .number("loss_modulus", r.loss_modulus)
        .number("storage_modulus_spread", r.storage_modulus_spread)
        .number("loss_modulus_spread", r.loss_modulus_spread)
        .number("averaged_cycles", r.averaged_cycles as f64)
        .number("cycles", r.cycles as f64)
        .number("stationary", if r.stationary { 1.0 } else { 0.0 })
        .number("transient_cycles", r.transient_cycles.map(|c| c as f64).unwrap_or(f64::NAN))
        .number("i3_over_i1", r.third_harmonic_ratio)
        .number("i5_over_i1", r.fifth_harmonic_ratio)
        .text("reversibility", r.reversibility.class.as_str())
        .number("stroboscopic_displacement", r.reversibility.stroboscopic_displacement)
        .number("nonaffine_excursion", r.reversibility.nonaffine_excursion)
        .number("contact_changes", r.reversibility.contact_changes as f64)
        .number("msd_growth_per_cycle", r.reversibility.msd_growth_per_cycle);
    if let (Some(g), Some(d)) = (r.quasi_static_modulus, r.delta_storage_modulus) {
        f.number("quasi_static_modulus", g).number("delta_storage_modulus", d);
    }
    for (h, name) in r.harmonics.iter().zip(["first", "third", "fifth"]) {
        f.number(&format!("harmonic_{name}_amplitude"), h.amplitude())
            .number(&format!("harmonic_{name}_phase"), h.phase());
    }
    f.curve("last_cycle_time", r.last_cycle.time.clone())
        .curve("last_cycle_strain", r.last_cycle.strain.clone())
        .curve("last_cycle_stress", r.last_cycle.stress.clone());
    let col =
        |g: fn(&crate::protocol::oscillatory::CycleRecord) -> f64| -> Vec<f64> { r.records.iter().map(g).collect() };
    f.curve("cycle", col(|c| c.cycle as f64))
        .curve("cycle_storage_modulus", col(|c| c.storage_modulus))
        .curve("cycle_loss_modulus", col(|c| c.loss_modulus))
        .curve("cycle_third_harmonic", col(|c| c.harmonics[1].amplitude()))
        .curve("cycle_fifth_harmonic", col(|c| c.harmonics[2].amplitude()))
        .curve("cycle_mean_stress", col(|c| c.mean_stress))
        .curve("cycle_stroboscopic_displacement", col(|c| c.stroboscopic_displacement))
        .curve("cycle_stroboscopic_msd", col(|c| c.stroboscopic_msd))
        .curve("cycle_stroboscopic_contact_changes", col(|c| c.stroboscopic_contact_changes as f64))
        .curve("cycle_modulus_change", col(|c| c.modulus_change.unwrap_or(f64::NAN)))
        .curve("cycle_nonaffine_excursion", col(|c| c.nonaffine_excursion))
        .curve("cycle_contact_changes", col(|c| c.contact_changes as f64))
        .curve("cycle_stationary", col(|c| if c.stationary { 1.0 } else { 0.0 }));
    f.configuration("final", &r.final_configuration);
    f
}

/// `modes` result (docs/modes.md): counts and moduli as attributes; eigenvalues, spectra,
/// `G*(ω)` at `omega`, and with a step strain its mode weights and harmonic predictions as
/// series; the analysed configuration (and the step's `post_step`).
pub fn modes_record(
    analysis: &VibrationalAnalysis,
    cfg: &Configuration,
    step: Option<&StepData>,
    omega: &[f64],
    eigenvectors: bool,
) -> Result<ResultFile, ModesError> {
    let mut r = ResultFile::new("modes");
    let e = &analysis.expansion;
    r.text("source", if step.is_some() { "step relaxed" } else { "packing" })
        .number("n_particles", e.n_particles as f64)
        .number("n_backbone", e.n_included() as f64)
        .number("n_contacts", e.n_contacts as f64)
        .number("rattlers_removed", if analysis.parameters.rattlers == Rattlers::Keep { 0.0 } else { 1.0 })
        .number("zero_tolerance", analysis.parameters.zero_tolerance)
        .number("bins_per_decade", analysis.parameters.bins_per_decade as f64)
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
    if eigenvectors {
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
    let g_star: Vec<(f64, f64, f64)> = omega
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
    if let Some(step) = step {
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
    Ok(r)
}

impl StepData {
    /// From a step result file (kind `"step"`: configurations `post_step`, `relaxed`; series
    /// `time`, `g_t`, `energy_t`; attribute `gamma`, optional `dt`).
    pub fn from_result_file(r: &ResultFile) -> Result<Self, ModesError> {
        let err = |m: String| ModesError::Step(m);
        if r.kind != "step" {
            return Err(err(format!("kind is \"{}\", expected \"step\"", r.kind)));
        }
        let number = |k: &str| match r.attributes.get(k) {
            Some(super::ParameterValue::Number(x)) => Some(*x),
            _ => None,
        };
        let gamma = number("gamma").ok_or_else(|| err("missing attribute gamma".into()))?;
        let config =
            |k: &str| r.configurations.get(k).cloned().ok_or_else(|| err(format!("missing configuration {k}")));
        let series = |k: &str| r.series.get(k).cloned().ok_or_else(|| err(format!("missing series {k}")));
        let d = Self {
            gamma,
            post_step: config("post_step")?,
            relaxed: config("relaxed")?,
            time: series("time")?,
            modulus: series("g_t")?,
            energy: series("energy_t")?,
            dt: number("dt"),
        };
        if d.modulus.len() != d.time.len() || d.energy.len() != d.time.len() || d.time.is_empty() {
            return Err(err("series time, g_t, energy_t differ in length or are empty".into()));
        }
        if d.post_step.len() != d.relaxed.len() {
            return Err(err("post_step and relaxed have different particle numbers".into()));
        }
        if !(gamma.is_finite() && gamma != 0.0) {
            return Err(err(format!("gamma = {gamma} must be finite and non-zero")));
        }
        Ok(d)
    }
}
