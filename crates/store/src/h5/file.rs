//! Files as wholes: the writer that commits atomically with the checksum, the reader that
//! checks the format and verifies the checksum.

use std::fs;
use std::path::{Path, PathBuf};

use super::digest::{DIGEST_ATTR, content_digest};
use super::error::{H5Error, Integrity};
use super::group::{H5Group, open_root};

/// Name of the root attribute holding the format version of a file.
pub const FORMAT_ATTR: &str = "kappa_format";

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
