//! Campaign files: the TOML a user writes to declare a sweep (`version = 1`), parsed and
//! validated into a [`Campaign`] before anything touches the database.
//!
//! Parsing is two-staged. Serde (with `deny_unknown_fields` on every table) maps the text onto
//! [`RawCampaign`], whose tables are the protocols' own (`CampaignRole::Table`, one per protocol of
//! the registry), so a misspelt or unknown key is an error naming its dotted path and the keys
//! that are allowed; then [`Campaign::from_raw`] checks every value against its allowed range:
//! each protocol's template and the job at every grid value through the protocol's own
//! `validate()`. Every error is one line naming the file, the field, the value and the allowed
//! range. Defaults are the paper's (section II; `PrepareParameters::paper`,
//! `AqsParameters::default`, `StepParameters::new`). Grids are explicit lists or log ranges
//! `{ from = 1e-6, to = 1e-1, per_decade = 4 }` (points `from·10^(k/per_decade)`, rounded to 12
//! significant digits, up to `to`); a list may mix numbers and ranges.
//!
//! Schema (all tables but the top level optional):
//! ```toml
//! version = 1
//! name = "quickstart"             # [A-Za-z0-9_.-], 1–100 characters, the first a letter or digit
//! n = 128                         # 16 … 4194304
//! alpha = 2.0                     # pair-potential exponent, 1 < α ≤ 10
//! seeds = { count = 4, base = 1 } # or seeds = [1, 2, 7]
//! [prepare]     # training overrides: phi_start, compression_step, phi_max, …
//! [packing]     # offset schedule: relative_step, min_step, max_step
//! [aqs]         # dphi grid + AqsParameters overrides
//! [step]        # dphi, gamma grids + StepParameters overrides
//! [oscillatory] # dphi, omega, gamma grids + dt, max_cycles, displacement_tolerance, modulus_tolerance
//! [modes]       # dphi, gamma grids (each needs the step job at (δφ, γ), added implicitly)
//! ```
//!
//! A campaign on the user's packing files has a `[packings]` table in place of `n`, `alpha`,
//! `seeds`, `[prepare]` and `[packing]`, and no `dphi` grids ([`packings`]).

use super::graph::{memory_estimate, points, JobKind, JobTemplate, Plan, Sweep, PARTICLE_BYTES};
use crate::protocol::parameters::{Count, ParameterError, Parameters, Range};
use crate::protocol::prepare::{PrepareParameters, ALPHA, PARTICLES};
use crate::protocol::table::saturating_u64;
use crate::protocol::table::TableGrid;
pub use crate::protocol::table::{Grid, GridItem, LogRange};
use crate::protocol::{Axes, CampaignRole, REGISTRY};
use serde::de::{self, MapAccess, SeqAccess, Visitor};
use serde::{Deserialize, Deserializer};
use std::any::Any;
use std::fmt;
use std::path::{Path, PathBuf};
use thiserror::Error;

/// The only campaign-file version this build reads.
pub const CAMPAIGN_VERSION: i64 = 1;
/// Largest number of jobs one campaign may expand to (its expansion holds every job in memory,
/// about 1 kB each, before the store sees them).
pub const MAX_JOBS: u64 = 1_000_000;
/// Largest number of points in one grid.
pub const MAX_GRID_POINTS: usize = 10_000;

/// Why a campaign file was refused. Every message is one line naming the file.
#[derive(Debug, Error, Clone, PartialEq)]
pub enum CampaignError {
    /// The file could not be read.
    #[error("{file}: cannot read: {message}")]
    Read { file: String, message: String },
    /// TOML syntax, an unknown key, a missing key or a value of the wrong type.
    #[error("{file}: field `{field}`: {message}")]
    Structure { file: String, field: String, message: String },
    /// A value outside its allowed range.
    #[error("{file}: field `{field}` = {value} is out of range (allowed: {allowed})")]
    Range { file: String, field: String, value: String, allowed: String },
    /// A job of the campaign would need more memory than one job may have.
    #[error(
        "{file}: [{kind}] at n = {n} needs about {} per job ({formula}), over the memory limit of {} \
         ({origin}; set --memory-limit or JAMRHEO_MEMORY_LIMIT, or lower n)",
        human_bytes(*.estimate),
        human_bytes(*.limit)
    )]
    Memory { file: String, kind: String, n: usize, estimate: u64, formula: String, limit: u64, origin: String },
}

/// The variable that sets the memory limit of one job when no `--memory-limit` is given.
pub const MEMORY_LIMIT_ENV: &str = "JAMRHEO_MEMORY_LIMIT";

/// Default memory limit of one job: this fraction of the physical memory.
pub const DEFAULT_MEMORY_FRACTION: f64 = 0.5;

/// A malformed `--memory-limit` (or `JAMRHEO_MEMORY_LIMIT`).
#[derive(Debug, Error, Clone, PartialEq)]
#[error("{origin} = {value:?} is malformed (allowed: bytes with an optional K, M, G or T suffix (powers of 1024), or a percentage of the physical memory, 0 < p ≤ 100; e.g. 64G or 50%)")]
pub struct MemoryLimitError {
    /// `--memory-limit` or the variable's name.
    pub origin: String,
    /// What was given.
    pub value: String,
}

