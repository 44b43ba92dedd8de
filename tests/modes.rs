//! The vibrational analysis checked against the energy and against the protocols:
//! Hessian = finite-difference Jacobian of the kernel's forces, Ξ and ∂²U/∂γ²
//! = finite differences under affine shear, the eigendecomposition recomposes to H with exactly
//! two zero modes at a minimum, and linear response from the modes equals the quasi-static and
//! step-strain protocols.

#![allow(clippy::needless_range_loop)] // index loops over parallel curves read clearer here

mod common;

use common::packings::{jammed, overlapping};
use jamrheo::kernel::hessian::{shear_curvature, HarmonicExpansion, Rattlers};
use jamrheo::kernel::{Configuration, ContactNetwork, ForceField, Interaction, SoftSpherePotential};
use jamrheo::numerics::fourier;
use jamrheo::protocol::aqs::{quasi_static_shear, AqsParameters};
use jamrheo::protocol::modes::{ModeParameters, Propagator, StepData, VibrationalAnalysis};
use jamrheo::protocol::step::{step_strain, StepParameters};

fn forces(pot: SoftSpherePotential, c: &Configuration) -> (Vec<[f64; 2]>, f64) {
    let mut f = vec![[0.0; 2]; c.len()];
    let ev = Interaction::new(pot).evaluate(c, &mut f);
    (f, ev.shear_stress)
}

fn displaced(c: &Configuration, j: usize, a: usize, h: f64) -> Configuration {
    let mut p = c.clone();
    p.positions[j][a] += h;
    p.wrap_positions();
    p
}

/// `max |H − J|` with `J = −∂F/∂r` by central differences, over all degrees of freedom.
fn jacobian_mismatch(pot: SoftSpherePotential, c: &Configuration, e: &HarmonicExpansion) -> f64 {
    assert_eq!(e.dim, 2 * c.len());
    let h = 1e-7;
    let mut worst: f64 = 0.0;
    for j in 0..c.len() {
        for a in 0..2 {
            let (fp, _) = forces(pot, &displaced(c, j, a, h));
            let (fm, _) = forces(pot, &displaced(c, j, a, -h));
            for k in 0..c.len() {
                for b in 0..2 {
                    let fd = -(fp[k][b] - fm[k][b]) / (2.0 * h);
                    worst = worst.max((fd - e.get(2 * k + b, 2 * j + a)).abs());
                }
            }
        }
    }
    worst
}

#[test]
fn hessian_equals_the_finite_difference_jacobian_of_the_forces() {
    let pot = SoftSpherePotential::default();
    // a jammed packing of N = 32, every particle kept
    let c = jammed(32, 1);
    let e = HarmonicExpansion::new(&c, pot, Rattlers::Keep);
    let scale = e.hessian.iter().fold(0.0f64, |m, v| m.max(v.abs()));
    let err = jacobian_mismatch(pot, &c, &e);
    assert!(err < 1e-6 * scale, "jammed N = 32: max |H − J| = {err:e} (max |H| = {scale})");
    // far from force balance, strained box, Hertzian: the tension term t/r matters here
    for (pot, gamma) in [(pot, 0.3), (SoftSpherePotential { alpha: 2.5, epsilon: 1.0 }, -0.7)] {
        let c = overlapping(32, gamma, 7);
        let e = HarmonicExpansion::new(&c, pot, Rattlers::Keep);
        let err = jacobian_mismatch(pot, &c, &e);
        assert!(err < 1e-6, "overlapping, alpha {}: max |H − J| = {err:e}", pot.alpha);
    }
    // rattlers removed = the Hessian of the packing with its rattlers deleted
    let c = jammed(32, 3);
    let contacts = Interaction::new(pot).contacts(&c);
    let net = ContactNetwork::new(c.len(), &contacts);
    let removed = HarmonicExpansion::new(&c, pot, Rattlers::Remove);
    assert_eq!(removed.n_included(), net.n_backbone());
    let keep: Vec<usize> = (0..c.len()).filter(|&j| !net.rattler[j]).collect();
    let backbone = Configuration::new(
        keep.iter().map(|&j| c.positions[j]).collect(),
        keep.iter().map(|&j| c.diameters[j]).collect(),
        c.cell,
    );
    let err = jacobian_mismatch(pot, &backbone, &removed);
    assert!(err < 1e-6 * scale, "rattlers removed: max |H − J| = {err:e}");
}

