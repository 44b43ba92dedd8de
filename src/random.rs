//! Seeded, platform-independent randomness: PCG-64 (`rand_pcg::Pcg64`, O'Neill 2014), seeded
//! from a `u64` through `SeedableRng::seed_from_u64`. Never the OS or a thread RNG, so a seed
//! gives the same packing on every machine.

use crate::kernel::model::box_length_for;
use crate::kernel::{Configuration, LeesEdwardsBox, Mixture};
use rand::RngExt;
use rand::SeedableRng;
use rand_pcg::Pcg64;

/// The project's PRNG for a given seed.
pub fn rng(seed: u64) -> Pcg64 {
    Pcg64::seed_from_u64(seed)
}

/// `n` discs of `mixture` placed uniformly at random in a square box at packing fraction `phi`,
/// strain 0 (the random start of the training protocol, section II).
///
/// Particles are labelled in memory order of their position — row-major over square cells of
/// side `2 D_S` — so that neighbours are near in memory and the pair loop stays in cache at any
/// `N` (labels carry no physics: diameters are assigned before the sort and move with their
/// particle). The sort is stable, so a seed gives the same labels on every machine.
pub fn random_configuration(n: usize, mixture: &Mixture, phi: f64, seed: u64) -> Configuration {
    let diameters = mixture.diameters(n);
    let length = box_length_for(&diameters, phi);
    let mut rng = rng(seed);
    let mut particles: Vec<([f64; 2], f64)> = diameters
        .iter()
        .map(|&d| {
            let x: f64 = rng.random();
            let y: f64 = rng.random();
            ([x * length, y * length], d)
        })
        .collect();
    let width = 2.0 * mixture.small_diameter;
    let cells = ((length / width).floor() as u64).max(1);
    let cell = |x: f64| ((x / length * cells as f64) as u64).min(cells - 1);
    particles.sort_by_key(|(p, _)| cell(p[1]) * cells + cell(p[0]));
    let (positions, diameters) = particles.into_iter().unzip();
    Configuration::new(positions, diameters, LeesEdwardsBox::new(length, 0.0))
}
