//! `jamrheo report --campaign C --out DIR`: the campaign's HTML page, `DIR/report.html`, and
//! its figures' numbers (`analysis::report`).

use super::db::{self, DbArgs};
use anyhow::Result;
use jamrheo::analysis::report::{self, Campaign};
use jamrheo::engine::store::JobFilter;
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

/// `jamrheo report`.
pub fn run(a: &ReportArgs) -> Result<()> {
    let rt = db::runtime()?;
    let store = a.db.open(&rt, super::db::Access::ReadOnly)?;
    let read = rt.block_on(async {
        let jobs = store.campaign_jobs(&a.campaign, &JobFilter::default()).await?;
        let status = store.status(Some(&a.campaign)).await?;
        let campaign = store.campaign_definition(&a.campaign).await?;
        Ok::<_, jamrheo::engine::store::StoreError>((jobs, status, campaign))
    });
    rt.block_on(store.close());
    let (jobs, status, campaign) = read?;
    let dataset = super::query::dataset(&a.db, jobs.clone())?;
    let page = report::write(
        &a.out,
        &Campaign {
            name: &a.campaign,
            jobs: &jobs,
            dataset: &dataset,
            status: &status,
            file: &campaign.file,
            definition: &campaign.definition,
            database: &a.db.display(),
        },
    )?;
    super::style::info(format!("report → {}", page.display()));
    Ok(())
}
