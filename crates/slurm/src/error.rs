//! Errors of the Slurm layer, each naming its file, command or job.

use std::path::{Path, PathBuf};

use kappa_runner::store::StoreError;

/// Errors of the Slurm layer.
#[derive(Debug, thiserror::Error)]
pub enum SlurmError {
    /// The store.
    #[error(transparent)]
    Store(#[from] StoreError),
    /// The sweep file.
    #[error(transparent)]
    Sweep(#[from] kappa_sweep::SweepErrors),
    /// A file operation failed.
    #[error("{op} {path}: {source}")]
    Io {
        /// What was being done.
        op: &'static str,
        /// The file.
        path: PathBuf,
        /// The OS error.
        source: std::io::Error,
    },
    /// A manifest or record that does not parse, or is of a newer format.
    #[error("{path}: {message}")]
    Corrupt {
        /// The file.
        path: PathBuf,
        /// What is wrong.
        message: String,
    },
    /// The manifest has no such array or element.
    #[error("{manifest}: no element {index:?} in array `{array}` (arrays: {known})")]
    NoElement {
        /// The manifest.
        manifest: PathBuf,
        /// The array asked for.
        array: String,
        /// The index asked for.
        index: Option<u32>,
        /// The arrays it has.
        known: String,
    },
    /// A manifest entry whose id the sweep does not produce (the sweep copy was edited).
    #[error("{manifest}: job {id} is not in the sweep {sweep}")]
    NotInSweep {
        /// The manifest.
        manifest: PathBuf,
        /// The content id.
        id: String,
        /// The sweep file.
        sweep: PathBuf,
    },
    /// No array index given and `SLURM_ARRAY_TASK_ID` unset or not a number.
    #[error("no array index: pass --index or run inside a Slurm job array (SLURM_ARRAY_TASK_ID is {0:?})")]
    NoArrayIndex(Option<String>),
    /// A value that cannot be written into a batch script safely (a control character:
    /// a newline would end the `#SBATCH` block and start a shell command).
    #[error("{what} {value:?} cannot go into a Slurm script: it holds a control character (a newline, a tab, ...); {fix}")]
    Unscriptable {
        /// What the value is (`the results directory`, `--sbatch-arg`).
        what: &'static str,
        /// The value.
        value: String,
        /// What to do instead.
        fix: &'static str,
    },
    /// A Slurm command could not be run or failed.
    #[error("`{command}` failed: {message}")]
    Command {
        /// The command line.
        command: String,
        /// Its error output, or why it did not start.
        message: String,
    },
}

pub(crate) fn io<'a>(op: &'static str, path: &'a Path) -> impl FnOnce(std::io::Error) -> SlurmError + 'a {
    move |source| SlurmError::Io {
        op,
        path: path.to_owned(),
        source,
    }
}

pub(crate) fn write_atomic(path: &Path, bytes: &[u8]) -> Result<(), SlurmError> {
    kappa_store::write_atomic(path, bytes).map_err(|e| SlurmError::Corrupt {
        path: path.to_owned(),
        message: e.to_string(),
    })
}
