//! The accuracy of the RKC integrator at N = 256 (trained seed 1, φJ = 0.84424), against a
//! reference computed once and kept in `tests/data/n256/` (`reference.json`, written by
//! `cargo run --release --example integrator_accuracy -- reference tests/data/n256` from the
//! two packing files beside it):
//!
//! - step strain to `t = 1e5`, δφ ∈ {1e-4, 1e-3} × γ ∈ {1e-6, 1e-2}: the reference is Euler at
//!   `Δt = 0.025, 0.0125, 0.00625`, Richardson-extrapolated to second order, at the recorded
//!   times up to `t = 1e4`, and an RKC run at tolerance 1e-8 beyond (which matches the
//!   Richardson value to ≤ 2e-7 where both exist); beside it Euler at `Δt = 0.05`, the default;
//! - oscillatory shear at δφ = 1e-3, ω ∈ {1e-2, 1e-3} × γ0 ∈ {1e-4, 1e-2}: Euler at the default
//!   `M` (`Δt ≤ 0.1`) and `2M` steps per cycle and their Richardson value.
//!
//! Every test here runs RKC at its default tolerance on the stored packings and compares; one
//! recomputes the head of each Euler curve of the fixture, which must come out bit for bit (the
//! kernel is deterministic), so the fixture is what the example writes at this commit.

use jamrheo::io::packing::read_packing;
use jamrheo::kernel::Configuration;
use jamrheo::protocol::oscillatory::{oscillatory_shear, OscillatoryParameters};
use jamrheo::protocol::step::{step_strain, Observable, StepParameters, StepResult};
use serde_json::Value;
use std::path::Path;
use std::sync::OnceLock;

#[path = "../benches/support/euler_reference.rs"]
mod euler_reference;
use euler_reference::euler_modulus;

fn fixture() -> &'static Value {
    static F: OnceLock<Value> = OnceLock::new();
    F.get_or_init(|| {
        let text =
            std::fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/n256/reference.json"))
                .expect("tests/data/n256/reference.json");
        serde_json::from_str(&text).unwrap()
    })
}

