//! Parity of kappa's simulator with LAMMPS (Debian's `lmp`, 29 Sep 2021), ISSUE 2 "Done when":
//!
//! 1. a packing prepared by LAMMPS itself (`tests/lammps/prepare_annulus.in`: random placement,
//!    soft push, both walls closing in, damped relaxation), read back by kappa: the step-0
//!    forces, walls and damping included, agree to 1e-12 of the largest force;
//! 2. the same for a packing prepared by kappa and exported with kappa's data-file writer;
//! 3. 1000 steps of oscillating drive from rest, on both packings: positions within 1e-11 and
//!    velocities within 1e-10 of the LAMMPS dump at step 1000 (forces reported).
//!
//! LAMMPS's own round-off floor (changing only the pair summation order) is about 1e-14 in
//! positions, 4e-13 in velocities and 5e-11 in forces after such a drive (docs/lammps.md), so
//! the tolerances leave a margin of about 100x over a correct reimplementation.
//! Each test prints its measured deviations. Without `lmp` the tests print a note and pass,
//! unless KAPPA_REQUIRE_TOOLS=1 (CI), where they fail.

use std::path::{Path, PathBuf};
use std::sync::OnceLock;

use kappa_lammps::runner::{lmp_for_test, run_deck, run_deck_with_vars};
use kappa_lammps::state::{DeckDrive, deck_of, disks_of, state_of};
use kappa_lammps::{DataFile, DeckParams, DeckRun, DiskTable, Disks, DumpReader};
use kappa_sim::{OscillatingDrive, PackingParams, SimParams, Simulation, State, WallModel, prepare_packing};

const KN: f64 = 2e4;
const GAMMA_N: f64 = 500.0;
const NU: f64 = 0.9;
const DT: f64 = 1e-3;
const SKIN: f64 = 0.3;
/// Walls of the LAMMPS-prepared packing (500 + 500 disks, phi = 0.849).
const LMP_R_IN: f64 = 4.0;
const LMP_R_OUT: f64 = 21.25;
/// How far the inner wall is pushed out of a relaxed packing for the step-0 force tests. In
/// mechanical equilibrium the net forces are residuals of contact forces a thousand times
/// larger, and "1e-12 of the largest force" would measure the residual, not the forces; pressed,
/// the inner disks carry net forces of the size of the contact forces.
const PRESS: f64 = 0.02;
/// The drive: r_in(t) = r_in0 - DELTA sin(2 pi t / PERIOD); 1000 steps are one period.
const DELTA: f64 = 0.05;
const PERIOD: f64 = 1.0;
const DRIVE_STEPS: u64 = 1000;

/// A directory under the system temp dir, removed when dropped.
struct Scratch(PathBuf);

