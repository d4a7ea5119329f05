//! The result-store layout: where a results directory keeps each file, and what every HDF5
//! group, dataset and attribute in it holds, with units.
//!
//! ```text
//! <results>/
//!   tasks/<task_id>/result.h5        one protocol task: TaskResult + provenance + parameters
//!   packings/<packing_id>/packing.h5 one prepared packing: State, PackingReport, moduli
//!   summary.h5                        per omega point: kappa, gamma0 statistics; the trends
//! ```
//!
//! Every file is written atomically ([`kappa_store::h5::H5Writer`]: a temporary sibling,
//! renamed into place when complete), so a file that exists is whole. Every file has the
//! root attributes `kappa_format` (u64, [`STORE_FORMAT_VERSION`]) and `kind` (string:
//! `task_result`, `packing`, `summary`); a file of a newer format is never read or replaced.
//! Every file also has `content_sha256` ([`kappa_store::h5`]), checked before anything is
//! read from it; identity (a result's `task_id`, a packing's `packing_id`) is checked against
//! the directory it sits in by [`crate::run::persist`].
//!
//! Units: lengths in the simulation's length unit (disk radii are O(1)), times in its time
//! unit, forces in its force unit (the `[system]` of the sweep file); profiles and boundary
//! values in units of the outer radius `r_out`; `omega` is dimensionless
//! (`omega = Omega t_c`), `Omega` in [1/time]; times of day in seconds since the Unix epoch.
//! Integers are u64, booleans the HDF5 enum `FALSE`/`TRUE` (h5py: `numpy.bool_`), strings
//! variable-length UTF-8 (h5py: `str`); "JSON" marks a string attribute holding JSON.
//! Non-finite numbers are stored as IEEE NaN/inf in numeric objects; JSON attributes that
//! repeat a number for convenience write a non-finite one as `null`.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use kappa_moduli::{AnnulusSummary, Moduli};
use kappa_protocol::phase::{Flag, Outcome};
use kappa_protocol::records::{BandSeries, FireSummary, FitRecord, PeriodRecord, ProfileRecord, StationarityRecord, TaskResult, TrainRecord};
use kappa_sim::{ContactStats, FireReport, PackingReport, State, StopReason};
use kappa_store::h5::{H5Error, H5Group, H5Reader, H5Writer};
use serde::{Deserialize, Serialize};

use crate::aggregate::{ModelStats, PointSummary, Stat, Summary, Trend, TrendSeries, summarize_points};
use crate::expand::AggregateTask;
use crate::id::STORE_FORMAT_VERSION;

/// Directory of the per-task results, under the results root.
pub const TASKS_DIR: &str = "tasks";
/// Directory of the prepared packings, under the results root.
pub const PACKINGS_DIR: &str = "packings";
/// File name of a task's result, in its task directory.
pub const RESULT_FILE: &str = "result.h5";
/// File name of a prepared packing, in its packing directory.
pub const PACKING_FILE: &str = "packing.h5";
/// File name of the summary, in the results root.
pub const SUMMARY_FILE: &str = "summary.h5";

/// `kind` root attribute of `result.h5`.
pub const KIND_TASK_RESULT: &str = "task_result";
/// `kind` root attribute of `packing.h5`.
pub const KIND_PACKING: &str = "packing";
/// `kind` root attribute of `summary.h5`.
pub const KIND_SUMMARY: &str = "summary";

/// `<root>/tasks/<id>`: the directory of protocol task `id` (its result, log, checkpoints).
pub fn task_dir(root: impl AsRef<Path>, id: &str) -> PathBuf {
    root.as_ref().join(TASKS_DIR).join(id)
}

/// `<root>/packings/<id>`: the directory of packing `id`.
pub fn packing_dir(root: impl AsRef<Path>, id: &str) -> PathBuf {
    root.as_ref().join(PACKINGS_DIR).join(id)
}

/// `<root>/tasks/<id>/result.h5`: the result of protocol task `id`.
pub fn result_path(root: impl AsRef<Path>, id: &str) -> PathBuf {
    task_dir(root, id).join(RESULT_FILE)
}

/// `<root>/packings/<id>/packing.h5`: packing `id`, its preparation report and moduli.
pub fn packing_path(root: impl AsRef<Path>, id: &str) -> PathBuf {
    packing_dir(root, id).join(PACKING_FILE)
}

/// `<root>/summary.h5`: the per-omega statistics and trends.
pub fn summary_path(root: impl AsRef<Path>) -> PathBuf {
    root.as_ref().join(SUMMARY_FILE)
}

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

/// How `c_d` of a packing was obtained, with the moduli behind it (`/moduli` of
/// `packing.h5`; in two dimensions moduli are force per length).
pub use crate::resolve::UnitsRecord;

/// A prepared packing as stored in `packing.h5`: what every task of its seed starts from.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PackingRecord {
    /// Content id of the packing (root attribute `packing_id`).
    pub id: String,
    /// Configuration seed (root attribute `seed`).
    pub seed: u64,
    /// The jammed, equilibrated packing (`/state`), bit for bit.
    pub state: State,
    /// What the preparation did (`/report`).
    pub report: PackingReport,
    /// The moduli and `c_d` (`/moduli`).
    pub units: UnitsRecord,
    /// Largest time step \[time\] (root attribute `dt_max`): `system.dt`, or the default from
    /// the contact time.
    pub dt_max: f64,
}

/// A task's stored result: `result.h5` as one value.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct StoredResult {
    /// The result.
    pub result: TaskResult,
    /// Where and when it was made.
    pub provenance: Provenance,
    /// Configuration seed of the task (root attribute `seed`).
    pub seed: u64,
    /// The resolved parameters as JSON (root attribute `params_json`), stored verbatim.
    pub params_json: String,
}

// ---------------------------------------------------------------------------------------
// Common pieces
// ---------------------------------------------------------------------------------------

