//! Aggregation through the real binary on a real SQLite file: tests/campaigns/aggregation.toml is
//! run once per test binary (N = 32, 2 seeds); then `query` CSV and JSON parse back to the
//! same numbers, the moduli equal the hand-computed mean and standard error of the stored
//! scalars, an unknown `--where` field lists the valid ones, every fit carries its window and
//! error, every figure's SVG holds one marker per data point of the campaign (and PNG and PDF
//! render, the plotted numbers come as CSV), insets cover no data point, `--width` sets the
//! width, a slice off the grid or a figure without data is a one-line error, the report page
//! holds every figure and table, and — in headless Chromium — its ids are unique, its links
//! resolve, nothing overflows and Fig 4(a)'s inset has the standalone PNG's ink.

mod common;

use common::cli::jamrheo_on;
use jamrheo::engine::store::sqlite::SqliteStore;
use jamrheo::engine::store::{open_store, JobState, JobStore, Operations};
use std::path::{Path, PathBuf};
use std::sync::OnceLock;

struct Campaign {
    _dir: tempfile::TempDir,
    db: PathBuf,
}

fn campaign() -> &'static Campaign {
    static C: OnceLock<Campaign> = OnceLock::new();
    C.get_or_init(|| {
        let dir = tempfile::tempdir().unwrap();
        let db = dir.path().join("agg.db");
        let file = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/campaigns/aggregation.toml");
        let o = jamrheo_on(&["run", file.to_str().unwrap(), "--threads", "2"], &db);
        assert!(o.status.success(), "run: {}", String::from_utf8_lossy(&o.stderr));
        Campaign { _dir: dir, db }
    })
}

fn query(what: &str, format: &str, extra: &[&str]) -> String {
    let c = campaign();
    let mut args = vec!["query", what, "--campaign", "aggregation", "--format", format];
    args.extend_from_slice(extra);
    let o = jamrheo_on(&args, &c.db);
    assert!(o.status.success(), "query {what}: {}", String::from_utf8_lossy(&o.stderr));
    String::from_utf8(o.stdout).unwrap()
}

/// The cells of one CSV line (RFC 4180: a quoted cell may hold commas and doubled quotes).
fn csv_cells(line: &str) -> Vec<String> {
    let (mut cells, mut cell, mut quoted, mut chars) = (Vec::new(), String::new(), false, line.chars().peekable());
    while let Some(c) = chars.next() {
        match (c, quoted) {
            ('"', true) if chars.peek() == Some(&'"') => {
                chars.next();
                cell.push('"');
            }
            ('"', _) => quoted = !quoted,
            (',', false) => cells.push(std::mem::take(&mut cell)),
            _ => cell.push(c),
        }
    }
    cells.push(cell);
    cells
}

#[test]
fn csv_and_json_parse_back_to_the_same_numbers() {
    for what in ["moduli", "curves", "fits"] {
        let csv = query(what, "csv", &[]);
        let json: serde_json::Value = serde_json::from_str(&query(what, "json", &[])).unwrap();
        let rows = json.as_array().unwrap();
        let mut lines = csv.lines();
        let header = csv_cells(lines.next().unwrap());
        let body: Vec<&str> = lines.collect();
        assert_eq!(body.len(), rows.len(), "{what}: same number of rows");
        assert!(!rows.is_empty(), "{what}: some rows");
        let mut numbers = 0;
        for (line, obj) in body.iter().zip(rows) {
            let cells = csv_cells(line);
            assert_eq!(cells.len(), header.len(), "{what}: {line}");
            for (k, cell) in header.iter().zip(&cells) {
                let v = &obj[k.as_str()];
                match v {
                    serde_json::Value::Null => assert!(cell.is_empty() || cell == "NaN", "{what} {k}: {cell} vs null"),
                    serde_json::Value::String(s) => assert_eq!(s, cell),
                    serde_json::Value::Number(n) => {
                        let a: f64 = cell.parse().unwrap_or_else(|_| panic!("{what} {k}: {cell:?}"));
                        assert_eq!(a, n.as_f64().unwrap(), "{what} {k}: exact");
                        numbers += 1;
                    }
                    other => panic!("{what} {k}: {other}"),
                }
            }
        }
        assert!(numbers > 0, "{what}");
    }
}

