//! The problems of a run: missing and failed tasks, and the flags of the finished ones
//! (non-stationary, contact lost, fits that did not converge or miss the ensemble's profile),
//! with their digest (counts per point and kind, each kind explained in a line).
//!
//! A fit's quality is judged against ensemble errors: the refits of [`crate::wavenumber`], whose
//! band errors are the spread over a point's configurations. The tasks' own `chi^2/dof` use
//! per-period errors, which measure the timing noise of a deterministic oscillation, not the
//! disorder a continuum theory averages over; they are shown in the tables, never flagged. A
//! fitter's note that `kappa` or `gamma0` is compatible with 0 is a result (the answer section
//! reports it), not a problem.

use std::collections::BTreeMap;
use std::fmt::Write as _;

use kappa_store::index::JobStatus;
use kappa_store::records::{Flag, Outcome};

use crate::figure::csv_field;
use crate::store::{StoreContents, TaskEntry, TaskState};
use crate::tables::Table;
use crate::wavenumber::{TaskWavenumber, Weights};

/// `chi^2/dof` against ensemble errors above which a fit is called poor. A model that
/// reproduces the ensemble mean has about `(n - 1) / n`, and with few configurations the band
/// spreads are themselves uncertain (a few is not unusual); ten means the model misses the data.
pub const POOR_FIT_CHI2_DOF: f64 = 10.0;

