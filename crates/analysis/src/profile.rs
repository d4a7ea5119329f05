//! Radial profiles from displacement samples (docs/physics.md §7): bin disks by reference radius into
//! bands of `chi = r / r_out`, project each displacement on the reference radial and azimuthal
//! unit vectors, angle-average per band, and fit per band, by least squares over an integer
//! number of periods, `u(tau) = c + f1 sin(omega tau) + g1 cos(omega tau) + f2 sin(2 omega tau)
//! + g2 cos(2 omega tau)` (both harmonics in one fit, standard errors from its residuals).
//!
//! Streaming: [`ProfileBuilder::add_sample`] folds one sample into the normal equations, so no
//! frame is kept. Inputs are plain slices, so the simulator and a LAMMPS dump reader feed the
//! same code; [`IdMap`] puts a dump's rows into the reference's order.

use crate::error::{AnalysisError, check_finite, check_len};
use crate::linalg::Matrix;

/// How to cut `chi` into bands.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub enum BandSpec {
    /// `count` bands of equal width from `chi_inner` (typically the inner wall,
    /// `r_in / r_out`) to 1.
    Uniform {
        /// Number of bands (>= 1).
        count: usize,
        /// Inner edge of the first band, in (0, 1).
        chi_inner: f64,
    },
    /// Explicit edges, strictly increasing, all > 0 (`n + 1` edges for `n` bands).
    Edges(Vec<f64>),
}

/// Resolved band edges in `chi`.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Bands {
    edges: Vec<f64>,
}

impl Bands {
    /// Resolves and checks a [`BandSpec`].
    pub fn new(spec: &BandSpec) -> Result<Self, AnalysisError> {
        let edges = match spec {
            BandSpec::Uniform { count, chi_inner } => {
                if *count == 0 {
                    return Err(AnalysisError::InvalidBands {
                        detail: "band count must be >= 1".into(),
                    });
                }
                if !(chi_inner.is_finite() && *chi_inner > 0.0 && *chi_inner < 1.0) {
                    return Err(AnalysisError::InvalidBands {
                        detail: format!("chi_inner = {chi_inner} must lie in (0, 1)"),
                    });
                }
                (0..=*count).map(|k| chi_inner + (1.0 - chi_inner) * k as f64 / *count as f64).collect()
            }
            BandSpec::Edges(e) => e.clone(),
        };
        if edges.len() < 2 {
            return Err(AnalysisError::InvalidBands {
                detail: "need at least two edges".into(),
            });
        }
        if !edges.iter().all(|e| e.is_finite() && *e > 0.0) || edges.windows(2).any(|w| !(w[1] > w[0])) {
            return Err(AnalysisError::InvalidBands {
                detail: format!("edges must be finite, > 0 and strictly increasing: {edges:?}"),
            });
        }
        Ok(Self { edges })
    }

    /// Number of bands.
    pub fn len(&self) -> usize {
        self.edges.len() - 1
    }

    /// Always false (a band set has at least one band).
    pub fn is_empty(&self) -> bool {
        false
    }

    /// The edges, `len() + 1` values.
    pub fn edges(&self) -> &[f64] {
        &self.edges
    }

    /// Centre of band `i`, `(lo + hi) / 2`.
    pub fn centre(&self, i: usize) -> f64 {
        0.5 * (self.edges[i] + self.edges[i + 1])
    }

    /// The band holding `chi` (`[lo, hi)`; the outermost band includes its upper edge).
    pub fn index_of(&self, chi: f64) -> Option<usize> {
        let n = self.len();
        if chi < self.edges[0] || chi > self.edges[n] {
            return None;
        }
        if chi == self.edges[n] {
            return Some(n - 1);
        }
        Some(self.edges.partition_point(|&e| e <= chi) - 1)
    }
}

/// Parameters of a profile measurement.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct LockInParams {
    /// Dimensionless drive frequency `omega = Omega t_c`.
    pub omega: f64,
    /// Time unit `t_c = r_out / c_d` (simulation time units); `tau = (t - t_origin) / t_c`.
    pub t_c: f64,
    /// Time at which the drive `r_in = r_in(0) - delta sin(Omega (t - t_origin))` started
    /// (simulation time units) (default 0): the phase origin of `f` and `g`.
    pub t_origin: f64,
    /// Outer radius `r_out` (simulation length units): the length unit of `chi` and of the profiles.
    pub r_out: f64,
    /// The bands.
    pub bands: BandSpec,
}

