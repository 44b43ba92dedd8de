//! The PostgreSQL backend: one database shared by the workers of every node of a cluster
//! (SQLite must never be shared over NFS/Lustre), through sqlx.
//!
//! The statements are the SQLite store's (`sql/`), with PostgreSQL's concurrency
//! (`sql/postgres/`): transactions are READ COMMITTED, a claim is `UPDATE … WHERE id IN
//! (SELECT … ORDER BY id LIMIT n FOR UPDATE SKIP LOCKED) RETURNING …`, so concurrent workers
//! never wait for each other's claims and never get the same job; heartbeats, completions and
//! releases touch only the caller's rows and check `lease_owner`. Whole-graph updates
//! (submit, retry, cancel, resume, shard merge) run in short batches, each taking a
//! transaction-scoped advisory lock, so they serialise as SQLite's write lock would; a
//! submission batch also locks the input rows it reads FOR SHARE, so it serialises with
//! `complete`/`fail` of those inputs (which take no advisory lock). The schema is
//! `migrations/postgres/` (sqlx takes an advisory lock while migrating, so many array tasks
//! may open a fresh database at once). Each process keeps at most `JAMRHEO_PG_CONNECTIONS`
//! (default 4) connections.

use super::backend::{Backend, CopyRows};
use super::shared::SqlStore;
use super::*;
use sqlx::postgres::{PgConnectOptions, PgPoolOptions};
use sqlx::{PgConnection, PgPool, Pool, Postgres, Transaction};
use std::str::FromStr;

/// The claim (see [`Backend::claim`]): ready rows locked with `SKIP LOCKED`, so concurrent
/// claimers take disjoint jobs.
pub(crate) const CLAIM: &str = include_str!("sql/postgres/claim.sql");

/// Takes the advisory lock $1 until the transaction ends.
const LOCK_GRAPH: &str = include_str!("sql/postgres/lock_graph.sql");

/// The server's clock (`clock_timestamp()`) in ms since the Unix epoch.
const CLOCK: &str = include_str!("sql/postgres/clock.sql");

/// The rows of the inputs of the jobs in ids $1 ..= $2 that can still run, locked FOR SHARE
/// in id order.
const LOCK_INPUTS: &str = include_str!("sql/postgres/lock_inputs.sql");

/// Records a submitted Slurm job: campaign $1, Slurm job id $2, array spec $3, script $4, time $5.
const RECORD_SLURM_JOB: &str = include_str!("sql/postgres/record_slurm_job.sql");

/// The recorded Slurm jobs of campaign $1 as (Slurm job id, array spec), oldest first.
const SLURM_JOBS: &str = include_str!("sql/postgres/slurm_jobs.sql");

/// The names of the tables of the database's current schema.
const TABLES: &str = include_str!("sql/postgres/tables.sql");

/// How long one connection attempt (or one wait for a pooled connection) may take: a server
/// that is down or a wrong port is said within seconds, and every store call is bounded by
/// its caller's retry budget rather than by the pool.
pub const CONNECT_TIMEOUT: Duration = Duration::from_secs(5);

/// The schema, embedded at build time.
pub static MIGRATOR: sqlx::migrate::Migrator = sqlx::migrate!("migrations/postgres");

/// Key of the advisory lock that serialises whole-graph updates ("jamrheo" in ASCII).
const GRAPH_LOCK: i64 = 0x006a_616d_7268_656f;

/// Connections per process unless `JAMRHEO_PG_CONNECTIONS` says otherwise (1 … 64).
pub const DEFAULT_CONNECTIONS: u32 = 4;

/// The PostgreSQL backend: one pool (it both writes and reads) and the server's URL.
#[derive(Clone)]
pub struct PgBackend {
    pool: PgPool,
    url: String,
}

/// The PostgreSQL job store.
pub type PgStore = SqlStore<PgBackend>;

/// The one redaction of database URLs (user information and `?password=`, percent-encoded or
/// not): see [`crate::engine::secrets`].
pub use crate::engine::secrets::redact;

impl PgStore {
    /// Connects to `url` (`postgres://user[:password]@host[:port]/database[?host=/socket/dir]`)
    /// and migrates the schema; a database holding other tables than jamrheo's is refused,
    /// unchanged.
    pub async fn open(url: &str) -> Result<Self, StoreError> {
        let store = Self::connect(url).await?;
        if let Contents::Foreign(what) = store.contents().await? {
            store.close().await;
            return Err(StoreError::Foreign { path: redact(url), what });
        }
        MIGRATOR.run(&store.backend.pool).await?;
        Ok(store)
    }

    /// Connects to `url` without creating or migrating anything: the database must have this
    /// build's schema.
    pub async fn open_read_only(url: &str) -> Result<Self, StoreError> {
        let store = Self::connect(url).await?;
        let checked = async {
            match store.contents().await? {
                Contents::Jamrheo => {}
                Contents::Empty => {
                    return Err(StoreError::Foreign { path: redact(url), what: "an empty database".into() })
                }
                Contents::Foreign(what) => return Err(StoreError::Foreign { path: redact(url), what }),
            }
            let applied: i64 =
                sqlx::query_scalar(super::sql::APPLIED_MIGRATIONS).fetch_one(&store.backend.pool).await?;
            let latest = MIGRATOR.iter().map(|m| m.version).max().unwrap_or(0);
            check_schema(&redact(url), applied, latest)
        };
        if let Err(e) = checked.await {
            store.close().await;
            return Err(e);
        }
        Ok(store)
    }

