//! Force evaluation: the disk–wall forces, the fused pair pass over slabs of blocks (with the
//! integrator's advance when a run asks for it), and the viscous drag.

use super::advance::{Advance, CHUNK, Kick};
use super::api::{ForceMode, Simulation, first_coincident};
use super::slab::{deferred_ranges, fused_slab, kick_range, pair_inputs, slab_layout, sums_of, wall_adds};
use super::window::{ensure_rings, resize_window};
use crate::contact::hertz_disk_wall_energy;
use crate::error::{Result, SimError, Wall};
#[cfg(target_arch = "x86_64")]
use crate::kernel::Kernel;
use crate::pass::Step;
use crate::state::PosVel;
use crate::walls::{WallContact, WallLoads, WallSide};
use rayon::prelude::*;

/// One slab's fx, fy and its window of pair forces.
type SlabChunk<'a> = ((&'a mut [f64], &'a mut [f64]), &'a mut Vec<[f64; 2]>);

/// One chunk of fx, fy and the records.
type KickChunk<'a> = ((&'a mut [f64], &'a mut [f64]), &'a mut [PosVel]);

impl Simulation {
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

    pub(crate) fn conservative(&mut self, with_energy: bool) -> Result<f64> {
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

    pub(crate) fn energy_sum(&self) -> f64 {
        // Fixed order: pair order (deterministic for a given history of rebuilds).
        self.pair_energy + self.loads_energy
    }

    /// One force evaluation: pairs, inner wall, outer wall, then (if damped) viscous drag.
    pub(crate) fn evaluate<const DAMPED: bool, const ENERGY: bool>(&mut self) -> Result<()> {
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
    pub(crate) fn evaluate_contacts<const DAMPED: bool, const ENERGY: bool>(&mut self, advance: Option<Step>) -> Result<u64> {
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
        let (sums, walls) = (sums_of(nl), wall_adds(nl, &self.scratch.wall_f));
        let adv = advance.map(|step| Advance {
            kick: Kick::new(step, kernel, &st.mass),
            pv,
        });
        // Slabs of whole blocks, one per thread, each with its own window of pair forces.
        let (slabs, slab_disks) = slab_layout(nl, parallel && !ENERGY);
        ensure_rings(&mut self.scratch.rings, slabs, window);
        if ENERGY {
            resize_window(&mut self.scratch.energy_ring, window, 0.0);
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
                .zip(self.scratch.rings[..slabs].par_iter_mut())
                .enumerate()
                .map(|chunk| slab(chunk, &mut []))
                .reduce(|| (false, 0.0, 0), |a, b| (a.0 || b.0, 0.0, a.2.max(b.2)))
        } else {
            slab(
                (0, ((&mut st.fx[..], &mut st.fy[..]), &mut self.scratch.rings[0])),
                &mut self.scratch.energy_ring[..],
            )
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
    pub(crate) fn viscous_and_kick(&mut self, kick: Option<f64>) {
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
        // (One loop in two spellings, kept: rayon's parallel chunks and the plain ones, the
        // same body, whose bits do not depend on which runs.)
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
    pub(crate) fn wall_forces<const DAMPED: bool, const ENERGY: bool>(&mut self) -> Result<()> {
        let model = self.params.wall_model;
        let c = self.coeffs;
        let st = &self.state;
        let mut energy = 0.0;
        let mut loads = WallLoads::default();
        self.scratch.wall_f.clear();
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
                if unsafe { crate::walls::avx512::wall_forces_avx512::<DAMPED>(st, list, side, &c, &mut self.scratch.wall_f, load) } {
                    continue;
                }
            }
            for &i in list {
                let i = i as usize;
                let ri = st.radius[i];
                match side.contact::<DAMPED>(st.pv[i].0, ri, st.mass(i), &c) {
                    Ok(None) => self.scratch.wall_f.push(None),
                    Err(distance) => {
                        return Err(SimError::WallCrossed {
                            id: st.id[i],
                            wall,
                            distance,
                            wall_radius,
                        });
                    }
                    Ok(Some(WallContact { f: [fwx, fwy], rhat, delta })) => {
                        self.scratch.wall_f.push(Some([fwx, fwy]));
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
}
