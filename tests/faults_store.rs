//! Faults of the store that the engine must survive without a wrong result: racing
//! submissions of one campaign, an interrupted replacement, a foreign or damaged SQLite file,
//! a frozen worker, a store that stalls. Real `jamrheo` processes on real SQLite files and a
//! real PostgreSQL server (tests/common/postgres.rs); SIGHUP, SIGSTOP and kill -9 are the
//! real signals.

mod common;

use common::postgres::Backend;
use jamrheo::engine::campaign;
use jamrheo::engine::graph;
use jamrheo::engine::store::open_store;
use std::collections::BTreeSet;
use std::path::{Path, PathBuf};
use std::process::{Command, Output, Stdio};
use std::time::{Duration, Instant};

both_backends!(
    concurrent_different_submissions_of_one_campaign_never_mix_two_definitions,
    an_interrupted_replacement_is_shown_incomplete_refused_to_queries_and_finished_by_submitting_again,
    ten_freezes_past_the_lease_charge_no_crash,
    a_poison_job_killed_with_9_each_time_still_dies_at_the_crash_limit,
    an_expired_holder_is_charged_only_once_silent_past_the_horizon,
);

fn block<T>(f: impl std::future::Future<Output = T>) -> T {
    tokio::runtime::Builder::new_multi_thread().worker_threads(2).enable_all().build().unwrap().block_on(f)
}

