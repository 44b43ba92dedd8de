//! Scale-out (docs/CLUSTER.md): the Slurm job-array script and `slurm submit` with a stub
//! `sbatch`, the signal trap of the script running a real worker against a real PostgreSQL
//! store, `work --stop-claiming-after`, and shard split/merge on both backends with results
//! bitwise identical to a local run. The end-to-end run on a real Slurm is opt-in:
//! tests/slurm/e2e.sh (see docs/CLUSTER.md).

mod common;

use common::engine::*;
use common::postgres::Backend;
use jamrheo::engine::store::open_store;
use std::os::unix::fs::PermissionsExt;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

/// A campaign of 400 seeds × (prepare + 126 packings + 126 aqs) = 101 200 jobs.
fn big_campaign(dir: &Path) -> PathBuf {
    let p = dir.join("big.toml");
    std::fs::write(
        &p,
        "version = 1\nname = \"big\"\nn = 32\nseeds = { count = 400, base = 0 }\n\
         [aqs]\ndphi = { from = 1e-6, to = 1e-1, per_decade = 25 }\n",
    )
    .unwrap();
    p
}

/// A stub `sbatch`: checks the script with `bash -n` and the array against MaxArraySize (as
/// Slurm does), logs its arguments, prints a job id (`--parsable`).
fn stub_sbatch(dir: &Path, max_array_size: usize) -> PathBuf {
    let bin = dir.join("stub-bin");
    std::fs::create_dir_all(&bin).unwrap();
    let script = format!(
        r#"#!/bin/bash
log={log}
array=""; file=""
for a in "$@"; do case "$a" in --array=*) array="${{a#--array=}}";; --parsable) ;; *) file="$a";; esac; done
bash -n "$file" || {{ echo "sbatch: error: script is not valid bash" >&2; exit 1; }}
range="${{array%%%*}}"; last="${{range##*-}}"
if [ "$last" -ge {max_array_size} ]; then echo "sbatch: error: Invalid job array specification" >&2; exit 1; fi
n=$(( $(wc -l < "$log" 2>/dev/null || echo 0) + 1000 ))
echo "$array $file" >> "$log"
echo "$n;cluster"
"#,
        log = dir.join("sbatch.log").display()
    );
    let p = bin.join("sbatch");
    std::fs::write(&p, script).unwrap();
    std::fs::set_permissions(&p, std::fs::Permissions::from_mode(0o755)).unwrap();
    bin
}

fn with_path(c: &mut Command, bin: &Path) {
    c.env("PATH", format!("{}:{}", bin.display(), std::env::var("PATH").unwrap_or_default()));
}

/// The first argument of an `#SBATCH` line as sbatch reads it: `'…'` and `"…"` group, a
/// backslash escapes the next character, an unquoted `#` or blank ends it.
fn sbatch_argument(line: &str) -> String {
    let (mut out, mut quote, mut escape) = (String::new(), None, false);
    for c in line.chars() {
        if escape {
            out.push(c);
            escape = false;
        } else if c == '\\' {
            escape = true;
        } else if let Some(q) = quote {
            if c == q {
                quote = None;
            } else {
                out.push(c);
            }
        } else if c == '"' || c == '\'' {
            quote = Some(c);
        } else if c == '#' || c.is_whitespace() {
            break;
        } else {
            out.push(c);
        }
    }
    out
}

/// The values of `#SBATCH --KEY=…` lines, as sbatch reads them.
fn sbatch_lines(script: &str, key: &str) -> Vec<String> {
    script.lines().filter_map(|l| l.strip_prefix(&format!("#SBATCH --{key}="))).map(sbatch_argument).collect()
}

