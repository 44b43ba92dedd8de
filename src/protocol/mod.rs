//! Measurement protocols. Each protocol is one module with one entry function from typed
//! parameters and an input state to a typed result; internally it is a [`StateMachine`] whose
//! state is complete (configuration, counters, recorded curves), so a driver can checkpoint it
//! between bounded units of work and a resumed run continues bitwise identically. [`drive`] is
//! **the one drive loop** of the program: it advances a machine unit by unit, reports progress,
//! saves it through a [`Checkpoints`] callback every interval, and obeys a [`Control`] (stop:
//! save and end; abort: end without saving). [`run`] drives one to its end in memory;
//! `io::checkpoint::run_resumable` resumes and saves it in a checkpoint file (the standalone
//! commands); the engine's runners drive jobs with the worker's stop flag and lease loss.
//!
//! Determinism rule: every unit of work starts from the state alone — a fresh neighbour list
//! and a FIRE started from rest — so it cannot depend on whether the run was interrupted.

pub mod aqs;
pub mod grid;
pub mod import;
pub mod modes;
pub mod oscillatory;
pub mod parameters;
pub mod prepare;
pub mod registry;
pub mod step;
pub mod table;

use crate::error::KernelError;
pub use grid::{Axes, Axis, GridPoint};
pub use parameters::{ParameterError, Parameters, Range};
pub use registry::{series, Descriptor};
use serde::de::DeserializeOwned;
use serde::Serialize;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};
use thiserror::Error;

/// Failures of a protocol run.
#[derive(Debug, Error)]
pub enum ProtocolError {
    /// The kernel failed (e.g. FIRE hit its cap) in a named stage.
    #[error("{stage}: {source}")]
    Kernel {
        stage: String,
        #[source]
        source: KernelError,
    },
    /// Parameters out of range (field, value and allowed range).
    #[error(transparent)]
    InvalidParameter(#[from] ParameterError),
    /// Training found no jamming point: the energy stayed above the threshold down to φ = 0.1.
    #[error("prepare seed {seed}: no jamming point found above phi = 0.1")]
    NoJammingPoint { seed: u64 },
    /// The vibrational analysis failed.
    #[error("modes: {0}")]
    Modes(#[from] modes::ModesError),
}

/// One bounded unit of work done, or the result.
pub enum Advance<R> {
    /// More work remains.
    Continue,
    /// The protocol finished.
    Done(R),
}

/// A protocol as a resumable state machine.
pub trait StateMachine: Serialize + DeserializeOwned {
    /// The typed result.
    type Output;
    /// Name used in checkpoints and job keys (`"prepare"`, `"aqs"`, …).
    const NAME: &'static str;
    /// Does one bounded unit of work (typically one minimisation or a block of steps).
    fn advance(&mut self) -> Result<Advance<Self::Output>, ProtocolError>;
    /// Progress as (done, expected total) units, for progress bars; the total may be a guess.
    fn progress(&self) -> (u64, u64);
    /// A short line for progress displays (e.g. the current φ).
    fn describe(&self) -> String {
        String::new()
    }
}

/// A measurement protocol's physics and naming: what it is called, what it starts from, the
/// state machine it drives and the results it gives. The job graph keys a job by
/// [`Protocol::NAME`], [`Protocol::REVISION`] and the canonical JSON of
/// [`Protocol::Parameters`] (whose `validate()` is the one place its ranges are written); a job
/// starts [`Protocol::start`] from what its [`Protocol::INPUT`] produced, drives the
/// [`StateMachine`] with checkpoints, and stores the result file (series [`Protocol::SERIES`],
/// `crate::io::records`) and the scalar results [`Protocol::scalars`] (named by
/// [`Protocol::SCALARS`]). Its other roles are [`CampaignRole`] (its part of a campaign file
/// and of the job graph) and [`Cost`] (its cost model); [`REGISTRY`] lists every protocol with
/// all three, in dependency order (docs/architecture.md).
pub trait Protocol: 'static {
    /// The job kind's name: job keys, the database, checkpoints, file names.
    const NAME: &'static str;
    /// Revision of the protocol's semantics beyond the kernel's: raised when its results
    /// change for the same parameters, so results of the old semantics are not reused. Part of
    /// the job key only when above 1 (keys of unrevised protocols stay as they were).
    const REVISION: u32;
    /// The protocol whose result a job of this one starts from (`None`: from nothing).
    const INPUT: Option<&'static str>;
    /// One line on what it measures, in the paper's words.
    const SUMMARY: &'static str;
    /// Series of its result file: names, meaning, units and abscissae (the analysis reads
    /// them by name; the file carries the rest as attributes and dimension scales).
    const SERIES: &'static [Series];
    /// Names of its scalar results, in the order [`Protocol::scalars`] gives them.
    const SCALARS: &'static [&'static str];
    /// Typed parameters; their canonical JSON is part of the job key.
    type Parameters: Parameters + Serialize + DeserializeOwned + Clone + std::fmt::Debug;
    /// What a job starts from, as read from its input's result file.
    type Input;
    /// The resumable state machine.
    type Machine: StateMachine;
    /// The state machine at the start of a job.
    fn start(parameters: Self::Parameters, input: Self::Input) -> Self::Machine;
    /// The scalar results of an output, named by [`Protocol::SCALARS`] (a fit that does not
    /// exist leaves its scalar out).
    fn scalars(output: &<Self::Machine as StateMachine>::Output) -> Vec<(&'static str, f64)>;
}

/// A protocol's campaign role: its table in a campaign file and its jobs on a campaign's grid.
pub trait CampaignRole: Protocol {
    /// Its table's key in a campaign file: [`Protocol::NAME`], but `[packings]` for `import`.
    const TABLE: &'static str = Self::NAME;
    /// Where its table's defaults come from (a line of docs/engine.md's campaign keys, as
    /// `jamrheo protocols --markdown` writes them).
    const DEFAULTS: &'static str;
    /// The axes of its campaign grid: a job's [`GridPoint`] has exactly these coordinates, and
    /// its input is the job of [`Protocol::INPUT`] at the point's projection onto the input's
    /// axes (the job graph, `crate::engine::graph`).
    const AXES: Axes;
    /// What a campaign sets once for every job of this protocol (its table's parameters).
    type Template: Clone + std::fmt::Debug + PartialEq;
    /// Its table in a campaign file (`[aqs]`, named [`CampaignRole::TABLE`]), as written: its
    /// grids ([`CampaignRole::grids`]) and overrides of its parameters' defaults, unknown keys
    /// refused. The default is the table of a protocol a campaign runs only as another's input.
    type Table: DeserializeOwned + Default + std::fmt::Debug;
    /// The template a table sets, on the campaign's training parameters `training` (its `N`,
    /// `α` and `[prepare]` table; while the `[prepare]` table itself is read, the paper's
    /// parameters at the campaign's `N` and `α`). Refuses what no job's parameters hold (the
    /// error names the table's field).
    fn template(table: &Self::Table, training: &prepare::PrepareParameters) -> Result<Self::Template, ParameterError>;
    /// The table's grids, one per axis of [`CampaignRole::AXES`], with the range of their points.
    fn grids(_table: &Self::Table) -> Vec<table::TableGrid<'_>> {
        Vec::new()
    }
    /// The table's integers as the file wrote them, by field: an integer that does not fit
    /// its field is stored saturated, so out of its range, and the error shows what the file said.
    fn written_integers(_table: &Self::Table) -> Vec<(&'static str, Option<i64>)> {
        Vec::new()
    }
    /// The parameters of the job at `point` of a campaign's grid, for sample `seed`.
    fn at(template: &Self::Template, point: GridPoint, seed: u64) -> Self::Parameters;
}

