//! Kernel physics checked against its own energy: forces = −∇U and σ = L⁻² ∂U/∂γ by central
//! finite differences, invariances, the neighbour list against brute force, FIRE convergence.

mod common;

use common::packings::overlapping;
use jamrheo::kernel::neighbour::brute_force_pairs;
use jamrheo::kernel::{
    Configuration, DtGrowth, Evaluation, Fire, FireParameters, ForceField, Interaction, LeesEdwardsBox, Mixture,
    NeighbourList, SoftSpherePotential,
};
use jamrheo::random::random_configuration;

fn potentials() -> [SoftSpherePotential; 2] {
    [SoftSpherePotential::default(), SoftSpherePotential { alpha: 2.5, epsilon: 1.0 }]
}

fn energy(pot: SoftSpherePotential, c: &Configuration) -> f64 {
    Interaction::new(pot).energy(c)
}

#[test]
fn forces_are_minus_the_gradient_of_the_energy() {
    for pot in potentials() {
        for (i, &g) in [0.0, 0.3, -0.7, 1.7].iter().enumerate() {
            let c = overlapping(64, g, 11 + i as u64);
            let mut f = vec![[0.0; 2]; c.len()];
            let ev = Interaction::new(pot).evaluate(&c, &mut f);
            assert!(ev.energy > 1.0, "configuration must overlap");
            let h = 1e-6;
            for j in (0..c.len()).step_by(5) {
                #[allow(clippy::needless_range_loop)] // `a` perturbs p and m and reads f
                for a in 0..2 {
                    let mut p = c.clone();
                    p.positions[j][a] += h;
                    let mut m = c.clone();
                    m.positions[j][a] -= h;
                    let fd = -(energy(pot, &p) - energy(pot, &m)) / (2.0 * h);
                    assert!(
                        (fd - f[j][a]).abs() < 1e-7 * (1.0 + f[j][a].abs()),
                        "alpha {} gamma {g} particle {j} axis {a}: fd {fd} vs {}",
                        pot.alpha,
                        f[j][a]
                    );
                }
            }
        }
    }
}

#[test]
fn shear_stress_is_the_strain_derivative_of_the_energy() {
    for pot in potentials() {
        for (i, &g) in [0.0, 0.3, -0.7, 1.7].iter().enumerate() {
            let c = overlapping(96, g, 21 + i as u64);
            let mut f = vec![[0.0; 2]; c.len()];
            let ev = Interaction::new(pot).evaluate(&c, &mut f);
            let h = 1e-7;
            let mut p = c.clone();
            p.shear_affinely(h);
            let mut m = c.clone();
            m.shear_affinely(-h);
            let fd = (energy(pot, &p) - energy(pot, &m)) / (2.0 * h) / c.cell.area();
            assert!(
                (fd - ev.shear_stress).abs() < 1e-7 * (1.0 + ev.shear_stress.abs()),
                "alpha {} gamma {g}: fd {fd} vs {}",
                pot.alpha,
                ev.shear_stress
            );
            assert!(ev.shear_stress.abs() > 1e-4, "stress should be non-trivial here");
        }
    }
}

#[test]
fn pressure_is_minus_the_area_derivative_of_the_energy() {
    // p = −∂U/∂A under affine dilation: A → A(1+ε) scales lengths by sqrt(1+ε)
    let c = overlapping(64, 0.3, 5);
    let pot = SoftSpherePotential::default();
    let mut f = vec![[0.0; 2]; c.len()];
    let ev = Interaction::new(pot).evaluate(&c, &mut f);
    let scaled = |eps: f64| {
        let mut s = c.clone();
        let k = (1.0 + eps).sqrt();
        for p in s.positions.iter_mut() {
            p[0] *= k;
            p[1] *= k;
        }
        s.cell.set_length(c.cell.length() * k);
        s
    };
    let h = 1e-7;
    let fd = -(energy(pot, &scaled(h)) - energy(pot, &scaled(-h))) / (2.0 * h * c.cell.area());
    assert!((fd - ev.pressure).abs() < 1e-7 * ev.pressure.abs(), "{fd} vs {}", ev.pressure);
    assert!(ev.pressure > 0.0);
}

#[test]
fn energy_is_invariant_under_translation_and_unit_strain_shift() {
    let pot = SoftSpherePotential::default();
    let c = overlapping(80, 0.3, 3);
    let e0 = energy(pot, &c);
    let mut t = c.clone();
    for p in t.positions.iter_mut() {
        p[0] += 2.345;
        p[1] += 3.21;
    }
    t.wrap_positions();
    assert!((energy(pot, &t) - e0).abs() < 1e-11 * e0);
    let mut g = c.clone();
    g.cell.add_strain(1.0);
    assert!((energy(pot, &g) - e0).abs() < 1e-12 * e0);
    g.cell.add_strain(-3.0);
    assert!((energy(pot, &g) - e0).abs() < 1e-12 * e0);
}

