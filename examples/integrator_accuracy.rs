//! The accuracy and the cost of the two integrators of the overdamped equation on the same
//! packings in one run (docs/benchmarks.md, "Euler and RKC"): step strain to `t = 1e5` and
//! oscillatory shear, Euler against RKC, both against a reference.
//!
//! `cargo run --release --example integrator_accuracy -- [step|oscillatory|all] [N] [T_MAX]`
//! (default `all 256 1e5`).
//!
//! Step strain, per `δφ ∈ {1e-4, 1e-3}` × `γ ∈ {1e-6, 1e-2}`: the protocol on Euler
//! (`Δt = 0.05`) and on RKC (default tolerance, and a tight one, 1e-8); the reference is
//! Euler at `Δt = 0.025, 0.0125, 0.00625`, Richardson-extrapolated to second order,
//! `(8 G_{h/4} − 6 G_{h/2} + G_h)/3`, at the recorded times up to `t = 1e4`, and the tight RKC
//! run beyond it (its distance to the Richardson value is printed). Exponents over the window
//! `[10, 1e3]`; `ΔE(t)` relative to the tight run over the same window.
//!
//! Oscillatory shear, per `ω ∈ {1e-2, 1e-3}` × `γ0 ∈ {1e-4, 1e-2}` at `δφ = 1e-3`: Euler at
//! `M` (`Δt ≤ 0.1`) and `2M` steps per cycle and their Richardson value `2 G(2M) − G(M)`, and
//! RKC on 256 nodes per cycle.

use jamrheo::kernel::overdamped::{FixedStrain, Overdamped};
use jamrheo::kernel::{Configuration, Interaction};
use jamrheo::protocol::oscillatory::{oscillatory_shear, OscillatoryParameters, OscillatoryResult};
use jamrheo::protocol::prepare::{prepare, PrepareParameters};
use jamrheo::protocol::step::{step_strain, Observable, StepParameters, StepResult};
use std::time::Instant;

/// Largest time of the Richardson reference.
const T_REFERENCE: f64 = 1e4;

/// `G(t)` by Euler at `dt` from the post-step configuration at `times` (multiples of `dt`).
fn euler_modulus(packing: &Configuration, gamma: f64, dt: f64, times: &[f64]) -> Vec<f64> {
    let mut cfg = packing.clone();
    cfg.shear_affinely(gamma);
    let mut field = Interaction::new(Default::default());
    let mut euler = Overdamped::new();
    let mut ev = euler.evaluate(&mut field, &cfg);
    let mut steps = 0u64;
    times
        .iter()
        .map(|&t| {
            let target = (t / dt).round() as u64;
            while steps < target {
                ev = euler.step(&mut field, &mut cfg, &FixedStrain, steps as f64 * dt, dt);
                steps += 1;
            }
            ev.shear_stress / gamma
        })
        .collect()
}

fn beta(r: &StepResult, o: Observable) -> f64 {
    r.fit(o, 10.0, 1e3).map_or(f64::NAN, |f| -f.slope)
}

fn timed<T>(f: impl FnOnce() -> T) -> (T, f64) {
    let t = Instant::now();
    let v = f();
    (v, t.elapsed().as_secs_f64())
}

fn step_case(packing: &Configuration, dphi: f64, gamma: f64, t_max: f64) {
    let p = StepParameters { t_max, ..StepParameters::new(gamma) };
    let (euler, t_euler) = timed(|| step_strain(p.clone(), packing.clone()).unwrap());
    let (rkc, t_rkc) = timed(|| step_strain(p.clone().with_rkc(None), packing.clone()).unwrap());
    let (tight, _) = timed(|| step_strain(p.clone().with_rkc(Some(1e-8)), packing.clone()).unwrap());
    let n = rkc.samples.len() - 1;
    assert_eq!(n, euler.samples.len() - 1);
    let times: Vec<f64> = rkc.samples[1..n].iter().map(|s| s.time).filter(|&t| t <= T_REFERENCE).collect();
    let (levels, t_reference) = timed(|| [0.025, 0.0125, 0.00625].map(|dt| euler_modulus(packing, gamma, dt, &times)));
    let reference: Vec<f64> =
        (0..times.len()).map(|i| (8.0 * levels[2][i] - 6.0 * levels[1][i] + levels[0][i]) / 3.0).collect();
    let g = |r: &StepResult, i: usize| r.samples[1 + i].modulus;
    let max_over = |f: &dyn Fn(usize) -> Option<f64>| (0..n - 1).filter_map(f).fold(0.0f64, f64::max);
    let m = times.len();
    let rkc_ref = max_over(&|i| (i < m).then(|| (g(&rkc, i) - reference[i]).abs()));
    let tight_ref = max_over(&|i| (i < m).then(|| (g(&tight, i) - reference[i]).abs()));
    let euler_ref = max_over(&|i| (i < m).then(|| (g(&euler, i) - reference[i]).abs()));
    let rkc_tight = max_over(&|i| Some((g(&rkc, i) - g(&tight, i)).abs()));
    let euler_tight_late =
        max_over(&|i| (rkc.samples[1 + i].time >= 100.0).then(|| (g(&euler, i) - g(&tight, i)).abs()));
    let rkc_euler_late = max_over(&|i| (rkc.samples[1 + i].time >= 100.0).then(|| (g(&rkc, i) - g(&euler, i)).abs()));
    let rkc_euler = max_over(&|i| Some((g(&rkc, i) - g(&euler, i)).abs()));
    let de = |r: &StepResult| r.delta(Observable::Energy);
    let (de_rkc, de_tight) = (de(&rkc), de(&tight));
    let de_rel = de_rkc
        .iter()
        .zip(&de_tight)
        .filter(|(a, _)| (10.0..=1e3).contains(&a.0))
        .map(|(a, b)| (a.1 / b.1 - 1.0).abs())
        .fold(0.0f64, f64::max);
    println!(
        "step dphi {dphi:e} gamma {gamma:e}: samples {n} (reference to t = {T_REFERENCE:e}: {m}, {t_reference:.1} s)\n  \
         max|G_rkc - G_ref| {rkc_ref:.2e}  max|G_tight - G_ref| {tight_ref:.2e}  max|G_euler - G_ref| {euler_ref:.2e}\n  \
         max|G_rkc - G_tight| (all t) {rkc_tight:.2e}  max|G_euler - G_tight| (t >= 100) {euler_tight_late:.2e}\n  \
         max|G_rkc - G_euler| all {rkc_euler:.2e}, t >= 100 {rkc_euler_late:.2e}\n  \
         beta_G euler {:.6} rkc {:.6} tight {:.6}; beta_E euler {:.6} rkc {:.6} tight {:.6}; max rel dE_rkc/dE_tight - 1 on [10,1e3] {de_rel:.2e}\n  \
         force evaluations euler {} rkc {} tight {} ({:.1}x fewer); wall euler {t_euler:.2} s rkc {t_rkc:.2} s ({:.1}x); rkc steps {} converged {} by FIRE {}",
        beta(&euler, Observable::Modulus),
        beta(&rkc, Observable::Modulus),
        beta(&tight, Observable::Modulus),
        beta(&euler, Observable::Energy),
        beta(&rkc, Observable::Energy),
        beta(&tight, Observable::Energy),
        euler.force_evaluations,
        rkc.force_evaluations,
        tight.force_evaluations,
        euler.force_evaluations as f64 / rkc.force_evaluations as f64,
        t_euler / t_rkc,
        rkc.steps,
        rkc.converged,
        rkc.terminal_by_minimization,
    );
}

