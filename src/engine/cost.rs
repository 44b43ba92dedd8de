//! Cost model of jobs: what `jamrheo plan` (and `submit --dry-run`) estimates before anything
//! runs. Each protocol has a *work measure* `w` computed from a job's parameters and its `N`
//! alone, and the CPU time of a job is modelled as `t = c · w` with one coefficient `c` per
//! protocol (seconds per unit of work):
//!
//! | protocol | work measure `w` ([`crate::protocol::Cost::work`]) |
//! | --- | --- |
//! | prepare | `N^a` (`a` = [`FIRE_WORK_EXPONENT`]; the training's minimisations and their FIRE iterations both grow with `N`) |
//! | packing | `N^a · s`, `s` the steps of the offset walk from `φJ` to `φJ + δφ` (its schedule) |
//! | aqs | `N^a · p`, `p` the strain points (one FIRE minimisation each) |
//! | step | `N · E`, `E` the force evaluations predicted to `T = min(t_max, τ_δφ)`, `τ_δφ` = [`RELAXATION_TIME`]`/|δφ|` (the run stops once the mean force is below its tolerance): `T/Δt` with Euler, `≈ 100 √T` with RKC ([`crate::protocol::step::predicted_evaluations`]) |
//! | oscillatory | `N · E`, `E` = `M · min(cycles_max, C)` Euler steps (`M` steps per cycle, `C` = [`TYPICAL_CYCLES`] cycles to the stationary state) or RKC stages over `M` nodes ([`crate::protocol::oscillatory::predicted_evaluations`]), plus the quasi-static reference `N^a · p(γ0)` when it is on |
//! | modes | `(2N)³`: the dense eigendecomposition of the Hessian dominates |
//!
//! The coefficients are fitted to the CPU times recorded in the job store (the provenance of
//! each succeeded job; its wall time where no CPU time was recorded) when at least
//! [`MIN_FIT_JOBS`] jobs of that protocol succeeded, as `c = Σ t / Σ w` (the ratio estimator:
//! unbiased for a proportional model, dominated by the large jobs whose cost matters).
//!
//! The two overdamped protocols (step, oscillatory) record the force evaluations they really
//! did (`force_evaluations`): per protocol *and integrator* the predicted evaluations are
//! corrected by a factor fitted to the succeeded jobs that recorded them (at least
//! [`MIN_FIT_JOBS`]; else 1), `φ(N, δφ, γ) = φ0 · (N/N̄)^a (|δφ|/δφ̄)^b (|γ|/γ̄)^c`: the exponents
//! by least squares on `ln(E_recorded/E_predicted)` weighted by `E_recorded`, over the variables
//! that take at least two values among those jobs (the others get exponent 0; each exponent is kept within
//! ±[`MAX_EXPONENT`], so a fit on two sizes does not run away when it is carried to a third),
//! `N̄, δφ̄, γ̄` the geometric means of the fitted jobs, and the scale by the ratio estimator
//! `φ0 = Σ E_recorded / Σ E_predicted·(…)^a(…)^b(…)^c`. This is the fit of the relaxation time
//! `τ(N, δφ, γ)` (step) and of the cycles to the stationary state (oscillatory) to what such jobs
//! did: a relaxation that converges long before `τ_δφ`, or an RKC run that needs fewer stages
//! than the built-in rule, is priced at what such jobs did. The seconds per unit of work are
//! then fitted to the work measure with the recorded evaluations in place of the predicted
//! ones, `c = Σ t / Σ w·(E_recorded/E_predicted)`, and a job is priced `c · φ · w`; per
//! protocol and integrator, the scale `φ0` is then set so that the fitted jobs' planned CPU
//! time is their recorded CPU time. Else the built-in calibration ([`CostModel::built_in`]):
//! the same fit applied to the recorded campaigns of [`CALIBRATION`] (docs/engine.md says
//! where and when they were recorded). Memory per job is the process plus the bound `submit`
//! checks ([`memory_bytes`]).

use super::graph::{JobKind, JobParameters, JobSpec};
pub use crate::protocol::oscillatory::TYPICAL_CYCLES;
use crate::protocol::parameters::Integrator;
pub use crate::protocol::prepare::FIRE_WORK_EXPONENT;
pub use crate::protocol::step::RELAXATION_TIME;
use crate::protocol::GridPoint;
use serde::Serialize;
use std::collections::{BTreeMap, HashMap};

/// Succeeded jobs of a protocol needed before its coefficient is fitted to the store.
pub const MIN_FIT_JOBS: usize = 3;

