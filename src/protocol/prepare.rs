//! Prepare: jammed packings by mechanical training, `φJ` per sample, and packings at
//! `φJ + δφ` above and below jamming (paper, section II and Appendix A).
//!
//! Training (defaults exactly the paper's): a random configuration at `φ = 0.8395` (PCG-64
//! from the sample's seed) is compressed in steps `Δφ = 1e-4` up to `φ = 0.9`, each step an
//! affine rescale of box and positions followed by FIRE with shear stabilisation; it is then
//! decompressed by `1e-4` while `E > 1e-8` and by `1e-6` once `E < 1e-8`; `φJ` is the first
//! `φ` at which `E < 1e-16` (`E = (1/N) Σ U`). The whole `E(φ)` path is recorded.
//!
//! Offsets: from the configuration found at `φJ` (just unjammed), each target `φJ + δφ` is
//! reached by affine steps each followed by FIRE with shear stabilisation. The step is
//! `clamp(r·|δ|, Δ_min, Δ_max)` with `δ` the current offset: `r = 0.1`, `Δ_min = 1e-6` (the
//! paper's fine training step), `Δ_max = 1e-3`. A relative step keeps the affine change of
//! every overlap (`∝ Δφ`) small compared to the overlaps themselves (`∝ δ`), so the packing
//! follows its own branch continuously, as the paper's quasi-static training does, while a
//! path to `δφ = 0.1` costs ~170 minimisations instead of 10⁵ at a fixed `1e-6`. Positive
//! targets are visited in increasing order along one compression path, negative ones along
//! one decompression path; the last step of each lands exactly on the target.

use super::{Advance, ProtocolError, StateMachine};
use crate::kernel::{Configuration, Fire, FireParameters, Interaction, Minimum, Mixture, SoftSpherePotential};
use crate::random::random_configuration;
use serde::{Deserialize, Serialize};

/// Step schedule from `φJ` to the targets (module docs).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct OffsetSchedule {
    /// `r`: step relative to the current `|δφ|`.
    pub relative_step: f64,
    /// `Δ_min`: smallest step.
    pub min_step: f64,
    /// `Δ_max`: largest step.
    pub max_step: f64,
}

impl Default for OffsetSchedule {
    fn default() -> Self {
        Self { relative_step: 0.1, min_step: 1e-6, max_step: 1e-3 }
    }
}

impl OffsetSchedule {
    /// The same schedule with every step halved (for the convergence test).
    pub fn halved(&self) -> Self {
        Self { relative_step: 0.5 * self.relative_step, min_step: 0.5 * self.min_step, max_step: 0.5 * self.max_step }
    }

    fn step(&self, offset: f64) -> f64 {
        (self.relative_step * offset.abs()).clamp(self.min_step, self.max_step)
    }
}

/// Parameters of the training protocol; defaults are the paper's (section II).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct PrepareParameters {
    /// Number of particles `N` (1156 in the paper).
    pub n: usize,
    /// Sample seed (PCG-64).
    pub seed: u64,
    /// Composition (50:50, `D_L/D_S = 1.4`).
    pub mixture: Mixture,
    /// Pair potential (`α = 2`).
    pub potential: SoftSpherePotential,
    /// Packing fraction of the random start, 0.8395.
    pub phi_start: f64,
    /// Compression step, 1e-4.
    pub compression_step: f64,
    /// End of compression, 0.9.
    pub phi_max: f64,
    /// Decompression step while `E > fine_energy_threshold`, 1e-4.
    pub coarse_decompression_step: f64,
    /// Decompression step once `E < fine_energy_threshold`, 1e-6.
    pub fine_decompression_step: f64,
    /// 1e-8 (energy per particle, units `ε`).
    pub fine_energy_threshold: f64,
    /// `φJ` is the first `φ` with `E` below this, 1e-16.
    pub jamming_energy_threshold: f64,
    /// FIRE (shear-stabilised, mean `|F| < 1e-14`).
    pub fire: FireParameters,
    /// Steps from `φJ` to the targets.
    pub schedule: OffsetSchedule,
    /// Target offsets `δφ = φ − φJ` (any sign, |δφ| ≤ 0.2).
    pub dphi: Vec<f64>,
}

