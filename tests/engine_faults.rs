//! The worker and its leases under faults, each injected for real: an acknowledgement the
//! store refuses (a trigger), store calls failing at random (the retry policy's test hook),
//! a worker frozen past its lease (SIGSTOP … SIGCONT), a worker in another PID namespace
//! (`unshare --pid`), clients whose clocks are 5 minutes off (PostgreSQL), a read-only data
//! directory (`unshare --mount` + a read-only tmpfs), a store locked while a second SIGINT
//! arrives; and at the store: stale lease epochs, per-job crash accounting, non-finite
//! scalars. Invariants are checked from the event log: every job succeeded exactly once.

mod common;

use common::engine::*;
use common::postgres::Backend;
use jamrheo::engine::campaign;
use jamrheo::engine::graph::{self, JobKind};
use jamrheo::engine::store::{open_store, Ack, Completion, Scope, Store};
use std::collections::HashMap;
use std::path::Path;
use std::process::{Child, Command, ExitStatus, Stdio};
use std::time::{Duration, Instant};

both_backends!(
    a_stale_lease_epoch_is_refused_even_for_the_same_worker,
    a_worker_lost_beside_other_jobs_charges_none_and_a_poison_job_dies_alone,
    non_finite_scalars_are_stored_and_read_back_as_such,
);

const TTL: Duration = Duration::from_secs(30);

fn seeds_campaign(name: &str, seeds: usize) -> campaign::Campaign {
    let text = format!(
        "version = 1\nname = \"{name}\"\nn = 32\nseeds = {{ count = {seeds}, base = 3 }}\n\
         [aqs]\ndphi = [1e-2]\ngamma_max = 1e-3\npoints_per_decade = 2\n"
    );
    campaign::parse(&text, Path::new("faults.toml")).unwrap()
}

fn store_block<T>(f: impl std::future::Future<Output = T>) -> T {
    tokio::runtime::Builder::new_multi_thread().worker_threads(2).enable_all().build().unwrap().block_on(f)
}

async fn fresh(b: Backend, dir: &Path, c: &campaign::Campaign) -> Store {
    let store = open_store(&b.new_db(dir, "faults")).await.unwrap();
    store.submit(c, &graph::expand(c)).await.unwrap();
    store
}

fn done(scalars: Vec<(String, f64)>) -> Completion {
    Completion { scalars, result_path: "r.h5".into(), provenance: "{}".into(), wall_seconds: 0.1 }
}

fn a_stale_lease_epoch_is_refused_even_for_the_same_worker(b: Backend) {
    let dir = tempfile::tempdir().unwrap();
    store_block(async {
        let store = fresh(b, dir.path(), &seeds_campaign("epoch", 1)).await;
        let first = store.claim("w", &[JobKind::Prepare], 1, Duration::from_millis(1)).await.unwrap().remove(0);
        tokio::time::sleep(Duration::from_millis(20)).await;
        assert_eq!(store.expire_leases(100).await.unwrap(), 1);
        // the same worker (another of its threads) claims the job again: a new epoch
        let second = store.claim("w", &[JobKind::Prepare], 1, TTL).await.unwrap().remove(0);
        assert_eq!(second.id, first.id);
        assert_eq!(second.epoch, first.epoch + 1);
        assert_eq!(
            store.heartbeat("w", &[first.lease()], TTL).await.unwrap(),
            vec![first.id],
            "stale lease not renewed"
        );
        assert_eq!(store.release("w", first.lease(), 0.0).await.unwrap(), Ack::LeaseLost);
        assert_eq!(store.complete("w", first.lease(), &done(vec![("x".into(), 1.0)])).await.unwrap(), Ack::LeaseLost);
        assert_eq!(store.complete("w", second.lease(), &done(vec![("x".into(), 2.0)])).await.unwrap(), Ack::Applied);
        let results = store.all_results().await.unwrap();
        assert_eq!(results.len(), 1, "recorded once");
        assert_eq!(results[0].value, 2.0, "by the current holder");
        store.close().await;
    });
}

