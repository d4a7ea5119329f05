//! Hertz disks in a periodic, possibly sheared, box: conservative forces, energy and the
//! virial stress. Used only to measure elastic moduli; the dynamics live in `kappa-sim`.

use serde::{Deserialize, Serialize};

/// A periodic 2D box with edge vectors `a = (lx, 0)` and `b = (xy, ly)` \[length\].
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct PeriodicBox {
    /// Length of the first edge, along x \[length\].
    pub lx: f64,
    /// Height of the box, along y \[length\].
    pub ly: f64,
    /// Tilt: x component of the second edge \[length\] (0 for a rectangle).
    pub xy: f64,
}

impl PeriodicBox {
    /// Area [length^2].
    pub fn area(&self) -> f64 {
        self.lx * self.ly
    }

    /// Reduced coordinates `h^-1 r`.
    pub fn to_reduced(&self, x: f64, y: f64) -> (f64, f64) {
        let sy = y / self.ly;
        ((x - self.xy * sy) / self.lx, sy)
    }

    /// Cartesian coordinates `h s`.
    pub fn to_cartesian(&self, sx: f64, sy: f64) -> (f64, f64) {
        (self.lx * sx + self.xy * sy, self.ly * sy)
    }

    /// The minimum-image separation of `(dx, dy)`.
    pub fn minimum_image(&self, dx: f64, dy: f64) -> (f64, f64) {
        let (mut sx, mut sy) = self.to_reduced(dx, dy);
        sx -= round_half_away(sx);
        sy -= round_half_away(sy);
        self.to_cartesian(sx, sy)
    }

    /// Width of the box perpendicular to its second edge \[length\]: how far apart the two
    /// faces crossed by the x axis are.
    pub fn width(&self) -> f64 {
        self.area() / self.xy.hypot(self.ly)
    }

    /// The box after the homogeneous deformation `r -> (I + E) r`, `E = [[exx, exy], [0, eyy]]`.
    pub fn deformed(&self, exx: f64, exy: f64, eyy: f64) -> Self {
        // (I + E) h with h = [[lx, xy], [0, ly]] stays upper triangular because E_yx = 0.
        Self {
            lx: (1.0 + exx) * self.lx,
            xy: (1.0 + exx) * self.xy + exy * self.ly,
            ly: (1.0 + eyy) * self.ly,
        }
    }
}

/// `x.round()` (halves away from zero, the sign of zero kept) without the call into libm
/// that `f64::round` makes where the CPU's rounding instruction is not enabled: below 2^52
/// the truncation through an integer is exact, and so is `x` minus it.
#[inline]
pub(crate) fn round_half_away(x: f64) -> f64 {
    if x.abs() < 4_503_599_627_370_496.0 {
        let t = (x as i64 as f64).copysign(x);
        let d = x - t;
        if d >= 0.5 {
            t + 1.0
        } else if d <= -0.5 {
            t - 1.0
        } else {
            t
        }
    } else {
        x.round()
    }
}

/// Virial (Cauchy) stress of a configuration, tension positive [force/length].
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct Stress {
    /// `sigma_xx`.
    pub xx: f64,
    /// `sigma_yy`.
    pub yy: f64,
    /// `sigma_xy`.
    pub xy: f64,
}

impl Stress {
    /// Pressure `-(sigma_xx + sigma_yy) / 2` [force/length].
    pub fn pressure(&self) -> f64 {
        -0.5 * (self.xx + self.yy)
    }
}

/// Frictionless Hertz disks in a periodic box (structure of arrays), masses 1.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct PeriodicDisks {
    /// The box.
    pub cell: PeriodicBox,
    /// x positions \[length\].
    pub x: Vec<f64>,
    /// y positions \[length\].
    pub y: Vec<f64>,
    /// Radii \[length\].
    pub radius: Vec<f64>,
    /// Normal stiffness `K_n` [force/length^2] (LAMMPS gran/hertz/history kn).
    pub kn: f64,
}

