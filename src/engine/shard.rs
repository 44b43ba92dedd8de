//! Shards for sites without a database server (`jamrheo shard split | merge`).
//!
//! `split` exports the unfinished jobs of a store into K self-contained SQLite shards: each
//! shard holds whole connected pieces of the pending graph (a job and its pending inputs are
//! never in different shards), the succeeded inputs those jobs read (rows, scalars and result
//! files, copied into the shard's data directory), the checkpoints of interrupted jobs, and
//! the campaigns that list them. Pieces go to the least-loaded shard, largest first. A shard
//! is an ordinary database: copy `shard-NNN.db` and `shard-NNN.data/` to a node-local disk
//! and run `jamrheo work --db shard-NNN.db` there.
//!
//! `merge` brings the succeeded jobs of shards back: their result files are copied into the
//! main data directory (temporary file + rename) and the jobs are marked succeeded with their
//! scalars, provenance and attempts; jobs already succeeded in the main store are left alone,
//! so merging twice changes nothing. Jobs a shard did not finish stay pending in the main store.
//!
//! A shard comes back from another machine, so merge trusts none of its paths: every result
//! path must be the job's own result file name (`worker::result_file` of its key, some
//! epoch), relative and below both data directories, without `..` and without a symbolic
//! link on the way ([`contained`]), a regular file with one name (no FIFO, device or hard
//! link) that opens whole and holds the job's key (`verify::check_result_file`); one that is
//! not refuses the whole shard before anything is copied or recorded. Each copied file is flushed to disk (`fsync`), renamed into place,
//! and its directory flushed too (and every directory created for it), before the job is
//! recorded as succeeded: a crash after the merge never leaves a succeeded job without its file.

use super::store::sqlite::SqliteStore;
use super::store::{Export, JobRow, JobState, Operations, Store, StoreError};
use super::verify::check_result_file;
use super::worker::{checkpoint_file, is_result_file_of};
use std::collections::{BTreeMap, HashMap};
use std::path::{Component, Path, PathBuf};
use thiserror::Error;

/// Failures of split and merge.
#[derive(Debug, Error)]
pub enum ShardError {
    #[error(transparent)]
    Store(#[from] StoreError),
    #[error("{path}: {source}")]
    Io { path: String, source: std::io::Error },
    #[error("{0}")]
    Invalid(String),
}

fn io(path: &Path) -> impl FnOnce(std::io::Error) -> ShardError + '_ {
    move |source| ShardError::Io { path: path.display().to_string(), source }
}

/// One shard written by [`split`].
#[derive(Clone, Debug, serde::Serialize)]
pub struct ShardInfo {
    /// The shard database.
    pub path: PathBuf,
    /// Jobs to run in it.
    pub jobs: usize,
    /// Succeeded inputs copied with it.
    pub inputs: usize,
    /// Files copied into its data directory (result files of inputs, checkpoints).
    pub files: usize,
}

/// What [`merge`] did for one shard.
#[derive(Clone, Debug, serde::Serialize)]
pub struct MergeInfo {
    pub path: PathBuf,
    /// Jobs marked succeeded in the main store.
    pub merged: usize,
    /// Result files copied.
    pub files: usize,
    /// Jobs of the shard per state (what it did not finish stays pending in the main store).
    pub states: BTreeMap<String, usize>,
}

/// Path of shard `i` in `dir`.
pub fn shard_path(dir: &Path, i: usize) -> PathBuf {
    dir.join(format!("shard-{i:03}.db"))
}

/// Flushes a file or directory to disk.
fn sync(path: &Path) -> Result<(), ShardError> {
    std::fs::File::open(path).and_then(|f| f.sync_all()).map_err(io(path))?;
    #[cfg(test)]
    tests::SYNCED.with(|s| s.borrow_mut().push(path.to_path_buf()));
    Ok(())
}

/// Creates the directories from `dir` up to the first existing one, flushing each new
/// directory's parent (so the new entries survive a crash).
fn create_dirs(dir: &Path) -> Result<(), ShardError> {
    if dir.as_os_str().is_empty() || dir.is_dir() {
        return Ok(());
    }
    if let Some(parent) = dir.parent() {
        create_dirs(parent)?;
    }
    match std::fs::create_dir(dir) {
        Ok(()) => {}
        Err(e) if e.kind() == std::io::ErrorKind::AlreadyExists && dir.is_dir() => return Ok(()),
        Err(e) => return Err(io(dir)(e)),
    }
    match dir.parent() {
        Some(p) if !p.as_os_str().is_empty() => sync(p),
        _ => sync(Path::new(".")),
    }
}

