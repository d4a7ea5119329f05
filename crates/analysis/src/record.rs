//! One model's fit of a radial profile as a task records it ([`FitRecord`]: flat, every
//! failure a record with NaN values and its reason in the notes), and the `[analysis]`
//! settings a fit is made with ([`FitSettings`]). The task driver and the report's refits
//! both go through [`fit_model`], so a refit is the fit the task made.

use serde::{Deserialize, Serialize};

use crate::fit::{Convergence, DeltaMode, EpsMode, FitOptions, ProfileData, fit_profile};
use crate::theory::ModelKind;

/// The `[analysis]` choices of a fit, apart from the model and `omega`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct FitSettings {
    /// Exponent `eps` of `gamma(chi) = gamma0 (chi / chi_in)^eps` (the start value when fitted).
    pub eps: f64,
    /// Fit `eps` too.
    pub fit_eps: bool,
    /// Fit the boundary values `delta1`, `delta2` instead of taking them from the first band.
    pub free_deltas: bool,
}

impl FitSettings {
    /// The fit options of `model` at `omega` under these settings.
    pub fn options(&self, model: ModelKind, omega: f64) -> FitOptions {
        let mut opts = FitOptions::new(omega);
        opts.model = model;
        opts.eps = if self.fit_eps { EpsMode::Free(self.eps) } else { EpsMode::Fixed(self.eps) };
        opts.deltas = if self.free_deltas { DeltaMode::Free } else { DeltaMode::FirstBand };
        opts
    }
}

/// A fit of one theory model to the radial profile.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct FitRecord {
    /// The model's name ([`ModelKind::name`]: `"exact"`, `"closed"`), as stored.
    pub model: String,
    /// Screening parameter `kappa` (NaN when the fit failed).
    pub kappa: f64,
    /// Dissipation prefactor `gamma0`.
    pub gamma0: f64,
    /// Standard error of `kappa`.
    pub kappa_err: f64,
    /// Standard error of `gamma0`.
    pub gamma0_err: f64,
    /// Exponent `eps` used (or fitted).
    pub eps: f64,
    /// Boundary value `delta1` \[r_out\].
    pub delta1: f64,
    /// Boundary value `delta2` \[r_out\].
    pub delta2: f64,
    /// Inner boundary `chi_in`.
    pub chi_in: f64,
    /// `chi^2 / dof`.
    pub chi2_dof: f64,
    /// Degrees of freedom.
    pub dof: u64,
    /// Whether the fit converged with nothing flagged.
    pub converged: bool,
    /// The fit's flags and errors, as text.
    pub notes: Vec<String>,
}

/// Fits one model to a radial profile at `omega`, never failing: a failure is a record with
/// NaN values and the error in its notes.
pub fn fit_model(data: &ProfileData, model: ModelKind, omega: f64, settings: &FitSettings) -> FitRecord {
    let mut rec = FitRecord {
        model: model.name().to_owned(),
        kappa: f64::NAN,
        gamma0: f64::NAN,
        kappa_err: f64::NAN,
        gamma0_err: f64::NAN,
        eps: settings.eps,
        delta1: f64::NAN,
        delta2: f64::NAN,
        chi_in: data.chi.first().copied().unwrap_or(f64::NAN),
        chi2_dof: f64::NAN,
        dof: 0,
        converged: false,
        notes: Vec::new(),
    };
    match fit_profile(data, &settings.options(model, omega)) {
        Ok(f) => {
            rec.kappa = f.kappa;
            rec.gamma0 = f.gamma0;
            rec.kappa_err = f.kappa_err;
            rec.gamma0_err = f.gamma0_err;
            rec.eps = f.params.eps;
            rec.delta1 = f.params.delta1;
            rec.delta2 = f.params.delta2;
            rec.chi_in = f.params.chi_in;
            rec.chi2_dof = f.chi2_dof;
            rec.dof = f.dof as u64;
            rec.converged = f.converged();
            if !matches!(f.convergence, Convergence::Converged) {
                rec.notes.push(format!("{:?}", f.convergence));
            }
            rec.notes.extend(f.flags.iter().map(|fl| format!("{fl:?}")));
        }
        Err(e) => rec.notes.push(e.to_string()),
    }
    rec
}
