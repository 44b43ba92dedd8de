//! The accuracy and the cost of the two integrators of the overdamped equation on the same
//! packings in one run (docs/benchmarks.md, "Euler and RKC"): step strain to `t = 1e5` and
//! oscillatory shear, Euler against RKC, both against a reference.
//!
//! `cargo run --release --example integrator_accuracy -- [step|oscillatory|all] [N] [T_MAX]`
//! (default `all 256 1e5`) prepares seed 1 at `N` (or reads the packings of a directory given
//! in its place, as below; a directory with only one of the two runs that one's cases) and
//! prints the comparison with `uptime`; `… -- reference DIR` reads the packings `DIR/dphi_1e-4.h5` and `DIR/dphi_1e-3.h5` instead
//! (`jamrheo prepare --n 256 --seed 1 --dphi 1e-4,1e-3`) and writes the reference, Euler's
//! curves and moduli as `DIR/reference.json`: the fixture `tests/integrator_accuracy.rs` checks
//! RKC against (tests/data/n256/, about 15 minutes on one core).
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
//! RKC at its defaults (256 nodes per cycle read off by dense output).

use jamrheo::io::packing::read_packing;
use jamrheo::kernel::Configuration;
use jamrheo::protocol::oscillatory::{oscillatory_shear, OscillatoryParameters, OscillatoryResult};
use jamrheo::protocol::prepare::{prepare, PrepareParameters};
use jamrheo::protocol::step::{step_strain, Observable, StepParameters, StepResult};
use serde_json::{json, Value};
use std::path::Path;
use std::time::Instant;

#[path = "../benches/support/euler_reference.rs"]
mod euler_reference;
use euler_reference::euler_modulus;

/// Largest time of the Richardson reference.
const T_REFERENCE: f64 = 1e4;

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
    // the runs stop where their mean force reaches the tolerance: compare the common times
    let n = [&euler, &rkc, &tight].map(|r| r.samples.len() - 1).into_iter().min().unwrap();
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

/// The step-strain fixture of one case: the recorded times of the protocol's grid (Euler
/// `Δt = 0.05` to `t_max`), Euler's `G(t)` on them, the Richardson levels and value at
/// `t ≤ T_REFERENCE`, the tight RKC run's `G(t)` and the reference (Richardson, then the tight
/// run), and the tight run's exponents and `ΔE(t)` over `[10, 1e3]`.
fn step_reference(packing: &Configuration, dphi: f64, gamma: f64, t_max: f64) -> Value {
    let p = StepParameters { t_max, ..StepParameters::new(gamma) };
    let euler = step_strain(p.clone(), packing.clone()).unwrap();
    let tight = step_strain(p.with_rkc(Some(1e-8)), packing.clone()).unwrap();
    // each run stops where its mean force reaches the tolerance; the reference is given at the
    // tight run's times (the protocol's grid), Euler's curve at its own
    let curve = |r: &StepResult| -> (Vec<f64>, Vec<f64>) {
        r.samples[1..r.samples.len() - 1].iter().map(|s| (s.time, s.modulus)).unzip()
    };
    let (times, g_tight) = curve(&tight);
    let (euler_times, g_euler) = curve(&euler);
    let head: Vec<f64> = times.iter().copied().filter(|&t| t <= T_REFERENCE).collect();
    let levels = [0.025, 0.0125, 0.00625].map(|dt| euler_modulus(packing, gamma, dt, &head));
    let richardson: Vec<f64> =
        (0..head.len()).map(|i| (8.0 * levels[2][i] - 6.0 * levels[1][i] + levels[0][i]) / 3.0).collect();
    let reference: Vec<f64> = (0..times.len()).map(|i| richardson.get(i).copied().unwrap_or(g_tight[i])).collect();
    let tight_vs_richardson = richardson.iter().zip(&g_tight).map(|(a, b)| (a - b).abs()).fold(0.0f64, f64::max);
    let delta_e: Vec<[f64; 2]> = tight
        .delta(Observable::Energy)
        .into_iter()
        .filter(|(t, _)| (10.0..=1e3).contains(t))
        .map(|(t, v)| [t, v])
        .collect();
    println!(
        "step dphi {dphi:e} gamma {gamma:e}: {} samples, max|G_tight - G_richardson| {tight_vs_richardson:.2e}",
        times.len()
    );
    json!({
        "dphi": dphi,
        "gamma": gamma,
        "t_max": t_max,
        "t_reference": T_REFERENCE,
        "times": times,
        "g_tight": g_tight,
        "euler_times": euler_times,
        "g_euler": g_euler,
        "g_euler_terminal": euler.terminal().modulus,
        "g_terminal": tight.terminal().modulus,
        "richardson_levels": { "0.025": levels[0], "0.0125": levels[1], "0.00625": levels[2] },
        "g_reference": reference,
        "tight_vs_richardson": tight_vs_richardson,
        "beta_g": beta(&tight, Observable::Modulus),
        "beta_e": beta(&tight, Observable::Energy),
        "delta_e": delta_e,
        "euler_force_evaluations": euler.force_evaluations,
        "tight_force_evaluations": tight.force_evaluations,
    })
}