#[test]
fn the_script_of_a_100k_job_campaign_is_valid_bash_respects_max_array_size_and_submits() {
    let dir = tempfile::tempdir().unwrap();
    let file = big_campaign(dir.path());
    let db = Db::new(Backend::Postgres, dir.path(), "big");
    let script = dir.path().join("big.sbatch");
    let args = |verb: &str| -> Vec<String> {
        [
            "slurm",
            verb,
            file.to_str().unwrap(),
            "--tasks",
            "2500",
            "--cpus-per-task",
            "8",
            "--time",
            "1-12:00:00",
            "--partition",
            "compute",
            "--account",
            "phys-42",
            "--max-array-size",
            "1001",
            "--throttle",
            "100",
            "--out",
            script.to_str().unwrap(),
        ]
        .iter()
        .map(|s| s.to_string())
        .collect()
    };
    let render: Vec<String> = args("render");
    let o = cmd(&db, &render.iter().map(String::as_str).collect::<Vec<_>>()).output().unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(String::from_utf8_lossy(&o.stdout).contains("101200 jobs"), "{}", String::from_utf8_lossy(&o.stdout));
    let text = std::fs::read_to_string(&script).unwrap();
    let check = Command::new("bash").arg("-n").arg(&script).output().unwrap();
    assert!(check.status.success(), "bash -n: {}", String::from_utf8_lossy(&check.stderr));
    assert_eq!(sbatch_lines(&text, "array"), ["0-1000%100"]);
    assert_eq!(sbatch_lines(&text, "signal"), ["B:USR1@300"]);
    assert_eq!(sbatch_lines(&text, "cpus-per-task"), ["8"]);
    assert_eq!(sbatch_lines(&text, "time"), ["1-12:00:00"]);
    assert_eq!(sbatch_lines(&text, "partition"), ["compute"]);
    assert_eq!(sbatch_lines(&text, "account"), ["phys-42"]);
    assert!(text.contains("trap 'stop_worker USR1' USR1") && text.contains("trap 'stop_worker TERM' TERM"));
    assert!(text.contains("THREADS=\"${SLURM_CPUS_PER_TASK:-1}\""));
    assert!(text.contains("CLAIM_SECONDS=$(( WALLTIME - MARGIN ))") && text.contains("WALLTIME=129600\nMARGIN=600\n"));
    assert!(
        text.contains("CAMPAIGN=big\n") && text.contains("--campaign=\"$CAMPAIGN\" &"),
        "tasks work this campaign only"
    );
    // submit: 101 200 jobs into PostgreSQL, three arrays through the stub, ids recorded
    let bin = stub_sbatch(dir.path(), 1001);
    let t0 = Instant::now();
    let mut c = cmd(&db, &args("submit").iter().map(String::as_str).collect::<Vec<_>>());
    with_path(&mut c, &bin);
    let o = c.output().unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    eprintln!("slurm submit of 101 200 jobs to PostgreSQL: {:.1} s", t0.elapsed().as_secs_f64());
    let log = std::fs::read_to_string(dir.path().join("sbatch.log")).unwrap();
    let arrays: Vec<&str> = log.lines().map(|l| l.split(' ').next().unwrap()).collect();
    assert_eq!(arrays, ["0-1000%100", "0-1000%100", "0-497%100"], "2500 tasks under MaxArraySize 1001");
    block(async {
        let s = open_store(&db.url).await.unwrap();
        let ids: Vec<(String, String)> =
            s.slurm_jobs("big").await.unwrap().into_iter().map(|j| (j.slurm_job_id, j.array_spec)).collect();
        assert_eq!(
            ids,
            [
                ("1000".into(), "0-1000%100".into()),
                ("1001".into(), "0-1000%100".into()),
                ("1002".into(), "0-497%100".into())
            ]
        );
        assert_eq!(s.status(Some("big")).await.unwrap().states["pending"], 101_200);
        s.close().await;
    });
    // an array over MaxArraySize is refused by the stub (as by Slurm), so the split matters
    let mut c = cmd(
        &db,
        &[
            "slurm",
            "submit",
            file.to_str().unwrap(),
            "--tasks",
            "2000",
            "--max-array-size",
            "5000",
            "--out",
            script.to_str().unwrap(),
        ],
    );
    with_path(&mut c, &stub_sbatch(&dir.path().join("strict"), 1001));
    let o = c.output().unwrap();
    assert!(!o.status.success());
    assert!(
        String::from_utf8_lossy(&o.stderr).contains("Invalid job array specification"),
        "{}",
        String::from_utf8_lossy(&o.stderr)
    );
}

#[test]
fn bad_slurm_flags_get_one_line_errors_and_write_nothing() {
    let dir = tempfile::tempdir().unwrap();
    let db = Db { url: "postgres://nobody@127.0.0.1:1/none".into(), data: dir.path().join("data") };
    let script = dir.path().join("x.sbatch");
    let tiny = campaign("tiny.toml");
    for (flags, want) in [
        (vec!["--tasks", "0"], "--tasks = 0 is out of range (allowed: 1 … 1000000)"),
        (vec!["--cpus-per-task", "2000"], "--cpus-per-task = 2000 is out of range (allowed: 1 … 1024)"),
        (vec!["--time", "1:99:00"], "--time = \"1:99:00\" is malformed"),
        (vec!["--time", "00:05:00"], "--time = 00:05:00 is out of range (allowed: ≥ --margin + 60 s = 00:11:00)"),
        (vec!["--margin", "10"], "--margin = 10 is out of range (allowed: 300 … 86400)"),
        (vec!["--partition", "a;rm -rf /"], "--partition = \"a;rm -rf /\" is malformed"),
    ] {
        let mut args = vec!["slurm", "render", tiny.to_str().unwrap(), "--out", script.to_str().unwrap()];
        args.extend(flags);
        let o = cmd(&db, &args).output().unwrap();
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(1), "{err}");
        assert_eq!(err.lines().count(), 1, "{err}");
        assert!(err.contains(want), "{err} does not contain {want}");
        assert!(!script.exists(), "nothing written");
    }
    let sqlite = Db { url: dir.path().join("j.db").display().to_string(), data: dir.path().join("j.data") };
    let o =
        cmd(&sqlite, &["slurm", "render", tiny.to_str().unwrap(), "--out", script.to_str().unwrap()]).output().unwrap();
    assert!(String::from_utf8_lossy(&o.stderr).contains("needs a postgres:// database"));
    assert!(!script.exists());
    // no sbatch on PATH: submit refuses before touching the store
    let mut c = cmd(&db, &["slurm", "submit", tiny.to_str().unwrap(), "--out", script.to_str().unwrap()]);
    c.env("PATH", "/nonexistent");
    let o = c.output().unwrap();
    assert!(
        String::from_utf8_lossy(&o.stderr).contains("sbatch not found on PATH"),
        "{}",
        String::from_utf8_lossy(&o.stderr)
    );
}

