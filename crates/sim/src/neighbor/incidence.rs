//! How the incidence rows are stored: wide `slot(k, s)` entries, narrow `u16` window slots,
//! or narrow entries padded to rows of [`PAD`]; and how the force pass reads each form.

use super::list::{BLOCK, NeighborList};
use crate::kernel::slot;

impl NeighborList {
    /// The row entries as the force pass reads them.
    pub fn entries(&self) -> Entries<'_> {
        let len = self.offsets.last().map_or(0, |&l| l as usize);
        if self.padded {
            let rows = self.offsets.len() - 1;
            // SAFETY: a padded incidence holds `PAD` u16 values per row at the start of its
            // buffer (`pad_incidence`: at least 4 u32 values per row), at a u32 alignment.
            let pad = unsafe { std::slice::from_raw_parts(self.incidence.as_ptr() as *const u16, PAD * rows) };
            Entries::Padded(Padded {
                off: &self.offsets,
                pad,
                overflow: &self.overflow,
                overflow_start: &self.overflow_start,
            })
        } else if self.narrow {
            // SAFETY: a narrow incidence holds `len` u16 values at the start of its buffer
            // (`narrow_incidence`), which has room for 2 len of them, at a u32 alignment.
            Entries::Narrow(unsafe { std::slice::from_raw_parts(self.incidence.as_ptr() as *const u16, len) })
        } else {
            Entries::Wide {
                inc: &self.incidence[..len],
                mask: self.ring_mask(),
            }
        }
    }

    /// Entry `e` (of row `i`) as `slot(k, s)` of its pair `k` and side `s`: a narrow entry is
    /// the slot of `k` modulo the window, and the pairs of `i`'s block span less than a window
    /// from the block's smallest, so `k` is that smallest plus the entry's distance from it
    /// modulo the window.
    pub fn full_slot(&self, i: usize, e: usize) -> usize {
        let v = match self.entries() {
            Entries::Wide { inc, .. } => return inc[e] as usize,
            Entries::Narrow(inc) => inc[e] as usize,
            Entries::Padded(p) => p.entry(i, e - self.offsets[i] as usize) as usize,
        };
        if self.ring_mask() == u32::MAX {
            // The window is the whole list: the entries are the slots.
            return v;
        }
        let (k, s) = crate::kernel::pair_of_slot(v);
        let (lo, w) = (self.blocks[i / BLOCK][0] as usize, self.window);
        slot(lo + (k + w - lo % w) % w, s)
    }

    /// Whether the entries are in padded rows ([`Self::padded`]).
    pub fn is_padded(&self) -> bool {
        self.padded
    }

    /// The slot after the window that holds `-0.0` for the padding of [`Self::padded`] rows
    /// (the windows have [`ZERO_SLOTS`] slots past their pairs').
    pub fn zero_slot(&self) -> usize {
        2 * self.window
    }

    /// Stores padded entries as unpadded narrow ones (for tests that compare the two).
    #[cfg(test)]
    pub fn use_unpadded_entries(&mut self) {
        let Entries::Padded(p) = self.entries() else { return };
        let n = self.offsets.len() - 1;
        let flat: Vec<u16> = (0..n)
            .flat_map(|i| (0..(self.offsets[i + 1] - self.offsets[i]) as usize).map(move |t| (i, t)))
            .map(|(i, t)| p.entry(i, t))
            .collect();
        // SAFETY: the buffer holds at least `flat.len()` u32 values, so twice as many u16.
        unsafe { std::ptr::copy_nonoverlapping(flat.as_ptr(), self.incidence.as_mut_ptr() as *mut u16, flat.len()) };
        self.padded = false;
    }

    /// Makes the window the whole list, with wide entries (for tests that compare the two).
    #[cfg(test)]
    pub fn use_whole_list(&mut self) {
        let n = self.offsets.len() - 1;
        let slots: Vec<u32> = (0..n)
            .flat_map(|i| (self.offsets[i] as usize..self.offsets[i + 1] as usize).map(move |e| (i, e)))
            .map(|(i, e)| self.full_slot(i, e) as u32)
            .collect();
        self.incidence = slots;
        self.narrow = false;
        self.padded = false;
        self.window = self.pair_a.len().div_ceil(BLOCK) * BLOCK;
    }

    /// Stores the entries as `u16` window slots when they fit, in place (each `u16` goes to
    /// the first half of the buffer, never over a `u32` not yet read): the force pass then
    /// reads half the bytes per entry and no mask. In rows of [`PAD`] when the zero slot
    /// fits too and the rows are long enough for that to be done in place
    /// ([`Self::pad_incidence`]).
    pub(super) fn narrow_incidence(&mut self) {
        self.narrow = false;
        self.padded = false;
        if 2 * self.window > 1 << 16 {
            return;
        }
        let pad_from = self.pad_min_window.unwrap_or(PAD_MIN_WINDOW);
        if self.window >= pad_from && 2 * self.window < 1 << 16 && self.pad_incidence() {
            return;
        }
        let reduce = self.slot_in_window();
        let len = self.incidence.len();
        let p = self.incidence.as_mut_ptr();
        for t in 0..len {
            // SAFETY: `t < len` u32 values are in the buffer; the u16 at byte 2t ends at or
            // before byte 4t + 2 of the u32 just read, and every u32 before it has been read.
            unsafe {
                let v = reduce(*p.add(t));
                *(p as *mut u16).add(t) = v;
            }
        }
        self.narrow = true;
    }

    /// An entry `slot(k, s)` as its `u16` slot in the window: modulo the window's slots (the
    /// window need not be a power of two; an entry of the whole list is below them already),
    /// by two multiplications: with `m = floor(2^64 / d) + 1`, `e mod d` is the high half of
    /// `(m e mod 2^64) d` for every 32-bit `e` and `d` (Lemire, Kaser and Kurz, "Faster
    /// remainder by direct computation", 2019). For windows of at most 2^15 pairs.
    pub(super) fn slot_in_window(&self) -> impl Fn(u32) -> u16 + use<> {
        let d = (2 * self.window).max(1) as u64;
        let m = (u64::MAX / d).wrapping_add(1);
        move |e| {
            let v = ((u128::from(m.wrapping_mul(u64::from(e))) * u128::from(d)) >> 64) as u16;
            debug_assert_eq!(u64::from(v), u64::from(e) % d);
            v
        }
    }

    /// The narrow entries in rows of [`PAD`] ([`Self::padded`]), in place, when the rows
    /// have at least 4 entries on average (else the padding would be most of the work).
    /// Row `i`'s `u16` values end at byte `16 (i + 1)`; the `u32` entries are first moved up
    /// by the largest `4 (i + 1) - offsets[i + 1]`, so that they never end past a `u32` of a
    /// later row (each row is read before it is written). Returns whether it did.
    pub(super) fn pad_incidence(&mut self) -> bool {
        let n = self.offsets.len() - 1;
        let len = self.offsets[n] as usize;
        if len < 4 * n {
            return false;
        }
        let shift = self.offsets[1..]
            .iter()
            .enumerate()
            .map(|(i, &end)| (4 * (i + 1)).saturating_sub(end as usize))
            .max()
            .unwrap_or(0);
        self.incidence.truncate(len);
        self.incidence.resize(len + shift, 0);
        self.incidence.copy_within(0..len, shift);
        let reduce = self.slot_in_window();
        let zero = self.zero_slot() as u16;
        self.overflow.clear();
        self.overflow_start.clear();
        let p = self.incidence.as_mut_ptr();
        for i in 0..n {
            if i % BLOCK == 0 {
                self.overflow_start.push(self.overflow.len() as u32);
            }
            let (a, b) = (self.offsets[i] as usize + shift, self.offsets[i + 1] as usize + shift);
            let mut row = [zero; PAD];
            for (t, e) in (a..b).enumerate() {
                // SAFETY: `e < b <= len + shift`: a u32 of row `i`, not yet written over (the
                // rows before `i` end their u16 values at byte `16 i <= 4 a`).
                let v = reduce(unsafe { *p.add(e) });
                match row.get_mut(t) {
                    Some(slot) => *slot = v,
                    None => self.overflow.push(v),
                }
            }
            // SAFETY: bytes `16 i..16 (i + 1)` of the buffer, before the first u32 of row
            // `i + 1` (byte `4 b >= 16 (i + 1)` by the shift), so inside its `len + shift`
            // u32 values.
            unsafe { std::ptr::copy_nonoverlapping(row.as_ptr(), (p as *mut u16).add(PAD * i), PAD) };
        }
        self.narrow = true;
        self.padded = true;
        true
    }

    /// The mask that maps an incidence entry `slot(k, s)` to its slot in a window of pair
    /// forces (two slots per pair, in groups of 8 pairs; all ones when the window is the whole
    /// list). A mask only when the window is a power of two, as it is when the entries are
    /// wide ([`Self::narrow_incidence`]).
    pub fn ring_mask(&self) -> u32 {
        if self.window < self.pair_a.len().div_ceil(BLOCK) * BLOCK {
            (2 * self.window - 1) as u32
        } else {
            u32::MAX
        }
    }
}

