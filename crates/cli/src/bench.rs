//! `kappa bench`: particle-steps per second of the drive phase, kappa alone or against LAMMPS
//! on the same packing (medians over repeats).

use std::path::PathBuf;

use anyhow::Context as _;
use clap::Args;
use kappa_lammps::DeckRun;
use kappa_lammps::runner::{bench_lammps, find_lmp};
use kappa_sim::{Kernel, SimParams, State, bench_packing, bench_packing_file, bench_state_with, fire_vs_damped};
use serde::Serialize;

use crate::exit::{Fail, Failure, failure};
use crate::interop::{self, DeckDrive};
use crate::{output, progress};

/// Particle-steps per second of the drive phase (optionally against LAMMPS).
///
/// Times the drive r_in = r0 - 0.1 sin(2 pi t / (1000 dt)), dt = 1e-3, default force field, on a
/// packing of seed 1 (minimizations capped: speed is measured, not equilibrium). With
/// --compare-lammps the same packing and drive run in LAMMPS (a deck without dumps, timed by its
/// `Loop time`); medians over --repeats.
#[derive(Args, Debug)]
pub struct BenchArgs {
    /// Number of disks N (default 10000).
    #[arg(long, value_name = "N", default_value_t = 10_000)]
    n: usize,
    /// Time N = 1e3, 1e4, 1e5, 1e6 (one packing each, --budget / N steps) and print the cost
    /// per particle-step against N = 1e4's and the memory per disk.
    #[arg(long, conflicts_with_all = ["compare_lammps", "fire"])]
    scaling: bool,
    /// With --scaling: particle-steps per repeat (steps = budget / N, at least 1000, one period
    /// of the drive, so that every N's run includes each phase of the drive, neighbour rebuilds
    /// and re-sorts in their usual proportion).
    #[arg(long, default_value_t = 2e7, value_name = "PS")]
    budget: f64,
    /// Relax the packing (inner wall pushed out by 0.02) to max |F| < 1e-10 with FIRE and with
    /// damped dynamics (the drive's damping, walls fixed; at most --max-damped-steps steps) and
    /// print force evaluations and times.
    #[arg(long, conflicts_with = "compare_lammps")]
    fire: bool,
    /// With --fire: the step cap of damped dynamics.
    #[arg(long, default_value_t = 200_000, value_name = "S")]
    max_damped_steps: u64,
    /// Pair kernel: auto (the widest this CPU runs), portable, avx2, avx512 (same bits).
    #[arg(long, default_value = "auto", value_name = "K")]
    kernel: String,
    /// Keep the prepared packings in DIR (packing-N-PHI-ftol1e-3.json) and reuse them.
    #[arg(long, value_name = "DIR")]
    cache: Option<PathBuf>,
    /// Packing fraction phi.
    #[arg(long, default_value_t = 0.88, value_name = "PHI")]
    phi: f64,
    /// Drive steps timed per repeat.
    #[arg(long, default_value_t = 1000, value_name = "S")]
    steps: u64,
    /// Rayon threads of kappa's force pass (results are bitwise the same for any count).
    #[arg(long, default_value_t = 1, value_name = "T")]
    threads: usize,
    /// Repeats; the medians are reported.
    #[arg(long, default_value_t = 1, value_name = "R")]
    repeats: usize,
    /// Also time LAMMPS (`lmp`, or $KAPPA_LMP) on the same packing and print the ratio.
    #[arg(long)]
    compare_lammps: bool,
    /// MPI processes of the LAMMPS run (with --compare-lammps; > 1 needs mpirun).
    #[arg(long, default_value_t = 1, value_name = "P")]
    lammps_procs: u32,
    /// Print JSON.
    #[arg(long)]
    json: bool,
}

/// The medians reported.
#[derive(Serialize)]
struct BenchReport {
    n: usize,
    phi: f64,
    steps: u64,
    threads: usize,
    repeats: usize,
    /// Median wall-clock seconds of kappa's drive steps.
    seconds: f64,
    /// Median particle-steps per second of kappa.
    particle_steps_per_s: f64,
    /// Every repeat's kappa rate.
    runs: Vec<f64>,
    /// Heap bytes per disk of kappa's simulator at the end of the drive.
    bytes_per_disk: f64,
    /// With --compare-lammps: LAMMPS's median rate, and kappa's over it (also in `lammps`).
    #[serde(skip_serializing_if = "Option::is_none")]
    lammps_particle_steps_per_s: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    ratio: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    lammps: Option<LammpsReport>,
}