/// The largest magnitude of a fitted exponent of the evaluation factor (module docs).
pub const MAX_EXPONENT: f64 = 2.0;

/// Where a job sits for the evaluation factor: its `N`, `|δφ|` and `|γ|` (the step's strain or
/// the oscillation's amplitude; 1 where a protocol has none).
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct Scale {
    pub n: f64,
    pub dphi: f64,
    pub strain: f64,
}

impl Scale {
    /// The scale of a job with parameters `p` at `N = n` on grid point `point`.
    pub fn of(p: &JobParameters, n: usize, point: GridPoint) -> Self {
        let strain = p.strain().unwrap_or(1.0);
        let positive = |x: f64| if x.is_finite() && x != 0.0 { x.abs() } else { 1.0 };
        Self { n: positive(n as f64), dphi: positive(point.dphi.unwrap_or(1.0)), strain: positive(strain) }
    }

    fn logs(&self) -> [f64; 3] {
        [self.n.ln(), self.dphi.ln(), self.strain.ln()]
    }
}

impl Default for Scale {
    fn default() -> Self {
        Self { n: 1.0, dphi: 1.0, strain: 1.0 }
    }
}

/// The protocol's own constant for `kind` ([`crate::protocol::Cost::SECONDS_PER_WORK`]): the
/// built-in calibration's coefficient where [`CALIBRATION`] holds no job of that protocol.
pub fn built_in(kind: JobKind) -> f64 {
    kind.descriptor().seconds_per_work
}

/// The jobs the built-in calibration is fitted to, as `benches/support/cost_records.py` writes
/// them: the README's example campaign run to completion at N = 128 and 256 on both integrators
/// (`benches/cost_model.sh`), and a sample of the paper campaigns' own jobs at N = 1156
/// (`benches/paper_sample.sh`), each with its recorded CPU seconds on the machine
/// docs/engine.md names.
pub const CALIBRATION: [&str; 2] =
    [include_str!("calibration/readme.json"), include_str!("calibration/paper-sample.json")];

/// A job of a calibration file: its measurement for the fit and its `N`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Recorded {
    pub measured: Measured,
    pub n: usize,
}

/// A calibration file that cannot be read.
#[derive(Debug, thiserror::Error)]
pub enum CalibrationError {
    #[error("calibration file: {0}")]
    Json(#[from] serde_json::Error),
    #[error("calibration file, job {index}: {message}")]
    Job { index: usize, message: String },
}

/// The succeeded jobs of a calibration file (`{"jobs": [{key, kind, parameters, inputs, <grid
/// axes>, force_evaluations, cpu_seconds}, …]}`, inputs before dependants), with their work
/// measures and scales worked out as `plan` works out a campaign's.
pub fn recorded_jobs(text: &str) -> Result<Vec<Recorded>, CalibrationError> {
    use crate::protocol::Axis;
    #[derive(serde::Deserialize)]
    struct Row {
        key: String,
        kind: String,
        parameters: serde_json::Value,
        inputs: Vec<String>,
        force_evaluations: Option<f64>,
        cpu_seconds: f64,
        #[serde(flatten)]
        rest: serde_json::Map<String, serde_json::Value>,
    }
    #[derive(serde::Deserialize)]
    struct File {
        jobs: Vec<Row>,
    }
    let file: File = serde_json::from_str(text)?;
    let bad = |index: usize, message: String| CalibrationError::Job { index, message };
    let mut parsed = Vec::with_capacity(file.jobs.len());
    for (i, row) in file.jobs.iter().enumerate() {
        let kind: JobKind = row.kind.parse().map_err(|_| bad(i, format!("unknown kind {:?}", row.kind)))?;
        let p = JobParameters::from_json(kind, &row.parameters.to_string()).map_err(|e| bad(i, e.to_string()))?;
        let mut point = GridPoint::default();
        for axis in Axis::ALL {
            *point.get_mut(axis) = row.rest.get(axis.field()).and_then(serde_json::Value::as_f64);
        }
        parsed.push((kind, p, point));
    }
    let n =
        particle_counts(file.jobs.iter().zip(&parsed).map(|(r, (_, p, _))| (r.key.as_str(), p, r.inputs.as_slice())));
    file.jobs
        .iter()
        .zip(parsed)
        .enumerate()
        .map(|(i, (row, (kind, p, point)))| {
            let nj = *n.get(&row.key).ok_or_else(|| bad(i, "no N: its inputs are not listed before it".into()))?;
            Ok(Recorded { measured: Measured::of(kind, &p, nj, point, row.cpu_seconds, row.force_evaluations), n: nj })
        })
        .collect()
}

/// The resident memory of a worker process before its jobs (its code, the HDF5 library, the
/// store's connection): 16 MiB.
pub const PROCESS_BYTES: u64 = 16 << 20;

/// Memory a job needs (bytes): the process and the job's bound
/// ([`super::graph::memory_estimate`], the one `submit` refuses a campaign by). Measured max
/// RSS at N = 1156: 17–18 MB, modes 207 MB (docs/benchmarks.md); the bound: 18.3 MiB, modes
/// 263 MiB.
pub fn memory_bytes(kind: JobKind, n: usize) -> f64 {
    PROCESS_BYTES.saturating_add(super::graph::memory_estimate(kind, n)) as f64
}

/// A measured job: its work measure and CPU seconds, and for the overdamped protocols its
/// integrator and its recorded and predicted force evaluations.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Measured {
    pub kind: JobKind,
    pub work: f64,
    pub seconds: f64,
    /// The integrator (Euler for the protocols without one).
    pub integrator: Integrator,
    /// `(recorded, predicted)` force evaluations, where the job recorded them.
    pub evaluations: Option<(f64, f64)>,
    /// Its `N`, `|δφ|`, `|γ|`.
    pub scale: Scale,
}

