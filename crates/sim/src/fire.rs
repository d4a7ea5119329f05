//! FIRE 2.0 energy minimization (Guénolé et al., Comput. Mater. Sci. 175, 109584 (2020)), with
//! the walls in place and the conservative forces only (no damping, no drag).
//!
//! Integrator: semi-implicit Euler with the FIRE mixing applied after the velocity update,
//! inertia correction (`x -= dt v / 2`) on an uphill step, an initial delay of `n_delay` steps
//! before `dt` may shrink, and a cap `max_step` on any disk's displacement per iteration (as
//! LAMMPS's `dmax`). All reductions are sequential, in storage order.

use crate::error::{Result, SimError};
use crate::simulation::Simulation;
use serde::{Deserialize, Serialize};

/// FIRE 2.0 parameters. Defaults are the paper's, with `dt_max = 10 dt_init`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FireParams {
    /// Stop when `max_i |F_i| < ftol` \[force\] (default 1e-10).
    pub ftol: f64,
    /// Stop when the relative energy change of one iteration, `|U - U_prev| / (0.5 (|U| +
    /// |U_prev|) + 1e-300)`, is below `etol` (default 0: off).
    pub etol: f64,
    /// Iteration cap (default 1_000_000).
    pub max_iter: u64,
    /// Initial step \[time\] (default 0: use the simulation's `dt`).
    pub dt_init: f64,
    /// `dt_max = dt_max_factor * dt_init` (default 10).
    pub dt_max_factor: f64,
    /// `dt_min = dt_min_factor * dt_init` (default 0.02).
    pub dt_min_factor: f64,
    /// Largest displacement of a disk in one iteration \[length\] (default 0.05).
    pub max_step: f64,
    /// Steps with `P > 0` before `dt` grows, and initial steps before it may shrink (default 20).
    pub n_delay: u64,
    /// Consecutive uphill steps before giving up (default 2000).
    pub n_negative_max: u64,
    /// Initial mixing `alpha_0` (default 0.25).
    pub alpha0: f64,
    /// `dt` growth factor (default 1.1).
    pub f_inc: f64,
    /// `dt` shrink factor (default 0.5).
    pub f_dec: f64,
    /// `alpha` decay factor (default 0.99).
    pub f_alpha: f64,
    /// When > 0, also stop (reason [`StopReason::RoundOff`]) once `max_i |F_i|` is below this
    /// factor times the round-off of the forces themselves
    /// ([`Simulation::force_round_off`], checked every [`ROUND_OFF_CHECK`] iterations): a
    /// tolerance below what double precision resolves at these positions cannot be met, and
    /// the minimizer would spend its `max_iter` hovering at that floor. Default 0: off.
    #[serde(default)]
    pub round_off_factor: f64,
}

/// Iterations between evaluations of the forces' round-off when
/// [`FireParams::round_off_factor`] is on.
pub const ROUND_OFF_CHECK: u64 = 1000;

impl Default for FireParams {
    fn default() -> Self {
        Self {
            ftol: 1e-10,
            etol: 0.0,
            max_iter: 1_000_000,
            dt_init: 0.0,
            dt_max_factor: 10.0,
            dt_min_factor: 0.02,
            max_step: 0.05,
            n_delay: 20,
            n_negative_max: 2000,
            alpha0: 0.25,
            f_inc: 1.1,
            f_dec: 0.5,
            f_alpha: 0.99,
            round_off_factor: 0.0,
        }
    }
}

/// Why the minimizer stopped.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum StopReason {
    /// `max |F| < ftol`.
    ForceTolerance,
    /// Relative energy change below `etol`.
    EnergyTolerance,
    /// `max_iter` reached.
    MaxIterations,
    /// `n_negative_max` consecutive uphill steps.
    Stalled,
    /// `max |F|` below [`FireParams::round_off_factor`] times the forces' round-off: the
    /// state is an equilibrium to within what double precision resolves.
    RoundOff,
}

