//! The paper's figures as data: [`figure`] turns a [`Dataset`] into a [`Figure`] — panels of
//! series (mean ± one standard error over seeds, with the number of samples), reference power
//! laws at the paper's exponents (anchored on the data they annotate), horizontal and vertical
//! guides, insets drawn inside their panel — which `jamrheo plot` draws (SVG, PDF, PNG) and
//! writes as CSV. Pure functions; no drawing here. One function per figure, listed in
//! [`TABLE`] in this order:
//!
//! | id | paper | content |
//! |---|---|---|
//! | 1 | Fig 1 | ΔG′(ω, γ) vs γ per (δφ, ω); ΔG′/ω^½ vs γ/δφ (slope −½) |
//! | 2 | Fig 2 | ΔG′_Sim, G_qs, ΔG′_FT, G(t=0) vs γ normalised at γ → 0, γ_s of G_qs |
//! | 3 | Fig 3 | ΔG′(ω, γ) over the ⟨φ⟩–γ plane (map), φ_J and γ_s(φ) |
//! | 4 | Fig 4 | G, E, F, δr vs t at the smallest γ per δφ, insets f_G, f_E (t^−½, t^−¾, t^¼) |
//! | 5 | Fig 5 | G, E/γ², F/γ, δr/γ vs t per γ at one δφ, insets f_G, f_E |
//! | 6 | Fig 6 | β_E, β_F vs γ (½, ¾ solid; 0.84, 0.92 dotted) |
//! | 7 | Fig 7 | ΔG(t), ΔE(t)/γ²: simulation (dots) and harmonic approximation (lines) |
//! | a1a | Fig A1a | G′(ω), G″(ω) at the smallest γ per δφ (ω^½); inset G*/δφ^½ vs ω/δφ (ω^½, ω) |
//! | a1b | Fig A1b | G_qs/δφ^½ vs γ/δφ (γ^−½); inset raw G_qs(γ) |
//! | a2 | Fig A2 | G″(ω, γ) vs γ; G″/ω^½ vs γ/δφ |
//! | a3 | Fig A3 | G′, G″ vs φ − φ_0 per sample (β = 1.2, 2) |
//! | b1 | Fig B1 | ρ(λ) per γ (λ^−½); inset D(Ω) |
//! | b2 | Fig B2 | A(λ)/γ, B(λ)/γ² per γ (λ^−1) |
//!
//! Figures that show one slice of a campaign take the grid value closest (in log) to the
//! paper's — δφ = 10⁻⁴, ω = 10⁻², γ = 10⁻² for Fig A3 — unless [`Selection`] names another.
//!
//! Labels are plain text with two pieces of markup the renderer turns into real scripts:
//! `^{…}` (superscript) and `_{…}` (subscript), e.g. `ω^{1/2}`, `G_{qs}`, `t^{−3/4}`. Units are
//! the paper's (section II): length D_S, energy ε, stress ε/D_S², time t_0 = ζD_S²/ε.

use super::aggregate::{self, SliceKey, Stats};
use super::dataset::{closest, Dataset};
use super::derived::{self, CurveAggregate};
use crate::engine::graph::JobKind;
use crate::protocol::aqs::{names as aqs, Aqs};
use crate::protocol::modes::{names as modes, Modes};
use crate::protocol::oscillatory::names as oscillatory;
use crate::protocol::prepare::names as prepare;
use crate::protocol::step::{names as step, Step};
use crate::protocol::{Axis, GridPoint, Protocol};

/// The function that builds one figure from its context.
pub type Build = fn(&Context) -> Figure;

/// The figures, in the paper's order.
pub const FIGURES: [&str; 13] = ["1", "2", "3", "4", "5", "6", "7", "a1a", "a1b", "a2", "a3", "b1", "b2"];

/// Each figure's function, in the order of [`FIGURES`] and of the module doc's table.
pub const TABLE: [(&str, Build); 13] = [
    ("1", fig_1),
    ("2", fig_2),
    ("3", fig_3),
    ("4", fig_4),
    ("5", fig_5),
    ("6", fig_6),
    ("7", fig_7),
    ("a1a", fig_a1a),
    ("a1b", fig_a1b),
    ("a2", fig_a2),
    ("a3", fig_a3),
    ("b1", fig_b1),
    ("b2", fig_b2),
];

/// Unit of stress (moduli), in the markup of the labels.
const STRESS: &str = "[ε D_{S}^{−2}]";

/// Marker fill of a series.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Marker {
    Filled,
    Open,
    /// A line only (the harmonic approximation of Fig 7, G(t = 0) of Fig 2).
    None,
}

/// Marker shape of a series (the paper tells ω, samples or quantities apart by symbol).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Shape {
    Circle,
    Square,
    Triangle,
    Diamond,
    Pentagon,
    Hexagon,
}

/// The shapes in the order they are handed out.
pub const SHAPES: [Shape; 6] =
    [Shape::Circle, Shape::Square, Shape::Triangle, Shape::Diamond, Shape::Pentagon, Shape::Hexagon];

/// Colour of a series.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Colour {
    /// The value of the figure's colour parameter ([`Figure::colour_by`]).
    Value(f64),
    /// A colour of the categorical palette.
    Index(usize),
    Grey,
    Black,
}

/// One plotted point: the mean over `n` samples and its standard error.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Point {
    pub x: f64,
    pub y: f64,
    pub se: f64,
    pub n: usize,
}

/// A data series.
#[derive(Clone, Debug, PartialEq)]
pub struct Series {
    pub label: String,
    pub points: Vec<Point>,
    pub marker: Marker,
    pub shape: Shape,
    pub colour: Colour,
    /// Whether the last point is the state FIRE reached at fixed strain, not the dynamics: a
    /// step-strain run cut at `t_max` (or stalled on the floating-point floor) completes
    /// `O(∞)` by minimisation (`terminal_by_minimization`; [`crate::protocol::step`]). Drawn
    /// as a larger open diamond, named in the panel's key.
    pub last_by_fire: bool,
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
    /// A reference power law through the given points (labelled at its end).
    Curve {
        label: String,
        points: Vec<(f64, f64)>,
        style: Style,
    },
    Horizontal {
        label: String,
        y: f64,
        style: Style,
    },
    Vertical {
        label: String,
        x: f64,
        style: Style,
    },
}

/// One panel (or the inset of one).
#[derive(Clone, Debug, PartialEq)]
pub struct Panel {
    /// The panel's letter as in the paper, "(a)", or "" for a figure of one panel.
    pub tag: String,
    /// The slice shown (δφ, ω, …), written in the panel's upper margin.
    pub note: String,
    pub x_label: String,
    pub y_label: String,
    pub x_log: bool,
    pub y_log: bool,
    pub series: Vec<Series>,
    pub guides: Vec<Guide>,
    /// A map panel (Fig 3): cells `(x, y, value)` coloured by `value` (log scale).
    pub map: Vec<(f64, f64, f64)>,
    /// The colour bar's label of the map.
    pub map_label: String,
    /// Whether the series need a legend (they are not told apart by the colour parameter).
    pub legend: bool,
    /// An inset drawn inside this panel (in its emptiest corner).
    pub inset: Option<Box<Panel>>,
    /// Legend entries of symbols alone (which shape is which ω, filled G′ and open G″).
    pub key: Vec<(Shape, Marker, String)>,
}

