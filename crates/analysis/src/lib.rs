//! Analysis for kappa: from displacement samples to radial profiles, the screening theory's
//! profiles, fits of `kappa` and `gamma0` with honest errors, and ensemble statistics.
//!
//! # Units (docs/physics.md §5, §7)
//! Lengths are in units of the outer radius `r_out` (`chi = r / r_out`, displacements
//! `u / r_out`), times in units of `t_c = r_out / c_d` (`tau = t / t_c`), and the drive
//! frequency `omega = Omega t_c` is dimensionless. The profile constructor takes positions and
//! times in simulation units together with `r_out` and `t_c` and converts once, at its input;
//! everything downstream of it (theory, fits) is dimensionless.
//!
//! # Sign conventions (docs/physics.md §8)
//! A measured band displacement is `u(tau) = c + f sin(omega tau) + g cos(omega tau)`; the
//! complex profile is `z = g + i f`, so that `u - c = Re[z exp(-i omega tau)]`. The drive
//! `r_in(t) = r_in(0) - delta sin(Omega t)` gives `f(chi_in) = -delta1 < 0`,
//! `g(chi_in) = delta2`, i.e. `z(chi_in) = delta2 - i delta1`.
//!
//! # Modules
//! - [`profile`]: band binning, radial/azimuthal projection, streaming lock-in.
//! - [`theory`]: complex Bessel functions and the three models (elastic, closed form, exact BVP).
//! - [`fit`]: Levenberg–Marquardt multi-start fits of `(kappa, gamma0)`.
//! - [`record`]: one model's fit as a task records it, with the `[analysis]` settings.
//! - [`ensemble`]: per-`omega` statistics over configurations and linear trends.
//! - [`plasticity`]: how many disks' equilibrium moved between two equilibria, and how far.
//! - [`statics`]: the static limit (one inflation, no drive) and its fit of `kappa^2`.

// `!(x > 0.0)` is deliberate throughout: it rejects NaN along with the out-of-range values.
// Index loops mirror the formulas of the small dense algebra they implement.
#![allow(clippy::neg_cmp_op_on_partial_ord, clippy::needless_range_loop)]

pub mod ensemble;
pub mod error;
pub mod fit;
mod linalg;
pub mod plasticity;
pub mod profile;
pub mod record;
pub mod statics;
pub mod theory;
pub mod wavenumber;

pub use ensemble::{DEGENERATE, LinearFit, Stat, Summary, Trend, WeightScaling, summarize, summarize_by_omega, weighted_linear_fit};
pub use error::AnalysisError;
pub use fit::{Convergence, CovarianceScaling, DeltaMode, EpsMode, FitFlag, FitOptions, FitResult, ProfileData, fit_profile};
pub use plasticity::{ACTIVITY_QUANTILES, ACTIVITY_THRESHOLD_RADII, PlasticActivity, plastic_activity};
pub use profile::{
    BandFit, BandInfo, BandSpec, Bands, Component, Harmonic, IdMap, LockInParams, MeasuredProfiles, ProfileBuilder, measure_profiles, whole_period_samples,
};
pub use record::{FitRecord, FitSettings, fit_model};
pub use statics::{StaticData, StaticFit, StaticFitOptions, fit_static, static_bands, static_profile};
pub use theory::bvp::BvpOptions;
pub use theory::model::even_chi;
pub use theory::{ModelKind, ModelParams, TheoryProfile, theory_profile};
pub use wavenumber::{WavenumberFit, fit_wavenumber};

/// Complex double, `re + i im`.
pub type C64 = num_complex::Complex<f64>;
