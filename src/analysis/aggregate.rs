//! Aggregation over seeds: per grid point (protocol, δφ, ω, γ) the number of usable
//! samples `n`, the mean, the sample standard deviation `s` (divisor `n − 1`), the standard
//! error `s/√n`, and the bookkeeping of what was excluded: `n_expected` (every job of the grid
//! point in the campaign), `n_failed` (failed, dead, blocked or cancelled) and
//! `n_not_stationary` (finished, but flagged: an oscillatory run that never became stationary,
//! a step relaxation that did not converge). Excluded samples are counted, never averaged.
//!
//! Curves are averaged pointwise on a common grid ([`average_curves`]): each curve is
//! interpolated onto the grid (linearly in `ln x` where both neighbours are positive, linearly
//! in `x` otherwise); a grid point outside a curve's range gets no contribution from it, so
//! `n` is per point. Pure functions; no I/O (the store query feeding them is
//! `Store::campaign_jobs`).

use crate::engine::graph::JobKind;
use crate::engine::store::{JobRecord, JobState};
use crate::protocol::{Axis, GridPoint};
use serde::Serialize;
use std::cmp::Ordering;
use std::collections::BTreeMap;

/// Mean, sample standard deviation and standard error of `n` values.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct Stats {
    /// Values averaged.
    pub n: usize,
    /// Arithmetic mean (NaN for no value).
    pub mean: f64,
    /// Sample standard deviation (divisor `n − 1`; 0 for one value, NaN for none).
    pub sd: f64,
    /// Standard error of the mean `sd/√n` (0 for one value, NaN for none).
    pub se: f64,
}

impl Stats {
    /// The statistics of `v`.
    pub fn of(v: &[f64]) -> Self {
        let n = v.len();
        if n == 0 {
            return Self { n, mean: f64::NAN, sd: f64::NAN, se: f64::NAN };
        }
        let nf = n as f64;
        let mean = v.iter().sum::<f64>() / nf;
        if n == 1 {
            return Self { n, mean, sd: 0.0, se: 0.0 };
        }
        let sd = (v.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (nf - 1.0)).sqrt();
        Self { n, mean, sd, se: sd / nf.sqrt() }
    }
}

/// What the analysis groups a campaign's samples by: a protocol and a point of its grid (the
/// seeds of one slice are averaged; coordinates an analysis runs over are `None`). Serialized
/// flat: `protocol` and the point's coordinates by their names (`dphi`, `omega`, `gamma`).
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct SliceKey {
    /// Protocol (job kind) name.
    pub protocol: String,
    /// The grid point.
    #[serde(flatten)]
    pub point: GridPoint,
}

impl SliceKey {
    /// The key of `protocol` at `point`.
    pub fn new(protocol: &str, point: GridPoint) -> Self {
        SliceKey { protocol: protocol.to_string(), point }
    }

    /// The same protocol at the point with `value` on `axis`.
    pub fn with(&self, axis: Axis, value: Option<f64>) -> Self {
        SliceKey { protocol: self.protocol.clone(), point: self.point.with(axis, value) }
    }

    /// The point's coordinates for a person, those it has only: `δφ=0.01 γ=1e-6`.
    pub fn describe(&self) -> String {
        self.point.describe()
    }

    fn key(&self) -> (String, [u64; Axis::ALL.len()]) {
        let b = |x: Option<f64>| x.map(|v| v.to_bits() ^ (1 << 63)).unwrap_or(0);
        (self.protocol.clone(), Axis::ALL.map(|a| b(self.point.get(a))))
    }
}

/// What one job contributed.
#[derive(Clone, Debug, PartialEq)]
pub enum Outcome {
    /// A usable value.
    Value(f64),
    /// Finished but not stationary / not converged: excluded, counted.
    NotStationary,
    /// Failed, dead, blocked or cancelled: excluded, counted.
    Failed,
    /// Pending or running: expected, not yet there.
    Pending,
}

/// One sample of one quantity at one grid point.
#[derive(Clone, Debug, PartialEq)]
pub struct Sample {
    pub slice: SliceKey,
    pub seed: u64,
    pub outcome: Outcome,
}