/// `jamrheo` on database `db` with data directory `data`, ready for arguments.
fn jamrheo(db: &str, data: &Path) -> Command {
    let mut c = common::cli::command();
    c.env("JAMRHEO_DB", db).env("JAMRHEO_DATA", data).env_remove("JAMRHEO_TEST_SUBMIT_PAUSE");
    c
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

/// A campaign file `name` of N = `n`, `seeds` seeds × (prepare + `dphis` × (packing + aqs)).
fn write_campaign(dir: &Path, file: &str, name: &str, n: usize, seeds: usize, dphis: usize) -> PathBuf {
    let p = dir.join(file);
    let grid: Vec<String> = (0..dphis).map(|i| format!("{:e}", 1e-3 * (1.0 + i as f64))).collect();
    std::fs::write(
        &p,
        format!(
            "version = 1\nname = \"{name}\"\nn = {n}\nseeds = {{ count = {seeds}, base = 0 }}\n\
             [aqs]\ndphi = [{}]\ngamma_max = 1e-3\npoints_per_decade = 3\n",
            grid.join(", ")
        ),
    )
    .unwrap();
    p
}

/// The keys of the expansion of a campaign's TOML text.
fn expansion(text: &str) -> BTreeSet<String> {
    let c = campaign::parse(text, Path::new("stored.toml")).unwrap();
    graph::expand(&c).into_iter().map(|j| j.key).collect()
}

/// The campaign's current definition and the keys it lists in `campaign_jobs`, its revision,
/// whether that revision is complete.
fn campaign_state(db: &str, name: &str) -> (String, BTreeSet<String>, i64, Option<bool>) {
    block(async {
        let s = open_store(db).await.unwrap();
        let text = s.campaign_definition(name).await.unwrap().definition;
        let keys = s.campaign_export(name).await.unwrap().into_iter().map(|j| j.key).collect();
        let st = s.status(Some(name)).await.unwrap();
        s.close().await;
        (text, keys, st.revision.unwrap(), st.revision_complete)
    })
}

/// Pairs of different submissions of one campaign at the same moment — a replacement by
/// N = 24 beside an extension by one more seed — in real processes: exactly one of them is
/// accepted against the revision they both saw (the other is refused, or classified against
/// the revision the first recorded), and the campaign's jobs are always exactly the
/// expansion of its current definition.
fn concurrent_different_submissions_of_one_campaign_never_mix_two_definitions(b: Backend) {
    let dir = tempfile::tempdir().unwrap();
    let db = b.new_db(dir.path(), "race");
    let data = dir.path().join("race.data");
    const PAIRS: usize = 20;
    let (mut both_accepted, mut one_refused) = (0, 0);
    for i in 0..PAIRS {
        let name = format!("race{i}");
        let base = write_campaign(dir.path(), &format!("{name}-v1.toml"), &name, 16, 1, 1);
        let wider = write_campaign(dir.path(), &format!("{name}-seeds.toml"), &name, 16, 2, 1);
        let other = write_campaign(dir.path(), &format!("{name}-n.toml"), &name, 24, 1, 1);
        let o = jamrheo(&db, &data).arg("submit").arg(&base).output().unwrap();
        assert!(o.status.success(), "{}", stderr(&o));
        let spawn = |file: &Path, replace: bool| {
            let mut c = jamrheo(&db, &data);
            c.args(["submit", "--format", "json"]).arg(file);
            if replace {
                c.arg("--replace");
            }
            c.stdout(Stdio::piped()).stderr(Stdio::piped()).spawn().unwrap()
        };
        let (x, y) = if i % 2 == 0 {
            (spawn(&other, true), spawn(&wider, false))
        } else {
            (spawn(&wider, false), spawn(&other, true))
        };
        let outs = [x.wait_with_output().unwrap(), y.wait_with_output().unwrap()];
        let mut accepted: Vec<i64> = Vec::new();
        for o in &outs {
            if o.status.success() {
                let r: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
                accepted.push(r["revision"].as_i64().unwrap());
            } else {
                let e = stderr(o);
                assert_eq!(o.status.code(), Some(1), "{e}");
                assert!(
                    e.contains("differs from its current revision")
                        || e.contains("is incomplete")
                        || e.contains("was replaced by revision"),
                    "refused with a reason: {e}"
                );
                assert_eq!(e.trim().lines().count(), 1, "one line: {e}");
                one_refused += 1;
            }
        }
        assert!(!accepted.is_empty(), "pair {i}: one submission is accepted: {}{}", stderr(&outs[0]), stderr(&outs[1]));
        if accepted.len() == 2 {
            both_accepted += 1;
            assert_ne!(accepted[0], accepted[1], "pair {i}: two submissions accepted against one revision");
        }
        let (text, keys, revision, complete) = campaign_state(&db, &name);
        assert_eq!(complete, Some(true), "pair {i}: the current revision is complete");
        assert_eq!(revision, *accepted.iter().max().unwrap(), "pair {i}: the last accepted revision is current");
        assert_eq!(keys, expansion(&text), "pair {i}: the campaign's jobs are exactly its current definition's");
    }
    assert_eq!(both_accepted + one_refused, PAIRS);
}

/// A `submit --replace` killed by SIGHUP between its batches leaves revision 2 incomplete:
/// `status` says so, `query moduli` refuses the mixture instead of averaging it, a
/// different file is refused without `--replace`, and submitting the same file again
/// finishes the revision: the campaign is then exactly the new definition's jobs.
fn an_interrupted_replacement_is_shown_incomplete_refused_to_queries_and_finished_by_submitting_again(b: Backend) {
    let dir = tempfile::tempdir().unwrap();
    let db = b.new_db(dir.path(), "hup");
    let data = dir.path().join("hup.data");
    // 30 seeds × (1 + 2 × 40) = 2430 jobs: two submit batches
    let v1 = write_campaign(dir.path(), "v1.toml", "hup", 16, 30, 40);
    let v2 = write_campaign(dir.path(), "v2.toml", "hup", 24, 30, 40);
    let o = jamrheo(&db, &data).arg("submit").arg(&v1).output().unwrap();
    assert!(o.status.success(), "{}", stderr(&o));
    let old = expansion(&std::fs::read_to_string(&v1).unwrap());
    let new = expansion(&std::fs::read_to_string(&v2).unwrap());
    let mut c = jamrheo(&db, &data);
    c.env("JAMRHEO_TEST_SUBMIT_PAUSE", "hup:2500")
        .args(["submit", "--replace"])
        .arg(&v2)
        .stdout(Stdio::null())
        .stderr(Stdio::null());
    // SAFETY: only async-signal-safe calls between fork and exec (SIGHUP's default action,
    // whatever the test's parent ignores)
    unsafe {
        std::os::unix::process::CommandExt::pre_exec(&mut c, || {
            libc::signal(libc::SIGHUP, libc::SIG_DFL);
            Ok(())
        });
    }
    let mut c = c.spawn().unwrap();
    // wait until the first batch of the new jobs is in, then SIGHUP while the second is open
    let t0 = Instant::now();
    loop {
        // read-only: the submission holds SQLite's write lock while its batch is open
        if scalar(&db, "SELECT count(*) FROM jobs") as usize >= old.len() + 2000 {
            break;
        }
        assert!(t0.elapsed() < Duration::from_secs(60), "the first batch never committed");
        std::thread::sleep(Duration::from_millis(20));
    }
    // SAFETY: signalling our own child.
    assert_eq!(unsafe { libc::kill(c.id() as i32, libc::SIGHUP) }, 0);
    c.wait().unwrap();
    let (_, keys, revision, complete) = campaign_state(&db, "hup");
    assert_eq!((revision, complete), (2, Some(false)), "revision 2 is incomplete");
    assert!(keys.intersection(&old).count() > 0 && keys.intersection(&new).count() < new.len(), "a mixture");

    let o = jamrheo(&db, &data).args(["status", "--campaign", "hup"]).output().unwrap();
    let out = String::from_utf8_lossy(&o.stdout);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(out.lines().next().unwrap().contains("revision 2 of 2 — INCOMPLETE"), "{out}");
    let o = jamrheo(&db, &data).args(["status", "--campaign", "hup", "--format", "json"]).output().unwrap();
    let j: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(j["revision_complete"], serde_json::json!(false));
    let o = jamrheo(&db, &data).args(["query", "moduli", "--campaign", "hup"]).output().unwrap();
    assert_eq!(o.status.code(), Some(1), "query refuses an incomplete revision");
    assert!(stderr(&o).contains("revision 2 is incomplete"), "{}", stderr(&o));
    // another definition is refused while revision 2 is unfinished
    let v3 = write_campaign(dir.path(), "v3.toml", "hup", 16, 31, 40);
    let o = jamrheo(&db, &data).arg("submit").arg(&v3).output().unwrap();
    assert_eq!(o.status.code(), Some(1));
    assert!(stderr(&o).contains("revision 2 is incomplete"), "{}", stderr(&o));

    // the same file again finishes revision 2
    let o = jamrheo(&db, &data).args(["submit", "--replace", "--format", "json"]).arg(&v2).output().unwrap();
    assert!(o.status.success(), "{}", stderr(&o));
    let r: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(r["revision"].as_i64(), Some(2), "{r}");
    let (text, keys, revision, complete) = campaign_state(&db, "hup");
    assert_eq!((revision, complete), (2, Some(true)));
    assert_eq!(keys, new, "exactly the new definition's jobs");
    assert_eq!(expansion(&text), new);
    let st = block(async {
        let s = open_store(&db).await.unwrap();
        let st = s.status(Some("hup")).await.unwrap();
        s.close().await;
        st
    });
    assert_eq!(st.superseded.values().sum::<i64>(), old.len() as i64, "every old job left");
    let o = jamrheo(&db, &data).args(["query", "moduli", "--campaign", "hup"]).output().unwrap();
    assert!(!stderr(&o).contains("incomplete"), "{}", stderr(&o));
}

fn sha256(p: &Path) -> String {
    use sha2::Digest;
    sha2::Sha256::digest(std::fs::read(p).unwrap()).iter().map(|b| format!("{b:02x}")).collect()
}

/// The files beside `db` (its `-wal`, `-shm`, `-lock`, `-journal`).
fn sidecars(db: &Path) -> Vec<String> {
    ["-wal", "-shm", "-lock", "-journal"]
        .iter()
        .map(|s| format!("{}{s}", db.display()))
        .filter(|p| Path::new(p).exists())
        .collect()
}

fn tiny_campaign() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/campaigns/tiny.toml")
}

