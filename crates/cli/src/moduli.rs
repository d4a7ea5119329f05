//! `kappa moduli`: the material's moduli measured in the annulus itself (docs/physics.md §5, second
//! method; `kappa_moduli::annulus`), next to the periodic-box values the sweep uses.

use std::path::{Path, PathBuf};

use clap::{Args, ValueEnum};
use kappa_moduli::{
    AnnulusFit, AnnulusModuli, AnnulusParams, AnnulusSummary, Difference, MeasureParams, Moduli, ModuliError, affine_moduli, inflate, measure_annulus,
    measure_moduli, random_packing,
};
use kappa_sim::{FireParams, PackingParams, SimParams, Simulation, State, WallModel, default_time_step, prepare_packing};
use kappa_store::read_packing;
use serde::Serialize;

use crate::exit::{Fail, Failure, failure};
use crate::{output, progress};

/// Moduli lambda, mu and c_d measured in the annulus: a small static extra inflation.
///
/// Takes a packing (prepared with --n, --phi, --seed, or read from a store's packing.h5 with
/// --packing), inflates the inner wall by --inflate and minimizes (the protocol's first
/// equilibrium), then moves the inner wall by +-epsilon, minimizes again, and per radial band
/// of reference radius measures the mean radial displacement u_r [length] and the incremental
/// virial stresses sigma_rr, sigma_tt [force/length, tension positive]. Fits u_r = A r + B/r,
/// then (sigma_rr + sigma_tt)/2 = 2 (lambda + mu) A and (sigma_tt - sigma_rr)/2 = 2 mu B / r^2
/// over the whole annulus, without the two wall bands, and in windows of bands; prints them
/// with c_d = sqrt((lambda + 2 mu) / rho) [length/time] next to the periodic-box moduli (the
/// packing file's /moduli, or measured with --measure-box).
#[derive(Args, Debug)]
pub struct ModuliArgs {
    /// A store's packing file (results/<sweep>/packings/<id>/packing.h5); its force field and
    /// box moduli are used. Without it a packing is prepared from --n, --phi, --seed.
    #[arg(long, value_name = "FILE", conflicts_with_all = ["n", "phi", "seed"])]
    packing: Option<PathBuf>,
    /// Number of disks N of a prepared packing (bidisperse 50:50, radii 0.5 and 0.7).
    #[arg(long, default_value_t = 1000, value_name = "N")]
    n: usize,
    /// Packing fraction phi of a prepared packing.
    #[arg(long, default_value_t = 0.88, value_name = "PHI", allow_negative_numbers = true)]
    phi: f64,
    /// Seed of a prepared packing (and of its box, as the sweep derives it).
    #[arg(long, default_value_t = 0, value_name = "S")]
    seed: u64,
    /// Static inflation Delta of the inner wall before the measurement [length] (the protocol's).
    #[arg(long, default_value_t = 0.5, value_name = "D", allow_negative_numbers = true)]
    inflate: f64,
    /// Extra inflation epsilon of the measurement [length].
    #[arg(long, default_value_t = 1e-3, value_name = "E", allow_negative_numbers = true)]
    epsilon: f64,
    /// Number of equal-width radial bands from r_in to r_out.
    #[arg(long, default_value_t = 20, value_name = "B")]
    bands: usize,
    /// Bands per window of the local fits (lambda, mu as functions of r).
    #[arg(long, default_value_t = 4, value_name = "W")]
    window_bands: usize,
    /// How the response is differenced: central (+-epsilon) or forward (+epsilon only).
    #[arg(long, value_enum, default_value_t = DifferenceArg::Central)]
    difference: DifferenceArg,
    /// FIRE force tolerance of every minimization [force].
    #[arg(long, default_value_t = 1e-10, value_name = "F")]
    ftol: f64,
    /// Repeat the measurement at epsilon/2 and 2 epsilon (linearity check).
    #[arg(long)]
    linearity: bool,
    /// Measure the periodic-box moduli (strain and relax, as the sweep does) instead of, or
    /// without, a packing file's /moduli.
    #[arg(long)]
    measure_box: bool,
    /// Also measure a periodic box dilated to the annulus' pressure (away from the walls).
    #[arg(long)]
    box_at_pressure: bool,
    /// Disks in the periodic box.
    #[arg(long, default_value_t = 2000, value_name = "N")]
    box_n: usize,
    /// Rayon threads of the force pass (results are bitwise the same for any count).
    #[arg(long, default_value_t = 1, value_name = "T")]
    threads: usize,
    /// Skip the annulus measurement: print only the periodic-box moduli (relaxed and affine).
    #[arg(long, conflicts_with_all = ["box_at_pressure", "linearity"])]
    no_annulus: bool,
    /// Add the affine moduli to every packing of the results directory DIR stored without
    /// them (regenerates each packing's box from its seed, checks that the relaxed moduli come
    /// out as stored, and rewrites packing.h5 atomically; packings that have them are left
    /// alone). Nothing else is measured.
    #[arg(long, value_name = "DIR", conflicts_with_all = ["packing", "measure_box", "box_at_pressure", "linearity", "no_annulus"])]
    add_affine: Option<PathBuf>,
    /// Add the annulus' static moduli (after --inflate) to every packing of the results
    /// directory DIR stored without them, as `[units] annulus = true` would have (rewrites
    /// packing.h5 atomically; packings that have them are left alone).
    #[arg(long, value_name = "DIR", conflicts_with_all = ["packing", "measure_box", "box_at_pressure", "linearity", "no_annulus", "add_affine"])]
    add_annulus: Option<PathBuf>,
    /// Print JSON: one object with `relaxed`, `affine`, `annulus` and `box_at_pressure` (each
    /// with lambda, mu, c_d; null when not available or not measured), then the annulus
    /// measurement in detail.
    #[arg(long)]
    json: bool,
}

