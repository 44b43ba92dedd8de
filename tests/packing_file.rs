//! Packing files (format version 1, `docs/packing-format.md`) on real HDF5 files in a temporary
//! directory: round trip, files of other tools with only the required fields, every bad input
//! answered by an error naming the field, and writes that leave nothing behind when they fail.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use hdf5::types::{FixedAscii, VarLenUnicode};
use jamrheo::io::{read_packing, write_packing, PackingFile, ParameterValue, FORMAT_VERSION};
use jamrheo::kernel::{Configuration, Interaction, LeesEdwardsBox, Mixture, SoftSpherePotential};
use jamrheo::random::random_configuration;

/// A sheared 32-particle packing with observables, metadata and two parameters.
fn sample_packing() -> PackingFile {
    let mut cfg = random_configuration(32, &Mixture::default(), 0.85, 7);
    cfg.shear_affinely(0.0375);
    let observables = Interaction::new(Default::default()).observables(&cfg);
    let mut parameters = BTreeMap::new();
    parameters.insert("protocol".to_string(), ParameterValue::Text("prepare".into()));
    parameters.insert("compression_step".to_string(), ParameterValue::Number(1e-4));
    PackingFile {
        configuration: cfg,
        potential: SoftSpherePotential::default(),
        phi_j: Some(0.8412345678901234),
        dphi: Some(0.85 - 0.8412345678901234),
        seed: Some(u64::MAX - 6),
        observables: Some(observables),
        parameters,
    }
}

/// Names of everything in `dir` (to check that failed writes leave nothing behind).
fn entries(dir: &Path) -> Vec<String> {
    let mut v: Vec<String> =
        std::fs::read_dir(dir).unwrap().map(|e| e.unwrap().file_name().to_string_lossy().into_owned()).collect();
    v.sort();
    v
}

fn scalar<T: hdf5::H5Type>(file: &hdf5::File, name: &str, value: T) {
    file.new_attr::<T>().shape(()).create(name).unwrap().write_scalar(&value).unwrap();
}

/// Three particles (diameters 1, 1.4, 1) in a box of side 4.5 at strain 0.1.
const MIN_POSITIONS: [f64; 6] = [0.5, 0.5, 2.0, 1.5, 3.5, 4.0];
const MIN_DIAMETERS: [f64; 3] = [1.0, 1.4, 1.0];

/// Writes a file with only the required fields, as another tool would, then lets `tweak`
/// change it.
fn write_minimal(path: &Path, tweak: impl FnOnce(&hdf5::File)) {
    let file = hdf5::File::create(path).unwrap();
    file.new_dataset::<f64>().shape([3, 2]).create("positions").unwrap().write_raw(&MIN_POSITIONS[..]).unwrap();
    file.new_dataset::<f64>().shape([3]).create("diameters").unwrap().write_raw(&MIN_DIAMETERS[..]).unwrap();
    scalar(&file, "format_version", 1i64);
    scalar(&file, "box_length", 4.5f64);
    scalar(&file, "shear_strain", 0.1f64);
    scalar(&file, "alpha", 2.0f64);
    scalar(&file, "epsilon", 1.0f64);
    tweak(&file);
    file.close().unwrap();
}

fn replace_attr<T: hdf5::H5Type>(file: &hdf5::File, name: &str, value: T) {
    file.delete_attr(name).unwrap();
    scalar(file, name, value);
}

fn replace_dataset(file: &hdf5::File, name: &str, shape: &[usize], data: &[f64]) {
    file.unlink(name).unwrap();
    file.new_dataset::<f64>().shape(shape).create(name).unwrap().write_raw(data).unwrap();
}

/// Writes a tweaked minimal file, reads it, and returns the error message (asserting failure).
fn read_error(dir: &Path, name: &str, tweak: impl FnOnce(&hdf5::File)) -> String {
    let path = dir.join(format!("{name}.h5"));
    write_minimal(&path, tweak);
    let err = read_packing(&path).expect_err(&format!("case {name}: expected an error"));
    let msg = err.to_string();
    assert!(!msg.contains('\n'), "case {name}: message spans lines: {msg}");
    assert!(msg.contains(&path.display().to_string()), "case {name}: file not named: {msg}");
    msg
}

