//! Derived results of a campaign, pure functions of a [`Dataset`]:
//!
//! - [`curves`]: every recorded curve averaged pointwise over the seeds of its grid point;
//! - [`step_exponents`]: `β_G, β_E, β_F, β_δr` of the averaged step curves (paper eqn 9, Fig 6);
//! - [`delta_storage_samples`]: `ΔG'(ω, γ) = G'(ω, γ) − G_qs(γ)` per sample (Fig 1), `G_qs`
//!   read off the same sample's quasi-static curve at the same `γ`;
//! - [`onset_strains`]: the onset strain `γ_s` of softening from a crossover fit of
//!   `𝒢(x) = (1 + x)^{−1/2}` (eqn 3: `𝒢 = 1` for `x ≪ 1`, `∝ x^{−1/2}` for `x ≫ 1`) to
//!   `G_qs(γ)` and to `ΔG'(γ)`, per sample and for the mean;
//! - [`jamming_offsets`]: `φ0` and `β` of `G', G'' ∝ (φ − φ0)^β` per sample (Appendix A, Fig A3);
//! - [`scaling_laws`]: power laws across the grid (`G_qs(γ → 0) ∝ δφ^{1/2}`, `γ_s ∝ δφ`,
//!   `p ∝ δφ`, `z − z_iso ∝ δφ^{1/2}`, `ΔG' ∝ ω^{1/2}`).
//!
//! Every fit is a [`Fit`]: the model, the parameter, its value and standard error, the window
//! over which it was fitted (in the named variable), the rule that chose that window and the
//! number of points; fits of a mean also carry the statistics of the same fit over the
//! individual samples and, after [`bootstrap_fits`], the bootstrap over seeds of the whole
//! estimate (its standard error and 68 % interval). Nonlinear fits (the crossover `𝒢`, the
//! offset `(φ − φ0)^β`) are Levenberg–Marquardt fits with their covariance errors.

use super::aggregate::{self, Outcome, SliceKey, Stats};
use super::bootstrap::{bootstrap_dataset, Bootstrap, BootstrapEstimate};
use super::dataset::{Dataset, Sample};
use crate::engine::graph::JobKind;
use crate::numerics::fits::{fit_power_law, fit_relaxation, levenberg_marquardt, FitError};
use crate::numerics::fourier::complex_modulus;
use crate::protocol::aqs::{names as aqs, Aqs};
use crate::protocol::modes::names as modes;
use crate::protocol::oscillatory::{names as oscillatory, Oscillatory};
use crate::protocol::prepare::{names as prepare, Packing};
use crate::protocol::step::{names as step, Step};
use crate::protocol::{Axis, GridPoint, Protocol};
use serde::Serialize;

/// Curves of each protocol: (protocol, x series, y series).
pub const CURVES: &[(JobKind, &str, &[&str])] = &[
    (JobKind::Aqs, aqs::STRAIN, &[aqs::G_QS, aqs::SHEAR_STRESS, aqs::ENERGY_PER_PARTICLE, aqs::Z]),
    (
        JobKind::Step,
        step::TIME,
        &[
            step::MODULUS,
            step::ENERGY,
            step::MEAN_FORCE,
            step::DISPLACEMENT,
            step::SHEAR_STRESS,
            step::DELTA_MODULUS,
            step::DELTA_ENERGY,
            step::F_MODULUS,
            step::F_ENERGY,
        ],
    ),
    (JobKind::Oscillatory, oscillatory::CYCLE, &[oscillatory::CYCLE_STORAGE_MODULUS, oscillatory::CYCLE_LOSS_MODULUS]),
    (JobKind::Modes, modes::LAMBDA_CENTERS, &[modes::RHO_LAMBDA, modes::A_LAMBDA, modes::B_LAMBDA]),
    (JobKind::Modes, modes::OMEGA_CENTERS, &[modes::DOS_OMEGA]),
    (JobKind::Modes, modes::TIME, &[modes::DG_HARMONIC, modes::DE_HARMONIC, modes::DG_SIMULATED, modes::DE_SIMULATED]),
];

/// One averaged curve of one grid point.
#[derive(Clone, Debug)]
pub struct CurveAggregate {
    pub slice: SliceKey,
    pub x_name: &'static str,
    pub y_name: &'static str,
    pub curve: aggregate::AveragedCurve,
    pub n_expected: usize,
    pub n_failed: usize,
    pub n_not_stationary: usize,
}

/// The samples of `ds` grouped by grid point, in order of first appearance.
fn groups(ds: &Dataset) -> Vec<(SliceKey, Vec<&Sample>)> {
    let mut out: Vec<(SliceKey, Vec<&Sample>)> = Vec::new();
    for s in &ds.samples {
        let p = aggregate::grid_point(s.job());
        match out.iter_mut().find(|g| g.0 == p) {
            Some(g) => g.1.push(s),
            None => out.push((p, vec![s])),
        }
    }
    out
}

/// Series `O(t) − O(∞)` and their normalisations, whose terminal point is `0` by definition.
const TO_THE_END: [&str; 4] = [step::DELTA_MODULUS, step::DELTA_ENERGY, step::F_MODULUS, step::F_ENERGY];

/// The curve `(x, y)` of one sample (`None` when either series is missing). The terminal `0`
/// of a series `O(t) − O(∞)` (and of its normalisation) is left out: a log axis has no `0`,
/// and the fits of `ΔO ∝ t^−β` end before it.
pub fn sample_curve(s: &Sample, x: &str, y: &str) -> Option<aggregate::Curve> {
    let (x, y_name) = (s.series(x), y);
    let mut y = s.series(y);
    if TO_THE_END.contains(&y_name) && y.len() == x.len() && y.last() == Some(&0.0) {
        y = &y[..y.len() - 1];
    }
    let n = x.len().min(y.len());
    (n > 0).then(|| aggregate::Curve { x: x[..n].to_vec(), y: y[..n].to_vec() })
}

/// Averages every curve of [`CURVES`] over the seeds of each grid point.
pub fn curves(ds: &Dataset) -> Vec<CurveAggregate> {
    let mut out = Vec::new();
    for (point, group) in groups(ds) {
        let kind = group[0].job().kind;
        let count = |o: Outcome| group.iter().filter(|s| aggregate::outcome(s.job(), "") == Some(o.clone())).count();
        let (failed, not_stationary) = (count(Outcome::Failed), count(Outcome::NotStationary));
        for (_, x_name, ys) in CURVES.iter().filter(|c| c.0 == kind) {
            for y_name in ys.iter() {
                let cs: Vec<aggregate::Curve> =
                    group.iter().filter(|s| s.usable).filter_map(|s| sample_curve(s, x_name, y_name)).collect();
                if cs.is_empty() {
                    continue;
                }
                let grid = aggregate::common_grid(&cs);
                out.push(CurveAggregate {
                    slice: point.clone(),
                    x_name,
                    y_name,
                    curve: aggregate::average_curves(&cs, &grid),
                    n_expected: group.len(),
                    n_failed: failed,
                    n_not_stationary: not_stationary,
                });
            }
        }
    }
    out
}

