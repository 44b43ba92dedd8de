//! `jamrheo shard split --parts K [-o DIR]` and `jamrheo shard merge SHARD…`: node-local
//! SQLite shards for sites without a database server (src/engine/shard.rs; docs/CLUSTER.md).

use super::db::{self, DbArgs};
use super::style::{self, FormatArgs};
use anyhow::Result;
use jamrheo::engine::shard;
use std::path::PathBuf;

/// `jamrheo shard …`.
#[derive(clap::Subcommand, Debug)]
pub enum ShardCommand {
    /// Export the pending jobs and their inputs into K self-contained SQLite shards.
    Split {
        #[command(flatten)]
        db: DbArgs,
        /// Shards, 1 … 10000 (fewer are written when there are fewer independent pieces).
        #[arg(long)]
        parts: usize,
        /// Directory of the shards (`shard-000.db`, `shard-000.data/`, …).
        #[arg(short, long, default_value = "shards")]
        out: PathBuf,
        #[command(flatten)]
        output: FormatArgs,
    },
    /// Merge the succeeded jobs of shards back (idempotent: merging twice changes nothing).
    Merge {
        #[command(flatten)]
        db: DbArgs,
        /// Shard databases.
        #[arg(required = true)]
        shards: Vec<PathBuf>,
        #[command(flatten)]
        output: FormatArgs,
    },
}

/// Dispatch.
pub fn run(cmd: &ShardCommand) -> Result<()> {
    let rt = db::runtime()?;
    match cmd {
        ShardCommand::Split { db: d, parts, out, output } => {
            if *parts == 0 || *parts > 10_000 {
                anyhow::bail!("--parts = {parts} is out of range (allowed: 1 … 10000)");
            }
            let data = d.data_dir()?;
            let store = d.open(&rt, super::db::Access::Existing)?;
            let r = rt.block_on(shard::split(&store, &data, out, *parts));
            rt.block_on(store.close());
            let shards = r?;
            style::print(output.get(), &shards, || {
                for s in &shards {
                    println!("{}: {} jobs to run, {} inputs, {} files", s.path.display(), s.jobs, s.inputs, s.files);
                }
                println!("{} shards", shards.len());
            })?;
        }
        ShardCommand::Merge { db: d, shards, output } => {
            let data = d.data_dir()?;
            let store = d.open(&rt, super::db::Access::Existing)?;
            let r = rt.block_on(shard::merge(&store, &data, shards));
            rt.block_on(store.close());
            let merged = r?;
            style::print(output.get(), &merged, || {
                for m in &merged {
                    let states: Vec<String> = m.states.iter().map(|(s, n)| format!("{n} {s}")).collect();
                    println!(
                        "{}: {} jobs merged, {} files ({})",
                        m.path.display(),
                        m.merged,
                        m.files,
                        states.join(", ")
                    );
                }
            })?;
        }
    }
    Ok(())
}
