//! `jamrheo find --campaign C [--protocol P] [--where dphi=…,omega=…,gamma=…,seed=…]`: the
//! parameters → file lookup. Prints the result-file path (under the data directory) of every
//! succeeded job of the campaign that matches, one per line, in job order. Reads the store
//! read-only.

use super::db::DbArgs;
use super::query;
use anyhow::Result;
use jamrheo::engine::store::JobState;

/// `jamrheo find` flags.
#[derive(clap::Args, Clone, Debug)]
pub struct FindArgs {
    #[command(flatten)]
    pub db: DbArgs,
    #[command(flatten)]
    pub select: query::Selection,
}

/// `jamrheo find`.
pub fn run(a: &FindArgs) -> Result<()> {
    let f = a.select.job_filter()?;
    let data = a.db.data_dir()?;
    let rt = super::db::runtime()?;
    let store = a.db.open(&rt, super::db::Access::ReadOnly)?;
    let jobs = rt.block_on(store.campaign_jobs(&a.select.campaign, &f));
    rt.block_on(store.close());
    for j in jobs? {
        if let (true, Some(p)) = (j.state == JobState::Succeeded, j.result_path) {
            println!("{}", data.join(p).display());
        }
    }
    Ok(())
}
