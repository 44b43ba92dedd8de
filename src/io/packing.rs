//! The HDF5 packing file (format version 1, specified in `docs/packing-format.md`): one
//! configuration (datasets `positions` `[N, 2]` and `diameters` `[N]`), its box and potential
//! (required root attributes), and optionally its observables, jamming metadata and free-form
//! protocol parameters (optional root attributes).
//!
//! This module owns the mapping between [`PackingFile`] and the file, and the validation of
//! both directions: [`read_packing`] accepts any file that satisfies the specification (also
//! ones written by other tools, e.g. h5py, whatever the integer width of their attributes) and
//! answers every other input with a [`PackingError`] naming the file and the field, never a
//! panic; [`write_packing`] refuses a packing that the reader would refuse, and replaces the
//! target atomically (temporary file in the same directory, then rename).

use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use hdf5::types::{FixedAscii, FixedUnicode, TypeDescriptor, VarLenAscii, VarLenUnicode};
use serde::{Deserialize, Serialize};
use thiserror::Error;

use crate::kernel::interaction::DEFAULT_SKIN;
use crate::kernel::{Configuration, LeesEdwardsBox, Observables, SoftSpherePotential};

/// The format version this build reads and writes (root attribute `format_version`).
pub const FORMAT_VERSION: i64 = 1;

/// Dataset of particle positions, float64 `[N, 2]`.
const POSITIONS: &str = "positions";
/// Dataset of particle diameters, float64 `[N]`.
const DIAMETERS: &str = "diameters";

const FORMAT_VERSION_ATTR: &str = "format_version";
const BOX_LENGTH: &str = "box_length";
const SHEAR_STRAIN: &str = "shear_strain";
const ALPHA: &str = "alpha";
const EPSILON: &str = "epsilon";
const PHI_J: &str = "phi_j";
const DPHI: &str = "dphi";
const SEED: &str = "seed";
const PHI: &str = "phi";
const ENERGY_PER_PARTICLE: &str = "energy_per_particle";
const SHEAR_STRESS: &str = "shear_stress";
const PRESSURE: &str = "pressure";
const MEAN_FORCE: &str = "mean_force";
const MAX_FORCE: &str = "max_force";
const Z: &str = "z";
const N_RATTLERS: &str = "n_rattlers";

/// Root attribute names with a meaning in format version 1; no protocol parameter may use one.
const RESERVED_ATTRIBUTES: [&str; 16] = [
    FORMAT_VERSION_ATTR,
    BOX_LENGTH,
    SHEAR_STRAIN,
    ALPHA,
    EPSILON,
    PHI_J,
    DPHI,
    SEED,
    PHI,
    ENERGY_PER_PARTICLE,
    SHEAR_STRESS,
    PRESSURE,
    MEAN_FORCE,
    MAX_FORCE,
    Z,
    N_RATTLERS,
];

/// Largest integer magnitude that converts to `f64` exactly (2⁵³).
const EXACT_INTEGER_LIMIT: i128 = 1 << 53;

/// Longest fixed-length string attribute read into [`PackingFile::parameters`] (bytes).
const MAX_FIXED_STRING: usize = 1024;

/// Everything a packing file holds.
#[derive(Clone, Debug, PartialEq)]
pub struct PackingFile {
    /// Positions, diameters, box side and strain.
    pub configuration: Configuration,
    /// Pair potential (`alpha`, `epsilon`).
    pub potential: SoftSpherePotential,
    /// Jamming packing fraction `φ_J` of the packing's protocol, where known.
    pub phi_j: Option<f64>,
    /// Distance to jamming `Δφ = φ − φ_J`, where known.
    pub dphi: Option<f64>,
    /// Seed of the random initial configuration, where known.
    pub seed: Option<u64>,
    /// Observables as written (None when reading a file that lacks them); writers pass Some.
    pub observables: Option<Observables>,
    /// Extra protocol parameters, written as root attributes (f64 or string), sorted by key.
    pub parameters: BTreeMap<String, ParameterValue>,
}

/// The value of a free-form protocol parameter: a root attribute of type float64 or string.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(untagged)]
pub enum ParameterValue {
    /// A float64 attribute (an integer attribute of another tool is read as its exact value).
    Number(f64),
    /// A string attribute (written as variable-length UTF-8).
    Text(String),
}

