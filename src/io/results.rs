//! Result files: the HDF5 output of one protocol run (a CLI command or an engine job).
//!
//! Layout (format_version 1): root attributes `format_version` = 1, `kind` (the protocol
//! name), and any number of scalar f64 or string attributes (parameters, fitted exponents);
//! 1D float64 datasets under `/series/` (curves on their grids, e.g. `time`, `g_t`); and
//! configurations under `/configurations/<name>/` (datasets `positions` `[N, 2]` and `diameters`
//! `[N]`, attributes `box_length`, `shear_strain`). Written atomically.
//!
//! Files written by the engine also carry the [`Provenance`] of the job as root attributes
//! (what built and ran it, where, when, for how long); they are read back into
//! [`ResultFile::provenance`], apart from the physics attributes. docs/results-format.md
//! lists every attribute and dataset.

use super::atomic::replace_atomically;
use super::packing::ParameterValue;
use crate::kernel::{Configuration, LeesEdwardsBox};
use hdf5::types::VarLenUnicode;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use thiserror::Error;

/// Attributes renamed since files were first written: (kind, old name, name), read under the
/// new name.
const RENAMED: &[(&str, &str, &str)] = &[("step", "g0", "g_0")];

/// `long_name` of a configuration's `positions` (units `D_S`, as its `diameters`).
pub const POSITIONS_LONG_NAME: &str = "positions (x, y) of the discs, wrapped into the Lees–Edwards box";

/// `long_name` of a configuration's `diameters`.
pub const DIAMETERS_LONG_NAME: &str = "diameters of the discs";

/// Version of the result-file layout.
pub const RESULT_FORMAT_VERSION: i64 = 1;

/// A failure reading or writing a result file.
#[derive(Debug, Error)]
#[error("result file {path}: {message}")]
pub struct ResultFileError {
    /// The file.
    pub path: PathBuf,
    /// What went wrong (one line).
    pub message: String,
}

/// The contents of a result file.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct ResultFile {
    /// Protocol name (`"aqs"`, `"step"`, …).
    pub kind: String,
    /// Scalar attributes.
    pub attributes: BTreeMap<String, ParameterValue>,
    /// Integer attributes (written as HDF5 int64: counts such as `force_evaluations`).
    pub integers: BTreeMap<String, i64>,
    /// Curves (1D float64).
    pub series: BTreeMap<String, Vec<f64>>,
    /// Named configurations.
    pub configurations: BTreeMap<String, Configuration>,
    /// Who made the file, when and how (engine jobs; `None` for files without it).
    pub provenance: Option<Provenance>,
}

impl ResultFile {
    /// An empty result of `kind`.
    pub fn new(kind: &str) -> Self {
        Self { kind: kind.to_string(), ..Self::default() }
    }

    /// Adds a numeric attribute.
    pub fn number(&mut self, key: &str, v: f64) -> &mut Self {
        self.attributes.insert(key.to_string(), ParameterValue::Number(v));
        self
    }

    /// Adds an integer attribute (an exact count).
    pub fn integer(&mut self, key: &str, v: i64) -> &mut Self {
        self.integers.insert(key.to_string(), v);
        self
    }

    /// Adds a text attribute.
    pub fn text(&mut self, key: &str, v: &str) -> &mut Self {
        self.attributes.insert(key.to_string(), ParameterValue::Text(v.to_string()));
        self
    }

    /// Adds a curve.
    pub fn curve(&mut self, key: &str, v: Vec<f64>) -> &mut Self {
        self.series.insert(key.to_string(), v);
        self
    }

    /// Adds a configuration.
    pub fn configuration(&mut self, key: &str, c: &Configuration) -> &mut Self {
        self.configurations.insert(key.to_string(), c.clone());
        self
    }
}

/// The git commit this binary was built from, `-dirty` appended when the work tree had
/// uncommitted changes; "unknown" outside a git checkout (build.rs).
pub fn build_git_commit() -> &'static str {
    const SHA: Option<&str> = option_env!("JAMRHEO_GIT_COMMIT");
    const DIRTY: Option<&str> = option_env!("JAMRHEO_GIT_DIRTY");
    match (SHA, DIRTY) {
        (Some(sha), Some("true")) if is_hex(sha) => concat_dirty(sha),
        (Some(sha), _) if is_hex(sha) => sha,
        _ => "unknown",
    }
}

