//! The native module `jamrheo._native` (PyO3): the calls of the command line, made through the
//! `jamrheo` library, with their results as Python values that `python/jamrheo/__init__.py`
//! turns into pandas data frames, xarray datasets and numpy arrays. Nothing is computed here
//! but the conversion: the store, the analysis, the files and the kernel are the library's.
//!
//! Every call that reads the store or a file, or computes, releases the GIL (`Python::detach`)
//! around the library call. An error is a `jamrheo.Error` whose message is the line the
//! command line prints after `error: ` (each cause once, as `src/main.rs` joins them); a panic
//! of the library is one too (`internal error: …`), never an abort of the interpreter.

use anyhow::{anyhow, bail, Context};
use jamrheo::analysis::dataset::Dataset;
use jamrheo::analysis::derived;
use jamrheo::analysis::tables::{self, Cell, Table};
use jamrheo::engine::store::{Access, JobFilter, JobRecord, JobState, Location, Store};
use jamrheo::io::packing::validate_configuration;
use jamrheo::io::records::{aqs_record, step_record};
use jamrheo::io::results::{DIAMETERS_LONG_NAME, POSITIONS_LONG_NAME};
use jamrheo::io::{read_packing, read_results, write_packing, write_results, PackingFile, ParameterValue, ResultFile};
use jamrheo::kernel::{
    Configuration, Fire, FireParameters, ForceField, Interaction, LeesEdwardsBox, Observables, SoftSpherePotential,
};
use jamrheo::protocol::aqs::{AqsParameters, AqsState};
use jamrheo::protocol::parameters::Integrator;
use jamrheo::protocol::step::{StepParameters, StepState};
use jamrheo::protocol::{NoProgress, Parameters};
use pyo3::prelude::*;
use pyo3::types::{PyByteArray, PyBytes, PyDict, PyList};
use serde_json::Value;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

pyo3::create_exception!(
    jamrheo,
    Error,
    pyo3::exceptions::PyException,
    "A failure of a jamrheo call, with the one-line message the command line prints after `error: `."
);

type Result<T> = anyhow::Result<T>;

/// Runs `f` without the GIL; its error (or panic) becomes a `jamrheo.Error`.
fn detached<T: Send>(py: Python<'_>, f: impl FnOnce() -> Result<T> + Send) -> PyResult<T> {
    let outcome = py.detach(|| std::panic::catch_unwind(std::panic::AssertUnwindSafe(f)));
    match outcome {
        Ok(Ok(v)) => Ok(v),
        Ok(Err(e)) => Err(Error::new_err(jamrheo::io::error_line(e.as_ref()))),
        Err(panic) => {
            let text = panic
                .downcast_ref::<String>()
                .cloned()
                .or_else(|| panic.downcast_ref::<&str>().map(|s| s.to_string()))
                .unwrap_or_default();
            Err(Error::new_err(format!("internal error: {text}")))
        }
    }
}

// ---------------------------------------------------------------------------------------------
// The job store (as src/cli/db.rs opens it)
// ---------------------------------------------------------------------------------------------

/// A job database and its data directory, as the command line's `--db` and `--data`.
struct Db {
    location: Location,
    data: Option<PathBuf>,
}

impl Db {
    fn new(db: &str, data: Option<PathBuf>) -> Result<Self> {
        // before anything is opened: no message shows a misread password
        if let Some(m) = jamrheo::engine::secrets::misread_location(db) {
            bail!("{m}");
        }
        let Ok(location) = db.parse::<Location>();
        Ok(Self { location, data })
    }

    /// `--data`, else beside the SQLite file.
    fn data_dir(&self) -> Result<PathBuf> {
        match (&self.data, self.location.default_data_dir()) {
            (Some(d), _) => Ok(d.clone()),
            (None, Some(d)) => Ok(d),
            (None, None) => {
                bail!("--data is required with a PostgreSQL database (a directory every worker sees; env JAMRHEO_DATA)")
            }
        }
    }

