//! The `/cost` group of `result.h5` and `packing.h5`: what the job cost, summed over its
//! sessions, and per phase ([`kappa_protocol::cost`]).
//!
//! Layout (docs/store.md):
//! - `/cost` attributes: `sessions` u64 (one, plus one per resume), `wall_seconds` f64 \[s\]
//!   (the job's own wall-clock time, summed over its sessions), `cpu_seconds` f64 \[s\] (its
//!   phases' CPU time; NaN where the kernel does not say), `particle_steps` u64 (disk-steps of
//!   driving), `force_evaluations` u64 (FIRE force evaluations of the phases that count them).
//! - `/cost/<phase>` per phase run (`preparation`, `moduli`, `inflate`, `train`, `measure`,
//!   `stationarity`, `fit`, `static`), attributes `wall_seconds`, `cpu_seconds` \[s\],
//!   `particle_steps` u64, `force_evaluations` u64 (absent where not counted: the moduli
//!   box's), `disks` u64 (the disks the phase works on).
//!
//! A file written before costs were kept has no `/cost`: it reads as `None`, never an error.
//! A phase this kappa does not know (written by a later one) is skipped.

use std::path::Path;

pub use kappa_protocol::cost::{CostPhase, JobCost, PhaseCost};

use crate::STORE_FORMAT_VERSION;
use crate::h5::{H5Error, H5Group, H5Reader};
use crate::layout::LayoutError;
use crate::units;

/// Name of the group.
pub const COST_GROUP: &str = "cost";

/// Writes `cost` as the `/cost` group under `root`.
pub fn write_cost(root: &H5Group, cost: &JobCost) -> Result<(), H5Error> {
    let g = root.create_group(COST_GROUP)?;
    g.set_u64_in("sessions", u64::from(cost.sessions), &units::COST_SESSIONS)?;
    g.set_f64_in("wall_seconds", cost.wall_seconds, &units::COST_WALL_SECONDS)?;
    g.set_f64_in("cpu_seconds", cost.cpu_seconds(), &units::CPU_SECONDS)?;
    g.set_u64_in("particle_steps", cost.particle_steps(), &units::DRIVE_PARTICLE_STEPS)?;
    g.set_u64_in("force_evaluations", cost.force_evaluations(), &units::FIRE_FORCE_EVALUATIONS)?;
    for (phase, c) in &cost.phases {
        let p = g.create_group(phase.name())?;
        p.set_f64_in("wall_seconds", c.wall_seconds, &units::PHASE_WALL_SECONDS)?;
        p.set_f64_in("cpu_seconds", c.cpu_seconds, &units::PHASE_CPU_SECONDS)?;
        p.set_u64_in("particle_steps", c.particle_steps, &units::DRIVE_PARTICLE_STEPS)?;
        if let Some(e) = c.force_evaluations {
            p.set_u64_in("force_evaluations", e, &units::FIRE_FORCE_EVALUATIONS)?;
        }
        p.set_u64_in("disks", c.disks, &units::COST_DISKS)?;
    }
    Ok(())
}

/// Reads the `/cost` group under `root`; `None` when the file has none.
pub fn read_cost(root: &H5Group) -> Result<Option<JobCost>, H5Error> {
    if !root.has(COST_GROUP) {
        return Ok(None);
    }
    let g = root.group(COST_GROUP)?;
    let mut phases = std::collections::BTreeMap::new();
    for name in g.member_names()? {
        let Some(phase) = CostPhase::from_name(&name) else { continue };
        let p = g.group(&name)?;
        phases.insert(
            phase,
            PhaseCost {
                wall_seconds: p.get_f64("wall_seconds")?,
                cpu_seconds: p.get_f64("cpu_seconds")?,
                particle_steps: p.get_u64("particle_steps")?,
                force_evaluations: if p.has_attr("force_evaluations") {
                    Some(p.get_u64("force_evaluations")?)
                } else {
                    None
                },
                disks: p.get_u64("disks")?,
            },
        );
    }
    Ok(Some(JobCost {
        sessions: g.get_u32("sessions")?,
        wall_seconds: g.get_f64("wall_seconds")?,
        phases,
    }))
}

/// The cost recorded in a store file (`result.h5` or `packing.h5`) alone, without reading
/// (or verifying) the rest: for `kappa status` and `kappa plan`, after the runner has checked
/// the file. `None` when the file has no `/cost`.
pub fn read_cost_of(path: impl AsRef<Path>) -> Result<Option<JobCost>, LayoutError> {
    let r = H5Reader::open(path.as_ref(), u64::from(STORE_FORMAT_VERSION))?;
    Ok(read_cost(&r.root()?)?)
}
