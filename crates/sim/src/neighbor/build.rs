//! Building the list: re-sort, cell grid, row search (on one thread or two), the numbering of
//! the pairs block by block, the wall candidates and the incidence.

use super::grid::{Grid, TOUCH};
use super::list::{BLOCK, NeighborList, on_two_threads};
use super::numbering::{DONE, Disks, Numbering, PairOut, SCAN};
use super::resort::permute;
use super::search::search_rows;
use super::walls::WallLists;
use crate::kernel::{ClassTable, PAIR_PAD, radius_class, slot};
use crate::state::State;

/// Shrinks `v`'s capacity to its length, 1/16 and `extra` more when it holds over 1/8 and
/// `extra` more.
pub(super) fn tighten<T>(v: &mut Vec<T>, extra: usize) {
    let len = v.len();
    if v.capacity() > len + len / 8 + extra {
        v.shrink_to(len + len / 16 + extra);
    }
}

impl NeighborList {
    /// Rebuilds everything from `state`, re-sorting the disks spatially first when
    /// `sort_interval` steps have passed since the last sort (0: never); the rows are searched
    /// on two threads when `parallel` (the same list).
    pub fn build(&mut self, state: &mut State, skin: f64, sort_interval: u64, parallel: bool) {
        let t0 = std::time::Instant::now();
        self.build_inner(state, skin, sort_interval, parallel);
        self.build_seconds += t0.elapsed().as_secs_f64();
    }

