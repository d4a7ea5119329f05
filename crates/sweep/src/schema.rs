//! The sweep file as written: every key, its unit and its default. Unknown keys are errors.
//!
//! ```toml
//! version = 1
//! name = "demo"
//! [system]      # the material and its container
//! [packing]     # how each seed's packing is prepared
//! [units]       # how c_d (hence t_c and the physical frequency) is obtained
//! [protocol]    # docs/physics.md §6: inflation, training, measurement, checks
//! [analysis]    # docs/physics.md §7-8: bands and fits
//! [experiment]  # what a task does: the driven annulus (default) or one static inflation
//! [sweep]       # the axes: omega, seeds, and any other scalar parameter
//! [execution]   # how to run; never part of a task's identity
//! ```

use std::collections::BTreeMap;

use kappa_analysis::ModelKind;
use kappa_protocol::ProtocolParams;
use serde::{Deserialize, Serialize};

/// The newest sweep-file format this kappa reads.
pub const SWEEP_FORMAT_VERSION: u32 = 1;

/// A whole sweep file.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SweepFile {
    /// Sweep-file format version (required; this kappa reads 1).
    pub version: u32,
    /// A name for the sweep, used in reports (default: the file's stem).
    #[serde(default)]
    pub name: Option<String>,
    /// The material and its container.
    #[serde(default)]
    pub system: System,
    /// Packing preparation.
    #[serde(default)]
    pub packing: Packing,
    /// Units: the sound speed.
    #[serde(default)]
    pub units: Units,
    /// The measurement protocol.
    #[serde(default)]
    pub protocol: ProtocolParams,
    /// Profiles and fits.
    #[serde(default)]
    pub analysis: Analysis,
    /// What each task does with its packing.
    #[serde(default)]
    pub experiment: Experiment,
    /// The axes of the sweep.
    pub sweep: Sweep,
    /// How to run.
    #[serde(default)]
    pub execution: Execution,
}

/// `[experiment]`: what a task does with its packing (`docs/physics.md` §6, §10).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(deny_unknown_fields, default)]
pub struct Experiment {
    /// `"dynamic"` (default): inflate, train, drive at `omega`, measure the profiles.
    /// `"static"`: inflate the inner wall once by `protocol.inflate`, minimize, measure the
    /// static displacement field; no frequency, so `[sweep] omega` is left out.
    pub kind: ExperimentKind,
}

impl Experiment {
    /// Whether this is the default, driven experiment (which keeps the ids it always had).
    pub fn is_dynamic(&self) -> bool {
        self.kind == ExperimentKind::Dynamic
    }
}

/// The kinds of experiment.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "lowercase")]
pub enum ExperimentKind {
    /// The paper's oscillating inner wall.
    #[default]
    Dynamic,
    /// One static inflation of the inner wall.
    Static,
}

/// Contact model of the walls.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "lowercase")]
pub enum WallModelName {
    /// LAMMPS `fix wall/gran/region` as the paper ran it: curvature from the signed diameter,
    /// no wall velocity in the damping.
    #[default]
    Lammps,
    /// Curvature `+-r`, the moving wall's radial velocity in the damping.
    Geometric,
}

/// `[system]`: the annulus and its disks (LAMMPS lj units).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct System {
    /// Number of disks `N` (default 1000; the paper: 10000).
    pub n: u32,
    /// Packing fraction `phi` (default 0.88): fixes `r_out = sqrt((a^2 + b^2) N / (2 phi) + r0^2)`.
    pub phi: f64,
    /// Initial inner radius `r0` \[length\] (default 4).
    pub r0: f64,
    /// Small radius `a` \[length\] (default 0.5); half the disks.
    pub radius_small: f64,
    /// Large radius `b` \[length\] (default 0.7); the other half.
    pub radius_large: f64,
    /// Disk mass `m` \[mass\] (default 1).
    pub mass: f64,
    /// Normal stiffness `K_n` [force/length^2] (default 2e4).
    pub kn: f64,
    /// Normal damping `gamma_n` [1/(time length)] (default 500; the damping force is
    /// `m_eff gamma_n sqrt(d R_eff) v_n`).
    pub gamma_n: f64,
    /// Viscous damping `nu` [mass/time] (default 0.9; LAMMPS `fix viscous`).
    pub nu: f64,
    /// Wall contact model (default `"lammps"`).
    pub wall_model: WallModelName,
    /// Clamp contact forces at zero so damping never attracts (default false, as LAMMPS).
    pub limit_damping: bool,
    /// Time step `dt` \[time\] (default: 1/50 of the Hertz contact time at the packing's
    /// overlaps, computed per packing).
    pub dt: Option<f64>,
}

