//! Analysis of recorded curves: power-law fits and local slopes ([`fits`]) and the Fourier
//! transform of the relaxation modulus ([`fourier`]). Pure functions on numbers; no I/O.

pub mod fits;
pub mod fourier;
