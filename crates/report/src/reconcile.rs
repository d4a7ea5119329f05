//! The scale that reconciles the paper: which ratio `s` of the paper's `c_d` to kappa's makes
//! the measured profiles give the paper's `kappa` and `gamma0`.
//!
//! A profile fixes its wavenumber `q = sqrt(kappa^2 + omega^2)` and damping `gamma0 omega`
//! whatever the unit of time ([`crate::wavenumber`]). If the paper's `c_d` was `s` times
//! kappa's, its `t_c` was `s` times shorter and the drive kappa labels `w` is the paper's
//! `w / s`: the paper's point at `omega_p` is kappa's profile at `w = s omega_p`. For each `s`
//! the measured `q(w)` and `gamma0 omega (w)` (exact model, `kappa^2` free, ensemble means
//! with their standard errors) are interpolated at `s omega_p` and compared with the paper's
//! `q_p = sqrt(kappa_p^2 + omega_p^2)` and `gamma0_p omega_p`; the misfit is the chi^2 of the
//! six differences. The paper gives no error bars in numbers: its values are taken with an
//! assumed relative uncertainty [`PAPER_RELATIVE_ERROR`] (the precision of reading them off
//! its figures). Outside the measured range of `w` the measured curves are extrapolated
//! linearly from the last two points, and the table says so.

use std::collections::BTreeMap;
use std::path::Path;

use kappa_analysis::ModelKind;
use kappa_store::{paths::packing_path, read_packing};

use crate::figure::{Colour, Dash, Figure, Marker, Panel, Series};
use crate::store::StoreContents;
use crate::tables::Table;
use crate::theory::PAPER;
use crate::wavenumber::PointWavenumber;

/// Relative uncertainty assumed for the paper's `kappa` and `gamma0`.
pub const PAPER_RELATIVE_ERROR: f64 = 0.10;

/// The scanned range of `s` and its step.
pub const SCAN: (f64, f64, f64) = (1.0, 2.0, 0.0025);

/// One measured frequency: `q` and `gamma0 omega` with the standard errors of their means.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Measured {
    /// kappa's label `omega` of the point.
    pub omega: f64,
    /// Wavenumber `q` (units of `1 / r_out`).
    pub q: f64,
    /// Its standard error.
    pub q_err: f64,
    /// `gamma0 omega`.
    pub damping: f64,
    /// Its standard error.
    pub damping_err: f64,
}

impl Measured {
    /// The exact model's points without further axes, in `omega` order.
    pub fn from_points(points: &[PointWavenumber]) -> Vec<Measured> {
        let mut m: Vec<Measured> = points
            .iter()
            .filter(|p| p.model == ModelKind::Exact.name() && p.axes.is_empty() && p.q_over_omega.mean.is_finite() && p.damping.mean.is_finite())
            .map(|p| Measured {
                omega: p.omega,
                q: p.q_over_omega.mean * p.omega,
                q_err: p.q_over_omega.sem() * p.omega,
                damping: p.damping.mean,
                damping_err: p.damping.sem(),
            })
            .collect();
        m.sort_by(|a, b| a.omega.total_cmp(&b.omega));
        m.dedup_by(|a, b| a.omega == b.omega);
        m
    }
}

/// The measured curves at kappa's label `w`: linear between the neighbouring points, linear
/// from the last two beyond either end (`extrapolated`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AtLabel {
    /// `q`, `gamma0 omega` and their errors, as [`Measured`] (with `omega = w`).
    pub value: Measured,
    /// Whether `w` lies outside the measured frequencies.
    pub extrapolated: bool,
}

/// `m` (at least two points, in `omega` order) at `w`.
pub fn at_label(m: &[Measured], w: f64) -> Option<AtLabel> {
    if m.len() < 2 {
        return None;
    }
    let k = m.partition_point(|p| p.omega < w).clamp(1, m.len() - 1);
    let (a, b) = (m[k - 1], m[k]);
    let t = (w - a.omega) / (b.omega - a.omega);
    let lerp = |x: f64, y: f64| x + t * (y - x);
    // Errors: interpolated between, the end's own beyond (an extrapolation adds a model error
    // that is not counted: the table marks it).
    let err = |x: f64, y: f64| {
        if (0.0..=1.0).contains(&t) {
            lerp(x, y)
        } else if t < 0.0 {
            x
        } else {
            y
        }
    };
    Some(AtLabel {
        value: Measured {
            omega: w,
            q: lerp(a.q, b.q),
            q_err: err(a.q_err, b.q_err),
            damping: lerp(a.damping, b.damping),
            damping_err: err(a.damping_err, b.damping_err),
        },
        extrapolated: w < m[0].omega || w > m[m.len() - 1].omega,
    })
}

