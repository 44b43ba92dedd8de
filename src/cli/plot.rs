//! `jamrheo plot FIGURE --campaign C --out FILE.svg|FILE.png` (issue 8): draws a figure of
//! `analysis::figures` with plotters' SVG backend (no system fonts needed); PNG is the same
//! SVG rasterised by resvg (text in the first sans-serif system font; `.ci/deps` installs
//! fonts-dejavu-core). Log axes where the paper has them, error bars (± one standard error),
//! legends, the reference power laws as dashed lines. Every data point is one `<circle>` of
//! radius 3 in the SVG (filled or open), so a figure's points can be counted.

use super::db::DbArgs;
use super::query;
use anyhow::{anyhow, bail, Context, Result};
use jamrheo::analysis::dataset::Dataset;
use jamrheo::analysis::derived;
use jamrheo::analysis::figures::{self, Figure, Guide, Marker, Panel, Selection, Style, FIGURES};
use jamrheo::engine::store::JobFilter;
use plotters::coord::ranged1d::{AsRangedCoord, ValueFormatter};
use plotters::prelude::*;
use std::path::PathBuf;

/// `jamrheo plot` flags.
#[derive(clap::Args, Clone, Debug)]
pub struct PlotArgs {
    /// Figure: 1, 2, 3, 4, 5, 6, 7, a1a, a1b, a2, a3, b1, b2 (the paper's numbering).
    pub figure: String,
    #[command(flatten)]
    pub db: DbArgs,
    /// The campaign.
    #[arg(long)]
    pub campaign: String,
    /// Output file: .svg or .png.
    #[arg(long)]
    pub out: PathBuf,
    /// δφ of the one-δφ figures (2, 5, 6, 7, b1, b2); default: the grid value closest to 1e-4.
    #[arg(long, allow_hyphen_values = true)]
    pub dphi: Option<f64>,
    /// ω of the one-ω figures (2, 3, a3); default: the grid value closest to 1e-2.
    #[arg(long)]
    pub omega: Option<f64>,
    /// γ of Fig A3; default: the grid value closest to 1e-2.
    #[arg(long)]
    pub gamma: Option<f64>,
}

const COLOURS: [RGBColor; 8] = [
    RGBColor(31, 119, 180),
    RGBColor(214, 39, 40),
    RGBColor(44, 160, 44),
    RGBColor(148, 103, 189),
    RGBColor(255, 127, 14),
    RGBColor(100, 100, 100),
    RGBColor(23, 190, 207),
    RGBColor(140, 86, 75),
];

fn e<E: std::fmt::Debug>(x: E) -> anyhow::Error {
    anyhow!("drawing: {x:?}")
}

/// A tick label: four decimals at most between 1e-2 and 1e3 (trailing zeros dropped), else
/// one significant digit in exponent form.
fn tick(v: f64) -> String {
    if v == 0.0 {
        "0".into()
    } else if (1e-2..1e3).contains(&v.abs()) {
        let s = format!("{v:.4}");
        s.trim_end_matches('0').trim_end_matches('.').to_string()
    } else {
        format!("{v:.0e}")
    }
}

/// The legend's corner: the one of the four with the fewest data points near it (axes scaled
/// to [0, 1], logarithmically where the axis is).
fn legend_corner(p: &Panel, b: (f64, f64, f64, f64)) -> SeriesLabelPosition {
    let unit = |v: f64, lo: f64, hi: f64, log: bool| if log { (v / lo).ln() / (hi / lo).ln() } else { (v - lo) / (hi - lo) };
    let mut counts = [0usize; 4];
    for q in p.series.iter().flat_map(|s| s.points.iter().map(|q| (q.0, q.1))).chain(p.map.iter().map(|q| (q.0, q.1))) {
        let (u, v) = (unit(q.0, b.0, b.1, p.x_log), unit(q.1, b.2, b.3, p.y_log));
        if !(u.is_finite() && v.is_finite()) {
            continue;
        }
        let right = usize::from(u > 0.5);
        let upper = usize::from(v > 0.5);
        if (u - 0.5).abs() > 0.15 || (v - 0.5).abs() > 0.15 {
            counts[2 * upper + right] += 1;
        }
    }
    let best = (0..4).min_by_key(|i| (counts[*i], [2, 3, 0, 1].iter().position(|x| x == i))).unwrap_or(3);
    [SeriesLabelPosition::LowerLeft, SeriesLabelPosition::LowerRight, SeriesLabelPosition::UpperLeft, SeriesLabelPosition::UpperRight][best].clone()
}

