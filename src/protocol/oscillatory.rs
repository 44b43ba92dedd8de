//! Oscillatory shear to the stationary state: `G'(ω, γ0)`, `G''(ω, γ0)`, higher harmonics and
//! the reversibility class (paper, section III and eqn 6; dynamics of section II, eqn 2).
//!
//! The strain is `γ(t) = γ0 sin(ωt)` on top of the packing's own strain. The overdamped
//! equation `ζ(ṙ_j − γ̇(t) y_j e_x) = F_j` is integrated by
//! [`Overdamped::step`](crate::kernel::overdamped::Overdamped::step) with the
//! [`OscillatoryShear`] history: an Euler move `r += F Δt`, then the affine advection of
//! particles and Lees-Edwards box by `Δγ = γ(t + Δt) − γ(t)`. A cycle is an integer number `M`
//! of steps, `Δt = 2π/(ωM)`, so the step times `t_k = kΔt` sample every cycle at the same
//! phases.
//!
//! Per cycle `c` (steps `cM + 1 … (c+1)M`):
//! - `G'_c`, `G''_c` from eqn 6 by the trapezoid rule on the recorded `σ(t_k)`, with
//!   `sin(ωt_k)`, `cos(ωt_k)` at the same times ([`crate::numerics::harmonics`]); the 3rd and 5th
//!   harmonics the same way;
//! - the stroboscopic displacement `d_c = ⟨|r_j((c+1)T) − r_j(cT)|⟩/γ0` (units `D_S`), from the
//!   minimum-image difference of the configurations at the two cycle ends (both at `γ = 0`), and
//!   the stroboscopic mean-square displacement `⟨|R_j(c)|²⟩` with `R_j` the sum of those
//!   differences since the start;
//! - the non-affine excursion within the cycle, `max_t ⟨|u_j(t)|⟩/γ0` with `u_j = Σ F_j Δt` since
//!   the cycle started (the Euler part of the motion is exactly the non-affine part), and the
//!   number of contact changes against the contacts at the cycle start, both sampled at
//!   `samples_per_cycle` equally spaced steps of the cycle (the last at its end);
//! - the relative modulus change `max(|ΔG'|, |ΔG''|)/|G*_c|` against the previous cycle.
//!
//! A cycle is *stationary* when `d_c ≤ displacement_tolerance` and the modulus change is
//! `≤ modulus_tolerance`; the run stops when `averaging_cycles` consecutive cycles are
//! stationary, and the moduli are the mean over them with their standard deviation. At the
//! `max_cycles` cap it stops unreached and averages the last `averaging_cycles` cycles anyway.
//! The reversibility class is read from the last cycle ([`ReversibilityClass`]).
//! `ΔG' = G' − G_qs(γ0)` uses [`super::aqs`] on the same packing up to `γ0` (optional).
//!
//! Determinism: every unit of work is at most `steps_per_advance` steps and never crosses a cycle
//! end; it starts with a fresh neighbour list and fresh forces, so an interrupted and resumed
//! run is bitwise identical to an uninterrupted one.

use super::aqs::{Aqs, AqsParameters, AqsState};
use super::parameters::{number, Count, Integrator, ParameterError, Parameters, Range};
use super::prepare::{PrepareParameters, OFFSET};
use super::table::{saturating_u64, Axis, Grid, TableGrid};
use super::{Advance, Axes, CampaignRole, Cost, Example, GridPoint, Protocol, ProtocolError, Series, StateMachine};
use crate::kernel::overdamped::{OscillatoryShear, Overdamped, StrainHistory};
use crate::kernel::rkc::{Rkc, RkcState};
use crate::kernel::{Configuration, Interaction, SoftSpherePotential};
use crate::numerics::harmonics::{mean_and_spread, FourierSums, Harmonic};
use serde::{Deserialize, Serialize};
use std::f64::consts::PI;

/// Default largest Euler step (units `t0`): the step-strain default. Explicit Euler is stable for
/// `Δt < 2/λ_max` (`λ_max ≈ 5–7`, so `≈ 0.3`), and at `Δt ≤ 0.1` `G'`, `G''` at `M` and `2M`
/// steps per cycle agree within 0.5 % (docs/oscillatory.md).
pub const DEFAULT_DT: f64 = 0.1;

/// Fewest steps per cycle of the default (at large `ω`, where `2π/(ω Δt)` would be small): the
/// `G''` error of the scheme grows with `ωΔt`, and `ωΔt ≤ 2π/512` keeps `G'`, `G''` at `M` and
/// `2M` within 0.5 % for `ω` up to 3 (256 reaches 0.5 % at `ω = 0.3`; docs/oscillatory.md);
/// 5th harmonics are far from the Nyquist order `M/2`.
pub const MIN_STEPS_PER_CYCLE: u64 = 512;

/// Harmonic orders analysed: the fundamental (eqn 6), 3rd and 5th.
const ORDERS: [u32; 3] = [1, 3, 5];

/// Largest `Δt` accepted (units `t0`): below the Euler stability limit `2/λ_max ≈ 0.3`.
pub const MAX_DT: f64 = 0.2;

/// Parameters of oscillatory shear.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct OscillatoryParameters {
    /// Strain amplitude `γ0` (the grid's `gamma`), `0 < γ0 ≤ 10`. Serialized `amplitude`, the
    /// name in job keys and result files.
    #[serde(rename = "amplitude", alias = "gamma")]
    pub gamma: f64,
    /// Angular frequency `ω` (the grid's `omega`; units `1/t0`), `1e-7 ≤ ω ≤ 100`. Serialized
    /// `angular_frequency`, the name in job keys and result files.
    #[serde(rename = "angular_frequency", alias = "omega")]
    pub omega: f64,
    /// Euler steps per cycle `M` (`Δt = 2π/(ωM)`), 32 … 1e9; default
    /// [`steps_per_cycle_for`]`(ω, DEFAULT_DT)`.
    pub steps_per_cycle: u64,
    /// Cycle cap, 100.
    pub max_cycles: u64,
    /// Consecutive stationary cycles required and averaged over, 3.
    pub averaging_cycles: u64,
    /// Stationarity: largest stroboscopic mean displacement per cycle relative to `γ0`
    /// (units `D_S`), 1e-4.
    pub displacement_tolerance: f64,
    /// Stationarity: largest relative change of `G'`, `G''` between cycles (relative to
    /// `|G*|`), 1e-4.
    pub modulus_tolerance: f64,
    /// Point-reversible when the non-affine excursion within a cycle (relative to `γ0`, units
    /// `D_S`) is at most this and no contact changes, 1e-9.
    pub point_tolerance: f64,
    /// Samples per cycle of the non-affine excursion and of the contacts, 32.
    pub samples_per_cycle: u64,
    /// Largest number of Euler steps per unit of work (checkpoint granularity), 50 000; with
    /// RKC, force evaluations (the unit ends at the first node past them).
    pub steps_per_advance: u64,
    /// Most points kept of the last cycle's Lissajous loop, 8192: every `⌈M/8192⌉`-th step
    /// (all steps when `M ≤ 8192`). The moduli always use every step.
    pub max_loop_points: u64,
    /// Also compute `G_qs(γ0)` by [`super::aqs`] on the same packing, for `ΔG'` (default true).
    pub quasi_static_reference: bool,
    /// Pair potential.
    pub potential: SoftSpherePotential,
    /// The integrator ([`Integrator`]); Euler, the default, is left out of the canonical
    /// parameters (job keys without it are unchanged). With RKC, `steps_per_cycle` is the
    /// number of nodes per cycle, `t_k = kT/M` ([`RKC_NODES_PER_CYCLE`] by default).
    #[serde(default, skip_serializing_if = "Integrator::is_euler")]
    pub integrator: Integrator,
    /// RKC: the RMS local error per step relative to `γ0` ([`DEFAULT_TOLERANCE`] when unset).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub tolerance: Option<f64>,
    /// RKC: the stress at the nodes by dense output on a periodic step sequence (`true`, what
    /// [`Self::with_rkc`] sets). The first cycle's steps are the error controller's, run toward
    /// the cycle's end; every later cycle takes the steps of the cycle before, each still
    /// checked by the error estimate and split where it fails (the sequence only ever gets
    /// finer). The nodes `t_k = kT/M` inside a step are read off by dense output
    /// ([`Rkc::evaluate_within_step`]). Taking the same steps every cycle keeps the cycle map the
    /// same from cycle to cycle, as Euler's fixed step does, so the stroboscopic displacement
    /// falls to zero in the stationary state; with steps chosen afresh every cycle it would stay
    /// at about the tolerance, far above `displacement_tolerance`. `false`: every node is a
    /// landing point of the steps (`h ≤ T/M`), how RKC jobs ran before dense output; left out of
    /// the canonical parameters, so those jobs keep their keys and their results.
    #[serde(default, skip_serializing_if = "std::ops::Not::not")]
    pub dense_output: bool,
}