    /// Opens the store read-only (refused when it holds no jobs while the data directory holds
    /// results: a lost database).
    fn open(&self, rt: &tokio::runtime::Runtime) -> Result<Store> {
        let store = rt
            .block_on(Store::open(&self.location, Access::ReadOnly))
            .with_context(|| format!("opening {}", self.location.display()))?;
        if let Ok(data) = self.data_dir() {
            if let Err(e) = rt.block_on(store.check_recorded(&data)) {
                rt.block_on(store.close());
                return Err(e.into());
            }
        }
        Ok(store)
    }

    /// The jobs of `campaign` matching `f`.
    fn jobs(&self, campaign: &str, f: &JobFilter) -> Result<Vec<JobRecord>> {
        let rt = runtime()?;
        let store = self.open(&rt)?;
        let jobs = rt.block_on(store.campaign_jobs(campaign, f));
        rt.block_on(store.close());
        Ok(jobs?)
    }

    /// The dataset of `jobs` (their result files read).
    fn dataset(&self, jobs: Vec<JobRecord>) -> Result<Dataset> {
        Dataset::load(&self.data_dir()?, jobs)
            .map_err(|e| anyhow!("reading result files: {}: {}", e.path.display(), e.message))
    }
}

/// A small runtime for the database (the command line's).
fn runtime() -> Result<tokio::runtime::Runtime> {
    tokio::runtime::Builder::new_multi_thread()
        .worker_threads(2)
        .enable_all()
        .build()
        .context("starting the tokio runtime")
}

/// A table as `[(column, values, kind)]`: numbers as a float64 array (NaN for none), integers
/// as an int64 array (`kind` "int"), or a list with `None` where some are missing
/// (`kind` "nullable_int"), text as a list of `str` or `None` (`kind` "text").
fn table_py<'py>(py: Python<'py>, t: &Table) -> PyResult<Bound<'py, PyList>> {
    let out = PyList::empty(py);
    for (j, name) in t.columns.iter().enumerate() {
        let cells: Vec<&Cell> = t.rows.iter().map(|r| &r[j]).collect();
        let any = |f: fn(&Cell) -> bool| cells.iter().any(|c| f(c));
        let (values, kind): (Bound<'py, PyAny>, &str) = if any(|c| matches!(c, Cell::Text(_))) {
            let v: Vec<Option<String>> = cells
                .iter()
                .map(|c| match c {
                    Cell::Text(s) => Some(s.clone()),
                    Cell::Num(x) => Some(format!("{x:?}")),
                    Cell::Int(i) => Some(i.to_string()),
                    Cell::Null => None,
                })
                .collect();
            (v.into_pyobject(py)?.into_any(), "text")
        } else if any(|c| matches!(c, Cell::Int(_))) && !any(|c| matches!(c, Cell::Num(_))) {
            let v: Vec<Option<i64>> =
                cells.iter().map(|c| if let Cell::Int(i) = c { Some(*i) } else { None }).collect();
            if v.iter().all(Option::is_some) {
                (
                    array(py, v.into_iter().flatten().flat_map(i64::to_ne_bytes).collect(), "int64", &[cells.len()])?,
                    "int",
                )
            } else {
                (v.into_pyobject(py)?.into_any(), "nullable_int")
            }
        } else {
            let v: Vec<f64> = cells
                .iter()
                .map(|c| match c {
                    Cell::Num(x) => *x,
                    Cell::Int(i) => *i as f64,
                    _ => f64::NAN,
                })
                .collect();
            (floats(py, &v, &[cells.len()])?, "float")
        };
        out.append((*name, values, kind))?;
    }
    Ok(out)
}

