//! The time step against the stability bound that `kappa run` applies, checked before
//! anything runs.
//!
//! The simulator refuses a `dt` at or beyond its Gershgorin bound (velocity Verlet needs
//! `dt max(w_max, eta_max) < 2`, the rates summed over each disk's Hertz contacts,
//! `kappa_sim::check_time_step`). `kappa run` meets that bound twice: at the random placement
//! that starts each packing (no contacts yet: the bound at a reference overlap, a function of
//! the parameters), and at the jammed packing that the tasks, the annulus moduli and the static
//! experiment start from, whose bound depends on the overlaps of a packing not yet prepared.
//! With `dt` left out, the packing is prepared at the simulator's default `dt` and its tasks run
//! at `t_c / 50` of the packing (`kappa_sim::default_time_step`), which heavy damping can also
//! put beyond the bound.
//!
//! `check` applies run's own bound to probe packings, prepared as the sweep's (its `[system]`,
//! `[packing]` and first [`PROBE_SEEDS`] seeds) but of only as many disks as fill an annulus of
//! the same inner radius, [`PROBE_WIDTH_RADII`] large radii wide (about 120 disks for the
//! paper's), and holds `dt` to [`PROBE_MARGIN`] of the least bound among them. A narrow annulus,
//! more of it near the walls, is compressed more at one `phi`, and its bound is lower. Measured
//! against the packings a run prepares: at phi 0.845 to 0.905, r0 4 and 12, 120 to 3,000 disks
//! (10 seeds each) and the 28 stored packings of 10,000 disks (results/regimes and paper),
//! every packing's own bound is 8% to 180% above the check's (the least margin at
//! phi 0.90, the largest near jamming). So `check` refuses what `run` would, and some steps just
//! below the bound that `run` would accept; the message says which bound it applied. A probe
//! that cannot be prepared gives no bound (the run's packing job then reports its own failure).
//! Three probes take about 0.06 s per geometry.

use std::collections::BTreeMap;

use kappa_sim::{SimError, SimParams, Simulation, contact_time, prepare_packing};

use crate::error::SweepError;
use crate::expand::{PackingTask, TaskGraph};
use crate::loaded::LoadedSweep;
use crate::resolve::{packing_params, sim_params};

/// Width of a probe's annulus, in large radii (three large diameters).
pub const PROBE_WIDTH_RADII: f64 = 6.0;

/// Seeds probed per packing geometry: the sweep's first ones.
pub const PROBE_SEEDS: usize = 3;

/// Iterations of a probe's final minimization at most: its overlaps are set by the
/// compression, and a stiff or strongly damped sweep must not keep `check` waiting.
pub const PROBE_FIRE_ITERATIONS: u64 = 50_000;

/// The fraction of the probes' lowest bound that `check` accepts: the bound of one seed's
/// packing scatters by about 5% around the others' (measured over 4 seeds of 60 to 150
/// disks).
pub const PROBE_MARGIN: f64 = 0.9;

/// What the probes of one packing geometry give.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ProbeBound {
    /// Disks per probe.
    pub disks: usize,
    /// The bound at the random placement (the first state `run` checks), the lowest over the
    /// probes \[time\].
    pub placement: f64,
    /// [`PROBE_MARGIN`] times the probes' lowest bound at their jammed packing \[time\].
    pub jammed: f64,
    /// The largest default time step `t_c / 50` of the probes' packings \[time\].
    pub default_dt: f64,
}

impl ProbeBound {
    /// The bound a given `dt` is held to: the lower of the two stages'.
    pub fn limit(&self) -> f64 {
        self.placement.min(self.jammed)
    }
}

/// The number of disks of an annulus of inner radius `r0`, [`PROBE_WIDTH_RADII`] large radii
/// wide, at packing fraction `phi`, of the 50:50 mixture of radii `a` and `b` (even, at most
/// `n`, at least 10).
pub fn probe_disks(n: u32, phi: f64, a: f64, b: f64, r0: f64) -> usize {
    let r_out = r0 + PROBE_WIDTH_RADII * b;
    // phi = n (a^2 + b^2) / (2 (r_out^2 - r0^2)): docs/physics.md §1, solved for n.
    let fill = 2.0 * phi * (r_out * r_out - r0 * r0) / (a * a + b * b);
    let even = 2 * (fill / 2.0).ceil().max(5.0) as usize;
    even.min(n as usize)
}

