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
    /// When > 0 (with [`FireParams::round_off_factor`] on), also stop (reason
    /// [`StopReason::Plateau`]) once this many round-off checks in a row have found `max_i
    /// |F_i|` below [`PLATEAU_WINDOW`] times the forces' round-off and not under
    /// [`PLATEAU_PROGRESS`] of the lowest value of the checks before: the minimizer hovers at a
    /// floor a little above the round-off factor's, where it would otherwise stay until
    /// `max_iter`. Default 0: off.
    #[serde(default)]
    pub plateau_checks: u64,
}

/// How far above the forces' round-off a plateau may lie ([`FireParams::plateau_checks`]):
/// the floors met at N = 10,000 lie at 2 to 3.5 times the estimate.
pub const PLATEAU_WINDOW: f64 = 8.0;

/// A check that finds `max |F|` under this fraction of the lowest of the checks before it has
/// made progress ([`FireParams::plateau_checks`]).
pub const PLATEAU_PROGRESS: f64 = 0.9;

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
            plateau_checks: 0,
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
    /// `max |F|` within [`PLATEAU_WINDOW`] of the forces' round-off without progress for
    /// [`FireParams::plateau_checks`] checks: the state is an equilibrium to within what this
    /// minimizer resolves there.
    Plateau,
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
    /// round-off ([`StopReason::RoundOff`]) or a plateau near it ([`StopReason::Plateau`])
    /// counts.
    pub fn converged(&self) -> bool {
        matches!(
            self.reason,
            StopReason::ForceTolerance | StopReason::EnergyTolerance | StopReason::RoundOff | StopReason::Plateau
        )
    }
}

mod passes;
#[cfg(test)]
mod reference;

use crate::pass::worst_bits;
use passes::{AfterForces, Masses};

/// `max_i |F_i|` of the forces in the state (NaN when a force is).
fn max_force(sim: &Simulation) -> f64 {
    let st = &sim.state;
    let m2 = st.fx.iter().zip(&st.fy).fold(0u64, |m, (&fx, &fy)| worst_bits(m, fx * fx + fy * fy));
    f64::from_bits(m2).sqrt()
}

/// Minimizes the elastic energy at fixed walls. On return the velocities are zero and the
/// stored forces are those of the final positions (at rest they are the full forces too).
///
/// Each iteration's kick is computed with the forces' figures, in the pass after the
/// evaluation, with the step a downhill iteration takes; an uphill iteration (the power `F . v
/// <= 0`, rare) corrects the positions and kicks again from rest (see [`passes`]).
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
    let kernel = sim.kernel();
    sim.state.zero_velocities();
    // 1 / m when every disk has the same mass (the same number each division would give).
    let inv_uniform = sim.state.uniform_mass().map(|m| 1.0 / m);
    // The kick `v' = v + dt F / m` of the coming iteration, one entry per disk (the
    // simulation's buffer, so that a minimization does not allocate).
    let mut kick = std::mem::take(&mut sim.scratch.fire_kick);
    kick.resize(n, [0.0; 2]);
    // The step a downhill iteration takes after `n_pos` downhill ones in a row.
    let downhill_dt = |dt: f64, n_pos: u64| if n_pos + 1 > p.n_delay { (dt * p.f_inc).min(dt_max) } else { dt };
    let after = |sim: &Simulation, dt: f64, kick: &mut [[f64; 2]]| -> AfterForces {
        let st = &sim.state;
        let masses = match inv_uniform {
            Some(inv) => Masses::Uniform(inv),
            None => Masses::PerDisk(st.mass_storage()),
        };
        passes::after_forces(kernel, &st.pv[..n], &st.fx, &st.fy, masses, dt, kick)
    };

    let mut energy = sim.compute_conservative(use_energy)?;
    let mut evals = 1u64;
    let mut rel = f64::NAN;
    let mut dt = dt_init;
    let mut alpha = p.alpha0;
    let mut n_pos = 0u64;
    let mut n_neg = 0u64;
    let mut a = after(sim, downhill_dt(dt, n_pos), &mut kick);
    let mut reason = if a.fmax < p.ftol { Some(StopReason::ForceTolerance) } else { None };
    let mut floor = Floor {
        checks: p.plateau_checks,
        best: f64::INFINITY,
        stale: 0,
    };
    let mut it = 0u64;
    while reason.is_none() {
        if it >= p.max_iter {
            reason = Some(StopReason::MaxIterations);
            break;
        }
        it += 1;
        // Squared lengths of this iteration's two position updates, for the list's bound.
        let mut drifts = [0.0f64; 2];
        if a.power > 0.0 {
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
            let st = &mut sim.state;
            drifts[0] = f64::from_bits(passes::uphill(&mut st.pv[..n], dt));
            // The kick from rest (the forces' figures are the same: the same forces, in order).
            let rest = after(sim, dt, &mut kick);
            (a.vv, a.v2max) = (rest.vv, rest.v2max);
        }
        // FIRE mixing with the kicked velocity, then the step.
        let mix = if a.ff > 0.0 { alpha * (a.vv / a.ff).sqrt() } else { 0.0 };
        let keep = 1.0 - alpha;
        let st = &mut sim.state;
        let (pv, fx, fy) = (&mut st.pv[..n], &st.fx, &st.fy);
        let worst = if passes::step_is_uncapped(keep, a.v2max, mix, a.fmax, dt, p.max_step) {
            passes::mix_and_drift(kernel, pv, fx, fy, &kick, passes::Mixing { keep, mix, dt })
        } else {
            let vmax = f64::from_bits(passes::mix(pv, fx, fy, &kick, keep, mix)).sqrt();
            let dtx = if vmax * dt > p.max_step { p.max_step / vmax } else { dt };
            passes::drift(pv, dtx)
        };
        drifts[1] = f64::from_bits(worst);
        let previous = energy;
        energy = sim.compute_conservative_after(use_energy, drifts)?;
        evals += 1;
        a = after(sim, downhill_dt(dt, n_pos), &mut kick);
        if a.fmax < p.ftol {
            reason = Some(StopReason::ForceTolerance);
        } else if p.round_off_factor > 0.0
            && it.is_multiple_of(ROUND_OFF_CHECK)
            && let Some(stop) = floor.check(a.fmax, p.round_off_factor, sim.force_round_off()?)
        {
            reason = Some(stop);
        } else if use_energy {
            let change = (energy - previous).abs() / (0.5 * (energy.abs() + previous.abs()) + 1e-300);
            rel = change;
            if change < p.etol {
                reason = Some(StopReason::EnergyTolerance);
            }
        }
    }
    sim.scratch.fire_kick = kick;
    let mut fmax = a.fmax;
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

