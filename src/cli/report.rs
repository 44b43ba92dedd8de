//! `jamrheo report --campaign C --out DIR`: one self-contained HTML page, `DIR/report.html`,
//! that opens offline: campaign status, every figure of `jamrheo plot` as inline SVG, the
//! moduli and fits tables, convergence warnings (jobs excluded as failed or not stationary),
//! and provenance (the campaign file, its TOML, the build). Beside the page, each figure's
//! plotted numbers: `DIR/fig-ID.csv` (panel, series, x, y, standard error, samples), linked
//! from its caption.

use super::db::{self, DbArgs};
use super::plot;
use super::query::{self, Table};
use anyhow::{anyhow, Context, Result};
use jamrheo::analysis::figures::{self, Selection, FIGURES};
use jamrheo::engine::store::{JobFilter, JobState};
use std::fmt::Write as _;
use std::path::PathBuf;

/// `jamrheo report` flags.
#[derive(clap::Args, Clone, Debug)]
pub struct ReportArgs {
    #[command(flatten)]
    pub db: DbArgs,
    /// The campaign.
    #[arg(long)]
    pub campaign: String,
    /// Output directory (created if missing); the page is DIR/report.html.
    #[arg(short, long)]
    pub out: PathBuf,
}

fn esc(s: &str) -> String {
    s.replace('&', "&amp;").replace('<', "&lt;").replace('>', "&gt;").replace('"', "&quot;")
}

fn html_table(id: &str, t: &Table) -> String {
    let mut h = format!("<table id=\"{id}\">\n<tr>");
    for c in &t.columns {
        let _ = write!(h, "<th>{}</th>", esc(c));
    }
    h.push_str("</tr>\n");
    for r in &t.rows {
        h.push_str("<tr>");
        for c in r {
            let s = match c {
                query::Cell::Text(s) => esc(s),
                query::Cell::Num(x) => format!("{x:.6e}"),
                query::Cell::Int(i) => i.to_string(),
                query::Cell::Null => "–".into(),
            };
            let _ = write!(h, "<td>{s}</td>");
        }
        h.push_str("</tr>\n");
    }
    h.push_str("</table>\n");
    h
}

/// `jamrheo report`.
pub fn run(a: &ReportArgs) -> Result<()> {
    let rt = db::runtime()?;
    let store = db::open_read(&rt, &a.db)?;
    let jobs = rt.block_on(store.campaign_jobs(&a.campaign, &JobFilter::default()))?;
    let status = rt.block_on(store.status(Some(&a.campaign)))?;
    let campaign = rt.block_on(store.campaign_definition(&a.campaign))?;
    let (file, definition) = (campaign.file, campaign.definition);
    rt.block_on(store.close());

    let mut st = Table { columns: vec!["protocol", "state", "jobs"], rows: Vec::new() };
    for (kind, states) in &status.kinds {
        for (state, n) in states.iter().filter(|(_, n)| **n > 0) {
            st.rows.push(vec![query::Cell::Text(kind.clone()), query::Cell::Text(state.clone()), query::Cell::Int(*n)]);
        }
    }
    let moduli = query::moduli_table(&jobs);
    let ds = query::dataset(&a.db, jobs.clone())?;
    let curves = jamrheo::analysis::derived::curves(&ds);
    let fits = query::fits_table(&query::all_fits(&ds, &curves));
    let warnings: Vec<String> = jamrheo::analysis::aggregate::aggregate_scalars(&jobs)
        .into_iter()
        .filter(|(_, g)| g.n_failed + g.n_not_stationary > 0 || g.stats.n < g.n_expected)
        .map(|(name, g)| {
            format!(
                "{} {} δφ={:?} ω={:?} γ={:?}: {} of {} used ({} failed, {} not stationary)",
                g.point.protocol,
                name,
                g.point.dphi,
                g.point.omega,
                g.point.gamma,
                g.stats.n,
                g.n_expected,
                g.n_failed,
                g.n_not_stationary
            )
        })
        .collect();

    let mut h = String::new();
    let _ = write!(
        h,
        "<!DOCTYPE html>\n<html lang=\"en\"><head><meta charset=\"utf-8\"><title>jamrheo report: {c}</title>\n\
         <style>body{{font-family:sans-serif;max-width:1100px;margin:auto}}table{{border-collapse:collapse;font-size:12px}}\
         td,th{{border:1px solid #bbb;padding:2px 6px;text-align:right}}pre{{background:#f4f4f4;padding:8px}}</style></head><body>\n\
         <h1>Campaign {c}</h1>\n",
        c = esc(&a.campaign)
    );
    use JobState::*;
    let counts =
        [Succeeded, Failed, Dead, Blocked, Cancelled, Pending, Running].map(|s| format!("{} {s}", status.count(s)));
    let _ = writeln!(h, "<h2>Status</h2><p>{}.</p>", counts.join(", "));
    h.push_str(&html_table("status", &st));
    h.push_str("<h2>Convergence warnings</h2>\n");
    if warnings.is_empty() {
        h.push_str("<p id=\"warnings\">None: every expected sample was used.</p>\n");
    } else {
        h.push_str("<ul id=\"warnings\">\n");
        for w in &warnings {
            let _ = writeln!(h, "<li>{}</li>", esc(w));
        }
        h.push_str("</ul>\n");
    }
    h.push_str("<h2>Figures</h2>\n");
    for f in FIGURES {
        let figure = figures::figure(f, &ds, &curves, Selection::default())?;
        let (svg, n) = plot::svg(&figure)?;
        let svg = svg.find("<svg").map(|i| &svg[i..]).unwrap_or(&svg);
        let csv = format!("fig-{f}.csv");
        std::fs::create_dir_all(&a.out).with_context(|| format!("creating {}", a.out.display()))?;
        plot::write(&a.out.join(&csv), figure.csv().as_bytes())?;
        let _ = writeln!(
            h,
            "<figure id=\"figure-{f}\">{svg}<figcaption>{} ({n} data points, ± one standard error; <a href=\"{csv}\">plotted numbers</a>)</figcaption></figure>",
            esc(&figure.title)
        );
    }
    h.push_str("<h2>Moduli (mean, s.d., s.e. over seeds)</h2>\n");
    h.push_str(&html_table("moduli", &moduli));
    h.push_str("<h2>Fits (window, standard error, per-sample statistics)</h2>\n");
    h.push_str(&html_table("fits", &fits));
    let _ = write!(
        h,
        "<h2>Provenance</h2><p id=\"provenance\">jamrheo {} (kernel {}), database {}, campaign file {}, revision {} of {}</p><pre>{}</pre>\n</body></html>\n",
        env!("CARGO_PKG_VERSION"),
        jamrheo::KERNEL_VERSION,
        esc(&a.db.display()),
        esc(&file),
        status.revision.unwrap_or(1),
        status.revisions.unwrap_or(1),
        esc(&definition)
    );
    std::fs::create_dir_all(&a.out).with_context(|| format!("creating {}", a.out.display()))?;
    let page = a.out.join("report.html");
    jamrheo::io::atomic::replace_atomically(&page, |tmp| std::fs::write(tmp, &h))
        .map_err(|m| anyhow!("{}: {m}", page.display()))?;
    super::style::info(format!("report → {}", page.display()));
    Ok(())
}
