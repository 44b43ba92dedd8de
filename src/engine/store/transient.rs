//! Which of the store's errors a retry may clear ([`Transient`] for [`StoreError`]): SQLite
//! BUSY/LOCKED, a lost PostgreSQL connection, serialization failures (40001) and deadlocks
//! (40P01), pool time-outs, connection refusals and stalls. Constraint, schema and decoding
//! errors are not: they would fail again.

use super::StoreError;
use crate::engine::retry::Transient;

impl Transient for StoreError {
    fn is_transient(&self) -> bool {
        match self {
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

    fn stalled(seconds: f64) -> Self {
        StoreError::Stalled { seconds }
    }

    /// A connection reset: what a store cut off mid-call gives.
    fn injected(message: String) -> Self {
        StoreError::Sqlx(sqlx::Error::Io(std::io::Error::new(std::io::ErrorKind::ConnectionReset, message)))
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::engine::retry::transient;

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
        assert!(transient(&StoreError::injected("x".into())), "an injected fault is retried");
        assert!(transient(&StoreError::stalled(1.0)));
    }
}
