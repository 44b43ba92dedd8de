//! Cost model of jobs: what `jamrheo plan` (and `submit --dry-run`) estimates before anything
//! runs. Each protocol has a *work measure* `w` computed from a job's parameters and its `N`
//! alone, and the CPU time of a job is modelled as `t = c · w` with one coefficient `c` per
//! protocol (seconds per unit of work):
//!
//! | protocol | work measure `w` ([`crate::protocol::Protocol::work`]) |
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
//! corrected by the factor `φ = Σ E_recorded / Σ E_predicted` over the succeeded jobs that
//! recorded them (at least [`MIN_FIT_JOBS`]; else 1): a relaxation that converges long before
//! `τ_δφ`, or an RKC run that needs fewer stages than the built-in rule, is priced at what such
//! jobs did. The seconds per unit of work are then fitted to the work measure with the recorded
//! evaluations in place of the predicted ones, `c = Σ t / Σ w·(E_recorded/E_predicted)`, and a
//! job is priced `c · φ · w`. Else
//! the built-in calibration ([`crate::protocol::Protocol::SECONDS_PER_WORK`]), measured on this kernel (docs/engine.md says
//! where and when). Memory per job is the process plus the bound `submit` checks ([`memory_bytes`]).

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

/// The built-in coefficient of `kind` ([`crate::protocol::Protocol::SECONDS_PER_WORK`]).
pub fn built_in(kind: JobKind) -> f64 {
    kind.descriptor().seconds_per_work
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
}

impl Measured {
    /// A job without recorded force evaluations.
    pub fn new(kind: JobKind, work: f64, seconds: f64) -> Self {
        Self { kind, work, seconds, integrator: Integrator::Euler, evaluations: None }
    }

    /// The correction `E_recorded/E_predicted` of its work (1 without records).
    fn correction(&self) -> f64 {
        match self.evaluations {
            Some((r, p)) if r.is_finite() && p.is_finite() && r > 0.0 && p > 0.0 => r / p,
            _ => 1.0,
        }
    }
}

/// The integrator of a job's parameters (Euler for the protocols without one).
pub fn integrator(p: &JobParameters) -> Integrator {
    match p {
        JobParameters::Step(p) => p.integrator,
        JobParameters::Oscillatory(p) => p.integrator,
        _ => Integrator::Euler,
    }
}

/// The force evaluations the work measure of an overdamped job predicts (`None` for the other
/// protocols).
pub fn predicted_evaluations(p: &JobParameters, point: GridPoint) -> Option<f64> {
    match p {
        JobParameters::Step(p) => Some(crate::protocol::step::predicted_evaluations(p, point)),
        JobParameters::Oscillatory(p) => Some(crate::protocol::oscillatory::predicted_evaluations(p)),
        _ => None,
    }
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

/// The correction of the predicted force evaluations of one protocol on one integrator.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct EvaluationFactor {
    /// `φ = Σ E_recorded / Σ E_predicted` (1 when built in).
    pub factor: f64,
    pub source: Source,
}

/// Coefficients for every protocol.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct CostModel {
    pub coefficients: BTreeMap<JobKind, Coefficient>,
    /// Per overdamped protocol and integrator ([`integrator_key`]): the evaluation factor.
    pub evaluations: BTreeMap<String, EvaluationFactor>,
}

impl CostModel {
    /// The built-in calibration alone.
    pub fn built_in() -> Self {
        Self::fit(&[])
    }

