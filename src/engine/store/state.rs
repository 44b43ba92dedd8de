//! The state of a job ([`JobState`]), and how the store reads it and a job's kind from a text
//! column.

use super::super::graph::JobKind;
use serde::{Serialize, Serializer};
use sqlx::error::BoxDynError;
use sqlx::{Database, Decode, Type};
use std::fmt;
use std::str::FromStr;

/// Where a job is in its life: pending → running → succeeded | failed (retryable → pending) |
/// dead (crash limit) | blocked (an input failed) | cancelled. Stored as its word
/// ([`JobState::as_str`]), which is also how it is serialized.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum JobState {
    /// Waiting for its inputs or for a worker.
    Pending,
    /// Leased by a worker.
    Running,
    /// Done, with its result file and scalars.
    Succeeded,
    /// Failed for good (not retryable, or out of attempts).
    Failed,
    /// Its workers died running it too often.
    Dead,
    /// An input failed, died, was blocked or cancelled.
    Blocked,
    /// No live campaign wants it.
    Cancelled,
}

impl JobState {
    /// Every state, in the order of a status table.
    pub const ALL: [JobState; 7] = [
        JobState::Pending,
        JobState::Running,
        JobState::Succeeded,
        JobState::Failed,
        JobState::Dead,
        JobState::Blocked,
        JobState::Cancelled,
    ];

    /// The word stored for it.
    pub const fn as_str(self) -> &'static str {
        match self {
            JobState::Pending => "pending",
            JobState::Running => "running",
            JobState::Succeeded => "succeeded",
            JobState::Failed => "failed",
            JobState::Dead => "dead",
            JobState::Blocked => "blocked",
            JobState::Cancelled => "cancelled",
        }
    }

    /// Whether the job is still to finish (pending or running).
    pub fn is_unfinished(self) -> bool {
        matches!(self, JobState::Pending | JobState::Running)
    }

    /// Whether the job finished without succeeding and cannot run on its own (failed, dead or
    /// blocked).
    pub fn is_unsuccessful(self) -> bool {
        matches!(self, JobState::Failed | JobState::Dead | JobState::Blocked)
    }
}

impl FromStr for JobState {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        JobState::ALL.into_iter().find(|k| k.as_str() == s).ok_or_else(|| format!("unknown job state {s:?}"))
    }
}

impl fmt::Display for JobState {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.pad(self.as_str())
    }
}

impl Serialize for JobState {
    fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        s.serialize_str(self.as_str())
    }
}

/// A type stored as text and read back by [`FromStr`]: its column has the type of a `String`.
macro_rules! text_column {
    ($t:ty) => {
        impl<DB: Database> Type<DB> for $t
        where
            String: Type<DB>,
        {
            fn type_info() -> DB::TypeInfo {
                <String as Type<DB>>::type_info()
            }
            fn compatible(ty: &DB::TypeInfo) -> bool {
                <String as Type<DB>>::compatible(ty)
            }
        }

        impl<'r, DB: Database> Decode<'r, DB> for $t
        where
            &'r str: Decode<'r, DB>,
        {
            fn decode(value: <DB as Database>::ValueRef<'r>) -> Result<Self, BoxDynError> {
                Ok(<&str as Decode<DB>>::decode(value)?.parse::<$t>()?)
            }
        }
    };
}

text_column!(JobState);
text_column!(JobKind);

#[cfg(test)]
mod tests {
    use super::JobState;

    #[test]
    fn a_state_reads_back_its_word() {
        for s in JobState::ALL {
            assert_eq!(s.as_str().parse::<JobState>(), Ok(s));
            assert_eq!(serde_json::to_string(&s).unwrap(), format!("\"{s}\""));
        }
        assert!("done".parse::<JobState>().is_err());
        assert_eq!(format!("{:>8}", JobState::Dead), "    dead");
    }
}
