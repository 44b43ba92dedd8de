//! The paper's figures as data (issue 8): [`figure`] turns a [`Dataset`] into a [`Figure`] —
//! panels of series (mean ± one standard error over seeds), reference power laws at the
//! paper's exponents (dashed, anchored on the data they annotate), horizontal and vertical
//! guides — which `jamrheo plot` draws (SVG, PNG). Pure functions; no drawing here.
//!
//! | id | paper | content |
//! |---|---|---|
//! | 1 | Fig 1 | ΔG'(ω, γ) vs γ per (δφ, ω); ΔG'/ω^½ vs γ/δφ (slope −½) |
//! | 2 | Fig 2 | ΔG'_sim, G_qs, ΔG'_FT, G(t=0) vs γ normalised at γ → 0, γ_s of G_qs |
//! | 3 | Fig 3 | ΔG'(ω, γ) over the φ–γ plane (map), φJ and γ_s(φ) |
//! | 4 | Fig 4 | G, E, F, δr and f_G, f_E vs t at the smallest γ, per δφ (t^−½, t^−¾, t^¼) |
//! | 5 | Fig 5 | G, E/γ², F/γ, δr/γ and f_G, f_E vs t per γ at one δφ |
//! | 6 | Fig 6 | β_E, β_F vs γ (½, ¾ solid; 0.84, 0.92 dotted) |
//! | 7 | Fig 7 | ΔG(t), ΔE(t)/γ²: simulation (dots) and harmonic approximation (lines) |
//! | a1a | Fig A1a | G'(ω), G''(ω) at the smallest γ per δφ (ω^½, ω); G*/δφ^½ vs ω/δφ |
//! | a1b | Fig A1b | G_qs/δφ^½ vs γ/δφ (γ^−½); raw G_qs(γ) |
//! | a2 | Fig A2 | G''(ω, γ) vs γ; G''/ω^½ vs γ/δφ |
//! | a3 | Fig A3 | G', G'' vs φ − φ0 per sample (β = 1.2, 2) |
//! | b1 | Fig B1 | ρ(λ) per γ (λ^−½); D(Ω) |
//! | b2 | Fig B2 | A(λ)/γ, B(λ)/γ² per γ (λ^−1) |
//!
//! Figures that show one slice of a campaign take the grid value closest (in log) to the
//! paper's — δφ = 10⁻⁴, ω = 10⁻², γ = 10⁻² for Fig A3 — unless [`Selection`] names another.

use super::aggregate::{self, GridPoint, Stats};
use super::dataset::{closest, Dataset};
use super::derived::{self, CurveAggregate};
use crate::engine::graph::JobKind;

/// The figures, in the paper's order.
pub const FIGURES: [&str; 13] = ["1", "2", "3", "4", "5", "6", "7", "a1a", "a1b", "a2", "a3", "b1", "b2"];

/// Marker of a series.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Marker {
    Filled,
    Open,
    /// A line only (the harmonic approximation of Fig 7).
    None,
}

/// A data series: points `(x, y, standard error)`.
#[derive(Clone, Debug, PartialEq)]
pub struct Series {
    pub label: String,
    pub points: Vec<(f64, f64, f64)>,
    pub marker: Marker,
    /// Colour index (series of one grid point share it).
    pub colour: usize,
}

/// Line style of a guide.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Style {
    Solid,
    Dashed,
    Dotted,
}

/// A guide line.
#[derive(Clone, Debug, PartialEq)]
pub enum Guide {
    /// A reference power law through the given points.
    Curve { label: String, points: Vec<(f64, f64)>, style: Style },
    Horizontal { label: String, y: f64, style: Style },
    Vertical { label: String, x: f64, style: Style },
}

/// One panel.
#[derive(Clone, Debug, PartialEq)]
pub struct Panel {
    pub title: String,
    pub x_label: String,
    pub y_label: String,
    pub x_log: bool,
    pub y_log: bool,
    pub series: Vec<Series>,
    pub guides: Vec<Guide>,
    /// A map panel (Fig 3): points `(x, y, value)` coloured by `value` (log scale).
    pub map: Vec<(f64, f64, f64)>,
}

