//! Vibrational analysis (paper, Appendix B and Fig 7): the modes of the dynamical matrix of one
//! configuration, the spectra `ρ(λ)` and `D(Ω)`, the mode weights `A(λ)`, `B(λ)` of a step
//! strain, the harmonic predictions `ΔG(t)`, `ΔE(t)` (eqns B6, B7), and linear response from the
//! modes alone (`G_aff`, `G_qs`, `G*(ω)`, `G(t)`).
//!
//! Data flow: configuration → [`HarmonicExpansion`] (kernel: `H`, `Ξ`, `∂²W/∂γ²`, rattlers
//! removed) → [`eigendecompose`] (faer 0.24 self-adjoint EVD, eigenvalues ascending) →
//! [`VibrationalAnalysis`] (translation modes identified, projections `ξ_k = e_k·Ξ`) → spectra,
//! moduli, and with a [`StepData`] the step's mode amplitudes `c_k(0) = u(0)·e_k`.
//!
//! Conventions: overdamped dynamics with `ζ = 1` (time in `t0`); `Ξ = ∂²W/∂s∂γ = L² ∂σ/∂r` (see
//! `kernel::hessian`); `σ = L⁻² ∂U/∂γ`, `G(t) = σ(t)/γ` as in the step protocol; energies per
//! particle `E = U/N` with `N` every particle (rattlers included), as the step protocol records.
//! Modes: the two with the largest weight on the uniform translations are the translation modes;
//! "active" modes are all others with `λ > zero_tolerance` (the pseudo-inverse `H⁺` and every
//! sum run over them). In linear response, with `ξ_k = e_k·Ξ`:
//! - `G_aff = L⁻² ∂²U/∂γ²`, `G_qs = L⁻² (∂²W/∂γ² − Σ ξ_k²/λ_k)`,
//! - `G*(ω) = L⁻² [∂²W/∂γ² − Σ ξ_k²/(λ_k + iω)]`, `G(t) = G_qs + L⁻² Σ (ξ_k²/λ_k) e^{−λ_k t}`;
//! - after a step `γ`: `u(0) = r(0⁺) − r_eq` (minimum image), `c_k = u(0)·e_k`,
//!   `A_k = L⁻² ξ_k c_k` (the paper's `A = (Ξ_xy·e)(u(0)·e)`, `Ξ_xy = L⁻² Ξ`), `B_k = c_k²`,
//!   `ΔG(t) = γ⁻¹ Σ A_k e^{−λ_k t}` (B6 divided by γ) and `ΔE(t) = (2N)⁻¹ Σ λ_k B_k e^{−2λ_k t}`
//!   (B7 per particle). The step protocol integrates by explicit Euler at `Δt`, whose exact
//!   linear solution has `(1 − λΔt)^{t/Δt}` in place of `e^{−λt}`; [`Propagator::Euler`] gives
//!   that version, the one to compare with a simulation point by point.
//!
//! Rattlers: `H` and `Ξ` cover the backbone (rattlers and their contacts removed), and so does
//! `∂²W/∂γ²` in `G_qs`, `G*` and `G(t)`; `G_aff` is reported both over the backbone
//! ([`VibrationalAnalysis::affine_modulus`], the modes' `G(0)`) and over every contact. A
//! rattler's contact carries no load (its force is below the minimiser's tolerance), so it adds
//! nothing to `G_qs`; its `κ` term in `∂²U/∂γ²` is one-sided under a finite step (it counts only
//! if the step closes the contact), which is why the backbone value is the modes' `G(0)`.

use super::parameters::{Count, ParameterError, Parameters, Range};
use super::prepare::{PrepareParameters, OFFSET};
use super::step::STRAIN;
use super::table::{Axis, Grid, TableGrid};
use super::{Advance, Axes, CampaignRole, Cost, Example, GridPoint, Protocol, ProtocolError, Series, StateMachine};
use crate::kernel::hessian::{HarmonicExpansion, Rattlers};
use crate::kernel::{Configuration, SoftSpherePotential};
use crate::protocol::step::StepResult;
use faer::dyn_stack::{MemBuffer, MemStack};
use faer::linalg::evd::{self_adjoint_evd, self_adjoint_evd_scratch, ComputeEigenvectors, SelfAdjointEvdParams};
use faer::{MatMut, MatRef, Par, Spec};
use thiserror::Error;

/// Failures of the vibrational analysis.
#[derive(Debug, Error, Clone, PartialEq)]
pub enum ModesError {
    /// The eigensolver did not converge.
    #[error("self-adjoint eigendecomposition of the {dim}×{dim} Hessian did not converge")]
    NoConvergence { dim: usize },
    /// Fewer than two particles left after removing rattlers.
    #[error("the packing has {n_backbone} non-rattlers: no modes to analyse")]
    NoBackbone { n_backbone: usize },
    /// The step data are inconsistent with the analysed configuration.
    #[error("step data: {0}")]
    Step(String),
}

/// Parameters of the analysis.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ModeParameters {
    /// Pair potential.
    pub potential: SoftSpherePotential,
    /// `|λ| <` this is a zero mode, 1e-10 (`ε/D_S²`; the threshold the mode tests use).
    pub zero_tolerance: f64,
    /// Rattlers removed (default) or kept.
    pub rattlers: Rattlers,
    /// Log bins per decade of `λ` (and of `Ω`) for the binned spectra, 10.
    pub bins_per_decade: u32,
    /// Threads of the eigensolver: 1 = sequential (default; bitwise reproducible), 0 = all.
    pub threads: usize,
}

impl Default for ModeParameters {
    fn default() -> Self {
        Self {
            potential: SoftSpherePotential::default(),
            zero_tolerance: 1e-10,
            rattlers: Rattlers::Remove,
            bins_per_decade: 10,
            threads: 1,
        }
    }
}

impl ModeParameters {
    /// Checks the fields (the error names the field and the allowed range): 1 ≤
    /// `bins_per_decade` ≤ 100, 0 < `zero_tolerance` < 1.
    pub fn validate(&self) -> Result<(), ParameterError> {
        Count::between(1, 100).check("bins_per_decade", u64::from(self.bins_per_decade))?;
        Range::open(0.0, 1.0).check("zero_tolerance", self.zero_tolerance)?;
        Ok(())
    }
}

