//! The deck against real LAMMPS, on states small enough to check by hand: a pair of
//! overlapping disks, and disks pressed into each wall, with velocities, so that every force
//! term of docs/lammps.md (elastic, damping, viscous, the walls' signed-diameter curvature)
//! is exercised. Skips when `lmp` is absent, unless KAPPA_REQUIRE_TOOLS=1.

use std::path::PathBuf;

use kappa_lammps::runner::{bench_lammps, lmp_for_test, run_deck, time_deck};
use kappa_lammps::{DataFile, DeckParams, DeckRun, DiskTable, Disks, DumpReader};

fn scratch(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("kappa-lammps-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

/// A scratch directory holding the test state as `state.data`, the decks' data file.
fn scratch_with_state(name: &str) -> PathBuf {
    let dir = scratch(name);
    DataFile::from_disks(&disks(), R_OUT, "kappa deck test")
        .unwrap()
        .write(dir.join("state.data"))
        .unwrap();
    dir
}

const KN: f64 = 2e4;
const GN: f64 = 500.0;
const NU: f64 = 0.9;
const R_IN: f64 = 4.0;
const R_OUT: f64 = 10.0;

fn disks() -> Disks {
    Disks {
        id: vec![1, 2, 3, 4, 5],
        // 1-2 overlap in the bulk; 3 presses into the inner wall, 4 into the outer one;
        // 5 is free (only viscous damping).
        x: vec![6.0, 6.9, 4.45, -9.4, 0.0],
        y: vec![0.0, 0.3, 0.1, 0.2, -7.0],
        vx: vec![0.1, -0.2, -0.3, -0.05, 0.5],
        vy: vec![0.05, 0.1, 0.02, 0.3, -0.25],
        radius: vec![0.5, 0.7, 0.5, 0.7, 0.5],
    }
}

/// docs/lammps.md's formulas, in LAMMPS's operation order (pairs, inner wall, outer wall, viscous).
fn reference_forces(d: &Disks) -> (Vec<f64>, Vec<f64>) {
    let n = d.len();
    let (mut fx, mut fy) = (vec![0.0; n], vec![0.0; n]);
    for i in 0..n {
        for j in i + 1..n {
            let (dx, dy) = (d.x[i] - d.x[j], d.y[i] - d.y[j]);
            let rsq = dx * dx + dy * dy;
            let radsum = d.radius[i] + d.radius[j];
            if rsq >= radsum * radsum {
                continue;
            }
            let r = rsq.sqrt();
            let vnnr = (d.vx[i] - d.vx[j]) * dx + (d.vy[i] - d.vy[j]) * dy;
            let meff = 0.5;
            let damp = meff * GN * vnnr / rsq;
            let mut ccel = KN * (radsum - r) / r - damp;
            ccel *= ((radsum - r) * d.radius[i] * d.radius[j] / radsum).sqrt();
            fx[i] += dx * ccel;
            fy[i] += dy * ccel;
            fx[j] -= dx * ccel;
            fy[j] -= dy * ccel;
        }
    }
    for (wall_r, rwall, inner) in [(R_IN, 2.0 * R_IN, true), (R_OUT, -2.0 * R_OUT, false)] {
        for i in 0..n {
            let rc = (d.x[i] * d.x[i] + d.y[i] * d.y[i]).sqrt();
            let gap = if inner { rc - wall_r } else { wall_r - rc };
            if gap >= d.radius[i] {
                continue;
            }
            let (px, py) = (d.x[i] * wall_r / rc, d.y[i] * wall_r / rc);
            let (dx, dy) = (d.x[i] - px, d.y[i] - py);
            let rsq = dx * dx + dy * dy;
            let r = rsq.sqrt();
            let vnnr = d.vx[i] * dx + d.vy[i] * dy;
            let damp = GN * vnnr / rsq;
            let mut ccel = KN * (d.radius[i] - r) / r - damp;
            ccel *= ((d.radius[i] - r) * d.radius[i] * rwall / (rwall + d.radius[i])).sqrt();
            fx[i] += dx * ccel;
            fy[i] += dy * ccel;
        }
    }
    for i in 0..n {
        fx[i] -= NU * d.vx[i];
        fy[i] -= NU * d.vy[i];
    }
    (fx, fy)
}

fn params(run: DeckRun) -> DeckParams {
    DeckParams {
        kn: KN,
        gamma_n: GN,
        limit_damping: false,
        nu: NU,
        dt: 1e-4,
        r_in0: R_IN,
        r_out: R_OUT,
        delta: 0.05,
        period: DeckParams::period_of(3.0),
        skin: 0.3,
        thermo_every: 0,
        data_file: "state.data".into(),
        dump_file: "traj.dump".into(),
        run,
    }
}

/// Checks a LAMMPS dump of the five-disk state against the formulas.
fn check_against_formulas(frame: &kappa_lammps::Frame) {
    let d = disks();
    let t = DiskTable::from_frame(frame).unwrap();
    assert_eq!(t.id, d.id);
    // The state reaches LAMMPS and comes back unchanged.
    assert_eq!((&t.x, &t.y, &t.vx, &t.vy), (&d.x, &d.y, &d.vx, &d.vy));
    let (fx, fy) = reference_forces(&d);
    let fmax = fx.iter().chain(&fy).fold(0.0f64, |m, f| m.max(f.abs()));
    assert!(fmax > 100.0, "the test state must have real contacts (max |F| = {fmax})");
    for i in 0..d.len() {
        for (lammps, reference, name) in [(t.fx[i], fx[i], "fx"), (t.fy[i], fy[i], "fy")] {
            assert!(
                (lammps - reference).abs() <= 1e-13 * fmax,
                "disk {}: {name} LAMMPS {lammps:e} vs formula {reference:e}",
                d.id[i]
            );
        }
    }
}

/// Golden files from LAMMPS (`tests/lammps/five_disks/`): the data file and deck this crate
/// renders, and the dump LAMMPS 29 Sep 2021 wrote from them. Checked without `lmp`, so the
/// readers always see real LAMMPS output; `KAPPA_REGENERATE_GOLDEN=1` rewrites them with `lmp`.
#[test]
fn golden_five_disk_dump_from_lammps() {
    let dir = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../tests/lammps/five_disks");
    let data = DataFile::from_disks(&disks(), R_OUT, "kappa deck test").unwrap();
    let deck = params(DeckRun::ForcesOnly);
    if std::env::var("KAPPA_REGENERATE_GOLDEN").as_deref() == Ok("1") {
        let lmp = kappa_lammps::runner::find_lmp().expect("regenerating golden files needs lmp");
        let paths = kappa_lammps::write_export(&dir, &data, &deck).unwrap();
        run_deck(&lmp, &paths.deck).unwrap();
    }
    let mut rendered = Vec::new();
    data.write_to(&mut rendered).unwrap();
    let read = |f: &str| std::fs::read_to_string(dir.join(f)).unwrap_or_else(|e| panic!("{f}: {e}"));
    assert_eq!(read("state.data"), String::from_utf8(rendered).unwrap(), "data file writer changed");
    assert_eq!(read("in.kappa"), deck.render().unwrap(), "deck changed: regenerate the golden files");
    let frames: Vec<_> = DumpReader::open(dir.join("traj.dump")).unwrap().map(Result::unwrap).collect();
    assert_eq!(frames.len(), 1);
    check_against_formulas(&frames[0]);
}

#[test]
fn forces_only_deck_reproduces_the_documented_forces() {
    let Some(lmp) = lmp_for_test("forces_only_deck_reproduces_the_documented_forces") else {
        return;
    };
    let dir = scratch_with_state("forces");
    params(DeckRun::ForcesOnly).write(dir.join("in.forces")).unwrap();
    run_deck(&lmp, &dir.join("in.forces")).unwrap();
    let frames: Vec<_> = DumpReader::open(dir.join("traj.dump")).unwrap().map(Result::unwrap).collect();
    assert_eq!(frames.len(), 1);
    check_against_formulas(&frames[0]);
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn drive_deck_runs_and_is_timed() {
    let Some(lmp) = lmp_for_test("drive_deck_runs_and_is_timed") else {
        return;
    };
    let dir = scratch_with_state("drive");
    params(DeckRun::Drive { steps: 200, dump_every: 100 }).write(dir.join("in.drive")).unwrap();
    let lt = time_deck(&lmp, &dir.join("in.drive")).unwrap();
    assert_eq!((lt.steps, lt.atoms, lt.procs), (200, 5, 1));
    assert!(lt.particle_steps_per_s() > 0.0);
    let steps: Vec<u64> = DumpReader::open(dir.join("traj.dump")).unwrap().map(|f| f.unwrap().timestep).collect();
    assert_eq!(steps, [0, 100, 200]);
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn limit_damping_deck_is_accepted() {
    let Some(lmp) = lmp_for_test("limit_damping_deck_is_accepted") else {
        return;
    };
    let dir = scratch_with_state("limit");
    DeckParams {
        limit_damping: true,
        ..params(DeckRun::ForcesOnly)
    }
    .write(dir.join("in.limit"))
    .unwrap();
    run_deck(&lmp, &dir.join("in.limit")).unwrap();
    let frame = DumpReader::open(dir.join("traj.dump")).unwrap().next().unwrap().unwrap();
    // No contact of this state separates fast enough for the clamp to act.
    check_against_formulas(&frame);
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn bench_exports_and_times_without_a_dump() {
    let Some(lmp) = lmp_for_test("bench_exports_and_times_without_a_dump") else {
        return;
    };
    let dir = scratch("bench");
    let data = DataFile::from_disks(&disks(), R_OUT, "kappa bench test").unwrap();
    let lt = bench_lammps(&lmp, &dir.join("export"), &data, &params(DeckRun::ForcesOnly), 300, 1).unwrap();
    assert_eq!((lt.steps, lt.atoms), (300, 5));
    assert!(lt.particle_steps_per_s().is_finite() && lt.particle_steps_per_s() > 0.0);
    assert!(dir.join("export/state.data").is_file() && dir.join("export/in.kappa").is_file());
    assert!(!dir.join("export/traj.dump").exists(), "a bench deck writes no dump");
    let _ = std::fs::remove_dir_all(&dir);
}
