//! The box's forces, energy, virial stress and contact numbers, pair by pair over the cell
//! grid's near pairs.

use crate::ModuliError;
use crate::cell::CellGrid;
use crate::periodic::{Evaluation, HertzContact, PeriodicDisks, Stress, hertz_contact_at};

impl PeriodicDisks {
    /// Computes forces, energy, stress and contact numbers into `out`.
    pub fn evaluate(&self, grid: &mut CellGrid, out: &mut Evaluation) -> Result<(), ModuliError> {
        self.evaluate_full(grid, out)
    }

    /// Computes the forces into `out` (what a minimization's steps need), the same bits as
    /// [`Self::evaluate`]'s, with the grid's [`kappa_sim::Kernel`]; energy, stress and contacts are
    /// left as they were.
    pub fn evaluate_forces(&self, grid: &mut CellGrid, out: &mut Evaluation) -> Result<(), ModuliError> {
        grid.contact_forces(self, &mut out.fx, &mut out.fy)
    }

    /// The reference loop, one pair at a time: forces, and with them energy, stress and
    /// contact numbers.
    fn evaluate_full(&self, grid: &mut CellGrid, out: &mut Evaluation) -> Result<(), ModuliError> {
        let n = self.len();
        out.fx.clear();
        out.fx.resize(n, 0.0);
        out.fy.clear();
        out.fy.resize(n, 0.0);
        out.contacts.clear();
        out.contacts.resize(n, 0);
        out.energy = 0.0;
        let (mut sxx, mut syy, mut sxy) = (0.0, 0.0, 0.0);
        let kn = self.kn;
        let (pi, pj, radsum, reff, _) = grid.contact_pairs(self)?.columns();
        for k in 0..pi.len() {
            let (i, j) = (pi[k] as usize, pj[k] as usize);
            let Some(HertzContact {
                dx,
                dy,
                r,
                overlap,
                reff,
                force,
                ..
            }) = hertz_contact_at(&self.cell, kn, self.x[i] - self.x[j], self.y[i] - self.y[j], radsum[k], reff[k])
            else {
                continue;
            };
            let (nx, ny) = (dx / r, dy / r);
            out.fx[i] += force * nx;
            out.fy[i] += force * ny;
            out.fx[j] -= force * nx;
            out.fy[j] -= force * ny;
            out.energy += 0.4 * kn * reff.sqrt() * overlap * overlap * overlap.sqrt();
            // Virial: sigma = -(1/A) sum_pairs r_ij (x) f_ij with f_ij = force n on i.
            sxx -= dx * force * nx;
            syy -= dy * force * ny;
            sxy -= dx * force * ny;
            out.contacts[i] += 1;
            out.contacts[j] += 1;
        }
        let area = self.cell.area();
        out.stress = Stress {
            xx: sxx / area,
            yy: syy / area,
            xy: sxy / area,
        };
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::periodic::PeriodicBox;
    use kappa_sim::Kernel;

    /// The forces of a minimization's steps are the full (scalar) evaluation's, bit for bit,
    /// with every pair kernel: on a random box with large overlaps, the same box sheared and
    /// its disks pushed out of it, and a compressed triangular crystal (exact zero components
    /// along its rows).
    #[test]
    fn forces_alone_are_the_full_evaluations_with_every_kernel() {
        let random = crate::measure::random_packing(500, 0.88, (0.5, 0.7), 2e4, 9).unwrap();
        let mut sheared = random.clone();
        sheared.deform(0.01, 0.3, -0.02);
        for (k, x) in sheared.x.iter_mut().enumerate() {
            *x += [0.0, 3.0 * sheared.cell.lx, -sheared.cell.lx][k % 3];
        }
        let crystal = crate::crystal::TriangularCrystal {
            radius: 0.5,
            spacing: 0.98,
            nx: 12,
            ny: 12,
            kn: 2e4,
        }
        .disks()
        .unwrap();
        let bits = |v: &[f64]| v.iter().map(|f| f.to_bits()).collect::<Vec<_>>();
        for (what, disks) in [("random", &random), ("sheared", &sheared), ("crystal", &crystal)] {
            let mut full = Evaluation::default();
            disks.evaluate(&mut CellGrid::with_kernel(Kernel::Portable), &mut full).unwrap();
            assert!(full.contacts.iter().sum::<u32>() > 500, "{what}");
            for kernel in [Kernel::Portable, Kernel::Avx2, Kernel::Avx512] {
                let mut forces = Evaluation::default();
                disks.evaluate_forces(&mut CellGrid::with_kernel(kernel), &mut forces).unwrap();
                assert_eq!(bits(&full.fx), bits(&forces.fx), "{what}, {kernel:?}");
                assert_eq!(bits(&full.fy), bits(&forces.fy), "{what}, {kernel:?}");
            }
        }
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