fn is_hex(s: &str) -> bool {
    !s.is_empty() && s.bytes().all(|b| b.is_ascii_hexdigit())
}

fn concat_dirty(sha: &'static str) -> &'static str {
    static DIRTY: std::sync::OnceLock<String> = std::sync::OnceLock::new();
    DIRTY.get_or_init(|| format!("{sha}-dirty")).as_str()
}

/// The long `--version` text: crate version, git commit (and dirty flag), kernel version.
pub fn long_version() -> &'static str {
    static TEXT: std::sync::OnceLock<String> = std::sync::OnceLock::new();
    TEXT.get_or_init(|| {
        format!(
            "{}\ngit commit: {}\nkernel version: {}\nresult format: {}",
            env!("CARGO_PKG_VERSION"),
            build_git_commit(),
            crate::KERNEL_VERSION,
            RESULT_FORMAT_VERSION
        )
    })
}

/// Names of the provenance root attributes, in the order documented.
pub const PROVENANCE_ATTRIBUTES: [&str; 14] = [
    "jamrheo_version",
    "git_commit",
    "kernel_version",
    "job_key",
    "campaign",
    "campaign_revision",
    "parameters",
    "seed",
    "host",
    "started_at",
    "finished_at",
    "wall_seconds",
    "cpu_seconds",
    "attempt",
];

/// Provenance of one output file: the build, the job, the campaign, the machine and the
/// attempt that wrote it. `wall_seconds` and `cpu_seconds` are those of the attempt that
/// finished the job (`attempt` counts claims, this one included); an interrupted and resumed
/// job spent its earlier attempts' time too (the job store sums the wall time of all).
#[derive(Clone, Debug, PartialEq)]
pub struct Provenance {
    /// Crate version of the writer.
    pub jamrheo_version: String,
    /// Git commit of the writer's build (`-dirty` suffix for a modified work tree, or "unknown").
    pub git_commit: String,
    /// Kernel version (part of every job key).
    pub kernel_version: String,
    /// Job key (hex SHA-256), empty for a file not written by a job.
    pub job_key: String,
    /// Campaigns listing the job when it ran, comma-separated (jobs are shared).
    pub campaign: String,
    /// Current revision of the first campaign listed when the job ran (1 for a file not
    /// written by a job).
    pub campaign_revision: i64,
    /// Canonical JSON of the protocol parameters.
    pub parameters: String,
    /// Sample seed.
    pub seed: u64,
    /// Host that ran the attempt.
    pub host: String,
    /// Start of the attempt, UTC, RFC 3339.
    pub started_at: String,
    /// End of the attempt (when the file was written), UTC, RFC 3339.
    pub finished_at: String,
    /// Wall time of the attempt (s).
    pub wall_seconds: f64,
    /// CPU time of the attempt's kernel thread (s).
    pub cpu_seconds: f64,
    /// Which claim of the job this was (1 for a job that was never interrupted).
    pub attempt: i64,
}

/// A UTC time as RFC 3339 with seconds (`2026-01-02T03:04:05Z`).
pub fn utc_timestamp(t: std::time::SystemTime) -> String {
    humantime::format_rfc3339_seconds(t).to_string()
}

/// CPU time consumed so far by the calling thread (s), from `CLOCK_THREAD_CPUTIME_ID`.
pub fn thread_cpu_seconds() -> f64 {
    let mut ts = libc::timespec { tv_sec: 0, tv_nsec: 0 };
    // SAFETY: ts is a valid, writable timespec.
    let rc = unsafe { libc::clock_gettime(libc::CLOCK_THREAD_CPUTIME_ID, &mut ts) };
    if rc != 0 {
        return 0.0;
    }
    ts.tv_sec as f64 + ts.tv_nsec as f64 * 1e-9
}

