//! A cell grid in reduced coordinates of a periodic box, listing every pair of disks closer
//! than the interaction range exactly once, in O(N).

use crate::ModuliError;
use crate::periodic::PeriodicDisks;

/// Reusable cell-grid scratch (counting sort of disks into cells).
#[derive(Debug, Clone, Default)]
pub struct CellGrid {
    ncx: usize,
    ncy: usize,
    /// Start of each cell's disks in `order` (length `ncx * ncy + 1`).
    start: Vec<usize>,
    /// Disk indices sorted by cell.
    order: Vec<usize>,
    cell_of: Vec<usize>,
    /// Per disk, its position wrapped into the box \[length\].
    unsorted: Vec<(f64, f64)>,
    /// Per entry of `order`: the disk's position wrapped into the box \[length\] and its radius.
    wrapped: Vec<[f64; 3]>,
    /// The box's edge vectors `a = (lx, 0)`, `b = (xy, ly)`: `[lx, xy, ly]`.
    edges: [f64; 3],
}

/// How much closer than their contact distance two disks may look, as the grid places them,
/// and still be handed on \[length\]: far above the round-off of the wrapped positions (about
/// 1e-14 of the box), far below any separation that matters.
const NEAR_SLACK: f64 = 1e-6;

impl CellGrid {
    /// Sorts the disks into cells at least `range` wide in every direction.
    pub fn build(&mut self, disks: &PeriodicDisks, range: f64) -> Result<(), ModuliError> {
        let b = disks.cell;
        let ncx = (b.width() / range).floor() as usize;
        let ncy = (b.ly / range).floor() as usize;
        if ncx < 3 || ncy < 3 {
            return Err(ModuliError::BoxTooSmall {
                width: b.width(),
                height: b.ly,
                range,
            });
        }
        self.ncx = ncx;
        self.ncy = ncy;
        let n = disks.len();
        self.cell_of.clear();
        self.unsorted.clear();
        self.start.clear();
        self.start.resize(ncx * ncy + 1, 0);
        for i in 0..n {
            let (mut sx, mut sy) = b.to_reduced(disks.x[i], disks.y[i]);
            sx -= sx.floor();
            sy -= sy.floor();
            let cx = ((sx * ncx as f64) as usize).min(ncx - 1);
            let cy = ((sy * ncy as f64) as usize).min(ncy - 1);
            let c = cy * ncx + cx;
            self.cell_of.push(c);
            self.unsorted.push(b.to_cartesian(sx, sy));
            self.start[c + 1] += 1;
        }
        for c in 0..ncx * ncy {
            self.start[c + 1] += self.start[c];
        }
        self.order.clear();
        self.order.resize(n, 0);
        self.wrapped.clear();
        self.wrapped.resize(n, [0.0; 3]);
        let mut fill = self.start.clone();
        for (i, &c) in self.cell_of.iter().enumerate() {
            let (wx, wy) = self.unsorted[i];
            self.order[fill[c]] = i;
            self.wrapped[fill[c]] = [wx, wy, disks.radius[i]];
            fill[c] += 1;
        }
        self.edges = [b.lx, b.xy, b.ly];
        Ok(())
    }

    /// Calls `f(i, j)` once for every unordered pair of disks in the same or adjacent cells.
    pub fn for_each_pair(&self, mut f: impl FnMut(usize, usize)) {
        self.for_each_candidate(|k, l, _| f(self.order[k], self.order[l]));
    }

    /// [`Self::for_each_pair`] without the pairs that are clearly apart: those whose
    /// separation, as the cells place the two disks (their wrapped positions, the neighbour
    /// cell's image), exceeds the sum of their radii by more than [`NEAR_SLACK`]. Every pair
    /// closer than its contact distance is still handed on, in the same order, so a sum over
    /// the pairs that touch is the same, bit for bit; the others cost a few operations
    /// instead of a minimum image.
    pub fn for_each_near_pair(&self, mut f: impl FnMut(usize, usize)) {
        self.for_each_candidate(|k, l, shift| {
            let (p, q) = (&self.wrapped[k], &self.wrapped[l]);
            let (dx, dy) = (p[0] - q[0] - shift[0], p[1] - q[1] - shift[1]);
            let reach = p[2] + q[2] + NEAR_SLACK;
            if dx * dx + dy * dy < reach * reach {
                f(self.order[k], self.order[l]);
            }
        });
    }

