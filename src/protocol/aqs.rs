//! Quasi-static shear `G_qs(γ)` (the limit ω → 0; paper, section II and eqns 3–4).
//!
//! The protocol of Kawasaki et al. as the paper states it: strain points log-spaced from
//! `1e-9` to `1e-3` (so the increments `Δγ` grow logarithmically), then fixed increments
//! `Δγ = 1e-3` up to `γ_max`. Each increment is an affine step of positions and box
//! (`x → x + Δγ y`) followed by FIRE at fixed strain to mean `|F| < 1e-14`. Recorded per
//! point: `σ(γ)`, `E(γ)`, `z(γ)` and `G_qs(γ) = (σ(γ) − σ(0))/γ` (`σ(0)` is the residual stress
//! of the packing, numerically zero for a shear-stabilised one); stress drops (plastic events)
//! are every decrease of `σ` by more than `drop_threshold` between consecutive points.
//! `γ` here is the strain applied by the protocol, on top of the packing's own strain.

use super::parameters::{Count, ParameterError, Parameters, Range};
use super::prepare::MEAN_FORCE_TOLERANCE;
use super::prepare::{PrepareParameters, OFFSET};
use super::table::{saturating_u32, Axis, Grid, TableGrid};
use super::{Advance, Axes, CampaignRole, Cost, Example, GridPoint, Protocol, ProtocolError, Series, StateMachine};
use crate::kernel::{Configuration, Fire, FireParameters, Interaction, SoftSpherePotential};
use serde::{Deserialize, Serialize};

/// Parameters of quasi-static shear; defaults are the paper's (section II).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct AqsParameters {
    /// Largest strain, 0.1 (any value up to ≥ 1 works).
    pub gamma_max: f64,
    /// First strain point, 1e-9.
    pub gamma_first: f64,
    /// End of the logarithmic part, 1e-3.
    pub gamma_log_end: f64,
    /// Strain points per decade in the logarithmic part (not stated in the paper: 10).
    pub points_per_decade: u32,
    /// Fixed increment beyond `gamma_log_end`, 1e-3.
    pub linear_increment: f64,
    /// A stress decrease larger than this (units `ε/D_S²`) is a plastic event.
    pub drop_threshold: f64,
    /// FIRE at fixed strain (no shear stabilisation), mean `|F| < 1e-14`.
    pub fire: FireParameters,
    /// Pair potential.
    pub potential: SoftSpherePotential,
}

impl Default for AqsParameters {
    fn default() -> Self {
        Self {
            gamma_max: 0.1,
            gamma_first: 1e-9,
            gamma_log_end: 1e-3,
            points_per_decade: 10,
            linear_increment: 1e-3,
            drop_threshold: 1e-12,
            fire: FireParameters::default(),
            potential: SoftSpherePotential::default(),
        }
    }
}

/// The largest strain of a quasi-static run.
pub const GAMMA_MAX: Range = Range::open_closed(0.0, 10.0);

impl Parameters for AqsParameters {
    /// Checks the fields (the error names the field and the allowed range).
    fn validate(&self) -> Result<(), ParameterError> {
        GAMMA_MAX.check("gamma_max", self.gamma_max)?;
        Range::open_closed(0.0, 1.0).check("gamma_log_end", self.gamma_log_end)?;
        Range::open(0.0, self.gamma_log_end).check("gamma_first", self.gamma_first)?;
        Count::between(1, 1000).check("points_per_decade", self.points_per_decade.into())?;
        Range::open_closed(0.0, 0.1).check("linear_increment", self.linear_increment)?;
        Range::open_closed(0.0, 1.0).check("drop_threshold", self.drop_threshold)?;
        MEAN_FORCE_TOLERANCE.check("mean_force_tolerance", self.fire.mean_force_tolerance)?;
        Ok(())
    }
}