fn parallelism(threads: usize) -> Par {
    if threads == 1 {
        Par::Seq
    } else {
        Par::rayon(threads)
    }
}

/// Eigenvalues (ascending) and eigenvectors (column-major, column `k` is `e_k`, unit norm) of
/// the symmetric `dim × dim` column-major matrix `a` (only its lower triangle is read).
pub fn eigendecompose(a: &[f64], dim: usize, threads: usize) -> Result<(Vec<f64>, Vec<f64>), ModesError> {
    assert_eq!(a.len(), dim * dim, "matrix size");
    let par = parallelism(threads);
    let a = MatRef::from_column_major_slice(a, dim, dim);
    let mut s = faer::diag::Diag::<f64>::zeros(dim);
    // the eigenvectors are written straight into the returned vector (no second dim² copy)
    let mut vectors = vec![0.0; dim * dim];
    let u = MatMut::from_column_major_slice_mut(&mut vectors, dim, dim);
    let params: Spec<SelfAdjointEvdParams, f64> = Default::default();
    let mut buf = MemBuffer::new(self_adjoint_evd_scratch::<f64>(dim, ComputeEigenvectors::Yes, par, params));
    self_adjoint_evd(a, s.as_mut(), Some(u), par, MemStack::new(&mut buf), params)
        .map_err(|_| ModesError::NoConvergence { dim })?;
    let values: Vec<f64> = (0..dim).map(|i| s.column_vector()[i]).collect();
    Ok((values, vectors))
}

/// A binned function on log-spaced bins.
#[derive(Clone, Debug, PartialEq)]
pub struct Binned {
    /// Bin edges (`len + 1`), `10^{i/per_decade}`.
    pub edges: Vec<f64>,
    /// Geometric bin centres.
    pub centers: Vec<f64>,
    /// Values per bin (`NaN` for a mean over an empty bin).
    pub values: Vec<f64>,
    /// Number of modes per bin.
    pub counts: Vec<usize>,
}

/// Log bins aligned on `10^{i/per_decade}` that cover `[lo, hi]` (`0 < lo ≤ hi`).
fn log_edges(lo: f64, hi: f64, per_decade: u32) -> Vec<f64> {
    let p = per_decade as f64;
    let first = (lo.log10() * p).floor() as i64;
    let mut last = (hi.log10() * p).ceil() as i64;
    if last <= first {
        last = first + 1;
    }
    let mut edges: Vec<f64> = (first..=last).map(|i| 10f64.powf(i as f64 / p)).collect();
    // powf may round an edge past an end point that lies exactly on it
    edges[0] = edges[0].min(lo);
    let n = edges.len();
    edges[n - 1] = edges[n - 1].max(hi);
    edges
}

fn bin_of(edges: &[f64], x: f64) -> Option<usize> {
    if !(x >= edges[0] && x <= edges[edges.len() - 1]) {
        return None;
    }
    // first edge > x, minus one; x on the last edge goes to the last bin
    let i = edges.partition_point(|&e| e <= x);
    Some(i.saturating_sub(1).min(edges.len() - 2))
}

/// Histogram of `xs` on `edges`: counts and `count / (width · norm)`.
fn density(xs: &[f64], edges: Vec<f64>, norm: f64) -> Binned {
    let nb = edges.len() - 1;
    let mut counts = vec![0usize; nb];
    for &x in xs {
        if let Some(b) = bin_of(&edges, x) {
            counts[b] += 1;
        }
    }
    let values = (0..nb).map(|b| counts[b] as f64 / ((edges[b + 1] - edges[b]) * norm)).collect();
    let centers = (0..nb).map(|b| (edges[b] * edges[b + 1]).sqrt()).collect();
    Binned { edges, centers, values, counts }
}

/// Mean of `ys` over the `xs` in each bin.
fn bin_means(xs: &[f64], ys: &[f64], edges: Vec<f64>) -> Binned {
    let nb = edges.len() - 1;
    let mut counts = vec![0usize; nb];
    let mut sums = vec![0.0; nb];
    for (&x, &y) in xs.iter().zip(ys) {
        if let Some(b) = bin_of(&edges, x) {
            counts[b] += 1;
            sums[b] += y;
        }
    }
    let values = (0..nb).map(|b| if counts[b] == 0 { f64::NAN } else { sums[b] / counts[b] as f64 }).collect();
    let centers = (0..nb).map(|b| (edges[b] * edges[b + 1]).sqrt()).collect();
    Binned { edges, centers, values, counts }
}

/// The spectra of an ensemble of configurations (the seeds of one grid point) on common log
/// bins (paper, Appendix B, eqns B6 and B7): every sample's modes land in the same bins, which
/// are aligned on `10^{i/per_decade}` and span the ensemble's whole `λ` range; an empty bin is
/// a zero of the density, not a missing point, so no sample's own lowest bin (which holds at
/// least its lowest mode by construction) is averaged on its own.
/// - `ρ(λ) = Σ_s count_s(bin) / (width · Σ_s (d N_s − d))`, `N_s` every particle of sample `s`
///   (the paper's `(dN − d)⁻¹ Σ_k δ(λ − λ_k)`, averaged over the ensemble);
/// - `D(Ω)` the same on bins of `Ω = √λ`;
/// - `A(λ)`, `B(λ)`: the mean of `A_k`, `B_k` over every mode of the ensemble in the bin (NaN
///   where the bin is empty: a mean of nothing).
#[derive(Clone, Debug, PartialEq)]
pub struct EnsembleSpectra {
    pub eigenvalue_density: Binned,
    pub density_of_states: Binned,
    /// `A(λ)` (empty when no sample has step weights).
    pub a: Binned,
    /// `B(λ)`.
    pub b: Binned,
    /// Smallest active eigenvalue of the ensemble.
    pub lambda_min: f64,
    /// Samples pooled.
    pub samples: usize,
}

