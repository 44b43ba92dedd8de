//! Partition: an O(N) cell list feeding a Verlet (half) neighbour list, stored as flat pair
//! arrays, valid under
//! Lees-Edwards boundaries at any strain.
//!
//! A pair `(j, k)`, `k > j`, is listed when `r_jk < D_jk + skin` at build time. The list stays
//! valid while no listed-out pair can have come into contact. Writing the current position as
//! the build position plus the affine motion plus a non-affine part `d_j`,
//! `r_j = r_j⁰ + Δγ y_j⁰ e_x + d_j`, the change of any pair separation is
//! `d_j − d_k + Δγ Δy⁰_jk e_x`, bounded by `2 max|d| + |Δγ| r_list`. The list is rebuilt when that
//! bound exceeds the skin (the affine part is therefore included, but only as the pair
//! separation actually feels it), whenever the box side changed, and whenever a particle
//! wrapped across the box (its raw displacement is then of order L).
//!
//! Cells are square, at least `max D + skin` wide. A row of cells seen across the top (bottom)
//! boundary is shifted by `+offset` (`−offset`), so the cells searched in such a row are found
//! from `x ∓ offset`. [`brute_force_pairs`] is the O(N²) oracle the tests compare against.

use super::configuration::Configuration;
use super::geometry::{minimum_image, LeesEdwardsBox};
use super::simd::{maximum, multiversion};

/// The pair arrays are padded to a multiple of [`LANES`] with inert pairs (see [`PAD_CODE`]),
/// so the pair kernel runs in whole chunks.
pub use super::simd::LANES;

/// Image code of the padding pairs `(0, 0)`: its shift `(L, L)` puts the pair at distance
/// `√2 L`, out of contact, so every term it contributes is an exact zero.
pub const PAD_CODE: u8 = 15;

/// Verlet neighbour list as flat pair arrays (structure of arrays), built through a cell list.
#[derive(Clone, Debug)]
pub struct NeighbourList {
    skin: f64,
    /// Listed pairs `(j, k)`, `j < k`, in build order (by the cell of `j`, then `j`), padded to a
    /// multiple of [`LANES`] with `(0, 0, PAD_CODE)`.
    pair_j: Vec<u32>,
    pair_k: Vec<u32>,
    /// Per listed pair, the periodic image of `k` seen from `j`, resolved at build time as a
    /// code `(iy + 1)·5 + (ix + 2)`, `ix ∈ −2..=2`, `iy ∈ −1..=1`: the separation is
    /// `r_j − r_k + (ix L + iy·offset, iy L)` with the *current* Lees-Edwards offset (see
    /// [`Self::shift_table`]). Valid while the list is: no particle wraps across the box
    /// between builds (a wrap forces a rebuild) and `round γ` is unchanged.
    pair_code: Vec<u8>,
    /// Number of real (unpadded) pairs.
    pairs: usize,
    /// Number of particles the list was built for.
    particles: usize,
    /// Largest index in the pair arrays (0 when empty), for the pair kernel's one bounds check.
    max_index: u32,
    reference_positions: Vec<[f64; 2]>,
    reference_cell: Option<LeesEdwardsBox>,
    list_range: f64,
    builds: u64,
    // cell-list scratch, kept to avoid allocation per build
    cell_of: Vec<u32>,
    cell_starts: Vec<u32>,
    cell_members: Vec<u32>,
}

impl NeighbourList {
    /// An empty list with the given skin (units `D_S`); it builds on first use.
    pub fn new(skin: f64) -> Self {
        Self {
            skin,
            pair_j: Vec::new(),
            pair_k: Vec::new(),
            pair_code: Vec::new(),
            pairs: 0,
            particles: 0,
            max_index: 0,
            reference_positions: Vec::new(),
            reference_cell: None,
            list_range: 0.0,
            builds: 0,
            cell_of: Vec::new(),
            cell_starts: Vec::new(),
            cell_members: Vec::new(),
        }
    }

    /// The skin added to every contact distance.
    pub fn skin(&self) -> f64 {
        self.skin
    }

    /// How many times the list was built.
    pub fn builds(&self) -> u64 {
        self.builds
    }

