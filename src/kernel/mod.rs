//! The physics kernel, in data-flow order (as jax-md's space → partition → energy → minimize →
//! simulate): [`geometry`] (the Lees-Edwards box) → [`neighbour`] (cell + Verlet lists) →
//! [`model`] and [`interaction`] (positions → energy, forces, stress) → [`fire`] (minimiser)
//! and the integrators [`overdamped`] (explicit Euler) and [`rkc`] (Runge–Kutta–Chebyshev), which only call a [`interaction::ForceField`].
//!
//! [`simd`] holds the instruction-set dispatch their hot loops share.
//!
//! The kernel knows nothing of files, databases or the command line.

pub mod configuration;
pub mod fire;
pub mod geometry;
pub mod hessian;
pub mod interaction;
pub mod model;
pub mod neighbour;
pub mod overdamped;
pub mod rkc;
pub mod simd;

pub use configuration::Configuration;
pub use fire::{DtGrowth, Fire, FireParameters, Minimum};
pub use geometry::LeesEdwardsBox;
pub use hessian::{HarmonicExpansion, Rattlers};
pub use interaction::{ContactNetwork, Evaluation, ForceField, Interaction, Observables};
pub use model::{Mixture, SoftSpherePotential};
pub use neighbour::NeighbourList;