impl Measured {
    /// A succeeded job of `kind` with parameters `p`, `n` particles, at `point`, that took
    /// `seconds` of CPU and recorded `evaluations` force evaluations (the overdamped
    /// protocols): its work measure, integrator, predicted evaluations and scale worked out
    /// as `plan` works out a campaign's.
    pub fn of(
        kind: JobKind,
        p: &JobParameters,
        n: usize,
        point: GridPoint,
        seconds: f64,
        evaluations: Option<f64>,
    ) -> Self {
        Self {
            kind,
            work: p.work(n, point),
            seconds,
            integrator: integrator(p),
            evaluations: evaluations.zip(predicted_evaluations(p, point)),
            scale: Scale::of(p, n, point),
        }
    }

    /// A job without recorded force evaluations.
    pub fn new(kind: JobKind, work: f64, seconds: f64) -> Self {
        Self { kind, work, seconds, integrator: Integrator::Euler, evaluations: None, scale: Scale::default() }
    }

    /// The correction `E_recorded/E_predicted` of its work (1 without records).
    fn correction(&self) -> f64 {
        match self.evaluations {
            Some((r, p)) if r.is_finite() && p.is_finite() && r > 0.0 && p > 0.0 => r / p,
            _ => 1.0,
        }
    }
}

/// The integrator of a job's parameters (Euler for the protocols without one:
/// [`crate::protocol::Cost::integrator`]).
pub fn integrator(p: &JobParameters) -> Integrator {
    p.integrator()
}

/// The force evaluations the work measure of an overdamped job predicts (`None` for the other
/// protocols: [`crate::protocol::Cost::predicted_evaluations`]).
pub fn predicted_evaluations(p: &JobParameters, point: GridPoint) -> Option<f64> {
    p.predicted_evaluations(point)
}

/// The name of a protocol on an integrator, `"step rkc"`, as [`CostModel::evaluations`] keys it.
pub fn integrator_key(kind: JobKind, integrator: Integrator) -> String {
    format!("{} {}", kind.as_str(), integrator.as_str())
}

/// Where a coefficient comes from.
#[derive(Clone, Debug, Default, PartialEq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Source {
    /// Fitted to this many succeeded jobs of the store.
    Fitted { jobs: usize },
    /// The built-in calibration.
    #[default]
    BuiltIn,
}

/// The coefficient of one protocol.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Coefficient {
    /// Seconds of CPU per unit of work.
    pub seconds_per_work: f64,
    pub source: Source,
}

/// The correction of the predicted force evaluations of one protocol on one integrator,
/// `φ(N, δφ, γ) = factor · Π (x_i/centre_i)^exponents_i` over `x = (N, |δφ|, |γ|)` (module docs).
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct EvaluationFactor {
    /// `φ0` (1 when built in).
    pub factor: f64,
    /// The exponents on `N`, `|δφ|`, `|γ|` (0 where the fitted jobs held one value).
    pub exponents: [f64; 3],
    /// The geometric means of `N`, `|δφ|`, `|γ|` over the fitted jobs.
    pub centre: Scale,
    pub source: Source,
}

impl EvaluationFactor {
    /// No correction.
    pub fn none() -> Self {
        Self { factor: 1.0, exponents: [0.0; 3], centre: Scale::default(), source: Source::BuiltIn }
    }

