//! `kappa report`: the summary report of a results directory.

use std::path::PathBuf;

use crate::exit::{Fail, Failure};
use crate::output;

use super::load::{load, results_dir};

/// Write the summary report of a results directory: index.html (self-contained), report.md,
/// every figure as SVG and PNG, CSV tables. Works on a sweep still running, and says what is
/// missing.
#[derive(clap::Args, Debug)]
pub struct ReportArgs {
    /// The results directory (or a sweep file: its default results directory).
    pub results: PathBuf,
    /// Output directory (default: RESULTS/report, or RESULTS/report-UNITS with --units).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Write the report in another unit of time, without rerunning or changing the store:
    /// `relaxed` (each packing's relaxed c_d: what a default sweep drives with), `affine`
    /// (its affine c_d), or `scale:S` (S times the c_d each task ran with, omega' = omega / S).
    /// Every profile is relabelled and refitted.
    #[arg(long, value_name = "UNITS", value_parser = clap::builder::ValueParser::new(|s: &str| s.parse::<kappa_report::units::ReportUnits>()))]
    pub units: Option<kappa_report::units::ReportUnits>,
}

/// `kappa report`.
pub fn report(args: &ReportArgs) -> anyhow::Result<()> {
    let dir = if args.results.is_dir() {
        args.results.clone()
    } else {
        results_dir(&load(&args.results)?, &None)
    };
    let out = args.out.clone().unwrap_or_else(|| match args.units {
        None => dir.join("report"),
        Some(u) => dir.join(format!("report-{}", u.name().replace(':', "-"))),
    });
    // A store kept before sweep plans existed gets them from its sweep texts (the report reads
    // the plans only).
    kappa_runner::plan::ensure_plans(&dir).fail(Failure::Compute, format!("reading the sweeps kept in {}", dir.display()))?;
    let summary = crate::progress::with_spinner("writing the report", || kappa_report::write_report_in(&dir, &out, args.units))
        .fail(Failure::Compute, format!("writing the report of {}", dir.display()))?;
    output::print_line(&format!(
        "report: {} ({} figures; {} of {} tasks done, {} failed, {} missing)",
        summary.index_html.display(),
        summary.figures,
        summary.tasks_done,
        summary.tasks_total,
        summary.tasks_failed,
        summary.tasks_missing
    ))
}
