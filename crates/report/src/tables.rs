//! The report's tables: for reading (fixed digits, in report.md and index.html) and as CSV
//! (full precision, for further work).

use std::collections::BTreeMap;
use std::fmt::Write as _;

use {
    kappa_analysis::{ModelKind, Stat, Trend},
    kappa_store::TrendSeries,
};

use kappa_store::cost_file::{CostPhase, JobCost};

use crate::figure::{csv_field, num};
use crate::store::{StoreContents, TaskState};
use crate::theory::Deviation;

/// A table for reading.
#[derive(Debug, Clone, PartialEq)]
pub struct Table {
    /// Column headings.
    pub header: Vec<String>,
    /// Rows of cells.
    pub rows: Vec<Vec<String>>,
}

impl Table {
    pub(crate) fn new(header: &[&str]) -> Self {
        Self {
            header: header.iter().map(|s| (*s).to_owned()).collect(),
            rows: Vec::new(),
        }
    }

    /// As a Markdown table.
    pub fn markdown(&self) -> String {
        let esc = |s: &str| s.replace('|', "\\|");
        let mut out = format!("| {} |\n", self.header.iter().map(|h| esc(h)).collect::<Vec<_>>().join(" | "));
        out.push_str(&format!("|{}\n", "---|".repeat(self.header.len())));
        for r in &self.rows {
            out.push_str(&format!("| {} |\n", r.iter().map(|c| esc(c)).collect::<Vec<_>>().join(" | ")));
        }
        out
    }

    /// As an HTML table.
    pub fn html(&self) -> String {
        let mut out = String::from("<div class=\"table-wrap\"><table><thead><tr>");
        for h in &self.header {
            let _ = write!(out, "<th>{}</th>", html_escape(h));
        }
        out.push_str("</tr></thead><tbody>");
        for r in &self.rows {
            out.push_str("<tr>");
            for c in r {
                let _ = write!(out, "<td>{}</td>", html_escape(c));
            }
            out.push_str("</tr>");
        }
        out.push_str("</tbody></table></div>");
        out
    }
}

/// Escapes text for HTML.
pub fn html_escape(s: &str) -> String {
    s.replace('&', "&amp;").replace('<', "&lt;").replace('>', "&gt;").replace('"', "&quot;")
}

/// `mean ± std` with three decimals; the mean alone when there is no spread; `–` for none.
pub fn pm(s: &Stat) -> String {
    match (s.mean.is_finite(), s.std.is_finite()) {
        (true, true) => format!("{} ± {}", fixed(s.mean, 3), fixed(s.std, 3)),
        (true, false) => fixed(s.mean, 3),
        _ => "–".into(),
    }
}

/// A number with `d` decimals, `–` when not finite; no sign on a value that rounds to zero.
pub fn fixed(v: f64, d: usize) -> String {
    if !v.is_finite() {
        return "–".into();
    }
    let s = format!("{v:.d$}");
    if s.starts_with('-') && s[1..].chars().all(|c| c == '0' || c == '.') {
        s[1..].to_owned()
    } else {
        s
    }
}

/// A point as the tables name it: `1.90`, or `1.90, protocol.amplitude = 0.02`.
pub fn point_label(omega: f64, axes: &BTreeMap<String, f64>) -> String {
    let mut w = format!("{omega:.2}");
    for (k, v) in axes {
        let _ = write!(w, ", {k} = {v}");
    }
    w
}

/// Point labels as a list in words: `1.90, 2.50 and 3.20` (`; ` between labels that hold
/// commas of their own).
pub fn join_labels(labels: &[String]) -> String {
    let sep = if labels.iter().any(|l| l.contains(',')) { "; " } else { ", " };
    match labels {
        [] => String::new(),
        [one] => one.clone(),
        [init @ .., last] => format!("{} and {last}", init.join(sep)),
    }
}

fn flags_text(flags: &BTreeMap<String, usize>) -> String {
    if flags.is_empty() {
        "none".into()
    } else {
        flags.iter().map(|(k, n)| format!("{k} {n}")).collect::<Vec<_>>().join(", ")
    }
}

