//! Protocol results as files: the one place that lays out the datasets and attributes of
//! each protocol's output (their names are the protocols' `names` constants), shared by the
//! CLI and the engine. [`Record`] is a protocol's file role: how a job reads its input from
//! the input's result and writes its own output ([`Recorded`]: a result file, or a packing
//! file for the packings).

use super::packing::{read_packing, write_packing, PackingFile, ParameterValue};
use super::results::{read_results, write_results, Provenance, ResultFile};
use crate::kernel::{Configuration, Interaction, Rattlers};
use crate::protocol::aqs::{self, Aqs, AqsResult};
use crate::protocol::modes::{self, Modes, ModesError, ModesOutput, Propagator, StepData, VibrationalAnalysis};
use crate::protocol::oscillatory::{self, Oscillatory, OscillatoryResult};
use crate::protocol::prepare::{self, Packing, Prepare, PreparedSample};
use crate::protocol::step::{self, Observable, Step, StepResult};
use crate::protocol::{Protocol, StateMachine};
use std::collections::BTreeMap;
use std::path::Path;
use thiserror::Error;

/// The output type of protocol `P`.
pub type Output<P> = <<P as Protocol>::Machine as StateMachine>::Output;

/// Why a job's input could not be read or its output not be recorded.
#[derive(Debug, Error)]
pub enum RecordError {
    /// The input's result file is missing, unreadable or lacks what the protocol needs.
    #[error("{0}")]
    Input(String),
    /// Analysing the output for its record failed (a mode job's step analysis).
    #[error("{0}")]
    Analysis(String),
    /// Writing the output failed.
    #[error("{0}")]
    Write(String),
}

/// What a job leaves on disk.
#[derive(Clone, Debug, PartialEq)]
pub enum Recorded {
    /// A result file (`crate::io::results`).
    Results(ResultFile),
    /// A packing file (docs/packing-format.md).
    Packing(PackingFile),
}

impl Recorded {
    /// Writes it to `path` (atomically).
    pub fn write(&self, path: &Path) -> Result<(), RecordError> {
        let write = |e: &dyn std::fmt::Display| RecordError::Write(e.to_string());
        match self {
            Recorded::Results(r) => write_results(path, r).map_err(|e| write(&e)),
            Recorded::Packing(p) => write_packing(path, p).map_err(|e| write(&e)),
        }
    }

    /// Reads back a file of the same form as `self` from `path`.
    pub fn read_like(&self, path: &Path) -> Result<Self, RecordError> {
        let input = |e: &dyn std::fmt::Display| RecordError::Input(e.to_string());
        Ok(match self {
            Recorded::Results(_) => Recorded::Results(read_results(path).map_err(|e| input(&e))?),
            Recorded::Packing(_) => Recorded::Packing(read_packing(path).map_err(|e| input(&e))?),
        })
    }
}

/// A protocol's file role: its input read from the result file of its [`Protocol::INPUT`]
/// job, its output laid out as a file with the job's provenance.
pub trait Record: Protocol {
    /// The input from its result file (`None` for a protocol without an input).
    fn read_input(input: Option<&Path>) -> Result<Self::Input, RecordError>;
    /// The file a job without an input job starts from, in data directory `data` (an
    /// import's staged packing, `crate::io::imported`); `None` for the others.
    fn staged(_data: &Path, _parameters: &Self::Parameters) -> Option<std::path::PathBuf> {
        None
    }
    /// The output as a file, with `provenance`.
    fn record(output: &Output<Self>, provenance: Provenance) -> Result<Recorded, RecordError>;
}

fn input_path(input: Option<&Path>) -> Result<&Path, RecordError> {
    input.ok_or_else(|| RecordError::Input("no input file".into()))
}

fn input_results(input: Option<&Path>) -> Result<ResultFile, RecordError> {
    read_results(input_path(input)?).map_err(|e| RecordError::Input(e.to_string()))
}

fn with_provenance(mut r: ResultFile, provenance: Provenance) -> Recorded {
    r.provenance = Some(provenance);
    Recorded::Results(r)
}

impl Record for Prepare {
    fn read_input(_: Option<&Path>) -> Result<(), RecordError> {
        Ok(())
    }

