//! Every statement of the store but the dialect-specific ones (`sql/sqlite/`, `sql/postgres/`,
//! loaded by the backends), one per file under `sql/`, embedded at build time. They use `$N`
//! parameters, which SQLite and PostgreSQL both accept.
//!
//! A few statements are completed at run time, never from user input: a `{name}` marker is
//! replaced by [`fill`] (`{kinds}`: quoted job-kind literals, `{scope}`: [`Scope::sql`]'s
//! integer ids, `{filter}`: [`FILTER_CAMPAIGN`] or [`FILTER_ALL`], `{wanted}`: a key
//! subquery, `{campaign}`: an integer id, `{lock}`: the backend's share lock), and a
//! `{keys}` or `{values}` marker is where a query builder binds a list of values (an `IN`
//! list, the rows of a multi-row `INSERT`; see [`around`]). The grid's columns are never
//! written out: [`grid`] replaces `{grid}` (and `{j_grid}`, of table alias `j`) by one column
//! per axis of the grid (`crate::protocol::Axis::ALL`), `{grid_values}` by their parameters and
//! `{grid_filter}` by one tolerant match per axis, numbered after the statement's own.
//!
//! [`Scope::sql`]: super::Scope

/// Every job: key, kind, state, attempts, result_path.
pub(crate) const JOBS: &str = include_str!("sql/jobs.sql");

/// The number of registered workers.
pub(crate) const WORKER_COUNT: &str = include_str!("sql/worker_count.sql");

/// The number of jobs.
pub(crate) const JOB_COUNT: &str = include_str!("sql/job_count.sql");

/// The version of the last migration applied (0 for none).
pub(crate) const APPLIED_MIGRATIONS: &str = include_str!("sql/applied_migrations.sql");

/// Every scalar result: job key, name, value.
pub(crate) const ALL_RESULTS: &str = include_str!("sql/all_results.sql");

/// The event log: job key, event, worker, at (ms).
pub(crate) const EVENTS: &str = include_str!("sql/events.sql");

/// The provenance JSON of job $1.
pub(crate) const PROVENANCE: &str = include_str!("sql/provenance.sql");

/// The running jobs of lease owner $1.
pub(crate) const RUNNING_HELD_BY: &str = include_str!("sql/running_held_by.sql");

/// Requeues running job $3 of a lost worker, charged a crash: dead at $1 crashes (finished at $2).
pub(crate) const REQUEUE_CHARGED: &str = include_str!("sql/requeue_charged.sql");

/// Requeues running job $1 whose lease expired uncharged, noting its holder in `expired_from`.
pub(crate) const REQUEUE_UNCHARGED: &str = include_str!("sql/requeue_uncharged.sql");

/// The last heartbeat of worker $1 (no row: not registered).
pub(crate) const WORKER_SEEN: &str = include_str!("sql/worker_seen.sql");

/// Registered workers whose last heartbeat is before $1.
pub(crate) const SILENT_WORKERS: &str = include_str!("sql/silent_workers.sql");

/// Charges a crash to the unfinished jobs that dead worker $3's expired leases requeued
/// uncharged: dead at $1 crashes (finished at $2) where pending.
pub(crate) const CHARGE_EXPIRED_FROM: &str = include_str!("sql/charge_expired_from.sql");

/// Requeues running job $1 of a lost worker uncharged, marked to run alone.
pub(crate) const REQUEUE_ISOLATED: &str = include_str!("sql/requeue_isolated.sql");

/// One entry of the event log: job $1, event $2, worker $3, time $4, detail $5.
pub(crate) const INSERT_EVENT: &str = include_str!("sql/insert_event.sql");

/// Returns succeeded job $1 and every transitive dependant of it that has finished
/// (succeeded, failed, dead or blocked) to pending, without result; returns their ids.
pub(crate) const REQUEUE_DAMAGED: &str = include_str!("sql/requeue_damaged.sql");

/// Deletes the scalar results of job $1.
pub(crate) const DELETE_RESULTS: &str = include_str!("sql/delete_results.sql");

