//! `jamrheo query moduli|curves|fits --campaign C [--protocol P] [--where dphi=1e-4,…]
//! [--format table|csv|json]`: aggregated scalars, averaged curves and every fit, from
//! the store query `campaign_jobs` (constant SQL, bound parameters) and the result files,
//! through `analysis::aggregate` and `analysis::derived`.

use super::db::{self, DbArgs};
use anyhow::{bail, Result};
use jamrheo::analysis::aggregate::{self, GridPoint};
use jamrheo::analysis::dataset::Dataset;
use jamrheo::analysis::derived::{self, CurveAggregate, Fit};
use jamrheo::engine::graph::JobKind;
use jamrheo::engine::store::{JobFilter, JobRecord};
use std::str::FromStr;

/// What to query.
#[derive(Clone, Copy, Debug, clap::ValueEnum)]
pub enum What {
    /// Every scalar result per grid point: n, mean, s.d., s.e., expected, failed, not stationary.
    Moduli,
    /// Curves averaged pointwise over seeds, with the s.e. per point.
    Curves,
    /// Every fit with its window and uncertainty: step exponents β_G, β_E, β_F, β_δr; onset
    /// strains γ_s; φ0 and β of (φ − φ0)^β; scaling laws across δφ and ω.
    Fits,
}

use super::style::Format;

/// Which jobs of a campaign a `query` or `find` reads.
#[derive(clap::Args, Clone, Debug)]
pub struct Selection {
    /// The campaign.
    #[arg(long)]
    pub campaign: String,
    /// Only this protocol (prepare, packing, aqs, oscillatory, step, modes).
    #[arg(long)]
    pub protocol: Option<String>,
    /// Filters, e.g. dphi=1e-4,omega=1e-2 (fields: dphi, gamma, omega, seed).
    #[arg(long = "where")]
    pub filter: Option<String>,
}

impl Selection {
    /// The store's filter of the protocol and `--where` fields.
    pub fn job_filter(&self) -> Result<JobFilter> {
        filter(self.protocol.as_deref(), self.filter.as_deref())
    }
}

/// `jamrheo query` flags.
#[derive(clap::Args, Clone, Debug)]
pub struct QueryArgs {
    /// moduli | curves | fits.
    #[arg(value_enum)]
    pub what: What,
    #[command(flatten)]
    pub db: DbArgs,
    #[command(flatten)]
    pub select: Selection,
    #[command(flatten)]
    pub output: super::style::FormatArgs,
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
    /// The table as aligned text: right-aligned columns two spaces apart (comfy-table, no
    /// borders), numbers to seven significant digits, `-` for none.
    pub fn to_text(&self) -> String {
        let rows = self.rows.iter().map(|r| {
            r.iter()
                .map(|c| match c {
                    Cell::Text(s) => s.clone(),
                    Cell::Num(x) => format!("{x:.6e}"),
                    Cell::Int(i) => i.to_string(),
                    Cell::Null => "-".into(),
                })
                .collect()
        });
        super::style::aligned(self.columns.iter().map(|c| c.to_string()).collect(), rows, &[])
    }

