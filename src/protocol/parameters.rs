//! Allowed values of the protocols' parameters: the one place each range is written. A
//! protocol's `validate()` checks its typed parameters against its own [`Range`]s and
//! [`Count`]s; campaign parsing fills the same structs and calls the same `validate()`,
//! adding the table's dotted path to the error ([`ParameterError::within`]), and the CLI does
//! the same with its flags. So a range cannot drift between a campaign file, a command and a
//! job, and every refusal names the field, its value and the allowed range in one line.

use std::fmt;
use thiserror::Error;

/// A number as people write it: plain for 1e-3 ≤ |x| < 1e5 (and 0), else scientific.
pub fn number(x: f64) -> String {
    if x == 0.0 || (1e-3..1e5).contains(&x.abs()) {
        format!("{x}")
    } else {
        format!("{x:e}")
    }
}

/// An allowed interval of a real parameter (of its magnitude, for signed strains): open or
/// closed at each end, never containing NaN or ±∞.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Range {
    lo: f64,
    hi: f64,
    open_low: bool,
    open_high: bool,
    magnitude: bool,
}

impl Range {
    /// `lo < x ≤ hi`.
    pub const fn open_closed(lo: f64, hi: f64) -> Self {
        Self { lo, hi, open_low: true, open_high: false, magnitude: false }
    }

    /// `lo ≤ x ≤ hi`.
    pub const fn closed(lo: f64, hi: f64) -> Self {
        Self { lo, hi, open_low: false, open_high: false, magnitude: false }
    }

    /// `lo < x < hi`.
    pub const fn open(lo: f64, hi: f64) -> Self {
        Self { lo, hi, open_low: true, open_high: true, magnitude: false }
    }

    /// `0 < |x| ≤ hi`: either sign, not zero (a strain).
    pub const fn nonzero_magnitude(hi: f64) -> Self {
        Self { lo: 0.0, hi, open_low: true, open_high: false, magnitude: true }
    }

    /// Whether `x` is finite and inside.
    pub fn contains(&self, x: f64) -> bool {
        let v = if self.magnitude { x.abs() } else { x };
        x.is_finite()
            && (if self.open_low { v > self.lo } else { v >= self.lo })
            && (if self.open_high { v < self.hi } else { v <= self.hi })
    }

    /// The interval as an error message writes it, e.g. `0 < step.dt ≤ 0.5`.
    pub fn describe(&self, field: &str) -> String {
        let below = if self.open_low { "<" } else { "≤" };
        let above = if self.open_high { "<" } else { "≤" };
        let field = if self.magnitude { format!("|{field}|") } else { field.to_string() };
        format!("{} {below} {field} {above} {}", number(self.lo), number(self.hi))
    }

    /// `x` when inside, else the error naming `field`.
    pub fn check(&self, field: &str, x: f64) -> Result<f64, ParameterError> {
        if self.contains(x) {
            Ok(x)
        } else {
            Err(ParameterError::new(field, number(x), Allowed::Real(*self)))
        }
    }
}

/// An allowed closed interval of an integer parameter.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Count {
    lo: u64,
    hi: u64,
}

impl Count {
    /// `lo ≤ k ≤ hi`.
    pub const fn between(lo: u64, hi: u64) -> Self {
        Self { lo, hi }
    }

    /// Whether `k` is inside.
    pub fn contains(&self, k: u64) -> bool {
        (self.lo..=self.hi).contains(&k)
    }

    /// `k` when inside, else the error naming `field`.
    pub fn check(&self, field: &str, k: u64) -> Result<u64, ParameterError> {
        if self.contains(k) {
            Ok(k)
        } else {
            Err(ParameterError::new(field, k.to_string(), Allowed::Count(*self)))
        }
    }
}

/// What a refused parameter was allowed to be.
#[derive(Clone, Debug, PartialEq)]
pub enum Allowed {
    /// A real interval.
    Real(Range),
    /// An integer interval.
    Count(Count),
    /// A rule no interval states (e.g. `min_step ≤ max_step`), in words that name the field.
    Rule(String),
}

/// A parameter out of its range: the field (a dotted path once a campaign table adds its
/// name), the value as given and what is allowed.
#[derive(Clone, Debug, PartialEq, Error)]
pub struct ParameterError {
    /// The field, e.g. `gamma_max`, or `aqs.gamma_max` in a campaign.
    pub field: String,
    /// The refused value as written.
    pub value: String,
    /// The allowed values.
    pub allowed: Allowed,
}