fn mean_of(values: impl Iterator<Item = f64>) -> f64 {
    let v: Vec<f64> = values.filter(|v| v.is_finite()).collect();
    if v.is_empty() { f64::NAN } else { v.iter().sum::<f64>() / v.len() as f64 }
}

/// Per-point ratios (`|2 omega| / |omega|`, azimuthal / radial), averaged over done tasks.
fn ratios(store: &StoreContents, omega: f64, axes: &BTreeMap<String, f64>) -> (f64, f64) {
    let done: Vec<_> = store
        .done()
        .filter(|t| t.task.omega == omega && &t.task.axes == axes)
        .filter_map(|t| t.done())
        .collect();
    (
        mean_of(done.iter().map(|r| r.result.harmonic_ratio)),
        mean_of(done.iter().map(|r| r.result.azimuthal_ratio)),
    )
}

/// `3 of 3`, or `2 of 3 (1 failed)`, `1 of 3 (2 missing)`.
fn done_cell(done: usize, failed: usize, members: usize) -> String {
    let missing = members.saturating_sub(done + failed);
    let mut extra = Vec::new();
    if failed > 0 {
        extra.push(format!("{failed} failed"));
    }
    if missing > 0 {
        extra.push(format!("{missing} missing"));
    }
    if extra.is_empty() {
        format!("{done} of {members}")
    } else {
        format!("{done} of {members} ({})", extra.join(", "))
    }
}

/// Per frequency: configurations, `kappa` and `gamma0` per model, `chi^2/dof`, ratios, flags.
pub fn points_table(store: &StoreContents) -> Table {
    let mut header = vec!["ω".to_owned(), "done".to_owned()];
    for kind in ModelKind::FITTED {
        header.extend([format!("κ {kind}"), format!("γ₀ {kind}"), format!("χ²/dof {kind} (per-period errors)")]);
    }
    header.extend(["|2ω|/|ω|", "azim./rad.", "flags"].map(String::from));
    let mut t = Table { header, rows: Vec::new() };
    for p in &store.summary.points {
        let mut w = format!("{:.2}", p.omega);
        for (k, v) in &p.axes {
            let _ = write!(w, ", {k} = {v}");
        }
        let m = |model: &str, f: fn(&kappa_store::ModelStats) -> String| p.models.get(model).map(f).unwrap_or_else(|| "–".into());
        let (h, a) = ratios(store, p.omega, &p.axes);
        let mut row = vec![w, done_cell(p.done, p.failed, p.members)];
        for kind in ModelKind::FITTED {
            let model = kind.name();
            row.extend([m(model, |s| pm(&s.kappa)), m(model, |s| pm(&s.gamma0)), m(model, |s| fixed(s.chi2_dof, 2))]);
        }
        row.extend([fixed(h, 3), fixed(a, 3), flags_text(&p.flags)]);
        t.rows.push(row);
    }
    t
}

/// The fitted trends of `pick` (`kappa` or `gamma0`), the plain omega series first (by
/// model), then the series of further axis values in the sweep's order.
fn fitted_trends(store: &StoreContents, pick: fn(&TrendSeries) -> &Trend) -> Vec<(&TrendSeries, &Trend)> {
    let trends = &store.summary.trends;
    let (plain, other): (Vec<&TrendSeries>, Vec<&TrendSeries>) = trends.iter().partition(|t| t.axes.is_empty());
    plain.into_iter().chain(other).map(|s| (s, pick(s))).filter(|(_, t)| t.is_fitted()).collect()
}

/// A trend's model, with its series' further axis values when it has any
/// (`exact, system.phi = 0.86`).
fn series_label(s: &TrendSeries) -> String {
    let mut label = s.model.clone();
    for (k, v) in &s.axes {
        let _ = write!(label, ", {k} = {v}");
    }
    label
}