/// The clock of one attempt, started on the kernel thread that runs it (CPU time is that
/// thread's).
#[derive(Clone, Debug)]
pub struct AttemptClock {
    started: std::time::SystemTime,
    wall: std::time::Instant,
    cpu: f64,
}

impl AttemptClock {
    /// Starts now, on the calling thread.
    pub fn start() -> Self {
        Self { started: std::time::SystemTime::now(), wall: std::time::Instant::now(), cpu: thread_cpu_seconds() }
    }

    /// When it started.
    pub fn started(&self) -> std::time::SystemTime {
        self.started
    }

    /// Wall seconds since the start.
    pub fn wall_seconds(&self) -> f64 {
        self.wall.elapsed().as_secs_f64()
    }

    /// CPU seconds of the calling thread since the start (call on the starting thread).
    pub fn cpu_seconds(&self) -> f64 {
        (thread_cpu_seconds() - self.cpu).max(0.0)
    }
}

impl Provenance {
    /// The provenance of a job attempt timed by `clock`, ending now; build fields from this
    /// binary.
    pub fn for_job(
        job_key: &str,
        campaign: &str,
        parameters: &str,
        seed: u64,
        host: &str,
        attempt: i64,
        clock: &AttemptClock,
    ) -> Self {
        Self {
            jamrheo_version: env!("CARGO_PKG_VERSION").to_string(),
            git_commit: build_git_commit().to_string(),
            kernel_version: crate::KERNEL_VERSION.to_string(),
            job_key: job_key.to_string(),
            campaign: campaign.to_string(),
            campaign_revision: 1,
            parameters: parameters.to_string(),
            seed,
            host: host.to_string(),
            started_at: utc_timestamp(clock.started()),
            finished_at: utc_timestamp(std::time::SystemTime::now()),
            wall_seconds: clock.wall_seconds(),
            cpu_seconds: clock.cpu_seconds(),
            attempt,
        }
    }

    /// The counts, by name (int64 attributes of a result file): `campaign_revision`, `seed`
    /// (below 2^63 for every campaign seed) and `attempt`.
    pub fn integers(&self) -> BTreeMap<String, i64> {
        [("campaign_revision", self.campaign_revision), ("seed", self.seed as i64), ("attempt", self.attempt)]
            .into_iter()
            .map(|(k, v)| (k.to_string(), v))
            .collect()
    }

    /// The other attributes, by name (numbers as f64, the rest as text).
    pub fn attributes(&self) -> BTreeMap<String, ParameterValue> {
        let t = |s: &str| ParameterValue::Text(s.to_string());
        let n = ParameterValue::Number;
        [
            ("jamrheo_version", t(&self.jamrheo_version)),
            ("git_commit", t(&self.git_commit)),
            ("kernel_version", t(&self.kernel_version)),
            ("job_key", t(&self.job_key)),
            ("campaign", t(&self.campaign)),
            ("parameters", t(&self.parameters)),
            ("host", t(&self.host)),
            ("started_at", t(&self.started_at)),
            ("finished_at", t(&self.finished_at)),
            ("wall_seconds", n(self.wall_seconds)),
            ("cpu_seconds", n(self.cpu_seconds)),
        ]
        .into_iter()
        .map(|(k, v)| (k.to_string(), v))
        .collect()
    }

