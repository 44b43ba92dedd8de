//! Step-strain relaxation `G(t)`, `E(t)`, `F(t)`, `δr(t)` (paper, section IV, eqns 7–9).
//!
//! At `t = 0` particles and box are sheared affinely, `x → x + γ y`; then `ζ ṙ = F` is
//! integrated by explicit Euler at fixed `Δt` and fixed strain until mean `|F| < 1e-14` or
//! `t_max`. Observables on a log-spaced grid of step numbers (≥ 20 per decade from the first
//! step), plus `t = 0⁺` and the final state:
//! - `G(t) = σ(t)/γ`;
//! - `E(t) = E/N − E_{γ=0}` (energy per particle relative to the packing before the step);
//! - `F(t) = (1/N) Σ|F_j|`;
//! - `δr(t) = (1/N) Σ |r_j(t) − r_j(0⁺)|`, unwrapped displacements accumulated as `Σ F Δt`.
//!
//! `ΔO(t) = O(t) − O(∞)` with `O(∞)` the final state, and `f_O(t) = ΔO(t)/ΔO(0)` (eqn 8).
//!
//! Floating-point floor: an Euler move `F Δt` smaller than half an ulp of a position (≈ 1e-15
//! for `L ≈ 10`, so `F ≈ 1e-14` at `Δt = 0.1`) no longer changes it, and mean `|F| < 1e-14`
//! can become unreachable by the dynamics alone (it stalls at `N = 1156`). The stall rule looks
//! at that floor itself, not at how fast `F` decays (a slow decay is physics: `F ∝ t^{−3/4}`
//! until `t ≈ 1/λ_min`, and a tiny `γ` starts below any fixed force threshold): at each
//! recorded time the Euler move actually realised by the positions, `Σ_j |r_j(t+Δt) − r_j(t)|`,
//! is compared with the move commanded, `Σ_j |F_j| Δt`. The run is stalled when rounding has
//! eaten more than half of the commanded move (`realised < stall_realised_fraction ·
//! commanded`) while `F < stall_force`; only then does the dynamics no longer move the system,
//! so the rule cannot cut a relaxation that is still progressing, however slowly. The terminal
//! state `O(∞)` is then completed by FIRE at fixed strain (inertia carries it below the floor);
//! `terminal_by_minimization` records this.
//! A run that reaches `t_max` first is completed the same way: the recorded curve ends at
//! `t_max` and `O(∞)` is the minimum FIRE reaches from there (the slowest mode, `λ_min ≈ 1e-5`
//! at N = 256 and δφ = 1e-4, needs `t ≈ 10⁶–10⁷` of Euler dynamics to reach mean |F| < 1e-14).
//! The post-step and relaxed configurations are kept (the mode analysis needs both).
//!
//! With `integrator = rkc` the relaxation is integrated by [`crate::kernel::rkc`] instead: the
//! displacements from `r(0⁺)`, error-controlled steps landing on the same recorded times
//! (`Δt·⌈10^{i/ppd}⌉`, so `Δt` only sets the grid), until mean `|F|` < tolerance or `t_max`
//! (then FIRE, as above); no stall rule is needed, the displacements do not round at the ulp
//! of the box. [`StepResult::force_evaluations`] counts the work of either integrator.
//!
//! Default `Δt = 0.05 t0`. Euler's error is first order: measured at N = 128 (δφ = 1e-3 and
//! 1e-2, γ = 1e-6), the largest relative difference of `G(t)` for `t ≥ 0.2` is 1.0–1.2 %
//! between `Δt = 0.2` and `0.1`, 0.45–0.56 % between `0.1` and `0.05`; so `0.05` against
//! `0.025` agrees within ≈ 0.3 % (tested: within 0.5 %).

use super::parameters::{number, Count, Integrator, ParameterError, Parameters, Range, INTEGRATOR_TOLERANCE};
use super::prepare::MEAN_FORCE_TOLERANCE;
use super::prepare::{PrepareParameters, OFFSET};
use super::table::{saturating_u32, saturating_u64, Axis, Grid, TableGrid};
use super::{Advance, Axes, CampaignRole, Cost, Example, GridPoint, Protocol, ProtocolError, Series, StateMachine};
use crate::kernel::interaction::force_norms;
use crate::kernel::overdamped::{FixedStrain, Overdamped};
use crate::kernel::rkc::{Rkc, RkcState};
use crate::kernel::ForceField;
use crate::kernel::{Configuration, Fire, FireParameters, Interaction, SoftSpherePotential};
use crate::numerics::fits::{fit_power_law, fit_settled, PowerLawFit, WindowRule};
use crate::numerics::fourier::complex_modulus;
use serde::{Deserialize, Serialize};

/// Parameters of step-strain relaxation.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct StepParameters {
    /// Step strain `γ` (the grid's `gamma`; any sign, `|γ| ≤ 10`). Serialized `strain`, the
    /// name in job keys and result files.
    #[serde(rename = "strain", alias = "gamma")]
    pub gamma: f64,
    /// Euler time step `Δt` (units `t0`).
    pub dt: f64,
    /// Longest time simulated (units `t0`).
    pub t_max: f64,
    /// Stop when the mean `|F|` is below this, 1e-14.
    pub mean_force_tolerance: f64,
    /// Recorded points per decade of time, ≥ 20.
    pub points_per_decade: u32,
    /// Euler steps per unit of work (checkpoint granularity); with RKC, force evaluations
    /// (the unit ends at the first recorded time past them).
    pub steps_per_advance: u64,
    /// Below this mean `|F|` a run whose Euler moves are eaten by rounding is stalled (module
    /// docs), 1e-11.
    pub stall_force: f64,
    /// Pair potential.
    pub potential: SoftSpherePotential,
    /// The integrator ([`Integrator`]); Euler, the default, is left out of the canonical
    /// parameters (job keys without it are unchanged).
    #[serde(default, skip_serializing_if = "Integrator::is_euler")]
    pub integrator: Integrator,
    /// RKC: the RMS local error per step relative to `|γ|` ([`DEFAULT_TOLERANCE`] when unset);
    /// Euler has none.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub tolerance: Option<f64>,
}

