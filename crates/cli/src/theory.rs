//! `kappa theory`: a model's profile `f(chi)`, `g(chi)` at given points (docs/physics.md §8).

use anyhow::Context as _;
use clap::{Args, ValueEnum};
use kappa_analysis::theory::model::even_chi;
use kappa_analysis::{ModelKind, ModelParams, theory_profile};
use serde::Serialize;

use crate::exit::{Fail, Failure, failure};
use crate::output;

/// Output format of tables.
#[derive(ValueEnum, Debug, Clone, Copy, PartialEq, Eq)]
pub enum Format {
    /// Header `chi,f,g` and one row per point (readable by `kappa fit`).
    Csv,
    /// `{"chi": [...], "f": [...], "g": [...]}` plus the parameters.
    Json,
}

/// Theory profiles f(chi), g(chi) of the elastic, closed-form or exact model.
///
/// z = g + i f solves chi^2 z'' + chi z' + (chi^2 [kappa^2 + omega^2 + i gamma(chi) omega] - 1) z = 0
/// with z(chi_in) = delta2 - i delta1, z(1) = 0, gamma(chi) = gamma0 (chi / chi_in)^eps. All
/// quantities dimensionless (lengths in units of r_out). Flags a model does not use are ignored.
#[derive(Args, Debug)]
#[command(group(clap::ArgGroup::new("points_or_chi").required(true).args(["chi", "points"])))]
pub struct TheoryArgs {
    /// Model.
    #[arg(long, value_parser = crate::model_arg::any_model(), default_value = "exact")]
    model: ModelKind,
    /// Dimensionless drive frequency omega = Omega t_c (> 0).
    #[arg(long, value_name = "W")]
    omega: f64,
    /// Screening parameter kappa (>= 0; required by closed and exact).
    #[arg(long, value_name = "K")]
    kappa: Option<f64>,
    /// Dissipation prefactor gamma0 (>= 0; required by closed and exact).
    #[arg(long, value_name = "G")]
    gamma0: Option<f64>,
    /// Dissipation exponent eps in gamma(chi) = gamma0 (chi / chi_in)^eps.
    #[arg(long, default_value_t = 0.5, value_name = "E", allow_negative_numbers = true)]
    eps: f64,
    /// Inner boundary chi_in = r_in / r_out, in (0, 1).
    #[arg(long, value_name = "X")]
    chi_in: f64,
    /// delta1 = -f(chi_in) [r_out].
    #[arg(long, value_name = "D1", allow_negative_numbers = true)]
    delta1: f64,
    /// delta2 = g(chi_in) [r_out].
    #[arg(long, value_name = "D2", allow_negative_numbers = true)]
    delta2: f64,
    /// Comma-separated chi values (each > 0).
    #[arg(long, value_name = "X1,X2,...", value_delimiter = ',', num_args = 1)]
    chi: Option<Vec<f64>>,
    /// N >= 2 evenly spaced points from chi_in to 1.
    #[arg(long, value_name = "N")]
    points: Option<usize>,
    /// Output format.
    #[arg(long, value_enum, default_value_t = Format::Csv)]
    format: Format,
}

/// The JSON output: the model, its parameters (the analysis crate's `ModelParams`, flattened so
/// that its fields stand at the top level as before) and the profile.
#[derive(Serialize)]
struct TheoryOutput<'a> {
    model: &'static str,
    #[serde(flatten)]
    params: &'a ModelParams,
    chi: &'a [f64],
    f: &'a [f64],
    g: &'a [f64],
}

/// Largest |eps| accepted (the sweep file's `analysis.eps` range).
const MAX_EPS: f64 = 5.0;

/// Most points of one profile.
const MAX_POINTS: usize = 100_000;

/// Runs `kappa theory`.
pub fn run(a: &TheoryArgs) -> anyhow::Result<()> {
    let kind = a.model;
    let needed = |v: Option<f64>, flag: &str| match (v, kind) {
        (Some(v), _) => Ok(v),
        (None, ModelKind::Elastic) => Ok(0.0),
        (None, _) => Err(failure(
            Failure::Usage,
            format!("--{flag} is required by the {kind} model (it is ignored only by elastic)"),
        )),
    };
    // Beyond these the exact model's stiffness (gamma0 chi_in^-eps) makes the solver take
    // minutes or fail; the sweep file allows the same range of eps.
    if !(a.eps.is_finite() && a.eps.abs() <= MAX_EPS) {
        return Err(failure(Failure::Usage, format!("--eps {}: give an exponent in [-{MAX_EPS}, {MAX_EPS}]", a.eps)));
    }
    let kappa = needed(a.kappa, "kappa")?;
    let gamma0 = needed(a.gamma0, "gamma0")?;
    let params = ModelParams {
        omega: a.omega,
        kappa,
        gamma0,
        eps: a.eps,
        chi_in: a.chi_in,
        delta1: a.delta1,
        delta2: a.delta2,
    };
    let chi = match (&a.chi, a.points) {
        (Some(chi), _) => chi.clone(),
        (None, Some(n)) if n > MAX_POINTS => return Err(failure(Failure::Usage, format!("--points {n}: at most {MAX_POINTS}"))),
        (None, Some(n)) => even_chi(a.chi_in, n).fail(Failure::Usage, "--points")?,
        (None, None) => return Err(failure(Failure::Usage, "give --chi X1,X2,... or --points N")),
    };
    if chi.len() > MAX_POINTS {
        return Err(failure(Failure::Usage, format!("{} points: at most {MAX_POINTS}", chi.len())));
    }
    if let Some(i) = chi.iter().position(|c| !(c.is_finite() && *c > 0.0)) {
        return Err(failure(
            Failure::Usage,
            format!("--chi: value {} (number {}) must be finite and > 0", chi[i], i + 1),
        ));
    }
    let p = theory_profile(kind, &params, &chi).with_context(|| format!("cannot evaluate the {kind} model"))?;
    match a.format {
        Format::Json => output::print_json(&TheoryOutput {
            model: kind.name(),
            params: &params,
            chi: &p.chi,
            f: &p.f,
            g: &p.g,
        }),
        Format::Csv => {
            let mut s = String::from("chi,f,g\n");
            for k in 0..p.chi.len() {
                s.push_str(&format!("{:?},{:?},{:?}\n", p.chi[k], p.f[k], p.g[k]));
            }
            output::print(&s)
        }
    }
}
