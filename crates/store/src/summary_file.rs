//! `summary.h5`: per omega point the statistics of `kappa` and `gamma0` over configurations,
//! and the trends (what [`crate::summary::summarize_points`] computes).

use std::collections::BTreeMap;
use std::path::Path;

use kappa_analysis::{Stat, Trend};

use crate::h5::{H5Error, H5Group, UNITS_SUFFIX};
use crate::layout::{LayoutError, Provenance, create, open, read_provenance, write_provenance};
use crate::paths::KIND_SUMMARY;
use crate::units::{self, Quantity};
use kappa_protocol::records::TaskResult;

use crate::summary::{AggregateTask, ModelStats, PointSummary, Summary, TrendSeries, summarize_points};

fn write_axes(g: &H5Group, axes: &BTreeMap<String, f64>) -> Result<(), LayoutError> {
    let a = g.create_group("axes")?;
    for (k, v) in axes {
        // A further axis is a sweep-file key; its unit is the table's (every numeric key
        // of the sweep file is there).
        match units::lookup(k) {
            Some(q) => a.set_f64_in(k, *v, q)?,
            None => a.set_f64(k, *v)?,
        }
    }
    Ok(())
}

fn read_axes(g: &H5Group) -> Result<BTreeMap<String, f64>, LayoutError> {
    let a = g.group("axes")?;
    let names = a.attr_names()?;
    names
        .iter()
        .filter(|k| !k.ends_with(UNITS_SUFFIX))
        .map(|k| Ok((k.clone(), a.get_f64(k)?)))
        .collect()
}

/// The units of a statistic's mean, std, ci95 and count, and of its trend's intercept,
/// slope, their errors and covariance: those of `kappa` or `gamma0`.
struct StatUnits {
    mean: Quantity,
    std: Quantity,
    ci95: Quantity,
    count: Quantity,
    intercept: Quantity,
    slope: Quantity,
    intercept_err: Quantity,
    slope_err: Quantity,
    covariance: Quantity,
}

const KAPPA_UNITS: StatUnits = StatUnits {
    mean: units::KAPPA_MEAN,
    std: units::KAPPA_STD,
    ci95: units::KAPPA_CI95,
    count: units::KAPPA_COUNT,
    intercept: units::KAPPA_INTERCEPT,
    slope: units::KAPPA_SLOPE,
    intercept_err: units::KAPPA_INTERCEPT_ERR,
    slope_err: units::KAPPA_SLOPE_ERR,
    covariance: units::KAPPA_COVARIANCE,
};

const GAMMA0_UNITS: StatUnits = StatUnits {
    mean: units::GAMMA0_MEAN,
    std: units::GAMMA0_STD,
    ci95: units::GAMMA0_CI95,
    count: units::GAMMA0_COUNT,
    intercept: units::GAMMA0_INTERCEPT,
    slope: units::GAMMA0_SLOPE,
    intercept_err: units::GAMMA0_INTERCEPT_ERR,
    slope_err: units::GAMMA0_SLOPE_ERR,
    covariance: units::GAMMA0_COVARIANCE,
};

fn stat_units(prefix: &str) -> &'static StatUnits {
    if prefix == "kappa" { &KAPPA_UNITS } else { &GAMMA0_UNITS }
}

fn write_stat(g: &H5Group, prefix: &str, s: &Stat) -> Result<(), H5Error> {
    let u = stat_units(prefix);
    g.set_f64_in(&format!("{prefix}_mean"), s.mean, &u.mean)?;
    g.set_f64_in(&format!("{prefix}_std"), s.std, &u.std)?;
    g.set_f64_in(&format!("{prefix}_ci95"), s.ci95, &u.ci95)?;
    g.set_u64_in(&format!("{prefix}_count"), s.count as u64, &u.count)
}