/// Why a packing file could not be read or written: the file and what is wrong with it. Every
/// message is one line, `packing file {path}: {kind}`, that names the file and, where there is
/// one, the field and what it must be.
#[derive(Clone, Debug, Error, PartialEq)]
#[error("packing file {}: {kind}", .path.display())]
pub struct PackingError {
    /// The file.
    pub path: PathBuf,
    /// What is wrong with it.
    pub kind: PackingErrorKind,
}

/// What is wrong with a packing file (see [`PackingError`]).
#[derive(Clone, Debug, Error, PartialEq)]
pub enum PackingErrorKind {
    /// The file to read does not exist.
    #[error("no such file")]
    NotFound,
    /// The file exists but the HDF5 library cannot open it (not HDF5, truncated, a directory …).
    #[error("cannot open as HDF5: {message}")]
    NotHdf5 {
        /// What the HDF5 library (or the OS) said.
        message: String,
    },
    /// A required dataset or attribute is absent.
    #[error("required {field} is missing")]
    Missing {
        /// E.g. `attribute 'alpha'` or `dataset 'positions'`.
        field: String,
    },
    /// A dataset or attribute has a type the format does not allow.
    #[error("{field} has type {found} (must be {expected})")]
    WrongType {
        /// E.g. `attribute 'box_length'`.
        field: String,
        /// The type found.
        found: String,
        /// The type required.
        expected: String,
    },
    /// A dataset or attribute has the wrong shape.
    #[error("{field} has shape {found} (must be {expected})")]
    WrongShape {
        /// E.g. `dataset 'positions'`.
        field: String,
        /// The shape found, e.g. `[32, 3]`.
        found: String,
        /// The shape required.
        expected: String,
    },
    /// `positions` and `diameters` disagree on the number of particles.
    #[error("N mismatch: positions has N={positions} rows, diameters has {diameters}")]
    NMismatch {
        /// Rows of `positions`.
        positions: usize,
        /// Length of `diameters`.
        diameters: usize,
    },
    /// A value is NaN, infinite or outside its allowed range.
    #[error("{field} = {value} is out of range (must be {requirement})")]
    OutOfRange {
        /// E.g. `attribute 'box_length'` or `dataset 'diameters' entry 3`.
        field: String,
        /// The offending value as text.
        value: String,
        /// The allowed range.
        requirement: String,
    },
    /// The file declares a format version this build cannot read.
    #[error("format_version = {found} is not supported (this build reads {FORMAT_VERSION})")]
    UnsupportedVersion {
        /// The version found.
        found: String,
    },
    /// The box is too small for the neighbour list: `L` must exceed `2 (max D + skin)`.
    #[error("attribute 'box_length' = {box_length} is too small for the largest diameter {max_diameter} (L must exceed 2*(max diameter + {skin}) = {minimum})")]
    BoxTooSmall {
        /// The box side `L`.
        box_length: f64,
        /// The largest diameter.
        max_diameter: f64,
        /// The neighbour-list skin used in the bound.
        skin: f64,
        /// `2 (max D + skin)`.
        minimum: f64,
    },
    /// A packing to be written is inconsistent (observables of another configuration, a
    /// parameter named like a reserved attribute, …).
    #[error("{message}")]
    Invalid {
        /// What is wrong.
        message: String,
    },
    /// The HDF5 library failed while reading or writing a file that could be opened.
    #[error("HDF5 error while {context}: {message}")]
    Hdf5 {
        /// What was being done.
        context: String,
        /// What the HDF5 library said.
        message: String,
    },
    /// A file-system operation of the atomic write failed.
    #[error("{context}: {message}")]
    Io {
        /// What was being done.
        context: String,
        /// What the OS said.
        message: String,
    },
}

/// Builds errors that name one file.
#[derive(Clone, Copy)]
struct Ctx<'a> {
    path: &'a Path,
}

