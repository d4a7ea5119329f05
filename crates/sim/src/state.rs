//! The serializable state of the system, in structure-of-arrays form.
//!
//! The arrays are in the simulator's current storage order, which it changes when it re-sorts
//! the disks spatially; `id` is the stable identity (the LAMMPS atom id). Use
//! [`State::sorted_by_id`] to read per-disk values in a fixed order.

use crate::error::{Result, SimError};
use serde::{Deserialize, Serialize};

/// Positions, velocities, forces, radii and masses of the disks plus the two walls.
///
/// The forces are those of the last force evaluation, and are part of the state because the
/// damping they contain saw the half-step velocity, which the state does not keep: velocity
/// Verlet resumed from `(x, v)` alone would not give the same bits.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct State {
    /// Stable disk identity (LAMMPS atom id), unique.
    pub id: Vec<u64>,
    /// Position x \[length\], origin at the centre of the annulus.
    pub x: Vec<f64>,
    /// Position y \[length\].
    pub y: Vec<f64>,
    /// Velocity x \[length/time\].
    pub vx: Vec<f64>,
    /// Velocity y \[length/time\].
    pub vy: Vec<f64>,
    /// Force x \[force\] of the last evaluation (pairs, walls, viscous).
    pub fx: Vec<f64>,
    /// Force y \[force\] of the last evaluation.
    pub fy: Vec<f64>,
    /// Disk radius R \[length\], > 0.
    pub radius: Vec<f64>,
    /// Disk mass m \[mass\], > 0.
    pub mass: Vec<f64>,
    /// Inner wall radius r_in \[length\], set by the caller each step.
    pub r_in: f64,
    /// Inner wall radial velocity v_in \[length/time\] (positive outward); used only by
    /// [`crate::WallModel::Geometric`].
    pub v_in: f64,
    /// Outer wall radius r_out \[length\], fixed.
    pub r_out: f64,
    /// Number of time steps taken so far.
    pub step: u64,
}

/// One disk's values, as returned by [`State::sorted_by_id`].
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct DiskRecord {
    pub id: u64,
    pub x: f64,
    pub y: f64,
    pub vx: f64,
    pub vy: f64,
    pub fx: f64,
    pub fy: f64,
    pub radius: f64,
    pub mass: f64,
}

impl State {
    /// Builds a state at rest (zero velocities and forces) from positions, radii and masses,
    /// with ids `1..=N` in the given order.
    pub fn at_rest(x: Vec<f64>, y: Vec<f64>, radius: Vec<f64>, mass: Vec<f64>, r_in: f64, r_out: f64) -> Result<Self> {
        let n = x.len();
        let state = Self {
            id: (1..=n as u64).collect(),
            x,
            y,
            vx: vec![0.0; n],
            vy: vec![0.0; n],
            fx: vec![0.0; n],
            fy: vec![0.0; n],
            radius,
            mass,
            r_in,
            v_in: 0.0,
            r_out,
            step: 0,
        };
        state.validate()?;
        Ok(state)
    }

    /// Builds a state from full arrays (ids, positions, velocities, radii, masses); forces zero.
    #[allow(clippy::too_many_arguments)]
    pub fn from_arrays(
        id: Vec<u64>,
        x: Vec<f64>,
        y: Vec<f64>,
        vx: Vec<f64>,
        vy: Vec<f64>,
        radius: Vec<f64>,
        mass: Vec<f64>,
        r_in: f64,
        r_out: f64,
    ) -> Result<Self> {
        let n = id.len();
        let state = Self {
            id,
            x,
            y,
            vx,
            vy,
            fx: vec![0.0; n],
            fy: vec![0.0; n],
            radius,
            mass,
            r_in,
            v_in: 0.0,
            r_out,
            step: 0,
        };
        state.validate()?;
        Ok(state)
    }

    /// Number of disks.
    pub fn len(&self) -> usize {
        self.id.len()
    }

    /// True when there are no disks (never for a validated state).
    pub fn is_empty(&self) -> bool {
        self.id.is_empty()
    }