/// Forces, energy and stress of one configuration.
#[derive(Debug, Clone, Default)]
pub struct Evaluation {
    /// x forces \[force\].
    pub fx: Vec<f64>,
    /// y forces \[force\].
    pub fy: Vec<f64>,
    /// Elastic energy `sum (2/5) K_n sqrt(R_eff) d^(5/2)` \[energy\].
    pub energy: f64,
    /// Virial stress.
    pub stress: Stress,
    /// Number of contacts per disk.
    pub contacts: Vec<u32>,
}

/// A touching pair of the box ([`PeriodicDisks::hertz_contact`]): what the force, the
/// energy, the virial and the Born sums are built from.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct HertzContact {
    /// Minimum-image separation `x_i - x_j` \[length\].
    pub dx: f64,
    pub dy: f64,
    /// Its length \[length\].
    pub r: f64,
    /// Overlap `d = R_i + R_j - r > 0` \[length\].
    pub overlap: f64,
    /// `R_eff = R_i R_j / (R_i + R_j)` \[length\].
    pub reff: f64,
    /// `sqrt(d R_eff)` \[length\].
    pub root: f64,
    /// Repulsive force `F = K_n d sqrt(d R_eff)` \[force\].
    pub force: f64,
}

/// The contact of two disks whose positions differ by `(dx, dy)` (any image) in `cell`, with
/// `radsum = R_i + R_j` and `reff = R_i R_j / radsum`; `None` when they do not touch (and a
/// contact of NaNs for a separation that is not a number). The pair loop's lanes
/// (`pair_forces`) do these operations in this order, so their bits are these.
#[inline(always)]
pub(crate) fn hertz_contact_at(cell: &PeriodicBox, kn: f64, dx: f64, dy: f64, radsum: f64, reff: f64) -> Option<HertzContact> {
    let (dx, dy) = cell.minimum_image(dx, dy);
    let rsq = dx * dx + dy * dy;
    if rsq >= radsum * radsum {
        return None;
    }
    let r = rsq.sqrt();
    let overlap = radsum - r;
    let root = (overlap * reff).sqrt();
    Some(HertzContact {
        dx,
        dy,
        r,
        overlap,
        reff,
        root,
        force: kn * overlap * root,
    })
}

impl PeriodicDisks {
    /// The contact of disks `i` and `j` (minimum image), `None` when they do not touch. The
    /// law is LAMMPS gran/hertz/history's without damping, `F = K_n d sqrt(d R_eff)`, written
    /// as a magnitude along the unit vector rather than as kappa-sim's `del * ccel`
    /// ([`kappa_sim::contact::hertz_disk_disk`]): the same to round-off (tested) but not the
    /// same bits, and the relaxed moduli stored in results are this form's.
    #[inline(always)]
    pub(crate) fn hertz_contact(&self, i: usize, j: usize) -> Option<HertzContact> {
        let radsum = self.radius[i] + self.radius[j];
        let reff = self.radius[i] * self.radius[j] / radsum;
        hertz_contact_at(&self.cell, self.kn, self.x[i] - self.x[j], self.y[i] - self.y[j], radsum, reff)
    }

    /// Number of disks.
    pub fn len(&self) -> usize {
        self.x.len()
    }

    /// Whether there are no disks.
    pub fn is_empty(&self) -> bool {
        self.x.is_empty()
    }

    /// Areal mass density `N m / A` (masses 1) [mass/length^2].
    pub fn density(&self) -> f64 {
        self.len() as f64 / self.cell.area()
    }

    /// Packing fraction: disk area over box area.
    pub fn packing_fraction(&self) -> f64 {
        self.radius.iter().map(|r| std::f64::consts::PI * r * r).sum::<f64>() / self.cell.area()
    }

