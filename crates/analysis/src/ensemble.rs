//! Statistics over configurations (docs/physics.md §8): per `omega` the mean, the sample standard
//! deviation (the paper's error bars) and a Student-t 95% interval of the mean; weighted linear
//! regression `y = a + b omega` with intervals on slope and intercept.

use serde::{Deserialize, Serialize};
use statrs::distribution::{ContinuousCDF, StudentsT};

use crate::error::{AnalysisError, check_finite, check_len};

/// Two-sided 95% quantile of the standard normal.
const Z95: f64 = 1.959_963_984_540_054;

fn t95(dof: f64) -> Result<f64, AnalysisError> {
    let t = StudentsT::new(0.0, 1.0, dof).map_err(|_| AnalysisError::InvalidParameter {
        name: "dof",
        value: dof,
        reason: "must be > 0",
    })?;
    Ok(t.inverse_cdf(0.975))
}

/// Summary of a sample of values (e.g. fitted `kappa` over configurations at one `omega`).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct Summary {
    /// Number of values.
    pub n: usize,
    /// Mean.
    pub mean: f64,
    /// Sample standard deviation (divisor `n - 1`).
    pub std: f64,
    /// Standard error of the mean, `std / sqrt(n)`.
    pub sem: f64,
    /// Student-t quantile `t_{0.975, n-1}` used for the interval.
    pub t_quantile: f64,
    /// Lower end of the 95% interval of the mean.
    pub ci95_lo: f64,
    /// Upper end of the 95% interval of the mean.
    pub ci95_hi: f64,
}

/// Mean, sample standard deviation and Student-t 95% interval; needs `n >= 2` finite values.
pub fn summarize(values: &[f64]) -> Result<Summary, AnalysisError> {
    check_finite("values", values)?;
    let n = values.len();
    if n < 2 {
        return Err(AnalysisError::TooFewValues {
            what: "a standard deviation",
            needed: 2,
            got: n,
        });
    }
    let mean = values.iter().sum::<f64>() / n as f64;
    let var = values.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / (n - 1) as f64;
    let std = var.sqrt();
    let sem = std / (n as f64).sqrt();
    let t = t95((n - 1) as f64)?;
    Ok(Summary {
        n,
        mean,
        std,
        sem,
        t_quantile: t,
        ci95_lo: mean - t * sem,
        ci95_hi: mean + t * sem,
    })
}

/// Groups `values` by equal `omega` (bitwise equal, as read from one sweep) and summarizes each
/// group, in increasing `omega`. Every group needs at least 2 values.
pub fn summarize_by_omega(omega: &[f64], values: &[f64]) -> Result<Vec<(f64, Summary)>, AnalysisError> {
    check_len("omega vs values", omega.len(), values.len())?;
    check_finite("omega", omega)?;
    let mut idx: Vec<usize> = (0..omega.len()).collect();
    idx.sort_by(|&a, &b| omega[a].total_cmp(&omega[b]));
    let mut out = Vec::new();
    let mut start = 0;
    while start < idx.len() {
        let w = omega[idx[start]];
        let end = idx[start..].iter().position(|&i| omega[i] != w).map_or(idx.len(), |p| start + p);
        let group: Vec<f64> = idx[start..end].iter().map(|&i| values[i]).collect();
        out.push((w, summarize(&group)?));
        start = end;
    }
    Ok(out)
}

/// How the regression's parameter covariance is scaled.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
pub enum WeightScaling {
    /// The `sigma` are absolute standard deviations: covariance `(X^T W X)^-1`, normal quantile.
    Absolute,
    /// The `sigma` are relative weights: covariance scaled by `chi^2 / dof`, Student-t quantile
    /// with `n - 2` degrees of freedom (the choice when the error bars are only indicative).
    Residual,
}

/// Result of `y = intercept + slope x`.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct LinearFit {
    /// Intercept `a`.
    pub intercept: f64,
    /// Slope `b`.
    pub slope: f64,
    /// Standard error of `a`.
    pub intercept_err: f64,
    /// Standard error of `b`.
    pub slope_err: f64,
    /// Covariance of `a` and `b`.
    pub covariance: f64,
    /// 95% interval of `a`.
    pub intercept_ci95: (f64, f64),
    /// 95% interval of `b`.
    pub slope_ci95: (f64, f64),
    /// Weighted sum of squared residuals.
    pub chi2: f64,
    /// Degrees of freedom, `n - 2`.
    pub dof: usize,
    /// The scaling used.
    pub scaling: WeightScaling,
}

