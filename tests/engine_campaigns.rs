//! Campaign files through the real binary: every malformed file under tests/campaigns/bad/
//! is refused with the error written at its top, before the database is touched; submitting
//! twice adds nothing, extending a grid adds exactly the new slice, overlapping campaigns
//! share jobs (on both backends: an SQLite file and a real PostgreSQL server); every shipped
//! campaign validates.

mod common;

use common::cli::jamrheo_on;
use common::postgres::Backend;
use std::path::{Path, PathBuf};
use std::process::Output;

fn submit_json(file: &Path, db: &str) -> serde_json::Value {
    let o = jamrheo_on(&["submit", file.to_str().unwrap(), "--format", "json"], db);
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
    let good =
        write(dir.path(), "good.toml", "version = 1\nname = \"good\"\nn = 32\nseeds = [1]\n[aqs]\ndphi = [1e-2]\n");
    assert_eq!(submit_json(&good, db.to_str().unwrap())["new_jobs"], 3);
    let before = snapshot(dir.path());
    let bad_dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/campaigns/bad");
    let mut files: Vec<PathBuf> = std::fs::read_dir(&bad_dir).unwrap().map(|e| e.unwrap().path()).collect();
    files.sort();
    assert!(files.len() >= 15, "at least 15 malformed campaigns");
    let fresh = dir.path().join("never.db");
    for f in &files {
        let text = std::fs::read_to_string(f).unwrap();
        let expected = text
            .lines()
            .next()
            .and_then(|l| l.strip_prefix("# expect: "))
            .unwrap_or_else(|| panic!("{}: no '# expect:' line", f.display()));
        let o = jamrheo_on(&["submit", f.to_str().unwrap()], &db);
        let err = String::from_utf8_lossy(&o.stderr).trim().to_string();
        assert_eq!(o.status.code(), Some(1), "{}: {err}", f.display());
        assert_eq!(err.lines().count(), 1, "one-line error: {err}");
        assert!(err.contains(expected), "{}:\n  expected {expected}\n  got      {err}", f.display());
        assert!(err.contains(f.file_name().unwrap().to_str().unwrap()), "names the file: {err}");
        // `run` validates first, too, and a fresh DB is never created
        let o = jamrheo_on(&["run", f.to_str().unwrap(), "--threads", "1"], &fresh);
        assert!(!o.status.success());
        assert!(!fresh.exists(), "{}: no database created", f.display());
    }
    assert_eq!(snapshot(dir.path()), before, "database files byte-for-byte unchanged");
}

both_backends!(
    resubmitting_adds_nothing_extending_adds_the_slice_and_campaigns_share_jobs,
    run_and_work_take_only_the_campaigns_named,
    work_and_run_exit_1_with_one_summary_line_when_a_job_in_scope_failed,
    a_changed_campaign_is_refused_replaced_on_request_and_extended_as_a_new_revision,
);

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
    let b =
        write(dir.path(), "b.toml", "version = 1\nname = \"b\"\nn = 32\nseeds = [1, 2]\n[aqs]\ndphi = [1e-2, 1e-1]\n");
    let r = submit_json(&b, db);
    // per seed: prepare (shared), packing 1e-2 (shared), aqs 1e-2 (shared), packing+aqs 1e-1 (new)
    assert_eq!((r["jobs"].as_u64(), r["new_jobs"].as_u64()), (Some(10), Some(4)));
    let o = jamrheo_on(&["status", "--format", "json"], db);
    let s: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(s["states"]["pending"], 40);
    for state in ["pending", "running", "succeeded", "failed", "dead", "blocked", "cancelled"] {
        assert!(s["states"][state].is_i64(), "state {state} present");
    }
    let o = jamrheo_on(&["status", "--format", "json", "--campaign", "b"], db);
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
        jamrheo::engine::campaign::load(&Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/campaigns").join(name))
            .unwrap();
    }
}

/// A campaign of three N = 32 jobs (prepare, packing, aqs) that run in about a second.
fn small_campaign(name: &str, dphi: &str) -> String {
    format!("version = 1\nname = \"{name}\"\nn = 32\nseeds = [1]\n[aqs]\ndphi = [{dphi}]\ngamma_max = 1e-3\npoints_per_decade = 5\n")
}

fn states_of(db: &common::engine::Db, campaign: Option<&str>) -> serde_json::Value {
    let mut args = vec!["status", "--json"];
    args.extend(campaign.map(|c| ["--campaign", c]).into_iter().flatten());
    let o = common::engine::cmd(db, &args).output().unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    serde_json::from_slice::<serde_json::Value>(&o.stdout).unwrap()["states"].clone()
}

