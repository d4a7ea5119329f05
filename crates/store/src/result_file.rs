//! `tasks/<task_id>/result.h5`: one protocol task's result, provenance and parameters.

use std::path::Path;

use kappa_protocol::cost::JobCost;
use kappa_protocol::phase::{Flag, Outcome};
use kappa_protocol::records::{
    BandSeries, FireSummary, FitRecord, PeriodRecord, ProfileRecord, StationarityRecord, StroboscopicRecord, TaskResult, TrainRecord,
};
use serde::{Deserialize, Serialize};

use crate::cost_file::{read_cost, write_cost};
use crate::h5::{H5Error, H5Group};
use crate::layout::{LayoutError, Provenance, Table, create, invalid, open, read_provenance, write_provenance};
use crate::paths::KIND_TASK_RESULT;
use crate::static_file::{read_activity_columns, read_static, write_activity_columns, write_static};
use crate::units::{self, Quantity};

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
    /// What the task cost, summed over its sessions (`/cost`; `None` in results stored before
    /// costs were kept). Timing, not physics: kept apart from `result`, as `provenance` is, so
    /// that comparisons of results leave it out.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub cost: Option<JobCost>,
}

/// Writes a task's stored result to `path` (normally [`crate::paths::result_path`]) atomically.
///
/// Layout of `result.h5` (every object listed; `[]` gives units, which the file carries too:
/// every dataset its `units` and `long_name`, every numeric attribute `x` its `x_units`, from
/// [`crate::units`]; the columns of `/profiles` and of the diagnostics tables have their row
/// coordinate, `chi`, `block`, `period`, `snapshot`, as a dimension scale; lists are string
/// arrays; docs/store.md):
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
/// `reference_contacts` u64, `ratio` (dimensionless), `model`, `notes` (string list: the fit's
/// notes; one string in files written before lists were arrays).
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
/// `dof` u64, `converged` bool, `notes` (string list; JSON text in older files).
///
/// `/diagnostics` group, attributes `harmonic_ratio` (`|u_2omega| / |u_omega|`),
/// `azimuthal_ratio` (azimuthal / radial at `omega`), `reference_inner_contacts` u64 (disks
/// touching the inner wall in the reference equilibrium); subgroups:
/// - `inflate` (absent when inflation did not finish): attributes `iterations` u64,
///   `max_force` \[force\], `energy` \[energy\], `converged` bool of the final minimization.
/// - `training`, one row per block: `block` u64, `max_displacement`, `rms_displacement`
///   (from the previous equilibrium) \[length\], `fire_iterations` u64, `fire_max_force`
///   \[force\], `fire_energy` \[energy\], `fire_converged` bool; and the blocks' plastic
///   activity (`moved`, ...; see [`crate::static_file`]), absent in older results.
/// - `periods`, one row per analysed drive period: `period` u64, `min_inner_contacts`,
///   `max_inner_contacts` u64, `min_inner_force`, `max_inner_force`, `mean_inner_force`
///   (total normal force on the inner wall) \[force\].
/// - `stationarity`, one row per snapshot: `snapshot` u64, `measure_step` u64 (step of the
///   measurement it was taken at), `drive_phase` \[rad\], `max_distance`, `rms_distance`
///   (from the reference after minimizing) \[length\], `fire_iterations` u64,
///   `fire_max_force` \[force\], `fire_energy` \[energy\], `fire_converged` bool; and the
///   snapshots' plastic activity (`moved`, ...), absent in older results.
/// - `stroboscopic`, one row per analysed period (absent in older results): `period` u64,
///   `measure_step` u64 (the measurement's step at the period's end), `max_distance`,
///   `rms_distance` \[length\] (from the configuration one period earlier, at the same drive
///   phase, not minimized, the reference's rattlers excluded); and the same distances'
///   activity (`moved`, ...), the disks that moved beyond the threshold within that period.
///
/// `/static` group (a static task only; its `omega` is 0 and it has no profiles or fits):
/// the inflation's band profile, its static fits and its plastic activity
/// ([`crate::static_file`]).
///
/// `/cost` group (absent in results stored before costs were kept): the task's cost per
/// phase, summed over its sessions ([`crate::cost_file`]).
pub fn write_stored_result(path: impl AsRef<Path>, stored: &StoredResult) -> Result<(), LayoutError> {
    write_result(
        path.as_ref(),
        &stored.result,
        &stored.provenance,
        &stored.params_json,
        Some(stored.seed),
        stored.cost.as_ref(),
    )
}

