//! Writes a packing as a LAMMPS data file plus a drive deck, and kappa's own forces and states
//! at step 0 and after the drive, for a numerical comparison with `lmp` by hand:
//! `cargo run --release -p kappa-sim --example lammps_check -- N PHI STEPS DIR`.

use kappa_sim::{OscillatingDrive, PackingParams, SimParams, Simulation, State, prepare_packing};
use std::fmt::Write as _;

fn dump(state: &State, path: &str) {
    let mut s = String::new();
    for d in state.sorted_by_id() {
        writeln!(s, "{} {:.17e} {:.17e} {:.17e} {:.17e} {:.17e} {:.17e}", d.id, d.x, d.y, d.vx, d.vy, d.fx, d.fy).unwrap();
    }
    std::fs::write(path, s).unwrap();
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
    let l = state.r_out + 1.0;
    let mut data = format!(
        "kappa packing\n\n{} atoms\n1 atom types\n\n{} {} xlo xhi\n{} {} ylo yhi\n-0.5 0.5 zlo zhi\n\nAtoms # sphere\n\n",
        n, -l, l, -l, l
    );
    for d in state.sorted_by_id() {
        writeln!(data, "{} 1 {:.17e} 1 {:.17e} {:.17e} 0", d.id, 2.0 * d.radius, d.x, d.y).unwrap();
    }
    std::fs::write(format!("{dir}/data.lmp"), data).unwrap();
    let deck = format!(
        "units lj\ndimension 2\natom_style sphere\nboundary f f p\nnewton off\ncomm_modify vel yes\n\
         read_data data.lmp\nset group all mass 1.0\n\
         variable rin0 equal {rin0:.17e}\nvariable delta equal {delta:.17e}\nvariable omega equal {omega:.17e}\n\
         variable period equal 2*PI/v_omega\nvariable rin equal v_rin0-v_delta*sin(2*PI*time/v_period)\n\
         region inner cylinder z 0 0 v_rin INF INF side out units box\n\
         region outer cylinder z 0 0 {rout:.17e} INF INF side in units box\n\
         pair_style gran/hertz/history 2e4 0 500 0 0 0\npair_coeff * *\nneighbor 0.3 bin\ntimestep {dt:.17e}\n\
         fix 1 all wall/gran/region hertz/history 2e4 0 500 0 0 0 region inner\n\
         fix 2 all wall/gran/region hertz/history 2e4 0 500 0 0 0 region outer\n\
         fix 3 all nve/sphere\nfix 4 all viscous 0.9\nfix 5 all enforce2d\n\
         dump 1 all custom {steps} dump.txt id x y vx vy fx fy\ndump_modify 1 format float %.17g sort id\n\
         thermo 100\nrun {steps}\n",
        rin0 = state.r_in,
        rout = state.r_out
    );
    std::fs::write(format!("{dir}/in.drive"), deck).unwrap();
    let drive = OscillatingDrive::from_angular_frequency(state.r_in, delta, omega, dt, 0).unwrap();
    let params = SimParams { dt, ..SimParams::default() };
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
