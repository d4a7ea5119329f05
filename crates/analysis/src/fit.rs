//! Fits of the screening theory to measured profiles (docs/physics.md §8): `(kappa, gamma0)`, optionally
//! `eps` and the boundary values, by Levenberg–Marquardt from a grid of starts.
//!
//! - Bounds: the models depend on `kappa` only through `kappa^2`, so `kappa = |u|` with `u`
//!   free is smooth, and a true `kappa = 0` is an ordinary minimum; `gamma0 = v^2 >= 0`. Errors
//!   and covariance are reported in the natural parameters.
//! - Multi-start: the profiles oscillate across the annulus, and spurious minima sit one extra
//!   half-wavelength apart in `sqrt(kappa^2 + omega^2)` (about `pi / (1 - chi_in)`), so the
//!   default grid has `kappa` from 0.25 to 12 in steps under 1.5 and three `gamma0` starts; the
//!   lowest `chi^2` wins, and a different minimum with a `chi^2` within 1 is flagged.
//! - `f` and `g` are fitted together (`f` alone leaves `gamma0` undetermined).
//! - Honest errors: with `delta1 = -f(chi_1)`, `delta2 = g(chi_1)` fixed from the first band,
//!   that band is left out of the residuals and its noise is propagated,
//!   `Cov = A^-1 + D Sigma_delta D^T`, `D = d theta / d delta = -A^-1 J^T K`, `A = J^T J`,
//!   `K = d r / d delta`. Tested on synthetic data: the pulls have unit spread.

use crate::C64;
use crate::error::{AnalysisError, check_finite, check_len};
use crate::linalg::Matrix;
use crate::theory::bvp::BvpOptions;
use crate::theory::model::{ModelKind, ModelParams, model_z};

/// A measured (or synthetic) radial profile: `chi` strictly increasing, the first point being
/// the innermost band.
#[derive(Debug, Clone, PartialEq, Default, serde::Serialize)]
pub struct ProfileData {
    /// `chi = r / r_out` of each band.
    pub chi: Vec<f64>,
    /// `sin(omega tau)` amplitude `f` (units of r_out).
    pub f: Vec<f64>,
    /// `cos(omega tau)` amplitude `g` (units of r_out).
    pub g: Vec<f64>,
    /// Standard errors of `f` (weights `1 / f_err^2`); `None` for unit weights.
    pub f_err: Option<Vec<f64>>,
    /// Standard errors of `g`; `None` for unit weights. Either both or neither are given.
    pub g_err: Option<Vec<f64>>,
}

/// Where `delta1`, `delta2` come from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize)]
pub enum DeltaMode {
    /// `delta1 = -f[0]`, `delta2 = g[0]` (docs/physics.md §7, the paper's choice), with their noise
    /// propagated into the errors (default).
    #[default]
    FirstBand,
    /// Fitted together with `kappa`, `gamma0`.
    Free,
}

/// Whether the dissipation exponent `eps` is fitted.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub enum EpsMode {
    /// Held at this value (default 0.5).
    Fixed(f64),
    /// Fitted, starting from this value.
    Free(f64),
}

impl Default for EpsMode {
    fn default() -> Self {
        Self::Fixed(0.5)
    }
}

/// How the covariance is scaled.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
pub enum CovarianceScaling {
    /// The profile errors are absolute: covariance `(J^T W J)^-1` (default when errors are
    /// given).
    Absolute,
    /// Scaled by `chi^2 / dof` (default without errors, where unit weights carry no scale).
    Residual,
}

