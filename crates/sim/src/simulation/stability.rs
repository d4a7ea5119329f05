//! The time step of a simulation's current state: the public forms of [`crate::timestep`]'s
//! contact time and stability check (its neighbour lists as last built: fresh after
//! [`Simulation::new`] and every step).

use super::api::Simulation;
use crate::error::Result;
use crate::timestep::{ContactTime, check_time_step_of, contact_time_of};

/// Contact time, default and largest stable time step of the simulation's current state.
/// With no disk–disk contact the figures use a reference overlap of 1% of the mean radius.
pub fn contact_time(sim: &Simulation) -> ContactTime {
    contact_time_of(&sim.state, &sim.params, &sim.nl)
}

/// The default time step `t_c / 50` for the simulation's current state.
pub fn default_time_step(sim: &Simulation) -> f64 {
    contact_time(sim).dt_default
}

/// Rejects a `dt` that is not finite and positive or beyond the stability limit of this state.
pub fn check_time_step(sim: &Simulation, dt: f64) -> Result<()> {
    check_time_step_of(&sim.state, &sim.params, &sim.nl, dt)
}
