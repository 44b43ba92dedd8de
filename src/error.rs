//! Typed errors of the library (`anyhow` is used only at the CLI edge).

use thiserror::Error;

/// Failures of the physics kernel.
#[derive(Debug, Error, Clone, PartialEq)]
pub enum KernelError {
    /// The minimiser hit its iteration cap.
    #[error("FIRE did not converge in {iterations} iterations (mean |F| = {mean_force:.3e}, shear stress = {shear_stress:.3e})")]
    NotConverged { iterations: u64, mean_force: f64, shear_stress: f64 },
    /// Forces or energy became NaN or infinite.
    #[error("forces became non-finite after {iterations} iterations")]
    NonFinite { iterations: u64 },
    /// The stabilized integrator's step fell below the rounding of the time (forces
    /// non-finite, or an error tolerance too tight for the arithmetic).
    #[error("RKC step size {step:.3e} underflowed at t = {time:.6e}")]
    StepSizeUnderflow { time: f64, step: f64 },
}
