//! kappa's and LAMMPS's speed on the same state: the drive phase of one packing, timed in
//! kappa (`kappa_sim::bench_state`) and in LAMMPS (the exported data file and a dump-free deck,
//! `kappa_lammps::runner::bench_lammps`), median of `--repeats` runs each, with the ratio.
//!
//! `cargo run --release -p kappa-lammps --example bench_compare -- --n 10000 --phi 0.88
//!  --steps 2000 --repeats 5 [--threads 1] [--procs 1] [--dir DIR] [--json]`
//!
//! Both drive `r_in = r0 - 0.1 sin(2 pi t / (1000 dt))` with dt = 1e-3 and kappa's default
//! force field; the LAMMPS rate is its `Loop time` (setup excluded), kappa's the drive loop's.

use std::path::PathBuf;

use kappa_lammps::runner::{bench_lammps, find_lmp};
use kappa_lammps::state::{DeckDrive, deck_of, disks_of};
use kappa_lammps::{DataFile, DeckRun};
use kappa_sim::{SimParams, bench_packing, bench_state};

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    let m = v.len() / 2;
    if v.len() % 2 == 1 { v[m] } else { 0.5 * (v[m - 1] + v[m]) }
}

fn main() {
    let mut n = 10_000usize;
    let mut phi = 0.88f64;
    let mut steps = 2000u64;
    let mut repeats = 5usize;
    let mut threads = 1usize;
    let mut procs = 1u32;
    let mut json = false;
    let mut dir = std::env::temp_dir().join(format!("kappa-bench-compare-{}", std::process::id()));
    let mut args = std::env::args().skip(1);
    while let Some(flag) = args.next() {
        let mut value = || args.next().unwrap_or_else(|| panic!("{flag} needs a value"));
        match flag.as_str() {
            "--n" => n = value().parse().expect("--n: an integer"),
            "--phi" => phi = value().parse().expect("--phi: a number"),
            "--steps" => steps = value().parse().expect("--steps: an integer"),
            "--repeats" => repeats = value().parse().expect("--repeats: an integer"),
            "--threads" => threads = value().parse().expect("--threads: an integer"),
            "--procs" => procs = value().parse().expect("--procs: an integer"),
            "--dir" => dir = PathBuf::from(value()),
            "--json" => json = true,
            other => panic!("unknown flag {other}; see the example's doc comment"),
        }
    }
    let lmp = find_lmp().expect("lmp not found on PATH (install Debian's lammps) nor in $KAPPA_LMP");

    let t0 = std::time::Instant::now();
    let state = bench_packing(n, phi).expect("kappa prepares the packing");
    eprintln!("packing of {n} disks at phi = {phi}: {:.1} s", t0.elapsed().as_secs_f64());

    let params = SimParams::default();
    let data = DataFile::from_disks(&disks_of(&state), state.r_out, "kappa bench packing").expect("exportable");
    let drive = DeckDrive {
        r_in0: state.r_in,
        delta: 0.1,
        period: 1000.0 * params.dt,
    };
    let deck = deck_of(&params, state.r_out, drive, DeckRun::Bench { steps });

    let mut kappa = Vec::new();
    let mut lammps = Vec::new();
    for r in 0..repeats {
        let k = bench_state(state.clone(), params.clone(), steps, threads).expect("kappa drive");
        let l = bench_lammps(&lmp, &dir, &data, &deck, steps, procs).expect("LAMMPS drive");
        eprintln!(
            "run {}: kappa {:.3e}, LAMMPS {:.3e} particle-steps/s",
            r + 1,
            k.particle_steps_per_s,
            l.particle_steps_per_s()
        );
        kappa.push(k.particle_steps_per_s);
        lammps.push(l.particle_steps_per_s());
    }
    let _ = std::fs::remove_dir_all(&dir);
    let (k, l) = (median(kappa), median(lammps));
    if json {
        println!(
            "{{\"n\": {n}, \"phi\": {phi}, \"steps\": {steps}, \"repeats\": {repeats}, \"threads\": {threads}, \
             \"lammps_procs\": {procs}, \"kappa_particle_steps_per_s\": {k}, \"lammps_particle_steps_per_s\": {l}, \
             \"ratio\": {}}}",
            k / l
        );
    } else {
        println!("n = {n}, phi = {phi}, {steps} steps, median of {repeats}");
        println!("kappa  ({threads} thread(s)): {k:.4e} particle-steps/s");
        println!("LAMMPS ({procs} process(es)): {l:.4e} particle-steps/s");
        println!("ratio kappa / LAMMPS: {:.3}", k / l);
    }
}