/// Marks every transitive dependant of `key` ($1) that is pending as blocked, with cause $2.
pub(crate) const BLOCK_DEPENDANTS: &str = include_str!("sql/block_dependants.sql");

/// The largest job id (0 when there is none).
pub(crate) const MAX_JOB_ID: &str = include_str!("sql/max_job_id.sql");

/// Recomputes the count of unfinished inputs of the jobs in ids $1 ..= $2 that can still run
/// (neither succeeded nor running), where it is wrong.
pub(crate) const REPAIR_COUNTS: &str = include_str!("sql/repair_counts.sql");

/// Returns to pending the blocked jobs in ids $1 ..= $2 none of whose inputs failed, died,
/// was blocked or cancelled.
pub(crate) const UNBLOCK_RANGE: &str = include_str!("sql/unblock_range.sql");

/// Blocks the pending jobs in ids $1 ..= $2 one of whose inputs failed, died, was blocked or
/// cancelled, naming that input.
pub(crate) const BLOCK_RANGE: &str = include_str!("sql/block_range.sql");

/// Condition spliced at `{filter}`: the jobs of campaign $1.
pub(crate) const FILTER_CAMPAIGN: &str = include_str!("sql/filter_campaign.sql");

/// Condition spliced at `{filter}`: every job ($1 is bound to `''`).
pub(crate) const FILTER_ALL: &str = include_str!("sql/filter_all.sql");

/// The current revision of campaign id $1 and its count of revisions.
pub(crate) const REVISION_COUNT: &str = include_str!("sql/revision_count.sql");

/// Superseded jobs of campaign id $1 per current state.
pub(crate) const SUPERSEDED_STATES: &str = include_str!("sql/superseded_states.sql");

/// The current revision of campaign id $1.
pub(crate) const CAMPAIGN_REVISION: &str = include_str!("sql/campaign_revision.sql");

/// Failed, dead and blocked jobs per state (`{scope}`: [`Scope::sql`](super::Scope)).
pub(crate) const UNSUCCESSFUL_COUNTS: &str = include_str!("sql/unsuccessful_counts.sql");

/// The first error: a failed or dead job's before a blocked one's, then in claim order
/// (`{scope}`).
pub(crate) const FIRST_ERROR: &str = include_str!("sql/first_error.sql");

/// The jobs of campaign $1 matching the filter (kind $2, seed $3, the grid's coordinates from
/// $4 in `Axis::ALL`'s order, [`grid`]; NULL: any), grid values within a relative 1e-9.
pub(crate) const CAMPAIGN_JOBS: &str = include_str!("sql/campaign_jobs.sql");

/// The scalar results of the jobs [`CAMPAIGN_JOBS`] selects (same parameters).
pub(crate) const CAMPAIGN_JOB_RESULTS: &str = include_str!("sql/campaign_job_results.sql");

/// The name, file and TOML definition of campaign $1.
pub(crate) const CAMPAIGN_DEFINITION: &str = include_str!("sql/campaign_definition.sql");

/// The id of campaign $1.
pub(crate) const CAMPAIGN_ID: &str = include_str!("sql/campaign_id.sql");

/// Subquery spliced at `{wanted}`: unfinished (pending or running) jobs and their succeeded
/// inputs — a shard's jobs.
pub(crate) const UNFINISHED_KEYS: &str = include_str!("sql/unfinished_keys.sql");

/// Subquery spliced at `{wanted}`: succeeded jobs.
pub(crate) const SUCCEEDED_KEYS: &str = include_str!("sql/succeeded_keys.sql");

/// The jobs at `{wanted}` with everything a shard (or a merge back) needs.
pub(crate) const EXPORT_JOBS: &str = include_str!("sql/export_jobs.sql");

/// The input edges of the unfinished jobs at `{wanted}`.
pub(crate) const EXPORT_INPUTS: &str = include_str!("sql/export_inputs.sql");

/// The campaigns listing the jobs at `{wanted}`: job key, campaign (its name).
pub(crate) const EXPORT_MEMBERSHIPS: &str = include_str!("sql/export_memberships.sql");

