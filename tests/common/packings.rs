//! Configurations the physics tests start from.

use jamrheo::kernel::{Configuration, Fire, FireParameters, Interaction, Mixture, SoftSpherePotential};
use jamrheo::random::random_configuration;

/// A jammed packing: a random start at φ = 0.88 minimised by FIRE with shear stabilisation.
pub fn jammed(n: usize, seed: u64) -> Configuration {
    let mut c = random_configuration(n, &Mixture::default(), 0.88, seed);
    let mut i = Interaction::new(SoftSpherePotential::default());
    Fire::new().minimize(&mut i, &mut c, &FireParameters::shear_stabilized()).unwrap();
    c
}

/// A strongly overlapping random configuration at φ = 0.9, sheared affinely by `gamma`.
pub fn overlapping(n: usize, gamma: f64, seed: u64) -> Configuration {
    let mut c = random_configuration(n, &Mixture::default(), 0.9, seed);
    c.shear_affinely(gamma);
    c
}