/// Options of [`fit_profile`].
#[derive(Debug, Clone, PartialEq)]
pub struct FitOptions {
    /// Drive frequency `omega` of the profile.
    pub omega: f64,
    /// Model fitted: [`ModelKind::Exact`] (default) or [`ModelKind::Closed`];
    /// [`ModelKind::Elastic`] has no parameter to fit and is refused.
    pub model: ModelKind,
    /// Inner boundary `chi_in`; `None` (default) = `chi[0]`. Must equal `chi[0]` with
    /// [`DeltaMode::FirstBand`].
    pub chi_in: Option<f64>,
    /// Boundary values: fixed from the first band (default) or fitted.
    pub deltas: DeltaMode,
    /// Dissipation exponent: fixed 0.5 (default) or fitted.
    pub eps: EpsMode,
    /// Covariance scaling; `None` = [`CovarianceScaling::Absolute`] with errors, else
    /// [`CovarianceScaling::Residual`].
    pub scaling: Option<CovarianceScaling>,
    /// `kappa` starts (default 9 values, 0.25 to 12).
    pub kappa_starts: Vec<f64>,
    /// `gamma0` starts (default 0.3, 1, 3).
    pub gamma0_starts: Vec<f64>,
    /// Upper bound of `kappa`; `None` (default) = `pi / (2 max dchi)`, where the band spacing
    /// `dchi` still samples a wavelength with 4 points. Beyond it the profile, evaluated at the
    /// band centres, aliases: a wavenumber larger by `2 pi / dchi` fits the samples as well, and
    /// such alias minima can have a lower `chi^2` than the true one.
    pub kappa_max: Option<f64>,
    /// Range of a fitted `eps` (default [-2, 3]): beyond it `gamma(chi)` spans many decades
    /// across the annulus, which no measured profile supports and which makes the exact model
    /// needlessly stiff.
    pub eps_range: (f64, f64),
    /// Levenberg–Marquardt iterations per start (default 200).
    pub max_iterations: usize,
    /// Accuracy of the exact model.
    pub bvp: BvpOptions,
}

impl FitOptions {
    /// The defaults at drive frequency `omega`.
    pub fn new(omega: f64) -> Self {
        Self {
            omega,
            model: ModelKind::Exact,
            chi_in: None,
            deltas: DeltaMode::FirstBand,
            eps: EpsMode::default(),
            scaling: None,
            kappa_starts: (0..9).map(|k| 0.25 + (12.0 - 0.25) * k as f64 / 8.0).collect(),
            gamma0_starts: vec![0.3, 1.0, 3.0],
            kappa_max: None,
            eps_range: (-2.0, 3.0),
            max_iterations: 200,
            bvp: BvpOptions::default(),
        }
    }
}

/// How the best start's Levenberg–Marquardt run ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
pub enum Convergence {
    /// Relative change of `chi^2` or of the parameters below 1e-10.
    Converged,
    /// Iteration limit reached first.
    MaxIterations,
    /// No step lowers `chi^2` although the gradient is not small (damping exhausted).
    Stalled,
}

/// Conditions a caller must see next to the numbers.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub enum FitFlag {
    /// The 95% interval of `kappa^2` reaches 0 (`kappa^2 < 2 sigma(kappa^2)`, i.e.
    /// `kappa < 4 kappa_err`): the models are smooth in `kappa^2`, not in `kappa`, so near 0 the
    /// linearized `kappa_err` is not Gaussian (it diverges as `kappa -> 0`); `kappa = 0` is
    /// compatible with the data.
    KappaNearZero,
    /// `gamma0` is within two standard errors of its bound 0 (or at it).
    Gamma0NearZero,
    /// `kappa` sits at its upper bound ([`FitOptions::kappa_max`]).
    KappaAtUpperBound,
    /// A fitted `eps` sits at an end of [`FitOptions::eps_range`].
    EpsAtBound,
    /// The normal matrix is singular: errors are NaN.
    SingularCovariance,
    /// Another start ended in a different minimum (`kappa` more than 3 standard errors away)
    /// with `chi^2` larger by less than 1: the data do not single out one minimum.
    AmbiguousMinimum {
        /// `kappa` of the other minimum.
        kappa: f64,
        /// `gamma0` of the other minimum.
        gamma0: f64,
        /// Its `chi^2` excess (in units where the best `chi^2 / dof` is 1 under residual scaling).
        delta_chi2: f64,
    },
}

