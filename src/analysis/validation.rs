//! The validation table: the paper's findings measured on a campaign, each row the
//! quantity, the paper's or the literature's value with its source, ours ± one standard error,
//! the criterion and whether it holds. The criteria are fixed here, before any run, and are
//! not tuned to the results:
//!
//! - an exponent or value agrees when `|ours − reference| ≤ max(2 SE, tolerance)`, with the
//!   tolerance 0.1 for exponents (the precision to which the paper quotes them: "≈ 1.2",
//!   "approximately −1/2") and 0.003 for φJ (its sample-to-sample spread at N ≈ 10³);
//! - a qualitative statement ("finite below φJ", "φ0 < φJ", "harmonic = simulation") has a
//!   stated inequality.
//!
//! A row whose data the campaign lacks says so ("not measured") instead of passing.
//! Pure functions of a [`Dataset`].

use super::aggregate::{self, GridPoint, Outcome, Stats};
use super::dataset::{closest, Dataset};
use super::derived::{self, sample_curve, Fit};
use super::fits::fit_power_law;
use crate::engine::graph::JobKind;

/// Whether a row holds.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Verdict {
    Agrees,
    Disagrees,
    /// Information only (no reference value to hold it to).
    Information,
    /// The campaign does not have the data.
    NotMeasured,
}

impl Verdict {
    /// As printed in the table.
    pub fn as_str(self) -> &'static str {
        match self {
            Self::Agrees => "yes",
            Self::Disagrees => "**no**",
            Self::Information => "—",
            Self::NotMeasured => "not measured",
        }
    }
}

/// One row of the table.
#[derive(Clone, Debug, PartialEq)]
pub struct Row {
    /// Section of the paper (`II`, `III`, `IV`, `A`, `B`).
    pub section: &'static str,
    pub quantity: String,
    /// The reference value and its source.
    pub reference: String,
    /// Ours, `mean ± SE` (and the window or the points used).
    pub ours: String,
    /// The criterion applied.
    pub criterion: String,
    pub verdict: Verdict,
}

/// Tolerance for exponents (the paper's "≈").
pub const EXPONENT_TOLERANCE: f64 = 0.1;
/// Tolerance for φJ (sample-to-sample spread at N ≈ 10³).
pub const PHI_J_TOLERANCE: f64 = 0.003;

fn g(x: f64) -> String {
    if x == 0.0 || !x.is_finite() {
        format!("{x}")
    } else if (1e-2..1e3).contains(&x.abs()) {
        format!("{x:.3}")
    } else {
        format!("{x:.2e}")
    }
}

fn pm(v: f64, se: f64) -> String {
    format!("{} ± {}", g(v), g(se))
}

/// A row comparing `value ± se` with `reference` at `tolerance`.
fn compare(section: &'static str, quantity: &str, reference: f64, source: &str, value: Option<(f64, f64, String)>, tolerance: f64) -> Row {
    match value {
        Some((v, se, detail)) if v.is_finite() => {
            let bound = (2.0 * se).max(tolerance);
            Row {
                section,
                quantity: quantity.into(),
                reference: format!("{} ({source})", g(reference)),
                ours: if detail.is_empty() { pm(v, se) } else { format!("{} ({detail})", pm(v, se)) },
                criterion: format!("|Δ| ≤ max(2 SE, {tolerance})"),
                verdict: if (v - reference).abs() <= bound { Verdict::Agrees } else { Verdict::Disagrees },
            }
        }
        _ => not_measured(section, quantity, &format!("{} ({source})", g(reference))),
    }
}

fn not_measured(section: &'static str, quantity: &str, reference: &str) -> Row {
    Row {
        section,
        quantity: quantity.into(),
        reference: reference.into(),
        ours: "—".into(),
        criterion: "—".into(),
        verdict: Verdict::NotMeasured,
    }
}

/// A fit's exponent as `(value, se, "n points, x ∈ [a, b]")`.
fn exponent_of(f: &Fit) -> (f64, f64, String) {
    (f.value, f.se, format!("{} points, {} ∈ [{}, {}]", f.points, f.variable, g(f.window_min), g(f.window_max)))
}

