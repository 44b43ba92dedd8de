//! Power laws: local slopes `d ln y / d ln t` and least-squares fits of `y = A t^s` in log-log
//! coordinates over a recorded window (paper, eqn 9 and Fig 6: `β_O` with `O ∝ t^{−β_O}`).
//!
//! The window of a relaxation exponent is picked by one rule, [`WindowRule`], fixed on
//! synthetic relaxations with known exponents before any campaign was looked at, and applied
//! to each observable on its own curve (never to one observable's window borrowed from
//! another):
//!
//! 1. the curve is the contiguous run of points with `y > 0`, ending before the first point
//!    after the maximum of `y` where `y < signal_floor · max y` (the difference `O(t) − O(∞)`
//!    is then no longer resolved above the noise of `O(∞)`);
//! 2. the local slope `s(t)` is the least-squares slope of `ln y` against `ln t` over the
//!    points within `slope_half_width` decades of `t`;
//! 3. the window starts at the first `t ≥ earliest` past the microscopic crossover, where the
//!    slope has settled: `|s(t) − s(t · 10^settle_lag)| ≤ settle_tolerance`;
//! 4. it ends at the last `t` up to which every local slope stays within `drift_tolerance` of
//!    `s(t_start)` (the slow end: the lowest modes, `t ≈ 1/λ_min`, or saturation);
//! 5. it is refused when it spans fewer than `min_decades` decades or fewer than
//!    2 × 2 points (two parameters), and the fit then reports no exponent.
//!
//! A mean over a few seeds of a relaxation from a random configuration (step strain far past
//! yielding) is a power law seen through sample noise: its local slopes wander by more than
//! `settle_tolerance` and the rule above finds no window. Such a curve gets a second rule,
//! [`CurvatureRule`], written down with its constants on synthetic noisy power laws before it
//! was applied to any campaign:
//!
//! 6. the curve is the contiguous signal of item 1, from `t ≥ earliest`;
//! 7. over a candidate window the quadratic `ln y = a + b u + c u²` (`u = ln t`) is fitted, and
//!    the window holds a power law when its slope changes by `|2c (u_max − u_min)| ≤
//!    slope_change_tolerance` from one end to the other: the same ±0.03 envelope that
//!    `drift_tolerance` allows the settled rule, read from a fit to all the points instead of
//!    from pointwise local slopes;
//! 8. of the windows that hold a power law, spanning `≥ min_decades` and `≥ 2 × 3` points
//!    (three parameters), the widest is taken, the earliest among equals; none: no exponent.
//!
//! Both rules accept windows whose local slopes are not one power law: a slope bump
//! (`a → b → a`), a stretched exponential, the mean `ΔG(t)` after a step far past yielding.
//! The analysis therefore fits with a third rule, [`LocalSlopeRule`], which tests the power law
//! itself instead of a proxy for it (written down after the two above had met the validation
//! campaigns; its constants were fixed on the generated suites of `tests/window_rules.rs`,
//! whose exponents, crossovers and cut-offs are not the paper's values):
//!
//! 9. the curve is the contiguous signal of item 1, from `x ≥ earliest`;
//! 10. the local slope at a point is the least-squares slope of `ln y` on `ln x` over the
//!     points within ± `slope_span / 2` decades of it (a quarter decade in all);
//! 11. a window holds a power law when every local slope whose span lies inside it is within
//!     ± `tolerance` (0.05) of the slope fitted over the whole window;
//! 12. of the windows that hold one, spanning `≥ min_decades` and `≥ min_points` points, the
//!     widest is taken, the earliest among equals; none: no exponent, and the refusal says why
//!     ([`Refusal`]), with the range of the curve's local slopes.
//!
//! Every fit records its window (`t_min`, `t_max`, `points`), the rule that chose it and, for
//! [`fit_window`], the range of the local slopes inside it. [`fit_relaxation`] is the local-slope
//! rule with [`LocalSlopeRule::RELAXATION`]; [`LocalSlopeRule::SPECTRUM`] is the same test for
//! curves without a microscopic crossover or a decay to noise (spectra, moduli against
//! frequency). The step protocol's own per-run fit keeps the settled rule (items 1–5).

use levenberg_marquardt::{LeastSquaresProblem, LevenbergMarquardt};
use nalgebra::storage::Owned;
use nalgebra::{DMatrix, DVector, Dyn};
use serde::{Deserialize, Serialize};
use thiserror::Error;

/// A fitted power law `y = prefactor · t^slope` over `[t_min, t_max]`.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct PowerLawFit {
    /// Exponent `s` (negative for a decay; the paper's `β = −s`).
    pub slope: f64,
    /// Standard error of `s` from the least-squares residuals.
    pub slope_standard_error: f64,
    /// Prefactor `A`.
    pub prefactor: f64,
    /// Window actually used.
    pub t_min: f64,
    /// Window actually used.
    pub t_max: f64,
    /// Number of points in the window.
    pub points: usize,
}

/// The rule that picks the fit window of a power law (module docs). The constants of
/// [`WindowRule::RELAXATION`] were fixed on the synthetic harmonic relaxations of the tests
/// (`ρ(λ) ∝ λ^{−1/2}`, `β_G = β_E = 1/2`, `β_F = 3/4`, `β_δr = 1/4`, recovered within 0.03)
/// before any validation campaign was analysed.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct WindowRule {
    /// Earliest start of the window (units of the variable; `t0` for relaxations: past the
    /// microscopic crossover `t ≈ 1/λ_max`).
    pub earliest: f64,
    /// Half-width of the local-slope window, in decades.
    pub slope_half_width: f64,
    /// Lag over which a settled slope may change by at most `settle_tolerance`, in decades.
    pub settle_lag: f64,
    /// Largest change of the local slope over `settle_lag` at the start.
    pub settle_tolerance: f64,
    /// Largest departure of the local slope from its value at the start, inside the window.
    pub drift_tolerance: f64,
    /// Smallest `y / max y` after the maximum that is still signal.
    pub signal_floor: f64,
    /// Narrowest window, in decades.
    pub min_decades: f64,
}

