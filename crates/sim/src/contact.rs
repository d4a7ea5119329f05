//! Pairwise contact kernels, pure functions named for their operands.
//!
//! The floating-point operations are those of LAMMPS (`pair_gran_hertz_history.cpp`,
//! `fix_wall_gran.cpp` `hertz_history`, `region_cylinder.cpp`), in the same order, so that the
//! results agree bit for bit per contact. The force on the first operand is `del * ccel`.

use crate::error::Wall;
use crate::params::{SimParams, WallModel};

/// The contact coefficients the kernels need, copied out of [`SimParams`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Coefficients {
    /// `K_n` \[force/length^2\].
    pub kn: f64,
    /// `gamma_n` \[1/(time length)\].
    pub gamma_n: f64,
    /// Clamp attractive normal forces at zero.
    pub limit_damping: bool,
}

impl From<&SimParams> for Coefficients {
    fn from(p: &SimParams) -> Self {
        Self {
            kn: p.kn,
            gamma_n: p.gamma_n,
            limit_damping: p.limit_damping,
        }
    }
}

/// Hertz disk–disk contact (LAMMPS `gran/hertz/history` with `Kt = 0`, no friction).
///
/// `del = x_i - x_j`, `rsq = |del|^2` (the caller has checked `rsq < (r_i + r_j)^2`), `dv = v_i -
/// v_j`. Returns `ccel`: the force on `i` is `del * ccel`, on `j` its negative. With `DAMPED =
/// false` the damping term is zero (the conservative force, same bits as zero velocity).
#[inline(always)]
#[allow(clippy::too_many_arguments)]
pub fn hertz_disk_disk<const DAMPED: bool>(del: [f64; 2], rsq: f64, dv: [f64; 2], ri: f64, rj: f64, mi: f64, mj: f64, c: &Coefficients) -> f64 {
    hertz_disk_disk_meff::<DAMPED>(del, rsq, dv, ri, rj, effective_mass(mi, mj), c)
}

/// `m_eff = m_i m_j / (m_i + m_j)`, as LAMMPS computes it.
#[inline(always)]
pub fn effective_mass(mi: f64, mj: f64) -> f64 {
    mi * mj / (mi + mj)
}

/// [`hertz_disk_disk`] with the effective mass given (the same bits when `meff` is
/// [`effective_mass`] of the two masses).
#[inline(always)]
pub fn hertz_disk_disk_meff<const DAMPED: bool>(del: [f64; 2], rsq: f64, dv: [f64; 2], ri: f64, rj: f64, meff: f64, c: &Coefficients) -> f64 {
    let radsum = ri + rj;
    let r = rsq.sqrt();
    let rinv = 1.0 / r;
    let damp = if DAMPED {
        let rsqinv = 1.0 / rsq;
        let vnnr = dv[0] * del[0] + dv[1] * del[1];
        meff * c.gamma_n * vnnr * rsqinv
    } else {
        0.0
    };
    let mut ccel = c.kn * (radsum - r) * rinv - damp;
    let polyhertz = ((radsum - r) * ri * rj / radsum).sqrt();
    ccel *= polyhertz;
    if c.limit_damping && ccel < 0.0 {
        ccel = 0.0;
    }
    ccel
}

/// Elastic energy `(2/5) K_n sqrt(R_eff) d^(5/2)` of a disk–disk contact of overlap `d > 0`.
#[inline(always)]
pub fn hertz_disk_disk_energy(d: f64, ri: f64, rj: f64, kn: f64) -> f64 {
    let polyhertz = (d * ri * rj / (ri + rj)).sqrt();
    0.4 * kn * d * d * polyhertz
}

/// Geometry of a disk near a wall, as LAMMPS's `RegCylinder::surface_exterior/interior`
/// computes it for an origin-centred cylinder.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum WallGeometry {
    /// The centre is on or beyond the wall.
    Crossed { distance: f64 },
    /// Not touching: the gap to the wall surface is at least the radius.
    Apart,
    /// Touching: `delta` is the distance from the centre to the wall surface (< radius), `del`
    /// the vector from the nearest wall point to the centre, `rhat` the unit radial vector.
    Contact { delta: f64, del: [f64; 2], rhat: [f64; 2] },
}

