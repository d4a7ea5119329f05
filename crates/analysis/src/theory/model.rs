//! The three profile models of docs/physics.md §8 behind one entry point.

use std::fmt;
use std::str::FromStr;

use crate::C64;
use crate::error::AnalysisError;
use crate::theory::bvp::{self, BvpOptions};
use crate::theory::closed;
pub use crate::theory::params::ModelParams;

/// Which theory gives the profile: the one model identifier from the sweep file (`[analysis]
/// models`) through the task spec, the stored fits (`/fits/<name>`) and the CLI to the
/// report. It serializes as its [`name`](Self::name) (a string in JSON, TOML and postcard
/// alike, so stored names and checkpoints are those of plain strings). A new model is a
/// variant here, its arms in [`model_z`] and the methods below, and its place in
/// [`ModelKind::ALL`] (and [`ModelKind::FITTED`] when tasks fit it).
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash, serde::Serialize, serde::Deserialize)]
#[serde(into = "&'static str", try_from = "String")]
pub enum ModelKind {
    /// (a) Purely elastic: `kappa = 0`, `gamma = 0` (paper eq. bessel3; `z` real up to the
    /// boundary phase). `kappa`, `gamma0`, `eps` are ignored.
    Elastic,
    /// (b) The paper's closed form `z = G J1(zeta) + H Y1(zeta)` with the `chi`-dependent
    /// `zeta(chi) = chi sqrt(kappa^2 + omega^2 + i gamma(chi) omega)`. Exact only for `eps = 0`.
    Closed,
    /// (c) The exact solution of the boundary-value problem with `chi`-dependent `gamma`
    /// (the default for fits).
    Exact,
}

impl ModelKind {
    /// Every model, in the order the CLI lists them.
    pub const ALL: [ModelKind; 3] = [Self::Elastic, Self::Closed, Self::Exact];

    /// The models a task fits to its profiles (`kappa` and `gamma0` free), headline first.
    pub const FITTED: [ModelKind; 2] = [Self::Exact, Self::Closed];

    /// The name used in sweep files, on the command line, in stores and outputs.
    pub fn name(self) -> &'static str {
        match self {
            Self::Elastic => "elastic",
            Self::Closed => "closed",
            Self::Exact => "exact",
        }
    }

    /// How figures and tables call it.
    pub fn label(self) -> &'static str {
        match self {
            Self::Elastic => "elastic",
            Self::Closed => "closed form",
            Self::Exact => "exact model",
        }
    }

    /// One line on what it is (the CLI's help for its value).
    pub fn description(self) -> &'static str {
        match self {
            Self::Elastic => "Purely elastic: kappa = gamma0 = 0 (uses omega, chi_in, delta1, delta2 only)",
            Self::Closed => {
                "The paper's closed form G J1(zeta) + H Y1(zeta) (exact only for eps = 0; fitted where gamma varies with chi, gamma0 comes out about 0.7x too small)"
            }
            Self::Exact => "The exact solution of the boundary-value problem with chi-dependent gamma",
        }
    }

    /// Whether tasks fit it ([`ModelKind::FITTED`]).
    pub fn is_fitted(self) -> bool {
        Self::FITTED.contains(&self)
    }
}

impl From<ModelKind> for &'static str {
    fn from(m: ModelKind) -> Self {
        m.name()
    }
}

impl TryFrom<String> for ModelKind {
    type Error = AnalysisError;
    fn try_from(s: String) -> Result<Self, Self::Error> {
        s.parse()
    }
}

impl fmt::Display for ModelKind {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

impl FromStr for ModelKind {
    type Err = AnalysisError;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        Self::ALL
            .into_iter()
            .find(|m| m.name() == s)
            .ok_or_else(|| AnalysisError::UnknownModel { name: s.to_string() })
    }
}

/// A theory profile sampled at given `chi`.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct TheoryProfile {
    /// The model that produced it.
    pub model: ModelKind,
    /// The parameters used.
    pub params: ModelParams,
    /// `chi = r / r_out`.
    pub chi: Vec<f64>,
    /// `f(chi) = Im z`, the `sin(omega tau)` amplitude (units of r_out).
    pub f: Vec<f64>,
    /// `g(chi) = Re z`, the `cos(omega tau)` amplitude (units of r_out).
    pub g: Vec<f64>,
}

fn check_chi(chi: &[f64]) -> Result<(), AnalysisError> {
    for (index, &c) in chi.iter().enumerate() {
        if !(c.is_finite() && c > 0.0) {
            return Err(AnalysisError::NonFinite {
                what: "chi (must be finite and > 0)",
                index,
            });
        }
    }
    Ok(())
}

/// Complex profile `z(chi) = g + i f` of a model, without range checks on `kappa`, `gamma0`
/// (the fits evaluate slightly negative values in finite differences; the models depend on
/// `kappa^2` and continuously on `gamma0`).
pub fn model_z(kind: ModelKind, p: &ModelParams, chi: &[f64], bvp: &BvpOptions) -> Result<Vec<C64>, AnalysisError> {
    check_chi(chi)?;
    match kind {
        ModelKind::Elastic => closed::closed_form(&p.elastic(), chi),
        ModelKind::Closed => closed::closed_form(p, chi),
        ModelKind::Exact => Ok(bvp::solve(p, chi, bvp)?.z),
    }
}

/// The profile `f(chi)`, `g(chi)` of `model` at the given `chi` (each finite and > 0), with
/// the default BVP tolerance for the exact model. Parameters a model does not use are ignored.
pub fn theory_profile(model: ModelKind, params: &ModelParams, chi: &[f64]) -> Result<TheoryProfile, AnalysisError> {
    params.validate()?;
    let z = model_z(model, params, chi, &BvpOptions::default())?;
    Ok(TheoryProfile {
        model,
        params: *params,
        chi: chi.to_vec(),
        f: z.iter().map(|z| z.im).collect(),
        g: z.iter().map(|z| z.re).collect(),
    })
}

/// `n >= 2` evenly spaced points from `chi_in` to 1 inclusive.
pub fn even_chi(chi_in: f64, n: usize) -> Result<Vec<f64>, AnalysisError> {
    if n < 2 {
        return Err(AnalysisError::InvalidParameter {
            name: "points",
            value: n as f64,
            reason: "need at least 2",
        });
    }
    Ok((0..n).map(|k| chi_in + (1.0 - chi_in) * k as f64 / (n - 1) as f64).collect())
}