impl WindowRule {
    /// The rule for step-strain relaxations `ΔG`, `ΔE`, `F`, `δr` (module docs).
    pub const RELAXATION: WindowRule = WindowRule {
        earliest: 1.0,
        slope_half_width: 0.25,
        settle_lag: 0.5,
        settle_tolerance: 0.01,
        drift_tolerance: 0.03,
        signal_floor: 1e-4,
        min_decades: 1.0,
    };

    /// A one-line statement of the rule, recorded beside the fits it chose.
    pub fn describe(&self) -> String {
        format!(
            "settled slope: start t ≥ {} where |s(t) − s(t·10^{})| ≤ {}, end before s departs by > {}, y ≥ {} max y, ≥ {} decade(s)",
            self.earliest, self.settle_lag, self.settle_tolerance, self.drift_tolerance, self.signal_floor, self.min_decades
        )
    }
}

/// Least-squares slope of `ln y` on `ln t` over `pts` (already logarithms); `None` for fewer
/// than 2 distinct abscissae.
fn slope_of(pts: &[(f64, f64)]) -> Option<f64> {
    let n = pts.len() as f64;
    if pts.len() < 2 {
        return None;
    }
    let mx = pts.iter().map(|p| p.0).sum::<f64>() / n;
    let my = pts.iter().map(|p| p.1).sum::<f64>() / n;
    let sxx: f64 = pts.iter().map(|p| (p.0 - mx).powi(2)).sum();
    let sxy: f64 = pts.iter().map(|p| (p.0 - mx) * (p.1 - my)).sum();
    (sxx > 0.0).then(|| sxy / sxx)
}

/// The window `[t_min, t_max]` that `rule` picks on the curve `(t, y)` (module docs), `None`
/// where it finds no settled power law over `rule.min_decades`.
pub fn settled_window(t: &[f64], y: &[f64], rule: &WindowRule) -> Option<(f64, f64)> {
    // 1. the contiguous signal
    let pts = signal(t, y, rule.signal_floor);
    if pts.is_empty() {
        return None;
    }
    // 2. local slopes
    let h = rule.slope_half_width * std::f64::consts::LN_10;
    let slopes: Vec<Option<f64>> = (0..pts.len())
        .map(|i| {
            let x = pts[i].0;
            let lo = pts.partition_point(|p| p.0 < x - h);
            let hi = pts.partition_point(|p| p.0 <= x + h);
            // a slope needs the full half-width on both sides
            if pts[0].0 > x - h + 1e-9 || pts[pts.len() - 1].0 < x + h - 1e-9 {
                return None;
            }
            slope_of(&pts[lo..hi])
        })
        .collect();
    let lag = rule.settle_lag * std::f64::consts::LN_10;
    let earliest = rule.earliest.ln();
    // 3. the start: the first settled slope at t ≥ earliest
    let start = (0..pts.len()).find(|&i| {
        if pts[i].0 < earliest - 1e-12 {
            return false;
        }
        let j = pts.partition_point(|p| p.0 < pts[i].0 + lag - 1e-9);
        match (slopes[i], slopes.get(j).copied().flatten()) {
            (Some(a), Some(b)) => (a - b).abs() <= rule.settle_tolerance,
            _ => false,
        }
    })?;
    let s0 = slopes[start]?;
    // 4. the end: the last point before the slope departs from s0 (or is undefined)
    let mut end = start;
    for (k, s) in slopes.iter().enumerate().skip(start) {
        match s {
            Some(s) if (s - s0).abs() <= rule.drift_tolerance => end = k,
            _ => break,
        }
    }
    // the window extends the half-width of the last slope that held
    let t_end = (pts[end].0 + h).min(pts[pts.len() - 1].0);
    let (t_min, t_max) = (pts[start].0.exp(), t_end.exp());
    let inside = pts.iter().filter(|p| p.0 >= pts[start].0 - 1e-12 && p.0 <= t_end + 1e-12).count();
    // 5. refuse a narrow window
    (t_max >= t_min * 10f64.powf(rule.min_decades) * (1.0 - 1e-9) && inside >= 4).then_some((t_min, t_max))
}

/// A power law fitted over the window `rule` picks ([`settled_window`]).
pub fn fit_settled(t: &[f64], y: &[f64], rule: &WindowRule) -> Option<PowerLawFit> {
    let (lo, hi) = settled_window(t, y, rule)?;
    fit_power_law(t, y, lo * (1.0 - 1e-12), hi * (1.0 + 1e-12))
}

/// The rule for a power law seen through sample noise (module docs, items 6–8).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct CurvatureRule {
    /// Earliest start of the window, as [`WindowRule::earliest`].
    pub earliest: f64,
    /// Smallest `y / max y` after the maximum that is still signal, as [`WindowRule::signal_floor`].
    pub signal_floor: f64,
    /// Largest change of the quadratic fit's slope `b + 2cu` across the window.
    pub slope_change_tolerance: f64,
    /// Narrowest window, in decades.
    pub min_decades: f64,
}