/// A figure that may be absent, stored as NaN when it is (`f64` or `Option<f64>` fields).
trait OptionalF64: Sized {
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

fn invalid(file: &Path, object: impl Into<String>, message: impl Into<String>) -> LayoutError {
    LayoutError::Invalid {
        file: file.to_owned(),
        object: object.into(),
        message: message.into(),
    }
}

fn create(path: &Path, kind: &'static str) -> Result<(H5Writer, H5Group), LayoutError> {
    let w = H5Writer::create(path, u64::from(STORE_FORMAT_VERSION))?;
    let root = w.root()?;
    root.set_str("kind", kind)?;
    Ok((w, root))
}

fn open(path: &Path, kind: &'static str) -> Result<(H5Reader, H5Group), LayoutError> {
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

fn write_provenance(g: &H5Group, p: &Provenance) -> Result<(), H5Error> {
    g.set_str("kappa_version", &p.kappa_version)?;
    if let Some(c) = &p.git_commit {
        g.set_str("git_commit", c)?;
    }
    g.set_str("host", &p.host)?;
    g.set_str("sweep_file", &p.sweep_file)?;
    g.set_str("sweep_text", &p.sweep_text)?;
    g.set_f64("started_unix", p.started_unix)?;
    g.set_f64("finished_unix", p.finished_unix)?;
    g.set_f64("wall_seconds", p.wall_seconds)
}

fn read_provenance(g: &H5Group) -> Result<Provenance, H5Error> {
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
struct Table<'a> {
    g: &'a H5Group,
    file: &'a Path,
    len: Option<usize>,
}

impl<'a> Table<'a> {
    fn new(g: &'a H5Group, file: &'a Path) -> Self {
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

    fn f64s(&mut self, name: &str) -> Result<Vec<f64>, LayoutError> {
        let v = self.g.read_f64s(name)?;
        self.check(name, v.len())?;
        Ok(v)
    }

    fn u64s(&mut self, name: &str) -> Result<Vec<u64>, LayoutError> {
        let v = self.g.read_u64s(name)?;
        self.check(name, v.len())?;
        Ok(v)
    }

    fn u32s(&mut self, name: &str) -> Result<Vec<u32>, LayoutError> {
        let object = format!("{}/{name}", self.g.path());
        self.u64s(name)?
            .into_iter()
            .map(|v| u32::try_from(v).map_err(|_| invalid(self.file, object.clone(), format!("{v} does not fit in 32 bits"))))
            .collect()
    }

    fn bools(&mut self, name: &str) -> Result<Vec<bool>, LayoutError> {
        let v = self.g.read_bools(name)?;
        self.check(name, v.len())?;
        Ok(v)
    }
}

// ---------------------------------------------------------------------------------------
// tasks/<task_id>/result.h5
// ---------------------------------------------------------------------------------------

/// Writes a task's stored result to `path` (normally [`result_path`]) atomically.
///
/// Layout of `result.h5` (every object listed; `[]` gives units):
///
/// Root attributes:
/// - `kappa_format` u64, `kind` = `"task_result"`.
/// - `task_id` string: the content id; `seed` u64: the configuration seed; `params_json`
///   string (JSON): the resolved parameters, verbatim.
/// - `outcome` string: `"completed"` or `"failed"`; `outcome_json` string (JSON): the full
///   outcome, with the failure's kind, phase and message when failed.
/// - `flags_json` string (JSON): the flags raised, e.g. `[{"ContactLost": {"min_contacts": 3,
///   "reference_contacts": 20}}]` (non-finite numbers as `null`; exact values in `/flags`).
/// - `omega` f64: dimensionless frequency; `omega_phys` f64: `Omega = omega / t_c` [1/time];
///   `c_d` f64: dilatational speed [length/time]; `t_c` f64: `r_out / c_d` \[time\];
///   `r_out` f64: outer radius \[length\]; `r_in_ref` f64: inner radius of the reference,
///   `r0 + Delta` \[length\]; `dt` f64: time step \[time\]; `steps_per_period` u64;
///   `particle_steps` u64: disk-steps integrated (minimizations counted per force evaluation).
/// - Provenance: `kappa_version`, `git_commit` (absent when unknown), `host`, `sweep_file`,
///   `sweep_text` strings; `started_unix`, `finished_unix` f64 [s since the epoch];
///   `wall_seconds` f64 \[s\].
///
/// `/flags` group: attribute `count` u64; one subgroup per flag, `0`, `1`, ... in the order
/// raised, with attribute `kind` (the variant: `TrainingNotConverged`,
/// `MinimizationNotConverged`, `NotStationary`, `ContactLost`, `StrongHarmonic`,
/// `FitNotConverged`, `StrongAzimuthal`) and the variant's fields as attributes:
/// `max_displacement` \[length\], `tolerance` (in the unit of the value it bounds), `phase`,
/// `max_force` \[force\], `snapshot` u64, `max_distance` \[length\], `min_contacts` u64,
/// `reference_contacts` u64, `ratio` (dimensionless), `model`, `notes`.
///
/// `/profiles` group (absent when the task failed before measuring), bands of `chi = r /
/// r_out`: datasets `chi` (band centres), `chi_lo`, `chi_hi` (edges), `chi_mean` (mean
/// reference `chi` of the band's disks), `count` u64 (disks per band); attributes `samples`
/// u64 (samples used), `periods` f64 (drive periods covered). Subgroups `radial` (radial
/// displacement at `omega`), `radial_2w` (at `2 omega`), `azimuthal`, `azimuthal_2w`, each
/// with one row per band: datasets `c`, `f`, `g` (lock-in fit `u = c + f sin(Omega t) + g
/// cos(Omega t)`) \[r_out\], `c_err`, `f_err`, `g_err` (standard errors) \[r_out\],
/// `rms_residual` \[r_out\]; `f_err_periods`, `g_err_periods`: standard errors from the scatter
/// of per-period fits (robust to time-correlated noise; NaN with fewer than 2 periods).
///
/// `/fits/<model>` group per theory model (`exact`, `closed`), attributes: `index` u64
/// (order of the fits), `kappa` (screening parameter, NaN when the fit failed), `gamma0`
/// (dissipation prefactor), `kappa_err`, `gamma0_err` (standard errors), `eps` (exponent),
/// `delta1`, `delta2` (boundary values) \[r_out\], `chi_in` (inner boundary), `chi2_dof`,
/// `dof` u64, `converged` bool, `notes` string (JSON list of strings).
///
/// `/diagnostics` group, attributes `harmonic_ratio` (`|u_2omega| / |u_omega|`),
/// `azimuthal_ratio` (azimuthal / radial at `omega`), `reference_inner_contacts` u64 (disks
/// touching the inner wall in the reference equilibrium); subgroups:
/// - `inflate` (absent when inflation did not finish): attributes `iterations` u64,
///   `max_force` \[force\], `energy` \[energy\], `converged` bool of the final minimization.
/// - `training`, one row per block: `block` u64, `max_displacement`, `rms_displacement`
///   (from the previous equilibrium) \[length\], `fire_iterations` u64, `fire_max_force`
///   \[force\], `fire_energy` \[energy\], `fire_converged` bool.
/// - `periods`, one row per analysed drive period: `period` u64, `min_inner_contacts`,
///   `max_inner_contacts` u64, `min_inner_force`, `max_inner_force`, `mean_inner_force`
///   (total normal force on the inner wall) \[force\].
/// - `stationarity`, one row per snapshot: `snapshot` u64, `measure_step` u64 (step of the
///   measurement it was taken at), `drive_phase` \[rad\], `max_distance`, `rms_distance`
///   (from the reference after minimizing) \[length\], `fire_iterations` u64,
///   `fire_max_force` \[force\], `fire_energy` \[energy\], `fire_converged` bool.
pub fn write_stored_result(path: impl AsRef<Path>, stored: &StoredResult) -> Result<(), LayoutError> {
    write_result(path.as_ref(), &stored.result, &stored.provenance, &stored.params_json, Some(stored.seed))
}

/// Reads a `result.h5` written by [`write_stored_result`]; equal to what was written (NaN
/// for NaN). A file without `seed` (written by [`write_task_result`] from parameters
/// without one) is refused.
pub fn read_stored_result(path: impl AsRef<Path>) -> Result<StoredResult, LayoutError> {
    let path = path.as_ref();
    let (result, provenance, params_json, seed) = read_result(path)?;
    let seed = seed.ok_or_else(|| invalid(path, "/@seed", "no seed recorded"))?;
    Ok(StoredResult {
        result,
        provenance,
        seed,
        params_json,
    })
}

/// Writes one task's result to `path` atomically, in the layout of [`write_stored_result`].
/// `params_json` is stored verbatim; the root attribute `seed` is written when it has a
/// top-level unsigned `seed` (as a `ProtocolTask`'s JSON has).
pub fn write_task_result(path: impl AsRef<Path>, result: &TaskResult, provenance: &Provenance, params_json: &str) -> Result<(), LayoutError> {
    let seed = serde_json::from_str::<serde_json::Value>(params_json)
        .ok()
        .and_then(|v| v.get("seed").and_then(serde_json::Value::as_u64));
    write_result(path.as_ref(), result, provenance, params_json, seed)
}

/// Reads a `result.h5`: the result (equal to the one written, NaN for NaN), the provenance
/// and the parameters' JSON text.
pub fn read_task_result(path: impl AsRef<Path>) -> Result<(TaskResult, Provenance, String), LayoutError> {
    let (result, provenance, params_json, _) = read_result(path.as_ref())?;
    Ok((result, provenance, params_json))
}

fn write_result(path: &Path, result: &TaskResult, provenance: &Provenance, params_json: &str, seed: Option<u64>) -> Result<(), LayoutError> {
    let (w, root) = create(path, KIND_TASK_RESULT)?;
    root.set_str("task_id", &result.task_id)?;
    root.set_str("params_json", params_json)?;
    if let Some(seed) = seed {
        root.set_u64("seed", seed)?;
    }
    root.set_str("outcome", outcome_name(&result.outcome))?;
    root.set_json("outcome_json", &result.outcome)?;
    root.set_json("flags_json", &result.flags)?;
    root.set_f64("omega", result.omega)?;
    root.set_f64("omega_phys", result.omega_phys)?;
    root.set_f64("c_d", result.c_d)?;
    root.set_f64("t_c", result.t_c)?;
    root.set_f64("r_out", result.r_out)?;
    root.set_f64("r_in_ref", result.r_in_ref)?;
    root.set_f64("dt", result.dt)?;
    root.set_u64("steps_per_period", result.steps_per_period)?;
    root.set_u64("particle_steps", result.particle_steps)?;
    write_provenance(&root, provenance)?;

    let flags = root.create_group("flags")?;
    flags.set_u64("count", result.flags.len() as u64)?;
    for (i, flag) in result.flags.iter().enumerate() {
        write_flag(&flags.create_group(&i.to_string())?, flag)?;
    }

    if let Some(p) = &result.profiles {
        write_profiles(&root.create_group("profiles")?, p)?;
    }

    let fits = root.create_group("fits")?;
    for (i, fit) in result.fits.iter().enumerate() {
        let g = fits.create_group(&fit.model)?;
        g.set_u64("index", i as u64)?;
        write_fit(&g, fit)?;
    }

    let diag = root.create_group("diagnostics")?;
    diag.set_f64("harmonic_ratio", result.harmonic_ratio)?;
    diag.set_f64("azimuthal_ratio", result.azimuthal_ratio)?;
    diag.set_u64("reference_inner_contacts", u64::from(result.reference_inner_contacts))?;
    if let Some(f) = &result.inflate {
        let g = diag.create_group("inflate")?;
        g.set_u64("iterations", f.iterations)?;
        g.set_f64("max_force", f.max_force)?;
        g.set_f64("energy", f.energy)?;
        g.set_bool("converged", f.converged)?;
    }
    write_training(&diag.create_group("training")?, &result.training)?;
    write_periods(&diag.create_group("periods")?, &result.periods)?;
    write_stationarity(&diag.create_group("stationarity")?, &result.stationarity)?;
    w.commit()?;
    Ok(())
}

fn read_result(path: &Path) -> Result<(TaskResult, Provenance, String, Option<u64>), LayoutError> {
    let (_r, root) = open(path, KIND_TASK_RESULT)?;
    let outcome: Outcome = root.get_json("outcome_json")?;

    let fg = root.group("flags")?;
    let count = fg.get_u64("count")?;
    let mut flags = Vec::new();
    for i in 0..count {
        flags.push(read_flag(&fg.group(&i.to_string())?, path)?);
    }

    let profiles = if root.has("profiles") {
        Some(read_profiles(&root.group("profiles")?, path)?)
    } else {
        None
    };

    let fg = root.group("fits")?;
    let mut fits = Vec::new();
    for name in fg.member_names()? {
        let g = fg.group(&name)?;
        fits.push((g.get_u64("index")?, read_fit(&g, name)?));
    }
    fits.sort_by_key(|(i, _)| *i);

    let diag = root.group("diagnostics")?;
    let inflate = if diag.has("inflate") {
        let g = diag.group("inflate")?;
        Some(FireSummary {
            iterations: g.get_u64("iterations")?,
            max_force: g.get_f64("max_force")?,
            energy: g.get_f64("energy")?,
            converged: g.get_bool("converged")?,
        })
    } else {
        None
    };
    let result = TaskResult {
        task_id: root.get_str("task_id")?,
        outcome,
        flags,
        omega: root.get_f64("omega")?,
        omega_phys: root.get_f64("omega_phys")?,
        c_d: root.get_f64("c_d")?,
        t_c: root.get_f64("t_c")?,
        r_out: root.get_f64("r_out")?,
        r_in_ref: root.get_f64("r_in_ref")?,
        dt: root.get_f64("dt")?,
        steps_per_period: root.get_u64("steps_per_period")?,
        inflate,
        training: read_training(&diag.group("training")?, path)?,
        periods: read_periods(&diag.group("periods")?, path)?,
        reference_inner_contacts: diag.get_u32("reference_inner_contacts")?,
        profiles,
        harmonic_ratio: diag.get_f64("harmonic_ratio")?,
        azimuthal_ratio: diag.get_f64("azimuthal_ratio")?,
        stationarity: read_stationarity(&diag.group("stationarity")?, path)?,
        fits: fits.into_iter().map(|(_, f)| f).collect(),
        particle_steps: root.get_u64("particle_steps")?,
    };
    let seed = if root.has_attr("seed") { Some(root.get_u64("seed")?) } else { None };
    Ok((result, read_provenance(&root)?, root.get_str("params_json")?, seed))
}

/// `"completed"` or `"failed"`: the `outcome` root attribute.
pub fn outcome_name(outcome: &Outcome) -> &'static str {
    match outcome {
        Outcome::Completed => "completed",
        Outcome::Failed(_) => "failed",
    }
}

fn write_flag(g: &H5Group, flag: &Flag) -> Result<(), H5Error> {
    match flag {
        Flag::TrainingNotConverged { max_displacement, tolerance } => {
            g.set_str("kind", "TrainingNotConverged")?;
            g.set_f64("max_displacement", *max_displacement)?;
            g.set_f64("tolerance", *tolerance)
        }
        Flag::MinimizationNotConverged { phase, max_force } => {
            g.set_str("kind", "MinimizationNotConverged")?;
            g.set_str("phase", phase)?;
            g.set_f64("max_force", *max_force)
        }
        Flag::NotStationary {
            snapshot,
            max_distance,
            tolerance,
        } => {
            g.set_str("kind", "NotStationary")?;
            g.set_u64("snapshot", u64::from(*snapshot))?;
            g.set_f64("max_distance", *max_distance)?;
            g.set_f64("tolerance", *tolerance)
        }
        Flag::ContactLost {
            min_contacts,
            reference_contacts,
        } => {
            g.set_str("kind", "ContactLost")?;
            g.set_u64("min_contacts", u64::from(*min_contacts))?;
            g.set_u64("reference_contacts", u64::from(*reference_contacts))
        }
        Flag::StrongHarmonic { ratio, tolerance } => {
            g.set_str("kind", "StrongHarmonic")?;
            g.set_f64("ratio", *ratio)?;
            g.set_f64("tolerance", *tolerance)
        }
        Flag::FitNotConverged { model, notes } => {
            g.set_str("kind", "FitNotConverged")?;
            g.set_str("model", model)?;
            g.set_str("notes", notes)
        }
        Flag::StrongAzimuthal { ratio, tolerance } => {
            g.set_str("kind", "StrongAzimuthal")?;
            g.set_f64("ratio", *ratio)?;
            g.set_f64("tolerance", *tolerance)
        }
    }
}

fn read_flag(g: &H5Group, file: &Path) -> Result<Flag, LayoutError> {
    let kind = g.get_str("kind")?;
    Ok(match kind.as_str() {
        "TrainingNotConverged" => Flag::TrainingNotConverged {
            max_displacement: g.get_f64("max_displacement")?,
            tolerance: g.get_f64("tolerance")?,
        },
        "MinimizationNotConverged" => Flag::MinimizationNotConverged {
            phase: g.get_str("phase")?,
            max_force: g.get_f64("max_force")?,
        },
        "NotStationary" => Flag::NotStationary {
            snapshot: g.get_u32("snapshot")?,
            max_distance: g.get_f64("max_distance")?,
            tolerance: g.get_f64("tolerance")?,
        },
        "ContactLost" => Flag::ContactLost {
            min_contacts: g.get_u32("min_contacts")?,
            reference_contacts: g.get_u32("reference_contacts")?,
        },
        "StrongHarmonic" => Flag::StrongHarmonic {
            ratio: g.get_f64("ratio")?,
            tolerance: g.get_f64("tolerance")?,
        },
        "FitNotConverged" => Flag::FitNotConverged {
            model: g.get_str("model")?,
            notes: g.get_str("notes")?,
        },
        "StrongAzimuthal" => Flag::StrongAzimuthal {
            ratio: g.get_f64("ratio")?,
            tolerance: g.get_f64("tolerance")?,
        },
        other => return Err(invalid(file, format!("{}@kind", g.path()), format!("unknown flag `{other}`"))),
    })
}

fn write_series(g: &H5Group, s: &BandSeries) -> Result<(), H5Error> {
    g.write_f64s("c", &s.c)?;
    g.write_f64s("f", &s.f)?;
    g.write_f64s("g", &s.g)?;
    g.write_f64s("c_err", &s.c_err)?;
    g.write_f64s("f_err", &s.f_err)?;
    g.write_f64s("g_err", &s.g_err)?;
    g.write_f64s("f_err_periods", &s.f_err_periods)?;
    g.write_f64s("g_err_periods", &s.g_err_periods)?;
    g.write_f64s("rms_residual", &s.rms_residual)
}

fn read_series(g: &H5Group, file: &Path) -> Result<BandSeries, LayoutError> {
    let has_periods = g.has("f_err_periods");
    let mut t = Table::new(g, file);
    let f = t.f64s("f")?;
    // Files written before the per-period errors existed read as NaN there.
    let periods = |t: &mut Table, name: &str| -> Result<Vec<f64>, LayoutError> { if has_periods { t.f64s(name) } else { Ok(vec![f64::NAN; f.len()]) } };
    Ok(BandSeries {
        c: t.f64s("c")?,
        g: t.f64s("g")?,
        c_err: t.f64s("c_err")?,
        f_err: t.f64s("f_err")?,
        g_err: t.f64s("g_err")?,
        f_err_periods: periods(&mut t, "f_err_periods")?,
        g_err_periods: periods(&mut t, "g_err_periods")?,
        rms_residual: t.f64s("rms_residual")?,
        f,
    })
}

fn write_profiles(g: &H5Group, p: &ProfileRecord) -> Result<(), H5Error> {
    g.write_f64s("chi", &p.chi)?;
    g.write_f64s("chi_lo", &p.chi_lo)?;
    g.write_f64s("chi_hi", &p.chi_hi)?;
    g.write_f64s("chi_mean", &p.chi_mean)?;
    g.write_u64s("count", &p.count)?;
    g.set_u64("samples", p.samples)?;
    g.set_f64("periods", p.periods)?;
    write_series(&g.create_group("radial")?, &p.radial)?;
    write_series(&g.create_group("radial_2w")?, &p.radial_2w)?;
    write_series(&g.create_group("azimuthal")?, &p.azimuthal)?;
    write_series(&g.create_group("azimuthal_2w")?, &p.azimuthal_2w)
}

fn read_profiles(g: &H5Group, file: &Path) -> Result<ProfileRecord, LayoutError> {
    let mut t = Table::new(g, file);
    Ok(ProfileRecord {
        chi: t.f64s("chi")?,
        chi_lo: t.f64s("chi_lo")?,
        chi_hi: t.f64s("chi_hi")?,
        chi_mean: t.f64s("chi_mean")?,
        count: t.u64s("count")?,
        samples: g.get_u64("samples")?,
        periods: g.get_f64("periods")?,
        radial: read_series(&g.group("radial")?, file)?,
        radial_2w: read_series(&g.group("radial_2w")?, file)?,
        azimuthal: read_series(&g.group("azimuthal")?, file)?,
        azimuthal_2w: read_series(&g.group("azimuthal_2w")?, file)?,
    })
}

fn write_fit(g: &H5Group, f: &FitRecord) -> Result<(), H5Error> {
    g.set_f64("kappa", f.kappa)?;
    g.set_f64("gamma0", f.gamma0)?;
    g.set_f64("kappa_err", f.kappa_err)?;
    g.set_f64("gamma0_err", f.gamma0_err)?;
    g.set_f64("eps", f.eps)?;
    g.set_f64("delta1", f.delta1)?;
    g.set_f64("delta2", f.delta2)?;
    g.set_f64("chi_in", f.chi_in)?;
    g.set_f64("chi2_dof", f.chi2_dof)?;
    g.set_u64("dof", f.dof)?;
    g.set_bool("converged", f.converged)?;
    g.set_json("notes", &f.notes)
}

fn read_fit(g: &H5Group, model: String) -> Result<FitRecord, H5Error> {
    Ok(FitRecord {
        model,
        kappa: g.get_f64("kappa")?,
        gamma0: g.get_f64("gamma0")?,
        kappa_err: g.get_f64("kappa_err")?,
        gamma0_err: g.get_f64("gamma0_err")?,
        eps: g.get_f64("eps")?,
        delta1: g.get_f64("delta1")?,
        delta2: g.get_f64("delta2")?,
        chi_in: g.get_f64("chi_in")?,
        chi2_dof: g.get_f64("chi2_dof")?,
        dof: g.get_u64("dof")?,
        converged: g.get_bool("converged")?,
        notes: g.get_json("notes")?,
    })
}

fn write_fire_columns<'a>(g: &H5Group, fires: impl Iterator<Item = &'a FireSummary> + Clone) -> Result<(), H5Error> {
    g.write_u64s("fire_iterations", &fires.clone().map(|f| f.iterations).collect::<Vec<_>>())?;
    g.write_f64s("fire_max_force", &fires.clone().map(|f| f.max_force).collect::<Vec<_>>())?;
    g.write_f64s("fire_energy", &fires.clone().map(|f| f.energy).collect::<Vec<_>>())?;
    g.write_bools("fire_converged", &fires.map(|f| f.converged).collect::<Vec<_>>())
}

fn read_fire_columns(t: &mut Table<'_>) -> Result<Vec<FireSummary>, LayoutError> {
    let it = t.u64s("fire_iterations")?;
    let mf = t.f64s("fire_max_force")?;
    let en = t.f64s("fire_energy")?;
    let cv = t.bools("fire_converged")?;
    Ok((0..it.len())
        .map(|i| FireSummary {
            iterations: it[i],
            max_force: mf[i],
            energy: en[i],
            converged: cv[i],
        })
        .collect())
}

fn write_training(g: &H5Group, rows: &[TrainRecord]) -> Result<(), H5Error> {
    g.write_u64s("block", &rows.iter().map(|r| u64::from(r.block)).collect::<Vec<_>>())?;
    g.write_f64s("max_displacement", &rows.iter().map(|r| r.max_displacement).collect::<Vec<_>>())?;
    g.write_f64s("rms_displacement", &rows.iter().map(|r| r.rms_displacement).collect::<Vec<_>>())?;
    write_fire_columns(g, rows.iter().map(|r| &r.fire))
}

fn read_training(g: &H5Group, file: &Path) -> Result<Vec<TrainRecord>, LayoutError> {
    let mut t = Table::new(g, file);
    let block = t.u32s("block")?;
    let maxd = t.f64s("max_displacement")?;
    let rms = t.f64s("rms_displacement")?;
    let fire = read_fire_columns(&mut t)?;
    Ok((0..block.len())
        .map(|i| TrainRecord {
            block: block[i],
            max_displacement: maxd[i],
            rms_displacement: rms[i],
            fire: fire[i],
        })
        .collect())
}

fn write_periods(g: &H5Group, rows: &[PeriodRecord]) -> Result<(), H5Error> {
    g.write_u64s("period", &rows.iter().map(|r| u64::from(r.period)).collect::<Vec<_>>())?;
    g.write_u64s("min_inner_contacts", &rows.iter().map(|r| u64::from(r.min_inner_contacts)).collect::<Vec<_>>())?;
    g.write_u64s("max_inner_contacts", &rows.iter().map(|r| u64::from(r.max_inner_contacts)).collect::<Vec<_>>())?;
    g.write_f64s("min_inner_force", &rows.iter().map(|r| r.min_inner_force).collect::<Vec<_>>())?;
    g.write_f64s("max_inner_force", &rows.iter().map(|r| r.max_inner_force).collect::<Vec<_>>())?;
    g.write_f64s("mean_inner_force", &rows.iter().map(|r| r.mean_inner_force).collect::<Vec<_>>())
}

fn read_periods(g: &H5Group, file: &Path) -> Result<Vec<PeriodRecord>, LayoutError> {
    let mut t = Table::new(g, file);
    let period = t.u32s("period")?;
    let minc = t.u32s("min_inner_contacts")?;
    let maxc = t.u32s("max_inner_contacts")?;
    let minf = t.f64s("min_inner_force")?;
    let maxf = t.f64s("max_inner_force")?;
    let meanf = t.f64s("mean_inner_force")?;
    Ok((0..period.len())
        .map(|i| PeriodRecord {
            period: period[i],
            min_inner_contacts: minc[i],
            max_inner_contacts: maxc[i],
            min_inner_force: minf[i],
            max_inner_force: maxf[i],
            mean_inner_force: meanf[i],
        })
        .collect())
}

fn write_stationarity(g: &H5Group, rows: &[StationarityRecord]) -> Result<(), H5Error> {
    g.write_u64s("snapshot", &rows.iter().map(|r| u64::from(r.snapshot)).collect::<Vec<_>>())?;
    g.write_u64s("measure_step", &rows.iter().map(|r| r.measure_step).collect::<Vec<_>>())?;
    g.write_f64s("drive_phase", &rows.iter().map(|r| r.drive_phase).collect::<Vec<_>>())?;
    g.write_f64s("max_distance", &rows.iter().map(|r| r.max_distance).collect::<Vec<_>>())?;
    g.write_f64s("rms_distance", &rows.iter().map(|r| r.rms_distance).collect::<Vec<_>>())?;
    write_fire_columns(g, rows.iter().map(|r| &r.fire))
}

fn read_stationarity(g: &H5Group, file: &Path) -> Result<Vec<StationarityRecord>, LayoutError> {
    let mut t = Table::new(g, file);
    let snapshot = t.u32s("snapshot")?;
    let step = t.u64s("measure_step")?;
    let phase = t.f64s("drive_phase")?;
    let maxd = t.f64s("max_distance")?;
    let rms = t.f64s("rms_distance")?;
    let fire = read_fire_columns(&mut t)?;
    Ok((0..snapshot.len())
        .map(|i| StationarityRecord {
            snapshot: snapshot[i],
            measure_step: step[i],
            drive_phase: phase[i],
            max_distance: maxd[i],
            rms_distance: rms[i],
            fire: fire[i],
        })
        .collect())
}

// ---------------------------------------------------------------------------------------
// packings/<packing_id>/packing.h5
// ---------------------------------------------------------------------------------------

/// Writes a prepared packing to `path` (normally [`packing_path`]) atomically.
///
/// Layout of `packing.h5`:
///
/// Root attributes: `kappa_format` u64, `kind` = `"packing"`, `packing_id` string (content
/// id), `seed` u64, `dt_max` f64 (largest stable time step) \[time\], `params_json` string
/// (JSON: the packing task's resolved parameters, verbatim), and the provenance attributes
/// of [`write_stored_result`].
///
/// `/state` group: the simulator's `State`, bit for bit (tasks start from it). Datasets, one
/// row per disk in storage order: `id` u64 (stable identity, the LAMMPS atom id), `x`, `y`
/// (centre, origin at the annulus centre) \[length\], `vx`, `vy` [length/time], `fx`, `fy`
/// (forces of the last evaluation) \[force\], `radius` \[length\], `mass` \[mass\]. Attributes:
/// `r_in` (inner wall radius) \[length\], `v_in` (inner wall radial velocity, outward
/// positive) [length/time], `r_out` (outer wall radius) \[length\], `step` u64 (steps taken).
///
/// `/report` group (`PackingReport`), attributes: `n` u64 (disks), `phi` (packing fraction),
/// `r_in`, `r_out` \[length\], `seed` u64, `compression_steps` u64, `fire_iterations` u64
/// (summed over all minimizations). Subgroup `final_fire` (the last minimization):
/// `iterations` u64, `force_evaluations` u64, `max_force` \[force\], `energy` \[energy\],
/// `relative_energy_change`, `reason` string (`ForceTolerance`, `EnergyTolerance`,
/// `MaxIterations`, `Stalled`). Subgroup `contacts`: `disks`, `pair_contacts`,
/// `inner_wall_contacts`, `outer_wall_contacts`, `rattlers` u64; `mean_contacts`,
/// `mean_contacts_non_rattlers`, `isostaticity` (contacts among non-rattlers over `2 N_nr -
/// 1`) f64.
///
/// `/moduli` group ([`UnitsRecord`]), attributes: `source` string (`measured` or
/// `override`), `lambda`, `mu`, `bulk`, `pressure` [force/length], `density`
/// [mass/length^2], `c_d` [length/time], `shear_anisotropy` (NaN where not measured).
/// Subgroup `affine` (when measured): the affine (Born) moduli of the same box at the same
/// state, the same attributes, and `added` (string) when they were added to a packing stored
/// without them (`kappa moduli --add-affine`: by which kappa, when, how well the relaxed
/// moduli were reproduced). Subgroup `annulus` (when `[units] annulus` measured it): the
/// annulus' own static moduli after the inflation `inflate` \[length\], `interior` (bool:
/// the fit without the wall bands), `lambda`, `mu`, `bulk`, `pressure` [force/length] each
/// with `*_err`, `density` [mass/length^2], `c_d`, `c_d_err` [length/time].
pub fn write_packing(path: impl AsRef<Path>, packing: &PackingRecord, provenance: &Provenance, params_json: &str) -> Result<(), LayoutError> {
    let path = path.as_ref();
    let (w, root) = create(path, KIND_PACKING)?;
    root.set_str("packing_id", &packing.id)?;
    root.set_u64("seed", packing.seed)?;
    root.set_f64("dt_max", packing.dt_max)?;
    root.set_str("params_json", params_json)?;
    write_provenance(&root, provenance)?;

    let s = &packing.state;
    let g = root.create_group("state")?;
    g.write_u64s("id", &s.id)?;
    g.write_f64s("x", &s.xs().collect::<Vec<_>>())?;
    g.write_f64s("y", &s.ys().collect::<Vec<_>>())?;
    g.write_f64s("vx", &s.vxs().collect::<Vec<_>>())?;
    g.write_f64s("vy", &s.vys().collect::<Vec<_>>())?;
    g.write_f64s("fx", &s.fx)?;
    g.write_f64s("fy", &s.fy)?;
    g.write_f64s("radius", &s.radius)?;
    g.write_f64s("mass", &s.masses().collect::<Vec<_>>())?;
    g.set_f64("r_in", s.r_in)?;
    g.set_f64("v_in", s.v_in)?;
    g.set_f64("r_out", s.r_out)?;
    g.set_u64("step", s.step)?;

    let r = &packing.report;
    let g = root.create_group("report")?;
    g.set_u64("n", r.n as u64)?;
    g.set_f64("phi", r.phi)?;
    g.set_f64("r_in", r.r_in)?;
    g.set_f64("r_out", r.r_out)?;
    g.set_u64("seed", r.seed)?;
    g.set_u64("compression_steps", r.compression_steps as u64)?;
    g.set_u64("fire_iterations", r.fire_iterations)?;
    let f = g.create_group("final_fire")?;
    f.set_u64("iterations", r.final_fire.iterations)?;
    f.set_u64("force_evaluations", r.final_fire.force_evaluations)?;
    f.set_f64("max_force", r.final_fire.max_force)?;
    f.set_f64("energy", r.final_fire.energy)?;
    f.set_f64("relative_energy_change", OptionalF64::to_f64(r.final_fire.relative_energy_change))?;
    f.set_str("reason", stop_reason_name(r.final_fire.reason))?;
    let c = g.create_group("contacts")?;
    c.set_u64("disks", r.contacts.disks as u64)?;
    c.set_u64("pair_contacts", r.contacts.pair_contacts as u64)?;
    c.set_u64("inner_wall_contacts", r.contacts.inner_wall_contacts as u64)?;
    c.set_u64("outer_wall_contacts", r.contacts.outer_wall_contacts as u64)?;
    c.set_f64("mean_contacts", r.contacts.mean_contacts)?;
    c.set_u64("rattlers", r.contacts.rattlers as u64)?;
    c.set_f64("mean_contacts_non_rattlers", r.contacts.mean_contacts_non_rattlers)?;
    c.set_f64("isostaticity", r.contacts.isostaticity)?;

    let u = &packing.units;
    let g = root.create_group("moduli")?;
    g.set_str("source", &u.source)?;
    g.set_f64("lambda", u.lambda)?;
    g.set_f64("mu", u.mu)?;
    g.set_f64("bulk", u.bulk)?;
    g.set_f64("pressure", u.pressure)?;
    g.set_f64("density", u.density)?;
    g.set_f64("c_d", u.c_d)?;
    g.set_f64("shear_anisotropy", u.shear_anisotropy)?;
    if let Some(a) = &u.affine {
        let affine = g.create_group("affine")?;
        write_moduli(&affine, a)?;
        if let Some(added) = &u.affine_added {
            affine.set_str("added", added)?;
        }
    }
    if let Some(a) = &u.annulus {
        let g = g.create_group("annulus")?;
        g.set_f64("inflate", a.inflate)?;
        g.set_bool("interior", a.interior)?;
        for (name, v) in [
            ("lambda", a.lambda),
            ("lambda_err", a.lambda_err),
            ("mu", a.mu),
            ("mu_err", a.mu_err),
            ("bulk", a.bulk),
            ("bulk_err", a.bulk_err),
            ("pressure", a.pressure),
            ("density", a.density),
            ("c_d", a.c_d),
            ("c_d_err", a.c_d_err),
        ] {
            g.set_f64(name, v)?;
        }
    }
    w.commit()?;
    Ok(())
}

/// Reads a `packing.h5` written by [`write_packing`]: the packing (its state bit for bit),
/// the provenance and the parameters' JSON text.
pub fn read_packing(path: impl AsRef<Path>) -> Result<(PackingRecord, Provenance, String), LayoutError> {
    let path = path.as_ref();
    let (_r, root) = open(path, KIND_PACKING)?;
    let g = root.group("state")?;
    let mut t = Table::new(&g, path);
    let state = State::from_parts(
        t.u64s("id")?,
        [t.f64s("x")?, t.f64s("y")?, t.f64s("vx")?, t.f64s("vy")?],
        [t.f64s("fx")?, t.f64s("fy")?, t.f64s("radius")?, t.f64s("mass")?],
        g.get_f64("r_in")?,
        g.get_f64("v_in")?,
        g.get_f64("r_out")?,
        g.get_u64("step")?,
    )
    .map_err(|e| invalid(path, "/state", e.to_string()))?;
    let g = root.group("report")?;
    let f = g.group("final_fire")?;
    let reason_text = f.get_str("reason")?;
    let reason =
        stop_reason_from_name(&reason_text).ok_or_else(|| invalid(path, "/report/final_fire@reason", format!("unknown stop reason `{reason_text}`")))?;
    let c = g.group("contacts")?;
    let report = PackingReport {
        n: g.get_usize("n")?,
        phi: g.get_f64("phi")?,
        r_in: g.get_f64("r_in")?,
        r_out: g.get_f64("r_out")?,
        seed: g.get_u64("seed")?,
        compression_steps: g.get_usize("compression_steps")?,
        fire_iterations: g.get_u64("fire_iterations")?,
        final_fire: FireReport {
            iterations: f.get_u64("iterations")?,
            force_evaluations: f.get_u64("force_evaluations")?,
            max_force: f.get_f64("max_force")?,
            energy: f.get_f64("energy")?,
            relative_energy_change: OptionalF64::from_f64(f.get_f64("relative_energy_change")?),
            reason,
        },
        contacts: ContactStats {
            disks: c.get_usize("disks")?,
            pair_contacts: c.get_usize("pair_contacts")?,
            inner_wall_contacts: c.get_usize("inner_wall_contacts")?,
            outer_wall_contacts: c.get_usize("outer_wall_contacts")?,
            mean_contacts: c.get_f64("mean_contacts")?,
            rattlers: c.get_usize("rattlers")?,
            mean_contacts_non_rattlers: c.get_f64("mean_contacts_non_rattlers")?,
            isostaticity: c.get_f64("isostaticity")?,
        },
    };
    let g = root.group("moduli")?;
    let units = UnitsRecord {
        source: g.get_str("source")?,
        lambda: g.get_f64("lambda")?,
        mu: g.get_f64("mu")?,
        bulk: g.get_f64("bulk")?,
        pressure: g.get_f64("pressure")?,
        density: g.get_f64("density")?,
        c_d: g.get_f64("c_d")?,
        shear_anisotropy: g.get_f64("shear_anisotropy")?,
        affine: if g.has("affine") { Some(read_moduli(&g.group("affine")?)?) } else { None },
        affine_added: match g.has("affine") && g.group("affine")?.has_attr("added") {
            true => Some(g.group("affine")?.get_str("added")?),
            false => None,
        },
        annulus: match g.has("annulus") {
            true => {
                let a = g.group("annulus")?;
                Some(AnnulusSummary {
                    inflate: a.get_f64("inflate")?,
                    interior: a.get_bool("interior")?,
                    lambda: a.get_f64("lambda")?,
                    lambda_err: a.get_f64("lambda_err")?,
                    mu: a.get_f64("mu")?,
                    mu_err: a.get_f64("mu_err")?,
                    bulk: a.get_f64("bulk")?,
                    bulk_err: a.get_f64("bulk_err")?,
                    pressure: a.get_f64("pressure")?,
                    density: a.get_f64("density")?,
                    c_d: a.get_f64("c_d")?,
                    c_d_err: a.get_f64("c_d_err")?,
                })
            }
            false => None,
        },
    };
    let packing = PackingRecord {
        id: root.get_str("packing_id")?,
        seed: root.get_u64("seed")?,
        state,
        report,
        units,
        dt_max: root.get_f64("dt_max")?,
    };
    Ok((packing, read_provenance(&root)?, root.get_str("params_json")?))
}

/// One set of moduli as attributes: `lambda`, `mu`, `bulk`, `pressure` [force/length],
/// `density` [mass/length^2], `c_d` [length/time], `shear_anisotropy`.
fn write_moduli(g: &H5Group, m: &Moduli) -> Result<(), LayoutError> {
    g.set_f64("lambda", m.lambda)?;
    g.set_f64("mu", m.mu)?;
    g.set_f64("bulk", m.bulk)?;
    g.set_f64("pressure", m.pressure)?;
    g.set_f64("density", m.density)?;
    g.set_f64("c_d", m.c_d)?;
    g.set_f64("shear_anisotropy", m.shear_anisotropy)?;
    Ok(())
}

fn read_moduli(g: &H5Group) -> Result<Moduli, LayoutError> {
    Ok(Moduli {
        lambda: g.get_f64("lambda")?,
        mu: g.get_f64("mu")?,
        bulk: g.get_f64("bulk")?,
        pressure: g.get_f64("pressure")?,
        density: g.get_f64("density")?,
        c_d: g.get_f64("c_d")?,
        shear_anisotropy: g.get_f64("shear_anisotropy")?,
    })
}

fn stop_reason_name(r: StopReason) -> &'static str {
    match r {
        StopReason::ForceTolerance => "ForceTolerance",
        StopReason::EnergyTolerance => "EnergyTolerance",
        StopReason::MaxIterations => "MaxIterations",
        StopReason::Stalled => "Stalled",
        StopReason::RoundOff => "RoundOff",
    }
}