#[test]
fn slurm_render_refuses_a_url_with_a_password_and_writes_a_private_script() {
    let dir = tempfile::tempdir().unwrap();
    let script = dir.path().join("x.sbatch");
    let tiny = campaign("tiny.toml");
    for url in [
        "postgres://alice:p@ssw0rd@127.0.0.1:1/none",
        "postgres://alice@127.0.0.1:1/none?sslmode=disable&password=ssw0rd",
        "postgres://alice@127.0.0.1:1/none?pass%77ord=ssw0rd",
    ] {
        let db = Db { url: url.into(), data: dir.path().join("data") };
        let o =
            cmd(&db, &["slurm", "render", tiny.to_str().unwrap(), "--out", script.to_str().unwrap()]).output().unwrap();
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(1), "{err}");
        assert_eq!(err.lines().count(), 1, "{err}");
        assert!(err.contains("holds a password") && err.contains("~/.pgpass") && err.contains("PGPASSFILE"), "{err}");
        assert!(!err.contains("ssw0rd"), "the password is never printed: {err}");
        assert!(!script.exists(), "nothing written");
    }
    // without a password: the script is the owner's alone (0700) and holds no secret
    let logs = dir.path().join("logs dir/it's \"q\" #1 50%");
    let db = Db { url: "postgres://alice@127.0.0.1:1/none".into(), data: dir.path().join("data") };
    let o = cmd(
        &db,
        &[
            "slurm",
            "render",
            tiny.to_str().unwrap(),
            "--out",
            script.to_str().unwrap(),
            "--log-dir",
            logs.to_str().unwrap(),
        ],
    )
    .output()
    .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let mode = std::fs::metadata(&script).unwrap().permissions().mode() & 0o777;
    assert_eq!(mode, 0o700, "script mode {mode:o}");
    let text = std::fs::read_to_string(&script).unwrap();
    let check = Command::new("bash").arg("-n").arg(&script).output().unwrap();
    assert!(check.status.success(), "bash -n: {}", String::from_utf8_lossy(&check.stderr));
    // every #SBATCH value is quoted, and the log directory reads back whole (`%` doubled for
    // Slurm's filename pattern)
    for l in text.lines().filter(|l| l.starts_with("#SBATCH --")) {
        let value = l.split_once('=').unwrap().1;
        assert!(value.starts_with('"') && value.ends_with('"'), "unquoted: {l}");
    }
    let want = format!("{}/%x-%A_%a.out", logs.display().to_string().replace('%', "%%"));
    assert_eq!(sbatch_lines(&text, "output"), [want]);
    assert_eq!(sbatch_lines(&text, "job-name"), ["jamrheo-tiny"]);
    // a line break in the log directory would end the #SBATCH line: refused
    let o = cmd(
        &db,
        &[
            "slurm",
            "render",
            tiny.to_str().unwrap(),
            "--out",
            dir.path().join("y.sbatch").to_str().unwrap(),
            "--log-dir",
            "/tmp/a\nb",
        ],
    )
    .output()
    .unwrap();
    assert!(
        String::from_utf8_lossy(&o.stderr).contains("--log-dir = \"/tmp/a\\nb\" is malformed"),
        "{}",
        String::from_utf8_lossy(&o.stderr)
    );
}

#[test]
fn usr1_to_the_script_checkpoints_releases_leases_and_the_task_exits_0() {
    let dir = tempfile::tempdir().unwrap();
    let db = Db::new(Backend::Postgres, dir.path(), "trap");
    submit(&db, "tiny.toml");
    let script = dir.path().join("tiny.sbatch");
    let o = cmd(
        &db,
        &[
            "slurm",
            "render",
            campaign("tiny.toml").to_str().unwrap(),
            "--tasks",
            "1",
            "--cpus-per-task",
            "2",
            "--out",
            script.to_str().unwrap(),
        ],
    )
    .output()
    .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let task = |log: &str| {
        // JAMRHEO_DB and JAMRHEO_DATA come from the script only
        let mut c = Command::new("bash");
        c.arg(&script)
            .env("SLURM_CPUS_PER_TASK", "2")
            .env("SLURM_ARRAY_JOB_ID", "77")
            .env("SLURM_ARRAY_TASK_ID", "0")
            .env("JAMRHEO_CHECKPOINT_INTERVAL", "0.05")
            .stdout(std::fs::File::create(dir.path().join(log)).unwrap())
            .stderr(Stdio::null());
        c
    };
    let mut child = task("task1.log").spawn().unwrap();
    // wait until both kernel threads hold a job, then signal like `--signal=B:USR1@300`
    let t0 = Instant::now();
    loop {
        let running = block(async {
            let s = open_store(&db.url).await.unwrap();
            let n = s.status(None).await.unwrap().states["running"];
            s.close().await;
            n
        });
        if running >= 1 || t0.elapsed() > Duration::from_secs(30) {
            break;
        }
        std::thread::sleep(Duration::from_millis(50));
    }
    std::thread::sleep(Duration::from_millis(300));
    // SAFETY: signalling our own child process
    unsafe { libc::kill(child.id() as i32, libc::SIGUSR1) };
    let status = child.wait().unwrap();
    let log = std::fs::read_to_string(dir.path().join("task1.log")).unwrap();
    assert!(status.success(), "the task exits 0 after USR1: {status:?}\n{log}");
    assert!(log.contains("77_0: USR1: checkpointing and releasing leases"), "{log}");
    assert!(log.contains("worker exited with 0"), "{log}");
    block(async {
        let s = open_store(&db.url).await.unwrap();
        let st = s.status(None).await.unwrap();
        assert_eq!((st.states["running"], st.states["failed"]), (0, 0), "leases released, no failure");
        assert!(st.states["pending"] > 0, "work left for the next task");
        assert!(s.events().await.unwrap().iter().any(|e| e.event == "released"));
        s.close().await;
    });
    // the next task finishes the campaign from the checkpoints, bitwise as a local run
    let status = task("task2.log").status().unwrap();
    assert!(status.success());
    let want = reference(dir.path(), "tiny.toml");
    assert_eq!(outcome(&db), want);
}

