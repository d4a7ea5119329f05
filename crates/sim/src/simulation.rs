//! The simulator: state, parameters and scratch together; force evaluation and velocity Verlet
//! in the order of LAMMPS `fix nve/sphere`.

use crate::contact::{Coefficients, WallGeometry, disk_wall_geometry, hertz_disk_wall, hertz_disk_wall_energy, wall_curvature};
use crate::error::{Result, SimError, Wall};
use crate::kernel::{Kernel, PairInputs, PairMass, RadiusClasses, pair_forces};
use crate::neighbor::{BLOCK, NeighborList, ZERO_SLOTS, wall_candidate};
use crate::params::{SimParams, WallModel};
use crate::pass::{DiskChunk, PairSums, Step};
use crate::state::{PosVel, State};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use std::sync::Mutex;
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};

/// What one wall felt in the last force evaluation.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct WallLoad {
    /// Number of disks touching the wall (centre-to-surface distance < radius).
    pub contacts: u32,
    /// Total force x the disks exert on the wall \[force\] (minus the sum of the wall forces on
    /// the disks; damping included).
    pub fx: f64,
    /// Total force y the disks exert on the wall \[force\].
    pub fy: f64,
    /// Sum over contacts of the normal force pushing the disks away from the wall, into the
    /// annulus \[force\]; positive when the wall is compressed.
    pub normal: f64,
}

impl WallLoad {
    /// Counts a contact whose force on the disk is `f`, with `radial` its component along the
    /// unit vector from the centre to the disk: the wall feels `-f`, and the normal force is
    /// `radial` on the inner wall, `-radial` on the outer one.
    #[inline]
    pub(crate) fn add_contact(&mut self, wall: Wall, f: [f64; 2], radial: f64) {
        self.contacts += 1;
        self.fx -= f[0];
        self.fy -= f[1];
        self.normal += match wall {
            Wall::Inner => radial,
            Wall::Outer => -radial,
        };
    }
}

/// Loads of both walls.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct WallLoads {
    pub inner: WallLoad,
    pub outer: WallLoad,
}

/// What a run calls after each step's force evaluation with the step count and the walls'
/// loads ([`Simulation::run_steps_observed`]).
pub type LoadObserver<'a> = &'a mut dyn FnMut(u64, &WallLoads);

/// Which parts of the force field an evaluation includes.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ForceMode {
    /// Everything: elastic, normal damping on the current velocities, viscous drag.
    Dynamic,
    /// Elastic part only (what the energy `U` is the potential of).
    Conservative,
}

/// Disks, walls, parameters and the scratch memory to advance them.
#[derive(Debug, Clone)]
pub struct Simulation {
    pub(crate) state: State,
    pub(crate) params: SimParams,
    pub(crate) coeffs: Coefficients,
    pub(crate) nl: NeighborList,
    pub(crate) loads: WallLoads,
    loads_energy: f64,
    /// Wall forces of the last evaluation per wall candidate (`nl.inner`, then `nl.outer`;
    /// `None` apart), added to the disks block by block.
    wall_f: Vec<Option<[f64; 2]>>,
    /// Per slab of disks, a window of the pair forces ([`NeighborList::window`]), two slots
    /// per pair (`f` and `-f`).
    rings: Vec<Vec<[f64; 2]>>,
    /// A split sweep's copies of the upper half's windows for the fill ([`Halves`]).
    fill_copies: Vec<Vec<[f64; 2]>>,
    /// The blocks of the last split sweep, and the middle of its passes and its first pass's
    /// offset from it ([`Halves`]).
    split: (usize, usize, isize),
    /// The window of pair energies of an evaluation with energy (empty until one runs).
    energy_ring: Vec<f64>,
    /// Sum of the pair energies of the last evaluation with energy, in pair order.
    pair_energy: f64,
    kernel: Kernel,
    /// Steps per sweep of a run and the fewest disks for more than one
    /// ([`Simulation::set_steps_per_sweep`]).
    sweep: (usize, usize),
    /// What the sweeps of several steps did ([`Simulation::sweep_stats`]).
    sweeps: SweepStats,
    /// The memory of a run's inner-wall schedule ([`WallSchedule`]).
    wall_schedule: std::collections::VecDeque<(f64, f64)>,
    /// The velocities at the last build of the disks a pass on several slabs advances after
    /// them ([`Restart`]).
    restart_aside: Vec<[f64; 2]>,
    /// Those disks, as ranges of storage indices.
    restart_ranges: Vec<std::ops::Range<usize>>,
}

const CHUNK: usize = 256;

/// One chunk of the records, fx and fy.
type DiskChunks<'a> = ((&'a mut [PosVel], &'a mut [f64]), &'a mut [f64]);

/// One slab's fx, fy and its window of pair forces.
type SlabChunk<'a> = ((&'a mut [f64], &'a mut [f64]), &'a mut Vec<[f64; 2]>);

/// One chunk of fx, fy and the records.
type KickChunk<'a> = ((&'a mut [f64], &'a mut [f64]), &'a mut [PosVel]);

impl Simulation {
    /// Validates `state` and `params`, checks the time step against the stability limit of
    /// this state, and builds the neighbour lists. The forces in `state` are kept as they are
    /// (a resumed run continues from them); call [`Simulation::setup_forces`] to start a run.
    pub fn new(mut state: State, params: SimParams) -> Result<Self> {
        params.validate()?;
        state.validate()?;
        // Neighbour and pair indices are u32, the pair index shifted by one bit.
        if state.len() > 1 << 27 {
            return Err(SimError::BadParam {
                name: "N",
                value: state.len() as f64,
                valid: "at most 2^27 disks",
            });
        }
        let coeffs = Coefficients::from(&params);
        let mut nl = NeighborList::default();
        let parallel = state.len() >= params.parallel_min_disks;
        nl.build(&mut state, params.skin, params.sort_interval, parallel);
        let sim = Self {
            state,
            params,
            coeffs,
            nl,
            loads: WallLoads::default(),
            loads_energy: 0.0,
            wall_f: Vec::new(),
            rings: Vec::new(),
            fill_copies: Vec::new(),
            split: (0, 0, 0),
            energy_ring: Vec::new(),
            pair_energy: 0.0,
            kernel: Kernel::detect(),
            sweep: (STEPS_PER_SWEEP, SWEEP_MIN_DISKS),
            sweeps: SweepStats::default(),
            wall_schedule: Default::default(),
            restart_aside: Vec::new(),
            restart_ranges: Vec::new(),
        };
        crate::timestep::check_time_step(&sim, sim.params.dt)?;
        Ok(sim)
    }

    /// The state.
    pub fn state(&self) -> &State {
        &self.state
    }

    /// Mutable access to the state; the neighbour lists are rebuilt before the next use.
    /// Lengths must not change; the next evaluation re-validates nothing but finiteness and
    /// walls, so call [`State::validate`] after larger edits.
    pub fn state_mut(&mut self) -> &mut State {
        self.nl.invalidate();
        &mut self.state
    }

    /// Gives the state back.
    pub fn into_state(self) -> State {
        self.state
    }

    /// The parameters.
    pub fn params(&self) -> &SimParams {
        &self.params
    }

    /// Changes the time step after checking it against the stability limit.
    pub fn set_dt(&mut self, dt: f64) -> Result<()> {
        self.refresh_neighbors()?;
        crate::timestep::check_time_step(self, dt)?;
        self.params.dt = dt;
        Ok(())
    }

    /// The pair kernel in use (by default the widest this CPU runs, [`Kernel::detect`]).
    pub fn kernel(&self) -> Kernel {
        self.kernel
    }

    /// Chooses the pair kernel; every kernel gives the same bits, so this changes only the
    /// speed. Fails with [`SimError::Unsupported`] when this CPU cannot run it.
    pub fn set_kernel(&mut self, kernel: Kernel) -> Result<()> {
        if !kernel.is_supported() {
            return Err(SimError::Unsupported { what: kernel.name() });
        }
        self.kernel = kernel;
        Ok(())
    }

    /// Wall loads of the last force evaluation.
    pub fn wall_loads(&self) -> WallLoads {
        self.loads
    }

    /// Heap memory held by the state and the scratch, in bytes (divide by N for the memory per
    /// disk): the sum of [`Simulation::memory_parts`].
    pub fn memory_bytes(&self) -> usize {
        self.memory_parts().iter().map(|p| p.1).sum()
    }

    /// Heap memory by part, in bytes, capacities as allocated: the state's records
    /// (`[x, y, vx, vy]`), forces, radii, masses and ids, the window of pair forces, and the
    /// neighbour search's lists and scratch.
    pub fn memory_parts(&self) -> Vec<(&'static str, usize)> {
        fn cap<T>(v: &Vec<T>) -> usize {
            v.capacity() * std::mem::size_of::<T>()
        }
        let st = &self.state;
        let mut parts = vec![
            ("records", cap(&st.pv)),
            ("forces", cap(&st.fx) + cap(&st.fy)),
            ("radii", cap(&st.radius)),
            ("masses", cap(st.mass_storage())),
            ("ids", cap(&st.id)),
            (
                "force window",
                self.rings.iter().chain(&self.fill_copies).map(cap).sum::<usize>() + cap(&self.energy_ring),
            ),
            ("wall forces", cap(&self.wall_f)),
        ];
        parts.extend(self.nl.memory_parts());
        parts
    }

    /// Number of neighbour-list builds and spatial re-sorts so far.
    pub fn neighbor_stats(&self) -> (u64, u64) {
        (self.nl.builds, self.nl.sorts)
    }

    /// Sets the inner wall's radius and radial velocity (for the next force evaluation).
    pub fn set_inner_wall(&mut self, r_in: f64, v_in: f64) -> Result<()> {
        check_inner_wall(r_in, v_in, self.state.r_out)?;
        self.state.r_in = r_in;
        self.state.v_in = v_in;
        Ok(())
    }

    /// Forces rebuilding the neighbour lists now (done at phase boundaries so that fresh and
    /// resumed runs re-sort at the same points).
    pub fn rebuild_neighbors(&mut self) {
        let parallel = self.parallel();
        self.nl.build(&mut self.state, self.params.skin, self.params.sort_interval, parallel);
    }

    /// Whether the passes run in parallel chunks: from `parallel_min_disks` disks on, when the
    /// pool they run in has more than one thread (on one, the chunks only cost time).
    fn parallel(&self) -> bool {
        self.state.len() >= self.params.parallel_min_disks && rayon::current_num_threads() > 1
    }

    /// Rebuilds the list when a disk has moved more than half the skin since its build (or the
    /// inner wall has, or the list is not built), after the disks moved by drifts of squared
    /// length at most `drift2` (non-finite: an error). The displacements are only computed
    /// when the list's bound on them ([`NeighborList::add_drift`]) cannot rule a rebuild out:
    /// the same decisions as computing them every step.
    fn ensure_neighbors(&mut self, drift2: f64, nonfinite: bool) -> Result<()> {
        if nonfinite {
            return Err(first_nonfinite(&self.state));
        }
        let built = self.nl.is_built_for(self.state.len());
        if built && !self.nl.needs_rebuild(0.0, self.state.r_in) && self.nl.add_drift(drift2, self.state.r_out) {
            #[cfg(test)]
            {
                // The bound holds: every displacement since the build is within it.
                let (d2, _) = self.nl.max_displacement2(&self.state, false);
                assert!(
                    d2.sqrt() <= self.nl.moved_bound(),
                    "displacement {} over the bound {}",
                    d2.sqrt(),
                    self.nl.moved_bound()
                );
            }
            return Ok(());
        }
        self.refresh_neighbors()
    }

    /// [`Self::ensure_neighbors`] with the displacements computed.
    fn refresh_neighbors(&mut self) -> Result<()> {
        let parallel = self.parallel();
        let (d2, bad) = self.nl.max_displacement2(&self.state, parallel);
        self.nl.checks += 1;
        if bad {
            return Err(first_nonfinite(&self.state));
        }
        if self.nl.needs_rebuild(d2, self.state.r_in) || !self.nl.is_built_for(self.state.len()) {
            self.nl.build(&mut self.state, self.params.skin, self.params.sort_interval, parallel);
        } else {
            self.nl.set_moved(d2, self.state.r_out);
        }
        Ok(())
    }

    /// LAMMPS `run` setup: the full forces (damping on the current velocities) at the current
    /// positions and walls, stored in the state.
    pub fn setup_forces(&mut self) -> Result<()> {
        self.refresh_neighbors()?;
        self.evaluate::<true, false>()?;
        Ok(())
    }

    /// Computes and stores the forces in `mode` at the current positions; returns the elastic
    /// energy `U` \[energy\].
    pub fn compute_forces(&mut self, mode: ForceMode) -> Result<f64> {
        self.refresh_neighbors()?;
        match mode {
            ForceMode::Dynamic => {
                self.evaluate::<true, true>()?;
            }
            ForceMode::Conservative => {
                self.evaluate::<false, true>()?;
            }
        }
        Ok(self.energy_sum())
    }

    /// Conservative forces without the energy, for the minimizer's inner loop.
    pub(crate) fn compute_conservative(&mut self, with_energy: bool) -> Result<f64> {
        self.refresh_neighbors()?;
        self.conservative(with_energy)
    }

    /// [`Self::compute_conservative`] after the disks moved, since the last evaluation, by
    /// position updates whose drifts have squared lengths at most `drifts` (0 for none; a NaN
    /// or infinite one ends in the error of a non-finite position): the displacements are
    /// computed only when the list's bound on them cannot rule a rebuild out, as in a run
    /// ([`Self::ensure_neighbors`]), so the same rebuilds, at the same iterations.
    pub(crate) fn compute_conservative_after(&mut self, with_energy: bool, drifts: [f64; 2]) -> Result<f64> {
        // The first drift into the bound (a refresh, if one comes, restarts it), the second
        // as a run's step adds its drift.
        self.nl.add_drift(drifts[0], self.state.r_out);
        self.ensure_neighbors(drifts[1], false)?;
        self.conservative(with_energy)
    }

    fn conservative(&mut self, with_energy: bool) -> Result<f64> {
        if with_energy {
            self.evaluate::<false, true>()?;
            Ok(self.energy_sum())
        } else {
            self.evaluate::<false, false>()?;
            Ok(f64::NAN)
        }
    }

    /// The elastic energy `U = sum (2/5) K_n sqrt(R_eff) d^(5/2)` over disk–disk and disk–wall
    /// contacts at the current positions (forces left untouched) \[energy\].
    pub fn potential_energy(&mut self) -> Result<f64> {
        // A rebuild may re-sort the disks: do it before saving the forces.
        self.refresh_neighbors()?;
        let fx = self.state.fx.clone();
        let fy = self.state.fy.clone();
        let (loads, loads_energy) = (self.loads, self.loads_energy);
        let result = self.evaluate::<false, true>().map(|()| self.energy_sum());
        self.state.fx = fx;
        self.state.fy = fy;
        self.loads = loads;
        self.loads_energy = loads_energy;
        result
    }

    fn energy_sum(&self) -> f64 {
        // Fixed order: pair order (deterministic for a given history of rebuilds).
        self.pair_energy + self.loads_energy
    }