/// The RKC tolerance of a step strain when none is given: the RMS local error per step
/// relative to `|γ|`. At N = 64 (`tests/integrator.rs`): `G(t)` within 1e-4 of the
/// Richardson-extrapolated Euler reference at every sample to `t = 1e3` (9e-6 at `γ = 1e-6`).
pub const DEFAULT_TOLERANCE: f64 = 1e-5;

impl StepParameters {
    /// The defaults for a step of size `strain`.
    pub fn new(strain: f64) -> Self {
        Self {
            gamma: strain,
            dt: 0.05,
            t_max: 1e7,
            mean_force_tolerance: 1e-14,
            points_per_decade: 20,
            steps_per_advance: 50_000,
            stall_force: 1e-11,
            potential: SoftSpherePotential::default(),
            integrator: Integrator::Euler,
            tolerance: None,
        }
    }

    /// The same parameters on the RKC integrator at `tolerance` (the default when `None`).
    pub fn with_rkc(self, tolerance: Option<f64>) -> Self {
        Self { integrator: Integrator::Rkc, tolerance: Some(tolerance.unwrap_or(DEFAULT_TOLERANCE)), ..self }
    }

    /// The tolerance in use: the set one for RKC, `None` for Euler.
    pub fn tolerance(&self) -> Option<f64> {
        match self.integrator {
            Integrator::Euler => None,
            Integrator::Rkc => Some(self.tolerance.unwrap_or(DEFAULT_TOLERANCE)),
        }
    }
}

/// A step strain `γ` (either sign).
pub const STRAIN: Range = Range::nonzero_magnitude(10.0);

impl Parameters for StepParameters {
    /// Checks the fields (the error names the field and the allowed range).
    fn validate(&self) -> Result<(), ParameterError> {
        STRAIN.check("strain", self.gamma)?;
        Range::open_closed(0.0, 0.5).check("dt", self.dt)?;
        Range::closed(self.dt, 1e12).check("t_max", self.t_max)?;
        MEAN_FORCE_TOLERANCE.check("mean_force_tolerance", self.mean_force_tolerance)?;
        Count::between(20, 1000).check("points_per_decade", self.points_per_decade.into())?;
        Count::between(1, 1 << 40).check("steps_per_advance", self.steps_per_advance)?;
        check_integrator(self.integrator, self.tolerance, &self.potential)
    }
}

/// The integrator's own fields: a tolerance only with RKC, inside [`INTEGRATOR_TOLERANCE`];
/// RKC needs a Hessian bounded at contact onset, `α ≥ 2`.
pub fn check_integrator(
    integrator: Integrator,
    tolerance: Option<f64>,
    potential: &SoftSpherePotential,
) -> Result<(), ParameterError> {
    match (integrator, tolerance) {
        (Integrator::Euler, Some(t)) => {
            return Err(ParameterError::rule("tolerance", number(t), "only with integrator = \"rkc\""))
        }
        (Integrator::Rkc, Some(t)) => {
            INTEGRATOR_TOLERANCE.check("tolerance", t)?;
        }
        _ => {}
    }
    if integrator == Integrator::Rkc && potential.alpha < 2.0 {
        return Err(ParameterError::rule(
            "alpha",
            number(potential.alpha),
            "alpha ≥ 2 with integrator = \"rkc\" (its spectral bound needs a finite contact stiffness)",
        ));
    }
    Ok(())
}

/// A step is on the floating-point floor when its positions realise less than this fraction of
/// the commanded Euler move `Σ_j |F_j| Δt` (module docs).
pub const STALL_REALISED_FRACTION: f64 = 0.5;

/// Observables at one time.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct RelaxationSample {
    /// Time since the step (units `t0`).
    pub time: f64,
    /// `σ(t)`.
    pub shear_stress: f64,
    /// `G(t) = σ(t)/γ`.
    pub modulus: f64,
    /// `E(t) = E/N − E_{γ=0}`.
    pub energy: f64,
    /// `F(t)`, mean `|F_j|`.
    pub mean_force: f64,
    /// `δr(t)`.
    pub displacement: f64,
}

/// Which recorded observable.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Observable {
    /// `G(t)`.
    Modulus,
    /// `E(t)`.
    Energy,
    /// `F(t)`.
    MeanForce,
    /// `δr(t)`.
    Displacement,
}

impl RelaxationSample {
    /// The value of one observable.
    pub fn get(&self, o: Observable) -> f64 {
        match o {
            Observable::Modulus => self.modulus,
            Observable::Energy => self.energy,
            Observable::MeanForce => self.mean_force,
            Observable::Displacement => self.displacement,
        }
    }
}

