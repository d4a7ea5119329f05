//! The row search with AVX-512: the same rows as the scalar search, bit for bit.

use super::grid::{Grid, TOUCH};
use super::sort::sort_row;
use crate::state::State;

/// [`search_rows`] with the candidates of a stencil row tested 8 at a time: their positions
/// and radii loaded (when they are consecutive disks) or gathered, the same operations as the
/// scalar test in each lane (no fused multiply–add), the partners' entries compressed into the
/// row. The same rows, bit for bit.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f,avx512vl,popcnt")]
pub(super) unsafe fn search_rows_avx512(
    st: &State,
    grid: &Grid,
    cells: &[u32],
    items: &[u32],
    first: usize,
    lens: &mut [u32],
    out: &mut [u32],
) -> Option<usize> {
    use std::arch::x86_64::*;
    let n = st.len();
    debug_assert!(4 * (n + 1) < i32::MAX as usize);
    let (pv, radius) = (&st.pv[..n], &st.radius[..n]);
    let (xs, rs_ptr) = (pv.as_ptr().cast::<f64>(), radius.as_ptr());
    let (skin, touch_bit, vn) = (_mm512_set1_pd(grid.skin), _mm256_set1_epi32(TOUCH as i32), _mm256_set1_epi32(n as i32));
    let mut at = 0usize;
    for (k, len) in lens.iter_mut().enumerate() {
        let i = first + k;
        let [xi, yi, _, _] = pv[i].0;
        let ri = radius[i];
        let (vxi, vyi, vri, vi) = (_mm512_set1_pd(xi), _mm512_set1_pd(yi), _mm512_set1_pd(ri), _mm256_set1_epi32(i as i32));
        let start = at;
        for candidates in grid.stencil(cells, items, xi, yi) {
            for group in candidates.chunks(8) {
                let valid: __mmask8 = (1u16 << group.len()).wrapping_sub(1) as u8;
                // SAFETY: the masked lanes are not read, and the others are checked to be disks
                // of the state: the loads and gathers stay inside `pv` and `radius`.
                unsafe {
                    let j = _mm256_maskz_loadu_epi32(valid, group.as_ptr().cast());
                    assert!(_mm256_mask_cmplt_epu32_mask(valid, j, vn) == valid, "a cell's disk past the {n} disks");
                    let j0 = group[0] as usize;
                    let run = _mm256_add_epi32(_mm256_set1_epi32(j0 as i32), _mm256_setr_epi32(0, 1, 2, 3, 4, 5, 6, 7));
                    let (xj, yj, rj) = if _mm256_mask_cmpeq_epi32_mask(valid, j, run) == valid {
                        // Consecutive disks (as the cells hold them after a re-sort): their
                        // records and radii are loaded, not gathered.
                        let rec = xs.add(4 * j0);
                        let two = |k: u32| -> __mmask8 { (((valid >> (2 * k)) & 1) * 0x0f) | (((valid >> (2 * k + 1)) & 1) * 0xf0) };
                        let r0 = _mm512_maskz_loadu_pd(two(0), rec);
                        let r1 = _mm512_maskz_loadu_pd(two(1), rec.wrapping_add(8));
                        let r2 = _mm512_maskz_loadu_pd(two(2), rec.wrapping_add(16));
                        let r3 = _mm512_maskz_loadu_pd(two(3), rec.wrapping_add(24));
                        let pairs = _mm512_setr_epi64(0, 1, 4, 5, 8, 9, 12, 13);
                        let (a, b) = (_mm512_permutex2var_pd(r0, pairs, r1), _mm512_permutex2var_pd(r2, pairs, r3));
                        let xj = _mm512_permutex2var_pd(a, _mm512_setr_epi64(0, 2, 4, 6, 8, 10, 12, 14), b);
                        let yj = _mm512_permutex2var_pd(a, _mm512_setr_epi64(1, 3, 5, 7, 9, 11, 13, 15), b);
                        (xj, yj, _mm512_maskz_loadu_pd(valid, rs_ptr.add(j0)))
                    } else {
                        let j4 = _mm256_slli_epi32::<2>(j);
                        let zero = _mm512_setzero_pd();
                        (
                            _mm512_mask_i32gather_pd::<8>(zero, valid, j4, xs),
                            _mm512_mask_i32gather_pd::<8>(zero, valid, j4, xs.add(1)),
                            _mm512_mask_i32gather_pd::<8>(zero, valid, j, rs_ptr),
                        )
                    };
                    let dx = _mm512_sub_pd(vxi, xj);
                    let dy = _mm512_sub_pd(vyi, yj);
                    let rsq = _mm512_add_pd(_mm512_mul_pd(dx, dx), _mm512_mul_pd(dy, dy));
                    let rs = _mm512_add_pd(vri, rj);
                    let cut = _mm512_add_pd(rs, skin);
                    let partner = _mm512_mask_cmp_pd_mask::<_CMP_LT_OQ>(valid, rsq, _mm512_mul_pd(cut, cut)) & _mm256_cmpneq_epi32_mask(j, vi);
                    let touch = _mm512_cmp_pd_mask::<_CMP_LT_OQ>(rsq, _mm512_mul_pd(rs, rs));
                    let entry = _mm256_mask_or_epi32(j, touch, j, touch_bit);
                    let count = partner.count_ones() as usize;
                    if at + count > out.len() {
                        return None;
                    }
                    _mm256_mask_compressstoreu_epi32(out.as_mut_ptr().add(at).cast(), partner, entry);
                    at += count;
                }
            }
        }
        sort_row(&mut out[start..at], &st.id, grid.sort8);
        *len = (at - start) as u32;
    }
    Some(at)
}
