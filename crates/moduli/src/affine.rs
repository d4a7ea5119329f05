//! Affine (Born) moduli: the stress response of a configuration to a homogeneous strain that
//! every disk follows, without relaxation.
//!
//! A jammed packing relaxes non-affinely under strain, so its true (relaxed) moduli are lower
//! than the affine ones; a simulation that took its sound speed from affine moduli would
//! measure frequencies in a unit `c_d^aff / c_d` times shorter. The paper does not say which it
//! used, so kappa stores both (`docs/physics.md`, "Units").
//!
//! For a pair at separation `r = r n` with repulsive force `F(r)` and stiffness
//! `k = -dF/dr`, the virial stress `sigma = -(1/A) sum F r n n` changes under the
//! displacement gradient `E` (`r -> (I + E) r`) by
//! `d sigma_ab = (1/A) sum (k r^2 + F r) n_a n_b (n.E.n) + (E sigma + sigma E^T)_ab - sigma_ab tr E`
//! to first order: the stiffness term, the rotation of the bond and the change of the area.
//! These are the same incremental (Birch) coefficients that the relaxed measurement takes by
//! finite differences, so the two are directly comparable; on the triangular crystal, where
//! nothing relaxes, they are equal.

use crate::ModuliError;
use crate::cell::CellGrid;
use crate::measure::Moduli;
use crate::periodic::{HertzContact, PeriodicDisks, Stress};

/// The pair sums the first-order response is built from.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
struct BornSums {
    /// `(1/A) sum (k r^2 + F r) n_x^p n_y^(4-p)` for `p = 4, 3, 2, 1, 0`.
    c: [f64; 5],
    /// The reference stress.
    stress: Stress,
}

impl BornSums {
    fn of(disks: &PeriodicDisks, grid: &mut CellGrid) -> Result<Self, ModuliError> {
        let range = 2.0 * disks.radius.iter().copied().fold(0.0, f64::max);
        grid.build(disks, range)?;
        let kn = disks.kn;
        let mut c = [0.0; 5];
        let (mut sxx, mut syy, mut sxy) = (0.0, 0.0, 0.0);
        grid.for_each_pair(|i, j| {
            let Some(HertzContact { dx, dy, r, root, force, .. }) = disks.hertz_contact(i, j) else {
                return;
            };
            // The stiffness of F = K_n d sqrt(d R_eff): k = dF/dd = (3/2) K_n sqrt(d R_eff).
            let stiffness = 1.5 * kn * root;
            let (nx, ny) = (dx / r, dy / r);
            let w = stiffness * r * r + force * r;
            c[0] += w * nx * nx * nx * nx;
            c[1] += w * nx * nx * nx * ny;
            c[2] += w * nx * nx * ny * ny;
            c[3] += w * nx * ny * ny * ny;
            c[4] += w * ny * ny * ny * ny;
            sxx -= force * r * nx * nx;
            syy -= force * r * ny * ny;
            sxy -= force * r * nx * ny;
        });
        let area = disks.cell.area();
        Ok(Self {
            c: c.map(|v| v / area),
            stress: Stress {
                xx: sxx / area,
                yy: syy / area,
                xy: sxy / area,
            },
        })
    }

    /// `d sigma / d e` for the displacement gradient `e [[exx, exy], [0, eyy]]`, the strain
    /// [`PeriodicDisks::deform`] applies.
    fn response(&self, exx: f64, exy: f64, eyy: f64) -> Stress {
        let [c40, c31, c22, c13, c04] = self.c;
        let s = self.stress;
        let tr = exx + eyy;
        // (1/A) sum w n_a n_b (n.E.n), with n.E.n = exx nx^2 + exy nx ny + eyy ny^2.
        let bxx = exx * c40 + exy * c31 + eyy * c22;
        let byy = exx * c22 + exy * c13 + eyy * c04;
        let bxy = exx * c31 + exy * c22 + eyy * c13;
        // E sigma + sigma E^T with E = [[exx, exy], [0, eyy]].
        let rxx = 2.0 * (exx * s.xx + exy * s.xy);
        let ryy = 2.0 * eyy * s.yy;
        let rxy = exx * s.xy + exy * s.yy + eyy * s.xy;
        Stress {
            xx: bxx + rxx - s.xx * tr,
            yy: byy + ryy - s.yy * tr,
            xy: bxy + rxy - s.xy * tr,
        }
    }
}

/// The affine stress response `d sigma / d e` of `disks` to the strain `e [[exx, exy], [0, eyy]]`
/// \[force/length\], first order, with no relaxation.
pub fn affine_response(disks: &PeriodicDisks, exx: f64, exy: f64, eyy: f64) -> Result<Stress, ModuliError> {
    Ok(BornSums::of(disks, &mut CellGrid::default())?.response(exx, exy, eyy))
}

/// The affine moduli of `disks` in its current configuration (measure them at the relaxed
/// reference state: [`crate::measure_moduli`] leaves the disks there), from the same three
/// strain modes as the relaxed measurement: dilation gives `K`, simple and pure shear give
/// `mu` (their mean; their spread is `shear_anisotropy`).
pub fn affine_moduli(disks: &PeriodicDisks) -> Result<Moduli, ModuliError> {
    let sums = BornSums::of(disks, &mut CellGrid::default())?;
    Ok(Moduli::from_modes(
        &sums.response(1.0, 0.0, 1.0),
        &sums.response(0.0, 1.0, 0.0),
        &sums.response(1.0, 0.0, -1.0),
        sums.stress.pressure(),
        disks.density(),
    ))
}