/// A foreign SQLite file (another program's tables) and a file that is not SQLite at all,
/// given as `--db` to every kind of command: each says "not a jamrheo database" with exit 1,
/// and the file stays byte for byte as it was, with nothing created beside it.
#[test]
fn a_foreign_file_is_refused_by_every_command_and_left_byte_identical() {
    let dir = tempfile::tempdir().unwrap();
    let foreign = dir.path().join("notes.sqlite");
    let o = Command::new("sqlite3")
        .arg(&foreign)
        .arg("CREATE TABLE notes (id INTEGER PRIMARY KEY, text TEXT); INSERT INTO notes (text) VALUES ('keep me');")
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", stderr(&o));
    let text = dir.path().join("readme.db");
    std::fs::write(&text, "plain text, not a database\n".repeat(200)).unwrap();
    let data = dir.path().join("data");
    let tiny = tiny_campaign();
    for (file, what) in [(&foreign, "its tables are notes"), (&text, "not an SQLite database file")] {
        let before = sha256(file);
        let db = file.to_str().unwrap();
        let commands: Vec<Vec<&str>> = vec![
            vec!["status"],
            vec!["query", "moduli", "--campaign", "tiny"],
            vec!["submit", tiny.to_str().unwrap()],
            vec!["work", "--threads", "1"],
            vec!["resume"],
            vec!["retry", "--failed"],
            vec!["backup", "copy.db"],
        ];
        for args in commands {
            let o = jamrheo(db, &data).args(&args).current_dir(dir.path()).output().unwrap();
            let e = stderr(&o);
            assert_eq!(o.status.code(), Some(1), "{args:?}: {e}");
            assert!(e.contains(&format!("{db}: not a jamrheo database ({what}")), "{args:?}: {e}");
            assert_eq!(sha256(file), before, "{args:?} changed {db}");
            assert_eq!(sidecars(file), Vec::<String>::new(), "{args:?} created files beside {db}");
        }
    }
    assert!(!dir.path().join("copy.db").exists());
}

/// A database of an older schema (its first migration only): `status` (a command that only
/// reads) refuses it without migrating, naming the command that does; `resume` migrates it,
/// then `status` reads it.
#[test]
fn a_command_that_only_reads_never_migrates() {
    let dir = tempfile::tempdir().unwrap();
    let db = dir.path().join("old.db");
    let first = dir.path().join("migrations");
    std::fs::create_dir(&first).unwrap();
    let src = Path::new(env!("CARGO_MANIFEST_DIR")).join("migrations/sqlite");
    let mut names: Vec<_> = std::fs::read_dir(&src).unwrap().map(|e| e.unwrap().file_name()).collect();
    names.sort();
    std::fs::copy(src.join(&names[0]), first.join(&names[0])).unwrap();
    block(async {
        let opts = sqlx::sqlite::SqliteConnectOptions::new().filename(&db).create_if_missing(true);
        let pool = sqlx::SqlitePool::connect_with(opts).await.unwrap();
        sqlx::migrate::Migrator::new(first.as_path()).await.unwrap().run(&pool).await.unwrap();
        sqlx::query("INSERT INTO jobs (key, kind, seed, parameters, created_at) VALUES ('k0', 'prepare', 1, '{}', 0)")
            .execute(&pool)
            .await
            .unwrap();
        pool.close().await;
    });
    let before = sha256(&db);
    let data = dir.path().join("old.data");
    let o = jamrheo(db.to_str().unwrap(), &data).arg("status").output().unwrap();
    assert_eq!(o.status.code(), Some(1), "{}", stderr(&o));
    assert!(stderr(&o).contains("schema is at migration 1"), "{}", stderr(&o));
    assert!(stderr(&o).contains("jamrheo resume"), "{}", stderr(&o));
    assert_eq!(sha256(&db), before, "status migrated or wrote the database");
    let o = jamrheo(db.to_str().unwrap(), &data).arg("resume").output().unwrap();
    assert!(o.status.success(), "{}", stderr(&o));
    let o = jamrheo(db.to_str().unwrap(), &data).args(["status", "--format", "json"]).output().unwrap();
    assert!(o.status.success(), "{}", stderr(&o));
    let j: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(j["states"]["pending"], 1);
}

