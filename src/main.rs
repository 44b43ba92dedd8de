//! The `jamrheo` command line: parses arguments and dispatches to `cli::*` (ripgrep style:
//! `main` only maps `run`'s `anyhow::Result` to an exit code and a one-line error; argument
//! errors are clap's, in full, with exit 2; README "Exit codes").

/// `println!` that never panics: a closed standard output (`jamrheo status | head -1`, a reader
/// that went away) loses what is printed after it, quietly; the command goes on to its own exit
/// status (README, "Exit codes"). Defined before the modules, so it is the one they use.
macro_rules! println {
    ($($t:tt)*) => {{
        use std::io::Write as _;
        let _ = writeln!(std::io::stdout().lock(), $($t)*);
    }};
}

/// `print!` that never panics (see `println!`).
macro_rules! print {
    ($($t:tt)*) => {{
        use std::io::Write as _;
        let _ = write!(std::io::stdout().lock(), $($t)*);
    }};
}

/// `eprintln!` that never panics: a closed standard error (`… 2>&1 | tee log` and tee killed)
/// loses the line, quietly.
macro_rules! eprintln {
    ($($t:tt)*) => {{
        use std::io::Write as _;
        let _ = writeln!(std::io::stderr().lock(), $($t)*);
    }};
}

/// `eprint!` that never panics (see `eprintln!`).
#[allow(unused_macros)]
macro_rules! eprint {
    ($($t:tt)*) => {{
        use std::io::Write as _;
        let _ = write!(std::io::stderr().lock(), $($t)*);
    }};
}

mod cli;

use clap::{CommandFactory, FromArgMatches, Parser, Subcommand};
use std::path::PathBuf;
use std::process::ExitCode;