/// The per-sample mean ± SE of a fit (the fit of the mean when fewer than 2 samples).
fn per_sample(f: &Fit) -> (f64, f64, String) {
    if f.per_sample.n >= 2 {
        (f.per_sample.mean, f.per_sample.se, format!("{} samples, t ∈ [{}, {}]", f.per_sample.n, g(f.window_min), g(f.window_max)))
    } else {
        (f.value, f.se, format!("fit of the mean, t ∈ [{}, {}]", g(f.window_min), g(f.window_max)))
    }
}

/// The validation table of the campaign in `ds`; `slice` is the paper's δφ = 10⁻⁴ (or the
/// closest in the campaign).
pub fn table(ds: &Dataset, curves: &[derived::CurveAggregate]) -> Vec<Row> {
    let onsets = derived::onset_strains(ds, curves);
    let laws = derived::scaling_laws(ds, &onsets);
    let steps = derived::step_exponents(ds, &curves);
    let law = |q: &str| laws.iter().find(|f| f.quantity == q);
    let mut rows = Vec::new();
    let o_hern = "O'Hern et al. 2003";

    // Section II: jamming
    let phi_j: Vec<f64> = ds.usable(JobKind::Prepare).filter_map(|s| s.number("phi_j")).collect();
    let st = Stats::of(&phi_j);
    rows.push(compare(
        "II",
        "⟨φJ⟩",
        0.8455,
        "paper, N = 1156; 0.842 for N → ∞, O'Hern et al. 2003",
        (st.n > 0).then(|| (st.mean, st.se, format!("{} samples", st.n))),
        PHI_J_TOLERANCE,
    ));
    rows.push(Row {
        section: "II",
        quantity: "sample spread of φJ (s.d.)".into(),
        reference: "shrinks as N^(−1/(2ν)), ν ≈ 0.7 (O'Hern et al. 2003)".into(),
        ours: if st.n > 1 { g(st.sd) } else { "—".into() },
        criterion: "—".into(),
        verdict: if st.n > 1 { Verdict::Information } else { Verdict::NotMeasured },
    });
    rows.push(compare("II", "p ∝ δφ^a: a", 1.0, o_hern, law("pressure").map(exponent_of), EXPONENT_TOLERANCE));
    rows.push(compare("II", "z − z_iso ∝ δφ^a: a", 0.5, o_hern, law("z_minus_z_iso").map(exponent_of), EXPONENT_TOLERANCE));

    // Section III / Appendix A: quasi-static and oscillatory moduli
    rows.push(compare("A", "G_qs(γ → 0) ∝ δφ^a: a", 0.5, "paper eqn 2; O'Hern et al. 2003", law("g_qs_linear").map(exponent_of), EXPONENT_TOLERANCE));
    rows.push(compare("III", "γ_s(G_qs) ∝ δφ^a: a", 1.0, "paper eqn 3; Kawasaki et al. 2024", law("gamma_s_g_qs").map(exponent_of), EXPONENT_TOLERANCE));
    rows.push(compare("III", "G_qs ∝ γ^a beyond γ_s: a", -0.5, "paper eqn 4, Fig A1b", softening_exponent(ds, &curves, &onsets), EXPONENT_TOLERANCE));
    let slice = closest(&ds.grid(JobKind::Oscillatory, |j| j.dphi), 1e-4);
    let dg_omega = laws.iter().find(|f| f.quantity == "delta_storage_modulus" && f.variable == "omega" && f.point.dphi == slice);
    rows.push(compare(
        "A",
        &format!("ΔG'(ω) ∝ ω^a above ω_s (δφ = {}): a", slice.map(g).unwrap_or_default()),
        0.5,
        "paper eqn 2, Fig A1a; Tighe et al. 2011",
        dg_omega.map(exponent_of),
        EXPONENT_TOLERANCE,
    ));
    let omega_s = onset_frequencies(ds);
    let (x, y): (Vec<f64>, Vec<f64>) = omega_s.iter().copied().unzip();
    let ws = fit_power_law(&x, &y, 0.0, f64::INFINITY).map(|f| (f.slope, f.slope_standard_error, format!("{} δφ, ω_s = (G_qs/A)²", f.points)));
    rows.push(compare("A", "ω_s ∝ δφ^a: a", 1.0, "paper below eqn 2", ws, EXPONENT_TOLERANCE));
    rows.push(compare("A", "G''(ω) ∝ ω^a below ω_s: a", 1.0, "paper, Fig A1a", loss_below_onset(ds, &omega_s), EXPONENT_TOLERANCE));
    rows.push(compare(
        "III",
        "collapse ΔG'/ω^½ vs γ/δφ: slope beyond γ/δφ = 1",
        -0.5,
        "paper Fig 1b (\"approximately −1/2\")",
        collapse_exponent(ds),
        EXPONENT_TOLERANCE,
    ));

    // Section IV: step strain
    let step_slice = closest(&ds.grid(JobKind::Step, |j| j.dphi), 1e-4);
    let g_min = ds.grid(JobKind::Step, |j| j.gamma).first().copied();
    let g_max = ds.grid(JobKind::Step, |j| j.gamma).last().copied();
    let step_fit = |name: &str, gamma: Option<f64>| steps.iter().find(|f| f.parameter == name && f.point.dphi == step_slice && f.point.gamma == gamma);
    let at = |gamma: Option<f64>| format!("δφ = {}, γ = {}", step_slice.map(g).unwrap_or_default(), gamma.map(g).unwrap_or_default());
    for (name, label, reference) in [("beta_g", "G(t) − G(∞) ∝ t^−β: β", 0.5), ("beta_e", "ΔE(t) ∝ t^−β: β", 0.5), ("beta_f", "F(t) ∝ t^−β: β", 0.75), ("beta_dr", "δr(t) ∝ t^β: β", 0.25)] {
        rows.push(compare("IV", &format!("{label} ({})", at(g_min)), reference, "paper eqn 9, Fig 4", step_fit(name, g_min).map(per_sample), EXPONENT_TOLERANCE));
    }
    for (name, label, reference) in [("beta_e", "β_E", 0.84), ("beta_f", "β_F", 0.92)] {
        rows.push(compare(
            "IV",
            &format!("{label} at large γ ({})", at(g_max)),
            reference,
            "paper Fig 6; Chacko et al. 2019, Nishikawa et al. 2022",
            step_fit(name, g_max).filter(|_| g_max.is_some_and(|x| x >= 0.1)).map(per_sample),
            EXPONENT_TOLERANCE,
        ));
    }

    // Appendix A: below jamming
    rows.extend(below_jamming(ds));

    // Appendix B: modes and the harmonic approximation
    rows.extend(modes_rows(ds, &curves));

    // Fig 2: step (FT) vs oscillatory shear
    rows.extend(equivalence_rows(ds));
    rows
}

