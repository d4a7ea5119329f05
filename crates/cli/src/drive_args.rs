//! The drive options that `kappa demo` and `kappa lammps export` share (one definition, flattened
//! into both): the amplitude and frequency of r_in(t) = r0 - delta sin(Omega t) and the time step.

use std::f64::consts::PI;

use clap::Args;

/// The inner wall's drive, from rest, and the time step it runs at.
#[derive(Args, Debug)]
pub struct DriveArgs {
    /// Drive amplitude delta [length]: r_in(t) = r0 - delta sin(Omega t).
    #[arg(long, default_value_t = 0.05, value_name = "D")]
    pub delta: f64,
    /// Physical angular frequency Omega of the drive [1/time] (default 2 pi: period 1).
    #[arg(long, default_value_t = 2.0 * PI, value_name = "W")]
    pub omega_phys: f64,
    /// Time step [time] (default: 1/50 of the packing's Hertz contact time).
    #[arg(long, value_name = "DT")]
    pub dt: Option<f64>,
}

impl DriveArgs {
    /// The drive period 2 pi / Omega [time].
    pub fn period(&self) -> f64 {
        2.0 * PI / self.omega_phys
    }
}