/// One sample's input to [`ensemble_spectra`]: its active eigenvalues, its particle number
/// `N` (rattlers included) and, for a step, the weights `A_k`, `B_k` of the same modes.
#[derive(Clone, Copy, Debug)]
pub struct SampleModes<'a> {
    pub eigenvalues: &'a [f64],
    pub n_particles: usize,
    pub a: Option<&'a [f64]>,
    pub b: Option<&'a [f64]>,
}

/// Pools the modes of `samples` on common log bins, `per_decade` per decade (see
/// [`EnsembleSpectra`]; `d = 2`). `None` when no sample has a positive eigenvalue.
pub fn ensemble_spectra(samples: &[SampleModes], per_decade: u32) -> Option<EnsembleSpectra> {
    let positive = |v: &&f64| **v > 0.0 && v.is_finite();
    let lo = samples.iter().flat_map(|s| s.eigenvalues.iter().filter(positive)).copied().fold(f64::INFINITY, f64::min);
    let hi = samples.iter().flat_map(|s| s.eigenvalues.iter().filter(positive)).copied().fold(0.0, f64::max);
    if !lo.is_finite() {
        return None;
    }
    let norm: f64 = samples.iter().map(|s| (2 * s.n_particles) as f64 - 2.0).sum();
    let all: Vec<f64> = samples.iter().flat_map(|s| s.eigenvalues.iter().filter(positive)).copied().collect();
    let omegas: Vec<f64> = all.iter().map(|l| l.sqrt()).collect();
    let weights = |picked: Vec<Option<&[f64]>>| {
        let (mut x, mut y) = (Vec::new(), Vec::new());
        for (s, w) in samples.iter().zip(picked) {
            if let Some(w) = w {
                for (l, v) in s.eigenvalues.iter().zip(w) {
                    if *l > 0.0 && l.is_finite() {
                        x.push(*l);
                        y.push(*v);
                    }
                }
            }
        }
        bin_means(&x, &y, log_edges(lo, hi, per_decade))
    };
    Some(EnsembleSpectra {
        eigenvalue_density: density(&all, log_edges(lo, hi, per_decade), norm),
        density_of_states: density(&omegas, log_edges(lo.sqrt(), hi.sqrt(), per_decade), norm),
        a: weights(samples.iter().map(|s| s.a).collect()),
        b: weights(samples.iter().map(|s| s.b).collect()),
        lambda_min: lo,
        samples: samples.len(),
    })
}

/// Time evolution of one overdamped mode (`ζ = 1`).
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Propagator {
    /// `e^{−λ t}`: the continuous dynamics, the paper's eqns B6, B7.
    Continuous,
    /// `(1 − λΔt)^{round(t/Δt)}`: the exact linear solution of explicit Euler at `Δt`, the
    /// integrator of the step protocol.
    Euler { dt: f64 },
}

impl Propagator {
    /// The factor multiplying a mode amplitude after time `t`.
    #[inline]
    pub fn factor(&self, lambda: f64, t: f64) -> f64 {
        match *self {
            Propagator::Continuous => (-lambda * t).exp(),
            Propagator::Euler { dt } => (1.0 - lambda * dt).powi((t / dt).round() as i32),
        }
    }
}

/// What a step strain contributes: its strain, `r(0⁺)`, `r_eq` and the simulated curves.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct StepData {
    /// Step strain `γ`.
    pub gamma: f64,
    /// `r(0⁺)`, right after the affine step.
    pub post_step: Configuration,
    /// `r(∞) = r_eq`, the relaxed configuration (its Hessian is the one analysed).
    pub relaxed: Configuration,
    /// Time grid of the simulation (units `t0`; first `0`, last the final state).
    pub time: Vec<f64>,
    /// Simulated `G(t)` on the grid.
    pub modulus: Vec<f64>,
    /// Simulated `E(t)` per particle on the grid.
    pub energy: Vec<f64>,
    /// Euler step of the simulation, when known.
    pub dt: Option<f64>,
}

impl From<&StepResult> for StepData {
    fn from(r: &StepResult) -> Self {
        Self {
            gamma: r.parameters.gamma,
            post_step: r.post_step.clone(),
            relaxed: r.relaxed.clone(),
            time: r.samples.iter().map(|s| s.time).collect(),
            modulus: r.samples.iter().map(|s| s.modulus).collect(),
            energy: r.samples.iter().map(|s| s.energy).collect(),
            dt: Some(r.parameters.dt),
        }
    }
}

/// Per-mode weights of a step strain and the harmonic predictions on the step's time grid.
#[derive(Clone, Debug, PartialEq)]
pub struct StepAnalysis {
    /// `c_k = u(0)·e_k` for every mode (ascending `λ`, translations included).
    pub amplitudes: Vec<f64>,
    /// `A_k = L⁻² ξ_k c_k` per active mode.
    pub a: Vec<f64>,
    /// `B_k = c_k²` per active mode.
    pub b: Vec<f64>,
    /// `A(λ)` binned (mean over modes per bin).
    pub a_binned: Binned,
    /// `B(λ)` binned.
    pub b_binned: Binned,
    /// Time grid (the simulation's).
    pub time: Vec<f64>,
    /// Simulated `ΔG(t) = G(t) − G(t_last)`.
    pub dg_simulated: Vec<f64>,
    /// Simulated `ΔE(t) = E(t) − E(t_last)`.
    pub de_simulated: Vec<f64>,
    /// Harmonic `ΔG(t)`, continuous dynamics (eqn B6 / γ).
    pub dg_harmonic: Vec<f64>,
    /// Harmonic `ΔE(t)` per particle, continuous dynamics (eqn B7 / N).
    pub de_harmonic: Vec<f64>,
    /// Harmonic `ΔG(t)` with the Euler propagator of the simulation (when `dt` is known).
    pub dg_harmonic_euler: Option<Vec<f64>>,
    /// Harmonic `ΔE(t)` with the Euler propagator.
    pub de_harmonic_euler: Option<Vec<f64>>,
    /// Norm of `u(0)` and of its part on the active modes (the rest is translation and the
    /// numerical noise of `r_eq`).
    pub displacement_norm: (f64, f64),
}