#[test]
fn stop_claiming_after_claims_nothing_new_once_past() {
    let dir = tempfile::tempdir().unwrap();
    let db = Db::new(Backend::Sqlite, dir.path(), "late");
    submit(&db, "tiny.toml");
    let o = cmd(&db, &["work", "--threads", "1", "--stop-claiming-after", "0"]).output().unwrap();
    assert!(o.status.success());
    let o = cmd(&db, &["status", "--format", "json"]).output().unwrap();
    let s: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!((s["states"]["pending"].as_i64(), s["states"]["succeeded"].as_i64()), (Some(8), Some(0)));
    let o = cmd(&db, &["work", "--stop-claiming-after=-1"]).output().unwrap();
    assert_eq!(o.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&o.stderr)
        .contains("--stop-claiming-after = -1 is out of range (allowed: ≥ 0 seconds)"));
}

both_backends!(split_into_shards_run_them_and_merge_back_twice_bitwise_as_a_local_run);

fn split_into_shards_run_them_and_merge_back_twice_bitwise_as_a_local_run(b: Backend) {
    let dir = tempfile::tempdir().unwrap();
    let want = reference(dir.path(), "tiny.toml");
    let db = Db::new(b, dir.path(), "main");
    submit(&db, "tiny.toml");
    // one job (the first prepare) done in the main store: an input the shards must carry
    let o = cmd(&db, &["work", "--threads", "1", "--stop-claiming-after", "0.5"]).output().unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let shards = dir.path().join("shards");
    let o = cmd(&db, &["shard", "split", "--parts", "3", "--out", shards.to_str().unwrap(), "--format", "json"])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let split: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    let split = split.as_array().unwrap();
    let done_before = 8 - split.iter().map(|s| s["jobs"].as_u64().unwrap()).sum::<u64>();
    assert!(done_before >= 1, "{split:?}");
    assert_eq!(split.len(), 2, "two seeds: two independent pieces, so two shards of three: {split:?}");
    assert!(
        split.iter().map(|s| s["inputs"].as_u64().unwrap()).sum::<u64>() >= 1,
        "succeeded inputs travel: {split:?}"
    );
    // a second split over existing shards is refused
    let o = cmd(&db, &["shard", "split", "--parts", "3", "--out", shards.to_str().unwrap()]).output().unwrap();
    assert!(String::from_utf8_lossy(&o.stderr).contains("exists already"));
    // each shard is an ordinary SQLite database with its data beside it ("node-local")
    let mut paths = Vec::new();
    for s in split {
        let path = PathBuf::from(s["path"].as_str().unwrap());
        let shard = Db { url: path.display().to_string(), data: path.with_extension("data") };
        work_to_end(&shard, "2");
        paths.push(path.display().to_string());
    }
    refuses_doctored_shards(&db, dir.path(), Path::new(&paths[0]));
    let mut merge: Vec<&str> = vec!["shard", "merge", "--format", "json"];
    merge.extend(paths.iter().map(String::as_str));
    let o = cmd(&db, &merge).output().unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let m: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    let merged: u64 = m.as_array().unwrap().iter().map(|x| x["merged"].as_u64().unwrap()).sum();
    assert_eq!(merged, 8 - done_before);
    let first = outcome(&db);
    assert_eq!(first, want, "every job succeeded, scalars and files bitwise as a local run");
    let results_before = block(async {
        let s = open_store(&db.url).await.unwrap();
        let r = (s.jobs().await.unwrap(), s.all_results().await.unwrap(), s.events().await.unwrap().len());
        s.close().await;
        r
    });
    // merging again changes nothing
    let o = cmd(&db, &merge).output().unwrap();
    assert!(o.status.success());
    let m: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert!(m.as_array().unwrap().iter().all(|x| x["merged"] == 0 && x["files"] == 0), "{m}");
    let results_after = block(async {
        let s = open_store(&db.url).await.unwrap();
        let r = (s.jobs().await.unwrap(), s.all_results().await.unwrap(), s.events().await.unwrap().len());
        s.close().await;
        r
    });
    assert_eq!(results_after, results_before);
    assert_eq!(outcome(&db), want);
}

/// A shard from elsewhere cannot write outside the main data directory: copies of a worked
/// shard whose result paths climb out (`..`), are absolute, or whose result files are symbolic
/// links to files outside are refused whole, with one line; nothing is merged or copied.
fn refuses_doctored_shards(db: &Db, dir: &Path, shard: &Path) {
    let jobs_before = block(async {
        let s = open_store(&db.url).await.unwrap();
        let j = s.jobs().await.unwrap();
        s.close().await;
        j
    });
    let outside = dir.join("outside-secret.h5");
    std::fs::write(&outside, b"not a result").unwrap();
    for (tag, rel) in
        [("dotdot", Some("../../escaped.h5")), ("absolute", Some("/tmp/jamrheo-escaped.h5")), ("link", None)]
    {
        let evil = dir.join(format!("evil-{tag}.db"));
        let o = Command::new("cp").arg("-a").arg(shard).arg(&evil).output().unwrap();
        assert!(o.status.success());
        let o = Command::new("cp")
            .arg("-a")
            .arg(shard.with_extension("data"))
            .arg(evil.with_extension("data"))
            .output()
            .unwrap();
        assert!(o.status.success());
        let results: Vec<String> = block(async {
            let pool = sqlx::SqlitePool::connect(&format!("sqlite://{}", evil.display())).await.unwrap();
            let paths: Vec<String> = sqlx::query_scalar(
                "SELECT result_path FROM jobs WHERE state = 'succeeded' AND result_path IS NOT NULL",
            )
            .fetch_all(&pool)
            .await
            .unwrap();
            if let Some(rel) = rel {
                sqlx::query("UPDATE jobs SET result_path = ? WHERE result_path IS NOT NULL")
                    .bind(rel)
                    .execute(&pool)
                    .await
                    .unwrap();
            }
            pool.close().await;
            paths
        });
        assert!(!results.is_empty());
        if rel.is_none() {
            for r in &results {
                let f = evil.with_extension("data").join(r);
                std::fs::remove_file(&f).unwrap();
                std::os::unix::fs::symlink(&outside, &f).unwrap();
            }
        }
        let o = cmd(db, &["shard", "merge", evil.to_str().unwrap()]).output().unwrap();
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(1), "{tag}: {err}");
        assert_eq!(err.lines().count(), 1, "{err}");
        assert!(err.contains("is refused") && err.contains("nothing merged"), "{tag}: {err}");
        assert!(!dir.join("../escaped.h5").exists() && !Path::new("/tmp/jamrheo-escaped.h5").exists());
    }
    let jobs_after = block(async {
        let s = open_store(&db.url).await.unwrap();
        let j = s.jobs().await.unwrap();
        s.close().await;
        j
    });
    assert_eq!(jobs_after, jobs_before, "nothing recorded from a refused shard");
}

