//! The figures of the run: measured profiles against the fitted theory (paper Fig. 4),
//! `kappa(omega)` and `gamma0(omega)` (Fig. 5), the azimuthal (Fig. 6) and `2 omega` (Fig. 7)
//! components against the radial fundamental.

use kappa_analysis::{ModelKind, ModelParams, even_chi, theory_profile};
use kappa_store::records::{BandSeries, FitRecord};
use {
    kappa_analysis::{Stat, Trend},
    kappa_store::{Summary, TrendSeries},
};

use crate::figure::{Colour, Dash, Figure, LegendAt, Marker, Panel, Series};
use crate::store::{StoreContents, TaskEntry};
use crate::theory::{CHI, PAPER};
use crate::wavenumber::PointWavenumber;

/// Styles of the frequencies of Fig. 4, as in the paper: points, then the fitted line's colour.
const FIG4_STYLE: [(Colour, Marker, Colour); 5] = [
    (Colour::GREEN, Marker::Circle, Colour::GREEN),
    (Colour::RED, Marker::Square, Colour::ORANGE),
    (Colour::BLUE, Marker::Diamond, Colour::LIGHT_BLUE),
    (Colour::PURPLE, Marker::Triangle, Colour::PURPLE),
    (Colour::BROWN, Marker::Star, Colour::BROWN),
];

/// How the figures draw a fitted model: its points' colour and marker, its line's dash, and on
/// which side of the others its points stand at one omega (a multiple of the figure's shift).
#[derive(Clone, Copy)]
struct ModelStyle {
    colour: Colour,
    marker: Marker,
    dash: Dash,
    side: f64,
}

/// Each model's style, in one place (Figs. 4 and 5 draw the fitted ones): the exact model in blue
/// circles and solid lines, the closed form in orange squares and dashed lines; elastic, which
/// no task fits, has one so that every model does.
fn model_style(kind: ModelKind) -> ModelStyle {
    let style = |colour, marker, dash, side| ModelStyle { colour, marker, dash, side };
    match kind {
        ModelKind::Exact => style(Colour::BLUE, Marker::Circle, Dash::Solid, -1.0),
        ModelKind::Closed => style(Colour::ORANGE, Marker::Square, Dash::Dashed, 1.0),
        ModelKind::Elastic => style(Colour::GREEN, Marker::Diamond, Dash::Dotted, 0.0),
    }
}

/// Points of a fitted curve.
const CURVE_POINTS: usize = 201;

/// The completed task that stands for a frequency: the lowest seed with profiles and fits.
pub fn representative(store: &StoreContents, omega: f64) -> Option<&TaskEntry> {
    store
        .done()
        .filter(|t| t.task.omega == omega && t.task.axes.is_empty())
        .filter(|t| t.done().is_some_and(|r| r.result.profiles.is_some()))
        .min_by_key(|t| t.task.seed)
}

/// The frequencies with a representative task, in increasing order.
pub fn measured_omegas(store: &StoreContents) -> Vec<f64> {
    let mut w: Vec<f64> = store
        .summary
        .points
        .iter()
        .filter(|p| p.axes.is_empty())
        .map(|p| p.omega)
        .filter(|&w| representative(store, w).is_some())
        .collect();
    w.sort_by(f64::total_cmp);
    w.dedup();
    w
}

/// Up to three frequencies for Fig. 4: those nearest the paper's, else all there are (at
/// least three when the sweep has them).
pub fn fig4_omegas(available: &[f64]) -> Vec<f64> {
    if available.len() <= 3 {
        return available.to_vec();
    }
    let mut chosen: Vec<f64> = Vec::new();
    for (target, _, _) in PAPER {
        if let Some(&w) = available
            .iter()
            .filter(|w| !chosen.contains(w))
            .min_by(|a, b| (*a - target).abs().total_cmp(&(*b - target).abs()))
        {
            chosen.push(w);
        }
    }
    chosen.sort_by(f64::total_cmp);
    chosen
}

