//! The local-slope window rule (`numerics::fits`, module docs items 9–12) on generated suites
//! whose exponents, crossovers and cut-offs are not the paper's values, on the step protocol's
//! time grid of the validation campaigns (`t = Δt ⌈10^{i/20}⌉`, `Δt = 0.05`, up to
//! `t_max = 3·10⁴`), each curve the mean of 8 seeds with multiplicative Gaussian noise of
//! 2–10 % per point and seed (a fixed PCG stream):
//!
//! - power laws with a microscopic crossover and a cut-off, `y = (1 + t/t0)^{−β} e^{−t/t_c}`:
//!   over the fits the rule returns, |bias| ≤ 0.02 and r.m.s. error ≤ 0.04;
//! - slope bumps (`a → b → a`), two-regime crossovers (`a → b`) and stretched exponentials:
//!   at most 5 % of the curves get a slope that matches no regime within 0.05 (a stretched
//!   exponential's only regimes are the stretches of it that are power laws to ±0.05: a fit
//!   matches when every noise-free local slope in its window lies within 0.05 of it);
//! - the committed mean `f_G(t)` of the N = 256 validation campaign at γ = 1 is refused.

use jamrheo::numerics::fits::{fit_relaxation, fit_window, LocalSlopeRule, Refusal};

/// The step protocol's time grid up to `t_max`.
fn step_grid(t_max: f64) -> Vec<f64> {
    let mut steps: Vec<u64> =
        (0..).map(|i| 10f64.powf(i as f64 / 20.0).ceil() as u64).take_while(|s| *s as f64 * 0.05 <= t_max).collect();
    steps.dedup();
    steps.iter().map(|s| *s as f64 * 0.05).collect()
}

/// A PCG-64-like stream of standard normal deviates (Box–Muller), fixed by `seed`.
struct Normal(u64);

impl Normal {
    fn uniform(&mut self) -> f64 {
        self.0 = self.0.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
        ((self.0 >> 11) as f64 + 0.5) / (1u64 << 53) as f64
    }
    fn next(&mut self) -> f64 {
        let (u, v) = (self.uniform(), self.uniform());
        (-2.0 * u.ln()).sqrt() * (std::f64::consts::TAU * v).cos()
    }
}

/// The mean over 8 seeds of `y(t) (1 + σ ε_k(t))`.
fn noisy_mean(y: &[f64], sigma: f64, rng: &mut Normal) -> Vec<f64> {
    let mut mean = vec![0.0; y.len()];
    for _ in 0..8 {
        for (m, v) in mean.iter_mut().zip(y) {
            *m += v * (1.0 + sigma * rng.next()).max(1e-3) / 8.0;
        }
    }
    mean
}

const NOISE: [f64; 3] = [0.02, 0.05, 0.10];

#[test]
fn power_laws_with_a_crossover_and_a_cutoff_are_recovered_without_bias() {
    let t = step_grid(3e4);
    let mut rng = Normal(2027);
    let (mut errors, mut refused, mut curves) = (Vec::new(), 0usize, 0usize);
    let mut by_cutoff = [(0usize, 0usize); 3];
    for beta in [0.2, 0.35, 0.6, 0.7, 0.95, 1.1, 1.2] {
        for t0 in [1.0, 10.0] {
            for (c, tc) in [1e2, 1e3, 1e5].into_iter().enumerate() {
                for sigma in NOISE {
                    let y: Vec<f64> = t.iter().map(|t| (1.0 + t / t0).powf(-beta) * (-t / tc).exp()).collect();
                    let mean = noisy_mean(&y, sigma, &mut rng);
                    curves += 1;
                    by_cutoff[c].1 += 1;
                    match fit_relaxation(&t, &mean) {
                        Ok(f) => {
                            // the window holds the rule's promise
                            assert!(f.local_slopes.1 - f.fit.slope <= 0.05 + 1e-12, "{f:?}");
                            assert!(f.fit.slope - f.local_slopes.0 <= 0.05 + 1e-12, "{f:?}");
                            assert!(f.fit.t_max >= 10.0 * f.fit.t_min * (1.0 - 1e-9) && f.fit.t_min >= 1.0, "{f:?}");
                            errors.push(-f.fit.slope - beta);
                            by_cutoff[c].0 += 1;
                        }
                        Err(_) => refused += 1,
                    }
                }
            }
        }
    }
    let n = errors.len() as f64;
    let bias = errors.iter().sum::<f64>() / n;
    let rms = (errors.iter().map(|e| e * e).sum::<f64>() / n).sqrt();
    eprintln!("{} of {curves} fitted, {refused} refused; by cut-off (fitted, curves) {by_cutoff:?}; bias {bias:.4}, rms {rms:.4}", errors.len());
    assert!(bias.abs() <= 0.02 && rms <= 0.04, "bias {bias}, rms {rms} over {} fits", errors.len());
    // it fits a third of the curves whose cut-off leaves a power law over a decade (16 of 42
    // with t_c = 1e5: 10 % noise on 8 seeds moves quarter-decade slopes by more than 0.05) and
    // none of those whose cut-off leaves none
    assert!(by_cutoff[2].0 * 3 >= by_cutoff[2].1, "t_c = 1e5: {:?}", by_cutoff[2]);
    assert!(by_cutoff[0].0 * 10 <= by_cutoff[0].1, "t_c = 1e2: {:?}", by_cutoff[0]);
}

