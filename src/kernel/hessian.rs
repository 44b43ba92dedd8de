//! Second derivatives of the energy: the dynamical matrix (Hessian) of a configuration in the
//! Lees-Edwards box, the affine force field `Ξ` and the Born term `∂²U/∂γ²` (paper, Appendix B,
//! eqns B1–B4). One pass over the contact list assembles all three; the vibrational analysis
//! (`protocol::modes`) diagonalises the result.
//!
//! Conventions (units `ε`, `D_S`; `r_jk = r_j − r_k` by minimum image, `n = r_jk/r`,
//! `t = U'(r)`, `κ = U''(r)`):
//! - Hessian `H = ∂²U/∂r∂r`: per contact the block `K = κ n nᵀ + (t/r)(I − n nᵀ)` is added to
//!   `(j, j)` and `(k, k)` and subtracted from `(j, k)` and `(k, j)` (`k_∥ = κ`, the tension
//!   term `t/r` is kept: it is what makes `H` the exact Jacobian of `−F` away from a minimum).
//! - Strain: the crate's simple shear `x → x + γ y` (see `geometry`). With particles
//!   parametrised by co-moving (affine) coordinates `s`, `r = A(γ) s`, `A = [[1, γ], [0, 1]]`,
//!   the energy is `W(s, γ) = U(A(γ) s)` and `∂W/∂γ = Σ t x y / r = L² σ` (eqn 5).
//! - Affine force field `Ξ_j = ∂²W/∂s_j∂γ = L² ∂σ/∂r_j`, in full
//!   `Ξ_j = Σ_k [(κ r − t) n_x n_y n + t (n_y, n_x)]`. It is `L²` times the paper's
//!   `Ξ_xy` of eqn B4 and of the opposite sign (B4 has `−1/V`; with our `σ = +L⁻² ∂U/∂γ` the
//!   gradient of σ is `+L⁻² Ξ`), and B4 drops `Σ_k t (n_y, n_x) = −(F_y, F_x)_j`, which vanishes
//!   only at exact force balance. Equivalently `Ξ_j = −∂/∂γ [A(γ)ᵀ F_j]` at fixed `s`: the
//!   derivative of the lab forces under affine shear plus `(0, −F_x)`, the pull-back term.
//! - Born term `∂²W/∂γ² = Σ [κ r² n_x² n_y² + t r n_y⁴]` (simple shear, not pure shear).
//!
//! Linear response then reads `σ(r_eq + u) ≈ σ(r_eq) + L⁻² Ξ·u` and
//! `G_qs = L⁻² (∂²W/∂γ² − Ξᵀ H⁺ Ξ)`.
//!
//! Rattlers ([`Rattlers::Remove`]): the particles that [`ContactNetwork`] marks as rattlers are
//! dropped *with their contacts*, so the matrix is that of the backbone alone (`2N' × 2N'`) and
//! its two translations are exact zero modes. Keeping a rattler–backbone contact while
//! dropping the rattler's rows would pin the backbone (the contact's `κ` stays on the backbone
//! diagonal) and lift the translation modes.

use super::configuration::Configuration;
use super::interaction::{ContactNetwork, Interaction};
use super::model::SoftSpherePotential;

/// Which particles the dynamical matrix covers.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum Rattlers {
    /// Every particle and every contact (`2N × 2N`).
    Keep,
    /// Rattlers and their contacts removed (`2N' × 2N'`, the backbone). Default.
    #[default]
    Remove,
}

/// The harmonic expansion of `W(s, γ)` around a configuration: `H`, `Ξ`, `∂²W/∂γ²`.
#[derive(Clone, Debug, PartialEq)]
pub struct HarmonicExpansion {
    /// Particle of each block: degrees of freedom `2i, 2i + 1` are `x, y` of `particles[i]`.
    pub particles: Vec<usize>,
    /// Total number of particles `N` of the configuration.
    pub n_particles: usize,
    /// Box side `L`.
    pub box_length: f64,
    /// Dimension `2N'` of the matrix.
    pub dim: usize,
    /// The Hessian, dense, column-major (symmetric, so also row-major), `dim × dim` (empty once
    /// consumed by [`crate::protocol::modes::VibrationalAnalysis::from_expansion`]),
    /// units `ε/D_S²`.
    pub hessian: Vec<f64>,
    /// Affine force field `Ξ = ∂²W/∂s∂γ` (full form), length `dim`, units `ε/D_S`.
    pub affine_force: Vec<f64>,
    /// `∂²W/∂γ²` over the contacts included in `H` (units `ε`).
    pub born: f64,
    /// `∂²U/∂γ²` over every contact, rattlers' included (units `ε`): `L² G_aff`, what an affine
    /// step sees.
    pub born_all_contacts: f64,
    /// Number of contacts assembled into `H`.
    pub n_contacts: usize,
}

/// The three second-derivative pieces of one contact.
struct ContactTerms {
    /// The 2×2 block `K`.
    block: [[f64; 2]; 2],
    /// This contact's contribution to `Ξ_j` (and `−` it to `Ξ_k`).
    affine_force: [f64; 2],
    /// This contact's contribution to `∂²W/∂γ²`.
    born: f64,
}

