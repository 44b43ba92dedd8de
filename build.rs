//! Records the git commit of the build and whether the work tree had uncommitted changes
//! (`VERGEN_GIT_SHA`, `VERGEN_GIT_DIRTY`, read by `io::results::build_git_commit`), through
//! `vergen-gitcl` (the `git` command line). Outside a git checkout, or without `git`, vergen
//! emits a placeholder and the program reports the commit as "unknown".

use vergen_gitcl::{Emitter, GitclBuilder};

fn main() {
    let emitted = GitclBuilder::default()
        .sha(false)
        .dirty(true)
        .build()
        .map_err(|e| e.to_string())
        .and_then(|gitcl| {
            Emitter::default().add_instructions(&gitcl).and_then(|e| e.emit()).map_err(|e| e.to_string())
        });
    if let Err(e) = emitted {
        // never fail a build for want of version information
        println!("cargo:warning=git provenance unavailable: {e}");
    }
}