#[test]
fn round_trip_preserves_every_field_bitwise() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("packing.h5");
    let packing = sample_packing();
    write_packing(&path, &packing).unwrap();
    assert_eq!(entries(dir.path()), vec!["packing.h5".to_string()], "temporary file left behind");

    let back = read_packing(&path).unwrap();
    let (a, b) = (&packing.configuration, &back.configuration);
    assert_eq!(a.len(), 32);
    for (p, q) in a.positions.iter().zip(&b.positions) {
        assert_eq!(p[0].to_bits(), q[0].to_bits());
        assert_eq!(p[1].to_bits(), q[1].to_bits());
    }
    for (d, e) in a.diameters.iter().zip(&b.diameters) {
        assert_eq!(d.to_bits(), e.to_bits());
    }
    assert_eq!(b.cell.strain().to_bits(), 0.0375f64.to_bits());
    assert_eq!(a.cell.length().to_bits(), b.cell.length().to_bits());
    assert_eq!(back.phi_j, Some(0.8412345678901234));
    assert_eq!(back.dphi.map(f64::to_bits), packing.dphi.map(f64::to_bits));
    assert_eq!(back.seed, Some(u64::MAX - 6));
    assert_eq!(back.potential, SoftSpherePotential { alpha: 2.0, epsilon: 1.0 });
    let (o, p) = (packing.observables.unwrap(), back.observables.unwrap());
    assert_eq!(p.n, 32);
    assert_eq!(o.phi.to_bits(), p.phi.to_bits());
    assert!((p.phi - 0.85).abs() < 1e-12);
    assert_eq!(o.shear_stress.to_bits(), p.shear_stress.to_bits());
    assert_eq!(o.energy_per_particle.to_bits(), p.energy_per_particle.to_bits());
    assert!(p.energy_per_particle > 0.0, "a random packing at phi = 0.85 has overlaps");
    assert_eq!(o.n_rattlers, p.n_rattlers);
    assert_eq!(back.parameters.len(), 2);
    assert_eq!(back.parameters["protocol"], ParameterValue::Text("prepare".into()));
    assert_eq!(back.parameters["compression_step"], ParameterValue::Number(1e-4));
    assert_eq!(back, packing);

    // the file as another tool sees it: types and shapes of the specification
    let file = hdf5::File::open(&path).unwrap();
    assert_eq!(file.dataset("positions").unwrap().shape(), vec![32, 2]);
    assert_eq!(file.dataset("diameters").unwrap().shape(), vec![32]);
    let version: i64 = file.attr("format_version").unwrap().read_scalar().unwrap();
    assert_eq!(version, FORMAT_VERSION);
    let protocol: VarLenUnicode = file.attr("protocol").unwrap().read_scalar().unwrap();
    assert_eq!(protocol.as_str(), "prepare");
}

#[test]
fn writing_over_an_existing_file_replaces_it_and_a_refused_write_keeps_it() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("p.h5");
    let mut packing = sample_packing();
    write_packing(&path, &packing).unwrap();
    packing.phi_j = None;
    packing.parameters.clear();
    write_packing(&path, &packing).unwrap();
    let back = read_packing(&path).unwrap();
    assert_eq!(back.phi_j, None);
    assert!(back.parameters.is_empty());

    let mut bad = packing.clone();
    bad.configuration.positions[5][1] = f64::NAN;
    let msg = write_packing(&path, &bad).unwrap_err().to_string();
    assert!(msg.contains("positions") && msg.contains("row 5"), "{msg}");
    assert_eq!(read_packing(&path).unwrap(), packing, "old file damaged by a refused write");
    assert_eq!(entries(dir.path()), vec!["p.h5".to_string()]);
}

#[test]
fn minimal_file_of_another_tool_loads_without_observables() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("minimal.h5");
    write_minimal(&path, |_| {});
    let p = read_packing(&path).unwrap();
    assert_eq!(p.configuration.len(), 3);
    assert_eq!(p.configuration.diameters, MIN_DIAMETERS.to_vec());
    assert_eq!(p.configuration.positions, vec![[0.5, 0.5], [2.0, 1.5], [3.5, 4.0]]);
    assert_eq!(p.configuration.cell, LeesEdwardsBox::new(4.5, 0.1));
    assert_eq!(p.potential, SoftSpherePotential::default());
    assert_eq!((p.phi_j, p.dphi, p.seed), (None, None, None));
    assert_eq!(p.observables, None);
    assert!(p.parameters.is_empty());
}

