//! The inflation phase's minimizations, and the inflations shared by the tasks of one packing.
//!
//! The inflation steps the inner wall from `r0` to `r0 + Delta` in increments of at most a
//! quarter of the smallest radius, relaxing loosely after each and at full tolerance after the
//! last. It depends on the packing, the force field, `Delta` and the minimizer, not on the
//! drive; only FIRE's initial time step (`dt_max` is ten times it), the task's `dt` by
//! default, ties it to `omega`. With `ProtocolParams::share_inflation` the minimizations start
//! from the packing's largest time step instead, so every task of a packing reaches the same
//! state, and the process computes it once ([`shared`]; again only after it was evicted or
//! when it failed): the jobs of `kappa run` are threads of one process.

use std::collections::VecDeque;
use std::sync::{Arc, Mutex};

use kappa_sim::{FireParams, FireReport, SimError, SimParams, Simulation, State};
use serde::Serialize;
use sha2::{Digest, Sha256};

/// One minimization of the inflation at a force tolerance (`None`: the task's).
pub(crate) type Relax<'a> = dyn FnMut(&mut Simulation, Option<f64>) -> Result<FireReport, SimError> + 'a;

/// Runs the inflation on `sim` to the inner radius `rin`, relaxing with `relax(sim, ftol)` (a
/// looser `ftol` after each increment but the last, `None` for the full tolerance); returns
/// the last minimization's report.
pub(crate) fn inflate(sim: &mut Simulation, inflate: f64, rin: f64, ftol: f64, relax: &mut Relax<'_>) -> Result<FireReport, SimError> {
    let r0 = sim.state().r_in;
    let rmin = sim.state().radius.iter().copied().fold(f64::INFINITY, f64::min);
    // Steps of at most a quarter of the smallest radius keep the new overlaps small.
    let increments = (inflate / (0.25 * rmin)).ceil().max(1.0) as u32;
    let loose = (ftol * 1e4).min(1e-4);
    for k in 1..=increments {
        let r = r0 + inflate * f64::from(k) / f64::from(increments);
        let r = if k == increments { rin } else { r };
        sim.set_inner_wall(r, 0.0)?;
        sim.state().check_inside_walls()?;
        relax(sim, if k == increments { None } else { Some(loose) })?;
    }
    relax(sim, None)
}

/// One minimization of `sim` with `fire` at `ftol` (`fire`'s own when `None`).
pub(crate) fn minimize_at(sim: &mut Simulation, fire: &FireParams, ftol: Option<f64>) -> Result<FireReport, SimError> {
    let mut fire = fire.clone();
    if let Some(f) = ftol {
        fire.ftol = f;
    }
    kappa_sim::minimize(sim, &fire)
}

/// An inflated packing: the state at the end of the inflation, its last minimization, and the
/// force evaluations of all of them.
#[derive(Debug, Clone)]
pub(crate) struct Inflated {
    pub(crate) state: State,
    pub(crate) report: FireReport,
    pub(crate) force_evaluations: u64,
}

/// The inflation of `packing` (walls at `r0` and `r_out`) to `rin` under `params` (its `dt`
/// is FIRE's step) and `fire`, on a simulator of its own.
pub(crate) fn inflate_packing(packing: &State, params: &SimParams, inflate_by: f64, rin: f64, fire: &FireParams) -> Result<Inflated, SimError> {
    let mut sim = Simulation::new(packing.clone(), params.clone())?;
    let mut force_evaluations = 0;
    let mut relax = |sim: &mut Simulation, ftol: Option<f64>| {
        let report = minimize_at(sim, fire, ftol)?;
        force_evaluations += report.force_evaluations;
        Ok(report)
    };
    let report = inflate(&mut sim, inflate_by, rin, fire.ftol, &mut relax)?;
    Ok(Inflated {
        state: sim.state().clone(),
        report,
        force_evaluations,
    })
}

/// Total state bytes (positions, velocities, forces, radius, mass and id: 9 words a disk) the
/// shared inflations keep; the oldest go first beyond it (at least one is kept). A task that
/// finds its inflation gone computes it again, to the same bits.
const KEPT_BYTES: usize = 256 << 20;

/// One packing's inflation, computed by the first task that asks; the others wait for it.
type Slot = Arc<Mutex<Option<Arc<Inflated>>>>;

/// The shared inflations of this process, oldest first: the digest of what fixes each, its
/// slot and its state's size in bytes.
static SHARED: Mutex<VecDeque<([u8; 32], Slot, usize)>> = Mutex::new(VecDeque::new());

/// What fixes an inflation: the packing, the force field (with FIRE's step), `Delta`, the
/// final inner radius and the minimizer.
#[derive(Serialize)]
struct Key<'a> {
    packing: &'a State,
    params: &'a SimParams,
    inflate: f64,
    rin: f64,
    fire: &'a FireParams,
}

/// The inflation of `packing` as [`inflate_packing`] computes it, from this process's earlier
/// tasks when one computed it already; with whether this call computed it (and so did the
/// work). A failed inflation is not kept: each task that asks meets the failure itself.
pub(crate) fn shared(packing: &State, params: &SimParams, inflate_by: f64, rin: f64, fire: &FireParams) -> Result<(Arc<Inflated>, bool), SimError> {
    let key = Key {
        packing,
        params,
        inflate: inflate_by,
        rin,
        fire,
    };
    let bytes = postcard::to_stdvec(&key).expect("the inflation's key always serializes");
    let digest: [u8; 32] = Sha256::digest(&bytes).into();
    let slot = {
        let mut memo = SHARED.lock().unwrap_or_else(|e| e.into_inner());
        match memo.iter().find(|(d, ..)| *d == digest) {
            Some((_, slot, _)) => slot.clone(),
            None => {
                let slot = Slot::default();
                memo.push_back((digest, slot.clone(), 72 * packing.len()));
                while memo.len() > 1 && memo.iter().map(|(.., bytes)| bytes).sum::<usize>() > KEPT_BYTES {
                    memo.pop_front();
                }
                slot
            }
        }
    };
    // The slot's lock is held while computing, so that the tasks asking at the same time wait
    // for the one computation.
    let mut held = slot.lock().unwrap_or_else(|e| e.into_inner());
    if let Some(done) = held.as_ref() {
        return Ok((done.clone(), false));
    }
    let done = Arc::new(inflate_packing(packing, params, inflate_by, rin, fire)?);
    *held = Some(done.clone());
    Ok((done, true))
}
