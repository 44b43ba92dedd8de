//! Walks the protocol registry: every protocol validates its ranges (its example parameters
//! pass, one field out of range is refused with the field, value and range named), its
//! parameters round-trip through their canonical JSON, it runs from its input to an output
//! whose scalars are the ones it declares, and its record round-trips through a real file
//! holding every series it names. A protocol added to the registry without a fixture here
//! does not compile.

use jamrheo::io::records::{Output, Record, Recorded};
use jamrheo::io::results::{AttemptClock, Provenance};
use jamrheo::kernel::Configuration;
use jamrheo::protocol::aqs::{Aqs, AqsParameters};
use jamrheo::protocol::import::{Import, ImportParameters, ImportedPacking};
use jamrheo::protocol::modes::{Modes, ModesJobParameters, StepData};
use jamrheo::protocol::oscillatory::{Oscillatory, OscillatoryParameters, OscillatoryTemplate, DEFAULT_DT};
use jamrheo::protocol::prepare::{Packing, Prepare, PrepareParameters, PreparedSample};
use jamrheo::protocol::step::{Step, StepParameters, StepResult};
use jamrheo::protocol::table::Axis;
use jamrheo::protocol::{run, CampaignRole, Cost, GridPoint, NoProgress, Parameters, Protocol, REGISTRY};
use std::sync::OnceLock;

/// What the walk needs of each protocol: small, fast parameters and the input they start
/// from, and one field set out of its range.
trait Fixture: Record + CampaignRole + Cost {
    fn example() -> (Self::Parameters, Self::Input);
    /// The example with one field out of range, and that field's name.
    fn out_of_range() -> (Self::Parameters, &'static str);
    /// A campaign's template of the example, and the example's point and seed: the job
    /// [`Protocol::at`] that point is the example.
    fn campaign_job() -> (Self::Template, GridPoint, u64);
}

/// Training of a small sample with coarse steps (fast, still a jammed packing).
fn training(dphi: Vec<f64>) -> PrepareParameters {
    let mut p = PrepareParameters::paper(32, 7, dphi);
    p.compression_step = 1e-3;
    p.coarse_decompression_step = 1e-3;
    p.fine_decompression_step = 1e-5;
    p
}

fn prepared() -> &'static PreparedSample {
    static S: OnceLock<PreparedSample> = OnceLock::new();
    S.get_or_init(|| run(Prepare::start(training(vec![]), ()), &mut NoProgress).unwrap())
}

fn packing() -> &'static Configuration {
    static C: OnceLock<Configuration> = OnceLock::new();
    C.get_or_init(|| {
        let s = prepared();
        let p = Packing::start(training(vec![1e-2]), (s.phi_j, s.jamming_configuration.clone()));
        run(p, &mut NoProgress).unwrap().packings[0].configuration.clone()
    })
}

fn step_parameters() -> StepParameters {
    StepParameters { t_max: 50.0, ..StepParameters::new(1e-4) }
}

fn stepped() -> &'static StepResult {
    static R: OnceLock<StepResult> = OnceLock::new();
    R.get_or_init(|| run(Step::start(step_parameters(), packing().clone()), &mut NoProgress).unwrap())
}

impl Fixture for Prepare {
    fn example() -> (PrepareParameters, ()) {
        (training(vec![]), ())
    }
    fn out_of_range() -> (PrepareParameters, &'static str) {
        (PrepareParameters { compression_step: 0.5, ..training(vec![]) }, "compression_step")
    }
    fn campaign_job() -> (PrepareParameters, GridPoint, u64) {
        (PrepareParameters { seed: 0, ..training(vec![]) }, GridPoint::default(), 7)
    }
}

impl Fixture for Packing {
    fn example() -> (PrepareParameters, (f64, Configuration)) {
        let s = prepared();
        (training(vec![1e-2]), (s.phi_j, s.jamming_configuration.clone()))
    }
    fn out_of_range() -> (PrepareParameters, &'static str) {
        (training(vec![0.3]), "dphi")
    }
    fn campaign_job() -> (PrepareParameters, GridPoint, u64) {
        (PrepareParameters { seed: 0, ..training(vec![]) }, at(Some(1e-2), None, None), 7)
    }
}

