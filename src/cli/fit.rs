//! `jamrheo fit CURVE --rule relaxation|spectrum [--format json]`: the project's window rules
//! and power-law fit applied to a user's curve (`analysis::curve_fit`, the code path of the
//! validation table and `jamrheo query fits`). CURVE is CSV with a header naming the columns
//! `x`, `y` and optionally `se`. A refused curve is not an error: the slope is null and the
//! reason says why.

use anyhow::{anyhow, Context, Result};
use jamrheo::analysis::curve_fit::{fit_curve, parse_csv};
use jamrheo::numerics::fits::LocalSlopeRule;
use std::path::PathBuf;

/// The window rules `--rule` takes.
#[derive(clap::ValueEnum, Clone, Copy, Debug, PartialEq, Eq)]
pub enum Rule {
    /// Relaxations after a step (x = t ≥ 1, signal down to 1e-4 of its maximum).
    Relaxation,
    /// Spectra and moduli against frequency (the whole positive curve).
    Spectrum,
}

/// `jamrheo fit` flags.
#[derive(clap::Args, Clone, Debug)]
pub struct FitArgs {
    /// CSV file with a header naming the columns x, y and optionally se.
    pub curve: PathBuf,
    /// The window rule.
    #[arg(long, value_enum, default_value_t = Rule::Relaxation)]
    pub rule: Rule,
    #[command(flatten)]
    pub output: super::style::FormatArgs,
}

/// `jamrheo fit`.
pub fn run(a: &FitArgs) -> Result<()> {
    let text = std::fs::read_to_string(&a.curve).with_context(|| format!("reading {}", a.curve.display()))?;
    let curve = parse_csv(&text).map_err(|e| anyhow!("{}: {e}", a.curve.display()))?;
    let rule = match a.rule {
        Rule::Relaxation => LocalSlopeRule::RELAXATION,
        Rule::Spectrum => LocalSlopeRule::SPECTRUM,
    };
    let report = fit_curve(&curve, &rule);
    super::style::print(a.output.get(), &report, || {
        match (report.slope, report.window, report.se, report.local_slopes) {
            (Some(s), Some(w), Some(se), Some(l)) => {
                println!("slope         {s:.4} ± {se:.4}");
                println!("window        [{:.4e}, {:.4e}], {} points", w[0], w[1], report.points);
                println!("local slopes  {:.4} … {:.4}", l[0], l[1]);
            }
            _ => println!("refused       {}", report.reason.as_deref().unwrap_or_default()),
        }
        println!("rule          {}", report.rule);
    })
}
