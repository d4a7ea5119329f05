//! The `kappa` binary: a thin shell around `kappa-cli`.
fn main() -> std::process::ExitCode {
    kappa_cli::main()
}
