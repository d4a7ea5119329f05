//! `kappa clean`: delete what a results directory can do without.

use std::path::PathBuf;

use kappa_runner::store::{JobKind, Store};

use crate::exit::{Fail, Failure, failure};
use crate::output;

/// Delete what a results directory can do without: never results, only what is named.
/// Stopping a run (Ctrl-C, `kappa slurm cancel`) keeps everything; deleting is this command.
#[derive(clap::Args, Debug)]
pub struct CleanArgs {
    /// The results directory.
    pub results: PathBuf,
    /// Checkpoints of unfinished tasks (they restart from the beginning).
    #[arg(long)]
    pub checkpoints: bool,
    /// MCAP trajectories.
    #[arg(long)]
    pub trajectories: bool,
    /// Failed tasks' results (they run again).
    #[arg(long)]
    pub failed: bool,
    /// Show what would be deleted, delete nothing.
    #[arg(long)]
    pub dry_run: bool,
}

/// `kappa clean`: always removes the temporaries that a killed writer leaves (`.*.tmp.*`).
pub fn clean(args: &CleanArgs) -> anyhow::Result<()> {
    if !args.results.join("kappa-store.json").exists() {
        return Err(failure(Failure::Input, format!("{} is not a kappa results directory", args.results.display())));
    }
    let store = Store::open(&args.results).fail(Failure::Input, "opening the results")?;
    let mut doomed: Vec<PathBuf> = Vec::new();
    for kind in [JobKind::Packing, JobKind::Task] {
        let dir = args.results.join(if kind == JobKind::Packing { "packings" } else { "tasks" });
        let Ok(entries) = std::fs::read_dir(&dir) else { continue };
        for job in entries.flatten() {
            let id = job.file_name().to_string_lossy().into_owned();
            if store.is_claimed(kind, &id) {
                eprintln!("skipping {id}: a running job holds it");
                continue;
            }
            for f in std::fs::read_dir(job.path()).into_iter().flatten().flatten() {
                let name = f.file_name().to_string_lossy().into_owned();
                let path = f.path();
                // A checkpoint's session cost goes with it: the task then counts from nothing.
                let checkpoint = args.checkpoints && (name == "checkpoint.bin" || name == "cost.json");
                let trajectory = args.trajectories && name == "trajectory";
                let failed = args.failed
                    && name == "result.h5"
                    && kappa_runner::persist::load_result(&store, &id)
                        .ok()
                        .flatten()
                        .is_some_and(|r| matches!(r.result.outcome, kappa_protocol::Outcome::Failed(_)));
                if checkpoint || trajectory || failed {
                    doomed.push(path);
                }
            }
        }
    }
    // Temporaries of writers that are gone, wherever the store keeps files.
    doomed.extend(store.leaked_temporaries());
    let mut text = String::new();
    for p in &doomed {
        text.push_str(&format!("{} {}\n", if args.dry_run { "would delete" } else { "deleting" }, p.display()));
        if !args.dry_run {
            let r = if p.is_dir() { std::fs::remove_dir_all(p) } else { std::fs::remove_file(p) };
            r.fail(Failure::Output, format!("cannot delete {}", p.display()))?;
        }
    }
    text.push_str(&format!("{} item(s){}\n", doomed.len(), if args.dry_run { " (dry run)" } else { "" }));
    output::print(&text)
}
