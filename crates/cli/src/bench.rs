//! `kappa bench`: particle-steps per second of the drive phase, kappa alone or against LAMMPS
//! on the same packing (medians over repeats).

use std::path::PathBuf;

use anyhow::Context as _;
use clap::Args;
use kappa_lammps::DeckRun;
use kappa_lammps::runner::{bench_lammps, find_lmp};
use kappa_sim::{SimParams, bench_packing, bench_state};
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
    /// Number of disks N.
    #[arg(long, value_name = "N")]
    n: usize,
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

/// Runs `kappa bench`.
pub fn run(a: &BenchArgs) -> anyhow::Result<()> {
    if a.repeats == 0 || a.steps == 0 || a.threads == 0 {
        return Err(failure(Failure::Usage, "--repeats, --steps and --threads must be at least 1"));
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
    let state = progress::with_spinner(&format!("preparing a packing of {} disks at phi = {}", a.n, a.phi), || {
        bench_packing(a.n, a.phi)
    })
    .with_context(|| format!("cannot prepare a packing of N = {} at phi = {}", a.n, a.phi))?;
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
    for _ in 0..a.repeats {
        let r = bench_state(state.clone(), params.clone(), a.steps, a.threads).context("kappa's drive failed")?;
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
        lammps_particle_steps_per_s: lammps.as_ref().map(|l| l.particle_steps_per_s),
        ratio: lammps.as_ref().map(|l| l.ratio),
        lammps,
    };
    if a.json {
        return output::print_json(&report);
    }
    let mut text = format!(
        "n = {}, phi = {}, {} steps, median of {}\nkappa  ({} thread(s)): {:.4e} particle-steps/s ({:.3} s)\n",
        report.n, report.phi, report.steps, report.repeats, report.threads, report.particle_steps_per_s, report.seconds
    );
    if let Some(l) = &report.lammps {
        text.push_str(&format!(
            "LAMMPS ({} process(es)): {:.4e} particle-steps/s ({:.3} s)\nratio kappa / LAMMPS: {:.3}\n",
            l.procs, l.particle_steps_per_s, l.seconds, l.ratio
        ));
    }
    output::print(&text)
}
