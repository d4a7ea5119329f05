//! kappa's files on disk: the result store's HDF5 layout, atomic writes, and trajectories in
//! MCAP.
//!
//! Nothing a reader can open is ever half written: every file goes to a temporary sibling,
//! is flushed to stable storage, and is renamed over its final name ([`atomic`]).
//!
//! The result store ([`paths`]: where each file lives) holds one `result.h5` per protocol
//! task ([`result_file`]), one `packing.h5` per prepared packing ([`packing_file`]) and one
//! `summary.h5` ([`summary_file`]) with the per-point statistics and trends that
//! [`summary::summarize_points`] computes; [`layout`] holds what the three files share
//! (kinds, format, provenance, errors) and [`h5`] the typed HDF5 access under them. The
//! runner's [`index`] and each sweep's [`plan`] (what it asks of the store) are JSON beside
//! them; [`records`] names the protocol's records the files hold.
//! Trajectories ([`trajectory`]) are MCAP files with zstd chunks, one per segment of a run
//! (a segment ends at each checkpoint, so a resumed run continues with a new segment and no
//! frame is written twice).

pub mod atomic;
pub mod cost_file;
pub mod h5;
pub mod index;
pub mod layout;
pub mod packing_file;
pub mod paths;
pub mod plan;
pub mod result_file;
pub mod static_file;
pub mod summary;
pub mod summary_file;
pub mod trajectory;
mod trajectory_dump;
mod trajectory_frame;
pub mod units;

/// The records the store's files hold, as the protocol defines them.
pub mod records {
    pub use kappa_protocol::phase::{Failure, Flag, Outcome};
    pub use kappa_protocol::records::*;
}

pub use atomic::{AtomicFile, write_atomic};
pub use cost_file::{read_cost_of, write_cost};
pub use layout::{LayoutError, Provenance};
pub use packing_file::{PackingRecord, UnitsRecord, read_packing, write_packing};
pub use result_file::{StoredResult, read_stored_result, read_task_result, write_stored_result, write_task_result};
pub use summary::{AggregateTask, ModelStats, PointSummary, Summary, TrendSeries, summarize_points};
pub use summary_file::{read_summary, write_summary};
pub use trajectory::{Colouring, DiskFrame, Motion, Scalars, TrajectoryFormat, TrajectoryWriter};
pub use units::Quantity;

/// Version of the result-store format: the `kappa_format` attribute of every file and
/// `kappa-store.json`, and part of every content id, so a new format never mistakes an old
/// result for its own. Units, dimension scales and string-array lists (docs/store.md) came
/// without a new version: they are additive or read both ways, and a new version would
/// change every task id.
pub const STORE_FORMAT_VERSION: u32 = 1;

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
