//! HDF5 files: a small, safe layer over the `hdf5` crate (hdf5-metno, against the system
//! libhdf5) with atomic creation and a format version in every file.
//!
//! A file is written by an [`H5Writer`] under a temporary sibling name (the convention of
//! [`crate::atomic`]: `.<name>.tmp.<pid>`), closed, synced to stable storage and renamed over
//! its final name only on [`H5Writer::commit`]; a writer dropped without commit removes its
//! temporary, so no reader ever sees a half-written file. Every file carries the root
//! attribute `kappa_format` (unsigned integer): [`H5Reader::open`] refuses a file whose format
//! is newer than the one the caller supports, and [`H5Writer::create`] refuses to replace one.
//!
//! Values are stored in their native HDF5 types: `f64` as IEEE double (so NaN and infinities
//! round trip bit for bit), `u64`/`i64` as 64-bit integers, `bool` as the HDF5 enum
//! `FALSE = 0, TRUE = 1` (which h5py reads as `numpy.bool_`), strings as variable-length
//! UTF-8 (h5py reads `str`), JSON as such a string. Datasets are 1-D, contiguous,
//! uncompressed: result files are small, and any HDF5 tool reads them.
//!
//! Every file also carries the root attribute `content_sha256`: a SHA-256, in hex, over every
//! group, dataset and attribute but itself, in a canonical order (object paths sorted; each
//! value with its type and length), written by [`H5Writer::commit`] and checked by
//! [`H5Reader::verify`]. A flipped bit anywhere in a value, or a truncated file, fails the
//! check; a file from before the checksum existed has none and reads as
//! [`Integrity::Unverified`].
//!
//! All HDF5 calls go through the crate's one global lock; writing one file per task keeps
//! that from mattering. HDF5's own file locks are not used (they need libhdf5 >= 1.10.7 to
//! be turned off, which Debian's 1.10.8 is): committed files are never modified in place.

use std::fs;
use std::path::{Path, PathBuf};
use std::str::FromStr;

use hdf5::types::VarLenUnicode;
use serde::{Serialize, de::DeserializeOwned};

use crate::units::Quantity;

/// Name of the root attribute holding the format version of a file.
pub const FORMAT_ATTR: &str = "kappa_format";

/// Name of the root attribute holding the checksum of a file's content (hex SHA-256).
pub const DIGEST_ATTR: &str = "content_sha256";

/// Suffix of the string attribute that holds the unit of a numeric attribute: `omega` has
/// its unit in `omega_units` ([`crate::units`]).
pub const UNITS_SUFFIX: &str = "_units";

/// The attributes HDF5's dimension-scale API keeps on datasets: they hold file addresses and
/// fixed-length strings, so the checksum covers what they mean instead (which datasets are
/// scales, by what name, and which scale each dimension has), not their bytes.
const SCALE_ATTRS: [&str; 4] = ["CLASS", "NAME", "DIMENSION_LIST", "REFERENCE_LIST"];

/// HDF5's dimension scales (the high-level library, `H5DS`, which hdf5-metno does not wrap):
/// what netCDF-4 readers (h5netcdf, xarray) take as named dimensions.
mod scales {
    use std::ffi::{c_char, c_int, c_uint, c_void};

    use hdf5_sys::h5::{herr_t, htri_t};
    use hdf5_sys::h5i::hid_t;

    pub type Visitor = extern "C" fn(did: hid_t, dim: c_uint, dsid: hid_t, data: *mut c_void) -> herr_t;

    #[link(name = "hdf5_hl")]
    unsafe extern "C" {
        pub fn H5DSset_scale(dsid: hid_t, dimname: *const c_char) -> herr_t;
        pub fn H5DSattach_scale(did: hid_t, dsid: hid_t, idx: c_uint) -> herr_t;
        pub fn H5DSis_scale(did: hid_t) -> htri_t;
        pub fn H5DSget_scale_name(did: hid_t, name: *mut c_char, size: usize) -> isize;
        pub fn H5DSiterate_scales(did: hid_t, dim: c_uint, idx: *mut c_int, visitor: Visitor, data: *mut c_void) -> herr_t;
    }

    /// The path of every scale attached to each dimension of `did`, as text
    /// (`0:/profiles/chi;`), with `scale:NAME;` first when `did` is a scale itself.
    pub fn describe(did: hid_t, ndim: usize) -> String {
        extern "C" fn visit(_did: hid_t, _dim: c_uint, dsid: hid_t, data: *mut c_void) -> herr_t {
            // SAFETY: `data` is the `Vec<String>` passed below, alive for the iteration.
            let out = unsafe { &mut *(data as *mut Vec<String>) };
            let mut buf = vec![0u8; 1024];
            // SAFETY: the buffer holds `buf.len()` bytes; HDF5 writes a NUL-terminated name.
            let n = unsafe { hdf5_sys::h5i::H5Iget_name(dsid, buf.as_mut_ptr().cast(), buf.len()) };
            buf.truncate(n.max(0) as usize);
            out.push(String::from_utf8_lossy(&buf).into_owned());
            0
        }
        hdf5::sync::sync(|| {
            let mut text = String::new();
            // SAFETY: `did` is an open dataset of the caller; buffers are sized as passed.
            unsafe {
                if H5DSis_scale(did) > 0 {
                    let mut buf = vec![0u8; 1024];
                    let n = H5DSget_scale_name(did, buf.as_mut_ptr().cast(), buf.len());
                    buf.truncate(n.max(0) as usize);
                    text.push_str(&format!("scale:{};", String::from_utf8_lossy(&buf)));
                }
                for dim in 0..ndim {
                    let mut names: Vec<String> = Vec::new();
                    H5DSiterate_scales(did, dim as c_uint, std::ptr::null_mut(), visit, (&mut names as *mut Vec<String>).cast());
                    for name in names {
                        text.push_str(&format!("{dim}:{name};"));
                    }
                }
            }
            text
        })
    }
}