impl ParameterError {
    /// A refusal of `field = value`.
    pub fn new(field: &str, value: impl Into<String>, allowed: Allowed) -> Self {
        Self { field: field.to_string(), value: value.into(), allowed }
    }

    /// A refusal by a rule no interval states, written in words.
    pub fn rule(field: &str, value: impl Into<String>, rule: impl Into<String>) -> Self {
        Self::new(field, value, Allowed::Rule(rule.into()))
    }

    /// The same refusal under a table: `gamma_max` becomes `aqs.gamma_max`.
    pub fn within(mut self, table: &str) -> Self {
        self.field = format!("{table}.{}", self.field);
        self
    }

    /// The allowed values as the message writes them, naming the (dotted) field.
    pub fn allowed_text(&self) -> String {
        match &self.allowed {
            Allowed::Real(r) => r.describe(&self.field),
            Allowed::Count(c) => format!("{} ≤ {} ≤ {}", c.lo, self.field, c.hi),
            Allowed::Rule(text) => text.clone(),
        }
    }
}

impl fmt::Display for ParameterError {
    fn fmt(&self, f: &mut fmt::Formatter) -> fmt::Result {
        write!(f, "{} = {} is out of range (allowed: {})", self.field, self.value, self.allowed_text())
    }
}

/// Typed parameters that check their own ranges.
pub trait Parameters {
    /// `Ok` when every field is inside its range, else the first field that is not.
    fn validate(&self) -> Result<(), ParameterError>;
}

/// Serialized names of parameters in the canonical JSON a job key hashes, each beside the name
/// the campaign file, the store, the result attributes, `export` and the grid flags give the
/// same quantity (its grid axis, `crate::protocol::grid::Axis`): the step strain, the strain
/// amplitude `γ0` and the angular frequency `ω`. The keys were computed with the first names,
/// so the key's JSON keeps them; what a person reads says the second.
pub const KEY_NAMES: [(&str, &str); 3] = [("strain", "gamma"), ("amplitude", "gamma"), ("angular_frequency", "omega")];