/// A JSON value as Python's `json.loads` reads it (an integer stays an `int`).
fn json_py<'py>(py: Python<'py>, v: &Value) -> PyResult<Bound<'py, PyAny>> {
    Ok(match v {
        Value::Null => py.None().into_bound(py),
        Value::Bool(b) => b.into_pyobject(py)?.to_owned().into_any(),
        Value::Number(n) => match n.as_i64() {
            Some(i) => i.into_pyobject(py)?.into_any(),
            None => n.as_f64().unwrap_or(f64::NAN).into_pyobject(py)?.into_any(),
        },
        Value::String(s) => s.into_pyobject(py)?.into_any(),
        Value::Array(a) => {
            let l = PyList::empty(py);
            for x in a {
                l.append(json_py(py, x)?)?;
            }
            l.into_any()
        }
        Value::Object(m) => {
            let d = PyDict::new(py);
            for (k, x) in m {
                d.set_item(k, json_py(py, x)?)?;
            }
            d.into_any()
        }
    })
}

/// `jamrheo query moduli|curves|fits` (src/cli/query.rs): the table.
fn query(db: &Db, what: &str, campaign: &str, f: &JobFilter) -> Result<Table> {
    let matching = db.jobs(campaign, f)?;
    if matching.is_empty() {
        bail!("campaign {campaign}: no job matches the filter");
    }
    Ok(match what {
        "moduli" => tables::moduli(&matching),
        "curves" => tables::curves(&derived::curves(&db.dataset(matching)?)),
        "fits" => {
            // as the command line: fit the whole campaign, keep the fits at the filtered points
            let all = db.dataset(db.jobs(campaign, &JobFilter::default())?)?;
            let fits: Vec<_> =
                derived::all_fits(&all, &derived::curves(&all)).into_iter().filter(|x| x.at(f)).collect();
            tables::fits(&fits)
        }
        other => bail!("no query {other:?} (moduli, curves, fits)"),
    })
}

/// Opens and closes the store: what `jamrheo.open` checks.
#[pyfunction]
#[pyo3(signature = (db, data=None))]
fn check_store(py: Python<'_>, db: String, data: Option<PathBuf>) -> PyResult<()> {
    detached(py, || {
        let db = Db::new(&db, data)?;
        let rt = runtime()?;
        let store = db.open(&rt)?;
        rt.block_on(store.close());
        Ok(())
    })
}

/// `jamrheo query WHAT --campaign C [--protocol P] [--where …]` as columns.
#[pyfunction]
#[pyo3(signature = (db, data, what, campaign, protocol=None, filter=None))]
fn query_table<'py>(
    py: Python<'py>,
    db: String,
    data: Option<PathBuf>,
    what: String,
    campaign: String,
    protocol: Option<String>,
    filter: Option<String>,
) -> PyResult<Bound<'py, PyList>> {
    let table = detached(py, || {
        let db = Db::new(&db, data)?;
        let f = JobFilter::select(protocol.as_deref(), filter.as_deref().unwrap_or(""))?;
        query(&db, &what, &campaign, &f)
    })?;
    table_py(py, &table)
}

/// `jamrheo export --campaign C [--per-seed] --format json`: (columns, metadata).
#[pyfunction]
#[pyo3(signature = (db, data, campaign, per_seed=false))]
fn export_table<'py>(
    py: Python<'py>,
    db: String,
    data: Option<PathBuf>,
    campaign: String,
    per_seed: bool,
) -> PyResult<(Bound<'py, PyList>, Bound<'py, PyAny>)> {
    let (table, meta) = detached(py, || {
        let db = Db::new(&db, data)?;
        let rt = runtime()?;
        let data = db.data_dir()?;
        let data = std::path::absolute(&data).unwrap_or(data);
        let store = db.open(&rt)?;
        let read = async {
            let jobs = store.campaign_export(&campaign).await?;
            let definition = store.campaign_definition(&campaign).await?;
            let revision = store.campaign_revision(&campaign).await?;
            Ok::<_, jamrheo::engine::store::StoreError>((jobs, definition, revision))
        };
        let read = rt.block_on(read);
        rt.block_on(store.close());
        let (jobs, definition, revision) = read?;
        let table = if per_seed {
            tables::per_seed(&campaign, revision, &jobs)
        } else {
            tables::aggregated(&campaign, revision, &jobs)
        };
        let meta =
            tables::export_metadata(&campaign, revision, &definition.file, &definition.definition, per_seed, &data);
        Ok((table, meta))
    })?;
    Ok((table_py(py, &table)?, json_py(py, &meta)?))
}

