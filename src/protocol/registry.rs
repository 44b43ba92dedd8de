//! The registry's entries: each protocol's three roles ([`Protocol`], [`CampaignRole`],
//! [`Cost`]) as data and functions, so that what loops over the protocols (the job graph,
//! campaign parsing, the cost model, the listing of the protocols, the analysis) loops over
//! [`REGISTRY`] instead of being written once per protocol.
//!
//! A protocol's types meet the registry as `dyn Any`: its parameters, its template and its
//! table, each of which the entry's functions downcast to the protocol's own type (a value of
//! another protocol's type is a bug, and panics). The canonical JSON of the parameters, hashed
//! into the job key, is the typed struct's (`serde_json::to_string` of
//! [`Protocol::Parameters`]), so the erasure changes no key.

use super::parameters::Integrator;
use super::table::{Axis, TableGrid};
use super::{Axes, CampaignRole, Cost, GridPoint, ParameterError, Parameters, Protocol, Series, REGISTRY};
use crate::protocol::prepare::PrepareParameters;
use serde_aux::serde_introspection::serde_introspect;
use std::any::Any;

/// A protocol's value (its parameters, template or table) behind the registry's erasure.
pub type Erased = Box<dyn Any>;

/// A table's integers as the file wrote them, by field ([`CampaignRole::written_integers`]).
pub type WrittenIntegers = Vec<(&'static str, Option<i64>)>;

/// One protocol of the registry: its roles as data, and its typed functions behind `dyn Any`.
#[derive(Clone, Copy, Debug)]
pub struct Descriptor {
    /// [`Protocol::NAME`].
    pub name: &'static str,
    /// [`Protocol::REVISION`].
    pub revision: u32,
    /// [`Protocol::INPUT`].
    pub input: Option<&'static str>,
    /// [`Protocol::SUMMARY`].
    pub summary: &'static str,
    /// [`Protocol::SERIES`].
    pub series: &'static [Series],
    /// [`Protocol::SCALARS`].
    pub scalars: &'static [&'static str],
    /// [`CampaignRole::TABLE`].
    pub table: &'static str,
    /// [`CampaignRole::DEFAULTS`].
    pub defaults: &'static str,
    /// [`CampaignRole::AXES`].
    pub axes: Axes,
    /// [`Cost::SECONDS_PER_WORK`].
    pub seconds_per_work: f64,
    /// [`Cost::DENSE_MATRICES`].
    pub dense_matrices: u64,
    /// Every key its campaign table takes (the fields of [`CampaignRole::Table`]).
    pub table_keys: fn() -> &'static [&'static str],
    /// The axes its table declares a grid on ([`CampaignRole::grids`] of the default table;
    /// none for a protocol whose jobs are only its dependants' inputs).
    pub table_axes: fn() -> Vec<Axis>,
    /// The default table ([`CampaignRole::Table`]'s `Default`).
    pub default_table: fn() -> Box<dyn Any>,
    /// [`CampaignRole::template`].
    pub template: fn(&dyn Any, &PrepareParameters) -> Result<Erased, ParameterError>,
    /// [`CampaignRole::grids`].
    pub grids: for<'a> fn(&'a dyn Any) -> Vec<TableGrid<'a>>,
    /// [`CampaignRole::written_integers`].
    pub written_integers: fn(&dyn Any) -> WrittenIntegers,
    /// [`CampaignRole::at`]: the parameters of the job at a point, from a template.
    pub at: fn(&dyn Any, GridPoint, u64) -> Box<dyn Any>,
    /// [`Parameters::validate`].
    pub validate: fn(&dyn Any) -> Result<(), ParameterError>,
    /// The canonical JSON of parameters (what the job key hashes).
    pub canonical_json: fn(&dyn Any) -> String,
    /// Parameters from their canonical JSON.
    pub from_json: fn(&str) -> Result<Box<dyn Any>, serde_json::Error>,
    /// [`Cost::work`].
    pub work: fn(&dyn Any, usize, GridPoint) -> f64,
    /// [`Cost::strain`].
    pub strain: fn(&dyn Any) -> Option<f64>,
    /// [`Cost::integrator`].
    pub integrator: fn(&dyn Any) -> Integrator,
    /// [`Cost::predicted_evaluations`].
    pub predicted_evaluations: fn(&dyn Any, GridPoint) -> Option<f64>,
    /// [`Cost::particles`].
    pub particles: fn(&dyn Any) -> Option<usize>,
}