impl CurvatureRule {
    /// The rule for the noisy mean step-strain relaxations, with the settled rule's
    /// [`WindowRule::RELAXATION`] start, signal floor and width, and its ±0.03 drift as the
    /// end-to-end change 0.06.
    pub const RELAXATION: CurvatureRule =
        CurvatureRule { earliest: 1.0, signal_floor: 1e-4, slope_change_tolerance: 0.06, min_decades: 1.0 };

    /// A one-line statement of the rule, recorded beside the fits it chose.
    pub fn describe(&self) -> String {
        format!(
            "least curvature: the widest window at t ≥ {} where a quadratic in ln t changes slope by ≤ {}, y ≥ {} max y, ≥ {} decade(s)",
            self.earliest, self.slope_change_tolerance, self.signal_floor, self.min_decades
        )
    }
}

/// The contiguous signal of `(t, y)` as `(ln t, ln y)` (module docs, item 1): from the first
/// positive point to before the first point that is non-positive or, after the maximum, below
/// `floor · max y`.
fn signal(t: &[f64], y: &[f64], floor: f64) -> Vec<(f64, f64)> {
    let all: Vec<(f64, f64)> =
        t.iter().zip(y).map(|(a, b)| (*a, *b)).filter(|(a, _)| *a > 0.0 && a.is_finite()).collect();
    let Some(first) = all.iter().position(|p| p.1 > 0.0 && p.1.is_finite()) else { return Vec::new() };
    let mut pts = Vec::new();
    let mut peak = 0.0f64;
    for &(a, b) in &all[first..] {
        if !(b > 0.0 && b.is_finite()) {
            break;
        }
        peak = peak.max(b);
        if b < floor * peak {
            break;
        }
        pts.push((a.ln(), b.ln()));
    }
    pts
}

/// The window `[t_min, t_max]` that `rule` picks on the curve `(t, y)` (module docs, items
/// 6–8), `None` where no window of `rule.min_decades` holds a power law.
pub fn curvature_window(t: &[f64], y: &[f64], rule: &CurvatureRule) -> Option<(f64, f64)> {
    let pts = signal(t, y, rule.signal_floor);
    let earliest = rule.earliest.ln() - 1e-12;
    let pts: Vec<(f64, f64)> = pts.into_iter().filter(|p| p.0 >= earliest).collect();
    // prefix sums of u^k (k ≤ 4) and u^k ln y (k ≤ 2), u centred for conditioning
    let centre = pts.iter().map(|p| p.0).sum::<f64>() / pts.len().max(1) as f64;
    let mut sums = vec![[0.0f64; 8]];
    for &(x, v) in &pts {
        let u = x - centre;
        let last = sums[sums.len() - 1];
        let terms = [1.0, u, u * u, u * u * u, u * u * u * u, v, u * v, u * u * v];
        sums.push(std::array::from_fn(|k| last[k] + terms[k]));
    }
    let min_span = rule.min_decades * std::f64::consts::LN_10 * (1.0 - 1e-9);
    let mut best: Option<(usize, usize)> = None;
    for i in 0..pts.len() {
        for j in (i + 5)..pts.len() {
            let span = pts[j].0 - pts[i].0;
            let wider = best.is_none_or(|(a, b)| span > pts[b].0 - pts[a].0 + 1e-12);
            if span < min_span || !wider {
                continue;
            }
            if let Some(c) = quadratic_coefficient(std::array::from_fn(|k| sums[j + 1][k] - sums[i][k])) {
                if (2.0 * c * span).abs() <= rule.slope_change_tolerance {
                    best = Some((i, j));
                }
            }
        }
    }
    best.map(|(i, j)| (pts[i].0.exp(), pts[j].0.exp()))
}

/// The coefficient `c` of the least-squares quadratic `a + b u + c u²` from the window's sums
/// `[Σ1, Σu, Σu², Σu³, Σu⁴, Σv, Σuv, Σu²v]` (Cramer's rule on the normal equations); `None`
/// when they are singular.
fn quadratic_coefficient(s: [f64; 8]) -> Option<f64> {
    let det3 = |a: [f64; 3], b: [f64; 3], c: [f64; 3]| {
        a[0] * (b[1] * c[2] - b[2] * c[1]) - a[1] * (b[0] * c[2] - b[2] * c[0]) + a[2] * (b[0] * c[1] - b[1] * c[0])
    };
    // rows of the normal matrix, and the right-hand side in place of the third column
    let (r0, r1, r2) = ([s[0], s[1], s[2]], [s[1], s[2], s[3]], [s[2], s[3], s[4]]);
    let d = det3(r0, r1, r2);
    (d.abs() > 0.0).then(|| det3([s[0], s[1], s[5]], [s[1], s[2], s[6]], [s[2], s[3], s[7]]) / d)
}

/// A relaxation's power law (module docs, items 9–12): the window of
/// [`LocalSlopeRule::RELAXATION`], or why there is none.
pub fn fit_relaxation(t: &[f64], y: &[f64]) -> Result<WindowedFit, Refusal> {
    fit_window(t, y, &LocalSlopeRule::RELAXATION)
}

/// The rule that accepts a window only where the curve is a power law in it (module docs,
/// items 9–12).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct LocalSlopeRule {
    /// Its name, as `jamrheo fit --rule` takes it.
    pub name: &'static str,
    /// Earliest start of the window (units of `x`; 0: none).
    pub earliest: f64,
    /// Smallest `y / max y` after the maximum that is still signal (0: any positive `y`).
    pub signal_floor: f64,
    /// Span of a local slope, in decades.
    pub slope_span: f64,
    /// Largest departure of a local slope from the window's fitted slope.
    pub tolerance: f64,
    /// Narrowest window, in decades.
    pub min_decades: f64,
    /// Fewest points in a window.
    pub min_points: usize,
}

