//! This host as the engine sees it: its identity (host name, boot, PID namespace, a process's
//! start time, whether it is alive) and the environmental faults a job's own error names (the
//! file system, not the job, at fault), and fresh nonces. Probes of `/proc`, the C library
//! and std only: no state.

use std::hash::{BuildHasher, Hasher};
use std::path::Path;

/// A fresh 64-bit nonce: std's per-thread random hash keys, advanced at every call (what tells
/// apart two workers of one process, or the retry streams of two calls).
pub fn nonce() -> u64 {
    let mut h = std::collections::hash_map::RandomState::new().build_hasher();
    h.write_u64(0x6a61_6d72);
    h.finish()
}

/// This host's name.
pub fn hostname() -> String {
    let mut buf = [0u8; 256];
    // SAFETY: buf is writable for its length.
    let rc = unsafe { libc::gethostname(buf.as_mut_ptr() as *mut libc::c_char, buf.len()) };
    if rc != 0 {
        return "unknown".into();
    }
    let end = buf.iter().position(|&b| b == 0).unwrap_or(buf.len());
    String::from_utf8_lossy(&buf[..end]).into_owned()
}

/// Start time of process `pid` in clock ticks since boot (`/proc/pid/stat` field 22), or
/// `None` when no such process exists.
pub fn process_start(pid: i64) -> Option<i64> {
    let stat = std::fs::read_to_string(format!("/proc/{pid}/stat")).ok()?;
    // the command name (field 2) is parenthesised and may contain spaces
    let rest = &stat[stat.rfind(')')? + 2..];
    rest.split_whitespace().nth(19)?.parse().ok()
}

/// Whether the worker process (pid, start time) is still alive on this host.
pub fn process_alive(pid: i64, start: i64) -> bool {
    if !Path::new("/proc/self/stat").exists() {
        return true; // cannot tell: rely on lease expiry
    }
    process_start(pid) == Some(start)
}

/// The kernel's boot id (empty when unknown).
pub fn boot_id() -> String {
    std::fs::read_to_string("/proc/sys/kernel/random/boot_id").map(|s| s.trim().to_string()).unwrap_or_default()
}

/// This process's PID namespace, e.g. `pid:[4026531836]` (empty when unknown).
pub fn pid_namespace() -> String {
    std::fs::read_link("/proc/self/ns/pid").map(|p| p.to_string_lossy().into_owned()).unwrap_or_default()
}

/// The environmental faults a job's own error can name: the file system, not the job, is at
/// fault, so the worker pauses instead of charging the job (errno, its name, and the C
/// library's text of it, which `std::io::Error` and HDF5's message chain quote).
pub const ENVIRONMENTAL: [(i32, &str, &str); 6] = [
    (libc::ENOSPC, "ENOSPC", "No space left on device"),
    (libc::EDQUOT, "EDQUOT", "Disk quota exceeded"),
    (libc::EROFS, "EROFS", "Read-only file system"),
    (libc::EACCES, "EACCES", "Permission denied"),
    (libc::EPERM, "EPERM", "Operation not permitted"),
    (libc::EIO, "EIO", "Input/output error"),
];

/// The environmental fault a job's error `message` names, as `NAME: text` (`ENOSPC: No space
/// left on device`), or `None`: read from the error itself — an `os error N` of Rust's I/O
/// errors, an `errno = N` of HDF5's message chain, or the C library's text of one of
/// [`ENVIRONMENTAL`] — never from a probe of the directory (a probe may succeed where the job's
/// own write failed: a few kilobytes left, one unwritable subdirectory).
pub fn environmental_fault(message: &str) -> Option<String> {
    let numbers = |tag: &str| -> Vec<i32> {
        message
            .match_indices(tag)
            .filter_map(|(i, _)| {
                let digits: String = message[i + tag.len()..].chars().take_while(char::is_ascii_digit).collect();
                digits.parse().ok()
            })
            .collect()
    };
    let errnos: Vec<i32> = numbers("os error ").into_iter().chain(numbers("errno = ")).collect();
    ENVIRONMENTAL
        .iter()
        .find(|(errno, _, text)| errnos.contains(errno) || message.contains(text))
        .map(|(_, name, text)| format!("{name}: {text}"))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn environmental_faults_are_read_from_the_jobs_own_error() {
        let enospc = std::io::Error::from_raw_os_error(libc::ENOSPC);
        for (message, want) in [
            (format!("creating /d/ab: {enospc}"), Some("ENOSPC: No space left on device")),
            (
                "checkpoint /d/ab/x.checkpoint.h5: H5Dwrite(): can't write data: file write failed: time = Sun Dec \
                 20 15:46:01 2026, filename = '/d/ab/.x.tmp-1-2', file descriptor = 9, errno = 122, error message = \
                 'Disk quota exceeded', buf = 0x1"
                    .to_string(),
                Some("EDQUOT: Disk quota exceeded"),
            ),
            (
                "unable to open file: name = '/d/ab/x.h5', errno = 13, flags = 13".into(),
                Some("EACCES: Permission denied"),
            ),
            ("reading /d/ab/x.h5: Input/output error".into(), Some("EIO: Input/output error")),
            (format!("{}", std::io::Error::from_raw_os_error(libc::EROFS)), Some("EROFS: Read-only file system")),
            ("unable to open file: name = '/d/x.h5', errno = 2, error message = 'No such file'".into(), None),
            ("FIRE did not converge after 100000 steps".into(), None),
            ("os error 130".into(), None),
        ] {
            assert_eq!(environmental_fault(&message).as_deref(), want, "{message}");
        }
    }
}
