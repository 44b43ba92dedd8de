//! `jamrheo protocols [--format table|csv|json] [--markdown]`: the protocols of this build,
//! from the registry (`jamrheo::protocol::REGISTRY`): each one's campaign table and its keys,
//! its grid axes, its input, its revision, and the series and scalars its results hold (the
//! names `query` and `export` read); `--markdown`, the rows of docs/engine.md's table of
//! campaign keys.

use super::style::{self, Format};
use anyhow::Result;
use jamrheo::protocol::registry::campaign_tables_markdown;
use jamrheo::protocol::{Descriptor, REGISTRY};
use serde::Serialize;

/// One protocol as the listing shows it.
#[derive(Serialize)]
struct Listed {
    name: &'static str,
    summary: &'static str,
    input: Option<&'static str>,
    revision: u32,
    /// Its campaign table's key (`[packings]` for import, else its name).
    table: &'static str,
    /// The grid axes of its campaign table (`dphi`, `omega`, `gamma`).
    grid: Vec<&'static str>,
    /// Every key its campaign table takes.
    table_keys: &'static [&'static str],
    series: Vec<&'static str>,
    scalars: &'static [&'static str],
}

fn listed(d: &Descriptor) -> Listed {
    Listed {
        name: d.name,
        summary: d.summary,
        input: d.input,
        revision: d.revision,
        table: d.table,
        grid: (d.table_axes)().iter().map(|a| a.field()).collect(),
        table_keys: (d.table_keys)(),
        series: d.series.iter().map(|s| s.name).collect(),
        scalars: d.scalars,
    }
}

/// Prints the protocols; with `markdown`, the rows of docs/engine.md's table of campaign keys.
pub fn run(format: Format, markdown: bool) -> Result<()> {
    if markdown {
        print!("{}", campaign_tables_markdown());
        return Ok(());
    }
    let protocols: Vec<Listed> = REGISTRY.iter().map(listed).collect();
    style::print(format, &protocols, || {
        for p in &protocols {
            let from = p.input.map_or(String::new(), |i| format!(" (from {i})"));
            println!("{}{from}: {}", p.name, p.summary);
            let grid = if p.grid.is_empty() { "no grid".to_string() } else { format!("grid {}", p.grid.join(" × ")) };
            println!("  [{}] {grid}; keys: {}", p.table, p.table_keys.join(", "));
            if !p.series.is_empty() {
                println!("  series: {}", p.series.join(", "));
            }
            println!("  scalars: {}", p.scalars.join(", "));
        }
    })
}
