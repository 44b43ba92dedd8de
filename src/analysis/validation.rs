//! The validation table: the paper's findings measured on a campaign, each row the quantity,
//! the paper's or the literature's value with its source, ours ± its uncertainty, the
//! criterion and whether it holds. The criteria are fixed here, before any run, and are not
//! tuned to the results:
//!
//! - an exponent or value agrees when `|ours − reference| ≤ max(2 SE, tolerance)`, with the
//!   tolerance 0.1 for exponents (the precision to which the paper quotes them: "≈ 1.2",
//!   "approximately −1/2") and 0.003 for φJ (its sample-to-sample spread at N ≈ 10³);
//! - a qualitative statement ("finite below φJ", "φ0 < φJ", "harmonic = simulation") has a
//!   stated inequality.
//!
//! The SE of every row is the bootstrap over seeds of the whole estimate ([`with_bootstrap`],
//! [`super::bootstrap`]: 1000 resamples, the 68 % interval beside it) once it has run; before,
//! the row's own error (a fit's residual error, or the SE of a mean over samples) stands in.
//! A row whose data the campaign lacks says so ("not measured", with the reason where a fit
//! was refused) instead of passing. Pure functions of a [`Dataset`].

use super::aggregate::{self, GridPoint, Outcome, Stats};
use super::bootstrap::{bootstrap_dataset, Bootstrap, BootstrapEstimate};
use super::dataset::{closest, Dataset};
use super::derived::{self, sample_curve, Fit};
use crate::engine::graph::JobKind;
use crate::numerics::fits::{fit_power_law, CurvatureRule};
use crate::protocol::aqs::names as aqs;
use crate::protocol::modes::{names as modes, Modes};
use crate::protocol::oscillatory::names as oscillatory;
use crate::protocol::prepare::names as prepare;
use crate::protocol::Protocol;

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

/// The inequality a row is held to (its SE is the bootstrap SE once that has run).
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Criterion {
    /// `|value − reference| ≤ max(2 SE, tolerance)`.
    Within { reference: f64, tolerance: f64 },
    /// `value > 2 SE` (and `> 0`).
    Positive,
    /// `value ≤ bound`.
    AtMost(f64),
    /// `value ≥ bound`.
    AtLeast(f64),
    /// `|value| ≤ max(2 SE, bound)`.
    Zero(f64),
    /// `|value| > max(2 SE, bound)`.
    NonZero(f64),
    /// No reference to hold it to.
    Information,
}

impl Criterion {
    /// As printed in the table.
    pub fn describe(&self) -> String {
        match self {
            Criterion::Within { tolerance, .. } => format!("|Δ| ≤ max(2 SE, {tolerance})"),
            Criterion::Positive => "mean > 2 SE".into(),
            Criterion::AtMost(b) => format!("≤ {b}"),
            Criterion::AtLeast(b) => format!("≥ {b}"),
            Criterion::Zero(b) => format!("|Δ| ≤ max(2 SE, {b})"),
            Criterion::NonZero(b) => format!("|Δ| > max(2 SE, {b})"),
            Criterion::Information => "—".into(),
        }
    }

