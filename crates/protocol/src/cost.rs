//! What a job cost, per phase: wall and CPU seconds, disk-steps of driving, FIRE force
//! evaluations. A task's phases are the protocol's (inflate, train, measure, stationarity,
//! and the fits at the end) or the static experiment's; a packing's are its preparation and
//! its moduli.
//!
//! # Kept apart from the result
//! Timing is not deterministic, so a cost is never part of a [`crate::TaskResult`] or of a
//! [`crate::Checkpoint`]: both are compared byte for byte between a resumed and an
//! uninterrupted run, and between a task driven step by step and in runs of steps. The
//! driver keeps its session's cost in a [`CostMeter`] beside the checkpoint and hands it to
//! its sink after every checkpoint ([`crate::TaskSink::cost`]); the runner keeps it beside
//! the checkpoint file and stores the sum over the sessions in the result file's `/cost`
//! group, as it keeps the provenance (which is not compared either).
//!
//! The counts (disk-steps, force evaluations) are deterministic: summed over the sessions of
//! a resumed task they are those of a task that ran through, since each session counts from
//! the checkpoint it resumed from to the last one it wrote.

use std::collections::BTreeMap;
use std::time::Instant;

use serde::{Deserialize, Serialize};

use crate::phase::Phase;

/// The parts of a job its cost is kept for, in the order the job runs them.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum CostPhase {
    /// A packing's preparation: placement, compression, FIRE.
    Preparation,
    /// A packing's moduli: the periodic box's strain-and-relax (and the annulus', if asked).
    Moduli,
    /// A task's inflation of the inner wall and its minimizations.
    Inflate,
    /// The training blocks: drives and their closing minimizations.
    Train,
    /// The measurement's drive.
    Measure,
    /// The stationarity snapshots' minimizations.
    Stationarity,
    /// The fits at the end of a task.
    Fit,
    /// The static experiment (one inflation, its minimization and its fits).
    Static,
}

impl CostPhase {
    /// Every phase, in order.
    pub const ALL: [CostPhase; 8] = [
        CostPhase::Preparation,
        CostPhase::Moduli,
        CostPhase::Inflate,
        CostPhase::Train,
        CostPhase::Measure,
        CostPhase::Stationarity,
        CostPhase::Fit,
        CostPhase::Static,
    ];

    /// The stable name the store, the report and `kappa status` use.
    pub fn name(self) -> &'static str {
        match self {
            CostPhase::Preparation => "preparation",
            CostPhase::Moduli => "moduli",
            CostPhase::Inflate => "inflate",
            CostPhase::Train => "train",
            CostPhase::Measure => "measure",
            CostPhase::Stationarity => "stationarity",
            CostPhase::Fit => "fit",
            CostPhase::Static => "static",
        }
    }

    /// The phase of this name.
    pub fn from_name(name: &str) -> Option<Self> {
        Self::ALL.into_iter().find(|p| p.name() == name)
    }

    /// Where a protocol phase's cost goes (`Done`: the fits made at the end).
    pub fn of(phase: &Phase) -> Self {
        match phase {
            Phase::Inflate => CostPhase::Inflate,
            Phase::Train { .. } => CostPhase::Train,
            Phase::Measure => CostPhase::Measure,
            Phase::Stationarity { .. } => CostPhase::Stationarity,
            Phase::Done(_) => CostPhase::Fit,
        }
    }
}

/// What one phase of a job cost.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct PhaseCost {
    /// Wall-clock time \[s\].
    pub wall_seconds: f64,
    /// CPU time of the threads the job ran on \[s\] (NaN where the kernel does not say).
    pub cpu_seconds: f64,
    /// Disk-steps of driving: disks times drive steps (minimizations are not in it).
    pub particle_steps: u64,
    /// FIRE force evaluations (`None` where they are not counted: the moduli box's).
    pub force_evaluations: Option<u64>,
    /// Disks the phase works on (the moduli box's, for the moduli).
    pub disks: u64,
}

impl PhaseCost {
    /// A phase that has cost nothing yet, on `disks` disks.
    pub fn zero(disks: u64) -> Self {
        Self {
            wall_seconds: 0.0,
            cpu_seconds: 0.0,
            particle_steps: 0,
            force_evaluations: Some(0),
            disks,
        }
    }

