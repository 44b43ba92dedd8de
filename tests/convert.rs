//! Configurations in other programs' formats on real files: LAMMPS data files and extended
//! XYZ round-trip a packing (positions, diameters, `L`, Lees-Edwards offset and strain), the
//! real binary converts between them and out of result files, and ASE reads what it writes
//! (where python3 has `ase`).

mod common;

use std::collections::BTreeMap;
use std::path::Path;

use common::cli::jamrheo;
use jamrheo::io::convert::{convert, read_packing_any, Format, Request};
use jamrheo::io::results::{write_results, ResultFile};
use jamrheo::io::text::{Frame, Metadata};
use jamrheo::io::{lammps, read_packing, write_packing, xyz, PackingFile, ParameterValue};
use jamrheo::kernel::{Configuration, Interaction, SoftSpherePotential};

/// A jammed 32-disc packing sheared to γ = 1.3 (offset (γ − 1) L), with metadata.
fn packing() -> PackingFile {
    let mut cfg = common::packings::jammed(32, 11);
    cfg.shear_affinely(1.3);
    let potential = SoftSpherePotential { alpha: 2.5, epsilon: 0.75 };
    PackingFile {
        observables: Some(Interaction::new(potential).observables(&cfg)),
        configuration: cfg,
        potential,
        phi_j: Some(0.8412345678901234),
        dphi: Some(0.0387654321098766),
        seed: Some(u64::MAX - 1),
        parameters: BTreeMap::new(),
    }
}

/// Positions, diameters, `L`, offset and strain agree to `1e-12` (absolute, in `D_S`).
fn assert_same_configuration(a: &Configuration, b: &Configuration) {
    assert_eq!(a.len(), b.len());
    let tol = 1e-12;
    assert!((a.cell.length() - b.cell.length()).abs() <= tol, "L {} vs {}", a.cell.length(), b.cell.length());
    assert!((a.cell.image_offset() - b.cell.image_offset()).abs() <= tol, "offset");
    assert!((a.cell.strain() - b.cell.strain()).abs() <= tol, "strain {} vs {}", a.cell.strain(), b.cell.strain());
    for j in 0..a.len() {
        for k in 0..2 {
            assert!(
                (a.positions[j][k] - b.positions[j][k]).abs() <= tol,
                "particle {j}: {:?} vs {:?}",
                a.positions[j],
                b.positions[j]
            );
        }
        assert!((a.diameters[j] - b.diameters[j]).abs() <= tol, "diameter {j}");
    }
}

#[test]
fn a_lammps_data_file_round_trips_positions_diameters_box_and_offset() {
    let dir = tempfile::tempdir().unwrap();
    let p = packing();
    let data = dir.path().join("p.data");
    lammps::write_lammps(&data, &Frame::from_packing(&p)).unwrap();
    let text = std::fs::read_to_string(&data).unwrap();
    // the tilt is the remapped offset, in the range LAMMPS accepts
    let l = p.configuration.cell.length();
    let tilt_line = text.lines().find(|l| l.ends_with(" xy xz yz")).unwrap();
    let xy: f64 = tilt_line.split_whitespace().next().unwrap().parse().unwrap();
    let offset = p.configuration.cell.image_offset();
    assert!(p.configuration.cell.strain() > 1.0 && offset != 0.0, "a strain past 1, remapped");
    assert!(xy == offset && xy.abs() <= l / 2.0, "{tilt_line}");
    assert!(text.contains("\n2 atom types\n"), "bidisperse: two size classes");

    let back = lammps::read_lammps(&data).unwrap();
    assert_same_configuration(&back.configuration, &p.configuration);
    assert_eq!(back.configuration, p.configuration, "and in fact bit for bit");
    assert_eq!(back.metadata, Frame::from_packing(&p).metadata);

    // through the packing file: what `convert p.data p.h5` writes reads back as the packing
    let h5 = dir.path().join("back.h5");
    convert(&Request { input: data.clone(), output: h5.clone(), ..Request::default() }).unwrap();
    let q = read_packing(&h5).unwrap();
    assert_same_configuration(&q.configuration, &p.configuration);
    assert_eq!((q.potential, q.phi_j, q.dphi, q.seed), (p.potential, p.phi_j, p.dphi, p.seed));
    assert_eq!(q.observables, p.observables, "recomputed with the same potential");
    assert_eq!(q.parameters.get("converted_from"), Some(&ParameterValue::Text("p.data".into())));
}

