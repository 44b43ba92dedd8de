//! The renderer of the paper's figures ([`crate::analysis::figures`]): SVG written here, at
//! print size (lengths in pt: one panel's plot area is 230 × 180 pt, text 12–14 pt), with real
//! sub- and superscripts, decade-only labels on log axes, a colour bar where the series are a
//! parameter (δφ or γ, one colour map for every figure), insets inside their panel, error bars
//! of ± one standard error and the paper's reference power laws. PDF is the same SVG converted
//! by svg2pdf, PNG the same SVG rasterised by resvg (text in the first sans-serif system font;
//! `.ci/deps` installs fonts-dejavu-core).
//!
//! Every data point is one `<use>` of a marker symbol, so a figure's points can be counted;
//! legend symbols are paths. Connecting lines are decimated (Ramer–Douglas–Peucker, 0.25 pt):
//! the file stays small (< 500 kB) while every data point stays.
//!
//! What a reader sees, and the SVG lets a test check:
//! - a figure is [`PAGE_WIDTH_PT`] wide at most by default, any width in [`WIDTH_RANGE`] on
//!   request ([`svg_at`], [`parse_width`]: 246pt is a Physical Review column); the plot areas
//!   follow the width, text keeps its size down to [`PLOT_W_MIN`]-wide plot areas;
//! - every id (marker symbols, clip paths) is prefixed `fig<id>-`: the report inlines all 13
//!   figures in one page, where a repeated id would resolve to another figure's element;
//! - an inset covers none of its panel's markers ([`place_inset`]; `<rect class="inset">`,
//!   the panel's markers inside `<g class="data">`);
//! - a colour parameter with at most [`DISCRETE_LEGEND_MAX`] values gets a discrete legend
//!   (`<g class="legend-discrete">`), more a colour bar (`<g class="colour-bar">`);
//! - the last point of a step curve that FIRE finished (the run's `O(∞)`, paper section IV) is
//!   a larger open diamond ([`figures::Series::last_by_fire`]).

use crate::analysis::figures::{self, Colour, Figure, Guide, Marker, Panel, Series, Shape, Style, SHAPES};
use std::fmt::Write as _;
use std::path::Path;
use thiserror::Error;

/// Why a figure could not be rendered.
#[derive(Debug, Error)]
pub enum RenderError {
    /// A PNG resolution outside [`DPI_RANGE`].
    #[error("--dpi = {0} is out of range (allowed: 36 … 2400)")]
    Dpi(f64),
    /// A `--width` that is not a length in [`WIDTH_RANGE`].
    #[error("--width = {0:?} is not a length from 144pt to 1440pt (e.g. 246pt, 510pt, 8.6cm, 3.4in)")]
    Width(String),
    /// The SVG could not be parsed or converted.
    #[error("{0}")]
    Convert(String),
}

/// The resolutions of a PNG, dots per inch.
pub const DPI_RANGE: std::ops::RangeInclusive<f64> = 36.0..=2400.0;

// ---- geometry (pt) ----
const PLOT_W: f64 = 230.0;
const PLOT_H: f64 = 180.0;
const LEFT: f64 = 64.0;
const RIGHT: f64 = 16.0;
const TOP: f64 = 28.0;
const BOTTOM: f64 = 46.0;
/// The strip right of the panels holding a colour bar.
const BAR_STRIP: f64 = 92.0;
const TICK_FONT: f64 = 13.0;
const LABEL_FONT: f64 = 14.0;
const TEXT_FONT: f64 = 12.5;
const INSET_FONT: f64 = 12.0;
const FONTS: &str = "DejaVu Sans, Liberation Sans, Arial, Helvetica, sans-serif";

/// Categorical palette (series that are not a parameter).
const PALETTE: [&str; 8] = ["#1f5fa8", "#d62728", "#2ca02c", "#9467bd", "#e68a00", "#646464", "#17a2b8", "#8c564b"];

/// The colour map over a parameter (log scale): blue → teal → green → orange → red, as the
/// paper orders its series (smallest blue, largest red).
fn colour_map(t: f64) -> String {
    const STOPS: [(f64, [f64; 3]); 5] = [
        (0.0, [40.0, 70.0, 165.0]),
        (0.25, [25.0, 150.0, 190.0]),
        (0.5, [40.0, 160.0, 60.0]),
        (0.75, [235.0, 150.0, 0.0]),
        (1.0, [210.0, 35.0, 40.0]),
    ];
    let t = if t.is_finite() { t.clamp(0.0, 1.0) } else { 0.5 };
    let i = STOPS.iter().rposition(|s| s.0 <= t).unwrap_or(0).min(STOPS.len() - 2);
    let (a, b) = (STOPS[i], STOPS[i + 1]);
    let u = (t - a.0) / (b.0 - a.0);
    let c: Vec<u8> = (0..3).map(|k| (a.1[k] + u * (b.1[k] - a.1[k])).round() as u8).collect();
    format!("#{:02x}{:02x}{:02x}", c[0], c[1], c[2])
}

/// A log range `[lo, hi]` of a colour parameter and the position of `v` in it.
#[derive(Clone, Copy)]
struct LogScale {
    lo: f64,
    hi: f64,
}

impl LogScale {
    fn of(values: &[f64]) -> Option<Self> {
        let v: Vec<f64> = values.iter().copied().filter(|v| v.is_finite() && *v > 0.0).collect();
        let lo = v.iter().copied().fold(f64::INFINITY, f64::min);
        let hi = v.iter().copied().fold(f64::NEG_INFINITY, f64::max);
        if !lo.is_finite() {
            return None;
        }
        Some(if hi / lo < 1.0001 { Self { lo: lo / 10f64.sqrt(), hi: hi * 10f64.sqrt() } } else { Self { lo, hi } })
    }
    fn t(&self, v: f64) -> f64 {
        (v / self.lo).ln() / (self.hi / self.lo).ln()
    }
}

fn colour_of(c: Colour, scale: Option<LogScale>) -> String {
    match c {
        Colour::Value(v) => scale.map(|s| colour_map(s.t(v))).unwrap_or_else(|| PALETTE[0].into()),
        Colour::Index(i) => PALETTE[i % PALETTE.len()].into(),
        Colour::Grey => "#7f7f7f".into(),
        Colour::Black => "#000000".into(),
    }
}

// ---- text ----

fn esc(s: &str) -> String {
    s.replace('&', "&amp;").replace('<', "&lt;").replace('>', "&gt;").replace('"', "&quot;")
}

/// Pieces of a label with their script level: 0 baseline, 1 superscript, −1 subscript.
fn pieces(s: &str) -> Vec<(String, i8)> {
    let mut out: Vec<(String, i8)> = Vec::new();
    let mut cur = String::new();
    let mut level = 0i8;
    let mut chars = s.chars().peekable();
    while let Some(c) = chars.next() {
        if (c == '^' || c == '_') && chars.peek() == Some(&'{') && level == 0 {
            chars.next();
            if !cur.is_empty() {
                out.push((std::mem::take(&mut cur), 0));
            }
            level = if c == '^' { 1 } else { -1 };
        } else if c == '}' && level != 0 {
            out.push((std::mem::take(&mut cur), level));
            level = 0;
        } else {
            cur.push(c);
        }
    }
    if !cur.is_empty() {
        out.push((cur, level));
    }
    out
}

/// Estimated width of a label at `size` (DejaVu Sans averages ≈ 0.6 em a glyph).
fn width(s: &str, size: f64) -> f64 {
    pieces(s).iter().map(|(t, l)| t.chars().count() as f64 * 0.6 * size * if *l == 0 { 1.0 } else { 0.7 }).sum()
}

