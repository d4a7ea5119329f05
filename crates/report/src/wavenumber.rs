//! Fig. 8 and its tables: what the measured profiles fix without the frequency unit.
//!
//! The models depend on `kappa` and `omega` only through the wavenumber
//! `q = sqrt(kappa^2 + omega^2)` and on `gamma0` only through `gamma0 omega`
//! ([`kappa_analysis::wavenumber`]). `q / omega = 1` is an unscreened profile at the measured
//! `c_d`; the paper's `kappa ~ omega` is `q / omega ~ 1.4`; `q / omega < 1` (a `kappa^2 < 0`
//! that the bounded fit reports as `kappa = 0`) is a medium stiffer than its `c_d` says.
//! `omega / q` is the factor by which `c_d` would have to be larger for the profile to be
//! unscreened, `sqrt(2) omega / q` the factor that would make it look like the paper's
//! `kappa = omega`.
//!
//! The refits take their band errors from the spread over a frequency's configurations
//! ([`Weights::Ensemble`]): the per-period errors stored with each task measure the temporal
//! noise of one configuration's stationary oscillation, not how far one configuration's
//! band averages scatter about the ensemble-averaged field a continuum theory describes.
//! The spread includes the task's own profile (without it, two or three peers would give a
//! Cauchy-like ratio and an unbounded chi^2), so a model that reproduces the ensemble mean has
//! an expected chi^2 / dof of about (n - 1) / n for n configurations (0.67 for 3, 0.9 for 10),
//! and no single configuration can stand out by more than (n - 1) / sqrt(n) standard
//! deviations in a band. With few configurations the band spreads are themselves uncertain
//! (for n = 3 about a tenth of the bands get weights ten times too large), and the deviations of
//! neighbouring bands are correlated, which the fit ignores: read chi^2 / dof as a relative
//! measure between frequencies and models, not as a p-value.

use std::collections::BTreeMap;
use std::fmt::Write as _;

use kappa_analysis::{FitResult, ModelKind, ProfileData, Stat, WavenumberFit, fit_profile, fit_wavenumber};
use rayon::prelude::*;

use crate::figure::{Colour, Figure, Marker, Panel, Series, csv_field, num};
use crate::store::StoreContents;
use crate::tables::{Table, fixed, point_label};
use crate::theory::PAPER;

/// Where a refit's band errors come from.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Weights {
    /// The standard deviation over the point's configurations, band by band: the scatter of
    /// one configuration's profile about the ensemble's, which is what a continuum theory of the
    /// ensemble-averaged field can be held to (the task's own per-period errors measure only the
    /// temporal noise of a stationary, deterministic oscillation, orders of magnitude smaller).
    Ensemble {
        /// Configurations the spread is taken over.
        configs: usize,
    },
    /// The task's own errors (fewer than [`MIN_ENSEMBLE`] configurations done at its point).
    Task,
}

/// Configurations a point needs for ensemble errors.
pub const MIN_ENSEMBLE: usize = 3;

/// One task's refits with one model.
#[derive(Debug, Clone)]
pub struct TaskWavenumber {
    /// Configuration seed.
    pub seed: u64,
    /// Dimensionless frequency.
    pub omega: f64,
    /// Further axis values.
    pub axes: BTreeMap<String, f64>,
    /// Model name (`exact`, `closed`).
    pub model: String,
    /// The band errors used.
    pub weights: Weights,
    /// The bounded fit (`kappa >= 0`), as the task's own fit but with these errors.
    pub bounded: Result<FitResult, String>,
    /// The wavenumber fit, or why there is none.
    pub fit: Result<WavenumberFit, String>,
}

/// `mean ± std` with `d` decimals, the mean alone without a spread, `–` for none.
pub fn mean_std_text(s: &Stat, d: usize) -> String {
    if s.count == 0 {
        "–".into()
    } else if s.std.is_finite() {
        format!("{} ± {}", fixed(s.mean, d), fixed(s.std, d))
    } else {
        fixed(s.mean, d)
    }
}

/// [`Stat`] of `v`, where a value that is not finite makes the mean and spread NaN (counted,
/// not dropped as [`Stat::of`] drops it): a column with a bad refit shows that it has one.
fn all_or_none(v: &[f64]) -> Stat {
    if v.iter().all(|x| x.is_finite()) {
        Stat::of(v)
    } else {
        Stat::from_moments(v.len(), f64::NAN, f64::NAN)
    }
}

