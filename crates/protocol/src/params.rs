//! Protocol parameters (SPEC §6), in simulation length units (the disks' radii are 0.5, 0.7)
//! and drive cycles. The physical frequency comes from the task, not from here.

use serde::{Deserialize, Serialize};

/// Everything that fixes the sequence of phases of one task and the thresholds of its flags.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ProtocolParams {
    /// Static inflation of the inner wall `Delta` [length] (default 0.5): `r_in = r0 + Delta`
    /// before training. Must be positive.
    pub inflate: f64,
    /// Drive amplitude `delta` [length] (default 0.05): `r_in(t) = r_in(0) - delta sin(Omega t)`.
    /// Must be positive and smaller than `inflate` (the wall never recedes past `r0`).
    pub amplitude: f64,
    /// Training blocks `B` (default 10, the paper's): each drives `train_cycles` periods and then
    /// equilibrates. Zero skips training.
    pub blocks: u32,
    /// Drive periods per training block (default 10). Must be positive when `blocks > 0`.
    pub train_cycles: u32,
    /// Drive periods of the measurement `n_measure` (default 10), transient included.
    pub measure_cycles: u32,
    /// Leading measurement periods discarded as transient `n_transient` (default 2).
    pub transient_cycles: u32,
    /// Displacement samples per drive period `S` (default 32). At least 4, so that both
    /// `omega` and `2 omega` are resolved (Nyquist at 2 omega needs more than 4).
    pub samples_per_period: u32,
    /// Stationarity snapshots `K` (default 3): minimizations from random phases of the
    /// measurement. Zero skips the check.
    pub stationarity_snapshots: u32,
    /// Training tolerance [length] (default 1e-3): the last block's largest disk displacement
    /// between successive equilibria must be below it, else the task is flagged.
    pub train_tolerance: f64,
    /// Stationarity tolerance [length] (default 1e-3): largest distance of a snapshot's
    /// minimized state from the reference equilibrium.
    pub stationarity_tolerance: f64,
    /// Contact loss threshold (default 0.5): the task is flagged when, at some sample of the
    /// measurement, fewer than this fraction of the reference's inner-wall contacts remain.
    pub contact_loss_fraction: f64,
    /// Largest accepted ratio of the `2 omega` harmonic to the fundamental (default 0.1).
    pub harmonic_tolerance: f64,
    /// Largest accepted ratio of the azimuthal to the radial fundamental (default 0.1).
    pub azimuthal_tolerance: f64,
}

impl Default for ProtocolParams {
    fn default() -> Self {
        Self {
            inflate: 0.5,
            amplitude: 0.05,
            blocks: 10,
            train_cycles: 10,
            measure_cycles: 10,
            transient_cycles: 2,
            samples_per_period: 32,
            stationarity_snapshots: 3,
            train_tolerance: 1e-3,
            stationarity_tolerance: 1e-3,
            contact_loss_fraction: 0.5,
            harmonic_tolerance: 0.1,
            azimuthal_tolerance: 0.1,
        }
    }
}

/// A protocol parameter that no run could use; names the field and what would be valid.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("protocol parameter `{field}` = {value}: {expected}")]
pub struct ProtocolParamsError {
    /// The parameter's field name, as in the sweep file.
    pub field: &'static str,
    /// The rejected value, as written.
    pub value: String,
    /// What would be valid.
    pub expected: String,
}

fn err(field: &'static str, value: impl ToString, expected: impl Into<String>) -> ProtocolParamsError {
    ProtocolParamsError {
        field,
        value: value.to_string(),
        expected: expected.into(),
    }
}

impl ProtocolParams {
    /// Checks every field and combination; the driver never starts on invalid parameters.
    pub fn validate(&self) -> Result<(), ProtocolParamsError> {
        let positive = |field, v: f64| {
            if v.is_finite() && v > 0.0 {
                Ok(())
            } else {
                Err(err(field, v, "a finite number > 0"))
            }
        };
        positive("inflate", self.inflate)?;
        positive("amplitude", self.amplitude)?;
        if self.amplitude >= self.inflate {
            return Err(err(
                "amplitude",
                self.amplitude,
                format!("less than `inflate` = {} (the wall would recede past r0)", self.inflate),
            ));
        }
        if self.blocks > 0 && self.train_cycles == 0 {
            return Err(err("train_cycles", 0, "at least 1 when `blocks` > 0"));
        }
        if self.measure_cycles == 0 {
            return Err(err("measure_cycles", 0, "at least 1"));
        }
        if self.transient_cycles >= self.measure_cycles {
            return Err(err(
                "transient_cycles",
                self.transient_cycles,
                format!("less than `measure_cycles` = {} (no period would be left to measure)", self.measure_cycles),
            ));
        }
        if self.samples_per_period < 5 {
            return Err(err("samples_per_period", self.samples_per_period, "at least 5 (2 omega must be below Nyquist)"));
        }
        positive("train_tolerance", self.train_tolerance)?;
        positive("stationarity_tolerance", self.stationarity_tolerance)?;
        if !(self.contact_loss_fraction.is_finite() && (0.0..=1.0).contains(&self.contact_loss_fraction)) {
            return Err(err("contact_loss_fraction", self.contact_loss_fraction, "a number in [0, 1]"));
        }
        positive("harmonic_tolerance", self.harmonic_tolerance)?;
        positive("azimuthal_tolerance", self.azimuthal_tolerance)?;
        Ok(())
    }

    /// Measured periods after the transient.
    pub fn analysed_cycles(&self) -> u32 {
        self.measure_cycles - self.transient_cycles
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn defaults_are_valid() {
        ProtocolParams::default().validate().unwrap();
    }

    #[test]
    fn each_invalid_field_is_named() {
        let cases: Vec<(&str, Box<dyn Fn(&mut ProtocolParams)>)> = vec![
            ("inflate", Box::new(|p| p.inflate = 0.0)),
            ("inflate", Box::new(|p| p.inflate = f64::NAN)),
            ("amplitude", Box::new(|p| p.amplitude = -1.0)),
            ("amplitude", Box::new(|p| p.amplitude = p.inflate)),
            ("train_cycles", Box::new(|p| p.train_cycles = 0)),
            ("measure_cycles", Box::new(|p| p.measure_cycles = 0)),
            ("transient_cycles", Box::new(|p| p.transient_cycles = p.measure_cycles)),
            ("samples_per_period", Box::new(|p| p.samples_per_period = 4)),
            ("train_tolerance", Box::new(|p| p.train_tolerance = 0.0)),
            ("stationarity_tolerance", Box::new(|p| p.stationarity_tolerance = f64::INFINITY)),
            ("contact_loss_fraction", Box::new(|p| p.contact_loss_fraction = 1.5)),
            ("harmonic_tolerance", Box::new(|p| p.harmonic_tolerance = -0.1)),
            ("azimuthal_tolerance", Box::new(|p| p.azimuthal_tolerance = 0.0)),
        ];
        for (field, mutate) in cases {
            let mut p = ProtocolParams::default();
            mutate(&mut p);
            let e = p.validate().expect_err(field);
            assert_eq!(e.field, field, "{e}");
        }
    }

    #[test]
    fn no_training_needs_no_train_cycles() {
        let p = ProtocolParams {
            blocks: 0,
            train_cycles: 0,
            ..Default::default()
        };
        p.validate().unwrap();
    }
}
