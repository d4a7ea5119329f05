//! `fit`: `(kappa, gamma0)` fitted to a measured profile, as `kappa fit` does it.

use kappa_analysis::{DeltaMode, EpsMode, FitOptions, ModelKind, ProfileData, fit_profile};
use numpy::PyReadonlyArray1;
use pyo3::prelude::*;
use pyo3::types::PyDict;

use crate::error;

fn to_vec(a: &PyReadonlyArray1<'_, f64>) -> Vec<f64> {
    a.as_array().iter().copied().collect()
}

/// Fits `model` ("exact" or "closed") to the profile `chi`, `f`, `g` (chi increasing, the
/// first point the innermost band) at drive frequency `omega`, with the command line's
/// defaults: `delta1 = -f[0]`, `delta2 = g[0]` unless `free_deltas`, `eps` fixed unless
/// `free_eps`, `chi_in = chi[0]` unless given. Without `f_err`, `g_err` the errors are scaled
/// by the residuals.
///
/// Returns the library's `FitResult` as a dict (its fields, NaN kept) plus `converged`,
/// `omega` and `deltas` (`first_band` or `free`), as `kappa fit --json` prints them.
#[pyfunction]
#[pyo3(signature = (chi, f, g, omega, *, f_err=None, g_err=None, model="exact", chi_in=None, free_deltas=false, eps=0.5, free_eps=false))]
#[allow(clippy::too_many_arguments)]
pub fn fit<'py>(
    py: Python<'py>,
    chi: PyReadonlyArray1<'py, f64>,
    f: PyReadonlyArray1<'py, f64>,
    g: PyReadonlyArray1<'py, f64>,
    omega: f64,
    f_err: Option<PyReadonlyArray1<'py, f64>>,
    g_err: Option<PyReadonlyArray1<'py, f64>>,
    model: &str,
    chi_in: Option<f64>,
    free_deltas: bool,
    eps: f64,
    free_eps: bool,
) -> PyResult<Bound<'py, PyDict>> {
    let kind: ModelKind = model.parse().map_err(|e| error::to_py("invalid model", &e))?;
    let data = ProfileData {
        chi: to_vec(&chi),
        f: to_vec(&f),
        g: to_vec(&g),
        f_err: f_err.as_ref().map(to_vec),
        g_err: g_err.as_ref().map(to_vec),
    };
    let opts = FitOptions {
        model: kind,
        chi_in,
        deltas: if free_deltas { DeltaMode::Free } else { DeltaMode::FirstBand },
        eps: if free_eps { EpsMode::Free(eps) } else { EpsMode::Fixed(eps) },
        ..FitOptions::new(omega)
    };
    let result = py
        .detach(|| fit_profile(&data, &opts))
        .map_err(|e| error::to_py("cannot fit the profile", &e))?;
    let out = pythonize::pythonize(py, &result)?.cast_into::<PyDict>()?;
    out.set_item("converged", result.converged())?;
    out.set_item("omega", opts.omega)?;
    out.set_item("deltas", if free_deltas { "free" } else { "first_band" })?;
    Ok(out)
}