/// The linear trends per model (and per series of further axis values).
pub fn trends_table(store: &StoreContents) -> Table {
    let mut t = Table::new(&["quantity", "model", "intercept", "slope", "frequencies"]);
    for (q, trend) in [("κ", (|t: &TrendSeries| &t.kappa) as fn(&TrendSeries) -> &Trend), ("γ₀", |t| &t.gamma0)] {
        for (series, tr) in fitted_trends(store, trend) {
            t.rows.push(vec![
                q.into(),
                series_label(series),
                format!("{} ± {}", fixed(tr.intercept, 3), fixed(tr.intercept_err, 3)),
                format!("{} ± {}", fixed(tr.slope, 3), fixed(tr.slope_err, 3)),
                tr.points.to_string(),
            ]);
        }
    }
    t
}

/// Per task: seed, omega, state, fitted values, flags.
pub fn tasks_table(store: &StoreContents) -> Table {
    // Per task, chi^2/dof of the headline model only, to keep the table narrow (the points
    // table has every model's).
    let headline = ModelKind::FITTED[0];
    let mut header = vec!["seed".to_owned(), "ω".to_owned(), "state".to_owned()];
    for kind in ModelKind::FITTED {
        header.extend([format!("κ {kind}"), format!("γ₀ {kind}")]);
        if kind == headline {
            header.push(format!("χ²/dof {kind} (per-period errors)"));
        }
    }
    header.push("flags".to_owned());
    let mut t = Table { header, rows: Vec::new() };
    for e in &store.tasks {
        let state = match &e.state {
            TaskState::Done(_) => "done".to_owned(),
            TaskState::Failed(_) => "failed".to_owned(),
            TaskState::Missing { status, .. } => match status {
                Some(s) => format!("missing ({})", format!("{s:?}").to_lowercase()),
                None => "missing".into(),
            },
        };
        let fit = |model: &str, f: fn(&kappa_store::records::FitRecord) -> f64, d: usize| {
            e.done()
                .and_then(|r| r.result.fits.iter().find(|x| x.model == model))
                .map(|x| fixed(f(x), d))
                .unwrap_or_else(|| "–".into())
        };
        let flags = e.done().map(|r| {
            let mut names: Vec<String> = r
                .result
                .flags
                .iter()
                .map(|f| format!("{f:?}").split([' ', '{', '(']).next().unwrap_or("").to_owned())
                .collect();
            names.dedup();
            if names.is_empty() { "none".into() } else { names.join(", ") }
        });
        let mut w = format!("{:.2}", e.task.omega);
        for (k, v) in &e.task.axes {
            let _ = write!(w, ", {k} = {v}");
        }
        let mut row = vec![e.task.seed.to_string(), w, state];
        for kind in ModelKind::FITTED {
            let model = kind.name();
            row.extend([fit(model, |x| x.kappa, 3), fit(model, |x| x.gamma0, 3)]);
            if kind == headline {
                row.push(fit(model, |x| x.chi2_dof, 2));
            }
        }
        row.push(flags.unwrap_or_else(|| "–".into()));
        t.rows.push(row);
    }
    t
}

/// The closed form's deviation from the exact solution.
pub fn deviation_table(devs: &[Deviation]) -> Table {
    let mut t = Table::new(&["ω", "κ", "‖z_closed − z_exact‖₂ / ‖z_exact‖₂", "max |Δz| / max |z_exact|"]);
    for d in devs {
        t.rows.push(vec![
            format!("{}", d.omega),
            format!("{}", d.kappa),
            format!("{:.1}%", 100.0 * d.relative_l2),
            format!("{:.1}%", 100.0 * d.relative_max),
        ]);
    }
    t
}

/// What the run cost.
#[derive(Debug, Clone, PartialEq)]
pub struct Cost {
    /// Disk-steps of the finished tasks (drive steps and minimizations' force evaluations
    /// times disks): the work their stored costs count where they have one (a shared
    /// inflation once), else their results' count.
    pub particle_steps: u64,
    /// Sum of the finished tasks' wall times \[s\].
    pub task_seconds: f64,
    /// From the first task's start to the last task's end \[s\].
    pub span_seconds: f64,
    /// Finished tasks counted.
    pub tasks: usize,
    /// The stored costs of the finished tasks that have one (`/cost`), summed per phase.
    pub task_cost: JobCost,
    /// Finished tasks with a stored cost (those stored before costs were kept have none).
    pub tasks_with_cost: usize,
    /// The stored costs of the prepared packings that have one, summed per phase.
    pub packing_cost: JobCost,
    /// Prepared packings with a stored cost.
    pub packings_with_cost: usize,
    /// Prepared packings counted.
    pub packings: usize,
}