/// Copies `from` to `to` durably: the directories it needs created (each new entry flushed),
/// then `crate::io::atomic::replace_with` (a temporary file beside `to`, flushed, renamed over
/// `to`, `to`'s directory flushed).
fn copy_file(from: &Path, to: &Path) -> Result<(), ShardError> {
    use crate::io::atomic::{replace_with, ReplaceError};
    let dir = match to.parent() {
        Some(p) if !p.as_os_str().is_empty() => p.to_path_buf(),
        _ => PathBuf::from("."),
    };
    create_dirs(&dir)?;
    replace_with(to, |tmp| std::fs::copy(from, tmp).map(drop)).map_err(|e| match e {
        ReplaceError::Write { error, .. } => io(from)(error),
        ReplaceError::Io { error, .. } => io(to)(error),
        e @ ReplaceError::NoParent(_) => ShardError::Invalid(format!("{}: {e}", to.display())),
    })
}

/// `rel` below `root`: refused unless `rel` is relative, made of plain names only (no `..`,
/// no root, no `.` tricks) and no existing component below `root` is a symbolic link; a path
/// that does not exist yet (the destination) is checked as far as it exists.
pub fn contained(root: &Path, rel: &str) -> Result<PathBuf, String> {
    let path = Path::new(rel);
    let plain = rel.split('/').all(|name| !name.is_empty() && name != "." && name != "..")
        && path.components().all(|c| matches!(c, Component::Normal(_)));
    if !plain {
        return Err("not a relative path of plain names (absolute, `..` or empty)".into());
    }
    let mut at = root.to_path_buf();
    for c in path.components() {
        at.push(c);
        match std::fs::symlink_metadata(&at) {
            Ok(m) if m.file_type().is_symlink() => return Err(format!("{} is a symbolic link", at.display())),
            Ok(_) => {}
            Err(_) => break, // not there yet: nothing below it can be a link
        }
    }
    Ok(root.join(path))
}

/// Groups the pending jobs of `rows` into connected pieces (through pending inputs); returns
/// the pieces as lists of row indices, largest first, then in id order.
fn pieces(rows: &[JobRow]) -> Vec<Vec<usize>> {
    let index: HashMap<&str, usize> = rows.iter().enumerate().map(|(i, r)| (r.key.as_str(), i)).collect();
    let mut parent: Vec<usize> = (0..rows.len()).collect();
    fn find(p: &mut [usize], mut i: usize) -> usize {
        while p[i] != i {
            p[i] = p[p[i]];
            i = p[i];
        }
        i
    }
    for (i, r) in rows.iter().enumerate().filter(|(_, r)| r.state == JobState::Pending) {
        for input in &r.inputs {
            if let Some(&j) = index.get(input.as_str()) {
                if rows[j].state == JobState::Pending {
                    let (a, b) = (find(&mut parent, i), find(&mut parent, j));
                    parent[a.max(b)] = a.min(b);
                }
            }
        }
    }
    let mut groups: BTreeMap<usize, Vec<usize>> = BTreeMap::new();
    for i in (0..rows.len()).filter(|&i| rows[i].state == JobState::Pending) {
        let root = find(&mut parent, i);
        groups.entry(root).or_default().push(i);
    }
    let mut out: Vec<Vec<usize>> = groups.into_values().collect();
    out.sort_by_key(|g| (std::cmp::Reverse(g.len()), g[0]));
    out
}

/// Splits the unfinished jobs of `main` (data in `main_data`) into at most `parts` shards in
/// `out` (`shard-000.db` …; none may exist yet). Shards without work are not written.
pub async fn split(main: &Store, main_data: &Path, out: &Path, parts: usize) -> Result<Vec<ShardInfo>, ShardError> {
    if !(1..=10_000).contains(&parts) {
        return Err(ShardError::Invalid(format!("--parts = {parts} is out of range (allowed: 1 … 10000)")));
    }
    for i in 0..parts {
        let p = shard_path(out, i);
        if p.exists() || p.with_extension("data").exists() {
            return Err(ShardError::Invalid(format!(
                "{}: exists already (merge and remove old shards first)",
                p.display()
            )));
        }
    }
    let Export { campaigns, jobs: rows } = main.export_unfinished().await?;
    let index: HashMap<&str, usize> = rows.iter().enumerate().map(|(i, r)| (r.key.as_str(), i)).collect();
    // pieces to the least-loaded shard, largest first
    let mut load = vec![0usize; parts];
    let mut members: Vec<Vec<usize>> = vec![Vec::new(); parts];
    for piece in pieces(&rows) {
        let target = (0..parts).min_by_key(|&i| (load[i], i)).unwrap_or(0);
        load[target] += piece.len();
        members[target].extend(piece);
    }
    std::fs::create_dir_all(out).map_err(io(out))?;
    let mut written = Vec::new();
    for (i, pending) in members.into_iter().enumerate().filter(|(_, m)| !m.is_empty()) {
        let path = shard_path(out, i);
        let result = write_shard(&path, main_data, &campaigns, &rows, &index, pending).await;
        match result {
            Ok(info) => written.push(info),
            Err(e) => {
                // nothing half-written: remove this shard (the earlier ones are complete)
                for suffix in ["db", "db-wal", "db-shm"] {
                    let _ = std::fs::remove_file(path.with_extension(suffix));
                }
                let _ = std::fs::remove_dir_all(path.with_extension("data"));
                return Err(e);
            }
        }
    }
    Ok(written)
}

