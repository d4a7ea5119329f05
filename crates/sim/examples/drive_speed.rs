//! Drive speed on a fresh packing: `cargo run --release -p kappa-sim --example drive_speed -- N STEPS THREADS`.
fn main() {
    let a: Vec<String> = std::env::args().collect();
    let n: usize = a.get(1).map_or(10000, |v| v.parse().unwrap());
    let steps: u64 = a.get(2).map_or(2000, |v| v.parse().unwrap());
    let threads: usize = a.get(3).map_or(1, |v| v.parse().unwrap());
    let state = kappa_sim::bench_packing(n, 0.88).unwrap();
    {
        let mut sim = kappa_sim::Simulation::new(state.clone(), kappa_sim::SimParams::default()).unwrap();
        sim.setup_forces().unwrap();
        eprintln!("memory: {} bytes per disk", sim.memory_bytes() / n);
    }
    for _ in 0..3 {
        let seq = std::env::var_os("SEQ").is_some();
        let params = kappa_sim::SimParams { parallel_min_disks: if seq { usize::MAX } else { 4096 }, ..Default::default() };
        let r = kappa_sim::bench_state(state.clone(), params, steps, threads).unwrap();
        println!("{}", serde_json::to_string(&r).unwrap());
    }
}
