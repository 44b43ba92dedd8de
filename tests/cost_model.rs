//! The cost model (`engine::cost`, what `jamrheo plan` prints) against the work really done.
//! Its built-in calibration is fitted to the records of `src/engine/calibration/`: the
//! README's example campaign run to completion with the default `t_max` at N = 128 (4 seeds)
//! and N = 256 (2 seeds), on Euler and on RKC (`benches/cost_model.sh`), and a sample of the
//! paper campaigns' own jobs at N = 1156 (`benches/paper_sample.sh`), every succeeded job with
//! its parameters, grid point, recorded force evaluations and CPU seconds.
//!
//! Per protocol and per integrator: the built-in calibration plans each of those campaigns
//! within 2× of its recorded CPU time at every N; the model fitted to the N = 128 jobs alone
//! (what `plan` prints once a smaller campaign has run) plans the N = 256 jobs within 2×.

use jamrheo::engine::cost::{self, CostModel, Measured, Recorded, Scale};
use jamrheo::engine::graph::JobKind;
use jamrheo::protocol::parameters::Integrator;
use std::collections::BTreeMap;
use std::path::Path;

/// One recorded job, its work measure and scale worked out as `plan` does.
struct Job {
    kind: JobKind,
    n: usize,
    integrator: Integrator,
    work: f64,
    scale: Scale,
    cpu_seconds: f64,
    measured: Measured,
}

fn recorded(file: &str) -> Vec<Job> {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("src/engine/calibration").join(file);
    let text = std::fs::read_to_string(path).unwrap();
    cost::recorded_jobs(&text)
        .unwrap()
        .into_iter()
        .map(|Recorded { measured: m, n }| Job {
            kind: m.kind,
            n,
            integrator: m.integrator,
            work: m.work,
            scale: m.scale,
            cpu_seconds: m.seconds,
            measured: m,
        })
        .collect()
}

fn measured(j: &Job) -> Measured {
    j.measured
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
    let jobs = recorded("readme.json");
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
        jobs.iter()
            .filter(|j| matches!(j.kind, JobKind::Step | JobKind::Oscillatory))
            .all(|j| j.measured.evaluations.is_some()),
        "every overdamped job recorded its force evaluations"
    );
}

#[test]
fn the_model_fitted_at_n128_plans_n256_within_twice_its_cpu_time() {
    let jobs = recorded("readme.json");
    let small: Vec<Measured> = jobs.iter().filter(|j| j.n == 128).map(measured).collect();
    let model = CostModel::fit(&small);
    for (k, f) in &model.evaluations {
        eprintln!("{k}: factor {:.3} exponents {:?} ({:?})", f.factor, f.exponents, f.source);
    }
    let large: Vec<&Job> = jobs.iter().filter(|j| j.n == 256).collect();
    within_twice("fitted at N = 128", &totals(&large, &model));
}

#[test]
fn the_built_in_calibration_plans_every_recorded_campaign_within_twice_its_cpu_time() {
    let model = CostModel::built_in();
    for (k, f) in &model.evaluations {
        eprintln!("built in, {k}: factor {:.3} exponents {:?}", f.factor, f.exponents);
    }
    let readme = recorded("readme.json");
    within_twice("built in, README campaign", &totals(&readme.iter().collect::<Vec<_>>(), &model));
    let sample = recorded("paper-sample.json");
    let kinds: std::collections::BTreeSet<&str> = sample.iter().map(|j| j.kind.as_str()).collect();
    assert_eq!(kinds.len(), 6, "the paper sample holds every protocol of the paper campaigns: {kinds:?}");
    assert!(sample.iter().all(|j| j.n == 1156), "the paper sample is at N = 1156");
    within_twice("built in, paper sample", &totals(&sample.iter().collect::<Vec<_>>(), &model));
}
