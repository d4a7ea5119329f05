//! The results directory as a shared, crash-safe store: a format marker, per-job claims
//! with OS advisory locks (they vanish with the process that held them, so a kill never
//! leaves a stale lock), heartbeats, and a compact index updated atomically so that `status`
//! reads one file instead of walking every task directory.

use std::collections::BTreeMap;
use std::fs::{self, File, OpenOptions};
use std::io::Write;
use std::path::{Path, PathBuf};
use std::time::{SystemTime, UNIX_EPOCH};

use serde::{Deserialize, Serialize};

use crate::id::STORE_FORMAT_VERSION;

/// Errors of the store.
#[derive(Debug, thiserror::Error)]
pub enum StoreError {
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
    /// The directory holds a store of a newer format.
    #[error("{path} is a result store of format {found}; this kappa writes format {STORE_FORMAT_VERSION} and will not touch a newer one (upgrade kappa)")]
    NewerFormat {
        /// The store.
        path: PathBuf,
        /// Its format.
        found: u32,
    },
    /// A store file that does not parse.
    #[error("{path}: {message}")]
    Corrupt {
        /// The file.
        path: PathBuf,
        /// What is wrong.
        message: String,
    },
}

fn io<'a>(op: &'static str, path: &'a Path) -> impl FnOnce(std::io::Error) -> StoreError + 'a {
    move |source| StoreError::Io {
        op,
        path: path.to_owned(),
        source,
    }
}

/// Seconds since the Unix epoch.
pub fn now_unix() -> f64 {
    SystemTime::now().duration_since(UNIX_EPOCH).map(|d| d.as_secs_f64()).unwrap_or(0.0)
}

/// This machine's host name (for claims and provenance).
pub fn host_name() -> String {
    fs::read_to_string("/proc/sys/kernel/hostname")
        .ok()
        .map(|s| s.trim().to_owned())
        .filter(|s| !s.is_empty())
        .or_else(|| std::env::var("HOSTNAME").ok())
        .unwrap_or_else(|| "unknown".into())
}

/// `kappa-store.json`: what kind of directory this is.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct StoreMarker {
    /// Store format version.
    pub format: u32,
    /// The kappa version that created it.
    pub created_by: String,
}