/// A fitted parameter with its window and uncertainty.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Fit {
    /// The grid point (coordinates the fit runs over are `None`).
    #[serde(rename = "point")]
    pub slice: SliceKey,
    /// The sample, for per-sample fits.
    pub seed: Option<u64>,
    /// The fitted quantity (`delta_energy_t`, `g_qs`, `storage_modulus`, …).
    pub quantity: String,
    /// The model, e.g. `y = A t^s`.
    pub model: &'static str,
    /// The parameter (`beta_e`, `gamma_s`, `phi0`, `beta`, `exponent`).
    pub parameter: &'static str,
    /// Its value and standard error (from the fit's residuals).
    pub value: f64,
    pub se: f64,
    /// The prefactor of the model (`A`, `G0`).
    pub prefactor: f64,
    /// The variable of the window (`t`, `gamma`, `phi`, `dphi`, `omega`).
    pub variable: &'static str,
    /// The window actually used and the points in it.
    pub window_min: f64,
    pub window_max: f64,
    pub points: usize,
    /// The same fit over the individual samples (n = 0 when not done).
    pub per_sample: Stats,
    /// The rule that chose the window.
    pub window_rule: String,
    /// The range of the local slopes inside the window, in the parameter's sign (relaxation
    /// fits; `None` for fits whose rule does not test them).
    pub local_slopes: Option<(f64, f64)>,
    /// The bootstrap over seeds of the whole estimate (fits of a mean; `None` for per-sample
    /// fits and before [`bootstrap_fits`] ran).
    pub bootstrap: Option<BootstrapEstimate>,
}

/// Window rule of the crossover fits: every point up to the minimum of `y`.
pub const CROSSOVER_WINDOW: &str = "all γ with y > 0 up to the minimum of y (beyond it the packing hardens)";
/// Window rule of the offset fits: every δφ of the grid with `y > 0`.
pub const OFFSET_WINDOW: &str = "all δφ with y > 0";
/// Window rule of the power laws across a grid: every grid point with a positive mean.
pub const GRID_WINDOW: &str = "all grid points with a positive mean";

const NO_SAMPLES: Stats = Stats { n: 0, mean: f64::NAN, sd: f64::NAN, se: f64::NAN };

/// The step observables fitted as power laws, as the step protocol fits them (ΔG = G − G(∞)
/// and ΔE, F, δr): (curve, exponent name, sign: β = sign · slope).
pub use crate::protocol::step::EXPONENTS as FITTED;

/// The curve of a step sample that [`FITTED`] fits: `|ΔO|`, `F`, `δr` on the time grid, the
/// terminal (minimised) sample left out.
fn fitted_step_curve(s: &Sample, name: &str) -> Option<aggregate::Curve> {
    let mut c = sample_curve(s, step::TIME, name)?;
    if name == step::MEAN_FORCE || name == step::DISPLACEMENT {
        c.x.pop();
        c.y.pop();
    }
    c.y.iter_mut().for_each(|v| *v = v.abs());
    (!c.x.is_empty()).then_some(c)
}

/// The mean over the samples at `point` of the step curve `y_name` that [`FITTED`] fits, on
/// the grid of the samples' curves with the terminal sample left out; `None` without samples.
pub fn step_mean_curve(ds: &Dataset, point: &SliceKey, y_name: &str) -> Option<aggregate::AveragedCurve> {
    let k: Vec<aggregate::Curve> = ds
        .usable(JobKind::Step)
        .filter(|s| aggregate::grid_point(s.job()) == *point)
        .filter_map(|s| fitted_step_curve(s, y_name))
        .collect();
    (!k.is_empty()).then(|| aggregate::average_curves(&k, &aggregate::common_grid(&k)))
}

/// Power-law fits `O ∝ t^{∓β}` of each averaged step curve, each over the window that
/// [`fit_relaxation`] picks on that curve (`fits` module docs: the local-slope rule), with the
/// same rule applied to every sample's own curve for the per-sample exponents. A curve the rule
/// refuses has no fit here ([`step_refusal`] says why).
pub fn step_exponents(ds: &Dataset, curves: &[CurveAggregate]) -> Vec<Fit> {
    step_exponents_within(ds, curves, None)
}

/// The windows of the mean-curve step fits, by [`window_key`]: what a resample of the
/// bootstrap holds fixed.
pub type Windows = std::collections::BTreeMap<String, (f64, f64)>;

/// The key of a mean-curve fit's window in [`Windows`].
pub fn window_key(point: &SliceKey, quantity: &str) -> String {
    format!("{point:?} | {quantity}")
}

/// The windows `fits` chose, by [`window_key`].
pub fn windows_of(fits: &[Fit]) -> Windows {
    fits.iter()
        .filter(|f| f.seed.is_none())
        .map(|f| (window_key(&f.slice, &f.quantity), (f.window_min, f.window_max)))
        .collect()
}

/// [`step_exponents`], with the mean curves fitted over the windows in `fixed` where it has
/// one (the full sample's, held fixed in the bootstrap's resamples) instead of the window the
/// rule would choose on the resampled curve.
pub fn step_exponents_within(ds: &Dataset, curves: &[CurveAggregate], fixed: Option<&Windows>) -> Vec<Fit> {
    let mut out = Vec::new();
    for c in curves.iter().filter(|c| c.slice.protocol == Step::NAME) {
        let Some((_, beta, sign)) = FITTED.iter().find(|f| f.0 == c.y_name) else { continue };
        let members: Vec<&Sample> =
            ds.usable(JobKind::Step).filter(|s| aggregate::grid_point(s.job()) == c.slice).collect();
        let per: Vec<f64> = members
            .iter()
            .filter_map(|s| fitted_step_curve(s, c.y_name))
            .filter_map(|k| fit_relaxation(&k.x, &k.y).ok())
            .map(|f| sign * f.fit.slope)
            .collect();
        let Some(mean) = step_mean_curve(ds, &c.slice, c.y_name) else { continue };
        let y = mean.mean();
        let w = match fixed.and_then(|m| m.get(&window_key(&c.slice, c.y_name))) {
            Some(&(lo, hi)) => {
                let Some(fit) = fit_power_law(&mean.x, &y, lo * (1.0 - 1e-12), hi * (1.0 + 1e-12)) else { continue };
                crate::numerics::fits::WindowedFit {
                    fit,
                    rule: "the full sample's window, held fixed".into(),
                    local_slopes: (fit.slope, fit.slope),
                }
            }
            None => {
                let Ok(w) = fit_relaxation(&mean.x, &y) else { continue };
                w
            }
        };
        let f = w.fit;
        let (a, b) = (sign * w.local_slopes.0, sign * w.local_slopes.1);
        out.push(Fit {
            slice: c.slice.clone(),
            seed: None,
            quantity: c.y_name.to_string(),
            model: "O = A t^(∓β)",
            parameter: beta,
            value: sign * f.slope,
            se: f.slope_standard_error,
            prefactor: f.prefactor,
            variable: "t",
            window_min: f.t_min,
            window_max: f.t_max,
            points: f.points,
            per_sample: Stats::of(&per),
            window_rule: w.rule,
            local_slopes: Some((a.min(b), a.max(b))),
            bootstrap: None,
        });
    }
    out
}