    /// What the database holds, by the tables of its current schema.
    async fn contents(&self) -> Result<Contents, StoreError> {
        let tables: Vec<String> = sqlx::query_scalar(TABLES).fetch_all(&self.backend.pool).await?;
        Ok(Contents::of(&tables))
    }

    /// The pool on `url`, after one direct connection attempt bounded by [`CONNECT_TIMEOUT`]
    /// (so "connection refused" or a wrong password is said at once, as such).
    async fn connect(url: &str) -> Result<Self, StoreError> {
        use sqlx::ConnectOptions;
        let connect = |message: String| StoreError::Connect {
            url: redact(url),
            message: crate::engine::secrets::scrub(&message, url),
        };
        let options = PgConnectOptions::from_str(url).map_err(|e| connect(e.to_string()))?;
        match tokio::time::timeout(CONNECT_TIMEOUT, options.connect()).await {
            Ok(Ok(c)) => {
                let _ = sqlx::Connection::close(c).await;
            }
            Ok(Err(e)) => return Err(connect(e.to_string())),
            Err(_) => return Err(connect(format!("no answer within {} s", CONNECT_TIMEOUT.as_secs()))),
        }
        let connections = std::env::var("JAMRHEO_PG_CONNECTIONS")
            .ok()
            .and_then(|v| v.parse::<u32>().ok())
            .filter(|n| (1..=64).contains(n))
            .unwrap_or(DEFAULT_CONNECTIONS);
        let pool = PgPoolOptions::new()
            .max_connections(connections)
            .min_connections(0)
            .idle_timeout(Some(Duration::from_secs(60)))
            .acquire_timeout(CONNECT_TIMEOUT)
            .connect_lazy_with(options);
        Ok(SqlStore::new(PgBackend { pool, url: url.to_string() }))
    }
}

impl Backend for PgBackend {
    type Db = Postgres;

    /// Look-ups of a submission lock the rows they read (see `submit_batch`).
    const SHARE_LOCK: &'static str = " FOR SHARE";

    /// The rows of the inputs, locked FOR SHARE in id order: an acknowledgement of one of them
    /// waits for the repair to commit.
    const LOCK_INPUTS: Option<&'static str> = Some(LOCK_INPUTS);

    /// No pause between batches: PostgreSQL's row locks queue waiters fairly.
    const WRITE_GAP: Duration = Duration::ZERO;

    /// New jobs, their memberships and input edges are loaded by `COPY … FROM STDIN`: a
    /// submission of 10⁵ jobs is mostly index maintenance then, not statements to parse.
    const BULK_LOAD: bool = true;

    fn writer(&self) -> &Pool<Postgres> {
        &self.pool
    }

    fn reader(&self) -> &Pool<Postgres> {
        &self.pool
    }

    /// A READ COMMITTED transaction (the server's default).
    async fn write(&self) -> Result<Transaction<'static, Postgres>, StoreError> {
        Ok(self.pool.begin().await?)
    }

    /// The transaction-scoped advisory lock [`GRAPH_LOCK`].
    async fn lock_graph(tx: &mut Transaction<'static, Postgres>) -> Result<(), StoreError> {
        sqlx::query(LOCK_GRAPH).bind(GRAPH_LOCK).execute(&mut **tx).await?;
        Ok(())
    }

    async fn bulk_load(
        tx: &mut Transaction<'static, Postgres>,
        target: &str,
        rows: CopyRows,
    ) -> Result<(), StoreError> {
        if rows.is_empty() {
            return Ok(());
        }
        let mut copy = tx.copy_in_raw(&format!("COPY {target} FROM STDIN")).await?;
        copy.send(rows.into_bytes()).await?;
        copy.finish().await?;
        Ok(())
    }

    fn claim(kinds: &str, scope: &str) -> String {
        super::sql::grid(&super::sql::fill(CLAIM, &[("kinds", kinds), ("scope", scope)]))
    }

    /// The server's clock, so the clients' clocks never decide a lease, however skewed.
    async fn clock(on: &mut PgConnection) -> Result<i64, StoreError> {
        Ok(sqlx::query_scalar::<_, i64>(CLOCK).fetch_one(on).await?)
    }

    /// No WAL to fold on a server.
    async fn fold_wal(&self) -> Result<(), StoreError> {
        Ok(())
    }

    fn describe(&self) -> String {
        redact(&self.url)
    }

    async fn backup(&self, _: &std::path::Path) -> Result<(), StoreError> {
        Err(StoreError::Invalid(
            "a PostgreSQL database is backed up with the server's tools (pg_dump -Fc DB > FILE; \
             restore with pg_restore), see docs/engine.md"
                .into(),
        ))
    }

    async fn record_slurm_job(
        &self,
        campaign: &str,
        slurm_job_id: &str,
        array_spec: &str,
        script: &str,
    ) -> Result<(), StoreError> {
        sqlx::query(RECORD_SLURM_JOB)
            .bind(campaign)
            .bind(slurm_job_id)
            .bind(array_spec)
            .bind(script)
            .bind(now_ms())
            .execute(&self.pool)
            .await?;
        Ok(())
    }

    async fn slurm_jobs(&self, campaign: &str) -> Result<Vec<SlurmJob>, StoreError> {
        Ok(sqlx::query_as(SLURM_JOBS).bind(campaign).fetch_all(&self.pool).await?)
    }

    async fn close(&self) {
        self.pool.close().await;
    }
}
