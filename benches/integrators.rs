//! The two integrators of the overdamped equation on the same packing in one run
//! (docs/benchmarks.md, "Euler and RKC"): step-strain relaxations `G(t)` of the trained N = 256
//! packing of the accuracy tests (seed 1, δφ = 1e-4, `tests/data/n256/`) at γ = 1e-6 and 1e-2
//! to `t = 1e3`, and one cycle of oscillatory shear at ω = 1e-2, γ0 = 1e-4, each on explicit
//! Euler (`Δt = 0.05`; `Δt ≤ 0.1` per cycle) and on RKC (default tolerance).
//!
//! Besides criterion's statistics each case prints its force evaluations once. The full runs
//! (to `t = 1e5`, N = 256 and 1156, with the errors against the reference) are the script
//! `examples/integrator_accuracy.rs`, whose wall times come from the same process.
//!
//! Run: `cargo bench --bench integrators` (about two minutes).

use criterion::{criterion_group, criterion_main, Criterion, SamplingMode};
use jamrheo::io::packing::read_packing;
use jamrheo::kernel::Configuration;
use jamrheo::protocol::oscillatory::{oscillatory_shear, OscillatoryParameters};
use jamrheo::protocol::step::{step_strain, StepParameters};
use std::hint::black_box;
use std::path::Path;
use std::sync::OnceLock;
use std::time::Duration;

fn packing() -> &'static Configuration {
    static P: OnceLock<Configuration> = OnceLock::new();
    P.get_or_init(|| {
        let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/n256/dphi_1e-4.h5");
        read_packing(&path).unwrap().configuration
    })
}

fn step(gamma: f64, rkc: bool) -> StepParameters {
    let p = StepParameters { t_max: 1e3, ..StepParameters::new(gamma) };
    if rkc {
        p.with_rkc(None)
    } else {
        p
    }
}

fn cycle(rkc: bool) -> OscillatoryParameters {
    let mut p = OscillatoryParameters::new(1e-4, 1e-2);
    p.quasi_static_reference = false;
    p.max_cycles = 1;
    p.averaging_cycles = 1;
    if rkc {
        p.with_rkc(None)
    } else {
        p
    }
}

fn integrators(c: &mut Criterion) {
    for gamma in [1e-6, 1e-2] {
        let mut g = c.benchmark_group(format!("step_strain_n256_dphi1e-4_gamma{gamma:e}_t1e3"));
        g.sampling_mode(SamplingMode::Flat).sample_size(10).measurement_time(Duration::from_secs(10));
        for (name, rkc) in [("euler", false), ("rkc", true)] {
            let r = step_strain(step(gamma, rkc), packing().clone()).unwrap();
            println!("step γ {gamma:e} {name}: {} force evaluations, {} steps", r.force_evaluations, r.steps);
            g.bench_function(name, |b| b.iter(|| black_box(step_strain(step(gamma, rkc), packing().clone()).unwrap())));
        }
        g.finish();
    }
    let mut g = c.benchmark_group("oscillatory_n256_dphi1e-4_omega1e-2_one_cycle");
    g.sampling_mode(SamplingMode::Flat).sample_size(10).measurement_time(Duration::from_secs(10));
    for (name, rkc) in [("euler", false), ("rkc", true)] {
        let r = oscillatory_shear(cycle(rkc), packing().clone()).unwrap();
        println!("oscillatory {name}: {} force evaluations", r.force_evaluations);
        g.bench_function(name, |b| b.iter(|| black_box(oscillatory_shear(cycle(rkc), packing().clone()).unwrap())));
    }
    g.finish();
}

criterion_group!(benches, integrators);
criterion_main!(benches);