/// The jobs of a campaign matching the filter (`jamrheo find`, every state): protocol, seed,
/// grid point, state, and the result file under the data directory (succeeded jobs).
#[pyfunction]
#[pyo3(signature = (db, data, campaign, protocol=None, filter=None))]
fn job_table<'py>(
    py: Python<'py>,
    db: String,
    data: Option<PathBuf>,
    campaign: String,
    protocol: Option<String>,
    filter: Option<String>,
) -> PyResult<Bound<'py, PyList>> {
    let table = detached(py, || {
        let db = Db::new(&db, data)?;
        let f = JobFilter::select(protocol.as_deref(), filter.as_deref().unwrap_or(""))?;
        let data = db.data_dir()?;
        let jobs = db.jobs(&campaign, &f)?;
        let mut t = Table {
            columns: ["protocol", "seed"]
                .into_iter()
                .chain(jamrheo::protocol::Axis::ALL.map(|a| a.field()))
                .chain(["state", "result_file"])
                .collect(),
            rows: Vec::new(),
        };
        for j in jobs {
            let file = match (j.state == JobState::Succeeded, &j.result_path) {
                (true, Some(p)) => Cell::Text(data.join(p).display().to_string()),
                _ => Cell::Null,
            };
            let mut row = vec![Cell::Text(j.kind.as_str().into()), Cell::Int(j.seed as i64)];
            row.extend(j.point.coordinates().map(|(_, x)| Cell::from(x)));
            row.extend([Cell::Text(j.state.as_str().into()), file]);
            t.rows.push(row);
        }
        Ok(t)
    })?;
    table_py(py, &table)
}

// ---------------------------------------------------------------------------------------------
// Result files
// ---------------------------------------------------------------------------------------------

/// A numpy array of `dtype` and `shape` over `bytes` (native byte order), owning them: a
/// writable array on a `bytearray`, one copy of the data, no numpy C API (so the wheel is
/// abi3 and the build shares the root crate's dependencies).
fn array<'py>(py: Python<'py>, bytes: Vec<u8>, dtype: &str, shape: &[usize]) -> PyResult<Bound<'py, PyAny>> {
    let buffer = PyByteArray::new(py, &bytes);
    py.import("numpy")?.call_method1("frombuffer", (buffer, dtype))?.call_method1("reshape", (shape.to_vec(),))
}

/// A float64 numpy array of `shape` holding `values`.
fn floats<'py>(py: Python<'py>, values: &[f64], shape: &[usize]) -> PyResult<Bound<'py, PyAny>> {
    array(py, values.iter().flat_map(|x| x.to_ne_bytes()).collect(), "float64", shape)
}

/// The values and shape of anything numpy reads as a float64 array.
fn floats_of(obj: &Bound<'_, PyAny>) -> PyResult<(Vec<f64>, Vec<usize>)> {
    let np = obj.py().import("numpy")?;
    let a = np.call_method1("ascontiguousarray", (obj, "float64"))?;
    let shape: Vec<usize> = a.getattr("shape")?.extract()?;
    let bytes = a.call_method0("tobytes")?;
    let bytes = bytes.cast::<PyBytes>()?.as_bytes();
    let values = bytes.chunks_exact(8).map(|b| f64::from_ne_bytes(b.try_into().unwrap_or_default())).collect();
    Ok((values, shape))
}

/// The `positions` `[N, 2]` and `diameters` `[N]` of a Python packing.
fn arrays_of(obj: &Bound<'_, PyAny>) -> PyResult<(Vec<[f64; 2]>, Vec<f64>)> {
    let (positions, shape) = floats_of(&obj.getattr("positions")?)?;
    if shape.len() != 2 || shape[1] != 2 {
        return Err(Error::new_err(format!("packing: positions has shape {shape:?} (must be [N, 2])")));
    }
    let (diameters, shape) = floats_of(&obj.getattr("diameters")?)?;
    if shape.len() != 1 {
        return Err(Error::new_err(format!("packing: diameters has shape {shape:?} (must be [N])")));
    }
    Ok((positions.chunks_exact(2).map(|p| [p[0], p[1]]).collect(), diameters))
}

