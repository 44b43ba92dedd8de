//! Analysis of a campaign's results: aggregation over seeds ([`aggregate`]), power-law fits and
//! local slopes ([`fits`]), the Fourier transform of the relaxation modulus ([`fourier`]), the
//! harmonics of one period ([`harmonics`]), derived results ([`derived`]: collapses, onset
//! strains, φ0 and β, scaling laws), the bootstrap over seeds that gives every exponent its
//! uncertainty ([`bootstrap`]) and the paper's figures as data ([`figures`]). Pure
//! functions on numbers, except [`dataset::Dataset::load`], which reads the result files.

pub mod aggregate;
pub mod bootstrap;
pub mod fits;
pub mod fourier;
pub mod harmonics;
pub mod dataset;
pub mod derived;
pub mod figures;
pub mod validation;
