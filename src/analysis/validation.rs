//! The validation table: the paper's findings measured on a campaign, each row the quantity,
//! the paper's or the literature's value with its source, ours ± its uncertainty, the
//! criterion, how close ours is (`|Δ|/SE`) and whether it holds.
//!
//! Before a row is judged its estimator is run on synthetic data made on the campaign's own
//! grid ([`super::recovery`]); the largest error of that recovery is the row's floor, the
//! systematic error it is allowed beside 2 SE, stated in the row:
//!
//! - an exponent or value agrees when `|ours − reference| ≤ max(2 SE, floor)`; a row inside the
//!   floor but not within 2 SE is marked "only by the floor";
//! - a row whose estimator misses by more than 0.03 on its grid, or cannot be applied to it,
//!   is "not testable on this grid" and names the grid that would make it testable;
//! - a row whose estimator has no synthetic recovery yet is shown with what the criterion
//!   would say, and not counted;
//! - a fit across fewer than [`MIN_POINTS`] grid points is "indicative", not counted;
//! - a row derived from others (ω_s from G_qs and A) is shown, not counted;
//! - a missing or non-finite SE fails the row;
//! - a qualitative statement ("finite below φJ", "harmonic = simulation") has a stated
//!   inequality, and a stated bound (not measured) where it has one.
//!
//! The SE of every row is the bootstrap over seeds of the whole estimate ([`with_bootstrap`],
//! [`super::bootstrap`]: the half-width of the 68 % percentile interval, with the count of the
//! resamples that gave a value and a flag where their mean is more than 0.5 SE from the
//! estimate) once it has run; before, the row's own error (a fit's residual error, or the SE of
//! a mean over samples) stands in. A row whose data the campaign lacks says so ("not
//! measured", with the reason where a fit was refused) instead of passing. Pure functions of a
//! [`Dataset`].

use super::aggregate::{self, Outcome, SliceKey, Stats};
use super::bootstrap::{bootstrap_dataset, Bootstrap, BootstrapEstimate};
use super::dataset::{closest, Dataset};
use super::derived::{self, sample_curve, Fit};
use super::recovery::{self, Check};
use crate::engine::graph::JobKind;
use crate::numerics::fits::{fit_power_law, levenberg_marquardt};
use crate::protocol::aqs::names as aqs;
use crate::protocol::modes::{names as modes, Modes};
use crate::protocol::oscillatory::names as oscillatory;
use crate::protocol::prepare::names as prepare;
use crate::protocol::step::names as step;
use crate::protocol::{GridPoint, Protocol};

/// Whether a row holds.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Verdict {
    Agrees,
    /// Agrees through the floor (the measured systematic error, or a stated bound), not
    /// within 2 SE.
    AgreesByFloor,
    Disagrees,
    /// From fewer than [`MIN_POINTS`] points: shown, not counted.
    Indicative,
    /// The estimator cannot recover a known value on this grid: not counted.
    NotTestable,
    /// Derived from other rows: shown, not counted.
    Derived,
    /// The estimator has no synthetic recovery yet: what the criterion would say, not counted.
    Unchecked {
        holds: bool,
    },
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
            Self::AgreesByFloor => "yes, only by the floor",
            Self::Disagrees => "**no**",
            Self::Indicative => "indicative (< 5 points)",
            Self::NotTestable => "not testable on this grid",
            Self::Derived => "derived (not counted)",
            Self::Unchecked { holds: true } => "(yes) estimator unchecked",
            Self::Unchecked { holds: false } => "(no) estimator unchecked",
            Self::Information => "—",
            Self::NotMeasured => "not measured",
        }
    }

    /// Whether it agrees (within 2 SE or by the floor).
    pub fn agrees(self) -> bool {
        matches!(self, Self::Agrees | Self::AgreesByFloor)
    }
}

/// The inequality a row is held to (its SE is the bootstrap's once that has run).
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Criterion {
    /// `|value − reference| ≤ max(2 SE, floor)`, the floor the row's measured systematic error.
    Within { reference: f64 },
    /// `value > 2 SE` (and `> 0`).
    Positive,
    /// `value ≤ bound`.
    AtMost(f64),
    /// `value ≥ bound`.
    AtLeast(f64),
    /// `|value| ≤ max(2 SE, bound)`, a stated bound.
    Zero(f64),
    /// `|value| > max(2 SE, bound)`.
    NonZero(f64),
    /// No reference to hold it to.
    Information,
}

impl Criterion {
    /// As printed in the table, with the floor of the row.
    pub fn describe(&self, floor: f64) -> String {
        match self {
            Criterion::Within { .. } if floor > 0.0 => format!("|Δ| ≤ max(2 SE, floor {})", g(floor)),
            Criterion::Within { .. } => "|Δ| ≤ 2 SE".into(),
            Criterion::Positive => "mean > 2 SE".into(),
            Criterion::AtMost(b) => format!("≤ {b}"),
            Criterion::AtLeast(b) => format!("≥ {b}"),
            Criterion::Zero(b) => format!("|Δ| ≤ max(2 SE, stated bound {b})"),
            Criterion::NonZero(b) => format!("|Δ| > max(2 SE, stated bound {b})"),
            Criterion::Information => "—".into(),
        }
    }

    /// Whether `value ± se` holds with `floor`: a missing or non-finite SE fails a criterion
    /// that uses it.
    pub fn judge(&self, value: f64, se: f64, floor: f64) -> Verdict {
        let uses_se =
            matches!(self, Criterion::Within { .. } | Criterion::Positive | Criterion::Zero(_) | Criterion::NonZero(_));
        if uses_se && !se.is_finite() {
            return Verdict::Disagrees;
        }
        let within = |d: f64, floor: f64| {
            if d <= 2.0 * se {
                Verdict::Agrees
            } else if d <= floor {
                Verdict::AgreesByFloor
            } else {
                Verdict::Disagrees
            }
        };
        let holds = |h: bool| if h { Verdict::Agrees } else { Verdict::Disagrees };
        match *self {
            Criterion::Within { reference } => within((value - reference).abs(), floor),
            Criterion::Positive => holds(value > 0.0 && value > 2.0 * se),
            Criterion::AtMost(b) => holds(value <= b),
            Criterion::AtLeast(b) => holds(value >= b),
            Criterion::Zero(b) => within(value.abs(), b),
            Criterion::NonZero(b) => holds(value.abs() > (2.0 * se).max(b)),
            Criterion::Information => Verdict::Information,
        }
    }

    /// `|Δ|/SE`: how many SE ours is from the reference (or from zero).
    pub fn distance(&self, value: f64, se: f64) -> Option<f64> {
        let d = match *self {
            Criterion::Within { reference } => (value - reference).abs(),
            Criterion::Positive | Criterion::Zero(_) | Criterion::NonZero(_) => value.abs(),
            _ => return None,
        };
        Some(d / se)
    }
}

/// Fewest grid points a fit across the grid needs to be counted.
pub const MIN_POINTS: usize = 5;
/// Stated bound for the step's β_G against the same samples' harmonic one: both are fitted
/// by the same rule over the same window, so the rule's own error cancels; 0.03 is the
/// precision of the rule's recovery on synthetic relaxations ([`recovery::RECOVERY_TOLERANCE`]).
pub const BETA_HARMONIC_TOLERANCE: f64 = recovery::RECOVERY_TOLERANCE;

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
    /// The synthetic recovery of its estimator on this campaign's grid.
    pub check: Check,
    /// The grid points a fit across the grid rests on (`None`: not such a fit).
    pub points: Option<usize>,
    /// The rows it is derived from (not counted).
    pub derived_from: Option<String>,
    pub verdict: Verdict,
}