/// A `<text>` element of label `s` with real sub- and superscripts.
fn text(x: f64, y: f64, s: &str, size: f64, anchor: &str, extra: &str) -> String {
    let mut out = format!(
        "<text x=\"{}\" y=\"{}\" font-size=\"{}\"{}{}>",
        n(x),
        n(y),
        n(size),
        if anchor == "start" { String::new() } else { format!(" text-anchor=\"{anchor}\"") },
        extra
    );
    let offset = |l: i8| match l {
        1 => -0.38 * size,
        -1 => 0.2 * size,
        _ => 0.0,
    };
    let mut prev = 0i8;
    for (t, l) in pieces(s) {
        if l == 0 && prev == 0 {
            out.push_str(&esc(&t));
        } else {
            let dy = offset(l) - offset(prev);
            let fs = if l == 0 { size } else { 0.7 * size };
            let _ = write!(out, "<tspan dy=\"{}\" font-size=\"{}\">{}</tspan>", n(dy), n(fs), esc(&t));
        }
        prev = l;
    }
    out.push_str("</text>");
    out
}

/// A coordinate with one decimal (0.1 pt is far below what print resolves).
fn n(v: f64) -> String {
    let s = format!("{v:.1}");
    s.strip_suffix(".0").map(str::to_string).unwrap_or(s)
}

// ---- axes ----

#[derive(Clone, Copy, Debug)]
struct Axis {
    lo: f64,
    hi: f64,
    log: bool,
}

impl Axis {
    fn frac(&self, v: f64) -> f64 {
        if self.log {
            (v / self.lo).ln() / (self.hi / self.lo).ln()
        } else {
            (v - self.lo) / (self.hi - self.lo)
        }
    }
    /// From the values to show: a log axis pads 5 % of its span either way and widens to whole
    /// decades when fewer than two decades would be labelled; a linear one pads 6 %.
    fn fit(values: &[f64], log: bool) -> Option<Self> {
        let v: Vec<f64> = values.iter().copied().filter(|x| x.is_finite() && (!log || *x > 0.0)).collect();
        let lo = v.iter().copied().fold(f64::INFINITY, f64::min);
        let hi = v.iter().copied().fold(f64::NEG_INFINITY, f64::max);
        if !lo.is_finite() {
            return None;
        }
        if log {
            let (a, b) = (lo.log10(), hi.log10());
            let (a, b) = if b - a < 1e-3 { (a - 0.5, b + 0.5) } else { (a - 0.05 * (b - a), b + 0.05 * (b - a)) };
            let (a, b) = if b.floor() - a.ceil() < 1.0 { (a.floor(), b.ceil().max(a.floor() + 1.0)) } else { (a, b) };
            Some(Self { lo: 10f64.powf(a), hi: 10f64.powf(b), log })
        } else {
            let pad = if hi > lo { 0.06 * (hi - lo) } else { 0.1 * hi.abs().max(1e-3) };
            Some(Self { lo: lo - pad, hi: hi + pad, log })
        }
    }
    /// Major ticks with their labels ("" for an unlabelled major tick; at most about
    /// `max_labels` labels), and minor ticks.
    fn ticks(&self, max_labels: usize) -> (Vec<(f64, String)>, Vec<f64>) {
        if self.log {
            let (a, b) = (self.lo.log10().ceil() as i32, self.hi.log10().floor() as i32);
            let decades = (b - a + 1).max(1);
            let every = ((decades as f64) / max_labels as f64).ceil().max(1.0) as i32;
            let major = (a..=b)
                .map(|d| {
                    (
                        10f64.powi(d),
                        if d.rem_euclid(every) == 0 { format!("10^{{{}}}", minus(d)) } else { String::new() },
                    )
                })
                .collect();
            let mut minor = Vec::new();
            if decades <= 8 {
                for d in (a - 1)..=b {
                    for m in 2..=9 {
                        let v = m as f64 * 10f64.powi(d);
                        if v > self.lo && v < self.hi {
                            minor.push(v);
                        }
                    }
                }
            }
            (major, minor)
        } else {
            let raw = (self.hi - self.lo) / max_labels.clamp(2, 5) as f64;
            let mag = 10f64.powf(raw.log10().floor());
            let step = [1.0, 2.0, 5.0, 10.0].iter().map(|m| m * mag).find(|s| *s >= raw).unwrap_or(10.0 * mag);
            let digits = (-(step.log10().floor())).max(0.0) as usize;
            let first = (self.lo / step).ceil() as i64;
            let last = (self.hi / step).floor() as i64;
            let major = (first..=last)
                .map(|k| {
                    let v = k as f64 * step;
                    let v = if v.abs() < step * 1e-9 { 0.0 } else { v };
                    (v, format!("{v:.digits$}").replace('-', "−"))
                })
                .collect();
            (major, Vec::new())
        }
    }
}

fn minus(d: i32) -> String {
    if d < 0 {
        format!("−{}", -d)
    } else {
        d.to_string()
    }
}

/// The axes of a panel from its data, guides and map.
fn axes(p: &Panel) -> Option<(Axis, Axis)> {
    let mut xs = Vec::new();
    let mut ys = Vec::new();
    for s in &p.series {
        for q in s.points.iter().filter(|q| p.drawable(q.x, q.y)) {
            xs.push(q.x);
            ys.push(q.y);
        }
    }
    for q in p.map.iter().filter(|q| p.drawable(q.0, q.1)) {
        xs.push(q.0);
        ys.push(q.1);
    }
    if xs.is_empty() {
        return None;
    }
    for g in &p.guides {
        match g {
            Guide::Horizontal { y, .. } => ys.push(*y),
            Guide::Vertical { x, .. } => xs.push(*x),
            Guide::Curve { .. } => {}
        }
    }
    Some((Axis::fit(&xs, p.x_log)?, Axis::fit(&ys, p.y_log)?))
}

/// A plot area on the page: its origin (upper left), size and axes.
#[derive(Clone, Copy)]
struct Frame {
    x0: f64,
    y0: f64,
    w: f64,
    h: f64,
    x: Axis,
    y: Axis,
}

impl Frame {
    fn at(&self, x: f64, y: f64) -> (f64, f64) {
        (self.x0 + self.x.frac(x) * self.w, self.y0 + (1.0 - self.y.frac(y)) * self.h)
    }
}

// ---- markers and lines ----

/// The marker symbol's id: shape and size ("c" circle, "s" square, …; "S" suffix: small).
fn marker_id(shape: Shape, small: bool) -> String {
    let c = match shape {
        Shape::Circle => "c",
        Shape::Square => "s",
        Shape::Triangle => "t",
        Shape::Diamond => "d",
        Shape::Pentagon => "p",
        Shape::Hexagon => "h",
    };
    format!("{c}{}", if small { "S" } else { "" })
}

/// The outline of a marker of radius `r` centred at the origin, as path data.
fn marker_path(shape: Shape, r: f64) -> String {
    let polygon = |k: usize, phase: f64, scale: f64| {
        let mut d = String::new();
        for i in 0..k {
            let a = phase + i as f64 * std::f64::consts::TAU / k as f64;
            let _ =
                write!(d, "{}{},{}", if i == 0 { "M" } else { "L" }, n(scale * r * a.cos()), n(scale * r * a.sin()));
        }
        d.push('Z');
        d
    };
    match shape {
        Shape::Circle => format!("M{},0A{r2},{r2} 0 1,0 {},0A{r2},{r2} 0 1,0 {},0Z", n(-r), n(r), n(-r), r2 = n(r)),
        Shape::Square => polygon(4, std::f64::consts::FRAC_PI_4, 1.2),
        Shape::Triangle => polygon(3, -std::f64::consts::FRAC_PI_2, 1.3),
        Shape::Diamond => polygon(4, 0.0, 1.3),
        Shape::Pentagon => polygon(5, -std::f64::consts::FRAC_PI_2, 1.15),
        Shape::Hexagon => polygon(6, 0.0, 1.1),
    }
}

const R_MARKER: f64 = 2.7;
const R_SMALL: f64 = 1.5;

