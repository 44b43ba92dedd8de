//! Simulate: the overdamped equation (paper, eqn 2) by the Runge–Kutta–Chebyshev method.
//!
//! `ζ (ṙ_j − γ̇(t) y_j e_x) = F_j` (`ζ = 1`, units `t0 = ζ D_S²/ε`) under Lees–Edwards shear
//! with any strain history `γ(t)` ([`StrainHistory`]), integrated by the damped Chebyshev
//! scheme of Sommeijer, Shampine & Verwer (RKC, J. Comput. Appl. Math. 88, 315 (1998)): `s`
//! stages with damping `ε = 2/13`, stability interval `[−β_s, 0]`, `β_s ≈ (2/3)(s² − 1)(1 −
//! 2ε/15) ≈ 0.65 s²`, second order, its embedded error estimate and its step controller. A
//! step of size `h` costs `s` force evaluations and needs `s ≈ √(1.54 h ρ)` (`ρ` the spectral
//! radius of the Hessian), so the step, not the force evaluations, grows with `s²`: where the
//! physics is slow (a relaxation after `t ≈ 10`, a slow oscillation) the error controller, not
//! Euler's stability limit `2/ρ`, sets the step.
//!
//! This is the project's own implementation (the RKC stepper of SUNDIALS' ARKODE, `LSRKStep`,
//! is newer than the SUNDIALS the supported systems ship); it is tested against the published
//! method: the stability polynomial `P_s(z) = a_s + b_s T_s(w0 + w1 z)` and its interval,
//! `P_s(z) = 1 + z + z²/2 + O(z³)`, second-order convergence on a linear problem and the
//! error controller on a jammed packing (`tests/integrator.rs`).
//!
//! **Variables.** The integrated variable is the displacement `u_j` from a *reference
//! configuration* `r⁰` (the post-step packing of a step strain, the cycle start of oscillatory
//! shear), in the coordinates convected by the imposed shear since the reference,
//! `Δγ(t) = γ(t) − γ(t_ref)`: `r_j = A(Δγ)(r⁰_j + u_j)` with `A(Δγ) = [[1, Δγ], [0, 1]]`, the box
//! strain advanced by `Δγ`. Then `ṙ_j − γ̇ y_j e_x = A u̇_j`, so `u̇_j = A(Δγ)⁻¹ F_j = (F_x − Δγ
//! F_y, F_y)`; the Jacobian `−A⁻¹ H A` has the spectrum of the Hessian `H`. `u` is of the order
//! of the strain, so its rounding is relative to `u`, not to the box side (with absolute
//! positions a tiny step strain, `γ = 1e-6`, stalls at the ulp of `L`).
//!
//! **Spectral radius.** [`SpectralBound`]: for the soft discs ([`Interaction`]) the Gershgorin
//! bound of the Hessian over the contacts (an upper bound, so the chosen `s` is always stable),
//! recomputed after every accepted step (one pass over the pair list, no force evaluation).
//!
//! **Error control.** The local error estimate of the published code,
//! `est = (4/5)(u_n − u_{n+1}) + (2/5) h (f_n + f_{n+1})`, measured as the RMS over all `2N`
//! components against an absolute tolerance (units `D_S`; the protocols scale it by the strain,
//! `γ` for a step, `γ0` for a cycle); rejected when above 1, `h ← 0.8 h / err^{1/3}`; accepted
//! steps grow by the published controller `h ← h · max(0.1, min(10, 0.8 (h/h_prev)
//! err_prev^{1/3}/err^{2/3}))`. Steps land exactly on the target times given
//! ([`Rkc::advance_to`], [`Rkc::step_toward`]: the step-strain log grid, a cycle's end).
//!
//! **Dense output.** Between two steps the solution at any time inside the step just taken is
//! the cubic Hermite interpolant through `u_n`, `u_{n+1}` and their rates (the published code's
//! dense output), evaluated by [`Rkc::evaluate_within_step`] for one force evaluation: the
//! nodes of an oscillatory cycle are read off that way instead of being landed on.
//!
//! **Neighbour list.** Every stage is a full configuration evaluated through the force field,
//! whose list checks its own validity (`NeighbourList::update`) at every evaluation.
//!
//! **Determinism.** Serial, fixed-order sums; the state ([`RkcState`]) is plain data, so a run
//! checkpointed between two calls of [`Rkc::advance_to`] and resumed (with [`Rkc::begin`] on a
//! fresh list, as an uninterrupted run does at the same point) gives the same bits.

