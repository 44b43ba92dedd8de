//! Campaign outputs a user can trust, through the real binary on a real SQLite file and real
//! HDF5 files: `plan` (and `submit --dry-run`) write nothing and predict the measured CPU
//! time of a small campaign within a factor 2; every result and packing file carries its
//! provenance, which h5py reads through the Python example of docs/results-format.md; `find`
//! maps parameters to files; `export` gives the tidy table with the campaign's provenance.

mod common;

use common::cli::jamrheo_in;
use jamrheo::engine::store::open_store;
use jamrheo::io::packing::{read_packing, ParameterValue};
use jamrheo::io::results::{build_git_commit, read_results};
use std::collections::BTreeSet;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

/// A small campaign of every non-oscillatory protocol (seconds of CPU in all).
const CAMPAIGN: &str = r#"
version = 1
name = "outputs"
n = 32
seeds = { count = 2, base = 3 }

[aqs]
dphi = [1e-2]
gamma_max = 1e-3
points_per_decade = 5

[step]
dphi = [1e-2]
gamma = [1e-3]
t_max = 3e3
steps_per_advance = 1000

[modes]
dphi = [1e-2]
gamma = [1e-3]
"#;

fn ok(out: &Output) -> String {
    assert!(out.status.success(), "stderr: {}", String::from_utf8_lossy(&out.stderr));
    String::from_utf8(out.stdout.clone()).unwrap()
}

fn entries(dir: &Path) -> BTreeSet<String> {
    std::fs::read_dir(dir).unwrap().map(|e| e.unwrap().file_name().to_string_lossy().into_owned()).collect()
}

fn plan_json(dir: &Path, args: &[&str]) -> serde_json::Value {
    serde_json::from_str(&ok(&jamrheo_in(dir, args))).unwrap()
}

/// The interpreter for the h5py + pandas example: `$JAMRHEO_PYTHON`, else `python3`.
fn python_with_h5py_and_pandas() -> Option<String> {
    let python = std::env::var("JAMRHEO_PYTHON").unwrap_or_else(|_| "python3".into());
    let ok =
        Command::new(&python).args(["-c", "import h5py, pandas"]).output().map(|o| o.status.success()).unwrap_or(false);
    ok.then_some(python)
}

/// The first ```python block of docs/results-format.md.
fn docs_python_example() -> String {
    let docs = Path::new(env!("CARGO_MANIFEST_DIR")).join("docs/results-format.md");
    let text = std::fs::read_to_string(docs).unwrap();
    let start = text.find("```python\n").expect("a python block in the docs") + 10;
    let len = text[start..].find("```").unwrap();
    text[start..start + len].to_string()
}

