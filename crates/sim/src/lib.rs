//! `kappa-sim`: frictionless Hertzian disks between two rigid circles, the inner one oscillating.
//!
//! Forces reproduce LAMMPS (`pair_style gran/hertz/history` with `Kt = 0`, `fix wall/gran/region
//! hertz/history` on two cylinders, `fix viscous`, `fix nve/sphere` + `fix enforce2d`) to
//! round-off; see `SPEC-lammps.md` for the formulas and quirks. Units: LAMMPS `lj` (see
//! [`params`]).
//!
//! Typical use: [`prepare_packing`] → [`Simulation::new`] → [`Simulation::setup_forces`] →
//! [`OscillatingDrive::run`] or [`Simulation::step`]; [`minimize`] for equilibria.

pub mod bench;
pub mod contact;
pub mod drive;
pub mod error;
pub mod fire;
mod neighbor;
pub mod packing;
pub mod params;
pub mod rng;
pub mod simulation;
pub mod state;
pub mod stress;
pub mod timestep;

pub use bench::{BenchResult, bench_drive, bench_packing, bench_state};
pub use drive::OscillatingDrive;
pub use error::{Result, SimError, Wall};
pub use fire::{FireParams, FireReport, StopReason, minimize};
pub use packing::{ContactStats, PHI_MAX, PackingParams, PackingReport, contact_stats, outer_radius, prepare_packing};
pub use params::{SimParams, WallModel};
pub use simulation::{Contacts, ForceMode, Simulation, WallLoad, WallLoads};
pub use state::{DiskRecord, State};
pub use stress::{BandStress, DiskVirials, band_stress, disk_virials};
pub use timestep::{ContactTime, check_time_step, contact_time, default_time_step};