/// Result of [`fit_profile`].
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct FitResult {
    /// Model fitted.
    pub model: ModelKind,
    /// All model parameters at the optimum (fixed ones included).
    pub params: ModelParams,
    /// `kappa` estimate.
    pub kappa: f64,
    /// `gamma0` estimate.
    pub gamma0: f64,
    /// Standard error of `kappa` (boundary-value noise included; NaN if flagged singular).
    pub kappa_err: f64,
    /// Standard error of `gamma0`.
    pub gamma0_err: f64,
    /// Standard error of `eps` when fitted.
    pub eps_err: Option<f64>,
    /// Standard error of `delta1` (propagated from the first band, or fitted).
    pub delta1_err: f64,
    /// Standard error of `delta2`.
    pub delta2_err: f64,
    /// Names of the free parameters, the order of `covariance`.
    pub names: Vec<&'static str>,
    /// Covariance of the free parameters (row-major, `names.len()` squared), boundary-value
    /// noise included.
    pub covariance: Vec<f64>,
    /// The Jacobian-only covariance, without the propagated noise of fixed `delta1`, `delta2`
    /// (equal to `covariance` with [`DeltaMode::Free`]); kept to show how much too small it is.
    pub covariance_fit_only: Vec<f64>,
    /// Sum of squared residuals, weighted by `1 / err^2` when error bars are given, else
    /// unweighted (units of r_out squared).
    pub chi2: f64,
    /// Degrees of freedom (residuals minus free parameters).
    pub dof: usize,
    /// `chi2 / dof`: about 1 for a good fit with honest error bars; without error bars, the
    /// residual variance.
    pub chi2_dof: f64,
    /// The covariance scaling used.
    pub scaling: CovarianceScaling,
    /// How the best run ended.
    pub convergence: Convergence,
    /// Flags; empty for a clean fit.
    pub flags: Vec<FitFlag>,
    /// Starts tried / starts that evaluated.
    pub starts: (usize, usize),
    /// Iterations of the best run.
    pub iterations: usize,
}

impl FitResult {
    /// True when the best run converged and nothing is flagged.
    pub fn converged(&self) -> bool {
        self.convergence == Convergence::Converged && self.flags.is_empty()
    }
}

/// Natural parameter slots.
const KAPPA: usize = 0;
const GAMMA0: usize = 1;
const EPS: usize = 2;
const DELTA1: usize = 3;
const DELTA2: usize = 4;
const NAMES: [&str; 5] = ["kappa", "gamma0", "eps", "delta1", "delta2"];

struct Problem<'a> {
    data: &'a ProfileData,
    opts: &'a FitOptions,
    chi_in: f64,
    /// Bands in the residuals.
    first: usize,
    sf: Vec<f64>,
    sg: Vec<f64>,
    free: Vec<usize>,
    /// Natural parameters, fixed ones at their values.
    base: [f64; 5],
    kappa_max: f64,
}

impl Problem<'_> {
    fn params(&self, p: &[f64; 5]) -> ModelParams {
        ModelParams {
            omega: self.opts.omega,
            kappa: p[KAPPA],
            gamma0: p[GAMMA0],
            eps: p[EPS],
            chi_in: self.chi_in,
            delta1: p[DELTA1],
            delta2: p[DELTA2],
        }
    }

    fn residuals(&self, p: &[f64; 5]) -> Result<Vec<f64>, AnalysisError> {
        let chi = &self.data.chi[self.first..];
        let z: Vec<C64> = model_z(self.opts.model, &self.params(p), chi, &self.opts.bvp)?;
        let n = chi.len();
        let mut r = Vec::with_capacity(2 * n);
        for k in 0..n {
            r.push((self.data.f[self.first + k] - z[k].im) / self.sf[k]);
        }
        for k in 0..n {
            r.push((self.data.g[self.first + k] - z[k].re) / self.sg[k]);
        }
        Ok(r)
    }

    fn step(&self, p: &[f64; 5], j: usize) -> f64 {
        match j {
            KAPPA | GAMMA0 => 1e-5 * p[j].abs().max(0.1),
            EPS => 1e-5 * p[j].abs().max(0.1),
            _ => 1e-4 * p[DELTA1].abs().max(p[DELTA2].abs()).max(1e-300),
        }
    }

    /// Columns `d r / d p_j` by central differences, for each slot in `slots`.
    fn jacobian(&self, p: &[f64; 5], slots: &[usize]) -> Result<Vec<Vec<f64>>, AnalysisError> {
        slots
            .iter()
            .map(|&j| {
                let h = self.step(p, j);
                let (mut a, mut b) = (*p, *p);
                a[j] += h;
                b[j] -= h;
                let (ra, rb) = (self.residuals(&a)?, self.residuals(&b)?);
                Ok(ra.iter().zip(&rb).map(|(x, y)| (x - y) / (2.0 * h)).collect())
            })
            .collect()
    }

    /// Columns `d r / d p_j` by forward differences from `r0 = r(p)`: half the cost of central
    /// differences, accurate enough to steer the iterations (not used for the covariance).
    fn jacobian_forward(&self, p: &[f64; 5], r0: &[f64], slots: &[usize]) -> Result<Vec<Vec<f64>>, AnalysisError> {
        slots
            .iter()
            .map(|&j| {
                let h = 10.0 * self.step(p, j);
                let mut a = *p;
                a[j] += h;
                let ra = self.residuals(&a)?;
                Ok(ra.iter().zip(r0).map(|(x, y)| (x - y) / h).collect())
            })
            .collect()
    }

    fn to_natural(&self, u: &[f64]) -> [f64; 5] {
        let mut p = self.base;
        for (&j, &v) in self.free.iter().zip(u) {
            p[j] = match j {
                KAPPA => v.abs(),
                GAMMA0 => v * v,
                _ => v,
            };
        }
        p
    }

    fn to_internal(&self, p: &[f64; 5]) -> Vec<f64> {
        self.free.iter().map(|&j| if j == GAMMA0 { p[j].max(0.0).sqrt() } else { p[j] }).collect()
    }
}