fn listed_pairs(nl: &NeighbourList) -> Vec<(usize, usize)> {
    let mut v: Vec<(usize, usize)> = nl.pairs().collect();
    v.sort_unstable();
    v
}

#[test]
fn neighbour_list_equals_brute_force_at_several_strains() {
    for &g in &[0.0, 0.3, -0.7, 1.7, 0.5, -0.49] {
        let c = overlapping(300, g, 99);
        let mut nl = NeighbourList::new(0.3);
        nl.build(&c);
        assert_eq!(listed_pairs(&nl), brute_force_pairs(&c, 0.3), "gamma {g}");
    }
}

#[test]
fn neighbour_list_is_exact_at_the_contact_distance() {
    // pairs placed at 0.9999 D, D and 1.0001 D across periodic and sheared boundaries
    for &g in &[0.0, 0.37, -1.3] {
        let l = 12.0;
        let mut positions = Vec::new();
        let mut diameters = Vec::new();
        // only the first pair (0.9999 D) is in contact
        let factors = [0.9999, 1.0, 1.0001];
        for (i, &factor) in factors.iter().enumerate() {
            // D_jk = (1 + 1.5)/2 = 1.25 and the partner straight above, across y = L: every
            // number is exact in binary, so "r = D" is exactly the contact distance
            let x = 1.0 + 3.5 * i as f64;
            let y = l - 0.25;
            positions.push([x, y]);
            positions.push([x, y + factor * 1.25]);
            diameters.push(1.0);
            diameters.push(1.5);
        }
        // the partners above y = L are wrapped by the Lees-Edwards rule of a box at strain g
        let c = Configuration::new(positions, diameters, LeesEdwardsBox::new(l, g));
        assert!(c.positions.iter().all(|p| p[1] < l && p[0] >= 0.0 && p[0] < l));
        let mut inter = Interaction::new(SoftSpherePotential::default());
        let contacts = inter.contacts(&c);
        let expected: Vec<(usize, usize)> = vec![(0, 1)];
        assert_eq!(contacts, expected, "gamma {g}");
        let mut nl = NeighbourList::new(1e-3);
        nl.build(&c);
        assert_eq!(listed_pairs(&nl), brute_force_pairs(&c, 1e-3));
        assert_eq!(listed_pairs(&nl).len(), 3, "all three within D + skin");
    }
}

#[test]
fn neighbour_list_stays_exact_after_many_small_moves_and_shear() {
    let mut c = overlapping(256, 0.1, 7);
    let mut nl = NeighbourList::new(0.2);
    let mut state = 1u64;
    let mut rand = || {
        state = state.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
        ((state >> 11) as f64) / ((1u64 << 53) as f64) - 0.5
    };
    let mut rebuilds = 0;
    for step in 0..400 {
        for p in c.positions.iter_mut() {
            p[0] += 0.01 * rand();
            p[1] += 0.01 * rand();
        }
        c.shear_affinely(if step % 2 == 0 { 2e-3 } else { 1e-3 });
        if nl.update(&c) {
            rebuilds += 1;
        }
        // every pair in contact must be listed
        let listed = listed_pairs(&nl);
        for pair in brute_force_pairs(&c, 0.0) {
            assert!(listed.binary_search(&pair).is_ok(), "step {step}: missing {pair:?}");
        }
    }
    assert!(rebuilds > 3 && rebuilds < 200, "rebuilds {rebuilds}");
}

fn minimize(c: &mut Configuration, params: &FireParameters) -> jamrheo::kernel::Minimum {
    let mut inter = Interaction::new(SoftSpherePotential::default());
    Fire::new().minimize(&mut inter, c, params).expect("FIRE converges")
}

#[test]
fn fire_reaches_mean_force_1e_14_from_random_starts() {
    for (n, seed) in [(64, 1), (128, 2), (256, 3)] {
        let mut c = random_configuration(n, &Mixture::default(), 0.86, seed);
        let m = minimize(&mut c, &FireParameters::default());
        assert!(m.mean_force < 1e-14, "N={n}: {}", m.mean_force);
        let obs = Interaction::new(SoftSpherePotential::default()).observables(&c);
        assert!(obs.mean_force < 1e-14);
        assert!(obs.energy_per_particle > 0.0 && obs.pressure > 0.0, "jammed at 0.86");
    }
}

#[test]
fn shear_stabilisation_drives_the_stress_to_zero_and_lowers_the_energy() {
    for seed in [4, 5] {
        let mut plain = random_configuration(128, &Mixture::default(), 0.86, seed);
        minimize(&mut plain, &FireParameters::default());
        let before = Interaction::new(SoftSpherePotential::default()).observables(&plain);
        let mut stab = plain.clone();
        let m = minimize(&mut stab, &FireParameters::shear_stabilized());
        let after = Interaction::new(SoftSpherePotential::default()).observables(&stab);
        assert!(before.shear_stress.abs() > 1e-6, "residual stress to remove");
        assert!(after.shear_stress.abs() < 1e-13, "sigma {}", after.shear_stress);
        assert!(m.evaluation.shear_stress.abs() < 1e-14);
        assert!(after.mean_force < 1e-14);
        assert!(after.energy_per_particle < before.energy_per_particle);
        assert!(stab.cell.strain() != 0.0, "the strain relaxed");
    }
}

