//! Before a validation row is judged, its estimator is run on synthetic data made on the
//! campaign's own grid with known parameters that are not the paper's values; the largest
//! error of the recovered exponent is the row's systematic error on that grid (its floor, in
//! [`super::validation`]). An estimator that misses by more than [`RECOVERY_TOLERANCE`], or
//! cannot be applied to the grid at all, makes its row "not testable on this grid", with the
//! grid that would make it testable.
//!
//! The synthetic models:
//!
//! - the step relaxations ([`harmonic_relaxation`]): a harmonic spectrum `ρ(λ) ∝ λ^{−q}` on
//!   `[λ_min, 10]` (2000 modes at its quantiles), flat `A(λ)` and `B(λ) = 1/λ` (paper,
//!   Appendix B), whose exponents for `1 ≪ t ≪ 1/λ_min` are `β_G = β_E = 1 − q`,
//!   `β_F = 1 − q/2`, `β_δr = q/2`; `q ∈ {0.4, 0.6}`, `λ_min ∈ {10⁻⁵, 10⁻⁴}`;
//! - a relaxation far past yielding: `(1 + t)^{−β} e^{−t/10⁵}`, `β ∈ {0.7, 1.05}`;
//! - the softening of the moduli: `(1 + γ/γ_s)^{−a}` with `a ∈ {0.4, 0.6}`.

use crate::numerics::fits::fit_relaxation;

/// The largest recovery error with which a row is still testable on its grid.
pub const RECOVERY_TOLERANCE: f64 = 0.03;

/// What the synthetic recovery says of a row's estimator on its campaign's grid.
#[derive(Clone, Debug, PartialEq)]
pub enum Check {
    /// Recovered within [`RECOVERY_TOLERANCE`]: `error` is the largest miss, the row's floor.
    Recovered { error: f64, on: String },
    /// Missed by `error` (or could not be applied: `None`); `needs` names the grid that would
    /// make the row testable.
    NotTestable { error: Option<f64>, needs: String },
    /// No synthetic recovery exists for this estimator yet: the row is shown, not counted.
    Unchecked,
    /// A mean or a ratio of measured values, not a fitted exponent: nothing to recover.
    Direct,
}

impl Check {
    /// The check from the largest error over the synthetic cases (`None`: one was refused).
    pub fn from_errors(errors: &[Option<f64>], on: &str, needs: &str) -> Check {
        let worst = errors.iter().try_fold(0.0f64, |m, e| e.map(|e| m.max(e.abs())));
        match worst {
            Some(e) if e <= RECOVERY_TOLERANCE && !errors.is_empty() => Check::Recovered { error: e, on: on.into() },
            error => Check::NotTestable { error, needs: needs.into() },
        }
    }

    /// The measured systematic error the criterion allows beside 2 SE (0 without one).
    pub fn floor(&self) -> f64 {
        match self {
            Check::Recovered { error, .. } => *error,
            _ => 0.0,
        }
    }

    /// As printed in the table.
    pub fn describe(&self) -> String {
        match self {
            Check::Recovered { error, on } => format!("recovered within {error:.3} ({on})"),
            Check::NotTestable { error: Some(e), needs } => {
                format!("not testable on this grid: misses by {e:.3}; testable with {needs}")
            }
            Check::NotTestable { error: None, needs } => {
                format!("not testable on this grid: the estimator cannot be applied; testable with {needs}")
            }
            Check::Unchecked => "estimator not checked on synthetic data".into(),
            Check::Direct => "direct measurement".into(),
        }
    }
}

/// `ΔG`, `ΔE`, `F`, `δr` of the harmonic relaxation of `ρ(λ) ∝ λ^{−q}` on `[λ_min, 10]` at
/// the times `t` (module docs).
pub fn harmonic_relaxation(t: &[f64], q: f64, lambda_min: f64) -> [Vec<f64>; 4] {
    let m = 2000;
    let p = 1.0 - q;
    let (a, b) = (lambda_min.powf(p), 10f64.powf(p));
    let lambda: Vec<f64> = (0..m).map(|k| (a + (k as f64 + 0.5) / m as f64 * (b - a)).powf(1.0 / p)).collect();
    let mut out: [Vec<f64>; 4] = Default::default();
    for &t in t {
        let (mut g, mut e, mut f, mut r) = (0.0, 0.0, 0.0, 0.0);
        for &l in &lambda {
            let x = (-l * t).exp();
            g += x;
            e += 0.5 * x * x;
            f += l * x * x;
            r += (1.0 - x).powi(2) / l;
        }
        out[0].push(g);
        out[1].push(e);
        out[2].push(f.sqrt());
        out[3].push(r.sqrt());
    }
    out
}

/// The exponents of [`harmonic_relaxation`] (`β_G`, `β_E`, `β_F`, `β_δr`, each positive).
pub fn harmonic_exponents(q: f64) -> [f64; 4] {
    [1.0 - q, 1.0 - q, 1.0 - q / 2.0, q / 2.0]
}