/// A finished campaign's results in a data directory, and a database that holds no jobs (an
/// empty file in the database's place, as a copy made without its WAL may be): every command
/// refuses it with one line naming the lost database, instead of reporting 0 jobs.
#[test]
fn a_database_with_no_jobs_beside_recorded_results_is_an_error_not_zero_jobs() {
    let dir = tempfile::tempdir().unwrap();
    let db = dir.path().join("lab.db");
    let data = dir.path().join("lab.data");
    let file = write_campaign(dir.path(), "c.toml", "c", 16, 1, 1);
    let o = jamrheo(db.to_str().unwrap(), &data).args(["run", "--threads", "1"]).arg(&file).output().unwrap();
    assert!(o.status.success(), "{}", stderr(&o));
    // the database replaced by a jamrheo database that recorded nothing
    std::fs::remove_file(&db).unwrap();
    let other = write_campaign(dir.path(), "other.toml", "other", 16, 1, 1);
    let scratch = dir.path().join("scratch.data");
    let o = jamrheo(db.to_str().unwrap(), &scratch).arg("submit").arg(&other).output().unwrap();
    assert!(o.status.success(), "{}", stderr(&o));
    let o = jamrheo(db.to_str().unwrap(), &scratch).args(["cancel", "--campaign", "other"]).output().unwrap();
    assert!(o.status.success(), "{}", stderr(&o));
    block(async {
        let pool =
            sqlx::SqlitePool::connect_with(sqlx::sqlite::SqliteConnectOptions::new().filename(&db)).await.unwrap();
        for t in ["job_events", "results", "campaign_jobs", "superseded_jobs", "job_deps", "jobs"] {
            sqlx::query(sqlx::AssertSqlSafe(format!("DELETE FROM {t}"))).execute(&pool).await.unwrap();
        }
        pool.close().await;
    });
    for args in [vec!["status"], vec!["work", "--threads", "1"], vec!["submit", file.to_str().unwrap()]] {
        let o = jamrheo(db.to_str().unwrap(), &data).args(&args).output().unwrap();
        let e = stderr(&o);
        assert_eq!(o.status.code(), Some(1), "{args:?}: {e}");
        assert!(e.contains("holds no jobs, but the data directory"), "{args:?}: {e}");
        assert!(e.contains("result files of jobs recorded before"), "{args:?}: {e}");
    }
}

// ---- frozen workers, lease clocks, poison jobs ----

/// One integer from `sql` on the job database `db` (either backend).
fn scalar(db: &str, sql: &str) -> i64 {
    let sql = sql.to_string();
    let db = db.to_string();
    block(async move {
        if db.starts_with("postgres") {
            let pool = sqlx::PgPool::connect(&db).await.unwrap();
            let v: i64 = sqlx::query_scalar(sqlx::AssertSqlSafe(sql)).fetch_one(&pool).await.unwrap();
            pool.close().await;
            v
        } else {
            let o = sqlx::sqlite::SqliteConnectOptions::new().filename(&db).read_only(true);
            let pool = sqlx::SqlitePool::connect_with(o).await.unwrap();
            let v: i64 = sqlx::query_scalar(sqlx::AssertSqlSafe(sql)).fetch_one(&pool).await.unwrap();
            pool.close().await;
            v
        }
    })
}

/// A campaign of `seeds` × (prepare + packing + aqs + step) jobs at N = 32: seconds of work.
fn slow_campaign(dir: &Path, name: &str, seeds: usize) -> PathBuf {
    let text = std::fs::read_to_string(tiny_campaign())
        .unwrap()
        .replace("name = \"tiny\"", &format!("name = \"{name}\""))
        .replace("count = 2", &format!("count = {seeds}"));
    let p = dir.join(format!("{name}.toml"));
    std::fs::write(&p, text).unwrap();
    p
}

fn signal(child: &std::process::Child, sig: i32) {
    // SAFETY: signalling our own child.
    assert_eq!(unsafe { libc::kill(child.id() as i32, sig) }, 0);
}

