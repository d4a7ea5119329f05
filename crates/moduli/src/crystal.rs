//! The compressed triangular crystal of Hertz disks: the validation case with analytic moduli.

use crate::ModuliError;
use crate::measure::Moduli;
use crate::periodic::{PeriodicBox, PeriodicDisks};

/// A triangular lattice of equal disks in a periodic box that fits it exactly.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TriangularCrystal {
    /// Disk radius `R` \[length\].
    pub radius: f64,
    /// Lattice spacing `a` \[length\]; `a < 2R` compresses the crystal.
    pub spacing: f64,
    /// Lattice rows along x.
    pub nx: usize,
    /// Lattice rows along y (even, so the box is periodic).
    pub ny: usize,
    /// Normal stiffness `K_n` [force/length^2].
    pub kn: f64,
}

impl TriangularCrystal {
    /// The crystal's disks, masses 1.
    pub fn disks(&self) -> Result<PeriodicDisks, ModuliError> {
        if !self.ny.is_multiple_of(2) || self.ny == 0 || self.nx == 0 {
            return Err(ModuliError::InvalidParameter {
                field: "ny",
                value: self.ny.to_string(),
                expected: "an even number of rows > 0 (odd rows do not tile a periodic box), and nx > 0".into(),
            });
        }
        let a = self.spacing;
        let h = a * 3f64.sqrt() / 2.0;
        let (mut x, mut y) = (Vec::new(), Vec::new());
        for j in 0..self.ny {
            for i in 0..self.nx {
                x.push(a * (i as f64 + 0.5 * (j % 2) as f64 + 0.25));
                y.push(h * (j as f64 + 0.5));
            }
        }
        let n = x.len();
        Ok(PeriodicDisks {
            cell: PeriodicBox {
                lx: a * self.nx as f64,
                ly: h * self.ny as f64,
                xy: 0.0,
            },
            x,
            y,
            radius: vec![self.radius; n],
            kn: self.kn,
        })
    }

    /// The analytic moduli derived in the crate docs.
    pub fn analytic_moduli(&self) -> Moduli {
        let (r, a) = (self.radius, self.spacing);
        let d = 2.0 * r - a;
        let c = self.kn * (r / 2.0).sqrt();
        let force = c * d.powf(1.5);
        let stiffness = 1.5 * c * d.sqrt();
        let s3 = 3f64.sqrt();
        let mu = s3 / 4.0 * (stiffness - 3.0 * force / a);
        let lambda = s3 / 4.0 * (stiffness + 5.0 * force / a);
        let density = 1.0 / (s3 / 2.0 * a * a);
        Moduli::from_lame(lambda, mu, s3 * force / a, density, 0.0)
    }
}