#[test]
fn moduli_equal_the_hand_computed_mean_and_standard_error() {
    let c = campaign();
    let rt = tokio::runtime::Builder::new_current_thread().enable_all().build().unwrap();
    let rows = rt.block_on(async {
        let s = SqliteStore::open(&c.db).await.unwrap();
        let r = s.campaign_results("aggregation").await.unwrap();
        s.close().await;
        r
    });
    let at = |r: &jamrheo::engine::store::ResultRow| r.point.dphi == Some(1e-2) && r.point.gamma == Some(1e-4);
    let v: Vec<f64> =
        rows.iter().filter(|r| r.kind.as_str() == "step" && r.name == "g_0" && at(r)).map(|r| r.value).collect();
    assert_eq!(v.len(), 2, "two seeds");
    let (mean, se) = ((v[0] + v[1]) / 2.0, (v[0] - v[1]).abs() / 2.0);
    let json: serde_json::Value =
        serde_json::from_str(&query("moduli", "json", &["--protocol", "step", "--where", "dphi=1e-2,gamma=1e-4"]))
            .unwrap();
    let row = json.as_array().unwrap().iter().find(|r| r["quantity"] == "g_0").expect("g_0 row");
    assert_eq!(row["n"], 2);
    assert_eq!(row["n_expected"], 2);
    assert!((row["mean"].as_f64().unwrap() - mean).abs() <= 1e-15 * mean.abs());
    assert!((row["se"].as_f64().unwrap() - se).abs() <= 1e-12 * mean.abs());
    // the filter keeps only matching grid points
    let json: serde_json::Value = serde_json::from_str(&query("moduli", "json", &["--where", "omega=0.1"])).unwrap();
    let rows = json.as_array().unwrap();
    assert!(!rows.is_empty());
    assert!(rows.iter().all(|r| r["protocol"] == "oscillatory" && r["omega"].as_f64() == Some(0.1)));
}

#[test]
fn unknown_fields_are_errors_listing_the_valid_ones() {
    let c = campaign();
    let o = jamrheo_on(&["query", "moduli", "--campaign", "aggregation", "--where", "dphi=1e-2,phi=3"], &c.db);
    assert_eq!(o.status.code(), Some(1));
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains("unknown field \"phi\"") && err.contains("dphi, omega, gamma, seed"), "{err}");
    // text meant as SQL is a value, never SQL
    let o = jamrheo_on(&["query", "moduli", "--campaign", "aggregation' OR 1=1 --"], &c.db);
    assert_eq!(o.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&o.stderr).contains("no campaign named"));
}

const FIGURES: [&str; 13] = ["1", "2", "3", "4", "5", "6", "7", "a1a", "a1b", "a2", "a3", "b1", "b2"];

/// Renders `figure` to `out`; returns the number of data points `plot` reports.
fn plot(figure: &str, out: &Path) -> usize {
    let o = jamrheo_on(&["plot", figure, "--campaign", "aggregation", "--out", out.to_str().unwrap()], &campaign().db);
    let err = String::from_utf8_lossy(&o.stderr).to_string();
    assert!(o.status.success(), "plot {figure}: {err}");
    err.split("figure ")
        .nth(1)
        .and_then(|s| s.split(": ").nth(1))
        .and_then(|s| s.split(' ').next())
        .unwrap()
        .parse()
        .unwrap()
}

/// Positive means of the averaged curve `quantity` of `protocol` (optionally at one γ).
fn positive_curve_points(protocol: &str, quantity: &str, gamma: Option<f64>) -> usize {
    let json: serde_json::Value = serde_json::from_str(&query("curves", "json", &["--protocol", protocol])).unwrap();
    json.as_array()
        .unwrap()
        .iter()
        .filter(|r| r["quantity"] == quantity && gamma.is_none_or(|g| r["gamma"].as_f64() == Some(g)))
        .filter(|r| r["x"].as_f64().is_some_and(|x| x > 0.0) && r["mean"].as_f64().is_some_and(|m| m > 0.0))
        .count()
}