/// Why [`fit_relaxation`] refuses the mean step curve `y_name` at `point` (`None`: it does
/// not, or there are no samples).
pub fn step_refusal(ds: &Dataset, point: &SliceKey, y_name: &str) -> Option<String> {
    let mean = step_mean_curve(ds, point, y_name)?;
    fit_relaxation(&mean.x, &mean.mean()).err().map(|e| e.to_string())
}

/// `G_qs` of one quasi-static sample at strain `gamma`: interpolated in `ln γ` on its curve,
/// its first (linear-response) value below the curve's first strain; `None` beyond its end.
pub fn quasi_static_modulus_at(aqs: &Sample, gamma: f64) -> Option<f64> {
    let c = sample_curve(aqs, aqs::STRAIN, aqs::G_QS)?;
    if gamma <= c.x[0] {
        return c.y.first().copied();
    }
    aggregate::interpolate(&c, gamma)
}

/// The mean over samples of `G_qs(γ)` at `dphi` ([`quasi_static_modulus_at`]; NaN without data).
pub fn mean_quasi_static_modulus(ds: &Dataset, dphi: f64, gamma: f64) -> f64 {
    let v: Vec<f64> = ds
        .usable(JobKind::Aqs)
        .filter(|a| a.job().point.dphi == Some(dphi))
        .filter_map(|a| quasi_static_modulus_at(a, gamma))
        .collect();
    Stats::of(&v).mean
}

/// `ΔG'(ω, γ) = G'(ω, γ) − G_qs(γ)` per oscillatory sample (Fig 1), with `G_qs(γ)` from the
/// quasi-static sample of the same seed and δφ (zero below jamming, δφ < 0, where the packing
/// has no rigidity). Samples without a quasi-static partner above jamming use the value the
/// oscillatory job computed itself (`delta_storage_modulus`), else they are skipped.
pub fn delta_storage_samples(ds: &Dataset) -> Vec<aggregate::Sample> {
    ds.of(JobKind::Oscillatory)
        .filter_map(|s| {
            let j = s.job();
            let point = aggregate::grid_point(j);
            let outcome = match aggregate::outcome(j, oscillatory::STORAGE_MODULUS)? {
                Outcome::Value(g) => {
                    let dphi = j.point.dphi.unwrap_or(0.0);
                    let g_qs = if dphi < 0.0 {
                        Some(0.0)
                    } else {
                        ds.find(JobKind::Aqs, j.seed, j.point.project(JobKind::Aqs.axes()))
                            .and_then(|a| quasi_static_modulus_at(a, j.point.gamma?))
                    };
                    match (g_qs, j.scalars.get(oscillatory::DELTA_STORAGE_MODULUS)) {
                        (Some(q), _) => Outcome::Value(g - q),
                        (None, Some(d)) => Outcome::Value(*d),
                        (None, None) => return None,
                    }
                }
                o => o,
            };
            Some(aggregate::Sample { slice: point, seed: j.seed, outcome })
        })
        .collect()
}

/// Minimises a unimodal-enough `f` over `[a, b]`: a scan of 241 points, then golden-section
/// refinement around the best; returns `(argmin, min)` and whether it lies at an end.
fn minimise(f: impl Fn(f64) -> f64, a: f64, b: f64) -> (f64, f64, bool) {
    const SCAN: usize = 240;
    let h = (b - a) / SCAN as f64;
    let (mut best, mut fbest) = (0, f64::INFINITY);
    for i in 0..=SCAN {
        let v = f(a + h * i as f64);
        if v < fbest {
            (best, fbest) = (i, v);
        }
    }
    let at_end = best == 0 || best == SCAN;
    let (mut lo, mut hi) = (a + h * best.saturating_sub(1) as f64, a + h * (best + 1).min(SCAN) as f64);
    let r = (5f64.sqrt() - 1.0) / 2.0;
    for _ in 0..80 {
        let (m1, m2) = (hi - r * (hi - lo), lo + r * (hi - lo));
        if f(m1) < f(m2) {
            hi = m2;
        } else {
            lo = m1;
        }
    }
    let x = 0.5 * (lo + hi);
    (x, f(x), at_end)
}

/// A fitted crossover `y = G0 𝒢(γ/γ_s)`, `𝒢(x) = (1 + x)^{−1/2}` (eqn 3).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CrossoverFit {
    pub g0: f64,
    pub onset: f64,
    /// Standard error of `γ_s` (Levenberg–Marquardt covariance of `ln γ_s`, times `γ_s`).
    pub onset_se: f64,
    pub window_min: f64,
    pub window_max: f64,
    pub points: usize,
}

/// Fits `ln y = ln G0 − ½ ln(1 + x/x_s)` by least squares over the points with `x, y > 0` up
/// to the minimum of `y` (beyond it the packing hardens, Fig A1b); `G0` in closed form, `x_s`
/// by a scan and golden-section search in `ln x_s` over three decades either side of the
/// data. `None` with fewer than 4 points or when the best `x_s` lies at the edge of the search
/// (no crossover inside the data).
pub fn crossover_fit(x: &[f64], y: &[f64]) -> Option<CrossoverFit> {
    let mut pts: Vec<(f64, f64)> =
        x.iter().zip(y).map(|(a, b)| (*a, *b)).filter(|(a, b)| *a > 0.0 && *b > 0.0 && b.is_finite()).collect();
    pts.sort_by(|a, b| a.0.total_cmp(&b.0));
    let last = pts.iter().enumerate().min_by(|a, b| a.1 .1.total_cmp(&b.1 .1))?.0;
    pts.truncate(last + 1);
    if pts.len() < 4 {
        return None;
    }
    let n = pts.len() as f64;
    let ln_g0 = |u: f64| pts.iter().map(|(a, b)| b.ln() + 0.5 * (a / u.exp()).ln_1p()).sum::<f64>() / n;
    let residual = |u: f64| {
        let c = ln_g0(u);
        pts.iter().map(|(a, b)| (b.ln() - c + 0.5 * (a / u.exp()).ln_1p()).powi(2)).sum::<f64>()
    };
    let (x0, x1) = (pts[0].0.ln(), pts[pts.len() - 1].0.ln());
    let span = 3.0 * std::f64::consts::LN_10;
    let (u, _, at_end) = minimise(residual, x0 - span, x1 + span);
    if at_end {
        return None;
    }
    // Levenberg–Marquardt from the scan's minimum, parameters (ln G0, ln γ_s): the minimum
    // and the covariance of both parameters together
    let model = |p: &[f64], x: f64| {
        let r = x / p[1].exp();
        (p[0] - 0.5 * r.ln_1p(), vec![1.0, 0.5 * r / (1.0 + r)])
    };
    let (x, y): (Vec<f64>, Vec<f64>) = pts.iter().map(|(a, b)| (*a, b.ln())).unzip();
    let f = levenberg_marquardt(&model, &x, &y, &[ln_g0(u), u]).ok()?;
    let onset = f.parameters[1].exp();
    Some(CrossoverFit {
        g0: f.parameters[0].exp(),
        onset,
        onset_se: onset * f.standard_errors[1],
        window_min: pts[0].0,
        window_max: pts[pts.len() - 1].0,
        points: pts.len(),
    })
}