/// The drawable points of a panel and their bounds (padded; a decade either way when flat).
fn bounds(p: &Panel) -> Option<(f64, f64, f64, f64)> {
    let ok = |x: f64, log: bool| x.is_finite() && (!log || x > 0.0);
    let mut xs: Vec<f64> = Vec::new();
    let mut ys: Vec<f64> = Vec::new();
    for s in &p.series {
        for q in s.points.iter().filter(|q| ok(q.0, p.x_log) && ok(q.1, p.y_log)) {
            xs.push(q.0);
            ys.push(q.1);
        }
    }
    for q in p.map.iter().filter(|q| ok(q.0, p.x_log) && ok(q.1, p.y_log)) {
        xs.push(q.0);
        ys.push(q.1);
    }
    for g in &p.guides {
        match g {
            Guide::Horizontal { y, .. } => ys.push(*y),
            Guide::Vertical { x, .. } if ok(*x, p.x_log) => xs.push(*x),
            _ => {}
        }
    }
    if xs.is_empty() || ys.is_empty() {
        return None;
    }
    let range = |v: &[f64], log: bool| {
        let (lo, hi) = v.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), x| (a.min(*x), b.max(*x)));
        if log {
            let (lo, hi) = if hi / lo < 1.01 { (lo / 10.0, hi * 10.0) } else { (lo, hi) };
            (lo / 1.6, hi * 1.6)
        } else {
            let pad = if hi > lo { 0.08 * (hi - lo) } else { 0.1 * hi.abs().max(1e-3) };
            (lo - pad, hi + pad)
        }
    };
    let (x0, x1) = range(&xs, p.x_log);
    let (y0, y1) = range(&ys, p.y_log);
    Some((x0, x1, y0, y1))
}

fn heat(t: f64) -> RGBColor {
    let t = t.clamp(0.0, 1.0);
    let c = HSLColor(0.66 * (1.0 - t), 0.85, 0.45).to_rgba();
    RGBColor(c.0, c.1, c.2)
}

/// Draws one panel; returns the markers drawn.
fn panel<DB: DrawingBackend>(area: &DrawingArea<DB, plotters::coord::Shift>, p: &Panel) -> Result<usize>
where
    DB::ErrorType: 'static,
{
    let Some((x0, x1, y0, y1)) = bounds(p) else {
        area.titled(&format!("{}: no data", p.title), ("sans-serif", 15)).map_err(e)?;
        return Ok(0);
    };
    match (p.x_log, p.y_log) {
        (true, true) => draw(area, p, (x0..x1).log_scale(), (y0..y1).log_scale(), (x0, x1, y0, y1)),
        (false, true) => draw(area, p, x0..x1, (y0..y1).log_scale(), (x0, x1, y0, y1)),
        (true, false) => draw(area, p, (x0..x1).log_scale(), y0..y1, (x0, x1, y0, y1)),
        (false, false) => draw(area, p, x0..x1, y0..y1, (x0, x1, y0, y1)),
    }
}