/// The marker symbols, their ids prefixed `prefix`; `F`: the FIRE-completed last point.
fn defs(prefix: &str) -> String {
    let mut d = String::from("<defs>");
    for shape in SHAPES {
        for small in [false, true] {
            let _ = write!(
                d,
                "<path id=\"{prefix}{}\" d=\"{}\"/>",
                marker_id(shape, small),
                marker_path(shape, if small { R_SMALL } else { R_MARKER })
            );
        }
    }
    let _ = write!(d, "<path id=\"{prefix}F\" d=\"{}\"/>", marker_path(Shape::Diamond, 1.5 * R_MARKER));
    d.push_str("</defs>\n");
    d
}

/// Ramer–Douglas–Peucker: the vertices of `pts` that keep the polyline within `eps` of itself.
fn decimate(pts: &[(f64, f64)], eps: f64) -> Vec<(f64, f64)> {
    if pts.len() <= 2 {
        return pts.to_vec();
    }
    let mut keep = vec![false; pts.len()];
    keep[0] = true;
    keep[pts.len() - 1] = true;
    let mut stack = vec![(0, pts.len() - 1)];
    while let Some((a, b)) = stack.pop() {
        let (p, q) = (pts[a], pts[b]);
        let (dx, dy) = (q.0 - p.0, q.1 - p.1);
        let len = (dx * dx + dy * dy).sqrt();
        let mut best = (0.0, a);
        for (i, r) in pts.iter().enumerate().take(b).skip(a + 1) {
            let d = if len > 0.0 {
                ((r.0 - p.0) * dy - (r.1 - p.1) * dx).abs() / len
            } else {
                ((r.0 - p.0).powi(2) + (r.1 - p.1).powi(2)).sqrt()
            };
            if d > best.0 {
                best = (d, i);
            }
        }
        if best.0 > eps {
            keep[best.1] = true;
            stack.push((a, best.1));
            stack.push((best.1, b));
        }
    }
    pts.iter().zip(keep).filter(|(_, k)| *k).map(|(p, _)| *p).collect()
}

fn polyline(pts: &[(f64, f64)], attrs: &str) -> String {
    let pts = decimate(pts, 0.25);
    let mut d = String::new();
    for (i, p) in pts.iter().enumerate() {
        let _ = write!(d, "{}{} {}", if i == 0 { "M" } else { "L" }, n(p.0), n(p.1));
    }
    format!("<path fill=\"none\" d=\"{d}\" {attrs}/>\n")
}

fn dash(style: Style) -> &'static str {
    match style {
        Style::Solid => "",
        Style::Dashed => " stroke-dasharray=\"5 3\"",
        Style::Dotted => " stroke-dasharray=\"1.2 2.4\"",
    }
}

// ---- panels ----

/// What a figure's drawing shares: the colour scale of its series, the prefix that keeps its
/// ids (marker symbols, clip paths) unique in a page holding several figures, and a counter
/// of its clip paths.
struct Ctx<'a> {
    scale: Option<LogScale>,
    prefix: &'a str,
    clip: usize,
}

impl Ctx<'_> {
    /// A document-unique id: `fig4-k3`.
    fn id(&self, name: &str) -> String {
        format!("{}{name}", self.prefix)
    }
}

/// A box on the page (pt): upper left corner and size.
#[derive(Clone, Copy, Debug, PartialEq)]
struct Rect {
    x: f64,
    y: f64,
    w: f64,
    h: f64,
}

impl Rect {
    /// The box of size `w × h` in corner `c` of `f` (0 lower left, 1 lower right, 2 upper
    /// left, 3 upper right), `inset` pt from its edges.
    fn corner(f: &Frame, c: usize, w: f64, h: f64, inset: f64) -> Self {
        let x = if c % 2 == 1 { f.x0 + f.w - w - inset } else { f.x0 + inset };
        let y = if c >= 2 { f.y0 + inset } else { f.y0 + f.h - h - inset };
        Self { x, y, w, h }
    }
    /// How many of `points` lie within `margin` of the box.
    fn covers(&self, points: &[(f64, f64)], margin: f64) -> usize {
        points
            .iter()
            .filter(|p| {
                p.0 >= self.x - margin
                    && p.0 <= self.x + self.w + margin
                    && p.1 >= self.y - margin
                    && p.1 <= self.y + self.h + margin
            })
            .count()
    }
}

/// The corner of a `w × h` box inside `f` covering the fewest data points, skipping `taken`.
fn emptiest_corner(f: &Frame, points: &[(f64, f64)], w: f64, h: f64, taken: &[usize]) -> usize {
    let count = |c: usize| Rect::corner(f, c, w, h, 0.0).covers(points, 3.0);
    [3usize, 2, 1, 0].into_iter().filter(|c| !taken.contains(c)).min_by_key(|c| count(*c)).unwrap_or(3)
}

struct Drawn {
    svg: String,
    markers: usize,
}

/// A plot area: its top-left corner `(x, y)` and size `w × h` (pt).
#[derive(Clone, Copy, Debug)]
struct Area {
    x: f64,
    y: f64,
    w: f64,
    h: f64,
}

/// The page positions of the markers `p` draws on the axes of `f` (map cells included).
fn marker_points(p: &Panel, f: &Frame) -> Vec<(f64, f64)> {
    let mut v: Vec<(f64, f64)> =
        p.map.iter().filter(|q| p.drawable(q.0, q.1) && q.2 > 0.0).map(|q| f.at(q.0, q.1)).collect();
    for s in p.series.iter().filter(|s| s.marker != Marker::None) {
        v.extend(s.points.iter().filter(|q| p.drawable(q.x, q.y)).map(|q| f.at(q.x, q.y)));
    }
    v
}

/// How far (pt) an inset's box stays from every marker of its panel: a marker's radius and a
/// little air.
const INSET_CLEARANCE: f64 = 4.0;

/// Where an inset goes: its box (with room for its tick labels) and plot area.
#[derive(Clone, Copy, Debug)]
struct InsetPlace {
    frame: Rect,
    area: Area,
}

/// The inset's box at `size` (1: 42 % × 40 % of the panel's plot area) in corner `c` of `f`.
fn inset_box(f: &Frame, c: usize, size: f64) -> InsetPlace {
    let (iw, ih) = (size * 0.42 * f.w, size * 0.40 * f.h);
    let (pad_l, pad_b, pad_t, pad_r) = (50.0, 2.0 * INSET_FONT + 10.0, 6.0, 6.0);
    let frame = Rect::corner(f, c, pad_l + iw + pad_r, pad_t + ih + pad_b, 0.0);
    InsetPlace { frame, area: Area { x: frame.x + pad_l, y: frame.y + pad_t, w: iw, h: ih } }
}

/// Places an inset where it covers none of `p`'s markers: the first corner (upper right,
/// upper left, lower right, lower left) free at full size, else at 85 % or 70 %; when no
/// corner is free, the panel's y axis is widened (upwards or downwards, whichever side holds
/// fewer markers) until the band the inset needs is empty. Returns the inset's place and the
/// panel's frame, its y axis possibly widened.
fn place_inset(p: &Panel, f: Frame) -> (InsetPlace, Frame) {
    let points = marker_points(p, &f);
    for size in [1.0, 0.85, 0.7] {
        for c in [3, 2, 1, 0] {
            let b = inset_box(&f, c, size);
            if b.frame.covers(&points, INSET_CLEARANCE) == 0 {
                return (b, f);
            }
        }
    }
    let size = 0.85;
    let top = inset_box(&f, 3, size)
        .frame
        .covers(&points, INSET_CLEARANCE)
        .min(inset_box(&f, 2, size).frame.covers(&points, INSET_CLEARANCE));
    let bottom = inset_box(&f, 1, size)
        .frame
        .covers(&points, INSET_CLEARANCE)
        .min(inset_box(&f, 0, size).frame.covers(&points, INSET_CLEARANCE));
    let free_top = top <= bottom;
    let band = (inset_box(&f, 3, size).frame.h + INSET_CLEARANCE + 1.0) / f.h;
    let fractions: Vec<f64> = points.iter().map(|q| 1.0 - (q.1 - f.y0) / f.h).collect();
    let widened = Frame { y: f.y.widened(&fractions, band, free_top), ..f };
    let corners = if free_top { [3, 2] } else { [1, 0] };
    let points = marker_points(p, &widened);
    let c = corners.into_iter().min_by_key(|c| inset_box(&widened, *c, size).frame.covers(&points, INSET_CLEARANCE));
    (inset_box(&widened, c.unwrap_or(corners[0]), size), widened)
}