/// Power-law exponents of the relaxation (slopes of `|ΔO|` against `t`; the paper's
/// `β_O = −slope` for `G`, `E`, `F`, and `δr` grows with slope `≈ +1/4`).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct RelaxationExponents {
    /// Fit of `ΔG(t)`.
    pub modulus: Option<PowerLawFit>,
    /// Fit of `ΔE(t)`.
    pub energy: Option<PowerLawFit>,
    /// Fit of `F(t)`.
    pub mean_force: Option<PowerLawFit>,
    /// Fit of `δr(t)`.
    pub displacement: Option<PowerLawFit>,
}

/// One of the paper's exponents with its fit: `β`, its standard error and the window.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Beta {
    /// `β` (sign as in eqn 9).
    pub value: f64,
    /// Standard error of `β`.
    pub se: f64,
    /// Window start.
    pub t_min: f64,
    /// Window end.
    pub t_max: f64,
}

impl RelaxationExponents {
    /// The paper's exponents ([`EXPONENTS`]) by name, each when its fit exists.
    pub fn betas(&self) -> [(&'static str, Option<Beta>); 4] {
        let fits = [self.modulus, self.energy, self.mean_force, self.displacement];
        std::array::from_fn(|i| {
            let (_, name, sign) = EXPONENTS[i];
            let beta = fits[i].map(|f| Beta {
                value: sign * f.slope,
                se: f.slope_standard_error,
                t_min: f.t_min,
                t_max: f.t_max,
            });
            (name, beta)
        })
    }
}

/// The paper's exponents (eqn 9) in the order of [`RelaxationExponents`]: the series fitted
/// (`|ΔG|`, `|ΔE|`, `F`, `δr`), the exponent's name and its sign, `β = sign · slope` (the
/// three decays have `O ∝ t^(−β)`; `δr` grows, so its β is the slope itself).
pub const EXPONENTS: [(&str, &str, f64); 4] = [
    (names::DELTA_MODULUS, names::BETA_G, -1.0),
    (names::DELTA_ENERGY, names::BETA_E, -1.0),
    (names::MEAN_FORCE, names::BETA_F, -1.0),
    (names::DISPLACEMENT, names::BETA_DR, 1.0),
];

/// The result of a step-strain run.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct StepResult {
    /// The parameters used.
    pub parameters: StepParameters,
    /// `E_{γ=0}` per particle, before the step.
    pub energy_before: f64,
    /// `σ` before the step.
    pub stress_before: f64,
    /// `t = 0⁺`, the log grid, and the final state (last).
    pub samples: Vec<RelaxationSample>,
    /// Whether mean `|F|` reached the tolerance before `t_max`.
    pub converged: bool,
    /// Whether the dynamics stalled at the floating-point floor and `O(∞)` was completed by
    /// FIRE at fixed strain.
    pub terminal_by_minimization: bool,
    /// Steps taken (Euler steps, or accepted RKC steps).
    pub steps: u64,
    /// Force evaluations of the integrator (Euler: one per step and one at the start of each
    /// unit of work; RKC: `s` per attempted step, one per unit of work, one for its first step
    /// size); the terminal FIRE completion is not counted.
    pub force_evaluations: u64,
    /// Configuration right after the affine step, `r(0⁺)`.
    pub post_step: Configuration,
    /// Relaxed configuration, `r(∞)`.
    pub relaxed: Configuration,
}

impl StepResult {
    /// `O(∞)`: the final sample.
    pub fn terminal(&self) -> RelaxationSample {
        *self.samples.last().expect("at least t = 0 and the end")
    }

    /// `(t, ΔO(t) = O(t) − O(∞))` for every sample but the last.
    pub fn delta(&self, o: Observable) -> Vec<(f64, f64)> {
        let end = self.terminal().get(o);
        let n = self.samples.len() - 1;
        self.samples[..n].iter().map(|s| (s.time, s.get(o) - end)).collect()
    }

    /// `ΔO(t) = O(t) − O(∞)` on the whole time grid, the terminal sample's `0` included (what
    /// the result file stores: every series of a step on the grid of `time`).
    pub fn delta_series(&self, o: Observable) -> Vec<f64> {
        let end = self.terminal().get(o);
        self.samples.iter().map(|s| s.get(o) - end).collect()
    }

    /// `f_O(t) = ΔO(t)/ΔO(0)` on the whole time grid (its terminal value `0`).
    pub fn normalized_series(&self, o: Observable) -> Vec<f64> {
        let d = self.delta_series(o);
        let d0 = d.first().copied().unwrap_or(f64::NAN);
        d.into_iter().map(|v| v / d0).collect()
    }

    /// `f_O(t) = ΔO(t)/ΔO(0)` (eqn 8).
    pub fn normalized(&self, o: Observable) -> Vec<(f64, f64)> {
        let d = self.delta(o);
        let d0 = d.first().map(|p| p.1).unwrap_or(f64::NAN);
        d.into_iter().map(|(t, v)| (t, v / d0)).collect()
    }

    /// `G*_FT(ω) = G_qs + iω ∫ e^{−iωt} ΔG(t) dt` (eqn 7) from this relaxation, with
    /// `G_qs = G(∞)`; returns `(G', G'')` (see [`crate::numerics::fourier`]).
    pub fn fourier_modulus(&self, omega: f64) -> (f64, f64) {
        let (t, dg): (Vec<f64>, Vec<f64>) = self.delta(Observable::Modulus).into_iter().unzip();
        complex_modulus(self.terminal().modulus, &t, &dg, omega)
    }

