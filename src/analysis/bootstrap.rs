//! Uncertainty of an estimate from a bootstrap over seeds (Efron 1979): the seeds of a campaign
//! are its independent samples (each seed is one trained packing and everything run on it), so
//! a resample draws as many seeds as there are, with replacement, and the *whole* estimate —
//! averaging, window choice, fit — is redone on the resampled campaign. The spread of the
//! resampled values is the estimate's standard error, whatever the estimate; fits to a handful
//! of mean points otherwise report residual errors far below the seed-to-seed spread.
//!
//! Determinism: resample `r` draws its seeds from its own PCG-64 stream, seeded from the
//! bootstrap seed and `r`, and the resamples are evaluated in parallel (rayon) but collected
//! in order, so a bootstrap is bitwise the same on any number of threads.
//!
//! [`resample`] builds a resampled [`Dataset`]: the samples of the `k`-th drawn seed are
//! copied under the new seed `k + 1`, so a seed drawn twice counts twice and every lookup by
//! seed (a step sample's quasi-static partner, a seed's φJ) stays within one draw.

use super::dataset::Dataset;
use rand::{RngExt, SeedableRng};
use rand_pcg::Pcg64;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;

/// How to bootstrap.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct Bootstrap {
    /// Number of resamples, ≥ 1000 for a reported uncertainty.
    pub resamples: usize,
    /// Seed of the resampling streams.
    pub seed: u64,
}

/// A bootstrap whose resamples are out of [`Bootstrap::RESAMPLES`].
#[derive(Clone, Copy, Debug, PartialEq, Eq, thiserror::Error)]
#[error("--resamples = {0} is out of range (allowed: 100 … 100000)")]
pub struct ResamplesOutOfRange(pub usize);

impl Bootstrap {
    /// The resamples a reported uncertainty may rest on.
    pub const RESAMPLES: std::ops::RangeInclusive<usize> = 100..=100_000;

    /// `resamples` resamples with streams from `seed`, checked against [`Self::RESAMPLES`].
    pub fn new(resamples: usize, seed: u64) -> Result<Self, ResamplesOutOfRange> {
        if Self::RESAMPLES.contains(&resamples) {
            Ok(Self { resamples, seed })
        } else {
            Err(ResamplesOutOfRange(resamples))
        }
    }
}

impl Default for Bootstrap {
    /// 1000 resamples (the 68 % interval's ends, the 16th and 84th percentiles, then rest on
    /// 160 values each), seed 1.
    fn default() -> Self {
        Self { resamples: 1000, seed: 1 }
    }
}

/// The bootstrap distribution of one estimate, summarised.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct BootstrapEstimate {
    /// Standard deviation of the resampled values (a long tail of a few resamples, e.g. ones
    /// whose window moved, inflates it; the criteria use [`BootstrapEstimate::half_width`]).
    pub se: f64,
    /// Mean of the resampled values.
    pub mean: f64,
    /// 16th percentile of the resampled values (lower end of the 68 % interval).
    pub lo68: f64,
    /// 84th percentile (upper end of the 68 % interval).
    pub hi68: f64,
    /// Resamples in which the estimate could be made (a resample may lack a window or a fit).
    pub resamples: usize,
    /// Resamples drawn.
    pub drawn: usize,
    /// Distinct seeds resampled.
    pub seeds: usize,
}

impl BootstrapEstimate {
    /// Half the width of the 68 % percentile interval, `(hi68 − lo68)/2`: the standard error
    /// the validation criteria use (it is the s.d. for a normal distribution of resamples and
    /// is not inflated by a few outlying ones).
    pub fn half_width(&self) -> f64 {
        (self.hi68 - self.lo68) / 2.0
    }

    /// `|mean of the resamples − estimate| / half_width`: the bootstrap's bias in units of the
    /// SE; above 0.5 the row is flagged.
    pub fn bias_in_se(&self, estimate: f64) -> f64 {
        (self.mean - estimate).abs() / self.half_width()
    }
}

/// The seed indices of resample `r`: `n` draws in `0..n` with replacement.
pub fn draw(n: usize, r: usize, b: &Bootstrap) -> Vec<usize> {
    let mut rng = Pcg64::seed_from_u64(
        b.seed ^ (r as u64).wrapping_mul(0x9E37_79B9_7F4A_7C15).wrapping_add(0x6A09_E667_F3BC_C908),
    );
    (0..n).map(|_| rng.random_range(0..n)).collect()
}

