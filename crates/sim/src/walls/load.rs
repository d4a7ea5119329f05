//! What the walls felt in a force evaluation, and the per-step observer of a run.

use crate::error::Wall;
use serde::{Deserialize, Serialize};

/// What one wall felt in the last force evaluation.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct WallLoad {
    /// Number of disks touching the wall (centre-to-surface distance < radius).
    pub contacts: u32,
    /// Total force x the disks exert on the wall \[force\] (minus the sum of the wall forces on
    /// the disks; damping included).
    pub fx: f64,
    /// Total force y the disks exert on the wall \[force\].
    pub fy: f64,
    /// Sum over contacts of the normal force pushing the disks away from the wall, into the
    /// annulus \[force\]; positive when the wall is compressed.
    pub normal: f64,
}

impl WallLoad {
    /// Counts a contact whose force on the disk is `f`, with `radial` its component along the
    /// unit vector from the centre to the disk: the wall feels `-f`, and the normal force is
    /// `radial` on the inner wall, `-radial` on the outer one.
    #[inline]
    pub(crate) fn add_contact(&mut self, wall: Wall, f: [f64; 2], radial: f64) {
        self.contacts += 1;
        self.fx -= f[0];
        self.fy -= f[1];
        self.normal += match wall {
            Wall::Inner => radial,
            Wall::Outer => -radial,
        };
    }
}

/// Loads of both walls.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct WallLoads {
    pub inner: WallLoad,
    pub outer: WallLoad,
}

/// What a run calls after each step's force evaluation with the step count and the walls'
/// loads ([`Simulation::run_steps_observed`](crate::Simulation::run_steps_observed)).
pub type LoadObserver<'a> = &'a mut dyn FnMut(u64, &WallLoads);