#[test]
fn integer_widths_and_integer_valued_floats_are_accepted() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("i32.h5");
    write_minimal(&path, |f| replace_attr(f, "format_version", 1i32));
    assert_eq!(read_packing(&path).unwrap().configuration.len(), 3);

    let path = dir.path().join("mixed.h5");
    write_minimal(&path, |f| {
        replace_attr(f, "format_version", 1u8);
        replace_attr(f, "shear_strain", 0i64); // h5py: attrs["shear_strain"] = 0
        replace_attr(f, "alpha", 2.5f32);
        scalar(f, "seed", 42i32);
        scalar(f, "phi_j", 0.84f64);
    });
    let p = read_packing(&path).unwrap();
    assert_eq!(p.configuration.cell.strain(), 0.0);
    assert_eq!(p.potential.alpha, 2.5);
    assert_eq!(p.seed, Some(42));
    assert_eq!(p.phi_j, Some(0.84));
}

#[test]
fn positions_are_wrapped_into_the_box_with_the_lees_edwards_shift() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("outside.h5");
    // particle 1 above the box: crossing y = L subtracts gamma L = 0.45 from x
    write_minimal(&path, |f| {
        replace_dataset(f, "positions", &[3, 2], &[0.5, 0.5, 2.0, 6.0, -1.0, 4.0]);
    });
    let p = read_packing(&path).unwrap();
    let [x, y] = p.configuration.positions[1];
    assert!((y - 1.5).abs() < 1e-14 && (x - 1.55).abs() < 1e-14, "{x} {y}");
    let [x, y] = p.configuration.positions[2];
    assert!((x - 3.5).abs() < 1e-14 && y == 4.0, "{x} {y}");

    // absurd but finite positions still land in [0, L)² (precision is lost, nothing panics)
    write_minimal(&path, |f| {
        replace_dataset(f, "positions", &[3, 2], &[-1e300, 1e300, 1e-320, -1e-320, 4.5, 4.5]);
    });
    let p = read_packing(&path).unwrap();
    for &[x, y] in &p.configuration.positions {
        assert!((0.0..4.5).contains(&x) && (0.0..4.5).contains(&y), "{x} {y}");
    }
}

#[test]
fn complete_observables_are_read_and_partial_ones_are_not() {
    let dir = tempfile::tempdir().unwrap();
    let observables = [
        ("phi", 0.9),
        ("energy_per_particle", 1e-3),
        ("shear_stress", -2e-4),
        ("pressure", 0.05),
        ("mean_force", 1e-13),
        ("max_force", 3e-13),
        ("z", 4.25),
    ];
    let path = dir.path().join("full.h5");
    write_minimal(&path, |f| {
        for (name, v) in observables {
            scalar(f, name, v);
        }
        scalar(f, "n_rattlers", 0i64);
    });
    let o = read_packing(&path).unwrap().observables.expect("all observables present");
    assert_eq!((o.n, o.box_length, o.shear_strain), (3, 4.5, 0.1));
    assert_eq!((o.phi, o.shear_stress, o.z, o.n_rattlers), (0.9, -2e-4, 4.25, 0));

    let path = dir.path().join("partial.h5");
    write_minimal(&path, |f| scalar(f, "phi", 0.9));
    let p = read_packing(&path).unwrap();
    assert_eq!(p.observables, None);
    assert!(p.parameters.is_empty(), "a known attribute is no parameter");
}

