//! `jamrheo query moduli|curves|fits --campaign C [--protocol P] [--where dphi=1e-4,…]
//! [--format table|csv|json]`: aggregated scalars, averaged curves and every fit, from
//! the store query `campaign_jobs` (constant SQL, bound parameters) and the result files,
//! through `analysis::aggregate` and `analysis::derived`.

use super::db::{self, DbArgs};
use anyhow::{bail, Result};
use jamrheo::analysis::dataset::Dataset;
use jamrheo::analysis::derived;
use jamrheo::analysis::tables;
use jamrheo::engine::store::{JobFilter, JobRecord};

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

/// Which jobs of a campaign a `query` or `find` reads.
#[derive(clap::Args, Clone, Debug)]
pub struct Selection {
    /// The campaign.
    #[arg(long)]
    pub campaign: String,
    /// Only this protocol (prepare, packing, aqs, oscillatory, step, modes).
    #[arg(long)]
    pub protocol: Option<String>,
    /// Filters, e.g. dphi=1e-4,omega=1e-2 (fields: dphi, omega, gamma, seed).
    #[arg(long = "where")]
    pub filter: Option<String>,
}

impl Selection {
    /// The store's filter of the protocol and `--where` fields.
    pub fn job_filter(&self) -> Result<JobFilter> {
        Ok(JobFilter::select(self.protocol.as_deref(), self.filter.as_deref().unwrap_or(""))?)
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

/// The jobs of a campaign matching `f`.
pub fn jobs(db_args: &DbArgs, campaign: &str, f: &JobFilter) -> Result<Vec<JobRecord>> {
    let rt = db::runtime()?;
    let store = db_args.open(&rt, super::db::Access::ReadOnly)?;
    let jobs = rt.block_on(store.campaign_jobs(campaign, f))?;
    rt.block_on(store.close());
    Ok(jobs)
}

/// The dataset of `jobs` (their result files read).
pub fn dataset(db_args: &DbArgs, jobs: Vec<JobRecord>) -> Result<Dataset> {
    Dataset::load(&db_args.data_dir()?, jobs)
        .map_err(|e| anyhow::anyhow!("reading result files: {}: {}", e.path.display(), e.message))
}

/// `jamrheo query`.
pub fn run(a: &QueryArgs) -> Result<()> {
    let f = a.select.job_filter()?;
    let matching = jobs(&a.db, &a.select.campaign, &f)?;
    if matching.is_empty() {
        bail!("campaign {}: no job matches the filter", a.select.campaign);
    }
    let table = match a.what {
        What::Moduli => tables::moduli(&matching),
        What::Curves => tables::curves(&derived::curves(&dataset(&a.db, matching)?)),
        What::Fits => {
            // fits run across the grid (φ0 needs the packings, γ_s the whole γ range): fit the
            // whole campaign, then keep the fits at the filtered points
            let all = dataset(&a.db, jobs(&a.db, &a.select.campaign, &JobFilter::default())?)?;
            tables::fits(
                &derived::all_fits(&all, &derived::curves(&all)).into_iter().filter(|x| x.at(&f)).collect::<Vec<_>>(),
            )
        }
    };
    print!("{}", table.render(a.output.get()));
    Ok(())
}