/// Per point and model: the ensemble of the refits.
#[derive(Debug, Clone)]
pub struct PointWavenumber {
    /// Dimensionless frequency.
    pub omega: f64,
    /// Further axis values.
    pub axes: BTreeMap<String, f64>,
    /// Model name.
    pub model: String,
    /// The band errors of its tasks' refits.
    pub weights: Weights,
    /// Bounded `kappa` (>= 0), with the refits' errors.
    pub kappa: Stat,
    /// Bounded `gamma0`.
    pub gamma0: Stat,
    /// `chi^2 / dof` of the bounded refits.
    pub bounded_chi2_dof: Stat,
    /// `q / omega`.
    pub q_over_omega: Stat,
    /// `kappa^2 = q^2 - omega^2`.
    pub kappa2: Stat,
    /// `gamma0 omega`.
    pub damping: Stat,
    /// `chi^2 / dof` of the wavenumber fits.
    pub chi2_dof: Stat,
    /// Wavenumber fits that failed or did not converge (left out of the statistics).
    pub unusable: usize,
}

/// The errors of one point's profiles: the per-band standard deviation over its configurations
/// when there are at least [`MIN_ENSEMBLE`] with identical bands and a nonzero spread in every
/// band, else `None`.
fn ensemble_errors(datas: &[ProfileData]) -> Option<(Vec<f64>, Vec<f64>)> {
    let n = datas.len();
    if n < MIN_ENSEMBLE || datas.iter().any(|d| d.chi != datas[0].chi) {
        return None;
    }
    let bands = datas[0].chi.len();
    let spread = |pick: fn(&ProfileData) -> &Vec<f64>| -> Vec<f64> {
        (0..bands)
            .map(|b| {
                let v: Vec<f64> = datas.iter().map(|d| pick(d)[b]).collect();
                all_or_none(&v).std
            })
            .collect()
    };
    let (fe, ge) = (spread(|d| &d.f), spread(|d| &d.g));
    fe.iter().chain(&ge).all(|e| e.is_finite() && *e > 0.0).then_some((fe, ge))
}

/// A point's `omega` bits, its further axes, its ensemble errors `(f_err, g_err)` (if any) and
/// its configuration count.
type PointSpread<'a> = (u64, &'a BTreeMap<String, f64>, Option<(Vec<f64>, Vec<f64>)>, usize);

/// Refits every completed task's radial profile with every model it was fitted with, with
/// ensemble errors where its point has enough configurations (in parallel).
pub fn compute(store: &StoreContents) -> Vec<TaskWavenumber> {
    let done: Vec<_> = store
        .done()
        .filter_map(|t| Some((t, t.done()?.result.profiles.as_ref()?.radial_data())))
        .collect();
    // One spread per point, shared by its members.
    let mut spreads: Vec<PointSpread<'_>> = Vec::new();
    for (t, _) in &done {
        let (w, axes) = (t.task.omega.to_bits(), &t.task.axes);
        if !spreads.iter().any(|s| s.0 == w && s.1 == axes) {
            let peers: Vec<ProfileData> = done
                .iter()
                .filter(|(u, _)| u.task.omega.to_bits() == w && &u.task.axes == axes)
                .map(|(_, d)| d.clone())
                .collect();
            spreads.push((w, axes, ensemble_errors(&peers), peers.len()));
        }
    }
    let mut jobs = Vec::new();
    for (t, data) in &done {
        let (_, _, errors, configs) = spreads
            .iter()
            .find(|s| s.0 == t.task.omega.to_bits() && s.1 == &t.task.axes)
            .expect("every point has its spread");
        let (data, weights) = match errors {
            Some((fe, ge)) => (
                ProfileData {
                    f_err: Some(fe.clone()),
                    g_err: Some(ge.clone()),
                    ..data.clone()
                },
                Weights::Ensemble { configs: *configs },
            ),
            None => (data.clone(), Weights::Task),
        };
        for f in &t.done().expect("done").result.fits {
            jobs.push((*t, data.clone(), weights, f.model.clone()));
        }
    }
    jobs.par_iter()
        .map(|(t, data, weights, model)| {
            let a = &t.task.fit;
            let (bounded, fit) = match model.parse::<ModelKind>() {
                Err(_) => (Err(format!("unknown model `{model}`")), Err(format!("unknown model `{model}`"))),
                Ok(kind) => {
                    let opts = a.options(kind, t.task.omega);
                    (
                        fit_profile(data, &opts).map_err(|e| e.to_string()),
                        fit_wavenumber(data, &opts).map_err(|e| e.to_string()),
                    )
                }
            };
            TaskWavenumber {
                seed: t.task.seed,
                omega: t.task.omega,
                axes: t.task.axes.clone(),
                model: model.clone(),
                weights: *weights,
                bounded,
                fit,
            }
        })
        .collect()
}