    /// Power-law fit of `|ΔO|` (of `δr` itself for the displacement, of `F` itself for the
    /// force, both of which have `O(∞)` ≈ 0 or grow) over `[t_min, t_max]`.
    pub fn fit(&self, o: Observable, t_min: f64, t_max: f64) -> Option<PowerLawFit> {
        let (t, y): (Vec<f64>, Vec<f64>) = match o {
            Observable::Modulus | Observable::Energy => self.delta(o).into_iter().map(|(t, v)| (t, v.abs())).unzip(),
            _ => self.samples.iter().map(|s| (s.time, s.get(o))).unzip(),
        };
        fit_power_law(&t, &y, t_min, t_max)
    }

    /// The curve fitted for `o`: `|ΔO(t)|` for `G` and `E`, `O(t)` itself for `F` and `δr`
    /// (`F(∞) ≈ 0`; `δr` grows from 0), every sample but the terminal one.
    pub fn fitted_curve(&self, o: Observable) -> (Vec<f64>, Vec<f64>) {
        match o {
            Observable::Modulus | Observable::Energy => self.delta(o).into_iter().map(|(t, v)| (t, v.abs())).unzip(),
            _ => {
                let n = self.samples.len() - 1;
                self.samples[..n].iter().map(|s| (s.time, s.get(o))).unzip()
            }
        }
    }

    /// Exponents of every observable over the window [`WindowRule::RELAXATION`] picks on that
    /// observable's own curve ([`crate::numerics::fits`]: past the microscopic crossover, where
    /// the local slope has settled, up to where it departs or the signal is lost); the window
    /// is stored in each fit, and an observable with no settled power law over a decade (large
    /// `γ`, where `G(t)` has none) has no fit. A campaign's fits of the mean curves add the
    /// least-curvature rule for noisy means ([`crate::numerics::fits::fit_relaxation`]).
    pub fn exponents(&self) -> RelaxationExponents {
        let fit = |o| {
            let (t, y) = self.fitted_curve(o);
            fit_settled(&t, &y, &WindowRule::RELAXATION)
        };
        RelaxationExponents {
            modulus: fit(Observable::Modulus),
            energy: fit(Observable::Energy),
            mean_force: fit(Observable::MeanForce),
            displacement: fit(Observable::Displacement),
        }
    }
}

/// Checkpointable state of a step-strain run.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct StepState {
    parameters: StepParameters,
    configuration: Configuration,
    post_step: Configuration,
    energy_before: f64,
    stress_before: f64,
    /// Unwrapped displacement since `t = 0⁺`.
    displacement: Vec<[f64; 2]>,
    steps: u64,
    next_record: u32,
    samples: Vec<RelaxationSample>,
    /// Force evaluations so far (see [`StepResult::force_evaluations`]).
    #[serde(default)]
    force_evaluations: u64,
    /// The RKC integrator's state, on the post-step reference (`None` with Euler).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    rkc: Option<Box<RkcState>>,
    #[serde(skip)]
    workspace: Option<Box<(Interaction, Overdamped)>>,
    #[serde(skip)]
    rkc_workspace: Option<Box<Rkc>>,
}

impl StepState {
    /// Applies the step to `packing` and records `t = 0⁺`.
    pub fn new(parameters: StepParameters, packing: Configuration) -> Self {
        let mut interaction = Interaction::new(parameters.potential);
        let before = interaction.observables(&packing);
        let mut post_step = packing;
        post_step.shear_affinely(parameters.gamma);
        let rkc = parameters
            .tolerance()
            .map(|tol| Box::new(RkcState::new(post_step.clone(), 0.0, 0.0, tol * parameters.gamma.abs())));
        let mut s = Self {
            displacement: vec![[0.0; 2]; post_step.len()],
            configuration: post_step.clone(),
            post_step,
            energy_before: before.energy_per_particle,
            stress_before: before.shear_stress,
            steps: 0,
            next_record: 1,
            samples: Vec::new(),
            force_evaluations: 1,
            rkc,
            parameters,
            workspace: None,
            rkc_workspace: None,
        };
        let mut integrator = Overdamped::new();
        let ev = integrator.evaluate(&mut interaction, &s.configuration);
        s.samples.push(s.sample(0.0, ev.shear_stress, ev.energy, integrator.forces()));
        s
    }

    fn sample(&self, time: f64, stress: f64, energy: f64, forces: &[[f64; 2]]) -> RelaxationSample {
        let n = self.configuration.len() as f64;
        let (mean_force, _) = force_norms(forces);
        let displacement = self.displacement.iter().map(|d| (d[0] * d[0] + d[1] * d[1]).sqrt()).sum::<f64>() / n;
        RelaxationSample {
            time,
            shear_stress: stress,
            modulus: stress / self.parameters.gamma,
            energy: energy / n - self.energy_before,
            mean_force,
            displacement,
        }
    }

    /// The step number of the `i`-th log-grid point, `ceil(10^{i/ppd})`.
    fn record_step(&self, i: u32) -> u64 {
        10f64.powf(i as f64 / self.parameters.points_per_decade as f64).ceil() as u64
    }

    /// True when the run sits on the floating-point floor: `F < stall_force` and the Euler
    /// step just taken realised less than [`STALL_REALISED_FRACTION`] of the move it commanded
    /// (`realised`, `commanded`: `Σ_j |Δr_j|` and `Σ_j |F_j| Δt`; module docs).
    fn stalled(&self, mean_force: f64, realised: f64, commanded: f64) -> bool {
        mean_force < self.parameters.stall_force && realised < STALL_REALISED_FRACTION * commanded
    }