#[derive(Serialize)]
struct LammpsReport {
    procs: u32,
    /// Median `Loop time` [s].
    seconds: f64,
    /// Median particle-steps per second of LAMMPS.
    particle_steps_per_s: f64,
    runs: Vec<f64>,
    /// kappa's median rate over LAMMPS's.
    ratio: f64,
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    let m = v.len() / 2;
    if v.len() % 2 == 1 { v[m] } else { 0.5 * (v[m - 1] + v[m]) }
}

/// A scratch directory removed on drop.
struct Scratch(PathBuf);

impl Drop for Scratch {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.0);
    }
}

fn kernel_of(name: &str) -> anyhow::Result<Kernel> {
    let k = match name {
        "auto" => Kernel::detect(),
        "portable" => Kernel::Portable,
        "avx2" => Kernel::Avx2,
        "avx512" => Kernel::Avx512,
        other => return Err(failure(Failure::Usage, format!("--kernel {other}: expected auto, portable, avx2 or avx512"))),
    };
    if !k.is_supported() {
        return Err(failure(Failure::Usage, format!("--kernel {}: this CPU does not support it", k.name())));
    }
    Ok(k)
}

/// Fewest steps of a `--scaling` run: one period of the drive (1000 dt), so that every size
/// sees each of its phases (the lists are rebuilt more often where the wall moves fastest)
/// and a re-sort (every 1000 steps), and the several steps per sweep that a run takes from
/// its first rebuild on weigh as in a long run.
const SCALING_MIN_STEPS: u64 = 1000;

/// The bench packing of `n` disks at `phi`, from `cache` when it holds one.
fn packing(n: usize, phi: f64, cache: Option<&PathBuf>) -> anyhow::Result<State> {
    let path = cache.map(|d| d.join(bench_packing_file(n, phi)));
    if let Some(p) = path.as_ref().filter(|p| p.exists()) {
        let text = std::fs::read_to_string(p).with_context(|| format!("cannot read {}", p.display()))?;
        return serde_json::from_str(&text).with_context(|| format!("{}: not a packing", p.display()));
    }
    let state = progress::with_spinner(&format!("preparing a packing of {n} disks at phi = {phi}"), || bench_packing(n, phi))
        .with_context(|| format!("cannot prepare a packing of N = {n} at phi = {phi}"))?;
    if let Some(p) = path {
        if let Some(dir) = p.parent() {
            std::fs::create_dir_all(dir).with_context(|| format!("cannot create {}", dir.display()))?;
        }
        std::fs::write(&p, serde_json::to_string(&state)?).with_context(|| format!("cannot write {}", p.display()))?;
    }
    Ok(state)
}

/// One row of `--scaling`.
#[derive(Serialize)]
struct ScalingRow {
    n: usize,
    steps: u64,
    /// Median particle-steps per second.
    particle_steps_per_s: f64,
    /// Median wall-clock and thread-CPU nanoseconds per particle-step.
    ns_per_particle_step: f64,
    cpu_ns_per_particle_step: f64,
    /// Heap bytes per disk of the simulator at the end of the drive, on these threads.
    bytes_per_disk: f64,
    /// Steps per neighbour-list rebuild (of the first repeat: the same every repeat).
    steps_per_rebuild: f64,
    /// Median wall-clock nanoseconds per particle-step spent in the rebuilds.
    rebuild_ns_per_particle_step: f64,
}

