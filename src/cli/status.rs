//! `jamrheo status [--campaign C] [--json]`: counts per state and protocol, throughput, ETA
//! from measured job times, failures grouped by message.

use super::db::{self, DbArgs};
use anyhow::Result;
use jamrheo::engine::store::{JobStore, StatusReport, STATES};

/// `jamrheo status`.
pub fn run(db_args: &DbArgs, campaign: Option<&str>, json: bool) -> Result<()> {
    let rt = db::runtime()?;
    let store = db::open(&rt, db_args)?;
    let r = rt.block_on(store.status(campaign))?;
    rt.block_on(store.close());
    if json {
        println!("{}", serde_json::to_string(&r)?);
    } else {
        print_status(&r);
    }
    Ok(())
}

fn print_status(r: &StatusReport) {
    if let Some(c) = &r.campaign {
        println!("campaign {c}");
    }
    print!("{:<12}", "kind");
    for s in STATES {
        print!("{s:>10}");
    }
    println!("{:>12}", "mean s/job");
    for (kind, counts) in &r.kinds {
        print!("{kind:<12}");
        for s in STATES {
            print!("{:>10}", counts.get(s).copied().unwrap_or(0));
        }
        match r.mean_job_seconds.get(kind) {
            Some(t) => println!("{t:>12.2}"),
            None => println!("{:>12}", "-"),
        }
    }
    print!("{:<12}", "total");
    for s in STATES {
        print!("{:>10}", r.states.get(s).copied().unwrap_or(0));
    }
    println!();
    println!(
        "throughput {:.1} jobs/h (last 10 min), {} in the last hour; {} kernel threads active; ETA {}",
        r.throughput_per_hour,
        r.succeeded_last_hour,
        r.active_threads,
        r.eta_seconds.map(|s| format!("{s:.0} s")).unwrap_or_else(|| "unknown".into())
    );
    if !r.failures.is_empty() {
        println!("failures:");
        for f in &r.failures {
            println!("  {:>5} × {} {} [{}]: {}", f.count, f.kind, f.state, f.error_kind, f.message);
        }
    }
}
