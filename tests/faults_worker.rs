//! Faults of the file system under the worker, each injected for real: a data directory on a
//! tmpfs with 16 KB left (`unshare --mount` + `mount -t tmpfs`), one subdirectory the worker
//! may not write (the worker run as `nobody`: root bypasses permission bits), a worker
//! fenced out before it writes its result (an `LD_PRELOAD` shim stops it just before it
//! creates the file), a truncated checkpoint, a truncated input packing and result file
//! (`verify --repair`), and crafted shards given to `shard merge` (another job's path, no
//! path, a FIFO, a hard link, another job's file under this job's name). Each ends with the
//! results of a clean run, bit for bit, or the main store's files unchanged.

mod common;

use common::engine::*;
use common::postgres::Backend;
use std::collections::BTreeMap;
use std::os::unix::fs::PermissionsExt;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};
use std::time::{Duration, Instant};

fn text(o: &Output) -> String {
    format!("{}{}", String::from_utf8_lossy(&o.stdout), String::from_utf8_lossy(&o.stderr))
}

fn status_json(db: &Db) -> serde_json::Value {
    let o = cmd(db, &["status", "--format", "json"]).output().unwrap();
    assert!(o.status.success(), "{}", text(&o));
    serde_json::from_slice(&o.stdout).unwrap()
}

/// No job failed and none was charged a failure.
fn nothing_charged(db: &Db) {
    let s = status_json(db);
    assert_eq!((s["states"]["failed"].as_i64(), s["states"]["running"].as_i64()), (Some(0), Some(0)), "{s}");
    assert!(s["failures"].as_array().unwrap().is_empty(), "no attempt charged: {s}");
    let charged: i64 = block(async {
        let mut c = sqlite(&db.url).await;
        sqlx::query_scalar("SELECT COALESCE(SUM(failures), 0) FROM jobs").fetch_one(&mut c).await.unwrap()
    });
    assert_eq!(charged, 0, "failures counted");
}

async fn sqlite(path: &str) -> sqlx::SqliteConnection {
    use sqlx::Connection;
    sqlx::SqliteConnection::connect(&format!("sqlite://{path}")).await.unwrap()
}

/// `cmd`'s environment on another program (`unshare`, `setpriv`).
fn wrapped(db: &Db, program: &str, args: &[&str]) -> Command {
    let c = cmd(db, &[]);
    let mut w = Command::new(program);
    w.args(args);
    for (k, v) in c.get_envs() {
        if let Some(v) = v {
            w.env(k, v);
        }
    }
    w
}

/// The last line of the worker's stderr, which must say it paused on `errno`.
fn paused_on(err: &str, errno: &str) {
    let last = err.lines().last().unwrap_or_default();
    assert!(last.starts_with(&format!("error: {errno}: ")) && last.contains("worker paused"), "{err}");
    assert_eq!(err.lines().filter(|l| l.starts_with("error:")).count(), 1, "{err}");
}

#[test]
fn a_nearly_full_file_system_pauses_the_worker_and_charges_no_job() {
    let dir = tempfile::tempdir().unwrap();
    let want = reference(&dir.path().join("ref").tap_mkdir(), "single.toml");
    let db = Db::new(Backend::Sqlite, dir.path(), "full");
    submit(&db, "single.toml");
    std::fs::create_dir_all(&db.data).unwrap();
    let saved = dir.path().join("saved");
    std::fs::create_dir_all(&saved).unwrap();
    let (d, s) = (db.data.display().to_string(), saved.display().to_string());
    // a 1 MiB tmpfs with 16 KiB left; work (pauses), status, free the space, work again, and
    // keep the files (the tmpfs goes with the mount namespace)
    let script = format!(
        "set -e; mount -t tmpfs -o size=1m none '{d}'; dd if=/dev/zero of='{d}/filler' bs=4096 count=252 2>/dev/null; \
         df -k '{d}' | tail -1 > '{s}/df'; \
         rc=0; '{BIN}' work -j 1 2> '{s}/err1' || rc=$?; echo $rc > '{s}/rc1'; \
         '{BIN}' status --format json > '{s}/status1'; \
         rm '{d}/filler'; rc=0; '{BIN}' work -j 1 2> '{s}/err2' || rc=$?; echo $rc > '{s}/rc2'; \
         cp -a '{d}/.' '{s}/data'"
    );
    let o = wrapped(&db, "unshare", &["--mount", "sh", "-c", &script]).output().unwrap();
    assert!(o.status.success(), "{}", text(&o));
    let read = |f: &str| std::fs::read_to_string(saved.join(f)).unwrap();
    let free_kb: u64 = read("df").split_whitespace().nth(3).unwrap().parse().unwrap();
    assert_eq!(free_kb, 16, "{}", read("df"));
    assert_eq!(read("rc1").trim(), "1", "{}", read("err1"));
    paused_on(&read("err1"), "ENOSPC");
    let s1: serde_json::Value = serde_json::from_str(&read("status1")).unwrap();
    assert_eq!(s1["states"]["failed"], 0, "{s1}");
    assert!(s1["failures"].as_array().unwrap().is_empty(), "no attempt charged: {s1}");
    assert_eq!(read("rc2").trim(), "0", "{}", read("err2"));
    nothing_charged(&db);
    let done = Db { url: db.url.clone(), data: saved.join("data") };
    assert_eq!(outcome(&done), want, "the results of a clean run");
}