/// The scalar results of the jobs at `{wanted}`.
pub(crate) const EXPORT_RESULTS: &str = include_str!("sql/export_results.sql");

/// The campaigns listing any of the jobs at `{wanted}`.
pub(crate) const EXPORT_CAMPAIGNS: &str = include_str!("sql/export_campaigns.sql");

/// Adds an exported campaign unless present.
pub(crate) const IMPORT_CAMPAIGN: &str = include_str!("sql/import_campaign.sql");

/// Adds an exported job unless present; returns its id when added.
pub(crate) const IMPORT_JOB: &str = include_str!("sql/import_job.sql");

/// Adds an input edge (job $1, input $2) unless present.
pub(crate) const IMPORT_INPUT: &str = include_str!("sql/import_input.sql");

/// Lists job $2 in campaign $1 (by name) unless it is.
pub(crate) const IMPORT_MEMBERSHIP: &str = include_str!("sql/import_membership.sql");

/// Scalar results, one row per `{values}` tuple (job id, name, value); present ones are kept.
pub(crate) const INSERT_RESULTS: &str = include_str!("sql/insert_results.sql");

/// Marks job $1 succeeded with a shard's result, unless it is succeeded or running here.
pub(crate) const MERGE_SUCCEEDED: &str = include_str!("sql/merge_succeeded.sql");

/// Id, current revision, definition and cancelled flag of campaign $1, whether its current
/// revision is incomplete (its submission did not finish), and that revision's change.
pub(crate) const REVISION_ROW: &str = include_str!("sql/revision_row.sql");

/// The jobs of campaign id $1: key, kind, state.
pub(crate) const REVISION_MEMBERS: &str = include_str!("sql/revision_members.sql");

/// Marks revision $2 of campaign id $1 complete at time $3.
pub(crate) const COMPLETE_REVISION: &str = include_str!("sql/complete_revision.sql");

/// The current revision of campaign id $1 if its submission is incomplete (no row otherwise).
pub(crate) const REVISION_INCOMPLETE: &str = include_str!("sql/revision_incomplete.sql");

/// Creates campaign $1 at revision 1, or uncancels it; returns id, revision and definition.
pub(crate) const UPSERT_CAMPAIGN: &str = include_str!("sql/upsert_campaign.sql");

/// Stores a new definition of campaign id $1 as its next revision.
pub(crate) const NEXT_REVISION: &str = include_str!("sql/next_revision.sql");

/// Records a revision of a campaign (kept when already recorded).
pub(crate) const INSERT_REVISION: &str = include_str!("sql/insert_revision.sql");

/// Jobs of campaign id $1 that are its jobs again are no longer superseded.
pub(crate) const REJOIN: &str = include_str!("sql/rejoin.sql");

/// Takes the jobs at `{keys}` (bound) out of campaign `{campaign}` (an integer id).
pub(crate) const LEAVE_CAMPAIGN: &str = include_str!("sql/leave_campaign.sql");

/// Lists the `{values}` tuples (campaign id, job key, revision) as superseded.
pub(crate) const INSERT_SUPERSEDED: &str = include_str!("sql/insert_superseded.sql");

/// Cancels the unfinished jobs at `{keys}` (bound) that no live campaign lists.
pub(crate) const CANCEL_SUPERSEDED: &str = include_str!("sql/cancel_superseded.sql");

/// State and kind of the jobs at `{keys}` (bound), in id order; `{lock}` is the backend's
/// [`Backend::SHARE_LOCK`](super::backend::Backend::SHARE_LOCK).
pub(crate) const JOB_STATES: &str = include_str!("sql/job_states.sql");

/// New jobs, one row per `{values}` tuple.
pub(crate) const INSERT_JOBS: &str = include_str!("sql/insert_jobs.sql");

/// Input edges, one row per `{values}` tuple (job key, input key).
pub(crate) const INSERT_INPUTS: &str = include_str!("sql/insert_inputs.sql");

/// Campaign membership, one row per `{values}` tuple (campaign id, job key).
pub(crate) const INSERT_MEMBERSHIPS: &str = include_str!("sql/insert_memberships.sql");

