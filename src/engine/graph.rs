//! The job graph: a [`Sweep`] (a campaign: its seeds and its protocols' plans) expanded into
//! jobs with content keys.
//!
//! prepare(seed) → packing(seed, δφ) → aqs(seed, δφ), oscillatory(seed, δφ, ω, γ),
//! step(seed, δφ, γ) → modes(seed, δφ, γ). A job's key is the SHA-256 of its kind, the kernel
//! version ([`crate::KERNEL_VERSION`]), the protocol's revision
//! ([`JobKind::protocol_revision`], when above 1), its canonical parameters (serde JSON of the typed
//! parameter struct: fixed field order, round-trip-exact floats) and its inputs' keys, so equal
//! work has equal keys whichever campaign asks for it: resubmitting adds nothing, extending a
//! grid adds exactly the new slice, and overlapping campaigns share jobs. Jobs come out in
//! dependency order (every input before its dependants), each key once.
//!
//! Sizes: [`memory_estimate`] bounds the memory one job of each kind needs from `N` alone, so
//! a campaign whose largest job cannot fit is refused at submit (the campaign's memory check)
//! instead of killing its workers.
//!
//! The graph knows campaigns only as a [`Sweep`], so it imports nothing from the campaign
//! module that builds them (whose checks use the graph's estimates).

use crate::protocol::{
    Axes, Axis, CampaignRole, Descriptor, GridPoint, ParameterError, Parameters, Protocol, REGISTRY,
};
use serde::{Deserialize, Serialize};
use sha2::{Digest, Sha256};
use std::any::Any;
use std::collections::{HashMap, HashSet};
use std::fmt;
use std::str::FromStr;

/// The kinds of job, one per protocol of the registry (`crate::with_protocols!`, in its order).
macro_rules! job_kinds {
    ($($name:ident $variant:ident: $p:ty),*) => {
        /// The kinds of job, one per protocol (what each measures: [`Descriptor::summary`]).
        #[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
        #[serde(rename_all = "snake_case")]
        pub enum JobKind {
            $(
                #[doc = concat!("The `", stringify!($p), "` protocol.")]
                $variant
            ),*
        }

        impl JobKind {
            /// Every kind, in dependency order (the registry's).
            pub const ALL: [JobKind; REGISTRY.len()] = [$(JobKind::$variant),*];
        }
    };
}
crate::with_protocols!(job_kinds);

/// A job's typed parameters, one variant per protocol ([`Protocol::Parameters`]), and the
/// conversions between them and the registry's `dyn Any`.
macro_rules! job_parameters {
    ($($name:ident $variant:ident: $p:ty),*) => {
        /// Typed parameters of a job, one variant per kind (serialised canonically into the key).
        #[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
        #[serde(tag = "kind", content = "parameters", rename_all = "snake_case")]
        pub enum JobParameters {
            $(
                #[doc = concat!("[`Protocol::Parameters`] of `", stringify!($p), "`.")]
                $variant(<$p as Protocol>::Parameters)
            ),*
        }

        impl JobParameters {
            /// The kind of job these parameters belong to, and the parameters themselves.
            fn erased(&self) -> (JobKind, &dyn Any) {
                match self {
                    $(JobParameters::$variant(p) => (JobKind::$variant, p as &dyn Any)),*
                }
            }

            /// Parameters of `kind` from the registry's functions (which made them of its type).
            fn of(kind: JobKind, p: Box<dyn Any>) -> Self {
                match kind {
                    $(JobKind::$variant => JobParameters::$variant(*p.downcast().expect("parameters of the kind"))),*
                }
            }
        }
    };
}
crate::with_protocols!(job_parameters);

/// A campaign's template of one protocol's jobs, one variant per protocol
/// ([`CampaignRole::Template`]), and the conversions between them and `dyn Any`.
macro_rules! job_templates {
    ($($name:ident $variant:ident: $p:ty),*) => {
        /// A campaign's template of one protocol's jobs ([`CampaignRole::Template`]).
        #[derive(Clone, Debug, PartialEq)]
        pub enum JobTemplate {
            $(
                #[doc = concat!("[`CampaignRole::Template`] of `", stringify!($p), "`.")]
                $variant(<$p as CampaignRole>::Template)
            ),*
        }

        impl JobTemplate {
            /// The kind of the jobs it makes, and the template itself.
            fn erased(&self) -> (JobKind, &dyn Any) {
                match self {
                    $(JobTemplate::$variant(t) => (JobKind::$variant, t as &dyn Any)),*
                }
            }

            /// The template of `kind` from the registry's functions (which made it of its type).
            pub fn of(kind: JobKind, t: Box<dyn Any>) -> Self {
                match kind {
                    $(JobKind::$variant => JobTemplate::$variant(*t.downcast().expect("a template of the kind"))),*
                }
            }
        }
    };
}
crate::with_protocols!(job_templates);

