//! `jamrheo step PACKING --strain G [--t-max T] [--dt DT] [--integrator euler|rkc] [--tolerance TOL]
//! -o FILE [--format table|csv|json]`: step-strain relaxation, standalone.

use super::progress::Bar;
use super::style::{self, Format};
use anyhow::Result;
use jamrheo::io::checkpoint::run_resumable;
use jamrheo::io::records::step_record;
use jamrheo::io::{read_packing, write_results, ParameterValue, ResultFile};
use jamrheo::protocol::parameters::Integrator;
use jamrheo::protocol::step::{names, StepParameters, StepResult, StepState};
use jamrheo::protocol::{identity, Parameters, StateMachine};
use std::path::Path;

/// `--integrator` and `--tolerance`, shared by `step` and `oscillatory`.
#[derive(clap::Args, Clone, Debug, Default)]
pub struct IntegratorArgs {
    /// The integrator: euler (fixed dt) or rkc (Runge–Kutta–Chebyshev with error control,
    /// far fewer force evaluations for slow relaxations; docs/benchmarks.md).
    #[arg(long, value_parser = ["euler", "rkc"])]
    pub integrator: Option<String>,
    /// RKC tolerance: RMS local error per step relative to the strain, in [1e-12, 0.1]
    /// (default 1e-5; only with --integrator rkc).
    #[arg(long)]
    pub tolerance: Option<f64>,
}

impl IntegratorArgs {
    /// The integrator chosen (Euler when none).
    pub fn integrator(&self) -> Result<Integrator> {
        let name = self.integrator.as_deref().unwrap_or("euler");
        Integrator::parse("--integrator", name).map_err(|e| anyhow::anyhow!("{e}"))
    }
}

/// The JSON summary of a step result: its moduli, series and exponents, and the cost.
fn summary(gamma: f64, result: &StepResult, record: &ResultFile) -> serde_json::Value {
    let num = |k: &str| match record.attributes.get(k) {
        Some(ParameterValue::Number(x)) if x.is_finite() => serde_json::json!(x),
        _ => serde_json::Value::Null,
    };
    serde_json::json!({
        "gamma": gamma,
        "g_0": num(names::G_0),
        "g_inf": num(names::G_INF),
        "time": record.series[names::TIME],
        "g_t": record.series[names::MODULUS],
        "energy_t": record.series[names::ENERGY],
        "force_t": record.series[names::MEAN_FORCE],
        "dr_t": record.series[names::DISPLACEMENT],
        "beta_g": num(names::BETA_G),
        "beta_e": num(names::BETA_E),
        "beta_f": num(names::BETA_F),
        "beta_dr": num(names::BETA_DR),
        "converged": result.converged,
        "integrator": result.parameters.integrator.as_str(),
        "tolerance": result.parameters.tolerance(),
        "force_evaluations": result.force_evaluations,
    })
}

/// Runs a step strain `gamma` on `packing` and writes the result file.
pub fn run(
    packing: &Path,
    gamma: f64,
    t_max: Option<f64>,
    dt: Option<f64>,
    integrator: &IntegratorArgs,
    out: &Path,
    format: Format,
) -> Result<()> {
    let input = read_packing(packing)?;
    let mut parameters = StepParameters::new(gamma);
    parameters.potential = input.potential;
    if let Some(t) = t_max {
        parameters.t_max = t;
    }
    if let Some(d) = dt {
        parameters.dt = d;
    }
    match integrator.integrator()? {
        Integrator::Rkc => parameters = parameters.with_rkc(integrator.tolerance),
        Integrator::Euler => parameters.tolerance = integrator.tolerance,
    }
    parameters.validate().map_err(|e| super::flag_error(e, &[]))?;
    let policy = super::checkpoint_beside(out, identity(StepState::NAME, &(&parameters, &input.configuration)));
    let mut bar = Bar::new(&format!("step γ={gamma:e}"));
    let result = run_resumable(|| StepState::new(parameters, input.configuration), &policy, &mut bar)?;
    bar.finish();
    let record = step_record(&result);
    write_results(out, &record)?;
    let summary = summary(gamma, &result, &record);
    style::print(format, &summary, || {
        println!(
            "G(0) = {:.6e}, G(∞) = {:.6e} after t = {:.3e} ({} {} steps, {} force evaluations) -> {}",
            result.samples[0].modulus,
            result.terminal().modulus,
            result.terminal().time,
            result.steps,
            result.parameters.integrator.as_str(),
            result.force_evaluations,
            out.display()
        );
    })
}