/// A fitted curve: `chi`, `g`, `f`.
type Curve = (Vec<f64>, Vec<f64>, Vec<f64>);

/// The fitted curve of a fit record, or why there is none.
fn fit_curve(fit: &FitRecord, omega: f64) -> Result<Curve, String> {
    let model: ModelKind = fit.model.parse().map_err(|e| format!("{e}"))?;
    let p = ModelParams {
        omega,
        kappa: fit.kappa,
        gamma0: fit.gamma0,
        eps: fit.eps,
        chi_in: fit.chi_in,
        delta1: fit.delta1,
        delta2: fit.delta2,
    };
    let chi = even_chi(fit.chi_in, CURVE_POINTS).map_err(|e| e.to_string())?;
    let t = theory_profile(model, &p, &chi).map_err(|e| e.to_string())?;
    Ok((t.chi, t.g, t.f))
}

fn fit_of<'a>(t: &'a TaskEntry, model: &str) -> Option<&'a FitRecord> {
    t.done()?.result.fits.iter().find(|f| f.model == model)
}

fn f2(v: f64) -> String {
    if v.is_finite() { format!("{v:.2}") } else { "–".into() }
}

/// Paper Fig. 4: measured `g`, `f` with the exact-model fits (solid) and the closed form (dashed).
pub fn fig4(store: &StoreContents) -> Figure {
    let omegas = fig4_omegas(&measured_omegas(store));
    let mut g = Panel::new("(a) g_ω(χ)", CHI, "g_ω(χ)");
    let mut f = Panel::new("(b) f_ω(χ)", CHI, "f_ω(χ)");
    let mut notes = Vec::new();
    let mut described = Vec::new();
    for (k, &omega) in omegas.iter().enumerate() {
        let Some(t) = representative(store, omega) else { continue };
        let Some(prof) = t.done().and_then(|r| r.result.profiles.as_ref()) else {
            continue;
        };
        let (pc, marker, lc) = FIG4_STYLE[k % FIG4_STYLE.len()];
        let r = &prof.radial;
        let tag = format!("ω = {omega:.2}");
        g.series
            .push(Series::points(tag.clone(), pc, marker, prof.chi.clone(), r.g.clone(), Some(r.g_err.clone())));
        f.series
            .push(Series::points(tag.clone(), pc, marker, prof.chi.clone(), r.f.clone(), Some(r.f_err.clone())));
        let mut fitted = Vec::new();
        for kind in ModelKind::FITTED {
            let (model, dash) = (kind.name(), model_style(kind).dash);
            let Some(fit) = fit_of(t, model) else {
                notes.push(format!("ω = {omega:.2}: no {model} fit recorded"));
                continue;
            };
            match fit_curve(fit, omega) {
                Ok((chi, cg, cf)) => {
                    // Unlabelled: the colour is the points', the dash the model's (keys below).
                    g.series.push(Series::line("", lc, dash, chi.clone(), cg));
                    f.series.push(Series::line("", lc, dash, chi, cf));
                    fitted.push(format!("{model} κ = {}, γ₀ = {}, χ²/dof = {}", f2(fit.kappa), f2(fit.gamma0), f2(fit.chi2_dof)));
                }
                Err(e) => notes.push(format!("ω = {omega:.2}: no {model} curve ({e})")),
            }
        }
        described.push(format!(
            "ω = {omega:.2} (seed {}; {} {}; {})",
            t.task.seed,
            pc_name(pc),
            marker.name(),
            fitted.join("; ")
        ));
    }
    // One legend for both panels, on the one with more room.
    g.legend = LegendAt::Hidden;
    if !described.is_empty() {
        f.series.push(Series::key("exact-model fit", Colour::GREY, Dash::Solid));
        f.series.push(Series::key("closed-form fit", Colour::GREY, Dash::Dashed));
    }
    if let Some(x) = omegas
        .first()
        .and_then(|w| representative(store, *w))
        .and_then(|t| t.done())
        .and_then(|r| r.result.profiles.as_ref())
        .and_then(|p| p.chi_lo.first())
    {
        g.x_range = Some((*x, 1.0));
        f.x_range = Some((*x, 1.0));
    }
    let mut caption = String::from(
        "Measured radial profiles (points: lock-in amplitudes of one configuration per frequency, the lowest seed; error bars: their standard errors) against the fitted screening theory: the exact solution with χ-dependent γ (solid lines) and the paper's closed form (dashed), each with its own fitted κ and γ₀ and in the colour of its frequency's points (the paper's: green, orange, light blue); δ₁, δ₂ from the first band. The legend in (b) holds for both panels. ",
    );
    if described.is_empty() {
        caption.push_str("No task has finished yet.");
    } else {
        caption.push_str(&described.join(". "));
        caption.push('.');
    }
    if omegas.len() < 3 && !omegas.is_empty() {
        caption.push_str(&format!(
            " The sweep has {} measured frequenc{} (the paper shows three).",
            omegas.len(),
            if omegas.len() == 1 { "y" } else { "ies" }
        ));
    }
    for n in notes {
        caption.push_str(&format!(" {n}."));
    }
    Figure {
        id: "fig4_measured_vs_fit".into(),
        number: "4".into(),
        title: "Measured profiles against the fitted theory".into(),
        caption,
        panels: vec![g, f],
    }
}

