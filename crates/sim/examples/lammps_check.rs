//! Writes a packing as a LAMMPS data file plus a drive deck (`DIR/state.data`, `DIR/in.kappa`,
//! which dumps `traj.dump`: [`kappa_lammps::write_export`]), and kappa's own forces and states
//! at step 0 and after the drive (`kappa_0.txt`, `kappa_STEPS.txt`, the per-disk table
//! `id x y vx vy fx fy`), for a numerical comparison with `lmp` by hand:
//! `cargo run --release -p kappa-sim --example lammps_check -- N PHI STEPS DIR`.

use kappa_lammps::state::{DeckDrive, deck_of, disks_of, table_of};
use kappa_lammps::{DataFile, DeckParams, DeckRun, write_export};
use kappa_sim::{OscillatingDrive, PackingParams, SimParams, Simulation, State, prepare_packing};

/// kappa's state as the per-disk table `id x y vx vy fx fy` at `path`.
fn dump(state: &State, path: &str) {
    table_of(state).write(path).unwrap();
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let n: usize = args.get(1).map_or(1000, |a| a.parse().unwrap());
    let phi: f64 = args.get(2).map_or(0.88, |a| a.parse().unwrap());
    let steps: u64 = args.get(3).map_or(1000, |a| a.parse().unwrap());
    let dir = args.get(4).cloned().unwrap_or_else(|| "/tmp/lmpcheck".into());
    let (delta, omega, dt) = (0.2, 2.0 * std::f64::consts::PI / 700.0 * 1.3, 1e-3);
    std::fs::create_dir_all(&dir).unwrap();
    let t0 = std::time::Instant::now();
    let mut pp = PackingParams::new(n, phi, 7);
    pp.ftol_final = 1e-6;
    let (mut state, report) = prepare_packing(&pp, &SimParams::default()).unwrap();
    // Inflate the inner wall so that the state is pressed by both walls, far from equilibrium.
    state.r_in += args.get(5).map_or(0.15, |a| a.parse().unwrap());
    eprintln!("packing {:.2}s {:?}", t0.elapsed().as_secs_f64(), report.contacts);
    let params = SimParams { dt, ..SimParams::default() };
    let data = DataFile::from_disks(&disks_of(&state), state.r_out, "kappa packing").unwrap();
    let wall = DeckDrive {
        r_in0: state.r_in,
        delta,
        period: DeckParams::period_of(omega),
    };
    let deck = DeckParams {
        thermo_every: 100,
        ..deck_of(&params, state.r_out, wall, DeckRun::Drive { steps, dump_every: steps })
    };
    write_export(std::path::Path::new(&dir), &data, &deck).unwrap();
    let drive = OscillatingDrive::from_angular_frequency(state.r_in, delta, omega, dt, 0).unwrap();
    if std::env::var_os("KAPPA_TIME").is_some() {
        // Median of 5 timings of the same drive, on 1 thread (sequential path) and 2 threads.
        for threads in [1usize, 2] {
            let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
            let mut rates: Vec<f64> = (0..5)
                .map(|_| {
                    let p = SimParams {
                        parallel_min_disks: if threads == 1 { usize::MAX } else { 4096 },
                        ..params.clone()
                    };
                    let mut sim = Simulation::new(state.clone(), p).unwrap();
                    pool.install(|| {
                        sim.setup_forces().unwrap();
                        let t0 = std::time::Instant::now();
                        drive.run(&mut sim, steps).unwrap();
                        (n as f64 * steps as f64) / t0.elapsed().as_secs_f64()
                    })
                })
                .collect();
            rates.sort_by(|a, b| a.partial_cmp(b).unwrap());
            eprintln!(
                "kappa {threads} thread(s): median {:.3e} particle-steps/s (all {:?})",
                rates[2],
                rates.iter().map(|r| format!("{r:.2e}")).collect::<Vec<_>>()
            );
        }
    }
    let mut sim = Simulation::new(state, params).unwrap();
    sim.setup_forces().unwrap();
    dump(sim.state(), &format!("{dir}/kappa_0.txt"));
    let t0 = std::time::Instant::now();
    drive.run(&mut sim, steps).unwrap();
    eprintln!(
        "drive {:.3}s, {:.3e} particle-steps/s, builds {:?}",
        t0.elapsed().as_secs_f64(),
        (n as f64 * steps as f64) / t0.elapsed().as_secs_f64(),
        sim.neighbor_stats()
    );
    dump(sim.state(), &format!("{dir}/kappa_{steps}.txt"));
}
