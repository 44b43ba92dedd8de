//! The report of a campaign: one self-contained HTML page, `DIR/report.html`, that opens
//! offline: the campaign's status, every figure of [`super::figures`] as inline SVG
//! ([`super::render`], ids unique per figure), the moduli and fits tables (the fits in ten
//! columns that fit the page), convergence warnings (one line per grid point where jobs were
//! excluded as failed or not stationary), and provenance (the campaign file, its TOML, the
//! build). Nothing on the page is wider than a 1200 px window (tests/aggregation.rs renders it
//! in Chromium). Beside
//! the page, each figure's plotted numbers: `DIR/fig-ID.csv` (panel, series, x, y, standard
//! error, samples), linked from its caption. The page is the minijinja template
//! `src/analysis/report.html`, which HTML-escapes every value but the figures' SVG.

use super::aggregate::aggregate_scalars;
use super::dataset::Dataset;
use super::derived;
use super::figures::{self, FigureError, Selection, FIGURES};
use super::render;
use super::tables::{self, Cell, Table};
use crate::engine::store::{JobRecord, StatusReport};
use minijinja::{context, Value};
use std::path::{Path, PathBuf};
use thiserror::Error;

/// Why a report could not be written.
#[derive(Debug, Error)]
pub enum ReportError {
    #[error(transparent)]
    Figure(#[from] FigureError),
    #[error("the report's template: {0}")]
    Template(#[from] minijinja::Error),
    /// A file or directory that could not be written (the message names it).
    #[error("{0}")]
    Write(String),
}

/// What the page shows, read from the store.
pub struct Campaign<'a> {
    /// Its name.
    pub name: &'a str,
    /// Its jobs and their result files.
    pub jobs: &'a [JobRecord],
    pub dataset: &'a Dataset,
    pub status: &'a StatusReport,
    /// The file it was submitted from and its TOML.
    pub file: &'a str,
    pub definition: &'a str,
    /// The database, for the provenance line (no password).
    pub database: &'a str,
}

/// The page's template.
const TEMPLATE: &str = include_str!("report.html");

/// A table for the template: its columns and its cells as text (`–` for none).
fn html_table(t: &Table) -> Value {
    let rows: Vec<Vec<String>> = t
        .rows
        .iter()
        .map(|r| {
            r.iter()
                .map(|c| match c {
                    Cell::Text(s) => s.clone(),
                    Cell::Num(x) => format!("{x:.6e}"),
                    Cell::Int(i) => i.to_string(),
                    Cell::Null => "–".into(),
                })
                .collect()
        })
        .collect();
    context! { columns => t.columns, rows => rows }
}

/// The page of `values` (the template's names: see `src/analysis/report.html`).
fn page(values: Value) -> Result<String, minijinja::Error> {
    let mut env = minijinja::Environment::new();
    env.set_keep_trailing_newline(true);
    env.add_template("report.html", TEMPLATE)?;
    env.get_template("report.html").and_then(|t| t.render(values))
}

/// The status table: jobs per protocol and state (states with none left out).
fn status_table(status: &StatusReport) -> Table {
    let mut t = Table { columns: vec!["protocol", "state", "jobs"], rows: Vec::new() };
    for (kind, states) in &status.kinds {
        for (state, n) in states.iter().filter(|(_, n)| **n > 0) {
            t.rows.push(vec![Cell::Text(kind.clone()), Cell::Text(state.clone()), Cell::Int(*n)]);
        }
    }
    t
}

/// The grid points where seeds were left out (failed, not stationary, or missing): one line
/// per grid point, with the fewest samples any of its quantities kept.
fn warnings(jobs: &[JobRecord]) -> Vec<String> {
    let mut lines: Vec<(String, usize, usize, usize, usize)> = Vec::new();
    for (_, g) in aggregate_scalars(jobs) {
        if g.n_failed + g.n_not_stationary == 0 && g.stats.n >= g.n_expected {
            continue;
        }
        let at = format!("{} {}", g.slice.protocol, g.slice.describe());
        match lines.iter_mut().find(|l| l.0 == at) {
            Some(l) => l.1 = l.1.min(g.stats.n),
            None => lines.push((at, g.stats.n, g.n_expected, g.n_failed, g.n_not_stationary)),
        }
    }
    lines
        .into_iter()
        .map(|(at, n, expected, failed, not_stationary)| {
            format!("{at}: {n} of {expected} used ({failed} failed, {not_stationary} not stationary)")
        })
        .collect()
}

/// A number of the fits table for a person: four significant digits.
fn num(c: &Cell) -> String {
    match c {
        Cell::Num(x) if x.is_finite() && (x.abs() >= 1e-3 && x.abs() < 1e4 || *x == 0.0) => format!("{x:.4}"),
        Cell::Num(x) if x.is_finite() => format!("{x:.3e}"),
        Cell::Int(i) => i.to_string(),
        Cell::Text(t) => t.clone(),
        Cell::Num(_) | Cell::Null => "–".into(),
    }
}

/// The fits table as the page shows it, in ten columns that fit a screen: the grid point in
/// one cell, value ± standard error, the window as an interval, the per-sample and bootstrap
/// statistics each in one cell (`jamrheo query fits` has every column apart).
fn fits_page_table(t: &Table) -> Table {
    let columns = vec![
        "protocol",
        "grid point",
        "seed",
        "quantity",
        "value ± s.e.",
        "model",
        "window",
        "per sample",
        "bootstrap over seeds",
        "window rule",
    ];
    let rows = t.rows.iter().map(|r| fits_page_row(&t.columns, r).map(Cell::Text).to_vec()).collect();
    Table { columns, rows }
}

/// One row of [`fits_page_table`] from a row of [`tables::fits`] with its `columns`.
fn fits_page_row(columns: &[&str], r: &[Cell]) -> [String; 10] {
    let col = |name: &str| columns.iter().position(|c| *c == name).map_or(Cell::Null, |i| r[i].clone());
    let v = |name: &str| num(&col(name));
    let point: Vec<String> = [("δφ", "dphi"), ("ω", "omega"), ("γ", "gamma")]
        .iter()
        .filter(|(_, c)| !matches!(col(c), Cell::Null))
        .map(|(name, c)| format!("{name} = {}", v(c)))
        .collect();
    let per_sample = match col("per_sample_n") {
        Cell::Int(n) if n > 0 => format!("{} ± {} (n = {n})", v("per_sample_mean"), v("per_sample_se")),
        _ => "–".into(),
    };
    let bootstrap = match col("bootstrap_resamples") {
        Cell::Int(k) => format!(
            "s.e. {}, 68 % [{}, {}], {k} resamples",
            v("bootstrap_se"),
            v("bootstrap_lo68"),
            v("bootstrap_hi68")
        ),
        _ => "–".into(),
    };
    [
        v("protocol"),
        point.join(", "),
        v("seed"),
        v("quantity"),
        format!("{} = {} ± {}", v("parameter"), v("value"), v("se")),
        format!("{}, prefactor {}", v("model"), v("prefactor")),
        format!("{} ∈ [{}, {}], {} points", v("variable"), v("window_min"), v("window_max"), v("points")),
        per_sample,
        bootstrap,
        v("window_rule"),
    ]
}

/// Writes the report of `c` into `out` (created if missing): the figures' CSVs, then the page,
/// each atomically. Returns the page's path.
pub fn write(out: &Path, c: &Campaign) -> Result<PathBuf, ReportError> {
    std::fs::create_dir_all(out).map_err(|e| ReportError::Write(format!("creating {}: {e}", out.display())))?;
    let curves = derived::curves(c.dataset);
    let fits = tables::fits(&derived::all_fits(c.dataset, &curves));
    let mut shown = Vec::new();
    for f in FIGURES {
        let figure = figures::figure(f, c.dataset, &curves, Selection::default())?;
        let (svg, n) = render::svg(&figure);
        let svg = svg.find("<svg").map(|i| &svg[i..]).unwrap_or(&svg);
        let csv = format!("fig-{f}.csv");
        crate::io::atomic::write(&out.join(&csv), figure.csv().as_bytes()).map_err(ReportError::Write)?;
        shown.push(context! {
            id => f,
            svg => Value::from_safe_string(svg.to_string()),
            title => figure.title,
            points => n,
            csv => csv,
        });
    }
    let h = page(context! {
        campaign => c.name,
        states => c.status.states,
        status => html_table(&status_table(c.status)),
        warnings => warnings(c.jobs),
        figures => shown,
        moduli => html_table(&tables::moduli(c.jobs)),
        fits => html_table(&fits_page_table(&fits)),
        version => env!("CARGO_PKG_VERSION"),
        kernel => crate::KERNEL_VERSION,
        database => c.database,
        file => c.file,
        revision => c.status.revision.unwrap_or(1),
        revisions => c.status.revisions.unwrap_or(1),
        definition => c.definition,
    })?;
    let path = out.join("report.html");
    crate::io::atomic::write(&path, h.as_bytes()).map_err(ReportError::Write)?;
    Ok(path)
}
#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_page_escapes_every_value_but_the_svg() {
        let t = Table {
            columns: vec!["quantity", "mean"],
            rows: vec![
                vec![Cell::Text("a<b & \"c\"".into()), Cell::Num(0.5)],
                vec![Cell::Text("x".into()), Cell::Null],
            ],
        };
        let states: std::collections::BTreeMap<&str, i64> =
            crate::engine::store::JobState::ALL.iter().map(|s| (s.as_str(), 1)).collect();
        let h = page(context! {
            campaign => "<script>",
            states => states,
            status => html_table(&t),
            warnings => vec!["δφ=0.01: 1 of 2 used"],
            figures => vec![context! { id => "1", svg => Value::from_safe_string("<svg id=\"s\"></svg>".into()),
                title => "Fig 1 & more", points => 3, csv => "fig-1.csv" }],
            moduli => html_table(&t),
            fits => html_table(&t),
            version => "0", kernel => "3", database => "j.db", file => "c.toml", revision => 1, revisions => 2,
            definition => "name = \"c\"",
        })
        .unwrap();
        assert!(h.starts_with("<!DOCTYPE html>\n") && h.ends_with("</body></html>\n"), "{h}");
        assert!(h.contains("<title>jamrheo report: &lt;script&gt;</title>"), "{h}");
        assert!(h.contains("<tr><td>a&lt;b &amp; &quot;c&quot;</td><td>5.000000e-1</td></tr>"), "{h}");
        assert!(h.contains("<tr><td>x</td><td>–</td></tr>"), "{h}");
        assert!(
            h.contains("<figure id=\"figure-1\"><svg id=\"s\"></svg><figcaption>Fig 1 &amp; more (3 data points"),
            "{h}"
        );
        assert!(h.contains("<li>δφ=0.01: 1 of 2 used</li>") && h.contains("<ul id=\"warnings\">"), "{h}");
        assert!(h.contains("campaign file c.toml, revision 1 of 2</p><pre>name = &quot;c&quot;</pre>"), "{h}");
        assert!(
            h.contains("<p>1 succeeded, 1 failed, 1 dead, 1 blocked, 1 cancelled, 1 pending, 1 running.</p>"),
            "{h}"
        );
        assert_eq!(h.matches("<table id=").count(), 3);
    }
}