/// Groups the task refits by point (in order of first appearance) and model.
pub fn points(tasks: &[TaskWavenumber]) -> Vec<PointWavenumber> {
    let mut order: Vec<(u64, BTreeMap<String, f64>, String)> = Vec::new();
    for t in tasks {
        let key = (t.omega.to_bits(), t.axes.clone(), t.model.clone());
        if !order.contains(&key) {
            order.push(key);
        }
    }
    order
        .into_iter()
        .map(|(w, axes, model)| {
            let members: Vec<&TaskWavenumber> = tasks.iter().filter(|t| t.omega.to_bits() == w && t.axes == axes && t.model == model).collect();
            let good: Vec<&WavenumberFit> = members.iter().filter_map(|t| t.fit.as_ref().ok()).filter(|f| f.converged()).collect();
            let col = |f: fn(&WavenumberFit) -> f64| all_or_none(&good.iter().map(|x| f(x)).collect::<Vec<_>>());
            let bounded: Vec<&FitResult> = members.iter().filter_map(|t| t.bounded.as_ref().ok()).collect();
            let bcol = |f: fn(&FitResult) -> f64| all_or_none(&bounded.iter().map(|x| f(x)).collect::<Vec<_>>());
            PointWavenumber {
                omega: f64::from_bits(w),
                axes,
                model,
                weights: members.first().map(|t| t.weights).unwrap_or(Weights::Task),
                kappa: bcol(|x| x.kappa),
                gamma0: bcol(|x| x.gamma0),
                bounded_chi2_dof: bcol(|x| x.chi2_dof),
                q_over_omega: col(|x| x.q / x.omega),
                kappa2: col(|x| x.kappa2),
                damping: col(|x| x.damping),
                chi2_dof: col(|x| x.chi2_dof),
                unusable: members.len() - good.len(),
            }
        })
        .collect()
}

fn weights_text(w: Weights) -> String {
    match w {
        Weights::Ensemble { configs } => format!("ensemble ({configs})"),
        Weights::Task => "task".into(),
    }
}

/// The per-point table.
pub fn table(points: &[PointWavenumber]) -> Table {
    let mut t = Table::new(&[
        "ω",
        "model",
        "errors (configs)",
        "κ",
        "γ₀",
        "χ²/dof",
        "q / ω",
        "κ² = q² − ω²",
        "γ₀ω",
        "χ²/dof (q)",
        "c_d factor for κ = 0 (ω/q)",
        "c_d factor for κ = ω (√2 ω/q)",
    ]);
    for p in points {
        let q = p.q_over_omega.mean;
        let mut weights = weights_text(p.weights);
        if p.unusable > 0 {
            let _ = write!(weights, ", {} unusable", p.unusable);
        }
        t.rows.push(vec![
            point_label(p.omega, &p.axes),
            p.model.clone(),
            weights,
            mean_std_text(&p.kappa, 3),
            mean_std_text(&p.gamma0, 3),
            mean_std_text(&p.bounded_chi2_dof, 2),
            mean_std_text(&p.q_over_omega, 3),
            mean_std_text(&p.kappa2, 2),
            mean_std_text(&p.damping, 2),
            mean_std_text(&p.chi2_dof, 2),
            fixed(1.0 / q, 3),
            fixed(std::f64::consts::SQRT_2 / q, 3),
        ]);
    }
    t
}

