//! What every HDF5 file of the result store shares: the `kind` and format attributes, the
//! provenance, the error type, and the helpers the result, packing and summary files are
//! read and written with.
//!
//! Every file is written atomically ([`crate::h5::H5Writer`]: a temporary sibling,
//! renamed into place when complete), so a file that exists is whole. Every file has the
//! root attributes `kappa_format` (u64, [`STORE_FORMAT_VERSION`]) and `kind` (string:
//! `task_result`, `packing`, `summary`); a file of a newer format is never read or replaced.
//! Every file also has `content_sha256` ([`crate::h5`]), checked before anything is
//! read from it; identity (a result's `task_id`, a packing's `packing_id`) is checked against
//! the directory it sits in by the runner.
//!
//! Units: lengths in the simulation's length unit (disk radii are O(1)), times in its time
//! unit, forces in its force unit (the `[system]` of the sweep file); profiles and boundary
//! values in units of the outer radius `r_out`; `omega` is dimensionless
//! (`omega = Omega t_c`), `Omega` in [1/time]; times of day in seconds since the Unix epoch.
//! Integers are u64, booleans the HDF5 enum `FALSE`/`TRUE` (h5py: `numpy.bool_`), strings
//! variable-length UTF-8 (h5py: `str`); "JSON" marks a string attribute holding JSON.
//! Non-finite numbers are stored as IEEE NaN/inf in numeric objects; JSON attributes that
//! repeat a number for convenience write a non-finite one as `null`.

use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use crate::STORE_FORMAT_VERSION;
use crate::h5::{H5Error, H5Group, H5Reader, H5Writer};
use crate::units;

/// Errors reading or writing the store's files.
#[derive(Debug, thiserror::Error)]
pub enum LayoutError {
    /// The HDF5 layer failed (names file and object).
    #[error(transparent)]
    H5(#[from] H5Error),
    /// The file is a kappa file of another kind.
    #[error("{file} is a `{found}` file, not a `{expected}` file")]
    WrongKind {
        /// The file.
        file: PathBuf,
        /// The kind asked for.
        expected: &'static str,
        /// The kind found.
        found: String,
    },
    /// The file does not follow the layout (lengths that differ, an unknown enum name).
    #[error("`{object}` in {file}: {message}")]
    Invalid {
        /// The file.
        file: PathBuf,
        /// The object path.
        object: String,
        /// What is wrong.
        message: String,
    },
}

/// Where a file came from. Root attributes of every file, under the same names.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Provenance {
    /// `kappa_version`: the kappa that wrote the file (`CARGO_PKG_VERSION`).
    pub kappa_version: String,
    /// `git_commit`: the source commit, when known (attribute absent otherwise).
    pub git_commit: Option<String>,
    /// `host`: the machine's host name.
    pub host: String,
    /// `sweep_file`: path of the sweep file, as given on the command line.
    pub sweep_file: String,
    /// `sweep_text`: the sweep file's full text.
    pub sweep_text: String,
    /// `started_unix`: when the work started [s since the Unix epoch].
    pub started_unix: f64,
    /// `finished_unix`: when it finished [s since the Unix epoch].
    pub finished_unix: f64,
    /// `wall_seconds`: wall-clock time the runner spent on it \[s\].
    pub wall_seconds: f64,
}

/// The source commit this kappa was built from (`build.rs`; `None` outside a git checkout).
pub fn build_commit() -> Option<String> {
    option_env!("KAPPA_GIT_COMMIT").filter(|c| !c.is_empty()).map(str::to_owned)
}

/// This machine's host name (for claims and provenance).
pub fn host_name() -> String {
    std::fs::read_to_string("/proc/sys/kernel/hostname")
        .ok()
        .map(|s| s.trim().to_owned())
        .filter(|s| !s.is_empty())
        .or_else(|| std::env::var("HOSTNAME").ok())
        .unwrap_or_else(|| "unknown".into())
}

/// A figure that may be absent, stored as NaN when it is (`f64` or `Option<f64>` fields).
pub(crate) trait OptionalF64: Sized {
    fn to_f64(self) -> f64;
    fn from_f64(v: f64) -> Self;
}

impl OptionalF64 for f64 {
    fn to_f64(self) -> f64 {
        self
    }
    fn from_f64(v: f64) -> Self {
        v
    }
}

