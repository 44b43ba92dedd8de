//! Faults at the command line, each injected through the real binary: a database URL with a
//! password in the environment of every subcommand's help, libpq `key=value` strings and
//! mistyped schemes given as `--db`, a PostgreSQL server that refuses the role, standard
//! output and error that are pipes whose reader has exited (then SIGINT), campaign names that
//! look like flags or dot files, errors of damaged or misplaced databases, and `run`'s table
//! beside `query moduli` when a sample never converged.

mod common;

use common::engine::*;
use common::postgres::{Backend, PgServer};
use std::os::fd::{FromRawFd, OwnedFd};
use std::path::Path;
use std::process::{Command, Output, Stdio};
use std::time::{Duration, Instant};

/// The password every test URL carries; it must never appear in anything jamrheo writes.
const SECRET: &str = "Hunter2Secret";

fn text(o: &Output) -> String {
    format!("{}{}", String::from_utf8_lossy(&o.stdout), String::from_utf8_lossy(&o.stderr))
}

/// The subcommands listed under "Commands:" of `jamrheo PATH --help` (without `help`).
fn subcommands(path: &[String]) -> Vec<String> {
    let o = Command::new(BIN).args(path).arg("--help").output().unwrap();
    let help = String::from_utf8_lossy(&o.stdout).into_owned();
    let Some(list) = help.split("Commands:\n").nth(1) else { return Vec::new() };
    list.lines()
        .take_while(|l| l.starts_with("  "))
        .filter_map(|l| l.split_whitespace().next())
        .filter(|c| *c != "help")
        .map(String::from)
        .collect()
}

/// Every command path of the binary: `[]`, `["status"]`, `["slurm", "render"]`, …
fn command_paths() -> Vec<Vec<String>> {
    let mut out = vec![Vec::new()];
    let mut i = 0;
    while i < out.len() {
        let path = out[i].clone();
        for c in subcommands(&path) {
            let mut p = path.clone();
            p.push(c);
            out.push(p);
        }
        i += 1;
    }
    out
}

/// `jamrheo` with every environment variable it reads through its flags holding the secret.
fn with_secret_env() -> Command {
    let mut c = Command::new(BIN);
    c.env("HDF5_USE_FILE_LOCKING", "FALSE")
        .env("JAMRHEO_DB", format!("postgres://alice:{SECRET}@db.example.org:5432/jobs"))
        .env("JAMRHEO_DATA", format!("/scratch/{SECRET}/data"));
    for v in ["JAMRHEO_CHECKPOINT_INTERVAL", "JAMRHEO_LEASE_TTL", "JAMRHEO_MAX_CRASHES", "JAMRHEO_STOP_CLAIMING_AFTER"]
    {
        c.env(v, SECRET);
    }
    c
}

#[test]
fn no_help_text_shows_the_values_of_the_environment() {
    let paths = command_paths();
    assert!(paths.len() > 30, "every subcommand found: {paths:?}");
    assert!(paths.iter().any(|p| p == &["slurm", "render"]) && paths.iter().any(|p| p == &["shard", "merge"]));
    let mut shown = Vec::new();
    for p in &paths {
        let mut variants = vec![[p.clone(), vec!["--help".into()]].concat(), [p.clone(), vec!["-h".into()]].concat()];
        if !p.is_empty() {
            variants.push([vec!["help".to_string()], p.clone()].concat());
        }
        for args in variants {
            let o = with_secret_env().args(&args).output().unwrap();
            assert!(o.status.success(), "{args:?}: {}", text(&o));
            if text(&o).contains(SECRET) {
                shown.push(args.join(" "));
            }
        }
    }
    assert!(shown.is_empty(), "the help of these shows an environment value: {shown:?}");
}