/// Returns the cancelled jobs at `{keys}` (bound) to pending.
pub(crate) const REVIVE: &str = include_str!("sql/revive.sql");

/// Registers (or re-registers) a worker process; $6 is the store's clock.
pub(crate) const REGISTER_WORKER: &str = include_str!("sql/register_worker.sql");

/// Forgets worker $1.
pub(crate) const UNREGISTER_WORKER: &str = include_str!("sql/unregister_worker.sql");

/// The inputs of a claimed job $1 with their kinds and result files.
pub(crate) const CLAIM_INPUTS: &str = include_str!("sql/claim_inputs.sql");

/// Worker $1 is alive at $2.
pub(crate) const WORKER_HEARTBEAT: &str = include_str!("sql/worker_heartbeat.sql");

/// Renews the lease of job $1 held by $2 at epoch $4 until $3 — or takes it back where its
/// expiry requeued it from $2 uncharged and no one claimed it since (the epoch unchanged).
pub(crate) const RENEW_LEASE: &str = include_str!("sql/renew_lease.sql");

/// Marks job $1 succeeded while $2 holds its lease at epoch $7 (or its expiry requeued it
/// from $2 and no one claimed it since); returns its key.
pub(crate) const COMPLETE: &str = include_str!("sql/complete.sql");

/// One unfinished input fewer for the dependants of job key $1.
pub(crate) const COUNT_DOWN_DEPENDANTS: &str = include_str!("sql/count_down_dependants.sql");

/// Records a failed attempt of job $1 while $2 holds its lease at epoch $9: back to pending
/// when retryable ($6) and under $7 failures, not claimed again before a back-off of
/// 2^(failures − 1) s (at most 60 s) after $8; else failed. Returns key, state and kind.
pub(crate) const FAIL: &str = include_str!("sql/fail.sql");

/// Returns job $1 to pending while $2 holds its lease at epoch $4, without a failure.
pub(crate) const RELEASE: &str = include_str!("sql/release.sql");

/// Whether a lease expired before $1 (a cheap probe on the read pool).
pub(crate) const ANY_EXPIRED: &str = include_str!("sql/any_expired.sql");

/// Running jobs whose lease expired before $1, with their owners.
pub(crate) const EXPIRED_LEASES: &str = include_str!("sql/expired_leases.sql");

/// Workers registered on host $1.
pub(crate) const LOCAL_WORKERS: &str = include_str!("sql/local_workers.sql");

/// Running jobs leased by worker $1.
pub(crate) const LEASED_BY: &str = include_str!("sql/leased_by.sql");

/// Pending and running jobs of `{kinds}` (quoted literals) in `{scope}`.
pub(crate) const REMAINING: &str = include_str!("sql/remaining.sql");

/// Jobs and total wall time per kind and state (`{filter}`).
pub(crate) const STATE_COUNTS: &str = include_str!("sql/state_counts.sql");

/// Jobs succeeded after $2 (`{filter}`).
pub(crate) const SUCCEEDED_SINCE: &str = include_str!("sql/succeeded_since.sql");

/// Kernel threads of workers alive after $1.
pub(crate) const ACTIVE_THREADS: &str = include_str!("sql/active_threads.sql");

/// Failed, dead and blocked jobs grouped by message, the 20 largest groups (`{filter}`).
pub(crate) const FAILURE_GROUPS: &str = include_str!("sql/failure_groups.sql");

/// Requeues the retryable failures in ids $2 ..= $3 (`{filter}`).
pub(crate) const REQUEUE_RETRYABLE: &str = include_str!("sql/requeue_retryable.sql");

/// Requeues every failed and dead job in ids $2 ..= $3 (`{filter}`), counts reset.
pub(crate) const RETRY_FAILED: &str = include_str!("sql/retry_failed.sql");

/// Cancels campaign $1.
pub(crate) const CANCEL_CAMPAIGN: &str = include_str!("sql/cancel_campaign.sql");

/// Cancels every campaign.
pub(crate) const CANCEL_ALL_CAMPAIGNS: &str = include_str!("sql/cancel_all_campaigns.sql");