    /// Takes the provenance attributes out of `attributes` when `started_at` is among them
    /// (a file written with provenance); leaves everything in place otherwise.
    pub fn take_from(
        attributes: &mut BTreeMap<String, ParameterValue>,
        integers: &mut BTreeMap<String, i64>,
    ) -> Option<Self> {
        if !attributes.contains_key("started_at") {
            return None;
        }
        // the counts are int64 (files written before: float64)
        let mut count = |k: &str| match integers.remove(k) {
            Some(i) => i,
            None => match attributes.remove(k) {
                Some(ParameterValue::Number(x)) => x as i64,
                _ => 0,
            },
        };
        let (campaign_revision, seed, attempt) = (count("campaign_revision"), count("seed"), count("attempt"));
        let mut take = |k: &str| attributes.remove(k);
        let text = |v: Option<ParameterValue>| match v {
            Some(ParameterValue::Text(s)) => s,
            Some(ParameterValue::Number(x)) => x.to_string(),
            None => String::new(),
        };
        let num = |v: Option<ParameterValue>| match v {
            Some(ParameterValue::Number(x)) => x,
            _ => f64::NAN,
        };
        Some(Self {
            jamrheo_version: text(take("jamrheo_version")),
            git_commit: text(take("git_commit")),
            kernel_version: text(take("kernel_version")),
            job_key: text(take("job_key")),
            campaign: text(take("campaign")),
            campaign_revision,
            parameters: text(take("parameters")),
            seed: seed as u64,
            host: text(take("host")),
            started_at: text(take("started_at")),
            finished_at: text(take("finished_at")),
            wall_seconds: num(take("wall_seconds")),
            cpu_seconds: num(take("cpu_seconds")),
            attempt,
        })
    }
}

fn attr<T: hdf5::H5Type>(loc: &hdf5::Location, name: &str, v: &T) -> hdf5::Result<()> {
    loc.new_attr::<T>().shape(()).create(name)?.write_scalar(v)
}

fn text_attr(loc: &hdf5::Location, name: &str, v: &str) -> hdf5::Result<()> {
    let v: VarLenUnicode = v.parse().map_err(|e| hdf5::Error::from(format!("attribute {name}: {e}")))?;
    attr(loc, name, &v)
}

/// A dataset's `units` and `long_name` (the netCDF conventions h5py, xarray and ncdump show).
fn describe(d: &hdf5::Dataset, units: &str, long_name: &str) -> hdf5::Result<()> {
    text_attr(d, "units", units)?;
    text_attr(d, "long_name", long_name)
}

/// HDF5 dimension scales (the high-level library's `H5DS`, the layout h5py's `dims`, netCDF-4
/// and xarray read): no crate wraps them, so the two calls are declared here.
mod scales {
    use std::ffi::CString;
    use std::os::raw::{c_char, c_int, c_uint};

    #[link(name = "hdf5_hl")]
    extern "C" {
        fn H5DSset_scale(dsid: i64, dimname: *const c_char) -> c_int;
        fn H5DSattach_scale(did: i64, dsid: i64, idx: c_uint) -> c_int;
    }

    fn check(status: c_int, what: &str) -> hdf5::Result<()> {
        if status < 0 {
            Err(hdf5::Error::from(format!("{what}: the HDF5 dimension-scale call failed")))
        } else {
            Ok(())
        }
    }

    /// Makes `d` a dimension scale named `name`.
    pub fn set(d: &hdf5::Dataset, name: &str) -> hdf5::Result<()> {
        let name = CString::new(name).map_err(|e| hdf5::Error::from(e.to_string()))?;
        // SAFETY: both identifiers are open datasets owned by the caller; the library's
        // calls are serialised by the hdf5 crate's lock.
        let status = hdf5::sync::sync(|| unsafe { H5DSset_scale(d.id(), name.as_ptr()) });
        check(status, "setting a dimension scale")
    }

    /// Attaches scale `scale` to the only dimension of `d`.
    pub fn attach(d: &hdf5::Dataset, scale: &hdf5::Dataset) -> hdf5::Result<()> {
        // SAFETY: as in `set`.
        let status = hdf5::sync::sync(|| unsafe { H5DSattach_scale(d.id(), scale.id(), 0) });
        check(status, "attaching a dimension scale")
    }
}

