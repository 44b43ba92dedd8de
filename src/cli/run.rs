//! `jamrheo run FILE`: submit + work until done + the aggregated moduli table (mean ± standard
//! error over seeds, `analysis::aggregate::Stats`): `φJ`; per δφ `G_qs` at the smallest strain; per (δφ, γ) `G(0)` and
//! `G(∞)` of the step strain; counts of jobs.

use super::db;
use super::work::WorkArgs;
use anyhow::Result;
use jamrheo::engine::graph::JobKind;
use jamrheo::engine::store::{JobStore, ResultRow};
use jamrheo::engine::worker;
use jamrheo::protocol::aqs::names as aqs;
use jamrheo::protocol::modes::names as modes;
use jamrheo::protocol::oscillatory::names as oscillatory;
use jamrheo::protocol::prepare::names as prepare;
use jamrheo::protocol::step::names as step;
use std::collections::BTreeMap;
use std::path::Path;

/// Groups `name` of `kind` by a coordinate key (as f64 bits, to keep grid values exact).
fn group(
    rows: &[ResultRow],
    kind: JobKind,
    name: &str,
    coords: impl Fn(&ResultRow) -> Vec<f64>,
) -> BTreeMap<Vec<OrdF64>, Vec<f64>> {
    let mut m: BTreeMap<Vec<OrdF64>, Vec<f64>> = BTreeMap::new();
    for r in rows.iter().filter(|r| r.kind == kind && r.name == name) {
        m.entry(coords(r).into_iter().map(OrdF64).collect()).or_default().push(r.value);
    }
    m
}

#[derive(Clone, Copy, PartialEq)]
struct OrdF64(f64);
impl PartialOrd for OrdF64 {
    fn partial_cmp(&self, o: &Self) -> Option<std::cmp::Ordering> {
        Some(self.cmp(o))
    }
}
impl Eq for OrdF64 {}
impl Ord for OrdF64 {
    fn cmp(&self, o: &Self) -> std::cmp::Ordering {
        self.0.total_cmp(&o.0)
    }
}

fn pm(v: &[f64]) -> String {
    let s = jamrheo::analysis::aggregate::Stats::of(v);
    let (m, e) = (s.mean, s.se);
    format!("{m:>13.6e} ± {e:<11.3e}")
}

