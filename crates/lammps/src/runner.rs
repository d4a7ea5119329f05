//! Running `lmp` on a deck and reading its timing.

use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::Instant;

use crate::error::LammpsError;

/// The `lmp` to use: `$KAPPA_LMP` if set and non-empty, else the first `lmp` on `PATH`.
pub fn find_lmp() -> Option<PathBuf> {
    if let Some(p) = std::env::var_os("KAPPA_LMP").filter(|p| !p.is_empty()) {
        return Some(PathBuf::from(p));
    }
    let path = std::env::var_os("PATH")?;
    std::env::split_paths(&path).map(|dir| dir.join("lmp")).find(|p| p.is_file())
}

/// For tests that need LAMMPS: the `lmp` to use, or `None` after printing why the test is
/// skipped. With `KAPPA_REQUIRE_TOOLS=1` (as in CI) a missing `lmp` panics instead, so a
/// machine without LAMMPS cannot pass for one that ran the parity tests.
pub fn lmp_for_test(test: &str) -> Option<PathBuf> {
    match find_lmp() {
        Some(lmp) => Some(lmp),
        None if std::env::var("KAPPA_REQUIRE_TOOLS").as_deref() == Ok("1") => {
            panic!("{test}: `lmp` not found on PATH (nor $KAPPA_LMP) and KAPPA_REQUIRE_TOOLS=1; install Debian's `lammps`")
        }
        None => {
            eprintln!("note: {test} skipped: `lmp` not found on PATH (install Debian's `lammps`, or set KAPPA_LMP)");
            None
        }
    }
}

/// One `Loop time of T on P procs for S steps with N atoms` line of a LAMMPS log.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LoopTime {
    /// Wall-clock seconds of the run loop (setup excluded).
    pub seconds: f64,
    /// MPI processes.
    pub procs: u64,
    /// Time steps.
    pub steps: u64,
    /// Atoms.
    pub atoms: u64,
}

impl LoopTime {
    /// Particle-steps per second: atoms * steps / seconds.
    pub fn particle_steps_per_s(&self) -> f64 {
        self.atoms as f64 * self.steps as f64 / self.seconds
    }

    /// Parses one log line; `None` if it is not a loop-time line.
    pub fn parse_line(line: &str) -> Option<Self> {
        let rest = line.trim().strip_prefix("Loop time of ")?;
        let t: Vec<&str> = rest.split_whitespace().collect();
        match t.as_slice() {
            [secs, "on", procs, "procs", "for", steps, "steps", "with", atoms, "atoms", ..] => Some(Self {
                seconds: secs.parse().ok()?,
                procs: procs.parse().ok()?,
                steps: steps.parse().ok()?,
                atoms: atoms.parse().ok()?,
            }),
            _ => None,
        }
    }
}

/// Every loop-time line of a LAMMPS log, in order (one per `run`).
pub fn parse_loop_times(log: &str) -> Vec<LoopTime> {
    log.lines().filter_map(LoopTime::parse_line).collect()
}

/// The outcome of one LAMMPS invocation.
#[derive(Debug, Clone)]
pub struct LammpsRun {
    /// Standard output (LAMMPS's screen log).
    pub output: String,
    /// Its loop-time lines, one per `run` in the deck.
    pub loop_times: Vec<LoopTime>,
    /// Wall-clock seconds of the whole process, start-up included.
    pub wall_seconds: f64,
}

/// Runs `lmp -in DECK -log none` in the deck's directory (so the deck's relative file names
/// resolve there), with one OpenMP thread. Fails with LAMMPS's last output lines if it fails.
pub fn run_deck(lmp: &Path, deck: &Path) -> Result<LammpsRun, LammpsError> {
    run_deck_with_vars(lmp, deck, &[])
}

/// [`run_deck`] with index-style variables given on the command line (`-var NAME VALUE`).
pub fn run_deck_with_vars(lmp: &Path, deck: &Path, vars: &[(&str, String)]) -> Result<LammpsRun, LammpsError> {
    run(lmp, deck, vars, 1)
}

/// [`run_deck`] on `procs` MPI processes (`mpirun -np PROCS lmp ...`; plain `lmp` for 1).
pub fn run_deck_mpi(lmp: &Path, deck: &Path, procs: u32) -> Result<LammpsRun, LammpsError> {
    run(lmp, deck, &[], procs.max(1))
}