fn crossover_row(point: SliceKey, seed: Option<u64>, quantity: &str, f: &CrossoverFit, per_sample: Stats) -> Fit {
    Fit {
        slice: point,
        seed,
        quantity: quantity.to_string(),
        model: "y = G0 (1 + γ/γ_s)^(-1/2)",
        parameter: "gamma_s",
        value: f.onset,
        se: f.onset_se,
        prefactor: f.g0,
        variable: "gamma",
        window_min: f.window_min,
        window_max: f.window_max,
        points: f.points,
        per_sample,
        window_rule: CROSSOVER_WINDOW.into(),
        local_slopes: None,
        bootstrap: None,
    }
}

/// The onset strains `γ_s`: of `G_qs(γ)` per δφ (quasi-static curves) and of `ΔG'(ω, γ)` per
/// (δφ, ω) over the oscillatory γ grid, each fitted to the mean and to every sample.
pub fn onset_strains(ds: &Dataset, curves: &[CurveAggregate]) -> Vec<Fit> {
    let mut out = Vec::new();
    for c in curves.iter().filter(|c| c.slice.protocol == Aqs::NAME && c.y_name == aqs::G_QS) {
        let per: Vec<f64> = ds
            .usable(JobKind::Aqs)
            .filter(|s| aggregate::grid_point(s.job()) == c.slice)
            .filter_map(|s| sample_curve(s, aqs::STRAIN, aqs::G_QS))
            .filter_map(|k| crossover_fit(&k.x, &k.y))
            .map(|f| f.onset)
            .collect();
        if let Some(f) = crossover_fit(&c.curve.x, &c.curve.mean()) {
            out.push(crossover_row(c.slice.clone(), None, aqs::G_QS, &f, Stats::of(&per)));
        }
    }
    let samples = delta_storage_samples(ds);
    let means = aggregate::aggregate(&samples);
    let mut slices: Vec<SliceKey> = means.iter().map(|a| a.slice.with(Axis::Strain, None)).collect();
    slices.dedup();
    for slice in slices.into_iter().filter(|p| p.point.dphi.is_some_and(|d| d > 0.0)) {
        let of = |p: &SliceKey| p.with(Axis::Strain, None) == slice;
        let (x, y): (Vec<f64>, Vec<f64>) =
            means.iter().filter(|a| of(&a.slice)).filter_map(|a| Some((a.slice.point.gamma?, a.stats.mean))).unzip();
        let mut seeds: Vec<u64> = samples.iter().filter(|s| of(&s.slice)).map(|s| s.seed).collect();
        seeds.sort_unstable();
        seeds.dedup();
        let per: Vec<f64> = seeds
            .iter()
            .filter_map(|seed| {
                let (x, y): (Vec<f64>, Vec<f64>) = samples
                    .iter()
                    .filter(|s| s.seed == *seed && of(&s.slice))
                    .filter_map(|s| match s.outcome {
                        Outcome::Value(v) => Some((s.slice.point.gamma?, v)),
                        _ => None,
                    })
                    .unzip();
                crossover_fit(&x, &y).map(|f| f.onset)
            })
            .collect();
        if let Some(f) = crossover_fit(&x, &y) {
            out.push(crossover_row(slice, None, oscillatory::DELTA_STORAGE_MODULUS, &f, Stats::of(&per)));
        }
    }
    out
}

/// A fitted `y = A (φ − φ0)^β`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct OffsetFit {
    pub phi0: f64,
    pub phi0_se: f64,
    pub beta: f64,
    pub beta_se: f64,
    pub prefactor: f64,
    pub window_min: f64,
    pub window_max: f64,
    pub points: usize,
}

/// Fits `ln y = ln A + β ln(φ − φ0)` over the points with `y > 0`: a start from a scan (for
/// each trial `φ0` below the smallest such `φ`, `φ_min − φ0` from 10⁻³ to 10 times the span of
/// `φ` in log, `A` and `β` by linear least squares), then Levenberg–Marquardt on
/// `(ln A, β, ln(φ_min − φ0))` for the minimum and the covariance of all three. Refused with
/// fewer than 6 points (2 × 3 parameters), when the best `φ0` lies at the edge of the search
/// (the data hold no offset), or when the fit does not converge or identify its parameters.
pub fn offset_fit(phi: &[f64], y: &[f64]) -> Result<OffsetFit, FitError> {
    let mut pts: Vec<(f64, f64)> =
        phi.iter().zip(y).map(|(a, b)| (*a, *b)).filter(|(a, b)| a.is_finite() && *b > 0.0 && b.is_finite()).collect();
    pts.sort_by(|a, b| a.0.total_cmp(&b.0));
    if pts.len() < 6 {
        return Err(FitError::TooFewPoints { points: pts.len(), parameters: 3 });
    }
    let (lo, hi) = (pts[0].0, pts[pts.len() - 1].0);
    let span = hi - lo;
    if span <= 0.0 {
        return Err(FitError::NotIdentifiable { condition: f64::INFINITY });
    }
    let line = |v: f64| {
        let phi0 = lo - v.exp();
        let xs: Vec<f64> = pts.iter().map(|p| (p.0 - phi0).ln()).collect();
        let ys: Vec<f64> = pts.iter().map(|p| p.1.ln()).collect();
        let n = xs.len() as f64;
        let (mx, my) = (xs.iter().sum::<f64>() / n, ys.iter().sum::<f64>() / n);
        let sxx: f64 = xs.iter().map(|x| (x - mx).powi(2)).sum();
        let sxy: f64 = xs.iter().zip(&ys).map(|(x, y)| (x - mx) * (y - my)).sum();
        let beta = sxy / sxx;
        let r: f64 = xs.iter().zip(&ys).map(|(x, y)| (y - my - beta * (x - mx)).powi(2)).sum();
        (beta, my - beta * mx, r)
    };
    let (v, _, at_end) = minimise(|v| line(v).2, (1e-3 * span).ln(), (10.0 * span).ln());
    if at_end {
        return Err(FitError::AtSearchEdge);
    }
    let (beta, ln_a, _) = line(v);
    // y = A (φ − φ0)^β with φ0 = φ_min − e^w: parameters (ln A, β, w)
    let model = |p: &[f64], x: f64| {
        let d = x - lo + p[2].exp();
        let l = d.ln();
        (p[0] + p[1] * l, vec![1.0, l, p[1] * p[2].exp() / d])
    };
    let (x, ly): (Vec<f64>, Vec<f64>) = pts.iter().map(|(a, b)| (*a, b.ln())).unzip();
    let f = levenberg_marquardt(&model, &x, &ly, &[ln_a, beta, v])?;
    let w = f.parameters[2].exp();
    Ok(OffsetFit {
        phi0: lo - w,
        phi0_se: w * f.standard_errors[2],
        beta: f.parameters[1],
        beta_se: f.standard_errors[1],
        prefactor: f.parameters[0].exp(),
        window_min: lo,
        window_max: hi,
        points: pts.len(),
    })
}