#[test]
fn extended_xyz_round_trips_and_a_foreign_lammps_file_needs_the_potential() {
    let dir = tempfile::tempdir().unwrap();
    let p = packing();
    let xyz_path = dir.path().join("p.xyz");
    xyz::write_xyz(&xyz_path, &[Frame::from_packing(&p)]).unwrap();
    let frames = xyz::read_xyz(&xyz_path).unwrap();
    assert_eq!(frames.len(), 1);
    assert_same_configuration(&frames[0].configuration, &p.configuration);
    let q = read_packing_any(&xyz_path, None, &Metadata::default()).unwrap();
    assert_eq!((q.configuration, q.potential, q.seed), (p.configuration.clone(), p.potential, p.seed));

    // a data file without jamrheo's title words: α and ε come from flags, or the error names them
    let text = lammps::to_string(&Frame::from_packing(&p));
    let foreign = dir.path().join("foreign.lmp");
    std::fs::write(&foreign, text.replacen(text.lines().next().unwrap(), "LAMMPS data file via write_data", 1))
        .unwrap();
    let e = read_packing_any(&foreign, None, &Metadata::default()).unwrap_err().to_string();
    assert!(e.ends_with("foreign.lmp: a packing file needs alpha and epsilon and the input does not say them (give --alpha and --epsilon)"), "{e}");
    let q = read_packing_any(&foreign, None, &Metadata { alpha: Some(2.0), epsilon: Some(1.0), ..Metadata::default() })
        .unwrap();
    // without shear_strain the strain is the tilt over L: the same box, the history lost
    let offset = p.configuration.cell.image_offset();
    assert!((q.configuration.cell.strain() - offset / p.configuration.cell.length()).abs() < 1e-15);
    assert!((q.configuration.cell.image_offset() - p.configuration.cell.image_offset()).abs() < 1e-12);
    assert_eq!(q.configuration.positions, p.configuration.positions);
    assert_eq!((q.potential.alpha, q.phi_j, q.seed), (2.0, None, None));
}

/// A result file of kind `step` with two configurations, as a step job writes them.
fn result_file(path: &Path) -> ResultFile {
    let p = packing();
    let mut relaxed = p.configuration.clone();
    relaxed.shear_affinely(0.01);
    let mut r = ResultFile::new("step");
    r.number("gamma", 0.01).configuration("post_step", &p.configuration).configuration("relaxed", &relaxed);
    write_results(path, &r).unwrap();
    r
}

