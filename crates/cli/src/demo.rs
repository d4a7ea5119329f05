//! `kappa demo`: the main job until the sweep engine exists. A packing, its contact statistics,
//! a short drive of the inner wall, and a summary.

use std::time::Instant;

use anyhow::Context as _;
use clap::Args;
use kappa_sim::{OscillatingDrive, PackingParams, SimParams, Simulation, WallLoad, contact_time, prepare_packing};

use crate::drive_args::DriveArgs;
use crate::exit::{Fail, Failure, failure};
use crate::{drive, output, progress};

/// Prepare a packing, print its contact statistics, drive the inner wall briefly, summarize.
///
/// Random placement, compression to phi with FIRE minimizations (docs/physics.md §4); then a drive
/// r_in(t) = r0 - delta sin(Omega t) from rest. Prints the contact statistics (mean contact
/// number, rattlers, isostaticity), the time step, the speed, the wall contacts and forces and
/// the energies.
#[derive(Args, Debug)]
pub struct DemoArgs {
    /// Number of disks N (bidisperse 50:50, radii 0.5 and 0.7).
    #[arg(long, default_value_t = 1000, value_name = "N")]
    n: usize,
    /// Packing fraction phi.
    #[arg(long, default_value_t = 0.88, value_name = "PHI")]
    phi: f64,
    /// Seed of the random placement.
    #[arg(long, default_value_t = 1, value_name = "S")]
    seed: u64,
    /// Drive steps.
    #[arg(long, default_value_t = 10_000, value_name = "S")]
    steps: u64,
    #[command(flatten)]
    drive: DriveArgs,
    /// Rayon threads of the force pass (results are bitwise the same for any count).
    #[arg(long, default_value_t = 1, value_name = "T")]
    threads: usize,
}

/// Range of a wall's load over the drive.
#[derive(Clone, Copy)]
struct LoadRange {
    contacts: (u32, u32),
    normal: (f64, f64),
}

impl LoadRange {
    fn new() -> Self {
        Self {
            contacts: (u32::MAX, 0),
            normal: (f64::INFINITY, f64::NEG_INFINITY),
        }
    }
    fn add(&mut self, l: &WallLoad) {
        self.contacts = (self.contacts.0.min(l.contacts), self.contacts.1.max(l.contacts));
        self.normal = (self.normal.0.min(l.normal), self.normal.1.max(l.normal));
    }
}

/// Runs `kappa demo`.
pub fn run(a: &DemoArgs) -> anyhow::Result<()> {
    if a.threads == 0 {
        return Err(failure(Failure::Usage, "--threads must be at least 1"));
    }
    let pool = rayon_pool(a.threads)?;
    pool.install(|| demo(a))
}

fn rayon_pool(threads: usize) -> anyhow::Result<rayon::ThreadPool> {
    rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .fail(Failure::Usage, format!("cannot start {threads} threads"))
}

