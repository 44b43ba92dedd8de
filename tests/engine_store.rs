//! The job store through its interface, on both backends (a real SQLite file and a real
//! PostgreSQL server, tests/common/postgres.rs): claims under concurrency, leases, blocking of
//! dependants, retry and cancel; migrations from the first SQLite schema.

mod common;

use jamrheo::engine::campaign;
use jamrheo::engine::graph::{self, JobKind};
use jamrheo::engine::store::sqlite::{SqliteStore, MIGRATOR};
use common::postgres::Backend;
use jamrheo::engine::store::{open_store, Ack, Completion, Failure, JobStore, Store};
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
    failed_inputs_block_dependants_with_the_cause_and_retry_unblocks_them,
    leases_expire_and_a_stale_owner_cannot_acknowledge,
    concurrent_claimers_on_separate_connections_never_share_a_job,
);

fn done(path: &str) -> Completion {
    Completion { scalars: vec![("x".into(), 1.5)], result_path: path.into(), provenance: "{}".into(), wall_seconds: 0.1 }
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
        .fetch_one(&sqlx::SqlitePool::connect_with(sqlx::sqlite::SqliteConnectOptions::new().filename(&db)).await.unwrap())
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
    let f = Failure { kind: "kernel".into(), message: "FIRE did not converge".into(), retryable: false, wall_seconds: 1.0 };
    assert_eq!(store.fail("w1", claimed[1].lease(), &f, 3).await.unwrap(), Ack::Applied);
    let s = store.status(None).await.unwrap();
    assert_eq!((s.states["failed"], s.states["blocked"]), (1, 3), "packing, aqs, step of that seed");
    let blocked: Vec<_> = s.failures.iter().filter(|g| g.state == "blocked").collect();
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
                    if s.remaining(&kinds).await.unwrap() == 0 {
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
    assert_eq!(store.events().await.unwrap().iter().filter(|e| e.1 == "claimed").count(), jobs.len());
    store.close().await;
    });
}