/// The largest memory one job may need (bytes), and where that number came from.
#[derive(Clone, Debug, PartialEq)]
pub struct MemoryLimit {
    /// Bytes.
    pub bytes: u64,
    /// For messages: `--memory-limit`, the variable, or the default.
    pub origin: String,
}

/// Physical memory of this machine (bytes; `sysconf`), if known.
pub fn physical_memory() -> Option<u64> {
    // SAFETY: sysconf reads configuration values and has no preconditions
    let (pages, size) = unsafe { (libc::sysconf(libc::_SC_PHYS_PAGES), libc::sysconf(libc::_SC_PAGESIZE)) };
    (pages > 0 && size > 0).then(|| (pages as u64).saturating_mul(size as u64))
}

impl MemoryLimit {
    /// `flag` (from `--memory-limit`), else `JAMRHEO_MEMORY_LIMIT`, else half the physical memory
    /// (no limit where that is unknown).
    pub fn resolve(flag: Option<&str>) -> Result<Self, MemoryLimitError> {
        let physical = physical_memory();
        let (text, origin) = match (flag, std::env::var(MEMORY_LIMIT_ENV).ok()) {
            (Some(f), _) => (f.to_string(), "--memory-limit".to_string()),
            (None, Some(v)) => (v, MEMORY_LIMIT_ENV.to_string()),
            (None, None) => {
                let bytes = physical.map_or(u64::MAX, |p| (p as f64 * DEFAULT_MEMORY_FRACTION) as u64);
                return Ok(Self { bytes, origin: "default: half the physical memory".into() });
            }
        };
        let bytes = parse_memory(&text, physical)
            .ok_or_else(|| MemoryLimitError { origin: origin.clone(), value: text.clone() })?;
        Ok(Self { bytes, origin: format!("{origin} = {text}") })
    }
}

/// `64G`, `512M`, `1.5T`, `1000000` (bytes; K, M, G, T are powers of 1024, an optional `iB`/`B`
/// after them), or `50%` of `physical`. `None` when malformed, zero or out of range.
///
/// The number and its unit are read here (the grammar above, which is what `--memory-limit`
/// has always accepted: any number Rust reads as an `f64`, e.g. `1e3` or `+2`); the bytes they
/// make come from the `bytesize` crate, given the number in its shortest round-trip form and
/// the unit as `KiB` … `TiB` (fractions of a byte dropped, as before).
pub fn parse_memory(text: &str, physical: Option<u64>) -> Option<u64> {
    let t = text.trim();
    if let Some(p) = t.strip_suffix('%') {
        let p: f64 = p.trim().parse().ok()?;
        return (p > 0.0 && p <= 100.0).then(|| physical.map_or(u64::MAX, |m| (m as f64 * p / 100.0) as u64));
    }
    let t = t.strip_suffix("iB").or_else(|| t.strip_suffix('B')).unwrap_or(t);
    let (number, unit) = match t.chars().last()? {
        'K' | 'k' => (&t[..t.len() - 1], "KiB"),
        'M' | 'm' => (&t[..t.len() - 1], "MiB"),
        'G' | 'g' => (&t[..t.len() - 1], "GiB"),
        'T' | 't' => (&t[..t.len() - 1], "TiB"),
        _ => (t, "B"),
    };
    let x: f64 = number.trim().parse().ok()?;
    if !x.is_finite() || x < 0.0 {
        return None;
    }
    let bytes = format!("{x} {unit}").parse::<bytesize::ByteSize>().ok()?.as_u64();
    (1..18_000_000_000_000_000_000).contains(&bytes).then_some(bytes)
}

/// Bytes as people read them (`bytesize`, powers of 1024): `512 B`, `1.5 GiB`, `1.6 PiB`.
pub fn human_bytes(b: u64) -> String {
    bytesize::ByteSize::b(b).display().iec().to_string()
}

/// Seeds as written: `{ count, base }` or an explicit list.
#[derive(Clone, Debug, PartialEq)]
pub enum RawSeeds {
    /// `count` consecutive seeds from `base`.
    Range { count: i64, base: i64 },
    /// Explicit seeds.
    List(Vec<i64>),
}

impl<'de> Deserialize<'de> for RawSeeds {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        #[derive(Deserialize)]
        #[serde(deny_unknown_fields)]
        struct R {
            count: i64,
            #[serde(default)]
            base: i64,
        }
        struct V;
        impl<'de> Visitor<'de> for V {
            type Value = RawSeeds;
            fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
                f.write_str("{ count = K, base = B } or a list of seeds")
            }
            fn visit_seq<A: SeqAccess<'de>>(self, mut seq: A) -> Result<RawSeeds, A::Error> {
                let mut v = Vec::new();
                while let Some(s) = seq.next_element::<i64>()? {
                    v.push(s);
                }
                Ok(RawSeeds::List(v))
            }
            fn visit_map<A: MapAccess<'de>>(self, map: A) -> Result<RawSeeds, A::Error> {
                let r = R::deserialize(de::value::MapAccessDeserializer::new(map))?;
                Ok(RawSeeds::Range { count: r.count, base: r.base })
            }
        }
        d.deserialize_any(V)
    }
}

