//! The plan of a campaign before it is submitted (`jamrheo plan`, `submit --dry-run`): per
//! protocol the jobs of its expansion, those already done, those shared with other campaigns and
//! those new; the estimated core-hours, the wall time on K kernel threads and the memory per
//! job, from [`super::cost`] (coefficients fitted to the store's measured job times where it has
//! enough, else the built-in calibration).

use super::campaign::Campaign;
use super::cost::{self, CostModel, Measured, Source};
use super::graph::{self, JobKind, JobParameters};
use super::store::{JobState, JobSummary};
use serde::Serialize;
use std::collections::{BTreeMap, HashMap};

/// One protocol's line of the plan.
#[derive(Clone, Debug, Default, Serialize)]
pub struct ProtocolPlan {
    /// Jobs of the expansion.
    pub jobs: usize,
    /// Already succeeded in the store.
    pub done: usize,
    /// In the store and listed by another campaign too.
    pub shared: usize,
    /// Not in the store.
    pub new: usize,
    /// Not yet succeeded (what would run).
    pub to_run: usize,
    /// Estimated CPU seconds of the jobs to run.
    pub cpu_seconds: f64,
    /// The same in core-hours.
    pub core_hours: f64,
    /// Largest estimated memory of one job (bytes).
    pub memory_bytes_per_job: f64,
    /// CPU seconds per unit of work of the cost model.
    pub seconds_per_work: f64,
    /// Where the coefficient comes from.
    pub source: Source,
}

/// A campaign's plan.
#[derive(Clone, Debug, Serialize)]
pub struct Plan {
    pub campaign: String,
    /// The database compared with (none when it does not exist).
    pub database: Option<String>,
    pub threads: usize,
    pub protocols: BTreeMap<String, ProtocolPlan>,
    pub total: ProtocolPlan,
    /// Estimated wall time on `threads` kernel threads (s).
    pub wall_seconds: f64,
}

/// Measured jobs of the store for the fit: CPU seconds from the provenance where recorded,
/// else the summed wall time; the force evaluations recorded by a job (its
/// `force_evaluations` result, by key in `evaluations`) against the predicted ones.
pub fn measurements(jobs: &[JobSummary], evaluations: &HashMap<String, f64>) -> Vec<Measured> {
    let parsed: Vec<(&JobSummary, Option<JobParameters>)> =
        jobs.iter().map(|j| (j, JobParameters::from_json(j.kind, &j.parameters).ok())).collect();
    let n = cost::particle_counts(
        parsed.iter().filter_map(|(j, p)| p.as_ref().map(|p| (j.key.as_str(), p, j.inputs.as_slice()))),
    );
    parsed
        .iter()
        .filter(|(j, _)| j.state == JobState::Succeeded)
        .filter_map(|(j, p)| {
            let p = p.as_ref()?;
            let nj = *n.get(&j.key)?;
            let seconds = j.cpu_seconds.unwrap_or(j.wall_seconds);
            Some(Measured::of(j.kind, p, nj, j.point, seconds, evaluations.get(&j.key).copied()))
        })
        .collect()
}

/// The plan of campaign `c` on `threads` kernel threads against what a store recorded: its
/// jobs, their force evaluations by key, and its name for the plan (none where there is no
/// store yet).
pub fn plan(
    c: &Campaign,
    summaries: &[JobSummary],
    evaluations: &HashMap<String, f64>,
    database: Option<String>,
    threads: usize,
) -> Plan {
    let jobs = graph::expand(c);
    let model = CostModel::fit(&measurements(summaries, evaluations));
    let by_key: HashMap<&str, &JobSummary> = summaries.iter().map(|j| (j.key.as_str(), j)).collect();
    let estimates = cost::estimate(&jobs, &model);
    let mut protocols: BTreeMap<String, ProtocolPlan> = BTreeMap::new();
    let mut todo: HashMap<String, f64> = HashMap::new();
    for j in &jobs {
        let coefficient = &model.coefficients[&j.kind];
        let p = protocols.entry(j.kind.as_str().to_string()).or_insert_with(|| ProtocolPlan {
            seconds_per_work: coefficient.seconds_per_work,
            source: coefficient.source.clone(),
            ..ProtocolPlan::default()
        });
        let (seconds, memory) = estimates[&j.key];
        p.jobs += 1;
        p.memory_bytes_per_job = p.memory_bytes_per_job.max(memory);
        match by_key.get(j.key.as_str()) {
            None => p.new += 1,
            Some(s) => {
                if s.campaigns.iter().any(|n| n != &c.name) {
                    p.shared += 1;
                }
                if s.state == JobState::Succeeded {
                    p.done += 1;
                    continue;
                }
            }
        }
        p.to_run += 1;
        p.cpu_seconds += seconds;
        todo.insert(j.key.clone(), seconds);
    }
    let total = totals(&mut protocols);
    Plan {
        campaign: c.name.clone(),
        database,
        threads,
        wall_seconds: cost::wall_seconds(&jobs, &todo, threads),
        protocols,
        total,
    }
}