fn packing(dphi: f64) -> Configuration {
    let name = if dphi == 1e-4 { "dphi_1e-4.h5" } else { "dphi_1e-3.h5" };
    read_packing(&Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/n256").join(name)).unwrap().configuration
}

fn numbers(v: &Value) -> Vec<f64> {
    v.as_array().unwrap().iter().map(|x| x.as_f64().unwrap()).collect()
}

fn number(v: &Value, key: &str) -> f64 {
    v[key].as_f64().unwrap_or_else(|| panic!("{key}"))
}

fn beta(r: &StepResult, o: Observable) -> f64 {
    -r.fit(o, 10.0, 1e3).unwrap().slope
}

/// One step-strain case of the fixture, on RKC at the default tolerance.
fn step_case(case: &Value) {
    let (dphi, gamma) = (number(case, "dphi"), number(case, "gamma"));
    let p = StepParameters { t_max: number(case, "t_max"), ..StepParameters::new(gamma) }.with_rkc(None);
    let rkc = step_strain(p, packing(dphi)).unwrap();
    // each run stops where its mean force reaches the tolerance, all on the same log grid: a
    // curve that stopped earlier holds its terminal value G(∞) at the later times
    let (times, reference) = (numbers(&case["times"]), numbers(&case["g_reference"]));
    let (euler_times, euler) = (numbers(&case["euler_times"]), numbers(&case["g_euler"]));
    let n = rkc.samples.len() - 1; // the terminal sample is FIRE's, not dynamics
    let own: Vec<f64> = rkc.samples[1..n].iter().map(|s| s.time).collect();
    for (a, b) in [(&own, &times), (&own, &euler_times)] {
        let k = a.len().min(b.len());
        assert_eq!(a[..k], b[..k], "δφ {dphi} γ {gamma}: RKC lands on the recorded times");
    }
    let len = own.len().max(times.len()).max(euler_times.len());
    let padded =
        |v: &[f64], terminal: f64| -> Vec<f64> { (0..len).map(|i| v.get(i).copied().unwrap_or(terminal)).collect() };
    let g: Vec<f64> = rkc.samples[1..n].iter().map(|s| s.modulus).collect();
    let g = padded(&g, rkc.terminal().modulus);
    let reference = padded(&reference, number(case, "g_terminal"));
    let euler = padded(&euler, number(case, "g_euler_terminal"));
    let grid = padded(&own, f64::INFINITY);
    let grid: Vec<f64> = grid.iter().zip(padded(&times, f64::INFINITY)).map(|(a, b)| a.min(b)).collect();
    let (mut to_reference, mut to_euler_late, mut to_euler) = (0.0f64, 0.0f64, 0.0f64);
    for i in 0..len {
        to_reference = to_reference.max((g[i] - reference[i]).abs());
        to_euler = to_euler.max((g[i] - euler[i]).abs());
        if grid[i] >= 100.0 {
            to_euler_late = to_euler_late.max((g[i] - euler[i]).abs());
        }
    }
    let euler_error = reference.iter().zip(&euler).map(|(a, b)| (a - b).abs()).fold(0.0f64, f64::max);
    eprintln!(
        "δφ {dphi} γ {gamma}: max|G_rkc − G_ref| {to_reference:.2e} (Euler Δt = 0.05: {euler_error:.2e}); \
         max|G_rkc − G_euler| {to_euler:.2e}, t ≥ 100 {to_euler_late:.2e}; force evaluations RKC {} Euler {}",
        rkc.force_evaluations, case["euler_force_evaluations"]
    );
    assert!(to_reference < 1e-4, "δφ {dphi} γ {gamma}: max |G_rkc − G_ref| = {to_reference:.2e}");
    assert!(to_reference < euler_error, "δφ {dphi} γ {gamma}: RKC is closer to the reference than Euler");
    assert!(to_euler_late < 1e-3, "δφ {dphi} γ {gamma}: t ≥ 100, max |G_rkc − G_euler| = {to_euler_late:.2e}");
    assert!(to_euler < 6e-3, "δφ {dphi} γ {gamma}: max |G_rkc − G_euler| = {to_euler:.2e}");
    for (o, key) in [(Observable::Modulus, "beta_g"), (Observable::Energy, "beta_e")] {
        let (b, r) = (beta(&rkc, o), number(case, key));
        assert!((b - r).abs() < 1e-4, "δφ {dphi} γ {gamma}: {key} {b} vs the reference {r}");
    }
    let reference_e: Vec<[f64; 2]> =
        case["delta_e"].as_array().unwrap().iter().map(|p| [p[0].as_f64().unwrap(), p[1].as_f64().unwrap()]).collect();
    let delta_e: Vec<(f64, f64)> =
        rkc.delta(Observable::Energy).into_iter().filter(|(t, _)| (10.0..=1e3).contains(t)).collect();
    assert_eq!(delta_e.len(), reference_e.len());
    assert!(delta_e.len() >= 40, "{} samples of ΔE on [10, 1e3]", delta_e.len());
    for ((t, v), [tr, vr]) in delta_e.iter().zip(&reference_e) {
        assert_eq!(t, tr);
        assert!((v / vr - 1.0).abs() < 1e-3, "δφ {dphi} γ {gamma}: ΔE({t}) {v:e} vs {vr:e}");
    }
    let euler_evaluations = case["euler_force_evaluations"].as_u64().unwrap();
    assert!(
        rkc.force_evaluations * 30 <= euler_evaluations,
        "δφ {dphi} γ {gamma}: RKC {} against Euler {euler_evaluations} force evaluations",
        rkc.force_evaluations
    );
}

#[test]
fn rkc_step_strain_at_small_dphi_matches_the_reference_at_every_sample() {
    for case in fixture()["step"].as_array().unwrap().iter().filter(|c| number(c, "dphi") == 1e-4) {
        step_case(case);
    }
}

#[test]
fn rkc_step_strain_at_larger_dphi_matches_the_reference_at_every_sample() {
    for case in fixture()["step"].as_array().unwrap().iter().filter(|c| number(c, "dphi") == 1e-3) {
        step_case(case);
    }
}

#[test]
fn the_fixture_is_what_the_kernel_computes_today() {
    for case in fixture()["step"].as_array().unwrap() {
        let (dphi, gamma) = (number(case, "dphi"), number(case, "gamma"));
        let times: Vec<f64> = numbers(&case["times"]).into_iter().take_while(|&t| t <= 20.0).collect();
        assert!(times.len() > 20);
        for (dt, key) in [(0.025, "0.025"), (0.0125, "0.0125"), (0.00625, "0.00625")] {
            let stored = numbers(&case["richardson_levels"][key]);
            let now = euler_modulus(&packing(dphi), gamma, dt, &times);
            assert_eq!(now[..], stored[..times.len()], "δφ {dphi} γ {gamma}: Euler Δt = {dt}");
        }
        // the protocol's Euler curve too, through the protocol
        let p = StepParameters { t_max: 20.0, ..StepParameters::new(gamma) };
        let euler = step_strain(p, packing(dphi)).unwrap();
        let stored = numbers(&case["g_euler"]);
        for (s, g) in euler.samples[1..euler.samples.len() - 1].iter().zip(&stored) {
            assert_eq!(s.modulus, *g, "δφ {dphi} γ {gamma}: Euler G({})", s.time);
        }
        let agreement = number(case, "tight_vs_richardson");
        assert!(agreement < 5e-7, "δφ {dphi} γ {gamma}: the tight run is {agreement:e} off Richardson");
    }
}

#[test]
fn rkc_oscillatory_moduli_match_richardson_and_euler_and_stationarity_at_n256() {
    for case in fixture()["oscillatory"].as_array().unwrap() {
        let (omega, gamma0) = (number(case, "omega"), number(case, "gamma0"));
        let mut p = OscillatoryParameters::new(gamma0, omega).with_rkc(None);
        p.quasi_static_reference = false;
        p.max_cycles = 20;
        let r = oscillatory_shear(p, packing(1e-3)).unwrap();
        let (euler, richardson) = (&case["euler"], &case["richardson"]);
        for (value, key) in [(r.storage_modulus, "storage_modulus"), (r.loss_modulus, "loss_modulus")] {
            let (rich, e) = (number(richardson, key), number(euler, key));
            eprintln!("ω {omega} γ0 {gamma0}: {key} RKC {value:.6e} Richardson {rich:.6e} Euler {e:.6e}");
            assert!((value - rich).abs() < 1e-4, "ω {omega} γ0 {gamma0}: {key} {value} vs Richardson {rich}");
            assert!((value - e).abs() < 6e-4, "ω {omega} γ0 {gamma0}: {key} {value} vs Euler Δt = 0.1 {e}");
        }
        assert_eq!(Some(r.stationary), euler["stationary"].as_bool(), "ω {omega} γ0 {gamma0}");
        assert_eq!(r.transient_cycles, euler["transient_cycles"].as_u64(), "ω {omega} γ0 {gamma0}: the same cycle");
        assert_eq!(Some(r.reversibility.class.as_str()), euler["class"].as_str(), "ω {omega} γ0 {gamma0}");
        let euler_evaluations = euler["force_evaluations"].as_u64().unwrap();
        eprintln!("ω {omega} γ0 {gamma0}: force evaluations RKC {} Euler {euler_evaluations}", r.force_evaluations);
    }
}
