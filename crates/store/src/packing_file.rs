//! `packings/<packing_id>/packing.h5`: one prepared packing (its state bit for bit), its
//! preparation report and the moduli behind its `c_d`.

use std::path::Path;

use kappa_moduli::{AnnulusSummary, Moduli};
use kappa_protocol::cost::JobCost;
use kappa_sim::{ContactStats, FireReport, PackingReport, State, StopReason};
use serde::{Deserialize, Serialize};

use crate::cost_file::{read_cost, write_cost};
use crate::h5::H5Group;
use crate::layout::{LayoutError, OptionalF64, Provenance, Table, create, invalid, open, read_provenance, write_provenance};
use crate::paths::KIND_PACKING;
use crate::units::{self, Quantity};

/// How `c_d` of a packing was obtained, with the moduli behind it (`/moduli` of
/// `packing.h5`; in two dimensions moduli are force per length).
///
/// The relaxed moduli are [`Moduli`]'s fields kept flat ([`UnitsRecord::relaxed`] gives them
/// as one), because they are `/moduli`'s own attributes and the JSON of `kappa explain`, and
/// NaN when `c_d` was given instead of measured.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct UnitsRecord {
    /// `"measured"` (periodic-box strain-and-relax, `kappa-moduli`) or `"override"`.
    pub source: String,
    /// Lamé `lambda` [force/length] (NaN when overridden).
    pub lambda: f64,
    /// Shear modulus `mu` [force/length] (NaN when overridden).
    pub mu: f64,
    /// Bulk modulus `K = lambda + mu` [force/length] (NaN when overridden).
    pub bulk: f64,
    /// Pressure of the measured box [force/length] (NaN when overridden).
    pub pressure: f64,
    /// Areal mass density `rho` [mass/length^2] (NaN when overridden).
    pub density: f64,
    /// Dilatational speed `c_d` [length/time].
    pub c_d: f64,
    /// Relative difference of the simple- and pure-shear moduli (NaN when overridden).
    pub shear_anisotropy: f64,
    /// The affine (Born) moduli of the same box at the same state, `/moduli/affine` (absent
    /// when overridden, and in packings stored before they were measured: `kappa moduli
    /// --add-affine` adds them).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub affine: Option<Moduli>,
    /// How the affine moduli came to a packing stored without them (`/moduli/affine@added`);
    /// absent when they were measured with the packing.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub affine_added: Option<String>,
    /// The annulus' own static moduli (`/moduli/annulus`), when `[units] annulus` measured them.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub annulus: Option<AnnulusSummary>,
}

impl UnitsRecord {
    /// The record of `source` with the relaxed moduli `m`, and no affine or annulus ones.
    pub fn with_relaxed(source: &str, m: Moduli) -> Self {
        Self {
            source: source.to_owned(),
            lambda: m.lambda,
            mu: m.mu,
            bulk: m.bulk,
            pressure: m.pressure,
            density: m.density,
            c_d: m.c_d,
            shear_anisotropy: m.shear_anisotropy,
            affine: None,
            affine_added: None,
            annulus: None,
        }
    }

    /// The relaxed moduli (NaN but `c_d` when `c_d` was given).
    pub fn relaxed(&self) -> Moduli {
        Moduli {
            lambda: self.lambda,
            mu: self.mu,
            bulk: self.bulk,
            pressure: self.pressure,
            density: self.density,
            c_d: self.c_d,
            shear_anisotropy: self.shear_anisotropy,
        }
    }

    /// The relaxed (measured) `c_d` \[length/time\]; `None` when `c_d` was given, not measured.
    pub fn relaxed_c_d(&self) -> Option<f64> {
        (self.source == "measured").then_some(self.c_d)
    }

    /// The affine moduli's `c_d`, when the packing holds them.
    pub fn affine_c_d(&self) -> Option<f64> {
        self.affine.map(|m| m.c_d)
    }

    /// The annulus' own static `c_d`, when the packing holds it.
    pub fn annulus_c_d(&self) -> Option<f64> {
        self.annulus.map(|a| a.c_d)
    }
}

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
    /// What preparing it and measuring its moduli cost (`/cost`; `None` in packings stored
    /// before costs were kept). Timing, not physics: kept out of every comparison of packings.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub cost: Option<JobCost>,
}