impl JobParameters {
    /// The kind of job these parameters belong to.
    pub fn kind(&self) -> JobKind {
        self.erased().0
    }

    /// Canonical JSON of the parameters alone (`serde_json` of the typed struct).
    pub fn canonical_json(&self) -> String {
        let (kind, p) = self.erased();
        (kind.descriptor().canonical_json)(p)
    }

    /// Parses the canonical JSON stored for a job of `kind`.
    pub fn from_json(kind: JobKind, json: &str) -> Result<Self, serde_json::Error> {
        Ok(JobParameters::of(kind, (kind.descriptor().from_json)(json)?))
    }

    /// The cost model's work measure of the job at `point` with `n` particles
    /// ([`crate::protocol::Cost::work`]).
    pub fn work(&self, n: usize, point: GridPoint) -> f64 {
        let (kind, p) = self.erased();
        (kind.descriptor().work)(p, n, point)
    }

    /// The strain that scales its cost ([`crate::protocol::Cost::strain`]).
    pub fn strain(&self) -> Option<f64> {
        let (kind, p) = self.erased();
        (kind.descriptor().strain)(p)
    }

    /// The integrator it runs ([`crate::protocol::Cost::integrator`]).
    pub fn integrator(&self) -> crate::protocol::parameters::Integrator {
        let (kind, p) = self.erased();
        (kind.descriptor().integrator)(p)
    }

    /// The force evaluations its work measure predicts at `point`
    /// ([`crate::protocol::Cost::predicted_evaluations`]).
    pub fn predicted_evaluations(&self, point: GridPoint) -> Option<f64> {
        let (kind, p) = self.erased();
        (kind.descriptor().predicted_evaluations)(p, point)
    }

    /// The number of particles it sets ([`crate::protocol::Cost::particles`]; `None`: its
    /// input's).
    pub fn particles(&self) -> Option<usize> {
        let (kind, p) = self.erased();
        (kind.descriptor().particles)(p)
    }
}

impl Parameters for JobParameters {
    /// Checks them against their protocol's ranges.
    fn validate(&self) -> Result<(), ParameterError> {
        let (kind, p) = self.erased();
        (kind.descriptor().validate)(p)
    }
}

impl JobTemplate {
    /// The kind of the jobs it makes.
    pub fn kind(&self) -> JobKind {
        self.erased().0
    }

    /// The parameters of the job at `point` for `seed` ([`CampaignRole::at`]).
    pub fn at(&self, point: GridPoint, seed: u64) -> JobParameters {
        let (kind, t) = self.erased();
        JobParameters::of(kind, (kind.descriptor().at)(t, point, seed))
    }
}

impl JobKind {
    /// The protocol's entry in the registry (`crate::protocol::REGISTRY`, whose order is that of
    /// the variants).
    pub fn descriptor(self) -> &'static Descriptor {
        &REGISTRY[self as usize]
    }

    /// The name used in the database, job keys and file names ([`crate::protocol::Protocol::NAME`]).
    pub fn as_str(self) -> &'static str {
        self.descriptor().name
    }

    /// Revision of the protocol's semantics beyond the kernel's ([`crate::protocol::Protocol::REVISION`]):
    /// part of the key only when above 1.
    pub fn protocol_revision(self) -> u32 {
        self.descriptor().revision
    }

    /// The kind whose result a job of this kind starts from ([`Protocol::INPUT`]).
    pub fn input(self) -> Option<JobKind> {
        let input = self.descriptor().input?;
        JobKind::ALL.into_iter().find(|k| k.as_str() == input)
    }

    /// The axes of its campaign grid ([`CampaignRole::AXES`]).
    pub fn axes(self) -> Axes {
        self.descriptor().axes
    }
}

impl fmt::Display for JobKind {
    fn fmt(&self, f: &mut fmt::Formatter) -> fmt::Result {
        f.write_str(self.as_str())
    }
}

impl FromStr for JobKind {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        JobKind::ALL.into_iter().find(|k| k.as_str() == s).ok_or_else(|| format!("unknown job kind {s:?}"))
    }
}

