//! Power laws: local slopes `d ln y / d ln t` and least-squares fits of `y = A t^s` in log-log
//! coordinates over a recorded window (paper, eqn 9 and Fig 6: `β_O` with `O ∝ t^{−β_O}`).

use serde::{Deserialize, Serialize};

/// A fitted power law `y = prefactor · t^slope` over `[t_min, t_max]`.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct PowerLawFit {
    /// Exponent `s` (negative for a decay; the paper's `β = −s`).
    pub slope: f64,
    /// Standard error of `s` from the least-squares residuals.
    pub slope_standard_error: f64,
    /// Prefactor `A`.
    pub prefactor: f64,
    /// Window actually used.
    pub t_min: f64,
    /// Window actually used.
    pub t_max: f64,
    /// Number of points in the window.
    pub points: usize,
}

/// Local slopes `d ln y / d ln t` by centred differences on the points where `y > 0`; returns
/// `(t, slope)` pairs at the geometric midpoints of neighbouring points.
pub fn local_slopes(t: &[f64], y: &[f64]) -> Vec<(f64, f64)> {
    let pts: Vec<(f64, f64)> =
        t.iter().zip(y).filter(|(t, y)| **t > 0.0 && **y > 0.0).map(|(t, y)| (*t, *y)).collect();
    pts.windows(2)
        .map(|w| {
            let (t0, y0) = w[0];
            let (t1, y1) = w[1];
            ((t0 * t1).sqrt(), (y1 / y0).ln() / (t1 / t0).ln())
        })
        .collect()
}

/// Least-squares fit of `ln y = ln A + s ln t` over the points with `t_min ≤ t ≤ t_max` and
/// `y > 0`; `None` with fewer than 3 such points.
pub fn fit_power_law(t: &[f64], y: &[f64], t_min: f64, t_max: f64) -> Option<PowerLawFit> {
    let pts: Vec<(f64, f64)> = t
        .iter()
        .zip(y)
        .filter(|(t, y)| **t >= t_min && **t <= t_max && **t > 0.0 && **y > 0.0)
        .map(|(t, y)| (t.ln(), y.ln()))
        .collect();
    let n = pts.len();
    if n < 3 {
        return None;
    }
    let nf = n as f64;
    let mx = pts.iter().map(|p| p.0).sum::<f64>() / nf;
    let my = pts.iter().map(|p| p.1).sum::<f64>() / nf;
    let sxx: f64 = pts.iter().map(|p| (p.0 - mx).powi(2)).sum();
    let sxy: f64 = pts.iter().map(|p| (p.0 - mx) * (p.1 - my)).sum();
    if sxx == 0.0 {
        return None;
    }
    let slope = sxy / sxx;
    let intercept = my - slope * mx;
    let rss: f64 = pts.iter().map(|p| (p.1 - intercept - slope * p.0).powi(2)).sum();
    let slope_standard_error = (rss / (nf - 2.0) / sxx).sqrt();
    Some(PowerLawFit {
        slope,
        slope_standard_error,
        prefactor: intercept.exp(),
        t_min: pts.iter().map(|p| p.0).fold(f64::INFINITY, f64::min).exp(),
        t_max: pts.iter().map(|p| p.0).fold(f64::NEG_INFINITY, f64::max).exp(),
        points: n,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn exact_power_law_is_recovered() {
        let t: Vec<f64> = (0..50).map(|i| 10f64.powf(i as f64 / 10.0)).collect();
        let y: Vec<f64> = t.iter().map(|t| 3.0 * t.powf(-0.75)).collect();
        let f = fit_power_law(&t, &y, 1.0, 1e3).unwrap();
        assert!((f.slope + 0.75).abs() < 1e-12);
        assert!((f.prefactor - 3.0).abs() < 1e-10);
        assert_eq!(f.points, 31);
        assert!(f.slope_standard_error < 1e-10);
        // the window is the range of the points used, whatever their order
        let (rt, ry): (Vec<f64>, Vec<f64>) = t.iter().rev().zip(y.iter().rev()).map(|(a, b)| (*a, *b)).unzip();
        let r = fit_power_law(&rt, &ry, 1.0, 1e3).unwrap();
        assert!((r.t_min - 1.0).abs() < 1e-12 && (r.t_max / 1e3 - 1.0).abs() < 1e-12, "{r:?}");
        for (_, s) in local_slopes(&t, &y) {
            assert!((s + 0.75).abs() < 1e-12);
        }
    }

    #[test]
    fn too_few_points_give_no_fit() {
        assert!(fit_power_law(&[1.0, 2.0], &[1.0, 0.5], 0.0, 10.0).is_none());
    }
}