    /// `φ` at `scale`.
    pub fn at(&self, scale: Scale) -> f64 {
        let (x, c) = (scale.logs(), self.centre.logs());
        self.factor * (0..3).map(|i| self.exponents[i] * (x[i] - c[i])).sum::<f64>().exp()
    }

    /// Fits `φ` to `(scale, recorded, predicted)` of at least [`MIN_FIT_JOBS`] jobs: the
    /// exponents by least squares on `ln(recorded/predicted)` weighted by the recorded
    /// evaluations, so that the jobs whose cost matters set the shape (a run below jamming that
    /// ends after a thousand evaluations does not pull it as hard as one of half a million).
    fn fit(jobs: &[(Scale, f64, f64)]) -> Self {
        let count = jobs.len() as f64;
        let logs: Vec<[f64; 3]> = jobs.iter().map(|(s, _, _)| s.logs()).collect();
        let mean: [f64; 3] = std::array::from_fn(|i| logs.iter().map(|l| l[i]).sum::<f64>() / count);
        let centre = Scale { n: mean[0].exp(), dphi: mean[1].exp(), strain: mean[2].exp() };
        // the variables that vary: at least two distinct values among the jobs
        let varying: Vec<usize> = (0..3)
            .filter(|&i| logs.iter().any(|l| (l[i] - logs[0][i]).abs() > 1e-9))
            .filter(|_| jobs.len() > 3)
            .collect();
        let mut exponents = [0.0; 3];
        if !varying.is_empty() {
            let total: f64 = jobs.iter().map(|(_, r, _)| r).sum();
            let weighted = |f: &dyn Fn(usize) -> f64| (0..jobs.len()).map(|j| jobs[j].1 * f(j)).sum::<f64>() / total;
            let x_mean: Vec<f64> = varying.iter().map(|&i| weighted(&|j| logs[j][i])).collect();
            let ratio = |j: usize| (jobs[j].1 / jobs[j].2).ln();
            let y_mean = weighted(&ratio);
            let root = |j: usize| (jobs[j].1 / total).sqrt();
            let x = nalgebra::DMatrix::from_fn(jobs.len(), varying.len(), |r, c| {
                root(r) * (logs[r][varying[c]] - x_mean[c])
            });
            let y =
                nalgebra::DVector::from_iterator(jobs.len(), (0..jobs.len()).map(|j| root(j) * (ratio(j) - y_mean)));
            if let Ok(b) = x.svd(true, true).solve(&y, 1e-12) {
                for (k, &i) in varying.iter().enumerate() {
                    exponents[i] = if b[k].is_finite() { b[k].clamp(-MAX_EXPONENT, MAX_EXPONENT) } else { 0.0 };
                }
            }
        }
        let shape = Self { factor: 1.0, exponents, centre, source: Source::BuiltIn };
        let recorded: f64 = jobs.iter().map(|(_, r, _)| r).sum();
        let predicted: f64 = jobs.iter().map(|(s, _, p)| p * shape.at(*s)).sum();
        Self { factor: recorded / predicted, source: Source::Fitted { jobs: jobs.len() }, ..shape }
    }
}

/// Coefficients for every protocol.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct CostModel {
    pub coefficients: BTreeMap<JobKind, Coefficient>,
    /// Per overdamped protocol and integrator ([`integrator_key`]): the evaluation factor.
    pub evaluations: BTreeMap<String, EvaluationFactor>,
}

impl CostModel {
    /// The built-in calibration: the model fitted to the jobs of [`CALIBRATION`] (over the
    /// protocols' own constants, [`crate::protocol::Cost::SECONDS_PER_WORK`], for a protocol
    /// those files do not hold), every coefficient and factor marked [`Source::BuiltIn`].
    pub fn built_in() -> Self {
        static BUILT_IN: std::sync::OnceLock<CostModel> = std::sync::OnceLock::new();
        BUILT_IN
            .get_or_init(|| {
                let records: Vec<Measured> = CALIBRATION
                    .iter()
                    .flat_map(|text| recorded_jobs(text).expect("the embedded calibration parses (tested)"))
                    .map(|r| r.measured)
                    .collect();
                let mut model = Self::fit_over(&Self::constants(), &records);
                for c in model.coefficients.values_mut() {
                    c.source = Source::BuiltIn;
                }
                for f in model.evaluations.values_mut() {
                    f.source = Source::BuiltIn;
                }
                model
            })
            .clone()
    }