/// The paper's point `(omega, kappa, gamma0)` as `(q, q_err, gamma0 omega, its err)`.
fn paper_invariants((w, k, g): (f64, f64, f64)) -> (f64, f64, f64, f64) {
    let q = (k * k + w * w).sqrt();
    (q, k * (PAPER_RELATIVE_ERROR * k) / q, g * w, PAPER_RELATIVE_ERROR * g * w)
}

/// The chi^2 of the paper's six figures against the measured curves at scale `s`, and how
/// many of the paper's frequencies needed extrapolation.
pub fn misfit(m: &[Measured], s: f64) -> Option<(f64, usize)> {
    let mut chi2 = 0.0;
    let mut extrapolated = 0;
    for p in PAPER {
        let at = at_label(m, s * p.0)?;
        let v = at.value;
        let (q, q_err, d, d_err) = paper_invariants(p);
        let q_var = q_err * q_err + if v.q_err.is_finite() { v.q_err * v.q_err } else { 0.0 };
        let d_var = d_err * d_err + if v.damping_err.is_finite() { v.damping_err * v.damping_err } else { 0.0 };
        chi2 += (v.q - q).powi(2) / q_var + (v.damping - d).powi(2) / d_var;
        extrapolated += usize::from(at.extrapolated);
    }
    Some((chi2, extrapolated))
}

/// A sound-speed convention and where it falls on the axis of `s`.
#[derive(Debug, Clone, PartialEq)]
pub struct Convention {
    /// What it is.
    pub name: String,
    /// Its `s` (mean over configurations where it varies).
    pub s: f64,
    /// The spread of `s` over configurations (NaN where it is one number).
    pub s_std: f64,
}

/// The scan and its answer.
#[derive(Debug, Clone, PartialEq)]
pub struct Reconciliation {
    /// The measured points used.
    pub measured: Vec<Measured>,
    /// `(s, chi^2, paper frequencies extrapolated)` over [`SCAN`].
    pub curve: Vec<(f64, f64, usize)>,
    /// The best `s`, its chi^2.
    pub best: (f64, f64),
    /// Where `chi^2 <= chi^2_min + 1` (the interval of `s` for one parameter).
    pub interval: (f64, f64),
    /// The conventions, with their `s`.
    pub conventions: Vec<Convention>,
}

/// The reconciling scale from the measured points, or `None` with fewer than two frequencies.
pub fn reconcile(measured: Vec<Measured>, conventions: Vec<Convention>) -> Option<Reconciliation> {
    let (lo, hi, step) = SCAN;
    let n = ((hi - lo) / step).round() as usize;
    let curve: Vec<(f64, f64, usize)> = (0..=n)
        .filter_map(|i| {
            let s = lo + step * i as f64;
            misfit(&measured, s).map(|(c, e)| (s, c, e))
        })
        .collect();
    let best = curve.iter().min_by(|a, b| a.1.total_cmp(&b.1)).map(|c| (c.0, c.1))?;
    let inside: Vec<f64> = curve.iter().filter(|c| c.1 <= best.1 + 1.0).map(|c| c.0).collect();
    let interval = (
        inside.iter().copied().fold(f64::INFINITY, f64::min),
        inside.iter().copied().fold(f64::NEG_INFINITY, f64::max),
    );
    Some(Reconciliation {
        measured,
        curve,
        best,
        interval,
        conventions,
    })
}

impl Reconciliation {
    /// `kappa` and `gamma0` at the paper's frequencies in the unit `s` (NaN `kappa` where
    /// `q < omega`: `kappa^2 < 0`), with `kappa^2` and whether it was extrapolated.
    pub fn at_paper(&self, s: f64) -> Vec<(f64, f64, f64, f64, bool)> {
        PAPER
            .iter()
            .filter_map(|p| {
                let at = at_label(&self.measured, s * p.0)?;
                let k2 = at.value.q * at.value.q - p.0 * p.0;
                Some((p.0, if k2 >= 0.0 { k2.sqrt() } else { f64::NAN }, at.value.damping / p.0, k2, at.extrapolated))
            })
            .collect()
    }