impl Axis {
    /// This axis widened so that values at the `fractions` of it keep clear of a band of
    /// `band` (a fraction of the axis) at its top (`top`) or bottom.
    fn widened(self, fractions: &[f64], band: f64, top: bool) -> Self {
        let u = |v: f64| if self.log { v.log10() } else { v };
        let v = |u: f64| if self.log { 10f64.powf(u) } else { u };
        let (lo, hi) = (u(self.lo), u(self.hi));
        let keep = 1.0 - band.clamp(0.0, 0.9);
        if top {
            let f_max = fractions.iter().copied().fold(0.0, f64::max);
            let hi2 = lo + (hi - lo) * f_max / keep;
            Self { hi: v(hi2.max(hi)), ..self }
        } else {
            let f_min = fractions.iter().copied().fold(1.0, f64::min);
            let lo2 = hi - (hi - lo) * (1.0 - f_min) / keep;
            Self { lo: v(lo2.min(lo)), ..self }
        }
    }
}

/// Draws panel `p` in the plot area `area`; `inset`: smaller text and markers.
fn panel(p: &Panel, area: Area, ctx: &mut Ctx, inset: bool) -> Drawn {
    let mut s = if inset { String::new() } else { head(p, area) };
    let Some((xa, ya)) = axes(p) else {
        s.push_str(&no_data(area));
        return Drawn { svg: s, markers: 0 };
    };
    let mut f = Frame { x0: area.x, y0: area.y, w: area.w, h: area.h, x: xa, y: ya };
    let place = p.inset.as_ref().map(|_| {
        let (place, widened) = place_inset(p, f);
        f = widened;
        place
    });
    s.push_str(&frame_and_ticks(p, &f, inset));
    let (data, screen) = data(p, &f, ctx, inset);
    s.push_str(&data.svg);
    let mut markers = data.markers;
    let mut taken = Vec::new();
    if let (Some(i), Some(place)) = (&p.inset, place) {
        taken.push(if place.frame.x > f.x0 + 1.0 { 1 } else { 0 } + if place.frame.y < f.y0 + 1.0 { 2 } else { 0 });
        let r = place.frame;
        let _ = writeln!(
            s,
            "<rect class=\"inset\" x=\"{}\" y=\"{}\" width=\"{}\" height=\"{}\" fill=\"#fff\"/>",
            n(r.x + 1.0),
            n(r.y + 1.0),
            n(r.w - 2.0),
            n(r.h - 2.0)
        );
        let d = panel(i, place.area, ctx, true);
        s.push_str(&d.svg);
        markers += d.markers;
    }
    s.push_str(&legend(p, &f, &screen, &taken, ctx.scale, inset));
    s.push_str(&map_bar(p, &f));
    Drawn { svg: s, markers }
}

/// The panel's letter and slice, above its plot area.
fn head(p: &Panel, a: Area) -> String {
    let head = match (p.tag.is_empty(), p.note.is_empty()) {
        (_, true) => p.tag.clone(),
        (true, false) => p.note.clone(),
        (false, false) => format!("{}  {}", p.tag, p.note),
    };
    if head.is_empty() {
        return String::new();
    }
    text(a.x, a.y - 9.0, &head, TEXT_FONT, "start", "") + "\n"
}

/// An empty frame saying "no data" (the report draws every figure, with data or not).
fn no_data(a: Area) -> String {
    format!(
        "<rect x=\"{}\" y=\"{}\" width=\"{}\" height=\"{}\" fill=\"none\" stroke=\"#000\"/>\n{}",
        n(a.x),
        n(a.y),
        n(a.w),
        n(a.h),
        text(a.x + a.w / 2.0, a.y + a.h / 2.0, "no data", TEXT_FONT, "middle", "")
    )
}

/// The frame, its inward ticks, the tick labels and the axis labels.
fn frame_and_ticks(p: &Panel, f: &Frame, inset: bool) -> String {
    let (x0, y0, w, h) = (f.x0, f.y0, f.w, f.h);
    let (tick_font, label_font) = if inset { (INSET_FONT, INSET_FONT) } else { (TICK_FONT, LABEL_FONT) };
    let mut s = format!(
        "<rect x=\"{}\" y=\"{}\" width=\"{}\" height=\"{}\" fill=\"none\" stroke=\"#000\" stroke-width=\"0.8\"/>\n",
        n(x0),
        n(y0),
        n(w),
        n(h)
    );
    let (mut ticks, mut labels) = (String::new(), String::new());
    let max_labels = if inset { 3 } else { 6 };
    let (xmaj, xmin) = f.x.ticks(max_labels);
    let (ymaj, ymin) = f.y.ticks(max_labels);
    for (v, major) in xmaj.iter().map(|m| (m.0, true)).chain(xmin.iter().map(|v| (*v, false))) {
        let (x, len) = (x0 + f.x.frac(v) * w, if major { 5.0 } else { 2.5 });
        let _ = write!(ticks, "M{} {}v-{}M{} {}v{}", n(x), n(y0 + h), n(len), n(x), n(y0), n(len));
    }
    for (v, l) in xmaj.iter().filter(|m| !m.1.is_empty()) {
        labels.push_str(&text(x0 + f.x.frac(*v) * w, y0 + h + tick_font + 4.0, l, tick_font, "middle", ""));
    }
    for (v, major) in ymaj.iter().map(|m| (m.0, true)).chain(ymin.iter().map(|v| (*v, false))) {
        let (y, len) = (y0 + (1.0 - f.y.frac(v)) * h, if major { 5.0 } else { 2.5 });
        let _ = write!(ticks, "M{} {}h{}M{} {}h-{}", n(x0), n(y), n(len), n(x0 + w), n(y), n(len));
    }
    let mut widest: f64 = 0.0;
    for (v, l) in ymaj.iter().filter(|m| !m.1.is_empty()) {
        let y = y0 + (1.0 - f.y.frac(*v)) * h;
        labels.push_str(&text(x0 - 4.0, y + 0.35 * tick_font, l, tick_font, "end", ""));
        widest = widest.max(width(l, tick_font));
    }
    let _ = writeln!(s, "<path d=\"{ticks}\" stroke=\"#000\" stroke-width=\"0.6\"/>");
    s.push_str(&labels);
    s.push('\n');
    s.push_str(&text(x0 + w / 2.0, y0 + h + tick_font + label_font + 8.0, &p.x_label, label_font, "middle", ""));
    let yl = x0 - widest - 8.0 - 0.3 * label_font;
    let rotate = format!(" transform=\"translate({},{}) rotate(-90)\"", n(yl), n(y0 + h / 2.0));
    s.push_str(&text(0.0, 0.0, &p.y_label, label_font, "middle", &rotate));
    s.push('\n');
    s
}

/// The panel's data clipped to its plot area (map cells, series, guides), its number of
/// markers, and their page positions. The group's class is `data` (`inset-data` in an inset).
fn data(p: &Panel, f: &Frame, ctx: &mut Ctx, inset: bool) -> (Drawn, Vec<(f64, f64)>) {
    ctx.clip += 1;
    let id = ctx.id(&format!("k{}", ctx.clip));
    let mut s = format!(
        "<clipPath id=\"{id}\"><rect x=\"{}\" y=\"{}\" width=\"{}\" height=\"{}\"/></clipPath>\n",
        n(f.x0),
        n(f.y0),
        n(f.w),
        n(f.h)
    );
    let class = if inset { "inset-data" } else { "data" };
    let _ = writeln!(s, "<g class=\"{class}\" clip-path=\"url(#{id})\">");
    let mut screen = Vec::new();
    s.push_str(&map_cells(p, f, ctx, &mut screen));
    for sr in &p.series {
        s.push_str(&series(p, sr, f, ctx, inset, &mut screen));
    }
    s.push_str(&guides(p, f, inset));
    s.push_str("</g>\n");
    (Drawn { svg: s, markers: screen.len() }, screen)
}