/// The seeds with oscillatory samples, ascending.
pub fn offset_seeds(ds: &Dataset) -> Vec<u64> {
    let mut seeds: Vec<u64> = ds.of(JobKind::Oscillatory).map(|s| s.job().seed).collect();
    seeds.sort_unstable();
    seeds.dedup();
    seeds
}

/// `(φ, y)` of one seed's oscillatory samples at `(ω, γ)`: `φ = φJ + δφ` of each, `y` its
/// `quantity` (`storage_modulus` or `loss_modulus`).
pub fn offset_data(ds: &Dataset, seed: u64, omega: f64, gamma: f64, quantity: &str) -> (Vec<f64>, Vec<f64>) {
    ds.usable(JobKind::Oscillatory)
        .filter(|s| {
            let j = s.job();
            j.seed == seed && j.point.omega == Some(omega) && j.point.gamma == Some(gamma)
        })
        .filter_map(|s| Some((ds.phi(seed, s.job().point.dphi?)?, s.number(quantity)?)))
        .unzip()
}

/// `φ0` and `β` of `G'(ω, γ)` and `G''(ω, γ) ∝ (φ − φ0)^β` (Appendix A, Fig A3): per sample
/// over its δφ grid at each (ω, γ) (φ = the sample's φJ + δφ), and their mean ± SE over samples.
pub fn jamming_offsets(ds: &Dataset) -> Vec<Fit> {
    let mut out = Vec::new();
    let omegas = ds.grid(JobKind::Oscillatory, |j| j.point.omega);
    let gammas = ds.grid(JobKind::Oscillatory, |j| j.point.gamma);
    let seeds = offset_seeds(ds);
    for &omega in &omegas {
        for &gamma in &gammas {
            for quantity in [oscillatory::STORAGE_MODULUS, oscillatory::LOSS_MODULUS] {
                let point = SliceKey::new(
                    Oscillatory::NAME,
                    GridPoint { omega: Some(omega), gamma: Some(gamma), ..GridPoint::default() },
                );
                let mut rows = Vec::new();
                for &seed in &seeds {
                    let (phi, y) = offset_data(ds, seed, omega, gamma, quantity);
                    if let Ok(f) = offset_fit(&phi, &y) {
                        rows.push((seed, f));
                    }
                }
                let stats = |g: fn(&OffsetFit) -> f64| Stats::of(&rows.iter().map(|r| g(&r.1)).collect::<Vec<_>>());
                for (seed, f) in &rows {
                    for (parameter, value, se) in [("phi0", f.phi0, f.phi0_se), ("beta", f.beta, f.beta_se)] {
                        out.push(offset_row(point.clone(), Some(*seed), quantity, parameter, value, se, f, NO_SAMPLES));
                    }
                }
                if let Some((_, first)) = rows.first() {
                    let (p0, b) = (stats(|f| f.phi0), stats(|f| f.beta));
                    out.push(offset_row(point.clone(), None, quantity, "phi0", p0.mean, p0.se, first, p0));
                    out.push(offset_row(point.clone(), None, quantity, "beta", b.mean, b.se, first, b));
                }
            }
        }
    }
    out
}

#[allow(clippy::too_many_arguments)]
fn offset_row(
    point: SliceKey,
    seed: Option<u64>,
    quantity: &str,
    parameter: &'static str,
    value: f64,
    se: f64,
    f: &OffsetFit,
    per_sample: Stats,
) -> Fit {
    Fit {
        slice: point,
        seed,
        quantity: quantity.to_string(),
        model: "y = A (φ − φ0)^β",
        parameter,
        value,
        se,
        prefactor: if seed.is_some() { f.prefactor } else { f64::NAN },
        variable: "phi",
        window_min: f.window_min,
        window_max: f.window_max,
        points: f.points,
        per_sample,
        window_rule: OFFSET_WINDOW.into(),
        local_slopes: None,
        bootstrap: None,
    }
}

/// A power law `y ∝ x^s` fitted to aggregated points `(x, mean)` in log-log, as a [`Fit`].
pub fn power_law_row(point: SliceKey, quantity: &str, variable: &'static str, pts: &[(f64, f64)]) -> Option<Fit> {
    let (x, y): (Vec<f64>, Vec<f64>) = pts.iter().copied().filter(|p| p.0 > 0.0 && p.1 > 0.0).unzip();
    let f = fit_power_law(&x, &y, 0.0, f64::INFINITY)?;
    Some(Fit {
        slice: point,
        seed: None,
        quantity: quantity.to_string(),
        model: "y = A x^s",
        parameter: "exponent",
        value: f.slope,
        se: f.slope_standard_error,
        prefactor: f.prefactor,
        variable,
        window_min: f.t_min,
        window_max: f.t_max,
        points: f.points,
        per_sample: NO_SAMPLES,
        window_rule: GRID_WINDOW.into(),
        local_slopes: None,
        bootstrap: None,
    })
}

/// Means of a per-sample quantity over the seeds at each δφ > 0 of the jobs of `kind`.
fn by_dphi(ds: &Dataset, kind: JobKind, value: impl Fn(&Sample) -> Option<f64>) -> Vec<(f64, f64)> {
    ds.grid(kind, |j| j.point.dphi)
        .into_iter()
        .filter(|d| *d > 0.0)
        .filter_map(|d| {
            let v: Vec<f64> = ds.usable(kind).filter(|s| s.job().point.dphi == Some(d)).filter_map(&value).collect();
            let st = Stats::of(&v);
            (st.n > 0).then_some((d, st.mean))
        })
        .collect()
}

