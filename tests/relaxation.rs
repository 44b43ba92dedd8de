//! Quasi-static shear and step-strain relaxation against known limits and each other:
//! linear response of G_qs(γ), the energy of an affine-plus-relaxed strain, G(t → ∞) = G_qs,
//! convergence in Δt, no centre-of-mass drift, exact resume, large strains, a stall rule that
//! cannot cut a tiny or slow relaxation, and the scaling G_qs(γ → 0) ∝ δφ^{1/2}.

use jamrheo::kernel::{Configuration, Fire, FireParameters, Interaction, Mixture, SoftSpherePotential};
use jamrheo::protocol::aqs::{quasi_static_shear, AqsParameters, AqsState};
use jamrheo::protocol::prepare::{prepare, PrepareParameters, PreparedSample};
use jamrheo::protocol::step::{step_strain, StepParameters, StepResult, StepState};
use jamrheo::protocol::{Advance, StateMachine};
use jamrheo::random::random_configuration;
use std::sync::OnceLock;

/// One trained N = 64 sample with packings at δφ = 1e-2 and 1e-3, shared by the tests.
fn sample() -> &'static PreparedSample {
    static SAMPLE: OnceLock<PreparedSample> = OnceLock::new();
    SAMPLE.get_or_init(|| prepare(PrepareParameters::paper(64, 1, vec![1e-2, 1e-3])).unwrap())
}

fn packing(dphi: f64) -> Configuration {
    sample().packings.iter().find(|p| p.dphi == dphi).unwrap().configuration.clone()
}

fn aqs(cfg: Configuration, gamma_max: f64) -> jamrheo::protocol::aqs::AqsResult {
    quasi_static_shear(AqsParameters { gamma_max, ..AqsParameters::default() }, cfg).unwrap()
}

#[test]
fn quasi_static_modulus_is_constant_in_linear_response() {
    let cfg = packing(1e-2);
    let r = aqs(cfg.clone(), 1e-5);
    let g0 = r.points[0].modulus;
    assert!(g0 > 1e-3, "jammed packing has a shear modulus: {g0}");
    for p in r.points.iter().filter(|p| p.strain <= 1.0001e-7) {
        assert!((p.modulus - g0).abs() < 0.01 * g0, "G_qs({:e}) = {} vs {g0}", p.strain, p.modulus);
    }
    assert_eq!(r.points.iter().filter(|p| p.strain <= 1.0001e-7).count(), 21, "10 per decade");
    // E(γ) − E(0) = G_qs L² γ² / (2N) per particle for small γ
    let n = cfg.len() as f64;
    let area = cfg.cell.area();
    for p in r.points.iter().filter(|p| p.strain >= 9.99e-7) {
        let de = p.energy_per_particle - r.initial.energy_per_particle;
        let expected = p.modulus * area * p.strain * p.strain / (2.0 * n);
        assert!((de - expected).abs() < 0.01 * expected, "γ {:e}: ΔE {de:e} vs {expected:e}", p.strain);
    }
    assert!(r.drops.is_empty(), "no plastic event below 1e-5");
}

#[test]
fn a_run_cut_at_t_max_completes_its_terminal_state_by_minimisation() {
    let cfg = packing(1e-3);
    let full = step_strain(StepParameters::new(1e-6), cfg.clone()).unwrap();
    let cut = step_strain(StepParameters { t_max: 20.0, ..StepParameters::new(1e-6) }, cfg).unwrap();
    assert!(cut.converged && cut.terminal_by_minimization);
    assert!(cut.terminal().mean_force < 1e-14);
    // the curve ends at t_max (the terminal sample is the minimised state)
    let last_dynamic = cut.samples[cut.samples.len() - 2].time;
    assert!(last_dynamic <= 20.0 + 1e-9, "{last_dynamic}");
    // linear response: one basin, so the same G(∞) as the run to convergence
    let (a, b) = (cut.terminal().modulus, full.terminal().modulus);
    assert!((a - b).abs() < 1e-6 * b, "G(∞) {a} vs {b}");
}

