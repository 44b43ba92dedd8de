//! The floor of the harmonic pair kernel on this core: the throughput of the one square root and
//! the one division every pair needs (`r = √r²`, `1/r`), in the widest vectors the core has,
//! on independent data (no gathers, no scatters, nothing else), against the kernel's measured
//! time per listed pair (docs/benchmarks.md, "Where the overdamped step's time goes").
//!
//! `cargo run --release --example divider_peak`

use std::time::Instant;

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f")]
unsafe fn sqrt_div_avx512(rounds: usize) -> f64 {
    use std::arch::x86_64::*;
    // 16 independent chains of 8 lanes (12 of 4 below), so latency is hidden and throughput decides
    let mut acc = [_mm512_set1_pd(std::hint::black_box(2.0)); 16];
    let one = _mm512_set1_pd(1.0);
    let tiny = _mm512_set1_pd(1e-300);
    for _ in 0..std::hint::black_box(rounds) {
        for a in acc.iter_mut() {
            let r = _mm512_sqrt_pd(*a);
            *a = _mm512_add_pd(_mm512_div_pd(one, r), _mm512_add_pd(one, tiny));
        }
    }
    acc.iter().map(|a| _mm512_reduce_add_pd(*a)).sum()
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
unsafe fn sqrt_div_avx2(rounds: usize) -> f64 {
    use std::arch::x86_64::*;
    let mut acc = [_mm256_set1_pd(std::hint::black_box(2.0)); 12];
    let one = _mm256_set1_pd(1.0);
    let tiny = _mm256_set1_pd(1e-300);
    for _ in 0..std::hint::black_box(rounds) {
        for a in acc.iter_mut() {
            let r = _mm256_sqrt_pd(*a);
            *a = _mm256_add_pd(_mm256_div_pd(one, r), _mm256_add_pd(one, tiny));
        }
    }
    let mut out = [0.0; 4];
    let mut s = 0.0;
    for a in acc {
        _mm256_storeu_pd(out.as_mut_ptr(), a);
        s += out.iter().sum::<f64>();
    }
    s
}

fn main() {
    let rounds = std::hint::black_box(2_000_000);
    #[cfg(target_arch = "x86_64")]
    {
        let run = |name: &str, chains: usize, lanes: usize, f: &dyn Fn() -> f64| {
            let best = (0..5)
                .map(|_| {
                    let t = Instant::now();
                    std::hint::black_box(f());
                    t.elapsed().as_secs_f64()
                })
                .fold(f64::INFINITY, f64::min);
            let pairs = (rounds * chains * lanes) as f64;
            println!(
                "{name}: {:.3} ns per sqrt + division (one pair), {:.0} M pairs/s",
                best / pairs * 1e9,
                pairs / best / 1e6
            );
        };
        if is_x86_feature_detected!("avx512f") {
            run("avx512", 16, 8, &|| unsafe { sqrt_div_avx512(rounds) });
        }
        if is_x86_feature_detected!("avx2") {
            run("avx2", 12, 4, &|| unsafe { sqrt_div_avx2(rounds) });
        }
    }
    println!(
        "{}",
        std::process::Command::new("uptime")
            .output()
            .map_or(String::new(), |o| String::from_utf8_lossy(&o.stdout).trim().to_string())
    );
}
