//! A short, deterministic kernel workload for instruction counting (callgrind) and `perf`:
//! 3000 FIRE iterations from the benchmark start (`benches/support/start.rs`, or
//! `$JAMRHEO_BENCH_START`), then 2000 overdamped steps under shear 1e-4 at dt = 0.01.
//!
//! ```sh
//! cargo build --release --example kernel_profile
//! valgrind --tool=callgrind target/release/examples/kernel_profile
//! ```
use jamrheo::kernel::interaction::force_norms;
use jamrheo::kernel::overdamped::{LinearShear, Overdamped};
use jamrheo::kernel::{Fire, FireParameters, Interaction};

#[path = "../benches/support/start.rs"]
mod start;

fn main() {
    let fire_iterations: u64 = std::env::args().nth(1).map(|s| s.parse().unwrap()).unwrap_or(3000);
    let steps: usize = std::env::args().nth(2).map(|s| s.parse().unwrap()).unwrap_or(2000);
    let (packing, _) = start::start().expect("the benchmark start");
    let mut cfg = packing.configuration;
    let mut field = Interaction::new(packing.potential);
    let params = FireParameters { max_iterations: fire_iterations, ..FireParameters::default() };
    let t0 = std::time::Instant::now();
    let r = Fire::new().minimize(&mut field, &mut cfg, &params);
    let t_fire = t0.elapsed().as_secs_f64();
    let z = field.observables(&cfg).z;
    let mut od = Overdamped::new();
    od.evaluate(&mut field, &cfg);
    let history = LinearShear { rate: 1e-4 };
    let t0 = std::time::Instant::now();
    let mut ev = None;
    for i in 0..steps {
        ev = Some(od.step(&mut field, &mut cfg, &history, i as f64 * 0.01, 0.01));
    }
    let t_od = t0.elapsed().as_secs_f64();
    let (mean, max) = force_norms(od.forces());
    println!(
        "fire: {:?}\nfire {:.2} µs/iteration; overdamped {:.2} µs/step; builds {}; listed pairs {}; z at the minimum {:.3}\nfinal: {:?} mean|F| {:e} max|F| {:e} x0 {:?}",
        r.map(|m| m.iterations).map_err(|e| e.to_string()),
        t_fire / fire_iterations as f64 * 1e6,
        t_od / steps.max(1) as f64 * 1e6,
        field.neighbours.builds(),
        field.neighbours.len(),
        z,
        ev,
        mean,
        max,
        cfg.positions[0]
    );
}
