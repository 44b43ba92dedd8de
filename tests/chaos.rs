//! The chaos soak: a campaign of every protocol (tests/campaigns/chaos.toml, N = 16) worked by
//! three `work` processes on a real SQLite file and on a real PostgreSQL server while a seeded
//! injector (seed printed; `JAMRHEO_TEST_SEED` replays it) does, in a random order and at
//! random moments: kill -9 of a worker, SIGSTOP of a worker past the lease time then SIGCONT,
//! a large submission of another campaign (then its cancellation), a read-only data
//! directory for a few seconds (a read-only bind mount; root only), and a resubmission of the
//! campaign that extends its grid (tests/campaigns/chaos-extended.toml). Every worker also
//! runs with `JAMRHEO_TEST_STORE_FAULT_RATE` (a fraction of its store calls fail
//! transiently, inside the retry policy). Killed workers are replaced; once the faults are
//! over, the workers must exit on their own within a bound.
//!
//! Invariants, checked from an independent history (the events table) and the result files:
//! every job of the extended campaign succeeded exactly once, its scalars and result files
//! are bitwise equal to an uninterrupted run, no job is dead, no job of the other campaign
//! succeeded twice. One line sums it up: faults injected by kind, jobs, duplicates, lost.

mod common;

use common::engine::*;
use common::postgres::Backend;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::sync::{Mutex, OnceLock};
use std::time::{Duration, Instant};

/// Lease time of the soak's workers (s): short, so a stopped worker's lease expires soon.
const TTL: f64 = 2.0;
/// Fraction of a worker's store calls that fail transiently.
const STORE_FAULT_RATE: &str = "0.02";
/// How long the workers may take to finish once the faults are over.
const EXIT_BOUND: Duration = Duration::from_secs(150);

/// xorshift64*: the injector's schedule, replayable from its seed.
struct Rng(u64);

impl Rng {
    fn new() -> Self {
        let seed = std::env::var("JAMRHEO_TEST_SEED").ok().and_then(|s| s.parse().ok()).unwrap_or_else(|| {
            std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).unwrap().as_nanos() as u64 | 1
        });
        Rng(seed)
    }
    fn next(&mut self) -> u64 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        self.0.wrapping_mul(0x2545_F491_4F6C_DD1D)
    }
    fn uniform(&mut self, lo: f64, hi: f64) -> f64 {
        lo + (hi - lo) * ((self.next() >> 11) as f64 / (1u64 << 53) as f64)
    }
    fn below(&mut self, n: usize) -> usize {
        (self.next() % n as u64) as usize
    }
}

/// The faults, one variant per kind.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord)]
enum Fault {
    Kill9,
    StopPastTtl,
    LargeSubmit,
    ReadOnlyData,
    ExtendGrid,
}

impl Fault {
    fn name(self) -> &'static str {
        match self {
            Fault::Kill9 => "kill9",
            Fault::StopPastTtl => "sigstop",
            Fault::LargeSubmit => "large_submit",
            Fault::ReadOnlyData => "read_only_data",
            Fault::ExtendGrid => "extend_grid",
        }
    }
}

/// The uninterrupted run of the extended campaign (once per test process).
fn reference() -> &'static Outcome {
    static REF: OnceLock<(tempfile::TempDir, Outcome)> = OnceLock::new();
    &REF.get_or_init(|| {
        let dir = tempfile::tempdir().unwrap();
        let o = common::engine::reference(dir.path(), "chaos-extended.toml");
        (dir, o)
    })
    .1
}

/// One soak at a time: six workers on two cores would only slow both.
static ONE_AT_A_TIME: Mutex<()> = Mutex::new(());

both_backends!(the_chaos_soak_loses_and_doubles_nothing_and_every_worker_exits_on_its_own);

/// A worker of the soak and how it ended.
struct Slot {
    child: Option<Child>,
    log: PathBuf,
}

fn spawn(db: &Db, dir: &Path, n: usize, seed: u64) -> Child {
    let log = std::fs::File::create(dir.join(format!("work{n}.log"))).unwrap();
    cmd(db, &["work", "--threads", "1"])
        .env("JAMRHEO_LEASE_TTL", TTL.to_string())
        .env("JAMRHEO_TEST_STORE_FAULT_RATE", STORE_FAULT_RATE)
        .env("JAMRHEO_TEST_STORE_FAULT_SEED", (seed ^ n as u64).to_string())
        .stdout(Stdio::null())
        .stderr(log)
        .spawn()
        .unwrap()
}

fn signal(c: &Child, sig: i32) {
    // SAFETY: kill(2) on a child we spawned and have not reaped.
    unsafe { libc::kill(c.id() as i32, sig) };
}

