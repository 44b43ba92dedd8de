//! Kernel benchmarks on the peers' shared workload (see `docs/benchmarks.md`).
//!
//! Workload: `../shared/peers/config.h5` — N = 1156 bidisperse harmonic discs at φ = 0.86, a
//! uniform random start — the same file LAMMPS and jax-md are run on in `../shared/peers/`.
//! The path can be overridden with `JAMRHEO_PEERS_CONFIG`; when the file is missing every
//! benchmark prints a message and is skipped (the suite still succeeds).
//!
//! Groups:
//! - `force_evaluation/{n1156_random,n1156_minimized}`: one `Interaction::evaluate` with the
//!   neighbour list already built (throughput: 1 element = 1 evaluation);
//! - `fire/n1156_from_shared_start`: the whole `Fire::minimize` from the random start to
//!   mean |F| < 1e-14 with `FireParameters::default()`;
//! - `overdamped/n1156_shear_1e-4`: 1000 `Overdamped::step`s under `LinearShear { rate: 1e-4 }`
//!   at dt = 0.01 from the FIRE minimum (throughput: 1 element = 1 step);
//! - `neighbour_rebuild/n1156`: one `NeighbourList::build` on the minimum.
//!
//! Besides criterion's statistics, the FIRE and overdamped groups print one-shot figures
//! (iterations, µs per iteration / step) and their ratios to the peer baselines of
//! `../shared/peers/README.md`, measured outside criterion's timing.
//!
//! Run: `cargo bench --bench kernel` (the whole suite takes well under 2 minutes).

use std::hint::black_box;
use std::path::PathBuf;
use std::sync::OnceLock;
use std::time::{Duration, Instant};

use criterion::{criterion_group, criterion_main, BatchSize, Criterion, SamplingMode, Throughput};
use jamrheo::io::packing::read_packing;
use jamrheo::kernel::interaction::{force_norms, DEFAULT_SKIN};
use jamrheo::kernel::simd::Isa;
use jamrheo::kernel::overdamped::{LinearShear, Overdamped};
use jamrheo::kernel::{
    Configuration, DtGrowth, Fire, FireParameters, ForceField, Interaction, NeighbourList,
    SoftSpherePotential,
};

/// Peer baselines (`../shared/peers/README.md`, one core of this kind of machine).
const LAMMPS_FIRE_US_PER_ITERATION: f64 = 42.0; // to max|F_i| < 1e-14, 6674 iterations
const LAMMPS_FIRE_TOTAL_S: f64 = 0.282;
const LAMMPS_OVERDAMPED_US_PER_STEP: f64 = 24.9;
const JAXMD_FIRE_MEAN_TOTAL_S: f64 = 1.67; // to mean|F| < 1e-14, 10719 iterations
const JAXMD_FIRE_MEAN_ITERATIONS: f64 = 10719.0;
const JAXMD_OVERDAMPED_US_PER_STEP: f64 = 70.9;

const SHEAR_RATE: f64 = 1e-4;
const DT: f64 = 0.01;
const OVERDAMPED_STEPS: usize = 1000;
/// One-shot run with as many steps as the peers' benchmark B (1e5), printed outside criterion.
const OVERDAMPED_PEER_STEPS: usize = 100_000;

/// The shared start and its FIRE minimum, loaded and minimised once.
struct Workload {
    potential: SoftSpherePotential,
    random: Configuration,
    minimum: Configuration,
    fire_iterations: u64,
}

fn config_path() -> PathBuf {
    match std::env::var_os("JAMRHEO_PEERS_CONFIG") {
        Some(p) => PathBuf::from(p),
        None => PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../shared/peers/config.h5"),
    }
}

fn workload() -> Option<&'static Workload> {
    static WORKLOAD: OnceLock<Option<Workload>> = OnceLock::new();
    WORKLOAD
        .get_or_init(|| {
            let path = config_path();
            if !path.exists() {
                println!(
                    "kernel benches: peers' config {} not found (set JAMRHEO_PEERS_CONFIG): skipping",
                    path.display()
                );
                return None;
            }
            let packing = match read_packing(&path) {
                Ok(p) => p,
                Err(e) => {
                    println!("kernel benches: cannot read {}: {e}: skipping", path.display());
                    return None;
                }
            };
            let random = packing.configuration;
            let potential = packing.potential;
            let mut minimum = random.clone();
            let mut field = Interaction::new(potential);
            let m = Fire::new()
                .minimize(&mut field, &mut minimum, &FireParameters::default())
                .expect("FIRE from the shared start converges");
            assert!(m.mean_force < 1e-14, "mean |F| = {} at the minimum", m.mean_force);
            println!(
                "kernel benches: {} — N = {}, φ = {:.4}, L = {:.6}; FIRE minimum after {} iterations \
                 (mean |F| = {:.2e}, max |F| = {:.2e}, E/N = {:.6e})",
                path.display(),
                random.len(),
                random.packing_fraction(),
                random.cell.length(),
                m.iterations,
                m.mean_force,
                m.max_force,
                m.evaluation.energy / random.len() as f64,
            );
            Some(Workload { potential, random, minimum, fire_iterations: m.iterations })
        })
        .as_ref()
}