async fn write_shard(
    path: &Path,
    main_data: &Path,
    campaigns: &[super::store::CampaignRow],
    rows: &[JobRow],
    index: &HashMap<&str, usize>,
    mut pending: Vec<usize>,
) -> Result<ShardInfo, ShardError> {
    pending.sort_unstable();
    // the succeeded inputs these jobs read
    let mut inputs: Vec<usize> = pending
        .iter()
        .flat_map(|&i| rows[i].inputs.iter())
        .filter_map(|k| index.get(k.as_str()).copied())
        .filter(|&j| rows[j].state == JobState::Succeeded)
        .collect();
    inputs.sort_unstable();
    inputs.dedup();
    let mut all: Vec<usize> = inputs.iter().chain(pending.iter()).copied().collect();
    all.sort_unstable(); // export order = id order: inputs first
    let selected: Vec<JobRow> = all.iter().map(|&i| rows[i].clone()).collect();
    let names: std::collections::HashSet<&str> =
        selected.iter().flat_map(|r| r.campaigns.iter().map(String::as_str)).collect();
    let camps: Vec<_> = campaigns.iter().filter(|c| names.contains(c.name.as_str())).cloned().collect();
    let data = path.with_extension("data");
    let mut files = 0;
    for &j in &inputs {
        if let Some(rel) = &rows[j].result_path {
            let from = main_data.join(rel);
            if !from.exists() {
                return Err(ShardError::Invalid(format!(
                    "{}: result file of input {} is missing",
                    from.display(),
                    &rows[j].key[..12]
                )));
            }
            copy_file(&from, &data.join(rel))?;
            files += 1;
        }
    }
    for &i in &pending {
        let rel = checkpoint_file(&rows[i].key);
        let from = main_data.join(&rel);
        if from.exists() {
            copy_file(&from, &data.join(&rel))?;
            files += 1;
        }
    }
    let store = SqliteStore::open(path).await?;
    let imported = store.import_rows(&camps, &selected).await;
    store.close().await;
    imported?;
    Ok(ShardInfo { path: path.to_path_buf(), jobs: pending.len(), inputs: inputs.len(), files })
}

/// Where the result file of succeeded shard job `r` is copied from (in the shard's `data`)
/// and to (in `main_data`), once every check passed: the job's own result file name, below
/// both data directories, a regular file of its own (no FIFO to block on, no device, no hard
/// link to a file outside the shard) whose job key is the job's. Any other refuses the whole
/// shard (`shard`: its path, for the message).
fn checked_copy(shard: &Path, data: &Path, main_data: &Path, r: &JobRow) -> Result<(PathBuf, PathBuf), ShardError> {
    let refuse = |rel: &str, why: String| {
        ShardError::Invalid(format!(
            "{}: job {}: result path {rel:?} is refused: {why} (allowed: the job's own result file \
             `<key[0..2]>/<key>.e<epoch>.h5` below the data directory, a regular file holding the job's key, \
             without `..` or links); nothing merged from this shard",
            shard.display(),
            &r.key[..12.min(r.key.len())]
        ))
    };
    let Some(rel) = &r.result_path else {
        return Err(refuse("", "a succeeded job without a result file".into()));
    };
    // the job's own name: never another job's file (the destination is overwritten)
    if !is_result_file_of(&r.key, rel) {
        return Err(refuse(rel, "not the name of this job's result file".into()));
    }
    let from = contained(data, rel).map_err(|why| refuse(rel, why))?;
    let to = contained(main_data, rel).map_err(|why| refuse(rel, why))?;
    let meta = std::fs::symlink_metadata(&from).map_err(|e| refuse(rel, e.to_string()))?;
    if !meta.file_type().is_file() {
        return Err(refuse(rel, "not a regular file (a FIFO, device, directory or link)".into()));
    }
    if std::os::unix::fs::MetadataExt::nlink(&meta) != 1 {
        return Err(refuse(rel, "a hard link (a file with other names)".into()));
    }
    check_result_file(&from, &r.kind, &r.key).map_err(|why| refuse(rel, why))?;
    Ok((from, to))
}