/// A campaign of 80 seeds × (prepare + 2 × 40) = 6 480 jobs (4 batches of a submission).
fn large_campaign(dir: &Path) -> PathBuf {
    let p = dir.join("large.toml");
    let grid: Vec<String> = (0..40).map(|i| format!("{:e}", 1e-3 * (1.0 + i as f64))).collect();
    std::fs::write(
        &p,
        format!(
            "version = 1\nname = \"large\"\nn = 16\nseeds = {{ count = 80, base = 1000 }}\n\
             [aqs]\ndphi = [{}]\ngamma_max = 1e-3\npoints_per_decade = 3\n",
            grid.join(", ")
        ),
    )
    .unwrap();
    p
}

/// Makes `data` read-only for `seconds` with a read-only bind mount over it (root can write
/// through any mode bits); false where mounting is not allowed.
fn read_only_for(data: &Path, seconds: f64) -> bool {
    let mount = |args: &[&str]| {
        Command::new("mount").args(args).arg(data).arg(data).status().map(|s| s.success()).unwrap_or(false)
    };
    if !mount(&["--bind"]) {
        return false;
    }
    let d = data.to_str().unwrap();
    let mut ro = false;
    for _ in 0..20 {
        if Command::new("mount").args(["-o", "remount,bind,ro", d]).status().map(|s| s.success()).unwrap_or(false) {
            ro = true;
            break;
        }
        std::thread::sleep(Duration::from_millis(50)); // EBUSY: a file was opened for writing through it
    }
    if ro {
        std::thread::sleep(Duration::from_secs_f64(seconds));
    }
    let _ = Command::new("umount").args(["-l", d]).status();
    ro
}