/// Nodes per cycle of an RKC run, `t_k = kT/M`: the moduli are the same sums over the nodes as
/// over Euler's steps. 256: with 64 nodes the kinks contact changes put into `σ(t)` bias `G''`.
pub const RKC_NODES_PER_CYCLE: u64 = 256;

/// The RKC tolerance of oscillatory shear when none is given (relative to `γ0`).
pub const DEFAULT_TOLERANCE: f64 = 1e-3;

/// `M = max(MIN_STEPS_PER_CYCLE, ⌈2π/(ω Δt)⌉)`: the fewest steps per cycle with `Δt` at most `dt`.
pub fn steps_per_cycle_for(angular_frequency: f64, dt: f64) -> u64 {
    let m = (2.0 * PI / (angular_frequency * dt)).ceil();
    if m.is_finite() && m < 1e18 {
        (m as u64).max(MIN_STEPS_PER_CYCLE)
    } else {
        u64::MAX
    }
}

impl OscillatoryParameters {
    /// The same with Euler's largest step `dt` (in [`TIME_STEP`]): ⌈2π/(ωΔt)⌉ steps per cycle
    /// ([`steps_per_cycle_for`]).
    pub fn with_time_step(mut self, dt: f64) -> Result<Self, ParameterError> {
        TIME_STEP.check("dt", dt)?;
        self.steps_per_cycle = steps_per_cycle_for(self.omega, dt);
        Ok(self)
    }
}

impl OscillatoryParameters {
    /// The defaults at amplitude `γ0` and frequency `ω`.
    pub fn new(amplitude: f64, angular_frequency: f64) -> Self {
        Self {
            gamma: amplitude,
            omega: angular_frequency,
            steps_per_cycle: steps_per_cycle_for(angular_frequency, DEFAULT_DT),
            max_cycles: 100,
            averaging_cycles: 3,
            displacement_tolerance: 1e-4,
            modulus_tolerance: 1e-4,
            point_tolerance: 1e-9,
            samples_per_cycle: 32,
            steps_per_advance: 50_000,
            max_loop_points: 8192,
            quasi_static_reference: true,
            potential: SoftSpherePotential::default(),
            integrator: Integrator::Euler,
            tolerance: None,
            dense_output: false,
        }
    }

    /// The same parameters on the RKC integrator at `tolerance` (the default when `None`),
    /// with [`RKC_NODES_PER_CYCLE`] nodes per cycle read off by dense output.
    pub fn with_rkc(self, tolerance: Option<f64>) -> Self {
        Self {
            integrator: Integrator::Rkc,
            tolerance: Some(tolerance.unwrap_or(DEFAULT_TOLERANCE)),
            steps_per_cycle: RKC_NODES_PER_CYCLE,
            dense_output: true,
            ..self
        }
    }

    /// The tolerance in use: the set one for RKC, `None` for Euler.
    pub fn tolerance(&self) -> Option<f64> {
        match self.integrator {
            Integrator::Euler => None,
            Integrator::Rkc => Some(self.tolerance.unwrap_or(DEFAULT_TOLERANCE)),
        }
    }

    /// The Euler step `Δt = 2π/(ωM)`.
    pub fn dt(&self) -> f64 {
        2.0 * PI / (self.omega * self.steps_per_cycle as f64)
    }

    /// The period `T = 2π/ω`.
    pub fn period(&self) -> f64 {
        2.0 * PI / self.omega
    }

    /// Every how many steps the Lissajous loop is recorded, `⌈M/max_loop_points⌉`.
    pub fn loop_stride(&self) -> u64 {
        self.steps_per_cycle.div_ceil(self.max_loop_points.max(1))
    }

    fn history(&self) -> OscillatoryShear {
        OscillatoryShear { gamma: self.gamma, omega: self.omega }
    }
}

/// The strain amplitude `γ` of eqn 2.
pub const AMPLITUDE: Range = Range::open_closed(0.0, 10.0);
/// The angular frequency `ω` (units `1/t0`).
pub const ANGULAR_FREQUENCY: Range = Range::closed(1e-7, 100.0);
/// The Euler step `Δt = 2π/(ωM)` (Euler stability).
pub const TIME_STEP: Range = Range::open_closed(0.0, MAX_DT);
/// A stationarity tolerance (relative).
pub const TOLERANCE: Range = Range::open_closed(0.0, 1.0);

impl Parameters for OscillatoryParameters {
    /// Checks the fields (the error names the field and the allowed range).
    fn validate(&self) -> Result<(), ParameterError> {
        AMPLITUDE.check("amplitude", self.gamma)?;
        ANGULAR_FREQUENCY.check("angular_frequency", self.omega)?;
        Count::between(32, 1_000_000_000).check("steps_per_cycle", self.steps_per_cycle)?;
        if self.integrator == Integrator::Euler && !TIME_STEP.contains(self.dt()) {
            return Err(ParameterError::rule(
                "dt",
                number(self.dt()),
                format!("2π/(angular_frequency·steps_per_cycle) ≤ {MAX_DT} (Euler stability)"),
            ));
        }
        Count::between(1, 1000).check("averaging_cycles", self.averaging_cycles)?;
        Count::between(self.averaging_cycles, 10_000_000).check("max_cycles", self.max_cycles)?;
        TOLERANCE.check("displacement_tolerance", self.displacement_tolerance)?;
        TOLERANCE.check("modulus_tolerance", self.modulus_tolerance)?;
        Range::closed(0.0, 1.0).check("point_tolerance", self.point_tolerance)?;
        Count::between(1, self.steps_per_cycle).check("samples_per_cycle", self.samples_per_cycle)?;
        Count::between(1, u64::MAX).check("steps_per_advance", self.steps_per_advance)?;
        Count::between(1, u64::MAX).check("max_loop_points", self.max_loop_points)?;
        if self.dense_output && self.integrator == Integrator::Euler {
            return Err(ParameterError::rule("dense_output", "true", "only with integrator = \"rkc\""));
        }
        super::step::check_integrator(self.integrator, self.tolerance, &self.potential)
    }
}