/// The per-point table as CSV.
pub fn points_csv(points: &[PointWavenumber]) -> String {
    let mut out = String::from(
        "omega,axes,model,weights,fits,unusable,kappa_mean,kappa_std,gamma0_mean,gamma0_std,bounded_chi2_dof_mean,q_over_omega_mean,q_over_omega_std,kappa2_mean,kappa2_std,damping_mean,damping_std,chi2_dof_mean\n",
    );
    for p in points {
        let axes: Vec<String> = p.axes.iter().map(|(k, v)| format!("{k}={v}")).collect();
        let _ = writeln!(
            out,
            "{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{}",
            num(p.omega),
            csv_field(&axes.join(";")),
            csv_field(&p.model),
            csv_field(&weights_text(p.weights)),
            p.q_over_omega.count,
            p.unusable,
            num(p.kappa.mean),
            num(p.kappa.std),
            num(p.gamma0.mean),
            num(p.gamma0.std),
            num(p.bounded_chi2_dof.mean),
            num(p.q_over_omega.mean),
            num(p.q_over_omega.std),
            num(p.kappa2.mean),
            num(p.kappa2.std),
            num(p.damping.mean),
            num(p.damping.std),
            num(p.chi2_dof.mean),
        );
    }
    out
}

/// Every task's fit as CSV.
pub fn tasks_csv(tasks: &[TaskWavenumber]) -> String {
    let mut out = String::from(
        "seed,omega,axes,model,weights,kappa,kappa_err,gamma0,gamma0_err,bounded_chi2_dof,q,q_err,kappa2,kappa2_err,damping,damping_err,chi2_dof,converged,error\n",
    );
    for t in tasks {
        let axes: Vec<String> = t.axes.iter().map(|(k, v)| format!("{k}={v}")).collect();
        let b = |f: fn(&FitResult) -> f64| t.bounded.as_ref().map(|r| num(f(r))).unwrap_or_default();
        let _ = write!(
            out,
            "{},{},{},{},{},{},{},{},{},{},",
            t.seed,
            num(t.omega),
            csv_field(&axes.join(";")),
            csv_field(&t.model),
            csv_field(&weights_text(t.weights)),
            b(|r| r.kappa),
            b(|r| r.kappa_err),
            b(|r| r.gamma0),
            b(|r| r.gamma0_err),
            b(|r| r.chi2_dof),
        );
        let _ = match &t.fit {
            Ok(f) => writeln!(
                out,
                "{},{},{},{},{},{},{},{},",
                num(f.q),
                num(f.q_err),
                num(f.kappa2),
                num(f.kappa2_err),
                num(f.damping),
                num(f.damping_err),
                num(f.chi2_dof),
                f.converged()
            ),
            Err(e) => writeln!(out, ",,,,,,,false,{}", csv_field(e)),
        };
    }
    out
}

