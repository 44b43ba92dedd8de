//! Result tables: a [`Table`] of named columns and typed [`Cell`]s, rendered as aligned text
//! (comfy-table), CSV (the `csv` crate) or JSON; and the tables of a campaign's results that
//! `query`, `export` and `report` print: the aggregated scalars ([`moduli`]), the averaged
//! curves ([`curves`]), every fit ([`fits`]), and the export's tidy long tables ([`per_seed`],
//! [`aggregated`]) with their provenance ([`export_metadata`]).

use crate::analysis::aggregate::{self, SliceKey, Stats};
use crate::analysis::derived::{CurveAggregate, Fit};
use crate::engine::store::{JobRecord, JobState, KeyedJob};
pub use crate::io::aligned;
use crate::protocol::{Axis, GridPoint};
use serde_json::Value;
use sha2::{Digest, Sha256};
use std::collections::HashMap;

/// Output format of a result table.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum Format {
    /// Aligned text for a terminal.
    Table,
    /// Comma-separated values with a header row.
    Csv,
    /// JSON.
    Json,
}

/// A cell of an output table.
#[derive(Clone, Debug, PartialEq)]
pub enum Cell {
    Text(String),
    Num(f64),
    Int(i64),
    Null,
}

impl From<Option<f64>> for Cell {
    fn from(v: Option<f64>) -> Self {
        v.map(Cell::Num).unwrap_or(Cell::Null)
    }
}

/// A result table: named columns, rows of cells.
#[derive(Clone, Debug, Default)]
pub struct Table {
    pub columns: Vec<&'static str>,
    pub rows: Vec<Vec<Cell>>,
}

impl Table {
    /// The table as aligned text: right-aligned columns two spaces apart (comfy-table, no
    /// borders), numbers to seven significant digits, `-` for none.
    pub fn to_text(&self) -> String {
        let rows = self.rows.iter().map(|r| {
            r.iter()
                .map(|c| match c {
                    Cell::Text(s) => s.clone(),
                    Cell::Num(x) => format!("{x:.6e}"),
                    Cell::Int(i) => i.to_string(),
                    Cell::Null => "-".into(),
                })
                .collect()
        });
        aligned(self.columns.iter().map(|c| c.to_string()).collect(), rows, &[])
    }

    /// CSV (the `csv` crate: a field holding a comma, a quote or a line break is quoted): a
    /// header row; numbers in Rust's shortest round-trip form (exact), empty for none.
    pub fn to_csv(&self) -> String {
        let rows = self.rows.iter().map(|r| {
            r.iter()
                .map(|c| match c {
                    Cell::Text(s) => s.clone(),
                    Cell::Num(x) => format!("{x:?}"),
                    Cell::Int(i) => i.to_string(),
                    Cell::Null => String::new(),
                })
                .collect::<Vec<_>>()
        });
        crate::io::csv_text(std::iter::once(self.columns.iter().map(|c| c.to_string()).collect()).chain(rows))
    }

    /// JSON: an array of objects (NaN and ±∞ as null).
    pub fn to_json(&self) -> serde_json::Value {
        let rows = self
            .rows
            .iter()
            .map(|r| {
                let m: serde_json::Map<String, serde_json::Value> = self
                    .columns
                    .iter()
                    .zip(r)
                    .map(|(k, c)| {
                        let v = match c {
                            Cell::Text(s) => serde_json::Value::from(s.clone()),
                            Cell::Num(x) => serde_json::Number::from_f64(*x)
                                .map(serde_json::Value::Number)
                                .unwrap_or(serde_json::Value::Null),
                            Cell::Int(i) => serde_json::Value::from(*i),
                            Cell::Null => serde_json::Value::Null,
                        };
                        (k.to_string(), v)
                    })
                    .collect();
                serde_json::Value::Object(m)
            })
            .collect();
        serde_json::Value::Array(rows)
    }

    /// Renders in `format`.
    pub fn render(&self, format: Format) -> String {
        match format {
            Format::Table => self.to_text(),
            Format::Csv => self.to_csv(),
            Format::Json => serde_json::to_string_pretty(&self.to_json()).unwrap_or_default() + "\n",
        }
    }
}

/// The long table of a JSON value (the CSV form of a command's JSON result: `field,index,value`, one row per number or text, nested keys joined by `.`, positions in arrays in `index`).
pub fn long_table(v: &Value) -> Table {
    let mut t = Table { columns: vec!["field", "index", "value"], rows: Vec::new() };
    flatten(v, "", "", &mut t.rows);
    t
}