/// Reads a `result.h5` written by [`write_stored_result`]; equal to what was written (NaN
/// for NaN). A file without `seed` (written by [`write_task_result`] from parameters
/// without one) is refused.
pub fn read_stored_result(path: impl AsRef<Path>) -> Result<StoredResult, LayoutError> {
    let path = path.as_ref();
    let (result, provenance, params_json, seed, cost) = read_result(path)?;
    let seed = seed.ok_or_else(|| invalid(path, "/@seed", "no seed recorded"))?;
    Ok(StoredResult {
        result,
        provenance,
        seed,
        params_json,
        cost,
    })
}

/// Writes one task's result to `path` atomically, in the layout of [`write_stored_result`].
/// `params_json` is stored verbatim; the root attribute `seed` is written when it has a
/// top-level unsigned `seed` (as a `ProtocolTask`'s JSON has).
pub fn write_task_result(path: impl AsRef<Path>, result: &TaskResult, provenance: &Provenance, params_json: &str) -> Result<(), LayoutError> {
    let seed = serde_json::from_str::<serde_json::Value>(params_json)
        .ok()
        .and_then(|v| v.get("seed").and_then(serde_json::Value::as_u64));
    write_result(path.as_ref(), result, provenance, params_json, seed, None)
}

/// Reads a `result.h5`: the result (equal to the one written, NaN for NaN), the provenance
/// and the parameters' JSON text.
pub fn read_task_result(path: impl AsRef<Path>) -> Result<(TaskResult, Provenance, String), LayoutError> {
    let (result, provenance, params_json, _, _) = read_result(path.as_ref())?;
    Ok((result, provenance, params_json))
}

fn write_result(
    path: &Path,
    result: &TaskResult,
    provenance: &Provenance,
    params_json: &str,
    seed: Option<u64>,
    cost: Option<&JobCost>,
) -> Result<(), LayoutError> {
    let (w, root) = create(path, KIND_TASK_RESULT)?;
    root.set_str("task_id", &result.task_id)?;
    root.set_str("params_json", params_json)?;
    if let Some(seed) = seed {
        root.set_u64_in("seed", seed, &units::SEED)?;
    }
    root.set_str("outcome", outcome_name(&result.outcome))?;
    root.set_json("outcome_json", &result.outcome)?;
    root.set_json("flags_json", &result.flags)?;
    root.set_f64_in("omega", result.omega, &units::OMEGA)?;
    root.set_f64_in("omega_phys", result.omega_phys, &units::OMEGA_PHYS)?;
    root.set_f64_in("c_d", result.c_d, &units::C_D)?;
    root.set_f64_in("t_c", result.t_c, &units::T_C)?;
    root.set_f64_in("r_out", result.r_out, &units::R_OUT)?;
    root.set_f64_in("r_in_ref", result.r_in_ref, &units::R_IN_REF)?;
    root.set_f64_in("dt", result.dt, &units::DT)?;
    root.set_u64_in("steps_per_period", result.steps_per_period, &units::STEPS_PER_PERIOD)?;
    root.set_u64_in("particle_steps", result.particle_steps, &units::PARTICLE_STEPS)?;
    write_provenance(&root, provenance)?;
    if let Some(cost) = cost {
        write_cost(&root, cost)?;
    }

    let flags = root.create_group("flags")?;
    flags.set_u64_in("count", result.flags.len() as u64, &units::FLAG_COUNT)?;
    for (i, flag) in result.flags.iter().enumerate() {
        write_flag(&flags.create_group(&i.to_string())?, flag)?;
    }

    if let Some(p) = &result.profiles {
        write_profiles(&root.create_group("profiles")?, p)?;
    }

    let fits = root.create_group("fits")?;
    for (i, fit) in result.fits.iter().enumerate() {
        let g = fits.create_group(&fit.model)?;
        g.set_u64_in("index", i as u64, &units::FIT_INDEX)?;
        write_fit(&g, fit)?;
    }

    let diag = root.create_group("diagnostics")?;
    diag.set_f64_in("harmonic_ratio", result.harmonic_ratio, &units::HARMONIC_RATIO)?;
    diag.set_f64_in("azimuthal_ratio", result.azimuthal_ratio, &units::AZIMUTHAL_RATIO)?;
    diag.set_u64_in(
        "reference_inner_contacts",
        u64::from(result.reference_inner_contacts),
        &units::REFERENCE_INNER_CONTACTS,
    )?;
    if let Some(f) = &result.inflate {
        let g = diag.create_group("inflate")?;
        g.set_u64_in("iterations", f.iterations, &units::FIRE_ITERATIONS)?;
        g.set_f64_in("max_force", f.max_force, &units::FIRE_MAX_FORCE)?;
        g.set_f64_in("energy", f.energy, &units::FIRE_ENERGY)?;
        g.set_bool("converged", f.converged)?;
    }
    write_training(&diag.create_group("training")?, &result.training)?;
    write_periods(&diag.create_group("periods")?, &result.periods)?;
    write_stationarity(&diag.create_group("stationarity")?, &result.stationarity)?;
    write_stroboscopic(&diag.create_group("stroboscopic")?, &result.stroboscopic)?;
    if let Some(statics) = &result.statics {
        write_static(&root.create_group("static")?, statics)?;
    }
    w.commit()?;
    Ok(())
}

