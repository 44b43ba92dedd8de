//! Campaign files through the real binary: every malformed file under tests/campaigns/bad/
//! is refused with the error written at its top, before the database is touched; submitting
//! twice adds nothing, extending a grid adds exactly the new slice, overlapping campaigns
//! share jobs (on both backends: an SQLite file and a real PostgreSQL server); every shipped
//! campaign validates.

mod common;

use common::postgres::Backend;
use std::ffi::OsStr;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

const BIN: &str = env!("CARGO_BIN_EXE_jamrheo");

fn jamrheo(args: &[&str], db: impl AsRef<OsStr>) -> Output {
    Command::new(BIN).env("HDF5_USE_FILE_LOCKING", "FALSE").args(args).env("JAMRHEO_DB", db).output().expect("jamrheo runs")
}

fn submit_json(file: &Path, db: &str) -> serde_json::Value {
    let o = jamrheo(&["submit", file.to_str().unwrap(), "--format", "json"], db);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    serde_json::from_slice(&o.stdout).unwrap()
}

fn snapshot(dir: &Path) -> Vec<(PathBuf, Vec<u8>)> {
    let mut v: Vec<_> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.is_file())
        .map(|p| (p.clone(), std::fs::read(&p).unwrap()))
        .collect();
    v.sort();
    v
}

fn write(dir: &Path, name: &str, text: &str) -> PathBuf {
    let p = dir.join(name);
    std::fs::write(&p, text).unwrap();
    p
}

#[test]
fn malformed_campaigns_are_refused_with_their_error_and_leave_the_db_unchanged() {
    let dir = tempfile::tempdir().unwrap();
    let db = dir.path().join("jobs.db");
    let good = write(dir.path(), "good.toml", "version = 1\nname = \"good\"\nn = 32\nseeds = [1]\n[aqs]\ndphi = [1e-2]\n");
    assert_eq!(submit_json(&good, db.to_str().unwrap())["new_jobs"], 3);
    let before = snapshot(dir.path());
    let bad_dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/campaigns/bad");
    let mut files: Vec<PathBuf> = std::fs::read_dir(&bad_dir).unwrap().map(|e| e.unwrap().path()).collect();
    files.sort();
    assert!(files.len() >= 15, "at least 15 malformed campaigns");
    let fresh = dir.path().join("never.db");
    for f in &files {
        let text = std::fs::read_to_string(f).unwrap();
        let expected = text.lines().next().and_then(|l| l.strip_prefix("# expect: ")).unwrap_or_else(|| panic!("{}: no '# expect:' line", f.display()));
        let o = jamrheo(&["submit", f.to_str().unwrap()], &db);
        let err = String::from_utf8_lossy(&o.stderr).trim().to_string();
        assert_eq!(o.status.code(), Some(1), "{}: {err}", f.display());
        assert_eq!(err.lines().count(), 1, "one-line error: {err}");
        assert!(err.contains(expected), "{}:\n  expected {expected}\n  got      {err}", f.display());
        assert!(err.contains(f.file_name().unwrap().to_str().unwrap()), "names the file: {err}");
        // `run` validates first, too, and a fresh DB is never created
        let o = jamrheo(&["run", f.to_str().unwrap(), "--threads", "1"], &fresh);
        assert!(!o.status.success());
        assert!(!fresh.exists(), "{}: no database created", f.display());
    }
    assert_eq!(snapshot(dir.path()), before, "database files byte-for-byte unchanged");
}

both_backends!(resubmitting_adds_nothing_extending_adds_the_slice_and_campaigns_share_jobs);

fn resubmitting_adds_nothing_extending_adds_the_slice_and_campaigns_share_jobs(b: Backend) {
    let dir = tempfile::tempdir().unwrap();
    let db = b.new_db(dir.path(), "jobs");
    let db = db.as_str();
    let base = "version = 1\nname = \"a\"\nn = 32\nseeds = { count = 3, base = 1 }\n[aqs]\ndphi = [1e-3, 1e-2]\n[step]\ndphi = [1e-2]\ngamma = { from = 1e-6, to = 1e-4, per_decade = 1 }\n";
    let a = write(dir.path(), "a.toml", base);
    // per seed: prepare, 2 packings, 2 aqs, 3 step
    let r = submit_json(&a, db);
    assert_eq!((r["jobs"].as_u64(), r["new_jobs"].as_u64()), (Some(24), Some(24)));
    assert_eq!(submit_json(&a, db)["new_jobs"], 0, "same campaign twice adds nothing");
    // extend the γ range by one decade and add a seed: 3×1 new step jobs + 8 for seed 4
    let extended = base.replace("to = 1e-4", "to = 1e-3").replace("count = 3", "count = 4");
    let a2 = write(dir.path(), "a2.toml", &extended);
    let r = submit_json(&a2, db);
    assert_eq!((r["jobs"].as_u64(), r["new_jobs"].as_u64()), (Some(36), Some(3 + 9)));
    // another campaign overlapping on seeds 1–2 and δφ = 1e-2 shares those jobs
    let b = write(
        dir.path(),
        "b.toml",
        "version = 1\nname = \"b\"\nn = 32\nseeds = [1, 2]\n[aqs]\ndphi = [1e-2, 1e-1]\n",
    );
    let r = submit_json(&b, db);
    // per seed: prepare (shared), packing 1e-2 (shared), aqs 1e-2 (shared), packing+aqs 1e-1 (new)
    assert_eq!((r["jobs"].as_u64(), r["new_jobs"].as_u64()), (Some(10), Some(4)));
    let o = jamrheo(&["status", "--format", "json"], db);
    let s: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(s["states"]["pending"], 40);
    for state in ["pending", "running", "succeeded", "failed", "dead", "blocked", "cancelled"] {
        assert!(s["states"][state].is_i64(), "state {state} present");
    }
    let o = jamrheo(&["status", "--format", "json", "--campaign", "b"], db);
    let s: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(s["states"]["pending"], 10);
    assert_eq!(s["kinds"]["aqs"]["pending"], 4);
}

#[test]
fn shipped_campaigns_validate() {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("campaigns");
    let mut n = 0;
    for e in std::fs::read_dir(&dir).unwrap() {
        let p = e.unwrap().path();
        if p.extension().is_some_and(|x| x == "toml") {
            jamrheo::engine::campaign::load(&p).unwrap_or_else(|e| panic!("{e}"));
            n += 1;
        }
    }
    assert!(n >= 2);
    for name in ["tiny.toml", "single.toml"] {
        jamrheo::engine::campaign::load(&Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/campaigns").join(name)).unwrap();
    }
}