/// Writes a prepared packing to `path` (normally [`crate::paths::packing_path`]) atomically.
///
/// Layout of `packing.h5` (units, as in [`crate::result_file::write_stored_result`], in the
/// file too; `/state` has `id` as its dimension scale):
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
///
/// `/cost` group (absent in packings stored before costs were kept): the phases
/// `preparation` and `moduli` ([`crate::cost_file`]).
pub fn write_packing(path: impl AsRef<Path>, packing: &PackingRecord, provenance: &Provenance, params_json: &str) -> Result<(), LayoutError> {
    let path = path.as_ref();
    let (w, root) = create(path, KIND_PACKING)?;
    root.set_str("packing_id", &packing.id)?;
    root.set_u64_in("seed", packing.seed, &units::SEED)?;
    root.set_f64_in("dt_max", packing.dt_max, &units::DT_MAX)?;
    root.set_str("params_json", params_json)?;
    write_provenance(&root, provenance)?;

    let s = &packing.state;
    let g = root.create_group("state")?;
    g.write_u64s_in("id", &s.id, &units::DISK_ID)?;
    g.write_f64s_in("x", &s.xs().collect::<Vec<_>>(), &units::X)?;
    g.write_f64s_in("y", &s.ys().collect::<Vec<_>>(), &units::Y)?;
    g.write_f64s_in("vx", &s.vxs().collect::<Vec<_>>(), &units::VX)?;
    g.write_f64s_in("vy", &s.vys().collect::<Vec<_>>(), &units::VY)?;
    g.write_f64s_in("fx", &s.fx, &units::FX)?;
    g.write_f64s_in("fy", &s.fy, &units::FY)?;
    g.write_f64s_in("radius", &s.radius, &units::RADIUS)?;
    g.write_f64s_in("mass", &s.masses().collect::<Vec<_>>(), &units::MASS)?;
    // One row per disk: the disk's id is the dimension of every column.
    g.make_scale("id")?;
    g.attach_scale_to_all("id", &[])?;
    g.set_f64_in("r_in", s.r_in, &units::R_IN)?;
    g.set_f64_in("v_in", s.v_in, &units::V_IN)?;
    g.set_f64_in("r_out", s.r_out, &units::R_OUT)?;
    g.set_u64_in("step", s.step, &units::STEP)?;

    let r = &packing.report;
    let g = root.create_group("report")?;
    g.set_u64_in("n", r.n as u64, &units::DISKS)?;
    g.set_f64_in("phi", r.phi, &units::PHI)?;
    g.set_f64_in("r_in", r.r_in, &units::R_IN)?;
    g.set_f64_in("r_out", r.r_out, &units::R_OUT)?;
    g.set_u64_in("seed", r.seed, &units::SEED)?;
    g.set_u64_in("compression_steps", r.compression_steps as u64, &units::COMPRESSION_STEPS)?;
    g.set_u64_in("fire_iterations", r.fire_iterations, &units::FIRE_ITERATIONS)?;
    let f = g.create_group("final_fire")?;
    f.set_u64_in("iterations", r.final_fire.iterations, &units::FIRE_ITERATIONS)?;
    f.set_u64_in("force_evaluations", r.final_fire.force_evaluations, &units::FIRE_FORCE_EVALUATIONS)?;
    f.set_f64_in("max_force", r.final_fire.max_force, &units::FIRE_MAX_FORCE)?;
    f.set_f64_in("energy", r.final_fire.energy, &units::FIRE_ENERGY)?;
    f.set_f64_in(
        "relative_energy_change",
        OptionalF64::to_f64(r.final_fire.relative_energy_change),
        &units::RELATIVE_ENERGY_CHANGE,
    )?;
    f.set_str("reason", stop_reason_name(r.final_fire.reason))?;
    let c = g.create_group("contacts")?;
    c.set_u64_in("disks", r.contacts.disks as u64, &units::DISKS)?;
    c.set_u64_in("pair_contacts", r.contacts.pair_contacts as u64, &units::PAIR_CONTACTS)?;
    c.set_u64_in("inner_wall_contacts", r.contacts.inner_wall_contacts as u64, &units::INNER_WALL_CONTACTS)?;
    c.set_u64_in("outer_wall_contacts", r.contacts.outer_wall_contacts as u64, &units::OUTER_WALL_CONTACTS)?;
    c.set_f64_in("mean_contacts", r.contacts.mean_contacts, &units::MEAN_CONTACTS)?;
    c.set_u64_in("rattlers", r.contacts.rattlers as u64, &units::RATTLERS)?;
    c.set_f64_in(
        "mean_contacts_non_rattlers",
        r.contacts.mean_contacts_non_rattlers,
        &units::MEAN_CONTACTS_NON_RATTLERS,
    )?;
    c.set_f64_in("isostaticity", r.contacts.isostaticity, &units::ISOSTATICITY)?;

    let u = &packing.units;
    let g = root.create_group("moduli")?;
    g.set_str("source", &u.source)?;
    write_moduli(&g, &u.relaxed())?;
    if let Some(a) = &u.affine {
        let affine = g.create_group("affine")?;
        write_moduli(&affine, a)?;
        if let Some(added) = &u.affine_added {
            affine.set_str("added", added)?;
        }
    }
    if let Some(a) = &u.annulus {
        let g = g.create_group("annulus")?;
        g.set_f64_in("inflate", a.inflate, &units::ANNULUS_INFLATE)?;
        g.set_bool("interior", a.interior)?;
        let rows: [(&str, f64, &Quantity); 10] = [
            ("lambda", a.lambda, &units::LAMBDA),
            ("lambda_err", a.lambda_err, &units::LAMBDA_ERR),
            ("mu", a.mu, &units::MU),
            ("mu_err", a.mu_err, &units::MU_ERR),
            ("bulk", a.bulk, &units::BULK),
            ("bulk_err", a.bulk_err, &units::BULK_ERR),
            ("pressure", a.pressure, &units::PRESSURE),
            ("density", a.density, &units::DENSITY),
            ("c_d", a.c_d, &units::C_D),
            ("c_d_err", a.c_d_err, &units::C_D_ERR),
        ];
        for (name, v, q) in rows {
            g.set_f64_in(name, v, q)?;
        }
    }
    if let Some(cost) = &packing.cost {
        write_cost(&root, cost)?;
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
        ..UnitsRecord::with_relaxed(&g.get_str("source")?, read_moduli(&g)?)
    };
    let packing = PackingRecord {
        id: root.get_str("packing_id")?,
        seed: root.get_u64("seed")?,
        state,
        report,
        units,
        dt_max: root.get_f64("dt_max")?,
        cost: read_cost(&root)?,
    };
    Ok((packing, read_provenance(&root)?, root.get_str("params_json")?))
}

