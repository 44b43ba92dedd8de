//! The engine's promises with real processes and a real SQLite file: a worker killed with
//! SIGKILL at random moments, again and again, loses and double-counts nothing, and the
//! results are bitwise identical to an uninterrupted run; two `work` processes on one
//! database never claim the same job; a corrupted checkpoint is detected and the job still
//! completes correctly; SIGTERM checkpoints, releases and exits 0. The store tests run on
//! both backends (an SQLite file, and a real PostgreSQL server with `--data`).

mod common;

use common::engine::*;
use common::postgres::Backend;
use std::path::{Path, PathBuf};
use std::process::Stdio;
use std::time::{Duration, Instant};

/// A small PRNG (xorshift64*) seeded from the clock; the seed is printed for reruns.
struct Rng(u64);
impl Rng {
    fn new() -> Self {
        let seed = std::env::var("JAMRHEO_TEST_SEED").ok().and_then(|s| s.parse().ok()).unwrap_or_else(|| {
            std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).unwrap().as_nanos() as u64 | 1
        });
        eprintln!("kill schedule seed (JAMRHEO_TEST_SEED) = {seed}");
        Rng(seed)
    }
    fn uniform(&mut self, lo: f64, hi: f64) -> f64 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        let u = (self.0.wrapping_mul(0x2545_F491_4F6C_DD1D) >> 11) as f64 / (1u64 << 53) as f64;
        lo + (hi - lo) * u
    }
}

both_backends!(
    kill_9_at_random_moments_loses_and_double_counts_nothing_and_is_bitwise_identical,
    two_work_processes_never_claim_the_same_job,
    sigterm_checkpoints_releases_and_exits_0,
);

fn kill_9_at_random_moments_loses_and_double_counts_nothing_and_is_bitwise_identical(b: Backend) {
    let dir = tempfile::tempdir().unwrap();
    let want = reference(dir.path(), "tiny.toml");
    let db = Db::new(b, dir.path(), "killed");
    submit(&db, "tiny.toml");
    let mut rng = Rng::new();
    let mut kills = 0;
    let t0 = Instant::now();
    while kills < 12 && t0.elapsed() < Duration::from_secs(60) {
        let mut child = spawn_work(&db, "2", &dir.path().join(format!("work{kills}.log")));
        std::thread::sleep(Duration::from_secs_f64(rng.uniform(0.2, 1.2)));
        if child.try_wait().unwrap().is_some() {
            break; // finished before this kill
        }
        child.kill().unwrap(); // SIGKILL
        child.wait().unwrap();
        kills += 1;
    }
    eprintln!("killed the worker {kills} times");
    assert!(kills >= 3, "the campaign must outlive several kills");
    work_to_end(&db, "2");
    let got = outcome(&db);
    assert_eq!(got.states, want.states, "every job succeeded");
    assert_eq!(got.scalars, want.scalars, "scalars bitwise identical, each once");
    assert_eq!(got.files, want.files, "result files bitwise identical");
    for (key, ev) in events(&db) {
        let succeeded = ev.iter().filter(|(e, _)| e == "succeeded").count();
        assert_eq!(succeeded, 1, "job {key} succeeded exactly once: {ev:?}");
    }
    let leftovers: Vec<_> = walk(&db.data).into_iter().filter(|p| p.to_string_lossy().contains("checkpoint")).collect();
    assert!(leftovers.is_empty(), "checkpoints removed after success: {leftovers:?}");
}

fn walk(dir: &Path) -> Vec<PathBuf> {
    let mut out = Vec::new();
    if let Ok(rd) = std::fs::read_dir(dir) {
        for e in rd {
            let p = e.unwrap().path();
            if p.is_dir() {
                out.extend(walk(&p));
            } else {
                out.push(p);
            }
        }
    }
    out
}