/// The cells of a map panel (Fig 3), each with a small marker at its centre.
fn map_cells(p: &Panel, f: &Frame, ctx: &Ctx, screen: &mut Vec<(f64, f64)>) -> String {
    let cells: Vec<(f64, f64, f64)> = p.map.iter().copied().filter(|q| p.drawable(q.0, q.1) && q.2 > 0.0).collect();
    if cells.is_empty() {
        return String::new();
    }
    let map_scale = LogScale::of(&cells.iter().map(|q| q.2).collect::<Vec<_>>());
    let distinct = |mut v: Vec<f64>| {
        v.sort_by(f64::total_cmp);
        v.dedup();
        v.len().max(1) as f64
    };
    let cw = 0.85 * f.w / distinct(cells.iter().map(|q| q.0).collect());
    let ch = 0.85 * f.h / distinct(cells.iter().map(|q| q.1).collect());
    let mut s = String::new();
    for q in &cells {
        let (x, y) = f.at(q.0, q.1);
        let c = map_scale.map(|m| colour_map(m.t(q.2))).unwrap_or_else(|| PALETTE[0].into());
        let _ = writeln!(
            s,
            "<rect x=\"{}\" y=\"{}\" width=\"{}\" height=\"{}\" fill=\"{c}\" fill-opacity=\"0.75\"/><use xlink:href=\"#{}\" x=\"{}\" y=\"{}\" fill=\"#000\"/>",
            n(x - cw / 2.0),
            n(y - ch / 2.0),
            n(cw),
            n(ch),
            ctx.id("cS"),
            n(x),
            n(y)
        );
        screen.push((x, y));
    }
    s
}

/// One series: its line, error bars (± one standard error) and one `<use>` per marker; the
/// last one a larger open diamond when FIRE finished it ([`figures::Series::last_by_fire`]).
fn series(p: &Panel, sr: &Series, f: &Frame, ctx: &Ctx, inset: bool, screen: &mut Vec<(f64, f64)>) -> String {
    let c = colour_of(sr.colour, ctx.scale);
    let pts: Vec<_> = sr.points.iter().filter(|q| p.drawable(q.x, q.y)).collect();
    if pts.is_empty() {
        return String::new();
    }
    let xy: Vec<(f64, f64)> = pts.iter().map(|q| f.at(q.x, q.y)).collect();
    let line_w = if sr.marker == Marker::None { 1.6 } else { 0.7 };
    let mut s = polyline(&xy, &format!("stroke=\"{c}\" stroke-width=\"{line_w}\""));
    if sr.marker == Marker::None {
        return s;
    }
    let mut bars = String::new();
    for (q, (x, _)) in pts.iter().zip(&xy) {
        if q.se > 0.0 && q.se.is_finite() {
            let lo = if p.y_log { (q.y - q.se).max(f.y.lo) } else { q.y - q.se };
            let (y1, y2) = (f.at(q.x, lo).1, f.at(q.x, q.y + q.se).1);
            if (y1 - y2).abs() > 0.8 {
                let _ = write!(bars, "M{} {}V{}", n(*x), n(y1), n(y2));
            }
        }
    }
    if !bars.is_empty() {
        let _ = writeln!(s, "<path d=\"{bars}\" stroke=\"{c}\" stroke-width=\"0.7\"/>");
    }
    let small = pts.len() > 40 || inset;
    let fill = if sr.marker == Marker::Filled { c.clone() } else { "#fff".into() };
    let _ = write!(s, "<g fill=\"{fill}\" stroke=\"{c}\" stroke-width=\"0.8\">");
    let mid = ctx.id(&marker_id(sr.shape, small));
    // the series' own last point, drawable: FIRE's minimum when the run was completed by it
    let fire = sr.last_by_fire && sr.points.last().is_some_and(|q| p.drawable(q.x, q.y));
    for (i, (x, y)) in xy.iter().enumerate() {
        if fire && i + 1 == xy.len() {
            let _ = write!(s, "<use xlink:href=\"#{}\" x=\"{}\" y=\"{}\" fill=\"#fff\"/>", ctx.id("F"), n(*x), n(*y));
        } else {
            let _ = write!(s, "<use xlink:href=\"#{mid}\" x=\"{}\" y=\"{}\"/>", n(*x), n(*y));
        }
    }
    s.push_str("</g>\n");
    screen.extend(xy);
    s
}

/// The guides of a panel (power laws, horizontal and vertical lines) with their labels.
fn guides(p: &Panel, f: &Frame, inset: bool) -> String {
    let (x0, y0, w, h) = (f.x0, f.y0, f.w, f.h);
    let (mut s, mut labels) = (String::new(), String::new());
    let font = if inset { INSET_FONT } else { TEXT_FONT };
    let mut curves_labelled = 0usize;
    for g in &p.guides {
        let (label, pts, style, colour) = match g {
            Guide::Curve { label, points, style } => (
                label,
                points.iter().filter(|q| p.drawable(q.0, q.1)).map(|q| f.at(q.0, q.1)).collect(),
                *style,
                "#000",
            ),
            Guide::Horizontal { label, y, style } => {
                let ys = f.at(f.x.lo, *y).1;
                (label, vec![(x0, ys), (x0 + w, ys)], *style, "#000")
            }
            Guide::Vertical { label, x, style } => {
                if !p.drawable(*x, if f.y.log { f.y.lo } else { 0.0 }) && f.x.log && *x <= 0.0 {
                    continue;
                }
                let xs = f.at(*x, f.y.lo).0;
                (label, vec![(xs, y0), (xs, y0 + h)], *style, PALETTE[1])
            }
        };
        let pts: Vec<(f64, f64)> = pts;
        if pts.len() < 2 {
            continue;
        }
        s.push_str(&polyline(&pts, &format!("stroke=\"{colour}\" stroke-width=\"1\"{}", dash(style))));
        if matches!(g, Guide::Curve { .. }) {
            curves_labelled += 1;
        }
        let (lx, ly, anchor) = guide_label_at(g, &pts, f, font, curves_labelled);
        let fill = format!(" fill=\"{colour}\"");
        labels.push_str(&text(lx, ly.clamp(y0 + font, y0 + h - 3.0), label, font, anchor, &fill));
        labels.push('\n');
    }
    s + &labels
}

/// Where a guide's label goes: a horizontal line's above its left end, a vertical line's
/// beside its top, a power law's at its end inside the frame — above the line where it rises,
/// below where it falls, successive power laws (`k`-th) one line apart.
fn guide_label_at(g: &Guide, pts: &[(f64, f64)], f: &Frame, font: f64, k: usize) -> (f64, f64, &'static str) {
    let end = pts[pts.len() - 1];
    match g {
        Guide::Horizontal { .. } => (f.x0 + 4.0, end.1 - 3.0, "start"),
        Guide::Vertical { .. } => (end.0 + 3.0, f.y0 + font + 2.0, "start"),
        Guide::Curve { .. } => {
            let rising = end.1 < pts[0].1;
            let shift = k.saturating_sub(1) as f64 * font;
            (end.0.min(f.x0 + f.w - 2.0), if rising { end.1 - 4.0 - shift } else { end.1 + font + shift }, "end")
        }
    }
}

/// A legend entry: label, colour, symbol, whether a line.
type Entry = (String, String, Option<(Shape, Marker)>, bool);

