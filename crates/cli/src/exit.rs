//! How a failure becomes a message and an exit code.
//!
//! Commands return `anyhow::Result`; a failure is tagged with its [`Failure`] class where it
//! arises (`.fail(Failure::Input, "reading FILE")`), and untagged library errors are classified
//! by their type. The message printed is the whole chain, outermost first.

use std::fmt;
use std::process::ExitCode;

use kappa_analysis::AnalysisError;
use kappa_lammps::LammpsError;
use kappa_sim::SimError;

/// The `--help` epilogue listing the exit codes.
pub const EXIT_CODES_HELP: &str = "Exit codes: 0 success, 1 unexpected failure, 2 bad usage or parameter value, \
3 bad input file, 4 computation failed, 5 LAMMPS missing or failed, 6 output not written, \
130 interrupted by SIGINT (Ctrl-C), 143 interrupted by SIGTERM (the run resumes where it stopped).";

/// What kind of failure, and so which exit code.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Failure {
    /// A flag value or combination that cannot work (exit 2, as clap's own usage errors).
    Usage,
    /// An input file that is missing, unreadable or malformed (exit 3).
    Input,
    /// A simulation or fit that failed on valid input (exit 4).
    Compute,
    /// `lmp` missing or failing (exit 5).
    Tool,
    /// An output file or stream that could not be written (exit 6).
    Output,
    /// Stopped by a signal before the work was done (exit 128 + the signal: 130 for
    /// SIGINT, 143 for SIGTERM, as a shell reports a process the signal killed).
    Interrupted(StopSignal),
}

/// The signal that stopped a run.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum StopSignal {
    /// SIGINT (Ctrl-C).
    Interrupt,
    /// SIGTERM (a scheduler, `kill`).
    Terminate,
}

impl StopSignal {
    /// The exit code of a process stopped by this signal: 128 + its number.
    pub fn exit_code(self) -> u8 {
        match self {
            Self::Interrupt => 130,
            Self::Terminate => 143,
        }
    }
}

impl Failure {
    fn code(self) -> u8 {
        match self {
            Self::Usage => 2,
            Self::Input => 3,
            Self::Compute => 4,
            Self::Tool => 5,
            Self::Output => 6,
            Self::Interrupted(sig) => sig.exit_code(),
        }
    }
}

/// A context layer that carries the failure class.
#[derive(Debug)]
struct Tagged {
    class: Failure,
    what: String,
}

impl fmt::Display for Tagged {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.what)
    }
}

/// A failure that is only a message (no underlying library error).
pub fn failure(class: Failure, what: impl fmt::Display) -> anyhow::Error {
    anyhow::Error::msg(what.to_string()).context(Tagged { class, what: String::new() })
}

/// Tags a result's error with a class and what was being done.
pub trait Fail<T> {
    /// On error: `what` becomes the outermost message and `class` the exit code.
    fn fail(self, class: Failure, what: impl fmt::Display) -> anyhow::Result<T>;
}

impl<T, E: Into<anyhow::Error>> Fail<T> for Result<T, E> {
    fn fail(self, class: Failure, what: impl fmt::Display) -> anyhow::Result<T> {
        self.map_err(|e| e.into().context(Tagged { class, what: what.to_string() }))
    }
}

/// The class of an error: the outermost tag, else from the first library error in the chain.
pub fn classify(err: &anyhow::Error) -> Option<Failure> {
    // anyhow looks through every context layer for the type, outermost first.
    if let Some(t) = err.downcast_ref::<Tagged>() {
        return Some(t.class);
    }
    err.chain().find_map(|c| {
        if let Some(e) = c.downcast_ref::<LammpsError>() {
            return Some(match e {
                LammpsError::Parse { .. } | LammpsError::IdMismatch { .. } | LammpsError::Io { .. } => Failure::Input,
                LammpsError::InvalidInput { .. } => Failure::Usage,
                LammpsError::Spawn { .. } | LammpsError::LammpsFailed { .. } | LammpsError::NoLoopTime { .. } => Failure::Tool,
            });
        }
        if let Some(e) = c.downcast_ref::<SimError>() {
            return Some(match e {
                SimError::BadParam { .. }
                | SimError::NonFinite { .. }
                | SimError::NoDisks
                | SimError::UnreachablePhi { .. }
                | SimError::UnstableTimeStep { .. }
                | SimError::BadWalls { .. }
                | SimError::ThreadPool { .. } => Failure::Usage,
                _ => Failure::Compute,
            });
        }
        if let Some(e) = c.downcast_ref::<AnalysisError>() {
            return Some(match e {
                AnalysisError::InvalidParameter { .. } | AnalysisError::UnknownModel { .. } => Failure::Usage,
                _ => Failure::Compute,
            });
        }
        None
    })
}

/// Prints a failure (`error: ...` plus its causes) and returns the exit code.
pub fn report(result: anyhow::Result<()>) -> ExitCode {
    let err = match result {
        Ok(()) => return ExitCode::SUCCESS,
        Err(e) => e,
    };
    // A reader that stopped reading (`kappa theory ... | head`) is not a failure.
    if err
        .chain()
        .any(|c| c.downcast_ref::<std::io::Error>().is_some_and(|e| e.kind() == std::io::ErrorKind::BrokenPipe))
    {
        return ExitCode::SUCCESS;
    }
    let mut lines = err.chain().map(|c| c.to_string()).filter(|s| !s.is_empty());
    let mut previous = lines.next().unwrap_or_else(|| "unknown failure".into());
    let mut text = format!("error: {previous}");
    for cause in lines {
        // Library errors often end with their source's message already ("path: reason").
        if previous.ends_with(&cause) {
            continue;
        }
        text.push_str("\n  caused by: ");
        text.push_str(&cause);
        previous = cause;
    }
    eprintln!("{text}");
    ExitCode::from(classify(&err).map_or(1, Failure::code))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn tags_win_over_library_types() {
        let e: Result<(), SimError> = Err(SimError::NoDisks);
        let e = e.fail(Failure::Input, "reading x").unwrap_err();
        assert_eq!(classify(&e), Some(Failure::Input));
        assert_eq!(e.to_string(), "reading x");
        let e = anyhow::Error::from(SimError::NoDisks);
        assert_eq!(classify(&e), Some(Failure::Usage));
        let e = failure(Failure::Tool, "no lmp");
        assert_eq!(classify(&e), Some(Failure::Tool));
        assert!(e.chain().any(|c| c.to_string() == "no lmp"));
    }
}
