//! O(N) check: the cost per particle-step of the force evaluation and of
//! an overdamped step from N = 256 to N = 65 536, on random 50:50 bidisperse packings at
//! φ = 0.86 (`jamrheo::random::random_configuration`, seed 1), each relaxed by FIRE
//! (`FireParameters::default()` to mean |F| < 1e-10, at most 60 000 iterations: a jammed state
//! as relaxed at every N, so the rebuild rate under slow shear is comparable; not
//! converged).
//!
//! Prints one table row per N: listed pairs per particle, ns per particle for one force
//! evaluation (neighbour list built, median of 7 batches), ns per particle-step for
//! overdamped steps (dt = 0.01, shear rate 1e-4, rebuilds included, median of 3 batches of
//! 1000 steps after 500 untimed ones),
//! ns per particle for one neighbour-list build (median of 5), and the ratio of each to its
//! smallest value over all N (flat = within 1.5×). The step column includes the rebuilds, whose
//! number grows with N in a state that still flows (one rearrangement anywhere rebuilds the
//! whole list): the table prints them.
//!
//! Run: `cargo bench --bench scaling` (about a minute on one core; `-- quick` stops at 16 384).
use jamrheo::kernel::overdamped::{LinearShear, Overdamped};
use jamrheo::kernel::{Fire, FireParameters, ForceField, Interaction, Mixture, SoftSpherePotential};
use jamrheo::random::random_configuration;
use std::hint::black_box;
use std::time::Instant;

fn median(mut xs: Vec<f64>) -> f64 {
    xs.sort_by(|a, b| a.partial_cmp(b).unwrap());
    xs[xs.len() / 2]
}

fn main() {
    // `cargo test --benches` runs bench binaries with `--test`-like flags: do nothing there
    if !std::env::args().any(|a| a == "--bench") {
        return;
    }
    let quick = std::env::args().any(|a| a == "quick");
    let sizes: &[usize] = if quick { &[256, 1024, 4096, 16384] } else { &[256, 1024, 4096, 16384, 65536] };
    let potential = SoftSpherePotential::default();
    let mut rows = Vec::new();
    println!("scaling: N, pairs/N, FIRE iterations, force ns/particle, overdamped ns/particle-step, rebuilds");
    for &n in sizes {
        let mut cfg = random_configuration(n, &Mixture::default(), 0.86, 1);
        let mut field = Interaction::new(potential);
        let cap = 60_000;
        let params = FireParameters { max_iterations: cap, mean_force_tolerance: 1e-10, ..FireParameters::default() };
        let fire_iterations = match Fire::new().minimize(&mut field, &mut cfg, &params) {
            Ok(m) => m.iterations,
            Err(_) => cap,
        };
        // force evaluation: batches sized to about 50 ms
        let mut forces = vec![[0.0; 2]; n];
        field.evaluate(&cfg, &mut forces);
        let reps = (2_000_000 / n).max(3);
        let mut per = Vec::new();
        for _ in 0..7 {
            let t0 = Instant::now();
            for _ in 0..reps {
                black_box(field.evaluate(black_box(&cfg), &mut forces));
            }
            per.push(t0.elapsed().as_secs_f64() / (reps * n) as f64 * 1e9);
        }
        let force_ns = median(per);
        // overdamped steps under shear (rebuilds included)
        // the same physical time at every N (1000 steps a batch), after 500 untimed steps that
        // let a transient die out
        let steps = 1000;
        let history = LinearShear { rate: 1e-4 };
        let mut od = Overdamped::new();
        od.evaluate(&mut field, &cfg);
        let mut t = 0.0;
        for _ in 0..500 {
            od.step(&mut field, &mut cfg, &history, t, 0.01);
            t += 0.01;
        }
        let b0 = field.neighbours.builds();
        let mut per = Vec::new();
        for _ in 0..3 {
            let t0 = Instant::now();
            for _ in 0..steps {
                od.step(&mut field, &mut cfg, &history, t, 0.01);
                t += 0.01;
            }
            per.push(t0.elapsed().as_secs_f64() / (steps * n) as f64 * 1e9);
        }
        let step_ns = median(per);
        // one neighbour-list build, per particle
        let build_ns = median(
            (0..5)
                .map(|_| {
                    let t0 = Instant::now();
                    field.neighbours.build(black_box(&cfg));
                    t0.elapsed().as_secs_f64() / n as f64 * 1e9
                })
                .collect(),
        );
        let pairs = field.neighbours.len() as f64 / n as f64;
        let rebuilds = field.neighbours.builds() - b0;
        println!(
            "scaling: N = {n:6}, {pairs:.2} pairs/particle, FIRE {fire_iterations} it, force {force_ns:.2} ns/particle, \
             overdamped {step_ns:.2} ns/particle-step, {rebuilds} rebuilds in {} steps, build {build_ns:.0} ns/particle",
            3 * steps
        );
        rows.push((n, force_ns, step_ns, build_ns, rebuilds));
    }
    let fmin = rows.iter().map(|r| r.1).fold(f64::INFINITY, f64::min);
    let smin = rows.iter().map(|r| r.2).fold(f64::INFINITY, f64::min);
    let bmin = rows.iter().map(|r| r.3).fold(f64::INFINITY, f64::min);
    println!("\n| N | force ns/particle | ratio to min | overdamped ns/particle-step | ratio to min | list build ns/particle | ratio to min | rebuilds per 3000 steps |");
    println!("|---|---|---|---|---|---|---|---|");
    for (n, f, s, b, r) in &rows {
        println!("| {n} | {f:.2} | {:.2} | {s:.2} | {:.2} | {b:.0} | {:.2} | {r} |", f / fmin, s / smin, b / bmin);
    }
    let fmax = rows.iter().map(|r| r.1 / fmin).fold(0.0, f64::max);
    let smax = rows.iter().map(|r| r.2 / smin).fold(0.0, f64::max);
    let bmax = rows.iter().map(|r| r.3 / bmin).fold(0.0, f64::max);
    let flat = |x: f64| if x <= 1.5 { "flat within 1.5×" } else { "NOT flat within 1.5×" };
    println!(
        "scaling: max/min force {fmax:.2}× ({}), list build {bmax:.2}× ({}), overdamped step incl. rebuilds {smax:.2}× ({})",
        flat(fmax),
        flat(bmax),
        flat(smax)
    );
}