use super::configuration::Configuration;
use super::interaction::{Evaluation, ForceField, Interaction};
use super::overdamped::StrainHistory;
use crate::error::KernelError;
use serde::{Deserialize, Serialize};

/// Damping `ε` of the published scheme: `w0 = 1 + ε/s²`.
pub const DAMPING: f64 = 2.0 / 13.0;

/// Most stages of one step (the published code caps `s` to bound the growth of rounding
/// errors; with `s = 2000` a step reaches `h ≈ 2.6e6/ρ`).
pub const MAX_STAGES: usize = 2000;

/// A bound on the spectral radius of the Jacobian of the forces, `ρ(∂F/∂r)`.
pub trait SpectralBound {
    /// An upper bound on the spectral radius of the Hessian at `cfg` (units `ε/D_S²`).
    fn spectral_radius_bound(&mut self, cfg: &Configuration) -> f64;
}

impl SpectralBound for Interaction {
    /// The Gershgorin bound of the Hessian `H = Σ_contacts` (pair blocks
    /// `k = κ n̂n̂ᵀ + (t/r)(I − n̂n̂ᵀ)`, `κ = U''`, `t = U'`): the largest row sum
    /// `|H_aa| + Σ_{b≠a} |H_ab|` over the `2N` rows.
    fn spectral_radius_bound(&mut self, cfg: &Configuration) -> f64 {
        self.neighbours.update(cfg);
        let n = cfg.len();
        // per particle: diagonal block (xx, xy, yy) and the sums of |off-diagonal| per row
        let mut diag = vec![[0.0f64; 3]; n];
        let mut off = vec![[0.0f64; 2]; n];
        for (j, k) in self.neighbours.pairs() {
            let [dx, dy] = cfg.cell.separation(cfg.positions[j], cfg.positions[k]);
            let d = 0.5 * (cfg.diameters[j] + cfg.diameters[k]);
            let r2 = dx * dx + dy * dy;
            if r2 >= d * d {
                continue;
            }
            let r = r2.sqrt();
            let terms = self.potential.terms(r, d);
            let (nx, ny) = (dx / r, dy / r);
            let tr = terms.tension / r;
            let kxx = terms.stiffness * nx * nx + tr * ny * ny;
            let kyy = terms.stiffness * ny * ny + tr * nx * nx;
            let kxy = (terms.stiffness - tr) * nx * ny;
            for p in [j, k] {
                diag[p][0] += kxx;
                diag[p][1] += kxy;
                diag[p][2] += kyy;
                off[p][0] += kxx.abs() + kxy.abs();
                off[p][1] += kyy.abs() + kxy.abs();
            }
        }
        diag.iter()
            .zip(&off)
            .map(|(d, o)| (d[0].abs() + d[1].abs() + o[0]).max(d[2].abs() + d[1].abs() + o[1]))
            .fold(0.0, f64::max)
    }
}

/// The coefficients of the `s`-stage damped Chebyshev scheme (published recurrence): stage 1
/// is `Y_1 = Y_0 + μ̃_1 h F_0`, stage `j ≥ 2` is
/// `Y_j = (1 − μ_j − ν_j) Y_0 + μ_j Y_{j−1} + ν_j Y_{j−2} + μ̃_j h (F(Y_{j−1}) − a_{j−1} F_0)`
/// with `F(Y_{j−1})` at time `t + c_{j−1} h`; `Y_s` is the step.
#[derive(Clone, Debug, PartialEq)]
pub struct Coefficients {
    /// Number of stages `s ≥ 2`.
    pub stages: usize,
    /// `w0 = 1 + ε/s²`.
    pub w0: f64,
    /// `w1 = T_s'(w0)/T_s''(w0)`.
    pub w1: f64,
    /// `b_s = T_s''(w0)/T_s'(w0)²`.
    pub b_s: f64,
    /// `T_s(w0)`.
    pub t_s: f64,
    /// Per stage `j` (index `j`; index 0 unused): `μ_j`, `ν_j`, `μ̃_j`, `a_{j−1}`, and `c_j`.
    mu: Vec<f64>,
    nu: Vec<f64>,
    mu_tilde: Vec<f64>,
    a_previous: Vec<f64>,
    c: Vec<f64>,
}