impl PrepareParameters {
    /// The paper's protocol for `n` particles and one seed.
    pub fn paper(n: usize, seed: u64, dphi: Vec<f64>) -> Self {
        Self {
            n,
            seed,
            mixture: Mixture::default(),
            potential: SoftSpherePotential::default(),
            phi_start: 0.8395,
            compression_step: 1e-4,
            phi_max: 0.9,
            coarse_decompression_step: 1e-4,
            fine_decompression_step: 1e-6,
            fine_energy_threshold: 1e-8,
            jamming_energy_threshold: 1e-16,
            fire: FireParameters::shear_stabilized(),
            schedule: OffsetSchedule::default(),
            dphi,
        }
    }

    /// Checks every field; the message names the field, its value and the allowed range.
    pub fn validate(&self) -> Result<(), ProtocolError> {
        let bad = |field: &str, value: String, range: &str| {
            Err(ProtocolError::InvalidParameter(format!("{field} = {value} is out of range (allowed: {range})")))
        };
        if self.n < 16 || self.n > 1 << 22 {
            return bad("n", self.n.to_string(), "16 ≤ n ≤ 4194304");
        }
        let pos = |x: f64| x.is_finite() && x > 0.0;
        if !(pos(self.phi_start) && self.phi_start < self.phi_max && self.phi_max < 1.0) {
            return bad(
                "phi_start/phi_max",
                format!("{}/{}", self.phi_start, self.phi_max),
                "0 < phi_start < phi_max < 1",
            );
        }
        for (field, v) in [
            ("compression_step", self.compression_step),
            ("coarse_decompression_step", self.coarse_decompression_step),
            ("fine_decompression_step", self.fine_decompression_step),
            ("schedule.min_step", self.schedule.min_step),
            ("schedule.max_step", self.schedule.max_step),
            ("schedule.relative_step", self.schedule.relative_step),
        ] {
            if !(pos(v) && v <= 0.1) {
                return bad(field, v.to_string(), "0 < step ≤ 0.1");
            }
        }
        if self.schedule.min_step > self.schedule.max_step {
            return bad("schedule.min_step", self.schedule.min_step.to_string(), "≤ schedule.max_step");
        }
        if !(self.potential.alpha > 1.0 && self.potential.alpha.is_finite() && pos(self.potential.epsilon)) {
            return bad("alpha", self.potential.alpha.to_string(), "alpha > 1 and epsilon > 0");
        }
        if !(pos(self.mixture.size_ratio) && (0.0..=1.0).contains(&self.mixture.large_fraction)) {
            return bad("size_ratio", self.mixture.size_ratio.to_string(), "size_ratio > 0, 0 ≤ large_fraction ≤ 1");
        }
        for &d in &self.dphi {
            if !(d.is_finite() && d.abs() <= 0.2) {
                return bad("dphi", d.to_string(), "-0.2 ≤ dphi ≤ 0.2, finite");
            }
        }
        Ok(())
    }
}

/// Which leg of the protocol a training-path point belongs to.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Stage {
    /// Minimisation of the random start.
    Start,
    /// Compression to `phi_max`.
    Compression,
    /// Decompression to `φJ`.
    Decompression,
    /// Steps from `φJ` towards a target offset.
    Offset,
}

/// One minimised state on the training path.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct PathPoint {
    /// Leg of the protocol.
    pub stage: Stage,
    /// Packing fraction after the step.
    pub phi: f64,
    /// Energy per particle at the minimum.
    pub energy_per_particle: f64,
    /// Pressure at the minimum.
    pub pressure: f64,
    /// Residual shear stress at the minimum.
    pub shear_stress: f64,
    /// Accumulated strain (shear stabilisation moves it).
    pub shear_strain: f64,
    /// FIRE iterations.
    pub iterations: u64,
}

/// One packing at a target offset.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct PreparedPacking {
    /// Requested offset `δφ`.
    pub dphi: f64,
    /// Its configuration (minimised, shear-stabilised).
    pub configuration: Configuration,
}

/// The result of training one sample.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct PreparedSample {
    /// The parameters used.
    pub parameters: PrepareParameters,
    /// Jamming point `φJ` of this sample.
    pub phi_j: f64,
    /// The configuration at `φJ`.
    pub jamming_configuration: Configuration,
    /// Every minimisation, in order.
    pub path: Vec<PathPoint>,
    /// Packings in the order of `parameters.dphi`.
    pub packings: Vec<PreparedPacking>,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
