//! The oscillating inner wall, `r_in(t) = rin0 - delta sin(2 PI t / period)`, evaluated as LAMMPS
//! evaluates the deck's equal-style variable.
//!
//! LAMMPS increments `update->ntimestep` before a step's integration, so the force evaluation of
//! the step from `n` to `n + 1` sees `time = (n + 1) dt`, computed as `(double)(n + 1) * dt`; the
//! expression is evaluated left to right: `rin0 - delta * sin(((2 * PI) * time) / period)`, with
//! `PI = 3.14159265358979323846` (`std::f64::consts::PI`) and `sin` the C library's (Rust's
//! `f64::sin` calls the platform libm, glibc on Linux, as LAMMPS does).

use crate::error::{Result, SimError};
use crate::simulation::{LoadObserver, Simulation};
use serde::{Deserialize, Serialize};
use std::f64::consts::PI;

/// A sinusoidal drive of the inner wall.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct OscillatingDrive {
    /// Rest radius `rin0` \[length\].
    pub rin0: f64,
    /// Amplitude `delta` \[length\]; the wall first moves inward (the `-` sign).
    pub delta: f64,
    /// Period `2 PI / Omega` \[time\].
    pub period: f64,
    /// Time step \[time\]: drive time at drive step `n` is `n * dt`.
    pub dt: f64,
    /// The state's step count at which the drive time is zero.
    pub origin_step: u64,
}

impl OscillatingDrive {
    /// A drive of physical angular frequency `omega` \[1/time\]; `period = 2 * PI / omega` as the
    /// deck's `variable period equal 2*PI/OMEGA` gives it.
    pub fn from_angular_frequency(rin0: f64, delta: f64, omega: f64, dt: f64, origin_step: u64) -> Result<Self> {
        if !(omega.is_finite() && omega > 0.0) {
            return Err(SimError::BadParam {
                name: "omega",
                value: omega,
                valid: "must be finite and > 0",
            });
        }
        Self::from_period(rin0, delta, 2.0 * PI / omega, dt, origin_step)
    }

    /// A drive of the given period \[time\] (for a deck that writes the period as a number).
    pub fn from_period(rin0: f64, delta: f64, period: f64, dt: f64, origin_step: u64) -> Result<Self> {
        for (name, value) in [("rin0", rin0), ("delta", delta), ("period", period), ("dt", dt)] {
            if !value.is_finite() {
                return Err(SimError::NonFinite { name, value });
            }
        }
        if !(rin0 > 0.0 && delta.abs() < rin0) {
            return Err(SimError::BadParam {
                name: "delta",
                value: delta,
                valid: "need |delta| < rin0, rin0 > 0",
            });
        }
        if period <= 0.0 || dt <= 0.0 {
            return Err(SimError::BadParam {
                name: "period",
                value: period,
                valid: "period and dt must be > 0",
            });
        }
        Ok(Self {
            rin0,
            delta,
            period,
            dt,
            origin_step,
        })
    }

    /// Drive time of the state's step `step` \[time\].
    pub fn time(&self, step: u64) -> f64 {
        step.saturating_sub(self.origin_step) as f64 * self.dt
    }

    /// Inner radius at the state's step `step`, bit for bit as LAMMPS.
    pub fn radius(&self, step: u64) -> f64 {
        let time = self.time(step);
        self.rin0 - self.delta * (2.0 * PI * time / self.period).sin()
    }

    /// Radial velocity of the wall at step `step` (the derivative of [`Self::radius`]).
    pub fn radial_velocity(&self, step: u64) -> f64 {
        let w = 2.0 * PI / self.period;
        -self.delta * w * (w * self.time(step)).cos()
    }

    /// Advances `sim` by `steps` steps with the wall following the drive. Does not recompute
    /// the forces first: call [`Simulation::setup_forces`] at the start of a run, as LAMMPS
    /// `run` does.
    pub fn run(&self, sim: &mut Simulation, steps: u64) -> Result<()> {
        sim.run_steps(steps, |step| (self.radius(step), self.radial_velocity(step)))
    }

    /// [`Self::run`], with each step's wall loads to `loads` ([`Simulation::run_steps_observed`]).
    pub fn run_observed(&self, sim: &mut Simulation, steps: u64, loads: LoadObserver<'_>) -> Result<()> {
        sim.run_steps_observed(steps, |step| (self.radius(step), self.radial_velocity(step)), loads)
    }
}