/// Displacement component.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, serde::Serialize)]
pub enum Component {
    /// `u_r = u · rhat_ref` (positive outward).
    Radial,
    /// `u_t = u · that_ref`, `that = (-y, x) / r` (positive counter-clockwise).
    Azimuthal,
}

/// Harmonic of the drive.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, serde::Serialize)]
pub enum Harmonic {
    /// `omega`.
    Fundamental,
    /// `2 omega` (the lowest nonlinear harmonic).
    Second,
}

/// Geometry and population of one band.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct BandInfo {
    /// Lower edge in `chi`.
    pub lo: f64,
    /// Upper edge in `chi`.
    pub hi: f64,
    /// Centre `(lo + hi) / 2`: the `chi` the profiles are reported at.
    pub centre: f64,
    /// Mean reference `chi` of the disks in the band.
    pub mean_chi: f64,
    /// Number of disks.
    pub count: usize,
}

/// Least-squares fit of one band's angle-averaged displacement, in units of `r_out`.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct BandFit {
    /// Offset `c`.
    pub c: f64,
    /// `sin` amplitude `f`.
    pub f: f64,
    /// `cos` amplitude `g`.
    pub g: f64,
    /// Standard error of `c` (from the residuals of the joint two-harmonic fit; assumes
    /// uncorrelated residuals).
    pub c_err: f64,
    /// Standard error of `f`.
    pub f_err: f64,
    /// Standard error of `g`.
    pub g_err: f64,
    /// Root-mean-square residual.
    pub rms_residual: f64,
    /// Standard error of `f` from the scatter of per-period fits, `std(f_p) / sqrt(P)` over the
    /// `P` periods: valid also when the residuals are correlated in time (as the band averages
    /// of a molecular-dynamics run are); `None` with fewer than 2 periods.
    pub f_err_periods: Option<f64>,
    /// Standard error of `g` from the per-period scatter.
    pub g_err_periods: Option<f64>,
}

/// The measured profiles: per band, per component and harmonic, a [`BandFit`].
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct MeasuredProfiles {
    /// Drive frequency `omega`.
    pub omega: f64,
    /// Number of samples.
    pub samples: usize,
    /// Drive periods covered (an integer, up to 1e-6).
    pub periods: f64,
    /// Disks outside every band (ignored).
    pub outside: usize,
    /// Bands, innermost first.
    pub bands: Vec<BandInfo>,
    /// Radial part at `omega`.
    pub radial: Vec<BandFit>,
    /// Radial part at `2 omega`.
    pub radial_2w: Vec<BandFit>,
    /// Azimuthal part at `omega`.
    pub azimuthal: Vec<BandFit>,
    /// Azimuthal part at `2 omega`.
    pub azimuthal_2w: Vec<BandFit>,
}

impl MeasuredProfiles {
    /// The fits of one component and harmonic.
    pub fn get(&self, component: Component, harmonic: Harmonic) -> &[BandFit] {
        match (component, harmonic) {
            (Component::Radial, Harmonic::Fundamental) => &self.radial,
            (Component::Radial, Harmonic::Second) => &self.radial_2w,
            (Component::Azimuthal, Harmonic::Fundamental) => &self.azimuthal,
            (Component::Azimuthal, Harmonic::Second) => &self.azimuthal_2w,
        }
    }

    /// Band centres `chi`.
    pub fn chi(&self) -> Vec<f64> {
        self.bands.iter().map(|b| b.centre).collect()
    }

    /// The radial fundamental as fit input with the per-period error bars (robust to
    /// correlated residuals); `None` with fewer than 2 periods.
    pub fn radial_profile_period_errors(&self) -> Option<crate::fit::ProfileData> {
        let f_err: Option<Vec<f64>> = self.radial.iter().map(|b| b.f_err_periods).collect();
        let g_err: Option<Vec<f64>> = self.radial.iter().map(|b| b.g_err_periods).collect();
        Some(crate::fit::ProfileData {
            f_err: Some(f_err?),
            g_err: Some(g_err?),
            ..self.radial_profile()
        })
    }

