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
//!
//! Two ways to tie the profile to the walls ([`StaticBoundary`]). `Walls` fixes both values,
//! as the continuum problem states them. `Free` (the default) fits the two amplitudes of
//! `u = c1 J1(s chi) + c2 Y1(s chi)` with `kappa^2` (the elastic limit is `A r + B / r` with `A`,
//! `B` free), so only the *shape* of `u_r(r)` decides: the disks next to a wall sit a radius
//! away from it and a band average near it is not the wall's displacement (the paper's
//! `delta1 != delta_chi`), and a wrong boundary value read as screening biases `kappa^2`.

use crate::C64;
use crate::error::AnalysisError;
use crate::theory::bessel::{j1, y1};

/// A measured static profile: band positions, displacements and their errors, all in units
/// of `r_out`.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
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

/// How the profile is tied to the walls.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize)]
pub enum StaticBoundary {
    /// `u(chi_w) = u_w`, `u(1) = 0`: one free parameter (`kappa^2`), none for the elastic
    /// solution.
    Walls,
    /// Both amplitudes fitted with `kappa^2` (three parameters; the elastic `A r + B / r` has
    /// two): the shape alone decides (default).
    #[default]
    Free,
}

/// Options of [`fit_static`].
#[derive(Debug, Clone, PartialEq)]
pub struct StaticFitOptions {
    /// How the profile is tied to the walls (default [`StaticBoundary::Free`]).
    pub boundary: StaticBoundary,
    /// Largest `|kappa|` scanned on the screening side; `None` (default) = `pi / (2 max dchi)`,
    /// where the band spacing still samples a wavelength with four points (beyond it the
    /// profile at the band positions aliases).
    pub kappa_max: Option<f64>,
    /// Largest `sqrt(-kappa^2)` scanned on the anti-screening side (default 10: `I1` then
    /// grows by `e^10` across the annulus, which no measured profile supports).
    pub antiscreening_max: f64,
    /// Points of the starting scan in signed `kappa` (default 400).
    pub scan_points: usize,
    /// Golden-section iterations from the best scan point (default 100).
    pub max_iterations: usize,
}

