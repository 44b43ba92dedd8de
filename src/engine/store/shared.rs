//! The store's operations, written once over any [`Backend`]: [`SqlStore`] runs the
//! statements of `sql/` (see [`super::sql`]) through the backend's pools, and asks the backend
//! only for what its dialect does differently (the write transaction, the graph lock, the
//! claim, the clock, the WAL).

use super::backend::{Backend, CopyRows, Field, RowsAffected};
use super::rows::{self, Member};
use super::sql::{self, fill};
use super::*;
use crate::engine::graph::JobKind;
use sqlx::query_builder::Separated;
use sqlx::{query_as, query_scalar, AssertSqlSafe, ColumnIndex, Database, Decode, Encode, Executor, IntoArguments};
use sqlx::{QueryBuilder, Transaction, Type};
use std::collections::{HashMap, HashSet};

/// Rows per multi-row INSERT (SQLite allows 32766 bound variables, PostgreSQL 65535).
pub(crate) const BATCH: usize = 1000;

/// Jobs per transaction of a submission. A batch (look-ups, inserts of jobs, inputs and
/// campaign membership) holds SQLite's write lock for a small fraction of a second, so a
/// worker beside a 10⁵-job submission waits at most that long for a claim, heartbeat or
/// acknowledgement instead of the whole submission.
pub(crate) const SUBMIT_BATCH: usize = 2000;

/// Jobs per transaction of a submission into a database no worker uses: nothing waits for
/// the write lock, and every transaction writes the pages it touched of the key-ordered
/// indexes (random keys: nearly all of them) to the WAL again, so few large transactions
/// (about 3 s each for 10⁵ jobs) write a 10⁵-job graph with a fraction of the WAL traffic of
/// 2 000-job ones.
pub(crate) const LONE_SUBMIT_BATCH: usize = 100_000;

/// Job ids per transaction of the whole-graph updates (retry, cancel, resume, shard merge and
/// the repair of unfinished-input counts): they walk the ids in ranges, inputs first.
pub(crate) const ID_RANGE: i64 = 5000;

/// Keys per look-up statement (both backends allow more than 32 000 bound values).
pub(crate) const LOOKUP_BINDS: usize = 30_000;

/// Rows in the order of their key-ordered index: random keys inserted in that order touch each
/// index page once per batch instead of once per row (a 101 200-job submission writes its
/// memberships and input edges 3× faster on PostgreSQL; the jobs themselves keep graph order,
/// their ids being the claim order).
fn by_key<T: Ord>(rows: impl Iterator<Item = T>) -> Vec<T> {
    let mut rows: Vec<T> = rows.collect();
    rows.sort_unstable();
    rows
}

/// The kinds as quoted SQL literals (what a claim's `{kinds}` is; `''` for none).
pub(crate) fn kind_list(kinds: &[JobKind]) -> String {
    if kinds.is_empty() {
        return "''".into();
    }
    kinds.iter().map(|k| format!("'{}'", k.as_str())).collect::<Vec<_>>().join(",")
}

/// Runs one whole transaction `f` again on a transient error, under the engine's one retry
/// policy (`engine::retry`: backoff with jitter, 30 s in all); a transaction that failed was
/// rolled back, so repeating it is safe.
pub(crate) async fn retrying<T, F, Fut>(f: F) -> Result<T, StoreError>
where
    F: FnMut() -> Fut,
    Fut: std::future::Future<Output = Result<T, StoreError>>,
{
    crate::engine::retry::retry(&crate::engine::retry::RetryPolicy::within(std::time::Duration::from_secs(30)), f).await
}

/// Test hook: `JAMRHEO_TEST_SUBMIT_PAUSE=NAME:MS` holds every submit batch of campaign NAME
/// open for MS milliseconds after it has read the states of its inputs (to widen the window
/// in which an acknowledgement of an input races the submission, or to interrupt a
/// submission between batches); the submission is then split into batches of
/// [`SUBMIT_BATCH`] jobs as if a worker were registered.
pub(crate) fn submit_pause(campaign: &str) -> Option<std::time::Duration> {
    let v = std::env::var("JAMRHEO_TEST_SUBMIT_PAUSE").ok()?;
    let (name, ms) = v.rsplit_once(':')?;
    if name != campaign {
        return None;
    }
    Some(std::time::Duration::from_millis(ms.parse().ok()?))
}

/// A campaign's current revision as a resubmission is compared with it.
pub(crate) struct CurrentRevision {
    pub id: i64,
    pub revision: i64,
    /// Canonical content of its stored definition.
    pub canonical: String,
    /// Whether the campaign is cancelled.
    pub cancelled: bool,
    /// Whether its submission did not finish.
    pub incomplete: bool,
    /// Its kind of change (new, extension, replacement, unchanged).
    pub change: String,
    /// Its jobs: key → kind.
    pub jobs: BTreeMap<String, JobKind>,
}

/// What one batch of a submission wrote.
#[derive(Clone, Copy, Default)]
pub(crate) struct Written {
    /// Jobs new to the database.
    pub new_jobs: usize,
    /// Cancelled jobs returned to pending.
    pub revived: u64,
}

/// A submission recorded against the current revision: what it writes next.
pub(crate) struct RevisionPlan {
    /// Campaign id.
    pub id: i64,
    /// The revision it writes (current from now on).
    pub revision: i64,
    /// new | unchanged | extension | replacement.
    pub change: &'static str,
    /// Jobs of the campaign that leave it.
    pub leaving: Vec<String>,
    /// Jobs that join it.
    pub joined: usize,
    /// Whether the jobs must be written (not for the same content with every job present).
    pub write_jobs: bool,
}

/// The kind of change a submission is against the current revision `current` (new,
/// unchanged, extension, replacement), or its refusal: a change beyond an extension of a
/// finished revision without `--replace`.
fn change_label(
    campaign: &Campaign,
    current: Option<&CurrentRevision>,
    canonical: &str,
    wanted: &BTreeMap<String, JobKind>,
    revise: Revise,
) -> Result<&'static str, StoreError> {
    use crate::engine::revision::{classify, Change};
    let change = classify(current.map(|c| (c.canonical.as_str(), &c.jobs)), canonical, wanted);
    Ok(match (&change, revise, current) {
        (Change::Incompatible(d), Revise::Extend, Some(c)) if !c.incomplete => {
            return Err(StoreError::Revision {
                campaign: campaign.name.clone(),
                revision: c.revision,
                summary: d.summary(),
            })
        }
        (_, _, Some(c)) if c.incomplete => "replacement",
        (Change::New, ..) => "new",
        (Change::Unchanged, ..) => "unchanged",
        (Change::Extension { .. }, ..) => "extension",
        (Change::Incompatible(_), ..) => "replacement",
    })
}

/// The rows of `jobs` with the scalars of `results` that are theirs (by job id), each set by
/// `set`.
fn with_scalars<T>(
    jobs: Vec<rows::WithId<T>>,
    results: Vec<rows::JobScalar>,
    mut set: impl FnMut(&mut T, BTreeMap<String, f64>),
) -> Vec<T> {
    let mut scalars: HashMap<i64, BTreeMap<String, f64>> = HashMap::new();
    for r in results {
        scalars.entry(r.job_id).or_default().insert(r.name, r.value);
    }
    jobs.into_iter()
        .map(|mut j| {
            set(&mut j.row, scalars.remove(&j.id).unwrap_or_default());
            j.row
        })
        .collect()
}

/// `template` as a query whose `{keys}` marker is the list of `values`, each bound.
fn with_list<DB, T>(template: &str, values: impl IntoIterator<Item = T>) -> QueryBuilder<DB>
where
    DB: Database,
    T: for<'q> Encode<'q, DB> + Type<DB>,
{
    let parts = sql::around(template, "keys");
    let mut qb = QueryBuilder::new(parts.before);
    let mut sep = qb.separated(", ");
    for v in values {
        sep.push_bind(v);
    }
    qb.push(parts.after);
    qb
}

/// `template` as a multi-row INSERT whose `{values}` marker holds one tuple per row, each
/// pushed by `push`.
fn with_rows<DB, I, F>(template: &str, rows: I, push: F) -> QueryBuilder<DB>
where
    DB: Database,
    I: IntoIterator,
    F: FnMut(Separated<'_, DB, &'static str>, I::Item),
{
    let parts = sql::around(template, "values");
    let mut qb = QueryBuilder::new(parts.before);
    qb.push_values(rows, push);
    qb.push(parts.after);
    qb
}

/// The job store on backend `B`: every operation, written once. Its generic impls (the
/// inherent helpers, [`Operations`] and [`JobStore`]) share one `where` clause, the list of what the
/// operations need of the backend's sqlx database: an executor on its connections (and so on
/// its pools), arguments, column indexes, the column types they bind and read, and the rows a
/// statement changed. Rust does not carry bounds such as `i64: Encode<DB>` from a trait to its
/// users, so the clause is written on each impl rather than on [`Backend`].
#[derive(Clone)]
pub struct SqlStore<B> {
    pub(super) backend: B,
}

impl<B: Backend> SqlStore<B> {
    /// The store on an open backend.
    pub(super) fn new(backend: B) -> Self {
        Self { backend }
    }
}