impl AqsParameters {
    /// The strain points `γ_k` (exclusive of 0), increasing, ending at `gamma_max`.
    pub fn strains(&self) -> Vec<f64> {
        let mut out = Vec::new();
        let decades = (self.gamma_log_end / self.gamma_first).log10();
        let n_log = (decades * self.points_per_decade as f64).round() as u32;
        for k in 0..=n_log {
            let g = self.gamma_first * 10f64.powf(k as f64 / self.points_per_decade as f64);
            let g = if k == n_log { self.gamma_log_end } else { g };
            if g >= self.gamma_max {
                break;
            }
            out.push(g);
        }
        let mut m = 1u64;
        loop {
            let g = self.gamma_log_end + m as f64 * self.linear_increment;
            if g >= self.gamma_max * (1.0 - 1e-12) {
                break;
            }
            out.push(g);
            m += 1;
        }
        out.push(self.gamma_max);
        out
    }
}

/// One quasi-static point.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct AqsPoint {
    /// Applied strain `γ`.
    pub strain: f64,
    /// `σ(γ)`.
    pub shear_stress: f64,
    /// `E(γ)` per particle.
    pub energy_per_particle: f64,
    /// Mean contact number without rattlers.
    pub z: f64,
    /// `G_qs(γ) = (σ(γ) − σ(0))/γ`.
    pub modulus: f64,
    /// FIRE iterations of this step.
    pub iterations: u64,
}

/// A plastic event: a stress drop between two consecutive strain points.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct StressDrop {
    /// Strain after the drop.
    pub strain: f64,
    /// `σ` before − `σ` after (> 0).
    pub size: f64,
    /// Energy per particle released (before − after; may be negative at large strain steps).
    pub energy_drop: f64,
}

/// The result of quasi-static shear.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct AqsResult {
    /// The parameters used.
    pub parameters: AqsParameters,
    /// `σ(0)`, `E(0)` of the input.
    pub initial: AqsPoint,
    /// One point per strain, in order.
    pub points: Vec<AqsPoint>,
    /// Plastic events.
    pub drops: Vec<StressDrop>,
    /// The configuration at `gamma_max`.
    pub final_configuration: Configuration,
}

/// Checkpointable state of quasi-static shear.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct AqsState {
    parameters: AqsParameters,
    strains: Vec<f64>,
    configuration: Configuration,
    initial: Option<AqsPoint>,
    points: Vec<AqsPoint>,
    drops: Vec<StressDrop>,
    #[serde(skip)]
    workspace: Option<Box<(Interaction, Fire)>>,
}

impl AqsState {
    /// The state before the first strain step.
    pub fn new(parameters: AqsParameters, packing: Configuration) -> Self {
        Self {
            strains: parameters.strains(),
            parameters,
            configuration: packing,
            initial: None,
            points: Vec::new(),
            drops: Vec::new(),
            workspace: None,
        }
    }
}

impl StateMachine for AqsState {
    type Output = AqsResult;
    const NAME: &'static str = <Aqs as Protocol>::NAME;

    fn advance(&mut self) -> Result<Advance<AqsResult>, ProtocolError> {
        let potential = self.parameters.potential;
        let ws = self.workspace.get_or_insert_with(|| Box::new((Interaction::new(potential), Fire::new())));
        let (interaction, fire) = &mut **ws;
        interaction.reset();
        let measure = |interaction: &mut Interaction, c: &Configuration, strain, sigma0, it| {
            let o = interaction.observables(c);
            AqsPoint {
                strain,
                shear_stress: o.shear_stress,
                energy_per_particle: o.energy_per_particle,
                z: o.z,
                modulus: if strain > 0.0 { (o.shear_stress - sigma0) / strain } else { 0.0 },
                iterations: it,
            }
        };
        let Some(initial) = self.initial else {
            self.initial = Some(measure(interaction, &self.configuration, 0.0, 0.0, 0));
            return Ok(Advance::Continue);
        };
        let k = self.points.len();
        let previous = self.points.last().copied().unwrap_or(initial);
        let target = self.strains[k];
        self.configuration.shear_affinely(target - previous.strain);
        let m = fire
            .minimize(interaction, &mut self.configuration, &self.parameters.fire)
            .map_err(|source| ProtocolError::Kernel { stage: format!("aqs at gamma = {target:e}"), source })?;
        let point = measure(interaction, &self.configuration, target, initial.shear_stress, m.iterations);
        if previous.shear_stress - point.shear_stress > self.parameters.drop_threshold {
            self.drops.push(StressDrop {
                strain: target,
                size: previous.shear_stress - point.shear_stress,
                energy_drop: previous.energy_per_particle - point.energy_per_particle,
            });
        }
        self.points.push(point);
        if self.points.len() == self.strains.len() {
            return Ok(Advance::Done(AqsResult {
                parameters: self.parameters.clone(),
                initial,
                points: self.points.clone(),
                drops: self.drops.clone(),
                final_configuration: self.configuration.clone(),
            }));
        }
        Ok(Advance::Continue)
    }