/// A worker frozen (SIGSTOP) past its 1 s lease ten times, each time while `jamrheo resume`
/// requeues its expired lease, then thawed: the holder is alive, so no crash is charged; it
/// takes its job back (or another runs it) and the campaign succeeds with every job
/// uncharged, although `--max-crashes` is 3.
fn ten_freezes_past_the_lease_charge_no_crash(b: Backend) {
    let dir = tempfile::tempdir().unwrap();
    let db = b.new_db(dir.path(), "frozen");
    let data = dir.path().join("frozen.data");
    let file = slow_campaign(dir.path(), "frozen", 4);
    let o = jamrheo(&db, &data).arg("submit").arg(&file).output().unwrap();
    assert!(o.status.success(), "{}", stderr(&o));
    let env = |c: &mut Command| {
        c.env("JAMRHEO_LEASE_TTL", "1").env("JAMRHEO_MAX_CRASHES", "3").env("JAMRHEO_CHECKPOINT_INTERVAL", "0.05");
    };
    let log = dir.path().join("work.log");
    let mut w = jamrheo(&db, &data);
    env(&mut w);
    let mut w = w
        .args(["work", "--threads", "1"])
        .stdout(Stdio::null())
        .stderr(std::fs::File::create(&log).unwrap())
        .spawn()
        .unwrap();
    let mut freezes = 0;
    let t0 = Instant::now();
    while freezes < 10 {
        assert!(w.try_wait().unwrap().is_none(), "the campaign ended after {freezes} freezes; make it longer");
        assert!(t0.elapsed() < Duration::from_secs(60));
        if scalar(&db, "SELECT count(*) FROM jobs WHERE state = 'running'") == 0 {
            std::thread::sleep(Duration::from_millis(20));
            continue;
        }
        signal(&w, libc::SIGSTOP);
        std::thread::sleep(Duration::from_millis(1300));
        let mut r = jamrheo(&db, &data);
        env(&mut r);
        let mut sweep = r.arg("resume").stdout(Stdio::piped()).stderr(Stdio::piped()).spawn().unwrap();
        // frozen inside a transaction, the worker holds a lock the sweep waits for: thaw it
        // then, and count no freeze
        let stopped = Instant::now();
        let mut thawed = false;
        let r = loop {
            if sweep.try_wait().unwrap().is_some() {
                break sweep.wait_with_output().unwrap();
            }
            if !thawed && stopped.elapsed() > Duration::from_secs(3) {
                signal(&w, libc::SIGCONT);
                thawed = true;
            }
            std::thread::sleep(Duration::from_millis(10));
        };
        assert!(r.status.success(), "{}", stderr(&r));
        if !thawed && !String::from_utf8_lossy(&r.stdout).starts_with("requeued 0 jobs") {
            freezes += 1; // a lease expired while the worker was frozen
        }
        signal(&w, libc::SIGCONT);
        std::thread::sleep(Duration::from_millis(400));
    }
    let status = w.wait().unwrap();
    let log = std::fs::read_to_string(&log).unwrap();
    assert!(status.success(), "{log}");
    assert!(scalar(&db, "SELECT count(*) FROM job_events WHERE event = 'expired'") >= 10, "{log}");
    assert_eq!(scalar(&db, "SELECT count(*) FROM jobs WHERE state <> 'succeeded'"), 0, "{log}");
    assert_eq!(scalar(&db, "SELECT CAST(COALESCE(SUM(crashes), 0) AS BIGINT) FROM jobs"), 0, "no crash charged");
}

/// A poison job: its worker is killed with -9 each time it runs it, and the next worker
/// starts only after the lease has expired. A dead holder is charged: the job dies at
/// `--max-crashes` (3) and its dependants are blocked.
fn a_poison_job_killed_with_9_each_time_still_dies_at_the_crash_limit(b: Backend) {
    let dir = tempfile::tempdir().unwrap();
    let db = b.new_db(dir.path(), "poison");
    let data = dir.path().join("poison.data");
    let file = slow_campaign(dir.path(), "poison", 1);
    let o = jamrheo(&db, &data).arg("submit").arg(&file).output().unwrap();
    assert!(o.status.success(), "{}", stderr(&o));
    for round in 1..=3 {
        let mut w = jamrheo(&db, &data)
            .env("JAMRHEO_LEASE_TTL", "1")
            .env("JAMRHEO_MAX_CRASHES", "3")
            .args(["work", "--threads", "1"])
            .stdout(Stdio::null())
            .stderr(Stdio::null())
            .spawn()
            .unwrap();
        // killed once it has claimed (its round's claim), while it runs the job
        let t0 = Instant::now();
        while scalar(&db, "SELECT count(*) FROM job_events WHERE event = 'claimed'") < round {
            assert!(t0.elapsed() < Duration::from_secs(20), "no job ever ran");
            std::thread::sleep(Duration::from_millis(5));
        }
        signal(&w, libc::SIGKILL);
        w.wait().unwrap();
        std::thread::sleep(Duration::from_millis(1500)); // past the lease
    }
    let o = jamrheo(&db, &data).env("JAMRHEO_MAX_CRASHES", "3").arg("resume").output().unwrap();
    assert!(o.status.success(), "{}", stderr(&o));
    let crashes = scalar(&db, "SELECT CAST(COALESCE(SUM(crashes), 0) AS BIGINT) FROM jobs");
    let events = block(async {
        let s = open_store(&db).await.unwrap();
        let e = s.events().await.unwrap();
        s.close().await;
        e
    });
    assert_eq!(
        scalar(&db, "SELECT count(*) FROM jobs WHERE state = 'dead' AND crashes = 3"),
        1,
        "crashes {crashes}; events {events:?}"
    );
    assert!(scalar(&db, "SELECT count(*) FROM jobs WHERE state = 'blocked'") > 0);
}