impl Scratch {
    fn new(name: &str) -> Self {
        let dir = std::env::temp_dir().join(format!("kappa-parity-{name}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).expect("create a scratch directory");
        Self(dir)
    }
    fn path(&self, file: &str) -> PathBuf {
        self.0.join(file)
    }
}

impl Drop for Scratch {
    fn drop(&mut self) {
        if !std::thread::panicking() {
            let _ = std::fs::remove_dir_all(&self.0);
        }
    }
}

/// `tests/lammps/` of the repository, from this file's package (the root package or
/// `crates/lammps`: the file runs unchanged in either).
fn deck_dir() -> PathBuf {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    [root.join("tests/lammps"), root.join("../../tests/lammps")]
        .into_iter()
        .find(|d| d.join("prepare_annulus.in").is_file())
        .expect("tests/lammps/prepare_annulus.in")
}

/// The LAMMPS-prepared packing's data file, as LAMMPS's `write_data` wrote it (run once).
fn lammps_packing(lmp: &Path) -> &'static str {
    static DATA: OnceLock<String> = OnceLock::new();
    DATA.get_or_init(|| {
        let dir = Scratch::new("prepare");
        let deck = dir.path("prepare_annulus.in");
        std::fs::copy(deck_dir().join("prepare_annulus.in"), &deck).expect("copy the preparation deck");
        let vars = [
            ("seed", "4242".to_string()),
            ("n_small", "500".to_string()),
            ("n_large", "500".to_string()),
            ("r_in", format!("{LMP_R_IN:?}")),
            ("r_out", format!("{LMP_R_OUT:?}")),
            ("out", "packing.data".to_string()),
        ];
        run_deck_with_vars(lmp, &deck, &vars).expect("LAMMPS prepares a packing");
        std::fs::read_to_string(dir.path("packing.data")).expect("read LAMMPS's data file")
    })
}

fn sim_params() -> SimParams {
    sim_params_with(false)
}

fn sim_params_with(limit_damping: bool) -> SimParams {
    SimParams {
        kn: KN,
        gamma_n: GAMMA_N,
        nu: NU,
        wall_model: WallModel::Lammps,
        limit_damping,
        dt: DT,
        skin: SKIN,
        ..SimParams::default()
    }
}

/// A kappa state from a data file's disks, every mass 1.
fn state_from_disks(d: &Disks, r_in: f64, r_out: f64) -> State {
    state_of(d, r_in, r_out).expect("a valid state")
}

/// The deck of the tests' force field and drive.
fn deck(r_in0: f64, r_out: f64, run: DeckRun) -> DeckParams {
    let drive = DeckDrive {
        r_in0,
        delta: DELTA,
        period: PERIOD,
    };
    deck_of(&sim_params(), r_out, drive, run)
}

/// Runs a deck on `dir/state.data`; returns the dump frame of the last step, sorted by id.
fn run_lammps(lmp: &Path, dir: &Scratch, params: &DeckParams) -> DiskTable {
    let deck = dir.path("in.kappa");
    params.write(&deck).expect("write the deck");
    run_deck(lmp, &deck).expect("LAMMPS runs the deck");
    let last = DumpReader::open(dir.path("traj.dump"))
        .expect("open the dump")
        .map(|f| f.expect("a well-formed dump frame"))
        .last()
        .expect("the dump has a frame");
    let want = match params.run {
        DeckRun::ForcesOnly => 0,
        DeckRun::Drive { steps, .. } | DeckRun::Bench { steps } => steps,
    };
    assert_eq!(last.timestep, want, "the dump's last frame is the run's last step");
    DiskTable::from_frame(&last).expect("the dump has vx vy fx fy")
}

/// Largest absolute differences between kappa's state and a LAMMPS dump frame.
#[derive(Debug)]
struct Deviation {
    position: f64,
    velocity: f64,
    force: f64,
    max_force: f64,
}

fn deviation(state: &State, lammps: &DiskTable) -> Deviation {
    let k = state.sorted_by_id();
    assert_eq!(k.len(), lammps.len(), "same number of disks");
    let mut d = Deviation {
        position: 0.0,
        velocity: 0.0,
        force: 0.0,
        max_force: 0.0,
    };
    for (i, r) in k.iter().enumerate() {
        assert_eq!(r.id, lammps.id[i], "same ids");
        d.position = d.position.max((r.x - lammps.x[i]).abs()).max((r.y - lammps.y[i]).abs());
        d.velocity = d.velocity.max((r.vx - lammps.vx[i]).abs()).max((r.vy - lammps.vy[i]).abs());
        d.force = d.force.max((r.fx - lammps.fx[i]).abs()).max((r.fy - lammps.fy[i]).abs());
        d.max_force = d.max_force.max(lammps.fx[i].abs()).max(lammps.fy[i].abs());
    }
    d
}

/// Step-0 forces of kappa and LAMMPS on the state in `dir/state.data`.
fn check_step0_forces(lmp: &Path, dir: &Scratch, state: State, what: &str) {
    let (r_in, r_out) = (state.r_in, state.r_out);
    let mut sim = Simulation::new(state, sim_params()).expect("kappa accepts the state");
    sim.setup_forces().expect("kappa computes forces");
    let loads = sim.wall_loads();
    assert!(
        loads.inner.contacts > 0 && loads.outer.contacts > 0,
        "{what}: both walls must press on disks (inner {}, outer {} contacts)",
        loads.inner.contacts,
        loads.outer.contacts
    );
    let lammps = run_lammps(lmp, dir, &deck(r_in, r_out, DeckRun::ForcesOnly));
    let d = deviation(sim.state(), &lammps);
    eprintln!(
        "{what}: step-0 forces: max |dF| = {:.3e} = {:.3e} of max |F| = {:.4e}; \
         wall contacts inner {}, outer {}; positions echoed to {:.1e}",
        d.force,
        d.force / d.max_force,
        d.max_force,
        loads.inner.contacts,
        loads.outer.contacts,
        d.position
    );
    assert_eq!(d.position, 0.0, "{what}: LAMMPS read the positions kappa used");
    assert!(
        d.force <= 1e-12 * d.max_force,
        "{what}: step-0 forces differ by {:.3e} of the largest",
        d.force / d.max_force
    );
}

/// kappa's state after the test drive of `state`.
fn kappa_drive(state: State, limit_damping: bool) -> State {
    let r_in0 = state.r_in;
    let mut sim = Simulation::new(state, sim_params_with(limit_damping)).expect("kappa accepts the state");
    let drive = OscillatingDrive::from_period(r_in0, DELTA, PERIOD, DT, 0).expect("a valid drive");
    sim.setup_forces().expect("kappa computes forces");
    drive.run(&mut sim, DRIVE_STEPS).expect("kappa drives the packing");
    sim.into_state()
}

/// LAMMPS's dump after the test drive of `dir/state.data`.
fn lammps_drive(lmp: &Path, dir: &Scratch, r_in0: f64, r_out: f64, limit: bool) -> DiskTable {
    let run = DeckRun::Drive {
        steps: DRIVE_STEPS,
        dump_every: DRIVE_STEPS,
    };
    run_lammps(
        lmp,
        dir,
        &DeckParams {
            limit_damping: limit,
            ..deck(r_in0, r_out, run)
        },
    )
}

/// 1000 drive steps from rest, kappa vs LAMMPS, on the state in `dir/state.data`.
fn check_drive(lmp: &Path, dir: &Scratch, state: State, what: &str) {
    let (r_in0, r_out) = (state.r_in, state.r_out);
    let kappa = kappa_drive(state, false);
    let lammps = lammps_drive(lmp, dir, r_in0, r_out, false);
    let d = deviation(&kappa, &lammps);
    eprintln!(
        "{what}: after {DRIVE_STEPS} drive steps: max |dx| = {:.3e}, max |dv| = {:.3e}, \
         max |dF| = {:.3e} ({:.3e} of max |F| = {:.4e})",
        d.position,
        d.velocity,
        d.force,
        d.force / d.max_force,
        d.max_force
    );
    assert!(d.position <= 1e-11, "{what}: positions differ by {:.3e} > 1e-11", d.position);
    assert!(d.velocity <= 1e-10, "{what}: velocities differ by {:.3e} > 1e-10", d.velocity);
}

/// The kappa packing of the tests: 1000 disks at phi = 0.85 (inner wall at rest radius 4),
/// velocities zero.
fn kappa_packing() -> &'static State {
    static STATE: OnceLock<State> = OnceLock::new();
    STATE.get_or_init(|| {
        let (mut state, _) = prepare_packing(&PackingParams::new(1000, 0.85, 7), &sim_params()).expect("kappa prepares a packing");
        state.zero_velocities();
        state
    })
}