/// The campaign file as written (serde layer), made from the protocol registry
/// (`crate::with_protocols!`): one optional table per protocol, named by it
/// ([`CampaignRole::Table`]).
macro_rules! campaign_tables {
    ($($name:ident $variant:ident: $p:ty),*) => {
        /// The campaign file as written (serde layer).
        #[derive(Debug, Deserialize)]
        #[serde(deny_unknown_fields)]
        pub struct RawCampaign {
            pub version: i64,
            pub name: String,
            pub n: i64,
            pub alpha: Option<f64>,
            pub seeds: RawSeeds,
            $(
                #[doc = concat!("`[", stringify!($name), "]`.")]
                pub $name: Option<<$p as CampaignRole>::Table>,
            )*
        }

        impl RawCampaign {
            /// The table of `kind`'s protocol, if the file has it.
            fn table(&self, kind: JobKind) -> Option<&dyn Any> {
                match kind {
                    $(JobKind::$variant => self.$name.as_ref().map(|t| t as &dyn Any)),*
                }
            }
        }
    };
}
crate::with_protocols!(campaign_tables);

impl RawCampaign {
    /// The kinds whose tables the file has.
    fn tables(&self) -> Vec<JobKind> {
        JobKind::ALL.into_iter().filter(|k| self.table(*k).is_some()).collect()
    }
}

/// `kinds` and, up their chains, their inputs, but for inputs in `roots` (whose jobs a campaign
/// has from elsewhere: its packing files).
pub(super) fn with_inputs(mut kinds: Vec<JobKind>, roots: &[JobKind]) -> Vec<JobKind> {
    for kind in JobKind::ALL.into_iter().rev() {
        if let Some(input) = kind.input().filter(|i| kinds.contains(&kind) && !roots.contains(i)) {
            kinds.push(input);
        }
    }
    kinds
}

/// Every protocol's plan, in the registry's order: from its table, or from its table's
/// defaults when it is (up its chain of inputs) the input of a protocol whose table the file
/// has. `training` starts as the paper's parameters at the campaign's `N` and `α` and is the
/// `[prepare]` table's from then on.
fn plans(c: &Check, raw: &RawCampaign, mut training: PrepareParameters) -> Result<Vec<Plan>, CampaignError> {
    let needed = with_inputs(raw.tables(), &[]);
    let mut plans = Vec::new();
    for kind in JobKind::ALL.into_iter().filter(|k| needed.contains(k)) {
        let plan = c.protocol(kind, raw.table(kind), &training, Axes::NONE)?;
        if let JobTemplate::Prepare(p) = &plan.template {
            training = p.clone();
        }
        plans.push(plan);
    }
    Ok(plans)
}

/// The tables that declare a grid (`[aqs]`, …): a campaign needs one of them.
fn measuring_tables() -> Vec<String> {
    REGISTRY.iter().filter(|d| !(d.table_axes)().is_empty()).map(|d| format!("[{}]", d.table)).collect()
}

/// A validated campaign.
#[derive(Clone, Debug, PartialEq)]
pub struct Campaign {
    /// Campaign name (its identity in the database).
    pub name: String,
    /// Where it was read from.
    pub file: PathBuf,
    /// The file's text (stored with the campaign).
    pub text: String,
    /// Seeds, in the order given.
    pub seeds: Vec<u64>,
    /// Particles per sample.
    pub n: usize,
    /// Each protocol's template and grid, in the registry's order: always training and the
    /// packings (whose points are those their dependants need), the tables the file has, and
    /// the step template of a `[modes]` table without `[step]`. A campaign on packing files:
    /// the measurements' plans at the first file's `α`.
    pub plans: Vec<Plan>,
    /// The packing files it starts from (`[packings]`) in place of training, if any.
    pub packings: Option<packings::Packings>,
}

/// Reads and validates a campaign file.
pub fn load(path: &Path) -> Result<Campaign, CampaignError> {
    let file = path.display().to_string();
    let text = std::fs::read_to_string(path)
        .map_err(|e| CampaignError::Read { file: file.clone(), message: e.to_string() })?;
    parse(&text, path)
}

fn line_of(text: &str, offset: usize) -> usize {
    text.as_bytes()[..offset.min(text.len())].iter().filter(|&&b| b == b'\n').count() + 1
}

/// Parses and validates campaign `text` (as if read from `path`).
pub fn parse(text: &str, path: &Path) -> Result<Campaign, CampaignError> {
    if packings::declares_packings(text) {
        return packings::parse(text, path);
    }
    let raw: RawCampaign = deserialize(text, path)?;
    Campaign::from_raw(raw, path, text)
}