fn run_and_work_take_only_the_campaigns_named(b: Backend) {
    use common::engine::{cmd, Db};
    let dir = tempfile::tempdir().unwrap();
    let db = Db::new(b, dir.path(), "scope");
    let small = write(dir.path(), "small.toml", &small_campaign("small", "1e-2"));
    // the same seed: the prepare job is shared, packing and aqs at δφ = 2e-2, 3e-2 are their own
    for (name, dphi) in [("other", "2e-2"), ("third", "3e-2")] {
        let f = write(dir.path(), &format!("{name}.toml"), &small_campaign(name, dphi));
        assert!(cmd(&db, &["submit", f.to_str().unwrap()]).output().unwrap().status.success());
    }
    let o = cmd(&db, &["run", small.to_str().unwrap(), "--threads", "1"]).output().unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(o.status.success(), "{err}");
    assert!(err.contains("work: campaign small only"), "{err}");
    assert_eq!(
        (states_of(&db, Some("small"))["succeeded"].as_i64(), states_of(&db, Some("small"))["pending"].as_i64()),
        (Some(3), Some(0))
    );
    let other = states_of(&db, Some("other"));
    assert_eq!(
        (other["succeeded"].as_i64(), other["pending"].as_i64()),
        (Some(1), Some(2)),
        "only the shared prepare ran: {other}"
    );
    let o = cmd(&db, &["work", "--threads", "1", "--campaign", "other"]).output().unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(o.status.success(), "{err}");
    assert_eq!(err.lines().next(), Some("work: campaign other only (with the inputs it shares)"), "{err}");
    assert_eq!(states_of(&db, Some("other"))["succeeded"], 3);
    assert_eq!(states_of(&db, Some("third"))["pending"], 2, "third untouched");
    let o = cmd(&db, &["work", "--threads", "1", "--campaign", "nosuch"]).output().unwrap();
    assert_eq!(o.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&o.stderr).contains("no campaign named \"nosuch\""));
    let o = cmd(&db, &["work", "--threads", "1"]).output().unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(o.status.success(), "{err}");
    assert_eq!(err.lines().next(), Some("work: every campaign in the database (no --campaign given)"), "{err}");
    let all = states_of(&db, None);
    assert_eq!((all["succeeded"].as_i64(), all["pending"].as_i64()), (Some(7), Some(0)), "{all}");
    // several campaigns: one report each
    let o = cmd(&db, &["status", "--json", "--campaign", "small", "--campaign", "third"]).output().unwrap();
    let reports: Vec<serde_json::Value> =
        String::from_utf8_lossy(&o.stdout).lines().map(|l| serde_json::from_str(l).unwrap()).collect();
    assert_eq!(reports.iter().map(|r| r["campaign"].as_str().unwrap()).collect::<Vec<_>>(), ["small", "third"]);
}

fn work_and_run_exit_1_with_one_summary_line_when_a_job_in_scope_failed(b: Backend) {
    use common::engine::{cmd, Db};
    let dir = tempfile::tempdir().unwrap();
    let db = Db::new(b, dir.path(), "exit");
    // one FIRE iteration cannot relax the training: prepare fails, packing and aqs are blocked
    let bad = write(dir.path(), "bad.toml", &(small_campaign("bad", "1e-2") + "[prepare]\nmax_iterations = 1\n"));
    let good = write(dir.path(), "good.toml", &small_campaign("good", "1e-2"));
    let o = cmd(&db, &["run", bad.to_str().unwrap(), "--threads", "1"]).output().unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(1), "{err}");
    let last = err.lines().last().unwrap_or_default();
    assert!(last.starts_with("error: 1 failed, 0 dead, 2 blocked jobs; first error: prepare "), "{last}");
    assert!(last.contains("not converge") || last.contains("iterations"), "names the cause: {last}");
    assert!(
        String::from_utf8_lossy(&o.stdout).contains("campaign bad: 3 jobs — 0 succeeded, 1 failed, 0 dead, 2 blocked"),
        "the table still prints"
    );
    // the failure is in every unscoped run's scope, and in no other campaign's
    assert!(cmd(&db, &["submit", good.to_str().unwrap()]).output().unwrap().status.success());
    let o = cmd(&db, &["work", "--threads", "1", "--campaign", "good"]).output().unwrap();
    assert_eq!(o.status.code(), Some(0), "{}", String::from_utf8_lossy(&o.stderr));
    let o = cmd(&db, &["work", "--threads", "1"]).output().unwrap();
    assert_eq!(o.status.code(), Some(1), "{}", String::from_utf8_lossy(&o.stderr));
    let o = cmd(&db, &["run", good.to_str().unwrap(), "--threads", "1"]).output().unwrap();
    assert_eq!(
        o.status.code(),
        Some(0),
        "run exits 0 when its campaign succeeded: {}",
        String::from_utf8_lossy(&o.stderr)
    );
}