/// The slope of `G_qs(γ)` between `3 γ_s` and the minimum of the mean curve, at the δφ with
/// the widest such window.
fn softening_exponent(_ds: &Dataset, curves: &[derived::CurveAggregate], onsets: &[Fit]) -> Option<(f64, f64, String)> {
    let mut best: Option<(f64, f64, String, usize)> = None;
    for f in onsets.iter().filter(|f| f.quantity == "g_qs" && f.seed.is_none()) {
        let Some(c) = curves.iter().find(|c| c.point == f.point && c.y_name == "g_qs") else { continue };
        let mean = c.curve.mean();
        let fit = fit_power_law(&c.curve.x, &mean, 3.0 * f.value, f.window_max)?;
        if best.as_ref().is_none_or(|b| fit.points > b.3) {
            best = Some((
                fit.slope,
                fit.slope_standard_error,
                format!("δφ = {}, γ ∈ [{}, {}], {} points", g(f.point.dphi.unwrap_or(f64::NAN)), g(fit.t_min), g(fit.t_max), fit.points),
                fit.points,
            ));
        }
    }
    best.map(|b| (b.0, b.1, b.2))
}

/// `ω_s(δφ)` at the smallest γ: `(G_qs/A)²` with `A` the geometric mean of `ΔG'/ω^½` over the
/// frequencies where `ΔG' > G_qs` (where none, over all).
fn onset_frequencies(ds: &Dataset) -> Vec<(f64, f64)> {
    let delta = aggregate::aggregate(&derived::delta_storage_samples(ds));
    let gamma0 = ds.grid(JobKind::Oscillatory, |j| j.gamma).first().copied();
    let mut out = Vec::new();
    for dphi in ds.grid(JobKind::Oscillatory, |j| j.dphi).into_iter().filter(|d| *d > 0.0) {
        let g_qs = gamma0.map(|g| derived::mean_quasi_static_modulus(ds, dphi, g)).unwrap_or(f64::NAN);
        let pts: Vec<(f64, f64)> = delta
            .iter()
            .filter(|a| a.point.dphi == Some(dphi) && a.point.gamma == gamma0 && a.stats.mean > 0.0)
            .filter_map(|a| Some((a.point.omega?, a.stats.mean)))
            .collect();
        let above: Vec<&(f64, f64)> = pts.iter().filter(|p| p.1 > g_qs).collect();
        let used: Vec<&(f64, f64)> = if above.is_empty() { pts.iter().collect() } else { above };
        if used.is_empty() || g_qs.is_nan() || g_qs <= 0.0 {
            continue;
        }
        let ln_a = used.iter().map(|p| (p.1 / p.0.sqrt()).ln()).sum::<f64>() / used.len() as f64;
        out.push((dphi, (g_qs / ln_a.exp()).powi(2)));
    }
    out
}

