//! The job graph: a [`Campaign`] expanded into jobs with content keys.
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
//! a campaign whose largest job cannot fit is refused at submit
//! ([`crate::engine::campaign::Campaign::check_memory`]) instead of killing its workers.

use super::campaign::Campaign;
use crate::protocol::aqs::AqsParameters;
use crate::protocol::modes::ModesJobParameters;
use crate::protocol::oscillatory::{steps_per_cycle_for, OscillatoryParameters};
use crate::protocol::prepare::PrepareParameters;
use crate::protocol::step::StepParameters;
use crate::protocol::{Descriptor, REGISTRY};
use serde::{Deserialize, Serialize};
use sha2::{Digest, Sha256};
use std::collections::HashMap;
use std::fmt;
use std::str::FromStr;

/// The kinds of job.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum JobKind {
    /// Training to `φJ` (section II): result `φJ` and the jamming configuration.
    Prepare,
    /// The packing at `φJ + δφ` walked from the jamming configuration.
    Packing,
    /// Quasi-static shear `G_qs(γ)`.
    Aqs,
    /// Oscillatory shear `G'(ω, γ)`, `G''(ω, γ)` (section III).
    Oscillatory,
    /// Step-strain relaxation `G(t)` (section IV).
    Step,
    /// Vibrational modes of the step-strain configurations (Appendix B).
    Modes,
}

impl JobKind {
    /// Every kind, in dependency order.
    pub const ALL: [JobKind; 6] =
        [JobKind::Prepare, JobKind::Packing, JobKind::Aqs, JobKind::Oscillatory, JobKind::Step, JobKind::Modes];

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

/// Dense `dim × dim` f64 matrices a mode analysis holds at its peak, `dim = 2N`: the Hessian
/// `H` (Appendix B), the eigenvectors, and the self-adjoint eigensolver's scratch (faer's
/// tridiagonalisation and divide-and-conquer workspace: 3.0–3.2 such matrices for
/// `dim ≥ 256`, measured by a unit test that pins the bound).
pub const MODES_DENSE_MATRICES: u64 = 6;

/// An upper bound on the memory (bytes) one job of `kind` needs at `n` particles:
/// `PARTICLE_BYTES · N` for prepare, packing, aqs, step and oscillatory; modes add
/// `MODES_DENSE_MATRICES · 8 · (2N)²` for the dense Hessian, its eigenvectors and the
/// eigensolver's scratch (rattlers removed only make `H` smaller). Saturating.
pub fn memory_estimate(kind: JobKind, n: usize) -> u64 {
    let n = n as u64;
    let state = PARTICLE_BYTES.saturating_mul(n);
    match kind {
        JobKind::Modes => {
            let dim = 2u64.saturating_mul(n);
            state.saturating_add(MODES_DENSE_MATRICES.saturating_mul(8).saturating_mul(dim.saturating_mul(dim)))
        }
        _ => state,
    }
}

/// Typed parameters of a job, one variant per kind (serialised canonically into the key).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", content = "parameters", rename_all = "snake_case")]
pub enum JobParameters {
    /// Training of one seed (`dphi` empty).
    Prepare(PrepareParameters),
    /// The walk to one offset: the training parameters with `dphi = [δφ]`.
    Packing(PrepareParameters),
    /// Quasi-static shear.
    Aqs(AqsParameters),
    /// Oscillatory shear.
    Oscillatory(OscillatoryParameters),
    /// Step strain.
    Step(StepParameters),
    /// Mode analysis.
    Modes(ModesJobParameters),
}

impl JobParameters {
    /// The kind of job these parameters belong to.
    pub fn kind(&self) -> JobKind {
        match self {
            JobParameters::Prepare(_) => JobKind::Prepare,
            JobParameters::Packing(_) => JobKind::Packing,
            JobParameters::Aqs(_) => JobKind::Aqs,
            JobParameters::Oscillatory(_) => JobKind::Oscillatory,
            JobParameters::Step(_) => JobKind::Step,
            JobParameters::Modes(_) => JobKind::Modes,
        }
    }

