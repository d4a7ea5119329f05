//! What the jobs of a plan will cost (`kappa plan`), and the wall time of `J` jobs at once.
//!
//! A job's CPU time is estimated phase by phase: its work (a task's drive disk-steps from its
//! protocol and its packing's time step, its minimizations' force evaluations, a packing's
//! preparation and moduli) at a rate: disk-steps of driving per CPU second (the measurement's;
//! the training's once its minimizations are taken out), disk force evaluations (FIRE
//! evaluations times disks) per CPU second. The rates, the force evaluations of a task and the
//! seconds of a packing are taken from the costs stored with the jobs already finished in the
//! results directory (`/cost`), those of the same size first; without any, from a calibration
//! on this machine ([`MachineCalibration`]) and the counts of the reference stores
//! ([`assumed_evaluations`], [`PREPARATION_EXPONENT`], [`MODULI_EXPONENT`]).
//!
//! CPU time, not wall time: it is what a job takes on a core of its own, whatever else the
//! machine runs. [`wall_seconds`] then schedules the jobs as the runner does, `J` at a time on
//! the machine's cores.

use std::collections::BTreeMap;

use kappa_protocol::cost::{CostPhase, JobCost};
use kappa_store::PackingRecord;
use kappa_sweep::expand::{PackingTask, ProtocolTask};

/// What a task has to do.
#[derive(Debug, Clone, PartialEq)]
pub struct TaskWork {
    /// Disks.
    pub disks: u64,
    /// A dynamic task (driven); `false`: the static experiment.
    pub dynamic: bool,
    /// Disk-steps of the training's drives.
    pub train_particle_steps: f64,
    /// Disk-steps of the measurement's drive.
    pub measure_particle_steps: f64,
    /// Minimizations per phase (the inflation's steps and its last one, one per training
    /// block, one per snapshot; the static experiment's inflation steps under `Static`): what
    /// the force evaluations are assumed from while no task has a cost.
    pub minimizations: BTreeMap<CostPhase, u32>,
    /// Models fitted times bands: what the fits' time is assumed from while no task has a cost.
    pub fitted_bands: usize,
    /// With `share_inflation`, what names the inflation it shares: its packing's id and what
    /// else fixes the inflation (the force field, the minimizer, `Delta`). The tasks of a plan
    /// with the same one inflate once.
    pub shared_inflation: Option<String>,
}

/// What a packing has to do.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PackingWork {
    /// Disks of the packing.
    pub disks: u64,
    /// Disks of its moduli box (`None` when `c_d` is given, not measured).
    pub moduli_disks: Option<u64>,
}

/// The work of a task: its drives' disk-steps from its packing's `c_d` and time step when
/// prepared, else from the defaults (`c_d` about 40, `dt` 1e-3 for the paper's material).
pub fn task_work(t: &ProtocolTask, packing: Option<&PackingRecord>) -> TaskWork {
    let s = &t.params.system;
    let p = &t.params.protocol;
    let disks = u64::from(s.n);
    // The inflation's steps are of at most a quarter of the smallest radius (the driver's and
    // the static experiment's rule).
    let rmin = s.radius_small.min(s.radius_large);
    let steps = (p.inflate / (0.25 * rmin)).ceil().max(1.0) as u32;
    if !t.params.experiment.is_dynamic() {
        return TaskWork {
            disks,
            dynamic: false,
            train_particle_steps: 0.0,
            measure_particle_steps: 0.0,
            minimizations: [(CostPhase::Static, steps)].into(),
            fitted_bands: 0,
            shared_inflation: None,
        };
    }
    let r_out = kappa_sim::outer_radius(s.n as usize, s.phi, s.radius_small, s.radius_large, s.r0);
    let (c_d, dt) = match packing {
        Some(k) => (k.units.c_d, k.dt_max),
        None => (t.params.units.c_d.value().unwrap_or(40.0), s.dt.unwrap_or(1e-3)),
    };
    // Whole steps between samples, as the driver's `Timing` makes them.
    let samples = f64::from(p.samples_per_period);
    let period = kappa_protocol::driver::drive_period(t.omega, r_out, c_d);
    let steps_per_period = samples * (period / (samples * dt) * (1.0 - 1e-12)).ceil().max(1.0);
    let n = f64::from(s.n);
    TaskWork {
        disks,
        dynamic: true,
        train_particle_steps: f64::from(p.blocks * p.train_cycles) * steps_per_period * n,
        measure_particle_steps: f64::from(p.measure_cycles) * steps_per_period * n,
        minimizations: [
            (CostPhase::Inflate, steps + 1),
            (CostPhase::Train, p.blocks),
            (CostPhase::Stationarity, p.stationarity_snapshots),
        ]
        .into(),
        fitted_bands: t.params.analysis.models.len() * t.params.analysis.bands as usize,
        shared_inflation: p.share_inflation.then(|| {
            // The packing's time step is its own: the id names it.
            let (sim, fire) = kappa_sweep::resolve::task_physics(t, 0.0);
            let what = serde_json::to_string(&(sim, fire, p.inflate)).expect("parameters always serialize");
            format!("{} {what}", t.packing_id)
        }),
    }
}

