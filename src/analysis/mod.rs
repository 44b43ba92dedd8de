//! Analysis of recorded curves: power-law fits and local slopes ([`fits`]), the Fourier
//! transform of the relaxation modulus ([`fourier`]) and the harmonics of one oscillation period
//! ([`harmonics`]). Pure functions on numbers; no I/O.

pub mod aggregate;
pub mod fits;
pub mod fourier;
pub mod harmonics;
