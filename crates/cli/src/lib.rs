//! The `kappa` command line: argument parsing, rendering and exit codes only; the work lives in
//! the library crates. One module per command group; this file only wires them together.
//!
//! Exit codes (the `exit` module): 0 success, 1 unexpected failure, 2 bad usage or parameter
//! value, 3 bad input file, 4 computation failed, 5 external tool (LAMMPS) missing or failed,
//! 6 output could not be written.

// `!(x <= tol)` and `!(x > 0.0)` are used on purpose: they are true for NaN, which must fail
// every check.
#![allow(clippy::neg_cmp_op_on_partial_ord)]

mod analyze;
mod bench;
mod demo;
mod drive;
mod drive_args;
mod exit;
mod findings;
mod fit;
mod force_field;
mod interop;
mod lammps;
mod model_arg;
mod moduli;
mod output;
mod profile_csv;
mod progress;
mod reconcile;
mod shell;
mod slurm;
mod sweep;
mod theory;

use std::process::ExitCode;

use clap::{CommandFactory, FromArgMatches};

/// Dynamic screening by plasticity in amorphous solids: simulate, measure, fit, report.
///
/// Units are LAMMPS `lj` units throughout (lengths in the units of the disk radii 0.5 and 0.7,
/// masses in disk masses, time derived); profiles and fits are dimensionless (lengths in units
/// of r_out, times in units of t_c).
#[derive(clap::Parser, Debug)]
#[command(name = "kappa", after_help = exit::EXIT_CODES_HELP, term_width = 100)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

/// The commands; each one's help is the doc comment of its argument struct.
#[derive(clap::Subcommand, Debug)]
enum Command {
    Demo(demo::DemoArgs),
    Lammps(lammps::LammpsArgs),
    Bench(bench::BenchArgs),
    Theory(theory::TheoryArgs),
    Fit(fit::FitArgs),
    Analyze(analyze::AnalyzeArgs),
    Moduli(moduli::ModuliArgs),
    Check(sweep::CheckArgs),
    Plan(sweep::PlanArgs),
    Run(sweep::RunArgs),
    Status(sweep::StatusArgs),
    Explain(sweep::ExplainArgs),
    Export(sweep::ExportArgs),
    Task(sweep::TaskArgs),
    Report(sweep::ReportArgs),
    Reconcile(reconcile::ReconcileArgs),
    Findings(findings::FindingsArgs),
    Slurm(slurm::SlurmArgs),
    Clean(sweep::CleanArgs),
    Completions(shell::CompletionsArgs),
    Man(shell::ManArgs),
    /// Print version information (with the commit the binary was built from).
    Version,
}

/// `0.1.0 (commit <sha>)`: the package version and the commit the binary was built from, the
/// one every stored file's provenance records (embedded by crates/runner/build.rs).
fn version() -> String {
    let commit = kappa_runner::run::git_commit().unwrap_or_else(|| "unknown".into());
    format!("{} (commit {commit})", env!("CARGO_PKG_VERSION"))
}

/// The whole command line as clap sees it, version included (also what the completions and
/// the man page are generated from).
pub(crate) fn command() -> clap::Command {
    Cli::command().version(version())
}

/// Runs the command line; maps errors to exit codes.
pub fn main() -> ExitCode {
    let cli = Cli::from_arg_matches(&command().get_matches()).unwrap_or_else(|e| e.exit());
    let result = match cli.command {
        Command::Demo(args) => demo::run(&args),
        Command::Lammps(args) => lammps::run(&args),
        Command::Bench(args) => bench::run(&args),
        Command::Theory(args) => theory::run(&args),
        Command::Fit(args) => fit::run(&args),
        Command::Analyze(args) => analyze::run(&args),
        Command::Moduli(args) => moduli::run(&args),
        Command::Check(args) => sweep::check(&args),
        Command::Plan(args) => sweep::plan(&args),
        Command::Run(args) => sweep::run(&args),
        Command::Status(args) => sweep::status(&args),
        Command::Explain(args) => sweep::explain(&args),
        Command::Export(args) => sweep::export(&args),
        Command::Task(args) => sweep::task(&args),
        Command::Report(args) => sweep::report(&args),
        Command::Reconcile(args) => reconcile::run(&args),
        Command::Findings(args) => findings::run(&args),
        Command::Slurm(args) => slurm::run(&args),
        Command::Clean(args) => sweep::clean(&args),
        Command::Completions(args) => shell::completions(&args, command()),
        Command::Man(args) => shell::man(&args, command()),
        Command::Version => output::print_line(&format!("kappa {}", version())),
    };
    exit::report(result)
}