    /// The radial fundamental as fit input (`chi` = band centres, with the residual-based error
    /// bars).
    pub fn radial_profile(&self) -> crate::fit::ProfileData {
        crate::fit::ProfileData {
            chi: self.chi(),
            f: self.radial.iter().map(|b| b.f).collect(),
            g: self.radial.iter().map(|b| b.g).collect(),
            f_err: Some(self.radial.iter().map(|b| b.f_err).collect()),
            g_err: Some(self.radial.iter().map(|b| b.g_err).collect()),
        }
    }
}

/// Basis functions of the per-band model: `1, sin(w tau), cos(w tau), sin(2 w tau), cos(2 w tau)`.
const NB: usize = 5;

/// Normal equations of `y = c + f1 sin + g1 cos + f2 sin2 + g2 cos2`: shared design,
/// per-series right-hand sides. Both harmonics are fitted jointly, so that neither inflates
/// the other's residuals (on whole periods the estimates equal separate fits: the basis is
/// orthogonal there).
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
struct Normal {
    xtx: [[f64; NB]; NB],
    /// Per series: `X^T y` (NB) and `sum y^2`.
    xty: Vec<[f64; NB + 1]>,
}

impl Normal {
    fn new(series: usize) -> Self {
        Self {
            xtx: [[0.0; NB]; NB],
            xty: vec![[0.0; NB + 1]; series],
        }
    }

    fn add(&mut self, basis: [f64; NB], ys: &[f64]) {
        for i in 0..NB {
            for j in 0..NB {
                self.xtx[i][j] += basis[i] * basis[j];
            }
        }
        for (acc, &y) in self.xty.iter_mut().zip(ys) {
            for i in 0..NB {
                acc[i] += basis[i] * y;
            }
            acc[NB] += y * y;
        }
    }

    /// Per series, the coefficients only (for per-period blocks).
    fn coefficients(&self) -> Result<Vec<[f64; NB]>, AnalysisError> {
        let mut m = Matrix::zeros(NB);
        for i in 0..NB {
            for j in 0..NB {
                m.set(i, j, self.xtx[i][j]);
            }
        }
        let inv = m.inverse("per-period lock-in")?;
        Ok(self
            .xty
            .iter()
            .map(|acc| std::array::from_fn(|i| (0..NB).map(|j| inv.get(i, j) * acc[j]).sum()))
            .collect())
    }

    /// Per series, the fits at `omega` and at `2 omega`.
    fn solve(&self, samples: usize, shift: &[f64]) -> Result<Vec<(BandFit, BandFit)>, AnalysisError> {
        let mut m = Matrix::zeros(NB);
        for i in 0..NB {
            for j in 0..NB {
                m.set(i, j, self.xtx[i][j]);
            }
        }
        let inv = m.inverse("lock-in normal equations")?;
        let dof = samples as f64 - NB as f64;
        Ok(self
            .xty
            .iter()
            .zip(shift)
            .map(|(acc, &y0)| {
                let beta: Vec<f64> = (0..NB).map(|i| (0..NB).map(|j| inv.get(i, j) * acc[j]).sum()).collect();
                let rss = (acc[NB] - (0..NB).map(|i| beta[i] * acc[i]).sum::<f64>()).max(0.0);
                let s2 = rss / dof;
                let se = |i: usize| (s2 * inv.get(i, i)).sqrt();
                let rms_residual = (rss / samples as f64).sqrt();
                let c = beta[0] + y0;
                (
                    BandFit {
                        c,
                        f: beta[1],
                        g: beta[2],
                        c_err: se(0),
                        f_err: se(1),
                        g_err: se(2),
                        rms_residual,
                        f_err_periods: None,
                        g_err_periods: None,
                    },
                    BandFit {
                        c,
                        f: beta[3],
                        g: beta[4],
                        c_err: se(0),
                        f_err: se(3),
                        g_err: se(4),
                        rms_residual,
                        f_err_periods: None,
                        g_err_periods: None,
                    },
                )
            })
            .collect())
    }
}

