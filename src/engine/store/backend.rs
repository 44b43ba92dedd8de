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

    /// Whether [`Backend::bulk_load`] loads rows; where it does not, new rows are inserted by
    /// statements of a few thousand rows each.
    const BULK_LOAD: bool = false;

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

    /// Loads `rows` into `target` (`table (column, …)`) in one bulk transfer (PostgreSQL's
    /// `COPY … FROM STDIN`), where [`Backend::BULK_LOAD`] says the backend has one. Only rows
    /// known to be new: a bulk load has no `ON CONFLICT`, and a duplicate fails the transaction.
    fn bulk_load(
        tx: &mut Transaction<'static, Self::Db>,
        target: &str,
        rows: CopyRows,
    ) -> impl Future<Output = Result<(), StoreError>> + Send {
        let _ = (tx, rows);
        let message = format!("this store has no bulk load (into {target})");
        async move { Err(StoreError::Invalid(message)) }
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

/// Rows in PostgreSQL's `COPY` text format: cells separated by tabs, rows ended by newlines,
/// `\N` for NULL, and a backslash, tab, newline or carriage return inside a text escaped as
/// `\\`, `\t`, `\n`, `\r`. Numbers are written exactly: an `f64` in the shortest form that
/// reads back to the same bits.
#[derive(Debug, Default)]
pub struct CopyRows {
    text: String,
    /// Whether the current row has a cell yet.
    open: bool,
    rows: usize,
}

impl CopyRows {
    fn cell(&mut self) -> &mut String {
        if self.open {
            self.text.push('\t');
        }
        self.open = true;
        &mut self.text
    }

    /// A text cell.
    pub fn text(&mut self, value: &str) -> &mut Self {
        let out = self.cell();
        for c in value.chars() {
            match c {
                '\\' => out.push_str("\\\\"),
                '\t' => out.push_str("\\t"),
                '\n' => out.push_str("\\n"),
                '\r' => out.push_str("\\r"),
                c => out.push(c),
            }
        }
        self
    }

    /// An integer cell.
    pub fn int(&mut self, value: i64) -> &mut Self {
        use std::fmt::Write;
        let _ = write!(self.cell(), "{value}");
        self
    }

    /// A text cell, or NULL.
    pub fn text_or_null(&mut self, value: Option<&str>) -> &mut Self {
        match value {
            Some(v) => self.text(v),
            None => self.null(),
        }
    }

    /// A floating-point cell (`NaN`, `Infinity` and `-Infinity` as PostgreSQL reads them), or NULL.
    pub fn real_or_null(&mut self, value: Option<f64>) -> &mut Self {
        use std::fmt::Write;
        match value {
            Some(v) if v.is_nan() => self.text("NaN"),
            Some(v) if v.is_infinite() => self.text(if v > 0.0 { "Infinity" } else { "-Infinity" }),
            Some(v) => {
                let _ = write!(self.cell(), "{v:e}");
                self
            }
            None => self.null(),
        }
    }

    /// A NULL cell.
    pub fn null(&mut self) -> &mut Self {
        self.cell().push_str("\\N");
        self
    }

    /// Ends the current row.
    pub fn end_row(&mut self) {
        self.text.push('\n');
        self.open = false;
        self.rows += 1;
    }

    /// The rows written so far.
    pub fn len(&self) -> usize {
        self.rows
    }

    /// Whether no row was written.
    pub fn is_empty(&self) -> bool {
        self.rows == 0
    }

    /// The text to send.
    pub fn into_bytes(self) -> Vec<u8> {
        self.text.into_bytes()
    }
}

#[cfg(test)]
mod tests {
    use super::CopyRows;

    #[test]
    fn copy_rows_escape_text_mark_nulls_and_write_floats_exactly() {
        let mut rows = CopyRows::default();
        rows.text("a\\b\tc\nd\re").int(-7).null().real_or_null(Some(0.1 + 0.2)).end_row();
        rows.real_or_null(Some(f64::NAN)).real_or_null(Some(f64::NEG_INFINITY)).real_or_null(None).end_row();
        assert_eq!(rows.len(), 2);
        let text = String::from_utf8(rows.into_bytes()).unwrap();
        assert_eq!(text, "a\\\\b\\tc\\nd\\re\t-7\t\\N\t3.0000000000000004e-1\nNaN\t-Infinity\t\\N\n");
        let back: f64 = "3.0000000000000004e-1".parse().unwrap();
        assert_eq!(back.to_bits(), (0.1f64 + 0.2).to_bits());
    }
}