/// The cost of the finished (done or failed) tasks, and of the prepared packings (their
/// stored costs, `None` for one stored before costs were kept).
pub fn cost(store: &StoreContents, packing_costs: &[Option<JobCost>]) -> Cost {
    let results: Vec<_> = store.tasks.iter().filter_map(|t| t.result()).collect();
    let start = results.iter().map(|r| r.provenance.started_unix).fold(f64::INFINITY, f64::min);
    let end = results.iter().map(|r| r.provenance.finished_unix).fold(f64::NEG_INFINITY, f64::max);
    let sum = |costs: &mut dyn Iterator<Item = &JobCost>| {
        let mut total = JobCost::default();
        let mut n = 0;
        for c in costs {
            total.add(c);
            n += 1;
        }
        (total, n)
    };
    let (task_cost, tasks_with_cost) = sum(&mut results.iter().filter_map(|r| r.cost.as_ref()));
    let (packing_cost, packings_with_cost) = sum(&mut packing_costs.iter().flatten());
    Cost {
        particle_steps: results.iter().map(|r| r.cost.as_ref().map_or(r.result.particle_steps, JobCost::work)).sum(),
        task_seconds: results.iter().map(|r| r.provenance.wall_seconds).sum(),
        span_seconds: if end >= start { end - start } else { f64::NAN },
        tasks: results.len(),
        task_cost,
        tasks_with_cost,
        packing_cost,
        packings_with_cost,
        packings: packing_costs.len(),
    }
}

/// The cost table's row label of a phase (one of [`VOLATILE_ROWS`]).
fn phase_row(phase: CostPhase) -> &'static str {
    VOLATILE_ROWS[6 + CostPhase::ALL.iter().position(|p| *p == phase).expect("every phase is listed")]
}

/// Rows whose values change from run to run (wall time, host, commit) or with the simulator's
/// implementation rather than its physics (particle-steps count minimization force evaluations,
/// which move with neighbour-list details); the snapshot test masks them.
pub const VOLATILE_ROWS: &[&str] = &[
    "wall time, summed over tasks",
    "wall time, first start to last end",
    "particle-steps per second of task wall time",
    "git commit",
    "host",
    "particle-steps (disks × steps, minimizations per force evaluation)",
    // The stored costs' phases, in `CostPhase::ALL`'s order; then the totals.
    "phase preparation",
    "phase moduli",
    "phase inflate",
    "phase train",
    "phase measure",
    "phase stationarity",
    "phase fit",
    "phase static",
    "CPU time, summed over tasks",
    "CPU time of the packings (preparation and moduli)",
];

/// `s` seconds to one decimal, or "—" when unknown.
fn seconds(s: f64) -> String {
    if s.is_finite() { format!("{s:.1} s") } else { "—".into() }
}

