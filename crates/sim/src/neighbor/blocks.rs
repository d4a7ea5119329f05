//! The blocks' pair ranges, the window of pair forces and what a pass up or down the blocks
//! reads, computed after the pairs are numbered.

use super::list::{BLOCK, NeighborList};

impl NeighborList {
    /// The blocks' pair ranges and the window ([`Self::blocks`], [`Self::window`]). Pairs are
    /// numbered block by block of their lower storage index, so a block's largest pair index
    /// grows with the block, and its smallest lags behind by about the storage distance of
    /// spatial neighbours (a few rows of cells after a re-sort).
    pub(super) fn index_blocks(&mut self) {
        let n = self.offsets.len() - 1;
        self.blocks.clear();
        let (mut reach, mut window) = (0usize, 0usize);
        for first in (0..n).step_by(BLOCK) {
            let entries = &self.incidence[self.offsets[first] as usize..self.offsets[(first + BLOCK).min(n)] as usize];
            let (lo, hi) = entries.iter().fold((u32::MAX, 0u32), |(lo, hi), &e| {
                let k = crate::kernel::pair_of_slot(e as usize).0 as u32;
                (lo.min(k), hi.max(k + 1))
            });
            self.blocks.push([lo, hi]);
            if hi > lo {
                reach = reach.max((hi as usize).div_ceil(BLOCK) * BLOCK);
                window = window.max(reach - lo as usize / BLOCK * BLOCK);
            }
        }
        self.chunk_reach.clear();
        let mut reach_disk = 0u32;
        for c0 in (0..self.pairs).step_by(BLOCK) {
            for k in c0..(c0 + BLOCK).min(self.pairs) {
                reach_disk = reach_disk.max(self.pair_a[k]).max(self.pair_b[k]);
            }
            self.chunk_reach.push(reach_disk);
        }
        self.chunk_floor.clear();
        self.chunk_floor.resize(self.chunk_reach.len(), u32::MAX);
        let mut floor = u32::MAX;
        for c in (0..self.chunk_reach.len()).rev() {
            for k in c * BLOCK..((c + 1) * BLOCK).min(self.pairs) {
                floor = floor.min(self.pair_a[k]).min(self.pair_b[k]);
            }
            self.chunk_floor[c] = floor;
        }
        let whole = self.pair_a.len().div_ceil(BLOCK) * BLOCK;
        // (Narrow entries are reduced at the build, so their window need be no power of two;
        // wide ones are masked as they are read.)
        let ring = if 2 * window <= 1 << 16 { window } else { window.next_power_of_two() };
        self.window = if ring < whole { ring } else { whole };
        // Down the blocks: at block `e` a pass has computed the chunks from the floor of `e`
        // up and holds them to the highest pair any block up to `e` refers to (that also
        // covers a pass up from below `e` that takes over the chunks from `e`'s floor on).
        self.block_floor.clear();
        self.block_floor.resize(self.blocks.len(), u32::MAX);
        let mut floor = u32::MAX;
        for (b, &[lo, hi]) in self.blocks.iter().enumerate().rev() {
            if hi > lo {
                floor = floor.min(lo);
            }
            self.block_floor[b] = floor;
        }
        let mut top = 0usize;
        let mut down = 0usize;
        self.block_top.clear();
        for (&[lo, hi], &floor) in self.blocks.iter().zip(&self.block_floor) {
            if hi > lo {
                top = top.max((hi as usize).div_ceil(BLOCK) * BLOCK);
            }
            self.block_top.push(top as u32);
            if floor != u32::MAX {
                down = down.max(top.saturating_sub(floor as usize / BLOCK * BLOCK));
            }
        }
        self.window_fits_down = down <= self.window;
    }
}
