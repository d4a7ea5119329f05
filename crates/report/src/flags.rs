//! The problems a reader must see first: missing and failed tasks, and the flags of the
//! finished ones (non-stationary, contact lost, fits that did not converge or fit poorly).

use std::collections::BTreeMap;

use kappa_store::index::JobStatus;
use kappa_store::records::{Flag, Outcome};

use crate::store::{StoreContents, TaskState};

/// `chi^2/dof` above which a fit is called poor. The lock-in errors of the bands are
/// statistical only, so a value of a few is expected; ten means the model misses the data.
pub const POOR_FIT_CHI2_DOF: f64 = 10.0;

/// Kinds of problem, in the order the report lists them.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
pub enum ProblemKind {
    /// No result yet.
    Missing,
    /// The task failed.
    Failed,
    /// A stationarity snapshot did not return to the reference.
    NotStationary,
    /// Disks lost contact with the inner wall.
    ContactLost,
    /// A theory fit did not converge.
    FitNotConverged,
    /// A fit whose `chi^2/dof` exceeds [`POOR_FIT_CHI2_DOF`].
    PoorFit,
    /// Training did not converge.
    TrainingNotConverged,
    /// A minimization stopped on its iteration limit.
    MinimizationNotConverged,
    /// The `2 omega` harmonic is not small.
    StrongHarmonic,
    /// The azimuthal response is not small.
    StrongAzimuthal,
}

impl ProblemKind {
    /// Identifier (CSV, summary counts).
    pub fn name(self) -> &'static str {
        match self {
            Self::Missing => "missing",
            Self::Failed => "failed",
            Self::NotStationary => "not_stationary",
            Self::ContactLost => "contact_lost",
            Self::FitNotConverged => "fit_not_converged",
            Self::PoorFit => "poor_fit",
            Self::TrainingNotConverged => "training_not_converged",
            Self::MinimizationNotConverged => "minimization_not_converged",
            Self::StrongHarmonic => "strong_harmonic",
            Self::StrongAzimuthal => "strong_azimuthal",
        }
    }

    /// Heading in the report.
    pub fn heading(self) -> &'static str {
        match self {
            Self::Missing => "Missing tasks (no result yet)",
            Self::Failed => "Failed tasks",
            Self::NotStationary => "Not stationary (a snapshot minimized to another equilibrium)",
            Self::ContactLost => "Contact lost with the inner wall (a hole opened)",
            Self::FitNotConverged => "Fits not converged cleanly (the fitter's flags)",
            Self::PoorFit => "Poor fits (χ²/dof > 10)",
            Self::TrainingNotConverged => "Training not converged",
            Self::MinimizationNotConverged => "Minimizations stopped on their iteration limit",
            Self::StrongHarmonic => "Strong 2ω harmonic",
            Self::StrongAzimuthal => "Strong azimuthal response",
        }
    }
}

/// One problem of one task.
#[derive(Debug, Clone, PartialEq)]
pub struct Problem {
    /// Kind.
    pub kind: ProblemKind,
    /// Task id.
    pub task_id: String,
    /// `seed 1, ω = 2`.
    pub label: String,
    /// Figures that qualify it.
    pub detail: String,
}

fn flag_problem(f: &Flag) -> (ProblemKind, String) {
    match f {
        Flag::NotStationary {
            snapshot,
            max_distance,
            tolerance,
        } => (
            ProblemKind::NotStationary,
            format!("snapshot {snapshot}: max distance {max_distance:.3e} > tolerance {tolerance:.3e}"),
        ),
        Flag::ContactLost {
            min_contacts,
            reference_contacts,
        } => (
            ProblemKind::ContactLost,
            format!("inner-wall contacts fell to {min_contacts} (reference {reference_contacts})"),
        ),
        Flag::FitNotConverged { model, notes } => (ProblemKind::FitNotConverged, format!("{model}: {}", readable_notes(notes))),
        Flag::TrainingNotConverged { max_displacement, tolerance } => (
            ProblemKind::TrainingNotConverged,
            format!("last block moved {max_displacement:.3e} > tolerance {tolerance:.3e}"),
        ),
        Flag::MinimizationNotConverged { phase, max_force } => (ProblemKind::MinimizationNotConverged, format!("{phase}: residual max force {max_force:.3e}")),
        Flag::StrongHarmonic { ratio, tolerance } => (ProblemKind::StrongHarmonic, format!("|2ω|/|ω| = {ratio:.3} > {tolerance:.3}")),
        Flag::StrongAzimuthal { ratio, tolerance } => (ProblemKind::StrongAzimuthal, format!("azimuthal/radial = {ratio:.3} > {tolerance:.3}")),
    }
}