fn submit_with(db: &common::engine::Db, file: &Path, extra: &[&str]) -> Output {
    let mut args = vec!["submit", file.to_str().unwrap(), "--json"];
    args.extend(extra);
    common::engine::cmd(db, &args).output().unwrap()
}

fn json_of(o: &Output) -> serde_json::Value {
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    serde_json::from_slice(&o.stdout).unwrap()
}

/// (δφ, n, mean) of every aqs `g_qs_first` row of `query moduli`: what the campaign's
/// aggregation holds.
fn aqs_rows(db: &common::engine::Db, campaign: &str) -> Vec<(f64, i64, f64)> {
    let o =
        common::engine::cmd(db, &["query", "moduli", "--campaign", campaign, "--protocol", "aqs", "--format", "json"])
            .output()
            .unwrap();
    let v = json_of(&o);
    let rows = v.as_array().or_else(|| v["rows"].as_array()).unwrap_or_else(|| panic!("{v}")).clone();
    rows.iter()
        .filter(|r| r["quantity"] == "g_qs_first")
        .map(|r| (r["dphi"].as_f64().unwrap(), r["n"].as_i64().unwrap(), r["mean"].as_f64().unwrap()))
        .collect()
}

fn a_changed_campaign_is_refused_replaced_on_request_and_extended_as_a_new_revision(b: Backend) {
    use common::engine::{cmd, Db};
    let dir = tempfile::tempdir().unwrap();
    let db = Db::new(b, dir.path(), "revisions");
    let v1 = small_campaign("rev", "1e-2").replace("seeds = [1]", "seeds = [1, 2]");
    let f1 = write(dir.path(), "v1.toml", &v1);
    let o = cmd(&db, &["run", f1.to_str().unwrap(), "--threads", "2"]).output().unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let before = aqs_rows(&db, "rev");
    assert_eq!((before.len(), before[0].0, before[0].1), (1, 1e-2, 2), "{before:?}");
    // a changed N is refused, naming the field and the jobs that would leave and join
    let f2 = write(dir.path(), "v2.toml", &v1.replace("n = 32", "n = 48"));
    let o = submit_with(&db, &f2, &[]);
    let err = String::from_utf8_lossy(&o.stderr).trim().to_string();
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert_eq!(err.lines().count(), 1, "{err}");
    assert!(
        err.contains("campaign \"rev\" differs from its current revision 1") && err.contains("n: 32 → 48"),
        "{err}"
    );
    assert!(err.contains("jobs that would leave: 6 (2 prepare, 2 packing, 2 aqs), join: 6"), "{err}");
    assert!(err.contains("--replace"), "{err}");
    // `--replace`: revision 2; the finished N = 32 jobs keep their files but leave the results
    let r = json_of(&submit_with(&db, &f2, &["--replace"]));
    assert_eq!(
        (r["revision"].as_i64(), r["change"].as_str(), r["left"].as_i64(), r["cancelled"].as_i64()),
        (Some(2), Some("replacement"), Some(6), Some(0)),
        "{r}"
    );
    let o = cmd(&db, &["run", f2.to_str().unwrap(), "--threads", "2"]).output().unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(
        String::from_utf8_lossy(&o.stderr).contains("campaign rev revision 2 (unchanged)"),
        "{}",
        String::from_utf8_lossy(&o.stderr)
    );
    let after = aqs_rows(&db, "rev");
    assert_eq!((after.len(), after[0].0, after[0].1), (1, 1e-2, 2), "N = 48 only, n = 2 seeds (not 4): {after:?}");
    assert_ne!(after[0].2, before[0].2, "the mean is N = 48's, not N = 32's");
    let s = json_of(&cmd(&db, &["status", "--campaign", "rev", "--json"]).output().unwrap());
    assert_eq!(
        (s["revision"].as_i64(), s["revisions"].as_i64(), s["superseded"]["succeeded"].as_i64()),
        (Some(2), Some(2), Some(6)),
        "{s}"
    );
    assert_eq!(s["states"]["succeeded"], 6, "{s}");
    let kept = json_of(&cmd(&db, &["status", "--json"]).output().unwrap());
    assert_eq!(kept["states"]["succeeded"], 12, "the superseded jobs and their files stay: {kept}");
    // an extension (one more δφ; comments and layout do not count): revision 3, +4 jobs,
    // the prepare jobs shared
    let v3 = format!(
        "# one more offset\n{}",
        v1.replace("n = 32", "n = 48").replace("dphi = [1e-2]", "dphi = [1e-2, 2e-2]")
    );
    let f3 = write(dir.path(), "v3.toml", &v3);
    let r = json_of(&submit_with(&db, &f3, &[]));
    assert_eq!(
        (r["revision"].as_i64(), r["change"].as_str(), r["joined"].as_i64(), r["new_jobs"].as_i64()),
        (Some(3), Some("extension"), Some(4), Some(4)),
        "{r}"
    );
    let r = json_of(&submit_with(&db, &write(dir.path(), "v3b.toml", &format!("{v3}\n# same content\n")), &[]));
    assert_eq!(
        (r["revision"].as_i64(), r["change"].as_str(), r["new_jobs"].as_i64()),
        (Some(3), Some("unchanged"), Some(0)),
        "{r}"
    );
    // replacing a revision with pending jobs cancels those that leave
    let f4 = write(dir.path(), "v4.toml", &v1.replace("n = 32", "n = 64"));
    let r = json_of(&submit_with(&db, &f4, &["--replace"]));
    assert_eq!(
        (r["revision"].as_i64(), r["left"].as_i64(), r["cancelled"].as_i64()),
        (Some(4), Some(10), Some(4)),
        "{r}"
    );
    let s = json_of(&cmd(&db, &["status", "--campaign", "rev", "--json"]).output().unwrap());
    assert_eq!(
        (s["states"]["pending"].as_i64(), s["states"]["succeeded"].as_i64()),
        (Some(6), Some(0)),
        "only N = 64 is the campaign's: {s}"
    );
    // restoring the first content: its finished jobs are the campaign's again, nothing reruns
    let r = json_of(&submit_with(&db, &f1, &["--replace"]));
    assert_eq!(
        (r["revision"].as_i64(), r["joined"].as_i64(), r["new_jobs"].as_i64(), r["cancelled"].as_i64()),
        (Some(5), Some(6), Some(0), Some(6)),
        "{r}"
    );
    let s = json_of(&cmd(&db, &["status", "--campaign", "rev", "--json"]).output().unwrap());
    assert_eq!((s["states"]["succeeded"].as_i64(), s["states"]["pending"].as_i64()), (Some(6), Some(0)), "{s}");
    assert_eq!(
        (s["superseded"]["succeeded"].as_i64(), s["superseded"]["cancelled"].as_i64()),
        (Some(6), Some(10)),
        "{s}"
    );
    assert_eq!(aqs_rows(&db, "rev"), before, "the first revision's results, bit for bit");
}