impl<B, DB> SqlStore<B>
where
    B: Backend<Db = DB>,
    DB: Database,
    for<'c> &'c mut DB::Connection: Executor<'c, Database = DB>,
    DB::Arguments: IntoArguments<DB>,
    usize: ColumnIndex<DB::Row>,
    for<'r> &'r str: ColumnIndex<DB::Row>,
    i64: Field<DB>,
    f64: Field<DB>,
    bool: Field<DB>,
    String: Field<DB>,
    for<'r> &'r str: Type<DB> + Encode<'r, DB> + Decode<'r, DB>,
    Option<i64>: Field<DB>,
    Option<f64>: Field<DB>,
    Option<String>: Field<DB>,
    for<'r> Option<&'r str>: Encode<'r, DB>,
    DB::QueryResult: RowsAffected,
{
    /// Requeues running `jobs` (id, lease owner) of lost workers. A job whose owner held no
    /// other running job is charged a crash (dead at `max_crashes`, blocking its dependants);
    /// one held beside others cannot be told from its innocent neighbours, so it is requeued
    /// uncharged and marked to run alone — a poison job then dies alone and is charged.
    async fn requeue(
        tx: &mut Transaction<'static, DB>,
        jobs: &[rows::ExpiredLease],
        max_crashes: i64,
        event: &str,
        now: i64,
    ) -> Result<usize, StoreError> {
        let mut held: HashMap<String, i64> = HashMap::new();
        for owner in jobs.iter().filter_map(|j| j.lease_owner.as_ref()) {
            if !held.contains_key(owner) {
                let n: i64 = query_scalar(sql::RUNNING_HELD_BY).bind(owner).fetch_one(&mut **tx).await?;
                held.insert(owner.clone(), n);
            }
        }
        let mut requeued = 0;
        for job in jobs {
            let id = job.id;
            let alone = job.lease_owner.as_ref().map(|o| held.get(o).copied().unwrap_or(1) <= 1).unwrap_or(true);
            let row: Option<rows::Requeued> = if alone {
                query_as(sql::REQUEUE_CHARGED).bind(max_crashes).bind(now).bind(id).fetch_optional(&mut **tx).await?
            } else {
                query_as(sql::REQUEUE_ISOLATED).bind(id).fetch_optional(&mut **tx).await?
            };
            let Some(rows::Requeued { key, state, .. }) = row else { continue };
            requeued += 1;
            let detail = if alone {
                state.to_string()
            } else {
                format!("{state} (held beside others: uncharged, next run alone)")
            };
            sqlx::query(sql::INSERT_EVENT)
                .bind(id)
                .bind(event)
                .bind(Option::<String>::None)
                .bind(now)
                .bind(detail)
                .execute(&mut **tx)
                .await?;
            if state == JobState::Dead {
                let cause = format!("input {} is dead: worker died running it", &key[..12]);
                sqlx::query(sql::BLOCK_DEPENDANTS).bind(&key).bind(cause).execute(&mut **tx).await?;
            }
        }
        Ok(requeued)
    }

    /// Splits expired leases into those of holders known dead — not registered, or `silent`
    /// past the horizon: charged a crash — and the ids of the jobs of the others (a lease
    /// expired: its holder may be frozen by SIGSTOP, a suspend, a partition, not dead).
    async fn judge_expired(
        tx: &mut Transaction<'static, DB>,
        leases: Vec<rows::ExpiredLease>,
        silent: &HashSet<String>,
    ) -> Result<(Vec<rows::ExpiredLease>, Vec<i64>), StoreError> {
        let (mut dead, mut frozen) = (Vec::new(), Vec::new());
        for lease in leases {
            let known_dead = match &lease.lease_owner {
                None => true,
                Some(o) => {
                    silent.contains(o)
                        || query_scalar::<_, i64>(sql::WORKER_SEEN).bind(o).fetch_optional(&mut **tx).await?.is_none()
                }
            };
            if known_dead {
                dead.push(lease);
            } else {
                frozen.push(lease.id);
            }
        }
        Ok((dead, frozen))
    }

    /// Requeues the running jobs `ids` whose expired holders are not known dead, uncharged;
    /// returns how many.
    async fn requeue_uncharged(tx: &mut Transaction<'static, DB>, ids: &[i64], now: i64) -> Result<usize, StoreError> {
        let mut n = 0;
        for &id in ids {
            if sqlx::query(sql::REQUEUE_UNCHARGED).bind(id).fetch_optional(&mut **tx).await?.is_some() {
                n += 1;
                sqlx::query(sql::INSERT_EVENT)
                    .bind(id)
                    .bind("expired")
                    .bind(Option::<String>::None)
                    .bind(now)
                    .bind("pending (holder alive or not known dead: uncharged)")
                    .execute(&mut **tx)
                    .await?;
            }
        }
        Ok(n)
    }

    /// Charges a crash to the unfinished jobs that `worker`'s expired leases requeued uncharged,
    /// now that it is known dead (dead at `max_crashes` where pending, blocking dependants).
    async fn charge_expired_from(
        tx: &mut Transaction<'static, DB>,
        worker: &str,
        max_crashes: i64,
        now: i64,
    ) -> Result<(), StoreError> {
        let rows: Vec<rows::Requeued> =
            query_as(sql::CHARGE_EXPIRED_FROM).bind(max_crashes).bind(now).bind(worker).fetch_all(&mut **tx).await?;
        for rows::Requeued { id, key, state } in rows {
            let detail = format!("{state} (its expired holder {worker} is dead: charged)");
            sqlx::query(sql::INSERT_EVENT)
                .bind(id)
                .bind("charged")
                .bind(Option::<String>::None)
                .bind(now)
                .bind(detail)
                .execute(&mut **tx)
                .await?;
            if state == JobState::Dead {
                let cause = format!("input {} is dead: worker died running it", &key[..12.min(key.len())]);
                sqlx::query(sql::BLOCK_DEPENDANTS).bind(&key).bind(cause).execute(&mut **tx).await?;
            }
        }
        Ok(())
    }

    /// The largest job id (0 when there is none): whole-graph updates walk 1 ..= max in ranges.
    async fn max_job_id(&self) -> Result<i64, StoreError> {
        Ok(query_scalar(sql::MAX_JOB_ID).fetch_one(self.backend.writer()).await?)
    }

    async fn repair_range(&self, lo: i64, hi: i64) -> Result<usize, StoreError> {
        let mut tx = self.backend.write().await?;
        B::lock_graph(&mut tx).await?;
        if let Some(lock) = B::LOCK_INPUTS {
            sqlx::query(lock).bind(lo).bind(hi).fetch_all(&mut *tx).await?;
        }
        let mut changed =
            sqlx::query(sql::REPAIR_COUNTS).bind(lo).bind(hi).execute(&mut *tx).await?.rows_affected() as usize;
        // chains inside the range settle in as many passes as they are deep
        loop {
            let a = sqlx::query(sql::UNBLOCK_RANGE).bind(lo).bind(hi).execute(&mut *tx).await?.rows_affected();
            let b = sqlx::query(sql::BLOCK_RANGE).bind(lo).bind(hi).execute(&mut *tx).await?.rows_affected();
            changed += (a + b) as usize;
            if a + b == 0 {
                break;
            }
        }
        tx.commit().await?;
        Ok(changed)
    }

    /// Runs `update` (binding $1 = `bind`, $2 ..= $3 the id range) over every job id in
    /// ranges of [`ID_RANGE`], one transaction each; returns the rows changed.
    async fn update_in_ranges(&self, update: &str, bind: &str) -> Result<usize, StoreError> {
        let max = self.max_job_id().await?;
        let mut n = 0;
        let mut lo = 1;
        while lo <= max {
            let hi = lo + ID_RANGE - 1;
            n += retrying(|| async move {
                let mut tx = self.backend.write().await?;
                B::lock_graph(&mut tx).await?;
                let n = sqlx::query(AssertSqlSafe(update.to_string()))
                    .bind(bind)
                    .bind(lo)
                    .bind(hi)
                    .execute(&mut *tx)
                    .await?
                    .rows_affected() as usize;
                tx.commit().await?;
                Ok(n)
            })
            .await?;
            lo = hi + 1;
            if lo <= max {
                tokio::time::sleep(B::WRITE_GAP).await;
            }
        }
        Ok(n)
    }

    /// The condition at `{filter}`: the jobs of the campaign bound as $1, or (`''` bound)
    /// every job.
    fn campaign_filter(campaign: Option<&str>) -> &'static str {
        match campaign {
            Some(_) => sql::FILTER_CAMPAIGN,
            None => sql::FILTER_ALL,
        }
    }

    /// The current revision of campaign `name`, its count of revisions and its superseded jobs
    /// per state, into `report`.
    async fn revision_status(&self, name: &str, report: &mut StatusReport) -> Result<(), StoreError> {
        let id = self.campaign_id(name).await?;
        let r: rows::RevisionCount = query_as(sql::REVISION_COUNT).bind(id).fetch_one(self.backend.reader()).await?;
        report.revision = Some(r.revision);
        report.revisions = Some(r.revisions);
        let incomplete: Option<i64> =
            query_scalar(sql::REVISION_INCOMPLETE).bind(id).fetch_optional(self.backend.reader()).await?;
        report.revision_complete = Some(incomplete.is_none());
        let superseded: Vec<rows::StateCount> =
            query_as(sql::SUPERSEDED_STATES).bind(id).fetch_all(self.backend.reader()).await?;
        for r in superseded {
            report.superseded.insert(r.state.as_str().to_string(), r.jobs);
        }
        Ok(())
    }

    async fn campaign_exists(&self, name: &str) -> Result<(), StoreError> {
        self.campaign_id(name).await.map(|_| ())
    }

    /// The id of campaign `name`; an error naming it (and the database) when there is none.
    async fn campaign_id(&self, name: &str) -> Result<i64, StoreError> {
        let id: Option<i64> = query_scalar(sql::CAMPAIGN_ID).bind(name).fetch_optional(self.backend.reader()).await?;
        match id {
            Some(id) => Ok(id),
            None => Err(StoreError::Invalid(format!("no campaign named {name:?} in {}", self.backend.describe()))),
        }
    }

    /// The jobs whose keys the subquery `wanted` selects, with their inputs, campaigns and
    /// scalars, and those campaigns.
    async fn export_rows(&self, wanted: &str) -> Result<Export, StoreError> {
        let q = |template: &str| AssertSqlSafe(sql::grid(&fill(template, &[("wanted", wanted)])));
        let reader = self.backend.reader();
        let mut rows: Vec<JobRow> = query_as(q(sql::EXPORT_JOBS)).fetch_all(reader).await?;
        for r in &mut rows {
            if r.state == JobState::Running {
                r.state = JobState::Pending;
            }
        }
        let index: HashMap<String, usize> = rows.iter().enumerate().map(|(i, r)| (r.key.clone(), i)).collect();
        let edges: Vec<rows::InputEdge> = query_as(q(sql::EXPORT_INPUTS)).fetch_all(reader).await?;
        for e in edges {
            rows[index[&e.job_key]].inputs.push(e.input_key);
        }
        let memberships: Vec<rows::Membership> = query_as(q(sql::EXPORT_MEMBERSHIPS)).fetch_all(reader).await?;
        for m in memberships {
            rows[index[&m.job_key]].campaigns.push(m.campaign);
        }
        let scalars: Vec<StoredScalar> = query_as(q(sql::EXPORT_RESULTS)).fetch_all(reader).await?;
        for s in scalars {
            rows[index[&s.key]].scalars.push((s.name, s.value));
        }
        let campaigns = query_as(q(sql::EXPORT_CAMPAIGNS)).fetch_all(reader).await?;
        Ok(Export { campaigns, jobs: rows })
    }

    /// Inserts exported campaigns and jobs (inputs first) into this (shard) database;
    /// jobs already present are left alone. Returns the jobs added.
    pub async fn import_rows(&self, campaigns: &[CampaignRow], jobs: &[JobRow]) -> Result<usize, StoreError> {
        let now = now_ms();
        let mut tx = self.backend.write().await?;
        B::lock_graph(&mut tx).await?;
        for c in campaigns {
            sqlx::query(sql::IMPORT_CAMPAIGN)
                .bind(&c.name)
                .bind(&c.file)
                .bind(&c.definition)
                .bind(now)
                .execute(&mut *tx)
                .await?;
        }
        let succeeded: HashSet<&str> =
            jobs.iter().filter(|j| j.state == JobState::Succeeded).map(|j| j.key.as_str()).collect();
        let mut added = 0;
        let import = sql::grid(sql::IMPORT_JOB);
        for j in jobs {
            let deps_left = j.inputs.iter().filter(|i| !succeeded.contains(i.as_str())).count() as i64;
            let mut q = query_scalar(AssertSqlSafe(import.clone()))
                .bind(&j.key)
                .bind(&j.kind)
                .bind(j.seed)
                .bind(&j.parameters)
                .bind(j.state.as_str())
                .bind(j.attempts)
                .bind(j.wall_seconds)
                .bind(&j.result_path)
                .bind(&j.provenance)
                .bind(now)
                .bind((j.state == JobState::Succeeded).then_some(now))
                .bind(deps_left);
            for (_, x) in j.point.coordinates() {
                q = q.bind(x);
            }
            let id: Option<i64> = q.fetch_optional(&mut *tx).await?;
            let Some(id) = id else { continue };
            added += 1;
            Self::insert_scalars(&mut tx, id, &j.scalars).await?;
            for d in &j.inputs {
                sqlx::query(sql::IMPORT_INPUT).bind(&j.key).bind(d).execute(&mut *tx).await?;
            }
            for c in &j.campaigns {
                sqlx::query(sql::IMPORT_MEMBERSHIP).bind(c).bind(&j.key).execute(&mut *tx).await?;
            }
        }
        tx.commit().await?;
        Ok(added)
    }

    async fn merge_batch(&self, jobs: &[&JobRow], now: i64) -> Result<usize, StoreError> {
        let mut tx = self.backend.write().await?;
        B::lock_graph(&mut tx).await?;
        let mut merged = 0;
        for j in jobs {
            let id: Option<i64> = query_scalar(sql::MERGE_SUCCEEDED)
                .bind(&j.key)
                .bind(&j.result_path)
                .bind(&j.provenance)
                .bind(j.wall_seconds)
                .bind(j.attempts)
                .bind(now)
                .fetch_optional(&mut *tx)
                .await?;
            let Some(id) = id else { continue };
            merged += 1;
            Self::insert_scalars(&mut tx, id, &j.scalars).await?;
            sqlx::query(sql::INSERT_EVENT)
                .bind(id)
                .bind("merged")
                .bind(Option::<String>::None)
                .bind(now)
                .bind(Option::<String>::None)
                .execute(&mut *tx)
                .await?;
        }
        tx.commit().await?;
        Ok(merged)
    }

    /// Reads the campaign's current revision and records this submission against it, in one
    /// write transaction under the graph lock: two submissions of one campaign at the same
    /// moment are serialised here, the second classified against what the first recorded
    /// (an extension of it, a replacement of it, or refused). A current revision whose
    /// submission did not finish is finished by a submission of the same content; a
    /// different one is refused unless it replaces the revision. Returns what the rest of
    /// the submission writes.
    async fn begin_revision(
        &self,
        campaign: &Campaign,
        canonical: &str,
        wanted: &BTreeMap<String, JobKind>,
        revise: Revise,
        now: i64,
    ) -> Result<RevisionPlan, StoreError> {
        let mut tx = self.backend.write().await?;
        B::lock_graph(&mut tx).await?;
        let (current, any_cancelled) = Self::current_revision(&mut tx, &campaign.name).await?;
        let leaving: Vec<String> = current
            .as_ref()
            .map(|c| c.jobs.keys().filter(|k| !wanted.contains_key(*k)).cloned().collect())
            .unwrap_or_default();
        let joined = wanted.keys().filter(|k| !current.as_ref().is_some_and(|c| c.jobs.contains_key(*k))).count();
        // an unfinished revision of the same content: finish it (its jobs written so far are a
        // part of the expansion, plus, after an interrupted replacement, the old jobs to leave)
        if let Some(c) = current.as_ref().filter(|c| c.incomplete) {
            if c.canonical == canonical {
                let change = Self::resume_revision(tx, campaign, c, now).await?;
                return Ok(RevisionPlan { id: c.id, revision: c.revision, change, leaving, joined, write_jobs: true });
            }
            if revise == Revise::Extend {
                return Err(StoreError::Incomplete {
                    campaign: campaign.name.clone(),
                    revision: c.revision,
                    hint: ", or submit this one with --replace",
                });
            }
        }
        let label = change_label(campaign, current.as_ref(), canonical, wanted, revise)?;
        let incomplete = current.as_ref().is_some_and(|c| c.incomplete);
        let (id, revision) =
            Self::record_revision(&mut tx, campaign, canonical, wanted.len(), label, incomplete, now).await?;
        tx.commit().await?;
        // nothing to write for the same content when every job is there and none was cancelled
        let write_jobs = !(label == "unchanged" && current.as_ref().is_some_and(|c| !c.cancelled) && !any_cancelled);
        Ok(RevisionPlan { id, revision, change: label, leaving, joined, write_jobs })
    }

    /// Campaign `name`'s current revision with its jobs, if it has one, and whether any of
    /// them is cancelled.
    async fn current_revision(
        tx: &mut Transaction<'static, DB>,
        name: &str,
    ) -> Result<(Option<CurrentRevision>, bool), StoreError> {
        let row: Option<rows::RevisionRow> = query_as(sql::REVISION_ROW).bind(name).fetch_optional(&mut **tx).await?;
        let Some(r) = row else { return Ok((None, false)) };
        let mut any_cancelled = false;
        let mut jobs = BTreeMap::new();
        let members: Vec<Member> = query_as(sql::REVISION_MEMBERS).bind(r.id).fetch_all(&mut **tx).await?;
        for m in members {
            any_cancelled |= m.state == JobState::Cancelled;
            jobs.insert(m.key, m.kind);
        }
        let current = CurrentRevision {
            id: r.id,
            revision: r.revision,
            canonical: crate::engine::revision::canonical(&r.definition).unwrap_or_default(),
            cancelled: r.cancelled != 0,
            incomplete: r.incomplete != 0,
            change: r.change,
            jobs,
        };
        Ok((Some(current), any_cancelled))
    }

    /// A submission of the same content as the unfinished current revision `c` goes on with
    /// it: the campaign is uncancelled, as by any submission, and `c`'s kind of change kept.
    async fn resume_revision(
        mut tx: Transaction<'static, DB>,
        campaign: &Campaign,
        c: &CurrentRevision,
        now: i64,
    ) -> Result<&'static str, StoreError> {
        let change = match c.change.as_str() {
            "extension" => "extension",
            "replacement" => "replacement",
            "unchanged" => "unchanged",
            _ => "new",
        };
        // uncancels it, as any submission does
        sqlx::query(sql::UPSERT_CAMPAIGN)
            .bind(&campaign.name)
            .bind(campaign.file.display().to_string())
            .bind(&campaign.text)
            .bind(now)
            .fetch_one(&mut *tx)
            .await?;
        tx.commit().await?;
        Ok(change)
    }

    /// Records the submission's revision, labelled `label`: the campaign's row upserted, a new
    /// revision number where the content changed (or the current one is `incomplete`), and the
    /// revision's row with its submitter. Returns the campaign's id and the revision.
    async fn record_revision(
        tx: &mut Transaction<'static, DB>,
        campaign: &Campaign,
        canonical: &str,
        jobs: usize,
        label: &str,
        incomplete: bool,
        now: i64,
    ) -> Result<(i64, i64), StoreError> {
        use crate::engine::revision;
        let file = campaign.file.display().to_string();
        let row: rows::UpsertedCampaign = query_as(sql::UPSERT_CAMPAIGN)
            .bind(&campaign.name)
            .bind(&file)
            .bind(&campaign.text)
            .bind(now)
            .fetch_one(&mut **tx)
            .await?;
        let (id, mut number) = (row.id, row.revision);
        if revision::canonical(&row.definition).unwrap_or_default() != canonical || incomplete {
            number = query_scalar(sql::NEXT_REVISION)
                .bind(id)
                .bind(&file)
                .bind(&campaign.text)
                .bind(now)
                .fetch_one(&mut **tx)
                .await?;
        }
        let (user, host) = revision::submitter();
        sqlx::query(sql::INSERT_REVISION)
            .bind(id)
            .bind(number)
            .bind(&campaign.text)
            .bind(canonical)
            .bind(revision::hash(canonical))
            .bind(&file)
            .bind(jobs as i64)
            .bind(label)
            .bind(now)
            .bind(user)
            .bind(host)
            .execute(&mut **tx)
            .await?;
        Ok((id, number))
    }

    /// The pause between two batches of a submission: the backend's [`Backend::WRITE_GAP`]
    /// where a worker is registered (whose claims, heartbeats and acknowledgements must get in
    /// between), none where no worker runs.
    async fn write_gap(&self) -> Result<Duration, StoreError> {
        let workers: i64 = query_scalar(sql::WORKER_COUNT).fetch_one(self.backend.reader()).await?;
        Ok(if workers > 0 { B::WRITE_GAP } else { Duration::ZERO })
    }

    /// Fails unless `revision` is still campaign `id`'s current revision (checked inside each
    /// transaction of a submission, after the graph lock: a concurrent submission that
    /// recorded a newer revision stops this one before it writes another batch).
    async fn check_revision(
        tx: &mut Transaction<'static, DB>,
        id: i64,
        name: &str,
        revision: i64,
    ) -> Result<(), StoreError> {
        let now: i64 = query_scalar(sql::CAMPAIGN_REVISION).bind(id).fetch_one(&mut **tx).await?;
        if now != revision {
            return Err(StoreError::Superseded { campaign: name.to_string(), revision, by: now });
        }
        Ok(())
    }

    /// Marks `revision` complete (its last batch written), if it is still current.
    async fn complete_revision(&self, id: i64, name: &str, revision: i64, now: i64) -> Result<(), StoreError> {
        let mut tx = self.backend.write().await?;
        B::lock_graph(&mut tx).await?;
        Self::check_revision(&mut tx, id, name, revision).await?;
        sqlx::query(sql::COMPLETE_REVISION).bind(id).bind(revision).bind(now).execute(&mut *tx).await?;
        tx.commit().await?;
        Ok(())
    }

    /// Fails when campaign `name`'s current revision is incomplete (what the results of a
    /// campaign are read through: its jobs are a mixture until the submission is finished).
    async fn require_complete(&self, name: &str) -> Result<(), StoreError> {
        let id = self.campaign_id(name).await?;
        let incomplete: Option<i64> =
            query_scalar(sql::REVISION_INCOMPLETE).bind(id).fetch_optional(self.backend.reader()).await?;
        if let Some(revision) = incomplete {
            return Err(StoreError::Incomplete { campaign: name.to_string(), revision, hint: "" });
        }
        Ok(())
    }

    /// Jobs that left the campaign at an earlier revision and are its jobs again are no longer
    /// superseded (one statement over the campaign's superseded jobs: none, for most).
    async fn rejoin(&self, campaign_id: i64, name: &str, revision: i64) -> Result<(), StoreError> {
        let mut tx = self.backend.write().await?;
        B::lock_graph(&mut tx).await?;
        Self::check_revision(&mut tx, campaign_id, name, revision).await?;
        sqlx::query(sql::REJOIN).bind(campaign_id).execute(&mut *tx).await?;
        tx.commit().await?;
        Ok(())
    }

    /// Takes `keys` out of the campaign (they left at `revision`), in batches: no longer its
    /// jobs, listed as superseded; the unfinished ones that no live campaign lists any more are
    /// cancelled (running ones lose their lease). Returns the jobs cancelled.
    async fn supersede(
        &self,
        campaign_id: i64,
        name: &str,
        revision: i64,
        keys: &[String],
    ) -> Result<usize, StoreError> {
        let mut cancelled = 0;
        let gap = if keys.len() > BATCH { self.write_gap().await? } else { Duration::ZERO };
        for (i, part) in keys.chunks(BATCH).enumerate() {
            if i > 0 && !gap.is_zero() {
                tokio::time::sleep(gap).await;
            }
            cancelled += retrying(|| self.supersede_batch(campaign_id, name, revision, part)).await?;
        }
        Ok(cancelled)
    }

    async fn supersede_batch(
        &self,
        campaign_id: i64,
        name: &str,
        revision: i64,
        keys: &[String],
    ) -> Result<usize, StoreError> {
        let mut tx = self.backend.write().await?;
        B::lock_graph(&mut tx).await?;
        Self::check_revision(&mut tx, campaign_id, name, revision).await?;
        let leave = fill(sql::LEAVE_CAMPAIGN, &[("campaign", &campaign_id.to_string())]);
        with_list::<DB, _>(&leave, keys.iter().cloned()).build().execute(&mut *tx).await?;
        with_rows::<DB, _, _>(sql::INSERT_SUPERSEDED, keys, |mut b, k| {
            b.push_bind(campaign_id).push_bind(k.clone()).push_bind(revision);
        })
        .build()
        .execute(&mut *tx)
        .await?;
        let n = with_list::<DB, _>(sql::CANCEL_SUPERSEDED, keys.iter().cloned())
            .build()
            .execute(&mut *tx)
            .await?
            .rows_affected() as usize;
        tx.commit().await?;
        Ok(n)
    }

    /// One batch of a submission (inputs before dependants), in its own transaction: reads
    /// the states of the batch's jobs and of their inputs — with the backend's
    /// [`Backend::SHARE_LOCK`] (on PostgreSQL locking those rows FOR SHARE in id order, so a
    /// `complete` or `fail` of an input waits until the batch has committed and then sees
    /// (and counts down or blocks) the new dependants, while one that came first is seen here
    /// as succeeded or failed) — then inserts the new jobs with their counts of unfinished
    /// inputs, their input edges and the campaign's membership, and revives the batch's
    /// cancelled jobs.
    async fn submit_batch(
        &self,
        campaign_id: i64,
        revision: i64,
        name: &str,
        chunk: &[JobSpec],
        now: i64,
    ) -> Result<Written, StoreError> {
        let mut tx = self.backend.write().await?;
        B::lock_graph(&mut tx).await?;
        Self::check_revision(&mut tx, campaign_id, name, revision).await?;
        let existing = Self::batch_states(&mut tx, chunk).await?;
        if let Some(pause) = submit_pause(name) {
            tokio::time::sleep(pause).await;
        }
        let fresh = plan_submission(chunk, &existing)?;
        Self::insert_jobs(&mut tx, &fresh, now).await?;
        // a new job is in no campaign yet: its membership is bulk-loaded where the backend can
        let bulk = |key: &str| B::BULK_LOAD && !existing.contains_key(key);
        if B::BULK_LOAD {
            let mut rows = CopyRows::default();
            for key in by_key(chunk.iter().map(|j| j.key.as_str()).filter(|k| bulk(k))) {
                rows.int(campaign_id).text(key).end_row();
            }
            B::bulk_load(&mut tx, &sql::insert_target(sql::INSERT_MEMBERSHIPS), rows).await?;
        }
        for part in by_key(chunk.iter().map(|j| j.key.as_str()).filter(|k| !bulk(k))).chunks(BATCH) {
            let mut qb = with_rows::<DB, _, _>(sql::INSERT_MEMBERSHIPS, part, |mut b, key| {
                b.push_bind(campaign_id).push_bind(key.to_string());
            });
            qb.build().execute(&mut *tx).await?;
        }
        let revived = Self::revive_cancelled(&mut tx, chunk, &existing).await?;
        tx.commit().await?;
        Ok(Written { new_jobs: fresh.len(), revived })
    }

    /// The states of a batch's jobs and of their inputs that the database has (read with the
    /// backend's [`Backend::SHARE_LOCK`]), by key.
    async fn batch_states(
        tx: &mut Transaction<'static, DB>,
        chunk: &[JobSpec],
    ) -> Result<HashMap<String, Member>, StoreError> {
        let mut wanted: Vec<&str> = Vec::new();
        let mut seen: HashSet<&str> = HashSet::new();
        for j in chunk {
            for k in std::iter::once(&j.key).chain(&j.inputs) {
                if seen.insert(k.as_str()) {
                    wanted.push(k.as_str());
                }
            }
        }
        let lookup = fill(sql::JOB_STATES, &[("lock", B::SHARE_LOCK)]);
        let mut existing: HashMap<String, Member> = HashMap::new();
        for part in wanted.chunks(LOOKUP_BINDS) {
            let mut qb = with_list::<DB, _>(&lookup, part.iter().map(|k| k.to_string()));
            for m in qb.build_query_as::<Member>().fetch_all(&mut **tx).await? {
                existing.insert(m.key.clone(), m);
            }
        }
        Ok(existing)
    }

    /// Inserts the new jobs of a batch with their counts of unfinished inputs, and their
    /// input edges.
    async fn insert_jobs(tx: &mut Transaction<'static, DB>, fresh: &[NewJob<'_>], now: i64) -> Result<(), StoreError> {
        let deps =
            by_key(fresh.iter().flat_map(|n| n.job.inputs.iter().map(move |i| (n.job.key.as_str(), i.as_str()))));
        if B::BULK_LOAD {
            return Self::bulk_load_jobs(tx, fresh, deps, now).await;
        }
        for part in fresh.chunks(BATCH) {
            let mut qb = with_rows::<DB, _, _>(&sql::grid(sql::INSERT_JOBS), part, |mut b, n| {
                let j = n.job;
                b.push_bind(j.key.clone())
                    .push_bind(j.kind.as_str())
                    .push_bind(j.seed as i64)
                    .push_bind(j.parameters.clone())
                    .push_bind(now)
                    .push_bind(n.deps_left)
                    .push_bind(if n.blocked.is_some() { JobState::Blocked } else { JobState::Pending }.as_str())
                    .push_bind(n.blocked.as_ref().map(|_| JobState::Blocked.as_str()))
                    .push_bind(n.blocked.clone());
                for (_, x) in j.point.coordinates() {
                    b.push_bind(x);
                }
            });
            qb.build().execute(&mut **tx).await?;
        }
        for part in deps.chunks(BATCH) {
            let mut qb = with_rows::<DB, _, _>(sql::INSERT_INPUTS, part, |mut b, (j, d)| {
                b.push_bind(j.to_string()).push_bind(d.to_string());
            });
            qb.build().execute(&mut **tx).await?;
        }
        Ok(())
    }

    /// [`Self::insert_jobs`] as bulk loads (the backend's [`Backend::bulk_load`]): the jobs in
    /// the order given (their ids are the claim order), then their input edges `deps`, sorted
    /// and without repeats.
    async fn bulk_load_jobs(
        tx: &mut Transaction<'static, DB>,
        fresh: &[NewJob<'_>],
        mut deps: Vec<(&str, &str)>,
        now: i64,
    ) -> Result<(), StoreError> {
        let mut rows = CopyRows::default();
        for n in fresh {
            let j = n.job;
            let state = if n.blocked.is_some() { JobState::Blocked } else { JobState::Pending };
            rows.text(&j.key)
                .text(j.kind.as_str())
                .int(j.seed as i64)
                .text(&j.parameters)
                .int(now)
                .int(n.deps_left)
                .text(state.as_str())
                .text_or_null(n.blocked.as_ref().map(|_| JobState::Blocked.as_str()))
                .text_or_null(n.blocked.as_deref());
            for (_, x) in j.point.coordinates() {
                rows.real_or_null(x);
            }
            rows.end_row();
        }
        B::bulk_load(tx, &sql::insert_target(&sql::grid(sql::INSERT_JOBS)), rows).await?;
        deps.dedup();
        let mut rows = CopyRows::default();
        for (job, input) in deps {
            rows.text(job).text(input).end_row();
        }
        B::bulk_load(tx, &sql::insert_target(sql::INSERT_INPUTS), rows).await
    }

    /// Resubmitting a cancelled campaign revives its cancelled jobs (only jobs that were there
    /// can be: `existing` has their states); returns how many.
    async fn revive_cancelled(
        tx: &mut Transaction<'static, DB>,
        chunk: &[JobSpec],
        existing: &HashMap<String, Member>,
    ) -> Result<u64, StoreError> {
        let cancelled: Vec<String> = chunk
            .iter()
            .filter(|j| existing.get(&j.key).is_some_and(|m| m.state == JobState::Cancelled))
            .map(|j| j.key.clone())
            .collect();
        let mut revived = 0;
        for part in cancelled.chunks(BATCH) {
            let mut qb = with_list::<DB, _>(sql::REVIVE, part.iter().cloned());
            revived += qb.build().execute(&mut **tx).await?.rows_affected();
        }
        Ok(revived)
    }

    /// Inserts a campaign's graph in batches, one transaction each ([`Self::submit_batch`]):
    /// of [`SUBMIT_BATCH`] jobs with a pause between them while a worker is registered (its
    /// claims, heartbeats and acknowledgements get in between), of [`LONE_SUBMIT_BATCH`]
    /// otherwise.
    async fn submit_jobs(
        &self,
        campaign_id: i64,
        revision: i64,
        name: &str,
        jobs: &[JobSpec],
        now: i64,
    ) -> Result<Written, StoreError> {
        let mut written = Written::default();
        let gap = self.write_gap().await?;
        let size = if gap.is_zero() && submit_pause(name).is_none() { LONE_SUBMIT_BATCH } else { SUBMIT_BATCH };
        for (i, chunk) in jobs.chunks(size).enumerate() {
            if i > 0 && !gap.is_zero() {
                tokio::time::sleep(gap).await;
            }
            let w = retrying(|| self.submit_batch(campaign_id, revision, name, chunk, now)).await?;
            written.new_jobs += w.new_jobs;
            written.revived += w.revived;
        }
        Ok(written)
    }

    async fn insert_scalars(
        tx: &mut Transaction<'static, DB>,
        job: i64,
        scalars: &[(String, f64)],
    ) -> Result<(), StoreError> {
        if scalars.is_empty() {
            return Ok(());
        }
        let mut qb = with_rows::<DB, _, _>(sql::INSERT_RESULTS, scalars, |mut b, (name, value)| {
            b.push_bind(job).push_bind(name.clone()).push_bind(*value);
        });
        qb.build().execute(&mut **tx).await?;
        Ok(())
    }
}