/// The work of a packing.
pub fn packing_work(p: &PackingTask) -> PackingWork {
    PackingWork {
        disks: u64::from(p.system.n),
        moduli_disks: p.units.c_d.value().is_none().then_some(u64::from(p.units.moduli_n)),
    }
}

/// Force evaluations assumed for one minimization of a task on `disks` disks while no task has
/// a cost: about 700 at 240 disks (the smoke sweep) and 3,300 at 10,000 (`results/paper`'s
/// converged minimizations, median), as a power law through both.
pub fn assumed_evaluations(disks: u64) -> f64 {
    700.0 * (disks as f64 / 240.0).powf(0.42)
}

/// CPU seconds of a task's fits assumed per fitted model and band while no task has a cost:
/// the smoke sweep's fits (two models, six bands) took 0.06 to 0.11 s on this machine.
pub const ASSUMED_FIT_SECONDS_PER_MODEL_BAND: f64 = 7e-3;

/// A packing's preparation CPU time grows as `disks^PREPARATION_EXPONENT` (its FIRE
/// iterations went from 10,300 at 240 disks to 17,500 at 10,000, each evaluation costing in
/// proportion to the disks): how a preparation of another size is scaled.
pub const PREPARATION_EXPONENT: f64 = 1.14;

/// A moduli box's CPU time grows as `box disks^MODULI_EXPONENT`: the smoke sweep's boxes of
/// 200 disks took 0.26 to 0.37 s, the demo sweep's of 600 1.0 to 2.1 s (1.57 between their
/// means; the box's relaxations vary by seed as much), on this machine.
pub const MODULI_EXPONENT: f64 = 1.5;

/// Where a rate came from.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum RateSource {
    /// The costs of this many finished jobs of the results directory.
    Stored(usize),
    /// The calibration on this machine.
    ThisMachine,
}

/// A rate and where it came from.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Rate {
    /// Per CPU second.
    pub per_cpu_second: f64,
    /// Its source.
    pub source: RateSource,
}

/// This machine's rates, measured now: a drive and a packing (its preparation's FIRE and its
/// moduli box), the packing's cost standing in for the done packings a store would have.
#[derive(Debug, Clone, PartialEq)]
pub struct MachineCalibration {
    /// Disk-steps of driving per CPU second.
    pub drive: f64,
    /// Disk force evaluations per CPU second (a packing's preparation).
    pub fire: f64,
    /// The packing measured and its cost.
    pub packing: (PackingWork, JobCost),
}

/// Calibrates on this machine: a drive of 1000 disks for 2000 steps (the bench's), and a
/// packing of 240 disks with a moduli box of 200 (the smoke sweep's), each on one thread.
/// A few seconds.
pub fn calibrate_this_machine() -> Result<MachineCalibration, String> {
    let pool = rayon::ThreadPoolBuilder::new().num_threads(1).build().map_err(|e| e.to_string())?;
    pool.install(|| {
        let drive = kappa_sim::bench_drive(1000, 0.88, 2000, 1).map_err(|e| e.to_string())?;
        // Per CPU second where the kernel says (a loaded machine's wall time says less).
        let drive_rate = if drive.cpu_seconds > 0.0 {
            (drive.n as u64 * drive.steps) as f64 / drive.cpu_seconds
        } else {
            drive.particle_steps_per_s
        };
        let work = PackingWork {
            disks: 240,
            moduli_disks: Some(200),
        };
        let mut meter = kappa_protocol::CostMeter::start(work.disks);
        let params = kappa_sim::PackingParams::new(work.disks as usize, 0.88, 1);
        let (_, report) = kappa_sim::prepare_packing(&params, &kappa_sim::SimParams::default()).map_err(|e| e.to_string())?;
        meter.minimize(CostPhase::Preparation, report.fire_iterations);
        meter.charge(CostPhase::Preparation);
        let mut disks = kappa_moduli::random_packing(200, 0.88, (0.5, 0.7), 2e4, 1).map_err(|e| e.to_string())?;
        kappa_moduli::measure_moduli(&mut disks, &kappa_moduli::MeasureParams::default()).map_err(|e| e.to_string())?;
        meter.charge(CostPhase::Moduli);
        meter.uncounted(CostPhase::Moduli, 200);
        let cost = meter.session();
        let prep = &cost.phases[&CostPhase::Preparation];
        let fire = (report.fire_iterations * work.disks) as f64 / prep.cpu_seconds;
        Ok(MachineCalibration {
            drive: drive_rate,
            fire,
            packing: (work, cost),
        })
    })
}

