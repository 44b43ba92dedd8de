//! A campaign's results as the analysis reads them: every job's record from the store (state,
//! grid point, scalars) and, for the succeeded, usable jobs of the protocols that record
//! curves (aqs, step, oscillatory, modes), the numeric attributes and series of their result
//! files. [`Dataset::load`] is the analysis tree's only I/O; everything downstream
//! ([`super::derived`], [`super::figures`]) is a pure function of a [`Dataset`].

use super::aggregate::{self, Outcome};
use crate::engine::graph::JobKind;
use crate::engine::store::{JobRecord, JobState};
use crate::io::packing::ParameterValue;
use crate::io::results::{read_results, ResultFileError};
use crate::protocol::prepare::names as prepare;
use crate::protocol::GridPoint;
use std::collections::BTreeMap;
use std::path::Path;

/// Whether the analysis reads the result files of `kind`'s jobs: the measurements, every
/// protocol of the registry that starts from an input and records series (the training's
/// path and the packings it reads from the store's scalars).
pub fn reads_curves(kind: JobKind) -> bool {
    let d = kind.descriptor();
    d.input.is_some() && !d.series.is_empty()
}

/// One job and, when usable, its result file's numbers and curves.
#[derive(Clone, Debug, Default)]
pub struct Sample {
    pub job: Option<JobRecord>,
    /// Numeric attributes of the result file (fit windows, `g_inf`, …).
    pub numbers: BTreeMap<String, f64>,
    /// Series of the result file (`time`, `g_t`, `strain`, `g_qs`, …).
    pub series: BTreeMap<String, Vec<f64>>,
    /// Whether the sample may be averaged: succeeded and not flagged not stationary.
    pub usable: bool,
}

impl Sample {
    /// The job record (every sample has one; `Option` only for `Default`).
    pub fn job(&self) -> &JobRecord {
        self.job.as_ref().expect("a sample has its job")
    }
    /// The series `name`, empty when absent.
    pub fn series(&self, name: &str) -> &[f64] {
        self.series.get(name).map(|v| v.as_slice()).unwrap_or(&[])
    }
    /// A number of the result file, else a scalar of the store.
    pub fn number(&self, name: &str) -> Option<f64> {
        self.numbers.get(name).or_else(|| self.job().scalars.get(name)).copied()
    }

    /// A succeeded, usable sample of `kind` and `seed` at `(dphi, gamma)` holding `series`
    /// (synthetic data for the estimators' tests).
    #[cfg(test)]
    pub(crate) fn synthetic(kind: JobKind, seed: u64, dphi: f64, gamma: f64, series: &[(&str, &[f64])]) -> Sample {
        Sample {
            job: Some(JobRecord {
                kind,
                seed,
                point: GridPoint { dphi: Some(dphi), gamma: Some(gamma), ..GridPoint::default() },
                state: JobState::Succeeded,
                result_path: None,
                scalars: Default::default(),
            }),
            series: series.iter().map(|(n, v)| (n.to_string(), v.to_vec())).collect(),
            usable: true,
            ..Default::default()
        }
    }
}

/// A campaign's samples.
#[derive(Clone, Debug, Default)]
pub struct Dataset {
    pub samples: Vec<Sample>,
}

fn same(a: Option<f64>, b: Option<f64>) -> bool {
    match (a, b) {
        (Some(x), Some(y)) => (x - y).abs() <= 1e-9 * x.abs().max(y.abs()),
        (None, None) => true,
        _ => false,
    }
}

impl Dataset {
    /// Reads the result files of the usable jobs whose curves it [`reads_curves`] under `data_dir`.
    pub fn load(data_dir: &Path, jobs: Vec<JobRecord>) -> Result<Self, ResultFileError> {
        let mut samples = Vec::with_capacity(jobs.len());
        for job in jobs {
            let usable = matches!(aggregate::outcome(&job, ""), None | Some(Outcome::Value(_)))
                && job.state == JobState::Succeeded;
            let mut s = Sample { job: None, usable, ..Sample::default() };
            if let (true, Some(rel)) = (usable && reads_curves(job.kind), &job.result_path) {
                let f = read_results(&data_dir.join(rel))?;
                s.series = f.series;
                s.numbers = f
                    .attributes
                    .into_iter()
                    .filter_map(|(k, v)| match v {
                        ParameterValue::Number(x) => Some((k, x)),
                        _ => None,
                    })
                    .chain(f.integers.into_iter().map(|(k, i)| (k, i as f64)))
                    .collect();
            }
            s.job = Some(job);
            samples.push(s);
        }
        Ok(Self { samples })
    }

    /// The samples of `kind`.
    pub fn of(&self, kind: JobKind) -> impl Iterator<Item = &Sample> {
        self.samples.iter().filter(move |s| s.job().kind == kind)
    }