    /// Forgets the list so that the next [`Self::update`] rebuilds it. Protocols call this at the
    /// start of every minimisation, so that the pair order (and hence every floating-point sum)
    /// depends only on the configuration, never on the history: resumed runs stay bitwise equal.
    pub fn invalidate(&mut self) {
        self.reference_cell = None;
    }

    /// Rebuilds the list if the configuration moved too far since the last build; returns
    /// whether it rebuilt.
    pub fn update(&mut self, cfg: &Configuration) -> bool {
        if self.needs_rebuild(cfg) {
            self.build(cfg);
            true
        } else {
            false
        }
    }

    /// Whether the list may miss a pair within contact distance.
    pub fn needs_rebuild(&self, cfg: &Configuration) -> bool {
        let Some(reference) = self.reference_cell else { return true };
        if reference.length() != cfg.cell.length()
            || self.reference_positions.len() != cfg.len()
            // the stored image shifts use the remapped offset γ − round γ
            || reference.strain().round() != cfg.cell.strain().round()
        {
            return true;
        }
        let dgamma = cfg.cell.strain() - reference.strain();
        let affine_bound = dgamma.abs() * self.list_range;
        if affine_bound >= self.skin {
            return true;
        }
        let limit = 0.5 * (self.skin - affine_bound);
        let limit2 = limit * limit;
        // Raw differences, no minimum image: a particle that wrapped across the box since the
        // build shows a displacement of order L and triggers a (conservative) rebuild.
        let max2 = max_displacement2(&cfg.positions, &self.reference_positions, dgamma);
        max2 > limit2
    }

    /// Builds the list from scratch through the cell list.
    ///
    /// Each cell visits its 3 × 3 (across the sheared boundary 3 × 4) neighbouring cell
    /// images; the image shift of every pair found through one visit is the same, so it is
    /// resolved once per visited cell image — the Lees-Edwards offset per cell pair, not per
    /// particle pair — and no minimum image is taken. Needs `L ≥ 3 (max D + skin)` (then at most
    /// one image of a particle is in range); smaller boxes are listed by the O(N²) minimum-image
    /// scan.
    pub fn build(&mut self, cfg: &Configuration) {
        let n = cfg.len();
        let l = cfg.cell.length();
        let offset = cfg.cell.image_offset();
        let d_max = cfg.diameters.iter().cloned().fold(0.0, f64::max);
        self.list_range = d_max + self.skin;
        let range = self.list_range;
        self.pair_j.clear();
        self.pair_k.clear();
        self.pair_code.clear();
        let nc = (l / range).floor() as usize;
        if nc < 3 {
            self.build_small_box(cfg);
        } else {
            self.build_cells(cfg, nc, l, offset);
        }
        self.pairs = self.pair_j.len();
        self.particles = n;
        self.max_index = self.pair_k.iter().copied().max().unwrap_or(0);
        while !self.pair_j.len().is_multiple_of(LANES) {
            self.pair_j.push(0);
            self.pair_k.push(0);
            self.pair_code.push(PAD_CODE);
        }
        self.reference_positions.clear();
        self.reference_positions.extend_from_slice(&cfg.positions);
        self.reference_cell = Some(cfg.cell);
        self.builds += 1;
    }