/// The serde layer of a campaign file: TOML `text` (as if read from `path`) onto `T`, a
/// syntax error, an unknown key or a wrong type one line naming the key.
fn deserialize<T: serde::de::DeserializeOwned>(text: &str, path: &Path) -> Result<T, CampaignError> {
    let file = path.display().to_string();
    let structure = |field: String, message: String| CampaignError::Structure { file: file.clone(), field, message };
    let deserializer = toml::Deserializer::parse(text).map_err(|e| {
        let line = e.span().map(|s| line_of(text, s.start)).unwrap_or(0);
        structure("(syntax)".into(), format!("line {line}: {}", e.message().trim()))
    })?;
    from_deserializer(deserializer, text, path)
}

/// `T` from TOML deserializer `d` of `text` (as if read from `path`): an unknown key or a
/// wrong type one line naming the key (and its line, where `d` knows it).
fn from_deserializer<'de, D, T>(d: D, text: &str, path: &Path) -> Result<T, CampaignError>
where
    D: Deserializer<'de, Error = toml::de::Error>,
    T: Deserialize<'de>,
{
    let file = path.display().to_string();
    let structure = |field: String, message: String| CampaignError::Structure { file: file.clone(), field, message };
    serde_path_to_error::deserialize(d).map_err(|e| {
        let mut field = e.path().to_string();
        let inner = e.inner();
        let message = inner.message().trim().to_string();
        let line = inner.span().map(|s| format!(" (line {})", line_of(text, s.start))).unwrap_or_default();
        // serde reports an unknown key at its table's path; name the key itself
        let last = field.rsplit('.').next().unwrap_or("").to_string();
        if let Some(rest) = message.strip_prefix("unknown field `").or_else(|| message.strip_prefix("missing field `"))
        {
            if let Some(key) = rest.split('`').next() {
                if last != key {
                    field = if field == "." || field.is_empty() { key.to_string() } else { format!("{field}.{key}") };
                }
            }
        }
        structure(field, format!("{message}{line}"))
    })
}

/// Range checks with uniform messages.
struct Check<'a> {
    file: &'a str,
}

impl Check<'_> {
    fn fail<T>(&self, field: &str, value: impl fmt::Display, allowed: &str) -> Result<T, CampaignError> {
        Err(CampaignError::Range {
            file: self.file.to_string(),
            field: field.to_string(),
            value: value.to_string(),
            allowed: allowed.to_string(),
        })
    }

    /// `v` (or `default` when absent) within `range`.
    fn real(&self, field: &str, v: Option<f64>, default: f64, range: Range) -> Result<f64, CampaignError> {
        range.check(field, v.unwrap_or(default)).map_err(|e| self.parameter(e))
    }

    /// A protocol's refusal of its parameters, under the campaign table that set them.
    fn parameter(&self, e: ParameterError) -> CampaignError {
        CampaignError::Range {
            file: self.file.to_string(),
            field: e.field.clone(),
            value: e.value.clone(),
            allowed: e.allowed_text(),
        }
    }

    /// `validate()` of parameters that campaign table `table` filled: the protocol's own ranges,
    /// the error under the table's dotted path. `raw_ints` are the integers as the file wrote
    /// them (an integer that does not fit its field is stored saturated, so out of its range,
    /// and the error shows what the file said).
    fn validated<P: Parameters>(
        &self,
        table: &str,
        p: P,
        raw_ints: &[(&str, Option<i64>)],
    ) -> Result<P, CampaignError> {
        p.validate().map_err(|mut e| {
            if let Some((_, Some(v))) = raw_ints.iter().find(|(f, _)| *f == e.field) {
                e.value = v.to_string();
            }
            self.parameter(e.within(table))
        })?;
        Ok(p)
    }

    /// The plan of `kind`'s protocol, from its table (`None`: the defaults, no grid): its
    /// template ([`CampaignRole::template`]), its grids (each point within its range) and
    /// every grid value checked in a job against the protocol's own ranges
    /// ([`Plan::checked_points`]); each error under the table's name. The axes in `given` take
    /// no grid from the table (a campaign on packing files: `δφ` is each file's).
    pub(super) fn protocol(
        &self,
        kind: JobKind,
        table: Option<&dyn Any>,
        training: &PrepareParameters,
        given: Axes,
    ) -> Result<Plan, CampaignError> {
        let d = kind.descriptor();
        let defaults = (d.default_table)();
        let t = table.unwrap_or(&*defaults);
        let template = (d.template)(t, training).map_err(|e| self.parameter(e.within(d.name)))?;
        let mut plan = Plan::inputs_only(JobTemplate::of(kind, template));
        if table.is_some() {
            for TableGrid { axis, grid, range } in (d.grids)(t).into_iter().filter(|g| !given.has(g.axis)) {
                *plan.grid_mut(axis) = self.grid(&format!("{}.{}", d.name, axis.field()), grid, range)?;
            }
        }
        let written = (d.written_integers)(t);
        for point in plan.checked_points() {
            self.validated(d.name, plan.template.at(point, 0), &written)?;
        }
        Ok(plan)
    }

    /// An integer of the file within a protocol's [`Count`].
    fn count(&self, field: &str, v: i64, range: Count) -> Result<u64, CampaignError> {
        range.check(field, saturating_u64(v)).map_err(|mut e| {
            e.value = v.to_string();
            self.parameter(e)
        })
    }

    /// An integer of the file in `lo ..= hi` (the seeds, whose range starts at 0).
    fn int(&self, field: &str, x: i64, lo: i64, hi: i64) -> Result<i64, CampaignError> {
        if x < lo || x > hi {
            return self.fail(field, x, &format!("{lo} ≤ {field} ≤ {hi}"));
        }
        Ok(x)
    }

    /// Expands a grid, each point within the protocol's `range` (described with the field's
    /// last name: `aqs.dphi` is allowed `-0.2 ≤ dphi ≤ 0.2`).
    fn grid(&self, field: &str, grid: &Grid, range: Range) -> Result<Vec<f64>, CampaignError> {
        let allowed = &range.describe(field.rsplit('.').next().unwrap_or(field));
        let mut out: Vec<f64> = Vec::new();
        if grid.0.is_empty() {
            return self.fail(field, "[]", &format!("a non-empty grid, each point {allowed}"));
        }
        for item in &grid.0 {
            match item {
                GridItem::Value(v) => out.push(*v),
                GridItem::Range(r) => {
                    if !(1..=100).contains(&r.per_decade) {
                        return self.fail(&format!("{field}.per_decade"), r.per_decade, "1 ≤ per_decade ≤ 100");
                    }
                    let same_sign = r.from != 0.0 && r.to != 0.0 && (r.from > 0.0) == (r.to > 0.0);
                    if !(r.from.is_finite() && r.to.is_finite() && same_sign && r.to.abs() >= r.from.abs()) {
                        return self.fail(
                            &format!("{field}.from/to"),
                            format!("{:e}/{:e}", r.from, r.to),
                            "from and to non-zero, of the same sign, |to| ≥ |from|",
                        );
                    }
                    // counted before any point is made: `{ from = 1e-10, to = 1e300 }` is refused
                    // here, not by the allocator
                    let points = log_point_count(r).saturating_add(out.len() as u64);
                    if points > MAX_GRID_POINTS as u64 {
                        return self.fail(
                            field,
                            format!("{points} points"),
                            &format!("at most {MAX_GRID_POINTS} points"),
                        );
                    }
                    out.extend(log_points(r));
                }
            }
            if out.len() > MAX_GRID_POINTS {
                return self.fail(field, format!("{} points", out.len()), &format!("at most {MAX_GRID_POINTS} points"));
            }
        }
        for &v in &out {
            if !range.contains(v) {
                return self.fail(field, format!("{v:e}"), allowed);
            }
        }
        let mut seen = out.clone();
        seen.sort_by(f64::total_cmp);
        if let Some(w) = seen.windows(2).find(|w| w[0] == w[1]) {
            return self.fail(field, format!("{:e} (twice)", w[0]), "each point once");
        }
        Ok(out)
    }
}

