//! The Runge–Kutta–Chebyshev integrator (`kernel::rkc`) against the published method and
//! against explicit Euler: the stability polynomial and its interval, second order on a linear
//! problem, error control and exact landing, the Gershgorin bound against the Hessian's
//! spectrum, and on a jammed packing (N = 64, the smallest representative case of the accuracy
//! study; the N = 256 matrix is `examples/integrator_accuracy.rs`, docs/benchmarks.md) step
//! strain and oscillatory shear against Euler's Richardson extrapolation, bitwise resume, and
//! the job keys of campaigns that do not name an integrator.

use jamrheo::kernel::interaction::Evaluation;
use jamrheo::kernel::overdamped::{FixedStrain, Overdamped};
use jamrheo::kernel::rkc::{Coefficients, Rkc, RkcState, SpectralBound, DAMPING};
use jamrheo::kernel::{
    Configuration, Fire, FireParameters, ForceField, HarmonicExpansion, Interaction, LeesEdwardsBox, Mixture, Rattlers,
};
use jamrheo::protocol::oscillatory::{oscillatory_shear, OscillatoryParameters, OscillatoryResult, OscillatoryState};
use jamrheo::protocol::parameters::{Integrator, Parameters};
use jamrheo::protocol::prepare::{prepare, PrepareParameters, PreparedSample};
use jamrheo::protocol::step::{step_strain, StepParameters, StepResult, StepState};
use jamrheo::protocol::{Advance, StateMachine};
use std::sync::OnceLock;

#[test]
fn the_stability_polynomial_is_the_published_one_bounded_on_its_interval() {
    for s in [2usize, 3, 4, 5, 8, 10, 20, 50, 100, 300] {
        let c = Coefficients::new(s);
        let beta = c.stability_boundary();
        // published: β_s ≈ (2/3)(s² − 1)(1 − 2ε/15), exact as ε → 0 and s → ∞
        let approx = 2.0 / 3.0 * ((s * s) as f64 - 1.0) * (1.0 - 2.0 * DAMPING / 15.0);
        assert!((beta / approx - 1.0).abs() < 0.02, "s {s}: β {beta} vs {approx}");
        let points = 4000;
        let mut largest: f64 = 0.0;
        for i in 0..=points {
            let z = -beta * i as f64 / points as f64;
            let (r, p) = (c.stability_polynomial(z), c.published_polynomial(z));
            assert!((r - p).abs() <= 1e-9 * p.abs().max(1.0), "s {s} z {z}: stages {r} vs closed form {p}");
            largest = largest.max(r.abs());
        }
        assert!(largest <= 1.0 + 1e-9, "s {s}: max |P_s| = {largest} on [−β, 0]");
        // the damping keeps |P_s| away from 1 inside (≈ 1 − ε/3 at the interior extrema)
        let inner = (1..points).map(|i| c.stability_polynomial(-beta * (0.02 + 0.96 * i as f64 / points as f64)));
        assert!(inner.fold(0.0f64, |m, r| m.max(r.abs())) < 0.99, "s {s}: damped inside");
        // and it is close to the largest such interval: at 1.2 β the polynomial is outside [−1, 1]
        assert!(c.stability_polynomial(-1.2 * beta).abs() > 1.0, "s {s}");
        // second order: P_s(z) = 1 + z + z²/2 + O(z³)
        let z = 1e-3;
        let taylor = |z: f64| 1.0 + z + 0.5 * z * z;
        for zz in [z, -z] {
            let r = (c.stability_polynomial(zz) - taylor(zz)) / zz.powi(3);
            assert!(r.abs() < (s * s * s * s) as f64, "s {s}: third-order remainder {r}");
        }
        assert!((c.stage_time(s) - 1.0).abs() < 1e-12, "s {s}: the last stage is at t + h");
    }
    // the published stage rule always gives a stable step: h ρ ≤ β_s
    for i in 0..400 {
        let h_rho = 10f64.powf(-2.0 + i as f64 * 0.02);
        let s = Coefficients::stages_for(h_rho, 1.0);
        assert!(Coefficients::new(s).stability_boundary() >= h_rho, "hρ {h_rho}: s = {s}");
    }
}