/// Weighted least squares of `y = a + b x` with weights `1 / sigma^2` (unit weights when
/// `sigma` is `None`, which requires [`WeightScaling::Residual`]).
pub fn weighted_linear_fit(x: &[f64], y: &[f64], sigma: Option<&[f64]>, scaling: WeightScaling) -> Result<LinearFit, AnalysisError> {
    check_len("x vs y", x.len(), y.len())?;
    check_finite("x", x)?;
    check_finite("y", y)?;
    let n = x.len();
    let w: Vec<f64> = match sigma {
        Some(s) => {
            check_len("x vs sigma", n, s.len())?;
            for (index, &v) in s.iter().enumerate() {
                if !(v.is_finite() && v > 0.0) {
                    return Err(AnalysisError::NonPositiveError {
                        what: "sigma",
                        index,
                        value: v,
                    });
                }
            }
            s.iter().map(|v| 1.0 / (v * v)).collect()
        }
        None => {
            if scaling == WeightScaling::Absolute {
                return Err(AnalysisError::InvalidParameter {
                    name: "sigma",
                    value: f64::NAN,
                    reason: "absolute scaling needs error bars",
                });
            }
            vec![1.0; n]
        }
    };
    let needed = if scaling == WeightScaling::Residual { 3 } else { 2 };
    if n < needed {
        return Err(AnalysisError::TooFewValues {
            what: "a linear fit",
            needed,
            got: n,
        });
    }
    let (sw, swx, swy) = (
        w.iter().sum::<f64>(),
        w.iter().zip(x).map(|(w, x)| w * x).sum::<f64>(),
        w.iter().zip(y).map(|(w, y)| w * y).sum::<f64>(),
    );
    let (xm, ym) = (swx / sw, swy / sw);
    // Centred sums avoid cancellation when x is far from 0.
    let sxx: f64 = w.iter().zip(x).map(|(w, x)| w * (x - xm).powi(2)).sum();
    let sxy: f64 = w.iter().zip(x).zip(y).map(|((w, x), y)| w * (x - xm) * (y - ym)).sum();
    if !(sxx > 0.0) {
        return Err(AnalysisError::Singular {
            what: "linear fit (all x equal)",
        });
    }
    let slope = sxy / sxx;
    let intercept = ym - slope * xm;
    let chi2: f64 = w.iter().zip(x).zip(y).map(|((w, x), y)| w * (y - intercept - slope * x).powi(2)).sum();
    let dof = n - 2;
    let (scale, q) = match scaling {
        WeightScaling::Absolute => (1.0, Z95),
        WeightScaling::Residual => (chi2 / dof as f64, t95(dof as f64)?),
    };
    let var_b = scale / sxx;
    let var_a = scale * (1.0 / sw + xm * xm / sxx);
    let cov = -scale * xm / sxx;
    let (ae, be) = (var_a.sqrt(), var_b.sqrt());
    Ok(LinearFit {
        intercept,
        slope,
        intercept_err: ae,
        slope_err: be,
        covariance: cov,
        intercept_ci95: (intercept - q * ae, intercept + q * ae),
        slope_ci95: (slope - q * be, slope + q * be),
        chi2,
        dof,
        scaling,
    })
}

// ---------------------------------------------------------------------------------------
// Per-point statistics over configurations and the linear trends of their means: what a
// sweep's summary holds for each model (computed once, read by the runner and the report).
//
// - The spread is the sample standard deviation (divisor `n - 1`): the paper's error bars
//   are the scatter between configurations, not the uncertainty of the mean.
// - The interval is the Student-t 95% interval of the mean, `mean ± t_{0.975, n-1} std /
//   sqrt(n)`: with 2 to 5 configurations the normal quantile would understate it by a
//   factor 1.3 to 6.5.
// - A trend `y = a + b omega` is fitted to the means, so each point is weighted by the
//   standard error of its mean, `sem = std / sqrt(n)` (a point of 8 configurations knows
//   its mean twice as well as one of 2, whatever the scatter).
// ---------------------------------------------------------------------------------------