fn stderr(o: &std::process::Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

#[test]
fn the_binary_converts_refuses_to_overwrite_and_exports_result_configurations() {
    let dir = tempfile::tempdir().unwrap();
    let d = |name: &str| dir.path().join(name).to_string_lossy().into_owned();
    write_packing(Path::new(&d("p.h5")), &packing()).unwrap();

    let o = jamrheo(&["convert", &d("p.h5"), &d("p.data")]);
    assert!(o.status.success(), "{}", stderr(&o));
    let out = String::from_utf8_lossy(&o.stdout);
    assert!(out.contains("(packing) -> ") && out.ends_with("(lammps): N = 32\n"), "{out}");
    let o = jamrheo(&["convert", &d("p.data"), &d("p.h5")]);
    assert_eq!(o.status.code(), Some(1));
    assert_eq!(stderr(&o), format!("error: {}: exists (give --force to replace it)\n", d("p.h5")));
    let o = jamrheo(&["convert", &d("p.data"), &d("q.bin"), "--to", "packing", "--format", "json"]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert_eq!(
        String::from_utf8_lossy(&o.stdout),
        "{\"from\":\"lammps\",\"to\":\"packing\",\"frames\":[{\"name\":\"\",\"n\":32}]}\n"
    );
    assert_eq!(read_packing(Path::new(&d("q.bin"))).unwrap().configuration, packing().configuration);
    let o = jamrheo(&["convert", &d("q.bin"), &d("p.data"), "--from", "packing", "--force", "--seed", "5"]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert_eq!(lammps::read_lammps(Path::new(&d("p.data"))).unwrap().metadata.seed, Some(5));

    // a parse error is one line naming the line and the field; nothing is written
    let bad = std::fs::read_to_string(d("p.data")).unwrap().replacen("Atoms # sphere", "Atoms # atomic", 1);
    std::fs::write(d("bad.data"), bad).unwrap();
    let o = jamrheo(&["convert", &d("bad.data"), &d("bad.xyz")]);
    assert_eq!(o.status.code(), Some(1));
    assert_eq!(
        stderr(&o),
        format!(
            "error: LAMMPS data file {}: line 11: Atoms # atomic: only atom_style sphere is supported\n",
            d("bad.data")
        )
    );
    assert!(!dir.path().join("bad.xyz").exists());

    // a result file: every configuration as one frame of an XYZ file, or one by --frame
    let r = result_file(Path::new(&d("step.h5")));
    let o = jamrheo(&["convert", &d("step.h5"), &d("step.xyz")]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(String::from_utf8_lossy(&o.stdout).ends_with("(xyz): post_step (N = 32), relaxed (N = 32)\n"));
    let frames = xyz::read_xyz(Path::new(&d("step.xyz"))).unwrap();
    let names: Vec<_> = frames.iter().map(|f| f.name.clone().unwrap()).collect();
    assert_eq!(names, ["post_step", "relaxed"]);
    assert_eq!(frames[1].configuration, r.configurations["relaxed"]);
    let o = jamrheo(&["convert", &d("step.h5"), &d("relaxed.data")]);
    assert_eq!(o.status.code(), Some(1));
    assert!(
        stderr(&o).ends_with("step.h5: holds 2 configurations (post_step, relaxed); give --frame NAME to take one\n"),
        "{}",
        stderr(&o)
    );
    let o = jamrheo(&["convert", &d("step.h5"), &d("relaxed.data"), "--frame", "relaxed"]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert_eq!(lammps::read_lammps(Path::new(&d("relaxed.data"))).unwrap().configuration, r.configurations["relaxed"]);
    let o =
        jamrheo(&["convert", &d("step.xyz"), &d("relaxed.h5"), "--frame", "relaxed", "--alpha", "2", "--epsilon", "1"]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert_eq!(read_packing(Path::new(&d("relaxed.h5"))).unwrap().configuration, r.configurations["relaxed"]);
    assert_eq!(Format::of_extension(Path::new("x.EXTXYZ")), Some(Format::Xyz));
}

/// The interpreter for the ASE cross-check: `$JAMRHEO_PYTHON`, else `python3`, where it has `ase`.
fn python_with_ase() -> Option<String> {
    let python = std::env::var("JAMRHEO_PYTHON").unwrap_or_else(|_| "python3".into());
    let ok = std::process::Command::new(&python)
        .args(["-c", "import ase.io"])
        .output()
        .map(|o| o.status.success())
        .unwrap_or(false);
    ok.then_some(python)
}

const ASE_READER: &str = r#"
import sys, json
import ase.io
frames = ase.io.read(sys.argv[1], index=":")
print(json.dumps([{
    "n": len(a),
    "cell": a.cell[:].tolist(),
    "pbc": [bool(x) for x in a.pbc],
    "radius": a.arrays["radius"].tolist(),
    "xy": a.positions[:, :2].tolist(),
    "frame": a.info.get("frame"),
    "strain": float(a.info["shear_strain"]),
} for a in frames]))
"#;

/// Only where python3 has ASE (skipped otherwise): `ase.io.read` opens the exported file, with
/// its N, the sheared cell, the radii and the positions exact.
#[test]
fn ase_reads_the_exported_extended_xyz() {
    let Some(python) = python_with_ase() else {
        eprintln!("skipped: no python3 with ase (set JAMRHEO_PYTHON to an interpreter that has it)");
        return;
    };
    let dir = tempfile::tempdir().unwrap();
    let r = result_file(&dir.path().join("step.h5"));
    let out = dir.path().join("step.xyz");
    let o = jamrheo(&["convert", &dir.path().join("step.h5").to_string_lossy(), &out.to_string_lossy()]);
    assert!(o.status.success(), "{}", stderr(&o));
    let o = std::process::Command::new(python).args(["-c", ASE_READER]).arg(&out).output().unwrap();
    assert!(o.status.success(), "ase: {}", stderr(&o));
    let frames: Vec<serde_json::Value> = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(frames.len(), 2);
    for (f, name) in frames.iter().zip(["post_step", "relaxed"]) {
        let c = &r.configurations[name];
        let l = c.cell.length();
        assert_eq!(f["n"], 32);
        assert_eq!(f["frame"], name);
        assert_eq!(f["pbc"], serde_json::json!([true, true, false]));
        assert_eq!(f["cell"], serde_json::json!([[l, 0.0, 0.0], [c.cell.image_offset(), l, 0.0], [0.0, 0.0, 1.0]]));
        assert_eq!(f["strain"].as_f64(), Some(c.cell.strain()));
        for j in 0..32 {
            assert_eq!(f["radius"][j].as_f64(), Some(c.diameters[j] / 2.0));
            assert_eq!(f["xy"][j][0].as_f64(), Some(c.positions[j][0]));
            assert_eq!(f["xy"][j][1].as_f64(), Some(c.positions[j][1]));
        }
    }
}