/// Bytes per particle that bound every protocol's `O(N)` state: a handful of configurations
/// (positions, radii), forces, FIRE velocities, the neighbour and cell lists, the non-affine
/// displacements, the checkpoint being written and the HDF5 buffers. Training measured
/// 160 B per particle (peak resident memory, N = 4096 → 65536); step and oscillatory hold a
/// few more configurations: 2 kB is a wide bound.
pub const PARTICLE_BYTES: u64 = 2048;

/// An upper bound on the memory (bytes) one job of `kind` needs at `n` particles:
/// `PARTICLE_BYTES · N` for its state, plus `D · 8 · (2N)²` for the `D` dense `2N × 2N` f64
/// matrices its protocol holds at its peak ([`crate::protocol::Cost::DENSE_MATRICES`]: the Hessian, its
/// eigenvectors and the eigensolver's scratch of a mode analysis; rattlers removed only make
/// `H` smaller). Saturating.
pub fn memory_estimate(kind: JobKind, n: usize) -> u64 {
    let n = n as u64;
    let dim = 2u64.saturating_mul(n);
    let dense = kind.descriptor().dense_matrices.saturating_mul(8).saturating_mul(dim.saturating_mul(dim));
    PARTICLE_BYTES.saturating_mul(n).saturating_add(dense)
}

/// One job of the graph.
#[derive(Clone, Debug, PartialEq)]
pub struct JobSpec {
    /// Hex SHA-256 content key.
    pub key: String,
    /// What it runs.
    pub kind: JobKind,
    /// Sample seed.
    pub seed: u64,
    /// Where it sits in its campaign's grid (the coordinates on its protocol's axes).
    pub point: GridPoint,
    /// Canonical JSON of the parameters.
    pub parameters: String,
    /// Keys of the inputs, in a fixed order (at most one for now).
    pub inputs: Vec<String>,
}

/// The job key: SHA-256 over kind, kernel version, protocol revision (when above 1),
/// canonical parameters and input keys.
pub fn job_key(kind: JobKind, parameters: &str, inputs: &[String]) -> String {
    let mut h = Sha256::new();
    h.update(b"jamrheo-job-v1\0");
    h.update(kind.as_str().as_bytes());
    h.update(b"\0kernel=");
    h.update(crate::KERNEL_VERSION.as_bytes());
    if kind.protocol_revision() > 1 {
        h.update(format!("\0revision={}", kind.protocol_revision()).as_bytes());
    }
    h.update(b"\0");
    h.update(parameters.as_bytes());
    for i in inputs {
        h.update(b"\0input=");
        h.update(i.as_bytes());
    }
    hex::encode(h.finalize())
}

/// A campaign's jobs of one protocol: its template and its grid, one list per axis (an axis
/// the protocol lacks is ignored; a protocol with no axis has one point).
#[derive(Clone, Debug, PartialEq)]
pub struct Plan {
    /// What every job of it shares.
    pub template: JobTemplate,
    /// Its grid on each axis, indexed by `Axis as usize` ([`Plan::grid`]).
    pub grids: [Vec<f64>; Axis::ALL.len()],
}

impl Plan {
    /// A template with no grid of its own: its jobs are those its dependants need.
    pub fn inputs_only(template: JobTemplate) -> Self {
        Self { template, grids: Default::default() }
    }

    /// The kind of its jobs.
    pub fn kind(&self) -> JobKind {
        self.template.kind()
    }

    /// The grid of `axis`.
    pub fn grid(&self, axis: Axis) -> &[f64] {
        &self.grids[axis as usize]
    }

    /// The grid of `axis`, to change.
    pub fn grid_mut(&mut self, axis: Axis) -> &mut Vec<f64> {
        &mut self.grids[axis as usize]
    }

    /// The points a campaign checks every grid value in (`O(Σ lengths)`, not the product):
    /// each value of one axis with the other axes at their first value (no grid: the point of
    /// no axis).
    pub fn checked_points(&self) -> Vec<GridPoint> {
        let mut first = GridPoint::default();
        for a in Axis::ALL {
            *first.get_mut(a) = self.grid(a).first().copied();
        }
        let mut out = vec![first];
        for a in Axis::ALL {
            out.extend(self.grid(a).iter().skip(1).map(|&x| first.with(a, Some(x))));
        }
        out
    }

    /// The number of its own points on `axes` (saturating): the product of the grids' lengths
    /// over the axes both its protocol and `axes` have (1 where there are none).
    pub fn count_on(&self, axes: Axes) -> u64 {
        self.kind().axes().and(axes).iter().fold(1u64, |n, a| n.saturating_mul(self.grid(a).len() as u64))
    }

