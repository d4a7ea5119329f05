//! The row search over the grid's 3 x 3 stencils (the scalar loop; with AVX-512 where the
//! grid allows it, [`super::search_avx512`]).

use super::grid::{Grid, TOUCH};
#[cfg(target_arch = "x86_64")]
use super::search_avx512::search_rows_avx512;
use super::sort::sort_row;
use crate::state::State;

/// The rows of disks `first..first + lens.len()` (partners within `R_i + R_j + skin`, sorted by
/// id; [`TOUCH`] marks the partners that touch) one after another into `out`, each row's length
/// into `lens`; the number of entries, or `None` when `out` is too short. `cells[g]..cells[g +
/// 1]` indexes cell `g`'s disks in `items`.
pub(super) fn search_rows(st: &State, grid: &Grid, cells: &[u32], items: &[u32], first: usize, lens: &mut [u32], out: &mut [u32]) -> Option<usize> {
    #[cfg(target_arch = "x86_64")]
    if grid.simd {
        // SAFETY: `simd` is set only where the CPU has AVX-512F and VL and `4 N < 2^31`.
        return unsafe { search_rows_avx512(st, grid, cells, items, first, lens, out) };
    }
    let (pv, radius) = (&st.pv[..st.len()], &st.radius[..st.len()]);
    let mut at = 0usize;
    for (k, len) in lens.iter_mut().enumerate() {
        let i = first + k;
        let [xi, yi, _, _] = pv[i].0;
        let ri = radius[i];
        let start = at;
        for candidates in grid.stencil(cells, items, xi, yi) {
            // Whether `j` is a partner, and the entry: `j`, with `TOUCH` when the two touch now.
            let partner = |j: u32| {
                let [xj, yj, _, _] = pv[j as usize].0;
                let dx = xi - xj;
                let dy = yi - yj;
                let (rsq, rs) = (dx * dx + dy * dy, ri + radius[j as usize]);
                let cut = rs + grid.skin;
                ((rsq < cut * cut) & (j as usize != i), j | (u32::from(rsq < rs * rs) * TOUCH))
            };
            if at + candidates.len() <= out.len() {
                // Every candidate is written and the cursor advances past the partners only:
                // no branch on the distance test.
                for &j in candidates {
                    let (yes, entry) = partner(j);
                    out[at] = entry;
                    at += usize::from(yes);
                }
            } else {
                for &j in candidates {
                    if let (true, entry) = partner(j) {
                        *out.get_mut(at)? = entry;
                        at += 1;
                    }
                }
            }
        }
        sort_row(&mut out[start..at], &st.id, grid.sort8);
        *len = (at - start) as u32;
    }
    Some(at)
}