#[test]
fn affine_force_field_is_the_mixed_derivative_of_the_energy() {
    for (pot, gamma, seed) in [
        (SoftSpherePotential::default(), 0.0, 11),
        (SoftSpherePotential::default(), 0.3, 12),
        (SoftSpherePotential { alpha: 2.5, epsilon: 1.0 }, 1.7, 13),
    ] {
        let c = overlapping(48, gamma, seed);
        let e = HarmonicExpansion::new(&c, pot, Rattlers::Keep);
        let l2 = c.cell.area();
        let h = 1e-7;
        // (1) Ξ_j = −∂/∂γ [A(γ)ᵀ F_j]: forces under affine shear, pulled back to s
        let shear = |dg: f64| {
            let mut p = c.clone();
            p.shear_affinely(dg);
            forces(pot, &p).0
        };
        let (fp, fm) = (shear(h), shear(-h));
        let scale = e.affine_force.iter().fold(0.0f64, |m, v| m.max(v.abs()));
        for j in 0..c.len() {
            let pulled = |f: [f64; 2], dg: f64| [f[0], f[1] + dg * f[0]];
            let (p, m) = (pulled(fp[j], h), pulled(fm[j], -h));
            for a in 0..2 {
                let fd = -(p[a] - m[a]) / (2.0 * h);
                let xi = e.affine_force[2 * j + a];
                assert!((fd - xi).abs() < 1e-6 * (1.0 + scale), "shear FD, particle {j}: {fd} vs {xi}");
            }
        }
        // (2) Ξ_j = L² ∂σ/∂r_j (the paper's definition of the affine force field)
        for j in (0..c.len()).step_by(3) {
            for a in 0..2 {
                let fd =
                    l2 * (forces(pot, &displaced(&c, j, a, h)).1 - forces(pot, &displaced(&c, j, a, -h)).1) / (2.0 * h);
                let xi = e.affine_force[2 * j + a];
                assert!((fd - xi).abs() < 1e-6 * (1.0 + scale), "stress gradient, {j}: {fd} vs {xi}");
            }
        }
        // (3) the force-balance term t (n_y, n_x) is really there: Ξ differs from eqn B4's form
        let (f0, _) = forces(pot, &c);
        let b4_differs = f0.iter().any(|f| f[0].abs() > 1e-3);
        assert!(b4_differs, "test state must be far from force balance");
    }
}

#[test]
fn born_term_is_the_second_strain_derivative_of_the_energy() {
    for (pot, gamma, seed) in [
        (SoftSpherePotential::default(), 0.0, 21),
        (SoftSpherePotential::default(), -0.4, 22),
        (SoftSpherePotential { alpha: 2.5, epsilon: 1.0 }, 0.3, 23),
    ] {
        let c = overlapping(64, gamma, seed);
        let h = 1e-6;
        let sigma = |dg: f64| {
            let mut p = c.clone();
            p.shear_affinely(dg);
            forces(pot, &p).1
        };
        let fd = c.cell.area() * (sigma(h) - sigma(-h)) / (2.0 * h);
        let born = shear_curvature(&c, pot);
        let e = HarmonicExpansion::new(&c, pot, Rattlers::Keep);
        assert!((fd - born).abs() < 1e-6 * born.abs(), "alpha {}: fd {fd} vs {born}", pot.alpha);
        assert_eq!(e.born, e.born_all_contacts);
        assert!((e.born - born).abs() < 1e-12 * born.abs());
    }
}

