//! The `kappa` command line: argument parsing and rendering only; the work lives in the
//! library crates.
use std::process::ExitCode;

use clap::Parser;

/// Dynamic screening by plasticity in amorphous solids: simulate, measure, fit, report.
#[derive(Parser, Debug)]
#[command(name = "kappa", version, about)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(clap::Subcommand, Debug)]
enum Command {
    /// Print version information.
    Version,
}

/// Run the command line; maps errors to exit codes.
pub fn main() -> ExitCode {
    let cli = Cli::parse();
    match cli.command {
        Command::Version => {
            println!("kappa {}", env!("CARGO_PKG_VERSION"));
            ExitCode::SUCCESS
        }
    }
}