/// Streaming profile measurement against a fixed reference state. Serializable, so that a
/// measurement can be checkpointed halfway and resumed with the same sums.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct ProfileBuilder {
    params: LockInParams,
    bands: Bands,
    /// Band of each disk, `None` if outside every band.
    band_of: Vec<Option<usize>>,
    ref_x: Vec<f64>,
    ref_y: Vec<f64>,
    /// Reference unit radial vector of each disk.
    rhat: Vec<[f64; 2]>,
    info: Vec<BandInfo>,
    outside: usize,
    /// Per-band value at the first sample (radial then azimuthal), subtracted before
    /// accumulation so that `sum y^2` does not swamp the residual sum.
    shift: Option<Vec<f64>>,
    normal: Normal,
    /// One set of normal equations per drive period (index from the first sample), for the
    /// per-period error estimate.
    periods: Vec<Normal>,
    scratch: Vec<f64>,
    samples: usize,
    t_first: f64,
    t_last: f64,
    dt_min: f64,
    dt_max: f64,
}

impl ProfileBuilder {
    /// Bins the reference disks (`ref_x`, `ref_y` (simulation length units), centred on the inner
    /// circle). Errors on bad parameters, NaN, mismatched lengths, a disk at the origin, or an
    /// empty band.
    pub fn new(ref_x: &[f64], ref_y: &[f64], params: LockInParams) -> Result<Self, AnalysisError> {
        let bad = |name, value, reason| Err(AnalysisError::InvalidParameter { name, value, reason });
        if !(params.omega.is_finite() && params.omega > 0.0) {
            return bad("omega", params.omega, "must be finite and > 0");
        }
        if !(params.t_c.is_finite() && params.t_c > 0.0) {
            return bad("t_c", params.t_c, "must be finite and > 0");
        }
        if !params.t_origin.is_finite() {
            return bad("t_origin", params.t_origin, "must be finite");
        }
        if !(params.r_out.is_finite() && params.r_out > 0.0) {
            return bad("r_out", params.r_out, "must be finite and > 0");
        }
        check_len("reference x and y", ref_x.len(), ref_y.len())?;
        check_finite("reference x", ref_x)?;
        check_finite("reference y", ref_y)?;
        let bands = Bands::new(&params.bands)?;
        let n = bands.len();
        let mut band_of = Vec::with_capacity(ref_x.len());
        let mut rhat = Vec::with_capacity(ref_x.len());
        let mut count = vec![0usize; n];
        let mut chi_sum = vec![0.0; n];
        let mut outside = 0;
        for (i, (&x, &y)) in ref_x.iter().zip(ref_y).enumerate() {
            let r = x.hypot(y);
            if !(r > 0.0) {
                return Err(AnalysisError::NonFinite {
                    what: "reference position (disk at the origin has no radial direction)",
                    index: i,
                });
            }
            rhat.push([x / r, y / r]);
            let chi = r / params.r_out;
            let b = bands.index_of(chi);
            match b {
                Some(k) => {
                    count[k] += 1;
                    chi_sum[k] += chi;
                }
                None => outside += 1,
            }
            band_of.push(b);
        }
        let mut info = Vec::with_capacity(n);
        for k in 0..n {
            let (lo, hi) = (bands.edges()[k], bands.edges()[k + 1]);
            if count[k] == 0 {
                return Err(AnalysisError::EmptyBand { band: k, lo, hi });
            }
            info.push(BandInfo {
                lo,
                hi,
                centre: bands.centre(k),
                mean_chi: chi_sum[k] / count[k] as f64,
                count: count[k],
            });
        }
        Ok(Self {
            params,
            bands,
            band_of,
            ref_x: ref_x.to_vec(),
            ref_y: ref_y.to_vec(),
            rhat,
            info,
            outside,
            shift: None,
            normal: Normal::new(2 * n),
            periods: Vec::new(),
            scratch: vec![0.0; 2 * n],
            samples: 0,
            t_first: 0.0,
            t_last: 0.0,
            dt_min: f64::INFINITY,
            dt_max: 0.0,
        })
    }

    /// The resolved bands.
    pub fn bands(&self) -> &Bands {
        &self.bands
    }

    /// Samples folded in so far.
    pub fn samples(&self) -> usize {
        self.samples
    }

