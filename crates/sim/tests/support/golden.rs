//! The layout of `tests/data/lammps_golden.json`: written by `examples/lammps_golden.rs` (with
//! `lmp`), read by the parity test `matches_the_lammps_golden_file` in `tests/sim.rs`. One
//! definition for both, included by `#[path]`.

use serde::{Deserialize, Serialize};

/// One disk as LAMMPS dumped it (`id x y vx vy fx fy`). Not a `kappa_sim::DiskRecord`: a
/// dump row has no radius and mass, and the file's rows are this shape.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Row {
    pub id: u64,
    pub x: f64,
    pub y: f64,
    pub vx: f64,
    pub vy: f64,
    pub fx: f64,
    pub fy: f64,
}

/// A pressed packing (ids, positions, radii, masses 1, at rest), the drive run on it, and what
/// LAMMPS dumped at step 0 and after `steps` steps.
// (Each includer reads only some of the fields: the generator never reads, the test not all.)
#[allow(dead_code)]
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Golden {
    /// What the file is and how to regenerate it.
    pub about: String,
    /// The first line LAMMPS printed (its version).
    pub lammps: String,
    pub r_in: f64,
    pub r_out: f64,
    /// Drive amplitude and angular frequency (the deck's `2*PI/v_omega` period) and time step.
    pub delta: f64,
    pub omega: f64,
    pub dt: f64,
    pub steps: u64,
    pub id: Vec<u64>,
    pub x: Vec<f64>,
    pub y: Vec<f64>,
    pub radius: Vec<f64>,
    pub step0: Vec<Row>,
    pub final_state: Vec<Row>,
}
