//! A cell grid in reduced coordinates of a periodic box, listing every pair of disks closer
//! than the interaction range exactly once, in O(N).
//!
//! Kept apart from kappa-sim's neighbour list on purpose: that one is the annulus's (no
//! periodic images; wall candidates; rows in id order for LAMMPS's summation order), this
//! one lists the minimum images of a sheared periodic box.

use crate::ModuliError;
pub use crate::near_pairs::NearPairs;
use crate::pair_forces::add_pair_forces;
use crate::periodic::PeriodicDisks;
use kappa_sim::Kernel;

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
    /// The pairs that can touch ([`Self::near_pairs`]), in the order of
    /// [`Self::for_each_pair`], the positions they were listed at, and the box's bits, the
    /// range's and the disk count then (`None`: not listed for the current cells).
    near: NearPairs,
    listed_at: (Vec<f64>, Vec<f64>, Vec<f64>),
    /// Per disk, the squared distance it may move from where the list was made and keep it:
    /// half the skin, or less near a face of its cell.
    allowed: Vec<f64>,
    /// The disks listed nearer a face of their cell than [`WATCHED_MARGIN`]: they may move by
    /// half the skin and their cells are checked instead.
    watched: Vec<usize>,
    listed_for: Option<([u64; 3], u64, usize)>,
    /// The range of the list when it is the disks' contact range ([`contact_range`]).
    contact_range: Option<f64>,
    /// Listings of the near pairs so far.
    pub(crate) listings: u64,
    /// How the forces of the near pairs are computed (the same bits whichever; `None`: the
    /// widest this CPU has).
    kernel: Option<Kernel>,
}

/// The interaction range of disks of radii `radius`: twice the largest \[length\].
pub(crate) fn contact_range(radius: &[f64]) -> f64 {
    2.0 * radius.iter().copied().fold(0.0, f64::max)
}

/// How much farther apart than their contact distance two disks may be when the near pairs
/// are listed \[length\]: the list holds while no disk has moved by half of it (and none into
/// another cell). A small skin: a minimization's late steps, most of them, move the disks by
/// far less.
const NEAR_SKIN: f64 = 0.05;

/// A disk listed nearer a face of its cell than this \[length\] is watched: each check of the
/// list finds its cell (two divisions) rather than bound its move by the margin, which it
/// would soon exceed. About one disk in a hundred.
const WATCHED_MARGIN: f64 = 0.05 * NEAR_SKIN;

/// How much closer than their contact distance two disks may look, as the grid places them,
/// and still be handed on \[length\]: far above the round-off of the wrapped positions (about
/// 1e-14 of the box), far below any separation that matters.
const NEAR_SLACK: f64 = 1e-6;

impl CellGrid {
    /// An empty grid whose evaluations compute the pair forces with `kernel` (one this CPU
    /// lacks falls back to the portable one); [`CellGrid::default`] takes
    /// [`Kernel::detect`]'s.
    pub fn with_kernel(kernel: Kernel) -> Self {
        Self {
            kernel: Some(kernel),
            ..Self::default()
        }
    }

