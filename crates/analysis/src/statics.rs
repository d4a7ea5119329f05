//! The static limit of the screening theory: the radial displacement after one inflation of the
//! inner wall, and a fit of the screening parameter to it (`docs/physics.md` §10).
//!
//! With `omega -> 0` and `gamma -> 0` the profile equation becomes the real
//! `chi^2 u'' + chi u' + (kappa^2 chi^2 - 1) u = 0`, with the walls' values `u(chi_w) = u_w` and
//! `u(1) = 0`. Its solution is `u = u_w W(chi) / W(chi_w)`,
//! `W(chi) = Y1(s) J1(s chi) - J1(s) Y1(s chi)`, `s = sqrt(kappa^2)`. The parameter fitted is
//! `kappa^2` itself, of either sign: for `kappa^2 < 0`, `s` is imaginary and `W` is a
//! combination of `I1` and `K1` (anti-screening), so that "`kappa^2` compatible with 0" is a
//! two-sided question and its significance `kappa^2 / sigma` is signed. At `kappa^2 = 0`, `W`
//! is the elastic `chi - 1/chi`, i.e. `u = A r + B / r`, with no free parameter.

use crate::C64;
use crate::error::AnalysisError;
use crate::theory::bessel::{j1, y1};

/// A measured static profile: band positions, displacements and their errors, all in units
/// of `r_out`.
#[derive(Debug, Clone, PartialEq)]
pub struct StaticData {
    /// Band positions `chi = r / r_out` (reference radii), increasing, inside `(chi_w, 1)`.
    pub chi: Vec<f64>,
    /// Band-mean radial displacement `u_r / r_out`.
    pub u: Vec<f64>,
    /// Standard errors of `u`, positive.
    pub err: Vec<f64>,
    /// Reference position of the inner wall `chi_w = r0 / r_out`.
    pub chi_wall: f64,
    /// The inner wall's displacement `u_w = Delta / r_out` (the outer wall does not move).
    pub u_wall: f64,
}

/// Options of [`fit_static`].
#[derive(Debug, Clone, PartialEq)]
pub struct StaticFitOptions {
    /// Largest `|kappa|` scanned on the screening side; `None` (default) = `pi / (2 max dchi)`,
    /// where the band spacing still samples a wavelength with four points (beyond it the
    /// profile at the band positions aliases).
    pub kappa_max: Option<f64>,
    /// Largest `sqrt(-kappa^2)` scanned on the anti-screening side (default 10: `I1` then
    /// grows by `e^10` across the annulus, which no measured profile supports).
    pub antiscreening_max: f64,
    /// Points of the starting scan in signed `kappa` (default 400).
    pub scan_points: usize,
    /// Gauss–Newton iterations from the best scan point (default 50).
    pub max_iterations: usize,
}

impl Default for StaticFitOptions {
    fn default() -> Self {
        Self {
            kappa_max: None,
            antiscreening_max: 10.0,
            scan_points: 400,
            max_iterations: 50,
        }
    }
}

/// The fit of [`fit_static`].
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct StaticFit {
    /// Fitted `kappa^2` (in `1 / r_out^2`); negative means anti-screening.
    pub kappa2: f64,
    /// Its standard error, scaled by `sqrt(chi2 / dof)` when that exceeds 1 (the band noise
    /// does not hold the spatially correlated non-affine displacements; see `scaled`).
    pub kappa2_err: f64,
    /// `kappa2 / kappa2_err`: the significance of screening (>= 3 is a detection).
    pub significance: f64,
    /// Signed `kappa = sign(kappa2) sqrt(|kappa2|)`, in `1 / r_out`.
    pub kappa: f64,
    /// Signed `kappa` at `kappa2 -/+ kappa2_err`: a one-sigma interval that stays meaningful
    /// where `kappa2` is compatible with 0.
    pub kappa_interval: (f64, f64),
    /// `chi^2` of the screened fit, with `dof = bands - 1`.
    pub chi2: f64,
    /// Degrees of freedom of the screened fit.
    pub dof: usize,
    /// `chi^2` of the elastic solution (no free parameter, `dof = bands`).
    pub chi2_elastic: f64,
    /// Whether `kappa2_err` was scaled up by `sqrt(chi2 / dof)`.
    pub scaled: bool,
    /// Another local minimum of the scan lies within 1 of the best `chi^2`.
    pub ambiguous: bool,
    /// Gauss–Newton iterations taken.
    pub iterations: usize,
}