/// A job's canonical parameters JSON with its fields named as the campaign names them
/// ([`KEY_NAMES`]; the fields sorted by name): what a result file records as `parameters`. The
/// typed parameters read either name (serde aliases), so files written before read back the
/// same. Text that is not a JSON object is returned unchanged.
pub fn in_campaign_names(canonical: &str) -> String {
    let Ok(serde_json::Value::Object(fields)) = serde_json::from_str::<serde_json::Value>(canonical) else {
        return canonical.to_string();
    };
    let renamed = |k: String| match KEY_NAMES.iter().find(|(key, _)| *key == k) {
        Some((_, name)) if !fields.contains_key(*name) => name.to_string(),
        _ => k,
    };
    let named: serde_json::Map<String, serde_json::Value> =
        fields.clone().into_iter().map(|(k, v)| (renamed(k), v)).collect();
    serde_json::Value::Object(named).to_string()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ranges_state_their_ends_and_refuse_non_finite_values() {
        let r = Range::open_closed(0.0, 0.5);
        assert!(r.contains(0.5) && !r.contains(0.0) && !r.contains(f64::NAN) && !r.contains(f64::INFINITY));
        assert_eq!(r.describe("dt"), "0 < dt ≤ 0.5");
        assert!(Range::closed(0.0, 1.0).contains(0.0));
        assert!(!Range::open(0.0, 1e-3).contains(1e-3));
        let strain = Range::nonzero_magnitude(10.0);
        assert!(strain.contains(-10.0) && strain.contains(1e-9) && !strain.contains(0.0) && !strain.contains(-11.0));
        assert_eq!(strain.describe("gamma"), "0 < |gamma| ≤ 10");
        assert_eq!(Range::closed(1e-7, 1e3).describe("omega"), "1e-7 ≤ omega ≤ 1000");
    }

    #[test]
    fn an_error_names_the_dotted_field_value_and_range() {
        let e = Range::open_closed(0.0, 10.0).check("gamma_max", 20.0).unwrap_err().within("aqs");
        assert_eq!(e.to_string(), "aqs.gamma_max = 20 is out of range (allowed: 0 < aqs.gamma_max ≤ 10)");
        let e = Count::between(20, 1000).check("points_per_decade", 5).unwrap_err().within("step");
        assert_eq!(
            e.to_string(),
            "step.points_per_decade = 5 is out of range (allowed: 20 ≤ step.points_per_decade ≤ 1000)"
        );
        assert_eq!(Count::between(1, 3).check("k", 3), Ok(3));
    }

    #[test]
    fn result_files_name_parameters_as_the_campaign_does_and_both_names_read_back() {
        use crate::protocol::oscillatory::OscillatoryParameters;
        use crate::protocol::step::StepParameters;
        let oscillatory = OscillatoryParameters::new(3e-4, 1e-3);
        let key = serde_json::to_string(&oscillatory).unwrap();
        assert!(key.contains("\"amplitude\":0.0003") && key.contains("\"angular_frequency\":0.001"), "{key}");
        let file = in_campaign_names(&key);
        assert!(file.contains("\"gamma\":0.0003") && file.contains("\"omega\":0.001"), "{file}");
        assert!(!file.contains("amplitude") && !file.contains("angular_frequency"), "{file}");
        assert_eq!(serde_json::from_str::<OscillatoryParameters>(&file).unwrap(), oscillatory);
        assert_eq!(serde_json::from_str::<OscillatoryParameters>(&key).unwrap(), oscillatory);
        // the step strain, of any sign; every other field and value as the key has them
        let step = StepParameters { gamma: -1e-6, ..StepParameters::new(1e-3) };
        let key = serde_json::to_string(&step).unwrap();
        let file = in_campaign_names(&key);
        assert!(file.contains("\"gamma\":-1e-6") && !file.contains("strain"), "{file}");
        assert_eq!(serde_json::from_str::<StepParameters>(&file).unwrap(), step);
        let fields = |j: &str| serde_json::from_str::<serde_json::Map<String, serde_json::Value>>(j).unwrap().len();
        assert_eq!(fields(&file), fields(&key));
        // a field already named as the campaign names it is left as it is; text stays text
        assert_eq!(in_campaign_names(r#"{"gamma":1.0,"strain":2.0}"#), r#"{"gamma":1.0,"strain":2.0}"#);
        assert_eq!(in_campaign_names("{}"), "{}");
        assert_eq!(in_campaign_names("not json"), "not json");
    }
}

/// The integrator of the overdamped equation (eqn 2) in step strain and oscillatory shear.
///
/// - `euler`: explicit Euler at a fixed step `Δt` (`crate::kernel::overdamped`), stable for
///   `Δt < 2/λ_max`, first order: the default, and what every campaign without an `integrator`
///   key runs (its job keys do not name it).
/// - `rkc`: the Runge–Kutta–Chebyshev method with error control (`crate::kernel::rkc`),
///   second order, its step set by its `tolerance`: tens of times fewer force evaluations where
///   the relaxation is slow (docs/benchmarks.md).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Integrator {
    /// Explicit Euler at fixed `Δt`.
    #[default]
    Euler,
    /// Runge–Kutta–Chebyshev with error control.
    Rkc,
}

impl Integrator {
    /// True for the default (kept out of the canonical parameters, so job keys of campaigns
    /// written before the choice existed do not change).
    pub fn is_euler(&self) -> bool {
        *self == Self::Euler
    }

    /// `"euler"` or `"rkc"`.
    pub fn as_str(&self) -> &'static str {
        match self {
            Self::Euler => "euler",
            Self::Rkc => "rkc",
        }
    }

    /// Parses `"euler"` or `"rkc"` (the error names the field and the allowed values).
    pub fn parse(field: &str, s: &str) -> Result<Self, ParameterError> {
        match s {
            "euler" => Ok(Self::Euler),
            "rkc" => Ok(Self::Rkc),
            _ => Err(ParameterError::rule(field, format!("{s:?}"), "\"euler\" or \"rkc\"")),
        }
    }
}

/// The RKC tolerance: the RMS local error per step relative to the strain (`γ` of a step,
/// `γ0` of a cycle).
pub const INTEGRATOR_TOLERANCE: Range = Range::closed(1e-12, 1e-1);