#[test]
fn eigendecomposition_recomposes_and_a_minimum_has_exactly_two_zero_modes() {
    let c = jammed(64, 5);
    let expansion = HarmonicExpansion::new(&c, ModeParameters::default().potential, ModeParameters::default().rattlers);
    let hessian = expansion.clone();
    let a = VibrationalAnalysis::from_expansion(expansion, ModeParameters::default()).unwrap();
    assert!(a.expansion.hessian.is_empty(), "the analysis consumed the dense Hessian");
    let d = a.expansion.dim;
    let hmax = hessian.hessian.iter().fold(0.0f64, |m, v| m.max(v.abs()));
    let mut worst_h: f64 = 0.0;
    let mut worst_o: f64 = 0.0;
    for i in 0..d {
        for j in 0..d {
            let mut h = 0.0;
            let mut o = 0.0;
            for k in 0..d {
                h += a.mode(k)[i] * a.eigenvalues[k] * a.mode(k)[j];
                o += a.mode(i)[k] * a.mode(j)[k];
            }
            worst_h = worst_h.max((h - hessian.get(i, j)).abs());
            worst_o = worst_o.max((o - if i == j { 1.0 } else { 0.0 }).abs());
        }
    }
    assert!(worst_h < 1e-12 * hmax, "U S Uᵀ − H: {worst_h:e}");
    assert!(worst_o < 1e-12, "Uᵀ U − I: {worst_o:e}");
    assert!(a.eigenvalues.windows(2).all(|w| w[0] <= w[1]));
    let near_zero: Vec<f64> = a.eigenvalues.iter().copied().filter(|l| l.abs() < 1e-10).collect();
    assert_eq!(near_zero.len(), 2, "zero modes {near_zero:?}");
    assert_eq!(a.n_zero_modes(), 2);
    assert!(a.eigenvalues.iter().all(|&l| l > -1e-10), "lowest {}", a.eigenvalues[0]);
    assert_eq!(a.translation_modes, [0, 1]);
    assert!(a.translation_weight.iter().all(|w| (w - 1.0).abs() < 1e-10), "{:?}", a.translation_weight);
    assert!(a.lowest_nonzero() > 1e-6);
    // spectra are normalised: ∫ρ dλ = ∫D dΩ = (active modes)/(dN' − d) = 1
    let s = a.spectra();
    for b in [&s.eigenvalue_density, &s.density_of_states] {
        let integral: f64 = b.values.iter().enumerate().map(|(i, v)| v * (b.edges[i + 1] - b.edges[i])).sum();
        assert!((integral - 1.0).abs() < 1e-12, "normalisation {integral}");
    }
}

#[test]
fn modes_g_qs_equals_the_quasi_static_protocol() {
    let pot = SoftSpherePotential::default();
    for seed in [2, 4] {
        let c = jammed(96, seed);
        let a = VibrationalAnalysis::new(&c, ModeParameters::default()).unwrap();
        let params =
            AqsParameters { gamma_max: 1e-8, points_per_decade: 1, potential: pot, ..AqsParameters::default() };
        let aqs = quasi_static_shear(params, c.clone()).unwrap();
        let last = aqs.points.last().unwrap();
        assert!((last.strain - 1e-8).abs() < 1e-20);
        let (modes, protocol) = (a.quasi_static_modulus(), last.modulus);
        let rel = (modes - protocol).abs() / protocol.abs();
        eprintln!("seed {seed}: G_qs modes {modes:.8e}, AQS(1e-8) {protocol:.8e}, rel {rel:.2e}");
        assert!(rel < 1e-3, "G_qs: modes {modes} vs AQS {protocol} (rel {rel:e})");
        // G*(ω → 0) = G_qs, G*(ω → ∞) = the backbone Born modulus
        let (g0, l0) = a.complex_modulus(0.0);
        assert!((g0 - modes).abs() < 1e-14 && l0 == 0.0);
        let (ginf, _) = a.complex_modulus(1e9);
        assert!((ginf - a.affine_modulus()).abs() < 1e-6 * a.affine_modulus());
    }
}

