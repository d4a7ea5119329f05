//! Driving a simulation step by step under a progress bar, with an observer after each step
//! (the bits are those of one [`OscillatingDrive::run`] call: it loops over the same steps).

use kappa_sim::{OscillatingDrive, Simulation};

use crate::exit::{Fail, Failure};
use crate::progress;

/// Advances `sim` by `steps` drive steps, calling `observe` after each.
pub fn drive(sim: &mut Simulation, drive: &OscillatingDrive, steps: u64, mut observe: impl FnMut(&Simulation)) -> anyhow::Result<()> {
    let pb = progress::bar(steps, "drive");
    for k in 0..steps {
        drive
            .run(sim, 1)
            .fail(Failure::Compute, format!("the drive failed at step {}", sim.state().step + 1))?;
        observe(sim);
        if k % 256 == 255 {
            pb.set_position(k + 1);
        }
    }
    pb.finish_and_clear();
    Ok(())
}