/// What was measured over one cycle.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct CycleRecord {
    /// Cycle index, from 0.
    pub cycle: u64,
    /// `G'_c` (eqn 6), units `ε/D_S²`.
    pub storage_modulus: f64,
    /// `G''_c`.
    pub loss_modulus: f64,
    /// Fundamental, 3rd and 5th harmonics of `σ` (units `ε/D_S²`).
    pub harmonics: [Harmonic; 3],
    /// Mean stress over the cycle, `σ_0`.
    pub mean_stress: f64,
    /// `d_c`, stroboscopic mean displacement over the cycle relative to `γ0` (units `D_S`).
    pub stroboscopic_displacement: f64,
    /// `⟨|R_j(c)|²⟩`, stroboscopic mean-square displacement since the start (units `D_S²`).
    pub stroboscopic_msd: f64,
    /// Contacts made or broken between the two ends of the cycle.
    pub stroboscopic_contact_changes: u64,
    /// `max(|ΔG'|, |ΔG''|)/|G*_c|` against the previous cycle (`None` for the first; 0 when
    /// both cycles give exactly 0).
    pub modulus_change: Option<f64>,
    /// `max_t ⟨|u_j(t)|⟩/γ0` within the cycle (units `D_S`).
    pub nonaffine_excursion: f64,
    /// Most contacts changed (made or broken) relative to the cycle start at any sample.
    pub contact_changes: u64,
    /// Whether the cycle met both stationarity tolerances.
    pub stationary: bool,
}

/// The reversibility classes of oscillatory shear (section III, after Schreck et al. 2013,
/// Nagasawa et al. 2019).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ReversibilityClass {
    /// Returns every cycle with no non-affine motion and no contact change within it.
    Point,
    /// Returns every cycle, but moves non-affinely (or changes contacts) within it.
    Loop,
    /// Does not return within the cycle cap: the stroboscopic displacement stays above tolerance.
    Irreversible,
}

impl ReversibilityClass {
    /// `"point"`, `"loop"` or `"irreversible"`.
    pub fn as_str(&self) -> &'static str {
        match self {
            Self::Point => "point",
            Self::Loop => "loop",
            Self::Irreversible => "irreversible",
        }
    }
}

/// The reversibility class with the quantities it was read from (all of the last cycle).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Reversibility {
    /// The class.
    pub class: ReversibilityClass,
    /// Stroboscopic mean displacement of the last cycle relative to `γ0` (units `D_S`).
    pub stroboscopic_displacement: f64,
    /// Non-affine excursion within the last cycle relative to `γ0` (units `D_S`).
    pub nonaffine_excursion: f64,
    /// Contact changes within the last cycle (most at any sample).
    pub contact_changes: u64,
    /// Growth of the stroboscopic MSD per cycle over the averaged cycles (units `D_S²`).
    pub msd_growth_per_cycle: f64,
}

/// The stress–strain (Lissajous) loop of the last cycle, at every `loop_stride`-th step.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct LissajousLoop {
    /// Time within the cycle, `t_k − cT` (units `t0`).
    pub time: Vec<f64>,
    /// `γ(t_k) = γ0 sin(ωt_k)`.
    pub strain: Vec<f64>,
    /// `σ(t_k)`.
    pub stress: Vec<f64>,
}

/// The result of oscillatory shear.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct OscillatoryResult {
    /// The parameters used.
    pub parameters: OscillatoryParameters,
    /// `Δt`.
    pub dt: f64,
    /// `G'` averaged over the last `averaged_cycles` cycles.
    pub storage_modulus: f64,
    /// `G''` averaged likewise.
    pub loss_modulus: f64,
    /// Standard deviation of `G'` over those cycles.
    pub storage_modulus_spread: f64,
    /// Standard deviation of `G''` over those cycles.
    pub loss_modulus_spread: f64,
    /// How many cycles were averaged.
    pub averaged_cycles: u64,
    /// `G_qs(γ0)` of the quasi-static protocol on the same packing, when asked for.
    pub quasi_static_modulus: Option<f64>,
    /// `ΔG' = G' − G_qs(γ0)`, when `G_qs` was computed.
    pub delta_storage_modulus: Option<f64>,
    /// Fundamental, 3rd and 5th harmonics of `σ`, coefficient-wise means over the averaged cycles.
    pub harmonics: [Harmonic; 3],
    /// `I3/I1` (0 when `I1 = 0`).
    pub third_harmonic_ratio: f64,
    /// `I5/I1` (0 when `I1 = 0`).
    pub fifth_harmonic_ratio: f64,
    /// Cycles run.
    pub cycles: u64,
    /// Whether `averaging_cycles` consecutive stationary cycles were reached within the cap.
    pub stationary: bool,
    /// Cycles before the averaged stationary window (`None` when not reached).
    pub transient_cycles: Option<u64>,
    /// The reversibility class and what it was read from.
    pub reversibility: Reversibility,
    /// Every cycle's record (the convergence record).
    pub records: Vec<CycleRecord>,
    /// The last cycle's `σ(t)`, `γ(t)`.
    pub last_cycle: LissajousLoop,
    /// The configuration after the last cycle.
    pub final_configuration: Configuration,
    /// Force evaluations of the integrator (the quasi-static reference not counted).
    pub force_evaluations: u64,
}

/// The quasi-static reference `G_qs(γ0)`: not asked for, running, or known.
#[derive(Clone, Debug, Serialize, Deserialize)]
enum Reference {
    Skipped,
    Running(Box<AqsState>),
    Known(f64),
}

/// Checkpointable state of oscillatory shear (destructured in full by its `finish`).
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct OscillatoryState {
    parameters: OscillatoryParameters,
    reference: Reference,
    configuration: Configuration,
    /// Euler steps done since the start.
    steps: u64,
    /// Fourier sums (orders 1, 3, 5) of `σ(t_k)` over the current cycle so far.
    sums: FourierSums,
    /// `σ(t_k)` of the current cycle at every `loop_stride`-th step.
    loop_stress: Vec<f64>,
    /// The same for the last complete cycle.
    last_loop_stress: Vec<f64>,
    /// Non-affine displacement `u_j = Σ F_j Δt` since the current cycle started.
    nonaffine: Vec<[f64; 2]>,
    /// Largest `⟨|u_j|⟩` sampled in the current cycle.
    cycle_excursion: f64,
    /// Most contact changes sampled in the current cycle.
    cycle_contact_changes: u64,
    /// Sorted contacts `(j, k)`, `j < k`, at the current cycle's start.
    start_contacts: Vec<(u32, u32)>,
    /// Positions at the current cycle's start (stroboscopic point).
    start_positions: Vec<[f64; 2]>,
    /// `R_j`: sum of stroboscopic displacements since the start.
    stroboscopic: Vec<[f64; 2]>,
    records: Vec<CycleRecord>,
    /// Consecutive stationary cycles at the end of `records`.
    stationary_run: u64,
    /// Force evaluations of the integrator so far (Euler: one per step and one per unit of
    /// work; RKC: see `crate::kernel::rkc`); the quasi-static reference is not counted.
    #[serde(default)]
    force_evaluations: u64,
    /// The RKC integrator's state, on the current cycle's start (`None` with Euler).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    rkc: Option<Box<RkcState>>,
    /// RKC with dense output: the ends of the accepted steps of the current cycle, as times
    /// since its start, and those of the cycle before, which this one follows
    /// ([`OscillatoryParameters::dense_output`]), with the index of the next to land on.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    step_ends: Vec<f64>,
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    followed_step_ends: Vec<f64>,
    #[serde(default)]
    followed_index: usize,
    #[serde(skip)]
    workspace: Option<Box<(Interaction, Overdamped)>>,
    #[serde(skip)]
    rkc_workspace: Option<Box<Rkc>>,
}