impl Fixture for Aqs {
    fn example() -> (AqsParameters, Configuration) {
        let p = AqsParameters { gamma_max: 2e-3, points_per_decade: 1, gamma_first: 1e-6, ..AqsParameters::default() };
        (p, packing().clone())
    }
    fn out_of_range() -> (AqsParameters, &'static str) {
        (AqsParameters { gamma_max: 20.0, ..AqsParameters::default() }, "gamma_max")
    }
    fn campaign_job() -> (AqsParameters, GridPoint, u64) {
        (Self::example().0, at(Some(1e-2), None, None), 7)
    }
}

impl Fixture for Oscillatory {
    fn example() -> (OscillatoryParameters, Configuration) {
        let p = OscillatoryParameters { max_cycles: 4, ..OscillatoryParameters::new(1e-4, 0.5) };
        (p, packing().clone())
    }
    fn out_of_range() -> (OscillatoryParameters, &'static str) {
        (OscillatoryParameters::new(1e-4, 500.0), "angular_frequency")
    }
    fn campaign_job() -> (OscillatoryTemplate, GridPoint, u64) {
        let parameters = OscillatoryParameters { max_cycles: 4, ..OscillatoryParameters::new(1.0, 1.0) };
        (OscillatoryTemplate { parameters, dt: DEFAULT_DT }, at(Some(1e-2), Some(1e-4), Some(0.5)), 7)
    }
}

impl Fixture for Step {
    fn example() -> (StepParameters, Configuration) {
        (step_parameters(), packing().clone())
    }
    fn out_of_range() -> (StepParameters, &'static str) {
        (StepParameters { dt: 0.9, ..step_parameters() }, "dt")
    }
    fn campaign_job() -> (StepParameters, GridPoint, u64) {
        (StepParameters { gamma: 1.0, ..step_parameters() }, at(Some(1e-2), Some(1e-4), None), 7)
    }
}

impl Fixture for Modes {
    fn example() -> (ModesJobParameters, StepData) {
        let r = stepped();
        (ModesJobParameters { gamma: r.parameters.gamma, potential: r.parameters.potential }, StepData::from(r))
    }
    fn out_of_range() -> (ModesJobParameters, &'static str) {
        let (p, _) = Self::example();
        (ModesJobParameters { gamma: 0.0, ..p }, "gamma")
    }
    fn campaign_job() -> (ModesJobParameters, GridPoint, u64) {
        let (p, _) = Self::example();
        (ModesJobParameters { gamma: 1.0, ..p }, at(Some(1e-2), Some(p.gamma), None), 7)
    }
}

impl Fixture for Import {
    fn example() -> (ImportParameters, ImportedPacking) {
        let potential = jamrheo::kernel::SoftSpherePotential::default();
        let file = jamrheo::io::PackingFile {
            configuration: packing().clone(),
            potential,
            phi_j: Some(prepared().phi_j),
            dphi: Some(1e-2),
            seed: Some(7),
            observables: None,
            parameters: Default::default(),
        };
        let content_hash = jamrheo::io::convert::content_hash(&file);
        let parameters = ImportParameters { content_hash: content_hash.clone(), n: file.configuration.len() };
        let input = ImportedPacking {
            configuration: file.configuration,
            potential,
            phi_j: file.phi_j,
            dphi: file.dphi,
            seed: file.seed,
            content_hash,
        };
        (parameters, input)
    }
    fn out_of_range() -> (ImportParameters, &'static str) {
        (ImportParameters { n: 8, ..Self::example().0 }, "n")
    }
    fn campaign_job() -> (ImportParameters, GridPoint, u64) {
        (Self::example().0, GridPoint::default(), 7)
    }
}

/// A grid point.
fn at(dphi: Option<f64>, gamma: Option<f64>, omega: Option<f64>) -> GridPoint {
    GridPoint::default().with(Axis::Offset, dphi).with(Axis::Strain, gamma).with(Axis::Frequency, omega)
}

fn provenance() -> Provenance {
    Provenance::for_job("0123abcd", "walk", "{}", 7, "host", 1, &AttemptClock::start())
}