/// The slope of `G''(ω)` at the smallest γ over `ω < ω_s`, at the δφ with the most such points.
fn loss_below_onset(ds: &Dataset, omega_s: &[(f64, f64)]) -> Option<(f64, f64, String)> {
    let gamma0 = ds.grid(JobKind::Oscillatory, |j| j.gamma).first().copied();
    let osc: Vec<_> = ds.of(JobKind::Oscillatory).map(|s| s.job().clone()).collect();
    let loss = aggregate::aggregate(&aggregate::scalar_samples(&osc, "loss_modulus"));
    omega_s
        .iter()
        .filter_map(|&(dphi, ws)| {
            let (x, y): (Vec<f64>, Vec<f64>) = loss
                .iter()
                .filter(|a| a.point.dphi == Some(dphi) && a.point.gamma == gamma0)
                .filter_map(|a| Some((a.point.omega?, a.stats.mean)))
                .filter(|p| p.0 < ws)
                .unzip();
            let f = fit_power_law(&x, &y, 0.0, f64::INFINITY)?;
            Some((f.slope, f.slope_standard_error, format!("δφ = {}, ω < ω_s = {}, {} points", g(dphi), g(ws), f.points), f.points))
        })
        .max_by_key(|r| r.3)
        .map(|r| (r.0, r.1, r.2))
}

/// The slope of the collapsed `ΔG'/ω^½` versus `γ/δφ` over `γ/δφ ≥ 1` (all δφ > 0 and ω).
fn collapse_exponent(ds: &Dataset) -> Option<(f64, f64, String)> {
    let delta = aggregate::aggregate(&derived::delta_storage_samples(ds));
    let (x, y): (Vec<f64>, Vec<f64>) = delta
        .iter()
        .filter(|a| a.point.dphi.is_some_and(|d| d > 0.0) && a.stats.mean > 0.0)
        .filter_map(|a| Some((a.point.gamma? / a.point.dphi?, a.stats.mean / a.point.omega?.sqrt())))
        .filter(|p| p.0 >= 1.0)
        .unzip();
    let f = fit_power_law(&x, &y, 1.0, f64::INFINITY)?;
    Some((f.slope, f.slope_standard_error, format!("{} points, γ/δφ ∈ [{}, {}]", f.points, g(f.t_min), g(f.t_max))))
}