fn scaling(a: &BenchArgs, kernel: Kernel) -> anyhow::Result<()> {
    const SIZES: [usize; 4] = [1_000, 10_000, 100_000, 1_000_000];
    let states = SIZES.iter().map(|&n| packing(n, a.phi, a.cache.as_ref())).collect::<anyhow::Result<Vec<_>>>()?;
    let steps: Vec<u64> = SIZES.iter().map(|&n| ((a.budget / n as f64).round() as u64).max(SCALING_MIN_STEPS)).collect();
    // Repeats outermost, sizes inside: every size sees the same spells of a shared host's
    // load, so the ratios between sizes hold better than their absolute values.
    let mut runs = vec![(Vec::new(), Vec::new(), Vec::new(), 0.0, (0u64, Vec::new())); SIZES.len()];
    let pb = progress::bar((a.repeats * SIZES.len()) as u64, "drives");
    for _ in 0..a.repeats {
        for (k, &n) in SIZES.iter().enumerate() {
            let r = bench_state_with(states[k].clone(), SimParams::default(), steps[k], a.threads, kernel).context("kappa's drive failed")?;
            let (rate, wall, cpu, bytes, (rebuilds, rebuild_ns)) = &mut runs[k];
            let ps = n as f64 * steps[k] as f64;
            *bytes = r.memory_bytes as f64 / n as f64;
            rate.push(r.particle_steps_per_s);
            wall.push(r.seconds / ps * 1e9);
            cpu.push(r.cpu_seconds / ps * 1e9);
            *rebuilds = r.rebuilds;
            rebuild_ns.push(r.rebuild_seconds / ps * 1e9);
            pb.inc(1);
        }
    }
    pb.finish_and_clear();
    let rows: Vec<ScalingRow> = SIZES
        .iter()
        .zip(steps)
        .zip(runs)
        .map(|((&n, steps), (rate, wall, cpu, bytes_per_disk, (rebuilds, rebuild_ns)))| ScalingRow {
            n,
            steps,
            particle_steps_per_s: median(rate),
            ns_per_particle_step: median(wall),
            cpu_ns_per_particle_step: median(cpu),
            bytes_per_disk,
            steps_per_rebuild: steps as f64 / rebuilds as f64,
            rebuild_ns_per_particle_step: median(rebuild_ns),
        })
        .collect();
    if a.json {
        return output::print_json(&rows);
    }
    let base = rows.iter().find(|r| r.n == 10_000).map_or(f64::NAN, |r| r.ns_per_particle_step);
    let mut text = format!(
        "kernel {}, {} thread(s), median of {}\n{:>9} {:>7} {:>14} {:>10} {:>10} {:>9} {:>11} {:>14} {:>10}\n",
        kernel.name(),
        a.threads,
        a.repeats,
        "N",
        "steps",
        "p-steps/s",
        "ns/p-step",
        "cpu ns",
        "vs 1e4",
        "bytes/disk",
        "steps/rebuild",
        "rebuild ns"
    );
    for r in &rows {
        text.push_str(&format!(
            "{:>9} {:>7} {:>14.4e} {:>10.2} {:>10.2} {:>9.2} {:>11.0} {:>14.0} {:>10.2}\n",
            r.n,
            r.steps,
            r.particle_steps_per_s,
            r.ns_per_particle_step,
            r.cpu_ns_per_particle_step,
            r.ns_per_particle_step / base,
            r.bytes_per_disk,
            r.steps_per_rebuild,
            r.rebuild_ns_per_particle_step
        ));
    }
    output::print(&text)
}

fn relax(a: &BenchArgs) -> anyhow::Result<()> {
    let mut state = packing(a.n, a.phi, a.cache.as_ref())?;
    state.r_in += 0.02;
    let c = progress::with_spinner("FIRE and damped dynamics to max |F| < 1e-10", || {
        fire_vs_damped(state, SimParams::default(), 1e-10, a.max_damped_steps, 100)
    })
    .context("the relaxation failed")?;
    if a.json {
        return output::print_json(&c);
    }
    output::print(&format!(
        "n = {}, inner wall pushed out by 0.02, target max |F| < {:e}\nFIRE:            {:>8} force evaluations, {:>8.3} s, residual {:.3e}\ndamped dynamics: {:>8} force evaluations ({} steps + {} checks), {:>8.3} s, residual {:.3e}{}\n",
        c.n,
        c.ftol,
        c.fire_evaluations,
        c.fire_seconds,
        c.fire_residual,
        c.damped_steps + c.damped_checks,
        c.damped_steps,
        c.damped_checks,
        c.damped_seconds,
        c.damped_residual,
        if c.damped_converged { "" } else { " (not converged: step cap)" }
    ))
}

