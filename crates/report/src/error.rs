//! The report's errors: each names the file or figure it concerns.

use std::path::PathBuf;

/// Why a report could not be written.
#[derive(Debug, thiserror::Error)]
pub enum ReportError {
    /// The directory is not a kappa result store.
    #[error("{path} is not a kappa result store (no kappa-store.json): pass the directory a sweep ran into")]
    NotAStore {
        /// The directory.
        path: PathBuf,
    },
    /// The store keeps no sweep file, so its task graph is unknown.
    #[error("{path} holds no sweep file (sweeps/*.toml): was it written by `kappa sweep`?")]
    NoSweep {
        /// The store's `sweeps` directory.
        path: PathBuf,
    },
    /// A stored sweep without its plan (kept by a kappa from before plans).
    #[error("{path} is missing: the store was written before sweep plans existed; `kappa status` or `kappa report` on it adds them")]
    NoPlan {
        /// The plan file expected.
        path: PathBuf,
    },
    /// A stored sweep file that no longer validates.
    #[error("the stored sweep file {path} does not load: {message}")]
    Sweep {
        /// The sweep file.
        path: PathBuf,
        /// The validation errors.
        message: String,
    },
    /// Reading the store's results or index.
    #[error("reading the result store {path}: {message}")]
    Store {
        /// The store.
        path: PathBuf,
        /// What went wrong.
        message: String,
    },
    /// No usable font for the figures' text.
    #[error("no font for the figures: tried {tried}; install Debian's fonts-dejavu-core (or any TrueType font) or set KAPPA_REPORT_FONT to a .ttf file")]
    NoFont {
        /// The paths tried, comma-separated.
        tried: String,
    },
    /// A font file that exists but does not parse.
    #[error("the font {path} is not a usable TrueType/OpenType font")]
    BadFont {
        /// The file.
        path: PathBuf,
    },
    /// Drawing a figure.
    #[error("drawing figure {figure}: {message}")]
    Plot {
        /// The figure's id.
        figure: String,
        /// The plotting library's message.
        message: String,
    },
    /// Evaluating a theory profile.
    #[error("theory profile for {what}: {source}")]
    Theory {
        /// Which curve.
        what: String,
        /// The analysis error.
        source: kappa_analysis::AnalysisError,
    },
    /// Writing an output file.
    #[error("writing {path}: {source}")]
    Write {
        /// The file.
        path: PathBuf,
        /// The OS error.
        source: std::io::Error,
    },
}