fn cost(r: &[f64]) -> f64 {
    0.5 * r.iter().map(|v| v * v).sum::<f64>()
}

struct Run {
    p: [f64; 5],
    cost: f64,
    convergence: Convergence,
    iterations: usize,
}

fn levenberg_marquardt(pr: &Problem<'_>, start: [f64; 5]) -> Result<Run, AnalysisError> {
    let m = pr.free.len();
    let mut u = pr.to_internal(&start);
    let mut p = pr.to_natural(&u);
    let mut r = pr.residuals(&p)?;
    let mut c = cost(&r);
    let mut lambda = 1e-3;
    for it in 0..pr.opts.max_iterations {
        let jp = pr.jacobian_forward(&p, &r, &pr.free)?;
        // Chain rule to the internal parameters.
        let ju: Vec<Vec<f64>> = jp
            .iter()
            .zip(&pr.free)
            .zip(&u)
            .map(|((col, &j), &uj)| {
                let d = match j {
                    KAPPA if uj < 0.0 => -1.0,
                    GAMMA0 => 2.0 * uj,
                    _ => 1.0,
                };
                col.iter().map(|v| v * d).collect()
            })
            .collect();
        let a = Matrix::gram(&ju);
        let grad: Vec<f64> = ju.iter().map(|col| col.iter().zip(&r).map(|(j, r)| j * r).sum()).collect();
        let dmax = (0..m).map(|i| a.get(i, i)).fold(0.0_f64, f64::max);
        // Decrease of the cost a full Gauss-Newton step predicts: scale-free convergence test.
        let predicted = {
            let mut reg = a.clone();
            for i in 0..m {
                reg.add(i, i, 1e-14 * dmax + f64::MIN_POSITIVE);
            }
            reg.solve(&grad, "Gauss-Newton prediction")
                .map(|x| 0.5 * x.iter().zip(&grad).map(|(x, g)| x * g).sum::<f64>())
                .unwrap_or(f64::INFINITY)
        };
        if predicted <= 1e-14 * c || c == 0.0 {
            return Ok(Run {
                p,
                cost: c,
                convergence: Convergence::Converged,
                iterations: it,
            });
        }
        loop {
            let mut damped = a.clone();
            for i in 0..m {
                damped.add(i, i, lambda * a.get(i, i).max(1e-12 * dmax).max(f64::MIN_POSITIVE));
            }
            let neg: Vec<f64> = grad.iter().map(|g| -g).collect();
            let delta = match damped.solve(&neg, "Levenberg-Marquardt step") {
                Ok(d) => d,
                Err(_) => {
                    lambda *= 10.0;
                    if lambda > 1e16 {
                        return Ok(Run {
                            p,
                            cost: c,
                            convergence: Convergence::Stalled,
                            iterations: it,
                        });
                    }
                    continue;
                }
            };
            let un: Vec<f64> = u.iter().zip(&delta).map(|(a, b)| a + b).collect();
            let pn = pr.to_natural(&un);
            // The upper bound of kappa acts by rejecting steps across it.
            let (elo, ehi) = pr.opts.eps_range;
            let trial = if pn[KAPPA] > pr.kappa_max {
                Err(AnalysisError::InvalidParameter {
                    name: "kappa",
                    value: pn[KAPPA],
                    reason: "above kappa_max",
                })
            } else if !(elo..=ehi).contains(&pn[EPS]) {
                Err(AnalysisError::InvalidParameter {
                    name: "eps",
                    value: pn[EPS],
                    reason: "outside eps_range",
                })
            } else {
                pr.residuals(&pn).map(|rn| (cost(&rn), rn))
            };
            match trial {
                Ok((cn, rn)) if cn.is_finite() && cn < c => {
                    let small_step = delta.iter().zip(&u).all(|(d, x)| d.abs() <= 1e-10 * (x.abs() + 1e-10));
                    let small_gain = c - cn <= 1e-10 * c;
                    u = un;
                    p = pn;
                    r = rn;
                    c = cn;
                    lambda = (lambda * 0.3).max(1e-12);
                    if small_step || small_gain {
                        return Ok(Run {
                            p,
                            cost: c,
                            convergence: Convergence::Converged,
                            iterations: it + 1,
                        });
                    }
                    break;
                }
                _ => {
                    lambda *= 10.0;
                    if lambda > 1e16 {
                        // No step lowers the cost: a numerical minimum when the predicted gain
                        // is negligible (model round-off), else a stall.
                        let conv = if predicted <= 1e-8 * c {
                            Convergence::Converged
                        } else {
                            Convergence::Stalled
                        };
                        return Ok(Run {
                            p,
                            cost: c,
                            convergence: conv,
                            iterations: it,
                        });
                    }
                }
            }
        }
    }
    Ok(Run {
        p,
        cost: c,
        convergence: Convergence::MaxIterations,
        iterations: pr.opts.max_iterations,
    })
}

