//! What a trajectory writer is given: one frame of disks, how to colour them, and what a
//! LAMMPS dump holds beyond positions ([`crate::trajectory`] writes MCAP, `trajectory_dump.rs`
//! the dump; both read these).

/// How disks are coloured in a frame.
#[derive(Debug, Clone, Copy)]
pub enum Colouring<'a> {
    /// Small disks blue, large disks orange (split at the mean radius).
    Species,
    /// Diverging blue-white-red by a signed value per disk (e.g. the radial displacement),
    /// saturating at `+-scale`.
    Signed {
        /// One value per disk.
        values: &'a [f64],
        /// The magnitude shown fully saturated.
        scale: f64,
    },
}

/// One frame of disks.
#[derive(Debug, Clone, Copy)]
pub struct DiskFrame<'a> {
    /// Simulation time \[time\].
    pub time: f64,
    /// Centres, x \[length\].
    pub x: &'a [f64],
    /// Centres, y \[length\].
    pub y: &'a [f64],
    /// Radii \[length\].
    pub radius: &'a [f64],
    /// Inner wall radius \[length\].
    pub r_in: f64,
    /// Outer wall radius \[length\].
    pub r_out: f64,
    /// Colours.
    pub colouring: Colouring<'a>,
    /// The disks' ids, velocities and forces, which a LAMMPS dump holds (MCAP does not).
    pub motion: Option<Motion<'a>>,
}

/// What a LAMMPS dump frame holds beyond positions and radii, in the frame's disk order.
#[derive(Debug, Clone, Copy)]
pub struct Motion<'a> {
    /// Time step index.
    pub step: u64,
    /// Disk ids (LAMMPS atom ids).
    pub id: &'a [u64],
    /// Velocities x \[length/time\].
    pub vx: &'a [f64],
    /// Velocities y \[length/time\].
    pub vy: &'a [f64],
    /// Forces x of the last evaluation \[force\].
    pub fx: &'a [f64],
    /// Forces y of the last evaluation \[force\].
    pub fy: &'a [f64],
}
