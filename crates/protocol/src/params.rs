//! Protocol parameters (docs/physics.md §6), in simulation length units (the disks' radii are 0.5, 0.7)
//! and drive cycles. The physical frequency comes from the task, not from here.

use serde::{Deserialize, Serialize};

/// Everything that fixes the sequence of phases of one task and the thresholds of its flags.
///
/// Serialized field by field (see the `Serialize` impl): in human-readable formats (the JSON
/// of task ids and result files) fields added after the first release are left out at their
/// defaults, so that sweeps which do not set them keep their task ids; binary formats (the
/// postcard checkpoints) always carry every field.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ProtocolParams {
    /// Static inflation of the inner wall `Delta` \[length\] (default 0.5): `r_in = r0 + Delta`
    /// before training. Must be positive.
    pub inflate: f64,
    /// Drive amplitude `delta` \[length\] (default 0.05): `r_in(t) = r_in(0) - delta sin(Omega t)`.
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
    /// Training tolerance \[length\] (default 1e-3): the last block's largest disk displacement
    /// between successive equilibria must be below it, else the task is flagged.
    pub train_tolerance: f64,
    /// Stationarity tolerance \[length\] (default 1e-3): largest distance of a snapshot's
    /// minimized state from the reference equilibrium.
    pub stationarity_tolerance: f64,
    /// Contact loss threshold (default 0.5): the task is flagged when, at some sample of the
    /// measurement, fewer than this fraction of the reference's inner-wall contacts remain.
    pub contact_loss_fraction: f64,
    /// Largest accepted ratio of the `2 omega` harmonic to the fundamental (default 0.1).
    pub harmonic_tolerance: f64,
    /// Largest accepted ratio of the azimuthal to the radial fundamental (default 0.1).
    pub azimuthal_tolerance: f64,
    /// When > 0, the task's minimizations also stop, as converged, once the largest force is
    /// below this factor times the forces' own round-off at the current positions
    /// (`kappa_sim::FireParams::round_off_factor`; 2 is a good choice): at N = 10,000 the
    /// round-off is about 1e-10, so a tolerance of 1e-10 is otherwise met only by chance and
    /// the rest hover at the floor up to FIRE's iteration cap. Default 0: off, the force
    /// tolerance alone. Left out of the parameters' serialization when 0, so that sweeps that
    /// do not set it keep their task ids.
    pub fire_round_off: f64,
    /// When > 0 (with `fire_round_off` on), the task's minimizations also stop, as converged,
    /// once this many round-off checks in a row (one per 1000 iterations) have found the
    /// largest force within a few times the round-off without progress
    /// (`kappa_sim::FireParams::plateau_checks`; 5 is a good choice): some configurations'
    /// floor lies above `fire_round_off` times the estimate, and their minimizations would
    /// hover there to FIRE's cap of 1e6 iterations. Default 0: off. Left out of the
    /// parameters' serialization when 0, as `fire_round_off`.
    pub fire_plateau_checks: u64,
    /// When true, one inflation per packing, shared by every task of it (every `omega`): the
    /// inflation's minimizations take the packing's largest time step as FIRE's initial step
    /// rather than the task's `dt`, which depends on `omega`, so that every task reaches the
    /// same state; a process computes it once (the jobs of `kappa run` share it). Default
    /// false: each task inflates from its own `dt`. Left out of the parameters' serialization
    /// when false, as `fire_round_off`.
    pub share_inflation: bool,
}