    fn finish(&self, converged: bool, terminal_by_minimization: bool) -> StepResult {
        StepResult {
            parameters: self.parameters.clone(),
            energy_before: self.energy_before,
            stress_before: self.stress_before,
            samples: self.samples.clone(),
            converged,
            terminal_by_minimization,
            steps: self.steps,
            force_evaluations: self.force_evaluations,
            post_step: self.post_step.clone(),
            relaxed: self.configuration.clone(),
        }
    }
}

impl StepState {
    /// One unit of work on the RKC integrator: steps landing on the recorded times of the log
    /// grid (the Euler grid, `Δt·⌈10^{i/ppd}⌉`) until the mean force is below its tolerance
    /// or `t_max`, at most `steps_per_advance` force evaluations (checked at the recorded
    /// times). No stall rule: the displacements, integrated from the post-step configuration,
    /// do not round at the ulp of the box; a run cut at `t_max` completes `O(∞)` by FIRE as the
    /// Euler run does.
    fn advance_rkc(&mut self) -> Result<Advance<StepResult>, ProtocolError> {
        let p = self.parameters.clone();
        let mut ws =
            self.workspace.take().unwrap_or_else(|| Box::new((Interaction::new(p.potential), Overdamped::new())));
        let mut rkc = self.rkc_workspace.take().unwrap_or_default();
        let (interaction, _) = &mut *ws;
        let mut state = self.rkc.take().expect("an RKC run");
        // fresh list and forces at every unit of work: resumed runs stay bitwise identical
        interaction.reset();
        let before = state.force_evaluations;
        rkc.begin(interaction, &mut state, &FixedStrain);
        let t_end = (p.t_max / p.dt).floor() * p.dt;
        let budget = state.force_evaluations.saturating_add(p.steps_per_advance);
        let mut converged = false;
        let mut result = Ok(());
        while state.time < t_end {
            let grid = self.record_step(self.next_record) as f64 * p.dt;
            let target = grid.min(t_end);
            let ev = match rkc.advance_to(interaction, &mut state, &FixedStrain, target) {
                Ok(ev) => ev,
                Err(source) => {
                    result = Err(ProtocolError::Kernel { stage: "step: RKC integration".into(), source });
                    break;
                }
            };
            while self.record_step(self.next_record) as f64 * p.dt <= state.time {
                self.next_record += 1;
            }
            self.displacement.clone_from(&state.displacement);
            self.steps = state.accepted;
            let s = self.sample(state.time, ev.shear_stress, ev.energy, rkc.forces());
            converged = s.mean_force < p.mean_force_tolerance;
            // t_max off the grid is not recorded unless it ends the run (as with Euler)
            if target == grid || converged {
                self.samples.push(s);
            }
            if converged || state.force_evaluations >= budget {
                break;
            }
        }
        self.force_evaluations += state.force_evaluations - before;
        self.configuration.clone_from(rkc.configuration());
        let out_of_time = !converged && state.time >= t_end;
        let mut by_minimization = false;
        if result.is_ok() && out_of_time {
            // complete O(∞) by FIRE at fixed strain, as the Euler run does; displacements follow
            let start = self.configuration.clone();
            let fire = FireParameters { mean_force_tolerance: p.mean_force_tolerance, ..FireParameters::default() };
            interaction.reset();
            match Fire::new().minimize(interaction, &mut self.configuration, &fire) {
                Ok(m) => {
                    for ((d, a), b) in
                        self.displacement.iter_mut().zip(&start.positions).zip(&self.configuration.positions)
                    {
                        let [dx, dy] = self.configuration.cell.separation(*b, *a);
                        d[0] += dx;
                        d[1] += dy;
                    }
                    let mut forces = vec![[0.0; 2]; self.configuration.len()];
                    interaction.evaluate(&self.configuration, &mut forces);
                    let s = self.sample(state.time, m.evaluation.shear_stress, m.evaluation.energy, &forces);
                    self.samples.push(s);
                    by_minimization = true;
                }
                Err(source) => {
                    result = Err(ProtocolError::Kernel { stage: "step: terminal minimisation".into(), source });
                }
            }
        }
        self.rkc = Some(state);
        self.workspace = Some(ws);
        self.rkc_workspace = Some(rkc);
        result?;
        Ok(if converged || out_of_time { Advance::Done(self.finish(true, by_minimization)) } else { Advance::Continue })
    }
}

impl StateMachine for StepState {
    type Output = StepResult;
    const NAME: &'static str = <Step as Protocol>::NAME;