impl Row {
    /// The SE the criterion uses: the bootstrap's 68 % half-width when there is one.
    pub fn se(&self) -> f64 {
        self.bootstrap.map(|b| b.half_width()).unwrap_or(self.own_se)
    }

    /// `|Δ|/SE` of a measured row.
    pub fn distance(&self) -> Option<f64> {
        self.criterion.distance(self.value?, self.se())
    }

    /// The criterion with this row's floor.
    pub fn criterion_text(&self) -> String {
        self.criterion.describe(self.check.floor())
    }

    /// Ours as printed: `value ± SE [68 %] (detail; resamples; flags)`.
    pub fn ours(&self) -> String {
        let Some(v) = self.value else {
            return if self.detail.is_empty() { "—".into() } else { format!("— ({})", self.detail) };
        };
        let mut notes = vec![];
        let core = match (self.criterion, self.bootstrap) {
            (Criterion::Information, _) if self.own_se.is_finite() => pm(v, self.own_se),
            (Criterion::Information, _) => g(v),
            (_, Some(b)) => {
                notes.push(format!("{} of {} resamples", b.resamples, b.drawn));
                if v < b.lo68 || v > b.hi68 {
                    notes.push("the estimate lies outside its 68 % interval".into());
                }
                if b.bias_in_se(v) > 0.5 {
                    notes.push(format!("resample mean {} is {:.1} SE from the estimate", g(b.mean), b.bias_in_se(v)));
                }
                format!("{} ± {} [{}, {}]", g(v), g(b.half_width()), g(b.lo68), g(b.hi68))
            }
            (_, None) => pm(v, self.own_se),
        };
        if !self.detail.is_empty() {
            notes.insert(0, self.detail.clone());
        }
        if notes.is_empty() {
            core
        } else {
            format!("{core} ({})", notes.join("; "))
        }
    }

    /// The identity of the row across resamples and campaigns.
    pub fn key(&self) -> String {
        format!("{} | {}", self.section, self.quantity)
    }

    fn rejudge(&mut self) {
        let Some(v) = self.value.filter(|v| v.is_finite()) else {
            self.verdict = if matches!(self.check, Check::NotTestable { .. }) {
                Verdict::NotTestable
            } else {
                Verdict::NotMeasured
            };
            return;
        };
        let raw = self.criterion.judge(v, self.se(), self.check.floor());
        self.verdict = if raw == Verdict::Information {
            raw
        } else if matches!(self.check, Check::NotTestable { .. }) {
            Verdict::NotTestable
        } else if self.derived_from.is_some() {
            Verdict::Derived
        } else if self.points.is_some_and(|p| p < MIN_POINTS) {
            Verdict::Indicative
        } else if self.check == Check::Unchecked {
            Verdict::Unchecked { holds: raw.agrees() }
        } else {
            raw
        };
    }

    /// The row with its estimator's synthetic recovery.
    fn checked(mut self, check: Check) -> Row {
        self.check = check;
        self.rejudge();
        self
    }

    /// The row of a fit across `points` grid points.
    fn across(mut self, points: Option<usize>) -> Row {
        self.points = points;
        self.rejudge();
        self
    }

    /// The row as derived from `from`.
    fn derived(mut self, from: &str) -> Row {
        self.derived_from = Some(from.into());
        self.rejudge();
        self
    }
}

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

/// A row holding `value ± se` (with its detail) to `criterion`, a direct measurement until
/// [`Row::checked`] says otherwise.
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
        check: Check::Direct,
        points: None,
        derived_from: None,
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

/// A row comparing `value ± se` with `reference`; its estimator unchecked until
/// [`Row::checked`].
fn compare(
    section: &'static str,
    quantity: &str,
    reference: f64,
    source: &str,
    value: Option<(f64, f64, String)>,
) -> Row {
    row(section, quantity, format!("{} ({source})", g(reference)), value, Criterion::Within { reference })
        .checked(Check::Unchecked)
}

fn not_measured(section: &'static str, quantity: &str, reference: &str) -> Row {
    row(section, quantity, reference.into(), None, Criterion::Information)
}

/// The check of a power law fitted across a grid with every point in: exact on a power law.
fn exact_on_grid(points: usize) -> Check {
    Check::Recovered { error: 0.0, on: format!("a power law on these {points} grid points is fitted exactly") }
}

/// A fit's exponent as `(value, se, "n points, x ∈ [a, b]")`.
fn exponent_of(f: &Fit) -> (f64, f64, String) {
    (f.value, f.se, format!("{} points, {} ∈ [{}, {}]", f.points, f.variable, g(f.window_min), g(f.window_max)))
}

/// A step exponent: the fit of the mean curve over its own window, with the mean ± SE of the
/// same rule applied to each sample and the range of the mean curve's local slopes inside the
/// window beside it.
fn per_sample(f: &Fit) -> (f64, f64, String) {
    let samples = if f.per_sample.n >= 2 {
        format!("; per sample {} ± {} ({} samples)", g(f.per_sample.mean), g(f.per_sample.se), f.per_sample.n)
    } else {
        String::new()
    };
    let slopes = f.local_slopes.map(|(a, b)| format!("; local slopes {} … {}", g(a), g(b))).unwrap_or_default();
    (
        f.value,
        f.se,
        format!("mean curve {}, t ∈ [{}, {}]{samples}{slopes}", g(f.value), g(f.window_min), g(f.window_max)),
    )
}

/// The validation table of the campaign in `ds`, each row with the synthetic recovery of its
/// estimator on the campaign's grid; `slice` is the paper's δφ = 10⁻⁴ (or the closest in the
/// campaign).
pub fn table(ds: &Dataset, curves: &[derived::CurveAggregate]) -> Vec<Row> {
    build(ds, curves, true, None)
}

