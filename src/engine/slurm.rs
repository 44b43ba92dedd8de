//! Slurm job arrays for one campaign on many nodes (`jamrheo slurm render | submit`), in one of
//! two modes ([`Mode`]): workers against one shared PostgreSQL store (the default), or one task
//! per node-local SQLite shard ([`super::shard`]).
//!
//! PostgreSQL: every array task is one `jamrheo work` process against the shared store: it
//! takes its threads from `SLURM_CPUS_PER_TASK`, claims jobs until its walltime minus a
//! margin, and on `--signal=B:USR1@300` (or the SIGTERM of a timeout, preemption or
//! `scancel`) the batch shell forwards SIGTERM to the worker, which checkpoints, releases its
//! leases and exits 0 — the task ends with 0 (preemption and timeouts are not failures).
//! Tasks are interchangeable (the store hands out the work), so an array larger than the
//! cluster's `MaxArraySize` is split into several arrays of at most that size, each with the
//! same throttle (`%N`). When the data directory is on a shared file system, HDF5 file
//! locking is turned off (`HDF5_USE_FILE_LOCKING=FALSE`; each file has one writer).
//!
//! Shards: array task `i` works `shard-<i>.db` of the shards directory (`jamrheo shard split`):
//! it copies a consistent snapshot of the database (`jamrheo backup`, which folds in its
//! write-ahead log) and its data directory to node-local storage (`--scratch`, else `$TMPDIR`,
//! else `/tmp`), runs `jamrheo work` there with the same signal handling and walltime margin,
//! and copies it back: the data directory's files first, then a snapshot of the worked
//! database under a temporary name, renamed over the shard once the old file's `-wal` and
//! `-shm` are gone. `jamrheo shard merge` on the submit host then brings the results into the main
//! store (the script's header names the command).
//!
//! Memory: `--mem` is given, or derived from the largest memory estimate among the jobs the
//! tasks will run ([`derived_mem_mib`]): a worker runs `--cpus-per-task` jobs at once.
//!
//! Both scripts run under `set -euo pipefail`; an optional preamble (module loads …) is
//! inserted verbatim after the `#SBATCH` header, before anything else runs.
//!
//! Secrets: the script (and Slurm's spooled copy of it) is readable by whoever can read the
//! spool or the script's directory, so a database URL holding a password is refused
//! ([`crate::engine::secrets::has_password`]); the workers read the password from
//! `PGPASSFILE` or `~/.pgpass` on the nodes. The script is written mode 0700. Every value of
//! an `#SBATCH` line is double-quoted ([`sbatch_quote`]), as sbatch's own line parser reads it.

use super::cost::{particle_counts, PROCESS_BYTES};
use super::graph::{memory_estimate, JobKind, JobParameters};
use super::secrets;
use super::store::sqlite::network_file_system_of;
use super::store::{JobState, Store, StoreError};
use std::path::{Path, PathBuf};
use std::process::Command;
use thiserror::Error;

/// Seconds before the walltime at which Slurm sends USR1 to the batch shell.
pub const SIGNAL_SECONDS: u64 = 300;

/// Slurm's default `MaxArraySize` (indices 0 … 1000).
pub const DEFAULT_MAX_ARRAY_SIZE: usize = 1001;

/// Headroom of a derived `--mem`: the estimate times this many percent ([`derived_mem_mib`]).
pub const MEM_HEADROOM_PERCENT: u64 = 125;

/// One MiB (Slurm's `M`).
pub const MIB: u64 = 1 << 20;

/// Failures of rendering or submitting.
#[derive(Debug, Error)]
pub enum SlurmError {
    /// A flag out of range or malformed: names the flag and what is allowed.
    #[error("{0}")]
    Invalid(String),
    /// `sbatch` is not on PATH.
    #[error("sbatch not found on PATH: run `jamrheo slurm render` and submit the script on a machine with Slurm")]
    NoSbatch,
    /// `sbatch` failed or printed no job id.
    #[error("sbatch --array={array} failed: {message}")]
    Sbatch { array: String, message: String },
    /// Writing the script failed.
    #[error("{path}: {source}")]
    Io { path: String, source: std::io::Error },
    /// Reading a shard failed.
    #[error("{path}: {source}")]
    Store { path: String, source: StoreError },
}

/// Where the tasks' jobs live.
#[derive(Clone, Debug, PartialEq)]
pub enum Mode {
    /// One shared PostgreSQL store (`ArrayJob::db`), results in the shared `ArrayJob::data`.
    Postgres,
    /// Node-local SQLite shards: task `i` works `shard-<i>.db` (`ArrayJob::db` and `data` are
    /// the main store, named in the merge command of the header).
    Shard(ShardArray),
}

/// The shards of [`Mode::Shard`].
#[derive(Clone, Debug, PartialEq)]
pub struct ShardArray {
    /// Directory of `shard-NNN.db` and `shard-NNN.data/` (absolute; seen by every node).
    pub dir: PathBuf,
    /// Indices of the shards present (the array indices), ascending.
    pub indices: Vec<usize>,
    /// Node-local directory to work in (absolute); `None`: `$TMPDIR`, else `/tmp`.
    pub scratch: Option<PathBuf>,
}

/// Shell lines run before the worker (`--preamble FILE`).
#[derive(Clone, Debug, PartialEq)]
pub struct Preamble {
    /// The file, for the script's comment.
    pub path: PathBuf,
    /// Its text, inserted verbatim.
    pub text: String,
}

/// `--mem` of the script.
#[derive(Clone, Debug, PartialEq)]
pub struct Mem {
    /// MiB (`#SBATCH --mem=<mib>M`).
    pub mib: u64,
    /// How it was found, for the script's comment.
    pub rule: String,
}

/// Everything the script needs.
#[derive(Clone, Debug)]
pub struct ArrayJob {
    /// Campaign name (job name `jamrheo-NAME`).
    pub campaign: String,
    /// Database URL (`postgres://…`).
    pub db: String,
    /// Data directory (absolute; seen by every node).
    pub data: PathBuf,
    /// The `jamrheo` binary (absolute; seen by every node).
    pub binary: PathBuf,
    /// Array tasks in all.
    pub tasks: usize,
    /// `--cpus-per-task` (= kernel threads per worker).
    pub cpus_per_task: u32,
    /// Walltime (seconds).
    pub time: u64,
    /// Seconds before the walltime after which no job is claimed (≥ SIGNAL_SECONDS).
    pub margin: u64,
    pub partition: Option<String>,
    pub account: Option<String>,
    /// `--qos`.
    pub qos: Option<String>,
    /// `--constraint` (node features, with Slurm's `&`, `|`, `[…]`, `*N` operators).
    pub constraint: Option<String>,
    /// `--mem` (memory of a task's node share).
    pub mem: Mem,
    /// Lines run after the `#SBATCH` header, before anything else.
    pub preamble: Option<Preamble>,
    /// PostgreSQL or shards.
    pub mode: Mode,
    /// The cluster's `MaxArraySize`.
    pub max_array_size: usize,
    /// Tasks of one array running at once (`%N`).
    pub throttle: Option<usize>,
    /// Where Slurm writes the task logs (absolute).
    pub log_dir: PathBuf,
    /// Whether the data directory lives on a shared file system (HDF5 locking off).
    pub shared_fs: bool,
}

