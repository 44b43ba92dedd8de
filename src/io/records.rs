//! Protocol results as result files ([`super::results::ResultFile`]): the one place that
//! names the datasets and attributes of each protocol's output, shared by the CLI and the
//! engine.

use super::results::ResultFile;
use crate::protocol::aqs::AqsResult;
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
        let (beta, se, lo, hi) = fit
            .map(|x| (sign * x.slope, x.slope_standard_error, x.t_min, x.t_max))
            .unwrap_or((f64::NAN, f64::NAN, f64::NAN, f64::NAN));
        f.number(name, beta)
            .number(&format!("{name}_se"), se)
            .number(&format!("{name}_t_min"), lo)
            .number(&format!("{name}_t_max"), hi);
    }
    f
}