/// Binned spectra of one configuration.
#[derive(Clone, Debug, PartialEq)]
pub struct Spectra {
    /// `ρ(λ) = (dN − d)⁻¹ Σ_k δ(λ − λ_k)` on log bins of `λ` (`N` every particle).
    pub eigenvalue_density: Binned,
    /// `D(Ω)` on log bins of `Ω = √λ`, same normalisation (`ρ(λ) = D(Ω) dΩ/dλ`).
    pub density_of_states: Binned,
}

/// The modes of one configuration.
#[derive(Clone, Debug)]
pub struct VibrationalAnalysis {
    /// `H`, `Ξ` and the Born terms (backbone by default).
    pub expansion: HarmonicExpansion,
    /// Parameters used.
    pub parameters: ModeParameters,
    /// Eigenvalues, ascending (units `ε/D_S²`).
    pub eigenvalues: Vec<f64>,
    /// Eigenvectors, column-major, `dim × dim`.
    pub eigenvectors: Vec<f64>,
    /// Indices of the two translation modes.
    pub translation_modes: [usize; 2],
    /// Weight of each translation mode on the translation subspace (≈ 1).
    pub translation_weight: [f64; 2],
    /// `ξ_k = e_k·Ξ` for every mode.
    pub projections: Vec<f64>,
    /// `active[k]`: not a translation and `λ_k > zero_tolerance`.
    pub active: Vec<bool>,
}

impl VibrationalAnalysis {
    /// Assembles and diagonalises the dynamical matrix of `cfg`.
    pub fn new(cfg: &Configuration, parameters: ModeParameters) -> Result<Self, ModesError> {
        let expansion = HarmonicExpansion::new(cfg, parameters.potential, parameters.rattlers);
        Self::from_expansion(expansion, parameters)
    }

    /// Diagonalises an assembled expansion.
    ///
    /// The dense Hessian is consumed (`expansion.hessian` is left empty): after the
    /// decomposition only the eigenvectors are kept, so a job holds one `dim²` matrix.
    pub fn from_expansion(mut expansion: HarmonicExpansion, parameters: ModeParameters) -> Result<Self, ModesError> {
        let dim = expansion.dim;
        if expansion.n_included() < 2 {
            return Err(ModesError::NoBackbone { n_backbone: expansion.n_included() });
        }
        let hessian = std::mem::take(&mut expansion.hessian);
        let (eigenvalues, eigenvectors) = eigendecompose(&hessian, dim, parameters.threads)?;
        drop(hessian);
        let np = expansion.n_included() as f64;
        // weight of e_k on span{T_x, T_y}, T_a = (uniform unit displacement along a)/√N'
        let mut weight: Vec<(f64, usize)> = (0..dim)
            .map(|k| {
                let e = &eigenvectors[k * dim..(k + 1) * dim];
                let (mut sx, mut sy) = (0.0, 0.0);
                for i in 0..dim / 2 {
                    sx += e[2 * i];
                    sy += e[2 * i + 1];
                }
                ((sx * sx + sy * sy) / np, k)
            })
            .collect();
        weight.sort_by(|a, b| b.0.total_cmp(&a.0));
        let translation_modes = [weight[0].1.min(weight[1].1), weight[0].1.max(weight[1].1)];
        let translation_weight =
            if weight[0].1 < weight[1].1 { [weight[0].0, weight[1].0] } else { [weight[1].0, weight[0].0] };
        let projections =
            (0..dim).map(|k| dot(&eigenvectors[k * dim..(k + 1) * dim], &expansion.affine_force)).collect();
        let active =
            (0..dim).map(|k| !translation_modes.contains(&k) && eigenvalues[k] > parameters.zero_tolerance).collect();
        Ok(Self {
            expansion,
            parameters,
            eigenvalues,
            eigenvectors,
            translation_modes,
            translation_weight,
            projections,
            active,
        })
    }

    /// Number of modes `2N'`.
    pub fn n_modes(&self) -> usize {
        self.eigenvalues.len()
    }

    /// Eigenvector `e_k`.
    pub fn mode(&self, k: usize) -> &[f64] {
        let d = self.expansion.dim;
        &self.eigenvectors[k * d..(k + 1) * d]
    }

    /// Number of eigenvalues with `|λ| < zero_tolerance` (translations included).
    pub fn n_zero_modes(&self) -> usize {
        self.eigenvalues.iter().filter(|l| l.abs() < self.parameters.zero_tolerance).count()
    }

    /// Number of eigenvalues below `−zero_tolerance` (an unstable configuration).
    pub fn n_negative_modes(&self) -> usize {
        self.eigenvalues.iter().filter(|&&l| l < -self.parameters.zero_tolerance).count()
    }

    /// Smallest active eigenvalue (`NaN` when there is none).
    pub fn lowest_nonzero(&self) -> f64 {
        self.active_modes().map(|k| self.eigenvalues[k]).next().unwrap_or(f64::NAN)
    }

