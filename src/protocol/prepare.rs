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

use super::parameters::{number, Count, ParameterError, Parameters, Range};
use super::table::saturating_u64;
use super::{
    Advance, Axes, Axis, CampaignRole, Cost, Example, GridPoint, Protocol, ProtocolError, Series, StateMachine,
};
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

    /// Steps of the walk from `φJ` to `φJ + δφ` under this schedule (at least 1; the cost
    /// model's measure of a packing job).
    pub fn walk_steps(&self, dphi: f64) -> f64 {
        let target = dphi.abs();
        let mut offset = 0.0f64;
        let mut steps = 0u64;
        // (a walk that lands on the target within rounding has arrived)
        while offset < target * (1.0 - 1e-12) && steps < 1_000_000 {
            offset += self.step(offset).max(1e-300);
            steps += 1;
        }
        steps.max(1) as f64
    }
}

/// Exponent `a` of `N` in the work measure of FIRE-based jobs (training, the offset walk,
/// quasi-static shear: [`super::Cost::work`]): the CPU time of a minimisation grows like `N` per
/// iteration times iterations growing like `N^{a−1}`.
pub const FIRE_WORK_EXPONENT: f64 = 1.5;

/// The work measure of one FIRE-minimisation-sized piece of work at `n` particles, `N^a`.
pub fn fire_work(n: usize) -> f64 {
    (n.max(1) as f64).powf(FIRE_WORK_EXPONENT)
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
}

/// Particles `N`: 16 … 2²².
pub const PARTICLES: Count = Count::between(16, 1 << 22);
/// The exponent `α` of the pair potential (eqn 1): `1 < α ≤ 10`.
pub const ALPHA: Range = Range::open_closed(1.0, 10.0);
/// An offset `δφ = φ − φJ` of a packing (either sign).
pub const OFFSET: Range = Range::closed(-0.2, 0.2);
/// A compression or decompression step of the training.
pub const TRAINING_STEP: Range = Range::open_closed(0.0, 0.1);
/// The FIRE convergence criterion, mean `|F|` (1e-14 in the paper).
pub const MEAN_FORCE_TOLERANCE: Range = Range::open_closed(0.0, 1e-3);

impl Parameters for OffsetSchedule {
    fn validate(&self) -> Result<(), ParameterError> {
        Range::open_closed(0.0, 1.0).check("relative_step", self.relative_step)?;
        TRAINING_STEP.check("min_step", self.min_step)?;
        TRAINING_STEP.check("max_step", self.max_step)?;
        if self.min_step > self.max_step {
            return Err(ParameterError::rule("min_step", number(self.min_step), "min_step ≤ max_step"));
        }
        Ok(())
    }
}

