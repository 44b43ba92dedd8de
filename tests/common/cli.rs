//! The real `jamrheo` binary run as a user would. HDF5's file locking is off in every child:
//! the test harness forks while other test threads hold HDF5 files open (see `.ci/test`).

use super::BIN;
use std::ffi::OsStr;
use std::path::Path;
use std::process::{Command, Output};

/// `jamrheo` with HDF5 file locking off, ready for arguments.
pub fn command() -> Command {
    let mut c = Command::new(BIN);
    c.env("HDF5_USE_FILE_LOCKING", "FALSE");
    c
}

/// Runs `jamrheo ARGS` to its end.
pub fn jamrheo(args: &[&str]) -> Output {
    command().args(args).output().expect("jamrheo runs")
}

/// Runs `jamrheo ARGS` on the job database `db` (`JAMRHEO_DB`).
pub fn jamrheo_on(args: &[&str], db: impl AsRef<OsStr>) -> Output {
    command().args(args).env("JAMRHEO_DB", db).output().expect("jamrheo runs")
}

/// Runs `jamrheo ARGS` in the directory `dir` with no database or data directory from the
/// environment (the defaults a user gets in that directory).
pub fn jamrheo_in(dir: &Path, args: &[&str]) -> Output {
    command()
        .args(args)
        .current_dir(dir)
        .env_remove("JAMRHEO_DB")
        .env_remove("JAMRHEO_DATA")
        .output()
        .expect("jamrheo runs")
}
