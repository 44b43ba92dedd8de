//! The job store through its interface, on both backends (a real SQLite file and a real
//! PostgreSQL server, tests/common/postgres.rs): claims under concurrency, leases, blocking of
//! dependants, retry and cancel; migrations from the first SQLite schema.

mod common;

use common::postgres::Backend;
use jamrheo::engine::campaign;
use jamrheo::engine::graph::{self, JobKind};
use jamrheo::engine::store::sqlite::{SqliteStore, MIGRATOR};
use jamrheo::engine::store::{open_store, Ack, Completion, Failure, JobState, JobStore, Operations, Scope, Store};
use std::collections::HashSet;
use std::path::Path;
use std::time::Duration;

const TTL: Duration = Duration::from_secs(30);

fn tiny() -> campaign::Campaign {
    campaign::load(&Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/campaigns/tiny.toml")).unwrap()
}

fn block<T>(f: impl std::future::Future<Output = T>) -> T {
    tokio::runtime::Builder::new_multi_thread().worker_threads(2).enable_all().build().unwrap().block_on(f)
}

async fn fresh(b: Backend, dir: &Path) -> (String, Store) {
    let db = b.new_db(dir, "j");
    let store = open_store(&db).await.unwrap();
    (db, store)
}

both_backends!(
    submitted_jobs_read_back_bit_for_bit_inputs_first,
    a_submission_extending_a_running_campaign_serialises_with_acknowledgements_of_its_inputs,
    the_repair_restores_wrong_counts_of_unfinished_inputs_and_blocks,
    failed_inputs_block_dependants_with_the_cause_and_retry_unblocks_them,
    leases_expire_and_a_stale_owner_cannot_acknowledge,
    concurrent_claimers_on_separate_connections_never_share_a_job,
);

/// A campaign whose grid values are not round decimals (3 per decade) on three axes.
fn awkward(dir: &Path, dphi: &str) -> campaign::Campaign {
    let path = dir.join(format!("awkward-{}.toml", dphi.len()));
    let text = format!(
        "version = 1\nname = \"awkward\"\nn = 32\nseeds = {{ count = 2, base = 3 }}\n\n[oscillatory]\n\
         dphi = [{dphi}]\nomega = {{ from = 1e-4, to = 1, per_decade = 3 }}\n\
         gamma = {{ from = 1e-7, to = 1e-1, per_decade = 3 }}\nmax_cycles = 20\n"
    );
    std::fs::write(&path, text).unwrap();
    campaign::load(&path).unwrap()
}

/// What a submission writes reads back exactly, on either backend's insert path (statements
/// on SQLite, bulk loads on PostgreSQL): every job's key, kind, seed, parameters, grid
/// coordinates to the bit, inputs and campaign, in claim order (inputs first); an extension
/// adds only its new jobs beside the old ones, new dependants of a failed input are inserted
/// blocked, and the failure's text reads back intact (tabs, backslashes and quotes included).
fn submitted_jobs_read_back_bit_for_bit_inputs_first(b: Backend) {
    let dir = tempfile::tempdir().unwrap();
    block(async {
        let (_, store) = fresh(b, dir.path()).await;
        let first = awkward(dir.path(), "-6e-3, 1e-5");
        let jobs = graph::expand(&first);
        assert_eq!(store.submit(&first, &jobs).await.unwrap().new_jobs, jobs.len());
        let check = |rows: &[jamrheo::engine::store::JobRow], jobs: &[graph::JobSpec]| {
            assert_eq!(rows.len(), jobs.len());
            let position: std::collections::HashMap<&str, usize> =
                rows.iter().enumerate().map(|(i, r)| (r.key.as_str(), i)).collect();
            for j in jobs {
                let r = &rows[position[j.key.as_str()]];
                assert_eq!((r.kind.as_str(), r.seed, &r.parameters), (j.kind.as_str(), j.seed as i64, &j.parameters));
                for (axis, x) in j.point.coordinates() {
                    assert_eq!(r.point.get(axis).map(f64::to_bits), x.map(f64::to_bits), "{axis:?} of {}", j.key);
                }
                assert_eq!(r.inputs, j.inputs);
                assert_eq!(r.campaigns, vec!["awkward".to_string()]);
                for i in &j.inputs {
                    assert!(position[i.as_str()] < position[j.key.as_str()], "an input before its dependant");
                }
            }
        };
        check(&store.export_unfinished().await.unwrap().jobs, &jobs);
        // a failed prepare: its new dependants are inserted blocked, with its message
        let prepare = store.claim("w", &[JobKind::Prepare], 1, TTL).await.unwrap().remove(0);
        let message = "no minimum\tat \\phi \"J\"";
        let f = Failure { kind: "kernel".into(), message: message.into(), retryable: false, wall_seconds: 0.0 };
        assert_eq!(store.fail("w", prepare.lease(), &f, 3).await.unwrap(), Ack::Applied);
        let second = awkward(dir.path(), "-6e-3, 1e-5, 1e-3");
        let more = graph::expand(&second);
        let added = more.len() - jobs.len();
        assert_eq!(store.submit(&second, &more).await.unwrap().new_jobs, added);
        assert_eq!(store.submit(&second, &more).await.unwrap().new_jobs, 0);
        // the unfinished jobs are the other seed's, old and new
        let unfinished: Vec<graph::JobSpec> = more.iter().filter(|j| j.seed != prepare.seed).cloned().collect();
        check(&store.export_unfinished().await.unwrap().jobs, &unfinished);
        let s = store.status(None).await.unwrap();
        assert!(s.failures.iter().any(|g| g.state == JobState::Failed && g.message == message), "{:?}", s.failures);
        let blocked: i64 = s.failures.iter().filter(|g| g.state == JobState::Blocked).map(|g| g.count).sum();
        assert_eq!(blocked as usize, (more.len() - 2) / 2, "every dependant of the failed seed");
        // the new packing of the failed seed and its new dependants were inserted blocked
        let inserted = |text: &str| -> i64 {
            s.failures
                .iter()
                .filter(|g| g.state == JobState::Blocked && g.message.ends_with(text))
                .map(|g| g.count)
                .sum()
        };
        assert_eq!((inserted(" is failed"), inserted(" is blocked")), (1, (added / 2 - 1) as i64), "{:?}", s.failures);
        store.close().await;
    });
}

fn done(path: &str) -> Completion {
    Completion {
        scalars: vec![("x".into(), 1.5)],
        result_path: path.into(),
        provenance: "{}".into(),
        wall_seconds: 0.1,
    }
}

#[tokio::test]
async fn a_database_created_by_the_first_migration_opens_and_migrates() {
    let dir = tempfile::tempdir().unwrap();
    let db = dir.path().join("old.db");
    // a database as the first release created it: only migrations/0001_*.sql applied
    let first = dir.path().join("migrations");
    std::fs::create_dir(&first).unwrap();
    let src = Path::new(env!("CARGO_MANIFEST_DIR")).join("migrations/sqlite");
    let mut names: Vec<_> = std::fs::read_dir(&src).unwrap().map(|e| e.unwrap().file_name()).collect();
    names.sort();
    assert!(names.len() >= 2, "the test needs a later migration to apply");
    std::fs::copy(src.join(&names[0]), first.join(&names[0])).unwrap();
    {
        let opts = sqlx::sqlite::SqliteConnectOptions::new().filename(&db).create_if_missing(true);
        let pool = sqlx::SqlitePool::connect_with(opts).await.unwrap();
        sqlx::migrate::Migrator::new(first.as_path()).await.unwrap().run(&pool).await.unwrap();
        sqlx::query("INSERT INTO jobs (key, kind, seed, parameters, created_at) VALUES ('k0', 'prepare', 1, '{}', 0)")
            .execute(&pool)
            .await
            .unwrap();
        pool.close().await;
    }
    let store = SqliteStore::open(&db).await.unwrap();
    let applied: i64 = sqlx::query_scalar("SELECT count(*) FROM _sqlx_migrations")
        .fetch_one(
            &sqlx::SqlitePool::connect_with(sqlx::sqlite::SqliteConnectOptions::new().filename(&db)).await.unwrap(),
        )
        .await
        .unwrap();
    assert_eq!(applied as usize, MIGRATOR.iter().count());
    let s = store.status(None).await.unwrap();
    assert_eq!(s.states["pending"], 1, "old rows kept");
    // the later schema works: a worker registers and claims the old job
    let jobs = store.claim("w", &[JobKind::Prepare], 1, TTL).await.unwrap();
    assert_eq!(jobs[0].key, "k0");
    assert_eq!(store.events().await.unwrap().len(), 1);
}

fn failed_inputs_block_dependants_with_the_cause_and_retry_unblocks_them(b: Backend) {
    let dir = tempfile::tempdir().unwrap();
    block(async {
        let (_, store) = fresh(b, dir.path()).await;
        let c = tiny();
        let jobs = graph::expand(&c);
        assert_eq!(jobs.len(), 8);
        store.submit(&c, &jobs).await.unwrap();
        let all = [JobKind::Prepare, JobKind::Packing, JobKind::Aqs, JobKind::Step];
        // only the two prepare jobs are ready
        let claimed = store.claim("w1", &all, 10, TTL).await.unwrap();
        assert_eq!(claimed.iter().map(|j| j.kind).collect::<Vec<_>>(), vec![JobKind::Prepare; 2]);
        // a retryable failure goes back to pending; a final one blocks the dependants
        let f = Failure { kind: "io".into(), message: "disk full".into(), retryable: true, wall_seconds: 1.0 };
        assert_eq!(store.fail("w1", claimed[0].lease(), &f, 3).await.unwrap(), Ack::Applied);
        assert_eq!(store.status(None).await.unwrap().states["pending"], 7);
        let f = Failure {
            kind: "kernel".into(),
            message: "FIRE did not converge".into(),
            retryable: false,
            wall_seconds: 1.0,
        };
        assert_eq!(store.fail("w1", claimed[1].lease(), &f, 3).await.unwrap(), Ack::Applied);
        let s = store.status(None).await.unwrap();
        assert_eq!((s.states["failed"], s.states["blocked"]), (1, 3), "packing, aqs, step of that seed");
        let blocked: Vec<_> = s.failures.iter().filter(|g| g.state == JobState::Blocked).collect();
        assert_eq!(blocked.iter().map(|g| g.count).sum::<i64>(), 3, "grouped per kind and message");
        for g in &blocked {
            assert!(g.message.contains("failed: FIRE did not converge"), "cause named: {}", g.message);
        }
        // the same campaign submitted again adds nothing and keeps the blocks
        assert_eq!(store.submit(&c, &jobs).await.unwrap().new_jobs, 0);
        assert_eq!(store.status(None).await.unwrap().states["blocked"], 3);
        assert_eq!(store.retry_failed(None).await.unwrap(), 1);
        let s = store.status(None).await.unwrap();
        assert_eq!((s.states["pending"], s.states["failed"], s.states["blocked"]), (8, 0, 0));
        // cancel: every unfinished job of the only campaign; resubmitting revives them
        assert_eq!(store.cancel(Some("tiny")).await.unwrap(), 8);
        assert!(store.claim("w1", &all, 10, TTL).await.unwrap().is_empty());
        store.submit(&c, &jobs).await.unwrap();
        assert_eq!(store.status(None).await.unwrap().states["pending"], 8);
        store.close().await;
    });
}

fn leases_expire_and_a_stale_owner_cannot_acknowledge(b: Backend) {
    let dir = tempfile::tempdir().unwrap();
    block(async {
        let (_, store) = fresh(b, dir.path()).await;
        let c = tiny();
        store.submit(&c, &graph::expand(&c)).await.unwrap();
        let j = store.claim("old", &[JobKind::Prepare], 1, Duration::from_millis(1)).await.unwrap().remove(0);
        tokio::time::sleep(Duration::from_millis(20)).await;
        assert_eq!(store.expire_leases(5).await.unwrap(), 1);
        assert_eq!(store.complete("old", j.lease(), &done("x.h5")).await.unwrap(), Ack::LeaseLost);
        assert_eq!(store.heartbeat("old", &[j.lease()], TTL).await.unwrap(), vec![j.id], "lease reported lost");
        let again = store.claim("new", &[JobKind::Prepare], 1, TTL).await.unwrap().remove(0);
        assert_eq!((again.id, again.attempts), (j.id, 2));
        assert_eq!(store.complete("new", again.lease(), &done("x.h5")).await.unwrap(), Ack::Applied);
        assert_eq!(store.all_results().await.unwrap().len(), 1, "one result, counted once");
        // a job whose worker keeps dying becomes dead and blocks its dependants
        let k = store.claim("a", &[JobKind::Prepare], 1, Duration::from_millis(1)).await.unwrap().remove(0);
        tokio::time::sleep(Duration::from_millis(5)).await;
        assert_eq!(store.expire_leases(1).await.unwrap(), 1);
        let s = store.status(None).await.unwrap();
        assert_eq!((s.states["dead"], s.states["blocked"]), (1, 3));
        let _ = k;
        store.close().await;
    });
}

fn concurrent_claimers_on_separate_connections_never_share_a_job(b: Backend) {
    let dir = tempfile::tempdir().unwrap();
    block(async {
        let (db, store) = fresh(b, dir.path()).await;
        let text = "version = 1\nname = \"wide\"\nn = 32\nseeds = { count = 40, base = 0 }\n[aqs]\ndphi = [1e-3, 1e-2, 1e-1]\n";
        let c = campaign::parse(text, Path::new("wide.toml")).unwrap();
        let jobs = graph::expand(&c);
        store.submit(&c, &jobs).await.unwrap();
        let kinds = [JobKind::Prepare, JobKind::Packing, JobKind::Aqs];
        let mut tasks = Vec::new();
        for w in 0..4 {
            let db = db.clone();
            tasks.push(tokio::spawn(async move {
                let s = open_store(&db).await.unwrap();
                let me = format!("w{w}");
                let mut mine = Vec::new();
                loop {
                    let got = s.claim(&me, &kinds, 2, TTL).await.unwrap();
                    if got.is_empty() {
                        if s.remaining(&kinds, &Scope::all()).await.unwrap() == 0 {
                            break;
                        }
                        tokio::time::sleep(Duration::from_millis(2)).await;
                        continue;
                    }
                    for j in got {
                        assert_eq!(s.complete(&me, j.lease(), &done("r.h5")).await.unwrap(), Ack::Applied);
                        mine.push(j.key);
                    }
                }
                mine
            }));
        }
        let mut seen = HashSet::new();
        let mut total = 0;
        for t in tasks {
            for k in t.await.unwrap() {
                total += 1;
                assert!(seen.insert(k), "a job was claimed twice");
            }
        }
        assert_eq!(total, jobs.len());
        assert_eq!(store.status(None).await.unwrap().states["succeeded"], jobs.len() as i64);
        // every claim is in the event log once, by the worker that completed it
        assert_eq!(store.events().await.unwrap().iter().filter(|e| e.event == "claimed").count(), jobs.len());
        store.close().await;
    });
}

// ---- whole-graph updates in batches, migrations under a file lock, missing databases ----

/// `jamrheo` on the database `db` with its data directory `data`, ready for arguments.
fn jamrheo(db: &str, data: &Path) -> std::process::Command {
    let mut c = common::cli::command();
    c.env("JAMRHEO_DB", db).env("JAMRHEO_DATA", data);
    c
}

/// A campaign file of `seeds` × (prepare + `dphis` packings + `dphis` aqs) jobs.
fn aqs_campaign(dir: &Path, name: &str, seeds: usize, dphis: usize) -> std::path::PathBuf {
    let p = dir.join(format!("{name}.toml"));
    let grid: Vec<String> = (0..dphis).map(|i| format!("{:e}", 1e-3 * (1.0 + i as f64))).collect();
    std::fs::write(
        &p,
        format!(
            "version = 1\nname = \"{name}\"\nn = 16\nseeds = {{ count = {seeds}, base = 0 }}\n\
             [aqs]\ndphi = [{}]\ngamma_max = 1e-3\npoints_per_decade = 3\n",
            grid.join(", ")
        ),
    )
    .unwrap();
    p
}

/// Jobs in an SQLite file that another process may still be creating (0 until its schema is there).
async fn job_count(db: &Path) -> usize {
    let Ok(pool) =
        sqlx::SqlitePool::connect_with(sqlx::sqlite::SqliteConnectOptions::new().filename(db).read_only(true)).await
    else {
        return 0;
    };
    let n: Result<i64, _> = sqlx::query_scalar("SELECT count(*) FROM jobs").fetch_one(&pool).await;
    pool.close().await;
    n.unwrap_or(0) as usize
}

/// (key, state, unfinished inputs) of every job, and the campaign memberships, straight from
/// the SQLite file.
async fn graph_rows(db: &Path) -> (Vec<(String, String, i64)>, i64) {
    let pool = sqlx::SqlitePool::connect_with(sqlx::sqlite::SqliteConnectOptions::new().filename(db).read_only(true))
        .await
        .unwrap();
    let rows: Vec<(String, String, i64)> =
        sqlx::query_as("SELECT key, state, deps_left FROM jobs ORDER BY key").fetch_all(&pool).await.unwrap();
    let members: i64 = sqlx::query_scalar("SELECT count(*) FROM campaign_jobs").fetch_one(&pool).await.unwrap();
    pool.close().await;
    (rows, members)
}

#[test]
fn many_processes_opening_a_new_sqlite_file_at_once_all_succeed() {
    let tiny = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/campaigns/tiny.toml");
    for trial in 0..3 {
        let dir = tempfile::tempdir().unwrap();
        let db = dir.path().join("new.db");
        let children: Vec<_> = (0..8)
            .map(|_| {
                jamrheo(db.to_str().unwrap(), &dir.path().join("new.data"))
                    .arg("submit")
                    .arg(&tiny)
                    .stdout(std::process::Stdio::null())
                    .stderr(std::process::Stdio::piped())
                    .spawn()
                    .unwrap()
            })
            .collect();
        for c in children {
            let o = c.wait_with_output().unwrap();
            assert!(o.status.success(), "trial {trial}: {}", String::from_utf8_lossy(&o.stderr));
        }
        let (rows, members) = block(graph_rows(&db));
        assert_eq!((rows.len(), members), (8, 8), "one graph, submitted once");
        let applied: i64 = block(async {
            let pool =
                sqlx::SqlitePool::connect_with(sqlx::sqlite::SqliteConnectOptions::new().filename(&db)).await.unwrap();
            sqlx::query_scalar("SELECT count(*) FROM _sqlx_migrations").fetch_one(&pool).await.unwrap()
        });
        assert_eq!(applied as usize, MIGRATOR.iter().count(), "each migration applied once");
    }
}

#[test]
fn every_command_but_submit_refuses_a_database_that_does_not_exist() {
    let dir = tempfile::tempdir().unwrap();
    let db = dir.path().join("typo.db");
    let data = dir.path().join("typo.data");
    let out = dir.path().join("out").display().to_string();
    let commands: [&[&str]; 9] = [
        &["status"],
        &["cancel", "--all"],
        &["retry", "--failed"],
        &["resume"],
        &["work", "--threads", "1"],
        &["query", "moduli", "--campaign", "tiny"],
        &["report", "--campaign", "tiny", "--out", &out],
        &["shard", "split", "--parts", "2", "--out", &out],
        &["shard", "merge", &out],
    ];
    for args in commands {
        let o = jamrheo(db.to_str().unwrap(), &data).args(args).output().unwrap();
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(!o.status.success(), "{args:?} must fail");
        assert!(err.contains(&format!("{}: no such database", db.display())), "{args:?} names the path: {err}");
        assert_eq!(err.trim().lines().count(), 1, "{args:?}: one line: {err}");
        assert!(!db.exists(), "{args:?} created {}", db.display());
    }
}

/// Kill -9 a submission between its batches, submit again: the same graph as one
/// uninterrupted submission. Then cancel and retry walk a graph of several id ranges.
#[test]
fn a_submission_killed_between_batches_is_finished_by_submitting_again() {
    let dir = tempfile::tempdir().unwrap();
    // 70 seeds × (1 + 2 × 40) = 5 670 jobs: 3 submit batches, 2 id ranges
    let file = aqs_campaign(dir.path(), "wide", 70, 40);
    let one = dir.path().join("one.db");
    let o = jamrheo(one.to_str().unwrap(), dir.path()).arg("submit").arg(&file).output().unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let killed = dir.path().join("killed.db");
    let mut c = jamrheo(killed.to_str().unwrap(), dir.path())
        .env("JAMRHEO_TEST_SUBMIT_PAUSE", "wide:400")
        .arg("submit")
        .arg(&file)
        .stdout(std::process::Stdio::null())
        .spawn()
        .unwrap();
    // wait until the first batch has committed, then kill -9 while the second is open
    let t0 = std::time::Instant::now();
    loop {
        if killed.exists() && block(job_count(&killed)) >= 2000 {
            break;
        }
        assert!(t0.elapsed() < Duration::from_secs(120), "the first batch never committed");
        std::thread::sleep(Duration::from_millis(20));
    }
    c.kill().unwrap();
    c.wait().unwrap();
    let partial = block(graph_rows(&killed)).0.len();
    assert!((2000..5670).contains(&partial), "killed part-way: {partial} jobs");
    let o =
        jamrheo(killed.to_str().unwrap(), dir.path()).args(["submit", "--format", "json"]).arg(&file).output().unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let report: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(report["new_jobs"].as_u64().unwrap() as usize, 5670 - partial, "only the missing jobs added");
    assert_eq!(block(graph_rows(&killed)), block(graph_rows(&one)), "the same graph as one submission");

    // cancel, resubmit (revives) and retry across id ranges
    block(async {
        let store = open_store(one.to_str().unwrap()).await.unwrap();
        assert_eq!(store.cancel(Some("wide")).await.unwrap(), 5670);
        let c = campaign::load(&file).unwrap();
        store.submit(&c, &graph::expand(&c)).await.unwrap();
        let s = store.status(None).await.unwrap();
        assert_eq!(s.states["pending"], 5670, "all revived");
        // the last seed's prepare fails: its 80 dependants (ids above the first ranges) block
        let all = [JobKind::Prepare];
        let mut last = None;
        while let Some(j) = store.claim("w", &all, 100, TTL).await.unwrap().pop() {
            last = Some(j);
        }
        let f = Failure { kind: "kernel".into(), message: "no minimum".into(), retryable: false, wall_seconds: 0.0 };
        assert_eq!(store.fail("w", last.unwrap().lease(), &f, 3).await.unwrap(), Ack::Applied);
        let s = store.status(None).await.unwrap();
        assert_eq!((s.states["failed"], s.states["blocked"]), (1, 80));
        assert_eq!(store.retry_failed(Some("wide")).await.unwrap(), 1);
        let s = store.status(None).await.unwrap();
        assert_eq!((s.states["failed"], s.states["blocked"]), (0, 0));
        store.close().await;
    });
}

/// The tiny campaign (2 seeds) with a second δφ of AQS: a new packing and AQS per seed, whose
/// inputs are the prepare jobs of the first submission.
fn tiny_extended() -> campaign::Campaign {
    let text = std::fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/campaigns/tiny.toml"))
        .unwrap()
        .replace("dphi = [1e-2]\ngamma_max", "dphi = [1e-2, 3e-2]\ngamma_max")
        .replace("name = \"tiny\"", "name = \"tiny-extended\"");
    let c = campaign::parse(&text, Path::new("tiny-extended.toml")).unwrap();
    assert_eq!(graph::expand(&c).len(), 12, "4 new jobs");
    c
}

/// Submit extends a running campaign while one input (a prepare job) completes and the other
/// fails: the submission reads their states while they change. Whatever the order, the new
/// packing of the completed input must become claimable and the one of the failed input
/// blocked (on PostgreSQL the acknowledgement waits for the batch's row locks).
fn a_submission_extending_a_running_campaign_serialises_with_acknowledgements_of_its_inputs(b: Backend) {
    let dir = tempfile::tempdir().unwrap();
    block(async {
        let (db, store) = fresh(b, dir.path()).await;
        let c = tiny();
        store.submit(&c, &graph::expand(&c)).await.unwrap();
        let prepares = store.claim("w", &[JobKind::Prepare], 2, TTL).await.unwrap();
        assert_eq!(prepares.len(), 2);
        let ext = tiny_extended();
        let jobs = graph::expand(&ext);
        // the submission's batch stays open 3 s after reading the inputs' states
        std::env::set_var("JAMRHEO_TEST_SUBMIT_PAUSE", "tiny-extended:3000");
        let submitter = {
            let db = db.clone();
            tokio::spawn(async move {
                let s = open_store(&db).await.unwrap();
                let r = s.submit(&ext, &jobs).await.unwrap();
                s.close().await;
                r
            })
        };
        tokio::time::sleep(Duration::from_millis(1000)).await;
        let acks = open_store(&db).await.unwrap();
        let f = Failure { kind: "kernel".into(), message: "no minimum".into(), retryable: false, wall_seconds: 0.0 };
        assert_eq!(acks.complete("w", prepares[0].lease(), &done("p0.h5")).await.unwrap(), Ack::Applied);
        assert_eq!(acks.fail("w", prepares[1].lease(), &f, 3).await.unwrap(), Ack::Applied);
        assert_eq!(submitter.await.unwrap().new_jobs, 4);
        // the packings of the completed prepare (old δφ and new) are claimable
        let ready = store.claim("w2", &[JobKind::Packing], 10, TTL).await.unwrap();
        assert_eq!(ready.len(), 2, "both packings of seed {} ready", prepares[0].seed);
        assert!(ready.iter().all(|j| j.seed == prepares[0].seed));
        // every dependant of the failed prepare is blocked: 3 old, 2 new
        let s = store.status(None).await.unwrap();
        assert_eq!((s.states["failed"], s.states["blocked"]), (1, 5), "{:?}", s.states);
        assert_eq!(store.repair_inputs().await.unwrap(), 0, "nothing left to repair");
        acks.close().await;
        store.close().await;
    });
}

/// Counts of unfinished inputs and blocked states made wrong by hand (as an unserialised
/// submission could leave them) are put right by `repair_inputs`, beside a live lease, and
/// `jamrheo resume` runs it.
fn the_repair_restores_wrong_counts_of_unfinished_inputs_and_blocks(b: Backend) {
    let dir = tempfile::tempdir().unwrap();
    block(async {
        let (db, store) = fresh(b, dir.path()).await;
        let c = tiny();
        store.submit(&c, &graph::expand(&c)).await.unwrap();
        let p = store.claim("w", &[JobKind::Prepare], 2, TTL).await.unwrap();
        assert_eq!(store.complete("w", p[0].lease(), &done("p0.h5")).await.unwrap(), Ack::Applied);
        let f = Failure { kind: "kernel".into(), message: "no minimum".into(), retryable: false, wall_seconds: 0.0 };
        assert_eq!(store.fail("w", p[1].lease(), &f, 3).await.unwrap(), Ack::Applied);
        let good = store.claim("w", &[JobKind::Packing], 1, TTL).await.unwrap().remove(0);
        assert_eq!(good.seed, p[0].seed);
        // break it: the running packing's dependants wait on 5 inputs, the failed seed's are pending
        let corrupt = [
            "UPDATE jobs SET deps_left = 5 WHERE state = 'pending'",
            "UPDATE jobs SET state = 'pending', error_kind = NULL, error_message = NULL WHERE state = 'blocked'",
        ];
        match b {
            Backend::Sqlite => {
                let pool = sqlx::SqlitePool::connect(&format!("sqlite://{db}")).await.unwrap();
                for q in corrupt {
                    sqlx::query(q).execute(&pool).await.unwrap();
                }
                pool.close().await;
            }
            Backend::Postgres => {
                let pool = sqlx::PgPool::connect(&db).await.unwrap();
                for q in corrupt {
                    sqlx::query(q).execute(&pool).await.unwrap();
                }
                pool.close().await;
            }
        }
        assert_eq!(store.status(None).await.unwrap().states["blocked"], 0);
        // the 2 counts of the good seed, the 3 blocks of the failed seed
        assert_eq!(store.repair_inputs().await.unwrap(), 5);
        let s = store.status(None).await.unwrap();
        assert_eq!((s.states["pending"], s.states["running"], s.states["blocked"]), (2, 1, 3), "{:?}", s.states);
        assert_eq!(store.complete("w", good.lease(), &done("k.h5")).await.unwrap(), Ack::Applied);
        let next = store.claim("w", &[JobKind::Aqs, JobKind::Step], 10, TTL).await.unwrap();
        assert_eq!(next.len(), 2, "the good seed's AQS and step run");
        assert_eq!(store.repair_inputs().await.unwrap(), 0, "idempotent");
        store.close().await;
        if b == Backend::Sqlite {
            let pool = sqlx::SqlitePool::connect(&format!("sqlite://{db}")).await.unwrap();
            sqlx::query("UPDATE jobs SET state = 'pending', error_kind = NULL WHERE state = 'blocked'")
                .execute(&pool)
                .await
                .unwrap();
            pool.close().await;
            let o = jamrheo(&db, &dir.path().join("j.data")).arg("resume").output().unwrap();
            let out = String::from_utf8_lossy(&o.stdout);
            assert!(o.status.success() && out.contains("repaired 3 jobs"), "{out}");
        }
    });
}

/// A 303 600-job submission (1 200 seeds × (prepare + 126 packings + 126 AQS)) beside a
/// `work` process with a 6 s lease (heartbeat every 2 s), which works the campaign's first jobs while the rest is
/// being added: in batches, no transaction holds SQLite's lock near the lease time, so the
/// worker loses no thread (no job left running after it exits), no lease (no expiry or
/// reclaim event, no lost-lease line), and no job a crash; it exits 0 on SIGTERM.
#[test]
fn a_300k_job_submission_beside_a_running_worker_costs_it_no_thread_no_lease_no_crash() {
    let dir = tempfile::tempdir().unwrap();
    let file = aqs_campaign(dir.path(), "large", 1200, 126);
    let db = dir.path().join("large.db");
    let data = dir.path().join("large.data");
    let db_s = db.to_str().unwrap().to_string();
    let submit_start = jamrheo::engine::store::now_ms();
    let submitter = jamrheo(&db_s, &data)
        .args(["submit", "--format", "json"])
        .arg(&file)
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    let t0 = std::time::Instant::now();
    while !(db.exists() && block(job_count(&db)) >= 2000) {
        assert!(t0.elapsed() < Duration::from_secs(120), "the first batch never committed");
        std::thread::sleep(Duration::from_millis(20));
    }
    let log = dir.path().join("work.log");
    let mut worker = jamrheo(&db_s, &data)
        .args(["work", "--threads", "2"])
        .env("JAMRHEO_LEASE_TTL", "6")
        .env("JAMRHEO_CHECKPOINT_INTERVAL", "0.5")
        .stdout(std::process::Stdio::null())
        .stderr(std::fs::File::create(&log).unwrap())
        .spawn()
        .unwrap();
    let o = submitter.wait_with_output().unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let submit_end = jamrheo::engine::store::now_ms();
    let report: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(report["jobs"], 303_600);
    assert!(
        worker.try_wait().unwrap().is_none(),
        "the worker is still running: {}",
        std::fs::read_to_string(&log).unwrap()
    );
    // SAFETY: kill(2) with a valid pid and signal.
    unsafe { libc::kill(worker.id() as i32, libc::SIGTERM) };
    let status = worker.wait().unwrap();
    let log = std::fs::read_to_string(&log).unwrap();
    assert!(status.success(), "the worker exits 0 on SIGTERM: {log}");
    // the scope line and the summary line ("0 failed, …, 0 lost leases") start with "work:"
    let events: Vec<&str> = log.lines().filter(|l| !l.starts_with("work: ")).collect();
    for bad in ["locked", "warning", "lost", "requeued", "failed"] {
        assert!(!events.iter().any(|l| l.contains(bad)), "worker log has {bad:?}: {log}");
    }
    let (claimed_during, expired, running, crashes) = block(async {
        let pool =
            sqlx::SqlitePool::connect_with(sqlx::sqlite::SqliteConnectOptions::new().filename(&db)).await.unwrap();
        let claimed: i64 =
            sqlx::query_scalar("SELECT count(*) FROM job_events WHERE event = 'claimed' AND at BETWEEN $1 AND $2")
                .bind(submit_start)
                .bind(submit_end)
                .fetch_one(&pool)
                .await
                .unwrap();
        let expired: i64 =
            sqlx::query_scalar("SELECT count(*) FROM job_events WHERE event IN ('expired', 'reclaimed')")
                .fetch_one(&pool)
                .await
                .unwrap();
        let running: i64 =
            sqlx::query_scalar("SELECT count(*) FROM jobs WHERE state = 'running'").fetch_one(&pool).await.unwrap();
        let crashes: i64 =
            sqlx::query_scalar("SELECT coalesce(max(crashes), 0) FROM jobs").fetch_one(&pool).await.unwrap();
        (claimed, expired, running, crashes)
    });
    eprintln!("the worker claimed {claimed_during} jobs during the {} ms submission", submit_end - submit_start);
    assert!(claimed_during > 2, "the worker worked beside the submission");
    assert_eq!((expired, running, crashes), (0, 0, 0), "no lease lost, no job orphaned, no crash charged");
}