/// The fraction of `fits` (fitted slope, window) that match none of `regimes` within 0.05.
fn mismatches(fits: &[(f64, Vec<f64>)]) -> usize {
    fits.iter().filter(|(s, regimes)| regimes.iter().all(|r| (s - r).abs() > 0.05)).count()
}

#[test]
fn slope_bumps_and_two_regime_crossovers_get_the_slope_of_one_regime() {
    let t = step_grid(3e4);
    let mut rng = Normal(41);
    let mut bumps = Vec::new();
    let mut crossovers = Vec::new();
    let mut fitted = [0usize; 2];
    for a in [0.3, 0.65, 1.05] {
        for db in [-0.4, -0.2, 0.15, 0.3, 0.6] {
            let b: f64 = a + db;
            if b <= 0.05 {
                continue;
            }
            for centre in [30.0f64, 300.0, 2000.0] {
                for sigma in NOISE {
                    // a bump: the local slope −(a + (b − a) e^{−(log₁₀(t/centre)/0.3)²/2}),
                    // integrated in ln t
                    let mut ln_y = 0.0;
                    let mut y = Vec::new();
                    let mut last = t[0].ln();
                    for &x in &t {
                        let u = x.ln();
                        let d = (x / centre).log10() / 0.3;
                        ln_y -= (a + (b - a) * (-0.5 * d * d).exp()) * (u - last);
                        last = u;
                        y.push(ln_y.exp());
                    }
                    if let Ok(f) = fit_relaxation(&t, &noisy_mean(&y, sigma, &mut rng)) {
                        fitted[0] += 1;
                        bumps.push((-f.fit.slope, vec![a, b]));
                    }
                    // a crossover: t^{−a} (1 + t/centre)^{−(b − a)}
                    let y: Vec<f64> = t.iter().map(|t| t.powf(-a) * (1.0 + t / centre).powf(-(b - a))).collect();
                    if let Ok(f) = fit_relaxation(&t, &noisy_mean(&y, sigma, &mut rng)) {
                        fitted[1] += 1;
                        crossovers.push((-f.fit.slope, vec![a, b]));
                    }
                }
            }
        }
    }
    let (mb, mc) = (mismatches(&bumps), mismatches(&crossovers));
    eprintln!("bumps: {mb} of {} fits match no regime; crossovers: {mc} of {}", bumps.len(), crossovers.len());
    assert!(
        mb * 20 <= bumps.len() && mc * 20 <= crossovers.len(),
        "bumps {mb}/{}, crossovers {mc}/{}",
        bumps.len(),
        crossovers.len()
    );
    // a third of the 126 curves of each family are fitted (45 and 47)
    assert!(fitted[0] >= 40 && fitted[1] >= 40, "{fitted:?}");
}

