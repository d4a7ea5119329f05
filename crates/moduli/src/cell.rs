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
}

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
            self.start[c + 1] += 1;
        }
        for c in 0..ncx * ncy {
            self.start[c + 1] += self.start[c];
        }
        self.order.clear();
        self.order.resize(n, 0);
        let mut fill = self.start.clone();
        for (i, &c) in self.cell_of.iter().enumerate() {
            self.order[fill[c]] = i;
            fill[c] += 1;
        }
        Ok(())
    }

    /// Calls `f(i, j)` once for every unordered pair of disks in the same or adjacent cells.
    pub fn for_each_pair(&self, mut f: impl FnMut(usize, usize)) {
        let (ncx, ncy) = (self.ncx as isize, self.ncy as isize);
        for cy in 0..ncy {
            for cx in 0..ncx {
                let c = (cy * ncx + cx) as usize;
                let own = &self.order[self.start[c]..self.start[c + 1]];
                for (k, &i) in own.iter().enumerate() {
                    for &j in &own[k + 1..] {
                        f(i, j);
                    }
                }
                // Half stencil: each pair of distinct cells is visited from one side only.
                for (ox, oy) in [(1, 0), (-1, 1), (0, 1), (1, 1)] {
                    let nx = (cx + ox).rem_euclid(ncx);
                    let ny = (cy + oy).rem_euclid(ncy);
                    let d = (ny * ncx + nx) as usize;
                    let other = &self.order[self.start[d]..self.start[d + 1]];
                    for &i in own {
                        for &j in other {
                            f(i, j);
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
}