fn squeue(job: &str) -> Vec<(String, String)> {
    let o = Command::new("squeue").args(["-h", "-r", "-j", job, "-o", "%i %t"]).output().unwrap();
    String::from_utf8_lossy(&o.stdout)
        .lines()
        .filter_map(|l| l.split_once(' ').map(|(a, b)| (a.to_string(), b.trim().to_string())))
        .collect()
}

/// Opt-in (root, installs and starts Slurm): `JAMRHEO_SLURM_E2E=1 cargo test --test cluster --
/// --ignored real_slurm` (docs/CLUSTER.md). A 16-job campaign runs as a 3-task job array on a
/// real single-node Slurm (tests/slurm/setup.sh) against the PostgreSQL store; one running
/// task is killed with SIGKILL mid-run; every job ends succeeded, bitwise as a local run.
#[test]
#[ignore = "opt-in: needs root and a real Slurm (JAMRHEO_SLURM_E2E=1; docs/CLUSTER.md)"]
fn real_slurm_runs_a_campaign_as_a_job_array_with_a_killed_task() {
    assert_eq!(
        std::env::var("JAMRHEO_SLURM_E2E").as_deref(),
        Ok("1"),
        "set JAMRHEO_SLURM_E2E=1 to run the real-Slurm end-to-end test (it installs and starts slurm-wlm + munge as root)"
    );
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let setup = Command::new("bash").arg(root.join("tests/slurm/setup.sh")).status().unwrap();
    assert!(setup.success(), "tests/slurm/setup.sh failed");
    let dir = tempfile::tempdir().unwrap();
    let text = std::fs::read_to_string(campaign("tiny.toml"))
        .unwrap()
        .replace("seeds = { count = 2, base = 11 }", "seeds = { count = 4, base = 11 }");
    let file = dir.path().join("e2e.toml");
    std::fs::write(&file, text.replace("name = \"tiny\"", "name = \"e2e\"")).unwrap();
    let db = Db::new(Backend::Postgres, dir.path(), "e2e");
    let script = dir.path().join("e2e.sbatch");
    let logs = dir.path().join("logs");
    // sbatch exports this environment to the tasks (short leases: the killed task's job is
    // requeued within seconds)
    let o = cmd(
        &db,
        &[
            "slurm",
            "submit",
            file.to_str().unwrap(),
            "--tasks",
            "3",
            "--cpus-per-task",
            "1",
            "--time",
            "00:20:00",
            "--out",
            script.to_str().unwrap(),
            "--log-dir",
            logs.to_str().unwrap(),
        ],
    )
    .env("JAMRHEO_LEASE_TTL", "3")
    .output()
    .unwrap();
    let out = String::from_utf8_lossy(&o.stdout).into_owned();
    assert!(o.status.success(), "{out}{}", String::from_utf8_lossy(&o.stderr));
    let job = block(async {
        let s = open_store(&db.url).await.unwrap();
        let ids = s.slurm_jobs("e2e").await.unwrap();
        s.close().await;
        assert_eq!(ids.len(), 1, "{ids:?}");
        ids[0].slurm_job_id.clone()
    });
    let status = |db: &Db| {
        let o = cmd(db, &["status", "--format", "json"]).output().unwrap();
        serde_json::from_slice::<serde_json::Value>(&o.stdout).unwrap()
    };
    // kill one array task's worker mid-run: SIGKILL to the process holding a running job (no
    // checkpoint, no release; its task exits 137)
    let t0 = Instant::now();
    let killed = loop {
        let s = status(&db);
        if s["states"]["running"].as_i64().unwrap_or(0) >= 2 && s["states"]["succeeded"].as_i64().unwrap_or(0) >= 1 {
            // a job whose last event is its claim is held by that worker (id host-pid-start-n-ms)
            let holder = events(&db).into_values().find_map(|ev| match ev.last() {
                Some((e, Some(w))) if e == "claimed" => Some(w.clone()),
                _ => None,
            });
            if let Some(w) = holder {
                let pid: i32 = w.rsplit('-').nth(3).unwrap().parse().unwrap();
                // SAFETY: a worker process started by this test's Slurm job
                assert_eq!(unsafe { libc::kill(pid, libc::SIGKILL) }, 0);
                break w;
            }
        }
        assert!(t0.elapsed() < Duration::from_secs(300), "the array never ran two jobs at once: {s}");
        std::thread::sleep(Duration::from_millis(100));
    };
    eprintln!("killed worker {killed}");
    // the other tasks finish the campaign
    let t0 = Instant::now();
    while !squeue(&job).is_empty() {
        assert!(t0.elapsed() < Duration::from_secs(600), "the array did not finish");
        std::thread::sleep(Duration::from_millis(500));
    }
    let s = status(&db);
    assert_eq!(s["states"]["succeeded"], 16, "every job succeeded: {s}");
    let events = events(&db);
    assert!(
        events.values().flatten().any(|(e, _)| e == "reclaimed" || e == "expired"),
        "the killed task's job was requeued: {events:?}"
    );
    let failed_tasks = Command::new("bash").arg("-c").arg(format!("cat {}/*.out", logs.display())).output().unwrap();
    let logs_text = String::from_utf8_lossy(&failed_tasks.stdout);
    assert!(logs_text.contains("worker exited with 137"), "one task lost its worker to SIGKILL:\n{logs_text}");
    for (key, ev) in &events {
        assert_eq!(ev.iter().filter(|(e, _)| e == "succeeded").count(), 1, "{key}: {ev:?}");
    }
    let want = reference(dir.path(), file.to_str().unwrap());
    assert_eq!(outcome(&db), want, "bitwise identical to a local run");
    let _ = Command::new("bash").arg(root.join("tests/slurm/setup.sh")).arg("stop").status();
}