/// A process whose wall clock is 300 s ahead (as after a step of the host's clock) sweeps
/// the leases while a worker runs: the lease clock is the host's boot clock, so no lease is
/// taken from the running worker.
#[test]
fn a_wall_clock_step_of_300_s_steals_no_lease() {
    let dir = tempfile::tempdir().unwrap();
    let db = dir.path().join("step.db").display().to_string();
    let data = dir.path().join("step.data");
    let file = slow_campaign(dir.path(), "step", 2);
    let o = jamrheo(&db, &data).arg("submit").arg(&file).output().unwrap();
    assert!(o.status.success(), "{}", stderr(&o));
    let mut w = jamrheo(&db, &data)
        .env("JAMRHEO_LEASE_TTL", "20")
        .args(["work", "--threads", "1"])
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    let t0 = Instant::now();
    let mut sweeps = 0;
    while w.try_wait().unwrap().is_none() && t0.elapsed() < Duration::from_secs(30) {
        if scalar(&db, "SELECT count(*) FROM jobs WHERE state = 'running'") > 0 {
            let o = jamrheo(&db, &data).env("JAMRHEO_TEST_CLOCK_OFFSET_MS", "300000").arg("resume").output().unwrap();
            assert!(o.status.success(), "{}", stderr(&o));
            sweeps += 1;
        }
        std::thread::sleep(Duration::from_millis(100));
    }
    assert!(w.wait().unwrap().success());
    assert!(sweeps >= 3, "{sweeps} sweeps while a job ran");
    assert_eq!(scalar(&db, "SELECT count(*) FROM job_events WHERE event = 'expired'"), 0, "a lease was stolen");
    assert_eq!(scalar(&db, "SELECT count(*) FROM jobs WHERE state <> 'succeeded'"), 0);
}

// ---- a database deleted under a worker, backups ----

/// The `-wal` and `-shm` files deleted while a worker runs (what it recorded since the last
/// checkpoint exists only in its open files): the worker notices at its next heartbeat and
/// stops with one line and exit 1, instead of finishing into a database no one else sees.
#[test]
fn deleting_the_wal_under_a_running_worker_stops_it_with_one_line() {
    let dir = tempfile::tempdir().unwrap();
    let db = dir.path().join("gone.db");
    let data = dir.path().join("gone.data");
    let file = slow_campaign(dir.path(), "gone", 3);
    let url = db.display().to_string();
    let o = jamrheo(&url, &data).arg("submit").arg(&file).output().unwrap();
    assert!(o.status.success(), "{}", stderr(&o));
    let log = dir.path().join("work.log");
    let mut w = jamrheo(&url, &data)
        .env("JAMRHEO_LEASE_TTL", "3")
        .args(["work", "--threads", "1"])
        .stdout(Stdio::null())
        .stderr(std::fs::File::create(&log).unwrap())
        .spawn()
        .unwrap();
    let t0 = Instant::now();
    while jamrheo::engine::store::result_files(&data, 1) == 0 {
        assert!(t0.elapsed() < Duration::from_secs(30), "no job finished");
        std::thread::sleep(Duration::from_millis(20));
    }
    std::fs::remove_file(format!("{url}-wal")).unwrap();
    let _ = std::fs::remove_file(format!("{url}-shm"));
    let deleted = Instant::now();
    let status = w.wait().unwrap();
    let log = std::fs::read_to_string(&log).unwrap();
    assert_eq!(status.code(), Some(1), "{log}");
    assert!(deleted.elapsed() < Duration::from_secs(10), "stopped {:?} after the deletion", deleted.elapsed());
    assert!(log.contains("gone.db-wal was deleted or replaced while this process had the database open"), "{log}");
}