impl Descriptor {
    /// The entry of protocol `P`.
    pub const fn of<P: CampaignRole + Cost>() -> Self {
        Descriptor {
            name: P::NAME,
            revision: P::REVISION,
            input: P::INPUT,
            summary: P::SUMMARY,
            series: P::SERIES,
            scalars: P::SCALARS,
            table: P::TABLE,
            defaults: P::DEFAULTS,
            axes: P::AXES,
            seconds_per_work: P::SECONDS_PER_WORK,
            dense_matrices: P::DENSE_MATRICES,
            table_keys: serde_introspect::<P::Table>,
            table_axes: table_axes::<P>,
            default_table: default_table::<P>,
            template: template::<P>,
            grids: grids::<P>,
            written_integers: written_integers::<P>,
            at: at::<P>,
            validate: validate::<P>,
            canonical_json: canonical_json::<P>,
            from_json: from_json::<P>,
            work: work::<P>,
            strain: |p| P::strain(parameters::<P>(p)),
            integrator: |p| P::integrator(parameters::<P>(p)),
            predicted_evaluations: |p, point| P::predicted_evaluations(parameters::<P>(p), point),
            particles: |p| P::particles(parameters::<P>(p)),
        }
    }
}

/// The description of series `name` of a result file of protocol `kind` (`None` for a name no
/// protocol describes).
pub fn series(kind: &str, name: &str) -> Option<&'static Series> {
    REGISTRY.iter().find(|d| d.name == kind)?.series.iter().find(|s| s.name == name)
}

/// The rows of docs/engine.md's table of campaign keys, one per protocol's table: its key, the
/// keys it takes (its grids first) and where its defaults come from (`jamrheo protocols
/// --markdown` prints them; a test holds the documentation to them).
pub fn campaign_tables_markdown() -> String {
    let mut out = String::new();
    for d in REGISTRY {
        let grids: Vec<&str> = (d.table_axes)().iter().map(|a| a.field()).collect();
        let quoted = |keys: &[&str]| keys.iter().map(|k| format!("`{k}`")).collect::<Vec<_>>().join(", ");
        let others: Vec<&str> = (d.table_keys)().iter().copied().filter(|k| !grids.contains(k)).collect();
        let keys = match (grids.len(), others.is_empty()) {
            (0, _) => quoted(&others),
            (1, true) => format!("{} grid", quoted(&grids)),
            (_, true) => format!("{} grids", quoted(&grids)),
            (1, false) => format!("{} grid; {}", quoted(&grids), quoted(&others)),
            (_, false) => format!("{} grids; {}", quoted(&grids), quoted(&others)),
        };
        out.push_str(&format!("| `[{}]` | {keys} | {} |\n", d.table, d.defaults));
    }
    out
}

fn table<P: CampaignRole>(t: &dyn Any) -> &P::Table {
    t.downcast_ref().unwrap_or_else(|| panic!("a table of {}", P::NAME))
}

fn parameters<P: Protocol>(p: &dyn Any) -> &P::Parameters {
    p.downcast_ref().unwrap_or_else(|| panic!("parameters of {}", P::NAME))
}

fn table_axes<P: CampaignRole>() -> Vec<Axis> {
    P::grids(&P::Table::default()).iter().map(|g| g.axis).collect()
}

fn default_table<P: CampaignRole>() -> Box<dyn Any> {
    Box::new(P::Table::default())
}

fn template<P: CampaignRole>(t: &dyn Any, training: &PrepareParameters) -> Result<Box<dyn Any>, ParameterError> {
    Ok(Box::new(P::template(table::<P>(t), training)?))
}

fn grids<P: CampaignRole>(t: &dyn Any) -> Vec<TableGrid<'_>> {
    P::grids(table::<P>(t))
}

fn written_integers<P: CampaignRole>(t: &dyn Any) -> Vec<(&'static str, Option<i64>)> {
    P::written_integers(table::<P>(t))
}

fn at<P: CampaignRole>(t: &dyn Any, point: GridPoint, seed: u64) -> Box<dyn Any> {
    let t = t.downcast_ref().unwrap_or_else(|| panic!("a template of {}", P::NAME));
    Box::new(P::at(t, point, seed))
}

fn validate<P: Protocol>(p: &dyn Any) -> Result<(), ParameterError> {
    parameters::<P>(p).validate()
}

fn canonical_json<P: Protocol>(p: &dyn Any) -> String {
    serde_json::to_string(parameters::<P>(p)).expect("parameter structs serialise")
}

fn from_json<P: Protocol>(json: &str) -> Result<Box<dyn Any>, serde_json::Error> {
    Ok(Box::new(serde_json::from_str::<P::Parameters>(json)?))
}

fn work<P: Cost>(p: &dyn Any, n: usize, point: GridPoint) -> f64 {
    P::work(parameters::<P>(p), n, point)
}