/// The table; with `check`, each estimator is also run on synthetic data on the campaign's
/// grid (the resamples of the bootstrap skip that: the grid is the same); with `fixed`, the
/// step rows' mean curves are fitted over those windows (the full sample's, in a resample).
fn build(ds: &Dataset, curves: &[derived::CurveAggregate], check: bool, fixed: Option<&derived::Windows>) -> Vec<Row> {
    let onsets = derived::onset_strains(ds, curves);
    let laws = derived::scaling_laws(ds, &onsets);
    let steps = derived::step_exponents_within(ds, curves, fixed);
    let law = |q: &str| laws.iter().find(|f| f.quantity == q);
    let mut rows = Vec::new();
    let o_hern = "O'Hern et al. 2003";
    let grid_law =
        |f: Option<&Fit>| (f.map(|f| f.points), f.map(|f| exact_on_grid(f.points)).unwrap_or(Check::Unchecked));

    // Section II: jamming
    let phi_j: Vec<f64> = ds.usable(JobKind::Prepare).filter_map(|s| s.number(prepare::PHI_J)).collect();
    let st = Stats::of(&phi_j);
    rows.push(
        compare(
            "II",
            "⟨φJ⟩",
            0.8455,
            "paper, N = 1156; 0.842 for N → ∞, O'Hern et al. 2003",
            (st.n > 0).then(|| (st.mean, st.se, format!("{} samples", st.n))),
        )
        .checked(Check::Direct),
    );
    // the s.d. of n normal values has the SE s/√(2(n − 1))
    rows.push(row(
        "II",
        "sample spread of φJ (s.d.)",
        "shrinks as N^(−1/(2ν)), ν ≈ 0.7 (O'Hern et al. 2003)".into(),
        (st.n > 1).then(|| {
            (st.sd, st.sd / (2.0 * (st.n as f64 - 1.0)).sqrt(), format!("{} samples, SE s/√(2(n − 1))", st.n))
        }),
        Criterion::Information,
    ));
    for (name, quantity, reference) in
        [(prepare::PRESSURE, "p ∝ δφ^a: a", 1.0), (prepare::Z_MINUS_Z_ISO, "z − z_iso ∝ δφ^a: a", 0.5)]
    {
        let (points, c) = grid_law(law(name));
        rows.push(compare("II", quantity, reference, o_hern, law(name).map(exponent_of)).checked(c).across(points));
    }

    // Section III / Appendix A: quasi-static and oscillatory moduli; the modes' G_qs(γ → 0) of
    // the same packings is the same number, shown beside it, not a second row
    let modes_g_qs = modes_g_qs_law(ds);
    let (points, c) = grid_law(law(aqs::G_QS_LINEAR));
    rows.push(
        compare(
            "A",
            "G_qs(γ → 0) ∝ δφ^a: a",
            0.5,
            "paper eqn 2; O'Hern et al. 2003",
            law(aqs::G_QS_LINEAR).map(exponent_of).map(|(v, se, d)| {
                let modes =
                    modes_g_qs.as_ref().map(|m| format!("; from the modes' G_qs {}", g(m.0))).unwrap_or_default();
                (v, se, format!("{d}{modes}"))
            }),
        )
        .checked(c)
        .across(points),
    );
    let f = law("gamma_s_g_qs");
    rows.push(
        compare("III", "γ_s(G_qs) ∝ δφ^a: a", 1.0, "paper eqn 3; Kawasaki et al. 2024", f.map(exponent_of))
            .across(f.map(|f| f.points)),
    );
    let (softening, softening_check) = softening_exponent(ds, curves, &onsets, check);
    rows.push(
        compare("III", "G_qs ∝ γ^a beyond γ_s: a", -0.5, "paper eqn 4, Fig A1b", softening).checked(softening_check),
    );
    let slice = closest(&ds.declared_grid(JobKind::Oscillatory, |j| j.point.dphi), 1e-4);
    let dg_omega = laws.iter().find(|f| {
        f.quantity == oscillatory::DELTA_STORAGE_MODULUS && f.variable == "omega" && f.slice.point.dphi == slice
    });
    // a row only where the campaign's grid has a slice (no oscillatory grid: no row), and one
    // row across sizes: the slice's δφ goes in the detail, not in the quantity
    if let Some(slice) = slice {
        let omegas = ds.declared_grid(JobKind::Oscillatory, |j| j.point.omega).len();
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
        rows.push(
            compare(
                "A",
                "ΔG'(ω) ∝ ω^a above ω_s (δφ nearest 1e-4, smallest γ): a",
                0.5,
                "paper eqn 2, Fig A1a; Tighe et al. 2011",
                Some(value),
            )
            .across(dg_omega.map(|f| f.points)),
        );
        let (prefactor, points) = prefactor_trend(ds);
        rows.push(
            row(
                "A",
                "ΔG' = A ω^½: slope of ln A against ln δφ (smallest γ)",
                "0: A does not depend on δφ (paper eqn 2)".into(),
                prefactor,
                Criterion::Zero(0.0),
            )
            .across(points),
        );
    }
    let (collapse, collapse_check) = collapse_row(ds, check);
    rows.push(
        compare(
            "III",
            "collapse ΔG'/ω^½ vs γ: exponent a of (1 + γ/γ_s)^−a past the crossover",
            -0.5,
            "paper Fig 1b (\"approximately −1/2\")",
            collapse,
        )
        .checked(collapse_check),
    );

    // Section IV: step strain
    let step_slice = closest(&ds.declared_grid(JobKind::Step, |j| j.point.dphi), 1e-4);
    let g_min = ds.declared_grid(JobKind::Step, |j| j.point.gamma).first().copied();
    let g_max = ds.declared_grid(JobKind::Step, |j| j.point.gamma).last().copied();
    let step_point = |gamma: Option<f64>| {
        SliceKey::new(crate::protocol::step::Step::NAME, GridPoint { dphi: step_slice, gamma, ..GridPoint::default() })
    };
    let step_fit = |name: &str, gamma: Option<f64>| {
        steps.iter().find(|f| f.parameter == name && f.slice.point.dphi == step_slice && f.slice.point.gamma == gamma)
    };
    let curve_of = |name: &str| derived::FITTED.iter().find(|f| f.1 == name).map(|f| f.0).unwrap_or_default();
    // a fit, or why there is none: no runs, or no window on the mean curve
    let step_value = |name: &str, gamma: Option<f64>| -> Option<(f64, f64, String)> {
        if let Some(f) = step_fit(name, gamma) {
            return Some(per_sample(f));
        }
        let runs = ds
            .usable(JobKind::Step)
            .filter(|s| s.job().point.dphi == step_slice && s.job().point.gamma == gamma)
            .count();
        (runs > 0).then(|| {
            let why = derived::step_refusal(ds, &step_point(gamma), curve_of(name)).unwrap_or_else(|| "no fit".into());
            (f64::NAN, f64::NAN, format!("{runs} samples, mean curve refused: {why}"))
        })
    };
    // the time grid of the mean curve at a point (the grid the recovery runs on)
    let time_grid = |name: &str, gamma: Option<f64>| {
        derived::step_mean_curve(ds, &step_point(gamma), curve_of(name)).map(|c| c.x).unwrap_or_default()
    };
    let at = |gamma: Option<f64>| {
        format!("δφ = {}, γ = {}", step_slice.map(g).unwrap_or_default(), gamma.map(g).unwrap_or_default())
    };
    if step_slice.is_some() {
        let names = [step::BETA_G, step::BETA_E, step::BETA_F, step::BETA_DR];
        let grid = time_grid(names[0], g_min);
        // the synthetic spectrum ends at the campaign's own λ_min (its modes at the slice), else
        // at 1e-5 and 1e-4
        let modes_point =
            SliceKey::new(Modes::NAME, GridPoint { dphi: step_slice, gamma: g_min, ..GridPoint::default() });
        let measured = if check { derived::ensemble_spectra(ds, &modes_point).map(|e| e.lambda_min) } else { None };
        let lambda_mins = match measured {
            Some(l) if l.is_finite() && l > 0.0 => vec![l],
            _ => vec![1e-5, 1e-4],
        };
        let checks = if check && !grid.is_empty() {
            recovery::step_recovery(&grid, &lambda_mins)
        } else {
            std::array::from_fn(|_| Check::Unchecked)
        };
        for ((name, label, reference), c) in [
            (step::BETA_G, "G(t) − G(∞) ∝ t^−β: β", 0.5),
            (step::BETA_E, "ΔE(t) ∝ t^−β: β", 0.5),
            (step::BETA_F, "F(t) ∝ t^−β: β", 0.75),
            (step::BETA_DR, "δr(t) ∝ t^β: β", 0.25),
        ]
        .into_iter()
        .zip(checks)
        {
            rows.push(
                compare(
                    "IV",
                    &format!("{label} ({})", at(g_min)),
                    reference,
                    "paper eqn 9, Fig 4",
                    step_value(name, g_min),
                )
                .checked(c),
            );
        }
        for (name, label, reference) in [(step::BETA_E, "β_E", 0.84), (step::BETA_F, "β_F", 0.92)] {
            let grid = time_grid(name, g_max);
            let c = if check && !grid.is_empty() { recovery::large_strain_recovery(&grid) } else { Check::Unchecked };
            rows.push(
                compare(
                    "IV",
                    &format!("{label} at large γ ({})", at(g_max)),
                    reference,
                    "paper Fig 6; Chacko et al. 2019, Nishikawa et al. 2022",
                    step_value(name, g_max).filter(|_| g_max.is_some_and(|x| x >= 0.1)),
                )
                .checked(c),
            );
        }
    }

    // Appendix A: below jamming
    rows.extend(below_jamming(ds, check));

    // Appendix B: modes and the harmonic approximation
    rows.extend(modes_rows(ds, &steps));

    // Fig 2: step (FT) vs oscillatory shear
    rows.extend(equivalence_rows(ds));
    rows
}