/// What `result.h5` holds: the result, provenance, parameters' JSON, seed and cost.
type ResultParts = (TaskResult, Provenance, String, Option<u64>, Option<JobCost>);

fn read_result(path: &Path) -> Result<ResultParts, LayoutError> {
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
        stroboscopic: if diag.has("stroboscopic") {
            read_stroboscopic(&diag.group("stroboscopic")?, path)?
        } else {
            Vec::new()
        },
        fits: fits.into_iter().map(|(_, f)| f).collect(),
        particle_steps: root.get_u64("particle_steps")?,
        statics: read_static(&root, path)?,
    };
    let seed = if root.has_attr("seed") { Some(root.get_u64("seed")?) } else { None };
    Ok((result, read_provenance(&root)?, root.get_str("params_json")?, seed, read_cost(&root)?))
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
            g.set_f64_in("max_displacement", *max_displacement, &units::MAX_DISPLACEMENT)?;
            g.set_f64_in("tolerance", *tolerance, &units::PROTOCOL_TRAIN_TOLERANCE)
        }
        Flag::MinimizationNotConverged { phase, max_force } => {
            g.set_str("kind", "MinimizationNotConverged")?;
            g.set_str("phase", phase)?;
            g.set_f64_in("max_force", *max_force, &units::MAX_FORCE)
        }
        Flag::NotStationary {
            snapshot,
            max_distance,
            tolerance,
        } => {
            g.set_str("kind", "NotStationary")?;
            g.set_u64_in("snapshot", u64::from(*snapshot), &units::SNAPSHOT)?;
            g.set_f64_in("max_distance", *max_distance, &units::MAX_DISTANCE)?;
            g.set_f64_in("tolerance", *tolerance, &units::PROTOCOL_STATIONARITY_TOLERANCE)
        }
        Flag::ContactLost {
            min_contacts,
            reference_contacts,
        } => {
            g.set_str("kind", "ContactLost")?;
            g.set_u64_in("min_contacts", u64::from(*min_contacts), &units::MIN_CONTACTS)?;
            g.set_u64_in("reference_contacts", u64::from(*reference_contacts), &units::REFERENCE_CONTACTS)
        }
        Flag::StrongHarmonic { ratio, tolerance } => {
            g.set_str("kind", "StrongHarmonic")?;
            g.set_f64_in("ratio", *ratio, &units::HARMONIC_RATIO)?;
            g.set_f64_in("tolerance", *tolerance, &units::PROTOCOL_HARMONIC_TOLERANCE)
        }
        Flag::FitNotConverged { model, notes } => {
            g.set_str("kind", "FitNotConverged")?;
            g.set_str("model", model)?;
            // A list of strings, as a fit's `notes`: the protocol joined the fit's notes
            // with "; ", so splitting there gives them back (and joining, this string).
            let notes: Vec<&str> = if notes.is_empty() {
                Vec::new()
            } else {
                notes.split(NOTE_SEPARATOR).collect()
            };
            g.set_strs("notes", &notes)
        }
        Flag::StrongAzimuthal { ratio, tolerance } => {
            g.set_str("kind", "StrongAzimuthal")?;
            g.set_f64_in("ratio", *ratio, &units::AZIMUTHAL_RATIO)?;
            g.set_f64_in("tolerance", *tolerance, &units::PROTOCOL_AZIMUTHAL_TOLERANCE)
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
            notes: read_flag_notes(g)?,
        },
        "StrongAzimuthal" => Flag::StrongAzimuthal {
            ratio: g.get_f64("ratio")?,
            tolerance: g.get_f64("tolerance")?,
        },
        other => return Err(invalid(file, format!("{}@kind", g.path()), format!("unknown flag `{other}`"))),
    })
}