/// `--difference`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
enum DifferenceArg {
    Central,
    Forward,
}

/// Periodic-box moduli, from a packing file or measured. Flat, as its JSON is; [`BoxModuli::of`]
/// is where a `Moduli` is copied in.
#[derive(Debug, Clone, Serialize)]
struct BoxModuli {
    /// `packing file /moduli (measured)`, `measured`, ...
    source: String,
    /// Disks in the box (None when read from a file).
    n: Option<usize>,
    /// Packing fraction of the box.
    phi: f64,
    lambda: f64,
    mu: f64,
    bulk: f64,
    pressure: f64,
    density: f64,
    c_d: f64,
    shear_anisotropy: f64,
}

impl BoxModuli {
    fn of(m: &Moduli, source: &str, n: usize, phi: f64) -> Self {
        Self {
            source: source.into(),
            n: Some(n),
            phi,
            lambda: m.lambda,
            mu: m.mu,
            bulk: m.bulk,
            pressure: m.pressure,
            density: m.density,
            c_d: m.c_d,
            shear_anisotropy: m.shear_anisotropy,
        }
    }
}

/// The packing the measurement starts from.
struct Input {
    description: String,
    /// The annulus packing (absent for the box alone).
    state: Option<State>,
    /// The small and large radii [length].
    radii: (f64, f64),
    sim: SimParams,
    phi: f64,
    seed: u64,
    stored_box: Option<BoxModuli>,
    stored_affine: Option<BoxModuli>,
}

/// JSON output: every sound-speed convention side by side, then the details.
#[derive(Serialize)]
struct Report<'a> {
    input: String,
    inflate: f64,
    /// The periodic box's relaxed (strain-and-relax) moduli: the sweep's default unit.
    relaxed: Option<BoxModuli>,
    /// The same box's affine (Born) moduli.
    affine: Option<BoxModuli>,
    /// The annulus' static moduli (null with --no-annulus).
    annulus: Option<AnnulusSummary>,
    /// A box dilated to the annulus' pressure (with --box-at-pressure).
    box_at_pressure: Option<BoxModuli>,
    /// The annulus measurement in full.
    annulus_measurement: Option<&'a AnnulusModuli>,
    linearity: Vec<&'a AnnulusModuli>,
}