impl Ctx<'_> {
    fn error(&self, kind: PackingErrorKind) -> PackingError {
        PackingError { path: self.path.to_path_buf(), kind }
    }

    fn hdf5(&self, context: &str, err: hdf5::Error) -> PackingError {
        self.error(PackingErrorKind::Hdf5 { context: context.into(), message: one_line(&err) })
    }

    fn io(&self, context: &str, err: std::io::Error) -> PackingError {
        self.error(PackingErrorKind::Io { context: context.into(), message: err.to_string() })
    }

    fn missing(&self, field: String) -> PackingError {
        self.error(PackingErrorKind::Missing { field })
    }

    fn wrong_type(&self, field: String, found: String, expected: &str) -> PackingError {
        self.error(PackingErrorKind::WrongType { field, found, expected: expected.into() })
    }

    fn out_of_range(&self, field: String, value: String, requirement: &str) -> PackingError {
        self.error(PackingErrorKind::OutOfRange { field, value, requirement: requirement.into() })
    }

    fn invalid(&self, message: String) -> PackingError {
        self.error(PackingErrorKind::Invalid { message })
    }
}

/// HDF5 error stacks can span lines; messages of this module are one line.
fn one_line(err: &dyn std::fmt::Display) -> String {
    err.to_string().split_whitespace().collect::<Vec<_>>().join(" ")
}

fn attr_field(name: &str) -> String {
    format!("attribute '{name}'")
}

fn dataset_field(name: &str) -> String {
    format!("dataset '{name}'")
}

fn shape_text(shape: &[usize]) -> String {
    let mut s = String::from("[");
    for (i, d) in shape.iter().enumerate() {
        if i > 0 {
            s.push_str(", ");
        }
        let _ = write!(s, "{d}");
    }
    s.push(']');
    s
}

// ---------------------------------------------------------------------------------------------
// Validation shared by reading and writing
// ---------------------------------------------------------------------------------------------

/// Checks a value that must be finite and satisfy `ok`.
fn check_f64(
    ctx: Ctx,
    name: &str,
    value: f64,
    ok: impl Fn(f64) -> bool,
    requirement: &str,
) -> Result<f64, PackingError> {
    if value.is_finite() && ok(value) {
        Ok(value)
    } else {
        Err(ctx.out_of_range(attr_field(name), value.to_string(), requirement))
    }
}

/// Validates the configuration and potential; returns the configuration with its positions
/// wrapped into `[0, L)²`.
fn validated_configuration(
    ctx: Ctx,
    positions: Vec<[f64; 2]>,
    diameters: Vec<f64>,
    box_length: f64,
    shear_strain: f64,
    potential: &SoftSpherePotential,
) -> Result<Configuration, PackingError> {
    if positions.len() != diameters.len() {
        return Err(ctx.error(PackingErrorKind::NMismatch { positions: positions.len(), diameters: diameters.len() }));
    }
    if positions.is_empty() {
        return Err(ctx.error(PackingErrorKind::WrongShape {
            field: dataset_field(POSITIONS),
            found: "[0, 2]".into(),
            expected: "[N, 2] with N >= 1".into(),
        }));
    }
    check_f64(ctx, BOX_LENGTH, box_length, |l| l > 0.0, "finite and > 0")?;
    check_f64(ctx, SHEAR_STRAIN, shear_strain, |_| true, "finite")?;
    check_f64(ctx, ALPHA, potential.alpha, |a| a > 1.0, "finite and > 1")?;
    check_f64(ctx, EPSILON, potential.epsilon, |e| e > 0.0, "finite and > 0")?;
    let mut max_diameter: f64 = 0.0;
    for (j, &d) in diameters.iter().enumerate() {
        if !(d.is_finite() && d > 0.0) {
            return Err(ctx.out_of_range(format!("dataset '{DIAMETERS}' entry {j}"), d.to_string(), "finite and > 0"));
        }
        max_diameter = max_diameter.max(d);
    }
    let minimum = 2.0 * (max_diameter + DEFAULT_SKIN);
    // both sides are finite here: L and every diameter were checked above
    if box_length <= minimum {
        return Err(ctx.error(PackingErrorKind::BoxTooSmall { box_length, max_diameter, skin: DEFAULT_SKIN, minimum }));
    }
    for (j, p) in positions.iter().enumerate() {
        if !(p[0].is_finite() && p[1].is_finite()) {
            return Err(ctx.out_of_range(
                format!("dataset '{POSITIONS}' row {j}"),
                format!("[{}, {}]", p[0], p[1]),
                "finite",
            ));
        }
    }
    let cell = LeesEdwardsBox::new(box_length, shear_strain);
    let configuration = Configuration::new(positions.clone(), diameters, cell);
    // Positions far outside the box (|x| ≫ L / ε_machine) cannot be wrapped accurately.
    for (j, w) in configuration.positions.iter().enumerate() {
        let inside = |v: f64| v.is_finite() && (0.0..box_length).contains(&v);
        if !(inside(w[0]) && inside(w[1])) {
            return Err(ctx.out_of_range(
                format!("dataset '{POSITIONS}' row {j}"),
                format!("[{}, {}]", positions[j][0], positions[j][1]),
                "finite and close enough to the box to wrap into [0, box_length)",
            ));
        }
    }
    Ok(configuration)
}