#[test]
fn unknown_attributes_become_parameters_when_numbers_or_strings() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("extra.h5");
    write_minimal(&path, |f| {
        scalar(f, "compression_step", 1e-4f64);
        scalar(f, "max_steps", 100000i64);
        scalar(f, "protocol", "prepare".parse::<VarLenUnicode>().unwrap());
        scalar(f, "tool", FixedAscii::<16>::from_ascii("h5py").unwrap());
        scalar(f, "huge", i64::MAX); // not exactly a float64: skipped
        f.new_attr::<f64>().shape([2]).create("array").unwrap().write_raw(&[1.0, 2.0][..]).unwrap();
        f.new_attr::<f64>().shape(hdf5::Extents::null()).create("nothing").unwrap();
    });
    let p = read_packing(&path).unwrap();
    let expected: BTreeMap<String, ParameterValue> = [
        ("compression_step", ParameterValue::Number(1e-4)),
        ("max_steps", ParameterValue::Number(1e5)),
        ("protocol", ParameterValue::Text("prepare".into())),
        ("tool", ParameterValue::Text("h5py".into())),
    ]
    .into_iter()
    .map(|(k, v)| (k.to_string(), v))
    .collect();
    assert_eq!(p.parameters, expected);
}

#[test]
fn missing_or_non_hdf5_files_are_errors_naming_the_file() {
    let dir = tempfile::tempdir().unwrap();
    let missing = dir.path().join("nothing-here.h5");
    let msg = read_packing(&missing).unwrap_err().to_string();
    assert!(msg.contains("nothing-here.h5") && msg.contains("no such file"), "{msg}");

    let text = dir.path().join("notes.h5");
    std::fs::write(&text, "this is not HDF5\n").unwrap();
    let msg = read_packing(&text).unwrap_err().to_string();
    assert!(msg.contains("notes.h5") && msg.contains("HDF5"), "{msg}");
    assert!(!msg.contains('\n'), "{msg}");

    let empty = dir.path().join("empty.h5");
    std::fs::write(&empty, "").unwrap();
    assert!(read_packing(&empty).unwrap_err().to_string().contains("empty.h5"));

    let msg = read_packing(dir.path()).unwrap_err().to_string();
    assert!(msg.contains("directory"), "{msg}");
}

#[test]
fn missing_fields_are_errors_naming_the_field() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    for name in ["positions", "diameters"] {
        let msg = read_error(d, &format!("no-{name}"), |f| f.unlink(name).unwrap());
        assert!(msg.contains(&format!("required dataset '{name}' is missing")), "{msg}");
    }
    for name in ["format_version", "box_length", "shear_strain", "alpha", "epsilon"] {
        let msg = read_error(d, &format!("no-{name}"), |f| f.delete_attr(name).unwrap());
        assert!(msg.contains(&format!("required attribute '{name}' is missing")), "{msg}");
    }
    // a group where a dataset belongs
    let msg = read_error(d, "group", |f| {
        f.unlink("diameters").unwrap();
        f.create_group("diameters").unwrap();
    });
    assert!(msg.contains("'diameters'"), "{msg}");
}

#[test]
fn wrong_shapes_and_types_are_errors_naming_the_field() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let msg = read_error(d, "cols3", |f| replace_dataset(f, "positions", &[2, 3], &[1.0; 6]));
    assert!(msg.contains("dataset 'positions' has shape [2, 3] (must be [N, 2]"), "{msg}");
    let msg = read_error(d, "flat", |f| replace_dataset(f, "positions", &[6], &MIN_POSITIONS));
    assert!(msg.contains("'positions' has shape [6]"), "{msg}");
    let msg = read_error(d, "empty", |f| replace_dataset(f, "positions", &[0, 2], &[]));
    assert!(msg.contains("'positions' has shape [0, 2]"), "{msg}");
    let msg = read_error(d, "d2", |f| replace_dataset(f, "diameters", &[3, 1], &MIN_DIAMETERS));
    assert!(msg.contains("dataset 'diameters' has shape [3, 1] (must be [N])"), "{msg}");
    let msg = read_error(d, "mismatch", |f| replace_dataset(f, "diameters", &[2], &[1.0, 1.0]));
    assert!(msg.contains("N mismatch: positions has N=3 rows, diameters has 2"), "{msg}");
    let msg = read_error(d, "int-positions", |f| {
        f.unlink("positions").unwrap();
        f.new_dataset::<i64>().shape([3, 2]).create("positions").unwrap();
    });
    assert!(msg.contains("dataset 'positions' has type int64 (must be float64)"), "{msg}");
    let msg = read_error(d, "f32-diameters", |f| {
        f.unlink("diameters").unwrap();
        f.new_dataset::<f32>().shape([3]).create("diameters").unwrap();
    });
    assert!(msg.contains("dataset 'diameters' has type float32"), "{msg}");
    let msg = read_error(d, "text-box", |f| replace_attr(f, "box_length", "4.5".parse::<VarLenUnicode>().unwrap()));
    assert!(msg.contains("attribute 'box_length' has type string (must be float64)"), "{msg}");
    let msg = read_error(d, "array-alpha", |f| {
        f.delete_attr("alpha").unwrap();
        f.new_attr::<f64>().shape([2]).create("alpha").unwrap();
    });
    assert!(msg.contains("attribute 'alpha' has type array of shape [2] (must be float64)"), "{msg}");
    let msg = read_error(d, "null-epsilon", |f| {
        f.delete_attr("epsilon").unwrap();
        f.new_attr::<f64>().shape(hdf5::Extents::null()).create("epsilon").unwrap();
    });
    assert!(msg.contains("attribute 'epsilon' has type null dataspace (empty)"), "{msg}");
    let msg =
        read_error(d, "text-version", |f| replace_attr(f, "format_version", "1".parse::<VarLenUnicode>().unwrap()));
    assert!(msg.contains("attribute 'format_version' has type string"), "{msg}");
    let msg = read_error(d, "float-version", |f| replace_attr(f, "format_version", 1.5f64));
    assert!(msg.contains("attribute 'format_version' has type float (must be integer)"), "{msg}");
}