fn run(lmp: &Path, deck: &Path, vars: &[(&str, String)], procs: u32) -> Result<LammpsRun, LammpsError> {
    let dir = deck.parent().filter(|d| !d.as_os_str().is_empty()).unwrap_or(Path::new("."));
    let name = deck.file_name().ok_or_else(|| LammpsError::InvalidInput {
        what: "LAMMPS run",
        reason: format!("deck path {} has no file name", deck.display()),
    })?;
    let (program, mut cmd) = if procs > 1 {
        let mut c = Command::new("mpirun");
        c.arg("-np").arg(procs.to_string()).arg(lmp);
        // Open MPI refuses to run as root without these (CI runs as root); others ignore them.
        c.env("OMPI_ALLOW_RUN_AS_ROOT", "1").env("OMPI_ALLOW_RUN_AS_ROOT_CONFIRM", "1");
        (PathBuf::from("mpirun"), c)
    } else {
        (lmp.to_path_buf(), Command::new(lmp))
    };
    cmd.arg("-in")
        .arg(name)
        .args(["-log", "none", "-nocite"])
        .args(vars.iter().flat_map(|(name, value)| ["-var", name, value.as_str()]))
        .current_dir(dir)
        .env("OMP_NUM_THREADS", "1");
    let start = Instant::now();
    let out = cmd.output().map_err(|source| LammpsError::Spawn {
        program: program.clone(),
        source,
    })?;
    let wall_seconds = start.elapsed().as_secs_f64();
    let output = String::from_utf8_lossy(&out.stdout).into_owned();
    // LAMMPS reports input errors on stdout and may still exit 0 under some MPI launchers.
    let failed = !out.status.success() || output.lines().any(|l| l.starts_with("ERROR"));
    if failed {
        let stderr = String::from_utf8_lossy(&out.stderr);
        let all: Vec<&str> = output.lines().chain(stderr.lines()).collect();
        let tail = all[all.len().saturating_sub(15)..].join("\n");
        return Err(LammpsError::LammpsFailed {
            program,
            status: out.status,
            tail,
        });
    }
    Ok(LammpsRun {
        loop_times: parse_loop_times(&output),
        output,
        wall_seconds,
    })
}

/// Runs a deck and returns the timing of its last `run`: LAMMPS's particle-steps per second
/// is `LoopTime::particle_steps_per_s` of the result. Meant for `kappa bench --compare-lammps`
/// with a deck rendered with [`crate::DeckRun::Bench`] (no dump, so no output in the loop).
pub fn time_deck(lmp: &Path, deck: &Path) -> Result<LoopTime, LammpsError> {
    time_deck_mpi(lmp, deck, 1)
}

/// [`time_deck`] on `procs` MPI processes.
pub fn time_deck_mpi(lmp: &Path, deck: &Path, procs: u32) -> Result<LoopTime, LammpsError> {
    let run = run_deck_mpi(lmp, deck, procs)?;
    run.loop_times
        .last()
        .copied()
        .ok_or_else(|| LammpsError::NoLoopTime { deck: deck.to_path_buf() })
}

/// Exports `data` and a [`crate::DeckRun::Bench`] deck into `dir`, runs it on `procs` MPI
/// processes and returns LAMMPS's timing: the one call behind `kappa bench --compare-lammps`.
/// `deck.run` is replaced by `Bench { steps }`.
pub fn bench_lammps(lmp: &Path, dir: &Path, data: &crate::DataFile, deck: &crate::DeckParams, steps: u64, procs: u32) -> Result<LoopTime, LammpsError> {
    let deck = crate::DeckParams {
        run: crate::DeckRun::Bench { steps },
        ..deck.clone()
    };
    let paths = crate::write_export(dir, data, &deck)?;
    time_deck_mpi(lmp, &paths.deck, procs)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parses_loop_time() {
        let log = "blah\nLoop time of 0.124294 on 1 procs for 1000 steps with 1000 atoms\n\nPerformance: ...\n";
        let lt = parse_loop_times(log);
        assert_eq!(
            lt,
            vec![LoopTime {
                seconds: 0.124294,
                procs: 1,
                steps: 1000,
                atoms: 1000
            }]
        );
        assert!((lt[0].particle_steps_per_s() - 1e6 / 0.124294).abs() < 1e-6);
        assert_eq!(LoopTime::parse_line("Loop time of x on 1 procs"), None);
    }
}