/// The aggregate of one quantity at one grid point.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Aggregate {
    #[serde(rename = "point")]
    pub slice: SliceKey,
    /// Statistics of the usable values.
    pub stats: Stats,
    /// Jobs of this grid point in the campaign.
    pub n_expected: usize,
    /// Failed, dead, blocked or cancelled.
    pub n_failed: usize,
    /// Finished but not stationary (or not converged).
    pub n_not_stationary: usize,
}

/// Aggregates samples per grid point, in the order (protocol, δφ, ω, γ).
pub fn aggregate(samples: &[Sample]) -> Vec<Aggregate> {
    type Members<'a> = (SliceKey, Vec<&'a Sample>);
    let mut groups: BTreeMap<(String, [u64; Axis::ALL.len()]), Members> = BTreeMap::new();
    for s in samples {
        groups.entry(s.slice.key()).or_insert_with(|| (s.slice.clone(), Vec::new())).1.push(s);
    }
    groups
        .into_values()
        .map(|(point, v)| {
            let values: Vec<f64> = v
                .iter()
                .filter_map(|s| match s.outcome {
                    Outcome::Value(x) if x.is_finite() => Some(x),
                    _ => None,
                })
                .collect();
            let count = |o: &Outcome| {
                v.iter().filter(|s| std::mem::discriminant(&s.outcome) == std::mem::discriminant(o)).count()
            };
            Aggregate {
                slice: point,
                stats: Stats::of(&values),
                n_expected: v.len(),
                n_failed: count(&Outcome::Failed),
                n_not_stationary: count(&Outcome::NotStationary),
            }
        })
        .collect()
}

/// A curve `y(x)` of one sample (x increasing).
#[derive(Clone, Debug, PartialEq)]
pub struct Curve {
    pub x: Vec<f64>,
    pub y: Vec<f64>,
}

/// Curves averaged pointwise: per grid value `x[i]`, the statistics over the curves covering it.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct AveragedCurve {
    pub x: Vec<f64>,
    pub stats: Vec<Stats>,
}

impl AveragedCurve {
    /// The means.
    pub fn mean(&self) -> Vec<f64> {
        self.stats.iter().map(|s| s.mean).collect()
    }
    /// The standard errors.
    pub fn se(&self) -> Vec<f64> {
        self.stats.iter().map(|s| s.se).collect()
    }
}

/// The common grid of `curves`: their shared `x` when all agree exactly, else the grid of the
/// longest curve (ties: the first).
pub fn common_grid(curves: &[Curve]) -> Vec<f64> {
    let Some(first) = curves.first() else { return Vec::new() };
    if curves.iter().all(|c| c.x == first.x) {
        return first.x.clone();
    }
    curves.iter().fold(first, |a, c| if c.x.len() > a.x.len() { c } else { a }).x.clone()
}

/// `y` of `c` at `x` by interpolation (see the module doc); `None` outside its range.
pub fn interpolate(c: &Curve, x: f64) -> Option<f64> {
    let n = c.x.len().min(c.y.len());
    if n == 0 || !x.is_finite() {
        return None;
    }
    let xs = &c.x[..n];
    let i = xs.partition_point(|v| v.partial_cmp(&x) == Some(Ordering::Less));
    if i < n && xs[i] == x {
        return Some(c.y[i]);
    }
    if i == 0 || i == n {
        return None;
    }
    let (x0, x1, y0, y1) = (xs[i - 1], xs[i], c.y[i - 1], c.y[i]);
    let w = if x0 > 0.0 { (x / x0).ln() / (x1 / x0).ln() } else { (x - x0) / (x1 - x0) };
    Some(y0 + w * (y1 - y0))
}

/// Averages `curves` pointwise on `grid`.
pub fn average_curves(curves: &[Curve], grid: &[f64]) -> AveragedCurve {
    let stats = grid
        .iter()
        .map(|&x| {
            let v: Vec<f64> = curves.iter().filter_map(|c| interpolate(c, x)).filter(|y| y.is_finite()).collect();
            Stats::of(&v)
        })
        .collect();
    AveragedCurve { x: grid.to_vec(), stats }
}