    /// The scales the figure and tables show: 1, each convention on the axis, and `s*`.
    pub fn shown_scales(&self) -> Vec<(String, f64)> {
        let mut v = vec![("s = 1 (relaxed c_d)".to_owned(), 1.0)];
        for c in &self.conventions {
            if c.s > SCAN.0 && c.s <= SCAN.1 && c.name.starts_with("affine") {
                v.push((format!("s = {:.3} ({})", c.s, c.name), c.s));
            }
        }
        v.push((format!("s* = {:.3} (best)", self.best.0), self.best.0));
        v
    }

    /// One paragraph: the best scale, its interval, the assumption.
    pub fn answer(&self) -> String {
        let (lo, hi) = self.interval;
        format!(
            "Best scale s* = {:.3} (χ² = {:.1} for the 6 figures, 5 degrees of freedom; interval where χ² ≤ χ²_min + 1: {:.3} to {:.3}), from {} measured frequencies ({:.2} to {:.2}). The paper's values are taken with a {:.0}% uncertainty (assumed; it gives none in numbers), the measured ones with their standard errors over the configurations (exact model, κ² free, ensemble errors). The table gives κ and γ₀ at the paper's frequencies in the unit s = 1, the affine unit and s*; the scan is in tables/reconcile_scan.csv, the conventions below.",
            self.best.0,
            self.best.1,
            lo,
            hi,
            self.measured.len(),
            self.measured.first().map_or(f64::NAN, |m| m.omega),
            self.measured.last().map_or(f64::NAN, |m| m.omega),
            100.0 * PAPER_RELATIVE_ERROR
        )
    }

    /// kappa and gamma0 at the paper's frequencies in the shown units.
    pub fn paper_table(&self) -> Table {
        let mut t = Table::new(&["unit", "ω (paper's)", "κ", "γ₀", "κ²", "paper κ", "paper γ₀", "extrapolated"]);
        for (name, scale) in self.shown_scales() {
            for ((w, k, g, k2, ex), p) in self.at_paper(scale).into_iter().zip(PAPER) {
                t.rows.push(vec![
                    name.clone(),
                    format!("{w:.2}"),
                    if k.is_nan() { "0 (κ² < 0)".to_owned() } else { format!("{k:.2}") },
                    format!("{g:.2}"),
                    format!("{k2:.2}"),
                    format!("{}", p.1),
                    format!("{}", p.2),
                    (if ex { "yes" } else { "no" }).to_owned(),
                ]);
            }
        }
        t
    }

    /// Where each convention falls on the axis of `s`, with the misfit there.
    pub fn conventions_table(&self) -> Table {
        let mut t = Table::new(&["convention", "s", "on [1, 2]", "χ² there"]);
        for c in &self.conventions {
            let on = c.s >= SCAN.0 && c.s <= SCAN.1;
            let chi2 = if on {
                misfit(&self.measured, c.s).map_or(String::new(), |m| format!("{:.1}", m.0))
            } else {
                String::new()
            };
            let spread = if c.s_std.is_finite() { format!(" ± {:.3}", c.s_std) } else { String::new() };
            t.rows.push(vec![
                c.name.clone(),
                format!("{:.3}{spread}", c.s),
                (if on { "yes" } else { "no" }).to_owned(),
                chi2,
            ]);
        }
        t
    }

    /// The answer as CSV rows `key,value`.
    pub fn summary_csv(&self) -> String {
        let m = |f: fn(&Measured) -> f64, v: Option<&Measured>| v.map_or(f64::NAN, f);
        let rows = [
            ("s_best", self.best.0),
            ("chi2_best", self.best.1),
            ("dof", 5.0),
            ("s_lo", self.interval.0),
            ("s_hi", self.interval.1),
            ("measured_frequencies", self.measured.len() as f64),
            ("omega_min", m(|x| x.omega, self.measured.first())),
            ("omega_max", m(|x| x.omega, self.measured.last())),
            ("paper_relative_error", PAPER_RELATIVE_ERROR),
        ];
        let mut out = String::from("key,value\n");
        for (k, v) in rows {
            out.push_str(&format!("{k},{}\n", crate::figure::num(v)));
        }
        out
    }

