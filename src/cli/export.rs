//! `jamrheo export --campaign C [--per-seed] [--format csv|json] [--out FILE]`: every scalar
//! result of a campaign's succeeded jobs as a tidy long table, one value per row. Per seed:
//! campaign, revision, protocol, seed, δφ, ω, γ, quantity, value, job key, result file;
//! aggregated (the default): per grid point and quantity the mean, standard error and number
//! of seeds (`analysis::aggregate::Stats`). The CSV is plain (`pandas.read_csv` reads it as it
//! is); the campaign's provenance (definition hash, the exporting build, when, and the data
//! directory the `result_file` column is relative to) goes beside it, in `FILE.meta.json` with
//! `--out FILE`, in `#` lines before the header with `--header`, and in the `metadata` object
//! of the JSON. Numbers are exact (shortest round-trip form). Parquet is not offered: the
//! `arrow` and `parquet` crates cost more to build than CSV readers save. Reads the store
//! read-only; files are written atomically.

use super::db::DbArgs;
use anyhow::{Context, Result};
use jamrheo::analysis::tables;
use std::path::PathBuf;

/// Output format.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum ExportFormat {
    Csv,
    Json,
}

/// `jamrheo export` flags.
#[derive(clap::Args, Clone, Debug)]
pub struct ExportArgs {
    #[command(flatten)]
    pub db: DbArgs,
    /// The campaign.
    #[arg(long)]
    pub campaign: String,
    /// One row per seed (with job key and result file) instead of mean, s.e. and n over seeds.
    #[arg(long)]
    pub per_seed: bool,
    /// csv | json (a long table has no aligned-text form).
    #[arg(long, value_enum, default_value = "csv")]
    pub format: ExportFormat,
    /// Write here (atomically) instead of standard output; a CSV's provenance goes to
    /// FILE.meta.json beside it.
    #[arg(short, long)]
    pub out: Option<PathBuf>,
    /// Also write a CSV's provenance as `# key: value` lines before its header (read them with
    /// `pandas.read_csv(…, comment="#")`).
    #[arg(long)]
    pub header: bool,
}

/// Writes `text` to `path` atomically and durably (`jamrheo::io::atomic`: a temporary file
/// beside it, flushed, renamed over it, the directory flushed).
fn write_atomically(path: &std::path::Path, text: &str) -> Result<()> {
    path.file_name().with_context(|| format!("--out {}: not a file name", path.display()))?;
    super::write(path, text.as_bytes())
}

/// `jamrheo export`.
pub fn run(a: &ExportArgs) -> Result<()> {
    let rt = super::db::runtime()?;
    let data = a.db.data_dir()?;
    let data = std::path::absolute(&data).unwrap_or(data);
    let store = a.db.open(&rt, super::db::Access::ReadOnly)?;
    let read = async {
        let jobs = store.campaign_export(&a.campaign).await?;
        let campaign = store.campaign_definition(&a.campaign).await?;
        let (file, definition) = (campaign.file, campaign.definition);
        let revision = store.campaign_revision(&a.campaign).await?;
        Ok::<_, jamrheo::engine::store::StoreError>((jobs, file, definition, revision))
    };
    let read = rt.block_on(read);
    rt.block_on(store.close());
    let (jobs, file, definition, revision) = read?;
    let table = if a.per_seed {
        tables::per_seed(&a.campaign, revision, &jobs)
    } else {
        tables::aggregated(&a.campaign, revision, &jobs)
    };
    let meta = tables::export_metadata(&a.campaign, revision, &file, &definition, a.per_seed, &data);
    let text = match a.format {
        ExportFormat::Csv if a.header => tables::comment_lines(&meta) + &table.to_csv(),
        ExportFormat::Csv => table.to_csv(),
        ExportFormat::Json => {
            serde_json::to_string_pretty(&serde_json::json!({"metadata": meta, "rows": table.to_json()}))? + "\n"
        }
    };
    let Some(out) = &a.out else {
        print!("{text}");
        return Ok(());
    };
    write_atomically(out, &text)?;
    if a.format == ExportFormat::Csv {
        let mut sidecar = out.as_os_str().to_owned();
        sidecar.push(".meta.json");
        write_atomically(std::path::Path::new(&sidecar), &(serde_json::to_string_pretty(&meta)? + "\n"))?;
    }
    Ok(())
}