    /// Indices of the active modes, ascending `λ`.
    pub fn active_modes(&self) -> impl Iterator<Item = usize> + '_ {
        (0..self.n_modes()).filter(|&k| self.active[k])
    }

    fn inverse_area(&self) -> f64 {
        1.0 / (self.expansion.box_length * self.expansion.box_length)
    }

    /// `L⁻² ∂²W/∂γ²` over the backbone: the modes' `G(t = 0)` (units `ε/D_S²`).
    pub fn affine_modulus(&self) -> f64 {
        self.expansion.born * self.inverse_area()
    }

    /// `G_aff = L⁻² ∂²U/∂γ²` over every contact, rattlers' included.
    pub fn affine_modulus_all_contacts(&self) -> f64 {
        self.expansion.affine_modulus()
    }

    /// `G_qs = L⁻² (∂²W/∂γ² − Ξᵀ H⁺ Ξ)`.
    pub fn quasi_static_modulus(&self) -> f64 {
        let relax: f64 = self.active_modes().map(|k| self.projections[k].powi(2) / self.eigenvalues[k]).sum();
        (self.expansion.born - relax) * self.inverse_area()
    }

    /// `(G'(ω), G''(ω)) = L⁻² [∂²W/∂γ² − Σ ξ_k²/(λ_k + iω)]` (ζ = 1).
    pub fn complex_modulus(&self, omega: f64) -> (f64, f64) {
        let (mut re, mut im) = (self.expansion.born, 0.0);
        for k in self.active_modes() {
            let (l, x2) = (self.eigenvalues[k], self.projections[k].powi(2));
            let den = l * l + omega * omega;
            re -= x2 * l / den;
            im += x2 * omega / den;
        }
        (re * self.inverse_area(), im * self.inverse_area())
    }

    /// `G(t) = G_qs + L⁻² Σ (ξ_k²/λ_k) P_k(t)` with the mode propagator `P_k`.
    pub fn relaxation_modulus(&self, t: f64, propagator: Propagator) -> f64 {
        let mut g = self.quasi_static_modulus();
        for k in self.active_modes() {
            let l = self.eigenvalues[k];
            g += self.projections[k].powi(2) / l * propagator.factor(l, t) * self.inverse_area();
        }
        g
    }

    /// `ρ(λ)` and `D(Ω)` over the active modes, normalised by `dN − d` with `N` every
    /// particle, rattlers included, as the paper's `ρ(λ) = (dN − d)⁻¹ Σ_k δ(λ − λ_k)` (eqn B6).
    /// One sample's bins; an ensemble's are [`ensemble_spectra`].
    pub fn spectra(&self) -> Spectra {
        let lambdas: Vec<f64> = self.active_modes().map(|k| self.eigenvalues[k]).collect();
        let norm = (2 * self.expansion.n_particles - 2) as f64;
        let per = self.parameters.bins_per_decade;
        let (lo, hi) = match (lambdas.first(), lambdas.last()) {
            (Some(&lo), Some(&hi)) => (lo, hi),
            _ => (1.0, 10.0),
        };
        let omegas: Vec<f64> = lambdas.iter().map(|l| l.sqrt()).collect();
        Spectra {
            eigenvalue_density: density(&lambdas, log_edges(lo, hi, per), norm),
            density_of_states: density(&omegas, log_edges(lo.sqrt(), hi.sqrt(), per), norm),
        }
    }

    /// Projects a step strain onto the modes. The analysed configuration must be the step's
    /// `relaxed` one (same particles; its Hessian is `H(r_eq)`).
    pub fn step_analysis(&self, step: &StepData) -> Result<StepAnalysis, ModesError> {
        let n = self.expansion.n_particles;
        if step.post_step.len() != n || step.relaxed.len() != n {
            return Err(ModesError::Step(format!(
                "the step has {} particles, the analysed configuration {n}",
                step.post_step.len()
            )));
        }
        let u0 = self.expansion.displacement(&step.post_step, &step.relaxed);
        let amplitudes: Vec<f64> = (0..self.n_modes()).map(|k| dot(self.mode(k), &u0)).collect();
        let active: Vec<usize> = self.active_modes().collect();
        let lambdas: Vec<f64> = active.iter().map(|&k| self.eigenvalues[k]).collect();
        let ia = self.inverse_area();
        let a: Vec<f64> = active.iter().map(|&k| ia * self.projections[k] * amplitudes[k]).collect();
        let b: Vec<f64> = active.iter().map(|&k| amplitudes[k].powi(2)).collect();
        let (lo, hi) = (lambdas.first().copied().unwrap_or(1.0), lambdas.last().copied().unwrap_or(10.0));
        let per = self.parameters.bins_per_decade;
        let a_binned = bin_means(&lambdas, &a, log_edges(lo, hi, per));
        let b_binned = bin_means(&lambdas, &b, log_edges(lo, hi, per));
        let inv_n = 1.0 / n as f64;
        let predict = |p: Propagator| -> (Vec<f64>, Vec<f64>) {
            step.time
                .iter()
                .map(|&t| {
                    let (mut dg, mut de) = (0.0, 0.0);
                    for (i, &l) in lambdas.iter().enumerate() {
                        let f = p.factor(l, t);
                        dg += a[i] * f;
                        de += l * b[i] * f * f;
                    }
                    (dg / step.gamma, 0.5 * de * inv_n)
                })
                .unzip()
        };
        let (dg_harmonic, de_harmonic) = predict(Propagator::Continuous);
        let (dg_harmonic_euler, de_harmonic_euler) = match step.dt {
            Some(dt) => {
                let (g, e) = predict(Propagator::Euler { dt });
                (Some(g), Some(e))
            }
            None => (None, None),
        };
        let last = |v: &[f64]| *v.last().expect("non-empty time grid");
        let g_end = last(&step.modulus);
        let e_end = last(&step.energy);
        let norm_all = dot(&u0, &u0).sqrt();
        let norm_active = active.iter().map(|&k| amplitudes[k].powi(2)).sum::<f64>().sqrt();
        Ok(StepAnalysis {
            amplitudes,
            a,
            b,
            a_binned,
            b_binned,
            time: step.time.clone(),
            dg_simulated: step.modulus.iter().map(|g| g - g_end).collect(),
            de_simulated: step.energy.iter().map(|e| e - e_end).collect(),
            dg_harmonic,
            de_harmonic,
            dg_harmonic_euler,
            de_harmonic_euler,
            displacement_norm: (norm_all, norm_active),
        })
    }
}

fn dot(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| x * y).sum()
}