fn sorted_contacts(interaction: &mut Interaction, cfg: &Configuration) -> Vec<(u32, u32)> {
    let mut c: Vec<(u32, u32)> =
        interaction.contacts(cfg).into_iter().map(|(j, k)| (j.min(k) as u32, j.max(k) as u32)).collect();
    c.sort_unstable();
    c
}

/// Size of the symmetric difference of two sorted contact lists.
fn contact_changes(a: &[(u32, u32)], b: &[(u32, u32)]) -> u64 {
    let (mut i, mut j, mut n) = (0, 0, 0u64);
    while i < a.len() && j < b.len() {
        match a[i].cmp(&b[j]) {
            std::cmp::Ordering::Equal => {
                i += 1;
                j += 1;
            }
            std::cmp::Ordering::Less => {
                n += 1;
                i += 1;
            }
            std::cmp::Ordering::Greater => {
                n += 1;
                j += 1;
            }
        }
    }
    n + (a.len() - i) as u64 + (b.len() - j) as u64
}

fn mean_norm(v: &[[f64; 2]]) -> f64 {
    v.iter().map(|d| d[0].hypot(d[1])).sum::<f64>() / v.len().max(1) as f64
}

impl OscillatoryState {
    /// The state before the first cycle (and before the quasi-static reference, if asked for).
    pub fn new(parameters: OscillatoryParameters, packing: Configuration) -> Self {
        let reference = if parameters.quasi_static_reference {
            let aqs = AqsParameters {
                gamma_max: parameters.gamma,
                gamma_first: AqsParameters::default().gamma_first.min(0.1 * parameters.gamma),
                potential: parameters.potential,
                ..AqsParameters::default()
            };
            Reference::Running(Box::new(AqsState::new(aqs, packing.clone())))
        } else {
            Reference::Skipped
        };
        let mut interaction = Interaction::new(parameters.potential);
        let start_contacts = sorted_contacts(&mut interaction, &packing);
        let n = packing.len();
        Self {
            reference,
            steps: 0,
            sums: FourierSums::new(&ORDERS),
            loop_stress: Vec::new(),
            last_loop_stress: Vec::new(),
            nonaffine: vec![[0.0; 2]; n],
            cycle_excursion: 0.0,
            cycle_contact_changes: 0,
            start_contacts,
            start_positions: packing.positions.clone(),
            stroboscopic: vec![[0.0; 2]; n],
            records: Vec::new(),
            stationary_run: 0,
            force_evaluations: 0,
            rkc: parameters
                .tolerance()
                .map(|tol| Box::new(RkcState::new(packing.clone(), 0.0, 0.0, tol * parameters.gamma))),
            step_ends: Vec::new(),
            followed_step_ends: Vec::new(),
            followed_index: 0,
            configuration: packing,
            parameters,
            workspace: None,
            rkc_workspace: None,
        }
    }

    /// Phase `ω t_k` at the end of step `k` (`t_k = kΔt`, the integrator's time).
    fn phase(&self, k: u64) -> f64 {
        self.parameters.omega * (k as f64 * self.parameters.dt())
    }

    /// Analyses the cycle that just ended (the configuration is at its end).
    fn close_cycle(&mut self, interaction: &mut Interaction) -> CycleRecord {
        let p = self.parameters.clone();
        let cycle = self.records.len() as u64;
        let sums = std::mem::replace(&mut self.sums, FourierSums::new(&ORDERS));
        debug_assert_eq!(sums.samples(), p.steps_per_cycle);
        let h = sums.harmonics();
        let harmonics = [h[0], h[1], h[2]];
        let storage = harmonics[0].in_phase / p.gamma;
        let loss = harmonics[0].out_of_phase / p.gamma;
        let mean_stress = sums.mean();
        // stroboscopic displacement: minimum image between the two cycle ends
        let cell = self.configuration.cell;
        let mut sum = 0.0;
        for ((r, r0), big_r) in
            self.configuration.positions.iter().zip(&self.start_positions).zip(&mut self.stroboscopic)
        {
            let d = cell.separation(*r, *r0);
            sum += d[0].hypot(d[1]);
            big_r[0] += d[0];
            big_r[1] += d[1];
        }
        let n = self.configuration.len().max(1) as f64;
        let displacement = sum / n / p.gamma;
        let msd = self.stroboscopic.iter().map(|r| r[0] * r[0] + r[1] * r[1]).sum::<f64>() / n;
        let contacts = sorted_contacts(interaction, &self.configuration);
        let strobe_changes = contact_changes(&contacts, &self.start_contacts);
        let modulus_change = self.records.last().map(|prev| {
            let diff = (storage - prev.storage_modulus).abs().max((loss - prev.loss_modulus).abs());
            if diff == 0.0 {
                0.0
            } else {
                diff / storage.hypot(loss)
            }
        });
        let stationary =
            displacement <= p.displacement_tolerance && modulus_change.is_some_and(|c| c <= p.modulus_tolerance);
        let record = CycleRecord {
            cycle,
            storage_modulus: storage,
            loss_modulus: loss,
            harmonics,
            mean_stress,
            stroboscopic_displacement: displacement,
            stroboscopic_msd: msd,
            stroboscopic_contact_changes: strobe_changes,
            modulus_change,
            nonaffine_excursion: self.cycle_excursion / p.gamma,
            contact_changes: self.cycle_contact_changes,
            stationary,
        };
        self.records.push(record);
        self.stationary_run = if stationary { self.stationary_run + 1 } else { 0 };
        self.last_loop_stress = std::mem::take(&mut self.loop_stress);
        self.start_contacts = contacts;
        self.start_positions = self.configuration.positions.clone();
        for u in self.nonaffine.iter_mut() {
            *u = [0.0; 2];
        }
        self.cycle_excursion = 0.0;
        self.cycle_contact_changes = 0;
        record
    }