    pub(super) fn build_inner(&mut self, state: &mut State, skin: f64, sort_interval: u64, parallel: bool) {
        let n = state.len();
        self.skin = skin;
        let rmax = state.radius.iter().copied().fold(0.0, f64::max);
        let half_box = state.r_out;
        let cutoff = 2.0 * rmax + skin;
        // At most about 4 cells per disk: a huge, nearly empty box must not allocate a huge grid
        // (larger cells stay correct, only slower).
        let max_side = ((4 * n) as f64).sqrt() as usize + 2;
        let nc = ((2.0 * half_box / cutoff).floor() as usize).clamp(1, max_side);
        let cell = 2.0 * half_box / nc as f64;
        let inv_cell = 1.0 / cell;
        let ncell = nc * nc;

        // Counting sort of the disks into cells (a disk's cell is recomputed from its position
        // where needed rather than stored). `cell_start[c + 1]` ends as the start of cell `c`:
        // the counts are summed into ends, then each disk, last to first, takes the place
        // before its cell's end (so a cell keeps its disks in storage order).
        #[cfg(target_arch = "x86_64")]
        let sort8 = std::arch::is_x86_feature_detected!("avx512f") && std::arch::is_x86_feature_detected!("avx512vl") && state.id.iter().all(|&i| i < 1 << 32);
        #[cfg(target_arch = "x86_64")]
        let simd = std::arch::is_x86_feature_detected!("avx512f") && std::arch::is_x86_feature_detected!("avx512vl") && 4 * (n + 1) < i32::MAX as usize;
        #[cfg(not(target_arch = "x86_64"))]
        let (sort8, simd) = (false, false);
        let grid = Grid {
            nc,
            half_box,
            inv_cell,
            skin,
            sort8,
            simd,
        };
        self.cell_start.clear();
        self.cell_start.resize(ncell + 2, 0);
        for i in 0..n {
            let [x, y, _, _] = state.pv[i].0;
            self.cell_start[grid.cell_of(x, y) + 1] += 1;
        }
        for c in 0..ncell {
            self.cell_start[c + 1] += self.cell_start[c];
        }
        self.cell_start[ncell + 1] = n as u32;
        // The disks of the cells in the memory of the half list, which is rebuilt below.
        let mut items = std::mem::take(&mut self.pair_a);
        items.clear();
        items.resize(n, 0);
        for i in (0..n).rev() {
            let [x, y, _, _] = state.pv[i].0;
            let end = &mut self.cell_start[grid.cell_of(x, y) + 1];
            *end -= 1;
            items[*end as usize] = i as u32;
        }
        let sort_due = sort_interval > 0 && self.last_sort_step.is_none_or(|s| state.step >= s + sort_interval);
        if sort_due {
            permute(state, &mut items);
            self.last_sort_step = Some(state.step);
            self.sorts += 1;
        }

        // Full list, per-pair cutoff R_i + R_j + skin, each row sorted by id: on two threads
        // (halves of the disks) when `parallel`, each into its own part of the incidence.
        // The incidence's memory is u32 scratch again (its narrow entries are not read).
        self.narrow = false;
        self.padded = false;
        let previous = if self.offsets.len() == n + 1 { self.offsets[n] as usize } else { 8 * n };
        self.offsets.clear();
        self.offsets.resize(n + 1, 0);
        let margin = previous / 32 + 256;
        let want = previous + 2 * margin;
        if self.incidence.capacity() < want {
            // (With a 32nd more, which `tighten` keeps: a list that grows a little at every
            // build would otherwise be moved at every build.)
            self.incidence.reserve_exact(want + want / 32 - self.incidence.len());
        }
        let mut done = false;
        if on_two_threads(parallel, n) {
            let h = n / 2;
            let split = (previous * h / n + margin).min(self.incidence.capacity());
            self.incidence.resize(self.incidence.capacity(), 0);
            let (out1, out2) = self.incidence.split_at_mut(split);
            let (lens1, lens2) = self.offsets[1..].split_at_mut(h);
            let (cells, items, st) = (&self.cell_start[1..], &items[..], &*state);
            let (c1, c2) = rayon::join(
                || search_rows(st, &grid, cells, items, 0, lens1, out1),
                || search_rows(st, &grid, cells, items, h, lens2, out2),
            );
            if let (Some(c1), Some(c2)) = (c1, c2) {
                self.incidence.copy_within(split..split + c2, c1);
                self.incidence.truncate(c1 + c2);
                done = true;
            }
        }
        while !done {
            self.incidence.resize(self.incidence.capacity(), 0);
            let cells = &self.cell_start[1..];
            match search_rows(state, &grid, cells, &items, 0, &mut self.offsets[1..], &mut self.incidence) {
                Some(count) => {
                    self.incidence.truncate(count);
                    done = true;
                }
                None => self.incidence.reserve(self.incidence.len()),
            }
        }
        for i in 0..n {
            self.offsets[i + 1] += self.offsets[i];
        }

        // Half list and incidence: pair numbers block by block of the lower storage index.
        items.clear();
        self.pair_a = items;
        self.pair_b.clear();
        // The rows hold partner indices; each entry becomes its pair's `slot(k, s)`, in place
        // (`s = 1` in the row of the pair's `b`). `DONE` marks the converted entries. A row's
        // new pairs are its partners of higher storage index (the list is symmetric, so there
        // are half as many pairs as entries): each block's new entries are gathered first, with
        // no branch on the entries, and then each converts its own entry and its partner's.
        debug_assert!(n < TOUCH as usize);
        let pairs = self.offsets[n] as usize / 2;
        self.pair_a.resize(pairs, 0);
        self.pair_b.resize(pairs, 0);
        let entries = self.incidence.len();
        self.incidence.resize(entries + SCAN, 0);
        // Per pair, also its effective mass (unless all disks have one mass) and its radius
        // classes (when there are at most four radii).
        let uniform = state.uniform_mass().is_some();
        self.uniform_meff = state.uniform_mass().map(|m0| crate::contact::effective_mass(m0, m0));
        self.pair_meff.clear();
        self.pair_meff.resize(if uniform { 0 } else { pairs }, 0.0);
        self.class_table = ClassTable::of_radii(&state.radius);
        self.disk_class.clear();
        self.pair_class.clear();
        if let Some(t) = &self.class_table {
            self.disk_class.extend(state.radius.iter().map(|&r| radius_class(&t.radius, r)));
            self.pair_class.resize(pairs, 0);
        }
        let disks = Disks {
            id: &state.id,
            mass: (!uniform).then(|| &state.mass_storage()[..]),
            class: self.class_table.map(|_| &self.disk_class[..]),
        };
        let (inc, off) = (&mut self.incidence[..], &self.offsets[..]);
        // Each block's own pairs (those of its rows' partners of higher storage index) are
        // numbered together, those touching at the build first, then the others, each in row
        // order: the kernels skip a group of pairs none of which touches, and most of the
        // others stay apart until the next build.
        // First each block's new pairs are counted, and those touching at the search (`TOUCH`,
        // the ordering hint: its test is the kernels' up to rounding), on two threads (halves of
        // the blocks) when `parallel`; then the numbering, on two threads the same way. The
        // first half leaves the partner entries of its pairs with the second half's rows, the
        // cross pairs, to be converted after both.
        let blocks = n.div_ceil(BLOCK);
        let split = if on_two_threads(parallel, n) { blocks / 2 } else { blocks };
        self.own.clear();
        self.own.resize(blocks, [0, 0]);
        {
            let (own1, own2) = self.own.split_at_mut(split);
            let inc = &*inc;
            if split < blocks {
                rayon::join(|| count_new(inc, off, 0, own1), || count_new(inc, off, split, own2));
            } else {
                count_new(inc, off, 0, own1);
            }
        }
        let mut base = 0u32;
        for own in &mut self.own {
            let total = own[0];
            own[0] = base;
            base += total;
        }
        debug_assert_eq!(base as usize, pairs);
        self.touched.clear();
        self.touched.resize(pairs.div_ceil(64), 0);
        let k_split = self.own.get(split).map_or(pairs, |o| o[0] as usize);
        let (e_split, w_split) = (off[(split * BLOCK).min(n)] as usize, k_split / 64);
        let (inc1, inc2) = inc.split_at_mut(e_split);
        let (out1, out2) = PairOut::split(&mut self.pair_a, &mut self.pair_b, &mut self.pair_meff, &mut self.pair_class, k_split);
        let (touched1, touched2) = self.touched.split_at_mut(w_split);
        let (own, cross) = (&self.own[..], &mut self.cross);
        // Room for as many cross pairs as twice the last build's, so that a build allocates
        // nothing unless the disks were mixed up.
        let last = cross.len();
        cross.clear();
        cross.reserve(2 * last + 64);
        let first = Numbering::new(0, 0, (split * BLOCK).min(n));
        let second = Numbering::new(k_split, e_split, n);
        let (first, second) = if split < blocks {
            rayon::join(
                || first.number(0..split, own, inc1, off, disks, out1, touched1, Some(cross)),
                || second.number(split..blocks, own, inc2, off, disks, out2, touched2, None),
            )
        } else {
            (first.number(0..split, own, inc1, off, disks, out1, touched1, None), second)
        };
        for at in [&first, &second] {
            if let Some(w) = self.touched.get_mut(at.word) {
                *w |= at.bits;
            }
        }
        for &k in &self.cross {
            let k = k as usize;
            let (a, b) = (self.pair_a[k] as usize, self.pair_b[k] as usize);
            let (i, j) = (a.min(b), a.max(b));
            let row = &mut self.incidence[off[j] as usize..off[j + 1] as usize];
            let f = row.iter().position(|&w| w & !TOUCH == i as u32).expect("the list is symmetric");
            row[f] = (slot(k, usize::from(i == a)) | DONE as usize) as u32;
        }
        // The rest: the list's tail (its done marks cleared, padding, block ranges, narrow
        // entries) and, on the other thread when `parallel`, the wall candidates and the
        // reference positions, which read only the state.
        let mut walls = WallLists {
            inner: std::mem::take(&mut self.inner),
            outer: std::mem::take(&mut self.outer),
            by_index: std::mem::take(&mut self.walls_by_index),
            x0: std::mem::take(&mut self.x0),
            y0: std::mem::take(&mut self.y0),
        };
        let st = &*state;
        if split < blocks {
            rayon::join(|| self.finish(entries, pairs), || walls.fill(st, skin));
        } else {
            self.finish(entries, pairs);
            walls.fill(st, skin);
        }
        self.inner = walls.inner;
        self.outer = walls.outer;
        self.walls_by_index = walls.by_index;
        self.x0 = walls.x0;
        self.y0 = walls.y0;
        self.moved = 0.0;
        self.r_in0 = state.r_in;
        self.built = true;
        self.builds += 1;
    }

