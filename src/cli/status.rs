//! `jamrheo status [--campaign C] [--format table|csv|json]`: counts per state and protocol,
//! throughput, ETA from measured job times (a human duration in the table, seconds in CSV and
//! JSON), failures grouped by message.

use super::db::{self, DbArgs};
use super::style::{self, Format};
use anyhow::Result;
use jamrheo::engine::store::{JobStore, StatusReport, STATES};

/// `jamrheo status`.
pub fn run(db_args: &DbArgs, campaign: Option<&str>, format: Format) -> Result<()> {
    let rt = db::runtime()?;
    let store = db::open(&rt, db_args)?;
    let r = rt.block_on(store.status(campaign))?;
    rt.block_on(store.close());
    style::print(format, &r, || print_status(&r))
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
        r.eta_seconds.map(human_duration).unwrap_or_else(|| "unknown".into())
    );
    if !r.failures.is_empty() {
        println!("failures:");
        for f in &r.failures {
            println!("  {:>5} × {} {} [{}]: {}", f.count, f.kind, f.state, f.error_kind, f.message);
        }
    }
}

/// `seconds` as a human duration to the second, e.g. `2h 5m 3s`.
pub fn human_duration(seconds: f64) -> String {
    humantime::format_duration(std::time::Duration::from_secs(seconds.max(0.0).round() as u64)).to_string()
}

#[cfg(test)]
mod tests {
    #[test]
    fn the_eta_reads_as_hours_minutes_and_seconds() {
        assert_eq!(super::human_duration(7503.4), "2h 5m 3s");
        assert_eq!(super::human_duration(0.2), "0s");
    }
}