enum Phase {
    Start,
    Compress {
        steps_done: u64,
    },
    Decompress,
    /// Walking from `φJ` towards the targets in `order[next..]` on one side.
    Offsets {
        side: Side,
        offset: f64,
        next: usize,
    },
    Done,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
enum Side {
    Above,
    Below,
}

/// The checkpointable state of the training protocol.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct PrepareState {
    parameters: PrepareParameters,
    phase: Phase,
    phi: f64,
    configuration: Configuration,
    path: Vec<PathPoint>,
    phi_j: Option<f64>,
    jamming_configuration: Option<Configuration>,
    /// `(index into parameters.dphi, configuration)` as they are reached.
    reached: Vec<(usize, Configuration)>,
    #[serde(skip)]
    workspace: Option<Box<(Interaction, Fire)>>,
}

impl PrepareState {
    /// The initial state: the seeded random configuration at `phi_start`.
    pub fn new(parameters: PrepareParameters) -> Self {
        let configuration =
            random_configuration(parameters.n, &parameters.mixture, parameters.phi_start, parameters.seed);
        Self {
            phi: parameters.phi_start,
            parameters,
            phase: Phase::Start,
            configuration,
            path: Vec::new(),
            phi_j: None,
            jamming_configuration: None,
            reached: Vec::new(),
            workspace: None,
        }
    }

    /// A state that starts at a known jamming point (skipping the training): used to redo the
    /// offset leg with another schedule from the same `φJ` configuration.
    pub fn from_jamming_point(parameters: PrepareParameters, phi_j: f64, jammed: Configuration) -> Self {
        let mut state = Self::new(parameters);
        state.phi_j = Some(phi_j);
        state.jamming_configuration = Some(jammed);
        state.start_side(Side::Above);
        state
    }

    /// Targets on one side, in the order they are visited (by increasing `|δφ|`).
    fn targets(&self, side: Side) -> Vec<usize> {
        let mut idx: Vec<usize> = (0..self.parameters.dphi.len())
            .filter(|&i| match side {
                Side::Above => self.parameters.dphi[i] >= 0.0,
                Side::Below => self.parameters.dphi[i] < 0.0,
            })
            .collect();
        idx.sort_by(|&a, &b| self.parameters.dphi[a].abs().total_cmp(&self.parameters.dphi[b].abs()).then(a.cmp(&b)));
        idx
    }

    /// Rescales to `phi`, minimises and records the point.
    fn relax_at(&mut self, phi: f64, stage: Stage) -> Result<Minimum, ProtocolError> {
        let potential = self.parameters.potential;
        let ws = self.workspace.get_or_insert_with(|| Box::new((Interaction::new(potential), Fire::new())));
        let (interaction, fire) = &mut **ws;
        self.configuration.rescale_to_packing_fraction(phi);
        self.phi = phi;
        interaction.reset();
        let m = fire.minimize(interaction, &mut self.configuration, &self.parameters.fire).map_err(|source| {
            ProtocolError::Kernel {
                stage: format!("prepare seed {} at phi = {phi:.8} ({stage:?})", self.parameters.seed),
                source,
            }
        })?;
        self.path.push(PathPoint {
            stage,
            phi,
            energy_per_particle: m.evaluation.energy / self.parameters.n as f64,
            pressure: m.evaluation.pressure,
            shear_stress: m.evaluation.shear_stress,
            shear_strain: self.configuration.cell.strain(),
            iterations: m.iterations,
        });
        Ok(m)
    }

    fn energy_per_particle(&self, m: &Minimum) -> f64 {
        m.evaluation.energy / self.parameters.n as f64
    }

    /// Enters the offset walk for `side`, or the next side, or finishes.
    fn start_side(&mut self, side: Side) {
        let phi_j = self.phi_j.expect("phi_j known before offsets");
        let jam = self.jamming_configuration.clone().expect("jamming configuration kept");
        match side {
            Side::Above if !self.targets(Side::Above).is_empty() => {
                self.configuration = jam;
                self.phi = phi_j;
                self.phase = Phase::Offsets { side, offset: 0.0, next: 0 };
            }
            Side::Above => self.start_side(Side::Below),
            Side::Below if !self.targets(Side::Below).is_empty() => {
                self.configuration = jam;
                self.phi = phi_j;
                self.phase = Phase::Offsets { side, offset: 0.0, next: 0 };
            }
            Side::Below => self.phase = Phase::Done,
        }
    }