    /// Folds in the positions `x`, `y` (simulation length units) at time `t` (simulation time units), in the
    /// reference's order. Times must increase strictly and be evenly spaced (checked at
    /// [`finish`](Self::finish)).
    pub fn add_sample(&mut self, t: f64, x: &[f64], y: &[f64]) -> Result<(), AnalysisError> {
        check_len("sample x vs reference", self.ref_x.len(), x.len())?;
        check_len("sample y vs reference", self.ref_y.len(), y.len())?;
        if !t.is_finite() {
            return Err(AnalysisError::NonFinite {
                what: "sample time",
                index: self.samples,
            });
        }
        check_finite("sample x", x)?;
        check_finite("sample y", y)?;
        if self.samples > 0 {
            if !(t > self.t_last) {
                return Err(AnalysisError::NonIncreasingTime {
                    index: self.samples,
                    t,
                    previous: self.t_last,
                });
            }
            let dt = t - self.t_last;
            self.dt_min = self.dt_min.min(dt);
            self.dt_max = self.dt_max.max(dt);
        } else {
            self.t_first = t;
        }
        let n = self.bands.len();
        let inv_r = 1.0 / self.params.r_out;
        self.scratch.iter_mut().for_each(|v| *v = 0.0);
        for i in 0..x.len() {
            if let Some(k) = self.band_of[i] {
                let (ux, uy) = (x[i] - self.ref_x[i], y[i] - self.ref_y[i]);
                let [cx, sy] = self.rhat[i];
                self.scratch[k] += ux * cx + uy * sy;
                self.scratch[n + k] += -ux * sy + uy * cx;
            }
        }
        for k in 0..n {
            let c = inv_r / self.info[k].count as f64;
            self.scratch[k] *= c;
            self.scratch[n + k] *= c;
        }
        let shift = self.shift.get_or_insert_with(|| self.scratch.clone());
        for (v, s) in self.scratch.iter_mut().zip(shift.iter()) {
            *v -= s;
        }
        let tau = (t - self.params.t_origin) / self.params.t_c;
        let phase = self.params.omega * tau;
        let (s1, c1) = phase.sin_cos();
        // sin 2x, cos 2x from sin x, cos x: exact to rounding, one transcendental call less.
        let basis = [1.0, s1, c1, 2.0 * s1 * c1, c1 * c1 - s1 * s1];
        self.normal.add(basis, &self.scratch);
        // Period index of this sample; the small offset keeps a sample that lands on a period
        // boundary (to rounding) in the period it starts.
        let period = 2.0 * std::f64::consts::PI * self.params.t_c / self.params.omega;
        let k = ((t - self.t_first) / period + 1e-9).floor().max(0.0) as usize;
        while self.periods.len() <= k {
            self.periods.push(Normal::new(self.scratch.len()));
        }
        self.periods[k].add(basis, &self.scratch);
        self.samples += 1;
        self.t_last = t;
        Ok(())
    }