#[test]
fn out_of_range_values_are_errors_naming_the_field_and_range() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let msg = read_error(d, "version7", |f| replace_attr(f, "format_version", 7i64));
    assert!(msg.ends_with("format_version = 7 is not supported (this build reads 1)"), "{msg}");
    let msg = read_error(d, "negbox", |f| replace_attr(f, "box_length", -3.0f64));
    assert!(msg.ends_with("attribute 'box_length' = -3 is out of range (must be finite and > 0)"), "{msg}");
    let msg = read_error(d, "nanbox", |f| replace_attr(f, "box_length", f64::NAN));
    assert!(msg.contains("attribute 'box_length' = NaN is out of range"), "{msg}");
    let msg = read_error(d, "smallbox", |f| replace_attr(f, "box_length", 3.1f64));
    assert!(
        msg.contains("attribute 'box_length' = 3.1 is too small for the largest diameter 1.4")
            && msg.contains("L must exceed 2*(max diameter + 0.2) = 3.19"),
        "{msg}"
    );
    let msg = read_error(d, "infstrain", |f| replace_attr(f, "shear_strain", f64::INFINITY));
    assert!(msg.contains("attribute 'shear_strain' = inf is out of range (must be finite)"), "{msg}");
    let msg = read_error(d, "alpha1", |f| replace_attr(f, "alpha", 1.0f64));
    assert!(msg.contains("attribute 'alpha' = 1 is out of range (must be finite and > 1)"), "{msg}");
    let msg = read_error(d, "eps0", |f| replace_attr(f, "epsilon", 0.0f64));
    assert!(msg.contains("attribute 'epsilon' = 0 is out of range (must be finite and > 0)"), "{msg}");
    let msg =
        read_error(d, "nanpos", |f| replace_dataset(f, "positions", &[3, 2], &[0.5, 0.5, 2.0, f64::NAN, 3.5, 4.0]));
    assert!(msg.contains("dataset 'positions' row 1 = [2, NaN] is out of range"), "{msg}");
    let msg = read_error(d, "infpos", |f| {
        replace_dataset(f, "positions", &[3, 2], &[0.5, 0.5, 2.0, 1.5, f64::NEG_INFINITY, 4.0])
    });
    assert!(msg.contains("dataset 'positions' row 2 = [-inf, 4]"), "{msg}");
    // x + (image shift) overflows to inf while wrapping: refused, not wrapped into NaN
    let msg = read_error(d, "farpos", |f| {
        replace_dataset(f, "positions", &[3, 2], &[0.5, 0.5, 2.0, 1.5, f64::MAX, -f64::MAX])
    });
    assert!(msg.contains("dataset 'positions' row 2") && msg.contains("wrap"), "{msg}");
    let msg = read_error(d, "negdiam", |f| replace_dataset(f, "diameters", &[3], &[1.0, -1.4, 1.0]));
    assert!(msg.contains("dataset 'diameters' entry 1 = -1.4 is out of range (must be finite and > 0)"), "{msg}");
    let msg = read_error(d, "zerodiam", |f| replace_dataset(f, "diameters", &[3], &[1.0, 1.4, 0.0]));
    assert!(msg.contains("dataset 'diameters' entry 2 = 0"), "{msg}");
    let msg = read_error(d, "nandiam", |f| replace_dataset(f, "diameters", &[3], &[f64::NAN, 1.4, 1.0]));
    assert!(msg.contains("dataset 'diameters' entry 0 = NaN"), "{msg}");
    let msg = read_error(d, "negseed", |f| scalar(f, "seed", -1i64));
    assert!(msg.contains("attribute 'seed' = -1 is out of range"), "{msg}");
    let msg = read_error(d, "negrattlers", |f| scalar(f, "n_rattlers", -2i32));
    assert!(msg.contains("attribute 'n_rattlers' = -2 is out of range"), "{msg}");
    let msg = read_error(d, "nanphij", |f| scalar(f, "phi_j", f64::NAN));
    assert!(msg.contains("attribute 'phi_j' = NaN"), "{msg}");
}