/// Prints the aggregated table of a campaign.
pub fn print_table(campaign: &str, rows: &[ResultRow], status: &jamrheo::engine::store::StatusReport) {
    let s = &status.states;
    let total: i64 = s.values().sum();
    println!(
        "campaign {campaign}: {total} jobs — {} succeeded, {} failed, {} dead, {} blocked, {} cancelled, {} pending",
        s["succeeded"], s["failed"], s["dead"], s["blocked"], s["cancelled"], s["pending"]
    );
    let unsupported: Vec<String> = JobKind::ALL
        .into_iter()
        .filter(|k| worker::protocol_for(*k).is_none())
        .filter_map(|k| {
            let n = status.kinds.get(k.as_str()).map(|c| c["pending"]).unwrap_or(0);
            (n > 0).then(|| format!("{n} {k}"))
        })
        .collect();
    if !unsupported.is_empty() {
        println!("waiting for protocols this build lacks: {}", unsupported.join(", "));
    }
    let phi = group(rows, JobKind::Prepare, prepare::PHI_J, |_| vec![]);
    if let Some(v) = phi.values().next() {
        println!("\nφJ = {} (n = {})", pm(v).trim(), v.len());
    }
    let gqs = group(rows, JobKind::Aqs, aqs::G_QS_FIRST, |r| vec![r.dphi.unwrap_or(f64::NAN)]);
    if !gqs.is_empty() {
        let g1 = rows.iter().find(|r| r.kind == JobKind::Aqs && r.name == aqs::GAMMA_FIRST).map(|r| r.value);
        println!(
            "\nquasi-static shear: G_qs at the smallest strain (γ = {})",
            g1.map(|g| format!("{g:e}")).unwrap_or_else(|| "?".into())
        );
        println!("{:>12}  {:>27}  {:>4}", "δφ", "G_qs (mean ± s.e.)", "n");
        for (k, v) in &gqs {
            println!("{:>12.4e}  {}  {:>4}", k[0].0, pm(v), v.len());
        }
    }
    let g0 = group(rows, JobKind::Step, step::G_0, |r| vec![r.dphi.unwrap_or(f64::NAN), r.gamma.unwrap_or(f64::NAN)]);
    let ginf =
        group(rows, JobKind::Step, step::G_INF, |r| vec![r.dphi.unwrap_or(f64::NAN), r.gamma.unwrap_or(f64::NAN)]);
    if !g0.is_empty() {
        println!("\nstep strain: G(0) = σ(0⁺)/γ and G(∞) = σ(∞)/γ");
        println!("{:>12} {:>12}  {:>27}  {:>27}  {:>4}", "δφ", "γ", "G(0) (mean ± s.e.)", "G(∞) (mean ± s.e.)", "n");
        for (k, v) in &g0 {
            let inf = ginf.get(k).cloned().unwrap_or_default();
            println!(
                "{:>12.4e} {:>12.4e}  {}  {}  {:>4}",
                k[0].0,
                k[1].0,
                pm(v),
                if inf.is_empty() { format!("{:>27}", "-") } else { pm(&inf) },
                v.len()
            );
        }
    }
    let coords =
        |r: &ResultRow| vec![r.dphi.unwrap_or(f64::NAN), r.omega.unwrap_or(f64::NAN), r.gamma.unwrap_or(f64::NAN)];
    let storage = group(rows, JobKind::Oscillatory, oscillatory::STORAGE_MODULUS, coords);
    let loss = group(rows, JobKind::Oscillatory, oscillatory::LOSS_MODULUS, coords);
    if !storage.is_empty() {
        println!("\noscillatory shear: G'(ω, γ) and G''(ω, γ) in the stationary state (eqn 6)");
        println!(
            "{:>12} {:>12} {:>12}  {:>27}  {:>27}  {:>4}",
            "δφ", "ω", "γ", "G' (mean ± s.e.)", "G'' (mean ± s.e.)", "n"
        );
        for (k, v) in &storage {
            let l = loss.get(k).cloned().unwrap_or_default();
            println!("{:>12.4e} {:>12.4e} {:>12.4e}  {}  {}  {:>4}", k[0].0, k[1].0, k[2].0, pm(v), pm(&l), v.len());
        }
    }
    let at = |r: &ResultRow| vec![r.dphi.unwrap_or(f64::NAN), r.gamma.unwrap_or(f64::NAN)];
    let g_aff = group(rows, JobKind::Modes, modes::G_AFF, at);
    let g_qs = group(rows, JobKind::Modes, modes::G_QS_MODES, at);
    if !g_aff.is_empty() {
        println!("\nmodes (relaxed step configuration): G_aff and G_qs = L⁻²(∂²U/∂γ² − Ξᵀ H⁺ Ξ)");
        println!("{:>12} {:>12}  {:>27}  {:>27}  {:>4}", "δφ", "γ", "G_aff (mean ± s.e.)", "G_qs (mean ± s.e.)", "n");
        for (k, v) in &g_aff {
            let q = g_qs.get(k).cloned().unwrap_or_default();
            println!("{:>12.4e} {:>12.4e}  {}  {}  {:>4}", k[0].0, k[1].0, pm(v), pm(&q), v.len());
        }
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
    let rows = rt.block_on(store.campaign_results(&c.name))?;
    let status = rt.block_on(store.status(Some(&c.name)))?;
    rt.block_on(store.close());
    if summary.interrupted > 0 {
        eprintln!(
            "interrupted: {} jobs checkpointed; `jamrheo run` again (or `jamrheo work`) continues",
            summary.interrupted
        );
    }
    print_table(&c.name, &rows, &status);
    super::work::verdict(&unsuccessful)
}
