//! What a submission records: the arrays planned (array, index -> content id) in the
//! manifest, written before anything is submitted, and the Slurm job ids in
//! `RESULTS/slurm/submissions.json`.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use kappa_runner::store::Store;
use serde::{Deserialize, Serialize};

use crate::error::{SlurmError, io, write_atomic};

/// Format of the manifest and of `submissions.json`.
pub const SLURM_FORMAT_VERSION: u32 = 1;

/// What an array runs.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum ArrayKind {
    /// Packings and their moduli, one per element.
    Packings,
    /// Protocol tasks, one per element.
    Tasks,
    /// The summary (`summary.h5`) and the report: a single job, not an array.
    Summary,
}

/// What an array waits for before it starts.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Dependency {
    /// Nothing.
    None,
    /// Element `i` waits for element `i` of another array (`aftercorr`).
    Corresponding(Upstream),
    /// Waits until every listed array has ended, however (`afterany`).
    AllEnded(Vec<Upstream>),
}

/// An array this submission depends on.
#[derive(Debug, Clone, PartialEq, Eq, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Upstream {
    /// An array of this submission, by name.
    New(String),
    /// A job of an earlier submission still queued or running, by Slurm job id.
    Queued(String),
}

/// One array of a submission.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PlannedArray {
    /// Name (`packings`, `tasks-000`, ..., `summary`); also the script's file stem.
    pub name: String,
    /// What it runs.
    pub kind: ArrayKind,
    /// Array index -> content id (empty for the summary job).
    pub elements: BTreeMap<u32, String>,
    /// What it waits for.
    pub dependency: Dependency,
}

/// `manifest.json` of a submission: what each array element runs.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Manifest {
    /// [`SLURM_FORMAT_VERSION`].
    pub format: u32,
    /// The submission's number in the store.
    pub submission: u32,
    /// The copy of the sweep file the workers read (editing the original changes nothing).
    pub sweep: PathBuf,
    /// The results directory (absolute).
    pub results: PathBuf,
    /// The arrays, in submission order.
    pub arrays: Vec<PlannedArray>,
}

/// One submitted array, as recorded in `submissions.json`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SubmittedArray {
    /// Its name in the manifest.
    pub name: String,
    /// What it runs.
    pub kind: ArrayKind,
    /// The Slurm job id (of the whole array).
    pub slurm_job: String,
    /// Array index -> content id.
    pub elements: BTreeMap<u32, String>,
}

/// One `kappa slurm submit`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Submission {
    /// 1, 2, ... in the order of submission.
    pub number: u32,
    /// Its directory (manifest, scripts, logs).
    pub dir: PathBuf,
    /// When [Unix seconds].
    pub submitted_unix: f64,
    /// What was submitted (arrays whose `sbatch` succeeded).
    pub arrays: Vec<SubmittedArray>,
}

/// `RESULTS/slurm/submissions.json`.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct Submissions {
    /// [`SLURM_FORMAT_VERSION`].
    pub format: u32,
    /// Every submission, oldest first.
    pub submissions: Vec<Submission>,
}

/// The Slurm directory of a store.
pub fn slurm_dir(store: &Store) -> PathBuf {
    store.root().join("slurm")
}

fn submissions_path(store: &Store) -> PathBuf {
    slurm_dir(store).join("submissions.json")
}

/// Reads `submissions.json` (empty when absent; a newer format is refused).
pub fn read_submissions(store: &Store) -> Result<Submissions, SlurmError> {
    let path = submissions_path(store);
    match std::fs::read_to_string(&path) {
        Ok(text) => {
            let s: Submissions = serde_json::from_str(&text).map_err(|e| SlurmError::Corrupt {
                path: path.clone(),
                message: e.to_string(),
            })?;
            if s.format > SLURM_FORMAT_VERSION {
                return Err(SlurmError::Corrupt {
                    path,
                    message: format!("format {} is newer than this kappa's {SLURM_FORMAT_VERSION}", s.format),
                });
            }
            Ok(s)
        }
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => Ok(Submissions {
            format: SLURM_FORMAT_VERSION,
            submissions: Vec::new(),
        }),
        Err(e) => Err(SlurmError::Io {
            op: "reading",
            path,
            source: e,
        }),
    }
}

pub(crate) fn write_submissions(store: &Store, s: &Submissions) -> Result<(), SlurmError> {
    write_atomic(&submissions_path(store), serde_json::to_string_pretty(s).expect("serializable").as_bytes())
}

/// Reads a manifest.
pub fn read_manifest(path: &Path) -> Result<Manifest, SlurmError> {
    let text = std::fs::read_to_string(path).map_err(io("reading", path))?;
    let m: Manifest = serde_json::from_str(&text).map_err(|e| SlurmError::Corrupt {
        path: path.to_owned(),
        message: e.to_string(),
    })?;
    if m.format > SLURM_FORMAT_VERSION {
        return Err(SlurmError::Corrupt {
            path: path.to_owned(),
            message: format!("format {} is newer than this kappa's {SLURM_FORMAT_VERSION}", m.format),
        });
    }
    Ok(m)
}