fn stop_reason_from_name(name: &str) -> Option<StopReason> {
    Some(match name {
        "ForceTolerance" => StopReason::ForceTolerance,
        "EnergyTolerance" => StopReason::EnergyTolerance,
        "MaxIterations" => StopReason::MaxIterations,
        "Stalled" => StopReason::Stalled,
        "RoundOff" => StopReason::RoundOff,
        _ => return None,
    })
}

// ---------------------------------------------------------------------------------------
// summary.h5
// ---------------------------------------------------------------------------------------

fn write_axes(g: &H5Group, axes: &BTreeMap<String, f64>) -> Result<(), LayoutError> {
    let a = g.create_group("axes")?;
    for (k, v) in axes {
        a.set_f64(k, *v)?;
    }
    Ok(())
}

fn read_axes(g: &H5Group, names: &[String]) -> Result<BTreeMap<String, f64>, LayoutError> {
    let a = g.group("axes")?;
    names.iter().map(|k| Ok((k.clone(), a.get_f64(k)?))).collect()
}

fn write_stat(g: &H5Group, prefix: &str, s: &Stat) -> Result<(), H5Error> {
    g.set_f64(&format!("{prefix}_mean"), s.mean)?;
    g.set_f64(&format!("{prefix}_std"), s.std)?;
    g.set_f64(&format!("{prefix}_ci95"), s.ci95)?;
    g.set_u64(&format!("{prefix}_count"), s.count as u64)
}