/// `ΔG' = G' − G_qs` with its standard error (independent errors added in quadrature).
pub fn difference(a: Stats, b: Stats) -> (f64, f64) {
    (a.mean - b.mean, (a.se * a.se + b.se * b.se).sqrt())
}

/// The outcome of `job` for scalar `name` (`None`: a succeeded job without that scalar).
/// Stationarity flags: a scalar `stationary` or `converged` equal to 0 marks the job not
/// stationary.
pub fn outcome(job: &JobRecord, name: &str) -> Option<Outcome> {
    match job.state {
        JobState::Succeeded => {
            let flags = [crate::protocol::oscillatory::names::STATIONARY, crate::protocol::step::names::CONVERGED];
            let flagged = flags.iter().any(|f| job.scalars.get(*f) == Some(&0.0));
            if flagged {
                Some(Outcome::NotStationary)
            } else {
                job.scalars.get(name).map(|v| Outcome::Value(*v))
            }
        }
        JobState::Pending | JobState::Running => Some(Outcome::Pending),
        _ => Some(Outcome::Failed),
    }
}

/// The grid point of a job.
pub fn grid_point(job: &JobRecord) -> SliceKey {
    SliceKey::new(job.kind.as_str(), job.point)
}

/// Samples of scalar `name` over `jobs` (all kinds given; filter first).
pub fn scalar_samples(jobs: &[JobRecord], name: &str) -> Vec<Sample> {
    jobs.iter()
        .filter_map(|j| outcome(j, name).map(|o| Sample { slice: grid_point(j), seed: j.seed, outcome: o }))
        .collect()
}

/// Per protocol, the scalar names its succeeded jobs report (sorted).
pub fn scalar_names(jobs: &[JobRecord]) -> BTreeMap<JobKind, Vec<String>> {
    let mut m: BTreeMap<JobKind, std::collections::BTreeSet<String>> = BTreeMap::new();
    for j in jobs.iter().filter(|j| j.state == JobState::Succeeded) {
        m.entry(j.kind).or_default().extend(j.scalars.keys().cloned());
    }
    m.into_iter().map(|(k, v)| (k, v.into_iter().collect())).collect()
}