fn skip(name: &str) {
    println!("{name}: skipped (no peers' config at {})", config_path().display());
}

/// Whether to print the one-shot figures: only when benchmarking (`cargo bench`), not under
/// `cargo test --benches` (criterion's test mode) nor `--profile-time` (e.g. for `perf record`).
fn one_shots_wanted() -> bool {
    let has = |flag: &str| std::env::args().any(|a| a == flag);
    has("--bench") && !has("--test") && !has("--profile-time")
}

fn median(mut xs: Vec<f64>) -> f64 {
    xs.sort_by(|a, b| a.partial_cmp(b).unwrap());
    xs[xs.len() / 2]
}

fn force_evaluation(c: &mut Criterion) {
    let Some(w) = workload() else { return skip("force_evaluation") };
    let mut group = c.benchmark_group("force_evaluation");
    group
        .sample_size(30)
        .warm_up_time(Duration::from_millis(500))
        .measurement_time(Duration::from_secs(2))
        .throughput(Throughput::Elements(1));
    for (name, cfg) in [("n1156_random", &w.random), ("n1156_minimized", &w.minimum)] {
        let mut field = Interaction::new(w.potential);
        let mut forces = vec![[0.0; 2]; cfg.len()];
        field.evaluate(cfg, &mut forces); // builds the neighbour list
        let builds = field.neighbours.builds();
        group.bench_function(name, |b| {
            b.iter(|| black_box(field.evaluate(black_box(cfg), &mut forces)))
        });
        assert_eq!(field.neighbours.builds(), builds, "the timed evaluations rebuilt the list");
        println!(
            "force_evaluation/{name}: {} listed pairs ({:.2} per particle), skin {DEFAULT_SKIN}",
            field.neighbours.len(),
            field.neighbours.len() as f64 / cfg.len() as f64
        );
    }
    // the pair kernel alone, per instruction set (all give bitwise the same forces)
    let mut field = Interaction::new(w.potential);
    let mut forces = vec![[0.0; 2]; w.minimum.len()];
    field.evaluate(&w.minimum, &mut forces);
    for isa in [Isa::Portable, Isa::Avx2, Isa::Avx512] {
        if isa.available() != isa {
            continue;
        }
        group.bench_function(format!("n1156_minimized_pair_kernel_{isa:?}").to_lowercase(), |b| {
            b.iter(|| black_box(field.accumulate_harmonic_on(isa, black_box(&w.minimum), &mut forces)))
        });
    }
    group.finish();
}

/// "1.42× faster" / "5.30× slower": jamrheo against a peer, from the two times.
fn versus(peer: f64, ours: f64) -> String {
    if ours <= peer {
        format!("{:.2}× faster", peer / ours)
    } else {
        format!("{:.2}× slower", ours / peer)
    }
}