impl Default for System {
    fn default() -> Self {
        Self {
            n: 1000,
            phi: 0.88,
            r0: 4.0,
            radius_small: 0.5,
            radius_large: 0.7,
            mass: 1.0,
            kn: 2e4,
            gamma_n: 500.0,
            nu: 0.9,
            wall_model: WallModelName::Lammps,
            limit_damping: false,
            dt: None,
        }
    }
}

/// `[packing]`: random placement, then compression in steps with minimization after each.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Packing {
    /// Packing fraction of the random, overlap-free start (default 0.4; at most 0.5).
    pub start_phi: f64,
    /// Packing-fraction increment of each compression step above 0.8 (default 0.01).
    pub phi_step: f64,
    /// FIRE force tolerance of the final minimization \[force\] (default 1e-10).
    pub force_tolerance: f64,
}

impl Default for Packing {
    fn default() -> Self {
        Self {
            start_phi: 0.4,
            phi_step: 0.01,
            force_tolerance: 1e-10,
        }
    }
}

/// `[units]`: the dilatational speed `c_d` that sets `t_c = r_out / c_d`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Units {
    /// Which `c_d` sets the unit (default `"relaxed"`): `"relaxed"` or `"affine"` moduli of
    /// the seed's periodic box, `"annulus"` (the annulus' own static moduli), or a number
    /// [length/time].
    pub c_d: SoundSpeed,
    /// Disks in the periodic box of the moduli measurement (default 1000).
    pub moduli_n: u32,
    /// Strain amplitude of the moduli measurement (default 1e-5).
    pub moduli_strain: f64,
    /// Also measure each packing's static moduli in the annulus itself (default false; implied
    /// by `c_d = "annulus"`): inflate the inner wall by `annulus_inflate`, minimize, and take
    /// the response to a small extra inflation (about as long as the packing's preparation).
    #[serde(skip_serializing_if = "std::ops::Not::not")]
    pub annulus: bool,
    /// The inflation `Delta` before the annulus measurement \[length\] (default 0.5, the
    /// protocol's default `inflate`: give the protocol's own).
    #[serde(skip_serializing_if = "is_default_annulus_inflate")]
    pub annulus_inflate: f64,
}

/// [`Units::annulus_inflate`]'s default.
pub const DEFAULT_ANNULUS_INFLATE: f64 = 0.5;

fn is_default_annulus_inflate(v: &f64) -> bool {
    v.to_bits() == DEFAULT_ANNULUS_INFLATE.to_bits()
}

impl Default for Units {
    fn default() -> Self {
        Self {
            c_d: SoundSpeed::Relaxed,
            moduli_n: 1000,
            moduli_strain: 1e-5,
            annulus: false,
            annulus_inflate: DEFAULT_ANNULUS_INFLATE,
        }
    }
}

/// `[units] c_d`: the convention, or the value, of the sound speed that sets the unit of time.
///
/// Serialized as the task ids have always seen it: `"relaxed"` as an absent value (`null`),
/// a number as itself, a named convention as its name. So the default's ids never change,
/// and another convention is another task (its physical drive frequency differs).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub enum SoundSpeed {
    /// `c_d` from the relaxed (strain-and-relax) moduli of the seed's periodic box.
    #[default]
    Relaxed,
    /// `c_d` from the affine (Born) moduli of the same box at the same state.
    Affine,
    /// `c_d` from the static moduli of the annulus itself (`[units] annulus`).
    Annulus,
    /// This value [length/time]; nothing is measured.
    Value(f64),
}

