//! `theory`: a model's profile `f(chi)`, `g(chi)`, as `kappa theory` computes it.

use kappa_analysis::{ModelKind, ModelParams, theory_profile};
use numpy::{PyArray1, PyReadonlyArray1};
use pyo3::prelude::*;

use crate::error;

/// `(f, g)` as numpy arrays.
type Profile<'py> = (Bound<'py, PyArray1<f64>>, Bound<'py, PyArray1<f64>>);

/// `(f, g)` of `model` ("elastic", "closed" or "exact") at the points `chi` (each > 0).
///
/// `kappa` and `gamma0` are required by closed and exact and ignored by elastic, as on the
/// command line; `eps` is the exponent of gamma(chi) = gamma0 (chi / chi_in)^eps. All values
/// dimensionless; `f`, `g` and `delta1 = -f(chi_in)`, `delta2 = g(chi_in)` in units of r_out.
#[pyfunction]
#[pyo3(signature = (model, chi, *, omega, kappa=None, gamma0=None, eps=0.5, chi_in, delta1, delta2))]
#[allow(clippy::too_many_arguments)]
pub fn theory<'py>(
    py: Python<'py>,
    model: &str,
    chi: PyReadonlyArray1<'py, f64>,
    omega: f64,
    kappa: Option<f64>,
    gamma0: Option<f64>,
    eps: f64,
    chi_in: f64,
    delta1: f64,
    delta2: f64,
) -> PyResult<Profile<'py>> {
    let kind: ModelKind = model.parse().map_err(|e| error::to_py("invalid model", &e))?;
    // The command line's rule: only elastic may leave kappa and gamma0 out.
    let needed = |v: Option<f64>, name: &str| match (v, kind) {
        (Some(v), _) => Ok(v),
        (None, ModelKind::Elastic) => Ok(0.0),
        (None, _) => Err(error::input(format!("{name} is required by the {kind} model (it is ignored only by elastic)"))),
    };
    let params = ModelParams {
        omega,
        kappa: needed(kappa, "kappa")?,
        gamma0: needed(gamma0, "gamma0")?,
        eps,
        chi_in,
        delta1,
        delta2,
    };
    let chi: Vec<f64> = chi.as_array().iter().copied().collect();
    let profile = py
        .detach(move || theory_profile(kind, &params, &chi))
        .map_err(|e| error::to_py(&format!("cannot evaluate the {kind} model"), &e))?;
    Ok((PyArray1::from_vec(py, profile.f), PyArray1::from_vec(py, profile.g)))
}
