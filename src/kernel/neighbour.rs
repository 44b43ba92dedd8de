//! Partition: an O(N) cell list feeding a Verlet (half) neighbour list, valid under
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

/// Verlet neighbour list in compressed-row form, built through a cell list.
#[derive(Clone, Debug)]
pub struct NeighbourList {
    skin: f64,
    /// `starts[j]..starts[j+1]` indexes the neighbours `k > j` of particle `j`.
    starts: Vec<u32>,
    neighbours: Vec<u32>,
    /// Per listed pair, the periodic image of `k` seen from `j`, resolved at build time as a
    /// code `(iy + 1)·5 + (ix + 2)`, `ix ∈ −2..=2`, `iy ∈ −1..=1`: the separation is
    /// `r_j − r_k + (ix L + iy·offset, iy L)` with the *current* Lees-Edwards offset (see
    /// [`Self::shift_table`]). Valid while the list is: no particle wraps across the box
    /// between builds (a wrap forces a rebuild) and `round γ` is unchanged.
    shift_codes: Vec<u8>,
    reference_positions: Vec<[f64; 2]>,
    reference_cell: Option<LeesEdwardsBox>,
    list_range: f64,
    builds: u64,
    // cell-list scratch, kept to avoid allocation per build
    cell_of: Vec<u32>,
    cell_starts: Vec<u32>,
    cell_members: Vec<u32>,
    /// Largest listed index (0 when empty), for the pair loop's single bounds check.
    max_index: u32,
}

