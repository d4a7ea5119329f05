//! Neighbour search linear in N: a cell grid, a full Verlet list with a skin, wall-candidate
//! lists, and periodic spatial re-sorting of the disks.
//!
//! Every row of the list is sorted by the neighbours' ids, and the wall-candidate lists too, so
//! that force sums run in an order fixed by the ids alone: the forces do not depend on when the
//! lists were rebuilt, on the storage order, or on the number of threads.
//!
//! [`list`] holds the list and what the simulator asks of it; [`build`] builds it (with
//! [`grid`], [`search`], [`search_avx512`], [`sort`], [`numbering`], [`walls`], [`resort`], then [`blocks`] and
//! [`incidence`]); [`drift`] bounds the displacements between builds.

mod blocks;
mod build;
mod drift;
mod grid;
mod incidence;
mod list;
mod numbering;
mod resort;
mod search;
#[cfg(target_arch = "x86_64")]
mod search_avx512;
mod sort;
#[cfg(test)]
mod tests;
mod walls;

pub(crate) use incidence::{Entries, PAD, Padded, ZERO_SLOTS};
pub(crate) use list::{BLOCK, NeighborList};
pub(crate) use walls::wall_candidate;