    /// Calls `f(k, l, shift)` for every unordered pair of entries `k`, `l` of `order` in the
    /// same or adjacent cells, with `shift` the offset of the image of `l`'s cell next to
    /// `k`'s from its place in the box (an edge vector or two where the stencil wraps).
    #[inline(always)]
    fn for_each_candidate(&self, mut f: impl FnMut(usize, usize, [f64; 2])) {
        let (ncx, ncy) = (self.ncx as isize, self.ncy as isize);
        let [lx, xy, ly] = self.edges;
        for cy in 0..ncy {
            for cx in 0..ncx {
                let c = (cy * ncx + cx) as usize;
                let (lo, hi) = (self.start[c], self.start[c + 1]);
                for k in lo..hi {
                    for l in k + 1..hi {
                        f(k, l, [0.0, 0.0]);
                    }
                }
                // Half stencil: each pair of distinct cells is visited from one side only.
                for (ox, oy) in [(1, 0), (-1, 1), (0, 1), (1, 1)] {
                    let (wrap_x, wrap_y) = ((cx + ox).div_euclid(ncx) as f64, (cy + oy).div_euclid(ncy) as f64);
                    let shift = [wrap_x * lx + wrap_y * xy, wrap_y * ly];
                    let d = ((cy + oy).rem_euclid(ncy) * ncx + (cx + ox).rem_euclid(ncx)) as usize;
                    for k in lo..hi {
                        for l in self.start[d]..self.start[d + 1] {
                            f(k, l, shift);
                        }
                    }
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::periodic::PeriodicBox;
    use rand_chacha::ChaCha8Rng;
    use rand_core::{RngCore, SeedableRng};

    #[test]
    fn every_close_pair_exactly_once() {
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        let mut u = || (rng.next_u64() >> 11) as f64 / (1u64 << 53) as f64;
        let cell = PeriodicBox { lx: 9.0, ly: 7.5, xy: 0.8 };
        let n = 300;
        let (mut x, mut y) = (Vec::new(), Vec::new());
        for _ in 0..n {
            let (cx, cy) = cell.to_cartesian(u(), u());
            x.push(cx);
            y.push(cy);
        }
        let disks = PeriodicDisks {
            cell,
            x,
            y,
            radius: vec![0.7; n],
            kn: 1.0,
        };
        let range = 1.4;
        let mut grid = CellGrid::default();
        grid.build(&disks, range).unwrap();
        let mut seen = std::collections::BTreeMap::new();
        grid.for_each_pair(|i, j| *seen.entry((i.min(j), i.max(j))).or_insert(0) += 1);
        let mut expected = 0;
        for i in 0..n {
            for j in i + 1..n {
                let (dx, dy) = cell.minimum_image(disks.x[i] - disks.x[j], disks.y[i] - disks.y[j]);
                if dx * dx + dy * dy < range * range {
                    expected += 1;
                    assert_eq!(seen.get(&(i, j)), Some(&1), "pair {i} {j}");
                }
            }
        }
        assert!(expected > 100);
        assert!(seen.values().all(|&c| c == 1), "no pair visited twice");
    }

    /// The near pairs are the pairs of `for_each_pair`, in its order, less some that do not
    /// touch: every pair closer than its contact distance (by the minimum image) is among
    /// them, in a sheared box, with disks of two radii placed up to two boxes outside it,
    /// and most pairs apart are not.
    #[test]
    fn near_pairs_are_the_touching_pairs_in_the_same_order() {
        let mut rng = ChaCha8Rng::seed_from_u64(5);
        let mut u = || (rng.next_u64() >> 11) as f64 / (1u64 << 53) as f64;
        let cell = PeriodicBox { lx: 11.0, ly: 9.5, xy: -1.3 };
        let n = 400;
        let (mut x, mut y, mut radius) = (Vec::new(), Vec::new(), Vec::new());
        for k in 0..n {
            let (cx, cy) = cell.to_cartesian(5.0 * u() - 2.0, 5.0 * u() - 2.0);
            x.push(cx);
            y.push(cy);
            radius.push(if k % 2 == 0 { 0.5 } else { 0.7 });
        }
        let disks = PeriodicDisks { cell, x, y, radius, kn: 1.0 };
        let mut grid = CellGrid::default();
        grid.build(&disks, 1.4).unwrap();
        let (mut all, mut near) = (Vec::new(), Vec::new());
        grid.for_each_pair(|i, j| all.push((i, j)));
        grid.for_each_near_pair(|i, j| near.push((i, j)));
        let touching = |&(i, j): &(usize, usize)| {
            let (dx, dy) = cell.minimum_image(disks.x[i] - disks.x[j], disks.y[i] - disks.y[j]);
            let radsum = disks.radius[i] + disks.radius[j];
            dx * dx + dy * dy < radsum * radsum
        };
        let kept: Vec<_> = all.iter().copied().filter(|p| near.contains(p)).collect();
        assert_eq!(kept, near, "a subsequence of the pairs, in their order");
        let touch: Vec<_> = all.iter().copied().filter(touching).collect();
        assert!(touch.len() > 50, "{} touching pairs", touch.len());
        assert_eq!(near.iter().copied().filter(touching).collect::<Vec<_>>(), touch, "every touching pair");
        assert!(near.len() < touch.len() + touch.len() / 10, "{} near pairs for {} touching", near.len(), touch.len());
        assert!(all.len() > 3 * near.len(), "{} pairs, {} near", all.len(), near.len());
    }
}
