//! Revisions of a campaign: each accepted submission of a campaign name whose content differs
//! from the current one is a new revision (1, 2, …), kept with its canonical content, hash,
//! time, user and host. A resubmission is classified against the current revision's jobs:
//!
//! - the same canonical content and the same jobs: [`Change::Unchanged`], a no-op;
//! - every current job still in the new expansion: [`Change::Extension`], accepted as a new
//!   revision ("+K jobs", K ≥ 0);
//! - anything else (a changed N, α, t_max, a removed grid point…): [`Change::Incompatible`],
//!   refused with a summary of what differs unless the submission replaces the revision
//!   ([`Revise::Replace`]): then the jobs that left stop being the campaign's (pending ones
//!   are cancelled where no other live campaign lists them; finished ones keep their files but
//!   leave the campaign's aggregation).
//!
//! The canonical content is the campaign file's TOML as JSON with sorted keys: comments,
//! layout, key order and number spelling (`1e-2` vs `0.01`) do not change it.

use super::graph::JobKind;
use serde_json::Value;
use sha2::{Digest, Sha256};
use std::collections::{BTreeMap, HashSet};

/// How a submission treats a campaign whose current revision it does not extend.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum Revise {
    /// Refuse it (the default): only identical content or pure extensions are accepted.
    #[default]
    Extend,
    /// Make it the current revision (`submit --replace`).
    Replace,
}

/// The canonical content of a campaign file's TOML text: JSON with sorted keys.
pub fn canonical(text: &str) -> Result<String, String> {
    let value: toml::Table = toml::from_str(text).map_err(|e| e.message().to_string())?;
    let json = serde_json::to_value(value).map_err(|e| e.to_string())?;
    Ok(sorted(json).to_string())
}

fn sorted(v: Value) -> Value {
    match v {
        Value::Object(m) => {
            let m: BTreeMap<String, Value> = m.into_iter().map(|(k, v)| (k, sorted(v))).collect();
            Value::Object(m.into_iter().collect())
        }
        Value::Array(a) => Value::Array(a.into_iter().map(sorted).collect()),
        other => other,
    }
}

/// Hex SHA-256 of a canonical content.
pub fn hash(canonical: &str) -> String {
    hex::encode(Sha256::digest(canonical.as_bytes()))
}

/// Who submits: the user (`$USER`, else `$LOGNAME`, else "unknown") and the host.
pub fn submitter() -> (String, String) {
    let user = std::env::var("USER").or_else(|_| std::env::var("LOGNAME")).unwrap_or_else(|_| "unknown".into());
    (user, super::host::hostname())
}

/// What a resubmission changes.
#[derive(Clone, Debug, PartialEq)]
pub enum Change {
    /// The first submission of the name.
    New,
    /// Identical content and jobs: nothing to do.
    Unchanged,
    /// Every current job stays; `joins` are new.
    Extension { joins: usize },
    /// Jobs would leave.
    Incompatible(Difference),
}

/// What differs between two revisions.
#[derive(Clone, Debug, PartialEq, Default)]
pub struct Difference {
    /// `field: old → new` for every changed field of the file (dotted paths).
    pub fields: Vec<String>,
    /// Jobs that would leave, per kind.
    pub leave: BTreeMap<JobKind, usize>,
    /// Jobs that would join, per kind.
    pub join: BTreeMap<JobKind, usize>,
}

impl Difference {
    /// One line: the fields changed and the jobs that would leave and join.
    pub fn summary(&self) -> String {
        let per_kind = |m: &BTreeMap<JobKind, usize>| {
            let n: usize = m.values().sum();
            let parts: Vec<String> = m.iter().map(|(k, n)| format!("{n} {k}")).collect();
            if n == 0 {
                "0".to_string()
            } else {
                format!("{n} ({})", parts.join(", "))
            }
        };
        let fields = if self.fields.is_empty() { "no field".to_string() } else { self.fields.join("; ") };
        format!("changed {fields}; jobs that would leave: {}, join: {}", per_kind(&self.leave), per_kind(&self.join))
    }
}

/// Classifies a resubmission: `old` is the current revision's canonical content and its jobs
/// (key → kind), `new` the submitted one's.
pub fn classify(
    old: Option<(&str, &BTreeMap<String, JobKind>)>,
    new_canonical: &str,
    new_jobs: &BTreeMap<String, JobKind>,
) -> Change {
    let Some((old_canonical, old_jobs)) = old else {
        return Change::New;
    };
    let count = |from: &BTreeMap<String, JobKind>, not_in: &BTreeMap<String, JobKind>| {
        let mut m: BTreeMap<JobKind, usize> = BTreeMap::new();
        for (key, kind) in from {
            if !not_in.contains_key(key) {
                *m.entry(*kind).or_default() += 1;
            }
        }
        m
    };
    let leave = count(old_jobs, new_jobs);
    let join = count(new_jobs, old_jobs);
    if leave.is_empty() && join.is_empty() && old_canonical == new_canonical {
        return Change::Unchanged;
    }
    if leave.is_empty() {
        return Change::Extension { joins: join.values().sum() };
    }
    Change::Incompatible(Difference { fields: changed_fields(old_canonical, new_canonical), leave, join })
}