    /// The kernel of the pair forces.
    pub fn kernel(&self) -> Kernel {
        self.kernel.unwrap_or_else(Kernel::detect)
    }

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
        let n = disks.len();
        // The pair lists hold indices as u32 and the pair loop's lanes gather by i32.
        if n > i32::MAX as usize {
            return Err(ModuliError::InvalidParameter {
                field: "n",
                value: n.to_string(),
                expected: format!("at most {} disks in a box", i32::MAX),
            });
        }
        self.ncx = ncx;
        self.ncy = ncy;
        self.listed_for = None;
        self.cell_of.clear();
        self.unsorted.clear();
        self.start.clear();
        self.start.resize(ncx * ncy + 1, 0);
        for i in 0..n {
            let (c, wrapped) = self.cell_index(disks, i);
            self.cell_of.push(c);
            self.unsorted.push(wrapped);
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

    /// The cell of disk `i` of `disks` in the grid's current layout, and its position wrapped
    /// into the box.
    fn cell_index(&self, disks: &PeriodicDisks, i: usize) -> (usize, (f64, f64)) {
        let b = disks.cell;
        let (ncx, ncy) = (self.ncx, self.ncy);
        let (mut sx, mut sy) = b.to_reduced(disks.x[i], disks.y[i]);
        sx -= sx.floor();
        sy -= sy.floor();
        let cx = ((sx * ncx as f64) as usize).min(ncx - 1);
        let cy = ((sy * ncy as f64) as usize).min(ncy - 1);
        (cy * ncx + cx, b.to_cartesian(sx, sy))
    }

    /// Calls `f(i, j)` once for every unordered pair of disks in the same or adjacent cells.
    pub fn for_each_pair(&self, mut f: impl FnMut(usize, usize)) {
        self.for_each_candidate(|k, l, _| f(self.order[k], self.order[l]));
    }

    /// The pairs of [`Self::for_each_pair`] for `disks` (cells at least `range` wide) that
    /// can touch, as `[i, j]` in its order: every pair closer than its contact distance is
    /// there, in the same order, so a sum over the pairs that touch is the same, bit for bit,
    /// and most pairs apart are not. The list is that of the last call while it is sure to
    /// hold: the same box, range and radii, none of the disks moved by half of [`NEAR_SKIN`]
    /// since it was made (the pairs apart by less than their contact distance plus the skin)
    /// nor into another cell (which would change the order: a disk's move is bounded by its
    /// margin from its cell's faces, and its cell found again where it exceeds it); else the
    /// disks are sorted into cells again and it is made anew.
    pub fn near_pairs(&mut self, disks: &PeriodicDisks, range: f64) -> Result<&NearPairs, ModuliError> {
        if !self.near_pairs_hold(disks, range) {
            self.build(disks, range)?;
            self.list_near_pairs(disks, range);
        }
        Ok(&self.near)
    }

    /// [`Self::near_pairs`] at the disks' contact range, twice their largest radius, which is
    /// taken only when the list is made anew (while the list holds, the radii are those it
    /// was made for).
    pub(crate) fn contact_pairs(&mut self, disks: &PeriodicDisks) -> Result<&NearPairs, ModuliError> {
        match self.contact_range {
            Some(range) if self.near_pairs_hold(disks, range) => Ok(&self.near),
            _ => self.near_pairs(disks, contact_range(&disks.radius)),
        }
    }

    /// The forces of the pairs touching at the disks' contact range into `fx`, `fy`, summed
    /// pair by pair in the list's order with the grid's [`Kernel`].
    pub(crate) fn contact_forces(&mut self, disks: &PeriodicDisks, fx: &mut Vec<f64>, fy: &mut Vec<f64>) -> Result<(), ModuliError> {
        self.contact_pairs(disks)?;
        fx.clear();
        fx.resize(disks.len(), 0.0);
        fy.clear();
        fy.resize(disks.len(), 0.0);
        add_pair_forces(self.kernel(), disks, &self.near, fx, fy);
        Ok(())
    }

    fn near_pairs_hold(&self, disks: &PeriodicDisks, range: f64) -> bool {
        let b = disks.cell;
        if self.listed_for != Some(([b.lx, b.xy, b.ly].map(f64::to_bits), range.to_bits(), disks.len())) {
            return false;
        }
        let (x0, y0, r0) = &self.listed_at;
        // One pass without an early exit, which the compiler runs in lanes: the radii the
        // same bits, and every disk within its allowed move (false for a position that is not
        // a number: it relists).
        let (mut same_radii, mut within) = (true, true);
        for ((((x, y), r), (x0, y0)), (r0, allowed)) in disks
            .x
            .iter()
            .zip(&disks.y)
            .zip(&disks.radius)
            .zip(x0.iter().zip(y0))
            .zip(r0.iter().zip(&self.allowed))
        {
            let (dx, dy) = (x - x0, y - y0);
            within &= dx * dx + dy * dy <= *allowed;
            same_radii &= r.to_bits() == r0.to_bits();
        }
        if !same_radii {
            return false;
        }
        // A disk that moved beyond its margin keeps the list if it is still within half the
        // skin and in the cell it was listed in: the cells, hence the order, are then those
        // of a grid made anew. The watched disks are always checked so.
        let half_skin = 0.5 * NEAR_SKIN;
        let in_its_cell = |i: usize| self.cell_index(disks, i).0 == self.cell_of[i];
        let moved_within = within
            || (0..disks.len()).all(|i| {
                let (dx, dy) = (disks.x[i] - x0[i], disks.y[i] - y0[i]);
                let d2 = dx * dx + dy * dy;
                d2 <= self.allowed[i] || (d2 <= half_skin * half_skin && in_its_cell(i))
            });
        moved_within && self.watched.iter().all(|&i| in_its_cell(i))
    }

    /// The distance disk `i` of `disks` (in the cells just built) may move and stay
    /// within half the skin and in its cell: a move by `d` changes its reduced coordinates by
    /// at most `d (1 + |xy| / ly) / lx` and `d / ly`; the margin from the cell's faces is
    /// shrunk far beyond the round-off of the reduced coordinates.
    fn allowed_move(&self, disks: &PeriodicDisks, i: usize) -> f64 {
        let b = disks.cell;
        let (ncx, ncy) = (self.ncx as f64, self.ncy as f64);
        let (mut sx, mut sy) = b.to_reduced(disks.x[i], disks.y[i]);
        sx -= sx.floor();
        sy -= sy.floor();
        let c = self.cell_of[i];
        let (fx, fy) = (sx * ncx - (c % self.ncx) as f64, sy * ncy - (c / self.ncx) as f64);
        let to_x = fx.min(1.0 - fx) / ncx * b.lx / (1.0 + b.xy.abs() / b.ly);
        let to_y = fy.min(1.0 - fy) / ncy * b.ly;
        (to_x.min(to_y) * (1.0 - 1e-6) - 1e-9).clamp(0.0, 0.5 * NEAR_SKIN)
    }

    /// Lists the near pairs of the cells just built: those whose separation, as the cells
    /// place the two disks (their wrapped positions, the neighbour cell's image), is below
    /// the sum of their radii plus [`NEAR_SKIN`] and [`NEAR_SLACK`].
    fn list_near_pairs(&mut self, disks: &PeriodicDisks, range: f64) {
        let mut near = std::mem::take(&mut self.near);
        near.clear(disks.len());
        self.for_each_candidate(|k, l, shift| {
            let (p, q) = (&self.wrapped[k], &self.wrapped[l]);
            let (dx, dy) = (p[0] - q[0] - shift[0], p[1] - q[1] - shift[1]);
            let reach = p[2] + q[2] + NEAR_SKIN + NEAR_SLACK;
            if dx * dx + dy * dy < reach * reach {
                near.push(self.order[k], self.order[l], &disks.radius);
            }
        });
        self.near = near;
        let (x0, y0, r0) = &mut self.listed_at;
        x0.clone_from(&disks.x);
        y0.clone_from(&disks.y);
        r0.clone_from(&disks.radius);
        let (mut allowed, mut watched) = (std::mem::take(&mut self.allowed), std::mem::take(&mut self.watched));
        allowed.clear();
        watched.clear();
        let half_skin = 0.5 * NEAR_SKIN;
        for i in 0..disks.len() {
            let d = self.allowed_move(disks, i);
            if d < WATCHED_MARGIN {
                watched.push(i);
                allowed.push(half_skin * half_skin);
            } else {
                allowed.push(d * d);
            }
        }
        (self.allowed, self.watched) = (allowed, watched);
        let b = disks.cell;
        self.listed_for = Some(([b.lx, b.xy, b.ly].map(f64::to_bits), range.to_bits(), disks.len()));
        self.contact_range = Some(range).filter(|r| r.to_bits() == contact_range(&disks.radius).to_bits());
        self.listings += 1;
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
    /// them, in a sheared box, with disks of two radii placed up to two boxes outside it; and
    /// so they stay while the list is kept (small moves) and when it is made again (a move
    /// by more than half the skin, a disk into another cell, another box).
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
        let mut disks = PeriodicDisks { cell, x, y, radius, kn: 1.0 };
        let mut grid = CellGrid::default();
        let check = |disks: &PeriodicDisks, grid: &mut CellGrid| {
            let near: Vec<(usize, usize)> = grid.near_pairs(disks, 1.4).unwrap().pairs().map(|[i, j]| (i as usize, j as usize)).collect();
            let mut fresh = CellGrid::default();
            fresh.build(disks, 1.4).unwrap();
            let mut all = Vec::new();
            fresh.for_each_pair(|i, j| all.push((i, j)));
            let touching = |&(i, j): &(usize, usize)| {
                let (dx, dy) = disks.cell.minimum_image(disks.x[i] - disks.x[j], disks.y[i] - disks.y[j]);
                let radsum = disks.radius[i] + disks.radius[j];
                dx * dx + dy * dy < radsum * radsum
            };
            let touch: Vec<_> = all.iter().copied().filter(touching).collect();
            assert!(touch.len() > 50, "{} touching pairs", touch.len());
            assert_eq!(
                near.iter().copied().filter(touching).collect::<Vec<_>>(),
                touch,
                "every touching pair, in order"
            );
            assert!(all.len() > 2 * near.len(), "{} pairs, {} near", all.len(), near.len());
        };
        check(&disks, &mut grid);
        assert_eq!(grid.listings, 1);
        // Moves well inside the skin keep the list unless a disk changed cells.
        for step in 0..20 {
            for i in 0..n {
                disks.x[i] += 1e-5 * (u() - 0.5);
                disks.y[i] += 1e-5 * (u() - 0.5);
            }
            check(&disks, &mut grid);
            assert!(grid.listings <= 2 + step, "{} listings", grid.listings);
        }
        let kept = grid.listings;
        assert!(kept < 6, "the list kept through most of the small moves: {kept} listings in 21 calls");
        // A disk just inside a face of its cell, listed; then just across it.
        let (_, sy) = disks.cell.to_reduced(disks.x[11], disks.y[11]);
        let sy = sy - sy.floor();
        (disks.x[11], disks.y[11]) = disks.cell.to_cartesian(1.0 / grid.ncx as f64 - 1e-9, sy);
        check(&disks, &mut grid);
        let cell = grid.cell_of[11];
        let before = grid.listings;
        disks.x[11] += 1e-7;
        check(&disks, &mut grid);
        assert_eq!(grid.listings, before + 1);
        assert_ne!(grid.cell_of[11], cell, "the disk is in the next cell");
        // Moved on into that cell by more than its margin (it is watched) but less than
        // half the skin: kept.
        assert!(grid.watched.contains(&11), "a disk 1e-7 from a face is watched");
        let kept = grid.listings;
        disks.x[11] += 0.01;
        check(&disks, &mut grid);
        assert_eq!(grid.listings, kept, "a watched disk that stays in its cell keeps the list");
        // A disk 0.01 from the left face of its cell, not watched: moved away from the face
        // by more than its margin, within half the skin, it keeps the list; moved back across
        // the face (by less than half the skin from where it was listed), it does not.
        let (ncx, ncy) = (grid.ncx as f64, grid.ncy as f64);
        let (left, middle) = (3.0 / ncx + 0.01 / disks.cell.lx, 2.5 / ncy);
        (disks.x[13], disks.y[13]) = disks.cell.to_cartesian(left, middle);
        check(&disks, &mut grid);
        assert!(
            !grid.watched.contains(&13) && grid.allowed[13] < 0.01 * 0.01,
            "margin {}",
            grid.allowed[13].sqrt()
        );
        let kept = grid.listings;
        disks.x[13] += 0.015;
        check(&disks, &mut grid);
        assert_eq!(grid.listings, kept, "a disk past its margin but in its cell keeps the list");
        disks.x[13] -= 0.03;
        check(&disks, &mut grid);
        assert_eq!(grid.listings, kept + 1, "a disk into the next cell makes it anew");
        // A watched disk into the next cell while another disk is past its margin.
        (disks.x[11], disks.y[11]) = disks.cell.to_cartesian(1.0 / ncx - 1e-9, middle);
        (disks.x[13], disks.y[13]) = disks.cell.to_cartesian(left, middle);
        check(&disks, &mut grid);
        assert!(grid.watched.contains(&11) && !grid.watched.contains(&13));
        let kept = grid.listings;
        disks.x[13] += 0.015;
        disks.x[11] += 1e-7;
        check(&disks, &mut grid);
        assert_eq!(grid.listings, kept + 1, "a watched disk into the next cell makes it anew");
        let kept = grid.listings;
        // One disk moved by more than half the skin; then another box.
        disks.x[7] += 0.03;
        check(&disks, &mut grid);
        assert_eq!(grid.listings, kept + 1);
        disks.deform(1e-3, 2e-3, -1e-3);
        check(&disks, &mut grid);
        assert_eq!(grid.listings, kept + 2);
    }
}
