//! Atomic file replacement: write a sibling temporary file, fsync it, rename it over the
//! target, fsync the directory. A crash leaves either the old file or the complete new one.

use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};

static COUNTER: AtomicU64 = AtomicU64::new(0);

/// A fresh temporary sibling of `path`: `.{name}.tmp-{pid}-{k}`.
pub fn temporary_sibling(path: &Path) -> PathBuf {
    let name = path.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
    let k = COUNTER.fetch_add(1, Ordering::Relaxed);
    path.with_file_name(format!(".{name}.tmp-{}-{k}", std::process::id()))
}

/// Removes every temporary sibling of `path` (`.{name}.tmp-*`, any process's): what a writer
/// killed between creating its temporary and renaming it leaves behind. Call it only when no
/// live writer can be writing `path` (e.g. once the job that owns the file has finished).
pub fn remove_temporaries(path: &Path) -> std::io::Result<()> {
    let (Some(parent), Some(name)) = (path.parent(), path.file_name()) else { return Ok(()) };
    let parent = if parent.as_os_str().is_empty() { Path::new(".") } else { parent };
    let prefix = format!(".{}.tmp-", name.to_string_lossy());
    let entries = match std::fs::read_dir(parent) {
        Ok(entries) => entries,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(()),
        Err(e) => return Err(e),
    };
    for entry in entries {
        let entry = entry?;
        if entry.file_name().to_string_lossy().starts_with(&prefix) {
            match std::fs::remove_file(entry.path()) {
                Err(e) if e.kind() != std::io::ErrorKind::NotFound => return Err(e),
                _ => {}
            }
        }
    }
    Ok(())
}

/// What failed in [`replace_with`].
#[derive(Debug)]
pub enum ReplaceError<E> {
    /// The directory `path` would be in does not exist.
    NoParent(PathBuf),
    /// `write` failed on the temporary file (which is then removed).
    Write { tmp: PathBuf, error: E },
    /// Flushing the temporary file to disk, or renaming it over `path`, failed.
    Io { step: Step, tmp: PathBuf, error: std::io::Error },
}

/// The file-system steps of a replacement after the write.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Step {
    Sync,
    Rename,
}

impl<E: std::fmt::Display> std::fmt::Display for ReplaceError<E> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Self::NoParent(p) => write!(f, "parent directory {} does not exist", p.display()),
            Self::Write { error, .. } => write!(f, "{error}"),
            Self::Io { error, .. } => write!(f, "{error}"),
        }
    }
}

/// Runs `write` on a temporary sibling of `path`, then atomically replaces `path` with it:
/// the temporary file is flushed to disk, renamed over `path`, and the directory flushed (best
/// effort). On any error the temporary file is removed. The one atomic write of the crate and
/// the command line: every file written whole goes through here.
pub fn replace_with<E>(path: &Path, write: impl FnOnce(&Path) -> Result<(), E>) -> Result<(), ReplaceError<E>> {
    let parent = match path.parent() {
        Some(p) if !p.as_os_str().is_empty() => p.to_path_buf(),
        _ => PathBuf::from("."),
    };
    if !parent.is_dir() {
        return Err(ReplaceError::NoParent(parent));
    }
    let tmp = temporary_sibling(path);
    let io = |step, error| ReplaceError::Io { step, tmp: tmp.clone(), error };
    let result = write(&tmp)
        .map_err(|error| ReplaceError::Write { tmp: tmp.clone(), error })
        .and_then(|()| std::fs::File::open(&tmp).and_then(|f| f.sync_all()).map_err(|e| io(Step::Sync, e)))
        .and_then(|()| std::fs::rename(&tmp, path).map_err(|e| io(Step::Rename, e)));
    if result.is_err() {
        let _ = std::fs::remove_file(&tmp);
        return result;
    }
    if let Ok(dir) = std::fs::File::open(&parent) {
        let _ = dir.sync_all();
    }
    Ok(())
}

/// [`replace_with`], its error as a message.
pub fn replace_atomically<E: std::fmt::Display>(
    path: &Path,
    write: impl FnOnce(&Path) -> Result<(), E>,
) -> Result<(), String> {
    replace_with(path, write).map_err(|e| e.to_string())
}

/// Writes `bytes` as the whole of `path` ([`replace_with`]); the error names the path.
pub fn write(path: &Path, bytes: &[u8]) -> Result<(), String> {
    replace_atomically(path, |tmp| std::fs::write(tmp, bytes)).map_err(|m| format!("{}: {m}", path.display()))
}