impl LocalSlopeRule {
    /// Relaxations after a step (`ΔG`, `ΔE`, `F`, `δr`): past the microscopic crossover
    /// `t ≈ t0`, until the signal falls below 10⁻⁴ of its maximum.
    pub const RELAXATION: LocalSlopeRule = LocalSlopeRule {
        name: "relaxation",
        earliest: 1.0,
        signal_floor: 1e-4,
        slope_span: 0.25,
        tolerance: 0.05,
        min_decades: 1.0,
        min_points: 6,
    };

    /// Spectra and moduli against frequency (`ρ(λ)`, `A(λ)`, `G''(ω)`): the whole positive curve.
    pub const SPECTRUM: LocalSlopeRule = LocalSlopeRule {
        name: "spectrum",
        earliest: 0.0,
        signal_floor: 0.0,
        slope_span: 0.25,
        tolerance: 0.05,
        min_decades: 1.0,
        min_points: 6,
    };

    /// The rule called `name` (`relaxation`, `spectrum`).
    pub fn named(name: &str) -> Option<LocalSlopeRule> {
        [Self::RELAXATION, Self::SPECTRUM].into_iter().find(|r| r.name == name)
    }

    /// A one-line statement of the rule, recorded beside the fits it chose.
    pub fn describe(&self) -> String {
        format!(
            "local slope ({}): the widest window at x ≥ {}, y ≥ {} max y, ≥ {} decade(s) and ≥ {} points, in which every local slope over {} decade lies within ±{} of the fitted slope",
            self.name, self.earliest, self.signal_floor, self.min_decades, self.min_points, self.slope_span, self.tolerance
        )
    }
}

/// A power law over the window a [`LocalSlopeRule`] chose.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct WindowedFit {
    pub fit: PowerLawFit,
    /// The statement of the rule ([`LocalSlopeRule::describe`]).
    pub rule: String,
    /// The smallest and the largest local slope inside the window.
    pub local_slopes: (f64, f64),
}

/// Why a [`LocalSlopeRule`] gave no window.
#[derive(Clone, Debug, PartialEq, Error)]
pub enum Refusal {
    /// Too little positive signal past the start.
    #[error("the signal holds {points} points over {decades:.2} decades past x ≥ {earliest}; a window needs ≥ {min_points} points over ≥ {min_decades} decade(s)")]
    TooShort { points: usize, decades: f64, earliest: f64, min_points: usize, min_decades: f64 },
    /// No window is a power law.
    #[error("no window of ≥ {min_decades} decade(s) has every local slope within ±{tolerance} of its fitted slope (local slopes {lo:.3} … {hi:.3})")]
    NotPowerLaw { min_decades: f64, tolerance: f64, lo: f64, hi: f64 },
}

/// The power law `rule` finds on `(x, y)` (module docs, items 9–12), or why there is none.
pub fn fit_window(x: &[f64], y: &[f64], rule: &LocalSlopeRule) -> Result<WindowedFit, Refusal> {
    let earliest = if rule.earliest > 0.0 { rule.earliest.ln() - 1e-12 } else { f64::NEG_INFINITY };
    let pts: Vec<(f64, f64)> = signal(x, y, rule.signal_floor).into_iter().filter(|p| p.0 >= earliest).collect();
    let n = pts.len();
    let decades = if n > 1 { (pts[n - 1].0 - pts[0].0) / std::f64::consts::LN_10 } else { 0.0 };
    let too_short = || Refusal::TooShort {
        points: n,
        decades,
        earliest: rule.earliest,
        min_points: rule.min_points,
        min_decades: rule.min_decades,
    };
    if n < rule.min_points.max(3) || decades < rule.min_decades * (1.0 - 1e-9) {
        return Err(too_short());
    }
    let eps = 1e-9;
    let h = rule.slope_span / 2.0 * std::f64::consts::LN_10;
    // local slopes with their full span inside the signal, from ≥ 3 points
    let local: Vec<Option<f64>> = (0..n)
        .map(|k| {
            let u = pts[k].0;
            if u - h < pts[0].0 - eps || u + h > pts[n - 1].0 + eps {
                return None;
            }
            let lo = pts.partition_point(|p| p.0 < u - h - eps);
            let hi = pts.partition_point(|p| p.0 <= u + h + eps);
            if hi - lo < 3 {
                return None;
            }
            slope_of(&pts[lo..hi])
        })
        .collect();
    // prefix sums of 1, u, u², v, uv (u centred) for the slope of any window
    let centre = pts.iter().map(|p| p.0).sum::<f64>() / n as f64;
    let mut sums = vec![[0.0f64; 5]];
    for &(u, v) in &pts {
        let u = u - centre;
        let last = sums[sums.len() - 1];
        let terms = [1.0, u, u * u, v, u * v];
        sums.push(std::array::from_fn(|k| last[k] + terms[k]));
    }
    let slope = |i: usize, j: usize| {
        let s: [f64; 5] = std::array::from_fn(|k| sums[j + 1][k] - sums[i][k]);
        let sxx = s[2] - s[1] * s[1] / s[0];
        let sxy = s[4] - s[1] * s[3] / s[0];
        sxy / sxx
    };
    let min_span = rule.min_decades * std::f64::consts::LN_10 * (1.0 - 1e-9);
    let mut best: Option<(usize, usize, f64, f64)> = None;
    for i in 0..n {
        // the local slopes whose span starts at or after the window's start
        let k_lo = pts.partition_point(|p| p.0 - h < pts[i].0 - eps);
        let (mut k_hi, mut lo, mut hi, mut broken) = (k_lo, f64::INFINITY, f64::NEG_INFINITY, false);
        for j in (i + 1)..n {
            while k_hi < n && pts[k_hi].0 + h <= pts[j].0 + eps {
                match local[k_hi] {
                    Some(s) => (lo, hi) = (lo.min(s), hi.max(s)),
                    None => broken = true,
                }
                k_hi += 1;
            }
            let span = pts[j].0 - pts[i].0;
            if broken || k_hi <= k_lo || span < min_span || j + 1 - i < rule.min_points {
                continue;
            }
            if best.is_some_and(|(a, b, _, _)| span <= pts[b].0 - pts[a].0 + 1e-12) {
                continue;
            }
            let s = slope(i, j);
            if hi - s <= rule.tolerance && s - lo <= rule.tolerance {
                best = Some((i, j, lo, hi));
            }
        }
    }
    let Some((i, j, lo, hi)) = best else {
        let (lo, hi) =
            local.iter().flatten().fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), s| (a.min(*s), b.max(*s)));
        if !lo.is_finite() {
            return Err(too_short());
        }
        return Err(Refusal::NotPowerLaw { min_decades: rule.min_decades, tolerance: rule.tolerance, lo, hi });
    };
    let (t_lo, t_hi) = (pts[i].0.exp(), pts[j].0.exp());
    let fit = fit_power_law(x, y, t_lo * (1.0 - 1e-12), t_hi * (1.0 + 1e-12)).ok_or_else(too_short)?;
    Ok(WindowedFit { fit, rule: rule.describe(), local_slopes: (lo, hi) })
}