impl Panel {
    fn new(title: &str, x: &str, y: &str) -> Self {
        Self {
            title: title.into(),
            x_label: x.into(),
            y_label: y.into(),
            x_log: true,
            y_log: true,
            series: Vec::new(),
            guides: Vec::new(),
            map: Vec::new(),
        }
    }
    fn linear_y(mut self) -> Self {
        self.y_log = false;
        self
    }
    fn with(mut self, series: Vec<Series>) -> Self {
        self.series = series;
        self
    }
    /// Adds the reference `y ∝ x^slope` anchored on all drawable points (least squares in
    /// log-log with the slope fixed), spanning their x range.
    fn reference(mut self, label: &str, slope: f64, style: Style) -> Self {
        if let Some(points) = anchored(&self.series, slope, |_| true) {
            self.guides.push(Guide::Curve { label: label.into(), points, style });
        }
        self
    }
    /// As [`Panel::reference`], anchored on the points with `x` in `[lo, hi]`.
    fn reference_within(mut self, label: &str, slope: f64, lo: f64, hi: f64) -> Self {
        if let Some(points) = anchored(&self.series, slope, |x| x >= lo && x <= hi) {
            self.guides.push(Guide::Curve { label: label.into(), points, style: Style::Dashed });
        }
        self
    }
    /// The number of points drawn as markers (positive coordinates on log axes).
    pub fn markers(&self) -> usize {
        let drawn = |p: &(f64, f64, f64)| p.0.is_finite() && p.1.is_finite() && (!self.x_log || p.0 > 0.0) && (!self.y_log || p.1 > 0.0);
        self.series.iter().filter(|s| s.marker != Marker::None).map(|s| s.points.iter().filter(|p| drawn(p)).count()).sum::<usize>()
            + self.map.iter().filter(|p| drawn(p) && p.2 > 0.0).count()
    }
}

/// `c x^slope` through the median (in x) of the selected positive points of `series`, over
/// their x range: the line touches the data in the middle of the window it annotates, as the
/// paper's guides do, instead of being pulled off by the cut-offs at the window's ends.
fn anchored(series: &[Series], slope: f64, keep: impl Fn(f64) -> bool) -> Option<Vec<(f64, f64)>> {
    let mut pts: Vec<(f64, f64)> =
        series.iter().flat_map(|s| s.points.iter()).filter(|p| p.0 > 0.0 && p.1 > 0.0 && keep(p.0)).map(|p| (p.0, p.1)).collect();
    if pts.is_empty() {
        return None;
    }
    pts.sort_by(|a, b| a.0.total_cmp(&b.0));
    let (xm, ym) = pts[pts.len() / 2];
    let c = ym / xm.powf(slope);
    let (lo, hi) = (pts[0].0, pts[pts.len() - 1].0);
    let n = 24;
    Some((0..=n).map(|i| lo * (hi / lo).powf(i as f64 / n as f64)).map(|x| (x, c * x.powf(slope))).collect())
}

/// A figure: a title and its panels on a `rows × columns` grid.
#[derive(Clone, Debug, PartialEq)]
pub struct Figure {
    pub id: &'static str,
    pub title: String,
    pub rows: usize,
    pub columns: usize,
    pub panels: Vec<Panel>,
}

impl Figure {
    /// The number of data points drawn as markers.
    pub fn markers(&self) -> usize {
        self.panels.iter().map(Panel::markers).sum()
    }
}

/// Slices chosen by the user (`jamrheo plot --dphi --omega --gamma`); `None`: the paper's.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Selection {
    pub dphi: Option<f64>,
    pub omega: Option<f64>,
    pub gamma: Option<f64>,
}

/// Failures of [`figure`].
#[derive(Debug, thiserror::Error)]
pub enum FigureError {
    #[error("unknown figure {0:?}; the figures are: {list}", list = FIGURES.join(", "))]
    Unknown(String),
}

