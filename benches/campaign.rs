//! A whole small campaign through the engine, a plain bench binary
//! that drives the real `jamrheo` binary on real SQLite and HDF5 files:
//!
//! 1. set-up (not timed): `jamrheo run` of a campaign that prepares 8 samples (N = 128) and
//!    their packings;
//! 2. timed, on two copies of that database: `jamrheo work --threads 1` and `--threads 2` on a
//!    second campaign of 176 independent jobs over the same packings (128 step strains, 48
//!    oscillatory shears, a fraction of a second each, all ready at once);
//! 3. prints jobs per minute for 1 and 2 threads, the ratio (target ≥ 1.8) and the engine
//!    overhead `1 − Σ job wall time / (threads × wall time)` (target ≤ 1 %): everything a
//!    thread spends outside its jobs — claims, heartbeats, the database, process start.
//!
//! `cargo bench --bench campaign`; without `--bench` (under `cargo test --all-targets`) it
//! only checks that the campaign files parse.

use std::path::Path;
use std::process::Command;
use std::time::Instant;

const BIN: &str = env!("CARGO_BIN_EXE_jamrheo");

const SETUP: &str = r#"version = 1
name = "bench-setup"
n = 128
seeds = { count = 8, base = 1 }
[aqs]
dphi = [1e-2]
gamma_max = 1e-6
"#;

const TIMED: &str = r#"version = 1
name = "bench-timed"
n = 128
seeds = { count = 8, base = 1 }
[step]
dphi = [1e-2]
gamma = { from = 1e-6, to = 1e-1, per_decade = 3 }
t_max = 2e3
[oscillatory]
dphi = [1e-2]
omega = [1.0]
gamma = { from = 1e-6, to = 1e-1, per_decade = 1 }
max_cycles = 20
"#;

fn jamrheo(dir: &Path, args: &[&str]) -> std::process::Output {
    let o = Command::new(BIN)
        .current_dir(dir)
        .env("JAMRHEO_DB", dir.join("bench.db"))
        .args(args)
        .output()
        .expect("jamrheo runs");
    assert!(o.status.success(), "jamrheo {args:?}: {}", String::from_utf8_lossy(&o.stderr));
    o
}

/// Σ wall_seconds of the succeeded jobs of `campaign` (from `jamrheo status --format json`).
fn job_seconds(dir: &Path, campaign: &str) -> (f64, i64) {
    let o = jamrheo(dir, &["status", "--campaign", campaign, "--format", "json"]);
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).expect("status JSON");
    let mut total = 0.0;
    let mut n = 0;
    for (kind, states) in v["kinds"].as_object().expect("kinds") {
        let k = states["succeeded"].as_i64().unwrap_or(0);
        total += v["mean_job_seconds"][kind].as_f64().unwrap_or(0.0) * k as f64;
        n += k;
    }
    (total, n)
}

fn main() {
    let full = std::env::args().any(|a| a == "--bench");
    let dir = tempfile::tempdir().unwrap();
    let (setup, timed) = (dir.path().join("setup.toml"), dir.path().join("timed.toml"));
    std::fs::write(&setup, SETUP).unwrap();
    std::fs::write(&timed, TIMED).unwrap();
    let base = dir.path().join("base");
    std::fs::create_dir(&base).unwrap();
    if !full {
        jamrheo(&base, &["submit", timed.to_str().unwrap()]);
        println!("campaign bench: files parse (run `cargo bench --bench campaign` to time it)");
        return;
    }
    jamrheo(&base, &["run", setup.to_str().unwrap(), "--threads", "2"]);
    jamrheo(&base, &["submit", timed.to_str().unwrap()]);
    let mut rates = Vec::new();
    for threads in [1, 2] {
        let run = dir.path().join(format!("threads{threads}"));
        let status = Command::new("cp").args(["-r", base.to_str().unwrap(), run.to_str().unwrap()]).status().unwrap();
        assert!(status.success());
        // the set-up's jobs (shared by both campaigns) are already done: count only new work
        let (busy0, jobs0) = job_seconds(&run, "bench-timed");
        let t0 = Instant::now();
        jamrheo(&run, &["work", "--threads", &threads.to_string()]);
        let wall = t0.elapsed().as_secs_f64();
        let (busy1, jobs1) = job_seconds(&run, "bench-timed");
        let (busy, jobs) = (busy1 - busy0, jobs1 - jobs0);
        let overhead = 1.0 - busy / (threads as f64 * wall);
        let per_minute = jobs as f64 / wall * 60.0;
        // the fixed cost of a worker process: start, migrations check, an empty queue
        let t1 = Instant::now();
        jamrheo(&run, &["work", "--threads", &threads.to_string()]);
        let start_up = t1.elapsed().as_secs_f64();
        println!(
            "campaign, {threads} thread(s): {jobs} jobs in {wall:.2} s = {per_minute:.1} jobs/min; Σ job time {busy:.2} s; engine overhead {:.2} % (target ≤ 1 %), of which process start-up {:.2} % ({:.0} ms)",
            100.0 * overhead,
            100.0 * start_up / wall,
            1e3 * start_up
        );
        rates.push(per_minute);
    }
    println!("campaign throughput 2 threads / 1 thread: {:.2} (target ≥ 1.8)", rates[1] / rates[0]);
}