fn read_stat(g: &H5Group, prefix: &str) -> Result<Stat, H5Error> {
    let mean = g.get_f64(&format!("{prefix}_mean"))?;
    let ci95 = g.get_f64(&format!("{prefix}_ci95"))?;
    Ok(Stat {
        count: g.get_u64(&format!("{prefix}_count"))? as usize,
        mean,
        std: g.get_f64(&format!("{prefix}_std"))?,
        ci95,
        // The interval is symmetric: its ends are what [`Stat::of`] computed, to the bit.
        ci95_lo: mean - ci95,
        ci95_hi: mean + ci95,
    })
}

fn write_trend(g: &H5Group, t: &Trend, u: &StatUnits) -> Result<(), H5Error> {
    g.set_f64_in("intercept", t.intercept, &u.intercept)?;
    g.set_f64_in("slope", t.slope, &u.slope)?;
    g.set_f64_in("intercept_err", t.intercept_err, &u.intercept_err)?;
    g.set_f64_in("slope_err", t.slope_err, &u.slope_err)?;
    g.set_f64_in("covariance", t.covariance, &u.covariance)?;
    g.set_f64_in("chi2", t.chi2, &units::CHI2)?;
    g.set_u64_in("dof", t.dof as u64, &units::DOF)?;
    g.set_u64_in("points", t.points as u64, &units::POINTS)?;
    g.set_bool("weighted", t.weighted)?;
    g.set_str("note", &t.note)
}

fn read_trend(g: &H5Group) -> Result<Trend, H5Error> {
    Ok(Trend {
        intercept: g.get_f64("intercept")?,
        slope: g.get_f64("slope")?,
        intercept_err: g.get_f64("intercept_err")?,
        slope_err: g.get_f64("slope_err")?,
        covariance: g.get_f64("covariance")?,
        chi2: g.get_f64("chi2")?,
        dof: g.get_u64("dof")? as usize,
        points: g.get_u64("points")? as usize,
        weighted: g.get_bool("weighted")?,
        note: g.get_str("note")?,
    })
}

/// Summarizes ([`summarize_points`]: the statistics the report and `kappa export csv` show)
/// and writes `summary.h5` to `path` (normally [`crate::paths::summary_path`]) atomically; returns what it
/// wrote.
///
/// Layout of `summary.h5`:
///
/// Units, dimension scales and lists as in [`crate::result_file::write_stored_result`]
/// (docs/store.md); `/table/<model>` has `omega` as its dimension scale. Lists are string
/// arrays (JSON text in summaries written before; [`read_summary`] reads both).
///
/// Root attributes: `kappa_format` u64, `kind` = `"summary"`, the provenance attributes of
/// [`crate::result_file::write_stored_result`], `aggregate_ids` (string list: the aggregates
/// in order), `models` (string list of model names, in name order), `axes` (string list of
/// the further axis paths, empty for a plain omega sweep).
///
/// `/aggregates/<aggregate_id>` group per omega point, attributes: `omega` f64
/// (dimensionless), `members`, `completed`, `failed` (string lists of task ids: all members
/// in seed order, those completed, those failed), `flags_json` string (JSON object:
/// completed members flagged, by flag kind); subgroup `axes` with one f64 attribute per
/// further axis path; subgroup `<model>` per model of the point's completed fits, attributes
/// `kappa_mean`, `kappa_std` (sample standard deviation), `kappa_ci95` (half-width of the
/// Student-t 95% interval of the mean), `kappa_count` u64 (finite fits of completed tasks
/// used), the same four for `gamma0`, `chi2_dof` f64 (mean of the fits' `chi^2 / dof`) and
/// `unconverged` u64 (fits that did not converge). NaN where there are too few values.
///
/// `/table/<model>` group: the same statistics as columns, one row per aggregate in the
/// order of `aggregate_ids`: datasets `omega`, `kappa_mean`, `kappa_std`, `kappa_ci95`,
/// `kappa_count` u64, `gamma0_mean`, `gamma0_std`, `gamma0_ci95`, `gamma0_count` u64.
///
/// `/trends/<i>` group per series `0`, `1`, ... (aggregates with equal further-axis values,
/// in order of first appearance; one series for a plain omega sweep): subgroup `axes` (one
/// f64 attribute per axis path), and `/trends/<i>/<model>/kappa`,
/// `/trends/<i>/<model>/gamma0` groups with the linear fit `y = intercept + slope omega` of
/// the means ([`Trend`]): attributes `intercept`, `slope`, `intercept_err`, `slope_err`
/// (standard errors, scaled by `chi2 / dof`), `covariance`, `chi2`, `dof` u64, `points` u64,
/// `weighted` bool (weights `1 / sem^2`, each std floored at the series' median std), `note`
/// string (why there is no fit, e.g. fewer than 3 points; empty otherwise).
pub fn write_summary(path: impl AsRef<Path>, aggregates: &[(AggregateTask, Vec<TaskResult>)], provenance: &Provenance) -> Result<Summary, LayoutError> {
    let points: Vec<(&AggregateTask, Vec<&TaskResult>)> = aggregates.iter().map(|(a, rs)| (a, rs.iter().collect())).collect();
    let summary = summarize_points(&points);
    write_summary_record(path.as_ref(), &summary, provenance)?;
    Ok(summary)
}