impl Default for StaticFitOptions {
    fn default() -> Self {
        Self {
            boundary: StaticBoundary::Free,
            kappa_max: None,
            antiscreening_max: 10.0,
            scan_points: 400,
            max_iterations: 100,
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
    /// The boundary treatment of this fit.
    pub boundary: StaticBoundary,
    /// Fitted amplitudes `(c1, c2)` of the basis [`static_basis`] at `kappa2` with
    /// [`StaticBoundary::Free`]; `None` with the walls' values.
    pub amplitudes: Option<(f64, f64)>,
    /// `chi^2` of the screened fit.
    pub chi2: f64,
    /// Its degrees of freedom: bands less 1 (walls) or 3 (free).
    pub dof: usize,
    /// `chi^2` of the elastic solution with the same boundary treatment.
    pub chi2_elastic: f64,
    /// Its degrees of freedom: bands (walls) or bands less 2 (free, `A r + B / r`).
    pub dof_elastic: usize,
    /// Whether `kappa2_err` was scaled up by `sqrt(chi2 / dof)`.
    pub scaled: bool,
    /// Another local minimum of the scan lies within 1 of the best `chi^2`.
    pub ambiguous: bool,
    /// Golden-section iterations taken.
    pub iterations: usize,
}

/// The band of [`static_bands`] that reference position `chi` falls in: `n_bands` equal widths
/// between `chi_wall` and 1, positions outside them counted in the nearest edge band.
pub fn static_band(chi: f64, chi_wall: f64, n_bands: usize) -> usize {
    let width = (1.0 - chi_wall) / n_bands as f64;
    (((chi - chi_wall) / width).floor().max(0.0) as usize).min(n_bands - 1)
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
        let band = static_band(chi, chi_wall, n_bands);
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
    if !(data.chi_wall > 0.0 && data.chi_wall < data.chi[0] && data.chi[n - 1] < 1.0) || data.chi.windows(2).any(|w| !(w[1] > w[0])) {
        return Err(AnalysisError::InvalidBands {
            detail: format!("band positions must increase strictly inside (chi_wall = {}, 1)", data.chi_wall),
        });
    }
    Ok(())
}

/// The real basis of the screened solutions at `kappa2`: `J1(s chi)`, `Y1(s chi)` for a
/// positive `kappa2`; for a negative one, with `x = sqrt(-kappa2) chi`, `Im J1(i x) = I1(x)` and
/// `Im Y1(i x) = (2/pi) K1(x)` (`Y1(i x) = (2i/pi) K1(x) - I1(x)`); `chi`, `1/chi` at 0.
pub fn static_basis(kappa2: f64, chi: &[f64]) -> Result<(Vec<f64>, Vec<f64>), AnalysisError> {
    if kappa2 == 0.0 {
        return Ok((chi.to_vec(), chi.iter().map(|c| 1.0 / c).collect()));
    }
    let s = C64::new(kappa2, 0.0).sqrt();
    let first = |z: C64| j1(z).map(|v| if kappa2 > 0.0 { v.re } else { v.im });
    let b1 = chi.iter().map(|&c| first(s * c)).collect::<Result<_, _>>()?;
    let second = |z: C64| y1(z).map(|v| if kappa2 > 0.0 { v.re } else { v.im });
    let b2 = chi.iter().map(|&c| second(s * c)).collect::<Result<_, _>>()?;
    Ok((b1, b2))
}

/// Weighted least squares of `u = c1 b1 + c2 b2`, columns scaled to unit norm first (near
/// `kappa2 = 0` the two differ in size by `kappa2`). Returns `chi^2` and `(c1, c2)`.
fn two_amplitudes(data: &StaticData, b1: &[f64], b2: &[f64]) -> (f64, (f64, f64)) {
    let w: Vec<f64> = data.err.iter().map(|e| 1.0 / e).collect();
    let norm = |b: &[f64]| b.iter().zip(&w).map(|(x, w)| (x * w).powi(2)).sum::<f64>().sqrt().max(f64::MIN_POSITIVE);
    let (n1, n2) = (norm(b1), norm(b2));
    let (mut a11, mut a12, mut a22, mut r1, mut r2) = (0.0, 0.0, 0.0, 0.0, 0.0);
    for i in 0..data.u.len() {
        let (x1, x2, y) = (b1[i] * w[i] / n1, b2[i] * w[i] / n2, data.u[i] * w[i]);
        a11 += x1 * x1;
        a12 += x1 * x2;
        a22 += x2 * x2;
        r1 += x1 * y;
        r2 += x2 * y;
    }
    let det = a11 * a22 - a12 * a12;
    let (c1, c2) = if det > 1e-14 {
        ((a22 * r1 - a12 * r2) / det, (a11 * r2 - a12 * r1) / det)
    } else {
        (r1 / a11, 0.0)
    };
    let chi2 = (0..data.u.len())
        .map(|i| ((data.u[i] - c1 * b1[i] / n1 - c2 * b2[i] / n2) * w[i]).powi(2))
        .sum();
    (chi2, (c1 / n1, c2 / n2))
}

/// `chi^2` at `kappa2` (and the amplitudes, when free), or infinity where the walls' profile is
/// undefined (a resonance, `W(chi_w) = 0`): the scan steps over such points.
fn chi2_at(data: &StaticData, kappa2: f64, boundary: StaticBoundary) -> Result<(f64, Option<(f64, f64)>), AnalysisError> {
    match boundary {
        StaticBoundary::Walls => match static_profile(kappa2, data.chi_wall, data.u_wall, &data.chi) {
            Ok(model) => Ok((model.iter().zip(&data.u).zip(&data.err).map(|((m, u), e)| ((u - m) / e).powi(2)).sum(), None)),
            Err(AnalysisError::Resonant { .. }) => Ok((f64::INFINITY, None)),
            Err(e) => Err(e),
        },
        StaticBoundary::Free => {
            let (b1, b2) = static_basis(kappa2, &data.chi)?;
            let (chi2, c) = two_amplitudes(data, &b1, &b2);
            Ok((chi2, Some(c)))
        }
    }
}

/// Fits `kappa^2` of the static screened profile to a measured one by weighted least squares
/// (amplitudes profiled out when free). A scan in signed `kappa` finds the basin, a golden
/// section refines it, and the error is the curvature of `chi^2`: `sigma^2 = 2 / chi2''`.
pub fn fit_static(data: &StaticData, opts: &StaticFitOptions) -> Result<StaticFit, AnalysisError> {
    check(data)?;
    let n = data.chi.len();
    let free = match opts.boundary {
        StaticBoundary::Walls => 1,
        StaticBoundary::Free => 3,
    };
    if n <= free {
        return Err(AnalysisError::TooFewPoints { points: n, parameters: free });
    }
    let max_gap = std::iter::once(data.chi[0] - data.chi_wall)
        .chain(data.chi.windows(2).map(|w| w[1] - w[0]))
        .fold(0.0, f64::max);
    let kappa_max = opts.kappa_max.unwrap_or(std::f64::consts::PI / (2.0 * max_gap));
    if !(kappa_max > 0.0) || !(opts.antiscreening_max >= 0.0) || opts.scan_points < 3 {
        return Err(invalid("kappa_max", kappa_max, "scan range must be positive, with at least 3 points"));
    }
    let chi2 = |k2: f64| chi2_at(data, k2, opts.boundary).map(|(c, _)| c);
    // Scan signed kappa, k2 = s |s|, uniform in s: the oscillating screened side is sampled
    // evenly in wavenumber.
    let lo = -opts.antiscreening_max;
    let step = (kappa_max - lo) / (opts.scan_points - 1) as f64;
    let scan: Vec<(f64, f64)> = (0..opts.scan_points)
        .map(|i| lo + step * i as f64)
        .map(|s| chi2(s * s.abs()).map(|c| (s, c)))
        .collect::<Result<_, _>>()?;
    let best = (0..scan.len()).min_by(|&a, &b| scan[a].1.total_cmp(&scan[b].1)).expect("scan_points >= 3");
    if !scan[best].1.is_finite() {
        return Err(AnalysisError::Resonant { relative: 0.0 });
    }
    let ambiguous =
        (1..scan.len() - 1).any(|i| i.abs_diff(best) > 1 && scan[i].1 <= scan[i - 1].1 && scan[i].1 <= scan[i + 1].1 && scan[i].1 < scan[best].1 + 1.0);
    // Golden section in s over the best point's neighbours.
    let (mut a, mut b) = (scan[best.saturating_sub(1)].0, scan[(best + 1).min(scan.len() - 1)].0);
    let g = (5f64.sqrt() - 1.0) / 2.0;
    let f = |s: f64| chi2(s * s.abs());
    let (mut x1, mut x2) = (b - g * (b - a), a + g * (b - a));
    let (mut f1, mut f2) = (f(x1)?, f(x2)?);
    let mut iterations = 0;
    while iterations < opts.max_iterations && (b - a) > 1e-10 * (1.0 + a.abs().max(b.abs())) {
        iterations += 1;
        if f1 < f2 {
            (b, x2, f2) = (x2, x1, f1);
            x1 = b - g * (b - a);
            f1 = f(x1)?;
        } else {
            (a, x1, f1) = (x1, x2, f2);
            x2 = a + g * (b - a);
            f2 = f(x2)?;
        }
    }
    let s_best = if f1 < f2 { x1 } else { x2 };
    let k2 = s_best * s_best.abs();
    let (c0, amplitudes) = chi2_at(data, k2, opts.boundary)?;
    // Curvature in kappa2 by central differences, the step then set to half the error found.
    let mut h = 1e-3 * k2.abs().max(1.0);
    let mut curvature = f64::NAN;
    for _ in 0..2 {
        curvature = (chi2(k2 + h)? + chi2(k2 - h)? - 2.0 * c0) / (h * h);
        if !(curvature > 0.0 && curvature.is_finite()) {
            break;
        }
        h = 0.5 * (2.0 / curvature).sqrt();
    }
    if !(curvature > 0.0 && curvature.is_finite()) {
        return Err(AnalysisError::InvalidParameter {
            name: "kappa2",
            value: k2,
            reason: "chi^2 has no minimum in kappa2 here: no error can be given",
        });
    }
    let dof = n - free;
    let factor = (c0 / dof as f64).sqrt();
    let scaled = factor > 1.0;
    let kappa2_err = (2.0 / curvature).sqrt() * factor.max(1.0);
    let signed_sqrt = |x: f64| x.signum() * x.abs().sqrt();
    Ok(StaticFit {
        kappa2: k2,
        kappa2_err,
        significance: k2 / kappa2_err,
        kappa: signed_sqrt(k2),
        kappa_interval: (signed_sqrt(k2 - kappa2_err), signed_sqrt(k2 + kappa2_err)),
        boundary: opts.boundary,
        amplitudes,
        chi2: c0,
        dof,
        chi2_elastic: chi2(0.0)?,
        dof_elastic: n - (free - 1),
        scaled,
        ambiguous,
        iterations,
    })
}
