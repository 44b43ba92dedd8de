//! Analysis of a campaign's results: aggregation over seeds ([`aggregate`]), derived results
//! ([`derived`]: collapses, onset strains, φ0 and β, scaling laws), the bootstrap over seeds
//! that gives every exponent its uncertainty ([`bootstrap`]), the synthetic recovery of each
//! validation estimator on its grid ([`recovery`]) and the paper's figures as data
//! ([`figures`]); the fits and transforms they use are in [`crate::numerics`]. Pure functions
//! on numbers, except [`dataset::Dataset::load`], which reads the result files.

pub mod aggregate;
pub mod bootstrap;
pub mod curve_fit;
pub mod dataset;
pub mod derived;
pub mod figures;
pub mod recovery;
pub mod render;
pub mod report;
pub mod summary;
pub mod tables;
pub mod validation;
pub mod validation_page;