    fn record(sample: &PreparedSample, provenance: Provenance) -> Result<Recorded, RecordError> {
        Ok(with_provenance(prepare_record(sample), provenance))
    }
}

impl Record for Packing {
    fn read_input(input: Option<&Path>) -> Result<(f64, Configuration), RecordError> {
        let r = input_results(input)?;
        let phi_j = match r.attributes.get(prepare::names::PHI_J) {
            Some(ParameterValue::Number(x)) => *x,
            _ => return Err(RecordError::Input("prepare result has no phi_j".into())),
        };
        let jammed = r
            .configurations
            .get(prepare::JAMMING_CONFIGURATION)
            .cloned()
            .ok_or_else(|| RecordError::Input("prepare result has no jamming configuration".into()))?;
        Ok((phi_j, jammed))
    }

    fn record(sample: &PreparedSample, provenance: Provenance) -> Result<Recorded, RecordError> {
        let packing =
            sample.packings.first().ok_or_else(|| RecordError::Input("offset walk produced no packing".into()))?;
        let potential = sample.parameters.potential;
        let parameters = packing_parameters(Packing::NAME, provenance);
        Ok(Recorded::Packing(PackingFile {
            configuration: packing.configuration.clone(),
            potential,
            phi_j: Some(sample.phi_j),
            dphi: Some(packing.dphi),
            seed: Some(sample.parameters.seed),
            observables: Some(Interaction::new(potential).observables(&packing.configuration)),
            parameters,
        }))
    }
}

/// The parameters of a packing file written by `protocol` (a packing or an import job):
/// its name and the provenance, the seed left to the format's own attribute.
pub(super) fn packing_parameters(protocol: &str, provenance: Provenance) -> BTreeMap<String, ParameterValue> {
    let mut parameters = BTreeMap::new();
    parameters.insert("protocol".to_string(), ParameterValue::Text(protocol.into()));
    parameters.extend(provenance.attributes());
    let counts = provenance.integers().into_iter().filter(|(k, _)| k != "seed");
    parameters.extend(counts.map(|(k, v)| (k, ParameterValue::Number(v as f64))));
    parameters
}

/// A measurement on a packing whose output is one result file: aqs, step, oscillatory.
pub trait OnPacking: Protocol<Input = Configuration> {
    /// The output's result file.
    fn result_file(output: &Output<Self>) -> ResultFile;
}

impl<P: OnPacking> Record for P {
    fn read_input(input: Option<&Path>) -> Result<Configuration, RecordError> {
        Ok(read_packing(input_path(input)?).map_err(|e| RecordError::Input(e.to_string()))?.configuration)
    }

    fn record(output: &Output<P>, provenance: Provenance) -> Result<Recorded, RecordError> {
        Ok(with_provenance(P::result_file(output), provenance))
    }
}

impl OnPacking for Aqs {
    fn result_file(r: &AqsResult) -> ResultFile {
        aqs_record(r)
    }
}

impl OnPacking for Step {
    fn result_file(r: &StepResult) -> ResultFile {
        step_record(r)
    }
}

impl OnPacking for Oscillatory {
    fn result_file(r: &OscillatoryResult) -> ResultFile {
        oscillatory_record(r)
    }
}

impl Record for Modes {
    fn read_input(input: Option<&Path>) -> Result<StepData, RecordError> {
        StepData::from_result_file(&input_results(input)?).map_err(|e| RecordError::Input(e.to_string()))
    }

    fn record(o: &ModesOutput, provenance: Provenance) -> Result<Recorded, RecordError> {
        let r = modes_record(&o.analysis, &o.step.relaxed, Some(&o.step), &[], false)
            .map_err(|e| RecordError::Analysis(e.to_string()))?;
        Ok(with_provenance(r, provenance))
    }
}