/// How the protocol joins a fit's notes into its `FitNotConverged` flag.
const NOTE_SEPARATOR: &str = "; ";

/// A flag's `notes`: a string list, or one string in files written before lists were arrays.
fn read_flag_notes(g: &H5Group) -> Result<String, H5Error> {
    if g.attr_is_scalar("notes")? {
        return g.get_str("notes");
    }
    Ok(g.get_strs("notes")?.join(NOTE_SEPARATOR))
}

fn write_series(g: &H5Group, s: &BandSeries) -> Result<(), H5Error> {
    g.write_f64s_in("c", &s.c, &units::LOCKIN_C)?;
    g.write_f64s_in("f", &s.f, &units::LOCKIN_F)?;
    g.write_f64s_in("g", &s.g, &units::LOCKIN_G)?;
    g.write_f64s_in("c_err", &s.c_err, &units::LOCKIN_C_ERR)?;
    g.write_f64s_in("f_err", &s.f_err, &units::LOCKIN_F_ERR)?;
    g.write_f64s_in("g_err", &s.g_err, &units::LOCKIN_G_ERR)?;
    g.write_f64s_in("f_err_periods", &s.f_err_periods, &units::LOCKIN_F_ERR_PERIODS)?;
    g.write_f64s_in("g_err_periods", &s.g_err_periods, &units::LOCKIN_G_ERR_PERIODS)?;
    g.write_f64s_in("rms_residual", &s.rms_residual, &units::RMS_RESIDUAL)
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
    g.write_f64s_in("chi", &p.chi, &units::CHI)?;
    g.write_f64s_in("chi_lo", &p.chi_lo, &units::CHI_LO)?;
    g.write_f64s_in("chi_hi", &p.chi_hi, &units::CHI_HI)?;
    g.write_f64s_in("chi_mean", &p.chi_mean, &units::CHI_MEAN)?;
    g.write_u64s_in("count", &p.count, &units::BAND_COUNT)?;
    g.set_u64_in("samples", p.samples, &units::SAMPLES)?;
    g.set_f64_in("periods", p.periods, &units::PERIODS)?;
    let parts = [
        (g.create_group("radial")?, &p.radial),
        (g.create_group("radial_2w")?, &p.radial_2w),
        (g.create_group("azimuthal")?, &p.azimuthal),
        (g.create_group("azimuthal_2w")?, &p.azimuthal_2w),
    ];
    for (part, series) in &parts {
        write_series(part, series)?;
    }
    // One row per band everywhere: `chi` is the dimension of every column of the profiles.
    g.make_scale("chi")?;
    g.attach_scale_to_all("chi", &parts.iter().map(|(part, _)| part).collect::<Vec<_>>())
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
    g.set_f64_in("kappa", f.kappa, &units::KAPPA)?;
    g.set_f64_in("gamma0", f.gamma0, &units::GAMMA0)?;
    g.set_f64_in("kappa_err", f.kappa_err, &units::KAPPA_ERR)?;
    g.set_f64_in("gamma0_err", f.gamma0_err, &units::GAMMA0_ERR)?;
    g.set_f64_in("eps", f.eps, &units::EPS)?;
    g.set_f64_in("delta1", f.delta1, &units::DELTA1)?;
    g.set_f64_in("delta2", f.delta2, &units::DELTA2)?;
    g.set_f64_in("chi_in", f.chi_in, &units::CHI_IN)?;
    g.set_f64_in("chi2_dof", f.chi2_dof, &units::CHI2_DOF)?;
    g.set_u64_in("dof", f.dof, &units::DOF)?;
    g.set_bool("converged", f.converged)?;
    g.set_strs("notes", &f.notes)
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
        notes: g.get_strs("notes")?,
    })
}

