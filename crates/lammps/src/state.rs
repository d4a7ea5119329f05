//! kappa-sim's [`State`] and [`SimParams`] as this crate's types, one definition for the CLI,
//! the parity tests and the examples: a data file's disks become a state with every mass 1
//! (docs/physics.md §1; the decks `set group all mass 1.0`), a state's disks and per-disk table are taken
//! sorted by id, and a deck takes its force field from the simulator's parameters.

use kappa_sim::{SimError, SimParams, State};

use crate::data::Disks;
use crate::deck::{DeckParams, DeckRun, EXPORT_DATA_FILE, EXPORT_DUMP_FILE};
use crate::table::DiskTable;

/// The state of `disks` between walls `r_in`, `r_out`: velocities as given, every mass 1.
pub fn state_of(disks: &Disks, r_in: f64, r_out: f64) -> Result<State, SimError> {
    let d = disks.clone();
    let n = d.len();
    State::from_arrays(d.id, d.x, d.y, d.vx, d.vy, d.radius, vec![1.0; n], r_in, r_out)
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

/// The per-disk table `id x y vx vy fx fy` of a state (forces of its last evaluation), sorted
/// by id.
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

/// A drive of the inner wall `r_in(t) = r_in0 - delta sin(2 pi t / period)`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DeckDrive {
    /// Inner radius at t = 0 \[length\].
    pub r_in0: f64,
    /// Amplitude \[length\].
    pub delta: f64,
    /// Period 2 pi / Omega \[time\] ([`DeckParams::period_of`]).
    pub period: f64,
}

/// A deck running the force field and time step of `params` (`kn`, `gamma_n`,
/// `limit_damping`, `nu`, `dt`, `skin`) on [`EXPORT_DATA_FILE`] with `drive`, the outer wall at
/// `r_out`, dumping to [`EXPORT_DUMP_FILE`], thermo at the first and last step only.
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
        data_file: EXPORT_DATA_FILE.into(),
        dump_file: EXPORT_DUMP_FILE.into(),
        run,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A state's disks and table, and the state made of its disks again, keep every value and
    /// the id order, whatever the storage order; masses come back 1.
    #[test]
    fn a_state_round_trips_through_its_disks() {
        let ids = vec![5, 2, 9];
        let state = State::from_arrays(
            ids.clone(),
            vec![1.5, -2.0, 0.25],
            vec![0.5, 3.0, -4.0],
            vec![0.1, 0.2, 0.3],
            vec![-0.1, -0.2, -0.3],
            vec![0.5, 0.7, 0.5],
            vec![1.0; 3],
            0.5,
            9.0,
        )
        .unwrap();
        let disks = disks_of(&state);
        assert_eq!(disks.id, vec![2, 5, 9]);
        assert_eq!((disks.x[0], disks.vy[2], disks.radius[0]), (-2.0, -0.3, 0.7));
        let table = table_of(&state);
        assert_eq!((table.id.clone(), table.fx.len()), (vec![2, 5, 9], 3));
        let back = state_of(&disks, 0.5, 9.0).unwrap();
        assert_eq!(disks_of(&back), disks);
        assert!(back.masses().all(|m| m == 1.0));
        assert!(state_of(&disks, 9.5, 9.0).is_err(), "walls out of order are refused");
    }
}