/// `prepare` result: attributes `phi_j` and `n`; the training path as series; configuration
/// `jamming`.
pub fn prepare_record(sample: &PreparedSample) -> ResultFile {
    use prepare::names::*;
    let mut r = ResultFile::new(Prepare::NAME);
    r.number(PHI_J, sample.phi_j).integer("n", sample.parameters.n as i64);
    let col = |f: fn(&prepare::PathPoint) -> f64| sample.path.iter().map(f).collect::<Vec<f64>>();
    r.curve(TRAINING_PHI, col(|q| q.phi))
        .curve(TRAINING_ENERGY_PER_PARTICLE, col(|q| q.energy_per_particle))
        .curve(TRAINING_PRESSURE, col(|q| q.pressure))
        .curve(TRAINING_SHEAR_STRESS, col(|q| q.shear_stress))
        .curve(TRAINING_SHEAR_STRAIN, col(|q| q.shear_strain))
        .curve(TRAINING_ITERATIONS, col(|q| q.iterations as f64));
    r.configuration(prepare::JAMMING_CONFIGURATION, &sample.jamming_configuration);
    r
}

/// `aqs` result: series `strain`, `shear_stress`, `energy_per_particle`, `z`, `g_qs`,
/// `iterations`, `drop_strain`, `drop_size`, `drop_energy`; attribute `g_qs_linear` (`G_qs` at
/// the smallest strain), the parameters; configuration `final`.
pub fn aqs_record(r: &AqsResult) -> ResultFile {
    let mut f = ResultFile::new(Aqs::NAME);
    let col = |get: fn(&aqs::AqsPoint) -> f64| r.points.iter().map(get).collect();
    f.curve(aqs::names::STRAIN, col(|p| p.strain))
        .curve(aqs::names::SHEAR_STRESS, col(|p| p.shear_stress))
        .curve(aqs::names::ENERGY_PER_PARTICLE, col(|p| p.energy_per_particle))
        .curve(aqs::names::Z, col(|p| p.z))
        .curve(aqs::names::G_QS, col(|p| p.modulus))
        .curve(aqs::names::ITERATIONS, col(|p| p.iterations as f64))
        .curve(aqs::names::DROP_STRAIN, r.drops.iter().map(|d| d.strain).collect())
        .curve(aqs::names::DROP_SIZE, r.drops.iter().map(|d| d.size).collect())
        .curve(aqs::names::DROP_ENERGY, r.drops.iter().map(|d| d.energy_drop).collect())
        .number(aqs::names::G_QS_LINEAR, r.points.first().map(|p| p.modulus).unwrap_or(f64::NAN))
        .number("initial_shear_stress", r.initial.shear_stress)
        .number("initial_energy_per_particle", r.initial.energy_per_particle)
        .number("gamma_max", r.parameters.gamma_max)
        .number("gamma_first", r.parameters.gamma_first)
        .number("gamma_log_end", r.parameters.gamma_log_end)
        .integer("points_per_decade", r.parameters.points_per_decade as i64)
        .number("linear_increment", r.parameters.linear_increment)
        .number("mean_force_tolerance", r.parameters.fire.mean_force_tolerance)
        .configuration(aqs::names::FINAL, &r.final_configuration);
    f
}

/// A count as an HDF5 int64 attribute.
fn saturating_i64(k: u64) -> i64 {
    i64::try_from(k).unwrap_or(i64::MAX)
}

