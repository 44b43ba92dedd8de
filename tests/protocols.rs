//! Walks the protocol registry: every protocol validates its ranges (its example parameters
//! pass, one field out of range is refused with the field, value and range named), its
//! parameters round-trip through their canonical JSON, it runs from its input to an output
//! whose scalars are the ones it declares, and its record round-trips through a real file
//! holding every series it names. Each protocol's example job is its own
//! (`protocol::Example`), started from the result file of its input's example, so a protocol
//! added to the registry is walked with nothing written here.

use jamrheo::io::records::{Output, Record, Recorded};
use jamrheo::io::results::{AttemptClock, Provenance};
use jamrheo::protocol::prepare::PrepareParameters;
use jamrheo::protocol::table::Axis;
use jamrheo::protocol::{run, CampaignRole, Example, GridPoint, NoProgress, Parameters, Protocol, REGISTRY};
use std::collections::HashMap;
use std::path::{Path, PathBuf};

fn provenance() -> Provenance {
    Provenance::for_job("0123abcd", "walk", "{}", 7, "host", 1, &AttemptClock::start())
}

/// Walks protocol `P`'s example ([`Example`]), started from the result file of its input's
/// example in `files` (by protocol name), and adds its own result file, written in `dir`.
fn walk<P: Example + Record>(dir: &Path, files: &mut HashMap<&'static str, PathBuf>) {
    let name = P::NAME;
    let input_file =
        P::EXAMPLE_INPUT.map(|i| files.get(i).unwrap_or_else(|| panic!("{name}: {i} walked first")).clone());
    let input = P::read_input(input_file.as_deref()).unwrap_or_else(|e| panic!("{name}: its input: {e}"));
    let parameters = P::example(&input);
    parameters.validate().unwrap_or_else(|e| panic!("{name}: the example is refused: {e}"));
    let (bad, field) = P::out_of_range(parameters.clone());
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
    let (template, point, seed) = P::campaign_job(&parameters);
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
    let path = dir.join(format!("{name}.h5"));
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
    files.insert(name, path);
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
            let dir = tempfile::tempdir().unwrap();
            let mut files = HashMap::new();
            let mut walked = Vec::new();
            $(
                walk::<$p>(dir.path(), &mut files);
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