impl Panel {
    fn new(tag: &str, x: &str, y: &str) -> Self {
        Self {
            tag: tag.into(),
            note: String::new(),
            x_label: x.into(),
            y_label: y.into(),
            x_log: true,
            y_log: true,
            series: Vec::new(),
            guides: Vec::new(),
            map: Vec::new(),
            map_label: String::new(),
            legend: false,
            inset: None,
            key: Vec::new(),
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
    fn note(mut self, note: String) -> Self {
        self.note = note;
        self
    }
    fn legend(mut self) -> Self {
        self.legend = true;
        self
    }
    fn key(mut self, key: Vec<(Shape, Marker, String)>) -> Self {
        self.key = key;
        self
    }
    /// The key's entry for the FIRE-completed last points, when a series has one.
    fn fire_key(mut self) -> Self {
        if self.series.iter().any(|s| s.last_by_fire) {
            self.key.push((Shape::Diamond, Marker::Open, FIRE_KEY.into()));
        }
        self
    }
    fn inset(mut self, inset: Panel) -> Self {
        self.inset = Some(Box::new(inset));
        self
    }
    /// Adds the reference `y ∝ x^slope` anchored on all drawable points, spanning their x range.
    fn reference(mut self, label: &str, slope: f64, style: Style) -> Self {
        if let Some(points) = anchored(&self.series, slope, |_| true) {
            self.guides.push(Guide::Curve { label: label.into(), points, style });
        }
        self
    }
    /// As [`Panel::reference`], dashed, anchored on the points with `x` in `[lo, hi]`.
    fn reference_within(mut self, label: &str, slope: f64, lo: f64, hi: f64) -> Self {
        if let Some(points) = anchored(&self.series, slope, |x| x >= lo && x <= hi) {
            self.guides.push(Guide::Curve { label: label.into(), points, style: Style::Dashed });
        }
        self
    }
    /// Whether a point is drawable on this panel's axes (finite; positive on a log axis).
    pub fn drawable(&self, x: f64, y: f64) -> bool {
        x.is_finite() && y.is_finite() && (!self.x_log || x > 0.0) && (!self.y_log || y > 0.0)
    }
    /// The number of points drawn as markers, the inset's included.
    pub fn markers(&self) -> usize {
        self.series
            .iter()
            .filter(|s| s.marker != Marker::None)
            .map(|s| s.points.iter().filter(|p| self.drawable(p.x, p.y)).count())
            .sum::<usize>()
            + self.map.iter().filter(|p| self.drawable(p.0, p.1) && p.2 > 0.0).count()
            + self.inset.as_ref().map_or(0, |i| i.markers())
    }
}

/// `c x^slope` through the median (in x) of the selected positive points of `series`, over
/// their x range: the line touches the data in the middle of the window it annotates, as the
/// paper's guides do, instead of being pulled off by the cut-offs at the window's ends.
fn anchored(series: &[Series], slope: f64, keep: impl Fn(f64) -> bool) -> Option<Vec<(f64, f64)>> {
    let mut pts: Vec<(f64, f64)> = series
        .iter()
        .flat_map(|s| s.points.iter())
        .filter(|p| p.x > 0.0 && p.y > 0.0 && keep(p.x))
        .map(|p| (p.x, p.y))
        .collect();
    if pts.is_empty() {
        return None;
    }
    pts.sort_by(|a, b| a.0.total_cmp(&b.0));
    let (xm, ym) = pts[pts.len() / 2];
    let c = ym / xm.powf(slope);
    let (lo, hi) = (pts[0].0, pts[pts.len() - 1].0);
    // a straight line on log-log axes: its two ends suffice
    Some([lo, hi].iter().map(|&x| (x, c * x.powf(slope))).collect())
}

/// The parameter that colours a figure's series, and its values in the figure.
#[derive(Clone, Debug, PartialEq)]
pub struct ColourScale {
    /// In label markup: "δφ" or "γ".
    pub name: String,
    /// The values of the series, sorted and deduplicated (the colour bar spans them, in log).
    pub values: Vec<f64>,
}

/// A figure: its panels on a `rows × columns` grid.
#[derive(Clone, Debug, PartialEq)]
pub struct Figure {
    pub id: &'static str,
    /// The caption's first sentence (HTML and Markdown pages, the SVG's `<title>`).
    pub title: String,
    pub rows: usize,
    pub columns: usize,
    pub panels: Vec<Panel>,
    /// Where series are told apart by a parameter: the colour bar's parameter.
    pub colour_by: Option<ColourScale>,
}

impl Figure {
    fn new(id: &'static str, title: String, rows: usize, columns: usize, panels: Vec<Panel>) -> Self {
        Self { id, title, rows, columns, panels, colour_by: None }
    }
    /// Colours the series by `name` (their [`Colour::Value`]s).
    fn coloured_by(mut self, name: &str) -> Self {
        let mut values: Vec<f64> = Vec::new();
        fn collect(p: &Panel, values: &mut Vec<f64>) {
            for s in &p.series {
                if let Colour::Value(v) = s.colour {
                    values.push(v);
                }
            }
            if let Some(i) = &p.inset {
                collect(i, values);
            }
        }
        for p in &self.panels {
            collect(p, &mut values);
        }
        values.retain(|v| v.is_finite() && *v > 0.0);
        values.sort_by(f64::total_cmp);
        values.dedup();
        self.colour_by = Some(ColourScale { name: name.into(), values });
        self
    }
    /// The number of data points drawn as markers.
    pub fn markers(&self) -> usize {
        self.panels.iter().map(Panel::markers).sum()
    }
    /// The plotted numbers as CSV: one row per point of every series (insets included), with
    /// the panel, the series (its label's markup removed), x, y, its standard error and the
    /// number of samples averaged (`crate::io::csv_text`: labels with commas or quotes quoted).
    pub fn csv(&self) -> String {
        fn rows(out: &mut Vec<[String; 6]>, tag: &str, p: &Panel) {
            for s in &p.series {
                for q in &s.points {
                    out.push([
                        tag.to_string(),
                        plain(&s.label),
                        format!("{:e}", q.x),
                        format!("{:e}", q.y),
                        format!("{:e}", q.se),
                        q.n.to_string(),
                    ]);
                }
            }
            for q in &p.map {
                out.push([
                    tag.to_string(),
                    plain(&p.map_label),
                    format!("{:e}", q.0),
                    format!("{:e}", q.1),
                    format!("{:e}", f64::NAN),
                    "0".to_string(),
                ]);
            }
            if let Some(i) = &p.inset {
                rows(out, format!("{tag} inset").trim_start(), i);
            }
        }
        let mut out = vec![["panel", "series", "x", "y", "se", "n"].map(String::from)];
        for (i, p) in self.panels.iter().enumerate() {
            let tag = if p.tag.is_empty() { format!("({})", (b'a' + i as u8) as char) } else { p.tag.clone() };
            rows(&mut out, &tag, p);
        }
        crate::io::csv_text(out)
    }
}

/// A label without its `^{…}`/`_{…}` markup (`ω^{1/2}` → `ω^1/2`, `G_{qs}` → `G_qs`).
pub fn plain(s: &str) -> String {
    s.replace("^{", "^").replace("_{", "_").replace('}', "")
}

/// Slices chosen by the user (`jamrheo plot --dphi --omega --amplitude`), a coordinate per
/// axis; `None`: the paper's.
pub type Selection = GridPoint;

/// Failures of [`figure`] and [`checked`].
#[derive(Debug, thiserror::Error)]
pub enum FigureError {
    #[error("unknown figure {0:?}; the figures are: {list}", list = FIGURES.join(", "))]
    Unknown(String),
    /// A slice chosen by the user that the campaign's grid does not hold.
    #[error("figure {figure}: {flag} = {value} is not on the grid of the campaign's {kind} jobs (allowed: {grid})")]
    OffGrid { figure: &'static str, flag: &'static str, value: f64, kind: &'static str, grid: String },
    /// A figure that would be drawn without a single data point.
    #[error("figure {figure} has no data points: {missing}")]
    NoData { figure: &'static str, missing: String },
}

/// What every figure function reads: the campaign, its averaged curves, the user's slices.
pub struct Context<'a> {
    pub ds: &'a Dataset,
    pub curves: &'a [CurveAggregate],
    pub sel: Selection,
}

impl Context<'_> {
    /// The chosen value of a coordinate, else the grid value of `kind` closest to the paper's.
    fn pick(
        &self,
        kind: JobKind,
        coordinate: fn(&crate::engine::store::JobRecord) -> Option<f64>,
        chosen: Option<f64>,
        paper: f64,
    ) -> Option<f64> {
        chosen.or_else(|| closest(&self.ds.grid(kind, coordinate), paper))
    }
}

/// A value in label markup, two significant digits: `10^{−4}`, `3×10^{−3}`, `1`, `2.5`.
pub fn fmt(v: f64) -> String {
    if v == 0.0 || !v.is_finite() {
        return format!("{v}");
    }
    let sign = if v < 0.0 { "−" } else { "" };
    let a = v.abs();
    let mut e = a.log10().floor() as i32;
    let mut m = (a / 10f64.powi(e) * 10.0).round() / 10.0;
    if m >= 10.0 {
        m /= 10.0;
        e += 1;
    }
    let mant = if m.fract() == 0.0 { format!("{}", m as i64) } else { format!("{m:.1}") };
    if e == 0 {
        return format!("{sign}{mant}");
    }
    let exp = if e < 0 { format!("−{}", -e) } else { e.to_string() };
    if mant == "1" {
        format!("{sign}10^{{{exp}}}")
    } else {
        format!("{sign}{mant}×10^{{{exp}}}")
    }
}

/// A value in plain text for titles: `1e-4`, `3e-3`, `2.5e-3`.
fn short(v: f64) -> String {
    let s = format!("{v:.0e}");
    if s.parse::<f64>().ok().is_some_and(|r| ((r - v) / v).abs() < 1e-9) {
        s
    } else {
        format!("{v:.1e}")
    }
}

fn label(p: &SliceKey) -> String {
    let mut v = Vec::new();
    for (name, x) in [("δφ", p.point.dphi), ("ω", p.point.omega), ("γ", p.point.gamma)] {
        if let Some(x) = x {
            v.push(format!("{name} = {}", fmt(x)));
        }
    }
    v.join(", ")
}

/// The averaged curves of `y_name` for the grid points accepted by `keep`, one series each,
/// `x` multiplied by `x_scale(point)` and `y` (and its SE) by `scale(point)`, coloured by
/// `colour(point)`.
fn curve_series(
    curves: &[CurveAggregate],
    y_name: &str,
    keep: impl Fn(&SliceKey) -> bool,
    x_scale: impl Fn(&SliceKey) -> f64,
    scale: impl Fn(&SliceKey) -> f64,
    colour: impl Fn(&SliceKey) -> Colour,
    marker: Marker,
) -> Vec<Series> {
    curves
        .iter()
        .filter(|c| c.y_name == y_name && keep(&c.slice))
        .map(|c| {
            let (fx, f) = (x_scale(&c.slice), scale(&c.slice));
            Series {
                label: label(&c.slice),
                points: c
                    .curve
                    .x
                    .iter()
                    .zip(&c.curve.stats)
                    .map(|(x, s)| Point { x: *x * fx, y: s.mean * f, se: s.se * f.abs(), n: s.n })
                    .collect(),
                marker,
                shape: Shape::Circle,
                colour: colour(&c.slice),
                last_by_fire: false,
            }
        })
        .collect()
}

fn one(_: &SliceKey) -> f64 {
    1.0
}
fn by_dphi(p: &SliceKey) -> Colour {
    Colour::Value(p.point.dphi.unwrap_or(f64::NAN))
}
fn by_gamma(p: &SliceKey) -> Colour {
    Colour::Value(p.point.gamma.unwrap_or(f64::NAN))
}

/// Aggregates grouped into series by `series_key` (the point without the coordinate on x),
/// x from `x_of`, values scaled by `scale`; colour and shape from the key.
fn grouped(
    aggs: &[aggregate::Aggregate],
    series_key: impl Fn(&SliceKey) -> SliceKey,
    x_of: impl Fn(&SliceKey) -> Option<f64>,
    scale: impl Fn(&SliceKey) -> f64,
    style: impl Fn(&SliceKey) -> (Colour, Shape),
    marker: Marker,
) -> Vec<Series> {
    let mut out: Vec<(SliceKey, Series)> = Vec::new();
    for a in aggs.iter().filter(|a| a.stats.n > 0) {
        let Some(x) = x_of(&a.slice) else { continue };
        let key = series_key(&a.slice);
        let f = scale(&a.slice);
        let p = Point { x, y: a.stats.mean * f, se: a.stats.se * f.abs(), n: a.stats.n };
        match out.iter_mut().find(|s| s.0 == key) {
            Some(s) => s.1.points.push(p),
            None => {
                let (colour, shape) = style(&key);
                out.push((
                    key.clone(),
                    Series { label: label(&key), points: vec![p], marker, shape, colour, last_by_fire: false },
                ))
            }
        }
    }
    out.into_iter()
        .map(|(_, mut s)| {
            s.points.sort_by(|a, b| a.x.total_cmp(&b.x));
            s
        })
        .collect()
}

fn without_gamma(p: &SliceKey) -> SliceKey {
    p.with(Axis::Strain, None)
}
fn without_omega(p: &SliceKey) -> SliceKey {
    p.with(Axis::Frequency, None)
}
fn positive_dphi(p: &SliceKey) -> bool {
    p.point.dphi.is_some_and(|d| d > 0.0)
}

/// Shape by the rank of `v` in `grid` (ω of Figs 1, A2).
fn shape_of(grid: &[f64], v: Option<f64>) -> Shape {
    let i = v.and_then(|v| grid.iter().position(|g| *g == v)).unwrap_or(0);
    SHAPES[i % SHAPES.len()]
}

/// Figs 1 and A2: a modulus vs γ per (δφ, ω), and the collapse `/ω^½` vs γ/δφ.
fn strain_softening(c: &Context, id: &'static str, samples: Vec<aggregate::Sample>, name: &str, paper: &str) -> Figure {
    let aggs = aggregate::aggregate(&samples);
    let above: Vec<aggregate::Aggregate> = aggs.into_iter().filter(|a| positive_dphi(&a.slice)).collect();
    let omegas = c.ds.grid(JobKind::Oscillatory, |j| j.point.omega);
    let style = |p: &SliceKey| (by_dphi(p), shape_of(&omegas, p.point.omega));
    let sqrt_w = |p: &SliceKey| p.point.omega.map(|w| 1.0 / w.sqrt()).unwrap_or(f64::NAN);
    let raw = grouped(&above, without_gamma, |p| p.point.gamma, one, style, Marker::Filled);
    let scaled =
        grouped(&above, without_gamma, |p| Some(p.point.gamma? / p.point.dphi?), sqrt_w, style, Marker::Filled);
    Figure::new(
        id,
        format!("{paper}: {}(ω, γ) above jamming", plain(name)),
        1,
        2,
        vec![
            Panel::new("(a)", "γ", &format!("{name} {STRESS}")).with(raw).key(omega_key(&omegas)),
            Panel::new("(b)", "γ/δφ", &format!("{name}/ω^{{1/2}} [ε D_{{S}}^{{−2}} t_{{0}}^{{1/2}}]"))
                .with(scaled)
                .reference_within("(γ/δφ)^{−1/2}", -0.5, 1.0, f64::INFINITY),
        ],
    )
    .coloured_by("δφ")
}

/// Which symbol is which ω (Figs 1, A2).
fn omega_key(omegas: &[f64]) -> Vec<(Shape, Marker, String)> {
    omegas
        .iter()
        .enumerate()
        .map(|(i, w)| (SHAPES[i % SHAPES.len()], Marker::Filled, format!("ω t_{{0}} = {}", fmt(*w))))
        .collect()
}

fn fig_1(c: &Context) -> Figure {
    strain_softening(c, "1", derived::delta_storage_samples(c.ds), "ΔG′", "Fig 1")
}

fn fig_a2(c: &Context) -> Figure {
    let jobs: Vec<_> = c.ds.of(JobKind::Oscillatory).map(|s| s.job().clone()).collect();
    strain_softening(c, "a2", aggregate::scalar_samples(&jobs, oscillatory::LOSS_MODULUS), "G″", "Fig A2")
}

fn fig_2(c: &Context) -> Figure {
    let ds = c.ds;
    let dphi = c
        .pick(JobKind::Oscillatory, |j| j.point.dphi, c.sel.dphi, 1e-4)
        .or_else(|| c.pick(JobKind::Step, |j| j.point.dphi, c.sel.dphi, 1e-4));
    let omega = c.pick(JobKind::Oscillatory, |j| j.point.omega, c.sel.omega, 1e-2).unwrap_or(1e-2);
    let at = |p: &SliceKey| p.point.dphi == dphi;
    let sim: Vec<Point> = aggregate::aggregate(&derived::delta_storage_samples(ds))
        .into_iter()
        .filter(|a| at(&a.slice) && a.slice.point.omega == Some(omega) && a.stats.n > 0)
        .filter_map(|a| Some(Point { x: a.slice.point.gamma?, y: a.stats.mean, se: a.stats.se, n: a.stats.n }))
        .collect();
    let qs: Vec<Point> = c
        .curves
        .iter()
        .filter(|c| c.slice.protocol == Aqs::NAME && c.y_name == aqs::G_QS && at(&c.slice))
        .flat_map(|c| {
            c.curve
                .x
                .iter()
                .zip(&c.curve.stats)
                .map(|(x, s)| Point { x: *x, y: s.mean, se: s.se, n: s.n })
                .collect::<Vec<_>>()
        })
        .collect();
    let ft = step_points(ds, dphi, &|s| derived::fourier_delta_modulus(s, omega).map(|v| v.0));
    let g0 = step_points(ds, dphi, &|s| s.number(step::G_0).or_else(|| s.series(step::MODULUS).first().copied()));
    let onset = derived::onset_strains(ds, c.curves)
        .into_iter()
        .find(|f| f.quantity == aqs::G_QS && f.slice.point.dphi == dphi);
    let mut p = Panel::new("", "γ", "modulus / its γ → 0 value")
        .note(format!("δφ = {}, ω t_{{0}} = {}", dphi.map(fmt).unwrap_or_default(), fmt(omega)))
        .with(vec![
            normalised("ΔG′_{Sim}(ω, γ)", sim, Marker::Filled, Shape::Circle, Colour::Index(1)),
            normalised("G_{qs}(γ)", qs, Marker::Filled, Shape::Triangle, Colour::Grey),
            normalised("ΔG′_{FT}(ω, γ)", ft, Marker::Open, Shape::Circle, Colour::Black),
            normalised("G(t = 0)", g0, Marker::None, Shape::Circle, Colour::Grey),
        ])
        .legend();
    if let Some(f) = onset {
        p.guides.push(Guide::Vertical {
            label: format!("γ_{{s}} = {}", fmt_sig(f.value)),
            x: f.value,
            style: Style::Solid,
        });
    }
    Figure::new("2", "Fig 2: softening of the moduli".into(), 1, 1, vec![p])
}

/// A series of Fig 2, each point divided by the first positive one (its γ → 0 value).
fn normalised(label: &str, mut pts: Vec<Point>, marker: Marker, shape: Shape, colour: Colour) -> Series {
    pts.sort_by(|a, b| a.x.total_cmp(&b.x));
    let first = pts.iter().find(|p| p.y > 0.0).map(|p| p.y).unwrap_or(f64::NAN);
    Series {
        label: label.into(),
        points: pts.into_iter().map(|p| Point { y: p.y / first, se: p.se / first, ..p }).collect(),
        marker,
        shape,
        colour,
        last_by_fire: false,
    }
}

/// Per γ of the step grid at `dphi`: the mean ± SE over the usable step runs of `value`.
fn step_points(ds: &Dataset, dphi: Option<f64>, value: &dyn Fn(&super::dataset::Sample) -> Option<f64>) -> Vec<Point> {
    ds.grid(JobKind::Step, |j| j.point.gamma)
        .into_iter()
        .filter_map(|g| {
            let v: Vec<f64> = ds
                .usable(JobKind::Step)
                .filter(|s| s.job().point.gamma == Some(g) && s.job().point.dphi == dphi)
                .filter_map(value)
                .collect();
            let st = Stats::of(&v);
            (st.n > 0).then_some(Point { x: g, y: st.mean, se: st.se, n: st.n })
        })
        .collect()
}

/// Two significant digits in label markup.
fn fmt_sig(v: f64) -> String {
    if !(v.is_finite() && v != 0.0) {
        return format!("{v}");
    }
    let e = v.abs().log10().floor() as i32;
    let m = v / 10f64.powi(e);
    if (-2..=2).contains(&e) {
        format!("{:.*}", (1 - e).max(0) as usize, v)
    } else {
        let exp = if e < 0 { format!("−{}", -e) } else { e.to_string() };
        format!("{m:.1}×10^{{{exp}}}")
    }
}

fn fig_3(c: &Context) -> Figure {
    let ds = c.ds;
    let omega = c.pick(JobKind::Oscillatory, |j| j.point.omega, c.sel.omega, 1e-2);
    let aggs = aggregate::aggregate(&derived::delta_storage_samples(ds));
    let phi_of = |dphi: f64| {
        let v: Vec<f64> = ds
            .of(JobKind::Packing)
            .filter(|s| s.job().point.dphi == Some(dphi))
            .filter_map(|s| ds.phi(s.job().seed, dphi))
            .collect();
        Stats::of(&v).mean
    };
    let mut p = Panel::new("", "⟨φ⟩", "γ").note(format!("ω t_{{0}} = {}", omega.map(fmt).unwrap_or_default()));
    p.x_log = false;
    p.map_label = format!("ΔG′ {STRESS}");
    p.map = aggs
        .iter()
        .filter(|a| a.slice.point.omega == omega && a.stats.n > 0)
        .filter_map(|a| Some((phi_of(a.slice.point.dphi?), a.slice.point.gamma?, a.stats.mean)))
        .collect();
    let phi_j =
        Stats::of(&ds.usable(JobKind::Prepare).filter_map(|s| s.number(prepare::PHI_J)).collect::<Vec<_>>()).mean;
    if phi_j.is_finite() {
        p.guides.push(Guide::Vertical { label: format!("⟨φ_{{J}}⟩ = {phi_j:.4}"), x: phi_j, style: Style::Solid });
    }
    let onsets: Vec<Point> = derived::onset_strains(ds, c.curves)
        .into_iter()
        .filter(|f| f.quantity == aqs::G_QS)
        .filter_map(|f| Some(Point { x: phi_of(f.slice.point.dphi?), y: f.value, se: f.se, n: f.per_sample.n.max(1) }))
        .filter(|p| p.x.is_finite())
        .collect();
    p.series.push(Series {
        label: "γ_{s} of G_{qs}".into(),
        points: onsets,
        marker: Marker::Open,
        shape: Shape::Circle,
        colour: Colour::Index(1),
        last_by_fire: false,
    });
    p.legend = true;
    Figure::new("3", "Fig 3: the φ–γ map of ΔG′".into(), 1, 1, vec![p])
}

/// Figs 4 and 5: the four relaxation functions, f_G and f_E as insets of (a) and (b).
#[allow(clippy::too_many_arguments)]
fn relaxation(
    c: &Context,
    id: &'static str,
    title: String,
    note: String,
    keep: &dyn Fn(&SliceKey) -> bool,
    scale_e: fn(&SliceKey) -> f64,
    scale_f: fn(&SliceKey) -> f64,
    colour: fn(&SliceKey) -> Colour,
    labels: [&str; 3],
) -> Figure {
    let series = |name: &str, scale: fn(&SliceKey) -> f64| {
        let aggregates = c.curves.iter().filter(|a| a.y_name == name && keep(&a.slice));
        curve_series(c.curves, name, keep, one, scale, colour, Marker::Filled)
            .into_iter()
            .zip(aggregates)
            .map(|(s, a)| {
                let last = a.curve.x.last().copied();
                Series { last_by_fire: last.is_some_and(|t| ends_by_fire(c.ds, &a.slice, t)), ..s }
            })
            .collect::<Vec<_>>()
    };
    let t = "t / t_{0}";
    let inset = |name: &str, y: &str| {
        Panel::new("", t, y).with(series(name, one)).reference_within("t^{−1/2}", -0.5, 1.0, f64::INFINITY)
    };
    Figure::new(
        id,
        title,
        2,
        2,
        vec![
            Panel::new("(a)", t, &format!("G(t) {STRESS}"))
                .with(series(step::MODULUS, one))
                .fire_key()
                .note(note)
                .inset(inset(step::F_MODULUS, "f_{G}(t)")),
            Panel::new("(b)", t, labels[0])
                .with(series(step::ENERGY, scale_e))
                .fire_key()
                .inset(inset(step::F_ENERGY, "f_{E}(t)")),
            Panel::new("(c)", t, labels[1]).with(series(step::MEAN_FORCE, scale_f)).fire_key().reference(
                "t^{−3/4}",
                -0.75,
                Style::Dashed,
            ),
            Panel::new("(d)", t, labels[2]).with(series(step::DISPLACEMENT, scale_f)).fire_key().reference_within(
                "t^{1/4}",
                0.25,
                1.0,
                f64::INFINITY,
            ),
        ],
    )
}

/// The key's label of a last point completed by FIRE ([`Series::last_by_fire`]).
pub const FIRE_KEY: &str = "last point: FIRE minimum";

/// Whether the averaged step curve at `point`, whose last time is `last`, ends on a FIRE
/// minimum: a usable run there was completed by minimisation and its record ends at `last`.
fn ends_by_fire(ds: &Dataset, point: &SliceKey, last: f64) -> bool {
    ds.usable(JobKind::Step)
        .filter(|s| aggregate::grid_point(s.job()) == *point)
        .any(|s| s.number(step::TERMINAL_BY_MINIMIZATION) == Some(1.0) && s.series(step::TIME).last() == Some(&last))
}

fn fig_4(c: &Context) -> Figure {
    let gamma = c.ds.grid(JobKind::Step, |j| j.point.gamma).first().copied();
    relaxation(
        c,
        "4",
        format!("Fig 4: linear relaxation at γ={}", gamma.map(short).unwrap_or_default()),
        format!("γ = {}", gamma.map(fmt).unwrap_or_default()),
        &move |p: &SliceKey| p.protocol == Step::NAME && p.point.gamma == gamma,
        one,
        one,
        by_dphi,
        ["E(t) [ε]", "F(t) [ε D_{S}^{−1}]", "δr(t) [D_{S}]"],
    )
    .coloured_by("δφ")
}

fn fig_5(c: &Context) -> Figure {
    let dphi = c.pick(JobKind::Step, |j| j.point.dphi, c.sel.dphi, 1e-4);
    relaxation(
        c,
        "5",
        format!("Fig 5: relaxation at δφ={} for several γ", dphi.map(short).unwrap_or_default()),
        format!("δφ = {}", dphi.map(fmt).unwrap_or_default()),
        &move |p: &SliceKey| p.protocol == Step::NAME && p.point.dphi == dphi,
        |p| p.point.gamma.map(|g| 1.0 / (g * g)).unwrap_or(1.0),
        |p| p.point.gamma.map(|g| 1.0 / g).unwrap_or(1.0),
        by_gamma,
        ["E(t)/γ^{2} [ε]", "F(t)/γ [ε D_{S}^{−1}]", "δr(t)/γ [D_{S}]"],
    )
    .coloured_by("γ")
}

fn fig_6(c: &Context) -> Figure {
    let dphi = c.pick(JobKind::Step, |j| j.point.dphi, c.sel.dphi, 1e-4);
    let fits = derived::step_exponents(c.ds, c.curves);
    let series = |name: &str, lab: &str, marker, shape, colour| Series {
        label: lab.into(),
        points: {
            let mut v: Vec<Point> = fits
                .iter()
                .filter(|f| f.parameter == name && f.slice.point.dphi == dphi)
                .filter_map(|f| {
                    let (m, e, n) = if f.per_sample.n >= 2 {
                        (f.per_sample.mean, f.per_sample.se, f.per_sample.n)
                    } else {
                        (f.value, f.se, 1)
                    };
                    Some(Point { x: f.slice.point.gamma?, y: m, se: e, n })
                })
                .collect();
            v.sort_by(|a, b| a.x.total_cmp(&b.x));
            v
        },
        marker,
        shape,
        colour,
        last_by_fire: false,
    };
    let mut p =
        Panel::new("", "γ", "β").linear_y().note(format!("δφ = {}", dphi.map(fmt).unwrap_or_default())).legend();
    p.series = vec![
        series(step::BETA_E, "β_{E}", Marker::Filled, Shape::Circle, Colour::Index(1)),
        series(step::BETA_F, "β_{F}", Marker::Filled, Shape::Triangle, Colour::Index(0)),
    ];
    p.guides = vec![
        Guide::Horizontal { label: "β_{E} = 1/2".into(), y: 0.5, style: Style::Solid },
        Guide::Horizontal { label: "β_{F} = 3/4".into(), y: 0.75, style: Style::Solid },
        Guide::Horizontal { label: "β_{E} = 0.84 (quench)".into(), y: 0.84, style: Style::Dotted },
        Guide::Horizontal { label: "β_{F} = 0.92 (quench)".into(), y: 0.92, style: Style::Dotted },
    ];
    Figure::new("6", "Fig 6: β_E and β_F versus γ".into(), 1, 1, vec![p])
}

fn fig_7(c: &Context) -> Figure {
    let dphi = c.pick(JobKind::Modes, |j| j.point.dphi, c.sel.dphi, 1e-4);
    let keep = |p: &SliceKey| p.protocol == Modes::NAME && p.point.dphi == dphi;
    let inv_g2 = |p: &SliceKey| p.point.gamma.map(|g| 1.0 / (g * g)).unwrap_or(1.0);
    let pair = |sim: &str, harm: &str, scale: &dyn Fn(&SliceKey) -> f64| {
        let mut v = curve_series(c.curves, sim, keep, one, scale, by_gamma, Marker::Filled);
        for s in curve_series(c.curves, harm, keep, one, scale, by_gamma, Marker::None) {
            v.push(Series { label: format!("{}, harmonic", s.label), ..s });
        }
        v
    };
    let t = "t / t_{0}";
    Figure::new(
        "7",
        format!("Fig 7: simulation vs harmonic approximation, δφ={}", dphi.map(short).unwrap_or_default()),
        1,
        2,
        vec![
            Panel::new("(a)", t, &format!("ΔG(t) {STRESS}"))
                .with(pair(modes::DG_SIMULATED, modes::DG_HARMONIC, &one))
                .note(format!("δφ = {}; dots: simulation, lines: harmonic", dphi.map(fmt).unwrap_or_default()))
                .reference("t^{−1/2}", -0.5, Style::Dotted),
            Panel::new("(b)", t, "ΔE(t)/γ^{2} [ε]").with(pair(modes::DE_SIMULATED, modes::DE_HARMONIC, &inv_g2)),
        ],
    )
    .coloured_by("γ")
}

fn fig_a1a(c: &Context) -> Figure {
    let gamma = c.ds.grid(JobKind::Oscillatory, |j| j.point.gamma).first().copied();
    let osc: Vec<_> =
        c.ds.of(JobKind::Oscillatory).map(|s| s.job().clone()).filter(|j| j.point.gamma == gamma).collect();
    let above = |q: &str| {
        aggregate::aggregate(&aggregate::scalar_samples(&osc, q))
            .into_iter()
            .filter(|a| positive_dphi(&a.slice))
            .collect::<Vec<_>>()
    };
    let (g1, g2) = (above(oscillatory::STORAGE_MODULUS), above(oscillatory::LOSS_MODULUS));
    let style = |p: &SliceKey| (by_dphi(p), Shape::Circle);
    let both = |x_of: &dyn Fn(&SliceKey) -> Option<f64>, scale: &dyn Fn(&SliceKey) -> f64| {
        let mut v: Vec<Series> = grouped(&g1, without_omega, x_of, scale, style, Marker::Filled)
            .into_iter()
            .map(|s| Series { label: format!("G′, {}", s.label), ..s })
            .collect();
        v.extend(
            grouped(&g2, without_omega, x_of, scale, style, Marker::Open)
                .into_iter()
                .map(|s| Series { label: format!("G″, {}", s.label), ..s }),
        );
        v
    };
    let raw = both(&|p| p.point.omega, &one);
    let scaled =
        both(&|p| Some(p.point.omega? / p.point.dphi?), &|p| p.point.dphi.map(|d| 1.0 / d.sqrt()).unwrap_or(f64::NAN));
    let inset = Panel::new("", "ω t_{0}/δφ", "G*/δφ^{1/2}")
        .with(scaled)
        .reference("(ω/δφ)^{1/2}", 0.5, Style::Dashed)
        .reference("ω/δφ", 1.0, Style::Solid);
    Figure::new(
        "a1a",
        format!("Fig A1(a): G′(ω), G″(ω) at γ={}", gamma.map(short).unwrap_or_default()),
        1,
        1,
        vec![Panel::new("(a)", "ω t_{0}", &format!("G′, G″ {STRESS}"))
            .with(raw)
            .note(format!("γ = {}", gamma.map(fmt).unwrap_or_default()))
            .key(vec![(Shape::Circle, Marker::Filled, "G′".into()), (Shape::Circle, Marker::Open, "G″".into())])
            .reference("ω^{1/2}", 0.5, Style::Dashed)
            .inset(inset)],
    )
    .coloured_by("δφ")
}

fn fig_a1b(c: &Context) -> Figure {
    let qs = |p: &SliceKey| p.protocol == Aqs::NAME && positive_dphi(p);
    let collapse = curve_series(
        c.curves,
        aqs::G_QS,
        qs,
        |p| 1.0 / p.point.dphi.unwrap_or(1.0),
        |p| 1.0 / p.point.dphi.unwrap_or(1.0).sqrt(),
        by_dphi,
        Marker::Filled,
    );
    let raw = curve_series(c.curves, aqs::G_QS, |p| p.protocol == Aqs::NAME, one, one, by_dphi, Marker::Filled);
    Figure::new(
        "a1b",
        "Fig A1(b): quasi-static modulus G_qs(γ)".into(),
        1,
        1,
        vec![Panel::new("(b)", "γ/δφ", &format!("G_{{qs}}/δφ^{{1/2}} {STRESS}"))
            .with(collapse)
            .reference_within("(γ/δφ)^{−1/2}", -0.5, 1.0, 30.0)
            .inset(Panel::new("", "γ", "G_{qs}").with(raw))],
    )
    .coloured_by("δφ")
}

fn fig_a3(c: &Context) -> Figure {
    let ds = c.ds;
    // the (ω, γ) closest to the paper's 1e-2, 1e-2 among those with fitted samples
    let fits = derived::jamming_offsets(ds);
    let fitted = |f: &&derived::Fit| f.seed.is_some() && f.parameter == "phi0";
    let omegas: Vec<f64> = fits.iter().filter(fitted).filter_map(|f| f.slice.point.omega).collect();
    let omega = c.sel.omega.or_else(|| closest(&omegas, 1e-2));
    let gammas: Vec<f64> = fits
        .iter()
        .filter(fitted)
        .filter(|f| f.slice.point.omega == omega)
        .filter_map(|f| f.slice.point.gamma)
        .collect();
    let gamma = c.sel.gamma.or_else(|| closest(&gammas, 1e-2));
    let mut panel = Panel::new("", "φ − φ_{0}", &format!("G′, G″ {STRESS}"))
        .note(format!(
            "ω t_{{0}} = {}, γ = {}; G′ filled, G″ open",
            omega.map(fmt).unwrap_or_default(),
            gamma.map(fmt).unwrap_or_default()
        ))
        .legend();
    for (quantity, name, beta, marker) in [
        (oscillatory::STORAGE_MODULUS, "G′", 1.2, Marker::Filled),
        (oscillatory::LOSS_MODULUS, "G″", 2.0, Marker::Open),
    ] {
        let mut series = Vec::new();
        for (i, f) in fits
            .iter()
            .filter(|f| {
                f.quantity == quantity
                    && f.parameter == "phi0"
                    && f.slice.point.omega == omega
                    && f.slice.point.gamma == gamma
            })
            .enumerate()
        {
            let Some(seed) = f.seed else { continue };
            let mut points: Vec<Point> = ds
                .usable(JobKind::Oscillatory)
                .filter(|s| s.job().seed == seed && s.job().point.omega == omega && s.job().point.gamma == gamma)
                .filter_map(|s| {
                    Some(Point {
                        x: ds.phi(seed, s.job().point.dphi?)? - f.value,
                        y: s.number(quantity)?,
                        se: 0.0,
                        n: 1,
                    })
                })
                .collect();
            points.sort_by(|a, b| a.x.total_cmp(&b.x));
            series.push(Series {
                label: format!("{name}, sample {seed}"),
                points,
                marker,
                shape: SHAPES[i % SHAPES.len()],
                colour: Colour::Index(i),
                last_by_fire: false,
            });
        }
        let sub =
            Panel::new("", "", "").with(series).reference(&format!("(φ − φ_{{0}})^{{{beta}}}"), beta, Style::Dashed);
        panel.series.extend(sub.series);
        panel.guides.extend(sub.guides);
    }
    Figure::new("a3", "Fig A3: vanishing of the moduli at φ0".into(), 1, 1, vec![panel])
}

fn fig_b1(c: &Context) -> Figure {
    let dphi = c.pick(JobKind::Modes, |j| j.point.dphi, c.sel.dphi, 1e-4);
    let keep = |p: &SliceKey| p.protocol == Modes::NAME && p.point.dphi == dphi;
    Figure::new(
        "b1",
        format!("Fig B1: eigenvalue density at δφ={}", dphi.map(short).unwrap_or_default()),
        1,
        1,
        vec![Panel::new("", "λ [ε D_{S}^{−2}]", "ρ(λ) [D_{S}^{2} ε^{−1}]")
            .with(curve_series(c.curves, modes::RHO_LAMBDA, keep, one, one, by_gamma, Marker::Filled))
            .note(format!("δφ = {}", dphi.map(fmt).unwrap_or_default()))
            .reference_within("λ^{−1/2}", -0.5, 0.0, 1e-1)
            .inset(Panel::new("", "Ω", "D(Ω)").with(curve_series(
                c.curves,
                modes::DOS_OMEGA,
                keep,
                one,
                one,
                by_gamma,
                Marker::Filled,
            )))],
    )
    .coloured_by("γ")
}

fn fig_b2(c: &Context) -> Figure {
    let dphi = c.pick(JobKind::Modes, |j| j.point.dphi, c.sel.dphi, 1e-4);
    let keep = |p: &SliceKey| p.protocol == Modes::NAME && p.point.dphi == dphi;
    let inv = |p: &SliceKey| p.point.gamma.map(|g| 1.0 / g).unwrap_or(1.0);
    let inv2 = |p: &SliceKey| p.point.gamma.map(|g| 1.0 / (g * g)).unwrap_or(1.0);
    let lambda = "λ [ε D_{S}^{−2}]";
    Figure::new(
        "b2",
        format!("Fig B2: mode weights at δφ={}", dphi.map(short).unwrap_or_default()),
        1,
        2,
        vec![
            Panel::new("(a)", lambda, "A(λ)/γ [ε]")
                .with(curve_series(c.curves, modes::A_LAMBDA, keep, one, inv, by_gamma, Marker::Filled))
                .note(format!("δφ = {}", dphi.map(fmt).unwrap_or_default())),
            Panel::new("(b)", lambda, "B(λ)/γ^{2} [D_{S}^{2}]")
                .with(curve_series(c.curves, modes::B_LAMBDA, keep, one, inv2, by_gamma, Marker::Filled))
                .reference("λ^{−1}", -1.0, Style::Dashed),
        ],
    )
    .coloured_by("γ")
}

/// A slice flag of `jamrheo plot`: its name, the selection's value, the job coordinate.
type Flag = (&'static str, fn(&Selection) -> Option<f64>, fn(&crate::engine::store::JobRecord) -> Option<f64>);

const DPHI: Flag = ("--dphi", |s| s.dphi, |j| j.point.dphi);
const OMEGA: Flag = ("--omega", |s| s.omega, |j| j.point.omega);
const AMPLITUDE: Flag = ("--amplitude", |s| s.gamma, |j| j.point.gamma);

/// The protocols figure `id` draws (the first holds its slices) and the flags that pick them.
fn needs(id: &str) -> (&'static [JobKind], &'static [Flag]) {
    use JobKind::{Aqs as A, Modes as M, Oscillatory as O, Step as S};
    match id {
        "2" => (&[O, S, A], &[DPHI, OMEGA]),
        "3" => (&[O], &[OMEGA]),
        "a3" => (&[O], &[OMEGA, AMPLITUDE]),
        "1" | "a1a" | "a2" => (&[O], &[]),
        "4" => (&[S], &[]),
        "5" | "6" => (&[S], &[DPHI]),
        "7" | "b1" | "b2" => (&[M], &[DPHI]),
        _ => (&[A], &[]),
    }
}

/// The values of a grid for a person: `1e-2, 3e-2`.
fn grid_text(grid: &[f64]) -> String {
    if grid.is_empty() {
        return "none: the campaign has no such jobs".into();
    }
    grid.iter().map(|v| short(*v)).collect::<Vec<_>>().join(", ")
}

/// [`figure`], refused when a chosen slice is off the campaign's grid (the error lists the
/// grid) or when the figure would hold no data point (the error names the missing jobs):
/// what `jamrheo plot` draws.
pub fn checked(id: &str, ds: &Dataset, curves: &[CurveAggregate], sel: Selection) -> Result<Figure, FigureError> {
    let figure = figure(id, ds, curves, sel)?;
    let (kinds, flags) = needs(figure.id);
    // Fig 2 takes its δφ from the oscillatory grid, else from the step grid
    let slice_kind = kinds.iter().copied().find(|k| ds.of(*k).next().is_some()).unwrap_or(kinds[0]);
    for (flag, chosen, coordinate) in flags {
        let Some(value) = chosen(&sel) else { continue };
        let kind = if *flag == "--dphi" { slice_kind } else { JobKind::Oscillatory };
        let grid = ds.grid(kind, *coordinate);
        if !grid.iter().any(|g| (g - value).abs() <= 1e-9 * g.abs().max(value.abs())) {
            let kind = kind.as_str();
            return Err(FigureError::OffGrid { figure: figure.id, flag, value, kind, grid: grid_text(&grid) });
        }
    }
    if figure.markers() == 0 {
        let names = kinds.iter().map(|k| k.as_str()).collect::<Vec<_>>().join(" or ");
        let usable: usize = kinds.iter().map(|k| ds.usable(*k).count()).sum();
        let missing = if usable == 0 {
            format!("the campaign has no usable {names} jobs (succeeded and stationary)")
        } else {
            format!("its {usable} usable {names} jobs give no plottable value at this slice")
        };
        return Err(FigureError::NoData { figure: figure.id, missing });
    }
    Ok(figure)
}

/// `figure` of the campaign in `ds`, whose averaged curves are `curves` ([`derived::curves`],
/// computed once by a caller that draws several figures).
pub fn figure(id: &str, ds: &Dataset, curves: &[CurveAggregate], sel: Selection) -> Result<Figure, FigureError> {
    let (_, build) =
        TABLE.iter().find(|(f, _)| f.eq_ignore_ascii_case(id)).ok_or_else(|| FigureError::Unknown(id.to_string()))?;
    Ok(build(&Context { ds, curves, sel }))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_table_lists_every_figure_in_order() {
        assert_eq!(TABLE.map(|(id, _)| id), FIGURES);
    }

    #[test]
    fn values_are_written_as_powers_of_ten() {
        assert_eq!(fmt(1e-4), "10^{−4}");
        assert_eq!(fmt(3e-3), "3×10^{−3}");
        assert_eq!(fmt(1.0), "1");
        assert_eq!(fmt(-1e-3), "−10^{−3}");
        assert_eq!(plain("G_{qs}/δφ^{1/2}"), "G_qs/δφ^1/2");
    }

    #[test]
    fn csv_holds_every_point_with_its_standard_error_and_count() {
        let s = |label: &str, pts: Vec<Point>| Series {
            label: label.into(),
            points: pts,
            marker: Marker::Filled,
            shape: Shape::Circle,
            colour: Colour::Black,
            last_by_fire: false,
        };
        let inset = Panel::new("", "x", "y").with(vec![s("f", vec![Point { x: 2.0, y: 0.5, se: 0.0, n: 1 }])]);
        let p = Panel::new("(a)", "x", "y")
            .with(vec![s("G_{qs}, δφ = 10^{−3}", vec![Point { x: 1.0, y: 0.25, se: 0.125, n: 3 }])])
            .inset(inset);
        let f = Figure::new("1", "t".into(), 1, 1, vec![p]);
        assert_eq!(
            f.csv(),
            "panel,series,x,y,se,n\n(a),\"G_qs, δφ = 10^−3\",1e0,2.5e-1,1.25e-1,3\n(a) inset,f,2e0,5e-1,0e0,1\n"
        );
        assert_eq!(f.markers(), 2);
    }

    #[test]
    fn a_figure_without_its_jobs_or_off_the_grid_is_refused_naming_what_is_missing() {
        let empty = Dataset::default();
        let e = checked("7", &empty, &[], Selection::default()).unwrap_err();
        assert_eq!(
            e.to_string(),
            "figure 7 has no data points: the campaign has no usable modes jobs (succeeded and stationary)"
        );
        let ds = fire_finished_step_runs();
        let curves = derived::curves(&ds);
        let e = checked("5", &ds, &curves, Selection { dphi: Some(0.5), ..Default::default() }).unwrap_err();
        assert_eq!(
            e.to_string(),
            "figure 5: --dphi = 0.5 is not on the grid of the campaign's step jobs (allowed: 1e-2)"
        );
        assert!(checked("5", &ds, &curves, Selection { dphi: Some(1e-2), ..Default::default() }).is_ok());
        // the report draws every figure, with data or not
        assert_eq!(figure("7", &empty, &[], Selection::default()).unwrap().markers(), 0);
    }

    /// Two step runs at δφ = 1e-2, γ = 1e-4, the second completed by FIRE at t = 100.
    fn fire_finished_step_runs() -> Dataset {
        let t: &[f64] = &[0.1, 1.0, 10.0, 100.0];
        let run = |seed, fire: bool| {
            let mut s = super::super::dataset::Sample::synthetic(
                JobKind::Step,
                seed,
                1e-2,
                1e-4,
                &[
                    (step::TIME, t),
                    (step::MODULUS, &[0.3, 0.2, 0.15, 0.1]),
                    (step::ENERGY, &[4e-9, 3e-9, 2e-9, 1e-9]),
                    (step::MEAN_FORCE, &[1e-6, 1e-7, 1e-8, 1e-9]),
                    (step::DISPLACEMENT, &[1e-5, 2e-5, 3e-5, 4e-5]),
                ],
            );
            s.numbers.insert(step::TERMINAL_BY_MINIMIZATION.into(), if fire { 1.0 } else { 0.0 });
            s
        };
        Dataset { samples: vec![run(1, false), run(2, true)] }
    }

    #[test]
    fn the_last_point_of_a_step_curve_finished_by_fire_is_marked_and_keyed() {
        let ds = fire_finished_step_runs();
        let curves = derived::curves(&ds);
        let f = figure("4", &ds, &curves, Selection::default()).unwrap();
        for p in &f.panels {
            assert_eq!(p.series.len(), 1, "{}", p.tag);
            assert!(p.series[0].last_by_fire, "{}: its last point is FIRE's", p.tag);
            assert_eq!(p.key, vec![(Shape::Diamond, Marker::Open, FIRE_KEY.to_string())]);
        }
        // neither run finished by FIRE: nothing marked, no key
        let mut ds = ds;
        ds.samples[1].numbers.insert(step::TERMINAL_BY_MINIMIZATION.into(), 0.0);
        let f = figure("4", &ds, &derived::curves(&ds), Selection::default()).unwrap();
        assert!(f.panels.iter().all(|p| !p.series[0].last_by_fire && p.key.is_empty()));
    }

    #[test]
    fn a_reference_touches_the_median_point() {
        let pts = (1..=5).map(|i| Point { x: i as f64, y: (i * i) as f64, se: 0.0, n: 1 }).collect();
        let s = Series {
            label: String::new(),
            points: pts,
            marker: Marker::Filled,
            shape: Shape::Circle,
            colour: Colour::Black,
            last_by_fire: false,
        };
        let r = anchored(&[s], 1.0, |_| true).unwrap();
        // through (3, 9) with slope 1: y = 3x from x = 1 to 5
        assert_eq!(r, vec![(1.0, 3.0), (5.0, 15.0)]);
    }
}