fn a_worker_lost_beside_other_jobs_charges_none_and_a_poison_job_dies_alone(b: Backend) {
    let dir = tempfile::tempdir().unwrap();
    store_block(async {
        let store = fresh(b, dir.path(), &seeds_campaign("poison", 3)).await;
        let prepare = [JobKind::Prepare];
        // one worker holds all three prepare jobs and dies (its leases expire)
        let held = store.claim_jobs("w", &prepare, &Scope::all(), 3, Duration::from_millis(1), false).await.unwrap();
        assert_eq!(held.len(), 3);
        tokio::time::sleep(Duration::from_millis(20)).await;
        // max_crashes = 1: a charged crash would make a job dead at once
        assert_eq!(store.expire_leases(1).await.unwrap(), 3);
        let s = store.status(None).await.unwrap();
        assert_eq!((s.states["dead"], s.states["pending"]), (0, 9), "no crash charged: which one killed it is unknown");
        // they now run alone: none is claimed beside other work
        assert!(store.claim_jobs("x", &prepare, &Scope::all(), 3, TTL, false).await.unwrap().is_empty());
        let poison =
            store.claim_jobs("x", &prepare, &Scope::all(), 1, Duration::from_millis(1), true).await.unwrap().remove(0);
        assert!(poison.isolate);
        tokio::time::sleep(Duration::from_millis(20)).await;
        // its worker dies again, holding only it: charged, dead at the limit
        assert_eq!(store.expire_leases(1).await.unwrap(), 1);
        let s = store.status(None).await.unwrap();
        assert_eq!(
            (s.states["dead"], s.states["blocked"], s.states["pending"]),
            (1, 2, 6),
            "only the poison job (and its dependants)"
        );
        let innocent = store.claim_jobs("y", &prepare, &Scope::all(), 1, TTL, true).await.unwrap().remove(0);
        assert_ne!(innocent.id, poison.id);
        assert_eq!(store.complete("y", innocent.lease(), &done(vec![])).await.unwrap(), Ack::Applied);
        store.close().await;
    });
}

fn non_finite_scalars_are_stored_and_read_back_as_such(b: Backend) {
    let dir = tempfile::tempdir().unwrap();
    store_block(async {
        let store = fresh(b, dir.path(), &seeds_campaign("nonfinite", 1)).await;
        let j = store.claim("w", &[JobKind::Prepare], 1, TTL).await.unwrap().remove(0);
        let scalars = vec![
            ("lowest_nonzero".to_string(), f64::NAN),
            ("plus".to_string(), f64::INFINITY),
            ("minus".to_string(), f64::NEG_INFINITY),
            ("phi_j".to_string(), 0.84),
        ];
        assert_eq!(store.complete("w", j.lease(), &done(scalars)).await.unwrap(), Ack::Applied);
        let got: HashMap<String, f64> =
            store.all_results().await.unwrap().into_iter().map(|r| (r.name, r.value)).collect();
        assert!(got["lowest_nonzero"].is_nan());
        assert_eq!(got["plus"], f64::INFINITY);
        assert_eq!(got["minus"], f64::NEG_INFINITY);
        assert_eq!(got["phi_j"].to_bits(), 0.84f64.to_bits());
        let rows = store.campaign_results("nonfinite").await.unwrap();
        assert!(rows.iter().any(|r| r.name == "lowest_nonzero" && r.value.is_nan()));
        store.close().await;
    });
}

/// Waits for `child` to exit on its own (a hang guard, not a timing assertion).
fn wait_bounded(child: &mut Child, bound: Duration) -> ExitStatus {
    let t0 = Instant::now();
    loop {
        if let Some(s) = child.try_wait().unwrap() {
            return s;
        }
        if t0.elapsed() > bound {
            let _ = child.kill();
            panic!("the worker did not exit on its own within {bound:?}");
        }
        std::thread::sleep(Duration::from_millis(50));
    }
}

fn read(path: &Path) -> String {
    std::fs::read_to_string(path).unwrap_or_default()
}