/// Names in the `modes` result file (`crate::io::records`) and of its scalar results.
pub mod names {
    /// Series: eigenvalues `λ_k`, ascending.
    pub const EIGENVALUES: &str = "eigenvalues";
    /// Series (with `--eigenvectors`): the eigenvectors, column-major.
    pub const EIGENVECTORS: &str = "eigenvectors";
    /// Series (with `--omega`): the angular frequencies `ω` of `G*(ω)`.
    pub const FREQUENCY: &str = "omega";
    /// Series (with `--omega`): `G'(ω)` of the harmonic approximation.
    pub const G_PRIME: &str = "g_prime";
    /// Series (with `--omega`): `G''(ω)`.
    pub const G_DOUBLE_PRIME: &str = "g_double_prime";
    /// Series (with a step whose `Δt` is known): harmonic `ΔG(t)` under the Euler propagator.
    pub const DG_HARMONIC_EULER: &str = "dg_harmonic_euler";
    /// Series: harmonic `ΔE(t)` under the Euler propagator.
    pub const DE_HARMONIC_EULER: &str = "de_harmonic_euler";
    /// Series: `ξ_k`, the projections of the affine force on the modes.
    pub const XI_PROJECTIONS: &str = "xi_projections";
    /// Series: the affine force `Ξ`.
    pub const AFFINE_FORCE: &str = "affine_force";
    /// Series: edges of the `λ` bins.
    pub const LAMBDA_EDGES: &str = "lambda_edges";
    /// Series: centres of the `λ` bins.
    pub const LAMBDA_CENTERS: &str = "lambda_centers";
    /// Series: `ρ(λ)` (eqn B6's normalisation, `dN − d`).
    pub const RHO_LAMBDA: &str = "rho_lambda";
    /// Series: edges of the `Ω` bins.
    pub const OMEGA_EDGES: &str = "omega_edges";
    /// Series: centres of the `Ω` bins.
    pub const OMEGA_CENTERS: &str = "omega_centers";
    /// Series: `D(Ω)`.
    pub const DOS_OMEGA: &str = "dos_omega";
    /// Series: `c_k = u(0)·e_k`.
    pub const MODE_AMPLITUDES: &str = "mode_amplitudes";
    /// Series: `λ_k` of the active modes.
    pub const LAMBDA_K: &str = "lambda_k";
    /// Series: `A_k` per active mode.
    pub const A_K: &str = "a_k";
    /// Series: `B_k` per active mode.
    pub const B_K: &str = "b_k";
    /// Series: `A(λ)` binned.
    pub const A_LAMBDA: &str = "a_lambda";
    /// Series: `B(λ)` binned.
    pub const B_LAMBDA: &str = "b_lambda";
    /// Series: the step's time grid.
    pub const TIME: &str = "time";
    /// Series: simulated `ΔG(t)`.
    pub const DG_SIMULATED: &str = "dg_simulated";
    /// Series: simulated `ΔE(t)`.
    pub const DE_SIMULATED: &str = "de_simulated";
    /// Series: harmonic `ΔG(t)` (eqn B6 / γ).
    pub const DG_HARMONIC: &str = "dg_harmonic";
    /// Series: harmonic `ΔE(t)` (eqn B7 / N).
    pub const DE_HARMONIC: &str = "de_harmonic";
    /// Series: `G(t)` of the modes (linear response).
    pub const G_T_MODES: &str = "g_t_modes";
    /// Attribute: particles `N`.
    pub const N_PARTICLES: &str = "n_particles";
    /// Attribute: `|λ|` below this is a zero mode.
    pub const ZERO_TOLERANCE: &str = "zero_tolerance";
    /// Attribute: log bins per decade of the spectra.
    pub const BINS_PER_DECADE: &str = "bins_per_decade";
    /// Attributes: indices of the two translation modes.
    pub const TRANSLATION_MODES: [&str; 2] = ["translation_mode_0", "translation_mode_1"];
    /// Attribute: `G_qs` of the modes (as the scalar [`G_QS_MODES`]).
    pub const G_QS: &str = "g_qs";
    /// Attribute: the Born term `∂²U/∂γ²`.
    pub const BORN: &str = "d2u_dgamma2";
    /// Scalar and attribute: the affine modulus `G_aff`.
    pub const G_AFF: &str = "g_aff";
    /// Scalar: `G_qs` of the modes (`G_aff − Σ ξ_k²/λ_k / L²`).
    pub const G_QS_MODES: &str = "g_qs_modes";
    /// Attribute: the number of modes, `2N` less the rattlers' degrees of freedom.
    pub const N_MODES: &str = "n_modes";
    /// Scalar and attribute: the lowest non-zero eigenvalue.
    pub const LOWEST_NONZERO: &str = "lowest_nonzero";
    /// Scalar and attribute: the number of zero modes.
    pub const N_ZERO_MODES: &str = "n_zero_modes";
}

/// Parameters of a vibrational-mode job (the step job at the same `(δφ, γ)` is its input).
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct ModesJobParameters {
    /// The step strain of the input (for display; the input key pins it).
    pub gamma: f64,
    /// Pair potential (the campaign's).
    pub potential: SoftSpherePotential,
}

impl Parameters for ModesJobParameters {
    fn validate(&self) -> Result<(), ParameterError> {
        super::step::STRAIN.check("gamma", self.gamma)?;
        super::prepare::ALPHA.check("alpha", self.potential.alpha)?;
        Ok(())
    }
}

/// A mode job as a state machine: one unit of work, the dense eigendecomposition of the step
/// job's relaxed configuration. A stop before it checkpoints the input; none is needed after.
#[derive(Clone, Debug, serde::Serialize, serde::Deserialize)]
pub struct ModesState {
    parameters: ModesJobParameters,
    step: StepData,
    done: bool,
}

/// The analysis of a mode job and the step it analysed.
pub struct ModesOutput {
    /// The modes of the step's relaxed configuration.
    pub analysis: VibrationalAnalysis,
    /// The step strain analysed.
    pub step: StepData,
}

impl StateMachine for ModesState {
    type Output = ModesOutput;
    const NAME: &'static str = <Modes as Protocol>::NAME;

    fn advance(&mut self) -> Result<Advance<ModesOutput>, ProtocolError> {
        let parameters = ModeParameters { potential: self.parameters.potential, ..ModeParameters::default() };
        let analysis = VibrationalAnalysis::new(&self.step.relaxed, parameters)?;
        self.done = true;
        Ok(Advance::Done(ModesOutput { analysis, step: self.step.clone() }))
    }

    fn progress(&self) -> (u64, u64) {
        (u64::from(self.done), 1)
    }
}

/// `[modes]` of a campaign file: the `δφ` and `γ` grids (each point needs the step job at
/// `(δφ, γ)`, made from the `[step]` table or its defaults).
#[derive(Debug, Default, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ModesTable {
    pub dphi: Grid,
    pub gamma: Grid,
}

/// The vibrational analysis of a step strain as a [`Protocol`] (Appendix B): from a step
/// result to `ρ(λ)`, `A(λ)`, `B(λ)` and the harmonic predictions.
pub struct Modes;

