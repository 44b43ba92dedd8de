//! `jamrheo run FILE`: submit + work until done + the aggregated moduli table (mean ± standard
//! error over seeds, `analysis::aggregate`, the numbers of `jamrheo query moduli`): `φJ`; per δφ `G_qs` at the smallest strain; per (δφ, γ) `G(0)` and
//! `G(∞)` of the step strain; counts of jobs.

use super::db;
use super::work::WorkArgs;
use anyhow::Result;
use jamrheo::analysis::aggregate::{self, Aggregate, GridPoint};
use jamrheo::engine::graph::JobKind;
use jamrheo::engine::store::{JobFilter, JobRecord, JobState};
use jamrheo::engine::worker;
use jamrheo::protocol::aqs::names as aqs;
use jamrheo::protocol::modes::names as modes;
use jamrheo::protocol::oscillatory::names as oscillatory;
use jamrheo::protocol::prepare::names as prepare;
use jamrheo::protocol::step::names as step;
use std::path::Path;

/// The aggregates of scalar `name` of `kind`'s jobs per grid point, as `jamrheo query moduli`
/// makes them (`analysis::aggregate`): succeeded samples only, those not stationary (or not
/// converged) and non-finite values left out and counted.
fn aggregates(jobs: &[JobRecord], kind: JobKind, name: &str) -> Vec<Aggregate> {
    let of_kind: Vec<JobRecord> = jobs.iter().filter(|j| j.kind == kind).cloned().collect();
    aggregate::aggregate(&aggregate::scalar_samples(&of_kind, name))
}

/// The aggregate of `name` of `kind` at `point` (same δφ, ω, γ).
fn at<'a>(list: &'a [Aggregate], point: &GridPoint) -> Option<&'a Aggregate> {
    list.iter().find(|a| a.point.dphi == point.dphi && a.point.omega == point.omega && a.point.gamma == point.gamma)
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

fn x(v: Option<f64>) -> String {
    format!("{:.4e}", v.unwrap_or(f64::NAN))
}

/// An aligned table of `header` and `rows` (`style::aligned`).
fn table(header: &[&str], rows: Vec<Vec<String>>) -> String {
    super::style::aligned(header.iter().map(|h| h.to_string()).collect(), rows, &[])
}

