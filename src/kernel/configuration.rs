//! The state the kernel works on: positions, diameters and the Lees-Edwards box.
//!
//! A `Configuration` is complete: together with the potential it determines energy, forces and
//! stress, so a checkpoint of a protocol stores exactly this (plus the protocol's own counters).

use super::geometry::LeesEdwardsBox;
use super::model::{box_length_for, packing_fraction};
use super::simd::{multiversion, LANES};
use serde::{Deserialize, Serialize};

/// Positions (wrapped into `[0, L)²`, units `D_S`), diameters and box of one packing.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Configuration {
    /// Particle positions `r_j = (x_j, y_j)`.
    pub positions: Vec<[f64; 2]>,
    /// Particle diameters `D_j`.
    pub diameters: Vec<f64>,
    /// The box: side `L` and accumulated strain `γ`.
    pub cell: LeesEdwardsBox,
}

impl Default for Configuration {
    /// No particles in a unit box at zero strain (an empty buffer to be filled).
    fn default() -> Self {
        Self { positions: Vec::new(), diameters: Vec::new(), cell: LeesEdwardsBox::new(1.0, 0.0) }
    }
}

impl Configuration {
    /// A configuration from raw parts; positions are wrapped into the primary cell.
    pub fn new(positions: Vec<[f64; 2]>, diameters: Vec<f64>, cell: LeesEdwardsBox) -> Self {
        let mut c = Self { positions, diameters, cell };
        c.wrap_positions();
        c
    }

    /// Number of particles `N`.
    pub fn len(&self) -> usize {
        self.positions.len()
    }

    /// True when there are no particles.
    pub fn is_empty(&self) -> bool {
        self.positions.is_empty()
    }

    /// Packing fraction `φ`.
    pub fn packing_fraction(&self) -> f64 {
        packing_fraction(&self.diameters, self.cell.length())
    }

    /// Wraps every position into `[0, L)²` (Lees-Edwards rule).
    pub fn wrap_positions(&mut self) {
        wrap_all(&mut self.positions, self.cell);
    }

    /// Affine simple shear by `Δγ`: `x → x + Δγ y` and `γ → γ + Δγ`.
    pub fn shear_affinely(&mut self, dgamma: f64) {
        self.cell.shear_affinely(&mut self.positions, dgamma);
    }

    /// Affine compression (or decompression) to packing fraction `phi`: box and positions are
    /// rescaled by the same factor, the strain is unchanged.
    pub fn rescale_to_packing_fraction(&mut self, phi: f64) {
        let new_length = box_length_for(&self.diameters, phi);
        let s = new_length / self.cell.length();
        for p in self.positions.iter_mut() {
            p[0] *= s;
            p[1] *= s;
        }
        self.cell.set_length(new_length);
        self.wrap_positions();
    }
}

multiversion! {
    /// [`wrap_all_body`] on the widest instruction set the CPU runs.
    fn wrap_all(positions: &mut [[f64; 2]], cell: LeesEdwardsBox) -> () = wrap_all_body;
}

/// [`LeesEdwardsBox::wrap`] of every position, tested [`LANES`] at a time: a chunk whose
/// points are all inside the box (the common case, a vectorised test) is left as it is, which is
/// what `wrap` would return for each of them.
#[inline(always)]
fn wrap_all_body(positions: &mut [[f64; 2]], cell: LeesEdwardsBox) {
    let l = cell.length();
    for chunk in positions.chunks_mut(LANES) {
        let inside = chunk.iter().fold(true, |ok, p| ok & (p[0] >= 0.0) & (p[0] < l) & (p[1] >= 0.0) & (p[1] < l));
        if !inside {
            for p in chunk.iter_mut() {
                *p = cell.wrap(*p);
            }
        }
    }
}