/// The legend (series labels) and key (symbols alone) of a panel, in the corner covering the
/// fewest markers (`screen`) that the inset has not `taken`.
fn legend(
    p: &Panel,
    f: &Frame,
    screen: &[(f64, f64)],
    taken: &[usize],
    scale: Option<LogScale>,
    inset: bool,
) -> String {
    let font = if inset { INSET_FONT } else { TEXT_FONT };
    let mut entries: Vec<Entry> = Vec::new();
    if p.legend {
        for sr in &p.series {
            if sr.points.iter().any(|q| p.drawable(q.x, q.y)) && !entries.iter().any(|e| e.0 == sr.label) {
                let sym = (sr.marker != Marker::None).then_some((sr.shape, sr.marker));
                entries.push((sr.label.clone(), colour_of(sr.colour, scale), sym, sr.marker == Marker::None));
            }
        }
    }
    for (shape, marker, label) in &p.key {
        entries.push((label.clone(), "#333".into(), Some((*shape, *marker)), false));
    }
    if entries.is_empty() {
        return String::new();
    }
    let line = 1.3 * font;
    let lw = 26.0 + entries.iter().map(|e| width(&e.0, font)).fold(0.0, f64::max) + 6.0;
    let lh = entries.len() as f64 * line + 6.0;
    let corner = emptiest_corner(f, screen, lw, lh, taken);
    let b = Rect::corner(f, corner, lw, lh, 3.0);
    let mut s = format!(
        "<rect x=\"{}\" y=\"{}\" width=\"{}\" height=\"{}\" fill=\"#fff\" fill-opacity=\"0.85\" stroke=\"#999\" stroke-width=\"0.5\"/>\n",
        n(b.x),
        n(b.y),
        n(lw),
        n(lh)
    );
    for (k, e) in entries.iter().enumerate() {
        s.push_str(&legend_entry(e, b.x, b.y + 3.0 + (k as f64 + 0.5) * line, font));
    }
    s
}

/// One legend line centred at height `cy`: a line or symbol at `x + 5 … 21`, the label after.
fn legend_entry((label, colour, sym, is_line): &Entry, x: f64, cy: f64, font: f64) -> String {
    let mut s = String::new();
    if *is_line {
        let _ = writeln!(s, "<path d=\"M{} {}h16\" stroke=\"{colour}\" stroke-width=\"1.6\"/>", n(x + 5.0), n(cy));
    }
    if let Some((shape, marker)) = sym {
        s.push_str(&symbol(x + 13.0, cy, *shape, *marker, colour));
    }
    s.push_str(&text(x + 26.0, cy + 0.35 * font, label, font, "start", ""));
    s.push('\n');
    s
}

/// A legend's symbol: a marker outline as a path (not a `<use>`: those are data points).
fn symbol(x: f64, y: f64, shape: Shape, marker: Marker, colour: &str) -> String {
    let fill = if marker == Marker::Filled { colour } else { "#fff" };
    format!(
        "<path transform=\"translate({},{})\" d=\"{}\" fill=\"{fill}\" stroke=\"{colour}\" stroke-width=\"0.8\"/>\n",
        n(x),
        n(y),
        marker_path(shape, R_MARKER)
    )
}

/// The colour bar of a map panel, right of it.
fn map_bar(p: &Panel, f: &Frame) -> String {
    let values: Vec<f64> = p.map.iter().map(|q| q.2).filter(|v| *v > 0.0).collect();
    let Some(m) = LogScale::of(&values) else { return String::new() };
    // labelled at the smallest and largest value when less than two decades are spanned
    let ends = [values.iter().copied().fold(f64::INFINITY, f64::min), values.iter().copied().fold(0.0, f64::max)];
    colour_bar(f.x0 + f.w + 14.0, f.y0, f.h, m, &p.map_label, &ends)
}

/// A vertical colour bar at `(x, y)`, `h` tall, over the log range of `m`: labelled decades
/// (or, when fewer than two decades fall inside, the `values` themselves) and a tick at every
/// value a series has.
fn colour_bar(x: f64, y: f64, h: f64, m: LogScale, name: &str, values: &[f64]) -> String {
    let mut s = String::from("<g class=\"colour-bar\">");
    let bw = 11.0;
    let steps = 48;
    for i in 0..steps {
        let t0 = i as f64 / steps as f64;
        let _ = write!(
            s,
            "<rect x=\"{}\" y=\"{}\" width=\"{}\" height=\"{}\" fill=\"{}\"/>",
            n(x),
            n(y + (1.0 - t0 - 1.0 / steps as f64) * h),
            n(bw),
            n(h / steps as f64 + 0.3),
            colour_map(t0 + 0.5 / steps as f64)
        );
    }
    let _ = writeln!(
        s,
        "<rect x=\"{}\" y=\"{}\" width=\"{}\" height=\"{}\" fill=\"none\" stroke=\"#000\" stroke-width=\"0.6\"/>",
        n(x),
        n(y),
        n(bw),
        n(h)
    );
    let axis = Axis { lo: m.lo, hi: m.hi, log: true };
    let (a, b) = (m.lo.log10().ceil() as i32, m.hi.log10().floor() as i32);
    let mut labelled: Vec<(f64, String)> = (a..=b).map(|d| (10f64.powi(d), format!("10^{{{}}}", minus(d)))).collect();
    if labelled.len() < 2 {
        labelled = values.iter().map(|v| (*v, figures::fmt(*v))).collect();
    }
    let mut ticks = String::new();
    for (v, l) in &labelled {
        let ty = y + (1.0 - axis.frac(*v)) * h;
        let _ = write!(ticks, "M{} {}h4", n(x + bw), n(ty));
        s.push_str(&text(x + bw + 6.0, ty + 0.35 * TICK_FONT, l, TICK_FONT, "start", ""));
    }
    for v in values {
        let ty = y + (1.0 - axis.frac(*v)) * h;
        let _ = write!(ticks, "M{} {}h{}", n(x), n(ty), n(bw));
    }
    let _ = writeln!(s, "<path d=\"{ticks}\" stroke=\"#000\" stroke-width=\"0.8\"/>");
    s.push_str(&text(x + bw / 2.0, y - 8.0, name, LABEL_FONT, "middle", ""));
    s.push_str("</g>\n");
    s
}

/// The most values of a colour parameter shown as a discrete legend (one symbol per value)
/// instead of a colour bar.
pub const DISCRETE_LEGEND_MAX: usize = 4;

/// A discrete legend at `(x, y)`: the parameter's name, then one filled circle in each
/// value's colour with the value beside it.
fn discrete_legend(x: f64, y: f64, m: LogScale, name: &str, values: &[f64]) -> String {
    let mut s = String::from("<g class=\"legend-discrete\">\n");
    s.push_str(&text(x + 6.0, y - 8.0, name, LABEL_FONT, "middle", ""));
    s.push('\n');
    for (k, v) in values.iter().enumerate() {
        let cy = y + 8.0 + k as f64 * 1.5 * TICK_FONT;
        s.push_str(&symbol(x + 6.0, cy, Shape::Circle, Marker::Filled, &colour_map(m.t(*v))));
        s.push_str(&text(x + 16.0, cy + 0.35 * TICK_FONT, &figures::fmt(*v), TICK_FONT, "start", ""));
        s.push('\n');
    }
    s.push_str("</g>\n");
    s
}

// ---- the figure ----

/// A figure's column and page widths (pt): Physical Review's (one column of two, a page).
pub const COLUMN_WIDTH_PT: f64 = 246.0;
pub const PAGE_WIDTH_PT: f64 = 510.0;
/// The widths a figure may be given (pt): 2 … 20 inches.
pub const WIDTH_RANGE: std::ops::RangeInclusive<f64> = 144.0..=1440.0;
/// The narrowest plot area (user units) before the whole drawing is scaled down instead.
const PLOT_W_MIN: f64 = 150.0;

/// How a figure fills its width: the plot area's size (user units; text keeps its size), the
/// drawing's size (user units) and how many pt a user unit is.
#[derive(Clone, Copy, Debug, PartialEq)]
struct Layout {
    plot_w: f64,
    plot_h: f64,
    strip: f64,
    width: f64,
    height: f64,
    pt: f64,
}