/// Band-averaged radial displacements between a reference configuration and a displaced one:
/// `n_bands` bands of equal width in reference `chi` between the inner wall and `r_out`; per
/// band the mean `u_r / r_out` of the disks `include` selects (`None`: all), its standard
/// error from the disk-to-disk scatter, and the disks' mean `chi` as the band's position.
/// Returns the profile and the number of disks per band.
#[allow(clippy::too_many_arguments)]
pub fn static_bands(
    ref_x: &[f64],
    ref_y: &[f64],
    x: &[f64],
    y: &[f64],
    include: Option<&[bool]>,
    r_out: f64,
    (r_wall, delta): (f64, f64),
    n_bands: usize,
) -> Result<(StaticData, Vec<usize>), AnalysisError> {
    let n = ref_x.len();
    for (what, len) in [
        ("ref_y", ref_y.len()),
        ("x", x.len()),
        ("y", y.len()),
        ("include", include.map_or(n, <[bool]>::len)),
    ] {
        if len != n {
            return Err(AnalysisError::LengthMismatch { what, expected: n, got: len });
        }
    }
    if !(r_out > 0.0 && r_out.is_finite()) {
        return Err(invalid("r_out", r_out, "must be a positive length"));
    }
    let chi_wall = r_wall / r_out;
    if !(chi_wall > 0.0 && chi_wall < 1.0) {
        return Err(invalid("r_wall", r_wall, "must lie in (0, r_out)"));
    }
    if n_bands < 2 {
        return Err(invalid("n_bands", n_bands as f64, "at least 2 bands"));
    }
    let width = (1.0 - chi_wall) / n_bands as f64;
    // Per band: count, sum chi, sum u, sum u^2.
    let mut acc = vec![(0usize, 0.0, 0.0, 0.0); n_bands];
    for i in 0..n {
        if include.is_some_and(|m| !m[i]) {
            continue;
        }
        let r = ref_x[i].hypot(ref_y[i]);
        let u = ((x[i] - ref_x[i]) * ref_x[i] + (y[i] - ref_y[i]) * ref_y[i]) / r / r_out;
        if !(r.is_finite() && u.is_finite()) {
            return Err(AnalysisError::NonFinite { what: "positions", index: i });
        }
        let chi = r / r_out;
        let band = (((chi - chi_wall) / width).floor().max(0.0) as usize).min(n_bands - 1);
        let a = &mut acc[band];
        *a = (a.0 + 1, a.1 + chi, a.2 + u, a.3 + u * u);
    }
    let mut data = StaticData {
        chi: Vec::new(),
        u: Vec::new(),
        err: Vec::new(),
        chi_wall,
        u_wall: delta / r_out,
    };
    let mut counts = Vec::with_capacity(n_bands);
    for (b, &(count, sc, su, su2)) in acc.iter().enumerate() {
        if count < 2 {
            let lo = chi_wall + width * b as f64;
            return Err(AnalysisError::EmptyBand { band: b, lo, hi: lo + width });
        }
        let k = count as f64;
        let mean = su / k;
        let var = ((su2 - k * mean * mean) / (k - 1.0)).max(0.0);
        data.chi.push(sc / k);
        data.u.push(mean);
        data.err.push((var / k).sqrt().max(f64::MIN_POSITIVE));
        counts.push(count);
    }
    Ok((data, counts))
}

fn invalid(name: &'static str, value: f64, reason: &'static str) -> AnalysisError {
    AnalysisError::InvalidParameter { name, value, reason }
}

/// `W(chi) = Y1(s) J1(s chi) - J1(s) Y1(s chi)` with `s = sqrt(kappa2)` (complex for a
/// negative `kappa2`).
fn wronskian_combination(s: C64, y1_s: C64, j1_s: C64, chi: f64) -> Result<C64, AnalysisError> {
    let z = s * chi;
    Ok(y1_s * j1(z)? - j1_s * y1(z)?)
}