/// The fitter's flag names in words (unknown names are kept as they are).
fn readable_notes(notes: &str) -> String {
    const WORDS: &[(&str, &str)] = &[
        ("KappaNearZero", "κ compatible with 0"),
        ("Gamma0NearZero", "γ₀ compatible with 0"),
        ("KappaAtUpperBound", "κ at its upper bound"),
        ("EpsAtBound", "ε at a bound"),
        ("SingularCovariance", "singular covariance (no errors)"),
        ("AmbiguousMinimum", "ambiguous minimum"),
    ];
    let mut out = notes.to_owned();
    for (name, words) in WORDS {
        out = out.replace(name, words);
    }
    out
}

fn status_word(s: Option<JobStatus>) -> &'static str {
    match s {
        None => "not started (not in the index)",
        Some(JobStatus::Pending) => "pending",
        Some(JobStatus::Running) => "running (or its runner died)",
        Some(JobStatus::Interrupted) => "interrupted at a checkpoint (resumes on the next run)",
        Some(JobStatus::Done) => "done per the index, but its result file is missing",
        Some(JobStatus::Failed) => "failed per the index, without a result file",
    }
}

/// Every problem, by kind then in task order.
pub fn problems(store: &StoreContents) -> Vec<Problem> {
    let mut out = Vec::new();
    for t in &store.tasks {
        let label = t.label();
        let mut push = |kind, detail: String| {
            out.push(Problem {
                kind,
                task_id: t.task.id.clone(),
                label: label.clone(),
                detail,
            })
        };
        match &t.state {
            TaskState::Missing { status, phase, error } => {
                let mut d = status_word(*status).to_owned();
                if let Some(p) = phase.as_deref().filter(|p| !p.is_empty() && *p != "pending") {
                    d.push_str(&format!("; phase {p}"));
                }
                if let Some(e) = error {
                    d.push_str(&format!("; last error: {e}"));
                }
                push(ProblemKind::Missing, d);
            }
            TaskState::Failed(r) => {
                let why = match &r.result.outcome {
                    Outcome::Failed(f) => format!("{f:?}"),
                    Outcome::Completed => String::new(),
                };
                push(ProblemKind::Failed, why);
            }
            TaskState::Done(r) => {
                // One line per kind and task: the first flag of a kind speaks for the others.
                let mut seen = BTreeMap::new();
                for f in &r.result.flags {
                    let (kind, detail) = flag_problem(f);
                    seen.entry(kind).or_insert(detail);
                }
                for fit in &r.result.fits {
                    if fit.chi2_dof.is_finite() && fit.chi2_dof > POOR_FIT_CHI2_DOF {
                        let d = format!("{}: χ²/dof = {:.2}", fit.model, fit.chi2_dof);
                        seen.entry(ProblemKind::PoorFit)
                            .and_modify(|s: &mut String| s.push_str(&format!("; {d}")))
                            .or_insert(d);
                    }
                }
                for (kind, detail) in seen {
                    push(kind, detail);
                }
            }
        }
    }
    out.sort_by_key(|p| p.kind);
    out
}

/// Problems counted by kind name.
pub fn counts(problems: &[Problem]) -> BTreeMap<String, usize> {
    let mut m = BTreeMap::new();
    for p in problems {
        *m.entry(p.kind.name().to_owned()).or_default() += 1;
    }
    m
}
