//! A real PostgreSQL server for the tests: Debian's `initdb`/`pg_ctl` (from
//! /usr/lib/postgresql/<version>/bin, or `JAMRHEO_PG_BIN`), a temporary data directory, a free
//! loopback port, the unix socket in the temporary directory, trust authentication, and
//! `fsync = off` (a test server). As root, the server runs as the `postgres` user (PostgreSQL
//! refuses root). One server per test process, started on first use and stopped at exit;
//! each test gets its own database. Without PostgreSQL installed the test FAILS, naming the
//! package to install (`.ci/deps` installs it).

use std::path::{Path, PathBuf};
use std::process::Command;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::{Mutex, OnceLock};

/// A running test server.
pub struct PgServer {
    pub port: u16,
    bin: PathBuf,
    root: PathBuf,
}

static SERVER: OnceLock<PgServer> = OnceLock::new();
static STOP: Mutex<Option<(PathBuf, PathBuf, Option<String>)>> = Mutex::new(None);
static COUNTER: AtomicUsize = AtomicUsize::new(0);

/// Directory of `initdb` and `pg_ctl`, or a clear panic.
pub fn pg_bin() -> PathBuf {
    if let Ok(b) = std::env::var("JAMRHEO_PG_BIN") {
        return PathBuf::from(b);
    }
    let mut found: Vec<PathBuf> = std::fs::read_dir("/usr/lib/postgresql")
        .map(|rd| {
            rd.filter_map(|e| e.ok()).map(|e| e.path().join("bin")).filter(|b| b.join("initdb").exists()).collect()
        })
        .unwrap_or_default();
    found.sort();
    found.pop().unwrap_or_else(|| {
        panic!(
            "PostgreSQL is not installed: these tests need a real server (initdb, pg_ctl). \
             Install Debian's `postgresql` package (`apt-get install -y postgresql`, as .ci/deps does) \
             or set JAMRHEO_PG_BIN to the directory holding initdb and pg_ctl"
        )
    })
}

fn as_user(user: &Option<String>, program: &Path) -> Command {
    match user {
        Some(u) => {
            let mut c = Command::new("runuser");
            c.args(["-u", u, "--"]).arg(program);
            c
        }
        None => Command::new(program),
    }
}

fn run(mut c: Command, what: &str) {
    let o = c.output().unwrap_or_else(|e| panic!("{what}: {e}"));
    assert!(
        o.status.success(),
        "{what} failed: {}{}",
        String::from_utf8_lossy(&o.stdout),
        String::from_utf8_lossy(&o.stderr)
    );
}

extern "C" fn stop_at_exit() {
    if let Ok(mut g) = STOP.lock() {
        if let Some((bin, root, user)) = g.take() {
            let mut c = as_user(&user, &bin.join("pg_ctl"));
            c.arg("-D").arg(root.join("data")).args(["-m", "immediate", "-w", "stop"]);
            let _ = c.output();
            let _ = std::fs::remove_dir_all(&root);
        }
    }
}

impl PgServer {
    /// The shared server of this test process (started on first use).
    pub fn get() -> &'static PgServer {
        SERVER.get_or_init(PgServer::start)
    }

    fn start() -> PgServer {
        let bin = pg_bin();
        // SAFETY: geteuid has no preconditions.
        let user = (unsafe { libc::geteuid() } == 0).then(|| "postgres".to_string());
        let root = std::env::temp_dir().join(format!("jamrheo-pg-{}-{}", std::process::id(), crate_nanos()));
        std::fs::create_dir_all(&root).unwrap();
        if let Some(u) = &user {
            run(
                {
                    let mut c = Command::new("chown");
                    c.arg(u).arg(&root);
                    c
                },
                "chown of the test server directory",
            );
        }
        let data = root.join("data");
        let mut c = as_user(&user, &bin.join("initdb"));
        c.arg("-D").arg(&data).args(["-U", "postgres", "--auth=trust", "-E", "UTF8", "--no-sync"]);
        run(c, "initdb");
        let port = std::net::TcpListener::bind("127.0.0.1:0").unwrap().local_addr().unwrap().port();
        let opts = format!(
            "-p {port} -k {} -c listen_addresses=127.0.0.1 -c fsync=off -c synchronous_commit=off \
             -c full_page_writes=off -c max_connections=200",
            root.display()
        );
        let mut c = as_user(&user, &bin.join("pg_ctl"));
        c.arg("-D").arg(&data).arg("-l").arg(root.join("server.log")).args(["-o", &opts, "-w", "-t", "60", "start"]);
        run(c, "pg_ctl start");
        *STOP.lock().unwrap() = Some((bin.clone(), root.clone(), user.clone()));
        // SAFETY: registering a plain extern "C" function.
        unsafe { libc::atexit(stop_at_exit) };
        PgServer { port, bin, root }
    }

    /// A fresh, empty database on the server; returns its URL.
    pub fn database(&self) -> String {
        let name = format!("t{}_{}", COUNTER.fetch_add(1, Ordering::SeqCst), crate_nanos() % 1_000_000);
        let mut c = Command::new(self.bin.join("createdb"));
        c.args(["-h", "127.0.0.1", "-p", &self.port.to_string(), "-U", "postgres", &name]);
        run(c, "createdb");
        self.url(&name)
    }

    /// URL of database `name`.
    pub fn url(&self, name: &str) -> String {
        format!("postgres://postgres@127.0.0.1:{}/{name}", self.port)
    }

    /// The server's directory (data, log `server.log`, socket).
    pub fn root(&self) -> &Path {
        &self.root
    }
}

