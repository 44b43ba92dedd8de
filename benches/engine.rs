//! Engine benchmarks, a plain bench binary:
//! - submitting a ≈100 000-job grid (expansion + one transaction) — target < 5 s;
//! - claim + complete overhead per job (store round trips, no kernel) — target < 2 ms;
//! - `status` on 10⁶ jobs — target < 1 s;
//! - with `JAMRHEO_BENCH_PG=postgres://…` (an empty database): submit and claim + complete on
//!   PostgreSQL, and both backends with 4 concurrent claimers (separate connections).
//!
//! `cargo bench --bench engine` runs the full sizes and prints the figures; without `--bench`
//! (as under `cargo test --all-targets`) it runs small sizes once as a smoke test.

use jamrheo::engine::campaign;
use jamrheo::engine::graph::{self, JobKind};
use jamrheo::engine::store::sqlite::SqliteStore;
use jamrheo::engine::store::{open_store, Ack, Completion, JobStore, Operations, Store};
use std::path::Path;
use std::time::{Duration, Instant};

fn main() {
    let full = std::env::args().any(|a| a == "--bench");
    let rt = tokio::runtime::Builder::new_multi_thread().worker_threads(2).enable_all().build().unwrap();
    let dir = tempfile::tempdir().unwrap();
    rt.block_on(async {
        // 1. submit: seeds × (prepare + 126 packings + 126 aqs)
        let seeds = if full { 400 } else { 4 };
        let text = format!(
            "version = 1\nname = \"bench\"\nn = 32\nseeds = {{ count = {seeds}, base = 0 }}\n\
             [aqs]\ndphi = {{ from = 1e-6, to = 1e-1, per_decade = 25 }}\n"
        );
        let c = campaign::parse(&text, Path::new("bench.toml")).unwrap();
        let db = dir.path().join("submit.db");
        let store = Store::new(SqliteStore::open(&db).await.unwrap());
        let t0 = Instant::now();
        let jobs = graph::expand(&c);
        let t_expand = t0.elapsed();
        let r = store.submit(&c, &jobs).await.unwrap();
        let t_submit = t0.elapsed();
        println!(
            "submit: {} jobs in {:.3} s (expansion {:.3} s, database {:.3} s) — target < 5 s",
            r.new_jobs,
            t_submit.as_secs_f64(),
            t_expand.as_secs_f64(),
            (t_submit - t_expand).as_secs_f64()
        );
        let t1 = Instant::now();
        let again = store.submit(&c, &jobs).await.unwrap();
        println!("resubmit: {} new jobs in {:.3} s", again.new_jobs, t1.elapsed().as_secs_f64());

        // 2. claim + complete, one job at a time, as a worker does
        let n = if full { 5000 } else { 50 };
        let done = Completion {
            scalars: vec![("phi_j".into(), 0.84), ("minimisations".into(), 1000.0)],
            result_path: "ab/abc.h5".into(),
            provenance: "{\"bench\": true}".into(),
            wall_seconds: 1.0,
        };
        let per = claim_complete(&store, "bench", n, &done).await / n as f64;
        println!("claim + complete: {:.3} ms per job over {n} jobs (database of {} jobs) — target < 2 ms", per * 1e3, r.jobs);
        store.close().await;

        // 3. status on 10⁶ jobs (rows generated in SQL; states spread over all seven)
        let rows: i64 = if full { 1_000_000 } else { 10_000 };
        let db = dir.path().join("status.db");
        let store = SqliteStore::open(&db).await.unwrap();
        let pool = sqlx::SqlitePool::connect_with(sqlx::sqlite::SqliteConnectOptions::new().filename(&db)).await.unwrap();
        let t3 = Instant::now();
        sqlx::query(
            "WITH RECURSIVE k(i) AS (SELECT 1 UNION ALL SELECT i + 1 FROM k WHERE i < ?1) \
             INSERT INTO jobs (key, kind, seed, dphi, parameters, state, wall_seconds, created_at, finished_at) \
             SELECT printf('%064d', i), \
                    CASE i % 4 WHEN 0 THEN 'prepare' WHEN 1 THEN 'packing' WHEN 2 THEN 'aqs' ELSE 'step' END, \
                    i % 50, 1e-3, '{}', \
                    CASE WHEN i % 10 < 5 THEN 'succeeded' WHEN i % 10 < 8 THEN 'pending' WHEN i % 10 = 8 THEN 'running' \
                         WHEN i % 100 = 9 THEN 'failed' ELSE 'blocked' END, \
                    (i % 97) * 0.5, 0, CASE WHEN i % 10 < 5 THEN strftime('%s', 'now') * 1000 - i ELSE NULL END \
             FROM k",
        )
        .bind(rows)
        .execute(&pool)
        .await
        .unwrap();
        sqlx::query("UPDATE jobs SET error_kind = 'kernel', error_message = 'FIRE did not converge' WHERE state = 'failed'")
            .execute(&pool)
            .await
            .unwrap();
        sqlx::query("ANALYZE").execute(&pool).await.unwrap();
        pool.close().await;
        println!("(status database: {rows} rows written in {:.1} s)", t3.elapsed().as_secs_f64());
        let mut best = f64::INFINITY;
        for _ in 0..3 {
            let t = Instant::now();
            let s = store.status(None).await.unwrap();
            best = best.min(t.elapsed().as_secs_f64());
            assert_eq!(s.states.values().sum::<i64>(), rows);
        }
        println!("status: {:.3} s on {rows} jobs (best of 3) — target < 1 s", best);
        store.close().await;

        // 4. PostgreSQL beside SQLite, one client and 4 concurrent claimers
        let Ok(pg) = std::env::var("JAMRHEO_BENCH_PG") else { return };
        let sqlite_db = dir.path().join("concurrent.db").display().to_string();
        for (name, url) in [("SQLite", sqlite_db.as_str()), ("PostgreSQL", pg.as_str())] {
            let store = open_store(url).await.unwrap();
            let t0 = Instant::now();
            let r = store.submit(&c, &jobs).await.unwrap();
            println!("{name}: submit {} jobs in {:.3} s", r.new_jobs, t0.elapsed().as_secs_f64());
            let t1 = Instant::now();
            let again = store.submit(&c, &jobs).await.unwrap();
            println!("{name}: resubmit: {} new jobs in {:.3} s", again.new_jobs, t1.elapsed().as_secs_f64());
            let per = claim_complete(&store, "one", n, &done).await / n as f64;
            println!("{name}: claim + complete, 1 client: {:.3} ms per job over {n} jobs", per * 1e3);
            let t1 = Instant::now();
            let mut tasks = Vec::new();
            for w in 0..4 {
                let (url, done) = (url.to_string(), done.clone());
                tasks.push(tokio::spawn(async move {
                    let s = open_store(&url).await.unwrap();
                    claim_complete(&s, &format!("w{w}"), n / 4, &done).await;
                    s.close().await;
                }));
            }
            for t in tasks {
                t.await.unwrap();
            }
            let rate = n as f64 / t1.elapsed().as_secs_f64();
            println!("{name}: claim + complete, 4 concurrent clients: {rate:.0} jobs/s in all");
            store.close().await;
        }
    });
}

/// Claims and completes `n` jobs one at a time, as a worker does; returns the seconds.
async fn claim_complete(store: &Store, worker: &str, n: usize, done: &Completion) -> f64 {
    let kinds = [JobKind::Prepare, JobKind::Packing, JobKind::Aqs];
    let t = Instant::now();
    for _ in 0..n {
        let j = store.claim(worker, &kinds, 1, Duration::from_secs(30)).await.unwrap().remove(0);
        assert_eq!(store.complete(worker, j.lease(), done).await.unwrap(), Ack::Applied);
    }
    t.elapsed().as_secs_f64()
}
