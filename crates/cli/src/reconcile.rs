//! `kappa reconcile`: the scale of c_d that reconciles the paper, from several stores' measured
//! frequencies together (a report does the same from its own store alone).

use std::path::PathBuf;

use clap::Args;

use crate::exit::{Fail, Failure};
use crate::{output, progress};

/// The scale s = c_d(paper) / c_d(relaxed) at which the measured profiles best give the
/// paper's kappa and gamma0 at omega = 1.90, 4.44, 6.34.
///
/// Reads every STORE (results directories; their frequencies are merged, the first store's
/// where two share one), refits their profiles with ensemble errors as `kappa report` does,
/// scans s over [1, 2] and writes OUT/reconcile.md, OUT/figures/fig9_reconciling_scale.{svg,png,csv}
/// and OUT/tables/reconcile_{summary,scan,paper,conventions}.csv. The stores are not modified.
#[derive(Args, Debug)]
pub struct ReconcileArgs {
    /// Results directories, in order of preference.
    #[arg(required = true, value_name = "STORE")]
    stores: Vec<PathBuf>,
    /// Output directory (default: the first store's `reconcile/`).
    #[arg(long, value_name = "DIR")]
    out: Option<PathBuf>,
}

/// Runs `kappa reconcile`.
pub fn run(a: &ReconcileArgs) -> anyhow::Result<()> {
    let out = a.out.clone().unwrap_or_else(|| a.stores[0].join("reconcile"));
    let stores: Vec<&std::path::Path> = a.stores.iter().map(PathBuf::as_path).collect();
    for dir in &stores {
        kappa_runner::plan::ensure_plans(dir).fail(Failure::Compute, format!("reading the sweeps kept in {}", dir.display()))?;
    }
    let r = progress::with_spinner("refitting the stores' profiles and scanning s", || {
        kappa_report::write_reconciliation(&stores, &out)
    })
    .fail(
        Failure::Compute,
        format!(
            "reconciling {}",
            a.stores.iter().map(|p| p.display().to_string()).collect::<Vec<_>>().join(", ")
        ),
    )?;
    output::print_line(&format!(
        "s* = {:.3} (chi2 {:.1}, interval {:.3} to {:.3}) from {} frequencies; {}",
        r.best.0,
        r.best.1,
        r.interval.0,
        r.interval.1,
        r.measured.len(),
        out.join("reconcile.md").display()
    ))
}
