//! `jamrheo completions bash|zsh|fish|…` (clap_complete) and `jamrheo man [-o DIR]`
//! (clap_mangen): both generated from the command line's own definition.

use anyhow::{Context, Result};
use clap_complete::Shell;
use std::io::Write;
use std::path::PathBuf;

/// `jamrheo completions` flags.
#[derive(clap::Args, Clone, Debug)]
pub struct CompletionsArgs {
    /// The shell.
    #[arg(value_enum)]
    pub shell: Shell,
}

/// `jamrheo man` flags.
#[derive(clap::Args, Clone, Debug)]
pub struct ManArgs {
    /// Write `jamrheo.1` and one `jamrheo-COMMAND.1` per command into this directory (created
    /// if missing) instead of printing `jamrheo.1`.
    #[arg(short, long)]
    pub out: Option<PathBuf>,
}

/// Prints the completion script of `a.shell` for `cmd`.
pub fn completions(mut cmd: clap::Command, a: &CompletionsArgs) -> Result<()> {
    let name = cmd.get_name().to_string();
    // generated whole, then written: a closed stdout loses it quietly (clap_complete would panic)
    let mut script = Vec::new();
    clap_complete::generate(a.shell, &mut cmd, name, &mut script);
    write_stdout(&script)
}

/// Writes `bytes` to stdout; a reader that went away (a closed pipe) is no error.
fn write_stdout(bytes: &[u8]) -> Result<()> {
    match std::io::stdout().lock().write_all(bytes) {
        Err(e) if e.kind() != std::io::ErrorKind::BrokenPipe => Err(e.into()),
        _ => Ok(()),
    }
}

/// Prints the man page of `cmd`, or writes the pages of it and its commands into `a.out`.
pub fn man(cmd: clap::Command, a: &ManArgs) -> Result<()> {
    match &a.out {
        None => {
            let mut page = Vec::new();
            clap_mangen::Man::new(cmd).render(&mut page)?;
            write_stdout(&page)?;
        }
        Some(dir) => {
            std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
            clap_mangen::generate_to(cmd, dir).with_context(|| format!("writing man pages into {}", dir.display()))?;
            super::style::info(format!("man pages → {}", dir.display()));
        }
    }
    Ok(())
}