/// The oscillatory fixture of one case: Euler at the default `M` and at `2M` (moduli, the
/// cycle it became stationary in, its reversibility class) and the Richardson moduli.
fn oscillatory_reference(packing: &Configuration, omega: f64, gamma0: f64) -> Value {
    let run = |m: Option<u64>| {
        let mut p = OscillatoryParameters::new(gamma0, omega);
        p.quasi_static_reference = false;
        p.max_cycles = 20;
        if let Some(m) = m {
            p.steps_per_cycle = m;
        }
        oscillatory_shear(p, packing.clone()).unwrap()
    };
    let e1 = run(None);
    let e2 = run(Some(2 * e1.parameters.steps_per_cycle));
    let record = |r: &OscillatoryResult| {
        json!({
            "steps_per_cycle": r.parameters.steps_per_cycle,
            "storage_modulus": r.storage_modulus,
            "loss_modulus": r.loss_modulus,
            "stationary": r.stationary,
            "transient_cycles": r.transient_cycles,
            "class": r.reversibility.class.as_str(),
            "cycles": r.cycles,
            "force_evaluations": r.force_evaluations,
        })
    };
    println!(
        "oscillatory omega {omega:e} gamma0 {gamma0:e}: G' {:.6e} G'' {:.6e}",
        e1.storage_modulus, e1.loss_modulus
    );
    json!({
        "omega": omega,
        "gamma0": gamma0,
        "euler": record(&e1),
        "euler_2m": record(&e2),
        "richardson": {
            "storage_modulus": 2.0 * e2.storage_modulus - e1.storage_modulus,
            "loss_modulus": 2.0 * e2.loss_modulus - e1.loss_modulus,
        },
    })
}

/// `reference DIR`: the fixture of `tests/integrator_accuracy.rs` from `DIR`'s packings.
fn write_reference(dir: &Path) {
    let packing = |dphi: &str| read_packing(&dir.join(format!("dphi_{dphi}.h5"))).unwrap().configuration;
    let (low, high) = (packing("1e-4"), packing("1e-3"));
    let mut step = Vec::new();
    for (dphi, cfg) in [(1e-4, &low), (1e-3, &high)] {
        for gamma in [1e-6, 1e-2] {
            step.push(step_reference(cfg, dphi, gamma, 1e5));
        }
    }
    let mut oscillatory = Vec::new();
    for omega in [1e-2, 1e-3] {
        for gamma0 in [1e-4, 1e-2] {
            oscillatory.push(oscillatory_reference(&high, omega, gamma0));
        }
    }
    let out = json!({ "n": low.len(), "seed": 1, "oscillatory_dphi": 1e-3, "step": step, "oscillatory": oscillatory });
    std::fs::write(dir.join("reference.json"), serde_json::to_string_pretty(&out).unwrap()).unwrap();
}

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let what = args.first().map(String::as_str).unwrap_or("all");
    if what == "reference" {
        return write_reference(Path::new(args.get(1).expect("reference DIR")));
    }
    let source = args.get(1).map(String::as_str).unwrap_or("256");
    let t_max: f64 = args.get(2).map(|a| a.parse().unwrap()).unwrap_or(1e5);
    let packings: Vec<(f64, Configuration)> = if Path::new(source).is_dir() {
        // the packings of the directory, `dphi_1e-4.h5` and `dphi_1e-3.h5`, as far as they exist
        [(1e-4, "dphi_1e-4.h5"), (1e-3, "dphi_1e-3.h5")]
            .into_iter()
            .filter(|(_, name)| Path::new(source).join(name).exists())
            .map(|(dphi, name)| (dphi, read_packing(&Path::new(source).join(name)).unwrap().configuration))
            .collect()
    } else {
        let n: usize = source.parse().expect("N or a directory of packings");
        let (sample, t_prepare) = timed(|| prepare(PrepareParameters::paper(n, 1, vec![1e-4, 1e-3])).unwrap());
        println!("N = {n}, seed 1: phi_J {:.5}, prepared in {t_prepare:.1} s", sample.phi_j);
        sample.packings.into_iter().map(|p| (p.dphi, p.configuration)).collect()
    };
    println!(
        "N = {}, {}",
        packings[0].1.len(),
        std::process::Command::new("uptime")
            .output()
            .map_or(String::new(), |o| String::from_utf8_lossy(&o.stdout).trim().to_string())
    );
    if what == "step" || what == "all" {
        for (dphi, packing) in &packings {
            for gamma in [1e-6, 1e-2] {
                step_case(packing, *dphi, gamma, t_max);
            }
        }
    }
    if what == "oscillatory" || what == "all" {
        if let Some((_, packing)) = packings.iter().find(|p| p.0 == 1e-3) {
            for omega in [1e-2, 1e-3] {
                for gamma0 in [1e-4, 1e-2] {
                    oscillatory_case(packing, omega, gamma0);
                }
            }
        }
    }
}
