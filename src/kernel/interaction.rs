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
use super::simd::{total, Isa, Lanes, Loads, Portable, LANES};
#[cfg(target_arch = "x86_64")]
use super::simd::{Avx2, Avx512};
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

/// Default Verlet skin (units `D_S`), chosen by the kernel benchmarks at N = 1156: 0.15, 0.2 and
/// 0.25 give overdamped steps within 4 % of each other (12.6 µs at 0.2); 0.2 also gives the
/// cheapest FIRE iteration of the three but one.
pub const DEFAULT_SKIN: f64 = 0.2;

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

    /// The pair loop of a general exponent α (scalar: `powf` does not vectorise).
    fn accumulate_general(&self, cfg: &Configuration, forces: &mut [[f64; 2]]) -> Evaluation {
        let l = cfg.cell.length();
        let table = NeighbourList::shift_table(l, cfg.cell.image_offset());
        let (pos, diam) = (&cfg.positions, &cfg.diameters);
        let (mut energy, mut stress, mut virial) = (0.0, 0.0, 0.0);
        forces.fill([0.0; 2]);
        let (js, ks, codes) = self.neighbours.padded_pairs();
        for ((&j, &k), &code) in js.iter().zip(ks).zip(codes).take(self.neighbours.len()) {
            let (j, k) = (j as usize, k as usize);
            let shift = table[code as usize & 15];
            let dx = pos[j][0] - pos[k][0] + shift[0];
            let dy = pos[j][1] - pos[k][1] + shift[1];
            let r2 = dx * dx + dy * dy;
            let d = 0.5 * (diam[j] + diam[k]);
            if r2 >= d * d {
                continue;
            }
            let r = r2.sqrt();
            let (u, t) = self.potential.energy_and_tension(r, d);
            energy += u;
            // F_j = −t r̂_jk
            let s = -t / r;
            let (fx, fy) = (s * dx, s * dy);
            forces[j][0] += fx;
            forces[j][1] += fy;
            forces[k][0] -= fx;
            forces[k][1] -= fy;
            // t x y / r = −F_x y
            stress -= fx * dy;
            virial += t * r;
        }
        let area = l * l;
        Evaluation { energy, shear_stress: stress / area, pressure: -0.5 * virial / area }
    }

    /// The harmonic pair loop, on the build of it that is fastest on this CPU
    /// ([`PairKernel::fastest`], timed once per process). Every build computes bitwise the
    /// same result (see [`harmonic_pairs`]), so which one runs never changes a number, and a
    /// job resumed on another node type continues exactly.
    fn accumulate_harmonic(&self, cfg: &Configuration, forces: &mut [[f64; 2]]) -> Evaluation {
        self.accumulate_harmonic_on(PairKernel::fastest(), cfg, forces)
    }

    /// [`Self::accumulate_harmonic`] on a given build (for the tests and benches that compare
    /// them); a build this CPU cannot run falls back to [`PairKernel::Portable`].
    #[doc(hidden)]
    pub fn accumulate_harmonic_on(
        &self,
        kernel: PairKernel,
        cfg: &Configuration,
        forces: &mut [[f64; 2]],
    ) -> Evaluation {
        let l = cfg.cell.length();
        let n = cfg.len();
        let nl = &self.neighbours;
        // The list was built for this configuration (`update` rebuilds on a change of N), so
        // every listed index is < N: checked once here, which makes the unchecked loads sound.
        assert!(cfg.diameters.len() == n && forces.len() == n && nl.particles() == n);
        let (js, ks, codes) = nl.padded_pairs();
        assert!(js.len() % LANES == 0 && ks.len() == js.len() && codes.len() == js.len());
        assert!(js.is_empty() || (nl.max_index() as usize) < n);
        assert!(n < 1 << 30, "the gathers index 2N doubles with 32-bit offsets");
        let args = PairArgs {
            positions: &cfg.positions,
            diameters: &cfg.diameters,
            table: NeighbourList::shift_table(l, cfg.cell.image_offset()),
            epsilon: self.potential.epsilon,
            js,
            ks,
            codes,
        };
        forces.fill([0.0; 2]);
        // SAFETY: indices checked above; the target-feature variants run only where detected.
        let sums = unsafe {
            match kernel.available() {
                #[cfg(target_arch = "x86_64")]
                PairKernel::Avx512 => harmonic_pairs_avx512(&args, forces),
                #[cfg(target_arch = "x86_64")]
                PairKernel::Avx512Loads => harmonic_pairs_avx512_loads(&args, forces),
                #[cfg(target_arch = "x86_64")]
                PairKernel::Avx2 => harmonic_pairs_avx2(&args, forces),
                #[cfg(target_arch = "x86_64")]
                PairKernel::Avx2Loads => harmonic_pairs_avx2_loads(&args, forces),
                _ => harmonic_pairs_portable(&args, forces),
            }
        };
        let area = l * l;
        Evaluation { energy: sums.energy, shear_stress: sums.stress / area, pressure: -0.5 * sums.virial / area }
    }

    /// Contacts: every pair with `r_jk < D_jk`, as `(j, k)` with `j < k`.
    pub fn contacts(&mut self, cfg: &Configuration) -> Vec<(usize, usize)> {
        self.neighbours.update(cfg);
        let l = cfg.cell.length();
        let offset = cfg.cell.image_offset();
        let mut out: Vec<(usize, usize)> = self
            .neighbours
            .pairs()
            .filter(|&(j, k)| {
                let [dx, dy] = minimum_image(
                    cfg.positions[j][0] - cfg.positions[k][0],
                    cfg.positions[j][1] - cfg.positions[k][1],
                    l,
                    offset,
                );
                let d = 0.5 * (cfg.diameters[j] + cfg.diameters[k]);
                dx * dx + dy * dy < d * d
            })
            .collect();
        out.sort_unstable();
        out
    }

    /// All observables of a configuration (what `jamrheo inspect` prints), from a freshly built
    /// neighbour list: the pair kernel's partial sums depend on the list's pair order, so a
    /// list kept from an earlier configuration could change the last bits; a fresh one makes
    /// these numbers a function of the configuration alone.
    pub fn observables(&mut self, cfg: &Configuration) -> Observables {
        self.reset();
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
            self.accumulate_harmonic(cfg, forces)
        } else {
            self.accumulate_general(cfg, forces)
        }
    }
}

