//! `jamrheo verify [--campaign C] [--repair]`: checks the recorded result file of every
//! succeeded job (a regular file that opens whole and holds the job's key;
//! `engine::verify`); with `--repair`, the damaged ones and every job that used them return
//! to pending, for `jamrheo work` to compute again. Exit 1 when damage is found and not
//! repaired.

use super::db::{self, DbArgs};
use super::style::{self, FormatArgs};
use anyhow::{bail, Result};
use jamrheo::engine::verify;

/// `jamrheo verify` flags.
#[derive(clap::Args, Clone, Debug)]
pub struct VerifyArgs {
    #[command(flatten)]
    pub db: DbArgs,
    /// Only the jobs of this campaign (with the inputs it shares).
    #[arg(long, value_name = "NAME")]
    pub campaign: Option<String>,
    /// Requeue the damaged jobs and every job that used them (`jamrheo work` recomputes them).
    #[arg(long)]
    pub repair: bool,
    #[command(flatten)]
    pub output: FormatArgs,
}

/// What `verify` reports (JSON).
#[derive(serde::Serialize)]
struct Report {
    checked: usize,
    damaged: Vec<verify::Damaged>,
    /// With --repair: jobs returned to pending (the damaged ones and those that used them).
    requeued: Option<usize>,
}

/// `jamrheo verify`.
pub fn run(a: &VerifyArgs) -> Result<()> {
    let rt = db::runtime()?;
    let data = a.db.data_dir()?;
    let store = a.db.open(&rt, super::db::Access::Existing)?;
    let found = rt.block_on(verify::verify(&store, &data, a.campaign.as_deref()));
    let found = match found {
        Ok(f) => f,
        Err(e) => {
            rt.block_on(store.close());
            return Err(e.into());
        }
    };
    let requeued = if a.repair && !found.damaged.is_empty() {
        let keys: Vec<(String, String)> = found
            .damaged
            .iter()
            .map(|d| {
                (d.key.clone(), format!("damaged result file {}: {}", d.result_path.as_deref().unwrap_or("-"), d.why))
            })
            .collect();
        Some(rt.block_on(store.requeue_damaged(&keys)))
    } else {
        None
    };
    rt.block_on(store.close());
    let requeued = requeued.transpose()?;
    let report = Report { checked: found.checked, damaged: found.damaged, requeued };
    style::print(a.output.get(), &report, || {
        for d in &report.damaged {
            println!(
                "damaged: {} {} ({}): {}",
                d.kind,
                &d.key[..12.min(d.key.len())],
                d.result_path.as_deref().map(|p| data.join(p).display().to_string()).unwrap_or_else(|| "-".into()),
                d.why
            );
        }
        println!("{} succeeded jobs checked, {} damaged", report.checked, report.damaged.len());
        if let Some(n) = report.requeued {
            println!(
                "requeued {n} jobs (the damaged ones and the jobs that used them); `jamrheo work` computes them again"
            );
        }
    })?;
    if !report.damaged.is_empty() && !a.repair {
        bail!(
            "{} damaged result files (listed above); `jamrheo verify --repair` requeues them and the jobs that used them",
            report.damaged.len()
        );
    }
    Ok(())
}