/// Parses `[D-]HH:MM:SS`, `MM:SS` or minutes into seconds (> 0).
pub fn parse_walltime(text: &str) -> Result<u64, SlurmError> {
    let bad = || {
        SlurmError::Invalid(format!("--time = {text:?} is malformed (allowed: [D-]HH:MM:SS, MM:SS or minutes, > 0)"))
    };
    let (days, rest) = match text.split_once('-') {
        Some((d, r)) => (d.parse::<u64>().map_err(|_| bad())?, r),
        None => (0, text),
    };
    let parts: Vec<u64> = rest.split(':').map(|p| p.parse::<u64>().map_err(|_| bad())).collect::<Result<_, _>>()?;
    let secs = match parts[..] {
        [m] if days == 0 => m * 60,
        [m, s] if days == 0 && s < 60 => m * 60 + s,
        [h, m, s] if m < 60 && s < 60 => h * 3600 + m * 60 + s,
        [h] if days > 0 => h * 3600,
        _ => return Err(bad()),
    };
    let total = days * 86_400 + secs;
    if total == 0 {
        return Err(bad());
    }
    Ok(total)
}

/// Seconds as Slurm's `D-HH:MM:SS` / `HH:MM:SS`.
pub fn format_walltime(s: u64) -> String {
    let (d, h, m, sec) = (s / 86_400, (s % 86_400) / 3600, (s % 3600) / 60, s % 60);
    if d > 0 {
        format!("{d}-{h:02}:{m:02}:{sec:02}")
    } else {
        format!("{h:02}:{m:02}:{sec:02}")
    }
}

/// `--array` specs of `tasks` tasks split into arrays of at most `max_array_size` (indices
/// `0 … n−1 < MaxArraySize`), each throttled to `throttle`.
pub fn array_chunks(tasks: usize, max_array_size: usize, throttle: Option<usize>) -> Vec<String> {
    let mut out = Vec::new();
    let mut left = tasks;
    while left > 0 {
        let n = left.min(max_array_size);
        let spec = if n == 1 { "0".to_string() } else { format!("0-{}", n - 1) };
        out.push(match throttle {
            Some(t) if t < n => format!("{spec}%{t}"),
            _ => spec,
        });
        left -= n;
    }
    out
}

/// `--array` spec of the shard indices `indices` (ascending): runs of consecutive indices as
/// `a-b`, joined with commas (`0-3,5,7-9`), throttled to `throttle`.
pub fn index_spec(indices: &[usize], throttle: Option<usize>) -> String {
    let mut parts = Vec::new();
    let mut i = 0;
    while i < indices.len() {
        let mut j = i;
        while j + 1 < indices.len() && indices[j + 1] == indices[j] + 1 {
            j += 1;
        }
        parts.push(if i == j { indices[i].to_string() } else { format!("{}-{}", indices[i], indices[j]) });
        i = j + 1;
    }
    let spec = parts.join(",");
    match throttle {
        Some(t) if t < indices.len() => format!("{spec}%{t}"),
        _ => spec,
    }
}

/// `--mem` from the largest memory estimate of one job (`largest_job` bytes,
/// [`memory_estimate`]) and the jobs a task runs at once (`jobs_at_once`, its
/// `--cpus-per-task`): `⌈(PROCESS_BYTES + jobs_at_once × largest_job) × 125 % / 1 MiB⌉` MiB,
/// the worker process ([`PROCESS_BYTES`], 16 MiB) once, each running job's bound, and 25 %
/// headroom ([`MEM_HEADROOM_PERCENT`]) for the allocator and the HDF5 library's buffers.
pub fn derived_mem_mib(largest_job: u64, jobs_at_once: u32) -> u64 {
    let need = PROCESS_BYTES as u128 + jobs_at_once as u128 * largest_job as u128;
    let with_headroom = need * MEM_HEADROOM_PERCENT as u128;
    let unit = 100 * MIB as u128;
    u64::try_from(with_headroom.div_ceil(unit)).unwrap_or(u64::MAX)
}

/// The derived [`Mem`] (its rule spelled out for the script's comment).
pub fn derived_mem(largest_job: u64, jobs_at_once: u32) -> Mem {
    let mib = derived_mem_mib(largest_job, jobs_at_once);
    Mem {
        mib,
        rule: format!(
            "derived: ({} process + {jobs_at_once} × {} largest job estimate, jobs at once = --cpus-per-task) \
             × {MEM_HEADROOM_PERCENT} %, rounded up to whole MiB",
            super::campaign::human_bytes(PROCESS_BYTES),
            super::campaign::human_bytes(largest_job)
        ),
    }
}

/// An explicit `--mem`: bytes with an optional K, M, G or T (powers of 1024; `iB`/`B` after
/// them allowed), rounded up to whole MiB, 1 MiB … 1 PiB.
pub fn parse_mem(text: &str) -> Result<Mem, SlurmError> {
    let bad = || {
        SlurmError::Invalid(format!(
            "--mem = {text:?} is malformed (allowed: a size with an optional K, M, G or T suffix, powers of 1024, \
             1M … 1024T; e.g. 8G or 3500M)"
        ))
    };
    if text.trim().ends_with('%') {
        return Err(bad());
    }
    let bytes = super::campaign::parse_memory(text, None).ok_or_else(bad)?;
    let mib = bytes.div_ceil(MIB);
    if !(1..=1 << 30).contains(&mib) {
        return Err(bad());
    }
    Ok(Mem { mib, rule: format!("--mem {}", text.trim()) })
}

/// The largest memory estimate ([`memory_estimate`]) of the pending jobs among `jobs`
/// (`(kind, key, parameters JSON, input keys, pending)`, inputs listed before the jobs that
/// read them, so that each job's `N` comes from its chain of inputs); 0 when none is pending.
pub fn largest_pending_estimate<'a>(
    jobs: impl IntoIterator<Item = (JobKind, &'a str, &'a str, &'a [String], bool)>,
) -> u64 {
    let jobs: Vec<_> = jobs
        .into_iter()
        .map(|(kind, key, parameters, inputs, pending)| {
            (kind, key, JobParameters::from_json(kind, parameters).ok(), inputs, pending)
        })
        .collect();
    let n = particle_counts(jobs.iter().filter_map(|(_, key, p, inputs, _)| p.as_ref().map(|p| (*key, p, *inputs))));
    jobs.iter()
        .filter(|j| j.4)
        .map(|(kind, key, _, _, _)| memory_estimate(*kind, n.get(*key).copied().unwrap_or(0)))
        .max()
        .unwrap_or(0)
}

