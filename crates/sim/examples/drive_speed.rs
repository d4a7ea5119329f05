//! Drive speed on a fresh packing: `cargo run --release -p kappa-sim --example drive_speed -- N STEPS THREADS`.
fn main() {
    let a: Vec<String> = std::env::args().collect();
    let n: usize = a.get(1).map_or(10000, |v| v.parse().unwrap());
    let steps: u64 = a.get(2).map_or(2000, |v| v.parse().unwrap());
    let threads: usize = a.get(3).map_or(1, |v| v.parse().unwrap());
    // KAPPA_STATE=FILE: load the packing from FILE (JSON) if it exists, else make and save it.
    let state = match std::env::var("KAPPA_STATE") {
        Ok(path) if std::path::Path::new(&path).exists() => serde_json::from_str(&std::fs::read_to_string(&path).unwrap()).unwrap(),
        Ok(path) => {
            let s = kappa_sim::bench_packing(n, 0.88).unwrap();
            std::fs::write(&path, serde_json::to_string(&s).unwrap()).unwrap();
            s
        }
        Err(_) => kappa_sim::bench_packing(n, 0.88).unwrap(),
    };
    {
        let mut sim = kappa_sim::Simulation::new(state.clone(), kappa_sim::SimParams::default()).unwrap();
        sim.setup_forces().unwrap();
        eprintln!("memory: {} bytes per disk", sim.memory_bytes() / n);
    }
    for _ in 0..3 {
        let seq = std::env::var_os("SEQ").is_some();
        let params = kappa_sim::SimParams {
            parallel_min_disks: if seq { usize::MAX } else { 4096 },
            ..Default::default()
        };
        let r = kappa_sim::bench_state(state.clone(), params, steps, threads).unwrap();
        println!("{}", serde_json::to_string(&r).unwrap());
    }
}
