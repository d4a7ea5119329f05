//! What one packing seed of a campaign costs, on its own, to time from outside (CPU time under
//! `/usr/bin/time` with `RAYON_NUM_THREADS=1`): the moduli box of that seed, as `kappa run`
//! measures it, or the 10,000-disk annulus packing. Prints the results' bits so that two
//! builds can be compared.
//!
//! `cargo run --release -p kappa-moduli --example seed_cost -- moduli SEED`
//! `cargo run --release -p kappa-moduli --example seed_cost -- packing SEED`

use kappa_moduli::{MeasureParams, affine_moduli, measure_moduli, random_packing};
use kappa_sim::{PackingParams, SimParams, prepare_packing};

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let usage = "usage: seed_cost (moduli | packing) SEED";
    let (Some(what), Some(seed)) = (args.first(), args.get(1).and_then(|s| s.parse::<u64>().ok())) else {
        eprintln!("{usage}");
        std::process::exit(2);
    };
    match what.as_str() {
        "moduli" => {
            let mut disks = random_packing(2000, 0.88, (0.5, 0.7), 2e4, seed ^ 0x4d4f_4455_4c49_0000).expect("a valid box");
            let m = measure_moduli(&mut disks, &MeasureParams::default()).expect("the box's moduli");
            let a = affine_moduli(&disks).expect("the affine moduli");
            // A digest of the relaxed positions: any change of a minimization's bits shows.
            let digest = disks
                .x
                .iter()
                .chain(&disks.y)
                .fold(0u64, |h, v| (h ^ v.to_bits()).wrapping_mul(0x100_0000_01b3));
            println!(
                "relaxed c_d {:016x} lambda {:016x} mu {:016x} ({} {} {})",
                m.c_d.to_bits(),
                m.lambda.to_bits(),
                m.mu.to_bits(),
                m.c_d,
                m.lambda,
                m.mu
            );
            println!(
                "affine  c_d {:016x} lambda {:016x} mu {:016x}",
                a.c_d.to_bits(),
                a.lambda.to_bits(),
                a.mu.to_bits()
            );
            println!("positions {digest:016x}");
        }
        "packing" => {
            let (state, report) = prepare_packing(&PackingParams::new(10000, 0.88, seed), &SimParams::default()).expect("the packing");
            let digest = state
                .fx
                .iter()
                .chain(&state.radius)
                .fold(0u64, |h, v| (h ^ v.to_bits()).wrapping_mul(0x100_0000_01b3));
            println!("packing {} disks, final forces {digest:016x}, {report:?}", state.radius.len());
        }
        _ => {
            eprintln!("{usage}");
            std::process::exit(2);
        }
    }
}