/// Decades spanned by a log range, `log10(to/from)`; from the logarithms when the ratio
/// overflows (`{ from = 1e-10, to = 1e300 }`), so it is finite for finite non-zero ends.
fn decades(r: &LogRange) -> f64 {
    let ratio = r.to / r.from;
    if ratio.is_finite() && ratio > 0.0 {
        ratio.log10()
    } else {
        r.to.abs().log10() - r.from.abs().log10()
    }
}

/// Number of points of a log range, `⌊decades·per_decade + 10⁻⁹⌋ + 1` (saturating; 0 for a
/// range [`Check::grid`] refuses: non-finite, zero or mixed-sign ends, `per_decade < 1`).
pub fn log_point_count(r: &LogRange) -> u64 {
    let same_sign = r.from != 0.0 && r.to != 0.0 && (r.from > 0.0) == (r.to > 0.0);
    if !(r.from.is_finite() && r.to.is_finite() && same_sign && r.per_decade >= 1) {
        return 0;
    }
    let k = (decades(r) * r.per_decade as f64 + 1e-9).floor().max(0.0);
    // `as` saturates; k < 2^63 keeps the + 1 exact
    if k >= 9.2e18 {
        u64::MAX
    } else {
        k as u64 + 1
    }
}

/// The points of a log range: `from·10^(k/per_decade)` rounded to 12 significant digits, for
/// `k = 0, 1, …` while `|x| ≤ |to|·(1 + 1e-9)`. Extending `to` keeps every earlier point.
/// Callers bound [`log_point_count`] first (a range holds at most [`MAX_GRID_POINTS`] here).
pub fn log_points(r: &LogRange) -> Vec<f64> {
    let count = log_point_count(r).min(MAX_GRID_POINTS as u64 + 1);
    (0..count)
        .map(|k| {
            let x = r.from * 10f64.powf(k as f64 / r.per_decade as f64);
            format!("{x:.11e}").parse::<f64>().unwrap_or(x)
        })
        .collect()
}

const LARGEST_SEED: i64 = 1 << 53;