    /// Its own points: the product of its grids over its protocol's axes, the first axis of
    /// [`Axis::ALL`] outermost (`δφ`, then `ω`, then `γ`).
    pub fn points(&self) -> Vec<GridPoint> {
        let mut out = vec![GridPoint::default()];
        for a in self.kind().axes().iter() {
            out = out.into_iter().flat_map(|p| self.grid(a).iter().map(move |&x| p.with(a, Some(x)))).collect();
        }
        out
    }
}

/// The points of every kind (indexed by `JobKind as usize`): a plan's own, then those its
/// dependants' jobs start from (a dependant's point projected onto the input's axes), each
/// once. Seed-independent.
pub fn points(plans: &[Plan]) -> Vec<Vec<GridPoint>> {
    let mut points: Vec<Vec<GridPoint>> = vec![Vec::new(); JobKind::ALL.len()];
    let mut seen: Vec<HashSet<[Option<u64>; Axis::ALL.len()]>> = vec![HashSet::new(); JobKind::ALL.len()];
    for plan in plans {
        let k = plan.kind() as usize;
        for p in plan.points() {
            if seen[k].insert(p.bits()) {
                points[k].push(p);
            }
        }
    }
    // dependants come after their inputs in the registry: walk it backwards
    for kind in JobKind::ALL.into_iter().rev() {
        let Some(input) = kind.input() else { continue };
        let needed: Vec<GridPoint> = points[kind as usize].iter().map(|p| p.project(input.axes())).collect();
        for q in needed {
            if seen[input as usize].insert(q.bits()) {
                points[input as usize].push(q);
            }
        }
    }
    points
}

/// What the graph expands: a campaign as its seeds and its protocols' plans
/// (`engine::campaign::Campaign` is one).
pub trait Sweep {
    /// Seeds, in the order given.
    fn seeds(&self) -> &[u64];
    /// Each protocol's template and grid, in the registry's order.
    fn plans(&self) -> &[Plan];
    /// The packings it starts from instead of training (a campaign's `[packings]`): when
    /// there are any, its jobs are theirs ([`expand`]).
    fn roots(&self) -> &[Root] {
        &[]
    }
}

/// A packing a campaign starts from (`[packings]`): the `import` job that stages it and the
/// plans of the measurements on it (their `δφ` grids unused: `δφ` is the packing's).
#[derive(Clone, Debug, PartialEq)]
pub struct Root {
    /// The seed its jobs carry (the file's index in `[packings]`).
    pub seed: u64,
    /// `δφ` its jobs carry (the file's, where it records one).
    pub dphi: Option<f64>,
    /// The import job's parameters.
    pub parameters: JobParameters,
    /// The measurements' plans, in the registry's order (templates at the packing's `α`).
    pub plans: Vec<Plan>,
}

/// The jobs of `roots`: per root its import job, then every measurement of its plans at each
/// of their points (an offset grid of one placeholder point standing for the packing's `δφ`),
/// a job whose input is a packing starting from the import job; inputs first, each key once.
fn expand_roots(roots: &[Root]) -> Vec<JobSpec> {
    let mut out: Vec<JobSpec> = Vec::new();
    let mut made: HashSet<String> = HashSet::new();
    let mut push = |out: &mut Vec<JobSpec>, j: JobSpec| {
        if made.insert(j.key.clone()) {
            out.push(j);
        }
    };
    for root in roots {
        let parameters = root.parameters.canonical_json();
        let kind = root.parameters.kind();
        let import = job_key(kind, &parameters, &[]);
        let (seed, dphi) = (root.seed, root.dphi);
        let point = GridPoint::default().with(Axis::Offset, dphi);
        let spec = JobSpec { key: import.clone(), kind, seed, point, parameters, inputs: vec![] };
        push(&mut out, spec);
        let plans: Vec<Plan> = root
            .plans
            .iter()
            .map(|p| {
                let mut p = p.clone();
                *p.grid_mut(Axis::Offset) = if p.kind().axes().has(Axis::Offset) { vec![0.0] } else { Vec::new() };
                p
            })
            .collect();
        let points = points(&plans);
        let mut keys: HashMap<(JobKind, [Option<u64>; Axis::ALL.len()]), String> = HashMap::new();
        for plan in &plans {
            let kind = plan.kind();
            for &point in &points[kind as usize] {
                let input = kind.input().map(|i| match i {
                    JobKind::Packing => import.clone(),
                    i => keys[&(i, point.project(i.axes()).bits())].clone(),
                });
                let inputs: Vec<String> = input.into_iter().collect();
                let parameters = plan.template.at(point, seed).canonical_json();
                let key = job_key(kind, &parameters, &inputs);
                keys.insert((kind, point.bits()), key.clone());
                let point = point.with(Axis::Offset, dphi.filter(|_| kind.axes().has(Axis::Offset)));
                push(&mut out, JobSpec { key, kind, seed, point, parameters, inputs });
            }
        }
    }
    out
}

