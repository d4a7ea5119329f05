//! `kappa export csv`: results as CSV tables.

use std::io::Write;
use std::path::PathBuf;

use crate::exit::{Fail, Failure};

use super::load::stored_sweeps;

/// Export results as CSV tables.
#[derive(clap::Args, Debug)]
pub struct ExportArgs {
    #[command(subcommand)]
    pub format: ExportFormat,
}

/// Export formats.
#[derive(clap::Subcommand, Debug)]
pub enum ExportFormat {
    /// `tasks.csv` (one row per task and model) and `points.csv` (one row per point and model).
    Csv {
        /// The results directory.
        results: PathBuf,
        /// Output directory (default: the results directory).
        #[arg(long)]
        out: Option<PathBuf>,
    },
}

/// `kappa export csv`.
pub fn export(args: &ExportArgs) -> anyhow::Result<()> {
    let ExportFormat::Csv { results, out } = &args.format;
    let out = out.clone().unwrap_or_else(|| results.clone());
    let mut tasks = String::from("task_id,seed,omega,outcome,model,kappa,kappa_err,gamma0,gamma0_err,chi2_dof,converged,c_d,t_c,flags\n");
    let mut points = String::from(
        "point_id,omega,model,count,kappa_mean,kappa_std,kappa_ci95_lo,kappa_ci95_hi,gamma0_mean,gamma0_std,gamma0_ci95_lo,gamma0_ci95_hi,chi2_dof,done,failed,members\n",
    );
    for loaded in stored_sweeps(results)? {
        let graph = kappa_sweep::expand(&loaded).fail(Failure::Input, "expanding the sweep")?;
        let results_map = kappa_runner::run::collect_results(&loaded, results).fail(Failure::Input, "reading results")?;
        for t in &graph.tasks {
            let Some(r) = results_map.get(&t.id) else { continue };
            let flags: Vec<String> = r
                .result
                .flags
                .iter()
                .map(|f| format!("{f:?}").split([' ', '{']).next().unwrap_or("").to_owned())
                .collect();
            let outcome = if matches!(r.result.outcome, kappa_protocol::Outcome::Completed) {
                "completed"
            } else {
                "failed"
            };
            for fit in &r.result.fits {
                tasks.push_str(&format!(
                    "{},{},{},{},{},{},{},{},{},{},{},{},{},{}\n",
                    t.id,
                    t.seed,
                    t.omega,
                    outcome,
                    fit.model,
                    fit.kappa,
                    fit.kappa_err,
                    fit.gamma0,
                    fit.gamma0_err,
                    fit.chi2_dof,
                    fit.converged,
                    r.result.c_d,
                    r.result.t_c,
                    flags.join(";")
                ));
            }
        }
        let summary = kappa_runner::run::summarize_sweep(&graph, &results_map);
        for p in &summary.points {
            for (m, s) in &p.models {
                points.push_str(&format!(
                    "{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{}\n",
                    p.id,
                    p.omega,
                    m,
                    s.kappa.count,
                    s.kappa.mean,
                    s.kappa.std,
                    s.kappa.ci95_lo,
                    s.kappa.ci95_hi,
                    s.gamma0.mean,
                    s.gamma0.std,
                    s.gamma0.ci95_lo,
                    s.gamma0.ci95_hi,
                    s.chi2_dof,
                    p.done,
                    p.failed,
                    p.members
                ));
            }
        }
    }
    std::fs::create_dir_all(&out).fail(Failure::Output, format!("cannot create {}", out.display()))?;
    for (name, text) in [("tasks.csv", &tasks), ("points.csv", &points)] {
        let path = out.join(name);
        kappa_store::write_atomic(&path, text.as_bytes()).fail(Failure::Output, format!("cannot write {}", path.display()))?;
    }
    let mut w = std::io::stdout().lock();
    writeln!(w, "wrote {} and {}", out.join("tasks.csv").display(), out.join("points.csv").display()).fail(Failure::Output, "stdout")
}