    fn advance(&mut self) -> Result<Advance<StepResult>, ProtocolError> {
        if self.rkc.is_some() {
            return self.advance_rkc();
        }
        let p = self.parameters.clone();
        let mut ws =
            self.workspace.take().unwrap_or_else(|| Box::new((Interaction::new(p.potential), Overdamped::new())));
        let (interaction, integrator) = &mut *ws;
        // fresh list and forces at every unit of work: resumed runs stay bitwise identical
        interaction.reset();
        let mut ev = integrator.evaluate(interaction, &self.configuration);
        self.force_evaluations += 1;
        let max_steps = (p.t_max / p.dt).floor() as u64;
        let end = (self.steps + p.steps_per_advance).min(max_steps);
        let mut converged = false;
        let mut stalled = false;
        let mut before: Vec<[f64; 2]> = Vec::new();
        while self.steps < end {
            let record = self.steps + 1 == self.record_step(self.next_record);
            // the move this step commands, Σ |F_j| Δt, and the positions it starts from
            let mut commanded = 0.0;
            if record {
                before.clone_from(&self.configuration.positions);
                commanded = integrator.forces().iter().map(|f| (f[0] * f[0] + f[1] * f[1]).sqrt()).sum::<f64>() * p.dt;
            }
            for (d, f) in self.displacement.iter_mut().zip(integrator.forces()) {
                d[0] += f[0] * p.dt;
                d[1] += f[1] * p.dt;
            }
            let t = self.steps as f64 * p.dt;
            ev = integrator.step(interaction, &mut self.configuration, &FixedStrain, t, p.dt);
            self.steps += 1;
            self.force_evaluations += 1;
            let (mean_force, _) = force_norms(integrator.forces());
            converged = mean_force < p.mean_force_tolerance;
            if record || converged {
                let s = self.sample(self.steps as f64 * p.dt, ev.shear_stress, ev.energy, integrator.forces());
                self.samples.push(s);
                while self.record_step(self.next_record) <= self.steps {
                    self.next_record += 1;
                }
                if record && !converged {
                    let cell = &self.configuration.cell;
                    let realised: f64 = self
                        .configuration
                        .positions
                        .iter()
                        .zip(&before)
                        .map(|(b, a)| {
                            let [dx, dy] = cell.separation(*b, *a);
                            (dx * dx + dy * dy).sqrt()
                        })
                        .sum();
                    let previous_mean_force = commanded / (p.dt * self.configuration.len() as f64);
                    stalled = self.stalled(previous_mean_force, realised, commanded);
                }
            }
            if converged || stalled {
                break;
            }
        }
        let mut by_minimization = false;
        let out_of_time = !converged && !stalled && self.steps >= max_steps;
        if stalled || out_of_time {
            // complete O(∞) by FIRE at fixed strain (module docs); displacements follow
            let before = self.configuration.clone();
            let fire = FireParameters { mean_force_tolerance: p.mean_force_tolerance, ..FireParameters::default() };
            interaction.reset();
            let m = Fire::new()
                .minimize(interaction, &mut self.configuration, &fire)
                .map_err(|source| ProtocolError::Kernel { stage: "step: terminal minimisation".into(), source })?;
            for ((d, a), b) in self.displacement.iter_mut().zip(&before.positions).zip(&self.configuration.positions) {
                let [dx, dy] = self.configuration.cell.separation(*b, *a);
                d[0] += dx;
                d[1] += dy;
            }
            ev = m.evaluation;
            integrator.evaluate(interaction, &self.configuration);
            by_minimization = true;
        }
        let done = converged || stalled || self.steps >= max_steps;
        if done && (by_minimization || self.samples.last().map(|s| s.time) != Some(self.steps as f64 * p.dt)) {
            let s = self.sample(self.steps as f64 * p.dt, ev.shear_stress, ev.energy, integrator.forces());
            self.samples.push(s);
        }
        self.workspace = Some(ws);
        Ok(if done {
            Advance::Done(self.finish(converged || by_minimization, by_minimization))
        } else {
            Advance::Continue
        })
    }

    fn progress(&self) -> (u64, u64) {
        // progress in decades of time reached, out of the decades up to t_max
        let decades = |t: f64| (t.max(self.parameters.dt) / self.parameters.dt).log10();
        let now = decades(self.rkc.as_ref().map_or(self.steps as f64 * self.parameters.dt, |r| r.time));
        ((now * 10.0) as u64, (decades(self.parameters.t_max) * 10.0) as u64)
    }

    fn describe(&self) -> String {
        self.samples
            .last()
            .map(|s| format!("t={:.3e} G={:.4e} F={:.2e}", s.time, s.modulus, s.mean_force))
            .unwrap_or_default()
    }
}

/// Step-strain relaxation of a packing: the protocol's entry function.
pub fn step_strain(parameters: StepParameters, packing: Configuration) -> Result<StepResult, ProtocolError> {
    parameters.validate()?;
    super::run(StepState::new(parameters, packing), &mut super::NoProgress)
}

/// Names in the `step` result file (`crate::io::records`) and of its scalar results.
pub mod names {
    /// Series: time since the step (units `t0`).
    pub const TIME: &str = "time";
    /// Series: `σ(t)`.
    pub const SHEAR_STRESS: &str = "shear_stress_t";
    /// Series: `G(t) = σ(t)/γ`.
    pub const MODULUS: &str = "g_t";
    /// Series: `E(t)` per particle.
    pub const ENERGY: &str = "energy_t";
    /// Series: `F(t)`, the mean `|F_j|`.
    pub const MEAN_FORCE: &str = "force_t";
    /// Series: `δr(t)`.
    pub const DISPLACEMENT: &str = "dr_t";
    /// Series: `ΔG(t) = G(t) − G(∞)` (on the grid of `time`: the terminal sample's `0` last;
    /// files written before it was kept are one shorter).
    pub const DELTA_MODULUS: &str = "delta_g_t";
    /// Series: `ΔE(t) = E(t) − E(∞)`.
    pub const DELTA_ENERGY: &str = "delta_energy_t";
    /// Series: `f_G(t) = ΔG(t)/ΔG(0)`.
    pub const F_MODULUS: &str = "f_g_t";
    /// Series: `f_E(t) = ΔE(t)/ΔE(0)`.
    pub const F_ENERGY: &str = "f_energy_t";
    /// Scalar and attribute: `G(0⁺)`.
    pub const G_0: &str = "g_0";
    /// Scalar and attribute: `G(∞)`.
    pub const G_INF: &str = "g_inf";
    /// Configuration: `r(0⁺)`, right after the affine step.
    pub const POST_STEP: &str = "post_step";
    /// Configuration: `r(∞)`, the relaxed configuration.
    pub const RELAXED: &str = "relaxed";
    /// Scalar: 1 when the run converged (mean `|F|` below the tolerance), else 0.
    pub const CONVERGED: &str = "converged";
    /// Scalar: steps run (Euler steps, or accepted RKC steps).
    pub const STEPS: &str = "steps";
    /// Scalar: 1 when `O(∞)`, the last recorded sample, is the minimum FIRE reached at fixed
    /// strain (a run cut at `t_max` or stalled on the floating-point floor), else 0.
    pub const TERMINAL_BY_MINIMIZATION: &str = "terminal_by_minimization";
    /// Scalar and integer attribute: force evaluations of the integrator.
    pub const FORCE_EVALUATIONS: &str = "force_evaluations";
    /// Scalar: `β_G` of `ΔG ∝ t^−β_G` (eqn 9).
    pub const BETA_G: &str = "beta_g";
    /// Scalar: `β_E`.
    pub const BETA_E: &str = "beta_e";
    /// Scalar: `β_F`.
    pub const BETA_F: &str = "beta_f";
    /// Scalar: `β_δr` of `δr ∝ t^β_δr`.
    pub const BETA_DR: &str = "beta_dr";
}

