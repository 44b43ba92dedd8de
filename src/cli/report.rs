//! `jamrheo report --campaign C --out DIR`: one self-contained HTML page, `DIR/report.html`,
//! that opens offline: campaign status, every figure of `jamrheo plot` as inline SVG, the
//! moduli and fits tables, convergence warnings (jobs excluded as failed or not stationary),
//! and provenance (the campaign file, its TOML, the build). Beside the page, each figure's
//! plotted numbers: `DIR/fig-ID.csv` (panel, series, x, y, standard error, samples), linked
//! from its caption. The page is the minijinja template `src/cli/report.html`, which
//! HTML-escapes every value but the figures' SVG.

use super::db::{self, DbArgs};
use super::plot;
use super::query::{self, Table};
use anyhow::{anyhow, Context, Result};
use jamrheo::analysis::figures::{self, Selection, FIGURES};
use jamrheo::engine::store::JobFilter;
use minijinja::{context, Value};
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
                    query::Cell::Text(s) => s.clone(),
                    query::Cell::Num(x) => format!("{x:.6e}"),
                    query::Cell::Int(i) => i.to_string(),
                    query::Cell::Null => "–".into(),
                })
                .collect()
        })
        .collect();
    context! { columns => t.columns, rows => rows }
}

/// The page of `values` (the template's names: see `src/cli/report.html`).
fn page(values: Value) -> Result<String> {
    let mut env = minijinja::Environment::new();
    env.set_keep_trailing_newline(true);
    env.add_template("report.html", TEMPLATE).context("the report's template")?;
    env.get_template("report.html").and_then(|t| t.render(values)).context("rendering the report")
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

    std::fs::create_dir_all(&a.out).with_context(|| format!("creating {}", a.out.display()))?;
    let mut shown = Vec::new();
    for f in FIGURES {
        let figure = figures::figure(f, &ds, &curves, Selection::default())?;
        let (svg, n) = plot::svg(&figure)?;
        let svg = svg.find("<svg").map(|i| &svg[i..]).unwrap_or(&svg);
        let csv = format!("fig-{f}.csv");
        plot::write(&a.out.join(&csv), figure.csv().as_bytes())?;
        shown.push(context! {
            id => f,
            svg => Value::from_safe_string(svg.to_string()),
            title => figure.title,
            points => n,
            csv => csv,
        });
    }
    let h = page(context! {
                campaign => a.campaign,
                states => status.states,
                status => html_table(&st),
                warnings => warnings,
                figures => shown,
                moduli => html_table(&moduli),
                fits => html_table(&fits),
                version => env!("CARGO_PKG_VERSION"),
                kernel => jamrheo::KERNEL_VERSION,
                database => a.db.display(),
                file => file,
                revision => status.revision.unwrap_or(1),
                revisions => status.revisions.unwrap_or(1),
                definition => definition,
    })?;
    std::fs::create_dir_all(&a.out).with_context(|| format!("creating {}", a.out.display()))?;
    let page = a.out.join("report.html");
    jamrheo::io::atomic::replace_atomically(&page, |tmp| std::fs::write(tmp, &h))
        .map_err(|m| anyhow!("{}: {m}", page.display()))?;
    super::style::info(format!("report → {}", page.display()));
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_page_escapes_every_value_but_the_svg() {
        let t = Table {
            columns: vec!["quantity", "mean"],
            rows: vec![
                vec![query::Cell::Text("a<b & \"c\"".into()), query::Cell::Num(0.5)],
                vec![query::Cell::Text("x".into()), query::Cell::Null],
            ],
        };
        let states: std::collections::BTreeMap<&str, i64> =
            jamrheo::engine::store::JobState::ALL.iter().map(|s| (s.as_str(), 1)).collect();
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