    /// One force evaluation: pairs, inner wall, outer wall, then (if damped) viscous drag.
    fn evaluate<const DAMPED: bool, const ENERGY: bool>(&mut self) -> Result<()> {
        self.evaluate_contacts::<DAMPED, ENERGY>(None)?;
        if DAMPED {
            self.viscous_and_kick(None);
        }
        Ok(())
    }

    /// Pairs, inner wall, outer wall (no drag). With `advance`, each disk then gets the drag,
    /// this step's final half kick and the next step's first half kick and drift
    /// ([`crate::pass::kick_drift`] with `FINISH`) as soon as its forces are complete, block by
    /// block while the pass goes on (its records and forces are still in cache); returns the
    /// largest squared drift as bits, as [`crate::pass::kick_drift`] does (0 without
    /// `advance`). With `advance` the state's
    /// force arrays keep only the forces of the disks advanced after the slabs (the others'
    /// are used in the pass and dropped); without, they hold every disk's.
    ///
    /// No record is read while it is written: once a block's forces are complete no later pair
    /// of its slab reads its disks (pairs are numbered block by block of their lower storage
    /// index, and the pairs of the block's rows come before the block's sums), and the disks a
    /// slab shares with another (read by the other's pairs: [`kick_range`]) are advanced after
    /// all slabs are done. On a coincident-pair error with `advance` the disks already advanced
    /// stay so (the state is no longer at a whole step; the error names the two disks).
    fn evaluate_contacts<const DAMPED: bool, const ENERGY: bool>(&mut self, advance: Option<Step>) -> Result<u64> {
        debug_assert!(!(ENERGY && advance.is_some()));
        self.wall_forces::<DAMPED, ENERGY>()?;
        let parallel = self.parallel();
        let n = self.state.len();
        let st = &mut self.state;
        let pv = st.pv.as_mut_ptr();
        let inputs = pair_inputs(pv, &st.radius, &self.nl, self.coeffs);
        let kernel = self.kernel;
        let nl = &self.nl;
        let window = nl.window;
        let (sums, walls) = (sums_of(nl), wall_adds(nl, &self.wall_f));
        let adv = advance.map(|step| Advance {
            kick: Kick::new(step, kernel, &st.mass),
            pv,
        });
        // Slabs of whole blocks, one per thread, each with its own window of pair forces.
        let (slabs, slab_disks) = slab_layout(nl, parallel && !ENERGY);
        ensure_rings(&mut self.rings, slabs, window);
        if ENERGY {
            resize_window(&mut self.energy_ring, window, 0.0);
        }
        // (`eng`: the ring of pair energies, which only an evaluation with energy, on one slab,
        // takes.)
        let slab = |(s, ((fx, fy), ring)): (usize, SlabChunk<'_>), eng: &mut [f64]| {
            let mut energy = std::iter::empty::<f64>().sum::<f64>();
            let advance = adv.as_ref().map(|a| (a, kick_range(nl, n, slab_disks, slabs, s)));
            let (bad, worst) = fused_slab::<DAMPED, ENERGY>(kernel, &inputs, sums, nl, s * slab_disks, fx, fy, ring, (&mut energy, eng), walls, advance);
            (bad, energy, worst)
        };
        let (coincident, energy, mut worst) = if slabs > 1 {
            st.fx
                .par_chunks_mut(slab_disks)
                .zip(st.fy.par_chunks_mut(slab_disks))
                .zip(self.rings[..slabs].par_iter_mut())
                .enumerate()
                .map(|chunk| slab(chunk, &mut []))
                .reduce(|| (false, 0.0, 0), |a, b| (a.0 || b.0, 0.0, a.2.max(b.2)))
        } else {
            slab((0, ((&mut st.fx[..], &mut st.fy[..]), &mut self.rings[0])), &mut self.energy_ring[..])
        };
        if ENERGY {
            self.pair_energy = energy;
        }
        if coincident {
            return Err(first_coincident(&self.state, &self.nl));
        }
        if let Some(a) = &adv {
            // The disks each slab shared with another, now that no pair reads them.
            for r in deferred_ranges(nl, n, slabs, slab_disks) {
                // SAFETY: the pass is over: no pair reads these records any more.
                worst = worst.max(unsafe { a.advance(r.clone(), &mut st.fx[r.clone()], &mut st.fy[r]) });
            }
        }
        Ok(worst)
    }

    /// `f -= nu v` (LAMMPS `fix viscous`, the last force contribution), fused with the final
    /// half kick `v += (dt/2) f / m` of `fix nve/sphere` when `kick` gives `dt/2`.
    fn viscous_and_kick(&mut self, kick: Option<f64>) {
        let nu = self.params.nu;
        let parallel = self.parallel();
        let st = &mut self.state;
        let n = st.len();
        let (m, uniform) = (&st.mass[..], st.uniform_mass());
        let body = |(c, ((fx, fy), pv)): (usize, KickChunk<'_>)| {
            let base = c * CHUNK;
            for k in 0..fx.len() {
                let v = &mut pv[k].0;
                fx[k] -= nu * v[2];
                fy[k] -= nu * v[3];
                if let Some(dtf) = kick {
                    let dtfm = dtf / uniform.unwrap_or_else(|| m[base + k]);
                    v[2] += dtfm * fx[k];
                    v[3] += dtfm * fy[k];
                }
            }
        };
        let pv = &mut st.pv[..n];
        if parallel {
            st.fx
                .par_chunks_mut(CHUNK)
                .zip(st.fy.par_chunks_mut(CHUNK))
                .zip(pv.par_chunks_mut(CHUNK))
                .enumerate()
                .for_each(body);
        } else {
            st.fx
                .chunks_mut(CHUNK)
                .zip(st.fy.chunks_mut(CHUNK))
                .zip(pv.chunks_mut(CHUNK))
                .enumerate()
                .for_each(body);
        }
    }

    /// Disk–wall forces over the candidate lists, inner wall first, in id order, into
    /// `wall_f` (the force pass adds them to the disks), and the walls' loads and energy.
    fn wall_forces<const DAMPED: bool, const ENERGY: bool>(&mut self) -> Result<()> {
        let model = self.params.wall_model;
        let c = self.coeffs;
        let st = &self.state;
        let mut energy = 0.0;
        let mut loads = WallLoads::default();
        self.wall_f.clear();
        for wall in [Wall::Inner, Wall::Outer] {
            let (list, wall_radius) = match wall {
                Wall::Inner => (&self.nl.inner, st.r_in),
                Wall::Outer => (&self.nl.outer, st.r_out),
            };
            let side = WallSide::new(model, wall, wall_radius, st.v_in);
            let load = match wall {
                Wall::Inner => &mut loads.inner,
                Wall::Outer => &mut loads.outer,
            };
            #[cfg(target_arch = "x86_64")]
            if !ENERGY && self.kernel == Kernel::Avx512 {
                // SAFETY: the AVX-512 kernel is selected only where the CPU has it; the
                // candidates are disks of the state (the list's build).
                if unsafe { crate::walls::wall_forces_avx512::<DAMPED>(st, list, side, &c, &mut self.wall_f, load) } {
                    continue;
                }
            }
            for &i in list {
                let i = i as usize;
                let ri = st.radius[i];
                match side.contact::<DAMPED>(st.pv[i].0, ri, st.mass(i), &c) {
                    Ok(None) => self.wall_f.push(None),
                    Err(distance) => {
                        return Err(SimError::WallCrossed {
                            id: st.id[i],
                            wall,
                            distance,
                            wall_radius,
                        });
                    }
                    Ok(Some(WallContact { f: [fwx, fwy], rhat, delta })) => {
                        self.wall_f.push(Some([fwx, fwy]));
                        load.add_contact(wall, [fwx, fwy], fwx * rhat[0] + fwy * rhat[1]);
                        if ENERGY {
                            energy += hertz_disk_wall_energy(ri - delta, ri, side.rwall, c.kn);
                        }
                    }
                }
            }
        }
        self.loads = loads;
        self.loads_energy = energy;
        Ok(())
    }

    /// One velocity-Verlet step in LAMMPS `fix nve/sphere` order: half kick, drift, the inner
    /// wall moves to `r_in` (velocity `v_in`) for the new time, forces (all damping sees the
    /// half-step velocity), half kick.
    pub fn step(&mut self, r_in: f64, v_in: f64) -> Result<()> {
        check_inner_wall(r_in, v_in, self.state.r_out)?;
        let dt = self.params.dt;
        let dtf = 0.5 * dt;
        let parallel = self.parallel();
        let (drift2, nonfinite) = self.initial_integrate(dt, dtf, parallel);
        self.state.step += 1;
        self.state.r_in = r_in;
        self.state.v_in = v_in;
        self.ensure_neighbors(drift2, nonfinite)?;
        self.evaluate_contacts::<true, false>(None)?;
        self.viscous_and_kick(Some(dtf));
        Ok(())
    }

    /// `steps` velocity-Verlet steps, the inner wall at `wall(step)` = `(r_in, v_in)` for each
    /// new step count: the same bits as as many [`Simulation::step`] calls, with the drag and
    /// final half kick of one step and the first half kick and drift of the next done in the
    /// force pass, block by block as each disk's forces are complete (no pass of their own).
    /// On an error the state is left at a whole step, except when two touching disks have the
    /// same centre ([`SimError::CoincidentDisks`]): then some disks may already be advanced.
    /// After an error its forces (`fx`, `fy`) are not those of one step; after a run that
    /// returns `Ok` they are the last step's, drag included, as after [`Simulation::step`].
    pub fn run_steps<F: FnMut(u64) -> (f64, f64)>(&mut self, steps: u64, wall: F) -> Result<()> {
        self.run_with(steps, wall, None)
    }

    /// [`Simulation::run_steps`], calling `loads(step, wall_loads)` after each step's force
    /// evaluation with the walls' loads of that step (the new step count and what
    /// [`Simulation::wall_loads`] returns after as many [`Simulation::step`] calls): a
    /// measurement's per-step wall contacts without a pass of its own. A sweep of several steps
    /// keeps only its first step's loads, so such a run takes one step per sweep (the fused
    /// force pass); the bits are those of [`Simulation::run_steps`].
    pub fn run_steps_observed<F: FnMut(u64) -> (f64, f64)>(&mut self, steps: u64, wall: F, loads: LoadObserver<'_>) -> Result<()> {
        self.run_with(steps, wall, Some(loads))
    }

    fn run_with<F: FnMut(u64) -> (f64, f64)>(&mut self, steps: u64, mut wall: F, loads: Option<LoadObserver<'_>>) -> Result<()> {
        if steps == 0 {
            return Ok(());
        }
        let mut schedule = WallSchedule {
            first: self.state.step + 1,
            values: std::mem::take(&mut self.wall_schedule),
        };
        schedule.values.clear();
        let done = self.run_scheduled(steps, &mut wall, &mut schedule, loads);
        self.wall_schedule = schedule.values;
        done
    }

    /// [`Simulation::run_steps`] with the walls from `schedule`, and each step's wall loads to
    /// `observe` when given.
    fn run_scheduled<F: FnMut(u64) -> (f64, f64)>(
        &mut self,
        steps: u64,
        mut wall: F,
        schedule: &mut WallSchedule,
        mut observe: Option<LoadObserver<'_>>,
    ) -> Result<()> {
        let (r_in, v_in) = schedule.get(self.state.step + 1, &mut wall);
        check_inner_wall(r_in, v_in, self.state.r_out)?;
        let dt = self.params.dt;
        let dtf = 0.5 * dt;
        let parallel = self.parallel();
        let (mut drift2, mut nonfinite) = self.initial_integrate(dt, dtf, parallel);
        let advance = self.integrator_step(dt, dtf);
        // Several steps per sweep (from the first build of this run, whose state a restart
        // goes back to if a sweep crosses a list check; a long run builds at its first step),
        // or one.
        let per_sweep = if observe.is_some() { 1 } else { self.steps_per_sweep() };
        let mut restart: Option<Restart> = None;
        let mut resumed = false;
        let mut s = 0;
        while s < steps {
            if resumed {
                // Back at a build: its list check is done.
                resumed = false;
            } else {
                self.state.step += 1;
                (self.state.r_in, self.state.v_in) = schedule.get(self.state.step, &mut wall);
                let builds = self.nl.builds;
                self.ensure_neighbors(drift2, nonfinite)?;
                if s == 0 && self.nl.builds == builds && self.builds_early(per_sweep, steps) {
                    self.rebuild_neighbors();
                    self.sweeps.early_builds += 1;
                }
                if per_sweep > 1 && self.nl.builds != builds {
                    restart = Some(self.keep_restart(s));
                    schedule.keep_from(self.state.step);
                } else if restart.is_none() {
                    schedule.keep_from(self.state.step);
                }
            }
            if s + 1 < steps {
                let step = self.state.step;
                let next = schedule.get(step + 1, &mut wall);
                if check_inner_wall(next.0, next.1, self.state.r_out).is_ok() {
                    // The steps this sweep may take: the run's last is a pass of its own, and
                    // no wall of a later step may be invalid or call for a rebuild.
                    let mut k = 1;
                    if restart.is_some() {
                        let most = if self.sweep_threads() == 2 {
                            TWO_THREAD_SWEEPS * per_sweep
                        } else {
                            per_sweep
                        };
                        let most = (most as u64).min(steps - 1 - s) as usize;
                        while k < most {
                            let (r_in, _) = schedule.get(step + k as u64, &mut wall);
                            let (nr, nv) = schedule.get(step + k as u64 + 1, &mut wall);
                            if check_inner_wall(nr, nv, self.state.r_out).is_err() || self.nl.needs_rebuild(0.0, r_in) {
                                break;
                            }
                            k += 1;
                        }
                        while k > 1 && !self.sweep_looks_clear(k - 1, drift2) {
                            k -= 1;
                        }
                    }
                    if k > 1 {
                        let mut later = [(0.0, 0.0); MAX_SWEEP_STEPS];
                        for (j, w) in later[..k - 1].iter_mut().enumerate() {
                            *w = schedule.get(step + j as u64 + 1, &mut wall);
                        }
                        let walls = &later[..k - 1];
                        let swept = self.sweep(walls, advance)?;
                        self.sweeps.sweeps += 1;
                        // The checks between the sweep's steps, as a run of single steps would
                        // take them: each must find nothing to do.
                        let r_out = self.state.r_out;
                        let clear = swept.filter(|worst| {
                            (0..k - 1).all(|j| {
                                let (d2, bad) = drift(worst[j]);
                                !bad && !self.nl.needs_rebuild(0.0, walls[j].0) && self.nl.add_drift(d2, r_out)
                            })
                        });
                        if let Some(worst) = clear {
                            self.sweeps.steps += k as u64;
                            (drift2, nonfinite) = drift(worst[k - 1]);
                            // (The next step's walls are set as it begins.)
                            self.state.step = step + k as u64 - 1;
                            s += k as u64;
                            continue;
                        }
                        // Back to the build, and single steps from there to the next.
                        self.sweeps.restarts += 1;
                        let r = restart.take().unwrap_or_else(|| unreachable!("a sweep runs only after a build"));
                        self.restart(&r);
                        s = r.s;
                        resumed = true;
                        continue;
                    }
                    // Forces, then drag and final half kick of this step and first half kick
                    // and drift of the next, disk by disk in the same pass.
                    (drift2, nonfinite) = drift(self.evaluate_contacts::<true, false>(Some(advance))?);
                    if let Some(f) = observe.as_mut() {
                        f(self.state.step, &self.loads);
                    }
                    s += 1;
                    continue;
                }
            }
            self.evaluate_contacts::<true, false>(None)?;
            self.viscous_and_kick(Some(dtf));
            if let Some(f) = observe.as_mut() {
                f(self.state.step, &self.loads);
            }
            if s + 1 < steps {
                let next = schedule.get(self.state.step + 1, &mut wall);
                return check_inner_wall(next.0, next.1, self.state.r_out);
            }
            s += 1;
        }
        Ok(())
    }

