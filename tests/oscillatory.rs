//! Oscillatory shear (G'(ω,γ), G''(ω,γ), harmonics and reversibility class), with real
//! values on one trained N = 64 packing (seed 1) at δφ = 1e-2 and δφ = −1e-3, trained once per
//! test binary (≈ 10 s) and shared by every test.
//!
//! Frequencies: for this packing the step response relaxes in ≈ 1.3e3 t0 (G(t) within 1e-14
//! of G(∞)), so ω = 1e-2 … 1e-1 probes the ω^{1/2} regime at 629 … 6284 steps a cycle and
//! reaches the stationary state in 5–15 cycles (< 0.3 s each run), and ω = 1e-3 is already
//! quasi-static within 1 % (62 832 steps a cycle).

mod common;

use common::cli::command;
use jamrheo::io::{read_results, write_packing, PackingFile};
use jamrheo::kernel::{Configuration, Interaction, LeesEdwardsBox};
use jamrheo::numerics::fourier::complex_modulus;
use jamrheo::protocol::oscillatory::{
    oscillatory_shear, OscillatoryParameters, OscillatoryResult, OscillatoryState, ReversibilityClass,
};
use jamrheo::protocol::prepare::{prepare, PrepareParameters, PreparedSample};
use jamrheo::protocol::step::{step_strain, Observable, StepParameters};
use jamrheo::protocol::{Advance, StateMachine};
use std::sync::OnceLock;

fn sample() -> &'static PreparedSample {
    static SAMPLE: OnceLock<PreparedSample> = OnceLock::new();
    SAMPLE.get_or_init(|| prepare(PrepareParameters::paper(64, 1, vec![1e-2, -1e-3])).expect("training converges"))
}

fn packing(dphi: f64) -> Configuration {
    sample().packings.iter().find(|p| p.dphi == dphi).expect("offset prepared").configuration.clone()
}

fn run(gamma0: f64, omega: f64, quasi_static: bool, cfg: Configuration) -> OscillatoryResult {
    let mut p = OscillatoryParameters::new(gamma0, omega);
    p.quasi_static_reference = quasi_static;
    oscillatory_shear(p, cfg).expect("oscillatory shear runs")
}

#[test]
fn linear_response_moduli_equal_the_fourier_transform_of_the_step_response() {
    // the paper's statement that the two protocols are equivalent in linear response
    let cfg = packing(1e-2);
    let gamma0 = 1e-7;
    let step = step_strain(StepParameters::new(gamma0), cfg.clone()).unwrap();
    assert!(step.converged);
    let g_inf = step.terminal().modulus;
    let (t, dg): (Vec<f64>, Vec<f64>) = step.delta(Observable::Modulus).into_iter().unzip();
    for omega in [1e-2, 3e-2, 1e-1] {
        let r = run(gamma0, omega, false, cfg.clone());
        let (g1, g2) = complex_modulus(g_inf, &t, &dg, omega);
        let (e1, e2) = (r.storage_modulus / g1 - 1.0, r.loss_modulus / g2 - 1.0);
        eprintln!(
            "omega {omega:e}: G' {:.6e} vs FT {g1:.6e} ({e1:+.2e}), G'' {:.6e} vs FT {g2:.6e} ({e2:+.2e}), {} cycles",
            r.storage_modulus, r.loss_modulus, r.cycles
        );
        assert!(r.stationary, "omega {omega}: stationary within the cap");
        assert!(e1.abs() < 0.03, "omega {omega}: G' {} vs G'_FT {g1}", r.storage_modulus);
        assert!(e2.abs() < 0.03, "omega {omega}: G'' {} vs G''_FT {g2}", r.loss_modulus);
        // linear response: no higher harmonics, the same loop every cycle, moves non-affinely
        assert!(r.third_harmonic_ratio < 1e-5 && r.fifth_harmonic_ratio < 1e-5);
        assert!(r.storage_modulus_spread < 1e-6 * r.storage_modulus);
        assert_eq!(r.reversibility.class, ReversibilityClass::Loop);
        assert_eq!(r.reversibility.contact_changes, 0);
        assert!(r.reversibility.nonaffine_excursion > 1e-3);
    }
}