#[test]
fn step_strain_relaxes_to_the_quasi_static_modulus_without_drift() {
    for dphi in [1e-2, 1e-3] {
        let cfg = packing(dphi);
        let gamma = 1e-6;
        let step = step_strain(StepParameters::new(gamma), cfg.clone()).unwrap();
        assert!(step.converged);
        let g_qs = aqs(cfg.clone(), gamma).points.last().unwrap().modulus;
        let g_inf = step.terminal().modulus;
        assert!((g_inf - g_qs).abs() < 0.02 * g_qs, "δφ {dphi}: G(∞) {g_inf} vs G_qs {g_qs}");
        // the affine modulus bounds the relaxed one; relaxation is monotone on the grid
        let g0 = step.samples[0].modulus;
        assert!(g0 > 1.5 * g_inf, "G(0) {g0} vs G(∞) {g_inf}");
        let decreasing = step.samples.windows(2).filter(|w| w[1].modulus <= w[0].modulus * (1.0 + 1e-9)).count();
        assert!(decreasing + 3 >= step.samples.len(), "G(t) decays");
        // E(0⁺) is the affine energy ≈ G(0) L² γ² / (2N), E(∞) ≈ G_qs L² γ² / (2N)
        let scale = cfg.cell.area() * gamma * gamma / (2.0 * cfg.len() as f64);
        assert!((step.samples[0].energy - g0 * scale).abs() < 0.02 * g0 * scale);
        assert!((step.terminal().energy - g_inf * scale).abs() < 0.02 * g_inf * scale);
        // δr grows, F decays
        assert!(step.terminal().displacement > step.samples[1].displacement);
        assert!(step.terminal().mean_force < 1e-14);
        // overdamped dynamics with pairwise forces cannot move the centre of mass
        let n = cfg.len() as f64;
        let mut cm = [0.0, 0.0];
        for (a, b) in step.relaxed.positions.iter().zip(&step.post_step.positions) {
            let d = step.relaxed.cell.separation(*a, *b);
            cm[0] += d[0] / n;
            cm[1] += d[1] / n;
        }
        let drift = cm[0].hypot(cm[1]);
        assert!(drift < 1e-6 * step.terminal().displacement, "CM drift {drift:e}");
        // the Fourier transform of G(t) (eqn 7) has the right limits: G'(ω → 0) = G_qs,
        // G'(ω → ∞) = G(0), G'' → 0 at both ends
        let (g1_low, g2_low) = step.fourier_modulus(1e-9);
        assert!((g1_low - g_inf).abs() < 1e-6 * g_inf && g2_low.abs() < 1e-3 * g_inf);
        let (g1_high, g2_high) = step.fourier_modulus(1e4);
        assert!((g1_high - g0).abs() < 0.01 * g0, "G'(∞) {g1_high} vs G(0) {g0}");
        assert!(g2_high.abs() < 0.05 * g0, "G''(∞) {g2_high}");
        // at N = 64 the settled-slope rule may find no window for some observables; those it
        // finds have the sign of the relaxation (G, E, F decay, δr grows) and a size in (0, 1.5)
        let ex = step.exponents();
        let fits = [(ex.modulus, -1.0), (ex.energy, -1.0), (ex.mean_force, -1.0), (ex.displacement, 1.0)];
        assert!(fits.iter().any(|(f, _)| f.is_some()), "δφ {dphi}: no exponent at all: {ex:?}");
        for (fit, sign) in fits.iter().filter_map(|(f, s)| f.as_ref().map(|f| (f, s))) {
            let beta = sign * fit.slope;
            assert!(beta > 0.0 && beta < 1.5, "δφ {dphi}: β = {beta} ({fit:?})");
        }
    }
}

/// One N = 64 sample close to jamming (δφ = 1e-5: small λ_min, slow relaxation).
fn near_jamming() -> Configuration {
    static SAMPLE: OnceLock<PreparedSample> = OnceLock::new();
    SAMPLE.get_or_init(|| prepare(PrepareParameters::paper(64, 2, vec![1e-5])).unwrap()).packings[0]
        .configuration
        .clone()
}

/// The last time of the relaxation's dynamics (the terminal sample is the completed `O(∞)`).
fn last_dynamic_time(r: &StepResult) -> f64 {
    r.samples[r.samples.len() - 2].time
}

