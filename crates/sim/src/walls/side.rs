//! A wall as one step's force pass sees it, and a disk's contact with it (the scalar law; the
//! vector loop is [`super::avx512`]).

use crate::contact::{Coefficients, WallGeometry, disk_wall_geometry, hertz_disk_wall, wall_curvature};
use crate::error::Wall;
use crate::params::WallModel;

/// A wall as one step's force pass sees it (the scalar loop, and the AVX-512 one in
/// `crate::walls`).
#[derive(Debug, Clone, Copy)]
pub(crate) struct WallSide {
    pub wall: Wall,
    /// The wall's radius \[length\].
    pub radius: f64,
    /// Its signed curvature radius in `R_eff` ([`wall_curvature`]) \[length\].
    pub rwall: f64,
    /// The wall's radial velocity when the contact sees it (the geometric model's inner wall)
    /// \[length/time\].
    pub moving: Option<f64>,
}

/// A disk's contact with a wall.
pub(crate) struct WallContact {
    /// The wall's force on the disk \[force\].
    pub(crate) f: [f64; 2],
    /// The unit vector from the centre to the disk.
    pub(crate) rhat: [f64; 2],
    /// The disk's distance from the wall's surface \[length\].
    pub(crate) delta: f64,
}

impl WallSide {
    /// The wall of `model` at radius `radius` (moving at `v_in` if it is the inner wall).
    pub(crate) fn new(model: WallModel, wall: Wall, radius: f64, v_in: f64) -> Self {
        WallSide {
            wall,
            radius,
            rwall: wall_curvature(model, wall, radius),
            // (Only the geometric model's inner wall moves under the contacts.)
            moving: matches!((model, wall), (WallModel::Geometric, Wall::Inner)).then_some(v_in),
        }
    }

    /// The contact of a disk `[x, y, vx, vy]` of radius `ri` and mass `m` with this wall
    /// (`None` apart), or the distance by which its centre has crossed it.
    #[inline]
    pub(crate) fn contact<const DAMPED: bool>(
        &self,
        [x, y, vx, vy]: [f64; 4],
        ri: f64,
        m: f64,
        c: &Coefficients,
    ) -> std::result::Result<Option<WallContact>, f64> {
        match disk_wall_geometry(self.wall, x, y, ri, self.radius) {
            WallGeometry::Apart => Ok(None),
            WallGeometry::Crossed { distance } => Err(distance),
            WallGeometry::Contact { delta, del, rhat } => {
                let vwall = match self.moving {
                    Some(v) => [v * rhat[0], v * rhat[1]],
                    None => [0.0, 0.0],
                };
                let vr = [vx - vwall[0], vy - vwall[1]];
                let ccel = hertz_disk_wall::<DAMPED>(delta, del, vr, ri, m, self.rwall, c);
                Ok(Some(WallContact {
                    f: [del[0] * ccel, del[1] * ccel],
                    rhat,
                    delta,
                }))
            }
        }
    }
}