#[test]
fn storage_modulus_tends_to_the_quasi_static_modulus_as_omega_goes_to_zero() {
    let cfg = packing(1e-2);
    let gamma0 = 1e-7;
    let mut deviations = Vec::new();
    let mut g_qs = None;
    for omega in [1e-2, 3e-3, 1e-3] {
        let r = run(gamma0, omega, g_qs.is_none(), cfg.clone());
        let g = *g_qs.get_or_insert_with(|| r.quasi_static_modulus.expect("computed"));
        let d = r.storage_modulus / g - 1.0;
        eprintln!("omega {omega:e}: G' {:.6e} G_qs {g:.6e} deviation {d:+.3e}, {} cycles", r.storage_modulus, r.cycles);
        assert!(r.stationary);
        // the saved Lissajous loop (every ⌈M/8192⌉-th step) carries the same G' (up to the
        // coverage of the period when the stride does not divide M: 3 ∤ 20944 at ω = 3e-3)
        let stride = r.parameters.loop_stride();
        assert_eq!(r.last_cycle.stress.len() as u64, r.parameters.steps_per_cycle / stride);
        let phases: Vec<f64> = r.last_cycle.time.iter().map(|t| omega * t).collect();
        let loop_g = jamrheo::numerics::harmonics::harmonic(&r.last_cycle.stress, &phases, 1).in_phase / gamma0;
        let last = r.records.last().unwrap().storage_modulus;
        let tol = if r.parameters.steps_per_cycle.is_multiple_of(stride) { 1e-9 } else { 1e-3 };
        assert!((loop_g / last - 1.0).abs() < tol, "loop {loop_g} vs {last}");
        if let Some(delta) = r.delta_storage_modulus {
            assert_eq!(delta, r.storage_modulus - g);
        }
        deviations.push(d);
    }
    assert!(deviations.windows(2).all(|w| w[1] < w[0] && w[1] > 0.0), "G' decreases to G_qs: {deviations:?}");
    assert!(deviations[2] < 0.02, "G'(omega = 1e-3) within 2 % of G_qs: {deviations:?}");
    // and G_qs of the quasi-static protocol is G(t → ∞) of the step protocol
    let step = step_strain(StepParameters::new(gamma0), cfg).unwrap();
    let g_inf = step.terminal().modulus;
    assert!((g_qs.unwrap() / g_inf - 1.0).abs() < 0.02, "G_qs {g_qs:?} vs G(inf) {g_inf}");
}

#[test]
fn below_jamming_a_small_amplitude_gives_exactly_zero_stress_and_point_reversibility() {
    let cfg = packing(-1e-3);
    let mut inter = Interaction::new(Default::default());
    assert_eq!(inter.observables(&cfg).energy_per_particle, 0.0, "no overlaps below phi_J");
    // gaps are of order δφ·D_S ≈ 1e-3: an amplitude of 1e-6 cannot close them
    let r = run(1e-6, 1e-2, true, cfg.clone());
    assert!(r.last_cycle.stress.iter().all(|&s| s == 0.0), "sigma(t) = 0 exactly");
    assert_eq!((r.storage_modulus, r.loss_modulus), (0.0, 0.0));
    assert_eq!(r.quasi_static_modulus, Some(0.0));
    assert_eq!(r.delta_storage_modulus, Some(0.0));
    assert!(r.harmonics.iter().all(|h| h.amplitude() == 0.0));
    assert_eq!(r.third_harmonic_ratio, 0.0);
    assert!(r.stationary);
    assert_eq!(r.cycles, 4, "the first cycle has no predecessor, then 3 stationary cycles");
    assert_eq!(r.reversibility.class, ReversibilityClass::Point);
    assert_eq!(r.reversibility.nonaffine_excursion, 0.0);
    assert_eq!(r.reversibility.contact_changes, 0);
    // every particle back where it started, up to the rounding of the affine advection
    assert!(r.reversibility.stroboscopic_displacement < 1e-6, "{:?}", r.reversibility);
}

#[test]
fn a_large_amplitude_below_jamming_makes_collisions_and_is_not_point_reversible() {
    // the amplitude closes the gaps: contacts form and break within every cycle
    let cfg = packing(-1e-3);
    let mut p = OscillatoryParameters::new(0.05, 1e-1);
    p.quasi_static_reference = false;
    p.max_cycles = 8;
    let r = oscillatory_shear(p.clone(), cfg).unwrap();
    let rev = r.reversibility;
    eprintln!(
        "class {:?}: d = {:.3e}, excursion = {:.3e}, contact changes = {}, msd growth = {:.3e}, G' = {:.3e}, G'' = {:.3e}, I3/I1 = {:.3e}, {} cycles",
        rev.class, rev.stroboscopic_displacement, rev.nonaffine_excursion, rev.contact_changes,
        rev.msd_growth_per_cycle, r.storage_modulus, r.loss_modulus, r.third_harmonic_ratio, r.cycles
    );
    assert_ne!(rev.class, ReversibilityClass::Point);
    assert!(rev.contact_changes > 0 && rev.nonaffine_excursion > p.point_tolerance);
    assert!(r.last_cycle.stress.iter().any(|&s| s != 0.0), "collisions carry stress");
    assert!(r.third_harmonic_ratio > 1e-3, "the response is non-linear: {}", r.third_harmonic_ratio);
    // the label follows from the recorded quantities
    let returned = rev.stroboscopic_displacement <= p.displacement_tolerance;
    assert_eq!(rev.class == ReversibilityClass::Irreversible, !returned);
}