/// The stall rule must not cut a relaxation that still progresses. Each sample is strained
/// within linear response (γ = 1e-6 at δφ = 1e-3; γ = 1e-8 near jamming, δφ = 1e-5, where
/// γ = 1e-6 already opens contacts) and at smaller γ (1e-8 at δφ = 1e-3, F ≈ 3e-9 at first;
/// 1e-9 near jamming): it runs at least as long as the linear run's `f_G(t)` is resolved
/// (> 1e-3), and linear response makes the two `f_G(t)` the same there
/// (measured: within 4.2e-3 relative near jamming, where δφN² = 0.04, and 1.1e-3 at
/// δφ = 1e-3; the check allows 1e-2).
/// (The rule it replaced — F < 1e-11 and less than halved over a decade — cut such runs.)
/// Much smaller strains do reach the floating-point floor: at γ = 1e-11 near jamming the
/// Euler steps stop moving the particles (a realised displacement below half the commanded
/// one) near t ≈ 450, and the rule rightly ends the dynamics there.
#[test]
fn the_stall_rule_cannot_cut_a_tiny_or_slow_relaxation() {
    for (cfg, linear_gamma, tiny_gamma) in [(near_jamming(), 1e-8, 1e-9), (packing(1e-3), 1e-6, 1e-8)] {
        let t_max = 3e3;
        let run =
            |gamma: f64| step_strain(StepParameters { t_max, ..StepParameters::new(gamma) }, cfg.clone()).unwrap();
        let linear = run(linear_gamma);
        {
            let gamma = tiny_gamma;
            let tiny = run(gamma);
            // not cut while the relaxation is resolved (f_G > 1e-3 in the linear run)
            let modulus = jamrheo::protocol::step::Observable::Modulus;
            let (ft, fl) = (tiny.normalized(modulus), linear.normalized(modulus));
            let resolved = fl.iter().filter(|(_, f)| *f > 1e-3).map(|(t, _)| *t).fold(0.0, f64::max);
            let a = last_dynamic_time(&tiny);
            assert!(a >= resolved, "γ = {gamma:e} cut at t = {a}, γ = {linear_gamma:e} is resolved to {resolved}");
            let mut compared = 0;
            for (x, y) in ft.iter().zip(&fl).filter(|(x, _)| x.1 > 1e-3) {
                assert_eq!(x.0, y.0, "same time grid");
                assert!(
                    (x.1 - y.1).abs() < 1e-2 * y.1.abs().max(0.1),
                    "γ = {gamma:e}, t = {}: f_G {} vs {}",
                    x.0,
                    x.1,
                    y.1
                );
                compared += 1;
            }
            assert!(compared > 40, "γ = {gamma:e}: {compared} points compared");
        }
    }
}

fn interpolate(r: &StepResult, t: f64) -> Option<f64> {
    r.samples.windows(2).find(|w| w[0].time <= t && t <= w[1].time).map(|w| {
        let f = (t - w[0].time) / (w[1].time - w[0].time);
        w[0].modulus + f * (w[1].modulus - w[0].modulus)
    })
}

#[test]
fn relaxation_modulus_is_converged_in_the_time_step() {
    let cfg = packing(1e-3);
    let run = |dt: f64| {
        let mut p = StepParameters::new(1e-6);
        p.dt = dt;
        p.points_per_decade = 40;
        step_strain(p, cfg.clone()).unwrap()
    };
    let default_dt = StepParameters::new(1e-6).dt;
    let (a, b) = (run(default_dt), run(0.5 * default_dt));
    let mut worst: f64 = 0.0;
    for i in 0..160 {
        let t = 0.2 * 10f64.powf(i as f64 / 40.0);
        if let (Some(ga), Some(gb)) = (interpolate(&a, t), interpolate(&b, t)) {
            worst = worst.max(((ga - gb) / gb).abs());
        }
    }
    eprintln!("dt {default_dt} vs {}: max relative difference of G(t) for t ≥ 0.2: {worst:.3e}", 0.5 * default_dt);
    assert!(worst < 5e-3, "{worst}");
    assert!(worst > 0.0, "the runs must differ (first-order Euler)");
}

