//! The names of a job's files in the data directory (its result per attempt, its checkpoint)
//! and the clean-up of what a succeeded job left beside its recorded result.

use std::path::Path;

/// The result file of one attempt at a job (relative to the data directory): named by the
/// job's key and the lease epoch of the claim (`ab/abcd….e3.h5`), so each attempt writes its
/// own file and `complete` records which one. A fenced-out holder (its lease expired and the
/// job claimed again) can only ever rename its own attempt's file into place, never touch
/// the bytes another attempt recorded.
pub fn result_file(key: &str, epoch: i64) -> String {
    format!("{}/{key}.e{epoch}.h5", &key[..2])
}

/// Whether `rel` is the name [`result_file`] gives an attempt at job `key` (any epoch), or the
/// name of the files of earlier versions (`ab/abcd….h5`, one per job).
pub fn is_result_file_of(key: &str, rel: &str) -> bool {
    if key.len() < 2 || !key.bytes().all(|b| b.is_ascii_alphanumeric()) {
        return false;
    }
    let Some(name) = rel.strip_prefix(&key[..2]).and_then(|r| r.strip_prefix('/')) else { return false };
    let Some(rest) = name.strip_prefix(key) else { return false };
    match rest.strip_prefix(".e").and_then(|r| r.strip_suffix(".h5")) {
        Some(epoch) => !epoch.is_empty() && epoch.bytes().all(|b| b.is_ascii_digit()) && !epoch.starts_with('0'),
        None => rest == ".h5",
    }
}

/// The checkpoint of a job (relative to the data directory).
pub fn checkpoint_file(key: &str) -> String {
    format!("{}/{key}.checkpoint.h5", &key[..2])
}

/// Removes what a succeeded job left beside its recorded result in `data_dir`: its
/// checkpoint, the temporaries of checkpoint or result writes (a worker killed between
/// recording a result and cleaning up, or while writing), and the result files of its other
/// attempts (a fenced-out holder's). `recorded` gives a succeeded job's recorded result path
/// (relative), `None` for any other job, whose files are never touched (a live writer may own
/// them). Returns the count.
pub fn remove_leftovers_of_succeeded(data_dir: &Path, recorded: impl Fn(&str) -> Option<String>) -> usize {
    let mut removed = 0;
    let Ok(shards) = std::fs::read_dir(data_dir) else { return 0 };
    for shard in shards.flatten().filter(|e| e.file_type().is_ok_and(|t| t.is_dir())) {
        let Ok(files) = std::fs::read_dir(shard.path()) else { continue };
        let prefix = shard.file_name().to_string_lossy().into_owned();
        for file in files.flatten() {
            let name = file.file_name().to_string_lossy().into_owned();
            let key = name.trim_start_matches('.').split('.').next().unwrap_or_default();
            let Some(kept) = recorded(key) else { continue };
            let rel = format!("{prefix}/{name}");
            let leftover = name.ends_with(".checkpoint.h5")
                || name.contains(".tmp-")
                || (is_result_file_of(key, &rel) && rel != kept);
            if leftover && std::fs::remove_file(file.path()).is_ok() {
                removed += 1;
            }
        }
    }
    removed
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn leftovers_of_succeeded_jobs_are_removed_and_nothing_else() {
        let dir = tempfile::tempdir().unwrap();
        let (done, running) = ("ab".repeat(32), "ac".repeat(32));
        let shard = dir.path().join("ab");
        std::fs::create_dir_all(&shard).unwrap();
        let files = [
            format!("{done}.checkpoint.h5"),
            format!(".{done}.checkpoint.h5.tmp-4242-15"),
            format!(".{done}.e2.h5.tmp-4242-16"),
            format!("{done}.e3.h5"),
            format!("{running}.checkpoint.h5"),
            format!(".{running}.checkpoint.h5.tmp-4242-17"),
            format!("{done}.e2.h5"),
            format!("{running}.e1.h5"),
        ];
        for f in &files {
            std::fs::write(shard.join(f), b"x").unwrap();
        }
        let recorded = result_file(&done, 3);
        assert_eq!(remove_leftovers_of_succeeded(dir.path(), |k| (k == done).then(|| recorded.clone())), 4);
        let mut left: Vec<String> =
            std::fs::read_dir(&shard).unwrap().map(|e| e.unwrap().file_name().to_string_lossy().into_owned()).collect();
        left.sort();
        assert_eq!(left, vec![files[5].clone(), files[3].clone(), files[4].clone(), files[7].clone()]);
    }

    #[test]
    fn result_files_are_named_per_attempt() {
        let key = "ab".repeat(32);
        assert_eq!(result_file(&key, 7), format!("ab/{key}.e7.h5"));
        assert!(is_result_file_of(&key, &result_file(&key, 7)));
        assert!(is_result_file_of(&key, &format!("ab/{key}.h5")), "the one name of earlier versions");
        let other = "ac".repeat(32);
        for bad in [
            result_file(&other, 7),
            format!("ab/{key}.e.h5"),
            format!("ab/{key}.e07.h5"),
            format!("ab/{key}.e7.h5.tmp-1-2"),
            format!("ab/{key}.checkpoint.h5"),
            format!("ac/{key}.e7.h5"),
            format!("ab/x/{key}.e7.h5"),
            format!("ab/{key}.e7.h5/x"),
        ] {
            assert!(!is_result_file_of(&key, &bad), "{bad}");
        }
    }
}
