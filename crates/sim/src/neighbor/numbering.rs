//! The numbering of each block's new pairs, those touching at the build first, and the
//! conversion of the rows' raw partner indices into pair slots.

use super::grid::TOUCH;
use super::list::BLOCK;
use crate::kernel::slot;

/// How many entries of a block's new pairs are gathered before they are converted.
pub(super) const GATHER: usize = 2048;
/// Marks a converted entry of the incidence while the pairs are numbered.
pub(super) const DONE: u32 = 1 << 31;
/// Room after the incidence to read any row's first `SCAN` entries.
pub(super) const SCAN: usize = 8;

/// What the numbering reads of each disk: its id, and its mass and radius class when the
/// pairs keep their own.
#[derive(Clone, Copy)]
pub(super) struct Disks<'a> {
    pub(super) id: &'a [u64],
    pub(super) mass: Option<&'a [f64]>,
    pub(super) class: Option<&'a [u8]>,
}

/// What the numbering writes of each pair of a range: its ends, and its effective mass and
/// radius classes (empty when not kept).
pub(super) struct PairOut<'a> {
    pub(super) a: &'a mut [u32],
    pub(super) b: &'a mut [u32],
    pub(super) meff: &'a mut [f64],
    pub(super) class: &'a mut [u8],
}

impl<'a> PairOut<'a> {
    /// The pairs before `k` and the others.
    pub(super) fn split(a: &'a mut [u32], b: &'a mut [u32], meff: &'a mut [f64], class: &'a mut [u8], k: usize) -> (Self, Self) {
        let (a1, a2) = a.split_at_mut(k);
        let (b1, b2) = b.split_at_mut(k);
        let (m1, m2) = meff.split_at_mut(k.min(meff.len()));
        let (c1, c2) = class.split_at_mut(k.min(class.len()));
        (
            PairOut {
                a: a1,
                b: b1,
                meff: m1,
                class: c1,
            },
            PairOut {
                a: a2,
                b: b2,
                meff: m2,
                class: c2,
            },
        )
    }

    /// Pair `k` of this range has ends `a` and `b`.
    #[inline]
    pub(super) fn set(&mut self, k: usize, a: usize, b: usize, disks: Disks) {
        self.a[k] = a as u32;
        self.b[k] = b as u32;
        if let Some(m) = disks.mass {
            self.meff[k] = crate::contact::effective_mass(m[a], m[b]);
        }
        if let Some(c) = disks.class {
            self.class[k] = c[a] | c[b] << 2;
        }
    }
}

/// Where a numbering of the new pairs of consecutive blocks stands: the next numbers of a
/// touching and of an other pair, the row-order number of the next pair, and the touch bits
/// of the pairs `word * 64..` in row order, not yet stored. It holds the incidence from entry
/// `e0` on, the pair ends from pair `k0` on and the touch bits from word `w0` on, and the rows
/// below `rows`: a pair with a partner from `rows` on is a cross pair, whose partner entry is
/// left for later.
pub(super) struct Numbering {
    pub(super) kt: usize,
    pub(super) kn: usize,
    pub(super) o: usize,
    pub(super) word: usize,
    pub(super) bits: u64,
    pub(super) e0: usize,
    pub(super) k0: usize,
    pub(super) w0: usize,
    pub(super) rows: usize,
}

impl Numbering {
    /// A numbering from pair `k0` on (its touch bits from word `k0 / 64` on) over the
    /// incidence from entry `e0` on and the rows below `rows`.
    pub(super) fn new(k0: usize, e0: usize, rows: usize) -> Self {
        Numbering {
            // (Set by each block.)
            kt: 0,
            kn: 0,
            o: k0,
            word: k0 / 64,
            bits: 0,
            e0,
            k0,
            w0: k0 / 64,
            rows,
        }
    }