impl Parameters for PrepareParameters {
    /// Checks every field; the error names the field, its value and the allowed range.
    fn validate(&self) -> Result<(), ParameterError> {
        PARTICLES.check("n", self.n as u64)?;
        ALPHA.check("alpha", self.potential.alpha)?;
        if !(self.potential.epsilon.is_finite() && self.potential.epsilon > 0.0) {
            return Err(ParameterError::rule("epsilon", number(self.potential.epsilon), "0 < epsilon, finite"));
        }
        let m = &self.mixture;
        if !(m.size_ratio.is_finite() && m.size_ratio > 0.0 && (0.0..=1.0).contains(&m.large_fraction)) {
            return Err(ParameterError::rule(
                "size_ratio",
                number(m.size_ratio),
                "size_ratio > 0, 0 ≤ large_fraction ≤ 1",
            ));
        }
        Range::open_closed(0.0, 0.99).check("phi_start", self.phi_start)?;
        Range::open_closed(self.phi_start, 0.99).check("phi_max", self.phi_max)?;
        TRAINING_STEP.check("compression_step", self.compression_step)?;
        TRAINING_STEP.check("coarse_decompression_step", self.coarse_decompression_step)?;
        TRAINING_STEP.check("fine_decompression_step", self.fine_decompression_step)?;
        Range::open_closed(0.0, 1.0).check("fine_energy_threshold", self.fine_energy_threshold)?;
        Range::open_closed(0.0, self.fine_energy_threshold)
            .check("jamming_energy_threshold", self.jamming_energy_threshold)?;
        MEAN_FORCE_TOLERANCE.check("mean_force_tolerance", self.fire.mean_force_tolerance)?;
        Count::between(1, u64::MAX).check("max_iterations", self.fire.max_iterations)?;
        self.schedule.validate().map_err(|e| e.within("schedule"))?;
        for &d in &self.dphi {
            OFFSET.check("dphi", d)?;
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
    const NAME: &'static str = <Prepare as Protocol>::NAME;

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
                    return Err(ProtocolError::NoJammingPoint { seed: p.seed });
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
/// [`crate::io::checkpoint::run_resumable`] for the resumable form).
pub fn prepare(parameters: PrepareParameters) -> Result<PreparedSample, ProtocolError> {
    parameters.validate()?;
    super::run(PrepareState::new(parameters), &mut super::NoProgress)
}

/// The configuration of the `prepare` result file holding the jamming configuration.
pub const JAMMING_CONFIGURATION: &str = "jamming";

/// The scalars of a packing's result: φ, the pressure, the energy per particle, z, the
/// isostatic z of its non-rattlers and the number of rattlers ([`packing_scalars`]).
pub(crate) const PACKING_SCALARS: &[&str] =
    &[names::PHI, names::PRESSURE, names::ENERGY_PER_PARTICLE, names::Z, names::Z_ISO, names::N_RATTLERS];

/// [`PACKING_SCALARS`] of `configuration` under `potential`.
pub(crate) fn packing_scalars(
    potential: SoftSpherePotential,
    configuration: &Configuration,
) -> Vec<(&'static str, f64)> {
    let o = Interaction::new(potential).observables(configuration);
    vec![
        (names::PHI, o.phi),
        (names::PRESSURE, o.pressure),
        (names::ENERGY_PER_PARTICLE, o.energy_per_particle),
        (names::Z, o.z),
        (names::Z_ISO, crate::kernel::interaction::isostatic_z(o.n - o.n_rattlers)),
        (names::N_RATTLERS, o.n_rattlers as f64),
    ]
}

/// Names in the `prepare` result file and the packing files (`crate::io`) and of their scalar
/// results.
pub mod names {
    /// Series: `φ` of every minimisation on the training path.
    pub const TRAINING_PHI: &str = "training_phi";
    /// Series: energy per particle at each minimum.
    pub const TRAINING_ENERGY_PER_PARTICLE: &str = "training_energy_per_particle";
    /// Series: pressure at each minimum.
    pub const TRAINING_PRESSURE: &str = "training_pressure";
    /// Series: shear stress at each minimum.
    pub const TRAINING_SHEAR_STRESS: &str = "training_shear_stress";
    /// Series: the box's shear strain at each minimum (shear stabilisation).
    pub const TRAINING_SHEAR_STRAIN: &str = "training_shear_strain";
    /// Series: FIRE iterations of each minimisation.
    pub const TRAINING_ITERATIONS: &str = "training_iterations";
    /// Scalar and attribute: the jamming point `φJ`.
    pub const PHI_J: &str = "phi_j";
    /// Scalar: minimisations on the training path.
    pub const MINIMISATIONS: &str = "minimisations";
    /// Scalar: the packing's `φ`.
    pub const PHI: &str = "phi";
    /// Scalar: the packing's pressure `p`.
    pub const PRESSURE: &str = "pressure";
    /// Scaling law over `δφ`: the excess contact number `z − z_iso ∝ δφ^{1/2}`.
    pub const Z_MINUS_Z_ISO: &str = "z_minus_z_iso";
    /// Scalar: the packing's energy per particle.
    pub const ENERGY_PER_PARTICLE: &str = "energy_per_particle";
    /// Scalar: the mean contact number `z` of the non-rattlers.
    pub const Z: &str = "z";
    /// Scalar: the isostatic `z_iso` of the non-rattlers.
    pub const Z_ISO: &str = "z_iso";
    /// Scalar: the number of rattlers.
    pub const N_RATTLERS: &str = "n_rattlers";
}

/// `[prepare]` of a campaign file: overrides of the paper's training parameters (section II).
#[derive(Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PrepareTable {
    pub phi_start: Option<f64>,
    pub compression_step: Option<f64>,
    pub phi_max: Option<f64>,
    pub coarse_decompression_step: Option<f64>,
    pub fine_decompression_step: Option<f64>,
    pub fine_energy_threshold: Option<f64>,
    pub jamming_energy_threshold: Option<f64>,
    pub mean_force_tolerance: Option<f64>,
    pub max_iterations: Option<i64>,
}

/// `[packing]` of a campaign file: the offset schedule from `φJ` to `φJ + δφ`.
#[derive(Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PackingTable {
    pub relative_step: Option<f64>,
    pub min_step: Option<f64>,
    pub max_step: Option<f64>,
}

/// Training to the jamming point as a [`Protocol`] (section II): from nothing to `φJ` and
/// the jamming configuration of one seed.
pub struct Prepare;

impl Protocol for Prepare {
    const NAME: &'static str = "prepare";
    const REVISION: u32 = 1;
    const INPUT: Option<&'static str> = None;
    const SUMMARY: &'static str = "training to the jamming point φJ by compression and decompression";
    const SERIES: &'static [Series] = &[
        Series::axis(names::TRAINING_PHI, "packing fraction φ at each minimum of the training path", "1"),
        Series::on(
            names::TRAINING_PHI,
            names::TRAINING_ENERGY_PER_PARTICLE,
            "energy per particle E/N at each minimum",
            "ε",
        ),
        Series::on(names::TRAINING_PHI, names::TRAINING_PRESSURE, "pressure p at each minimum", "ε/D_S²"),
        Series::on(names::TRAINING_PHI, names::TRAINING_SHEAR_STRESS, "shear stress σ at each minimum", "ε/D_S²"),
        Series::on(
            names::TRAINING_PHI,
            names::TRAINING_SHEAR_STRAIN,
            "shear strain of the box at each minimum (shear stabilisation)",
            "1",
        ),
        Series::on(names::TRAINING_PHI, names::TRAINING_ITERATIONS, "FIRE iterations of each minimisation", "1"),
    ];
    const SCALARS: &'static [&'static str] = &[names::PHI_J, names::MINIMISATIONS];
    type Parameters = PrepareParameters;
    type Input = ();
    type Machine = PrepareState;

    fn start(parameters: PrepareParameters, _: ()) -> PrepareState {
        PrepareState::new(parameters)
    }

    fn scalars(s: &PreparedSample) -> Vec<(&'static str, f64)> {
        vec![(names::PHI_J, s.phi_j), (names::MINIMISATIONS, s.path.len() as f64)]
    }
}