fn draw<DB, X, Y>(area: &DrawingArea<DB, plotters::coord::Shift>, p: &Panel, xr: X, yr: Y, b: (f64, f64, f64, f64)) -> Result<usize>
where
    DB: DrawingBackend,
    DB::ErrorType: 'static,
    X: AsRangedCoord<Value = f64>,
    Y: AsRangedCoord<Value = f64>,
    X::CoordDescType: ValueFormatter<f64>,
    Y::CoordDescType: ValueFormatter<f64>,
{
    let (x0, x1, y0, y1) = b;
    let ok = |x: f64, y: f64| x.is_finite() && y.is_finite() && (!p.x_log || x > 0.0) && (!p.y_log || y > 0.0);
    let mut chart = ChartBuilder::on(area)
        .caption(&p.title, ("sans-serif", 15))
        .margin(8)
        .x_label_area_size(36)
        .y_label_area_size(60)
        .build_cartesian_2d(xr, yr)
        .map_err(e)?;
    chart
        .configure_mesh()
        .x_desc(p.x_label.as_str())
        .y_desc(p.y_label.as_str())
        .x_label_formatter(&|v| tick(*v))
        .y_label_formatter(&|v| tick(*v))
        .draw()
        .map_err(e)?;
    let mut markers = 0;
    if !p.map.is_empty() {
        let vals: Vec<f64> = p.map.iter().map(|q| q.2).filter(|v| *v > 0.0).map(f64::ln).collect();
        let (lo, hi) = vals.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| (a.min(*v), b.max(*v)));
        let cells: Vec<(f64, f64, f64)> = p.map.iter().copied().filter(|q| ok(q.0, q.1) && q.2 > 0.0).collect();
        let colour = |v: f64| heat(if hi > lo { (v.ln() - lo) / (hi - lo) } else { 0.5 });
        chart
            .draw_series(cells.iter().map(|q| EmptyElement::at((q.0, q.1)) + Rectangle::new([(-9, -9), (9, 9)], colour(q.2).mix(0.6).filled())))
            .map_err(e)?;
        chart.draw_series(cells.iter().map(|q| Circle::new((q.0, q.1), 3, colour(q.2).filled()))).map_err(e)?;
        markers += cells.len();
        if hi >= lo {
            let caption = format!("colour: ΔG' from {} (blue) to {} (red)", tick(lo.exp()), tick(hi.exp()));
            chart.draw_series(std::iter::once(Circle::new((x0, y0), 0, WHITE))).map_err(e)?.label(caption).legend(|(x, y)| {
                Rectangle::new([(x, y - 4), (x + 18, y + 4)], heat(1.0).filled())
            });
        }
    }
    for s in &p.series {
        let c = COLOURS[s.colour % COLOURS.len()];
        let pts: Vec<(f64, f64, f64)> = s.points.iter().copied().filter(|q| ok(q.0, q.1)).collect();
        if pts.is_empty() {
            continue;
        }
        let width = if s.marker == Marker::None { 2 } else { 1 };
        chart
            .draw_series(LineSeries::new(pts.iter().map(|q| (q.0, q.1)), c.stroke_width(width)))
            .map_err(e)?
            .label(s.label.clone())
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 18, y)], c.stroke_width(2)));
        if s.marker == Marker::None {
            continue;
        }
        chart
            .draw_series(pts.iter().filter(|q| q.2 > 0.0 && q.2.is_finite()).map(|q| {
                let lo = if p.y_log { (q.1 - q.2).max(q.1 / 100.0) } else { q.1 - q.2 };
                ErrorBar::new_vertical(q.0, lo, q.1, q.1 + q.2, c.stroke_width(1), 4)
            }))
            .map_err(e)?;
        let style = if s.marker == Marker::Filled { c.filled() } else { c.stroke_width(1) };
        chart.draw_series(pts.iter().map(|q| Circle::new((q.0, q.1), 3, style))).map_err(e)?;
        markers += pts.len();
    }
    for g in &p.guides {
        let (label, pts, style) = match g {
            Guide::Curve { label, points, style } => (label, points.iter().copied().filter(|q| ok(q.0, q.1)).collect::<Vec<_>>(), *style),
            Guide::Horizontal { label, y, style } => (label, vec![(x0, *y), (x1, *y)], *style),
            Guide::Vertical { label, x, style } => (label, vec![(*x, y0), (*x, y1)], *style),
        };
        let colour = if matches!(g, Guide::Vertical { .. }) { COLOURS[1] } else { BLACK };
        let line = colour.stroke_width(1);
        let series = match style {
            Style::Solid => chart.draw_series(LineSeries::new(pts, line)).map_err(e)?,
            Style::Dashed => chart.draw_series(DashedLineSeries::new(pts, 6, 4, line)).map_err(e)?,
            Style::Dotted => chart.draw_series(DashedLineSeries::new(pts, 1, 3, line)).map_err(e)?,
        };
        series.label(label.clone()).legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 18, y)], line));
    }
    chart.configure_series_labels().position(legend_corner(p, b)).background_style(WHITE.mix(0.8)).border_style(BLACK).label_font(("sans-serif", 11)).draw().map_err(e)?;
    Ok(markers)
}