    /// CSV (the `csv` crate: a field holding a comma, a quote or a line break is quoted): a
    /// header row; numbers in Rust's shortest round-trip form (exact), empty for none.
    pub fn to_csv(&self) -> String {
        let rows = self.rows.iter().map(|r| {
            r.iter()
                .map(|c| match c {
                    Cell::Text(s) => s.clone(),
                    Cell::Num(x) => format!("{x:?}"),
                    Cell::Int(i) => i.to_string(),
                    Cell::Null => String::new(),
                })
                .collect::<Vec<_>>()
        });
        jamrheo::io::csv_text(std::iter::once(self.columns.iter().map(|c| c.to_string()).collect()).chain(rows))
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
                            Cell::Num(x) => serde_json::Number::from_f64(*x)
                                .map(serde_json::Value::Number)
                                .unwrap_or(serde_json::Value::Null),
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
    let store = db::open_read(&rt, db_args)?;
    let jobs = rt.block_on(store.campaign_jobs(campaign, f))?;
    rt.block_on(store.close());
    Ok(jobs)
}

/// The dataset of `jobs` (their result files read).
pub fn dataset(db_args: &DbArgs, jobs: Vec<JobRecord>) -> Result<Dataset> {
    Dataset::load(&db_args.data_dir()?, jobs)
        .map_err(|e| anyhow::anyhow!("reading result files: {}: {}", e.path.display(), e.message))
}

/// Every fit of the campaign: the step exponents, the onset strains, φ0 and β, the scaling
/// laws; each fit of a mean with the bootstrap over seeds of its whole estimate (1000
/// resamples, `analysis::bootstrap`).
pub fn all_fits(ds: &Dataset, curves: &[CurveAggregate]) -> Vec<Fit> {
    let compute = |d: &Dataset, c: &[CurveAggregate]| {
        let mut fits = derived::step_exponents(d, c);
        let onsets = derived::onset_strains(d, c);
        fits.extend(derived::scaling_laws(d, &onsets));
        fits.extend(onsets);
        fits.extend(derived::jamming_offsets(d));
        fits
    };
    let fits = compute(ds, curves);
    derived::bootstrap_fits(
        ds,
        fits,
        |d| compute(d, &derived::curves(d)),
        &jamrheo::analysis::bootstrap::Bootstrap::default(),
    )
}

/// Whether a fit's grid point passes `f` (coordinates the fit runs over always pass).
fn fit_matches(fit: &Fit, f: &JobFilter) -> bool {
    let same = |a: Option<f64>, b: Option<f64>| match (a, b) {
        (Some(x), Some(y)) => (x - y).abs() <= 1e-9 * x.abs().max(y.abs()),
        _ => true,
    };
    f.kind.is_none_or(|k| k.as_str() == fit.point.protocol)
        && same(fit.point.dphi, f.dphi)
        && same(fit.point.gamma, f.gamma)
        && same(fit.point.omega, f.omega)
        && f.seed.is_none_or(|s| fit.seed.is_none_or(|x| x == s))
}

fn point_cells(p: &GridPoint) -> Vec<Cell> {
    vec![Cell::Text(p.protocol.clone()), p.dphi.into(), p.omega.into(), p.gamma.into()]
}

/// `moduli`: every scalar aggregated.
pub fn moduli_table(jobs: &[JobRecord]) -> Table {
    let mut t = Table {
        columns: vec![
            "protocol",
            "dphi",
            "omega",
            "gamma",
            "quantity",
            "n",
            "mean",
            "sd",
            "se",
            "n_expected",
            "n_failed",
            "n_not_stationary",
        ],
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
        columns: vec![
            "protocol",
            "dphi",
            "omega",
            "gamma",
            "quantity",
            "x_name",
            "x",
            "n",
            "mean",
            "sd",
            "se",
            "n_expected",
            "n_failed",
            "n_not_stationary",
        ],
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

/// `fits`: one row per fit.
pub fn fits_table(fits: &[Fit]) -> Table {
    let mut t = Table {
        columns: vec![
            "protocol",
            "dphi",
            "omega",
            "gamma",
            "seed",
            "quantity",
            "model",
            "parameter",
            "value",
            "se",
            "prefactor",
            "variable",
            "window_min",
            "window_max",
            "points",
            "per_sample_n",
            "per_sample_mean",
            "per_sample_se",
            "bootstrap_se",
            "bootstrap_lo68",
            "bootstrap_hi68",
            "bootstrap_resamples",
            "window_rule",
        ],
        rows: Vec::new(),
    };
    for f in fits {
        let mut r = point_cells(&f.point);
        r.extend([
            f.seed.map(|s| Cell::Int(s as i64)).unwrap_or(Cell::Null),
            Cell::Text(f.quantity.clone()),
            Cell::Text(f.model.into()),
            Cell::Text(f.parameter.into()),
            Cell::Num(f.value),
            Cell::Num(f.se),
            Cell::Num(f.prefactor),
            Cell::Text(f.variable.into()),
            Cell::Num(f.window_min),
            Cell::Num(f.window_max),
            Cell::Int(f.points as i64),
            Cell::Int(f.per_sample.n as i64),
            Cell::Num(f.per_sample.mean),
            Cell::Num(f.per_sample.se),
            f.bootstrap.map(|b| Cell::Num(b.se)).unwrap_or(Cell::Null),
            f.bootstrap.map(|b| Cell::Num(b.lo68)).unwrap_or(Cell::Null),
            f.bootstrap.map(|b| Cell::Num(b.hi68)).unwrap_or(Cell::Null),
            f.bootstrap.map(|b| Cell::Int(b.resamples as i64)).unwrap_or(Cell::Null),
            Cell::Text(f.window_rule.clone()),
        ]);
        t.rows.push(r);
    }
    t
}

/// `jamrheo query`.
pub fn run(a: &QueryArgs) -> Result<()> {
    let f = a.select.job_filter()?;
    let matching = jobs(&a.db, &a.select.campaign, &f)?;
    if matching.is_empty() {
        bail!("campaign {}: no job matches the filter", a.select.campaign);
    }
    let table = match a.what {
        What::Moduli => moduli_table(&matching),
        What::Curves => curves_table(&derived::curves(&dataset(&a.db, matching)?)),
        What::Fits => {
            // fits run across the grid (φ0 needs the packings, γ_s the whole γ range): fit the
            // whole campaign, then keep the fits at the filtered points
            let all = dataset(&a.db, jobs(&a.db, &a.select.campaign, &JobFilter::default())?)?;
            fits_table(
                &all_fits(&all, &derived::curves(&all)).into_iter().filter(|x| fit_matches(x, &f)).collect::<Vec<_>>(),
            )
        }
    };
    print!("{}", table.render(a.output.get()));
    Ok(())
}
