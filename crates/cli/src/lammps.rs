//! `kappa lammps export|forces|run`: a packing and a deck for LAMMPS, and kappa's forces and
//! drives of any LAMMPS data file, printed as LAMMPS would dump them.

use std::path::PathBuf;

use anyhow::Context as _;
use clap::{Args, Subcommand};
use kappa_lammps::{DeckRun, write_export};
use kappa_sim::{OscillatingDrive, PackingParams, PackingReport, Simulation, State, default_time_step, prepare_packing};
use serde::Serialize;

use crate::drive_args::DriveArgs;
use crate::exit::{Fail, Failure, failure};
use crate::force_field::ForceFieldArgs;
use crate::interop::{self, DeckDrive};
use crate::{drive, output, progress};

/// LAMMPS interoperability: export a packing and deck, forces and drives of a data file.
///
/// Data files are atom_style sphere; decks use the syntax of LAMMPS 29 Sep 2021 (Debian's).
#[derive(Args, Debug)]
pub struct LammpsArgs {
    #[command(subcommand)]
    command: LammpsCommand,
}

#[derive(Subcommand, Debug)]
enum LammpsCommand {
    Export(ExportArgs),
    Forces(ForcesArgs),
    Run(RunArgs),
}

/// Prepare a packing and write it as a LAMMPS data file plus an input deck that drives it.
///
/// Writes DIR/state.data (disks at rest, radius = diameter / 2) and DIR/in.kappa, which reads
/// it and drives r_in(t) = r0 - delta sin(Omega t) with the same force field, dumping
/// `id x y vx vy fx fy` to traj.dump. Run it with `cd DIR && lmp -in in.kappa`.
///
/// With --packing, writes a stored packing instead (DIR/state.data only: positions, radii and
/// velocities as stored), for `kappa lammps forces|run`, OVITO or a deck of one's own.
#[derive(Args, Debug)]
struct ExportArgs {
    /// A stored packing: a results directory's packings/<id>/packing.h5 (or its directory).
    #[arg(long, value_name = "P", conflicts_with_all = ["n", "phi", "seed"])]
    packing: Option<PathBuf>,
    /// Number of disks N (bidisperse 50:50, radii 0.5 and 0.7).
    #[arg(long, value_name = "N", required_unless_present = "packing")]
    n: Option<usize>,
    /// Packing fraction phi; fixes r_out = sqrt((a^2 + b^2) N / (2 phi) + r0^2).
    #[arg(long, value_name = "PHI", required_unless_present = "packing")]
    phi: Option<f64>,
    /// Seed of the random placement.
    #[arg(long, value_name = "S", required_unless_present = "packing")]
    seed: Option<u64>,
    /// Directory to write state.data and in.kappa into (created if missing).
    #[arg(long, value_name = "DIR")]
    out: PathBuf,
    /// Inner wall radius at rest r0 [length].
    #[arg(long, default_value_t = 4.0, value_name = "R0")]
    r_in: f64,
    #[command(flatten)]
    drive: DriveArgs,
    /// Number of drive steps the deck runs (0: one force evaluation, `run 0`).
    #[arg(long, default_value_t = 1000, value_name = "S")]
    steps: u64,
    /// Dump interval of the deck [steps] (the dump has step 0 and every this many steps).
    #[arg(long, default_value_t = 100, value_name = "K")]
    dump_every: u64,
    #[command(flatten)]
    force_field: ForceFieldArgs,
    /// Print the summary as JSON.
    #[arg(long)]
    json: bool,
}

#[derive(Args, Debug)]
struct StateArgs {
    /// LAMMPS data file (atom_style sphere; radius = diameter / 2, every mass set to 1).
    #[arg(long, value_name = "FILE")]
    data: PathBuf,
    /// Inner wall radius r_in [length] (its rest radius, at t = 0, for `run`).
    #[arg(long, value_name = "R")]
    r_in: f64,
    /// Outer wall radius r_out [length].
    #[arg(long, value_name = "R")]
    r_out: f64,
    /// Write the table to FILE instead of stdout.
    #[arg(long, value_name = "FILE")]
    out: Option<PathBuf>,
    #[command(flatten)]
    force_field: ForceFieldArgs,
}

/// Per-disk forces of a data file's state (walls and damping included), as LAMMPS's step-0 dump.
///
/// Prints `id x y vx vy fx fy`, tab-separated, one line per disk sorted by id, every float with
/// 17 significant digits. The damping sees the data file's velocities (zero without a
/// Velocities section); every mass is 1.
#[derive(Args, Debug)]
struct ForcesArgs {
    #[command(flatten)]
    state: StateArgs,
}