/// `--mem` as docs/CLUSTER.md states the rule, computed here from the memory bound of the
/// largest job: `⌈(16 MiB + jobs at once × bound) × 1.25 / 1 MiB⌉` MiB.
fn expected_mem(largest_job_bytes: u64, jobs_at_once: u64) -> String {
    let mib = 1u64 << 20;
    let bytes_times_100 = (16 * mib + jobs_at_once * largest_job_bytes) * 125;
    format!("{}M", bytes_times_100.div_ceil(100 * mib))
}

/// The site flags of both scripts: PostgreSQL (the default) and node-local SQLite shards, from
/// a real SQLite main database split into shards; every flag is one quoted `#SBATCH` line, the
/// preamble sits between the header and the worker, `--mem` is derived from the memory bound
/// of the jobs, and both scripts are valid bash.
#[test]
fn slurm_render_writes_the_site_flags_and_both_scripts() {
    let dir = tempfile::tempdir().unwrap();
    let preamble = dir.path().join("site preamble.sh");
    std::fs::write(&preamble, "module purge\nmodule load hdf5/1.14.3\n").unwrap();
    // a campaign with modes at N = 256: the largest job is the modes job,
    // 6 dense (2N)² f64 matrices + 2048 B × N (docs/CLUSTER.md, "Memory")
    let modes = dir.path().join("modes.toml");
    std::fs::write(
        &modes,
        "version = 1\nname = \"modes256\"\nn = 256\nseeds = [1, 2]\n[step]\ndphi = [1e-2]\ngamma = [1e-3]\n\
         [modes]\ndphi = [1e-2]\ngamma = [1e-3]\n",
    )
    .unwrap();
    let pg = Db { url: "postgres://alice@127.0.0.1:1/none".into(), data: dir.path().join("pg.data") };
    let script = dir.path().join("pg.sbatch");
    let site = [
        "--partition",
        "compute",
        "--account",
        "phys-42",
        "--qos",
        "long",
        "--constraint",
        "[rack1|rack2]&avx512",
        "--preamble",
        preamble.to_str().unwrap(),
    ];
    let mut args = vec!["slurm", "render", modes.to_str().unwrap(), "--cpus-per-task", "4", "--out"];
    args.push(script.to_str().unwrap());
    args.extend(site);
    let o = cmd(&pg, &args).output().unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let text = std::fs::read_to_string(&script).unwrap();
    let check = Command::new("bash").arg("-n").arg(&script).output().unwrap();
    assert!(check.status.success(), "bash -n: {}", String::from_utf8_lossy(&check.stderr));
    let n = 256u64;
    let modes_bound = 6 * 8 * (2 * n) * (2 * n) + 2048 * n;
    assert_eq!(sbatch_lines(&text, "mem"), [expected_mem(modes_bound, 4)]);
    assert_eq!(sbatch_lines(&text, "mem"), ["83M"], "(16 MiB + 4 × 12.5 MiB) × 1.25 = 82.5 MiB");
    assert!(String::from_utf8_lossy(&o.stdout).contains("83 MiB each"), "{}", String::from_utf8_lossy(&o.stdout));
    assert_eq!(sbatch_lines(&text, "partition"), ["compute"]);
    assert_eq!(sbatch_lines(&text, "account"), ["phys-42"]);
    assert_eq!(sbatch_lines(&text, "qos"), ["long"]);
    assert_eq!(sbatch_lines(&text, "constraint"), ["[rack1|rack2]&avx512"]);
    assert!(text.contains("\nset -euo pipefail\n"));
    let lines: Vec<&str> = text.lines().collect();
    let header_end = lines.iter().rposition(|l| l.starts_with("#SBATCH ")).unwrap();
    let module = lines.iter().position(|l| *l == "module load hdf5/1.14.3").unwrap();
    let worker = lines.iter().position(|l| l.starts_with("\"$JAMRHEO\" work ")).unwrap();
    assert!(header_end < module && module < worker, "the preamble between the header and the worker");
    // an explicit --mem wins, rounded up to whole MiB
    let mut explicit = args.clone();
    explicit.extend(["--mem", "1.5G"]);
    let o = cmd(&pg, &explicit).output().unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert_eq!(sbatch_lines(&std::fs::read_to_string(&script).unwrap(), "mem"), ["1536M"]);

    // shards: a real SQLite main database, split in two (tiny: two seeds, two pieces)
    let main = Db::new(Backend::Sqlite, dir.path(), "main");
    submit(&main, "tiny.toml");
    let shards = dir.path().join("shard dir");
    let o = cmd(&main, &["shard", "split", "--parts", "2", "--out", shards.to_str().unwrap()]).output().unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let shard_script = dir.path().join("shards.sbatch");
    let tiny = campaign("tiny.toml");
    let mut args = vec!["slurm", "render", tiny.to_str().unwrap(), "--store", "shard", "--shards"];
    args.extend([shards.to_str().unwrap(), "--cpus-per-task", "2", "--out", shard_script.to_str().unwrap()]);
    args.extend(site);
    let o = cmd(&main, &args).output().unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(
        String::from_utf8_lossy(&o.stdout).contains("2 tasks × 2 CPUs, 21 MiB each, for 8 pending jobs in 2 shards"),
        "{}",
        String::from_utf8_lossy(&o.stdout)
    );
    let text = std::fs::read_to_string(&shard_script).unwrap();
    let check = Command::new("bash").arg("-n").arg(&shard_script).output().unwrap();
    assert!(check.status.success(), "bash -n: {}", String::from_utf8_lossy(&check.stderr));
    assert_eq!(std::fs::metadata(&shard_script).unwrap().permissions().mode() & 0o777, 0o700);
    // tiny is N = 32 without modes: every job 2048 B × N
    assert_eq!(sbatch_lines(&text, "mem"), [expected_mem(2048 * 32, 2)]);
    assert_eq!(sbatch_lines(&text, "array"), ["0-1"]);
    assert_eq!(sbatch_lines(&text, "qos"), ["long"]);
    assert_eq!(sbatch_lines(&text, "constraint"), ["[rack1|rack2]&avx512"]);
    assert!(text.contains("\nset -euo pipefail\n") && text.contains("\nmodule load hdf5/1.14.3\n"));
    assert!(text.contains(&format!("SHARDS='{}'\n", shards.display())), "{text}");
    assert!(text.contains(&format!("#   jamrheo shard merge --db {} --data ", main.url)), "{text}");
}