/// The row entries of a [`NeighborList`] as the force pass reads them: `slot(k, s)` under the
/// window's mask, or the same already reduced, as `u16`.
#[derive(Debug, Clone, Copy)]
pub(crate) enum Entries<'a> {
    Wide { inc: &'a [u32], mask: u32 },
    Narrow(&'a [u16]),
    Padded(Padded<'a>),
}

/// Entries per row of a padded incidence ([`NeighborList::padded`]): the most that the
/// packings' rows have, with few exceptions.
pub(crate) const PAD: usize = 8;

/// The smallest window of pair forces, in pairs, whose entries are padded by default: 64 KiB
/// of forces, more than an L1 data cache of 48 KiB. In smaller windows the slots the sums
/// read are in L1, a mispredicted row end costs little, and the padding's extra adds (8 per
/// row against 5.5 entries on average) are the larger cost: on the bench packings (Zen 5, one
/// thread) padding took N = 1e3 and 1e4 (windows of 1,280 and 1,536 pairs) from 6.7 and
/// 5.95 ns a particle-step to 7.2 and 6.4, and 1e5 and 1e6 (2,816 and 5,888) from 7.16 and
/// 8.3 to 6.84 and 7.25.
pub(crate) const PAD_MIN_WINDOW: usize = 2048;

/// Slots of a window of pair forces past its pairs' (the first holds `-0.0`,
/// [`NeighborList::zero_slot`]).
pub(crate) const ZERO_SLOTS: usize = 8;

/// A padded incidence ([`NeighborList::padded`]) with its row offsets.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Padded<'a> {
    pub off: &'a [u32],
    /// [`PAD`] narrow entries per row.
    pub pad: &'a [u16],
    pub overflow: &'a [u16],
    pub overflow_start: &'a [u32],
}

impl Padded<'_> {
    /// Where the entries of row `i` past its [`PAD`]th start in `overflow`.
    pub fn overflow_of(&self, i: usize) -> usize {
        let first = i / BLOCK * BLOCK;
        let before: usize = (first..i)
            .map(|r| (self.off[r + 1] - self.off[r]) as usize)
            .map(|l| l.saturating_sub(PAD))
            .sum();
        self.overflow_start[i / BLOCK] as usize + before
    }

    /// Entry `t` of row `i`.
    pub fn entry(&self, i: usize, t: usize) -> u16 {
        if t < PAD {
            self.pad[PAD * i + t]
        } else {
            self.overflow[self.overflow_of(i) + t - PAD]
        }
    }
}
