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
pub(crate) fn max_force(ev: &Evaluation) -> f64 {
    let largest = ev.fx.iter().zip(&ev.fy).map(|(a, b)| a * a + b * b).fold(0.0, f64::max);
    max_force_near(ev, largest)
}

/// [`max_force`] given the largest `fx^2 + fy^2`.
// `!(norm2 < floor)` keeps a disk whose square is NaN (hypot(inf, NaN) is inf).
#[allow(clippy::neg_cmp_op_on_partial_ord)]
fn max_force_near(ev: &Evaluation, largest: f64) -> f64 {
    let floor = largest * (1.0 - 1e-12);
    ev.fx
        .iter()
        .zip(&ev.fy)
        .filter(|&(a, b)| !(a * a + b * b < floor))
        .map(|(a, b)| a.hypot(*b))
        .fold(0.0, f64::max)
}

// FIRE's sums over the disks, fused into three passes. Each sum keeps its own order (that of
// `Iterator::sum`, from -0.0, over x then y), so the bits are the separate passes'; a pass
// carries several independent sums, which the CPU adds side by side instead of one after
// another.

/// After an evaluation: the largest `fx^2 + fy^2` (for [`max_force`]), the power
/// `sum_i f_i . v_i`, and `sum_i fx_i^2`, the x half of `|F|^2`. The largest is kept in four
/// running maxima, one per disk modulo 4: no square is `-0.0` and a NaN is skipped as
/// `f64::max` skips it, so the maximum of the squares does not depend on their order.
fn forces_pass(fx: &[f64], fy: &[f64], vx: &[f64], vy: &[f64]) -> (f64, f64, f64) {
    let (mut largest, mut power, mut fx2) = ([0.0; 4], -0.0, -0.0);
    for (k, (((fx, fy), vx), vy)) in fx.iter().zip(fy).zip(vx).zip(vy).enumerate() {
        let norm2 = fx * fx + fy * fy;
        let m = &mut largest[k % 4];
        if norm2 > *m {
            *m = norm2;
        }
        power += fx * vx + fy * vy;
        fx2 += fx * fx;
    }
    (largest.into_iter().fold(0.0, f64::max), power, fx2)
}

/// The velocity step `v += dt f`, with the x half of `|v|^2` after it and the y half of
/// `|F|^2` (continuing `fx2`).
fn kick_pass(dt: f64, fx: &[f64], fy: &[f64], vx: &mut [f64], vy: &mut [f64], fx2: f64) -> (f64, f64) {
    let (mut vx2, mut f2) = (-0.0, fx2);
    for (((fx, fy), vx), vy) in fx.iter().zip(fy).zip(vx.iter_mut()).zip(vy.iter_mut()) {
        *vx += dt * fx;
        *vy += dt * fy;
        vx2 += *vx * *vx;
        f2 += fy * fy;
    }
    (vx2, f2)
}

/// `|v|^2`, from its x half.
fn velocity_norm2(vx2: f64, vy: &[f64]) -> f64 {
    vy.iter().fold(vx2, |sum, v| sum + v * v)
}

