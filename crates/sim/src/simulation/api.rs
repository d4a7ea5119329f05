//! The `Simulation` struct and its public API: construction, access to the state and the
//! parameters, the pair kernel, memory, and the upkeep of the neighbour lists. Scratch
//! memory lives apart from the state in [`Scratch`].

use crate::contact::Coefficients;
use crate::error::{Result, SimError};
use crate::kernel::Kernel;
use crate::multistep::settings::{STEPS_PER_SWEEP, SWEEP_MIN_DISKS, SplitPoint, SweepSettings, SweepStats};
use crate::neighbor::NeighborList;
use crate::params::SimParams;
use crate::state::State;
use crate::timestep::check_time_step_of;
use crate::walls::WallLoads;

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
    /// The disks and walls: what a checkpoint saves.
    pub(crate) state: State,
    pub(crate) params: SimParams,
    pub(crate) coeffs: Coefficients,
    /// The neighbour lists, rebuilt from the state at the same points in fresh and resumed runs.
    pub(crate) nl: NeighborList,
    /// Wall loads of the last evaluation.
    pub(crate) loads: WallLoads,
    /// Sum of the wall energies of the last evaluation with energy.
    pub(crate) loads_energy: f64,
    /// Sum of the pair energies of the last evaluation with energy, in pair order.
    pub(crate) pair_energy: f64,
    pub(crate) kernel: Kernel,
    /// Steps per sweep of a run and the fewest disks for more than one
    /// ([`Simulation::set_steps_per_sweep`]).
    pub(crate) sweep_settings: SweepSettings,
    /// What the sweeps of several steps did ([`Simulation::sweep_stats`]).
    pub(crate) sweeps: SweepStats,
    /// Buffers the passes reuse (no bit of a result depends on what they held before).
    pub(crate) scratch: Scratch,
}

/// The memory a simulation's passes reuse from one evaluation to the next, apart from the
/// state: kept so that the step loop never allocates, never saved.
#[derive(Debug, Clone, Default)]
pub(crate) struct Scratch {
    /// Wall forces of the last evaluation per wall candidate (`nl.inner`, then `nl.outer`;
    /// `None` apart), added to the disks block by block.
    pub(crate) wall_f: Vec<Option<[f64; 2]>>,
    /// Per slab of disks, a window of the pair forces ([`NeighborList::window`]), two slots
    /// per pair (`f` and `-f`).
    pub(crate) rings: Vec<Vec<[f64; 2]>>,
    /// A split sweep's copies of the upper half's windows for the fill
    /// ([`crate::multistep::halves::Halves`]).
    pub(crate) fill_copies: Vec<Vec<[f64; 2]>>,
    /// Where the last split sweep split its blocks ([`SplitPoint`]).
    pub(crate) split: SplitPoint,
    /// The window of pair energies of an evaluation with energy (empty until one runs).
    pub(crate) energy_ring: Vec<f64>,
    /// The memory of a run's inner-wall schedule ([`crate::multistep::schedule::WallSchedule`]).
    pub(crate) wall_schedule: std::collections::VecDeque<(f64, f64)>,
    /// The velocities at the last build of the disks a pass on several slabs advances after
    /// them ([`crate::multistep::restart::Restart`]).
    pub(crate) restart_aside: Vec<[f64; 2]>,
    /// Those disks, as ranges of storage indices.
    pub(crate) restart_ranges: Vec<std::ops::Range<usize>>,
    /// FIRE's kicked velocities of the coming iteration, one per disk ([`crate::fire`]).
    pub(crate) fire_kick: Vec<[f64; 2]>,
}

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
            pair_energy: 0.0,
            kernel: Kernel::detect(),
            sweep_settings: SweepSettings {
                steps: STEPS_PER_SWEEP,
                min_disks: SWEEP_MIN_DISKS,
            },
            sweeps: SweepStats::default(),
            scratch: Scratch::default(),
        };
        check_time_step_of(&sim.state, &sim.params, &sim.nl, sim.params.dt)?;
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
        check_time_step_of(&self.state, &self.params, &self.nl, dt)?;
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
                self.scratch.rings.iter().chain(&self.scratch.fill_copies).map(cap).sum::<usize>() + cap(&self.scratch.energy_ring),
            ),
            ("wall forces", cap(&self.scratch.wall_f)),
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
    pub(crate) fn parallel(&self) -> bool {
        self.state.len() >= self.params.parallel_min_disks && rayon::current_num_threads() > 1
    }

    /// Rebuilds the list when a disk has moved more than half the skin since its build (or the
    /// inner wall has, or the list is not built), after the disks moved by drifts of squared
    /// length at most `drift2` (non-finite: an error). The displacements are only computed
    /// when the list's bound on them ([`NeighborList::add_drift`]) cannot rule a rebuild out:
    /// the same decisions as computing them every step.
    pub(crate) fn ensure_neighbors(&mut self, drift2: f64, nonfinite: bool) -> Result<()> {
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
    pub(crate) fn refresh_neighbors(&mut self) -> Result<()> {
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
}

pub(crate) fn check_inner_wall(r_in: f64, v_in: f64, r_out: f64) -> Result<()> {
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

pub(crate) fn first_nonfinite(st: &State) -> SimError {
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

pub(crate) fn first_coincident(st: &State, nl: &NeighborList) -> SimError {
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
