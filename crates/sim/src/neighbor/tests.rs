//! Tests of the neighbour list: re-sorts keep each disk's values, pair numbering, the search
//! against brute force and on two threads.

use super::grid::{Grid, TOUCH};
use super::list::{BLOCK, NeighborList};
use super::search::search_rows;
use crate::kernel::slot;
use crate::state::State;

/// `n` disks at random in an annulus of outer radius `r_out`, overlapping freely.
fn disks(n: usize, r_out: f64, seed: u64) -> State {
    let mut rng = crate::rng::Rng::new(seed);
    let (mut x, mut y, mut radius) = (Vec::new(), Vec::new(), Vec::new());
    while x.len() < n {
        let (px, py) = ((2.0 * rng.uniform() - 1.0) * r_out, (2.0 * rng.uniform() - 1.0) * r_out);
        let d = px.hypot(py);
        if d > 2.0 + 0.8 && d < r_out - 0.8 {
            x.push(px);
            y.push(py);
            radius.push(if rng.uniform() < 0.5 { 0.7 } else { 0.5 });
        }
    }
    State::at_rest(x, y, radius, vec![1.0; n], 2.0, r_out).unwrap()
}

/// Every row entry as `slot(k, s)`.
fn slots(nl: &NeighborList) -> Vec<u32> {
    let n = nl.offsets.len() - 1;
    (0..n)
        .flat_map(|i| (nl.offsets[i] as usize..nl.offsets[i + 1] as usize).map(move |e| nl.full_slot(i, e) as u32))
        .collect()
}

/// Offsets, incidence, pair ends, the blocks' own pairs, the touch bits, the pairs' masses
/// and classes, the wall candidates and the reference positions, one after another.
fn lists(nl: &NeighborList) -> Vec<u32> {
    let own: Vec<u32> = nl.own.iter().flatten().copied().collect();
    let touched: Vec<u32> = nl.touched.iter().flat_map(|&w| [w as u32, (w >> 32) as u32]).collect();
    let meff: Vec<u32> = nl.pair_meff.iter().flat_map(|m| [m.to_bits() as u32, (m.to_bits() >> 32) as u32]).collect();
    let class: Vec<u32> = nl.pair_class.iter().map(|&c| u32::from(c)).collect();
    let x0: Vec<u32> = nl
        .x0
        .iter()
        .chain(&nl.y0)
        .flat_map(|v| [v.to_bits() as u32, (v.to_bits() >> 32) as u32])
        .collect();
    let walls = [&nl.inner[..], &[u32::MAX], &nl.outer, &[u32::MAX], &nl.walls_by_index].concat();
    [
        &nl.offsets[..],
        &slots(nl)[..],
        &nl.pair_a,
        &nl.pair_b,
        &own,
        &touched,
        &meff,
        &class,
        &walls,
        &x0,
    ]
    .concat()
}

/// A re-sort moves every disk's values with it: per-disk masses, and equal masses held
/// once stay so.
#[test]
fn resort_keeps_each_disks_values() {
    let base = disks(2000, 40.0, 7);
    let masses: Vec<f64> = (0..base.len()).map(|i| if i % 3 == 0 { 1.96 } else { 1.0 }).collect();
    let xs: Vec<f64> = base.xs().collect();
    let ys: Vec<f64> = base.ys().collect();
    let mixed = State::at_rest(xs, ys, base.radius.clone(), masses, base.r_in, base.r_out).unwrap();
    for state in [base, mixed] {
        let before = state.sorted_by_id();
        let mut moved = state.clone();
        let mut nl = NeighborList::default();
        nl.build(&mut moved, 0.3, 1, false);
        assert_eq!(nl.sorts, 1);
        assert_ne!(moved.id, state.id, "the disks were re-sorted");
        assert_eq!(moved.sorted_by_id(), before);
        assert_eq!(moved.uniform_mass(), state.uniform_mass());
    }
}