impl NeighbourList {
    /// An empty list with the given skin (units `D_S`); it builds on first use.
    pub fn new(skin: f64) -> Self {
        Self {
            skin,
            starts: Vec::new(),
            neighbours: Vec::new(),
            shift_codes: Vec::new(),
            reference_positions: Vec::new(),
            reference_cell: None,
            list_range: 0.0,
            builds: 0,
            cell_of: Vec::new(),
            cell_starts: Vec::new(),
            cell_members: Vec::new(),
            max_index: 0,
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
        // build shows a displacement of order L and triggers a (conservative) rebuild. The
        // branch-free max-reduction vectorises.
        let max2 = cfg
            .positions
            .iter()
            .zip(&self.reference_positions)
            .map(|(p, p0)| {
                let dx = p[0] - (p0[0] + dgamma * p0[1]);
                let dy = p[1] - p0[1];
                dx * dx + dy * dy
            })
            .fold(0.0, f64::max);
        max2 > limit2
    }

    /// Builds the list from scratch through the cell list.
    pub fn build(&mut self, cfg: &Configuration) {
        let n = cfg.len();
        let l = cfg.cell.length();
        let offset = cfg.cell.image_offset();
        let d_max = cfg.diameters.iter().cloned().fold(0.0, f64::max);
        self.list_range = d_max + self.skin;
        let range = self.list_range;
        let mut nc = (l / range).floor() as usize;
        if nc < 3 {
            nc = 1;
        }
        let w = l / nc as f64;
        // counting sort of particles into cells (stable: members sorted by index)
        self.cell_of.clear();
        self.cell_starts.clear();
        self.cell_starts.resize(nc * nc + 1, 0);
        let cell_index = |x: f64| ((x / w) as usize).min(nc - 1);
        for p in &cfg.positions {
            let c = cell_index(p[1]) * nc + cell_index(p[0]);
            self.cell_of.push(c as u32);
            self.cell_starts[c + 1] += 1;
        }
        for c in 0..nc * nc {
            self.cell_starts[c + 1] += self.cell_starts[c];
        }
        self.cell_members.clear();
        self.cell_members.resize(n, 0);
        let mut fill = self.cell_starts.clone();
        for (j, &c) in self.cell_of.iter().enumerate() {
            self.cell_members[fill[c as usize] as usize] = j as u32;
            fill[c as usize] += 1;
        }

        self.starts.clear();
        self.neighbours.clear();
        self.shift_codes.clear();
        self.starts.push(0);
        let mut candidates: Vec<usize> = Vec::with_capacity(16);
        let skin = self.skin;
        for j in 0..n {
            let [xj, yj] = cfg.positions[j];
            let dj = cfg.diameters[j];
            candidates.clear();
            let cy = cell_index(yj) as isize;
            for drow in -1isize..=1 {
                let mut row = cy + drow;
                // x position at which this row's particles must be looked for
                let mut x_seen = xj;
                if row < 0 {
                    row += nc as isize;
                    x_seen += offset;
                } else if row >= nc as isize {
                    row -= nc as isize;
                    x_seen -= offset;
                }
                let lo = ((x_seen - range) / w).floor() as isize;
                let hi = ((x_seen + range) / w).floor() as isize;
                for cx in lo..=hi {
                    let cx = cx.rem_euclid(nc as isize) as usize;
                    candidates.push(row as usize * nc + cx);
                }
            }
            candidates.sort_unstable();
            candidates.dedup();
            for &c in &candidates {
                let members = &self.cell_members
                    [self.cell_starts[c] as usize..self.cell_starts[c + 1] as usize];
                for &k in members {
                    let k = k as usize;
                    if k <= j {
                        continue;
                    }
                    let rx = xj - cfg.positions[k][0];
                    let ry = yj - cfg.positions[k][1];
                    let [dx, dy] = minimum_image(rx, ry, l, offset);
                    let cut = 0.5 * (dj + cfg.diameters[k]) + skin;
                    if dx * dx + dy * dy < cut * cut {
                        self.neighbours.push(k as u32);
                        let iy = ((dy - ry) / l).round();
                        let ix = ((dx - rx - iy * offset) / l).round();
                        debug_assert!(iy.abs() <= 1.0 && ix.abs() <= 2.0);
                        self.shift_codes.push(((iy + 1.0) * 5.0 + (ix + 2.0)) as u8);
                    }
                }
            }
            self.starts.push(self.neighbours.len() as u32);
        }
        self.max_index = self.neighbours.iter().copied().max().unwrap_or(0);
        self.reference_positions.clear();
        self.reference_positions.extend_from_slice(&cfg.positions);
        self.reference_cell = Some(cfg.cell);
        self.builds += 1;
    }

    /// The neighbours `k > j` of particle `j`.
    #[inline(always)]
    pub fn neighbours_of(&self, j: usize) -> &[u32] {
        &self.neighbours[self.starts[j] as usize..self.starts[j + 1] as usize]
    }

    /// The listed neighbours `k > j` of `j` (`k` and image code), for the pair loops.
    #[inline(always)]
    pub fn neighbours_and_shifts_of(&self, j: usize) -> (&[u32], &[u8]) {
        let range = self.starts[j] as usize..self.starts[j + 1] as usize;
        (&self.neighbours[range.clone()], &self.shift_codes[range])
    }

    /// The 15 image shifts indexed by the codes of [`Self::neighbours_and_shifts_of`], for a box
    /// of side `l` whose upper image is shifted by `offset` (the current
    /// [`LeesEdwardsBox::image_offset`]): code `(iy + 1)·5 + (ix + 2)` ↦ `(ix l + iy offset, iy l)`.
    /// The unshifted code 7 is exactly `(0, 0)`.
    #[inline]
    pub fn shift_table(l: f64, offset: f64) -> [[f64; 2]; 16] {
        let mut t = [[0.0; 2]; 16];
        for iy in -1i32..=1 {
            for ix in -2i32..=2 {
                let code = ((iy + 1) * 5 + (ix + 2)) as usize;
                t[code] = [ix as f64 * l + iy as f64 * offset, iy as f64 * l];
            }
        }
        t
    }

    /// The largest listed neighbour index (0 for an empty list).
    pub fn max_index(&self) -> u32 {
        self.max_index
    }

    /// Number of listed pairs.
    pub fn len(&self) -> usize {
        self.neighbours.len()
    }

    /// True when no pair is listed.
    pub fn is_empty(&self) -> bool {
        self.neighbours.is_empty()
    }

    /// Number of particles the list was built for.
    pub fn particles(&self) -> usize {
        self.starts.len().saturating_sub(1)
    }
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
