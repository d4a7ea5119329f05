//! The serializable state of the system.
//!
//! The disks are in the simulator's current storage order, which it changes when it re-sorts
//! them spatially; `id` is the stable identity (the LAMMPS atom id). Use
//! [`State::sorted_by_id`] to read per-disk values in a fixed order.
//!
//! Positions and velocities are held once, as one `[x, y, vx, vy]` record per disk: the unit
//! the pair kernels load (one 32-byte access per disk) and the integrator updates. Read them
//! with [`State::x`], [`State::position`], [`State::xs`] and the like. Serialized, a state is
//! the plain arrays `id, x, y, vx, vy, fx, fy, radius, mass` and the walls and step.

use crate::error::{Result, SimError};
use serde::{Deserialize, Serialize};

/// Position and velocity of one disk, `[x, y, vx, vy]`, the unit the SIMD kernels load with
/// one 32-byte access.
#[repr(C, align(32))]
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub(crate) struct PosVel(pub [f64; 4]);

/// A record far from every disk: the state keeps one after the last disk, and the pair
/// kernels' padding pairs point at it and never touch.
pub(crate) const FAR: PosVel = PosVel([1e100, 1e100, 0.0, 0.0]);

/// Positions, velocities, forces, radii and masses of the disks plus the two walls.
///
/// The forces are those of the last force evaluation, and are part of the state because the
/// damping they contain saw the half-step velocity, which the state does not keep: velocity
/// Verlet resumed from `(x, v)` alone would not give the same bits.
#[derive(Debug, Clone, PartialEq)]
pub struct State {
    /// Stable disk identity (LAMMPS atom id), unique.
    pub id: Vec<u64>,
    /// `[x, y, vx, vy]` per disk \[length, length/time\], origin at the centre of the annulus,
    /// and [`FAR`] at index N.
    pub(crate) pv: Vec<PosVel>,
    /// Force x \[force\] of the last evaluation (pairs, walls, viscous).
    pub fx: Vec<f64>,
    /// Force y \[force\] of the last evaluation.
    pub fy: Vec<f64>,
    /// Disk radius R \[length\], > 0.
    pub radius: Vec<f64>,
    /// Disk mass m \[mass\], > 0: one entry when every disk has the same (see
    /// [`State::mass`], [`State::uniform_mass`]), else one per disk.
    pub(crate) mass: Vec<f64>,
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

/// The serialized form of a [`State`], as read: every per-disk quantity as its own array.
#[derive(Deserialize)]
#[serde(rename = "State", deny_unknown_fields)]
struct StateIn {
    id: Vec<u64>,
    x: Vec<f64>,
    y: Vec<f64>,
    vx: Vec<f64>,
    vy: Vec<f64>,
    fx: Vec<f64>,
    fy: Vec<f64>,
    radius: Vec<f64>,
    mass: Vec<f64>,
    r_in: f64,
    v_in: f64,
    r_out: f64,
    step: u64,
}

/// The same fields, as written, borrowed from the state (no copy).
#[derive(Serialize)]
#[serde(rename = "State", bound = "X: Iterator<Item = f64> + Clone, M: Iterator<Item = f64> + Clone")]
struct StateOut<'a, X, M> {
    id: &'a [u64],
    x: Column<X>,
    y: Column<X>,
    vx: Column<X>,
    vy: Column<X>,
    fx: &'a [f64],
    fy: &'a [f64],
    radius: &'a [f64],
    mass: Column<M>,
    r_in: f64,
    v_in: f64,
    r_out: f64,
    step: u64,
}

/// A sequence serialized from an iterator.
struct Column<I>(I);

impl<I: Iterator<Item = f64> + Clone> Serialize for Column<I> {
    fn serialize<S: serde::Serializer>(&self, serializer: S) -> std::result::Result<S::Ok, S::Error> {
        serializer.collect_seq(self.0.clone())
    }
}

