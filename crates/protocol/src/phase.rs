//! The phases of one task and the one pure function that moves between them.
//!
//! The driver runs the current [`Phase`] on the simulator, condenses what happened into a
//! [`PhaseReport`], and asks [`next`] where to go. Nothing here touches the simulator, the
//! clock or the disk, so every transition is unit-tested.

use serde::{Deserialize, Serialize};

use crate::params::ProtocolParams;

/// Where a task stands. Serialized into every checkpoint.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub enum Phase {
    /// Inflate the inner wall from `r0` to `r0 + Delta` and minimize: the first reference.
    Inflate,
    /// Training block `block` (0-based, of `B`): drive `n_train` periods, then minimize.
    Train {
        /// 0-based index of the block.
        block: u32,
    },
    /// Drive `n_measure` periods from the last equilibrium, sampling the displacement field.
    Measure,
    /// Minimize from stationarity snapshot `snapshot` (0-based, of `K`).
    Stationarity {
        /// 0-based index of the snapshot.
        snapshot: u32,
    },
    /// Nothing left to run.
    Done(Outcome),
}

impl Phase {
    /// A short, stable name for logs, progress bars and the result store.
    pub fn name(&self) -> &'static str {
        match self {
            Phase::Inflate => "inflate",
            Phase::Train { .. } => "train",
            Phase::Measure => "measure",
            Phase::Stationarity { .. } => "stationarity",
            Phase::Done(Outcome::Completed) => "done",
            Phase::Done(Outcome::Failed(_)) => "failed",
        }
    }
}

/// How a task ended.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub enum Outcome {
    /// Every phase ran; the task's flags (kept beside the phase) say how much to trust it.
    Completed,
    /// A phase could not run to its end.
    Failed(Failure),
}

/// Why a task could not finish. Reported by the driver, which knows the simulator's errors.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub enum Failure {
    /// The simulation diverged: a non-finite position, velocity or force.
    Diverged {
        /// The phase in which it happened.
        phase: String,
        /// What the simulator said.
        message: String,
    },
    /// The analysis refused the measurement (an empty band, too few samples).
    Analysis {
        /// The phase in which it happened.
        phase: String,
        /// What the analysis said.
        message: String,
    },
    /// A disk's centre crossed a wall.
    WallCrossed {
        /// The phase in which it happened.
        phase: String,
        /// What the simulator said.
        message: String,
    },
}

/// Something a reader of the results must know about a task that did finish.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub enum Flag {
    /// The last training block still moved the equilibrium by more than the tolerance.
    TrainingNotConverged {
        /// Largest disk displacement between the last two equilibria \[length\].
        max_displacement: f64,
        /// The tolerance \[length\].
        tolerance: f64,
    },
    /// A minimization stopped on its iteration limit rather than on its criteria.
    MinimizationNotConverged {
        /// The phase's name.
        phase: String,
        /// The residual largest force \[force\].
        max_force: f64,
    },
    /// A stationarity snapshot minimized to a different equilibrium.
    NotStationary {
        /// 0-based snapshot index.
        snapshot: u32,
        /// Largest disk distance from the reference \[length\].
        max_distance: f64,
        /// The tolerance \[length\].
        tolerance: f64,
    },
    /// Disks lost contact with the receding inner wall: a hole opened (nonlinear regime).
    ContactLost {
        /// Fewest inner-wall contacts at any sample of the measurement.
        min_contacts: u32,
        /// Inner-wall contacts of the reference equilibrium.
        reference_contacts: u32,
    },
    /// The `2 omega` harmonic is not small against the fundamental.
    StrongHarmonic {
        /// Amplitude ratio `|u_2omega| / |u_omega|`.
        ratio: f64,
        /// The tolerance.
        tolerance: f64,
    },
    /// A theory fit did not converge cleanly; its numbers are reported with this caveat.
    FitNotConverged {
        /// The model (`exact`, `closed`).
        model: String,
        /// The fit's notes.
        notes: String,
    },
    /// The azimuthal response is not small against the radial one.
    StrongAzimuthal {
        /// Amplitude ratio azimuthal / radial.
        ratio: f64,
        /// The tolerance.
        tolerance: f64,
    },
}

