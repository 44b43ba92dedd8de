//! `G(t)` by explicit Euler at a fixed `Δt` from the post-step configuration: the levels of the
//! Richardson reference of the RKC accuracy study (`examples/integrator_accuracy.rs` writes
//! them, `tests/integrator_accuracy.rs` recomputes their head).

use jamrheo::kernel::overdamped::{FixedStrain, Overdamped};
use jamrheo::kernel::{Configuration, Interaction};

/// `G(t) = σ(t)/γ` by Euler at `dt` after a step `gamma` of `packing`, at `times` (multiples
/// of `dt`).
pub fn euler_modulus(packing: &Configuration, gamma: f64, dt: f64, times: &[f64]) -> Vec<f64> {
    let mut cfg = packing.clone();
    cfg.shear_affinely(gamma);
    let mut field = Interaction::new(Default::default());
    let mut euler = Overdamped::new();
    let mut ev = euler.evaluate(&mut field, &cfg);
    let mut steps = 0u64;
    times
        .iter()
        .map(|&t| {
            let target = (t / dt).round() as u64;
            while steps < target {
                ev = euler.step(&mut field, &mut cfg, &FixedStrain, steps as f64 * dt, dt);
                steps += 1;
            }
            ev.shear_stress / gamma
        })
        .collect()
}