/// The cost table: the tasks' wall time and disk-steps (every result has them), then what the
/// stored costs say ("—" where no job has one): CPU time, and per phase wall and CPU seconds,
/// drive disk-steps and FIRE force evaluations, over the tasks and packings that have one.
pub fn cost_table(c: &Cost) -> Table {
    let mut t = Table::new(&["quantity", "value"]);
    t.rows.push(vec!["finished tasks counted".into(), c.tasks.to_string()]);
    t.rows
        .push(vec![VOLATILE_ROWS[5].into(), format!("{} ({:.3e})", c.particle_steps, c.particle_steps as f64)]);
    t.rows.push(vec![VOLATILE_ROWS[0].into(), format!("{:.1} s", c.task_seconds)]);
    t.rows.push(vec![
        VOLATILE_ROWS[1].into(),
        if c.span_seconds.is_finite() {
            format!("{:.1} s", c.span_seconds)
        } else {
            "–".into()
        },
    ]);
    t.rows.push(vec![
        VOLATILE_ROWS[2].into(),
        if c.task_seconds > 0.0 {
            format!("{:.3e}", c.particle_steps as f64 / c.task_seconds)
        } else {
            "–".into()
        },
    ]);
    t.rows.push(vec![
        "finished tasks with a stored cost".into(),
        format!("{} of {}", c.tasks_with_cost, c.tasks),
    ]);
    let cpu = |cost: &JobCost, n: usize| if n > 0 { seconds(cost.cpu_seconds()) } else { "—".into() };
    t.rows.push(vec![VOLATILE_ROWS[14].into(), cpu(&c.task_cost, c.tasks_with_cost)]);
    t.rows.push(vec![
        "prepared packings with a stored cost".into(),
        format!("{} of {}", c.packings_with_cost, c.packings),
    ]);
    t.rows.push(vec![VOLATILE_ROWS[15].into(), cpu(&c.packing_cost, c.packings_with_cost)]);
    for phase in CostPhase::ALL {
        let Some(p) = c.task_cost.phases.get(&phase).or_else(|| c.packing_cost.phases.get(&phase)) else {
            continue;
        };
        let count = |n: u64| if n == 0 { "0".to_owned() } else { format!("{:.3e}", n as f64) };
        let evaluations = p.force_evaluations.map_or_else(|| "not counted".to_owned(), count);
        t.rows.push(vec![
            phase_row(phase).into(),
            format!(
                "wall {}, CPU {}; disk-steps of driving {}; FIRE force evaluations {evaluations}",
                seconds(p.wall_seconds),
                seconds(p.cpu_seconds),
                count(p.particle_steps)
            ),
        ]);
    }
    t
}

/// Distinct values of a provenance field over the finished tasks, in sorted order.
fn distinct(store: &StoreContents, f: fn(&kappa_store::Provenance) -> String) -> String {
    let set: std::collections::BTreeSet<String> = store.tasks.iter().filter_map(|t| t.result()).map(|r| f(&r.provenance)).collect();
    if set.is_empty() {
        "–".into()
    } else {
        set.into_iter().collect::<Vec<_>>().join(", ")
    }
}

/// Provenance of the finished tasks (the sweep files' text follows the table).
pub fn provenance_table(store: &StoreContents) -> Table {
    let mut t = Table::new(&["quantity", "value"]);
    t.rows.push(vec!["kappa version".into(), distinct(store, |p| p.kappa_version.clone())]);
    t.rows.push(vec![
        VOLATILE_ROWS[3].into(),
        distinct(store, |p| p.git_commit.clone().unwrap_or_else(|| "unknown".into())),
    ]);
    t.rows.push(vec![VOLATILE_ROWS[4].into(), distinct(store, |p| p.host.clone())]);
    t.rows.push(vec![
        "sweep files".into(),
        store
            .sweeps
            .iter()
            .map(|s| format!("{} (name {})", s.relative_path, s.name))
            .collect::<Vec<_>>()
            .join(", "),
    ]);
    t.rows.push(vec![
        "packings done / in the sweep".into(),
        format!("{} / {}", store.packings_done, store.packings),
    ]);
    t
}

/// `tables/points.csv`: one row per point and model.
pub fn points_csv(store: &StoreContents) -> String {
    let mut out = String::from(
        "omega,axes,model,members,done,failed,missing,kappa_mean,kappa_std,kappa_ci95_lo,kappa_ci95_hi,gamma0_mean,gamma0_std,gamma0_ci95_lo,gamma0_ci95_hi,chi2_dof,unconverged,harmonic_ratio,azimuthal_ratio,flags\n",
    );
    for p in &store.summary.points {
        let axes = p.axes.iter().map(|(k, v)| format!("{k}={v}")).collect::<Vec<_>>().join(";");
        let (h, a) = ratios(store, p.omega, &p.axes);
        let models: Vec<(&str, Option<&kappa_store::ModelStats>)> = if p.models.is_empty() {
            vec![("", None)]
        } else {
            p.models.iter().map(|(k, v)| (k.as_str(), Some(v))).collect()
        };
        for (model, m) in models {
            let s = |f: fn(&kappa_store::ModelStats) -> f64| m.map(|m| num(f(m))).unwrap_or_default();
            let _ = writeln!(
                out,
                "{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{}",
                num(p.omega),
                csv_field(&axes),
                model,
                p.members,
                p.done,
                p.failed,
                p.members - p.done - p.failed,
                s(|m| m.kappa.mean),
                s(|m| m.kappa.std),
                s(|m| m.kappa.ci95_lo),
                s(|m| m.kappa.ci95_hi),
                s(|m| m.gamma0.mean),
                s(|m| m.gamma0.std),
                s(|m| m.gamma0.ci95_lo),
                s(|m| m.gamma0.ci95_hi),
                s(|m| m.chi2_dof),
                m.map(|m| m.unconverged.to_string()).unwrap_or_default(),
                num(h),
                num(a),
                csv_field(&flags_text(&p.flags)),
            );
        }
    }
    out
}