trait Mkdir {
    fn tap_mkdir(self) -> Self;
}

impl Mkdir for PathBuf {
    fn tap_mkdir(self) -> Self {
        std::fs::create_dir_all(&self).unwrap();
        self
    }
}

/// The keys of the jobs of `db` in claim order.
fn job_keys(db: &Db) -> Vec<(String, String)> {
    block(async {
        let s = jamrheo::engine::store::open_store(&db.url).await.unwrap();
        let v = s.jobs().await.unwrap().into_iter().map(|j| (j.key, j.kind.as_str().to_string())).collect();
        s.close().await;
        v
    })
}

#[test]
fn an_unwritable_subdirectory_pauses_the_worker_and_charges_no_job() {
    let dir = tempfile::tempdir().unwrap();
    let want = reference(&dir.path().join("ref").tap_mkdir(), "single.toml");
    let db = Db::new(Backend::Sqlite, dir.path(), "denied");
    submit(&db, "single.toml");
    // the worker runs as nobody (root writes anywhere); the first job's subdirectory is root's
    let (prepare, _) = job_keys(&db).remove(0);
    let sub = db.data.join(&prepare[..2]);
    std::fs::create_dir_all(&sub).unwrap();
    let chown = |who: &str, path: &Path, recursive: bool| {
        let mut c = Command::new("chown");
        if recursive {
            c.arg("-R");
        }
        assert!(c.arg(who).arg(path).status().unwrap().success());
    };
    chown("65534:65534", dir.path(), true);
    chown("0:0", &sub, false);
    std::fs::set_permissions(&sub, std::fs::Permissions::from_mode(0o555)).unwrap();
    let as_nobody = |db: &Db| {
        wrapped(db, "setpriv", &["--reuid=65534", "--regid=65534", "--clear-groups", BIN, "work", "-j", "1"])
            .output()
            .unwrap()
    };
    let o = as_nobody(&db);
    assert_eq!(o.status.code(), Some(1), "{}", text(&o));
    paused_on(&String::from_utf8_lossy(&o.stderr), "EACCES");
    nothing_charged(&db);
    // the directory fixed, a plain `work` finishes with the results of a clean run
    chown("65534:65534", &sub, false);
    std::fs::set_permissions(&sub, std::fs::Permissions::from_mode(0o755)).unwrap();
    let o = as_nobody(&db);
    assert!(o.status.success(), "{}", text(&o));
    nothing_charged(&db);
    assert_eq!(outcome(&db), want);
}

