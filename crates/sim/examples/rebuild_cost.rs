//! Cost of one neighbour-list rebuild per disk at N = 1e4, 1e5, 1e6 on one thread:
//! `cargo run --release -p kappa-sim --example rebuild_cost -- DIR`, where DIR holds the cached
//! bench packings `packing-N-0.88-ftol1e-3.json` (`kappa bench --scaling --cache DIR` writes them).
use std::time::Instant;

fn main() {
    let dir = std::env::args().nth(1).unwrap_or_else(|| "/tmp/packings".into());
    for n in [10_000usize, 100_000, 1_000_000] {
        let path = format!("{dir}/{}", kappa_sim::bench_packing_file(n, 0.88));
        let Ok(text) = std::fs::read_to_string(&path) else {
            eprintln!("{path}: missing, skipped");
            continue;
        };
        let state: kappa_sim::State = serde_json::from_str(&text).expect("a cached bench packing");
        let params = kappa_sim::SimParams {
            parallel_min_disks: usize::MAX,
            ..Default::default()
        };
        let mut sim = kappa_sim::Simulation::new(state, params).expect("a valid packing");
        sim.setup_forces().expect("forces");
        // No re-sort is due at a fixed step, so each call is one rebuild of the lists.
        let reps = (2_000_000 / n).max(3);
        let t = Instant::now();
        for _ in 0..reps {
            sim.rebuild_neighbors();
        }
        let seconds = t.elapsed().as_secs_f64() / reps as f64;
        println!("N = {n}: {:.1} ns per disk per rebuild", seconds / n as f64 * 1e9);
    }
}
