//! What the sweep commands share: loading sweep files, finding their results directory, a task's label.

use std::path::{Path, PathBuf};

use kappa_sweep::validate::LoadedSweep;

use crate::exit::{Fail, Failure, failure};

/// Loads a sweep file, rendering each problem with its snippet on stderr.
pub(crate) fn load(path: &Path) -> anyhow::Result<LoadedSweep> {
    kappa_sweep::load(path).map_err(|errors| {
        // The rendered snippets go to stderr; the exit code says "bad input".
        let handler = miette::GraphicalReportHandler::new();
        let mut text = String::new();
        for e in &errors.errors {
            let _ = handler.render_report(&mut text, e);
        }
        eprint!("{text}");
        failure(
            Failure::Input,
            format!("{}: {} problem(s) in the sweep file", path.display(), errors.errors.len()),
        )
    })
}

/// The results directory: the one given, else `results/<sweep name>`.
pub(crate) fn results_dir(loaded: &LoadedSweep, explicit: &Option<PathBuf>) -> PathBuf {
    explicit.clone().unwrap_or_else(|| PathBuf::from("results").join(loaded.name()))
}

/// The sweep files a results directory has run (its `sweeps/*.toml`), loaded, in name order.
pub(crate) fn stored_sweeps(results: &Path) -> anyhow::Result<Vec<LoadedSweep>> {
    let sweeps = results.join("sweeps");
    let mut files: Vec<PathBuf> = std::fs::read_dir(&sweeps)
        .fail(
            Failure::Input,
            format!("{} has no sweeps/ directory: not a kappa results directory", results.display()),
        )?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|x| x == "toml"))
        .collect();
    files.sort();
    files.iter().map(|f| load(f)).collect()
}

/// The sweeps a command works on and their results directory: a sweep file's own sweep, or
/// every sweep a results directory has run.
pub(super) fn target_sweeps(target: &Path, results: &Option<PathBuf>) -> anyhow::Result<(Vec<LoadedSweep>, PathBuf)> {
    if target.is_dir()
        && let Some(r) = results
        && r != target
    {
        return Err(failure(
            Failure::Usage,
            format!("{} is a results directory: --results {} names another one", target.display(), r.display()),
        ));
    }
    sweeps_at(target, results)
}

/// The sweeps a TARGET names and their results directory, `--results` taken only with a sweep
/// file (`target_sweeps` above also refuses one that names another results directory; `kappa
/// slurm` calls this directly and ignores it).
pub(crate) fn sweeps_at(target: &Path, results: &Option<PathBuf>) -> anyhow::Result<(Vec<LoadedSweep>, PathBuf)> {
    if target.is_dir() {
        return Ok((stored_sweeps(target)?, target.to_owned()));
    }
    let loaded = load(target)?;
    let dir = results_dir(&loaded, results);
    Ok((vec![loaded], dir))
}

pub(super) fn label(t: &kappa_sweep::ProtocolTask) -> String {
    let mut s = if t.params.experiment.is_dynamic() {
        format!("seed {} omega {}", t.seed, t.omega)
    } else {
        format!("seed {} static", t.seed)
    };
    for (k, v) in &t.axes {
        s.push_str(&format!(" {k}={v}"));
    }
    s
}
