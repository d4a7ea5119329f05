//! `kappa lammps export --packing P`: a packing a sweep stored, as a LAMMPS data file with the
//! same positions, radii and velocities, bit for bit.

use std::path::{Path, PathBuf};
use std::process::Command;

use kappa_lammps::DataFile;

fn kappa(args: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_kappa")).args(args).output().expect("run kappa")
}

/// One packing of the smoke sweep (seed 1), prepared by `kappa run`; its packing.h5.
fn stored_packing(dir: &Path) -> PathBuf {
    let text = std::fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join("workflows/smoke.toml"))
        .unwrap()
        .replace("seeds = 2", "seeds = [1]")
        .replace("omega = [2.0, 4.0]", "omega = [4.0]");
    let sweep = dir.join("one.toml");
    std::fs::write(&sweep, text).unwrap();
    let results = dir.join("results");
    let out = kappa(&["run", sweep.to_str().unwrap(), "--results", results.to_str().unwrap()]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    std::fs::read_dir(results.join("packings"))
        .unwrap()
        .next()
        .unwrap()
        .unwrap()
        .path()
        .join("packing.h5")
}

#[test]
fn a_stored_packing_exports_to_a_data_file_with_the_same_disks() {
    let dir = tempfile::tempdir().unwrap();
    let packing = stored_packing(dir.path());
    let out = dir.path().join("lmp");
    let run = kappa(&[
        "lammps",
        "export",
        "--packing",
        packing.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
        "--json",
    ]);
    assert!(run.status.success(), "{}", String::from_utf8_lossy(&run.stderr));
    let summary: serde_json::Value = serde_json::from_slice(&run.stdout).unwrap();
    let (stored, _, _) = kappa_store::read_packing(&packing).unwrap();
    assert_eq!(summary["packing_id"], stored.id.as_str());
    // serde_json reads floats to within an ulp or so; the data file is the exact record.
    assert!((summary["r_out"].as_f64().unwrap() - stored.state.r_out).abs() <= 1e-14 * stored.state.r_out);
    let data = DataFile::read(out.join("state.data")).unwrap();
    let disks = data.disks();
    let want = stored.state.sorted_by_id();
    assert_eq!(disks.len(), want.len());
    for (i, w) in want.iter().enumerate() {
        assert_eq!(
            (disks.id[i], disks.x[i], disks.y[i], disks.radius[i]),
            (w.id, w.x, w.y, w.radius),
            "disk {i} differs"
        );
        assert_eq!((disks.vx[i], disks.vy[i]), (w.vx, w.vy));
    }
    // The box holds the outer wall with room for a disk pressed into it; types by size.
    assert!(data.bounds.hi[0] > stored.state.r_out);
    assert!(data.atoms.iter().all(|a| a.atom_type == if a.radius() == 0.5 { 1 } else { 2 }));
    // The packing's directory names it as well; a missing file and a mixed request fail.
    let again = dir.path().join("again");
    let parent = packing.parent().unwrap().to_str().unwrap();
    assert!(
        kappa(&["lammps", "export", "--packing", parent, "--out", again.to_str().unwrap()])
            .status
            .success()
    );
    assert_eq!(std::fs::read(again.join("state.data")).unwrap(), std::fs::read(out.join("state.data")).unwrap());
    let missing = kappa(&["lammps", "export", "--packing", "/nonexistent/packing.h5", "--out", again.to_str().unwrap()]);
    assert_eq!(missing.status.code(), Some(3), "{}", String::from_utf8_lossy(&missing.stderr));
    let mixed = kappa(&["lammps", "export", "--packing", parent, "--n", "100", "--out", again.to_str().unwrap()]);
    assert_eq!(mixed.status.code(), Some(2));
    let neither = kappa(&["lammps", "export", "--out", again.to_str().unwrap()]);
    assert_eq!(neither.status.code(), Some(2));
}