    fn finish(&self) -> OscillatoryResult {
        // exhaustive destructuring: a new state field cannot be forgotten here
        let Self {
            parameters: p,
            reference,
            configuration,
            steps: _,
            sums: _,
            loop_stress: _,
            last_loop_stress,
            nonaffine: _,
            cycle_excursion: _,
            cycle_contact_changes: _,
            start_contacts: _,
            start_positions: _,
            stroboscopic: _,
            records,
            stationary_run,
            force_evaluations,
            rkc: _,
            step_ends: _,
            followed_step_ends: _,
            followed_index: _,
            workspace: _,
            rkc_workspace: _,
        } = self;
        let cycles = records.len() as u64;
        let stationary = *stationary_run >= p.averaging_cycles;
        let k = p.averaging_cycles.min(cycles) as usize;
        let window = &records[records.len() - k..];
        let (storage, storage_spread) = mean_and_spread(&window.iter().map(|r| r.storage_modulus).collect::<Vec<_>>());
        let (loss, loss_spread) = mean_and_spread(&window.iter().map(|r| r.loss_modulus).collect::<Vec<_>>());
        let harmonics = [0, 1, 2].map(|i| {
            Harmonic::mean(&window.iter().map(|r| r.harmonics[i]).collect::<Vec<_>>()).expect("at least one cycle")
        });
        let i1 = harmonics[0].amplitude();
        let ratio = |h: &Harmonic| if i1 > 0.0 { h.amplitude() / i1 } else { 0.0 };
        let g_qs = match reference {
            Reference::Known(g) => Some(*g),
            _ => None,
        };
        let last = *records.last().expect("at least one cycle");
        let first_in_window = window.first().expect("non-empty window");
        let msd_growth = if k > 1 {
            (last.stroboscopic_msd - first_in_window.stroboscopic_msd) / (k - 1) as f64
        } else {
            last.stroboscopic_msd
        };
        let class = if last.stroboscopic_displacement > p.displacement_tolerance {
            ReversibilityClass::Irreversible
        } else if last.nonaffine_excursion <= p.point_tolerance && last.contact_changes == 0 {
            ReversibilityClass::Point
        } else {
            ReversibilityClass::Loop
        };
        let (m, dt, stride) = (p.steps_per_cycle, p.dt(), p.loop_stride());
        let c = cycles - 1;
        let steps: Vec<u64> = (1..=m / stride).map(|i| c * m + i * stride).collect();
        let time = steps.iter().map(|&k| k as f64 * dt - c as f64 * p.period()).collect();
        let strain = steps.iter().map(|&k| p.gamma * self.phase(k).sin()).collect();
        OscillatoryResult {
            parameters: p.clone(),
            dt,
            storage_modulus: storage,
            loss_modulus: loss,
            storage_modulus_spread: storage_spread,
            loss_modulus_spread: loss_spread,
            averaged_cycles: k as u64,
            quasi_static_modulus: g_qs,
            delta_storage_modulus: g_qs.map(|g| storage - g),
            third_harmonic_ratio: ratio(&harmonics[1]),
            fifth_harmonic_ratio: ratio(&harmonics[2]),
            harmonics,
            cycles,
            stationary,
            transient_cycles: stationary.then(|| cycles - p.averaging_cycles),
            reversibility: Reversibility {
                class,
                stroboscopic_displacement: last.stroboscopic_displacement,
                nonaffine_excursion: last.nonaffine_excursion,
                contact_changes: last.contact_changes,
                msd_growth_per_cycle: msd_growth,
            },
            records: records.clone(),
            last_cycle: LissajousLoop { time, strain, stress: last_loop_stress.clone() },
            final_configuration: configuration.clone(),
            force_evaluations: *force_evaluations,
        }
    }

    /// Cycles completed so far.
    pub fn cycles(&self) -> u64 {
        self.records.len() as u64
    }
}

impl OscillatoryState {
    /// One unit of work on the RKC integrator, each step followed by the nodes `t_k = kT/M` it
    /// passed. Dense output ([`OscillatoryParameters::dense_output`]): in the first cycle the
    /// controller's steps toward the cycle's end, later the step ends of the cycle before
    /// (landed on, a failed step split by the controller); the nodes inside a step are read off
    /// by [`Rkc::evaluate_within_step`], a node a step ended on exactly is its end. Without:
    /// steps toward the next node, several between two nodes when the error asks for it. The
    /// unit ends after the first step that passed a node once the force evaluations reach
    /// `steps_per_advance`, and at the cycle's end (always landed on). The moduli, the loop and
    /// the samples of the excursion and the contacts are taken at the nodes as the Euler run
    /// takes them at its steps; the non-affine displacement is `A(Δγ) u`, the integrated
    /// displacement since the cycle start carried by the shear. At the cycle's end the
    /// configuration becomes the next cycle's reference.
    fn advance_rkc(&mut self) -> Result<Advance<OscillatoryResult>, ProtocolError> {
        let p = self.parameters.clone();
        let (m, dt, q, stride) = (p.steps_per_cycle, p.dt(), p.samples_per_cycle, p.loop_stride());
        let history = p.history();
        let mut ws =
            self.workspace.take().unwrap_or_else(|| Box::new((Interaction::new(p.potential), Overdamped::new())));
        let mut rkc = self.rkc_workspace.take().unwrap_or_default();
        let (interaction, _) = &mut *ws;
        let mut state = self.rkc.take().expect("an RKC run");
        // fresh list and forces at every unit of work: resumed runs stay bitwise identical
        interaction.reset();
        let before = state.force_evaluations;
        rkc.begin(interaction, &mut state, &history);
        let cycle = self.records.len() as u64;
        let cycle_end = (cycle + 1) * m;
        let budget = state.force_evaluations.saturating_add(p.steps_per_advance);
        let (cycle_start, cycle_end_time) = ((cycle * m) as f64 * dt, cycle_end as f64 * dt);
        let mut result = Ok(());
        while self.steps < cycle_end {
            let step = if !p.dense_output {
                rkc.step_toward(interaction, &mut state, &history, (self.steps + 1) as f64 * dt)
            } else if let Some(&end) = self.followed_step_ends.get(self.followed_index) {
                let last = self.followed_index + 1 >= self.followed_step_ends.len();
                let target = if last { cycle_end_time } else { (cycle_start + end).min(cycle_end_time) };
                let step = rkc.step_to(interaction, &mut state, &history, target);
                if state.time >= target {
                    self.followed_index += 1;
                }
                step
            } else {
                rkc.step_toward(interaction, &mut state, &history, cycle_end_time)
            };
            if let Err(source) = step {
                result = Err(ProtocolError::Kernel { stage: "oscillatory: RKC integration".into(), source });
                break;
            }
            if p.dense_output {
                self.step_ends.push(state.time - cycle_start);
            }
            let mut passed = false;
            while self.steps < cycle_end && (self.steps + 1) as f64 * dt <= state.time {
                let node = (self.steps + 1) as f64 * dt;
                let landed = node == state.time;
                let ev = if landed {
                    rkc.evaluation()
                } else {
                    rkc.evaluate_within_step(interaction, &mut state, &history, node).expect("a node inside the step")
                };
                passed = true;
                self.steps += 1;
                let theta = self.phase(self.steps);
                self.sums.add(ev.shear_stress, theta);
                let local = self.steps - cycle * m;
                if local.is_multiple_of(stride) {
                    self.loop_stress.push(ev.shear_stress);
                }
                if (local * q) / m > ((local - 1) * q) / m {
                    let (u, cfg) = if landed {
                        (&state.displacement[..], rkc.configuration())
                    } else {
                        (rkc.dense_displacement(), rkc.dense_configuration())
                    };
                    let dgamma = history.strain(node) - state.reference_strain;
                    let excursion =
                        u.iter().map(|u| (u[0] + dgamma * u[1]).hypot(u[1])).sum::<f64>() / u.len().max(1) as f64;
                    self.cycle_excursion = self.cycle_excursion.max(excursion);
                    let contacts = sorted_contacts(interaction, cfg);
                    self.cycle_contact_changes =
                        self.cycle_contact_changes.max(contact_changes(&contacts, &self.start_contacts));
                }
            }
            if passed && state.force_evaluations >= budget {
                break;
            }
        }
        self.force_evaluations += state.force_evaluations - before;
        self.configuration.clone_from(rkc.configuration());
        let mut done = false;
        if result.is_ok() && self.steps == cycle_end {
            self.close_cycle(interaction);
            rkc.rebase(&mut state, &history);
            self.followed_step_ends = std::mem::take(&mut self.step_ends);
            self.followed_index = 0;
            done = self.stationary_run >= p.averaging_cycles || self.cycles() >= p.max_cycles;
        }
        self.rkc = Some(state);
        self.workspace = Some(ws);
        self.rkc_workspace = Some(rkc);
        result?;
        Ok(if done { Advance::Done(self.finish()) } else { Advance::Continue })
    }
}