    /// First half kick and drift of `fix nve/sphere`; returns the largest squared drift (a max:
    /// the same whatever the chunking) and whether it is not finite; when the list is not built
    /// for this state, infinity and whether a position is not finite.
    fn initial_integrate(&mut self, dt: f64, dtf: f64, parallel: bool) -> (f64, bool) {
        if self.nl.is_built_for(self.state.len()) {
            return self.first_kick_drift(dt, dtf, parallel);
        }
        let st = &mut self.state;
        let n = st.len();
        for i in 0..n {
            let dtfm = dtf / st.mass(i);
            let d = &mut st.pv[i].0;
            d[2] += dtfm * st.fx[i];
            d[3] += dtfm * st.fy[i];
            d[0] += dt * d[2];
            d[1] += dt * d[3];
        }
        let bad = st.pv[..n].iter().any(|d| !(d.0[0].is_finite() && d.0[1].is_finite()));
        (f64::INFINITY, bad)
    }

    /// The integrator's constants for a step of `dt` (`dtf = dt / 2`).
    fn integrator_step(&self, dt: f64, dtf: f64) -> Step {
        Step {
            nu: self.params.nu,
            dt,
            dtf,
            uniform_mass: self.state.uniform_mass(),
        }
    }

    /// The first half kick and drift ([`crate::pass::kick_drift`] without `FINISH`) over all
    /// disks, in chunks (in parallel when `parallel`).
    fn first_kick_drift(&mut self, dt: f64, dtf: f64, parallel: bool) -> (f64, bool) {
        let step = self.integrator_step(dt, dtf);
        let st = &mut self.state;
        let n = st.len();
        let kick = Kick::new(step, self.kernel, &st.mass);
        let body = |(c, ((pv, fx), fy)): (usize, DiskChunks<'_>)| kick.run::<false>(pv, fx, fy, c * CHUNK);
        let pv = &mut st.pv[..n];
        let worst = if parallel {
            pv.par_chunks_mut(CHUNK)
                .zip(st.fx.par_chunks_mut(CHUNK))
                .zip(st.fy.par_chunks_mut(CHUNK))
                .enumerate()
                .map(body)
                .reduce(|| 0, u64::max)
        } else {
            let mut worst = 0;
            for chunk in pv.chunks_mut(CHUNK).zip(st.fx.chunks_mut(CHUNK)).zip(st.fy.chunks_mut(CHUNK)).enumerate() {
                worst = worst.max(body(chunk));
            }
            worst
        };
        drift(worst)
    }

    /// The round-off of the conservative forces at the current positions \[force\]: the largest
    /// over disks of `sqrt(sum_c (k_c u_c)^2)`, where a contact `c` of stiffness
    /// `k_c = dF/d delta = (3/2) K_n sqrt(R_eff delta)` (Hertz) changes its force by `k_c u_c`
    /// when its overlap moves by `u_c`, the spacing of doubles at the contact's largest
    /// coordinate (positions are known to that, and the minimum in exact arithmetic is not
    /// representable). A minimizer cannot bring `max_i |F_i|` much below this.
    pub fn force_round_off(&mut self) -> Result<f64> {
        // The touching pairs (and a rebuilt list when one is due).
        let pairs = self.contacts()?.pairs;
        let st = &self.state;
        let kn = self.coeffs.kn;
        let ulp = |v: f64| {
            let a = v.abs();
            a.next_up() - a
        };
        let mut var = vec![0.0f64; st.len()];
        for (i, j) in pairs.into_iter().map(|(i, j)| (i as usize, j as usize)) {
            let (ri, rj) = (st.radius[i], st.radius[j]);
            let d = ri + rj - (st.x(i) - st.x(j)).hypot(st.y(i) - st.y(j));
            let k = 1.5 * kn * (d.max(0.0) * ri * rj / (ri + rj)).sqrt();
            let u = ulp(st.x(i).abs().max(st.y(i).abs()).max(st.x(j).abs()).max(st.y(j).abs()));
            var[i] += (k * u) * (k * u);
            var[j] += (k * u) * (k * u);
        }
        let model = self.params.wall_model;
        for (w, list, radius) in [(Wall::Inner, &self.nl.inner, st.r_in), (Wall::Outer, &self.nl.outer, st.r_out)] {
            let rwall = wall_curvature(model, w, radius);
            for &i in list {
                let i = i as usize;
                if let WallGeometry::Contact { delta, .. } = disk_wall_geometry(w, st.x(i), st.y(i), st.radius[i], radius) {
                    let ri = st.radius[i];
                    let d = ri - delta;
                    let k = 1.5 * kn * (d * ri * rwall / (rwall + ri)).sqrt();
                    let u = ulp(st.x(i).abs().max(st.y(i).abs()).max(radius));
                    var[i] += (k * u) * (k * u);
                }
            }
        }
        Ok(var.into_iter().fold(0.0, f64::max).sqrt())
    }

    /// Per-disk contact counts at the current positions (disk–disk and disk–wall, strict
    /// overlap), and the pair list `(i, j)` in storage indices with `i < j`.
    pub fn contacts(&mut self) -> Result<Contacts> {
        self.refresh_neighbors()?;
        let st = &self.state;
        let n = st.len();
        let mut per_disk = vec![0u32; n];
        let mut wall = vec![0u32; n];
        let mut pairs = Vec::new();
        for i in 0..n {
            for j in self.nl.row(i) {
                if j <= i {
                    continue;
                }
                let dx = st.x(i) - st.x(j);
                let dy = st.y(i) - st.y(j);
                let radsum = st.radius[i] + st.radius[j];
                if dx * dx + dy * dy < radsum * radsum {
                    per_disk[i] += 1;
                    per_disk[j] += 1;
                    pairs.push((i as u32, j as u32));
                }
            }
        }
        for (w, list, radius) in [(Wall::Inner, &self.nl.inner, st.r_in), (Wall::Outer, &self.nl.outer, st.r_out)] {
            for &i in list {
                let i = i as usize;
                if let WallGeometry::Contact { .. } = disk_wall_geometry(w, st.x(i), st.y(i), st.radius[i], radius) {
                    per_disk[i] += 1;
                    wall[i] += 1;
                }
            }
        }
        Ok(Contacts { per_disk, wall, pairs })
    }
}

/// Contacts of a configuration, in the simulator's storage order.
#[derive(Debug, Clone, PartialEq)]
pub struct Contacts {
    /// Contacts of each disk (other disks and walls).
    pub per_disk: Vec<u32>,
    /// Wall contacts of each disk (0, 1 or 2).
    pub wall: Vec<u32>,
    /// Touching pairs `(i, j)`, `i < j`, storage indices.
    pub pairs: Vec<(u32, u32)>,
}

impl Contacts {
    /// Rattlers by repeated removal: a disk with fewer than 3 contacts (d + 1 in two
    /// dimensions, walls and disks not yet removed counted) is a rattler and removed, until no
    /// disk is removed. Returns, in storage order, whether each disk is a rattler and its
    /// contacts that remain (with walls and non-rattlers).
    pub fn rattlers(&self) -> (Vec<bool>, Vec<u32>) {
        let n = self.per_disk.len();
        let mut count = self.per_disk.clone();
        let mut rattler = vec![false; n];
        let mut neighbours: Vec<Vec<u32>> = vec![Vec::new(); n];
        for &(i, j) in &self.pairs {
            neighbours[i as usize].push(j);
            neighbours[j as usize].push(i);
        }
        let mut changed = true;
        while changed {
            changed = false;
            for i in 0..n {
                if !rattler[i] && count[i] < 3 {
                    rattler[i] = true;
                    changed = true;
                    for &j in &neighbours[i] {
                        count[j as usize] = count[j as usize].saturating_sub(1);
                    }
                }
            }
        }
        (rattler, count)
    }
}

/// The largest squared drift and whether it is not finite, from its bits as the integrator
/// returns them ([`crate::pass::kick_drift`]).
fn drift(worst: u64) -> (f64, bool) {
    let worst = f64::from_bits(worst);
    (if worst.is_finite() { worst } else { 0.0 }, !worst.is_finite())
}

/// The wall forces a force pass adds, candidate by candidate in storage order.
#[derive(Clone, Copy)]
struct WallAdds<'a> {
    /// `NeighborList::walls_by_index`: indices into `inner` followed by `outer`.
    order: &'a [u32],
    inner: &'a [u32],
    outer: &'a [u32],
    /// Per candidate (the same indices): its wall force, `None` apart.
    f: &'a [Option<[f64; 2]>],
}

impl WallAdds<'_> {
    /// Adds to `bx`, `by` (the forces of the disks `first_disk..first_disk + bx.len()`) the
    /// wall forces of their candidates from the cursor `wc` on, inner wall first, as adding
    /// them after all pairs; `force(c, i)` gives candidate `c`'s force on disk `i`.
    #[inline(always)]
    fn add_block(&self, wc: &mut usize, first_disk: usize, bx: &mut [f64], by: &mut [f64], mut force: impl FnMut(u32, usize) -> Option<[f64; 2]>) {
        let last_disk = first_disk + bx.len();
        while let Some(&c) = self.order.get(*wc) {
            let i = wall_candidate(self.inner, self.outer, c) as usize;
            if i >= last_disk {
                break;
            }
            if let Some([wx, wy]) = force(c, i) {
                bx[i - first_disk] += wx;
                by[i - first_disk] += wy;
            }
            *wc += 1;
        }
    }
}

/// What the integrator's per-disk pass reads besides the disks' records and forces.
struct Kick<'a> {
    step: Step,
    kernel: Kernel,
    /// Per-disk masses, empty when all are equal.
    m: &'a [f64],
}

impl<'a> Kick<'a> {
    /// With the masses as the state stores them (one when all are equal).
    fn new(step: Step, kernel: Kernel, mass: &'a [f64]) -> Self {
        let m = if step.uniform_mass.is_some() { &[][..] } else { mass };
        Kick { step, kernel, m }
    }

    /// [`crate::pass::kick_drift`] on the disks `first..first + pv.len()`; returns the largest
    /// squared drift as bits.
    fn run<const FINISH: bool>(&self, pv: &mut [PosVel], fx: &mut [f64], fy: &mut [f64], first: usize) -> u64 {
        let m = if self.m.is_empty() { self.m } else { &self.m[first..first + pv.len()] };
        crate::pass::kick_drift::<FINISH>(self.kernel, DiskChunk { pv, fx, fy, m }, self.step)
    }
}

/// What a force pass needs to advance the disks once their forces are complete: the drag and
/// both half kicks and the drift ([`Kick::run`] with `FINISH`), on the records behind `pv`.
struct Advance<'a> {
    kick: Kick<'a>,
    /// The records of all disks (written only where no pair reads them at the same time).
    pv: *mut PosVel,
}

// SAFETY: `pv` is written only through disjoint slices, each by one thread, and never where a
// pair reads it at the same time (`Simulation::evaluate_contacts`); the rest is shared references.
unsafe impl Sync for Advance<'_> {}

impl Advance<'_> {
    /// Advances the disks `r`, whose forces are in `fx`, `fy`.
    ///
    /// # Safety
    /// No other reference to the records `r` is alive and no other thread reads them.
    unsafe fn advance(&self, r: std::ops::Range<usize>, fx: &mut [f64], fy: &mut [f64]) -> u64 {
        // SAFETY: as the caller guarantees; `r` is inside the records (it indexes fx, fy too).
        let pv = unsafe { std::slice::from_raw_parts_mut(self.pv.add(r.start), r.len()) };
        self.kick.run::<true>(pv, fx, fy, r.start)
    }
}

/// How many slabs of whole blocks a force pass runs (one per thread when `parallel`), and
/// their size in disks.
fn slab_layout(nl: &NeighborList, parallel: bool) -> (usize, usize) {
    let blocks = nl.blocks.len();
    let slabs = if parallel { rayon::current_num_threads().clamp(1, blocks.max(1)) } else { 1 };
    (slabs, blocks.div_ceil(slabs).max(1) * BLOCK)
}

/// The disks a fused pass on `slabs` slabs advances after them, because another slab's pairs
/// read them ([`kick_range`]): nonempty ranges of storage indices.
fn deferred_ranges(nl: &NeighborList, n: usize, slabs: usize, slab_disks: usize) -> impl Iterator<Item = std::ops::Range<usize>> + '_ {
    (0..slabs)
        .flat_map(move |s| {
            let slab = (s * slab_disks).min(n)..((s + 1) * slab_disks).min(n);
            let kick = kick_range(nl, n, slab_disks, slabs, s);
            [slab.start..kick.start, kick.end..slab.end]
        })
        .filter(|r| r.start < r.end)
}

/// At least `count` windows of `window` pair forces (two slots each, then
/// [`ZERO_SLOTS`], the first `-0.0`: [`NeighborList::zero_slot`]) in `rings`. Rings are
/// kept when fewer are needed (an evaluation with energy runs one slab, a sweep of several
/// steps runs a window per step), so that alternating passes never allocate.
fn ensure_rings(rings: &mut Vec<Vec<[f64; 2]>>, count: usize, window: usize) {
    if rings.len() < count {
        rings.resize_with(count, Vec::new);
    }
    for ring in &mut rings[..count] {
        resize_window(ring, 2 * window + ZERO_SLOTS, [0.0; 2]);
        ring[2 * window] = [-0.0; 2];
    }
}

/// The pairs a window of [`ensure_rings`] holds.
fn ring_pairs(ring: &[[f64; 2]]) -> usize {
    (ring.len() - ZERO_SLOTS) / 2
}

/// Resizes a window's memory to `len` ([`reserve_window`]).
fn resize_window<T: Clone>(v: &mut Vec<T>, len: usize, fill: T) {
    reserve_window(v, len);
    v.resize(len, fill);
}

/// Makes room for `len` values in a window's memory, growing it by a 32nd more than that
/// (not doubled, as `Vec` would: a window's length changes from build to build).
fn reserve_window<T>(v: &mut Vec<T>, len: usize) {
    if v.capacity() < len {
        v.reserve_exact(len + len / 32 - v.len());
    }
}

/// The incidence rows of the pair sums (the window of forces given per slab).
fn sums_of(nl: &NeighborList) -> PairSums<'_> {
    PairSums {
        off: &nl.offsets,
        inc: nl.entries(),
        pf: &[],
    }
}