/// `F_j = −k_j (r_j − a_j)`: independent linear springs, exact solution known.
struct Springs {
    anchors: Vec<[f64; 2]>,
    stiffness: Vec<f64>,
}

impl ForceField for Springs {
    fn evaluate(&mut self, cfg: &Configuration, forces: &mut [[f64; 2]]) -> Evaluation {
        let mut energy = 0.0;
        for ((f, r), (a, k)) in forces.iter_mut().zip(&cfg.positions).zip(self.anchors.iter().zip(&self.stiffness)) {
            let d = cfg.cell.separation(*r, *a);
            *f = [-k * d[0], -k * d[1]];
            energy += 0.5 * k * (d[0] * d[0] + d[1] * d[1]);
        }
        Evaluation { energy, shear_stress: 0.0, pressure: 0.0 }
    }
}

impl SpectralBound for Springs {
    fn spectral_radius_bound(&mut self, _: &Configuration) -> f64 {
        self.stiffness.iter().cloned().fold(0.0, f64::max)
    }
}

/// Springs of stiffness 0.1 … 2 displaced by (0.3, −0.2) from their anchors, and the exact
/// displacement error of `u` at time `t`.
fn springs() -> (Springs, Configuration) {
    let anchors: Vec<[f64; 2]> = (0..4).map(|j| [40.0 + 5.0 * j as f64, 50.0]).collect();
    let positions = anchors.iter().map(|a| [a[0] + 0.3, a[1] - 0.2]).collect();
    let cfg = Configuration::new(positions, vec![1.0; 4], LeesEdwardsBox::new(100.0, 0.0));
    (Springs { anchors, stiffness: vec![0.1, 0.4, 1.0, 2.0] }, cfg)
}

fn spring_error(field: &Springs, state: &RkcState) -> f64 {
    let t = state.time;
    let mut worst: f64 = 0.0;
    for (j, u) in state.displacement.iter().enumerate() {
        let decay = 1.0 - (-field.stiffness[j] * t).exp();
        let exact = [-0.3 * decay, 0.2 * decay];
        worst = worst.max((u[0] - exact[0]).abs()).max((u[1] - exact[1]).abs());
    }
    worst
}

#[test]
fn the_scheme_is_second_order_on_a_linear_problem() {
    let mut errors = Vec::new();
    for steps in [20usize, 40, 80, 160] {
        let (mut field, cfg) = springs();
        let mut state = RkcState::new(cfg, 0.0, 0.0, 1e-6);
        let mut rkc = Rkc::new();
        rkc.begin(&mut field, &mut state, &FixedStrain);
        let h = 4.0 / steps as f64;
        for _ in 0..steps {
            rkc.fixed_step(&mut field, &mut state, &FixedStrain, h, 5);
        }
        assert!((state.time - 4.0).abs() < 1e-12);
        errors.push(spring_error(&field, &state));
    }
    for w in errors.windows(2) {
        let ratio = w[0] / w[1];
        assert!((3.8..4.4).contains(&ratio), "error ratio {ratio} when h halves ({errors:?})");
    }
}

/// The exact displacement of spring `j` at time `t`.
fn spring_displacement(field: &Springs, j: usize, t: f64) -> [f64; 2] {
    let decay = 1.0 - (-field.stiffness[j] * t).exp();
    [-0.3 * decay, 0.2 * decay]
}