/// The shard script run as Slurm would run each array task (its environment, a node-local
/// `$TMPDIR`): each task copies its shard to the scratch directory, works it, copies it back
/// and cleans up; `shard merge` then gives every job, bitwise as a local run.
#[test]
fn the_rendered_shard_script_works_each_shard_node_locally_and_merges_bitwise() {
    let dir = tempfile::tempdir().unwrap();
    let want = reference(dir.path(), "tiny.toml");
    let main = Db::new(Backend::Sqlite, dir.path(), "main");
    submit(&main, "tiny.toml");
    let shards = dir.path().join("shards");
    let o = cmd(&main, &["shard", "split", "--parts", "2", "--out", shards.to_str().unwrap()]).output().unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let script = dir.path().join("tiny-shards.sbatch");
    let o = cmd(
        &main,
        &[
            "slurm",
            "render",
            campaign("tiny.toml").to_str().unwrap(),
            "--store",
            "shard",
            "--shards",
            shards.to_str().unwrap(),
            "--out",
            script.to_str().unwrap(),
        ],
    )
    .output()
    .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    for task in ["0", "1"] {
        let node = dir.path().join(format!("node{task}"));
        std::fs::create_dir(&node).unwrap();
        // sbatch exports the submit host's environment: JAMRHEO_DB / JAMRHEO_DATA of the main
        // store must not reach the worker of a shard
        let o = Command::new("bash")
            .arg(&script)
            .env("JAMRHEO_DB", &main.url)
            .env("JAMRHEO_DATA", &main.data)
            .env("HDF5_USE_FILE_LOCKING", "FALSE")
            .env("SLURM_ARRAY_JOB_ID", "42")
            .env("SLURM_ARRAY_TASK_ID", task)
            .env("SLURM_CPUS_PER_TASK", "2")
            .env("TMPDIR", &node)
            .output()
            .unwrap();
        let log = String::from_utf8_lossy(&o.stdout);
        assert!(o.status.success(), "task {task}: {log}{}", String::from_utf8_lossy(&o.stderr));
        assert!(log.contains(&format!("42_{task} (shard-00{task}): worker exited with 0")), "{log}");
        assert!(log.contains("copied back to"), "{log}");
        let left: Vec<_> = std::fs::read_dir(&node).unwrap().collect();
        assert!(left.is_empty(), "the node-local copy is removed: {left:?}");
    }
    // nothing of the copy left beside the shards, no write-ahead log
    let mut names: Vec<String> =
        std::fs::read_dir(&shards).unwrap().map(|e| e.unwrap().file_name().to_string_lossy().into_owned()).collect();
    names.sort();
    assert!(names.iter().all(|n| !n.starts_with('.') && !n.ends_with("-wal")), "{names:?}");
    let o = cmd(&main, &["status", "--format", "json"]).output().unwrap();
    let s: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(s["states"]["succeeded"], 0, "the main store is untouched until the merge");
    let o = Command::new("bash")
        .arg("-c")
        .arg(format!("{} shard merge --format json {}/shard-*.db", BIN, shards.display()))
        .env("JAMRHEO_DB", &main.url)
        .env("JAMRHEO_DATA", &main.data)
        .env("HDF5_USE_FILE_LOCKING", "FALSE")
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let m: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(m.as_array().unwrap().iter().map(|x| x["merged"].as_u64().unwrap()).sum::<u64>(), 8);
    assert_eq!(outcome(&main), want, "bitwise as a local run");
}