/// The finished jobs whose costs are stored, with their work.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Finished {
    /// Tasks: their work and cost.
    pub tasks: Vec<(TaskWork, JobCost)>,
    /// Packings: their work and cost.
    pub packings: Vec<(PackingWork, JobCost)>,
}

/// A finite, positive CPU time of a phase, else `None`.
fn cpu(c: &JobCost, phase: CostPhase) -> Option<f64> {
    c.phases.get(&phase).map(|p| p.cpu_seconds).filter(|s| s.is_finite() && *s > 0.0)
}

/// Disk force evaluations of a phase.
fn disk_evaluations(c: &JobCost, phase: CostPhase) -> f64 {
    c.phases.get(&phase).map_or(0.0, |p| (p.force_evaluations.unwrap_or(0) * p.disks) as f64)
}

/// The estimator: rates and the finished jobs' counts.
#[derive(Debug, Clone, PartialEq)]
pub struct Estimator {
    /// Disk-steps of the measurement's drive per CPU second.
    pub measure_drive: Rate,
    /// Disk-steps of the training's drives per CPU second (its minimizations taken out).
    pub train_drive: Rate,
    /// Disk force evaluations per CPU second of FIRE.
    pub fire: Rate,
    finished: Finished,
    /// The packing of the machine's calibration, when one was made.
    calibration_packing: Option<(PackingWork, JobCost)>,
}

impl Estimator {
    /// Rates from the finished jobs' costs; the calibration (called only if a rate cannot be
    /// had from them) for the others, and for the packings while none is finished.
    pub fn new(finished: Finished, calibrate: impl FnOnce() -> Option<MachineCalibration>) -> Self {
        let tasks = &finished.tasks;
        let sum = |f: &dyn Fn(&JobCost) -> Option<(f64, f64)>| {
            let (mut work, mut seconds, mut jobs) = (0.0, 0.0, 0);
            for (_, c) in tasks {
                if let Some((w, s)) = f(c) {
                    (work, seconds, jobs) = (work + w, seconds + s, jobs + 1);
                }
            }
            (seconds > 0.0 && work > 0.0).then(|| Rate {
                per_cpu_second: work / seconds,
                source: RateSource::Stored(jobs),
            })
        };
        let measure = sum(&|c| Some((c.phases.get(&CostPhase::Measure)?.particle_steps as f64, cpu(c, CostPhase::Measure)?)));
        // FIRE alone: the inflation, the snapshots and the static experiment minimize only.
        let fire = sum(&|c| {
            let phases = [CostPhase::Inflate, CostPhase::Stationarity, CostPhase::Static];
            let seconds: f64 = phases.iter().filter_map(|p| cpu(c, *p)).sum();
            (seconds > 0.0).then(|| (phases.iter().map(|p| disk_evaluations(c, *p)).sum(), seconds))
        });
        let needs_machine = measure.is_none() || fire.is_none() || finished.packings.is_empty();
        let machine = if needs_machine { calibrate() } else { None };
        let from_machine = |value: Option<f64>| Rate {
            per_cpu_second: value.unwrap_or(f64::NAN),
            source: RateSource::ThisMachine,
        };
        let measure_drive = measure.unwrap_or_else(|| from_machine(machine.as_ref().map(|m| m.drive)));
        let fire = fire.unwrap_or_else(|| from_machine(machine.as_ref().map(|m| m.fire)));
        // The training's drive: its CPU time less what its minimizations take at FIRE's rate.
        let train_drive = sum(&|c| {
            let t = c.phases.get(&CostPhase::Train)?;
            let seconds = cpu(c, CostPhase::Train)? - disk_evaluations(c, CostPhase::Train) / fire.per_cpu_second;
            (seconds > 0.0).then_some((t.particle_steps as f64, seconds))
        })
        .unwrap_or(measure_drive);
        Self {
            measure_drive,
            train_drive,
            fire,
            finished,
            calibration_packing: machine.map(|m| m.packing),
        }
    }