    /// The per-band fits. Errors unless the samples are evenly spaced and cover an integer
    /// number (>= 1) of drive periods with at least 5 samples per period.
    pub fn finish(&self) -> Result<MeasuredProfiles, AnalysisError> {
        if self.samples < 2 {
            return Err(AnalysisError::TooFewPeriods { periods: 0.0 });
        }
        let dt = (self.t_last - self.t_first) / (self.samples - 1) as f64;
        if self.dt_max - self.dt_min > 1e-6 * dt {
            return Err(AnalysisError::NonUniformSampling {
                min_dt: self.dt_min,
                max_dt: self.dt_max,
            });
        }
        let period = 2.0 * std::f64::consts::PI * self.params.t_c / self.params.omega;
        let periods = self.samples as f64 * dt / period;
        if periods < 1.0 - 1e-6 {
            return Err(AnalysisError::TooFewPeriods { periods });
        }
        if (periods - periods.round()).abs() > 1e-6 * periods.max(1.0) {
            return Err(AnalysisError::NotIntegerPeriods { periods });
        }
        let samples_per_period = period / dt;
        if samples_per_period < 5.0 - 1e-9 {
            return Err(AnalysisError::TooFewSamplesPerPeriod { samples_per_period });
        }
        let n = self.bands.len();
        let zero = vec![0.0; 2 * n];
        let shift = self.shift.as_ref().unwrap_or(&zero);
        let mut fits = self.normal.solve(self.samples, shift)?;
        // Per-period scatter: only with whole periods (checked above), at least 2 of them.
        let blocks = self.periods.len();
        if blocks >= 2 {
            let coef: Result<Vec<_>, _> = self.periods.iter().map(Normal::coefficients).collect();
            if let Ok(coef) = coef {
                let se = |series: usize, i: usize| {
                    let v: Vec<f64> = coef.iter().map(|c| c[series][i]).collect();
                    let m = v.iter().sum::<f64>() / blocks as f64;
                    let var = v.iter().map(|x| (x - m).powi(2)).sum::<f64>() / (blocks - 1) as f64;
                    Some((var / blocks as f64).sqrt())
                };
                for (series, fit) in fits.iter_mut().enumerate() {
                    fit.0.f_err_periods = se(series, 1);
                    fit.0.g_err_periods = se(series, 2);
                    fit.1.f_err_periods = se(series, 3);
                    fit.1.g_err_periods = se(series, 4);
                }
            }
        }
        let w1: Vec<BandFit> = fits.iter().map(|f| f.0).collect();
        let w2: Vec<BandFit> = fits.iter().map(|f| f.1).collect();
        Ok(MeasuredProfiles {
            omega: self.params.omega,
            samples: self.samples,
            periods,
            outside: self.outside,
            bands: self.info.clone(),
            radial: w1[..n].to_vec(),
            azimuthal: w1[n..].to_vec(),
            radial_2w: w2[..n].to_vec(),
            azimuthal_2w: w2[n..].to_vec(),
        })
    }
}

/// The largest sample count `m <= available` whose span `m dt` is a whole number (>= 1) of drive
/// periods `2 pi t_c / omega` (to 1e-6 of a period), for callers that must trim a trajectory
/// before the lock-in; `None` if no such count exists (the period is not a multiple of `dt`
/// within that tolerance, or fewer samples than one period).
pub fn whole_period_samples(available: usize, dt: f64, omega: f64, t_c: f64) -> Option<usize> {
    if !(dt > 0.0 && omega > 0.0 && t_c > 0.0 && dt.is_finite() && omega.is_finite() && t_c.is_finite()) {
        return None;
    }
    let period = 2.0 * std::f64::consts::PI * t_c / omega;
    (1..=available).rev().find(|&m| {
        let p = m as f64 * dt / period;
        p >= 1.0 - 1e-6 && (p - p.round()).abs() <= 1e-6 * p.max(1.0)
    })
}

/// Measures the profiles of a whole sequence of samples `(t, x, y)` in one call (a wrapper of
/// [`ProfileBuilder`] for callers that already have an iterator over frames).
pub fn measure_profiles<'a, I>(ref_x: &[f64], ref_y: &[f64], params: LockInParams, samples: I) -> Result<MeasuredProfiles, AnalysisError>
where
    I: IntoIterator<Item = (f64, &'a [f64], &'a [f64])>,
{
    let mut b = ProfileBuilder::new(ref_x, ref_y, params)?;
    for (t, x, y) in samples {
        b.add_sample(t, x, y)?;
    }
    b.finish()
}

/// Maps particle ids to positions in the reference order, for inputs (LAMMPS dumps) whose rows
/// come in any order.
#[derive(Debug, Clone)]
pub struct IdMap {
    /// `(id, reference index)` sorted by id.
    sorted: Vec<(u64, usize)>,
}

impl IdMap {
    /// From the reference's ids; errors on a duplicate.
    pub fn new(reference_ids: &[u64]) -> Result<Self, AnalysisError> {
        let mut sorted: Vec<(u64, usize)> = reference_ids.iter().copied().zip(0..).collect();
        sorted.sort_unstable();
        if let Some(w) = sorted.windows(2).find(|w| w[0].0 == w[1].0) {
            return Err(AnalysisError::IdMismatch {
                detail: format!("id {} appears twice in the reference", w[0].0),
            });
        }
        Ok(Self { sorted })
    }

    /// Number of particles.
    pub fn len(&self) -> usize {
        self.sorted.len()
    }

    /// True when there are no particles.
    pub fn is_empty(&self) -> bool {
        self.sorted.is_empty()
    }