impl CampaignRole for Prepare {
    const DEFAULTS: &'static str = "paper §II (`PrepareParameters::paper`)";
    const AXES: Axes = Axes::NONE;

    /// The campaign's training parameters (its seed and offsets are set per job).
    type Template = PrepareParameters;

    fn at(template: &PrepareParameters, _: GridPoint, seed: u64) -> PrepareParameters {
        PrepareParameters { seed, dphi: Vec::new(), ..template.clone() }
    }

    type Table = PrepareTable;

    /// `training` is the paper's at the campaign's `N` and `α`; the table overrides it.
    fn template(t: &PrepareTable, d: &PrepareParameters) -> Result<PrepareParameters, ParameterError> {
        let mut p = PrepareParameters {
            phi_start: t.phi_start.unwrap_or(d.phi_start),
            phi_max: t.phi_max.unwrap_or(d.phi_max),
            compression_step: t.compression_step.unwrap_or(d.compression_step),
            coarse_decompression_step: t.coarse_decompression_step.unwrap_or(d.coarse_decompression_step),
            fine_decompression_step: t.fine_decompression_step.unwrap_or(d.fine_decompression_step),
            fine_energy_threshold: t.fine_energy_threshold.unwrap_or(d.fine_energy_threshold),
            jamming_energy_threshold: t.jamming_energy_threshold.unwrap_or(d.jamming_energy_threshold),
            ..d.clone()
        };
        p.fire.mean_force_tolerance = t.mean_force_tolerance.unwrap_or(d.fire.mean_force_tolerance);
        p.fire.max_iterations = t.max_iterations.map_or(d.fire.max_iterations, saturating_u64);
        Ok(p)
    }

    fn written_integers(t: &PrepareTable) -> Vec<(&'static str, Option<i64>)> {
        vec![("max_iterations", t.max_iterations)]
    }
}

impl Cost for Prepare {
    /// `N^a`: the training's minimisations and their FIRE iterations both grow with `N`.
    fn work(_: &PrepareParameters, n: usize, _: GridPoint) -> f64 {
        fire_work(n)
    }

    const SECONDS_PER_WORK: f64 = 1.8e-2;

    fn particles(p: &PrepareParameters) -> Option<usize> {
        Some(p.n)
    }
}