/// `tables/tasks.csv`: one row per task.
pub fn tasks_csv(store: &StoreContents) -> String {
    let mut out = String::from(
        "task_id,seed,omega,axes,state,model,kappa,kappa_err,gamma0,gamma0_err,eps,delta1,delta2,chi_in,chi2_dof,dof,converged,harmonic_ratio,azimuthal_ratio,particle_steps,wall_seconds,flags\n",
    );
    for e in &store.tasks {
        let axes = e.task.axes.iter().map(|(k, v)| format!("{k}={v}")).collect::<Vec<_>>().join(";");
        let state = match &e.state {
            TaskState::Done(_) => "done".to_owned(),
            TaskState::Failed(_) => "failed".to_owned(),
            TaskState::Missing { status, .. } => status
                .map(|s| format!("missing:{}", format!("{s:?}").to_lowercase()))
                .unwrap_or_else(|| "missing".into()),
        };
        let head = format!("{},{},{},{},{}", e.task.id, e.task.seed, num(e.task.omega), csv_field(&axes), state);
        let Some(r) = e.result() else {
            let _ = writeln!(out, "{head},,,,,,,,,,,,,,,,,");
            continue;
        };
        let res = &r.result;
        let flags = res.flags.iter().map(|f| format!("{f:?}")).collect::<Vec<_>>().join("; ");
        let tail = format!(
            "{},{},{},{},{}",
            num(res.harmonic_ratio),
            num(res.azimuthal_ratio),
            res.particle_steps,
            num(r.provenance.wall_seconds),
            csv_field(&flags)
        );
        if res.fits.is_empty() {
            let _ = writeln!(out, "{head},,,,,,,,,,,,{tail}");
        }
        for f in &res.fits {
            let _ = writeln!(
                out,
                "{head},{},{},{},{},{},{},{},{},{},{},{},{},{tail}",
                f.model,
                num(f.kappa),
                num(f.kappa_err),
                num(f.gamma0),
                num(f.gamma0_err),
                num(f.eps),
                num(f.delta1),
                num(f.delta2),
                num(f.chi_in),
                num(f.chi2_dof),
                f.dof,
                f.converged
            );
        }
    }
    out
}

/// `tables/trends.csv`.
pub fn trends_csv(store: &StoreContents) -> String {
    let mut out = String::from("quantity,model,intercept,intercept_err,slope,slope_err,points\n");
    for (q, trend) in [("kappa", (|t: &TrendSeries| &t.kappa) as fn(&TrendSeries) -> &Trend), ("gamma0", |t| &t.gamma0)] {
        for (series, t) in fitted_trends(store, trend) {
            let _ = writeln!(
                out,
                "{q},{},{},{},{},{},{}",
                csv_field(&series_label(series)),
                num(t.intercept),
                num(t.intercept_err),
                num(t.slope),
                num(t.slope_err),
                t.points
            );
        }
    }
    out
}

/// `tables/closed_vs_exact.csv`.
pub fn deviation_csv(devs: &[Deviation]) -> String {
    let mut out = String::from("omega,kappa,gamma0,eps,chi_in,delta_chi,relative_l2,relative_max\n");
    for d in devs {
        let _ = writeln!(
            out,
            "{},{},{},{},{},{},{},{}",
            num(d.omega),
            num(d.kappa),
            num(crate::theory::GAMMA0),
            num(crate::theory::EPS),
            num(crate::theory::CHI_IN),
            num(crate::theory::DELTA_CHI),
            num(d.relative_l2),
            num(d.relative_max)
        );
    }
    out
}

