//! The `kappa` command line: argument parsing, rendering and exit codes only; the work lives in
//! the library crates. One module per command group; this file only wires them together.
//!
//! Exit codes (see [`exit`]): 0 success, 1 unexpected failure, 2 bad usage or parameter value,
//! 3 bad input file, 4 computation failed, 5 external tool (LAMMPS) missing or failed,
//! 6 output could not be written.

mod analyze;
mod bench;
mod demo;
mod drive;
mod exit;
mod fit;
mod force_field;
mod interop;
mod lammps;
mod output;
mod profile_csv;
mod progress;
mod theory;

use std::process::ExitCode;

use clap::Parser;

/// Dynamic screening by plasticity in amorphous solids: simulate, measure, fit, report.
///
/// Units are LAMMPS `lj` units throughout (lengths in the units of the disk radii 0.5 and 0.7,
/// masses in disk masses, time derived); profiles and fits are dimensionless (lengths in units
/// of r_out, times in units of t_c).
#[derive(Parser, Debug)]
#[command(name = "kappa", version, after_help = exit::EXIT_CODES_HELP)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(clap::Subcommand, Debug)]
enum Command {
    /// Prepare a packing, print its contact statistics, drive the inner wall briefly, summarize.
    Demo(demo::DemoArgs),
    /// LAMMPS interoperability: export a packing and deck, forces and drives of a data file.
    Lammps(lammps::LammpsArgs),
    /// Particle-steps per second of the drive phase (optionally against LAMMPS).
    Bench(bench::BenchArgs),
    /// Theory profiles f(chi), g(chi) of the elastic, closed-form or exact model.
    Theory(theory::TheoryArgs),
    /// Fit kappa and gamma0 to a measured profile (CSV with chi,f,g[,f_err,g_err]).
    Fit(fit::FitArgs),
    /// Radial profiles and fits from a LAMMPS `dump custom` trajectory.
    Analyze(analyze::AnalyzeArgs),
    /// Print version information.
    Version,
}

/// Runs the command line; maps errors to exit codes.
pub fn main() -> ExitCode {
    let cli = Cli::parse();
    let result = match cli.command {
        Command::Demo(args) => demo::run(&args),
        Command::Lammps(args) => lammps::run(&args),
        Command::Bench(args) => bench::run(&args),
        Command::Theory(args) => theory::run(&args),
        Command::Fit(args) => fit::run(&args),
        Command::Analyze(args) => analyze::run(&args),
        Command::Version => output::print_line(&format!("kappa {}", env!("CARGO_PKG_VERSION"))),
    };
    exit::report(result)
}
