//! Minimise: FIRE with optional shear stabilisation, exactly as the paper's Appendix A.
//!
//! Each iteration, with `F` the forces of the current configuration:
//! 1. converged if `(1/N) Σ|F_j| < mean_force_tolerance` (and, with shear stabilisation,
//!    `|σ| < shear_stress_tolerance`);
//! 2. power `P = Σ_j v_j·F_j` (eqn A2; the strain's `σ γ̇` term is left out, as in the paper);
//! 3. if `P > 0`: per-particle mixing `v_j ← (1 − α) v_j + α F̂_j |v_j|` (eqn A3) and, for the
//!    strain, `γ̇ ← (1 − α) γ̇ + α ŝ |γ̇|` with `ŝ = −sign σ`; after enough positive steps
//!    `Δt ← min(f_inc Δt, Δt_max)`, `α ← f_α α` (see [`DtGrowth`]);
//!    if `P ≤ 0`: `v = 0`, `γ̇ = 0`, `Δt ← max(f_dec Δt, Δt_min)`, `α ← α_start`, counter reset;
//! 4. semi-implicit Euler with `m = 1`: `v += F Δt`, `r += v Δt`; the strain obeys
//!    `γ̈ = −σ/W`, `W = (100 L)⁻¹`: `γ̇ += −(σ/W) Δt`, `Δγ = γ̇ Δt`, and every particle is
//!    advected affinely by `x += Δγ y` together with the box.
//!
//! On the strain's mixing direction: the paper writes `σ/|σ|`, but the generalised force on `γ`
//! is `−∂U/∂γ = −L² σ`, so mixing toward `+σ` would push uphill; like the authors' code we mix
//! toward `−σ` (a test shows `|σ| → 0` while `E` decreases).
//!
//! The minimiser only calls a [`ForceField`]; it never sees the potential.

use super::configuration::Configuration;
use super::interaction::{Evaluation, ForceField};
use super::simd::{maximum, multiversion, total, LANES};
use crate::error::KernelError;
use serde::{Deserialize, Serialize};

/// When the time step grows after positive-power steps. The paper's "if p > 0 for five
/// consecutive steps" admits two readings.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum DtGrowth {
    /// The authors' public codes: after `N_min` consecutive positive steps, grow once and reset
    /// the counter (Δt grows once every `N_min` positive steps). Default.
    #[default]
    ResetCounter,
    /// Bitzek et al. (2006): grow at every positive step once more than `N_min` steps have passed
    /// since the last `P ≤ 0`.
    EveryStep,
}

/// FIRE parameters; the defaults are the paper's (Appendix A) unless noted.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct FireParameters {
    /// Initial time step (units `t0`; not given in the paper: Bitzek's `Δt_max/10`).
    pub dt_start: f64,
    /// Largest time step, 0.05 (Appendix A).
    pub dt_max: f64,
    /// Smallest time step, 1e-6 (Appendix A).
    pub dt_min: f64,
    /// `N_min = 5` positive-power steps before Δt grows.
    pub n_min: u32,
    /// `f_inc = 1.1`.
    pub f_inc: f64,
    /// `f_dec = 0.5`.
    pub f_dec: f64,
    /// `α_start = 0.1`.
    pub alpha_start: f64,
    /// `f_α = 0.99`.
    pub f_alpha: f64,
    /// Reading of the growth rule.
    pub dt_growth: DtGrowth,
    /// Converged when the mean `|F_j|` is below this, `1e-14 ε/D_S` (section II).
    pub mean_force_tolerance: f64,
    /// With shear stabilisation, also `|σ|` below this (`1e-14 ε/D_S²`).
    pub shear_stress_tolerance: f64,
    /// Iteration cap; reaching it is a [`KernelError::NotConverged`].
    pub max_iterations: u64,
    /// Strain as an extra degree of freedom (Appendix A, shear stabilisation).
    pub shear_stabilization: bool,
    /// `1/(W L)`: the strain's inverse mass is this times `L`; 100 in the paper (`W = (100 L)⁻¹`).
    pub strain_inverse_mass_per_length: f64,
}

impl Default for FireParameters {
    fn default() -> Self {
        Self {
            dt_start: 0.005,
            dt_max: 0.05,
            dt_min: 1e-6,
            n_min: 5,
            f_inc: 1.1,
            f_dec: 0.5,
            alpha_start: 0.1,
            f_alpha: 0.99,
            dt_growth: DtGrowth::ResetCounter,
            mean_force_tolerance: 1e-14,
            shear_stress_tolerance: 1e-14,
            max_iterations: 20_000_000,
            shear_stabilization: false,
            strain_inverse_mass_per_length: 100.0,
        }
    }
}