/// Runs `kappa moduli`.
pub fn run(a: &ModuliArgs) -> anyhow::Result<()> {
    if a.threads == 0 {
        return Err(failure(Failure::Usage, "--threads must be at least 1"));
    }
    if !(a.inflate.is_finite() && a.inflate >= 0.0) {
        return Err(failure(Failure::Usage, format!("--inflate {}: must be a finite length >= 0", a.inflate)));
    }
    if !(a.ftol.is_finite() && a.ftol > 0.0) {
        return Err(failure(Failure::Usage, format!("--ftol {}: must be a finite force > 0", a.ftol)));
    }
    if a.box_n < 2 {
        return Err(failure(Failure::Usage, format!("--box-n {}: the box needs at least 2 disks", a.box_n)));
    }
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(a.threads)
        .build()
        .fail(Failure::Usage, format!("cannot start {} threads", a.threads))?;
    pool.install(|| moduli(a))
}

fn moduli(a: &ModuliArgs) -> anyhow::Result<()> {
    if let Some(dir) = &a.add_affine {
        return add_to_store(dir, "affine", kappa_runner::backfill::add_affine);
    }
    if let Some(dir) = &a.add_annulus {
        return add_to_store(dir, "annulus", |p| kappa_runner::backfill::add_annulus(p, a.inflate));
    }
    let params = AnnulusParams {
        epsilon: a.epsilon,
        bands: a.bands,
        window_bands: a.window_bands,
        difference: match a.difference {
            DifferenceArg::Central => Difference::Central,
            DifferenceArg::Forward => Difference::Forward,
        },
        fire: FireParams {
            ftol: a.ftol,
            ..FireParams::default()
        },
    };
    let input = match &a.packing {
        Some(path) => from_file(path)?,
        // The box alone needs no annulus packing: only its composition and force field.
        None if a.no_annulus => box_only(a),
        None => prepared(a)?,
    };
    if a.no_annulus {
        let (relaxed, affine, at_pressure) = box_conventions(a, &input, None)?;
        return report(a, &input, None, &[], relaxed, affine, at_pressure);
    }
    let packing = input.state.clone().expect("the annulus measurement has a packing");
    let mut after = packing.clone();
    after.r_in += a.inflate;
    params
        .check(&after)
        .fail(Failure::Usage, format!("the measurement settings for {}", input.description))?;
    let inflated = progress::with_spinner(&format!("inflating the inner wall by {}", a.inflate), || {
        inflate(packing.clone(), &input.sim, a.inflate, &params.fire)
    });
    let class = inflated.as_ref().err().map_or(Failure::Compute, failure_of);
    let (state, _) = inflated.fail(class, format!("cannot inflate {} by {}", input.description, a.inflate))?;
    let measure = |p: &AnnulusParams| -> anyhow::Result<AnnulusModuli> {
        let r = progress::with_spinner(&format!("annulus response to epsilon = {}", p.epsilon), || {
            measure_annulus(&state, &input.sim, p)
        });
        let class = r.as_ref().err().map_or(Failure::Compute, failure_of);
        r.fail(class, format!("annulus moduli of {} at epsilon = {}", input.description, p.epsilon))
    };
    let main = measure(&params)?;
    let mut linearity = Vec::new();
    if a.linearity {
        for factor in [0.5, 2.0] {
            linearity.push(measure(&AnnulusParams {
                epsilon: factor * a.epsilon,
                ..params.clone()
            })?);
        }
    }
    let target = main.interior.as_ref().unwrap_or(&main.whole).pressure;
    let (relaxed, affine, at_pressure) = box_conventions(a, &input, Some(target))?;
    report(a, &input, Some(&main), &linearity, relaxed, affine, at_pressure)
}

