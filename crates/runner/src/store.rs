//! The results directory as a shared, crash-safe store: a format marker, per-job claims
//! with OS advisory locks (they vanish with the process that held them, so a kill never
//! leaves a stale lock), heartbeats, and a compact index updated atomically so that `status`
//! reads one file instead of walking every task directory.
//!
//! Nothing in the directory is trusted: every path written is checked to resolve inside the
//! store ([`Store::contained`]), the files kappa appends to or locks are opened without
//! following symbolic links, a damaged file is moved aside to `quarantine/` (never deleted,
//! [`Store::quarantine`]) so that its job runs again, and a damaged `index.json` (a cache of
//! what the files say) is set aside and rebuilt.

use std::collections::BTreeMap;
use std::fs::{self, File, OpenOptions};
use std::io::Write;
use std::os::unix::fs::OpenOptionsExt;
use std::path::{Path, PathBuf};
use std::sync::{Arc, Mutex};
use std::time::{SystemTime, UNIX_EPOCH};

use serde::{Deserialize, Serialize};

use kappa_store::STORE_FORMAT_VERSION;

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
    /// A path that would leave the results directory, or a symbolic link kappa did not make.
    #[error("{path}: {message}; refusing to write there")]
    Escapes {
        /// The path.
        path: PathBuf,
        /// Where it leads.
        message: String,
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
pub use kappa_store::layout::host_name;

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

pub use kappa_store::index::{IndexEntry, JobKind, JobStatus};

/// Directory of damaged files moved aside, under the results root.
pub const QUARANTINE_DIR: &str = "quarantine";

/// Opens `path` for writing (created when absent) without following a symbolic link at it.
fn open_nofollow(path: &Path, append: bool) -> std::io::Result<File> {
    let mut o = OpenOptions::new();
    o.create(true).custom_flags(libc::O_NOFOLLOW);
    if append {
        o.append(true);
    } else {
        o.write(true).truncate(false);
    }
    o.open(path)
}

/// The results directory.
#[derive(Debug, Clone)]
pub struct Store {
    root: PathBuf,
    /// `root` with every symbolic link resolved: what every written path must stay under.
    canonical: PathBuf,
    /// What was set aside or rebuilt since the last [`Store::take_notices`], one line each.
    notices: Arc<Mutex<Vec<String>>>,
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
        let canonical = fs::canonicalize(&root).map_err(io("resolving", &root))?;
        Ok(Self {
            root,
            canonical,
            notices: Arc::default(),
        })
    }

    /// The store's directory.
    pub fn root(&self) -> &Path {
        &self.root
    }

    /// Checks that `path` (under [`root`](Self::root)) really is inside the store once every
    /// link is resolved, creating its directory; refuses ([`StoreError::Escapes`]) a path
    /// whose directory resolves elsewhere (a planted link to a directory) or that is itself
    /// a symbolic link. Returns the path to write.
    pub fn contained(&self, path: &Path) -> Result<PathBuf, StoreError> {
        let escapes = |message: String| StoreError::Escapes {
            path: path.to_owned(),
            message,
        };
        let rel = path
            .strip_prefix(&self.root)
            .map_err(|_| escapes(format!("not under {}", self.root.display())))?;
        if rel.components().any(|c| !matches!(c, std::path::Component::Normal(_))) {
            return Err(escapes("a `..` or an absolute component".into()));
        }
        let (Some(dir), Some(name)) = (path.parent(), path.file_name()) else {
            return Err(escapes("no file name".into()));
        };
        fs::create_dir_all(dir).map_err(io("creating", dir))?;
        let real = fs::canonicalize(dir).map_err(io("resolving", dir))?;
        if !real.starts_with(&self.canonical) {
            return Err(escapes(format!(
                "its directory resolves to {}, outside {}",
                real.display(),
                self.canonical.display()
            )));
        }
        let full = real.join(name);
        if fs::symlink_metadata(&full).is_ok_and(|m| m.file_type().is_symlink()) {
            return Err(escapes("a symbolic link kappa did not make".into()));
        }
        Ok(full)
    }

    /// Lines saying what was set aside or rebuilt since the last call (for the runner's
    /// notices and `kappa status`).
    pub fn take_notices(&self) -> Vec<String> {
        std::mem::take(&mut *self.notices.lock().unwrap_or_else(|e| e.into_inner()))
    }

    fn notice(&self, line: String) {
        self.notices.lock().unwrap_or_else(|e| e.into_inner()).push(line);
    }

    /// Moves the damaged file `path` aside to `quarantine/` (never deleting it), with a
    /// `.why.txt` beside it saying why, and returns where it went. A file another runner has
    /// moved already is not an error (`None`).
    pub fn quarantine_file(&self, path: &Path, reason: &str) -> Result<Option<PathBuf>, StoreError> {
        let rel = path.strip_prefix(&self.root).unwrap_or(path).to_string_lossy().replace('/', "--");
        let stamp = SystemTime::now().duration_since(UNIX_EPOCH).map(|d| d.as_nanos()).unwrap_or(0);
        let dest = self.contained(&self.root.join(QUARANTINE_DIR).join(format!("{rel}.{stamp}")))?;
        match fs::rename(path, &dest) {
            Ok(()) => {}
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(None),
            Err(e) => {
                return Err(StoreError::Io {
                    op: "moving aside",
                    path: path.to_owned(),
                    source: e,
                });
            }
        }
        let why = dest.with_file_name(format!("{rel}.{stamp}.why.txt"));
        let _ = kappa_store::write_atomic(&why, format!("{}\n{reason}\n", path.display()).as_bytes());
        let shown = dest.strip_prefix(&self.canonical).unwrap_or(&dest);
        self.notice(format!(
            "{} is damaged ({reason}): moved to {}",
            path.display(),
            self.root.join(shown).display()
        ));
        Ok(Some(dest))
    }

    /// Quarantines the damaged file of job `id` ([`quarantine_file`](Self::quarantine_file))
    /// and marks the job pending in the index, so that it runs again.
    pub fn quarantine(&self, id: &str, path: &Path, reason: &str) -> Result<(), StoreError> {
        self.quarantine_file(path, reason)?;
        self.update_index(|index| {
            if let Some(e) = index.get_mut(id) {
                e.status = JobStatus::Pending;
                e.phase = "pending".into();
                e.error = Some(format!("damaged file set aside: {reason}"));
                e.updated_unix = now_unix();
            }
        })
    }

    /// The temporaries (`.<name>.tmp.<pid>`) that killed writers left in the root, `sweeps/`
    /// and the job directories: those whose process is gone (a live writer's is in use).
    pub fn leaked_temporaries(&self) -> Vec<PathBuf> {
        let mut dirs = vec![self.root.clone(), self.root.join("sweeps")];
        for kind in [JobKind::Packing, JobKind::Task] {
            if let Ok(rd) = fs::read_dir(self.root.join(kind.dir())) {
                dirs.extend(rd.flatten().filter(|e| e.file_type().is_ok_and(|t| t.is_dir())).map(|e| e.path()));
            }
        }
        let mut out = Vec::new();
        for dir in dirs {
            let Ok(rd) = fs::read_dir(&dir) else { continue };
            for e in rd.flatten() {
                let name = e.file_name().to_string_lossy().into_owned();
                let Some(pid) = temporary_pid(&name) else { continue };
                // `/proc/<pid>` exists while the writer runs.
                if pid != std::process::id() && !Path::new(&format!("/proc/{pid}")).exists() {
                    out.push(e.path());
                }
            }
        }
        out.sort();
        out
    }

    /// Removes [`leaked_temporaries`](Self::leaked_temporaries); returns how many.
    pub fn remove_leaked_temporaries(&self) -> usize {
        self.leaked_temporaries().into_iter().filter(|p| fs::remove_file(p).is_ok()).count()
    }

    /// The directory of a job.
    pub fn job_dir(&self, kind: JobKind, id: &str) -> PathBuf {
        self.root.join(kind.dir()).join(id)
    }

    /// Tries to claim a job; `None` when another process holds it.
    pub fn claim(&self, kind: JobKind, id: &str) -> Result<Option<Claim>, StoreError> {
        let dir = self.job_dir(kind, id);
        fs::create_dir_all(&dir).map_err(io("creating", &dir))?;
        let path = self.contained(&dir.join("claim.lock"))?;
        let file = open_nofollow(&path, false).map_err(io("opening", &path))?;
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
        match OpenOptions::new().write(true).custom_flags(libc::O_NOFOLLOW).open(&path) {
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
        self.root.join(kappa_store::index::INDEX_FILE)
    }

    /// Reads the index (empty when absent). A damaged index is moved aside (a notice says
    /// so) and read as empty: it only caches what the job files say, and the next
    /// registration of the sweep's jobs ([`crate::run::register_jobs`]) fills it again.
    pub fn index(&self) -> Result<BTreeMap<String, IndexEntry>, StoreError> {
        let path = self.index_path();
        match fs::read_to_string(&path) {
            Ok(text) => match serde_json::from_str(&text) {
                Ok(index) => Ok(index),
                Err(e) => {
                    self.quarantine_file(&path, &format!("not a valid index: {e}; rebuilt from the job files"))?;
                    Ok(BTreeMap::new())
                }
            },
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
        let lock_path = self.contained(&self.root.join("index.lock"))?;
        let lock = open_nofollow(&lock_path, false).map_err(io("opening", &lock_path))?;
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
        let Ok(path) = self.contained(&self.job_dir(kind, id).join("log.txt")) else {
            return;
        };
        if let Ok(mut f) = open_nofollow(&path, true) {
            let _ = writeln!(f, "{:.3} {line}", now_unix());
        }
    }
}

/// The pid of a temporary named `.<name>.tmp.<pid>` ([`kappa_store::atomic`]'s convention).
fn temporary_pid(name: &str) -> Option<u32> {
    let (head, pid) = name.rsplit_once(".tmp.")?;
    (head.starts_with('.') && head.len() > 1).then_some(())?;
    pid.parse().ok()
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