/// The softening slope `G_qs ∝ γ^a` between `3 γ_s` and the minimum of the mean curve, at the
/// δφ with the widest such window; with `check`, the same estimator on `(1 + γ/γ_s)^{−a}`,
/// `a ∈ {0.4, 0.6}`, on that δφ's strains with its `γ_s`.
fn softening_exponent(
    _ds: &Dataset,
    curves: &[derived::CurveAggregate],
    onsets: &[Fit],
    check: bool,
) -> (Option<(f64, f64, String)>, Check) {
    // the row's estimator: γ_s from the crossover fit, the slope from 3 γ_s to the minimum
    let estimate = |x: &[f64], y: &[f64]| -> Option<f64> {
        let cross = derived::crossover_fit(x, y)?;
        Some(fit_power_law(x, y, 3.0 * cross.onset, cross.window_max)?.slope)
    };
    let mut best: Option<(f64, f64, String, usize, Vec<f64>, f64)> = None;
    for f in onsets.iter().filter(|f| f.quantity == aqs::G_QS && f.seed.is_none()) {
        let Some(c) = curves.iter().find(|c| c.slice == f.slice && c.y_name == aqs::G_QS) else { continue };
        let mean = c.curve.mean();
        let Some(fit) = fit_power_law(&c.curve.x, &mean, 3.0 * f.value, f.window_max) else { continue };
        if best.as_ref().is_none_or(|b| fit.points > b.3) {
            best = Some((
                fit.slope,
                fit.slope_standard_error,
                format!(
                    "δφ = {}, γ ∈ [{}, {}], {} points",
                    g(f.slice.point.dphi.unwrap_or(f64::NAN)),
                    g(fit.t_min),
                    g(fit.t_max),
                    fit.points
                ),
                fit.points,
                c.curve.x.clone(),
                f.value,
            ));
        }
    }
    let Some((slope, se, detail, _, x, gamma_s)) = best else { return (None, Check::Unchecked) };
    let c = if check {
        let errors: Vec<Option<f64>> = [0.4, 0.6]
            .iter()
            .map(|&a| {
                let y: Vec<f64> = x.iter().map(|x| (1.0 + x / gamma_s).powf(-a)).collect();
                estimate(&x, &y).map(|e| e + a)
            })
            .collect();
        let top = x.iter().copied().fold(0.0, f64::max);
        Check::from_errors(
            &errors,
            &format!("(1 + γ/γ_s)^−a, a = 0.4, 0.6, γ_s = {}, γ ≤ {}", g(gamma_s), g(top)),
            &format!("quasi-static strains to γ ≥ 300 γ_s ({}) at the δφ fitted", g(300.0 * gamma_s)),
        )
    } else {
        Check::Unchecked
    };
    (Some((slope, se, detail)), c)
}

/// Fits `ln y = ln G0 − a ln(1 + x/x_s)` with `a` free (Levenberg–Marquardt on `ln G0`,
/// `ln x_s`, `a`), over the points with `x, y > 0` up to the minimum of `y`: `(a, se, x_s)`.
/// Refused with fewer than 6 points, an `x_s` outside the data, or less than a decade of data
/// past `x_s` (no exponent past the crossover).
pub fn free_crossover_fit(x: &[f64], y: &[f64]) -> Option<(f64, f64, f64)> {
    let pts: Vec<(f64, f64)> = x.iter().zip(y).filter(|(a, b)| **a > 0.0 && **b > 0.0).map(|(a, b)| (*a, *b)).collect();
    let end = pts.iter().enumerate().min_by(|a, b| a.1 .1.total_cmp(&b.1 .1)).map(|(i, _)| i)?;
    let pts = &pts[..=end];
    if pts.len() < 6 {
        return None;
    }
    let (xs, ys): (Vec<f64>, Vec<f64>) = pts.iter().map(|(a, b)| (*a, b.ln())).unzip();
    let model = |p: &[f64], x: f64| {
        let r = x * (-p[1]).exp();
        let l = (1.0 + r).ln();
        (p[0] - p[2] * l, vec![1.0, p[2] * r / (1.0 + r), -l])
    };
    let (lo, hi) = (xs[0], xs[xs.len() - 1]);
    let start = [ys[0], (lo * hi).sqrt().ln(), 0.5];
    let f = levenberg_marquardt(&model, &xs, &ys, &start).ok()?;
    let x_s = f.parameters[1].exp();
    (x_s > lo && hi >= 10.0 * x_s && f.parameters[2].is_finite()).then(|| (f.parameters[2], f.standard_errors[2], x_s))
}

/// The mean `ΔG'/ω^½` against γ of each `(δφ > 0, ω)`, as `(δφ, ω, γ, y)` curves.
fn collapse_curves(ds: &Dataset) -> Vec<(f64, f64, Vec<f64>, Vec<f64>)> {
    let delta = aggregate::aggregate(&derived::delta_storage_samples(ds));
    let mut out: Vec<(f64, f64, Vec<f64>, Vec<f64>)> = Vec::new();
    for a in delta.iter().filter(|a| a.slice.point.dphi.is_some_and(|d| d > 0.0) && a.stats.mean > 0.0) {
        let (Some(d), Some(w), Some(gm)) = (a.slice.point.dphi, a.slice.point.omega, a.slice.point.gamma) else {
            continue;
        };
        let y = a.stats.mean / w.sqrt();
        match out.iter_mut().find(|c| c.0 == d && c.1 == w) {
            Some(c) => {
                c.2.push(gm);
                c.3.push(y);
            }
            None => out.push((d, w, vec![gm], vec![y])),
        }
    }
    for c in out.iter_mut() {
        let mut p: Vec<(f64, f64)> = c.2.iter().copied().zip(c.3.iter().copied()).collect();
        p.sort_by(|a, b| a.0.total_cmp(&b.0));
        (c.2, c.3) = p.into_iter().unzip();
    }
    out
}

/// The collapse exponent: per `(δφ, ω)` curve of `ΔG'/ω^½` against γ, a crossover
/// `(1 + γ/γ_s)^{−a}` with `a` free ([`free_crossover_fit`]); the row is `−a` averaged over
/// the curves that fit ± its SE over them. With `check`, the same on `(1 + γ/γ_s)^{−a}`,
/// `a ∈ {0.4, 0.6}`, `γ_s = 1.5 δφ`, on the campaign's (δφ, ω, γ) grid.
fn collapse_row(ds: &Dataset, check: bool) -> (Option<(f64, f64, String)>, Check) {
    let curves = collapse_curves(ds);
    let estimate = |curves: &[(f64, f64, Vec<f64>, Vec<f64>)]| -> Option<(Stats, usize)> {
        let a: Vec<f64> = curves.iter().filter_map(|c| free_crossover_fit(&c.2, &c.3)).map(|f| -f.0).collect();
        let st = Stats::of(&a);
        (st.n > 0).then_some((st, curves.len()))
    };
    let value = if curves.is_empty() {
        None
    } else {
        Some(match estimate(&curves) {
            Some((st, n)) => (
                st.mean,
                if st.n >= 2 { st.se } else { f64::NAN },
                format!("{} of {n} (δφ, ω) curves fitted, mean over them", st.n),
            ),
            None => {
                (f64::NAN, f64::NAN, format!("none of {} (δφ, ω) curves has ≥ 6 γ and a decade past γ_s", curves.len()))
            }
        })
    };
    let needs = "γ from 1e-5 to 3e-2 at 4 per decade (≥ 6 strains, a decade past γ_s ≈ δφ)";
    let c = if check && !curves.is_empty() {
        let errors: Vec<Option<f64>> = [0.4, 0.6]
            .iter()
            .map(|&a| {
                let synthetic: Vec<(f64, f64, Vec<f64>, Vec<f64>)> = curves
                    .iter()
                    .map(|c| (c.0, c.1, c.2.clone(), c.2.iter().map(|x| (1.0 + x / (1.5 * c.0)).powf(-a)).collect()))
                    .collect();
                estimate(&synthetic).map(|(st, _)| st.mean + a)
            })
            .collect();
        Check::from_errors(&errors, "(1 + γ/1.5δφ)^−a, a = 0.4, 0.6, on this (δφ, ω, γ) grid", needs)
    } else {
        Check::Unchecked
    };
    (value, c)
}

