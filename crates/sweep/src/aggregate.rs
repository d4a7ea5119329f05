//! Ensemble statistics per point (mean, sample std, Student-t interval over configurations)
//! and the linear trends `kappa(omega)`, `gamma0(omega)`.

use std::collections::BTreeMap;

use kappa_analysis::{WeightScaling, summarize, weighted_linear_fit};
use kappa_protocol::{Flag, Outcome};
use serde::{Deserialize, Serialize};

use crate::expand::TaskGraph;
use crate::run::StoredResult;

/// Mean, spread and interval of one quantity over configurations.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Stat {
    /// Configurations counted.
    pub count: usize,
    /// Mean.
    pub mean: f64,
    /// Sample standard deviation (the paper's error bars); NaN for one value.
    pub std: f64,
    /// Lower end of the 95% Student-t interval of the mean.
    pub ci95_lo: f64,
    /// Upper end.
    pub ci95_hi: f64,
}

impl Stat {
    fn of(values: &[f64]) -> Self {
        match summarize(values) {
            Ok(s) => Self {
                count: s.n,
                mean: s.mean,
                std: s.std,
                ci95_lo: s.ci95_lo,
                ci95_hi: s.ci95_hi,
            },
            Err(_) => {
                let mean = if values.len() == 1 { values[0] } else { f64::NAN };
                Self {
                    count: values.len(),
                    mean,
                    std: f64::NAN,
                    ci95_lo: f64::NAN,
                    ci95_hi: f64::NAN,
                }
            }
        }
    }
}

/// One model's figures at one point.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ModelStats {
    /// `kappa` over configurations.
    pub kappa: Stat,
    /// `gamma0` over configurations.
    pub gamma0: Stat,
    /// Mean `chi^2 / dof` of the fits.
    pub chi2_dof: f64,
    /// Fits that did not converge cleanly (still counted; flagged).
    pub unconverged: usize,
}

/// One point of the sweep (an `omega` and the further axis values) over its seeds.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PointSummary {
    /// Aggregate id.
    pub id: String,
    /// Dimensionless frequency.
    pub omega: f64,
    /// Further axis values.
    pub axes: BTreeMap<String, f64>,
    /// Member tasks.
    pub members: usize,
    /// Members finished.
    pub done: usize,
    /// Members failed.
    pub failed: usize,
    /// Members flagged, by flag kind (`NotStationary`, `ContactLost`, ...).
    pub flags: BTreeMap<String, usize>,
    /// Per model.
    pub models: BTreeMap<String, ModelStats>,
}

/// A linear trend `y = intercept + slope omega`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Trend {
    /// Intercept.
    pub intercept: f64,
    /// Its standard error.
    pub intercept_err: f64,
    /// Slope.
    pub slope: f64,
    /// Its standard error.
    pub slope_err: f64,
    /// Points used.
    pub points: usize,
}

/// The sweep's summary.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Summary {
    /// Points.
    pub points: Vec<PointSummary>,
    /// `kappa(omega)` per model (points with no further axes only).
    pub kappa_trend: BTreeMap<String, Trend>,
    /// `gamma0(omega)` per model.
    pub gamma0_trend: BTreeMap<String, Trend>,
}

fn flag_name(f: &Flag) -> String {
    let debug = format!("{f:?}");
    debug.split([' ', '{', '(']).next().unwrap_or("").to_owned()
}

fn trend(xs: &[f64], stats: &[&Stat]) -> Option<Trend> {
    let (mut x, mut y, mut w) = (Vec::new(), Vec::new(), Vec::new());
    for (xi, s) in xs.iter().zip(stats) {
        if s.mean.is_finite() {
            x.push(*xi);
            y.push(s.mean);
            w.push(s.std);
        }
    }
    // Errors floored at the median error (a point whose fits agree by accident must not pull
    // the line); unweighted when some point has no usable spread.
    let mut sorted: Vec<f64> = w.iter().copied().filter(|v| v.is_finite()).collect();
    sorted.sort_by(f64::total_cmp);
    let floor = sorted.get(sorted.len() / 2).copied().unwrap_or(0.0);
    let usable = floor > 0.0 && w.iter().all(|v| v.is_finite() && *v > 0.0);
    let w: Vec<f64> = if usable {
        w.iter().map(|v| v.max(floor)).collect()
    } else {
        vec![1.0; x.len()]
    };
    let fit = weighted_linear_fit(&x, &y, Some(&w), WeightScaling::Residual).ok()?;
    Some(Trend {
        intercept: fit.intercept,
        intercept_err: fit.intercept_err,
        slope: fit.slope,
        slope_err: fit.slope_err,
        points: x.len(),
    })
}

/// Summarizes the results present for `graph`.
pub fn summarize_sweep(graph: &TaskGraph, results: &BTreeMap<String, StoredResult>) -> Summary {
    let mut points = Vec::new();
    for agg in &graph.aggregates {
        let mut p = PointSummary {
            id: agg.id.clone(),
            omega: agg.omega,
            axes: agg.axes.clone(),
            members: agg.members.len(),
            done: 0,
            failed: 0,
            flags: BTreeMap::new(),
            models: BTreeMap::new(),
        };
        let mut per_model: BTreeMap<String, (Vec<f64>, Vec<f64>, Vec<f64>, usize)> = BTreeMap::new();
        for id in &agg.members {
            let Some(r) = results.get(id) else { continue };
            match r.result.outcome {
                Outcome::Failed(_) => {
                    p.failed += 1;
                    continue;
                }
                Outcome::Completed => p.done += 1,
            }
            let mut seen = std::collections::BTreeSet::new();
            for f in &r.result.flags {
                if seen.insert(flag_name(f)) {
                    *p.flags.entry(flag_name(f)).or_default() += 1;
                }
            }
            for fit in &r.result.fits {
                let e = per_model.entry(fit.model.clone()).or_default();
                if fit.kappa.is_finite() && fit.gamma0.is_finite() {
                    e.0.push(fit.kappa);
                    e.1.push(fit.gamma0);
                    e.2.push(fit.chi2_dof);
                }
                if !fit.converged {
                    e.3 += 1;
                }
            }
        }
        for (model, (k, g, c, unconverged)) in per_model {
            let chi2_dof = if c.is_empty() { f64::NAN } else { c.iter().sum::<f64>() / c.len() as f64 };
            p.models.insert(
                model,
                ModelStats {
                    kappa: Stat::of(&k),
                    gamma0: Stat::of(&g),
                    chi2_dof,
                    unconverged,
                },
            );
        }
        points.push(p);
    }
    let mut kappa_trend = BTreeMap::new();
    let mut gamma0_trend = BTreeMap::new();
    let plain: Vec<&PointSummary> = points.iter().filter(|p| p.axes.is_empty()).collect();
    let models: std::collections::BTreeSet<String> = plain.iter().flat_map(|p| p.models.keys().cloned()).collect();
    for m in models {
        let with: Vec<&&PointSummary> = plain.iter().filter(|p| p.models.contains_key(&m)).collect();
        let xs: Vec<f64> = with.iter().map(|p| p.omega).collect();
        let ks: Vec<&Stat> = with.iter().map(|p| &p.models[&m].kappa).collect();
        let gs: Vec<&Stat> = with.iter().map(|p| &p.models[&m].gamma0).collect();
        if let Some(t) = trend(&xs, &ks) {
            kappa_trend.insert(m.clone(), t);
        }
        if let Some(t) = trend(&xs, &gs) {
            gamma0_trend.insert(m.clone(), t);
        }
    }
    Summary {
        points,
        kappa_trend,
        gamma0_trend,
    }
}
