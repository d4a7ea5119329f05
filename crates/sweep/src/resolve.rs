//! From the sweep's resolved parameters to the libraries' own parameter structs: the
//! simulator's packing and force-field parameters, the moduli measurement, the task spec.
//! The simulator never sees TOML; this is the only place the two vocabularies meet.

use kappa_moduli::{AnnulusSummary, MeasureParams, Moduli, affine_moduli, annulus_summary, measure_moduli, random_packing};
use kappa_protocol::TaskSpec;
use kappa_sim::{FireParams, PackingParams, SimParams, WallModel};
use kappa_store::packing_file::UnitsRecord;

use crate::expand::{PackingTask, ProtocolTask};
use crate::schema::{Analysis, Execution, SoundSpeed, System, Units, WallModelName};

/// The simulator's force field for `[system]`; `dt` is filled in later when `system.dt` is
/// absent (it depends on the packing).
pub fn sim_params(system: &System) -> SimParams {
    SimParams {
        kn: system.kn,
        gamma_n: system.gamma_n,
        nu: system.nu,
        wall_model: match system.wall_model {
            WallModelName::Lammps => WallModel::Lammps,
            WallModelName::Geometric => WallModel::Geometric,
        },
        limit_damping: system.limit_damping,
        dt: system.dt.unwrap_or(SimParams::default().dt),
        ..SimParams::default()
    }
}

/// The simulator's packing preparation for a packing task.
pub fn packing_params(task: &PackingTask) -> PackingParams {
    let s = &task.system;
    PackingParams {
        r_in: s.r0,
        radius_small: s.radius_small,
        radius_large: s.radius_large,
        mass: s.mass,
        phi_start: task.packing.start_phi,
        phi_step: task.packing.phi_step,
        ftol_final: task.packing.force_tolerance,
        ..PackingParams::new(s.n as usize, s.phi, task.seed)
    }
}

/// Measures (or takes from the override) the sound speed of a packing task's material.
pub fn units(task: &PackingTask) -> Result<UnitsRecord, kappa_moduli::ModuliError> {
    units_of(&task.system, &task.units, task.seed)
}

/// Boxes drawn at most for one packing's moduli before its measurement is refused.
pub const MODULI_BOX_DRAWS: u64 = 4;

/// Seed of the `draw`-th moduli box of the packing seed `seed` (draw 0 is the first box, the
/// one every packing measured before boxes were redrawn).
pub fn moduli_box_seed(seed: u64, draw: u64) -> u64 {
    (seed ^ 0x4d4f_4455_4c49_0000).wrapping_add(draw << 40)
}

/// [`units`] of a packing's `[system]`, `[units]` and seed, as stored with it.
pub fn units_of(system: &System, units: &Units, seed: u64) -> Result<UnitsRecord, kappa_moduli::ModuliError> {
    if let SoundSpeed::Value(c_d) = units.c_d {
        let unmeasured = Moduli {
            lambda: f64::NAN,
            mu: f64::NAN,
            bulk: f64::NAN,
            pressure: f64::NAN,
            density: f64::NAN,
            c_d,
            shear_anisotropy: f64::NAN,
        };
        return Ok(UnitsRecord::with_relaxed("override", unmeasured));
    }
    let params = MeasureParams {
        strain: units.moduli_strain,
        ..MeasureParams::default()
    };
    // The box's own seed stream, apart from the annulus packing's. A 2000-disk box can be
    // unstable under one strain mode near jamming (a non-positive or one-sided modulus), or fail
    // to relax within FIRE's cap near close packing: that box is a finite-size draw, not the
    // material, so the next boxes of the stream are measured, up to MODULI_BOX_DRAWS in all
    // (docs/physics.md §5). Deterministic, so resumes agree.
    let mut draw = 0;
    let (m, disks) = loop {
        let mut disks = random_packing(
            units.moduli_n as usize,
            system.phi,
            (system.radius_small, system.radius_large),
            system.kn,
            moduli_box_seed(seed, draw),
        )?;
        match measure_moduli(&mut disks, &params) {
            Ok(m) => break (m, disks),
            Err(kappa_moduli::ModuliError::NotLinear { .. } | kappa_moduli::ModuliError::NotRelaxed { .. }) if draw + 1 < MODULI_BOX_DRAWS => draw += 1,
            Err(e) => return Err(e),
        }
    };
    // The disks are at the relaxed reference state: the affine moduli are of the same state.
    let a = affine_moduli(&disks)?;
    // Masses other than 1 scale the density.
    let density = m.density * system.mass;
    let relaxed = Moduli {
        density,
        c_d: ((m.lambda + 2.0 * m.mu) / density).sqrt(),
        ..m
    };
    Ok(UnitsRecord {
        affine: Some(Moduli::from_lame(a.lambda, a.mu, a.pressure, density, a.shear_anisotropy)),
        ..UnitsRecord::with_relaxed("measured", relaxed)
    })
}

