//! The model: bidisperse soft discs and their pair potential (paper, eqn 1).
//!
//! `U(r) = (ε/α)(1 − r/D_jk)^α Θ(D_jk − r)` with `D_jk = (D_j + D_k)/2`. Units: lengths in the
//! small diameter `D_S`, energies in `ε`, time in `t0 = ζ D_S²/ε`, stresses in `ε/D_S²`.
//! The exponent `α` is general; `α = 2` (harmonic, the paper's choice) has its own exact fast
//! path, every other `α > 1` goes through `powf`.

use serde::{Deserialize, Serialize};

/// Pair potential `U(r) = (ε/α)(1 − r/D)^α` for `r < D` (eqn 1).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct SoftSpherePotential {
    /// Exponent α (2 = harmonic, 2.5 = Hertzian); must be > 1 so that the force is continuous.
    pub alpha: f64,
    /// Energy scale ε.
    pub epsilon: f64,
}

impl Default for SoftSpherePotential {
    /// Harmonic contacts with ε = 1, as in the paper (section II).
    fn default() -> Self {
        Self { alpha: 2.0, epsilon: 1.0 }
    }
}

/// Value and first two radial derivatives of the pair potential at one separation.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PairTerms {
    /// `U(r)`.
    pub energy: f64,
    /// `t = dU/dr` (negative: repulsive).
    pub tension: f64,
    /// `κ = d²U/dr²`.
    pub stiffness: f64,
}

impl SoftSpherePotential {
    /// True for the harmonic exponent, which takes the `powf`-free path.
    #[inline]
    pub fn is_harmonic(&self) -> bool {
        self.alpha == 2.0
    }

    /// `U(r)` and `dU/dr` for an overlapping pair (`r < d`); callers test the overlap.
    #[inline(always)]
    pub fn energy_and_tension(&self, r: f64, d: f64) -> (f64, f64) {
        let inv_d = 1.0 / d;
        let h = 1.0 - r * inv_d;
        if self.is_harmonic() {
            (0.5 * self.epsilon * h * h, -self.epsilon * h * inv_d)
        } else {
            let hm1 = h.powf(self.alpha - 1.0);
            (self.epsilon / self.alpha * hm1 * h, -self.epsilon * hm1 * inv_d)
        }
    }

    /// `U`, `dU/dr` and `d²U/dr²` at `r`, zero beyond contact (`r ≥ d`).
    pub fn terms(&self, r: f64, d: f64) -> PairTerms {
        if r >= d {
            return PairTerms { energy: 0.0, tension: 0.0, stiffness: 0.0 };
        }
        let (energy, tension) = self.energy_and_tension(r, d);
        let h = 1.0 - r / d;
        let stiffness = self.epsilon * (self.alpha - 1.0) * h.powf(self.alpha - 2.0) / (d * d);
        PairTerms { energy, tension, stiffness }
    }
}

/// Composition of the bidisperse mixture (section II: 50:50, `D_L/D_S = 1.4`).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Mixture {
    /// Small diameter `D_S` (the length unit, 1).
    pub small_diameter: f64,
    /// Size ratio `D_L/D_S`.
    pub size_ratio: f64,
    /// Fraction of large particles (0.5 = equimolar).
    pub large_fraction: f64,
}

impl Default for Mixture {
    /// The paper's equimolar mixture with `D_L/D_S = 1.4` (section II).
    fn default() -> Self {
        Self { small_diameter: 1.0, size_ratio: 1.4, large_fraction: 0.5 }
    }
}

impl Mixture {
    /// Diameters of `n` particles: the first `n − round(n·large_fraction)` small, the rest large.
    pub fn diameters(&self, n: usize) -> Vec<f64> {
        let n_large = (n as f64 * self.large_fraction).round() as usize;
        let mut d = vec![self.small_diameter; n - n_large.min(n)];
        d.extend(std::iter::repeat_n(self.small_diameter * self.size_ratio, n_large.min(n)));
        d
    }
}

/// Packing fraction `φ = Σ π D_j²/4 / L²`.
pub fn packing_fraction(diameters: &[f64], box_length: f64) -> f64 {
    let area: f64 = diameters.iter().map(|d| 0.25 * std::f64::consts::PI * d * d).sum();
    area / (box_length * box_length)
}

/// Box side that gives packing fraction `phi` for these diameters.
pub fn box_length_for(diameters: &[f64], phi: f64) -> f64 {
    let area: f64 = diameters.iter().map(|d| 0.25 * std::f64::consts::PI * d * d).sum();
    (area / phi).sqrt()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn check_derivatives(pot: SoftSpherePotential) {
        let d = 1.2;
        for &r in &[0.5, 0.9, 1.1, 1.19] {
            let h = 1e-6;
            let t = pot.terms(r, d);
            let ep = pot.terms(r + h, d);
            let em = pot.terms(r - h, d);
            let fd1 = (ep.energy - em.energy) / (2.0 * h);
            let fd2 = (ep.tension - em.tension) / (2.0 * h);
            assert!((fd1 - t.tension).abs() < 1e-8 * (1.0 + t.tension.abs()), "dU/dr at {r}");
            assert!((fd2 - t.stiffness).abs() < 1e-7 * (1.0 + t.stiffness.abs()), "d2U/dr2 at {r}");
        }
        assert_eq!(pot.terms(d, d).energy, 0.0);
        assert_eq!(pot.terms(1.3, d).tension, 0.0);
    }

    #[test]
    fn harmonic_derivatives_match_finite_differences() {
        let pot = SoftSpherePotential::default();
        check_derivatives(pot);
        // exact closed form: U = (1/2)(1 - r/D)^2
        let t = pot.terms(0.9, 1.2);
        assert!((t.energy - 0.5 * 0.25f64.powi(2)).abs() < 1e-16);
        assert!((t.stiffness - 1.0 / 1.44).abs() < 1e-15);
    }

    #[test]
    fn hertzian_derivatives_match_finite_differences() {
        check_derivatives(SoftSpherePotential { alpha: 2.5, epsilon: 1.0 });
        check_derivatives(SoftSpherePotential { alpha: 3.0, epsilon: 0.7 });
    }

    #[test]
    fn mixture_is_equimolar_with_ratio_1_4() {
        let d = Mixture::default().diameters(6);
        assert_eq!(d, vec![1.0, 1.0, 1.0, 1.4, 1.4, 1.4]);
        let l = box_length_for(&d, 0.84);
        assert!((packing_fraction(&d, l) - 0.84).abs() < 1e-15);
    }
}
