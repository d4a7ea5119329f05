//! The theory figures (paper Figs. 1–3), computed by kappa's own models, and the comparison
//! of the paper's closed form with the exact solution of the boundary-value problem (new).
//!
//! The paper does not state `chi_in` for these figures; its annulus (`r0 = 4`, N = 10 000
//! disks) has `chi_in` about 0.06. The figures here use `chi_in = 0.1`, the round value, which
//! leaves the shapes unchanged and is stated in every caption.

use kappa_analysis::{ModelKind, ModelParams, TheoryProfile, even_chi, theory_profile};

use crate::error::ReportError;
use crate::figure::{Colour, Dash, Figure, Panel, Series};

/// Inner boundary of the theory figures.
pub const CHI_IN: f64 = 0.1;
/// Drive amplitude `delta_chi = delta / r_out` (paper Figs. 2–3).
pub const DELTA_CHI: f64 = 0.3;
/// Dissipation prefactor `gamma0` (paper Figs. 2–3).
pub const GAMMA0: f64 = 1.0;
/// Dissipation exponent `eps` (paper Figs. 2–3).
pub const EPS: f64 = 0.5;
/// Points per curve.
const POINTS: usize = 301;

/// `chi` axis label.
pub const CHI: &str = "χ = r / r_out";

/// The paper's fits (its Figs. 4 and 5): `(omega, kappa, gamma0)`.
pub const PAPER: [(f64, f64, f64); 3] = [(1.90, 1.8, 0.75), (4.44, 4.5, 0.9), (6.34, 6.5, 1.0)];

fn params(omega: f64, kappa: f64) -> ModelParams {
    ModelParams {
        omega,
        kappa,
        gamma0: GAMMA0,
        eps: EPS,
        chi_in: CHI_IN,
        delta1: DELTA_CHI,
        delta2: 0.0,
    }
}

fn profile(model: ModelKind, p: &ModelParams) -> Result<TheoryProfile, ReportError> {
    let chi = even_chi(p.chi_in, POINTS).map_err(|source| ReportError::Theory {
        what: "chi grid".into(),
        source,
    })?;
    theory_profile(model, p, &chi).map_err(|source| ReportError::Theory {
        what: format!("{} model at ω = {}, κ = {}", model.name(), p.omega, p.kappa),
        source,
    })
}

/// A curve of the paper's figures: its parameters and the style the paper gives it.
#[derive(Debug, Clone, Copy)]
pub struct Curve {
    /// Frequency.
    pub omega: f64,
    /// Screening.
    pub kappa: f64,
    /// Colour.
    pub colour: Colour,
    /// Dash.
    pub dash: Dash,
}

/// Paper Fig. 2: `kappa = 3, 5, 7` at `omega = 1.5`.
pub const FIG2: [Curve; 3] = [
    Curve {
        omega: 1.5,
        kappa: 3.0,
        colour: Colour::GREEN,
        dash: Dash::DotDashed,
    },
    Curve {
        omega: 1.5,
        kappa: 5.0,
        colour: Colour::RED,
        dash: Dash::Dashed,
    },
    Curve {
        omega: 1.5,
        kappa: 7.0,
        colour: Colour::BLUE,
        dash: Dash::Solid,
    },
];

/// Paper Fig. 3: `omega = 1.5, 5, 7.5` at `kappa = 7`.
pub const FIG3: [Curve; 3] = [
    Curve {
        omega: 1.5,
        kappa: 7.0,
        colour: Colour::DARK_BLUE,
        dash: Dash::Solid,
    },
    Curve {
        omega: 5.0,
        kappa: 7.0,
        colour: Colour::LIGHT_BLUE,
        dash: Dash::Dashed,
    },
    Curve {
        omega: 7.5,
        kappa: 7.0,
        colour: Colour::CYAN,
        dash: Dash::DotDashed,
    },
];

fn common() -> String {
    format!("γ₀ = {GAMMA0}, ε = {EPS}, δ_χ = {DELTA_CHI}, χ_in = {CHI_IN} (the paper's annulus has χ_in ≈ 0.06; 0.1 is used here)")
}

/// Paper Fig. 1: the elastic `f_omega(chi)` for `omega = 1.5, 5, 7.5`.
pub fn fig1() -> Result<Figure, ReportError> {
    let mut panel = Panel::new("Elastic f_ω(χ)", CHI, "f_ω(χ)");
    for (omega, colour, dash) in [
        (1.5, Colour::GREEN, Dash::DotDashed),
        (5.0, Colour::RED, Dash::Dashed),
        (7.5, Colour::BLUE, Dash::Solid),
    ] {
        let p = profile(ModelKind::Elastic, &params(omega, 0.0))?;
        panel.series.push(Series::line(format!("ω = {omega}"), colour, dash, p.chi, p.f));
    }
    Ok(Figure {
        id: "fig1_elastic".into(),
        number: "1".into(),
        title: "Purely elastic response".into(),
        caption: format!(
            "The purely elastic f_ω(χ) (paper Eq. bessel3; κ = 0, γ = 0) for ω = 1.5, 5, 7.5 (dot-dashed green, dashed red, solid blue, as in the paper). f(χ_in) = −δ_χ, f(1) = 0; δ_χ = {DELTA_CHI}, χ_in = {CHI_IN}."
        ),
        panels: vec![panel],
    })
}