/// The static screened profile `u(chi)` with `u(chi_wall) = u_wall`, `u(1) = 0`.
///
/// `kappa2 = 0` gives the elastic `u = u_wall (chi - 1/chi) / (chi_w - 1/chi_w)`.
pub fn static_profile(kappa2: f64, chi_wall: f64, u_wall: f64, chi: &[f64]) -> Result<Vec<f64>, AnalysisError> {
    if !(chi_wall > 0.0 && chi_wall < 1.0) {
        return Err(invalid("chi_wall", chi_wall, "must lie in (0, 1)"));
    }
    if !kappa2.is_finite() {
        return Err(invalid("kappa2", kappa2, "must be finite"));
    }
    if let Some(i) = chi.iter().position(|c| !c.is_finite()) {
        return Err(AnalysisError::NonFinite { what: "chi", index: i });
    }
    let elastic = |c: f64| c - 1.0 / c;
    if kappa2 == 0.0 {
        let w = elastic(chi_wall);
        return Ok(chi.iter().map(|&c| u_wall * elastic(c) / w).collect());
    }
    let s = C64::new(kappa2, 0.0).sqrt();
    let (j1_s, y1_s) = (j1(s)?, y1(s)?);
    let w_wall = wronskian_combination(s, y1_s, j1_s, chi_wall)?;
    let terms = (y1_s.norm() * j1(s * chi_wall)?.norm()).max(j1_s.norm() * y1(s * chi_wall)?.norm());
    let relative = w_wall.norm() / terms;
    if !(relative > 1e-12) {
        return Err(AnalysisError::Resonant { relative });
    }
    chi.iter()
        .map(|&c| Ok((u_wall * wronskian_combination(s, y1_s, j1_s, c)? / w_wall).re))
        .collect()
}

fn check(data: &StaticData) -> Result<(), AnalysisError> {
    let n = data.chi.len();
    for (what, len) in [("u", data.u.len()), ("err", data.err.len())] {
        if len != n {
            return Err(AnalysisError::LengthMismatch { what, expected: n, got: len });
        }
    }
    if n < 2 {
        return Err(AnalysisError::TooFewPoints { points: n, parameters: 1 });
    }
    if !(data.u_wall.is_finite() && data.u_wall != 0.0) {
        return Err(invalid("u_wall", data.u_wall, "must be finite and non-zero"));
    }
    for (what, v) in [("chi", &data.chi), ("u", &data.u), ("err", &data.err)] {
        if let Some(i) = v.iter().position(|x| !x.is_finite()) {
            return Err(AnalysisError::NonFinite { what, index: i });
        }
    }
    if let Some(i) = data.err.iter().position(|&e| !(e > 0.0)) {
        return Err(AnalysisError::NonPositiveError {
            what: "err",
            index: i,
            value: data.err[i],
        });
    }
    if !(data.chi_wall > 0.0 && data.chi_wall < data.chi[0]) || !(data.chi[n - 1] < 1.0) || data.chi.windows(2).any(|w| !(w[1] > w[0])) {
        return Err(AnalysisError::InvalidBands {
            detail: format!("band positions must increase strictly inside (chi_wall = {}, 1)", data.chi_wall),
        });
    }
    Ok(())
}

fn chi2_of(data: &StaticData, kappa2: f64) -> Result<f64, AnalysisError> {
    let model = static_profile(kappa2, data.chi_wall, data.u_wall, &data.chi)?;
    Ok(model.iter().zip(&data.u).zip(&data.err).map(|((m, u), e)| ((u - m) / e).powi(2)).sum())
}

/// `chi^2` at `kappa2`, or infinity where the profile is undefined (a resonance of the
/// screened equation, `W(chi_w) = 0`): the scan steps over such points.
fn chi2_or_inf(data: &StaticData, kappa2: f64) -> Result<f64, AnalysisError> {
    match chi2_of(data, kappa2) {
        Err(AnalysisError::Resonant { .. }) => Ok(f64::INFINITY),
        r => r,
    }
}