/// The campaign's `version` (this build's) and `name`, checked.
fn checked_header(c: &Check, version: i64, name: &str) -> Result<String, CampaignError> {
    if version != CAMPAIGN_VERSION {
        return c.fail("version", version, "1");
    }
    // the first character a letter or digit: a name is a command-line value (`--campaign
    // NAME`, a Slurm script's) and a file name (`NAME.sbatch`), never a flag (`-rf`, `--db`),
    // `.`, `..` or a hidden file
    let name_ok = name.len() <= 100
        && name.chars().next().is_some_and(|ch| ch.is_ascii_alphanumeric())
        && name.chars().all(|ch| ch.is_ascii_alphanumeric() || "_.-".contains(ch));
    if !name_ok {
        return c.fail(
            "name",
            format!("{name:?}"),
            "1–100 characters from A-Z a-z 0-9 _ . -, the first a letter or digit",
        );
    }
    Ok(name.to_string())
}

impl Sweep for Campaign {
    fn seeds(&self) -> &[u64] {
        &self.seeds
    }
    fn plans(&self) -> &[Plan] {
        &self.plans
    }
    fn roots(&self) -> &[super::graph::Root] {
        self.packings.as_ref().map_or(&[], |p| &p.roots)
    }
}

impl Campaign {
    /// Validates the raw campaign; every error names the file, field, value and range.
    pub fn from_raw(raw: RawCampaign, path: &Path, text: &str) -> Result<Self, CampaignError> {
        let file = path.display().to_string();
        let c = Check { file: &file };
        let name = checked_header(&c, raw.version, &raw.name)?;
        let n = c.count("n", raw.n, PARTICLES)? as usize;
        let alpha = c.real("alpha", raw.alpha, 2.0, ALPHA)?;
        let seeds: Vec<u64> = match &raw.seeds {
            RawSeeds::Range { count, base } => {
                let count = c.int("seeds.count", *count, 1, 100_000)?;
                let base = c.int("seeds.base", *base, 0, LARGEST_SEED - count)?;
                (base..base + count).map(|s| s as u64).collect()
            }
            RawSeeds::List(list) => {
                if list.is_empty() || list.len() > 100_000 {
                    return c.fail("seeds", format!("{} seeds", list.len()), "1 … 100000 seeds");
                }
                let mut sorted = list.clone();
                sorted.sort_unstable();
                if let Some(w) = sorted.windows(2).find(|w| w[0] == w[1]) {
                    return c.fail("seeds", format!("{} (twice)", w[0]), "each seed once");
                }
                for &s in list {
                    c.int("seeds", s, 0, LARGEST_SEED)?;
                }
                list.iter().map(|&s| s as u64).collect()
            }
        };

        let mut training = PrepareParameters::paper(n, 0, Vec::new());
        training.potential.alpha = alpha;
        let plans = plans(&c, &raw, training)?;
        // a campaign measures something: some protocol with a grid has a point of its own
        if !plans.iter().any(|p| p.kind().axes() != Axes::NONE && p.count_on(p.kind().axes()) > 0) {
            return c.fail("(protocols)", "none", &format!("at least one of {}", measuring_tables().join(", ")));
        }
        let campaign =
            Campaign { name, file: path.to_path_buf(), text: text.to_string(), seeds, n, plans, packings: None };
        let jobs = campaign.job_count_estimate();
        if jobs > MAX_JOBS {
            return c.fail("(grid size)", format!("{jobs} jobs"), &format!("at most {MAX_JOBS} jobs"));
        }
        Ok(campaign)
    }

    /// The kinds of job this campaign makes (those with points, [`points`]).
    pub fn kinds(&self) -> Vec<JobKind> {
        if let Some(p) = &self.packings {
            return p.kinds();
        }
        let points = points(&self.plans);
        JobKind::ALL.into_iter().filter(|&k| !points[k as usize].is_empty()).collect()
    }

    /// Refuses a campaign one of whose jobs would need more than `limit`
    /// ([`memory_estimate`]: `PARTICLE_BYTES·N`, and for modes also six dense `(2N)²` f64
    /// matrices); the error names the kind, `N`, the estimate, its formula and the limit.
    pub fn check_memory(&self, limit: &MemoryLimit) -> Result<(), CampaignError> {
        let n = self.n;
        let Some((kind, estimate)) =
            self.kinds().into_iter().map(|k| (k, memory_estimate(k, n))).max_by_key(|&(_, b)| b)
        else {
            return Ok(());
        };
        if estimate <= limit.bytes {
            return Ok(());
        }
        let formula = match kind.descriptor().dense_matrices {
            0 => format!("{PARTICLE_BYTES} B × N"),
            d => format!("{d} dense (2N)² f64 matrices and the state: {d} × 8 B × (2N)² + {PARTICLE_BYTES} B × N"),
        };
        Err(CampaignError::Memory {
            file: self.file.display().to_string(),
            kind: kind.to_string(),
            n,
            estimate,
            formula,
            limit: limit.bytes,
            origin: limit.origin.clone(),
        })
    }