/// Inputs of the harmonic pair kernel.
struct PairArgs<'a> {
    positions: &'a [[f64; 2]],
    diameters: &'a [f64],
    table: [[f64; 2]; 16],
    epsilon: f64,
    js: &'a [u32],
    ks: &'a [u32],
    codes: &'a [u8],
}

/// Sums of the pair kernel: `Σ U`, `Σ −F_x y` (L² σ) and `Σ t r` (−2 L² p).
struct PairSums {
    energy: f64,
    stress: f64,
    virial: f64,
}

/// Harmonic pair kernel (α = 2, eqn 1) over the padded pair arrays, [`LANES`] pairs at a time,
/// written once over the lane operations of [`Lanes`]: gather the separations of a chunk,
/// compute its pair terms lane by lane, then scatter `±F` to the two particles in pair order.
/// Energy, stress and virial are summed in `LANES` partial sums (pair `p` into sum
/// `p mod LANES`), combined in a fixed order at the end.
///
/// Bitwise reproducibility: every lane operation is a correctly rounded IEEE operation (never
/// fused), the scatter runs in pair order and the partial sums do not depend on the vector
/// width, so the portable, AVX2 and AVX-512 builds ([`harmonic_pairs_portable`],
/// [`harmonic_pairs_avx2`], [`harmonic_pairs_avx512`]) give bitwise identical forces, energy
/// and stress (tested).
///
/// Per pair, with `d = D_jk`, `r = |r_jk|`, `h = 1 − r/d` in contact and 0 otherwise:
/// `U = ½ ε h²`, `F_j = (ε h / (d r)) r_jk`; padding pairs have `h = 0` and add exact zeros.
///
/// # Safety
/// Every index in `js`, `ks` is `< positions.len() = diameters.len() = forces.len() < 2³⁰`,
/// and the arrays are `LANES`-padded.
#[inline(always)]
unsafe fn harmonic_pairs<S: Lanes>(s: S, a: &PairArgs, forces: &mut [[f64; 2]]) -> PairSums {
    let (pos, diam, table) = (a.positions.as_ptr(), a.diameters.as_ptr(), a.table.as_ptr());
    let (eps, half, one) = (s.splat(a.epsilon), s.splat(0.5), s.splat(1.0));
    let (mut energy, mut stress, mut virial) = (s.splat(0.0), s.splat(0.0), s.splat(0.0));
    for c in 0..a.js.len() / LANES {
        let base = c * LANES;
        // SAFETY: base + LANES ≤ len (padded arrays), indices < N < 2³⁰ (caller's contract),
        // codes reduced to the 16 entries of the table
        let ((xj, yj), (xk, yk), (sx, sy), dj, dk) = unsafe {
            let j = s.load_indices(a.js.as_ptr().add(base));
            let k = s.load_indices(a.ks.as_ptr().add(base));
            let code = s.load_nibbles(a.codes.as_ptr().add(base));
            (
                s.gather_pairs(pos, j),
                s.gather_pairs(pos, k),
                s.gather_pairs(table, code),
                s.gather(diam, j),
                s.gather(diam, k),
            )
        };
        let dx = s.add(s.sub(xj, xk), sx);
        let dy = s.add(s.sub(yj, yk), sy);
        let d = s.mul(half, s.add(dj, dk));
        let r2 = s.add(s.mul(dx, dx), s.mul(dy, dy));
        let contact = s.lt(r2, s.mul(d, d));
        // one sqrt and one division per pair: inv = 1/(d r), r/d = r² inv
        let inv = s.div(one, s.mul(d, s.sqrt(r2)));
        let h = s.select_or_zero(contact, s.sub(one, s.mul(r2, inv)));
        let eh = s.mul(eps, h);
        energy = s.add(energy, s.mul(s.mul(half, eh), h));
        let f = s.mul(eh, inv);
        let fx = s.mul(f, dx);
        let fy = s.mul(f, dy);
        // t x y / r = −F_x y;  t r = −f r²
        stress = s.sub(stress, s.mul(fx, dy));
        virial = s.sub(virial, s.mul(f, r2));
        // SAFETY: caller's contract
        unsafe { scatter(a, c, &s.to_array(fx), &s.to_array(fy), forces) };
    }
    PairSums { energy: total(s.to_array(energy)), stress: total(s.to_array(stress)), virial: total(s.to_array(virial)) }
}

