//! The one retry policy of a worker's store calls: bounded exponential back-off with jitter
//! over errors classified as transient — SQLite BUSY/LOCKED, a lost PostgreSQL connection,
//! serialization failures (40001) and deadlocks (40P01), pool time-outs. Constraint, schema
//! and decoding errors are not retried: they would fail again.
//!
//! Test hook: `JAMRHEO_TEST_STORE_FAULT_RATE` (0 … 1) and `JAMRHEO_TEST_STORE_FAULT_SEED`
//! (u64) make each attempt fail, before it reaches the store, as a transient error with that
//! probability, drawn from a seeded counter-based generator (the same seed gives the same
//! sequence of draws). The chaos tests drive the store's failures through it.

use super::store::StoreError;
use std::future::Future;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::OnceLock;
use std::time::{Duration, Instant};

/// Test-only: probability (0 … 1) that a store call attempt fails transiently.
pub const FAULT_RATE_ENV: &str = "JAMRHEO_TEST_STORE_FAULT_RATE";
/// Test-only: seed of the injected store faults.
pub const FAULT_SEED_ENV: &str = "JAMRHEO_TEST_STORE_FAULT_SEED";

/// How a store call is retried.
#[derive(Clone, Copy, Debug)]
pub struct RetryPolicy {
    /// Delay before the first retry (doubled after each, with jitter in [½, 1] of it).
    pub first: Duration,
    /// Largest delay between two attempts.
    pub max_delay: Duration,
    /// No new attempt starts after this much time since the first.
    pub budget: Duration,
}

impl RetryPolicy {
    /// 20 ms doubling to at most 1 s, for `budget`.
    pub fn within(budget: Duration) -> Self {
        Self { first: Duration::from_millis(20), max_delay: Duration::from_secs(1), budget }
    }
}

/// Whether `e` may go away on a retry.
pub fn transient(e: &StoreError) -> bool {
    match e {
        StoreError::Sqlx(e) => match e {
            sqlx::Error::Database(db) => {
                let code = db.code().map(|c| c.into_owned()).unwrap_or_default();
                transient_code(&code) || db.message().contains("database is locked")
            }
            sqlx::Error::Io(_)
            | sqlx::Error::PoolTimedOut
            | sqlx::Error::Protocol(_)
            | sqlx::Error::Tls(_)
            | sqlx::Error::WorkerCrashed => true,
            _ => false,
        },
        StoreError::Connect { .. } | StoreError::Stalled { .. } => true,
        _ => false,
    }
}

/// PostgreSQL SQLSTATEs (serialization failure, deadlock, connection exceptions, server
/// shutting down, too many connections) and SQLite result codes (BUSY, LOCKED and their
/// extended codes) that a retry may clear.
pub fn transient_code(code: &str) -> bool {
    match code {
        "40001" | "40P01" | "53300" | "57P01" | "57P02" | "57P03" => true,
        c if c.len() == 5 && c.starts_with("08") => true,
        c => c.parse::<i64>().map(|n| matches!(n & 0xff, 5 | 6)).unwrap_or(false),
    }
}

struct Faults {
    rate: f64,
    seed: u64,
    draws: AtomicU64,
}

fn faults() -> Option<&'static Faults> {
    static FAULTS: OnceLock<Option<Faults>> = OnceLock::new();
    FAULTS
        .get_or_init(|| {
            let rate: f64 = std::env::var(FAULT_RATE_ENV).ok()?.trim().parse().ok()?;
            let seed = std::env::var(FAULT_SEED_ENV).ok().and_then(|s| s.trim().parse().ok()).unwrap_or(0);
            (rate > 0.0).then(|| Faults { rate: rate.min(1.0), seed, draws: AtomicU64::new(0) })
        })
        .as_ref()
}

/// SplitMix64: the `n`-th draw of stream `seed`, uniform in [0, 1).
fn uniform(seed: u64, n: u64) -> f64 {
    let mut z = seed.wrapping_add(n.wrapping_add(1).wrapping_mul(0x9E37_79B9_7F4A_7C15));
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^= z >> 31;
    (z >> 11) as f64 / (1u64 << 53) as f64
}

/// An injected fault for this attempt, if the test hook draws one.
fn injected() -> Option<StoreError> {
    let f = faults()?;
    let n = f.draws.fetch_add(1, Ordering::Relaxed);
    (uniform(f.seed, n) < f.rate).then(|| {
        StoreError::Sqlx(sqlx::Error::Io(std::io::Error::new(
            std::io::ErrorKind::ConnectionReset,
            format!("store fault injected by {FAULT_RATE_ENV}"),
        )))
    })
}

