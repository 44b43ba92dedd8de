//! The `jamrheo` command line: parses arguments and dispatches to `cli::*` (ripgrep style:
//! `main` only maps `run`'s `anyhow::Result` to an exit code and a one-line error).

mod cli;

use clap::{Parser, Subcommand};
use std::path::PathBuf;
use std::process::ExitCode;

/// Rheology of jammed soft-disc packings: prepare, minimise and inspect packings.
#[derive(Parser)]
#[command(name = "jamrheo", version, about)]
struct Args {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Recompute and print the observables of a packing file.
    Inspect {
        /// Packing file (HDF5, docs/packing-format.md).
        file: PathBuf,
        /// Print JSON instead of a table.
        #[arg(long)]
        json: bool,
    },
    /// Minimise a packing with FIRE and write the minimum.
    #[command(allow_negative_numbers = true)]
    Minimize {
        /// Input packing file.
        file: PathBuf,
        /// Output packing file (written atomically).
        #[arg(long)]
        out: PathBuf,
        /// Treat the shear strain as a degree of freedom (Appendix A): residual stress → 0.
        #[arg(long)]
        shear_stabilize: bool,
        /// Convergence threshold on the mean |F| (units ε/D_S), in (0, 1].
        #[arg(long, default_value_t = 1e-14)]
        tolerance: f64,
        /// Iteration cap, ≥ 1.
        #[arg(long, default_value_t = 20_000_000)]
        max_iterations: u64,
        /// Print JSON.
        #[arg(long)]
        json: bool,
    },
    /// Train jammed packings (section II): find φJ for one seed, write packings at φJ + δφ.
    #[command(allow_negative_numbers = true)]
    Prepare {
        /// Number of particles N (16 … 4194304).
        #[arg(long)]
        n: usize,
        /// Sample seed (PCG-64).
        #[arg(long)]
        seed: u64,
        /// Offsets δφ = φ − φJ, comma-separated, each in [−0.2, 0.2] (e.g. 1e-3,1e-2,-1e-3).
        #[arg(long, value_delimiter = ',', allow_hyphen_values = true, required = true)]
        dphi: Vec<f64>,
        /// Output directory (created if missing).
        #[arg(long)]
        out: PathBuf,
        /// Pair-potential exponent α (> 1; 2 = harmonic).
        #[arg(long, default_value_t = 2.0)]
        alpha: f64,
        /// Seconds of wall time between checkpoints (> 0).
        #[arg(long, default_value_t = 30.0)]
        checkpoint_interval: f64,
        /// Print JSON {"phi_j", "seed", "n", "packings": [{"dphi", "path"}]}.
        #[arg(long)]
        json: bool,
    },
    /// Validate a campaign file and add its new jobs to the database.
    Submit {
        /// Campaign file (TOML, version = 1; see campaigns/).
        file: PathBuf,
        #[command(flatten)]
        db: cli::db::DbArgs,
        /// Print JSON {"campaign", "jobs", "new_jobs"}.
        #[arg(long)]
        json: bool,
    },
    /// Run jobs from the database until none remain (SIGINT/SIGTERM: checkpoint and exit 0).
    Work(cli::work::WorkArgs),
    /// Counts per state and protocol, throughput, ETA, failures.
    Status {
        #[command(flatten)]
        db: cli::db::DbArgs,
        /// Only the jobs of this campaign.
        #[arg(long)]
        campaign: Option<String>,
        /// Print JSON {"states": {...}, "kinds": {...}, ...}.
        #[arg(long)]
        json: bool,
    },
    /// Requeue expired leases and retryable failures.
    Resume {
        #[command(flatten)]
        db: cli::db::DbArgs,
        /// Times a job may lose its worker before it is dead.
        #[arg(long, env = "JAMRHEO_MAX_CRASHES", default_value_t = 5)]
        max_crashes: i64,
    },
    /// Cancel the unfinished jobs of a campaign.
    Cancel {
        #[command(flatten)]
        db: cli::db::DbArgs,
        /// The campaign.
        #[arg(long)]
        campaign: Option<String>,
        /// Every campaign.
        #[arg(long, conflicts_with = "campaign")]
        all: bool,
    },
    /// Requeue failed and dead jobs and unblock their dependants.
    Retry {
        #[command(flatten)]
        db: cli::db::DbArgs,
        /// Requeue failed (and dead) jobs.
        #[arg(long)]
        failed: bool,
        /// Only the jobs of this campaign.
        #[arg(long)]
        campaign: Option<String>,
    },
    /// Submit a campaign, work until it is done and print the aggregated moduli table.
    Run {
        /// Campaign file (TOML).
        file: PathBuf,
        #[command(flatten)]
        work: cli::work::WorkArgs,
    },
}

fn run(args: Args) -> anyhow::Result<()> {
    match args.command {
        Command::Inspect { file, json } => cli::inspect::run(&file, json),
        Command::Minimize { file, out, shear_stabilize, tolerance, max_iterations, json } => {
            cli::minimize::run(&cli::minimize::Options {
                file,
                out,
                shear_stabilize,
                tolerance,
                max_iterations,
                json,
            })
        }
        Command::Prepare { n, seed, dphi, out, alpha, checkpoint_interval, json } => {
            cli::prepare::run(&cli::prepare::Options {
                n,
                seed,
                dphi,
                out,
                alpha,
                checkpoint_interval,
                json,
            })
        }
        Command::Submit { file, db, json } => cli::submit::run(&file, &db, json),
        Command::Work(a) => cli::work::run(&a),
        Command::Status { db, campaign, json } => cli::status::run(&db, campaign.as_deref(), json),
        Command::Resume { db, max_crashes } => cli::resume::run(&db, max_crashes),
        Command::Cancel { db, campaign, all } => cli::cancel::run(&db, campaign.as_deref(), all),
        Command::Retry { db, failed, campaign } => cli::retry::run(&db, failed, campaign.as_deref()),
        Command::Run { file, work } => cli::run::run(&file, &work),
    }
}

fn main() -> ExitCode {
    let args = match Args::try_parse() {
        Ok(args) => args,
        Err(e) if !e.use_stderr() => {
            // --help and --version
            let _ = e.print();
            return ExitCode::SUCCESS;
        }
        Err(e) => {
            // clap's message is several lines (usage, tips): keep its first, one-line form
            let text = e.render().to_string();
            eprintln!("{}", text.lines().next().unwrap_or("error: invalid arguments"));
            return ExitCode::from(2);
        }
    };
    match run(args) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e:#}");
            ExitCode::FAILURE
        }
    }
}
