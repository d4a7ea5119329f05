//! The crate's one error type.

use std::path::PathBuf;

/// Everything that can go wrong reading, writing or running LAMMPS files.
///
/// Parse errors name the file (or the name the caller gave a stream), the 1-based line number
/// and what was expected there.
#[derive(Debug, thiserror::Error)]
pub enum LammpsError {
    /// Reading or writing a file failed.
    #[error("{}: {source}", path.display())]
    Io {
        /// The file.
        path: PathBuf,
        /// The underlying error.
        #[source]
        source: std::io::Error,
    },
    /// A file's content is not what the format allows.
    #[error("{}:{line}: {kind}", path.display())]
    Parse {
        /// The file.
        path: PathBuf,
        /// 1-based line number; for something missing at the end, the last line of the file.
        line: usize,
        /// What is wrong.
        kind: ParseErrorKind,
    },
    /// Data handed to a writer cannot make a valid file.
    #[error("cannot write {what}: {reason}")]
    InvalidInput {
        /// What was being written.
        what: &'static str,
        /// What is wrong and what would be valid.
        reason: String,
    },
    /// A dump frame's atoms are not the atoms of the reference they are compared with.
    #[error("dump frame at time step {timestep}: {reason}")]
    IdMismatch {
        /// The frame's time step.
        timestep: u64,
        /// Which id is missing or extra.
        reason: String,
    },
    /// `lmp` could not be started.
    #[error("cannot start LAMMPS `{}`: {source}", program.display())]
    Spawn {
        /// The program that was run.
        program: PathBuf,
        /// The underlying error.
        #[source]
        source: std::io::Error,
    },
    /// `lmp` ran but failed.
    #[error("LAMMPS `{}` failed ({status}); last lines of its output:\n{tail}", program.display())]
    LammpsFailed {
        /// The program that was run.
        program: PathBuf,
        /// Its exit status.
        status: std::process::ExitStatus,
        /// The last lines of its standard output and error (LAMMPS prints `ERROR: ...` there).
        tail: String,
    },
    /// The LAMMPS log has no `Loop time` line to time a run by.
    #[error("no `Loop time of ...` line in the LAMMPS output of `{}`", deck.display())]
    NoLoopTime {
        /// The deck that was run.
        deck: PathBuf,
    },
}

/// What is wrong at a given line of a file.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ParseErrorKind {
    /// A token that should be a number is not one.
    #[error("expected a number for {field}, found `{text}`")]
    BadNumber {
        /// The quantity that was being read (e.g. `x`, `atom count`).
        field: &'static str,
        /// The offending token.
        text: String,
    },
    /// A number is NaN or infinite.
    #[error("{field} is `{text}`: NaN and infinities are not allowed")]
    NotFinite {
        /// The quantity.
        field: &'static str,
        /// The offending token.
        text: String,
    },
    /// A quantity that must be positive is not.
    #[error("{field} must be positive, found {value}")]
    NotPositive {
        /// The quantity.
        field: &'static str,
        /// Its value.
        value: f64,
    },
    /// A count larger than kappa reads: it would be allocated before the lines it promises
    /// are read.
    #[error("{field} is {found}, more than the {limit} kappa reads (as many disks as a sweep's system.n allows)")]
    TooMany {
        /// The quantity (`atom count`).
        field: &'static str,
        /// The count in the file.
        found: u64,
        /// The largest accepted.
        limit: u64,
    },
    /// A line has the wrong number of columns.
    #[error("{what}: expected {expected} columns, found {found}")]
    ColumnCount {
        /// Which kind of line.
        what: &'static str,
        /// Valid counts, as text (e.g. `7 or 10`).
        expected: String,
        /// The count found.
        found: usize,
    },
    /// The file ends inside a section or frame.
    #[error("file ends after {found} of the {expected} lines of {what}")]
    Truncated {
        /// The section or item.
        what: &'static str,
        /// Lines the header promised.
        expected: usize,
        /// Lines present.
        found: usize,
    },
    /// A required header line is absent.
    #[error("missing header line `{0}`")]
    MissingHeader(&'static str),
    /// A required section is absent.
    #[error("missing section `{0}`")]
    MissingSection(&'static str),
    /// A required dump column is absent.
    #[error("the ATOMS columns lack `{0}`")]
    MissingColumn(&'static str),
    /// The same atom id appears twice.
    #[error("atom id {id} appears twice (first at line {first_line})")]
    DuplicateId {
        /// The id.
        id: u64,
        /// Line of its first appearance.
        first_line: usize,
    },
    /// A section refers to an atom the `Atoms` section does not define.
    #[error("{what} refers to atom id {id}, which the Atoms section does not define")]
    UnknownId {
        /// The section.
        what: &'static str,
        /// The id.
        id: u64,
    },
    /// An atom type outside `1..=atom types`.
    #[error("atom type {found} outside 1..={types}")]
    BadType {
        /// The type found.
        found: i64,
        /// The number of atom types in the header.
        types: usize,
    },
    /// An atom id must be a positive integer.
    #[error("atom id must be a positive integer, found `{0}`")]
    BadId(String),
    /// A section appears twice.
    #[error("section `{0}` appears twice")]
    DuplicateSection(String),
    /// A comment says the Atoms section is of another atom style.
    #[error("Atoms section is of atom style `{0}`; only `sphere` is supported")]
    AtomStyle(String),
    /// Something valid LAMMPS that kappa does not handle.
    #[error("unsupported: {0}")]
    Unsupported(String),
    /// A line that is not what this place in the file needs.
    #[error("expected {expected}, found `{found}`")]
    Unexpected {
        /// What would be valid here.
        expected: &'static str,
        /// The line found (trimmed).
        found: String,
    },
    /// A count that disagrees with the lines present.
    #[error("{what}: expected {expected}, found {found}")]
    CountMismatch {
        /// What was counted.
        what: &'static str,
        /// The count promised.
        expected: usize,
        /// The count found.
        found: usize,
    },
    /// Rows not in strictly increasing id order where the format requires it.
    #[error("ids must increase strictly: {id} follows {previous}")]
    NotSorted {
        /// The id found.
        id: u64,
        /// The id of the previous row.
        previous: u64,
    },
}