#[test]
fn dense_output_is_the_step_at_its_ends_and_second_order_inside() {
    let mut errors = Vec::new();
    for steps in [20usize, 40, 80, 160] {
        let (mut field, cfg) = springs();
        let mut state = RkcState::new(cfg, 0.0, 0.0, 1e-6);
        let mut rkc = Rkc::new();
        rkc.begin(&mut field, &mut state, &FixedStrain);
        assert!(rkc.evaluate_within_step(&mut field, &mut state, &FixedStrain, 0.0).is_none(), "no step yet");
        let h = 4.0 / steps as f64;
        let (mut worst, mut worst_end): (f64, f64) = (0.0, 0.0);
        for _ in 0..steps {
            let t_n = state.time;
            let u_n = state.displacement.clone();
            rkc.fixed_step(&mut field, &mut state, &FixedStrain, h, 5);
            worst_end = worst_end.max(spring_error(&field, &state));
            let before = state.force_evaluations;
            // the interpolant is the step at both ends (to the rounding of θ = (t − t_n)/h) and
            // costs one evaluation
            let close = |a: &[[f64; 2]], b: &[[f64; 2]]| {
                a.iter().zip(b).all(|(x, y)| (x[0] - y[0]).abs() <= 1e-15 && (x[1] - y[1]).abs() <= 1e-15)
            };
            rkc.evaluate_within_step(&mut field, &mut state, &FixedStrain, t_n).unwrap();
            assert_eq!(rkc.dense_displacement(), &u_n[..]);
            let t_end = state.time;
            rkc.evaluate_within_step(&mut field, &mut state, &FixedStrain, t_end).unwrap();
            assert!(close(rkc.dense_displacement(), &state.displacement));
            assert_eq!(state.force_evaluations, before + 2);
            assert!(rkc.evaluate_within_step(&mut field, &mut state, &FixedStrain, t_end + h).is_none());
            for theta in [0.25, 0.5, 0.75] {
                let t = t_n + theta * h;
                let ev = rkc.evaluate_within_step(&mut field, &mut state, &FixedStrain, t).unwrap();
                let mut energy = 0.0;
                for (j, u) in rkc.dense_displacement().iter().enumerate() {
                    let exact = spring_displacement(&field, j, t);
                    worst = worst.max((u[0] - exact[0]).abs()).max((u[1] - exact[1]).abs());
                    // the evaluation is of the interpolated configuration
                    let d = [0.3 + u[0], -0.2 + u[1]];
                    energy += 0.5 * field.stiffness[j] * (d[0] * d[0] + d[1] * d[1]);
                }
                assert!((ev.energy - energy).abs() <= 1e-12 * energy, "{} vs {energy}", ev.energy);
                let cfg = rkc.dense_configuration();
                assert!((cfg.positions[0][0] - (40.0 + 0.3 + rkc.dense_displacement()[0][0])).abs() < 1e-12);
            }
        }
        // inside the steps the interpolant is as accurate as the steps' ends
        assert!(worst <= 1.2 * worst_end, "h {h}: inside {worst:e}, at the ends {worst_end:e}");
        errors.push(worst);
    }
    // and second order
    for w in errors.windows(2) {
        let ratio = w[0] / w[1];
        assert!((3.5..4.6).contains(&ratio), "dense error ratio {ratio} when h halves ({errors:?})");
    }
}

#[test]
fn error_control_lands_on_the_targets_and_follows_the_tolerance() {
    let mut last = f64::INFINITY;
    for tolerance in [1e-4, 1e-6, 1e-8] {
        let (mut field, cfg) = springs();
        let mut state = RkcState::new(cfg, 0.0, 0.0, tolerance);
        let mut rkc = Rkc::new();
        rkc.begin(&mut field, &mut state, &FixedStrain);
        let mut worst: f64 = 0.0;
        for k in 1..=40 {
            let target = 0.1 * k as f64 * k as f64;
            rkc.advance_to(&mut field, &mut state, &FixedStrain, target).unwrap();
            assert_eq!(state.time, target, "lands exactly");
            worst = worst.max(spring_error(&field, &state));
        }
        // the global error, summed over ≈ 10²–10³ steps of local error ≤ tolerance, falls with
        // the tolerance (≥ 10× per 100×: second order, err ∝ tol^{2/3} at least)
        assert!(worst < 300.0 * tolerance, "tolerance {tolerance}: error {worst}");
        assert!(worst < 0.1 * last, "tolerance {tolerance}: error {worst} vs {last} at 100× the tolerance");
        last = worst;
        assert!(state.accepted > 0 && state.force_evaluations > state.accepted);
    }
}