/// Writes the series of `r` under `group`, each with its `units` and `long_name` and, where
/// its protocol names one of the same length, its abscissa as a dimension scale.
fn write_series(group: &hdf5::Group, r: &ResultFile) -> hdf5::Result<()> {
    let mut written = BTreeMap::new();
    for (k, v) in &r.series {
        let d = group.new_dataset_builder().with_data(v.as_slice()).create(k.as_str())?;
        if let Some(s) = crate::protocol::series(&r.kind, k) {
            describe(&d, s.units, s.long_name)?;
        }
        written.insert(k.as_str(), d);
    }
    for (k, v) in &r.series {
        let Some(axis) = crate::protocol::series(&r.kind, k).and_then(|s| s.abscissa) else { continue };
        match (written.get(axis), r.series.get(axis)) {
            (Some(scale), Some(x)) if x.len() == v.len() && axis != k => scales::attach(&written[k.as_str()], scale)?,
            _ => {}
        }
    }
    for (k, d) in &written {
        if crate::protocol::series(&r.kind, k).is_some_and(|s| s.is_axis()) {
            scales::set(d, k)?;
        }
    }
    Ok(())
}

fn write_contents(tmp: &Path, r: &ResultFile) -> hdf5::Result<()> {
    let file = hdf5::File::create(tmp)?;
    attr(&file, "format_version", &RESULT_FORMAT_VERSION)?;
    let kind: VarLenUnicode = r.kind.parse().map_err(|e| hdf5::Error::from(format!("kind: {e}")))?;
    attr(&file, "kind", &kind)?;
    let provenance = r.provenance.as_ref().map(Provenance::attributes).unwrap_or_default();
    let integers = r.provenance.as_ref().map(Provenance::integers).unwrap_or_default();
    for (k, v) in r.attributes.iter().chain(provenance.iter()) {
        match v {
            ParameterValue::Number(x) => attr(&file, k, x)?,
            ParameterValue::Text(s) => text_attr(&file, k, s)?,
        }
    }
    for (k, v) in r.integers.iter().chain(integers.iter()) {
        attr(&file, k, v)?;
    }
    write_series(&file.create_group("series")?, r)?;
    let configurations = file.create_group("configurations")?;
    for (k, c) in &r.configurations {
        let g = configurations.create_group(k)?;
        let flat: Vec<f64> = c.positions.iter().flat_map(|p| [p[0], p[1]]).collect();
        let positions = g.new_dataset::<f64>().shape([c.len(), 2]).create("positions")?;
        positions.write_raw(&flat)?;
        describe(&positions, "D_S", POSITIONS_LONG_NAME)?;
        let diameters = g.new_dataset_builder().with_data(c.diameters.as_slice()).create("diameters")?;
        describe(&diameters, "D_S", DIAMETERS_LONG_NAME)?;
        attr(&g, "box_length", &c.cell.length())?;
        attr(&g, "shear_strain", &c.cell.strain())?;
    }
    file.flush()?;
    file.close()
}

/// Writes `r` to `path` atomically.
pub fn write_results(path: &Path, r: &ResultFile) -> Result<(), ResultFileError> {
    replace_atomically(path, |tmp| write_contents(tmp, r))
        .map_err(|message| ResultFileError { path: path.to_path_buf(), message })
}