impl StateMachine for OscillatoryState {
    type Output = OscillatoryResult;
    const NAME: &'static str = <Oscillatory as Protocol>::NAME;

    fn advance(&mut self) -> Result<Advance<OscillatoryResult>, ProtocolError> {
        // the quasi-static reference first, one minimisation per unit of work
        if let Reference::Running(aqs) = &mut self.reference {
            if let Advance::Done(r) = aqs.advance()? {
                let g = r.points.last().map(|q| q.modulus).unwrap_or(f64::NAN);
                self.reference = Reference::Known(g);
            }
            return Ok(Advance::Continue);
        }
        if self.rkc.is_some() {
            return self.advance_rkc();
        }
        let p = self.parameters.clone();
        let (m, dt, q, stride) = (p.steps_per_cycle, p.dt(), p.samples_per_cycle, p.loop_stride());
        let history = p.history();
        let mut ws =
            self.workspace.take().unwrap_or_else(|| Box::new((Interaction::new(p.potential), Overdamped::new())));
        let (interaction, integrator) = &mut *ws;
        // fresh list and forces at every unit of work: resumed runs stay bitwise identical
        interaction.reset();
        integrator.evaluate(interaction, &self.configuration);
        self.force_evaluations += 1;
        let cycle = self.records.len() as u64;
        let cycle_end = (cycle + 1) * m;
        let end = (self.steps + p.steps_per_advance).min(cycle_end);
        while self.steps < end {
            for (u, f) in self.nonaffine.iter_mut().zip(integrator.forces()) {
                u[0] += f[0] * dt;
                u[1] += f[1] * dt;
            }
            let t = self.steps as f64 * dt;
            let ev = integrator.step(interaction, &mut self.configuration, &history, t, dt);
            self.steps += 1;
            self.force_evaluations += 1;
            let theta = self.phase(self.steps);
            self.sums.add(ev.shear_stress, theta);
            let local = self.steps - cycle * m;
            if local.is_multiple_of(stride) {
                self.loop_stress.push(ev.shear_stress);
            }
            // samples at the first step at or past each i·M/Q, i = 1 … Q (the last at M)
            if (local * q) / m > ((local - 1) * q) / m {
                self.cycle_excursion = self.cycle_excursion.max(mean_norm(&self.nonaffine));
                let contacts = sorted_contacts(interaction, &self.configuration);
                self.cycle_contact_changes =
                    self.cycle_contact_changes.max(contact_changes(&contacts, &self.start_contacts));
            }
        }
        let mut done = false;
        if self.steps == cycle_end {
            self.close_cycle(interaction);
            done = self.stationary_run >= p.averaging_cycles || self.cycles() >= p.max_cycles;
        }
        self.workspace = Some(ws);
        Ok(if done { Advance::Done(self.finish()) } else { Advance::Continue })
    }

    fn progress(&self) -> (u64, u64) {
        (self.records.len() as u64, self.parameters.max_cycles)
    }

    fn describe(&self) -> String {
        match (&self.reference, self.records.last()) {
            (Reference::Running(_), _) => "quasi-static reference".to_string(),
            (_, Some(r)) => format!(
                "cycle {} G'={:.4e} G''={:.4e} d={:.1e} dG={:.1e}",
                r.cycle,
                r.storage_modulus,
                r.loss_modulus,
                r.stroboscopic_displacement,
                r.modulus_change.unwrap_or(f64::NAN)
            ),
            _ => "first cycle".to_string(),
        }
    }
}

/// Oscillatory shear of a packing to the stationary state: the protocol's entry function.
pub fn oscillatory_shear(
    parameters: OscillatoryParameters,
    packing: Configuration,
) -> Result<OscillatoryResult, ProtocolError> {
    parameters.validate()?;
    super::run(OscillatoryState::new(parameters, packing), &mut super::NoProgress)
}

/// Names in the `oscillatory` result file (`crate::io::records`) and of its scalar results.
pub mod names {
    /// Series: time within the last cycle.
    pub const LAST_CYCLE_TIME: &str = "last_cycle_time";
    /// Series: strain `γ(t)` over the last cycle.
    pub const LAST_CYCLE_STRAIN: &str = "last_cycle_strain";
    /// Series: stress `σ(t)` over the last cycle.
    pub const LAST_CYCLE_STRESS: &str = "last_cycle_stress";
    /// Series: cycle number.
    pub const CYCLE: &str = "cycle";
    /// Series: `G'` of each cycle.
    pub const CYCLE_STORAGE_MODULUS: &str = "cycle_storage_modulus";
    /// Series: `G''` of each cycle.
    pub const CYCLE_LOSS_MODULUS: &str = "cycle_loss_modulus";
    /// Series: amplitude of the 3rd harmonic of σ(t) in each cycle.
    pub const CYCLE_THIRD_HARMONIC: &str = "cycle_third_harmonic";
    /// Series: amplitude of the 5th harmonic of σ(t) in each cycle.
    pub const CYCLE_FIFTH_HARMONIC: &str = "cycle_fifth_harmonic";
    /// Series: mean shear stress σ_0 over each cycle.
    pub const CYCLE_MEAN_STRESS: &str = "cycle_mean_stress";
    /// Series: stroboscopic mean displacement d_c over each cycle, relative to γ0.
    pub const CYCLE_STROBOSCOPIC_DISPLACEMENT: &str = "cycle_stroboscopic_displacement";
    /// Series: stroboscopic mean-square displacement since the start.
    pub const CYCLE_STROBOSCOPIC_MSD: &str = "cycle_stroboscopic_msd";
    /// Series: contacts made or broken between the two ends of each cycle.
    pub const CYCLE_STROBOSCOPIC_CONTACT_CHANGES: &str = "cycle_stroboscopic_contact_changes";
    /// Series: max(|ΔG′|, |ΔG″|)/|G*| against the previous cycle (NaN for the first).
    pub const CYCLE_MODULUS_CHANGE: &str = "cycle_modulus_change";
    /// Series: largest mean non-affine displacement within each cycle, relative to γ0.
    pub const CYCLE_NONAFFINE_EXCURSION: &str = "cycle_nonaffine_excursion";
    /// Series: most contacts changed relative to the cycle's start within each cycle.
    pub const CYCLE_CONTACT_CHANGES: &str = "cycle_contact_changes";
    /// Series: 1 where the cycle met both stationarity tolerances, else 0.
    pub const CYCLE_STATIONARY: &str = "cycle_stationary";
    /// Scalar and attribute: `G'(ω, γ)` in the stationary state (eqn 5).
    pub const STORAGE_MODULUS: &str = "storage_modulus";
    /// Scalar and attribute: `G''(ω, γ)` (eqn 5).
    pub const LOSS_MODULUS: &str = "loss_modulus";
    /// Scalar: 1 when the run reached the stationary state.
    pub const STATIONARY: &str = "stationary";
    /// Scalar: cycles run.
    pub const CYCLES: &str = "cycles";
    /// Scalar: third-harmonic ratio `I3/I1`.
    pub const I3_OVER_I1: &str = "i3_over_i1";
    /// Scalar: `ΔG' = G' − G_qs(γ)` (with the quasi-static reference).
    pub const DELTA_STORAGE_MODULUS: &str = "delta_storage_modulus";
    /// Scalar and integer attribute: force evaluations of the integrator.
    pub const FORCE_EVALUATIONS: &str = "force_evaluations";
}

/// Cycles an oscillatory run typically takes to its stationary state (bounded by the cap):
/// 26–45 measured at N = 64, 128, ω = 0.1, 1, γ0 = 1e-4 (docs/engine.md); the cost model's
/// bound on a job's run ([`super::Cost::work`]).
pub const TYPICAL_CYCLES: f64 = 35.0;

