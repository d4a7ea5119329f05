//! FIRE's cost per disk and iteration on a cached bench packing (inner wall pushed out by 0.02,
//! as `kappa bench --fire`), capped at a number of iterations:
//! `cargo run --release -p kappa-sim --example fire_speed -- N ITERATIONS THREADS [DIR]`, where
//! DIR (default /tmp/packings) holds `packing-N-0.88-ftol1e-3.json` (`kappa bench --cache DIR` writes
//! it). Prints three runs, each with its final residual and energy (the same bits every run).
// As the `kappa` binary: large arrays on transparent huge pages.
#[global_allocator]
static ALLOC: kappa_sim::alloc::HugePages = kappa_sim::alloc::HugePages;

fn main() {
    let a: Vec<String> = std::env::args().collect();
    let n: usize = a.get(1).map_or(10_000, |v| v.parse().expect("N"));
    let iterations: u64 = a.get(2).map_or(3000, |v| v.parse().expect("ITERATIONS"));
    let threads: usize = a.get(3).map_or(1, |v| v.parse().expect("THREADS"));
    let dir = a.get(4).map_or("/tmp/packings", String::as_str);
    let path = format!("{dir}/{}", kappa_sim::bench_packing_file(n, 0.88));
    let text = std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{path}: {e}"));
    let state: kappa_sim::State = serde_json::from_str(&text).expect("a cached bench packing");
    let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().expect("a thread pool");
    pool.install(|| {
        for _ in 0..3 {
            let mut s = state.clone();
            s.r_in += 0.02;
            let mut sim = kappa_sim::Simulation::new(s, kappa_sim::SimParams::default()).expect("a valid packing");
            let fire = kappa_sim::FireParams {
                max_iter: iterations,
                ..Default::default()
            };
            let t = std::time::Instant::now();
            let r = kappa_sim::minimize(&mut sim, &fire).expect("a minimization");
            let seconds = t.elapsed().as_secs_f64();
            println!(
                "N = {n}, {threads} thread(s): {:.2} ns per disk and iteration ({} iterations, max |F| {:e}, energy {:e})",
                seconds / (r.iterations as f64 * n as f64) * 1e9,
                r.iterations,
                r.max_force,
                r.energy
            );
        }
    });
}