/// The fenced block of `lang` in README.md's section `heading`.
fn readme_block(heading: &str, lang: &str) -> String {
    let readme = std::fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join("README.md")).unwrap();
    let section =
        readme.split(&format!("## {heading}\n")).nth(1).unwrap_or_else(|| panic!("README has no section {heading:?}"));
    let section = section.split("\n## ").next().unwrap();
    let start = section.find(&format!("```{lang}\n")).unwrap_or_else(|| panic!("no {lang} block")) + lang.len() + 4;
    section[start..].split("```").next().unwrap().to_string()
}

#[test]
fn the_readme_sweep_runs_as_written() {
    use common::engine::{cmd, Db};
    let dir = tempfile::tempdir().unwrap();
    let db = Db::new(Backend::Sqlite, dir.path(), "mine");
    let toml = readme_block("Your own sweep", "toml");
    jamrheo::engine::campaign::parse(&toml, Path::new("mine.toml"))
        .unwrap_or_else(|e| panic!("the README's campaign: {e}"));
    // the same campaign, smaller (N = 32, 2 seeds), so the test takes seconds
    let small = toml.replace("n = 256", "n = 32").replace("count = 4", "count = 2");
    assert_ne!(small, toml, "the README's n and seed count changed: update this test");
    write(dir.path(), "mine.toml", &small);
    let mut ran = 0;
    for line in readme_block("Your own sweep", "sh").lines() {
        let line = line.split("  #").next().unwrap().trim();
        let Some(rest) = line.strip_prefix("jamrheo ") else { continue };
        let (args, out) = match rest.split_once(" > ") {
            Some((a, f)) => (a, Some(f.trim())),
            None => (rest, None),
        };
        let args: Vec<&str> = args.split_whitespace().collect();
        let o = cmd(&db, &args).current_dir(dir.path()).output().unwrap();
        assert!(o.status.success(), "`jamrheo {rest}`: {}", String::from_utf8_lossy(&o.stderr));
        if let Some(f) = out {
            std::fs::write(dir.path().join(f), &o.stdout).unwrap();
        }
        ran += 1;
    }
    assert!(ran >= 9, "{ran} commands");
    for f in ["moduli.csv", "curves.json", "results.csv", "fig5.pdf", "fig5.csv", "report/report.html"] {
        assert!(std::fs::metadata(dir.path().join(f)).unwrap().len() > 0, "{f} written");
    }
    let html = std::fs::read_to_string(dir.path().join("report/report.html")).unwrap();
    assert!(html.contains("campaign file mine.toml, revision 1 of 1"), "the report names the revision");
}