/// Drive the inner wall of a data file's state for S steps; print the final per-disk table.
///
/// Drives r_in(t) = r_in - delta sin(Omega t), t = step * dt, starting at t = 0 from the data
/// file's positions and velocities (zero without a Velocities section), as LAMMPS does reading
/// the same file. Prints `id x y vx vy fx fy` like `forces`; the forces are those of the last
/// force evaluation, as in a LAMMPS dump at that step.
#[derive(Args, Debug)]
struct RunArgs {
    #[command(flatten)]
    state: StateArgs,
    /// Drive amplitude delta [length].
    #[arg(long, value_name = "D")]
    delta: f64,
    /// Physical angular frequency Omega of the drive [1/time]; period 2 pi / Omega.
    #[arg(long, value_name = "W")]
    omega_phys: f64,
    /// Time step [time].
    #[arg(long, value_name = "DT")]
    dt: f64,
    /// Number of time steps.
    #[arg(long, value_name = "S")]
    steps: u64,
}

/// Runs a `kappa lammps` subcommand.
pub fn run(args: &LammpsArgs) -> anyhow::Result<()> {
    match &args.command {
        LammpsCommand::Export(a) => export(a),
        LammpsCommand::Forces(a) => forces(a),
        LammpsCommand::Run(a) => drive_data(a),
    }
}

/// What `export` wrote.
#[derive(Serialize)]
struct ExportSummary {
    dir: PathBuf,
    data: PathBuf,
    deck: PathBuf,
    n: usize,
    phi: f64,
    seed: u64,
    r_in: f64,
    r_out: f64,
    dt: f64,
    delta: f64,
    omega_phys: f64,
    period: f64,
    steps: u64,
    dump_every: u64,
    packing: PackingReport,
}

/// What `export --packing` wrote.
#[derive(Serialize)]
struct PackingExportSummary {
    data: PathBuf,
    packing: PathBuf,
    packing_id: String,
    seed: u64,
    n: usize,
    r_in: f64,
    r_out: f64,
}

/// What `export --packing` prints.
impl std::fmt::Display for PackingExportSummary {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let s = self;
        write!(
            f,
            "wrote {} from {} (packing {}, seed {}, N = {}, r_in = {}, r_out = {:.17})\n\
             its forces: kappa lammps forces --data {} --r-in {} --r-out {:.17}\n",
            s.data.display(),
            s.packing.display(),
            s.packing_id,
            s.seed,
            s.n,
            s.r_in,
            s.r_out,
            s.data.display(),
            s.r_in,
            s.r_out
        )
    }
}

/// What `export` prints.
impl std::fmt::Display for ExportSummary {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let s = self;
        let c = &s.packing.contacts;
        write!(
            f,
            "wrote {} and {}\n\
             packing: N = {}, phi = {}, seed {}, r_in = {}, r_out = {:.17}\n\
             contacts: mean {:.4}, {} rattlers, mean over non-rattlers {:.4}, isostaticity {:.4}\n\
             deck: dt = {:e}, delta = {}, Omega = {} (period {}), {} steps, dump every {}\n\
             run it with: cd {} && lmp -in in.kappa\n",
            s.data.display(),
            s.deck.display(),
            s.n,
            s.phi,
            s.seed,
            s.r_in,
            s.r_out,
            c.mean_contacts,
            c.rattlers,
            c.mean_contacts_non_rattlers,
            c.isostaticity,
            s.dt,
            s.delta,
            s.omega_phys,
            s.period,
            s.steps,
            s.dump_every,
            s.dir.display(),
        )
    }
}

/// Prints what an export wrote: its JSON with `--json`, else its text.
fn print_summary(s: &(impl Serialize + std::fmt::Display), json: bool) -> anyhow::Result<()> {
    if json { output::print_json(s) } else { output::print(&s.to_string()) }
}

/// `export --packing`: a stored packing's disks as DIR/state.data.
fn export_stored(path: &std::path::Path, a: &ExportArgs) -> anyhow::Result<()> {
    let file = if path.is_dir() { path.join("packing.h5") } else { path.to_owned() };
    if !file.is_file() {
        return Err(failure(
            Failure::Input,
            format!(
                "{}: no such packing file (give packings/<id>/packing.h5 of a results directory)",
                file.display()
            ),
        ));
    }
    let (packing, _provenance, _params) = kappa_store::read_packing(&file).fail(Failure::Input, format!("cannot read packing {}", file.display()))?;
    let state = &packing.state;
    let title = format!("kappa stored packing {} seed={} N={}", packing.id, packing.seed, state.len());
    let data = interop::data_file_of(state, &title)?;
    std::fs::create_dir_all(&a.out).fail(Failure::Output, format!("cannot create {}", a.out.display()))?;
    let out = a.out.join(kappa_lammps::deck::EXPORT_DATA_FILE);
    data.write(&out).fail(Failure::Output, format!("cannot write {}", out.display()))?;
    let s = PackingExportSummary {
        data: out,
        packing: file,
        packing_id: packing.id.clone(),
        seed: packing.seed,
        n: state.len(),
        r_in: state.r_in,
        r_out: state.r_out,
    };
    print_summary(&s, a.json)
}