/// Writes the columns of a table of rows, one 1-D dataset per field (the writing side of
/// [`Table`]): each column is one line of its name, its field and its quantity, in the order the
/// file lays them out.
pub(crate) struct Columns<'a, R> {
    g: &'a H5Group,
    rows: &'a [R],
}

impl<'a, R> Columns<'a, R> {
    pub(crate) fn new(g: &'a H5Group, rows: &'a [R]) -> Self {
        Self { g, rows }
    }

    pub(crate) fn f64s(&self, name: &str, field: impl Fn(&R) -> f64, q: &Quantity) -> Result<(), H5Error> {
        self.g.write_f64s_in(name, &self.rows.iter().map(field).collect::<Vec<_>>(), q)
    }

    pub(crate) fn u64s(&self, name: &str, field: impl Fn(&R) -> u64, q: &Quantity) -> Result<(), H5Error> {
        self.g.write_u64s_in(name, &self.rows.iter().map(field).collect::<Vec<_>>(), q)
    }

    pub(crate) fn bools(&self, name: &str, field: impl Fn(&R) -> bool, q: &Quantity) -> Result<(), H5Error> {
        self.g.write_bools_in(name, &self.rows.iter().map(field).collect::<Vec<_>>(), q)
    }
}

fn write_fire_columns<R>(t: &Columns<'_, R>, fire: impl Fn(&R) -> &FireSummary) -> Result<(), H5Error> {
    t.u64s("fire_iterations", |r| fire(r).iterations, &units::FIRE_ITERATIONS)?;
    t.f64s("fire_max_force", |r| fire(r).max_force, &units::FIRE_MAX_FORCE)?;
    t.f64s("fire_energy", |r| fire(r).energy, &units::FIRE_ENERGY)?;
    t.bools("fire_converged", |r| fire(r).converged, &units::FIRE_CONVERGED)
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
    let t = Columns::new(g, rows);
    t.u64s("block", |r| r.block.into(), &units::BLOCK)?;
    t.f64s("max_displacement", |r| r.max_displacement, &units::MAX_DISPLACEMENT)?;
    t.f64s("rms_displacement", |r| r.rms_displacement, &units::RMS_DISPLACEMENT)?;
    write_activity_columns(g, rows.iter().map(|r| r.activity.as_ref()))?;
    write_fire_columns(&t, |r| &r.fire)?;
    g.make_scale("block")?;
    g.attach_scale_to_all("block", &[])
}

fn read_training(g: &H5Group, file: &Path) -> Result<Vec<TrainRecord>, LayoutError> {
    let mut t = Table::new(g, file);
    let block = t.u32s("block")?;
    let maxd = t.f64s("max_displacement")?;
    let rms = t.f64s("rms_displacement")?;
    let fire = read_fire_columns(&mut t)?;
    let activity = read_activity_columns(g, block.len(), file)?;
    Ok((0..block.len())
        .map(|i| TrainRecord {
            block: block[i],
            max_displacement: maxd[i],
            rms_displacement: rms[i],
            activity: activity[i].clone(),
            fire: fire[i],
        })
        .collect())
}