/// Least-squares fit of `ln y = ln A + s ln t` over the points with `t_min ≤ t ≤ t_max` and
/// `y > 0`; `None` with fewer than 3 such points.
pub fn fit_power_law(t: &[f64], y: &[f64], t_min: f64, t_max: f64) -> Option<PowerLawFit> {
    let pts: Vec<(f64, f64)> = t
        .iter()
        .zip(y)
        .filter(|(t, y)| **t >= t_min && **t <= t_max && **t > 0.0 && **y > 0.0)
        .map(|(t, y)| (t.ln(), y.ln()))
        .collect();
    let n = pts.len();
    if n < 3 {
        return None;
    }
    let nf = n as f64;
    let mx = pts.iter().map(|p| p.0).sum::<f64>() / nf;
    let my = pts.iter().map(|p| p.1).sum::<f64>() / nf;
    let sxx: f64 = pts.iter().map(|p| (p.0 - mx).powi(2)).sum();
    let sxy: f64 = pts.iter().map(|p| (p.0 - mx) * (p.1 - my)).sum();
    if sxx == 0.0 {
        return None;
    }
    let slope = sxy / sxx;
    let intercept = my - slope * mx;
    let rss: f64 = pts.iter().map(|p| (p.1 - intercept - slope * p.0).powi(2)).sum();
    let slope_standard_error = (rss / (nf - 2.0) / sxx).sqrt();
    Some(PowerLawFit {
        slope,
        slope_standard_error,
        prefactor: intercept.exp(),
        t_min: pts.iter().map(|p| p.0).fold(f64::INFINITY, f64::min).exp(),
        t_max: pts.iter().map(|p| p.0).fold(f64::NEG_INFINITY, f64::max).exp(),
        points: n,
    })
}

/// Why a nonlinear fit was refused.
#[derive(Clone, Debug, PartialEq, Error)]
pub enum FitError {
    /// Fewer points than twice the parameters: the fit would follow the noise.
    #[error("{points} points for {parameters} parameters (at least {needed} needed)", needed = .parameters * 2)]
    TooFewPoints { points: usize, parameters: usize },
    /// Levenberg–Marquardt stopped without meeting its tolerances.
    #[error("Levenberg–Marquardt did not converge: {reason}")]
    NotConverged { reason: String },
    /// The parameters are not determined by the data: `JᵀJ` is singular at the minimum (its
    /// condition number is above 1e12) or a standard error is not finite.
    #[error("parameters not identifiable (condition number of JᵀJ {condition:.1e})")]
    NotIdentifiable { condition: f64 },
    /// The best start lies at the edge of the parameter range searched: the data hold no
    /// crossover or offset inside it.
    #[error("the best fit lies at the edge of the search: no crossover or offset inside the data")]
    AtSearchEdge,
}

/// A nonlinear least-squares fit: parameters, their standard errors from the covariance
/// `s² (JᵀJ)⁻¹` at the minimum (`s² = RSS/(n − k)`), the residual sum of squares.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct NonlinearFit {
    pub parameters: Vec<f64>,
    pub standard_errors: Vec<f64>,
    pub residual_sum_of_squares: f64,
    pub points: usize,
    pub evaluations: usize,
}

struct Problem<'a, M> {
    model: &'a M,
    x: &'a [f64],
    y: &'a [f64],
    p: DVector<f64>,
}

impl<M: Fn(&[f64], f64) -> (f64, Vec<f64>)> LeastSquaresProblem<f64, Dyn, Dyn> for Problem<'_, M> {
    type ResidualStorage = Owned<f64, Dyn>;
    type JacobianStorage = Owned<f64, Dyn, Dyn>;
    type ParameterStorage = Owned<f64, Dyn>;

    fn set_params(&mut self, p: &DVector<f64>) {
        self.p.copy_from(p);
    }
    fn params(&self) -> DVector<f64> {
        self.p.clone()
    }
    fn residuals(&self) -> Option<DVector<f64>> {
        let p = self.p.as_slice();
        let r = DVector::from_iterator(self.x.len(), self.x.iter().zip(self.y).map(|(x, y)| (self.model)(p, *x).0 - y));
        r.iter().all(|v| v.is_finite()).then_some(r)
    }
    fn jacobian(&self) -> Option<DMatrix<f64>> {
        let p = self.p.as_slice();
        let (m, k) = (self.x.len(), p.len());
        let mut j = DMatrix::zeros(m, k);
        for (i, x) in self.x.iter().enumerate() {
            let (_, g) = (self.model)(p, *x);
            for (c, v) in g.iter().enumerate() {
                j[(i, c)] = *v;
            }
        }
        j.iter().all(|v| v.is_finite()).then_some(j)
    }
}

