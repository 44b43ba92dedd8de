//! The one retry policy of a worker's store calls: bounded exponential back-off with jitter
//! over errors that say they are [`Transient`]. The store classifies its own errors
//! (`engine::store`: SQLite BUSY/LOCKED, a lost PostgreSQL connection, serialization failures
//! (40001) and deadlocks (40P01), pool time-outs are transient; constraint, schema and decoding
//! errors are not: they would fail again), so this module knows no store.
//!
//! Test hook: `JAMRHEO_TEST_STORE_FAULT_RATE` (0 … 1) and `JAMRHEO_TEST_STORE_FAULT_SEED`
//! (u64) make each attempt fail, before it reaches the store, as a transient error with that
//! probability, drawn from a seeded counter-based generator (each call draws its own stream,
//! keyed by the seed and a nonce of the call). The chaos tests drive the store's failures
//! through it.

use super::host::nonce;
use std::future::Future;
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

/// An error that says whether a retry may clear it, and how the retry loop makes the two
/// errors of its own: an attempt that got no answer within the budget, and an injected fault
/// of the test hook.
pub trait Transient: Sized {
    /// Whether this error may go away on a retry.
    fn is_transient(&self) -> bool;
    /// An attempt that got no answer within a budget of `seconds` (itself transient).
    fn stalled(seconds: f64) -> Self;
    /// A transient fault injected by the test hook, described by `message`.
    fn injected(message: String) -> Self;
}

/// Whether `e` may go away on a retry.
pub fn transient<E: Transient>(e: &E) -> bool {
    e.is_transient()
}

/// The fault stream of one retried call: the test hook's rate, and a stream keyed by its seed
/// and a nonce of the call.
struct Faults {
    rate: f64,
    stream: u64,
    draws: u64,
}

impl Faults {
    /// The test hook's settings, if it is set (read at each call: a handful of bytes).
    fn from_env() -> Option<Faults> {
        let rate: f64 = std::env::var(FAULT_RATE_ENV).ok()?.trim().parse().ok()?;
        let seed: u64 = std::env::var(FAULT_SEED_ENV).ok().and_then(|s| s.trim().parse().ok()).unwrap_or(0);
        (rate > 0.0).then(|| Faults { rate: rate.min(1.0), stream: seed ^ nonce(), draws: 0 })
    }

    /// An injected fault for this attempt, if the stream draws one.
    fn draw<E: Transient>(&mut self) -> Option<E> {
        let n = self.draws;
        self.draws += 1;
        (uniform(self.stream, n) < self.rate).then(|| E::injected(format!("store fault injected by {FAULT_RATE_ENV}")))
    }
}

/// SplitMix64: the `n`-th draw of stream `seed`, uniform in [0, 1).
fn uniform(seed: u64, n: u64) -> f64 {
    let mut z = seed.wrapping_add(n.wrapping_add(1).wrapping_mul(0x9E37_79B9_7F4A_7C15));
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^= z >> 31;
    (z >> 11) as f64 / (1u64 << 53) as f64
}

/// Runs `op` until it succeeds, fails with a non-transient error, or the budget is spent (then
/// the last error is returned). Each attempt is bounded by what is left of the budget (at
/// least one first delay), so no call outlasts its budget by more than that, whatever the
/// store does (a stalled server, a lock held elsewhere).
pub async fn retry<T, E, F, Fut>(policy: &RetryPolicy, op: F) -> Result<T, E>
where
    E: Transient,
    F: FnMut() -> Fut,
    Fut: Future<Output = Result<T, E>>,
{
    retry_noting(policy, Duration::MAX, |_| {}, op).await
}

/// [`retry`], calling `note` with the error of the first transient failure that comes `quiet`
/// or later after the first attempt began (to say once what the caller is waiting for, and
/// not for a blip that the next attempt clears).
pub async fn retry_noting<T, E, F, Fut, N>(policy: &RetryPolicy, quiet: Duration, note: N, mut op: F) -> Result<T, E>
where
    E: Transient,
    F: FnMut() -> Fut,
    Fut: Future<Output = Result<T, E>>,
    N: FnOnce(&E),
{
    let mut faults = Faults::from_env();
    let (jitter_stream, mut jitters) = (nonce(), 0u64);
    let t0 = Instant::now();
    let mut delay = policy.first;
    let mut note = Some(note);
    loop {
        let left = policy.budget.saturating_sub(t0.elapsed()).max(policy.first);
        let result = match faults.as_mut().and_then(Faults::draw) {
            Some(e) => Err(e),
            None => match tokio::time::timeout(left, op()).await {
                Ok(r) => r,
                Err(_) => Err(E::stalled(policy.budget.as_secs_f64())),
            },
        };
        match result {
            Ok(v) => return Ok(v),
            Err(e) if e.is_transient() && t0.elapsed() + delay < policy.budget => {
                if t0.elapsed() >= quiet {
                    if let Some(n) = note.take() {
                        n(&e);
                    }
                }
                let jitter = 0.5 + 0.5 * uniform(jitter_stream, jitters);
                jitters += 1;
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

    /// A store's errors as far as the retry loop cares: busy (transient) or refused.
    #[derive(Debug)]
    enum TestError {
        Busy,
        Refused,
    }

    impl Transient for TestError {
        fn is_transient(&self) -> bool {
            matches!(self, TestError::Busy)
        }
        fn stalled(_: f64) -> Self {
            TestError::Busy
        }
        fn injected(_: String) -> Self {
            TestError::Busy
        }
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
                    Err(TestError::Busy)
                } else {
                    Ok(c)
                }
            }
        }));
        assert_eq!(r.unwrap(), 4, "three transient failures, then success");
        let mut calls = 0;
        let r: Result<i32, _> = rt.block_on(retry(&policy, || {
            calls += 1;
            async { Err(TestError::Refused) }
        }));
        assert!(r.is_err());
        assert_eq!(calls, 1, "not retried");
        let short = RetryPolicy { budget: Duration::ZERO, ..policy };
        let mut calls = 0;
        let r: Result<i32, _> = rt.block_on(retry(&short, || {
            calls += 1;
            async { Err(TestError::Busy) }
        }));
        assert!(r.is_err());
        assert_eq!(calls, 1, "bounded: no retry past the budget");
    }
}