impl FireParameters {
    /// The defaults with shear stabilisation switched on.
    pub fn shear_stabilized() -> Self {
        Self { shear_stabilization: true, ..Self::default() }
    }
}

/// A converged minimisation.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Minimum {
    /// FIRE iterations (force evaluations after the first).
    pub iterations: u64,
    /// Energy, stress and pressure at the minimum.
    pub evaluation: Evaluation,
    /// Mean `|F_j|` at the minimum.
    pub mean_force: f64,
    /// Max `|F_j|` at the minimum.
    pub max_force: f64,
}

/// Reusable FIRE buffers (velocities, forces): one per worker, no allocation per iteration.
#[derive(Clone, Debug, Default)]
pub struct Fire {
    velocities: Vec<[f64; 2]>,
    forces: Vec<[f64; 2]>,
    force_norms: Vec<f64>,
}

impl Fire {
    /// An empty minimiser; buffers grow on first use.
    pub fn new() -> Self {
        Self::default()
    }

    /// Minimises `cfg` in place. Starts from rest at `dt_start`, so a call depends only on
    /// `cfg` and the parameters (no hidden state carries over between calls).
    pub fn minimize<F: ForceField>(
        &mut self,
        field: &mut F,
        cfg: &mut Configuration,
        params: &FireParameters,
    ) -> Result<Minimum, KernelError> {
        let n = cfg.len();
        self.velocities.clear();
        self.velocities.resize(n, [0.0; 2]);
        self.forces.clear();
        self.forces.resize(n, [0.0; 2]);
        self.force_norms.clear();
        self.force_norms.resize(n, 0.0);
        let v = &mut self.velocities;
        let f = &mut self.forces;
        let norms = &mut self.force_norms;

        let mut dt = params.dt_start;
        let mut alpha = params.alpha_start;
        let mut positive_steps: u32 = 0;
        let mut strain_rate = 0.0;
        let mut ev = field.evaluate(cfg, f);
        let mut iterations = 0u64;
        loop {
            // one pass: mean and max |F| and the power P = Σ v·F
            let (force_sum, max_force, power) = force_pass(v, f, norms);
            let mean_force = force_sum / n.max(1) as f64;
            let stress_ok = !params.shear_stabilization || ev.shear_stress.abs() < params.shear_stress_tolerance;
            if mean_force < params.mean_force_tolerance && stress_ok {
                return Ok(Minimum { iterations, evaluation: ev, mean_force, max_force });
            }
            if !(mean_force.is_finite() && ev.energy.is_finite()) {
                return Err(KernelError::NonFinite { iterations });
            }
            if iterations >= params.max_iterations {
                return Err(KernelError::NotConverged { iterations, mean_force, shear_stress: ev.shear_stress });
            }
            iterations += 1;

            // P > 0: mix (with this step's α); P ≤ 0: restart from rest
            let mixing = power > 0.0;
            if mixing {
                if params.shear_stabilization {
                    let downhill = if ev.shear_stress > 0.0 {
                        -1.0
                    } else if ev.shear_stress < 0.0 {
                        1.0
                    } else {
                        0.0
                    };
                    strain_rate = (1.0 - alpha) * strain_rate + alpha * downhill * strain_rate.abs();
                }
            } else {
                strain_rate = 0.0;
            }
            // the step uses the α and Δt in force before this step's adaptation
            let step_alpha = alpha;
            if mixing {
                positive_steps += 1;
                let grow = match params.dt_growth {
                    DtGrowth::ResetCounter => positive_steps >= params.n_min,
                    DtGrowth::EveryStep => positive_steps > params.n_min,
                };
                if grow {
                    dt = (dt * params.f_inc).min(params.dt_max);
                    alpha *= params.f_alpha;
                    if params.dt_growth == DtGrowth::ResetCounter {
                        positive_steps = 0;
                    }
                }
            } else {
                dt = (dt * params.f_dec).max(params.dt_min);
                alpha = params.alpha_start;
                positive_steps = 0;
            }

            // strain degree of freedom: γ̈ = −σ/W, semi-implicit, then affine advection
            let dgamma = if params.shear_stabilization {
                let inverse_mass = params.strain_inverse_mass_per_length * cfg.cell.length();
                strain_rate -= ev.shear_stress * inverse_mass * dt;
                strain_rate * dt
            } else {
                0.0
            };
            cfg.cell.add_strain(dgamma);
            let moves = Moves { alpha: step_alpha, dt, dgamma, mixing };
            move_pass(v, f, norms, &mut cfg.positions, moves);
            cfg.wrap_positions();
            ev = field.evaluate(cfg, f);
        }
    }
}