/// Power laws across the grid (section II and Appendix A): pressure `p ∝ δφ`, excess contact
/// number `z − z_iso ∝ δφ^{1/2}`, `G_qs(γ → 0) ∝ δφ^{1/2}`, the onset strain `γ_s ∝ δφ`, and
/// `ΔG'(ω) ∝ ω^{1/2}` at the smallest γ of each δφ, fitted over the frequencies where
/// `ΔG' > G_qs` (above the onset `ω_s`, where `A ω^{1/2}` overtakes the plateau `A ω_s^{1/2}`).
pub fn scaling_laws(ds: &Dataset, onsets: &[Fit]) -> Vec<Fit> {
    let point = |protocol: &str| SliceKey::new(protocol, GridPoint::default());
    let mut out = Vec::new();
    let p = by_dphi(ds, JobKind::Packing, |s| s.number(prepare::PRESSURE));
    out.extend(power_law_row(point(Packing::NAME), prepare::PRESSURE, "dphi", &p));
    let z = by_dphi(ds, JobKind::Packing, |s| Some(s.number(prepare::Z)? - s.number(prepare::Z_ISO)?));
    out.extend(power_law_row(point(Packing::NAME), prepare::Z_MINUS_Z_ISO, "dphi", &z));
    let g = by_dphi(ds, JobKind::Aqs, |s| sample_curve(s, aqs::STRAIN, aqs::G_QS).and_then(|c| c.y.first().copied()));
    out.extend(power_law_row(point(Aqs::NAME), aqs::G_QS_LINEAR, "dphi", &g));
    for q in [aqs::G_QS, oscillatory::DELTA_STORAGE_MODULUS] {
        let mut pts: Vec<(f64, f64)> = onsets
            .iter()
            .filter(|f| f.quantity == q && f.seed.is_none())
            .filter_map(|f| Some((f.slice.point.dphi?, f.value)))
            .collect();
        if q == oscillatory::DELTA_STORAGE_MODULUS {
            // one ω: the one with the most δφ values
            let omegas: Vec<f64> =
                onsets.iter().filter(|f| f.quantity == q).filter_map(|f| f.slice.point.omega).collect();
            let best = omegas.iter().copied().max_by_key(|w| omegas.iter().filter(|x| *x == w).count());
            pts = onsets
                .iter()
                .filter(|f| f.quantity == q && f.slice.point.omega == best)
                .filter_map(|f| Some((f.slice.point.dphi?, f.value)))
                .collect();
            let Some(w) = best else { continue };
            out.extend(power_law_row(
                point(Oscillatory::NAME).with(Axis::Frequency, Some(w)),
                "gamma_s_delta_storage_modulus",
                "dphi",
                &pts,
            ));
        } else {
            out.extend(power_law_row(point(Aqs::NAME), "gamma_s_g_qs", "dphi", &pts));
        }
    }
    let delta = aggregate::aggregate(&delta_storage_samples(ds));
    let gamma0 = ds.grid(JobKind::Oscillatory, |j| j.point.gamma).first().copied();
    for dphi in ds.grid(JobKind::Oscillatory, |j| j.point.dphi).into_iter().filter(|d| *d > 0.0) {
        let pts: Vec<(f64, f64)> = delta
            .iter()
            .filter(|a| a.slice.point.dphi == Some(dphi) && a.slice.point.gamma == gamma0)
            .filter_map(|a| Some((a.slice.point.omega?, a.stats.mean)))
            .collect();
        let g_qs = gamma0.map(|g| mean_quasi_static_modulus(ds, dphi, g)).unwrap_or(f64::NAN);
        let above: Vec<(f64, f64)> =
            pts.iter().copied().filter(|p| g_qs.is_nan() || g_qs <= 0.0 || p.1 > g_qs).collect();
        out.extend(power_law_row(
            SliceKey::new(Oscillatory::NAME, GridPoint { dphi: Some(dphi), gamma: gamma0, ..GridPoint::default() }),
            oscillatory::DELTA_STORAGE_MODULUS,
            "omega",
            &above,
        ));
    }
    out
}

/// The active eigenvalues of a modes sample and, when it analysed a step, the weights `A_k`,
/// `B_k` of the same modes: `lambda_k`, `a_k`, `b_k` when recorded, else every eigenvalue
/// above the zero tolerance that is not a translation mode.
pub fn active_modes(s: &Sample) -> (Vec<f64>, Option<Vec<f64>>, Option<Vec<f64>>) {
    let (l, a, b) = (s.series(modes::LAMBDA_K), s.series(modes::A_K), s.series(modes::B_K));
    if !l.is_empty() {
        let w = |v: &[f64]| (v.len() == l.len()).then(|| v.to_vec());
        return (l.to_vec(), w(a), w(b));
    }
    let tol = s.number(modes::ZERO_TOLERANCE).unwrap_or(1e-10);
    let translations = modes::TRANSLATION_MODES.map(|m| s.number(m));
    let l = s
        .series(modes::EIGENVALUES)
        .iter()
        .enumerate()
        .filter(|(k, v)| **v > tol && !translations.contains(&Some(*k as f64)))
        .map(|(_, v)| *v)
        .collect();
    (l, None, None)
}

/// `ρ(λ)`, `D(Ω)`, `A(λ)`, `B(λ)` of the usable modes samples at `point`, pooled on common
/// zero-filled log bins ([`crate::protocol::modes::ensemble_spectra`]).
pub fn ensemble_spectra(ds: &Dataset, point: &SliceKey) -> Option<crate::protocol::modes::EnsembleSpectra> {
    let members: Vec<&Sample> =
        ds.usable(JobKind::Modes).filter(|s| aggregate::grid_point(s.job()) == *point).collect();
    // per sample: λ of the active modes, A(λ), B(λ) when recorded, and N
    type Modes = (Vec<f64>, Option<Vec<f64>>, Option<Vec<f64>>, usize);
    let data: Vec<Modes> = members
        .iter()
        .filter_map(|s| {
            let (l, a, b) = active_modes(s);
            Some((l, a, b, s.number(modes::N_PARTICLES)? as usize))
        })
        .collect();
    let modes: Vec<crate::protocol::modes::SampleModes> = data
        .iter()
        .map(|(l, a, b, n)| crate::protocol::modes::SampleModes {
            eigenvalues: l,
            n_particles: *n,
            a: a.as_deref(),
            b: b.as_deref(),
        })
        .collect();
    let per_decade = members.first().and_then(|s| s.number(modes::BINS_PER_DECADE)).unwrap_or(10.0) as u32;
    crate::protocol::modes::ensemble_spectra(&modes, per_decade)
}

/// The linear-response `(G'(ω), G''(ω))` of one modes sample from its recorded modes,
/// `L⁻² [∂²W/∂γ² − Σ_k ξ_k²/(λ_k + iω)]` over the active modes (Appendix B; `ζ = 1`), with
/// `L⁻² = G_aff/(∂²W/∂γ²)` from the recorded `g_aff` and `d2u_dgamma2`.
pub fn modes_complex_modulus(s: &Sample, omegas: &[f64]) -> Option<Vec<(f64, f64)>> {
    let (born, g_aff) = (s.number(modes::BORN)?, s.number(modes::G_AFF)?);
    if born == 0.0 {
        return None;
    }
    let inverse_area = g_aff / born;
    let tol = s.number(modes::ZERO_TOLERANCE).unwrap_or(1e-10);
    let translations = modes::TRANSLATION_MODES.map(|m| s.number(m));
    let (l, xi) = (s.series(modes::EIGENVALUES), s.series(modes::XI_PROJECTIONS));
    if l.is_empty() || l.len() != xi.len() {
        return None;
    }
    let active: Vec<(f64, f64)> = l
        .iter()
        .zip(xi)
        .enumerate()
        .filter(|(k, (v, _))| **v > tol && !translations.contains(&Some(*k as f64)))
        .map(|(_, (v, x))| (*v, x * x))
        .collect();
    Some(
        omegas
            .iter()
            .map(|&w| {
                let (mut re, mut im) = (born, 0.0);
                for &(l, x2) in &active {
                    let den = l * l + w * w;
                    re -= x2 * l / den;
                    im += x2 * w / den;
                }
                (re * inverse_area, im * inverse_area)
            })
            .collect(),
    )
}