    /// The protocols' own constants, no evaluation factor.
    fn constants() -> Self {
        let coefficients = JobKind::ALL
            .into_iter()
            .map(|k| (k, Coefficient { seconds_per_work: built_in(k), source: Source::BuiltIn }))
            .collect();
        Self { coefficients, evaluations: BTreeMap::new() }
    }

    /// Fits `c = Σ t / Σ w` per protocol with at least [`MIN_FIT_JOBS`] measurements (finite,
    /// positive work and time; the work corrected by the recorded force evaluations), and the
    /// evaluation factor per protocol and integrator (module docs); the built-in calibration
    /// ([`Self::built_in`]) for the others.
    pub fn fit(measured: &[Measured]) -> Self {
        Self::fit_over(&Self::built_in(), measured)
    }

    /// [`Self::fit`] with `base` for what `measured` does not decide.
    fn fit_over(base: &Self, measured: &[Measured]) -> Self {
        let mut sums: HashMap<JobKind, (usize, f64, f64)> = HashMap::new();
        // per protocol and integrator: the jobs with recorded and predicted evaluations
        let mut evaluations: HashMap<String, Vec<(&Measured, f64, f64)>> = HashMap::new();
        for m in
            measured.iter().filter(|m| m.work.is_finite() && m.work > 0.0 && m.seconds.is_finite() && m.seconds > 0.0)
        {
            let e = sums.entry(m.kind).or_default();
            e.0 += 1;
            e.1 += m.seconds;
            e.2 += m.work * m.correction();
            if let Some((r, p)) = m.evaluations.filter(|(r, p)| r.is_finite() && p.is_finite() && *r > 0.0 && *p > 0.0)
            {
                evaluations.entry(integrator_key(m.kind, m.integrator)).or_default().push((m, r, p));
            }
        }
        let coefficients: BTreeMap<JobKind, Coefficient> = JobKind::ALL
            .into_iter()
            .map(|k| {
                let c = match sums.get(&k) {
                    Some(&(jobs, t, w)) if jobs >= MIN_FIT_JOBS => {
                        Coefficient { seconds_per_work: t / w, source: Source::Fitted { jobs } }
                    }
                    _ => base.coefficients[&k].clone(),
                };
                (k, c)
            })
            .collect();
        // the factor's shape from the evaluations; its scale so that the planned CPU time of
        // the fitted jobs of this protocol on this integrator is their recorded CPU time (the
        // seconds per evaluation differ a little between the integrators)
        let mut fitted = base.evaluations.clone();
        for (key, jobs) in evaluations.into_iter().filter(|(_, jobs)| jobs.len() >= MIN_FIT_JOBS) {
            let records: Vec<(Scale, f64, f64)> = jobs.iter().map(|(m, r, p)| (m.scale, *r, *p)).collect();
            let mut f = EvaluationFactor::fit(&records);
            let c = coefficients[&jobs[0].0.kind].seconds_per_work;
            let planned: f64 = jobs.iter().map(|(m, _, _)| c * f.at(m.scale) * m.work).sum();
            let recorded: f64 = jobs.iter().map(|(m, _, _)| m.seconds).sum();
            if planned.is_finite() && planned > 0.0 {
                f.factor *= recorded / planned;
            }
            fitted.insert(key, f);
        }
        Self { coefficients, evaluations: fitted }
    }

    /// The evaluation factor of `kind` on `integrator` (1, built in, without records).
    pub fn evaluation_factor(&self, kind: JobKind, integrator: Integrator) -> EvaluationFactor {
        self.evaluations.get(&integrator_key(kind, integrator)).cloned().unwrap_or_else(EvaluationFactor::none)
    }

    /// Estimated CPU seconds of a job with work measure `w` (Euler, or no integrator).
    pub fn seconds(&self, kind: JobKind, w: f64) -> f64 {
        self.seconds_on(kind, Integrator::Euler, w, Scale::default())
    }

    /// Estimated CPU seconds of a job of `kind` on `integrator` with work measure `w` at `scale`.
    pub fn seconds_on(&self, kind: JobKind, integrator: Integrator, w: f64, scale: Scale) -> f64 {
        self.coefficients[&kind].seconds_per_work * self.evaluation_factor(kind, integrator).at(scale) * w
    }
}