impl<B, DB> Operations for SqlStore<B>
where
    B: Backend<Db = DB>,
    DB: Database,
    for<'c> &'c mut DB::Connection: Executor<'c, Database = DB>,
    DB::Arguments: IntoArguments<DB>,
    usize: ColumnIndex<DB::Row>,
    for<'r> &'r str: ColumnIndex<DB::Row>,
    i64: Field<DB>,
    f64: Field<DB>,
    bool: Field<DB>,
    String: Field<DB>,
    for<'r> &'r str: Type<DB> + Encode<'r, DB> + Decode<'r, DB>,
    Option<i64>: Field<DB>,
    Option<f64>: Field<DB>,
    Option<String>: Field<DB>,
    for<'r> Option<&'r str>: Encode<'r, DB>,
    DB::QueryResult: RowsAffected,
{
    fn close(&self) -> Pin<Box<dyn Future<Output = ()> + Send + '_>> {
        Box::pin(self.backend.close())
    }

    fn backup<'a>(&'a self, to: &'a std::path::Path) -> Call<'a, ()> {
        Box::pin(self.backend.backup(to))
    }

    fn record_slurm_job<'a>(
        &'a self,
        campaign: &'a str,
        slurm_job_id: &'a str,
        array_spec: &'a str,
        script: &'a str,
    ) -> Call<'a, ()> {
        Box::pin(self.backend.record_slurm_job(campaign, slurm_job_id, array_spec, script))
    }

    fn slurm_jobs<'a>(&'a self, campaign: &'a str) -> Call<'a, Vec<SlurmJob>> {
        Box::pin(self.backend.slurm_jobs(campaign))
    }

    /// Every job with its state, attempts and result file — diagnostics and tests.
    fn jobs(&self) -> Call<'_, Vec<JobListing>> {
        Box::pin(async move { Ok(query_as(sql::JOBS).fetch_all(self.backend.reader()).await?) })
    }

    /// Refuses a database that recorded nothing while its data directory `data` holds result
    /// files: a lost or replaced database (a deleted WAL, a copy of the file alone), not a
    /// new one.
    fn check_recorded<'a>(&'a self, data: &'a std::path::Path) -> Call<'a, ()> {
        Box::pin(async move {
            let jobs: i64 = query_scalar(sql::JOB_COUNT).fetch_one(self.backend.reader()).await?;
            if jobs > 0 {
                return Ok(());
            }
            let files = result_files(data, 1000);
            if files > 0 {
                return Err(StoreError::Lost {
                    path: self.backend.describe(),
                    data: data.display().to_string(),
                    files,
                });
            }
            Ok(())
        })
    }

    /// Every scalar result, by job key and name — diagnostics and tests.
    fn all_results(&self) -> Call<'_, Vec<StoredScalar>> {
        Box::pin(async move { Ok(query_as(sql::ALL_RESULTS).fetch_all(self.backend.reader()).await?) })
    }

    /// The event log — diagnostics and tests.
    fn events(&self) -> Call<'_, Vec<JobEvent>> {
        Box::pin(async move { Ok(query_as(sql::EVENTS).fetch_all(self.backend.reader()).await?) })
    }

    /// The provenance JSON of a job.
    fn provenance<'a>(&'a self, key: &'a str) -> Call<'a, Option<String>> {
        Box::pin(async move {
            let row: Option<Option<String>> =
                query_scalar(sql::PROVENANCE).bind(key).fetch_optional(self.backend.reader()).await?;
            Ok(row.flatten())
        })
    }

    /// Makes the graph's bookkeeping agree with the states of the inputs, for every job that
    /// can still run: its count of unfinished inputs (what a claim waits on) recomputed, a
    /// pending job with a failed, dead, blocked or cancelled input blocked (naming it), a
    /// blocked job with none unblocked. Idempotent; it walks the ids in ranges of
    /// [`ID_RANGE`], one short transaction each, inputs before their dependants, and is safe
    /// beside running workers (each range first takes the backend's
    /// [`Backend::LOCK_INPUTS`]: on PostgreSQL its inputs' rows FOR SHARE, so no
    /// acknowledgement of an input interleaves with the recount). Runs after every retry,
    /// cancel, revival and shard merge, and at `resume`. Returns the rows changed.
    fn repair_inputs(&self) -> Call<'_, usize> {
        Box::pin(async move {
            let max = self.max_job_id().await?;
            let mut changed = 0;
            let mut lo = 1;
            while lo <= max {
                let hi = lo + ID_RANGE - 1;
                changed += retrying(|| self.repair_range(lo, hi)).await?;
                lo = hi + 1;
                if lo <= max {
                    tokio::time::sleep(B::WRITE_GAP).await;
                }
            }
            Ok(changed)
        })
    }

    /// The current revision of campaign `name`.
    fn campaign_revision<'a>(&'a self, name: &'a str) -> Call<'a, i64> {
        Box::pin(async move {
            let id = self.campaign_id(name).await?;
            Ok(query_scalar(sql::CAMPAIGN_REVISION).bind(id).fetch_one(self.backend.reader()).await?)
        })
    }

    /// Failed, dead and blocked jobs of `scope`, and the first error (a failed or dead job's
    /// before a blocked one's, then in claim order).
    fn unsuccessful<'a>(&'a self, scope: &'a Scope) -> Call<'a, Unsuccessful> {
        Box::pin(async move {
            let scope = scope.sql();
            let mut out = Unsuccessful::default();
            let counts = fill(sql::UNSUCCESSFUL_COUNTS, &[("scope", &scope)]);
            let counts: Vec<rows::StateCount> =
                query_as(AssertSqlSafe(counts)).fetch_all(self.backend.reader()).await?;
            for r in counts {
                match r.state {
                    JobState::Failed => out.failed = r.jobs,
                    JobState::Dead => out.dead = r.jobs,
                    _ => out.blocked = r.jobs,
                }
            }
            let first = fill(sql::FIRST_ERROR, &[("scope", &scope)]);
            out.first_error = query_scalar(AssertSqlSafe(first)).fetch_optional(self.backend.reader()).await?;
            Ok(out)
        })
    }

    /// Every job of `campaign` matching `filter`, with its state and scalars. The SQL
    /// is constant; the campaign and every filter value are bound parameters.
    fn campaign_jobs<'a>(&'a self, campaign: &'a str, filter: &'a JobFilter) -> Call<'a, Vec<JobRecord>> {
        Box::pin(async move {
            self.require_complete(campaign).await?;
            // the same parameters for both statements
            macro_rules! filtered {
                ($template:expr) => {{
                    let mut q = query_as(AssertSqlSafe(sql::grid($template)))
                        .bind(campaign)
                        .bind(filter.kind.map(|k| k.as_str()))
                        .bind(filter.seed.map(|s| s as i64));
                    for (_, x) in filter.point.coordinates() {
                        q = q.bind(x);
                    }
                    q.fetch_all(self.backend.reader())
                }};
            }
            let jobs: Vec<rows::WithId<JobRecord>> = filtered!(sql::CAMPAIGN_JOBS).await?;
            let results: Vec<rows::JobScalar> = filtered!(sql::CAMPAIGN_JOB_RESULTS).await?;
            Ok(with_scalars(jobs, results, |job, scalars| job.scalars = scalars))
        })
    }

    /// The campaign's TOML definition and the file it was submitted from (provenance).
    fn campaign_definition<'a>(&'a self, campaign: &'a str) -> Call<'a, CampaignRow> {
        Box::pin(async move {
            self.campaign_exists(campaign).await?;
            Ok(query_as(sql::CAMPAIGN_DEFINITION).bind(campaign).fetch_one(self.backend.reader()).await?)
        })
    }

    /// Unfinished jobs (pending or running, exported as pending), their succeeded
    /// inputs with results, and the campaigns listing them: a shard's content.
    fn export_unfinished(&self) -> Call<'_, Export> {
        Box::pin(async move { self.export_rows(sql::UNFINISHED_KEYS).await })
    }

    /// Every succeeded job with its scalars (what a shard merges back).
    fn export_succeeded(&self) -> Call<'_, Vec<JobRow>> {
        Box::pin(async move { Ok(self.export_rows(sql::SUCCEEDED_KEYS).await?.jobs) })
    }

    /// Marks the given succeeded jobs succeeded here, with their scalars and result
    /// paths, where they exist and are neither succeeded nor running; then repairs the
    /// input counters and blocks ([`Self::repair_inputs`]). Writes in batches of
    /// [`BATCH`] rows, one transaction each, so an interrupted merge is finished by merging
    /// again. Returns the jobs changed (0 on a second merge).
    fn merge_succeeded<'a>(&'a self, jobs: &'a [JobRow]) -> Call<'a, usize> {
        Box::pin(async move {
            let now = now_ms();
            let done: Vec<&JobRow> = jobs.iter().filter(|j| j.state == JobState::Succeeded).collect();
            let mut merged = 0;
            for (i, chunk) in done.chunks(BATCH).enumerate() {
                if i > 0 {
                    tokio::time::sleep(B::WRITE_GAP).await;
                }
                merged += retrying(|| self.merge_batch(chunk, now)).await?;
            }
            // also after a merge that found everything merged: an interrupted one may not have got here
            self.repair_inputs().await?;
            Ok(merged)
        })
    }

    /// Returns the jobs `keys` (their result files damaged) and every job that used them,
    /// transitively, to pending without their results, so they are computed again; each gets
    /// the event `requeued` with `detail` (`damaged result file …`). Returns the jobs changed.
    fn requeue_damaged<'a>(&'a self, keys: &'a [(String, String)]) -> Call<'a, usize> {
        Box::pin(async move {
            let now = now_ms();
            let mut n = 0;
            for chunk in keys.chunks(BATCH) {
                n += retrying(|| async move {
                    let mut tx = self.backend.write().await?;
                    B::lock_graph(&mut tx).await?;
                    let mut n = 0;
                    for (key, detail) in chunk {
                        let ids: Vec<i64> = query_scalar(sql::REQUEUE_DAMAGED).bind(key).fetch_all(&mut *tx).await?;
                        for id in &ids {
                            sqlx::query(sql::DELETE_RESULTS).bind(*id).execute(&mut *tx).await?;
                            sqlx::query(sql::INSERT_EVENT)
                                .bind(*id)
                                .bind("requeued")
                                .bind(Option::<String>::None)
                                .bind(now)
                                .bind(Some(detail.as_str()))
                                .execute(&mut *tx)
                                .await?;
                        }
                        n += ids.len();
                    }
                    tx.commit().await?;
                    Ok(n)
                })
                .await?;
            }
            self.repair_inputs().await?;
            Ok(n)
        })
    }

    /// Every job with its measured times and the campaigns listing it (what `plan` compares a
    /// campaign's expansion with, and fits its cost model to).
    fn job_summaries(&self) -> Call<'_, Vec<JobSummary>> {
        Box::pin(async move {
            let reader = self.backend.reader();
            let jobs: Vec<rows::SummaryRow> =
                query_as(AssertSqlSafe(sql::grid(sql::JOB_SUMMARIES))).fetch_all(reader).await?;
            let links: Vec<rows::Membership> = query_as(sql::ALL_MEMBERSHIPS).fetch_all(reader).await?;
            let mut campaigns: HashMap<String, Vec<String>> = HashMap::new();
            for m in links {
                campaigns.entry(m.job_key).or_default().push(m.campaign);
            }
            let edges: Vec<rows::InputEdge> = query_as(sql::ALL_INPUTS).fetch_all(reader).await?;
            let mut inputs: HashMap<String, Vec<String>> = HashMap::new();
            for e in edges {
                inputs.entry(e.job_key).or_default().push(e.input_key);
            }
            Ok(jobs
                .into_iter()
                .map(|r| {
                    let mut s = r.summary;
                    s.cpu_seconds = r
                        .provenance
                        .and_then(|p| serde_json::from_str::<serde_json::Value>(&p).ok())
                        .and_then(|v| v.get("cpu_seconds").and_then(|c| c.as_f64()));
                    s.campaigns = campaigns.remove(&s.key).unwrap_or_default();
                    s.inputs = inputs.remove(&s.key).unwrap_or_default();
                    s
                })
                .collect())
        })
    }

    /// Every job of `campaign` with its key, state, result file and scalars (the export).
    fn campaign_export<'a>(&'a self, campaign: &'a str) -> Call<'a, Vec<KeyedJob>> {
        Box::pin(async move {
            self.campaign_exists(campaign).await?;
            let reader = self.backend.reader();
            let jobs: Vec<rows::WithId<KeyedJob>> =
                query_as(AssertSqlSafe(sql::grid(sql::CAMPAIGN_EXPORT))).bind(campaign).fetch_all(reader).await?;
            let results: Vec<rows::JobScalar> =
                query_as(sql::CAMPAIGN_EXPORT_RESULTS).bind(campaign).fetch_all(reader).await?;
            Ok(with_scalars(jobs, results, |keyed, scalars| keyed.job.scalars = scalars))
        })
    }

    /// Names of every campaign.
    fn campaign_names(&self) -> Call<'_, Vec<String>> {
        Box::pin(async move { Ok(query_scalar(sql::CAMPAIGN_NAMES).fetch_all(self.backend.reader()).await?) })
    }
}