    /// Mean of `f` over the finished tasks of the kind of `w`, those of its size if there are
    /// any; `None` when there is no such task.
    fn mean_over_tasks(&self, w: &TaskWork, f: impl Fn(&JobCost) -> Option<f64>) -> Option<f64> {
        let kind: Vec<&(TaskWork, JobCost)> = self.finished.tasks.iter().filter(|(d, _)| d.dynamic == w.dynamic).collect();
        let same: Vec<&(TaskWork, JobCost)> = kind.iter().copied().filter(|(d, _)| d.disks == w.disks).collect();
        let pool = if same.is_empty() { kind } else { same };
        let values: Vec<f64> = pool.iter().filter_map(|(_, c)| f(c)).collect();
        (!values.is_empty()).then(|| values.iter().sum::<f64>() / values.len() as f64)
    }

    /// CPU seconds of a task, per phase.
    pub fn task(&self, w: &TaskWork) -> BTreeMap<CostPhase, f64> {
        let n = w.disks as f64;
        // (An inflation's evaluations from the tasks that made one: a task that reused a shared
        // inflation counts none.)
        let evaluations = |phase: CostPhase| {
            self.mean_over_tasks(w, |c| {
                let e = c.phases.get(&phase).and_then(|p| p.force_evaluations)?;
                (phase != CostPhase::Inflate || e > 0).then_some(e as f64)
            })
            .unwrap_or_else(|| f64::from(w.minimizations.get(&phase).copied().unwrap_or(0)) * assumed_evaluations(w.disks))
        };
        let fire = |phase: CostPhase| evaluations(phase) * n / self.fire.per_cpu_second;
        let mut out = BTreeMap::new();
        if !w.dynamic {
            out.insert(CostPhase::Static, fire(CostPhase::Static));
            return out;
        }
        out.insert(CostPhase::Inflate, fire(CostPhase::Inflate));
        out.insert(
            CostPhase::Train,
            w.train_particle_steps / self.train_drive.per_cpu_second + fire(CostPhase::Train),
        );
        out.insert(CostPhase::Measure, w.measure_particle_steps / self.measure_drive.per_cpu_second);
        out.insert(CostPhase::Stationarity, fire(CostPhase::Stationarity));
        let assumed_fits = w.fitted_bands as f64 * ASSUMED_FIT_SECONDS_PER_MODEL_BAND;
        out.insert(CostPhase::Fit, self.mean_over_tasks(w, |c| cpu(c, CostPhase::Fit)).unwrap_or(assumed_fits));
        out
    }

    /// CPU seconds of a packing, per phase: those of the finished packings of its size, else
    /// of the others (or of the calibration's) scaled to its size.
    pub fn packing(&self, w: &PackingWork) -> BTreeMap<CostPhase, f64> {
        let known: Vec<&(PackingWork, JobCost)> = self.finished.packings.iter().chain(self.calibration_packing.as_ref()).collect();
        let scaled = |phase: CostPhase, size: fn(&PackingWork) -> Option<u64>, exponent: f64| -> f64 {
            let Some(target) = size(w) else { return 0.0 };
            let with: Vec<(u64, f64)> = known.iter().filter_map(|(k, c)| Some((size(k)?, cpu(c, phase)?))).collect();
            let same: Vec<f64> = with.iter().filter(|(s, _)| *s == target).map(|(_, c)| *c).collect();
            let values: Vec<f64> = if same.is_empty() {
                with.iter().map(|(s, c)| c * (target as f64 / *s as f64).powf(exponent)).collect()
            } else {
                same
            };
            if values.is_empty() {
                f64::NAN
            } else {
                values.iter().sum::<f64>() / values.len() as f64
            }
        };
        [
            (CostPhase::Preparation, scaled(CostPhase::Preparation, |k| Some(k.disks), PREPARATION_EXPONENT)),
            (CostPhase::Moduli, scaled(CostPhase::Moduli, |k| k.moduli_disks, MODULI_EXPONENT)),
        ]
        .into()
    }
}