/// The shards of a directory as `jamrheo shard split` wrote them.
#[derive(Clone, Debug, PartialEq)]
pub struct Shards {
    /// Indices of the `shard-NNN.db` files, ascending.
    pub indices: Vec<usize>,
    /// Pending jobs in all.
    pub pending: usize,
    /// The largest memory estimate of a pending job ([`largest_pending_estimate`]).
    pub largest_job: u64,
}

/// The index of a shard database's file name (`shard-007.db` → 7).
fn shard_index(name: &str) -> Option<usize> {
    let digits = name.strip_prefix("shard-")?.strip_suffix(".db")?;
    (digits.len() >= 3 && digits.bytes().all(|b| b.is_ascii_digit())).then(|| digits.parse().ok()).flatten()
}

/// Reads the shards in `dir` (opened read-only): their indices, pending jobs and the largest
/// memory estimate among those. A directory without shards is an error naming `--shards`.
pub async fn read_shards(dir: &Path) -> Result<Shards, SlurmError> {
    let none = |why: String| {
        SlurmError::Invalid(format!(
            "--shards = {}: {why} (allowed: the directory of `jamrheo shard split --out DIR`)",
            dir.display()
        ))
    };
    let entries = std::fs::read_dir(dir).map_err(|e| none(e.to_string()))?;
    let mut indices = Vec::new();
    for entry in entries {
        let entry = entry.map_err(|e| none(e.to_string()))?;
        if let Some(i) = entry.file_name().to_str().and_then(shard_index) {
            if super::shard::shard_path(dir, i) == entry.path() {
                indices.push(i);
            }
        }
    }
    indices.sort_unstable();
    if indices.is_empty() {
        return Err(none("no shard-NNN.db in it".into()));
    }
    let (mut pending, mut largest_job) = (0, 0);
    for &i in &indices {
        let path = super::shard::shard_path(dir, i);
        let store_error = |source| SlurmError::Store { path: path.display().to_string(), source };
        let location = super::store::Location::Sqlite(path.clone());
        let store = Store::open(&location, super::store::Access::ReadOnly).await.map_err(store_error)?;
        let export = store.export_unfinished().await;
        store.close().await;
        let rows = export.map_err(store_error)?.jobs;
        pending += rows.iter().filter(|r| r.state == JobState::Pending).count();
        let typed: Vec<_> = rows.iter().filter_map(|r| r.kind.parse::<JobKind>().ok().map(|k| (k, r))).collect();
        largest_job = largest_job.max(largest_pending_estimate(typed.iter().map(|(k, r)| {
            (*k, r.key.as_str(), r.parameters.as_str(), r.inputs.as_slice(), r.state == JobState::Pending)
        })));
    }
    Ok(Shards { indices, pending, largest_job })
}

/// Reads `--preamble FILE`: UTF-8 shell lines without NUL bytes and without `#SBATCH` lines
/// (sbatch reads no `#SBATCH` line after the first command: options go in flags).
pub fn read_preamble(path: &Path) -> Result<Preamble, SlurmError> {
    let bad = |why: String| SlurmError::Invalid(format!("--preamble = {}: {why}", path.display()));
    let bytes = std::fs::read(path).map_err(|e| bad(format!("cannot read: {e}")))?;
    let text = String::from_utf8(bytes)
        .map_err(|_| bad("not UTF-8 text (allowed: a file of shell lines, e.g. `module load hdf5`)".into()))?;
    if text.contains('\0') {
        return Err(bad("holds a NUL byte (allowed: a file of shell lines, e.g. `module load hdf5`)".into()));
    }
    if let Some((n, _)) = text.lines().enumerate().find(|(_, l)| l.trim_start().starts_with("#SBATCH")) {
        return Err(bad(format!(
            "line {} is an #SBATCH line, which sbatch would not read after the header (allowed: shell lines; \
             give Slurm options as flags of `jamrheo slurm render`)",
            n + 1
        )));
    }
    Ok(Preamble { path: path.to_path_buf(), text })
}

/// Whether `dir` (or its nearest existing ancestor) is on a network or cluster file system.
pub fn on_shared_file_system(dir: &Path) -> bool {
    let mut d = Some(dir);
    while let Some(p) = d {
        if p.exists() {
            return network_file_system_of(p).is_some();
        }
        d = p.parent();
    }
    false
}

/// A value for an `#SBATCH` line: double-quoted, `\\` and `"` escaped with a backslash (sbatch
/// reads `#SBATCH` lines with its own rules: quotes group, a backslash escapes the next
/// character, an unquoted `#` starts a comment). Values must not hold a line break.
pub fn sbatch_quote(s: &str) -> String {
    format!("\"{}\"", s.replace('\\', "\\\\").replace('"', "\\\""))
}

/// `s` as one shell word (the `shlex` crate: left bare when it holds only characters that need
/// no quoting, else single- or double-quoted). [`ArrayJob::validate`] refuses NUL bytes, which
/// no shell word can hold.
pub fn shell_quote(s: &str) -> String {
    shlex::Quoter::new().allow_nul(true).quote(s).map(|w| w.into_owned()).unwrap_or_default()
}

fn check_name(flag: &str, v: &str) -> Result<(), SlurmError> {
    if v.is_empty() || v.len() > 200 || !v.chars().all(|c| c.is_ascii_alphanumeric() || "_.,-".contains(c)) {
        return Err(SlurmError::Invalid(format!(
            "--{flag} = {v:?} is malformed (allowed: 1 … 200 of A-Z a-z 0-9 _ . , -)"
        )));
    }
    Ok(())
}

impl ArrayJob {
    /// Checks every value (ranges named in the error).
    pub fn validate(&self) -> Result<(), SlurmError> {
        self.check_counts()?;
        self.check_texts()?;
        match &self.mode {
            Mode::Shard(s) => self.check_shards(s),
            Mode::Postgres => Ok(()),
        }
    }

    /// The counts and times: tasks, CPUs, array sizes, the margin and the wall time.
    fn check_counts(&self) -> Result<(), SlurmError> {
        let range = |flag: &str, v: u64, lo: u64, hi: u64| {
            if (lo..=hi).contains(&v) {
                Ok(())
            } else {
                Err(SlurmError::Invalid(format!("--{flag} = {v} is out of range (allowed: {lo} … {hi})")))
            }
        };
        range("tasks", self.tasks as u64, 1, 1_000_000)?;
        range("cpus-per-task", self.cpus_per_task as u64, 1, 1024)?;
        range("max-array-size", self.max_array_size as u64, 1, 4_000_001)?;
        if let Some(t) = self.throttle {
            range("throttle", t as u64, 1, 1_000_000)?;
        }
        range("margin", self.margin, SIGNAL_SECONDS, 86_400)?;
        if self.time < self.margin + 60 {
            return Err(SlurmError::Invalid(format!(
                "--time = {} is out of range (allowed: ≥ --margin + 60 s = {})",
                format_walltime(self.time),
                format_walltime(self.margin + 60)
            )));
        }
        Ok(())
    }