/// A protocol's cost role: the model `jamrheo plan` and the memory check price its jobs by
/// (`crate::engine::cost`: CPU seconds ≈ coefficient · work).
pub trait Cost: Protocol {
    /// The work measure of a job of `n` particles at `point`.
    fn work(parameters: &Self::Parameters, n: usize, point: GridPoint) -> f64;
    /// Built-in CPU seconds per unit of [`Cost::work`], measured on this kernel
    /// (docs/engine.md, "Cost model"); a store with enough finished jobs refits it.
    const SECONDS_PER_WORK: f64;
    /// Dense `2N × 2N` f64 matrices a job holds at its peak beside its `O(N)` state (the
    /// memory bound of a job, `crate::engine::graph::memory_estimate`); none but for a mode
    /// analysis.
    const DENSE_MATRICES: u64 = 0;
    /// The strain that scales a job's cost beside `N` and `δφ` (a step's `γ`, an oscillation's
    /// `γ0`; `None`: none does).
    fn strain(_parameters: &Self::Parameters) -> Option<f64> {
        None
    }
    /// The integrator a job runs (Euler for the protocols without one).
    fn integrator(_parameters: &Self::Parameters) -> parameters::Integrator {
        parameters::Integrator::Euler
    }
    /// The force evaluations its work measure predicts for the job at `point` (an overdamped
    /// protocol's; `None` for the others).
    fn predicted_evaluations(_parameters: &Self::Parameters, _point: GridPoint) -> Option<f64> {
        None
    }
    /// The number of particles its parameters set (training's and an import's `N`; `None`:
    /// its input's).
    fn particles(_parameters: &Self::Parameters) -> Option<usize> {
        None
    }
}