/// The round-off checks' memory: the lowest `max |F|` found at a check, and how many checks
/// in a row have found it near the round-off without progress.
struct Floor {
    checks: u64,
    best: f64,
    stale: u64,
}

impl Floor {
    /// Why to stop at a check that found `fmax` with the forces' round-off `round_off`, if at
    /// all: below `factor` times it, or on a plateau near it ([`FireParams::plateau_checks`]).
    fn check(&mut self, fmax: f64, factor: f64, round_off: f64) -> Option<StopReason> {
        if fmax < factor * round_off {
            return Some(StopReason::RoundOff);
        }
        if self.checks == 0 {
            return None;
        }
        let stale = fmax < PLATEAU_WINDOW * round_off && fmax >= PLATEAU_PROGRESS * self.best;
        self.stale = if stale { self.stale + 1 } else { 0 };
        self.best = self.best.min(fmax);
        (self.stale >= self.checks).then_some(StopReason::Plateau)
    }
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
        let (x, y, radius) = random_overlaps(600, 3);
        let (r_in, r_out, n) = (2.0, 16.0, x.len());
        // Random places at phi = 0.88: overlaps everywhere, so the disks move and the lists
        // are rebuilt many times. Equal masses, and masses by area (each disk's own 1 / m).
        let by_area: Vec<f64> = radius.iter().map(|r| 2.0 * r * r).collect();
        for mass in [vec![1.0; n], by_area] {
            let state = State::at_rest(x.clone(), y.clone(), radius.clone(), mass, r_in, r_out).unwrap();
            check_bounded_checks(&state);
        }
    }

    /// The fused passes give the bits of the four passes of before, with equal masses and
    /// masses by area, through downhill and uphill iterations, steps capped at `max_step` (a
    /// small cap makes most of them capped) and not, with the energy tolerance and the
    /// round-off stop.
    #[test]
    fn the_fused_minimizer_gives_the_bits_of_the_four_passes_of_before() {
        let (x, y, radius) = random_overlaps(600, 7);
        let by_area: Vec<f64> = radius.iter().map(|r| 2.0 * r * r).collect();
        let cases = [
            FireParams {
                ftol: 1e-6,
                max_iter: 4000,
                ..FireParams::default()
            },
            FireParams {
                ftol: 1e-6,
                max_iter: 1500,
                max_step: 2e-4,
                ..FireParams::default()
            },
            FireParams {
                ftol: 0.0,
                etol: 1e-9,
                max_iter: 3000,
                ..FireParams::default()
            },
            FireParams {
                ftol: 1e-14,
                max_iter: 3000,
                round_off_factor: 1e9,
                ..FireParams::default()
            },
        ];
        for mass in [vec![1.0; x.len()], by_area] {
            let state = State::at_rest(x.clone(), y.clone(), radius.clone(), mass, 2.0, 16.0).unwrap();
            for fire in &cases {
                let run = |old: bool| {
                    let mut sim = Simulation::new(
                        state.clone(),
                        SimParams {
                            dt: 2e-4,
                            ..SimParams::default()
                        },
                    )
                    .unwrap();
                    let r = if old { reference::minimize(&mut sim, fire) } else { minimize(&mut sim, fire) }.unwrap();
                    (format!("{r:?}"), format!("{:?}", sim.into_state()))
                };
                let (old, new) = (run(true), run(false));
                assert_eq!(old.0, new.0, "{fire:?}");
                assert!(old.1 == new.1, "the states differ: {fire:?}");
            }
        }
    }

    /// `n` disks of radii 0.5 and 0.7 at random places in the annulus 2 < r < 16: at phi =
    /// 0.88, overlapping everywhere.
    fn random_overlaps(n: usize, seed: u64) -> (Vec<f64>, Vec<f64>, Vec<f64>) {
        let mut rng = crate::rng::Rng::new(seed);
        let (r_in, r_out) = (2.0, 16.0);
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
        (x, y, radius)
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