/// The wall forces `f` of the list's candidates, as a force pass adds them.
fn wall_adds<'a>(nl: &'a NeighborList, f: &'a [Option<[f64; 2]>]) -> WallAdds<'a> {
    WallAdds {
        order: &nl.walls_by_index,
        inner: &nl.inner,
        outer: &nl.outer,
        f,
    }
}

/// What the pair kernels read: the records behind `rec`, the radii and the list's pairs.
fn pair_inputs<'a>(rec: *mut PosVel, radius: &'a [f64], nl: &'a NeighborList, c: Coefficients) -> PairInputs<'a> {
    PairInputs {
        rec,
        radius,
        pa: &nl.pair_a,
        pb: &nl.pair_b,
        mass: match nl.uniform_meff {
            Some(m) => PairMass::Uniform(m),
            None => PairMass::PerPair(&nl.pair_meff),
        },
        c,
        classes: nl.class_table.map(|table| RadiusClasses { pair: &nl.pair_class, table }),
    }
}

/// The disks of slab `s` (of `slabs`, `slab_disks` each) that no other slab's pairs read, so
/// that it may advance them during the pass: the slab without the disks up to the largest
/// index the earlier slabs' pairs read ([`NeighborList::chunk_reach`]), and without those from
/// the smallest storage index that the later slabs' pairs read ([`NeighborList::chunk_floor`]). The
/// padding pairs read the last disk, so with more than one slab it is left to the end too.
fn kick_range(nl: &NeighborList, n: usize, slab_disks: usize, slabs: usize, s: usize) -> std::ops::Range<usize> {
    let slab = (s * slab_disks).min(n)..((s + 1) * slab_disks).min(n);
    if slabs == 1 {
        return slab;
    }
    let mut start = slab.start;
    let before = &nl.blocks[..slab.start / BLOCK];
    if let Some(hi) = before.iter().filter(|b| b[1] > b[0]).map(|b| b[1] as usize).max() {
        let chunk = (hi.div_ceil(BLOCK) - 1).min(nl.chunk_reach.len() - 1);
        start = start.max(nl.chunk_reach[chunk] as usize + 1);
    }
    let mut end = slab.end.min(n - 1);
    let after = &nl.blocks[slab.end.div_ceil(BLOCK).min(nl.blocks.len())..];
    if let Some(lo) = after.iter().filter(|b| b[1] > b[0]).map(|b| b[0] as usize).min() {
        // The later slab reads the pairs from the chunk of `lo` on.
        if let Some(&floor) = nl.chunk_floor.get(lo / BLOCK) {
            end = end.min(floor as usize);
        }
    }
    start.min(slab.end)..end.max(start.min(slab.end))
}