/// Checks a configuration and potential made in memory (the Python interface's packings) as
/// [`read_packing`] checks a file's: the shapes, ranges and box size of
/// docs/packing-format.md. Returns the configuration with its positions wrapped into `[0, L)²`.
pub fn validate_configuration(
    positions: Vec<[f64; 2]>,
    diameters: Vec<f64>,
    box_length: f64,
    shear_strain: f64,
    potential: &SoftSpherePotential,
) -> Result<Configuration, PackingErrorKind> {
    let ctx = Ctx { path: Path::new("") };
    validated_configuration(ctx, positions, diameters, box_length, shear_strain, potential).map_err(|e| e.kind)
}

/// Validates the parts of a packing that only the writer sees.
fn validate_for_writing(ctx: Ctx, packing: &PackingFile) -> Result<Configuration, PackingError> {
    let cfg = &packing.configuration;
    let configuration = validated_configuration(
        ctx,
        cfg.positions.clone(),
        cfg.diameters.clone(),
        cfg.cell.length(),
        cfg.cell.strain(),
        &packing.potential,
    )?;
    if let Some(phi_j) = packing.phi_j {
        check_f64(ctx, PHI_J, phi_j, |p| p > 0.0, "finite and > 0")?;
    }
    if let Some(dphi) = packing.dphi {
        check_f64(ctx, DPHI, dphi, |_| true, "finite")?;
    }
    if let Some(obs) = &packing.observables {
        // Compare bit patterns: the reader rebuilds these three fields from the configuration.
        if obs.n != cfg.len()
            || obs.box_length.to_bits() != cfg.cell.length().to_bits()
            || obs.shear_strain.to_bits() != cfg.cell.strain().to_bits()
        {
            return Err(ctx.invalid(format!(
                "observables describe another configuration (n = {}, box_length = {}, \
                 shear_strain = {}; the configuration has N = {}, box_length = {}, \
                 shear_strain = {})",
                obs.n,
                obs.box_length,
                obs.shear_strain,
                cfg.len(),
                cfg.cell.length(),
                cfg.cell.strain()
            )));
        }
    }
    for (key, value) in &packing.parameters {
        if key.is_empty() || key.contains('\0') {
            return Err(ctx.invalid(format!(
                "parameter name {key:?} is not a valid attribute name (must be non-empty, \
                 without NUL)"
            )));
        }
        if RESERVED_ATTRIBUTES.contains(&key.as_str()) {
            return Err(ctx.invalid(format!("parameter '{key}' collides with the reserved attribute of the same name")));
        }
        match value {
            ParameterValue::Number(v) if !v.is_finite() => {
                return Err(ctx.out_of_range(format!("parameter '{key}'"), v.to_string(), "finite"));
            }
            ParameterValue::Text(s) if s.contains('\0') => {
                return Err(ctx.invalid(format!("parameter '{key}' contains a NUL character")));
            }
            _ => {}
        }
    }
    Ok(configuration)
}

// ---------------------------------------------------------------------------------------------
// Reading
// ---------------------------------------------------------------------------------------------

/// A root attribute as found in the file.
#[derive(Clone, Debug)]
enum Raw {
    /// Any signed or unsigned integer type.
    Int(i128),
    /// Any floating-point type.
    Float(f64),
    /// Any string type.
    Text(String),
    /// Anything else; the text describes what was found.
    Other(String),
}

