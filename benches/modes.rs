//! Eigendecomposition of a real N = 1156 Hessian (issue 6, deliverable 2; see `docs/modes.md`).
//!
//! Workload: `../shared/peers/config.h5` (N = 1156, φ = 0.86, the peers' shared start; override
//! with `JAMRHEO_PEERS_CONFIG`), minimised with FIRE (`FireParameters::default()`, mean
//! |F| < 1e-14); its Hessian with every particle kept is 2312 × 2312.
//!
//! Groups:
//! - `eigendecomposition/faer_seq_n2312` and `…/faer_2threads_n2312`: faer 0.24's
//!   self-adjoint EVD with eigenvectors ([`eigendecompose`]), sequential and on 2 threads;
//! - `eigendecomposition/assemble_n1156`: assembling `H`, `Ξ` and the Born term.
//!
//! In the same run (when benchmarking, not in criterion's test mode), the matrix is written to a
//! temporary `.npy` and `benches/eigh_numpy.py` times `numpy.linalg.eigh` (LAPACK dsyevd) on it
//! with `OPENBLAS_NUM_THREADS=1` and `=2`, alternating with one-shot faer runs (3 rounds; min and
//! median printed with the ratios), and the script checks that both give the same eigenvalues. Without
//! python3 + numpy the comparison is skipped with a message.
//!
//! Run: `cargo bench --bench modes` (about 2 minutes).

use std::hint::black_box;
use std::io::Write;
use std::path::{Path, PathBuf};
use std::process::Command;
use std::sync::OnceLock;
use std::time::{Duration, Instant};

use criterion::{criterion_group, criterion_main, Criterion, SamplingMode};
use jamrheo::io::packing::read_packing;
use jamrheo::kernel::hessian::{HarmonicExpansion, Rattlers};
use jamrheo::kernel::{Configuration, Fire, FireParameters, Interaction, SoftSpherePotential};
use jamrheo::protocol::modes::eigendecompose;

struct Workload {
    potential: SoftSpherePotential,
    minimum: Configuration,
    expansion: HarmonicExpansion,
}

fn config_path() -> PathBuf {
    match std::env::var_os("JAMRHEO_PEERS_CONFIG") {
        Some(p) => PathBuf::from(p),
        None => PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../shared/peers/config.h5"),
    }
}

fn workload() -> Option<&'static Workload> {
    static W: OnceLock<Option<Workload>> = OnceLock::new();
    W.get_or_init(|| {
        let path = config_path();
        let packing = match read_packing(&path) {
            Ok(p) => p,
            Err(e) => {
                println!("modes bench: cannot read {} ({e}): skipping", path.display());
                return None;
            }
        };
        let mut minimum = packing.configuration;
        let mut field = Interaction::new(packing.potential);
        let m = Fire::new()
            .minimize(&mut field, &mut minimum, &FireParameters::default())
            .expect("FIRE from the shared start converges");
        let expansion = HarmonicExpansion::new(&minimum, packing.potential, Rattlers::Keep);
        let o = field.observables(&minimum);
        println!(
            "modes bench: {} minimised in {} FIRE iterations (mean |F| = {:.2e}); N = {}, \
             {} rattlers, z = {:.3}; Hessian {}×{} (rattlers kept)",
            path.display(),
            m.iterations,
            m.mean_force,
            minimum.len(),
            o.n_rattlers,
            o.z,
            expansion.dim,
            expansion.dim
        );
        Some(Workload { potential: packing.potential, minimum, expansion })
    })
    .as_ref()
}

fn one_shots_wanted() -> bool {
    let has = |flag: &str| std::env::args().any(|a| a == flag);
    has("--bench") && !has("--test") && !has("--profile-time")
}

/// Writes a float64 array in the `.npy` format (version 1.0, C order).
fn write_npy(path: &Path, data: &[f64], shape: &[usize]) -> std::io::Result<()> {
    let dims: Vec<String> = shape.iter().map(|d| d.to_string()).collect();
    let shape = if dims.len() == 1 { format!("({},)", dims[0]) } else { format!("({})", dims.join(", ")) };
    let mut header = format!("{{'descr': '<f8', 'fortran_order': False, 'shape': {shape}, }}");
    // magic (6) + version (2) + header length (2) + header + '\n' must be a multiple of 64
    while (10 + header.len() + 1) % 64 != 0 {
        header.push(' ');
    }
    header.push('\n');
    let mut f = std::io::BufWriter::new(std::fs::File::create(path)?);
    f.write_all(b"\x93NUMPY\x01\x00")?;
    f.write_all(&(header.len() as u16).to_le_bytes())?;
    f.write_all(header.as_bytes())?;
    for x in data {
        f.write_all(&x.to_le_bytes())?;
    }
    f.flush()
}

fn time_faer(w: &Workload, threads: usize) -> (f64, Vec<f64>) {
    let t0 = Instant::now();
    let (v, u) = eigendecompose(&w.expansion.hessian, w.expansion.dim, threads).unwrap();
    let t = t0.elapsed().as_secs_f64();
    black_box(u);
    (t, v)
}