/// Pair forces and their sums for the disks `first..first + fx.len()` (whole blocks from a
/// block boundary): each block's pairs are computed in [`BLOCK`]-sized chunks just before the
/// block needs them, into `ring` (a window of the pair forces, [`NeighborList::window`]), and
/// the block's sums read them there; then the block's wall forces are added, and with
/// `advance` its disks in the given range are advanced (until a coincident pair is found).
/// The forces go to `fx`, `fy` except those of the disks advanced here.
/// The forces and the order of every sum are those of computing all pairs first: a pair's
/// force does not depend on where it is stored. With `ENERGY` (one slab, from disk 0) the
/// energies are summed in pair order into `energy`, and every chunk a block needs is computed exactly
/// once. Returns whether a touching pair has coincident centres, and the advanced disks'
/// largest squared drift as bits.
#[allow(clippy::too_many_arguments)]
fn fused_slab<const DAMPED: bool, const ENERGY: bool>(
    kernel: Kernel,
    inputs: &PairInputs<'_>,
    sums: PairSums<'_>,
    nl: &NeighborList,
    first: usize,
    fx: &mut [f64],
    fy: &mut [f64],
    ring: &mut [[f64; 2]],
    (energy, eng): (&mut f64, &mut [f64]),
    walls: WallAdds<'_>,
    advance: Option<(&Advance<'_>, std::ops::Range<usize>)>,
) -> (bool, u64) {
    let blocks = &nl.blocks[..];
    let np = inputs.pa.len();
    // Pairs in the window (two slots each).
    let r = ring_pairs(ring);
    debug_assert!(!ENERGY || eng.len() == r);
    let mut ec = [0.0f64; BLOCK];
    let mut bad = false;
    let mut compute = |end: &mut usize, ring: &mut [[f64; 2]], eng: &mut [f64], bad: &mut bool| {
        let len = BLOCK.min(np - *end);
        let slot = 2 * (*end % r);
        let out = &mut ring[slot..slot + 2 * len];
        if ENERGY {
            let ec = &mut ec[..len];
            *bad |= pair_forces::<DAMPED, true>(kernel, inputs, *end, out, ec);
            eng[*end % r..*end % r + len].copy_from_slice(ec);
        } else {
            *bad |= pair_forces::<DAMPED, false>(kernel, inputs, *end, out, &mut []);
        }
        *end += len;
    };
    // The slab's first pair: the smallest that any of its blocks needs.
    let mine = &blocks[first / BLOCK..(first + fx.len()).div_ceil(BLOCK)];
    let mut end = mine.iter().filter(|b| b[1] > b[0]).map(|b| b[0] as usize).min().unwrap_or(0) / BLOCK * BLOCK;
    let mut wc = walls.order.partition_point(|&c| (wall_candidate(walls.inner, walls.outer, c) as usize) < first);
    let mut worst = 0u64;
    // A block's forces are summed here; with `advance` only the disks advanced after the pass
    // go to `fx`, `fy` (the others' forces are not needed after their advance, so the force
    // arrays are not streamed through memory every step).
    let (mut bx, mut by) = ([0.0f64; BLOCK], [0.0f64; BLOCK]);
    for (b, (fxb, fyb)) in fx.chunks_mut(BLOCK).zip(fy.chunks_mut(BLOCK)).enumerate() {
        let first_disk = first + b * BLOCK;
        let len = fxb.len();
        let last_disk = first_disk + len;
        let (bx, by) = (&mut bx[..len], &mut by[..len]);
        let [lo, hi] = blocks[first_disk / BLOCK];
        if hi > lo {
            while end < hi as usize {
                compute(&mut end, ring, eng, &mut bad);
            }
        }
        if ENERGY {
            // The block's own pairs are computed (its rows name them all): their energies in
            // row order, the order of summing all pairs in their numbering without the split.
            nl.row_order(first_disk / BLOCK, r, |k| *energy += eng[k]);
        }
        crate::pass::pair_sums(kernel, PairSums { pf: ring, ..sums }, first_disk, bx, by);
        // The block's wall forces, inner wall first: as adding them after all pairs.
        walls.add_block(&mut wc, first_disk, bx, by, |c, _| walls.f[c as usize]);
        // The disks advanced now: `first_disk + kept`.
        let mut kept = 0..0;
        if let Some((adv, kick)) = &advance {
            let (lo, hi) = (first_disk.max(kick.start), last_disk.min(kick.end));
            if lo < hi && !bad {
                kept = lo - first_disk..hi - first_disk;
                // SAFETY: these records are this slab's and no pair reads them any more (see
                // `Simulation::evaluate_contacts`); no other reference to them is alive.
                worst = worst.max(unsafe { adv.advance(lo..hi, &mut bx[kept.clone()], &mut by[kept.clone()]) });
            }
        }
        for r in [0..kept.start, kept.end..len] {
            fxb[r.clone()].copy_from_slice(&bx[r.clone()]);
            fyb[r.clone()].copy_from_slice(&by[r]);
        }
    }
    debug_assert!(!ENERGY || first == 0);
    (bad, worst)
}

fn check_inner_wall(r_in: f64, v_in: f64, r_out: f64) -> Result<()> {
    if !r_in.is_finite() {
        return Err(SimError::NonFinite { name: "r_in", value: r_in });
    }
    if !v_in.is_finite() {
        return Err(SimError::NonFinite { name: "v_in", value: v_in });
    }
    if !(r_in > 0.0 && r_in < r_out) {
        return Err(SimError::BadWalls { r_in, r_out });
    }
    Ok(())
}

fn first_nonfinite(st: &State) -> SimError {
    for i in 0..st.len() {
        for (field, value) in [
            ("x", st.x(i)),
            ("y", st.y(i)),
            ("vx", st.vx(i)),
            ("vy", st.vy(i)),
            ("fx", st.fx[i]),
            ("fy", st.fy[i]),
        ] {
            if !value.is_finite() {
                return SimError::NonFiniteDisk { id: st.id[i], field, value };
            }
        }
    }
    SimError::NonFinite {
        name: "position",
        value: f64::NAN,
    }
}

fn first_coincident(st: &State, nl: &NeighborList) -> SimError {
    for i in 0..st.len() {
        for j in nl.row(i) {
            if st.x(i) == st.x(j) && st.y(i) == st.y(j) {
                let (a, b) = (st.id[i].min(st.id[j]), st.id[i].max(st.id[j]));
                return SimError::CoincidentDisks { id_a: a, id_b: b };
            }
        }
    }
    SimError::CoincidentDisks { id_a: 0, id_b: 0 }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::neighbor::Entries;

    /// 6000 disks at random in an annulus (overlapping freely), random velocities, two masses.
    fn jumble() -> State {
        let mut rng = crate::rng::Rng::new(5);
        let (r_in, r_out) = (4.0, 42.0);
        let (mut x, mut y, mut radius, mut mass) = (Vec::new(), Vec::new(), Vec::new(), Vec::new());
        while x.len() < 6000 {
            let (px, py) = ((2.0 * rng.uniform() - 1.0) * r_out, (2.0 * rng.uniform() - 1.0) * r_out);
            let d = px.hypot(py);
            if d > r_in + 0.8 && d < r_out - 0.8 {
                let big = rng.uniform() < 0.5;
                x.push(px);
                y.push(py);
                radius.push(if big { 0.7 } else { 0.5 });
                mass.push(if big { 1.96 } else { 1.0 });
            }
        }
        let mut s = State::at_rest(x, y, radius, mass, r_in, r_out).unwrap();
        for i in 0..s.len() {
            s.set_velocity(i, [(i % 7) as f64 * 0.01 - 0.03, (i % 5) as f64 * 0.01 - 0.02]);
        }
        s
    }

    /// The bound on the displacements takes the rebuild decisions of computing them every
    /// step (the same builds at the same steps, the same bits), through single steps and the
    /// fused drive, with a moving inner wall; and it leaves out most of the computations.
    #[test]
    fn the_drift_bound_keeps_every_rebuild_step() {
        let p = SimParams {
            dt: 2e-4,
            ..SimParams::default()
        };
        let wall = |s: u64| (4.0 + 0.3 * (s as f64 * 0.004).sin(), 0.3 * 0.004 / 2e-4 * (s as f64 * 0.004).cos());
        let mut sims = [false, true].map(|exact| {
            let mut sim = Simulation::new(jumble(), p.clone()).unwrap();
            sim.nl.exact_every_step = exact;
            sim.setup_forces().unwrap();
            sim
        });
        for s in 1..=400 {
            for sim in &mut sims {
                let (r, v) = wall(s);
                sim.step(r, v).unwrap();
            }
            assert_eq!(sims[0].nl.builds, sims[1].nl.builds, "step {s}");
        }
        for _ in 0..20 {
            for sim in &mut sims {
                sim.run_steps(37, wall).unwrap();
            }
            assert_eq!(sims[0].nl.builds, sims[1].nl.builds, "step {}", sims[0].state.step);
        }
        let bits = |sim: &Simulation| sim.state.pv.iter().flat_map(|d| d.0).map(f64::to_bits).collect::<Vec<_>>();
        assert_eq!(bits(&sims[0]), bits(&sims[1]));
        let [a, b] = [&sims[0].nl, &sims[1].nl];
        assert!(a.builds >= 10, "{} builds", a.builds);
        assert!(3 * a.checks < b.checks, "{} of {} checks", a.checks, b.checks);
    }

    /// Runs that advance several steps per sweep over the disks give the bits of single
    /// steps: positions, velocities, forces, wall loads and the same builds, re-sorts and
    /// checks, for 2 to 8 steps per sweep, on one thread and on two, two masses, a moving inner
    /// wall (both wall models), runs of several lengths, every kernel; and so do sweeps that
    /// cross a list check and are undone (the prediction that they will not, forced).
    #[test]
    fn sweeps_of_several_steps_are_single_steps() {
        let p = SimParams {
            dt: 2e-4,
            parallel_min_disks: usize::MAX,
            ..SimParams::default()
        };
        let wall = |s: u64| (4.0 + 0.3 * (s as f64 * 0.004).sin(), 0.3 * 0.004 / 2e-4 * (s as f64 * 0.004).cos());
        let kernels: Vec<Kernel> = [Kernel::Portable, Kernel::Avx2, Kernel::Avx512]
            .into_iter()
            .filter(|k| k.is_supported())
            .collect();
        let bits = |sim: &Simulation| {
            let st = &sim.state;
            let mut b: Vec<u64> = st.pv.iter().flat_map(|d| d.0).map(f64::to_bits).collect();
            b.extend(st.fx.iter().chain(&st.fy).map(|v| v.to_bits()));
            let l = sim.wall_loads();
            b.extend([l.inner.fx, l.inner.fy, l.outer.fx, l.outer.fy].map(f64::to_bits));
            b.extend([st.step, sim.nl.builds, sim.nl.sorts, sim.nl.checks]);
            b
        };
        // (On two threads: two slabs for single steps, the sweeps' steps split in halves of
        // the blocks or, with `rounds`, in rounds.)
        // (`late`: the second thread of a sweep starts when the first is done.)
        // (`middle`: the split's first middle block, which then goes up and back by turns,
        // instead of moving to balance the halves.)
        let run =
            |kernel: Kernel, model: WallModel, threads: usize, per_sweep: usize, forced: bool, early: bool, late: bool, rounds: bool, middle: Option<usize>| {
                let p = SimParams {
                    wall_model: model,
                    parallel_min_disks: if threads > 1 { 1 } else { usize::MAX },
                    ..p.clone()
                };
                let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
                pool.install(|| {
                    let mut sim = Simulation::new(jumble(), p).unwrap();
                    sim.set_kernel(kernel).unwrap();
                    sim.set_steps_per_sweep(per_sweep, 0).unwrap();
                    sim.nl.predict_clear = forced;
                    sim.nl.early_build = early;
                    sim.nl.second_late = late;
                    sim.nl.rounds_only = rounds;
                    sim.nl.split_middle = middle;
                    sim.setup_forces().unwrap();
                    for steps in [700, 1, 2, 333, 900] {
                        sim.run_steps(steps, wall).unwrap();
                    }
                    sim
                })
            };
        let cases = kernels
            .iter()
            .map(|&k| (k, WallModel::Lammps))
            .chain([(Kernel::detect(), WallModel::Geometric)]);
        for (kernel, model) in cases {
            // Single steps with the sweeps' early builds (three runs are long enough), and
            // without: the same state.
            let single = run(kernel, model, 1, 1, false, true, false, false, None);
            let early_builds = 3;
            assert_eq!(
                single.sweep_stats(),
                SweepStats {
                    early_builds,
                    ..SweepStats::default()
                }
            );
            let plain = run(kernel, model, 1, 1, false, false, false, false, None);
            assert_eq!(plain.sweep_stats(), SweepStats::default());
            // (Disk by disk in id order: the lists were re-sorted at other steps.)
            let by_id = |sim: &Simulation| {
                let st = &sim.state;
                let mut disks: Vec<(u64, [u64; 6])> = (0..st.len())
                    .map(|i| {
                        (
                            st.id[i],
                            [st.pv[i].0[0], st.pv[i].0[1], st.pv[i].0[2], st.pv[i].0[3], st.fx[i], st.fy[i]].map(f64::to_bits),
                        )
                    })
                    .collect();
                disks.sort_unstable();
                let l = sim.wall_loads();
                (disks, [l.inner.fx, l.inner.fy, l.outer.fx, l.outer.fy].map(f64::to_bits), st.step)
            };
            assert!(by_id(&plain) == by_id(&single), "{kernel:?}, {model:?}: the early builds changed bits");
            assert!(plain.nl.builds < single.nl.builds);
            assert!(
                single.nl.builds >= 8 && single.nl.sorts >= 2,
                "{} builds, {} sorts",
                single.nl.builds,
                single.nl.sorts
            );
            let both = [1, 2];
            let threads: &[usize] = if kernel == Kernel::detect() && model == WallModel::Lammps {
                &both
            } else {
                &both[..1]
            };
            // On two threads split and in rounds, also with the second thread late to start
            // (the first then takes the upper halves, or every round), and split at fixed
            // middles (6, 8 and 16 of 24 blocks, and 4 blocks up by turns).
            let variants = threads
                .iter()
                .flat_map(|&t| {
                    [
                        (t, 2, false, false, false, None),
                        (t, 3, false, false, false, None),
                        (t, 4, false, false, false, None),
                        (t, 8, false, false, false, None),
                        (t, 4, true, false, false, None),
                        (t, 6, true, false, false, None),
                    ]
                })
                .chain(threads.iter().filter(|&&t| t == 2).flat_map(|&t| {
                    [
                        (t, 6, false, true, false, None),
                        (t, 3, true, true, false, None),
                        (t, 6, false, false, true, None),
                        (t, 4, true, false, true, None),
                        (t, 6, false, true, true, None),
                        (t, 6, false, false, false, Some(6)),
                        (t, 6, false, false, false, Some(16)),
                        (t, 2, false, false, false, Some(8)),
                    ]
                }));
            for (threads, per_sweep, forced, late, rounds, middle) in variants {
                let sim = run(kernel, model, threads, per_sweep, forced, false, late, rounds, middle);
                let SweepStats {
                    sweeps,
                    steps,
                    restarts,
                    split_passes,
                    ..
                } = sim.sweep_stats();
                assert_eq!(sim.sweep_stats().early_builds, early_builds);
                assert!(sweeps > 50, "{kernel:?} {per_sweep} per sweep: {sweeps} sweeps");
                // (On two threads most sweeps take more than the steps per sweep, split in
                // passes of half of them, or in rounds.)
                if threads == 2 && !forced {
                    assert!(steps > sweeps * per_sweep as u64, "{steps} steps in {sweeps} sweeps");
                }
                if threads == 2 && !rounds {
                    assert!(split_passes >= 2 * sweeps, "{split_passes} split passes in {sweeps} sweeps");
                } else {
                    assert_eq!(split_passes, 0);
                }
                assert!(
                    bits(&sim) == bits(&single),
                    "{kernel:?}, {model:?}, {threads} thread(s), {per_sweep} steps per sweep, forced {forced}, late {late}, rounds {rounds}, middle {middle:?}: other bits"
                );
                if forced {
                    assert!(restarts > 3, "{kernel:?}: {restarts} restarts");
                }
            }
        }
    }

    /// A run that observes each step's wall loads gives, step by step, the loads that single
    /// steps leave (both walls, every field), and ends in their bits, on one thread and two,
    /// with several steps per sweep asked for (an observed run takes one per sweep).
    #[test]
    fn observed_runs_report_each_steps_wall_loads_as_single_steps() {
        let wall = |s: u64| (4.0 + 0.3 * (s as f64 * 0.004).sin(), 0.3 * 0.004 / 2e-4 * (s as f64 * 0.004).cos());
        let key = |l: &WallLoads| [l.inner, l.outer].map(|w| (w.contacts, [w.fx, w.fy, w.normal].map(f64::to_bits)));
        let bits = |sim: &Simulation| {
            let st = &sim.state;
            let mut b: Vec<u64> = st.pv.iter().flat_map(|d| d.0).map(f64::to_bits).collect();
            b.extend(st.fx.iter().chain(&st.fy).map(|v| v.to_bits()));
            b.extend([st.step, sim.nl.builds]);
            b
        };
        for threads in [1, 2] {
            let p = SimParams {
                dt: 2e-4,
                parallel_min_disks: if threads > 1 { 1 } else { usize::MAX },
                ..SimParams::default()
            };
            let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
            pool.install(|| {
                let mut single = Simulation::new(jumble(), p.clone()).unwrap();
                single.setup_forces().unwrap();
                let mut expected = Vec::new();
                for s in 1..=600 {
                    let (r, v) = wall(s);
                    single.step(r, v).unwrap();
                    expected.push((s, key(&single.wall_loads())));
                }
                let mut run = Simulation::new(jumble(), p).unwrap();
                run.set_steps_per_sweep(6, 0).unwrap();
                run.setup_forces().unwrap();
                let mut seen = Vec::new();
                for steps in [1, 299, 2, 298] {
                    run.run_steps_observed(steps, wall, &mut |step, l| seen.push((step, key(l)))).unwrap();
                }
                assert!(expected.iter().any(|(_, k)| k[0].0 > 0), "the inner wall is touched");
                assert!(seen == expected, "{threads} thread(s): other loads");
                assert!(bits(&run) == bits(&single), "{threads} thread(s): other bits");
                assert_eq!(run.sweep_stats().sweeps, 0);
            });
        }
    }

    /// The AVX-512 wall forces (`crate::walls`) are the scalar loop's, bit for bit: the forces
    /// and both walls' loads, for both wall models, with and without damping and the damping
    /// limit, a moving inner wall, equal and unequal masses, candidates touching and apart;
    /// and a disk across a wall is the scalar loop's error.
    #[test]
    fn vector_wall_forces_are_the_scalar_loops() {
        if !Kernel::Avx512.is_supported() {
            return;
        }
        let (r_in, r_out) = (4.0, 12.0);
        let mut rng = crate::rng::Rng::new(3);
        let (mut x, mut y, mut radius) = (Vec::new(), Vec::new(), Vec::new());
        for k in 0..150 {
            let a = k as f64 * 0.7;
            let r = if k % 2 == 0 { 0.5 } else { 0.7 };
            // Alternately by the inner and the outer wall, from 0.8 r inside the wall's reach
            // to 1.2 r (apart).
            let gap = r * (0.8 + 0.4 * rng.uniform());
            let d = if k % 4 < 2 { r_in + gap } else { r_out - gap };
            x.push(d * a.cos());
            y.push(d * a.sin());
            radius.push(r);
        }
        let n = x.len();
        for masses in [vec![1.37; n], (0..n).map(|k| [1.3, 0.77, 2.9][k % 3]).collect()] {
            let mut state = State::at_rest(x.clone(), y.clone(), radius.clone(), masses, r_in, r_out).unwrap();
            for i in 0..n {
                state.set_velocity(i, [rng.uniform() - 0.5, rng.uniform() - 0.5]);
            }
            for (model, limit_damping) in [(WallModel::Lammps, false), (WallModel::Geometric, false), (WallModel::Geometric, true)] {
                let p = SimParams {
                    wall_model: model,
                    limit_damping,
                    dt: 1e-4,
                    ..SimParams::default()
                };
                let run = |kernel: Kernel, damped: bool| {
                    let mut sim = Simulation::new(state.clone(), p.clone()).unwrap();
                    sim.set_kernel(kernel).unwrap();
                    sim.set_inner_wall(r_in, 0.3).unwrap();
                    if damped {
                        sim.setup_forces().unwrap();
                    } else {
                        sim.compute_conservative(false).unwrap();
                    }
                    let l = sim.wall_loads();
                    let loads = [l.inner, l.outer].map(|w| (w.contacts, [w.fx, w.fy, w.normal].map(f64::to_bits)));
                    let f: Vec<u64> = sim.state.fx.iter().chain(&sim.state.fy).map(|v| v.to_bits()).collect();
                    (loads, f)
                };
                for damped in [true, false] {
                    let scalar = run(Kernel::Portable, damped);
                    assert!(scalar.0[0].0 > 10 && scalar.0[1].0 > 10, "{:?}", scalar.0);
                    assert_eq!(run(Kernel::Avx512, damped), scalar, "{model:?} limit {limit_damping} damped {damped}");
                }
            }
        }
        // A disk across the outer wall: the same error either way.
        let two = State::at_rest(vec![5.0, 11.9], vec![0.0, 0.0], vec![0.5; 2], vec![1.0; 2], r_in, r_out).unwrap();
        let errors: Vec<String> = [Kernel::Portable, Kernel::Avx512]
            .into_iter()
            .map(|k| {
                let mut sim = Simulation::new(two.clone(), SimParams::default()).unwrap();
                sim.set_kernel(k).unwrap();
                sim.state_mut().set_position(1, [12.1, 0.0]);
                format!("{:?}", sim.setup_forces().unwrap_err())
            })
            .collect();
        assert_eq!(errors[0], errors[1]);
        assert!(errors[0].contains("WallCrossed"), "{}", errors[0]);
    }

    /// Disks too far apart for any pair: the forces and the energy are zero, and a drive runs.
    #[test]
    fn a_state_without_pairs_has_zero_energy() {
        let x: Vec<f64> = (0..40).map(|k| 8.0 * ((k as f64) * 0.157).cos()).collect();
        let y: Vec<f64> = (0..40).map(|k| 8.0 * ((k as f64) * 0.157).sin()).collect();
        let state = State::at_rest(x, y, vec![0.1; 40], vec![1.0; 40], 2.0, 12.0).unwrap();
        let mut sim = Simulation::new(state, SimParams::default()).unwrap();
        assert_eq!(sim.nl.pairs, 0);
        assert_eq!(sim.potential_energy().unwrap(), 0.0);
        sim.setup_forces().unwrap();
        sim.run_steps(10, |_| (2.0, 0.0)).unwrap();
        assert!(sim.state.fx.iter().chain(&sim.state.fy).all(|&f| f == 0.0));
    }

    /// The windowed evaluation (pair forces computed block by block into a small ring, the
    /// narrow entries) gives the bits of holding every pair force at once (wide entries), with
    /// and without damping and energy, on one and two threads.
    #[test]
    fn windowed_pair_forces_match_the_whole_list() {
        let p = SimParams {
            parallel_min_disks: 1,
            dt: 2e-4,
            ..SimParams::default()
        };
        for threads in [1, 2] {
            let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
            pool.install(|| {
                let mut sim = Simulation::new(jumble(), p.clone()).unwrap();
                sim.set_padded_rows_from(0);
                sim.rebuild_neighbors();
                let whole = sim.nl.pair_a.len().div_ceil(BLOCK) * BLOCK;
                assert!(sim.nl.window < whole / 4, "window {} of {whole}", sim.nl.window);
                assert_ne!(sim.nl.ring_mask(), u32::MAX);
                let mut got = Vec::new();
                // Padded entries (as built), then unpadded narrow ones, then the whole list.
                for form in 0..3 {
                    match form {
                        0 => assert!(matches!(sim.nl.entries(), Entries::Padded(_))),
                        1 => {
                            sim.nl.use_unpadded_entries();
                            assert!(matches!(sim.nl.entries(), Entries::Narrow(_)));
                        }
                        _ => {
                            sim.nl.use_whole_list();
                            assert_eq!(sim.nl.ring_mask(), u32::MAX);
                        }
                    }
                    sim.evaluate_contacts::<true, false>(None).unwrap();
                    let damped = (sim.state.fx.clone(), sim.state.fy.clone());
                    sim.evaluate_contacts::<false, true>(None).unwrap();
                    let elastic = (sim.state.fx.clone(), sim.state.fy.clone(), sim.pair_energy);
                    got.push((damped, elastic));
                }
                let bits = |v: &[f64]| v.iter().map(|f| f.to_bits()).collect::<Vec<_>>();
                let (d0, e0) = &got[0];
                assert!(d0.0.iter().any(|&f| f != 0.0));
                assert!(e0.2 > 0.0);
                for (d1, e1) in &got[1..] {
                    assert_eq!(bits(&d0.0), bits(&d1.0));
                    assert_eq!(bits(&d0.1), bits(&d1.1));
                    assert_eq!(bits(&e0.0), bits(&e1.0));
                    assert_eq!(bits(&e0.1), bits(&e1.1));
                    assert_eq!(e0.2.to_bits(), e1.2.to_bits());
                }
            });
        }
    }

    /// A slab advances during the pass only disks that no other slab's pairs read: for 2 to 5
    /// slabs of a jumbled state (and of it re-sorted), the disks read by the pairs each slab
    /// computes (as `fused_slab` does, padding included) are outside every other slab's
    /// [`kick_range`], and once sorted the ranges leave out little.
    #[test]
    fn kick_ranges_avoid_every_record_another_slab_reads() {
        for sort_interval in [0, 1] {
            let p = SimParams {
                sort_interval,
                dt: 2e-4,
                ..SimParams::default()
            };
            let sim = Simulation::new(jumble(), p).unwrap();
            let (nl, n) = (&sim.nl, sim.state.len());
            let np = nl.pair_a.len();
            for slabs in 2..=5 {
                let slab_disks = nl.blocks.len().div_ceil(slabs) * BLOCK;
                let mut kept = 0;
                for s in 0..slabs {
                    let slab = (s * slab_disks).min(n)..((s + 1) * slab_disks).min(n);
                    let mine = &nl.blocks[slab.start / BLOCK..slab.end.div_ceil(BLOCK)];
                    let Some(lo) = mine.iter().filter(|b| b[1] > b[0]).map(|b| b[0] as usize).min() else {
                        continue;
                    };
                    let hi = mine.iter().map(|b| b[1] as usize).max().unwrap();
                    let pairs = lo / BLOCK * BLOCK..(hi.div_ceil(BLOCK) * BLOCK).min(np);
                    for t in (0..slabs).filter(|&t| t != s) {
                        let kick = kick_range(nl, n, slab_disks, slabs, t);
                        for k in pairs.clone() {
                            for d in [nl.pair_a[k] as usize, nl.pair_b[k] as usize] {
                                assert!(!kick.contains(&d), "{slabs} slabs: slab {s} reads disk {d} that slab {t} advances ({kick:?})");
                            }
                        }
                    }
                }
                for t in 0..slabs {
                    kept += kick_range(nl, n, slab_disks, slabs, t).len();
                }
                // (Unsorted, a disk's partners are anywhere in storage and little is kept.)
                if sort_interval > 0 {
                    assert!(kept > n * 2 / 3, "{slabs} slabs advance only {kept} of {n} disks in the pass");
                }
            }
        }
    }
}

/// What the sweeps of several steps of a simulation did ([`Simulation::sweep_stats`]).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct SweepStats {
    /// Sweeps of several steps taken.
    pub sweeps: u64,
    /// Steps they advanced (those of the sweeps undone not counted).
    pub steps: u64,
    /// Sweeps that crossed a list check and were undone (the run went back to its last build
    /// and on in single steps).
    pub restarts: u64,
    /// Lists built at a run's first step (of at least [`EARLY_BUILD_MIN_STEPS`]) so that its
    /// sweeps start there, when the list was not due for a rebuild.
    pub early_builds: u64,
    /// Passes of sweeps on two threads split in halves of the blocks, one per thread (the
    /// rest went in rounds, when the list's window does not allow the split).
    pub split_passes: u64,
}