fn screened(id: &str, number: &str, title: &str, curves: &[Curve], label: impl Fn(&Curve) -> String, caption: String) -> Result<Figure, ReportError> {
    let mut g = Panel::new("(a) g_ω(χ)", CHI, "g_ω(χ)");
    let mut f = Panel::new("(b) f_ω(χ)", CHI, "f_ω(χ)");
    for c in curves {
        let p = profile(ModelKind::Closed, &params(c.omega, c.kappa))?;
        g.series.push(Series::line(label(c), c.colour, c.dash, p.chi.clone(), p.g));
        f.series.push(Series::line(label(c), c.colour, c.dash, p.chi, p.f));
    }
    Ok(Figure {
        id: id.into(),
        number: number.into(),
        title: title.into(),
        caption,
        panels: vec![g, f],
    })
}

/// Paper Fig. 2.
pub fn fig2() -> Result<Figure, ReportError> {
    screened(
        "fig2_screened_kappa",
        "2",
        "Screened and damped profiles at ω = 1.5",
        &FIG2,
        |c| format!("κ = {}", c.kappa),
        format!(
            "(a) g_ω(χ) and (b) f_ω(χ) of the screening theory with dissipation (the paper's closed form) at ω = 1.5 for κ = 3, 5, 7 (dot-dashed green, dashed red, solid blue, as in the paper); {}.",
            common()
        ),
    )
}

/// Paper Fig. 3.
pub fn fig3() -> Result<Figure, ReportError> {
    screened(
        "fig3_screened_omega",
        "3",
        "Screened and damped profiles at κ = 7",
        &FIG3,
        |c| format!("ω = {}", c.omega),
        format!(
            "(a) g_ω(χ) and (b) f_ω(χ) of the screening theory (closed form) at κ = 7 for ω = 1.5 (solid dark blue, the same curve as in Fig. 2), 5 (dashed light blue) and 7.5 (dot-dashed cyan), as in the paper; {}.",
            common()
        ),
    )
}

/// The closed form's deviation from the exact solution for one parameter set.
#[derive(Debug, Clone, PartialEq)]
pub struct Deviation {
    /// Frequency.
    pub omega: f64,
    /// Screening.
    pub kappa: f64,
    /// `||z_closed - z_exact||_2 / ||z_exact||_2` over the grid.
    pub relative_l2: f64,
    /// `max |z_closed - z_exact| / max |z_exact|`.
    pub relative_max: f64,
}

/// New: `f`, `g` of the closed form minus the exact solution, for the curves of Figs. 2–3,
/// with the relative deviations.
pub fn fig_closed_vs_exact() -> Result<(Figure, Vec<Deviation>), ReportError> {
    let mut curves: Vec<Curve> = FIG2.to_vec();
    curves.extend(FIG3.iter().filter(|c| c.omega != 1.5).copied());
    let mut g = Panel::new("(a) g_closed − g_exact", CHI, "Δg_ω(χ)");
    let mut f = Panel::new("(b) f_closed − f_exact", CHI, "Δf_ω(χ)");
    let mut devs = Vec::new();
    for c in &curves {
        let p = params(c.omega, c.kappa);
        let closed = profile(ModelKind::Closed, &p)?;
        let exact = profile(ModelKind::Exact, &p)?;
        let dg: Vec<f64> = closed.g.iter().zip(&exact.g).map(|(a, b)| a - b).collect();
        let df: Vec<f64> = closed.f.iter().zip(&exact.f).map(|(a, b)| a - b).collect();
        let norm = |g: &[f64], f: &[f64]| g.iter().zip(f).map(|(g, f)| g * g + f * f).sum::<f64>().sqrt();
        let maxabs = |g: &[f64], f: &[f64]| g.iter().zip(f).map(|(g, f)| (g * g + f * f).sqrt()).fold(0.0, f64::max);
        devs.push(Deviation {
            omega: c.omega,
            kappa: c.kappa,
            relative_l2: norm(&dg, &df) / norm(&exact.g, &exact.f),
            relative_max: maxabs(&dg, &df) / maxabs(&exact.g, &exact.f),
        });
        let label = format!("ω = {}, κ = {}", c.omega, c.kappa);
        g.series.push(Series::line(label.clone(), c.colour, c.dash, exact.chi.clone(), dg));
        f.series.push(Series::line(label, c.colour, c.dash, exact.chi, df));
    }
    let fig = Figure {
        id: "fig3b_closed_vs_exact".into(),
        number: "3b".into(),
        title: "The paper's closed form against the exact solution (new)".into(),
        caption: format!(
            "The closed form z = G J₁(ζ(χ)) + H Y₁(ζ(χ)) solves the ODE only for constant γ; with γ(χ) = γ₀ (χ/χ_in)^ε it departs from the exact solution of the boundary-value problem. Shown: (a) g and (b) f of the closed form minus the exact solution for the curves of Figs. 2 and 3 (same colours and dashes); {}. Both satisfy the same boundary values, so the difference vanishes at χ_in and at 1.",
            common()
        ),
        panels: vec![g, f],
    };
    Ok((fig, devs))
}