/// Where disk centre `(x, y)` of radius `ri` is relative to a wall of radius `wall_radius`.
#[inline(always)]
pub fn disk_wall_geometry(wall: Wall, x: f64, y: f64, ri: f64, wall_radius: f64) -> WallGeometry {
    let r = (x * x + y * y).sqrt();
    let delta = match wall {
        Wall::Inner => {
            if r <= wall_radius {
                return WallGeometry::Crossed { distance: r };
            }
            r - wall_radius
        }
        Wall::Outer => {
            if r >= wall_radius {
                return WallGeometry::Crossed { distance: r };
            }
            wall_radius - r
        }
    };
    if delta < ri {
        let s = 1.0 - wall_radius / r;
        WallGeometry::Contact {
            delta,
            del: [x * s, y * s],
            rhat: [x / r, y / r],
        }
    } else {
        WallGeometry::Apart
    }
}

/// Signed curvature radius `rwall` of a wall in `R_eff = R rwall / (rwall + R)`.
#[inline(always)]
pub fn wall_curvature(model: WallModel, wall: Wall, wall_radius: f64) -> f64 {
    match (model, wall) {
        (WallModel::Lammps, Wall::Inner) => 2.0 * wall_radius,
        (WallModel::Lammps, Wall::Outer) => -2.0 * wall_radius,
        (WallModel::Geometric, Wall::Inner) => wall_radius,
        (WallModel::Geometric, Wall::Outer) => -wall_radius,
    }
}

/// Hertz disk–wall contact (LAMMPS `fix wall/gran ... hertz/history` `hertz_history`).
///
/// `delta` is the centre-to-surface distance (LAMMPS's `contact.r`), `del` the vector from the
/// wall point to the centre, `vr = v_i - v_wall`, `rwall` the signed curvature radius. Returns
/// `ccel`: the force on the disk is `del * ccel`.
#[inline(always)]
pub fn hertz_disk_wall<const DAMPED: bool>(delta: f64, del: [f64; 2], vr: [f64; 2], radius: f64, meff: f64, rwall: f64, c: &Coefficients) -> f64 {
    let rsq = delta * delta;
    let r = rsq.sqrt();
    let rinv = 1.0 / r;
    let damp = if DAMPED {
        let rsqinv = 1.0 / rsq;
        let vnnr = vr[0] * del[0] + vr[1] * del[1];
        meff * c.gamma_n * vnnr * rsqinv
    } else {
        0.0
    };
    let mut ccel = c.kn * (radius - r) * rinv - damp;
    let polyhertz = ((radius - r) * radius * rwall / (rwall + radius)).sqrt();
    ccel *= polyhertz;
    if c.limit_damping && ccel < 0.0 {
        ccel = 0.0;
    }
    ccel
}

/// Elastic energy `(2/5) K_n sqrt(R_eff) d^(5/2)` of a disk–wall contact, overlap `d = R - delta`,
/// `R_eff = R rwall / (rwall + R)`.
#[inline(always)]
pub fn hertz_disk_wall_energy(d: f64, radius: f64, rwall: f64, kn: f64) -> f64 {
    let polyhertz = (d * radius * rwall / (rwall + radius)).sqrt();
    0.4 * kn * d * d * polyhertz
}

#[cfg(test)]
mod tests {
    use super::*;

    const C: Coefficients = Coefficients {
        kn: 2e4,
        gamma_n: 500.0,
        limit_damping: false,
    };