#[test]
fn libpq_strings_and_mistyped_schemes_are_refused_without_showing_the_password() {
    let dir = tempfile::tempdir().unwrap();
    let toml = campaign("single.toml");
    let file = toml.to_str().unwrap();
    let values = [
        format!("host=db.example.org user=alice password={SECRET} dbname=jobs"),
        format!("PostgreSQL://alice:{SECRET}@db.example.org/jobs"),
        format!("postgres:/alice:{SECRET}@db.example.org/jobs"),
        format!("postgres:alice:{SECRET}@db.example.org/jobs"),
        format!("postgress://alice:{SECRET}@db.example.org/jobs"),
        format!("alice:{SECRET}@db.example.org/jobs"),
    ];
    let commands: [&[&str]; 8] = [
        &["status"],
        &["submit", file],
        &["run", file, "-j", "1"],
        &["work", "-j", "1"],
        &["query", "moduli", "--campaign", "single"],
        &["plan", file],
        &["verify"],
        &["shard", "merge", "shard-000.db"],
    ];
    for v in &values {
        for args in commands {
            for through_env in [false, true] {
                let mut c = Command::new(BIN);
                c.current_dir(dir.path()).env("HDF5_USE_FILE_LOCKING", "FALSE").env_remove("JAMRHEO_DATA").args(args);
                if through_env {
                    c.env("JAMRHEO_DB", v);
                } else {
                    c.env_remove("JAMRHEO_DB").args(["--db", v]);
                }
                let o = c.output().unwrap();
                let err = String::from_utf8_lossy(&o.stderr).into_owned();
                assert_eq!(o.status.code(), Some(1), "{args:?} --db {v:?}: {}", text(&o));
                assert!(!text(&o).contains(SECRET) && !text(&o).contains("alice"), "{args:?}: {}", text(&o));
                assert_eq!(err.lines().count(), 1, "{err}");
                assert!(err.starts_with("error: --db (or JAMRHEO_DB): "), "{err}");
            }
        }
    }
    // nothing was created: no file or directory (whose name would hold the password)
    let left: Vec<_> = std::fs::read_dir(dir.path()).unwrap().map(|e| e.unwrap().file_name()).collect();
    assert!(left.is_empty(), "{left:?}");
}

/// The parts of a one-line error, split at `: `.
fn parts(line: &str) -> Vec<&str> {
    line.split(": ").collect()
}

/// One line on stderr, `error: …`, no part of it said twice; returns it.
fn one_error_line(o: &Output) -> String {
    let err = String::from_utf8_lossy(&o.stderr).into_owned();
    assert_eq!(o.status.code(), Some(1), "{}", text(o));
    assert_eq!(err.lines().count(), 1, "one line: {err}");
    let line = err.trim_end().to_string();
    let p = parts(&line);
    for (i, a) in p.iter().enumerate() {
        assert!(!p[i + 1..].contains(a), "{a:?} said twice: {line}");
    }
    line
}

#[test]
fn a_server_that_refuses_the_role_is_one_line_without_password_or_source_line() {
    let server = PgServer::get();
    for url in [
        format!("postgres://alice:{SECRET}@127.0.0.1:{}/nosuchdb", server.port),
        format!("postgres://alice:{SECRET}@127.0.0.1:notaport/nosuchdb"),
    ] {
        let o = Command::new(BIN).args(["status", "--db", &url]).output().unwrap();
        let line = one_error_line(&o);
        assert!(!line.contains(SECRET), "{line}");
        assert!(!line.contains(" at line "), "no source line of the server: {line}");
        assert!(line.contains("postgres://alice:***@127.0.0.1"), "names the server: {line}");
    }
}

#[test]
fn errors_of_damaged_or_misplaced_databases_are_one_line_naming_the_path() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    // not a database at all
    let garbage = d.join("garbage.db");
    std::fs::write(&garbage, vec![0x5au8; 8192]).unwrap();
    let line = one_error_line(&Command::new(BIN).args(["status", "--db", garbage.to_str().unwrap()]).output().unwrap());
    assert!(line.contains("garbage.db"), "{line}");
    // a directory given as the database
    let line = one_error_line(&Command::new(BIN).args(["status", "--db", d.to_str().unwrap()]).output().unwrap());
    assert!(line.contains("a directory, not a database file"), "{line}");
    // a file given as the data directory
    let db = Db { url: d.join("j.db").display().to_string(), data: d.join("plain-file") };
    std::fs::write(&db.data, b"x").unwrap();
    submit(&db, "single.toml");
    let line = one_error_line(&cmd(&db, &["work", "-j", "1"]).output().unwrap());
    assert!(line.contains("plain-file") && line.contains("not a directory"), "{line}");
}