/// The fitter's notes that are results rather than problems.
const RESULT_NOTES: [&str; 2] = ["KappaNearZero", "Gamma0NearZero"];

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
    /// A theory fit did not converge (beyond notes that are results, [`RESULT_NOTES`]).
    FitNotConverged,
    /// A fit whose `chi^2/dof` against ensemble errors exceeds [`POOR_FIT_CHI2_DOF`]: the free
    /// wavenumber fit, so that the model itself misses the profile.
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
            Self::PoorFit => "Poor fits against ensemble errors (χ²/dof > 10)",

            Self::TrainingNotConverged => "Training not converged",
            Self::MinimizationNotConverged => "Minimizations stopped on their iteration limit",
            Self::StrongHarmonic => "Strong 2ω harmonic",
            Self::StrongAzimuthal => "Strong azimuthal response",
        }
    }

    /// What the kind means, in one line.
    pub fn explain(self) -> &'static str {
        match self {
            Self::Missing => "no result yet: pending, running or interrupted (the next run resumes it).",
            Self::Failed => "the task stopped with an error (a disk crossing a wall, a blow-up); its reason is recorded, `--retry-failed` runs it again.",
            Self::NotStationary => {
                "a stationarity snapshot minimized farther from the reference equilibrium than the tolerance: a rearrangement during the measurement (often one loose disk)."
            }
            Self::ContactLost => {
                "fewer than the set fraction of the inner wall's contacts remained: a gap opened, outside the linear regime the theory describes."
            }
            Self::FitNotConverged => "the fitter flagged its result (singular covariance, an ambiguous minimum, a parameter at a bound other than κ = 0).",
            Self::PoorFit => "the model with a free wavenumber misses the profile by more than ten times the spread of the configurations' profiles.",
            Self::TrainingNotConverged => "the last training block still moved a disk by more than the tolerance between equilibria.",
            Self::MinimizationNotConverged => "a minimization stopped on its iteration limit, above the force tolerance.",
            Self::StrongHarmonic => "the 2ω component exceeds the set fraction of the fundamental: a nonlinear response.",
            Self::StrongAzimuthal => "the azimuthal response exceeds the set fraction of the radial one.",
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

/// Whether a fitter's notes (`KappaNearZero; AmbiguousMinimum`) hold anything but results.
fn notes_are_problems(notes: &str) -> bool {
    notes.split(';').map(str::trim).any(|n| !n.is_empty() && !RESULT_NOTES.contains(&n))
}

/// The ensemble refits of a task (those with ensemble errors only).
fn ensemble_refits<'a>(t: &'a TaskEntry, waves: &'a [TaskWavenumber]) -> impl Iterator<Item = &'a TaskWavenumber> {
    waves.iter().filter(move |w| {
        w.seed == t.task.seed && w.omega.to_bits() == t.task.omega.to_bits() && w.axes == t.task.axes && matches!(w.weights, Weights::Ensemble { .. })
    })
}

/// The fit-quality problem of a task, judged by its refits with ensemble errors: a model whose
/// free-wavenumber fit misses the profile. (A bounded fit that stops at `kappa = 0` and misses a
/// profile that wants `kappa^2 < 0` is the answer, not a problem: the verdict says it.)
fn fit_quality(t: &TaskEntry, waves: &[TaskWavenumber]) -> Option<String> {
    let poor: Vec<String> = ensemble_refits(t, waves)
        .filter_map(|w| {
            let f = w.fit.as_ref().ok().filter(|f| f.converged())?;
            (f.chi2_dof > POOR_FIT_CHI2_DOF).then(|| format!("{}: χ²/dof = {:.1} against ensemble errors", w.model, f.chi2_dof))
        })
        .collect();
    (!poor.is_empty()).then(|| poor.join("; "))
}

/// Every problem, by kind then in task order; `waves` are the refits with ensemble errors
/// ([`crate::wavenumber::compute`]) that judge the fits.
pub fn problems(store: &StoreContents, waves: &[TaskWavenumber]) -> Vec<Problem> {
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
                    if matches!(f, Flag::FitNotConverged { notes, .. } if !notes_are_problems(notes)) {
                        continue;
                    }
                    let (kind, detail) = flag_problem(f);
                    seen.entry(kind).or_insert(detail);
                }
                if let Some(detail) = fit_quality(t, waves) {
                    seen.insert(ProblemKind::PoorFit, detail);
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

/// The digest of the problems: one row per point (omega and further axes) with a problem, one
/// column per kind present, each cell the tasks of that point with that kind.
pub fn digest_table(store: &StoreContents, problems: &[Problem]) -> Table {
    let mut kinds: Vec<ProblemKind> = problems.iter().map(|p| p.kind).collect();
    kinds.sort();
    kinds.dedup();
    let mut header = vec!["ω".to_owned(), "tasks".to_owned()];
    header.extend(kinds.iter().map(|k| k.name().replace('_', " ")));
    let mut t = Table { header, rows: Vec::new() };
    for p in &store.summary.points {
        let here: Vec<&Problem> = problems.iter().filter(|q| p.member_ids.contains(&q.task_id)).collect();
        if here.is_empty() {
            continue;
        }
        let mut row = vec![crate::tables::point_label(p.omega, &p.axes), p.members.to_string()];
        for k in &kinds {
            let n = here.iter().filter(|q| q.kind == *k).count();
            row.push(if n == 0 { String::new() } else { n.to_string() });
        }
        t.rows.push(row);
    }
    t
}

/// The points whose fits cannot be judged against ensemble errors (fewer than
/// [`crate::wavenumber::MIN_ENSEMBLE`] configurations done), as labels.
pub fn unjudged_points(store: &StoreContents, waves: &[TaskWavenumber]) -> Vec<String> {
    store
        .summary
        .points
        .iter()
        .filter(|p| p.done > 0)
        .filter(|p| {
            !waves
                .iter()
                .any(|w| w.omega.to_bits() == p.omega.to_bits() && w.axes == p.axes && matches!(w.weights, Weights::Ensemble { .. }))
        })
        .map(|p| crate::tables::point_label(p.omega, &p.axes))
        .collect()
}

/// Problems counted by kind name.
pub fn counts(problems: &[Problem]) -> BTreeMap<String, usize> {
    let mut m = BTreeMap::new();
    for p in problems {
        *m.entry(p.kind.name().to_owned()).or_default() += 1;
    }
    m
}

/// `tables/flags.csv`.
pub fn flags_csv(problems: &[Problem]) -> String {
    let mut out = String::from("kind,task_id,task,detail\n");
    for p in problems {
        let _ = writeln!(out, "{},{},{},{}", p.kind.name(), p.task_id, csv_field(&p.label), csv_field(&p.detail));
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fitter_notes_that_kappa_or_gamma0_are_zero_are_results_not_problems() {
        assert!(!notes_are_problems("KappaNearZero"));
        assert!(!notes_are_problems("KappaNearZero; Gamma0NearZero"));
        assert!(notes_are_problems("KappaNearZero; AmbiguousMinimum"));
        assert!(notes_are_problems("SingularCovariance"));
        assert!(!notes_are_problems(""));
    }

    #[test]
    fn every_kind_is_explained_in_one_line() {
        use ProblemKind::*;
        for k in [
            Missing,
            Failed,
            NotStationary,
            ContactLost,
            FitNotConverged,
            PoorFit,
            TrainingNotConverged,
            MinimizationNotConverged,
            StrongHarmonic,
            StrongAzimuthal,
        ] {
            let e = k.explain();
            assert!(!e.is_empty() && !e.contains('\n') && e.ends_with('.'), "{}: {e}", k.name());
        }
    }
}