fn pc_name(c: Colour) -> &'static str {
    match c {
        Colour::GREEN => "green",
        Colour::RED => "red",
        Colour::BLUE => "blue",
        Colour::PURPLE => "purple",
        Colour::BROWN => "brown",
        _ => "coloured",
    }
}

fn stat_series(summary: &Summary, model: &str, pick: fn(&kappa_store::ModelStats) -> &Stat) -> (Vec<f64>, Vec<f64>, Vec<f64>) {
    let (mut x, mut y, mut e) = (Vec::new(), Vec::new(), Vec::new());
    for p in summary.points.iter().filter(|p| p.axes.is_empty()) {
        if let Some(m) = p.models.get(model) {
            let s = pick(m);
            x.push(p.omega);
            y.push(s.mean);
            e.push(s.std);
        }
    }
    (x, y, e)
}

/// Paper Fig. 5, the report's first figure: `kappa(omega)`, `gamma0(omega)` per model with the
/// linear trends and the paper's values, and (c) `q / omega` of the refits with ensemble errors
/// (`waves`), which holds the sign of `kappa^2` that the bounded fits cannot show.
pub fn fig5(store: &StoreContents, waves: &[PointWavenumber]) -> Figure {
    let summary = &store.summary;
    let w_max = summary.points.iter().map(|p| p.omega).fold(PAPER[2].0, f64::max);
    let x_range = (0.0, w_max * 1.08);
    // The two models' points are drawn a little apart in omega so that their error bars show.
    let shift = 0.012 * w_max;
    let mut panels = Vec::new();
    let mut trend_text = Vec::new();
    for (title, ylab, pick, trend, paper_idx) in [
        (
            "(a) κ(ω)",
            "κ",
            (|m: &kappa_store::ModelStats| &m.kappa) as fn(&_) -> &Stat,
            (|t: &TrendSeries| &t.kappa) as fn(&TrendSeries) -> &Trend,
            1usize,
        ),
        ("(b) γ₀(ω)", "γ₀", |m: &kappa_store::ModelStats| &m.gamma0, |t: &TrendSeries| &t.gamma0, 2usize),
    ] {
        let mut p = Panel::new(title, "ω = Ω t_c", ylab);
        p.x_range = Some(x_range);
        for kind in ModelKind::FITTED {
            let (model, name) = (kind.name(), kind.label());
            let ModelStyle { colour, marker, dash, side } = model_style(kind);
            let dx = side * shift;
            let (x, y, e) = stat_series(summary, model, pick);
            p.series
                .push(Series::points(format!("{name}, mean ± std"), colour, marker, x, y, Some(e)).shifted(dx));
            // Fig. 5 is the plain omega series (points without further axes).
            if let Some(t) = summary.plain_trend(model).map(trend).filter(|t| t.is_fitted()) {
                let xs = vec![0.0, x_range.1];
                let ys = xs.iter().map(|w| t.intercept + t.slope * w).collect();
                p.series.push(Series::line(format!("{name}: linear fit"), colour, dash, xs, ys));
                trend_text.push(format!(
                    "{ylab} ({name}) = ({:.3} ± {:.3}) + ({:.3} ± {:.3}) ω over {} frequencies",
                    t.intercept, t.intercept_err, t.slope, t.slope_err, t.points
                ));
            }
        }
        let (px, py): (Vec<f64>, Vec<f64>) = PAPER.iter().map(|r| (r.0, if paper_idx == 1 { r.1 } else { r.2 })).unzip();
        p.series.push(Series::points("paper (its fits)", Colour::BLACK, Marker::Star, px, py, None));
        panels.push(p);
    }
    let mut q = Panel::new("(c) q / ω", "ω = Ω t_c", "q / ω = √(κ² + ω²) / ω");
    q.x_range = Some(x_range);
    for kind in ModelKind::FITTED {
        let ModelStyle { colour, marker, side, .. } = model_style(kind);
        let dx = side * shift;
        let (mut x, mut y, mut e) = (Vec::new(), Vec::new(), Vec::new());
        for w in waves.iter().filter(|w| w.model == kind.name() && w.axes.is_empty()) {
            x.push(w.omega);
            y.push(w.q_over_omega.mean);
            e.push(w.q_over_omega.std);
        }
        q.series
            .push(Series::points(format!("{}, mean ± std", kind.label()), colour, marker, x, y, Some(e)).shifted(dx));
    }
    q.series
        .push(Series::line("κ = 0", Colour::BLACK, Dash::Dashed, vec![0.0, x_range.1], vec![1.0, 1.0]));
    let (px, py): (Vec<f64>, Vec<f64>) = PAPER.iter().map(|(w, k, _)| (*w, (k * k + w * w).sqrt() / w)).unzip();
    q.series.push(Series::points("paper (its fits)", Colour::BLACK, Marker::Star, px, py, None));
    panels.push(q);
    let mut caption = String::from(
        "The frequency dependence of (a) the screening parameter κ and (b) the damping prefactor γ₀, fitted per configuration and averaged over the configurations done at each ω (points; error bars: the standard deviation over configurations, the paper's error bars; none where one configuration is done). Blue circles: the exact model; orange squares: the closed form (drawn ±1.2% of the largest ω apart for legibility; the data file holds the true ω). Lines: weighted linear fits (solid exact, dashed closed form). Black stars: the paper's values at ω = 1.90, 4.44, 6.34 (κ = 1.8, 4.5, 6.5; γ₀ = 0.75, 0.9, 1.0), fitted with its closed form. (c) The wavenumber q = √(κ² + ω²) over ω, from each profile refitted with a free wavenumber and band errors from the spread over the configurations (Fig. 8): 1 (dashed) is an unscreened wave at the measured c_d, below it κ² < 0, which the fits of (a) report as κ = 0; the paper's fits give the stars. ",
    );
    if trend_text.is_empty() {
        caption.push_str("No linear fit yet: it needs at least three frequencies with results.");
    } else {
        caption.push_str(&trend_text.join("; "));
        caption.push('.');
    }
    Figure {
        id: "fig5_kappa_gamma0".into(),
        number: "5".into(),
        title: "κ(ω), γ₀(ω) and q / ω".into(),
        caption,
        panels,
    }
}

