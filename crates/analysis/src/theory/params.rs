//! The parameters every profile model takes (docs/physics.md §8), apart from the models so
//! that each model file and the registry in `model.rs` depend on them, not on each other.

use crate::C64;
use crate::error::AnalysisError;

/// Parameters of the screening theory, all dimensionless (docs/physics.md §8).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct ModelParams {
    /// Drive frequency `omega = Omega t_c` (> 0).
    pub omega: f64,
    /// Screening parameter `kappa` (the paper's kappa-tilde, >= 0).
    pub kappa: f64,
    /// Dissipation prefactor `gamma0` in `gamma(chi) = gamma0 (chi / chi_in)^eps` (>= 0).
    pub gamma0: f64,
    /// Dissipation exponent `eps` (default 0.5).
    pub eps: f64,
    /// Inner boundary `chi_in` in (0, 1): where `z = delta2 - i delta1` is imposed, and the
    /// reference point of `gamma(chi)`.
    pub chi_in: f64,
    /// `delta1 = -f(chi_in)` (units of r_out).
    pub delta1: f64,
    /// `delta2 = g(chi_in)` (units of r_out).
    pub delta2: f64,
}

impl ModelParams {
    /// Checks every field's range (the models themselves accept any sign of `kappa`,
    /// `gamma0`, which the fits' finite differences use).
    pub fn validate(&self) -> Result<(), AnalysisError> {
        let bad = |name, value, reason| Err(AnalysisError::InvalidParameter { name, value, reason });
        if !(self.omega.is_finite() && self.omega > 0.0) {
            return bad("omega", self.omega, "must be finite and > 0");
        }
        if !(self.kappa.is_finite() && self.kappa >= 0.0) {
            return bad("kappa", self.kappa, "must be finite and >= 0");
        }
        if !(self.gamma0.is_finite() && self.gamma0 >= 0.0) {
            return bad("gamma0", self.gamma0, "must be finite and >= 0");
        }
        if !self.eps.is_finite() {
            return bad("eps", self.eps, "must be finite");
        }
        if !(self.chi_in.is_finite() && self.chi_in > 0.0 && self.chi_in < 1.0) {
            return bad("chi_in", self.chi_in, "must lie in (0, 1)");
        }
        if !self.delta1.is_finite() {
            return bad("delta1", self.delta1, "must be finite");
        }
        if !self.delta2.is_finite() {
            return bad("delta2", self.delta2, "must be finite");
        }
        Ok(())
    }

    /// Boundary value `z(chi_in) = delta2 - i delta1`.
    pub fn boundary(&self) -> C64 {
        C64::new(self.delta2, -self.delta1)
    }

    /// Dissipation `gamma(chi) = gamma0 (chi / chi_in)^eps`.
    pub fn gamma(&self, chi: f64) -> f64 {
        self.gamma0 * (chi / self.chi_in).powf(self.eps)
    }

    /// `q(chi) = kappa^2 + omega^2 + i gamma(chi) omega`, so that `zeta = chi sqrt(q)`.
    pub fn q(&self, chi: f64) -> C64 {
        C64::new(self.kappa * self.kappa + self.omega * self.omega, self.gamma(chi) * self.omega)
    }

    /// The elastic limit of these parameters (`kappa = gamma0 = 0`).
    pub fn elastic(&self) -> Self {
        Self {
            kappa: 0.0,
            gamma0: 0.0,
            ..*self
        }
    }
}