/// One-shot FIRE figures outside criterion's timing: median of 3 whole minimisations with the
/// paper's parameters, then one with the peers' time step.
fn fire_one_shot(w: &Workload, fire: &mut Fire) {
    let params = FireParameters::default();
    let mut walls = Vec::new();
    let mut iterations = 0;
    let mut builds = 0;
    for _ in 0..3 {
        let mut cfg = w.random.clone();
        let mut field = Interaction::new(w.potential);
        let t0 = Instant::now();
        let m = fire.minimize(&mut field, &mut cfg, &params).expect("FIRE converges");
        walls.push(t0.elapsed().as_secs_f64());
        iterations = m.iterations;
        builds = field.neighbours.builds();
    }
    assert_eq!(iterations, w.fire_iterations, "FIRE is deterministic");
    let wall = median(walls.clone());
    let us = wall / iterations as f64 * 1e6;
    println!(
        "fire/n1156_from_shared_start (FireParameters::default()): {iterations} iterations, \
         {builds} neighbour builds, wall {wall:.4} s (median of {:.4} / {:.4} / {:.4} s), \
         {us:.2} µs/iteration",
        walls[0], walls[1], walls[2]
    );
    println!(
        "  vs LAMMPS (max|F_i| < 1e-14: 6674 iterations, {LAMMPS_FIRE_US_PER_ITERATION} µs/iteration, \
         {LAMMPS_FIRE_TOTAL_S} s): per iteration {}, total {}",
        versus(LAMMPS_FIRE_US_PER_ITERATION, us),
        versus(LAMMPS_FIRE_TOTAL_S, wall)
    );
    let jax_us = JAXMD_FIRE_MEAN_TOTAL_S / JAXMD_FIRE_MEAN_ITERATIONS * 1e6;
    println!(
        "  vs jax-md (mean|F| < 1e-14: {JAXMD_FIRE_MEAN_ITERATIONS} iterations, {jax_us:.0} µs/iteration, \
         {JAXMD_FIRE_MEAN_TOTAL_S} s): per iteration {}, total {}",
        versus(jax_us, us),
        versus(JAXMD_FIRE_MEAN_TOTAL_S, wall)
    );

    // The peers run FIRE with a time step 8× the paper's (jax-md's fire_descent, and LAMMPS'
    // timestep 0.1 / tmax 4: dt_start 0.1, dt_max 0.4; jax-md grows Δt at every positive step
    // after n_min). The same minimiser with that step, once, so that totals compare like for like.
    let peer_params = FireParameters {
        dt_start: 0.1,
        dt_max: 0.4,
        dt_growth: DtGrowth::EveryStep,
        max_iterations: 1_000_000,
        ..FireParameters::default()
    };
    let mut cfg = w.random.clone();
    let mut field = Interaction::new(w.potential);
    let t0 = Instant::now();
    match fire.minimize(&mut field, &mut cfg, &peer_params) {
        Ok(m) => {
            let wall = t0.elapsed().as_secs_f64();
            println!(
                "  with the peers' step (dt_start 0.1, dt_max 0.4, EveryStep; not the paper's), once: \
                 {} iterations, {wall:.4} s, {:.2} µs/iteration, mean |F| {:.2e}, max |F| {:.2e}; \
                 total vs LAMMPS {}, vs jax-md {}",
                m.iterations,
                wall / m.iterations as f64 * 1e6,
                m.mean_force,
                m.max_force,
                versus(LAMMPS_FIRE_TOTAL_S, wall),
                versus(JAXMD_FIRE_MEAN_TOTAL_S, wall)
            );
        }
        Err(e) => println!("  with the peers' step (dt_start 0.1, dt_max 0.4): {e}"),
    }
}

fn fire(c: &mut Criterion) {
    let Some(w) = workload() else { return skip("fire") };
    let params = FireParameters::default();
    let mut fire = Fire::new();
    let mut one_shot_done = false;
    let mut group = c.benchmark_group("fire");
    group
        .sample_size(10)
        .sampling_mode(SamplingMode::Flat)
        .warm_up_time(Duration::from_millis(500))
        .measurement_time(Duration::from_secs(16));
    group.bench_function("n1156_from_shared_start", |b| {
        // only when this benchmark is selected: criterion calls the closure only then
        if !std::mem::replace(&mut one_shot_done, true) && one_shots_wanted() {
            fire_one_shot(w, &mut fire);
        }
        b.iter_batched(
            || (w.random.clone(), Interaction::new(w.potential)),
            |(mut cfg, mut field)| {
                let m = fire.minimize(&mut field, &mut cfg, &params).expect("FIRE converges");
                black_box((m, cfg))
            },
            BatchSize::PerIteration,
        )
    });
    group.finish();
}

/// `steps` overdamped steps from `cfg` at `t = 0` (forces already evaluated by `od`).
fn run_overdamped(
    od: &mut Overdamped,
    field: &mut Interaction,
    cfg: &mut Configuration,
    steps: usize,
) {
    let history = LinearShear { rate: SHEAR_RATE };
    for i in 0..steps {
        od.step(field, cfg, &history, i as f64 * DT, DT);
    }
}

fn prepared_overdamped(w: &Workload) -> (Overdamped, Interaction, Configuration) {
    let cfg = w.minimum.clone();
    let mut field = Interaction::new(w.potential);
    let mut od = Overdamped::new();
    od.evaluate(&mut field, &cfg);
    (od, field, cfg)
}

