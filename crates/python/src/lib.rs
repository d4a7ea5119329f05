//! `kappa._kappa`: the native half of the Python package `kappa` (PyO3). It exposes the
//! screening theory and its fits from kappa-analysis as they are, with the GIL released while
//! they compute; the package's Python half (`python/kappa/`) shapes arrays, wraps results and
//! reads the result store with h5py.
//!
//! Units are the library's: everything here is dimensionless (lengths in units of `r_out`,
//! `omega = Omega t_c`).

mod error;
mod fit;
mod theory;

use pyo3::prelude::*;

/// The module's functions: `theory` and `fit`.
#[pymodule]
fn _kappa(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(theory::theory, m)?)?;
    m.add_function(wrap_pyfunction!(fit::fit, m)?)?;
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    Ok(())
}