/// What the minimizer did.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct FireReport {
    pub iterations: u64,
    pub force_evaluations: u64,
    /// `max_i |F_i|` at the end \[force\].
    pub max_force: f64,
    /// Elastic energy at the end \[energy\].
    pub energy: f64,
    /// Relative energy change of the last iteration (NaN when `etol` is off and the energy was
    /// not tracked).
    pub relative_energy_change: f64,
    pub reason: StopReason,
}

impl FireReport {
    /// True when a tolerance (not a cap) stopped the minimizer; reaching the forces'
    /// round-off ([`StopReason::RoundOff`]) counts.
    pub fn converged(&self) -> bool {
        matches!(self.reason, StopReason::ForceTolerance | StopReason::EnergyTolerance | StopReason::RoundOff)
    }
}

fn max_force(sim: &Simulation) -> f64 {
    let st = &sim.state;
    let mut m2 = 0.0f64;
    for i in 0..st.len() {
        m2 = m2.max(st.fx[i] * st.fx[i] + st.fy[i] * st.fy[i]);
    }
    m2.sqrt()
}

/// Minimizes the elastic energy at fixed walls. On return the velocities are zero and the
/// stored forces are those of the final positions (at rest they are the full forces too).
pub fn minimize(sim: &mut Simulation, p: &FireParams) -> Result<FireReport> {
    for (name, value) in [
        ("ftol", p.ftol),
        ("etol", p.etol),
        ("max_step", p.max_step),
        ("dt_init", p.dt_init),
        ("round_off_factor", p.round_off_factor),
    ] {
        if !(value.is_finite() && value >= 0.0) {
            return Err(SimError::BadParam {
                name,
                value,
                valid: "must be finite and >= 0",
            });
        }
    }
    let dt_init = if p.dt_init > 0.0 { p.dt_init } else { sim.params.dt };
    let dt_max = p.dt_max_factor * dt_init;
    let dt_min = p.dt_min_factor * dt_init;
    let use_energy = p.etol > 0.0;
    let n = sim.state.len();
    sim.state.zero_velocities();

    let mut energy = sim.compute_conservative(use_energy)?;
    let mut evals = 1u64;
    let mut fmax = max_force(sim);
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
        let mut power = 0.0;
        for i in 0..n {
            let v = &st.pv[i].0;
            power += st.fx[i] * v[2] + st.fy[i] * v[3];
        }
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
            for d in &mut st.pv[..n] {
                let d = &mut d.0;
                d[0] -= 0.5 * dt * d[2];
                d[1] -= 0.5 * dt * d[3];
                d[2] = 0.0;
                d[3] = 0.0;
            }
        }
        // Semi-implicit Euler, then FIRE mixing with the updated velocity.
        let (mut vv, mut ff) = (0.0, 0.0);
        for i in 0..n {
            let inv_m = 1.0 / st.mass(i);
            let d = &mut st.pv[i].0;
            d[2] += dt * st.fx[i] * inv_m;
            d[3] += dt * st.fy[i] * inv_m;
            vv += d[2] * d[2] + d[3] * d[3];
            ff += st.fx[i] * st.fx[i] + st.fy[i] * st.fy[i];
        }
        let mix = if ff > 0.0 { alpha * (vv / ff).sqrt() } else { 0.0 };
        let keep = 1.0 - alpha;
        let mut v2max = 0.0f64;
        for i in 0..n {
            let d = &mut st.pv[i].0;
            d[2] = keep * d[2] + mix * st.fx[i];
            d[3] = keep * d[3] + mix * st.fy[i];
            v2max = v2max.max(d[2] * d[2] + d[3] * d[3]);
        }
        let vmax = v2max.sqrt();
        let dtx = if vmax * dt > p.max_step { p.max_step / vmax } else { dt };
        for d in &mut st.pv[..n] {
            let d = &mut d.0;
            d[0] += dtx * d[2];
            d[1] += dtx * d[3];
        }
        let previous = energy;
        energy = sim.compute_conservative(use_energy)?;
        evals += 1;
        fmax = max_force(sim);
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
        fmax = max_force(sim);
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
