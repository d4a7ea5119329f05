//! Driving a simulation under a progress bar, in runs of steps on the multi-step engine
//! ([`OscillatingDrive::run`]), optionally with each step's wall loads; the bits are those of
//! one run of all the steps.

use kappa_sim::{LoadObserver, OscillatingDrive, Simulation};

use crate::exit::{Fail, Failure};
use crate::progress;

/// Steps per run between progress updates: a run's ends cost about one step of its own
/// (its last step is a pass apart), a 4096th of the run.
const STEPS_PER_UPDATE: u64 = 4096;

/// Advances `sim` by `steps` drive steps, calling `loads(step, wall_loads)` after each step's
/// forces when given.
pub fn drive(sim: &mut Simulation, drive: &OscillatingDrive, steps: u64, mut loads: Option<LoadObserver<'_>>) -> anyhow::Result<()> {
    let pb = progress::bar(steps, "drive");
    let mut done = 0;
    while done < steps {
        let run = STEPS_PER_UPDATE.min(steps - done);
        let first = sim.state().step + 1;
        match loads.as_mut() {
            Some(f) => drive.run_observed(sim, run, *f),
            None => drive.run(sim, run),
        }
        .fail(Failure::Compute, format!("the drive failed between steps {first} and {}", first + run - 1))?;
        done += run;
        pb.set_position(done);
    }
    pb.finish_and_clear();
    Ok(())
}
