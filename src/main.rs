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
    /// Quasi-static shear G_qs(γ) of a packing (strain steps + FIRE at fixed strain).
    #[command(allow_negative_numbers = true)]
    Aqs {
        /// Input packing file.
        packing: PathBuf,
        /// Largest strain, in (0, 10].
        #[arg(long, default_value_t = 0.1)]
        gamma_max: f64,
        /// Result file (HDF5).
        #[arg(long)]
        out: PathBuf,
        /// Print a JSON summary.
        #[arg(long)]
        json: bool,
    },
    /// Step-strain relaxation G(t), E(t), F(t), δr(t) of a packing (overdamped Euler).
    #[command(allow_negative_numbers = true)]
    Step {
        /// Input packing file.
        packing: PathBuf,
        /// Step strain γ, 0 < |γ| ≤ 10.
        #[arg(long)]
        gamma: f64,
        /// Longest time simulated (units t0), ≥ dt.
        #[arg(long)]
        t_max: Option<f64>,
        /// Euler time step (units t0), in (0, 0.5].
        #[arg(long)]
        dt: Option<f64>,
        /// Result file (HDF5).
        #[arg(long)]
        out: PathBuf,
        /// Print a JSON summary.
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
    /// Oscillatory shear γ0 sin(ωt) to the stationary state (section III): G', G'', harmonics.
    #[command(allow_negative_numbers = true)]
    Oscillate {
        /// Input packing file.
        file: PathBuf,
        /// Angular frequency ω (units 1/t0), in [1e-7, 100].
        #[arg(long)]
        omega: f64,
        /// Strain amplitude γ0, in (0, 10].
        #[arg(long)]
        gamma: f64,
        /// Largest Euler step, in (0, 0.2]; the cycle gets ⌈2π/(ω dt)⌉ ≥ 512 steps (default 0.1).
        #[arg(long)]
        dt: Option<f64>,
        /// Cycle cap, in [3, 1e7].
        #[arg(long, default_value_t = 100)]
        max_cycles: u64,
        /// Skip the quasi-static reference G_qs(γ0) (then delta_storage_modulus is null).
        #[arg(long)]
        no_quasi_static: bool,
        /// Seconds of wall time between checkpoints (> 0).
        #[arg(long, default_value_t = 30.0)]
        checkpoint_interval: f64,
        /// Result file (HDF5, docs/oscillatory.md; written atomically).
        #[arg(long)]
        out: PathBuf,
        /// Print the JSON summary.
        #[arg(long)]
        json: bool,
    },
    /// Vibrational analysis (Appendix B): Hessian modes, ρ(λ), D(Ω), G_aff, G_qs, G*(ω); with
    /// --step, A(λ), B(λ) and the harmonic ΔG(t), ΔE(t) of a step strain.
    Modes {
        /// Packing file (its potential is used; analysed itself unless --step is given).
        packing: PathBuf,
        /// Step-strain result file (kind "step"): its relaxed configuration is analysed.
        #[arg(long)]
        step: Option<PathBuf>,
        /// Angular frequencies ω for G*(ω), comma-separated, each ≥ 0 (units 1/t0).
        #[arg(long, value_delimiter = ',')]
        omega: Vec<f64>,
        /// Output result file (HDF5, written atomically).
        #[arg(long)]
        out: PathBuf,
        /// Also store the eigenvectors (2N'×2N' floats).
        #[arg(long)]
        eigenvectors: bool,
        /// Keep rattlers in the dynamical matrix (default: removed with their contacts).
        #[arg(long)]
        keep_rattlers: bool,
        /// Log bins per decade for ρ(λ), D(Ω), A(λ), B(λ) (1 … 100).
        #[arg(long, default_value_t = 10)]
        bins_per_decade: u32,
        /// |λ| below this is a zero mode (units ε/D_S²).
        #[arg(long, default_value_t = 1e-10)]
        zero_tolerance: f64,
        /// Eigensolver threads (1 = sequential, 0 = all cores).
        #[arg(long, default_value_t = 1)]
        threads: usize,
        /// Print JSON {"n_modes", "n_zero_modes", "lowest_nonzero", "g_aff", "g_qs", "g_star"}.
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
    /// Aggregated results of a campaign: moduli, averaged curves or fits (table, CSV, JSON).
    Query(cli::query::QueryArgs),
    /// Draw one of the paper's figures from a campaign (SVG).
    Plot(cli::plot::PlotArgs),
    /// Write a self-contained HTML report of a campaign (figures, tables, fits, status).
    Report(cli::report::ReportArgs),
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
        Command::Aqs { packing, gamma_max, out, json } => cli::aqs::run(&packing, gamma_max, &out, json),
        Command::Step { packing, gamma, t_max, dt, out, json } => {
            cli::step::run(&packing, gamma, t_max, dt, &out, json)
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
        Command::Oscillate {
            file,
            omega,
            gamma,
            dt,
            max_cycles,
            no_quasi_static,
            checkpoint_interval,
            out,
            json,
        } => cli::oscillate::run(&cli::oscillate::Options {
            file,
            omega,
            gamma,
            dt,
            max_cycles,
            no_quasi_static,
            checkpoint_interval,
            out,
            json,
        }),
        Command::Modes {
            packing,
            step,
            omega,
            out,
            eigenvectors,
            keep_rattlers,
            bins_per_decade,
            zero_tolerance,
            threads,
            json,
        } => cli::modes::run(&cli::modes::Options {
            packing,
            step,
            omega,
            out,
            eigenvectors,
            keep_rattlers,
            bins_per_decade,
            zero_tolerance,
            threads,
            json,
        }),
        Command::Submit { file, db, json } => cli::submit::run(&file, &db, json),
        Command::Work(a) => cli::work::run(&a),
        Command::Status { db, campaign, json } => cli::status::run(&db, campaign.as_deref(), json),
        Command::Resume { db, max_crashes } => cli::resume::run(&db, max_crashes),
        Command::Cancel { db, campaign, all } => cli::cancel::run(&db, campaign.as_deref(), all),
        Command::Retry { db, failed, campaign } => cli::retry::run(&db, failed, campaign.as_deref()),
        Command::Run { file, work } => cli::run::run(&file, &work),
        Command::Query(a) => cli::query::run(&a),
        Command::Plot(a) => cli::plot::run(&a),
        Command::Report(a) => cli::report::run(&a),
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