/// One trained N = 64 sample (seed 1) with packings at δφ = 1e-3 and 1e-2.
fn sample() -> &'static PreparedSample {
    static SAMPLE: OnceLock<PreparedSample> = OnceLock::new();
    SAMPLE.get_or_init(|| prepare(PrepareParameters::paper(64, 1, vec![1e-3, 1e-2])).unwrap())
}

fn packing(dphi: f64) -> Configuration {
    sample().packings.iter().find(|p| p.dphi == dphi).unwrap().configuration.clone()
}

#[test]
fn the_gershgorin_bound_is_above_the_largest_hessian_eigenvalue_and_close_to_it() {
    for dphi in [1e-3, 1e-2] {
        let cfg = packing(dphi);
        let h = HarmonicExpansion::new(&cfg, Default::default(), Rattlers::Keep);
        let dim = 2 * cfg.len();
        // power iteration on the dense Hessian (positive semi-definite: converges to λ_max)
        let mut v: Vec<f64> = (0..dim).map(|i| 1.0 + (i % 7) as f64).collect();
        let mut lambda = 0.0;
        for _ in 0..3000 {
            let w: Vec<f64> = (0..dim).map(|a| (0..dim).map(|b| h.get(a, b) * v[b]).sum()).collect();
            let norm = w.iter().map(|x| x * x).sum::<f64>().sqrt();
            lambda = norm / v.iter().map(|x| x * x).sum::<f64>().sqrt();
            v = w.into_iter().map(|x| x / norm).collect();
        }
        let bound = Interaction::new(Default::default()).spectral_radius_bound(&cfg);
        assert!(bound >= lambda, "δφ {dphi}: bound {bound} below λ_max {lambda}");
        assert!(bound < 2.5 * lambda, "δφ {dphi}: bound {bound} vs λ_max {lambda}");
    }
}

fn step(integrator: Integrator, dt: f64, gamma: f64, t_max: f64) -> StepResult {
    let mut p = StepParameters { dt, t_max, ..StepParameters::new(gamma) };
    if integrator == Integrator::Rkc {
        p = p.with_rkc(None);
    }
    step_strain(p, packing(1e-3)).unwrap()
}

/// `G(t) = σ(t)/γ` by explicit Euler at `dt` from the post-step configuration, at the times
/// `times` (multiples of `dt`).
fn euler_modulus(gamma: f64, dt: f64, times: &[f64]) -> Vec<f64> {
    let mut cfg = packing(1e-3);
    cfg.shear_affinely(gamma);
    let mut field = Interaction::new(Default::default());
    let mut euler = Overdamped::new();
    euler.evaluate(&mut field, &cfg);
    let mut steps = 0u64;
    times
        .iter()
        .map(|&t| {
            let target = (t / dt).round() as u64;
            let mut ev = None;
            while steps < target {
                ev = Some(euler.step(&mut field, &mut cfg, &FixedStrain, steps as f64 * dt, dt));
                steps += 1;
            }
            ev.unwrap_or_else(|| euler.evaluate(&mut field, &cfg)).shear_stress / gamma
        })
        .collect()
}

