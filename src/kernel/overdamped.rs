//! Simulate: overdamped dynamics under a prescribed strain history (paper, eqn 2).
//!
//! `ζ (ṙ_j − γ̇(t) y_j e_x) = F_j`, integrated with the explicit Euler method at fixed `Δt`
//! (units `t0 = ζ D_S²/ε`, `ζ = 1`): one step is `r_j += F_j Δt` followed by the affine
//! advection of particles and box by `Δγ = γ(t + Δt) − γ(t)` (`x += Δγ y`). The strain
//! history is a pure function of time (ESPResSo's shear-protocol types), so a step depends
//! only on `(configuration, t)`.

use super::configuration::Configuration;
use super::interaction::{Evaluation, ForceField};
use super::simd::multiversion;

/// A prescribed strain history `γ(t)` relative to the start of the protocol.
pub trait StrainHistory {
    /// `γ(t)`, with `γ(0) = 0`.
    fn strain(&self, t: f64) -> f64;
}

/// No imposed shear (relaxation at fixed strain, e.g. after a step).
#[derive(Clone, Copy, Debug, Default)]
pub struct FixedStrain;

impl StrainHistory for FixedStrain {
    fn strain(&self, _t: f64) -> f64 {
        0.0
    }
}

/// Steady shear `γ(t) = γ̇ t`.
#[derive(Clone, Copy, Debug)]
pub struct LinearShear {
    /// Shear rate `γ̇` (units `1/t0`).
    pub rate: f64,
}

impl StrainHistory for LinearShear {
    fn strain(&self, t: f64) -> f64 {
        self.rate * t
    }
}

/// Oscillatory shear `γ(t) = γ0 sin(ω t)` (paper, section III).
#[derive(Clone, Copy, Debug)]
pub struct OscillatoryShear {
    /// Amplitude `γ0`.
    pub gamma: f64,
    /// Angular frequency `ω` (units `1/t0`).
    pub omega: f64,
}

impl StrainHistory for OscillatoryShear {
    fn strain(&self, t: f64) -> f64 {
        self.gamma * (self.omega * t).sin()
    }
}

/// Explicit-Euler overdamped integrator with reusable force buffer.
#[derive(Clone, Debug, Default)]
pub struct Overdamped {
    forces: Vec<[f64; 2]>,
}

impl Overdamped {
    /// An integrator; its buffer grows on first use.
    pub fn new() -> Self {
        Self::default()
    }

    /// Forces of the last evaluation.
    pub fn forces(&self) -> &[[f64; 2]] {
        &self.forces
    }

    /// Evaluates the forces at `cfg` (call before the first [`Self::step`]).
    pub fn evaluate<F: ForceField>(&mut self, field: &mut F, cfg: &Configuration) -> Evaluation {
        self.forces.resize(cfg.len(), [0.0; 2]);
        field.evaluate(cfg, &mut self.forces)
    }

    /// One Euler step from time `t` to `t + dt` using the forces of the last evaluation, then
    /// re-evaluates; returns the evaluation at `t + dt`.
    pub fn step<F: ForceField, S: StrainHistory>(
        &mut self,
        field: &mut F,
        cfg: &mut Configuration,
        history: &S,
        t: f64,
        dt: f64,
    ) -> Evaluation {
        let dgamma = history.strain(t + dt) - history.strain(t);
        cfg.cell.add_strain(dgamma);
        euler_pass(&mut cfg.positions, &self.forces, dt, dgamma);
        cfg.wrap_positions();
        field.evaluate(cfg, &mut self.forces)
    }
}

multiversion! {
    /// [`euler_pass_body`] on the widest instruction set the CPU runs.
    fn euler_pass(r: &mut [[f64; 2]], f: &[[f64; 2]], dt: f64, dgamma: f64) -> () = euler_pass_body;
}

/// The Euler move `r += F Δt` and the affine advection `x += Δγ y` (wrapping is the caller's).
#[inline(always)]
fn euler_pass_body(r: &mut [[f64; 2]], f: &[[f64; 2]], dt: f64, dgamma: f64) {
    for (r, f) in r.iter_mut().zip(f) {
        r[0] += f[0] * dt;
        r[1] += f[1] * dt;
        r[0] += dgamma * r[1];
    }
}
