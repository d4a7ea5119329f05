//! Conversions between kappa's [`State`] and the LAMMPS file types, as the parity tests do
//! them: a data file's disks become a state with every mass 1 (SPEC §1; the decks `set group
//! all mass 1.0`), and a state is written back sorted by id.

use std::path::Path;

use kappa_lammps::{DataFile, DeckParams, DeckRun, DiskTable, Disks};
use kappa_sim::{SimParams, State};

use crate::exit::{Fail, Failure};

/// Reads a data file, naming it in every error.
pub fn read_data(path: &Path) -> anyhow::Result<DataFile> {
    DataFile::read(path).fail(Failure::Input, format!("cannot read the LAMMPS data file {}", path.display()))
}

/// The state of a data file's disks between walls `r_in`, `r_out`: radius from the diameter
/// column, velocities from the Velocities section (zero without one), every mass 1.
pub fn state_from_data(data: &DataFile, path: &Path, r_in: f64, r_out: f64) -> anyhow::Result<State> {
    let d = data.disks();
    let n = d.len();
    State::from_arrays(d.id, d.x, d.y, d.vx, d.vy, d.radius, vec![1.0; n], r_in, r_out).fail(
        Failure::Input,
        format!(
            "{}: the disks and the walls r_in = {r_in}, r_out = {r_out} do not make a valid state",
            path.display()
        ),
    )
}

/// The disks of a state, sorted by id.
pub fn disks_of(state: &State) -> Disks {
    let rec = state.sorted_by_id();
    Disks {
        id: rec.iter().map(|r| r.id).collect(),
        x: rec.iter().map(|r| r.x).collect(),
        y: rec.iter().map(|r| r.y).collect(),
        vx: rec.iter().map(|r| r.vx).collect(),
        vy: rec.iter().map(|r| r.vy).collect(),
        radius: rec.iter().map(|r| r.radius).collect(),
    }
}

/// The per-disk table `id x y vx vy fx fy` of a state (forces of its last evaluation).
pub fn table_of(state: &State) -> DiskTable {
    let rec = state.sorted_by_id();
    DiskTable {
        id: rec.iter().map(|r| r.id).collect(),
        x: rec.iter().map(|r| r.x).collect(),
        y: rec.iter().map(|r| r.y).collect(),
        vx: rec.iter().map(|r| r.vx).collect(),
        vy: rec.iter().map(|r| r.vy).collect(),
        fx: rec.iter().map(|r| r.fx).collect(),
        fy: rec.iter().map(|r| r.fy).collect(),
    }
}

/// A data file of `state`.
pub fn data_file_of(state: &State, title: &str) -> anyhow::Result<DataFile> {
    DataFile::from_disks(&disks_of(state), state.r_out, title).fail(Failure::Compute, "cannot make a LAMMPS data file of the packing")
}

/// A drive of the wall `r_in(t) = r_in0 - delta sin(2 pi t / period)`.
#[derive(Debug, Clone, Copy)]
pub struct DeckDrive {
    /// Inner radius at t = 0 [length].
    pub r_in0: f64,
    /// Amplitude [length].
    pub delta: f64,
    /// Period 2 pi / Omega [time].
    pub period: f64,
}

/// A deck running `params` on `state.data` with the given drive.
pub fn deck_of(params: &SimParams, r_out: f64, drive: DeckDrive, run: DeckRun) -> DeckParams {
    DeckParams {
        kn: params.kn,
        gamma_n: params.gamma_n,
        limit_damping: params.limit_damping,
        nu: params.nu,
        dt: params.dt,
        r_in0: drive.r_in0,
        r_out,
        delta: drive.delta,
        period: drive.period,
        skin: params.skin,
        thermo_every: 0,
        data_file: kappa_lammps::deck::EXPORT_DATA_FILE.into(),
        dump_file: kappa_lammps::deck::EXPORT_DUMP_FILE.into(),
        run,
    }
}