impl Raw {
    fn type_name(&self) -> String {
        match self {
            Raw::Int(_) => "integer".into(),
            Raw::Float(_) => "float".into(),
            Raw::Text(_) => "string".into(),
            Raw::Other(s) => s.clone(),
        }
    }
}

/// Reads the single element of a scalar (or one-element) attribute; `Err` only for HDF5
/// failures, an unsupported type or shape is `Raw::Other`.
fn read_raw_attr(attr: &hdf5::Attribute) -> hdf5::Result<Raw> {
    let space = attr.space()?;
    let size = space.size();
    if space.is_null() || size != 1 {
        let shape = if space.is_null() {
            "null dataspace (empty)".into()
        } else {
            format!("array of shape {}", shape_text(&space.shape()))
        };
        return Ok(Raw::Other(shape));
    }
    let descriptor = match attr.dtype().and_then(|t| t.to_descriptor()) {
        Ok(d) => d,
        Err(_) => return Ok(Raw::Other("unsupported HDF5 type".into())),
    };
    fn first<T>(v: Vec<T>) -> hdf5::Result<T> {
        v.into_iter().next().ok_or_else(|| hdf5::Error::from("attribute has no element"))
    }
    fn text(bytes: &[u8]) -> Raw {
        match std::str::from_utf8(bytes) {
            Ok(s) => Raw::Text(s.to_owned()),
            Err(_) => Raw::Other("string that is not valid UTF-8".into()),
        }
    }
    let reader = attr.as_reader();
    Ok(match descriptor {
        TypeDescriptor::Integer(_) => Raw::Int(first(reader.read_raw::<i64>()?)?.into()),
        TypeDescriptor::Unsigned(_) => Raw::Int(first(reader.read_raw::<u64>()?)?.into()),
        TypeDescriptor::Float(_) => Raw::Float(first(reader.read_raw::<f64>()?)?),
        TypeDescriptor::VarLenUnicode => text(first(reader.read_raw::<VarLenUnicode>()?)?.as_bytes()),
        TypeDescriptor::VarLenAscii => text(first(reader.read_raw::<VarLenAscii>()?)?.as_bytes()),
        TypeDescriptor::FixedAscii(n) if n <= MAX_FIXED_STRING => {
            text(first(reader.read_raw::<FixedAscii<MAX_FIXED_STRING>>()?)?.as_bytes())
        }
        TypeDescriptor::FixedUnicode(n) if n <= MAX_FIXED_STRING => {
            text(first(reader.read_raw::<FixedUnicode<MAX_FIXED_STRING>>()?)?.as_bytes())
        }
        other => Raw::Other(format!("{other}")),
    })
}

/// The root attributes of an open file.
struct Attributes<'a> {
    ctx: Ctx<'a>,
    values: BTreeMap<String, Raw>,
}

impl Attributes<'_> {
    fn get(&self, name: &str) -> Option<&Raw> {
        self.values.get(name)
    }

    fn f64_opt(&self, name: &str) -> Result<Option<f64>, PackingError> {
        match self.get(name) {
            None => Ok(None),
            Some(Raw::Float(v)) => Ok(Some(*v)),
            Some(Raw::Int(i)) if i.abs() <= EXACT_INTEGER_LIMIT => Ok(Some(*i as f64)),
            Some(Raw::Int(i)) => Err(self.ctx.out_of_range(
                attr_field(name),
                i.to_string(),
                "a float64, or an integer of magnitude <= 2^53",
            )),
            Some(other) => Err(self.ctx.wrong_type(attr_field(name), other.type_name(), "float64")),
        }
    }

    fn f64_req(&self, name: &str) -> Result<f64, PackingError> {
        self.f64_opt(name)?.ok_or_else(|| self.ctx.missing(attr_field(name)))
    }

    /// An integer attribute; integral floats of magnitude ≤ 2⁵³ are accepted too.
    fn int_opt(&self, name: &str) -> Result<Option<i128>, PackingError> {
        match self.get(name) {
            None => Ok(None),
            Some(Raw::Int(i)) => Ok(Some(*i)),
            Some(Raw::Float(v)) if v.fract() == 0.0 && v.abs() <= EXACT_INTEGER_LIMIT as f64 => Ok(Some(*v as i128)),
            Some(other) => Err(self.ctx.wrong_type(attr_field(name), other.type_name(), "integer")),
        }
    }

    fn u64_opt(&self, name: &str) -> Result<Option<u64>, PackingError> {
        match self.int_opt(name)? {
            None => Ok(None),
            Some(i) => u64::try_from(i)
                .map(Some)
                .map_err(|_| self.ctx.out_of_range(attr_field(name), i.to_string(), "an integer in [0, 2^64)")),
        }
    }
}