/// The box's relaxed and affine moduli (stored, or measured with --measure-box or without a
/// packing file) and, with --box-at-pressure, a box dilated to the annulus' pressure `target`.
fn box_conventions(a: &ModuliArgs, input: &Input, target: Option<f64>) -> anyhow::Result<(Option<BoxModuli>, Option<BoxModuli>, Option<BoxModuli>)> {
    let radii = input.radii;
    let (mut relaxed, mut affine) = (input.stored_box.clone(), input.stored_affine.clone());
    if a.measure_box || a.packing.is_none() {
        let (r, f) = measure_box(a.box_n, input.phi, radii, input.sim.kn, input.seed, None)?;
        (relaxed, affine) = (Some(r), Some(f));
    }
    let at_pressure = match (a.box_at_pressure, target) {
        (true, Some(p)) => Some(measure_box(a.box_n, input.phi, radii, input.sim.kn, input.seed, Some(p))?.0),
        (_, None) | (false, _) => None,
    };
    Ok((relaxed, affine, at_pressure))
}

fn report(
    a: &ModuliArgs,
    input: &Input,
    main: Option<&AnnulusModuli>,
    linearity: &[AnnulusModuli],
    relaxed: Option<BoxModuli>,
    affine: Option<BoxModuli>,
    box_at_pressure: Option<BoxModuli>,
) -> anyhow::Result<()> {
    if a.json {
        return output::print_json(&Report {
            input: input.description.clone(),
            inflate: a.inflate,
            relaxed,
            affine,
            annulus: main.map(|m| AnnulusSummary::of(m, a.inflate)),
            box_at_pressure,
            annulus_measurement: main,
            linearity: linearity.iter().collect(),
        });
    }
    let boxes: Vec<BoxModuli> = [relaxed, affine, box_at_pressure].into_iter().flatten().collect();
    output::print(&render(&input.description, a.inflate, main, linearity, &boxes))
}

/// `--add-affine DIR` and `--add-annulus DIR`: `add` on every packing file of the store.
fn add_to_store(
    dir: &Path,
    what: &str,
    add: impl Fn(&Path) -> Result<kappa_runner::backfill::Added, kappa_runner::backfill::BackfillError>,
) -> anyhow::Result<()> {
    use kappa_runner::backfill::{self, Added};
    let files = backfill::packing_files(dir).fail(Failure::Input, format!("{}: cannot list its packings", dir.display()))?;
    if files.is_empty() {
        return Err(failure(Failure::Input, format!("{}: no packings/<id>/packing.h5 in it", dir.display())));
    }
    let mut lines = String::new();
    for (k, file) in files.iter().enumerate() {
        let added = progress::with_spinner(&format!("packing {} of {}: {}", k + 1, files.len(), file.display()), || add(file));
        let class = match &added {
            Err(backfill::BackfillError::Layout(_) | backfill::BackfillError::Params { .. }) => Failure::Input,
            _ => Failure::Compute,
        };
        let line = match added.fail(class, format!("cannot add the {what} moduli to {}", file.display()))? {
            Added::Stored { c_d, relaxed, relaxed_drift } => format!(
                "{}: {what} c_d {c_d:.4}, relaxed {relaxed:.4} (ratio {:.4}{})",
                file.display(),
                c_d / relaxed,
                relaxed_drift.map(|d| format!("; relaxed re-measured within {d:.1e}")).unwrap_or_default()
            ),
            Added::Present => format!("{}: has its {what} moduli already", file.display()),
            Added::Overridden => format!("{}: its c_d was given, not measured: nothing to add", file.display()),
        };
        lines.push_str(&line);
        lines.push('\n');
    }
    output::print(&lines)
}