fn fmt(v: f64) -> String {
    let s = format!("{v:.0e}");
    if s.parse::<f64>().ok().is_some_and(|r| ((r - v) / v).abs() < 1e-9) {
        s
    } else {
        format!("{v:.1e}")
    }
}

fn label(p: &GridPoint) -> String {
    let mut v = Vec::new();
    for (name, x) in [("δφ", p.dphi), ("ω", p.omega), ("γ", p.gamma)] {
        if let Some(x) = x {
            v.push(format!("{name}={}", fmt(x)));
        }
    }
    v.join(" ")
}

/// The averaged curves of `y_name` for the grid points accepted by `keep`, one series each,
/// `y` (and its SE) multiplied by `scale(point)`.
fn curve_series(
    curves: &[CurveAggregate],
    y_name: &str,
    keep: impl Fn(&GridPoint) -> bool,
    scale: impl Fn(&GridPoint) -> f64,
    marker: Marker,
) -> Vec<Series> {
    scaled_curve_series(curves, y_name, keep, |_| 1.0, scale, marker)
}

/// As [`curve_series`], `x` also multiplied by `x_scale(point)` (the collapses).
fn scaled_curve_series(
    curves: &[CurveAggregate],
    y_name: &str,
    keep: impl Fn(&GridPoint) -> bool,
    x_scale: impl Fn(&GridPoint) -> f64,
    scale: impl Fn(&GridPoint) -> f64,
    marker: Marker,
) -> Vec<Series> {
    curves
        .iter()
        .filter(|c| c.y_name == y_name && keep(&c.point))
        .enumerate()
        .map(|(i, c)| {
            let (fx, f) = (x_scale(&c.point), scale(&c.point));
            Series {
                label: label(&c.point),
                points: c.curve.x.iter().zip(&c.curve.stats).map(|(x, s)| (*x * fx, s.mean * f, s.se * f.abs())).collect(),
                marker,
                colour: i,
            }
        })
        .collect()
}

/// Aggregates grouped into series by `series_key` (the point without the coordinate on x),
/// x from `x_of`, values scaled by `scale`.
fn grouped(
    aggs: &[aggregate::Aggregate],
    series_key: impl Fn(&GridPoint) -> GridPoint,
    x_of: impl Fn(&GridPoint) -> Option<f64>,
    scale: impl Fn(&GridPoint) -> f64,
    marker: Marker,
) -> Vec<Series> {
    let mut out: Vec<(GridPoint, Series)> = Vec::new();
    for a in aggs.iter().filter(|a| a.stats.n > 0) {
        let Some(x) = x_of(&a.point) else { continue };
        let key = series_key(&a.point);
        let f = scale(&a.point);
        let p = (x, a.stats.mean * f, a.stats.se * f.abs());
        match out.iter_mut().find(|s| s.0 == key) {
            Some(s) => s.1.points.push(p),
            None => {
                let colour = out.len();
                out.push((key.clone(), Series { label: label(&key), points: vec![p], marker, colour }))
            }
        }
    }
    out.into_iter().map(|(_, mut s)| {
        s.points.sort_by(|a, b| a.0.total_cmp(&b.0));
        s
    }).collect()
}

/// A grid-point predicate and a per-point factor (Figs 4, 5).
type Keep = Box<dyn Fn(&GridPoint) -> bool>;
type Scale = fn(&GridPoint) -> f64;

fn without_gamma(p: &GridPoint) -> GridPoint {
    GridPoint { gamma: None, ..p.clone() }
}
fn without_omega(p: &GridPoint) -> GridPoint {
    GridPoint { omega: None, ..p.clone() }
}
fn positive_dphi(p: &GridPoint) -> bool {
    p.dphi.is_some_and(|d| d > 0.0)
}