/// Quadratic bowl `U = ½ Σ_j k_j |r_j − c_j|²` (no box wrapping inside the bowl): FIRE must
/// lower the energy at every step and find the centre (the check jax-md applies to its FIRE).
struct Bowl {
    centre: Vec<[f64; 2]>,
    stiffness: Vec<f64>,
    energies: Vec<f64>,
}

impl ForceField for Bowl {
    fn evaluate(&mut self, cfg: &Configuration, forces: &mut [[f64; 2]]) -> Evaluation {
        let mut e = 0.0;
        for (((f, r), c), k) in forces.iter_mut().zip(&cfg.positions).zip(&self.centre).zip(&self.stiffness) {
            let d = [r[0] - c[0], r[1] - c[1]];
            e += 0.5 * k * (d[0] * d[0] + d[1] * d[1]);
            *f = [-k * d[0], -k * d[1]];
        }
        self.energies.push(e);
        Evaluation { energy: e, shear_stress: 0.0, pressure: 0.0 }
    }
}

#[test]
fn fire_on_a_quadratic_bowl_finds_the_centre_and_decreases_the_energy() {
    let n = 20;
    let mut c = random_configuration(n, &Mixture::default(), 0.05, 17);
    let l = c.cell.length();
    let centre: Vec<[f64; 2]> = (0..n).map(|j| [0.3 * l + 0.01 * j as f64, 0.6 * l]).collect();
    // start within the box, away from its boundary so wrapping never occurs
    for (j, p) in c.positions.iter_mut().enumerate() {
        *p = [centre[j][0] + 0.1 * ((j * 7 % 5) as f64 - 2.0), centre[j][1] + 0.05 * (j % 3) as f64];
    }
    let stiffness: Vec<f64> = (0..n).map(|j| 0.2 + 0.05 * j as f64).collect();
    let mut bowl = Bowl { centre: centre.clone(), stiffness, energies: Vec::new() };
    let params = FireParameters { mean_force_tolerance: 1e-12, ..FireParameters::default() };
    Fire::new().minimize(&mut bowl, &mut c, &params).unwrap();
    for (j, p) in c.positions.iter().enumerate() {
        assert!((p[0] - centre[j][0]).abs() < 1e-10 && (p[1] - centre[j][1]).abs() < 1e-10);
    }
    // the energy never rises (beyond rounding) on the way down
    let e = &bowl.energies;
    let rises = e.windows(2).filter(|w| w[1] > w[0] * (1.0 + 1e-12)).count();
    assert_eq!(rises, 0, "energy rose {rises} times in {} steps", e.len());
    assert!(e.last().unwrap() < &(e[0] * 1e-20));
}

#[test]
fn both_readings_of_the_dt_growth_rule_converge() {
    let mut iterations = Vec::new();
    for growth in [DtGrowth::ResetCounter, DtGrowth::EveryStep] {
        let mut c = random_configuration(128, &Mixture::default(), 0.86, 2);
        let m = minimize(&mut c, &FireParameters { dt_growth: growth, ..FireParameters::default() });
        assert!(m.mean_force < 1e-14);
        iterations.push(m.iterations);
    }
    // the rule is live: the two readings take different paths (12592 vs 15516 iterations here)
    assert_ne!(iterations[0], iterations[1]);
}

#[test]
fn fire_cap_returns_a_typed_not_converged_error() {
    let mut c = random_configuration(64, &Mixture::default(), 0.86, 9);
    let params = FireParameters { max_iterations: 10, ..FireParameters::default() };
    let mut inter = Interaction::new(SoftSpherePotential::default());
    match Fire::new().minimize(&mut inter, &mut c, &params) {
        Err(jamrheo::error::KernelError::NotConverged { iterations, mean_force, .. }) => {
            assert_eq!(iterations, 10);
            assert!(mean_force > 1e-10);
        }
        other => panic!("expected NotConverged, got {other:?}"),
    }
}

#[test]
fn identical_input_gives_bitwise_identical_minima() {
    let run = || {
        let mut c = random_configuration(128, &Mixture::default(), 0.86, 31);
        minimize(&mut c, &FireParameters::shear_stabilized());
        c
    };
    let a = run();
    let b = run();
    assert_eq!(a, b);
    // and the same from a separately built interaction after a reset
    let mut c = random_configuration(128, &Mixture::default(), 0.86, 31);
    let mut inter = Interaction::new(SoftSpherePotential::default());
    inter.energy(&c);
    inter.reset();
    Fire::new().minimize(&mut inter, &mut c, &FireParameters::shear_stabilized()).unwrap();
    assert_eq!(a, c);
}