    /// [`Self::paper_table`] as CSV, full precision.
    pub fn paper_csv(&self) -> String {
        let mut out = String::from("unit,s,omega_paper,kappa,gamma0,kappa2,paper_kappa,paper_gamma0,extrapolated\n");
        for (name, scale) in self.shown_scales() {
            for ((w, k, g, k2, ex), p) in self.at_paper(scale).into_iter().zip(PAPER) {
                let n = crate::figure::num;
                out.push_str(&format!(
                    "{},{},{},{},{},{},{},{},{ex}\n",
                    crate::figure::csv_field(&name),
                    n(scale),
                    n(w),
                    n(k),
                    n(g),
                    n(k2),
                    n(p.1),
                    n(p.2)
                ));
            }
        }
        out
    }

    /// [`Self::conventions_table`] as CSV, full precision.
    pub fn conventions_csv(&self) -> String {
        let mut out = String::from("convention,s,s_std,chi2\n");
        for c in &self.conventions {
            let chi2 = if c.s >= SCAN.0 && c.s <= SCAN.1 {
                misfit(&self.measured, c.s).map_or(f64::NAN, |m| m.0)
            } else {
                f64::NAN
            };
            let n = crate::figure::num;
            out.push_str(&format!("{},{},{},{}\n", crate::figure::csv_field(&c.name), n(c.s), n(c.s_std), n(chi2)));
        }
        out
    }

    /// The four CSV tables, by their path in a report.
    pub fn csvs(&self) -> Vec<(&'static str, String)> {
        vec![
            ("tables/reconcile_summary.csv", self.summary_csv()),
            ("tables/reconcile_scan.csv", self.curve_csv()),
            ("tables/reconcile_paper.csv", self.paper_csv()),
            ("tables/reconcile_conventions.csv", self.conventions_csv()),
        ]
    }

    /// The scan as CSV: `s,chi2,extrapolated`.
    pub fn curve_csv(&self) -> String {
        let mut out = String::from("s,chi2,paper_points_extrapolated\n");
        for (s, c, e) in &self.curve {
            out.push_str(&format!("{},{},{e}\n", crate::figure::num(*s), crate::figure::num(*c)));
        }
        out
    }

    /// Fig. 9: (a) the misfit against `s` with the conventions marked, (b) `kappa(omega)` and
    /// (c) `gamma0(omega)` in the shown units, with the paper's points.
    pub fn figure(&self) -> Figure {
        let mut a = Panel::new("(a) misfit to the paper", "s = c_d(paper) / c_d(relaxed)", "χ²");
        a.zero_line = false;
        let (xs, ys): (Vec<f64>, Vec<f64>) = self.curve.iter().map(|c| (c.0, c.1)).unzip();
        let top = ys.iter().copied().filter(|y| y.is_finite()).fold(0.0, f64::max);
        a.series.push(Series::line("χ²(s)", Colour::BLUE, Dash::Solid, xs, ys));
        let colours = [Colour::ORANGE, Colour::GREEN, Colour::RED, Colour::PURPLE, Colour::GREY];
        for (c, colour) in self.conventions.iter().filter(|c| c.s >= SCAN.0 && c.s <= SCAN.1).zip(colours) {
            a.series
                .push(Series::line(c.name.clone(), colour, Dash::Dashed, vec![c.s, c.s], vec![0.0, top]));
        }
        a.series.push(Series::points(
            format!("s* = {:.3}", self.best.0),
            Colour::BLACK,
            Marker::Star,
            vec![self.best.0],
            vec![self.best.1],
            None,
        ));
        let mut b = Panel::new("(b) κ in the paper's unit", "ω (paper's unit) = ω / s", "κ");
        let mut c = Panel::new("(c) γ₀ in the paper's unit", "ω (paper's unit) = ω / s", "γ₀");
        for ((name, scale), (colour, marker)) in self.shown_scales().into_iter().zip([
            (Colour::BLUE, Marker::Circle),
            (Colour::ORANGE, Marker::Square),
            (Colour::GREEN, Marker::Triangle),
        ]) {
            let w: Vec<f64> = self.measured.iter().map(|m| m.omega / scale).collect();
            let kappa: Vec<f64> = self.measured.iter().zip(&w).map(|(m, w)| (m.q * m.q - w * w).max(0.0).sqrt()).collect();
            let gamma0: Vec<f64> = self.measured.iter().zip(&w).map(|(m, w)| m.damping / w).collect();
            let gamma0_err: Vec<f64> = self.measured.iter().zip(&w).map(|(m, w)| m.damping_err / w).collect();
            b.series.push(Series::points(name.clone(), colour, marker, w.clone(), kappa, None));
            c.series.push(Series::points(name, colour, marker, w, gamma0, Some(gamma0_err)));
        }
        let (pw, pk, pg): (Vec<f64>, Vec<f64>, Vec<f64>) = (PAPER.map(|p| p.0).to_vec(), PAPER.map(|p| p.1).to_vec(), PAPER.map(|p| p.2).to_vec());
        b.series
            .push(Series::points("paper (its fits)", Colour::BLACK, Marker::Star, pw.clone(), pk, None));
        c.series.push(Series::points("paper (its fits)", Colour::BLACK, Marker::Star, pw, pg, None));
        c.legend = crate::figure::LegendAt::Hidden;
        Figure {
            id: "fig9_reconciling_scale".into(),
            number: "9".into(),
            title: "The scale of c_d that reconciles the paper".into(),
            caption: format!(
                "If the paper's c_d was s times the relaxed one used here, its frequency labels are ω / s of the same drives, and the profiles (which fix q and γ₀ω, not κ and γ₀ separately) give κ = √(q² − (ω/s)²) and γ₀ = γ₀ω / (ω/s). (a) χ² of the paper's κ and γ₀ at ω = 1.90, 4.44, 6.34 (as q and γ₀ω, with an assumed {:.0}% uncertainty) against the measured ensemble means (exact model, κ² free, standard errors), interpolated to the label s ω (extrapolated linearly beyond the measured frequencies); dashed lines: known conventions; star: the best s. (b), (c) κ and γ₀ of every measured frequency in the unit s = 1, the affine one and s*, with the paper's points (stars); κ is drawn as 0 where κ² < 0.",
                100.0 * PAPER_RELATIVE_ERROR
            ),
            panels: vec![a, b, c],
        }
    }
}