#[test]
fn step_strain_agrees_with_the_harmonic_modes() {
    let c = jammed(96, 2);
    let gamma = 1e-7;
    let step = step_strain(StepParameters::new(gamma), c).unwrap();
    assert!(step.converged);
    let data = StepData::from(&step);
    let a = VibrationalAnalysis::new(&data.relaxed, ModeParameters::default()).unwrap();
    // G(0) of the step = G_aff
    let g0 = step.samples[0].modulus;
    let g_aff = a.affine_modulus();
    let rel = (g0 - g_aff).abs() / g_aff;
    eprintln!("G(0) {g0:.8e}, G_aff {g_aff:.8e} (all contacts {:.8e}), rel {rel:.2e}", a.affine_modulus_all_contacts());
    assert!(rel < 1e-4, "G(0) {g0} vs G_aff {g_aff}");
    // G(∞) of the step = G_qs of the modes
    let g_end = step.terminal().modulus;
    let g_qs = a.quasi_static_modulus();
    assert!((g_end - g_qs).abs() < 1e-3 * g_qs, "G(∞) {g_end} vs G_qs {g_qs}");
    // harmonic ΔG(t) = simulated ΔG(t) within 2 % wherever ΔG(t) > 1e-3 ΔG(0)
    let s = a.step_analysis(&data).unwrap();
    let dg0 = s.dg_simulated[0];
    let euler = s.dg_harmonic_euler.as_ref().unwrap();
    let (mut worst_c, mut worst_e, mut checked) = (0.0f64, 0.0f64, 0);
    for i in 0..s.time.len() {
        if s.dg_simulated[i] > 1e-3 * dg0 {
            checked += 1;
            let sim = s.dg_simulated[i];
            worst_c = worst_c.max((s.dg_harmonic[i] - sim).abs() / sim);
            worst_e = worst_e.max((euler[i] - sim).abs() / sim);
        }
    }
    eprintln!("ΔG: {checked} points, worst rel. deviation continuous {worst_c:.3e}, Euler {worst_e:.3e}");
    assert!(checked > 20);
    assert!(worst_e < 0.02, "harmonic (Euler propagator) ΔG off by {worst_e}");
    assert!(worst_c < 0.02, "harmonic (continuous, eqn B6) ΔG off by {worst_c}");
    // ΔE(t) likewise (B7) while ΔE(t) > 0.1 ΔE(0): at γ = 1e-7, ΔE ~ 1e-16 per particle is a
    // difference of energies ~1e-3 per particle, so the simulated curve carries a rounding noise
    // of ~1e-18 (visible below 0.1 ΔE(0)); and G(t) from the modes alone equals G_qs + ΔG(t)
    let de0 = s.de_simulated[0];
    let de_e = s.de_harmonic_euler.as_ref().unwrap();
    for i in 0..s.time.len() {
        if std::env::var_os("MODES_DEBUG").is_some() {
            eprintln!(
                "t {:.3e} dG sim {:.6e} harm {:.6e} euler {:.6e} | dE sim {:.6e} harm {:.6e} euler {:.6e}",
                s.time[i], s.dg_simulated[i], s.dg_harmonic[i], euler[i], s.de_simulated[i], s.de_harmonic[i], de_e[i]
            );
        }
        if s.de_simulated[i] > 0.1 * de0 {
            let sim = s.de_simulated[i];
            assert!((de_e[i] - sim).abs() < 0.02 * sim, "ΔE at t = {}: {} vs {sim}", s.time[i], de_e[i]);
        }
        let gm = a.relaxation_modulus(s.time[i], Propagator::Euler { dt: step.parameters.dt });
        assert!((gm - (g_qs + euler[i])).abs() < 2e-2 * (g_aff - g_qs), "G(t) from modes");
    }
    // G*(ω) of the modes = the Fourier transform of the simulated G(t) (eqn 7)
    let dg: Vec<f64> = s.dg_simulated.clone();
    for &w in &[1e-3, 1e-2, 1e-1] {
        let (gp, gpp) = fourier::complex_modulus(g_end, &s.time, &dg, w);
        let (mp, mpp) = a.complex_modulus(w);
        eprintln!("ω {w:e}: G' modes {mp:.6e} FT {gp:.6e}; G'' modes {mpp:.6e} FT {gpp:.6e}");
        assert!((gp - mp).abs() < 2e-2 * (g_aff - g_qs), "G'({w})");
        assert!((gpp - mpp).abs() < 2e-2 * mpp.abs().max(1e-3 * g_aff), "G''({w})");
    }
}
