//! Energy: positions → energy, forces, shear stress and pressure (paper, eqns 1 and 5).
//!
//! Conventions (units `ε`, `D_S`):
//! - forces are `F_j = −∂U/∂r_j`;
//! - the shear stress is the virial `σ = L⁻² Σ_{j>k} (x_jk y_jk / r_jk) U'(r_jk)` (eqn 5), which
//!   equals `L⁻² ∂U/∂γ` under the affine shear `x → x + Δγ y`: positive for a solid sheared in
//!   `+γ` (LAMMPS's `pxy` is `−σ`);
//! - the pressure is `p = −(1/(2L²)) Σ_{j>k} r_jk U'(r_jk)`, positive for repulsion;
//! - the energy per particle is `E = (1/N) Σ_{j>k} U(r_jk)`.
//!
//! The pair loop runs over the Verlet list in a fixed order, serially, so every sum is
//! bitwise reproducible whatever the thread count of the caller.

use super::configuration::Configuration;
use super::geometry::minimum_image;
use super::model::SoftSpherePotential;
use super::neighbour::NeighbourList;
use serde::{Deserialize, Serialize};

/// What one force evaluation returns besides the forces.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Evaluation {
    /// Total potential energy `Σ_{j>k} U(r_jk)` (units `ε`), not per particle.
    pub energy: f64,
    /// Virial shear stress `σ` (eqn 5), units `ε/D_S²`.
    pub shear_stress: f64,
    /// Pressure `p`, units `ε/D_S²`.
    pub pressure: f64,
}

/// Anything that turns a configuration into forces: the minimiser and the integrators see
/// only this, never the potential (as in jax-md, `minimize` never imports `energy`).
pub trait ForceField {
    /// Writes `F_j = −∂U/∂r_j` into `forces` (length `N`) and returns energy, stress, pressure.
    fn evaluate(&mut self, cfg: &Configuration, forces: &mut [[f64; 2]]) -> Evaluation;
}

/// The soft-disc interaction over a Verlet list: the crate's [`ForceField`].
#[derive(Clone, Debug)]
pub struct Interaction {
    /// Pair potential (eqn 1).
    pub potential: SoftSpherePotential,
    /// Neighbour list, rebuilt on demand.
    pub neighbours: NeighbourList,
}

/// Default Verlet skin (units `D_S`), chosen by the neighbour benchmark.
pub const DEFAULT_SKIN: f64 = 0.25;

impl Interaction {
    /// An interaction with the default skin.
    pub fn new(potential: SoftSpherePotential) -> Self {
        Self { potential, neighbours: NeighbourList::new(DEFAULT_SKIN) }
    }

    /// Forces the neighbour list to be rebuilt at the next evaluation (see
    /// [`NeighbourList::invalidate`]).
    pub fn reset(&mut self) {
        self.neighbours.invalidate();
    }

    /// Total energy only (allocates a force buffer: for tests and one-off queries).
    pub fn energy(&mut self, cfg: &Configuration) -> f64 {
        let mut f = vec![[0.0; 2]; cfg.len()];
        self.evaluate(cfg, &mut f).energy
    }