    /// Applies `r -> (I + E) r` to the box and to every disk (affine).
    pub fn deform(&mut self, exx: f64, exy: f64, eyy: f64) {
        self.cell = self.cell.deformed(exx, exy, eyy);
        for (x, y) in self.x.iter_mut().zip(self.y.iter_mut()) {
            *x += exx * *x + exy * *y;
            *y += eyy * *y;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn minimum_image_in_a_sheared_box() {
        let b = PeriodicBox { lx: 10.0, ly: 8.0, xy: 1.0 };
        let (dx, dy) = b.minimum_image(9.5, 0.0);
        assert!((dx + 0.5).abs() < 1e-12 && dy.abs() < 1e-12);
        // Crossing the top face shifts x by the tilt.
        let (dx, dy) = b.minimum_image(1.0, 7.5);
        assert!((dx - 0.0).abs() < 1e-12 && (dy + 0.5).abs() < 1e-12, "{dx} {dy}");
    }

    /// `round_half_away` is `f64::round`, bit for bit: halves, their neighbours, signed zeros,
    /// integers, values from 2^52 on, infinities and NaN.
    #[test]
    fn round_half_away_is_f64_round() {
        let mut values = vec![0.0, -0.0, 0.5, -0.5, 1.5, -1.5, 2.5, -2.5, 0.49999999999999994, -0.49999999999999994, 3.0, -7.0];
        values.extend([
            f64::INFINITY,
            f64::NEG_INFINITY,
            f64::NAN,
            4503599627370496.0,
            -4503599627370497.0,
            1e300,
            f64::MIN_POSITIVE,
        ]);
        for k in -4000..4000 {
            let v = f64::from(k) * 0.25;
            values.extend([v, v.next_up(), v.next_down(), v * 1.0001, -v / 3.0]);
        }
        values.extend((0..60).map(|e| 2f64.powi(e) + 0.5));
        for v in values {
            assert_eq!(round_half_away(v).to_bits(), v.round().to_bits(), "{v:e}");
        }
    }

    /// do not reach them, force vectors and energies agree within 1e-14 of their size.
    #[test]
    fn hertz_contact_is_kappa_sims_law_to_round_off() {
        use kappa_sim::contact::{Coefficients, hertz_disk_disk, hertz_disk_disk_energy};
        use rand_chacha::ChaCha8Rng;
        use rand_core::{RngCore, SeedableRng};
        let mut rng = ChaCha8Rng::seed_from_u64(11);
        let mut u = || (rng.next_u64() >> 11) as f64 / (1u64 << 53) as f64;
        let kn = 2e4;
        let c = Coefficients {
            kn,
            gamma_n: 0.0,
            limit_damping: false,
        };
        let (mut worst_f, mut worst_u) = (0.0f64, 0.0f64);
        for _ in 0..10_000 {
            let (ri, rj) = (0.3 + 0.6 * u(), 0.3 + 0.6 * u());
            let dist = (ri + rj) - 0.2 * ri.min(rj) * u().max(1e-6);
            let angle = 2.0 * std::f64::consts::PI * u();
            let (x0, y0) = (50.0 * u(), 50.0 * u());
            let disks = PeriodicDisks {
                cell: PeriodicBox { lx: 100.0, ly: 100.0, xy: 0.0 },
                x: vec![x0 + dist * angle.cos(), x0],
                y: vec![y0 + dist * angle.sin(), y0],
                radius: vec![ri, rj],
                kn,
            };
            let h = disks.hertz_contact(0, 1).expect("the pair touches");
            let del = [h.dx, h.dy];
            let ccel = hertz_disk_disk::<false>(del, h.dx * h.dx + h.dy * h.dy, [0.0; 2], ri, rj, 1.0, 1.0, &c);
            let ours = [h.force * h.dx / h.r, h.force * h.dy / h.r];
            worst_f = worst_f.max((ours[0] - del[0] * ccel).hypot(ours[1] - del[1] * ccel) / h.force);
            let energy = 0.4 * kn * h.reff.sqrt() * h.overlap * h.overlap * h.overlap.sqrt();
            let theirs = hertz_disk_disk_energy(h.overlap, ri, rj, kn);
            worst_u = worst_u.max((energy - theirs).abs() / theirs);
        }
        assert!(worst_f < 1e-14 && worst_u < 1e-14, "force {worst_f:e}, energy {worst_u:e}");
    }
}
