//! `jamrheo query moduli|curves|fits --campaign C [--protocol P] [--where dphi=1e-4,…]
//! --format table|csv|json` (issue 8): aggregated scalars, averaged curves and power-law fits
//! of the averaged curves, from the store query `SqliteStore::campaign_jobs` (constant SQL,
//! bound parameters) and the result files, through `analysis::aggregate`.

use super::db::{self, DbArgs};
use anyhow::{bail, Context, Result};
use jamrheo::analysis::aggregate::{self, AveragedCurve, Curve, GridPoint};
use jamrheo::analysis::fits::fit_power_law;
use jamrheo::engine::graph::JobKind;
use jamrheo::engine::store::{JobFilter, JobRecord};
use jamrheo::io::packing::ParameterValue;
use jamrheo::io::results::read_results;
use std::path::Path;
use std::str::FromStr;

/// What to query.
#[derive(Clone, Copy, Debug, clap::ValueEnum)]
pub enum What {
    /// Every scalar result per grid point: n, mean, s.d., s.e., expected, failed, not stationary.
    Moduli,
    /// Curves averaged pointwise over seeds, with the s.e. per point.
    Curves,
    /// Power-law fits of the averaged step curves (window and uncertainty) and the per-sample exponents.
    Fits,
}

/// Output format.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum Format {
    Table,
    Csv,
    Json,
}

/// `jamrheo query` flags.
#[derive(clap::Args, Clone, Debug)]
pub struct QueryArgs {
    /// moduli | curves | fits.
    #[arg(value_enum)]
    pub what: What,
    #[command(flatten)]
    pub db: DbArgs,
    /// The campaign.
    #[arg(long)]
    pub campaign: String,
    /// Only this protocol (prepare, packing, aqs, oscillatory, step, modes).
    #[arg(long)]
    pub protocol: Option<String>,
    /// Filters, e.g. dphi=1e-4,omega=1e-2 (fields: dphi, gamma, omega, seed).
    #[arg(long = "where")]
    pub filter: Option<String>,
    /// table | csv | json.
    #[arg(long, value_enum, default_value = "table")]
    pub format: Format,
}

/// A cell of an output table.
#[derive(Clone, Debug, PartialEq)]
pub enum Cell {
    Text(String),
    Num(f64),
    Int(i64),
    Null,
}

impl From<Option<f64>> for Cell {
    fn from(v: Option<f64>) -> Self {
        v.map(Cell::Num).unwrap_or(Cell::Null)
    }
}

/// A result table: named columns, rows of cells.
#[derive(Clone, Debug, Default)]
pub struct Table {
    pub columns: Vec<&'static str>,
    pub rows: Vec<Vec<Cell>>,
}

impl Table {
    /// The table as aligned text.
    pub fn to_text(&self) -> String {
        let cells: Vec<Vec<String>> = self
            .rows
            .iter()
            .map(|r| {
                r.iter()
                    .map(|c| match c {
                        Cell::Text(s) => s.clone(),
                        Cell::Num(x) => format!("{x:.6e}"),
                        Cell::Int(i) => i.to_string(),
                        Cell::Null => "-".into(),
                    })
                    .collect()
            })
            .collect();
        let w: Vec<usize> = (0..self.columns.len())
            .map(|i| cells.iter().map(|r| r[i].chars().count()).chain([self.columns[i].len()]).max().unwrap_or(0))
            .collect();
        let line = |v: Vec<String>| v.iter().zip(&w).map(|(s, &w)| format!("{s:>w$}")).collect::<Vec<_>>().join("  ");
        let mut out = line(self.columns.iter().map(|s| s.to_string()).collect());
        out.push('\n');
        for r in cells {
            out.push_str(&line(r));
            out.push('\n');
        }
        out
    }

    /// CSV: a header row; numbers in Rust's shortest round-trip form (exact), empty for none.
    pub fn to_csv(&self) -> String {
        let mut out = self.columns.join(",");
        out.push('\n');
        for r in &self.rows {
            let v: Vec<String> = r
                .iter()
                .map(|c| match c {
                    Cell::Text(s) if s.contains([',', '"', '\n']) => format!("\"{}\"", s.replace('"', "\"\"")),
                    Cell::Text(s) => s.clone(),
                    Cell::Num(x) => format!("{x:?}"),
                    Cell::Int(i) => i.to_string(),
                    Cell::Null => String::new(),
                })
                .collect();
            out.push_str(&v.join(","));
            out.push('\n');
        }
        out
    }