/// An `LD_PRELOAD` shim: the first `open` that creates the temporary of a result file (a name
/// holding `.h5.tmp-`, not a checkpoint's) stops the whole process (SIGSTOP) just before: the
/// holder is frozen with its result computed but not yet written, as a partitioned worker that
/// writes after its lease was taken over.
fn open_shim(dir: &Path) -> PathBuf {
    let src = dir.join("shim.c");
    std::fs::write(
        &src,
        r#"#define _GNU_SOURCE
#include <dlfcn.h>
#include <fcntl.h>
#include <signal.h>
#include <stdarg.h>
#include <string.h>
static int stopped;
static void maybe_stop(const char *path, int flags) {
    if (!stopped && (flags & O_CREAT) && strstr(path, ".h5.tmp-") && !strstr(path, "checkpoint")) {
        stopped = 1;
        raise(SIGSTOP);
    }
}
int open(const char *path, int flags, ...) {
    static int (*real)(const char *, int, ...);
    if (!real) real = (int (*)(const char *, int, ...))dlsym(RTLD_NEXT, "open");
    va_list ap;
    va_start(ap, flags);
    int mode = (flags & O_CREAT) ? va_arg(ap, int) : 0;
    va_end(ap);
    maybe_stop(path, flags);
    return real(path, flags, mode);
}
int open64(const char *path, int flags, ...) {
    static int (*real)(const char *, int, ...);
    if (!real) real = (int (*)(const char *, int, ...))dlsym(RTLD_NEXT, "open64");
    va_list ap;
    va_start(ap, flags);
    int mode = (flags & O_CREAT) ? va_arg(ap, int) : 0;
    va_end(ap);
    maybe_stop(path, flags);
    return real(path, flags, mode);
}
"#,
    )
    .unwrap();
    let so = dir.join("shim.so");
    let o = Command::new("cc").args(["-shared", "-fPIC", "-o"]).arg(&so).arg(&src).arg("-ldl").output().unwrap();
    assert!(o.status.success(), "cc: {}", text(&o));
    so
}

fn process_state(pid: u32) -> char {
    let stat = std::fs::read_to_string(format!("/proc/{pid}/stat")).unwrap_or_default();
    stat.rsplit_once(") ").and_then(|(_, rest)| rest.chars().next()).unwrap_or('?')
}

fn sha256(path: &Path) -> String {
    jamrheo::io::checkpoint::sha256_hex(&std::fs::read(path).unwrap())
}

/// The recorded result path of each job.
fn recorded(db: &Db) -> BTreeMap<String, Option<String>> {
    block(async {
        let s = jamrheo::engine::store::open_store(&db.url).await.unwrap();
        let v = s.jobs().await.unwrap().into_iter().map(|j| (j.key, j.result_path)).collect();
        s.close().await;
        v
    })
}

#[test]
fn a_worker_fenced_out_before_writing_its_result_cannot_change_the_recorded_one() {
    let dir = tempfile::tempdir().unwrap();
    let shim = open_shim(dir.path());
    let db = Db::new(Backend::Sqlite, dir.path(), "fenced");
    submit(&db, "single.toml");
    let (prepare, _) = job_keys(&db).remove(0);
    // A: stops itself just before writing the first result (the prepare job's)
    let mut a = cmd(&db, &["work", "-j", "1"])
        .env("LD_PRELOAD", &shim)
        .env("JAMRHEO_LEASE_TTL", "1")
        .stderr(std::fs::File::create(dir.path().join("a.log")).unwrap())
        .spawn()
        .unwrap();
    let t0 = Instant::now();
    while process_state(a.id()) != 'T' {
        assert!(t0.elapsed() < Duration::from_secs(60), "A never reached its result");
        assert!(a.try_wait().unwrap().is_none(), "A exited");
        std::thread::sleep(Duration::from_millis(20));
    }
    // B: takes the job over once A's lease expires, and finishes everything
    let o = cmd(&db, &["work", "-j", "1"]).env("JAMRHEO_LEASE_TTL", "1").output().unwrap();
    assert!(o.status.success(), "{}", text(&o));
    let rel = recorded(&db)[&prepare].clone().expect("recorded");
    let file = db.data.join(&rel);
    let before = sha256(&file);
    // A thaws, writes and renames its own attempt's file; its acknowledgement is refused
    // SAFETY: signalling our own child process
    unsafe { libc::kill(a.id() as i32, libc::SIGCONT) };
    let t0 = Instant::now();
    let status = loop {
        if let Some(s) = a.try_wait().unwrap() {
            break s;
        }
        assert!(t0.elapsed() < Duration::from_secs(60), "A did not exit");
        std::thread::sleep(Duration::from_millis(20));
    };
    let log = std::fs::read_to_string(dir.path().join("a.log")).unwrap();
    assert!(status.success(), "{status:?}: {log}");
    assert!(log.contains("lost before its result was recorded"), "{log}");
    assert_eq!(recorded(&db)[&prepare].as_deref(), Some(rel.as_str()), "the record is B's");
    assert_eq!(sha256(&file), before, "the recorded file's bytes are unchanged");
    // A cleaned up its own attempt's file: the job has one result file, the recorded one
    let shard: Vec<String> = std::fs::read_dir(file.parent().unwrap())
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .filter(|n| n.contains(&prepare))
        .collect();
    assert_eq!(shard, vec![file.file_name().unwrap().to_string_lossy().into_owned()]);
    let ev = events(&db);
    assert_eq!(ev[&prepare].iter().filter(|(e, _)| e == "succeeded").count(), 1, "{:?}", ev[&prepare]);
}