/// The annulus' static moduli of a prepared packing (`[units] annulus`), with the packing
/// tolerance's FIRE and the time step the tasks use.
pub fn annulus_units(task: &PackingTask, state: &kappa_sim::State, dt_max: f64) -> Result<AnnulusSummary, kappa_moduli::ModuliError> {
    let sim = SimParams {
        dt: dt_max,
        ..sim_params(&task.system)
    };
    let fire = FireParams {
        ftol: task.packing.force_tolerance,
        ..FireParams::default()
    };
    annulus_summary(state.clone(), &sim, task.units.annulus_inflate, &fire)
}

/// The force field and minimizer of a protocol task, dynamic or static: `[system]` at its
/// packing's time step `dt_max`, and FIRE to the packing's force tolerance with the
/// protocol's round-off factor.
pub fn task_physics(task: &ProtocolTask, dt_max: f64) -> (SimParams, FireParams) {
    let p = &task.params;
    let sim = SimParams {
        dt: dt_max,
        ..sim_params(&p.system)
    };
    let fire = FireParams {
        ftol: p.packing.force_tolerance,
        round_off_factor: p.protocol.fire_round_off,
        plateau_checks: p.protocol.fire_plateau_checks,
        ..FireParams::default()
    };
    (sim, fire)
}

/// The protocol task's spec, given its packing's `c_d` and largest stable time step.
pub fn task_spec(task: &ProtocolTask, c_d: f64, dt_max: f64, execution: &Execution) -> TaskSpec {
    let (sim, fire) = task_physics(task, dt_max);
    let a = &task.params.analysis;
    TaskSpec {
        task_id: task.id.clone(),
        seed: task.seed,
        omega: task.omega,
        c_d,
        sim,
        protocol: task.params.protocol.clone(),
        bands: a.bands as usize,
        models: a.models.clone(),
        eps: a.eps,
        fit_eps: a.fit_eps,
        free_deltas: a.free_deltas,
        fire,
        checkpoint_every: execution.checkpoint_every,
    }
}

/// The sound speed \[length/time\] a task takes under the convention `c_d`, from its
/// packing's stored moduli.
pub fn c_d_for(units: &UnitsRecord, c_d: SoundSpeed) -> Result<f64, String> {
    match c_d {
        SoundSpeed::Value(v) => Ok(v),
        SoundSpeed::Relaxed if let Some(c_d) = units.relaxed_c_d() => Ok(c_d),
        SoundSpeed::Affine => units.affine_c_d().ok_or_else(|| {
            "[units] c_d = \"affine\", but this packing holds no affine moduli (stored before they were measured): run `kappa moduli --add-affine RESULTS_DIR`".to_owned()
        }),
        SoundSpeed::Annulus => units
            .annulus_c_d()
            .ok_or_else(|| "[units] c_d = \"annulus\", but this packing holds no annulus moduli".to_owned()),
        SoundSpeed::Relaxed => Err(format!("[units] c_d = \"relaxed\", but this packing's c_d is {} ({})", units.c_d, units.source)),
    }
}

/// The settings of a task's fits under `[analysis]`.
pub fn fit_settings(a: &Analysis) -> kappa_analysis::FitSettings {
    kappa_analysis::FitSettings {
        eps: a.eps,
        fit_eps: a.fit_eps,
        free_deltas: a.free_deltas,
    }
}

/// The static experiment of a static task, given its packing's time step: the simulator's
/// parameters and the experiment's settings (its inflation, bands, [`task_physics`]' FIRE,
/// and a threshold of a tenth of the small radius, `kappa_analysis::ACTIVITY_THRESHOLD_RADII`).
pub fn static_params(task: &ProtocolTask, dt_max: f64) -> (SimParams, kappa_protocol::StaticParams) {
    let p = &task.params;
    let (sim, fire) = task_physics(task, dt_max);
    let params = kappa_protocol::StaticParams {
        inflate: p.protocol.inflate,
        bands: p.analysis.bands as usize,
        activity_threshold: kappa_analysis::ACTIVITY_THRESHOLD_RADII * p.system.radius_small,
        fire,
    };
    (sim, params)
}