/// From this many disks on a run advances several steps per sweep over the disks (below,
/// the state fits in the caches and one step per sweep is as fast).
pub const SWEEP_MIN_DISKS: usize = 50_000;

/// A sweep of several steps is taken when the displacements' bound stays clear of a list
/// check with each drift this many times as long as the last (the drifts change little from
/// step to step; a sweep that crosses a check anyway is undone, which costs time, not bits).
const SWEEP_DRIFT_GROWTH: f64 = 1.5;

/// A run of at least this many steps with several steps per sweep rebuilds the list at its
/// first step (unless that step rebuilds it anyway): the sweeps start from a build of the
/// run, and the list's own next build may be a few hundred steps away. A build costs about
/// as much as the time the sweeps save over a few dozen steps; where the list is built
/// changes no bit.
pub const EARLY_BUILD_MIN_STEPS: u64 = 100;

/// Steps per sweep by default ([`Simulation::set_steps_per_sweep`]).
pub const STEPS_PER_SWEEP: usize = 6;

/// The most steps one sweep over the disks advances ([`Simulation::set_steps_per_sweep`]).
pub const MAX_STEPS_PER_SWEEP: usize = 8;

/// On two threads a sweep may take this many times the steps per sweep, in rounds of about
/// half the steps per sweep: the threads take turns, each with its half of the windows, so
/// that one thread starts its next round while the other finishes its last, and the threads
/// wait for each other at the end of a sweep once per so many steps.
const TWO_THREAD_SWEEPS: usize = 4;

/// From this many blocks on a sweep on two threads may be split in halves of the blocks.
const SPLIT_MIN_BLOCKS: usize = 8;

/// The most blocks by which a split sweep's middle moves from one pass to the next.
const MAX_MIDDLE_SHIFT: usize = 4;

/// The most steps of a sweep.
const MAX_SWEEP_STEPS: usize = TWO_THREAD_SWEEPS * MAX_STEPS_PER_SWEEP;

/// The most rounds of a sweep on two threads.
const MAX_ROUNDS: usize = 2 * TWO_THREAD_SWEEPS;

/// A wall as one step's force pass sees it (the scalar loop, and the AVX-512 one in
/// `crate::walls`).
#[derive(Debug, Clone, Copy)]
pub(crate) struct WallSide {
    pub wall: Wall,
    /// The wall's radius \[length\].
    pub radius: f64,
    /// Its signed curvature radius in `R_eff` ([`wall_curvature`]) \[length\].
    pub rwall: f64,
    /// The wall's radial velocity when the contact sees it (the geometric model's inner wall)
    /// \[length/time\].
    pub moving: Option<f64>,
}

/// A disk's contact with a wall.
struct WallContact {
    /// The wall's force on the disk \[force\].
    f: [f64; 2],
    /// The unit vector from the centre to the disk.
    rhat: [f64; 2],
    /// The disk's distance from the wall's surface \[length\].
    delta: f64,
}

impl WallSide {
    /// The wall of `model` at radius `radius` (moving at `v_in` if it is the inner wall).
    fn new(model: WallModel, wall: Wall, radius: f64, v_in: f64) -> Self {
        WallSide {
            wall,
            radius,
            rwall: wall_curvature(model, wall, radius),
            // (Only the geometric model's inner wall moves under the contacts.)
            moving: matches!((model, wall), (WallModel::Geometric, Wall::Inner)).then_some(v_in),
        }
    }

    /// The contact of a disk `[x, y, vx, vy]` of radius `ri` and mass `m` with this wall
    /// (`None` apart), or the distance by which its centre has crossed it.
    #[inline]
    fn contact<const DAMPED: bool>(&self, [x, y, vx, vy]: [f64; 4], ri: f64, m: f64, c: &Coefficients) -> std::result::Result<Option<WallContact>, f64> {
        match disk_wall_geometry(self.wall, x, y, ri, self.radius) {
            WallGeometry::Apart => Ok(None),
            WallGeometry::Crossed { distance } => Err(distance),
            WallGeometry::Contact { delta, del, rhat } => {
                let vwall = match self.moving {
                    Some(v) => [v * rhat[0], v * rhat[1]],
                    None => [0.0, 0.0],
                };
                let vr = [vx - vwall[0], vy - vwall[1]];
                let ccel = hertz_disk_wall::<DAMPED>(delta, del, vr, ri, m, self.rwall, c);
                Ok(Some(WallContact {
                    f: [del[0] * ccel, del[1] * ccel],
                    rhat,
                    delta,
                }))
            }
        }
    }
}

/// Where a run can restart from when a sweep of several steps turns out to have crossed a
/// list check ([`Simulation::run_steps`]): the last build, whose positions the list keeps
/// (`x0`, `y0`), with the velocities then (held in the state's force arrays, which a fused
/// run does not use between its first and last step, but for the disks a pass on several
/// slabs advances after them: theirs are kept aside, `Simulation::restart_aside`).
#[derive(Debug, Clone, Copy)]
struct Restart {
    /// The run's step index and the state's step count at the build.
    s: u64,
    step: u64,
    r_in: f64,
    v_in: f64,
    checks: u64,
}

/// The inner wall's `(r_in, v_in)` by step, each asked of the caller once, kept from a
/// step on for a restart.
struct WallSchedule {
    /// The step of `values[0]`.
    first: u64,
    values: std::collections::VecDeque<(f64, f64)>,
}

impl WallSchedule {
    /// The wall at `step` (not before the first kept), asking `wall` for the steps up to it
    /// that it was not asked for yet, in order.
    fn get<F: FnMut(u64) -> (f64, f64)>(&mut self, step: u64, wall: &mut F) -> (f64, f64) {
        debug_assert!(step >= self.first);
        while self.first + (self.values.len() as u64) <= step {
            let k = self.first + self.values.len() as u64;
            self.values.push_back(wall(k));
        }
        self.values[(step - self.first) as usize]
    }

    /// Forgets the values before `step`.
    fn keep_from(&mut self, step: u64) {
        while self.first < step && !self.values.is_empty() {
            self.values.pop_front();
            self.first += 1;
        }
        self.first = self.first.max(step);
    }
}

/// One step of a sweep (its window of pair forces is kept beside it): the next pair to
/// compute, the next wall candidate, the next block, and what it found.
#[derive(Clone, Copy, Default)]
struct Wave {
    end: usize,
    wc: usize,
    next: usize,
    /// The walls of this step (for every step of the sweep but the first, whose wall forces
    /// are computed before it).
    walls: Option<[WallSide; 2]>,
    worst: u64,
    /// A coincident touching pair or a crossed wall.
    failed: bool,
}

/// One step of a sweep's upper half on two threads, going down the blocks: the blocks from
/// `next` on are done, and the pairs from `end` (a chunk's start) on are computed.
#[derive(Clone, Copy, Default)]
struct DownWave {
    next: usize,
    end: usize,
    /// The first wall candidate of the blocks done ([`WallAdds::order`]).
    wc: usize,
    /// As [`Wave::walls`].
    walls: Option<[WallSide; 2]>,
    worst: u64,
    failed: bool,
}

/// What a sweep's blocks read.
struct SweepInputs<'a> {
    kernel: Kernel,
    pairs: PairInputs<'a>,
    sums: PairSums<'a>,
    nl: &'a NeighborList,
    n: usize,
    walls: WallAdds<'a>,
    adv: Advance<'a>,
}

/// The rounds of a sweep on two threads: consecutive steps, taken in turn by the calling
/// thread (even rounds, the first of the windows) and another (odd rounds, the rest), each
/// round following the one before through its progress counter.
struct Rounds<'w> {
    waves: [Mutex<&'w mut [Wave]>; MAX_ROUNDS],
    count: usize,
    /// A round is run by the thread that claims it: the other thread claims its rounds in
    /// order and stops at the first it finds taken; this thread takes any round the other
    /// has not claimed when it gets there (so that it never waits for a thread that is not
    /// running, when the pool has none free), and then all the rest.
    claimed: [AtomicBool; MAX_ROUNDS],
    progress: [AtomicUsize; MAX_ROUNDS],
}

impl<'w> Rounds<'w> {
    /// The steps of `waves` in rounds of `sizes[0]`, `sizes[1]`, `sizes[0]`, ... steps.
    fn new(mut waves: &'w mut [Wave], sizes: [usize; 2]) -> Self {
        let mut rounds: [Mutex<&'w mut [Wave]>; MAX_ROUNDS] = Default::default();
        let mut count = 0;
        debug_assert!(sizes[0] > 0 && sizes[1] > 0 && waves.len() <= MAX_ROUNDS / 2 * (sizes[0] + sizes[1]));
        while !waves.is_empty() {
            let (round, rest) = waves.split_at_mut(sizes[count % 2].min(waves.len()));
            rounds[count] = Mutex::new(round);
            waves = rest;
            count += 1;
        }
        Rounds {
            waves: rounds,
            count,
            claimed: Default::default(),
            progress: Default::default(),
        }
    }

    /// Runs the rounds, round `r` with the windows `rings[r % 2]`; with `late`, the other
    /// thread starts only after this one is done (tests).
    fn run(&self, inputs: &SweepInputs, rings: [&mut [Vec<[f64; 2]>]; 2], abort: &AtomicBool, late: bool) {
        let rings = rings.map(Mutex::new);
        let round = |r: usize| {
            // (Uncontended: a round runs after the one before it on the same windows is done,
            // as its last block waits for the whole step before it.)
            let mut waves = self.waves[r].lock().unwrap_or_else(|e| e.into_inner());
            let mut rings = rings[r % 2].lock().unwrap_or_else(|e| e.into_inner());
            let after = r.checked_sub(1).map(|q| &self.progress[q]);
            let publish = (r + 1 < self.count).then(|| &self.progress[r]);
            inputs.run_group(&mut waves, &mut rings, after, publish, abort);
        };
        let claim = |r: usize| self.claimed[r].compare_exchange(false, true, Ordering::AcqRel, Ordering::Acquire).is_ok();
        let first_done = AtomicBool::new(false);
        // (`join` runs the first here; the second runs on another thread when one is free,
        // else here after the first, when it finds every round taken.)
        rayon::join(
            || {
                for r in 0..self.count {
                    if r % 2 == 0 || claim(r) {
                        round(r);
                    }
                }
                first_done.store(true, Ordering::Release);
            },
            || {
                if late {
                    while !first_done.load(Ordering::Acquire) {
                        std::hint::spin_loop();
                    }
                }
                for r in (1..self.count).step_by(2) {
                    if !claim(r) {
                        break;
                    }
                    round(r);
                }
            },
        );
    }
}

/// A sweep on two threads split in halves of the blocks, in passes of a few steps: the
/// calling thread takes the lower half up the blocks, another the upper half down, neither
/// reading what the other writes; then the calling thread fills in the gap that both leave
/// around the middle (its disks were the halves' partners at the step before), while the
/// other goes on with the next pass's upper half, down to where the gap starts until it is
/// filled. The calling thread moves the middle between passes so that the halves take as
/// long, its own with the fill.
struct Halves<'w> {
    /// The lower half's steps, `steps` in passes of `per_pass`.
    waves: Mutex<&'w mut [Wave]>,
    steps: usize,
    per_pass: usize,
    passes: usize,
    /// The upper half's side: its windows, and of its last pass its steps where they
    /// stopped and its time, and the copies of its windows that the fill reads. (One of
    /// each: the upper half's next pass ends only after the fill of this one.)
    upper: Mutex<&'w mut [Vec<[f64; 2]>]>,
    result: Mutex<UpperPass>,
    copies: Mutex<&'w mut [Vec<[f64; 2]>]>,
    /// Each step's walls (as [`Wave::walls`]).
    walls: [Option<[WallSide; 2]>; MAX_SWEEP_STEPS],
    /// Passes the upper half has done (its results published), and passes filled.
    upper_done: AtomicUsize,
    filled: AtomicUsize,
    /// The middle block of each pass (set before the pass before is marked filled).
    middle: [AtomicUsize; MAX_SWEEP_STEPS],
    /// Whether the upper half runs on the other thread (claimed by it on starting) or here
    /// (claimed here, when it had not started by the time its first pass was wanted).
    claimed: AtomicBool,
    /// The middle block of the passes after the first, and how many blocks above it the
    /// first pass's is (as the last sweep left them).
    base: usize,
    lead: isize,
    blocks: usize,
    /// Whether the middle, instead of balancing the halves, goes by turns from where it was
    /// first to the most above it and back (tests).
    fixed: bool,
}

/// One more wait of a thread for another (`idle` of them in a row): a spin, or from the
/// 4096th on, the core handed to the system.
fn back_off(idle: &mut u32) {
    *idle += 1;
    if *idle < 1 << 12 {
        std::hint::spin_loop();
    } else {
        std::thread::yield_now();
    }
}

/// The middle block at which every split sweep is split, when fixed (tests).
fn fixed_middle(nl: &NeighborList) -> Option<usize> {
    #[cfg(test)]
    return nl.split_middle;
    #[cfg(not(test))]
    {
        let _ = nl;
        None
    }
}

/// What the upper half of one pass of a split sweep left.
#[derive(Clone, Copy)]
struct UpperPass {
    waves: [DownWave; MAX_STEPS_PER_SWEEP],
    /// Its time, without the waits for the fill \[s\], and when it ended.
    busy: f64,
    ended: Option<std::time::Instant>,
}

impl<'w> Halves<'w> {
    /// The `waves` in passes of `per_pass` steps over `blocks` blocks, the upper half with the
    /// windows `upper` (at least `per_pass`) and `copies` (grown to `per_pass`), the middle
    /// at `base` but in the first pass `lead` blocks above it.
    fn new(
        waves: &'w mut [Wave],
        per_pass: usize,
        upper: &'w mut [Vec<[f64; 2]>],
        copies: &'w mut Vec<Vec<[f64; 2]>>,
        (base, lead): (usize, isize),
        blocks: usize,
        fixed: bool,
    ) -> Self {
        let mut walls = [None; MAX_SWEEP_STEPS];
        for (w, wave) in walls.iter_mut().zip(waves.iter()) {
            *w = wave.walls;
        }
        let passes = waves.len().div_ceil(per_pass);
        if copies.len() < per_pass {
            copies.resize_with(per_pass, Vec::new);
        }
        let none = UpperPass {
            waves: [DownWave::default(); MAX_STEPS_PER_SWEEP],
            busy: 0.0,
            ended: None,
        };
        let halves = Halves {
            steps: waves.len(),
            waves: Mutex::new(waves),
            per_pass,
            passes,
            upper: Mutex::new(&mut upper[..per_pass]),
            result: Mutex::new(none),
            copies: Mutex::new(&mut copies[..per_pass]),
            walls,
            upper_done: AtomicUsize::new(0),
            filled: AtomicUsize::new(0),
            middle: std::array::from_fn(|_| AtomicUsize::new(0)),
            claimed: AtomicBool::new(false),
            base,
            lead,
            blocks,
            fixed,
        };
        halves.middle[0].store(base.saturating_add_signed(lead).clamp(blocks / 8, blocks - blocks / 8), Ordering::Relaxed);
        halves
    }

