//! `kappa fit`: `(kappa, gamma0)` fitted to a measured profile (docs/physics.md §8), and the rendering of
//! a fit that `kappa analyze` shares.

use std::path::PathBuf;

use anyhow::Context as _;
use clap::Args;
use kappa_analysis::{Convergence, DeltaMode, EpsMode, FitFlag, FitOptions, FitResult, ModelKind, ProfileData, fit_profile};
use serde::Serialize;

use crate::exit::{Fail, Failure};
use crate::{output, profile_csv};

/// Fit options shared by `fit` and `analyze`.
#[derive(Args, Debug, Clone)]
pub struct FitFlags {
    /// Model fitted.
    #[arg(long, value_parser = crate::model_arg::fitted_model(), default_value = "exact")]
    pub model: ModelKind,
    /// Fit delta1, delta2 too, instead of taking them from the first band (whose noise is then
    /// propagated into the errors).
    #[arg(long)]
    pub free_deltas: bool,
    /// Dissipation exponent eps of gamma(chi) = gamma0 (chi / chi_in)^eps (the start value with
    /// --free-eps).
    #[arg(long, default_value_t = 0.5, value_name = "E", allow_negative_numbers = true)]
    pub eps: f64,
    /// Fit eps too.
    #[arg(long)]
    pub free_eps: bool,
}

impl FitFlags {
    /// The library's options at `omega`.
    pub fn options(&self, omega: f64, chi_in: Option<f64>) -> FitOptions {
        FitOptions {
            model: self.model,
            chi_in,
            deltas: if self.free_deltas { DeltaMode::Free } else { DeltaMode::FirstBand },
            eps: if self.free_eps { EpsMode::Free(self.eps) } else { EpsMode::Fixed(self.eps) },
            ..FitOptions::new(omega)
        }
    }
}

/// Fit kappa and gamma0 to a measured profile (CSV with chi,f,g[,f_err,g_err]).
///
/// The CSV has a header naming the columns chi, f, g and optionally f_err, g_err (any order),
/// then one row per band, chi increasing (the first row the innermost band); lengths in units
/// of r_out. Without error columns the errors are scaled by the residuals. delta1 = -f and
/// delta2 = g of the first row unless --free-deltas. Multi-start Levenberg-Marquardt.
#[derive(Args, Debug)]
pub struct FitArgs {
    /// The profile CSV.
    #[arg(value_name = "PROFILE.csv")]
    profile: PathBuf,
    /// Dimensionless drive frequency omega = Omega t_c of the profile.
    #[arg(long, value_name = "W")]
    omega: f64,
    /// Inner boundary chi_in (default: the first row's chi; another value needs --free-deltas).
    #[arg(long, value_name = "X")]
    chi_in: Option<f64>,
    #[command(flatten)]
    flags: FitFlags,
    /// Print JSON.
    #[arg(long)]
    json: bool,
}

/// A fit as JSON.
#[derive(Serialize)]
pub struct FitJson {
    model: &'static str,
    omega: f64,
    chi_in: f64,
    kappa: f64,
    gamma0: f64,
    kappa_err: f64,
    gamma0_err: f64,
    eps: f64,
    /// Standard error of eps when fitted.
    eps_err: Option<f64>,
    delta1: f64,
    delta2: f64,
    delta1_err: f64,
    delta2_err: f64,
    deltas: &'static str,
    chi2: f64,
    dof: usize,
    chi2_dof: f64,
    converged: bool,
    convergence: &'static str,
    flags: Vec<String>,
    starts_tried: usize,
    starts_evaluated: usize,
    iterations: usize,
    /// Free parameters, the order of `covariance`.
    names: Vec<&'static str>,
    covariance: Vec<f64>,
}

fn convergence_name(c: Convergence) -> &'static str {
    match c {
        Convergence::Converged => "converged",
        Convergence::MaxIterations => "max_iterations",
        Convergence::Stalled => "stalled",
    }
}

/// A flag in words: its variant name split at capitals (`KappaAtUpperBound` -> `kappa at upper
/// bound`), with its fields. From `Debug`, so that the text follows the library's names.
fn flag_text(f: &FitFlag) -> String {
    debug_in_words(&format!("{f:?}"))
}