fn status_json(db: &Db) -> serde_json::Value {
    let o = cmd(db, &["status", "--format", "json"]).output().unwrap();
    serde_json::from_slice(&o.stdout).unwrap()
}

/// Every job succeeded, exactly once by the event log; returns the events by job.
fn succeeded_exactly_once(db: &Db) -> HashMap<String, Vec<(String, Option<String>)>> {
    let o = outcome(db);
    assert!(o.states.values().all(|s| s == "succeeded"), "{:?}", o.states);
    let ev = events(db);
    for (key, e) in &ev {
        let n = e.iter().filter(|(k, _)| k == "succeeded").count();
        assert_eq!(n, 1, "job {key} succeeded {n} times: {e:?}");
    }
    assert_eq!(ev.len(), o.states.len());
    ev
}

fn wait_for_claim(db: &Db) {
    let t0 = Instant::now();
    while !events(db).values().flatten().any(|(e, _)| e == "claimed") {
        assert!(t0.elapsed() < Duration::from_secs(60), "no job was claimed");
        std::thread::sleep(Duration::from_millis(20));
    }
}

async fn sqlite_connection(db: &Db) -> sqlx::SqliteConnection {
    use sqlx::Connection;
    sqlx::SqliteConnection::connect(&format!("sqlite://{}", db.url)).await.unwrap()
}

#[test]
fn an_acknowledgement_the_store_refuses_stops_the_worker_with_one_line_naming_the_job() {
    let dir = tempfile::tempdir().unwrap();
    let db = Db::new(Backend::Sqlite, dir.path(), "refused");
    submit(&db, "tiny.toml");
    // the store refuses to record any packing job as succeeded (a constraint, not retryable)
    block(async {
        let mut c = sqlite_connection(&db).await;
        sqlx::query(
            "CREATE TRIGGER refuse_packing BEFORE UPDATE OF state ON jobs \
             WHEN NEW.state = 'succeeded' AND OLD.kind = 'packing' \
             BEGIN SELECT RAISE(ABORT, 'injected: this result cannot be recorded'); END",
        )
        .execute(&mut c)
        .await
        .unwrap();
    });
    let log = dir.path().join("work.log");
    let mut child = spawn_work(&db, "2", &log);
    let status = wait_bounded(&mut child, Duration::from_secs(120));
    let err = read(&log);
    assert!(!status.success(), "exit non-zero: {err}");
    let last = err.lines().last().unwrap_or_default();
    assert!(last.starts_with("error: job packing "), "one line naming the job: {last}");
    assert!(last.contains("recording its result failed") && last.contains("injected"), "and the cause: {last}");
    let s = status_json(&db);
    assert_eq!(s["states"]["running"], 0, "the refused job was released, not orphaned: {s}");
    assert_eq!(s["states"]["failed"], 0, "{s}");
}

#[test]
fn store_calls_failing_at_random_are_retried_and_the_results_are_exact() {
    let dir = tempfile::tempdir().unwrap();
    let want = reference(dir.path(), "single.toml");
    let db = Db::new(Backend::Sqlite, dir.path(), "flaky");
    submit(&db, "single.toml");
    let o = cmd(&db, &["work", "--threads", "2"])
        .env("JAMRHEO_TEST_STORE_FAULT_RATE", "0.3")
        .env("JAMRHEO_TEST_STORE_FAULT_SEED", "7")
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert_eq!(outcome(&db), want, "bitwise the uninterrupted run");
    succeeded_exactly_once(&db);
}