fn read_stat(g: &H5Group, prefix: &str) -> Result<Stat, H5Error> {
    let mean = g.get_f64(&format!("{prefix}_mean"))?;
    let ci95 = g.get_f64(&format!("{prefix}_ci95"))?;
    Ok(Stat {
        count: g.get_u64(&format!("{prefix}_count"))? as usize,
        mean,
        std: g.get_f64(&format!("{prefix}_std"))?,
        ci95,
        // The interval is symmetric: its ends are what [`Stat::of`] computed, to the bit.
        ci95_lo: mean - ci95,
        ci95_hi: mean + ci95,
    })
}

fn write_trend(g: &H5Group, t: &Trend) -> Result<(), H5Error> {
    g.set_f64("intercept", t.intercept)?;
    g.set_f64("slope", t.slope)?;
    g.set_f64("intercept_err", t.intercept_err)?;
    g.set_f64("slope_err", t.slope_err)?;
    g.set_f64("covariance", t.covariance)?;
    g.set_f64("chi2", t.chi2)?;
    g.set_u64("dof", t.dof as u64)?;
    g.set_u64("points", t.points as u64)?;
    g.set_bool("weighted", t.weighted)?;
    g.set_str("note", &t.note)
}

fn read_trend(g: &H5Group) -> Result<Trend, H5Error> {
    Ok(Trend {
        intercept: g.get_f64("intercept")?,
        slope: g.get_f64("slope")?,
        intercept_err: g.get_f64("intercept_err")?,
        slope_err: g.get_f64("slope_err")?,
        covariance: g.get_f64("covariance")?,
        chi2: g.get_f64("chi2")?,
        dof: g.get_u64("dof")? as usize,
        points: g.get_u64("points")? as usize,
        weighted: g.get_bool("weighted")?,
        note: g.get_str("note")?,
    })
}

