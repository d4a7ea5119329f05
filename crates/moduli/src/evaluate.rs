//! The box's forces, energy, virial stress and contact numbers, pair by pair over the cell
//! grid's near pairs.

use crate::ModuliError;
use crate::cell::CellGrid;
use crate::periodic::{Evaluation, HertzContact, PeriodicDisks, Stress};

impl PeriodicDisks {
    /// Computes forces, energy, stress and contact numbers into `out`.
    pub fn evaluate(&self, grid: &mut CellGrid, out: &mut Evaluation) -> Result<(), ModuliError> {
        self.evaluate_with::<true>(grid, out)
    }

    /// Computes the forces into `out` (what a minimization's steps need), the same bits as
    /// [`Self::evaluate`]'s; energy, stress and contacts are left as they were.
    pub fn evaluate_forces(&self, grid: &mut CellGrid, out: &mut Evaluation) -> Result<(), ModuliError> {
        self.evaluate_with::<false>(grid, out)
    }

    fn evaluate_with<const FULL: bool>(&self, grid: &mut CellGrid, out: &mut Evaluation) -> Result<(), ModuliError> {
        let n = self.len();
        out.fx.clear();
        out.fx.resize(n, 0.0);
        out.fy.clear();
        out.fy.resize(n, 0.0);
        if FULL {
            out.contacts.clear();
            out.contacts.resize(n, 0);
            out.energy = 0.0;
        }
        let range = 2.0 * self.radius.iter().copied().fold(0.0, f64::max);
        let (mut sxx, mut syy, mut sxy) = (0.0, 0.0, 0.0);
        let kn = self.kn;
        for &[i, j] in grid.near_pairs(self, range)? {
            let (i, j) = (i as usize, j as usize);
            let Some(HertzContact {
                dx,
                dy,
                r,
                overlap,
                reff,
                force,
                ..
            }) = self.hertz_contact(i, j)
            else {
                continue;
            };
            let (nx, ny) = (dx / r, dy / r);
            out.fx[i] += force * nx;
            out.fy[i] += force * ny;
            out.fx[j] -= force * nx;
            out.fy[j] -= force * ny;
            if FULL {
                out.energy += 0.4 * kn * reff.sqrt() * overlap * overlap * overlap.sqrt();
                // Virial: sigma = -(1/A) sum_pairs r_ij (x) f_ij with f_ij = force n on i.
                sxx -= dx * force * nx;
                syy -= dy * force * ny;
                sxy -= dx * force * ny;
                out.contacts[i] += 1;
                out.contacts[j] += 1;
            }
        }
        if FULL {
            let area = self.cell.area();
            out.stress = Stress {
                xx: sxx / area,
                yy: syy / area,
                xy: sxy / area,
            };
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::periodic::PeriodicBox;

    /// The forces of a minimization's steps are the full evaluation's, bit for bit.
    #[test]
    fn forces_alone_are_the_full_evaluations() {
        let disks = crate::measure::random_packing(500, 0.88, (0.5, 0.7), 2e4, 9).unwrap();
        let mut grid = CellGrid::default();
        let (mut full, mut forces) = (Evaluation::default(), Evaluation::default());
        disks.evaluate(&mut grid, &mut full).unwrap();
        disks.evaluate_forces(&mut grid, &mut forces).unwrap();
        assert!(full.contacts.iter().sum::<u32>() > 500);
        let bits = |v: &[f64]| v.iter().map(|f| f.to_bits()).collect::<Vec<_>>();
        assert_eq!(bits(&full.fx), bits(&forces.fx));
        assert_eq!(bits(&full.fy), bits(&forces.fy));
    }

    /// The box's Hertz law is kappa-sim's, LAMMPS's `del * ccel` without damping
    /// ([`kappa_sim::contact::hertz_disk_disk`]) and its energy
    /// ([`kappa_sim::contact::hertz_disk_disk_energy`]), to round-off: over random touching
    /// pairs of radii 0.3 to 0.9 and overlaps up to 20% of the smaller, in a box whose images

    #[test]
    fn two_disk_force_energy_and_stress() {
        let disks = PeriodicDisks {
            cell: PeriodicBox { lx: 10.0, ly: 10.0, xy: 0.0 },
            x: vec![1.0, 1.9],
            y: vec![5.0, 5.0],
            radius: vec![0.5, 0.5],
            kn: 2e4,
        };
        let mut grid = CellGrid::default();
        let mut ev = Evaluation::default();
        disks.evaluate(&mut grid, &mut ev).unwrap();
        let d: f64 = 0.1;
        let f = 2e4 * d * (d * 0.25).sqrt();
        assert!((ev.fx[0] + f).abs() < 1e-12 * f && (ev.fx[1] - f).abs() < 1e-12 * f);
        assert_eq!(ev.fy, vec![0.0, 0.0]);
        let u = 0.4 * 2e4 * 0.25f64.sqrt() * d.powf(2.5);
        assert!((ev.energy - u).abs() < 1e-12 * u);
        assert!((ev.stress.xx + 0.9 * f / 100.0).abs() < 1e-12);
        assert_eq!(ev.contacts, vec![1, 1]);
    }
}
