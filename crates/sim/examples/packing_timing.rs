//! Times packing preparation: `cargo run --release -p kappa-sim --example packing_timing -- N PHI STEP FTOL_COMPRESS FTOL_FINAL`.
use kappa_sim::{PackingParams, SimParams, prepare_packing};
fn main() {
    let a: Vec<String> = std::env::args().collect();
    let n: usize = a.get(1).map_or(1000, |v| v.parse().unwrap());
    let phi: f64 = a.get(2).map_or(0.88, |v| v.parse().unwrap());
    let seed: u64 = a.get(9).map_or(3, |v| v.parse().unwrap());
    let mut p = PackingParams::new(n, phi, seed);
    if let Some(v) = a.get(3) {
        p.phi_step = v.parse().unwrap();
    }
    if let Some(v) = a.get(4) {
        p.ftol_compress = v.parse().unwrap();
    }
    if let Some(v) = a.get(5) {
        p.ftol_final = v.parse().unwrap();
    }
    if let Some(v) = a.get(6) {
        p.fire_dt = v.parse().unwrap();
    }
    if let Some(v) = a.get(7) {
        p.phi_jump = v.parse().unwrap();
    }
    if let Some(v) = a.get(8) {
        p.compress_max_iter = v.parse().unwrap();
    }
    let t = std::time::Instant::now();
    let (_, r) = prepare_packing(&p, &SimParams::default()).unwrap();
    println!("{:.2}s {:?}", t.elapsed().as_secs_f64(), r);
}