    /// The usable samples of `kind`.
    pub fn usable(&self, kind: JobKind) -> impl Iterator<Item = &Sample> {
        self.of(kind).filter(|s| s.usable)
    }

    /// The usable sample of `kind` for `seed` at `point` (a coordinate `point` lacks must be
    /// absent).
    pub fn find(&self, kind: JobKind, seed: u64, point: GridPoint) -> Option<&Sample> {
        self.usable(kind).find(|s| {
            let j = s.job();
            j.seed == seed && j.point.coordinates().all(|(axis, x)| same(x, point.get(axis)))
        })
    }

    /// `φJ` of `seed` (its prepare job's scalar).
    pub fn phi_j(&self, seed: u64) -> Option<f64> {
        self.usable(JobKind::Prepare).find(|s| s.job().seed == seed).and_then(|s| s.number(prepare::PHI_J))
    }

    /// The packing fraction `φ = φJ + δφ` of `seed`'s packing at `dphi`: the packing job's
    /// measured `phi`, else `φJ + δφ`.
    pub fn phi(&self, seed: u64, dphi: f64) -> Option<f64> {
        self.find(JobKind::Packing, seed, GridPoint { dphi: Some(dphi), ..GridPoint::default() })
            .and_then(|s| s.number(prepare::PHI))
            .or_else(|| self.phi_j(seed).map(|p| p + dphi))
    }

    /// The sorted distinct values of a grid coordinate over the usable jobs of `kind` (a
    /// value none of whose jobs succeeded has nothing to show).
    pub fn grid(&self, kind: JobKind, coordinate: fn(&JobRecord) -> Option<f64>) -> Vec<f64> {
        sorted_distinct(self.usable(kind).filter_map(|s| coordinate(s.job())))
    }

    /// The sorted distinct values of a grid coordinate over every job of `kind`, finished or
    /// not: the campaign's declared grid, so what a table row measures does not depend on
    /// which jobs have finished.
    pub fn declared_grid(&self, kind: JobKind, coordinate: fn(&JobRecord) -> Option<f64>) -> Vec<f64> {
        sorted_distinct(self.of(kind).filter_map(|s| coordinate(s.job())))
    }
}

fn sorted_distinct(values: impl Iterator<Item = f64>) -> Vec<f64> {
    let mut v: Vec<f64> = values.collect();
    v.sort_by(f64::total_cmp);
    v.dedup_by(|a, b| same(Some(*a), Some(*b)));
    v
}

/// The value of `grid` closest to `target` in `ln |x|` (same sign preferred), for figures that
/// show one slice of a campaign (the paper's δφ = 1e-4, ω = 1e-2).
pub fn closest(grid: &[f64], target: f64) -> Option<f64> {
    let d = |x: f64| {
        if x.signum() != target.signum() {
            f64::INFINITY
        } else {
            (x.abs().ln() - target.abs().ln()).abs()
        }
    };
    grid.iter().copied().filter(|x| *x != 0.0).min_by(|a, b| d(*a).total_cmp(&d(*b))).or_else(|| grid.first().copied())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_measurements_are_the_protocols_whose_curves_are_read() {
        let read: Vec<JobKind> = JobKind::ALL.into_iter().filter(|k| reads_curves(*k)).collect();
        assert_eq!(read, [JobKind::Aqs, JobKind::Oscillatory, JobKind::Step, JobKind::Modes]);
    }

    #[test]
    fn the_declared_grid_holds_unfinished_jobs_and_the_grid_only_usable_ones() {
        let job = |gamma: f64, state: JobState| JobRecord {
            kind: JobKind::Step,
            seed: 1,
            point: GridPoint { dphi: Some(1e-4), gamma: Some(gamma), ..GridPoint::default() },
            state,
            result_path: None,
            scalars: BTreeMap::new(),
        };
        let sample =
            |j: JobRecord| Sample { usable: j.state == JobState::Succeeded, job: Some(j), ..Sample::default() };
        let ds = Dataset { samples: vec![sample(job(1.0, JobState::Pending)), sample(job(1e-6, JobState::Succeeded))] };
        assert_eq!(ds.grid(JobKind::Step, |j| j.point.gamma), [1e-6]);
        assert_eq!(ds.declared_grid(JobKind::Step, |j| j.point.gamma), [1e-6, 1.0]);
    }

    #[test]
    fn closest_is_nearest_in_log_and_sign() {
        let g = [-1e-3, 1e-5, 1e-4, 1e-2];
        assert_eq!(closest(&g, 1e-4), Some(1e-4));
        assert_eq!(closest(&g, 3e-3), Some(1e-2));
        assert_eq!(closest(&g, -1e-1), Some(-1e-3));
        assert_eq!(closest(&[], 1.0), None);
    }
}