/// The half list numbers the pairs block by block of their lower storage index, in each
/// block those touching first, each part in row order; each pair's `a` is the disk of
/// lower id, each row entry names its pair's slot on its side, and `row_order` gives back
/// the row order: against a numbering written out from brute-force rows, on states dense
/// enough for rows longer than the numbering's scan. The entries are read back from
/// their narrow form, in a window and in a whole list, each of a length that is not a
/// power of two, padded and not.
#[test]
fn pairs_are_numbered_in_row_order() {
    let cases = [(1500, 28.0, false), (1200, 17.0, false), (250, 9.0, true)];
    for ((n, r_out, whole), padded) in cases.into_iter().flat_map(|c| [(c, false), (c, true)]) {
        let mut state = disks(n, r_out, 9);
        let mut nl = NeighborList {
            pad_min_window: Some(if padded { 0 } else { usize::MAX }),
            ..NeighborList::default()
        };
        nl.build(&mut state, 0.3, 1, false);
        // Narrow entries either way, a window (of a length that is no power of two) or
        // the whole list; in rows of 8 (the longer rows' rest apart) or not.
        assert!(nl.narrow);
        assert_eq!(nl.padded, padded);
        assert_eq!(nl.ring_mask() == u32::MAX, whole);
        assert!(whole || !nl.window.is_power_of_two(), "window {}", nl.window);
        let n = state.len();
        let rows: Vec<Vec<usize>> = (0..n)
            .map(|i| {
                let [xi, yi] = state.position(i);
                let mut row: Vec<usize> = (0..n)
                    .filter(|&j| {
                        let [xj, yj] = state.position(j);
                        let cut = state.radius[i] + state.radius[j] + 0.3;
                        j != i && (xi - xj) * (xi - xj) + (yi - yj) * (yi - yj) < cut * cut
                    })
                    .collect();
                row.sort_unstable_by_key(|&j| state.id[j]);
                row
            })
            .collect();
        let (mut pa, mut pb, mut number, mut in_row_order) = (Vec::new(), Vec::new(), std::collections::HashMap::new(), Vec::new());
        let touch = |i: usize, j: usize| {
            let ([xi, yi], [xj, yj]) = (state.position(i), state.position(j));
            let rs = state.radius[i] + state.radius[j];
            (xi - xj) * (xi - xj) + (yi - yj) * (yi - yj) < rs * rs
        };
        let mut split = 0;
        for b0 in (0..n).step_by(BLOCK) {
            let own: Vec<(usize, usize)> = (b0..(b0 + BLOCK).min(n))
                .flat_map(|i| rows[i].iter().filter(move |&&j| j > i).map(move |&j| (i, j)))
                .collect();
            let first = pa.len();
            for (i, j) in own
                .iter()
                .copied()
                .filter(|&(i, j)| touch(i, j))
                .chain(own.iter().copied().filter(|&(i, j)| !touch(i, j)))
            {
                number.insert((i, j), pa.len());
                let (a, b) = if state.id[i] < state.id[j] { (i, j) } else { (j, i) };
                pa.push(a as u32);
                pb.push(b as u32);
            }
            // Both parts non-empty somewhere, so that the split is tested.
            split += usize::from(own.iter().any(|&(i, j)| touch(i, j)) && own.iter().any(|&(i, j)| !touch(i, j)));
            in_row_order.extend(own.iter().map(|p| number[p]));
            let mut got = Vec::new();
            nl.row_order(b0 / BLOCK, usize::MAX, |k| got.push(k));
            assert_eq!(got, in_row_order[first..], "block {}", b0 / BLOCK);
        }
        assert!(split > 0);
        let longest = rows.iter().map(Vec::len).max().unwrap();
        assert!(whole || longest > 8, "longest row {longest}: the scan's fallback is not reached");
        assert_eq!(nl.pairs, pa.len());
        assert_eq!((&nl.pair_a[..nl.pairs], &nl.pair_b[..nl.pairs]), (&pa[..], &pb[..]));
        let incidence: Vec<u32> = rows
            .iter()
            .enumerate()
            .flat_map(|(i, row)| row.iter().map(move |&j| (i, j)))
            .map(|(i, j)| {
                let k = number[&(i.min(j), i.max(j))];
                slot(k, usize::from(pb[k] as usize == i)) as u32
            })
            .collect();
        assert_eq!(slots(&nl), incidence);
    }
}

