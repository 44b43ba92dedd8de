//! The two integrators of the overdamped equation on the same packing in one run
//! (docs/benchmarks.md, "Euler and RKC"): a step-strain relaxation `G(t)` of the trained N = 256
//! packing (seed 1, δφ = 1e-3, γ = 1e-6) to `t = 1e3`, on explicit Euler (`Δt = 0.05`) and on
//! RKC (default tolerance), with the same log grid of recorded times.
//!
//! Besides criterion's statistics each group prints its force evaluations once; the full
//! matrix (N = 256 and 1156 to `t = 1e5`, oscillatory shear, errors against the reference) is
//! `examples/integrator_accuracy.rs`.
//!
//! Run: `cargo bench --bench integrators` (about a minute).

use criterion::{criterion_group, criterion_main, Criterion, SamplingMode};
use jamrheo::kernel::Configuration;
use jamrheo::protocol::prepare::{prepare, PrepareParameters};
use jamrheo::protocol::step::{step_strain, StepParameters};
use std::hint::black_box;
use std::sync::OnceLock;
use std::time::Duration;

fn packing() -> &'static Configuration {
    static P: OnceLock<Configuration> = OnceLock::new();
    P.get_or_init(|| prepare(PrepareParameters::paper(256, 1, vec![1e-3])).unwrap().packings[0].configuration.clone())
}

fn parameters(rkc: bool) -> StepParameters {
    let p = StepParameters { t_max: 1e3, ..StepParameters::new(1e-6) };
    if rkc {
        p.with_rkc(None)
    } else {
        p
    }
}

fn integrators(c: &mut Criterion) {
    let mut g = c.benchmark_group("step_strain_n256_t1e3");
    g.sampling_mode(SamplingMode::Flat).sample_size(10).measurement_time(Duration::from_secs(10));
    for (name, rkc) in [("euler", false), ("rkc", true)] {
        let r = step_strain(parameters(rkc), packing().clone()).unwrap();
        println!("{name}: {} force evaluations, {} steps", r.force_evaluations, r.steps);
        g.bench_function(name, |b| b.iter(|| black_box(step_strain(parameters(rkc), packing().clone()).unwrap())));
    }
    g.finish();
}

criterion_group!(benches, integrators);
criterion_main!(benches);