#[test]
fn rkc_step_strain_matches_richardson_extrapolated_euler_at_every_sample() {
    // the reference: Euler at Δt = 0.025 and 0.0125, Richardson-extrapolated, at the recorded
    // times of the protocol's grid (Δt·⌈10^{i/20}⌉, Δt = 0.05), to t = 1000
    for gamma in [1e-6, 1e-2] {
        let euler = step(Integrator::Euler, 0.05, gamma, 1000.0);
        let rkc = step(Integrator::Rkc, 0.05, gamma, 1000.0);
        let n = rkc.samples.len() - 1; // the terminal sample is FIRE's, not dynamics
        assert_eq!(n, euler.samples.len() - 1, "γ {gamma}: the same grid");
        let times: Vec<f64> = rkc.samples[1..n].iter().map(|s| s.time).collect();
        let half = euler_modulus(gamma, 0.025, &times);
        let quarter = euler_modulus(gamma, 0.0125, &times);
        let (mut worst, mut worst_euler) = (0.0f64, 0.0f64);
        for (i, (s, e)) in rkc.samples[1..n].iter().zip(&euler.samples[1..n]).enumerate() {
            assert_eq!(s.time, e.time, "γ {gamma}: the same recorded times");
            let reference = 2.0 * quarter[i] - half[i];
            worst = worst.max((s.modulus - reference).abs());
            worst_euler = worst_euler.max((e.modulus - reference).abs());
        }
        assert!(times.len() > 60, "γ {gamma}: {} samples", times.len());
        assert!(worst < 1e-4, "γ {gamma}: max |G_rkc − G_ref| = {worst:.2e}");
        assert!(worst_euler > worst, "γ {gamma}: Euler Δt = 0.05 is {worst_euler:.2e} off, RKC {worst:.2e}");
        // the same terminal state (one basin in linear response)
        let (a, b) = (rkc.terminal().modulus, euler.terminal().modulus);
        assert!((a - b).abs() < 1e-6 * b.abs(), "γ {gamma}: G(∞) {a} vs {b}");
        assert!(
            rkc.force_evaluations * 4 < euler.force_evaluations,
            "γ {gamma}: RKC {} vs Euler {} force evaluations",
            rkc.force_evaluations,
            euler.force_evaluations
        );
        assert_eq!(euler.force_evaluations, euler.steps + 2, "Euler: one per step, one to start, one per unit");
        eprintln!(
            "γ {gamma}: max |ΔG| RKC {worst:.2e}, Euler(0.05) {worst_euler:.2e}; force evaluations RKC {} Euler {}",
            rkc.force_evaluations, euler.force_evaluations
        );
    }
}

#[test]
fn an_interrupted_rkc_step_strain_resumes_bitwise() {
    let p = StepParameters { t_max: 200.0, steps_per_advance: 150, ..StepParameters::new(1e-4) }.with_rkc(None);
    let straight = step_strain(p.clone(), packing(1e-3)).unwrap();
    let mut m = StepState::new(p, packing(1e-3));
    let mut advances = 0;
    let resumed = loop {
        // every unit of work through a checkpoint's JSON round trip
        let json = serde_json::to_string(&m).unwrap();
        m = serde_json::from_str(&json).unwrap();
        advances += 1;
        if let Advance::Done(r) = m.advance().unwrap() {
            break r;
        }
    };
    assert!(advances > 3, "{advances} units of work");
    assert_eq!(resumed, straight, "resumed run is bitwise the uninterrupted one");
}

fn oscillatory(integrator: Integrator, gamma0: f64, omega: f64, steps_per_cycle: Option<u64>) -> OscillatoryResult {
    let mut p = OscillatoryParameters::new(gamma0, omega);
    p.quasi_static_reference = false;
    p.max_cycles = 6;
    p.averaging_cycles = 2;
    if let Some(m) = steps_per_cycle {
        p.steps_per_cycle = m;
    }
    if integrator == Integrator::Rkc {
        p = p.with_rkc(None);
    }
    p.validate().unwrap();
    oscillatory_shear(p, packing(1e-3)).unwrap()
}