impl<B, DB> JobStore for SqlStore<B>
where
    B: Backend<Db = DB>,
    DB: Database,
    for<'c> &'c mut DB::Connection: Executor<'c, Database = DB>,
    DB::Arguments: IntoArguments<DB>,
    usize: ColumnIndex<DB::Row>,
    for<'r> &'r str: ColumnIndex<DB::Row>,
    i64: Field<DB>,
    f64: Field<DB>,
    bool: Field<DB>,
    String: Field<DB>,
    for<'r> &'r str: Type<DB> + Encode<'r, DB> + Decode<'r, DB>,
    Option<i64>: Field<DB>,
    Option<f64>: Field<DB>,
    Option<String>: Field<DB>,
    for<'r> Option<&'r str>: Encode<'r, DB>,
    DB::QueryResult: RowsAffected,
{
    fn submit_as<'a>(&'a self, campaign: &'a Campaign, jobs: &'a [JobSpec], revise: Revise) -> Call<'a, SubmitReport> {
        Box::pin(async move {
            let canonical = crate::engine::revision::canonical(&campaign.text).map_err(StoreError::Invalid)?;
            let wanted: BTreeMap<String, JobKind> = jobs.iter().map(|j| (j.key.clone(), j.kind)).collect();
            let now = now_ms();
            let plan = retrying(|| self.begin_revision(campaign, &canonical, &wanted, revise, now)).await?;
            let (id, revision, name) = (plan.id, plan.revision, campaign.name.as_str());
            let Written { new_jobs, revived } = if plan.write_jobs {
                self.submit_jobs(id, revision, name, jobs, now).await?
            } else {
                Written::default()
            };
            if plan.write_jobs || !plan.leaving.is_empty() {
                retrying(|| self.rejoin(id, name, revision)).await?;
            }
            let cancelled = self.supersede(id, name, revision, &plan.leaving).await?;
            retrying(|| self.complete_revision(id, name, revision, now_ms())).await?;
            if revived > 0 || !plan.leaving.is_empty() {
                self.repair_inputs().await?;
            }
            Ok(SubmitReport {
                campaign: campaign.name.clone(),
                jobs: jobs.len(),
                new_jobs,
                revision,
                change: plan.change,
                joined: plan.joined,
                left: plan.leaving.len(),
                cancelled,
            })
        })
    }

    fn register_worker<'a>(&'a self, w: &'a WorkerInfo) -> Call<'a, ()> {
        Box::pin(async move {
            let mut tx = self.backend.write().await?;
            let now = B::clock(&mut *tx).await?;
            sqlx::query(sql::REGISTER_WORKER)
                .bind(&w.id)
                .bind(&w.host)
                .bind(w.pid)
                .bind(w.process_start)
                .bind(w.threads)
                .bind(now)
                .bind(&w.boot_id)
                .bind(&w.pid_namespace)
                .execute(&mut *tx)
                .await?;
            tx.commit().await?;
            Ok(())
        })
    }

    fn unregister_worker<'a>(&'a self, worker: &'a str) -> Call<'a, ()> {
        Box::pin(async move {
            let mut tx = self.backend.write().await?;
            sqlx::query(sql::UNREGISTER_WORKER).bind(worker).execute(&mut *tx).await?;
            tx.commit().await?;
            Ok(())
        })
    }

    fn scope<'a>(&'a self, campaigns: &'a [String]) -> Call<'a, Scope> {
        Box::pin(async move {
            if campaigns.is_empty() {
                return Ok(Scope::all());
            }
            let mut ids = Vec::with_capacity(campaigns.len());
            for name in campaigns {
                ids.push(self.campaign_id(name).await?);
            }
            Ok(Scope::campaigns(ids))
        })
    }

    fn claim_jobs<'a>(
        &'a self,
        worker: &'a str,
        kinds: &'a [JobKind],
        scope: &'a Scope,
        n: usize,
        ttl: Duration,
        alone: bool,
    ) -> Call<'a, Vec<ClaimedJob>> {
        Box::pin(async move {
            let claim = B::claim(&kind_list(kinds), &scope.sql());
            let mut tx = self.backend.write().await?;
            let now = B::clock(&mut *tx).await?;
            let mut out: Vec<ClaimedJob> = query_as(AssertSqlSafe(claim))
                .bind(worker)
                .bind(now + ttl.as_millis() as i64)
                .bind(now)
                .bind(n as i64)
                .bind(alone)
                .fetch_all(&mut *tx)
                .await?;
            for job in &mut out {
                job.inputs = query_as(sql::CLAIM_INPUTS).bind(&job.key).fetch_all(&mut *tx).await?;
                sqlx::query(sql::INSERT_EVENT)
                    .bind(job.id)
                    .bind("claimed")
                    .bind(worker)
                    .bind(now)
                    .bind(Option::<String>::None)
                    .execute(&mut *tx)
                    .await?;
            }
            tx.commit().await?;
            out.sort_by_key(|j| j.id);
            Ok(out)
        })
    }

    fn heartbeat<'a>(&'a self, worker: &'a str, leases: &'a [Lease], ttl: Duration) -> Call<'a, Vec<i64>> {
        Box::pin(async move {
            self.backend.check_files()?;
            let mut tx = self.backend.write().await?;
            let now = B::clock(&mut *tx).await?;
            sqlx::query(sql::WORKER_HEARTBEAT).bind(worker).bind(now).execute(&mut *tx).await?;
            let mut lost = Vec::new();
            for l in leases {
                let n = sqlx::query(sql::RENEW_LEASE)
                    .bind(l.job)
                    .bind(worker)
                    .bind(now + ttl.as_millis() as i64)
                    .bind(l.epoch)
                    .execute(&mut *tx)
                    .await?
                    .rows_affected();
                if n == 0 {
                    lost.push(l.job);
                }
            }
            tx.commit().await?;
            Ok(lost)
        })
    }

    fn complete<'a>(&'a self, worker: &'a str, lease: Lease, c: &'a Completion) -> Call<'a, Ack> {
        Box::pin(async move {
            let mut tx = self.backend.write().await?;
            let now = B::clock(&mut *tx).await?;
            let key: Option<String> = query_scalar(sql::COMPLETE)
                .bind(lease.job)
                .bind(worker)
                .bind(now)
                .bind(c.wall_seconds)
                .bind(&c.result_path)
                .bind(&c.provenance)
                .bind(lease.epoch)
                .fetch_optional(&mut *tx)
                .await?;
            let Some(key) = key else {
                tx.rollback().await?;
                return Ok(Ack::LeaseLost);
            };
            Self::insert_scalars(&mut tx, lease.job, &c.scalars).await?;
            sqlx::query(sql::COUNT_DOWN_DEPENDANTS).bind(&key).execute(&mut *tx).await?;
            sqlx::query(sql::INSERT_EVENT)
                .bind(lease.job)
                .bind("succeeded")
                .bind(worker)
                .bind(now)
                .bind(Option::<String>::None)
                .execute(&mut *tx)
                .await?;
            tx.commit().await?;
            Ok(Ack::Applied)
        })
    }

    fn fail<'a>(&'a self, worker: &'a str, lease: Lease, f: &'a Failure, max_failures: i64) -> Call<'a, Ack> {
        Box::pin(async move {
            let mut tx = self.backend.write().await?;
            let now = B::clock(&mut *tx).await?;
            // a retryable failure waits 2^(failures − 1) s (at most 60 s) before its next claim
            let row: Option<Member> = query_as(sql::FAIL)
                .bind(lease.job)
                .bind(worker)
                .bind(f.wall_seconds)
                .bind(&f.kind)
                .bind(&f.message)
                .bind(f.retryable)
                .bind(max_failures)
                .bind(now)
                .bind(lease.epoch)
                .fetch_optional(&mut *tx)
                .await?;
            let Some(Member { key, kind, state }) = row else {
                tx.rollback().await?;
                return Ok(Ack::LeaseLost);
            };
            if state == JobState::Failed {
                let cause = format!("input {} {} failed: {}", kind.as_str(), &key[..12], f.message);
                sqlx::query(sql::BLOCK_DEPENDANTS).bind(&key).bind(cause).execute(&mut *tx).await?;
            }
            sqlx::query(sql::INSERT_EVENT)
                .bind(lease.job)
                .bind("failed")
                .bind(worker)
                .bind(now)
                .bind(&f.message)
                .execute(&mut *tx)
                .await?;
            tx.commit().await?;
            Ok(Ack::Applied)
        })
    }

    fn release<'a>(&'a self, worker: &'a str, lease: Lease, wall_seconds: f64) -> Call<'a, Ack> {
        Box::pin(async move {
            let mut tx = self.backend.write().await?;
            let now = B::clock(&mut *tx).await?;
            let n = sqlx::query(sql::RELEASE)
                .bind(lease.job)
                .bind(worker)
                .bind(wall_seconds)
                .bind(lease.epoch)
                .execute(&mut *tx)
                .await?
                .rows_affected();
            if n == 0 {
                tx.rollback().await?;
                return Ok(Ack::LeaseLost);
            }
            sqlx::query(sql::INSERT_EVENT)
                .bind(lease.job)
                .bind("released")
                .bind(worker)
                .bind(now)
                .bind(Option::<String>::None)
                .execute(&mut *tx)
                .await?;
            tx.commit().await?;
            Ok(Ack::Applied)
        })
    }

    fn expire_leases(&self, max_crashes: i64) -> Call<'_, usize> {
        Box::pin(async move {
            let mut read = self.backend.reader().acquire().await?;
            let now = B::clock(&mut read).await?;
            let horizon = now - DEAD_AFTER.as_millis() as i64;
            let expired: Option<i64> = query_scalar(sql::ANY_EXPIRED).bind(now).fetch_optional(&mut *read).await?;
            let silent: Option<String> =
                query_scalar(sql::SILENT_WORKERS).bind(horizon).fetch_optional(&mut *read).await?;
            drop(read);
            if expired.is_none() && silent.is_none() {
                return Ok(0);
            }
            let mut tx = self.backend.write().await?;
            let now = B::clock(&mut *tx).await?;
            let horizon = now - DEAD_AFTER.as_millis() as i64;
            let silent: Vec<String> = query_scalar(sql::SILENT_WORKERS).bind(horizon).fetch_all(&mut *tx).await?;
            let silent: HashSet<String> = silent.into_iter().collect();
            let rows: Vec<rows::ExpiredLease> = query_as(sql::EXPIRED_LEASES).bind(now).fetch_all(&mut *tx).await?;
            let (dead, frozen) = Self::judge_expired(&mut tx, rows, &silent).await?;
            let mut n = Self::requeue(&mut tx, &dead, max_crashes, "expired", now).await?;
            n += Self::requeue_uncharged(&mut tx, &frozen, now).await?;
            for w in &silent {
                Self::charge_expired_from(&mut tx, w, max_crashes, now).await?;
                sqlx::query(sql::UNREGISTER_WORKER).bind(w).execute(&mut *tx).await?;
            }
            tx.commit().await?;
            Ok(n)
        })
    }

    fn local_workers<'a>(&'a self, host: &'a str) -> Call<'a, Vec<WorkerInfo>> {
        Box::pin(async move { Ok(query_as(sql::LOCAL_WORKERS).bind(host).fetch_all(self.backend.reader()).await?) })
    }

    fn reclaim_workers<'a>(&'a self, workers: &'a [String], max_crashes: i64) -> Call<'a, usize> {
        Box::pin(async move {
            if workers.is_empty() {
                return Ok(0);
            }
            let mut tx = self.backend.write().await?;
            let now = B::clock(&mut *tx).await?;
            let mut jobs = Vec::new();
            for w in workers {
                let ids: Vec<i64> = query_scalar(sql::LEASED_BY).bind(w).fetch_all(&mut *tx).await?;
                jobs.extend(ids.into_iter().map(|id| rows::ExpiredLease { id, lease_owner: Some(w.clone()) }));
            }
            let n = Self::requeue(&mut tx, &jobs, max_crashes, "reclaimed", now).await?;
            for w in workers {
                Self::charge_expired_from(&mut tx, w, max_crashes, now).await?;
                sqlx::query(sql::UNREGISTER_WORKER).bind(w).execute(&mut *tx).await?;
            }
            tx.commit().await?;
            Ok(n)
        })
    }

    fn remaining<'a>(&'a self, kinds: &'a [JobKind], scope: &'a Scope) -> Call<'a, i64> {
        Box::pin(async move {
            let count = fill(sql::REMAINING, &[("kinds", &kind_list(kinds)), ("scope", &scope.sql())]);
            Ok(query_scalar(AssertSqlSafe(count)).fetch_one(self.backend.reader()).await?)
        })
    }

    fn status<'a>(&'a self, campaign: Option<&'a str>) -> Call<'a, StatusReport> {
        Box::pin(async move {
            if let Some(c) = campaign {
                self.campaign_exists(c).await?;
            }
            let filter = [("filter", Self::campaign_filter(campaign))];
            let bind = campaign.unwrap_or("");
            let now = now_ms();
            let reader = self.backend.reader();
            let rows: Vec<rows::KindStateCount> =
                query_as(AssertSqlSafe(fill(sql::STATE_COUNTS, &filter))).bind(bind).fetch_all(reader).await?;
            let recent = |since: i64| {
                query_scalar::<_, i64>(AssertSqlSafe(fill(sql::SUCCEEDED_SINCE, &filter))).bind(bind).bind(since)
            };
            let succeeded_last_hour = recent(now - 3_600_000).fetch_one(reader).await?;
            let last_10min = recent(now - 600_000).fetch_one(reader).await?;
            let active_threads: i64 = query_scalar(sql::ACTIVE_THREADS).bind(now - 120_000).fetch_one(reader).await?;
            let failures =
                query_as(AssertSqlSafe(fill(sql::FAILURE_GROUPS, &filter))).bind(bind).fetch_all(reader).await?;
            let mut report = status_report(campaign, &rows, succeeded_last_hour, last_10min, active_threads, failures);
            if let Some(c) = campaign {
                self.revision_status(c, &mut report).await?;
            }
            Ok(report)
        })
    }

    fn requeue_retryable<'a>(&'a self, campaign: Option<&'a str>) -> Call<'a, usize> {
        Box::pin(async move {
            if let Some(c) = campaign {
                self.campaign_exists(c).await?;
            }
            let update = fill(sql::REQUEUE_RETRYABLE, &[("filter", Self::campaign_filter(campaign))]);
            let n = self.update_in_ranges(&update, campaign.unwrap_or("")).await?;
            if n > 0 {
                self.repair_inputs().await?;
            }
            Ok(n)
        })
    }

    fn retry_failed<'a>(&'a self, campaign: Option<&'a str>) -> Call<'a, usize> {
        Box::pin(async move {
            if let Some(c) = campaign {
                self.campaign_exists(c).await?;
            }
            let update = fill(sql::RETRY_FAILED, &[("filter", Self::campaign_filter(campaign))]);
            let n = self.update_in_ranges(&update, campaign.unwrap_or("")).await?;
            self.repair_inputs().await?;
            Ok(n)
        })
    }

    fn cancel<'a>(&'a self, campaign: Option<&'a str>) -> Call<'a, usize> {
        Box::pin(async move {
            if let Some(c) = campaign {
                self.campaign_exists(c).await?;
            }
            retrying(|| async move {
                let mut tx = self.backend.write().await?;
                B::lock_graph(&mut tx).await?;
                match campaign {
                    Some(c) => sqlx::query(sql::CANCEL_CAMPAIGN).bind(c).execute(&mut *tx).await?,
                    None => sqlx::query(sql::CANCEL_ALL_CAMPAIGNS).execute(&mut *tx).await?,
                };
                tx.commit().await?;
                Ok(())
            })
            .await?;
            // a job is cancelled when no live (uncancelled) campaign still wants it; running ones
            // lose their lease (the worker abandons them at its next heartbeat)
            let n = self.update_in_ranges(sql::CANCEL_ORPHANS, "").await?;
            // dependants that a live campaign shares lose an input
            self.repair_inputs().await?;
            Ok(n)
        })
    }

    fn campaign_results<'a>(&'a self, campaign: &'a str) -> Call<'a, Vec<ResultRow>> {
        Box::pin(async move {
            self.require_complete(campaign).await?;
            Ok(query_as(AssertSqlSafe(sql::grid(sql::CAMPAIGN_RESULTS)))
                .bind(campaign)
                .fetch_all(self.backend.reader())
                .await?)
        })
    }

    fn checkpoint_wal(&self) -> Call<'_, ()> {
        Box::pin(async move { self.backend.fold_wal().await })
    }

    fn job_campaigns<'a>(&'a self, key: &'a str) -> Call<'a, Vec<CampaignListing>> {
        Box::pin(async move { Ok(query_as(sql::JOB_CAMPAIGNS).bind(key).fetch_all(self.backend.reader()).await?) })
    }
}
