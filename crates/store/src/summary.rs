//! A sweep's summary: per point (an `omega` and the further axis values) the statistics of
//! every model's `kappa` and `gamma0` over the completed configurations, and the linear
//! trends `kappa(omega)`, `gamma0(omega)`: the one computation behind the report,
//! `kappa export csv` and `summary.h5` ([`crate::summary_file::write_summary`] writes what
//! [`summarize_points`] returns). The statistics themselves are [`kappa_analysis::Stat`] and
//! [`kappa_analysis::Trend`].
//!
//! Conventions:
//! - A quantity's statistics at a point are over the completed members whose fit gave a
//!   finite value of it (`kappa` and `gamma0` are counted separately, so a fit that lost one
//!   still informs the other); failed members and missing results are left out.
//! - Each series of points sharing every further-axis value has one trend per model.

use std::collections::{BTreeMap, BTreeSet};

use kappa_analysis::{Stat, Trend};
use kappa_protocol::{Flag, Outcome, TaskResult};
use serde::{Deserialize, Serialize};

/// The ensemble of one point over its seeds: what the summary groups results by.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct AggregateTask {
    /// Content id (the point's parameters without seed, plus its members).
    pub id: String,
    /// Dimensionless frequency.
    pub omega: f64,
    /// Further axis values.
    pub axes: BTreeMap<String, f64>,
    /// Ids of its protocol tasks, in seed order.
    pub members: Vec<String>,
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
                kappa: Trend::fit(&pick(|m| m.kappa)),
                gamma0: Trend::fit(&pick(|m| m.gamma0)),
            });
        }
    }
    Summary { points: out, trends }
}