impl Serialize for ProtocolParams {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        use serde::ser::SerializeStruct;
        // Left out of the ids at its default (0: off): see the type's documentation.
        let round_off = !s.is_human_readable() || self.fire_round_off != 0.0;
        let plateau = !s.is_human_readable() || self.fire_plateau_checks != 0;
        let share = !s.is_human_readable() || self.share_inflation;
        let mut st = s.serialize_struct("ProtocolParams", 13 + usize::from(round_off) + usize::from(plateau) + usize::from(share))?;
        st.serialize_field("inflate", &self.inflate)?;
        st.serialize_field("amplitude", &self.amplitude)?;
        st.serialize_field("blocks", &self.blocks)?;
        st.serialize_field("train_cycles", &self.train_cycles)?;
        st.serialize_field("measure_cycles", &self.measure_cycles)?;
        st.serialize_field("transient_cycles", &self.transient_cycles)?;
        st.serialize_field("samples_per_period", &self.samples_per_period)?;
        st.serialize_field("stationarity_snapshots", &self.stationarity_snapshots)?;
        st.serialize_field("train_tolerance", &self.train_tolerance)?;
        st.serialize_field("stationarity_tolerance", &self.stationarity_tolerance)?;
        st.serialize_field("contact_loss_fraction", &self.contact_loss_fraction)?;
        st.serialize_field("harmonic_tolerance", &self.harmonic_tolerance)?;
        st.serialize_field("azimuthal_tolerance", &self.azimuthal_tolerance)?;
        if round_off {
            st.serialize_field("fire_round_off", &self.fire_round_off)?;
        } else {
            st.skip_field("fire_round_off")?;
        }
        if plateau {
            st.serialize_field("fire_plateau_checks", &self.fire_plateau_checks)?;
        } else {
            st.skip_field("fire_plateau_checks")?;
        }
        if share {
            st.serialize_field("share_inflation", &self.share_inflation)?;
        } else {
            st.skip_field("share_inflation")?;
        }
        st.end()
    }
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
            fire_round_off: 0.0,
            fire_plateau_checks: 0,
            share_inflation: false,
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
        if !(self.fire_round_off.is_finite() && (self.fire_round_off == 0.0 || self.fire_round_off >= 1.0)) {
            return Err(err(
                "fire_round_off",
                self.fire_round_off,
                "0 (off) or a factor >= 1 of the forces' round-off (2 is a good choice)",
            ));
        }
        if self.fire_plateau_checks > 0 && self.fire_round_off == 0.0 {
            return Err(err(
                "fire_plateau_checks",
                self.fire_plateau_checks,
                "0 (off), or a count of round-off checks with `fire_round_off` set (the plateau is judged at its checks)",
            ));
        }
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

    /// JSON leaves `fire_round_off`, `fire_plateau_checks` and `share_inflation` out at 0 and
    /// false (the ids of sweeps that do not set them) and keeps them otherwise; postcard
    /// always carries them; both formats read back what was written. Every other field is in
    /// the JSON, so the hand-written serialization misses none.
    #[test]
    fn serialization_round_trips_and_keeps_the_old_json() {
        let mut p = ProtocolParams {
            inflate: 0.25,
            blocks: 3,
            ..ProtocolParams::default()
        };
        let json = serde_json::to_value(&p).unwrap();
        let keys: Vec<&String> = json.as_object().unwrap().keys().collect();
        assert_eq!(keys.len(), 13, "{keys:?}");
        assert!(
            !keys
                .iter()
                .any(|k| *k == "fire_round_off" || *k == "fire_plateau_checks" || *k == "share_inflation")
        );
        assert_eq!(serde_json::from_value::<ProtocolParams>(json).unwrap(), p);
        p.fire_round_off = 2.0;
        let json = serde_json::to_string(&p).unwrap();
        assert!(json.ends_with(r#","fire_round_off":2.0}"#), "{json}");
        assert_eq!(serde_json::from_str::<ProtocolParams>(&json).unwrap(), p);
        p.fire_plateau_checks = 5;
        let json = serde_json::to_string(&p).unwrap();
        assert!(json.ends_with(r#","fire_round_off":2.0,"fire_plateau_checks":5}"#), "{json}");
        assert_eq!(serde_json::from_str::<ProtocolParams>(&json).unwrap(), p);
        p.share_inflation = true;
        let json = serde_json::to_string(&p).unwrap();
        assert!(json.ends_with(r#","fire_plateau_checks":5,"share_inflation":true}"#), "{json}");
        assert_eq!(serde_json::from_str::<ProtocolParams>(&json).unwrap(), p);
        for q in [ProtocolParams::default(), p] {
            let bytes = postcard::to_stdvec(&q).unwrap();
            assert_eq!(postcard::from_bytes::<ProtocolParams>(&bytes).unwrap(), q);
        }
    }

    #[test]
    fn each_invalid_field_is_named() {
        type Spoil = Box<dyn Fn(&mut ProtocolParams)>;
        let cases: Vec<(&str, Spoil)> = vec![
            ("inflate", Box::new(|p| p.inflate = 0.0)),
            ("fire_round_off", Box::new(|p| p.fire_round_off = 0.5)),
            ("fire_round_off", Box::new(|p| p.fire_round_off = f64::INFINITY)),
            ("fire_plateau_checks", Box::new(|p| p.fire_plateau_checks = 5)),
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