/// Exports a kappa state with the crate's writer and reads it back: the state LAMMPS will see.
fn export(state: &State, dir: &Scratch) -> State {
    let data = DataFile::from_disks(&disks_of(state), state.r_out, "kappa parity test").expect("exportable");
    data.write(dir.path("state.data")).expect("write the data file");
    let back = DataFile::read(dir.path("state.data")).expect("read it back");
    assert_eq!(back, data, "the data file round-trips exactly");
    state_from_disks(&back.disks(), state.r_in, state.r_out)
}

#[test]
fn step0_forces_match_lammps_on_a_lammps_packing() {
    let Some(lmp) = lmp_for_test("step0_forces_match_lammps_on_a_lammps_packing") else {
        return;
    };
    let dir = Scratch::new("forces-lammps");
    let text = lammps_packing(&lmp);
    std::fs::write(dir.path("state.data"), text).unwrap();
    let data = DataFile::parse_str(text, "packing.data").expect("kappa reads LAMMPS's write_data output");
    assert!(data.has_velocities);
    // LAMMPS's own file, velocities (small, from the relaxation) included.
    let state = state_from_disks(&data.disks(), LMP_R_IN + PRESS, LMP_R_OUT);
    check_step0_forces(&lmp, &dir, state, "LAMMPS packing");
}