fn wait_for(what: &str, mut done: impl FnMut() -> bool) {
    let t0 = Instant::now();
    while !done() {
        assert!(t0.elapsed() < Duration::from_secs(60), "{what}");
        std::thread::sleep(Duration::from_millis(20));
    }
}

fn truncate_to_half(path: &Path) {
    let len = std::fs::metadata(path).unwrap().len();
    std::fs::OpenOptions::new().write(true).open(path).unwrap().set_len(len / 2).unwrap();
}

/// The checkpoint files below `data`.
fn checkpoints(data: &Path) -> Vec<PathBuf> {
    let Ok(shards) = std::fs::read_dir(data) else { return Vec::new() };
    shards
        .flatten()
        .filter_map(|s| std::fs::read_dir(s.path()).ok())
        .flat_map(|files| files.flatten().map(|f| f.path()))
        .filter(|p| p.file_name().is_some_and(|n| n.to_string_lossy().ends_with(".checkpoint.h5")))
        .collect()
}

#[test]
fn a_truncated_checkpoint_is_discarded_and_the_job_finishes_as_a_clean_run() {
    let dir = tempfile::tempdir().unwrap();
    let want = reference(&dir.path().join("ref").tap_mkdir(), "single.toml");
    let db = Db::new(Backend::Sqlite, dir.path(), "torn");
    submit(&db, "single.toml");
    let mut child = spawn_work(&db, "1", &dir.path().join("first.log"));
    wait_for("a checkpoint is written", || !checkpoints(&db.data).is_empty());
    // SAFETY: signalling our own child process
    unsafe { libc::kill(child.id() as i32, libc::SIGINT) };
    assert_eq!(child.wait().unwrap().code(), Some(130));
    let torn = checkpoints(&db.data);
    assert_eq!(torn.len(), 1, "checkpointed at the stop: {torn:?}");
    truncate_to_half(&torn[0]);
    let err = work_to_end(&db, "1");
    assert!(err.contains("discarding corrupt checkpoint"), "said so: {err}");
    nothing_charged(&db);
    assert_eq!(outcome(&db), want);
}

