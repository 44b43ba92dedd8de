//! `jamrheo submit FILE`: validate a campaign (before touching the database), expand its job
//! graph and add the jobs that are new.

use super::db::{self, DbArgs};
use anyhow::Result;
use jamrheo::engine::campaign;
use jamrheo::engine::graph;
use jamrheo::engine::store::{JobStore, SubmitReport};
use std::path::Path;

/// Validates and submits `file`; returns the report.
pub fn submit(rt: &tokio::runtime::Runtime, file: &Path, db_args: &DbArgs) -> Result<(campaign::Campaign, SubmitReport)> {
    let c = campaign::load(file)?;
    let jobs = graph::expand(&c);
    let store = db::open_or_create(rt, db_args)?;
    let report = rt.block_on(store.submit(&c, &jobs))?;
    rt.block_on(store.close());
    Ok((c, report))
}

/// `jamrheo submit`.
pub fn run(file: &Path, db_args: &DbArgs, json: bool) -> Result<()> {
    let rt = db::runtime()?;
    let (_, r) = submit(&rt, file, db_args)?;
    if json {
        println!("{}", serde_json::json!({"campaign": r.campaign, "jobs": r.jobs, "new_jobs": r.new_jobs}));
    } else {
        println!("campaign {}: {} jobs, {} new", r.campaign, r.jobs, r.new_jobs);
    }
    Ok(())
}
