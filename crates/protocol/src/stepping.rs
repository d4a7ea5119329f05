//! How a task's drives advance the simulator: runs of many steps on the simulator's fused
//! multi-step engine ([`OscillatingDrive::run`], what `kappa bench` times), stopping only
//! where an observation is due, or one [`Simulation::step`] at a time (the reference the runs
//! are checked against). Both give the same bits.

use kappa_sim::simulation::{STEPS_PER_SWEEP, SWEEP_MIN_DISKS};
use kappa_sim::{LoadObserver, OscillatingDrive, Result, SimError, SimParams, Simulation, State};

use crate::phase::Phase;

/// The engine of a task's drives. Only speed depends on it, never a bit of the results.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Stepping {
    /// One [`Simulation::step`] per step.
    Single,
    /// Runs of steps ([`Simulation::run_steps`]): up to `steps_per_sweep` steps per sweep
    /// over the disks from `sweep_min_disks` disks on ([`Simulation::set_steps_per_sweep`]).
    Runs {
        /// Steps per sweep (1 to 8; default [`STEPS_PER_SWEEP`]).
        steps_per_sweep: usize,
        /// Fewest disks for more than one step per sweep (default [`SWEEP_MIN_DISKS`]).
        sweep_min_disks: usize,
    },
}

impl Default for Stepping {
    fn default() -> Self {
        Stepping::Runs {
            steps_per_sweep: STEPS_PER_SWEEP,
            sweep_min_disks: SWEEP_MIN_DISKS,
        }
    }
}

impl Stepping {
    /// A simulator of `state` for this engine.
    pub(crate) fn simulation(self, state: State, params: SimParams) -> Result<Simulation> {
        let mut sim = Simulation::new(state, params)?;
        if let Stepping::Runs {
            steps_per_sweep,
            sweep_min_disks,
        } = self
        {
            sim.set_steps_per_sweep(steps_per_sweep, sweep_min_disks)?;
        }
        Ok(sim)
    }
}

/// Who watches a drive: the sink's observation (at the state's step counts that are multiples
/// of `every`) and, when given, each step's wall loads.
pub(crate) struct Watch<'a> {
    pub phase: &'a Phase,
    pub every: Option<u64>,
    pub observe: &'a mut dyn FnMut(&Phase, &Simulation),
    pub loads: Option<LoadObserver<'a>>,
}

/// Advances `sim` by `steps` steps of `drive` with `stepping`, calling `watch` where due.
pub(crate) fn advance(
    sim: &mut Simulation,
    stepping: Stepping,
    drive: &OscillatingDrive,
    steps: u64,
    watch: &mut Watch<'_>,
) -> std::result::Result<(), SimError> {
    let end = sim.state().step + steps;
    while sim.state().step < end {
        let now = sim.state().step;
        // Up to the next observed step, or the end.
        let to = match watch.every {
            Some(every) => ((now / every + 1) * every).min(end),
            None => end,
        };
        match stepping {
            Stepping::Single => {
                for next in now + 1..=to {
                    sim.step(drive.radius(next), drive.radial_velocity(next))?;
                    if let Some(f) = watch.loads.as_mut() {
                        f(next, &sim.wall_loads());
                    }
                }
            }
            Stepping::Runs { .. } => match watch.loads.as_mut() {
                Some(f) => drive.run_observed(sim, to - now, *f)?,
                None => drive.run(sim, to - now)?,
            },
        }
        if watch.every.is_some_and(|every| to.is_multiple_of(every)) {
            (watch.observe)(watch.phase, sim);
        }
    }
    Ok(())
}