/// The exit class of a moduli error: settings no measurement can use are usage errors.
fn failure_of(e: &ModuliError) -> Failure {
    match e {
        ModuliError::InvalidParameter { .. } => Failure::Usage,
        _ => Failure::Compute,
    }
}

fn radii(state: &State) -> (f64, f64) {
    let lo = state.radius.iter().copied().fold(f64::INFINITY, f64::min);
    let hi = state.radius.iter().copied().fold(0.0, f64::max);
    (lo, hi)
}

fn prepared(a: &ModuliArgs) -> anyhow::Result<Input> {
    let pp = PackingParams::new(a.n, a.phi, a.seed);
    let base = SimParams::default();
    let (state, _) = progress::with_spinner(&format!("preparing a packing of {} disks at phi = {}", a.n, a.phi), || {
        prepare_packing(&pp, &base)
    })
    .fail(Failure::Compute, format!("cannot prepare a packing of N = {} at phi = {}", a.n, a.phi))?;
    let dt = default_time_step(&Simulation::new(state.clone(), base.clone()).fail(Failure::Compute, "the prepared packing")?);
    Ok(Input {
        description: format!("a packing of N = {}, phi = {}, seed {}", a.n, a.phi, a.seed),
        radii: radii(&state),
        state: Some(state),
        sim: SimParams { dt, ..base },
        phi: a.phi,
        seed: a.seed,
        stored_box: None,
        stored_affine: None,
    })
}

/// The input of `--no-annulus` without a packing file: the paper's disks (radii 0.5 and 0.7,
/// masses 1) and force field, nothing prepared.
fn box_only(a: &ModuliArgs) -> Input {
    let pp = PackingParams::new(a.n, a.phi, a.seed);
    Input {
        description: format!("a periodic box of phi = {}, seed {}", a.phi, a.seed),
        state: None,
        radii: (pp.radius_small, pp.radius_large),
        sim: SimParams::default(),
        phi: a.phi,
        seed: a.seed,
        stored_box: None,
        stored_affine: None,
    }
}

/// The force field of a packing file: its `params_json` (`[system, packing, units]`), the
/// kappa defaults where a key is absent, and `dt_max` as the time step.
fn sim_params_of(params_json: &str, dt_max: f64, path: &Path) -> anyhow::Result<SimParams> {
    let bad = |what: String| failure(Failure::Input, format!("{}: attribute params_json: {what}", path.display()));
    let v: serde_json::Value = serde_json::from_str(params_json).map_err(|e| bad(format!("not JSON ({e})")))?;
    let system = v.get(0).ok_or_else(|| bad("expected an array [system, packing, units]".into()))?;
    let mut sim = SimParams::default();
    let number = |key: &str, default: f64| -> anyhow::Result<f64> {
        match system.get(key) {
            None | Some(serde_json::Value::Null) => Ok(default),
            Some(x) => x.as_f64().ok_or_else(|| bad(format!("system.{key} = {x} is not a number"))),
        }
    };
    sim.kn = number("kn", sim.kn)?;
    sim.gamma_n = number("gamma_n", sim.gamma_n)?;
    sim.nu = number("nu", sim.nu)?;
    if let Some(m) = system.get("wall_model") {
        sim.wall_model = match m.as_str() {
            Some("lammps") => WallModel::Lammps,
            Some("geometric") => WallModel::Geometric,
            _ => return Err(bad(format!("system.wall_model = {m}: expected \"lammps\" or \"geometric\""))),
        };
    }
    if let Some(l) = system.get("limit_damping") {
        sim.limit_damping = l.as_bool().ok_or_else(|| bad(format!("system.limit_damping = {l} is not a boolean")))?;
    }
    if !(dt_max.is_finite() && dt_max > 0.0) {
        return Err(failure(
            Failure::Input,
            format!("{}: attribute dt_max = {dt_max}: expected a time step > 0", path.display()),
        ));
    }
    sim.dt = dt_max;
    Ok(sim)
}

