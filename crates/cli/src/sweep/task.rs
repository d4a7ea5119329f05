//! `kappa task`: one task in the foreground, then its result for a person.

use std::path::{Path, PathBuf};

use kappa_runner::store::Store;

use crate::exit::{Fail, Failure, failure};
use crate::output;

use super::load::{label, load, results_dir};
use super::run::run_loaded;

/// Run one task (one seed, one frequency) in the foreground, with progress per phase, then
/// print its outcome, flags, profile and fits. Resumes from its checkpoint when one exists.
#[derive(clap::Args, Debug)]
pub struct TaskArgs {
    /// A sweep file (TOML); without one, a task of the paper's material from the flags below.
    pub sweep: Option<PathBuf>,
    /// Configuration seed (required when the sweep has several).
    #[arg(long)]
    pub seed: Option<u64>,
    /// Dimensionless frequency omega (required when the sweep has several).
    #[arg(long)]
    pub omega: Option<f64>,
    /// Disks N, without a sweep file (default 1000).
    #[arg(long, default_value_t = 1000)]
    pub n: u32,
    /// Packing fraction, without a sweep file (default 0.88).
    #[arg(long, default_value_t = 0.88)]
    pub phi: f64,
    /// Results directory (default: results/<sweep name>).
    #[arg(long)]
    pub results: Option<PathBuf>,
    /// Require a checkpoint to resume from (error if there is none).
    #[arg(long)]
    pub resume: bool,
}

/// `kappa task`.
pub fn task(args: &TaskArgs) -> anyhow::Result<()> {
    let loaded = match &args.sweep {
        Some(p) => load(p)?,
        None => {
            let omega = args.omega.unwrap_or(1.9);
            let seed = args.seed.unwrap_or(0);
            let text = format!(
                "version = 1\nname = \"task\"\n[system]\nn = {}\nphi = {}\n[sweep]\nomega = [{omega:?}]\nseeds = [{seed}]\n",
                args.n, args.phi
            );
            kappa_sweep::validate::parse(Path::new("(flags)"), &text).map_err(|e| failure(Failure::Usage, e.to_string()))?
        }
    };
    let one = loaded.restrict(args.seed, args.omega).map_err(|e| failure(Failure::Usage, e))?;
    let graph = kappa_sweep::expand(&one).fail(Failure::Input, "expanding the sweep")?;
    let t = graph.tasks.first().ok_or_else(|| failure(Failure::Usage, "the sweep has no task"))?.clone();
    let dir = results_dir(&loaded, &args.results);
    if args.resume {
        let store = Store::open(&dir).fail(Failure::Input, "opening the results")?;
        if !kappa_runner::persist::checkpoint_path(&store, &t.id).exists() {
            return Err(failure(
                Failure::Input,
                format!("--resume: task {} has no checkpoint in {}", t.id, dir.display()),
            ));
        }
    }
    let outcome = run_loaded(
        &one,
        dir.clone(),
        1,
        false,
        "the same `kappa task` command (with --resume to insist on the checkpoint)",
    );
    let results = kappa_runner::run::collect_results(&one, &dir).fail(Failure::Input, "reading the result")?;
    if let Some(r) = results.get(&t.id) {
        output::print(&describe(&t, r))?;
    }
    outcome
}

/// A task's result, for a person.
fn describe(t: &kappa_sweep::ProtocolTask, r: &kappa_store::StoredResult) -> String {
    let res = &r.result;
    let mut s = format!(
        "task {} ({})
outcome: {:?}
",
        t.id,
        label(t),
        res.outcome
    );
    s.push_str(&format!(
        "units: c_d {:.4} t_c {:.4} omega {} -> Omega {:.5}; dt {:.3e}, {} steps per period
",
        res.c_d, res.t_c, res.omega, res.omega_phys, res.dt, res.steps_per_period
    ));
    for tr in &res.training {
        s.push_str(&format!(
            "training block {:>2}: max displacement {:.3e}, rms {:.3e}, FIRE {} iterations
",
            tr.block, tr.max_displacement, tr.rms_displacement, tr.fire.iterations
        ));
    }
    for st in &res.stationarity {
        s.push_str(&format!(
            "stationarity snapshot {} (drive phase {:.2} rad): max distance {:.3e}, rms {:.3e}
",
            st.snapshot, st.drive_phase, st.max_distance, st.rms_distance
        ));
    }
    let min_c = res.periods.iter().map(|p| p.min_inner_contacts).min().unwrap_or(0);
    s.push_str(&format!(
        "inner wall: {} contacts at rest, fewest {} while driven
",
        res.reference_inner_contacts, min_c
    ));
    s.push_str(&format!(
        "2 omega / omega = {:.3}, azimuthal / radial = {:.3}
",
        res.harmonic_ratio, res.azimuthal_ratio
    ));
    if let Some(p) = &res.profiles {
        s.push_str(
            "     chi          f      f_err          g      g_err   disks
",
        );
        for i in 0..p.chi.len() {
            s.push_str(&format!(
                "{:8.4} {:10.3e} {:10.2e} {:10.3e} {:10.2e} {:7}
",
                p.chi[i], p.radial.f[i], p.radial.f_err[i], p.radial.g[i], p.radial.g_err[i], p.count[i]
            ));
        }
    }
    for f in &res.fits {
        s.push_str(&format!(
            "fit {:<6}: kappa {:.3} +- {:.3}, gamma0 {:.3} +- {:.3}, chi2/dof {:.2}{}
",
            f.model,
            f.kappa,
            f.kappa_err,
            f.gamma0,
            f.gamma0_err,
            f.chi2_dof,
            if f.converged {
                String::new()
            } else {
                format!(" (not converged: {})", f.notes.join("; "))
            }
        ));
    }
    if res.flags.is_empty() {
        s.push_str(
            "flags: none
",
        );
    }
    for f in &res.flags {
        s.push_str(&format!(
            "flag: {f:?}
"
        ));
    }
    s.push_str(&format!(
        "cost: {:.3e} particle-steps in {:.1} s
",
        res.particle_steps as f64, r.provenance.wall_seconds
    ));
    if let Some(c) = &r.cost {
        let phases: Vec<String> = c.phases.iter().map(|(p, c)| format!("{} {:.2} s", p.name(), c.cpu_seconds)).collect();
        s.push_str(&format!(
            "CPU {:.2} s over {} session(s): {}
",
            c.cpu_seconds(),
            c.sessions,
            phases.join(", ")
        ));
    }
    s
}