impl Coefficients {
    /// The coefficients of `stages ≥ 2` stages.
    pub fn new(stages: usize) -> Self {
        let s = stages.max(2);
        let sf = s as f64;
        let w0 = 1.0 + DAMPING / (sf * sf);
        let t1 = w0 * w0 - 1.0;
        let t2 = t1.sqrt();
        let arg = sf * (w0 + t2).ln();
        let w1 = arg.sinh() * t1 / (arg.cosh() * sf * t2 - w0 * arg.sinh());
        let (mut mu, mut nu, mut mu_tilde, mut a_previous, mut c) =
            (vec![0.0; s + 1], vec![0.0; s + 1], vec![0.0; s + 1], vec![0.0; s + 1], vec![0.0; s + 1]);
        // b_0 = b_1 = b_2 = 1/(2 w0)²; T_0 = 1, T_1 = w0
        let b1 = 1.0 / (4.0 * w0 * w0);
        let (mut b_jm1, mut b_jm2) = (b1, b1);
        mu_tilde[1] = w1 * b1;
        c[1] = mu_tilde[1];
        let (mut z_jm1, mut z_jm2) = (w0, 1.0);
        let (mut dz_jm1, mut dz_jm2) = (1.0, 0.0);
        let (mut d2z_jm1, mut d2z_jm2) = (0.0, 0.0);
        let mut b_j = b1;
        let mut z_j = w0;
        for j in 2..=s {
            z_j = 2.0 * w0 * z_jm1 - z_jm2;
            let dz_j = 2.0 * w0 * dz_jm1 - dz_jm2 + 2.0 * z_jm1;
            let d2z_j = 2.0 * w0 * d2z_jm1 - d2z_jm2 + 4.0 * dz_jm1;
            b_j = d2z_j / (dz_j * dz_j);
            let a = 1.0 - z_jm1 * b_jm1;
            mu[j] = 2.0 * w0 * b_j / b_jm1;
            nu[j] = -b_j / b_jm2;
            mu_tilde[j] = mu[j] * w1 / w0;
            a_previous[j] = a;
            c[j] = mu[j] * c[j - 1] + nu[j] * c[j - 2] + mu_tilde[j] * (1.0 - a);
            (b_jm2, b_jm1) = (b_jm1, b_j);
            (z_jm2, z_jm1) = (z_jm1, z_j);
            (dz_jm2, dz_jm1) = (dz_jm1, dz_j);
            (d2z_jm2, d2z_jm1) = (d2z_jm1, d2z_j);
        }
        Self { stages: s, w0, w1, b_s: b_j, t_s: z_j, mu, nu, mu_tilde, a_previous, c }
    }

    /// The stages a step of size `h` needs at spectral radius `rho` (published rule):
    /// `s = 1 + ⌊√(1 + 1.54 h ρ)⌋`, at least 2.
    pub fn stages_for(h: f64, rho: f64) -> usize {
        let s = 1.0 + (1.0 + 1.54 * h * rho.max(0.0)).sqrt().floor();
        if s.is_finite() && s < 1e9 {
            (s as usize).max(2)
        } else {
            usize::MAX
        }
    }

    /// `β_s = (1 + w0)/w1`: the real stability interval is `[−β_s, 0]`.
    pub fn stability_boundary(&self) -> f64 {
        (1.0 + self.w0) / self.w1
    }

    /// `c_j`, the time of stage `j` within the step in units of `h` (`c_s = 1`).
    pub fn stage_time(&self, j: usize) -> f64 {
        self.c[j]
    }