    /// Writes `x`, `y` (rows labelled by `ids`) into `out_x`, `out_y` in reference order.
    /// Errors unless `ids` is a permutation of the reference ids.
    pub fn reorder(&self, ids: &[u64], x: &[f64], y: &[f64], out_x: &mut Vec<f64>, out_y: &mut Vec<f64>) -> Result<(), AnalysisError> {
        check_len("sample x vs ids", ids.len(), x.len())?;
        check_len("sample y vs ids", ids.len(), y.len())?;
        self.reorder_points(ids, |row| [x[row], y[row]], out_x, out_y)
    }

    /// [`IdMap::reorder`] with row `r`'s position given by `point(r)`, for `r` in
    /// `0..ids.len()` (a sample held as records rather than as two arrays).
    pub fn reorder_points(&self, ids: &[u64], point: impl Fn(usize) -> [f64; 2], out_x: &mut Vec<f64>, out_y: &mut Vec<f64>) -> Result<(), AnalysisError> {
        check_len("sample ids vs reference", self.sorted.len(), ids.len())?;
        out_x.clear();
        out_x.resize(ids.len(), f64::NAN);
        out_y.clear();
        out_y.resize(ids.len(), f64::NAN);
        let mut seen = vec![false; ids.len()];
        for (row, &id) in ids.iter().enumerate() {
            let k = self.sorted.binary_search_by_key(&id, |p| p.0).map_err(|_| AnalysisError::IdMismatch {
                detail: format!("id {id} (row {row}) is not in the reference"),
            })?;
            let idx = self.sorted[k].1;
            if seen[idx] {
                return Err(AnalysisError::IdMismatch {
                    detail: format!("id {id} appears twice in the sample"),
                });
            }
            seen[idx] = true;
            [out_x[idx], out_y[idx]] = point(row);
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn band_lookup_is_half_open_with_closed_top() {
        let b = Bands::new(&BandSpec::Uniform { count: 4, chi_inner: 0.2 }).unwrap();
        assert_eq!(b.index_of(0.2), Some(0));
        assert_eq!(b.index_of(0.4), Some(1));
        assert_eq!(b.index_of(1.0), Some(3));
        assert_eq!(b.index_of(0.19), None);
        assert_eq!(b.index_of(1.01), None);
    }

    #[test]
    fn bad_edges_are_rejected() {
        assert!(Bands::new(&BandSpec::Edges(vec![0.2, 0.2, 0.5])).is_err());
        assert!(Bands::new(&BandSpec::Edges(vec![0.3])).is_err());
        assert!(Bands::new(&BandSpec::Uniform { count: 0, chi_inner: 0.1 }).is_err());
    }

    #[test]
    fn whole_period_trimming() {
        // Period 2 pi (t_c = omega = 1), 20 samples per period.
        let dt = 2.0 * std::f64::consts::PI / 20.0;
        assert_eq!(whole_period_samples(75, dt, 1.0, 1.0), Some(60));
        assert_eq!(whole_period_samples(19, dt, 1.0, 1.0), None);
        assert_eq!(whole_period_samples(100, 0.3, 1.0, 1.0), None);
        assert_eq!(whole_period_samples(10, -1.0, 1.0, 1.0), None);
    }

    #[test]
    fn id_map_reorders_and_rejects_mismatches() {
        let m = IdMap::new(&[10, 3, 7]).unwrap();
        let (mut ox, mut oy) = (vec![], vec![]);
        m.reorder(&[7, 10, 3], &[7.0, 10.0, 3.0], &[0.7, 1.0, 0.3], &mut ox, &mut oy).unwrap();
        assert_eq!(ox, vec![10.0, 3.0, 7.0]);
        assert_eq!(oy, vec![1.0, 0.3, 0.7]);
        assert!(m.reorder(&[7, 10, 4], &[0.0; 3], &[0.0; 3], &mut ox, &mut oy).is_err());
        assert!(m.reorder(&[7, 7, 3], &[0.0; 3], &[0.0; 3], &mut ox, &mut oy).is_err());
        assert!(m.reorder(&[7, 3], &[0.0; 2], &[0.0; 2], &mut ox, &mut oy).is_err());
        assert!(IdMap::new(&[1, 1]).is_err());
    }
}