/// The walk from a sample's jamming point to `φJ + δφ` as a [`Protocol`]: the training's
/// parameters with `dphi = [δφ]`, from the `prepare` result to a packing file.
pub struct Packing;

impl Protocol for Packing {
    const NAME: &'static str = "packing";
    const REVISION: u32 = 1;
    const INPUT: Option<&'static str> = Some(Prepare::NAME);
    const SUMMARY: &'static str = "the packing at φJ + δφ, walked from the jamming configuration";
    const SERIES: &'static [Series] = &[];
    const SCALARS: &'static [&'static str] = PACKING_SCALARS;
    type Parameters = PrepareParameters;

    /// `φJ` and the jamming configuration.
    type Input = (f64, Configuration);

    type Machine = PrepareState;

    fn start(parameters: PrepareParameters, (phi_j, jammed): (f64, Configuration)) -> PrepareState {
        PrepareState::from_jamming_point(parameters, phi_j, jammed)
    }

    fn scalars(s: &PreparedSample) -> Vec<(&'static str, f64)> {
        let Some(packing) = s.packings.first() else { return Vec::new() };
        packing_scalars(s.parameters.potential, &packing.configuration)
    }
}

impl CampaignRole for Packing {
    const DEFAULTS: &'static str = "0.1, 1e-6, 1e-3: the steps of the walk φJ → φJ + δφ";
    const AXES: Axes = Axes::OFFSET;

    /// The campaign's training parameters with its offset schedule.
    type Template = PrepareParameters;

    fn at(template: &PrepareParameters, point: GridPoint, seed: u64) -> PrepareParameters {
        PrepareParameters { seed, dphi: point.dphi.into_iter().collect(), ..template.clone() }
    }

    type Table = PackingTable;

    /// The campaign's training with the table's offset schedule (checked here: the error
    /// names `packing.relative_step`, not the parameters' `schedule.relative_step`).
    fn template(t: &PackingTable, training: &PrepareParameters) -> Result<PrepareParameters, ParameterError> {
        let d = OffsetSchedule::default();
        let schedule = OffsetSchedule {
            relative_step: t.relative_step.unwrap_or(d.relative_step),
            min_step: t.min_step.unwrap_or(d.min_step),
            max_step: t.max_step.unwrap_or(d.max_step),
        };
        schedule.validate()?;
        Ok(PrepareParameters { schedule, ..training.clone() })
    }
}

impl Cost for Packing {
    /// `N^a · s`, `s` the steps of the walk from `φJ` to `φJ + δφ` ([`OffsetSchedule::walk_steps`]).
    fn work(p: &PrepareParameters, n: usize, point: GridPoint) -> f64 {
        let dphi = point.dphi.or_else(|| p.dphi.first().copied()).unwrap_or(0.0);
        fire_work(n) * p.schedule.walk_steps(dphi)
    }

    const SECONDS_PER_WORK: f64 = 8.0e-6;

    fn particles(p: &PrepareParameters) -> Option<usize> {
        Some(p.n)
    }
}

/// Training of a small sample with coarse steps: fast, still a jammed packing.
fn example_training(dphi: Vec<f64>) -> PrepareParameters {
    let mut p = PrepareParameters::paper(32, 7, dphi);
    p.compression_step = 1e-3;
    p.coarse_decompression_step = 1e-3;
    p.fine_decompression_step = 1e-5;
    p
}

impl Example for Prepare {
    fn example(_: &()) -> PrepareParameters {
        example_training(vec![])
    }

    fn out_of_range(example: PrepareParameters) -> (PrepareParameters, &'static str) {
        (PrepareParameters { compression_step: 0.5, ..example }, "compression_step")
    }

    fn campaign_job(example: &PrepareParameters) -> (PrepareParameters, GridPoint, u64) {
        (PrepareParameters { seed: 0, ..example.clone() }, GridPoint::default(), example.seed)
    }
}

impl Example for Packing {
    fn example(_: &(f64, Configuration)) -> PrepareParameters {
        example_training(vec![1e-2])
    }

    fn out_of_range(example: PrepareParameters) -> (PrepareParameters, &'static str) {
        (PrepareParameters { dphi: vec![0.3], ..example }, "dphi")
    }

    fn campaign_job(example: &PrepareParameters) -> (PrepareParameters, GridPoint, u64) {
        let template = PrepareParameters { seed: 0, dphi: vec![], ..example.clone() };
        (template, GridPoint::default().with(Axis::Offset, Some(example.dphi[0])), example.seed)
    }
}