#[test]
fn verify_finds_damaged_results_and_repair_recomputes_them_and_their_dependants() {
    let dir = tempfile::tempdir().unwrap();
    // the reference: both campaigns, clean
    let reference_db = Db::new(Backend::Sqlite, &dir.path().join("ref").tap_mkdir(), "reference");
    let second = dir.path().join("second.toml");
    std::fs::write(
        &second,
        "version = 1\nname = \"second\"\nn = 32\nseeds = [5]\n[aqs]\ndphi = [1e-2]\ngamma_max = 2e-3\npoints_per_decade = 2\n",
    )
    .unwrap();
    let submit_second = |db: &Db| {
        let o = cmd(db, &["submit", second.to_str().unwrap()]).output().unwrap();
        assert!(o.status.success(), "{}", text(&o));
    };
    submit(&reference_db, "single.toml");
    submit_second(&reference_db);
    work_to_end(&reference_db, "2");
    let want = outcome(&reference_db);
    let db = Db::new(Backend::Sqlite, dir.path(), "damaged");
    submit(&db, "single.toml");
    work_to_end(&db, "1");
    assert!(cmd(&db, &["verify"]).output().unwrap().status.success(), "a sound store verifies");
    // the packing's file is truncated; a new campaign's job starts from it
    let keys = job_keys(&db);
    let packing = keys.iter().find(|k| k.1 == "packing").unwrap().0.clone();
    let packing_file = db.data.join(recorded(&db)[&packing].clone().unwrap());
    truncate_to_half(&packing_file);
    submit_second(&db);
    let o = cmd(&db, &["work", "-j", "1"]).output().unwrap();
    assert_eq!(o.status.code(), Some(1), "{}", text(&o));
    let s = status_json(&db);
    let failure = s["failures"][0]["message"].as_str().unwrap_or_default().to_string();
    assert!(
        failure.contains(&packing_file.display().to_string()) && failure.contains("jamrheo verify --repair"),
        "the input failure names the file and the repair: {s}"
    );
    // verify names the damaged file; --repair requeues it and the two jobs that used it
    let o = cmd(&db, &["verify"]).output().unwrap();
    assert_eq!(o.status.code(), Some(1), "{}", text(&o));
    assert!(
        String::from_utf8_lossy(&o.stdout).contains(&format!("damaged: packing {}", &packing[..12])),
        "{}",
        text(&o)
    );
    assert!(String::from_utf8_lossy(&o.stderr).contains("jamrheo verify --repair"), "{}", text(&o));
    let o = cmd(&db, &["verify", "--repair", "--format", "json"]).output().unwrap();
    assert!(o.status.success(), "{}", text(&o));
    let r: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!((r["damaged"].as_array().unwrap().len(), r["requeued"].as_i64()), (1, Some(3)), "{r}");
    // a truncated leaf result is found as well
    work_to_end(&db, "1");
    let aqs = keys.iter().find(|k| k.1 == "aqs").unwrap().0.clone();
    let aqs_file = db.data.join(recorded(&db)[&aqs].clone().unwrap());
    truncate_to_half(&aqs_file);
    let o = cmd(&db, &["verify", "--campaign", "single", "--repair", "--format", "json"]).output().unwrap();
    assert!(o.status.success(), "{}", text(&o));
    let r: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!((r["damaged"].as_array().unwrap().len(), r["requeued"].as_i64()), (1, Some(1)), "{r}");
    work_to_end(&db, "1");
    assert!(cmd(&db, &["verify"]).output().unwrap().status.success());
    assert_eq!(outcome(&db), want, "the results of a clean run");
    assert!(!aqs_file.exists(), "the damaged attempt's file is gone, another recorded");
}

/// Checksums of every file below `dir` (relative path → SHA-256).
fn checksums(dir: &Path) -> BTreeMap<String, String> {
    let mut out = BTreeMap::new();
    let mut stack = vec![dir.to_path_buf()];
    while let Some(d) = stack.pop() {
        for e in std::fs::read_dir(&d).unwrap() {
            let p = e.unwrap().path();
            if p.is_dir() {
                stack.push(p);
            } else {
                out.insert(p.strip_prefix(dir).unwrap().display().to_string(), sha256(&p));
            }
        }
    }
    out
}

fn copy_dir(from: &Path, to: &Path) {
    assert!(Command::new("cp").arg("-a").arg(from).arg(to).status().unwrap().success());
}

