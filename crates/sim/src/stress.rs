//! Virial stress: per disk, and averaged over radial bands.
//!
//! The contact virial of disk `i` is `W_i = sum_j (1/2) del_ij (x) F_ij + sum_walls del_iw (x)
//! F_iw`, with `del` pointing from the partner (disk centre or nearest wall point) to `i` and `F`
//! the elastic force on `i` (the whole wall contact is the disk's). The stress of a region of
//! area `A` is `sigma = -(1/A) sum_{i in region} W_i`, tension positive (a compressed packing has
//! negative `sigma_rr`, `sigma_tt`). Kinetic and damping parts are left out: this is the static
//! stress, exact at mechanical equilibrium.

use crate::contact::{WallGeometry, disk_wall_geometry, hertz_disk_disk, hertz_disk_wall, wall_curvature};
use crate::error::{Result, SimError, Wall};
use crate::simulation::Simulation;
use serde::{Deserialize, Serialize};

/// Per-disk contact virials \[force length\], in the simulator's storage order.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct DiskVirials {
    pub xx: Vec<f64>,
    pub xy: Vec<f64>,
    pub yy: Vec<f64>,
}

/// Stress averaged over one radial band `r_lo <= |x_i| < r_hi` of disk centres.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct BandStress {
    pub r_lo: f64,
    pub r_hi: f64,
    /// Disks whose centre is in the band.
    pub disks: usize,
    /// Radial normal stress \[force/length\].
    pub sigma_rr: f64,
    /// Azimuthal normal stress \[force/length\].
    pub sigma_tt: f64,
    /// Shear stress r-theta \[force/length\].
    pub sigma_rt: f64,
}

/// Contact virial of every disk at the current positions (elastic forces).
pub fn disk_virials(sim: &mut Simulation) -> Result<DiskVirials> {
    let contacts = sim.contacts()?;
    let st = sim.state();
    let c = sim.coeffs;
    let model = sim.params().wall_model;
    let n = st.len();
    let (mut xx, mut xy, mut yy) = (vec![0.0; n], vec![0.0; n], vec![0.0; n]);
    for &(i, j) in &contacts.pairs {
        let (i, j) = (i as usize, j as usize);
        let (a, b) = if st.id[i] < st.id[j] { (i, j) } else { (j, i) };
        let del = [st.x(a) - st.x(b), st.y(a) - st.y(b)];
        let rsq = del[0] * del[0] + del[1] * del[1];
        let ccel = hertz_disk_disk::<false>(del, rsq, [0.0, 0.0], st.radius[a], st.radius[b], st.mass(a), st.mass(b), &c);
        let f = [del[0] * ccel, del[1] * ccel];
        // del and F flip together for the partner: both get the same half.
        for k in [a, b] {
            xx[k] += 0.5 * del[0] * f[0];
            xy[k] += 0.5 * del[0] * f[1];
            yy[k] += 0.5 * del[1] * f[1];
        }
    }
    for wall in [Wall::Inner, Wall::Outer] {
        let radius = match wall {
            Wall::Inner => st.r_in,
            Wall::Outer => st.r_out,
        };
        let rwall = wall_curvature(model, wall, radius);
        for i in 0..n {
            if contacts.wall[i] == 0 {
                continue;
            }
            if let WallGeometry::Contact { delta, del, .. } = disk_wall_geometry(wall, st.x(i), st.y(i), st.radius[i], radius) {
                let ccel = hertz_disk_wall::<false>(delta, del, [0.0, 0.0], st.radius[i], st.mass(i), rwall, &c);
                let f = [del[0] * ccel, del[1] * ccel];
                xx[i] += del[0] * f[0];
                xy[i] += del[0] * f[1];
                yy[i] += del[1] * f[1];
            }
        }
    }
    Ok(DiskVirials { xx, xy, yy })
}

/// Stress per radial band; `edges` are increasing radii, band `k` is `[edges[k], edges[k+1])`
/// and has area `pi (edges[k+1]^2 - edges[k]^2)`.
pub fn band_stress(sim: &mut Simulation, edges: &[f64]) -> Result<Vec<BandStress>> {
    if edges.len() < 2 || edges.iter().any(|e| !e.is_finite() || *e < 0.0) || edges.windows(2).any(|w| w[0] >= w[1]) {
        return Err(SimError::BadParam {
            name: "edges",
            value: edges.first().copied().unwrap_or(f64::NAN),
            valid: "at least two finite, non-negative, strictly increasing radii",
        });
    }
    let w = disk_virials(sim)?;
    let st = sim.state();
    let nb = edges.len() - 1;
    let mut out: Vec<BandStress> = (0..nb)
        .map(|k| BandStress {
            r_lo: edges[k],
            r_hi: edges[k + 1],
            disks: 0,
            sigma_rr: 0.0,
            sigma_tt: 0.0,
            sigma_rt: 0.0,
        })
        .collect();
    for i in 0..st.len() {
        let d = (st.x(i) * st.x(i) + st.y(i) * st.y(i)).sqrt();
        let k = edges.partition_point(|&e| e <= d);
        if k == 0 || k > nb {
            continue;
        }
        let b = &mut out[k - 1];
        let (c, s) = (st.x(i) / d, st.y(i) / d);
        // W is symmetric for central forces; use its xy part for both off-diagonals.
        let (wxx, wxy, wyy) = (w.xx[i], w.xy[i], w.yy[i]);
        b.disks += 1;
        b.sigma_rr -= c * c * wxx + 2.0 * c * s * wxy + s * s * wyy;
        b.sigma_tt -= s * s * wxx - 2.0 * c * s * wxy + c * c * wyy;
        b.sigma_rt -= -c * s * wxx + (c * c - s * s) * wxy + c * s * wyy;
    }
    for b in &mut out {
        let area = std::f64::consts::PI * (b.r_hi * b.r_hi - b.r_lo * b.r_lo);
        b.sigma_rr /= area;
        b.sigma_tt /= area;
        b.sigma_rt /= area;
    }
    Ok(out)
}
