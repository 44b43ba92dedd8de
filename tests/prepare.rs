//! The training protocol (jammed packings by mechanical training): φJ per sample, the
//! packings at φJ + δφ, determinism, and the step-schedule convergence check.
//!
//! Size: N = 64 over 8 seeds (≈ 9 s a sample in release). The scaling laws p ∝ δφ and
//! z − z_iso ∝ δφ^{1/2} need δφ·N² ≫ 10, i.e. N ≥ 256 for δφ ≥ 1e-3, which costs minutes per
//! sample: they are checked in the validation campaign, not here.

use jamrheo::kernel::{Configuration, ContactNetwork, Fire, FireParameters, Interaction, SoftSpherePotential};
use jamrheo::protocol::prepare::{prepare, PrepareParameters, PrepareState, PreparedSample};
use jamrheo::protocol::{run, NoProgress};

const N: usize = 64;
const SEEDS: [u64; 8] = [1, 2, 3, 4, 5, 6, 7, 8];

fn train(seeds: &[u64]) -> Vec<PreparedSample> {
    std::thread::scope(|s| {
        let handles: Vec<_> = seeds
            .chunks(seeds.len().div_ceil(2))
            .map(|chunk| {
                s.spawn(move || {
                    chunk
                        .iter()
                        .map(|&seed| {
                            prepare(PrepareParameters::paper(N, seed, vec![1e-3, -1e-3, 1e-2]))
                                .expect("training converges")
                        })
                        .collect::<Vec<_>>()
                })
            })
            .collect();
        handles.into_iter().flat_map(|h| h.join().unwrap()).collect()
    })
}

/// Quasi-static shear modulus at vanishing strain, `G_qs(γ → 0) = Δσ/Δγ` after one affine step
/// of Δγ = 1e-6 followed by FIRE at fixed strain (the first step of the AQS protocol).
fn quasi_static_modulus(cfg: &Configuration) -> f64 {
    let mut c = cfg.clone();
    let mut inter = Interaction::new(SoftSpherePotential::default());
    let sigma0 = inter.observables(&c).shear_stress;
    c.shear_affinely(1e-6);
    let m = Fire::new().minimize(&mut inter, &mut c, &FireParameters::default()).unwrap();
    (m.evaluation.shear_stress - sigma0) / 1e-6
}

#[test]
fn training_finds_a_jamming_point_per_sample_and_jammed_packings_above_it() {
    let samples = train(&SEEDS);
    let phi_j: Vec<f64> = samples.iter().map(|s| s.phi_j).collect();
    for &p in &phi_j {
        assert!((0.82..0.86).contains(&p), "phi_j = {p}");
    }
    let mut distinct = phi_j.clone();
    distinct.sort_by(f64::total_cmp);
    distinct.dedup();
    assert!(distinct.len() >= 6, "phi_j should differ between seeds: {phi_j:?}");

    let mut inter = Interaction::new(SoftSpherePotential::default());
    for s in &samples {
        // the jamming configuration is just unjammed
        let e_j = inter.observables(&s.jamming_configuration).energy_per_particle;
        assert!(e_j < 1e-16, "E(phi_j) = {e_j}");
        // the path: compression reached 0.9, then decompression down to phi_j
        assert!(s.path.iter().any(|p| (p.phi - 0.9).abs() < 1e-12));
        assert!(s.path.last().unwrap().energy_per_particle < 1e-20, "path ends at the targets");

        let above = &s.packings[0];
        assert_eq!(above.dphi, 1e-3);
        assert!((above.configuration.packing_fraction() - (s.phi_j + 1e-3)).abs() < 1e-12);
        let o = inter.observables(&above.configuration);
        assert!(o.mean_force < 1e-14, "mean |F| {}", o.mean_force);
        assert!(o.pressure > 0.0);
        assert!(o.shear_stress.abs() < 1e-13, "sigma {}", o.shear_stress);
        let network = ContactNetwork::new(N, &inter.contacts(&above.configuration));
        let nb = network.n_backbone();
        assert!(o.z >= network.isostatic_contact_number(), "z {} < z_iso", o.z);
        // shear-stabilised packings carry one contact more than isostatic: N_c ≥ d(N'−1) + 2
        assert!(network.n_contacts >= 2 * (nb - 1) + 2, "N_c {} for N' {nb}", network.n_contacts);

        let below = &s.packings[1];
        assert_eq!(below.dphi, -1e-3);
        let e = inter.observables(&below.configuration).energy_per_particle;
        assert!(e < 1e-20, "E below jamming = {e}");
    }
    let mean = phi_j.iter().sum::<f64>() / phi_j.len() as f64;
    eprintln!("N = {N}: phi_j = {phi_j:?}, mean {mean:.5}");

    // halving every offset step leaves p and G_qs unchanged (same branch of the landscape);
    // measured: relative changes below 1e-6 in p and 1e-6 in G_qs at N = 64, δφ = 1e-2
    for s in &samples[..3] {
        let mut params = s.parameters.clone();
        params.schedule = params.schedule.halved();
        params.dphi = vec![1e-2];
        let halved =
            run(PrepareState::from_jamming_point(params, s.phi_j, s.jamming_configuration.clone()), &mut NoProgress)
                .unwrap();
        let a = &s.packings[2].configuration;
        let b = &halved.packings[0].configuration;
        let (pa, pb) = (inter.observables(a).pressure, inter.observables(b).pressure);
        let (ga, gb) = (quasi_static_modulus(a), quasi_static_modulus(b));
        eprintln!("seed {}: p {pa:.6e} vs {pb:.6e}, G_qs {ga:.6e} vs {gb:.6e}", s.parameters.seed);
        assert!((pa - pb).abs() < 1e-4 * pa, "p {pa} vs {pb}");
        assert!((ga - gb).abs() < 1e-3 * ga.abs(), "G_qs {ga} vs {gb}");
        assert!(ga > 0.0 && gb > 0.0);
    }
}

#[test]
fn the_same_seed_gives_the_same_phi_j_bitwise() {
    let run = || prepare(PrepareParameters::paper(N, 11, vec![2e-3])).unwrap();
    let (a, b) = std::thread::scope(|s| {
        let h = s.spawn(run);
        (run(), h.join().unwrap())
    });
    assert_eq!(a.phi_j.to_bits(), b.phi_j.to_bits());
    assert_eq!(a.packings, b.packings);
    assert_eq!(a.path, b.path);
}

#[test]
fn invalid_parameters_are_rejected_with_field_and_range() {
    let mut p = PrepareParameters::paper(64, 1, vec![0.3]);
    let e = prepare(p.clone()).unwrap_err().to_string();
    assert!(e.contains("dphi") && e.contains("0.2"), "{e}");
    p.dphi = vec![1e-3];
    p.n = 4;
    let e = prepare(p).unwrap_err().to_string();
    assert!(e.contains("n = 4") && e.contains("16"), "{e}");
}