/// What the checksum of a file says.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Integrity {
    /// The content matches its `content_sha256`.
    Verified,
    /// The file has no `content_sha256` (written before files carried one): read, not proven.
    Unverified,
}

/// Errors of HDF5 files; each names the file and, where there is one, the object path.
#[derive(Debug, thiserror::Error)]
pub enum H5Error {
    /// An HDF5 call failed.
    #[error("HDF5: {op} `{object}` in {file}: {source}")]
    Hdf5 {
        /// What was being done (`creating group`, `reading attribute`, ...).
        op: &'static str,
        /// The file.
        file: PathBuf,
        /// The object path inside the file (`/profiles/radial/f`, `/fits/exact@kappa`).
        object: String,
        /// The library's error.
        source: hdf5::Error,
    },
    /// A file-system operation failed.
    #[error("{op} {file}: {source}")]
    Io {
        /// What was being done.
        op: &'static str,
        /// The file.
        file: PathBuf,
        /// The OS error.
        source: std::io::Error,
    },
    /// The content does not match the checksum written with it: the file was damaged or
    /// altered after it was committed.
    #[error("{file} is damaged: its content hashes to {computed}, not to the {stored} written with it")]
    Checksum {
        /// The file.
        file: PathBuf,
        /// `content_sha256` as stored.
        stored: String,
        /// What the content hashes to now.
        computed: String,
    },
    /// The file was written by a newer kappa; it is neither read nor overwritten.
    #[error(
        "{file} has store format {found}, newer than the {supported} this kappa knows: \
         refusing to {action} it (use a newer kappa)"
    )]
    NewerFormat {
        /// The file.
        file: PathBuf,
        /// Its `kappa_format`.
        found: u64,
        /// The newest format this caller supports.
        supported: u64,
        /// `read` or `overwrite`.
        action: &'static str,
    },
    /// The file has no `kappa_format` root attribute: not a kappa file.
    #[error("{file} is not a kappa file (no `kappa_format` root attribute)")]
    NotKappa {
        /// The file.
        file: PathBuf,
    },
    /// A JSON attribute could not be encoded or decoded.
    #[error("JSON in `{object}` of {file}: {source}")]
    Json {
        /// The file.
        file: PathBuf,
        /// The attribute's path (`/group@name`).
        object: String,
        /// The parser's error.
        source: serde_json::Error,
    },
    /// A value does not fit the layout (a string with a NUL byte, a missing object, a
    /// dataset that is not 1-D, a value out of range).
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

/// The temporary sibling `.<name>.tmp.<pid>` of `path`, as [`crate::atomic`] names it (the
/// pid keeps two processes writing the same file apart).
fn temporary_for(path: &Path) -> PathBuf {
    let name = path.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
    path.with_file_name(format!(".{name}.tmp.{}", std::process::id()))
}

/// Opens `path` read-only without HDF5's file lock (see [`H5Writer::create`]).
fn open_unlocked(path: &Path) -> hdf5::Result<hdf5::File> {
    hdf5::File::with_options().with_fapl(|fapl| fapl.file_locking(false)).open(path)
}

/// Reads the `kappa_format` of an existing file.
fn format_of(file: &hdf5::File, path: &Path) -> Result<u64, H5Error> {
    if !file.attr_names().map(|n| n.iter().any(|a| a == FORMAT_ATTR)).unwrap_or(false) {
        return Err(H5Error::NotKappa { file: path.to_owned() });
    }
    let attr = file.attr(FORMAT_ATTR).map_err(|source| H5Error::Hdf5 {
        op: "opening attribute",
        file: path.to_owned(),
        object: format!("/@{FORMAT_ATTR}"),
        source,
    })?;
    attr.read_scalar::<u64>().map_err(|source| H5Error::Hdf5 {
        op: "reading attribute",
        file: path.to_owned(),
        object: format!("/@{FORMAT_ATTR}"),
        source,
    })
}

/// The root group as its own handle: a clone of the file's handle would keep the file open
/// past [`H5Writer::commit`]'s close.
fn open_root(file: &hdf5::File, path: &Path) -> Result<H5Group, H5Error> {
    let group = file.group("/").map_err(|source| H5Error::Hdf5 {
        op: "opening group",
        file: path.to_owned(),
        object: "/".into(),
        source,
    })?;
    Ok(H5Group {
        group,
        file: path.to_owned(),
        path: "/".into(),
    })
}

/// An HDF5 file being written under a temporary name; it appears at its final path only on
/// [`H5Writer::commit`]. Dropped without commit, it closes and removes its temporary.
#[derive(Debug)]
pub struct H5Writer {
    path: PathBuf,
    tmp: PathBuf,
    file: Option<hdf5::File>,
}

