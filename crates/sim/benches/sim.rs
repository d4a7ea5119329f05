//! Bench harness: force pass, neighbour rebuild, full drive step and FIRE iterations at N = 1e3,
//! 1e4, 1e5 (`cargo bench -p kappa-sim`), on one thread, comparable with one LAMMPS process.

use divan::Bencher;
use kappa_sim::{FireParams, OscillatingDrive, SimParams, Simulation, State, bench_packing, minimize};
use std::collections::BTreeMap;
use std::sync::{Mutex, OnceLock};

fn main() {
    divan::main();
}

const SIZES: [usize; 3] = [1_000, 10_000, 100_000];

fn packing(n: usize) -> State {
    static CACHE: OnceLock<Mutex<BTreeMap<usize, State>>> = OnceLock::new();
    let cache = CACHE.get_or_init(|| Mutex::new(BTreeMap::new()));
    let mut map = cache.lock().expect("bench cache");
    map.entry(n).or_insert_with(|| bench_packing(n, 0.88).expect("packing")).clone()
}

fn simulation(n: usize) -> Simulation {
    let mut s = packing(n);
    s.r_in += 0.05;
    // One thread: the sequential path, comparable with one LAMMPS process.
    let params = SimParams {
        parallel_min_disks: usize::MAX,
        ..SimParams::default()
    };
    let mut sim = Simulation::new(s, params).expect("simulation");
    sim.setup_forces().expect("forces");
    sim
}

#[divan::bench(args = SIZES, sample_count = 20)]
fn force_pass(bencher: Bencher, n: usize) {
    let mut sim = simulation(n);
    bencher
        .counter(divan::counter::ItemsCount::new(n))
        .bench_local(|| sim.setup_forces().expect("forces"));
}

#[divan::bench(args = SIZES, sample_count = 20)]
fn neighbor_rebuild(bencher: Bencher, n: usize) {
    let mut sim = simulation(n);
    bencher.counter(divan::counter::ItemsCount::new(n)).bench_local(|| sim.rebuild_neighbors());
}

#[divan::bench(args = SIZES, sample_count = 20)]
fn drive_step(bencher: Bencher, n: usize) {
    let mut sim = simulation(n);
    let dt = sim.params().dt;
    let drive = OscillatingDrive::from_period(sim.state().r_in, 0.1, 1000.0 * dt, dt, 0).expect("drive");
    bencher
        .counter(divan::counter::ItemsCount::new(n))
        .bench_local(|| drive.run(&mut sim, 1).expect("step"));
}

/// 100 FIRE iterations from the packing with the inner wall pushed out by 0.02 (as `kappa bench
/// --fire`), counted per disk and iteration (the minimizer's first and last evaluations are in
/// the time too).
#[divan::bench(args = SIZES, sample_count = 10)]
fn fire_iterations(bencher: Bencher, n: usize) {
    let mut state = packing(n);
    state.r_in += 0.02;
    let params = SimParams {
        parallel_min_disks: usize::MAX,
        ..SimParams::default()
    };
    let fire = FireParams {
        max_iter: 100,
        ..FireParams::default()
    };
    bencher
        .counter(divan::counter::ItemsCount::new(100 * n))
        .with_inputs(|| Simulation::new(state.clone(), params.clone()).expect("simulation"))
        .bench_local_values(|mut sim| minimize(&mut sim, &fire).expect("minimization"));
}