/// Fig. 8: `q / omega` and `gamma0 omega` against `omega` (points without further axes).
pub fn figure(points: &[PointWavenumber]) -> Figure {
    let w_max = points.iter().map(|p| p.omega).fold(PAPER[2].0, f64::max);
    let x_range = (0.0, w_max * 1.08);
    let shift = 0.012 * w_max;
    let mut panels = Vec::new();
    for (title, ylab, pick, paper) in [
        (
            "(a) q / ω",
            "q / ω = √(κ² + ω²) / ω",
            (|p: &PointWavenumber| p.q_over_omega) as fn(&PointWavenumber) -> Stat,
            PAPER.map(|(w, k, _)| (w, (k * k + w * w).sqrt() / w)),
        ),
        ("(b) γ₀ω", "γ₀ ω", |p: &PointWavenumber| p.damping, PAPER.map(|(w, _, g)| (w, g * w))),
    ] {
        let mut panel = Panel::new(title, "ω = Ω t_c", ylab);
        panel.x_range = Some(x_range);
        for (model, colour, marker, dx) in [
            ("exact", Colour::BLUE, Marker::Circle, -shift),
            ("closed", Colour::ORANGE, Marker::Square, shift),
        ] {
            let (mut x, mut y, mut e) = (Vec::new(), Vec::new(), Vec::new());
            for p in points.iter().filter(|p| p.model == model && p.axes.is_empty()) {
                let s = pick(p);
                x.push(p.omega);
                y.push(s.mean);
                e.push(s.std);
            }
            let name = if model == "exact" { "exact model" } else { "closed form" };
            panel
                .series
                .push(Series::points(format!("{name}, mean ± std"), colour, marker, x, y, Some(e)).shifted(dx));
        }
        if panels.is_empty() {
            panel.series.push(Series::line(
                "unscreened at the measured c_d (κ = 0)",
                Colour::BLACK,
                crate::figure::Dash::Dashed,
                vec![0.0, x_range.1],
                vec![1.0, 1.0],
            ));
        }
        let (px, py): (Vec<f64>, Vec<f64>) = paper.iter().copied().unzip();
        panel.series.push(Series::points("paper (its fits)", Colour::BLACK, Marker::Star, px, py, None));
        panels.push(panel);
    }
    Figure {
        id: "fig8_wavenumber".into(),
        number: "8".into(),
        title: "What the profiles fix: wavenumber and damping".into(),
        caption: "Every model depends on κ and ω only through the wavenumber q = √(κ² + ω²) and on γ₀ only through γ₀ω; these are what a profile determines, whatever the frequency unit t_c = r_out / c_d. Each task's profile refitted with band errors from the spread over the configurations at its frequency (see the table \"Refits with ensemble errors\"). (a) q / ω per frequency, mean ± standard deviation over configurations (blue circles: exact model; orange squares: closed form); the dashed line q / ω = 1 is an unscreened profile at the measured c_d, below it the fitted κ² = q² − ω² is negative (the bounded fit reports κ = 0 there); black stars: the paper's fits, √(κ² + ω²) / ω. A c_d larger by a factor s lowers ω to ω / s at the same q. (b) γ₀ω, with the paper's γ₀ω as stars.".into(),
        panels,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn data(chi: &[f64], f: &[f64], g: &[f64]) -> ProfileData {
        ProfileData {
            chi: chi.to_vec(),
            f: f.to_vec(),
            g: g.to_vec(),
            f_err: None,
            g_err: None,
        }
    }

    #[test]
    fn ensemble_errors_are_the_per_band_spread_over_configurations() {
        let chi = [0.1, 0.5];
        let d = [
            data(&chi, &[1.0, 4.0], &[0.0, 1.0]),
            data(&chi, &[2.0, 4.0], &[1.0, 2.0]),
            data(&chi, &[3.0, 7.0], &[2.0, 6.0]),
        ];
        let (fe, ge) = ensemble_errors(&d).unwrap();
        // Sample standard deviations: f band 0 of 1, 2, 3 is 1; band 1 of 4, 4, 7 is sqrt(3).
        assert!((fe[0] - 1.0).abs() < 1e-15 && (fe[1] - 3f64.sqrt()).abs() < 1e-15, "{fe:?}");
        assert!((ge[0] - 1.0).abs() < 1e-15 && (ge[1] - 7f64.sqrt()).abs() < 1e-15, "{ge:?}");
        assert!(ensemble_errors(&d[..2]).is_none(), "two configurations are too few");
        let mut other = d.clone();
        other[2].chi = vec![0.1, 0.6];
        assert!(ensemble_errors(&other).is_none(), "bands must agree");
        let mut flat = d.clone();
        for x in &mut flat {
            x.g[0] = 0.5;
        }
        assert!(ensemble_errors(&flat).is_none(), "a band without spread gives no weight");
    }

    #[test]
    fn csv_rows_have_as_many_fields_as_their_headers() {
        let tasks: Vec<TaskWavenumber> = (0..2)
            .map(|seed| TaskWavenumber {
                seed,
                omega: 1.9,
                axes: BTreeMap::from([("protocol.amplitude".to_owned(), 0.05)]),
                model: "exact".into(),
                weights: Weights::Task,
                bounded: Err("no fit".into()),
                fit: Err("no \"fit\"".into()),
            })
            .collect();
        for text in [points_csv(&points(&tasks)), tasks_csv(&tasks)] {
            let mut lines = text.lines();
            let header = lines.next().unwrap().split(',').count();
            for line in lines {
                // No field here contains a comma.
                assert_eq!(line.split(',').count(), header, "{line}");
            }
        }
    }
}
