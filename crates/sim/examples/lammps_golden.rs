//! Generator of `tests/data/lammps_golden.json`: a small pressed packing run through Debian's
//! `lmp` (29 Sep 2021, GRANULAR), with LAMMPS's step-0 forces and its state after a drive, so
//! that the parity check also runs where LAMMPS is not installed.
//!
//! `cargo run --release -p kappa-sim --example lammps_golden` (needs `lmp` on PATH).

use kappa_lammps::runner::{find_lmp, run_deck};
use kappa_lammps::state::{DeckDrive, deck_of, disks_of};
use kappa_lammps::{DataFile, DeckParams, DeckRun, DiskTable, DumpReader, Frame, write_export};
use kappa_sim::{PackingParams, SimParams, prepare_packing};

#[path = "../tests/support/golden.rs"]
mod golden;
use golden::{Golden, Row};

/// One disk of a dump frame that has every column of the table, in id order.
fn rows(frame: &Frame) -> Vec<Row> {
    let t = DiskTable::from_frame(frame).expect("the dump has id x y vx vy fx fy");
    (0..t.len())
        .map(|i| Row {
            id: t.id[i],
            x: t.x[i],
            y: t.y[i],
            vx: t.vx[i],
            vy: t.vy[i],
            fx: t.fx[i],
            fy: t.fy[i],
        })
        .collect()
}

fn main() {
    let (n, steps, delta, omega, dt, press) = (200usize, 500u64, 0.1, 2.0 * std::f64::consts::PI / 0.4, 1e-3, 0.08);
    let mut pp = PackingParams::new(n, 0.88, 21);
    pp.ftol_final = 1e-8;
    let (mut state, _) = prepare_packing(&pp, &SimParams::default()).expect("packing");
    state.r_in += press;
    let sorted = state.sorted_by_id();
    let dir = std::env::temp_dir().join(format!("kappa-golden-{}", std::process::id()));
    let data = DataFile::from_disks(&disks_of(&state), state.r_out, "kappa golden").expect("data file");
    let params = SimParams { dt, ..SimParams::default() };
    let drive = DeckDrive {
        r_in0: state.r_in,
        delta,
        period: DeckParams::period_of(omega),
    };
    let deck = deck_of(&params, state.r_out, drive, DeckRun::Drive { steps, dump_every: steps });
    let paths = write_export(&dir, &data, &deck).expect("export");
    let lmp = find_lmp().expect("lmp on PATH");
    let out = run_deck(&lmp, &paths.deck).expect("run lmp");
    let version = out.output.lines().next().unwrap_or("").to_string();
    let frames: Vec<Frame> = DumpReader::open(dir.join(&deck.dump_file))
        .expect("dump")
        .map(|f| f.expect("dump frame"))
        .collect();
    assert_eq!(frames.iter().map(|f| f.timestep).collect::<Vec<_>>(), [0, steps], "two dump frames");
    let (step0, final_state) = (rows(&frames[0]), rows(&frames[1]));
    let golden = Golden {
        about: "LAMMPS reference for kappa-sim's parity test; regenerate with `cargo run --release -p kappa-sim --example lammps_golden`".into(),
        lammps: version,
        r_in: state.r_in,
        r_out: state.r_out,
        delta,
        omega,
        dt,
        steps,
        id: sorted.iter().map(|d| d.id).collect(),
        x: sorted.iter().map(|d| d.x).collect(),
        y: sorted.iter().map(|d| d.y).collect(),
        radius: sorted.iter().map(|d| d.radius).collect(),
        step0,
        final_state,
    };
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/lammps_golden.json");
    std::fs::create_dir_all(path.parent().expect("parent")).expect("data dir");
    std::fs::write(&path, serde_json::to_string(&golden).expect("json")).expect("write golden");
    let _ = std::fs::remove_dir_all(&dir);
    eprintln!("wrote {}", path.display());
}