impl Protocol for Modes {
    const NAME: &'static str = "modes";

    /// 2: `ρ(λ)` and `D(Ω)` normalised by `dN − d` with `N` every particle (was `dN' − d`
    /// over the backbone).
    const REVISION: u32 = 2;

    const INPUT: Option<&'static str> = Some(super::step::Step::NAME);
    const SUMMARY: &'static str = "Hessian modes ρ(λ), A(λ), B(λ) and the harmonic approximation";
    const SERIES: &'static [Series] = &[
        Series::axis(names::EIGENVALUES, "eigenvalues λ_k of the Hessian, ascending", "ε/D_S²"),
        Series::on(names::EIGENVALUES, names::XI_PROJECTIONS, "ξ_k = e_k·Ξ, the affine force on mode k", "ε/D_S"),
        Series::list(names::AFFINE_FORCE, "affine force Ξ (x, y of each particle in turn)", "ε/D_S"),
        Series::list(
            names::EIGENVECTORS,
            "eigenvectors e_k, column-major (e_k is elements k·2N′ … (k+1)·2N′ − 1)",
            "1",
        )
        .optional(),
        Series::list(names::LAMBDA_EDGES, "edges of the λ bins", "ε/D_S²"),
        Series::axis(names::LAMBDA_CENTERS, "centres of the λ bins", "ε/D_S²"),
        Series::on(names::LAMBDA_CENTERS, names::RHO_LAMBDA, "density of eigenvalues ρ(λ) (eqn B5)", "D_S²/ε"),
        Series::list(names::OMEGA_EDGES, "edges of the Ω = √λ bins", "(ε/D_S²)^(1/2)"),
        Series::axis(names::OMEGA_CENTERS, "centres of the Ω = √λ bins", "(ε/D_S²)^(1/2)"),
        Series::on(names::OMEGA_CENTERS, names::DOS_OMEGA, "vibrational density of states D(Ω)", "(D_S²/ε)^(1/2)"),
        Series::axis(names::FREQUENCY, "angular frequency ω of G*(ω)", "1/t0").optional(),
        Series::on(names::FREQUENCY, names::G_PRIME, "storage modulus G′(ω) of the harmonic approximation", "ε/D_S²")
            .optional(),
        Series::on(
            names::FREQUENCY,
            names::G_DOUBLE_PRIME,
            "loss modulus G″(ω) of the harmonic approximation",
            "ε/D_S²",
        )
        .optional(),
        Series::on(
            names::EIGENVALUES,
            names::MODE_AMPLITUDES,
            "c_k = u(0)·e_k, the step's non-affine displacement on mode k",
            "D_S",
        ),
        Series::axis(names::LAMBDA_K, "eigenvalues λ_k of the active modes", "ε/D_S²"),
        Series::on(names::LAMBDA_K, names::A_K, "A_k = L⁻² ξ_k c_k (eqn B6)", "ε/D_S²"),
        Series::on(names::LAMBDA_K, names::B_K, "B_k = c_k² (eqn B7)", "D_S²"),
        Series::on(names::LAMBDA_CENTERS, names::A_LAMBDA, "A(λ), the binned mean of A_k (NaN where empty)", "ε/D_S²"),
        Series::on(names::LAMBDA_CENTERS, names::B_LAMBDA, "B(λ), the binned mean of B_k (NaN where empty)", "D_S²"),
        Series::axis(names::TIME, "time since the step strain", "t0"),
        Series::on(names::TIME, names::DG_SIMULATED, "simulated ΔG(t) = G(t) − G(t_last)", "ε/D_S²"),
        Series::on(names::TIME, names::DE_SIMULATED, "simulated ΔE(t) = E(t) − E(t_last), per particle", "ε"),
        Series::on(names::TIME, names::DG_HARMONIC, "harmonic ΔG(t) (eqn B6 / γ)", "ε/D_S²"),
        Series::on(names::TIME, names::DE_HARMONIC, "harmonic ΔE(t) per particle (eqn B7 / N)", "ε"),
        Series::on(names::TIME, names::DG_HARMONIC_EULER, "harmonic ΔG(t) under the step's Euler propagator", "ε/D_S²")
            .optional(),
        Series::on(
            names::TIME,
            names::DE_HARMONIC_EULER,
            "harmonic ΔE(t) per particle under the step's Euler propagator",
            "ε",
        )
        .optional(),
        Series::on(names::TIME, names::G_T_MODES, "G(t) of the modes (linear response)", "ε/D_S²"),
    ];
    const SCALARS: &'static [&'static str] =
        &[names::G_AFF, names::G_QS_MODES, names::LOWEST_NONZERO, names::N_ZERO_MODES];
    type Parameters = ModesJobParameters;
    type Input = StepData;
    type Machine = ModesState;

    fn start(parameters: ModesJobParameters, step: StepData) -> ModesState {
        ModesState { parameters, step, done: false }
    }

    fn scalars(o: &ModesOutput) -> Vec<(&'static str, f64)> {
        let a = &o.analysis;
        vec![
            (names::G_AFF, a.affine_modulus()),
            (names::G_QS_MODES, a.quasi_static_modulus()),
            (names::LOWEST_NONZERO, a.lowest_nonzero()),
            (names::N_ZERO_MODES, a.n_zero_modes() as f64),
        ]
    }
}

impl CampaignRole for Modes {
    const DEFAULTS: &'static str =
        "the step job at each (δφ, γ) is added implicitly, with the step table's parameters or its defaults";
    const AXES: Axes = Axes::OFFSET_STRAIN;

    /// The campaign's pair potential (each job sets its strain `γ`).
    type Template = ModesJobParameters;

    fn at(template: &ModesJobParameters, point: GridPoint, _: u64) -> ModesJobParameters {
        ModesJobParameters { gamma: point.gamma.unwrap_or(template.gamma), ..template.clone() }
    }

    type Table = ModesTable;

    /// The campaign's pair potential; the strain is a placeholder (each job sets its own `γ`).
    fn template(_: &ModesTable, training: &PrepareParameters) -> Result<ModesJobParameters, ParameterError> {
        Ok(ModesJobParameters { gamma: 1.0, potential: training.potential })
    }