    /// The stability polynomial `R_s(z)` of the scheme: the stage recurrence on `y' = λy`,
    /// `y_0 = 1`, `z = hλ`.
    pub fn stability_polynomial(&self, z: f64) -> f64 {
        let (mut y_jm2, mut y_jm1) = (1.0, 1.0 + self.mu_tilde[1] * z);
        for j in 2..=self.stages {
            let y_j = (1.0 - self.mu[j] - self.nu[j])
                + self.mu[j] * y_jm1
                + self.nu[j] * y_jm2
                + self.mu_tilde[j] * z * (y_jm1 - self.a_previous[j]);
            (y_jm2, y_jm1) = (y_jm1, y_j);
        }
        y_jm1
    }

    /// The published closed form `P_s(z) = a_s + b_s T_s(w0 + w1 z)`, `a_s = 1 − b_s T_s(w0)`.
    pub fn published_polynomial(&self, z: f64) -> f64 {
        let a_s = 1.0 - self.b_s * self.t_s;
        a_s + self.b_s * chebyshev(self.stages, self.w0 + self.w1 * z)
    }
}

/// `T_s(x)` by its three-term recurrence.
pub fn chebyshev(s: usize, x: f64) -> f64 {
    let (mut t_jm2, mut t_jm1) = (1.0, x);
    if s == 0 {
        return 1.0;
    }
    for _ in 2..=s {
        let t = 2.0 * x * t_jm1 - t_jm2;
        (t_jm2, t_jm1) = (t_jm1, t);
    }
    t_jm1
}

/// The integrator's state: plain data, checkpointed with the protocol that owns it.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct RkcState {
    /// The reference configuration `r⁰` (wrapped, at box strain `γ_ref`).
    pub reference: Configuration,
    /// `γ(t_ref)` of the strain history at the reference.
    pub reference_strain: f64,
    /// The time `t_n` reached.
    pub time: f64,
    /// `u_j(t_n)`, the displacement from the reference in the convected coordinates (module docs).
    pub displacement: Vec<[f64; 2]>,
    /// Absolute tolerance of the RMS local error per step (units `D_S`).
    pub tolerance: f64,
    /// The step the controller proposes next (`None` before the first).
    proposed_step: Option<f64>,
    /// The previous accepted step and its error (for the controller).
    previous_step: f64,
    previous_error: f64,
    /// Steps accepted and rejected.
    pub accepted: u64,
    pub rejected: u64,
    /// Force evaluations done by the integrator.
    pub force_evaluations: u64,
    /// Most stages used by one step.
    pub max_stages: u64,
}

impl RkcState {
    /// A state at time `time` on the reference `reference` (where the history reads
    /// `reference_strain`), with no displacement yet.
    pub fn new(reference: Configuration, reference_strain: f64, time: f64, tolerance: f64) -> Self {
        let n = reference.len();
        Self {
            reference,
            reference_strain,
            time,
            displacement: vec![[0.0; 2]; n],
            tolerance,
            proposed_step: None,
            previous_step: 0.0,
            previous_error: 0.0,
            accepted: 0,
            rejected: 0,
            force_evaluations: 0,
            max_stages: 0,
        }
    }
}

/// Places `r = A(Δγ)(r⁰ + u)` into `out`, box strain advanced by `Δγ`, positions wrapped.
fn place(reference: &Configuration, u: &[[f64; 2]], dgamma: f64, out: &mut Configuration) {
    out.positions.clear();
    out.positions.extend(reference.positions.iter().zip(u).map(|(r, u)| {
        let y = r[1] + u[1];
        [r[0] + u[0] + dgamma * y, y]
    }));
    if out.diameters.len() != reference.diameters.len() {
        out.diameters.clone_from(&reference.diameters);
    }
    out.cell = reference.cell;
    out.cell.add_strain(dgamma);
    out.wrap_positions();
}

/// `f = A(Δγ)⁻¹ F`: the rate of the convected displacement.
fn convected(forces: &[[f64; 2]], dgamma: f64, f: &mut [[f64; 2]]) {
    for (f, g) in f.iter_mut().zip(forces) {
        *f = [g[0] - dgamma * g[1], g[1]];
    }
}