/// Appendix A: G' finite below φJ, φ0 < φJ decreasing with γ, β of (φ − φ0)^β.
fn below_jamming(ds: &Dataset) -> Vec<Row> {
    let mut rows = Vec::new();
    let omega = closest(&ds.grid(JobKind::Oscillatory, |j| j.omega), 1e-2);
    let gammas = ds.grid(JobKind::Oscillatory, |j| j.gamma);
    let gamma = closest(&gammas, 1e-2);
    let below = ds.grid(JobKind::Oscillatory, |j| j.dphi).into_iter().rfind(|d| *d < 0.0);
    let osc: Vec<_> = ds.of(JobKind::Oscillatory).map(|s| s.job().clone()).collect();
    let storage = aggregate::aggregate(&aggregate::scalar_samples(&osc, "storage_modulus"));
    let at = |p: &GridPoint, d: Option<f64>, gm: Option<f64>| p.dphi == d && p.omega == omega && p.gamma == gm;
    let quantity = format!("G'(ω = {}, γ = {}) at δφ = {} < 0", omega.map(g).unwrap_or_default(), gamma.map(g).unwrap_or_default(), below.map(g).unwrap_or_default());
    match storage.iter().find(|a| at(&a.point, below, gamma) && a.stats.n > 0) {
        Some(a) => rows.push(Row {
            section: "A",
            quantity,
            reference: "finite below φJ (paper Fig 3, A3)".into(),
            ours: format!("{} ({} samples)", pm(a.stats.mean, a.stats.se), a.stats.n),
            criterion: "mean > 2 SE".into(),
            verdict: if a.stats.mean > 2.0 * a.stats.se && a.stats.mean > 0.0 { Verdict::Agrees } else { Verdict::Disagrees },
        }),
        None => rows.push(not_measured("A", &quantity, "finite below φJ (paper Fig 3, A3)")),
    }
    let fits = derived::jamming_offsets(ds);
    let per_seed = |q: &str, gm: Option<f64>, p: &str| -> Vec<(u64, f64)> {
        fits.iter().filter(|f| f.quantity == q && f.parameter == p && f.point.omega == omega && f.point.gamma == gm).filter_map(|f| Some((f.seed?, f.value))).collect()
    };
    let phi0 = per_seed("storage_modulus", gamma, "phi0");
    let gap: Vec<f64> = phi0.iter().filter_map(|(seed, p0)| Some(ds.phi_j(*seed)? - p0)).collect();
    let st = Stats::of(&gap);
    let quantity = format!("φJ − φ0 of G' (ω = {}, γ = {})", omega.map(g).unwrap_or_default(), gamma.map(g).unwrap_or_default());
    rows.push(if st.n > 0 {
        Row {
            section: "A",
            quantity,
            reference: "> 0: G' vanishes at φ0 < φJ (paper Fig 3, A3)".into(),
            ours: format!("{} ({} samples)", pm(st.mean, st.se), st.n),
            criterion: "mean > 2 SE".into(),
            verdict: if st.mean > 2.0 * st.se { Verdict::Agrees } else { Verdict::Disagrees },
        }
    } else {
        not_measured("A", &quantity, "> 0 (paper Fig 3, A3)")
    });
    // φ0 decreases with γ: the smaller γ of the grid with fits against the chosen one
    let smaller = gammas.iter().copied().filter(|x| Some(*x) < gamma).rev().find(|x| !per_seed("storage_modulus", Some(*x), "phi0").is_empty());
    if smaller.is_none() {
        rows.push(not_measured("A", "φ0 of G' at a smaller γ minus φ0 at the chosen γ", "> 0: φ0 decreases with γ (paper Fig 3)"));
    }
    if let Some(gs) = smaller {
        let lo = per_seed("storage_modulus", Some(gs), "phi0");
        let d: Vec<f64> = phi0.iter().filter_map(|(seed, p)| Some(lo.iter().find(|x| x.0 == *seed)?.1 - p)).collect();
        let st = Stats::of(&d);
        rows.push(Row {
            section: "A",
            quantity: format!("φ0(γ = {}) − φ0(γ = {}) of G'", g(gs), gamma.map(g).unwrap_or_default()),
            reference: "> 0: φ0 decreases with γ (paper Fig 3)".into(),
            ours: format!("{} ({} samples)", pm(st.mean, st.se), st.n),
            criterion: "mean > 2 SE".into(),
            verdict: if st.n == 0 {
                Verdict::NotMeasured
            } else if st.mean > 2.0 * st.se {
                Verdict::Agrees
            } else {
                Verdict::Disagrees
            },
        });
    }
    for (q, name, reference) in [("storage_modulus", "G'", 1.2), ("loss_modulus", "G''", 2.0)] {
        let b: Vec<f64> = per_seed(q, gamma, "beta").into_iter().map(|x| x.1).collect();
        let st = Stats::of(&b);
        rows.push(compare(
            "A",
            &format!("{name} ∝ (φ − φ0)^β (ω = {}, γ = {}): β", omega.map(g).unwrap_or_default(), gamma.map(g).unwrap_or_default()),
            reference,
            "paper Fig A3",
            (st.n > 0).then(|| (st.mean, st.se, format!("{} samples", st.n))),
            EXPONENT_TOLERANCE,
        ));
    }
    rows
}