/// Cancels the unfinished jobs in ids $2 ..= $3 that no live campaign lists ($1 is `''`);
/// running ones lose their lease.
pub(crate) const CANCEL_ORPHANS: &str = include_str!("sql/cancel_orphans.sql");

/// Scalar results of the succeeded jobs of campaign $1.
pub(crate) const CAMPAIGN_RESULTS: &str = include_str!("sql/campaign_results.sql");

/// The campaigns listing job key $1: name, revision (the current one).
pub(crate) const JOB_CAMPAIGNS: &str = include_str!("sql/job_campaigns.sql");

/// Every job with its measured times (what `plan` compares an expansion with).
pub(crate) const JOB_SUMMARIES: &str = include_str!("sql/job_summaries.sql");

/// Every campaign membership: job key, campaign (its name).
pub(crate) const ALL_MEMBERSHIPS: &str = include_str!("sql/all_memberships.sql");

/// Every input edge: job key, input key.
pub(crate) const ALL_INPUTS: &str = include_str!("sql/all_inputs.sql");

/// Every job of campaign $1 with its key, state and result file.
pub(crate) const CAMPAIGN_EXPORT: &str = include_str!("sql/campaign_export.sql");

/// The scalar results of the jobs of campaign $1.
pub(crate) const CAMPAIGN_EXPORT_RESULTS: &str = include_str!("sql/campaign_export_results.sql");

/// Names of every campaign.
pub(crate) const CAMPAIGN_NAMES: &str = include_str!("sql/campaign_names.sql");

/// `template` with its grid markers filled: `{grid}` and `{j_grid}` the grid's columns (one
/// per axis, in `Axis::ALL`'s order; `j.`-prefixed), `{grid_values}` their parameters and
/// `{grid_filter}` an `AND` per axis matching its parameter within a relative 1e-9 (a NULL
/// parameter matches any row), both numbered after the last `$N` of the template itself.
pub(crate) fn grid(template: &str) -> String {
    use crate::protocol::Axis;
    let mut last = 0;
    for (i, _) in template.match_indices('$') {
        let digits: String = template[i + 1..].chars().take_while(char::is_ascii_digit).collect();
        last = last.max(digits.parse::<usize>().unwrap_or(0));
    }
    let params: Vec<usize> = (last + 1..=last + Axis::ALL.len()).collect();
    let values = params.iter().map(|n| format!("${n}")).collect::<Vec<_>>().join(", ");
    let filter: String = Axis::ALL
        .iter()
        .zip(&params)
        .map(|(a, n)| format!("\n  AND (${n} IS NULL OR abs(j.{f} - ${n}) <= 1e-9 * abs(${n}))", f = a.field()))
        .collect();
    fill(
        template,
        &[
            ("grid", &super::rows::grid_columns("")),
            ("j_grid", &super::rows::grid_columns("j.")),
            ("grid_values", &values),
            ("grid_filter", &filter),
        ],
    )
}

/// The `table (column, …)` an `INSERT INTO table (column, …) {values} …` statement writes.
pub(crate) fn insert_target(template: &str) -> String {
    let head = around(template, "values").before.trim();
    head.strip_prefix("INSERT INTO").unwrap_or(head).split_whitespace().collect::<Vec<_>>().join(" ")
}

/// `template` with each `{name}` marker replaced by its text.
pub(crate) fn fill(template: &str, parts: &[(&str, &str)]) -> String {
    parts.iter().fold(template.to_string(), |sql, (name, text)| sql.replace(&format!("{{{name}}}"), text))
}

/// A template split at a marker.
pub(crate) struct Around<'a> {
    /// The text before it.
    pub before: &'a str,
    /// The text after it.
    pub after: &'a str,
}