impl H5Writer {
    /// Starts writing `path` (its directory is created if missing) with root attribute
    /// `kappa_format = format`.
    ///
    /// Refuses ([`H5Error::NewerFormat`]) when `path` already holds a kappa file of a newer
    /// format: an older kappa never replaces a newer store's files. An existing file that is
    /// not readable as HDF5 is replaced on commit.
    pub fn create(path: impl AsRef<Path>, format: u64) -> Result<Self, H5Error> {
        let path = path.as_ref().to_owned();
        if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
            fs::create_dir_all(dir).map_err(|source| H5Error::Io {
                op: "creating directory",
                file: dir.to_owned(),
                source,
            })?;
        }
        if path.exists() {
            // Only a readable kappa file can veto; anything else is garbage to replace.
            if let Ok(old) = open_unlocked(&path)
                && let Ok(found) = format_of(&old, &path)
                && found > format
            {
                return Err(H5Error::NewerFormat {
                    file: path,
                    found,
                    supported: format,
                    action: "overwrite",
                });
            }
        }
        let tmp = temporary_for(&path);
        // HDF5 truncates through a link: whatever is at the temporary's name goes first.
        let _ = fs::remove_file(&tmp);
        // Strong close: closing the file invalidates every handle still open in it, so commit
        // really closes the file before syncing and renaming it. No HDF5 file lock: a file is
        // immutable once renamed into place, so the lock protects nothing, while a process
        // spawned during the write would inherit the locked descriptor and keep readers of
        // the committed file out until it exits (and some network filesystems refuse locks).
        let file = hdf5::File::with_options()
            .with_fapl(|fapl| fapl.fclose_degree(hdf5::file::FileCloseDegree::Strong).file_locking(false))
            .create(&tmp)
            .map_err(|source| H5Error::Hdf5 {
                op: "creating file",
                file: tmp.clone(),
                object: "/".into(),
                source,
            })?;
        let writer = Self { path, tmp, file: Some(file) };
        writer.root()?.set_u64(FORMAT_ATTR, format)?;
        Ok(writer)
    }

    /// The final path.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// The root group `/`.
    pub fn root(&self) -> Result<H5Group, H5Error> {
        let file = self.file.as_ref().expect("file open until commit");
        open_root(file, &self.path)
    }

    /// Closes the file, syncs it to stable storage and renames it into place (then syncs the
    /// directory, where the filesystem allows, so that the rename is durable too).
    pub fn commit(mut self) -> Result<(), H5Error> {
        let digest = content_digest(self.file.as_ref().expect("file open until commit"), &self.tmp)?;
        self.root()?.set_str(DIGEST_ATTR, &digest)?;
        let file = self.file.take().expect("file open until commit");
        let tmp = self.tmp.clone();
        file.flush().map_err(|source| H5Error::Hdf5 {
            op: "flushing",
            file: tmp.clone(),
            object: "/".into(),
            source,
        })?;
        file.close().map_err(|source| H5Error::Hdf5 {
            op: "closing",
            file: tmp.clone(),
            object: "/".into(),
            source,
        })?;
        let synced = fs::File::open(&tmp).and_then(|f| f.sync_all());
        if let Err(source) = synced {
            let _ = fs::remove_file(&tmp);
            return Err(H5Error::Io {
                op: "syncing",
                file: tmp,
                source,
            });
        }
        if let Err(source) = fs::rename(&tmp, &self.path) {
            let _ = fs::remove_file(&tmp);
            return Err(H5Error::Io {
                op: "renaming into place",
                file: self.path.clone(),
                source,
            });
        }
        if let Some(dir) = self.path.parent().filter(|d| !d.as_os_str().is_empty()) {
            // Not every filesystem can sync a directory; the rename has happened either way.
            if let Ok(d) = fs::File::open(dir) {
                let _ = d.sync_all();
            }
        }
        Ok(())
    }
}

impl Drop for H5Writer {
    fn drop(&mut self) {
        if let Some(file) = self.file.take() {
            let _ = file.close();
            let _ = fs::remove_file(&self.tmp);
        }
    }
}

/// A committed HDF5 file opened for reading, its format checked.
#[derive(Debug)]
pub struct H5Reader {
    path: PathBuf,
    file: hdf5::File,
    format: u64,
}

impl H5Reader {
    /// Opens `path` read-only. Refuses a file without `kappa_format` ([`H5Error::NotKappa`])
    /// or with a format newer than `supported` ([`H5Error::NewerFormat`]).
    pub fn open(path: impl AsRef<Path>, supported: u64) -> Result<Self, H5Error> {
        let path = path.as_ref().to_owned();
        if !path.exists() {
            return Err(H5Error::Io {
                op: "opening",
                file: path,
                source: std::io::Error::from(std::io::ErrorKind::NotFound),
            });
        }
        let file = open_unlocked(&path).map_err(|source| H5Error::Hdf5 {
            op: "opening file",
            file: path.clone(),
            object: "/".into(),
            source,
        })?;
        let format = format_of(&file, &path)?;
        if format > supported {
            return Err(H5Error::NewerFormat {
                file: path,
                found: format,
                supported,
                action: "read",
            });
        }
        Ok(Self { path, file, format })
    }

    /// The file's `kappa_format`.
    pub fn format(&self) -> u64 {
        self.format
    }