    /// Checks lengths, ids, finiteness, radii, masses, walls, and that every disk centre lies
    /// strictly inside the annulus.
    pub fn validate(&self) -> Result<()> {
        let n = self.id.len();
        if n == 0 {
            return Err(SimError::NoDisks);
        }
        for (field, len) in [
            ("x", self.x.len()),
            ("y", self.y.len()),
            ("vx", self.vx.len()),
            ("vy", self.vy.len()),
            ("fx", self.fx.len()),
            ("fy", self.fy.len()),
            ("radius", self.radius.len()),
            ("mass", self.mass.len()),
        ] {
            if len != n {
                return Err(SimError::LengthMismatch { field, got: len, expected: n });
            }
        }
        for (name, value) in [("r_in", self.r_in), ("v_in", self.v_in), ("r_out", self.r_out)] {
            if !value.is_finite() {
                return Err(SimError::NonFinite { name, value });
            }
        }
        if !(self.r_in > 0.0 && self.r_out > self.r_in) {
            return Err(SimError::BadWalls {
                r_in: self.r_in,
                r_out: self.r_out,
            });
        }
        let mut ids = self.id.clone();
        ids.sort_unstable();
        if let Some(w) = ids.windows(2).find(|w| w[0] == w[1]) {
            return Err(SimError::DuplicateId { id: w[0] });
        }
        for i in 0..n {
            let id = self.id[i];
            for (field, value) in [
                ("x", self.x[i]),
                ("y", self.y[i]),
                ("vx", self.vx[i]),
                ("vy", self.vy[i]),
                ("fx", self.fx[i]),
                ("fy", self.fy[i]),
            ] {
                if !value.is_finite() {
                    return Err(SimError::NonFiniteDisk { id, field, value });
                }
            }
            let r = self.radius[i];
            if !(r.is_finite() && r > 0.0) {
                return Err(SimError::BadRadius { id, value: r });
            }
            let m = self.mass[i];
            if !(m.is_finite() && m > 0.0) {
                return Err(SimError::BadMass { id, value: m });
            }
        }
        self.check_inside_walls()
    }

    /// Fails with [`SimError::WallCrossed`] for the first disk (in storage order) whose centre
    /// is not strictly between the walls.
    pub fn check_inside_walls(&self) -> Result<()> {
        for i in 0..self.len() {
            let dist = (self.x[i] * self.x[i] + self.y[i] * self.y[i]).sqrt();
            if dist <= self.r_in {
                return Err(SimError::WallCrossed {
                    id: self.id[i],
                    wall: crate::Wall::Inner,
                    distance: dist,
                    wall_radius: self.r_in,
                });
            }
            if dist >= self.r_out {
                return Err(SimError::WallCrossed {
                    id: self.id[i],
                    wall: crate::Wall::Outer,
                    distance: dist,
                    wall_radius: self.r_out,
                });
            }
        }
        Ok(())
    }

    /// Per-disk records sorted by id.
    pub fn sorted_by_id(&self) -> Vec<DiskRecord> {
        let mut out: Vec<DiskRecord> = (0..self.len())
            .map(|i| DiskRecord {
                id: self.id[i],
                x: self.x[i],
                y: self.y[i],
                vx: self.vx[i],
                vy: self.vy[i],
                fx: self.fx[i],
                fy: self.fy[i],
                radius: self.radius[i],
                mass: self.mass[i],
            })
            .collect();
        out.sort_unstable_by_key(|d| d.id);
        out
    }

    /// Packing fraction of the annulus: sum of disk areas over `pi (r_out^2 - r_in^2)`.
    pub fn packing_fraction(&self) -> f64 {
        let disks: f64 = self.radius.iter().map(|r| r * r).sum();
        disks / (self.r_out * self.r_out - self.r_in * self.r_in)
    }

    /// Kinetic energy `sum m v^2 / 2` \[energy\].
    pub fn kinetic_energy(&self) -> f64 {
        (0..self.len())
            .map(|i| 0.5 * self.mass[i] * (self.vx[i] * self.vx[i] + self.vy[i] * self.vy[i]))
            .sum()
    }

    /// Largest force magnitude of the last evaluation.
    pub fn max_force(&self) -> f64 {
        (0..self.len())
            .map(|i| (self.fx[i] * self.fx[i] + self.fy[i] * self.fy[i]).sqrt())
            .fold(0.0, f64::max)
    }
}