    fn finish(&self) -> PreparedSample {
        let mut reached = self.reached.clone();
        reached.sort_by_key(|(i, _)| *i);
        PreparedSample {
            parameters: self.parameters.clone(),
            phi_j: self.phi_j.expect("done implies phi_j"),
            jamming_configuration: self.jamming_configuration.clone().expect("kept"),
            path: self.path.clone(),
            packings: reached
                .into_iter()
                .map(|(i, configuration)| PreparedPacking { dphi: self.parameters.dphi[i], configuration })
                .collect(),
        }
    }
}

impl StateMachine for PrepareState {
    type Output = PreparedSample;
    const NAME: &'static str = "prepare";

    fn advance(&mut self) -> Result<Advance<PreparedSample>, ProtocolError> {
        let p = self.parameters.clone();
        match self.phase.clone() {
            Phase::Start => {
                self.relax_at(p.phi_start, Stage::Start)?;
                self.phase = Phase::Compress { steps_done: 0 };
            }
            Phase::Compress { steps_done } => {
                let k = steps_done + 1;
                let phi = (p.phi_start + k as f64 * p.compression_step).min(p.phi_max);
                self.relax_at(phi, Stage::Compression)?;
                self.phase = if phi >= p.phi_max { Phase::Decompress } else { Phase::Compress { steps_done: k } };
            }
            Phase::Decompress => {
                let e = self.path.last().map(|q| q.energy_per_particle).unwrap_or(f64::INFINITY);
                let step =
                    if e > p.fine_energy_threshold { p.coarse_decompression_step } else { p.fine_decompression_step };
                let phi = self.phi - step;
                if phi <= 0.1 {
                    return Err(ProtocolError::InvalidParameter(format!(
                        "prepare seed {}: no jamming point found above phi = 0.1",
                        p.seed
                    )));
                }
                let m = self.relax_at(phi, Stage::Decompression)?;
                if self.energy_per_particle(&m) < p.jamming_energy_threshold {
                    self.phi_j = Some(phi);
                    self.jamming_configuration = Some(self.configuration.clone());
                    self.start_side(Side::Above);
                }
            }
            Phase::Offsets { side, offset, next } => {
                let targets = self.targets(side);
                let target = p.dphi[targets[next]];
                let phi_j = self.phi_j.expect("known");
                let sign = if side == Side::Above { 1.0 } else { -1.0 };
                let step = p.schedule.step(offset);
                let mut new_offset = offset + sign * step;
                if (sign > 0.0 && new_offset >= target) || (sign < 0.0 && new_offset <= target) {
                    new_offset = target;
                }
                if new_offset != offset {
                    self.relax_at(phi_j + new_offset, Stage::Offset)?;
                }
                let mut next = next;
                while next < targets.len() && p.dphi[targets[next]] == new_offset {
                    self.reached.push((targets[next], self.configuration.clone()));
                    next += 1;
                }
                if next < targets.len() {
                    self.phase = Phase::Offsets { side, offset: new_offset, next };
                } else if side == Side::Above {
                    self.start_side(Side::Below);
                } else {
                    self.phase = Phase::Done;
                }
            }
            Phase::Done => {}
        }
        if self.phase == Phase::Done {
            return Ok(Advance::Done(self.finish()));
        }
        Ok(Advance::Continue)
    }

    fn progress(&self) -> (u64, u64) {
        let p = &self.parameters;
        let compress = ((p.phi_max - p.phi_start) / p.compression_step).round() as u64;
        let decompress_guess = ((p.phi_max - 0.845) / p.coarse_decompression_step).max(0.0) as u64 + 150;
        let offsets_guess = 60 * p.dphi.len() as u64;
        let done = self.path.len() as u64;
        let total = (1 + compress + decompress_guess + offsets_guess).max(done + 1);
        if self.phase == Phase::Done {
            (done, done)
        } else {
            (done, total)
        }
    }

    fn describe(&self) -> String {
        let e = self.path.last().map(|q| q.energy_per_particle).unwrap_or(f64::NAN);
        match self.phi_j {
            Some(pj) => format!("seed {} φJ={pj:.6} φ={:.6}", self.parameters.seed, self.phi),
            None => format!("seed {} φ={:.6} E={e:.2e}", self.parameters.seed, self.phi),
        }
    }
}

/// Trains one sample: the protocol's entry function (no checkpoints; see
/// [`crate::io::checkpoint::drive`] for the resumable form).
pub fn prepare(parameters: PrepareParameters) -> Result<PreparedSample, ProtocolError> {
    parameters.validate()?;
    super::run(PrepareState::new(parameters), &mut super::NoProgress)
}
