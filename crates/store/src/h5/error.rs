//! What HDF5 access can report: errors naming the file and object, and what a checksum says.

use std::path::PathBuf;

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
