//! [`JobStore`] on a PostgreSQL server through sqlx: one database shared by the workers of
//! every node of a cluster (SQLite must never be shared over NFS/Lustre).
//!
//! The SQL is the SQLite store's (`common.rs`), with PostgreSQL's concurrency: transactions
//! are READ COMMITTED, a claim is `UPDATE … WHERE id IN (SELECT … ORDER BY id LIMIT n FOR
//! UPDATE SKIP LOCKED) RETURNING …`, so concurrent workers never wait for each other's
//! claims and never get the same job; heartbeats, completions and releases touch only the
//! caller's rows and check `lease_owner`. Whole-graph updates (submit, retry, cancel, resume,
//! shard merge) run in short batches, each taking a transaction-scoped advisory lock, so they
//! serialise as SQLite's write lock would; a submission batch also locks the input rows it
//! reads FOR SHARE, so it serialises with `complete`/`fail` of those inputs (which take no
//! advisory lock). The schema is `migrations/postgres/` (sqlx takes an advisory lock while
//! migrating, so many array tasks may open a fresh database at once). Each process keeps at
//! most `JAMRHEO_PG_CONNECTIONS` (default 4) connections.

use super::common::*;
use super::*;
use crate::engine::graph::JobKind;
use sqlx::postgres::{PgConnectOptions, PgPoolOptions};
use sqlx::{AssertSqlSafe, PgPool, Postgres, QueryBuilder, Row, Transaction};
use std::str::FromStr;

/// The schema, embedded at build time.
pub static MIGRATOR: sqlx::migrate::Migrator = sqlx::migrate!("migrations/postgres");

/// Key of the advisory lock that serialises whole-graph updates ("jamrheo" in ASCII).
const GRAPH_LOCK: i64 = 0x006a_616d_7268_656f;

/// Connections per process unless `JAMRHEO_PG_CONNECTIONS` says otherwise (1 … 64).
pub const DEFAULT_CONNECTIONS: u32 = 4;

/// The PostgreSQL job store.
#[derive(Clone)]
pub struct PgStore {
    writer: PgPool,
    reader: PgPool,
    url: String,
}

/// The one redaction of database URLs (user information and `?password=`, percent-encoded or
/// not): see [`crate::engine::secrets`].
pub use crate::engine::secrets::redact;

impl PgStore {
    /// Connects to `url` (`postgres://user[:password]@host[:port]/database[?host=/socket/dir]`)
    /// and migrates the schema.
    pub async fn open(url: &str) -> Result<Self, StoreError> {
        let connect = |e: sqlx::Error| StoreError::Connect {
            url: redact(url),
            message: crate::engine::secrets::scrub(&e.to_string(), url),
        };
        let options = PgConnectOptions::from_str(url).map_err(connect)?;
        let connections = std::env::var("JAMRHEO_PG_CONNECTIONS")
            .ok()
            .and_then(|v| v.parse::<u32>().ok())
            .filter(|n| (1..=64).contains(n))
            .unwrap_or(DEFAULT_CONNECTIONS);
        let pool = PgPoolOptions::new()
            .max_connections(connections)
            .min_connections(0)
            .idle_timeout(Some(Duration::from_secs(60)))
            .acquire_timeout(Duration::from_secs(120))
            .connect_with(options)
            .await
            .map_err(connect)?;
        MIGRATOR.run(&pool).await?;
        Ok(Self { writer: pool.clone(), reader: pool, url: url.to_string() })
    }

    /// Closes the pool.
    pub async fn close(&self) {
        self.writer.close().await;
    }