#[test]
fn a_worker_frozen_past_its_lease_abandons_the_job_and_the_result_is_recorded_once() {
    let dir = tempfile::tempdir().unwrap();
    let want = reference(dir.path(), "single.toml");
    let db = Db::new(Backend::Sqlite, dir.path(), "frozen");
    submit(&db, "single.toml");
    let log = dir.path().join("frozen.log");
    let f = std::fs::File::create(&log).unwrap();
    let mut frozen = cmd(&db, &["work", "--threads", "1", "--lease-ttl", "1"]).stderr(f).spawn().unwrap();
    wait_for_claim(&db);
    // SAFETY: signalling our own child process
    unsafe { libc::kill(frozen.id() as i32, libc::SIGSTOP) };
    let held_one = status_json(&db)["states"]["running"] == 1;
    // another worker expires the frozen one's lease and does all the work
    let o = cmd(&db, &["work", "--threads", "1", "--lease-ttl", "1"]).output().unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    // SAFETY: as above
    unsafe { libc::kill(frozen.id() as i32, libc::SIGCONT) };
    let status = wait_bounded(&mut frozen, Duration::from_secs(60));
    assert!(status.success(), "the thawed worker finds nothing left: {}", read(&log));
    assert_eq!(outcome(&db), want);
    let ev = succeeded_exactly_once(&db);
    if held_one {
        assert!(ev.values().flatten().any(|(e, _)| e == "expired"), "the frozen lease expired: {ev:?}");
    }
}

#[test]
fn a_worker_in_another_pid_namespace_is_not_judged_dead() {
    if !Command::new("unshare").args(["--pid", "--fork", "--mount-proc", "true"]).status().is_ok_and(|s| s.success()) {
        panic!("this test needs `unshare --pid --fork --mount-proc` (root, util-linux)");
    }
    let dir = tempfile::tempdir().unwrap();
    let db = Db::new(Backend::Sqlite, dir.path(), "namespaces");
    block(async {
        let c = seeds_campaign("namespaces", 6);
        let s = open_store(&db.url).await.unwrap();
        s.submit(&c, &graph::expand(&c)).await.unwrap();
        s.close().await;
    });
    let work = |c: &mut Command| {
        c.args(["work", "--threads", "1", "--lease-ttl", "3"]).stdout(Stdio::null()).stderr(Stdio::piped());
    };
    let mut inside = {
        let mut c = cmd(&db, &[]);
        let mut u = Command::new("unshare");
        u.args(["--pid", "--fork", "--mount-proc", BIN]);
        for (k, v) in c.get_envs() {
            if let Some(v) = v {
                u.env(k, v);
            }
        }
        work(&mut u);
        c = u;
        c.spawn().unwrap()
    };
    let mut c = cmd(&db, &[]);
    work(&mut c);
    let outside = c.output().unwrap();
    assert!(outside.status.success(), "{}", String::from_utf8_lossy(&outside.stderr));
    let status = wait_bounded(&mut inside, Duration::from_secs(120));
    assert!(status.success());
    let ev = succeeded_exactly_once(&db);
    let stolen: Vec<_> = ev.iter().filter(|(_, e)| e.iter().any(|(k, _)| k == "reclaimed" || k == "expired")).collect();
    assert!(stolen.is_empty(), "no live worker judged dead: {stolen:?}");
}

#[test]
fn clients_whose_clocks_are_five_minutes_off_steal_no_lease() {
    let dir = tempfile::tempdir().unwrap();
    let db = Db::new(Backend::Postgres, dir.path(), "skew");
    submit(&db, "tiny.toml");
    let spawn = |offset: &str| {
        cmd(&db, &["work", "--threads", "1"])
            .env("JAMRHEO_TEST_CLOCK_OFFSET_MS", offset)
            .stdout(Stdio::null())
            .stderr(Stdio::piped())
            .spawn()
            .unwrap()
    };
    let mut workers = vec![spawn("0"), spawn("300000"), spawn("-300000")];
    for w in &mut workers {
        let s = wait_bounded(w, Duration::from_secs(180));
        assert!(s.success());
    }
    let ev = succeeded_exactly_once(&db);
    let stolen: Vec<_> = ev.iter().filter(|(_, e)| e.iter().any(|(k, _)| k == "expired" || k == "reclaimed")).collect();
    assert!(stolen.is_empty(), "no lease expired or was stolen: {stolen:?}");
}