/// `path: old → new` for every leaf of two canonical contents that differs (a whole array is
/// one leaf; a missing field reads "(default)").
pub fn changed_fields(old: &str, new: &str) -> Vec<String> {
    let parse = |s: &str| serde_json::from_str::<Value>(s).unwrap_or(Value::Null);
    let (mut a, mut b) = (BTreeMap::new(), BTreeMap::new());
    flatten("", &parse(old), &mut a);
    flatten("", &parse(new), &mut b);
    let keys: HashSet<&String> = a.keys().chain(b.keys()).collect();
    let mut keys: Vec<&String> = keys.into_iter().collect();
    keys.sort();
    let shown = |v: Option<&String>| v.cloned().unwrap_or_else(|| "(default)".into());
    keys.into_iter()
        .filter(|k| a.get(*k) != b.get(*k))
        .map(|k| format!("{k}: {} → {}", shown(a.get(k)), shown(b.get(k))))
        .collect()
}

fn flatten(prefix: &str, v: &Value, out: &mut BTreeMap<String, String>) {
    match v {
        Value::Object(m) => {
            for (k, v) in m {
                let path = if prefix.is_empty() { k.clone() } else { format!("{prefix}.{k}") };
                flatten(&path, v, out);
            }
        }
        other => {
            out.insert(prefix.to_string(), other.to_string());
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn jobs(keys: &[(&str, JobKind)]) -> BTreeMap<String, JobKind> {
        keys.iter().map(|(k, kind)| (k.to_string(), *kind)).collect()
    }

    #[test]
    fn canonical_content_ignores_comments_layout_order_and_number_spelling() {
        let a = canonical("# a comment\nname = \"x\"\nn = 32\n[aqs]\ndphi = [1e-2]\n").unwrap();
        let b = canonical("n = 32\nname = \"x\"   # trailing\n\n[aqs]\ndphi = [0.01]\n").unwrap();
        assert_eq!(a, b);
        assert_eq!(hash(&a), hash(&b));
        assert_eq!(hash(&a).len(), 64);
        assert_ne!(a, canonical("name = \"x\"\nn = 64\n[aqs]\ndphi = [0.01]\n").unwrap());
    }

    #[test]
    fn resubmissions_are_unchanged_extensions_or_incompatible() {
        let c1 = canonical("n = 32\n[aqs]\ndphi = [1e-2]\n").unwrap();
        let old = jobs(&[("p", JobKind::Prepare), ("k", JobKind::Packing), ("a", JobKind::Aqs)]);
        assert_eq!(classify(None, &c1, &old), Change::New);
        assert_eq!(classify(Some((&c1, &old)), &c1, &old), Change::Unchanged);
        let c2 = canonical("n = 32\n[aqs]\ndphi = [1e-2, 2e-2]\n").unwrap();
        let wider = jobs(&[
            ("p", JobKind::Prepare),
            ("k", JobKind::Packing),
            ("a", JobKind::Aqs),
            ("k2", JobKind::Packing),
            ("a2", JobKind::Aqs),
        ]);
        assert_eq!(classify(Some((&c1, &old)), &c2, &wider), Change::Extension { joins: 2 });
        let c3 = canonical("n = 64\n[aqs]\ndphi = [1e-2]\n").unwrap();
        let other = jobs(&[("P", JobKind::Prepare), ("K", JobKind::Packing), ("A", JobKind::Aqs)]);
        let Change::Incompatible(d) = classify(Some((&c1, &old)), &c3, &other) else { panic!("N changed") };
        assert_eq!(d.fields, ["n: 32 → 64"]);
        assert_eq!(d.leave.values().sum::<usize>(), 3);
        assert_eq!(
            d.summary(),
            "changed n: 32 → 64; jobs that would leave: 3 (1 prepare, 1 packing, 1 aqs), join: 3 (1 prepare, 1 packing, 1 aqs)"
        );
    }

    #[test]
    fn changed_fields_name_dotted_paths_and_defaults() {
        let a = canonical("n = 32\n[step]\ngamma = [1e-3]\n").unwrap();
        let b = canonical("n = 32\n[step]\ngamma = [1e-3]\nt_max = 100.0\n").unwrap();
        assert_eq!(changed_fields(&a, &b), ["step.t_max: (default) → 100.0"]);
    }
}
