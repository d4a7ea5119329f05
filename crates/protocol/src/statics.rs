//! The static experiment: one inflation of the inner wall, no drive (`docs/physics.md` §10).
//!
//! From a prepared packing at `r0`, the inner wall is inflated by `Delta` in steps and the disks
//! minimized (`kappa_moduli::annulus::inflate`); the radial displacement against the pre-inflation state is band-averaged over the
//! non-rattlers and fitted with the static limit of the screening theory
//! (`kappa_analysis::statics`). The inflation's plastic activity is the non-affine part of each
//! disk's move: its displacement less the band's mean radial field at its place, counted beyond
//! a threshold (a rearrangement moves a disk by a fraction of its size; an elastic response
//! does not).

use kappa_analysis::statics::{StaticBoundary, StaticData, StaticFit, StaticFitOptions, fit_static, static_band, static_bands};
use kappa_analysis::{AnalysisError, PlasticActivity, plastic_activity};
use kappa_sim::{FireParams, FireReport, SimError, SimParams, Simulation, State};
use serde::{Deserialize, Serialize};

use crate::phase::Flag;
use crate::records::{FireSummary, StaticFitRecord, StaticRecord, TaskResult};

/// Settings of a static experiment.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct StaticParams {
    /// Inflation `Delta` of the inner wall \[length\]: `r_in = r0 + Delta`. Positive.
    pub inflate: f64,
    /// Equal-width radial bands between the inner wall's reference position and `r_out`
    /// (default 20, as the dynamic analysis).
    pub bands: usize,
    /// Plastic-activity threshold \[length\] (default 0.05, a tenth of the small radius).
    pub activity_threshold: f64,
    /// The final minimization (default kappa-sim's FIRE, `ftol` 1e-10, with the forces'
    /// round-off criterion at factor 2, as the regime sweeps use).
    pub fire: FireParams,
}

impl Default for StaticParams {
    fn default() -> Self {
        Self {
            inflate: 0.5,
            bands: 20,
            activity_threshold: 0.05,
            fire: FireParams {
                round_off_factor: 2.0,
                ..FireParams::default()
            },
        }
    }
}

/// What a static experiment measured.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct StaticOutcome {
    /// The band profile `u_r / r_out` against `chi`, with the walls' values.
    pub profile: StaticData,
    /// Non-rattlers per band.
    pub band_counts: Vec<usize>,
    /// The screened fit with free amplitudes (the default, the shape alone decides).
    pub fit: StaticFit,
    /// The screened fit tied to the walls' values.
    pub walls_fit: StaticFit,
    /// Non-affine moves of the non-rattlers during the inflation.
    pub activity: PlasticActivity,
    /// Rattlers of the reference packing, left out of the profile and the activity.
    pub rattlers: usize,
    /// The final minimization of the inflation.
    pub fire: FireReport,
}