/// Merges the succeeded jobs of each shard into `main` (data in `main_data`).
pub async fn merge(main: &Store, main_data: &Path, shards: &[PathBuf]) -> Result<Vec<MergeInfo>, ShardError> {
    let mut out = Vec::new();
    for path in shards {
        if !path.is_file() {
            return Err(ShardError::Invalid(format!("{}: no such shard database", path.display())));
        }
        let shard = SqliteStore::open(path).await?;
        let done = shard.export_succeeded().await;
        let jobs = shard.jobs().await;
        shard.close().await;
        let (done, jobs) = (done?, jobs?);
        let mut states: BTreeMap<String, usize> = BTreeMap::new();
        for j in &jobs {
            *states.entry(j.state.to_string()).or_default() += 1;
        }
        let main_states: HashMap<String, JobState> = main.jobs().await?.into_iter().map(|j| (j.key, j.state)).collect();
        let data = path.with_extension("data");
        // every path checked before anything is copied: a bad one refuses the whole shard
        let mut wanted = Vec::new();
        let mut copies = Vec::new();
        for r in done {
            match main_states.get(&r.key) {
                None | Some(JobState::Succeeded | JobState::Running) => continue,
                Some(_) => {}
            }
            copies.push(checked_copy(path, &data, main_data, &r)?);
            wanted.push(r);
        }
        let mut files = 0;
        for (from, to) in &copies {
            copy_file(from, to)?;
            files += 1;
        }
        let merged = main.merge_succeeded(&wanted).await?;
        out.push(MergeInfo { path: path.clone(), merged, files, states });
    }
    Ok(out)
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;
    use std::cell::RefCell;

    thread_local! {
        /// Paths flushed by [`sync`] on this thread, in order.
        pub(crate) static SYNCED: RefCell<Vec<PathBuf>> = const { RefCell::new(Vec::new()) };
    }

    #[test]
    fn result_paths_outside_the_data_directory_are_refused() {
        let dir = tempfile::tempdir().unwrap();
        let root = dir.path().join("data");
        std::fs::create_dir_all(root.join("aqs")).unwrap();
        assert_eq!(contained(&root, "aqs/x.h5").unwrap(), root.join("aqs/x.h5"));
        assert_eq!(contained(&root, "new/dir/x.h5").unwrap(), root.join("new/dir/x.h5"));
        for bad in ["../x.h5", "aqs/../../x.h5", "/etc/passwd", "", "./x.h5", "aqs/./x.h5"] {
            assert!(contained(&root, bad).is_err(), "{bad:?} refused");
        }
        // a link inside the data directory pointing out of it, as a directory or as the file
        std::os::unix::fs::symlink(dir.path(), root.join("escape")).unwrap();
        std::os::unix::fs::symlink(dir.path().join("secret"), root.join("aqs/link.h5")).unwrap();
        let e = contained(&root, "escape/x.h5").unwrap_err();
        assert!(e.contains("symbolic link"), "{e}");
        assert!(contained(&root, "aqs/link.h5").is_err());
    }

    #[test]
    fn a_copied_file_and_every_directory_it_needed_are_flushed_before_it_counts() {
        let dir = tempfile::tempdir().unwrap();
        let from = dir.path().join("from.h5");
        std::fs::write(&from, b"result").unwrap();
        let root = dir.path().join("main");
        std::fs::create_dir(&root).unwrap();
        let to = root.join("step/ab/x.h5");
        SYNCED.with(|s| s.borrow_mut().clear());
        copy_file(&from, &to).unwrap();
        assert_eq!(std::fs::read(&to).unwrap(), b"result");
        let synced = SYNCED.with(|s| s.borrow().clone());
        // the new directories' entries (the file and its directory: `io::atomic`)
        assert_eq!(synced, vec![root.clone(), root.join("step")]);
        let left: Vec<_> = std::fs::read_dir(root.join("step/ab")).unwrap().map(|e| e.unwrap().file_name()).collect();
        assert_eq!(left, ["x.h5"], "no temporary file left");
    }
}
