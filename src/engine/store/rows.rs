//! The rows the store's statements return, by the names their columns have in `sql/` (what
//! the public types of the store do not already are: the shapes only the shared operations
//! read), and the column types that read a stored value back as its Rust one.

use super::super::graph::JobKind;
use super::{JobState, JobSummary};
use crate::protocol::{Axis, GridPoint};
use sqlx::error::BoxDynError;
use sqlx::{ColumnIndex, Database, Decode, FromRow, Row, Type, ValueRef};

/// A job's grid point as stored: one nullable column per axis, named [`Axis::field`]
/// (`#[sqlx(flatten)]` in the rows that hold one).
impl<'r, R: Row> FromRow<'r, R> for GridPoint
where
    &'static str: ColumnIndex<R>,
    Option<f64>: Decode<'r, R::Database> + Type<R::Database>,
{
    fn from_row(row: &'r R) -> Result<Self, sqlx::Error> {
        let mut p = GridPoint::default();
        for a in Axis::ALL {
            *p.get_mut(a) = row.try_get(a.field())?;
        }
        Ok(p)
    }
}

/// The grid's columns of table alias `table` (`j.dphi, j.omega, j.gamma`), in [`Axis::ALL`]'s
/// order: what a statement's `{grid}` marker becomes.
pub(crate) fn grid_columns(table: &str) -> String {
    Axis::ALL.map(|a| format!("{table}{}", a.field())).join(", ")
}

/// A seed as stored: the bits of the `u64` in a signed 64-bit column.
pub struct Seed(i64);

impl From<Seed> for u64 {
    fn from(s: Seed) -> u64 {
        s.0 as u64
    }
}

impl<DB: Database> Type<DB> for Seed
where
    i64: Type<DB>,
{
    fn type_info() -> DB::TypeInfo {
        <i64 as Type<DB>>::type_info()
    }
    fn compatible(ty: &DB::TypeInfo) -> bool {
        <i64 as Type<DB>>::compatible(ty)
    }
}

impl<'r, DB: Database> Decode<'r, DB> for Seed
where
    i64: Decode<'r, DB>,
{
    fn decode(value: <DB as Database>::ValueRef<'r>) -> Result<Self, BoxDynError> {
        Ok(Seed(<i64 as Decode<DB>>::decode(value)?))
    }
}

/// A scalar result as stored: SQLite stores NaN as NULL (it has no NaN), so NULL is NaN.
pub struct Scalar(f64);

impl From<Scalar> for f64 {
    fn from(s: Scalar) -> f64 {
        s.0
    }
}

impl<DB: Database> Type<DB> for Scalar
where
    f64: Type<DB>,
{
    fn type_info() -> DB::TypeInfo {
        <f64 as Type<DB>>::type_info()
    }
    fn compatible(ty: &DB::TypeInfo) -> bool {
        <f64 as Type<DB>>::compatible(ty)
    }
}

impl<'r, DB: Database> Decode<'r, DB> for Scalar
where
    f64: Decode<'r, DB>,
{
    fn decode(value: <DB as Database>::ValueRef<'r>) -> Result<Self, BoxDynError> {
        if value.is_null() {
            return Ok(Scalar(f64::NAN));
        }
        Ok(Scalar(<f64 as Decode<DB>>::decode(value)?))
    }
}

/// A job's key, kind and state (the look-ups of a submission, a campaign's members, a failed
/// attempt).
#[derive(Clone, Debug, sqlx::FromRow)]
pub(crate) struct Member {
    pub key: String,
    pub kind: JobKind,
    pub state: JobState,
}

/// A job a requeue or a charge changed: id, key and its new state.
#[derive(sqlx::FromRow)]
pub(crate) struct Requeued {
    pub id: i64,
    pub key: String,
    pub state: JobState,
}

/// A running job whose lease expired, and its holder.
#[derive(sqlx::FromRow)]
pub(crate) struct ExpiredLease {
    pub id: i64,
    pub lease_owner: Option<String>,
}

/// A campaign's current revision and its count of revisions.
#[derive(sqlx::FromRow)]
pub(crate) struct RevisionCount {
    pub revision: i64,
    pub revisions: i64,
}

/// Jobs in a state.
#[derive(sqlx::FromRow)]
pub(crate) struct StateCount {
    pub state: JobState,
    pub jobs: i64,
}

/// Jobs of a kind in a state, and their wall time summed (s).
#[derive(sqlx::FromRow)]
pub(crate) struct KindStateCount {
    pub kind: String,
    pub state: JobState,
    pub jobs: i64,
    pub wall_seconds: f64,
}

/// A scalar result of the job with id `job_id`.
#[derive(sqlx::FromRow)]
pub(crate) struct JobScalar {
    pub job_id: i64,
    pub name: String,
    #[sqlx(try_from = "Scalar")]
    pub value: f64,
}

/// An input edge: job `job_key` reads `input_key`.
#[derive(sqlx::FromRow)]
pub(crate) struct InputEdge {
    pub job_key: String,
    pub input_key: String,
}

/// Job `job_key` is listed by campaign `campaign` (a name).
#[derive(sqlx::FromRow)]
pub(crate) struct Membership {
    pub job_key: String,
    pub campaign: String,
}

/// A campaign's current revision as the submission reads it.
#[derive(sqlx::FromRow)]
pub(crate) struct RevisionRow {
    pub id: i64,
    pub revision: i64,
    pub definition: String,
    /// Non-zero when cancelled.
    pub cancelled: i64,
    /// Non-zero when the revision's submission did not finish.
    pub incomplete: i64,
    /// Its kind of change (new, extension, replacement, unchanged).
    pub change: String,
}

/// A campaign as its upsert leaves it.
#[derive(sqlx::FromRow)]
pub(crate) struct UpsertedCampaign {
    pub id: i64,
    pub revision: i64,
    pub definition: String,
}

/// A job with its id (to attach scalars by), as a campaign's query returns it.
#[derive(sqlx::FromRow)]
pub(crate) struct WithId<T> {
    pub id: i64,
    #[sqlx(flatten)]
    pub row: T,
}

/// A job summary with the provenance its CPU time is read from.
#[derive(sqlx::FromRow)]
pub(crate) struct SummaryRow {
    #[sqlx(flatten)]
    pub summary: JobSummary,
    pub provenance: Option<String>,
}