/// RKC force evaluations per node of a cycle in units of the stages the published rule gives a
/// node spacing `h = T/M`, `s = 1 + ⌊√(1 + 1.54 h ρ)⌋`, when every node is a landing point
/// (`dense_output = false`): 1 when no step is rejected and none is split.
pub const RKC_EVALUATIONS_PER_NODE: f64 = 1.0;

/// Steps per cycle of an RKC run with dense output at the default tolerance: 141 and 169
/// measured at N = 256, δφ = 1e-3, γ0 = 1e-4, ω = 1e-2 and 1e-3 (docs/benchmarks.md). An
/// error-controlled second-order step on a response `∝ γ0 sin ωt` at a tolerance `tol · γ0` is
/// `h ∝ tol^{1/3}/ω`, so the steps per cycle do not depend on `ω` or `γ0`; they scale as
/// `tol^{−1/3}` (more where contact changes inside a cycle make the controller split steps).
pub const RKC_STEPS_PER_CYCLE: f64 = 150.0;

/// The force evaluations an oscillatory job is expected to need: `M · min(cycles_max, C)` Euler
/// steps (`C` = [`TYPICAL_CYCLES`]). With RKC and dense output, per cycle the `M` node
/// evaluations and `K` steps of `√(1.54 (T/K) ρ)` stages (`ρ ≈ 8` the contact Gershgorin
/// bound), `K` = [`RKC_STEPS_PER_CYCLE`] scaled by `(tol/10⁻³)^{−1/3}`; with every node landed
/// on, `M` nodes of `1 + ⌊√(1 + 1.54 h ρ)⌋` stages each (`h = T/M`), times
/// [`RKC_EVALUATIONS_PER_NODE`].
pub fn predicted_evaluations(p: &OscillatoryParameters) -> f64 {
    let cycles = (p.max_cycles as f64).min(TYPICAL_CYCLES.max(p.averaging_cycles as f64 + 1.0));
    let rho = 8.0;
    let nodes = p.steps_per_cycle as f64;
    let per_cycle = match p.integrator {
        Integrator::Euler => nodes,
        Integrator::Rkc if p.dense_output => {
            let tolerance = p.tolerance().unwrap_or(DEFAULT_TOLERANCE);
            let steps = RKC_STEPS_PER_CYCLE * (tolerance / 1e-3).powf(-1.0 / 3.0);
            nodes + (1.54 * p.period() / steps * rho).sqrt().max(2.0) * steps
        }
        Integrator::Rkc => {
            let h = p.period() / nodes;
            let stages = 1.0 + (1.0 + 1.54 * h * rho).sqrt().floor();
            RKC_EVALUATIONS_PER_NODE * stages * nodes
        }
    };
    per_cycle * cycles
}

/// What a campaign's `[oscillatory]` table sets for all its jobs: the parameters but the
/// amplitude and frequency, and the largest Euler step `dt` (each job gets
/// [`steps_per_cycle_for`]`(ω, dt)` steps per cycle).
#[derive(Clone, Debug, PartialEq)]
pub struct OscillatoryTemplate {
    /// Parameters with amplitude, frequency and steps per cycle set per job.
    pub parameters: OscillatoryParameters,
    /// Largest Euler step.
    pub dt: f64,
}

/// `[oscillatory]` of a campaign file: the `δφ`, `ω` and `γ0` grids of `γ(t) = γ0 sin(ωt)`
/// (section III), the largest Euler step and overrides of [`OscillatoryParameters::new`].
#[derive(Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct OscillatoryTable {
    pub dphi: Grid,
    pub omega: Grid,
    pub gamma: Grid,
    pub dt: Option<f64>,
    pub max_cycles: Option<i64>,
    pub displacement_tolerance: Option<f64>,
    pub modulus_tolerance: Option<f64>,
    /// `"euler"` (default) or `"rkc"`.
    pub integrator: Option<Integrator>,
    /// RKC tolerance relative to `γ0` (default [`DEFAULT_TOLERANCE`]).
    pub tolerance: Option<f64>,
}

/// Oscillatory shear as a [`Protocol`]: from a packing to `G'(ω, γ)`, `G''(ω, γ)`.
pub struct Oscillatory;

impl Protocol for Oscillatory {
    const NAME: &'static str = "oscillatory";
    const REVISION: u32 = 1;
    const INPUT: Option<&'static str> = Some(super::prepare::Packing::NAME);
    const SUMMARY: &'static str = "oscillatory shear G'(ω, γ), G''(ω, γ) in the stationary state";
    const SERIES: &'static [Series] = &[
        Series::axis(names::LAST_CYCLE_TIME, "time within the last cycle", "t0"),
        Series::on(
            names::LAST_CYCLE_TIME,
            names::LAST_CYCLE_STRAIN,
            "strain γ(t) = γ0 sin(ωt) over the last cycle",
            "1",
        ),
        Series::on(names::LAST_CYCLE_TIME, names::LAST_CYCLE_STRESS, "shear stress σ(t) over the last cycle", "ε/D_S²"),
        Series::axis(names::CYCLE, "cycle number", "1"),
        Series::on(names::CYCLE, names::CYCLE_STORAGE_MODULUS, "storage modulus G′ of each cycle (eqn 6)", "ε/D_S²"),
        Series::on(names::CYCLE, names::CYCLE_LOSS_MODULUS, "loss modulus G″ of each cycle (eqn 6)", "ε/D_S²"),
        Series::on(
            names::CYCLE,
            names::CYCLE_THIRD_HARMONIC,
            "amplitude of the 3rd harmonic of σ(t) in each cycle",
            "ε/D_S²",
        ),
        Series::on(
            names::CYCLE,
            names::CYCLE_FIFTH_HARMONIC,
            "amplitude of the 5th harmonic of σ(t) in each cycle",
            "ε/D_S²",
        ),
        Series::on(names::CYCLE, names::CYCLE_MEAN_STRESS, "mean shear stress σ_0 over each cycle", "ε/D_S²"),
        Series::on(
            names::CYCLE,
            names::CYCLE_STROBOSCOPIC_DISPLACEMENT,
            "stroboscopic mean displacement d_c over each cycle, relative to γ0",
            "D_S",
        ),
        Series::on(
            names::CYCLE,
            names::CYCLE_STROBOSCOPIC_MSD,
            "stroboscopic mean-square displacement since the start",
            "D_S²",
        ),
        Series::on(
            names::CYCLE,
            names::CYCLE_STROBOSCOPIC_CONTACT_CHANGES,
            "contacts made or broken between the two ends of each cycle",
            "1",
        ),
        Series::on(
            names::CYCLE,
            names::CYCLE_MODULUS_CHANGE,
            "max(|ΔG′|, |ΔG″|)/|G*| against the previous cycle (NaN for the first)",
            "1",
        ),
        Series::on(
            names::CYCLE,
            names::CYCLE_NONAFFINE_EXCURSION,
            "largest mean non-affine displacement within each cycle, relative to γ0",
            "D_S",
        ),
        Series::on(
            names::CYCLE,
            names::CYCLE_CONTACT_CHANGES,
            "most contacts changed relative to the cycle's start within each cycle",
            "1",
        ),
        Series::on(
            names::CYCLE,
            names::CYCLE_STATIONARY,
            "1 where the cycle met both stationarity tolerances, else 0",
            "1",
        ),
    ];
    const SCALARS: &'static [&'static str] = &[
        names::STORAGE_MODULUS,
        names::LOSS_MODULUS,
        names::STATIONARY,
        names::CYCLES,
        names::I3_OVER_I1,
        names::DELTA_STORAGE_MODULUS,
        names::FORCE_EVALUATIONS,
    ];
    type Parameters = OscillatoryParameters;
    type Input = Configuration;
    type Machine = OscillatoryState;

    fn start(parameters: OscillatoryParameters, packing: Configuration) -> OscillatoryState {
        OscillatoryState::new(parameters, packing)
    }

    fn scalars(r: &OscillatoryResult) -> Vec<(&'static str, f64)> {
        let mut scalars = vec![
            (names::STORAGE_MODULUS, r.storage_modulus),
            (names::LOSS_MODULUS, r.loss_modulus),
            (names::STATIONARY, if r.stationary { 1.0 } else { 0.0 }),
            (names::CYCLES, r.cycles as f64),
            (names::I3_OVER_I1, r.third_harmonic_ratio),
        ];
        scalars.extend(r.delta_storage_modulus.map(|d| (names::DELTA_STORAGE_MODULUS, d)));
        scalars.push((names::FORCE_EVALUATIONS, r.force_evaluations as f64));
        scalars
    }
}