fn positions_py<'py>(py: Python<'py>, c: &Configuration) -> PyResult<Bound<'py, PyAny>> {
    let flat: Vec<f64> = c.positions.iter().flat_map(|p| [p[0], p[1]]).collect();
    floats(py, &flat, &[c.len(), 2])
}

/// A result file's contents: `kind`, `attrs` (its root attributes: physics, counts and the
/// provenance), `series` as `[(name, values, units, long_name, dimension)]` (the dimension is
/// its abscissa where the protocol names one of the same length, its own name for an abscissa,
/// `<name>_index` for a list), `configurations` as `[(name, positions, diameters, box_length,
/// shear_strain)]`, and the `units` and `long_name` of the configurations' datasets.
fn result_py<'py>(py: Python<'py>, r: &ResultFile) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    d.set_item("kind", &r.kind)?;
    let attrs = PyDict::new(py);
    attrs.set_item("kind", &r.kind)?;
    let (prov_attrs, prov_ints) = match &r.provenance {
        Some(p) => (p.attributes(), p.integers()),
        None => Default::default(),
    };
    for (k, v) in r.attributes.iter().chain(prov_attrs.iter()) {
        match v {
            ParameterValue::Number(x) => attrs.set_item(k, x)?,
            ParameterValue::Text(s) => attrs.set_item(k, s)?,
        }
    }
    for (k, v) in r.integers.iter().chain(prov_ints.iter()) {
        attrs.set_item(k, v)?;
    }
    d.set_item("attrs", attrs)?;
    let series = PyList::empty(py);
    for (name, values) in &r.series {
        let described = jamrheo::protocol::series(&r.kind, name);
        let dim = match described.and_then(|s| s.abscissa) {
            Some(a) if a == name => name.clone(),
            Some(a) if r.series.get(a).is_some_and(|x| x.len() == values.len()) => a.to_string(),
            _ => format!("{name}_index"),
        };
        series.append((
            name,
            floats(py, values, &[values.len()])?,
            described.map(|s| s.units),
            described.map(|s| s.long_name),
            dim,
        ))?;
    }
    d.set_item("series", series)?;
    let configurations = PyList::empty(py);
    for (name, c) in &r.configurations {
        configurations.append((
            name,
            positions_py(py, c)?,
            floats(py, &c.diameters, &[c.len()])?,
            c.cell.length(),
            c.cell.strain(),
        ))?;
    }
    d.set_item("configurations", configurations)?;
    d.set_item("configuration_units", "D_S")?;
    d.set_item("positions_long_name", POSITIONS_LONG_NAME)?;
    d.set_item("diameters_long_name", DIAMETERS_LONG_NAME)?;
    Ok(d)
}

/// Reads a result file (`jamrheo::io::read_results`).
#[pyfunction]
fn read_result<'py>(py: Python<'py>, path: PathBuf) -> PyResult<Bound<'py, PyDict>> {
    let r = detached(py, || Ok(read_results(&path)?))?;
    result_py(py, &r)
}

// ---------------------------------------------------------------------------------------------
// Packings
// ---------------------------------------------------------------------------------------------

/// The configuration and potential of a Python packing (`jamrheo.Packing`: attributes
/// `positions` `[N, 2]`, `diameters` `[N]`, `box_length`, `shear_strain`, `alpha`, `epsilon`),
/// checked as a packing file's are.
fn configuration_of(obj: &Bound<'_, PyAny>) -> PyResult<(Configuration, SoftSpherePotential)> {
    let (positions, diameters) = arrays_of(obj)?;
    let potential =
        SoftSpherePotential { alpha: obj.getattr("alpha")?.extract()?, epsilon: obj.getattr("epsilon")?.extract()? };
    let box_length: f64 = obj.getattr("box_length")?.extract()?;
    let shear_strain: f64 = obj.getattr("shear_strain")?.extract()?;
    let cfg = validate_configuration(positions, diameters, box_length, shear_strain, &potential)
        .map_err(|e| Error::new_err(format!("packing: {e}")))?;
    Ok((cfg, potential))
}