fn oscillatory_case(packing: &Configuration, omega: f64, gamma0: f64) {
    let run = |m: Option<u64>, rkc: bool| -> (OscillatoryResult, f64) {
        let mut p = OscillatoryParameters::new(gamma0, omega);
        p.quasi_static_reference = false;
        p.max_cycles = 20;
        if let Some(m) = m {
            p.steps_per_cycle = m;
        }
        if rkc {
            p = p.with_rkc(None);
        }
        timed(|| oscillatory_shear(p, packing.clone()).unwrap())
    };
    let (e1, t1) = run(None, false);
    let (e2, _) = run(Some(2 * e1.parameters.steps_per_cycle), false);
    let (r, tr) = run(None, true);
    let rich = |f: fn(&OscillatoryResult) -> f64| 2.0 * f(&e2) - f(&e1);
    let (g1, g2) = (rich(|r| r.storage_modulus), rich(|r| r.loss_modulus));
    println!(
        "oscillatory omega {omega:e} gamma0 {gamma0:e}: G' euler {:.6e} rkc {:.6e} richardson {g1:.6e}; G'' euler {:.6e} rkc {:.6e} richardson {g2:.6e}\n  \
         |dG'| rkc-rich {:.2e} euler-rich {:.2e} rkc-euler {:.2e}; |dG''| rkc-rich {:.2e} euler-rich {:.2e} rkc-euler {:.2e}\n  \
         cycles euler {} rkc {}; transient euler {:?} rkc {:?}; class euler {} rkc {}\n  \
         force evaluations euler {} rkc {} ({:.1}x fewer); wall euler {t1:.2} s rkc {tr:.2} s ({:.1}x)",
        e1.storage_modulus,
        r.storage_modulus,
        e1.loss_modulus,
        r.loss_modulus,
        (r.storage_modulus - g1).abs(),
        (e1.storage_modulus - g1).abs(),
        (r.storage_modulus - e1.storage_modulus).abs(),
        (r.loss_modulus - g2).abs(),
        (e1.loss_modulus - g2).abs(),
        (r.loss_modulus - e1.loss_modulus).abs(),
        e1.cycles,
        r.cycles,
        e1.transient_cycles,
        r.transient_cycles,
        e1.reversibility.class.as_str(),
        r.reversibility.class.as_str(),
        e1.force_evaluations,
        r.force_evaluations,
        e1.force_evaluations as f64 / r.force_evaluations as f64,
        t1 / tr,
    );
}

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let what = args.first().map(String::as_str).unwrap_or("all");
    let n: usize = args.get(1).map(|a| a.parse().unwrap()).unwrap_or(256);
    let t_max: f64 = args.get(2).map(|a| a.parse().unwrap()).unwrap_or(1e5);
    let (sample, t_prepare) = timed(|| prepare(PrepareParameters::paper(n, 1, vec![1e-4, 1e-3])).unwrap());
    println!("N = {n}, seed 1: phi_J {:.5}, prepared in {t_prepare:.1} s", sample.phi_j);
    let packing = |dphi: f64| sample.packings.iter().find(|p| p.dphi == dphi).unwrap().configuration.clone();
    if what == "step" || what == "all" {
        for dphi in [1e-4, 1e-3] {
            for gamma in [1e-6, 1e-2] {
                step_case(&packing(dphi), dphi, gamma, t_max);
            }
        }
    }
    if what == "oscillatory" || what == "all" {
        for omega in [1e-2, 1e-3] {
            for gamma0 in [1e-4, 1e-2] {
                oscillatory_case(&packing(1e-3), omega, gamma0);
            }
        }
    }
}
