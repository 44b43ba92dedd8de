//! The command line as a user runs it: real processes, real HDF5 files, kill -9 and resume.

mod common;

use common::cli::{command, jamrheo};
use jamrheo::io::read_packing;
use std::path::Path;
use std::process::{Output, Stdio};
use std::time::{Duration, Instant};

fn stderr_line(o: &Output) -> String {
    let e = String::from_utf8_lossy(&o.stderr).trim().to_string();
    assert_eq!(e.lines().count(), 1, "one-line error expected, got: {e}");
    e
}

fn make_random_packing(dir: &Path) -> std::path::PathBuf {
    let cfg = jamrheo::random::random_configuration(96, &jamrheo::kernel::Mixture::default(), 0.86, 5);
    let path = dir.join("random.h5");
    jamrheo::io::write_packing(
        &path,
        &jamrheo::io::PackingFile {
            configuration: cfg,
            potential: Default::default(),
            phi_j: None,
            dphi: None,
            seed: Some(5),
            observables: None,
            parameters: Default::default(),
        },
    )
    .unwrap();
    path
}

#[test]
fn inspect_prints_exactly_the_documented_json_keys() {
    let dir = tempfile::tempdir().unwrap();
    let input = make_random_packing(dir.path());
    let o = jamrheo(&["inspect", input.to_str().unwrap(), "--format", "json"]);
    assert!(o.status.success());
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    let mut keys: Vec<&str> = v.as_object().unwrap().keys().map(|s| s.as_str()).collect();
    keys.sort_unstable();
    let mut expected = vec![
        "n",
        "phi",
        "box_length",
        "shear_strain",
        "energy_per_particle",
        "shear_stress",
        "pressure",
        "mean_force",
        "max_force",
        "z",
        "n_rattlers",
    ];
    expected.sort_unstable();
    assert_eq!(keys, expected);
    assert_eq!(v["n"], 96);
    assert!((v["phi"].as_f64().unwrap() - 0.86).abs() < 1e-12);
    assert!(v["energy_per_particle"].as_f64().unwrap() > 1e-3, "random start overlaps");
}