/// Observables from a Python dict (the keys of `jamrheo inspect --format json`).
fn observables_of(obj: &Bound<'_, PyAny>) -> PyResult<Observables> {
    let get_f = |k: &str| -> PyResult<f64> { obj.get_item(k)?.extract() };
    let get_n = |k: &str| -> PyResult<usize> { obj.get_item(k)?.extract() };
    Ok(Observables {
        n: get_n("n")?,
        phi: get_f("phi")?,
        box_length: get_f("box_length")?,
        shear_strain: get_f("shear_strain")?,
        energy_per_particle: get_f("energy_per_particle")?,
        shear_stress: get_f("shear_stress")?,
        pressure: get_f("pressure")?,
        mean_force: get_f("mean_force")?,
        max_force: get_f("max_force")?,
        z: get_f("z")?,
        n_rattlers: get_n("n_rattlers")?,
    })
}

fn observables_py<'py>(py: Python<'py>, o: &Observables) -> PyResult<Bound<'py, PyAny>> {
    let v = serde_json::to_value(o).map_err(|e| Error::new_err(e.to_string()))?;
    json_py(py, &v)
}

/// A whole packing file from a Python packing: the configuration as given (not wrapped; the
/// writer checks and wraps it), its metadata, observables and parameters.
fn packing_of(obj: &Bound<'_, PyAny>) -> PyResult<PackingFile> {
    let (positions, diameters) = arrays_of(obj)?;
    let cell = LeesEdwardsBox::new(obj.getattr("box_length")?.extract()?, obj.getattr("shear_strain")?.extract()?);
    let configuration = Configuration { positions, diameters, cell };
    let potential =
        SoftSpherePotential { alpha: obj.getattr("alpha")?.extract()?, epsilon: obj.getattr("epsilon")?.extract()? };
    let observables = obj.getattr("observables")?;
    let observables = if observables.is_none() { None } else { Some(observables_of(&observables)?) };
    let mut parameters = BTreeMap::new();
    let given = obj.getattr("parameters")?;
    if !given.is_none() {
        for (k, v) in given.cast::<PyDict>()?.iter() {
            let key: String = k.extract()?;
            let value = if let Ok(s) = v.extract::<String>() {
                ParameterValue::Text(s)
            } else {
                ParameterValue::Number(v.extract::<f64>()?)
            };
            parameters.insert(key, value);
        }
    }
    Ok(PackingFile {
        configuration,
        potential,
        phi_j: obj.getattr("phi_j")?.extract()?,
        dphi: obj.getattr("dphi")?.extract()?,
        seed: obj.getattr("seed")?.extract()?,
        observables,
        parameters,
    })
}

/// A packing file as the keywords of `jamrheo.Packing`.
fn packing_py<'py>(py: Python<'py>, p: &PackingFile) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    let c = &p.configuration;
    d.set_item("positions", positions_py(py, c)?)?;
    d.set_item("diameters", floats(py, &c.diameters, &[c.len()])?)?;
    d.set_item("box_length", c.cell.length())?;
    d.set_item("shear_strain", c.cell.strain())?;
    d.set_item("alpha", p.potential.alpha)?;
    d.set_item("epsilon", p.potential.epsilon)?;
    d.set_item("phi_j", p.phi_j)?;
    d.set_item("dphi", p.dphi)?;
    d.set_item("seed", p.seed)?;
    match &p.observables {
        Some(o) => d.set_item("observables", observables_py(py, o)?)?,
        None => d.set_item("observables", py.None())?,
    }
    let parameters = PyDict::new(py);
    for (k, v) in &p.parameters {
        match v {
            ParameterValue::Number(x) => parameters.set_item(k, x)?,
            ParameterValue::Text(s) => parameters.set_item(k, s)?,
        }
    }
    d.set_item("parameters", parameters)?;
    Ok(d)
}

