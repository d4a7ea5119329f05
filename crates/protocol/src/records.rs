//! What a task records: the serializable results of every phase, and the task's result.

use serde::{Deserialize, Serialize};

use kappa_analysis::PlasticActivity;

use crate::phase::{Flag, Outcome};

/// A minimization's figures.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct FireSummary {
    /// FIRE iterations.
    pub iterations: u64,
    /// Residual largest force \[force\].
    pub max_force: f64,
    /// Elastic energy at the end \[energy\].
    pub energy: f64,
    /// Whether a tolerance (not the iteration cap) stopped it.
    pub converged: bool,
}

impl From<&kappa_sim::FireReport> for FireSummary {
    fn from(r: &kappa_sim::FireReport) -> Self {
        Self {
            iterations: r.iterations,
            max_force: r.max_force,
            energy: r.energy,
            converged: r.converged(),
        }
    }
}

/// One training block.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TrainRecord {
    /// 0-based block index.
    pub block: u32,
    /// Largest disk displacement from the previous equilibrium, rattlers of that equilibrium
    /// excluded \[length\].
    pub max_displacement: f64,
    /// Root-mean-square disk displacement from the previous equilibrium, rattlers excluded
    /// \[length\].
    pub rms_displacement: f64,
    /// The block's plastic activity: the same displacements counted beyond a tenth of the
    /// small radius, with their quantiles (`None` in results from before it was recorded).
    pub activity: Option<PlasticActivity>,
    /// The closing minimization.
    pub fire: FireSummary,
}

/// The inner wall over one analysed drive period.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct PeriodRecord {
    /// 0-based index among the analysed periods.
    pub period: u32,
    /// Fewest disks touching the inner wall at any step.
    pub min_inner_contacts: u32,
    /// Most disks touching the inner wall at any step.
    pub max_inner_contacts: u32,
    /// Smallest total normal force on the inner wall \[force\].
    pub min_inner_force: f64,
    /// Largest total normal force on the inner wall \[force\].
    pub max_inner_force: f64,
    /// Mean total normal force on the inner wall \[force\].
    pub mean_inner_force: f64,
}

/// One band series: per band, the lock-in fit `c + f sin + g cos` \[r_out\].
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct BandSeries {
    /// Offsets `c`.
    pub c: Vec<f64>,
    /// `sin` amplitudes `f`.
    pub f: Vec<f64>,
    /// `cos` amplitudes `g`.
    pub g: Vec<f64>,
    /// Standard errors of `c`.
    pub c_err: Vec<f64>,
    /// Standard errors of `f`.
    pub f_err: Vec<f64>,
    /// Standard errors of `g`.
    pub g_err: Vec<f64>,
    /// Standard errors of `f` from the scatter of per-period fits (NaN when unavailable):
    /// honest under the time-correlated noise of MD, which the residual errors are not.
    pub f_err_periods: Vec<f64>,
    /// Standard errors of `g` from the per-period fits.
    pub g_err_periods: Vec<f64>,
    /// Root-mean-square residuals.
    pub rms_residual: Vec<f64>,
}

impl BandSeries {
    /// Per band, the columns of the analysis crate's lock-in fits (a missing per-period error
    /// becomes NaN).
    pub fn from_fits(fits: &[kappa_analysis::BandFit]) -> Self {
        let col = |f: fn(&kappa_analysis::BandFit) -> f64| fits.iter().map(f).collect();
        Self {
            c: col(|b| b.c),
            f: col(|b| b.f),
            g: col(|b| b.g),
            c_err: col(|b| b.c_err),
            f_err: col(|b| b.f_err),
            g_err: col(|b| b.g_err),
            f_err_periods: col(|b| b.f_err_periods.unwrap_or(f64::NAN)),
            g_err_periods: col(|b| b.g_err_periods.unwrap_or(f64::NAN)),
            rms_residual: col(|b| b.rms_residual),
        }
    }

    /// `sqrt(sum (f^2 + g^2))` over the bands.
    pub fn norm(&self) -> f64 {
        self.f.iter().zip(&self.g).map(|(f, g)| f * f + g * g).sum::<f64>().sqrt()
    }
}

/// The measured profiles of a task, in units of `r_out`.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct ProfileRecord {
    /// Band centres `chi`.
    pub chi: Vec<f64>,
    /// Band lower edges.
    pub chi_lo: Vec<f64>,
    /// Band upper edges.
    pub chi_hi: Vec<f64>,
    /// Mean reference `chi` of each band's disks.
    pub chi_mean: Vec<f64>,
    /// Disks per band.
    pub count: Vec<u64>,
    /// Samples used.
    pub samples: u64,
    /// Periods covered.
    pub periods: f64,
    /// Radial part at `omega`.
    pub radial: BandSeries,
    /// Radial part at `2 omega`.
    pub radial_2w: BandSeries,
    /// Azimuthal part at `omega`.
    pub azimuthal: BandSeries,
    /// Azimuthal part at `2 omega`.
    pub azimuthal_2w: BandSeries,
}