    /// JSON: an array of objects (NaN and ±∞ as null).
    pub fn to_json(&self) -> serde_json::Value {
        let rows = self
            .rows
            .iter()
            .map(|r| {
                let m: serde_json::Map<String, serde_json::Value> = self
                    .columns
                    .iter()
                    .zip(r)
                    .map(|(k, c)| {
                        let v = match c {
                            Cell::Text(s) => serde_json::Value::from(s.clone()),
                            Cell::Num(x) => serde_json::Number::from_f64(*x).map(serde_json::Value::Number).unwrap_or(serde_json::Value::Null),
                            Cell::Int(i) => serde_json::Value::from(*i),
                            Cell::Null => serde_json::Value::Null,
                        };
                        (k.to_string(), v)
                    })
                    .collect();
                serde_json::Value::Object(m)
            })
            .collect();
        serde_json::Value::Array(rows)
    }

    /// Renders in `format`.
    pub fn render(&self, format: Format) -> String {
        match format {
            Format::Table => self.to_text(),
            Format::Csv => self.to_csv(),
            Format::Json => serde_json::to_string_pretty(&self.to_json()).unwrap_or_default() + "\n",
        }
    }
}

/// Curves of each protocol: (protocol, x series, y series).
pub const CURVES: &[(JobKind, &str, &[&str])] = &[
    (JobKind::Aqs, "strain", &["g_qs", "shear_stress", "energy_per_particle", "z"]),
    (
        JobKind::Step,
        "time",
        &["g_t", "energy_t", "force_t", "dr_t", "shear_stress_t", "delta_g_t", "delta_energy_t", "f_g_t", "f_energy_t"],
    ),
    (JobKind::Oscillatory, "cycle", &["cycle_storage_modulus", "cycle_loss_modulus"]),
    (JobKind::Modes, "lambda_centers", &["rho_lambda", "a_lambda", "b_lambda"]),
    (JobKind::Modes, "omega_centers", &["dos_omega"]),
    (JobKind::Modes, "time", &["dg_harmonic", "de_harmonic", "dg_simulated", "de_simulated"]),
];

/// One averaged curve of one grid point.
#[derive(Clone, Debug)]
pub struct CurveAggregate {
    pub point: GridPoint,
    pub x_name: &'static str,
    pub y_name: &'static str,
    pub curve: AveragedCurve,
    pub n_expected: usize,
    pub n_failed: usize,
    pub n_not_stationary: usize,
    /// Per-sample numeric attributes of the result files (fit windows, …), keyed by name.
    pub attributes: Vec<std::collections::BTreeMap<String, f64>>,
}

/// The parsed filter: `--protocol` and `--where`.
pub fn filter(protocol: Option<&str>, filter: Option<&str>) -> Result<JobFilter> {
    let mut f = JobFilter::parse_where(filter.unwrap_or(""))?;
    if let Some(p) = protocol {
        f.kind = Some(JobKind::from_str(p).map_err(|e| anyhow::anyhow!("--protocol: {e}"))?);
    }
    Ok(f)
}

/// The jobs of a campaign matching `f`.
pub fn jobs(db_args: &DbArgs, campaign: &str, f: &JobFilter) -> Result<Vec<JobRecord>> {
    let rt = db::runtime()?;
    let store = db::open(&rt, db_args)?;
    let jobs = rt.block_on(store.campaign_jobs(campaign, f))?;
    rt.block_on(store.close());
    Ok(jobs)
}