impl Serialize for State {
    fn serialize<S: serde::Serializer>(&self, serializer: S) -> std::result::Result<S::Ok, S::Error> {
        StateOut {
            id: &self.id,
            x: Column(self.column(0)),
            y: Column(self.column(1)),
            vx: Column(self.column(2)),
            vy: Column(self.column(3)),
            fx: &self.fx,
            fy: &self.fy,
            radius: &self.radius,
            mass: Column(self.masses()),
            r_in: self.r_in,
            v_in: self.v_in,
            r_out: self.r_out,
            step: self.step,
        }
        .serialize(serializer)
    }
}

impl<'de> Deserialize<'de> for State {
    fn deserialize<D: serde::Deserializer<'de>>(deserializer: D) -> std::result::Result<Self, D::Error> {
        let a = StateIn::deserialize(deserializer)?;
        Self::from_parts(a.id, [a.x, a.y, a.vx, a.vy], [a.fx, a.fy, a.radius, a.mass], a.r_in, a.v_in, a.r_out, a.step)
            .map_err(|e| serde::de::Error::custom(format!("state: {e}")))
    }
}

/// One mass when every disk has the same, bit for bit (then the state keeps one number),
/// else all of them.
fn compact_masses(mass: Vec<f64>) -> Vec<f64> {
    match mass.first() {
        Some(&m0) if mass.iter().all(|m| m.to_bits() == m0.to_bits()) => vec![m0],
        _ => mass,
    }
}

/// The records of equally long columns, and [`FAR`] last.
fn records(x: &[f64], y: &[f64], vx: &[f64], vy: &[f64]) -> Vec<PosVel> {
    let mut pv = Vec::with_capacity(x.len() + 1);
    pv.extend((0..x.len()).map(|i| PosVel([x[i], y[i], vx[i], vy[i]])));
    pv.push(FAR);
    pv
}

impl State {
    /// Builds a state at rest (zero velocities and forces) from positions, radii and masses,
    /// with ids `1..=N` in the given order.
    pub fn at_rest(x: Vec<f64>, y: Vec<f64>, radius: Vec<f64>, mass: Vec<f64>, r_in: f64, r_out: f64) -> Result<Self> {
        let n = x.len();
        Self::from_arrays((1..=n as u64).collect(), x, y, vec![0.0; n], vec![0.0; n], radius, mass, r_in, r_out)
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
        let state = Self::from_parts(id, [x, y, vx, vy], [vec![0.0; n], vec![0.0; n], radius, mass], r_in, 0.0, r_out, 0)?;
        state.validate()?;
        Ok(state)
    }

    /// Assembles a state from every array and scalar as they are (a file's contents, bit for
    /// bit); fails only when an array's length differs from `id`'s. Call [`State::validate`]
    /// for the other checks.
    #[allow(clippy::too_many_arguments)]
    pub fn from_parts(
        id: Vec<u64>,
        [x, y, vx, vy]: [Vec<f64>; 4],
        [fx, fy, radius, mass]: [Vec<f64>; 4],
        r_in: f64,
        v_in: f64,
        r_out: f64,
        step: u64,
    ) -> Result<Self> {
        let n = id.len();
        for (field, len) in [
            ("x", x.len()),
            ("y", y.len()),
            ("vx", vx.len()),
            ("vy", vy.len()),
            ("fx", fx.len()),
            ("fy", fy.len()),
            ("radius", radius.len()),
            ("mass", mass.len()),
        ] {
            if len != n {
                return Err(SimError::LengthMismatch { field, got: len, expected: n });
            }
        }
        Ok(Self {
            id,
            pv: records(&x, &y, &vx, &vy),
            fx,
            fy,
            radius,
            mass: compact_masses(mass),
            r_in,
            v_in,
            r_out,
            step,
        })
    }

    /// Mass of disk `i` \[mass\].
    #[inline]
    pub fn mass(&self, i: usize) -> f64 {
        assert!(i < self.len(), "disk {i} of {}", self.len());
        if self.mass.len() == 1 { self.mass[0] } else { self.mass[i] }
    }

