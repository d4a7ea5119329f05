//! Speed of the drive phase, for `kappa bench` and the bench harness.

use crate::drive::OscillatingDrive;
use crate::error::{Result, SimError};
use crate::kernel::Kernel;
use crate::packing::{PackingParams, prepare_packing};
use crate::params::SimParams;
use crate::simulation::Simulation;
use crate::state::State;
use serde::{Deserialize, Serialize};
use std::time::Instant;

/// Measured speed of a drive.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct BenchResult {
    /// Number of disks.
    pub n: usize,
    /// Drive steps timed.
    pub steps: u64,
    /// Rayon threads.
    pub threads: usize,
    /// Wall-clock time of the drive steps alone \[s\].
    pub seconds: f64,
    /// `n * steps / seconds`.
    pub particle_steps_per_s: f64,
    /// CPU time of the thread that ran the drive \[s\] (Linux; NaN elsewhere): on one thread,
    /// the time the drive would take on an idle machine, whatever else is running.
    pub cpu_seconds: f64,
    /// Heap memory the simulation holds at the end of the drive \[bytes\]
    /// ([`Simulation::memory_bytes`], on these threads).
    pub memory_bytes: usize,
    /// Neighbour-list rebuilds during the timed steps.
    pub rebuilds: u64,
    /// Wall-clock time of those rebuilds (re-sorts included) \[s\], part of `seconds`.
    pub rebuild_seconds: f64,
}

/// CPU time consumed by the calling thread so far \[s\] (NaN where the kernel does not say).
pub fn thread_cpu_seconds() -> f64 {
    std::fs::read_to_string("/proc/thread-self/schedstat")
        .ok()
        .and_then(|s| s.split_whitespace().next().and_then(|v| v.parse::<f64>().ok()))
        .map_or(f64::NAN, |ns| ns * 1e-9)
}

/// The largest residual force \[force\] of a [`bench_packing`], at every N.
pub const BENCH_FTOL: f64 = 1e-3;

/// A packing for benchmarks: seed 1, the compression's minimizations capped, the last one
/// to max |F| < [`BENCH_FTOL`] at every N, so that every size starts the drive at rest, as
/// a protocol's drive does. (With the last minimization capped at 1000 iterations, as
/// before, the packing of 1e6 disks kept residual forces of 121 against 2.25 at 1e4, and
/// the disks still flying apart in it rebuilt the list three times as often in the drive.)
/// Preparing it takes about 25 minutes at 1e6, seconds up to 1e5.
pub fn bench_packing(n: usize, phi: f64) -> Result<State> {
    let mut p = PackingParams::new(n, phi, 1);
    p.ftol_final = BENCH_FTOL;
    p.compress_max_iter = 200;
    Ok(prepare_packing(&p, &SimParams::default())?.0)
}

/// The file name under which `kappa bench --cache` keeps a [`bench_packing`] (it names the
/// residual, so that packings minimized otherwise are not reused).
pub fn bench_packing_file(n: usize, phi: f64) -> String {
    format!("packing-{n}-{phi}-ftol{BENCH_FTOL:e}.json")
}

/// Times `steps` steps of the drive `r_in = r0 - 0.1 sin(2 pi t / (1000 dt))` on `state` with
/// `threads` rayon threads.
pub fn bench_state(state: State, params: SimParams, steps: u64, threads: usize) -> Result<BenchResult> {
    bench_state_with(state, params, steps, threads, Kernel::detect())
}

/// [`bench_state`] with the given pair kernel.
pub fn bench_state_with(state: State, params: SimParams, steps: u64, threads: usize, kernel: Kernel) -> Result<BenchResult> {
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads.max(1))
        .build()
        .map_err(|e| SimError::ThreadPool {
            threads,
            message: e.to_string(),
        })?;
    let n = state.len();
    let dt = params.dt;
    // One thread: the sequential path (the same bits, without the chunking overhead).
    let params = if threads <= 1 {
        SimParams {
            parallel_min_disks: usize::MAX,
            ..params
        }
    } else {
        params
    };
    let drive = OscillatingDrive::from_period(state.r_in, 0.1, 1000.0 * dt, dt, state.step)?;
    let mut sim = Simulation::new(state, params)?;
    sim.set_kernel(kernel)?;
    pool.install(|| {
        sim.setup_forces()?;
        let (builds0, build_seconds0) = (sim.nl.builds, sim.nl.build_seconds);
        let (t0, c0) = (Instant::now(), thread_cpu_seconds());
        drive.run(&mut sim, steps)?;
        let seconds = t0.elapsed().as_secs_f64();
        let cpu_seconds = thread_cpu_seconds() - c0;
        if std::env::var_os("KAPPA_BENCH_VERBOSE").is_some() {
            eprintln!("neighbour builds, sorts: {:?}, displacement checks {}", sim.neighbor_stats(), sim.nl.checks);
            eprintln!("sweeps of several steps: {:?}; time in builds {:.3} s", sim.sweep_stats(), sim.nl.build_seconds);
            eprintln!("bytes per disk: {}", memory_summary(&sim));
        }
        Ok(BenchResult {
            n,
            steps,
            threads: threads.max(1),
            seconds,
            particle_steps_per_s: n as f64 * steps as f64 / seconds,
            cpu_seconds,
            memory_bytes: sim.memory_bytes(),
            rebuilds: sim.nl.builds - builds0,
            rebuild_seconds: sim.nl.build_seconds - build_seconds0,
        })
    })
}

