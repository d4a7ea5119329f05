//! FIRE 2.0 (Guénolé et al., Comput. Mater. Sci. 175, 109584 (2020), semi-implicit Euler
//! variant) for disks of unit mass in a fixed periodic box.
//!
//! Kept apart from `kappa_sim::fire` on purpose: that one minimizes a `Simulation` between
//! walls (per-disk masses, a cap on each step's displacement, the neighbour list's drift
//! bound), this one a periodic box of unit masses, and the relaxed moduli stored in results
//! are this algorithm's bits.

use crate::ModuliError;
use crate::cell::CellGrid;
use crate::periodic::{Evaluation, PeriodicDisks};

/// FIRE settings; times in simulation time units.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FireParams {
    /// Stop when the largest force on any disk is below this \[force\].
    pub force_tolerance: f64,
    /// Iteration limit.
    pub max_iterations: usize,
    /// Initial time step \[time\].
    pub dt_start: f64,
    /// Largest time step \[time\].
    pub dt_max: f64,
    /// Smallest time step \[time\].
    pub dt_min: f64,
}

impl FireParams {
    /// Steps scaled to the stiffest contact: `dt_max` is a tenth of `2 pi / sqrt(k_max)`.
    pub fn for_stiffness(force_tolerance: f64, max_iterations: usize, k_max: f64) -> Self {
        let period = 2.0 * std::f64::consts::PI / k_max.sqrt();
        Self {
            force_tolerance,
            max_iterations,
            dt_start: 0.02 * period,
            dt_max: 0.1 * period,
            dt_min: 1e-4 * period,
        }
    }
}

/// How a minimization ended.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FireReport {
    /// Iterations done.
    pub iterations: usize,
    /// Largest residual force \[force\].
    pub max_force: f64,
    /// Whether `max_force < force_tolerance`.
    pub converged: bool,
}

/// The largest `hypot(fx, fy)` over the disks \[force\], with `hypot` (a call into libm) only on
/// the disks whose `fx^2 + fy^2` is within a relative 1e-12 of the largest: the others' norms
/// are smaller (the square is within two roundings of the exact value, `hypot` within one).
// `!(norm2 < floor)` keeps a disk whose square is NaN (hypot(inf, NaN) is inf).
#[allow(clippy::neg_cmp_op_on_partial_ord)]
pub(crate) fn max_force(ev: &Evaluation) -> f64 {
    let norm2 = |(a, b): (&f64, &f64)| a * a + b * b;
    let largest = ev.fx.iter().zip(&ev.fy).map(norm2).fold(0.0, f64::max);
    let floor = largest * (1.0 - 1e-12);
    ev.fx
        .iter()
        .zip(&ev.fy)
        .filter(|&f| !(norm2(f) < floor))
        .map(|(a, b)| a.hypot(*b))
        .fold(0.0, f64::max)
}

/// Minimizes the elastic energy at fixed box; leaves the final evaluation in `ev`.
pub fn minimize(disks: &mut PeriodicDisks, params: &FireParams, grid: &mut CellGrid, ev: &mut Evaluation) -> Result<FireReport, ModuliError> {
    const N_DELAY: usize = 20;
    const F_INC: f64 = 1.1;
    const F_DEC: f64 = 0.5;
    const ALPHA0: f64 = 0.25;
    const F_ALPHA: f64 = 0.99;
    let n = disks.len();
    let mut vx = vec![0.0; n];
    let mut vy = vec![0.0; n];
    let mut dt = params.dt_start;
    let mut alpha = ALPHA0;
    let mut positive = 0usize;
    disks.evaluate(grid, ev)?;
    for it in 0..params.max_iterations {
        let fmax = max_force(ev);
        if fmax < params.force_tolerance {
            // The steps evaluate forces only: the stress and energy of where it stopped.
            disks.evaluate(grid, ev)?;
            return Ok(FireReport {
                iterations: it,
                max_force: fmax,
                converged: true,
            });
        }
        let power: f64 = (0..n).map(|i| ev.fx[i] * vx[i] + ev.fy[i] * vy[i]).sum();
        if power > 0.0 {
            positive += 1;
            if positive > N_DELAY {
                dt = (dt * F_INC).min(params.dt_max);
                alpha *= F_ALPHA;
            }
        } else {
            positive = 0;
            if it >= N_DELAY {
                dt = (dt * F_DEC).max(params.dt_min);
                alpha = ALPHA0;
            }
            // Step back half a step along the velocity that went uphill, then stop.
            for i in 0..n {
                disks.x[i] -= 0.5 * dt * vx[i];
                disks.y[i] -= 0.5 * dt * vy[i];
                vx[i] = 0.0;
                vy[i] = 0.0;
            }
        }
        for i in 0..n {
            vx[i] += dt * ev.fx[i];
            vy[i] += dt * ev.fy[i];
        }
        let vnorm = vx.iter().chain(&vy).map(|v| v * v).sum::<f64>().sqrt();
        let fnorm = ev.fx.iter().chain(&ev.fy).map(|f| f * f).sum::<f64>().sqrt();
        if fnorm > 0.0 {
            let scale = alpha * vnorm / fnorm;
            for i in 0..n {
                vx[i] = (1.0 - alpha) * vx[i] + scale * ev.fx[i];
                vy[i] = (1.0 - alpha) * vy[i] + scale * ev.fy[i];
            }
        }
        for i in 0..n {
            disks.x[i] += dt * vx[i];
            disks.y[i] += dt * vy[i];
        }
        disks.evaluate_forces(grid, ev)?;
    }
    disks.evaluate(grid, ev)?;
    let fmax = max_force(ev);
    Ok(FireReport {
        iterations: params.max_iterations,
        max_force: fmax,
        converged: fmax < params.force_tolerance,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// `max_force` is the largest `hypot` over all disks, bit for bit, with near ties,
    /// zeros, tiny and huge forces.
    #[test]
    fn max_force_is_the_largest_hypot() {
        let mut state = 0x9e37_79b9_7f4a_7c15u64;
        let mut u = || {
            state ^= state << 13;
            state ^= state >> 7;
            state ^= state << 17;
            (state >> 11) as f64 / (1u64 << 53) as f64 - 0.5
        };
        for scale in [0.0, 1e-300, 1e-9, 1.0, 3e5, 1e200] {
            for n in [1, 2, 7, 500] {
                let mut ev = Evaluation::default();
                for _ in 0..n {
                    ev.fx.push(scale * u());
                    ev.fy.push(scale * u());
                }
                // A near tie: the last disk's force, turned.
                if let (Some(&a), Some(&b)) = (ev.fx.last(), ev.fy.last()) {
                    ev.fx.push(b);
                    ev.fy.push(a.next_up());
                }
                let expected = ev.fx.iter().zip(&ev.fy).map(|(a, b)| a.hypot(*b)).fold(0.0, f64::max);
                assert_eq!(max_force(&ev).to_bits(), expected.to_bits(), "scale {scale:e}, {n} disks");
            }
        }
    }
}