fn from_file(path: &Path) -> anyhow::Result<Input> {
    if !path.is_file() {
        return Err(failure(Failure::Input, format!("{}: no such packing file", path.display())));
    }
    let (packing, _provenance, params_json) = read_packing(path).fail(Failure::Input, format!("cannot read packing {}", path.display()))?;
    let sim = sim_params_of(&params_json, packing.dt_max, path)?;
    packing
        .state
        .validate()
        .fail(Failure::Input, format!("{}: /state is not a valid annulus", path.display()))?;
    let u = &packing.units;
    Ok(Input {
        description: format!(
            "{} (packing {}, seed {}, N = {})",
            path.display(),
            packing.id,
            packing.seed,
            packing.state.len()
        ),
        phi: packing.report.phi,
        seed: packing.seed,
        stored_box: Some(BoxModuli {
            n: None,
            ..BoxModuli::of(&u.relaxed(), &format!("packing file /moduli ({})", u.source), 0, packing.report.phi)
        }),
        stored_affine: u.affine.as_ref().map(|m| BoxModuli {
            n: None,
            ..BoxModuli::of(m, "packing file /moduli/affine", 0, packing.report.phi)
        }),
        radii: radii(&packing.state),
        state: Some(packing.state),
        sim,
    })
}

/// The box the sweep measures for `seed` (same seed stream, strain and tolerance); with
/// `target`, dilated first to that pressure [force/length] by the strain its bulk modulus says.
fn measure_box(n: usize, phi: f64, radii: (f64, f64), kn: f64, seed: u64, target: Option<f64>) -> anyhow::Result<(BoxModuli, BoxModuli)> {
    let what = match target {
        None => format!("periodic box of {n} disks at phi = {phi}"),
        Some(p) => format!("periodic box of {n} disks dilated to P = {p:.3}"),
    };
    let mut disks = random_packing(n, phi, radii, kn, seed ^ 0x4d4f_4455_4c49_0000).fail(Failure::Usage, &what)?;
    let params = MeasureParams::default();
    let affine_of = |disks: &kappa_moduli::PeriodicDisks, source: &str, phi: f64| -> anyhow::Result<BoxModuli> {
        Ok(BoxModuli::of(&affine_moduli(disks).fail(Failure::Compute, &what)?, source, n, phi))
    };
    progress::with_spinner(&format!("moduli of a {what}"), || -> anyhow::Result<(BoxModuli, BoxModuli)> {
        let m = measure_moduli(&mut disks, &params).fail(Failure::Compute, &what)?;
        let Some(p) = target else {
            return Ok((BoxModuli::of(&m, "measured", n, phi), affine_of(&disks, "measured, affine", phi)?));
        };
        let e = -(p - m.pressure) / (2.0 * m.bulk);
        if !(e.is_finite() && e.abs() < 0.05) {
            return Err(failure(Failure::Compute, format!("{what}: the dilation {e} to reach it is not small")));
        }
        disks.deform(e, 0.0, e);
        let m = measure_moduli(&mut disks, &params).fail(Failure::Compute, &what)?;
        let phi = disks.packing_fraction();
        Ok((
            BoxModuli::of(&m, "measured, dilated to the annulus' interior pressure", n, phi),
            affine_of(&disks, "measured, affine, dilated to the annulus' interior pressure", phi)?,
        ))
    })
}

/// Even-to-odd displacement ratio above which the text output says the response was not linear.
const NONLINEAR_NOTE: f64 = 0.05;