#[test]
fn every_figure_contains_its_data_points() {
    let dir = tempfile::tempdir().unwrap();
    let mut counts = std::collections::BTreeMap::new();
    for figure in FIGURES {
        let out = dir.path().join(format!("fig{figure}.svg"));
        let n = plot(figure, &out);
        let svg = std::fs::read_to_string(&out).unwrap();
        assert!(svg.starts_with("<svg"), "{figure}");
        // one marker symbol (<use>) per data point; legend symbols are paths
        assert_eq!(svg.matches("<use ").count(), n, "figure {figure}: one marker per data point");
        assert!(svg.len() < 500_000, "figure {figure}: {} bytes", svg.len());
        assert!(n > 0, "figure {figure}: no data");
        counts.insert(figure, n);
    }
    // the markers are the campaign's data: Fig A1b draws G_qs(γ) twice (collapse and raw),
    // Fig 4 the six curves at the smallest γ, B1 ρ(λ) and D(Ω)
    assert_eq!(counts["a1b"], 2 * positive_curve_points("aqs", "g_qs", None));
    let fig4: usize = ["g_t", "energy_t", "force_t", "dr_t", "f_g_t", "f_energy_t"]
        .iter()
        .map(|q| positive_curve_points("step", q, Some(1e-4)))
        .sum();
    assert_eq!(counts["4"], fig4);
    assert_eq!(
        counts["b1"],
        positive_curve_points("modes", "rho_lambda", None) + positive_curve_points("modes", "dos_omega", None)
    );
    // Fig 6: every β_E and β_F fit of the means at the figure's δφ (1e-2, nearest 1e-4)
    let fits: serde_json::Value = serde_json::from_str(&query("fits", "json", &["--protocol", "step"])).unwrap();
    let fig6 = fits
        .as_array()
        .unwrap()
        .iter()
        .filter(|r| (r["parameter"] == "beta_e" || r["parameter"] == "beta_f") && r["seed"].is_null())
        .filter(|r| r["dphi"].as_f64() == Some(1e-2))
        .count();
    assert_eq!(counts["6"], fig6);
    // the paper's guides are there: dashed power laws, the dotted quench values of Fig 6
    // (as real superscripts: the exponent is a raised, smaller tspan)
    for (figure, guide) in
        [("4", ">−1/2</tspan>"), ("a1b", "(γ/δφ)<tspan"), ("6", "0.92"), ("b2", ">−1</tspan>"), ("a1a", "ω<tspan")]
    {
        let svg = std::fs::read_to_string(dir.path().join(format!("fig{figure}.svg"))).unwrap();
        assert!(svg.contains(guide), "figure {figure}: guide {guide}");
        assert!(
            svg.contains("stroke-dasharray") || svg.matches("<polyline").count() > 4,
            "figure {figure}: dashed references"
        );
    }
    // PNG: the same figure rasterised at --dpi (its width in pt × dpi / 72 pixels)
    let png = dir.path().join("fig1.png");
    let o = jamrheo_on(
        &["plot", "1", "--campaign", "aggregation", "--out", png.to_str().unwrap(), "--dpi", "144"],
        &campaign().db,
    );
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let bytes = std::fs::read(&png).unwrap();
    assert!(bytes.starts_with(b"\x89PNG\r\n\x1a\n") && bytes.len() > 10_000, "{} bytes", bytes.len());
    let svg1 = std::fs::read_to_string(dir.path().join("fig1.svg")).unwrap();
    let width_pt: f64 = svg1.split("width=\"").nth(1).unwrap().split("pt\"").next().unwrap().parse().unwrap();
    let width_px = u32::from_be_bytes(bytes[16..20].try_into().unwrap());
    assert_eq!(width_px, (width_pt * 2.0).ceil() as u32);
    // PDF, and the plotted numbers as CSV beside the figure: one row per point, markers included
    let pdf = dir.path().join("fig5.pdf");
    let csv = dir.path().join("fig5.csv");
    let o = jamrheo_on(
        &["plot", "5", "--campaign", "aggregation", "--out", pdf.to_str().unwrap(), "--csv", csv.to_str().unwrap()],
        &campaign().db,
    );
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(std::fs::read(&pdf).unwrap().starts_with(b"%PDF-"));
    let table = std::fs::read_to_string(&csv).unwrap();
    let mut lines = table.lines();
    assert_eq!(lines.next(), Some("panel,series,x,y,se,n"));
    // the last four fields are numbers (a quoted series label may hold commas)
    let rows: Vec<Vec<&str>> = lines.map(|l| l.rsplitn(5, ',').collect()).collect();
    assert!(rows.len() >= counts["5"], "{} rows for {} markers", rows.len(), counts["5"]);
    assert!(
        rows.iter().all(|r| r.len() == 5 && r[0].parse::<usize>().unwrap() <= 2 && r[3].parse::<f64>().is_ok()),
        "n ≤ 2 seeds"
    );
    assert!(rows.iter().any(|r| r[4].starts_with("(a) inset,")), "the inset's numbers are there");
    // a CSV reader and plain `pandas.read_csv` read the same cells (labels with commas quoted)
    let records: Vec<csv::StringRecord> =
        csv::Reader::from_reader(table.as_bytes()).records().map(|r| r.unwrap()).collect();
    assert!(records.iter().all(|r| r.len() == 6 && r[5].parse::<usize>().is_ok()), "six fields per row");
    let python = std::env::var("JAMRHEO_PYTHON").unwrap_or_else(|_| "python3".into());
    let script = "import pandas, sys\nd = pandas.read_csv(sys.argv[1])\nprint(len(d))\nfor s in d['series']: print(s)";
    match std::process::Command::new(&python).args(["-c", script]).arg(&csv).output() {
        Ok(o) if o.status.success() => {
            let out = String::from_utf8(o.stdout).unwrap();
            let mut lines = out.lines();
            assert_eq!(lines.next(), Some(records.len().to_string().as_str()), "pandas reads every row");
            let series: Vec<&str> = lines.collect();
            assert_eq!(series, records.iter().map(|r| &r[1]).collect::<Vec<_>>(), "pandas reads each label");
        }
        _ => eprintln!("skipped the pandas check: no python3 with pandas (.ci/deps installs it)"),
    }
    // bad figure names and output types are one-line errors
    let o = jamrheo_on(&["plot", "99", "--campaign", "aggregation", "--out", "x.svg"], &campaign().db);
    assert_eq!(o.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&o.stderr).contains("the figures are: 1, 2, 3"));
    let o = jamrheo_on(
        &["plot", "1", "--campaign", "aggregation", "--out", dir.path().join("x.eps").to_str().unwrap()],
        &campaign().db,
    );
    assert_eq!(o.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&o.stderr).contains(".svg, .pdf or .png"));
    assert!(!dir.path().join("x.eps").exists());
    let o = jamrheo_on(
        &["plot", "1", "--campaign", "aggregation", "--out", dir.path().join("x.png").to_str().unwrap(), "--dpi", "0"],
        &campaign().db,
    );
    assert_eq!(o.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&o.stderr).contains("--dpi = 0 is out of range (allowed: 36 … 2400)"));
    assert!(!dir.path().join("x.png").exists());
}