/// Every scalar of every protocol aggregated: (protocol's scalar name, aggregate).
pub fn aggregate_scalars(jobs: &[JobRecord]) -> Vec<(String, Aggregate)> {
    let mut out = Vec::new();
    for (kind, names) in scalar_names(jobs) {
        let of_kind: Vec<JobRecord> = jobs.iter().filter(|j| j.kind == kind).cloned().collect();
        for name in names {
            for a in aggregate(&scalar_samples(&of_kind, &name)) {
                out.push((name.clone(), a));
            }
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    fn pt(p: &str, dphi: f64) -> SliceKey {
        SliceKey::new(p, GridPoint { dphi: Some(dphi), gamma: Some(1e-4), ..GridPoint::default() })
    }

    #[test]
    fn stats_match_hand_computed_values() {
        // 1, 2, 3, 4: mean 2.5, s² = (2.25+0.25+0.25+2.25)/3 = 5/3, SE = √(5/3)/2
        let s = Stats::of(&[1.0, 2.0, 3.0, 4.0]);
        assert_eq!(s.n, 4);
        assert_eq!(s.mean, 2.5);
        assert!((s.sd - (5.0f64 / 3.0).sqrt()).abs() < 1e-15);
        assert!((s.se - (5.0f64 / 3.0).sqrt() / 2.0).abs() < 1e-15);
        let one = Stats::of(&[7.0]);
        assert_eq!((one.n, one.mean, one.sd, one.se), (1, 7.0, 0.0, 0.0));
        assert!(Stats::of(&[]).mean.is_nan());
    }

    #[test]
    fn excluded_samples_are_counted_not_averaged() {
        let mut v = Vec::new();
        for (seed, o) in [
            (1, Outcome::Value(2.0)),
            (2, Outcome::Value(4.0)),
            (3, Outcome::Value(9.0)),
            (4, Outcome::NotStationary),
            (5, Outcome::Failed),
            (6, Outcome::Pending),
        ] {
            v.push(Sample { slice: pt("oscillatory", 1e-2), seed, outcome: o });
        }
        v.push(Sample { slice: pt("oscillatory", 1e-3), seed: 1, outcome: Outcome::Value(1.0) });
        let a = aggregate(&v);
        assert_eq!(a.len(), 2);
        assert_eq!(a[0].slice.point.dphi, Some(1e-3), "ordered by δφ");
        let b = &a[1];
        assert_eq!((b.stats.n, b.n_expected, b.n_failed, b.n_not_stationary), (3, 6, 1, 1));
        assert_eq!(b.stats.mean, 5.0);
        // deviations −3, −1, 4: s² = 26/2 = 13
        assert!((b.stats.sd - 13f64.sqrt()).abs() < 1e-14);
        assert!((b.stats.se - (13.0f64 / 3.0).sqrt()).abs() < 1e-14);
    }

    #[test]
    fn curves_average_pointwise_on_a_common_grid() {
        let a = Curve { x: vec![1.0, 10.0, 100.0], y: vec![1.0, 2.0, 3.0] };
        let b = Curve { x: vec![1.0, 10.0, 100.0], y: vec![3.0, 4.0, 7.0] };
        let g = common_grid(&[a.clone(), b.clone()]);
        assert_eq!(g, vec![1.0, 10.0, 100.0]);
        let m = average_curves(&[a.clone(), b], &g);
        assert_eq!(m.mean(), vec![2.0, 3.0, 5.0]);
        // two values y1, y2: s = |y1 − y2|/√2, SE = |y1 − y2|/2
        assert_eq!(m.se(), vec![1.0, 1.0, 2.0]);
        // a shorter curve on another grid: interpolated in ln x, absent beyond its range
        let c = Curve { x: vec![1.0, 100.0], y: vec![5.0, 9.0] };
        assert_eq!(interpolate(&c, 10.0), Some(7.0));
        let m = average_curves(&[a, c], &[1.0, 10.0, 1000.0]);
        assert_eq!(m.mean()[..2], [3.0, 4.5]);
        assert_eq!(m.stats[2].n, 0);
        // time 0: linear in x
        let d = Curve { x: vec![0.0, 2.0], y: vec![0.0, 4.0] };
        assert_eq!(interpolate(&d, 1.0), Some(2.0));
    }

    #[test]
    fn difference_adds_errors_in_quadrature() {
        let a = Stats { n: 4, mean: 5.0, sd: 0.0, se: 3.0 };
        let b = Stats { n: 4, mean: 2.0, sd: 0.0, se: 4.0 };
        assert_eq!(difference(a, b), (3.0, 5.0));
    }

    #[test]
    fn job_records_feed_the_aggregator() {
        // a synthetic campaign: 4 oscillatory seeds at one point, one not stationary, one failed
        let job = |seed: u64, state: JobState, g: Option<f64>, stationary: f64| JobRecord {
            kind: JobKind::Oscillatory,
            seed,
            point: GridPoint::default()
                .with(Axis::Offset, Some(1e-2))
                .with(Axis::Frequency, Some(1e-2))
                .with(Axis::Strain, Some(1e-4)),
            state,
            result_path: None,
            scalars: g
                .map(|g| {
                    [
                        (crate::protocol::oscillatory::names::STORAGE_MODULUS.to_string(), g),
                        ("stationary".to_string(), stationary),
                    ]
                    .into_iter()
                    .collect()
                })
                .unwrap_or_default(),
        };
        let jobs = vec![
            job(1, JobState::Succeeded, Some(0.10), 1.0),
            job(2, JobState::Succeeded, Some(0.14), 1.0),
            job(3, JobState::Succeeded, Some(9.0), 0.0),
            job(4, JobState::Failed, None, 0.0),
        ];
        let all = aggregate_scalars(&jobs);
        let (_, g) = all.iter().find(|(n, _)| n == crate::protocol::oscillatory::names::STORAGE_MODULUS).unwrap();
        assert_eq!((g.stats.n, g.n_expected, g.n_failed, g.n_not_stationary), (2, 4, 1, 1));
        assert!((g.stats.mean - 0.12).abs() < 1e-15);
        // two values: SE = |a − b|/2 = 0.02
        assert!((g.stats.se - 0.02).abs() < 1e-15);
    }
}
