//! `jamrheo export --campaign C [--per-seed] [--format csv|json] [--out FILE]`: every scalar
//! result of a campaign's succeeded jobs as a tidy long table, one value per row. Per seed:
//! campaign, revision, protocol, seed, δφ, ω, γ, quantity, value, job key, result file;
//! aggregated (the default): per grid point and quantity the mean, standard error and number
//! of seeds (`analysis::aggregate::Stats`). The campaign's provenance (definition hash, the
//! exporting build, when) goes in a `#` header of the CSV and a `metadata` object of the
//! JSON. Numbers are exact (shortest round-trip form). Parquet is not offered: the `arrow`
//! and `parquet` crates cost more to build than CSV readers save. Reads the store read-only;
//! `--out` is written atomically.

use super::db::DbArgs;
use super::find::open_existing;
use super::query::{Cell, Table};
use anyhow::{Context, Result};
use jamrheo::analysis::aggregate::Stats;
use jamrheo::engine::graph::hex;
use jamrheo::engine::store::{JobRecord, JobState, KeyedJob};
use sha2::{Digest, Sha256};
use std::collections::HashMap;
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
    /// Write here (atomically) instead of standard output.
    #[arg(short, long)]
    pub out: Option<PathBuf>,
}

fn coords(j: &JobRecord) -> [Cell; 3] {
    [Cell::from(j.dphi), Cell::from(j.omega), Cell::from(j.gamma)]
}

/// The per-seed table of `jobs` (key, record) of `campaign`.
pub fn per_seed_table(campaign: &str, revision: i64, jobs: &[KeyedJob]) -> Table {
    let mut t = Table {
        columns: vec![
            "campaign",
            "revision",
            "protocol",
            "seed",
            "dphi",
            "omega",
            "gamma",
            "quantity",
            "value",
            "job_key",
            "result_file",
        ],
        rows: Vec::new(),
    };
    for KeyedJob { key, job: j } in jobs.iter().filter(|k| k.job.state == JobState::Succeeded) {
        for (name, value) in &j.scalars {
            let [d, w, g] = coords(j);
            t.rows.push(vec![
                Cell::Text(campaign.into()),
                Cell::Int(revision),
                Cell::Text(j.kind.as_str().into()),
                Cell::Int(j.seed as i64),
                d,
                w,
                g,
                Cell::Text(name.clone()),
                Cell::Num(*value),
                Cell::Text(key.clone()),
                j.result_path.clone().map(Cell::Text).unwrap_or(Cell::Null),
            ]);
        }
    }
    t
}

/// The aggregated table: per (protocol, δφ, ω, γ, quantity), in job order, mean, s.e., n.
pub fn aggregated_table(campaign: &str, revision: i64, jobs: &[KeyedJob]) -> Table {
    type Key = (String, [Option<u64>; 3], String);
    let mut order: Vec<Key> = Vec::new();
    type Values = (Option<f64>, Option<f64>, Option<f64>, Vec<f64>); // δφ, ω, γ, the values
    let mut groups: HashMap<Key, Values> = HashMap::new();
    for j in jobs.iter().map(|k| &k.job).filter(|j| j.state == JobState::Succeeded) {
        for (name, value) in &j.scalars {
            let bits = [j.dphi.map(f64::to_bits), j.omega.map(f64::to_bits), j.gamma.map(f64::to_bits)];
            let key: Key = (j.kind.as_str().to_string(), bits, name.clone());
            let e = groups.entry(key.clone()).or_insert_with(|| {
                order.push(key);
                (j.dphi, j.omega, j.gamma, Vec::new())
            });
            e.3.push(*value);
        }
    }
    let mut t = Table {
        columns: vec!["campaign", "revision", "protocol", "dphi", "omega", "gamma", "quantity", "mean", "se", "n"],
        rows: Vec::new(),
    };
    for key in order {
        let (d, w, g, values) = &groups[&key];
        let s = Stats::of(values);
        t.rows.push(vec![
            Cell::Text(campaign.into()),
            Cell::Int(revision),
            Cell::Text(key.0.clone()),
            Cell::from(*d),
            Cell::from(*w),
            Cell::from(*g),
            Cell::Text(key.2.clone()),
            Cell::Num(s.mean),
            Cell::Num(s.se),
            Cell::Int(s.n as i64),
        ]);
    }
    t
}

/// The campaign's provenance for an export: name, revision, the file it was submitted from,
/// the SHA-256 of its stored definition, and the exporting build.
pub fn metadata(campaign: &str, revision: i64, file: &str, definition: &str, per_seed: bool) -> serde_json::Value {
    serde_json::json!({
        "campaign": campaign,
        "campaign_revision": revision,
        "campaign_file": file,
        "definition_sha256": hex(&Sha256::digest(definition.as_bytes())),
        "jamrheo_version": env!("CARGO_PKG_VERSION"),
        "git_commit": jamrheo::io::results::build_git_commit(),
        "kernel_version": jamrheo::KERNEL_VERSION,
        "exported_at": jamrheo::io::results::utc_timestamp(std::time::SystemTime::now()),
        "rows": if per_seed { "per seed" } else { "aggregated over seeds" },
    })
}

/// Writes `text` to `path` atomically and durably (`jamrheo::io::atomic`: a temporary file
/// beside it, flushed, renamed over it, the directory flushed).
fn write_atomically(path: &std::path::Path, text: &str) -> Result<()> {
    path.file_name().with_context(|| format!("--out {}: not a file name", path.display()))?;
    jamrheo::io::atomic::replace_atomically(path, |tmp| std::fs::write(tmp, text))
        .map_err(|m| anyhow::anyhow!("writing {}: {m}", path.display()))
}

/// `jamrheo export`.
pub fn run(a: &ExportArgs) -> Result<()> {
    let rt = super::db::runtime()?;
    let store = open_existing(&rt, &a.db)?;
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
        per_seed_table(&a.campaign, revision, &jobs)
    } else {
        aggregated_table(&a.campaign, revision, &jobs)
    };
    let meta = metadata(&a.campaign, revision, &file, &definition, a.per_seed);
    let text = match a.format {
        ExportFormat::Csv => {
            let mut out = String::new();
            if let serde_json::Value::Object(m) = &meta {
                for (k, v) in m {
                    out.push_str(&format!(
                        "# {k}: {}\n",
                        v.as_str().map(str::to_string).unwrap_or_else(|| v.to_string())
                    ));
                }
            }
            out + &table.to_csv()
        }
        ExportFormat::Json => {
            serde_json::to_string_pretty(&serde_json::json!({"metadata": meta, "rows": table.to_json()}))? + "\n"
        }
    };
    match &a.out {
        Some(p) => write_atomically(p, &text),
        None => {
            print!("{text}");
            Ok(())
        }
    }
}
