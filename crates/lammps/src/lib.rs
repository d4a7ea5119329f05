//! LAMMPS interoperability for kappa, as pure file formats plus a thin runner for `lmp`.
//!
//! The file formats know nothing of the simulator: they read and write text. [`state`] alone
//! converts between them and kappa-sim's `State` and `SimParams`.
//!
//! - [`data`]: LAMMPS data files with `atom_style sphere` (read and write).
//! - [`deck`]: an input deck that runs kappa's physics in LAMMPS (29 Sep 2021 syntax).
//! - [`dump`]: `dump custom` text trajectories: a streaming reader, and the writer of kappa's
//!   own (`id type radius x y vx vy fx fy`, the walls on the box line).
//! - [`table`]: kappa's per-disk text output, `id x y vx vy fx fy`, and its reader.
//! - [`runner`]: locate `lmp`, run a deck, read the loop time from its log.
//! - [`state`]: a state of the disks of a data file, the disks and table of a state, a deck of
//!   the simulator's parameters.
//! - [`number`]: exact float formatting (`%.17g`) and checked number parsing.
//!
//! Units are LAMMPS `lj` throughout, as in the rest of kappa; nothing is converted here.

pub mod data;
pub mod deck;
pub mod dump;
pub mod error;
mod lines;
pub mod number;
pub mod runner;
pub mod state;
pub mod table;

pub use data::{BoxBounds, DataFile, Disks, SphereAtom, atom_types, box_half_width};
pub use deck::{DeckParams, DeckRun, ExportPaths, write_export};
pub use dump::{DumpReader, Frame, Walls};
pub use error::{LammpsError, ParseErrorKind};
pub use runner::{LammpsRun, LoopTime};
pub use table::DiskTable;
