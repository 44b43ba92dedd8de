//! Helpers shared by the integration tests.
#![allow(dead_code)]

pub mod cli;
pub mod engine;
pub mod packings;
pub mod postgres;

/// The binary under test.
pub const BIN: &str = env!("CARGO_BIN_EXE_jamrheo");