impl SoundSpeed {
    /// The names a sweep file may give, in the order error messages list them.
    pub const NAMES: [&'static str; 3] = ["relaxed", "affine", "annulus"];

    /// The explicit value, when one is given.
    pub fn value(self) -> Option<f64> {
        match self {
            Self::Value(v) => Some(v),
            _ => None,
        }
    }

    /// Whether the packing's moduli are measured (every named convention; not an explicit value).
    pub fn is_measured(self) -> bool {
        !matches!(self, Self::Value(_))
    }

    /// What the packing key sees: the moduli stored with a packing do not depend on which
    /// convention a task then takes from them, so every named one is keyed as `"relaxed"`.
    pub fn packing_key(self) -> Self {
        match self {
            Self::Value(v) => Self::Value(v),
            _ => Self::Relaxed,
        }
    }
}

impl Serialize for SoundSpeed {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        match self {
            Self::Relaxed => s.serialize_none(),
            Self::Affine => s.serialize_str("affine"),
            Self::Annulus => s.serialize_str("annulus"),
            Self::Value(v) => s.serialize_f64(*v),
        }
    }
}

impl<'de> Deserialize<'de> for SoundSpeed {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        struct Visit;
        impl serde::de::Visitor<'_> for Visit {
            type Value = SoundSpeed;
            fn expecting(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
                f.write_str("\"relaxed\", \"affine\", \"annulus\" or a sound speed [length/time]")
            }
            fn visit_f64<E: serde::de::Error>(self, v: f64) -> Result<SoundSpeed, E> {
                Ok(SoundSpeed::Value(v))
            }
            fn visit_i64<E: serde::de::Error>(self, v: i64) -> Result<SoundSpeed, E> {
                Ok(SoundSpeed::Value(v as f64))
            }
            fn visit_u64<E: serde::de::Error>(self, v: u64) -> Result<SoundSpeed, E> {
                Ok(SoundSpeed::Value(v as f64))
            }
            fn visit_unit<E: serde::de::Error>(self) -> Result<SoundSpeed, E> {
                Ok(SoundSpeed::Relaxed)
            }
            fn visit_str<E: serde::de::Error>(self, v: &str) -> Result<SoundSpeed, E> {
                match v {
                    "relaxed" => Ok(SoundSpeed::Relaxed),
                    "affine" => Ok(SoundSpeed::Affine),
                    "annulus" => Ok(SoundSpeed::Annulus),
                    other => Err(E::unknown_variant(other, &Self::Value::NAMES)),
                }
            }
        }
        d.deserialize_any(Visit)
    }
}

/// `[analysis]`: radial bands and fits.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Analysis {
    /// Number of equal-width radial bands from the inner wall to `r_out` (default 20).
    pub bands: u32,
    /// Models to fit (default `["exact", "closed"]`; the first is the headline).
    pub models: Vec<ModelKind>,
    /// Exponent `eps` of `gamma(chi) = gamma0 (chi / chi_in)^eps` (default 0.5).
    pub eps: f64,
    /// Fit `eps` too (default false).
    pub fit_eps: bool,
    /// Fit the boundary values `delta1`, `delta2` instead of taking them from the first band
    /// (default false).
    pub free_deltas: bool,
}

impl Default for Analysis {
    fn default() -> Self {
        Self {
            bands: 20,
            models: vec![ModelKind::Exact, ModelKind::Closed],
            eps: 0.5,
            fit_eps: false,
            free_deltas: false,
        }
    }
}