/// Mean, spread and 95% interval of one fitted quantity (`kappa` or `gamma0`, dimensionless)
/// over the configurations of one point.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Stat {
    /// Configurations counted: completed members whose fit gave a finite value.
    pub count: usize,
    /// Mean over the configurations (NaN without values).
    pub mean: f64,
    /// Sample standard deviation, divisor `n - 1` (the paper's error bars); NaN with fewer than
    /// 2 values.
    pub std: f64,
    /// Half-width of the Student-t 95% interval of the mean, `t_{0.975, n-1} std / sqrt(n)`
    /// (NaN with fewer than 2 values).
    pub ci95: f64,
    /// Lower end of that interval, `mean - ci95`.
    pub ci95_lo: f64,
    /// Upper end, `mean + ci95`.
    pub ci95_hi: f64,
}

impl Stat {
    /// The statistics of the finite entries of `values` (non-finite ones are left out).
    pub fn of(values: &[f64]) -> Self {
        let finite: Vec<f64> = values.iter().copied().filter(|v| v.is_finite()).collect();
        let nan = Self {
            count: finite.len(),
            mean: f64::NAN,
            std: f64::NAN,
            ci95: f64::NAN,
            ci95_lo: f64::NAN,
            ci95_hi: f64::NAN,
        };
        match finite.len() {
            0 => nan,
            1 => Self { mean: finite[0], ..nan },
            _ => match summarize(&finite) {
                Ok(s) => {
                    let half = s.t_quantile * s.sem;
                    Self {
                        count: s.n,
                        mean: s.mean,
                        std: s.std,
                        ci95: half,
                        ci95_lo: s.mean - half,
                        ci95_hi: s.mean + half,
                    }
                }
                Err(_) => nan,
            },
        }
    }

    /// The statistics of `count` values of mean `mean` and sample standard deviation `std`
    /// (the 95% interval from them; NaN with fewer than 2).
    pub fn from_moments(count: usize, mean: f64, std: f64) -> Self {
        let half = if count >= 2 {
            t95((count - 1) as f64).map_or(f64::NAN, |t| t * std / (count as f64).sqrt())
        } else {
            f64::NAN
        };
        Self {
            count,
            mean,
            std,
            ci95: half,
            ci95_lo: mean - half,
            ci95_hi: mean + half,
        }
    }

    /// Standard error of the mean, `std / sqrt(count)` (NaN with fewer than 2 values).
    pub fn sem(&self) -> f64 {
        self.std / (self.count as f64).sqrt()
    }

    /// `(mean - reference) / sem`: how many standard errors the mean lies from `reference`
    /// (NaN with fewer than 2 values).
    pub fn significance(&self, reference: f64) -> f64 {
        (self.mean - reference) / self.sem()
    }
}

impl FromIterator<f64> for Stat {
    /// [`Stat::of`] the values.
    fn from_iter<I: IntoIterator<Item = f64>>(values: I) -> Self {
        Self::of(&values.into_iter().collect::<Vec<_>>())
    }
}

/// A weighted linear trend `y = intercept + slope omega` of the per-point means over one
/// series of points.
///
/// Weights `1 / sigma_i^2` with `sigma_i = max(std_i, s_med) / sqrt(n_i)`: the standard error
/// of the mean, its `std` floored at `s_med`, the median over the series of the sample
/// standard deviations that are not degenerate (positive and above [`DEGENERATE`] times the
/// largest: the fits of a point that all stopped at one bound, `kappa = 0`, agree to
/// round-off, and such points must not set the floor). With 2 to 5 configurations a sample
/// std is itself uncertain by 35 to 70%, so a point whose configurations agree by accident (or
/// whose fits all stopped at one bound) must not pull the line; a point of one configuration
/// (no std) gets the typical single-configuration scatter `s_med`. When no point has a positive std the fit is
/// unweighted. Either way the errors are scaled by `chi2 / dof` (the weights are relative:
/// the floor makes them indicative, not absolute), so 3 points are needed.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Trend {
    /// Intercept `a`, the quantity at `omega = 0` (NaN when no fit was possible).
    pub intercept: f64,
    /// Standard error of the intercept.
    pub intercept_err: f64,
    /// Slope `b` [per unit omega].
    pub slope: f64,
    /// Standard error of the slope [per unit omega].
    pub slope_err: f64,
    /// Covariance of intercept and slope [per unit omega].
    pub covariance: f64,
    /// Weighted sum of squared residuals (before scaling).
    pub chi2: f64,
    /// Degrees of freedom, points minus 2.
    pub dof: usize,
    /// Points used (those with a finite mean).
    pub points: usize,
    /// Whether the points were weighted as above (false: unweighted).
    pub weighted: bool,
    /// Why no fit was possible (empty when it was).
    pub note: String,
}

