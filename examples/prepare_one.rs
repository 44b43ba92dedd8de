use jamrheo::protocol::prepare::{prepare, PrepareParameters};
fn main() {
    let args: Vec<String> = std::env::args().collect();
    let n: usize = args[1].parse().unwrap();
    let seed: u64 = args[2].parse().unwrap();
    let t = std::time::Instant::now();
    let s = prepare(PrepareParameters::paper(n, seed, vec![1e-3, -1e-3, 1e-2])).unwrap();
    let iters: u64 = s.path.iter().map(|p| p.iterations).sum();
    println!("N={n} seed={seed} phi_j={:.6} steps={} iters={} time={:.2?}", s.phi_j, s.path.len(), iters, t.elapsed());
    for st in ["Start","Compression","Decompression","Offset"] {
        let v: Vec<_> = s.path.iter().filter(|p| format!("{:?}", p.stage) == st).collect();
        let it: u64 = v.iter().map(|p| p.iterations).sum();
        println!("{st}: {} steps {} iters", v.len(), it);
    }
    let near: Vec<_> = s.path.iter().filter(|p| format!("{:?}", p.stage) == "Decompression").rev().take(5).map(|p| (p.phi, p.energy_per_particle, p.iterations)).collect();
    println!("{near:?}");
    let mut inter = jamrheo::kernel::Interaction::new(Default::default());
    for p in &s.packings {
        let o = inter.observables(&p.configuration);
        println!("dphi={} {:?}", p.dphi, o);
    }
}
#[allow(dead_code)]
fn unused() {}