    /// The path.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// The root group `/`.
    pub fn root(&self) -> Result<H5Group, H5Error> {
        open_root(&self.file, &self.path)
    }

    /// Checks the content against its `content_sha256` ([`H5Error::Checksum`] when they
    /// differ; [`Integrity::Unverified`] for a file without one).
    pub fn verify(&self) -> Result<Integrity, H5Error> {
        let root = self.root()?;
        if !root.has_attr(DIGEST_ATTR) {
            return Ok(Integrity::Unverified);
        }
        let stored = root.get_str(DIGEST_ATTR)?;
        let computed = content_digest(&self.file, &self.path)?;
        if stored != computed {
            return Err(H5Error::Checksum {
                file: self.path.clone(),
                stored,
                computed,
            });
        }
        Ok(Integrity::Verified)
    }
}

/// The hex SHA-256 of a file's content: every object under `/` in sorted order, each value
/// tagged with its path, type and length, `content_sha256` itself left out.
fn content_digest(file: &hdf5::File, path: &Path) -> Result<String, H5Error> {
    use sha2::{Digest, Sha256};
    let mut h = Sha256::new();
    let group = file.group("/").map_err(|source| H5Error::Hdf5 {
        op: "opening group",
        file: path.to_owned(),
        object: "/".into(),
        source,
    })?;
    digest_group(&mut h, &group, "/", path)?;
    Ok(h.finalize().iter().map(|b| format!("{b:02x}")).collect())
}

fn digest_group(h: &mut sha2::Sha256, group: &hdf5::Group, object: &str, file: &Path) -> Result<(), H5Error> {
    let err = |op: &'static str, object: String| {
        let file = file.to_owned();
        move |source| H5Error::Hdf5 { op, file, object, source }
    };
    feed(h, b"group", object.as_bytes());
    let mut attrs = group.attr_names().map_err(err("listing attributes of", object.to_owned()))?;
    attrs.sort();
    for name in attrs.iter().filter(|n| !(object == "/" && n.as_str() == DIGEST_ATTR)) {
        let at = format!("{object}@{name}");
        let attr = group.attr(name).map_err(err("opening attribute", at.clone()))?;
        digest_container(h, &attr, &at, file)?;
    }
    let mut members = group.member_names().map_err(err("listing members of", object.to_owned()))?;
    members.sort();
    for name in &members {
        let child = if object == "/" { format!("/{name}") } else { format!("{object}/{name}") };
        match group.loc_type_by_name(name).map_err(err("inspecting", child.clone()))? {
            hdf5::LocationType::Group => {
                let g = group.group(name).map_err(err("opening group", child.clone()))?;
                digest_group(h, &g, &child, file)?;
            }
            hdf5::LocationType::Dataset => {
                let ds = group.dataset(name).map_err(err("opening dataset", child.clone()))?;
                digest_container(h, &ds, &child, file)?;
                digest_dataset_attrs(h, &ds, &child, file)?;
            }
            other => {
                return Err(H5Error::Invalid {
                    file: file.to_owned(),
                    object: child,
                    message: format!("a {other:?} has no place in a kappa file"),
                });
            }
        }
    }
    Ok(())
}

/// A dataset's attributes (`units`, `long_name`; files written before datasets had
/// attributes feed nothing here, so their checksums hold), and its dimension scales by
/// meaning ([`SCALE_ATTRS`]).
fn digest_dataset_attrs(h: &mut sha2::Sha256, ds: &hdf5::Dataset, object: &str, file: &Path) -> Result<(), H5Error> {
    let err = |op: &'static str, object: String| {
        let file = file.to_owned();
        move |source| H5Error::Hdf5 { op, file, object, source }
    };
    let mut attrs = ds.attr_names().map_err(err("listing attributes of", object.to_owned()))?;
    attrs.sort();
    let mut scaled = false;
    for name in &attrs {
        if SCALE_ATTRS.contains(&name.as_str()) {
            scaled = true;
            continue;
        }
        let at = format!("{object}@{name}");
        let attr = ds.attr(name).map_err(err("opening attribute", at.clone()))?;
        digest_container(h, &attr, &at, file)?;
    }
    if scaled {
        feed(h, b"dimension_scales", scales::describe(ds.id(), ds.ndim()).as_bytes());
    }
    Ok(())
}

/// Feeds a tag and a length-prefixed byte string (so that no two sequences of values hash
/// alike by running into each other).
fn feed(h: &mut sha2::Sha256, tag: &[u8], bytes: &[u8]) {
    use sha2::Digest;
    h.update((tag.len() as u64).to_le_bytes());
    h.update(tag);
    h.update((bytes.len() as u64).to_le_bytes());
    h.update(bytes);
}

