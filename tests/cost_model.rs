//! The cost model (`engine::cost`, what `jamrheo plan` prints) against the work really done:
//! the README's example campaign run to completion with the default `t_max` at N = 128 (4 seeds)
//! and N = 256 (2 seeds), on Euler and on RKC, recorded by `benches/cost_model.sh` in
//! `tests/data/cost/readme.json` (every succeeded job: parameters, grid point, recorded force
//! evaluations, CPU seconds on the 2-vCPU VM this project is developed on).
//!
//! Per protocol and per integrator, the model fitted to the N = 128 jobs (what `plan` prints once
//! a smaller campaign has run) plans the N = 256 jobs within 2× of their recorded CPU time. The
//! built-in calibration does not yet: on these records it plans 1.5–21× too little
//! (docs/engine.md, "Plan and cost model").

use jamrheo::engine::cost::{self, CostModel, Measured, Scale};
use jamrheo::engine::graph::{JobKind, JobParameters};
use jamrheo::protocol::parameters::Integrator;
use jamrheo::protocol::{Axis, GridPoint};
use serde_json::Value;
use std::collections::{BTreeMap, HashMap};
use std::path::Path;

/// One recorded job, its work measure and scale worked out as `plan` does.
struct Job {
    kind: JobKind,
    n: usize,
    integrator: Integrator,
    work: f64,
    scale: Scale,
    predicted: Option<f64>,
    recorded: Option<f64>,
    cpu_seconds: f64,
}

fn recorded() -> Vec<Job> {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/cost/readme.json");
    let data: Value = serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap();
    let rows = data["jobs"].as_array().unwrap();
    let parsed: Vec<(String, JobKind, JobParameters, Vec<String>, &Value)> = rows
        .iter()
        .map(|r| {
            let kind: JobKind = r["kind"].as_str().unwrap().parse().unwrap();
            let p = JobParameters::from_json(kind, &r["parameters"].to_string()).unwrap();
            let inputs = r["inputs"].as_array().unwrap().iter().map(|i| i.as_str().unwrap().to_string()).collect();
            (r["key"].as_str().unwrap().to_string(), kind, p, inputs, r)
        })
        .collect();
    let n: HashMap<String, usize> =
        cost::particle_counts(parsed.iter().map(|(k, _, p, i, _)| (k.as_str(), p, i.as_slice())));
    parsed
        .iter()
        .map(|(key, kind, p, _, r)| {
            let mut point = GridPoint::default();
            for axis in Axis::ALL {
                *point.get_mut(axis) = r[axis.field()].as_f64();
            }
            let nj = n[key];
            Job {
                kind: *kind,
                n: nj,
                integrator: cost::integrator(p),
                work: p.work(nj, point),
                scale: Scale::of(p, nj, point),
                predicted: cost::predicted_evaluations(p, point),
                recorded: r["force_evaluations"].as_f64(),
                cpu_seconds: r["cpu_seconds"].as_f64().unwrap(),
            }
        })
        .collect()
}

fn measured(j: &Job) -> Measured {
    Measured {
        kind: j.kind,
        work: j.work,
        seconds: j.cpu_seconds,
        integrator: j.integrator,
        evaluations: j.recorded.zip(j.predicted),
        scale: j.scale,
    }
}

/// `(planned, recorded)` CPU seconds per (protocol, integrator, N) of `jobs` under `model`.
fn totals(jobs: &[&Job], model: &CostModel) -> BTreeMap<(String, &'static str, usize), (f64, f64)> {
    let mut t: BTreeMap<(String, &'static str, usize), (f64, f64)> = BTreeMap::new();
    for j in jobs {
        let e = t.entry((j.kind.as_str().to_string(), j.integrator.as_str(), j.n)).or_default();
        e.0 += model.seconds_on(j.kind, j.integrator, j.work, j.scale);
        e.1 += j.cpu_seconds;
    }
    t
}

fn within_twice(label: &str, t: &BTreeMap<(String, &'static str, usize), (f64, f64)>) {
    for ((kind, integrator, n), (planned, real)) in t {
        eprintln!("{label}: {kind} {integrator} N = {n}: planned {planned:.1} s, recorded {real:.1} s");
    }
    for ((kind, integrator, n), (planned, real)) in t {
        let ratio = planned / real;
        assert!(
            (0.5..=2.0).contains(&ratio),
            "{label}: {kind} on {integrator} at N = {n}: planned {planned:.1} s against {real:.1} s recorded ({ratio:.2}×)"
        );
    }
}

#[test]
fn the_recorded_campaign_covers_every_protocol_size_and_integrator() {
    let jobs = recorded();
    for n in [128, 256] {
        for (kind, integrator) in [
            (JobKind::Prepare, Integrator::Euler),
            (JobKind::Packing, Integrator::Euler),
            (JobKind::Step, Integrator::Euler),
            (JobKind::Step, Integrator::Rkc),
            (JobKind::Oscillatory, Integrator::Euler),
            (JobKind::Oscillatory, Integrator::Rkc),
        ] {
            let count = jobs.iter().filter(|j| j.n == n && j.kind == kind && j.integrator == integrator).count();
            assert!(count >= 2, "N = {n} {kind:?} {integrator:?}: {count} jobs");
        }
    }
    assert!(
        jobs.iter().filter(|j| j.predicted.is_some()).all(|j| j.recorded.is_some()),
        "every overdamped job recorded its force evaluations"
    );
}

#[test]
fn the_model_fitted_at_n128_plans_n256_within_twice_its_cpu_time() {
    let jobs = recorded();
    let small: Vec<Measured> = jobs.iter().filter(|j| j.n == 128).map(measured).collect();
    let model = CostModel::fit(&small);
    for (k, f) in &model.evaluations {
        eprintln!("{k}: factor {:.3} exponents {:?} ({:?})", f.factor, f.exponents, f.source);
    }
    let large: Vec<&Job> = jobs.iter().filter(|j| j.n == 256).collect();
    within_twice("fitted at N = 128", &totals(&large, &model));
}