impl CampaignRole for Oscillatory {
    const DEFAULTS: &'static str = "0.1, 100, 1e-4, 1e-4 (`OscillatoryParameters::new`); `\"euler\"` (or `\"rkc\"`: 256 nodes per cycle read off by dense output, `dt` unused), `tolerance` 1e-3 (RKC only, relative to `γ0`)";
    const AXES: Axes = Axes::OFFSET_FREQUENCY_STRAIN;
    type Template = OscillatoryTemplate;

    fn at(t: &OscillatoryTemplate, point: GridPoint, _: u64) -> OscillatoryParameters {
        let omega = point.omega.unwrap_or(t.parameters.omega);
        OscillatoryParameters {
            gamma: point.gamma.unwrap_or(t.parameters.gamma),
            omega,
            steps_per_cycle: match t.parameters.integrator {
                Integrator::Euler => steps_per_cycle_for(omega, t.dt),
                Integrator::Rkc => t.parameters.steps_per_cycle,
            },
            ..t.parameters.clone()
        }
    }

    type Table = OscillatoryTable;

    /// The parameters' amplitude and frequency are placeholders (each job sets its own).
    fn template(t: &OscillatoryTable, training: &PrepareParameters) -> Result<OscillatoryTemplate, ParameterError> {
        let dt = t.dt.unwrap_or(DEFAULT_DT);
        TIME_STEP.check("dt", dt)?;
        let d = OscillatoryParameters::new(1.0, 1.0);
        let parameters = OscillatoryParameters {
            max_cycles: t.max_cycles.map_or(d.max_cycles, saturating_u64),
            displacement_tolerance: t.displacement_tolerance.unwrap_or(d.displacement_tolerance),
            modulus_tolerance: t.modulus_tolerance.unwrap_or(d.modulus_tolerance),
            potential: SoftSpherePotential { alpha: training.potential.alpha, ..SoftSpherePotential::default() },
            ..d
        };
        let parameters = match t.integrator.unwrap_or_default() {
            Integrator::Rkc => parameters.with_rkc(t.tolerance),
            Integrator::Euler => {
                if let Some(tol) = t.tolerance {
                    return Err(ParameterError::rule("tolerance", number(tol), "only with integrator = \"rkc\""));
                }
                parameters
            }
        };
        Ok(OscillatoryTemplate { parameters, dt })
    }

    fn grids(t: &OscillatoryTable) -> Vec<TableGrid<'_>> {
        vec![
            TableGrid { axis: Axis::Offset, grid: &t.dphi, range: OFFSET },
            TableGrid { axis: Axis::Frequency, grid: &t.omega, range: ANGULAR_FREQUENCY },
            TableGrid { axis: Axis::Strain, grid: &t.gamma, range: AMPLITUDE },
        ]
    }

    fn written_integers(t: &OscillatoryTable) -> Vec<(&'static str, Option<i64>)> {
        vec![("max_cycles", t.max_cycles)]
    }
}

impl Cost for Oscillatory {
    /// `N ·` [`predicted_evaluations`] (`M` steps or nodes per cycle, `C` =
    /// [`TYPICAL_CYCLES`] cycles to the stationary state), plus the quasi-static reference's
    /// FIRE work in force-evaluation units when it is on.
    fn work(p: &OscillatoryParameters, n: usize, point: GridPoint) -> f64 {
        let mut w = n.max(1) as f64 * predicted_evaluations(p);
        if p.quasi_static_reference {
            let aqs = AqsParameters { gamma_max: p.gamma, ..Default::default() };
            w += Aqs::work(&aqs, n, point) * Aqs::SECONDS_PER_WORK / Self::SECONDS_PER_WORK;
        }
        w
    }

    const SECONDS_PER_WORK: f64 = 3.0e-8;

    fn strain(p: &OscillatoryParameters) -> Option<f64> {
        Some(p.gamma)
    }

    fn integrator(p: &OscillatoryParameters) -> Integrator {
        p.integrator
    }

    fn predicted_evaluations(p: &OscillatoryParameters, _: GridPoint) -> Option<f64> {
        Some(predicted_evaluations(p))
    }
}

impl Example for Oscillatory {
    fn example(_: &Configuration) -> OscillatoryParameters {
        OscillatoryParameters { max_cycles: 4, ..OscillatoryParameters::new(1e-4, 0.5) }
    }

    fn out_of_range(example: OscillatoryParameters) -> (OscillatoryParameters, &'static str) {
        (OscillatoryParameters::new(example.gamma, 500.0), "angular_frequency")
    }

    fn campaign_job(example: &OscillatoryParameters) -> (OscillatoryTemplate, GridPoint, u64) {
        let parameters =
            OscillatoryParameters { max_cycles: example.max_cycles, ..OscillatoryParameters::new(1.0, 1.0) };
        let point = GridPoint::default()
            .with(Axis::Offset, Some(1e-2))
            .with(Axis::Strain, Some(example.gamma))
            .with(Axis::Frequency, Some(example.omega));
        (OscillatoryTemplate { parameters, dt: DEFAULT_DT }, point, 7)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn contact_changes_count_the_symmetric_difference() {
        let a = [(0, 1), (0, 2), (3, 4)];
        let b = [(0, 2), (1, 5), (3, 4), (6, 7)];
        assert_eq!(contact_changes(&a, &b), 3);
        assert_eq!(contact_changes(&a, &a), 0);
        assert_eq!(contact_changes(&[], &b), 4);
    }

    #[test]
    fn default_steps_per_cycle_keep_dt_at_most_the_default_and_at_least_512_steps() {
        for &w in &[1e-4, 1e-2, 0.1, 1.0, 10.0] {
            let p = OscillatoryParameters::new(1e-3, w);
            assert!(p.dt() <= DEFAULT_DT * (1.0 + 1e-12), "omega {w}: dt {}", p.dt());
            assert!(p.steps_per_cycle >= MIN_STEPS_PER_CYCLE);
            p.validate().unwrap();
        }
        let mut p = OscillatoryParameters::new(1e-3, 0.1);
        p.steps_per_cycle = 100; // dt = 0.63 (validate is also called on hand-set parameters)
        let e = p.validate().unwrap_err().to_string();
        assert!(e.starts_with("dt = ") && e.contains("0.2"), "{e}");
    }
}