/// Opens a dataset and reads it as float64 after checking its type and shape.
fn read_f64_dataset(
    ctx: Ctx,
    file: &hdf5::File,
    name: &str,
    shape_ok: impl Fn(&[usize]) -> bool,
    expected_shape: &str,
) -> Result<(Vec<usize>, Vec<f64>), PackingError> {
    if !file.link_exists(name) {
        return Err(ctx.missing(dataset_field(name)));
    }
    let ds = file.dataset(name).map_err(|e| {
        ctx.wrong_type(dataset_field(name), format!("non-dataset object ({})", one_line(&e)), "float64 dataset")
    })?;
    let found = ds.dtype().and_then(|t| t.to_descriptor());
    match found {
        Ok(TypeDescriptor::Float(hdf5::types::FloatSize::U8)) => {}
        Ok(other) => return Err(ctx.wrong_type(dataset_field(name), other.to_string(), "float64")),
        Err(_) => return Err(ctx.wrong_type(dataset_field(name), "unsupported HDF5 type".into(), "float64")),
    }
    let space = ds.space().map_err(|e| ctx.hdf5(&format!("reading the shape of '{name}'"), e))?;
    let shape = space.shape();
    if space.is_null() || !shape_ok(&shape) {
        let found = if space.is_null() { "empty (null dataspace)".into() } else { shape_text(&shape) };
        return Err(ctx.error(PackingErrorKind::WrongShape {
            field: dataset_field(name),
            found,
            expected: expected_shape.into(),
        }));
    }
    let data = ds.read_raw::<f64>().map_err(|e| ctx.hdf5(&format!("reading '{name}'"), e))?;
    Ok((shape, data))
}