/// Summarizes ([`summarize_points`]: the statistics the report and `kappa export csv` show)
/// and writes `summary.h5` to `path` (normally [`summary_path`]) atomically; returns what it
/// wrote.
///
/// Layout of `summary.h5`:
///
/// Root attributes: `kappa_format` u64, `kind` = `"summary"`, the provenance attributes of
/// [`write_stored_result`], `aggregate_ids` string (JSON list: the aggregates in order),
/// `models` string (JSON list of model names, in name order), `axes` string (JSON list of the
/// further axis paths, empty for a plain omega sweep).
///
/// `/aggregates/<aggregate_id>` group per omega point, attributes: `omega` f64
/// (dimensionless), `members`, `completed`, `failed` strings (JSON lists of task ids: all
/// members in seed order, those completed, those failed), `flags_json` string (JSON object:
/// completed members flagged, by flag kind); subgroup `axes` with one f64 attribute per
/// further axis path; subgroup `<model>` per model of the point's completed fits, attributes
/// `kappa_mean`, `kappa_std` (sample standard deviation), `kappa_ci95` (half-width of the
/// Student-t 95% interval of the mean), `kappa_count` u64 (finite fits of completed tasks
/// used), the same four for `gamma0`, `chi2_dof` f64 (mean of the fits' `chi^2 / dof`) and
/// `unconverged` u64 (fits that did not converge). NaN where there are too few values.
///
/// `/table/<model>` group: the same statistics as columns, one row per aggregate in the
/// order of `aggregate_ids`: datasets `omega`, `kappa_mean`, `kappa_std`, `kappa_ci95`,
/// `kappa_count` u64, `gamma0_mean`, `gamma0_std`, `gamma0_ci95`, `gamma0_count` u64.
///
/// `/trends/<i>` group per series `0`, `1`, ... (aggregates with equal further-axis values,
/// in order of first appearance; one series for a plain omega sweep): subgroup `axes` (one
/// f64 attribute per axis path), and `/trends/<i>/<model>/kappa`,
/// `/trends/<i>/<model>/gamma0` groups with the linear fit `y = intercept + slope omega` of
/// the means ([`Trend`]): attributes `intercept`, `slope`, `intercept_err`, `slope_err`
/// (standard errors, scaled by `chi2 / dof`), `covariance`, `chi2`, `dof` u64, `points` u64,
/// `weighted` bool (weights `1 / sem^2`, each std floored at the series' median std), `note`
/// string (why there is no fit, e.g. fewer than 3 points; empty otherwise).
pub fn write_summary(path: impl AsRef<Path>, aggregates: &[(AggregateTask, Vec<TaskResult>)], provenance: &Provenance) -> Result<Summary, LayoutError> {
    let points: Vec<(&AggregateTask, Vec<&TaskResult>)> = aggregates.iter().map(|(a, rs)| (a, rs.iter().collect())).collect();
    let summary = summarize_points(&points);
    write_summary_record(path.as_ref(), &summary, provenance)?;
    Ok(summary)
}

