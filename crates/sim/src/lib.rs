//! `kappa-sim`: frictionless Hertzian disks between two rigid circles, the inner one oscillating.
//!
//! Forces reproduce LAMMPS 29 Sep 2021 (`pair_style gran/hertz/history` with `Kt = 0`, two `fix
//! wall/gran/region hertz/history` on origin-centred cylinders, `fix viscous`, `fix nve/sphere`
//! with `fix enforce2d`) operation by operation, so that a state driven here and in LAMMPS agrees
//! to round-off (`docs/lammps.md` has the formulas and quirks). Units: LAMMPS `lj` ([`params`]).
//!
//! # Use
//! ```no_run
//! use kappa_sim::*;
//! # fn main() -> Result<()> {
//! let (state, report) = prepare_packing(&PackingParams::new(1000, 0.88, 1), &SimParams::default())?;
//! let mut state = state;
//! state.r_in += 0.1; // inflate the inner wall
//! let params = SimParams::default();
//! let drive = OscillatingDrive::from_angular_frequency(state.r_in, 0.05, 2.0, params.dt, 0)?;
//! let mut sim = Simulation::new(state, params)?;
//! sim.setup_forces()?; // LAMMPS `run` setup: forces at step 0
//! drive.run(&mut sim, 1000)?; // 1000 steps of r_in(t) = r_in0 - delta sin(Omega t)
//! for disk in sim.state().sorted_by_id() {
//!     println!("{} {} {} {} {}", disk.id, disk.x, disk.y, disk.fx, disk.fy);
//! }
//! # let _ = report; Ok(()) }
//! ```
//!
//! For parity with a LAMMPS data file: [`State::from_arrays`] (ids, positions, velocities,
//! radii, masses, walls) → [`Simulation::new`] → [`Simulation::setup_forces`] (the step-0
//! forces, as a dump at step 0) → [`OscillatingDrive::from_angular_frequency`] (deck `variable
//! period equal 2*PI/OMEGA`) or [`OscillatingDrive::from_period`] (a period written as a number)
//! with `origin_step` 0 → [`OscillatingDrive::run`] → [`State::sorted_by_id`]; the forces are
//! those of the last evaluation, as in a LAMMPS dump at that step.
//!
//! # Layout
//! - [`params`], [`state`], [`error`]: the parameters, the disks and walls (the checkpoint), errors.
//! - [`contact`]: the pair and wall contact laws; [`kernel`] and `pass`: the vectorized pair
//!   forces and per-disk sums and kicks.
//! - `neighbor`: the Verlet list (grid, search, numbering, incidence, wall candidates, re-sort).
//! - `walls`: a wall as a force pass sees it ([`WallLoad`], the scalar and AVX-512 wall loops).
//! - [`simulation`]: the [`Simulation`] struct, its scratch apart from its state, force
//!   evaluation, velocity Verlet, contacts, the time-step check ([`timestep`] has the math).
//! - `multistep`: runs of many steps, sweeps of several steps over the disks on one or two
//!   threads, the wall schedule and restarts.
//! - [`drive`], [`fire`], [`packing`], [`stress`], [`bench`](mod@bench): the oscillating drive, FIRE, packing
//!   preparation, virials, benchmarks.
//!
//! # Determinism
//! Pair forces are computed once per pair with the lower id as LAMMPS's `i`, and every disk sums
//! its pairs in the id order of its partners, walls in id order: the bits do not depend on the
//! number of threads, the neighbour-list rebuild schedule or the spatial re-sorting.

pub mod alloc;
pub mod bench;
pub mod contact;
pub mod drive;
pub mod error;
pub mod fire;
pub mod kernel;
mod multistep;
mod neighbor;
pub mod packing;
pub mod params;
mod pass;
pub mod rng;
pub mod simulation;
pub mod state;
pub mod stress;
pub mod timestep;
mod walls;

pub use bench::{BENCH_FTOL, BenchResult, RelaxComparison, bench_drive, bench_packing, bench_packing_file, bench_state, bench_state_with, fire_vs_damped};
pub use drive::OscillatingDrive;
pub use error::{Result, SimError, Wall};
pub use fire::{FireParams, FireReport, PLATEAU_PROGRESS, PLATEAU_WINDOW, ROUND_OFF_CHECK, StopReason, minimize};
pub use kernel::Kernel;
pub use packing::{ContactStats, PHI_MAX, PackingParams, PackingReport, contact_stats, outer_radius, prepare_packing};
pub use params::{SimParams, WallModel};
pub use simulation::{Contacts, ForceMode, LoadObserver, Simulation, SweepStats, WallLoad, WallLoads, check_time_step, contact_time, default_time_step};
pub use state::{DiskRecord, State};
pub use stress::{BandStress, DiskVirials, band_stress, disk_virials};
pub use timestep::ContactTime;