#[test]
fn rkc_oscillatory_moduli_match_richardson_extrapolated_euler() {
    let omega = 1e-2;
    let gamma0 = 1e-4;
    let m = 6284; // Δt = 0.1
    let e1 = oscillatory(Integrator::Euler, gamma0, omega, Some(m));
    let e2 = oscillatory(Integrator::Euler, gamma0, omega, Some(2 * m));
    let richardson = |f: fn(&OscillatoryResult) -> f64| 2.0 * f(&e2) - f(&e1);
    let g1 = richardson(|r| r.storage_modulus);
    let g2 = richardson(|r| r.loss_modulus);
    // dense output (the default), and every node landed on as RKC jobs ran before it (their
    // parameters carry neither `dense_output` nor the new default tolerance)
    let dense = oscillatory(Integrator::Rkc, gamma0, omega, None);
    let mut landing = dense.parameters.clone();
    (landing.dense_output, landing.tolerance) = (false, Some(1e-5));
    let landing = oscillatory_shear(landing, packing(1e-3)).unwrap();
    for (r, speedup) in [(&dense, 4), (&landing, 3)] {
        let mode = if r.parameters.dense_output { "dense output" } else { "landing" };
        assert!((r.storage_modulus - g1).abs() < 1e-4, "{mode}: G' {} vs {g1}", r.storage_modulus);
        assert!((r.loss_modulus - g2).abs() < 1e-4, "{mode}: G'' {} vs {g2}", r.loss_modulus);
        assert_eq!(r.stationary, e1.stationary, "{mode}");
        assert_eq!(r.transient_cycles, e1.transient_cycles, "{mode}: stationary in the same cycle");
        assert_eq!(r.reversibility.class, e1.reversibility.class, "{mode}");
        assert!(
            r.force_evaluations * speedup < e1.force_evaluations,
            "{mode}: RKC {} vs Euler {} force evaluations",
            r.force_evaluations,
            e1.force_evaluations
        );
    }
    assert!(dense.force_evaluations < landing.force_evaluations);
}

#[test]
fn an_interrupted_rkc_oscillatory_run_resumes_bitwise() {
    let mut p = OscillatoryParameters::new(1e-3, 0.1).with_rkc(None);
    p.quasi_static_reference = false;
    p.max_cycles = 3;
    p.steps_per_advance = 300;
    let straight = oscillatory_shear(p.clone(), packing(1e-3)).unwrap();
    let mut m = OscillatoryState::new(p, packing(1e-3));
    let mut advances = 0;
    let resumed = loop {
        let json = serde_json::to_string(&m).unwrap();
        m = serde_json::from_str(&json).unwrap();
        advances += 1;
        if let Advance::Done(r) = m.advance().unwrap() {
            break r;
        }
    };
    assert!(advances > 3, "{advances} units of work");
    assert_eq!(resumed, straight);
}