/// `figure` as an SVG document; also the number of data points drawn.
pub fn svg(figure: &Figure) -> Result<(String, usize)> {
    let (w, h) = (560 * figure.columns as u32, 440 * figure.rows as u32 + 30);
    let mut out = String::new();
    let mut markers = 0;
    {
        let root = SVGBackend::with_string(&mut out, (w, h)).into_drawing_area();
        root.fill(&WHITE).map_err(e)?;
        let root = root.titled(&figure.title, ("sans-serif", 18)).map_err(e)?;
        let areas = root.split_evenly((figure.rows, figure.columns));
        for (area, p) in areas.iter().zip(&figure.panels) {
            markers += panel(area, p)?;
        }
        root.present().map_err(e)?;
    }
    Ok((out, markers))
}

/// Rasterises an SVG document to PNG (resvg; text in a sans-serif system font).
pub fn png(svg: &str) -> Result<Vec<u8>> {
    let mut opt = resvg::usvg::Options::default();
    let fonts = opt.fontdb_mut();
    fonts.load_system_fonts();
    let families: Vec<String> = fonts.faces().flat_map(|f| f.families.iter().map(|x| x.0.clone())).collect();
    if let Some(f) = ["DejaVu Sans", "Liberation Sans", "Arial", "Noto Sans"].iter().find(|f| families.iter().any(|x| x == *f)).map(|f| f.to_string()).or_else(|| families.first().cloned()) {
        fonts.set_sans_serif_family(f);
    }
    let tree = resvg::usvg::Tree::from_str(svg, &opt).context("parsing the SVG")?;
    let size = tree.size().to_int_size();
    let mut pixmap = resvg::tiny_skia::Pixmap::new(size.width(), size.height()).ok_or_else(|| anyhow!("empty image"))?;
    pixmap.fill(resvg::tiny_skia::Color::WHITE);
    resvg::render(&tree, resvg::tiny_skia::Transform::default(), &mut pixmap.as_mut());
    pixmap.encode_png().map_err(|x| anyhow!("encoding PNG: {x}"))
}

/// `jamrheo plot`.
pub fn run(a: &PlotArgs) -> Result<()> {
    let Some(id) = FIGURES.iter().find(|f| f.eq_ignore_ascii_case(&a.figure)) else {
        bail!("unknown figure {:?}; the figures are: {}", a.figure, FIGURES.join(", "));
    };
    let ext = a.out.extension().and_then(|x| x.to_str()).map(str::to_ascii_lowercase);
    if !matches!(ext.as_deref(), Some("svg") | Some("png")) {
        bail!("--out {}: the file name must end in .svg or .png", a.out.display());
    }
    let jobs = query::jobs(&a.db, &a.campaign, &JobFilter::default())?;
    let ds = Dataset::load(&a.db.data_dir()?, jobs).map_err(|x| anyhow!("{}: {}", x.path.display(), x.message))?;
    let figure = figures::figure(id, &ds, &derived::curves(&ds), Selection { dphi: a.dphi, omega: a.omega, gamma: a.gamma })?;
    let (svg, n) = svg(&figure)?;
    let bytes = if ext.as_deref() == Some("png") { png(&svg)? } else { svg.into_bytes() };
    jamrheo::io::atomic::replace_atomically(&a.out, |tmp| std::fs::write(tmp, &bytes)).map_err(|m| anyhow!("{}: {m}", a.out.display()))?;
    eprintln!("figure {id}: {n} data points → {}", a.out.display());
    Ok(())
}