    /// The steps of pass `p`.
    fn steps(&self, p: usize) -> std::ops::Range<usize> {
        p * self.per_pass..((p + 1) * self.per_pass).min(self.steps)
    }

    /// The upper half of pass `p`, from the last block down, then its results and copies.
    fn upper_pass(&self, inputs: &SweepInputs, p: usize, abort: &AtomicBool) {
        let t0 = std::time::Instant::now();
        let top = inputs.pairs.pa.len().div_ceil(BLOCK) * BLOCK;
        let steps = self.steps(p);
        let mut down = [DownWave {
            next: self.blocks,
            end: top,
            wc: inputs.walls.order.len(),
            ..DownWave::default()
        }; MAX_STEPS_PER_SWEEP];
        for (d, w) in down.iter_mut().zip(&self.walls[steps.clone()]) {
            d.walls = *w;
        }
        let down = &mut down[..steps.len()];
        // Before the pass before is filled, the first step goes no lower than where that
        // pass's last step of this half stopped (what lies below is the gap), nor than this
        // pass's middle may be (it is set with the fill).
        let floor = if p == 0 {
            0
        } else {
            let r = self.result.lock().unwrap_or_else(|e| e.into_inner());
            let stopped = r.waves[..self.steps(p - 1).len()].iter().map(|d| d.next).max().unwrap_or(0);
            stopped.max(self.middle[p - 1].load(Ordering::Relaxed) + MAX_MIDDLE_SHIFT)
        };
        let mut rings = self.upper.lock().unwrap_or_else(|e| e.into_inner());
        let limit = || {
            if self.filled.load(Ordering::Acquire) >= p {
                (self.middle[p].load(Ordering::Relaxed), true)
            } else {
                (floor, false)
            }
        };
        let waited = inputs.run_upper(down, &mut rings, limit, abort);
        {
            let mut copies = self.copies.lock().unwrap_or_else(|e| e.into_inner());
            for ((d, ring), copy) in down.iter().zip(rings.iter()).zip(copies.iter_mut()) {
                inputs.copy_for_fill(d, ring, copy);
            }
        }
        let mut r = self.result.lock().unwrap_or_else(|e| e.into_inner());
        r.waves[..down.len()].copy_from_slice(down);
        r.busy = t0.elapsed().as_secs_f64() - waited;
        r.ended = Some(std::time::Instant::now());
        drop(r);
        // (Release: the records this pass advanced are visible to whoever sees it.)
        self.upper_done.store(p + 1, Ordering::Release);
    }

    /// Runs the passes with the lower half's windows `rings`; with `late`, the other thread
    /// starts only after this one is done (tests). Returns the middle and the first pass's
    /// offset for the next sweep.
    fn run(&self, inputs: &SweepInputs, rings: &mut [Vec<[f64; 2]>], abort: &AtomicBool, late: bool) -> (usize, isize) {
        let blocks = self.blocks;
        let first_done = AtomicBool::new(false);
        let (mut base, mut lead) = (self.base, self.lead);
        rayon::join(
            || {
                let mut waves = self.waves.lock().unwrap_or_else(|e| e.into_inner());
                let mut here = false;
                for p in 0..self.passes {
                    let t0 = std::time::Instant::now();
                    let h = self.middle[p].load(Ordering::Relaxed);
                    let steps = self.steps(p);
                    inputs.run_lower(&mut waves[steps.clone()], rings, h, abort);
                    let lower = t0.elapsed().as_secs_f64();
                    let lower_ended = std::time::Instant::now();
                    // The upper half of this pass: done on the other thread, or here when
                    // that thread has not started (then every pass's is done here).
                    if !here && self.upper_done.load(Ordering::Acquire) <= p && !self.claimed.swap(true, Ordering::AcqRel) {
                        here = true;
                    }
                    if here && !abort.load(Ordering::Relaxed) {
                        self.upper_pass(inputs, p, abort);
                    }
                    let mut idle = 0u32;
                    while self.upper_done.load(Ordering::Acquire) <= p && !abort.load(Ordering::Relaxed) {
                        back_off(&mut idle);
                    }
                    if abort.load(Ordering::Relaxed) {
                        break;
                    }
                    let t1 = std::time::Instant::now();
                    let (down, busy, ended) = {
                        let r = self.result.lock().unwrap_or_else(|e| e.into_inner());
                        (r.waves, r.busy, r.ended)
                    };
                    let down = &down[..steps.len()];
                    {
                        let copies = self.copies.lock().unwrap_or_else(|e| e.into_inner());
                        inputs.fill(&mut waves[steps.clone()], rings, down, &copies);
                    }
                    for (w, d) in waves[steps.clone()].iter_mut().zip(down) {
                        w.worst = w.worst.max(d.worst);
                        w.failed |= d.failed;
                        if w.failed {
                            abort.store(true, Ordering::Relaxed);
                        }
                    }
                    // The next middle: a block moves from the slower half's side per
                    // difference in time of about a block's steps on both. After the first
                    // pass the upper half starts each pass while this thread fills the gap of
                    // the one before, and those passes set the middle (`base`). The first,
                    // which the upper half starts with no such lead and later, has its own
                    // offset from it (`lead`), set by when the two halves ended.
                    let mine = lower + t1.elapsed().as_secs_f64();
                    // (Moving the middle by a block moves a block's steps from one half's time
                    // to the other's: about twice their time over the difference.)
                    let per_block = (2.0 * (mine + busy) / blocks as f64).max(1e-12);
                    let most = MAX_MIDDLE_SHIFT as isize;
                    if p == 0 {
                        if let (Some(ended), false) = (ended, here) {
                            let late = ended.saturating_duration_since(lower_ended).as_secs_f64() - lower_ended.saturating_duration_since(ended).as_secs_f64();
                            lead = (lead + (late / per_block).round() as isize).clamp(-most, (blocks / 8) as isize);
                        }
                    } else {
                        base = base
                            .saturating_add_signed(((busy - mine) / per_block).round() as isize)
                            .clamp(h.saturating_sub(MAX_MIDDLE_SHIFT), h + MAX_MIDDLE_SHIFT);
                    }
                    base = base.clamp(blocks / 4, blocks - blocks / 4);
                    let next = if self.fixed {
                        // (Up and back, the most it may move.)
                        if p % 2 == 0 {
                            h + MAX_MIDDLE_SHIFT
                        } else {
                            h.saturating_sub(MAX_MIDDLE_SHIFT)
                        }
                    } else {
                        base
                    };
                    debug_assert!(next <= h + MAX_MIDDLE_SHIFT);
                    if p + 1 < self.passes {
                        self.middle[p + 1].store(next, Ordering::Relaxed);
                    }
                    // (Release: the gap's records are visible to the upper half's next pass.)
                    self.filled.store(p + 1, Ordering::Release);
                    if abort.load(Ordering::Relaxed) {
                        break;
                    }
                }
                first_done.store(true, Ordering::Release);
            },
            || {
                if late {
                    while !first_done.load(Ordering::Acquire) {
                        std::hint::spin_loop();
                    }
                }
                if self.claimed.swap(true, Ordering::AcqRel) {
                    return;
                }
                for p in 0..self.passes {
                    if abort.load(Ordering::Relaxed) {
                        break;
                    }
                    self.upper_pass(inputs, p, abort);
                }
            },
        );
        (base, lead)
    }
}

impl SweepInputs<'_> {
    /// The largest storage index (plus one) that `w`'s next block reads: its disks, and the
    /// partners of every pair computed up to the end of its own.
    fn reach(&self, w: &Wave) -> usize {
        let b = w.next;
        let last = ((b + 1) * BLOCK).min(self.n);
        let [lo, hi] = self.nl.blocks[b];
        let upto = if hi > lo { (hi as usize).max(w.end) } else { w.end };
        let reach = &self.nl.chunk_reach;
        if upto.div_ceil(BLOCK) * BLOCK > self.nl.pairs {
            // The chunks computed by then include the padding pairs, which read the last disk.
            return self.n;
        }
        let r = if upto == 0 || reach.is_empty() {
            0
        } else {
            reach[((upto - 1) / BLOCK).min(reach.len() - 1)] as usize + 1
        };
        r.max(last)
    }

    /// Runs the steps `waves` (with their windows `rings`) over every block, each step's next
    /// block as soon as the step before has advanced what it reads: the step before the first
    /// is another thread's, whose progress (blocks done) is `after`; this group's last step
    /// publishes its progress in `publish`. A step that fails sets `abort`, which stops all.
    fn run_group(&self, waves: &mut [Wave], rings: &mut [Vec<[f64; 2]>], after: Option<&AtomicUsize>, publish: Option<&AtomicUsize>, abort: &AtomicBool) {
        let blocks = self.n.div_ceil(BLOCK);
        let m = waves.len();
        let mut idle = 0u32;
        while waves[m - 1].next < blocks {
            if abort.load(Ordering::Relaxed) {
                break;
            }
            let mut moved = false;
            for j in 0..m {
                if waves[j].next >= blocks {
                    continue;
                }
                let ahead = if j > 0 {
                    Some(waves[j - 1].next)
                } else {
                    after.map(|p| p.load(Ordering::Acquire))
                };
                if let Some(ahead) = ahead
                    && ahead < blocks
                    && self.reach(&waves[j]) > (ahead * BLOCK).min(self.n)
                {
                    continue;
                }
                self.block(&mut waves[j], &mut rings[j]);
                moved = true;
                if waves[j].failed {
                    abort.store(true, Ordering::Relaxed);
                    break;
                }
                if j == m - 1
                    && let Some(p) = publish
                {
                    // (Release: the records this block advanced are visible to whoever sees it.)
                    p.store(waves[j].next, Ordering::Release);
                }
            }
            if moved {
                idle = 0;
            } else {
                // Waiting for the other thread's step.
                back_off(&mut idle);
            }
        }
        if let Some(p) = publish {
            // Done (or stopped): the other thread never waits past this.
            p.store(blocks, Ordering::Release);
        }
    }

    /// `w`'s next block: its pairs, sums, wall forces and advance, as [`fused_slab`] does it.
    fn block(&self, w: &mut Wave, ring: &mut [[f64; 2]]) {
        self.block_taking(w, ring, None);
    }

    /// [`Self::block`], but the chunks of pairs from `from.1` on are copied from `from.0`
    /// (their slots from pair `from.1` on, where a step going down the blocks computed them)
    /// instead of computed.
    #[inline(always)]
    fn block_taking(&self, w: &mut Wave, ring: &mut [[f64; 2]], from: Option<(&[[f64; 2]], usize)>) {
        let np = self.pairs.pa.len();
        let r = ring_pairs(ring);
        let b = w.next;
        w.next += 1;
        let [lo, hi] = self.nl.blocks[b];
        if hi > lo {
            while w.end < hi as usize {
                let l = BLOCK.min(np - w.end);
                let slot = 2 * (w.end % r);
                match from {
                    Some((src, start)) if w.end >= start => {
                        // (A copy too short cannot be, by `NeighborList::window_fits_down`; it
                        // would fail the sweep, which the run then undoes.)
                        let at = 2 * (w.end - start);
                        match src.get(at..at + 2 * l) {
                            Some(src) => ring[slot..slot + 2 * l].copy_from_slice(src),
                            None => w.failed = true,
                        }
                    }
                    _ => w.failed |= pair_forces::<true, false>(self.kernel, &self.pairs, w.end, &mut ring[slot..slot + 2 * l], &mut []),
                }
                w.end += l;
            }
        }
        self.sum_and_advance(b, ring, &mut w.wc, w.walls, &mut w.failed, &mut w.worst);
    }

    /// The smallest storage index that a step going down, `w`, reads at its next block
    /// (`w.next - 1`): its disks, and the partners of the pairs it computes there.
    fn floor_read(&self, w: &DownWave) -> usize {
        let b = w.next - 1;
        let first = b * BLOCK;
        let floor = self.nl.block_floor[b];
        let start = if floor == u32::MAX { w.end } else { floor as usize / BLOCK * BLOCK };
        if start < w.end {
            (self.nl.chunk_floor[start / BLOCK] as usize).min(first)
        } else {
            first
        }
    }

    /// `w`'s next block going down (`w.next - 1`): the chunks of pairs down to the block's
    /// floor ([`NeighborList::block_floor`]: every pair of its rows is then computed), its
    /// sums, wall forces and advance.
    fn block_down(&self, w: &mut DownWave, ring: &mut [[f64; 2]]) {
        let np = self.pairs.pa.len();
        let r = ring_pairs(ring);
        let b = w.next - 1;
        w.next = b;
        let floor = self.nl.block_floor[b];
        if floor != u32::MAX {
            let start = floor as usize / BLOCK * BLOCK;
            while w.end > start {
                let c = w.end - BLOCK;
                let l = BLOCK.min(np - c);
                let slot = 2 * (c % r);
                w.failed |= pair_forces::<true, false>(self.kernel, &self.pairs, c, &mut ring[slot..slot + 2 * l], &mut []);
                w.end = c;
            }
        }
        // (The wall candidates' cursor moves down to the block's first candidate.)
        let walls = &self.walls;
        while w.wc > 0 && wall_candidate(walls.inner, walls.outer, walls.order[w.wc - 1]) as usize >= b * BLOCK {
            w.wc -= 1;
        }
        let mut wc = w.wc;
        self.sum_and_advance(b, ring, &mut wc, w.walls, &mut w.failed, &mut w.worst);
    }

    /// Block `b`'s pair sums (from the window `ring`), wall forces (its candidates from the
    /// cursor `wc` on; the precomputed ones when `sides` is `None`, the sweep's first step)
    /// and advance; a crossed wall sets `failed`, and then nothing is advanced.
    #[inline(always)]
    fn sum_and_advance(&self, b: usize, ring: &[[f64; 2]], wc: &mut usize, sides: Option<[WallSide; 2]>, failed: &mut bool, worst: &mut u64) {
        let first_disk = b * BLOCK;
        let last_disk = (first_disk + BLOCK).min(self.n);
        let len = last_disk - first_disk;
        let (mut bx, mut by) = ([0.0f64; BLOCK], [0.0f64; BLOCK]);
        let (bx, by) = (&mut bx[..len], &mut by[..len]);
        crate::pass::pair_sums(self.kernel, PairSums { pf: ring, ..self.sums }, first_disk, bx, by);
        let walls = self.walls;
        walls.add_block(wc, first_disk, bx, by, |c, i| match &sides {
            None => walls.f[c as usize],
            Some(sides) => {
                let side = &sides[usize::from(c as usize >= walls.inner.len())];
                let kick = &self.adv.kick;
                let m = kick.step.uniform_mass.unwrap_or_else(|| kick.m[i]);
                // SAFETY: `i` is a disk of the state; its record is not being written.
                let rec = unsafe { (*self.adv.pv.add(i)).0 };
                match side.contact::<true>(rec, self.pairs.radius[i], m, &self.pairs.c) {
                    Ok(c) => c.map(|c| c.f),
                    Err(_) => {
                        *failed = true;
                        None
                    }
                }
            }
        });
        if !*failed {
            // SAFETY: no pair of this or a later step still to be computed reads these
            // records at their current step (the waves' gating in `Simulation::sweep`).
            *worst = (*worst).max(unsafe { self.adv.advance(first_disk..last_disk, bx, by) });
        }
    }

    /// The steps `waves` of a split sweep's lower half: up the blocks below `h`, each step's
    /// next block as soon as the step before has advanced what it reads, and each stopping
    /// where it would read what the step before did not advance (the first: block `h` on).
    fn run_lower(&self, waves: &mut [Wave], rings: &mut [Vec<[f64; 2]>], h: usize, abort: &AtomicBool) {
        let m = waves.len();
        let mut done = [false; MAX_STEPS_PER_SWEEP];
        while !done[m - 1] && !abort.load(Ordering::Relaxed) {
            for j in 0..m {
                if done[j] {
                    continue;
                }
                let (ahead, before_done) = if j == 0 { (h, true) } else { (waves[j - 1].next, done[j - 1]) };
                if waves[j].next < ahead && self.reach(&waves[j]) <= ahead * BLOCK {
                    self.block(&mut waves[j], &mut rings[j]);
                    if waves[j].failed {
                        abort.store(true, Ordering::Relaxed);
                        return;
                    }
                } else if before_done {
                    done[j] = true;
                }
            }
        }
    }

    /// The steps `waves` of a split sweep's upper half: down the blocks from the last, as
    /// [`Self::run_lower`] goes up. The first step reads nothing below the block `limit()`
    /// gives, which may move down until it says it is final; it stops only there.
    fn run_upper(&self, waves: &mut [DownWave], rings: &mut [Vec<[f64; 2]>], limit: impl Fn() -> (usize, bool), abort: &AtomicBool) -> f64 {
        let m = waves.len();
        let mut done = [false; MAX_STEPS_PER_SWEEP];
        let mut idle = 0u32;
        let (mut waited, mut since) = (0.0, None::<std::time::Instant>);
        while !done[m - 1] && !abort.load(Ordering::Relaxed) {
            let mut moved = false;
            for j in 0..m {
                if done[j] {
                    continue;
                }
                let (ahead, before_done) = if j == 0 { limit() } else { (waves[j - 1].next, done[j - 1]) };
                if waves[j].next > ahead && self.floor_read(&waves[j]) >= ahead * BLOCK {
                    self.block_down(&mut waves[j], &mut rings[j]);
                    moved = true;
                    if waves[j].failed {
                        abort.store(true, Ordering::Relaxed);
                        return waited;
                    }
                } else if before_done {
                    done[j] = true;
                    moved = true;
                }
            }
            if moved {
                idle = 0;
                if let Some(t) = since.take() {
                    waited += t.elapsed().as_secs_f64();
                }
            } else {
                // Waiting for the other half's gap to be filled.
                since.get_or_insert_with(std::time::Instant::now);
                back_off(&mut idle);
            }
        }
        if let Some(t) = since {
            waited += t.elapsed().as_secs_f64();
        }
        waited
    }

    /// Completes a split sweep's steps between where its halves stopped: step by step (each
    /// complete before the next), up the blocks from where the lower half's step `up[j]`
    /// stopped to where the upper half's `down[j]` did. The pairs below come from the lower
    /// half's windows `rings` (the step goes on in them), those the upper half computed from
    /// `copies[j]` (its window's slots from pair `down[j].end` on); the rest, between the two,
    /// join only disks of the gap.
    fn fill(&self, up: &mut [Wave], rings: &mut [Vec<[f64; 2]>], down: &[DownWave], copies: &[Vec<[f64; 2]>]) {
        for ((w, ring), (d, copy)) in up.iter_mut().zip(rings.iter_mut()).zip(down.iter().zip(copies)) {
            debug_assert!(w.next <= d.next && w.end <= d.end);
            while w.next < d.next && !w.failed {
                self.block_taking(w, ring, Some((copy, d.end)));
            }
        }
    }

    /// Copies from the window `ring` of the upper half's step `d` what the gap below it will
    /// read ([`Self::fill`]): the slots of the pairs from `d.end` to the highest that a block
    /// below `d.next` refers to.
    fn copy_for_fill(&self, d: &DownWave, ring: &[[f64; 2]], copy: &mut Vec<[f64; 2]>) {
        copy.clear();
        if d.next == 0 || d.next * BLOCK >= self.n {
            return;
        }
        let r = ring_pairs(ring);
        let np = self.pairs.pa.len();
        let need = (self.nl.block_top[d.next - 1] as usize).min(np).min(d.end + r);
        // (The copies are held between sweeps, and grow as the windows do.)
        reserve_window(copy, 2 * need.saturating_sub(d.end));
        let mut c = d.end;
        while c < need {
            let l = BLOCK.min(np - c);
            let slot = 2 * (c % r);
            copy.extend_from_slice(&ring[slot..slot + 2 * l]);
            c += l;
        }
    }
}