fn crate_nanos() -> u128 {
    std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).unwrap().as_nanos()
}

/// A fresh database of each backend: an SQLite file in `dir`, or a PostgreSQL database.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Backend {
    Sqlite,
    Postgres,
}

impl Backend {
    /// The `--db` location of a new, empty database (`name` names the SQLite file).
    pub fn new_db(self, dir: &Path, name: &str) -> String {
        match self {
            Backend::Sqlite => dir.join(format!("{name}.db")).display().to_string(),
            Backend::Postgres => PgServer::get().database(),
        }
    }
}

/// Defines `mod sqlite { #[test] fn NAME }` and `mod postgres { #[test] fn NAME }` calling
/// `NAME(Backend)`: every store test runs against both backends.
#[macro_export]
macro_rules! both_backends {
    ($($name:ident),* $(,)?) => {
        mod sqlite {
            $( #[test] fn $name() { super::$name($crate::common::postgres::Backend::Sqlite) } )*
        }
        mod postgres {
            $( #[test] fn $name() { super::$name($crate::common::postgres::Backend::Postgres) } )*
        }
    };
}

/// A server of one test's own, which it may stop and start (a store outage) without
/// disturbing the other tests' shared server; stopped and removed on drop.
pub struct PrivateServer {
    pub port: u16,
    bin: PathBuf,
    root: PathBuf,
    user: Option<String>,
}

impl PrivateServer {
    /// Starts a new server (as [`PgServer::get`] does) with one database `t`.
    pub fn start() -> PrivateServer {
        let bin = pg_bin();
        // SAFETY: geteuid has no preconditions.
        let user = (unsafe { libc::geteuid() } == 0).then(|| "postgres".to_string());
        let root = std::env::temp_dir().join(format!("jamrheo-pgp-{}-{}", std::process::id(), crate_nanos()));
        std::fs::create_dir_all(&root).unwrap();
        if let Some(u) = &user {
            let mut c = Command::new("chown");
            c.arg(u).arg(&root);
            run(c, "chown of the test server directory");
        }
        let mut c = as_user(&user, &bin.join("initdb"));
        c.arg("-D").arg(root.join("data")).args(["-U", "postgres", "--auth=trust", "-E", "UTF8", "--no-sync"]);
        run(c, "initdb");
        let port = std::net::TcpListener::bind("127.0.0.1:0").unwrap().local_addr().unwrap().port();
        let s = PrivateServer { port, bin, root, user };
        s.resume();
        let mut c = Command::new(s.bin.join("createdb"));
        c.args(["-h", "127.0.0.1", "-p", &port.to_string(), "-U", "postgres", "t"]);
        run(c, "createdb");
        s
    }

    /// The URL of its database.
    pub fn url(&self) -> String {
        format!("postgres://postgres@127.0.0.1:{}/t", self.port)
    }

    /// Stops the server (fast shutdown: connections are closed).
    pub fn stop(&self) {
        let mut c = as_user(&self.user, &self.bin.join("pg_ctl"));
        c.arg("-D").arg(self.root.join("data")).args(["-m", "fast", "-w", "stop"]);
        run(c, "pg_ctl stop");
    }

    /// Starts it again.
    pub fn resume(&self) {
        let opts = format!(
            "-p {} -k {} -c listen_addresses=127.0.0.1 -c fsync=off -c synchronous_commit=off -c max_connections=50",
            self.port,
            self.root.display()
        );
        let mut c = as_user(&self.user, &self.bin.join("pg_ctl"));
        c.arg("-D")
            .arg(self.root.join("data"))
            .arg("-l")
            .arg(self.root.join("server.log"))
            .args(["-o", &opts, "-w", "-t", "60", "start"]);
        run(c, "pg_ctl start");
    }
}

impl Drop for PrivateServer {
    fn drop(&mut self) {
        let mut c = as_user(&self.user, &self.bin.join("pg_ctl"));
        c.arg("-D").arg(self.root.join("data")).args(["-m", "immediate", "-w", "stop"]);
        let _ = c.output();
        let _ = std::fs::remove_dir_all(&self.root);
    }
}