/// The recovery of the step exponents `β_G`, `β_E`, `β_F`, `β_δr` by the relaxation rule on
/// the time grid `t` (module docs), with the spectrum's lower edge at each of `lambda_mins`
/// (the campaign's own λ_min where its modes measured one), one check per exponent. The
/// finite λ_min subtracts a constant `≈ λ_min^{1−q}/(1 − q)` from `ΔG`, which steepens its
/// local slope by a correction that decays only as `(λ_min t)^{1−q}`: this, not noise, is
/// the estimator's systematic error on a finite system.
pub fn step_recovery(t: &[f64], lambda_mins: &[f64]) -> [Check; 4] {
    let mut errors: [Vec<Option<f64>>; 4] = Default::default();
    for q in [0.4, 0.6] {
        for &lambda_min in lambda_mins {
            let curves = harmonic_relaxation(t, q, lambda_min);
            for (k, (y, beta)) in curves.iter().zip(harmonic_exponents(q)).enumerate() {
                let sign = if k == 3 { 1.0 } else { -1.0 };
                errors[k].push(fit_relaxation(t, y).ok().map(|f| sign * f.fit.slope - beta));
            }
        }
    }
    let t_max = t.iter().copied().fold(0.0, f64::max);
    let lows: Vec<String> = lambda_mins.iter().map(|l| format!("{l:.2e}")).collect();
    let lowest = lambda_mins.iter().copied().fold(f64::INFINITY, f64::min);
    let on = format!("harmonic ρ ∝ λ^−q, q = 0.4, 0.6, λ_min = {}, t ≤ {t_max:.3e}", lows.join(", "));
    let needs = format!(
        "a spectrum reaching λ_min ≤ 1e-5 (N ≳ {:.0} at this δφ), t_max ≥ 1e5",
        1156.0 * (lowest / 1e-5).max(1.0)
    );
    errors.map(|e| Check::from_errors(&e, &on, &needs))
}

/// The recovery of a relaxation exponent far past yielding by the relaxation rule on `t`
/// (module docs).
pub fn large_strain_recovery(t: &[f64]) -> Check {
    let errors: Vec<Option<f64>> = [0.7, 1.05]
        .iter()
        .map(|&beta| {
            let y: Vec<f64> = t.iter().map(|t| (1.0 + t).powf(-beta) * (-t / 1e5).exp()).collect();
            fit_relaxation(t, &y).ok().map(|f| -f.fit.slope - beta)
        })
        .collect();
    let t_max = t.iter().copied().fold(0.0, f64::max);
    Check::from_errors(&errors, &format!("(1 + t)^−β e^−t/1e5, β = 0.7, 1.05, t ≤ {t_max:.3e}"), "t_max ≥ 1e4")
}

#[cfg(test)]
mod tests {
    use super::*;

    fn step_grid(t_max: f64) -> Vec<f64> {
        let mut steps: Vec<u64> = (0..)
            .map(|i| 10f64.powf(i as f64 / 20.0).ceil() as u64)
            .take_while(|s| *s as f64 * 0.05 <= t_max)
            .collect();
        steps.dedup();
        steps.iter().map(|s| *s as f64 * 0.05).collect()
    }

    #[test]
    fn the_step_exponents_are_recovered_on_the_validation_time_grid() {
        // the validation campaigns' grid, t_max = 3e4, with λ_min = 1e-5: every exponent within
        // 0.03 (the largest miss, β_E at q = 0.6, is 0.026: the finite λ_min steepens ΔG, ΔE)
        let checks = step_recovery(&step_grid(3e4), &[1e-5]);
        for c in &checks {
            assert!(matches!(c, Check::Recovered { error, .. } if *error <= RECOVERY_TOLERANCE), "{c:?}");
        }
        assert!(checks[1].floor() > 0.02 && checks[2].floor() < 0.005, "{checks:?}");
        // with λ_min = 1e-4 the power law of ΔG and ΔE never settles within 0.03 of 1 − q (misses
        // of 0.038 and 0.044 at q = 0.6): β_G and β_E are not testable, β_F and β_δr are
        let soft = step_recovery(&step_grid(3e4), &[1e-4]);
        assert!(matches!(soft[0], Check::NotTestable { error: Some(e), .. } if (e - 0.0376).abs() < 0.002), "{soft:?}");
        assert!(matches!(soft[1], Check::NotTestable { error: Some(e), .. } if (e - 0.0437).abs() < 0.002), "{soft:?}");
        assert!(matches!(soft[2], Check::Recovered { .. }) && matches!(soft[3], Check::Recovered { .. }), "{soft:?}");
        // a grid that ends before the power law has a decade is not testable, and says so
        let short = step_recovery(&step_grid(5.0), &[1e-5]);
        assert!(short.iter().all(|c| matches!(c, Check::NotTestable { .. })), "{short:?}");
        assert!(short[0].describe().starts_with("not testable on this grid"), "{}", short[0].describe());
    }

    #[test]
    fn a_check_is_recovered_only_when_every_case_is() {
        assert_eq!(Check::from_errors(&[Some(0.01), Some(-0.02)], "x", "y").floor(), 0.02);
        assert!(matches!(Check::from_errors(&[Some(0.01), None], "x", "y"), Check::NotTestable { error: None, .. }));
        assert!(matches!(
            Check::from_errors(&[Some(0.05)], "x", "y"),
            Check::NotTestable { error: Some(e), .. } if (e - 0.05).abs() < 1e-12
        ));
        assert!(matches!(Check::from_errors(&[], "x", "y"), Check::NotTestable { .. }));
        assert_eq!(Check::Unchecked.floor(), 0.0);
    }
}