/// The layout of `figure` at `width` pt (default: its natural width — plot areas 230 × 180 —
/// capped at [`PAGE_WIDTH_PT`]): the plot areas grow or shrink to fill the width, down to
/// [`PLOT_W_MIN`] wide; narrower still, the whole drawing is scaled (text included).
fn layout(figure: &Figure, scale: Option<LogScale>, width: Option<f64>) -> Layout {
    let has_map = figure.panels.iter().any(|p| !p.map.is_empty());
    let strip = if scale.is_some() || has_map { BAR_STRIP } else { 0.0 };
    let cols = figure.columns.max(1) as f64;
    let fixed = cols * (LEFT + RIGHT) + strip + 4.0;
    let target = width.unwrap_or((fixed + cols * PLOT_W).min(PAGE_WIDTH_PT));
    let narrowest = fixed + cols * PLOT_W_MIN;
    let (pt, plot_w) =
        if target >= narrowest { (1.0, (target - fixed) / cols) } else { (target / narrowest, PLOT_W_MIN) };
    let plot_h = plot_w * PLOT_H / PLOT_W;
    let height = figure.rows as f64 * (TOP + plot_h + BOTTOM) + 4.0;
    Layout { plot_w, plot_h, strip, width: fixed + cols * plot_w, height, pt }
}

/// A length for `--width`: a number with a unit (`pt`, `bp`, `in`, `cm`, `mm`, `px` at 96 per
/// inch) or a bare number of pt; returned in pt, within [`WIDTH_RANGE`].
pub fn parse_width(s: &str) -> Result<f64, RenderError> {
    let t = s.trim();
    let split = t.find(|c: char| c.is_ascii_alphabetic()).unwrap_or(t.len());
    let (number, unit) = t.split_at(split);
    let per = match unit.trim().to_ascii_lowercase().as_str() {
        "" | "pt" | "bp" => 1.0,
        "in" => 72.0,
        "cm" => 72.0 / 2.54,
        "mm" => 72.0 / 25.4,
        "px" => 0.75,
        _ => return Err(RenderError::Width(s.to_string())),
    };
    let pt = number.trim().parse::<f64>().map_err(|_| RenderError::Width(s.to_string()))? * per;
    if !WIDTH_RANGE.contains(&pt) {
        return Err(RenderError::Width(s.to_string()));
    }
    Ok(pt)
}

/// `figure` as an SVG document at its default width ([`svg_at`]).
pub fn svg(figure: &Figure) -> (String, usize) {
    svg_at(figure, None)
}

/// `figure` as an SVG document `width` pt wide (default: [`layout`]'s), its ids prefixed
/// `fig<id>-` so that several figures can share a page; also the number of data points drawn.
pub fn svg_at(figure: &Figure, width: Option<f64>) -> (String, usize) {
    let scale = figure.colour_by.as_ref().and_then(|c| LogScale::of(&c.values));
    let l = layout(figure, scale, width);
    let (w, h) = (l.width, l.height);
    let prefix = format!("fig{}-", figure.id);
    let mut s = format!(
        "<svg xmlns=\"http://www.w3.org/2000/svg\" xmlns:xlink=\"http://www.w3.org/1999/xlink\" width=\"{}pt\" height=\"{}pt\" viewBox=\"0 0 {} {}\" font-family=\"{FONTS}\">\n<title>{}</title>\n",
        n(w * l.pt),
        n(h * l.pt),
        n(w),
        n(h),
        esc(&figure.title)
    );
    s.push_str(&defs(&prefix));
    let _ = writeln!(s, "<rect width=\"{}\" height=\"{}\" fill=\"#fff\"/>", n(w), n(h));
    let mut ctx = Ctx { scale, prefix: &prefix, clip: 0 };
    let mut markers = 0;
    let (cell_w, cell_h) = (LEFT + l.plot_w + RIGHT, TOP + l.plot_h + BOTTOM);
    for (i, p) in figure.panels.iter().enumerate() {
        let (r, c) = (i / figure.columns, i % figure.columns);
        let area = Area { x: c as f64 * cell_w + LEFT, y: r as f64 * cell_h + TOP, w: l.plot_w, h: l.plot_h };
        let d = panel(p, area, &mut ctx, false);
        s.push_str(&d.svg);
        markers += d.markers;
    }
    if let (Some(m), Some(cb)) = (scale, &figure.colour_by) {
        let x = figure.columns as f64 * cell_w + 8.0;
        if cb.values.len() <= DISCRETE_LEGEND_MAX {
            s.push_str(&discrete_legend(x, TOP, m, &cb.name, &cb.values));
        } else {
            s.push_str(&colour_bar(x, TOP, l.plot_h, m, &cb.name, &cb.values));
        }
    }
    s.push_str("</svg>\n");
    (s, markers)
}

/// The parsed SVG with system fonts (sans-serif: DejaVu Sans, Liberation Sans, Arial or Noto
/// Sans, whichever is installed first), 1 user unit = 1 pt.
fn tree(svg: &str) -> Result<resvg::usvg::Tree, RenderError> {
    let mut opt = resvg::usvg::Options { dpi: 72.0, ..Default::default() };
    let fonts = opt.fontdb_mut();
    fonts.load_system_fonts();
    let families: Vec<String> = fonts.faces().flat_map(|f| f.families.iter().map(|x| x.0.clone())).collect();
    if let Some(f) = ["DejaVu Sans", "Liberation Sans", "Arial", "Noto Sans"]
        .iter()
        .find(|f| families.iter().any(|x| x == *f))
        .map(|f| f.to_string())
        .or_else(|| families.first().cloned())
    {
        fonts.set_sans_serif_family(f);
    }
    resvg::usvg::Tree::from_str(svg, &opt).map_err(|x| RenderError::Convert(format!("parsing the SVG: {x}")))
}

/// Rasterises an SVG document to PNG at `dpi` dots per inch (resvg).
pub fn png(svg: &str, dpi: f64) -> Result<Vec<u8>, RenderError> {
    if !DPI_RANGE.contains(&dpi) {
        return Err(RenderError::Dpi(dpi));
    }
    let tree = tree(svg)?;
    let size = tree.size();
    let k = (dpi / 72.0) as f32;
    let (pw, ph) = ((size.width() * k).ceil() as u32, (size.height() * k).ceil() as u32);
    let mut pixmap = resvg::tiny_skia::Pixmap::new(pw, ph).ok_or_else(|| RenderError::Convert("empty image".into()))?;
    pixmap.fill(resvg::tiny_skia::Color::WHITE);
    resvg::render(&tree, resvg::tiny_skia::Transform::from_scale(k, k), &mut pixmap.as_mut());
    pixmap.encode_png().map_err(|x| RenderError::Convert(format!("encoding PNG: {x}")))
}

/// Converts an SVG document to PDF (svg2pdf; text embedded as font subsets), page at print size.
pub fn pdf(svg: &str) -> Result<Vec<u8>, RenderError> {
    let tree = tree(svg)?;
    svg2pdf::to_pdf(&tree, svg2pdf::ConversionOptions::default(), svg2pdf::PageOptions { dpi: 72.0 })
        .map_err(|x| RenderError::Convert(format!("converting to PDF: {x}")))
}

/// The output format named by a file's extension.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Format {
    Svg,
    Pdf,
    Png,
}

impl Format {
    pub fn of(path: &Path) -> Option<Self> {
        match path.extension().and_then(|x| x.to_str()).map(str::to_ascii_lowercase).as_deref() {
            Some("svg") => Some(Self::Svg),
            Some("pdf") => Some(Self::Pdf),
            Some("png") => Some(Self::Png),
            _ => None,
        }
    }
}