/// The text of `template` before and after its `{name}` marker (where a query builder adds
/// bound values); the whole template and nothing when it has none.
pub(crate) fn around<'a>(template: &'a str, name: &str) -> Around<'a> {
    let (before, after) = template.split_once(&format!("{{{name}}}")).unwrap_or((template, ""));
    Around { before, after }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Every statement with markers, and the markers it has.
    const TEMPLATES: [(&str, &[&str]); 30] = [
        (UNSUCCESSFUL_COUNTS, &["scope"]),
        (FIRST_ERROR, &["scope"]),
        (EXPORT_JOBS, &["grid", "wanted"]),
        (EXPORT_INPUTS, &["wanted"]),
        (EXPORT_MEMBERSHIPS, &["wanted"]),
        (EXPORT_RESULTS, &["wanted"]),
        (EXPORT_CAMPAIGNS, &["wanted"]),
        (INSERT_RESULTS, &["values"]),
        (LEAVE_CAMPAIGN, &["campaign", "keys"]),
        (INSERT_SUPERSEDED, &["values"]),
        (CANCEL_SUPERSEDED, &["keys"]),
        (JOB_STATES, &["keys", "lock"]),
        (INSERT_JOBS, &["grid", "values"]),
        (INSERT_INPUTS, &["values"]),
        (INSERT_MEMBERSHIPS, &["values"]),
        (REVIVE, &["keys"]),
        (REMAINING, &["kinds", "scope"]),
        (STATE_COUNTS, &["filter"]),
        (SUCCEEDED_SINCE, &["filter"]),
        (FAILURE_GROUPS, &["filter"]),
        (REQUEUE_RETRYABLE, &["filter"]),
        (RETRY_FAILED, &["filter"]),
        (super::super::sqlite::CLAIM, &["kinds", "scope", "grid"]),
        (CAMPAIGN_JOBS, &["j_grid", "grid_filter"]),
        (CAMPAIGN_JOB_RESULTS, &["grid_filter"]),
        (CAMPAIGN_EXPORT, &["j_grid"]),
        (CAMPAIGN_RESULTS, &["j_grid"]),
        (JOB_SUMMARIES, &["grid"]),
        (IMPORT_JOB, &["grid", "grid_values"]),
        (super::super::postgres::CLAIM, &["kinds", "scope", "grid"]),
    ];

    #[test]
    fn every_marker_is_where_the_code_fills_it() {
        for (sql, markers) in TEMPLATES {
            let mut rest = sql.to_string();
            for m in markers {
                let marker = format!("{{{m}}}");
                assert_eq!(rest.matches(&marker).count(), 1, "{marker} once in {sql}");
                rest = rest.replace(&marker, "");
            }
            assert!(!rest.contains('{') && !rest.contains('}'), "no other marker in {sql}");
        }
        let filled = grid(CAMPAIGN_JOBS);
        assert!(filled.contains("j.seed, j.dphi, j.omega, j.gamma, j.state"), "{filled}");
        assert!(filled.contains("AND ($6 IS NULL OR abs(j.gamma - $6) <= 1e-9 * abs($6))"), "{filled}");
        assert!(!filled.contains("$7"), "{filled}");
        let filled = grid(IMPORT_JOB);
        assert!(
            filled.contains("deps_left, dphi, omega, gamma)") && filled.contains("$12, $13, $14, $15)"),
            "{filled}"
        );
        assert_eq!(fill(REMAINING, &[("kinds", "'a'"), ("scope", "")]).matches("'a')").count(), 1);
        let parts = around(REVIVE, "keys");
        assert!(parts.before.trim_end().ends_with("IN (") && parts.after.trim() == ")");
    }

    #[test]
    fn only_the_statements_listed_have_markers() {
        fn walk(dir: &std::path::Path, out: &mut Vec<String>) {
            for e in std::fs::read_dir(dir).unwrap() {
                let p = e.unwrap().path();
                if p.is_dir() {
                    walk(&p, out);
                } else if p.extension().is_some_and(|x| x == "sql") {
                    out.push(std::fs::read_to_string(&p).unwrap());
                }
            }
        }
        let mut files = Vec::new();
        walk(&std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("src/engine/store/sql"), &mut files);
        assert!(files.len() > 80, "{} statement files", files.len());
        for text in files.iter().filter(|t| t.contains('{')) {
            let listed = TEMPLATES.iter().any(|(sql, _)| sql == text);
            assert!(listed, "a statement with markers the code does not fill: {text}");
        }
    }
}
