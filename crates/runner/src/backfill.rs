//! Adding the affine (and the annulus') moduli to packings stored before they were measured.
//!
//! A packing's periodic box is a function of its stored parameters and seed, so the
//! measurement is repeated exactly: the relaxed moduli are measured again and must agree with
//! the stored ones (which proves the box is the same), and the affine moduli of that relaxed
//! state are added. The packing file is rewritten atomically with everything else unchanged;
//! a packing that has them already is left alone, so the command can be run any number of
//! times.

use std::path::{Path, PathBuf};

use kappa_store::LayoutError;
use kappa_store::paths::PACKINGS_DIR;
use kappa_sweep::resolve;
use kappa_sweep::schema::{Packing, SoundSpeed, System, Units};

/// Largest relative difference between the stored and the re-measured relaxed `c_d` accepted
/// as the same measurement (round-off of a FIRE minimization that takes another path).
pub const SAME_MEASUREMENT: f64 = 1e-6;

/// What [`add_affine`] did to one packing file.
#[derive(Debug, Clone, PartialEq)]
pub enum Added {
    /// The affine moduli were measured and stored; `c_d` is the affine one and `relaxed_drift`
    /// the relative difference of the re-measured relaxed `c_d` from the stored one.
    Stored {
        /// Affine `c_d` \[length/time\].
        c_d: f64,
        /// Stored relaxed `c_d` \[length/time\].
        relaxed: f64,
        /// `|c_d(re-measured) / c_d(stored) - 1|` of the relaxed box, when it was measured again.
        relaxed_drift: Option<f64>,
    },
    /// The file had them already.
    Present,
    /// Its `c_d` was given, not measured: there is no box.
    Overridden,
}

/// Failures of the backfill, each naming its file.
#[derive(Debug, thiserror::Error)]
pub enum BackfillError {
    /// The packing file could not be read or written.
    #[error(transparent)]
    Layout(#[from] LayoutError),
    /// Its stored parameters are not the `[system, packing, units]` triple a packing keeps.
    #[error("{file}: attribute params_json: {message}")]
    Params {
        /// The packing file.
        file: PathBuf,
        /// What is wrong.
        message: String,
    },
    /// The box could not be measured again.
    #[error("{file}: the moduli box: {source}")]
    Moduli {
        /// The packing file.
        file: PathBuf,
        /// The measurement's error.
        source: kappa_moduli::ModuliError,
    },
    /// The re-measured relaxed `c_d` is not the stored one: the box is not the same.
    #[error(
        "{file}: re-measured relaxed c_d {measured} differs from the stored {stored} by {drift:.2e} (more than {SAME_MEASUREMENT:e}): the box is not the one measured then, so its affine moduli would not belong to this packing"
    )]
    NotReproduced {
        /// The packing file.
        file: PathBuf,
        /// Stored `c_d`.
        stored: f64,
        /// Re-measured `c_d`.
        measured: f64,
        /// Relative difference.
        drift: f64,
    },
}

/// Every `packing.h5` under `results_dir/packings`, in id order.
pub fn packing_files(results_dir: &Path) -> std::io::Result<Vec<PathBuf>> {
    let mut files: Vec<PathBuf> = std::fs::read_dir(results_dir.join(PACKINGS_DIR))?
        .filter_map(|e| e.ok())
        .map(|e| e.path().join("packing.h5"))
        .filter(|p| p.is_file())
        .collect();
    files.sort();
    Ok(files)
}

/// The `[system, packing, units]` a packing file keeps as `params_json`.
fn stored_params(path: &Path, params_json: &str) -> Result<(System, Packing, Units), BackfillError> {
    serde_json::from_str(params_json).map_err(|e| BackfillError::Params {
        file: path.to_owned(),
        message: format!("not the [system, packing, units] of a packing ({e})"),
    })
}

/// Adds the affine moduli to the packing file `path` if it lacks them.
pub fn add_affine(path: &Path) -> Result<Added, BackfillError> {
    let (mut packing, provenance, params_json) = kappa_store::read_packing(path)?;
    if packing.units.affine.is_some() {
        return Ok(Added::Present);
    }
    if packing.units.source != "measured" {
        return Ok(Added::Overridden);
    }
    let (system, _packing, units) = stored_params(path, &params_json)?;
    if units.c_d != SoundSpeed::Relaxed {
        return Err(BackfillError::Params {
            file: path.to_owned(),
            message: format!("units.c_d is {:?}, but the moduli are stored as measured", units.c_d),
        });
    }
    let again = resolve::units_of(&system, &units, packing.seed).map_err(|source| BackfillError::Moduli { file: path.to_owned(), source })?;
    let stored = packing.units.c_d;
    let drift = (again.c_d / stored - 1.0).abs();
    // (`!(x <= tol)` on purpose: a NaN drift fails it too.)
    #[allow(clippy::neg_cmp_op_on_partial_ord)]
    if !(drift <= SAME_MEASUREMENT) {
        return Err(BackfillError::NotReproduced {
            file: path.to_owned(),
            stored,
            measured: again.c_d,
            drift,
        });
    }
    let affine = again.affine.expect("a measured box has affine moduli");
    packing.units.affine = Some(affine);
    packing.units.affine_added = Some(format!(
        "added by `kappa moduli --add-affine` (kappa {}{}) at unix time {:.0}; the relaxed c_d re-measured on the regenerated box differs from the stored one by {drift:.2e} (relative)",
        env!("CARGO_PKG_VERSION"),
        crate::context::git_commit().map(|c| format!(", commit {c}")).unwrap_or_default(),
        std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .map_or(0.0, |d| d.as_secs_f64()),
    ));
    kappa_store::write_packing(path, &packing, &provenance, &params_json)?;
    Ok(Added::Stored {
        c_d: affine.c_d,
        relaxed: stored,
        relaxed_drift: Some(drift),
    })
}

/// Adds the annulus' static moduli after the inflation `inflate` \[length\] to the packing
/// file `path` if it lacks them (measured on its stored state with its stored force field,
/// as `[units] annulus` would have in the packing stage).
pub fn add_annulus(path: &Path, inflate: f64) -> Result<Added, BackfillError> {
    let (mut packing, provenance, params_json) = kappa_store::read_packing(path)?;
    if packing.units.annulus.is_some() {
        return Ok(Added::Present);
    }
    let (system, packing_params, units) = stored_params(path, &params_json)?;
    let task = kappa_sweep::expand::PackingTask {
        id: packing.id.clone(),
        moduli_id: String::new(),
        seed: packing.seed,
        system,
        packing: packing_params,
        units: Units {
            annulus: true,
            annulus_inflate: inflate,
            ..units
        },
    };
    let a = resolve::annulus_units(&task, &packing.state, packing.dt_max).map_err(|source| BackfillError::Moduli { file: path.to_owned(), source })?;
    packing.units.annulus = Some(a);
    kappa_store::write_packing(path, &packing, &provenance, &params_json)?;
    Ok(Added::Stored {
        c_d: a.c_d,
        relaxed: packing.units.c_d,
        relaxed_drift: None,
    })
}
