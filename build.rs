//! Records the git commit of the build and whether the work tree had uncommitted changes, as
//! `JAMRHEO_GIT_COMMIT` and `JAMRHEO_GIT_DIRTY` (read by `io::results::build_git_commit`), from
//! the `git` command line (`git rev-parse HEAD`, `git status --porcelain`). Outside a git
//! checkout, or without `git`, both are left unset and the program reports "unknown".
//! (vergen-gitcl does the same, but its proc-macro build dependencies change the features of
//! `syn` and rebuild every dependency of the crate.)

use std::process::Command;

fn git(args: &[&str]) -> Option<String> {
    let out = Command::new("git").args(args).output().ok()?;
    out.status.success().then(|| String::from_utf8_lossy(&out.stdout).trim().to_string())
}

fn main() {
    // rerun when HEAD moves (a worktree's .git is a file naming its git directory) or an
    // index write records a change of the work tree
    let mut watched = vec!["HEAD".to_string(), "index".to_string()];
    watched.extend(git(&["symbolic-ref", "-q", "HEAD"]));
    for name in watched {
        if let Some(path) = git(&["rev-parse", "--git-path", &name]) {
            println!("cargo:rerun-if-changed={path}");
        }
    }
    println!("cargo:rerun-if-changed=build.rs");
    if let Some(sha) = git(&["rev-parse", "HEAD"]) {
        println!("cargo:rustc-env=JAMRHEO_GIT_COMMIT={sha}");
        let dirty = git(&["status", "--porcelain", "--untracked-files=no"]).map(|s| !s.is_empty()).unwrap_or(false);
        println!("cargo:rustc-env=JAMRHEO_GIT_DIRTY={dirty}");
    }
}
