//! Speed of the drive phase, for `kappa bench` and the bench harness.

use crate::drive::OscillatingDrive;
use crate::error::{Result, SimError};
use crate::packing::{PackingParams, prepare_packing};
use crate::params::SimParams;
use crate::simulation::Simulation;
use crate::state::State;
use serde::{Deserialize, Serialize};
use std::time::Instant;

/// Measured speed of a drive.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct BenchResult {
    pub n: usize,
    pub steps: u64,
    pub threads: usize,
    /// Wall-clock time of the drive steps alone \[s\].
    pub seconds: f64,
    /// `n * steps / seconds`.
    pub particle_steps_per_s: f64,
}

/// A packing for benchmarks: seed 1, minimizations capped (speed, not equilibrium, is
/// measured; the contact network is that of a packing at `phi`).
pub fn bench_packing(n: usize, phi: f64) -> Result<State> {
    let mut p = PackingParams::new(n, phi, 1);
    p.ftol_final = 1e-6;
    p.compress_max_iter = 200;
    p.final_max_iter = 1000;
    Ok(prepare_packing(&p, &SimParams::default())?.0)
}

/// Times `steps` steps of the drive `r_in = r0 - 0.1 sin(2 pi t / (1000 dt))` on `state` with
/// `threads` rayon threads.
pub fn bench_state(state: State, params: SimParams, steps: u64, threads: usize) -> Result<BenchResult> {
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
    pool.install(|| {
        sim.setup_forces()?;
        let t0 = Instant::now();
        drive.run(&mut sim, steps)?;
        let seconds = t0.elapsed().as_secs_f64();
        Ok(BenchResult {
            n,
            steps,
            threads: threads.max(1),
            seconds,
            particle_steps_per_s: n as f64 * steps as f64 / seconds,
        })
    })
}

/// Prepares a packing of `n` disks at `phi` and times `steps` drive steps (dt = 1e-3) on
/// `threads` threads.
pub fn bench_drive(n: usize, phi: f64, steps: u64, threads: usize) -> Result<BenchResult> {
    let state = bench_packing(n, phi)?;
    bench_state(state, SimParams::default(), steps, threads)
}
