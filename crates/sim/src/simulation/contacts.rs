//! The contacts of a configuration: counts per disk, the touching pairs, rattlers, and the
//! round-off floor of the conservative forces.

use super::api::Simulation;
use crate::contact::{WallGeometry, disk_wall_geometry, wall_curvature};
use crate::error::{Result, Wall};

impl Simulation {
    /// The round-off of the conservative forces at the current positions \[force\]: the largest
    /// over disks of `sqrt(sum_c (k_c u_c)^2)`, where a contact `c` of stiffness
    /// `k_c = dF/d delta = (3/2) K_n sqrt(R_eff delta)` (Hertz) changes its force by `k_c u_c`
    /// when its overlap moves by `u_c`, the spacing of doubles at the contact's largest
    /// coordinate (positions are known to that, and the minimum in exact arithmetic is not
    /// representable). A minimizer cannot bring `max_i |F_i|` much below this.
    pub fn force_round_off(&mut self) -> Result<f64> {
        // The touching pairs (and a rebuilt list when one is due).
        let pairs = self.contacts()?.pairs;
        let st = &self.state;
        let kn = self.coeffs.kn;
        let ulp = |v: f64| {
            let a = v.abs();
            a.next_up() - a
        };
        let mut var = vec![0.0f64; st.len()];
        for (i, j) in pairs.into_iter().map(|(i, j)| (i as usize, j as usize)) {
            let (ri, rj) = (st.radius[i], st.radius[j]);
            let d = ri + rj - (st.x(i) - st.x(j)).hypot(st.y(i) - st.y(j));
            let k = 1.5 * kn * (d.max(0.0) * ri * rj / (ri + rj)).sqrt();
            let u = ulp(st.x(i).abs().max(st.y(i).abs()).max(st.x(j).abs()).max(st.y(j).abs()));
            var[i] += (k * u) * (k * u);
            var[j] += (k * u) * (k * u);
        }
        let model = self.params.wall_model;
        for (w, list, radius) in [(Wall::Inner, &self.nl.inner, st.r_in), (Wall::Outer, &self.nl.outer, st.r_out)] {
            let rwall = wall_curvature(model, w, radius);
            for &i in list {
                let i = i as usize;
                if let WallGeometry::Contact { delta, .. } = disk_wall_geometry(w, st.x(i), st.y(i), st.radius[i], radius) {
                    let ri = st.radius[i];
                    let d = ri - delta;
                    let k = 1.5 * kn * (d * ri * rwall / (rwall + ri)).sqrt();
                    let u = ulp(st.x(i).abs().max(st.y(i).abs()).max(radius));
                    var[i] += (k * u) * (k * u);
                }
            }
        }
        Ok(var.into_iter().fold(0.0, f64::max).sqrt())
    }

    /// Per-disk contact counts at the current positions (disk–disk and disk–wall, strict
    /// overlap), and the pair list `(i, j)` in storage indices with `i < j`.
    pub fn contacts(&mut self) -> Result<Contacts> {
        self.refresh_neighbors()?;
        let st = &self.state;
        let n = st.len();
        let mut per_disk = vec![0u32; n];
        let mut wall = vec![0u32; n];
        let mut pairs = Vec::new();
        for i in 0..n {
            for j in self.nl.row(i) {
                if j <= i {
                    continue;
                }
                let dx = st.x(i) - st.x(j);
                let dy = st.y(i) - st.y(j);
                let radsum = st.radius[i] + st.radius[j];
                if dx * dx + dy * dy < radsum * radsum {
                    per_disk[i] += 1;
                    per_disk[j] += 1;
                    pairs.push((i as u32, j as u32));
                }
            }
        }
        for (w, list, radius) in [(Wall::Inner, &self.nl.inner, st.r_in), (Wall::Outer, &self.nl.outer, st.r_out)] {
            for &i in list {
                let i = i as usize;
                if let WallGeometry::Contact { .. } = disk_wall_geometry(w, st.x(i), st.y(i), st.radius[i], radius) {
                    per_disk[i] += 1;
                    wall[i] += 1;
                }
            }
        }
        Ok(Contacts { per_disk, wall, pairs })
    }
}

/// Contacts of a configuration, in the simulator's storage order.
#[derive(Debug, Clone, PartialEq)]
pub struct Contacts {
    /// Contacts of each disk (other disks and walls).
    pub per_disk: Vec<u32>,
    /// Wall contacts of each disk (0, 1 or 2).
    pub wall: Vec<u32>,
    /// Touching pairs `(i, j)`, `i < j`, storage indices.
    pub pairs: Vec<(u32, u32)>,
}

impl Contacts {
    /// Rattlers by repeated removal: a disk with fewer than 3 contacts (d + 1 in two
    /// dimensions, walls and disks not yet removed counted) is a rattler and removed, until no
    /// disk is removed. Returns, in storage order, whether each disk is a rattler and its
    /// contacts that remain (with walls and non-rattlers).
    pub fn rattlers(&self) -> (Vec<bool>, Vec<u32>) {
        let n = self.per_disk.len();
        let mut count = self.per_disk.clone();
        let mut rattler = vec![false; n];
        let mut neighbours: Vec<Vec<u32>> = vec![Vec::new(); n];
        for &(i, j) in &self.pairs {
            neighbours[i as usize].push(j);
            neighbours[j as usize].push(i);
        }
        let mut changed = true;
        while changed {
            changed = false;
            for i in 0..n {
                if !rattler[i] && count[i] < 3 {
                    rattler[i] = true;
                    changed = true;
                    for &j in &neighbours[i] {
                        count[j as usize] = count[j as usize].saturating_sub(1);
                    }
                }
            }
        }
        (rattler, count)
    }
}