    /// The names, texts and paths the script holds, the database URL (no password in it) and the
    /// memory.
    fn check_texts(&self) -> Result<(), SlurmError> {
        if let Some(p) = &self.partition {
            check_name("partition", p)?;
        }
        if let Some(a) = &self.account {
            check_name("account", a)?;
        }
        if secrets::has_password(&self.db) {
            return Err(SlurmError::Invalid(format!(
                "--db = {}: the URL holds a password, which the script and Slurm's copy of it would keep \
                 in clear (allowed: a URL without a password; put the password in ~/.pgpass or the file \
                 named by PGPASSFILE, mode 0600, on every node; see docs/CLUSTER.md)",
                secrets::redact(&self.db)
            )));
        }
        let words = [
            ("campaign", self.campaign.clone()),
            ("db", self.db.clone()),
            ("data", self.data.display().to_string()),
            ("binary", self.binary.display().to_string()),
        ];
        if let Some((flag, v)) = words.iter().find(|(_, v)| v.contains('\0')) {
            return Err(SlurmError::Invalid(format!(
                "--{flag} = {v:?} is malformed (allowed: any text without a NUL byte)"
            )));
        }
        let log_dir = self.log_dir.display().to_string();
        if log_dir.chars().any(char::is_control) {
            return Err(SlurmError::Invalid(format!(
                "--log-dir = {log_dir:?} is malformed (allowed: a path without line breaks or other control characters)"
            )));
        }
        if let Some(q) = &self.qos {
            check_name("qos", q)?;
        }
        if let Some(c) = &self.constraint {
            check_constraint(c)?;
        }
        if self.campaign.chars().any(char::is_control) {
            return Err(SlurmError::Invalid(format!(
                "--campaign = {:?} is malformed (allowed: a name without NUL bytes, line breaks or other control characters)",
                self.campaign
            )));
        }
        if !(1..=1 << 30).contains(&self.mem.mib) {
            return Err(SlurmError::Invalid(format!(
                "--mem = {}M is out of range (allowed: 1M … 1024T; {})",
                self.mem.mib, self.mem.rule
            )));
        }
        if let Some(p) = &self.preamble {
            let shown = p.path.display().to_string();
            if shown.chars().any(char::is_control) {
                return Err(SlurmError::Invalid(format!(
                    "--preamble = {shown:?} is malformed (allowed: a path without line breaks or other control characters)"
                )));
            }
        }
        Ok(())
    }

    /// The shards of `--store shard`: absolute node-local scratch, one task per shard, indices
    /// below the largest array size.
    fn check_shards(&self, s: &ShardArray) -> Result<(), SlurmError> {
        let no_control = |flag: &str, v: &str| {
            if v.chars().any(char::is_control) {
                Err(SlurmError::Invalid(format!(
                    "--{flag} = {v:?} is malformed (allowed: a path without line breaks or other control characters)"
                )))
            } else {
                Ok(())
            }
        };
        no_control("shards", &s.dir.display().to_string())?;
        no_control("db", &self.db)?;
        if let Some(dir) = &s.scratch {
            no_control("scratch", &dir.display().to_string())?;
            if !dir.is_absolute() {
                return Err(SlurmError::Invalid(format!(
                    "--scratch = {}: not an absolute path (allowed: an absolute node-local directory, e.g. /local/scratch)",
                    dir.display()
                )));
            }
        }
        let Some(&last) = s.indices.last() else {
            return Err(SlurmError::Invalid(format!("--shards = {}: no shards", s.dir.display())));
        };
        if self.tasks != s.indices.len() {
            return Err(SlurmError::Invalid(format!(
                "--tasks = {} is out of range (allowed: with --store shard one task per shard: {})",
                self.tasks,
                s.indices.len()
            )));
        }
        if last >= self.max_array_size {
            return Err(SlurmError::Invalid(format!(
                "--max-array-size = {} is out of range (allowed: above the largest shard index {last}; split into \
                 at most {} shards)",
                self.max_array_size, self.max_array_size
            )));
        }
        Ok(())
    }

    /// The arrays to submit: the task count split by `MaxArraySize` (PostgreSQL), or the one
    /// array of the shard indices (shards).
    pub fn chunks(&self) -> Vec<String> {
        match &self.mode {
            Mode::Postgres => array_chunks(self.tasks, self.max_array_size, self.throttle),
            Mode::Shard(s) => vec![index_spec(&s.indices, self.throttle)],
        }
    }

    /// The script's first lines: the comment lines above the `#SBATCH` header, the header,
    /// strict mode and the preamble.
    fn header(&self, s: &mut String) {
        let chunks = self.chunks();
        self.comments(s, &chunks);
        self.sbatch_lines(s, &chunks);
        s.push_str("set -euo pipefail\n");
        if let Some(p) = &self.preamble {
            s.push_str(&format!(
                "# preamble, verbatim from {} (with `set -u` off: module systems read unset variables)\n",
                p.path.display()
            ));
            s.push_str("set +u\n");
            s.push_str(&p.text);
            if !p.text.ends_with('\n') {
                s.push('\n');
            }
            s.push_str("set -u\n# end of the preamble\n");
        }
    }

    /// What the script is and how it is submitted (and, for shards, merged).
    fn comments(&self, s: &mut String, chunks: &[String]) {
        s.push_str("#!/bin/bash\n");
        match &self.mode {
            Mode::Postgres => {
                s.push_str(&format!(
                    "# jamrheo {} worker array for campaign {}: {} tasks against PostgreSQL.\n",
                    env!("CARGO_PKG_VERSION"),
                    self.campaign,
                    self.tasks
                ));
                s.push_str(&format!(
                    "# MaxArraySize {}: {} array(s): {}\n",
                    self.max_array_size,
                    chunks.len(),
                    chunks.join(" ")
                ));
            }
            Mode::Shard(sh) => {
                s.push_str(&format!(
                    "# jamrheo {} node-local SQLite shard array for campaign {}: {} shards in {}.\n",
                    env!("CARGO_PKG_VERSION"),
                    self.campaign,
                    sh.indices.len(),
                    sh.dir.display()
                ));
                s.push_str(
                    "# Task i copies shard-<i>.db and shard-<i>.data/ to node-local storage, works every job in it\n\
                     # there and copies it back. When the array has finished, merge on the submit host:\n",
                );
                s.push_str(&format!(
                    "#   jamrheo shard merge --db {} --data {} {}/shard-*.db\n",
                    shell_quote(&self.db),
                    shell_quote(&self.data.display().to_string()),
                    shell_quote(&sh.dir.display().to_string())
                ));
            }
        }
    }