/// The slope of `ln A` against `ln δφ`, `A` the mean over the ω above the onset (ΔG' > G_qs)
/// of `ΔG'/ω^½` at the smallest γ of each δφ > 0: `(value, se, detail)` and the δφ it rests on.
fn prefactor_trend(ds: &Dataset) -> (Option<(f64, f64, String)>, Option<usize>) {
    let gamma = ds.declared_grid(JobKind::Oscillatory, |j| j.point.gamma).first().copied();
    let curves = collapse_curves(ds);
    let mut pts: Vec<(f64, f64)> = Vec::new();
    for d in ds.declared_grid(JobKind::Oscillatory, |j| j.point.dphi).into_iter().filter(|d| *d > 0.0) {
        let g_qs = derived::mean_quasi_static_modulus(ds, d, gamma.unwrap_or(0.0));
        let a: Vec<f64> = curves
            .iter()
            .filter(|c| c.0 == d)
            .filter_map(|c| {
                let i = c.2.iter().position(|x| Some(*x) == gamma)?;
                let dg = c.3[i] * c.1.sqrt();
                (!g_qs.is_finite() || dg > g_qs).then_some(c.3[i])
            })
            .collect();
        if !a.is_empty() {
            pts.push((d, a.iter().map(|v| v.ln()).sum::<f64>() / a.len() as f64));
        }
    }
    if pts.len() < 3 {
        return (None, None);
    }
    let (x, y): (Vec<f64>, Vec<f64>) = pts.iter().map(|p| (p.0, p.1.exp())).unzip();
    let Some(f) = fit_power_law(&x, &y, 0.0, f64::INFINITY) else { return (None, None) };
    (
        Some((f.slope, f.slope_standard_error, format!("{} δφ ∈ [{}, {}]", f.points, g(f.t_min), g(f.t_max)))),
        Some(f.points),
    )
}

/// `G_qs(γ → 0) ∝ δφ^a` from the modes' `G_qs` (the same packings as the quasi-static row).
fn modes_g_qs_law(ds: &Dataset) -> Option<(f64, f64)> {
    let gamma0 = ds.declared_grid(JobKind::Modes, |j| j.point.gamma).first().copied();
    let pts: Vec<(f64, f64)> = ds
        .declared_grid(JobKind::Modes, |j| j.point.dphi)
        .into_iter()
        .filter(|d| *d > 0.0)
        .filter_map(|d| {
            let v: Vec<f64> = ds
                .usable(JobKind::Modes)
                .filter(|s| s.job().point.dphi == Some(d) && s.job().point.gamma == gamma0)
                .filter_map(|s| s.number(modes::G_QS))
                .collect();
            let st = Stats::of(&v);
            (st.n > 0 && st.mean > 0.0).then_some((d, st.mean))
        })
        .collect();
    if pts.len() < 3 {
        return None;
    }
    let (x, y): (Vec<f64>, Vec<f64>) = pts.into_iter().unzip();
    fit_power_law(&x, &y, 0.0, f64::INFINITY).map(|f| (f.slope, f.slope_standard_error))
}

/// The largest δφ the `(φ − φ0)^β` fits use: the paper's window near φ0.
pub const OFFSET_DPHI_MAX: f64 = 3e-3;
/// The smallest share of stationary runs at a δφ the `(φ − φ0)^β` fits use.
pub const OFFSET_STATIONARY_SHARE: f64 = 0.75;

/// The δφ of the grid the `(φ − φ0)^β` fits at `(ω, γ)` use (δφ ≤ [`OFFSET_DPHI_MAX`] with at
/// least [`OFFSET_STATIONARY_SHARE`] of the runs stationary), and the censored runs (finished
/// but not stationary, or failed) per δφ, as printed.
fn offset_slice(ds: &Dataset, omega: f64, gamma: f64) -> (Vec<f64>, String) {
    let mut used = Vec::new();
    let mut censored = Vec::new();
    for d in ds.declared_grid(JobKind::Oscillatory, |j| j.point.dphi) {
        let at = |s: &&super::dataset::Sample| {
            let j = s.job();
            j.point.dphi == Some(d) && j.point.omega == Some(omega) && j.point.gamma == Some(gamma)
        };
        let runs = ds.of(JobKind::Oscillatory).filter(at).count();
        let ok = ds.usable(JobKind::Oscillatory).filter(at).count();
        if runs > ok {
            censored.push(format!("{}/{runs} at {}", runs - ok, g(d)));
        }
        if d <= OFFSET_DPHI_MAX && runs > 0 && ok as f64 >= OFFSET_STATIONARY_SHARE * runs as f64 {
            used.push(d);
        }
    }
    let censored =
        if censored.is_empty() { "none censored".into() } else { format!("censored {}", censored.join(", ")) };
    (used, censored)
}

/// One seed's `(φ, y)` at `(ω, γ)` over the δφ in `used`.
fn offset_points(
    ds: &Dataset,
    seed: u64,
    omega: f64,
    gamma: f64,
    quantity: &str,
    used: &[f64],
) -> (Vec<f64>, Vec<f64>) {
    ds.usable(JobKind::Oscillatory)
        .filter(|s| {
            let j = s.job();
            j.seed == seed
                && j.point.omega == Some(omega)
                && j.point.gamma == Some(gamma)
                && j.point.dphi.is_some_and(|d| used.contains(&d))
        })
        .filter_map(|s| Some((ds.phi(seed, s.job().point.dphi?)?, s.number(quantity)?)))
        .unzip()
}

/// The recovery of `β` by the offset fit on the δφ in `used`: `A (φ − φ0)^β`, `β ∈ {1.0, 1.6}`,
/// `φ0 = φJ − 1.5·10⁻³`, `φJ = 0.845`.
fn offset_recovery(used: &[f64]) -> Check {
    let phi_j = 0.845;
    let phi0 = phi_j - 1.5e-3;
    let errors: Vec<Option<f64>> = [1.0, 1.6]
        .iter()
        .map(|&beta| {
            let (phi, y): (Vec<f64>, Vec<f64>) =
                used.iter().map(|d| phi_j + d).filter(|p| *p > phi0).map(|p| (p, 0.7 * (p - phi0).powf(beta))).unzip();
            derived::offset_fit(&phi, &y).ok().map(|f| f.beta - beta)
        })
        .collect();
    Check::from_errors(
        &errors,
        &format!("A (φ − φ0)^β, β = 1.0, 1.6, φJ − φ0 = 1.5e-3, on the {} δφ used", used.len()),
        "≥ 6 δφ in [−3e-3, 3e-3] with ≥ 75 % of runs stationary (max_cycles ≥ 4000)",
    )
}