/// The sum of the protocols' lines (their core-hours set on the way).
fn totals(protocols: &mut BTreeMap<String, ProtocolPlan>) -> ProtocolPlan {
    let mut total = ProtocolPlan::default();
    for p in protocols.values_mut() {
        p.core_hours = p.cpu_seconds / 3600.0;
        total.jobs += p.jobs;
        total.done += p.done;
        total.shared += p.shared;
        total.new += p.new;
        total.to_run += p.to_run;
        total.cpu_seconds += p.cpu_seconds;
        total.memory_bytes_per_job = total.memory_bytes_per_job.max(p.memory_bytes_per_job);
    }
    total.core_hours = total.cpu_seconds / 3600.0;
    total.seconds_per_work = f64::NAN;
    total
}

/// `1 h 23 min`, `4 min 5 s`, `12 s`.
pub fn duration(seconds: f64) -> String {
    let s = seconds.max(0.0);
    if s >= 86400.0 * 2.0 {
        format!("{:.1} days", s / 86400.0)
    } else if s >= 3600.0 {
        format!("{} h {:02} min", (s / 3600.0) as u64, ((s % 3600.0) / 60.0) as u64)
    } else if s >= 60.0 {
        format!("{} min {:02} s", (s / 60.0) as u64, (s % 60.0) as u64)
    } else {
        format!("{s:.1} s")
    }
}

/// A job's estimated memory (`bytesize`, powers of 1024: `194.0 MiB`, `3.0 GiB`).
fn mib(bytes: f64) -> String {
    super::campaign::human_bytes(bytes.max(0.0) as u64)
}

/// The plan as text, one line per protocol (what the campaign files carry as a comment).
pub fn render(plan: &Plan) -> String {
    let mut out = String::new();
    out.push_str(&format!(
        "campaign {}: {} jobs, {} done, {} shared with other campaigns, {} new ({})\n",
        plan.campaign,
        plan.total.jobs,
        plan.total.done,
        plan.total.shared,
        plan.total.new,
        plan.database.as_deref().map(|d| format!("database {d}")).unwrap_or_else(|| "no database yet".into())
    ));
    let header = ["protocol", "jobs", "done", "shared", "new", "core-h", "mem/job", "cost model"];
    let order: Vec<&str> = JobKind::ALL.iter().map(|k| k.as_str()).collect();
    let mut rows = Vec::new();
    for k in order {
        let Some(p) = plan.protocols.get(k) else { continue };
        let source = match p.source {
            Source::Fitted { jobs } => format!("fitted to {jobs} jobs"),
            Source::BuiltIn => "built-in".to_string(),
        };
        rows.push(vec![
            k.to_string(),
            p.jobs.to_string(),
            p.done.to_string(),
            p.shared.to_string(),
            p.new.to_string(),
            format!("{:.3}", p.core_hours),
            mib(p.memory_bytes_per_job),
            format!("{:.3e} s/work ({source})", p.seconds_per_work),
        ]);
    }
    out.push_str(&crate::io::aligned(header.map(String::from).to_vec(), rows, &[0, 7]));
    out.push_str(&format!(
        "total: {:.3} core-hours ({} of CPU) for {} jobs to run; wall ≈ {} on {} thread{}\n",
        plan.total.core_hours,
        duration(plan.total.cpu_seconds),
        plan.total.to_run,
        duration(plan.wall_seconds),
        plan.threads,
        if plan.threads == 1 { "" } else { "s" }
    ));
    out
}

/// The warning `plan` prints when `-j` asks for more kernel threads than this machine has
/// cores (the wall time then assumes cores it does not have).
pub fn oversubscription_warning(threads: usize, cores: usize) -> Option<String> {
    (threads > cores).then(|| {
        format!(
            "warning: -j {threads} is more than the {cores} cores of this machine; the wall time assumes {threads} cores (run it where they are)"
        )
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn more_threads_than_cores_is_warned_about_and_small_plans_read_in_seconds() {
        assert_eq!(oversubscription_warning(2, 2), None);
        let w = oversubscription_warning(16, 2).unwrap();
        assert!(w.starts_with("warning: -j 16 is more than the 2 cores"), "{w}");
        assert_eq!(duration(11.25), "11.2 s");
        assert_eq!(duration(125.0), "2 min 05 s");
    }
}