fn the_chaos_soak_loses_and_doubles_nothing_and_every_worker_exits_on_its_own(b: Backend) {
    let want = reference();
    let _one = ONE_AT_A_TIME.lock().unwrap_or_else(|e| e.into_inner());
    let dir = tempfile::tempdir().unwrap();
    let db = Db::new(b, dir.path(), "chaos");
    std::fs::create_dir_all(&db.data).unwrap();
    submit(&db, "chaos.toml");
    let mut rng = Rng::new();
    let seed = rng.0;
    let t0 = Instant::now();

    let mut schedule =
        vec![Fault::Kill9, Fault::Kill9, Fault::Kill9, Fault::Kill9, Fault::StopPastTtl, Fault::StopPastTtl];
    schedule.extend([Fault::LargeSubmit, Fault::ReadOnlyData, Fault::ExtendGrid]);
    for i in (1..schedule.len()).rev() {
        let j = rng.below(i + 1);
        schedule.swap(i, j);
    }
    let mut slots: Vec<Slot> =
        (0..3).map(|i| Slot { child: None, log: dir.path().join(format!("work{i}.log")) }).collect();
    let mut spawned = 0;
    let mut respawn = |slots: &mut Vec<Slot>, i: usize| {
        slots[i].child = Some(spawn(&db, dir.path(), spawned, seed));
        slots[i].log = dir.path().join(format!("work{spawned}.log"));
        spawned += 1;
    };
    for i in 0..3 {
        respawn(&mut slots, i);
    }
    let mut injected: BTreeMap<&str, usize> = BTreeMap::new();
    let mut exits: Vec<(String, i32)> = Vec::new();
    let mut large: Option<std::thread::JoinHandle<(usize, usize)>> = None;
    let mut read_only: Option<std::thread::JoinHandle<bool>> = None;

    for fault in schedule {
        std::thread::sleep(Duration::from_secs_f64(rng.uniform(0.3, 1.5)));
        // a worker that ended (no work left before the extension, or paused) is replaced
        for i in 0..slots.len() {
            if let Some(Some(st)) = slots[i].child.as_mut().map(|c| c.try_wait().unwrap()) {
                exits.push((slots[i].log.display().to_string(), st.code().unwrap_or(-1)));
                respawn(&mut slots, i);
            }
        }
        let i = rng.below(slots.len());
        match fault {
            Fault::Kill9 => {
                let c = slots[i].child.as_mut().unwrap();
                c.kill().unwrap();
                c.wait().unwrap();
                respawn(&mut slots, i);
            }
            Fault::StopPastTtl => {
                let c = slots[i].child.as_ref().unwrap();
                signal(c, libc::SIGSTOP);
                std::thread::sleep(Duration::from_secs_f64(TTL * 1.5 + 0.5));
                signal(c, libc::SIGCONT);
            }
            Fault::LargeSubmit => {
                let (file, url, data) = (large_campaign(dir.path()), db.url.clone(), db.data.clone());
                large = Some(std::thread::spawn(move || {
                    let db = Db { url, data };
                    let o = cmd(&db, &["submit", "--format", "json"]).arg(&file).output().unwrap();
                    assert!(o.status.success(), "large submit: {}", String::from_utf8_lossy(&o.stderr));
                    let r: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
                    let o = cmd(&db, &["cancel", "--campaign", "large"]).output().unwrap();
                    assert!(o.status.success(), "cancel: {}", String::from_utf8_lossy(&o.stderr));
                    let cancelled: usize =
                        String::from_utf8_lossy(&o.stdout).split_whitespace().nth(1).unwrap().parse().unwrap();
                    (r["jobs"].as_u64().unwrap() as usize, cancelled)
                }));
            }
            Fault::ReadOnlyData => {
                let data = db.data.clone();
                read_only = Some(std::thread::spawn(move || read_only_for(&data, 3.0)));
            }
            Fault::ExtendGrid => submit(&db, "chaos-extended.toml"),
        }
        *injected.entry(fault.name()).or_default() += 1;
    }
    let (large_jobs, large_cancelled) = large.map(|h| h.join().unwrap()).unwrap_or_default();
    if !read_only.map(|h| h.join().unwrap()).unwrap_or(false) {
        injected.remove("read_only_data"); // not root, or no mount(8) here
    }

    // faults over: every worker must finish the campaign and exit on its own. A worker that
    // found nothing left just before the last submission committed exits, as `work` should;
    // so, as a user would after submitting, one more worker starts after the last fault.
    let faults_over = Instant::now();
    for i in 0..slots.len() {
        if let Some(Some(st)) = slots[i].child.as_mut().map(|c| c.try_wait().unwrap()) {
            exits.push((slots[i].log.display().to_string(), st.code().unwrap_or(-1)));
            respawn(&mut slots, i);
        }
    }
    slots.push(Slot { child: None, log: PathBuf::new() });
    let last = slots.len() - 1;
    respawn(&mut slots, last);
    for s in &mut slots {
        let c = s.child.as_mut().unwrap();
        loop {
            if let Some(st) = c.try_wait().unwrap() {
                exits.push((s.log.display().to_string(), st.code().unwrap_or(-1)));
                break;
            }
            if faults_over.elapsed() > EXIT_BOUND {
                let _ = c.kill();
                panic!(
                    "a worker did not exit within {EXIT_BOUND:?} of the last fault: {}",
                    std::fs::read_to_string(&s.log).unwrap()
                );
            }
            std::thread::sleep(Duration::from_millis(100));
        }
    }
    let last = exits.iter().rev().take(3).collect::<Vec<_>>();
    for (log, code) in &last {
        assert_eq!(*code, 0, "a worker exited {code} at the end: {}", std::fs::read_to_string(log).unwrap());
    }

    // invariants, from the events and the result files
    let got = outcome(&db);
    let events = events(&db);
    let mut duplicates = 0;
    let mut lost = 0;
    for key in want.states.keys() {
        let succeeded = events.get(key).map(|e| e.iter().filter(|(e, _)| e == "succeeded").count()).unwrap_or(0);
        match succeeded {
            0 => lost += 1,
            1 => {}
            _ => duplicates += 1,
        }
    }
    for (key, state) in &got.states {
        let succeeded = events.get(key).map(|e| e.iter().filter(|(e, _)| e == "succeeded").count()).unwrap_or(0);
        if !want.states.contains_key(key) {
            assert!(state == "succeeded" || state == "cancelled", "job {key} of the large campaign is {state}");
            if succeeded > 1 {
                duplicates += 1;
            }
        }
    }
    let dead = got.states.values().filter(|s| *s == "dead").count();
    let faults: Vec<String> = injected.iter().map(|(k, n)| format!("{k}={n}")).collect();
    println!(
        "chaos {b:?} seed {seed}: faults {} store_error_rate={STORE_FAULT_RATE}; jobs {} (+{large_jobs} large, {large_cancelled} cancelled); \
         duplicates {duplicates}, lost {lost}, dead {dead}; {} workers, all exited within {:.0} s of the last fault; {:.0} s in all",
        faults.join(" "),
        want.states.len(),
        spawned,
        faults_over.elapsed().as_secs_f64(),
        t0.elapsed().as_secs_f64()
    );
    assert_eq!((duplicates, lost, dead), (0, 0, 0), "seed {seed}");
    let pick = |m: &BTreeMap<String, _>| -> Vec<String> {
        m.keys().filter(|k| want.states.contains_key(*k)).cloned().collect()
    };
    assert_eq!(
        pick(&got.states),
        want.states.keys().cloned().collect::<Vec<_>>(),
        "seed {seed}: every job of the campaign"
    );
    for key in want.states.keys() {
        assert_eq!(got.states[key], "succeeded", "seed {seed}: job {key}");
        assert_eq!(got.scalars.get(key), want.scalars.get(key), "seed {seed}: scalars of {key} bitwise");
        assert_eq!(got.files.get(key), want.files.get(key), "seed {seed}: result file of {key} bitwise");
    }
}