/// Rheology of jammed soft-disc packings: prepare, minimise and inspect packings.
#[derive(Parser)]
#[command(name = "jamrheo", version, long_version = jamrheo::io::results::long_version(), about)]
struct Args {
    #[command(flatten)]
    global: cli::style::GlobalArgs,
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Recompute and print the observables of a packing file.
    Inspect {
        /// Packing file (HDF5, docs/packing-format.md).
        file: PathBuf,
        #[command(flatten)]
        output: cli::style::FormatArgs,
    },
    /// Convert configurations between packing files (.h5), LAMMPS data files (.data, .lmp) and
    /// extended XYZ (.xyz), or write a result file's configurations as extended XYZ.
    Convert(cli::convert::Options),
    /// Minimise a packing with FIRE and write the minimum.
    #[command(allow_negative_numbers = true)]
    Minimize(cli::minimize::Options),
    /// Quasi-static shear G_qs(γ) of a packing (strain steps + FIRE at fixed strain).
    #[command(allow_negative_numbers = true)]
    Aqs {
        /// Input packing file.
        packing: PathBuf,
        /// Largest strain γ, in (0, 10].
        #[arg(long, alias = "gamma-max", default_value_t = 0.1)]
        strain_max: f64,
        /// Result file (HDF5).
        #[arg(short, long)]
        out: PathBuf,
        #[command(flatten)]
        output: cli::style::FormatArgs,
    },
    /// Step-strain relaxation G(t), E(t), F(t), δr(t) of a packing (overdamped, Euler or RKC).
    #[command(allow_negative_numbers = true)]
    Step {
        /// Input packing file.
        packing: PathBuf,
        /// Step strain γ, 0 < |γ| ≤ 10.
        #[arg(long = "strain", alias = "gamma")]
        gamma: f64,
        /// Longest time simulated (units t0), ≥ dt.
        #[arg(long)]
        t_max: Option<f64>,
        /// Euler time step (units t0), in (0, 0.5]; with RKC, the spacing of the first samples.
        #[arg(long)]
        dt: Option<f64>,
        #[command(flatten)]
        integrator: cli::step::IntegratorArgs,
        /// Result file (HDF5).
        #[arg(short, long)]
        out: PathBuf,
        #[command(flatten)]
        output: cli::style::FormatArgs,
    },
    /// Train jammed packings (section II): find φJ for one seed, write packings at φJ + δφ.
    #[command(allow_negative_numbers = true)]
    Prepare(cli::prepare::Options),
    /// Oscillatory shear γ0 sin(ωt) to the stationary state (section III): G', G'', harmonics.
    #[command(allow_negative_numbers = true, alias = "oscillate")]
    Oscillatory(cli::oscillatory::Options),
    /// Vibrational analysis (Appendix B): Hessian modes, ρ(λ), D(Ω), G_aff, G_qs, G*(ω); with
    /// --step, A(λ), B(λ) and the harmonic ΔG(t), ΔE(t) of a step strain.
    Modes(cli::modes::Options),
    /// List the protocols: each one's campaign table and its keys, grid axes, input, and the
    /// series and scalars its results hold.
    Protocols {
        #[command(flatten)]
        output: cli::style::FormatArgs,
        /// Print the rows of docs/engine.md's table of campaign keys instead.
        #[arg(long)]
        markdown: bool,
    },
    /// Validate a campaign file and add its new jobs to the database (JSON: {"campaign", "jobs",
    /// "new_jobs"}).
    Submit {
        /// Campaign file (TOML, version = 1; see campaigns/).
        file: PathBuf,
        #[command(flatten)]
        db: cli::db::DbArgs,
        #[command(flatten)]
        memory: cli::submit::MemoryArgs,
        #[command(flatten)]
        output: cli::style::FormatArgs,
        #[command(flatten)]
        revise: cli::submit::ReviseArgs,
        /// Print the plan (`jamrheo plan`) and write nothing.
        #[arg(long)]
        dry_run: bool,
        /// With --dry-run: kernel threads of the wall-time estimate (default: all cores).
        #[arg(short = 'j', long, requires = "dry_run")]
        threads: Option<usize>,
    },
    /// What a campaign would cost, writing nothing: jobs per protocol (done, shared, new),
    /// core-hours, wall time on K threads, memory per job.
    Plan(cli::plan::PlanArgs),
    /// A tidy long table of every scalar result of a campaign (CSV or JSON), per seed or
    /// aggregated over seeds.
    Export(cli::export::ExportArgs),
    /// Result-file paths of a campaign's jobs matching a protocol and filters.
    Find(cli::find::FindArgs),
    /// Fit a power law to a CSV curve (columns x, y, optional se) by the project's window
    /// rules: slope, window, SE, points, or why the curve was refused.
    Fit(cli::fit::FitArgs),
    /// Run jobs from the database until none remain (exit 1 if any failed; SIGTERM/SIGUSR1:
    /// checkpoint and exit 0; SIGINT: checkpoint and exit 130).
    Work(cli::work::WorkArgs),
    /// Counts per state and protocol, throughput, ETA, failures (JSON: {"states", "kinds", …}).
    Status {
        #[command(flatten)]
        db: cli::db::DbArgs,
        /// Only the jobs of this campaign (repeatable: one report each).
        #[arg(long = "campaign", value_name = "NAME")]
        campaigns: Vec<String>,
        #[command(flatten)]
        output: cli::style::FormatArgs,
    },
    /// A consistent copy of the SQLite job database in a new file, taken beside running
    /// workers (restore: put it in the database's place while nothing has it open).
    Backup {
        #[command(flatten)]
        db: cli::db::DbArgs,
        /// The new file to write the copy to.
        out: std::path::PathBuf,
    },
    /// Requeue expired leases and retryable failures.
    Resume {
        #[command(flatten)]
        db: cli::db::DbArgs,
        /// Times a job may lose its worker before it is dead.
        #[arg(long, env = "JAMRHEO_MAX_CRASHES", hide_env_values = true, default_value_t = 5)]
        max_crashes: i64,
        /// Requeue only the retryable failures of this campaign (repeatable).
        #[arg(long = "campaign", value_name = "NAME")]
        campaigns: Vec<String>,
    },
    /// Cancel the unfinished jobs of a campaign.
    Cancel {
        #[command(flatten)]
        db: cli::db::DbArgs,
        /// The campaign (repeatable).
        #[arg(long = "campaign", value_name = "NAME")]
        campaigns: Vec<String>,
        /// Every campaign.
        #[arg(long, conflicts_with = "campaigns")]
        all: bool,
    },
    /// Requeue failed and dead jobs and unblock their dependants.
    Retry {
        #[command(flatten)]
        db: cli::db::DbArgs,
        /// Requeue failed (and dead) jobs.
        #[arg(long)]
        failed: bool,
        /// Only the jobs of this campaign (repeatable).
        #[arg(long = "campaign", value_name = "NAME")]
        campaigns: Vec<String>,
    },
    /// Check the result file of every succeeded job (opens whole, holds the job's key); with
    /// --repair, requeue the damaged ones and the jobs that used them (exit 1: damage found and
    /// not repaired).
    Verify(cli::verify::VerifyArgs),
    /// Aggregated results of a campaign: moduli, averaged curves or fits (table, CSV, JSON).
    Query(cli::query::QueryArgs),
    /// Draw one of the paper's figures from a campaign (SVG, PDF or PNG; its numbers as CSV).
    Plot(cli::plot::PlotArgs),
    /// Write a self-contained HTML report of a campaign (figures, tables, fits, status).
    Report(cli::report::ReportArgs),
    /// Run (or resume) the validation campaign and regenerate docs/VALIDATION.md with its figures.
    Validate(cli::validate::ValidateArgs),
    /// Slurm job arrays of workers on many nodes (a PostgreSQL store, or node-local SQLite shards; docs/CLUSTER.md).
    #[command(subcommand)]
    Slurm(Box<cli::slurm::SlurmCommand>),
    /// Node-local SQLite shards of the pending jobs, and merging their results back.
    #[command(subcommand)]
    Shard(cli::shard::ShardCommand),
    /// Submit a campaign, work until it is done and print the aggregated moduli table.
    Run {
        /// Campaign file (TOML).
        file: PathBuf,
        #[command(flatten)]
        work: cli::work::WorkArgs,
        #[command(flatten)]
        memory: cli::submit::MemoryArgs,
        #[command(flatten)]
        revise: cli::submit::ReviseArgs,
    },
    /// Print a shell's completion script (bash, zsh, fish, elvish, powershell; see the README).
    Completions(cli::manual::CompletionsArgs),
    /// Print the man page (roff), or write one page per command into a directory with -o.
    Man(cli::manual::ManArgs),
}