/// `N` of every job of a graph (from the prepare/packing/import parameters up its inputs), by key.
/// Jobs are listed inputs first (as [`super::graph::expand`] and the store list them).
pub fn particle_counts<'a>(
    jobs: impl IntoIterator<Item = (&'a str, &'a JobParameters, &'a [String])>,
) -> HashMap<String, usize> {
    let mut n: HashMap<String, usize> = HashMap::new();
    for (key, p, inputs) in jobs {
        let own = p.particles().or_else(|| inputs.iter().find_map(|i| n.get(i).copied()));
        if let Some(v) = own {
            n.insert(key.to_string(), v);
        }
    }
    n
}

/// Estimated CPU seconds and memory of each job of `jobs` (by key), with `model`.
pub fn estimate(jobs: &[JobSpec], model: &CostModel) -> HashMap<String, (f64, f64)> {
    let parsed: Vec<(&JobSpec, Option<JobParameters>)> =
        jobs.iter().map(|j| (j, JobParameters::from_json(j.kind, &j.parameters).ok())).collect();
    let n = particle_counts(
        parsed.iter().filter_map(|(j, p)| p.as_ref().map(|p| (j.key.as_str(), p, j.inputs.as_slice()))),
    );
    parsed
        .iter()
        .map(|(j, p)| {
            let nj = n.get(&j.key).copied().unwrap_or(0);
            let w = p.as_ref().map(|p| p.work(nj, j.point)).unwrap_or(0.0);
            let on = p.as_ref().map(integrator).unwrap_or_default();
            let scale = p.as_ref().map(|p| Scale::of(p, nj, j.point)).unwrap_or_default();
            (j.key.clone(), (model.seconds_on(j.kind, on, w, scale), memory_bytes(j.kind, nj)))
        })
        .collect()
}