/// Averages every curve of [`CURVES`] over the seeds of each grid point.
pub fn curves(data_dir: &Path, jobs: &[JobRecord]) -> Result<Vec<CurveAggregate>> {
    let mut groups: Vec<(GridPoint, Vec<&JobRecord>)> = Vec::new();
    for j in jobs {
        let p = aggregate::grid_point(j);
        match groups.iter_mut().find(|g| g.0 == p) {
            Some(g) => g.1.push(j),
            None => groups.push((p, vec![j])),
        }
    }
    let mut out = Vec::new();
    for (point, group) in groups {
        let kind = group[0].kind;
        let mut files = Vec::new();
        let (mut failed, mut not_stationary) = (0, 0);
        for j in &group {
            match aggregate::outcome(j, "") {
                Some(aggregate::Outcome::Failed) => failed += 1,
                Some(aggregate::Outcome::NotStationary) => not_stationary += 1,
                _ if j.state == "succeeded" => {
                    if let (Some(rel), true) = (&j.result_path, CURVES.iter().any(|c| c.0 == kind)) {
                        let r = read_results(&data_dir.join(rel))?;
                        files.push(r);
                    }
                }
                _ => {}
            }
        }
        let attributes: Vec<std::collections::BTreeMap<String, f64>> = files
            .iter()
            .map(|f| {
                f.attributes
                    .iter()
                    .filter_map(|(k, v)| match v {
                        ParameterValue::Number(x) => Some((k.clone(), *x)),
                        _ => None,
                    })
                    .collect()
            })
            .collect();
        for (k, x_name, ys) in CURVES.iter().filter(|c| c.0 == kind) {
            let _ = k;
            for y_name in ys.iter() {
                let cs: Vec<Curve> = files
                    .iter()
                    .filter_map(|f| {
                        let x = f.series.get(*x_name)?;
                        let y = f.series.get(*y_name)?;
                        let n = x.len().min(y.len());
                        (n > 0).then(|| Curve { x: x[..n].to_vec(), y: y[..n].to_vec() })
                    })
                    .collect();
                if cs.is_empty() {
                    continue;
                }
                let grid = aggregate::common_grid(&cs);
                out.push(CurveAggregate {
                    point: point.clone(),
                    x_name: *x_name,
                    y_name: *y_name,
                    curve: aggregate::average_curves(&cs, &grid),
                    n_expected: group.len(),
                    n_failed: failed,
                    n_not_stationary: not_stationary,
                    attributes: attributes.clone(),
                });
            }
        }
    }
    Ok(out)
}

fn point_cells(p: &GridPoint) -> Vec<Cell> {
    vec![Cell::Text(p.protocol.clone()), p.dphi.into(), p.omega.into(), p.gamma.into()]
}

/// `moduli`: every scalar aggregated.
pub fn moduli_table(jobs: &[JobRecord]) -> Table {
    let mut t = Table {
        columns: vec!["protocol", "dphi", "omega", "gamma", "quantity", "n", "mean", "sd", "se", "n_expected", "n_failed", "n_not_stationary"],
        rows: Vec::new(),
    };
    for (name, a) in aggregate::aggregate_scalars(jobs) {
        let mut r = point_cells(&a.point);
        r.extend([
            Cell::Text(name),
            Cell::Int(a.stats.n as i64),
            Cell::Num(a.stats.mean),
            Cell::Num(a.stats.sd),
            Cell::Num(a.stats.se),
            Cell::Int(a.n_expected as i64),
            Cell::Int(a.n_failed as i64),
            Cell::Int(a.n_not_stationary as i64),
        ]);
        t.rows.push(r);
    }
    t
}

/// `curves`: one row per curve point.
pub fn curves_table(curves: &[CurveAggregate]) -> Table {
    let mut t = Table {
        columns: vec!["protocol", "dphi", "omega", "gamma", "quantity", "x_name", "x", "n", "mean", "sd", "se", "n_expected", "n_failed", "n_not_stationary"],
        rows: Vec::new(),
    };
    for c in curves {
        for (x, s) in c.curve.x.iter().zip(&c.curve.stats) {
            let mut r = point_cells(&c.point);
            r.extend([
                Cell::Text(c.y_name.into()),
                Cell::Text(c.x_name.into()),
                Cell::Num(*x),
                Cell::Int(s.n as i64),
                Cell::Num(s.mean),
                Cell::Num(s.sd),
                Cell::Num(s.se),
                Cell::Int(c.n_expected as i64),
                Cell::Int(c.n_failed as i64),
                Cell::Int(c.n_not_stationary as i64),
            ]);
            t.rows.push(r);
        }
    }
    t
}

