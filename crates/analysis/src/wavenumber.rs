//! What a measured profile fixes regardless of the frequency unit: its wavenumber
//! `q = sqrt(kappa^2 + omega^2)` and its damping `gamma0 omega`.
//!
//! Every model (docs/physics.md §8) depends on `kappa` and `omega` only through `kappa^2 + omega^2` (the
//! real part of `zeta^2 / chi^2`) and on `gamma0` only through `gamma0 omega` (its imaginary
//! part). A fit therefore determines `q` and `gamma0 omega`; the split of `q^2` into `kappa^2`
//! and `omega^2` rests on the frequency unit `t_c = r_out / c_d`, i.e. on the measured `c_d`.
//! [`fit_profile`] keeps `kappa >= 0`, so a profile that oscillates more slowly than the
//! elastic wave at the stated `omega` (`q < omega`) ends at `kappa = 0` with a poor `chi^2`.
//! [`fit_wavenumber`] reports `kappa^2 = q^2 - omega^2` with its sign: negative when the medium
//! looks stiffer than `c_d` says.
//!
//! It is a fit at a reference frequency `omega_ref = omega / 4`, whose model values are exactly
//! those at `omega` for the same `q` and `gamma0 omega`, and where
//! `kappa_ref^2 = q^2 - omega_ref^2` is positive for any `q > omega / 4`; `q`, `gamma0 omega`
//! and their errors follow from `kappa_ref`, `gamma0_ref` by the chain rule. The fitter's start
//! grid, its upper bound and its ambiguity test act on `kappa_ref` (close to `q`), not on
//! `kappa`, so where a profile has several minima this fit can settle in another one than
//! [`fit_profile`] at `omega`.

use crate::error::AnalysisError;
use crate::fit::{FitFlag, FitOptions, FitResult, ProfileData, fit_profile};

/// `omega_ref / omega` of the reference fit; halved again (down to [`MIN_REF_FRACTION`]) while
/// the reference fit's `kappa` is compatible with 0.
const REF_FRACTION: f64 = 0.25;
const MIN_REF_FRACTION: f64 = 1.0 / 64.0;

/// Result of [`fit_wavenumber`] (dimensionless: lengths in units of `r_out`, time of `t_c`).
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct WavenumberFit {
    /// The profile's frequency `omega` (as given in the options).
    pub omega: f64,
    /// Wavenumber `q = sqrt(kappa^2 + omega^2)`.
    pub q: f64,
    /// Standard error of `q`.
    pub q_err: f64,
    /// `kappa^2 = q^2 - omega^2`, negative when the profile is longer than the elastic wave.
    pub kappa2: f64,
    /// Standard error of `kappa2`.
    pub kappa2_err: f64,
    /// Damping `gamma0 omega` (the imaginary part of `zeta^2 / chi^2` at `chi_in`).
    pub damping: f64,
    /// Standard error of `damping`.
    pub damping_err: f64,
    /// `chi^2 / dof` of the fit (that of [`fit_profile`] at `omega` when both find the same minimum with `kappa > 0`).
    pub chi2_dof: f64,
    /// `omega_ref` of the reference fit.
    pub omega_ref: f64,
    /// The reference fit itself (its `kappa`, `gamma0` are at `omega_ref`).
    pub reference: FitResult,
}

impl WavenumberFit {
    /// True when the reference fit converged with no flag other than a `gamma0` near 0.
    pub fn converged(&self) -> bool {
        self.reference.convergence == crate::fit::Convergence::Converged && self.reference.flags.iter().all(|f| matches!(f, FitFlag::Gamma0NearZero))
    }

    /// `kappa` implied by `q` if the frequency unit were `t_c / scale`, i.e. `c_d` were `scale`
    /// times the measured one (`omega -> omega / scale`): `sqrt(q^2 - (omega / scale)^2)`, NaN
    /// where that is negative.
    pub fn kappa_at_cd_scale(&self, scale: f64) -> f64 {
        let w = self.omega / scale;
        let k2 = self.q * self.q - w * w;
        if k2 >= 0.0 { k2.sqrt() } else { f64::NAN }
    }
}

/// Fits the profile's wavenumber `q` and damping `gamma0 omega` with the model, eps and
/// boundary-value handling of `opts` (see the module docs).
pub fn fit_wavenumber(data: &ProfileData, opts: &FitOptions) -> Result<WavenumberFit, AnalysisError> {
    let omega = opts.omega;
    if !(omega.is_finite() && omega > 0.0) {
        return Err(AnalysisError::InvalidParameter {
            name: "omega",
            value: omega,
            reason: "must be finite and > 0",
        });
    }
    let mut fraction = REF_FRACTION;
    loop {
        let omega_ref = omega * fraction;
        let mut o = opts.clone();
        o.omega = omega_ref;
        // The same damping starts as at omega: gamma0_ref = gamma0 / fraction.
        o.gamma0_starts = opts.gamma0_starts.iter().map(|g| g / fraction).collect();
        let r = fit_profile(data, &o)?;
        let near_zero = r.flags.iter().any(|f| matches!(f, FitFlag::KappaNearZero));
        if near_zero && fraction / 2.0 >= MIN_REF_FRACTION {
            fraction /= 2.0;
            continue;
        }
        let (k, ke) = (r.kappa, r.kappa_err);
        let q2 = k * k + omega_ref * omega_ref;
        let q = q2.sqrt();
        return Ok(WavenumberFit {
            omega,
            q,
            q_err: k * ke / q,
            kappa2: q2 - omega * omega,
            kappa2_err: 2.0 * k * ke,
            damping: r.gamma0 * omega_ref,
            damping_err: r.gamma0_err * omega_ref,
            chi2_dof: r.chi2_dof,
            omega_ref,
            reference: r,
        });
    }
}