/// Wall time of running the jobs `todo` (key → CPU seconds) of graph `jobs` on `threads`
/// kernel threads: the larger of the work spread over the threads and the longest chain of
/// dependent jobs still to run (a job cannot start before its inputs end).
pub fn wall_seconds(jobs: &[JobSpec], todo: &HashMap<String, f64>, threads: usize) -> f64 {
    let total: f64 = todo.values().sum();
    let mut finish: HashMap<&str, f64> = HashMap::new();
    let mut longest = 0.0f64;
    for j in jobs {
        let start = j.inputs.iter().filter_map(|i| finish.get(i.as_str()).copied()).fold(0.0, f64::max);
        let end = start + todo.get(&j.key).copied().unwrap_or(0.0);
        longest = longest.max(end);
        finish.insert(j.key.as_str(), end);
    }
    (total / threads.max(1) as f64).max(longest)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_fit_recovers_a_known_coefficient_and_falls_back_below_the_minimum() {
        // synthetic: t = 3e-6 · w with ±10 % noise that sums to zero
        let noise = [1.1, 0.9, 1.05, 0.95];
        let m: Vec<Measured> = noise
            .iter()
            .enumerate()
            .map(|(i, f)| Measured::new(JobKind::Step, 1e6 * (i + 1) as f64, 3e-6 * 1e6 * (i + 1) as f64 * f))
            .collect();
        let fit = CostModel::fit(&m);
        let c = &fit.coefficients[&JobKind::Step];
        assert_eq!(c.source, Source::Fitted { jobs: 4 });
        // Σ t / Σ w = 3e-6 · (1.1 + 1.8 + 3.15 + 3.8) / 10
        assert!((c.seconds_per_work - 3e-6 * 9.85 / 10.0).abs() < 1e-15, "{}", c.seconds_per_work);
        // two jobs are not enough; bad measurements are ignored
        let few = CostModel::fit(&[m[0], m[1], Measured::new(JobKind::Step, 1.0, f64::NAN)]);
        assert_eq!(few.coefficients[&JobKind::Step].source, Source::BuiltIn);
        assert_eq!(few.coefficients[&JobKind::Step], CostModel::built_in().coefficients[&JobKind::Step]);
    }

    #[test]
    fn work_measures_scale_as_documented() {
        use crate::protocol::prepare::OffsetSchedule;
        use crate::protocol::GridPoint;
        let at = |dphi| GridPoint { dphi: Some(dphi), ..GridPoint::default() };
        let step = |n, dphi| {
            let p = crate::protocol::step::StepParameters {
                t_max: 1e4,
                dt: 0.1,
                ..crate::protocol::step::StepParameters::new(1e-4)
            };
            JobParameters::Step(p).work(n, at(dphi))
        };
        assert_eq!(step(1, 1e-2), (RELAXATION_TIME / 1e-2) / 0.1, "bounded by the relaxation");
        assert_eq!(step(100, 1e-2), 100.0 * step(1, 1e-2), "the same relaxation time at any N");
        assert_eq!(step(100, 1e-6), 100.0 * 1e4 / 0.1, "bounded by t_max");
        assert_eq!(step(200, 1e-6), 2.0 * step(100, 1e-6), "∝ N");
        let modes = |n| {
            JobParameters::Modes(crate::protocol::modes::ModesJobParameters {
                gamma: 1e-4,
                potential: Default::default(),
            })
            .work(n, at(1e-3))
        };
        assert_eq!(modes(200) / modes(100), 8.0, "∝ N³");
        let s = OffsetSchedule { relative_step: 0.1, min_step: 1e-6, max_step: 1e-3 };
        assert_eq!(s.walk_steps(5e-6), 5.0);
        assert!(s.walk_steps(1e-2) > s.walk_steps(1e-3));
        // the protocols' own constants, per protocol (docs/engine.md)
        let built: Vec<f64> = JobKind::ALL.into_iter().map(built_in).collect();
        assert_eq!(built, [1.8e-2, 8.0e-6, 8.0e-6, 3.0e-8, 2.5e-8, 2.0e-10, 2.0e-6]);
    }

    #[test]
    fn recorded_force_evaluations_correct_each_integrator_separately() {
        // Euler step jobs that did 1/20 of the predicted evaluations, RKC ones 2×, both at
        // 2e-8 s per particle-evaluation
        let job = |integrator, predicted: f64, ratio: f64| {
            let n = 256.0;
            let recorded = predicted * ratio;
            Measured {
                kind: JobKind::Step,
                work: n * predicted,
                seconds: 2e-8 * n * recorded,
                integrator,
                evaluations: Some((recorded, predicted)),
                scale: Scale { n, ..Scale::default() },
            }
        };
        let m: Vec<Measured> = (1..=3)
            .flat_map(|i| {
                let p = 1e5 * i as f64;
                [job(Integrator::Euler, p, 0.05), job(Integrator::Rkc, p / 50.0, 2.0)]
            })
            .collect();
        let fit = CostModel::fit(&m);
        let c = &fit.coefficients[&JobKind::Step];
        assert!((c.seconds_per_work / 2e-8 - 1.0).abs() < 1e-12, "{}", c.seconds_per_work);
        let euler = fit.evaluation_factor(JobKind::Step, Integrator::Euler);
        let rkc = fit.evaluation_factor(JobKind::Step, Integrator::Rkc);
        assert_eq!(euler.source, Source::Fitted { jobs: 3 });
        assert!((euler.factor - 0.05).abs() < 1e-12 && (rkc.factor - 2.0).abs() < 1e-12);
        // a new job is priced at what such jobs really did
        for j in &m {
            let (predicted_seconds, real) = (fit.seconds_on(j.kind, j.integrator, j.work, j.scale), j.seconds);
            assert!((predicted_seconds / real - 1.0).abs() < 1e-9, "{predicted_seconds} vs {real}");
        }
        // oscillatory has no records: built in
        let built_in = CostModel::built_in().evaluation_factor(JobKind::Oscillatory, Integrator::Rkc);
        assert_eq!(fit.evaluation_factor(JobKind::Oscillatory, Integrator::Rkc), built_in);
        assert_eq!(built_in.source, Source::BuiltIn);
    }

    #[test]
    fn jobs_that_end_at_once_do_not_set_the_evaluation_factor() {
        // 24 jobs of half a million evaluations on recorded = predicted (|δφ|/1e-3)^−0.5, and
        // 6 below jamming at |δφ| = 1e-2 that stop after a thousand (the unstressed runs of an
        // oscillatory sample): an unweighted fit of the logarithms would bend the δφ exponent
        // to fit those; weighted by the recorded evaluations it stays the law's
        let mut jobs = Vec::new();
        let job = |scale: Scale, recorded: f64, predicted: f64| Measured {
            kind: JobKind::Oscillatory,
            work: scale.n * predicted,
            seconds: 2e-8 * scale.n * recorded,
            integrator: Integrator::Rkc,
            evaluations: Some((recorded, predicted)),
            scale,
        };
        for dphi in [1e-4, 1e-3, 1e-2] {
            for seed in 0..8 {
                let scale = Scale { n: 256.0, dphi, strain: 1e-4 };
                let predicted = 5e5 * (1.0 + 0.1 * seed as f64);
                jobs.push(job(scale, predicted * (dphi / 1e-3).powf(-0.5), predicted));
            }
        }
        for _ in 0..6 {
            jobs.push(job(Scale { n: 256.0, dphi: 1e-2, strain: 1e-4 }, 1e3, 5e5));
        }
        let fit = CostModel::fit(&jobs).evaluation_factor(JobKind::Oscillatory, Integrator::Rkc);
        assert!((fit.exponents[1] + 0.5).abs() < 0.02, "exponents {:?}", fit.exponents);
    }

    #[test]
    fn the_evaluation_factor_recovers_known_exponents_and_carries_them_to_a_new_size() {
        // recorded = predicted · 3 (N/128)^0.7 (|δφ|/1e-3)^−0.4 (|γ|/1e-4)^0.2, with a
        // deterministic ±5 % wobble, on the README's grid at N = 128 and 256 (not the paper's)
        let law = |s: Scale| 3.0 * (s.n / 128.0).powf(0.7) * (s.dphi / 1e-3).powf(-0.4) * (s.strain / 1e-4).powf(0.2);
        let mut jobs = Vec::new();
        let mut i = 0;
        for n in [128.0, 256.0] {
            for dphi in [1e-3, 1e-2] {
                for strain in [1e-4, 1e-2] {
                    for seed in 0..4 {
                        let scale = Scale { n, dphi, strain };
                        let wobble = 1.0 + 0.05 * [1.0, -1.0, 0.5, -0.5][(i + seed) % 4];
                        let predicted = 1e5 * (seed + 1) as f64;
                        jobs.push(Measured {
                            kind: JobKind::Step,
                            work: n * predicted,
                            seconds: 2e-8 * n * predicted * law(scale) * wobble,
                            integrator: Integrator::Rkc,
                            evaluations: Some((predicted * law(scale) * wobble, predicted)),
                            scale,
                        });
                    }
                    i += 1;
                }
            }
        }
        let fit = CostModel::fit(&jobs).evaluation_factor(JobKind::Step, Integrator::Rkc);
        assert_eq!(fit.source, Source::Fitted { jobs: 32 });
        for (e, want) in fit.exponents.iter().zip([0.7, -0.4, 0.2]) {
            assert!((e - want).abs() < 0.03, "exponents {:?}", fit.exponents);
        }
        // carried to N = 1156 (outside the fitted sizes): within 10 % of the law
        let far = Scale { n: 1156.0, dphi: 1e-4, strain: 1e-2 };
        assert!((fit.at(far) / law(far) - 1.0).abs() < 0.1, "{} vs {}", fit.at(far), law(far));
        // one size only: no exponent on N, and the others still found
        let small: Vec<Measured> = jobs.iter().copied().filter(|m| m.scale.n == 128.0).collect();
        let one = CostModel::fit(&small).evaluation_factor(JobKind::Step, Integrator::Rkc);
        assert_eq!(one.exponents[0], 0.0);
        assert!((one.exponents[1] + 0.4).abs() < 0.03 && (one.exponents[2] - 0.2).abs() < 0.03, "{:?}", one.exponents);
        // an exponent the data would push past ±MAX_EXPONENT is held there
        let steep: Vec<Measured> = small
            .iter()
            .map(|m| {
                let (r, p) = m.evaluations.unwrap();
                Measured { evaluations: Some((r * (m.scale.dphi / 1e-3).powf(-5.0), p)), ..*m }
            })
            .collect();
        let held = CostModel::fit(&steep).evaluation_factor(JobKind::Step, Integrator::Rkc);
        assert_eq!(held.exponents[1], -MAX_EXPONENT);
    }

    #[test]
    fn wall_time_is_the_spread_work_or_the_longest_chain() {
        let spec = |k: &str, inputs: &[&str]| JobSpec {
            key: k.into(),
            kind: JobKind::Step,
            seed: 1,
            point: GridPoint::default(),
            parameters: String::new(),
            inputs: inputs.iter().map(|s| s.to_string()).collect(),
        };
        let jobs = vec![spec("a", &[]), spec("b", &["a"]), spec("c", &["a"]), spec("d", &[])];
        let t: HashMap<String, f64> =
            [("a", 10.0), ("b", 5.0), ("c", 1.0), ("d", 2.0)].into_iter().map(|(k, v)| (k.to_string(), v)).collect();
        assert_eq!(wall_seconds(&jobs, &t, 1), 18.0);
        assert_eq!(wall_seconds(&jobs, &t, 4), 15.0, "a then b");
        // a done already: only b, c, d remain
        let rest: HashMap<String, f64> = t.iter().filter(|(k, _)| *k != "a").map(|(k, v)| (k.clone(), *v)).collect();
        assert_eq!(wall_seconds(&jobs, &rest, 4), 5.0);
    }
}
