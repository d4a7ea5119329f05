//! Drive speed on a fresh packing: `cargo run --release -p kappa-sim --example drive_speed -- N STEPS THREADS [KERNEL]`.
//! KAPPA_STATE=FILE caches the packing (JSON); prints wall and thread-CPU time per particle-step.
// As the `kappa` binary: large arrays on transparent huge pages.
#[global_allocator]
static ALLOC: kappa_sim::alloc::HugePages = kappa_sim::alloc::HugePages;

fn main() {
    let a: Vec<String> = std::env::args().collect();
    let n: usize = a.get(1).map_or(10000, |v| v.parse().unwrap());
    let steps: u64 = a.get(2).map_or(2000, |v| v.parse().unwrap());
    let threads: usize = a.get(3).map_or(1, |v| v.parse().unwrap());
    let kernel = match a.get(4).map(String::as_str) {
        Some("portable") => kappa_sim::Kernel::Portable,
        Some("avx2") => kappa_sim::Kernel::Avx2,
        Some("avx512") => kappa_sim::Kernel::Avx512,
        _ => kappa_sim::Kernel::detect(),
    };
    let state = match std::env::var("KAPPA_STATE") {
        Ok(path) if std::path::Path::new(&path).exists() => serde_json::from_str(&std::fs::read_to_string(&path).unwrap()).unwrap(),
        Ok(path) => {
            let s = kappa_sim::bench_packing(n, 0.88).unwrap();
            std::fs::write(&path, serde_json::to_string(&s).unwrap()).unwrap();
            s
        }
        Err(_) => kappa_sim::bench_packing(n, 0.88).unwrap(),
    };
    let n = state.len();
    {
        let mut sim = kappa_sim::Simulation::new(state.clone(), kappa_sim::SimParams::default()).unwrap();
        sim.setup_forces().unwrap();
        eprintln!("memory: {} bytes per disk", sim.memory_bytes() / n);
        eprintln!("  {}", kappa_sim::bench::memory_summary(&sim));
    }
    let reps: usize = std::env::var("REPS").ok().map_or(3, |v| v.parse().unwrap());
    for _ in 0..reps {
        let params = kappa_sim::SimParams {
            parallel_min_disks: if threads <= 1 { usize::MAX } else { 4096 },
            ..Default::default()
        };
        let r = kappa_sim::bench::bench_state_with(state.clone(), params, steps, threads, kernel).unwrap();
        println!(
            "n {} kernel {} wall {:.2} ns cpu {:.2} ns per particle-step",
            n,
            kernel.name(),
            r.seconds / (n as f64 * steps as f64) * 1e9,
            r.cpu_seconds / (n as f64 * steps as f64) * 1e9
        );
    }
}