multiversion! {
    /// [`force_pass_body`] on the widest instruction set the CPU runs.
    fn force_pass(v: &[[f64; 2]], f: &[[f64; 2]], norms: &mut [f64]) -> (f64, f64, f64) = force_pass_body;
}

/// The pass over the forces: `|F_j|` into `norms`; returns `(Σ|F_j|, max|F_j|, P = Σ v_j·F_j)`
/// summed in lanes (see [`crate::kernel::simd`]).
#[inline(always)]
fn force_pass_body(v: &[[f64; 2]], f: &[[f64; 2]], norms: &mut [f64]) -> (f64, f64, f64) {
    let n = f.len();
    assert!(v.len() == n && norms.len() == n);
    let (mut sum, mut max, mut power) = ([0.0; LANES], [0.0; LANES], [0.0; LANES]);
    // particle p adds to lane p mod LANES; whole chunks first (fixed-size slices vectorise)
    let (fc, vc) = (f.chunks_exact(LANES), v.chunks_exact(LANES));
    let (f_rest, v_rest) = (fc.remainder(), vc.remainder());
    let mut mc = norms.chunks_exact_mut(LANES);
    for ((fc, vc), mc) in fc.zip(vc).zip(&mut mc) {
        for l in 0..LANES {
            let m = (fc[l][0] * fc[l][0] + fc[l][1] * fc[l][1]).sqrt();
            mc[l] = m;
            sum[l] += m;
            max[l] = if m > max[l] { m } else { max[l] };
            power[l] += vc[l][0] * fc[l][0] + vc[l][1] * fc[l][1];
        }
    }
    let m_rest = mc.into_remainder();
    for l in 0..f_rest.len() {
        let (fp, vp) = (f_rest[l], v_rest[l]);
        let m = (fp[0] * fp[0] + fp[1] * fp[1]).sqrt();
        m_rest[l] = m;
        sum[l] += m;
        max[l] = if m > max[l] { m } else { max[l] };
        power[l] += vp[0] * fp[0] + vp[1] * fp[1];
    }
    (total(sum), maximum(max), total(power))
}

/// What one FIRE move needs besides the particle arrays.
#[derive(Clone, Copy)]
struct Moves {
    alpha: f64,
    dt: f64,
    dgamma: f64,
    mixing: bool,
}

multiversion! {
    /// [`move_pass_body`] on the widest instruction set the CPU runs.
    fn move_pass(v: &mut [[f64; 2]], f: &[[f64; 2]], norms: &[f64], r: &mut [[f64; 2]], m: Moves) -> () = move_pass_body;
}

/// The fused per-particle move: mixing (eqn A3, when `P > 0`; else `v = 0` first),
/// semi-implicit Euler (`m = 1`), affine advection `x += Δγ y`; wrapping is left to the
/// caller. `F_j = 0` makes the mixing term an exact zero (a select, no branch).
#[inline(always)]
fn move_pass_body(v: &mut [[f64; 2]], f: &[[f64; 2]], norms: &[f64], r: &mut [[f64; 2]], m: Moves) {
    let n = f.len();
    assert!(v.len() == n && norms.len() == n && r.len() == n);
    let Moves { alpha, dt, dgamma, mixing } = m;
    let keep = 1.0 - alpha;
    if mixing {
        for p in 0..n {
            let vnorm = (v[p][0] * v[p][0] + v[p][1] * v[p][1]).sqrt();
            let ratio = alpha * vnorm / norms[p];
            let c = if norms[p] != 0.0 { ratio } else { 0.0 };
            v[p][0] = keep * v[p][0] + c * f[p][0] + f[p][0] * dt;
            v[p][1] = keep * v[p][1] + c * f[p][1] + f[p][1] * dt;
            r[p][0] += v[p][0] * dt;
            r[p][1] += v[p][1] * dt;
            r[p][0] += dgamma * r[p][1];
        }
    } else {
        for p in 0..n {
            v[p][0] = f[p][0] * dt;
            v[p][1] = f[p][1] * dt;
            r[p][0] += v[p][0] * dt;
            r[p][1] += v[p][1] * dt;
            r[p][0] += dgamma * r[p][1];
        }
    }
}