#[test]
fn refused_writes_leave_no_file_behind() {
    let dir = tempfile::tempdir().unwrap();
    let good = sample_packing();

    let nowhere = dir.path().join("no-such-dir").join("p.h5");
    let msg = write_packing(&nowhere, &good).unwrap_err().to_string();
    assert!(msg.contains("no-such-dir") && msg.contains("does not exist"), "{msg}");

    let target: PathBuf = dir.path().join("p.h5");
    let mut cases: Vec<(&str, PackingFile)> = Vec::new();
    let mut p = good.clone();
    p.configuration.positions[0][0] = f64::NAN;
    cases.push(("positions", p));
    let mut p = good.clone();
    p.configuration.diameters[3] = -1.0;
    cases.push(("diameters", p));
    let mut p = good.clone();
    p.configuration.diameters.pop();
    cases.push(("N mismatch", p));
    let mut p = good.clone();
    p.configuration.cell = LeesEdwardsBox::new(3.0, 0.0);
    cases.push(("box_length", p));
    let mut p = good.clone();
    p.potential.alpha = 0.5;
    cases.push(("alpha", p));
    let mut p = good.clone();
    p.configuration.shear_affinely(0.01); // observables now describe another strain
    cases.push(("observables", p));
    let mut p = good.clone();
    p.parameters.insert("phi".into(), ParameterValue::Number(0.9));
    cases.push(("'phi' collides", p));
    let mut p = good.clone();
    p.parameters.insert("step".into(), ParameterValue::Number(f64::NAN));
    cases.push(("parameter 'step'", p));
    let mut p = good.clone();
    p.dphi = Some(f64::INFINITY);
    cases.push(("dphi", p));
    let empty = Configuration::new(vec![], vec![], LeesEdwardsBox::new(10.0, 0.0));
    cases.push(("positions", PackingFile { configuration: empty, observables: None, ..good }));
    for (field, packing) in cases {
        let msg = write_packing(&target, &packing).unwrap_err().to_string();
        assert!(msg.contains(field), "expected '{field}' in: {msg}");
        assert!(msg.contains("p.h5"), "{msg}");
        assert!(entries(dir.path()).is_empty(), "after '{field}': {:?}", entries(dir.path()));
    }

    // a directory in the target's place: the rename fails and the temporary file is removed
    std::fs::create_dir(&target).unwrap();
    assert!(write_packing(&target, &sample_packing()).is_err());
    assert_eq!(entries(dir.path()), vec!["p.h5".to_string()]);
}

/// The interpreter for the h5py cross-check: `$JAMRHEO_PYTHON`, else `python3`.
fn python_with_h5py() -> Option<String> {
    let python = std::env::var("JAMRHEO_PYTHON").unwrap_or_else(|_| "python3".into());
    let ok = std::process::Command::new(&python)
        .args(["-c", "import h5py"])
        .output()
        .map(|o| o.status.success())
        .unwrap_or(false);
    ok.then_some(python)
}