/// A protocol's example job: small, fast parameters the registry test (`tests/protocols.rs`)
/// runs, in the registry's order, each from the result file of its input's example, so a
/// protocol added to the registry is walked with nothing written in the test.
pub trait Example: CampaignRole + Cost {
    /// The protocol whose example's result file the example starts from: [`Protocol::INPUT`]
    /// (an import, which has none, starts from the packing's).
    const EXAMPLE_INPUT: Option<&'static str> = Self::INPUT;
    /// Small, fast parameters of a job on `input`.
    fn example(input: &Self::Input) -> Self::Parameters;
    /// `example` with one field out of its range, and that field's name.
    fn out_of_range(example: Self::Parameters) -> (Self::Parameters, &'static str);
    /// A campaign's template of `example`, and the grid point and seed of the job
    /// ([`CampaignRole::at`]) that is `example`.
    fn campaign_job(example: &Self::Parameters) -> (Self::Template, GridPoint, u64);
}

/// A series of a protocol's result file: its name, what it is and its units (the dataset's
/// `long_name` and `units` attributes), and the series it is a function of, its abscissa
/// (attached as the dataset's HDF5 dimension scale, which h5py and xarray read).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Series {
    /// The dataset's name under `/series/`.
    pub name: &'static str,
    /// What it is, in the paper's words and symbols.
    pub long_name: &'static str,
    /// Its units: `1` (a number), or products of `ε`, `D_S` and `t0 = ζ D_S²/ε`.
    pub units: &'static str,
    /// The series it is a function of: itself for an abscissa (a dimension scale), `None` for
    /// a list on no grid (edges of bins, components of a vector).
    pub abscissa: Option<&'static str>,
    /// Whether every result file of the protocol holds it (some are written only with an
    /// option, e.g. the modes' eigenvectors).
    pub always: bool,
}

impl Series {
    /// An abscissa: the dimension scale of the series on it.
    pub const fn axis(name: &'static str, long_name: &'static str, units: &'static str) -> Self {
        Series { name, long_name, units, abscissa: Some(name), always: true }
    }

    /// A series on `abscissa`'s grid (the same length).
    pub const fn on(abscissa: &'static str, name: &'static str, long_name: &'static str, units: &'static str) -> Self {
        Series { name, long_name, units, abscissa: Some(abscissa), always: true }
    }

    /// A list on no grid.
    pub const fn list(name: &'static str, long_name: &'static str, units: &'static str) -> Self {
        Series { name, long_name, units, abscissa: None, always: true }
    }

    /// The same, written only with an option.
    pub const fn optional(self) -> Self {
        Series { always: false, ..self }
    }

    /// Whether it is an abscissa.
    pub fn is_axis(&self) -> bool {
        self.abscissa == Some(self.name)
    }
}

/// Every protocol, in dependency order (each after its input): **the one list of them**.
/// `with_protocols!(m)` calls the macro `m!` with `name Variant: Type` for each protocol:
/// `name` is its campaign table's key ([`CampaignRole::TABLE`]), `Variant` names its job kind
/// in the engine's enums (whose serde name, its snake case, is [`Protocol::NAME`]). It makes
/// [`REGISTRY`] and the engine's enums and list of runners, nothing else: what loops over the
/// protocols loops over [`REGISTRY`]. A new protocol is a new module implementing
/// [`Protocol`], [`CampaignRole`] and [`Cost`] (and its record in `crate::io::records`) plus
/// one line here.
#[macro_export]
macro_rules! with_protocols {
    ($m:ident) => {
        $m! {
            prepare Prepare: $crate::protocol::prepare::Prepare,
            packing Packing: $crate::protocol::prepare::Packing,
            aqs Aqs: $crate::protocol::aqs::Aqs,
            oscillatory Oscillatory: $crate::protocol::oscillatory::Oscillatory,
            step Step: $crate::protocol::step::Step,
            modes Modes: $crate::protocol::modes::Modes,
            packings Import: $crate::protocol::import::Import
        }
    };
}

macro_rules! descriptors {
    ($($name:ident $variant:ident: $p:ty),*) => {
        /// Every protocol's [`Descriptor`], in the order of [`with_protocols!`].
        pub const REGISTRY: &[Descriptor] = &[$(Descriptor::of::<$p>()),*];
    };
}
with_protocols!(descriptors);

/// Receives progress reports from a driver (the CLI implements it with indicatif).
pub trait ProgressSink {
    /// Called after every unit of work.
    fn report(&mut self, done: u64, total: u64, message: &str);
    /// A line for the user (a discarded checkpoint); to stderr unless the sink shows it itself.
    fn log(&mut self, line: &str) {
        use std::io::Write;
        let _ = writeln!(std::io::stderr().lock(), "{line}");
    }
}

/// A sink that ignores progress.
pub struct NoProgress;

impl ProgressSink for NoProgress {
    fn report(&mut self, _done: u64, _total: u64, _message: &str) {}
}