/// Reads a packing file (docs/packing-format.md) as the keywords of `jamrheo.Packing`.
#[pyfunction(name = "read_packing")]
fn read_packing_py<'py>(py: Python<'py>, path: PathBuf) -> PyResult<Bound<'py, PyDict>> {
    let p = detached(py, || Ok(read_packing(&path)?))?;
    packing_py(py, &p)
}

/// Writes a packing file (atomically; refused as the reader would refuse it).
#[pyfunction(name = "write_packing")]
fn write_packing_py(py: Python<'_>, path: PathBuf, packing: &Bound<'_, PyAny>) -> PyResult<()> {
    let p = packing_of(packing)?;
    detached(py, || Ok(write_packing(&path, &p)?))
}

// ---------------------------------------------------------------------------------------------
// The kernel
// ---------------------------------------------------------------------------------------------

/// One force evaluation from a fresh neighbour list (as `jamrheo inspect`): energy (total),
/// shear stress, pressure and the forces `[N, 2]`.
#[pyfunction]
fn evaluate<'py>(py: Python<'py>, packing: &Bound<'py, PyAny>) -> PyResult<(f64, f64, f64, Bound<'py, PyAny>)> {
    let (cfg, potential) = configuration_of(packing)?;
    let (ev, forces) = detached(py, || {
        let mut interaction = Interaction::new(potential);
        let mut forces = vec![[0.0; 2]; cfg.len()];
        let ev = interaction.evaluate(&cfg, &mut forces);
        Ok((ev, forces))
    })?;
    let flat: Vec<f64> = forces.iter().flat_map(|f| [f[0], f[1]]).collect();
    Ok((ev.energy, ev.shear_stress, ev.pressure, floats(py, &flat, &[cfg.len(), 2])?))
}

/// Every observable of a packing (`jamrheo inspect --format json`).
#[pyfunction]
fn observables<'py>(py: Python<'py>, packing: &Bound<'py, PyAny>) -> PyResult<Bound<'py, PyAny>> {
    let (cfg, potential) = configuration_of(packing)?;
    let o = detached(py, || Ok(Interaction::new(potential).observables(&cfg)))?;
    observables_py(py, &o)
}

/// `jamrheo minimize`: FIRE to mean |F| < tolerance; the minimum as a packing (observables
/// recomputed, the parameters the command writes) and the iterations.
#[pyfunction]
#[pyo3(signature = (packing, shear_stabilize=false, tolerance=1e-14, max_iterations=20_000_000))]
fn minimize<'py>(
    py: Python<'py>,
    packing: &Bound<'py, PyAny>,
    shear_stabilize: bool,
    tolerance: f64,
    max_iterations: u64,
) -> PyResult<(Bound<'py, PyDict>, u64)> {
    let mut p = packing_of(packing)?;
    let (cfg, potential) = configuration_of(packing)?;
    p.configuration = cfg;
    p.potential = potential;
    let (p, iterations) = detached(py, move || {
        if !(tolerance > 0.0 && tolerance <= 1.0) {
            bail!("tolerance = {tolerance} is out of range (allowed: 0 < tolerance ≤ 1)");
        }
        if max_iterations == 0 {
            bail!("max_iterations = 0 is out of range (allowed: ≥ 1)");
        }
        let params = FireParameters {
            shear_stabilization: shear_stabilize,
            mean_force_tolerance: tolerance,
            shear_stress_tolerance: tolerance,
            max_iterations,
            ..FireParameters::default()
        };
        let mut interaction = Interaction::new(p.potential);
        let minimum = Fire::new().minimize(&mut interaction, &mut p.configuration, &params).context("minimizing")?;
        p.observables = Some(interaction.observables(&p.configuration));
        p.parameters.insert("protocol".into(), ParameterValue::Text("minimize".into()));
        p.parameters.insert("fire_iterations".into(), ParameterValue::Number(minimum.iterations as f64));
        p.parameters
            .insert("shear_stabilization".into(), ParameterValue::Number(if shear_stabilize { 1.0 } else { 0.0 }));
        Ok((p, minimum.iterations))
    })?;
    Ok((packing_py(py, &p)?, iterations))
}

