//! The minimizer as it was before its passes were fused (four passes over the disks per
//! iteration, in the order of the FIRE 2.0 paper's algorithm), kept as the reference the fused
//! one must give the bits of (`fire::tests`).

use super::{FireParams, FireReport, ROUND_OFF_CHECK, StopReason};
use crate::error::Result;
use crate::pass::worst_bits;
use crate::simulation::Simulation;

/// What an iteration needs of the forces just computed, in one pass over the disks:
/// `max_i |F_i|` (NaN when a force is), the power `P = F . v` and `F . F` (both summed in
/// storage order).
fn force_pass(sim: &Simulation) -> (f64, f64, f64) {
    let st = &sim.state;
    let (mut m2, mut power, mut ff) = (0u64, 0.0, 0.0);
    for ((d, &fx), &fy) in st.pv[..st.len()].iter().zip(&st.fx).zip(&st.fy) {
        let v = &d.0;
        m2 = worst_bits(m2, fx * fx + fy * fy);
        power += fx * v[2] + fy * v[3];
        ff += fx * fx + fy * fy;
    }
    (f64::from_bits(m2).sqrt(), power, ff)
}

/// The minimizer of before, with the contract of [`super::minimize`] (its parameters
/// unchecked).
pub(crate) fn minimize(sim: &mut Simulation, p: &FireParams) -> Result<FireReport> {
    let dt_init = if p.dt_init > 0.0 { p.dt_init } else { sim.params.dt };
    let dt_max = p.dt_max_factor * dt_init;
    let dt_min = p.dt_min_factor * dt_init;
    let use_energy = p.etol > 0.0;
    let n = sim.state.len();
    sim.state.zero_velocities();

    let mut energy = sim.compute_conservative(use_energy)?;
    let mut evals = 1u64;
    let (mut fmax, mut power, mut ff) = force_pass(sim);
    // 1 / m when every disk has the same mass (the same number each division would give).
    let inv_uniform = sim.state.uniform_mass().map(|m| 1.0 / m);
    let mut rel = f64::NAN;
    let mut dt = dt_init;
    let mut alpha = p.alpha0;
    let mut n_pos = 0u64;
    let mut n_neg = 0u64;
    let mut reason = if fmax < p.ftol { Some(StopReason::ForceTolerance) } else { None };
    let mut it = 0u64;
    while reason.is_none() {
        if it >= p.max_iter {
            reason = Some(StopReason::MaxIterations);
            break;
        }
        it += 1;
        let st = &mut sim.state;
        // Squared lengths of this iteration's two position updates, for the list's bound.
        let mut drifts = [0.0f64; 2];
        if power > 0.0 {
            n_pos += 1;
            n_neg = 0;
            if n_pos > p.n_delay {
                dt = (dt * p.f_inc).min(dt_max);
                alpha *= p.f_alpha;
            }
        } else {
            n_pos = 0;
            n_neg += 1;
            if n_neg > p.n_negative_max {
                reason = Some(StopReason::Stalled);
                break;
            }
            if it >= p.n_delay && dt * p.f_dec >= dt_min {
                dt *= p.f_dec;
                alpha = p.alpha0;
            }
            let mut worst = 0u64;
            for d in &mut st.pv[..n] {
                let d = &mut d.0;
                let (dx, dy) = (0.5 * dt * d[2], 0.5 * dt * d[3]);
                d[0] -= dx;
                d[1] -= dy;
                d[2] = 0.0;
                d[3] = 0.0;
                worst = worst_bits(worst, dx * dx + dy * dy);
            }
            drifts[0] = f64::from_bits(worst);
        }
        // Semi-implicit Euler, then FIRE mixing with the updated velocity.
        let mut vv = 0.0;
        // (Two loops: one with a per-disk mass, taken in the loop, ran 4% slower at 1e4.)
        match inv_uniform {
            Some(inv_m) => {
                for ((d, &fx), &fy) in st.pv[..n].iter_mut().zip(&st.fx).zip(&st.fy) {
                    let d = &mut d.0;
                    d[2] += dt * fx * inv_m;
                    d[3] += dt * fy * inv_m;
                    vv += d[2] * d[2] + d[3] * d[3];
                }
            }
            None => {
                for i in 0..n {
                    let inv_m = 1.0 / st.mass(i);
                    let d = &mut st.pv[i].0;
                    d[2] += dt * st.fx[i] * inv_m;
                    d[3] += dt * st.fy[i] * inv_m;
                    vv += d[2] * d[2] + d[3] * d[3];
                }
            }
        }
        let mix = if ff > 0.0 { alpha * (vv / ff).sqrt() } else { 0.0 };
        let keep = 1.0 - alpha;
        let mut v2max = 0u64;
        for ((d, &fx), &fy) in st.pv[..n].iter_mut().zip(&st.fx).zip(&st.fy) {
            let d = &mut d.0;
            d[2] = keep * d[2] + mix * fx;
            d[3] = keep * d[3] + mix * fy;
            v2max = worst_bits(v2max, d[2] * d[2] + d[3] * d[3]);
        }
        let vmax = f64::from_bits(v2max).sqrt();
        let dtx = if vmax * dt > p.max_step { p.max_step / vmax } else { dt };
        let mut worst = 0u64;
        for d in &mut st.pv[..n] {
            let d = &mut d.0;
            let (dx, dy) = (dtx * d[2], dtx * d[3]);
            d[0] += dx;
            d[1] += dy;
            worst = worst_bits(worst, dx * dx + dy * dy);
        }
        drifts[1] = f64::from_bits(worst);
        let previous = energy;
        energy = sim.compute_conservative_after(use_energy, drifts)?;
        evals += 1;
        (fmax, power, ff) = force_pass(sim);
        if fmax < p.ftol {
            reason = Some(StopReason::ForceTolerance);
        } else if p.round_off_factor > 0.0 && it.is_multiple_of(ROUND_OFF_CHECK) && fmax < p.round_off_factor * sim.force_round_off()? {
            reason = Some(StopReason::RoundOff);
        } else if use_energy {
            let change = (energy - previous).abs() / (0.5 * (energy.abs() + previous.abs()) + 1e-300);
            rel = change;
            if change < p.etol {
                reason = Some(StopReason::EnergyTolerance);
            }
        }
    }
    sim.state.zero_velocities();
    if !use_energy {
        energy = sim.compute_conservative(true)?;
        evals += 1;
        fmax = force_pass(sim).0;
    }
    Ok(FireReport {
        iterations: it,
        force_evaluations: evals,
        max_force: fmax,
        energy,
        relative_energy_change: rel,
        reason: reason.unwrap_or(StopReason::MaxIterations),
    })
}