fn walk<P: Fixture>() {
    let name = P::NAME;
    let (parameters, input) = P::example();
    parameters.validate().unwrap_or_else(|e| panic!("{name}: the example is refused: {e}"));
    let (bad, field) = P::out_of_range();
    let e = bad.validate().expect_err(&format!("{name}: {field} out of range is accepted"));
    assert_eq!(e.field, field, "{name}");
    let message = e.to_string();
    assert!(message.starts_with(&format!("{field} = ")) && message.contains("allowed: "), "{name}: {message}");
    let json = serde_json::to_string(&parameters).unwrap();
    let back: P::Parameters = serde_json::from_str(&json).unwrap();
    assert_eq!(serde_json::to_string(&back).unwrap(), json, "{name}: canonical JSON round trip");

    // its campaign role: the job at the example's point of its grid is the example, the
    // point has exactly the protocol's axes, another strain or frequency is another job, and
    // the job has a finite, positive cost
    let (template, point, seed) = P::campaign_job();
    assert_eq!(point.project(P::AXES), point, "{name}: the fixture's point is on the protocol's axes");
    let job = P::at(&template, point, seed);
    assert_eq!(serde_json::to_string(&job).unwrap(), json, "{name}: the job at the example's point");
    for (on, other) in [
        (P::AXES.has(Axis::Strain), GridPoint { gamma: point.gamma.map(|g| 2.0 * g), ..point }),
        (P::AXES.has(Axis::Frequency), GridPoint { omega: point.omega.map(|w| 2.0 * w), ..point }),
    ] {
        if on {
            let other = serde_json::to_string(&P::at(&template, other, seed)).unwrap();
            assert_ne!(other, json, "{name}: the point's coordinates reach the job's parameters");
        }
    }
    // a campaign's table of it: the defaults make a template whose jobs validate, and the
    // table declares a grid on each of the protocol's axes or none (an input only)
    let training = PrepareParameters::paper(64, 0, Vec::new());
    let defaults = P::template(&P::Table::default(), &training).unwrap_or_else(|e| panic!("{name}: {e}"));
    P::at(&defaults, point, seed).validate().unwrap_or_else(|e| panic!("{name}: the defaults' job: {e}"));
    let axes = P::grids(&P::Table::default()).iter().map(|g| g.axis).collect::<Vec<_>>();
    let keys = serde_aux::serde_introspection::serde_introspect::<P::Table>();
    for axis in &axes {
        assert!(keys.contains(&axis.field()), "{name}: its grid of {axis:?} is the table's key {}", axis.field());
    }
    assert!(
        axes.is_empty() || Axis::ALL.iter().all(|axis| axes.contains(axis) == P::AXES.has(*axis)),
        "{name}: its table's grids {axes:?} are its axes"
    );
    let work = P::work(&job, 64, point);
    assert!(work.is_finite() && work > 0.0, "{name}: work {work}");
    assert!(P::SECONDS_PER_WORK > 0.0, "{name}: calibrated");

    let output: Output<P> = run(P::start(parameters, input), &mut NoProgress).unwrap();
    let scalars = P::scalars(&output);
    assert!(!scalars.is_empty(), "{name}: no scalars");
    for (scalar, _) in &scalars {
        assert!(P::SCALARS.contains(scalar), "{name}: scalar {scalar} is not declared");
    }

    let recorded = P::record(&output, provenance()).unwrap();
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join(format!("{name}.h5"));
    recorded.write(&path).unwrap();
    let back = recorded.read_like(&path).unwrap();
    // compared as printed: Debug writes every f64 exactly and NaN (a fit that does not exist) as NaN
    assert!(format!("{back:?}") == format!("{recorded:?}"), "{name}: the record does not round-trip through its file");
    match &back {
        Recorded::Results(r) => {
            assert_eq!(r.kind, name);
            for series in P::SERIES.iter().filter(|s| s.always) {
                assert!(r.series.contains_key(series.name), "{name}: series {} missing from its file", series.name);
            }
            for written in r.series.keys() {
                assert!(P::SERIES.iter().any(|s| s.name == written), "{name}: series {written} is not described");
            }
            read_with_h5py::<P>(&path);
        }
        Recorded::Packing(p) => {
            assert!(P::SERIES.is_empty(), "{name}: a packing file holds no series");
            assert!(p.observables.is_some() && p.phi_j.is_some());
        }
    }
}

/// Every dataset of a result file as h5py sees it: its path, length, `units`, `long_name`,
/// the dimension scales of its first dimension and their lengths, and whether it is a scale.
const H5PY_DATASETS: &str = r#"
import h5py, json, sys
f = h5py.File(sys.argv[1], "r")
out = []
def visit(name, obj):
    if isinstance(obj, h5py.Dataset):
        scales = [s.name for s in obj.dims[0].values()]
        out.append({"path": "/" + name, "len": obj.shape[0], "units": obj.attrs.get("units"),
                    "long_name": obj.attrs.get("long_name"), "scales": scales,
                    "scale_lengths": [f[s].shape[0] for s in scales],
                    "is_scale": bool(h5py.h5ds.is_scale(obj.id))})
