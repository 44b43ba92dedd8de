//! Campaigns that start from the user's packing files (`[packings]`), through the real binary
//! on a real SQLite file: two packings (one HDF5, one LAMMPS data file written by `jamrheo
//! convert`) measured by aqs and step; a worker killed with SIGKILL mid-run resumes to results
//! bitwise identical to a clean run's; editing one file makes exactly its jobs new; a missing
//! file is one line, exit 1, nothing written.

mod common;

use common::cli::jamrheo;
use common::engine::{cmd, outcome, work_to_end, Db};
use common::postgres::Backend;
use jamrheo::io::{read_packing, write_packing, PackingFile};
use jamrheo::kernel::{Interaction, SoftSpherePotential};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::Stdio;
use std::time::{Duration, Instant};

/// A jammed packing of `n` discs (harmonic, ε = 1), labelled with `dphi`.
fn packing(n: usize, seed: u64, dphi: Option<f64>) -> PackingFile {
    let cfg = common::packings::jammed(n, seed);
    let potential = SoftSpherePotential::default();
    PackingFile {
        observables: Some(Interaction::new(potential).observables(&cfg)),
        configuration: cfg,
        potential,
        phi_j: None,
        dphi,
        seed: Some(seed),
        parameters: BTreeMap::new(),
    }
}

const CAMPAIGN: &str = r#"version = 1
name = "mine"
[packings]
files = ["a.h5", "lammps/b.data"]
[aqs]
gamma_max = 1e-2
points_per_decade = 4
[step]
gamma = [1e-4, 1e-3]
t_max = 5.0
"#;