/// A convention whose `s` is the mean of per-configuration values (`values` not empty).
fn convention(name: &str, values: &[f64]) -> Convention {
    let n = values.len() as f64;
    let mean = values.iter().sum::<f64>() / n;
    let std = if values.len() > 1 {
        (values.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (n - 1.0)).sqrt()
    } else {
        f64::NAN
    };
    Convention {
        name: name.into(),
        s: mean,
        s_std: std,
    }
}

/// The conventions that need no measurement beyond the store's tasks and packings: the affine
/// moduli (per packing), `r_out - r_in` as the length of `t_c`, `omega` in cycles, the shear
/// speed, and the profile-only reference `kappa = omega` (`s = sqrt 2` for an unscreened wave).
pub fn conventions(affine_ratios: &[f64], r_out_over_gap: &[f64], shear_over_dilatational: &[f64]) -> Vec<Convention> {
    let mut out = Vec::new();
    let mut push = |name: &str, v: &[f64]| {
        if !v.is_empty() {
            out.push(convention(name, v));
        }
    };
    push("affine (Born) moduli", affine_ratios);
    push("t_c = (r_out − r_in) / c_d", r_out_over_gap);
    push("shear speed c_s for c_d", shear_over_dilatational);
    out.push(Convention {
        name: "ω in cycles (Ω / 2π for Ω)".into(),
        s: 2.0 * std::f64::consts::PI,
        s_std: f64::NAN,
    });
    out.push(Convention {
        name: "reference: an unscreened wave read as κ = ω (q = √2 ω)".into(),
        s: std::f64::consts::SQRT_2,
        s_std: f64::NAN,
    });
    out
}

/// What the conventions are computed from, per configuration (packing id): the affine over
/// the relaxed `c_d`, `r_out / (r_out - r_in)`, and the shear over the dilatational speed.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct ConventionInputs {
    affine: BTreeMap<String, f64>,
    annulus: BTreeMap<String, f64>,
    gap: BTreeMap<String, f64>,
    shear: BTreeMap<String, f64>,
}

impl ConventionInputs {
    /// Adds a store's packings (a packing file that cannot be read leaves its configuration
    /// out) and finished tasks.
    pub fn add(&mut self, store: &StoreContents, results_dir: &Path) {
        for p in &store.graph.packings {
            let Ok((rec, _, _)) = read_packing(packing_path(results_dir, &p.id)) else {
                continue;
            };
            let u = &rec.units;
            if u.source == "measured" {
                if let Some(a) = &u.affine {
                    self.affine.insert(p.id.clone(), a.c_d / u.c_d);
                }
                if let Some(a) = &u.annulus {
                    self.annulus.insert(p.id.clone(), a.c_d / u.c_d);
                }
                self.shear.insert(p.id.clone(), (u.mu / (u.lambda + 2.0 * u.mu)).sqrt());
            }
        }
        for t in store.done() {
            let r = &t.done().expect("done").result;
            self.gap.insert(t.task.packing_id.clone(), r.r_out / (r.r_out - r.r_in_ref));
        }
    }