    fn progress(&self) -> (u64, u64) {
        (self.points.len() as u64, self.strains.len() as u64)
    }

    fn describe(&self) -> String {
        self.points.last().map(|p| format!("γ={:.3e} G={:.4e}", p.strain, p.modulus)).unwrap_or_default()
    }
}

/// Quasi-static shear of a packing: the protocol's entry function.
pub fn quasi_static_shear(parameters: AqsParameters, packing: Configuration) -> Result<AqsResult, ProtocolError> {
    parameters.validate()?;
    super::run(AqsState::new(parameters, packing), &mut super::NoProgress)
}

/// Names in the `aqs` result file (`crate::io::records`) and of its scalar results.
pub mod names {
    /// Series: applied strain `γ`.
    pub const STRAIN: &str = "strain";
    /// Series: `σ(γ)`.
    pub const SHEAR_STRESS: &str = "shear_stress";
    /// Series: `E(γ)` per particle.
    pub const ENERGY_PER_PARTICLE: &str = "energy_per_particle";
    /// Series: contact number `z(γ)`.
    pub const Z: &str = "z";
    /// Series: `G_qs(γ)` (eqn 4).
    pub const G_QS: &str = "g_qs";
    /// Series: FIRE iterations per point.
    pub const ITERATIONS: &str = "iterations";
    /// Series: strain after each stress drop.
    pub const DROP_STRAIN: &str = "drop_strain";
    /// Series: size of each stress drop.
    pub const DROP_SIZE: &str = "drop_size";
    /// Series: energy released by each stress drop.
    pub const DROP_ENERGY: &str = "drop_energy";
    /// Attribute, and its scaling law over `δφ`: `G_qs` at the smallest strain, the linear
    /// modulus `G_qs(γ → 0) ∝ δφ^{1/2}` (eqn 2).
    pub const G_QS_LINEAR: &str = "g_qs_linear";
    /// Configuration: the packing at `gamma_max`.
    pub const FINAL: &str = "final";
    /// Scalar: `G_qs` at the smallest strain.
    pub const G_QS_FIRST: &str = "g_qs_first";
    /// Scalar: the smallest strain.
    pub const GAMMA_FIRST: &str = "gamma_first";
    /// Scalar: `G_qs` at `gamma_max`.
    pub const G_QS_LAST: &str = "g_qs_last";
    /// Scalar: the number of stress drops.
    pub const STRESS_DROPS: &str = "stress_drops";
}

/// `[aqs]` of a campaign file: the `δφ` grid and overrides of [`AqsParameters::default`].
#[derive(Debug, Default, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct AqsTable {
    pub dphi: Grid,
    pub gamma_max: Option<f64>,
    pub gamma_first: Option<f64>,
    pub gamma_log_end: Option<f64>,
    pub points_per_decade: Option<i64>,
    pub linear_increment: Option<f64>,
    pub drop_threshold: Option<f64>,
    pub mean_force_tolerance: Option<f64>,
}

/// Quasi-static shear as a [`Protocol`]: from a packing to `G_qs(γ)`.
pub struct Aqs;