/// The RKC integrator's workspace (buffers, the current configuration and forces); the state
/// is [`RkcState`].
#[derive(Clone, Debug, Default)]
pub struct Rkc {
    /// The configuration at `t_n`.
    current: Configuration,
    /// `F` at `t_n` (lab frame) and its evaluation.
    forces: Vec<[f64; 2]>,
    evaluation: Evaluation,
    /// `f_n = A⁻¹ F` at `t_n`.
    rate: Vec<[f64; 2]>,
    /// ρ bound at `t_n`.
    rho: f64,
    // scratch
    trial: Configuration,
    trial_forces: Vec<[f64; 2]>,
    trial_rate: Vec<[f64; 2]>,
    y_jm1: Vec<[f64; 2]>,
    y_jm2: Vec<[f64; 2]>,
    y_j: Vec<[f64; 2]>,
    coefficients: Option<Coefficients>,
    /// `(t_n, h)` of the step just accepted (`None` after [`Rkc::begin`]): its start `u_n`,
    /// `f_n` are in `y_j`, `trial_rate` until the next attempt.
    step_start: Option<(f64, f64)>,
    /// Dense output: the interpolated displacement, its configuration and forces.
    dense_displacement: Vec<[f64; 2]>,
    dense_configuration: Configuration,
    dense_forces: Vec<[f64; 2]>,
}

/// What one attempted step gives.
struct Attempt {
    error: f64,
    evaluation: Evaluation,
}

impl Rkc {
    /// A workspace; its buffers grow on first use.
    pub fn new() -> Self {
        Self::default()
    }

    /// The configuration at the time reached.
    pub fn configuration(&self) -> &Configuration {
        &self.current
    }

    /// The forces `F_j` (lab frame) at the time reached.
    pub fn forces(&self) -> &[[f64; 2]] {
        &self.forces
    }

    /// The evaluation (energy, stress, pressure) at the time reached.
    pub fn evaluation(&self) -> Evaluation {
        self.evaluation
    }

    /// The spectral-radius bound in use.
    pub fn spectral_radius(&self) -> f64 {
        self.rho
    }

    /// Places the state's configuration at its time and evaluates its forces and `ρ` (call on a
    /// fresh neighbour list at the start of every unit of work, as the Euler protocols do, so
    /// that a resumed run repeats exactly what an uninterrupted one did).
    pub fn begin<F: ForceField + SpectralBound, S: StrainHistory>(
        &mut self,
        field: &mut F,
        state: &mut RkcState,
        history: &S,
    ) -> Evaluation {
        let dgamma = history.strain(state.time) - state.reference_strain;
        place(&state.reference, &state.displacement, dgamma, &mut self.current);
        let n = self.current.len();
        for b in [&mut self.forces, &mut self.rate, &mut self.trial_forces, &mut self.trial_rate] {
            b.resize(n, [0.0; 2]);
        }
        self.evaluation = field.evaluate(&self.current, &mut self.forces);
        state.force_evaluations += 1;
        convected(&self.forces, dgamma, &mut self.rate);
        self.rho = field.spectral_radius_bound(&self.current);
        self.step_start = None;
        self.evaluation
    }

    /// Makes the configuration reached the new reference (`u = 0`); the forces stay valid.
    pub fn rebase<S: StrainHistory>(&mut self, state: &mut RkcState, history: &S) {
        state.reference.clone_from(&self.current);
        state.reference_strain = history.strain(state.time);
        state.displacement.iter_mut().for_each(|u| *u = [0.0; 2]);
        self.rate.clone_from(&self.forces);
        self.step_start = None;
    }

    /// Integrates from `state.time` to exactly `target` (≥ the time reached) with error control;
    /// returns the evaluation at `target`. [`Self::begin`] must have been called for this state.
    pub fn advance_to<F: ForceField + SpectralBound, S: StrainHistory>(
        &mut self,
        field: &mut F,
        state: &mut RkcState,
        history: &S,
        target: f64,
    ) -> Result<Evaluation, KernelError> {
        while state.time < target {
            self.step_toward(field, state, history, target)?;
        }
        Ok(self.evaluation)
    }