/// A minimization's result, as far as the protocol cares.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct MinimizeSummary {
    /// Whether it stopped on its convergence criteria (not on its iteration limit).
    pub converged: bool,
    /// Residual largest force on any disk \[force\].
    pub max_force: f64,
}

/// What the driver observed in the phase it just ran.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub enum PhaseReport {
    /// The inflation's minimization.
    Inflated {
        /// The minimization.
        minimize: MinimizeSummary,
    },
    /// A training block.
    Trained {
        /// 0-based block index.
        block: u32,
        /// Largest disk displacement from the previous equilibrium \[length\].
        max_displacement: f64,
        /// Root-mean-square disk displacement from the previous equilibrium \[length\].
        rms_displacement: f64,
        /// The block's closing minimization.
        minimize: MinimizeSummary,
    },
    /// The measurement.
    Measured {
        /// Fewest inner-wall contacts at any sample.
        min_inner_contacts: u32,
        /// Inner-wall contacts of the reference equilibrium.
        reference_inner_contacts: u32,
        /// Largest `2 omega` / `omega` amplitude ratio over the bands.
        harmonic_ratio: f64,
        /// Largest azimuthal / radial amplitude ratio over the bands.
        azimuthal_ratio: f64,
    },
    /// A stationarity snapshot's minimization.
    StationarityChecked {
        /// 0-based snapshot index.
        snapshot: u32,
        /// Largest disk distance from the reference after minimizing \[length\].
        max_distance: f64,
        /// The minimization.
        minimize: MinimizeSummary,
    },
}

impl PhaseReport {
    fn expected_phase(&self) -> Phase {
        match *self {
            PhaseReport::Inflated { .. } => Phase::Inflate,
            PhaseReport::Trained { block, .. } => Phase::Train { block },
            PhaseReport::Measured { .. } => Phase::Measure,
            PhaseReport::StationarityChecked { snapshot, .. } => Phase::Stationarity { snapshot },
        }
    }
}

/// The step the protocol takes: the phase to run next and the flags the report raised.
#[derive(Debug, Clone, PartialEq)]
pub struct Transition {
    /// The next phase.
    pub next: Phase,
    /// Flags raised by the report just handled, in a fixed order.
    pub flags: Vec<Flag>,
}

/// A report that does not belong to the phase it was given for: a driver bug, never input.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("a `{report}` report cannot follow phase `{phase:?}`")]
pub struct TransitionError {
    /// The phase the task was in.
    pub phase: Phase,
    /// The kind of report given.
    pub report: &'static str,
}