/// The frequency grid of the modes' `G*(ω)`: `10^{−5} … 1`, 20 points per decade.
pub fn modes_frequencies() -> Vec<f64> {
    (0..=100).map(|i| 10f64.powf(-5.0 + i as f64 / 20.0)).collect()
}

/// The onset frequency `ω_s` of a storage modulus `G'(ω)` on a rising log grid (paper Fig A1a
/// and its inset, `G*/δφ^{1/2}` against `ω/δφ`): the lowest `ω` at which `ΔG'(ω) = G'(ω) − G_qs`
/// has reached the plateau `G_qs = G'(ω → 0)`, i.e. `G'(ω_s) = 2 G_qs`, where the rise
/// `A ω^{1/2}` overtakes the plateau in `G'(ω) ≈ G_qs [1 + (ω/ω_s)^{1/2}]`, so `ω_s = (G_qs/A)²`.
/// The same boundary chooses the frequencies of `ΔG' ∝ ω^{1/2}` in [`scaling_laws`].
/// `ln G'` is interpolated linearly in `ln ω` between the grid points that bracket `2 G_qs`.
/// `None` when `G'` never doubles on the grid, or has doubled already at its lowest `ω` (then
/// `ω_s` lies below the grid).
pub fn storage_onset(omega: &[f64], storage: &[f64], g_qs: f64) -> Option<f64> {
    if omega.len() != storage.len() || !(g_qs.is_finite() && g_qs > 0.0) {
        return None;
    }
    let target = 2.0 * g_qs;
    let first = storage.iter().position(|&s| s >= target)?;
    if first == 0 || storage[first - 1] <= 0.0 {
        return None;
    }
    let (w0, w1, s0, s1) = (omega[first - 1], omega[first], storage[first - 1], storage[first]);
    let f = (target / s0).ln() / (s1 / s0).ln();
    Some((w0.ln() + f * (w1 / w0).ln()).exp())
}

/// The key of a fit of a mean across resamples: what, where, which parameter.
pub fn fit_key(f: &Fit) -> String {
    format!(
        "{}|{}|{}|{:?}|{:?}|{:?}",
        f.slice.protocol, f.quantity, f.parameter, f.slice.point.dphi, f.slice.point.omega, f.slice.point.gamma
    )
}

/// Attaches to every fit of a mean in `fits` the bootstrap over seeds of the whole estimate:
/// `compute` (the function that produced `fits`) is rerun on each resampled campaign
/// ([`super::bootstrap`]) and the resampled values of the same fit summarised.
pub fn bootstrap_fits(
    ds: &Dataset,
    mut fits: Vec<Fit>,
    compute: impl Fn(&Dataset) -> Vec<Fit> + Sync,
    b: &Bootstrap,
) -> Vec<Fit> {
    let boot = bootstrap_dataset(
        ds,
        |r| compute(r).iter().filter(|f| f.seed.is_none()).map(|f| (fit_key(f), f.value)).collect(),
        b,
    );
    for f in fits.iter_mut().filter(|f| f.seed.is_none()) {
        f.bootstrap = boot.get(&fit_key(f)).copied();
    }
    fits
}

/// Every fit of a campaign: the step exponents, the onset strains, φ0 and β, the scaling
/// laws; each fit of a mean with the bootstrap over seeds of its whole estimate
/// ([`Bootstrap::default`], [`bootstrap_fits`]).
pub fn all_fits(ds: &Dataset, curves: &[CurveAggregate]) -> Vec<Fit> {
    let compute = |d: &Dataset, c: &[CurveAggregate]| {
        let mut fits = step_exponents(d, c);
        let onsets = onset_strains(d, c);
        fits.extend(scaling_laws(d, &onsets));
        fits.extend(onsets);
        fits.extend(jamming_offsets(d));
        fits
    };
    let fits = compute(ds, curves);
    bootstrap_fits(ds, fits, |d| compute(d, &self::curves(d)), &Bootstrap::default())
}

impl Fit {
    /// Whether the fit's grid point passes `f` (coordinates the fit runs over always pass).
    pub fn at(&self, f: &crate::engine::store::JobFilter) -> bool {
        let same = |a: Option<f64>, b: Option<f64>| match (a, b) {
            (Some(x), Some(y)) => (x - y).abs() <= 1e-9 * x.abs().max(y.abs()),
            _ => true,
        };
        f.kind.is_none_or(|k| k.as_str() == self.slice.protocol)
            && same(self.slice.point.dphi, f.point.dphi)
            && same(self.slice.point.gamma, f.point.gamma)
            && same(self.slice.point.omega, f.point.omega)
            && f.seed.is_none_or(|s| self.seed.is_none_or(|x| x == s))
    }
}