/// Who holds a claim.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Holder {
    /// Process id.
    pub pid: u32,
    /// Host name.
    pub host: String,
    /// When the claim was taken [Unix seconds].
    pub since_unix: f64,
    /// Slurm job id, when run inside a Slurm job.
    pub slurm_job: Option<String>,
}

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
    fn dir(self) -> &'static str {
        match self {
            JobKind::Packing => "packings",
            JobKind::Task => "tasks",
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

/// The results directory.
#[derive(Debug, Clone)]
pub struct Store {
    root: PathBuf,
}

impl Store {
    /// Opens `root` as a store, creating it when absent; refuses a newer format.
    pub fn open(root: impl AsRef<Path>) -> Result<Self, StoreError> {
        let root = root.as_ref().to_owned();
        fs::create_dir_all(&root).map_err(io("creating", &root))?;
        let marker = root.join("kappa-store.json");
        match fs::read_to_string(&marker) {
            Ok(text) => {
                let m: StoreMarker = serde_json::from_str(&text).map_err(|e| StoreError::Corrupt {
                    path: marker.clone(),
                    message: e.to_string(),
                })?;
                if m.format > STORE_FORMAT_VERSION {
                    return Err(StoreError::NewerFormat { path: root, found: m.format });
                }
            }
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => {
                let m = StoreMarker {
                    format: STORE_FORMAT_VERSION,
                    created_by: format!("kappa {}", env!("CARGO_PKG_VERSION")),
                };
                kappa_store::write_atomic(&marker, serde_json::to_string_pretty(&m).expect("serializable").as_bytes()).map_err(|e| StoreError::Corrupt {
                    path: marker.clone(),
                    message: e.to_string(),
                })?;
            }
            Err(e) => {
                return Err(StoreError::Io {
                    op: "reading",
                    path: marker,
                    source: e,
                });
            }
        }
        Ok(Self { root })
    }

    /// The store's directory.
    pub fn root(&self) -> &Path {
        &self.root
    }

    /// The directory of a job.
    pub fn job_dir(&self, kind: JobKind, id: &str) -> PathBuf {
        self.root.join(kind.dir()).join(id)
    }

    /// Tries to claim a job; `None` when another process holds it.
    pub fn claim(&self, kind: JobKind, id: &str) -> Result<Option<Claim>, StoreError> {
        let dir = self.job_dir(kind, id);
        fs::create_dir_all(&dir).map_err(io("creating", &dir))?;
        let path = dir.join("claim.lock");
        let file = OpenOptions::new()
            .create(true)
            .truncate(false)
            .write(true)
            .open(&path)
            .map_err(io("opening", &path))?;
        match file.try_lock() {
            Ok(()) => {}
            Err(std::fs::TryLockError::WouldBlock) => return Ok(None),
            Err(std::fs::TryLockError::Error(e)) => {
                return Err(StoreError::Io {
                    op: "locking",
                    path,
                    source: e,
                });
            }
        }
        let holder = Holder {
            pid: std::process::id(),
            host: host_name(),
            since_unix: now_unix(),
            slurm_job: std::env::var("SLURM_JOB_ID").ok(),
        };
        let claim = Claim { _file: file, dir };
        kappa_store::write_atomic(claim.dir.join("holder.json"), serde_json::to_string(&holder).expect("serializable").as_bytes()).map_err(|e| {
            StoreError::Corrupt {
                path: claim.dir.join("holder.json"),
                message: e.to_string(),
            }
        })?;
        claim.heartbeat();
        Ok(Some(claim))
    }

    /// Whether some live process holds the claim of a job (probes the lock).
    pub fn is_claimed(&self, kind: JobKind, id: &str) -> bool {
        let path = self.job_dir(kind, id).join("claim.lock");
        match OpenOptions::new().write(true).open(&path) {
            Ok(f) => matches!(f.try_lock(), Err(std::fs::TryLockError::WouldBlock)),
            Err(_) => false,
        }
    }

    /// The holder recorded for a job, if any.
    pub fn holder(&self, kind: JobKind, id: &str) -> Option<Holder> {
        let text = fs::read_to_string(self.job_dir(kind, id).join("holder.json")).ok()?;
        serde_json::from_str(&text).ok()
    }

    /// Seconds since the job's last heartbeat.
    pub fn heartbeat_age(&self, kind: JobKind, id: &str) -> Option<f64> {
        let text = fs::read_to_string(self.job_dir(kind, id).join("heartbeat")).ok()?;
        text.trim().parse::<f64>().ok().map(|t| now_unix() - t)
    }

    fn index_path(&self) -> PathBuf {
        self.root.join("index.json")
    }

    /// Reads the index (empty when absent).
    pub fn index(&self) -> Result<BTreeMap<String, IndexEntry>, StoreError> {
        let path = self.index_path();
        match fs::read_to_string(&path) {
            Ok(text) => serde_json::from_str(&text).map_err(|e| StoreError::Corrupt { path, message: e.to_string() }),
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => Ok(BTreeMap::new()),
            Err(e) => Err(StoreError::Io {
                op: "reading",
                path,
                source: e,
            }),
        }
    }

    /// Applies `f` to the index under the index lock and writes it back atomically.
    pub fn update_index(&self, f: impl FnOnce(&mut BTreeMap<String, IndexEntry>)) -> Result<(), StoreError> {
        let lock_path = self.root.join("index.lock");
        let lock = OpenOptions::new()
            .create(true)
            .truncate(false)
            .write(true)
            .open(&lock_path)
            .map_err(io("opening", &lock_path))?;
        lock.lock().map_err(io("locking", &lock_path))?;
        let mut index = self.index()?;
        f(&mut index);
        let text = serde_json::to_string(&index).expect("serializable");
        let path = self.index_path();
        kappa_store::write_atomic(&path, text.as_bytes()).map_err(|e| StoreError::Corrupt { path, message: e.to_string() })?;
        Ok(())
    }

    /// Records one job's status in the index.
    pub fn record(&self, id: &str, entry: IndexEntry) -> Result<(), StoreError> {
        self.update_index(|index| {
            index.insert(id.to_owned(), entry);
        })
    }

    /// Appends a line to a job's log.
    pub fn log(&self, kind: JobKind, id: &str, line: &str) {
        let path = self.job_dir(kind, id).join("log.txt");
        if let Ok(mut f) = OpenOptions::new().create(true).append(true).open(path) {
            let _ = writeln!(f, "{:.3} {line}", now_unix());
        }
    }
}

/// A held claim on a job; released when dropped (or when the process dies).
#[derive(Debug)]
pub struct Claim {
    _file: File,
    dir: PathBuf,
}

impl Claim {
    /// Writes the current time as the job's heartbeat.
    pub fn heartbeat(&self) {
        let _ = kappa_store::write_atomic(self.dir.join("heartbeat"), format!("{:.3}", now_unix()).as_bytes());
    }

    /// The job's directory.
    pub fn dir(&self) -> &Path {
        &self.dir
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn claims_exclude_each_other_and_vanish_on_drop() {
        let dir = tempfile::tempdir().unwrap();
        let store = Store::open(dir.path()).unwrap();
        let a = store.claim(JobKind::Task, "t1").unwrap().expect("first claim");
        assert!(store.claim(JobKind::Task, "t1").unwrap().is_none(), "held elsewhere");
        assert!(store.is_claimed(JobKind::Task, "t1"));
        assert_eq!(store.holder(JobKind::Task, "t1").unwrap().pid, std::process::id());
        assert!(store.heartbeat_age(JobKind::Task, "t1").unwrap() < 60.0);
        drop(a);
        assert!(!store.is_claimed(JobKind::Task, "t1"));
        assert!(store.claim(JobKind::Task, "t1").unwrap().is_some(), "free again");
    }

    #[test]
    fn a_newer_store_is_refused() {
        let dir = tempfile::tempdir().unwrap();
        fs::write(dir.path().join("kappa-store.json"), r#"{"format": 99, "created_by": "kappa 9"}"#).unwrap();
        assert!(matches!(Store::open(dir.path()), Err(StoreError::NewerFormat { found: 99, .. })));
    }

    #[test]
    fn index_updates_accumulate() {
        let dir = tempfile::tempdir().unwrap();
        let store = Store::open(dir.path()).unwrap();
        for (id, status) in [("a", JobStatus::Running), ("b", JobStatus::Pending), ("a", JobStatus::Done)] {
            store
                .record(
                    id,
                    IndexEntry {
                        kind: JobKind::Task,
                        status,
                        label: id.into(),
                        phase: "x".into(),
                        flags: 0,
                        updated_unix: 0.0,
                        error: None,
                    },
                )
                .unwrap();
        }
        let index = store.index().unwrap();
        assert_eq!(index.len(), 2);
        assert_eq!(index["a"].status, JobStatus::Done);
    }
}