#[test]
fn a_single_disc_moves_affinely_and_has_zero_moduli() {
    let cfg = Configuration::new(vec![[1.3, 2.1]], vec![1.0], LeesEdwardsBox::new(5.0, 0.0));
    let mut p = OscillatoryParameters::new(0.3, 0.5);
    p.quasi_static_reference = true;
    let r = oscillatory_shear(p, cfg.clone()).unwrap();
    assert_eq!((r.storage_modulus, r.loss_modulus), (0.0, 0.0));
    assert_eq!(r.delta_storage_modulus, Some(0.0));
    assert_eq!(r.reversibility.class, ReversibilityClass::Point);
    assert!(r.stationary);
    let d = r.final_configuration.cell.separation(r.final_configuration.positions[0], cfg.positions[0]);
    assert!(d[0].hypot(d[1]) < 1e-12, "back at the start after every cycle: {d:?}");
    assert!(r.final_configuration.cell.strain().abs() < 1e-12);
}

/// Runs the state machine, optionally serialising the whole state to JSON and reading it
/// back after the given numbers of units of work (an interruption).
fn drive_with_interruptions(p: &OscillatoryParameters, cfg: &Configuration, at: &[u64]) -> OscillatoryResult {
    let mut state = OscillatoryState::new(p.clone(), cfg.clone());
    let mut units = 0u64;
    loop {
        if at.contains(&units) {
            let json = serde_json::to_string(&state).unwrap();
            state = serde_json::from_str(&json).unwrap();
        }
        units += 1;
        if let Advance::Done(r) = state.advance().unwrap() {
            return r;
        }
    }
}

#[test]
fn an_interrupted_run_resumes_bitwise_identically() {
    let cfg = packing(1e-2);
    let mut p = OscillatoryParameters::new(1e-3, 1e-1);
    p.steps_per_advance = 97; // interruptions fall inside cycles
    p.max_cycles = 4;
    p.averaging_cycles = 2;
    p.quasi_static_reference = true; // also interrupted inside the quasi-static reference
    let straight = drive_with_interruptions(&p, &cfg, &[]);
    let resumed = drive_with_interruptions(&p, &cfg, &[3, 40, 41, 75]);
    assert_eq!(serde_json::to_string(&straight).unwrap(), serde_json::to_string(&resumed).unwrap());
    assert_eq!(straight, resumed);
    assert!(straight.quasi_static_modulus.is_some());
    assert_eq!(straight.cycles, 4);
}

#[test]
fn the_cli_writes_the_result_and_prints_the_documented_json() {
    let dir = tempfile::tempdir().unwrap();
    let input = dir.path().join("p.h5");
    write_packing(
        &input,
        &PackingFile {
            configuration: packing(1e-2),
            potential: Default::default(),
            phi_j: Some(sample().phi_j),
            dphi: Some(1e-2),
            seed: Some(1),
            observables: None,
            parameters: Default::default(),
        },
    )
    .unwrap();
    let out = dir.path().join("osc.h5");
    let (i, o) = (input.to_str().unwrap(), out.to_str().unwrap());
    let run = command()
        .args([
            "oscillatory",
            i,
            "--omega",
            "0.1",
            "--amplitude",
            "1e-6",
            "--max-cycles",
            "40",
            "--out",
            o,
            "--format",
            "json",
        ])
        .output()
        .unwrap();
    assert!(run.status.success(), "{}", String::from_utf8_lossy(&run.stderr));
    let v: serde_json::Value = serde_json::from_slice(&run.stdout).unwrap();
    for key in [
        "storage_modulus",
        "loss_modulus",
        "delta_storage_modulus",
        "harmonics",
        "cycles",
        "stationary",
        "reversibility",
    ] {
        assert!(v.get(key).is_some(), "key {key}");
    }
    assert_eq!(v["reversibility"], "loop");
    assert_eq!(v["stationary"], true);
    assert!(v["harmonics"]["third"]["amplitude"].is_f64() && v["harmonics"]["i3_over_i1"].is_f64());
    // the same numbers as the library, bitwise
    let r = run_library_default(packing(1e-2));
    assert_eq!(v["storage_modulus"].as_f64().unwrap().to_bits(), r.storage_modulus.to_bits());
    assert_eq!(v["delta_storage_modulus"].as_f64().unwrap().to_bits(), r.delta_storage_modulus.unwrap().to_bits());
    let f = read_results(&out).unwrap();
    assert_eq!(f.kind, "oscillatory");
    assert_eq!(f.series["last_cycle_stress"].len(), 629);
    assert_eq!(f.series["last_cycle_stress"], r.last_cycle.stress);
    assert_eq!(f.series["cycle_storage_modulus"].len() as u64, r.cycles);
    assert!(!dir.path().join(".osc.h5.checkpoint.h5").exists(), "checkpoint removed when done");

    // bad flags: one line naming the flag and its range, no output file
    let bad = dir.path().join("bad.h5");
    let b = bad.to_str().unwrap();
    for (flag, value) in
        [("--omega", "0"), ("--amplitude", "-1"), ("--amplitude", "20"), ("--dt", "0.5"), ("--max-cycles", "1")]
    {
        let mut flags = vec![("--omega", "0.1"), ("--amplitude", "1e-6"), ("--out", b)];
        match flags.iter_mut().find(|f| f.0 == flag) {
            Some(f) => f.1 = value,
            None => flags.push((flag, value)),
        }
        let mut args = vec!["oscillatory", i];
        args.extend(flags.iter().flat_map(|&(f, v)| [f, v]));
        let o = command().args(&args).output().unwrap();
        assert!(!o.status.success(), "{flag} {value}");
        let e = String::from_utf8_lossy(&o.stderr).trim().to_string();
        assert_eq!(e.lines().count(), 1, "one line: {e}");
        assert!(e.contains(flag) && e.contains("allowed"), "{flag}: {e}");
        assert!(!bad.exists());
    }
}