    /// An upper bound on the number of jobs (before sharing of inputs between protocols), in
    /// saturating arithmetic: computed from the grid lengths alone, before any job is made.
    /// Per seed: each plan's own points, and for each of them one job of each kind up its
    /// chain of inputs that has a grid (a job with no axis, the training, is one per seed).
    pub fn job_count_estimate(&self) -> u64 {
        let per_seed = self.plans.iter().fold(0u64, |total, plan| {
            let mut jobs = plan.count_on(plan.kind().axes());
            if jobs == 0 {
                return total;
            }
            let mut input = plan.kind().input();
            while let Some(i) = input {
                if i.axes() != Axes::NONE {
                    jobs = jobs.saturating_add(plan.count_on(i.axes()));
                }
                input = i.input();
            }
            total.saturating_add(jobs)
        });
        (self.seeds.len() as u64).saturating_mul(per_seed)
    }
}

#[path = "packings.rs"]
pub mod packings;

#[cfg(test)]
#[path = "campaign_fuzz.rs"]
mod fuzz;

#[cfg(test)]
mod tests {
    use super::*;
    use crate::protocol::Axis;

    /// The parser `--memory-limit` had before `bytesize`: every input must still give the same
    /// bytes (or be refused the same way).
    fn parse_memory_before(text: &str, physical: Option<u64>) -> Option<u64> {
        let t = text.trim();
        if let Some(p) = t.strip_suffix('%') {
            let p: f64 = p.trim().parse().ok()?;
            return (p > 0.0 && p <= 100.0).then(|| physical.map_or(u64::MAX, |m| (m as f64 * p / 100.0) as u64));
        }
        let t = t.strip_suffix("iB").or_else(|| t.strip_suffix('B')).unwrap_or(t);
        let (number, scale) = match t.chars().last()? {
            'K' | 'k' => (&t[..t.len() - 1], 1u64 << 10),
            'M' | 'm' => (&t[..t.len() - 1], 1 << 20),
            'G' | 'g' => (&t[..t.len() - 1], 1 << 30),
            'T' | 't' => (&t[..t.len() - 1], 1 << 40),
            _ => (t, 1),
        };
        let x: f64 = number.trim().parse().ok()?;
        let bytes = x * scale as f64;
        (x.is_finite() && (1.0..1.8e19).contains(&bytes)).then_some(bytes as u64)
    }

    #[test]
    fn memory_sizes_parse_to_the_same_bytes_as_before() {
        let physical = Some(64u64 << 30);
        assert_eq!(parse_memory("64G", physical), Some(64 << 30));
        assert_eq!(parse_memory("512M", physical), Some(512 << 20));
        assert_eq!(parse_memory("1.5T", physical), Some(3 << 39));
        assert_eq!(parse_memory("2.5GiB", physical), Some(5 << 29));
        assert_eq!(parse_memory(" 16 gb ", physical), None, "a lower-case b is no unit, as before");
        assert_eq!(parse_memory("1000000", physical), Some(1_000_000));
        assert_eq!(parse_memory("1.7K", physical), Some(1740), "fractions of a byte dropped");
        assert_eq!(parse_memory("50%", physical), Some(32 << 30));
        for bad in ["", "G", "0", "0.5", "-1G", "1P", "1E", "abc", "inf", "NaN", "1e20", "20000P", "0%", "101%", "1 2G"]
        {
            assert_eq!(parse_memory(bad, physical), None, "{bad:?} is refused");
        }
        let mut inputs: Vec<String> = [
            "1",
            "1B",
            "1KiB",
            "1k",
            "+2G",
            ".5G",
            "5.G",
            "1e3",
            "1E3M",
            "3.999999T",
            "16383.9999999T",
            "9007199254740993",
            "17999999999999999999",
            "0.0009765625K",
            "1.0000001M",
            "7.3%",
            " 64G ",
        ]
        .map(String::from)
        .to_vec();
        // generated numbers with every unit
        let mut state = 0x2545_f491_4f6c_dd1du64;
        for _ in 0..2000 {
            state ^= state << 13;
            state ^= state >> 7;
            state ^= state << 17;
            let mantissa = (state % 1_000_000) as f64 / [1.0, 10.0, 1000.0, 1e6][(state >> 20) as usize % 4];
            let unit = ["", "B", "K", "KiB", "M", "MB", "G", "GiB", "T", "TiB", "k", "m", "g", "t"]
                [(state >> 30) as usize % 14];
            inputs.push(format!("{mantissa}{unit}"));
            inputs.push(format!("{mantissa:e}{unit}"));
        }
        for text in &inputs {
            assert_eq!(parse_memory(text, physical), parse_memory_before(text, physical), "{text:?}");
        }
    }

    #[test]
    fn a_malformed_memory_limit_is_one_line_naming_the_flag_and_the_range() {
        let e = MemoryLimit::resolve(Some("64X")).unwrap_err().to_string();
        assert_eq!(e.lines().count(), 1, "{e}");
        assert!(
            e.starts_with("--memory-limit = \"64X\" is malformed (allowed: bytes with an optional K, M, G or T"),
            "{e}"
        );
        assert!(e.contains("0 < p ≤ 100"), "{e}");
    }

    #[test]
    fn bytes_read_in_powers_of_1024() {
        assert_eq!(human_bytes(512), "512 B");
        assert_eq!(human_bytes(3 << 29), "1.5 GiB");
        assert_eq!(human_bytes(1_801_439_850_948_198), "1.6 PiB");
    }