/// [`harmonic_pairs`] in plain Rust, every CPU: the reference the other builds are tested
/// against bitwise.
///
/// # Safety
/// As [`harmonic_pairs`].
unsafe fn harmonic_pairs_portable(a: &PairArgs, forces: &mut [[f64; 2]]) -> PairSums {
    // SAFETY: caller's contract
    unsafe { harmonic_pairs(Portable, a, forces) }
}

/// [`harmonic_pairs`] compiled for AVX2 (a chunk is two 4-lane registers).
///
/// # Safety
/// As [`harmonic_pairs`]; the CPU runs AVX2.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
unsafe fn harmonic_pairs_avx2(a: &PairArgs, forces: &mut [[f64; 2]]) -> PairSums {
    // SAFETY: caller's contract
    unsafe { harmonic_pairs(Avx2::new_unchecked(), a, forces) }
}

/// [`harmonic_pairs`] compiled for AVX-512F (a chunk is one 8-lane register).
///
/// # Safety
/// As [`harmonic_pairs`]; the CPU runs AVX-512F.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f")]
unsafe fn harmonic_pairs_avx512(a: &PairArgs, forces: &mut [[f64; 2]]) -> PairSums {
    // SAFETY: caller's contract
    unsafe { harmonic_pairs(Avx512::new_unchecked(), a, forces) }
}