/// FIRE's mixing `v = (1 - alpha) v + scale f` (none when `mix` is `None`) and the position
/// step `x += dt v`.
fn drift_pass(dt: f64, mix: Option<(f64, f64)>, f: (&[f64], &[f64]), v: (&mut [f64], &mut [f64]), x: (&mut [f64], &mut [f64])) {
    let ((fx, fy), (vx, vy), (x, y)) = (f, v, x);
    match mix {
        Some((alpha, scale)) => {
            for (((((fx, fy), vx), vy), x), y) in fx.iter().zip(fy).zip(vx.iter_mut()).zip(vy.iter_mut()).zip(x.iter_mut()).zip(y.iter_mut()) {
                *vx = (1.0 - alpha) * *vx + scale * fx;
                *vy = (1.0 - alpha) * *vy + scale * fy;
                *x += dt * *vx;
                *y += dt * *vy;
            }
        }
        None => {
            for (((vx, vy), x), y) in vx.iter().zip(vy.iter()).zip(x.iter_mut()).zip(y.iter_mut()) {
                *x += dt * vx;
                *y += dt * vy;
            }
        }
    }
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
        let (largest, power, fx2) = forces_pass(&ev.fx, &ev.fy, &vx, &vy);
        let fmax = max_force_near(ev, largest);
        if fmax < params.force_tolerance {
            // The steps evaluate forces only: the stress and energy of where it stopped.
            disks.evaluate(grid, ev)?;
            return Ok(FireReport {
                iterations: it,
                max_force: fmax,
                converged: true,
            });
        }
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
        let (vx2, f2) = kick_pass(dt, &ev.fx, &ev.fy, &mut vx, &mut vy, fx2);
        let vnorm = velocity_norm2(vx2, &vy).sqrt();
        let fnorm = f2.sqrt();
        let mix = (fnorm > 0.0).then(|| (alpha, alpha * vnorm / fnorm));
        drift_pass(dt, mix, (&ev.fx, &ev.fy), (&mut vx, &mut vy), (&mut disks.x, &mut disks.y));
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

    /// A FIRE step's sums and updates written as separate passes, one sum at a time (as
    /// before the passes were fused): `[largest |F|^2, power, |v|, |F|]`.
    fn separate_passes(dt: f64, alpha: f64, f: (&[f64], &[f64]), v: (&mut [f64], &mut [f64]), x: (&mut [f64], &mut [f64])) -> [f64; 4] {
        let ((fx, fy), (vx, vy), (x, y)) = (f, v, x);
        let n = fx.len();
        let largest = fx.iter().zip(fy).map(|(a, b)| a * a + b * b).fold(0.0, f64::max);
        let power: f64 = (0..n).map(|i| fx[i] * vx[i] + fy[i] * vy[i]).sum();
        for i in 0..n {
            vx[i] += dt * fx[i];
            vy[i] += dt * fy[i];
        }
        let vnorm = vx.iter().chain(vy.iter()).map(|v| v * v).sum::<f64>().sqrt();
        let fnorm = fx.iter().chain(fy).map(|f| f * f).sum::<f64>().sqrt();
        if fnorm > 0.0 {
            let scale = alpha * vnorm / fnorm;
            for i in 0..n {
                vx[i] = (1.0 - alpha) * vx[i] + scale * fx[i];
                vy[i] = (1.0 - alpha) * vy[i] + scale * fy[i];
            }
        }
        for i in 0..n {
            x[i] += dt * vx[i];
            y[i] += dt * vy[i];
        }
        [largest, power, vnorm, fnorm]
    }

    /// The fused passes of [`minimize`] give the separate passes' sums, velocities and
    /// positions bit for bit: for 0 to 2001 disks, with zero, negative-zero, tiny, huge and
    /// NaN forces and velocities.
    #[test]
    fn fused_passes_are_the_separate_passes() {
        let mut state = 0x2545_f491_4f6c_dd1du64;
        let mut u = || {
            state ^= state << 13;
            state ^= state >> 7;
            state ^= state << 17;
            (state >> 11) as f64 / (1u64 << 53) as f64 - 0.5
        };
        let special = [0.0, -0.0, 1e-300, -1e300, 3.0, f64::NAN];
        for n in [0usize, 1, 2, 3, 4, 5, 7, 64, 2001] {
            for case in 0..4 {
                let mut draw = |k: usize| match case {
                    0 => u(),
                    1 => u() * 1e-200,
                    // Exact zeros of both signs among the values.
                    2 => [0.0, -0.0, u()][k % 3],
                    _ => special[k % special.len()] * u().signum(),
                };
                let (fx, fy): (Vec<f64>, Vec<f64>) = (0..n).map(|k| (draw(k), draw(k + 1))).unzip();
                let (vx, vy): (Vec<f64>, Vec<f64>) = (0..n).map(|k| (draw(k + 2), if case == 2 { -0.0 } else { draw(k) })).unzip();
                let (x, y): (Vec<f64>, Vec<f64>) = (0..n).map(|k| (draw(k) * 100.0, draw(k + 5))).unzip();
                let (dt, alpha) = (0.013, 0.21);
                let (mut ax, mut ay, mut avx, mut avy) = (x.clone(), y.clone(), vx.clone(), vy.clone());
                let expected = separate_passes(dt, alpha, (&fx, &fy), (&mut avx, &mut avy), (&mut ax, &mut ay));
                let (mut bx, mut by, mut bvx, mut bvy) = (x, y, vx, vy);
                let (largest, power, fx2) = forces_pass(&fx, &fy, &bvx, &bvy);
                let (vx2, f2) = kick_pass(dt, &fx, &fy, &mut bvx, &mut bvy, fx2);
                let (vnorm, fnorm) = (velocity_norm2(vx2, &bvy).sqrt(), f2.sqrt());
                let mix = (fnorm > 0.0).then(|| (alpha, alpha * vnorm / fnorm));
                drift_pass(dt, mix, (&fx, &fy), (&mut bvx, &mut bvy), (&mut bx, &mut by));
                let bits = |v: &[f64]| v.iter().map(|f| f.to_bits()).collect::<Vec<_>>();
                assert_eq!(bits(&[largest, power, vnorm, fnorm]), bits(&expected), "sums, {n} disks, case {case}");
                for (what, a, b) in [("vx", &avx, &bvx), ("vy", &avy, &bvy), ("x", &ax, &bx), ("y", &ay, &by)] {
                    assert_eq!(bits(a), bits(b), "{what}, {n} disks, case {case}");
                }
            }
        }
    }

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