impl Trend {
    /// Whether there is a fit (a fit needs 3 points with distinct `omega`).
    pub fn is_fitted(&self) -> bool {
        self.note.is_empty()
    }
}

/// A sample std below this fraction of a series' largest is degenerate (see [`Trend`]).
pub const DEGENERATE: f64 = 1e-3;

/// The median of `v` (mean of the two middle values for an even count); `None` when empty.
fn median(mut v: Vec<f64>) -> Option<f64> {
    v.sort_by(f64::total_cmp);
    let n = v.len();
    match n {
        0 => None,
        _ if n % 2 == 1 => Some(v[n / 2]),
        _ => Some(0.5 * (v[n / 2 - 1] + v[n / 2])),
    }
}

impl Trend {
    /// The trend of the means of `points` (`omega`, statistics); see [`Trend`] for the weights.
    pub fn fit(points: &[(f64, Stat)]) -> Trend {
        let used: Vec<&(f64, Stat)> = points.iter().filter(|(w, s)| w.is_finite() && s.mean.is_finite()).collect();
        let x: Vec<f64> = used.iter().map(|(w, _)| *w).collect();
        let y: Vec<f64> = used.iter().map(|(_, s)| s.mean).collect();
        let spreads: Vec<f64> = used.iter().map(|(_, s)| s.std).filter(|s| s.is_finite() && *s > 0.0).collect();
        let top = spreads.iter().copied().fold(0.0, f64::max);
        let floor = median(spreads.into_iter().filter(|&s| s > DEGENERATE * top).collect());
        let sigma: Option<Vec<f64>> = floor.map(|f| {
            used.iter()
                .map(|(_, s)| f64::max(if s.std.is_finite() { s.std } else { 0.0 }, f) / (s.count as f64).sqrt())
                .collect()
        });
        let fit = weighted_linear_fit(&x, &y, sigma.as_deref(), WeightScaling::Residual);
        let weighted = sigma.is_some();
        match fit {
            Ok(f) => Trend {
                intercept: f.intercept,
                intercept_err: f.intercept_err,
                slope: f.slope,
                slope_err: f.slope_err,
                covariance: f.covariance,
                chi2: f.chi2,
                dof: f.dof,
                points: used.len(),
                weighted,
                note: String::new(),
            },
            Err(e) => Trend {
                intercept: f64::NAN,
                intercept_err: f64::NAN,
                slope: f64::NAN,
                slope_err: f64::NAN,
                covariance: f64::NAN,
                chi2: f64::NAN,
                dof: 0,
                points: used.len(),
                weighted,
                note: e.to_string(),
            },
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn summary_matches_hand_computation() {
        let s = summarize(&[1.0, 2.0, 3.0, 4.0]).unwrap();
        assert!((s.mean - 2.5).abs() < 1e-15);
        assert!((s.std - (5.0f64 / 3.0).sqrt()).abs() < 1e-15);
        // t_{0.975, 3} = 3.182446305284263 (scipy.stats.t.ppf).
        assert!((s.t_quantile - 3.182_446_305_284_263).abs() < 1e-9);
        assert!(summarize(&[1.0]).is_err());
        assert!(summarize(&[1.0, f64::NAN]).is_err());
    }

    #[test]
    fn regression_recovers_a_line_and_matches_textbook_errors() {
        let x = [1.0, 2.0, 3.0, 4.0, 5.0];
        let y = [2.1, 3.9, 6.2, 7.8, 10.1];
        let f = weighted_linear_fit(&x, &y, None, WeightScaling::Residual).unwrap();
        // numpy.polyfit(x, y, 1, cov=True) gives slope 1.99, intercept 0.05, slope_err 0.0556776...
        assert!((f.slope - 1.99).abs() < 1e-12);
        assert!((f.intercept - 0.05).abs() < 1e-12);
        let s2 = f.chi2 / 3.0;
        assert!((f.slope_err - (s2 / 10.0).sqrt()).abs() < 1e-14);
        assert!(f.slope_ci95.0 < 1.99 && f.slope_ci95.1 > 1.99);
        let by = summarize_by_omega(&[2.0, 1.0, 2.0, 1.0], &[5.0, 1.0, 7.0, 3.0]).unwrap();
        assert_eq!(by.len(), 2);
        assert_eq!(by[0].0, 1.0);
        assert!((by[1].1.mean - 6.0).abs() < 1e-15);
    }
}