fn export(a: &ExportArgs) -> anyhow::Result<()> {
    let (n, phi, seed) = match (&a.packing, a.n, a.phi, a.seed) {
        (Some(p), ..) => return export_stored(p, a),
        (None, Some(n), Some(phi), Some(seed)) => (n, phi, seed),
        _ => return Err(failure(Failure::Usage, "give --n, --phi and --seed, or --packing")),
    };
    if a.dump_every == 0 {
        return Err(failure(Failure::Usage, "--dump-every must be at least 1"));
    }
    if !(a.drive.omega_phys.is_finite() && a.drive.omega_phys > 0.0) {
        return Err(failure(
            Failure::Usage,
            format!("--omega-phys = {}: must be finite and > 0", a.drive.omega_phys),
        ));
    }
    let mut pp = PackingParams::new(n, phi, seed);
    pp.r_in = a.r_in;
    let params = a.force_field.params(kappa_sim::SimParams::default().dt);
    let (mut state, report) = progress::with_spinner(&format!("preparing a packing of {} disks at phi = {}", n, phi), || {
        prepare_packing(&pp, &params)
    })
    .with_context(|| format!("cannot prepare a packing of N = {} disks at phi = {}", n, phi))?;
    // The deck drives from rest, as the paper's runs start.
    state.zero_velocities();
    let dt = resolve_dt(&state, &params, a.drive.dt)?;
    let params = kappa_sim::SimParams { dt, ..params };
    let period = a.drive.period();
    let run = if a.steps == 0 {
        DeckRun::ForcesOnly
    } else {
        DeckRun::Drive {
            steps: a.steps,
            dump_every: a.dump_every,
        }
    };
    let deck = interop::deck_of(
        &params,
        state.r_out,
        DeckDrive {
            r_in0: state.r_in,
            delta: a.drive.delta,
            period,
        },
        run,
    );
    let data = interop::data_file_of(&state, &format!("kappa packing N={} phi={} seed={}", n, phi, seed))?;
    let paths = write_export(&a.out, &data, &deck).fail(Failure::Output, format!("cannot export to {}", a.out.display()))?;
    let s = ExportSummary {
        dir: a.out.clone(),
        data: paths.data,
        deck: paths.deck,
        n,
        phi,
        seed,
        r_in: state.r_in,
        r_out: state.r_out,
        dt,
        delta: a.drive.delta,
        omega_phys: a.drive.omega_phys,
        period,
        steps: a.steps,
        dump_every: a.dump_every,
        packing: report,
    };
    print_summary(&s, a.json)
}

/// `--dt` checked against the state's stability limit, or the state's default time step.
fn resolve_dt(state: &State, params: &kappa_sim::SimParams, dt: Option<f64>) -> anyhow::Result<f64> {
    let probe = Simulation::new(state.clone(), params.clone()).fail(Failure::Compute, "the prepared packing is not a valid simulation")?;
    match dt {
        None => Ok(default_time_step(&probe)),
        Some(dt) => {
            kappa_sim::check_time_step(&probe, dt).fail(Failure::Usage, format!("--dt {dt} cannot be used on this packing"))?;
            Ok(dt)
        }
    }
}

fn load(s: &StateArgs, dt: f64) -> anyhow::Result<Simulation> {
    let data = interop::read_data(&s.data)?;
    let state = interop::state_from_data(&data, &s.data, s.r_in, s.r_out)?;
    Simulation::new(state, s.force_field.params(dt)).fail(Failure::Usage, format!("cannot simulate the state of {}", s.data.display()))
}

fn write_table(s: &StateArgs, state: &State) -> anyhow::Result<()> {
    let mut w = output::sink(s.out.as_deref())?;
    let name = s.out.as_ref().map_or_else(|| "stdout".into(), |p| p.display().to_string());
    interop::table_of(state)
        .write_to(&mut w)
        .fail(Failure::Output, format!("cannot write {name}"))?;
    output::finish(w, s.out.as_deref())
}

fn forces(a: &ForcesArgs) -> anyhow::Result<()> {
    // No step is taken, so the time step only has to pass the stability check.
    let mut sim = load(&a.state, 1e-12)?;
    sim.setup_forces().fail(Failure::Compute, "cannot compute the forces")?;
    write_table(&a.state, sim.state())
}

fn drive_data(a: &RunArgs) -> anyhow::Result<()> {
    let mut sim = load(&a.state, a.dt)?;
    let drive = OscillatingDrive::from_angular_frequency(a.state.r_in, a.delta, a.omega_phys, a.dt, 0)
        .fail(Failure::Usage, "invalid drive (--r-in, --delta, --omega-phys, --dt)")?;
    if a.state.r_in + a.delta.abs() >= a.state.r_out {
        return Err(failure(
            Failure::Usage,
            format!("--r-in {} + |--delta {}| must stay below --r-out {}", a.state.r_in, a.delta, a.state.r_out),
        ));
    }
    sim.setup_forces().fail(Failure::Compute, "cannot compute the initial forces")?;
    drive::drive(&mut sim, &drive, a.steps, None)?;
    write_table(&a.state, sim.state())
}