fn write_summary_record(path: &Path, s: &Summary, provenance: &Provenance) -> Result<(), LayoutError> {
    let (w, root) = create(path, KIND_SUMMARY)?;
    write_provenance(&root, provenance)?;
    let ids: Vec<&str> = s.points.iter().map(|a| a.id.as_str()).collect();
    root.set_strs("aggregate_ids", &ids)?;
    let mut models: Vec<&str> = s
        .points
        .iter()
        .flat_map(|p| p.models.keys().map(String::as_str))
        .chain(s.trends.iter().map(|t| t.model.as_str()))
        .collect();
    models.sort_unstable();
    models.dedup();
    let mut axis_names: Vec<&str> = Vec::new();
    for a in &s.points {
        for k in a.axes.keys() {
            if !axis_names.contains(&k.as_str()) {
                axis_names.push(k);
            }
        }
    }
    root.set_strs("models", &models)?;
    root.set_strs("axes", &axis_names)?;

    let ag = root.create_group("aggregates")?;
    for a in &s.points {
        let g = ag.create_group(&a.id)?;
        g.set_f64_in("omega", a.omega, &units::OMEGA)?;
        g.set_strs("members", &a.member_ids)?;
        g.set_strs("completed", &a.done_ids)?;
        g.set_strs("failed", &a.failed_ids)?;
        g.set_json("flags_json", &a.flags)?;
        write_axes(&g, &a.axes)?;
        for (model, m) in &a.models {
            let mg = g.create_group(model)?;
            write_stat(&mg, "kappa", &m.kappa)?;
            write_stat(&mg, "gamma0", &m.gamma0)?;
            mg.set_f64_in("chi2_dof", m.chi2_dof, &units::CHI2_DOF)?;
            mg.set_u64_in("unconverged", m.unconverged as u64, &units::UNCONVERGED)?;
        }
    }

    let table = root.create_group("table")?;
    for model in &models {
        let g = table.create_group(model)?;
        let none = Stat::of(&[]);
        let rows: Vec<(f64, Stat, Stat)> = s
            .points
            .iter()
            .map(|a| {
                let m = a.models.get(*model);
                (a.omega, m.map_or(none, |m| m.kappa), m.map_or(none, |m| m.gamma0))
            })
            .collect();
        g.write_f64s_in("omega", &rows.iter().map(|r| r.0).collect::<Vec<_>>(), &units::OMEGA)?;
        for (prefix, pick) in [("kappa", (|r: &(f64, Stat, Stat)| r.1) as fn(&(f64, Stat, Stat)) -> Stat), ("gamma0", |r| r.2)] {
            let u = stat_units(prefix);
            g.write_f64s_in(&format!("{prefix}_mean"), &rows.iter().map(|r| pick(r).mean).collect::<Vec<_>>(), &u.mean)?;
            g.write_f64s_in(&format!("{prefix}_std"), &rows.iter().map(|r| pick(r).std).collect::<Vec<_>>(), &u.std)?;
            g.write_f64s_in(&format!("{prefix}_ci95"), &rows.iter().map(|r| pick(r).ci95).collect::<Vec<_>>(), &u.ci95)?;
            g.write_u64s_in(
                &format!("{prefix}_count"),
                &rows.iter().map(|r| pick(r).count as u64).collect::<Vec<_>>(),
                &u.count,
            )?;
        }
        // One row per point: `omega` is the table's dimension (repeated when further axes vary).
        g.make_scale("omega")?;
        g.attach_scale_to_all("omega", &[])?;
    }

    let tg = root.create_group("trends")?;
    let mut series: Vec<&BTreeMap<String, f64>> = Vec::new();
    for t in &s.trends {
        if !series.contains(&&t.axes) {
            series.push(&t.axes);
        }
    }
    for (i, axes) in series.iter().enumerate() {
        let g = tg.create_group(&i.to_string())?;
        write_axes(&g, axes)?;
        for t in s.trends.iter().filter(|t| &&t.axes == axes) {
            let mg = g.create_group(&t.model)?;
            write_trend(&mg.create_group("kappa")?, &t.kappa, &KAPPA_UNITS)?;
            write_trend(&mg.create_group("gamma0")?, &t.gamma0, &GAMMA0_UNITS)?;
        }
    }
    w.commit()?;
    Ok(())
}