/// `jamrheo backup` beside a running worker makes a consistent copy (a jamrheo database that
/// opens, passes SQLite's integrity check and holds every job); restored in the database's
/// place after the run, it is the database of that moment and `work` finishes it.
#[test]
fn a_backup_taken_beside_a_worker_is_consistent_and_restores() {
    let dir = tempfile::tempdir().unwrap();
    let db = dir.path().join("lab.db");
    let url = db.display().to_string();
    let data = dir.path().join("lab.data");
    let file = slow_campaign(dir.path(), "lab", 2);
    let o = jamrheo(&url, &data).arg("submit").arg(&file).output().unwrap();
    assert!(o.status.success(), "{}", stderr(&o));
    let jobs = scalar(&url, "SELECT count(*) FROM jobs");
    let mut w = jamrheo(&url, &data)
        .args(["work", "--threads", "1"])
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    let t0 = Instant::now();
    while scalar(&url, "SELECT count(*) FROM jobs WHERE state = 'succeeded'") == 0 {
        assert!(t0.elapsed() < Duration::from_secs(30), "no job finished");
        std::thread::sleep(Duration::from_millis(20));
    }
    let copy = dir.path().join("copy.db");
    let o = jamrheo(&url, &data).arg("backup").arg(&copy).output().unwrap();
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(w.wait().unwrap().success());
    let c = copy.display().to_string();
    assert_eq!(scalar(&c, "SELECT count(*) FROM jobs"), jobs, "every job in the copy");
    let integrity =
        Command::new("sqlite3").arg(&copy).arg("PRAGMA integrity_check; PRAGMA journal_mode;").output().unwrap();
    assert_eq!(String::from_utf8_lossy(&integrity.stdout), "ok\nwal\n");
    let o = jamrheo(&c, &data).args(["status", "--format", "json"]).output().unwrap();
    assert!(o.status.success(), "{}", stderr(&o));
    // a second backup refuses to overwrite the first
    let o = jamrheo(&url, &data).arg("backup").arg(&copy).output().unwrap();
    assert_eq!(o.status.code(), Some(1));
    assert!(stderr(&o).contains("exists"), "{}", stderr(&o));
    // restore: the copy in the database's place, nothing beside it
    for s in ["", "-wal", "-shm"] {
        let _ = std::fs::remove_file(format!("{url}{s}"));
    }
    std::fs::rename(&copy, &db).unwrap();
    let o = jamrheo(&url, &data).args(["work", "--threads", "1"]).output().unwrap();
    assert!(o.status.success(), "{}", stderr(&o));
    assert_eq!(scalar(&url, "SELECT count(*) FROM jobs WHERE state = 'succeeded'"), jobs);
}

// ---- a store that stalls ----

/// Another process holds SQLite's write lock for 12 s — longer than the busy timeout (10 s)
/// and six leases — while a worker runs: the worker says once that it waits, keeps its
/// finished results, records them when the lock is gone and finishes with exit 0.
#[test]
fn a_write_lock_held_by_another_process_is_waited_out() {
    let dir = tempfile::tempdir().unwrap();
    let db = dir.path().join("locked.db");
    let url = db.display().to_string();
    let data = dir.path().join("locked.data");
    let file = slow_campaign(dir.path(), "locked", 2);
    let o = jamrheo(&url, &data).arg("submit").arg(&file).output().unwrap();
    assert!(o.status.success(), "{}", stderr(&o));
    let jobs = scalar(&url, "SELECT count(*) FROM jobs");
    let log = dir.path().join("work.log");
    let mut w = jamrheo(&url, &data)
        .env("JAMRHEO_LEASE_TTL", "2")
        .args(["work", "--threads", "1"])
        .stdout(Stdio::null())
        .stderr(std::fs::File::create(&log).unwrap())
        .spawn()
        .unwrap();
    let t0 = Instant::now();
    while scalar(&url, "SELECT count(*) FROM jobs WHERE state = 'running'") == 0 {
        assert!(t0.elapsed() < Duration::from_secs(30), "no job ran");
        std::thread::sleep(Duration::from_millis(10));
    }
    let lock = Command::new("python3")
        .arg("-c")
        .arg(format!(
            "import sqlite3, time\nc = sqlite3.connect({url:?}, isolation_level=None)\nc.execute('BEGIN IMMEDIATE')\n\
             print('locked', flush=True)\ntime.sleep(12)\nc.execute('COMMIT')\n"
        ))
        .stdout(Stdio::piped())
        .spawn()
        .unwrap();
    let o = lock.wait_with_output().unwrap();
    assert_eq!(String::from_utf8_lossy(&o.stdout), "locked\n");
    let status = w.wait().unwrap();
    let log = std::fs::read_to_string(&log).unwrap();
    assert!(status.success(), "{log}");
    assert_eq!(log.matches("waiting for the store").count(), 1, "said once: {log}");
    assert!(log.contains("database is locked") || log.contains("no answer"), "says what it waits for: {log}");
    assert_eq!(scalar(&url, "SELECT count(*) FROM jobs WHERE state = 'succeeded'"), jobs);
    assert_eq!(scalar(&url, "SELECT CAST(COALESCE(SUM(crashes), 0) AS BIGINT) FROM jobs"), 0);
}

