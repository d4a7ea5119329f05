//! `[execution] trajectory = "lammps-dump" | "both"` through `kappa run`: every checkpoint
//! interval of a task leaves a LAMMPS dump segment (next to its MCAP one with "both") that
//! kappa's dump reader reads, with the packing's walls and disks, and recording changes no
//! result.

use std::path::{Path, PathBuf};
use std::process::Command;

use kappa_lammps::DumpReader;

fn repo(rel: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join(rel)
}

/// Runs one task of the smoke sweep (seed 1, omega 4) with `execution` appended to its
/// `[execution]` table; returns the results directory.
fn run_one(dir: &Path, name: &str, execution: &str) -> PathBuf {
    let text = std::fs::read_to_string(repo("workflows/smoke.toml"))
        .unwrap()
        .replace("seeds = 2", "seeds = [1]")
        .replace("omega = [2.0, 4.0]", "omega = [4.0]")
        .replace("checkpoint_every = 400", &format!("checkpoint_every = 400\n{execution}"));
    let sweep = dir.join(format!("{name}.toml"));
    std::fs::write(&sweep, text).unwrap();
    let results = dir.join(name);
    let out = Command::new(env!("CARGO_BIN_EXE_kappa"))
        .args(["run", sweep.to_str().unwrap(), "--results", results.to_str().unwrap()])
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    results
}

fn only_task(results: &Path) -> PathBuf {
    let tasks: Vec<PathBuf> = std::fs::read_dir(results.join("tasks")).unwrap().map(|e| e.unwrap().path()).collect();
    assert_eq!(tasks.len(), 1);
    tasks[0].clone()
}

fn files_with(dir: &Path, ext: &str) -> Vec<PathBuf> {
    let mut v: Vec<PathBuf> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|e| e == ext))
        .collect();
    v.sort();
    v
}

#[test]
fn lammps_dump_trajectories_hold_the_packing_and_change_no_result() {
    let dir = tempfile::tempdir().unwrap();
    let plain = run_one(dir.path(), "plain", "");
    let both = run_one(dir.path(), "both", "trajectory = \"both\"\nframe_stride = 300");
    let dump_only = run_one(dir.path(), "dump", "trajectory = \"lammps-dump\"\nframe_stride = 300");
    let result = |d: &Path| format!("{:?}", kappa_store::read_stored_result(only_task(d).join("result.h5")).unwrap().result);
    assert_eq!(result(&plain), result(&both), "recording a trajectory changes no result");
    assert_eq!(result(&plain), result(&dump_only));
    assert_eq!(
        only_task(&plain).file_name(),
        only_task(&both).file_name(),
        "execution settings are not in the id"
    );

    let traj = only_task(&both).join("trajectory");
    let (mcaps, dumps) = (files_with(&traj, "mcap"), files_with(&traj, "dump"));
    assert!(dumps.len() > 3, "one segment per checkpoint interval: {dumps:?}");
    assert_eq!(mcaps.len(), dumps.len(), "\"both\" writes both files of every segment");
    assert_eq!(files_with(&only_task(&dump_only).join("trajectory"), "mcap"), Vec::<PathBuf>::new());

    let packing_dir = std::fs::read_dir(both.join("packings")).unwrap().next().unwrap().unwrap().path();
    let (packing, _, _) = kappa_store::read_packing(packing_dir.join("packing.h5")).unwrap();
    let rest = &packing.state;
    let mut ids: Vec<u64> = rest.id.clone();
    ids.sort();
    let mut frames = 0;
    for dump in &dumps {
        for f in DumpReader::open(dump).unwrap() {
            let mut f = f.unwrap_or_else(|e| panic!("{}: {e}", dump.display()));
            frames += 1;
            assert_eq!(f.timestep % 300, 0, "frames every frame_stride steps");
            let walls = f.walls.expect("the wall radii on the box line");
            assert_eq!(walls.r_out, rest.r_out, "the packing's outer wall");
            // The inner wall is inflated and then oscillates (inflate 0.3, amplitude 0.02).
            assert!(walls.r_in >= rest.r_in - 0.02 - 1e-12 && walls.r_in <= rest.r_in + 0.32 + 1e-12, "{walls:?}");
            f.sort_by_id();
            assert_eq!(f.id, ids, "every disk once");
            let (radius, types) = (f.radius.as_ref().unwrap(), f.atom_type.as_ref().unwrap());
            for i in 0..f.len() {
                assert_eq!(types[i], if radius[i] == 0.5 { 1 } else { 2 }, "type by size");
                let r = f.x[i].hypot(f.y[i]);
                assert!(r > walls.r_in - radius[i] && r < walls.r_out + radius[i], "disk {} at r = {r}", f.id[i]);
            }
            assert!(f.vx.is_some() && f.fy.is_some());
        }
    }
    assert!(frames > 3, "{frames} frames");
    lammps_reads_the_dump(&dumps[0], dir.path());
}

/// LAMMPS's own reader (`read_dump`, as `rerun` uses) takes the first frame of a segment:
/// the walls on the box line and `ITEM: TIME` do not disturb it, and it gets every position.
fn lammps_reads_the_dump(dump: &Path, scratch: &Path) {
    let Some(lmp) = kappa_lammps::runner::lmp_for_test("lammps_dump_trajectories_hold_the_packing_and_change_no_result") else {
        return;
    };
    let mut want = DumpReader::open(dump).unwrap().next().unwrap().unwrap();
    want.sort_by_id();
    let (lo, hi) = (want.bounds.lo, want.bounds.hi);
    let deck = format!(
        "dimension 2\natom_style sphere\nboundary f f p\nregion box block {} {} {} {} -0.5 0.5\ncreate_box 2 box\n\
         create_atoms 1 random {} 7 box\nread_dump {} {} x y vx vy box yes\n\
         write_dump all custom back.dump id x y vx vy modify format float %.17g\n",
        lo[0],
        hi[0],
        lo[1],
        hi[1],
        want.len(),
        dump.display(),
        want.timestep
    );
    std::fs::write(scratch.join("in.read"), deck).unwrap();
    let out = Command::new(lmp)
        .args(["-in", "in.read", "-log", "none"])
        .current_dir(scratch)
        .output()
        .unwrap();
    assert!(out.status.success(), "lmp refused the dump:\n{}", String::from_utf8_lossy(&out.stdout));
    let mut back = DumpReader::open(scratch.join("back.dump")).unwrap().next().unwrap().unwrap();
    back.sort_by_id();
    assert_eq!(back.id, want.id);
    assert_eq!((&back.x, &back.y), (&want.x, &want.y), "LAMMPS read every position");
    assert_eq!((&back.vx, &back.vy), (&want.vx, &want.vy));
}