    async fn write(&self) -> Result<Transaction<'static, Postgres>, StoreError> {
        Ok(self.writer.begin().await?)
    }

    /// Look-ups of a submission lock the rows they read (see `submit_batch`).
    const SHARE_LOCK: &'static str = " FOR SHARE";

    /// The rows of the inputs of the jobs in ids $1 ..= $2 that can still run, locked FOR
    /// SHARE in id order: an acknowledgement of one of them waits for the repair to commit.
    const LOCK_INPUTS: Option<&'static str> = Some(
        "SELECT p.id FROM jobs j JOIN job_deps d ON d.job_key = j.key JOIN jobs p ON p.key = d.dep_key \
         WHERE j.id BETWEEN $1 AND $2 AND j.state NOT IN ('succeeded', 'running') ORDER BY p.id FOR SHARE OF p",
    );

    /// No pause between batches: PostgreSQL's row locks queue waiters fairly.
    const WRITE_GAP: Duration = Duration::ZERO;

    /// Serialises whole-graph updates (held until the transaction ends).
    async fn lock_graph(tx: &mut Transaction<'static, Postgres>) -> Result<(), StoreError> {
        sqlx::query("SELECT pg_advisory_xact_lock($1)").bind(GRAPH_LOCK).execute(&mut **tx).await?;
        Ok(())
    }

    /// The claim: ready rows locked with `SKIP LOCKED`, so concurrent claimers take disjoint
    /// jobs (parameters: worker, lease end, now, n, alone). Each claim increments the lease
    /// epoch; a job backing off after a retryable failure waits for `retry_after`.
    fn claim_sql(kinds: &str, scope: &str) -> String {
        format!(
            "UPDATE jobs SET state = 'running', lease_owner = $1, lease_expires_at = $2, attempts = attempts + 1, \
               lease_epoch = lease_epoch + 1, started_at = $3 \
             WHERE id IN (SELECT id FROM jobs WHERE state = 'pending' AND deps_left = 0 AND kind IN ({kinds}) \
                            AND (retry_after IS NULL OR retry_after <= $3) AND (NOT isolate OR $5){scope} \
                          ORDER BY id LIMIT $4 FOR UPDATE SKIP LOCKED) \
             RETURNING id, key, kind, seed, dphi, gamma, omega, parameters, attempts, lease_epoch, isolate"
        )
    }

    /// The store's clock for lease times: the server's (`clock_timestamp()`, ms), so the
    /// clients' clocks never decide a lease, however skewed.
    async fn clock<'e, E: sqlx::Executor<'e, Database = Postgres>>(on: E) -> Result<i64, StoreError> {
        Ok(sqlx::query_scalar::<_, i64>("SELECT CAST(floor(extract(epoch FROM clock_timestamp()) * 1000) AS BIGINT)")
            .fetch_one(on)
            .await?)
    }

    /// No WAL to fold on a server.
    async fn fold_wal(&self) -> Result<(), StoreError> {
        Ok(())
    }

    fn describe(&self) -> String {
        redact(&self.url)
    }

    /// Records a submitted Slurm job (one per array chunk).
    pub async fn record_slurm_job(
        &self,
        campaign: &str,
        slurm_job_id: &str,
        array_spec: &str,
        script: &str,
    ) -> Result<(), StoreError> {
        sqlx::query("INSERT INTO slurm_jobs (campaign, slurm_job_id, array_spec, script, submitted_at) VALUES ($1, $2, $3, $4, $5)")
            .bind(campaign)
            .bind(slurm_job_id)
            .bind(array_spec)
            .bind(script)
            .bind(now_ms())
            .execute(&self.writer)
            .await?;
        Ok(())
    }

    /// Recorded Slurm jobs of a campaign as (slurm job id, array spec), oldest first.
    pub async fn slurm_jobs(&self, campaign: &str) -> Result<Vec<(String, String)>, StoreError> {
        let rows = sqlx::query("SELECT slurm_job_id, array_spec FROM slurm_jobs WHERE campaign = $1 ORDER BY id")
            .bind(campaign)
            .fetch_all(&self.reader)
            .await?;
        Ok(rows.iter().map(|r| (r.get(0), r.get(1))).collect())
    }
}

shared_store!(PgStore, Postgres);

shared_reads!(PgStore);