    fn accumulate<const HARMONIC: bool>(
        &self,
        cfg: &Configuration,
        forces: &mut [[f64; 2]],
    ) -> Evaluation {
        let l = cfg.cell.length();
        let offset = cfg.cell.image_offset();
        let pos = &cfg.positions;
        let diam = &cfg.diameters;
        let eps = self.potential.epsilon;
        let mut energy = 0.0;
        let mut stress = 0.0;
        let mut virial = 0.0;
        for f in forces.iter_mut() {
            *f = [0.0; 2];
        }
        // per-pair image shifts resolved at build time: no minimum-image branches per pair
        let table = NeighbourList::shift_table(l, offset);
        // The list was built for this configuration (`update` rebuilds on a change of N), so
        // every listed k is < N: checked once here, not per pair.
        let n = pos.len();
        assert!(diam.len() == n && forces.len() == n && self.neighbours.particles() == n);
        assert!(self.neighbours.max_index() < n as u32 || n == 0);
        for j in 0..pos.len() {
            let [xj, yj] = pos[j];
            let dj = diam[j];
            let mut fj = [0.0, 0.0];
            let (ks, codes) = self.neighbours.neighbours_and_shifts_of(j);
            for (&k, &code) in ks.iter().zip(codes) {
                let k = k as usize;
                let shift = table[code as usize & 15];
                // SAFETY: k < n (asserted above through the list's maximum index)
                let (pk, dk) = unsafe { (*pos.get_unchecked(k), *diam.get_unchecked(k)) };
                let dx = xj - pk[0] + shift[0];
                let dy = yj - pk[1] + shift[1];
                let r2 = dx * dx + dy * dy;
                let d = 0.5 * (dj + dk);
                if HARMONIC {
                    // branch-free: pairs out of contact contribute exact zeros. One sqrt and
                    // one division per pair: inv = 1/(d r), r/d = r² inv.
                    let contact = r2 < d * d;
                    let r = r2.sqrt();
                    let inv = 1.0 / (d * r);
                    let h = if contact { 1.0 - r2 * inv } else { 0.0 };
                    let eh = eps * h;
                    energy += 0.5 * eh * h;
                    // F_j = −U'(r) r̂_jk = (ε h / (d r)) r_jk
                    let s = eh * inv;
                    let fx = s * dx;
                    let fy = s * dy;
                    fj[0] += fx;
                    fj[1] += fy;
                    // SAFETY: k < n = forces.len() (asserted above)
                    let fk = unsafe { forces.get_unchecked_mut(k) };
                    fk[0] -= fx;
                    fk[1] -= fy;
                    stress -= fx * dy;
                    // t r = −s r²
                    virial -= s * r2;
                } else {
                    if r2 >= d * d {
                        continue;
                    }
                    let r = r2.sqrt();
                    let (u, t) = self.potential.energy_and_tension(r, d);
                    energy += u;
                    // F_j = −t r̂_jk
                    let s = -t / r;
                    let fx = s * dx;
                    let fy = s * dy;
                    fj[0] += fx;
                    fj[1] += fy;
                    forces[k][0] -= fx;
                    forces[k][1] -= fy;
                    // t x y / r = −F_x y
                    stress -= fx * dy;
                    virial += t * r;
                }
            }
            forces[j][0] += fj[0];
            forces[j][1] += fj[1];
        }
        let area = l * l;
        Evaluation { energy, shear_stress: stress / area, pressure: -0.5 * virial / area }
    }

    /// Contacts: every pair with `r_jk < D_jk`, as `(j, k)` with `j < k`.
    pub fn contacts(&mut self, cfg: &Configuration) -> Vec<(usize, usize)> {
        self.neighbours.update(cfg);
        let l = cfg.cell.length();
        let offset = cfg.cell.image_offset();
        let mut out = Vec::new();
        for j in 0..cfg.len() {
            for &k in self.neighbours.neighbours_of(j) {
                let k = k as usize;
                let [dx, dy] = minimum_image(
                    cfg.positions[j][0] - cfg.positions[k][0],
                    cfg.positions[j][1] - cfg.positions[k][1],
                    l,
                    offset,
                );
                let d = 0.5 * (cfg.diameters[j] + cfg.diameters[k]);
                if dx * dx + dy * dy < d * d {
                    out.push((j, k));
                }
            }
        }
        out
    }

    /// All observables of a configuration (what `jamrheo inspect` prints).
    pub fn observables(&mut self, cfg: &Configuration) -> Observables {
        let mut forces = vec![[0.0; 2]; cfg.len()];
        let ev = self.evaluate(cfg, &mut forces);
        let contacts = self.contacts(cfg);
        let network = ContactNetwork::new(cfg.len(), &contacts);
        let (mean_force, max_force) = force_norms(&forces);
        let n = cfg.len();
        Observables {
            n,
            phi: cfg.packing_fraction(),
            box_length: cfg.cell.length(),
            shear_strain: cfg.cell.strain(),
            energy_per_particle: ev.energy / n as f64,
            shear_stress: ev.shear_stress,
            pressure: ev.pressure,
            mean_force,
            max_force,
            z: network.mean_contact_number(),
            n_rattlers: network.n_rattlers(),
        }
    }
}

impl ForceField for Interaction {
    fn evaluate(&mut self, cfg: &Configuration, forces: &mut [[f64; 2]]) -> Evaluation {
        self.neighbours.update(cfg);
        if self.potential.is_harmonic() {
            self.accumulate::<true>(cfg, forces)
        } else {
            self.accumulate::<false>(cfg, forces)
        }
    }
}

/// Mean and maximum of `|F_j|` over all particles.
pub fn force_norms(forces: &[[f64; 2]]) -> (f64, f64) {
    let mut sum = 0.0;
    let mut max: f64 = 0.0;
    for f in forces {
        let m = (f[0] * f[0] + f[1] * f[1]).sqrt();
        sum += m;
        max = max.max(m);
    }
    (sum / forces.len().max(1) as f64, max)
}

/// The observables of a packing, as printed by `jamrheo inspect --json` and stored as
/// attributes of packing files.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Observables {
    /// Number of particles `N`.
    pub n: usize,
    /// Packing fraction `φ`.
    pub phi: f64,
    /// Box side `L`.
    pub box_length: f64,
    /// Accumulated shear strain `γ`.
    pub shear_strain: f64,
    /// `E = (1/N) Σ_{j>k} U`.
    pub energy_per_particle: f64,
    /// Virial shear stress `σ` (eqn 5).
    pub shear_stress: f64,
    /// Pressure `p`.
    pub pressure: f64,
    /// `(1/N) Σ |F_j|`.
    pub mean_force: f64,
    /// `max_j |F_j|`.
    pub max_force: f64,
    /// Mean contact number over non-rattlers.
    pub z: f64,
    /// Number of rattlers.
    pub n_rattlers: usize,
}