    /// The `#SBATCH` lines.
    fn sbatch_lines(&self, s: &mut String, chunks: &[String]) {
        let q = sbatch_quote;
        s.push_str(match self.mode {
            Mode::Postgres => "# Submit with `jamrheo slurm submit` (records the job ids), or by hand:\n",
            Mode::Shard(_) => "# Submit with `jamrheo slurm submit --store shard`, or by hand:\n",
        });
        for c in chunks {
            s.push_str(&format!("#   sbatch --array={c} THIS_SCRIPT\n"));
        }
        s.push_str(&format!("# --mem: {}\n", self.mem.rule));
        s.push_str(&format!("#SBATCH --job-name={}\n", q(&format!("jamrheo-{}", self.campaign))));
        s.push_str(&format!("#SBATCH --array={}\n", q(&chunks[0])));
        s.push_str(&format!("#SBATCH --ntasks={}\n", q("1")));
        s.push_str(&format!("#SBATCH --cpus-per-task={}\n", q(&self.cpus_per_task.to_string())));
        s.push_str(&format!("#SBATCH --mem={}\n", q(&format!("{}M", self.mem.mib))));
        s.push_str(&format!("#SBATCH --time={}\n", q(&format_walltime(self.time))));
        let options = [
            ("partition", &self.partition),
            ("account", &self.account),
            ("qos", &self.qos),
            ("constraint", &self.constraint),
        ];
        for (flag, value) in options {
            if let Some(v) = value {
                s.push_str(&format!("#SBATCH --{flag}={}\n", q(v)));
            }
        }
        s.push_str(&format!("#SBATCH --signal={}\n", q(&format!("B:USR1@{SIGNAL_SECONDS}"))));
        // `%` is a filename-pattern character of Slurm: a literal one in the directory is `%%`
        let log_dir = self.log_dir.display().to_string().replace('%', "%%");
        s.push_str(&format!("#SBATCH --output={}\n", q(&format!("{log_dir}/%x-%A_%a.out"))));
        s.push_str(&format!("#SBATCH --open-mode={}\n", q("append")));
    }

    /// The trap, the worker `command` in the background and the wait for it: afterwards `rc`
    /// holds its exit status. `say` is a shell function that prints a line of the task.
    fn run_worker(s: &mut String, command: &str) {
        s.push_str(&format!(
            r#"# claim until walltime − margin (counted from now, the start of the task); USR1 comes
# {SIGNAL_SECONDS} s before the end, SIGTERM on timeout, preemption or scancel: the worker then
# checkpoints its jobs, releases their leases and exits 0
CLAIM_SECONDS=$(( WALLTIME - MARGIN ))
worker=""
stop_worker() {{
  say "$1: checkpointing and releasing leases"
  if [ -n "$worker" ]; then kill -TERM "$worker" 2>/dev/null || true; fi
}}
trap 'stop_worker USR1' USR1
trap 'stop_worker TERM' TERM
trap 'stop_worker INT' INT
{command} &
worker=$!
rc=0
while :; do
  rc=0
  wait "$worker" || rc=$?
  # a trapped signal interrupts `wait` (status > 128): wait again until the worker is gone
  kill -0 "$worker" 2>/dev/null || break
done
say "worker exited with $rc"
"#
        ));
    }

    /// The sbatch script (the first array's `--array` in its header; `submit` passes each
    /// array's spec on the command line, which overrides it).
    pub fn render(&self) -> String {
        let mut s = String::new();
        self.header(&mut s);
        s.push_str(&format!("JAMRHEO={}\n", shell_quote(&self.binary.display().to_string())));
        s.push_str("THREADS=\"${SLURM_CPUS_PER_TASK:-1}\"\n");
        s.push_str(&format!("WALLTIME={}\nMARGIN={}\n", self.time, self.margin));
        match &self.mode {
            Mode::Postgres => self.render_postgres(&mut s),
            Mode::Shard(sh) => Self::render_shard(sh, &mut s),
        }
        s
    }

    fn render_postgres(&self, s: &mut String) {
        s.push_str(&format!("export JAMRHEO_DB={}\n", shell_quote(&self.db)));
        s.push_str(&format!("export JAMRHEO_DATA={}\n", shell_quote(&self.data.display().to_string())));
        if self.shared_fs {
            s.push_str("# the data directory is on a shared file system: no HDF5 file locks (one writer per file)\n");
            s.push_str("export HDF5_USE_FILE_LOCKING=FALSE\n");
        }
        s.push_str("# the tasks work this campaign's jobs only (and the inputs it shares)\n");
        s.push_str(&format!("CAMPAIGN={}\n", shell_quote(&self.campaign)));
        s.push_str("say() { echo \"jamrheo task ${SLURM_ARRAY_JOB_ID:-?}_${SLURM_ARRAY_TASK_ID:-?}: $*\"; }\n");
        Self::run_worker(
            s,
            r#""$JAMRHEO" work --threads "$THREADS" --stop-claiming-after "$CLAIM_SECONDS" --campaign="$CAMPAIGN""#,
        );
        s.push_str("exit \"$rc\"\n");
    }

    fn render_shard(sh: &ShardArray, s: &mut String) {
        s.push_str(&format!("SHARDS={}\n", shell_quote(&sh.dir.display().to_string())));
        match &sh.scratch {
            Some(d) => s.push_str(&format!("SCRATCH={}\n", shell_quote(&d.display().to_string()))),
            None => s.push_str("SCRATCH=\"${TMPDIR:-/tmp}\"\n"),
        }
        s.push_str(
            r#"TASK="${SLURM_ARRAY_TASK_ID:?not a Slurm array task (SLURM_ARRAY_TASK_ID is unset)}"
SHARD=$(printf 'shard-%03d' "$TASK")
LOCAL="$SCRATCH/jamrheo-${SLURM_ARRAY_JOB_ID:-0}-$TASK"
say() { echo "jamrheo task ${SLURM_ARRAY_JOB_ID:-?}_${TASK} ($SHARD): $*"; }
if [ ! -f "$SHARDS/$SHARD.db" ]; then say "no shard $SHARDS/$SHARD.db"; exit 1; fi
# 1. the shard to node-local storage, fresh: a consistent copy of its database (`jamrheo
# backup`: one snapshot, with what its write-ahead log holds) and its data directory
rm -rf "$LOCAL"
mkdir -p "$LOCAL"
"$JAMRHEO" backup --db "$SHARDS/$SHARD.db" --data "$SHARDS/$SHARD.data" "$LOCAL/$SHARD.db" >/dev/null
if [ -d "$SHARDS/$SHARD.data" ]; then cp -R "$SHARDS/$SHARD.data" "$LOCAL/$SHARD.data"; else mkdir "$LOCAL/$SHARD.data"; fi
say "working $SHARD in $LOCAL"
# 2. every job of the shard, there (a shard holds whole pieces of the graph: nothing else runs them)
"#,
        );
        Self::run_worker(
            s,
            r#""$JAMRHEO" work --db "$LOCAL/$SHARD.db" --data "$LOCAL/$SHARD.data" --threads "$THREADS" --stop-claiming-after "$CLAIM_SECONDS""#,
        );
        s.push_str(
            r#"# 3. back to $SHARDS: the data directory's files first (result files have names of their own),
# then a consistent copy of the database (`jamrheo backup`, with what a killed worker left in
# the write-ahead log) under a temporary name; the old database's write-ahead log and index
# go before it is renamed over the shard (they belong to the old file)
mkdir -p "$SHARDS/$SHARD.data"
cp -R "$LOCAL/$SHARD.data/." "$SHARDS/$SHARD.data/"
"$JAMRHEO" backup --db "$LOCAL/$SHARD.db" --data "$LOCAL/$SHARD.data" "$LOCAL/back.db" >/dev/null
cp "$LOCAL/back.db" "$SHARDS/.$SHARD.db.part"
rm -f "$SHARDS/$SHARD.db-wal" "$SHARDS/$SHARD.db-shm"
mv -f "$SHARDS/.$SHARD.db.part" "$SHARDS/$SHARD.db"
rm -rf "$LOCAL"
say "copied back to $SHARDS"
exit "$rc"
"#,
        );
    }
}

