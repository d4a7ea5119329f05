//! Ensemble statistics per point (mean, sample std, Student-t interval over configurations)
//! and the linear trends `kappa(omega)`, `gamma0(omega)`: the one computation behind the
//! report, `kappa export csv` and `summary.h5` ([`crate::layout::write_summary`] writes what
//! [`summarize_points`] returns).
//!
//! Conventions:
//! - A quantity's statistics at a point are over the completed members whose fit gave a
//!   finite value of it (`kappa` and `gamma0` are counted separately, so a fit that lost one
//!   still informs the other); failed members and missing results are left out.
//! - The spread is the sample standard deviation (divisor `n - 1`): the paper's error bars
//!   are the scatter between configurations, not the uncertainty of the mean.
//! - The interval is the Student-t 95% interval of the mean, `mean ± t_{0.975, n-1} std / sqrt(n)`:
//!   with 2 to 5 configurations the normal quantile would understate it by a factor 1.3 to 6.5.
//! - A trend `y = a + b omega` is fitted to the means, so each point is weighted by the
//!   standard error of its mean, `sem = std / sqrt(n)` (a point of 8 configurations knows its
//!   mean twice as well as one of 2, whatever the scatter).

use std::collections::{BTreeMap, BTreeSet};

use kappa_analysis::{WeightScaling, weighted_linear_fit};
use kappa_protocol::{Flag, Outcome, TaskResult};
use serde::{Deserialize, Serialize};

use crate::expand::{AggregateTask, TaskGraph};
use crate::run::StoredResult;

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
            _ => match kappa_analysis::summarize(&finite) {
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

    /// Standard error of the mean, `std / sqrt(count)` (NaN with fewer than 2 values).
    pub fn sem(&self) -> f64 {
        self.std / (self.count as f64).sqrt()
    }
}

/// One theory model's figures at one point.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ModelStats {
    /// Screening parameter `kappa` over configurations.
    pub kappa: Stat,
    /// Dissipation prefactor `gamma0` over configurations.
    pub gamma0: Stat,
    /// Mean `chi^2 / dof` of the completed members' fits with a finite one (NaN without).
    pub chi2_dof: f64,
    /// Completed members whose fit did not converge cleanly (still counted; flagged).
    pub unconverged: usize,
}

/// One point of the sweep (an `omega` and the further axis values) over its seeds.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PointSummary {
    /// Aggregate id.
    pub id: String,
    /// Dimensionless frequency `omega = Omega t_c`.
    pub omega: f64,
    /// Further axis values, by parameter path.
    pub axes: BTreeMap<String, f64>,
    /// Member tasks (`member_ids.len()`).
    pub members: usize,
    /// Members completed (`done_ids.len()`).
    pub done: usize,
    /// Members failed (`failed_ids.len()`).
    pub failed: usize,
    /// Ids of the member tasks, in seed order.
    pub member_ids: Vec<String>,
    /// Ids of the completed members (they contribute to the statistics), in seed order.
    pub done_ids: Vec<String>,
    /// Ids of the failed members, in seed order.
    pub failed_ids: Vec<String>,
    /// Completed members flagged, by flag kind (`NotStationary`, `ContactLost`, ...).
    pub flags: BTreeMap<String, usize>,
    /// Per model (`exact`, `closed`) that the completed members' fits have.
    pub models: BTreeMap<String, ModelStats>,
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

/// The trends of one model over one series: the points sharing every axis value but `omega`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TrendSeries {
    /// The series' values of the further axes (empty for the plain omega series, Fig. 5's).
    pub axes: BTreeMap<String, f64>,
    /// The model.
    pub model: String,
    /// `kappa(omega)`.
    pub kappa: Trend,
    /// `gamma0(omega)`.
    pub gamma0: Trend,
}

/// The sweep's summary.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Summary {
    /// One per point, in the sweep's order.
    pub points: Vec<PointSummary>,
    /// One per (series, model): series in order of first appearance among the points, models
    /// in name order; present, with a [`Trend::note`], where no fit was possible.
    pub trends: Vec<TrendSeries>,
}

impl Summary {
    /// The trends of `model` over the plain omega series (points without further axes, the
    /// series of the report's Fig. 5), if the sweep has such points.
    pub fn plain_trend(&self, model: &str) -> Option<&TrendSeries> {
        self.trends.iter().find(|t| t.axes.is_empty() && t.model == model)
    }
}