#[test]
fn parameters_without_an_integrator_serialise_as_before() {
    // the canonical JSON of the job key: exactly the fields the Euler parameters always had
    let step = serde_json::to_string(&StepParameters::new(1e-3)).unwrap();
    assert_eq!(
        step,
        r#"{"strain":0.001,"dt":0.05,"t_max":10000000.0,"mean_force_tolerance":1e-14,"points_per_decade":20,"steps_per_advance":50000,"stall_force":1e-11,"potential":{"alpha":2.0,"epsilon":1.0}}"#
    );
    let osc = serde_json::to_string(&OscillatoryParameters::new(1e-3, 1e-2)).unwrap();
    assert!(!osc.contains("integrator") && !osc.contains("\"tolerance\"") && !osc.contains("dense"), "{osc}");
    // RKC oscillatory jobs from before dense output: their JSON parses back as landing on every
    // node; new ones say so
    let dense = serde_json::to_string(&OscillatoryParameters::new(1e-3, 1e-2).with_rkc(None)).unwrap();
    assert!(dense.ends_with(r#","integrator":"rkc","tolerance":0.001,"dense_output":true}"#), "{dense}");
    let before = dense.replace(r#","tolerance":0.001,"dense_output":true"#, r#","tolerance":1e-5"#);
    let before: OscillatoryParameters = serde_json::from_str(&before).unwrap();
    assert!(!before.dense_output && before.integrator == Integrator::Rkc);
    before.validate().unwrap();
    let e =
        OscillatoryParameters { dense_output: true, ..OscillatoryParameters::new(1e-3, 1e-2) }.validate().unwrap_err();
    assert!(e.to_string().starts_with("dense_output = true is out of range (allowed: only with integrator"), "{e}");
    // and an old job's parameters parse as Euler
    let back: StepParameters = serde_json::from_str(&step).unwrap();
    assert_eq!(back.integrator, Integrator::Euler);
    assert_eq!(back.tolerance, None);
    let rkc = serde_json::to_string(&StepParameters::new(1e-3).with_rkc(Some(1e-6))).unwrap();
    assert!(rkc.ends_with(r#","integrator":"rkc","tolerance":1e-6}"#), "{rkc}");
    // a tolerance needs RKC, RKC a tolerance in range
    let e = StepParameters { tolerance: Some(1e-6), ..StepParameters::new(1e-3) }.validate().unwrap_err();
    assert!(e.to_string().starts_with("tolerance = 1e-6 is out of range (allowed: only with integrator"), "{e}");
    let e = StepParameters::new(1e-3).with_rkc(Some(0.5)).validate().unwrap_err();
    assert_eq!(e.to_string(), "tolerance = 0.5 is out of range (allowed: 1e-12 ≤ tolerance ≤ 0.1)");
}

/// The cases of the convergence table of docs/oscillatory.md ("Convergence check", N = 64):
/// on RKC the run becomes stationary in the same cycle and falls in the same reversibility
/// class as on Euler at the default `M`. ω = 1e-4 (628 319 Euler steps per cycle) is left out.
#[test]
fn rkc_reaches_stationarity_in_the_same_cycle_and_class_as_euler_on_the_convergence_cases() {
    let fast = {
        let mut c = jamrheo::random::random_configuration(64, &Mixture::default(), 0.88, 1);
        Fire::new()
            .minimize(&mut Interaction::new(Default::default()), &mut c, &FireParameters::shear_stabilized())
            .unwrap();
        c
    };
    let trained = packing(1e-2);
    let mut cases: Vec<(&Configuration, f64, f64)> = Vec::new();
    for omega in [1e-3, 1e-2, 3e-2, 0.1, 0.3, 1.0, 3.0] {
        cases.push((&fast, 1e-7, omega));
    }
    for omega in [1e-3, 1e-2, 3e-2, 0.1] {
        cases.push((&trained, 1e-7, omega));
    }
    for gamma0 in [1e-3, 1e-2] {
        for omega in [1e-2, 0.1, 1.0] {
            cases.push((&trained, gamma0, omega));
        }
    }
    let mut stationary = 0;
    let total = cases.len();
    for (cfg, gamma0, omega) in cases {
        let run = |rkc: bool| {
            let mut p = OscillatoryParameters::new(gamma0, omega);
            p.quasi_static_reference = false;
            p.max_cycles = 24;
            if rkc {
                p = p.with_rkc(None);
            }
            oscillatory_shear(p, cfg.clone()).unwrap()
        };
        let (e, r) = (run(false), run(true));
        eprintln!(
            "γ0 {gamma0} ω {omega}: transient Euler {:?} RKC {:?}, class {} / {}, G' {:.6e} / {:.6e}, G'' {:.6e} / {:.6e}",
            e.transient_cycles,
            r.transient_cycles,
            e.reversibility.class.as_str(),
            r.reversibility.class.as_str(),
            e.storage_modulus,
            r.storage_modulus,
            e.loss_modulus,
            r.loss_modulus
        );
        assert_eq!(r.stationary, e.stationary, "γ0 {gamma0} ω {omega}");
        stationary += usize::from(e.stationary);
        assert_eq!(r.transient_cycles, e.transient_cycles, "γ0 {gamma0} ω {omega}: the same cycle");
        assert_eq!(r.reversibility.class, e.reversibility.class, "γ0 {gamma0} ω {omega}");
    }
    // not vacuous: most of the cases become stationary (γ0 ≥ 1e-3 at ω = 1 does not in 24 cycles)
    assert!(stationary + 2 >= total, "{stationary} of {total} stationary");
}