/// `--constraint`: node features (letters, digits, `_ . -`) joined by Slurm's operators
/// `& | , * [ ] ( ) :`, 1 … 1000 characters.
fn check_constraint(v: &str) -> Result<(), SlurmError> {
    if v.is_empty() || v.len() > 1000 || !v.chars().all(|c| c.is_ascii_alphanumeric() || "_.-&|,*[]():".contains(c)) {
        return Err(SlurmError::Invalid(format!(
            "--constraint = {v:?} is malformed (allowed: 1 … 1000 of A-Z a-z 0-9 _ . - and the operators & | , * [ ] ( ) :)"
        )));
    }
    Ok(())
}

/// Writes the script atomically, mode 0700 from its creation (readable and executable by its
/// owner only), flushed to disk before the rename.
pub fn write_script(path: &Path, text: &str) -> Result<(), SlurmError> {
    use std::io::Write;
    crate::io::atomic::replace_atomically(path, |tmp| {
        let mut options = std::fs::OpenOptions::new();
        options.write(true).create_new(true);
        #[cfg(unix)]
        {
            use std::os::unix::fs::OpenOptionsExt;
            options.mode(0o700);
        }
        let mut f = options.open(tmp)?;
        f.write_all(text.as_bytes())?;
        drop(f);
        // the umask may have taken bits away: set exactly 0700
        #[cfg(unix)]
        {
            use std::os::unix::fs::PermissionsExt;
            std::fs::set_permissions(tmp, std::fs::Permissions::from_mode(0o700))?;
        }
        Ok::<(), std::io::Error>(())
    })
    .map_err(|m| SlurmError::Io { path: path.display().to_string(), source: std::io::Error::other(m) })
}

/// `sbatch` on PATH, if any.
pub fn find_sbatch() -> Option<PathBuf> {
    let path = std::env::var_os("PATH")?;
    std::env::split_paths(&path).map(|d| d.join("sbatch")).find(|p| p.is_file())
}