/// `figure` of the campaign in `ds`, whose averaged curves are `curves` ([`derived::curves`],
/// computed once by a caller that draws several figures).
pub fn figure(id: &str, ds: &Dataset, curves: &[CurveAggregate], sel: Selection) -> Result<Figure, FigureError> {
    let id = FIGURES.iter().find(|f| f.eq_ignore_ascii_case(id)).ok_or_else(|| FigureError::Unknown(id.to_string()))?;
    let pick = |kind: JobKind, coordinate: fn(&crate::engine::store::JobRecord) -> Option<f64>, chosen: Option<f64>, paper: f64| {
        chosen.or_else(|| closest(&ds.grid(kind, coordinate), paper))
    };
    let sqrt_w = |p: &GridPoint| p.omega.map(|w| 1.0 / w.sqrt()).unwrap_or(f64::NAN);
    let (title, rows, columns, panels) = match *id {
        "1" | "a2" => {
            let (samples, name, sym) = if *id == "1" {
                (derived::delta_storage_samples(ds), "ΔG'", "Fig 1")
            } else {
                (aggregate::scalar_samples(&ds.of(JobKind::Oscillatory).map(|s| s.job().clone()).collect::<Vec<_>>(), "loss_modulus"), "G''", "Fig A2")
            };
            let aggs = aggregate::aggregate(&samples);
            let above: Vec<aggregate::Aggregate> = aggs.into_iter().filter(|a| positive_dphi(&a.point)).collect();
            let raw = grouped(&above, without_gamma, |p| p.gamma, |_| 1.0, Marker::Filled);
            let scaled = grouped(&above, without_gamma, |p| Some(p.gamma? / p.dphi?), sqrt_w, Marker::Filled);
            (
                format!("{sym}: {name}(ω, γ) above jamming"),
                1,
                2,
                vec![
                    Panel::new(&format!("(a) {name}(ω, γ)"), "γ", name).with(raw),
                    Panel::new(&format!("(b) {name}/ω^½ vs γ/δφ"), "γ/δφ", &format!("{name}/ω^½")).with(scaled).reference_within(
                        "∝ (γ/δφ)^-½",
                        -0.5,
                        1.0,
                        f64::INFINITY,
                    ),
                ],
            )
        }
        "2" => {
            let dphi = pick(JobKind::Oscillatory, |j| j.dphi, sel.dphi, 1e-4).or_else(|| pick(JobKind::Step, |j| j.dphi, sel.dphi, 1e-4));
            let omega = pick(JobKind::Oscillatory, |j| j.omega, sel.omega, 1e-2).unwrap_or(1e-2);
            let at = |p: &GridPoint| p.dphi == dphi;
            let normalised = |label: &str, mut pts: Vec<(f64, f64, f64)>, marker: Marker, colour: usize| {
                pts.sort_by(|a, b| a.0.total_cmp(&b.0));
                let first = pts.iter().find(|p| p.1 > 0.0).map(|p| p.1).unwrap_or(f64::NAN);
                Series { label: label.into(), points: pts.into_iter().map(|(x, y, e)| (x, y / first, e / first)).collect(), marker, colour }
            };
            let sim: Vec<(f64, f64, f64)> = aggregate::aggregate(&derived::delta_storage_samples(ds))
                .into_iter()
                .filter(|a| at(&a.point) && a.point.omega == Some(omega) && a.stats.n > 0)
                .filter_map(|a| Some((a.point.gamma?, a.stats.mean, a.stats.se)))
                .collect();
            let qs: Vec<(f64, f64, f64)> = curves
                .iter()
                .filter(|c| c.point.protocol == "aqs" && c.y_name == "g_qs" && at(&c.point))
                .flat_map(|c| c.curve.x.iter().zip(&c.curve.stats).map(|(x, s)| (*x, s.mean, s.se)).collect::<Vec<_>>())
                .collect();
            let step_points = |value: &dyn Fn(&super::dataset::Sample) -> Option<f64>| -> Vec<(f64, f64, f64)> {
                ds.grid(JobKind::Step, |j| j.gamma)
                    .into_iter()
                    .filter_map(|g| {
                        let v: Vec<f64> = ds.usable(JobKind::Step).filter(|s| s.job().gamma == Some(g) && s.job().dphi == dphi).filter_map(value).collect();
                        let st = Stats::of(&v);
                        (st.n > 0).then_some((g, st.mean, st.se))
                    })
                    .collect()
            };
            let ft = step_points(&|s| derived::fourier_delta_modulus(s, omega).map(|v| v.0));
            let g0 = step_points(&|s| s.number("g_0").or_else(|| s.series("g_t").first().copied()));
            let onset = derived::onset_strains(ds, &curves).into_iter().find(|f| f.quantity == "g_qs" && f.point.dphi == dphi);
            let mut p = Panel::new(
                &format!("δφ={}, ω={}: moduli / their γ → 0 values", dphi.map(fmt).unwrap_or_default(), fmt(omega)),
                "γ",
                "normalised modulus",
            )
            .with(vec![
                normalised("ΔG'_sim(ω, γ)", sim, Marker::Filled, 1),
                normalised("G_qs(γ)", qs, Marker::Filled, 5),
                normalised("ΔG'_FT(ω, γ)", ft, Marker::Open, 0),
                normalised("G(t=0)", g0, Marker::None, 2),
            ]);
            if let Some(f) = onset {
                p.guides.push(Guide::Vertical { label: format!("γ_s(G_qs)={}", fmt(f.value)), x: f.value, style: Style::Solid });
            }
            ("Fig 2: softening of the moduli".into(), 1, 1, vec![p])
        }
        "3" => {
            let omega = pick(JobKind::Oscillatory, |j| j.omega, sel.omega, 1e-2);
            let aggs = aggregate::aggregate(&derived::delta_storage_samples(ds));
            let phi_of = |dphi: f64| {
                let v: Vec<f64> = ds.of(JobKind::Packing).filter(|s| s.job().dphi == Some(dphi)).filter_map(|s| ds.phi(s.job().seed, dphi)).collect();
                Stats::of(&v).mean
            };
            let mut p = Panel::new(&format!("ΔG'(ω={}, γ) over (⟨φ⟩, γ)", omega.map(fmt).unwrap_or_default()), "⟨φ⟩", "γ");
            p.x_log = false;
            p.map = aggs
                .iter()
                .filter(|a| a.point.omega == omega && a.stats.n > 0)
                .filter_map(|a| Some((phi_of(a.point.dphi?), a.point.gamma?, a.stats.mean)))
                .collect();
            let phi_j = Stats::of(&ds.usable(JobKind::Prepare).filter_map(|s| s.number("phi_j")).collect::<Vec<_>>()).mean;
            if phi_j.is_finite() {
                p.guides.push(Guide::Vertical { label: format!("⟨φJ⟩={phi_j:.4}"), x: phi_j, style: Style::Solid });
            }
            let onsets: Vec<(f64, f64, f64)> = derived::onset_strains(ds, &curves)
                .into_iter()
                .filter(|f| f.quantity == "g_qs")
                .filter_map(|f| Some((phi_of(f.point.dphi?), f.value, f.se)))
                .filter(|p| p.0.is_finite())
                .collect();
            p.series.push(Series { label: "γ_s (G_qs)".into(), points: onsets, marker: Marker::Open, colour: 1 });
            ("Fig 3: the φ–γ map of ΔG'".into(), 1, 1, vec![p])
        }
        "4" | "5" => {
            let (keep, scale_e, scale_f, title): (Keep, Scale, Scale, String) = if *id == "4" {
                let gamma = ds.grid(JobKind::Step, |j| j.gamma).first().copied();
                (
                    Box::new(move |p: &GridPoint| p.protocol == "step" && p.gamma == gamma),
                    |_| 1.0,
                    |_| 1.0,
                    format!("Fig 4: linear relaxation at γ={}", gamma.map(fmt).unwrap_or_default()),
                )
            } else {
                let dphi = pick(JobKind::Step, |j| j.dphi, sel.dphi, 1e-4);
                (
                    Box::new(move |p: &GridPoint| p.protocol == "step" && p.dphi == dphi),
                    |p| p.gamma.map(|g| 1.0 / (g * g)).unwrap_or(1.0),
                    |p| p.gamma.map(|g| 1.0 / g).unwrap_or(1.0),
                    format!("Fig 5: relaxation at δφ={} for several γ", dphi.map(fmt).unwrap_or_default()),
                )
            };
            let (e, f, r) = if *id == "4" { ("E(t)", "F(t)", "δr(t)") } else { ("E(t)/γ²", "F(t)/γ", "δr(t)/γ") };
            (
                title,
                2,
                3,
                vec![
                    Panel::new("(a) G(t)", "t", "G(t)").with(curve_series(&curves, "g_t", &keep, |_| 1.0, Marker::Filled)),
                    Panel::new("(b) E(t)", "t", e).with(curve_series(&curves, "energy_t", &keep, scale_e, Marker::Filled)),
                    Panel::new("(c) F(t)", "t", f).with(curve_series(&curves, "force_t", &keep, scale_f, Marker::Filled)).reference(
                        "t^-¾",
                        -0.75,
                        Style::Dashed,
                    ),
                    Panel::new("(d) δr(t)", "t", r).with(curve_series(&curves, "dr_t", &keep, scale_f, Marker::Filled)).reference_within(
                        "t^¼",
                        0.25,
                        1.0,
                        f64::INFINITY,
                    ),
                    Panel::new("(a, inset) f_G(t)", "t", "f_G").with(curve_series(&curves, "f_g_t", &keep, |_| 1.0, Marker::Filled)).reference_within(
                        "t^-½",
                        -0.5,
                        1.0,
                        f64::INFINITY,
                    ),
                    Panel::new("(b, inset) f_E(t)", "t", "f_E").with(curve_series(&curves, "f_energy_t", &keep, |_| 1.0, Marker::Filled)).reference_within(
                        "t^-½",
                        -0.5,
                        1.0,
                        f64::INFINITY,
                    ),
                ],
            )
        }
        "6" => {
            let dphi = pick(JobKind::Step, |j| j.dphi, sel.dphi, 1e-4);
            let fits = derived::step_exponents(ds, &curves);
            let series = |name: &str, lab: &str, marker, colour| Series {
                label: lab.into(),
                points: {
                    let mut v: Vec<(f64, f64, f64)> = fits
                        .iter()
                        .filter(|f| f.parameter == name && f.point.dphi == dphi)
                        .filter_map(|f| {
                            let (m, e) = if f.per_sample.n >= 2 { (f.per_sample.mean, f.per_sample.se) } else { (f.value, f.se) };
                            Some((f.point.gamma?, m, e))
                        })
                        .collect();
                    v.sort_by(|a, b| a.0.total_cmp(&b.0));
                    v
                },
                marker,
                colour,
            };
            let mut p = Panel::new(&format!("δφ={}: relaxation exponents", dphi.map(fmt).unwrap_or_default()), "γ", "β").linear_y();
            p.series = vec![series("beta_e", "β_E", Marker::Filled, 1), series("beta_f", "β_F", Marker::Open, 0)];
            p.guides = vec![
                Guide::Horizontal { label: "β_E = ½ (linear)".into(), y: 0.5, style: Style::Solid },
                Guide::Horizontal { label: "β_F = ¾ (linear)".into(), y: 0.75, style: Style::Solid },
                Guide::Horizontal { label: "β_E = 0.84 (T = ∞ quench)".into(), y: 0.84, style: Style::Dotted },
                Guide::Horizontal { label: "β_F = 0.92 (T = ∞ quench)".into(), y: 0.92, style: Style::Dotted },
            ];
            ("Fig 6: β_E and β_F versus γ".into(), 1, 1, vec![p])
        }
        "7" => {
            let dphi = pick(JobKind::Modes, |j| j.dphi, sel.dphi, 1e-4);
            let keep = |p: &GridPoint| p.protocol == "modes" && p.dphi == dphi;
            let inv_g2 = |p: &GridPoint| p.gamma.map(|g| 1.0 / (g * g)).unwrap_or(1.0);
            let pair = |sim: &str, harm: &str, scale: &dyn Fn(&GridPoint) -> f64| {
                let mut v = curve_series(&curves, sim, keep, scale, Marker::Filled);
                for s in curve_series(&curves, harm, keep, scale, Marker::None) {
                    v.push(Series { label: format!("{} harmonic", s.label), ..s });
                }
                v
            };
            (
                format!("Fig 7: simulation vs harmonic approximation, δφ={}", dphi.map(fmt).unwrap_or_default()),
                1,
                2,
                vec![
                    Panel::new("(a) ΔG(t)", "t", "ΔG(t)").with(pair("dg_simulated", "dg_harmonic", &|_| 1.0)).reference("t^-½", -0.5, Style::Dotted),
                    Panel::new("(b) ΔE(t)/γ²", "t", "ΔE(t)/γ²").with(pair("de_simulated", "de_harmonic", &inv_g2)),
                ],
            )
        }
        "a1a" => {
            let gamma = ds.grid(JobKind::Oscillatory, |j| j.gamma).first().copied();
            let osc: Vec<_> = ds.of(JobKind::Oscillatory).map(|s| s.job().clone()).filter(|j| j.gamma == gamma).collect();
            let g1 = aggregate::aggregate(&aggregate::scalar_samples(&osc, "storage_modulus"));
            let g2 = aggregate::aggregate(&aggregate::scalar_samples(&osc, "loss_modulus"));
            let (g1, g2): (Vec<_>, Vec<_>) = (
                g1.into_iter().filter(|a| positive_dphi(&a.point)).collect(),
                g2.into_iter().filter(|a| positive_dphi(&a.point)).collect(),
            );
            let both = |x_of: &dyn Fn(&GridPoint) -> Option<f64>, scale: &dyn Fn(&GridPoint) -> f64| {
                let mut v: Vec<Series> = grouped(&g1, without_omega, x_of, scale, Marker::Filled)
                    .into_iter()
                    .map(|s| Series { label: format!("G' {}", s.label), ..s })
                    .collect();
                v.extend(grouped(&g2, without_omega, x_of, scale, Marker::Open).into_iter().map(|s| Series { label: format!("G'' {}", s.label), ..s }));
                v
            };
            let raw = both(&|p| p.omega, &|_| 1.0);
            let scaled = both(&|p| Some(p.omega? / p.dphi?), &|p| p.dphi.map(|d| 1.0 / d.sqrt()).unwrap_or(f64::NAN));
            (
                format!("Fig A1(a): G'(ω), G''(ω) at γ={}", gamma.map(fmt).unwrap_or_default()),
                1,
                2,
                vec![
                    Panel::new("(a) G'(ω) filled, G''(ω) open", "ω", "G', G''").with(raw).reference("ω^½", 0.5, Style::Dashed),
                    Panel::new("(inset) G*/δφ^½ vs ω/δφ", "ω/δφ", "G*/δφ^½").with(scaled).reference("∝ (ω/δφ)^½", 0.5, Style::Dashed).reference(
                        "∝ ω/δφ",
                        1.0,
                        Style::Solid,
                    ),
                ],
            )
        }
        "a1b" => (
            "Fig A1(b): quasi-static modulus G_qs(γ)".into(),
            1,
            2,
            vec![
                Panel::new("(b) G_qs/δφ^½ vs γ/δφ", "γ/δφ", "G_qs/δφ^½")
                    .with(scaled_curve_series(
                        &curves,
                        "g_qs",
                        |p| p.protocol == "aqs" && positive_dphi(p),
                        |p| 1.0 / p.dphi.unwrap_or(1.0),
                        |p| 1.0 / p.dphi.unwrap_or(1.0).sqrt(),
                        Marker::Filled,
                    ))
                    .reference_within("∝ (γ/δφ)^-½", -0.5, 1.0, 30.0),
                Panel::new("(inset) G_qs(γ)", "γ", "G_qs").with(curve_series(&curves, "g_qs", |p| p.protocol == "aqs", |_| 1.0, Marker::Filled)),
            ],
        ),
        "a3" => {
            // the (ω, γ) closest to the paper's 1e-2, 1e-2 among those with fitted samples
            let fits = derived::jamming_offsets(ds);
            let fitted = |f: &&derived::Fit| f.seed.is_some() && f.parameter == "phi0";
            let omegas: Vec<f64> = fits.iter().filter(fitted).filter_map(|f| f.point.omega).collect();
            let omega = sel.omega.or_else(|| closest(&omegas, 1e-2));
            let gammas: Vec<f64> = fits.iter().filter(fitted).filter(|f| f.point.omega == omega).filter_map(|f| f.point.gamma).collect();
            let gamma = sel.gamma.or_else(|| closest(&gammas, 1e-2));
            let mut panels = Vec::new();
            for (quantity, name, beta) in [("storage_modulus", "G'", 1.2), ("loss_modulus", "G''", 2.0)] {
                let mut series = Vec::new();
                for (i, f) in fits.iter().filter(|f| f.quantity == quantity && f.parameter == "phi0" && f.point.omega == omega && f.point.gamma == gamma).enumerate() {
                    let Some(seed) = f.seed else { continue };
                    let points: Vec<(f64, f64, f64)> = ds
                        .usable(JobKind::Oscillatory)
                        .filter(|s| s.job().seed == seed && s.job().omega == omega && s.job().gamma == gamma)
                        .filter_map(|s| Some((ds.phi(seed, s.job().dphi?)? - f.value, s.number(quantity)?, 0.0)))
                        .collect();
                    series.push(Series { label: format!("seed {seed}"), points, marker: if quantity == "storage_modulus" { Marker::Filled } else { Marker::Open }, colour: i });
                }
                panels.push(
                    Panel::new(&format!("{name}(ω={}, γ={})", omega.map(fmt).unwrap_or_default(), gamma.map(fmt).unwrap_or_default()), "φ − φ0", name)
                        .with(series)
                        .reference(&format!("(φ − φ0)^{beta}"), beta, Style::Dashed),
                );
            }
            ("Fig A3: vanishing of the moduli at φ0".into(), 1, 2, panels)
        }
        "b1" | "b2" => {
            let dphi = pick(JobKind::Modes, |j| j.dphi, sel.dphi, 1e-4);
            let keep = |p: &GridPoint| p.protocol == "modes" && p.dphi == dphi;
            let at = format!("δφ={}", dphi.map(fmt).unwrap_or_default());
            if *id == "b1" {
                (
                    format!("Fig B1: eigenvalue density at {at}"),
                    1,
                    2,
                    vec![
                        Panel::new("ρ(λ)", "λ", "ρ(λ)").with(curve_series(&curves, "rho_lambda", keep, |_| 1.0, Marker::Filled)).reference_within(
                            "λ^-½",
                            -0.5,
                            0.0,
                            1e-1,
                        ),
                        Panel::new("(inset) D(Ω)", "Ω", "D(Ω)").with(curve_series(&curves, "dos_omega", keep, |_| 1.0, Marker::Filled)),
                    ],
                )
            } else {
                let inv = |p: &GridPoint| p.gamma.map(|g| 1.0 / g).unwrap_or(1.0);
                let inv2 = |p: &GridPoint| p.gamma.map(|g| 1.0 / (g * g)).unwrap_or(1.0);
                (
                    format!("Fig B2: mode weights at {at}"),
                    1,
                    2,
                    vec![
                        Panel::new("(a) A(λ)/γ", "λ", "A(λ)/γ").with(curve_series(&curves, "a_lambda", keep, inv, Marker::Filled)),
                        Panel::new("(b) B(λ)/γ²", "λ", "B(λ)/γ²").with(curve_series(&curves, "b_lambda", keep, inv2, Marker::Filled)).reference(
                            "λ^-1",
                            -1.0,
                            Style::Dashed,
                        ),
                    ],
                )
            }
        }
        _ => unreachable!("FIGURES lists every id"),
    };
    Ok(Figure { id, title, rows, columns, panels })
}