/// Reads and validates a packing file (format version 1). Positions are wrapped into the box;
/// observables are read as stored (never recomputed) when all of them are present, else None.
/// Root attributes that are not part of the format go into [`PackingFile::parameters`] when
/// they are scalar floats, exactly representable integers or strings, and are skipped
/// otherwise.
///
/// # Errors
/// A [`PackingError`] naming the file and the field for every input that does not satisfy the
/// specification; the function does not panic on any input.
pub fn read_packing(path: &Path) -> Result<PackingFile, PackingError> {
    let ctx = Ctx { path };
    match std::fs::metadata(path) {
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => {
            return Err(ctx.error(PackingErrorKind::NotFound));
        }
        Err(e) => return Err(ctx.error(PackingErrorKind::NotHdf5 { message: e.to_string() })),
        Ok(m) if m.is_dir() => {
            return Err(ctx.error(PackingErrorKind::NotHdf5 { message: "is a directory".into() }));
        }
        Ok(_) => {}
    }
    let file = hdf5::File::open(path).map_err(|e| ctx.error(PackingErrorKind::NotHdf5 { message: one_line(&e) }))?;

    let names = file.attr_names().map_err(|e| ctx.hdf5("listing the root attributes", e))?;
    let mut values = BTreeMap::new();
    for name in names {
        let raw = match file.attr(&name) {
            Ok(attr) => read_raw_attr(&attr).map_err(|e| ctx.hdf5(&format!("reading attribute '{name}'"), e))?,
            Err(e) => Raw::Other(format!("unreadable attribute ({})", one_line(&e))),
        };
        values.insert(name, raw);
    }
    let attrs = Attributes { ctx, values };

    // The version first: a file of another version is not blamed for fields it may lack.
    match attrs.get(FORMAT_VERSION_ATTR) {
        None => return Err(ctx.missing(attr_field(FORMAT_VERSION_ATTR))),
        Some(Raw::Text(s)) => {
            return Err(ctx.wrong_type(attr_field(FORMAT_VERSION_ATTR), format!("string {s:?}"), "integer"))
        }
        Some(_) => {}
    }
    let version = attrs.int_opt(FORMAT_VERSION_ATTR)?.unwrap_or_default();
    if version != i128::from(FORMAT_VERSION) {
        return Err(ctx.error(PackingErrorKind::UnsupportedVersion { found: version.to_string() }));
    }

    let (pshape, flat) =
        read_f64_dataset(ctx, &file, POSITIONS, |s| s.len() == 2 && s[1] == 2 && s[0] >= 1, "[N, 2] with N >= 1")?;
    let (dshape, diameters) = read_f64_dataset(ctx, &file, DIAMETERS, |s| s.len() == 1, "[N]")?;
    if pshape[0] != dshape[0] || flat.len() != 2 * diameters.len() {
        return Err(ctx.error(PackingErrorKind::NMismatch { positions: pshape[0], diameters: dshape[0] }));
    }
    let positions: Vec<[f64; 2]> = flat.chunks_exact(2).map(|c| [c[0], c[1]]).collect();

    let box_length = attrs.f64_req(BOX_LENGTH)?;
    let shear_strain = attrs.f64_req(SHEAR_STRAIN)?;
    let potential = SoftSpherePotential { alpha: attrs.f64_req(ALPHA)?, epsilon: attrs.f64_req(EPSILON)? };
    let configuration = validated_configuration(ctx, positions, diameters, box_length, shear_strain, &potential)?;

    let phi_j = attrs.f64_opt(PHI_J)?;
    if let Some(v) = phi_j {
        check_f64(ctx, PHI_J, v, |p| p > 0.0, "finite and > 0")?;
    }
    let dphi = attrs.f64_opt(DPHI)?;
    if let Some(v) = dphi {
        check_f64(ctx, DPHI, v, |_| true, "finite")?;
    }
    let seed = attrs.u64_opt(SEED)?;

    let phi = attrs.f64_opt(PHI)?;
    let energy_per_particle = attrs.f64_opt(ENERGY_PER_PARTICLE)?;
    let shear_stress = attrs.f64_opt(SHEAR_STRESS)?;
    let pressure = attrs.f64_opt(PRESSURE)?;
    let mean_force = attrs.f64_opt(MEAN_FORCE)?;
    let max_force = attrs.f64_opt(MAX_FORCE)?;
    let z = attrs.f64_opt(Z)?;
    let n_rattlers = match attrs.int_opt(N_RATTLERS)? {
        None => None,
        Some(i) => Some(
            usize::try_from(i)
                .map_err(|_| ctx.out_of_range(attr_field(N_RATTLERS), i.to_string(), "an integer >= 0"))?,
        ),
    };
    let observables = match (phi, energy_per_particle, shear_stress, pressure, mean_force, max_force, z, n_rattlers) {
        (
            Some(phi),
            Some(energy_per_particle),
            Some(shear_stress),
            Some(pressure),
            Some(mean_force),
            Some(max_force),
            Some(z),
            Some(n_rattlers),
        ) => Some(Observables {
            n: configuration.len(),
            phi,
            box_length: configuration.cell.length(),
            shear_strain: configuration.cell.strain(),
            energy_per_particle,
            shear_stress,
            pressure,
            mean_force,
            max_force,
            z,
            n_rattlers,
        }),
        _ => None,
    };

    let mut parameters = BTreeMap::new();
    for (name, raw) in &attrs.values {
        if RESERVED_ATTRIBUTES.contains(&name.as_str()) {
            continue;
        }
        let value = match raw {
            Raw::Float(v) => ParameterValue::Number(*v),
            Raw::Int(i) if i.abs() <= EXACT_INTEGER_LIMIT => ParameterValue::Number(*i as f64),
            Raw::Text(s) => ParameterValue::Text(s.clone()),
            _ => continue,
        };
        parameters.insert(name.clone(), value);
    }

    Ok(PackingFile { configuration, potential, phi_j, dphi, seed, observables, parameters })
}

// ---------------------------------------------------------------------------------------------
// Writing
// ---------------------------------------------------------------------------------------------

fn write_attr<T: hdf5::H5Type>(file: &hdf5::File, name: &str, value: &T) -> hdf5::Result<()> {
    file.new_attr::<T>().shape(()).create(name)?.write_scalar(value)
}