    /// The cell-list build of [`Self::build`] on `nc × nc ≥ 3 × 3` cells.
    fn build_cells(&mut self, cfg: &Configuration, nc: usize, l: f64, offset: f64) {
        let w = l / nc as f64;
        let range = self.list_range;
        let skin = self.skin;
        // counting sort of particles into cells (stable: members sorted by index)
        let cell_index = |x: f64| ((x / w) as usize).min(nc - 1);
        self.cell_of.clear();
        self.cell_starts.clear();
        self.cell_starts.resize(nc * nc + 1, 0);
        for p in &cfg.positions {
            let c = cell_index(p[1]) * nc + cell_index(p[0]);
            self.cell_of.push(c as u32);
            self.cell_starts[c + 1] += 1;
        }
        for c in 0..nc * nc {
            self.cell_starts[c + 1] += self.cell_starts[c];
        }
        self.cell_members.clear();
        self.cell_members.resize(cfg.len(), 0);
        for (j, &c) in self.cell_of.iter().enumerate() {
            let slot = &mut self.cell_starts[c as usize];
            self.cell_members[*slot as usize] = j as u32;
            *slot += 1;
        }
        // the fill advanced every start to the next cell's: shift back
        for c in (1..=nc * nc).rev() {
            self.cell_starts[c] = self.cell_starts[c - 1];
        }
        self.cell_starts[0] = 0;

        let table = Self::shift_table(l, offset);
        // The cell images within range of one cell, as runs of consecutive columns of one row
        // seen through one image: each run's members are one contiguous slice of
        // `cell_members` (cells are stored row-major) with one image code.
        let mut runs: Vec<(u32, u32, u8)> = Vec::with_capacity(6);
        let (pos, diam) = (&cfg.positions, &cfg.diameters);
        let starts = &self.cell_starts;
        let mut count = 0;
        for cy in 0..nc {
            for cx in 0..nc {
                runs.clear();
                for drow in -1isize..=1 {
                    // k's image: r_k + (wx L + wy offset, wy L); the code is that shift negated
                    let raw = cy as isize + drow;
                    let wy = raw.div_euclid(nc as isize);
                    let row = raw.rem_euclid(nc as isize) as usize;
                    let x_seen = -(wy as f64) * offset;
                    let lo = ((cx as f64 * w + x_seen - range) / w).floor() as isize;
                    let hi = (((cx + 1) as f64 * w + x_seen + range) / w).floor() as isize;
                    let mut first = lo;
                    while first <= hi {
                        let wx = first.div_euclid(nc as isize);
                        let last = hi.min((wx + 1) * nc as isize - 1);
                        let col = |raw_col: isize| row * nc + raw_col.rem_euclid(nc as isize) as usize;
                        let code = image_code(-wx, -wy);
                        runs.push((starts[col(first)], starts[col(last) + 1], code));
                        first = last + 1;
                    }
                }
                let c = cy * nc + cx;
                let candidates: usize = runs.iter().map(|&(b, e, _)| (e - b) as usize).sum();
                for &j in &self.cell_members[starts[c] as usize..starts[c + 1] as usize] {
                    let j = j as usize;
                    let [xj, yj] = pos[j];
                    let dj = diam[j];
                    // branch-free compaction: every candidate is written at `count`, which
                    // advances only for a listed pair (the k > j and distance tests are
                    // data-dependent coin flips a branch would mispredict)
                    if self.pair_j.len() < count + candidates {
                        let grown = (count + candidates).max(2 * self.pair_j.len());
                        self.pair_j.resize(grown, 0);
                        self.pair_k.resize(grown, 0);
                        self.pair_code.resize(grown, 0);
                    }
                    for &(begin, end, code) in &runs {
                        let shift = table[code as usize];
                        for &k in &self.cell_members[begin as usize..end as usize] {
                            let k = k as usize;
                            let dx = xj - pos[k][0] + shift[0];
                            let dy = yj - pos[k][1] + shift[1];
                            let cut = 0.5 * (dj + diam[k]) + skin;
                            let listed = (k > j) & (dx * dx + dy * dy < cut * cut);
                            self.pair_j[count] = j as u32;
                            self.pair_k[count] = k as u32;
                            self.pair_code[count] = code;
                            count += listed as usize;
                        }
                    }
                }
            }
        }
        self.pair_j.truncate(count);
        self.pair_k.truncate(count);
        self.pair_code.truncate(count);
    }

    /// Boxes narrower than three list ranges: every pair by its minimum image, O(N²).
    fn build_small_box(&mut self, cfg: &Configuration) {
        let l = cfg.cell.length();
        let offset = cfg.cell.image_offset();
        for j in 0..cfg.len() {
            for k in j + 1..cfg.len() {
                let rx = cfg.positions[j][0] - cfg.positions[k][0];
                let ry = cfg.positions[j][1] - cfg.positions[k][1];
                let [dx, dy] = minimum_image(rx, ry, l, offset);
                let cut = 0.5 * (cfg.diameters[j] + cfg.diameters[k]) + self.skin;
                if dx * dx + dy * dy < cut * cut {
                    let iy = ((dy - ry) / l).round() as isize;
                    let ix = ((dx - rx - iy as f64 * offset) / l).round() as isize;
                    self.pair_j.push(j as u32);
                    self.pair_k.push(k as u32);
                    self.pair_code.push(image_code(ix, iy));
                }
            }
        }
    }

