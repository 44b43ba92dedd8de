//! Issue 8 through the real binary on a real SQLite file: tests/campaigns/aggregation.toml is
//! run once per test binary (N = 32, 2 seeds); then `query` CSV and JSON parse back to the
//! same numbers, the moduli equal the hand-computed mean and standard error of the stored
//! scalars, an unknown `--where` field lists the valid ones, every figure's SVG holds one
//! circle per data point, and the report page holds every figure and table.

use jamrheo::engine::store::sqlite::SqliteStore;
use jamrheo::engine::store::JobStore;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};
use std::sync::OnceLock;

const BIN: &str = env!("CARGO_BIN_EXE_jamrheo");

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
        let o = jamrheo(&["run", file.to_str().unwrap(), "--threads", "2"], &db);
        assert!(o.status.success(), "run: {}", String::from_utf8_lossy(&o.stderr));
        Campaign { _dir: dir, db }
    })
}

fn jamrheo(args: &[&str], db: &Path) -> Output {
    Command::new(BIN).env("HDF5_USE_FILE_LOCKING", "FALSE").args(args).env("JAMRHEO_DB", db).output().expect("jamrheo runs")
}

fn query(what: &str, format: &str, extra: &[&str]) -> String {
    let c = campaign();
    let mut args = vec!["query", what, "--campaign", "aggregation", "--format", format];
    args.extend_from_slice(extra);
    let o = jamrheo(&args, &c.db);
    assert!(o.status.success(), "query {what}: {}", String::from_utf8_lossy(&o.stderr));
    String::from_utf8(o.stdout).unwrap()
}

#[test]
fn csv_and_json_parse_back_to_the_same_numbers() {
    for what in ["moduli", "curves", "fits"] {
        let csv = query(what, "csv", &[]);
        let json: serde_json::Value = serde_json::from_str(&query(what, "json", &[])).unwrap();
        let rows = json.as_array().unwrap();
        let mut lines = csv.lines();
        let header: Vec<&str> = lines.next().unwrap().split(',').collect();
        let body: Vec<&str> = lines.collect();
        assert_eq!(body.len(), rows.len(), "{what}: same number of rows");
        assert!(!rows.is_empty(), "{what}: some rows");
        let mut numbers = 0;
        for (line, obj) in body.iter().zip(rows) {
            for (k, cell) in header.iter().zip(line.split(',')) {
                let v = &obj[*k];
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
    let v: Vec<f64> = rows.iter().filter(|r| r.kind.as_str() == "step" && r.name == "g_0").map(|r| r.value).collect();
    assert_eq!(v.len(), 2, "two seeds");
    let (mean, se) = ((v[0] + v[1]) / 2.0, (v[0] - v[1]).abs() / 2.0);
    let json: serde_json::Value = serde_json::from_str(&query("moduli", "json", &["--protocol", "step"])).unwrap();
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
    let o = jamrheo(&["query", "moduli", "--campaign", "aggregation", "--where", "dphi=1e-2,phi=3"], &c.db);
    assert_eq!(o.status.code(), Some(1));
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains("unknown field \"phi\"") && err.contains("dphi, gamma, omega, seed"), "{err}");
    // text meant as SQL is a value, never SQL
    let o = jamrheo(&["query", "moduli", "--campaign", "aggregation' OR 1=1 --"], &c.db);
    assert_eq!(o.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&o.stderr).contains("no campaign named"));
}

#[test]
fn every_figure_contains_its_data_points() {
    let c = campaign();
    let dir = tempfile::tempdir().unwrap();
    for (figure, at_least) in [("1", 2), ("4", 4 * 10), ("a1b", 5)] {
        let out = dir.path().join(format!("fig{figure}.svg"));
        let o = jamrheo(&["plot", figure, "--campaign", "aggregation", "--out", out.to_str().unwrap()], &c.db);
        let err = String::from_utf8_lossy(&o.stderr).to_string();
        assert!(o.status.success(), "plot {figure}: {err}");
        let n: usize = err.split("figure ").nth(1).and_then(|s| s.split(": ").nth(1)).and_then(|s| s.split(' ').next()).unwrap().parse().unwrap();
        let svg = std::fs::read_to_string(&out).unwrap();
        assert!(svg.starts_with("<svg"), "{figure}");
        // the markers (r = 3; error bars add an r = 2 ring at the mean where s.e. > 0)
        assert_eq!(svg.matches("<circle").filter(|_| true).count(), svg.matches("r=\"3\"").count() + svg.matches("r=\"2\"").count());
        assert_eq!(svg.matches(" r=\"3\"").count(), n, "figure {figure}: one marker per data point");
        assert!(n >= at_least, "figure {figure}: {n} points");
        if figure == "4" {
            assert!(svg.contains("stroke-dasharray") || svg.matches("<polyline").count() > 4, "dashed references");
        }
    }
    let o = jamrheo(&["plot", "99", "--campaign", "aggregation", "--out", "x.svg"], &c.db);
    assert_eq!(o.status.code(), Some(1));
}

#[test]
fn the_report_contains_every_figure_and_table() {
    let c = campaign();
    let dir = tempfile::tempdir().unwrap();
    let o = jamrheo(&["report", "--campaign", "aggregation", "--out", dir.path().to_str().unwrap()], &c.db);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let html = std::fs::read_to_string(dir.path().join("report.html")).unwrap();
    for f in ["1", "4", "a1b"] {
        assert!(html.contains(&format!("<figure id=\"figure-{f}\"><svg")), "figure {f}");
    }
    for t in ["status", "moduli", "fits"] {
        assert!(html.contains(&format!("<table id=\"{t}\">")), "table {t}");
    }
    assert!(html.contains("id=\"provenance\"") && html.contains("name = &quot;aggregation&quot;"));
    assert!(!html.contains("<script src") && !html.contains("<link"));
}
