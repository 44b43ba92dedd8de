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