    /// Adds another session's cost of the same phase.
    pub fn add(&mut self, other: &PhaseCost) {
        self.wall_seconds += other.wall_seconds;
        self.cpu_seconds += other.cpu_seconds;
        self.particle_steps += other.particle_steps;
        self.force_evaluations = match (self.force_evaluations, other.force_evaluations) {
            (Some(a), Some(b)) => Some(a + b),
            _ => None,
        };
        self.disks = self.disks.max(other.disks);
    }
}

/// What a job (a task or a packing) cost, summed over the sessions it took.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct JobCost {
    /// Runs the job took: 1, plus one per resume.
    pub sessions: u32,
    /// Wall-clock time of the job itself, summed over its sessions \[s\]: its phases plus
    /// loading its packing, writing its files (for a task cut short by a kill, up to its last
    /// checkpoint).
    pub wall_seconds: f64,
    /// Per phase, in [`CostPhase`] order.
    pub phases: BTreeMap<CostPhase, PhaseCost>,
}

impl JobCost {
    /// CPU time summed over the phases \[s\].
    pub fn cpu_seconds(&self) -> f64 {
        // From +0: an empty f64 sum is -0.
        self.phases.values().fold(0.0, |a, p| a + p.cpu_seconds)
    }

    /// Disk-steps of driving, summed over the phases.
    pub fn particle_steps(&self) -> u64 {
        self.phases.values().map(|p| p.particle_steps).sum()
    }

    /// FIRE force evaluations summed over the phases that count them.
    pub fn force_evaluations(&self) -> u64 {
        self.phases.values().filter_map(|p| p.force_evaluations).sum()
    }

    /// The work done: disk-steps of driving plus disk force evaluations (each phase's
    /// evaluations times its disks). A task's result counts the same, except the evaluations
    /// of a shared inflation it reused (`ProtocolParams::share_inflation`), which only the task
    /// that computed it did.
    pub fn work(&self) -> u64 {
        self.phases
            .values()
            .map(|p| p.particle_steps + p.force_evaluations.unwrap_or(0) * p.disks)
            .sum()
    }

    /// Per phase, its disk-steps of driving and force evaluations: the part of a cost that
    /// does not depend on timing (summed over a resumed task's sessions, those of a task that
    /// ran through).
    pub fn counts(&self) -> Vec<(CostPhase, u64, Option<u64>)> {
        self.phases.iter().map(|(p, c)| (*p, c.particle_steps, c.force_evaluations)).collect()
    }

    /// Adds another session (or job) to this one: sessions, seconds and counts summed, phase
    /// by phase.
    pub fn add(&mut self, other: &JobCost) {
        self.sessions += other.sessions;
        self.wall_seconds += other.wall_seconds;
        for (phase, cost) in &other.phases {
            match self.phases.get_mut(phase) {
                Some(c) => c.add(cost),
                None => {
                    self.phases.insert(*phase, *cost);
                }
            }
        }
    }
}

/// CPU time of the threads a job runs on \[s\]: the calling thread's, and when it runs in a
/// rayon pool of several threads (a task's `threads_per_task`), every thread of that pool's.
/// NaN where the kernel does not say.
pub fn job_cpu_seconds() -> f64 {
    if rayon::current_thread_index().is_some() && rayon::current_num_threads() > 1 {
        rayon::broadcast(|_| kappa_sim::bench::thread_cpu_seconds()).into_iter().sum()
    } else {
        kappa_sim::bench::thread_cpu_seconds()
    }
}

/// Charges the time since its last mark to a phase, and counts each phase's work: one
/// session of one job.
#[derive(Debug, Clone)]
pub struct CostMeter {
    wall: Instant,
    cpu: f64,
    disks: u64,
    phases: BTreeMap<CostPhase, PhaseCost>,
}

impl CostMeter {
    /// A meter started now, for a job on `disks` disks.
    pub fn start(disks: u64) -> Self {
        Self {
            wall: Instant::now(),
            cpu: job_cpu_seconds(),
            disks,
            phases: BTreeMap::new(),
        }
    }

    /// Takes now as the last charge, charging nothing: for a meter that goes on on another
    /// thread than the one it was started on (a task built on the runner's thread, run in its
    /// pool), whose CPU clock is that thread's.
    pub fn mark(&mut self) {
        (self.wall, self.cpu) = (Instant::now(), job_cpu_seconds());
    }

    fn phase(&mut self, phase: CostPhase) -> &mut PhaseCost {
        let disks = self.disks;
        self.phases.entry(phase).or_insert_with(|| PhaseCost::zero(disks))
    }