impl Simulation {
    /// Pads the rows of the pair sums to a fixed length, so that the sums run a fixed number
    /// of adds per row, from windows of `min_window` pairs of forces on, from the next build
    /// of the neighbour list; the default is 2048 pairs (64 KiB of forces). Only speed
    /// depends on it, never a bit of the results.
    pub fn set_padded_rows_from(&mut self, min_window: usize) {
        self.nl.pad_min_window = Some(min_window);
    }

    /// Whether the last build of the neighbour list padded the rows of the pair sums
    /// ([`Simulation::set_padded_rows_from`]; rows shorter than 4 entries on average are not).
    pub fn rows_padded(&self) -> bool {
        self.nl.is_padded()
    }

    /// Sets how many steps one sweep over the disks may advance in [`Simulation::run_steps`]
    /// (1 to [`MAX_STEPS_PER_SWEEP`]; on two threads a sweep takes up to four times as many,
    /// in rounds) and from how many disks on; the defaults are [`STEPS_PER_SWEEP`] and
    /// [`SWEEP_MIN_DISKS`]. Only speed depends on it, never a bit of the results.
    pub fn set_steps_per_sweep(&mut self, steps: usize, min_disks: usize) -> Result<()> {
        if !(1..=MAX_STEPS_PER_SWEEP).contains(&steps) {
            return Err(SimError::BadParam {
                name: "steps per sweep",
                value: steps as f64,
                valid: "1 to 8 (MAX_STEPS_PER_SWEEP)",
            });
        }
        self.sweep = (steps, min_disks);
        Ok(())
    }

    /// What the sweeps of several steps did so far.
    pub fn sweep_stats(&self) -> SweepStats {
        self.sweeps
    }

    /// Steps per sweep for this state: several from the size on where the state no longer
    /// fits in the caches, else one.
    fn steps_per_sweep(&self) -> usize {
        let (steps, min_disks) = self.sweep;
        if self.state.len() < min_disks.max(1) { 1 } else { steps }
    }

    /// The threads a sweep runs on: two when the force pass is parallel and the pool has two
    /// or more, else one.
    fn sweep_threads(&self) -> usize {
        if self.parallel() && rayon::current_num_threads() >= 2 { 2 } else { 1 }
    }

    /// Whether a run of `steps` steps, `per_sweep` per sweep, builds the list at its first
    /// step ([`EARLY_BUILD_MIN_STEPS`]).
    fn builds_early(&self, per_sweep: usize, steps: u64) -> bool {
        #[cfg(test)]
        let per_sweep = if self.nl.early_build { per_sweep.max(2) } else { per_sweep };
        per_sweep > 1 && steps >= EARLY_BUILD_MIN_STEPS
    }

    /// Whether the list's bound on the displacements is sure, with room to spare, to stay
    /// below half the skin over `steps` more drifts like the last (`drift2`), so that a sweep
    /// of `steps + 1` steps is unlikely to cross a check.
    fn sweep_looks_clear(&self, steps: usize, drift2: f64) -> bool {
        // Each drift taken as SWEEP_DRIFT_GROWTH times as long as the last.
        const G2: f64 = SWEEP_DRIFT_GROWTH * SWEEP_DRIFT_GROWTH;
        self.nl.bound_clear_after(steps, G2 * drift2, self.state.r_out)
    }

    /// Steps `k` = `walls.len() + 1` steps in one sweep over the disks: the forces of this
    /// step (the state's walls), the drag, kicks and drift of each, and the forces of the
    /// next `k - 1` steps at the walls `walls` (their `(r_in, v_in)`), each step's blocks
    /// following the previous step's as soon as every record they read has moved on. Each
    /// disk gets the operations of `k` fused steps in their order, so the bits are those of
    /// `k` force passes, provided no list check falls between them (the caller's to verify).
    /// Returns each step's largest squared drift as bits, or `None` when a step found a
    /// coincident touching pair or a crossed wall (the caller restarts; the state is then
    /// partly advanced).
    fn sweep(&mut self, walls: &[(f64, f64)], advance: Step) -> Result<Option<[u64; MAX_SWEEP_STEPS]>> {
        let k = walls.len() + 1;
        let per_sweep = self.steps_per_sweep();
        let two = self.sweep_threads() == 2;
        debug_assert!(k <= if two { TWO_THREAD_SWEEPS * per_sweep } else { per_sweep });
        self.wall_forces::<true, false>()?;
        let model = self.params.wall_model;
        let r_out = self.state.r_out;
        // The windows: one per step, or on two threads at most one per step of a sweep of
        // `per_sweep` steps (each thread's rounds use its half in turn).
        let (first, second) = if !two {
            (k, 0)
        } else if k <= per_sweep {
            (k / 2, k - k / 2)
        } else {
            (per_sweep / 2, per_sweep - per_sweep / 2)
        };
        ensure_rings(&mut self.rings, first + second, self.nl.window);
        let st = &mut self.state;
        let pv = st.pv.as_mut_ptr();
        let nl = &self.nl;
        let inputs = SweepInputs {
            kernel: self.kernel,
            pairs: pair_inputs(pv, &st.radius, nl, self.coeffs),
            sums: sums_of(nl),
            nl,
            n: st.len(),
            walls: wall_adds(nl, &self.wall_f),
            adv: Advance {
                kick: Kick::new(advance, self.kernel, &st.mass),
                pv,
            },
        };
        let mut waves = [Wave::default(); MAX_SWEEP_STEPS];
        for (w, &(r_in, v_in)) in waves[1..k].iter_mut().zip(walls) {
            w.walls = Some([WallSide::new(model, Wall::Inner, r_in, v_in), WallSide::new(model, Wall::Outer, r_out, v_in)]);
        }
        // Each step takes its next block when the step before has advanced every record the
        // block reads (a step's pairs read only disks from their block on, so the later steps'
        // advances never touch what an earlier step still reads). On two threads or more, the
        // sweep is split in halves of the blocks ([`Halves`]), or where the list's window does
        // not allow that, the steps go in rounds: the first on this thread, the next on
        // another, following it, and so on in turn (the records pass from one core to the
        // other once a round).
        let abort = AtomicBool::new(false);
        let (ring0, ring1) = self.rings[..first + second].split_at_mut(first);
        #[cfg(test)]
        let (late, rounds_only) = (self.nl.second_late, self.nl.rounds_only);
        #[cfg(not(test))]
        let (late, rounds_only) = (false, false);
        let blocks = inputs.n.div_ceil(BLOCK);
        if !two {
            inputs.run_group(&mut waves[..k], ring0, None, None, &abort);
        } else if nl.window_fits_down && blocks >= SPLIT_MIN_BLOCKS && !rounds_only {
            let (mut copies, mut split) = (std::mem::take(&mut self.fill_copies), self.split);
            if split.0 != blocks {
                split = (blocks, blocks / 2, 0);
            }
            let fixed = fixed_middle(nl);
            let start = fixed.map_or((split.1, split.2), |m| (m, 0));
            let halves = Halves::new(&mut waves[..k], first, ring1, &mut copies, start, blocks, fixed.is_some());
            (split.1, split.2) = halves.run(&inputs, ring0, &abort, late);
            self.sweeps.split_passes += halves.passes as u64;
            self.split = split;
            self.fill_copies = copies;
        } else {
            Rounds::new(&mut waves[..k], [first, second]).run(&inputs, [ring0, ring1], &abort, late);
        }
        if abort.load(Ordering::Relaxed) {
            return Ok(None);
        }
        let mut worst = [0u64; MAX_SWEEP_STEPS];
        for (w, wave) in worst.iter_mut().zip(&waves[..k]) {
            *w = wave.worst;
        }
        Ok(Some(worst))
    }

    /// The state of the last build for a restart of a run from it (the velocities go to the
    /// force arrays).
    fn keep_restart(&mut self, s: u64) -> Restart {
        let st = &mut self.state;
        let n = st.len();
        for (i, d) in st.pv[..n].iter().enumerate() {
            st.fx[i] = d.0[2];
            st.fy[i] = d.0[3];
        }
        // The disks a force pass on several slabs advances after it keep their forces in the
        // force arrays meanwhile: their velocities are kept aside.
        let mut ranges = std::mem::take(&mut self.restart_ranges);
        self.deferred_disks(&mut ranges);
        self.restart_aside.clear();
        for r in &ranges {
            self.restart_aside.extend(r.clone().map(|i| [self.state.fx[i], self.state.fy[i]]));
        }
        self.restart_ranges = ranges;
        Restart {
            s,
            step: self.state.step,
            r_in: self.state.r_in,
            v_in: self.state.v_in,
            checks: self.nl.checks,
        }
    }

    /// The disks that a fused force pass ([`Simulation::evaluate_contacts`] with an advance)
    /// advances after its slabs, when it runs several: at most two ranges per slab.
    fn deferred_disks(&self, out: &mut Vec<std::ops::Range<usize>>) {
        let (slabs, slab_disks) = slab_layout(&self.nl, self.parallel());
        out.clear();
        out.extend(deferred_ranges(&self.nl, self.state.len(), slabs, slab_disks));
    }

    /// Puts the state back to the build kept in `r`.
    fn restart(&mut self, r: &Restart) {
        // (The same disks as when kept: the list and the slabs are the same.)
        let mut aside = self.restart_aside.iter();
        for range in &self.restart_ranges {
            for i in range.clone() {
                let [vx, vy] = *aside.next().unwrap_or_else(|| unreachable!("kept for the same disks"));
                self.state.fx[i] = vx;
                self.state.fy[i] = vy;
            }
        }
        let st = &mut self.state;
        let (x0, y0) = self.nl.build_positions();
        let n = st.len();
        for (i, d) in st.pv[..n].iter_mut().enumerate() {
            d.0 = [x0[i], y0[i], st.fx[i], st.fy[i]];
        }
        st.step = r.step;
        st.r_in = r.r_in;
        st.v_in = r.v_in;
        self.nl.restart_bound();
        self.nl.checks = r.checks;
    }
}
