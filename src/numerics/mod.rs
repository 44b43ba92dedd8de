//! Numerical methods on plain numbers, below the protocols that use them: power laws and their
//! fit windows plus Levenberg–Marquardt ([`fits`]), the complex modulus from a relaxation
//! modulus ([`fourier`]), and the harmonics of one period of a signal ([`harmonics`]).

pub mod fits;
pub mod fourier;
pub mod harmonics;