fn debug_in_words(debug: &str) -> String {
    let (name, fields) = debug.split_at(debug.find([' ', '{', '(']).unwrap_or(debug.len()));
    let mut words = String::new();
    for (k, ch) in name.chars().enumerate() {
        if ch.is_uppercase() && k > 0 {
            words.push(' ');
        }
        words.extend(ch.to_lowercase());
    }
    format!("{words}{fields}")
}

impl FitJson {
    pub fn new(r: &FitResult, omega: f64, deltas: DeltaMode) -> Self {
        Self {
            model: r.model.name(),
            omega,
            chi_in: r.params.chi_in,
            kappa: r.kappa,
            gamma0: r.gamma0,
            kappa_err: r.kappa_err,
            gamma0_err: r.gamma0_err,
            eps: r.params.eps,
            eps_err: r.eps_err,
            delta1: r.params.delta1,
            delta2: r.params.delta2,
            delta1_err: r.delta1_err,
            delta2_err: r.delta2_err,
            deltas: match deltas {
                DeltaMode::FirstBand => "first_band",
                DeltaMode::Free => "free",
            },
            chi2: r.chi2,
            dof: r.dof,
            chi2_dof: r.chi2_dof,
            converged: r.converged(),
            convergence: convergence_name(r.convergence),
            flags: r.flags.iter().map(flag_text).collect(),
            starts_tried: r.starts.0,
            starts_evaluated: r.starts.1,
            iterations: r.iterations,
            names: r.names.clone(),
            covariance: r.covariance.clone(),
        }
    }

    /// Human-readable lines.
    pub fn text(&self) -> String {
        let mut s = format!(
            "fit: model {}, omega = {}, chi_in = {:.6}, eps = {}, delta1, delta2 {}\n\
             kappa  = {:.6} +- {:.6}\n\
             gamma0 = {:.6} +- {:.6}\n\
             delta1 = {:.6e} +- {:.3e}\n\
             delta2 = {:.6e} +- {:.3e}\n\
             chi2/dof = {:.4} (dof {}), {}, {}/{} starts evaluated, {} iterations\n",
            self.model,
            self.omega,
            self.chi_in,
            match self.eps_err {
                Some(e) => format!("{:.6} +- {e:.6} (fitted)", self.eps),
                None => format!("{} (fixed)", self.eps),
            },
            if self.deltas == "free" { "fitted" } else { "from the first band" },
            self.kappa,
            self.kappa_err,
            self.gamma0,
            self.gamma0_err,
            self.delta1,
            self.delta1_err,
            self.delta2,
            self.delta2_err,
            self.chi2_dof,
            self.dof,
            self.convergence,
            self.starts_evaluated,
            self.starts_tried,
            self.iterations
        );
        for f in &self.flags {
            s.push_str(&format!("warning: {f}\n"));
        }
        if !self.converged {
            s.push_str("warning: the fit did not converge cleanly; do not use these numbers without a look at the profile\n");
        }
        s
    }
}

/// Fits `data`, naming `what` on failure.
pub fn fit(data: &ProfileData, opts: &FitOptions, what: &str) -> anyhow::Result<FitJson> {
    let r = fit_profile(data, opts).with_context(|| format!("cannot fit {what}"))?;
    Ok(FitJson::new(&r, opts.omega, opts.deltas))
}

/// Runs `kappa fit`.
pub fn run(a: &FitArgs) -> anyhow::Result<()> {
    let data = profile_csv::read(&a.profile).fail(Failure::Input, "cannot read the profile")?;
    let opts = a.flags.options(a.omega, a.chi_in);
    let r = fit(&data, &opts, &a.profile.display().to_string())?;
    if a.json { output::print_json(&r) } else { output::print(&r.text()) }
}

#[cfg(test)]
mod tests {
    #[test]
    fn flags_read_as_words() {
        assert_eq!(super::debug_in_words("KappaAtUpperBound"), "kappa at upper bound");
        assert_eq!(super::debug_in_words("AmbiguousMinimum { kappa: 1.0 }"), "ambiguous minimum { kappa: 1.0 }");
    }
}
