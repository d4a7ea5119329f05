//! Conversions between kappa's [`State`] and the LAMMPS file types ([`kappa_lammps::state`],
//! as the parity tests make them), with the CLI's errors: a data file's disks become a state
//! with every mass 1 (docs/physics.md §1; the decks `set group all mass 1.0`), and a state is written
//! back sorted by id.

use std::path::Path;

use kappa_lammps::DataFile;
use kappa_sim::State;

use crate::exit::{Fail, Failure};

/// Reads a data file, naming it in every error.
pub fn read_data(path: &Path) -> anyhow::Result<DataFile> {
    DataFile::read(path).fail(Failure::Input, format!("cannot read the LAMMPS data file {}", path.display()))
}

pub use kappa_lammps::state::{DeckDrive, deck_of, disks_of, table_of};

/// The state of a data file's disks between walls `r_in`, `r_out`: radius from the diameter
/// column, velocities from the Velocities section (zero without one), every mass 1.
pub fn state_from_data(data: &DataFile, path: &Path, r_in: f64, r_out: f64) -> anyhow::Result<State> {
    kappa_lammps::state::state_of(&data.disks(), r_in, r_out).fail(
        Failure::Input,
        format!(
            "{}: the disks and the walls r_in = {r_in}, r_out = {r_out} do not make a valid state",
            path.display()
        ),
    )
}

/// A data file of `state`.
pub fn data_file_of(state: &State, title: &str) -> anyhow::Result<DataFile> {
    DataFile::from_disks(&disks_of(state), state.r_out, title).fail(Failure::Compute, "cannot make a LAMMPS data file of the packing")
}