/// One set of moduli as attributes: `lambda`, `mu`, `bulk`, `pressure` [force/length],
/// `density` [mass/length^2], `c_d` [length/time], `shear_anisotropy`.
fn write_moduli(g: &H5Group, m: &Moduli) -> Result<(), LayoutError> {
    g.set_f64_in("lambda", m.lambda, &units::LAMBDA)?;
    g.set_f64_in("mu", m.mu, &units::MU)?;
    g.set_f64_in("bulk", m.bulk, &units::BULK)?;
    g.set_f64_in("pressure", m.pressure, &units::PRESSURE)?;
    g.set_f64_in("density", m.density, &units::DENSITY)?;
    g.set_f64_in("c_d", m.c_d, &units::C_D)?;
    g.set_f64_in("shear_anisotropy", m.shear_anisotropy, &units::SHEAR_ANISOTROPY)?;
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
        StopReason::Plateau => "Plateau",
    }
}

fn stop_reason_from_name(name: &str) -> Option<StopReason> {
    Some(match name {
        "ForceTolerance" => StopReason::ForceTolerance,
        "EnergyTolerance" => StopReason::EnergyTolerance,
        "MaxIterations" => StopReason::MaxIterations,
        "Stalled" => StopReason::Stalled,
        "RoundOff" => StopReason::RoundOff,
        "Plateau" => StopReason::Plateau,
        _ => return None,
    })
}