f.visititems(visit)
print(json.dumps(out))
"#;

/// Reads `path` (a result file of `P`) with h5py: every dataset has units and a long name, each
/// series on an abscissa has that abscissa, of its length, as its dimension scale, and each
/// abscissa is a scale (skipped, saying so, without python3 and h5py; `.ci/deps` installs them).
fn read_with_h5py<P: Protocol>(path: &std::path::Path) {
    let python = std::env::var("JAMRHEO_PYTHON").unwrap_or_else(|_| "python3".into());
    let Ok(out) = std::process::Command::new(&python).args(["-c", H5PY_DATASETS]).arg(path).output() else {
        return eprintln!("skipped the h5py check: no {python}");
    };
    if !out.status.success() && String::from_utf8_lossy(&out.stderr).contains("No module named") {
        return eprintln!("skipped the h5py check: no h5py");
    }
    assert!(out.status.success(), "h5py: {}", String::from_utf8_lossy(&out.stderr));
    let datasets: Vec<serde_json::Value> = serde_json::from_slice(&out.stdout).unwrap();
    let name = P::NAME;
    assert!(!datasets.is_empty(), "{name}: no dataset");
    for d in &datasets {
        let path = d["path"].as_str().unwrap();
        for attr in ["units", "long_name"] {
            assert!(d[attr].as_str().is_some_and(|u| !u.is_empty()), "{name}: {path} has no {attr}: {d}");
        }
        let Some(series) = path.strip_prefix("/series/") else { continue };
        let s = P::SERIES.iter().find(|s| s.name == series).unwrap();
        assert_eq!(d["units"], s.units, "{name}: {path}");
        assert_eq!(d["is_scale"], s.is_axis(), "{name}: {path} is a dimension scale exactly when an abscissa: {d}");
        match s.abscissa.filter(|a| *a != s.name) {
            Some(a) => {
                assert_eq!(d["scales"], serde_json::json!([format!("/series/{a}")]), "{name}: {path}'s abscissa: {d}");
                assert_eq!(d["scale_lengths"][0], d["len"], "{name}: {path} has its abscissa's length: {d}");
            }
            None => assert_eq!(d["scales"], serde_json::json!([]), "{name}: {path} has no abscissa: {d}"),
        }
    }
}

macro_rules! walk_all {
    ($($name:ident $variant:ident: $p:ty),*) => {
        #[test]
        fn every_protocol_of_the_registry_validates_runs_and_round_trips_its_record() {
            let mut walked = Vec::new();
            $(
                walk::<$p>();
                assert_eq!(stringify!($name), <$p as CampaignRole>::TABLE, "the registry's table name");
                walked.push(<$p as Protocol>::NAME);
            )*
            let registered: Vec<&str> = REGISTRY.iter().map(|d| d.name).collect();
            assert_eq!(walked, registered);
        }
    };
}
jamrheo::with_protocols!(walk_all);

/// docs/engine.md's table of campaign keys is the registry's (`jamrheo protocols --markdown`):
/// every protocol's table, with exactly its keys and its defaults.
#[test]
fn the_documented_campaign_tables_are_the_registry_s() {
    let doc = std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/docs/engine.md")).unwrap();
    let generated = jamrheo::protocol::registry::campaign_tables_markdown();
    let documented: Vec<&str> = doc.lines().filter(|l| l.starts_with("| `[")).collect();
    let rows: Vec<&str> = generated.lines().collect();
    assert_eq!(
        documented, rows,
        "docs/engine.md's campaign tables: regenerate them with `jamrheo protocols --markdown`"
    );
    assert!(doc.contains(&generated), "docs/engine.md's campaign tables are one block");
}

#[test]
fn the_registry_declares_inputs_before_dependants_and_names_each_once() {
    for (i, d) in REGISTRY.iter().enumerate() {
        assert_eq!(REGISTRY.iter().filter(|e| e.name == d.name).count(), 1, "{} once", d.name);
        if let Some(input) = d.input {
            assert!(REGISTRY[..i].iter().any(|e| e.name == input), "{}: input {input} comes first", d.name);
        }
        assert!(!d.summary.is_empty() && !d.scalars.is_empty(), "{}", d.name);
    }
}