fn run_library_default(cfg: Configuration) -> OscillatoryResult {
    let mut p = OscillatoryParameters::new(1e-6, 0.1);
    p.max_cycles = 40;
    oscillatory_shear(p, cfg).unwrap()
}

#[test]
fn the_cli_killed_with_sigkill_resumes_to_a_bitwise_identical_result() {
    use std::process::Stdio;
    use std::time::{Duration, Instant};
    let dir = tempfile::tempdir().unwrap();
    let input = dir.path().join("p.h5");
    write_packing(
        &input,
        &PackingFile {
            configuration: packing(1e-2),
            potential: Default::default(),
            phi_j: None,
            dphi: Some(1e-2),
            seed: Some(1),
            observables: None,
            parameters: Default::default(),
        },
    )
    .unwrap();
    // ω = 3e-4: 209 440 steps a cycle, a few seconds in all, checkpoints every unit of work
    let args = |out: &std::path::Path| {
        let mut a: Vec<String> = ["oscillatory", input.to_str().unwrap(), "--omega", "3e-4", "--amplitude", "1e-7"]
            .map(String::from)
            .to_vec();
        a.extend(["--checkpoint-interval", "0.01", "--format", "json", "--out"].map(String::from));
        a.push(out.display().to_string());
        a
    };
    let (a, b) = (dir.path().join("a.h5"), dir.path().join("b.h5"));
    let checkpoint = dir.path().join(".b.h5.checkpoint.h5");
    let mut child = command().args(args(&b)).stdout(Stdio::null()).stderr(Stdio::null()).spawn().unwrap();
    let start = Instant::now();
    while !checkpoint.exists() && start.elapsed() < Duration::from_secs(60) {
        std::thread::sleep(Duration::from_millis(20));
    }
    std::thread::sleep(Duration::from_millis(800));
    child.kill().unwrap(); // SIGKILL
    child.wait().unwrap();
    assert!(checkpoint.exists(), "checkpoint survives kill -9");
    assert!(!b.exists(), "no result before the run ends");
    let resumed = command().args(args(&b)).output().unwrap();
    assert!(resumed.status.success(), "{}", String::from_utf8_lossy(&resumed.stderr));
    assert!(!checkpoint.exists());
    let straight = command().args(args(&a)).output().unwrap();
    assert!(straight.status.success());
    assert_eq!(straight.stdout, resumed.stdout, "the same JSON, digit for digit");
    let (ra, rb) = (read_results(&a).unwrap(), read_results(&b).unwrap());
    // bitwise (cycle_modulus_change starts with NaN, which == would reject)
    let bits = |f: &jamrheo::io::ResultFile| -> Vec<(String, Vec<u64>)> {
        f.series.iter().map(|(k, v)| (k.clone(), v.iter().map(|x| x.to_bits()).collect())).collect()
    };
    assert!(bits(&ra) == bits(&rb), "series differ");
    assert_eq!(ra.configurations, rb.configurations);
    assert_eq!(ra.attributes.len(), rb.attributes.len());
}