/// `step` result: series `time`, `g_t`, `energy_t`, `force_t`, `dr_t`, `shear_stress_t`, and
/// `delta_g_t`, `delta_energy_t`, `f_g_t`, `f_energy_t` (all but the terminal sample);
/// attributes `gamma`, `g0`, `g_inf`, `beta_g`, `beta_e`, `beta_f`, `beta_dr` with their
/// standard errors and fit windows; configurations `post_step` and `relaxed`.
pub fn step_record(r: &StepResult) -> ResultFile {
    let mut f = ResultFile::new(Step::NAME);
    let s = &r.samples;
    let col = |o: Observable| s.iter().map(|x| x.get(o)).collect();
    f.curve(step::names::TIME, s.iter().map(|x| x.time).collect())
        .curve(step::names::SHEAR_STRESS, s.iter().map(|x| x.shear_stress).collect())
        .curve(step::names::MODULUS, col(Observable::Modulus))
        .curve(step::names::ENERGY, col(Observable::Energy))
        .curve(step::names::MEAN_FORCE, col(Observable::MeanForce))
        .curve(step::names::DISPLACEMENT, col(Observable::Displacement))
        .curve(step::names::DELTA_MODULUS, r.delta_series(Observable::Modulus))
        .curve(step::names::DELTA_ENERGY, r.delta_series(Observable::Energy))
        .curve(step::names::F_MODULUS, r.normalized_series(Observable::Modulus))
        .curve(step::names::F_ENERGY, r.normalized_series(Observable::Energy))
        .number("gamma", r.parameters.gamma)
        .number("dt", r.parameters.dt)
        .number("t_max", r.parameters.t_max)
        .number("mean_force_tolerance", r.parameters.mean_force_tolerance)
        .number(step::names::G_0, s[0].modulus)
        .number(step::names::G_INF, r.terminal().modulus)
        .number("energy_before", r.energy_before)
        .number("stress_before", r.stress_before)
        .integer(step::names::STEPS, r.steps as i64)
        .text("integrator", r.parameters.integrator.as_str())
        .number("tolerance", r.parameters.tolerance().unwrap_or(f64::NAN))
        .integer(step::names::FORCE_EVALUATIONS, saturating_i64(r.force_evaluations))
        .number(step::names::CONVERGED, if r.converged { 1.0 } else { 0.0 })
        .number(step::names::TERMINAL_BY_MINIMIZATION, if r.terminal_by_minimization { 1.0 } else { 0.0 })
        .configuration(step::names::POST_STEP, &r.post_step)
        .configuration(step::names::RELAXED, &r.relaxed);
    for (name, beta) in r.exponents().betas() {
        let nan = step::Beta { value: f64::NAN, se: f64::NAN, t_min: f64::NAN, t_max: f64::NAN };
        let b = beta.unwrap_or(nan);
        f.number(name, b.value)
            .number(&format!("{name}_se"), b.se)
            .number(&format!("{name}_t_min"), b.t_min)
            .number(&format!("{name}_t_max"), b.t_max);
    }
    f
}