#[test]
fn campaign_names_that_look_like_flags_or_dot_files_are_refused() {
    let dir = tempfile::tempdir().unwrap();
    for name in ["-rf", "--db", ".", "..", ".hidden", "_x", "-"] {
        let f = dir.path().join("c.toml");
        std::fs::write(&f, format!("version = 1\nname = \"{name}\"\nn = 32\nseeds = [1]\n[aqs]\ndphi = [1e-2]\n"))
            .unwrap();
        let o = Command::new(BIN).args(["plan", f.to_str().unwrap()]).output().unwrap();
        let line = one_error_line(&o);
        assert!(line.contains("name") && line.contains("the first a letter or digit"), "{name}: {line}");
    }
    let f = dir.path().join("ok.toml");
    std::fs::write(&f, "version = 1\nname = \"9-lives_.x\"\nn = 32\nseeds = [1]\n[aqs]\ndphi = [1e-2]\n").unwrap();
    let o = Command::new(BIN).args(["plan", f.to_str().unwrap()]).output().unwrap();
    assert!(o.status.success(), "{}", text(&o));
}

/// The write end of a pipe whose read end is already closed: every write to it fails (EPIPE).
fn pipe_without_reader() -> OwnedFd {
    let mut fds = [0; 2];
    // SAFETY: fds has room for the two descriptors pipe writes.
    assert_eq!(unsafe { libc::pipe2(fds.as_mut_ptr(), libc::O_CLOEXEC) }, 0);
    // SAFETY: both descriptors were just created and are owned here alone.
    let (read, write) = unsafe { (OwnedFd::from_raw_fd(fds[0]), OwnedFd::from_raw_fd(fds[1])) };
    drop(read);
    write
}

fn closed_pipe() -> Stdio {
    Stdio::from(pipe_without_reader())
}

#[test]
fn a_closed_standard_output_or_error_ends_the_command_quietly() {
    let dir = tempfile::tempdir().unwrap();
    let db = Db::new(Backend::Sqlite, dir.path(), "closed");
    submit(&db, "single.toml");
    // `jamrheo status | head -1`: the reader has gone before the rest is written
    for args in
        [&["status"][..], &["status", "--format", "json"], &["protocols"], &["query", "moduli", "--campaign", "single"]]
    {
        let o = cmd(&db, args).stdout(closed_pipe()).output().unwrap();
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(0), "{args:?}: {err}");
        assert!(!err.contains("panicked"), "{args:?}: {err}");
    }
    // an error with stderr closed too: still exit 1, never a panic's 101
    let o = cmd(&db, &["status", "--campaign", "nosuch"]).stdout(closed_pipe()).stderr(closed_pipe()).output().unwrap();
    assert_eq!(o.status.code(), Some(1));
    // completions and the man page write to stdout in one piece
    for args in [&["completions", "bash"][..], &["man"]] {
        let o = cmd(&db, args).stdout(closed_pipe()).output().unwrap();
        assert_eq!(o.status.code(), Some(0), "{args:?}: {}", String::from_utf8_lossy(&o.stderr));
    }
}