    /// Numbers the new pairs of `blocks` (`own[b] = [first pair, touching pairs]`), the cross
    /// pairs' numbers into `cross`.
    #[allow(clippy::too_many_arguments)]
    pub(super) fn number(
        mut self,
        blocks: std::ops::Range<usize>,
        own: &[[u32; 2]],
        inc: &mut [u32],
        off: &[u32],
        disks: Disks,
        mut out: PairOut,
        touched: &mut [u64],
        mut cross: Option<&mut Vec<u32>>,
    ) -> Self {
        let n = off.len() - 1;
        // The gathered new entries (entry, row) of part of a block.
        let mut gathered = [[0u32; 2]; GATHER];
        for b in blocks {
            let [base, touching] = own[b].map(|x| x as usize);
            debug_assert_eq!(self.o, base);
            (self.kt, self.kn) = (base, base + touching);
            let mut g = 0usize;
            for i in b * BLOCK..((b + 1) * BLOCK).min(n) {
                for e in off[i] as usize..off[i + 1] as usize {
                    let v = inc[e - self.e0];
                    let new = (v & DONE == 0) & ((v & !TOUCH) as usize > i);
                    gathered[g] = [e as u32, i as u32];
                    g += usize::from(new);
                    if g == GATHER {
                        self.convert(&gathered, inc, off, disks, &mut out, touched, &mut cross);
                        g = 0;
                    }
                }
            }
            self.convert(&gathered[..g], inc, off, disks, &mut out, touched, &mut cross);
            debug_assert_eq!(self.kt, base + touching);
            debug_assert!(own.get(b + 1).is_none_or(|o| o[0] as usize == self.kn));
        }
        self
    }

    /// Numbers the new pairs of the `gathered` (entry, row) in order: writes their ends and
    /// turns their two entries into `slot(k, s) | DONE` (a cross pair's own entry only).
    #[allow(clippy::too_many_arguments)]
    pub(super) fn convert(
        &mut self,
        gathered: &[[u32; 2]],
        inc: &mut [u32],
        off: &[u32],
        disks: Disks,
        out: &mut PairOut,
        touched: &mut [u64],
        cross: &mut Option<&mut Vec<u32>>,
    ) {
        // Selects by masks (all ones or zero), so that no branch depends on the entries.
        let pick = |m: usize, yes: usize, no: usize| no ^ ((no ^ yes) & m);
        for &[e, i] in gathered {
            let (e, i) = (e as usize - self.e0, i as usize);
            let v = inc[e];
            let t = usize::from(v & TOUCH != 0).wrapping_neg();
            let j = (v & !TOUCH) as usize;
            let k = pick(t, self.kt, self.kn);
            let i_is_a = disks.id[i] < disks.id[j];
            let (a, b) = if i_is_a { (i, j) } else { (j, i) };
            out.set(k - self.k0, a, b, disks);
            inc[e] = (slot(k, usize::from(!i_is_a)) | DONE as usize) as u32;
            if j < self.rows {
                // The partner's entry for `i`: the one raw entry of row `j` equal to `i`.
                let (r0, len) = (off[j] as usize - self.e0, (off[j + 1] - off[j]) as usize);
                let mut f = e;
                if len <= SCAN && r0 + SCAN <= inc.len() {
                    let hits = inc[r0..r0 + SCAN]
                        .iter()
                        .enumerate()
                        .fold(0u32, |h, (t, &w)| h | u32::from(w & !TOUCH == i as u32) << t);
                    let t = (hits & ((1 << len) - 1) | 1 << SCAN).trailing_zeros() as usize;
                    f = pick(usize::from(t < SCAN).wrapping_neg(), r0 + t, e);
                } else if let Some(t) = inc[r0..r0 + len].iter().position(|&w| w & !TOUCH == i as u32) {
                    f = r0 + t;
                }
                debug_assert_ne!(f, e, "the list is symmetric");
                inc[f] = (slot(k, usize::from(i_is_a)) | DONE as usize) as u32;
            } else if let Some(cross) = cross {
                cross.push(k as u32);
            }
            if self.o / 64 != self.word {
                touched[self.word - self.w0] |= self.bits;
                (self.word, self.bits) = (self.o / 64, 0);
            }
            self.bits |= ((t & 1) as u64) << (self.o % 64);
            self.o += 1;
            self.kt += t & 1;
            self.kn += !t & 1;
        }
    }
}