/// Appendix A: G' finite below φJ; φ0 < φJ from the fit to δφ > 0 only (the fit to all δφ
/// puts φ0 below the lowest δφ with G' > 0, so it cannot fail there); φ0 decreasing with γ;
/// β of (φ − φ0)^β over δφ ≤ 3e-3 where ≥ 75 % of the runs are stationary.
fn below_jamming(ds: &Dataset, check: bool) -> Vec<Row> {
    let mut rows = Vec::new();
    let omega = closest(&ds.declared_grid(JobKind::Oscillatory, |j| j.point.omega), 1e-2);
    let gammas = ds.declared_grid(JobKind::Oscillatory, |j| j.point.gamma);
    let gamma = closest(&gammas, 1e-2);
    let below = ds.declared_grid(JobKind::Oscillatory, |j| j.point.dphi).into_iter().rfind(|d| *d < 0.0);
    let (Some(w), Some(gm), Some(_)) = (omega, gamma, below) else {
        return rows; // the campaign's grid has no oscillatory runs below jamming
    };
    let osc: Vec<_> = ds.of(JobKind::Oscillatory).map(|s| s.job().clone()).collect();
    let storage = aggregate::aggregate(&aggregate::scalar_samples(&osc, oscillatory::STORAGE_MODULUS));
    let at = |p: &SliceKey, d: Option<f64>, gm: Option<f64>| {
        p.point.dphi == d && p.point.omega == omega && p.point.gamma == gm
    };
    let quantity = format!("G'(ω = {}, γ = {}) at δφ = {} < 0", g(w), g(gm), below.map(g).unwrap_or_default());
    match storage.iter().find(|a| at(&a.slice, below, gamma) && a.stats.n > 0) {
        Some(a) => rows.push(row(
            "A",
            &quantity,
            "finite below φJ (paper Fig 3, A3)".into(),
            Some((a.stats.mean, a.stats.se, format!("{} samples", a.stats.n))),
            Criterion::Positive,
        )),
        None => rows.push(not_measured("A", &quantity, "finite below φJ (paper Fig 3, A3)")),
    }
    let seeds = derived::offset_seeds(ds);
    let positive: Vec<f64> =
        ds.declared_grid(JobKind::Oscillatory, |j| j.point.dphi).into_iter().filter(|d| *d > 0.0).collect();
    let extrapolate = |gm: f64| -> Vec<(u64, f64)> {
        seeds
            .iter()
            .filter_map(|&seed| {
                let (phi, y) = offset_points(ds, seed, w, gm, oscillatory::STORAGE_MODULUS, &positive);
                let f = derived::offset_fit(&phi, &y).ok()?;
                Some((seed, f.phi0))
            })
            .collect()
    };
    let phi0 = extrapolate(gm);
    let gap: Vec<f64> = phi0.iter().filter_map(|(seed, p0)| Some(ds.phi_j(*seed)? - p0)).collect();
    let st = Stats::of(&gap);
    rows.push(row(
        "A",
        &format!("φJ − φ0 of G' fitted on δφ > 0 only (ω = {}, γ = {})", g(w), g(gm)),
        "> 0: G' above jamming extrapolates to zero at φ0 < φJ (paper Fig 3, A3)".into(),
        (st.n > 0).then(|| (st.mean, st.se, format!("{} samples, {} δφ > 0 each", st.n, positive.len()))),
        Criterion::Positive,
    ));
    // φ0 decreases with γ: the smaller γ of the grid with fits against the chosen one
    let (used, censored) = offset_slice(ds, w, gm);
    let fits = |q: &str, gm: f64, used: &[f64]| -> Vec<(u64, derived::OffsetFit)> {
        seeds
            .iter()
            .filter_map(|&seed| {
                let (phi, y) = offset_points(ds, seed, w, gm, q, used);
                Some((seed, derived::offset_fit(&phi, &y).ok()?))
            })
            .collect()
    };
    let chosen = fits(oscillatory::STORAGE_MODULUS, gm, &used);
    let smaller = gammas.iter().copied().filter(|x| *x < gm).rev().find_map(|x| {
        let (u, _) = offset_slice(ds, w, x);
        let f = fits(oscillatory::STORAGE_MODULUS, x, &u);
        (!f.is_empty()).then_some((x, f))
    });
    let d: Vec<f64> = smaller
        .as_ref()
        .map(|(_, lo)| {
            chosen.iter().filter_map(|(seed, f)| Some(lo.iter().find(|x| x.0 == *seed)?.1.phi0 - f.phi0)).collect()
        })
        .unwrap_or_default();
    let st = Stats::of(&d);
    rows.push(row(
        "A",
        "φ0 of G' at the smaller γ minus φ0 at the chosen γ",
        "> 0: φ0 decreases with γ (paper Fig 3)".into(),
        match &smaller {
            Some((x, _)) if st.n > 0 => Some((st.mean, st.se, format!("γ = {} vs {}, {} samples", g(*x), g(gm), st.n))),
            _ if gammas.iter().any(|x| *x < gm) => Some((f64::NAN, f64::NAN, "no fit of φ0 at a smaller γ".into())),
            _ => Some((f64::NAN, f64::NAN, "one γ in the grid".into())),
        },
        Criterion::Positive,
    ));
    let c = if check { offset_recovery(&used) } else { Check::Unchecked };
    let window: Vec<String> = used.iter().map(|d| g(*d)).collect();
    for (q, name, reference) in [(oscillatory::STORAGE_MODULUS, "G'", 1.2), (oscillatory::LOSS_MODULUS, "G''", 2.0)] {
        let per = fits(q, gm, &used);
        let st = Stats::of(&per.iter().map(|f| f.1.beta).collect::<Vec<_>>());
        let detail = format!("δφ ∈ {{{}}}, {censored}", window.join(", "));
        rows.push(
            compare(
                "A",
                &format!("{name} ∝ (φ − φ0)^β (ω = {}, γ = {}): β", g(w), g(gm)),
                reference,
                "paper Fig A3",
                Some(if st.n > 0 {
                    (st.mean, st.se, format!("{} samples, {detail}", st.n))
                } else {
                    (f64::NAN, f64::NAN, format!("no seed has a fit over {detail}"))
                }),
            )
            .checked(c.clone()),
        );
    }
    rows
}

/// The λ window of the spectrum exponents, the same at every N and for every resample: from
/// 10 λ_min of the smallest validation campaign (N = 256, λ_min ≈ 3.6·10⁻⁵) over two decades.
pub const SPECTRUM_WINDOW: (f64, f64) = (4e-4, 4e-2);

