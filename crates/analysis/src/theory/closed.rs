//! Model (b): the paper's closed form (eqs. solution12, tilde_zeta, defGH1),
//! `z(chi) = G J1(zeta(chi)) + H Y1(zeta(chi))`, `zeta(chi) = chi sqrt(q(chi))`,
//! `G = d Y1(zeta_1) / D`, `H = -d J1(zeta_1) / D`,
//! `D = J1(zeta_in) Y1(zeta_1) - J1(zeta_1) Y1(zeta_in)`, `d = delta2 - i delta1`.
//! With `kappa = gamma0 = 0` it is the elastic eq. bessel3.

use crate::C64;
use crate::error::AnalysisError;
use crate::theory::bessel::{j1, y1};
use crate::theory::params::ModelParams;

/// `zeta(chi) = chi sqrt(q(chi))`, principal square root (Im >= 0 for `gamma0 >= 0`).
pub fn zeta(p: &ModelParams, chi: f64) -> C64 {
    p.q(chi).sqrt() * chi
}

/// The closed-form profile at each `chi`.
pub fn closed_form(p: &ModelParams, chi: &[f64]) -> Result<Vec<C64>, AnalysisError> {
    let (zi, z1) = (zeta(p, p.chi_in), zeta(p, 1.0));
    let (ji, yi, jo, yo) = (j1(zi)?, y1(zi)?, j1(z1)?, y1(z1)?);
    let d = ji * yo - jo * yi;
    let size = (ji * yo).norm() + (jo * yi).norm();
    let relative = d.norm() / size;
    if !(relative > 1e-12) {
        return Err(AnalysisError::Resonant { relative });
    }
    let b = p.boundary();
    let (g, h) = (b * yo / d, -b * jo / d);
    chi.iter()
        .map(|&c| {
            if c == 1.0 {
                return Ok(C64::new(0.0, 0.0));
            }
            let zc = zeta(p, c);
            Ok(g * j1(zc)? + h * y1(zc)?)
        })
        .collect()
}