/// One attribute or dataset: its path, then its values by type (the types kappa writes).
fn digest_container(h: &mut sha2::Sha256, c: &hdf5::Container, object: &str, file: &Path) -> Result<(), H5Error> {
    use hdf5::types::{FloatSize, IntSize, TypeDescriptor as TD};
    let err = |op: &'static str| {
        let (file, object) = (file.to_owned(), object.to_owned());
        move |source| H5Error::Hdf5 { op, file, object, source }
    };
    feed(h, b"object", object.as_bytes());
    let shape: Vec<u8> = c.shape().iter().flat_map(|d| (*d as u64).to_le_bytes()).collect();
    feed(h, b"shape", &shape);
    let td = c.dtype().and_then(|t| t.to_descriptor()).map_err(err("reading the type of"))?;
    if c.size() == 0 {
        feed(h, format!("{td}").as_bytes(), &[]);
        return Ok(());
    }
    let bytes: Vec<u8> = match td {
        TD::Float(FloatSize::U8) => c
            .read_raw::<f64>()
            .map_err(err("reading"))?
            .iter()
            .flat_map(|v| v.to_bits().to_le_bytes())
            .collect(),
        TD::Unsigned(IntSize::U8) => c.read_raw::<u64>().map_err(err("reading"))?.iter().flat_map(|v| v.to_le_bytes()).collect(),
        TD::Integer(IntSize::U8) => c.read_raw::<i64>().map_err(err("reading"))?.iter().flat_map(|v| v.to_le_bytes()).collect(),
        TD::Boolean => c.read_raw::<bool>().map_err(err("reading"))?.iter().map(|&v| u8::from(v)).collect(),
        TD::VarLenUnicode => {
            let mut out = Vec::new();
            for v in c.read_raw::<VarLenUnicode>().map_err(err("reading"))? {
                out.extend((v.len() as u64).to_le_bytes());
                out.extend(v.as_bytes());
            }
            out
        }
        other => {
            return Err(H5Error::Invalid {
                file: file.to_owned(),
                object: object.to_owned(),
                message: format!("type {other} is not one kappa writes"),
            });
        }
    };
    feed(h, format!("{td}").as_bytes(), &bytes);
    Ok(())
}

/// A group of an open file, with typed setters (while writing) and getters. Errors name the
/// file and the object path (`/group/dataset`, attributes as `/group@name`).
#[derive(Debug, Clone)]
pub struct H5Group {
    group: hdf5::Group,
    file: PathBuf,
    path: String,
}

impl H5Group {
    /// The group's path inside the file (`/`, `/profiles/radial`).
    pub fn path(&self) -> &str {
        &self.path
    }

    fn child(&self, name: &str) -> String {
        if self.path == "/" {
            format!("/{name}")
        } else {
            format!("{}/{name}", self.path)
        }
    }

    fn attr_path(&self, name: &str) -> String {
        format!("{}@{name}", self.path)
    }