/// `oscillatory` result (docs/oscillatory.md): parameters and summary as attributes, the last cycle and the per-cycle
/// record as series, the final configuration.
pub fn oscillatory_record(r: &OscillatoryResult) -> ResultFile {
    let p = &r.parameters;
    let mut f = ResultFile::new(Oscillatory::NAME);
    f.number("omega", p.omega)
        .number("gamma", p.gamma)
        .number("dt", r.dt)
        .integer("steps_per_cycle", p.steps_per_cycle as i64)
        .integer("max_cycles", p.max_cycles as i64)
        .integer("averaging_cycles", p.averaging_cycles as i64)
        .number("displacement_tolerance", p.displacement_tolerance)
        .number("modulus_tolerance", p.modulus_tolerance)
        .number("point_tolerance", p.point_tolerance)
        .integer("samples_per_cycle", p.samples_per_cycle as i64)
        .text("integrator", p.integrator.as_str())
        .number("tolerance", p.tolerance().unwrap_or(f64::NAN))
        .integer(oscillatory::names::FORCE_EVALUATIONS, saturating_i64(r.force_evaluations))
        .number(oscillatory::names::STORAGE_MODULUS, r.storage_modulus)
        .number(oscillatory::names::LOSS_MODULUS, r.loss_modulus)
        .number("storage_modulus_spread", r.storage_modulus_spread)
        .number("loss_modulus_spread", r.loss_modulus_spread)
        .integer("averaged_cycles", r.averaged_cycles as i64)
        .integer(oscillatory::names::CYCLES, r.cycles as i64)
        .number(oscillatory::names::STATIONARY, if r.stationary { 1.0 } else { 0.0 })
        .number("transient_cycles", r.transient_cycles.map(|c| c as f64).unwrap_or(f64::NAN))
        .number(oscillatory::names::I3_OVER_I1, r.third_harmonic_ratio)
        .number("i5_over_i1", r.fifth_harmonic_ratio)
        .text("reversibility", r.reversibility.class.as_str())
        .number("stroboscopic_displacement", r.reversibility.stroboscopic_displacement)
        .number("nonaffine_excursion", r.reversibility.nonaffine_excursion)
        .integer("contact_changes", r.reversibility.contact_changes as i64)
        .number("msd_growth_per_cycle", r.reversibility.msd_growth_per_cycle);
    if let (Some(g), Some(d)) = (r.quasi_static_modulus, r.delta_storage_modulus) {
        f.number("quasi_static_modulus", g).number(oscillatory::names::DELTA_STORAGE_MODULUS, d);
    }
    for (h, name) in r.harmonics.iter().zip(["first", "third", "fifth"]) {
        f.number(&format!("harmonic_{name}_amplitude"), h.amplitude())
            .number(&format!("harmonic_{name}_phase"), h.phase());
    }
    f.curve(oscillatory::names::LAST_CYCLE_TIME, r.last_cycle.time.clone())
        .curve(oscillatory::names::LAST_CYCLE_STRAIN, r.last_cycle.strain.clone())
        .curve(oscillatory::names::LAST_CYCLE_STRESS, r.last_cycle.stress.clone());
    let col = |g: fn(&oscillatory::CycleRecord) -> f64| -> Vec<f64> { r.records.iter().map(g).collect() };
    f.curve(oscillatory::names::CYCLE, col(|c| c.cycle as f64))
        .curve(oscillatory::names::CYCLE_STORAGE_MODULUS, col(|c| c.storage_modulus))
        .curve(oscillatory::names::CYCLE_LOSS_MODULUS, col(|c| c.loss_modulus))
        .curve(oscillatory::names::CYCLE_THIRD_HARMONIC, col(|c| c.harmonics[1].amplitude()))
        .curve(oscillatory::names::CYCLE_FIFTH_HARMONIC, col(|c| c.harmonics[2].amplitude()))
        .curve(oscillatory::names::CYCLE_MEAN_STRESS, col(|c| c.mean_stress))
        .curve(oscillatory::names::CYCLE_STROBOSCOPIC_DISPLACEMENT, col(|c| c.stroboscopic_displacement))
        .curve(oscillatory::names::CYCLE_STROBOSCOPIC_MSD, col(|c| c.stroboscopic_msd))
        .curve(oscillatory::names::CYCLE_STROBOSCOPIC_CONTACT_CHANGES, col(|c| c.stroboscopic_contact_changes as f64))
        .curve(oscillatory::names::CYCLE_MODULUS_CHANGE, col(|c| c.modulus_change.unwrap_or(f64::NAN)))
        .curve(oscillatory::names::CYCLE_NONAFFINE_EXCURSION, col(|c| c.nonaffine_excursion))
        .curve(oscillatory::names::CYCLE_CONTACT_CHANGES, col(|c| c.contact_changes as f64))
        .curve(oscillatory::names::CYCLE_STATIONARY, col(|c| if c.stationary { 1.0 } else { 0.0 }));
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
    let mut r = ResultFile::new(Modes::NAME);
    let e = &analysis.expansion;
    r.text("source", if step.is_some() { "step relaxed" } else { "packing" })
        .integer(modes::names::N_PARTICLES, e.n_particles as i64)
        .integer("n_backbone", e.n_included() as i64)
        .integer("n_contacts", e.n_contacts as i64)
        .number("rattlers_removed", if analysis.parameters.rattlers == Rattlers::Keep { 0.0 } else { 1.0 })
        .number(modes::names::ZERO_TOLERANCE, analysis.parameters.zero_tolerance)
        .integer(modes::names::BINS_PER_DECADE, analysis.parameters.bins_per_decade as i64)
        .integer(modes::names::N_MODES, analysis.n_modes() as i64)
        .integer(modes::names::N_ZERO_MODES, analysis.n_zero_modes() as i64)
        .integer("n_negative_modes", analysis.n_negative_modes() as i64)
        .integer(modes::names::TRANSLATION_MODES[0], analysis.translation_modes[0] as i64)
        .integer(modes::names::TRANSLATION_MODES[1], analysis.translation_modes[1] as i64)
        .number(modes::names::LOWEST_NONZERO, analysis.lowest_nonzero())
        .number(modes::names::G_AFF, analysis.affine_modulus())
        .number("g_aff_all_contacts", analysis.affine_modulus_all_contacts())
        .number(modes::names::G_QS, analysis.quasi_static_modulus())
        .number(modes::names::BORN, e.born);
    r.curve(modes::names::EIGENVALUES, analysis.eigenvalues.clone())
        .curve(modes::names::XI_PROJECTIONS, analysis.projections.clone())
        .curve(modes::names::AFFINE_FORCE, e.affine_force.clone());
    if eigenvectors {
        r.curve(modes::names::EIGENVECTORS, analysis.eigenvectors.clone());
    }
    let spectra = analysis.spectra();
    let rho = &spectra.eigenvalue_density;
    let dos = &spectra.density_of_states;
    r.curve(modes::names::LAMBDA_EDGES, rho.edges.clone())
        .curve(modes::names::LAMBDA_CENTERS, rho.centers.clone())
        .curve(modes::names::RHO_LAMBDA, rho.values.clone())
        .curve(modes::names::OMEGA_EDGES, dos.edges.clone())
        .curve(modes::names::OMEGA_CENTERS, dos.centers.clone())
        .curve(modes::names::DOS_OMEGA, dos.values.clone());
    let g_star: Vec<(f64, f64, f64)> = omega
        .iter()
        .map(|&w| {
            let (gp, gpp) = analysis.complex_modulus(w);
            (w, gp, gpp)
        })
        .collect();
    if !g_star.is_empty() {
        r.curve(modes::names::FREQUENCY, g_star.iter().map(|g| g.0).collect())
            .curve(modes::names::G_PRIME, g_star.iter().map(|g| g.1).collect())
            .curve(modes::names::G_DOUBLE_PRIME, g_star.iter().map(|g| g.2).collect());
    }
    r.configuration("analysed", cfg);
    if let Some(step) = step {
        let s = analysis.step_analysis(step)?;
        r.number("gamma", step.gamma)
            .number("u0_norm", s.displacement_norm.0)
            .number("u0_norm_active", s.displacement_norm.1);
        let lambdas: Vec<f64> = analysis.active_modes().map(|k| analysis.eigenvalues[k]).collect();
        r.curve(modes::names::MODE_AMPLITUDES, s.amplitudes.clone())
            .curve(modes::names::LAMBDA_K, lambdas)
            .curve(modes::names::A_K, s.a.clone())
            .curve(modes::names::B_K, s.b.clone())
            .curve(modes::names::A_LAMBDA, s.a_binned.values.clone())
            .curve(modes::names::B_LAMBDA, s.b_binned.values.clone())
            .curve(modes::names::TIME, s.time.clone())
            .curve(modes::names::DG_SIMULATED, s.dg_simulated.clone())
            .curve(modes::names::DE_SIMULATED, s.de_simulated.clone())
            .curve(modes::names::DG_HARMONIC, s.dg_harmonic.clone())
            .curve(modes::names::DE_HARMONIC, s.de_harmonic.clone())
            .curve(
                modes::names::G_T_MODES,
                s.time.iter().map(|&t| analysis.relaxation_modulus(t, Propagator::Continuous)).collect(),
            );
        if let (Some(g), Some(e), Some(dt)) = (&s.dg_harmonic_euler, &s.de_harmonic_euler, step.dt) {
            r.number("dt", dt)
                .curve(modes::names::DG_HARMONIC_EULER, g.clone())
                .curve(modes::names::DE_HARMONIC_EULER, e.clone());
        }
        r.configuration(step::names::POST_STEP, &step.post_step);
    }
    Ok(r)
}

impl StepData {
    /// From a step result file (kind `"step"`: configurations `post_step`, `relaxed`; series
    /// `time`, `g_t`, `energy_t`; attribute `gamma`, optional `dt`).
    pub fn from_result_file(r: &ResultFile) -> Result<Self, ModesError> {
        let err = |m: String| ModesError::Step(m);
        if r.kind != Step::NAME {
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
            post_step: config(step::names::POST_STEP)?,
            relaxed: config(step::names::RELAXED)?,
            time: series(step::names::TIME)?,
            modulus: series(step::names::MODULUS)?,
            energy: series(step::names::ENERGY)?,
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