fn write_periods(g: &H5Group, rows: &[PeriodRecord]) -> Result<(), H5Error> {
    let t = Columns::new(g, rows);
    t.u64s("period", |r| r.period.into(), &units::PERIOD)?;
    t.u64s("min_inner_contacts", |r| r.min_inner_contacts.into(), &units::MIN_INNER_CONTACTS)?;
    t.u64s("max_inner_contacts", |r| r.max_inner_contacts.into(), &units::MAX_INNER_CONTACTS)?;
    t.f64s("min_inner_force", |r| r.min_inner_force, &units::MIN_INNER_FORCE)?;
    t.f64s("max_inner_force", |r| r.max_inner_force, &units::MAX_INNER_FORCE)?;
    t.f64s("mean_inner_force", |r| r.mean_inner_force, &units::MEAN_INNER_FORCE)?;
    g.make_scale("period")?;
    g.attach_scale_to_all("period", &[])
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
    let t = Columns::new(g, rows);
    t.u64s("snapshot", |r| r.snapshot.into(), &units::SNAPSHOT)?;
    t.u64s("measure_step", |r| r.measure_step, &units::MEASURE_STEP)?;
    t.f64s("drive_phase", |r| r.drive_phase, &units::DRIVE_PHASE)?;
    t.f64s("max_distance", |r| r.max_distance, &units::MAX_DISTANCE)?;
    t.f64s("rms_distance", |r| r.rms_distance, &units::RMS_DISTANCE)?;
    write_activity_columns(g, rows.iter().map(|r| r.activity.as_ref()))?;
    write_fire_columns(&t, |r| &r.fire)?;
    g.make_scale("snapshot")?;
    g.attach_scale_to_all("snapshot", &[])
}

fn read_stationarity(g: &H5Group, file: &Path) -> Result<Vec<StationarityRecord>, LayoutError> {
    let mut t = Table::new(g, file);
    let snapshot = t.u32s("snapshot")?;
    let step = t.u64s("measure_step")?;
    let phase = t.f64s("drive_phase")?;
    let maxd = t.f64s("max_distance")?;
    let rms = t.f64s("rms_distance")?;
    let fire = read_fire_columns(&mut t)?;
    let activity = read_activity_columns(g, snapshot.len(), file)?;
    Ok((0..snapshot.len())
        .map(|i| StationarityRecord {
            snapshot: snapshot[i],
            measure_step: step[i],
            drive_phase: phase[i],
            max_distance: maxd[i],
            rms_distance: rms[i],
            activity: activity[i].clone(),
            fire: fire[i],
        })
        .collect())
}

fn write_stroboscopic(g: &H5Group, rows: &[StroboscopicRecord]) -> Result<(), H5Error> {
    let t = Columns::new(g, rows);
    t.u64s("period", |r| r.period.into(), &units::PERIOD)?;
    t.u64s("measure_step", |r| r.measure_step, &units::MEASURE_STEP)?;
    t.f64s("max_distance", |r| r.max_distance, &units::STROBE_MAX_DISTANCE)?;
    t.f64s("rms_distance", |r| r.rms_distance, &units::STROBE_RMS_DISTANCE)?;
    write_activity_columns(g, rows.iter().map(|r| r.activity.as_ref()))?;
    g.make_scale("period")?;
    g.attach_scale_to_all("period", &[])
}

fn read_stroboscopic(g: &H5Group, file: &Path) -> Result<Vec<StroboscopicRecord>, LayoutError> {
    let mut t = Table::new(g, file);
    let period = t.u32s("period")?;
    let step = t.u64s("measure_step")?;
    let maxd = t.f64s("max_distance")?;
    let rms = t.f64s("rms_distance")?;
    let activity = read_activity_columns(g, period.len(), file)?;
    Ok((0..period.len())
        .map(|i| StroboscopicRecord {
            period: period[i],
            measure_step: step[i],
            max_distance: maxd[i],
            rms_distance: rms[i],
            activity: activity[i].clone(),
        })
        .collect())
}