    /// The conventions.
    pub fn conventions(&self) -> Vec<Convention> {
        let values = |m: &BTreeMap<String, f64>| m.values().copied().filter(|v| v.is_finite()).collect::<Vec<f64>>();
        let mut c = conventions(&values(&self.affine), &values(&self.gap), &values(&self.shear));
        let annulus = values(&self.annulus);
        if !annulus.is_empty() {
            c.insert(1, convention("annulus' own static moduli", &annulus));
        }
        c
    }
}

/// The reconciliation of a store's own points, with the conventions its packings and results
/// give.
pub fn from_store(store: &StoreContents, results_dir: &Path, points: &[PointWavenumber]) -> Option<Reconciliation> {
    let mut inputs = ConventionInputs::default();
    inputs.add(store, results_dir);
    reconcile(Measured::from_points(points), inputs.conventions())
}

/// Measured points of several stores merged in `omega` order (a frequency already present is
/// taken from the first store that has it).
pub fn merge(sets: Vec<Vec<Measured>>) -> Vec<Measured> {
    let mut all: Vec<Measured> = Vec::new();
    for set in sets {
        for m in set {
            if !all.iter().any(|a| a.omega == m.omega) {
                all.push(m);
            }
        }
    }
    all.sort_by(|a, b| a.omega.total_cmp(&b.omega));
    all
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Measured curves that are the paper's own invariants placed at kappa's labels
    /// `s0 omega_p` (and continued smoothly): the scan must find `s0` and, in that unit, the
    /// paper's kappa and gamma0.
    #[test]
    fn the_paper_seen_in_a_unit_s0_times_too_slow_is_found_at_s0() {
        let s0 = 1.37;
        let measured: Vec<Measured> = PAPER
            .iter()
            .map(|&p| {
                let (q, _, d, _) = paper_invariants(p);
                Measured {
                    omega: s0 * p.0,
                    q,
                    q_err: 0.01 * q,
                    damping: d,
                    damping_err: 0.01 * d,
                }
            })
            .collect();
        let r = reconcile(measured, conventions(&[1.2, 1.22], &[1.07], &[0.37])).unwrap();
        assert!((r.best.0 - s0).abs() <= SCAN.2, "s* = {}", r.best.0);
        assert!(r.best.1 < 1e-3, "chi2 {}", r.best.1);
        assert!(r.interval.0 <= r.best.0 && r.best.0 <= r.interval.1 && r.interval.1 - r.interval.0 < 0.2);
        for ((w, k, g, _, ex), p) in r.at_paper(s0).into_iter().zip(PAPER) {
            assert!((k - p.1).abs() < 1e-9 && (g - p.2).abs() < 1e-9 && !ex, "at {w}: kappa {k} gamma0 {g}");
        }
        // Away from s0 the misfit grows on both sides.
        assert!(misfit(&r.measured, s0 - 0.2).unwrap().0 > 1.0 && misfit(&r.measured, s0 + 0.2).unwrap().0 > 1.0);
        let c = &r.conventions[0];
        assert!((c.s - 1.21).abs() < 1e-12 && (c.s_std - 0.02f64.hypot(0.0) / 2f64.sqrt()).abs() < 1e-12);
    }

    #[test]
    fn labels_beyond_the_measured_ones_are_extrapolated_and_say_so() {
        let m = [
            Measured {
                omega: 1.0,
                q: 1.0,
                q_err: 0.1,
                damping: 1.0,
                damping_err: 0.1,
            },
            Measured {
                omega: 2.0,
                q: 2.2,
                q_err: 0.1,
                damping: 2.0,
                damping_err: 0.2,
            },
        ];
        let at = at_label(&m, 3.0).unwrap();
        assert!(at.extrapolated);
        assert!((at.value.q - 3.4).abs() < 1e-12 && (at.value.damping_err - 0.2).abs() < 1e-12);
        let inside = at_label(&m, 1.5).unwrap();
        assert!(!inside.extrapolated && (inside.value.q - 1.6).abs() < 1e-12);
        assert!(at_label(&m[..1], 1.0).is_none());
    }
}
