//! `jamrheo protocols [--format table|csv|json]`: the protocols of this build, from the
//! registry (`jamrheo::with_protocols!`): each one's campaign table and its keys, its grid
//! axes, its input, its revision, and the series and scalars its results hold (the names
//! `query` and `export` read).

use super::style::{self, Format};
use anyhow::Result;
use jamrheo::protocol::Protocol;
use serde::Serialize;
use serde_aux::serde_introspection::serde_introspect;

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

fn listed<P: Protocol>() -> Listed {
    Listed {
        name: P::NAME,
        summary: P::SUMMARY,
        input: P::INPUT,
        revision: P::REVISION,
        table: P::TABLE,
        grid: P::grids(&Default::default()).iter().map(|g| g.axis.field()).collect(),
        table_keys: serde_introspect::<P::Table>(),
        series: P::SERIES.iter().map(|s| s.name).collect(),
        scalars: P::SCALARS,
    }
}

macro_rules! every_protocol {
    ($($name:ident $variant:ident: $p:ty),*) => {
        fn every_protocol() -> Vec<Listed> {
            vec![$(listed::<$p>()),*]
        }
    };
}
jamrheo::with_protocols!(every_protocol);

/// Prints the protocols.
pub fn run(format: Format) -> Result<()> {
    let protocols = every_protocol();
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