impl OptionalF64 for Option<f64> {
    fn to_f64(self) -> f64 {
        self.unwrap_or(f64::NAN)
    }
    fn from_f64(v: f64) -> Self {
        (!v.is_nan()).then_some(v)
    }
}

pub(crate) fn invalid(file: &Path, object: impl Into<String>, message: impl Into<String>) -> LayoutError {
    LayoutError::Invalid {
        file: file.to_owned(),
        object: object.into(),
        message: message.into(),
    }
}

pub(crate) fn create(path: &Path, kind: &'static str) -> Result<(H5Writer, H5Group), LayoutError> {
    let w = H5Writer::create(path, u64::from(STORE_FORMAT_VERSION))?;
    let root = w.root()?;
    root.set_str("kind", kind)?;
    Ok((w, root))
}

pub(crate) fn open(path: &Path, kind: &'static str) -> Result<(H5Reader, H5Group), LayoutError> {
    let r = H5Reader::open(path, u64::from(STORE_FORMAT_VERSION))?;
    // Nothing is read from a file whose content fails its checksum (files written before
    // checksums have none and are read as they are).
    r.verify()?;
    let root = r.root()?;
    let found = root.get_str("kind")?;
    if found != kind {
        return Err(LayoutError::WrongKind {
            file: path.to_owned(),
            expected: kind,
            found,
        });
    }
    Ok((r, root))
}

pub(crate) fn write_provenance(g: &H5Group, p: &Provenance) -> Result<(), H5Error> {
    g.set_str("kappa_version", &p.kappa_version)?;
    if let Some(c) = &p.git_commit {
        g.set_str("git_commit", c)?;
    }
    g.set_str("host", &p.host)?;
    g.set_str("sweep_file", &p.sweep_file)?;
    g.set_str("sweep_text", &p.sweep_text)?;
    g.set_f64_in("started_unix", p.started_unix, &units::STARTED_UNIX)?;
    g.set_f64_in("finished_unix", p.finished_unix, &units::FINISHED_UNIX)?;
    g.set_f64_in("wall_seconds", p.wall_seconds, &units::WALL_SECONDS)
}

pub(crate) fn read_provenance(g: &H5Group) -> Result<Provenance, H5Error> {
    Ok(Provenance {
        kappa_version: g.get_str("kappa_version")?,
        git_commit: if g.has_attr("git_commit") { Some(g.get_str("git_commit")?) } else { None },
        host: g.get_str("host")?,
        sweep_file: g.get_str("sweep_file")?,
        sweep_text: g.get_str("sweep_text")?,
        started_unix: g.get_f64("started_unix")?,
        finished_unix: g.get_f64("finished_unix")?,
        wall_seconds: g.get_f64("wall_seconds")?,
    })
}

/// Reads several 1-D datasets of one table and checks they have one length.
pub(crate) struct Table<'a> {
    g: &'a H5Group,
    file: &'a Path,
    len: Option<usize>,
}

impl<'a> Table<'a> {
    pub(crate) fn new(g: &'a H5Group, file: &'a Path) -> Self {
        Self { g, file, len: None }
    }

    fn check(&mut self, name: &str, n: usize) -> Result<(), LayoutError> {
        match self.len {
            Some(len) if len != n => Err(invalid(
                self.file,
                format!("{}/{name}", self.g.path()),
                format!("has {n} rows, the table's other columns {len}"),
            )),
            _ => {
                self.len = Some(n);
                Ok(())
            }
        }
    }

    pub(crate) fn f64s(&mut self, name: &str) -> Result<Vec<f64>, LayoutError> {
        let v = self.g.read_f64s(name)?;
        self.check(name, v.len())?;
        Ok(v)
    }

    pub(crate) fn u64s(&mut self, name: &str) -> Result<Vec<u64>, LayoutError> {
        let v = self.g.read_u64s(name)?;
        self.check(name, v.len())?;
        Ok(v)
    }

    pub(crate) fn u32s(&mut self, name: &str) -> Result<Vec<u32>, LayoutError> {
        let object = format!("{}/{name}", self.g.path());
        self.u64s(name)?
            .into_iter()
            .map(|v| u32::try_from(v).map_err(|_| invalid(self.file, object.clone(), format!("{v} does not fit in 32 bits"))))
            .collect()
    }

    pub(crate) fn bools(&mut self, name: &str) -> Result<Vec<bool>, LayoutError> {
        let v = self.g.read_bools(name)?;
        self.check(name, v.len())?;
        Ok(v)
    }
}