impl ProfileRecord {
    /// Converts the analysis crate's profiles.
    pub fn from_measured(m: &kappa_analysis::MeasuredProfiles) -> Self {
        Self {
            chi: m.bands.iter().map(|b| b.centre).collect(),
            chi_lo: m.bands.iter().map(|b| b.lo).collect(),
            chi_hi: m.bands.iter().map(|b| b.hi).collect(),
            chi_mean: m.bands.iter().map(|b| b.mean_chi).collect(),
            count: m.bands.iter().map(|b| b.count as u64).collect(),
            samples: m.samples as u64,
            periods: m.periods,
            radial: BandSeries::from_fits(&m.radial),
            radial_2w: BandSeries::from_fits(&m.radial_2w),
            azimuthal: BandSeries::from_fits(&m.azimuthal),
            azimuthal_2w: BandSeries::from_fits(&m.azimuthal_2w),
        }
    }

    /// The radial fundamental as input to a fit, weighted by the per-period errors when every
    /// band has them (MD noise is correlated in time, so the residual errors understate it),
    /// else by the residual errors.
    pub fn radial_data(&self) -> kappa_analysis::ProfileData {
        let periods_ok = self
            .radial
            .f_err_periods
            .iter()
            .chain(&self.radial.g_err_periods)
            .all(|e| e.is_finite() && *e > 0.0)
            && !self.radial.f_err_periods.is_empty();
        let (fe, ge) = if periods_ok {
            (&self.radial.f_err_periods, &self.radial.g_err_periods)
        } else {
            (&self.radial.f_err, &self.radial.g_err)
        };
        kappa_analysis::ProfileData {
            chi: self.chi.clone(),
            f: self.radial.f.clone(),
            g: self.radial.g.clone(),
            f_err: Some(fe.clone()),
            g_err: Some(ge.clone()),
        }
    }
}

/// A stationarity snapshot.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct StationarityRecord {
    /// 0-based snapshot index.
    pub snapshot: u32,
    /// Step of the measurement (from its start) the snapshot was taken at.
    pub measure_step: u64,
    /// Drive phase `Omega t mod 2 pi` at the snapshot \[rad\].
    pub drive_phase: f64,
    /// Largest disk distance from the reference after minimizing, the reference's rattlers
    /// excluded \[length\].
    pub max_distance: f64,
    /// Root-mean-square disk distance from the reference, rattlers excluded \[length\].
    pub rms_distance: f64,
    /// The distances counted beyond a tenth of the small radius, with their quantiles: how
    /// many disks the drive moved to another equilibrium (`None` in results from before it
    /// was recorded).
    pub activity: Option<PlasticActivity>,
    /// The minimization.
    pub fire: FireSummary,
}

/// The configuration at the end of one analysed drive period against the one a period
/// earlier, at the same drive phase and without minimizing (the stroboscopic irreversibility):
/// a periodic, reversible response moves no disk, a rearrangement during that period moves
/// some by a fraction of their size.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct StroboscopicRecord {
    /// 0-based analysed period that ended here.
    pub period: u32,
    /// Step of the measurement (from its start) at the period's end.
    pub measure_step: u64,
    /// Largest disk distance from the configuration one period earlier, the reference's
    /// rattlers excluded \[length\].
    pub max_distance: f64,
    /// Root-mean-square of the same distances \[length\].
    pub rms_distance: f64,
    /// The same distances counted beyond a tenth of the small radius, with their quantiles
    /// (`None` when they are not finite).
    pub activity: Option<PlasticActivity>,
}

/// A fit of one theory model to the radial profile (kept by the analysis, which makes it).
pub use kappa_analysis::FitRecord;