/// `figure` in `format`, `width` pt wide ([`svg_at`]); also the number of data points drawn.
pub fn render(figure: &Figure, format: Format, dpi: f64, width: Option<f64>) -> Result<(Vec<u8>, usize), RenderError> {
    let (svg, n) = svg_at(figure, width);
    let bytes = match format {
        Format::Svg => svg.into_bytes(),
        Format::Pdf => pdf(&svg)?,
        Format::Png => png(&svg, dpi)?,
    };
    Ok((bytes, n))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn scripts_become_shifted_smaller_tspans() {
        let t = text(0.0, 0.0, "ω^{1/2}G_{qs}", 10.0, "start", "");
        assert_eq!(
            t,
            "<text x=\"0\" y=\"0\" font-size=\"10\">ω<tspan dy=\"-3.8\" font-size=\"7\">1/2</tspan>\
             <tspan dy=\"3.8\" font-size=\"10\">G</tspan><tspan dy=\"2\" font-size=\"7\">qs</tspan></text>"
        );
        assert_eq!(
            pieces("t^{−3/4} end"),
            vec![("t".to_string(), 0i8), ("−3/4".to_string(), 1), (" end".to_string(), 0)]
        );
    }

    #[test]
    fn log_axes_label_decades_only() {
        let a = Axis::fit(&[0.012, 0.09], true).unwrap();
        let (major, _) = a.ticks(6);
        // less than a decade of data widens to whole decades
        assert_eq!(major.iter().map(|m| m.1.as_str()).collect::<Vec<_>>(), vec!["10^{−2}", "10^{−1}"]);
        let a = Axis::fit(&[1e-12, 1.0], true).unwrap();
        let labelled: Vec<String> = a.ticks(6).0.into_iter().map(|m| m.1).filter(|l| !l.is_empty()).collect();
        assert!(labelled.len() <= 7 && labelled.iter().all(|l| l.starts_with("10^{")), "{labelled:?}");
    }

    #[test]
    fn decimation_drops_collinear_vertices_only() {
        let line: Vec<(f64, f64)> = (0..100).map(|i| (i as f64, 2.0 * i as f64)).collect();
        assert_eq!(decimate(&line, 0.25), vec![(0.0, 0.0), (99.0, 198.0)]);
        let corner = vec![(0.0, 0.0), (1.0, 0.0), (2.0, 0.0), (2.0, 5.0)];
        assert_eq!(decimate(&corner, 0.25), vec![(0.0, 0.0), (2.0, 0.0), (2.0, 5.0)]);
    }

    fn series(points: Vec<(f64, f64)>, colour: Colour, last_by_fire: bool) -> Series {
        Series {
            label: "s".into(),
            points: points.into_iter().map(|(x, y)| figures::Point { x, y, se: 0.0, n: 1 }).collect(),
            marker: Marker::Filled,
            shape: Shape::Circle,
            colour,
            last_by_fire,
        }
    }

    fn panel_of(series: Vec<Series>, inset: Option<Panel>) -> Panel {
        Panel {
            tag: "(a)".into(),
            note: String::new(),
            x_label: "t".into(),
            y_label: "G".into(),
            x_log: true,
            y_log: true,
            series,
            guides: Vec::new(),
            map: Vec::new(),
            map_label: String::new(),
            legend: false,
            inset: inset.map(Box::new),
            key: Vec::new(),
        }
    }

    fn figure_of(id: &'static str, panels: Vec<Panel>, columns: usize) -> Figure {
        Figure { id, title: "t".into(), rows: 1, columns, panels, colour_by: None }
    }

    #[test]
    fn ids_carry_the_figure_and_a_fire_finished_last_point_is_a_diamond() {
        let line: Vec<(f64, f64)> = (1..=5).map(|i| (10f64.powi(i), 1.0 / i as f64)).collect();
        let f = figure_of("4", vec![panel_of(vec![series(line, Colour::Index(0), true)], None)], 1);
        let (svg, n) = svg(&f);
        assert_eq!(n, 5);
        assert_eq!(svg.matches("<use ").count(), 5, "one <use> per point");
        assert_eq!(svg.matches("xlink:href=\"#fig4-F\"").count(), 1, "the last point only");
        assert!(svg.contains("<path id=\"fig4-c\"") && svg.contains("<clipPath id=\"fig4-k1\">"));
        let ids: Vec<&str> = svg.split(" id=\"").skip(1).map(|s| s.split('"').next().unwrap()).collect();
        assert!(ids.iter().all(|i| i.starts_with("fig4-")), "{ids:?}");
    }

    #[test]
    fn an_inset_with_no_free_corner_widens_the_axis_until_it_covers_no_marker() {
        // a 7 × 7 grid of markers over the whole plot area: every corner is taken
        let grid: Vec<(f64, f64)> =
            (0..49).map(|k| (10f64.powf((k % 7) as f64 / 2.0), 10f64.powf((k / 7) as f64 / 2.0))).collect();
        let inset = panel_of(vec![series(vec![(1.0, 1.0), (10.0, 0.1)], Colour::Black, false)], None);
        let p = panel_of(vec![series(grid, Colour::Black, false)], Some(inset));
        let (x, y) = axes(&p).unwrap();
        let f = Frame { x0: 64.0, y0: 28.0, w: 230.0, h: 180.0, x, y };
        let (place, widened) = place_inset(&p, f);
        assert!(widened.y.hi > f.y.hi || widened.y.lo < f.y.lo, "the y axis is widened");
        assert_eq!(place.frame.covers(&marker_points(&p, &widened), INSET_CLEARANCE - 0.01), 0);
        // a free corner is taken as it is
        let few = panel_of(vec![series(vec![(1.0, 1.0), (10.0, 0.5), (100.0, 0.2)], Colour::Black, false)], None);
        let few = Panel { inset: p.inset.clone(), ..few };
        let (x, y) = axes(&few).unwrap();
        let f = Frame { x0: 64.0, y0: 28.0, w: 230.0, h: 180.0, x, y };
        let (place, same) = place_inset(&few, f);
        assert_eq!((same.y.lo, same.y.hi), (f.y.lo, f.y.hi));
        assert_eq!(place.frame.covers(&marker_points(&few, &f), INSET_CLEARANCE), 0);
    }

    #[test]
    fn widths_are_lengths_and_a_two_column_figure_fits_the_page_by_default() {
        assert_eq!(parse_width("246pt").unwrap(), 246.0);
        assert_eq!(parse_width("510").unwrap(), 510.0);
        assert_eq!(parse_width("2in").unwrap(), 144.0);
        assert!((parse_width("8.6cm").unwrap() - 243.78).abs() < 0.01);
        assert_eq!(parse_width("680px").unwrap(), 510.0);
        for bad in ["10pt", "2000pt", "wide", "3furlong", ""] {
            assert!(matches!(parse_width(bad), Err(RenderError::Width(_))), "{bad}");
        }
        let p = || panel_of(vec![series(vec![(1.0, 1.0), (10.0, 0.5)], Colour::Black, false)], None);
        let two = figure_of("1", vec![p(), p()], 2);
        let width = |svg: &str| svg.split("width=\"").nth(1).unwrap().split('"').next().unwrap().to_string();
        assert_eq!(width(&svg(&two).0), "510pt", "716 pt before");
        assert_eq!(width(&svg_at(&two, Some(COLUMN_WIDTH_PT)).0), "246pt");
        assert_eq!(width(&svg(&figure_of("6", vec![p()], 1)).0), "314pt", "one column: its natural width");
        // text keeps its size down to a 150 pt plot area, then everything scales
        let l = layout(&two, None, Some(COLUMN_WIDTH_PT));
        assert_eq!((l.plot_w, l.width), (PLOT_W_MIN, 464.0));
        assert!((l.pt - 246.0 / 464.0).abs() < 1e-12);
        let l = layout(&two, None, Some(PAGE_WIDTH_PT));
        assert_eq!((l.pt, l.plot_w), (1.0, 173.0));
    }

    #[test]
    fn the_colour_map_runs_blue_to_red() {
        assert_eq!(colour_map(0.0), "#2846a5");
        assert_eq!(colour_map(1.0), "#d22328");
        assert_eq!(colour_map(0.5), "#28a03c");
    }
}