    #[test]
    fn log_points_are_round_and_extensible() {
        let r = LogRange { from: 1e-6, to: 1e-1, per_decade: 4 };
        let p = log_points(&r);
        assert_eq!(p.len(), 21);
        assert_eq!(p[0], 1e-6);
        assert_eq!(p[4], 1e-5);
        assert_eq!(*p.last().unwrap(), 1e-1);
        let q = log_points(&LogRange { to: 1.0, ..r });
        assert_eq!(&q[..21], &p[..]);
        let neg = log_points(&LogRange { from: -1e-5, to: -1e-3, per_decade: 1 });
        assert_eq!(neg, vec![-1e-5, -1e-4, -1e-3]);
    }

    #[test]
    fn minimal_campaign_parses_with_paper_defaults() {
        let text = "version = 1\nname = \"t\"\nn = 64\nseeds = { count = 2, base = 5 }\n[aqs]\ndphi = [1e-3, { from = 1e-2, to = 1e-1, per_decade = 1 }]\n";
        let c = parse(text, Path::new("t.toml")).unwrap();
        assert_eq!(c.seeds, vec![5, 6]);
        let aqs = c.plans.iter().find(|p| p.kind() == JobKind::Aqs).unwrap();
        assert_eq!(aqs.grid(Axis::Offset), [1e-3, 1e-2, 1e-1]);
        let JobTemplate::Prepare(prepare) = &c.plans[0].template else { panic!("training first") };
        assert_eq!(prepare.phi_start, 0.8395);
        let e = parse(&text.replace("n = 64", "n = 64\nbogus = 1"), Path::new("t.toml")).unwrap_err();
        assert!(e.to_string().contains("bogus"), "{e}");
    }
}

/// The job graph of campaigns (`graph::expand`), tested here: the graph knows no campaign.
#[cfg(test)]
mod expansion_tests {
    use super::*;
    use crate::engine::graph::{expand, JobSpec};
    use std::collections::HashMap;

    fn campaign(extra: &str) -> Campaign {
        let text = format!(
            "version = 1\nname = \"g\"\nn = 32\nseeds = {{ count = 2, base = 1 }}\n[aqs]\ndphi = [1e-3, 1e-2]\n[step]\ndphi = [1e-2]\ngamma = [1e-6, 1e-4]\n{extra}"
        );
        parse(&text, Path::new("g.toml")).unwrap()
    }

    #[test]
    fn keys_are_stable_unique_and_inputs_come_first() {
        let c = campaign("[modes]\ndphi = [1e-2]\ngamma = [1e-4, 1e-1]\n");
        let jobs = expand(&c);
        // per seed: prepare, 2 packings, 2 aqs, 2 step, 1 extra step (γ = 0.1) for modes, 2 modes
        assert_eq!(jobs.len(), 2 * 10);
        let mut seen = std::collections::HashSet::new();
        for j in &jobs {
            for i in &j.inputs {
                assert!(seen.contains(i), "input before dependant");
            }
            assert!(seen.insert(j.key.clone()), "unique keys");
        }
        assert_eq!(expand(&c), jobs, "deterministic");
        // the step jobs of a campaign without modes have the same keys
        let plain: std::collections::HashSet<_> = expand(&campaign("")).into_iter().map(|j| j.key).collect();
        assert!(plain.is_subset(&seen));
    }

    #[test]
    fn inputs_no_table_asks_for_come_from_their_defaults_and_the_estimate_bounds_the_jobs() {
        let c = campaign("[modes]\ndphi = [1e-2]\ngamma = [1e-4, 1e-1]\n");
        // per seed: prepare 1; aqs 2 + their packings 2; step 2 + packing 1; modes 2 + steps 2 + packing 1
        assert_eq!(c.job_count_estimate(), 2 * 13);
        assert!(expand(&c).len() as u64 <= c.job_count_estimate());
        // [modes] alone: its step jobs are those of a [step] table of defaults at its points
        let head = "version = 1\nname = \"g\"\nn = 32\nseeds = [3]\n";
        let parse = |t: &str| parse(&format!("{head}{t}"), Path::new("g.toml")).unwrap();
        let alone = expand(&parse("[modes]\ndphi = [1e-2]\ngamma = [1e-3]\n"));
        let kinds: Vec<JobKind> = alone.iter().map(|j| j.kind).collect();
        assert_eq!(kinds, [JobKind::Prepare, JobKind::Packing, JobKind::Step, JobKind::Modes]);
        let with_step =
            expand(&parse("[step]\ndphi = [1e-2]\ngamma = [1e-3]\n[modes]\ndphi = [1e-2]\ngamma = [1e-3]\n"));
        assert_eq!(alone, with_step, "the same jobs, the same keys");
        // the input of each job is the input kind's job at the point's projection
        let by_key: HashMap<&str, &JobSpec> = alone.iter().map(|j| (j.key.as_str(), j)).collect();
        for j in &alone {
            for i in &j.inputs {
                let input = by_key[i.as_str()];
                assert_eq!(Some(input.kind), j.kind.input());
                assert_eq!(input.point, j.point.project(input.kind.axes()));
            }
        }
    }
}