/// Runs `sbatch --parsable --array=SPEC script` for one array; returns the Slurm job id.
pub fn sbatch(sbatch: &Path, script: &Path, array: &str) -> Result<String, SlurmError> {
    let fail = |message: String| SlurmError::Sbatch { array: array.to_string(), message };
    let o = Command::new(sbatch)
        .arg("--parsable")
        .arg(format!("--array={array}"))
        .arg(script)
        .output()
        .map_err(|e| fail(e.to_string()))?;
    let out = String::from_utf8_lossy(&o.stdout);
    if !o.status.success() {
        return Err(fail(format!("{} {}", o.status, String::from_utf8_lossy(&o.stderr).trim())));
    }
    // --parsable prints `jobid` or `jobid;cluster`
    let id = out.lines().last().unwrap_or("").split(';').next().unwrap_or("").trim().to_string();
    if id.is_empty() || !id.chars().all(|c| c.is_ascii_digit()) {
        return Err(fail(format!("no job id in its output {out:?}")));
    }
    Ok(id)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn walltimes_parse_and_format() {
        assert_eq!(parse_walltime("01:30:00").unwrap(), 5400);
        assert_eq!(parse_walltime("2-00:00:10").unwrap(), 172_810);
        assert_eq!(parse_walltime("90").unwrap(), 5400);
        assert_eq!(parse_walltime("10:05").unwrap(), 605);
        assert!(parse_walltime("1:61:00").is_err());
        assert!(parse_walltime("00:00:00").is_err());
        assert!(parse_walltime("abc").is_err());
        assert_eq!(format_walltime(172_810), "2-00:00:10");
        assert_eq!(format_walltime(5400), "01:30:00");
    }

    #[test]
    fn arrays_respect_the_max_size_and_the_throttle() {
        assert_eq!(array_chunks(2500, 1001, Some(100)), ["0-1000%100", "0-1000%100", "0-497%100"]);
        assert_eq!(array_chunks(3, 1001, Some(100)), ["0-2"]);
        assert_eq!(array_chunks(1, 1001, None), ["0"]);
        assert_eq!(array_chunks(5, 2, None), ["0-1", "0-1", "0"]);
    }

    #[test]
    fn shell_quoting_survives_quotes() {
        assert_eq!(shell_quote("big"), "big");
        for word in ["a'b", "my campaign", "it's \"quoted\" $HOME `x` \\", ""] {
            assert_eq!(shlex::split(&shell_quote(word)), Some(vec![word.to_string()]), "{word}");
        }
        assert_eq!(sbatch_quote(r#"a b"c\d"#), r#""a b\"c\\d""#);
    }

    fn job() -> ArrayJob {
        ArrayJob {
            campaign: "tiny".into(),
            db: "postgres://alice@db/jam".into(),
            data: PathBuf::from("/lustre/jam.data"),
            binary: PathBuf::from("/opt/jamrheo"),
            tasks: 4,
            cpus_per_task: 8,
            time: 7200,
            margin: 600,
            throttle: None,
            max_array_size: DEFAULT_MAX_ARRAY_SIZE,
            partition: None,
            account: None,
            qos: None,
            constraint: None,
            mem: Mem { mib: 4096, rule: "--mem 4G".into() },
            preamble: None,
            mode: Mode::Postgres,
            log_dir: PathBuf::from("/logs"),
            shared_fs: false,
        }
    }

    /// The `#SBATCH` lines of a script, in order.
    fn sbatch_lines(script: &str) -> Vec<&str> {
        script.lines().filter(|l| l.starts_with("#SBATCH ")).collect()
    }

    fn bash_n(script: &str) {
        let dir = tempfile::tempdir().unwrap();
        let file = dir.path().join("job.sbatch");
        std::fs::write(&file, script).unwrap();
        let check = Command::new("bash").arg("-n").arg(&file).output().unwrap();
        assert!(check.status.success(), "bash -n: {}\n{script}", String::from_utf8_lossy(&check.stderr));
    }

    #[test]
    fn every_site_flag_is_one_quoted_sbatch_line() {
        let plain = job();
        plain.validate().unwrap();
        assert_eq!(
            sbatch_lines(&plain.render()),
            [
                "#SBATCH --job-name=\"jamrheo-tiny\"",
                "#SBATCH --array=\"0-3\"",
                "#SBATCH --ntasks=\"1\"",
                "#SBATCH --cpus-per-task=\"8\"",
                "#SBATCH --mem=\"4096M\"",
                "#SBATCH --time=\"02:00:00\"",
                "#SBATCH --signal=\"B:USR1@300\"",
                "#SBATCH --output=\"/logs/%x-%A_%a.out\"",
                "#SBATCH --open-mode=\"append\"",
            ]
        );
        let site = ArrayJob {
            partition: Some("compute,long".into()),
            account: Some("phys-42".into()),
            qos: Some("normal".into()),
            constraint: Some("[rack1|rack2]&avx512".into()),
            ..job()
        };
        site.validate().unwrap();
        let script = site.render();
        let lines = sbatch_lines(&script);
        assert_eq!(
            lines[5..10],
            [
                "#SBATCH --time=\"02:00:00\"",
                "#SBATCH --partition=\"compute,long\"",
                "#SBATCH --account=\"phys-42\"",
                "#SBATCH --qos=\"normal\"",
                "#SBATCH --constraint=\"[rack1|rack2]&avx512\"",
            ]
        );
        assert!(script.contains("# --mem: --mem 4G\n"));
        bash_n(&script);
    }

    #[test]
    fn bad_site_flags_name_the_flag_and_what_is_allowed() {
        for (j, want) in [
            (ArrayJob { qos: Some("a b".into()), ..job() }, "--qos = \"a b\" is malformed (allowed: 1 … 200 of"),
            (ArrayJob { account: Some("".into()), ..job() }, "--account = \"\" is malformed"),
            (
                ArrayJob { constraint: Some("gpu\"; rm".into()), ..job() },
                "--constraint = \"gpu\\\"; rm\" is malformed (allowed: 1 … 1000 of A-Z a-z 0-9 _ . - and the operators",
            ),
            (ArrayJob { constraint: Some("a#b".into()), ..job() }, "--constraint = \"a#b\" is malformed"),
            (ArrayJob { mem: Mem { mib: 0, rule: String::new() }, ..job() }, "--mem = 0M is out of range"),
        ] {
            let e = j.validate().unwrap_err().to_string();
            assert!(e.starts_with(want), "{e} does not start with {want}");
            assert_eq!(e.lines().count(), 1);
        }
    }

    #[test]
    fn mem_parses_sizes_and_derives_from_the_largest_job() {
        assert_eq!(parse_mem("4G").unwrap().mib, 4096);
        assert_eq!(parse_mem("3500M").unwrap().mib, 3500);
        assert_eq!(parse_mem("1.5GiB").unwrap().mib, 1536);
        assert_eq!(parse_mem("1000000").unwrap().mib, 1, "bytes rounded up to a whole MiB");
        assert_eq!(parse_mem("1T").unwrap().mib, 1 << 20);
        for bad in ["", "50%", "-1G", "lots", "0", "2000T"] {
            let e = parse_mem(bad).unwrap_err().to_string();
            assert!(e.starts_with(&format!("--mem = {bad:?} is malformed (allowed:")), "{e}");
        }
        // (16 MiB + 4 × 64 KiB) × 1.25 = 20.3125 MiB → 21; (16 MiB + 8 × 3 GiB) × 1.25 = 30740 MiB
        assert_eq!(derived_mem_mib(65_536, 4), 21);
        assert_eq!(derived_mem_mib(3 << 30, 8), 30_740);
        // exact multiples stay: (16 MiB + 1 × 16 MiB) × 1.25 = 40 MiB
        assert_eq!(derived_mem_mib(16 << 20, 1), 40);
        // no overflow: a bound too large for any node is refused by name
        let huge = ArrayJob { mem: derived_mem(u64::MAX, 1024), ..job() };
        let e = huge.validate().unwrap_err().to_string();
        assert!(e.starts_with("--mem = 22517998136852500M is out of range (allowed: 1M … 1024T; derived: "), "{e}");
        let m = derived_mem(65_536, 4);
        assert_eq!(m.mib, 21);
        assert!(m.rule.contains("+ 4 × 64.0 KiB largest job estimate") && m.rule.contains("125 %"), "{}", m.rule);
    }

    #[test]
    fn the_largest_pending_estimate_follows_n_up_the_inputs() {
        // a modes job has no N of its own: it comes from the prepare job up its inputs
        let prepare = crate::engine::campaign::parse(
            "version = 1\nname = \"m\"\nn = 64\nseeds = [1]\n[step]\ndphi = [1e-2]\ngamma = [1e-3]\n[modes]\ndphi = [1e-2]\ngamma = [1e-3]\n",
            Path::new("m.toml"),
        )
        .unwrap();
        let jobs = crate::engine::graph::expand(&prepare);
        let rows: Vec<_> =
            jobs.iter().map(|j| (j.kind, j.key.as_str(), j.parameters.as_str(), j.inputs.as_slice(), true)).collect();
        // modes at N = 64: 6 × 8 B × 128² + 2048 B × 64
        assert_eq!(largest_pending_estimate(rows.clone()), 6 * 8 * 128 * 128 + 2048 * 64);
        // the modes job done: the rest are 2048 B × N
        let pending: Vec<_> = rows.iter().map(|r| (r.0, r.1, r.2, r.3, r.0 != JobKind::Modes)).collect();
        assert_eq!(largest_pending_estimate(pending), 2048 * 64);
        assert_eq!(largest_pending_estimate(Vec::new()), 0);
    }

    #[test]
    fn the_preamble_goes_verbatim_after_the_header_before_anything_runs() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("site.sh");
        std::fs::write(&path, "module purge\nmodule load hdf5/1.14 # the site's HDF5\nexport OMP_NUM_THREADS=1")
            .unwrap();
        let preamble = read_preamble(&path).unwrap();
        for mode in [Mode::Postgres, shard_mode()] {
            let tasks = if mode == Mode::Postgres { 4 } else { 3 };
            let j = ArrayJob { preamble: Some(preamble.clone()), mode, tasks, ..job() };
            j.validate().unwrap();
            let script = j.render();
            let lines: Vec<&str> = script.lines().collect();
            let last_sbatch = lines.iter().rposition(|l| l.starts_with("#SBATCH ")).unwrap();
            let first = lines.iter().position(|l| *l == "module purge").unwrap();
            assert_eq!(lines[last_sbatch + 1], "set -euo pipefail");
            assert!(lines[last_sbatch + 2].starts_with("# preamble, verbatim from "), "{}", lines[last_sbatch + 2]);
            assert_eq!(
                lines[first - 1..first + 5],
                [
                    "set +u",
                    "module purge",
                    "module load hdf5/1.14 # the site's HDF5",
                    "export OMP_NUM_THREADS=1",
                    "set -u",
                    "# end of the preamble"
                ]
            );
            let worker = lines.iter().position(|l| l.contains("\" work ")).unwrap();
            assert!(first > last_sbatch && first < worker);
            assert!(!lines[..first].iter().any(|l| l.starts_with("JAMRHEO=") || l.starts_with("export JAMRHEO")));
            bash_n(&script);
        }
        // unreadable, or with an #SBATCH line sbatch would ignore: one line naming the flag
        let e = read_preamble(&dir.path().join("missing.sh")).unwrap_err().to_string();
        assert!(e.starts_with("--preamble = ") && e.contains("missing.sh: cannot read: "), "{e}");
        std::fs::write(&path, "module load x\n  #SBATCH --mem=1G\n").unwrap();
        let e = read_preamble(&path).unwrap_err().to_string();
        assert!(e.contains("line 2 is an #SBATCH line"), "{e}");
        assert_eq!(e.lines().count(), 1);
    }

    fn shard_mode() -> Mode {
        Mode::Shard(ShardArray { dir: PathBuf::from("/home/a/my shards"), indices: vec![0, 1, 3], scratch: None })
    }

    #[test]
    fn the_shard_script_names_its_shards_scratch_and_merge() {
        let j = ArrayJob {
            db: "/home/a/sweep.db".into(),
            data: "/home/a/sweep.data".into(),
            mode: shard_mode(),
            tasks: 3,
            throttle: Some(2),
            ..job()
        };
        j.validate().unwrap();
        assert_eq!(j.chunks(), ["0-1,3%2"]);
        let script = j.render();
        bash_n(&script);
        assert_eq!(sbatch_lines(&script)[1], "#SBATCH --array=\"0-1,3%2\"");
        assert!(script.contains("SHARDS='/home/a/my shards'\n"), "{script}");
        assert!(script.contains("SCRATCH=\"${TMPDIR:-/tmp}\"\n"));
        assert!(script.contains(
            "#   jamrheo shard merge --db /home/a/sweep.db --data /home/a/sweep.data '/home/a/my shards'/shard-*.db\n"
        ));
        assert!(script.contains(r#""$JAMRHEO" work --db "$LOCAL/$SHARD.db" --data "$LOCAL/$SHARD.data" --threads "$THREADS" --stop-claiming-after "$CLAIM_SECONDS" &"#));
        assert!(!script.contains("HDF5_USE_FILE_LOCKING"), "node-local files keep their locks");
        let scratch = ArrayJob {
            mode: Mode::Shard(ShardArray {
                dir: "/s".into(),
                indices: vec![0],
                scratch: Some("/local/$USER x".into()),
            }),
            tasks: 1,
            ..j.clone()
        };
        scratch.validate().unwrap();
        assert!(scratch.render().contains("SCRATCH='/local/$USER x'\n"), "a literal path");
        for (bad, want) in [
            (
                ArrayJob { tasks: 2, ..j.clone() },
                "--tasks = 2 is out of range (allowed: with --store shard one task per shard: 3)",
            ),
            (
                ArrayJob { max_array_size: 3, ..j.clone() },
                "--max-array-size = 3 is out of range (allowed: above the largest shard index 3;",
            ),
            (
                ArrayJob {
                    mode: Mode::Shard(ShardArray { dir: "/s".into(), indices: vec![0], scratch: Some("tmp".into()) }),
                    tasks: 1,
                    ..j.clone()
                },
                "--scratch = tmp: not an absolute path",
            ),
        ] {
            let e = bad.validate().unwrap_err().to_string();
            assert!(e.starts_with(want), "{e}");
        }
        assert_eq!(index_spec(&[0, 1, 2, 5, 7, 8], None), "0-2,5,7-8");
        assert_eq!(index_spec(&[4], Some(1)), "4");
    }

    /// A campaign name and paths with spaces and quotes: the rendered script is valid bash, and
    /// bash reads back each value exactly.
    #[test]
    fn a_rendered_script_keeps_names_with_spaces_and_quotes() {
        let job = ArrayJob {
            campaign: "it's a \"test\"".into(),
            db: "postgres://host/my db".into(),
            data: PathBuf::from("/data/o'neil/run 1"),
            binary: PathBuf::from("/opt/jam rheo/jamrheo"),
            tasks: 3,
            cpus_per_task: 4,
            time: 3600,
            margin: 600,
            throttle: None,
            max_array_size: DEFAULT_MAX_ARRAY_SIZE,
            partition: None,
            account: None,
            qos: None,
            constraint: None,
            mem: derived_mem(2048 * 32, 4),
            preamble: None,
            mode: Mode::Postgres,
            log_dir: PathBuf::from("/logs"),
            shared_fs: false,
        };
        job.validate().unwrap();
        let script = job.render();
        let dir = tempfile::tempdir().unwrap();
        let file = dir.path().join("job.sbatch");
        std::fs::write(&file, &script).unwrap();
        let check = Command::new("bash").arg("-n").arg(&file).output().unwrap();
        assert!(check.status.success(), "bash -n: {}", String::from_utf8_lossy(&check.stderr));
        let assignments: String = script
            .lines()
            .filter(|l| {
                ["export JAMRHEO_DB=", "export JAMRHEO_DATA=", "JAMRHEO=", "CAMPAIGN="].iter().any(|p| l.starts_with(p))
            })
            .map(|l| format!("{l}\n"))
            .collect();
        let o = Command::new("bash")
            .arg("-c")
            .arg(format!("{assignments}printf '%s\\n' \"$CAMPAIGN\" \"$JAMRHEO_DB\" \"$JAMRHEO_DATA\" \"$JAMRHEO\""))
            .output()
            .unwrap();
        assert_eq!(
            String::from_utf8_lossy(&o.stdout),
            "it's a \"test\"\npostgres://host/my db\n/data/o'neil/run 1\n/opt/jam rheo/jamrheo\n"
        );
        let nul = ArrayJob { campaign: "a\0b".into(), ..job };
        assert!(nul.validate().unwrap_err().to_string().starts_with("--campaign = \"a\\0b\" is malformed"));
    }
}