/// The PostgreSQL server stopped for 2.5 leases while a worker runs, then started again: the
/// worker says once that it waits, keeps its finished result, records it when the server is
/// back and finishes the campaign with exit 0, no crash charged.
#[test]
fn a_postgresql_outage_of_two_and_a_half_leases_is_waited_out() {
    let dir = tempfile::tempdir().unwrap();
    let server = common::postgres::PrivateServer::start();
    let url = server.url();
    let data = dir.path().join("pg.data");
    let file = slow_campaign(dir.path(), "outage", 2);
    let o = jamrheo(&url, &data).arg("submit").arg(&file).output().unwrap();
    assert!(o.status.success(), "{}", stderr(&o));
    let jobs = scalar(&url, "SELECT count(*) FROM jobs");
    let log = dir.path().join("work.log");
    let mut w = jamrheo(&url, &data)
        .env("JAMRHEO_LEASE_TTL", "2")
        .args(["work", "--threads", "1"])
        .stdout(Stdio::null())
        .stderr(std::fs::File::create(&log).unwrap())
        .spawn()
        .unwrap();
    let t0 = Instant::now();
    while scalar(&url, "SELECT count(*) FROM jobs WHERE state = 'running'") == 0 {
        assert!(t0.elapsed() < Duration::from_secs(30), "no job ran");
        std::thread::sleep(Duration::from_millis(10));
    }
    server.stop();
    std::thread::sleep(Duration::from_secs(5));
    server.resume();
    let status = w.wait().unwrap();
    let log = std::fs::read_to_string(&log).unwrap();
    assert!(status.success(), "{log}");
    assert_eq!(log.matches("waiting for the store").count(), 1, "said once: {log}");
    assert_eq!(scalar(&url, "SELECT count(*) FROM jobs WHERE state = 'succeeded'"), jobs, "{log}");
    assert_eq!(scalar(&url, "SELECT CAST(COALESCE(SUM(crashes), 0) AS BIGINT) FROM jobs"), 0, "{log}");
}

/// `status` against a port where nothing listens says "Connection refused" within seconds.
#[test]
fn a_refused_connection_is_said_as_such_within_seconds() {
    let port = std::net::TcpListener::bind("127.0.0.1:0").unwrap().local_addr().unwrap().port();
    let url = format!("postgres://postgres@127.0.0.1:{port}/nothing");
    let t0 = Instant::now();
    let o = jamrheo(&url, Path::new("/tmp")).arg("status").output().unwrap();
    assert_eq!(o.status.code(), Some(1));
    assert!(t0.elapsed() < Duration::from_secs(10), "took {:?}", t0.elapsed());
    assert!(stderr(&o).contains("Connection refused"), "{}", stderr(&o));
}

/// A holder on another host whose lease expired is not known dead: its job is requeued
/// uncharged. Once its heartbeat has been silent past the dead-worker horizon (the rows aged
/// by hand: ten minutes are not waited for in a test), it is dead, and the job it lost is
/// charged then.
fn an_expired_holder_is_charged_only_once_silent_past_the_horizon(b: Backend) {
    use jamrheo::engine::store::WorkerInfo;
    let dir = tempfile::tempdir().unwrap();
    let db = b.new_db(dir.path(), "horizon");
    block(async {
        let store = open_store(&db).await.unwrap();
        let c = campaign::load(&tiny_campaign()).unwrap();
        store.submit(&c, &graph::expand(&c)).await.unwrap();
        let w = WorkerInfo {
            id: "far-1".into(),
            host: "far-away-host".into(),
            pid: 1,
            process_start: 1,
            threads: 1,
            boot_id: String::new(),
            pid_namespace: String::new(),
        };
        store.register_worker(&w).await.unwrap();
        let kinds = [jamrheo::engine::graph::JobKind::Prepare];
        let job = store.claim("far-1", &kinds, 1, Duration::from_millis(200)).await.unwrap().pop().unwrap();
        tokio::time::sleep(Duration::from_millis(400)).await;
        assert_eq!(store.expire_leases(3).await.unwrap(), 1);
        store.close().await;
        job
    });
    assert_eq!(scalar(&db, "SELECT CAST(COALESCE(SUM(crashes), 0) AS BIGINT) FROM jobs"), 0, "frozen is not dead");
    assert_eq!(scalar(&db, "SELECT count(*) FROM jobs WHERE expired_from = 'far-1' AND state = 'pending'"), 1);
    let age = format!("UPDATE workers SET heartbeat_at = heartbeat_at - {}", 700_000);
    block(async {
        if db.starts_with("postgres") {
            let pool = sqlx::PgPool::connect(&db).await.unwrap();
            sqlx::query(sqlx::AssertSqlSafe(age)).execute(&pool).await.unwrap();
            pool.close().await;
        } else {
            let pool = sqlx::SqlitePool::connect(&format!("sqlite://{db}")).await.unwrap();
            sqlx::query(sqlx::AssertSqlSafe(age)).execute(&pool).await.unwrap();
            pool.close().await;
        }
        let store = open_store(&db).await.unwrap();
        store.expire_leases(3).await.unwrap();
        store.close().await;
    });
    assert_eq!(scalar(&db, "SELECT CAST(COALESCE(SUM(crashes), 0) AS BIGINT) FROM jobs"), 1, "charged once dead");
    assert_eq!(scalar(&db, "SELECT count(*) FROM workers WHERE id = 'far-1'"), 0, "and forgotten");
}