    /// Canonical JSON of the parameters alone.
    pub fn canonical_json(&self) -> String {
        let v = match self {
            JobParameters::Prepare(p) | JobParameters::Packing(p) => serde_json::to_string(p),
            JobParameters::Aqs(p) => serde_json::to_string(p),
            JobParameters::Oscillatory(p) => serde_json::to_string(p),
            JobParameters::Step(p) => serde_json::to_string(p),
            JobParameters::Modes(p) => serde_json::to_string(p),
        };
        v.expect("parameter structs serialise")
    }

    /// Parses the canonical JSON stored for a job of `kind`.
    pub fn from_json(kind: JobKind, json: &str) -> Result<Self, serde_json::Error> {
        Ok(match kind {
            JobKind::Prepare => JobParameters::Prepare(serde_json::from_str(json)?),
            JobKind::Packing => JobParameters::Packing(serde_json::from_str(json)?),
            JobKind::Aqs => JobParameters::Aqs(serde_json::from_str(json)?),
            JobKind::Oscillatory => JobParameters::Oscillatory(serde_json::from_str(json)?),
            JobKind::Step => JobParameters::Step(serde_json::from_str(json)?),
            JobKind::Modes => JobParameters::Modes(serde_json::from_str(json)?),
        })
    }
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
    /// Offset `δφ` (all kinds but prepare).
    pub dphi: Option<f64>,
    /// Strain or strain amplitude `γ` (step, oscillatory, modes).
    pub gamma: Option<f64>,
    /// Frequency `ω` (oscillatory).
    pub omega: Option<f64>,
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
    hex(&h.finalize())
}

/// Lower-case hex of bytes.
pub fn hex(bytes: &[u8]) -> String {
    let mut s = String::with_capacity(2 * bytes.len());
    for b in bytes {
        s.push_str(&format!("{b:02x}"));
    }
    s
}

fn spec(
    parameters: JobParameters,
    seed: u64,
    dphi: Option<f64>,
    gamma: Option<f64>,
    omega: Option<f64>,
    inputs: Vec<String>,
) -> JobSpec {
    let kind = parameters.kind();
    let json = parameters.canonical_json();
    JobSpec { key: job_key(kind, &json, &inputs), kind, seed, dphi, gamma, omega, parameters: json, inputs }
}

/// Expands a campaign into its jobs, inputs first, each key once.
pub fn expand(c: &Campaign) -> Vec<JobSpec> {
    let mut out: Vec<JobSpec> = Vec::new();
    let mut index: HashMap<String, usize> = HashMap::new();
    let mut push = |out: &mut Vec<JobSpec>, j: JobSpec| -> String {
        let key = j.key.clone();
        if !index.contains_key(&key) {
            index.insert(key.clone(), out.len());
            out.push(j);
        }
        key
    };
    // the union of offsets every protocol needs, in first-seen order
    let mut dphis: Vec<f64> = Vec::new();
    let mut add = |v: &[f64]| {
        for &d in v {
            if !dphis.iter().any(|x| x.to_bits() == d.to_bits()) {
                dphis.push(d);
            }
        }
    };
    if let Some(a) = &c.aqs {
        add(&a.dphi);
    }
    if let Some(s) = &c.step {
        add(&s.dphi);
    }
    if let Some(o) = &c.oscillatory {
        add(&o.dphi);
    }
    if let Some(m) = &c.modes {
        add(&m.dphi);
    }
    for &seed in &c.seeds {
        let mut prepare = c.prepare.clone();
        prepare.seed = seed;
        prepare.dphi = Vec::new();
        let pkey = push(&mut out, spec(JobParameters::Prepare(prepare.clone()), seed, None, None, None, vec![]));
        let mut packing_key: HashMap<u64, String> = HashMap::new();
        for &d in &dphis {
            let mut p = prepare.clone();
            p.schedule = c.schedule;
            p.dphi = vec![d];
            let k = push(&mut out, spec(JobParameters::Packing(p), seed, Some(d), None, None, vec![pkey.clone()]));
            packing_key.insert(d.to_bits(), k);
        }
        let pk = |d: f64| packing_key[&d.to_bits()].clone();
        if let Some(a) = &c.aqs {
            for &d in &a.dphi {
                push(&mut out, spec(JobParameters::Aqs(a.parameters.clone()), seed, Some(d), None, None, vec![pk(d)]));
            }
        }
        if let Some(o) = &c.oscillatory {
            for &d in &o.dphi {
                for &w in &o.omega {
                    for &g in &o.gamma {
                        let p = OscillatoryParameters {
                            amplitude: g,
                            angular_frequency: w,
                            steps_per_cycle: steps_per_cycle_for(w, o.dt),
                            ..o.template.clone()
                        };
                        push(
                            &mut out,
                            spec(JobParameters::Oscillatory(p), seed, Some(d), Some(g), Some(w), vec![pk(d)]),
                        );
                    }
                }
            }
        }
        let step_job = |d: f64, g: f64| {
            let s = c.step.as_ref().expect("campaign validation adds [step] for modes");
            let p = StepParameters { strain: g, ..s.template.clone() };
            spec(JobParameters::Step(p), seed, Some(d), Some(g), None, vec![pk(d)])
        };
        if let Some(s) = &c.step {
            for &d in &s.dphi {
                for &g in &s.gamma {
                    push(&mut out, step_job(d, g));
                }
            }
        }
        if let Some(m) = &c.modes {
            for &d in &m.dphi {
                for &g in &m.gamma {
                    let sk = push(&mut out, step_job(d, g));
                    let p = ModesJobParameters { gamma: g, potential: c.prepare.potential };
                    push(&mut out, spec(JobParameters::Modes(p), seed, Some(d), Some(g), None, vec![sk]));
                }
            }
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::path::Path;

    fn campaign(extra: &str) -> Campaign {
        let text = format!(
            "version = 1\nname = \"g\"\nn = 32\nseeds = {{ count = 2, base = 1 }}\n[aqs]\ndphi = [1e-3, 1e-2]\n[step]\ndphi = [1e-2]\ngamma = [1e-6, 1e-4]\n{extra}"
        );
        crate::engine::campaign::parse(&text, Path::new("g.toml")).unwrap()
    }

    #[test]
    fn keys_are_stable_unique_and_inputs_come_first() {
        let c = campaign("[modes]\ndphi = [1e-2]\ngamma = [1e-4, 1e-1]\n");
        let jobs = expand(&c);
        // per seed: prepare, 2 packings, 2 aqs, 2 step, 1 extra step (γ = 0.1) for modes, 2 modes
        assert_eq!(jobs.len(), 2 * 10);
        let mut seen = std::collections::HashSet::new();
        for j in &jobs {
            for i in &j.inputs {
                assert!(seen.contains(i), "input before dependant");
            }
            assert!(seen.insert(j.key.clone()), "unique keys");
        }
        assert_eq!(expand(&c), jobs, "deterministic");
        // the step jobs of a campaign without modes have the same keys
        let plain: std::collections::HashSet<_> = expand(&campaign("")).into_iter().map(|j| j.key).collect();
        assert!(plain.is_subset(&seen));
    }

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
        let revisions: Vec<u32> = JobKind::ALL.iter().map(|k| k.protocol_revision()).collect();
        assert_eq!(revisions, [1, 1, 1, 1, 3, 2]);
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
            // H and the eigenvectors are two matrices; the scratch must fit in the other two
            // H and the eigenvectors are two of the matrices; the scratch fits in the rest
            let room = (MODES_DENSE_MATRICES - 2) * matrix + PARTICLE_BYTES * (dim as u64 / 2);
            assert!(bytes <= room, "dim {dim}: scratch {bytes} B, room {room} B");
            if dim >= 256 {
                assert!(bytes as f64 / matrix as f64 > 2.9, "dim {dim}: the estimate is not loose");
            }
        }
    }
}