/// Appendix B: ρ(λ), A(λ), B(λ) exponents at the smallest γ; harmonic vs simulated ΔG(t).
fn modes_rows(ds: &Dataset, curves: &[derived::CurveAggregate]) -> Vec<Row> {
    let mut rows = Vec::new();
    let dphi = closest(&ds.grid(JobKind::Modes, |j| j.dphi), 1e-4);
    let gammas = ds.grid(JobKind::Modes, |j| j.gamma);
    let (g_lo, g_hi) = (gammas.first().copied(), gammas.last().copied());
    let curve = |name: &str, gamma: Option<f64>| curves.iter().find(|c| c.point.protocol == "modes" && c.point.dphi == dphi && c.point.gamma == gamma && c.y_name == name);
    let slope = |name: &str, decades: f64| -> Option<(f64, f64, String)> {
        let c = curve(name, g_lo)?;
        let mean = c.curve.mean();
        let lo = c.curve.x.iter().zip(&mean).find(|(x, y)| **x > 0.0 && **y > 0.0)?.0;
        let f = fit_power_law(&c.curve.x, &mean, *lo, lo * 10f64.powf(decades))?;
        Some((f.slope, f.slope_standard_error, format!("λ ∈ [{}, {}], {} bins", g(f.t_min), g(f.t_max), f.points)))
    };
    let at = format!("δφ = {}, γ = {}", dphi.map(g).unwrap_or_default(), g_lo.map(g).unwrap_or_default());
    rows.push(compare("B", &format!("ρ(λ) ∝ λ^a at small λ ({at}): a"), -0.5, "paper Fig B1", slope("rho_lambda", 2.0), EXPONENT_TOLERANCE));
    rows.push(compare("B", &format!("A(λ) ∝ λ^a ({at}): a"), 0.0, "paper Fig B2a (flat)", slope("a_lambda", 2.0), EXPONENT_TOLERANCE));
    rows.push(compare("B", &format!("B(λ) ∝ λ^a ({at}): a"), -1.0, "paper Fig B2b", slope("b_lambda", 2.0), EXPONENT_TOLERANCE));
    // harmonic prediction vs simulation: max relative deviation where ΔG_sim > 1 % of ΔG_sim(0)
    let deviation = |gamma: Option<f64>| -> Option<(f64, f64)> {
        let per: Vec<f64> = ds
            .usable(JobKind::Modes)
            .filter(|s| s.job().dphi == dphi && s.job().gamma == gamma)
            .filter_map(|s| {
                let sim = sample_curve(s, "time", "dg_simulated")?;
                let harm = sample_curve(s, "time", "dg_harmonic")?;
                let d0 = sim.y.first().copied()?.abs();
                sim.y.iter().zip(&harm.y).filter(|(a, _)| a.abs() > 1e-2 * d0).map(|(a, b)| ((b - a) / a).abs()).reduce(f64::max)
            })
            .collect();
        let st = Stats::of(&per);
        (st.n > 0).then_some((st.mean, st.se))
    };
    for (gamma, holds, reference) in [(g_lo, true, "= simulation at γ = 1e-6 (paper Fig 7)"), (g_hi, false, "fails at γ = 1e-1 (paper Fig 7)")] {
        let quantity = format!("harmonic ΔG(t) vs simulation: max relative deviation (δφ = {}, γ = {})", dphi.map(g).unwrap_or_default(), gamma.map(g).unwrap_or_default());
        rows.push(match deviation(gamma) {
            Some((m, se)) => Row {
                section: "B",
                quantity,
                reference: reference.into(),
                ours: pm(m, se),
                criterion: if holds { "≤ 0.05".into() } else { "≥ 0.2".into() },
                verdict: if (holds && m <= 0.05) || (!holds && m >= 0.2) { Verdict::Agrees } else { Verdict::Disagrees },
            },
            None => not_measured("B", &quantity, reference),
        });
    }
    rows
}

