//! Space: the square Lees-Edwards box (paper, section II: "shear stabilization … under
//! Lees-Edwards boundary conditions").
//!
//! The box has side `L` and an accumulated shear strain `γ` (any real number). The periodic
//! image across `y = L` is shifted by `γ L` in `x`; because a shift by `L` in `x` is itself a
//! lattice vector, only the remapped offset `γ − round(γ) ∈ [−½, ½]` enters the geometry, so
//! `γ` and `γ + 1` describe the same box (tested). Positions are kept wrapped in `[0, L)²`.
//!
//! Sign convention (used throughout the crate): a positive strain increment `Δγ` moves every
//! point affinely by `x → x + Δγ·y`, i.e. the top of the box moves in `+x`.

use serde::{Deserialize, Serialize};

/// A 2D square box with Lees-Edwards (sliding-brick) boundaries.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct LeesEdwardsBox {
    /// Side length `L` in units of `D_S`.
    length: f64,
    /// Accumulated shear strain `γ` (dimensionless), never remapped, so the history is kept.
    strain: f64,
}

impl LeesEdwardsBox {
    /// A box of side `length` at strain `strain`. `length` must be finite and positive
    /// (checked by the callers that read user input).
    pub fn new(length: f64, strain: f64) -> Self {
        Self { length, strain }
    }

    /// Side length `L`.
    #[inline]
    pub fn length(&self) -> f64 {
        self.length
    }

    /// Accumulated shear strain `γ`.
    #[inline]
    pub fn strain(&self) -> f64 {
        self.strain
    }

    /// Area `L²`.
    #[inline]
    pub fn area(&self) -> f64 {
        self.length * self.length
    }

    /// The x shift of the image above the box, `(γ − round γ) L ∈ [−L/2, L/2]`.
    #[inline]
    pub fn image_offset(&self) -> f64 {
        (self.strain - self.strain.round()) * self.length
    }

    /// Adds `dgamma` to the strain (the box only; see [`Self::shear_affinely`]).
    pub fn add_strain(&mut self, dgamma: f64) {
        self.strain += dgamma;
    }

    /// Rescales the side length (affine compression/decompression of the box only).
    pub fn set_length(&mut self, length: f64) {
        self.length = length;
    }

    /// Applies an affine shear increment `Δγ` to positions and box: `x → x + Δγ y`, `γ → γ + Δγ`,
    /// then rewraps the positions.
    pub fn shear_affinely(&mut self, positions: &mut [[f64; 2]], dgamma: f64) {
        self.strain += dgamma;
        for p in positions.iter_mut() {
            p[0] += dgamma * p[1];
            *p = self.wrap(*p);
        }
    }

    /// Maps a point into the primary cell `[0, L)²` with the Lees-Edwards rule: crossing the
    /// top (bottom) boundary subtracts (adds) the image offset from x.
    #[inline]
    pub fn wrap(&self, p: [f64; 2]) -> [f64; 2] {
        let l = self.length;
        let [mut x, mut y] = p;
        // fast path: a point that moved by less than a box length needs at most one shift
        if !(0.0..l).contains(&y) {
            let ny = (y / l).floor();
            y -= ny * l;
            x -= ny * self.image_offset();
            if y >= l {
                // floor-based wrapping can land exactly on L for tiny negative inputs
                y -= l;
            }
        }
        if !(0.0..l).contains(&x) {
            x -= (x / l).floor() * l;
            if x >= l {
                x -= l;
            }
        }
        [x, y]
    }

    /// Minimum-image separation `r_j − r_k` of two wrapped points. Exact for every pair closer
    /// than `L/2` (every interacting pair: the callers require `L > 2 r_cut`).
    #[inline(always)]
    pub fn separation(&self, a: [f64; 2], b: [f64; 2]) -> [f64; 2] {
        minimum_image(a[0] - b[0], a[1] - b[1], self.length, self.image_offset())
    }
}

/// Minimum image of a raw difference `(dx, dy)` of two wrapped points (`|dx|, |dy| < L`) in a
/// box of side `l` whose upper image is shifted by `offset ∈ [−L/2, L/2]`.
///
/// Branches instead of `round()` keep the hot loop free of libm calls.
#[inline(always)]
pub fn minimum_image(mut dx: f64, mut dy: f64, l: f64, offset: f64) -> [f64; 2] {
    let half = 0.5 * l;
    if dy > half {
        dy -= l;
        dx -= offset;
    } else if dy < -half {
        dy += l;
        dx += offset;
    }
    // now |dx| < 1.5 L
    if dx > half {
        dx -= l;
        if dx > half {
            dx -= l;
        }
    } else if dx < -half {
        dx += l;
        if dx < -half {
            dx += l;
        }
    }
    [dx, dy]
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn wrap_keeps_points_in_the_primary_cell_and_applies_the_shift() {
        let b = LeesEdwardsBox::new(10.0, 0.3);
        let w = b.wrap([1.0, 10.5]);
        assert!((w[1] - 0.5).abs() < 1e-15);
        assert!((w[0] - (1.0 - 3.0 + 10.0)).abs() < 1e-14);
        let w = b.wrap([-0.25, -0.5]);
        assert!((w[1] - 9.5).abs() < 1e-15);
        assert!((w[0] - (-0.25 + 3.0)).abs() < 1e-14);
    }

    #[test]
    fn separation_is_the_nearest_image_for_every_strain() {
        // brute-force oracle over the 5x5 nearest image lattice vectors
        for &g in &[0.0, 0.3, -0.7, 1.7, 0.5, -0.5, 12.25] {
            let b = LeesEdwardsBox::new(7.0, g);
            let mut s = 12345u64;
            let mut next = || {
                s = s.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
                ((s >> 11) as f64) / ((1u64 << 53) as f64)
            };
            for _ in 0..2000 {
                let a = [7.0 * next(), 7.0 * next()];
                let c = [7.0 * next(), 7.0 * next()];
                let d = b.separation(a, c);
                let mut best = f64::INFINITY;
                for iy in -2..=2 {
                    for ix in -3..=3 {
                        let dx = a[0] - c[0] + ix as f64 * 7.0 + iy as f64 * g * 7.0;
                        let dy = a[1] - c[1] + iy as f64 * 7.0;
                        best = best.min(dx.hypot(dy));
                    }
                }
                let r = d[0].hypot(d[1]);
                if best < 3.5 {
                    assert!((r - best).abs() < 1e-12, "gamma {g}: {r} vs {best}");
                }
            }
        }
    }
}
