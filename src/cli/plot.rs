//! `jamrheo plot FIGURE --campaign C --out FILE.svg` (issue 8): the paper's figures from a
//! campaign's averaged results, drawn with plotters' SVG backend (no system fonts needed).
//! Log axes, error bars (± one standard error), a legend, and the reference power laws as
//! dashed lines (the fit of the averaged curve over its window).
//!
//! Figures: `1` = G'(ω) (oscillatory), `4` = ΔG(t), ΔE(t), F(t), δr(t) (step, with G(∞), E(∞) subtracted as in the fits), `a1b` = G_qs(γ)
//! (quasi-static). Every data point is one `<circle>` in the SVG.

use super::db::DbArgs;
use super::query::{self, CurveAggregate};
use anyhow::{anyhow, bail, Result};
use jamrheo::analysis::aggregate;
use jamrheo::engine::store::{JobFilter, JobRecord};
use plotters::prelude::*;
use std::path::{Path, PathBuf};

/// The figures this build draws.
pub const FIGURES: [&str; 3] = ["1", "4", "a1b"];

/// `jamrheo plot` flags.
#[derive(clap::Args, Clone, Debug)]
pub struct PlotArgs {
    /// Figure: 1 (G'(ω)), 4 (ΔG(t), ΔE(t), F(t), δr(t)), a1b (G_qs(γ)).
    pub figure: String,
    #[command(flatten)]
    pub db: DbArgs,
    /// The campaign.
    #[arg(long)]
    pub campaign: String,
    /// Output SVG file.
    #[arg(long)]
    pub out: PathBuf,
}

/// A series to draw: label, points (x, y, se).
struct Series {
    label: String,
    points: Vec<(f64, f64, f64)>,
    /// Dashed reference line (points).
    reference: Option<(String, Vec<(f64, f64)>)>,
}

const COLOURS: [RGBColor; 6] = [
    RGBColor(31, 119, 180),
    RGBColor(214, 39, 40),
    RGBColor(44, 160, 44),
    RGBColor(148, 103, 189),
    RGBColor(255, 127, 14),
    RGBColor(23, 190, 207),
];

fn e<E: std::fmt::Debug>(x: E) -> anyhow::Error {
    anyhow!("drawing: {x:?}")
}

fn label_of(p: &aggregate::GridPoint) -> String {
    let mut v = Vec::new();
    if let Some(d) = p.dphi {
        v.push(format!("δφ={d:.0e}"));
    }
    if let Some(w) = p.omega {
        v.push(format!("ω={w:.0e}"));
    }
    if let Some(g) = p.gamma {
        v.push(format!("γ={g:.0e}"));
    }
    v.join(" ")
}

/// Draws one log-log panel.
fn panel<DB: DrawingBackend>(area: &DrawingArea<DB, plotters::coord::Shift>, title: &str, x: &str, y: &str, series: &[Series]) -> Result<()>
where
    DB::ErrorType: 'static,
{
    let pos: Vec<(f64, f64)> = series.iter().flat_map(|s| s.points.iter().map(|p| (p.0, p.1))).filter(|p| p.0 > 0.0 && p.1 > 0.0).collect();
    if pos.is_empty() {
        area.titled(&format!("{title}: no data"), ("sans-serif", 16)).map_err(e)?;
        return Ok(());
    }
    let (mut x0, mut x1, mut y0, mut y1) = (f64::INFINITY, 0.0f64, f64::INFINITY, 0.0f64);
    for (a, b) in &pos {
        x0 = x0.min(*a);
        x1 = x1.max(*a);
        y0 = y0.min(*b);
        y1 = y1.max(*b);
    }
    let (x0, x1) = (x0 / 1.5, x1 * 1.5);
    let (y0, y1) = (y0 / 2.0, y1 * 2.0);
    let mut chart = ChartBuilder::on(area)
        .caption(title, ("sans-serif", 18))
        .margin(8)
        .x_label_area_size(36)
        .y_label_area_size(64)
        .build_cartesian_2d((x0..x1).log_scale(), (y0..y1).log_scale())
        .map_err(e)?;
    chart.configure_mesh().x_desc(x).y_desc(y).x_label_formatter(&|v| format!("{v:.0e}")).y_label_formatter(&|v| format!("{v:.0e}")).draw().map_err(e)?;
    for (i, s) in series.iter().enumerate() {
        let c = COLOURS[i % COLOURS.len()];
        let pts: Vec<(f64, f64, f64)> = s.points.iter().copied().filter(|p| p.0 > 0.0 && p.1 > 0.0).collect();
        chart
            .draw_series(LineSeries::new(pts.iter().map(|p| (p.0, p.1)), c.stroke_width(1)))
            .map_err(e)?
            .label(s.label.clone())
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 18, y)], c.stroke_width(2)));
        chart
            .draw_series(pts.iter().filter(|p| p.2 > 0.0).map(|p| {
                let lo = (p.1 - p.2).max(p.1 / 100.0);
                ErrorBar::new_vertical(p.0, lo, p.1, p.1 + p.2, c.stroke_width(1), 4)
            }))
            .map_err(e)?;
        chart.draw_series(pts.iter().map(|p| Circle::new((p.0, p.1), 3, c.filled()))).map_err(e)?;
        if let Some((label, r)) = &s.reference {
            let r: Vec<(f64, f64)> = r.iter().copied().filter(|p| p.0 > 0.0 && p.1 > 0.0).collect();
            chart
                .draw_series(DashedLineSeries::new(r, 6, 4, BLACK.stroke_width(1)))
                .map_err(e)?
                .label(label.clone())
                .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 18, y)], BLACK.stroke_width(1)));
        }
    }
    chart.configure_series_labels().background_style(WHITE.mix(0.8)).border_style(BLACK).label_font(("sans-serif", 12)).draw().map_err(e)?;
    Ok(())
}