/// `τ_δφ · |δφ|` (units `t0`): the time after which a step-strain run has relaxed to its force
/// tolerance (1e-14), times `|δφ|`: the relaxation time diverges as `δφ⁻¹` at jamming. Measured
/// `τ·δφ` ≈ 22–63 at N = 128 (δφ = 1e-3 … 1e-2, γ = 1e-6 … 1e-2); the cost model's built-in
/// bound on a step job's run ([`predicted_evaluations`]), corrected by the evaluations recorded
/// in the store once it has some (`engine::cost`).
pub const RELAXATION_TIME: f64 = 40.0;

/// RKC force evaluations of a step-strain run to time `T`, per `√T` (units `t0^{-1/2}`): the
/// controller's steps grow with `t`, so the evaluations grow as `≈ T^{1/2}`; 43 (`γ = 1e-6`) and
/// 105 (`γ = 1e-2`) at N = 64, `T = 1e3` (`tests/integrator.rs`); the store's records correct it.
pub const RKC_EVALUATIONS_PER_ROOT_TIME: f64 = 100.0;

/// The force evaluations a step-strain job is expected to need: to `T = min(t_max, τ_δφ)`
/// ([`RELAXATION_TIME`]), `T/Δt` with Euler; with RKC [`RKC_EVALUATIONS_PER_ROOT_TIME`]` · √T`
/// plus two per recorded time.
pub fn predicted_evaluations(p: &StepParameters, point: GridPoint) -> f64 {
    let tau = point.dphi.filter(|d| *d != 0.0).map_or(f64::INFINITY, |d| RELAXATION_TIME / d.abs());
    let t = p.t_max.min(tau).max(p.dt);
    match p.integrator {
        Integrator::Euler => (t / p.dt).max(1.0),
        Integrator::Rkc => {
            let samples = p.points_per_decade as f64 * (t / p.dt).log10() + 1.0;
            RKC_EVALUATIONS_PER_ROOT_TIME * t.sqrt() + 2.0 * samples
        }
    }
}

/// `[step]` of a campaign file: the `δφ` and `γ` grids and overrides of [`StepParameters::new`].
#[derive(Debug, Default, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct StepTable {
    pub dphi: Grid,
    pub gamma: Grid,
    pub dt: Option<f64>,
    pub t_max: Option<f64>,
    pub mean_force_tolerance: Option<f64>,
    pub points_per_decade: Option<i64>,
    pub steps_per_advance: Option<i64>,
    /// `"euler"` (default) or `"rkc"`.
    pub integrator: Option<Integrator>,
    /// RKC tolerance relative to `|γ|` (default [`DEFAULT_TOLERANCE`]).
    pub tolerance: Option<f64>,
}

/// Step-strain relaxation as a [`Protocol`]: from a packing to `G(t)`, `E(t)`, `F(t)`, `δr(t)`.
pub struct Step;

impl Protocol for Step {
    const NAME: &'static str = "step";

    /// 2: a run that reaches `t_max` unconverged completes `O(∞)` by FIRE. 3: the stall rule
    /// looks at the floating-point floor (realised against commanded Euler moves), and the
    /// exponents' windows are chosen per observable by the settled-slope rule.
    const REVISION: u32 = 3;