/// `G*_FT(ω) − G(∞)` of one step sample (paper eqn 7 and Fig 2): the Fourier transform of its
/// `ΔG(t) = G(t) − G(∞)`; `(ΔG'_FT, G''_FT)`.
pub fn fourier_delta_modulus(step: &Sample, omega: f64) -> Option<(f64, f64)> {
    let (t, g) = (step.series(step::TIME), step.series(step::MODULUS));
    let g_inf = step.number(step::G_INF)?;
    if t.is_empty() || t.len() != g.len() {
        return None;
    }
    let dg: Vec<f64> = g.iter().map(|x| x - g_inf).collect();
    let (gp, gpp) = complex_modulus(g_inf, t, &dg, omega);
    Some((gp - g_inf, gpp))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Eight step samples whose `|ΔE(t)|` is `(t + 1)^{−0.7} e^{−t/10⁵}`, one of them also
    /// wobbling in `ln` by 0.3 sin(2π log₁₀ t): the mean of the clean ones is fitted by the
    /// local-slope rule with the range of its local slopes recorded, the wobbling mean is
    /// refused and the refusal says why.
    #[test]
    fn step_exponents_test_the_power_law_and_record_why_they_refuse() {
        let mut steps: Vec<u64> = (0..=120).map(|i| 10f64.powf(i as f64 / 20.0).ceil() as u64).collect();
        steps.dedup();
        let t: Vec<f64> = steps.iter().map(|s| *s as f64 * 0.05).collect();
        let campaign = |wobble: f64| {
            let samples = (0..8u64)
                .map(|seed| {
                    let w = if seed == 0 { wobble } else { 0.0 };
                    let y: Vec<f64> = t
                        .iter()
                        .map(|&t| {
                            let eta = w * (std::f64::consts::TAU * t.log10()).sin();
                            (t + 1.0).powf(-0.7) * (-t / 1e5).exp() * (8.0 * eta).exp()
                        })
                        .collect();
                    Sample::synthetic(JobKind::Step, seed + 1, 1e-4, 1.0, &[(step::TIME, &t), (step::DELTA_ENERGY, &y)])
                })
                .collect();
            Dataset { samples }
        };
        let ds = campaign(0.0);
        let fits = step_exponents(&ds, &curves(&ds));
        let f = fits.iter().find(|f| f.parameter == step::BETA_E).expect("a β_E fit");
        assert_eq!(f.window_rule, crate::numerics::fits::LocalSlopeRule::RELAXATION.describe());
        assert!((f.value - 0.7).abs() < 0.02 && f.window_max >= 10.0 * f.window_min, "{f:?}");
        let (lo, hi) = f.local_slopes.unwrap();
        assert!(lo <= f.value + 1e-9 && f.value <= hi + 1e-9 && hi - lo <= 0.1, "{f:?}");
        assert!((f.per_sample.mean - 0.7).abs() < 0.02 && f.per_sample.n == 8, "{f:?}");
        let ds = campaign(0.3);
        let fits = step_exponents(&ds, &curves(&ds));
        assert!(fits.iter().all(|f| f.parameter != step::BETA_E), "{fits:?}");
        let point = aggregate::grid_point(ds.samples[0].job());
        let why = step_refusal(&ds, &point, step::DELTA_ENERGY).expect("a refusal");
        assert!(why.contains("local slopes"), "{why}");
    }

    #[test]
    fn storage_onset_recovers_a_known_crossover_frequency() {
        let omegas = modes_frequencies();
        let curve =
            |g_qs: f64, w_s: f64| -> Vec<f64> { omegas.iter().map(|w| g_qs * (1.0 + (w / w_s).sqrt())).collect() };
        // ω_s = 0.3 δφ with G_qs ∝ δφ^{1/2}: recovered within 1 %, and ω_s ∝ δφ^1
        let dphis = [1e-4f64, 1e-3, 1e-2];
        let onsets: Vec<f64> = dphis
            .iter()
            .map(|&d| {
                let w = storage_onset(&omegas, &curve(0.2 * d.sqrt(), 0.3 * d), 0.2 * d.sqrt()).unwrap();
                assert!((w / (0.3 * d) - 1.0).abs() < 0.01, "ω_s {w} at δφ {d}");
                w
            })
            .collect();
        let f = fit_power_law(&dphis, &onsets, 0.0, f64::INFINITY).unwrap();
        assert!((f.slope - 1.0).abs() < 0.01, "ω_s ∝ δφ^{}", f.slope);
        // below the grid (doubled at its lowest ω), never doubling, or no plateau: none
        assert_eq!(storage_onset(&omegas, &curve(1.0, 1e-7), 1.0), None);
        let saturating: Vec<f64> = omegas.iter().map(|w| 1.0 + 0.9 * w / (1.0 + w)).collect();
        assert_eq!(storage_onset(&omegas, &saturating, 1.0), None);
        assert_eq!(storage_onset(&omegas, &curve(1.0, 1e-3), 0.0), None);
        assert_eq!(storage_onset(&omegas[1..], &curve(1.0, 1e-3), 1.0), None);
    }

    #[test]
    fn crossover_fit_recovers_the_onset_strain() {
        // G0 = 0.3, γ_s = 2e-5 on a log grid 1e-9 … 1e-2, then hardening beyond the minimum
        let x: Vec<f64> = (0..=70).map(|i| 1e-9 * 10f64.powf(i as f64 / 10.0)).collect();
        let mut y: Vec<f64> = x.iter().map(|g| 0.3 / (1.0 + g / 2e-5).sqrt()).collect();
        let n = y.len();
        y[n - 1] = 1.0; // hardening: excluded (beyond the minimum)
        let f = crossover_fit(&x, &y).unwrap();
        assert!((f.onset / 2e-5 - 1.0).abs() < 1e-6, "{f:?}");
        assert!((f.g0 / 0.3 - 1.0).abs() < 1e-8);
        assert_eq!(f.points, n - 1);
        assert!(f.window_max < 1e-2);
        // ±5 % multiplicative noise: γ_s within 20 %, a finite error bar
        let noisy: Vec<f64> =
            y.iter().enumerate().map(|(i, v)| v * (1.0 + 0.05 * ((i * 7919 % 13) as f64 / 6.0 - 1.0))).collect();
        let f = crossover_fit(&x, &noisy).unwrap();
        assert!((f.onset / 2e-5 - 1.0).abs() < 0.2 && f.onset_se.is_finite() && f.onset_se > 0.0, "{f:?}");
        // a pure plateau has no crossover inside the data
        assert!(crossover_fit(&x[..30], &vec![0.3; 30]).is_none());
    }

    #[test]
    fn offset_fit_recovers_phi0_and_beta() {
        let phi = [0.838, 0.840, 0.842, 0.845, 0.850, 0.86];
        let y: Vec<f64> = phi.iter().map(|p: &f64| 2.0 * (p - 0.835f64).powf(1.2)).collect();
        let f = offset_fit(&phi, &y).unwrap();
        assert!((f.phi0 - 0.835).abs() < 1e-9, "{f:?}");
        assert!((f.beta - 1.2).abs() < 1e-7 && (f.prefactor - 2.0).abs() < 1e-6);
        assert_eq!((f.points, f.window_min, f.window_max), (6, 0.838, 0.86));
        // zeros below φ0 are left out; fewer than 2 × 3 points is refused, saying why
        let mut y0 = y.clone();
        y0[0] = 0.0;
        assert_eq!(offset_fit(&phi, &y0), Err(FitError::TooFewPoints { points: 5, parameters: 3 }));
        assert_eq!(
            offset_fit(&phi[..4], &y[..4]).unwrap_err().to_string(),
            "4 points for 3 parameters (at least 6 needed)"
        );
    }

    #[test]
    fn fourier_of_a_debye_relaxation() {
        // ΔG = e^{−t}: ΔG' = ω²/(1 + ω²), G'' = ω/(1 + ω²)
        let t: Vec<f64> = (0..=400).map(|i| if i == 0 { 0.0 } else { 1e-3 * 10f64.powf(i as f64 / 80.0) }).collect();
        let mut s = Sample::default();
        s.series.insert("time".into(), t.clone());
        s.series.insert("g_t".into(), t.iter().map(|x| 0.5 + (-x).exp()).collect());
        s.numbers.insert("g_inf".into(), 0.5);
        s.job = Some(crate::engine::store::JobRecord {
            kind: JobKind::Step,
            seed: 1,
            point: GridPoint::default(),
            state: crate::engine::store::JobState::Succeeded,
            result_path: None,
            scalars: Default::default(),
        });
        let (dg, gpp) = fourier_delta_modulus(&s, 1.0).unwrap();
        assert!((dg - 0.5).abs() < 1e-3 && (gpp - 0.5).abs() < 1e-3, "{dg} {gpp}");
    }
}