    /// The listed pairs `(j, k)`, `j < k`, in the kernel's order (padding excluded).
    pub fn pairs(&self) -> impl Iterator<Item = (usize, usize)> + '_ {
        self.pair_j[..self.pairs].iter().zip(&self.pair_k[..self.pairs]).map(|(&j, &k)| (j as usize, k as usize))
    }

    /// The padded pair arrays `(j, k, image code)`, each a multiple of [`LANES`] long, every
    /// index `< particles()` (or 0 when the list is empty), for the pair kernel.
    #[inline]
    pub fn padded_pairs(&self) -> (&[u32], &[u32], &[u8]) {
        (&self.pair_j, &self.pair_k, &self.pair_code)
    }

    /// The 16 image shifts indexed by the codes of [`Self::padded_pairs`], for a box of side `l`
    /// whose upper image is shifted by `offset` (the current [`LeesEdwardsBox::image_offset`]):
    /// code `(iy + 1)·5 + (ix + 2)` ↦ `(ix l + iy offset, iy l)`; the unshifted code 7 is exactly
    /// `(0, 0)`, the padding code [`PAD_CODE`] is `(l, l)`.
    #[inline]
    pub fn shift_table(l: f64, offset: f64) -> [[f64; 2]; 16] {
        let mut t = [[0.0; 2]; 16];
        for iy in -1isize..=1 {
            for ix in -2isize..=2 {
                t[image_code(ix, iy) as usize] = [ix as f64 * l + iy as f64 * offset, iy as f64 * l];
            }
        }
        t[PAD_CODE as usize] = [l, l];
        t
    }

    /// The largest index in [`Self::padded_pairs`] (0 for an empty list; `k > j` for every pair).
    pub fn max_index(&self) -> u32 {
        self.max_index
    }

    /// Number of listed pairs (padding excluded).
    pub fn len(&self) -> usize {
        self.pairs
    }

    /// True when no pair is listed.
    pub fn is_empty(&self) -> bool {
        self.pairs == 0
    }

    /// Number of particles the list was built for.
    pub fn particles(&self) -> usize {
        self.particles
    }
}

/// The image code `(iy + 1)·5 + (ix + 2)` of the shift `(ix L + iy·offset, iy L)`,
/// `ix ∈ −2..=2`, `iy ∈ −1..=1` (see [`NeighbourList::shift_table`]).
#[inline]
fn image_code(ix: isize, iy: isize) -> u8 {
    debug_assert!(ix.abs() <= 2 && iy.abs() <= 1);
    ((iy + 1) * 5 + (ix + 2)) as u8
}

multiversion! {
    /// [`max_displacement2_body`] on the widest instruction set the CPU runs.
    fn max_displacement2(positions: &[[f64; 2]], reference: &[[f64; 2]], dgamma: f64) -> f64 = max_displacement2_body;
}

/// `max_j |r_j − (r⁰_j + Δγ y⁰_j e_x)|²`, the non-affine displacement since the build, as a
/// lane-wise maximum (vectorises; exact, so the same on every instruction set).
#[inline(always)]
fn max_displacement2_body(positions: &[[f64; 2]], reference: &[[f64; 2]], dgamma: f64) -> f64 {
    let mut max = [0.0; LANES];
    for (p, p0) in positions.chunks(LANES).zip(reference.chunks(LANES)) {
        for (l, (p, p0)) in p.iter().zip(p0).enumerate() {
            let dx = p[0] - (p0[0] + dgamma * p0[1]);
            let dy = p[1] - p0[1];
            let d2 = dx * dx + dy * dy;
            max[l] = if d2 > max[l] { d2 } else { max[l] };
        }
    }
    maximum(max)
}

/// O(N²) oracle: every pair `j < k` with `r_jk < D_jk + margin`, in lexicographic order.
pub fn brute_force_pairs(cfg: &Configuration, margin: f64) -> Vec<(usize, usize)> {
    let mut out = Vec::new();
    for j in 0..cfg.len() {
        for k in j + 1..cfg.len() {
            let [dx, dy] = cfg.cell.separation(cfg.positions[j], cfg.positions[k]);
            let cut = 0.5 * (cfg.diameters[j] + cfg.diameters[k]) + margin;
            if dx * dx + dy * dy < cut * cut {
                out.push((j, k));
            }
        }
    }
    out
}
