//! Seeded, platform-independent randomness: PCG-64 (`rand_pcg::Pcg64`, O'Neill 2014), seeded
//! from a `u64` through `SeedableRng::seed_from_u64`. Never the OS or a thread RNG, so a seed
//! gives the same packing on every machine.

use crate::kernel::{Configuration, LeesEdwardsBox, Mixture};
use crate::kernel::model::box_length_for;
use rand::RngExt;
use rand::SeedableRng;
use rand_pcg::Pcg64;

/// The project's PRNG for a given seed.
pub fn rng(seed: u64) -> Pcg64 {
    Pcg64::seed_from_u64(seed)
}

/// `n` discs of `mixture` placed uniformly at random in a square box at packing fraction `phi`,
/// strain 0 (the random start of the training protocol, section II).
pub fn random_configuration(n: usize, mixture: &Mixture, phi: f64, seed: u64) -> Configuration {
    let diameters = mixture.diameters(n);
    let length = box_length_for(&diameters, phi);
    let mut rng = rng(seed);
    let positions = (0..n)
        .map(|_| {
            let x: f64 = rng.random();
            let y: f64 = rng.random();
            [x * length, y * length]
        })
        .collect();
    Configuration::new(positions, diameters, LeesEdwardsBox::new(length, 0.0))
}