/// Runs `op` until it succeeds, fails with a non-transient error, or the budget is spent (then
/// the last error is returned). Each attempt is bounded by what is left of the budget (at
/// least one first delay), so no call outlasts its budget by more than that, whatever the
/// store does (a stalled server, a lock held elsewhere).
pub async fn retry<T, F, Fut>(policy: &RetryPolicy, op: F) -> Result<T, StoreError>
where
    F: FnMut() -> Fut,
    Fut: Future<Output = Result<T, StoreError>>,
{
    retry_noting(policy, Duration::MAX, |_| {}, op).await
}

/// [`retry`], calling `note` with the error of the first transient failure that comes `quiet`
/// or later after the first attempt began (to say once what the caller is waiting for, and
/// not for a blip that the next attempt clears).
pub async fn retry_noting<T, F, Fut, N>(
    policy: &RetryPolicy,
    quiet: Duration,
    note: N,
    mut op: F,
) -> Result<T, StoreError>
where
    F: FnMut() -> Fut,
    Fut: Future<Output = Result<T, StoreError>>,
    N: FnOnce(&StoreError),
{
    static JITTER: AtomicU64 = AtomicU64::new(0);
    let t0 = Instant::now();
    let mut delay = policy.first;
    let mut note = Some(note);
    loop {
        let left = policy.budget.saturating_sub(t0.elapsed()).max(policy.first);
        let result = match injected() {
            Some(e) => Err(e),
            None => match tokio::time::timeout(left, op()).await {
                Ok(r) => r,
                Err(_) => Err(StoreError::Stalled { seconds: policy.budget.as_secs_f64() }),
            },
        };
        match result {
            Ok(v) => return Ok(v),
            Err(e) if transient(&e) && t0.elapsed() + delay < policy.budget => {
                if t0.elapsed() >= quiet {
                    if let Some(n) = note.take() {
                        n(&e);
                    }
                }
                let jitter = 0.5 + 0.5 * uniform(0x6a61_6d72, JITTER.fetch_add(1, Ordering::Relaxed));
                tokio::time::sleep(delay.mul_f64(jitter)).await;
                delay = (delay * 2).min(policy.max_delay);
            }
            Err(e) => return Err(e),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn busy_locked_and_lost_connections_are_transient_constraints_are_not() {
        for c in ["5", "6", "517", "262", "40001", "40P01", "08006", "57P01"] {
            assert!(transient_code(c), "{c}");
        }
        for c in ["19", "2067", "1555", "23505", "42P01", "1", ""] {
            assert!(!transient_code(c), "{c}");
        }
        assert!(transient(&StoreError::Sqlx(sqlx::Error::PoolTimedOut)));
        assert!(!transient(&StoreError::Sqlx(sqlx::Error::RowNotFound)));
        assert!(!transient(&StoreError::Invalid("x".into())));
    }

    #[test]
    fn draws_are_uniform_and_reproducible() {
        let n = 100_000;
        let mean = (0..n).map(|i| uniform(7, i)).sum::<f64>() / n as f64;
        assert!((mean - 0.5).abs() < 0.01, "{mean}");
        assert_eq!(uniform(7, 42).to_bits(), uniform(7, 42).to_bits());
        assert_ne!(uniform(7, 42).to_bits(), uniform(8, 42).to_bits());
    }

    #[test]
    fn transient_errors_are_retried_within_the_budget_others_at_once() {
        let rt = tokio::runtime::Builder::new_current_thread().enable_all().build().unwrap();
        let policy = RetryPolicy {
            first: Duration::from_millis(1),
            max_delay: Duration::from_millis(4),
            budget: Duration::from_secs(30),
        };
        let mut calls = 0;
        let r: Result<i32, _> = rt.block_on(retry(&policy, || {
            calls += 1;
            let c = calls;
            async move {
                if c < 4 {
                    Err(StoreError::Sqlx(sqlx::Error::PoolTimedOut))
                } else {
                    Ok(c)
                }
            }
        }));
        assert_eq!(r.unwrap(), 4, "three transient failures, then success");
        let mut calls = 0;
        let r: Result<i32, _> = rt.block_on(retry(&policy, || {
            calls += 1;
            async { Err(StoreError::Invalid("constraint".into())) }
        }));
        assert!(r.is_err());
        assert_eq!(calls, 1, "not retried");
        let short = RetryPolicy { budget: Duration::ZERO, ..policy };
        let mut calls = 0;
        let r: Result<i32, _> = rt.block_on(retry(&short, || {
            calls += 1;
            async { Err(StoreError::Sqlx(sqlx::Error::PoolTimedOut)) }
        }));
        assert!(r.is_err());
        assert_eq!(calls, 1, "bounded: no retry past the budget");
    }
}