#[test]
fn stretched_exponentials_get_no_slope_outside_their_power_law_stretches() {
    let t = step_grid(3e4);
    let mut rng = Normal(7);
    let (mut fits, mut bad, mut curves) = (0usize, 0usize, 0usize);
    let h = 0.125 * std::f64::consts::LN_10;
    for c in [0.15, 0.3, 0.45, 0.6, 0.8] {
        for tau in [3.0, 30.0, 300.0, 3000.0] {
            for sigma in NOISE {
                let y: Vec<f64> = t.iter().map(|t| (-(t / tau).powf(c)).exp()).collect();
                curves += 1;
                let Ok(f) = fit_relaxation(&t, &noisy_mean(&y, sigma, &mut rng)) else { continue };
                fits += 1;
                // the noise-free local slope d ln y / d ln t = −c (t/τ)^c, averaged over a quarter
                // decade: (ln y(t e^h) − ln y(t e^{−h})) / 2h
                let lny = |t: f64| -(t / tau).powf(c);
                let departs = t
                    .iter()
                    .filter(|x| **x >= f.fit.t_min * h.exp() && **x <= f.fit.t_max / h.exp())
                    .any(|x| ((lny(x * h.exp()) - lny(x / h.exp())) / (2.0 * h) - f.fit.slope).abs() > 0.05);
                bad += departs as usize;
            }
        }
    }
    eprintln!("stretched exponentials: {fits} of {curves} fitted, {bad} outside a power-law stretch");
    assert!(bad * 20 <= curves, "{bad} of {curves}");
}

/// `(t, mean f_G)` of the N = 256 validation campaign at δφ = 1e-4, γ = 1 (the inset of
/// Fig 5a, `docs/validation/fig-5.csv`).
fn committed_f_g() -> (Vec<f64>, Vec<f64>) {
    let csv = std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/docs/validation/fig-5.csv")).unwrap();
    csv.lines()
        .filter(|l| l.starts_with("(a) inset,\"δφ = 10^−4, γ = 1\","))
        .map(|l| {
            let f: Vec<&str> = l.rsplitn(5, ',').collect();
            (f[3].parse::<f64>().unwrap(), f[2].parse::<f64>().unwrap())
        })
        .unzip()
}

#[test]
fn the_mean_relaxation_far_past_yielding_is_refused() {
    let (t, y) = committed_f_g();
    assert!(t.len() >= 100 && t[0] == 0.0, "{} points", t.len());
    let sign_changes = y.windows(2).filter(|w| w[0] * w[1] < 0.0).count();
    assert!(sign_changes >= 10, "{sign_changes}");
    // the mean itself turns negative at t ≈ 5: no decade of signal past t = 1
    assert!(matches!(fit_relaxation(&t, &y), Err(Refusal::TooShort { .. })), "{:?}", fit_relaxation(&t, &y));
    // its magnitude dips to zero at every sign change: no window is a power law
    let magnitude: Vec<f64> = y.iter().map(|v| v.abs()).collect();
    let why = fit_relaxation(&t, &magnitude).unwrap_err();
    assert!(matches!(why, Refusal::NotPowerLaw { .. }), "{why}");
    assert!(why.to_string().contains("local slopes"), "{why}");
}

#[test]
fn the_spectrum_rule_fits_a_whole_positive_curve() {
    // a density ρ(λ) ∝ λ^{−0.3} on 20 bins per decade over 1e-5 … 1, rising to a peak at 1
    let lambda: Vec<f64> = (0..=100).map(|i| 10f64.powf(-5.0 + i as f64 / 20.0)).collect();
    let y: Vec<f64> = lambda.iter().map(|l| l.powf(-0.3) * (1.0 + (l / 0.1).powi(2)).powf(0.5)).collect();
    let f = fit_window(&lambda, &y, &LocalSlopeRule::SPECTRUM).unwrap();
    assert!((f.fit.slope + 0.3).abs() < 0.02 && (f.fit.t_min / lambda[0] - 1.0).abs() < 1e-12, "{f:?}");
    assert!(f.fit.t_max > 1e-2 && f.fit.t_max < 0.1, "{f:?}");
    // the relaxation rule starts at x = 1 and finds nothing there
    assert!(fit_window(&lambda, &y, &LocalSlopeRule::RELAXATION).is_err());
    assert_eq!(LocalSlopeRule::named("spectrum"), Some(LocalSlopeRule::SPECTRUM));
    assert_eq!(LocalSlopeRule::named("settled"), None);
}
