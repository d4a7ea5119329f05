//! Runs of many steps: the fused force pass of one step, or sweeps of several steps over the
//! disks while no list check falls between them, undone and redone in single steps if one
//! does.

use super::restart::Restart;
use super::schedule::WallSchedule;
use super::settings::{MAX_SWEEP_STEPS, TWO_THREAD_SWEEPS};
use crate::error::Result;
use crate::simulation::advance::drift;
use crate::simulation::api::{Simulation, check_inner_wall};
use crate::walls::LoadObserver;

impl Simulation {
    /// `steps` velocity-Verlet steps, the inner wall at `wall(step)` = `(r_in, v_in)` for each
    /// new step count: the same bits as as many [`Simulation::step`] calls, with the drag and
    /// final half kick of one step and the first half kick and drift of the next done in the
    /// force pass, block by block as each disk's forces are complete (no pass of their own).
    /// On an error the state is left at a whole step, except when two touching disks have the
    /// same centre ([`SimError::CoincidentDisks`](crate::SimError::CoincidentDisks)): then some disks may already be advanced.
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

    pub(crate) fn run_with<F: FnMut(u64) -> (f64, f64)>(&mut self, steps: u64, mut wall: F, loads: Option<LoadObserver<'_>>) -> Result<()> {
        if steps == 0 {
            return Ok(());
        }
        let mut schedule = WallSchedule {
            first: self.state.step + 1,
            values: std::mem::take(&mut self.scratch.wall_schedule),
        };
        schedule.values.clear();
        let done = self.run_scheduled(steps, &mut wall, &mut schedule, loads);
        self.scratch.wall_schedule = schedule.values;
        done
    }

    /// [`Simulation::run_steps`] with the walls from `schedule`, and each step's wall loads to
    /// `observe` when given.
    pub(crate) fn run_scheduled<F: FnMut(u64) -> (f64, f64)>(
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
}
