//! One style for every subcommand: the output format (`--format table|csv|json`, with
//! `--json` kept as its alias), the global `-q/--quiet` and `-v/--verbose`, kernel threads
//! (`-j/--threads`, all cores by default) and colours (off when `NO_COLOR` is set).

use anyhow::{bail, Result};
use jamrheo::analysis::tables::long_table;
pub use jamrheo::analysis::tables::{aligned, Format};
use serde::Serialize;
use std::ffi::OsStr;
use std::sync::atomic::{AtomicU8, Ordering};

/// `--format table|csv|json` and its alias `--json`.
#[derive(clap::Args, Clone, Debug)]
pub struct FormatArgs {
    /// Output format: table (aligned text), csv or json.
    #[arg(long, value_enum, default_value_t = Format::Table)]
    pub format: Format,
    /// The same as --format json.
    #[arg(long, hide = true, conflicts_with = "format")]
    pub json: bool,
}

impl FormatArgs {
    /// The format asked for.
    pub fn get(&self) -> Format {
        if self.json {
            Format::Json
        } else {
            self.format
        }
    }
}

/// Prints a command's result: JSON on one line, CSV as a long table `field,index,value` (one
/// row per number or text of the JSON, nested keys joined by `.`, positions in arrays in
/// `index`), or the command's own aligned `table`.
pub fn print<T: Serialize>(format: Format, value: &T, table: impl FnOnce()) -> Result<()> {
    match format {
        Format::Json => println!("{}", serde_json::to_string(value)?),
        Format::Csv => print!("{}", long_table(&serde_json::to_value(value)?).to_csv()),
        Format::Table => table(),
    }
    Ok(())
}

/// `-q/--quiet` and `-v/--verbose`, global: accepted by every subcommand.
#[derive(clap::Args, Clone, Copy, Debug)]
pub struct GlobalArgs {
    /// No progress bars and no information lines on stderr (results and errors still print).
    #[arg(short, long, global = true, conflicts_with = "verbose", help_heading = "Global options")]
    pub quiet: bool,
    /// Also a line on stderr for every job as it starts and ends.
    #[arg(short, long, global = true, help_heading = "Global options")]
    pub verbose: bool,
}

const QUIET: u8 = 0;
const NORMAL: u8 = 1;
const VERBOSE: u8 = 2;
static LEVEL: AtomicU8 = AtomicU8::new(NORMAL);

impl GlobalArgs {
    /// Sets the process's verbosity, and turns colours off where `NO_COLOR` asks.
    pub fn apply(&self) {
        let level = if self.quiet {
            QUIET
        } else if self.verbose {
            VERBOSE
        } else {
            NORMAL
        };
        LEVEL.store(level, Ordering::Relaxed);
        if !colours(std::env::var_os("NO_COLOR").as_deref()) {
            console::set_colors_enabled(false);
            console::set_colors_enabled_stderr(false);
        }
    }
}

/// Whether `--quiet` was given.
pub fn quiet() -> bool {
    LEVEL.load(Ordering::Relaxed) == QUIET
}

/// Whether `--verbose` was given.
pub fn verbose() -> bool {
    LEVEL.load(Ordering::Relaxed) == VERBOSE
}

/// Prints an information line on stderr, unless `--quiet`.
pub fn info(line: impl std::fmt::Display) {
    if !quiet() {
        eprintln!("{line}");
    }
}

/// Whether colours are on, given the value of `NO_COLOR`: off when it is set and not empty
/// (no-color.org).
pub fn colours(no_color: Option<&OsStr>) -> bool {
    no_color.is_none_or(|v| v.is_empty())
}

/// Kernel threads of `-j/--threads`: 1 … 1024; without the flag, every core.
pub fn threads(flag: Option<usize>) -> Result<usize> {
    let threads = flag.unwrap_or_else(|| std::thread::available_parallelism().map(|n| n.get()).unwrap_or(1));
    if !(1..=1024).contains(&threads) {
        bail!("--threads = {threads} is out of range (allowed: 1 … 1024)");
    }
    Ok(threads)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn no_color_turns_colours_off_unless_empty() {
        assert!(colours(None));
        assert!(colours(Some(OsStr::new(""))));
        assert!(!colours(Some(OsStr::new("1"))));
    }

    #[test]
    fn threads_default_to_every_core_and_refuse_zero() {
        let cores = std::thread::available_parallelism().unwrap().get();
        assert_eq!(threads(None).unwrap(), cores);
        assert_eq!(threads(Some(3)).unwrap(), 3);
        assert_eq!(threads(Some(0)).unwrap_err().to_string(), "--threads = 0 is out of range (allowed: 1 … 1024)");
        assert!(threads(Some(1025)).is_err());
    }
}

/// The walk over every subcommand's definition: one style across the command line.
#[cfg(test)]
mod walk {
    use clap::{Arg, Command, CommandFactory};

    /// Commands whose results have a format; `export` writes a long table, which has no
    /// aligned-text form: csv | json only.
    const FORMATTED: &[&str] = &[
        "fit",
        "verify",
        "inspect",
        "convert",
        "minimize",
        "aqs",
        "step",
        "prepare",
        "oscillatory",
        "modes",
        "submit",
        "plan",
        "protocols",
        "status",
        "query",
        "shard split",
        "shard merge",
        "export",
    ];
    const NO_TABLE: &[&str] = &["export"];