#[test]
fn plan_run_provenance_find_and_export_of_a_small_campaign() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    std::fs::write(d.join("outputs.toml"), CAMPAIGN).unwrap();

    // plan and submit --dry-run write nothing, not even the database
    let plan = plan_json(d, &["plan", "outputs.toml", "--db", "j.db", "--threads", "1", "--format", "json"]);
    let dry =
        plan_json(d, &["submit", "outputs.toml", "--db", "j.db", "--dry-run", "--threads", "1", "--format", "json"]);
    assert_eq!(entries(d), BTreeSet::from(["outputs.toml".to_string()]), "nothing written");
    assert_eq!(plan["total"]["jobs"], dry["total"]["jobs"]);
    // per seed: prepare, packing, aqs, step, modes
    assert_eq!(plan["total"]["jobs"], 10);
    assert_eq!(plan["total"]["new"], 10);
    assert_eq!(plan["protocols"]["modes"]["jobs"], 2);
    assert_eq!(plan["protocols"]["step"]["source"], "built_in");
    let planned = plan["total"]["cpu_seconds"].as_f64().unwrap();
    assert!(planned > 0.0);
    // one thread: the wall time is the CPU time; memory per job is reported
    assert!((plan["wall_seconds"].as_f64().unwrap() - planned).abs() <= 1e-9 * planned);
    assert!(plan["protocols"]["modes"]["memory_bytes_per_job"].as_f64().unwrap() > 0.0);

    ok(&jamrheo_in(d, &["run", "outputs.toml", "--db", "j.db", "--threads", "1"]));

    // the measured CPU time (kernel thread, from each job's provenance) is within a factor 2
    let url = d.join("j.db").to_string_lossy().into_owned();
    let summaries = common_block(async {
        let s = open_store(&url).await.unwrap();
        let v = s.job_summaries().await.unwrap();
        s.close().await;
        v
    });
    assert_eq!(summaries.len(), 10);
    let measured: f64 = summaries.iter().map(|j| j.cpu_seconds.expect("cpu time recorded")).sum();
    let ratio = measured / planned;
    assert!((0.5..=2.0).contains(&ratio), "measured {measured:.3} s CPU, planned {planned:.3} s (ratio {ratio:.2})");

    // planning again against the database: every job done, nothing to run, the database file
    // untouched; coefficients fitted where a protocol has enough jobs (none has 3 here)
    let before = std::fs::read(d.join("j.db")).unwrap();
    let listing = entries(d);
    let again = plan_json(d, &["plan", "outputs.toml", "--db", "j.db", "--format", "json"]);
    assert_eq!(again["total"]["done"], 10);
    assert_eq!(again["total"]["to_run"], 0);
    assert_eq!(again["total"]["cpu_seconds"], 0.0);
    assert_eq!(std::fs::read(d.join("j.db")).unwrap(), before, "plan does not write the database");
    assert_eq!(entries(d), listing);

    // provenance of every file, in Rust
    let data = d.join("j.data");
    for j in &summaries {
        // one attempt each: the job's one result file, `<key>.e<epoch>.h5`
        let attempt = format!("{}.e", j.key);
        let path = std::fs::read_dir(data.join(&j.key[..2]))
            .unwrap()
            .map(|e| e.unwrap().path())
            .find(|p| p.file_name().unwrap().to_string_lossy().starts_with(&attempt))
            .expect("the job's result file");
        if j.kind.as_str() == "packing" {
            let p = read_packing(&path).unwrap();
            assert_eq!(p.parameters.get("job_key"), Some(&ParameterValue::Text(j.key.clone())));
            assert_eq!(p.parameters.get("campaign"), Some(&ParameterValue::Text("outputs".into())));
            assert_eq!(p.parameters.get("git_commit"), Some(&ParameterValue::Text(build_git_commit().into())));
            continue;
        }
        let prov = read_results(&path).unwrap().provenance.expect("provenance attributes");
        assert_eq!(prov.job_key, j.key);
        assert_eq!(prov.campaign, "outputs");
        assert_eq!(prov.campaign_revision, 1);
        // the job's parameters, named as the campaign names them: `gamma`, not the key's `strain`
        assert_eq!(prov.parameters, jamrheo::protocol::parameters::in_campaign_names(&j.parameters));
        if j.kind.as_str() == "step" {
            assert!(j.parameters.contains("\"strain\":") && !prov.parameters.contains("strain"), "{}", prov.parameters);
            assert!(prov.parameters.contains("\"gamma\":0.001"), "{}", prov.parameters);
        }
        assert_eq!(prov.git_commit, build_git_commit());
        assert_eq!(prov.kernel_version, jamrheo::KERNEL_VERSION);
        assert_eq!(prov.attempt, 1);
        assert!(prov.cpu_seconds > 0.0 && prov.wall_seconds > 0.0);
        assert!(prov.started_at <= prov.finished_at && prov.finished_at.ends_with('Z'));
        // the file is written before the attempt ends: its CPU time is the store's, less the write
        let stored = j.cpu_seconds.unwrap();
        assert!(prov.cpu_seconds <= stored, "file {} s, store {stored} s", prov.cpu_seconds);
    }

    // find: the parameters → file lookup
    let found = ok(&jamrheo_in(
        d,
        &["find", "--db", "j.db", "--campaign", "outputs", "--protocol", "aqs", "--where", "dphi=0.01"],
    ));
    // paths as the data directory was given: here relative to the working directory
    let files: Vec<PathBuf> = found.lines().map(|l| d.join(l)).collect();
    assert_eq!(files.len(), 2, "one aqs file per seed: {found}");
    assert!(files.iter().all(|f| f.exists()));
    let one = ok(&jamrheo_in(
        d,
        &["find", "--db", "j.db", "--campaign", "outputs", "--protocol", "step", "--where", "seed=4"],
    ));
    assert_eq!(one.lines().count(), 1);
    assert!(ok(&jamrheo_in(d, &["find", "--db", "j.db", "--campaign", "outputs", "--where", "dphi=0.5"])).is_empty());

    // h5py + pandas: the docs' example reads a real result file
    match python_with_h5py_and_pandas() {
        None => eprintln!("skipped the h5py check: no python3 with h5py and pandas (.ci/deps installs them)"),
        Some(python) => {
            let out = Command::new(&python).args(["-c", &docs_python_example()]).arg(&files[0]).output().unwrap();
            assert!(out.status.success(), "python: {}", String::from_utf8_lossy(&out.stderr));
            let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
            // `<key>.e<epoch>.h5`: the key is the name up to its first dot
            let stem = files[0].file_stem().unwrap().to_string_lossy().into_owned();
            let key = stem.split('.').next().unwrap().to_string();
            assert_eq!(v["kind"], "aqs");
            assert_eq!(v["job_key"], key);
            assert_eq!(v["git_commit"], build_git_commit());
            assert_eq!(v["campaign"], "outputs");
            assert!(v["cpu_seconds"].as_f64().unwrap() > 0.0);
            assert!(v["curves"].as_array().unwrap().contains(&"g_qs".into()));
            // the curves of quasi-static shear on their abscissa, the strain, with their units
            assert!(v["indices"].as_array().unwrap().contains(&"strain".into()), "{v}");
            assert_eq!(v["units"]["g_qs"], "ε/D_S²");
            assert_eq!(v["configurations"], serde_json::json!(["final"]));
            assert!(v["parameters"].as_array().unwrap().contains(&"gamma_max".into()));
        }
    }

    // export per seed: one row per scalar of each succeeded job, the provenance in `#` lines
    // with --header
    let csv = ok(&jamrheo_in(d, &["export", "--db", "j.db", "--campaign", "outputs", "--per-seed", "--header"]));
    let header: Vec<&str> = csv.lines().filter(|l| l.starts_with("# ")).collect();
    assert!(header.iter().any(|l| *l == format!("# git_commit: {}", build_git_commit())), "{header:?}");
    assert!(header.iter().any(|l| l.starts_with("# definition_sha256: ") && l.len() == 21 + 64));
    let rows: Vec<&str> = csv.lines().filter(|l| !l.starts_with('#')).collect();
    // the grid's columns, one per axis in their order (dphi, omega, gamma)
    let grid: Vec<&str> = jamrheo::protocol::Axis::ALL.iter().map(|a| a.field()).collect();
    assert_eq!(grid[..3], ["dphi", "omega", "gamma"]);
    assert_eq!(
        rows[0],
        format!("campaign,revision,protocol,seed,{},quantity,value,job_key,result_file", grid.join(","))
    );
    let scalars = common_block(async {
        let s = open_store(&url).await.unwrap();
        let v = s.all_results().await.unwrap();
        s.close().await;
        v
    });
    assert_eq!(rows.len() - 1, scalars.len());
    // the g_qs_first of one seed, exactly as stored
    let (key, value) = scalars.iter().find(|r| r.name == "g_qs_first").map(|r| (&r.key, r.value)).unwrap();
    let row = rows.iter().find(|r| r.contains(key.as_str()) && r.contains(",g_qs_first,")).unwrap();
    assert!(row.starts_with("outputs,1,aqs,"), "{row}");
    assert!(row.contains(&format!(",g_qs_first,{value:?},{key},")), "{row}");

    // to a file: a plain CSV (pandas reads it as it is), its provenance beside it naming the
    // data directory its result_file column is relative to
    ok(&jamrheo_in(d, &["export", "--db", "j.db", "--campaign", "outputs", "--per-seed", "--out", "seeds.csv"]));
    let plain = std::fs::read_to_string(d.join("seeds.csv")).unwrap();
    assert_eq!(plain.lines().next(), Some(rows[0]), "the header first, no comment line");
    assert_eq!(plain.lines().count(), rows.len());
    let meta: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(d.join("seeds.csv.meta.json")).unwrap()).unwrap();
    let data = PathBuf::from(meta["data_directory"].as_str().unwrap());
    assert!(data.is_absolute() && data.join(files[0].strip_prefix(d.join("j.data")).unwrap()).exists(), "{meta}");
    if let Some(python) = python_with_h5py_and_pandas() {
        let read = "import pandas as pd, sys, os; t = pd.read_csv(sys.argv[1]); \
                    print(len(t), all(os.path.exists(os.path.join(sys.argv[2], f)) for f in t.result_file))";
        let out = Command::new(&python).args(["-c", read]).arg(d.join("seeds.csv")).arg(&data).output().unwrap();
        assert!(out.status.success(), "pandas: {}", String::from_utf8_lossy(&out.stderr));
        assert_eq!(String::from_utf8_lossy(&out.stdout).trim(), format!("{} True", scalars.len()));
    }

    // export aggregated, JSON, to a file: mean, s.e. and n over the two seeds
    ok(&jamrheo_in(d, &["export", "--db", "j.db", "--campaign", "outputs", "--format", "json", "--out", "agg.json"]));
    let agg: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(d.join("agg.json")).unwrap()).unwrap();
    assert_eq!(agg["metadata"]["campaign"], "outputs");
    assert_eq!(agg["metadata"]["campaign_revision"], 1);
    let g = agg["rows"].as_array().unwrap().iter().find(|r| r["quantity"] == "g_qs_first").unwrap();
    assert_eq!(g["n"], 2);
    let both: Vec<f64> = scalars.iter().filter(|r| r.name == "g_qs_first").map(|r| r.value).collect();
    assert_eq!(g["mean"].as_f64().unwrap(), (both[0] + both[1]) / 2.0);
    assert!(!entries(d).iter().any(|e| e.contains(".tmp-")), "no temporary file left");

    // export and find of a database that does not exist: an error, and no database created
    let out = jamrheo_in(d, &["export", "--db", "none.db", "--campaign", "outputs"]);
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("no such database"));
    assert!(!d.join("none.db").exists());
    let out = jamrheo_in(d, &["export", "--db", "j.db", "--campaign", "nope"]);
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("no campaign named"));
}

#[test]
fn version_shows_the_git_commit_and_plan_refuses_bad_flags() {
    let dir = tempfile::tempdir().unwrap();
    let long = ok(&jamrheo_in(dir.path(), &["--version"]));
    assert!(long.contains(&format!("git commit: {}", build_git_commit())), "{long}");
    assert!(long.contains(jamrheo::KERNEL_VERSION));
    std::fs::write(dir.path().join("c.toml"), CAMPAIGN).unwrap();
    let out = jamrheo_in(dir.path(), &["plan", "c.toml", "--threads", "0"]);
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("--threads = 0 is out of range (allowed: 1 … 1024)"));
    let out = jamrheo_in(dir.path(), &["plan", "missing.toml"]);
    assert!(!out.status.success());
    assert_eq!(entries(dir.path()), BTreeSet::from(["c.toml".to_string()]), "nothing written");
}

fn common_block<T>(f: impl std::future::Future<Output = T>) -> T {
    tokio::runtime::Builder::new_current_thread().enable_all().build().unwrap().block_on(f)
}