    /// One accepted step from `state.time` toward `target` (rejected attempts retried smaller),
    /// landing exactly on `target` when it is within reach; returns the evaluation at the step's
    /// end (nothing is done when `target` is reached already). Between two calls the step just
    /// taken is available for dense output ([`Self::evaluate_within_step`]).
    pub fn step_toward<F: ForceField + SpectralBound, S: StrainHistory>(
        &mut self,
        field: &mut F,
        state: &mut RkcState,
        history: &S,
        target: f64,
    ) -> Result<Evaluation, KernelError> {
        if state.time >= target {
            return Ok(self.evaluation);
        }
        let remaining = target - state.time;
        let mut h = match state.proposed_step {
            Some(h) => h,
            None => self.initial_step(field, state, history, remaining),
        };
        loop {
            let mut last = false;
            if 1.1 * h >= remaining {
                h = remaining;
                last = true;
            }
            let mut s = Coefficients::stages_for(h, self.rho);
            if s > MAX_STAGES {
                s = MAX_STAGES;
                h = ((s * s - 1) as f64) / (1.54 * self.rho);
                last = false;
            }
            let h_min = 10.0 * f64::EPSILON * state.time.abs().max((state.time + h).abs());
            if h < h_min || !h.is_finite() {
                return Err(KernelError::StepSizeUnderflow { time: state.time, step: h });
            }
            let attempt = self.attempt(field, state, history, h, s);
            if attempt.error.is_nan() || attempt.error > 1.0 {
                // rejected (a non-finite error counts as a large one)
                state.rejected += 1;
                let err = if attempt.error.is_finite() { attempt.error } else { 1e3 };
                h *= 0.8 / err.cbrt();
                continue;
            }
            // accepted: the trial becomes the state; the step's start (u_n in `y_j`, f_n in
            // `trial_rate`) stays for dense output until the next attempt
            state.accepted += 1;
            self.step_start = Some((state.time, h));
            state.time = if last { target } else { state.time + h };
            std::mem::swap(&mut state.displacement, &mut self.y_j);
            std::mem::swap(&mut self.current, &mut self.trial);
            std::mem::swap(&mut self.forces, &mut self.trial_forces);
            std::mem::swap(&mut self.rate, &mut self.trial_rate);
            self.evaluation = attempt.evaluation;
            self.rho = field.spectral_radius_bound(&self.current);
            let err = attempt.error;
            let mut fac: f64 = 10.0;
            if state.accepted == 1 || state.previous_step == 0.0 {
                let t = err.cbrt();
                if 0.8 < fac * t {
                    fac = 0.8 / t;
                }
            } else {
                let t1 = 0.8 * h * state.previous_error.cbrt();
                let t2 = state.previous_step * err.powf(2.0 / 3.0);
                if t1 < fac * t2 {
                    fac = t1 / t2;
                }
            }
            state.proposed_step = Some(fac.max(0.1) * h);
            state.previous_error = err;
            state.previous_step = h;
            return Ok(self.evaluation);
        }
    }

    /// [`Self::step_toward`] trying the whole way to `target` first, whatever step the controller
    /// proposes (a step sequence followed from elsewhere, such as the cycle before); a failed try
    /// is split as every rejected step is.
    pub fn step_to<F: ForceField + SpectralBound, S: StrainHistory>(
        &mut self,
        field: &mut F,
        state: &mut RkcState,
        history: &S,
        target: f64,
    ) -> Result<Evaluation, KernelError> {
        if state.time < target {
            state.proposed_step = Some(target - state.time);
        }
        self.step_toward(field, state, history, target)
    }

