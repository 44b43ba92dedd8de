//! The batch engine: declare a sweep, let it run for days, kill it, resume it, never lose or
//! double-count a sample. Data flows campaign file → [`campaign`] (parse, validate) →
//! [`graph`] (jobs with content keys) → [`store`] (SQLite job graph, leases, results) →
//! [`worker`] (claims, kernel threads, heartbeats) → per-job HDF5 results and [`checkpoint`]s
//! (atomic, checksummed) beside the database. See docs/engine.md.

pub mod campaign;
pub mod checkpoint;
pub mod graph;
pub mod store;
pub mod worker;