/// What may end a drive before its machine finishes, looked at before every unit of work
/// (so a unit is never cut short: the state is always one a unit ended in).
#[derive(Clone, Copy, Debug, Default)]
pub struct Control<'a> {
    /// Once set: save the state and end ([`Driven::Stopped`]): a signal to the worker.
    pub stop: Option<&'a AtomicBool>,
    /// Once set: end without saving ([`Driven::Aborted`]): a job's lost lease, whose state
    /// another holder may be saving. Looked at before `stop`.
    pub abort: Option<&'a AtomicBool>,
}

impl<'a> Control<'a> {
    /// Nothing ends the drive early.
    pub const NONE: Control<'static> = Control { stop: None, abort: None };

    /// Stopped by `stop`, aborted by `abort`.
    pub fn new(stop: &'a AtomicBool, abort: &'a AtomicBool) -> Self {
        Control { stop: Some(stop), abort: Some(abort) }
    }

    /// Whether the stop flag is set.
    pub fn stopped(&self) -> bool {
        self.stop.is_some_and(|f| f.load(Ordering::SeqCst))
    }

    /// Whether the abort flag is set.
    pub fn aborted(&self) -> bool {
        self.abort.is_some_and(|f| f.load(Ordering::SeqCst))
    }
}

/// How a drive ended.
#[derive(Debug)]
pub enum Driven<R> {
    /// The machine finished with this output.
    Done(R),
    /// The stop flag was set: the state was saved, the run can resume from it.
    Stopped,
    /// The abort flag was set: ended without saving.
    Aborted,
}

/// Where a drive saves its machine's state between units of work (a checkpoint file; nothing
/// for a run in memory). Its error type carries the protocol's failures too.
pub trait Checkpoints<S> {
    /// The error of a failed save, or of a failed unit of work.
    type Error: From<ProtocolError>;
    /// Minimum wall time between two saves of a running machine ([`Duration::MAX`]: never
    /// but at a stop).
    fn interval(&self) -> Duration;
    /// Saves `state` (after a unit of work, or at a stop).
    fn save(&mut self, state: &S) -> Result<(), Self::Error>;
}

/// No checkpoints: a run in memory.
pub struct InMemory;

impl<S> Checkpoints<S> for InMemory {
    type Error = ProtocolError;
    fn interval(&self) -> Duration {
        Duration::MAX
    }
    fn save(&mut self, _state: &S) -> Result<(), ProtocolError> {
        Ok(())
    }
}

/// **The drive loop**: advances `state` one unit of work at a time until it finishes,
/// reporting progress after every unit and saving it through `checkpoints` after a unit
/// when `checkpoints.interval()` has passed since the last save (or the start). Before every
/// unit `control` is looked at: abort ends the drive without saving, stop saves the state and
/// ends it. Where the state comes from (a checkpoint resumed, a fresh start) and what happens
/// to a checkpoint once the drive is done are the caller's (`io::checkpoint::run_resumable`,
/// the engine's runners); the results do not depend on how often the drive is stopped and
/// resumed (each unit starts from the state alone).
pub fn drive<S: StateMachine, C: Checkpoints<S>>(
    mut state: S,
    control: Control<'_>,
    checkpoints: &mut C,
    progress: &mut dyn ProgressSink,
) -> Result<Driven<S::Output>, C::Error> {
    let mut last_save = Instant::now();
    loop {
        if control.aborted() {
            return Ok(Driven::Aborted);
        }
        if control.stopped() {
            checkpoints.save(&state)?;
            return Ok(Driven::Stopped);
        }
        let step = state.advance()?;
        let (done, total) = state.progress();
        progress.report(done, total, &state.describe());
        match step {
            Advance::Done(output) => return Ok(Driven::Done(output)),
            Advance::Continue if last_save.elapsed() >= checkpoints.interval() => {
                checkpoints.save(&state)?;
                last_save = Instant::now();
            }
            Advance::Continue => {}
        }
    }
}

/// Runs a state machine to its end in memory (no checkpoints, nothing to stop it), reporting
/// progress after every unit of work: [`drive`] with [`InMemory`] and [`Control::NONE`].
pub fn run<S: StateMachine>(state: S, progress: &mut dyn ProgressSink) -> Result<S::Output, ProtocolError> {
    match drive(state, Control::NONE, &mut InMemory, progress)? {
        Driven::Done(output) => Ok(output),
        Driven::Stopped | Driven::Aborted => unreachable!("a drive without control runs to its end"),
    }
}

/// Identity string of a job: protocol name, kernel version and the canonical JSON of its
/// parameters.
pub fn identity<P: Serialize>(name: &str, parameters: &P) -> String {
    format!("{name} kernel={} {}", crate::KERNEL_VERSION, serde_json::to_string(parameters).unwrap_or_default())
}