    /// Dense output: evaluates the configuration at time `t` inside the step just taken by
    /// [`Self::step_toward`], `t_n ≤ t ≤ t_{n+1}`, placed from the cubic Hermite interpolant of the
    /// displacement through `u_n`, `u_{n+1}` and their rates `f_n`, `f_{n+1}` (the dense output of
    /// the published code; third order, so it keeps the scheme's second order). With
    /// `θ = (t − t_n)/h`:
    /// `u(t) = (1−θ)²(1+2θ) u_n + θ²(3−2θ) u_{n+1} + h θ(1−θ)² f_n − h θ²(1−θ) f_{n+1}`.
    /// One force evaluation, counted in `force_evaluations`; the configuration and the
    /// displacement are then [`Self::dense_configuration`] and [`Self::dense_displacement`].
    /// `None` when no step was taken since [`Self::begin`] or `t` is outside it.
    pub fn evaluate_within_step<F: ForceField, S: StrainHistory>(
        &mut self,
        field: &mut F,
        state: &mut RkcState,
        history: &S,
        t: f64,
    ) -> Option<Evaluation> {
        let (t_n, h) = self.step_start?;
        if !(t_n..=state.time).contains(&t) || h <= 0.0 {
            return None;
        }
        let theta = (t - t_n) / h;
        let (a, b) = ((1.0 - theta) * (1.0 - theta), theta * theta);
        let (w_start, w_end) = (a * (1.0 + 2.0 * theta), b * (3.0 - 2.0 * theta));
        let (v_start, v_end) = (h * theta * (1.0 - theta) * (1.0 - theta), -h * b * (1.0 - theta));
        self.dense_displacement.clear();
        let start = self.y_j.iter().zip(&self.trial_rate);
        let end = state.displacement.iter().zip(&self.rate);
        self.dense_displacement.extend(start.zip(end).map(|((u0, f0), (u1, f1))| {
            let x = |d: usize| w_start * u0[d] + w_end * u1[d] + v_start * f0[d] + v_end * f1[d];
            [x(0), x(1)]
        }));
        let dgamma = history.strain(t) - state.reference_strain;
        place(&state.reference, &self.dense_displacement, dgamma, &mut self.dense_configuration);
        self.dense_forces.resize(self.dense_configuration.len(), [0.0; 2]);
        state.force_evaluations += 1;
        Some(field.evaluate(&self.dense_configuration, &mut self.dense_forces))
    }

    /// The configuration of the last [`Self::evaluate_within_step`].
    pub fn dense_configuration(&self) -> &Configuration {
        &self.dense_configuration
    }

    /// The displacement from the reference (convected coordinates) of the last
    /// [`Self::evaluate_within_step`].
    pub fn dense_displacement(&self) -> &[[f64; 2]] {
        &self.dense_displacement
    }

    /// The published initial step: `h = min(remaining, 1/ρ)`, refined by an estimate of the
    /// second derivative from one extra evaluation.
    fn initial_step<F: ForceField + SpectralBound, S: StrainHistory>(
        &mut self,
        field: &mut F,
        state: &mut RkcState,
        history: &S,
        remaining: f64,
    ) -> f64 {
        let mut h = remaining;
        if self.rho * h > 1.0 {
            h = 1.0 / self.rho;
        }
        let t = state.time + h;
        let dgamma = history.strain(t) - state.reference_strain;
        self.y_j.clear();
        self.y_j.extend(state.displacement.iter().zip(&self.rate).map(|(u, f)| [u[0] + h * f[0], u[1] + h * f[1]]));
        place(&state.reference, &self.y_j, dgamma, &mut self.trial);
        field.evaluate(&self.trial, &mut self.trial_forces);
        state.force_evaluations += 1;
        convected(&self.trial_forces, dgamma, &mut self.trial_rate);
        let sum: f64 = self
            .trial_rate
            .iter()
            .zip(&self.rate)
            .map(|(a, b)| {
                let (x, y) = ((a[0] - b[0]) / state.tolerance, (a[1] - b[1]) / state.tolerance);
                x * x + y * y
            })
            .sum();
        let est = h * (sum / (2 * self.rate.len()).max(1) as f64).sqrt();
        if 0.1 * h < remaining * est.sqrt() {
            0.1 * h / est.sqrt()
        } else {
            remaining
        }
    }

