//! Writes the report of a result store until `kappa report` is wired into the CLI:
//! `cargo run -p kappa-report --release --example report -- RESULTS_DIR [OUT_DIR]`.

use std::path::PathBuf;
use std::process::ExitCode;

fn main() -> ExitCode {
    let mut args = std::env::args_os().skip(1);
    let Some(results) = args.next().map(PathBuf::from) else {
        eprintln!("usage: report RESULTS_DIR [OUT_DIR]");
        return ExitCode::from(2);
    };
    let out = args.next().map(PathBuf::from).unwrap_or_else(|| kappa_report::default_out_dir(&results));
    match kappa_report::write_report(&results, &out) {
        Ok(s) => {
            println!(
                "{}: {} figures, {} files; tasks {} done, {} failed, {} missing of {}; flags {:?}",
                s.index_html.display(),
                s.figures,
                s.files.len(),
                s.tasks_done,
                s.tasks_failed,
                s.tasks_missing,
                s.tasks_total,
                s.flags
            );
            ExitCode::SUCCESS
        }
        Err(e) => {
            eprintln!("error: {e}");
            ExitCode::FAILURE
        }
    }
}