fn flatten(v: &Value, field: &str, index: &str, rows: &mut Vec<Vec<Cell>>) {
    let join = |a: &str, b: &str| if a.is_empty() { b.to_string() } else { format!("{a}.{b}") };
    let cell = match v {
        Value::Object(m) => return m.iter().for_each(|(k, x)| flatten(x, &join(field, k), index, rows)),
        Value::Array(a) => {
            return a.iter().enumerate().for_each(|(i, x)| flatten(x, field, &join(index, &i.to_string()), rows))
        }
        Value::Null => Cell::Null,
        Value::Bool(b) => Cell::Text(b.to_string()),
        Value::String(s) => Cell::Text(s.clone()),
        Value::Number(n) => n.as_i64().map(Cell::Int).unwrap_or_else(|| Cell::Num(n.as_f64().unwrap_or(f64::NAN))),
    };
    let index = if index.is_empty() { Cell::Null } else { Cell::Text(index.to_string()) };
    rows.push(vec![Cell::Text(field.to_string()), index, cell]);
}

/// The columns `before`, one per axis of the grid (its name, [`Axis::field`]), then `after`.
fn with_grid(before: &[&'static str], after: &[&'static str]) -> Vec<&'static str> {
    before.iter().copied().chain(Axis::ALL.map(Axis::field)).chain(after.iter().copied()).collect()
}

/// A point's cells, one per axis.
fn grid_cells(p: GridPoint) -> impl Iterator<Item = Cell> {
    p.coordinates().map(|(_, x)| Cell::from(x))
}

fn point_cells(p: &SliceKey) -> Vec<Cell> {
    std::iter::once(Cell::Text(p.protocol.clone())).chain(grid_cells(p.point)).collect()
}

/// `moduli`: every scalar aggregated.
pub fn moduli(jobs: &[JobRecord]) -> Table {
    let mut t = Table {
        columns: with_grid(
            &["protocol"],
            &["quantity", "n", "mean", "sd", "se", "n_expected", "n_failed", "n_not_stationary"],
        ),
        rows: Vec::new(),
    };
    for (name, a) in aggregate::aggregate_scalars(jobs) {
        let mut r = point_cells(&a.slice);
        r.extend([
            Cell::Text(name),
            Cell::Int(a.stats.n as i64),
            Cell::Num(a.stats.mean),
            Cell::Num(a.stats.sd),
            Cell::Num(a.stats.se),
            Cell::Int(a.n_expected as i64),
            Cell::Int(a.n_failed as i64),
            Cell::Int(a.n_not_stationary as i64),
        ]);
        t.rows.push(r);
    }
    t
}

/// `curves`: one row per curve point.
pub fn curves(curves: &[CurveAggregate]) -> Table {
    let mut t = Table {
        columns: with_grid(
            &["protocol"],
            &["quantity", "x_name", "x", "n", "mean", "sd", "se", "n_expected", "n_failed", "n_not_stationary"],
        ),
        rows: Vec::new(),
    };
    for c in curves {
        for (x, s) in c.curve.x.iter().zip(&c.curve.stats) {
            let mut r = point_cells(&c.slice);
            r.extend([
                Cell::Text(c.y_name.into()),
                Cell::Text(c.x_name.into()),
                Cell::Num(*x),
                Cell::Int(s.n as i64),
                Cell::Num(s.mean),
                Cell::Num(s.sd),
                Cell::Num(s.se),
                Cell::Int(c.n_expected as i64),
                Cell::Int(c.n_failed as i64),
                Cell::Int(c.n_not_stationary as i64),
            ]);
            t.rows.push(r);
        }
    }
    t
}

/// `fits`: one row per fit.
pub fn fits(fits: &[Fit]) -> Table {
    let mut t = Table {
        columns: vec![
            "protocol",
            "dphi",
            "omega",
            "gamma",
            "seed",
            "quantity",
            "model",
            "parameter",
            "value",
            "se",
            "prefactor",
            "variable",
            "window_min",
            "window_max",
            "points",
            "per_sample_n",
            "per_sample_mean",
            "per_sample_se",
            "bootstrap_se",
            "bootstrap_lo68",
            "bootstrap_hi68",
            "bootstrap_resamples",
            "window_rule",
        ],
        rows: Vec::new(),
    };
    for f in fits {
        let mut r = point_cells(&f.slice);
        r.extend([
            f.seed.map(|s| Cell::Int(s as i64)).unwrap_or(Cell::Null),
            Cell::Text(f.quantity.clone()),
            Cell::Text(f.model.into()),
            Cell::Text(f.parameter.into()),
            Cell::Num(f.value),
            Cell::Num(f.se),
            Cell::Num(f.prefactor),
            Cell::Text(f.variable.into()),
            Cell::Num(f.window_min),
            Cell::Num(f.window_max),
            Cell::Int(f.points as i64),
            Cell::Int(f.per_sample.n as i64),
            Cell::Num(f.per_sample.mean),
            Cell::Num(f.per_sample.se),
            f.bootstrap.map(|b| Cell::Num(b.se)).unwrap_or(Cell::Null),
            f.bootstrap.map(|b| Cell::Num(b.lo68)).unwrap_or(Cell::Null),
            f.bootstrap.map(|b| Cell::Num(b.hi68)).unwrap_or(Cell::Null),
            f.bootstrap.map(|b| Cell::Int(b.resamples as i64)).unwrap_or(Cell::Null),
            Cell::Text(f.window_rule.clone()),
        ]);
        t.rows.push(r);
    }
    t
}