fn write_summary_record(path: &Path, s: &Summary, provenance: &Provenance) -> Result<(), LayoutError> {
    let (w, root) = create(path, KIND_SUMMARY)?;
    write_provenance(&root, provenance)?;
    let ids: Vec<&str> = s.points.iter().map(|a| a.id.as_str()).collect();
    root.set_json("aggregate_ids", &ids)?;
    let mut models: Vec<&str> = s
        .points
        .iter()
        .flat_map(|p| p.models.keys().map(String::as_str))
        .chain(s.trends.iter().map(|t| t.model.as_str()))
        .collect();
    models.sort_unstable();
    models.dedup();
    let mut axis_names: Vec<&str> = Vec::new();
    for a in &s.points {
        for k in a.axes.keys() {
            if !axis_names.contains(&k.as_str()) {
                axis_names.push(k);
            }
        }
    }
    root.set_json("models", &models)?;
    root.set_json("axes", &axis_names)?;

    let ag = root.create_group("aggregates")?;
    for a in &s.points {
        let g = ag.create_group(&a.id)?;
        g.set_f64("omega", a.omega)?;
        g.set_json("members", &a.member_ids)?;
        g.set_json("completed", &a.done_ids)?;
        g.set_json("failed", &a.failed_ids)?;
        g.set_json("flags_json", &a.flags)?;
        write_axes(&g, &a.axes)?;
        for (model, m) in &a.models {
            let mg = g.create_group(model)?;
            write_stat(&mg, "kappa", &m.kappa)?;
            write_stat(&mg, "gamma0", &m.gamma0)?;
            mg.set_f64("chi2_dof", m.chi2_dof)?;
            mg.set_u64("unconverged", m.unconverged as u64)?;
        }
    }

    let table = root.create_group("table")?;
    for model in &models {
        let g = table.create_group(model)?;
        let none = Stat::of(&[]);
        let rows: Vec<(f64, Stat, Stat)> = s
            .points
            .iter()
            .map(|a| {
                let m = a.models.get(*model);
                (a.omega, m.map_or(none, |m| m.kappa), m.map_or(none, |m| m.gamma0))
            })
            .collect();
        g.write_f64s("omega", &rows.iter().map(|r| r.0).collect::<Vec<_>>())?;
        for (prefix, pick) in [("kappa", (|r: &(f64, Stat, Stat)| r.1) as fn(&(f64, Stat, Stat)) -> Stat), ("gamma0", |r| r.2)] {
            g.write_f64s(&format!("{prefix}_mean"), &rows.iter().map(|r| pick(r).mean).collect::<Vec<_>>())?;
            g.write_f64s(&format!("{prefix}_std"), &rows.iter().map(|r| pick(r).std).collect::<Vec<_>>())?;
            g.write_f64s(&format!("{prefix}_ci95"), &rows.iter().map(|r| pick(r).ci95).collect::<Vec<_>>())?;
            g.write_u64s(&format!("{prefix}_count"), &rows.iter().map(|r| pick(r).count as u64).collect::<Vec<_>>())?;
        }
    }

    let tg = root.create_group("trends")?;
    let mut series: Vec<&BTreeMap<String, f64>> = Vec::new();
    for t in &s.trends {
        if !series.contains(&&t.axes) {
            series.push(&t.axes);
        }
    }
    for (i, axes) in series.iter().enumerate() {
        let g = tg.create_group(&i.to_string())?;
        write_axes(&g, axes)?;
        for t in s.trends.iter().filter(|t| &&t.axes == axes) {
            let mg = g.create_group(&t.model)?;
            write_trend(&mg.create_group("kappa")?, &t.kappa)?;
            write_trend(&mg.create_group("gamma0")?, &t.gamma0)?;
        }
    }
    w.commit()?;
    Ok(())
}