/// [`Simulation::memory_parts`] per disk, as `name bytes, ...` (one decimal).
pub fn memory_summary(sim: &Simulation) -> String {
    let n = sim.state().len().max(1) as f64;
    let parts: Vec<String> = sim.memory_parts().iter().map(|(name, b)| format!("{name} {:.1}", *b as f64 / n)).collect();
    parts.join(", ")
}

/// Prepares a packing of `n` disks at `phi` and times `steps` drive steps (dt = 1e-3) on
/// `threads` threads.
pub fn bench_drive(n: usize, phi: f64, steps: u64, threads: usize) -> Result<BenchResult> {
    let state = bench_packing(n, phi)?;
    bench_state(state, SimParams::default(), steps, threads)
}

/// FIRE against damped dynamics, from the same state to the same residual.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct RelaxComparison {
    /// Number of disks.
    pub n: usize,
    /// Target `max_i |F_i|` of the elastic forces \[force\].
    pub ftol: f64,
    /// FIRE's force evaluations.
    pub fire_evaluations: u64,
    /// FIRE's wall-clock time \[s\].
    pub fire_seconds: f64,
    /// FIRE's final residual `max_i |F_i|` \[force\].
    pub fire_residual: f64,
    /// Damped dynamics (velocity Verlet with the drive's damping, `fix viscous` and the normal
    /// damping, walls fixed): time steps, one force evaluation each.
    pub damped_steps: u64,
    /// Elastic-force checks of damped dynamics, one evaluation each (every `check_every` steps).
    pub damped_checks: u64,
    /// Damped dynamics' wall-clock time \[s\].
    pub damped_seconds: f64,
    /// Damped dynamics' final elastic residual \[force\].
    pub damped_residual: f64,
    /// Whether damped dynamics reached `ftol` within its step cap.
    pub damped_converged: bool,
}

/// Relaxes `state` with FIRE (default parameters, `ftol`) and, separately, with damped dynamics
/// at time step `params.dt` until the elastic residual is below `ftol` or `max_steps` steps.
pub fn fire_vs_damped(state: State, params: SimParams, ftol: f64, max_steps: u64, check_every: u64) -> Result<RelaxComparison> {
    let n = state.len();
    let mut sim = Simulation::new(state.clone(), params.clone())?;
    let t0 = Instant::now();
    let r = crate::fire::minimize(
        &mut sim,
        &crate::fire::FireParams {
            ftol,
            ..crate::fire::FireParams::default()
        },
    )?;
    let fire_seconds = t0.elapsed().as_secs_f64();
    let mut sim = Simulation::new(state, params)?;
    let r_in = sim.state().r_in;
    let t0 = Instant::now();
    sim.setup_forces()?;
    let (mut steps, mut checks, mut residual) = (0u64, 0u64, f64::INFINITY);
    let check_every = check_every.max(1);
    while steps < max_steps {
        sim.run_steps(check_every.min(max_steps - steps), |_| (r_in, 0.0))?;
        steps += check_every.min(max_steps - steps);
        // The elastic residual at the current positions; the stored (damped) forces are what
        // the next half kick needs, so they are put back.
        let (fx, fy) = (sim.state().fx.clone(), sim.state().fy.clone());
        sim.compute_forces(crate::simulation::ForceMode::Conservative)?;
        residual = sim.state().max_force();
        checks += 1;
        // Not through `state_mut`: the lists stay valid (positions unchanged).
        sim.state.fx = fx;
        sim.state.fy = fy;
        if residual < ftol {
            break;
        }
    }
    Ok(RelaxComparison {
        n,
        ftol,
        fire_evaluations: r.force_evaluations,
        fire_seconds,
        fire_residual: r.max_force,
        damped_steps: steps,
        damped_checks: checks,
        damped_seconds: t0.elapsed().as_secs_f64(),
        damped_residual: residual,
        damped_converged: residual < ftol,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A bench packing is at rest to [`BENCH_FTOL`] (its forces computed afresh), and its
    /// cache file names that tolerance.
    #[test]
    fn a_bench_packing_is_minimized_to_its_tolerance() {
        let state = bench_packing(600, 0.88).unwrap();
        let mut sim = Simulation::new(state, SimParams::default()).unwrap();
        sim.setup_forces().unwrap();
        let st = sim.state();
        let max = (0..st.len()).map(|i| st.fx[i].hypot(st.fy[i])).fold(0.0, f64::max);
        assert!(max < BENCH_FTOL && max > 0.0, "max |F| {max}");
        assert_eq!(bench_packing_file(600, 0.88), "packing-600-0.88-ftol1e-3.json");
    }

    /// The rebuilds counted are those of the timed steps: the run's first step builds the list
    /// (a long run does), and the drive moves the disks enough for more; their time is part of
    /// the drive's.
    #[test]
    fn a_bench_counts_the_rebuilds_of_its_timed_steps() {
        let state = bench_packing(400, 0.85).unwrap();
        let short = bench_state(state.clone(), SimParams::default(), 50, 1).unwrap();
        let long = bench_state(state, SimParams::default(), 3000, 1).unwrap();
        assert_eq!(short.rebuilds, 0, "{short:?}");
        assert_eq!(short.rebuild_seconds, 0.0);
        assert!(long.rebuilds >= 2, "{long:?}");
        assert!(long.rebuild_seconds > 0.0 && long.rebuild_seconds < long.seconds, "{long:?}");
    }
}