/// The step observables fitted as power laws, as in `StepResult::fit` (ΔG = G − G(∞) and ΔE,
/// F, δr): (curve, exponent name, sign: β = sign · slope).
pub const FITTED: [(&str, &str, f64); 4] =
    [("delta_g_t", "beta_g", -1.0), ("delta_energy_t", "beta_e", -1.0), ("force_t", "beta_f", -1.0), ("dr_t", "beta_dr", 1.0)];

/// A power-law fit of an averaged curve.
#[derive(Clone, Debug)]
pub struct CurveFit {
    pub point: GridPoint,
    pub quantity: &'static str,
    pub exponent_name: &'static str,
    /// β from the fit of the mean curve, its standard error, prefactor, window, points.
    pub exponent: f64,
    pub exponent_se: f64,
    pub prefactor: f64,
    pub slope: f64,
    pub t_min: f64,
    pub t_max: f64,
    pub points: usize,
    /// The per-sample exponents: mean and standard error, n.
    pub per_sample: aggregate::Stats,
}

/// Fits each averaged step curve over the geometric mean of the per-sample fit windows.
pub fn fits(curves: &[CurveAggregate]) -> Vec<CurveFit> {
    let mut out = Vec::new();
    for c in curves.iter().filter(|c| c.point.protocol == "step") {
        let Some((_, beta, sign)) = FITTED.iter().find(|f| f.0 == c.y_name) else { continue };
        let gm = |key: String| {
            let v: Vec<f64> = c.attributes.iter().filter_map(|a| a.get(&key).copied()).filter(|x| *x > 0.0).collect();
            (!v.is_empty()).then(|| (v.iter().map(|x| x.ln()).sum::<f64>() / v.len() as f64).exp())
        };
        let (lo, hi) = match (gm(format!("{beta}_t_min")), gm(format!("{beta}_t_max"))) {
            (Some(a), Some(b)) => (a * (1.0 - 1e-12), b * (1.0 + 1e-12)),
            _ => (0.0, f64::INFINITY),
        };
        let per: Vec<f64> = c.attributes.iter().filter_map(|a| a.get(*beta).copied()).filter(|x| x.is_finite()).collect();
        let Some(f) = fit_power_law(&c.curve.x, &c.curve.mean(), lo, hi) else { continue };
        out.push(CurveFit {
            point: c.point.clone(),
            quantity: c.y_name,
            exponent_name: *beta,
            exponent: sign * f.slope,
            exponent_se: f.slope_standard_error,
            prefactor: f.prefactor,
            slope: f.slope,
            t_min: f.t_min,
            t_max: f.t_max,
            points: f.points,
            per_sample: aggregate::Stats::of(&per),
        });
    }
    out
}

/// `fits`: one row per fit.
pub fn fits_table(fits: &[CurveFit]) -> Table {
    let mut t = Table {
        columns: vec![
            "protocol", "dphi", "omega", "gamma", "quantity", "exponent_name", "exponent", "exponent_se", "prefactor", "t_min",
            "t_max", "points", "per_sample_n", "per_sample_mean", "per_sample_se",
        ],
        rows: Vec::new(),
    };
    for f in fits {
        let mut r = point_cells(&f.point);
        r.extend([
            Cell::Text(f.quantity.into()),
            Cell::Text(f.exponent_name.into()),
            Cell::Num(f.exponent),
            Cell::Num(f.exponent_se),
            Cell::Num(f.prefactor),
            Cell::Num(f.t_min),
            Cell::Num(f.t_max),
            Cell::Int(f.points as i64),
            Cell::Int(f.per_sample.n as i64),
            Cell::Num(f.per_sample.mean),
            Cell::Num(f.per_sample.se),
        ]);
        t.rows.push(r);
    }
    t
}

/// `jamrheo query`.
pub fn run(a: &QueryArgs) -> Result<()> {
    let f = filter(a.protocol.as_deref(), a.filter.as_deref())?;
    let jobs = jobs(&a.db, &a.campaign, &f)?;
    if jobs.is_empty() {
        bail!("campaign {}: no job matches the filter", a.campaign);
    }
    let table = match a.what {
        What::Moduli => moduli_table(&jobs),
        What::Curves => curves_table(&curves(&a.db.data_dir()?, &jobs).context("reading result files")?),
        What::Fits => fits_table(&fits(&curves(&a.db.data_dir()?, &jobs).context("reading result files")?)),
    };
    print!("{}", table.render(a.format));
    Ok(())
}