/// Fits `y ≈ model(p, x)` by Levenberg–Marquardt (the `levenberg-marquardt` crate, MINPACK's
/// algorithm, on nalgebra) from the start `p0`; `model` returns the value and its gradient in
/// `p`. Refuses fewer than `2 k` points for `k` parameters, a run that does not converge, and
/// parameters the data do not determine ([`FitError`]).
pub fn levenberg_marquardt<M: Fn(&[f64], f64) -> (f64, Vec<f64>)>(
    model: &M,
    x: &[f64],
    y: &[f64],
    p0: &[f64],
) -> Result<NonlinearFit, FitError> {
    let (n, k) = (x.len().min(y.len()), p0.len());
    if n < 2 * k {
        return Err(FitError::TooFewPoints { points: n, parameters: k });
    }
    let problem = Problem { model, x: &x[..n], y: &y[..n], p: DVector::from_column_slice(p0) };
    let (problem, report) = LevenbergMarquardt::new().minimize(problem);
    if !report.termination.was_successful() {
        return Err(FitError::NotConverged { reason: format!("{:?}", report.termination) });
    }
    let r = problem.residuals().ok_or(FitError::NotConverged { reason: "non-finite residuals".into() })?;
    let j = problem.jacobian().ok_or(FitError::NotConverged { reason: "non-finite Jacobian".into() })?;
    let rss = r.norm_squared();
    let jtj = j.transpose() * &j;
    let eig = jtj.clone().symmetric_eigen();
    let (lo, hi) = eig.eigenvalues.iter().fold((f64::INFINITY, 0.0f64), |(a, b), v| (a.min(v.abs()), b.max(v.abs())));
    let condition = if lo > 0.0 { hi / lo } else { f64::INFINITY };
    // a NaN condition number (a NaN Jacobian) is as unidentifiable as a huge one
    if condition.is_nan() || condition >= 1e12 {
        return Err(FitError::NotIdentifiable { condition });
    }
    let inverse = jtj.try_inverse().ok_or(FitError::NotIdentifiable { condition })?;
    let s2 = rss / (n - k) as f64;
    let standard_errors: Vec<f64> = (0..k).map(|i| (s2 * inverse[(i, i)]).max(0.0).sqrt()).collect();
    if standard_errors.iter().any(|e| !e.is_finite()) {
        return Err(FitError::NotIdentifiable { condition });
    }
    Ok(NonlinearFit {
        parameters: problem.p.as_slice().to_vec(),
        standard_errors,
        residual_sum_of_squares: rss,
        points: n,
        evaluations: report.number_of_evaluations,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn exact_power_law_is_recovered() {
        let t: Vec<f64> = (0..50).map(|i| 10f64.powf(i as f64 / 10.0)).collect();
        let y: Vec<f64> = t.iter().map(|t| 3.0 * t.powf(-0.75)).collect();
        let f = fit_power_law(&t, &y, 1.0, 1e3).unwrap();
        assert!((f.slope + 0.75).abs() < 1e-12);
        assert!((f.prefactor - 3.0).abs() < 1e-10);
        assert_eq!(f.points, 31);
        assert!(f.slope_standard_error < 1e-10);
        // the window is the range of the points used, whatever their order
        let (rt, ry): (Vec<f64>, Vec<f64>) = t.iter().rev().zip(y.iter().rev()).map(|(a, b)| (*a, *b)).unzip();
        let r = fit_power_law(&rt, &ry, 1.0, 1e3).unwrap();
        assert!((r.t_min - 1.0).abs() < 1e-12 && (r.t_max / 1e3 - 1.0).abs() < 1e-12, "{r:?}");
    }

    /// A harmonic relaxation with `ρ(λ) ∝ λ^{−1/2}` on `[λ_min, 10]` (M modes at the quantiles),
    /// flat `A(λ)` and `B(λ) = 1/λ` (paper, Appendix B): `ΔG = Σ A e^{−λt}`,
    /// `ΔE = ½ Σ λ B e^{−2λt}`, and for Gaussian mode vectors `F ∝ (Σ λ² B e^{−2λt})^{1/2}`,
    /// `δr ∝ (Σ B (1 − e^{−λt})²)^{1/2}`: exponents 1/2, 1/2, 3/4, 1/4 for `1 ≪ t ≪ 1/λ_min`,
    /// on the step protocol's grid (20 points per decade of steps of `Δt = 0.05`).
    fn harmonic_relaxation(lambda_min: f64) -> (Vec<f64>, [Vec<f64>; 4]) {
        let m = 4000;
        let (a, b) = (lambda_min.sqrt(), 10f64.sqrt());
        let lambda: Vec<f64> = (0..m).map(|k| (a + (k as f64 + 0.5) / m as f64 * (b - a)).powi(2)).collect();
        let mut steps: Vec<u64> = (0..=180).map(|i| 10f64.powf(i as f64 / 20.0).ceil() as u64).collect();
        steps.dedup();
        let t: Vec<f64> = steps.iter().map(|s| *s as f64 * 0.05).collect();
        let mut out: [Vec<f64>; 4] = Default::default();
        for &t in &t {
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
        (t, out)
    }

    #[test]
    fn the_window_rule_recovers_the_harmonic_exponents() {
        for lambda_min in [1e-5, 1e-4] {
            let (t, curves) = harmonic_relaxation(lambda_min);
            for (y, expected) in curves.iter().zip([-0.5, -0.5, -0.75, 0.25]) {
                let f = fit_settled(&t, y, &WindowRule::RELAXATION).expect("a settled power law");
                assert!((f.slope - expected).abs() < 0.03, "λ_min {lambda_min}: {expected} → {f:?}");
                // the window lies past the microscopic crossover and before 1/λ_min
                assert!(f.t_min >= 1.0 && f.t_max <= 1.0 / lambda_min && f.t_max >= 10.0 * f.t_min, "{f:?}");
            }
        }
        // the same rule with the old fixed start t = 1 and the G-chosen end biases δr upwards
        let (t, curves) = harmonic_relaxation(1e-5);
        let old = fit_power_law(&t, &curves[3], 1.0, 1.6e3).unwrap();
        assert!(old.slope > 0.265, "{old:?}");
    }

    #[test]
    fn no_power_law_gives_no_window() {
        // an exponential never settles to a constant local slope; a curve too short is refused
        let t: Vec<f64> = (0..100).map(|i| 10f64.powf(i as f64 / 20.0 - 1.0)).collect();
        let y: Vec<f64> = t.iter().map(|t| (-t).exp()).collect();
        assert!(settled_window(&t, &y, &WindowRule::RELAXATION).is_none());
        let short: Vec<f64> = t.iter().map(|t| t.powf(-0.5)).collect();
        assert!(settled_window(&t[..35], &short[..35], &WindowRule::RELAXATION).is_none(), "under a decade past t = 1");
        let w = settled_window(&t, &short, &WindowRule::RELAXATION).unwrap();
        assert!((w.0 - 1.0).abs() < 1e-12 && w.1 > 1e3, "{w:?}");
    }

    /// The mean over 8 seeds of `(t + 1)^{−β} e^{−t/τ} e^{η_k(t)}` on the step protocol's grid:
    /// a power law past the microscopic crossover `t ≈ 1` up to the cutoff `τ = 10⁴`, each seed's
    /// curve wobbling in `ln y` by `η_k`, three sinusoids in `log₁₀ t` of amplitude `wobble` and
    /// periods 0.6, 1 and 1.7 decades with random phases (`draw` seeds them).
    fn noisy_relaxation(beta: f64, wobble: f64, draw: u64) -> (Vec<f64>, Vec<f64>) {
        let mut steps: Vec<u64> = (0..=120).map(|i| 10f64.powf(i as f64 / 20.0).ceil() as u64).collect();
        steps.dedup();
        let t: Vec<f64> = steps.iter().map(|s| *s as f64 * 0.05).collect();
        let mut state = draw.wrapping_mul(0x9E37_79B9_7F4A_7C15) | 1;
        let mut uniform = move || {
            state = state.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
            (state >> 11) as f64 / (1u64 << 53) as f64
        };
        let phases: Vec<[f64; 3]> =
            (0..8).map(|_| std::array::from_fn(|_| std::f64::consts::TAU * uniform())).collect();
        let y = t
            .iter()
            .map(|&t| {
                let d = t.log10();
                let wobbles = phases.iter().map(|p| {
                    let eta: f64 = [0.6, 1.0, 1.7]
                        .iter()
                        .zip(p)
                        .map(|(period, phase)| wobble * (std::f64::consts::TAU * d / period + phase).sin())
                        .sum();
                    eta.exp()
                });
                (t + 1.0).powf(-beta) * (-t / 1e4).exp() * wobbles.sum::<f64>() / 8.0
            })
            .collect();
        (t, y)
    }

    #[test]
    fn the_curvature_rule_recovers_a_noisy_power_law() {
        let fit = |beta, wobble, draw| {
            let (t, y) = noisy_relaxation(beta, wobble, draw);
            let (lo, hi) = curvature_window(&t, &y, &CurvatureRule::RELAXATION).expect("a noisy power law");
            let f = fit_power_law(&t, &y, lo * (1.0 - 1e-12), hi * (1.0 + 1e-12)).unwrap();
            assert!(f.t_min >= 1.0 && f.t_max <= 1e4 && f.t_max >= 10.0 * f.t_min, "{f:?}");
            (f.slope + beta, settled_window(&t, &y, &WindowRule::RELAXATION).is_none())
        };
        // without the wobble, past the crossover and before the cutoff: within 0.01
        for beta in [0.5, 0.84, 0.92] {
            let (error, _) = fit(beta, 0.0, 0);
            assert!(error.abs() < 0.01, "β {beta}: error {error}");
        }
        // with it, the settled rule refuses most curves; the curvature rule is unbiased within
        // 0.01, and its scatter is the wobble's (≈ 0.03 over two decades)
        let runs: Vec<(f64, bool)> =
            (0..20).flat_map(|draw| [0.5, 0.84, 0.92].map(|beta| fit(beta, 0.1, draw))).collect();
        let n = runs.len() as f64;
        let bias = runs.iter().map(|r| r.0).sum::<f64>() / n;
        let rms = (runs.iter().map(|r| r.0 * r.0).sum::<f64>() / n).sqrt();
        let refused = runs.iter().filter(|r| r.1).count();
        assert!(bias.abs() < 0.01 && rms < 0.045, "bias {bias}, rms {rms}");
        assert!(refused >= 30, "the settled rule refused only {refused} of 60");
    }

    #[test]
    fn the_curvature_rule_finds_no_power_law_where_there_is_none() {
        let t: Vec<f64> = (0..80).map(|i| 10f64.powf(i as f64 / 20.0 - 1.0)).collect();
        for y in [
            t.iter().map(|t| (-t / 10.0).exp()).collect::<Vec<f64>>(),
            t.iter().map(|t| (-(t / 10.0).sqrt()).exp()).collect(),
            // t^{−1/2} turning into t^{−3/2} at t = 30: neither side holds a decade past t = 1
            t.iter().map(|t| t.powf(-0.5) / (1.0 + t / 30.0)).collect(),
        ] {
            assert!(curvature_window(&t, &y, &CurvatureRule::RELAXATION).is_none(), "{y:?}");
        }
        // a clean power law is found over the whole curve past t = 1, by the settled rule first
        let y: Vec<f64> = t.iter().map(|t| t.powf(-0.75)).collect();
        let w = curvature_window(&t, &y, &CurvatureRule::RELAXATION).unwrap();
        assert!((w.0 - 1.0).abs() < 1e-12 && (w.1 / t[79] - 1.0).abs() < 1e-12, "{w:?}");
        // and by the local-slope rule, which refuses the three curves above and says why
        let f = fit_relaxation(&t, &y).unwrap();
        assert!((f.fit.slope + 0.75).abs() < 1e-12 && (f.fit.t_min - 1.0).abs() < 1e-12, "{f:?}");
        assert!((f.local_slopes.0 + 0.75).abs() < 1e-9 && (f.local_slopes.1 + 0.75).abs() < 1e-9, "{f:?}");
        assert_eq!(f.rule, LocalSlopeRule::RELAXATION.describe());
        for y in [
            t.iter().map(|t| (-t / 10.0).exp()).collect::<Vec<f64>>(),
            t.iter().map(|t| (-(t / 10.0).sqrt()).exp()).collect(),
            t.iter().map(|t| t.powf(-0.5) / (1.0 + t / 30.0)).collect(),
        ] {
            let why = fit_relaxation(&t, &y).unwrap_err();
            assert!(matches!(why, Refusal::NotPowerLaw { .. } | Refusal::TooShort { .. }), "{why}");
        }
        // too short a signal past t = 1 is refused as such, naming the span
        let short = fit_relaxation(&t[..35], &y[..35]).unwrap_err();
        assert!(matches!(short, Refusal::TooShort { points: 15, .. }), "{short}");
        assert!(short.to_string().contains("0.70 decades"), "{short}");
    }

    #[test]
    fn levenberg_marquardt_recovers_known_parameters_and_their_errors() {
        // y = a e^{−b x} + noise of known size: the fitted SE matches the scatter of the fits
        let model = |p: &[f64], x: f64| {
            let e = (-p[1] * x).exp();
            (p[0] * e, vec![e, -p[0] * x * e])
        };
        let x: Vec<f64> = (0..40).map(|i| i as f64 * 0.1).collect();
        let exact: Vec<f64> = x.iter().map(|x| 2.0 * (-1.3 * x).exp()).collect();
        let f = levenberg_marquardt(&model, &x, &exact, &[1.0, 1.0]).unwrap();
        assert!((f.parameters[0] - 2.0).abs() < 1e-8 && (f.parameters[1] - 1.3).abs() < 1e-8, "{f:?}");
        let mut bs = Vec::new();
        let mut ses = Vec::new();
        let mut state = 5u64;
        for _ in 0..200 {
            let y: Vec<f64> = exact
                .iter()
                .map(|v| {
                    state = state.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
                    // uniform noise of standard deviation 0.01
                    v + 0.01 * 3f64.sqrt() * (2.0 * ((state >> 11) as f64 / (1u64 << 53) as f64) - 1.0)
                })
                .collect();
            let f = levenberg_marquardt(&model, &x, &y, &[1.0, 1.0]).unwrap();
            bs.push(f.parameters[1]);
            ses.push(f.standard_errors[1]);
        }
        let m = bs.iter().sum::<f64>() / 200.0;
        let spread = (bs.iter().map(|b| (b - m).powi(2)).sum::<f64>() / 199.0).sqrt();
        let se = ses.iter().sum::<f64>() / 200.0;
        assert!((se / spread - 1.0).abs() < 0.2, "covariance SE {se} vs scatter {spread}");
    }

    #[test]
    fn levenberg_marquardt_refuses_what_the_data_cannot_settle() {
        let model = |p: &[f64], x: f64| (p[0] + p[1] * x, vec![1.0, x]);
        // 3 points for 2 parameters: refused before fitting
        assert_eq!(
            levenberg_marquardt(&model, &[1.0, 2.0, 3.0], &[1.0, 2.0, 3.0], &[0.0, 0.0]),
            Err(FitError::TooFewPoints { points: 3, parameters: 2 })
        );
        // two parameters that only enter as a sum are not identifiable
        let sum = |p: &[f64], x: f64| ((p[0] + p[1]) * x, vec![x, x]);
        let x = [1.0, 2.0, 3.0, 4.0, 5.0];
        let y = [2.0, 4.1, 5.9, 8.0, 10.1];
        assert!(matches!(levenberg_marquardt(&sum, &x, &y, &[1.0, 0.5]), Err(FitError::NotIdentifiable { .. })));
    }

    #[test]
    fn too_few_points_give_no_fit() {
        assert!(fit_power_law(&[1.0, 2.0], &[1.0, 0.5], 0.0, 10.0).is_none());
    }
}