    /// Fits `c = Σ t / Σ w` per protocol with at least [`MIN_FIT_JOBS`] measurements (finite,
    /// positive work and time; the work corrected by the recorded force evaluations), and the
    /// evaluation factor per protocol and integrator (module docs); the built-in values for the
    /// others.
    pub fn fit(measured: &[Measured]) -> Self {
        let mut sums: HashMap<JobKind, (usize, f64, f64)> = HashMap::new();
        let mut evaluations: HashMap<String, (usize, f64, f64)> = HashMap::new();
        for m in
            measured.iter().filter(|m| m.work.is_finite() && m.work > 0.0 && m.seconds.is_finite() && m.seconds > 0.0)
        {
            let e = sums.entry(m.kind).or_default();
            e.0 += 1;
            e.1 += m.seconds;
            e.2 += m.work * m.correction();
            if let Some((r, p)) = m.evaluations.filter(|(r, p)| r.is_finite() && p.is_finite() && *r > 0.0 && *p > 0.0)
            {
                let f = evaluations.entry(integrator_key(m.kind, m.integrator)).or_default();
                f.0 += 1;
                f.1 += r;
                f.2 += p;
            }
        }
        let evaluations = evaluations
            .into_iter()
            .filter(|(_, (jobs, _, _))| *jobs >= MIN_FIT_JOBS)
            .map(|(k, (jobs, r, p))| (k, EvaluationFactor { factor: r / p, source: Source::Fitted { jobs } }))
            .collect();
        let coefficients = JobKind::ALL
            .into_iter()
            .map(|k| {
                let c = match sums.get(&k) {
                    Some(&(jobs, t, w)) if jobs >= MIN_FIT_JOBS => {
                        Coefficient { seconds_per_work: t / w, source: Source::Fitted { jobs } }
                    }
                    _ => Coefficient { seconds_per_work: built_in(k), source: Source::BuiltIn },
                };
                (k, c)
            })
            .collect();
        Self { coefficients, evaluations }
    }

    /// The evaluation factor of `kind` on `integrator` (1, built in, without records).
    pub fn evaluation_factor(&self, kind: JobKind, integrator: Integrator) -> EvaluationFactor {
        self.evaluations
            .get(&integrator_key(kind, integrator))
            .cloned()
            .unwrap_or(EvaluationFactor { factor: 1.0, source: Source::BuiltIn })
    }

    /// Estimated CPU seconds of a job with work measure `w` (Euler, or no integrator).
    pub fn seconds(&self, kind: JobKind, w: f64) -> f64 {
        self.seconds_on(kind, Integrator::Euler, w)
    }

    /// Estimated CPU seconds of a job of `kind` on `integrator` with work measure `w`.
    pub fn seconds_on(&self, kind: JobKind, integrator: Integrator, w: f64) -> f64 {
        self.coefficients[&kind].seconds_per_work * self.evaluation_factor(kind, integrator).factor * w
    }
}

/// `N` of every job of a graph (from the prepare/packing parameters up its inputs), by key.
/// Jobs are listed inputs first (as [`super::graph::expand`] and the store list them).
pub fn particle_counts<'a>(
    jobs: impl IntoIterator<Item = (&'a str, &'a JobParameters, &'a [String])>,
) -> HashMap<String, usize> {
    let mut n: HashMap<String, usize> = HashMap::new();
    for (key, p, inputs) in jobs {
        let own = match p {
            JobParameters::Prepare(p) | JobParameters::Packing(p) => Some(p.n),
            _ => inputs.iter().find_map(|i| n.get(i).copied()),
        };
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
            let w = p.as_ref().map(|p| p.work(nj, j.point())).unwrap_or(0.0);
            let on = p.as_ref().map(integrator).unwrap_or_default();
            (j.key.clone(), (model.seconds_on(j.kind, on, w), memory_bytes(j.kind, nj)))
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
        assert_eq!(few.coefficients[&JobKind::Step].seconds_per_work, built_in(JobKind::Step));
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
        // the built-in calibration, per protocol (docs/engine.md)
        let built: Vec<f64> = JobKind::ALL.into_iter().map(built_in).collect();
        assert_eq!(built, [1.8e-2, 8.0e-6, 8.0e-6, 3.0e-8, 2.5e-8, 2.0e-10]);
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
            let (predicted_seconds, real) = (fit.seconds_on(j.kind, j.integrator, j.work), j.seconds);
            assert!((predicted_seconds / real - 1.0).abs() < 1e-9, "{predicted_seconds} vs {real}");
        }
        // oscillatory has no records: built in
        assert_eq!(fit.evaluation_factor(JobKind::Oscillatory, Integrator::Rkc).source, Source::BuiltIn);
    }

    #[test]
    fn wall_time_is_the_spread_work_or_the_longest_chain() {
        let spec = |k: &str, inputs: &[&str]| JobSpec {
            key: k.into(),
            kind: JobKind::Step,
            seed: 1,
            dphi: None,
            gamma: None,
            omega: None,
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