fn two_work_processes_never_claim_the_same_job(b: Backend) {
    let dir = tempfile::tempdir().unwrap();
    let db = Db::new(b, dir.path(), "shared");
    submit(&db, "tiny.toml");
    let mut a = spawn_work(&db, "1", &dir.path().join("a.log"));
    let mut b = spawn_work(&db, "1", &dir.path().join("b.log"));
    assert!(a.wait().unwrap().success());
    assert!(b.wait().unwrap().success());
    let o = outcome(&db);
    assert!(o.states.values().all(|s| s == "succeeded"), "{:?}", o.states);
    let mut workers = std::collections::HashSet::new();
    for (key, ev) in events(&db) {
        let claims: Vec<_> = ev.iter().filter(|(e, _)| e == "claimed").collect();
        assert_eq!(claims.len(), 1, "job {key} claimed once: {ev:?}");
        workers.insert(claims[0].1.clone());
        assert_eq!(ev.iter().filter(|(e, _)| e == "succeeded").count(), 1);
    }
    eprintln!("{} distinct workers claimed jobs", workers.len());
}

#[test]
fn a_corrupted_checkpoint_is_detected_and_the_job_completes_correctly() {
    let dir = tempfile::tempdir().unwrap();
    let want = reference(dir.path(), "single.toml");
    let db = Db::new(Backend::Sqlite, dir.path(), "corrupt");
    submit(&db, "single.toml");
    let data = db.data.clone();
    let mut child =
        cmd(&db, &["work", "--threads", "1", "--checkpoint-interval", "0"]).stderr(Stdio::null()).spawn().unwrap();
    let t0 = Instant::now();
    let checkpoint = loop {
        if let Some(p) = walk(&data).into_iter().find(|p| p.to_string_lossy().ends_with(".checkpoint.h5")) {
            std::thread::sleep(Duration::from_millis(200));
            break p;
        }
        assert!(t0.elapsed() < Duration::from_secs(60), "no checkpoint appeared");
        std::thread::sleep(Duration::from_millis(10));
    };
    child.kill().unwrap();
    child.wait().unwrap();
    // tamper with the state but keep the recorded checksum, identity and key
    {
        let f = hdf5::File::open(&checkpoint).unwrap();
        let read = |n: &str| f.dataset(n).unwrap().read_raw::<u8>().unwrap();
        let (mut state, identity, checksum, key) = (read("state"), read("identity"), read("checksum"), read("job_key"));
        drop(f);
        let i = state.iter().position(|b| b.is_ascii_digit() && *b != b'9').unwrap();
        state[i] += 1;
        let g = hdf5::File::create(&checkpoint).unwrap();
        g.new_attr::<i64>().create("format_version").unwrap().write_scalar(&2i64).unwrap();
        for (n, v) in [("state", &state), ("identity", &identity), ("checksum", &checksum), ("job_key", &key)] {
            g.new_dataset_builder().with_data(&v[..]).create(n).unwrap();
        }
    }
    let log = work_to_end(&db, "1");
    assert!(log.contains("discarding corrupt checkpoint"), "detected and logged:\n{log}");
    assert!(log.contains("SHA-256"), "{log}");
    let got = outcome(&db);
    assert_eq!(got, want, "the job restarted from scratch and its results are exact");
}

fn sigterm_checkpoints_releases_and_exits_0(b: Backend) {
    let dir = tempfile::tempdir().unwrap();
    let db = Db::new(b, dir.path(), "term");
    submit(&db, "tiny.toml");
    let mut child = cmd(&db, &["work", "--threads", "1"]).stderr(Stdio::piped()).spawn().unwrap();
    std::thread::sleep(Duration::from_millis(1500));
    // SAFETY: signalling our own child process
    unsafe { libc::kill(child.id() as i32, libc::SIGTERM) };
    let status = child.wait().unwrap();
    assert!(status.success(), "exit 0 after SIGTERM: {status:?}");
    let o = cmd(&db, &["status", "--format", "json"]).output().unwrap();
    let s: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(s["states"]["running"], 0, "leases released");
    assert_eq!(s["states"]["failed"], 0, "not a failure");
    let ev = events(&db);
    assert!(ev.values().flatten().any(|(e, _)| e == "released"), "{ev:?}");
    work_to_end(&db, "1");
}