fn write_contents(tmp: &Path, packing: &PackingFile) -> hdf5::Result<()> {
    let file = hdf5::File::create(tmp)?;
    {
        let cfg = &packing.configuration;
        let n = cfg.len();
        let flat: Vec<f64> = cfg.positions.iter().flat_map(|p| [p[0], p[1]]).collect();
        file.new_dataset::<f64>().shape([n, 2]).create(POSITIONS)?.write_raw(flat.as_slice())?;
        file.new_dataset::<f64>().shape([n]).create(DIAMETERS)?.write_raw(cfg.diameters.as_slice())?;

        write_attr(&file, FORMAT_VERSION_ATTR, &FORMAT_VERSION)?;
        write_attr(&file, BOX_LENGTH, &cfg.cell.length())?;
        write_attr(&file, SHEAR_STRAIN, &cfg.cell.strain())?;
        write_attr(&file, ALPHA, &packing.potential.alpha)?;
        write_attr(&file, EPSILON, &packing.potential.epsilon)?;
        if let Some(v) = packing.phi_j {
            write_attr(&file, PHI_J, &v)?;
        }
        if let Some(v) = packing.dphi {
            write_attr(&file, DPHI, &v)?;
        }
        if let Some(v) = packing.seed {
            write_attr(&file, SEED, &v)?;
        }
        if let Some(o) = &packing.observables {
            write_attr(&file, PHI, &o.phi)?;
            write_attr(&file, ENERGY_PER_PARTICLE, &o.energy_per_particle)?;
            write_attr(&file, SHEAR_STRESS, &o.shear_stress)?;
            write_attr(&file, PRESSURE, &o.pressure)?;
            write_attr(&file, MEAN_FORCE, &o.mean_force)?;
            write_attr(&file, MAX_FORCE, &o.max_force)?;
            write_attr(&file, Z, &o.z)?;
            let n_rattlers =
                i64::try_from(o.n_rattlers).map_err(|_| hdf5::Error::from("n_rattlers does not fit in int64"))?;
            write_attr(&file, N_RATTLERS, &n_rattlers)?;
        }
        for (key, value) in &packing.parameters {
            match value {
                ParameterValue::Number(v) => write_attr(&file, key, v)?,
                ParameterValue::Text(s) => {
                    let s: VarLenUnicode =
                        s.parse().map_err(|e| hdf5::Error::from(format!("parameter '{key}': {e}")))?;
                    write_attr(&file, key, &s)?;
                }
            }
        }
        file.flush()?;
    }
    file.close()
}

/// Writes a packing file (format version 1), replacing `path` atomically
/// ([`super::atomic::replace_with`]): the contents go to `.{name}.tmp-{pid}-{k}` in the same
/// directory, are synced, and the temporary file is then
/// renamed over `path`, so `path` always holds either its old contents or the complete new
/// file. The packing is validated first, with the reader's rules (plus: observables must
/// belong to this configuration, parameter names must not be reserved attribute names,
/// numeric parameters must be finite); nothing is created when it is refused.
///
/// # Errors
/// A [`PackingError`] for an invalid packing, a missing parent directory, or a failed HDF5 or
/// file-system operation; on error no temporary file is left behind.
pub fn write_packing(path: &Path, packing: &PackingFile) -> Result<(), PackingError> {
    let ctx = Ctx { path };
    validate_for_writing(ctx, packing)?;

    if path.file_name().is_none() {
        return Err(ctx.invalid("the path has no file name".into()));
    }
    use super::atomic::{replace_with, ReplaceError, Step};
    replace_with(path, |tmp| write_contents(tmp, packing)).map_err(|e| match e {
        ReplaceError::NoParent(parent) => ctx.error(PackingErrorKind::Io {
            context: "cannot write".into(),
            message: format!("parent directory {} does not exist", parent.display()),
        }),
        ReplaceError::Write { tmp, error } => ctx.hdf5(&format!("writing the temporary file {}", tmp.display()), error),
        ReplaceError::Io { step: Step::Sync, tmp, error } => {
            ctx.io(&format!("syncing the temporary file {}", tmp.display()), error)
        }
        ReplaceError::Io { step: Step::Rename, tmp, error } => {
            ctx.io(&format!("renaming the temporary file {} over it", tmp.display()), error)
        }
    })?;
    Ok(())
}