    /// The masses in storage order \[mass\].
    pub fn masses(&self) -> impl ExactSizeIterator<Item = f64> + Clone + '_ {
        let uniform = self.uniform_mass();
        (0..self.len()).map(move |i| uniform.unwrap_or_else(|| self.mass[i]))
    }

    /// The mass of every disk when all are the same (bit for bit) \[mass\].
    #[inline]
    pub fn uniform_mass(&self) -> Option<f64> {
        (self.mass.len() == 1).then(|| self.mass[0])
    }

    /// The masses as stored: one when [`State::uniform_mass`], else one per disk.
    pub(crate) fn mass_storage(&self) -> &Vec<f64> {
        &self.mass
    }

    /// Position x of disk `i` (storage order) \[length\].
    #[inline]
    pub fn x(&self, i: usize) -> f64 {
        self.disk(i)[0]
    }

    /// Position y of disk `i` \[length\].
    #[inline]
    pub fn y(&self, i: usize) -> f64 {
        self.disk(i)[1]
    }

    /// Velocity x of disk `i` \[length/time\].
    #[inline]
    pub fn vx(&self, i: usize) -> f64 {
        self.disk(i)[2]
    }

    /// Velocity y of disk `i` \[length/time\].
    #[inline]
    pub fn vy(&self, i: usize) -> f64 {
        self.disk(i)[3]
    }

    /// `[x, y]` of disk `i` \[length\].
    #[inline]
    pub fn position(&self, i: usize) -> [f64; 2] {
        let d = self.disk(i);
        [d[0], d[1]]
    }

    /// `[vx, vy]` of disk `i` \[length/time\].
    #[inline]
    pub fn velocity(&self, i: usize) -> [f64; 2] {
        let d = self.disk(i);
        [d[2], d[3]]
    }

    /// Sets the position of disk `i` \[length\] (a simulation holding the state rebuilds its
    /// lists, see [`crate::Simulation::state_mut`]).
    #[inline]
    pub fn set_position(&mut self, i: usize, [x, y]: [f64; 2]) {
        let d = self.disk_mut(i);
        d[0] = x;
        d[1] = y;
    }

    /// Sets the velocity of disk `i` \[length/time\].
    #[inline]
    pub fn set_velocity(&mut self, i: usize, [vx, vy]: [f64; 2]) {
        let d = self.disk_mut(i);
        d[2] = vx;
        d[3] = vy;
    }

    /// Sets every velocity to zero.
    pub fn zero_velocities(&mut self) {
        let n = self.len();
        for d in &mut self.pv[..n] {
            d.0[2] = 0.0;
            d.0[3] = 0.0;
        }
    }

    /// The positions x in storage order \[length\].
    pub fn xs(&self) -> impl ExactSizeIterator<Item = f64> + Clone + '_ {
        self.column(0)
    }

    /// The positions y in storage order \[length\].
    pub fn ys(&self) -> impl ExactSizeIterator<Item = f64> + Clone + '_ {
        self.column(1)
    }

    /// The velocities x in storage order \[length/time\].
    pub fn vxs(&self) -> impl ExactSizeIterator<Item = f64> + Clone + '_ {
        self.column(2)
    }

    /// The velocities y in storage order \[length/time\].
    pub fn vys(&self) -> impl ExactSizeIterator<Item = f64> + Clone + '_ {
        self.column(3)
    }

    /// `[x, y, vx, vy]` of disk `i`.
    #[inline]
    fn disk(&self, i: usize) -> &[f64; 4] {
        assert!(i < self.len(), "disk {i} of {}", self.len());
        &self.pv[i].0
    }

    #[inline]
    fn disk_mut(&mut self, i: usize) -> &mut [f64; 4] {
        assert!(i < self.len(), "disk {i} of {}", self.len());
        &mut self.pv[i].0
    }

    fn column(&self, c: usize) -> impl ExactSizeIterator<Item = f64> + Clone + '_ {
        self.pv[..self.len()].iter().map(move |r| r.0[c])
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
        if self.pv.len() != n + 1 {
            return Err(SimError::LengthMismatch {
                field: "x",
                got: self.pv.len().saturating_sub(1),
                expected: n,
            });
        }
        for (field, len) in [
            ("fx", self.fx.len()),
            ("fy", self.fy.len()),
            ("radius", self.radius.len()),
            ("mass", if self.mass.len() == 1 { n } else { self.mass.len() }),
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
            let [x, y, vx, vy] = self.pv[i].0;
            for (field, value) in [("x", x), ("y", y), ("vx", vx), ("vy", vy), ("fx", self.fx[i]), ("fy", self.fy[i])] {
                if !value.is_finite() {
                    return Err(SimError::NonFiniteDisk { id, field, value });
                }
            }
            let r = self.radius[i];
            if !(r.is_finite() && r > 0.0) {
                return Err(SimError::BadRadius { id, value: r });
            }
            let m = self.mass(i);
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
            let [x, y] = self.position(i);
            let dist = (x * x + y * y).sqrt();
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
                x: self.x(i),
                y: self.y(i),
                vx: self.vx(i),
                vy: self.vy(i),
                fx: self.fx[i],
                fy: self.fy[i],
                radius: self.radius[i],
                mass: self.mass(i),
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
            .map(|i| {
                let [vx, vy] = self.velocity(i);
                0.5 * self.mass(i) * (vx * vx + vy * vy)
            })
            .sum()
    }

    /// Largest force magnitude of the last evaluation.
    pub fn max_force(&self) -> f64 {
        (0..self.len())
            .map(|i| (self.fx[i] * self.fx[i] + self.fy[i] * self.fy[i]).sqrt())
            .fold(0.0, f64::max)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn three(mass: Vec<f64>) -> State {
        let mut s = State::at_rest(vec![1.0, -2.0, 0.5], vec![2.0, 0.25, -3.0], vec![0.5, 0.7, 0.5], mass, 0.5, 10.0).unwrap();
        s.set_velocity(1, [0.125, -0.5]);
        s.fx[2] = 3.0;
        s
    }

    /// A state serializes as the plain arrays, every disk's mass included, in the field order
    /// of the files written before the records (JSON and postcard read back bit for bit), and
    /// equal masses are held once.
    #[test]
    fn serialized_form_is_the_plain_arrays() {
        let json = r#"{"id":[1,2,3],"x":[1.0,-2.0,0.5],"y":[2.0,0.25,-3.0],"vx":[0.0,0.125,0.0],"vy":[0.0,-0.5,0.0],"fx":[0.0,0.0,3.0],"fy":[0.0,0.0,0.0],"radius":[0.5,0.7,0.5],"mass":[1.0,1.0,1.0],"r_in":0.5,"v_in":0.0,"r_out":10.0,"step":0}"#;
        let uniform = three(vec![1.0; 3]);
        assert_eq!(uniform.uniform_mass(), Some(1.0));
        assert_eq!(uniform.mass_storage().len(), 1);
        assert_eq!(serde_json::to_string(&uniform).unwrap(), json);
        assert_eq!(serde_json::from_str::<State>(json).unwrap(), uniform);
        let mixed = three(vec![1.0, 1.96, 1.0]);
        assert_eq!(mixed.uniform_mass(), None);
        assert_eq!(mixed.masses().collect::<Vec<_>>(), [1.0, 1.96, 1.0]);
        let text = serde_json::to_string(&mixed).unwrap();
        assert!(text.contains(r#""mass":[1.0,1.96,1.0]"#), "{text}");
        for s in [uniform, mixed] {
            let bytes = postcard::to_allocvec(&s).unwrap();
            assert_eq!(postcard::from_bytes::<State>(&bytes).unwrap(), s);
        }
        // Arrays of the wrong length are refused when read.
        let short = json.replace(r#""vy":[0.0,-0.5,0.0]"#, r#""vy":[0.0,-0.5]"#);
        let err = serde_json::from_str::<State>(&short).unwrap_err().to_string();
        assert!(err.contains("vy"), "{err}");
    }
}
