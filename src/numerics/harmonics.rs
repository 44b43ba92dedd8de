//! Harmonic analysis of one period of a sampled signal (paper, eqn 6 and its higher orders).
//!
//! A period is sampled at `M` equally spaced times `t_k`, phases `θ_k = ω t_k`. The Fourier
//! coefficients of order `n` are the trapezoid rule for `(1/π) ∫_0^{2π} y sin(nθ) dθ`, which for
//! a periodic integrand is the plain sum
//! `a_n = (2/M) Σ_k y_k sin(nθ_k)`, `b_n = (2/M) Σ_k y_k cos(nθ_k)`, so that
//! `y(θ) ≈ y_0 + Σ_n a_n sin(nθ) + b_n cos(nθ)`. The rule is exact for trigonometric polynomials
//! of degree below `M − n` (spectral accuracy), and it is what eqn 6 becomes when `σ(t)` is only
//! known at the integrator's step times. With `y = σ` and `γ(t) = γ0 sin(ωt)`:
//! `G' = a_1/γ0`, `G'' = b_1/γ0`; the harmonic `n` has amplitude `I_n = (a_n² + b_n²)^{1/2}` and
//! phase `φ_n = atan2(b_n, a_n)`, i.e. `a_n sin(nθ) + b_n cos(nθ) = I_n sin(nθ + φ_n)`.

use serde::{Deserialize, Serialize};

/// The order-`n` Fourier coefficients of one period of a signal.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Harmonic {
    /// Order `n` (1 = fundamental).
    pub order: u32,
    /// `a_n`, coefficient of `sin(nωt)` (in phase with the strain), units of the signal.
    pub in_phase: f64,
    /// `b_n`, coefficient of `cos(nωt)` (in phase with the strain rate), units of the signal.
    pub out_of_phase: f64,
}

impl Harmonic {
    /// Amplitude `I_n = (a_n² + b_n²)^{1/2}`.
    pub fn amplitude(&self) -> f64 {
        self.in_phase.hypot(self.out_of_phase)
    }

    /// Phase `φ_n = atan2(b_n, a_n)` in `(−π, π]` (0 for a vanishing harmonic).
    pub fn phase(&self) -> f64 {
        self.out_of_phase.atan2(self.in_phase)
    }

    /// The coefficient-wise mean of several harmonics of the same order (`None` when empty).
    pub fn mean(harmonics: &[Harmonic]) -> Option<Harmonic> {
        let first = harmonics.first()?;
        let n = harmonics.len() as f64;
        Some(Harmonic {
            order: first.order,
            in_phase: harmonics.iter().map(|h| h.in_phase).sum::<f64>() / n,
            out_of_phase: harmonics.iter().map(|h| h.out_of_phase).sum::<f64>() / n,
        })
    }
}

/// The order-`order` coefficients of `samples` at `phases` (one full period, equally spaced;
/// the trapezoid rule of the module docs). Panics if the slices differ in length.
pub fn harmonic(samples: &[f64], phases: &[f64], order: u32) -> Harmonic {
    assert_eq!(samples.len(), phases.len(), "one phase per sample");
    let m = samples.len().max(1) as f64;
    let n = order as f64;
    let (mut a, mut b) = (0.0, 0.0);
    for (&y, &theta) in samples.iter().zip(phases) {
        let (s, c) = (n * theta).sin_cos();
        a += y * s;
        b += y * c;
    }
    Harmonic { order, in_phase: 2.0 * a / m, out_of_phase: 2.0 * b / m }
}

/// Running sums of [`harmonic`] for several orders, one sample at a time (a protocol adds the
/// stress after every step and never stores the period); serialisable, so a checkpointed sum
/// continues bitwise identically.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct FourierSums {
    orders: Vec<u32>,
    samples: u64,
    sum: f64,
    sin: Vec<f64>,
    cos: Vec<f64>,
}

impl FourierSums {
    /// Empty sums for `orders`.
    pub fn new(orders: &[u32]) -> Self {
        Self {
            orders: orders.to_vec(),
            samples: 0,
            sum: 0.0,
            sin: vec![0.0; orders.len()],
            cos: vec![0.0; orders.len()],
        }
    }

