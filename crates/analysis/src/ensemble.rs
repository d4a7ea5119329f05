//! Statistics over configurations (SPEC §8): per `omega` the mean, the sample standard
//! deviation (the paper's error bars) and a Student-t 95% interval of the mean; weighted linear
//! regression `y = a + b omega` with intervals on slope and intercept.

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