/// The two packings and the campaign on them in `dir`: `a.h5` (N = 16, δφ = 0.01) and
/// `lammps/b.data` (N = 32, no δφ), converted from an HDF5 file by the binary.
fn files(dir: &Path) -> PathBuf {
    write_packing(&dir.join("a.h5"), &packing(16, 1, Some(1e-2))).unwrap();
    let b = dir.join("b-source.h5");
    write_packing(&b, &packing(32, 2, None)).unwrap();
    std::fs::create_dir_all(dir.join("lammps")).unwrap();
    let o = jamrheo(&["convert", b.to_str().unwrap(), dir.join("lammps/b.data").to_str().unwrap()]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let campaign = dir.join("mine.toml");
    std::fs::write(&campaign, CAMPAIGN).unwrap();
    campaign
}

/// Whether a job of the data directory `data` has a checkpoint.
fn has_checkpoint(data: &Path) -> bool {
    let Ok(shards) = std::fs::read_dir(data) else { return false };
    shards.flatten().any(|d| {
        std::fs::read_dir(d.path())
            .map(|files| files.flatten().any(|f| f.file_name().to_string_lossy().ends_with(".checkpoint.h5")))
            .unwrap_or(false)
    })
}

fn run_ok(db: &Db, args: &[&str]) -> String {
    let o = cmd(db, args).output().unwrap();
    assert!(o.status.success(), "{args:?}: {}", String::from_utf8_lossy(&o.stderr));
    String::from_utf8(o.stdout).unwrap()
}

fn plan_json(db: &Db, campaign: &Path) -> serde_json::Value {
    serde_json::from_str(&run_ok(db, &["plan", campaign.to_str().unwrap(), "--format", "json"])).unwrap()
}

fn new_jobs(plan: &serde_json::Value, kind: &str) -> i64 {
    plan["protocols"][kind]["new"].as_i64().unwrap_or(0)
}

#[test]
fn a_campaign_on_two_user_packings_runs_resumes_after_kill_9_and_matches_a_clean_run_bitwise() {
    let dir = tempfile::tempdir().unwrap();
    let campaign = files(dir.path());
    let file = campaign.to_str().unwrap();

    // the clean run
    let clean = Db::new(Backend::Sqlite, dir.path(), "clean");
    let plan = plan_json(&clean, &campaign);
    // per file: its import, one aqs, two steps
    assert_eq!([new_jobs(&plan, "import"), new_jobs(&plan, "aqs"), new_jobs(&plan, "step")], [2, 2, 4]);
    assert!(plan["protocols"].get("prepare").is_none() && plan["protocols"].get("packing").is_none(), "{plan}");
    run_ok(&clean, &["run", file, "--threads", "2"]);
    let want = outcome(&clean);
    assert_eq!(want.states.len(), 8);
    assert!(want.states.values().all(|s| s == "succeeded"), "{:?}", want.states);
    let staged: Vec<_> = std::fs::read_dir(clean.data.join("packings")).unwrap().collect();
    assert_eq!(staged.len(), 2, "both packings staged in the data directory");

    // the same campaign, its worker killed (SIGKILL) as soon as a job has checkpointed, twice
    let killed = Db::new(Backend::Sqlite, dir.path(), "killed");
    run_ok(&killed, &["submit", file]);
    let mut kills = 0;
    for attempt in 0..2 {
        let log = std::fs::File::create(dir.path().join(format!("work{attempt}.log"))).unwrap();
        let mut child = cmd(&killed, &["work", "--threads", "2"]).stdout(Stdio::null()).stderr(log).spawn().unwrap();
        let t0 = Instant::now();
        while !has_checkpoint(&killed.data) && child.try_wait().unwrap().is_none() {
            assert!(t0.elapsed() < Duration::from_secs(120), "no checkpoint appeared");
            std::thread::sleep(Duration::from_millis(5));
        }
        if child.try_wait().unwrap().is_some() {
            break;
        }
        child.kill().unwrap();
        child.wait().unwrap();
        kills += 1;
    }
    assert!(kills >= 1, "the worker was killed mid-run, a job checkpointed");
    // the user's files may go: the staged copies are what the jobs read
    std::fs::rename(dir.path().join("a.h5"), dir.path().join("a.h5.moved")).unwrap();
    work_to_end(&killed, "2");
    let got = outcome(&killed);
    assert_eq!(got.states, want.states, "the same jobs, every one succeeded");
    assert_eq!(got.scalars, want.scalars, "scalars bitwise identical");
    assert_eq!(got.files, want.files, "result files bitwise identical");
    std::fs::rename(dir.path().join("a.h5.moved"), dir.path().join("a.h5")).unwrap();

    // status and the moduli: per δφ of the files (a's 0.01; b records none)
    let status = run_ok(&killed, &["status"]);
    assert!(status.lines().any(|l| l.starts_with("import") && l.contains(" 2 ")), "{status}");
    let moduli = |db: &Db| run_ok(db, &["query", "moduli", "--campaign", "mine", "--format", "csv"]);
    let (a, b) = (moduli(&clean), moduli(&killed));
    assert_eq!(a, b, "moduli identical to the clean run's");
    let g0: Vec<&str> = a.lines().filter(|l| l.starts_with("step,") && l.contains(",g_0,")).collect();
    assert_eq!(g0.len(), 4, "two δφ groups × two strains: {a}");
    assert!(g0.iter().any(|l| l.starts_with("step,0.01,,0.0001,g_0,1,")), "{a}");
    assert!(g0.iter().any(|l| l.starts_with("step,,,0.0001,g_0,1,")), "{a}");
    let value = |l: &str| l.split(',').nth(6).unwrap().parse::<f64>().unwrap();
    assert!(g0.iter().all(|l| value(l) > 0.0 && value(l).is_finite()), "G(0) > 0: {g0:?}");
    let o = cmd(&killed, &["verify"]).output().unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
}

#[test]
fn editing_one_file_makes_exactly_its_jobs_new_and_a_missing_file_is_one_line_with_nothing_written() {
    let dir = tempfile::tempdir().unwrap();
    let campaign = files(dir.path());
    let file = campaign.to_str().unwrap();
    let db = Db::new(Backend::Sqlite, dir.path(), "jobs");
    run_ok(&db, &["submit", file]);
    let plan = plan_json(&db, &campaign);
    assert_eq!(plan["total"]["new"].as_i64(), Some(0), "resubmitting adds nothing: {plan}");

    // a relabelled file (δφ changed, the configuration not) is the same packing
    let a = dir.path().join("a.h5");
    let mut p = read_packing(&a).unwrap();
    p.dphi = Some(2e-2);
    write_packing(&a, &p).unwrap();
    assert_eq!(plan_json(&db, &campaign)["total"]["new"].as_i64(), Some(0));
    // one coordinate one ulp away: that file's import, aqs and two steps are new, the other's not
    let x = &mut p.configuration.positions[3][0];
    *x = f64::from_bits(x.to_bits() + 1);
    write_packing(&a, &p).unwrap();
    let plan = plan_json(&db, &campaign);
    assert_eq!([new_jobs(&plan, "import"), new_jobs(&plan, "aqs"), new_jobs(&plan, "step")], [1, 1, 2], "{plan}");
    assert_eq!(plan["total"]["done"].as_i64(), Some(0));
    assert_eq!(plan["total"]["jobs"].as_i64(), Some(8));
    // the campaign's jobs would change: a new revision only on request
    let o = cmd(&db, &["submit", file]).output().unwrap();
    assert_eq!(o.status.code(), Some(1), "{}", String::from_utf8_lossy(&o.stderr));
    let r: serde_json::Value =
        serde_json::from_str(&run_ok(&db, &["submit", file, "--replace", "--format", "json"])).unwrap();
    assert_eq!(
        (r["change"].as_str(), r["new_jobs"].as_i64(), r["cancelled"].as_i64()),
        (Some("replacement"), Some(4), Some(4)),
        "{r}"
    );

    // a missing file: one line naming the field and the file, exit 1, no database, nothing staged
    let fresh = Db::new(Backend::Sqlite, dir.path(), "fresh");
    let missing = dir.path().join("missing.toml");
    std::fs::write(&missing, CAMPAIGN.replace("lammps/b.data", "lammps/gone.data")).unwrap();
    for verb in ["submit", "run", "plan"] {
        let o = cmd(&fresh, &[verb, missing.to_str().unwrap()]).output().unwrap();
        let err = String::from_utf8_lossy(&o.stderr).trim().to_string();
        assert_eq!(o.status.code(), Some(1), "{verb}: {err}");
        assert_eq!(err.lines().count(), 1, "{verb}: one line: {err}");
        assert!(err.contains("missing.toml") && err.contains("packings.files[1]"), "{err}");
        assert!(err.contains("gone.data") && err.contains("no such file"), "{err}");
    }
    assert!(!fresh.url.is_empty() && !Path::new(&fresh.url).exists(), "no database created");
    assert!(!fresh.data.exists(), "nothing staged");
    // a training key beside [packings]
    let seeded = dir.path().join("seeded.toml");
    std::fs::write(&seeded, CAMPAIGN.replace("[packings]", "seeds = [1]\n[packings]")).unwrap();
    let o = cmd(&fresh, &["plan", seeded.to_str().unwrap()]).output().unwrap();
    let err = String::from_utf8_lossy(&o.stderr).trim().to_string();
    assert_eq!((o.status.code(), err.lines().count()), (Some(1), 1), "{err}");
    assert!(err.contains("field `seeds`: not with [packings]"), "{err}");
}