/// Drives a state machine, replacing the state by its JSON round trip after every unit of
/// work (what a checkpoint + resume does).
fn drive_interrupted<S: StateMachine>(mut state: S) -> S::Output {
    loop {
        match state.advance().unwrap() {
            Advance::Done(out) => return out,
            Advance::Continue => {
                let json = serde_json::to_string(&state).unwrap();
                state = serde_json::from_str(&json).unwrap();
            }
        }
    }
}

fn drive_straight<S: StateMachine>(mut state: S) -> S::Output {
    loop {
        if let Advance::Done(out) = state.advance().unwrap() {
            return out;
        }
    }
}

#[test]
fn interrupted_runs_are_bitwise_identical() {
    let cfg = packing(1e-2);
    let mut p = StepParameters::new(1e-4);
    p.steps_per_advance = 700;
    let a = drive_straight(StepState::new(p.clone(), cfg.clone()));
    let b = drive_interrupted(StepState::new(p, cfg.clone()));
    assert_eq!(a, b);
    let q = AqsParameters { gamma_max: 3e-3, ..AqsParameters::default() };
    let a = drive_straight(AqsState::new(q.clone(), cfg.clone()));
    let b = drive_interrupted(AqsState::new(q, cfg));
    assert_eq!(a, b);
}

#[test]
fn quasi_static_shear_reaches_large_strains_with_plastic_events() {
    let mut cfg = random_configuration(32, &Mixture::default(), 0.9, 4);
    Fire::new()
        .minimize(&mut Interaction::new(SoftSpherePotential::default()), &mut cfg, &FireParameters::shear_stabilized())
        .unwrap();
    let params = AqsParameters { gamma_max: 1.0, ..AqsParameters::default() };
    let expected = params.strains().len();
    let r = quasi_static_shear(params, cfg).unwrap();
    assert_eq!(r.points.len(), expected);
    assert_eq!(r.points.last().unwrap().strain, 1.0);
    assert!(r.drops.len() >= 5, "plastic events up to γ = 1: {}", r.drops.len());
    assert!(r.drops.iter().all(|d| d.size > 0.0));
    // the flow stress is of the order of the pressure, finite and positive on average
    let mean: f64 = r.points.iter().filter(|p| p.strain > 0.2).map(|p| p.shear_stress).sum::<f64>()
        / r.points.iter().filter(|p| p.strain > 0.2).count() as f64;
    assert!(mean > 0.0 && mean.is_finite(), "mean flow stress {mean}");
}

#[test]
fn quasi_static_modulus_scales_as_the_square_root_of_dphi() {
    // N = 256 so that δφ N² ≫ 10 over δφ = 3e-3 … 3e-2 (below, a finite packing is in the
    // finite-size regime); two seeds in parallel
    let dphi = vec![3e-3, 1e-2, 3e-2];
    let seeds = [1u64, 2];
    let moduli: Vec<Vec<f64>> = std::thread::scope(|s| {
        let handles: Vec<_> = seeds
            .iter()
            .map(|&seed| {
                let dphi = dphi.clone();
                s.spawn(move || {
                    let sample = prepare(PrepareParameters::paper(256, seed, dphi)).unwrap();
                    sample
                        .packings
                        .iter()
                        .map(|p| aqs(p.configuration.clone(), 1e-8).points.last().unwrap().modulus)
                        .collect()
                })
            })
            .collect();
        handles.into_iter().map(|h| h.join().unwrap()).collect()
    });
    let mean: Vec<f64> =
        (0..dphi.len()).map(|i| moduli.iter().map(|m| m[i]).sum::<f64>() / seeds.len() as f64).collect();
    let fit = jamrheo::numerics::fits::fit_power_law(&dphi, &mean, 0.0, 1.0).unwrap();
    eprintln!("G_qs(δφ) = {mean:?}: exponent {:.3} ± {:.3}", fit.slope, fit.slope_standard_error);
    assert!((fit.slope - 0.5).abs() < 0.2, "exponent {}", fit.slope);
}