fn contact_terms(potential: &SoftSpherePotential, rjk: [f64; 2], d: f64) -> ContactTerms {
    let r = (rjk[0] * rjk[0] + rjk[1] * rjk[1]).sqrt();
    let p = potential.terms(r, d);
    let (t, kappa) = (p.tension, p.stiffness);
    let n = [rjk[0] / r, rjk[1] / r];
    let tr = t / r;
    let mut block = [[0.0; 2]; 2];
    for a in 0..2 {
        for b in 0..2 {
            let delta = if a == b { 1.0 } else { 0.0 };
            block[a][b] = kappa * n[a] * n[b] + tr * (delta - n[a] * n[b]);
        }
    }
    let c = (kappa * r - t) * n[0] * n[1];
    let affine_force = [c * n[0] + t * n[1], c * n[1] + t * n[0]];
    let ny2 = n[1] * n[1];
    let born = kappa * r * r * n[0] * n[0] * ny2 + t * r * ny2 * ny2;
    ContactTerms { block, affine_force, born }
}

impl HarmonicExpansion {
    /// Assembles `H`, `Ξ` and the Born terms of `cfg` with `potential`.
    pub fn new(cfg: &Configuration, potential: SoftSpherePotential, rattlers: Rattlers) -> Self {
        let n = cfg.len();
        let contacts = Interaction::new(potential).contacts(cfg);
        let network = ContactNetwork::new(n, &contacts);
        let included: Vec<bool> = match rattlers {
            Rattlers::Keep => vec![true; n],
            Rattlers::Remove => network.rattler.iter().map(|&r| !r).collect(),
        };
        let mut index = vec![usize::MAX; n];
        let mut particles = Vec::new();
        for j in 0..n {
            if included[j] {
                index[j] = particles.len();
                particles.push(j);
            }
        }
        let dim = 2 * particles.len();
        let mut hessian = vec![0.0; dim * dim];
        let mut affine_force = vec![0.0; dim];
        let mut born = 0.0;
        let mut born_all_contacts = 0.0;
        let mut n_contacts = 0;
        for &(j, k) in &contacts {
            let rjk = cfg.cell.separation(cfg.positions[j], cfg.positions[k]);
            let d = 0.5 * (cfg.diameters[j] + cfg.diameters[k]);
            let c = contact_terms(&potential, rjk, d);
            born_all_contacts += c.born;
            if !(included[j] && included[k]) {
                continue;
            }
            n_contacts += 1;
            born += c.born;
            let (ij, ik) = (2 * index[j], 2 * index[k]);
            for a in 0..2 {
                affine_force[ij + a] += c.affine_force[a];
                affine_force[ik + a] -= c.affine_force[a];
                for b in 0..2 {
                    let v = c.block[a][b];
                    hessian[(ij + a) + (ij + b) * dim] += v;
                    hessian[(ik + a) + (ik + b) * dim] += v;
                    hessian[(ij + a) + (ik + b) * dim] -= v;
                    hessian[(ik + a) + (ij + b) * dim] -= v;
                }
            }
        }
        Self {
            particles,
            n_particles: n,
            box_length: cfg.cell.length(),
            dim,
            hessian,
            affine_force,
            born,
            born_all_contacts,
            n_contacts,
        }
    }

    /// Number of particles `N'` in the matrix.
    pub fn n_included(&self) -> usize {
        self.particles.len()
    }

    /// `H[a][b]` (degrees of freedom as in [`Self::particles`]).
    #[inline]
    pub fn get(&self, a: usize, b: usize) -> f64 {
        self.hessian[a + b * self.dim]
    }

    /// The Born (affine) modulus `G_aff = L⁻² ∂²U/∂γ²` over every contact (units `ε/D_S²`).
    pub fn affine_modulus(&self) -> f64 {
        self.born_all_contacts / (self.box_length * self.box_length)
    }

    /// `u = r_a − r_b` by minimum image for the included particles, flattened like `Ξ`
    /// (`a` and `b` must be in the same box, e.g. the post-step and relaxed configurations of
    /// a step strain).
    pub fn displacement(&self, a: &Configuration, b: &Configuration) -> Vec<f64> {
        let mut u = Vec::with_capacity(self.dim);
        for &j in &self.particles {
            let d = a.cell.separation(a.positions[j], b.positions[j]);
            u.extend_from_slice(&d);
        }
        u
    }
}

/// `∂²U/∂γ²` of `cfg` over every contact (the Born term; `L² G_aff`).
pub fn shear_curvature(cfg: &Configuration, potential: SoftSpherePotential) -> f64 {
    let contacts = Interaction::new(potential).contacts(cfg);
    contacts
        .iter()
        .map(|&(j, k)| {
            let rjk = cfg.cell.separation(cfg.positions[j], cfg.positions[k]);
            let d = 0.5 * (cfg.diameters[j] + cfg.diameters[k]);
            contact_terms(&potential, rjk, d).born
        })
        .sum()
}