/// Reads a `summary.h5` written by [`write_summary`].
pub fn read_summary(path: impl AsRef<Path>) -> Result<(Summary, Provenance), LayoutError> {
    let path = path.as_ref();
    let (_r, root) = open(path, KIND_SUMMARY)?;
    let ids: Vec<String> = root.get_json("aggregate_ids")?;
    let models: Vec<String> = root.get_json("models")?;
    let ag = root.group("aggregates")?;
    let mut points = Vec::new();
    for id in ids {
        let g = ag.group(&id)?;
        let axes_names = g.group("axes")?.attr_names()?;
        let mut ms = BTreeMap::new();
        for model in &models {
            if g.has(model) {
                let mg = g.group(model)?;
                let stats = ModelStats {
                    kappa: read_stat(&mg, "kappa")?,
                    gamma0: read_stat(&mg, "gamma0")?,
                    chi2_dof: mg.get_f64("chi2_dof")?,
                    unconverged: mg.get_u64("unconverged")? as usize,
                };
                ms.insert(model.clone(), stats);
            }
        }
        let member_ids: Vec<String> = g.get_json("members")?;
        let done_ids: Vec<String> = g.get_json("completed")?;
        let failed_ids: Vec<String> = g.get_json("failed")?;
        points.push(PointSummary {
            omega: g.get_f64("omega")?,
            axes: read_axes(&g, &axes_names)?,
            members: member_ids.len(),
            done: done_ids.len(),
            failed: failed_ids.len(),
            member_ids,
            done_ids,
            failed_ids,
            flags: g.get_json("flags_json")?,
            models: ms,
            id,
        });
    }
    let tg = root.group("trends")?;
    let mut names = tg.member_names()?;
    // Series are numbered; HDF5 lists names in string order ("10" before "2").
    names.sort_by_key(|n| n.parse::<u64>().unwrap_or(u64::MAX));
    let mut trends = Vec::new();
    for name in names {
        let g = tg.group(&name)?;
        let axes = read_axes(&g, &g.group("axes")?.attr_names()?)?;
        for model in &models {
            if g.has(model) {
                let mg = g.group(model)?;
                trends.push(TrendSeries {
                    axes: axes.clone(),
                    model: model.clone(),
                    kappa: read_trend(&mg.group("kappa")?)?,
                    gamma0: read_trend(&mg.group("gamma0")?)?,
                });
            }
        }
    }
    Ok((Summary { points, trends }, read_provenance(&root)?))
}