fn validate(data: &ProfileData) -> Result<(Vec<f64>, Vec<f64>, bool), AnalysisError> {
    let n = data.chi.len();
    check_len("chi vs f", n, data.f.len())?;
    check_len("chi vs g", n, data.g.len())?;
    check_finite("chi", &data.chi)?;
    check_finite("f", &data.f)?;
    check_finite("g", &data.g)?;
    if let Some(i) = data.chi.windows(2).position(|w| !(w[1] > w[0])) {
        return Err(AnalysisError::InvalidBands {
            detail: format!("chi must increase strictly (index {})", i + 1),
        });
    }
    if let Some(i) = data.chi.iter().position(|&c| !(c > 0.0)) {
        return Err(AnalysisError::InvalidParameter {
            name: "chi",
            value: data.chi[i],
            reason: "must be > 0",
        });
    }
    let check_err = |what: &'static str, e: &[f64]| -> Result<(), AnalysisError> {
        check_len(what, n, e.len())?;
        for (index, &v) in e.iter().enumerate() {
            if !(v.is_finite() && v > 0.0) {
                return Err(AnalysisError::NonPositiveError { what, index, value: v });
            }
        }
        Ok(())
    };
    match (&data.f_err, &data.g_err) {
        (Some(fe), Some(ge)) => {
            check_err("f_err", fe)?;
            check_err("g_err", ge)?;
            Ok((fe.clone(), ge.clone(), true))
        }
        (None, None) => {
            // Without error bars every point weighs the same; the common scale (the largest
            // |f|, |g|) keeps the cost O(1) and cancels from the residual-scaled covariance.
            let s0 = data.f.iter().chain(&data.g).fold(0.0_f64, |m, v| m.max(v.abs()));
            if !(s0 > 0.0) {
                return Err(AnalysisError::InvalidParameter {
                    name: "f, g",
                    value: s0,
                    reason: "profile is identically zero",
                });
            }
            Ok((vec![s0; n], vec![s0; n], false))
        }
        _ => Err(AnalysisError::InvalidParameter {
            name: "f_err/g_err",
            value: f64::NAN,
            reason: "give both error columns or neither",
        }),
    }
}