/// Why a static experiment could not run.
#[derive(Debug, thiserror::Error)]
pub enum StaticError {
    /// A setting no run could use.
    #[error("static experiment: `{field}` = {value}: {expected}")]
    Invalid {
        /// The setting.
        field: &'static str,
        /// Its value.
        value: f64,
        /// What would be valid.
        expected: &'static str,
    },
    /// The simulation failed (a disk crossed a wall, an unstable step...).
    #[error("static experiment, {during}: {source}")]
    Simulation {
        /// What was being done.
        during: &'static str,
        /// The cause.
        source: SimError,
    },
    /// The inflation failed or did not relax.
    #[error("static experiment, inflation: {0}")]
    Inflation(#[from] kappa_moduli::ModuliError),
    /// The profile or its fit failed.
    #[error("static experiment, analysis: {0}")]
    Analysis(#[from] AnalysisError),
}

fn sim_error(during: &'static str) -> impl Fn(SimError) -> StaticError {
    move |source| StaticError::Simulation { during, source }
}

/// Positions in disk-id order.
fn by_id(state: &State) -> (Vec<usize>, Vec<f64>, Vec<f64>) {
    let mut order: Vec<usize> = (0..state.len()).collect();
    order.sort_by_key(|&i| state.id[i]);
    let x = order.iter().map(|&i| state.x(i)).collect();
    let y = order.iter().map(|&i| state.y(i)).collect();
    (order, x, y)
}

/// Runs the static experiment on `packing` (an equilibrium at the inner wall's reference
/// radius `r0 = packing.r_in`).
pub fn run_static(packing: &State, sim_params: &SimParams, p: &StaticParams) -> Result<StaticOutcome, StaticError> {
    let invalid = |field, value, expected| Err(StaticError::Invalid { field, value, expected });
    let r0 = packing.r_in;
    if !(p.inflate > 0.0 && r0 + p.inflate < packing.r_out) {
        return invalid("inflate", p.inflate, "a positive length with r0 + inflate < r_out");
    }
    if p.bands < 4 {
        return invalid("bands", p.bands as f64, "at least 4 (the free-amplitude fit has 3 parameters)");
    }
    let (order0, rx, ry) = by_id(packing);
    let mut sim = Simulation::new(packing.clone(), sim_params.clone()).map_err(sim_error("building the annulus"))?;
    let (rattler, _) = sim.contacts().map_err(sim_error("finding rattlers"))?.rattlers();
    let keep: Vec<bool> = order0.iter().map(|&i| !rattler[i]).collect();

    drop(sim);
    // The inflation of the annulus measurement: steps of a quarter of the small radius, each
    // minimized loosely, the last one to `p.fire` (not converged: flagged by `static_result`).
    let (state, fire) = kappa_moduli::annulus::inflate_unchecked(packing.clone(), sim_params, p.inflate, &p.fire)?;
    let (_, x, y) = by_id(&state);

    let (profile, band_counts) = static_bands(&rx, &ry, &x, &y, Some(&keep), state.r_out, (r0, p.inflate), p.bands)?;
    let fit = fit_static(&profile, &StaticFitOptions::default())?;
    let walls_fit = fit_static(
        &profile,
        &StaticFitOptions {
            boundary: StaticBoundary::Walls,
            ..StaticFitOptions::default()
        },
    )?;

    // Non-affine moves: each disk's displacement less its band's mean radial field.
    let (mut dx, mut dy) = (Vec::with_capacity(x.len()), Vec::with_capacity(x.len()));
    for i in 0..x.len() {
        let r = rx[i].hypot(ry[i]);
        let band = static_band(r / state.r_out, profile.chi_wall, p.bands);
        let u = profile.u[band] * state.r_out;
        dx.push(x[i] - rx[i] - u * rx[i] / r);
        dy.push(y[i] - ry[i] - u * ry[i] / r);
    }
    let activity = plastic_activity(&dx, &dy, Some(&keep), p.activity_threshold)?;
    Ok(StaticOutcome {
        profile,
        band_counts,
        fit,
        walls_fit,
        activity,
        rattlers: keep.iter().filter(|k| !**k).count(),
        fire,
    })
}

impl StaticOutcome {
    /// The stored form of the measurement of an inflation by `inflate`.
    pub fn record(&self, inflate: f64) -> StaticRecord {
        StaticRecord {
            inflate,
            chi: self.profile.chi.clone(),
            u: self.profile.u.clone(),
            u_err: self.profile.err.clone(),
            band_counts: self.band_counts.iter().map(|&c| c as u64).collect(),
            fit: StaticFitRecord::from(&self.fit),
            walls_fit: StaticFitRecord::from(&self.walls_fit),
            activity: self.activity.clone(),
            rattlers: self.rattlers as u64,
        }
    }
}

/// A static task's result: the experiment run on `packing`, wrapped with the figures every
/// task stores (`omega` is 0, the static limit; no drive, profiles or dynamic fits). `c_d` is
/// the packing's sound speed, kept so that the static and dynamic results share their units.
pub fn static_result(task_id: &str, packing: &State, sim_params: &SimParams, p: &StaticParams, c_d: f64) -> Result<TaskResult, StaticError> {
    let outcome = run_static(packing, sim_params, p)?;
    let mut flags = Vec::new();
    if !outcome.fire.converged() {
        flags.push(Flag::MinimizationNotConverged {
            phase: "inflate".into(),
            max_force: outcome.fire.max_force,
        });
    }
    let r_out = packing.r_out;
    Ok(TaskResult {
        flags,
        omega: 0.0,
        omega_phys: 0.0,
        c_d,
        t_c: r_out / c_d,
        r_out,
        r_in_ref: packing.r_in + p.inflate,
        dt: sim_params.dt,
        inflate: Some(FireSummary::from(&outcome.fire)),
        particle_steps: outcome.fire.force_evaluations * packing.len() as u64,
        statics: Some(outcome.record(p.inflate)),
        ..TaskResult::new(task_id)
    })
}