/// [`harmonic_pairs`] compiled for AVX2 with one scalar load per lane in place of gathers.
///
/// # Safety
/// As [`harmonic_pairs`]; the CPU runs AVX2.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
unsafe fn harmonic_pairs_avx2_loads(a: &PairArgs, forces: &mut [[f64; 2]]) -> PairSums {
    // SAFETY: caller's contract
    unsafe { harmonic_pairs(Loads(Avx2::new_unchecked()), a, forces) }
}

/// [`harmonic_pairs`] compiled for AVX-512F with one scalar load per lane in place of gathers.
///
/// # Safety
/// As [`harmonic_pairs`]; the CPU runs AVX-512F.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f")]
unsafe fn harmonic_pairs_avx512_loads(a: &PairArgs, forces: &mut [[f64; 2]]) -> PairSums {
    // SAFETY: caller's contract
    unsafe { harmonic_pairs(Loads(Avx512::new_unchecked()), a, forces) }
}

/// The builds of the pair kernel ([`harmonic_pairs`]): an instruction set, and whether the
/// positions and diameters of a chunk's pairs are read by gather instructions or by one
/// scalar load per lane. All give bitwise the same forces, energy and stress.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum PairKernel {
    /// Plain Rust, every CPU.
    Portable,
    /// AVX2 arithmetic, gathers.
    Avx2,
    /// AVX2 arithmetic, scalar loads.
    Avx2Loads,
    /// AVX-512F arithmetic, gathers.
    Avx512,
    /// AVX-512F arithmetic, scalar loads.
    Avx512Loads,
}

impl PairKernel {
    /// Every build.
    pub const ALL: [Self; 5] = [Self::Portable, Self::Avx2, Self::Avx2Loads, Self::Avx512, Self::Avx512Loads];

    /// `self` if this CPU runs it, else [`Self::Portable`].
    pub fn available(self) -> Self {
        let isa = match self {
            Self::Portable => Isa::Portable,
            Self::Avx2 | Self::Avx2Loads => Isa::Avx2,
            Self::Avx512 | Self::Avx512Loads => Isa::Avx512,
        };
        if isa.available() == isa {
            self
        } else {
            Self::Portable
        }
    }

    /// The fastest build on this CPU, chosen once per process by timing each build this CPU
    /// runs on the same synthetic packing (interleaved rounds, the least time of each). Gathers
    /// are fast on some CPUs and several times slower than scalar loads on others (microcode
    /// mitigating Gather Data Sampling), so the widest instruction set alone does not decide.
    /// Only the speed depends on the choice: the numbers do not.
    pub fn fastest() -> Self {
        static FASTEST: std::sync::OnceLock<PairKernel> = std::sync::OnceLock::new();
        *FASTEST.get_or_init(Self::time_builds)
    }

    fn time_builds() -> Self {
        use crate::kernel::Mixture;
        let candidates: Vec<Self> = Self::ALL.into_iter().filter(|k| k.available() == *k).collect();
        if candidates.len() == 1 {
            return candidates[0];
        }
        let n = 1024;
        let cfg = crate::random::random_configuration(n, &Mixture::default(), 0.86, 1);
        let mut field = Interaction::new(SoftSpherePotential::default());
        field.neighbours.build(&cfg);
        let mut forces = vec![[0.0; 2]; n];
        let mut best = vec![std::time::Duration::MAX; candidates.len()];
        for _ in 0..5 {
            for (k, b) in candidates.iter().zip(best.iter_mut()) {
                let t = std::time::Instant::now();
                for _ in 0..4 {
                    std::hint::black_box(field.accumulate_harmonic_on(*k, &cfg, &mut forces));
                }
                *b = (*b).min(t.elapsed());
            }
        }
        candidates.iter().zip(&best).min_by_key(|(_, b)| **b).map_or(Self::Portable, |(k, _)| *k)
    }
}

