//! The periodic spatial re-sort of the disks into cell order.

use crate::state::{PosVel, State};

/// Reorders the disks of `state` into cell order (row-major cells, storage order within a
/// cell): new index `k` holds old disk `order[k]`, which becomes `k`.
/// In place, cycle by cycle (a permutation is a product of disjoint cycles), so no array
/// is copied; the top bit of `order` marks the places done (it ends as the identity).
pub(super) fn permute(state: &mut State, order: &mut [u32]) {
    const DONE: u32 = 1 << 31;
    let n = state.len();
    let st = state;
    // (Equal masses are held once and need no moving.)
    let per_disk = st.uniform_mass().is_none();
    let take = |st: &State, k: usize| {
        let m = if per_disk { st.mass[k] } else { 0.0 };
        (st.pv[k], [st.fx[k], st.fy[k], st.radius[k], m], st.id[k])
    };
    let put = |st: &mut State, k: usize, (pv, v, id): (PosVel, [f64; 4], u64)| {
        st.pv[k] = pv;
        [st.fx[k], st.fy[k], st.radius[k]] = [v[0], v[1], v[2]];
        if per_disk {
            st.mass[k] = v[3];
        }
        st.id[k] = id;
    };
    for start in 0..n {
        if order[start] & DONE != 0 {
            continue;
        }
        let first = take(st, start);
        let mut k = start;
        loop {
            let src = order[k] as usize;
            order[k] |= DONE;
            if src == start {
                put(st, k, first);
                break;
            }
            let v = take(st, src);
            put(st, k, v);
            k = src;
        }
    }
    for (k, item) in order.iter_mut().enumerate().take(n) {
        *item = k as u32;
    }
}