    /// Adds the sample `y` at phase `theta`.
    pub fn add(&mut self, y: f64, theta: f64) {
        self.samples += 1;
        self.sum += y;
        for ((&n, s), c) in self.orders.iter().zip(&mut self.sin).zip(&mut self.cos) {
            let (sn, cn) = (n as f64 * theta).sin_cos();
            *s += y * sn;
            *c += y * cn;
        }
    }

    /// Number of samples added.
    pub fn samples(&self) -> u64 {
        self.samples
    }

    /// Mean of the samples, `y_0` (NaN when empty).
    pub fn mean(&self) -> f64 {
        self.sum / self.samples as f64
    }

    /// The harmonics, in the order of `orders`, as [`harmonic`] gives them for the same samples.
    pub fn harmonics(&self) -> Vec<Harmonic> {
        let m = self.samples.max(1) as f64;
        self.orders
            .iter()
            .zip(self.sin.iter().zip(&self.cos))
            .map(|(&order, (&a, &b))| Harmonic { order, in_phase: 2.0 * a / m, out_of_phase: 2.0 * b / m })
            .collect()
    }
}

/// Mean and sample standard deviation (0 for fewer than two values; NaN for none).
pub fn mean_and_spread(values: &[f64]) -> (f64, f64) {
    let n = values.len();
    if n == 0 {
        return (f64::NAN, f64::NAN);
    }
    let mean = values.iter().sum::<f64>() / n as f64;
    if n < 2 {
        return (mean, 0.0);
    }
    let var = values.iter().map(|v| (v - mean) * (v - mean)).sum::<f64>() / (n - 1) as f64;
    (mean, var.sqrt())
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::PI;

    fn phases(m: usize) -> Vec<f64> {
        (1..=m).map(|k| 2.0 * PI * k as f64 / m as f64).collect()
    }

    #[test]
    fn trigonometric_polynomials_are_resolved_exactly() {
        // y = 0.3 + 2 sin θ − 0.5 cos θ + 0.1 sin(3θ + 0.7) + 0.02 cos 5θ + 1e-3 sin 2θ
        for &m in &[32usize, 33, 256] {
            let th = phases(m);
            let y: Vec<f64> = th
                .iter()
                .map(|&t| {
                    0.3 + 2.0 * t.sin() - 0.5 * t.cos()
                        + 0.1 * (3.0 * t + 0.7).sin()
                        + 0.02 * (5.0 * t).cos()
                        + 1e-3 * (2.0 * t).sin()
                })
                .collect();
            let h1 = harmonic(&y, &th, 1);
            assert!((h1.in_phase - 2.0).abs() < 1e-13 && (h1.out_of_phase + 0.5).abs() < 1e-13);
            let h3 = harmonic(&y, &th, 3);
            assert!((h3.amplitude() - 0.1).abs() < 1e-13, "{h3:?}");
            assert!((h3.phase() - 0.7).abs() < 1e-12, "{h3:?}");
            let h5 = harmonic(&y, &th, 5);
            assert!((h5.amplitude() - 0.02).abs() < 1e-13);
            assert!((h5.phase() - PI / 2.0).abs() < 1e-12);
        }
    }

    #[test]
    fn running_sums_equal_the_direct_sums_bitwise() {
        let th = phases(77);
        let y: Vec<f64> = th.iter().map(|&t| (1.3 * t).sin().powi(3) + 0.2 * t.cos()).collect();
        let mut sums = FourierSums::new(&[1, 3, 5]);
        for (&v, &t) in y.iter().zip(&th) {
            sums.add(v, t);
        }
        let direct: Vec<Harmonic> = [1, 3, 5].iter().map(|&n| harmonic(&y, &th, n)).collect();
        assert_eq!(sums.harmonics(), direct);
        assert_eq!(sums.samples(), 77);
        assert!((sums.mean() - y.iter().sum::<f64>() / 77.0).abs() < 1e-16);
    }

    #[test]
    fn spread_is_the_sample_standard_deviation() {
        let (m, s) = mean_and_spread(&[1.0, 2.0, 3.0]);
        assert_eq!(m, 2.0);
        assert!((s - 1.0).abs() < 1e-15);
        assert_eq!(mean_and_spread(&[4.0]), (4.0, 0.0));
    }
}