/// The probes of `packing` (its geometry, with `seeds` as the seeds), or `None` when no probe
/// could be prepared (the run's own packing job then says why).
pub fn probe(packing: &PackingTask, seeds: &[u64]) -> Option<ProbeBound> {
    let s = &packing.system;
    let disks = probe_disks(s.n, s.phi, s.radius_small, s.radius_large, s.r0);
    let sim = sim_params(s);
    let mut bound = ProbeBound {
        disks,
        placement: f64::INFINITY,
        jammed: f64::INFINITY,
        default_dt: 0.0,
    };
    let mut probed = 0;
    for &seed in seeds {
        let mut params = packing_params(&PackingTask { seed, ..packing.clone() });
        params.n = disks;
        params.final_max_iter = PROBE_FIRE_ITERATIONS;
        // Run's packing job checks its dt at the random placement first; a step no placement
        // takes makes that check give its bound, before any minimization.
        let huge = SimParams { dt: f64::MAX, ..sim.clone() };
        if let Err(SimError::UnstableTimeStep { limit, .. }) = prepare_packing(&params, &huge) {
            bound.placement = bound.placement.min(limit);
        }
        // The probe is prepared at the simulator's default step (FIRE's first step only), or
        // at half the placement's bound if that is lower, whatever the sweep's `dt`: so that
        // the bound does not move with the `dt` it judges.
        let prepare_dt = SimParams::default().dt.min(0.5 * bound.placement);
        let prepared = prepare_packing(&params, &SimParams { dt: prepare_dt, ..sim.clone() });
        let Ok((state, _)) = prepared else { continue };
        // Any positive step far inside the bound builds the simulation whose bound is read.
        let Ok(probe) = Simulation::new(state, SimParams { dt: 1e-12, ..sim.clone() }) else {
            continue;
        };
        let ct = contact_time(&probe);
        if ct.contacts == 0 {
            continue;
        }
        bound.jammed = bound.jammed.min(PROBE_MARGIN * ct.dt_limit);
        bound.default_dt = bound.default_dt.max(ct.dt_default);
        probed += 1;
    }
    (probed > 0 || bound.placement.is_finite()).then_some(bound)
}

/// Every time-step problem of the sweep `loaded` with the task graph `graph`: one per packing
/// geometry whose `dt` (given, or the defaults) `run` would refuse.
pub fn check_time_steps(loaded: &LoadedSweep, graph: &TaskGraph) -> Vec<SweepError> {
    // One geometry per [system] and [packing]; the seeds in the graph's order.
    let mut geometries: BTreeMap<String, (&PackingTask, Vec<u64>)> = BTreeMap::new();
    for p in &graph.packings {
        let key = serde_json::to_string(&(&p.system, &p.packing)).expect("serializable");
        geometries.entry(key).or_insert((p, Vec::new())).1.push(p.seed);
    }
    let mut out = Vec::new();
    for (packing, seeds) in geometries.values() {
        let Some(bound) = probe(packing, &seeds[..seeds.len().min(PROBE_SEEDS)]) else {
            continue;
        };
        // Where the geometry's parameters come from an axis, the message names the values.
        let axes: Vec<String> = graph
            .tasks
            .iter()
            .find(|t| t.packing_id == packing.id)
            .map(|t| {
                t.axes
                    .iter()
                    .filter(|(k, _)| k.starts_with("system.") || k.starts_with("packing."))
                    .map(|(k, v)| format!("{k} = {v}"))
                    .collect()
            })
            .unwrap_or_default();
        let on_axis = axes.iter().any(|a| a.starts_with("system.dt "));
        let others: Vec<&String> = axes.iter().filter(|a| !a.starts_with("system.dt ")).collect();
        let at = if others.is_empty() {
            String::new()
        } else {
            format!(" (at {})", others.iter().map(|a| a.as_str()).collect::<Vec<_>>().join(", "))
        };
        let how = format!(
            "`kappa run` refuses a dt at or above its packing's own stability bound, known only once the packing is prepared; this \
             is the bound at the start of a packing, {:.4e}, and {PROBE_MARGIN} of the least at {} probe packings of {} disks of this \
             [system] and [packing], {:.4e}, which larger packings' bounds exceed",
            bound.placement,
            seeds.len().min(PROBE_SEEDS),
            bound.disks,
            bound.jammed
        );
        let limit = bound.limit();
        match packing.system.dt {
            Some(dt) if dt >= limit => {
                let key = if on_axis { "sweep.axes.system.dt" } else { "system.dt" };
                out.push(loaded.error(
                    key,
                    format!("dt = {dt} is not below {limit:.4e}, the largest time step known to be stable here{at}"),
                    Some(format!("a time step below {limit:.4e}, or leave `dt` out for t_c / 50 of each packing ({how})")),
                ));
            }
            None if bound.placement <= SimParams::default().dt => out.push(loaded.error(
                "system.dt",
                format!(
                    "without `dt`, a packing is prepared at dt = {}, not below the stability bound {:.4e} at its start{at}: `kappa run` \
                     would refuse it",
                    SimParams::default().dt,
                    bound.placement
                ),
                Some(format!("set `dt` below {limit:.4e} in [system] ({how})")),
            )),
            None if bound.default_dt >= bound.jammed => out.push(loaded.error(
                "system.dt",
                format!(
                    "without `dt`, the tasks run at t_c / 50 of their packing (about {:.4e}), not below {:.4e}, the largest time step \
                     known to be stable here{at}: the damping dominates",
                    bound.default_dt, bound.jammed
                ),
                Some(format!("set `dt` below {limit:.4e} in [system], or lower gamma_n or nu ({how})")),
            )),
            _ => {}
        }
    }
    out
}