/// Summarises resampled values (non-finite ones are resamples without an estimate); `None`
/// with fewer than 2 finite values.
pub fn summarise(values: &[f64], drawn: usize, seeds: usize) -> Option<BootstrapEstimate> {
    let mut v: Vec<f64> = values.iter().copied().filter(|x| x.is_finite()).collect();
    if v.len() < 2 {
        return None;
    }
    v.sort_by(f64::total_cmp);
    let n = v.len() as f64;
    let mean = v.iter().sum::<f64>() / n;
    let se = (v.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (n - 1.0)).sqrt();
    // percentile by linear interpolation between order statistics
    let q = |p: f64| {
        let h = p * (n - 1.0);
        let (i, f) = (h.floor() as usize, h - h.floor());
        if i + 1 < v.len() {
            v[i] + f * (v[i + 1] - v[i])
        } else {
            v[i]
        }
    };
    Some(BootstrapEstimate { se, mean, lo68: q(0.16), hi68: q(0.84), resamples: v.len(), drawn, seeds })
}

/// Bootstraps an estimate over independent units: `estimate` gets the drawn units (in draw
/// order) of each resample. `None` with fewer than 2 units.
pub fn bootstrap_units<T: Sync>(
    units: &[T],
    estimate: impl Fn(&[&T]) -> Option<f64> + Sync,
    b: &Bootstrap,
) -> Option<BootstrapEstimate> {
    if units.len() < 2 {
        return None;
    }
    let values: Vec<f64> = (0..b.resamples)
        .into_par_iter()
        .map(|r| {
            let drawn: Vec<&T> = draw(units.len(), r, b).into_iter().map(|i| &units[i]).collect();
            estimate(&drawn).unwrap_or(f64::NAN)
        })
        .collect();
    summarise(&values, b.resamples, units.len())
}

/// The distinct seeds of `ds` with at least one usable sample, ascending (a seed whose jobs
/// are all pending contributes nothing and is not a sample of the ensemble).
pub fn seeds(ds: &Dataset) -> Vec<u64> {
    let mut s: Vec<u64> =
        ds.samples.iter().filter(|s| s.usable).filter_map(|s| s.job.as_ref().map(|j| j.seed)).collect();
    s.sort_unstable();
    s.dedup();
    s
}

/// The campaign `ds` with its seeds replaced by the draw `picks` (indices into `seeds`): the
/// samples of `seeds[picks[k]]` under seed `k + 1` (module docs).
pub fn resample(ds: &Dataset, seeds: &[u64], picks: &[usize]) -> Dataset {
    let mut by_seed: BTreeMap<u64, Vec<usize>> = BTreeMap::new();
    for (i, s) in ds.samples.iter().enumerate() {
        if let Some(j) = &s.job {
            by_seed.entry(j.seed).or_default().push(i);
        }
    }
    let mut samples = Vec::with_capacity(ds.samples.len());
    for (k, &p) in picks.iter().enumerate() {
        for &i in by_seed.get(&seeds[p]).map(|v| v.as_slice()).unwrap_or(&[]) {
            let mut s = ds.samples[i].clone();
            if let Some(j) = s.job.as_mut() {
                j.seed = k as u64 + 1;
            }
            samples.push(s);
        }
    }
    Dataset { samples }
}