/// Bad site flags: one line naming the flag and what is allowed, exit 1, no script.
#[test]
fn bad_site_flags_get_one_line_errors_and_write_nothing() {
    let dir = tempfile::tempdir().unwrap();
    let pg = Db { url: "postgres://nobody@127.0.0.1:1/none".into(), data: dir.path().join("data") };
    let main = Db::new(Backend::Sqlite, dir.path(), "main");
    submit(&main, "tiny.toml");
    let shards = dir.path().join("shards");
    let o = cmd(&main, &["shard", "split", "--parts", "2", "--out", shards.to_str().unwrap()]).output().unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let script = dir.path().join("x.sbatch");
    let missing = dir.path().join("no-such-preamble.sh");
    let sbatch_in_preamble = dir.path().join("bad.sh");
    std::fs::write(&sbatch_in_preamble, "module load x\n#SBATCH --mem=1G\n").unwrap();
    let tiny = campaign("tiny.toml");
    let (shards_s, missing_s, bad_s) =
        (shards.display().to_string(), missing.display().to_string(), sbatch_in_preamble.display().to_string());
    let shard = |extra: &[&'static str]| {
        let mut v = vec!["--store", "shard", "--shards", shards_s.as_str()];
        v.extend(extra);
        v
    };
    for (db, flags, want) in [
        (&pg, vec!["--qos", "a b"], "--qos = \"a b\" is malformed (allowed: 1 … 200 of A-Z a-z 0-9 _ . , -)"),
        (&pg, vec!["--account", "x'y"], "--account = \"x'y\" is malformed"),
        (
            &pg,
            vec!["--constraint", "gpu;reboot"],
            "--constraint = \"gpu;reboot\" is malformed (allowed: 1 … 1000 of A-Z a-z 0-9 _ . - and the operators",
        ),
        (&pg, vec!["--mem", "lots"], "--mem = \"lots\" is malformed (allowed: a size with an optional K, M, G or T"),
        (&pg, vec!["--mem", "50%"], "--mem = \"50%\" is malformed"),
        (&pg, vec!["--preamble", missing_s.as_str()], "cannot read: "),
        (&pg, vec!["--preamble", bad_s.as_str()], "line 2 is an #SBATCH line"),
        (&pg, vec!["--scratch", "/local"], "--scratch is for --store shard only"),
        (&main, vec!["--store", "shard", "--shards", "/nonexistent/shards"], "--shards = /nonexistent/shards: "),
        (&main, shard(&["--scratch", "local"]), "--scratch = local: not an absolute path"),
        (
            &main,
            shard(&["--tasks", "5"]),
            "--tasks = 5 is out of range (allowed: with --store shard one task per shard: 2)",
        ),
        (&main, shard(&["--max-array-size", "1"]), "--max-array-size = 1 is out of range (allowed: above the largest"),
    ] {
        let mut args = vec!["slurm", "render", tiny.to_str().unwrap(), "--out", script.to_str().unwrap()];
        args.extend(flags);
        let o = cmd(db, &args).output().unwrap();
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(1), "{args:?}: {err}");
        assert_eq!(err.lines().count(), 1, "{err}");
        assert!(err.contains(want), "{err} does not contain {want}");
        assert!(!script.exists(), "nothing written");
    }
}

/// Opt-in, with the single-node Slurm of tests/slurm/setup.sh (`JAMRHEO_SLURM_E2E=1 cargo test
/// --test cluster -- --ignored sbatch_test_only`): `sbatch --test-only` accepts both rendered
/// scripts with the site flags that Slurm has (its partition `debug`, the node feature
/// `jamrheo`, the derived `--mem`; no accounting there, so no `--account` or `--qos`).
#[test]
#[ignore = "opt-in: needs root and a real Slurm (JAMRHEO_SLURM_E2E=1; docs/CLUSTER.md)"]
fn real_slurm_sbatch_test_only_accepts_both_scripts() {
    assert_eq!(
        std::env::var("JAMRHEO_SLURM_E2E").as_deref(),
        Ok("1"),
        "set JAMRHEO_SLURM_E2E=1 to run the real-Slurm tests (they install and start slurm-wlm + munge as root)"
    );
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let setup = Command::new("bash").arg(root.join("tests/slurm/setup.sh")).status().unwrap();
    assert!(setup.success(), "tests/slurm/setup.sh failed");
    let dir = tempfile::tempdir().unwrap();
    let preamble = dir.path().join("preamble.sh");
    std::fs::write(&preamble, "echo preamble\n").unwrap();
    let site = ["--partition", "debug", "--constraint", "jamrheo", "--preamble", preamble.to_str().unwrap()];
    let pg = Db { url: "postgres://alice@127.0.0.1:1/none".into(), data: dir.path().join("pg.data") };
    let main = Db::new(Backend::Sqlite, dir.path(), "main");
    submit(&main, "tiny.toml");
    let shards = dir.path().join("shards");
    let o = cmd(&main, &["shard", "split", "--parts", "2", "--out", shards.to_str().unwrap()]).output().unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let tiny = campaign("tiny.toml");
    for (db, mode, name) in [(&pg, vec![], "pg.sbatch"), (&main, vec!["--store", "shard", "--shards"], "shards.sbatch")]
    {
        let script = dir.path().join(name);
        let mut args =
            vec!["slurm", "render", tiny.to_str().unwrap(), "--tasks", "2", "--out", script.to_str().unwrap()];
        args.extend(mode.iter().copied());
        if !mode.is_empty() {
            args.push(shards.to_str().unwrap());
        }
        args.extend(site);
        let o = cmd(db, &args).output().unwrap();
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        let text = std::fs::read_to_string(&script).unwrap();
        let array = sbatch_lines(&text, "array").remove(0);
        let o =
            Command::new("sbatch").arg("--test-only").arg(format!("--array={array}")).arg(&script).output().unwrap();
        let said = format!("{}{}", String::from_utf8_lossy(&o.stdout), String::from_utf8_lossy(&o.stderr));
        assert!(o.status.success(), "sbatch --test-only {name}: {said}");
        assert!(said.contains("to start at"), "sbatch --test-only {name}: {said}");
    }
}
