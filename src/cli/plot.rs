//! `jamrheo plot FIGURE --campaign C --out FILE.svg|.pdf|.png [--width LEN] [--dpi N]
//! [--csv FILE.csv]`: draws a figure of `analysis::figures` with `analysis::render` (SVG at
//! print size, `--width` wide: 246pt for a column, 510pt for a page; PDF and PNG converted
//! from it, PNG at `--dpi`). `--csv` writes the plotted numbers. A slice off the campaign's
//! grid, or a figure without a data point, is an error naming what is missing; nothing is
//! written then.

use super::db::DbArgs;
use super::query;
use anyhow::{bail, Result};
use jamrheo::analysis::derived;
use jamrheo::analysis::figures::{self, Selection, FIGURES};
use jamrheo::analysis::render::{self, Format};
use jamrheo::engine::store::JobFilter;
use jamrheo::protocol::Axis;
use std::path::PathBuf;

/// `jamrheo plot` flags.
#[derive(clap::Args, Clone, Debug)]
pub struct PlotArgs {
    /// Figure: 1, 2, 3, 4, 5, 6, 7, a1a, a1b, a2, a3, b1, b2 (the paper's numbering).
    pub figure: String,
    #[command(flatten)]
    pub db: DbArgs,
    /// The campaign.
    #[arg(long)]
    pub campaign: String,
    /// Output file: .svg, .pdf or .png.
    #[arg(short, long)]
    pub out: PathBuf,
    /// Width of the figure: a length (246pt: one column of Physical Review; 510pt: a page;
    /// also in, cm, mm, px), 144pt … 1440pt. Default: its natural width, at most 510pt.
    #[arg(long, value_name = "LENGTH")]
    pub width: Option<String>,
    /// Resolution of a PNG, dots per inch (36 … 2400).
    #[arg(long, default_value_t = 300.0)]
    pub dpi: f64,
    /// Also write the plotted numbers (panel, series, x, y, standard error, samples) as CSV.
    #[arg(long, value_name = "FILE.csv")]
    pub csv: Option<PathBuf>,
    /// δφ of the one-δφ figures (2, 5, 6, 7, b1, b2); default: the grid value closest to 1e-4.
    #[arg(long, allow_hyphen_values = true)]
    pub dphi: Option<f64>,
    /// ω of the one-ω figures (2, 3, a3); default: the grid value closest to 1e-2.
    #[arg(long)]
    pub omega: Option<f64>,
    /// Oscillatory strain amplitude γ0 of Fig A3; default: the grid value closest to 1e-2.
    #[arg(long = "amplitude", alias = "gamma")]
    pub gamma: Option<f64>,
}

/// `jamrheo plot`.
pub fn run(a: &PlotArgs) -> Result<()> {
    let Some(id) = FIGURES.iter().find(|f| f.eq_ignore_ascii_case(&a.figure)) else {
        bail!("unknown figure {:?}; the figures are: {}", a.figure, FIGURES.join(", "));
    };
    let Some(format) = Format::of(&a.out) else {
        bail!("--out {}: the file name must end in .svg, .pdf or .png", a.out.display());
    };
    if let Some(d) = &a.csv {
        if d.extension().and_then(|x| x.to_str()).map(str::to_ascii_lowercase).as_deref() != Some("csv") {
            bail!("--csv {}: the file name must end in .csv", d.display());
        }
    }
    let width = a.width.as_deref().map(render::parse_width).transpose()?;
    if !render::DPI_RANGE.contains(&a.dpi) {
        return Err(render::RenderError::Dpi(a.dpi).into());
    }
    let jobs = query::jobs(&a.db, &a.campaign, &JobFilter::default())?;
    let ds = query::dataset(&a.db, jobs)?;
    let selection =
        Selection::default().with(Axis::Offset, a.dphi).with(Axis::Frequency, a.omega).with(Axis::Strain, a.gamma);
    let figure = figures::checked(id, &ds, &derived::curves(&ds), selection)?;
    let (bytes, n) = render::render(&figure, format, a.dpi, width)?;
    super::write(&a.out, &bytes)?;
    if let Some(d) = &a.csv {
        super::write(d, figure.csv().as_bytes())?;
    }
    super::style::info(format!("figure {id}: {n} data points → {}", a.out.display()));
    Ok(())
}