fn fit_row(name: &str, f: &AnnulusFit) -> String {
    let d = &f.displacement;
    format!(
        "{name:<10} {:6.2} {:6.2} {:>11.4e} {:>9.1e} {:>11.4e} {:>9.1e} {:>8.1}/{:<3} {:8.1} {:7.1} {:8.1} {:7.1} {:8.1} {:7.1} {:8.3} {:6.3} {:8.2} {:>6.1}/{:<2} {:>6.1}/{:<2}\n",
        f.r_lo,
        f.r_hi,
        d.a,
        d.a_err,
        d.b,
        d.b_err,
        d.chi2,
        d.dof,
        f.bulk,
        f.bulk_err,
        f.mu,
        f.mu_err,
        f.lambda,
        f.lambda_err,
        f.c_d,
        f.c_d_err,
        f.pressure,
        f.chi2_mean,
        f.dof_stress,
        f.chi2_dev,
        f.dof_stress,
    )
}

fn render(input: &str, inflate: f64, m: Option<&AnnulusModuli>, linearity: &[AnnulusModuli], boxes: &[BoxModuli]) -> String {
    let mut s = String::new();
    match m {
        Some(m) => render_annulus(&mut s, input, inflate, m, linearity),
        None => s.push_str(&format!("{input}: periodic-box moduli only (--no-annulus)\n")),
    }
    render_boxes(&mut s, m, boxes);
    s
}

fn render_annulus(s: &mut String, input: &str, inflate: f64, m: &AnnulusModuli, linearity: &[AnnulusModuli]) {
    s.push_str(&format!(
        "annulus: {input}, inflated by {inflate}: N = {}, r_in = {:.4}, r_out = {:.4}, rho = {:.5} [mass/length^2], P = {:.3} [force/length], {} rattlers\n",
        m.n, m.r_in, m.r_out, m.density, m.pressure, m.rattlers
    ));
    let fires: Vec<String> = m
        .perturbed_fire
        .iter()
        .map(|f| format!("{} iterations, max |F| {:.1e}", f.iterations, f.max_force))
        .collect();
    s.push_str(&format!(
        "epsilon = {} [length], {:?} difference; FIRE: reference {} iterations, perturbed {}\n",
        m.epsilon,
        m.difference,
        m.reference_fire.iterations,
        fires.join("; ")
    ));
    s.push_str(&format!(
        "even (nonlinear) part of the displacement / odd part: {:.2e}; rms non-affine u_r / epsilon: {:.3}\n",
        m.nonlinearity, m.nonaffine_rms
    ));
    if m.nonlinearity > NONLINEAR_NOTE {
        s.push_str(&format!(
            "note: the responses to +epsilon and -epsilon differ by more than {NONLINEAR_NOTE} (a rearrangement in one of them); compare --linearity\n"
        ));
    }
    s.push('\n');
    s.push_str("per band (reference radius; u_r [length], stresses [force/length], tension positive; sigma: incremental virial per band area):\n");
    s.push_str(&format!(
        "{:>4} {:>7} {:>7} {:>7} {:>5} {:>11} {:>9} {:>11} {:>11} {:>9} {:>11} {:>9} {:>8} {:>8}\n",
        "band", "r_lo", "r_hi", "<r>", "count", "u_r", "u_r_err", "A r + B/r", "sigma_rr", "err", "sigma_tt", "err", "P0", "u_t/eps"
    ));
    for (k, b) in m.bands.iter().enumerate() {
        s.push_str(&format!(
            "{:>4} {:7.3} {:7.3} {:7.3} {:5} {:>11.4e} {:>9.1e} {:>11.4e} {:>11.4e} {:>9.1e} {:>11.4e} {:>9.1e} {:8.3} {:8.4}\n",
            k,
            b.r_lo,
            b.r_hi,
            b.r,
            b.count,
            b.u_r,
            b.u_r_err,
            m.whole.displacement.u_r(b.r),
            b.sigma_rr,
            b.sigma_rr_err,
            b.sigma_tt,
            b.sigma_tt_err,
            b.pressure(),
            b.u_t / m.epsilon
        ));
    }
    s.push_str(&format!(
        "\nhomogeneous continuum between these walls: A = {:.4e}, B = {:.4e} [length^2]\n",
        m.a_walls, m.b_walls
    ));
    s.push_str("fits (moduli [force/length], c_d [length/time]; errors scaled by sqrt(chi2/dof) when > 1):\n");
    s.push_str(&format!(
        "{:<10} {:>6} {:>6} {:>11} {:>9} {:>11} {:>9} {:>12} {:>8} {:>7} {:>8} {:>7} {:>8} {:>7} {:>8} {:>6} {:>8} {:>9} {:>9}\n",
        "", "r_lo", "r_hi", "A", "err", "B", "err", "chi2/dof u_r", "K", "err", "mu", "err", "lambda", "err", "c_d", "err", "P0", "chi2 mean", "chi2 dev"
    ));
    s.push_str(&fit_row("whole", &m.whole));
    if let Some(f) = &m.interior {
        s.push_str(&fit_row("interior", f));
    }
    for (k, f) in m.windows.iter().enumerate() {
        s.push_str(&fit_row(&format!("window {k}"), f));
    }
    for l in linearity {
        s.push_str(&format!("\nlinearity, epsilon = {}:\n", l.epsilon));
        s.push_str(&fit_row("whole", &l.whole));
        if let Some(f) = &l.interior {
            s.push_str(&fit_row("interior", f));
        }
    }
}

