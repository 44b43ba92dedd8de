//! The batch engine: declare a sweep, let it run for days, kill it, resume it, never lose or
//! double-count a sample. Data flows campaign file → [`campaign`] (parse, validate) →
//! [`graph`] (jobs with content keys) → [`store`] (SQLite job graph, leases, results) →
//! [`worker`] (claims, kernel threads, heartbeats) → per-job HDF5 results and checkpoints
//! ([`crate::io::checkpoint`]: atomic, checksummed) beside the database. [`slurm`] renders
//! job arrays of workers for many nodes (PostgreSQL store); [`shard`] splits pending work into
//! self-contained SQLite shards and merges their results back; [`plan`] prices a campaign before
//! it is submitted; [`secrets`] hides the passwords of database URLs; [`verify`] checks the
//! recorded result files; [`host`] probes this host's identity and reads the environmental
//! faults of a job's errors.
//! See docs/engine.md and docs/CLUSTER.md.

pub mod campaign;
pub mod cost;
pub mod graph;
pub mod host;
pub mod plan;
pub mod retry;
pub mod revision;
pub mod secrets;
pub mod shard;
pub mod slurm;
pub mod store;
pub mod verify;
pub mod worker;