#[test]
fn a_read_only_data_directory_pauses_the_worker_and_charges_no_failure() {
    let dir = tempfile::tempdir().unwrap();
    let db = Db::new(Backend::Sqlite, dir.path(), "readonly");
    submit(&db, "single.toml");
    std::fs::create_dir_all(&db.data).unwrap();
    let script = format!("mount -t tmpfs -o ro none '{}' && exec '{BIN}' work --threads 2", db.data.display());
    let mut c = cmd(&db, &[]);
    let mut u = Command::new("unshare");
    u.args(["--mount", "sh", "-c", &script]);
    for (k, v) in c.get_envs() {
        if let Some(v) = v {
            u.env(k, v);
        }
    }
    c = u;
    let o = c.output().unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(!o.status.success(), "exit non-zero: {err}");
    let last = err.lines().last().unwrap_or_default();
    assert!(
        last.starts_with("error: EROFS: ") && last.contains("Read-only file system") && last.contains("worker paused"),
        "{last}"
    );
    let s = status_json(&db);
    assert_eq!((s["states"]["failed"].as_i64(), s["states"]["running"].as_i64()), (Some(0), Some(0)), "{s}");
    assert!(s["failures"].as_array().unwrap().is_empty(), "no attempt charged: {s}");
    // writable again: the same jobs run to the end
    work_to_end(&db, "1");
    succeeded_exactly_once(&db);
}

#[test]
fn a_second_sigint_quits_at_once_while_the_store_is_locked() {
    let dir = tempfile::tempdir().unwrap();
    let db = Db::new(Backend::Sqlite, dir.path(), "second");
    submit(&db, "tiny.toml");
    let log = dir.path().join("second.log");
    let mut child = spawn_work(&db, "1", &log);
    wait_for_claim(&db);
    block(async {
        // hold the write lock: the worker's next store call waits on it
        let mut c = sqlite_connection(&db).await;
        sqlx::query("BEGIN IMMEDIATE").execute(&mut c).await.unwrap();
        std::thread::sleep(Duration::from_millis(500));
        // SAFETY: signalling our own child process
        unsafe { libc::kill(child.id() as i32, libc::SIGINT) };
        std::thread::sleep(Duration::from_millis(500));
        // SAFETY: as above
        unsafe { libc::kill(child.id() as i32, libc::SIGINT) };
        let status = wait_bounded(&mut child, Duration::from_secs(60));
        use std::os::unix::process::ExitStatusExt;
        assert_eq!(status.code(), Some(130), "{status:?} {:?}: {}", status.signal(), read(&log));
        sqlx::query("ROLLBACK").execute(&mut c).await.unwrap();
    });
    assert!(read(&log).contains("second signal"), "{}", read(&log));
    // what it ran resumes from its checkpoint once its lease expires
    work_to_end(&db, "1");
    succeeded_exactly_once(&db);
}

#[test]
fn sigint_checkpoints_and_exits_130_sigterm_and_sigusr1_exit_0() {
    use std::os::unix::process::ExitStatusExt;
    let dir = tempfile::tempdir().unwrap();
    for (signal, code) in [(libc::SIGINT, 130), (libc::SIGTERM, 0), (libc::SIGUSR1, 0)] {
        let db = Db::new(Backend::Sqlite, dir.path(), &format!("signal{signal}"));
        submit(&db, "tiny.toml");
        let log = dir.path().join(format!("signal{signal}.log"));
        let mut child = spawn_work(&db, "1", &log);
        wait_for_claim(&db);
        // SAFETY: signalling our own child process
        unsafe { libc::kill(child.id() as i32, signal) };
        let status = wait_bounded(&mut child, Duration::from_secs(60));
        assert_eq!(status.code(), Some(code), "signal {signal}: {status:?} {:?}: {}", status.signal(), read(&log));
        if signal == libc::SIGINT {
            assert!(
                read(&log).lines().last().unwrap_or_default().starts_with("interrupted (SIGINT)"),
                "{}",
                read(&log)
            );
        }
        let s = status_json(&db);
        assert_eq!(
            (s["states"]["running"].as_i64(), s["states"]["failed"].as_i64()),
            (Some(0), Some(0)),
            "released, uncharged: {s}"
        );
        // the next worker finishes from the checkpoints
        work_to_end(&db, "1");
        succeeded_exactly_once(&db);
    }
}