    fn hdf5_err(&self, op: &'static str, object: String) -> impl FnOnce(hdf5::Error) -> H5Error + '_ {
        move |source| H5Error::Hdf5 {
            op,
            file: self.file.clone(),
            object,
            source,
        }
    }

    fn invalid(&self, object: String, message: impl Into<String>) -> H5Error {
        H5Error::Invalid {
            file: self.file.clone(),
            object,
            message: message.into(),
        }
    }

    fn check_name(&self, name: &str) -> Result<(), H5Error> {
        if name.is_empty() || name.contains('/') || name == "." {
            return Err(self.invalid(self.child(name), "object names must be non-empty and contain no `/`"));
        }
        Ok(())
    }

    /// Creates the subgroup `name` (a single path component).
    pub fn create_group(&self, name: &str) -> Result<H5Group, H5Error> {
        self.check_name(name)?;
        let path = self.child(name);
        let group = self.group.create_group(name).map_err(self.hdf5_err("creating group", path.clone()))?;
        Ok(H5Group {
            group,
            file: self.file.clone(),
            path,
        })
    }

    /// Opens the subgroup `name`.
    pub fn group(&self, name: &str) -> Result<H5Group, H5Error> {
        let path = self.child(name);
        if !self.has(name) {
            return Err(self.invalid(path, "no such group"));
        }
        let group = self.group.group(name).map_err(self.hdf5_err("opening group", path.clone()))?;
        Ok(H5Group {
            group,
            file: self.file.clone(),
            path,
        })
    }

    /// True when a member (group or dataset) `name` exists.
    pub fn has(&self, name: &str) -> bool {
        !name.is_empty() && !name.contains('/') && self.group.link_exists(name)
    }

    /// True when the attribute `name` exists.
    pub fn has_attr(&self, name: &str) -> bool {
        self.group.attr_names().map(|n| n.iter().any(|a| a == name)).unwrap_or(false)
    }

    /// Names of the attributes, in HDF5's order (by name).
    pub fn attr_names(&self) -> Result<Vec<String>, H5Error> {
        let mut names = self.group.attr_names().map_err(self.hdf5_err("listing attributes of", self.path.clone()))?;
        names.sort();
        Ok(names)
    }

    /// Names of the members (groups and datasets), in HDF5's order (by name).
    pub fn member_names(&self) -> Result<Vec<String>, H5Error> {
        self.group.member_names().map_err(self.hdf5_err("listing members of", self.path.clone()))
    }

    fn set_scalar<T: hdf5::H5Type>(&self, name: &str, value: &T) -> Result<(), H5Error> {
        let object = self.attr_path(name);
        let attr = self
            .group
            .new_attr::<T>()
            .shape(())
            .create(name)
            .map_err(self.hdf5_err("creating attribute", object.clone()))?;
        attr.write_scalar(value).map_err(self.hdf5_err("writing attribute", object))
    }

    fn get_scalar<T: hdf5::H5Type>(&self, name: &str) -> Result<T, H5Error> {
        let object = self.attr_path(name);
        if !self.has_attr(name) {
            return Err(self.invalid(object, "no such attribute"));
        }
        let attr = self.group.attr(name).map_err(self.hdf5_err("opening attribute", object.clone()))?;
        attr.read_scalar::<T>().map_err(self.hdf5_err("reading attribute", object))
    }

    /// Writes the scalar `f64` attribute `name` (NaN and infinities kept bit for bit).
    pub fn set_f64(&self, name: &str, value: f64) -> Result<(), H5Error> {
        self.set_scalar(name, &value)
    }

    /// Writes the scalar `u64` attribute `name`.
    pub fn set_u64(&self, name: &str, value: u64) -> Result<(), H5Error> {
        self.set_scalar(name, &value)
    }

    /// Writes the scalar `i64` attribute `name`.
    pub fn set_i64(&self, name: &str, value: i64) -> Result<(), H5Error> {
        self.set_scalar(name, &value)
    }

    /// Writes the scalar boolean attribute `name` (HDF5 enum `FALSE`/`TRUE`).
    pub fn set_bool(&self, name: &str, value: bool) -> Result<(), H5Error> {
        self.set_scalar(name, &value)
    }

    /// Writes the variable-length UTF-8 string attribute `name`; `value` must not contain NUL.
    pub fn set_str(&self, name: &str, value: &str) -> Result<(), H5Error> {
        let v = VarLenUnicode::from_str(value).map_err(|e| self.invalid(self.attr_path(name), format!("not storable as an HDF5 string: {e}")))?;
        self.set_scalar(name, &v)
    }

    /// Writes `value` as JSON into the string attribute `name`.
    ///
    /// JSON has no NaN or infinity (serde_json writes `null`): keep non-finite numbers in
    /// typed attributes, not here.
    pub fn set_json<T: Serialize + ?Sized>(&self, name: &str, value: &T) -> Result<(), H5Error> {
        let text = serde_json::to_string(value).map_err(|source| H5Error::Json {
            file: self.file.clone(),
            object: self.attr_path(name),
            source,
        })?;
        self.set_str(name, &text)
    }

    /// Writes the `f64` attribute `name` and its unit as the string attribute `name_units`.
    pub fn set_f64_in(&self, name: &str, value: f64, q: &Quantity) -> Result<(), H5Error> {
        self.set_f64(name, value)?;
        self.set_str(&format!("{name}{UNITS_SUFFIX}"), q.units)
    }

    /// Writes the `u64` attribute `name` and its unit as the string attribute `name_units`.
    pub fn set_u64_in(&self, name: &str, value: u64, q: &Quantity) -> Result<(), H5Error> {
        self.set_u64(name, value)?;
        self.set_str(&format!("{name}{UNITS_SUFFIX}"), q.units)
    }

    /// Writes the list of strings `values` as a 1-D string attribute `name` (h5py reads an
    /// array of `str`; an empty list is an attribute of length 0).
    pub fn set_strs<S: AsRef<str>>(&self, name: &str, values: &[S]) -> Result<(), H5Error> {
        let object = self.attr_path(name);
        let v = values
            .iter()
            .map(|s| VarLenUnicode::from_str(s.as_ref()).map_err(|e| self.invalid(object.clone(), format!("not storable as an HDF5 string: {e}"))))
            .collect::<Result<Vec<_>, _>>()?;
        let attr = self
            .group
            .new_attr::<VarLenUnicode>()
            .shape([v.len()])
            .create(name)
            .map_err(self.hdf5_err("creating attribute", object.clone()))?;
        if !v.is_empty() {
            attr.write_raw(&v).map_err(self.hdf5_err("writing attribute", object))?;
        }
        Ok(())
    }

    /// True when the attribute `name` is a scalar (not an array).
    pub fn attr_is_scalar(&self, name: &str) -> Result<bool, H5Error> {
        let object = self.attr_path(name);
        let attr = self.group.attr(name).map_err(self.hdf5_err("opening attribute", object))?;
        Ok(attr.ndim() == 0)
    }

    /// True when the attribute `name` holds numbers (floating-point or integer; booleans
    /// and strings are not).
    pub fn attr_is_number(&self, name: &str) -> Result<bool, H5Error> {
        use hdf5::types::TypeDescriptor as TD;
        let object = self.attr_path(name);
        let attr = self.group.attr(name).map_err(self.hdf5_err("opening attribute", object.clone()))?;
        let td = attr
            .dtype()
            .and_then(|t| t.to_descriptor())
            .map_err(self.hdf5_err("reading the type of", object))?;
        Ok(matches!(td, TD::Float(_) | TD::Integer(_) | TD::Unsigned(_)))
    }

    /// Reads the list of strings `name`: a 1-D string attribute ([`H5Group::set_strs`]), or,
    /// as files written before lists were arrays hold it, a string attribute with a JSON list.
    pub fn get_strs(&self, name: &str) -> Result<Vec<String>, H5Error> {
        let object = self.attr_path(name);
        if !self.has_attr(name) {
            return Err(self.invalid(object, "no such attribute"));
        }
        let attr = self.group.attr(name).map_err(self.hdf5_err("opening attribute", object.clone()))?;
        if attr.ndim() == 0 {
            return self.get_json(name);
        }
        if attr.size() == 0 {
            return Ok(Vec::new());
        }
        let v = attr.read_raw::<VarLenUnicode>().map_err(self.hdf5_err("reading attribute", object))?;
        Ok(v.iter().map(|s| s.as_str().to_owned()).collect())
    }

    /// Reads the scalar `f64` attribute `name`.
    pub fn get_f64(&self, name: &str) -> Result<f64, H5Error> {
        self.get_scalar(name)
    }

    /// Reads the scalar `u64` attribute `name`.
    pub fn get_u64(&self, name: &str) -> Result<u64, H5Error> {
        self.get_scalar(name)
    }

    /// Reads the scalar `i64` attribute `name`.
    pub fn get_i64(&self, name: &str) -> Result<i64, H5Error> {
        self.get_scalar(name)
    }

    /// Reads the scalar boolean attribute `name`.
    pub fn get_bool(&self, name: &str) -> Result<bool, H5Error> {
        self.get_scalar(name)
    }

    /// Reads the `u64` attribute `name` as a `u32`, refusing values that do not fit.
    pub fn get_u32(&self, name: &str) -> Result<u32, H5Error> {
        let v = self.get_u64(name)?;
        u32::try_from(v).map_err(|_| self.invalid(self.attr_path(name), format!("{v} does not fit in 32 bits")))
    }

    /// Reads the `u64` attribute `name` as a `usize`.
    pub fn get_usize(&self, name: &str) -> Result<usize, H5Error> {
        let v = self.get_u64(name)?;
        usize::try_from(v).map_err(|_| self.invalid(self.attr_path(name), format!("{v} does not fit in usize")))
    }

    /// Reads the string attribute `name`.
    pub fn get_str(&self, name: &str) -> Result<String, H5Error> {
        Ok(self.get_scalar::<VarLenUnicode>(name)?.as_str().to_owned())
    }

    /// Reads the JSON string attribute `name` into a `T`.
    pub fn get_json<T: DeserializeOwned>(&self, name: &str) -> Result<T, H5Error> {
        let text = self.get_str(name)?;
        serde_json::from_str(&text).map_err(|source| H5Error::Json {
            file: self.file.clone(),
            object: self.attr_path(name),
            source,
        })
    }

    fn write_dataset<T: hdf5::H5Type>(&self, name: &str, values: &[T]) -> Result<(), H5Error> {
        self.check_name(name)?;
        let object = self.child(name);
        let ds = self
            .group
            .new_dataset::<T>()
            .shape([values.len()])
            .create(name)
            .map_err(self.hdf5_err("creating dataset", object.clone()))?;
        if !values.is_empty() {
            ds.write_raw(values).map_err(self.hdf5_err("writing dataset", object))?;
        }
        Ok(())
    }

    fn read_dataset<T: hdf5::H5Type>(&self, name: &str) -> Result<Vec<T>, H5Error> {
        let object = self.child(name);
        if !self.has(name) {
            return Err(self.invalid(object, "no such dataset"));
        }
        let ds = self.group.dataset(name).map_err(self.hdf5_err("opening dataset", object.clone()))?;
        if ds.ndim() != 1 {
            return Err(self.invalid(object, format!("expected a 1-D dataset, found {} dimensions", ds.ndim())));
        }
        if ds.size() == 0 {
            return Ok(Vec::new());
        }
        ds.read_raw::<T>().map_err(self.hdf5_err("reading dataset", object))
    }

    /// Gives the dataset `name` the string attributes `units` and `long_name` of `q`.
    fn label(&self, name: &str, q: &Quantity) -> Result<(), H5Error> {
        let object = self.child(name);
        let ds = self.group.dataset(name).map_err(self.hdf5_err("opening dataset", object.clone()))?;
        for (attr, text) in [("units", q.units), ("long_name", q.long_name)] {
            let at = format!("{object}@{attr}");
            let v = VarLenUnicode::from_str(text).map_err(|e| self.invalid(at.clone(), format!("not storable as an HDF5 string: {e}")))?;
            let a = ds
                .new_attr::<VarLenUnicode>()
                .shape(())
                .create(attr)
                .map_err(self.hdf5_err("creating attribute", at.clone()))?;
            a.write_scalar(&v).map_err(self.hdf5_err("writing attribute", at))?;
        }
        Ok(())
    }

    /// Writes the 1-D `f64` dataset `name` with the `units` and `long_name` of `q`.
    pub fn write_f64s_in(&self, name: &str, values: &[f64], q: &Quantity) -> Result<(), H5Error> {
        self.write_dataset(name, values)?;
        self.label(name, q)
    }

    /// Writes the 1-D `u64` dataset `name` with the `units` and `long_name` of `q`.
    pub fn write_u64s_in(&self, name: &str, values: &[u64], q: &Quantity) -> Result<(), H5Error> {
        self.write_dataset(name, values)?;
        self.label(name, q)
    }

    /// Writes the 1-D boolean dataset `name` with the `long_name` of `q` and `units` `1`.
    pub fn write_bools_in(&self, name: &str, values: &[bool], q: &Quantity) -> Result<(), H5Error> {
        self.write_dataset(name, values)?;
        self.label(name, q)
    }

    /// Makes the 1-D dataset `name` a dimension scale named `name` (`CLASS =
    /// "DIMENSION_SCALE"`, `NAME`): a netCDF-4 reader takes it as the dimension `name` and its
    /// coordinate.
    pub fn make_scale(&self, name: &str) -> Result<(), H5Error> {
        let object = self.child(name);
        let ds = self.group.dataset(name).map_err(self.hdf5_err("opening dataset", object.clone()))?;
        let cname = std::ffi::CString::new(name).map_err(|_| self.invalid(object.clone(), "a NUL in the name"))?;
        // SAFETY: `ds` is an open dataset; the name is NUL-terminated.
        let status = hdf5::sync::sync(|| unsafe { scales::H5DSset_scale(ds.id(), cname.as_ptr()) });
        if status < 0 {
            return Err(self.invalid(object, "H5DSset_scale failed"));
        }
        Ok(())
    }

    /// Attaches the dimension scale `scale` of group `owner` (made by [`H5Group::make_scale`])
    /// to the only dimension of the 1-D dataset `name` of this group.
    pub fn attach_scale(&self, name: &str, owner: &H5Group, scale: &str) -> Result<(), H5Error> {
        let object = self.child(name);
        let ds = self.group.dataset(name).map_err(self.hdf5_err("opening dataset", object.clone()))?;
        let sc = owner.group.dataset(scale).map_err(owner.hdf5_err("opening dataset", owner.child(scale)))?;
        // SAFETY: both are open datasets of one file.
        let status = hdf5::sync::sync(|| unsafe { scales::H5DSattach_scale(ds.id(), sc.id(), 0) });
        if status < 0 {
            return Err(self.invalid(object, format!("H5DSattach_scale of {} failed", owner.child(scale))));
        }
        Ok(())
    }

    /// Attaches the scale `scale` of this group to every other 1-D dataset of this group
    /// and of `also` (subgroups whose rows are the scale's).
    pub fn attach_scale_to_all(&self, scale: &str, also: &[&H5Group]) -> Result<(), H5Error> {
        for g in std::iter::once(self).chain(also.iter().copied()) {
            for name in g.member_names()? {
                if (g.path != self.path || name != scale) && g.is_dataset(&name) && g.group.dataset(&name).is_ok_and(|d| d.ndim() == 1) {
                    g.attach_scale(&name, self, scale)?;
                }
            }
        }
        Ok(())
    }

    /// The string attribute `attr` of the dataset `name` (`units`, `long_name`).
    pub fn dataset_attr_str(&self, name: &str, attr: &str) -> Result<String, H5Error> {
        let object = format!("{}@{attr}", self.child(name));
        let ds = self.group.dataset(name).map_err(self.hdf5_err("opening dataset", object.clone()))?;
        let a = ds.attr(attr).map_err(self.hdf5_err("opening attribute", object.clone()))?;
        Ok(a.read_scalar::<VarLenUnicode>()
            .map_err(self.hdf5_err("reading attribute", object))?
            .as_str()
            .to_owned())
    }

    /// The attribute names of the dataset `name`, sorted.
    pub fn dataset_attr_names(&self, name: &str) -> Result<Vec<String>, H5Error> {
        let object = self.child(name);
        let ds = self.group.dataset(name).map_err(self.hdf5_err("opening dataset", object.clone()))?;
        let mut names = ds.attr_names().map_err(self.hdf5_err("listing attributes of", object))?;
        names.sort();
        Ok(names)
    }

    /// The names of the datasets of this group (the members that are not groups).
    pub fn dataset_names(&self) -> Result<Vec<String>, H5Error> {
        Ok(self.member_names()?.into_iter().filter(|n| self.is_dataset(n)).collect())
    }

    fn is_dataset(&self, name: &str) -> bool {
        matches!(self.group.loc_type_by_name(name), Ok(hdf5::LocationType::Dataset))
    }

    /// Writes the 1-D `f64` dataset `name` (may be empty).
    pub fn write_f64s(&self, name: &str, values: &[f64]) -> Result<(), H5Error> {
        self.write_dataset(name, values)
    }

    /// Writes the 1-D `u64` dataset `name`.
    pub fn write_u64s(&self, name: &str, values: &[u64]) -> Result<(), H5Error> {
        self.write_dataset(name, values)
    }

    /// Writes the 1-D `i64` dataset `name`.
    pub fn write_i64s(&self, name: &str, values: &[i64]) -> Result<(), H5Error> {
        self.write_dataset(name, values)
    }

    /// Writes the 1-D boolean dataset `name` (HDF5 enum `FALSE`/`TRUE`; h5py reads `bool`).
    pub fn write_bools(&self, name: &str, values: &[bool]) -> Result<(), H5Error> {
        self.write_dataset(name, values)
    }

    /// Reads the 1-D `f64` dataset `name`.
    pub fn read_f64s(&self, name: &str) -> Result<Vec<f64>, H5Error> {
        self.read_dataset(name)
    }

    /// Reads the 1-D `u64` dataset `name`.
    pub fn read_u64s(&self, name: &str) -> Result<Vec<u64>, H5Error> {
        self.read_dataset(name)
    }

    /// Reads the 1-D `i64` dataset `name`.
    pub fn read_i64s(&self, name: &str) -> Result<Vec<i64>, H5Error> {
        self.read_dataset(name)
    }

    /// Reads the 1-D boolean dataset `name`.
    pub fn read_bools(&self, name: &str) -> Result<Vec<bool>, H5Error> {
        self.read_dataset(name)
    }
}