#[test]
fn run_into_a_pipe_whose_reader_exited_stops_at_sigint() {
    let dir = tempfile::tempdir().unwrap();
    let db = Db::new(Backend::Sqlite, dir.path(), "tee");
    // `jamrheo run … 2>&1 | tee log`, tee killed by the same Ctrl-C: both streams one dead pipe
    let pipe = pipe_without_reader();
    let mut child = cmd(&db, &["run", campaign("tiny.toml").to_str().unwrap(), "-j", "1"])
        .stdout(Stdio::from(pipe.try_clone().unwrap()))
        .stderr(Stdio::from(pipe))
        .spawn()
        .unwrap();
    let t0 = Instant::now();
    while !std::path::Path::new(&db.url).exists() || !events(&db).values().flatten().any(|(e, _)| e == "claimed") {
        assert!(t0.elapsed() < Duration::from_secs(60), "no job was claimed");
        if let Some(s) = child.try_wait().unwrap() {
            panic!("run exited before claiming: {s:?}");
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    let signalled = now_ms();
    // SAFETY: signalling our own child process
    unsafe { libc::kill(child.id() as i32, libc::SIGINT) };
    let sent = Instant::now();
    let status = loop {
        if let Some(s) = child.try_wait().unwrap() {
            break s;
        }
        if sent.elapsed() > Duration::from_secs(5) {
            let _ = child.kill();
            panic!("run did not stop within 5 s of SIGINT");
        }
        std::thread::sleep(Duration::from_millis(20));
    };
    assert_eq!(status.code(), Some(130), "{status:?}");
    // no job claimed after the signal (one claim may have been on its way)
    let late = job_events_after(&db, signalled + 200);
    assert!(late.iter().all(|(e, _)| e != "claimed"), "claims after SIGINT: {late:?}");
}

fn now_ms() -> i64 {
    std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).unwrap().as_millis() as i64
}

/// The events after `at` (ms), as (event, job key).
fn job_events_after(db: &Db, at: i64) -> Vec<(String, String)> {
    block(async {
        let s = jamrheo::engine::store::open_store(&db.url).await.unwrap();
        let v = s.events().await.unwrap().into_iter().filter(|e| e.at > at).map(|e| (e.event, e.key)).collect();
        s.close().await;
        v
    })
}

async fn sqlite(path: &Path) -> sqlx::SqliteConnection {
    use sqlx::Connection;
    sqlx::SqliteConnection::connect(&format!("sqlite://{}", path.display())).await.unwrap()
}

#[test]
fn run_prints_the_numbers_of_query_moduli_with_the_unconverged_sample_marked() {
    let dir = tempfile::tempdir().unwrap();
    let db = Db::new(Backend::Sqlite, dir.path(), "table");
    let file = campaign("tiny.toml");
    let o = cmd(&db, &["run", file.to_str().unwrap(), "-j", "2"]).output().unwrap();
    assert!(o.status.success(), "{}", text(&o));
    // one of the two step samples did not converge, the other did
    block(async {
        let mut c = sqlite(Path::new(&db.url)).await;
        for q in [
            "UPDATE results SET value = 0 WHERE name = 'converged' \
             AND job_id = (SELECT min(id) FROM jobs WHERE kind = 'step')",
            "UPDATE results SET value = 1 WHERE name = 'converged' \
             AND job_id = (SELECT max(id) FROM jobs WHERE kind = 'step')",
        ] {
            assert_eq!(sqlx::query(q).execute(&mut c).await.unwrap().rows_affected(), 1);
        }
    });
    let o = cmd(&db, &["run", file.to_str().unwrap(), "-j", "1"]).output().unwrap();
    assert!(o.status.success(), "{}", text(&o));
    let table = String::from_utf8_lossy(&o.stdout).into_owned();
    let q = cmd(&db, &["query", "moduli", "--campaign", "tiny", "--protocol", "step", "--format", "json"])
        .output()
        .unwrap();
    assert!(q.status.success(), "{}", text(&q));
    let rows: serde_json::Value = serde_json::from_slice(&q.stdout).unwrap();
    let g0 =
        rows.as_array().unwrap().iter().find(|r| r["quantity"] == "g_0").unwrap_or_else(|| panic!("g_0 in {rows}"));
    assert_eq!((g0["n"].as_i64(), g0["n_not_stationary"].as_i64()), (Some(1), Some(1)), "{g0}");
    let mean = g0["mean"].as_f64().unwrap();
    let header = table.lines().position(|l| l.starts_with("step strain")).expect("the step table");
    let row = table.lines().nth(header + 2).unwrap();
    assert!(row.trim_end().ends_with("1 (1 excl.)"), "n = 1, the unconverged sample marked: {row}\n{table}");
    assert!(row.contains(&format!("{mean:.6e}")), "the mean of query moduli ({mean:.6e}): {row}");
    assert!(table.contains("excl.: samples that finished but never became stationary"), "{table}");
}
