#![allow(clippy::needless_range_loop)]

//! Integration tests of kappa-analysis: reference values from SciPy (tests/data, produced by
//! tests/data/gen_reference.py), BVP convergence, fit recovery, and the profile path.

mod common;
mod ensemble;
mod fits;
mod profiles;
mod reference;
mod statics;
mod wavenumber;