/// What a component figure compares with the radial fundamental.
struct Component {
    id: &'static str,
    number: &'static str,
    title: &'static str,
    /// The compared series of a profile record.
    series: fn(&kappa_store::records::ProfileRecord) -> &BandSeries,
    /// The amplitude ratio the task recorded for it.
    ratio: fn(&kappa_store::records::TaskResult) -> f64,
    /// Its name in legends: `g_ω (azimuthal)` is `("azimuthal", "ω")`.
    name: (&'static str, &'static str),
    style: (Colour, Marker),
    radial_style: (Colour, Marker),
    what: &'static str,
}

fn component_figure(store: &StoreContents, c: &Component) -> Figure {
    let mut g = Panel::new("(a) g(χ)", CHI, "g(χ)");
    let mut f = Panel::new("(b) f(χ)", CHI, "f(χ)");
    let found = measured_omegas(store).last().copied().and_then(|w| {
        let t = representative(store, w)?;
        let r = t.done()?;
        Some((w, t.task.seed, r, r.result.profiles.as_ref()?))
    });
    let caption = match found {
        Some((omega, seed, r, prof)) => {
            let o = (c.series)(prof);
            // The radial fundamental first, then the compared series, each in both panels.
            for ((part, harmonic), (colour, marker), s) in [(("radial", "ω"), c.radial_style, &prof.radial), (c.name, c.style, o)] {
                let label = |component: &str| format!("{component}_{harmonic} ({part})");
                g.series
                    .push(Series::points(label("g"), colour, marker, prof.chi.clone(), s.g.clone(), Some(s.g_err.clone())));
                f.series
                    .push(Series::points(label("f"), colour, marker, prof.chi.clone(), s.f.clone(), Some(s.f_err.clone())));
            }
            if let Some(lo) = prof.chi_lo.first() {
                g.x_range = Some((*lo, 1.0));
                f.x_range = Some((*lo, 1.0));
            }
            format!(
                "{}, at the largest measured frequency, ω = {omega:.2} (seed {seed}; the paper shows ω = 6.34): (a) g, (b) f. Error bars: lock-in standard errors. The task's amplitude ratio over the bands is {:.3}.",
                c.what,
                (c.ratio)(&r.result)
            )
        }
        None => format!("{}: no task has finished yet.", c.what),
    };
    Figure {
        id: c.id.into(),
        number: c.number.into(),
        title: c.title.into(),
        caption,
        panels: vec![g, f],
    }
}