fn curve_series(curves: &[CurveAggregate], fits: &[query::CurveFit], y_name: &str) -> Vec<Series> {
    curves
        .iter()
        .filter(|c| c.y_name == y_name)
        .map(|c| {
            let reference = fits.iter().find(|f| f.point == c.point && f.quantity == y_name).map(|f| {
                let ts = [f.t_min, f.t_max];
                (
                    format!("fit β={:.2}±{:.2}", f.exponent, f.exponent_se),
                    ts.iter().map(|t| (*t, f.prefactor * t.powf(f.slope))).collect(),
                )
            });
            Series {
                label: label_of(&c.point),
                points: c.curve.x.iter().zip(&c.curve.stats).map(|(x, s)| (*x, s.mean, s.se)).collect(),
                reference,
            }
        })
        .collect()
}

/// Renders `figure` from the campaign's jobs into an SVG string; also returns the number of
/// data points drawn.
pub fn render(figure: &str, data_dir: &Path, jobs: &[JobRecord]) -> Result<(String, usize)> {
    let mut svg = String::new();
    let mut count = 0;
    {
        match figure {
            "4" => {
                let step: Vec<JobRecord> = jobs.iter().filter(|j| j.kind.as_str() == "step").cloned().collect();
                let curves = query::curves(data_dir, &step)?;
                let fits = query::fits(&curves);
                let root = SVGBackend::with_string(&mut svg, (1000, 800)).into_drawing_area();
                root.fill(&WHITE).map_err(e)?;
                let panels = root.split_evenly((2, 2));
                for (area, (y, title)) in panels.iter().zip([
                    ("delta_g_t", "ΔG(t) = G(t) − G(∞)"),
                    ("delta_energy_t", "ΔE(t) per particle"),
                    ("force_t", "F(t) mean |force|"),
                    ("dr_t", "δr(t)"),
                ]) {
                    let s = curve_series(&curves, &fits, y);
                    count += s.iter().map(|s| s.points.iter().filter(|p| p.0 > 0.0 && p.1 > 0.0).count()).sum::<usize>();
                    panel(area, &format!("Fig 4: {title}"), "t / t0", title, &s)?;
                }
                root.present().map_err(e)?;
            }
            "a1b" => {
                let aqs: Vec<JobRecord> = jobs.iter().filter(|j| j.kind.as_str() == "aqs").cloned().collect();
                let curves = query::curves(data_dir, &aqs)?;
                let s = curve_series(&curves, &[], "g_qs");
                count += s.iter().map(|s| s.points.iter().filter(|p| p.0 > 0.0 && p.1 > 0.0).count()).sum::<usize>();
                let root = SVGBackend::with_string(&mut svg, (800, 600)).into_drawing_area();
                root.fill(&WHITE).map_err(e)?;
                panel(&root, "Fig A1(b): quasi-static modulus G_qs(γ)", "γ", "G_qs", &s)?;
                root.present().map_err(e)?;
            }
            "1" => {
                let osc: Vec<JobRecord> = jobs.iter().filter(|j| j.kind.as_str() == "oscillatory").cloned().collect();
                let agg = aggregate::aggregate(&aggregate::scalar_samples(&osc, "storage_modulus"));
                // one series per (δφ, γ), points over ω
                let mut s: Vec<Series> = Vec::new();
                for a in agg.iter().filter(|a| a.stats.n > 0) {
                    let label = label_of(&aggregate::GridPoint { omega: None, ..a.point.clone() });
                    let p = (a.point.omega.unwrap_or(f64::NAN), a.stats.mean, a.stats.se);
                    match s.iter_mut().find(|x| x.label == label) {
                        Some(x) => x.points.push(p),
                        None => s.push(Series { label, points: vec![p], reference: None }),
                    }
                }
                count += s.iter().map(|s| s.points.iter().filter(|p| p.0 > 0.0 && p.1 > 0.0).count()).sum::<usize>();
                let root = SVGBackend::with_string(&mut svg, (800, 600)).into_drawing_area();
                root.fill(&WHITE).map_err(e)?;
                panel(&root, "Fig 1: storage modulus G'(ω)", "ω t0", "G'", &s)?;
                root.present().map_err(e)?;
            }
            _ => bail!("unknown figure {figure:?}; this build draws: {}", FIGURES.join(", ")),
        }
    }
    Ok((svg, count))
}

/// `jamrheo plot`.
pub fn run(a: &PlotArgs) -> Result<()> {
    let figure = a.figure.to_lowercase();
    if !FIGURES.contains(&figure.as_str()) {
        bail!("unknown figure {:?}; this build draws: {}", a.figure, FIGURES.join(", "));
    }
    let jobs = query::jobs(&a.db, &a.campaign, &JobFilter::default())?;
    let (svg, n) = render(&figure, &a.db.data_dir()?, &jobs)?;
    jamrheo::io::atomic::replace_atomically(&a.out, |tmp| std::fs::write(tmp, &svg)).map_err(|m| anyhow!("{}: {m}", a.out.display()))?;
    eprintln!("figure {figure}: {n} data points → {}", a.out.display());
    Ok(())
}
