//! The summary `jamrheo run` prints at the end of a campaign: its jobs by state, then the
//! aggregated moduli (mean ± standard error over seeds, the numbers of `jamrheo query
//! moduli`, [`super::aggregate`]): `φJ`; per δφ `G_qs` at the smallest strain; per (δφ, γ)
//! `G(0)` and `G(∞)` of the step strain; per (δφ, ω, γ) `G'` and `G''`; per (δφ, γ) the modes'
//! `G_aff` and `G_qs`. Samples not stationary (or not converged) are left out and counted as
//! `excl.`.

use super::aggregate::{self, Aggregate, SliceKey};
use super::tables::aligned;
use crate::engine::graph::JobKind;
use crate::engine::store::{JobRecord, JobState, StatusReport};
use crate::engine::worker;
use crate::protocol::aqs::names as aqs;
use crate::protocol::modes::names as modes;
use crate::protocol::oscillatory::names as oscillatory;
use crate::protocol::prepare::names as prepare;
use crate::protocol::step::names as step;
use std::fmt::Write as _;

/// The aggregates of scalar `name` of `kind`'s jobs per grid point, as `jamrheo query moduli`
/// makes them: succeeded samples only, those not stationary (or not converged) and non-finite
/// values left out and counted.
fn aggregates(jobs: &[JobRecord], kind: JobKind, name: &str) -> Vec<Aggregate> {
    let of_kind: Vec<JobRecord> = jobs.iter().filter(|j| j.kind == kind).cloned().collect();
    aggregate::aggregate(&aggregate::scalar_samples(&of_kind, name))
}

/// The aggregate in `list` at `slice`'s point (the same coordinates).
fn at<'a>(list: &'a [Aggregate], slice: &SliceKey) -> Option<&'a Aggregate> {
    list.iter().find(|a| a.slice.point == slice.point)
}

fn pm(a: Option<&Aggregate>) -> String {
    match a {
        Some(a) if a.stats.n > 0 => format!("{:.6e} ± {:.3e}", a.stats.mean, a.stats.se),
        _ => "-".to_string(),
    }
}

/// `n` of an aggregate and, when any sample was left out, how many (`3 (1 excl.)`).
fn count(a: &Aggregate, excluded: &mut bool) -> String {
    if a.n_not_stationary > 0 {
        *excluded = true;
        format!("{} ({} excl.)", a.stats.n, a.n_not_stationary)
    } else {
        a.stats.n.to_string()
    }
}

/// One table of the summary: a protocol's quantity (and a second one beside it) per grid point.
struct Section {
    kind: JobKind,
    title: &'static str,
    /// The quantities' scalar names and column headers.
    first: (&'static str, &'static str),
    second: (&'static str, &'static str),
}

const SECTIONS: [Section; 3] = [
    Section {
        kind: JobKind::Step,
        title: "step strain: G(0) = σ(0⁺)/γ and G(∞) = σ(∞)/γ",
        first: (step::G_0, "G(0) (mean ± s.e.)"),
        second: (step::G_INF, "G(∞) (mean ± s.e.)"),
    },
    Section {
        kind: JobKind::Oscillatory,
        title: "oscillatory shear: G'(ω, γ) and G''(ω, γ) in the stationary state (eqn 6)",
        first: (oscillatory::STORAGE_MODULUS, "G' (mean ± s.e.)"),
        second: (oscillatory::LOSS_MODULUS, "G'' (mean ± s.e.)"),
    },
    Section {
        kind: JobKind::Modes,
        title: "modes (relaxed step configuration): G_aff and G_qs = L⁻²(∂²U/∂γ² − Ξᵀ H⁺ Ξ)",
        first: (modes::G_AFF, "G_aff (mean ± s.e.)"),
        second: (modes::G_QS_MODES, "G_qs (mean ± s.e.)"),
    },
];

impl Section {
    /// The section's table, empty when the campaign has none of its results.
    fn text(&self, jobs: &[JobRecord], excluded: &mut bool) -> String {
        let first = aggregates(jobs, self.kind, self.first.0);
        if first.is_empty() {
            return String::new();
        }
        let second = aggregates(jobs, self.kind, self.second.0);
        let x = |v: Option<f64>| format!("{:.4e}", v.unwrap_or(f64::NAN));
        let rows = first.iter().map(|a| {
            let mut r: Vec<String> = self.kind.axes().iter().map(|c| x(a.slice.point.get(c))).collect();
            r.extend([pm(Some(a)), pm(at(&second, &a.slice)), count(a, excluded)]);
            r
        });
        let header = self.kind.axes().iter().map(|c| c.symbol()).chain([self.first.1, self.second.1, "n"]);
        format!("\n{}\n{}", self.title, aligned(header.map(String::from).collect(), rows.collect::<Vec<_>>(), &[]))
    }
}

/// The jobs by state, and those waiting for protocols this build lacks.
fn states(campaign: &str, status: &StatusReport) -> String {
    use JobState::*;
    let total: i64 = status.states.values().sum();
    let counts = [Succeeded, Failed, Dead, Blocked, Cancelled, Pending].map(|s| format!("{} {s}", status.count(s)));
    let mut out = format!("campaign {campaign}: {total} jobs — {}\n", counts.join(", "));
    let unsupported: Vec<String> = JobKind::ALL
        .into_iter()
        .filter(|k| worker::protocol_for(*k).is_none())
        .filter_map(|k| {
            let n = status.count_of(k.as_str(), Pending);
            (n > 0).then(|| format!("{n} {k}"))
        })
        .collect();
    if !unsupported.is_empty() {
        let _ = writeln!(out, "waiting for protocols this build lacks: {}", unsupported.join(", "));
    }
    out
}

/// The summary of a campaign's `jobs` and `status` (see the module's documentation).
pub fn campaign(campaign: &str, jobs: &[JobRecord], status: &StatusReport) -> String {
    let mut out = states(campaign, status);
    let mut excluded = false;
    let phi = aggregates(jobs, JobKind::Prepare, prepare::PHI_J);
    if let Some(a) = phi.first().filter(|a| a.stats.n > 0) {
        let _ = writeln!(out, "\nφJ = {} (n = {})", pm(Some(a)).trim(), count(a, &mut excluded));
    }
    let gqs = aggregates(jobs, JobKind::Aqs, aqs::G_QS_FIRST);
    if !gqs.is_empty() {
        let g1 = jobs.iter().find_map(|j| (j.kind == JobKind::Aqs).then(|| j.scalars.get(aqs::GAMMA_FIRST)).flatten());
        let _ = writeln!(
            out,
            "\nquasi-static shear: G_qs at the smallest strain (γ = {})",
            g1.map(|g| format!("{g:e}")).unwrap_or_else(|| "?".into())
        );
        let x = |v: Option<f64>| format!("{:.4e}", v.unwrap_or(f64::NAN));
        let rows: Vec<Vec<String>> =
            gqs.iter().map(|a| vec![x(a.slice.point.dphi), pm(Some(a)), count(a, &mut excluded)]).collect();
        out.push_str(&aligned(vec!["δφ".into(), "G_qs (mean ± s.e.)".into(), "n".into()], rows, &[]));
    }
    for s in &SECTIONS {
        out.push_str(&s.text(jobs, &mut excluded));
    }
    if excluded {
        out.push_str(
            "\nexcl.: samples that finished but never became stationary (or did not converge), left out of the \
             means as in `jamrheo query moduli` (its n_not_stationary)\n",
        );
    }
    out
}
