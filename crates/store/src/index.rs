//! `index.json`: the runner's compact record of every job's status, so that `kappa status`
//! and the report read one file instead of walking every job directory. It caches what the
//! job files say; the runner writes it (under its lock), anyone may read it.

use std::collections::BTreeMap;
use std::path::Path;

use serde::{Deserialize, Serialize};

use crate::paths::{PACKINGS_DIR, TASKS_DIR};

/// File name of the index, in the results root.
pub const INDEX_FILE: &str = "index.json";

/// Kinds of job in the store.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum JobKind {
    /// A packing and its moduli.
    Packing,
    /// A protocol task.
    Task,
}

impl JobKind {
    /// Its directory under the results root (`packings`, `tasks`).
    pub fn dir(self) -> &'static str {
        match self {
            JobKind::Packing => PACKINGS_DIR,
            JobKind::Task => TASKS_DIR,
        }
    }
}

/// A job's status as recorded in the index.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum JobStatus {
    /// Not started.
    Pending,
    /// Claimed and running (or stale, if its claim is no longer held).
    Running,
    /// Stopped at a checkpoint; resumes on the next run.
    Interrupted,
    /// Finished with a result.
    Done,
    /// Finished with a failure (its result says why).
    Failed,
}

/// One line of the index.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct IndexEntry {
    /// Packing or task.
    pub kind: JobKind,
    /// Status.
    pub status: JobStatus,
    /// Human label (`seed 3, omega 1.9`).
    pub label: String,
    /// Current or last phase.
    pub phase: String,
    /// Number of flags raised.
    pub flags: u32,
    /// Last update [Unix seconds].
    pub updated_unix: f64,
    /// Last error, for failures.
    pub error: Option<String>,
}

/// Reads `<root>/index.json` (empty when absent); `Err` names what is wrong with it.
pub fn read_index(root: &Path) -> Result<BTreeMap<String, IndexEntry>, String> {
    let path = root.join(INDEX_FILE);
    match std::fs::read_to_string(&path) {
        Ok(text) => serde_json::from_str(&text).map_err(|e| format!("{}: not a valid index: {e}", path.display())),
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => Ok(BTreeMap::new()),
        Err(e) => Err(format!("reading {}: {e}", path.display())),
    }
}