/// Everything a finished (or failed) task produced.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TaskResult {
    /// Content id of the task.
    pub task_id: String,
    /// How it ended.
    pub outcome: Outcome,
    /// Flags raised.
    pub flags: Vec<Flag>,
    /// Dimensionless frequency `omega`.
    pub omega: f64,
    /// Physical angular frequency `Omega = omega / t_c` [1/time].
    pub omega_phys: f64,
    /// Dilatational speed `c_d` [length/time].
    pub c_d: f64,
    /// Time unit `t_c = r_out / c_d` \[time\].
    pub t_c: f64,
    /// Outer radius \[length\].
    pub r_out: f64,
    /// Inner radius of the reference, `r0 + Delta` \[length\].
    pub r_in_ref: f64,
    /// Time step used \[time\] (chosen so that a period is `steps_per_period` steps).
    pub dt: f64,
    /// Steps per drive period.
    pub steps_per_period: u64,
    /// Inflation's final minimization.
    pub inflate: Option<FireSummary>,
    /// Training blocks.
    pub training: Vec<TrainRecord>,
    /// Inner-wall figures per analysed period.
    pub periods: Vec<PeriodRecord>,
    /// Inner-wall contacts of the reference equilibrium.
    pub reference_inner_contacts: u32,
    /// Measured profiles.
    pub profiles: Option<ProfileRecord>,
    /// `|2 omega| / |omega|` radial amplitude ratio.
    pub harmonic_ratio: f64,
    /// Azimuthal / radial amplitude ratio at `omega`.
    pub azimuthal_ratio: f64,
    /// Stationarity snapshots.
    pub stationarity: Vec<StationarityRecord>,
    /// The stroboscopic comparison of the measurement: one row per analysed period.
    pub stroboscopic: Vec<StroboscopicRecord>,
    /// Fits, one per model.
    pub fits: Vec<FitRecord>,
    /// Disk-steps integrated (N times steps, minimizations counted per force evaluation).
    pub particle_steps: u64,
    /// The static experiment's measurement (`None` for a dynamic task, whose profile and
    /// fits are above).
    pub statics: Option<StaticRecord>,
}

impl TaskResult {
    /// A result before anything has run: completed so far, no flags, records, profiles or
    /// fits, no disk-steps. The frequency, units and time step are NaN (steps per period 0)
    /// until set: the driver and the static experiment set them with struct-update syntax
    /// (`TaskResult { omega, .., ..TaskResult::new(id) }`), so a field added here is added once.
    pub fn new(task_id: &str) -> Self {
        Self {
            task_id: task_id.to_owned(),
            outcome: Outcome::Completed,
            flags: Vec::new(),
            omega: f64::NAN,
            omega_phys: f64::NAN,
            c_d: f64::NAN,
            t_c: f64::NAN,
            r_out: f64::NAN,
            r_in_ref: f64::NAN,
            dt: f64::NAN,
            steps_per_period: 0,
            inflate: None,
            training: Vec::new(),
            periods: Vec::new(),
            reference_inner_contacts: 0,
            profiles: None,
            harmonic_ratio: f64::NAN,
            azimuthal_ratio: f64::NAN,
            stationarity: Vec::new(),
            stroboscopic: Vec::new(),
            fits: Vec::new(),
            particle_steps: 0,
            statics: None,
        }
    }
}

/// What a static experiment measured (`docs/physics.md` §10), as stored.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct StaticRecord {
    /// Inflation `Delta` of the inner wall \[length\].
    pub inflate: f64,
    /// Band positions `chi = r / r_out` of the reference.
    pub chi: Vec<f64>,
    /// Band-mean radial displacement `u_r / r_out`.
    pub u: Vec<f64>,
    /// Standard errors of `u`.
    pub u_err: Vec<f64>,
    /// Non-rattlers per band.
    pub band_counts: Vec<u64>,
    /// The screened fit with free amplitudes (the shape alone decides).
    pub fit: StaticFitRecord,
    /// The screened fit tied to the walls' values (biased by the wall's boundary layer).
    pub walls_fit: StaticFitRecord,
    /// Non-affine moves of the non-rattlers during the inflation.
    pub activity: PlasticActivity,
    /// Rattlers of the reference packing, left out of the profile and the activity.
    pub rattlers: u64,
}

/// One static fit, as stored.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct StaticFitRecord {
    /// `kappa^2` \[1 / r_out^2\]; negative is anti-screening.
    pub kappa2: f64,
    /// Its standard error.
    pub kappa2_err: f64,
    /// Signed `kappa` \[1 / r_out\].
    pub kappa: f64,
    /// `chi^2` of the screened fit and its degrees of freedom.
    pub chi2: f64,
    /// Degrees of freedom of `chi2`.
    pub dof: u64,
    /// `chi^2` of the elastic solution with the same boundary treatment.
    pub chi2_elastic: f64,
    /// Degrees of freedom of `chi2_elastic`.
    pub dof_elastic: u64,
    /// Whether `kappa2_err` was scaled up by `sqrt(chi2 / dof)`.
    pub scaled: bool,
}

impl From<&kappa_analysis::statics::StaticFit> for StaticFitRecord {
    fn from(f: &kappa_analysis::statics::StaticFit) -> Self {
        Self {
            kappa2: f.kappa2,
            kappa2_err: f.kappa2_err,
            kappa: f.kappa,
            chi2: f.chi2,
            dof: f.dof as u64,
            chi2_elastic: f.chi2_elastic,
            dof_elastic: f.dof_elastic as u64,
            scaled: f.scaled,
        }
    }
}