/// Values of an axis: a list, or an evenly spaced range.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(untagged)]
pub enum Axis {
    /// Explicit values.
    List(Vec<f64>),
    /// `num` values from `start` to `stop` inclusive.
    Linspace {
        /// First value.
        start: f64,
        /// Last value.
        stop: f64,
        /// Number of values (at least 2).
        num: u32,
    },
    /// `start, start + step, ...` up to `stop` inclusive (within a relative 1e-9).
    Range {
        /// First value.
        start: f64,
        /// Last value (included when hit).
        stop: f64,
        /// Spacing (> 0).
        step: f64,
    },
}

/// Seeds: a count (`0..count`) or an explicit list.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(untagged)]
pub enum Seeds {
    /// Seeds `0, 1, ..., count - 1`.
    Count(u64),
    /// These seeds.
    List(Vec<u64>),
}

/// `[sweep]`: the axes.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Sweep {
    /// Dimensionless frequencies `omega = Omega t_c` (required by a dynamic experiment; a
    /// static one has none).
    #[serde(default = "no_omega")]
    pub omega: Axis,
    /// Configuration seeds (default 1: seed 0).
    #[serde(default = "one_seed")]
    pub seeds: Seeds,
    /// Further axes: a dotted parameter path (`"protocol.amplitude"`) to its values.
    #[serde(default)]
    pub axes: BTreeMap<String, Axis>,
    /// Groups of axes varied together instead of as a grid product (`[["omega",
    /// "protocol.amplitude"]]`); the axes of a group must have equal lengths.
    #[serde(default)]
    pub zip: Vec<Vec<String>>,
}

fn no_omega() -> Axis {
    Axis::List(Vec::new())
}

impl Sweep {
    /// Whether the file gives frequencies: an absent `omega` reads as an empty list.
    pub fn has_omega(&self) -> bool {
        !matches!(&self.omega, Axis::List(v) if v.is_empty())
    }
}

fn one_seed() -> Seeds {
    Seeds::Count(1)
}

/// `[execution]`: how to run. Changing it never changes a result, so it is not part of any
/// task's identity.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Execution {
    /// Tasks run at once (default 0: one per core).
    pub jobs: u32,
    /// Threads per task (default 1).
    pub threads_per_task: u32,
    /// Steps between checkpoints inside long phases (default 100000).
    pub checkpoint_every: u64,
    /// Record trajectories: `"mcap"`, `"lammps-dump"`, `"both"` or `"none"` (default; `true`
    /// still means `"mcap"`, `false` `"none"`).
    pub trajectory: kappa_store::TrajectoryFormat,
    /// Steps between trajectory scalar samples (default 100).
    pub trajectory_stride: u64,
    /// Steps between trajectory disk frames (default 2000).
    pub frame_stride: u64,
}

impl Default for Execution {
    fn default() -> Self {
        Self {
            jobs: 0,
            threads_per_task: 1,
            checkpoint_every: 100_000,
            trajectory: kappa_store::TrajectoryFormat::None,
            trajectory_stride: 100,
            frame_stride: 2000,
        }
    }
}

impl Axis {
    /// The axis's values in order.
    pub fn values(&self) -> Vec<f64> {
        match *self {
            Axis::List(ref v) => v.clone(),
            Axis::Linspace { start, stop, num } => match num {
                0 => Vec::new(),
                1 => vec![start],
                _ => (0..num).map(|i| start + (stop - start) * f64::from(i) / f64::from(num - 1)).collect(),
            },
            Axis::Range { start, stop, step } => {
                let mut v = Vec::new();
                if step > 0.0 && step.is_finite() && start.is_finite() && stop.is_finite() {
                    let count = ((stop - start) / step * (1.0 + 1e-9) + 1e-9).floor();
                    if (0.0..1e6).contains(&count) {
                        for i in 0..=count as u64 {
                            v.push(start + step * i as f64);
                        }
                    }
                }
                v
            }
        }
    }
}

impl Seeds {
    /// The seeds in order.
    pub fn values(&self) -> Vec<u64> {
        match self {
            Seeds::Count(n) => (0..*n).collect(),
            Seeds::List(v) => v.clone(),
        }
    }
}