/// The protocol's transition function: pure, total over valid (phase, report) pairs.
pub fn next(phase: &Phase, report: &PhaseReport, params: &ProtocolParams) -> Result<Transition, TransitionError> {
    if *phase != report.expected_phase() {
        let name = match report {
            PhaseReport::Inflated { .. } => "inflated",
            PhaseReport::Trained { .. } => "trained",
            PhaseReport::Measured { .. } => "measured",
            PhaseReport::StationarityChecked { .. } => "stationarity",
        };
        return Err(TransitionError {
            phase: phase.clone(),
            report: name,
        });
    }
    let mut flags = Vec::new();
    let minimize_flag = |phase: &Phase, m: &MinimizeSummary, flags: &mut Vec<Flag>| {
        if !m.converged {
            flags.push(Flag::MinimizationNotConverged {
                phase: phase.name().to_owned(),
                max_force: m.max_force,
            });
        }
    };
    let after_training = || Phase::Measure;
    let next = match *report {
        PhaseReport::Inflated { ref minimize } => {
            minimize_flag(phase, minimize, &mut flags);
            if params.blocks > 0 { Phase::Train { block: 0 } } else { after_training() }
        }
        PhaseReport::Trained {
            block,
            max_displacement,
            ref minimize,
            ..
        } => {
            minimize_flag(phase, minimize, &mut flags);
            if block + 1 < params.blocks {
                Phase::Train { block: block + 1 }
            } else {
                // Not-a-number compares false: a NaN displacement is never "converged".
                if !(max_displacement <= params.train_tolerance) {
                    flags.push(Flag::TrainingNotConverged {
                        max_displacement,
                        tolerance: params.train_tolerance,
                    });
                }
                after_training()
            }
        }
        PhaseReport::Measured {
            min_inner_contacts,
            reference_inner_contacts,
            harmonic_ratio,
            azimuthal_ratio,
        } => {
            let threshold = params.contact_loss_fraction * f64::from(reference_inner_contacts);
            if f64::from(min_inner_contacts) < threshold || (reference_inner_contacts > 0 && min_inner_contacts == 0) {
                flags.push(Flag::ContactLost {
                    min_contacts: min_inner_contacts,
                    reference_contacts: reference_inner_contacts,
                });
            }
            if !(harmonic_ratio <= params.harmonic_tolerance) {
                flags.push(Flag::StrongHarmonic {
                    ratio: harmonic_ratio,
                    tolerance: params.harmonic_tolerance,
                });
            }
            if !(azimuthal_ratio <= params.azimuthal_tolerance) {
                flags.push(Flag::StrongAzimuthal {
                    ratio: azimuthal_ratio,
                    tolerance: params.azimuthal_tolerance,
                });
            }
            if params.stationarity_snapshots > 0 {
                Phase::Stationarity { snapshot: 0 }
            } else {
                Phase::Done(Outcome::Completed)
            }
        }
        PhaseReport::StationarityChecked {
            snapshot,
            max_distance,
            ref minimize,
        } => {
            minimize_flag(phase, minimize, &mut flags);
            if !(max_distance <= params.stationarity_tolerance) {
                flags.push(Flag::NotStationary {
                    snapshot,
                    max_distance,
                    tolerance: params.stationarity_tolerance,
                });
            }
            if snapshot + 1 < params.stationarity_snapshots {
                Phase::Stationarity { snapshot: snapshot + 1 }
            } else {
                Phase::Done(Outcome::Completed)
            }
        }
    };
    Ok(Transition { next, flags })
}