#[test]
fn fits_carry_their_window_and_uncertainty() {
    let json: serde_json::Value = serde_json::from_str(&query("fits", "json", &[])).unwrap();
    let rows = json.as_array().unwrap();
    // β_F has a window at N = 32 (see tests/campaigns/aggregation.toml)
    for parameter in ["beta_f", "gamma_s", "phi0", "beta", "exponent"] {
        let r: Vec<&serde_json::Value> = rows.iter().filter(|r| r["parameter"] == parameter).collect();
        assert!(!r.is_empty(), "no {parameter} fit");
        for x in r {
            let (lo, hi) = (x["window_min"].as_f64().unwrap(), x["window_max"].as_f64().unwrap());
            assert!(lo < hi && x["points"].as_i64().unwrap() >= 3, "{parameter}: window {x}");
            assert!(x["value"].as_f64().is_some() && x["se"].as_f64().is_some_and(|s| s >= 0.0), "{parameter}: {x}");
        }
    }
    // every fit of a mean carries its bootstrap over seeds and the rule of its window
    for x in rows.iter().filter(|r| r["seed"].is_null()) {
        assert!(x["window_rule"].as_str().is_some_and(|w| !w.is_empty()), "{x}");
        if x["parameter"] == "exponent" && x["quantity"] == "pressure" {
            let (lo, hi, se) = (
                x["bootstrap_lo68"].as_f64().unwrap(),
                x["bootstrap_hi68"].as_f64().unwrap(),
                x["bootstrap_se"].as_f64().unwrap(),
            );
            assert!(lo <= hi && se >= 0.0 && x["bootstrap_resamples"].as_i64().unwrap() > 500, "{x}");
        }
    }
    // the pressure grows linearly with δφ (N = 32, 2 seeds: within 0.2 of 1)
    let p = rows.iter().find(|r| r["quantity"] == "pressure").unwrap();
    assert!((p["value"].as_f64().unwrap() - 1.0).abs() < 0.2, "{p}");
    // the onset strain of G_qs grows with δφ
    let onsets: Vec<f64> = rows
        .iter()
        .filter(|r| r["quantity"] == "g_qs" && r["parameter"] == "gamma_s")
        .map(|r| r["value"].as_f64().unwrap())
        .collect();
    assert_eq!(onsets.len(), 2, "two δφ");
    assert!(onsets[0] < onsets[1], "{onsets:?}");
    // a filter keeps the fits at the matching points and those across the grid
    let json: serde_json::Value =
        serde_json::from_str(&query("fits", "json", &["--protocol", "step", "--where", "gamma=1e-4"])).unwrap();
    let rows = json.as_array().unwrap();
    assert!(!rows.is_empty() && rows.iter().all(|r| r["protocol"] == "step" && r["gamma"].as_f64() == Some(1e-4)));
}