/// The searched rows are every pair within `R_i + R_j + skin`, sorted by id, those touching
/// marked, whatever the room left in the output: with room for every candidate (the
/// unchecked path), with room for exactly the partners (the last rows take the checked
/// path), and with one entry too few (`None`). The disks are in cell order (the vector
/// search loads each candidate group's records), in random order (it gathers them), and in
/// cell order with a third of them moved since (both).
#[test]
fn searched_rows_are_the_brute_force_rows() {
    let mut sorted = disks(1500, 28.0, 5);
    NeighborList::default().build(&mut sorted, 0.3, 1, false);
    let mut moved = sorted.clone();
    let mut rng = crate::rng::Rng::new(9);
    for i in (0..moved.len()).step_by(3) {
        let [x, y] = moved.position(i);
        moved.set_position(i, [x + 2.0 * (rng.uniform() - 0.5), y + 2.0 * (rng.uniform() - 0.5)]);
    }
    for state in [sorted, disks(1500, 28.0, 5), moved] {
        check_search(&state);
    }
}

fn check_search(state: &State) {
    let n = state.len();
    let mut want: Vec<Vec<u32>> = (0..n)
        .map(|i| {
            let [xi, yi] = state.position(i);
            (0..n as u32)
                .filter(|&j| {
                    let [xj, yj] = state.position(j as usize);
                    let cut = state.radius[i] + state.radius[j as usize] + 0.3;
                    j as usize != i && (xi - xj) * (xi - xj) + (yi - yj) * (yi - yj) < cut * cut
                })
                .collect()
        })
        .collect();
    for (i, row) in want.iter_mut().enumerate() {
        row.sort_unstable_by_key(|&j| state.id[j as usize]);
        // The partners that touch are marked.
        let [xi, yi] = state.position(i);
        for j in row.iter_mut() {
            let [xj, yj] = state.position(*j as usize);
            let rs = state.radius[i] + state.radius[*j as usize];
            *j |= u32::from((xi - xj) * (xi - xj) + (yi - yj) * (yi - yj) < rs * rs) * TOUCH;
        }
    }
    let total: usize = want.iter().map(Vec::len).sum();
    assert!(total > 4 * n, "{total} entries");
    let marked = want.iter().flatten().filter(|&&j| j & TOUCH != 0).count();
    assert!(marked > 0 && marked < total, "{marked} of {total} touch");
    // The grid of the build, with the disks of the cells in storage order (after its re-sort).
    let rmax = state.radius.iter().copied().fold(0.0, f64::max);
    let nc = ((2.0 * state.r_out / (2.0 * rmax + 0.3)).floor() as usize).clamp(1, ((4 * n) as f64).sqrt() as usize + 2);
    let grid = Grid {
        nc,
        half_box: state.r_out,
        inv_cell: nc as f64 / (2.0 * state.r_out),
        skin: 0.3,
        sort8: false,
        simd: false,
    };
    let mut cells = vec![0u32; nc * nc + 1];
    for i in 0..n {
        let [x, y] = state.position(i);
        cells[grid.cell_of(x, y) + 1] += 1;
    }
    for c in 0..nc * nc {
        cells[c + 1] += cells[c];
    }
    let mut fill = cells.clone();
    let mut items = vec![0u32; n];
    for i in 0..n {
        let [x, y] = state.position(i);
        let c = grid.cell_of(x, y);
        items[fill[c] as usize] = i as u32;
        fill[c] += 1;
    }
    // Candidates tested one by one and rows sorted by comparisons, and (where the CPU has
    // AVX-512) candidates tested 8 at a time and rows of up to 8 sorted by the network.
    #[cfg(target_arch = "x86_64")]
    let vectors: &[(bool, bool)] = if std::arch::is_x86_feature_detected!("avx512f") && std::arch::is_x86_feature_detected!("avx512vl") {
        &[(false, false), (true, false), (false, true), (true, true)]
    } else {
        &[(false, false)]
    };
    #[cfg(not(target_arch = "x86_64"))]
    let vectors: &[(bool, bool)] = &[(false, false)];
    for (&(sort8, simd), room) in vectors.iter().flat_map(|s| [(s, total + 100), (s, total)]) {
        let grid = Grid { sort8, simd, ..grid };
        let (mut lens, mut out) = (vec![0u32; n], vec![u32::MAX; room]);
        assert_eq!(search_rows(state, &grid, &cells, &items, 0, &mut lens, &mut out), Some(total));
        let mut at = 0;
        for (i, row) in want.iter().enumerate() {
            assert_eq!(lens[i] as usize, row.len(), "row {i}");
            assert_eq!(&out[at..at + row.len()], &row[..], "row {i}");
            at += row.len();
        }
    }
    for &(sort8, simd) in vectors {
        let grid = Grid { sort8, simd, ..grid };
        let (mut lens, mut out) = (vec![0u32; n], vec![0u32; total - 1]);
        assert_eq!(search_rows(state, &grid, &cells, &items, 0, &mut lens, &mut out), None);
    }
}

