//! What a database backend gives the store: its pools and its dialect differences. Every
//! operation of the store is written once, over any [`Backend`] ([`super::SqlStore`]);
//! [`super::sqlite::SqliteBackend`] and [`super::postgres::PgBackend`] are the two there are.

use super::{SlurmJob, StoreError};
use sqlx::{Database, Decode, Encode, Pool, Transaction, Type};
use std::future::Future;
use std::time::Duration;

/// A database backend of the job store: the pools, and what its dialect does differently.
///
/// The contract a backend meets, on which the shared operations rely:
///
/// - Every statement of `store/sql/` runs on it unchanged (`$N` parameters, `RETURNING`,
///   `ON CONFLICT`, recursive CTEs, `CAST(… AS BIGINT)`), and its type mapping decodes what
///   they return as the Rust types the shared code reads (the `where` clause of the generic
///   impls in `shared.rs` lists the sqlx bounds they need).
/// - [`Backend::write`] begins a transaction in which a read followed by a write never fails
///   to get its lock (SQLite: `BEGIN IMMEDIATE`); acknowledgements (complete, fail, release,
///   heartbeat) run in such a transaction and check the lease owner and epoch themselves.
/// - [`Backend::lock_graph`], taken first in every transaction of a whole-graph update
///   (submit, retry, cancel, resume, shard merge), serialises those updates with each other.
/// - [`Backend::SHARE_LOCK`] and [`Backend::LOCK_INPUTS`] make the look-ups of a submission
///   batch and of the input-count repair serialise with the acknowledgements of the inputs
///   they read, where `write()` alone does not (PostgreSQL's READ COMMITTED).
/// - [`Backend::claim`] hands each ready job to one claimer only, incrementing its lease epoch.
/// - [`Backend::clock`] is the one clock of lease times, whatever the clients' clocks say.
/// - [`Backend::WRITE_GAP`] is long enough for a waiting worker's write to get in between two
///   batches of a whole-graph update.
pub trait Backend: Clone + Send + Sync + 'static {
    /// The sqlx database.
    type Db: Database;

    /// Look-ups of a submission batch end with this (a locking clause, or nothing).
    const SHARE_LOCK: &'static str;

    /// What the input-count repair of the jobs in ids $1 ..= $2 locks before it counts, if
    /// anything: the rows of their inputs, so that no acknowledgement of one interleaves.
    const LOCK_INPUTS: Option<&'static str>;

    /// The pause between two transactions of a batched whole-graph update.
    const WRITE_GAP: Duration;

    /// The pool that writes.
    fn writer(&self) -> &Pool<Self::Db>;

    /// The pool that reads (the writer's own where the backend has one pool).
    fn reader(&self) -> &Pool<Self::Db>;

    /// Begins a write transaction.
    fn write(&self) -> impl Future<Output = Result<Transaction<'static, Self::Db>, StoreError>> + Send;

    /// Serialises whole-graph updates (held until `tx` ends).
    fn lock_graph(tx: &mut Transaction<'static, Self::Db>) -> impl Future<Output = Result<(), StoreError>> + Send;

    /// The claim statement for the quoted kind literals `kinds` and the scope condition
    /// `scope` ([`super::Scope::sql`]): parameters worker ($1), lease end ($2), now ($3), n
    /// ($4), alone ($5); returns id, key, kind, seed, dphi, gamma, omega, parameters,
    /// attempts, lease_epoch, isolate of each job claimed.
    fn claim(kinds: &str, scope: &str) -> String;

    /// The store's clock for lease times, in ms since the Unix epoch, read on `on` (the
    /// connection of the transaction or read that uses it).
    fn clock(on: &mut <Self::Db as Database>::Connection) -> impl Future<Output = Result<i64, StoreError>> + Send;

    /// Folds a write-ahead log back into the database where there is one (passive: never
    /// blocks readers or writers).
    fn fold_wal(&self) -> impl Future<Output = Result<(), StoreError>> + Send;

    /// The database for messages (a path, or a URL without its password).
    fn describe(&self) -> String;

    /// Checks that the database's files are still the ones this process opened (an SQLite
    /// file and its WAL; nothing to check on a server). Called before every heartbeat.
    fn check_files(&self) -> Result<(), StoreError> {
        Ok(())
    }

    /// Closes the pools.
    fn close(&self) -> impl Future<Output = ()> + Send;

    /// Writes a consistent copy of the database to the new file `to`, where the backend can
    /// (SQLite); an error saying how to back it up otherwise.
    fn backup(&self, to: &std::path::Path) -> impl Future<Output = Result<(), StoreError>> + Send;

    /// Records a submitted Slurm job of `campaign` (one per array chunk), where the backend
    /// can (PostgreSQL: Slurm arrays need a shared server).
    fn record_slurm_job(
        &self,
        campaign: &str,
        slurm_job_id: &str,
        array_spec: &str,
        script: &str,
    ) -> impl Future<Output = Result<(), StoreError>> + Send;

    /// The recorded Slurm jobs of `campaign`, oldest first (none where there are none).
    fn slurm_jobs(&self, campaign: &str) -> impl Future<Output = Result<Vec<SlurmJob>, StoreError>> + Send;
}

/// A Rust type stored in a column of `DB`: bound as a parameter, and read back (a shorthand
/// for the bounds of the shared operations).
pub trait Field<DB: Database>: Type<DB> + for<'q> Encode<'q, DB> + for<'r> Decode<'r, DB> {}

impl<DB: Database, T> Field<DB> for T where T: Type<DB> + for<'q> Encode<'q, DB> + for<'r> Decode<'r, DB> {}

/// The rows a statement changed (sqlx has it on each database's result type, not in a trait).
pub trait RowsAffected {
    /// Rows inserted, updated or deleted.
    fn rows_affected(&self) -> u64;
}

impl RowsAffected for sqlx::sqlite::SqliteQueryResult {
    fn rows_affected(&self) -> u64 {
        sqlx::sqlite::SqliteQueryResult::rows_affected(self)
    }
}

impl RowsAffected for sqlx::postgres::PgQueryResult {
    fn rows_affected(&self) -> u64 {
        sqlx::postgres::PgQueryResult::rows_affected(self)
    }
}