#[test]
fn the_report_contains_every_figure_and_table() {
    let c = campaign();
    let dir = tempfile::tempdir().unwrap();
    let o = jamrheo_on(&["report", "--campaign", "aggregation", "--out", dir.path().to_str().unwrap()], &c.db);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let html = std::fs::read_to_string(dir.path().join("report.html")).unwrap();
    for f in FIGURES {
        assert!(html.contains(&format!("<figure id=\"figure-{f}\"><svg")), "figure {f}");
        let csv = std::fs::read_to_string(dir.path().join(format!("fig-{f}.csv"))).unwrap();
        assert!(csv.starts_with("panel,series,x,y,se,n\n") && csv.lines().count() > 1, "figure {f}: plotted numbers");
    }
    for t in ["status", "moduli", "fits"] {
        assert!(html.contains(&format!("<table id=\"{t}\">")), "table {t}");
    }
    assert!(html.contains("id=\"provenance\"") && html.contains("name = &quot;aggregation&quot;"));
    assert!(!html.contains("<script src") && !html.contains("<link"));
}

#[test]
fn validate_regenerates_the_validation_page() {
    let c = campaign();
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(dir.path().join("validation-notes.md"), "## Discussion\n\nhand-written notes\n").unwrap();
    let file = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/campaigns/aggregation.toml");
    let o = jamrheo_on(
        &[
            "validate",
            file.to_str().unwrap(),
            "--out",
            dir.path().to_str().unwrap(),
            "--threads",
            "1",
            "--resamples",
            "100",
        ],
        &c.db,
    );
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(o.status.success(), "{err}");
    let md = std::fs::read_to_string(dir.path().join("VALIDATION.md")).unwrap();
    assert!(md.contains("| § | quantity | paper or literature (source) | N = 32: ours ± SE [68 %] | trend in N | criterion | \\|Δ\\|/SE | estimator on synthetic data | agrees at the largest N? |"), "{md}");
    assert!(md.contains("`aggregation` (`") && md.contains("N = 32, 2 seeds"), "the campaign's line");
    // the campaign's cost is the CPU time its jobs' provenance records, beside their wall time
    let rt = tokio::runtime::Builder::new_current_thread().enable_all().build().unwrap();
    let summaries = rt.block_on(async {
        let s = open_store(&c.db.to_string_lossy()).await.unwrap();
        let v = s.job_summaries().await.unwrap();
        s.close().await;
        v
    });
    let ran: Vec<_> = summaries
        .iter()
        .filter(|j| j.state == JobState::Succeeded && j.campaigns.iter().any(|n| n == "aggregation"))
        .collect();
    let cpu: f64 = ran.iter().map(|j| j.cpu_seconds.expect("cpu time recorded")).sum();
    let wall: f64 = ran.iter().map(|j| j.wall_seconds).sum();
    assert!(md.contains(&format!("Succeeded jobs: {cpu:.0} s of CPU time")), "CPU time {cpu}: {md}");
    assert!(md.contains(&format!("{wall:.0} s of wall time")), "wall time {wall}");
    // every measured exponent carries its bootstrap interval
    let row = md.lines().find(|l| l.contains("z − z_iso ∝ δφ^a")).expect("contact row");
    assert!(row.contains(" [") && row.contains("] ("), "bootstrap interval: {row}");
    // p ∝ δφ holds even at N = 32 (a = 1.04 ± 0.01 when this test was written)
    let row = md.lines().find(|l| l.contains("p ∝ δφ^a")).expect("pressure row");
    assert!(row.ends_with("| yes |"), "{row}");
    // the Fourier comparison (Fig 2) is made at a δφ that both the step and the oscillatory
    // grids hold (1e-2; the oscillatory δφ nearest 1e-4, 1e-3, has no step runs)
    let row = md.lines().find(|l| l.contains("ΔG'_FT / ΔG'_sim − 1")).expect("Fig 2 row");
    assert!(row.contains("(δφ = 0.010, ω = 0.100, γ = 0.010)"), "{row}");
    // rows without data say so instead of passing
    assert!(md.lines().any(|l| l.contains("G_qs(γ → 0)") && l.ends_with("| not measured |")));
    for f in FIGURES {
        assert!(md.contains(&format!("(validation/fig-{f}.svg)")), "figure {f}");
        assert!(std::fs::read_to_string(dir.path().join(format!("validation/fig-{f}.svg")))
            .unwrap()
            .starts_with("<svg"));
    }
    assert!(md.trim_end().ends_with("hand-written notes"), "the notes are appended");
    // too few resamples for a reported uncertainty: one-line error, nothing written
    let o = jamrheo_on(
        &[
            "validate",
            file.to_str().unwrap(),
            "--out",
            dir.path().join("x").to_str().unwrap(),
            "--analyse-only",
            "--resamples",
            "10",
        ],
        &c.db,
    );
    assert!(!o.status.success() && String::from_utf8_lossy(&o.stderr).contains("--resamples = 10 is out of range"));
    assert!(!dir.path().join("x").exists());
}