/// Bootstraps every named estimate of `estimate` over the seeds of `ds`: per name, the summary
/// of its values over the resamples (a name missing from a resample counts as a resample
/// without an estimate).
pub fn bootstrap_dataset(
    ds: &Dataset,
    estimate: impl Fn(&Dataset) -> Vec<(String, f64)> + Sync,
    b: &Bootstrap,
) -> BTreeMap<String, BootstrapEstimate> {
    let seeds = seeds(ds);
    if seeds.len() < 2 {
        return BTreeMap::new();
    }
    let per: Vec<Vec<(String, f64)>> =
        (0..b.resamples).into_par_iter().map(|r| estimate(&resample(ds, &seeds, &draw(seeds.len(), r, b)))).collect();
    let mut values: BTreeMap<String, Vec<f64>> = BTreeMap::new();
    for resample in per {
        for (name, v) in resample {
            values.entry(name).or_default().push(v);
        }
    }
    values.into_iter().filter_map(|(k, v)| Some((k, summarise(&v, b.resamples, seeds.len())?))).collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::engine::graph::JobKind;
    use crate::engine::store::JobRecord;
    use crate::numerics::fits::fit_power_law;
    use crate::protocol::GridPoint;

    #[test]
    fn draws_are_seeded_and_thread_independent() {
        let b = Bootstrap { resamples: 200, seed: 7 };
        assert_eq!(draw(8, 3, &b), draw(8, 3, &b));
        assert_ne!(draw(8, 3, &b), draw(8, 4, &b));
        let units: Vec<f64> = (0..10).map(|i| i as f64).collect();
        let mean = |v: &[&f64]| Some(v.iter().copied().sum::<f64>() / v.len() as f64);
        let one = rayon::ThreadPoolBuilder::new()
            .num_threads(1)
            .build()
            .unwrap()
            .install(|| bootstrap_units(&units, mean, &b));
        let four = rayon::ThreadPoolBuilder::new()
            .num_threads(4)
            .build()
            .unwrap()
            .install(|| bootstrap_units(&units, mean, &b));
        assert_eq!(one, four, "bitwise the same on 1 and 4 threads");
    }

    #[test]
    fn percentiles_and_spread_of_known_values() {
        let v: Vec<f64> = (0..=100).map(|i| i as f64).collect();
        let s = summarise(&v, 101, 5).unwrap();
        assert!((s.lo68 - 16.0).abs() < 1e-12 && (s.hi68 - 84.0).abs() < 1e-12, "{s:?}");
        // sd of 0…100 = √(101·102/12) ≈ 29.30
        assert!((s.se - (101.0f64 * 102.0 / 12.0).sqrt()).abs() < 1e-9);
        assert!(summarise(&[1.0, f64::NAN], 2, 2).is_none());
    }

    /// A synthetic ensemble of 64 seeds, seed `s` relaxing as `t^{−a_s}` with `a_s` drawn from
    /// N(0.5, 0.05²): the exponent of the averaged curve has a bootstrap SE equal to the known
    /// seed-to-seed spread `0.05/√64` (and the ensemble's own `s/√n`) within 20 %.
    #[test]
    fn bootstrap_se_matches_the_seed_to_seed_spread() {
        let mut rng = Pcg64::seed_from_u64(11);
        let n = 64;
        let sigma = 0.05;
        // Box–Muller normal deviates
        let exponents: Vec<f64> = (0..n)
            .map(|_| {
                let (u, v): (f64, f64) = (rng.random::<f64>().max(1e-300), rng.random());
                0.5 + sigma * (-2.0 * u.ln()).sqrt() * (2.0 * std::f64::consts::PI * v).cos()
            })
            .collect();
        let t: Vec<f64> = (0..=40).map(|i| 10f64.powf(i as f64 / 20.0)).collect();
        let curves: Vec<Vec<f64>> = exponents.iter().map(|a| t.iter().map(|t| t.powf(-a)).collect()).collect();
        let estimate = |drawn: &[&Vec<f64>]| {
            let mean: Vec<f64> =
                (0..t.len()).map(|i| drawn.iter().map(|c| c[i]).sum::<f64>() / drawn.len() as f64).collect();
            fit_power_law(&t, &mean, 0.0, f64::INFINITY).map(|f| -f.slope)
        };
        let b = Bootstrap::default();
        let e = bootstrap_units(&curves, estimate, &b).unwrap();
        let known = sigma / (n as f64).sqrt();
        let m = exponents.iter().sum::<f64>() / n as f64;
        let sample =
            (exponents.iter().map(|a| (a - m).powi(2)).sum::<f64>() / (n as f64 - 1.0)).sqrt() / (n as f64).sqrt();
        assert!((e.se / known - 1.0).abs() < 0.2, "bootstrap SE {} vs σ/√n {known}", e.se);
        assert!((e.se / sample - 1.0).abs() < 0.2, "bootstrap SE {} vs s/√n {sample}", e.se);
        assert!(e.lo68 < m && m < e.hi68 && ((e.hi68 - e.lo68) / 2.0 / e.se - 1.0).abs() < 0.2, "{e:?}");
        assert_eq!((e.resamples, e.drawn, e.seeds), (1000, 1000, 64));
    }

    #[test]
    fn a_resampled_campaign_relabels_the_drawn_seeds() {
        let job = |kind, seed| JobRecord {
            kind,
            seed,
            point: GridPoint { dphi: Some(1e-3), ..GridPoint::default() },
            state: crate::engine::store::JobState::Succeeded,
            result_path: None,
            scalars: [("phi_j".to_string(), seed as f64)].into_iter().collect(),
        };
        let ds = Dataset {
            samples: [(JobKind::Prepare, 3), (JobKind::Packing, 3), (JobKind::Prepare, 9), (JobKind::Packing, 9)]
                .into_iter()
                .map(|(k, s)| crate::analysis::dataset::Sample {
                    job: Some(job(k, s)),
                    usable: true,
                    ..Default::default()
                })
                .collect(),
        };
        let seeds = seeds(&ds);
        assert_eq!(seeds, vec![3, 9]);
        let r = resample(&ds, &seeds, &[1, 1]);
        assert_eq!(r.samples.len(), 4);
        // both draws are seed 9, now seeds 1 and 2, each with its own prepare and packing
        assert_eq!(r.phi_j(1), Some(9.0));
        assert_eq!(r.phi_j(2), Some(9.0));
        assert_eq!(r.samples.iter().filter(|s| s.job().seed == 2).count(), 2);
    }
}
