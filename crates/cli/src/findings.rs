//! `kappa findings`: a regime map's FINDINGS.md, generated from its store (and the stores of
//! its contact-loss scans), so that the committed text never disagrees with the results.

use std::path::PathBuf;

use clap::Args;

use crate::exit::{Fail, Failure};
use crate::{output, progress};

/// Writes FINDINGS.md for the regime map in RESULTS: where kappa^2 > 0 is significant, how
/// the profiles depend on packing fraction, amplitude, training and plastic activity, the
/// static control, and where the inner wall loses contact (with the stores given by
/// --contact). Every number is computed from the stores, which are read, never changed.
#[derive(Args, Debug)]
pub struct FindingsArgs {
    /// The regime map's results directory.
    #[arg(value_name = "RESULTS")]
    results: PathBuf,
    /// Further stores whose contact-loss onsets are reported too (repeatable).
    #[arg(long, value_name = "STORE")]
    contact: Vec<PathBuf>,
    /// Further stores whose stroboscopic records (each analysed period's end against the one
    /// before) are reported too (repeatable).
    #[arg(long, value_name = "STORE")]
    strobe: Vec<PathBuf>,
    /// Output file (default: RESULTS/FINDINGS.md).
    #[arg(long, value_name = "FILE")]
    out: Option<PathBuf>,
}

/// Runs `kappa findings`.
pub fn run(a: &FindingsArgs) -> anyhow::Result<()> {
    let out = a.out.clone().unwrap_or_else(|| a.results.join("FINDINGS.md"));
    for dir in std::iter::once(&a.results).chain(&a.contact).chain(&a.strobe) {
        kappa_runner::plan::ensure_plans(dir).fail(Failure::Compute, format!("reading the sweeps kept in {}", dir.display()))?;
    }
    let contact: Vec<&std::path::Path> = a.contact.iter().map(PathBuf::as_path).collect();
    let strobe: Vec<&std::path::Path> = a.strobe.iter().map(PathBuf::as_path).collect();
    progress::with_spinner("refitting the stores' profiles", || {
        kappa_report::write_findings(&a.results, &contact, &strobe, &out)
    })
    .fail(Failure::Compute, format!("the findings of {}", a.results.display()))?;
    output::print_line(&format!("findings: {}", out.display()))
}