fn run(args: Args) -> anyhow::Result<()> {
    match args.command {
        Command::Inspect { file, output } => cli::inspect::run(&file, output.get()),
        Command::Convert(o) => cli::convert::run(&o),
        Command::Minimize(o) => cli::minimize::run(&o),
        Command::Protocols { output, markdown } => cli::protocols::run(output.get(), markdown),
        Command::Aqs { packing, strain_max, out, output } => cli::aqs::run(&packing, strain_max, &out, output.get()),
        Command::Step { packing, gamma, t_max, dt, integrator, out, output } => {
            cli::step::run(&packing, gamma, t_max, dt, &integrator, &out, output.get())
        }
        Command::Prepare(o) => cli::prepare::run(&o),
        Command::Oscillatory(o) => cli::oscillatory::run(&o),
        Command::Modes(o) => cli::modes::run(&o),
        Command::Submit { file, db, output, dry_run: true, threads, .. } => {
            cli::plan::run(&cli::plan::PlanArgs { file, db, threads, output })
        }
        Command::Submit { file, db, memory, revise, output, .. } => {
            cli::submit::run(&file, &db, &memory, &revise, output.get())
        }
        Command::Plan(a) => cli::plan::run(&a),
        Command::Export(a) => cli::export::run(&a),
        Command::Find(a) => cli::find::run(&a),
        Command::Fit(a) => cli::fit::run(&a),
        Command::Work(a) => cli::work::run(&a),
        Command::Status { db, campaigns, output } => cli::status::run(&db, &campaigns, output.get()),
        Command::Backup { db, out } => cli::backup::run(&db, &out),
        Command::Resume { db, max_crashes, campaigns } => cli::resume::run(&db, max_crashes, &campaigns),
        Command::Cancel { db, campaigns, all } => cli::cancel::run(&db, &campaigns, all),
        Command::Retry { db, failed, campaigns } => cli::retry::run(&db, failed, &campaigns),
        Command::Run { file, work, memory, revise } => cli::run::run(&file, &work, &memory, &revise),
        Command::Verify(a) => cli::verify::run(&a),
        Command::Query(a) => cli::query::run(&a),
        Command::Plot(a) => cli::plot::run(&a),
        Command::Report(a) => cli::report::run(&a),
        Command::Validate(a) => cli::validate::run(&a),
        Command::Slurm(c) => cli::slurm::run(&c),
        Command::Shard(c) => cli::shard::run(&c),
        Command::Completions(a) => cli::manual::completions(Args::command(), &a),
        Command::Man(a) => cli::manual::man(Args::command(), &a),
    }
}

/// The `--db` values of a command line (the flag, or `JAMRHEO_DB`), at every level of
/// subcommands.
fn database_values(m: &clap::ArgMatches, out: &mut Vec<String>) {
    // as given (on the command line or in JAMRHEO_DB), before `--db`'s value parser made it a
    // location
    if let Ok(Some(raw)) = m.try_get_raw("db") {
        out.extend(raw.map(|v| v.to_string_lossy().into_owned()));
    }
    if let Some((_, sub)) = m.subcommand() {
        database_values(sub, out);
    }
}

fn main() -> ExitCode {
    let parsed = Args::command().try_get_matches().and_then(|m| {
        let mut dbs = Vec::new();
        database_values(&m, &mut dbs);
        Args::from_arg_matches(&m).map(|a| (a, dbs))
    });
    let args = match parsed {
        Ok((args, dbs)) => {
            // before anything is opened or created: no file name or message holds a password
            if let Some(m) = dbs.iter().find_map(|db| jamrheo::engine::secrets::misread_location(db)) {
                eprintln!("error: {m}");
                return ExitCode::FAILURE;
            }
            args
        }
        Err(e) if !e.use_stderr() => {
            // --help and --version
            let _ = e.print();
            return ExitCode::SUCCESS;
        }
        Err(e) => {
            // in full, as clap writes it: the error, usage, "did you mean", possible values
            let _ = e.print();
            return ExitCode::from(2);
        }
    };
    args.global.apply();
    match run(args) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => match e.downcast_ref::<cli::ExitWith>() {
            Some(x) => {
                eprintln!("{}", x.message);
                ExitCode::from(x.code)
            }
            None => {
                eprintln!("error: {}", jamrheo::io::error_line(e.as_ref()));
                ExitCode::FAILURE
            }
        },
    }
}