fn demo(a: &DemoArgs) -> anyhow::Result<()> {
    let mut out = String::new();
    let t0 = Instant::now();
    let pp = PackingParams::new(a.n, a.phi, a.seed);
    let (mut state, report) = progress::with_spinner(&format!("preparing a packing of {} disks at phi = {}", a.n, a.phi), || {
        prepare_packing(&pp, &SimParams::default())
    })
    .with_context(|| format!("cannot prepare a packing of N = {} at phi = {}", a.n, a.phi))?;
    let t_pack = t0.elapsed().as_secs_f64();
    let c = &report.contacts;
    out.push_str(&format!(
        "packing: N = {}, phi = {}, seed {}: r_in = {}, r_out = {:.6}; {:.2} s ({} compression steps, {} FIRE iterations, final max |F| = {:.2e}{})\n",
        report.n,
        report.phi,
        report.seed,
        report.r_in,
        report.r_out,
        t_pack,
        report.compression_steps,
        report.fire_iterations,
        report.final_fire.max_force,
        if report.final_fire.converged() { "" } else { ", NOT converged" }
    ));
    out.push_str(&format!(
        "contacts: mean contact number {:.4} over all disks, {:.4} over the {} non-rattlers; {} rattlers ({:.1}%); isostaticity {:.4} (>= 1: rigid)\n\
         \x20         {} disk-disk contacts, {} disks on the inner wall, {} on the outer wall\n",
        c.mean_contacts,
        c.mean_contacts_non_rattlers,
        c.disks - c.rattlers,
        c.rattlers,
        100.0 * c.rattlers as f64 / c.disks.max(1) as f64,
        c.isostaticity,
        c.pair_contacts,
        c.inner_wall_contacts,
        c.outer_wall_contacts,
    ));
    output::print(&out)?;
    out.clear();

    state.zero_velocities();
    let mut sim = Simulation::new(state, SimParams::default()).context("the packing is not a valid simulation")?;
    let ct = contact_time(&sim);
    let dt = a.drive.dt.unwrap_or(ct.dt_default);
    sim.set_dt(dt).fail(Failure::Usage, format!("--dt {dt} cannot be used on this packing"))?;
    let r0 = sim.state().r_in;
    let drive_def = OscillatingDrive::from_angular_frequency(r0, a.drive.delta, a.drive.omega_phys, dt, sim.state().step)
        .fail(Failure::Usage, "invalid drive (--delta, --omega-phys)")?;
    let period = a.drive.period();
    out.push_str(&format!(
        "time step: dt = {dt:.4e} (Hertz contact time {:.4e} at mean overlap {:.3e}; stability limit {:.4e})\n\
         drive: r_in(t) = {r0} - {} sin({:.6} t), {} steps = {:.3} periods\n",
        ct.t_contact,
        ct.mean_overlap,
        ct.dt_limit,
        a.drive.delta,
        a.drive.omega_phys,
        a.steps,
        a.steps as f64 * dt / period
    ));
    output::print(&out)?;
    out.clear();

    sim.setup_forces().fail(Failure::Compute, "cannot compute the initial forces")?;
    let (mut inner, mut outer) = (LoadRange::new(), LoadRange::new());
    let t1 = Instant::now();
    drive::drive(
        &mut sim,
        &drive_def,
        a.steps,
        Some(&mut |_, l| {
            inner.add(&l.inner);
            outer.add(&l.outer);
        }),
    )?;
    let seconds = t1.elapsed().as_secs_f64();
    let loads = sim.wall_loads();
    let kinetic = sim.state().kinetic_energy();
    let potential = sim.potential_energy().fail(Failure::Compute, "cannot evaluate the energy")?;
    let wall = |name: &str, l: &WallLoad, r: &LoadRange| {
        format!(
            "  {name} wall: {} contacts (range {}..{} over the drive), normal force {:.6e} (range {:.4e}..{:.4e}), force ({:.4e}, {:.4e})\n",
            l.contacts, r.contacts.0, r.contacts.1, l.normal, r.normal.0, r.normal.1, l.fx, l.fy
        )
    };
    out.push_str(&format!(
        "  ran {} steps in {:.3} s: {:.4e} particle-steps/s ({} thread(s))\n",
        a.steps,
        seconds,
        a.n as f64 * a.steps as f64 / seconds,
        a.threads
    ));
    if a.steps > 0 {
        out.push_str(&wall("inner", &loads.inner, &inner));
        out.push_str(&wall("outer", &loads.outer, &outer));
        if inner.contacts.0 == 0 {
            out.push_str("  warning: the inner wall lost every contact during the drive (a hole opened)\n");
        }
    }
    out.push_str(&format!(
        "  energy: kinetic {kinetic:.6e}, elastic {potential:.6e}; r_in = {:.6}, max |F| = {:.4e}\n\
         total {:.2} s\n",
        sim.state().r_in,
        sim.state().max_force(),
        t0.elapsed().as_secs_f64()
    ));
    output::print(&out)
}