fn render_boxes(s: &mut String, m: Option<&AnnulusModuli>, boxes: &[BoxModuli]) {
    for b in boxes {
        s.push_str(&format!(
            "\nperiodic box ({}{}), phi = {:.4}: lambda = {:.1}, mu = {:.1}, K = {:.1}, P = {:.3}, rho = {:.5}, c_d = {:.3}, shear anisotropy {:.3}\n",
            b.source,
            b.n.map(|n| format!(", {n} disks")).unwrap_or_default(),
            b.phi,
            b.lambda,
            b.mu,
            b.bulk,
            b.pressure,
            b.density,
            b.c_d,
            b.shear_anisotropy
        ));
        let Some(m) = m else { continue };
        let ratio = |f: &AnnulusFit| format!("{:.4} +- {:.4}", f.c_d / b.c_d, f.c_d_err / b.c_d);
        s.push_str(&format!("  c_d annulus / box: whole {}", ratio(&m.whole)));
        if let Some(f) = &m.interior {
            s.push_str(&format!(", interior {}", ratio(f)));
        }
        s.push('\n');
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn force_field_from_a_packing_files_params() {
        let p = Path::new("p.h5");
        let json = r#"[{"n":10000,"phi":0.88,"kn":30000.0,"gamma_n":400.0,"nu":0.5,"wall_model":"geometric","limit_damping":true,"dt":null},{},{}]"#;
        let sim = sim_params_of(json, 9e-4, p).unwrap();
        assert_eq!((sim.kn, sim.gamma_n, sim.nu, sim.dt), (3e4, 400.0, 0.5, 9e-4));
        assert_eq!(sim.wall_model, WallModel::Geometric);
        assert!(sim.limit_damping);
        // Absent keys take kappa's defaults.
        let sim = sim_params_of("[{}]", 1e-3, p).unwrap();
        assert_eq!(
            sim,
            SimParams {
                dt: 1e-3,
                ..SimParams::default()
            }
        );
        for (bad, needle) in [
            ("not json", "not JSON"),
            ("{}", "array"),
            (r#"[{"kn":"x"}]"#, "system.kn"),
            (r#"[{"wall_model":"soft"}]"#, "wall_model"),
        ] {
            let e = format!("{:#}", sim_params_of(bad, 1e-3, p).unwrap_err());
            assert!(e.contains("p.h5") && e.contains(needle), "{bad}: {e}");
        }
        assert!(format!("{:#}", sim_params_of("[{}]", 0.0, p).unwrap_err()).contains("dt_max"));
    }
}