/// The transition of a phase that could not run to its end.
pub fn fail(failure: Failure) -> Transition {
    Transition {
        next: Phase::Done(Outcome::Failed(failure)),
        flags: Vec::new(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const OK: MinimizeSummary = MinimizeSummary {
        converged: true,
        max_force: 1e-12,
    };
    const STUCK: MinimizeSummary = MinimizeSummary {
        converged: false,
        max_force: 3e-4,
    };

    fn params(blocks: u32, snapshots: u32) -> ProtocolParams {
        ProtocolParams {
            blocks,
            stationarity_snapshots: snapshots,
            ..Default::default()
        }
    }

    fn trained(block: u32, max_displacement: f64) -> PhaseReport {
        PhaseReport::Trained {
            block,
            max_displacement,
            rms_displacement: max_displacement / 3.0,
            minimize: OK,
        }
    }

    fn measured_clean() -> PhaseReport {
        PhaseReport::Measured {
            min_inner_contacts: 20,
            reference_inner_contacts: 22,
            harmonic_ratio: 0.01,
            azimuthal_ratio: 0.02,
        }
    }

    fn checked(snapshot: u32, max_distance: f64) -> PhaseReport {
        PhaseReport::StationarityChecked {
            snapshot,
            max_distance,
            minimize: OK,
        }
    }

    /// Drives the machine with clean reports and returns the visited phases.
    fn walk(p: &ProtocolParams) -> Vec<Phase> {
        let mut phase = Phase::Inflate;
        let mut seen = vec![phase.clone()];
        while !matches!(phase, Phase::Done(_)) {
            let report = match phase {
                Phase::Inflate => PhaseReport::Inflated { minimize: OK },
                Phase::Train { block } => trained(block, 1e-6),
                Phase::Measure => measured_clean(),
                Phase::Stationarity { snapshot } => checked(snapshot, 1e-9),
                Phase::Done(_) => unreachable!(),
            };
            let t = next(&phase, &report, p).unwrap();
            assert!(t.flags.is_empty(), "clean reports raise no flag: {:?}", t.flags);
            phase = t.next;
            seen.push(phase.clone());
        }
        seen
    }

    #[test]
    fn full_protocol_visits_every_phase_in_order() {
        let seen = walk(&params(3, 2));
        assert_eq!(
            seen,
            vec![
                Phase::Inflate,
                Phase::Train { block: 0 },
                Phase::Train { block: 1 },
                Phase::Train { block: 2 },
                Phase::Measure,
                Phase::Stationarity { snapshot: 0 },
                Phase::Stationarity { snapshot: 1 },
                Phase::Done(Outcome::Completed),
            ]
        );
    }

    #[test]
    fn paper_protocol_has_ten_blocks() {
        let seen = walk(&ProtocolParams::default());
        let blocks = seen.iter().filter(|p| matches!(p, Phase::Train { .. })).count();
        assert_eq!(blocks, 10);
        assert_eq!(seen.len(), 1 + 10 + 1 + 3 + 1);
    }

    #[test]
    fn no_training_and_no_snapshots() {
        assert_eq!(walk(&params(0, 0)), vec![Phase::Inflate, Phase::Measure, Phase::Done(Outcome::Completed)]);
    }

    #[test]
    fn training_convergence_is_judged_on_the_last_block_only() {
        let p = params(2, 1);
        let t = next(&Phase::Train { block: 0 }, &trained(0, 0.5), &p).unwrap();
        assert!(t.flags.is_empty(), "an early block may still move");
        assert_eq!(t.next, Phase::Train { block: 1 });
        let t = next(&Phase::Train { block: 1 }, &trained(1, 0.5), &p).unwrap();
        assert_eq!(t.next, Phase::Measure);
        assert_eq!(
            t.flags,
            vec![Flag::TrainingNotConverged {
                max_displacement: 0.5,
                tolerance: p.train_tolerance
            }]
        );
        let t = next(&Phase::Train { block: 1 }, &trained(1, f64::NAN), &p).unwrap();
        assert!(matches!(t.flags[..], [Flag::TrainingNotConverged { .. }]), "NaN is not converged");
        let t = next(&Phase::Train { block: 1 }, &trained(1, p.train_tolerance), &p).unwrap();
        assert!(t.flags.is_empty(), "the tolerance itself passes");
    }

    #[test]
    fn unconverged_minimizations_are_flagged_with_their_phase() {
        let p = params(1, 1);
        let t = next(&Phase::Inflate, &PhaseReport::Inflated { minimize: STUCK }, &p).unwrap();
        assert_eq!(
            t.flags,
            vec![Flag::MinimizationNotConverged {
                phase: "inflate".into(),
                max_force: 3e-4
            }]
        );
        let report = PhaseReport::Trained {
            block: 0,
            max_displacement: 0.0,
            rms_displacement: 0.0,
            minimize: STUCK,
        };
        let t = next(&Phase::Train { block: 0 }, &report, &p).unwrap();
        assert_eq!(
            t.flags,
            vec![Flag::MinimizationNotConverged {
                phase: "train".into(),
                max_force: 3e-4
            }]
        );
        let report = PhaseReport::StationarityChecked {
            snapshot: 0,
            max_distance: 0.0,
            minimize: STUCK,
        };
        let t = next(&Phase::Stationarity { snapshot: 0 }, &report, &p).unwrap();
        assert_eq!(
            t.flags,
            vec![Flag::MinimizationNotConverged {
                phase: "stationarity".into(),
                max_force: 3e-4
            }]
        );
    }

    #[test]
    fn measurement_flags() {
        let p = params(0, 0);
        let report = PhaseReport::Measured {
            min_inner_contacts: 0,
            reference_inner_contacts: 1,
            harmonic_ratio: 0.5,
            azimuthal_ratio: f64::NAN,
        };
        let t = next(&Phase::Measure, &report, &p).unwrap();
        assert_eq!(t.next, Phase::Done(Outcome::Completed));
        assert_eq!(
            t.flags[..2],
            [
                Flag::ContactLost {
                    min_contacts: 0,
                    reference_contacts: 1
                },
                Flag::StrongHarmonic {
                    ratio: 0.5,
                    tolerance: p.harmonic_tolerance
                }
            ]
        );
        assert_eq!(t.flags.len(), 3);
        // NaN never equals itself: match the variant and check the ratio is the NaN given.
        assert!(
            matches!(t.flags[2], Flag::StrongAzimuthal { ratio, .. } if ratio.is_nan()),
            "a NaN ratio is flagged"
        );
        // Half the reference contacts left is the threshold itself: not flagged.
        let report = PhaseReport::Measured {
            min_inner_contacts: 10,
            reference_inner_contacts: 20,
            harmonic_ratio: 0.0,
            azimuthal_ratio: 0.0,
        };
        assert!(next(&Phase::Measure, &report, &p).unwrap().flags.is_empty());
        let report = PhaseReport::Measured {
            min_inner_contacts: 9,
            reference_inner_contacts: 20,
            harmonic_ratio: 0.0,
            azimuthal_ratio: 0.0,
        };
        assert_eq!(
            next(&Phase::Measure, &report, &p).unwrap().flags,
            vec![Flag::ContactLost {
                min_contacts: 9,
                reference_contacts: 20
            }]
        );
    }

    #[test]
    fn every_snapshot_is_judged() {
        let p = params(0, 3);
        let t = next(&Phase::Stationarity { snapshot: 1 }, &checked(1, 0.2), &p).unwrap();
        assert_eq!(t.next, Phase::Stationarity { snapshot: 2 });
        assert_eq!(
            t.flags,
            vec![Flag::NotStationary {
                snapshot: 1,
                max_distance: 0.2,
                tolerance: p.stationarity_tolerance
            }]
        );
        let t = next(&Phase::Stationarity { snapshot: 2 }, &checked(2, 0.0), &p).unwrap();
        assert_eq!(t.next, Phase::Done(Outcome::Completed));
    }

    #[test]
    fn mismatched_reports_are_rejected() {
        let p = params(2, 2);
        let phases = [
            Phase::Inflate,
            Phase::Train { block: 0 },
            Phase::Train { block: 1 },
            Phase::Measure,
            Phase::Stationarity { snapshot: 0 },
            Phase::Done(Outcome::Completed),
        ];
        let reports = [
            PhaseReport::Inflated { minimize: OK },
            trained(0, 0.0),
            trained(1, 0.0),
            measured_clean(),
            checked(0, 0.0),
        ];
        for (i, phase) in phases.iter().enumerate() {
            for (j, report) in reports.iter().enumerate() {
                let r = next(phase, report, &p);
                assert_eq!(r.is_ok(), i == j, "phase {phase:?} report {report:?}");
            }
        }
    }

    #[test]
    fn failure_ends_the_task() {
        let t = fail(Failure::Diverged {
            phase: "measure".into(),
            message: "NaN velocity of disk 7".into(),
        });
        assert_eq!(t.next.name(), "failed");
        assert!(t.flags.is_empty());
    }

    #[test]
    fn phases_round_trip_through_serde() {
        // Checkpoints serialize the phase; every variant must come back equal.
        let all = [
            Phase::Inflate,
            Phase::Train { block: 7 },
            Phase::Measure,
            Phase::Stationarity { snapshot: 2 },
            Phase::Done(Outcome::Completed),
            Phase::Done(Outcome::Failed(Failure::WallCrossed {
                phase: "train".into(),
                message: "disk 3".into(),
            })),
        ];
        for p in all {
            let text = serde_json::to_string(&p).unwrap();
            assert_eq!(serde_json::from_str::<Phase>(&text).unwrap(), p);
        }
    }
}