/// The `x`, `y` of every marker (`<use …/>`) in `svg`.
fn markers_in(svg: &str) -> Vec<(f64, f64)> {
    svg.split("<use ").skip(1).map(|u| (attr(u, "x"), attr(u, "y"))).collect()
}

/// The number in attribute `name="…"` of the element starting `element`.
fn attr(element: &str, name: &str) -> f64 {
    let tag = &element[..element.find('>').unwrap_or(element.len())];
    let key = format!(" {name}=\"");
    let start = tag.find(&key).map(|i| i + key.len()).or_else(|| tag.starts_with(&key[1..]).then_some(key.len() - 1));
    let start = start.unwrap_or_else(|| panic!("no {name} in {tag}"));
    tag[start..].split('"').next().unwrap().parse().unwrap()
}

/// A panel's markers and its inset's box (x, y, w, h), pt.
type Inset = (Vec<(f64, f64)>, [f64; 4]);

/// Each panel with an inset: the main panel's markers and the inset's box.
fn insets_of(svg: &str) -> Vec<Inset> {
    let mut out = Vec::new();
    for panel in svg.split("<g class=\"data\"").skip(1) {
        let Some(i) = panel.find("<rect class=\"inset\"") else { continue };
        let r = &panel[i + 5..];
        out.push((markers_in(&panel[..i]), [attr(r, "x"), attr(r, "y"), attr(r, "width"), attr(r, "height")]));
    }
    out
}

#[test]
fn insets_cover_no_data_point_and_widths_fit_the_page() {
    let dir = tempfile::tempdir().unwrap();
    for figure in ["4", "5", "a1a", "a1b", "b1"] {
        let out = dir.path().join(format!("fig{figure}.svg"));
        plot(figure, &out);
        let svg = std::fs::read_to_string(&out).unwrap();
        let insets = insets_of(&svg);
        assert!(!insets.is_empty(), "figure {figure} has an inset");
        for (markers, [x, y, w, h]) in insets {
            assert!(markers.len() > 3, "figure {figure}: the panel's markers");
            // a marker's radius (2.7 pt) clear of the inset's box
            let covered: Vec<_> = markers
                .iter()
                .filter(|m| m.0 > x - 2.7 && m.0 < x + w + 2.7 && m.1 > y - 2.7 && m.1 < y + h + 2.7)
                .collect();
            assert!(covered.is_empty(), "figure {figure}: the inset {:?} covers {covered:?}", [x, y, w, h]);
        }
    }
    // at most four values of the colour parameter: a discrete legend; more: a colour bar
    let fig4 = std::fs::read_to_string(dir.path().join("fig4.svg")).unwrap();
    let legend = fig4.split("<g class=\"legend-discrete\">").nth(1).expect("a discrete legend").split("</g>").next();
    assert_eq!(legend.unwrap().matches("<path ").count(), 2, "one symbol per δφ (1e-2, 3e-2)");
    assert!(!fig4.contains("colour-bar"));
    let fig1 = dir.path().join("fig1.svg");
    plot("1", &fig1);
    let fig1 = std::fs::read_to_string(&fig1).unwrap();
    assert!(fig1.contains("<g class=\"colour-bar\">") && !fig1.contains("legend-discrete"), "six δφ: a colour bar");
    // widths: a page by default (two columns were 716 pt), any length on request
    let width_of = |args: &[&str]| {
        let out = dir.path().join("w.svg");
        let mut a = vec!["plot", "4", "--campaign", "aggregation", "--out", out.to_str().unwrap()];
        a.extend_from_slice(args);
        let o = jamrheo_on(&a, &campaign().db);
        assert!(o.status.success(), "{args:?}: {}", String::from_utf8_lossy(&o.stderr));
        let svg = std::fs::read_to_string(&out).unwrap();
        svg.split("width=\"").nth(1).unwrap().split("pt\"").next().unwrap().parse::<f64>().unwrap()
    };
    assert_eq!(fig4.split("width=\"").nth(1).unwrap().split("pt\"").next(), Some("510"));
    assert_eq!(width_of(&["--width", "246pt"]), 246.0);
    assert_eq!(width_of(&["--width", "510pt"]), 510.0);
    assert_eq!(width_of(&["--width", "8.6cm"]), 243.8);
    assert_eq!(width_of(&["--width", "7in"]), 504.0);
    let bad = dir.path().join("bad.pdf");
    let o = jamrheo_on(
        &["plot", "4", "--campaign", "aggregation", "--out", bad.to_str().unwrap(), "--width", "10pt"],
        &campaign().db,
    );
    assert_eq!(o.status.code(), Some(1));
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        err.contains("--width = \"10pt\" is not a length from 144pt to 1440pt") && err.lines().count() == 1,
        "{err}"
    );
    assert!(!bad.exists());
}

