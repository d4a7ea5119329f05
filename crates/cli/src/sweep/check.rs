//! `kappa check`: validate a sweep file.

use std::path::PathBuf;

use crate::exit::{Fail, Failure};
use crate::output;

use super::load::load;

/// Validate a sweep file: every problem with its file, line, column, key and what is allowed.
#[derive(clap::Args, Debug)]
pub struct CheckArgs {
    /// The sweep file (TOML).
    pub sweep: PathBuf,
}

/// `kappa check`.
pub fn check(args: &CheckArgs) -> anyhow::Result<()> {
    let loaded = load(&args.sweep)?;
    let graph = kappa_sweep::expand(&loaded).fail(Failure::Input, "expanding the sweep")?;
    output::print_line(&format!(
        "{}: ok: {} packing(s), {} task(s), {} point(s)",
        args.sweep.display(),
        graph.packings.len(),
        graph.tasks.len(),
        graph.aggregates.len()
    ))
}