/// Prints the aggregated table of a campaign: the same numbers as `jamrheo query moduli`
/// (samples not stationary, or not converged, are left out, and counted as `excl.`).
pub fn print_table(campaign: &str, jobs: &[JobRecord], status: &jamrheo::engine::store::StatusReport) {
    use JobState::*;
    let total: i64 = status.states.values().sum();
    let counts = [Succeeded, Failed, Dead, Blocked, Cancelled, Pending].map(|s| format!("{} {s}", status.count(s)));
    println!("campaign {campaign}: {total} jobs — {}", counts.join(", "));
    let unsupported: Vec<String> = JobKind::ALL
        .into_iter()
        .filter(|k| worker::protocol_for(*k).is_none())
        .filter_map(|k| {
            let n = status.count_of(k.as_str(), Pending);
            (n > 0).then(|| format!("{n} {k}"))
        })
        .collect();
    if !unsupported.is_empty() {
        println!("waiting for protocols this build lacks: {}", unsupported.join(", "));
    }
    let mut excluded = false;
    let phi = aggregates(jobs, JobKind::Prepare, prepare::PHI_J);
    if let Some(a) = phi.first().filter(|a| a.stats.n > 0) {
        println!("\nφJ = {} (n = {})", pm(Some(a)).trim(), count(a, &mut excluded));
    }
    let gqs = aggregates(jobs, JobKind::Aqs, aqs::G_QS_FIRST);
    if !gqs.is_empty() {
        let g1 = jobs.iter().find_map(|j| (j.kind == JobKind::Aqs).then(|| j.scalars.get(aqs::GAMMA_FIRST)).flatten());
        println!(
            "\nquasi-static shear: G_qs at the smallest strain (γ = {})",
            g1.map(|g| format!("{g:e}")).unwrap_or_else(|| "?".into())
        );
        let rows = gqs.iter().map(|a| vec![x(a.point.dphi), pm(Some(a)), count(a, &mut excluded)]).collect();
        print!("{}", table(&["δφ", "G_qs (mean ± s.e.)", "n"], rows));
    }
    let g0 = aggregates(jobs, JobKind::Step, step::G_0);
    let ginf = aggregates(jobs, JobKind::Step, step::G_INF);
    if !g0.is_empty() {
        println!("\nstep strain: G(0) = σ(0⁺)/γ and G(∞) = σ(∞)/γ");
        let rows = g0
            .iter()
            .map(|a| {
                vec![x(a.point.dphi), x(a.point.gamma), pm(Some(a)), pm(at(&ginf, &a.point)), count(a, &mut excluded)]
            })
            .collect();
        print!("{}", table(&["δφ", "γ", "G(0) (mean ± s.e.)", "G(∞) (mean ± s.e.)", "n"], rows));
    }
    let storage = aggregates(jobs, JobKind::Oscillatory, oscillatory::STORAGE_MODULUS);
    let loss = aggregates(jobs, JobKind::Oscillatory, oscillatory::LOSS_MODULUS);
    if !storage.is_empty() {
        println!("\noscillatory shear: G'(ω, γ) and G''(ω, γ) in the stationary state (eqn 6)");
        let rows = storage
            .iter()
            .map(|a| {
                vec![
                    x(a.point.dphi),
                    x(a.point.omega),
                    x(a.point.gamma),
                    pm(Some(a)),
                    pm(at(&loss, &a.point)),
                    count(a, &mut excluded),
                ]
            })
            .collect();
        print!("{}", table(&["δφ", "ω", "γ", "G' (mean ± s.e.)", "G'' (mean ± s.e.)", "n"], rows));
    }
    let g_aff = aggregates(jobs, JobKind::Modes, modes::G_AFF);
    let g_qs = aggregates(jobs, JobKind::Modes, modes::G_QS_MODES);
    if !g_aff.is_empty() {
        println!("\nmodes (relaxed step configuration): G_aff and G_qs = L⁻²(∂²U/∂γ² − Ξᵀ H⁺ Ξ)");
        let rows = g_aff
            .iter()
            .map(|a| {
                vec![x(a.point.dphi), x(a.point.gamma), pm(Some(a)), pm(at(&g_qs, &a.point)), count(a, &mut excluded)]
            })
            .collect();
        print!("{}", table(&["δφ", "γ", "G_aff (mean ± s.e.)", "G_qs (mean ± s.e.)", "n"], rows));
    }
    if excluded {
        println!(
            "\nexcl.: samples that finished but never became stationary (or did not converge), left out of the \
             means as in `jamrheo query moduli` (its n_not_stationary)"
        );
    }
}

/// `jamrheo run FILE`.
pub fn run(
    file: &Path,
    a: &WorkArgs,
    memory: &super::submit::MemoryArgs,
    revise: &super::submit::ReviseArgs,
) -> Result<()> {
    let rt = db::runtime()?;
    let (c, report) = super::submit::submit_within(&rt, file, &a.db, memory, revise.revise())?;
    super::style::info(super::submit::report_line(&report));
    let mut scoped = a.clone();
    if !scoped.campaigns.contains(&c.name) {
        scoped.campaigns.push(c.name.clone());
    }
    let (summary, unsuccessful) = super::work::work(&rt, &scoped)?;
    let store = db::open(&rt, &a.db)?;
    let jobs = rt.block_on(store.campaign_jobs(&c.name, &JobFilter::default()))?;
    let status = rt.block_on(store.status(Some(&c.name)))?;
    rt.block_on(store.close());
    if summary.interrupted > 0 {
        eprintln!(
            "interrupted: {} jobs checkpointed; `jamrheo run` again (or `jamrheo work`) continues",
            summary.interrupted
        );
    }
    print_table(&c.name, &jobs, &status);
    super::work::verdict(&unsuccessful)
}
