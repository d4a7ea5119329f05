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

/// What an iteration needs of the forces just computed, in one pass over the disks:
/// `max_i |F_i|` (NaN when a force is), the power `P = F . v` and `F . F` (both summed in
/// storage order).
fn force_pass(sim: &Simulation) -> (f64, f64, f64) {
    let st = &sim.state;
    let (mut m2, mut power, mut ff) = (0u64, 0.0, 0.0);
    for ((d, &fx), &fy) in st.pv[..st.len()].iter().zip(&st.fx).zip(&st.fy) {
        let v = &d.0;
        m2 = max_bits(m2, fx * fx + fy * fy);
        power += fx * v[2] + fy * v[3];
        ff += fx * fx + fy * fy;
    }
    (f64::from_bits(m2).sqrt(), power, ff)
}

/// The larger of `worst` (bits of a value `>= 0` or NaN) and `x >= 0` or NaN, as bits: an
/// integer max, for `x >= 0` the same as the float's, and a NaN (whose bits exceed every
/// other's) is kept. (`f64::max` drops a NaN, and its fix-up for NaN made it the slowest link
/// of the minimizer's passes.)
#[inline(always)]
fn max_bits(worst: u64, x: f64) -> u64 {
    worst.max(x.to_bits() & !(1u64 << 63))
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
                worst = max_bits(worst, dx * dx + dy * dy);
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
            v2max = max_bits(v2max, d[2] * d[2] + d[3] * d[3]);
        }
        let vmax = f64::from_bits(v2max).sqrt();
        let dtx = if vmax * dt > p.max_step { p.max_step / vmax } else { dt };
        let mut worst = 0u64;
        for d in &mut st.pv[..n] {
            let d = &mut d.0;
            let (dx, dy) = (dtx * d[2], dtx * d[3]);
            d[0] += dx;
            d[1] += dy;
            worst = max_bits(worst, dx * dx + dy * dy);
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::params::SimParams;
    use crate::state::State;

    /// The minimizer computes the displacements for the list only when the bound on them cannot
    /// rule a rebuild out, and that changes nothing: with the displacements computed every
    /// iteration, the same rebuilds, iterations, report and bits.
    #[test]
    fn bounded_list_checks_give_the_bits_of_checks_every_iteration() {
        let mut rng = crate::rng::Rng::new(3);
        let (r_in, r_out, n) = (2.0, 16.0, 600);
        let (mut x, mut y, mut radius) = (Vec::new(), Vec::new(), Vec::new());
        while x.len() < n {
            let (px, py) = ((2.0 * rng.uniform() - 1.0) * r_out, (2.0 * rng.uniform() - 1.0) * r_out);
            let d = px.hypot(py);
            if d > r_in + 0.8 && d < r_out - 0.8 {
                x.push(px);
                y.push(py);
                radius.push(if rng.uniform() < 0.5 { 0.7 } else { 0.5 });
            }
        }
        // Random places at phi = 0.88: overlaps everywhere, so the disks move and the lists
        // are rebuilt many times. Equal masses, and masses by area (each disk's own 1 / m).
        let by_area: Vec<f64> = radius.iter().map(|r| 2.0 * r * r).collect();
        for mass in [vec![1.0; n], by_area] {
            let state = State::at_rest(x.clone(), y.clone(), radius.clone(), mass, r_in, r_out).unwrap();
            check_bounded_checks(&state);
        }
    }

    fn check_bounded_checks(state: &State) {
        let params = SimParams {
            dt: 2e-4,
            ..SimParams::default()
        };
        let run = |exact: bool| {
            let mut sim = Simulation::new(state.clone(), params.clone()).unwrap();
            sim.nl.exact_every_step = exact;
            let fire = FireParams {
                ftol: 1e-6,
                max_iter: 4000,
                ..FireParams::default()
            };
            let r = minimize(&mut sim, &fire).unwrap();
            let stats = (sim.neighbor_stats(), sim.nl.checks);
            (format!("{r:?}"), stats, format!("{:?}", sim.into_state()))
        };
        let (exact, bounded) = (run(true), run(false));
        assert_eq!(exact.0, bounded.0);
        assert_eq!(exact.1.0, bounded.1.0, "builds and sorts");
        assert!(bounded.1.0.0 > 20, "{:?}", bounded.1);
        assert!(bounded.1.1 < exact.1.1 / 2, "checks {} against {}", bounded.1.1, exact.1.1);
        assert_eq!(exact.2, bounded.2);
    }

    /// Two disks that overlap by 0.4 fly apart along a line, so that the bound on the
    /// displacements, a sum of each iteration's largest drifts, is nearly their displacement:
    /// a bound that left out part of a step's drift would fall under it
    /// (`Simulation::ensure_neighbors` asserts the bound in tests).
    #[test]
    fn the_bound_on_the_displacements_holds_when_it_is_tight() {
        let state = State::at_rest(vec![-0.3, 0.3], vec![10.0, 10.0], vec![0.5, 0.5], vec![1.0; 2], 2.0, 30.0).unwrap();
        let mut sim = Simulation::new(
            state,
            SimParams {
                dt: 2e-4,
                ..SimParams::default()
            },
        )
        .unwrap();
        let r = minimize(
            &mut sim,
            &FireParams {
                ftol: 1e-12,
                max_iter: 20_000,
                ..FireParams::default()
            },
        )
        .unwrap();
        let [x0, _] = sim.state().position(0);
        let [x1, _] = sim.state().position(1);
        assert!(x1 - x0 >= 1.0 && r.converged(), "{r:?}, apart by {}", x1 - x0);
        assert!(sim.neighbor_stats().0 > 1, "{:?}", sim.neighbor_stats());
    }
}