    /// One step of size `h` with `s` stages from the state (not applied): the result lands in
    /// `y_j`, `trial`, `trial_forces`, `trial_rate`; returns the weighted RMS error.
    fn attempt<F: ForceField + SpectralBound, S: StrainHistory>(
        &mut self,
        field: &mut F,
        state: &mut RkcState,
        history: &S,
        h: f64,
        s: usize,
    ) -> Attempt {
        if self.coefficients.as_ref().map(|c| c.stages) != Some(s) {
            self.coefficients = Some(Coefficients::new(s));
        }
        let c = self.coefficients.take().expect("set above");
        let u0 = &state.displacement;
        let f0 = &self.rate;
        let t = state.time;
        self.y_jm2.clone_from(u0);
        self.y_jm1.clear();
        let m1 = h * c.mu_tilde[1];
        self.y_jm1.extend(u0.iter().zip(f0).map(|(u, f)| [u[0] + m1 * f[0], u[1] + m1 * f[1]]));
        self.y_j.resize(u0.len(), [0.0; 2]);
        for j in 2..=s {
            let tj = t + h * c.c[j - 1];
            let dgamma = history.strain(tj) - state.reference_strain;
            place(&state.reference, &self.y_jm1, dgamma, &mut self.trial);
            field.evaluate(&self.trial, &mut self.trial_forces);
            convected(&self.trial_forces, dgamma, &mut self.trial_rate);
            let (mu, nu, mt, a) = (c.mu[j], c.nu[j], h * c.mu_tilde[j], c.a_previous[j]);
            let w = 1.0 - mu - nu;
            let stages = self.y_jm1.iter().zip(&self.y_jm2).zip(self.trial_rate.iter().zip(f0));
            for ((y, u), ((y1, y2), (g, f))) in self.y_j.iter_mut().zip(u0).zip(stages) {
                let x = |d: usize| w * u[d] + mu * y1[d] + nu * y2[d] + mt * (g[d] - a * f[d]);
                *y = [x(0), x(1)];
            }
            if j < s {
                std::mem::swap(&mut self.y_jm2, &mut self.y_jm1);
                std::mem::swap(&mut self.y_jm1, &mut self.y_j);
            }
        }
        // f_{n+1} at the step's end (it is also the next step's f_n)
        let t1 = t + h;
        let dgamma = history.strain(t1) - state.reference_strain;
        place(&state.reference, &self.y_j, dgamma, &mut self.trial);
        let evaluation = field.evaluate(&self.trial, &mut self.trial_forces);
        convected(&self.trial_forces, dgamma, &mut self.trial_rate);
        state.force_evaluations += s as u64;
        state.max_stages = state.max_stages.max(s as u64);
        let mut sum = 0.0;
        for ((u, y), (f, g)) in u0.iter().zip(&self.y_j).zip(f0.iter().zip(&self.trial_rate)) {
            for d in [0, 1] {
                let e = (0.8 * (u[d] - y[d]) + 0.4 * h * (f[d] + g[d])) / state.tolerance;
                sum += e * e;
            }
        }
        self.coefficients = Some(c);
        Attempt { error: (sum / (2 * u0.len()).max(1) as f64).sqrt(), evaluation }
    }

    /// One step of fixed size `h` and `s` stages, applied whatever its error (for convergence
    /// studies of the scheme itself); returns the evaluation at its end.
    pub fn fixed_step<F: ForceField + SpectralBound, S: StrainHistory>(
        &mut self,
        field: &mut F,
        state: &mut RkcState,
        history: &S,
        h: f64,
        s: usize,
    ) -> Evaluation {
        let attempt = self.attempt(field, state, history, h, s);
        self.step_start = Some((state.time, h));
        state.time += h;
        std::mem::swap(&mut state.displacement, &mut self.y_j);
        std::mem::swap(&mut self.current, &mut self.trial);
        std::mem::swap(&mut self.forces, &mut self.trial_forces);
        std::mem::swap(&mut self.rate, &mut self.trial_rate);
        self.evaluation = attempt.evaluation;
        self.evaluation
    }
}