#[test]
fn step0_forces_match_lammps_on_a_kappa_packing() {
    let Some(lmp) = lmp_for_test("step0_forces_match_lammps_on_a_kappa_packing") else {
        return;
    };
    let dir = Scratch::new("forces-kappa");
    let mut state = export(kappa_packing(), &dir);
    state.r_in += PRESS;
    check_step0_forces(&lmp, &dir, state, "kappa packing");
}

#[test]
fn drive_matches_lammps_on_a_lammps_packing() {
    let Some(lmp) = lmp_for_test("drive_matches_lammps_on_a_lammps_packing") else {
        return;
    };
    let dir = Scratch::new("drive-lammps");
    let data = DataFile::parse_str(lammps_packing(&lmp), "packing.data").unwrap();
    let mut at_rest = data.disks();
    at_rest.vx.iter_mut().chain(at_rest.vy.iter_mut()).for_each(|v| *v = 0.0);
    let state = export(&state_from_disks(&at_rest, LMP_R_IN, LMP_R_OUT), &dir);
    check_drive(&lmp, &dir, state, "LAMMPS packing");
}

#[test]
fn drive_matches_lammps_on_a_kappa_packing() {
    let Some(lmp) = lmp_for_test("drive_matches_lammps_on_a_kappa_packing") else {
        return;
    };
    let dir = Scratch::new("drive-kappa");
    let state = export(kappa_packing(), &dir);
    check_drive(&lmp, &dir, state, "kappa packing");
}

#[test]
fn drive_with_limit_damping_matches_lammps() {
    let Some(lmp) = lmp_for_test("drive_with_limit_damping_matches_lammps") else {
        return;
    };
    let dir = Scratch::new("drive-limit");
    let data = DataFile::parse_str(lammps_packing(&lmp), "packing.data").unwrap();
    let mut at_rest = data.disks();
    at_rest.vx.iter_mut().chain(at_rest.vy.iter_mut()).for_each(|v| *v = 0.0);
    let state = export(&state_from_disks(&at_rest, LMP_R_IN, LMP_R_OUT), &dir);
    let clamped = kappa_drive(state.clone(), true);
    let unclamped = kappa_drive(state, false);
    let lammps = lammps_drive(&lmp, &dir, LMP_R_IN, LMP_R_OUT, true);
    let d = deviation(&clamped, &lammps);
    let effect = deviation(&unclamped, &lammps);
    eprintln!(
        "limit_damping drive: max |dx| = {:.3e}, max |dv| = {:.3e}, max |dF| = {:.3e}; \
         the clamp itself moves positions by {:.3e}",
        d.position, d.velocity, d.force, effect.position
    );
    assert!(effect.position > 1e-9, "the drive must make some contact attractive, or this tests nothing");
    assert!(d.position <= 1e-11, "positions differ by {:.3e} > 1e-11", d.position);
    assert!(d.velocity <= 1e-10, "velocities differ by {:.3e} > 1e-10", d.velocity);
}