/// Reads a `summary.h5` written by [`write_summary`].
pub fn read_summary(path: impl AsRef<Path>) -> Result<(Summary, Provenance), LayoutError> {
    let path = path.as_ref();
    let (_r, root) = open(path, KIND_SUMMARY)?;
    // Lists are string arrays; summaries written before held them as JSON (both read).
    let ids = root.get_strs("aggregate_ids")?;
    let models = root.get_strs("models")?;
    let ag = root.group("aggregates")?;
    let mut points = Vec::new();
    for id in ids {
        let g = ag.group(&id)?;
        let mut ms = BTreeMap::new();
        for model in &models {
            if g.has(model) {
                let mg = g.group(model)?;
                let stats = ModelStats {
                    kappa: read_stat(&mg, "kappa")?,
                    gamma0: read_stat(&mg, "gamma0")?,
                    // Summaries written before these existed read as unknown.
                    chi2_dof: if mg.has_attr("chi2_dof") { mg.get_f64("chi2_dof")? } else { f64::NAN },
                    unconverged: if mg.has_attr("unconverged") { mg.get_u64("unconverged")? as usize } else { 0 },
                };
                ms.insert(model.clone(), stats);
            }
        }
        let member_ids = g.get_strs("members")?;
        let done_ids = g.get_strs("completed")?;
        let failed_ids = g.get_strs("failed")?;
        points.push(PointSummary {
            omega: g.get_f64("omega")?,
            axes: read_axes(&g)?,
            members: member_ids.len(),
            done: done_ids.len(),
            failed: failed_ids.len(),
            member_ids,
            done_ids,
            failed_ids,
            flags: if g.has_attr("flags_json") {
                g.get_json("flags_json")?
            } else {
                BTreeMap::new()
            },
            models: ms,
            id,
        });
    }
    let tg = root.group("trends")?;
    let mut names = tg.member_names()?;
    // Series are numbered; HDF5 lists names in string order ("10" before "2").
    names.sort_by_key(|n| n.parse::<u64>().unwrap_or(u64::MAX));
    let mut trends = Vec::new();
    for name in names {
        let g = tg.group(&name)?;
        let axes = read_axes(&g)?;
        for model in &models {
            if g.has(model) {
                let mg = g.group(model)?;
                trends.push(TrendSeries {
                    axes: axes.clone(),
                    model: model.clone(),
                    kappa: read_trend(&mg.group("kappa")?)?,
                    gamma0: read_trend(&mg.group("gamma0")?)?,
                });
            }
        }
    }
    Ok((Summary { points, trends }, read_provenance(&root)?))
}
