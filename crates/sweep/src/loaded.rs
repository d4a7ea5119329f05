//! A sweep file as loaded: its path, text, parsed contents and the spans of its keys, so that
//! every later check can point at the offending key.

use std::path::PathBuf;

use crate::error::SweepError;
use crate::schema::{Axis, SweepFile};
use crate::spans::SpanMap;

/// A parsed and validated sweep file.
#[derive(Debug, Clone)]
pub struct LoadedSweep {
    /// Where it was read from.
    pub path: PathBuf,
    /// Its text, verbatim (stored with every result for provenance).
    pub text: String,
    /// Its content.
    pub file: SweepFile,
    pub(crate) spans: SpanMap,
}

impl LoadedSweep {
    /// The sweep's name: `name`, else the file stem.
    pub fn name(&self) -> String {
        self.file.name.clone().unwrap_or_else(|| {
            self.path
                .file_stem()
                .map(|s| s.to_string_lossy().into_owned())
                .unwrap_or_else(|| "sweep".into())
        })
    }

    /// The same sweep with its axes narrowed to one seed and one frequency (ids unchanged:
    /// they depend on the resolved parameters only). Errors name what the sweep offers.
    pub fn restrict(&self, seed: Option<u64>, omega: Option<f64>) -> Result<LoadedSweep, String> {
        let mut out = self.clone();
        let seeds = self.file.sweep.seeds.values();
        let omegas = self.file.sweep.omega.values();
        let seed = match (seed, seeds.as_slice()) {
            (Some(s), _) if seeds.contains(&s) => s,
            (Some(s), _) => return Err(format!("seed {s} is not in the sweep (its seeds: {seeds:?})")),
            (None, [only]) => *only,
            (None, _) => return Err(format!("the sweep has {} seeds: choose one with --seed ({seeds:?})", seeds.len())),
        };
        let omega = match (omega, omegas.as_slice()) {
            (Some(w), _) if omegas.iter().any(|o| (o - w).abs() <= 1e-12 * w.abs()) => {
                *omegas.iter().find(|o| (*o - w).abs() <= 1e-12 * w.abs()).expect("found")
            }
            (Some(w), _) => return Err(format!("omega {w} is not in the sweep (its omegas: {omegas:?})")),
            (None, [only]) => *only,
            (None, _) => return Err(format!("the sweep has {} frequencies: choose one with --omega ({omegas:?})", omegas.len())),
        };
        out.file.sweep.seeds = crate::schema::Seeds::List(vec![seed]);
        out.file.sweep.omega = Axis::List(vec![omega]);
        out.file.sweep.zip.retain(|g| !g.iter().any(|a| a == "omega" || a == "seeds"));
        Ok(out)
    }

    pub(crate) fn error(&self, path: &str, message: impl Into<String>, help: Option<String>) -> SweepError {
        let span = if self.spans.contains(path) {
            self.spans.value(path)
        } else {
            self.spans.key(path)
        };
        SweepError::at(&self.path, &self.text, span, path, message, help)
    }
}