impl Protocol for Aqs {
    const NAME: &'static str = "aqs";
    const REVISION: u32 = 1;
    const INPUT: Option<&'static str> = Some(super::prepare::Packing::NAME);
    const SUMMARY: &'static str = "quasi-static shear G_qs(γ)";
    const SERIES: &'static [Series] = &[
        Series::axis(names::STRAIN, "applied shear strain γ", "1"),
        Series::on(names::STRAIN, names::SHEAR_STRESS, "shear stress σ(γ)", "ε/D_S²"),
        Series::on(names::STRAIN, names::ENERGY_PER_PARTICLE, "energy per particle E(γ)/N", "ε"),
        Series::on(names::STRAIN, names::Z, "mean contact number z(γ) of the non-rattlers", "1"),
        Series::on(names::STRAIN, names::G_QS, "quasi-static shear modulus G_qs(γ) = σ(γ)/γ (eqn 4)", "ε/D_S²"),
        Series::on(names::STRAIN, names::ITERATIONS, "FIRE iterations of each strain point", "1"),
        Series::axis(names::DROP_STRAIN, "strain after each stress drop", "1"),
        Series::on(names::DROP_STRAIN, names::DROP_SIZE, "size of the stress drop", "ε/D_S²"),
        Series::on(names::DROP_STRAIN, names::DROP_ENERGY, "energy released by the stress drop", "ε"),
    ];
    const SCALARS: &'static [&'static str] =
        &[names::G_QS_FIRST, names::GAMMA_FIRST, names::G_QS_LAST, names::STRESS_DROPS];
    type Parameters = AqsParameters;
    type Input = Configuration;
    type Machine = AqsState;

    fn start(parameters: AqsParameters, packing: Configuration) -> AqsState {
        AqsState::new(parameters, packing)
    }

    fn scalars(r: &AqsResult) -> Vec<(&'static str, f64)> {
        let first = r.points.first();
        vec![
            (names::G_QS_FIRST, first.map(|q| q.modulus).unwrap_or(f64::NAN)),
            (names::GAMMA_FIRST, first.map(|q| q.strain).unwrap_or(f64::NAN)),
            (names::G_QS_LAST, r.points.last().map(|q| q.modulus).unwrap_or(f64::NAN)),
            (names::STRESS_DROPS, r.drops.len() as f64),
        ]
    }
}

impl CampaignRole for Aqs {
    const DEFAULTS: &'static str = "`AqsParameters::default()` (paper §II)";
    const AXES: Axes = Axes::OFFSET;
    type Template = AqsParameters;

    fn at(template: &AqsParameters, _: GridPoint, _: u64) -> AqsParameters {
        template.clone()
    }

    type Table = AqsTable;

    fn template(t: &AqsTable, training: &PrepareParameters) -> Result<AqsParameters, ParameterError> {
        let d = AqsParameters::default();
        let mut p = AqsParameters {
            gamma_max: t.gamma_max.unwrap_or(d.gamma_max),
            gamma_log_end: t.gamma_log_end.unwrap_or(d.gamma_log_end),
            gamma_first: t.gamma_first.unwrap_or(d.gamma_first),
            points_per_decade: t.points_per_decade.map_or(d.points_per_decade, saturating_u32),
            linear_increment: t.linear_increment.unwrap_or(d.linear_increment),
            drop_threshold: t.drop_threshold.unwrap_or(d.drop_threshold),
            ..d.clone()
        };
        p.potential.alpha = training.potential.alpha;
        p.fire.mean_force_tolerance = t.mean_force_tolerance.unwrap_or(d.fire.mean_force_tolerance);
        Ok(p)
    }

    fn grids(t: &AqsTable) -> Vec<TableGrid<'_>> {
        vec![TableGrid { axis: Axis::Offset, grid: &t.dphi, range: OFFSET }]
    }

    fn written_integers(t: &AqsTable) -> Vec<(&'static str, Option<i64>)> {
        vec![("points_per_decade", t.points_per_decade)]
    }
}

impl Cost for Aqs {
    /// `N^a · p`, `p` the strain points (one FIRE minimisation each).
    fn work(p: &AqsParameters, n: usize, _: GridPoint) -> f64 {
        super::prepare::fire_work(n) * p.strains().len().max(1) as f64
    }

    const SECONDS_PER_WORK: f64 = 8.0e-6;
}

impl Example for Aqs {
    fn example(_: &Configuration) -> AqsParameters {
        AqsParameters { gamma_max: 2e-3, points_per_decade: 1, gamma_first: 1e-6, ..AqsParameters::default() }
    }

    fn out_of_range(example: AqsParameters) -> (AqsParameters, &'static str) {
        (AqsParameters { gamma_max: 20.0, ..example }, "gamma_max")
    }

    fn campaign_job(example: &AqsParameters) -> (AqsParameters, GridPoint, u64) {
        (example.clone(), GridPoint::default().with(Axis::Offset, Some(1e-2)), 7)
    }
}