/// The contact network with rattlers removed: particles with fewer than `d + 1 = 3` contacts
/// are removed recursively (their contacts no longer count for their partners).
#[derive(Clone, Debug)]
pub struct ContactNetwork {
    /// `rattler[j]` is true for removed particles.
    pub rattler: Vec<bool>,
    /// Number of contacts between non-rattlers.
    pub n_contacts: usize,
}

/// Minimum number of contacts of a mechanically stable particle in 2D (`d + 1`).
pub const MIN_CONTACTS: usize = 3;

impl ContactNetwork {
    /// Removes rattlers from the contact list of `n` particles.
    pub fn new(n: usize, contacts: &[(usize, usize)]) -> Self {
        let mut degree = vec![0usize; n];
        let mut adjacency = vec![Vec::new(); n];
        for &(j, k) in contacts {
            degree[j] += 1;
            degree[k] += 1;
            adjacency[j].push(k);
            adjacency[k].push(j);
        }
        let mut rattler = vec![false; n];
        let mut stack: Vec<usize> = (0..n).filter(|&j| degree[j] < MIN_CONTACTS).collect();
        for &j in &stack {
            rattler[j] = true;
        }
        while let Some(j) = stack.pop() {
            for &k in &adjacency[j] {
                if !rattler[k] {
                    degree[k] -= 1;
                    if degree[k] < MIN_CONTACTS {
                        rattler[k] = true;
                        stack.push(k);
                    }
                }
            }
        }
        let n_contacts = contacts.iter().filter(|&&(j, k)| !rattler[j] && !rattler[k]).count();
        Self { rattler, n_contacts }
    }

    /// Number of rattlers.
    pub fn n_rattlers(&self) -> usize {
        self.rattler.iter().filter(|&&r| r).count()
    }

    /// Number of non-rattlers `N'`.
    pub fn n_backbone(&self) -> usize {
        self.rattler.len() - self.n_rattlers()
    }

    /// `z = 2 N_c / N'` over non-rattlers (0 when every particle rattles).
    pub fn mean_contact_number(&self) -> f64 {
        let nb = self.n_backbone();
        if nb == 0 {
            0.0
        } else {
            2.0 * self.n_contacts as f64 / nb as f64
        }
    }

    /// Isostatic contact number of this network's backbone, see [`isostatic_z`].
    pub fn isostatic_contact_number(&self) -> f64 {
        isostatic_z(self.n_backbone())
    }
}

/// Isostatic contact number of `N'` non-rattlers in a periodic 2D box (Goodrich, Liu & Nagel
/// 2012): `N_c^iso = d(N' − 1) + 1` contacts, so `z_iso = 2 N_c^iso / N' = 4 − 2/N'`.
pub fn isostatic_z(n_backbone: usize) -> f64 {
    if n_backbone == 0 {
        return 0.0;
    }
    4.0 - 2.0 / n_backbone as f64
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::kernel::{Mixture, SoftSpherePotential};

    /// The per-pair image shifts stored at build time stay exact while the strain advances
    /// without a rebuild, and across `round γ` changing (γ through ±0.5): forces equal those
    /// of a freshly built list at every step.
    #[test]
    fn stored_image_shifts_follow_the_strain_exactly() {
        let mut cfg = crate::random::random_configuration(200, &Mixture::default(), 0.9, 7);
        let mut kept = Interaction::new(SoftSpherePotential::default());
        let mut fa = vec![[0.0; 2]; cfg.len()];
        let mut fb = vec![[0.0; 2]; cfg.len()];
        for &start in &[0.42, -0.58] {
            cfg.shear_affinely(start - cfg.cell.strain());
            for _ in 0..400 {
                cfg.shear_affinely(4e-4);
                let a = kept.evaluate(&cfg, &mut fa);
                let b = Interaction::new(SoftSpherePotential::default()).evaluate(&cfg, &mut fb);
                assert!((a.energy - b.energy).abs() <= 1e-12 * b.energy.abs().max(1e-300));
                assert!((a.shear_stress - b.shear_stress).abs() <= 1e-12 * b.shear_stress.abs().max(1e-12));
                for (x, y) in fa.iter().zip(&fb) {
                    assert!((x[0] - y[0]).abs() < 1e-12 && (x[1] - y[1]).abs() < 1e-12);
                }
            }
        }
        assert!(kept.neighbours.builds() < 800, "the kept list was reused");
    }
}
