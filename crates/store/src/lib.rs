//! kappa's files on disk: atomic writes, and trajectories in MCAP.
//!
//! Nothing a reader can open is ever half written: every file goes to a temporary sibling,
//! is flushed to stable storage, and is renamed over its final name ([`atomic`]).
//! Trajectories ([`trajectory`]) are MCAP files with zstd chunks, one per segment of a run
//! (a segment ends at each checkpoint, so a resumed run continues with a new segment and no
//! frame is written twice).

pub mod atomic;
pub mod h5;
pub mod trajectory;

pub use atomic::{AtomicFile, write_atomic};
pub use trajectory::{Colouring, DiskFrame, Scalars, TrajectoryWriter};

/// Errors of the store.
#[derive(Debug, thiserror::Error)]
pub enum StoreError {
    /// An I/O operation on `path` failed.
    #[error("{op} {path}: {source}")]
    Io {
        /// What was being done.
        op: &'static str,
        /// The file.
        path: std::path::PathBuf,
        /// The OS error.
        source: std::io::Error,
    },
    /// The MCAP writer failed.
    #[error("writing MCAP {path}: {source}")]
    Mcap {
        /// The file.
        path: std::path::PathBuf,
        /// The writer's error.
        source: mcap::McapError,
    },
    /// A frame does not match the trajectory it is written to.
    #[error("trajectory {path}: {message}")]
    Frame {
        /// The file.
        path: std::path::PathBuf,
        /// What is wrong.
        message: String,
    },
}