/// Paper Fig. 6: azimuthal against radial amplitudes.
pub fn fig6(store: &StoreContents) -> Figure {
    component_figure(
        store,
        &Component {
            id: "fig6_azimuthal",
            number: "6",
            title: "Azimuthal against radial response",
            series: |p| &p.azimuthal,
            ratio: |r| r.azimuthal_ratio,
            name: ("azimuthal", "ω"),
            style: (Colour::BLUE, Marker::Circle),
            radial_style: (Colour::GREEN, Marker::Square),
            what: "The azimuthal part of the displacement at the drive frequency (blue circles) against the radial part (green squares, the radial functions of Fig. 4)",
        },
    )
}

/// Paper Fig. 7: the `2 omega` harmonic against the fundamental.
pub fn fig7(store: &StoreContents) -> Figure {
    component_figure(
        store,
        &Component {
            id: "fig7_harmonic",
            number: "7",
            title: "The 2ω harmonic against the fundamental",
            series: |p| &p.radial_2w,
            ratio: |r| r.harmonic_ratio,
            name: ("radial", "2ω"),
            style: (Colour::ORANGE, Marker::Triangle),
            radial_style: (Colour::BLUE, Marker::Circle),
            what: "The radial displacement at twice the drive frequency (orange triangles) against the fundamental (blue circles, the radial functions of Fig. 4)",
        },
    )
}
