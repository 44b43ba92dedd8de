//! jamrheo: rheology of jammed soft-disc packings (Bessho, Kawasaki & Miyazaki, "Pre-yielding
//! mechanical response near the jamming transition").
//!
//! Layout: [`kernel`] is the pure physics (box → neighbours → interaction → FIRE / overdamped);
//! [`io`] reads and writes packing files; [`protocol`] holds one module per measurement protocol
//! driven through a checkpointable state machine; [`engine`] runs them (checkpoints, jobs).

pub mod analysis;
pub mod engine;
pub mod error;
pub mod io;
pub mod kernel;
pub mod protocol;
pub mod random;

/// Version of the physics kernel: part of every job identity, so results from a kernel whose
/// numbers may differ are never mixed or resumed. Bump on any change to floating-point results.
pub const KERNEL_VERSION: &str = "3";