/// `jamrheo step`: step-strain relaxation of a packing (in memory, no checkpoints); the
/// result file's contents, written to `out` too when given.
#[pyfunction]
#[pyo3(signature = (packing, strain, t_max=None, dt=None, integrator=None, tolerance=None, out=None))]
#[allow(clippy::too_many_arguments)]
fn step<'py>(
    py: Python<'py>,
    packing: &Bound<'py, PyAny>,
    strain: f64,
    t_max: Option<f64>,
    dt: Option<f64>,
    integrator: Option<String>,
    tolerance: Option<f64>,
    out: Option<PathBuf>,
) -> PyResult<Bound<'py, PyDict>> {
    let (cfg, potential) = configuration_of(packing)?;
    let record = detached(py, move || {
        let mut parameters = StepParameters::new(strain);
        parameters.potential = potential;
        if let Some(t) = t_max {
            parameters.t_max = t;
        }
        if let Some(d) = dt {
            parameters.dt = d;
        }
        match Integrator::parse("integrator", integrator.as_deref().unwrap_or("euler"))? {
            Integrator::Rkc => parameters = parameters.with_rkc(tolerance),
            Integrator::Euler => parameters.tolerance = tolerance,
        }
        parameters.validate()?;
        let result = jamrheo::protocol::run(StepState::new(parameters, cfg), &mut NoProgress)?;
        let record = step_record(&result);
        write_out(out.as_deref(), &record)?;
        Ok(record)
    })?;
    result_py(py, &record)
}

/// `jamrheo aqs`: quasi-static shear of a packing up to `strain_max` (in memory); the result
/// file's contents, written to `out` too when given.
#[pyfunction]
#[pyo3(signature = (packing, strain_max, out=None))]
fn aqs<'py>(
    py: Python<'py>,
    packing: &Bound<'py, PyAny>,
    strain_max: f64,
    out: Option<PathBuf>,
) -> PyResult<Bound<'py, PyDict>> {
    let (cfg, potential) = configuration_of(packing)?;
    let record = detached(py, move || {
        let parameters = AqsParameters { gamma_max: strain_max, potential, ..AqsParameters::default() };
        parameters.validate()?;
        let result = jamrheo::protocol::run(AqsState::new(parameters, cfg), &mut NoProgress)?;
        let record = aqs_record(&result);
        write_out(out.as_deref(), &record)?;
        Ok(record)
    })?;
    result_py(py, &record)
}

fn write_out(out: Option<&Path>, record: &ResultFile) -> Result<()> {
    if let Some(path) = out {
        write_results(path, record)?;
    }
    Ok(())
}

/// The library's version and its kernel's (part of every job key).
#[pyfunction]
fn versions() -> (&'static str, &'static str, &'static str) {
    (env!("CARGO_PKG_VERSION"), jamrheo::KERNEL_VERSION, jamrheo::io::results::build_git_commit())
}

#[pymodule]
fn _native(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add("Error", m.py().get_type::<Error>())?;
    m.add_function(wrap_pyfunction!(check_store, m)?)?;
    m.add_function(wrap_pyfunction!(query_table, m)?)?;
    m.add_function(wrap_pyfunction!(export_table, m)?)?;
    m.add_function(wrap_pyfunction!(job_table, m)?)?;
    m.add_function(wrap_pyfunction!(read_result, m)?)?;
    m.add_function(wrap_pyfunction!(read_packing_py, m)?)?;
    m.add_function(wrap_pyfunction!(write_packing_py, m)?)?;
    m.add_function(wrap_pyfunction!(evaluate, m)?)?;
    m.add_function(wrap_pyfunction!(observables, m)?)?;
    m.add_function(wrap_pyfunction!(minimize, m)?)?;
    m.add_function(wrap_pyfunction!(step, m)?)?;
    m.add_function(wrap_pyfunction!(aqs, m)?)?;
    m.add_function(wrap_pyfunction!(versions, m)?)?;
    Ok(())
}