#[test]
fn minimize_writes_a_force_balanced_shear_stabilised_packing() {
    let dir = tempfile::tempdir().unwrap();
    let input = make_random_packing(dir.path());
    let out = dir.path().join("min.h5");
    let o = jamrheo(&[
        "minimize",
        input.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
        "--shear-stabilize",
        "--format",
        "json",
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert!(v["mean_force"].as_f64().unwrap() < 1e-14);
    assert!(v["shear_stress"].as_f64().unwrap().abs() < 1e-13);
    // inspect recomputes the same numbers from the written file
    let i = jamrheo(&["inspect", out.to_str().unwrap(), "--format", "json"]);
    let w: serde_json::Value = serde_json::from_slice(&i.stdout).unwrap();
    assert_eq!(v["energy_per_particle"], w["energy_per_particle"]);
    assert_eq!(v["shear_strain"], w["shear_strain"]);
    assert!(w["mean_force"].as_f64().unwrap() < 1e-14);
}

#[test]
fn minimize_of_the_benchmark_start_converges() {
    // the benchmarks' start (benches/support/start.rs): N = 1156, φ = 0.86, seed 20240601
    let dir = tempfile::tempdir().unwrap();
    let input = dir.path().join("start.h5");
    let cfg = jamrheo::random::random_configuration(1156, &jamrheo::kernel::Mixture::default(), 0.86, 20240601);
    let packing = jamrheo::io::PackingFile {
        configuration: cfg,
        potential: Default::default(),
        phi_j: None,
        dphi: None,
        seed: Some(20240601),
        observables: None,
        parameters: Default::default(),
    };
    jamrheo::io::write_packing(&input, &packing).unwrap();
    let out = dir.path().join("start-min.h5");
    let o = jamrheo(&["minimize", input.to_str().unwrap(), "--out", out.to_str().unwrap(), "--format", "json"]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(v["n"], 1156);
    assert!(v["mean_force"].as_f64().unwrap() < 1e-14);
    assert!(v["pressure"].as_f64().unwrap() > 0.0, "jammed at phi = 0.86");
}

#[test]
fn bad_input_gets_a_one_line_error_and_writes_nothing() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let missing = d.join("missing.h5");
    let o = jamrheo(&["inspect", missing.to_str().unwrap()]);
    assert!(!o.status.success());
    assert!(stderr_line(&o).contains("missing.h5"));

    let not_hdf5 = d.join("text.h5");
    std::fs::write(&not_hdf5, "hello").unwrap();
    let out = d.join("out.h5");
    let o = jamrheo(&["minimize", not_hdf5.to_str().unwrap(), "--out", out.to_str().unwrap()]);
    assert!(!o.status.success());
    stderr_line(&o);
    assert!(!out.exists());

    let input = make_random_packing(d);
    let o = jamrheo(&["minimize", input.to_str().unwrap(), "--out", out.to_str().unwrap(), "--max-iterations", "5"]);
    assert!(!o.status.success());
    assert!(stderr_line(&o).contains("did not converge"));
    assert!(!out.exists(), "nothing half-written");

    let o = jamrheo(&["minimize", input.to_str().unwrap(), "--out", out.to_str().unwrap(), "--tolerance=-1"]);
    assert!(stderr_line(&o).contains("--tolerance"));

    let pdir = d.join("p");
    for (args, field) in [
        (vec!["--n", "8", "--seed", "1", "--dphi", "1e-3"], "--n"),
        (vec!["--n", "64", "--seed", "1", "--dphi", "0.7"], "--dphi"),
        (vec!["--n", "64", "--seed", "1", "--dphi", "1e-3", "--alpha", "0.5"], "alpha"),
    ] {
        let mut full = vec!["prepare", "--out", pdir.to_str().unwrap()];
        full.extend(args);
        let o = jamrheo(&full);
        assert!(!o.status.success());
        assert!(stderr_line(&o).contains(field), "{field}");
    }
    assert!(!pdir.exists() || std::fs::read_dir(&pdir).unwrap().count() == 0);
    // clap's own errors (not a number) also exit non-zero
    let o = jamrheo(&["prepare", "--n", "64", "--seed", "1", "--dphi", "abc", "--out", "x"]);
    assert!(!o.status.success());
    assert_eq!(o.status.code(), Some(2));
}

#[test]
fn prepare_killed_with_sigkill_resumes_to_a_bitwise_identical_result() {
    let dir = tempfile::tempdir().unwrap();
    let a = dir.path().join("a");
    let b = dir.path().join("b");
    let args = |out: &Path| {
        vec![
            "prepare".to_string(),
            "--n".into(),
            "64".into(),
            "--seed".into(),
            "3".into(),
            "--dphi".into(),
            "1e-3,-1e-3".into(),
            "--out".into(),
            out.display().to_string(),
            "--checkpoint-interval".into(),
            "0.05".into(),
            "--format".into(),
            "json".into(),
        ]
    };
    // interrupted run: kill -9 twice once checkpoints exist, then let it finish
    let checkpoint = b.join(".prepare-seed3.checkpoint.h5");
    for round in 0..2 {
        let mut child = command().args(args(&b)).stdout(Stdio::null()).stderr(Stdio::null()).spawn().unwrap();
        let start = Instant::now();
        while !checkpoint.exists() && start.elapsed() < Duration::from_secs(60) {
            std::thread::sleep(Duration::from_millis(20));
        }
        std::thread::sleep(Duration::from_millis(1200 + 700 * round));
        child.kill().unwrap(); // SIGKILL
        child.wait().unwrap();
        assert!(checkpoint.exists(), "round {round}: checkpoint survives kill -9");
        let outputs = std::fs::read_dir(&b)
            .unwrap()
            .filter(|e| !e.as_ref().unwrap().file_name().to_string_lossy().starts_with('.'));
        assert_eq!(outputs.count(), 0, "no packing is written before training ends");
    }
    let resumed = command().args(args(&b)).output().unwrap();
    assert!(resumed.status.success(), "{}", String::from_utf8_lossy(&resumed.stderr));
    assert!(!checkpoint.exists(), "checkpoint removed when done");
    let straight = command().args(args(&a)).output().unwrap();
    assert!(straight.status.success());

    let ja: serde_json::Value = serde_json::from_slice(&straight.stdout).unwrap();
    let jb: serde_json::Value = serde_json::from_slice(&resumed.stdout).unwrap();
    assert_eq!(ja["phi_j"], jb["phi_j"]);
    assert_eq!(ja["packings"].as_array().unwrap().len(), 2);
    for name in ["seed3_dphi1e-3.h5", "seed3_dphi-1e-3.h5"] {
        let pa = read_packing(&a.join(name)).unwrap();
        let pb = read_packing(&b.join(name)).unwrap();
        assert_eq!(pa.configuration, pb.configuration, "{name}");
        assert_eq!(pa, pb, "{name}: every attribute identical");
        assert_eq!(pa.phi_j.unwrap().to_bits(), ja["phi_j"].as_f64().unwrap().to_bits());
    }
    assert_eq!(
        std::fs::read(a.join("seed3_training.csv")).unwrap(),
        std::fs::read(b.join("seed3_training.csv")).unwrap()
    );
}

/// A jammed packing made quickly: random start at φ = 0.9, shear-stabilised FIRE via the CLI.
fn make_jammed_packing(dir: &Path) -> std::path::PathBuf {
    let input = make_random_packing(dir);
    let out = dir.join("jammed.h5");
    let o = jamrheo(&["minimize", input.to_str().unwrap(), "--out", out.to_str().unwrap(), "--shear-stabilize"]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    out
}

#[test]
fn aqs_and_step_write_result_files_and_json_summaries() {
    let dir = tempfile::tempdir().unwrap();
    let packing = make_jammed_packing(dir.path());
    let p = packing.to_str().unwrap();
    let aqs_out = dir.path().join("aqs.h5");
    let o = jamrheo(&["aqs", p, "--strain-max", "2e-3", "--out", aqs_out.to_str().unwrap(), "--format", "json"]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    let strain = v["strain"].as_array().unwrap();
    assert_eq!(strain.len(), v["g_qs"].as_array().unwrap().len());
    assert_eq!(strain[0].as_f64().unwrap(), 1e-9);
    assert_eq!(strain.last().unwrap().as_f64().unwrap(), 2e-3);
    let g_lin = v["g_qs_linear"].as_f64().unwrap();
    assert!(g_lin > 0.0);
    let record = jamrheo::io::read_results(&aqs_out).unwrap();
    assert_eq!(record.kind, "aqs");
    assert_eq!(record.series["g_qs"][0], g_lin);
    assert!(record.configurations.contains_key("final"));

    let step_out = dir.path().join("step.h5");
    let o = jamrheo(&["step", p, "--strain", "1e-6", "--out", step_out.to_str().unwrap(), "--format", "json"]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    for key in ["gamma", "g_0", "g_inf", "time", "g_t", "energy_t", "force_t", "dr_t"] {
        assert!(!v[key].is_null(), "missing {key}");
    }
    // an exponent is a number, or null where the settled-slope rule finds no window (as for
    // this small packing, whose relaxation ends before any slope settles; the rule itself is
    // tested on synthetic relaxations in src/numerics/fits.rs)
    for key in ["beta_g", "beta_e", "beta_f", "beta_dr"] {
        assert!(
            v.get(key).is_some_and(|b| b.is_null() || b.as_f64().is_some_and(|b| b > 0.0 && b < 1.5)),
            "{key}: {}",
            v[key]
        );
    }
    let n = v["time"].as_array().unwrap().len();
    assert!(n > 40, "≥ 20 points per decade: {n}");
    assert_eq!(v["g_t"].as_array().unwrap().len(), n);
    let g_inf = v["g_inf"].as_f64().unwrap();
    assert!((g_inf - g_lin).abs() < 0.02 * g_lin, "G(∞) {g_inf} vs G_qs {g_lin}");
    assert!(v["g_0"].as_f64().unwrap() > g_inf);
    let record = jamrheo::io::read_results(&step_out).unwrap();
    assert!(record.configurations.contains_key("post_step") && record.configurations.contains_key("relaxed"));

    let bad = dir.path().join("bad.h5");
    for args in [
        vec!["step", p, "--strain", "0", "--out", bad.to_str().unwrap()],
        vec!["step", p, "--strain", "1e-6", "--dt", "2", "--out", bad.to_str().unwrap()],
        vec!["aqs", p, "--strain-max", "-1", "--out", bad.to_str().unwrap()],
    ] {
        let o = jamrheo(&args);
        assert_eq!(o.status.code(), Some(1));
        assert!(stderr_line(&o).contains("--"));
        assert!(!bad.exists());
    }
}

#[test]
fn completions_and_man_pages_come_from_the_command_line_itself() {
    for shell in ["bash", "zsh", "fish"] {
        let o = jamrheo(&["completions", shell]);
        assert!(o.status.success(), "{shell}: {}", String::from_utf8_lossy(&o.stderr));
        let script = String::from_utf8(o.stdout).unwrap();
        assert!(
            script.contains("jamrheo") && script.contains("oscillatory") && script.contains("amplitude"),
            "{shell}: {script}"
        );
    }
    let o = jamrheo(&["man"]);
    assert!(o.status.success());
    let page = String::from_utf8(o.stdout).unwrap();
    assert!(page.contains(".TH jamrheo 1") && page.contains("oscillatory"), "{page}");

    let dir = tempfile::tempdir().unwrap();
    let d = dir.path().join("man1");
    let o = jamrheo(&["man", "-o", d.to_str().unwrap()]);
    assert!(o.status.success());
    assert_eq!(String::from_utf8_lossy(&o.stderr).trim(), format!("man pages → {}", d.display()));
    for page in ["jamrheo.1", "jamrheo-oscillatory.1", "jamrheo-shard-split.1"] {
        let text = std::fs::read_to_string(d.join(page)).unwrap();
        assert!(text.contains(".TH"), "{page}");
    }
    // --quiet drops the information line
    let o = jamrheo(&["man", "-q", "-o", d.to_str().unwrap()]);
    assert!(o.status.success() && o.stderr.is_empty());
}

#[test]
fn json_is_the_alias_of_format_json_and_csv_is_a_long_table() {
    let dir = tempfile::tempdir().unwrap();
    let input = make_random_packing(dir.path());
    let p = input.to_str().unwrap();
    let json = jamrheo(&["inspect", p, "--format", "json"]);
    assert!(json.status.success());
    assert_eq!(jamrheo(&["inspect", p, "--json"]).stdout, json.stdout);
    let v: serde_json::Value = serde_json::from_slice(&json.stdout).unwrap();
    let csv = String::from_utf8(jamrheo(&["inspect", p, "--format", "csv"]).stdout).unwrap();
    let lines: Vec<&str> = csv.lines().collect();
    assert_eq!(lines[0], "field,index,value");
    assert_eq!(lines.len(), 1 + v.as_object().unwrap().len());
    assert!(lines.contains(&"n,,96"), "{csv}");
    assert!(lines.contains(&format!("n_rattlers,,{}", v["n_rattlers"]).as_str()), "{csv}");
    let o = jamrheo(&["inspect", p, "--json", "--format", "csv"]);
    assert_eq!(o.status.code(), Some(2));
    assert!(
        String::from_utf8_lossy(&o.stderr).contains("the argument '--json' cannot be used with '--format <FORMAT>'")
    );
}

#[test]
fn old_flag_names_still_parse_and_errors_name_the_new_ones() {
    let dir = tempfile::tempdir().unwrap();
    let bad = dir.path().join("bad.h5");
    let b = bad.to_str().unwrap();
    for (args, flag) in [
        (vec!["oscillate", "none.h5", "--omega", "0.1", "--gamma", "20", "--out", b], "--amplitude = 20"),
        (vec!["oscillatory", "none.h5", "--omega", "0.1", "--amplitude", "-1", "-o", b], "--amplitude = -1"),
        (vec!["modes", "none.h5", "-j", "0", "-o", b], "--threads = 0"),
        (vec!["plan", "none.toml", "--threads", "2000"], "--threads = 2000"),
    ] {
        let o = jamrheo(&args);
        assert_eq!(o.status.code(), Some(1), "{args:?}");
        assert!(stderr_line(&o).contains(flag), "{args:?}: {}", String::from_utf8_lossy(&o.stderr));
        assert!(!bad.exists());
    }
}

#[test]
fn verbose_names_each_job_by_its_parameters_and_quiet_prints_no_information() {
    let campaign = concat!(env!("CARGO_MANIFEST_DIR"), "/tests/campaigns/single.toml");
    let dir = tempfile::tempdir().unwrap();
    let run = |db: &str, flag: &str| {
        let o = command()
            .env("NO_COLOR", "1")
            .args(["run", campaign, "-j", "1", flag, "--db", dir.path().join(db).to_str().unwrap()])
            .output()
            .unwrap();
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        (String::from_utf8(o.stdout).unwrap(), String::from_utf8(o.stderr).unwrap())
    };
    let (table, log) = run("v.db", "-v");
    for line in [
        "started prepare seed 5",
        "succeeded prepare seed 5",
        "started aqs δφ=1e-2 seed 5",
        "succeeded aqs δφ=1e-2 seed 5",
    ] {
        assert!(log.lines().any(|l| l.starts_with(line)), "{line} in {log}");
    }
    assert!(log.contains("campaign single revision 1 (new): 3 jobs, 3 new"), "{log}");
    let (quiet_table, quiet_log) = run("q.db", "-q");
    assert_eq!(quiet_log, "", "nothing but errors with -q");
    assert_eq!(quiet_table, table, "the results are the same");
}

#[test]
fn argument_errors_are_printed_in_full_as_clap_writes_them() {
    let o = jamrheo(&["work", "--campain", "x"]);
    assert_eq!(o.status.code(), Some(2));
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains("error: unexpected argument '--campain' found"), "{err}");
    assert!(err.contains("tip: a similar argument exists: '--campaign'"), "did you mean: {err}");
    assert!(err.contains("Usage: jamrheo work"), "usage: {err}");
    let o = jamrheo(&["export", "--campaign", "c", "--format", "xml"]);
    assert_eq!(o.status.code(), Some(2));
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains("[possible values: csv, json]"), "possible values: {err}");
}

#[test]
fn protocols_lists_the_registry_with_each_table_its_grid_and_its_names() {
    let o = jamrheo(&["protocols", "--format", "json"]);
    assert!(o.status.success());
    let listed: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    let names: Vec<&str> = listed.as_array().unwrap().iter().map(|p| p["name"].as_str().unwrap()).collect();
    let registry: Vec<&str> = jamrheo::protocol::REGISTRY.iter().map(|d| d.name).collect();
    assert_eq!(names, registry);
    let aqs = &listed[2];
    assert_eq!(aqs["input"], "packing");
    assert_eq!(aqs["grid"], serde_json::json!(["dphi"]));
    let keys: Vec<&str> = aqs["table_keys"].as_array().unwrap().iter().map(|k| k.as_str().unwrap()).collect();
    assert!(keys.contains(&"dphi") && keys.contains(&"gamma_max") && !keys.contains(&"potential"), "{keys:?}");
    // oscillatory shear spans every axis of the grid, in their order
    let every_axis: Vec<&str> = jamrheo::protocol::Axis::ALL.iter().map(|a| a.field()).collect();
    assert_eq!(listed[3]["name"], "oscillatory");
    assert_eq!(listed[3]["grid"], serde_json::json!(every_axis));
    assert!(listed[4]["scalars"].as_array().unwrap().iter().any(|s| s == "beta_g"));
    // the keys it lists are the keys a campaign table takes: one it does not list is refused
    let dir = tempfile::tempdir().unwrap();
    let file = dir.path().join("c.toml");
    let head = "version = 1\nname = \"c\"\nn = 32\nseeds = [1]\n[aqs]\ndphi = [1e-2]\n";
    std::fs::write(&file, format!("{head}gamma_max = 0.5\n")).unwrap();
    assert!(jamrheo(&["plan", file.to_str().unwrap()]).status.success());
    std::fs::write(&file, format!("{head}potential = 1\n")).unwrap();
    let o = jamrheo(&["plan", file.to_str().unwrap()]);
    assert!(stderr_line(&o).contains("field `aqs.potential`: unknown field `potential`"));
    let text = jamrheo(&["protocols"]);
    let line = format!("[oscillatory] grid {}; keys: {}, dt", every_axis.join(" × "), every_axis.join(", "));
    assert!(String::from_utf8_lossy(&text.stdout).contains(&line), "{line}");
}