    /// The list's tail once the pairs are numbered: the entries' done marks cleared, the
    /// padding pairs, the block ranges and window, the memory tightened, narrow entries.
    pub(super) fn finish(&mut self, entries: usize, pairs: usize) {
        let n = self.offsets.len() - 1;
        self.incidence.truncate(entries);
        debug_assert!(self.incidence.iter().all(|&e| e & DONE != 0));
        self.incidence.iter_mut().for_each(|e| *e &= !DONE);
        self.pairs = pairs;
        while !self.pair_a.len().is_multiple_of(PAIR_PAD) {
            self.pair_a.push(n as u32 - 1);
            self.pair_b.push(n as u32);
            if self.uniform_meff.is_none() {
                self.pair_meff.push(1.0);
            }
            // (The padding pairs' `b`, the far record, has the last disk's radius.)
            if self.class_table.is_some() {
                self.pair_class.push(self.disk_class[n - 1] | self.disk_class[n - 1] << 2);
            }
        }
        self.index_blocks();
        // The lists grew by doubling: give back what is far beyond a few percent of headroom
        // (once, after the first build; later builds of a similar size reuse the memory).
        tighten(&mut self.incidence, 512);
        self.narrow_incidence();
        // (`pair_a` keeps room for the cells' N disks of the next build.)
        let room = 64 + n.saturating_sub(self.pair_a.len());
        tighten(&mut self.pair_a, room);
        tighten(&mut self.pair_b, 64);
        tighten(&mut self.pair_meff, 64);
        tighten(&mut self.pair_class, 64);
        tighten(&mut self.disk_class, 64);
    }
}

/// Each block's new pairs (partners of higher storage index) and the touching ones among
/// them, as `own[b - first] = [total, touching]`, from the raw rows (partner indices).
pub(super) fn count_new(inc: &[u32], off: &[u32], first: usize, own: &mut [[u32; 2]]) {
    let n = off.len() - 1;
    for (b, own) in (first..).zip(own) {
        let (mut touching, mut total) = (0u32, 0u32);
        for i in b * BLOCK..((b + 1) * BLOCK).min(n) {
            for &v in &inc[off[i] as usize..off[i + 1] as usize] {
                let new = (v & !TOUCH) as usize > i;
                total += u32::from(new);
                touching += u32::from(new & (v & TOUCH != 0));
            }
        }
        *own = [total, touching];
    }
}