/// Fits `(kappa, gamma0)` (and optionally `eps`, `delta1`, `delta2`) of `opts.model` to `data`.
pub fn fit_profile(data: &ProfileData, opts: &FitOptions) -> Result<FitResult, AnalysisError> {
    if !(opts.omega.is_finite() && opts.omega > 0.0) {
        return Err(AnalysisError::InvalidParameter {
            name: "omega",
            value: opts.omega,
            reason: "must be finite and > 0",
        });
    }
    if opts.model == ModelKind::Elastic {
        return Err(AnalysisError::InvalidParameter {
            name: "model",
            value: f64::NAN,
            reason: "the elastic model has no parameter to fit; use closed or exact",
        });
    }
    let (sf_all, sg_all, has_errors) = validate(data)?;
    for (name, starts) in [("kappa_starts", &opts.kappa_starts), ("gamma0_starts", &opts.gamma0_starts)] {
        if starts.is_empty() || starts.iter().any(|v| !(v.is_finite() && *v >= 0.0)) {
            return Err(AnalysisError::InvalidParameter {
                name,
                value: starts.first().copied().unwrap_or(f64::NAN),
                reason: "need at least one start, each finite and >= 0",
            });
        }
    }
    let n = data.chi.len();
    if n == 0 {
        return Err(AnalysisError::TooFewPoints { points: 0, parameters: 2 });
    }
    let chi_in = opts.chi_in.unwrap_or(data.chi[0]);
    if !(chi_in.is_finite() && chi_in > 0.0 && chi_in < 1.0) {
        return Err(AnalysisError::InvalidParameter {
            name: "chi_in",
            value: chi_in,
            reason: "must lie in (0, 1)",
        });
    }
    if opts.deltas == DeltaMode::FirstBand && (chi_in - data.chi[0]).abs() > 1e-12 {
        return Err(AnalysisError::InvalidParameter {
            name: "chi_in",
            value: chi_in,
            reason: "with delta1, delta2 from the first band, chi_in must be the first band's chi; fit the deltas to use another chi_in",
        });
    }
    let (eps0, eps_free) = match opts.eps {
        EpsMode::Fixed(e) => (e, false),
        EpsMode::Free(e) => (e, true),
    };
    let (elo, ehi) = opts.eps_range;
    if !(eps0.is_finite() && (!eps_free || (elo..=ehi).contains(&eps0))) {
        return Err(AnalysisError::InvalidParameter {
            name: "eps",
            value: eps0,
            reason: "must be finite (and inside eps_range when fitted)",
        });
    }
    let first = if opts.deltas == DeltaMode::FirstBand { 1 } else { 0 };
    let mut free = vec![KAPPA, GAMMA0];
    if eps_free {
        free.push(EPS);
    }
    if opts.deltas == DeltaMode::Free {
        free.extend([DELTA1, DELTA2]);
    }
    let points = 2 * (n - first);
    if points <= free.len() {
        return Err(AnalysisError::TooFewPoints {
            points,
            parameters: free.len(),
        });
    }
    let spacing = data.chi.windows(2).map(|w| w[1] - w[0]).fold(0.0_f64, f64::max);
    let kappa_max = match opts.kappa_max {
        Some(k) if k.is_finite() && k > 0.0 => k,
        Some(k) => {
            return Err(AnalysisError::InvalidParameter {
                name: "kappa_max",
                value: k,
                reason: "must be finite and > 0",
            });
        }
        None if spacing > 0.0 => std::f64::consts::PI / (2.0 * spacing),
        None => f64::INFINITY,
    };
    let scaling = opts.scaling.unwrap_or(if has_errors {
        CovarianceScaling::Absolute
    } else {
        CovarianceScaling::Residual
    });
    let pr = Problem {
        data,
        opts,
        chi_in,
        first,
        sf: sf_all[first..].to_vec(),
        sg: sg_all[first..].to_vec(),
        free: free.clone(),
        base: [0.0, 0.0, eps0, -data.f[0], data.g[0]],
        kappa_max,
    };

    let mut runs = Vec::new();
    let mut last_err = None;
    let mut tried = 0;
    for &k0 in &opts.kappa_starts {
        for &g0 in &opts.gamma0_starts {
            tried += 1;
            let mut start = pr.base;
            start[KAPPA] = k0.clamp(0.0, kappa_max);
            start[GAMMA0] = g0.max(0.0);
            match levenberg_marquardt(&pr, start) {
                Ok(run) if run.cost.is_finite() => runs.push(run),
                Ok(_) => {}
                Err(e) => last_err = Some(e),
            }
        }
    }
    let Some(best) = runs.iter().min_by(|a, b| a.cost.total_cmp(&b.cost)) else {
        return Err(AnalysisError::NoValidStart {
            last: Box::new(last_err.unwrap_or(AnalysisError::TooFewPoints {
                points,
                parameters: free.len(),
            })),
        });
    };
    let p = best.p;
    let chi2_internal = 2.0 * best.cost;
    let dof = points - free.len();
    let s2 = match scaling {
        CovarianceScaling::Absolute => 1.0,
        CovarianceScaling::Residual => chi2_internal / dof as f64,
    };
    // Without error bars the internal weights are a common scale; report the plain sum of
    // squared residuals then.
    let chi2 = if has_errors { chi2_internal } else { chi2_internal * sf_all[0] * sf_all[0] };
    let chi2_dof = chi2 / dof as f64;

    let mut flags = Vec::new();
    let m = free.len();
    let jac = pr.jacobian(&p, &free)?;
    let a = Matrix::gram(&jac);
    let mut cov = vec![f64::NAN; m * m];
    let mut cov_fit_only = cov.clone();
    let (mut d1_err, mut d2_err) = (f64::NAN, f64::NAN);
    match a.inverse("fit covariance") {
        Ok(ainv) => {
            for i in 0..m {
                for j in 0..m {
                    cov[i * m + j] = s2 * ainv.get(i, j);
                }
            }
            cov_fit_only = cov.clone();
            if opts.deltas == DeltaMode::FirstBand {
                // Noise of the fixed boundary values: var(delta1) = f_err[0]^2, var(delta2) =
                // g_err[0]^2 (times the residual scale).
                let var = [s2 * sf_all[0] * sf_all[0], s2 * sg_all[0] * sg_all[0]];
                d1_err = var[0].sqrt();
                d2_err = var[1].sqrt();
                let k = pr.jacobian(&p, &[DELTA1, DELTA2])?;
                // D = -A^-1 J^T K  (m x 2).
                let jtk: Vec<[f64; 2]> = jac.iter().map(|col| [0, 1].map(|c| col.iter().zip(&k[c]).map(|(x, y)| x * y).sum())).collect();
                let d: Vec<[f64; 2]> = (0..m)
                    .map(|i| [0, 1].map(|c| -(0..m).map(|l| ainv.get(i, l) * jtk[l][c]).sum::<f64>()))
                    .collect();
                for i in 0..m {
                    for j in 0..m {
                        cov[i * m + j] += d[i][0] * d[j][0] * var[0] + d[i][1] * d[j][1] * var[1];
                    }
                }
            }
        }
        Err(_) => flags.push(FitFlag::SingularCovariance),
    }
    let err = |slot: usize| free.iter().position(|&j| j == slot).map(|i| cov[i * m + i].sqrt());
    if opts.deltas == DeltaMode::Free {
        d1_err = err(DELTA1).unwrap_or(f64::NAN);
        d2_err = err(DELTA2).unwrap_or(f64::NAN);
    }
    let kappa_err = err(KAPPA).unwrap_or(f64::NAN);
    let gamma0_err = err(GAMMA0).unwrap_or(f64::NAN);
    if p[KAPPA] < 1e-8 || p[KAPPA] < 4.0 * kappa_err {
        flags.push(FitFlag::KappaNearZero);
    }
    if p[GAMMA0] < 1e-8 || p[GAMMA0] < 2.0 * gamma0_err {
        flags.push(FitFlag::Gamma0NearZero);
    }
    if eps_free && (p[EPS] - elo < 1e-6 * (ehi - elo) || ehi - p[EPS] < 1e-6 * (ehi - elo)) {
        flags.push(FitFlag::EpsAtBound);
    }
    if p[KAPPA] > 0.999 * kappa_max {
        flags.push(FitFlag::KappaAtUpperBound);
    }
    if kappa_err.is_finite() {
        let other = runs
            .iter()
            .filter(|r| (r.p[KAPPA] - p[KAPPA]).abs() > 3.0 * kappa_err && 2.0 * (r.cost - best.cost) / s2 < 1.0)
            .min_by(|a, b| a.cost.total_cmp(&b.cost));
        if let Some(o) = other {
            flags.push(FitFlag::AmbiguousMinimum {
                kappa: o.p[KAPPA],
                gamma0: o.p[GAMMA0],
                delta_chi2: 2.0 * (o.cost - best.cost) / s2,
            });
        }
    }
    Ok(FitResult {
        model: opts.model,
        params: pr.params(&p),
        kappa: p[KAPPA],
        gamma0: p[GAMMA0],
        kappa_err,
        gamma0_err,
        eps_err: err(EPS),
        delta1_err: d1_err,
        delta2_err: d2_err,
        names: free.iter().map(|&j| NAMES[j]).collect(),
        covariance: cov,
        covariance_fit_only: cov_fit_only,
        chi2,
        dof,
        chi2_dof,
        scaling,
        convergence: best.convergence,
        flags,
        starts: (tried, runs.len()),
        iterations: best.iterations,
    })
}