/// The per-seed table of `jobs` (key, record) of `campaign`.
pub fn per_seed(campaign: &str, revision: i64, jobs: &[KeyedJob]) -> Table {
    let mut t = Table {
        columns: with_grid(
            &["campaign", "revision", "protocol", "seed"],
            &["quantity", "value", "job_key", "result_file"],
        ),
        rows: Vec::new(),
    };
    for KeyedJob { key, job: j } in jobs.iter().filter(|k| k.job.state == JobState::Succeeded) {
        for (name, value) in &j.scalars {
            let mut r = vec![
                Cell::Text(campaign.into()),
                Cell::Int(revision),
                Cell::Text(j.kind.as_str().into()),
                Cell::Int(j.seed as i64),
            ];
            r.extend(grid_cells(j.point));
            r.extend([
                Cell::Text(name.clone()),
                Cell::Num(*value),
                Cell::Text(key.clone()),
                j.result_path.clone().map(Cell::Text).unwrap_or(Cell::Null),
            ]);
            t.rows.push(r);
        }
    }
    t
}

/// The aggregated table: per (protocol, δφ, ω, γ, quantity), in job order, mean, s.e., n.
pub fn aggregated(campaign: &str, revision: i64, jobs: &[KeyedJob]) -> Table {
    type Key = (String, [Option<u64>; Axis::ALL.len()], String);
    let mut order: Vec<Key> = Vec::new();
    let mut groups: HashMap<Key, (GridPoint, Vec<f64>)> = HashMap::new();
    for j in jobs.iter().map(|k| &k.job).filter(|j| j.state == JobState::Succeeded) {
        for (name, value) in &j.scalars {
            let key: Key = (j.kind.as_str().to_string(), j.point.bits(), name.clone());
            let e = groups.entry(key.clone()).or_insert_with(|| {
                order.push(key);
                (j.point, Vec::new())
            });
            e.1.push(*value);
        }
    }
    let mut t = Table {
        columns: with_grid(&["campaign", "revision", "protocol"], &["quantity", "mean", "se", "n"]),
        rows: Vec::new(),
    };
    for key in order {
        let (point, values) = &groups[&key];
        let s = Stats::of(values);
        let mut r = vec![Cell::Text(campaign.into()), Cell::Int(revision), Cell::Text(key.0.clone())];
        r.extend(grid_cells(*point));
        r.extend([Cell::Text(key.2.clone()), Cell::Num(s.mean), Cell::Num(s.se), Cell::Int(s.n as i64)]);
        t.rows.push(r);
    }
    t
}

/// The campaign's provenance for an export: name, revision, the file it was submitted from,
/// the SHA-256 of its stored definition, the exporting build, and the data directory the
/// per-seed `result_file` column is relative to.
pub fn export_metadata(
    campaign: &str,
    revision: i64,
    file: &str,
    definition: &str,
    per_seed: bool,
    data_directory: &std::path::Path,
) -> serde_json::Value {
    serde_json::json!({
        "campaign": campaign,
        "campaign_revision": revision,
        "campaign_file": file,
        "definition_sha256": hex::encode(Sha256::digest(definition.as_bytes())),
        "jamrheo_version": env!("CARGO_PKG_VERSION"),
        "git_commit": crate::io::results::build_git_commit(),
        "kernel_version": crate::KERNEL_VERSION,
        "exported_at": crate::io::results::utc_timestamp(std::time::SystemTime::now()),
        "rows": if per_seed { "per seed" } else { "aggregated over seeds" },
        "data_directory": data_directory.display().to_string(),
    })
}

/// Metadata as `# key: value` lines (texts bare, the rest as JSON), for the top of a CSV.
pub fn comment_lines(meta: &serde_json::Value) -> String {
    let Value::Object(m) = meta else { return String::new() };
    m.iter()
        .map(|(k, v)| format!("# {k}: {}\n", v.as_str().map(str::to_string).unwrap_or_else(|| v.to_string())))
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_long_table_names_nested_fields_and_array_positions() {
        let v = serde_json::json!({"n": 3, "g": 1.5, "ok": true, "none": null, "p": [{"dphi": 1e-3}, {"dphi": -2e-3}]});
        assert_eq!(
            long_table(&v).to_csv(),
            "field,index,value\ng,,1.5\nn,,3\nnone,,\nok,,true\np.dphi,0,0.001\np.dphi,1,-0.002\n"
        );
    }

    #[test]
    fn aligned_tables_right_align_two_spaces_apart() {
        let t = aligned(
            vec!["kind".into(), "n".into(), "mean".into()],
            vec![vec!["δφ-aqs".into(), "12".into(), "1.5".into()], vec!["step".into(), "3".into(), "-".into()]],
            &[0],
        );
        assert_eq!(t, "kind     n  mean\nδφ-aqs  12   1.5\nstep     3     -\n");
    }
}
