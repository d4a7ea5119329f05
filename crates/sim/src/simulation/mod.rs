//! The simulator: state, parameters and scratch together (`api`); force evaluation (`forces`,
//! the fused slab pass in `slab`) and velocity Verlet (`integrate`) in the order of LAMMPS
//! `fix nve/sphere`; the contacts of a configuration (`contacts`); the time step of a state
//! (`stability`). Runs of many steps are `crate::multistep`'s.

pub(crate) mod advance;
pub(crate) mod api;
pub(crate) mod contacts;
pub(crate) mod forces;
pub(crate) mod integrate;
pub(crate) mod slab;
pub(crate) mod stability;
#[cfg(test)]
mod tests;
pub(crate) mod window;

pub use crate::multistep::settings::{EARLY_BUILD_MIN_STEPS, MAX_STEPS_PER_SWEEP, STEPS_PER_SWEEP, SWEEP_MIN_DISKS, SweepStats};
pub use crate::walls::{LoadObserver, WallLoad, WallLoads};
pub use api::{ForceMode, Simulation};
pub use contacts::Contacts;
pub use stability::{check_time_step, contact_time, default_time_step};