    #[test]
    fn two_disks_by_hand() {
        // Disks 0.5 and 0.7 at distance 1.1: overlap 0.1, R_eff = 0.35/1.2.
        let del = [1.1, 0.0];
        let ccel = hertz_disk_disk::<false>(del, 1.21, [0.0, 0.0], 0.5, 0.7, 1.0, 1.0, &C);
        let f = del[0] * ccel;
        let expected = 2e4 * 0.1 * (0.1 * 0.35 / 1.2f64).sqrt();
        assert!((f - expected).abs() < 1e-12 * expected, "{f} vs {expected}");
        // Approaching at relative normal speed 2 (v_i - v_j = -2 along del): extra repulsion
        // m_eff gamma_n sqrt(d R_eff) * 2 with m_eff = 1/2.
        let ccel = hertz_disk_disk::<true>(del, 1.21, [-2.0, 0.0], 0.5, 0.7, 1.0, 1.0, &C);
        let f = del[0] * ccel;
        let expected = (2e4 * 0.1 + 0.5 * 500.0 * 2.0) * (0.1 * 0.35 / 1.2f64).sqrt();
        assert!((f - expected).abs() < 1e-12 * expected, "{f} vs {expected}");
    }

    #[test]
    fn damping_can_attract_unless_limited() {
        let del = [0.0, 1.19];
        let rsq = 1.19 * 1.19;
        let sep = [0.0, 5.0];
        assert!(hertz_disk_disk::<true>(del, rsq, sep, 0.5, 0.7, 1.0, 1.0, &C) < 0.0);
        let lim = Coefficients { limit_damping: true, ..C };
        assert_eq!(hertz_disk_disk::<true>(del, rsq, sep, 0.5, 0.7, 1.0, 1.0, &lim), 0.0);
    }

    #[test]
    fn inner_wall_by_hand() {
        // Disk of radius 0.5 at (4.3, 0), inner wall radius 4: overlap 0.2, LAMMPS curvature 8.
        let g = disk_wall_geometry(Wall::Inner, 4.3, 0.0, 0.5, 4.0);
        let WallGeometry::Contact { delta, del, .. } = g else { panic!("{g:?}") };
        assert!((delta - 0.3).abs() < 1e-15);
        let rwall = wall_curvature(WallModel::Lammps, Wall::Inner, 4.0);
        let ccel = hertz_disk_wall::<false>(delta, del, [0.0, 0.0], 0.5, 1.0, rwall, &C);
        let expected = 2e4 * 0.2 * (0.2 * 0.5 * 8.0 / 8.5f64).sqrt();
        assert!((del[0] * ccel - expected).abs() < 1e-12 * expected);
        assert_eq!(del[1] * ccel, 0.0);
    }

    #[test]
    fn outer_wall_by_hand() {
        // Disk of radius 0.7 at (0, -9.6), outer wall radius 10: overlap 0.3, curvature -20.
        let g = disk_wall_geometry(Wall::Outer, 0.0, -9.6, 0.7, 10.0);
        let WallGeometry::Contact { delta, del, .. } = g else { panic!("{g:?}") };
        let rwall = wall_curvature(WallModel::Lammps, Wall::Outer, 10.0);
        let ccel = hertz_disk_wall::<false>(delta, del, [0.0, 0.0], 0.7, 1.0, rwall, &C);
        let expected = 2e4 * 0.3 * (0.3 * 0.7 * 20.0 / 19.3f64).sqrt();
        // The force pushes the disk inward (+y here).
        assert!((del[1] * ccel - expected).abs() < 1e-12 * expected, "{}", del[1] * ccel);
        let geo = wall_curvature(WallModel::Geometric, Wall::Outer, 10.0);
        assert_eq!(geo, -10.0);
    }

    #[test]
    fn crossing_and_strict_contact() {
        assert!(matches!(disk_wall_geometry(Wall::Inner, 3.9, 0.0, 0.5, 4.0), WallGeometry::Crossed { .. }));
        assert!(matches!(disk_wall_geometry(Wall::Inner, 4.0, 0.0, 0.5, 4.0), WallGeometry::Crossed { .. }));
        assert!(matches!(disk_wall_geometry(Wall::Outer, 10.0, 0.0, 0.5, 10.0), WallGeometry::Crossed { .. }));
        // Exactly touching is not a contact (strict, as LAMMPS).
        assert_eq!(disk_wall_geometry(Wall::Inner, 4.5, 0.0, 0.5, 4.0), WallGeometry::Apart);
    }
}
