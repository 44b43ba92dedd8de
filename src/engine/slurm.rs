//! Slurm job arrays for one campaign on many nodes (`jamrheo slurm render | submit`).
//!
//! Every array task is one `jamrheo work` process against the shared PostgreSQL store: it
//! takes its threads from `SLURM_CPUS_PER_TASK`, claims jobs until its walltime minus a
//! margin, and on `--signal=B:USR1@300` (or the SIGTERM of a timeout, preemption or
//! `scancel`) the batch shell forwards SIGTERM to the worker, which checkpoints, releases its
//! leases and exits 0 — the task ends with 0 (preemption and timeouts are not failures).
//! Tasks are interchangeable (the store hands out the work), so an array larger than the
//! cluster's `MaxArraySize` is split into several arrays of at most that size, each with the
//! same throttle (`%N`). When the data directory is on a shared file system, HDF5 file
//! locking is turned off (`HDF5_USE_FILE_LOCKING=FALSE`; each file has one writer).
//!
//! Secrets: the script (and Slurm's spooled copy of it) is readable by whoever can read the
//! spool or the script's directory, so a database URL holding a password is refused
//! ([`crate::engine::secrets::has_password`]); the workers read the password from
//! `PGPASSFILE` or `~/.pgpass` on the nodes. The script is written mode 0700. Every value of
//! an `#SBATCH` line is double-quoted ([`sbatch_quote`]), as sbatch's own line parser reads it.

use super::secrets;
use super::store::sqlite::network_file_system_of;
use std::path::{Path, PathBuf};
use std::process::Command;
use thiserror::Error;

/// Seconds before the walltime at which Slurm sends USR1 to the batch shell.
pub const SIGNAL_SECONDS: u64 = 300;

/// Slurm's default `MaxArraySize` (indices 0 … 1000).
pub const DEFAULT_MAX_ARRAY_SIZE: usize = 1001;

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
        Ok(())
    }

    /// The arrays to submit.
    pub fn chunks(&self) -> Vec<String> {
        array_chunks(self.tasks, self.max_array_size, self.throttle)
    }

    /// The sbatch script (the first array's `--array` in its header; `submit` passes each
    /// array's spec on the command line, which overrides it).
    pub fn render(&self) -> String {
        let chunks = self.chunks();
        let mut s = String::new();
        s.push_str("#!/bin/bash\n");
        s.push_str(&format!(
            "# jamrheo {} worker array for campaign {}: {} tasks.\n",
            env!("CARGO_PKG_VERSION"),
            self.campaign,
            self.tasks
        ));
        s.push_str(&format!(
            "# MaxArraySize {}: {} array(s): {}\n# Submit with `jamrheo slurm submit` (records the job ids), or by hand:\n",
            self.max_array_size,
            chunks.len(),
            chunks.join(" ")
        ));
        for c in &chunks {
            s.push_str(&format!("#   sbatch --array={c} THIS_SCRIPT\n"));
        }
        let q = sbatch_quote;
        s.push_str(&format!("#SBATCH --job-name={}\n", q(&format!("jamrheo-{}", self.campaign))));
        s.push_str(&format!("#SBATCH --array={}\n", q(&chunks[0])));
        s.push_str(&format!("#SBATCH --ntasks={}\n", q("1")));
        s.push_str(&format!("#SBATCH --cpus-per-task={}\n", q(&self.cpus_per_task.to_string())));
        s.push_str(&format!("#SBATCH --time={}\n", q(&format_walltime(self.time))));
        if let Some(p) = &self.partition {
            s.push_str(&format!("#SBATCH --partition={}\n", q(p)));
        }
        if let Some(a) = &self.account {
            s.push_str(&format!("#SBATCH --account={}\n", q(a)));
        }
        s.push_str(&format!("#SBATCH --signal={}\n", q(&format!("B:USR1@{SIGNAL_SECONDS}"))));
        // `%` is a filename-pattern character of Slurm: a literal one in the directory is `%%`
        let log_dir = self.log_dir.display().to_string().replace('%', "%%");
        s.push_str(&format!("#SBATCH --output={}\n", q(&format!("{log_dir}/%x-%A_%a.out"))));
        s.push_str(&format!("#SBATCH --open-mode={}\n", q("append")));
        s.push_str("set -u\n");
        s.push_str(&format!("export JAMRHEO_DB={}\n", shell_quote(&self.db)));
        s.push_str(&format!("export JAMRHEO_DATA={}\n", shell_quote(&self.data.display().to_string())));
        if self.shared_fs {
            s.push_str("# the data directory is on a shared file system: no HDF5 file locks (one writer per file)\n");
            s.push_str("export HDF5_USE_FILE_LOCKING=FALSE\n");
        }
        s.push_str(&format!("JAMRHEO={}\n", shell_quote(&self.binary.display().to_string())));
        s.push_str("# the tasks work this campaign's jobs only (and the inputs it shares)\n");
        s.push_str(&format!("CAMPAIGN={}\n", shell_quote(&self.campaign)));
        s.push_str("THREADS=\"${SLURM_CPUS_PER_TASK:-1}\"\n");
        s.push_str(&format!("WALLTIME={}\nMARGIN={}\n", self.time, self.margin));
        s.push_str(&format!(
            r#"# claim until walltime − margin (counted from now, the start of the task); USR1 comes
# {SIGNAL_SECONDS} s before the end, SIGTERM on timeout, preemption or scancel: the worker then
# checkpoints its jobs, releases their leases and exits 0
CLAIM_SECONDS=$(( WALLTIME - MARGIN ))
worker=""
stop_worker() {{
  echo "jamrheo task ${{SLURM_ARRAY_JOB_ID:-?}}_${{SLURM_ARRAY_TASK_ID:-?}}: $1: checkpointing and releasing leases"
  if [ -n "$worker" ]; then kill -TERM "$worker" 2>/dev/null; fi
}}
trap 'stop_worker USR1' USR1
trap 'stop_worker TERM' TERM
trap 'stop_worker INT' INT
"$JAMRHEO" work --threads "$THREADS" --stop-claiming-after "$CLAIM_SECONDS" --campaign="$CAMPAIGN" &
worker=$!
rc=0
while :; do
  wait "$worker"
  rc=$?
  # a trapped signal interrupts `wait` (status > 128): wait again until the worker is gone
  kill -0 "$worker" 2>/dev/null || break
done
echo "jamrheo task ${{SLURM_ARRAY_JOB_ID:-?}}_${{SLURM_ARRAY_TASK_ID:-?}}: worker exited with $rc"
exit "$rc"
"#
        ));
        s
    }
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