/// Adds `F` to `j` and subtracts it from `k` for the pairs of chunk `c`, in pair order.
///
/// # Safety
/// As [`harmonic_pairs`].
#[inline(always)]
unsafe fn scatter(a: &PairArgs, c: usize, fx: &[f64; LANES], fy: &[f64; LANES], forces: &mut [[f64; 2]]) {
    for l in 0..LANES {
        // SAFETY: j, k < N (caller's contract), c·LANES + l < len (padded)
        unsafe {
            let j = *a.js.get_unchecked(c * LANES + l) as usize;
            let k = *a.ks.get_unchecked(c * LANES + l) as usize;
            let fj = forces.get_unchecked_mut(j);
            fj[0] += fx[l];
            fj[1] += fy[l];
            let fk = forces.get_unchecked_mut(k);
            fk[0] -= fx[l];
            fk[1] -= fy[l];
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

/// The observables of a packing, as printed by `jamrheo inspect --format json` and stored as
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

    /// Every build of the pair kernel (portable; AVX2 and AVX-512 with gathers or scalar loads)
    /// agrees bitwise (forces, energy, stress, pressure) on a dense random start at several
    /// strains, and to rounding with a brute-force O(N²) sum over minimum images that shares no
    /// code with the kernel.
    #[test]
    fn pair_kernel_variants_agree_bitwise_and_with_brute_force() {
        use crate::kernel::neighbour::brute_force_pairs;
        let pot = SoftSpherePotential::default();
        for (n, gamma) in [(37usize, 0.0), (300, 0.31), (300, -0.77), (1000, 2.45)] {
            let mut cfg = crate::random::random_configuration(n, &Mixture::default(), 0.9, n as u64);
            cfg.shear_affinely(gamma);
            let mut field = Interaction::new(pot);
            field.neighbours.build(&cfg);
            let isas = PairKernel::ALL;
            assert!(
                isas.contains(&PairKernel::fastest()) && PairKernel::fastest().available() == PairKernel::fastest()
            );
            let runs: Vec<(Evaluation, Vec<[f64; 2]>)> = isas
                .iter()
                .map(|&isa| {
                    let mut f = vec![[0.0; 2]; n];
                    (field.accumulate_harmonic_on(isa, &cfg, &mut f), f)
                })
                .collect();
            for (isa, r) in isas.iter().zip(&runs).skip(1) {
                assert_eq!(r.0, runs[0].0, "{isa:?} vs portable");
                assert!(
                    r.1.iter()
                        .zip(&runs[0].1)
                        .all(|(a, b)| a[0].to_bits() == b[0].to_bits() && a[1].to_bits() == b[1].to_bits()),
                    "{isa:?}"
                );
            }
            // brute force: every pair in contact, minimum image, U = ε/2 (1 − r/d)²
            let mut energy = 0.0;
            let mut stress = 0.0;
            let mut forces = vec![[0.0; 2]; n];
            for (j, k) in brute_force_pairs(&cfg, 0.0) {
                let [dx, dy] = cfg.cell.separation(cfg.positions[j], cfg.positions[k]);
                let d = 0.5 * (cfg.diameters[j] + cfg.diameters[k]);
                let r = dx.hypot(dy);
                energy += 0.5 * (1.0 - r / d).powi(2);
                let f = (1.0 - r / d) / d; // −U'(r)
                forces[j][0] += f * dx / r;
                forces[j][1] += f * dy / r;
                forces[k][0] -= f * dx / r;
                forces[k][1] -= f * dy / r;
                stress += -f * dx * dy / r;
            }
            let (ev, f) = &runs[0];
            assert!(energy > 0.0);
            assert!((ev.energy - energy).abs() < 1e-12 * energy, "{} vs {energy}", ev.energy);
            assert!((ev.shear_stress - stress / cfg.cell.area()).abs() < 1e-12 * energy);
            for (a, b) in f.iter().zip(&forces) {
                assert!((a[0] - b[0]).abs() < 1e-12 && (a[1] - b[1]).abs() < 1e-12);
            }
        }
    }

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
