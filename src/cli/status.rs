//! `jamrheo status [--campaign C …] [--format table|csv|json]`: counts per state and protocol,
//! throughput, ETA from measured job times (a human duration in the table, seconds in CSV and
//! JSON), failures grouped by message; with a campaign, its current revision and the jobs
//! superseded by replaced revisions, and whether that revision's submission finished.

use super::db::{self, DbArgs};
use super::style::{self, Format};
use anyhow::Result;
use jamrheo::engine::store::{JobState, StatusReport};

/// `jamrheo status`.
pub fn run(db_args: &DbArgs, campaigns: &[String], format: Format) -> Result<()> {
    let rt = db::runtime()?;
    let store = db_args.open(&rt, super::db::Access::ReadOnly)?;
    let wanted: Vec<Option<&str>> =
        if campaigns.is_empty() { vec![None] } else { campaigns.iter().map(|c| Some(c.as_str())).collect() };
    for (i, c) in wanted.into_iter().enumerate() {
        let r = rt.block_on(store.status(c))?;
        style::print(format, &r, || {
            if i > 0 {
                println!();
            }
            print_status(&r);
        })?;
    }
    rt.block_on(store.close());
    Ok(())
}

fn print_status(r: &StatusReport) {
    if let Some(c) = &r.campaign {
        let incomplete = if r.revision_complete == Some(false) {
            " — INCOMPLETE: its submission was interrupted or is still running, so its jobs mix two \
             definitions; submit the same file again to finish it"
        } else {
            ""
        };
        println!("campaign {c}: revision {} of {}{incomplete}", r.revision.unwrap_or(1), r.revisions.unwrap_or(1));
        let superseded: i64 = r.superseded.values().sum();
        if superseded > 0 {
            let per: Vec<String> = r.superseded.iter().map(|(s, n)| format!("{n} {s}")).collect();
            println!(
                "superseded: {superseded} jobs left it with replaced revisions ({}); not in its results",
                per.join(", ")
            );
        }
    }
    let header = std::iter::once("kind".to_string())
        .chain(JobState::ALL.iter().map(|s| s.to_string()))
        .chain(["mean s/job".to_string()])
        .collect();
    let mut rows: Vec<Vec<String>> = r
        .kinds
        .iter()
        .map(|(kind, counts)| {
            std::iter::once(kind.clone())
                .chain(JobState::ALL.iter().map(|s| counts.get(s.as_str()).copied().unwrap_or(0).to_string()))
                .chain([r.mean_job_seconds.get(kind).map_or_else(|| "-".to_string(), |t| format!("{t:.2}"))])
                .collect()
        })
        .collect();
    rows.push(
        std::iter::once("total".to_string())
            .chain(JobState::ALL.iter().map(|s| r.count(*s).to_string()))
            .chain([String::new()])
            .collect(),
    );
    print!("{}", style::aligned(header, rows, &[0]));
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