#[test]
fn shard_merge_refuses_crafted_shards_whole_and_the_main_files_stay_unchanged() {
    let dir = tempfile::tempdir().unwrap();
    let db = Db::new(Backend::Sqlite, dir.path(), "main");
    submit(&db, "single.toml");
    work_to_end(&db, "1");
    // a second campaign (another seed) split into one shard and worked there
    let other = dir.path().join("other.toml");
    std::fs::write(
        &other,
        "version = 1\nname = \"other\"\nn = 32\nseeds = [6]\n[aqs]\ndphi = [1e-2]\ngamma_max = 1e-3\npoints_per_decade = 2\n",
    )
    .unwrap();
    assert!(cmd(&db, &["submit", other.to_str().unwrap()]).output().unwrap().status.success());
    let shards = dir.path().join("shards");
    let o = cmd(&db, &["shard", "split", "--parts", "1", "-o", shards.to_str().unwrap()]).output().unwrap();
    assert!(o.status.success(), "{}", text(&o));
    let clean = shards.join("shard-000.db");
    let shard_db = Db { url: clean.display().to_string(), data: shards.join("shard-000.data") };
    work_to_end(&shard_db, "1");
    let main_recorded = recorded(&db);
    let single_prepare = job_keys(&db).remove(0).0;
    let another_jobs_file = main_recorded[&single_prepare].clone().unwrap();
    let shard_jobs = job_keys(&shard_db);
    let packing = shard_jobs.iter().find(|k| k.1 == "packing").unwrap().0.clone();
    let outside = dir.path().join("outside.txt");
    std::fs::write(&outside, b"not the shard's").unwrap();
    type Craft = Box<dyn Fn(&Db, &str) -> String>;
    let set_path = |path: Option<String>| -> Craft {
        Box::new(move |shard: &Db, key: &str| {
            let key = key.to_string();
            let path = path.clone();
            block(async {
                let mut c = sqlite(&shard.url).await;
                sqlx::query("UPDATE jobs SET result_path = $1 WHERE key = $2")
                    .bind(path)
                    .bind(key)
                    .execute(&mut c)
                    .await
                    .unwrap();
            });
            String::new()
        })
    };
    let crafts: Vec<(&str, String, Craft, &str)> = vec![
        (
            "another job's file",
            packing.clone(),
            set_path(Some(another_jobs_file.clone())),
            "not the name of this job's result file",
        ),
        ("no path", packing.clone(), set_path(None), "without a result file"),
        (
            "a FIFO",
            packing.clone(),
            Box::new(|shard: &Db, _key: &str| {
                let f = shard.data.join(shard_recorded_path(shard, "packing"));
                std::fs::remove_file(&f).unwrap();
                let c = std::ffi::CString::new(f.to_str().unwrap()).unwrap();
                // SAFETY: a valid NUL-terminated path
                assert_eq!(unsafe { libc::mkfifo(c.as_ptr(), 0o644) }, 0);
                String::new()
            }) as Craft,
            "not a regular file",
        ),
        (
            "a hard link",
            packing.clone(),
            Box::new(|shard: &Db, _key: &str| {
                let f = shard.data.join(shard_recorded_path(shard, "packing"));
                std::fs::remove_file(&f).unwrap();
                std::fs::hard_link(Path::new(&shard.url).parent().unwrap().parent().unwrap().join("outside.txt"), &f)
                    .unwrap();
                String::new()
            }) as Craft,
            "a hard link",
        ),
        (
            "another job's file under this job's name",
            packing.clone(),
            Box::new(|shard: &Db, _key: &str| {
                let f = shard.data.join(shard_recorded_path(shard, "packing"));
                std::fs::copy(shard.data.join(shard_recorded_path(shard, "aqs")), &f).unwrap();
                String::new()
            }) as Craft,
            "",
        ),
    ];
    let main_files = checksums(&db.data);
    let main_status = status_json(&db)["states"].clone();
    for (i, (what, key, craft, why)) in crafts.iter().enumerate() {
        let copy = dir.path().join(format!("crafted-{i}"));
        std::fs::create_dir_all(&copy).unwrap();
        for suffix in ["db", "db-wal", "db-shm"] {
            let f = clean.with_extension(suffix);
            if f.exists() {
                copy_dir(&f, &copy.join(format!("shard-000.{suffix}")));
            }
        }
        copy_dir(&shard_db.data, &copy.join("shard-000.data"));
        let crafted = Db { url: copy.join("shard-000.db").display().to_string(), data: copy.join("shard-000.data") };
        craft(&crafted, key.as_str());
        let mut child = cmd(&db, &["shard", "merge", &crafted.url])
            .stdout(std::process::Stdio::piped())
            .stderr(std::process::Stdio::piped())
            .spawn()
            .unwrap();
        let t0 = Instant::now();
        while child.try_wait().unwrap().is_none() {
            if t0.elapsed() > Duration::from_secs(30) {
                let _ = child.kill();
                panic!("{what}: merge hangs");
            }
            std::thread::sleep(Duration::from_millis(20));
        }
        let o = child.wait_with_output().unwrap();
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(1), "{what}: {}", text(&o));
        assert!(err.contains("nothing merged from this shard") && err.contains(why), "{what}: {err}");
        assert_eq!(checksums(&db.data), main_files, "{what}: the main store's files are unchanged");
        assert_eq!(status_json(&db)["states"], main_status, "{what}: nothing recorded");
    }
    // the clean shard merges
    let o = cmd(&db, &["shard", "merge", &shard_db.url]).output().unwrap();
    assert!(o.status.success(), "{}", text(&o));
    assert_eq!(status_json(&db)["states"]["succeeded"], 6);
    assert!(cmd(&db, &["verify"]).output().unwrap().status.success());
}

/// The recorded result path of the (one) job of `kind` in `shard`.
fn shard_recorded_path(shard: &Db, kind: &str) -> String {
    let key = job_keys(shard).into_iter().find(|k| k.1 == kind).unwrap().0;
    recorded(shard)[&key].clone().unwrap()
}