fn flag_name(f: &Flag) -> String {
    let debug = format!("{f:?}");
    debug.split([' ', '{', '(']).next().unwrap_or("").to_owned()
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

/// The trend of the means of `points` (`omega`, statistics); see [`Trend`] for the weights.
fn trend(points: &[(f64, Stat)]) -> Trend {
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

/// Summarizes each point from its members' results (results of tasks that are not members
/// are ignored; a member without a result counts as neither done nor failed), then fits the
/// trends of every series.
pub fn summarize_points(points: &[(&AggregateTask, Vec<&TaskResult>)]) -> Summary {
    let models: BTreeSet<&str> = points
        .iter()
        .flat_map(|(_, rs)| rs.iter().flat_map(|r| r.fits.iter().map(|f| f.model.as_str())))
        .collect();
    let mut out = Vec::new();
    for (agg, results) in points {
        // Member order, whatever the order of the results given.
        let of_member: Vec<&TaskResult> = agg.members.iter().filter_map(|m| results.iter().copied().find(|r| &r.task_id == m)).collect();
        let done: Vec<&TaskResult> = of_member.iter().copied().filter(|r| r.outcome == Outcome::Completed).collect();
        let failed_ids: Vec<String> = of_member
            .iter()
            .filter(|r| r.outcome != Outcome::Completed)
            .map(|r| r.task_id.clone())
            .collect();
        let mut flags: BTreeMap<String, usize> = BTreeMap::new();
        for r in &done {
            let kinds: BTreeSet<String> = r.flags.iter().map(flag_name).collect();
            for k in kinds {
                *flags.entry(k).or_default() += 1;
            }
        }
        // The models of this point's completed fits (a point with nothing done has none).
        let here: BTreeSet<&str> = done.iter().flat_map(|r| r.fits.iter().map(|f| f.model.as_str())).collect();
        let model_stats = here
            .into_iter()
            .map(|model| {
                let fits: Vec<_> = done.iter().flat_map(|r| r.fits.iter().filter(|f| f.model == model)).collect();
                let chi2: Vec<f64> = fits.iter().map(|f| f.chi2_dof).filter(|c| c.is_finite()).collect();
                let stats = ModelStats {
                    kappa: Stat::of(&fits.iter().map(|f| f.kappa).collect::<Vec<_>>()),
                    gamma0: Stat::of(&fits.iter().map(|f| f.gamma0).collect::<Vec<_>>()),
                    chi2_dof: if chi2.is_empty() {
                        f64::NAN
                    } else {
                        chi2.iter().sum::<f64>() / chi2.len() as f64
                    },
                    unconverged: fits.iter().filter(|f| !f.converged).count(),
                };
                (model.to_owned(), stats)
            })
            .collect();
        out.push(PointSummary {
            id: agg.id.clone(),
            omega: agg.omega,
            axes: agg.axes.clone(),
            members: agg.members.len(),
            done: done.len(),
            failed: failed_ids.len(),
            member_ids: agg.members.clone(),
            done_ids: done.iter().map(|r| r.task_id.clone()).collect(),
            failed_ids,
            flags,
            models: model_stats,
        });
    }
    let mut series: Vec<&BTreeMap<String, f64>> = Vec::new();
    for p in &out {
        if !series.contains(&&p.axes) {
            series.push(&p.axes);
        }
    }
    let mut trends = Vec::new();
    for axes in series {
        let members: Vec<&PointSummary> = out.iter().filter(|p| &p.axes == axes).collect();
        for &model in &models {
            let pick =
                |q: fn(&ModelStats) -> Stat| -> Vec<(f64, Stat)> { members.iter().filter_map(|p| p.models.get(model).map(|m| (p.omega, q(m)))).collect() };
            trends.push(TrendSeries {
                axes: axes.clone(),
                model: model.to_owned(),
                kappa: trend(&pick(|m| m.kappa)),
                gamma0: trend(&pick(|m| m.gamma0)),
            });
        }
    }
    Summary { points: out, trends }
}

/// Summarizes the results present for `graph` ([`summarize_points`] over its aggregates).
pub fn summarize_sweep(graph: &TaskGraph, results: &BTreeMap<String, StoredResult>) -> Summary {
    let points: Vec<(&AggregateTask, Vec<&TaskResult>)> = graph
        .aggregates
        .iter()
        .map(|agg| (agg, agg.members.iter().filter_map(|id| results.get(id)).map(|r| &r.result).collect()))
        .collect();
    summarize_points(&points)
}