/// One-shot overdamped figures outside criterion's timing: median of 3 runs of 1000 steps,
/// and one run as long as the peers' benchmark B (1e5 steps, strain 0.1).
fn overdamped_one_shot(w: &Workload) {
    let mut walls = Vec::new();
    let mut builds = 0;
    for _ in 0..3 {
        let (mut od, mut field, mut cfg) = prepared_overdamped(w);
        let b0 = field.neighbours.builds();
        let t0 = Instant::now();
        run_overdamped(&mut od, &mut field, &mut cfg, OVERDAMPED_STEPS);
        walls.push(t0.elapsed().as_secs_f64());
        builds = field.neighbours.builds() - b0;
    }
    let us = median(walls) / OVERDAMPED_STEPS as f64 * 1e6;
    println!(
        "overdamped/n1156_shear_1e-4: {OVERDAMPED_STEPS} steps (strain {:.0e}), {builds} neighbour \
         rebuilds, {us:.2} µs/step (median of 3); vs LAMMPS {LAMMPS_OVERDAMPED_US_PER_STEP} µs/step \
         {}, vs jax-md {JAXMD_OVERDAMPED_US_PER_STEP} µs/step {}",
        SHEAR_RATE * DT * OVERDAMPED_STEPS as f64,
        versus(LAMMPS_OVERDAMPED_US_PER_STEP, us),
        versus(JAXMD_OVERDAMPED_US_PER_STEP, us)
    );
    let (mut od, mut field, mut cfg) = prepared_overdamped(w);
    let b0 = field.neighbours.builds();
    let t0 = Instant::now();
    run_overdamped(&mut od, &mut field, &mut cfg, OVERDAMPED_PEER_STEPS);
    let wall = t0.elapsed().as_secs_f64();
    let us = wall / OVERDAMPED_PEER_STEPS as f64 * 1e6;
    let (mean_force, _) = force_norms(od.forces());
    println!(
        "  as the peers' benchmark B, {OVERDAMPED_PEER_STEPS} steps (strain {:.0e}) once: {wall:.3} s, \
         {us:.2} µs/step, {} neighbour rebuilds, final mean |F| {mean_force:.3e}; vs LAMMPS {}, \
         vs jax-md {}",
        SHEAR_RATE * DT * OVERDAMPED_PEER_STEPS as f64,
        field.neighbours.builds() - b0,
        versus(LAMMPS_OVERDAMPED_US_PER_STEP, us),
        versus(JAXMD_OVERDAMPED_US_PER_STEP, us)
    );
}

fn overdamped(c: &mut Criterion) {
    let Some(w) = workload() else { return skip("overdamped") };
    let mut one_shot_done = false;
    let mut group = c.benchmark_group("overdamped");
    group
        .sample_size(20)
        .sampling_mode(SamplingMode::Flat)
        .warm_up_time(Duration::from_millis(500))
        .measurement_time(Duration::from_secs(3))
        .throughput(Throughput::Elements(OVERDAMPED_STEPS as u64));
    group.bench_function("n1156_shear_1e-4", |b| {
        if !std::mem::replace(&mut one_shot_done, true) && one_shots_wanted() {
            overdamped_one_shot(w);
        }
        b.iter_batched(
            || prepared_overdamped(w),
            |(mut od, mut field, mut cfg)| {
                run_overdamped(&mut od, &mut field, &mut cfg, OVERDAMPED_STEPS);
                black_box(cfg)
            },
            BatchSize::PerIteration,
        )
    });
    group.finish();
}

fn neighbour_rebuild(c: &mut Criterion) {
    let Some(w) = workload() else { return skip("neighbour_rebuild") };
    let cfg = &w.minimum;
    let mut list = NeighbourList::new(DEFAULT_SKIN);
    list.build(cfg); // scratch buffers allocated once
    let mut group = c.benchmark_group("neighbour_rebuild");
    group
        .sample_size(30)
        .warm_up_time(Duration::from_millis(500))
        .measurement_time(Duration::from_secs(2))
        .throughput(Throughput::Elements(1));
    group.bench_function("n1156", |b| {
        b.iter(|| {
            list.build(black_box(cfg));
            black_box(list.len())
        })
    });
    group.finish();
}

criterion_group!(benches, force_evaluation, fire, overdamped, neighbour_rebuild);
criterion_main!(benches);