#[test]
fn a_figure_off_the_grid_or_without_data_is_an_error_naming_what_is_missing() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("f.pdf");
    let run = |args: &[&str]| {
        let mut a = vec!["plot"];
        a.extend_from_slice(args);
        a.extend_from_slice(&["--campaign", "aggregation", "--out", out.to_str().unwrap()]);
        jamrheo_on(&a, &campaign().db)
    };
    let o = run(&["5", "--dphi", "0.5"]);
    assert_eq!(o.status.code(), Some(1));
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        err.contains("figure 5: --dphi = 0.5 is not on the grid of the campaign's step jobs (allowed: 1e-2, 3e-2)"),
        "{err}"
    );
    let o = run(&["7", "--dphi", "3e-2"]);
    assert_eq!(o.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&o.stderr).contains("modes jobs (allowed: 1e-2)"));
    // on the grid, but no β fit there (N = 32: only at δφ = 1e-2)
    let o = run(&["6", "--dphi", "3e-2"]);
    assert_eq!(o.status.code(), Some(1));
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains("figure 6 has no data points: its 8 usable step jobs give no plottable value"), "{err}");
    assert!(!out.exists(), "nothing written");
    // a slice on the grid draws
    let o = run(&["5", "--dphi", "3e-2"]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
}

/// Chromium for the browser test: `JAMRHEO_CHROMIUM`, else the first of the usual names on
/// the PATH.
fn chromium() -> Option<String> {
    if let Ok(c) = std::env::var("JAMRHEO_CHROMIUM") {
        return Some(c);
    }
    ["chromium", "chromium-browser", "google-chrome"]
        .into_iter()
        .map(String::from)
        .find(|c| std::process::Command::new(c).arg("--version").output().is_ok_and(|o| o.status.success()))
}

/// Runs headless Chromium on `page` with `args`, within 60 s; returns its stdout.
fn browse(chromium: &str, profile: &Path, args: &[&str], page: &Path) -> String {
    let o = std::process::Command::new("timeout")
        .args(["60", chromium, "--headless=new", "--no-sandbox", "--disable-gpu", "--hide-scrollbars"])
        .arg(format!("--user-data-dir={}", profile.display()))
        .args(args)
        .arg(format!("file://{}", page.display()))
        .output()
        .expect("chromium runs");
    assert!(o.status.success(), "chromium {args:?}: {}", String::from_utf8_lossy(&o.stderr));
    String::from_utf8(o.stdout).unwrap()
}

/// The pixels of `png` in the box `[x, y, w, h]` (px) that are not white paper: any channel
/// below 230 of 255.
fn ink(png: &Path, [x, y, w, h]: [f64; 4]) -> usize {
    let p = resvg::tiny_skia::Pixmap::decode_png(&std::fs::read(png).unwrap()).unwrap();
    // two pixels inside the box's edges, off the backdrop's own antialiasing
    let (x0, y0) = (x.ceil() as u32 + 2, y.ceil() as u32 + 2);
    let (x1, y1) = ((x + w).floor() as u32 - 2, (y + h).floor() as u32 - 2);
    assert!(x1 <= p.width() && y1 <= p.height(), "the box {:?} inside {}×{}", [x, y, w, h], p.width(), p.height());
    let mut n = 0;
    for j in y0..y1 {
        for i in x0..x1 {
            let c = p.pixel(i, j).unwrap().demultiply();
            if c.red().min(c.green()).min(c.blue()) < 230 {
                n += 1;
            }
        }
    }
    n
}