    /// Each quantity's one long name, and names it must not go by (aliases may keep them).
    const QUANTITIES: &[(&str, &[&str])] = &[
        ("strain", &["gamma", "step-strain", "gamma0"]),
        ("amplitude", &["gamma", "gamma0", "strain-amplitude"]),
        ("threads", &["jobs", "cores", "nthreads", "cpus"]),
        ("out", &["output", "output-dir", "dir"]),
        ("format", &["output-format"]),
    ];

    /// Every subcommand, nested ones too, by its path (`shard split`); not clap's own `help`.
    fn commands() -> Vec<(String, Command)> {
        let mut root = crate::Args::command();
        root.build();
        let mut all = Vec::new();
        let ours = |c: &&Command| c.get_name() != "help";
        let mut todo: Vec<(String, Command)> =
            root.get_subcommands().filter(ours).map(|c| (c.get_name().to_string(), c.clone())).collect();
        while let Some((path, c)) = todo.pop() {
            todo.extend(c.get_subcommands().filter(ours).map(|s| (format!("{path} {}", s.get_name()), s.clone())));
            all.push((path, c));
        }
        all.sort_by(|a, b| a.0.cmp(&b.0));
        all
    }

    fn long<'a>(c: &'a Command, name: &str) -> Option<&'a Arg> {
        c.get_arguments().find(|a| a.get_long() == Some(name))
    }

    fn help(a: &Arg) -> String {
        a.get_help().map(|h| h.to_string()).unwrap_or_default()
    }

    #[test]
    fn every_subcommand_has_quiet_and_verbose() {
        for (path, c) in commands() {
            assert_eq!(long(&c, "quiet").and_then(Arg::get_short), Some('q'), "{path}: -q/--quiet");
            assert_eq!(long(&c, "verbose").and_then(Arg::get_short), Some('v'), "{path}: -v/--verbose");
        }
    }

    #[test]
    fn every_formatted_output_takes_format_table_csv_json() {
        let all = commands();
        for (path, c) in &all {
            let format = long(c, "format");
            assert_eq!(
                format.is_some(),
                FORMATTED.contains(&path.as_str()),
                "{path}: --format exactly where output has a format"
            );
            let Some(format) = format else {
                assert!(long(c, "json").is_none(), "{path}: --json without --format");
                continue;
            };
            let values: Vec<String> = format.get_possible_values().iter().map(|v| v.get_name().to_string()).collect();
            if NO_TABLE.contains(&path.as_str()) {
                assert_eq!(values, ["csv", "json"], "{path}");
            } else {
                assert_eq!(values, ["table", "csv", "json"], "{path}");
                assert!(long(c, "json").is_some(), "{path}: --json kept as the alias of --format json");
            }
        }
        for name in FORMATTED {
            assert!(all.iter().any(|(p, _)| p == name), "{name} is a command");
        }
    }

    #[test]
    fn one_long_name_per_quantity() {
        let all = commands();
        for (path, c) in &all {
            for a in c.get_arguments() {
                for (name, others) in QUANTITIES {
                    assert!(
                        !others.contains(&a.get_long().unwrap_or("")),
                        "{path}: --{} should be --{name}",
                        a.get_long().unwrap_or("")
                    );
                }
                // the step strain and the oscillatory amplitude by their help text
                let h = help(a);
                if h.starts_with("Step strain") {
                    assert_eq!(a.get_long(), Some("strain"), "{path}: {h}");
                }
                if h.contains("amplitude γ0") {
                    assert_eq!(a.get_long(), Some("amplitude"), "{path}: {h}");
                }
            }
        }
        let find = |p: &str| all.iter().find(|(q, _)| q == p).map(|(_, c)| c.clone()).unwrap();
        let (step, oscillatory) = (find("step"), find("oscillatory"));
        assert!(help(long(&step, "strain").unwrap()).starts_with("Step strain"));
        assert!(help(long(&oscillatory, "amplitude").unwrap()).contains("amplitude γ0"));
        for (c, name) in [(&step, "strain"), (&oscillatory, "amplitude")] {
            let aliases: Vec<&str> = long(c, name).unwrap().get_all_aliases().unwrap_or_default();
            assert_eq!(aliases, ["gamma"], "--gamma still works");
        }
        assert_eq!(oscillatory.get_all_aliases().collect::<Vec<_>>(), ["oscillate"]);
        assert!(all.iter().all(|(p, _)| p != "oscillate"));
    }

    #[test]
    fn short_j_and_o_mean_threads_and_out_wherever_they_exist() {
        let mut threads = Vec::new();
        for (path, c) in commands() {
            for a in c.get_arguments() {
                match (a.get_long(), a.get_short()) {
                    (Some("threads"), s) => assert_eq!(s, Some('j'), "{path}: -j/--threads"),
                    (Some("out"), s) => assert_eq!(s, Some('o'), "{path}: -o/--out"),
                    (l, Some('j' | 'o')) => panic!("{path}: --{l:?} takes -j or -o"),
                    _ => {}
                }
                if a.get_long() == Some("threads") {
                    threads.push(path.clone());
                    // one default everywhere but `modes` (its eigenvalues' bits would depend on it)
                    let default = if path == "modes" { "default 1" } else { "default: all cores" };
                    assert!(help(a).contains(default), "{path}: {}", help(a));
                }
            }
        }
        for name in ["work", "run", "modes", "validate", "plan", "submit"] {
            assert!(threads.iter().any(|p| p == name), "{name} takes --threads");
        }
    }
}