/// `tables/cost.csv`: one row; per phase its wall and CPU seconds, drive disk-steps and FIRE
/// force evaluations, empty where no stored cost has the phase (or does not count them).
pub fn cost_csv(c: &Cost) -> String {
    let mut header = String::from(
        "tasks,particle_steps,task_wall_seconds,span_wall_seconds,tasks_with_cost,task_cpu_seconds,packings,packings_with_cost,packing_cpu_seconds",
    );
    let known = |cost: &JobCost, n: usize| if n > 0 { num(cost.cpu_seconds()) } else { String::new() };
    let mut row = format!(
        "{},{},{},{},{},{},{},{},{}",
        c.tasks,
        c.particle_steps,
        num(c.task_seconds),
        num(c.span_seconds),
        c.tasks_with_cost,
        known(&c.task_cost, c.tasks_with_cost),
        c.packings,
        c.packings_with_cost,
        known(&c.packing_cost, c.packings_with_cost)
    );
    for phase in CostPhase::ALL {
        let name = phase.name();
        let _ = write!(header, ",{name}_wall_seconds,{name}_cpu_seconds,{name}_particle_steps,{name}_force_evaluations");
        match c.task_cost.phases.get(&phase).or_else(|| c.packing_cost.phases.get(&phase)) {
            Some(p) => {
                let evaluations = p.force_evaluations.map(|e| e.to_string()).unwrap_or_default();
                let _ = write!(row, ",{},{},{},{evaluations}", num(p.wall_seconds), num(p.cpu_seconds), p.particle_steps);
            }
            None => row.push_str(",,,,"),
        }
    }
    format!("{header}\n{row}\n")
}

#[cfg(test)]
mod tests {
    use super::*;
    use kappa_store::cost_file::PhaseCost;

    fn cost(task_cost: JobCost, tasks_with_cost: usize) -> Cost {
        Cost {
            particle_steps: 10,
            task_seconds: 2.0,
            span_seconds: 1.5,
            tasks: 2,
            task_cost,
            tasks_with_cost,
            packing_cost: JobCost::default(),
            packings_with_cost: 0,
            packings: 1,
        }
    }

    fn row<'a>(t: &'a Table, label: &str) -> Option<&'a str> {
        t.rows.iter().find(|r| r[0] == label).map(|r| r[1].as_str())
    }

    #[test]
    fn the_cost_table_shows_a_dash_for_costs_not_stored_and_each_stored_phase_in_a_masked_row() {
        let none = cost_table(&cost(JobCost::default(), 0));
        assert_eq!(row(&none, "finished tasks with a stored cost"), Some("0 of 2"));
        assert_eq!(row(&none, "CPU time, summed over tasks"), Some("—"));
        assert_eq!(row(&none, "CPU time of the packings (preparation and moduli)"), Some("—"));
        assert!(none.rows.iter().all(|r| !r[0].starts_with("phase ")));
        let measure = PhaseCost {
            wall_seconds: 3.0,
            cpu_seconds: 2.5,
            particle_steps: 1000,
            force_evaluations: Some(0),
            disks: 10,
        };
        let stored = JobCost {
            sessions: 1,
            wall_seconds: 3.5,
            phases: [(CostPhase::Measure, measure)].into(),
        };
        let t = cost_table(&cost(stored, 1));
        assert_eq!(row(&t, "CPU time, summed over tasks"), Some("2.5 s"));
        assert_eq!(
            row(&t, "phase measure"),
            Some("wall 3.0 s, CPU 2.5 s; disk-steps of driving 1.000e3; FIRE force evaluations 0")
        );
        assert!(
            t.rows
                .iter()
                .filter(|r| r[0].starts_with("phase ") || r[0].starts_with("CPU"))
                .all(|r| VOLATILE_ROWS.contains(&r[0].as_str()))
        );
        assert!(cost_csv(&cost(JobCost::default(), 0)).lines().nth(1).unwrap().ends_with(",,,,"));
    }
}