/// Fits `kappa^2` of the static screened profile to a measured one (weighted least squares,
/// the walls' values fixed). A scan in signed `kappa` finds the basin, Gauss–Newton refines
/// it, and the error is the curvature's.
pub fn fit_static(data: &StaticData, opts: &StaticFitOptions) -> Result<StaticFit, AnalysisError> {
    check(data)?;
    let n = data.chi.len();
    let max_gap = std::iter::once(data.chi[0] - data.chi_wall)
        .chain(data.chi.windows(2).map(|w| w[1] - w[0]))
        .fold(0.0, f64::max);
    let kappa_max = opts.kappa_max.unwrap_or(std::f64::consts::PI / (2.0 * max_gap));
    if !(kappa_max > 0.0) || !(opts.antiscreening_max >= 0.0) || opts.scan_points < 3 {
        return Err(invalid("kappa_max", kappa_max, "scan range must be positive, with at least 3 points"));
    }
    // Scan signed kappa: kappa2 = s |s|, uniform in s, so the oscillating screened side is
    // sampled evenly in wavenumber.
    let lo = -opts.antiscreening_max;
    let step = (kappa_max - lo) / (opts.scan_points - 1) as f64;
    let scan: Vec<(f64, f64)> = (0..opts.scan_points)
        .map(|i| {
            let s = lo + step * i as f64;
            let k2 = s * s.abs();
            chi2_or_inf(data, k2).map(|c| (k2, c))
        })
        .collect::<Result<_, _>>()?;
    let best = (0..scan.len()).min_by(|&a, &b| scan[a].1.total_cmp(&scan[b].1)).expect("scan_points >= 3");
    let ambiguous =
        (1..scan.len() - 1).any(|i| i.abs_diff(best) > 1 && scan[i].1 <= scan[i - 1].1 && scan[i].1 <= scan[i + 1].1 && scan[i].1 < scan[best].1 + 1.0);
    let (mut k2, mut chi2) = scan[best];
    if !chi2.is_finite() {
        return Err(AnalysisError::Resonant { relative: 0.0 });
    }
    // Gauss–Newton in kappa2 with a numerical Jacobian, step halving on an uphill step.
    let jacobian = |k2: f64| -> Result<(Vec<f64>, Vec<f64>), AnalysisError> {
        let h = 1e-6 * k2.abs().max(1.0);
        let m = static_profile(k2, data.chi_wall, data.u_wall, &data.chi)?;
        let hi = static_profile(k2 + h, data.chi_wall, data.u_wall, &data.chi)?;
        let lo = static_profile(k2 - h, data.chi_wall, data.u_wall, &data.chi)?;
        Ok((m, hi.iter().zip(&lo).map(|(a, b)| (a - b) / (2.0 * h)).collect()))
    };
    let mut iterations = 0;
    let mut curvature = f64::NAN;
    while iterations < opts.max_iterations {
        iterations += 1;
        let (m, d) = jacobian(k2)?;
        let (mut jtj, mut jtr) = (0.0, 0.0);
        for i in 0..n {
            let w = 1.0 / (data.err[i] * data.err[i]);
            jtj += w * d[i] * d[i];
            jtr += w * d[i] * (data.u[i] - m[i]);
        }
        curvature = jtj;
        if !(jtj > 0.0) {
            break;
        }
        let mut delta = jtr / jtj;
        let mut improved = false;
        for _ in 0..30 {
            let trial = k2 + delta;
            let c = chi2_or_inf(data, trial)?;
            if c <= chi2 {
                improved = (chi2 - c) > 1e-12 * chi2.max(1e-300) || delta.abs() > 1e-12 * k2.abs().max(1.0);
                k2 = trial;
                chi2 = c;
                break;
            }
            delta *= 0.5;
        }
        if !improved {
            break;
        }
    }
    if !(curvature > 0.0) {
        return Err(AnalysisError::InvalidParameter {
            name: "kappa2",
            value: k2,
            reason: "the profile does not depend on kappa2 here: no error can be given",
        });
    }
    let dof = n - 1;
    let factor = (chi2 / dof as f64).sqrt();
    let scaled = factor > 1.0;
    let kappa2_err = curvature.recip().sqrt() * factor.max(1.0);
    let signed_sqrt = |x: f64| x.signum() * x.abs().sqrt();
    Ok(StaticFit {
        kappa2: k2,
        kappa2_err,
        significance: k2 / kappa2_err,
        kappa: signed_sqrt(k2),
        kappa_interval: (signed_sqrt(k2 - kappa2_err), signed_sqrt(k2 + kappa2_err)),
        chi2,
        dof,
        chi2_elastic: chi2_of(data, 0.0)?,
        scaled,
        ambiguous,
        iterations,
    })
}
