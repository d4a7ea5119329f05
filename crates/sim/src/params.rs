//! Simulation parameters: one flat struct, every field with symbol, unit and default.
//!
//! Units are LAMMPS `lj` units throughout: lengths in the units of the radii (0.5, 0.7), masses
//! in disk masses, time derived (`[time] = sqrt([mass] [length] / [force])` with `[force]` the unit
//! in which `K_n d^(3/2) sqrt(R)` is measured).

use crate::error::{Result, SimError};
use serde::{Deserialize, Serialize};

/// Contact model of the two walls.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
pub enum WallModel {
    /// What LAMMPS 29 Sep 2021 `fix wall/gran/region ... hertz/history` computes on an
    /// origin-centred cylinder with a variable radius: curvature radius in `R_eff` is the
    /// cylinder's signed *diameter* (`+2 r_in` inner, `-2 r_out` outer) and the wall velocity is
    /// zero in the damping. The paper's runs used this.
    #[default]
    Lammps,
    /// Geometrically consistent: curvature radius `+r_in` / `-r_out`, and the inner wall's radial
    /// velocity `v_in` enters the normal damping.
    Geometric,
}

/// Parameters of the force field and the integrator.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SimParams {
    /// Normal stiffness `K_n` \[force/length^2\] (default 2e4; LAMMPS gran/hertz/history `kn`).
    pub kn: f64,
    /// Normal damping `gamma_n` \[1/(time length)\] (default 500; LAMMPS `gamma_n`). The damping
    /// force is `m_eff gamma_n sqrt(d R_eff) v_n`.
    pub gamma_n: f64,
    /// Viscous drag `nu` \[mass/time\] (default 0.9; LAMMPS `fix viscous`): `F = -nu v`, not
    /// scaled by mass.
    pub nu: f64,
    /// Wall contact model (default [`WallModel::Lammps`]).
    pub wall_model: WallModel,
    /// Clamp a contact's normal force at zero when damping would make it attractive
    /// (default false, as LAMMPS `limit_damping` off).
    pub limit_damping: bool,
    /// Time step `dt` \[time\] (default 1e-3). [`crate::default_time_step`] derives one from the
    /// Hertz contact time; [`crate::Simulation::new`] rejects an unstable one.
    pub dt: f64,
    /// Verlet-list skin \[length\] (default 0.3). Lists are rebuilt when a disk has moved more
    /// than half of it, or the inner wall more than half of it, since the last build.
    pub skin: f64,
    /// Minimum number of steps between two spatial re-sorts of the disks, done at a list
    /// rebuild (default 1000, as LAMMPS `atom_modify sort`). 0 disables re-sorting.
    pub sort_interval: u64,
    /// Smallest N for which the force pass runs in parallel with rayon (default 4096). The
    /// result is bitwise the same either way.
    pub parallel_min_disks: usize,
}

impl Default for SimParams {
    fn default() -> Self {
        Self {
            kn: 2e4,
            gamma_n: 500.0,
            nu: 0.9,
            wall_model: WallModel::Lammps,
            limit_damping: false,
            dt: 1e-3,
            skin: 0.3,
            sort_interval: 1000,
            parallel_min_disks: 4096,
        }
    }
}

impl SimParams {
    /// Checks every field; returns the first problem found.
    pub fn validate(&self) -> Result<()> {
        let nonneg = |name: &'static str, value: f64| {
            if !value.is_finite() {
                Err(SimError::NonFinite { name, value })
            } else if value < 0.0 {
                Err(SimError::BadParam {
                    name,
                    value,
                    valid: "must be >= 0",
                })
            } else {
                Ok(())
            }
        };
        let pos = |name: &'static str, value: f64| {
            if !value.is_finite() {
                Err(SimError::NonFinite { name, value })
            } else if value <= 0.0 {
                Err(SimError::BadParam {
                    name,
                    value,
                    valid: "must be > 0",
                })
            } else {
                Ok(())
            }
        };
        pos("kn", self.kn)?;
        nonneg("gamma_n", self.gamma_n)?;
        nonneg("nu", self.nu)?;
        pos("dt", self.dt)?;
        pos("skin", self.skin)?;
        Ok(())
    }
}