/// Expands a campaign into its jobs: per seed, every kind in dependency order at each of its
/// [`points`], its parameters [`JobTemplate::at`] the point and its input the input kind's
/// job at the point's projection; inputs first, each key once.
pub fn expand<C: Sweep + ?Sized>(c: &C) -> Vec<JobSpec> {
    if !c.roots().is_empty() {
        return expand_roots(c.roots());
    }
    let points = points(c.plans());
    let mut out: Vec<JobSpec> = Vec::new();
    let mut made: HashSet<String> = HashSet::new();
    for &seed in c.seeds() {
        let mut keys: HashMap<(JobKind, [Option<u64>; Axis::ALL.len()]), String> = HashMap::new();
        for plan in c.plans() {
            let kind = plan.kind();
            for &point in &points[kind as usize] {
                let inputs: Vec<String> =
                    kind.input().map(|i| keys[&(i, point.project(i.axes()).bits())].clone()).into_iter().collect();
                let parameters = plan.template.at(point, seed).canonical_json();
                let key = job_key(kind, &parameters, &inputs);
                keys.insert((kind, point.bits()), key.clone());
                if made.insert(key.clone()) {
                    out.push(JobSpec { key, kind, seed, point, parameters, inputs });
                }
            }
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn job_kinds_are_the_registry_in_order() {
        assert_eq!(JobKind::ALL.len(), REGISTRY.len());
        for (kind, d) in JobKind::ALL.into_iter().zip(REGISTRY) {
            // the serde name comes from the variant, the name from the registry: equal only in order
            assert_eq!(serde_json::to_string(&kind).unwrap(), format!("\"{}\"", d.name));
            assert_eq!(kind.as_str().parse::<JobKind>(), Ok(kind));
            if let Some(input) = d.input {
                let i = REGISTRY.iter().position(|e| e.name == input).expect("an input is a protocol");
                assert!(i < kind as usize, "{} comes after its input {input}", d.name);
            }
        }
        // the revisions in today's job keys
        let revisions = [("prepare", 1), ("packing", 1), ("aqs", 1), ("oscillatory", 1), ("step", 3), ("modes", 2)];
        for (name, revision) in revisions.into_iter().chain([("import", 1)]) {
            assert_eq!(name.parse::<JobKind>().map(JobKind::protocol_revision), Ok(revision), "{name}");
        }
    }

    #[test]
    fn memory_estimates_follow_n_and_the_dense_hessian() {
        assert_eq!(memory_estimate(JobKind::Prepare, 1024), 2048 * 1024);
        assert_eq!(memory_estimate(JobKind::Step, 1024), memory_estimate(JobKind::Aqs, 1024));
        // modes: 6 dense (2N)² f64 matrices; N = 1024 → 6 · 8 · 2048² = 192 MiB (+ 2 MiB)
        assert_eq!(memory_estimate(JobKind::Modes, 1024), (192 << 20) + (2 << 20));
        assert_eq!(memory_estimate(JobKind::Modes, usize::MAX), u64::MAX, "saturates");
    }

    #[test]
    fn the_eigensolver_scratch_is_within_the_modes_estimate() {
        use faer::linalg::evd::{self_adjoint_evd_scratch, ComputeEigenvectors, SelfAdjointEvdParams};
        for dim in [2usize, 16, 64, 100, 256, 512, 1000, 2048, 2312, 4096, 8192, 32768] {
            let params: faer::Spec<SelfAdjointEvdParams, f64> = Default::default();
            let scratch = self_adjoint_evd_scratch::<f64>(dim, ComputeEigenvectors::Yes, faer::Par::Seq, params);
            let bytes = scratch.size_bytes() as u64;
            let matrix = 8 * (dim * dim) as u64;
            // H and the eigenvectors are two of the matrices; the scratch fits in the rest
            let room = (JobKind::Modes.descriptor().dense_matrices - 2) * matrix + PARTICLE_BYTES * (dim as u64 / 2);
            assert!(bytes <= room, "dim {dim}: scratch {bytes} B, room {room} B");
            if dim >= 256 {
                assert!(bytes as f64 / matrix as f64 > 2.9, "dim {dim}: the estimate is not loose");
            }
        }
    }
}