/// The rows searched on two threads are the serial ones, also when a build needs far more
/// entries than the last (the halves' estimate overflows and the search falls back).
#[test]
fn two_thread_search_gives_the_serial_list() {
    let pool = rayon::ThreadPoolBuilder::new().num_threads(2).build().unwrap();
    pool.install(|| {
        let sparse = disks(3000, 60.0, 3);
        let mut dense = sparse.clone();
        for i in 0..dense.len() {
            // Pulled towards the middle of the annulus: about three times the partners.
            let [x, y] = dense.position(i);
            dense.set_position(i, [x * 0.6, y * 0.6]);
        }
        dense.r_out = 36.0;
        dense.r_in = 1.2;
        // Masses by area, so that each pair keeps its own effective mass.
        let by_area = |s: &State| {
            let mass = s.radius.iter().map(|r| r * r).collect();
            State::at_rest(s.xs().collect(), s.ys().collect(), s.radius.clone(), mass, s.r_in, s.r_out).unwrap()
        };
        let (heavy, uniform) = (by_area(&dense), sparse.uniform_mass().is_some());
        assert!(uniform && heavy.uniform_mass().is_none());
        // Unsorted (most pairs cross the halves) and sorted into cells (few do).
        for (state, sort) in [(&sparse, 0), (&heavy, 0), (&sparse, 1), (&heavy, 1)] {
            let (mut a, mut b) = (state.clone(), state.clone());
            let (mut serial, mut parallel) = (NeighborList::default(), NeighborList::default());
            serial.build(&mut a, 0.3, sort, false);
            parallel.build(&mut b, 0.3, sort, true);
            assert!(parallel.incidence.len() > 3000);
            assert!(!parallel.cross.is_empty());
            assert!(parallel.class_table.is_some() && !parallel.outer.is_empty());
            assert_eq!(lists(&serial), lists(&parallel));
            assert_eq!(a.id, b.id);
        }
        // One list, sparse then dense: the estimate from the sparse build is too small.
        let (mut a, mut b) = (sparse.clone(), dense.clone());
        let mut reused = NeighborList::default();
        reused.build(&mut a, 0.3, 0, true);
        let before = reused.incidence.len();
        reused.build(&mut b, 0.3, 0, true);
        assert!(reused.incidence.len() > 2 * before, "{before} -> {}", reused.incidence.len());
        let mut fresh = NeighborList::default();
        let mut c = dense.clone();
        fresh.build(&mut c, 0.3, 0, false);
        assert_eq!(lists(&fresh), lists(&reused));
    });
}