/// The first ```python block of docs/packing-format.md.
fn docs_python_snippet() -> String {
    let docs = Path::new(env!("CARGO_MANIFEST_DIR")).join("docs/packing-format.md");
    let text = std::fs::read_to_string(docs).unwrap();
    let start = text.find("```python\n").expect("a python block in the docs") + 10;
    let len = text[start..].find("```").unwrap();
    text[start..start + len].to_string()
}

const H5PY_READER: &str = r#"
import json, sys
import h5py, numpy as np
with h5py.File(sys.argv[1], "r") as f:
    p, d = f["positions"], f["diameters"]
    bits = lambda a: np.ascontiguousarray(a[()], dtype="<f8").view("<u8").ravel().tolist()
    print(json.dumps({
        "positions": [str(p.dtype), list(p.shape), bits(p)],
        "diameters": [str(d.dtype), list(d.shape), bits(d)],
        "attrs": {k: type(v).__name__ for k, v in f.attrs.items()},
        "protocol": f.attrs["protocol"],
        "seed": int(f.attrs["seed"]),
    }))
"#;

/// Only where h5py is installed (skipped otherwise): h5py reads our file bit for bit with the
/// specified types, and the docs' h5py snippet writes a file that loads.
#[test]
fn h5py_reads_our_files_and_the_docs_snippet_writes_a_valid_one() {
    let Some(python) = python_with_h5py() else {
        eprintln!("skipped: no python3 with h5py (set JAMRHEO_PYTHON to an interpreter that has it)");
        return;
    };
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("ours.h5");
    let packing = sample_packing();
    write_packing(&path, &packing).unwrap();
    let out = std::process::Command::new(&python).args(["-c", H5PY_READER]).arg(&path).output().unwrap();
    assert!(out.status.success(), "h5py: {}", String::from_utf8_lossy(&out.stderr));
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let cfg = &packing.configuration;
    let bits: Vec<u64> = cfg.positions.iter().flat_map(|p| [p[0].to_bits(), p[1].to_bits()]).collect();
    assert_eq!(v["positions"], serde_json::json!(["float64", [32, 2], bits]));
    let bits: Vec<u64> = cfg.diameters.iter().map(|d| d.to_bits()).collect();
    assert_eq!(v["diameters"], serde_json::json!(["float64", [32], bits]));
    let attrs = &v["attrs"];
    assert_eq!(attrs["format_version"], "int64");
    assert_eq!(attrs["n_rattlers"], "int64");
    assert_eq!(attrs["seed"], "uint64");
    for name in ["box_length", "shear_strain", "alpha", "epsilon", "phi", "shear_stress", "z"] {
        assert_eq!(attrs[name], "float64", "{name}");
    }
    assert_eq!(attrs["protocol"], "str");
    assert_eq!(v["protocol"], "prepare");
    assert_eq!(v["seed"].as_u64(), packing.seed);

    let status = std::process::Command::new(&python)
        .args(["-c", &docs_python_snippet()])
        .current_dir(dir.path())
        .status()
        .unwrap();
    assert!(status.success());
    let p = read_packing(&dir.path().join("minimal.h5")).unwrap();
    assert_eq!(p.configuration.positions, vec![[0.5, 0.5], [2.0, 1.5], [3.5, 4.0]]);
    assert_eq!(p.configuration.cell, LeesEdwardsBox::new(4.5, 0.0));
    assert_eq!(p.observables, None);
}

#[test]
fn truncated_files_are_errors_not_panics() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("whole.h5");
    write_packing(&path, &sample_packing()).unwrap();
    let bytes = std::fs::read(&path).unwrap();
    let cut_path = dir.path().join("cut.h5");
    for cut in [1, 8, 96, 512, bytes.len() / 2, bytes.len() - 1] {
        std::fs::write(&cut_path, &bytes[..cut]).unwrap();
        let msg = read_packing(&cut_path).expect_err(&format!("cut at {cut}")).to_string();
        assert!(msg.contains("cut.h5") && !msg.contains('\n'), "{msg}");
    }
}