/// Appendix B: ρ(λ), A(λ), B(λ) exponents at the smallest γ; harmonic vs simulated ΔG(t), and
/// the step's β_G against the same samples' harmonic ΔG(t) (`steps`: the step exponents).
fn modes_rows(ds: &Dataset, steps: &[Fit]) -> Vec<Row> {
    let mut rows = Vec::new();
    let dphi = closest(&ds.declared_grid(JobKind::Modes, |j| j.point.dphi), 1e-4);
    let gammas = ds.declared_grid(JobKind::Modes, |j| j.point.gamma);
    let (g_lo, g_hi) = (gammas.first().copied(), gammas.last().copied());
    if dphi.is_none() || g_lo.is_none() {
        return rows; // the campaign's grid has no modes
    }
    // ρ(λ), A(λ), B(λ) of the ensemble on common zero-filled bins, fitted over a λ window
    // fixed across N and seeds ([`SPECTRUM_WINDOW`]); B(λ) = A(λ)/λ mode by mode, so its
    // slope is A's minus 1 and it is shown in A's row, not as a row of its own
    let point = SliceKey::new(Modes::NAME, GridPoint { dphi, gamma: g_lo, ..GridPoint::default() });
    let spectra = derived::ensemble_spectra(ds, &point);
    let slope = |pick: fn(&crate::protocol::modes::EnsembleSpectra) -> &crate::protocol::modes::Binned| -> Option<(f64, f64, String, usize)> {
        let e = spectra.as_ref()?;
        let b = pick(e);
        let (lo, hi) = SPECTRUM_WINDOW;
        if 10.0 * e.lambda_min > lo {
            return Some((f64::NAN, f64::NAN, format!("10 λ_min = {} lies above the window's start {}", g(10.0 * e.lambda_min), g(lo)), 0));
        }
        let f = fit_power_law(&b.centers, &b.values, lo, hi)?;
        Some((f.slope, f.slope_standard_error, format!("λ ∈ [{}, {}], {} bins, {} samples pooled, λ_min = {}", g(f.t_min), g(f.t_max), f.points, e.samples, g(e.lambda_min)), f.points))
    };
    let at = format!("δφ = {}, γ = {}", dphi.map(g).unwrap_or_default(), g_lo.map(g).unwrap_or_default());
    let rho = slope(|e| &e.eigenvalue_density);
    rows.push(compare(
        "B",
        &format!("ρ(λ) ∝ λ^a at small λ ({at}): a"),
        -0.5,
        "paper Fig B1",
        rho.map(|r| (r.0, r.1, r.2)),
    ));
    let b_slope = slope(|e| &e.b);
    rows.push(compare(
        "B",
        &format!("A(λ) ∝ λ^a, with B(λ) = A(λ)/λ ({at}): a"),
        0.0,
        "paper Fig B2a (flat), B2b (B ∝ λ^−1)",
        slope(|e| &e.a).map(|(v, se, d, _)| {
            let b = b_slope.as_ref().map(|b| format!("; B(λ) ∝ λ^{}", g(b.0))).unwrap_or_default();
            (v, se, format!("{d}{b}"))
        }),
    ));
    // harmonic prediction vs simulation: max relative deviation where ΔG_sim > 1 % of ΔG_sim(0)
    let deviation = |gamma: Option<f64>| -> Option<(f64, f64)> {
        let per: Vec<f64> = ds
            .usable(JobKind::Modes)
            .filter(|s| s.job().point.dphi == dphi && s.job().point.gamma == gamma)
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
    let step_beta = steps.iter().find(|f| {
        f.parameter == crate::protocol::step::names::BETA_G && f.slice.point.dphi == dphi && f.slice.point.gamma == g_lo
    });
    if let Some(f) = step_beta {
        let harmonic: Vec<aggregate::Curve> = ds
            .usable(JobKind::Modes)
            .filter(|s| s.job().point.dphi == dphi && s.job().point.gamma == g_lo)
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
    let gamma0 = ds.declared_grid(JobKind::Modes, |j| j.point.gamma).first().copied();
    let dphis: Vec<f64> = ds.declared_grid(JobKind::Modes, |j| j.point.dphi).into_iter().filter(|d| *d > 0.0).collect();
    let members = |d: f64| {
        ds.usable(JobKind::Modes).filter(move |s| s.job().point.dphi == Some(d) && s.job().point.gamma == gamma0)
    };
    let law = |pts: &[(f64, f64)], what: &str| -> Option<(f64, f64, String)> {
        let (x, y): (Vec<f64>, Vec<f64>) = pts.iter().copied().filter(|p| p.0 > 0.0 && p.1 > 0.0).unzip();
        if x.len() < 3 {
            return (!x.is_empty()).then(|| (f64::NAN, f64::NAN, format!("{} δφ with {what}, 3 needed", x.len())));
        }
        let f = fit_power_law(&x, &y, 0.0, f64::INFINITY)?;
        Some((f.slope, f.slope_standard_error, format!("{} δφ ∈ [{}, {}], {what}", f.points, g(f.t_min), g(f.t_max))))
    };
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
    // ω_s = (G_qs/A)² where A ω^½ overtakes the plateau: derived from the G_qs and A rows
    rows.push(
        compare(
            "A",
            "ω_s ∝ δφ^a (modes' G*(ω)): a",
            1.0,
            "paper below eqn 2",
            law(&onsets, "ω_s where G'(ω) = 2 G'(0)").map(|(a, se, detail)| {
                let at: Vec<String> = onsets.iter().map(|(d, w)| format!("{} at {}", g(*w), g(*d))).collect();
                (a, se, format!("{detail}: {}", at.join(", ")))
            }),
        )
        .derived("ω_s = (G_qs/A)²: the G_qs(γ → 0) and A rows")
        .across(Some(onsets.len())),
    );
    let top = onsets.iter().copied().max_by(|a, b| a.1.total_cmp(&b.1));
    // G'' ∝ ω: per seed over the ω grid below min(ω_s, λ_min)/10 (below both the onset and the
    // slowest mode), at the δφ with the largest ω_s
    let (below, check) = match top {
        Some((d, ws)) => {
            let per: Vec<(f64, f64)> = members(d)
                .filter_map(|s| {
                    let lambda_min = derived::active_modes(s).0.into_iter().fold(f64::INFINITY, f64::min);
                    let hi = ws.min(lambda_min) / 10.0;
                    if hi < 10.0 * omegas[0] {
                        return None;
                    }
                    let loss: Vec<f64> = derived::modes_complex_modulus(s, &omegas)?.into_iter().map(|p| p.1).collect();
                    let f = fit_power_law(&omegas, &loss, 0.0, hi * (1.0 + 1e-12))?;
                    (f.points >= 6).then_some((f.slope, lambda_min))
                })
                .collect();
            let lambda_min = members(d)
                .map(|s| derived::active_modes(s).0.into_iter().fold(f64::INFINITY, f64::min))
                .fold(f64::INFINITY, f64::min);
            let st = Stats::of(&per.iter().map(|p| p.0).collect::<Vec<_>>());
            let needs = format!("the modes' G*(ω) from ω ≤ min(ω_s, λ_min)/100 = {}", g(ws.min(lambda_min) / 100.0));
            if st.n == 0 {
                let why = format!(
                    "δφ = {}, ω_s = {}, λ_min = {}: min(ω_s, λ_min)/10 lies within a decade of the grid's lowest ω {}",
                    g(d),
                    g(ws),
                    g(lambda_min),
                    g(omegas[0])
                );
                (Some((f64::NAN, f64::NAN, why)), Check::NotTestable { error: None, needs })
            } else {
                // recovery: Maxwell modes ρ(λ) ∝ λ^−0.4 from λ_min, G'' = Σ ωλ/(λ² + ω²), slope 1
                let hi = ws.min(lambda_min) / 10.0;
                let p = 0.6;
                let (a0, b0) = (lambda_min.powf(p), 10f64.powf(p));
                let lambda: Vec<f64> =
                    (0..2000).map(|k| (a0 + (k as f64 + 0.5) / 2000.0 * (b0 - a0)).powf(1.0 / p)).collect();
                let synthetic: Vec<f64> =
                    omegas.iter().map(|w| lambda.iter().map(|l| w * l / (l * l + w * w)).sum()).collect();
                let error = fit_power_law(&omegas, &synthetic, 0.0, hi * (1.0 + 1e-12)).map(|f| f.slope - 1.0);
                let c = Check::from_errors(&[error], "Maxwell modes ρ ∝ λ^−0.4 from λ_min", &needs);
                (Some((st.mean, st.se, format!("δφ = {}, ω ≤ min(ω_s, λ_min)/10 per seed, {} seeds", g(d), st.n))), c)
            }
        }
        None => (None, Check::Unchecked),
    };
    rows.push(compare("A", "G''(ω) ∝ ω^a below ω_s (modes' G*(ω)): a", 1.0, "paper, Fig A1a", below).checked(check));
    // oscillatory runs below ω_s at that δφ (smallest γ), against the same seed's modes
    let osc_gamma = ds.declared_grid(JobKind::Oscillatory, |j| j.point.gamma).first().copied();
    let ratios: Vec<f64> = top
        .map(|(d, ws)| {
            ds.usable(JobKind::Oscillatory)
                .filter(|s| {
                    s.job().point.dphi == Some(d)
                        && s.job().point.gamma == osc_gamma
                        && s.job().point.omega.is_some_and(|w| w < ws)
                })
                .filter_map(|s| {
                    let w = s.job().point.omega?;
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
    let step_dphis = ds.declared_grid(JobKind::Step, |j| j.point.dphi);
    let common_dphis: Vec<f64> = ds
        .declared_grid(JobKind::Oscillatory, |j| j.point.dphi)
        .into_iter()
        .filter(|x| step_dphis.contains(x))
        .collect();
    let dphi = closest(&common_dphis, 1e-4);
    let omega = closest(&ds.declared_grid(JobKind::Oscillatory, |j| j.point.omega), 1e-2);
    let step_gammas = ds.declared_grid(JobKind::Step, |j| j.point.gamma);
    let common: Vec<f64> = ds
        .declared_grid(JobKind::Oscillatory, |j| j.point.gamma)
        .into_iter()
        .filter(|x| step_gammas.contains(x))
        .collect();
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
            .filter(|s| s.slice.point.dphi == dphi && s.slice.point.omega == omega && s.slice.point.gamma == gamma)
            .filter_map(|s| {
                let Outcome::Value(sim) = s.outcome else { return None };
                let step = ds.find(JobKind::Step, s.seed, GridPoint { dphi, gamma, ..GridPoint::default() })?;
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
    let curves = derived::curves(ds);
    let mut rows = table(ds, &curves);
    // the resamples hold the full sample's step windows fixed: the spread is the data's, not
    // that of a window moving between resamples
    let windows = derived::windows_of(&derived::step_exponents(ds, &curves));
    let values = |d: &Dataset| -> Vec<(String, f64)> {
        let curves = derived::curves(d);
        build(d, &curves, false, Some(&windows)).into_iter().filter_map(|r| Some((r.key(), r.value?))).collect()
    };
    let boot = bootstrap_dataset(ds, values, b);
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
    /// The criterion with the floor of the row at the largest N that measured it.
    pub criterion: String,
    /// `|Δ|/SE` at that N.
    pub distance: Option<f64>,
    /// The synthetic recovery of its estimator on that N's grid.
    pub check: String,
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
            let last =
                measured.last().copied().or_else(|| per_n.iter().rev().find_map(|p| p.1.as_ref())).unwrap_or(&any);
            let verdict = measured.last().map(|r| r.verdict).unwrap_or(last.verdict);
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
                criterion: last.criterion_text(),
                distance: measured.last().and_then(|r| r.distance()),
                check: last.check.describe(),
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
    s.push_str(" trend in N | criterion | \\|Δ\\|/SE | estimator on synthetic data | agrees at the largest N? |\n|---|---|---|");
    for _ in &sizes {
        s.push_str("---|");
    }
    s.push_str("---|---|---|---|---|\n");
    for r in rows {
        s.push_str(&format!("| {} | {} | {} |", r.section, cell(&r.quantity), cell(&r.reference)));
        for (_, row) in &r.per_n {
            s.push_str(&format!(" {} |", row.as_ref().map(|x| cell(&x.ours())).unwrap_or_else(|| "—".into())));
        }
        let trend = r.trend.map(|(d, se, a, b)| format!("N {a} → {b}: {}", pm(d, se))).unwrap_or_else(|| "—".into());
        let z = r.distance.map(|z| format!("{z:.1}")).unwrap_or_else(|| "—".into());
        s.push_str(&format!(
            " {} | {} | {z} | {} | {} |\n",
            cell(&trend),
            cell(&r.criterion),
            cell(&r.check),
            r.verdict.as_str()
        ));
    }
    s
}

/// The table as Markdown.
pub fn markdown(rows: &[Row]) -> String {
    let mut s = String::from("| § | quantity | paper or literature (source) | ours ± SE [68 %] | criterion | \\|Δ\\|/SE | estimator on synthetic data | agrees? |\n|---|---|---|---|---|---|---|---|\n");
    let cell = |x: &str| x.replace('|', "\\|");
    for r in rows {
        let z = r.distance().map(|z| format!("{z:.1}")).unwrap_or_else(|| "—".into());
        s.push_str(&format!(
            "| {} | {} | {} | {} | {} | {z} | {} | {} |\n",
            r.section,
            cell(&r.quantity),
            cell(&r.reference),
            cell(&r.ours()),
            cell(&r.criterion_text()),
            cell(&r.check.describe()),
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
    fn the_criterion_says_how_close_and_what_carried_it() {
        let checked = |v: f64, se: f64, floor: f64| {
            compare("II", "a", 0.5, "src", Some((v, se, String::new())))
                .checked(Check::Recovered { error: floor, on: "test".into() })
        };
        let r = checked(0.58, 0.05, 0.01);
        assert_eq!(r.verdict, Verdict::Agrees, "within 2 SE");
        assert!((r.distance().unwrap() - 1.6).abs() < 1e-9, "{r:?}");
        let r = checked(0.58, 0.01, 0.09);
        assert_eq!(r.verdict, Verdict::AgreesByFloor, "8 SE, inside the measured floor");
        assert_eq!(r.criterion_text(), "|Δ| ≤ max(2 SE, floor 0.090)");
        assert_eq!(checked(0.58, 0.01, 0.02).verdict, Verdict::Disagrees, "8 SE, outside the floor");
        // a missing or non-finite SE fails the row
        assert_eq!(checked(0.5, f64::NAN, 0.02).verdict, Verdict::Disagrees);
        assert_eq!(checked(0.5, f64::INFINITY, 0.02).verdict, Verdict::Disagrees);
        // fewer than 5 points: indicative; an unchecked estimator: shown, not counted
        assert_eq!(checked(0.5, 0.01, 0.0).across(Some(3)).verdict, Verdict::Indicative);
        let r = compare("II", "a", 0.5, "src", Some((0.9, 0.01, String::new())));
        assert_eq!(r.verdict, Verdict::Unchecked { holds: false });
        // an estimator that cannot recover a known value on the grid: not testable, measured or not
        let nt = Check::NotTestable { error: Some(0.12), needs: "a finer grid".into() };
        assert_eq!(checked(0.5, 0.01, 0.0).checked(nt.clone()).verdict, Verdict::NotTestable);
        assert_eq!(compare("II", "a", 0.5, "src", None).checked(nt).verdict, Verdict::NotTestable);
        assert_eq!(compare("II", "a", 0.5, "src", None).verdict, Verdict::NotMeasured);
        assert_eq!(checked(0.5, 0.01, 0.0).derived("b").verdict, Verdict::Derived);
        let md = markdown(&[checked(0.58, 0.01, 0.09)]);
        assert!(md.contains("| 0.580 ± 0.010 | \\|Δ\\| ≤ max(2 SE, floor 0.090) | 8.0 | recovered within 0.090 (test) | yes, only by the floor |"), "{md}");
    }

    #[test]
    fn rows_are_labelled_by_the_declared_grid_and_a_grid_without_a_protocol_has_none_of_its_rows() {
        use crate::engine::store::JobRecord;
        // a campaign whose step jobs have not run yet and which has no oscillatory grid
        let job = |gamma: f64| JobRecord {
            kind: JobKind::Step,
            seed: 1,
            point: GridPoint { dphi: Some(1e-4), gamma: Some(gamma), ..GridPoint::default() },
            state: crate::engine::store::JobState::Pending,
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