/// The cores `workers` jobs get on `cores` cores beside `load` other runnable threads (the
/// load average before the run), the kernel sharing them evenly among all.
pub fn cores_left(cores: usize, workers: usize, load: f64) -> f64 {
    let (cores, workers) = (cores.max(1) as f64, workers.max(1) as f64);
    cores * workers / (workers + load.max(0.0))
}

/// A job as [`wall_seconds`] schedules it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum PlannedJob {
    /// A packing.
    Packing {
        /// Its estimated CPU seconds.
        cpu_seconds: f64,
        /// Done already.
        done: bool,
    },
    /// A task of the packing at this index among the packings.
    Task {
        /// Index of its packing in the order the packings are listed.
        packing: usize,
        /// Its estimated CPU seconds.
        cpu_seconds: f64,
        /// Done already.
        done: bool,
    },
}

/// Wall seconds to run the jobs not done, `workers` at a time on `cores` cores (a fraction
/// where other work takes a share: [`cores_left`]), each on one core's worth of CPU when there
/// are enough (else the cores shared evenly), scheduled as the runner does: a free worker takes
/// the first task whose packing is done, else the first packing, else waits for a job to end.
pub fn wall_seconds(jobs: &[PlannedJob], workers: usize, cores: f64) -> f64 {
    let workers = workers.max(1);
    let speed = (cores / workers as f64).min(1.0);
    let packings: Vec<(f64, bool)> = jobs
        .iter()
        .filter_map(|j| match j {
            PlannedJob::Packing { cpu_seconds, done } => Some((*cpu_seconds, *done)),
            PlannedJob::Task { .. } => None,
        })
        .collect();
    let tasks: Vec<(usize, f64, bool)> = jobs
        .iter()
        .filter_map(|j| match j {
            PlannedJob::Task { packing, cpu_seconds, done } => Some((*packing, *cpu_seconds, *done)),
            PlannedJob::Packing { .. } => None,
        })
        .collect();
    let mut packed_at: Vec<Option<f64>> = packings.iter().map(|(_, done)| done.then_some(0.0)).collect();
    let mut packing_todo: Vec<bool> = packings.iter().map(|(_, done)| !done).collect();
    let mut task_todo: Vec<bool> = tasks.iter().map(|(_, _, done)| !done).collect();
    // (end, the packing it prepares if it is one)
    let mut running: Vec<(f64, Option<usize>)> = Vec::new();
    let mut now = 0.0f64;
    loop {
        while running.len() < workers {
            let ready = (0..tasks.len()).find(|&i| task_todo[i] && packed_at.get(tasks[i].0).copied().flatten().is_some_and(|t| t <= now));
            if let Some(i) = ready {
                task_todo[i] = false;
                running.push((now + tasks[i].1 / speed, None));
            } else if let Some(k) = packing_todo.iter().position(|t| *t) {
                packing_todo[k] = false;
                running.push((now + packings[k].0 / speed, Some(k)));
            } else {
                break;
            }
        }
        let Some(first) = (0..running.len()).min_by(|&a, &b| running[a].0.total_cmp(&running[b].0)) else {
            return now;
        };
        let (end, packing) = running.swap_remove(first);
        now = end;
        if let Some(k) = packing {
            packed_at[k] = Some(end);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use kappa_protocol::cost::PhaseCost;

    fn phase(cpu: f64, particle_steps: u64, evaluations: u64, disks: u64) -> PhaseCost {
        PhaseCost {
            wall_seconds: cpu * 1.5,
            cpu_seconds: cpu,
            particle_steps,
            force_evaluations: Some(evaluations),
            disks,
        }
    }

    /// A dynamic task of 100 disks: 1e6 disk-steps of training, 2e6 of measurement.
    fn work() -> TaskWork {
        TaskWork {
            disks: 100,
            dynamic: true,
            train_particle_steps: 1e6,
            measure_particle_steps: 2e6,
            minimizations: [(CostPhase::Inflate, 3), (CostPhase::Train, 2), (CostPhase::Stationarity, 1)].into(),
            fitted_bands: 12,
            shared_inflation: None,
        }
    }

    /// Its cost as stored: the measurement at 1e6 disk-steps per CPU second, FIRE at 1e5 disk
    /// evaluations per second (inflation 500 evaluations of 100 disks in 0.4 s, snapshot 100
    /// in 0.1 s), the training 0.5 s of drive and 200 evaluations (0.2 s).
    fn cost(scale: f64) -> JobCost {
        JobCost {
            sessions: 1,
            wall_seconds: 5.0 * scale,
            phases: [
                (CostPhase::Inflate, phase(0.4 * scale, 0, 400, 100)),
                (CostPhase::Train, phase(0.7 * scale, 1_000_000, 200, 100)),
                (CostPhase::Measure, phase(2.0 * scale, 2_000_000, 0, 100)),
                (CostPhase::Stationarity, phase(0.1 * scale, 0, 100, 100)),
                (CostPhase::Fit, phase(0.05 * scale, 0, 0, 100)),
            ]
            .into(),
        }
    }

    fn packing_cost(prep: f64, moduli: f64, disks: u64, box_disks: u64) -> (PackingWork, JobCost) {
        let work = PackingWork {
            disks,
            moduli_disks: Some(box_disks),
        };
        let mut moduli = phase(moduli, 0, 0, box_disks);
        moduli.force_evaluations = None;
        let cost = JobCost {
            sessions: 1,
            wall_seconds: prep + moduli.cpu_seconds,
            phases: [(CostPhase::Preparation, phase(prep, 0, 1000, disks)), (CostPhase::Moduli, moduli)].into(),
        };
        (work, cost)
    }

    fn never() -> Option<MachineCalibration> {
        panic!("the stored costs give every rate: no calibration")
    }

    #[test]
    fn stored_costs_give_each_phase_rate_and_a_task_like_the_finished_ones_costs_what_they_cost() {
        let finished = Finished {
            tasks: vec![(work(), cost(1.0)), (work(), cost(1.0))],
            packings: vec![packing_cost(1.0, 4.0, 100, 50)],
        };
        let e = Estimator::new(finished, never);
        assert_eq!(
            e.measure_drive,
            Rate {
                per_cpu_second: 1e6,
                source: RateSource::Stored(2)
            }
        );
        // (400 + 100) evaluations of 100 disks in 0.5 s.
        assert!((e.fire.per_cpu_second - 1e5).abs() < 1e-6, "{:?}", e.fire);
        // 1e6 disk-steps in 0.7 s less 200 * 100 / 1e5 = 0.2 s of minimization.
        assert!((e.train_drive.per_cpu_second - 2e6).abs() < 1e-3, "{:?}", e.train_drive);
        let t = e.task(&work());
        let expected = cost(1.0);
        for (phase, seconds) in &t {
            assert!((seconds - expected.phases[phase].cpu_seconds).abs() < 1e-12, "{phase:?}: {seconds}");
        }
        let p = e.packing(&PackingWork {
            disks: 100,
            moduli_disks: Some(50),
        });
        assert_eq!((p[&CostPhase::Preparation], p[&CostPhase::Moduli]), (1.0, 4.0));
    }

    #[test]
    fn a_sweep_half_done_is_estimated_to_cost_what_its_done_half_cost() {
        // Four tasks of one size, two done: the two to do cost the done two's CPU time, in sum
        // (the rates are the done ones' means, not each one's).
        let finished = Finished {
            tasks: vec![(work(), cost(1.0)), (work(), cost(3.0))],
            packings: vec![packing_cost(1.0, 4.0, 100, 50)],
        };
        let done: f64 = finished.tasks.iter().map(|(_, c)| c.cpu_seconds()).sum();
        let e = Estimator::new(finished, never);
        let to_do: f64 = (0..2).map(|_| e.task(&work()).values().sum::<f64>()).sum();
        assert!((to_do - done).abs() < 1e-9 * done, "to do {to_do} s, done {done} s");
    }

    /// Tasks that reused a shared inflation stored no inflation evaluations: an inflation is
    /// estimated at what the tasks that made one took.
    #[test]
    fn an_inflation_costs_what_the_tasks_that_made_one_took_not_the_mean_over_those_that_reused_it() {
        let mut reused = cost(1.0);
        let inflate = reused.phases.get_mut(&CostPhase::Inflate).unwrap();
        (inflate.force_evaluations, inflate.cpu_seconds) = (Some(0), 0.0);
        let finished = Finished {
            tasks: vec![(work(), cost(1.0)), (work(), reused.clone()), (work(), reused)],
            packings: vec![packing_cost(1.0, 4.0, 100, 50)],
        };
        let e = Estimator::new(finished, never);
        let seconds = e.task(&work())[&CostPhase::Inflate];
        // 400 evaluations of 100 disks at the FIRE rate of the stored costs.
        let expected = 400.0 * 100.0 / e.fire.per_cpu_second;
        assert!((seconds - expected).abs() < 1e-9 * expected, "{seconds} s, expected {expected} s");
    }

    #[test]
    fn without_stored_costs_the_calibration_and_the_assumed_counts_are_used() {
        let machine = MachineCalibration {
            drive: 4e6,
            fire: 2e5,
            packing: packing_cost(0.5, 2.0, 240, 200),
        };
        let e = Estimator::new(Finished::default(), || Some(machine.clone()));
        assert_eq!(
            e.measure_drive,
            Rate {
                per_cpu_second: 4e6,
                source: RateSource::ThisMachine
            }
        );
        assert_eq!(e.train_drive, e.measure_drive);
        let t = e.task(&work());
        assert_eq!(t[&CostPhase::Measure], 2e6 / 4e6);
        let per_min = assumed_evaluations(100) * 100.0 / 2e5;
        assert!((t[&CostPhase::Inflate] - 3.0 * per_min).abs() < 1e-12);
        assert!((t[&CostPhase::Train] - (1e6 / 4e6 + 2.0 * per_min)).abs() < 1e-12);
        assert_eq!(t[&CostPhase::Fit], 12.0 * ASSUMED_FIT_SECONDS_PER_MODEL_BAND);
        // The calibration's packing, scaled: 480 disks and a box of 800.
        let p = e.packing(&PackingWork {
            disks: 480,
            moduli_disks: Some(800),
        });
        assert!((p[&CostPhase::Preparation] - 0.5 * 2f64.powf(PREPARATION_EXPONENT)).abs() < 1e-12);
        assert!((p[&CostPhase::Moduli] - 2.0 * 4f64.powf(MODULI_EXPONENT)).abs() < 1e-12);
        let overridden = e.packing(&PackingWork {
            disks: 240,
            moduli_disks: None,
        });
        assert_eq!(overridden[&CostPhase::Moduli], 0.0, "no moduli measured when c_d is given");
        assert_eq!(assumed_evaluations(240), 700.0);
    }

    fn packing(cpu_seconds: f64, done: bool) -> PlannedJob {
        PlannedJob::Packing { cpu_seconds, done }
    }

    fn task(packing: usize, cpu_seconds: f64, done: bool) -> PlannedJob {
        PlannedJob::Task { packing, cpu_seconds, done }
    }

    #[test]
    fn the_wall_time_of_j_jobs_schedules_packings_then_their_tasks_on_the_cores() {
        let jobs = [
            packing(10.0, false),
            packing(10.0, false),
            task(0, 4.0, false),
            task(0, 4.0, false),
            task(1, 4.0, false),
            task(1, 4.0, true),
        ];
        // One job at a time: everything to do, one after the other.
        assert_eq!(wall_seconds(&jobs, 1, 2.0), 32.0);
        // Two on two cores: both packings at once (10 s), then three tasks on two workers.
        assert_eq!(wall_seconds(&jobs, 2, 2.0), 18.0);
        // Four jobs on two cores: each runs at half speed.
        assert_eq!(wall_seconds(&jobs, 4, 2.0), 28.0);
        // A done packing's tasks start at once, while the other packing is made.
        let jobs = [packing(10.0, true), packing(10.0, false), task(0, 4.0, false), task(1, 4.0, false)];
        assert_eq!(wall_seconds(&jobs, 2, 2.0), 14.0);
        assert_eq!(wall_seconds(&[], 2, 2.0), 0.0);
        // Beside four other runnable threads, two jobs on two cores get a third of each.
        assert_eq!(cores_left(2, 2, 4.0), 2.0 / 3.0);
        assert_eq!(wall_seconds(&jobs, 2, cores_left(2, 2, 4.0)), 3.0 * 14.0);
        assert_eq!(cores_left(2, 2, 0.0), 2.0, "an idle machine's cores");
    }
}