/// Runs `kappa bench`.
pub fn run(a: &BenchArgs) -> anyhow::Result<()> {
    if a.repeats == 0 || a.steps == 0 || a.threads == 0 {
        return Err(failure(Failure::Usage, "--repeats, --steps and --threads must be at least 1"));
    }
    let kernel = kernel_of(&a.kernel)?;
    if a.scaling {
        return scaling(a, kernel);
    }
    if a.fire {
        return relax(a);
    }
    let lmp = if a.compare_lammps {
        Some(find_lmp().ok_or_else(|| {
            failure(
                Failure::Tool,
                "--compare-lammps: `lmp` not found on PATH nor in $KAPPA_LMP (install Debian's `lammps`)",
            )
        })?)
    } else {
        None
    };
    let state = packing(a.n, a.phi, a.cache.as_ref())?;
    let params = SimParams::default();
    let lammps_setup = match &lmp {
        Some(_) => {
            let data = interop::data_file_of(&state, "kappa bench packing")?;
            let drive = DeckDrive {
                r_in0: state.r_in,
                delta: 0.1,
                period: 1000.0 * params.dt,
            };
            let deck = interop::deck_of(&params, state.r_out, drive, DeckRun::Bench { steps: a.steps });
            let dir = Scratch(std::env::temp_dir().join(format!("kappa-bench-{}", std::process::id())));
            Some((data, deck, dir))
        }
        None => None,
    };
    let pb = progress::bar(a.repeats as u64, "repeats");
    let (mut kappa, mut kappa_s, mut lammps, mut lammps_s) = (Vec::new(), Vec::new(), Vec::new(), Vec::new());
    let mut bytes_per_disk = 0.0;
    for _ in 0..a.repeats {
        let r = bench_state_with(state.clone(), params.clone(), a.steps, a.threads, kernel).context("kappa's drive failed")?;
        bytes_per_disk = r.memory_bytes as f64 / r.n as f64;
        kappa.push(r.particle_steps_per_s);
        kappa_s.push(r.seconds);
        if let (Some(lmp), Some((data, deck, dir))) = (&lmp, &lammps_setup) {
            let t = bench_lammps(lmp, &dir.0, data, deck, a.steps, a.lammps_procs).fail(Failure::Tool, "the LAMMPS run failed")?;
            lammps.push(t.particle_steps_per_s());
            lammps_s.push(t.seconds);
        }
        pb.inc(1);
    }
    pb.finish_and_clear();
    let k = median(kappa.clone());
    let lammps = lmp.as_ref().map(|_| {
        let l = median(lammps.clone());
        LammpsReport {
            procs: a.lammps_procs,
            seconds: median(lammps_s),
            particle_steps_per_s: l,
            runs: lammps,
            ratio: k / l,
        }
    });
    let report = BenchReport {
        n: state.len(),
        phi: a.phi,
        steps: a.steps,
        threads: a.threads,
        repeats: a.repeats,
        seconds: median(kappa_s),
        particle_steps_per_s: k,
        runs: kappa,
        bytes_per_disk,
        lammps_particle_steps_per_s: lammps.as_ref().map(|l| l.particle_steps_per_s),
        ratio: lammps.as_ref().map(|l| l.ratio),
        lammps,
    };
    if a.json {
        return output::print_json(&report);
    }
    let mut text = format!(
        "n = {}, phi = {}, {} steps, median of {}\nkappa  ({} thread(s), {} kernel): {:.4e} particle-steps/s ({:.3} s), {:.0} bytes per disk\n",
        report.n,
        report.phi,
        report.steps,
        report.repeats,
        report.threads,
        kernel.name(),
        report.particle_steps_per_s,
        report.seconds,
        report.bytes_per_disk
    );
    if let Some(l) = &report.lammps {
        text.push_str(&format!(
            "LAMMPS ({} process(es)): {:.4e} particle-steps/s ({:.3} s)\nratio kappa / LAMMPS: {:.3}\n",
            l.procs, l.particle_steps_per_s, l.seconds, l.ratio
        ));
    }
    output::print(&text)
}
