//! The bootstrap SE the validation criteria use (the half-width of the 68 % percentile
//! interval) against the true spread of an estimate over repeated synthetic campaigns, for an
//! estimator that chooses its window on each resample (the local-slope rule on the mean of the
//! drawn seeds' relaxations): within 20 %.

use jamrheo::analysis::bootstrap::{bootstrap_units, Bootstrap};
use jamrheo::numerics::fits::fit_relaxation;

struct Normal(u64);

impl Normal {
    fn uniform(&mut self) -> f64 {
        self.0 = self.0.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
        ((self.0 >> 11) as f64 + 0.5) / (1u64 << 53) as f64
    }
    fn next(&mut self) -> f64 {
        let (u, v) = (self.uniform(), self.uniform());
        (-2.0 * u.ln()).sqrt() * (std::f64::consts::TAU * v).cos()
    }
}

#[test]
fn the_percentile_half_width_matches_the_spread_over_repeated_campaigns() {
    let mut steps: Vec<u64> = (0..=115).map(|i| 10f64.powf(i as f64 / 20.0).ceil() as u64).collect();
    steps.dedup();
    let t: Vec<f64> = steps.iter().map(|s| *s as f64 * 0.05).collect();
    let mut rng = Normal(99);
    // a campaign: 8 seeds, seed k relaxing as (1 + t)^{−β_k} e^{−t/10⁵}, β_k ~ N(0.65, 0.04²),
    // with 3 % noise per point
    let campaign = |rng: &mut Normal| -> Vec<Vec<f64>> {
        (0..8)
            .map(|_| {
                let beta = 0.65 + 0.04 * rng.next();
                t.iter().map(|t| (1.0 + t).powf(-beta) * (-t / 1e5).exp() * (1.0 + 0.03 * rng.next())).collect()
            })
            .collect()
    };
    let estimate = |seeds: &[&Vec<f64>]| -> Option<f64> {
        let mean: Vec<f64> =
            (0..t.len()).map(|i| seeds.iter().map(|c| c[i]).sum::<f64>() / seeds.len() as f64).collect();
        fit_relaxation(&t, &mean).ok().map(|f| -f.fit.slope)
    };
    let b = Bootstrap { resamples: 200, seed: 3 };
    let (mut values, mut widths, mut usable) = (Vec::new(), Vec::new(), Vec::new());
    for _ in 0..40 {
        let seeds = campaign(&mut rng);
        let all: Vec<&Vec<f64>> = seeds.iter().collect();
        let Some(v) = estimate(&all) else { continue };
        let e = bootstrap_units(&seeds, estimate, &b).expect("a bootstrap");
        values.push(v);
        widths.push(e.half_width());
        usable.push(e.resamples);
    }
    assert!(values.len() >= 36, "{} of 40 campaigns fitted", values.len());
    let n = values.len() as f64;
    let mean = values.iter().sum::<f64>() / n;
    let spread = (values.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / (n - 1.0)).sqrt();
    let width = widths.iter().sum::<f64>() / n;
    eprintln!("true spread {spread:.4}, mean half-width {width:.4}, usable resamples {:?}", usable.iter().min());
    assert!((width / spread - 1.0).abs() <= 0.2, "half-width {width} vs spread {spread}");
    // the estimate is unbiased for the ensemble's mean exponent
    assert!((mean - 0.65).abs() < 0.02, "{mean}");
}