    /// Whether `value ± se` holds.
    pub fn judge(&self, value: f64, se: f64) -> Verdict {
        let se = if se.is_finite() { se } else { f64::INFINITY };
        let holds = match *self {
            Criterion::Within { reference, tolerance } => (value - reference).abs() <= (2.0 * se).max(tolerance),
            Criterion::Positive => value > 0.0 && value > 2.0 * se,
            Criterion::AtMost(b) => value <= b,
            Criterion::AtLeast(b) => value >= b,
            Criterion::Zero(b) => value.abs() <= (2.0 * se).max(b),
            Criterion::NonZero(b) => value.abs() > (2.0 * se).max(b),
            Criterion::Information => return Verdict::Information,
        };
        if holds {
            Verdict::Agrees
        } else {
            Verdict::Disagrees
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
    /// How ours was measured (window, points, samples), or why it was not.
    pub detail: String,
    /// Ours (`None`: not measured).
    pub value: Option<f64>,
    /// The row's own error (fit residuals or the SE of a mean over samples).
    pub own_se: f64,
    /// The bootstrap over seeds, once [`with_bootstrap`] ran.
    pub bootstrap: Option<BootstrapEstimate>,
    pub criterion: Criterion,
    pub verdict: Verdict,
}

impl Row {
    /// The SE the criterion uses: the bootstrap's when there is one.
    pub fn se(&self) -> f64 {
        self.bootstrap.map(|b| b.se).unwrap_or(self.own_se)
    }

    /// Ours as printed: `value ± SE [68 % interval]` and the detail.
    pub fn ours(&self) -> String {
        let Some(v) = self.value else {
            return if self.detail.is_empty() { "—".into() } else { format!("— ({})", self.detail) };
        };
        let core = match (self.criterion, self.bootstrap) {
            (Criterion::Information, _) => g(v),
            (_, Some(b)) => format!("{} ± {} [{}, {}]", g(v), g(b.se), g(b.lo68), g(b.hi68)),
            (_, None) => pm(v, self.own_se),
        };
        if self.detail.is_empty() {
            core
        } else {
            format!("{core} ({})", self.detail)
        }
    }

    /// The identity of the row across resamples and campaigns.
    pub fn key(&self) -> String {
        format!("{} | {}", self.section, self.quantity)
    }

    fn rejudge(&mut self) {
        self.verdict = match self.value {
            Some(v) if v.is_finite() => self.criterion.judge(v, self.se()),
            _ => Verdict::NotMeasured,
        };
    }
}

/// Tolerance for exponents (the paper's "≈").
pub const EXPONENT_TOLERANCE: f64 = 0.1;
/// Tolerance for φJ (sample-to-sample spread at N ≈ 10³).
pub const PHI_J_TOLERANCE: f64 = 0.003;
/// Tolerance for the step's β_G against the same samples' harmonic one: the precision the
/// window rule recovers exponents to on synthetic relaxations (`numerics::fits`).
pub const BETA_HARMONIC_TOLERANCE: f64 = 0.03;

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

/// A row holding `value ± se` (with its detail) to `criterion`.
fn row(
    section: &'static str,
    quantity: &str,
    reference: String,
    value: Option<(f64, f64, String)>,
    criterion: Criterion,
) -> Row {
    let mut r = Row {
        section,
        quantity: quantity.into(),
        reference,
        detail: String::new(),
        value: None,
        own_se: f64::NAN,
        bootstrap: None,
        criterion,
        verdict: Verdict::NotMeasured,
    };
    if let Some((v, se, detail)) = value {
        if v.is_finite() {
            (r.value, r.own_se, r.detail) = (Some(v), se, detail);
        } else {
            r.detail = detail;
        }
    }
    r.rejudge();
    r
}

/// A row comparing `value ± se` with `reference` at `tolerance`.
fn compare(
    section: &'static str,
    quantity: &str,
    reference: f64,
    source: &str,
    value: Option<(f64, f64, String)>,
    tolerance: f64,
) -> Row {
    row(section, quantity, format!("{} ({source})", g(reference)), value, Criterion::Within { reference, tolerance })
}

fn not_measured(section: &'static str, quantity: &str, reference: &str) -> Row {
    row(section, quantity, reference.into(), None, Criterion::Information)
}

/// A fit's exponent as `(value, se, "n points, x ∈ [a, b]")`.
fn exponent_of(f: &Fit) -> (f64, f64, String) {
    (f.value, f.se, format!("{} points, {} ∈ [{}, {}]", f.points, f.variable, g(f.window_min), g(f.window_max)))
}

/// A step exponent: the fit of the mean curve over its own window (named when the
/// least-curvature rule chose it), with the mean ± SE of the same rules applied to each
/// sample beside it.
fn per_sample(f: &Fit) -> (f64, f64, String) {
    let samples = if f.per_sample.n >= 2 {
        format!("; per sample {} ± {} ({} samples)", g(f.per_sample.mean), g(f.per_sample.se), f.per_sample.n)
    } else {
        String::new()
    };
    let rule = if f.window_rule == CurvatureRule::RELAXATION.describe() { " (least-curvature window)" } else { "" };
    (f.value, f.se, format!("mean curve{rule}, t ∈ [{}, {}]{samples}", g(f.window_min), g(f.window_max)))
}

/// The validation table of the campaign in `ds`; `slice` is the paper's δφ = 10⁻⁴ (or the
/// closest in the campaign).
pub fn table(ds: &Dataset, curves: &[derived::CurveAggregate]) -> Vec<Row> {
    let onsets = derived::onset_strains(ds, curves);
    let laws = derived::scaling_laws(ds, &onsets);
    let steps = derived::step_exponents(ds, curves);
    let law = |q: &str| laws.iter().find(|f| f.quantity == q);
    let mut rows = Vec::new();
    let o_hern = "O'Hern et al. 2003";

    // Section II: jamming
    let phi_j: Vec<f64> = ds.usable(JobKind::Prepare).filter_map(|s| s.number(prepare::PHI_J)).collect();
    let st = Stats::of(&phi_j);
    rows.push(compare(
        "II",
        "⟨φJ⟩",
        0.8455,
        "paper, N = 1156; 0.842 for N → ∞, O'Hern et al. 2003",
        (st.n > 0).then(|| (st.mean, st.se, format!("{} samples", st.n))),
        PHI_J_TOLERANCE,
    ));
    rows.push(row(
        "II",
        "sample spread of φJ (s.d.)",
        "shrinks as N^(−1/(2ν)), ν ≈ 0.7 (O'Hern et al. 2003)".into(),
        (st.n > 1).then(|| (st.sd, f64::NAN, format!("{} samples", st.n))),
        Criterion::Information,
    ));
    rows.push(compare("II", "p ∝ δφ^a: a", 1.0, o_hern, law("pressure").map(exponent_of), EXPONENT_TOLERANCE));
    rows.push(compare(
        "II",
        "z − z_iso ∝ δφ^a: a",
        0.5,
        o_hern,
        law("z_minus_z_iso").map(exponent_of),
        EXPONENT_TOLERANCE,
    ));

    // Section III / Appendix A: quasi-static and oscillatory moduli
    rows.push(compare(
        "A",
        "G_qs(γ → 0) ∝ δφ^a: a",
        0.5,
        "paper eqn 2; O'Hern et al. 2003",
        law("g_qs_linear").map(exponent_of),
        EXPONENT_TOLERANCE,
    ));
    rows.push(compare(
        "III",
        "γ_s(G_qs) ∝ δφ^a: a",
        1.0,
        "paper eqn 3; Kawasaki et al. 2024",
        law("gamma_s_g_qs").map(exponent_of),
        EXPONENT_TOLERANCE,
    ));
    rows.push(compare(
        "III",
        "G_qs ∝ γ^a beyond γ_s: a",
        -0.5,
        "paper eqn 4, Fig A1b",
        softening_exponent(ds, curves, &onsets),
        EXPONENT_TOLERANCE,
    ));
    let slice = closest(&ds.declared_grid(JobKind::Oscillatory, |j| j.dphi), 1e-4);
    let dg_omega = laws
        .iter()
        .find(|f| f.quantity == oscillatory::DELTA_STORAGE_MODULUS && f.variable == "omega" && f.point.dphi == slice);
    // a row only where the campaign's grid has a slice (no oscillatory grid: no row), and one
    // row across sizes: the slice's δφ goes in the detail, not in the quantity
    if let Some(slice) = slice {
        let omegas = ds.declared_grid(JobKind::Oscillatory, |j| j.omega).len();
        let value = match dg_omega {
            Some(f) => {
                let (v, se, detail) = exponent_of(f);
                (v, se, format!("δφ = {}, {detail}", g(slice)))
            }
            None => (
                f64::NAN,
                f64::NAN,
                format!("δφ = {}: fewer than 3 of the grid's {omegas} ω have ΔG' > G_qs", g(slice)),
            ),
        };
        rows.push(compare(
            "A",
            "ΔG'(ω) ∝ ω^a above ω_s (δφ nearest 1e-4, smallest γ): a",
            0.5,
            "paper eqn 2, Fig A1a; Tighe et al. 2011",
            Some(value),
            EXPONENT_TOLERANCE,
        ));
    }
    rows.push(compare(
        "III",
        "collapse ΔG'/ω^½ vs γ/δφ: slope beyond γ/δφ = 1",
        -0.5,
        "paper Fig 1b (\"approximately −1/2\")",
        collapse_exponent(ds),
        EXPONENT_TOLERANCE,
    ));

    // Section IV: step strain
    let step_slice = closest(&ds.declared_grid(JobKind::Step, |j| j.dphi), 1e-4);
    let g_min = ds.declared_grid(JobKind::Step, |j| j.gamma).first().copied();
    let g_max = ds.declared_grid(JobKind::Step, |j| j.gamma).last().copied();
    let step_fit = |name: &str, gamma: Option<f64>| {
        steps.iter().find(|f| f.parameter == name && f.point.dphi == step_slice && f.point.gamma == gamma)
    };
    // a fit, or why there is none: no runs, or no window on the mean curve
    let step_value = |name: &str, gamma: Option<f64>| -> Option<(f64, f64, String)> {
        if let Some(f) = step_fit(name, gamma) {
            return Some(per_sample(f));
        }
        let runs = ds.usable(JobKind::Step).filter(|s| s.job().dphi == step_slice && s.job().gamma == gamma).count();
        (runs > 0).then(|| {
            let why =
                format!("{runs} samples: neither window rule finds a power law over ≥ 1 decade on the mean curve");
            (f64::NAN, f64::NAN, why)
        })
    };
    let at = |gamma: Option<f64>| {
        format!("δφ = {}, γ = {}", step_slice.map(g).unwrap_or_default(), gamma.map(g).unwrap_or_default())
    };
    if step_slice.is_some() {
        for (name, label, reference) in [
            ("beta_g", "G(t) − G(∞) ∝ t^−β: β", 0.5),
            ("beta_e", "ΔE(t) ∝ t^−β: β", 0.5),
            ("beta_f", "F(t) ∝ t^−β: β", 0.75),
            ("beta_dr", "δr(t) ∝ t^β: β", 0.25),
        ] {
            rows.push(compare(
                "IV",
                &format!("{label} ({})", at(g_min)),
                reference,
                "paper eqn 9, Fig 4",
                step_value(name, g_min),
                EXPONENT_TOLERANCE,
            ));
        }
        for (name, label, reference) in [("beta_e", "β_E", 0.84), ("beta_f", "β_F", 0.92)] {
            rows.push(compare(
                "IV",
                &format!("{label} at large γ ({})", at(g_max)),
                reference,
                "paper Fig 6; Chacko et al. 2019, Nishikawa et al. 2022",
                step_value(name, g_max).filter(|_| g_max.is_some_and(|x| x >= 0.1)),
                EXPONENT_TOLERANCE,
            ));
        }
    }

    // Appendix A: below jamming
    rows.extend(below_jamming(ds));

    // Appendix B: modes and the harmonic approximation
    rows.extend(modes_rows(ds, &steps));

    // Fig 2: step (FT) vs oscillatory shear
    rows.extend(equivalence_rows(ds));
    rows
}

/// The slope of `G_qs(γ)` between `3 γ_s` and the minimum of the mean curve, at the δφ with
/// the widest such window.
fn softening_exponent(_ds: &Dataset, curves: &[derived::CurveAggregate], onsets: &[Fit]) -> Option<(f64, f64, String)> {
    let mut best: Option<(f64, f64, String, usize)> = None;
    for f in onsets.iter().filter(|f| f.quantity == aqs::G_QS && f.seed.is_none()) {
        let Some(c) = curves.iter().find(|c| c.point == f.point && c.y_name == aqs::G_QS) else { continue };
        let mean = c.curve.mean();
        let fit = fit_power_law(&c.curve.x, &mean, 3.0 * f.value, f.window_max)?;
        if best.as_ref().is_none_or(|b| fit.points > b.3) {
            best = Some((
                fit.slope,
                fit.slope_standard_error,
                format!(
                    "δφ = {}, γ ∈ [{}, {}], {} points",
                    g(f.point.dphi.unwrap_or(f64::NAN)),
                    g(fit.t_min),
                    g(fit.t_max),
                    fit.points
                ),
                fit.points,
            ));
        }
    }
    best.map(|b| (b.0, b.1, b.2))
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
    let omega = closest(&ds.declared_grid(JobKind::Oscillatory, |j| j.omega), 1e-2);
    let gammas = ds.declared_grid(JobKind::Oscillatory, |j| j.gamma);
    let gamma = closest(&gammas, 1e-2);
    let below = ds.declared_grid(JobKind::Oscillatory, |j| j.dphi).into_iter().rfind(|d| *d < 0.0);
    if omega.is_none() || gamma.is_none() || below.is_none() {
        return rows; // the campaign's grid has no oscillatory runs below jamming
    }
    let osc: Vec<_> = ds.of(JobKind::Oscillatory).map(|s| s.job().clone()).collect();
    let storage = aggregate::aggregate(&aggregate::scalar_samples(&osc, oscillatory::STORAGE_MODULUS));
    let at = |p: &GridPoint, d: Option<f64>, gm: Option<f64>| p.dphi == d && p.omega == omega && p.gamma == gm;
    let quantity = format!(
        "G'(ω = {}, γ = {}) at δφ = {} < 0",
        omega.map(g).unwrap_or_default(),
        gamma.map(g).unwrap_or_default(),
        below.map(g).unwrap_or_default()
    );
    match storage.iter().find(|a| at(&a.point, below, gamma) && a.stats.n > 0) {
        Some(a) => rows.push(row(
            "A",
            &quantity,
            "finite below φJ (paper Fig 3, A3)".into(),
            Some((a.stats.mean, a.stats.se, format!("{} samples", a.stats.n))),
            Criterion::Positive,
        )),
        None => rows.push(not_measured("A", &quantity, "finite below φJ (paper Fig 3, A3)")),
    }
    let fits = derived::jamming_offsets(ds);
    // why a seed's (φ − φ0)^β fit was refused (the first seed with data), for the rows below
    let refusal = |q: &str, gm: Option<f64>| -> Option<String> {
        let (w, gm) = (omega?, gm?);
        derived::offset_seeds(ds).into_iter().find_map(|seed| {
            let (phi, y) = derived::offset_data(ds, seed, w, gm, q);
            (!phi.is_empty())
                .then(|| derived::offset_fit(&phi, &y).err())
                .flatten()
                .map(|e| format!("(φ − φ0)^β refused: {e}"))
        })
    };
    let refused = refusal(oscillatory::STORAGE_MODULUS, gamma);
    let per_seed = |q: &str, gm: Option<f64>, p: &str| -> Vec<(u64, f64)> {
        fits.iter()
            .filter(|f| f.quantity == q && f.parameter == p && f.point.omega == omega && f.point.gamma == gm)
            .filter_map(|f| Some((f.seed?, f.value)))
            .collect()
    };
    let phi0 = per_seed(oscillatory::STORAGE_MODULUS, gamma, "phi0");
    let gap: Vec<f64> = phi0.iter().filter_map(|(seed, p0)| Some(ds.phi_j(*seed)? - p0)).collect();
    let st = Stats::of(&gap);
    let quantity =
        format!("φJ − φ0 of G' (ω = {}, γ = {})", omega.map(g).unwrap_or_default(), gamma.map(g).unwrap_or_default());
    rows.push(row(
        "A",
        &quantity,
        "> 0: G' vanishes at φ0 < φJ (paper Fig 3, A3)".into(),
        if st.n > 0 {
            Some((st.mean, st.se, format!("{} samples", st.n)))
        } else {
            refused.clone().map(|r| (f64::NAN, f64::NAN, r))
        },
        Criterion::Positive,
    ));
    // φ0 decreases with γ: the smaller γ of the grid with fits against the chosen one
    let smaller = gammas
        .iter()
        .copied()
        .filter(|x| Some(*x) < gamma)
        .rev()
        .find(|x| !per_seed(oscillatory::STORAGE_MODULUS, Some(*x), "phi0").is_empty());
    if smaller.is_none() {
        let why = if gammas.iter().any(|x| Some(*x) < gamma) {
            refusal(oscillatory::STORAGE_MODULUS, gammas.first().copied())
        } else {
            Some("one γ in the grid".into())
        };
        rows.push(row(
            "A",
            "φ0 of G' at the smaller γ minus φ0 at the chosen γ",
            "> 0: φ0 decreases with γ (paper Fig 3)".into(),
            why.map(|w| (f64::NAN, f64::NAN, w)),
            Criterion::Positive,
        ));
    }
    if let Some(gs) = smaller {
        let lo = per_seed(oscillatory::STORAGE_MODULUS, Some(gs), "phi0");
        let d: Vec<f64> = phi0.iter().filter_map(|(seed, p)| Some(lo.iter().find(|x| x.0 == *seed)?.1 - p)).collect();
        let st = Stats::of(&d);
        rows.push(row(
            "A",
            "φ0 of G' at the smaller γ minus φ0 at the chosen γ",
            "> 0: φ0 decreases with γ (paper Fig 3)".into(),
            (st.n > 0).then(|| {
                (st.mean, st.se, format!("γ = {} vs {}, {} samples", g(gs), gamma.map(g).unwrap_or_default(), st.n))
            }),
            Criterion::Positive,
        ));
    }
    for (q, name, reference) in [(oscillatory::STORAGE_MODULUS, "G'", 1.2), (oscillatory::LOSS_MODULUS, "G''", 2.0)] {
        let b: Vec<f64> = per_seed(q, gamma, "beta").into_iter().map(|x| x.1).collect();
        let st = Stats::of(&b);
        rows.push(compare(
            "A",
            &format!(
                "{name} ∝ (φ − φ0)^β (ω = {}, γ = {}): β",
                omega.map(g).unwrap_or_default(),
                gamma.map(g).unwrap_or_default()
            ),
            reference,
            "paper Fig A3",
            if st.n > 0 {
                Some((st.mean, st.se, format!("{} samples", st.n)))
            } else {
                refusal(q, gamma).map(|r| (f64::NAN, f64::NAN, r))
            },
            EXPONENT_TOLERANCE,
        ));
    }
    rows
}

/// Appendix B: ρ(λ), A(λ), B(λ) exponents at the smallest γ; harmonic vs simulated ΔG(t), and
/// the step's β_G against the same samples' harmonic ΔG(t) (`steps`: the step exponents).
fn modes_rows(ds: &Dataset, steps: &[Fit]) -> Vec<Row> {
    let mut rows = Vec::new();
    let dphi = closest(&ds.declared_grid(JobKind::Modes, |j| j.dphi), 1e-4);
    let gammas = ds.declared_grid(JobKind::Modes, |j| j.gamma);
    let (g_lo, g_hi) = (gammas.first().copied(), gammas.last().copied());
    if dphi.is_none() || g_lo.is_none() {
        return rows; // the campaign's grid has no modes
    }
    // ρ(λ), A(λ), B(λ) of the ensemble on common zero-filled bins, fitted over two decades
    // from 10 λ_min of the ensemble (the bins below hold the few lowest, finite-size modes)
    let point = GridPoint { protocol: Modes::NAME.into(), dphi, omega: None, gamma: g_lo };
    let spectra = derived::ensemble_spectra(ds, &point);
    let slope = |pick: fn(&crate::protocol::modes::EnsembleSpectra) -> &crate::protocol::modes::Binned| -> Option<(f64, f64, String)> {
        let e = spectra.as_ref()?;
        let b = pick(e);
        let (lo, hi) = (10.0 * e.lambda_min, 1e3 * e.lambda_min);
        let f = fit_power_law(&b.centers, &b.values, lo, hi)?;
        Some((f.slope, f.slope_standard_error, format!("λ ∈ [{}, {}], {} bins, {} samples pooled", g(f.t_min), g(f.t_max), f.points, e.samples)))
    };
    let at = format!("δφ = {}, γ = {}", dphi.map(g).unwrap_or_default(), g_lo.map(g).unwrap_or_default());
    rows.push(compare(
        "B",
        &format!("ρ(λ) ∝ λ^a at small λ ({at}): a"),
        -0.5,
        "paper Fig B1",
        slope(|e| &e.eigenvalue_density),
        EXPONENT_TOLERANCE,
    ));
    rows.push(compare(
        "B",
        &format!("A(λ) ∝ λ^a ({at}): a"),
        0.0,
        "paper Fig B2a (flat)",
        slope(|e| &e.a),
        EXPONENT_TOLERANCE,
    ));
    rows.push(compare(
        "B",
        &format!("B(λ) ∝ λ^a ({at}): a"),
        -1.0,
        "paper Fig B2b",
        slope(|e| &e.b),
        EXPONENT_TOLERANCE,
    ));
    // harmonic prediction vs simulation: max relative deviation where ΔG_sim > 1 % of ΔG_sim(0)
    let deviation = |gamma: Option<f64>| -> Option<(f64, f64)> {
        let per: Vec<f64> = ds
            .usable(JobKind::Modes)
            .filter(|s| s.job().dphi == dphi && s.job().gamma == gamma)
            .filter_map(|s| {
                let sim = sample_curve(s, modes::TIME, modes::DG_SIMULATED)?;
                let harm = sample_curve(s, modes::TIME, modes::DG_HARMONIC)?;
                let d0 = sim.y.first().copied()?.abs();
                sim.y
                    .iter()
                    .zip(&harm.y)
                    .filter(|(a, _)| a.abs() > 1e-2 * d0)
                    .map(|(a, b)| ((b - a) / a).abs())
                    .reduce(f64::max)
            })
            .collect();
        let st = Stats::of(&per);
        (st.n > 0).then_some((st.mean, st.se))
    };
    for (gamma, holds, reference) in
        [(g_lo, true, "= simulation at γ = 1e-6 (paper Fig 7)"), (g_hi, false, "fails at γ = 1e-1 (paper Fig 7)")]
    {
        let quantity = format!(
            "harmonic ΔG(t) vs simulation: max relative deviation (δφ = {}, γ = {})",
            dphi.map(g).unwrap_or_default(),
            gamma.map(g).unwrap_or_default()
        );
        let criterion = if holds { Criterion::AtMost(0.05) } else { Criterion::AtLeast(0.2) };
        rows.push(row(
            "B",
            &quantity,
            reference.into(),
            deviation(gamma).map(|(m, se)| (m, se, String::new())),
            criterion,
        ));
    }
    // β_G of the step runs against the harmonic ΔG(t) = Σ_k A_k e^{−λ_k t} of the same
    // samples' modes (eqn B6), over the step fit's window: the exponent the spectrum gives
    let step_beta = steps
        .iter()
        .find(|f| f.parameter == crate::protocol::step::names::BETA_G && f.point.dphi == dphi && f.point.gamma == g_lo);
    if let Some(f) = step_beta {
        let harmonic: Vec<aggregate::Curve> = ds
            .usable(JobKind::Modes)
            .filter(|s| s.job().dphi == dphi && s.job().gamma == g_lo)
            .filter_map(|s| sample_curve(s, modes::TIME, modes::DG_HARMONIC))
            .map(|mut c| {
                c.y.iter_mut().for_each(|v| *v = v.abs());
                c
            })
            .collect();
        let fit = (!harmonic.is_empty())
            .then(|| aggregate::average_curves(&harmonic, &aggregate::common_grid(&harmonic)))
            .and_then(|m| fit_power_law(&m.x, &m.mean(), f.window_min * (1.0 - 1e-12), f.window_max * (1.0 + 1e-12)));
        let value = fit.map(|h| {
            let detail = format!(
                "β_G = {} from {} samples' modes, {} from the step runs, t ∈ [{}, {}]",
                g(-h.slope),
                harmonic.len(),
                g(f.value),
                g(f.window_min),
                g(f.window_max)
            );
            (-h.slope - f.value, h.slope_standard_error.hypot(f.se), detail)
        });
        rows.push(row(
            "B",
            &format!("β_G of the harmonic ΔG(t) minus the step's ({at})"),
            "0: the linear relaxation is the harmonic one (paper eqn B6, Fig 7)".into(),
            value,
            Criterion::Zero(BETA_HARMONIC_TOLERANCE),
        ));
    }
    rows.extend(modes_response_rows(ds));
    rows
}

/// Linear response from the modes (Appendix A, B): `G_qs(γ → 0) ∝ δφ^a` from the modes'
/// `G_qs`; `ω_s(δφ)` where the mean `G'(ω)` of the modes' `G*(ω)` (ω = 1e-5 … 1) has doubled
/// from the mean `G'(0)` ([`derived::storage_onset`]), `ω_s ∝ δφ^a`; `G'' ∝ ω^a`
/// over `[ω_s/100, ω_s/10]` at the δφ with the largest `ω_s`; and oscillatory runs below
/// `ω_s` there against the modes' `G''` of the same seed.
fn modes_response_rows(ds: &Dataset) -> Vec<Row> {
    let mut rows = Vec::new();
    let gamma0 = ds.declared_grid(JobKind::Modes, |j| j.gamma).first().copied();
    let dphis: Vec<f64> = ds.declared_grid(JobKind::Modes, |j| j.dphi).into_iter().filter(|d| *d > 0.0).collect();
    let members =
        |d: f64| ds.usable(JobKind::Modes).filter(move |s| s.job().dphi == Some(d) && s.job().gamma == gamma0);
    let g_qs: Vec<(f64, f64)> = dphis
        .iter()
        .filter_map(|&d| {
            let st = Stats::of(&members(d).filter_map(|s| s.number(modes::G_QS)).collect::<Vec<_>>());
            (st.n > 0).then_some((d, st.mean))
        })
        .collect();
    let law = |pts: &[(f64, f64)], what: &str| -> Option<(f64, f64, String)> {
        let (x, y): (Vec<f64>, Vec<f64>) = pts.iter().copied().filter(|p| p.0 > 0.0 && p.1 > 0.0).unzip();
        if x.len() < 3 {
            return (!x.is_empty()).then(|| (f64::NAN, f64::NAN, format!("{} δφ with {what}, 3 needed", x.len())));
        }
        let f = fit_power_law(&x, &y, 0.0, f64::INFINITY)?;
        Some((f.slope, f.slope_standard_error, format!("{} δφ ∈ [{}, {}], {what}", f.points, g(f.t_min), g(f.t_max))))
    };
    rows.push(compare(
        "A",
        "G_qs(γ → 0) from the modes ∝ δφ^a: a",
        0.5,
        "paper eqn 2; O'Hern et al. 2003",
        law(&g_qs, "modes' G_qs"),
        EXPONENT_TOLERANCE,
    ));
    let omegas = derived::modes_frequencies();
    // the mean over the seeds of G*(ω) at each δφ: (δφ, G'(0), G'(ω), G''(ω))
    let with_zero = [&[0.0], omegas.as_slice()].concat();
    let mean_moduli: Vec<(f64, f64, Vec<f64>, Vec<f64>)> = dphis
        .iter()
        .filter_map(|&d| {
            let per: Vec<Vec<(f64, f64)>> =
                members(d).filter_map(|s| derived::modes_complex_modulus(s, &with_zero)).collect();
            let mean = |i: usize, part: fn(&(f64, f64)) -> f64| {
                per.iter().map(|p| part(&p[i])).sum::<f64>() / per.len() as f64
            };
            let over_omega = |part: fn(&(f64, f64)) -> f64| (1..=omegas.len()).map(|i| mean(i, part)).collect();
            (!per.is_empty()).then(|| (d, mean(0, |p| p.0), over_omega(|p| p.0), over_omega(|p| p.1)))
        })
        .collect();
    let onsets: Vec<(f64, f64)> = mean_moduli
        .iter()
        .filter_map(|(d, g_qs, storage, _)| Some((*d, derived::storage_onset(&omegas, storage, *g_qs)?)))
        .collect();
    rows.push(compare(
        "A",
        "ω_s ∝ δφ^a (modes' G*(ω)): a",
        1.0,
        "paper below eqn 2",
        law(&onsets, "ω_s where G'(ω) = 2 G'(0)").map(|(a, se, detail)| {
            let at: Vec<String> = onsets.iter().map(|(d, w)| format!("{} at {}", g(*w), g(*d))).collect();
            (a, se, format!("{detail}: {}", at.join(", ")))
        }),
        EXPONENT_TOLERANCE,
    ));
    let top = onsets.iter().copied().max_by(|a, b| a.1.total_cmp(&b.1));
    let below = top.and_then(|(d, ws)| {
        let (_, _, _, loss) = mean_moduli.iter().find(|m| m.0 == d)?;
        Some(match fit_power_law(&omegas, loss, ws / 100.0, ws / 10.0) {
            Some(f) => (
                f.slope,
                f.slope_standard_error,
                format!("δφ = {}, ω ∈ [{}, {}], {} points", g(d), g(f.t_min), g(f.t_max), f.points),
            ),
            // the window is the rule's; where it falls off the ω grid, say so
            None => (
                f64::NAN,
                f64::NAN,
                format!(
                    "δφ = {}, ω_s = {}: [ω_s/100, ω_s/10] holds too few of the ω grid's points (from {})",
                    g(d),
                    g(ws),
                    g(omegas[0])
                ),
            ),
        })
    });
    rows.push(compare(
        "A",
        "G''(ω) ∝ ω^a below ω_s (modes' G*(ω)): a",
        1.0,
        "paper, Fig A1a",
        below,
        EXPONENT_TOLERANCE,
    ));
    // oscillatory runs below ω_s at that δφ (smallest γ), against the same seed's modes
    let osc_gamma = ds.declared_grid(JobKind::Oscillatory, |j| j.gamma).first().copied();
    let ratios: Vec<f64> = top
        .map(|(d, ws)| {
            ds.usable(JobKind::Oscillatory)
                .filter(|s| {
                    s.job().dphi == Some(d) && s.job().gamma == osc_gamma && s.job().omega.is_some_and(|w| w < ws)
                })
                .filter_map(|s| {
                    let w = s.job().omega?;
                    let m = members(d).find(|m| m.job().seed == s.job().seed)?;
                    let (_, gpp) = derived::modes_complex_modulus(m, &[w])?[0];
                    Some(s.number(oscillatory::LOSS_MODULUS)? / gpp - 1.0)
                })
                .collect()
        })
        .unwrap_or_default();
    let st = Stats::of(&ratios);
    rows.push(row(
        "A",
        "G''_osc / G''_modes − 1 at ω < ω_s (δφ with the largest ω_s, smallest γ)",
        "0: the oscillatory runs confirm the modes' G'' below ω_s".into(),
        (st.n > 0).then(|| (st.mean, st.se, format!("{} runs", st.n))),
        Criterion::Zero(0.1),
    ));
    rows
}

/// Fig 2: ΔG'_FT (Fourier transform of the step G(t)) against ΔG'_sim (oscillatory) at the
/// smallest and the largest common γ, the common δφ closest to the paper's 1e-4 and the ω
/// closest to 1e-2.
fn equivalence_rows(ds: &Dataset) -> Vec<Row> {
    let step_dphis = ds.declared_grid(JobKind::Step, |j| j.dphi);
    let common_dphis: Vec<f64> =
        ds.declared_grid(JobKind::Oscillatory, |j| j.dphi).into_iter().filter(|x| step_dphis.contains(x)).collect();
    let dphi = closest(&common_dphis, 1e-4);
    let omega = closest(&ds.declared_grid(JobKind::Oscillatory, |j| j.omega), 1e-2);
    let step_gammas = ds.declared_grid(JobKind::Step, |j| j.gamma);
    let common: Vec<f64> =
        ds.declared_grid(JobKind::Oscillatory, |j| j.gamma).into_iter().filter(|x| step_gammas.contains(x)).collect();
    let delta = derived::delta_storage_samples(ds);
    let mut rows = Vec::new();
    for (gamma, linear) in [(common.first().copied(), true), (common.last().copied(), false)] {
        if dphi.is_none() || omega.is_none() || gamma.is_none() {
            continue; // no oscillatory run at a strain of the step grid: nothing to compare
        }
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
        let criterion = if linear { Criterion::Zero(0.05) } else { Criterion::NonZero(0.05) };
        let value = (st.n > 0 && (linear || common.len() >= 2)).then(|| (st.mean, st.se, format!("{} samples", st.n)));
        rows.push(row("III", &quantity, reference.into(), value, criterion));
    }
    rows
}

/// The table with every row's SE from the bootstrap over seeds ([`super::bootstrap`]): the
/// whole table is recomputed on each resampled campaign and each row's values summarised;
/// the verdicts are then judged with the bootstrap SE.
pub fn with_bootstrap(ds: &Dataset, b: &Bootstrap) -> Vec<Row> {
    let compute = |d: &Dataset| {
        let curves = derived::curves(d);
        table(d, &curves)
    };
    let mut rows = compute(ds);
    let boot = bootstrap_dataset(ds, |d| compute(d).into_iter().filter_map(|r| Some((r.key(), r.value?))).collect(), b);
    for r in rows.iter_mut() {
        if r.value.is_some() && r.criterion != Criterion::Information {
            r.bootstrap = boot.get(&r.key()).copied();
            if r.bootstrap.is_some_and(|b| carried_by_one_seed(b.se, r.value.unwrap_or(0.0))) {
                // every resample that has the row gives the same number: one seed's data, not
                // an ensemble with an error bar; the row waits for a second seed
                r.value = None;
                r.bootstrap = None;
                let note = "one seed has finished so far";
                r.detail = if r.detail.is_empty() { note.into() } else { format!("{}; {note}", r.detail) };
            }
        }
        r.rejudge();
    }
    rows
}

/// Whether a bootstrap SE of zero (to rounding) says that a single seed carries the estimate:
/// resamples with two different seeds' data never agree to 1e-9.
fn carried_by_one_seed(bootstrap_se: f64, value: f64) -> bool {
    bootstrap_se <= 1e-9 * value.abs().max(f64::MIN_POSITIVE)
}

/// One campaign's table for the multi-N page: its particle number and rows.
#[derive(Clone, Debug)]
pub struct SizeTable {
    pub n: usize,
    pub campaign: String,
    pub rows: Vec<Row>,
}

/// A row across system sizes: ours at each N, the verdict at the largest N that measured it,
/// and the trend between the smallest and the largest such N.
#[derive(Clone, Debug)]
pub struct MergedRow {
    pub section: &'static str,
    pub quantity: String,
    pub reference: String,
    pub criterion: String,
    /// Per N (ascending): the row, when that campaign has it.
    pub per_n: Vec<(usize, Option<Row>)>,
    pub verdict: Verdict,
    /// `value(N_max) − value(N_min) ± √(SE² + SE²)` where both are measured.
    pub trend: Option<(f64, f64, usize, usize)>,
}

/// Merges per-N tables row by row (in the order of the first table, then rows only later
/// tables have).
pub fn merge(tables: &[SizeTable]) -> Vec<MergedRow> {
    let mut sorted: Vec<&SizeTable> = tables.iter().collect();
    sorted.sort_by_key(|t| t.n);
    let mut keys: Vec<String> = Vec::new();
    for t in tables {
        for r in &t.rows {
            if !keys.contains(&r.key()) {
                keys.push(r.key());
            }
        }
    }
    keys.into_iter()
        .map(|k| {
            let per_n: Vec<(usize, Option<Row>)> =
                sorted.iter().map(|t| (t.n, t.rows.iter().find(|r| r.key() == k).cloned())).collect();
            let any = per_n.iter().find_map(|p| p.1.clone()).expect("the key came from a table");
            let measured: Vec<&Row> = per_n.iter().filter_map(|p| p.1.as_ref()).filter(|r| r.value.is_some()).collect();
            let verdict = measured.last().map(|r| r.verdict).unwrap_or(Verdict::NotMeasured);
            let sizes: Vec<usize> =
                per_n.iter().filter(|p| p.1.as_ref().is_some_and(|r| r.value.is_some())).map(|p| p.0).collect();
            let trend = match (measured.first(), measured.last()) {
                (Some(a), Some(b)) if measured.len() >= 2 => match (a.value, b.value) {
                    (Some(x), Some(y)) => {
                        Some((y - x, (a.se().powi(2) + b.se().powi(2)).sqrt(), sizes[0], sizes[sizes.len() - 1]))
                    }
                    _ => None,
                },
                _ => None,
            };
            MergedRow {
                section: any.section,
                quantity: any.quantity.clone(),
                reference: any.reference.clone(),
                criterion: any.criterion.describe(),
                per_n,
                verdict,
                trend,
            }
        })
        .collect()
}

/// The merged table as Markdown: a column per N, the trend, the criterion and the verdict at
/// the largest N.
pub fn markdown_by_n(rows: &[MergedRow]) -> String {
    let sizes: Vec<usize> = rows.first().map(|r| r.per_n.iter().map(|p| p.0).collect()).unwrap_or_default();
    let cell = |x: &str| x.replace('|', "\\|");
    let mut s = String::from("| § | quantity | paper or literature (source) |");
    for n in &sizes {
        s.push_str(&format!(" N = {n}: ours ± SE [68 %] |"));
    }
    s.push_str(" trend in N | criterion | agrees at the largest N? |\n|---|---|---|");
    for _ in &sizes {
        s.push_str("---|");
    }
    s.push_str("---|---|---|\n");
    for r in rows {
        s.push_str(&format!("| {} | {} | {} |", r.section, cell(&r.quantity), cell(&r.reference)));
        for (_, row) in &r.per_n {
            s.push_str(&format!(" {} |", row.as_ref().map(|x| cell(&x.ours())).unwrap_or_else(|| "—".into())));
        }
        let trend = r.trend.map(|(d, se, a, b)| format!("N {a} → {b}: {}", pm(d, se))).unwrap_or_else(|| "—".into());
        s.push_str(&format!(" {} | {} | {} |\n", cell(&trend), cell(&r.criterion), r.verdict.as_str()));
    }
    s
}

/// The table as Markdown.
pub fn markdown(rows: &[Row]) -> String {
    let mut s = String::from("| § | quantity | paper or literature (source) | ours ± SE [68 %] | criterion | agrees? |\n|---|---|---|---|---|---|\n");
    let cell = |x: &str| x.replace('|', "\\|");
    for r in rows {
        s.push_str(&format!(
            "| {} | {} | {} | {} | {} | {} |\n",
            r.section,
            cell(&r.quantity),
            cell(&r.reference),
            cell(&r.ours()),
            cell(&r.criterion.describe()),
            r.verdict.as_str()
        ));
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::analysis::dataset::Sample;
    use crate::protocol::step::names as step;

    /// Four seeds of step runs relaxing as `ΔG ∝ t^{−1/2}` and modes runs whose harmonic
    /// `ΔG(t)` decays as `t^{−β_h}`: the harmonic β_G row reads `β_h − ½` over the step fit's
    /// window, and holds the 0.03 tolerance only when the two agree.
    #[test]
    fn the_harmonic_beta_row_compares_the_modes_with_the_step_runs() {
        let t: Vec<f64> = (0..=100).map(|i| 0.05 * 10f64.powf(i as f64 / 20.0)).collect();
        let power = |beta: f64| t.iter().map(|t| t.powf(-beta)).collect::<Vec<f64>>();
        let row_for = |beta_h: f64| {
            let samples = (1..=4u64)
                .flat_map(|seed| {
                    [
                        Sample::synthetic(
                            JobKind::Step,
                            seed,
                            1e-4,
                            1e-6,
                            &[(step::TIME, &t), (step::DELTA_MODULUS, &power(0.5))],
                        ),
                        Sample::synthetic(
                            JobKind::Modes,
                            seed,
                            1e-4,
                            1e-6,
                            &[(modes::TIME, &t), (modes::DG_HARMONIC, &power(beta_h))],
                        ),
                    ]
                })
                .collect();
            let ds = Dataset { samples };
            let steps = derived::step_exponents(&ds, &derived::curves(&ds));
            modes_rows(&ds, &steps).into_iter().find(|r| r.quantity.starts_with("β_G of the harmonic")).unwrap()
        };
        let same = row_for(0.5);
        assert!(same.value.unwrap().abs() < 1e-9 && same.verdict == Verdict::Agrees, "{same:?}");
        let steeper = row_for(0.6);
        assert!((steeper.value.unwrap() - 0.1).abs() < 1e-9 && steeper.verdict == Verdict::Disagrees, "{steeper:?}");
    }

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
    fn rows_are_labelled_by_the_declared_grid_and_a_grid_without_a_protocol_has_none_of_its_rows() {
        use crate::engine::store::JobRecord;
        // a campaign whose step jobs have not run yet and which has no oscillatory grid
        let job = |gamma: f64| JobRecord {
            kind: JobKind::Step,
            seed: 1,
            dphi: Some(1e-4),
            gamma: Some(gamma),
            omega: None,
            state: "pending".into(),
            result_path: None,
            scalars: Default::default(),
        };
        let ds = Dataset {
            samples: [1e-6, 1.0]
                .map(|gamma| crate::analysis::dataset::Sample { job: Some(job(gamma)), ..Default::default() })
                .into(),
        };
        let rows = table(&ds, &[]);
        for r in &rows {
            let blank = ["= ,", "= )", "=  "].iter().any(|b| r.quantity.contains(b));
            assert!(!blank, "a label with an empty grid value: {}", r.quantity);
            assert!(!r.quantity.contains("G'("), "an oscillatory row without an oscillatory grid: {}", r.quantity);
        }
        assert!(rows.iter().any(|r| r.quantity == "G(t) − G(∞) ∝ t^−β: β (δφ = 1.00e-4, γ = 1.00e-6)"), "{rows:#?}");
    }

    #[test]
    fn a_row_carried_by_one_seed_is_not_judged() {
        assert!(carried_by_one_seed(1.78e-15, 0.362), "the bootstrap of one seed's G_qs exponent");
        assert!(carried_by_one_seed(0.0, 0.0));
        assert!(!carried_by_one_seed(0.023, 0.314), "eight seeds");
    }

    #[test]
    fn an_empty_campaign_measures_nothing() {
        // only the rows whose labels name no grid value: the others belong to grids it lacks
        let rows = table(&Dataset::default(), &[]);
        assert!(rows.len() >= 8, "{} rows", rows.len());
        assert!(rows.iter().all(|r| r.verdict == Verdict::NotMeasured), "{rows:#?}");
    }
}