#[test]
fn the_report_as_a_person_sees_it_in_chromium() {
    let Some(chromium) = chromium() else {
        assert!(
            std::env::var_os("JAMRHEO_REQUIRE_CHROMIUM").is_none(),
            "JAMRHEO_REQUIRE_CHROMIUM is set but no chromium was found (.ci/deps installs it)"
        );
        eprintln!("skipped the browser test: no chromium on the PATH (.ci/deps installs it)");
        return;
    };
    let dir = tempfile::tempdir().unwrap();
    let (report, profile) = (dir.path().join("report"), dir.path().join("profile"));
    let o = jamrheo_on(&["report", "--campaign", "aggregation", "--out", report.to_str().unwrap()], &campaign().db);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let page = report.join("report.html");
    let html = std::fs::read_to_string(&page).unwrap();
    let probe = include_str!("data/report-probe.js");
    let probed = report.join("probe.html");
    std::fs::write(&probed, html.replace("</body>", &format!("<script>{probe}</script></body>"))).unwrap();
    let probe_at = |width: u32| -> serde_json::Value {
        let size = format!("--window-size={width},900");
        let dom = browse(&chromium, &profile, &[&size, "--dump-dom"], &probed);
        // the last: the page's end, after the probe's own source
        let json =
            dom.rsplit("<pre id=\"probe\">").next().and_then(|s| s.split("</pre>").next()).expect("the probe ran");
        serde_json::from_str(&json.replace("&lt;", "<").replace("&gt;", ">").replace("&amp;", "&")).unwrap()
    };
    // a laptop's window, and a narrow one: the figures shrink, the tables wrap
    let narrow = probe_at(700);
    assert_eq!(narrow["overflow"], serde_json::json!([]), "overflowing elements at 700 px");
    let p = probe_at(1200);
    let list = |k: &str| p[k].as_array().unwrap().iter().map(|v| v.as_str().unwrap().to_string()).collect::<Vec<_>>();
    // every id unique (13 inline SVGs, each with its marker symbols and clip paths)
    let ids = list("ids");
    assert!(ids.len() > 13 * 12, "{} ids", ids.len());
    assert_eq!(list("duplicate_ids"), Vec::<String>::new(), "repeated ids");
    // every <use> and clip path resolves inside its own figure, every link to a file beside the page
    assert_eq!(list("broken_fragments"), Vec::<String>::new(), "references that resolve elsewhere or nowhere");
    let links = list("links");
    assert_eq!(links.len(), 13, "{links:?}");
    for l in &links {
        match l.strip_prefix('#') {
            Some(id) => assert!(ids.iter().any(|i| i == id), "link {l}"),
            None => assert!(report.join(l.split('#').next().unwrap()).is_file(), "link {l} resolves"),
        }
    }
    // nothing wider than the page, its parent or its own box
    assert_eq!(list("overflow"), Vec::<String>::new(), "overflowing elements at 1200 px");
    // Fig 4(a)'s inset in the browser has the ink of the standalone PNG (96 dpi: 1 pt = 4/3 px,
    // as in the browser)
    let boxed = |k: &str| -> [f64; 4] {
        let v: Vec<f64> = p[k].as_array().expect(k).iter().map(|x| x.as_f64().unwrap()).collect();
        [v[0], v[1], v[2], v[3]]
    };
    let (inset, figure) = (boxed("inset"), boxed("figure"));
    let shot = dir.path().join("shot.png");
    let size = format!("--window-size=1200,{}", (figure[1] + figure[3]).ceil() as u32 + 20);
    browse(&chromium, &profile, &[&size, &format!("--screenshot={}", shot.display())], &page);
    let (png, svg) = (dir.path().join("fig4.png"), dir.path().join("fig4.svg"));
    for out in [&png, &svg] {
        let o = jamrheo_on(
            &["plot", "4", "--campaign", "aggregation", "--out", out.to_str().unwrap(), "--dpi", "96"],
            &campaign().db,
        );
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    }
    let svg = std::fs::read_to_string(&svg).unwrap();
    let width_pt: f64 = svg.split("width=\"").nth(1).unwrap().split("pt\"").next().unwrap().parse().unwrap();
    let view_w: f64 = svg.split("viewBox=\"0 0 ").nth(1).unwrap().split(' ').next().unwrap().parse().unwrap();
    let k = width_pt / view_w * 96.0 / 72.0;
    let r = &svg[svg.find("<rect class=\"inset\"").expect("Fig 4(a) has an inset") + 5..];
    let standalone = [attr(r, "x") * k, attr(r, "y") * k, attr(r, "width") * k, attr(r, "height") * k];
    assert!((standalone[2] - inset[2]).abs() < 1.0, "same size: {standalone:?} and {inset:?}");
    let (seen, drawn) = (ink(&shot, inset), ink(&png, standalone));
    let ratio = seen as f64 / drawn as f64;
    eprintln!("Fig 4(a) inset: {seen} px of ink in Chromium, {drawn} in the PNG, ratio {ratio:.4}");
    assert!(drawn > 1000, "the inset is drawn ({drawn} px of ink)");
    assert!((ratio - 1.0).abs() <= 0.05, "Chromium {seen} px vs PNG {drawn} px");
}