    fn grids(t: &ModesTable) -> Vec<TableGrid<'_>> {
        vec![
            TableGrid { axis: Axis::Offset, grid: &t.dphi, range: OFFSET },
            TableGrid { axis: Axis::Strain, grid: &t.gamma, range: STRAIN },
        ]
    }
}

impl Cost for Modes {
    /// `(2N)³`: the dense eigendecomposition of the Hessian dominates.
    fn work(_: &ModesJobParameters, n: usize, _: GridPoint) -> f64 {
        (2.0 * n.max(1) as f64).powi(3)
    }

    const SECONDS_PER_WORK: f64 = 2.0e-10;

    /// The Hessian `H` (Appendix B), the eigenvectors, and the self-adjoint eigensolver's
    /// scratch (faer's tridiagonalisation and divide-and-conquer workspace: 3.0–3.2 such
    /// matrices for `2N ≥ 256`, measured by a unit test of the job graph that pins the bound).
    const DENSE_MATRICES: u64 = 6;
}

impl Example for Modes {
    fn example(step: &StepData) -> ModesJobParameters {
        ModesJobParameters { gamma: step.gamma, potential: SoftSpherePotential::default() }
    }

    fn out_of_range(example: ModesJobParameters) -> (ModesJobParameters, &'static str) {
        (ModesJobParameters { gamma: 0.0, ..example }, "gamma")
    }

    fn campaign_job(example: &ModesJobParameters) -> (ModesJobParameters, GridPoint, u64) {
        let point = GridPoint::default().with(Axis::Offset, Some(1e-2)).with(Axis::Strain, Some(example.gamma));
        (ModesJobParameters { gamma: 1.0, ..*example }, point, 7)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn log_bins_cover_the_range_and_assign_edges() {
        let e = log_edges(0.011, 9.9, 10);
        assert!(e[0] <= 0.011 && *e.last().unwrap() >= 9.9);
        assert_eq!(bin_of(&e, 0.011), Some(0));
        assert_eq!(bin_of(&e, *e.last().unwrap()), Some(e.len() - 2));
        assert_eq!(bin_of(&e, 100.0), None);
        // end points exactly on a decade edge stay inside
        let e = log_edges(0.01, 1e3, 10);
        assert_eq!(bin_of(&e, 0.01), Some(0));
        assert_eq!(bin_of(&e, 1e3), Some(e.len() - 2));
        // a density integrates to the number of points / norm
        let xs = [0.02, 0.05, 0.5, 1.0, 2.0, 9.0];
        let d = density(&xs, e, 3.0);
        let integral: f64 = d.values.iter().enumerate().map(|(b, v)| v * (d.edges[b + 1] - d.edges[b])).sum();
        assert!((integral - 2.0).abs() < 1e-12);
    }

    /// 8 samples × 510 modes drawn from an exact `ρ ∝ λ^{−1/2}` on `[1e-5, 4]`: the pooled,
    /// zero-filled density fitted from 10 λ_min over two decades has the slope −1/2 within 0.1,
    /// integrates to the modes over `Σ (dN − d)`, and `B_k = 1/λ_k` gives `B(λ) ∝ λ^{−1}`.
    #[test]
    fn pooled_spectra_of_an_exact_square_root_ensemble() {
        let mut state = 17u64;
        let mut uniform = || {
            state = state.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
            (state >> 11) as f64 / (1u64 << 53) as f64
        };
        let (a, b) = (1e-5f64.sqrt(), 2.0);
        let lambdas: Vec<Vec<f64>> =
            (0..8).map(|_| (0..510).map(|_| (a + uniform() * (b - a)).powi(2)).collect()).collect();
        let weights: Vec<Vec<f64>> = lambdas.iter().map(|l| l.iter().map(|x| 1.0 / x).collect()).collect();
        let samples: Vec<SampleModes> = lambdas
            .iter()
            .zip(&weights)
            .map(|(l, w)| SampleModes { eigenvalues: l, n_particles: 256, a: None, b: Some(w) })
            .collect();
        let e = ensemble_spectra(&samples, 10).unwrap();
        let rho = &e.eigenvalue_density;
        let integral: f64 = rho.values.iter().enumerate().map(|(i, v)| v * (rho.edges[i + 1] - rho.edges[i])).sum();
        assert!((integral - 8.0 * 510.0 / (8.0 * 510.0)).abs() < 1e-12, "{integral}");
        assert_eq!(rho.counts.iter().sum::<usize>(), 8 * 510);
        assert!(rho.values.iter().all(|v| v.is_finite()), "empty bins are zeros");
        let (lo, hi) = (10.0 * e.lambda_min, 1e3 * e.lambda_min);
        let f = crate::numerics::fits::fit_power_law(&rho.centers, &rho.values, lo, hi).unwrap();
        assert!((f.slope + 0.5).abs() < 0.1, "{f:?}");
        let fb = crate::numerics::fits::fit_power_law(&e.b.centers, &e.b.values, lo, hi).unwrap();
        assert!((fb.slope + 1.0).abs() < 0.05, "{fb:?}");
        assert!(e.a.counts.iter().all(|c| *c == 0), "no A weights given");
    }

    #[test]
    fn eigendecomposition_of_a_small_matrix_is_exact() {
        // [[2, 1], [1, 2]]: eigenvalues 1 and 3
        let (v, u) = eigendecompose(&[2.0, 1.0, 1.0, 2.0], 2, 1).unwrap();
        assert!((v[0] - 1.0).abs() < 1e-15 && (v[1] - 3.0).abs() < 1e-15);
        assert!((u[0].abs() - 0.5f64.sqrt()).abs() < 1e-15);
    }

    #[test]
    fn euler_propagator_is_the_discrete_solution() {
        let p = Propagator::Euler { dt: 0.1 };
        assert!((p.factor(5.0, 0.3) - 0.125).abs() < 1e-15);
        assert!((Propagator::Continuous.factor(2.0, 0.5) - (-1f64).exp()).abs() < 1e-15);
    }
}