    /// Charges the wall and CPU time since the last charge (or the start) to `phase`.
    pub fn charge(&mut self, phase: CostPhase) {
        let (wall, cpu) = (Instant::now(), job_cpu_seconds());
        let (dw, dc) = (wall.duration_since(self.wall).as_secs_f64(), cpu - self.cpu);
        (self.wall, self.cpu) = (wall, cpu);
        let p = self.phase(phase);
        p.wall_seconds += dw;
        p.cpu_seconds += dc;
    }

    /// Counts `steps` drive steps of every disk in `phase`.
    pub fn drive(&mut self, phase: CostPhase, steps: u64) {
        let disks = self.disks;
        self.phase(phase).particle_steps += steps * disks;
    }

    /// Counts `evaluations` FIRE force evaluations in `phase`.
    pub fn minimize(&mut self, phase: CostPhase, evaluations: u64) {
        let p = self.phase(phase);
        p.force_evaluations = Some(p.force_evaluations.unwrap_or(0) + evaluations);
    }

    /// Marks `phase` as run on `disks` disks (not the job's) with its force evaluations not
    /// counted: the moduli, whose box minimizes out of the meter's sight.
    pub fn uncounted(&mut self, phase: CostPhase, disks: u64) {
        let p = self.phase(phase);
        p.disks = disks;
        p.force_evaluations = None;
    }

    /// The session so far, as one session of a job whose own wall time is its phases'.
    pub fn session(&self) -> JobCost {
        JobCost {
            sessions: 1,
            wall_seconds: self.phases.values().fold(0.0, |a, p| a + p.wall_seconds),
            phases: self.phases.clone(),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn phase(wall: f64, steps: u64, evals: Option<u64>) -> PhaseCost {
        PhaseCost {
            wall_seconds: wall,
            cpu_seconds: wall / 2.0,
            particle_steps: steps,
            force_evaluations: evals,
            disks: 10,
        }
    }

    #[test]
    fn sessions_add_phase_by_phase_and_an_uncounted_evaluation_count_stays_uncounted() {
        let mut a = JobCost {
            sessions: 1,
            wall_seconds: 3.0,
            phases: [(CostPhase::Train, phase(2.0, 100, Some(5))), (CostPhase::Moduli, phase(1.0, 0, None))].into(),
        };
        let b = JobCost {
            sessions: 1,
            wall_seconds: 5.0,
            phases: [
                (CostPhase::Train, phase(4.0, 50, Some(7))),
                (CostPhase::Measure, phase(1.0, 30, Some(0))),
                (CostPhase::Moduli, phase(1.0, 0, Some(3))),
            ]
            .into(),
        };
        a.add(&b);
        assert_eq!(a.sessions, 2);
        assert_eq!(a.wall_seconds, 8.0);
        assert_eq!(a.phases[&CostPhase::Train], phase(6.0, 150, Some(12)));
        assert_eq!(a.phases[&CostPhase::Measure], phase(1.0, 30, Some(0)));
        assert_eq!(a.phases[&CostPhase::Moduli].force_evaluations, None);
        assert_eq!((a.particle_steps(), a.force_evaluations(), a.cpu_seconds()), (180, 12, 4.5));
    }

    #[test]
    fn every_cost_phase_is_found_by_its_name_and_protocol_phases_map_to_theirs() {
        for p in CostPhase::ALL {
            assert_eq!(CostPhase::from_name(p.name()), Some(p));
        }
        assert_eq!(CostPhase::from_name("drive"), None);
        assert_eq!(CostPhase::of(&Phase::Train { block: 3 }), CostPhase::Train);
        assert_eq!(CostPhase::of(&Phase::Done(crate::Outcome::Completed)), CostPhase::Fit);
    }

    #[test]
    fn a_meter_counts_drive_steps_per_disk_and_charges_time_to_the_phase_named() {
        let mut m = CostMeter::start(7);
        m.drive(CostPhase::Measure, 3);
        m.minimize(CostPhase::Inflate, 11);
        m.charge(CostPhase::Inflate);
        let s = m.session();
        assert_eq!(s.sessions, 1);
        assert_eq!(s.phases[&CostPhase::Measure].particle_steps, 21);
        assert_eq!(s.phases[&CostPhase::Measure].wall_seconds, 0.0);
        assert_eq!(s.phases[&CostPhase::Inflate].force_evaluations, Some(11));
        assert!(s.phases[&CostPhase::Inflate].wall_seconds >= 0.0);
        assert_eq!(s.wall_seconds, s.phases.values().map(|p| p.wall_seconds).sum::<f64>());
    }
}