/// Reads a result file written by [`write_results`].
pub fn read_results(path: &Path) -> Result<ResultFile, ResultFileError> {
    let err = |e: hdf5::Error| ResultFileError { path: path.to_path_buf(), message: e.to_string() };
    if !path.exists() {
        return Err(ResultFileError { path: path.to_path_buf(), message: "no such file".into() });
    }
    let file = hdf5::File::open(path).map_err(err)?;
    let kind: VarLenUnicode = file.attr("kind").and_then(|a| a.read_scalar()).map_err(err)?;
    let mut out = ResultFile::new(kind.as_str());
    for name in file.attr_names().map_err(err)? {
        if name == "kind" || name == "format_version" {
            continue;
        }
        let a = file.attr(&name).map_err(err)?;
        let integral = matches!(
            a.dtype().and_then(|t| t.to_descriptor()),
            Ok(hdf5::types::TypeDescriptor::Integer(_) | hdf5::types::TypeDescriptor::Unsigned(_))
        );
        if integral {
            if let Ok(i) = a.read_scalar::<i64>() {
                out.integer(&name, i);
                continue;
            }
        }
        if let Ok(x) = a.read_scalar::<f64>() {
            out.number(&name, x);
        } else if let Ok(s) = a.read_scalar::<VarLenUnicode>() {
            out.text(&name, s.as_str());
        }
    }
    out.provenance = Provenance::take_from(&mut out.attributes, &mut out.integers);
    for (kind, old, new) in RENAMED {
        if out.kind == *kind {
            if let Some(v) = out.attributes.remove(*old) {
                out.attributes.entry(new.to_string()).or_insert(v);
            }
        }
    }
    let series = file.group("series").map_err(err)?;
    for name in series.member_names().map_err(err)? {
        let v = series.dataset(&name).and_then(|d| d.read_raw::<f64>()).map_err(err)?;
        out.series.insert(name, v);
    }
    let configurations = file.group("configurations").map_err(err)?;
    for name in configurations.member_names().map_err(err)? {
        let g = configurations.group(&name).map_err(err)?;
        let flat = g.dataset("positions").and_then(|d| d.read_raw::<f64>()).map_err(err)?;
        let diameters = g.dataset("diameters").and_then(|d| d.read_raw::<f64>()).map_err(err)?;
        let l: f64 = g.attr("box_length").and_then(|a| a.read_scalar()).map_err(err)?;
        let gamma: f64 = g.attr("shear_strain").and_then(|a| a.read_scalar()).map_err(err)?;
        let positions = flat.chunks_exact(2).map(|c| [c[0], c[1]]).collect();
        out.configurations.insert(name, Configuration::new(positions, diameters, LeesEdwardsBox::new(l, gamma)));
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn round_trip_is_exact() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("r.h5");
        let c = crate::random::random_configuration(10, &Default::default(), 0.8, 3);
        let mut r = ResultFile::new("step");
        r.number("gamma", 1e-6).text("note", "ok").curve("time", vec![0.0, 0.1, 1.0 / 3.0]);
        r.integer("force_evaluations", (1 << 53) + 1);
        r.configuration("relaxed", &c);
        write_results(&p, &r).unwrap();
        let back = read_results(&p).unwrap();
        assert_eq!(back, r);
        assert_eq!(back.integers["force_evaluations"], (1 << 53) + 1, "an integer, not a float");
        assert!(read_results(&dir.path().join("none.h5")).is_err());
    }

    #[test]
    fn provenance_round_trips_apart_from_the_physics_attributes() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("r.h5");
        let clock = AttemptClock::start();
        let mut r = ResultFile::new("aqs");
        r.number("gamma_max", 0.1);
        r.provenance = Some(Provenance::for_job("ab12", "c1,c2", r#"{"n":32}"#, 7, "node1", 2, &clock));
        write_results(&p, &r).unwrap();
        let back = read_results(&p).unwrap();
        assert_eq!(back, r);
        assert_eq!(back.attributes.len(), 1, "physics attributes only: {:?}", back.attributes);
        let prov = back.provenance.unwrap();
        assert_eq!((prov.seed, prov.attempt, prov.campaign_revision), (7, 2, 1));
        assert!(prov.started_at.ends_with('Z') && prov.started_at.len() == 20, "{}", prov.started_at);
        assert!(prov.finished_at >= prov.started_at);
        assert!(prov.wall_seconds >= 0.0 && prov.cpu_seconds >= 0.0);
        assert_eq!(prov.kernel_version, crate::KERNEL_VERSION);
    }

    #[test]
    fn the_build_records_its_git_commit() {
        // built inside the repository's checkout: a 40-digit hex commit, maybe "-dirty"
        let c = build_git_commit();
        let sha = c.strip_suffix("-dirty").unwrap_or(c);
        assert_eq!(sha.len(), 40, "{c}");
        assert!(is_hex(sha), "{c}");
        assert!(long_version().contains(c));
    }

    #[test]
    fn thread_cpu_time_counts_work_on_this_thread() {
        let clock = AttemptClock::start();
        let mut x = 0u64;
        for i in 0..20_000_000u64 {
            x = x.wrapping_mul(6364136223846793005).wrapping_add(i);
        }
        std::hint::black_box(x);
        assert!(clock.cpu_seconds() > 0.0);
        assert!(clock.cpu_seconds() <= clock.wall_seconds() + 1e-3);
    }
}
