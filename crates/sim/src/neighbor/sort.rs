//! The sort of a searched row by the partners' ids (a sorting network with AVX-512 for rows of
//! up to 8).

use super::grid::TOUCH;

/// Sorts a row's entries by their partners' ids: a row of up to 8 with a sorting network on
/// AVX-512 when `sort8` (the CPU has it and every id is below 2^32), else by comparisons.
#[inline]
pub(super) fn sort_row(row: &mut [u32], id: &[u64], sort8: bool) {
    #[cfg(target_arch = "x86_64")]
    if sort8 && row.len() <= 8 {
        // SAFETY: `sort8` is set only where the CPU has AVX-512F.
        unsafe { sort8_avx512(row, id) };
        return;
    }
    let _ = sort8;
    row.sort_unstable_by_key(|&j| id[(j & !TOUCH) as usize]);
}

/// [`sort_row`] of at most 8 entries: keys `id << 32 | entry` (ids below 2^32, unique, so
/// the order is the ids'), padded with the largest key, through the 6 compare–exchange
/// layers of a bitonic network on one register.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f,avx512vl")]
pub(super) unsafe fn sort8_avx512(row: &mut [u32], id: &[u64]) {
    use std::arch::x86_64::*;
    debug_assert!(row.len() <= 8);
    let m: __mmask8 = (1u16 << row.len()).wrapping_sub(1) as u8;
    // SAFETY: only the row's lanes are loaded, gathered and stored, and each entry (without its
    // touch bit) is checked to index `id` before the gather.
    let mut v = unsafe {
        let e = _mm256_maskz_loadu_epi32(m, row.as_ptr().cast());
        let j = _mm256_and_si256(e, _mm256_set1_epi32(!TOUCH as i32));
        let len = id.len().min(u32::MAX as usize) as u32;
        assert!(
            _mm256_mask_cmplt_epu32_mask(m, j, _mm256_set1_epi32(len as i32)) == m,
            "a row entry past the {len} disks"
        );
        let ids = _mm512_mask_i32gather_epi64::<8>(_mm512_setzero_si512(), m, j, id.as_ptr().cast());
        let keys = _mm512_or_si512(_mm512_slli_epi64::<32>(ids), _mm512_cvtepu32_epi64(e));
        _mm512_mask_mov_epi64(_mm512_set1_epi64(-1), m, keys)
    };
    // (Partner lane `i ^ d`, and the lanes that keep the larger key, per layer.)
    const LAYERS: [(i64, u8); 6] = [
        (1, 0b0110_0110),
        (2, 0b0011_1100),
        (1, 0b0101_1010),
        (4, 0b1111_0000),
        (2, 0b1100_1100),
        (1, 0b1010_1010),
    ];
    for (d, upper) in LAYERS {
        let idx = _mm512_xor_si512(_mm512_setr_epi64(0, 1, 2, 3, 4, 5, 6, 7), _mm512_set1_epi64(d));
        let p = _mm512_permutexvar_epi64(idx, v);
        v = _mm512_mask_blend_epi64(upper, _mm512_min_epu64(v, p), _mm512_max_epu64(v, p));
    }
    // SAFETY: the row's lanes to the row.
    unsafe { _mm256_mask_storeu_epi32(row.as_mut_ptr().cast(), m, _mm512_cvtepi64_epi32(v)) };
}