    const INPUT: Option<&'static str> = Some(super::prepare::Packing::NAME);
    const SUMMARY: &'static str = "step-strain relaxation G(t), E(t), F(t), δr(t)";
    const SERIES: &'static [Series] = &[
        Series::axis(names::TIME, "time since the step strain", "t0"),
        Series::on(names::TIME, names::SHEAR_STRESS, "shear stress σ(t)", "ε/D_S²"),
        Series::on(names::TIME, names::MODULUS, "relaxation modulus G(t) = σ(t)/γ", "ε/D_S²"),
        Series::on(names::TIME, names::ENERGY, "energy per particle E(t)", "ε"),
        Series::on(names::TIME, names::MEAN_FORCE, "mean force F(t) = ⟨|F_j|⟩", "ε/D_S"),
        Series::on(names::TIME, names::DISPLACEMENT, "mean non-affine displacement δr(t)", "D_S"),
        Series::on(names::TIME, names::DELTA_MODULUS, "ΔG(t) = G(t) − G(∞)", "ε/D_S²"),
        Series::on(names::TIME, names::DELTA_ENERGY, "ΔE(t) = E(t) − E(∞)", "ε"),
        Series::on(names::TIME, names::F_MODULUS, "f_G(t) = ΔG(t)/ΔG(0) (eqn 8)", "1"),
        Series::on(names::TIME, names::F_ENERGY, "f_E(t) = ΔE(t)/ΔE(0) (eqn 8)", "1"),
    ];
    const SCALARS: &'static [&'static str] = &[
        names::G_0,
        names::G_INF,
        names::CONVERGED,
        names::STEPS,
        names::FORCE_EVALUATIONS,
        names::BETA_G,
        names::BETA_E,
        names::BETA_F,
        names::BETA_DR,
    ];
    type Parameters = StepParameters;
    type Input = Configuration;
    type Machine = StepState;

    fn start(parameters: StepParameters, packing: Configuration) -> StepState {
        StepState::new(parameters, packing)
    }

    fn scalars(r: &StepResult) -> Vec<(&'static str, f64)> {
        let mut scalars = vec![
            (names::G_0, r.samples[0].modulus),
            (names::G_INF, r.terminal().modulus),
            (names::CONVERGED, if r.converged { 1.0 } else { 0.0 }),
            (names::STEPS, r.steps as f64),
            (names::FORCE_EVALUATIONS, r.force_evaluations as f64),
        ];
        scalars.extend(r.exponents().betas().into_iter().filter_map(|(name, beta)| Some((name, beta?.value))));
        scalars
    }
}

impl CampaignRole for Step {
    const DEFAULTS: &'static str =
        "`StepParameters::new`; `integrator = \"euler\"` (or `\"rkc\"`), `tolerance` 1e-5 (RKC only, relative to `γ`)";
    const AXES: Axes = Axes::OFFSET_STRAIN;

    /// The campaign's step parameters (each job sets its strain `γ`).
    type Template = StepParameters;

    fn at(template: &StepParameters, point: GridPoint, _: u64) -> StepParameters {
        StepParameters { gamma: point.gamma.unwrap_or(template.gamma), ..template.clone() }
    }

    type Table = StepTable;

    /// The template's strain is a placeholder (each job sets its own `γ` from the grid).
    fn template(t: &StepTable, training: &PrepareParameters) -> Result<StepParameters, ParameterError> {
        let d = StepParameters::new(1.0);
        let mut p = StepParameters {
            dt: t.dt.unwrap_or(d.dt),
            t_max: t.t_max.unwrap_or(d.t_max),
            mean_force_tolerance: t.mean_force_tolerance.unwrap_or(d.mean_force_tolerance),
            points_per_decade: t.points_per_decade.map_or(d.points_per_decade, saturating_u32),
            steps_per_advance: t.steps_per_advance.map_or(d.steps_per_advance, saturating_u64),
            integrator: t.integrator.unwrap_or_default(),
            ..d
        };
        if p.integrator == Integrator::Rkc {
            p.tolerance = Some(t.tolerance.unwrap_or(DEFAULT_TOLERANCE));
        } else if let Some(tol) = t.tolerance {
            return Err(ParameterError::rule("tolerance", number(tol), "only with integrator = \"rkc\""));
        }
        p.potential.alpha = training.potential.alpha;
        Ok(p)
    }

    fn grids(t: &StepTable) -> Vec<TableGrid<'_>> {
        vec![
            TableGrid { axis: Axis::Offset, grid: &t.dphi, range: OFFSET },
            TableGrid { axis: Axis::Strain, grid: &t.gamma, range: STRAIN },
        ]
    }

    fn written_integers(t: &StepTable) -> Vec<(&'static str, Option<i64>)> {
        vec![("points_per_decade", t.points_per_decade), ("steps_per_advance", t.steps_per_advance)]
    }
}

impl Cost for Step {
    /// `N ·` [`predicted_evaluations`]: particle-force evaluations, bounded by the relaxation
    /// time `τ_δφ = `[`RELAXATION_TIME`]`/|δφ|` (a run stops once the mean force is below its
    /// tolerance).
    fn work(p: &StepParameters, n: usize, point: GridPoint) -> f64 {
        n.max(1) as f64 * predicted_evaluations(p, point)
    }

    const SECONDS_PER_WORK: f64 = 2.5e-8;

    fn strain(p: &StepParameters) -> Option<f64> {
        Some(p.gamma)
    }

    fn integrator(p: &StepParameters) -> Integrator {
        p.integrator
    }

    fn predicted_evaluations(p: &StepParameters, point: GridPoint) -> Option<f64> {
        Some(predicted_evaluations(p, point))
    }
}

impl Example for Step {
    fn example(_: &Configuration) -> StepParameters {
        StepParameters { t_max: 50.0, ..StepParameters::new(1e-4) }
    }

    fn out_of_range(example: StepParameters) -> (StepParameters, &'static str) {
        (StepParameters { dt: 0.9, ..example }, "dt")
    }

    fn campaign_job(example: &StepParameters) -> (StepParameters, GridPoint, u64) {
        let point = GridPoint::default().with(Axis::Offset, Some(1e-2)).with(Axis::Strain, Some(example.gamma));
        (StepParameters { gamma: 1.0, ..example.clone() }, point, 7)
    }
}
