//! The checks behind docs/oscillatory.md: steps-per-cycle convergence of `G'`, `G''`, the
//! comparison with `G*_FT` of the step-strain protocol and with `G_qs`, on one N = 64 packing.
//!
//! `[GAMMA0=γ0] [STEP_HALF=1] cargo run --profile test --example oscillatory_convergence -- [fast|prepare] [omega …]`
//! (`fast`: random start at φ = 0.88 + shear-stabilised FIRE; `prepare`: the training protocol).

use jamrheo::kernel::{Fire, FireParameters, Interaction, Mixture};
use jamrheo::numerics::fourier::complex_modulus;
use jamrheo::protocol::oscillatory::{oscillatory_shear, OscillatoryParameters};
use jamrheo::protocol::prepare::{prepare, PrepareParameters};
use jamrheo::protocol::step::{step_strain, StepParameters};
use std::time::Instant;

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let mode = args.first().map(String::as_str).unwrap_or("fast");
    let omegas: Vec<f64> = args.iter().skip(1).map(|a| a.parse().unwrap()).collect();
    let omegas = if omegas.is_empty() { vec![1e-2, 3e-2, 1e-1] } else { omegas };
    let t = Instant::now();
    let packing = if mode == "prepare" {
        let s = prepare(PrepareParameters::paper(64, 1, vec![1e-2])).unwrap();
        s.packings[0].configuration.clone()
    } else {
        let mut c = jamrheo::random::random_configuration(64, &Mixture::default(), 0.88, 1);
        let mut inter = Interaction::new(Default::default());
        Fire::new().minimize(&mut inter, &mut c, &FireParameters::shear_stabilized()).unwrap();
        c
    };
    let o = Interaction::new(Default::default()).observables(&packing);
    println!(
        "packing ({mode}) in {:.1?}: phi {:.5} z {:.3} p {:.3e} sigma {:.1e}",
        t.elapsed(),
        o.phi,
        o.z,
        o.pressure,
        o.shear_stress
    );

    let gamma = 1e-7; // the step strain (linear response)
    let gamma0: f64 = std::env::var("GAMMA0").ok().map(|g| g.parse().unwrap()).unwrap_or(gamma);
    let t = Instant::now();
    let step = step_strain(StepParameters::new(gamma), packing.clone()).unwrap();
    let g_inf = step.terminal().modulus;
    let (tt, dg): (Vec<f64>, Vec<f64>) = step.delta(jamrheo::protocol::step::Observable::Modulus).into_iter().unzip();
    println!(
        "step: G(0) {:.5e} G(inf) {:.6e} steps {} converged {} in {:.1?}",
        step.samples[0].modulus,
        g_inf,
        step.steps,
        step.converged,
        t.elapsed()
    );
    // STEP_HALF=1: also the FT of the step response at Δt/2 (its O(Δt) error on G'')
    let step_half = std::env::var("STEP_HALF").is_ok().then(|| {
        let mut half = StepParameters::new(gamma);
        half.dt *= 0.5;
        half.t_max = 2.0 * step.steps as f64 * step.parameters.dt;
        let s = step_strain(half, packing.clone()).unwrap();
        println!("step dt/2: converged {} final mean |F| {:.2e}", s.converged, s.terminal().mean_force);
        s
    });
    for &w in &omegas {
        let (g1, g2) = complex_modulus(g_inf, &tt, &dg, w);
        if let Some(sh) = &step_half {
            let (th, dgh): (Vec<f64>, Vec<f64>) =
                sh.delta(jamrheo::protocol::step::Observable::Modulus).into_iter().unzip();
            let (h1, h2) = complex_modulus(sh.terminal().modulus, &th, &dgh, w);
            println!("  omega {w:e}: FT at step dt/2 vs dt: {:+.2e} {:+.2e}", h1 / g1 - 1.0, h2 / g2 - 1.0);
        }
        let mut results = Vec::new();
        for factor in [1u64, 2] {
            let mut p = OscillatoryParameters::new(gamma0, w);
            p.quasi_static_reference = factor == 1;
            p.steps_per_cycle *= factor;
            let t = Instant::now();
            let r = oscillatory_shear(p.clone(), packing.clone()).unwrap();
            println!(
                "  omega {w:e} M {} dt {:.4}: G' {:.6e} G'' {:.6e} (spread {:.1e} {:.1e}) cycles {} stationary {} class {:?} I3/I1 {:.1e} Gqs {:?} in {:.1?}",
                p.steps_per_cycle, r.dt, r.storage_modulus, r.loss_modulus, r.storage_modulus_spread,
                r.loss_modulus_spread, r.cycles, r.stationary, r.reversibility.class,
                r.third_harmonic_ratio, r.quasi_static_modulus, t.elapsed()
            );
            results.push(r);
        }
        let (a, b) = (&results[0], &results[1]);
        println!(
            "  omega {w:e}: FT G' {g1:.6e} G'' {g2:.6e} | osc/FT − 1: {:+.2e} {:+.2e} | M vs 2M: {:+.2e} {:+.2e} | G'/G_qs − 1: {:+.2e}",
            a.storage_modulus / g1 - 1.0,
            a.loss_modulus / g2 - 1.0,
            b.storage_modulus / a.storage_modulus - 1.0,
            b.loss_modulus / a.loss_modulus - 1.0,
            a.storage_modulus / a.quasi_static_modulus.unwrap() - 1.0
        );
    }
}