/// One `numpy.linalg.eigh` timing (seconds) on `matrix` with `threads` BLAS threads, and the
/// script's eigenvalue check line.
fn time_numpy(matrix: &Path, evals: &Path, threads: usize) -> Result<(f64, String), String> {
    let script = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("benches/eigh_numpy.py");
    let out = Command::new("python3")
        .arg(&script)
        .arg(matrix)
        .args(["--repeats", "1", "--eigenvalues"])
        .arg(evals)
        .env("OPENBLAS_NUM_THREADS", threads.to_string())
        .env("OMP_NUM_THREADS", threads.to_string())
        .env("MKL_NUM_THREADS", threads.to_string())
        .output()
        .map_err(|e| format!("python3 not available ({e})"))?;
    if !out.status.success() {
        let e = String::from_utf8_lossy(&out.stderr);
        return Err(e.lines().last().unwrap_or("python3 failed").to_string());
    }
    let out = String::from_utf8_lossy(&out.stdout).into_owned();
    let t = out
        .lines()
        .find_map(|l| l.strip_prefix("numpy_eigh_seconds "))
        .and_then(|l| l.split_whitespace().next())
        .and_then(|s| s.parse().ok())
        .ok_or_else(|| format!("unexpected output of eigh_numpy.py: {out}"))?;
    let diff = out.lines().find_map(|l| l.strip_prefix("max_eigenvalue_difference ")).unwrap_or("?");
    Ok((t, diff.to_string()))
}

fn load_average() -> String {
    std::fs::read_to_string("/proc/loadavg")
        .map(|s| s.split_whitespace().take(3).collect::<Vec<_>>().join(" "))
        .unwrap_or_else(|_| "?".into())
}

/// faer vs numpy.linalg.eigh on the same matrix, printed side by side. The runs alternate
/// (faer, numpy, faer, numpy, …) so that both see the same load on a shared machine; the
/// minimum and the median of `ROUNDS` runs are printed.
fn compare_with_numpy(w: &Workload) {
    const ROUNDS: usize = 3;
    let dir = match tempfile::tempdir() {
        Ok(d) => d,
        Err(e) => return println!("modes bench: no temp dir ({e}): numpy comparison skipped"),
    };
    let dim = w.expansion.dim;
    let matrix = dir.path().join("hessian.npy");
    let evals = dir.path().join("faer_eigenvalues.npy");
    let (_, values) = time_faer(w, 1);
    if write_npy(&matrix, &w.expansion.hessian, &[dim, dim]).is_err()
        || write_npy(&evals, &values, &[dim]).is_err()
    {
        return println!("modes bench: cannot write the .npy files: numpy comparison skipped");
    }
    let stats = |mut v: Vec<f64>| {
        v.sort_by(|a, b| a.total_cmp(b));
        (v[0], v[v.len() / 2])
    };
    for threads in [1, 2] {
        let (mut tf, mut tn) = (Vec::new(), Vec::new());
        let mut diff = String::new();
        let load_before = load_average();
        for _ in 0..ROUNDS {
            tf.push(time_faer(w, threads).0);
            match time_numpy(&matrix, &evals, threads) {
                Ok((t, d)) => {
                    tn.push(t);
                    diff = d;
                }
                Err(e) => return println!("modes bench: numpy comparison skipped ({e})"),
            }
        }
        let ((f_min, f_med), (n_min, n_med)) = (stats(tf), stats(tn));
        println!(
            "modes bench: {dim}×{dim} EVD with eigenvectors, {threads} thread(s), {ROUNDS} alternating runs \
             (load average {load_before} → {}): faer 0.24 min {f_min:.3} s median {f_med:.3} s; \
             numpy.linalg.eigh (dsyevd) min {n_min:.3} s median {n_med:.3} s; \
             faer/numpy = {:.2} (min), {:.2} (median); max |Δλ| = {diff}",
            load_average(),
            f_min / n_min,
            f_med / n_med
        );
    }
}

fn eigendecomposition(c: &mut Criterion) {
    let Some(w) = workload() else { return };
    if one_shots_wanted() {
        compare_with_numpy(w);
    }
    let dim = w.expansion.dim;
    let mut group = c.benchmark_group("eigendecomposition");
    group
        .sample_size(10)
        .sampling_mode(SamplingMode::Flat)
        .warm_up_time(Duration::from_millis(100))
        .measurement_time(Duration::from_secs(10));
    for (name, threads) in [("faer_seq_n2312", 1), ("faer_2threads_n2312", 2)] {
        group.bench_function(name, |b| {
            b.iter(|| black_box(eigendecompose(black_box(&w.expansion.hessian), dim, threads).unwrap()))
        });
    }
    group.measurement_time(Duration::from_secs(2));
    group.bench_function("assemble_n1156", |b| {
        b.iter(|| black_box(HarmonicExpansion::new(black_box(&w.minimum), w.potential, Rattlers::Keep)))
    });
    group.finish();
}

criterion_group!(benches, eigendecomposition);
criterion_main!(benches);
