//! `jamrheo modes` as a user runs it: a real process on real HDF5 files (a packing, and a
//! step-strain result file in the layout of `jamrheo step`: kind "step", configurations
//! `post_step`, `relaxed`, series `time`, `g_t`, `energy_t`, attribute `gamma`).

mod common;

use common::cli::jamrheo;
use common::packings::jammed;
use jamrheo::io::{read_results, write_packing, write_results, PackingFile, ResultFile};
use jamrheo::kernel::{Configuration, SoftSpherePotential};
use jamrheo::protocol::modes::{ModeParameters, StepData, VibrationalAnalysis};
use jamrheo::protocol::step::{step_strain, StepParameters};
use std::path::{Path, PathBuf};

fn packing_file(dir: &Path, c: &Configuration) -> PathBuf {
    let path = dir.join("packing.h5");
    let packing = PackingFile {
        configuration: c.clone(),
        potential: SoftSpherePotential::default(),
        phi_j: None,
        dphi: None,
        seed: Some(2),
        observables: None,
        parameters: Default::default(),
    };
    write_packing(&path, &packing).unwrap();
    path
}

/// A step result file as `jamrheo step` writes it.
fn step_file(dir: &Path, c: &Configuration, gamma: f64) -> PathBuf {
    let step = step_strain(StepParameters::new(gamma), c.clone()).unwrap();
    let mut r = ResultFile::new("step");
    r.number("gamma", gamma)
        .curve("time", step.samples.iter().map(|s| s.time).collect())
        .curve("g_t", step.samples.iter().map(|s| s.modulus).collect())
        .curve("energy_t", step.samples.iter().map(|s| s.energy).collect())
        .configuration("post_step", &step.post_step)
        .configuration("relaxed", &step.relaxed);
    let path = dir.join("step.h5");
    write_results(&path, &r).unwrap();
    path
}

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

#[test]
fn modes_prints_the_documented_json_and_stores_the_step_predictions() {
    let dir = tempfile::tempdir().unwrap();
    let c = jammed(64, 2);
    let packing = packing_file(dir.path(), &c);
    let step = step_file(dir.path(), &c, 1e-7);
    let out = dir.path().join("modes.h5");

    // the packing alone, sequential (-j 1) as the library's default
    let o = jamrheo(&["modes", s(&packing), "--omega", "0.001,0.1", "-j", "1", "--out", s(&out), "--format", "json"]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    let mut keys: Vec<&str> = v.as_object().unwrap().keys().map(|k| k.as_str()).collect();
    keys.sort();
    assert_eq!(keys, ["g_aff", "g_qs", "g_star", "lowest_nonzero", "n_modes", "n_zero_modes"]);
    let lib = VibrationalAnalysis::new(&c, ModeParameters::default()).unwrap();
    assert_eq!(v["n_modes"], lib.n_modes());
    assert_eq!(v["n_zero_modes"], 2);
    assert_eq!(v["g_qs"].as_f64().unwrap(), lib.quasi_static_modulus());
    assert_eq!(v["g_aff"].as_f64().unwrap(), lib.affine_modulus());
    assert_eq!(v["lowest_nonzero"].as_f64().unwrap(), lib.lowest_nonzero());
    let g_star = v["g_star"].as_array().unwrap();
    assert_eq!(g_star.len(), 2);
    let (gp, gpp) = lib.complex_modulus(0.1);
    assert_eq!(g_star[1]["omega"].as_f64().unwrap(), 0.1);
    assert_eq!(g_star[1]["g_prime"].as_f64().unwrap(), gp);
    assert_eq!(g_star[1]["g_double_prime"].as_f64().unwrap(), gpp);
    let r = read_results(&out).unwrap();
    assert_eq!(r.kind, "modes");
    assert_eq!(r.series["eigenvalues"], lib.eigenvalues);
    assert!(!r.series.contains_key("eigenvectors"), "eigenvectors are off by default");
    assert!(!r.series.contains_key("dg_harmonic"));

    // with the step: the relaxed configuration is analysed, predictions beside the simulation
    let o = jamrheo(&["modes", s(&packing), "--step", s(&step), "-j", "1", "--out", s(&out), "--eigenvectors"]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let r = read_results(&out).unwrap();
    let n_modes = r.series["eigenvalues"].len();
    assert_eq!(r.series["eigenvectors"].len(), n_modes * n_modes);
    let time = &r.series["time"];
    for k in ["dg_simulated", "de_simulated", "dg_harmonic", "de_harmonic", "g_t_modes"] {
        assert_eq!(r.series[k].len(), time.len(), "{k}");
    }
    assert_eq!(r.series["a_lambda"].len(), r.series["rho_lambda"].len());
    let (sim, harm) = (&r.series["dg_simulated"], &r.series["dg_harmonic"]);
    assert!((harm[0] - sim[0]).abs() < 1e-4 * sim[0], "ΔG(0): {} vs {}", harm[0], sim[0]);
    // the file's step data and the library's agree
    let data = StepData::from_result_file(&read_results(&step).unwrap()).unwrap();
    assert_eq!(data.dt, None);
    let lib = VibrationalAnalysis::new(&data.relaxed, ModeParameters::default()).unwrap();
    assert_eq!(r.series["dg_harmonic"], lib.step_analysis(&data).unwrap().dg_harmonic);
}

#[test]
fn modes_bad_input_gets_a_one_line_error_and_writes_nothing() {
    let dir = tempfile::tempdir().unwrap();
    let c = jammed(32, 1);
    let packing = packing_file(dir.path(), &c);
    let out = dir.path().join("modes.h5");
    // a result file of another kind given as --step
    let mut r = ResultFile::new("aqs");
    r.number("gamma", 1e-7);
    let wrong = dir.path().join("aqs.h5");
    write_results(&wrong, &r).unwrap();
    let missing = dir.path().join("none.h5");
    for args in [
        vec!["modes", s(&packing), "--step", s(&wrong), "--out", s(&out)],
        vec!["modes", s(&missing), "--out", s(&out)],
        vec!["modes", s(&packing), "--omega=-1", "--out", s(&out)],
        vec!["modes", s(&packing), "--bins-per-decade", "0", "--out", s(&out)],
    ] {
        let o = jamrheo(&args);
        assert!(!o.status.success(), "{args:?} must fail");
        let e = String::from_utf8_lossy(&o.stderr).trim().to_string();
        assert_eq!(e.lines().count(), 1, "{args:?}: one-line error expected, got: {e}");
        assert!(!out.exists(), "{args:?} wrote an output file");
    }
}