/// Fig 2: ΔG'_FT (Fourier transform of the step G(t)) against ΔG'_sim (oscillatory) at the
/// smallest and the largest common γ, δφ and ω closest to the paper's 1e-4 and 1e-2.
fn equivalence_rows(ds: &Dataset) -> Vec<Row> {
    let dphi = closest(&ds.grid(JobKind::Oscillatory, |j| j.dphi), 1e-4);
    let omega = closest(&ds.grid(JobKind::Oscillatory, |j| j.omega), 1e-2);
    let step_gammas = ds.grid(JobKind::Step, |j| j.gamma);
    let common: Vec<f64> = ds.grid(JobKind::Oscillatory, |j| j.gamma).into_iter().filter(|x| step_gammas.contains(x)).collect();
    let delta = derived::delta_storage_samples(ds);
    let mut rows = Vec::new();
    for (gamma, linear) in [(common.first().copied(), true), (common.last().copied(), false)] {
        let quantity = format!(
            "ΔG'_FT / ΔG'_sim − 1 (δφ = {}, ω = {}, γ = {})",
            dphi.map(g).unwrap_or_default(),
            omega.map(g).unwrap_or_default(),
            gamma.map(g).unwrap_or_default()
        );
        let reference = if linear { "0 in linear response (paper eqn 7)" } else { "≠ 0 beyond γ_s (paper Fig 2)" };
        let per: Vec<f64> = delta
            .iter()
            .filter(|s| s.point.dphi == dphi && s.point.omega == omega && s.point.gamma == gamma)
            .filter_map(|s| {
                let Outcome::Value(sim) = s.outcome else { return None };
                let step = ds.find(JobKind::Step, s.seed, dphi, gamma, None)?;
                let (ft, _) = derived::fourier_delta_modulus(step, omega?)?;
                Some(ft / sim - 1.0)
            })
            .collect();
        let st = Stats::of(&per);
        rows.push(if st.n == 0 || (!linear && common.len() < 2) {
            not_measured("III", &quantity, reference)
        } else {
            let ok = if linear { st.mean.abs() <= (2.0 * st.se).max(0.05) } else { st.mean.abs() > (2.0 * st.se).max(0.05) };
            Row {
                section: "III",
                quantity,
                reference: reference.into(),
                ours: format!("{} ({} samples)", pm(st.mean, st.se), st.n),
                criterion: if linear { "|Δ| ≤ max(2 SE, 0.05)".into() } else { "|Δ| > max(2 SE, 0.05)".into() },
                verdict: if ok { Verdict::Agrees } else { Verdict::Disagrees },
            }
        });
    }
    rows
}

/// The table as Markdown.
pub fn markdown(rows: &[Row]) -> String {
    let mut s = String::from("| § | quantity | paper or literature (source) | ours ± SE | criterion | agrees? |\n|---|---|---|---|---|---|\n");
    let cell = |x: &str| x.replace('|', "\\|");
    for r in rows {
        s.push_str(&format!(
            "| {} | {} | {} | {} | {} | {} |\n",
            r.section,
            cell(&r.quantity),
            cell(&r.reference),
            cell(&r.ours),
            cell(&r.criterion),
            r.verdict.as_str()
        ));
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn compare_applies_the_stated_criterion() {
        let r = compare("II", "a", 0.5, "src", Some((0.58, 0.01, String::new())), EXPONENT_TOLERANCE);
        assert_eq!(r.verdict, Verdict::Agrees, "within the 0.1 tolerance");
        let r = compare("II", "a", 0.5, "src", Some((0.75, 0.05, String::new())), EXPONENT_TOLERANCE);
        assert_eq!(r.verdict, Verdict::Disagrees, "0.25 > max(0.1, 2·0.05)");
        let r = compare("II", "a", 0.5, "src", Some((0.75, 0.2, String::new())), EXPONENT_TOLERANCE);
        assert_eq!(r.verdict, Verdict::Agrees, "within 2 SE");
        assert_eq!(compare("II", "a", 0.5, "src", None, 0.1).verdict, Verdict::NotMeasured);
        assert!(markdown(&[r]).contains("| II | a | 0.500 (src) | 0.750 ± 0.200 | \\|Δ\\| ≤ max(2 SE, 0.1) | yes |"));
    }

    #[test]
    fn an_empty_campaign_measures_nothing() {
        let rows = table(&Dataset::default(), &[]);
        assert!(rows.len() >= 20, "{} rows", rows.len());
        assert!(rows.iter().all(|r| r.verdict == Verdict::NotMeasured), "{rows:#?}");
    }
}
