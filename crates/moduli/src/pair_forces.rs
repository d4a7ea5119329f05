//! The near pairs' Hertz forces added into the disks: the minimizations' inner loop.
//!
//! A pair's force is a short chain of correctly rounded IEEE operations (two divisions for
//! the minimum image, two square roots, two divisions for the unit vector), and a SIMD lane
//! rounds each of them exactly as scalar code does. So several pairs are computed at once, in
//! the order of operations of [`hertz_contact_at`], and their forces are then added into the
//! disks one pair at a time in the list's order, as the scalar loop does: every kernel gives
//! the same bits. The kernels are named as kappa-sim's ([`Kernel`]: portable, AVX2, AVX-512F),
//! the widest the CPU has found at run time; each can also be asked for, so that tests compare
//! them all on any machine that has them, and run the portable one on every machine.

use crate::near_pairs::NearPairs;
use crate::periodic::{PeriodicDisks, hertz_contact_at};
use kappa_sim::Kernel;

/// Adds the force of every touching pair of `near` on its first disk to `fx[i], fy[i]` and
/// subtracts it from `fx[j], fy[j]`, pair by pair in order, for `disks`. A kernel this CPU
/// lacks falls back to the portable one.
///
/// # Panics
/// If the arrays' lengths differ from the number of disks `near` was listed for (a
/// programming error: the callers size them from the same disks).
pub(crate) fn add_pair_forces(kernel: Kernel, disks: &PeriodicDisks, near: &NearPairs, fx: &mut [f64], fy: &mut [f64]) {
    let listed = near.columns().4;
    assert!(
        disks.x.len() == listed && disks.y.len() == listed && fx.len() == listed && fy.len() == listed,
        "pair forces of {listed} disks given arrays of {}, {}, {}, {}",
        disks.x.len(),
        disks.y.len(),
        fx.len(),
        fy.len()
    );
    let (cell, kn, x, y) = (&disks.cell, disks.kn, disks.x.as_slice(), disks.y.as_slice());
    let lanes_done = match kernel {
        #[cfg(target_arch = "x86_64")]
        Kernel::Avx512 if kernel.is_supported() => {
            // SAFETY: the CPU has AVX-512F (checked just above), and every index of `near` is
            // below `listed`, the length of all four arrays (asserted above).
            unsafe { x86::add_pair_forces_avx512(cell, kn, x, y, near, fx, fy) }
        }
        #[cfg(target_arch = "x86_64")]
        Kernel::Avx2 if kernel.is_supported() => {
            // SAFETY: as above, with AVX2.
            unsafe { x86::add_pair_forces_avx2(cell, kn, x, y, near, fx, fy) }
        }
        _ => 0,
    };
    add_pair_forces_scalar(disks, near, lanes_done, fx, fy);
}

/// The portable kernel, one pair at a time, from pair `from` on (the lanes' remainder, or all of them).
fn add_pair_forces_scalar(disks: &PeriodicDisks, near: &NearPairs, from: usize, fx: &mut [f64], fy: &mut [f64]) {
    let (cell, kn, x, y) = (&disks.cell, disks.kn, &disks.x, &disks.y);
    let (pi, pj, radsum, reff, _) = near.columns();
    for k in from..pi.len() {
        let (i, j) = (pi[k] as usize, pj[k] as usize);
        let Some(c) = hertz_contact_at(cell, kn, x[i] - x[j], y[i] - y[j], radsum[k], reff[k]) else {
            continue;
        };
        let (nx, ny) = (c.dx / c.r, c.dy / c.r);
        fx[i] += c.force * nx;
        fy[i] += c.force * ny;
        fx[j] -= c.force * nx;
        fy[j] -= c.force * ny;
    }
}

/// Adds the block's pair forces `(px[l], py[l])` of the pairs `pi[l], pj[l]`, in order. A
/// pair that does not touch comes as `+0.0`: adding or subtracting it leaves every sum as it
/// was, bit for bit, since a sum that starts at `+0.0` is never `-0.0` (in round-to-nearest
/// an exact zero sum is `+0.0` unless both terms are `-0.0`), and that is what skipping it
/// does.
///
/// # Safety
/// Every index of `pi` and `pj` must be below the length of `fx` and of `fy`.
#[cfg(target_arch = "x86_64")]
#[inline(always)]
unsafe fn scatter_block(pi: &[u32], pj: &[u32], px: &[f64; BLOCK], py: &[f64; BLOCK], fx: &mut [f64], fy: &mut [f64]) {
    for (l, (&i, &j)) in pi.iter().zip(pj).enumerate().take(BLOCK) {
        let (i, j) = (i as usize, j as usize);
        debug_assert!(i < fx.len() && j < fx.len() && i < fy.len() && j < fy.len());
        // SAFETY: the caller's contract.
        unsafe {
            *fx.get_unchecked_mut(i) += px[l];
            *fy.get_unchecked_mut(i) += py[l];
            *fx.get_unchecked_mut(j) -= px[l];
            *fy.get_unchecked_mut(j) -= py[l];
        }
    }
}

/// Pairs computed in lanes before they are added into the disks: a block's lanes are
/// independent of each other, so the CPU overlaps their divisions and square roots.
#[cfg(target_arch = "x86_64")]
const BLOCK: usize = 64;

#[cfg(target_arch = "x86_64")]
mod x86 {
    use super::{BLOCK, scatter_block};
    use crate::near_pairs::NearPairs;
    use crate::periodic::PeriodicBox;
    use std::arch::x86_64::*;

    /// Truncation toward zero, the sign of a zero kept, no exception flagged.
    const TRUNCATE: i32 = _MM_FROUND_TO_ZERO | _MM_FROUND_NO_EXC;

    /// The AVX-512F kernel over the first multiple of eight pairs; returns how many it did.
    ///
    /// # Safety
    /// The CPU must have AVX-512F, and every index of `near` must be below the length of
    /// `x`, `y`, `fx` and `fy`.
    #[target_feature(enable = "avx512f")]
    pub(super) unsafe fn add_pair_forces_avx512(cell: &PeriodicBox, kn: f64, x: &[f64], y: &[f64], near: &NearPairs, fx: &mut [f64], fy: &mut [f64]) -> usize {
        let (pi, pj, radsum, reff, _) = near.columns();
        let done = pi.len() / 8 * 8;
        let (lx, ly, xy) = (_mm512_set1_pd(cell.lx), _mm512_set1_pd(cell.ly), _mm512_set1_pd(cell.xy));
        let kn = _mm512_set1_pd(kn);
        let (one, half, minus_half) = (_mm512_set1_pd(1.0), _mm512_set1_pd(0.5), _mm512_set1_pd(-0.5));
        // `PeriodicBox::minimum_image`'s `s - round_half_away(s)`: truncate, then step away
        // from zero where the remainder is a half or more.
        let minus_nearest = |s: __m512d| {
            let t = _mm512_roundscale_pd::<TRUNCATE>(s);
            let d = _mm512_sub_pd(s, t);
            let t = _mm512_mask_add_pd(t, _mm512_cmp_pd_mask::<_CMP_GE_OQ>(d, half), t, one);
            let t = _mm512_mask_sub_pd(t, _mm512_cmp_pd_mask::<_CMP_LE_OQ>(d, minus_half), t, one);
            _mm512_sub_pd(s, t)
        };
        let (mut px, mut py) = ([0.0; BLOCK], [0.0; BLOCK]);
        for k in (0..done).step_by(8) {
            let b = k % BLOCK;
            // SAFETY: k + 8 <= len of the four columns; the indices are below the arrays'
            // length (the caller's contract), and i32 (the grid refuses more disks).
            let (xi, xj, yi, yj, rs, re) = unsafe {
                let ii = _mm256_loadu_si256(pi.as_ptr().add(k).cast());
                let jj = _mm256_loadu_si256(pj.as_ptr().add(k).cast());
                (
                    _mm512_i32gather_pd::<8>(ii, x.as_ptr()),
                    _mm512_i32gather_pd::<8>(jj, x.as_ptr()),
                    _mm512_i32gather_pd::<8>(ii, y.as_ptr()),
                    _mm512_i32gather_pd::<8>(jj, y.as_ptr()),
                    _mm512_loadu_pd(radsum.as_ptr().add(k)),
                    _mm512_loadu_pd(reff.as_ptr().add(k)),
                )
            };
            // The minimum image: reduced coordinates, less the nearest lattice vector, back.
            let sy = _mm512_div_pd(_mm512_sub_pd(yi, yj), ly);
            let sx = _mm512_div_pd(_mm512_sub_pd(_mm512_sub_pd(xi, xj), _mm512_mul_pd(xy, sy)), lx);
            let (sx, sy) = (minus_nearest(sx), minus_nearest(sy));
            let dx = _mm512_add_pd(_mm512_mul_pd(lx, sx), _mm512_mul_pd(xy, sy));
            let dy = _mm512_mul_pd(ly, sy);
            let rsq = _mm512_add_pd(_mm512_mul_pd(dx, dx), _mm512_mul_pd(dy, dy));
            // Touching is `!(rsq >= radsum^2)`, true for NaN as in the scalar test.
            let touching = _mm512_cmp_pd_mask::<_CMP_NGE_UQ>(rsq, _mm512_mul_pd(rs, rs));
            let r = _mm512_sqrt_pd(rsq);
            let overlap = _mm512_sub_pd(rs, r);
            let root = _mm512_sqrt_pd(_mm512_mul_pd(overlap, re));
            let force = _mm512_mul_pd(_mm512_mul_pd(kn, overlap), root);
            let fpx = _mm512_maskz_mul_pd(touching, force, _mm512_div_pd(dx, r));
            let fpy = _mm512_maskz_mul_pd(touching, force, _mm512_div_pd(dy, r));
            // SAFETY: b + 8 <= BLOCK.
            unsafe {
                _mm512_storeu_pd(px.as_mut_ptr().add(b), fpx);
                _mm512_storeu_pd(py.as_mut_ptr().add(b), fpy);
            }
            if b + 8 == BLOCK || k + 8 == done {
                let from = k + 8 - (b + 8);
                // SAFETY: the caller's contract.
                unsafe { scatter_block(&pi[from..k + 8], &pj[from..k + 8], &px, &py, fx, fy) };
            }
        }
        done
    }

    /// The AVX2 kernel over the first multiple of four pairs; returns how many it did.
    ///
    /// # Safety
    /// The CPU must have AVX2, and every index of `near` must be below the length of `x`,
    /// `y`, `fx` and `fy`.
    #[target_feature(enable = "avx2")]
    pub(super) unsafe fn add_pair_forces_avx2(cell: &PeriodicBox, kn: f64, x: &[f64], y: &[f64], near: &NearPairs, fx: &mut [f64], fy: &mut [f64]) -> usize {
        let (pi, pj, radsum, reff, _) = near.columns();
        let done = pi.len() / 4 * 4;
        let (lx, ly, xy) = (_mm256_set1_pd(cell.lx), _mm256_set1_pd(cell.ly), _mm256_set1_pd(cell.xy));
        let kn = _mm256_set1_pd(kn);
        let (one, half, minus_half) = (_mm256_set1_pd(1.0), _mm256_set1_pd(0.5), _mm256_set1_pd(-0.5));
        // As in the AVX-512 kernel; a blend, not an added zero, keeps a truncated `-0.0`.
        let minus_nearest = |s: __m256d| {
            let t = _mm256_round_pd::<TRUNCATE>(s);
            let d = _mm256_sub_pd(s, t);
            let t = _mm256_blendv_pd(t, _mm256_add_pd(t, one), _mm256_cmp_pd::<_CMP_GE_OQ>(d, half));
            let t = _mm256_blendv_pd(t, _mm256_sub_pd(t, one), _mm256_cmp_pd::<_CMP_LE_OQ>(d, minus_half));
            _mm256_sub_pd(s, t)
        };
        let (mut px, mut py) = ([0.0; BLOCK], [0.0; BLOCK]);
        for k in (0..done).step_by(4) {
            let b = k % BLOCK;
            // SAFETY: as in the AVX-512 kernel, four at a time.
            let (xi, xj, yi, yj, rs, re) = unsafe {
                let ii = _mm_loadu_si128(pi.as_ptr().add(k).cast());
                let jj = _mm_loadu_si128(pj.as_ptr().add(k).cast());
                (
                    _mm256_i32gather_pd::<8>(x.as_ptr(), ii),
                    _mm256_i32gather_pd::<8>(x.as_ptr(), jj),
                    _mm256_i32gather_pd::<8>(y.as_ptr(), ii),
                    _mm256_i32gather_pd::<8>(y.as_ptr(), jj),
                    _mm256_loadu_pd(radsum.as_ptr().add(k)),
                    _mm256_loadu_pd(reff.as_ptr().add(k)),
                )
            };
            let sy = _mm256_div_pd(_mm256_sub_pd(yi, yj), ly);
            let sx = _mm256_div_pd(_mm256_sub_pd(_mm256_sub_pd(xi, xj), _mm256_mul_pd(xy, sy)), lx);
            let (sx, sy) = (minus_nearest(sx), minus_nearest(sy));
            let dx = _mm256_add_pd(_mm256_mul_pd(lx, sx), _mm256_mul_pd(xy, sy));
            let dy = _mm256_mul_pd(ly, sy);
            let rsq = _mm256_add_pd(_mm256_mul_pd(dx, dx), _mm256_mul_pd(dy, dy));
            let touching = _mm256_cmp_pd::<_CMP_NGE_UQ>(rsq, _mm256_mul_pd(rs, rs));
            let r = _mm256_sqrt_pd(rsq);
            let overlap = _mm256_sub_pd(rs, r);
            let root = _mm256_sqrt_pd(_mm256_mul_pd(overlap, re));
            let force = _mm256_mul_pd(_mm256_mul_pd(kn, overlap), root);
            // All-zero bits, `+0.0`, where the pair does not touch.
            let fpx = _mm256_and_pd(touching, _mm256_mul_pd(force, _mm256_div_pd(dx, r)));
            let fpy = _mm256_and_pd(touching, _mm256_mul_pd(force, _mm256_div_pd(dy, r)));
            // SAFETY: b + 4 <= BLOCK.
            unsafe {
                _mm256_storeu_pd(px.as_mut_ptr().add(b), fpx);
                _mm256_storeu_pd(py.as_mut_ptr().add(b), fpy);
            }
            if b + 4 == BLOCK || k + 4 == done {
                let from = k + 4 - (b + 4);
                // SAFETY: the caller's contract.
                unsafe { scatter_block(&pi[from..k + 4], &pj[from..k + 4], &px, &py, fx, fy) };
            }
        }
        done
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::periodic::PeriodicBox;
    use rand_chacha::ChaCha8Rng;
    use rand_core::{RngCore, SeedableRng};

    /// Every kernel, available here or not.
    const KERNELS: [Kernel; 3] = [Kernel::Portable, Kernel::Avx2, Kernel::Avx512];

    /// The forces of `pairs` with `kernel`, as bits.
    fn forces(kernel: Kernel, cell: &PeriodicBox, x: &[f64], y: &[f64], radius: &[f64], pairs: &[[usize; 2]]) -> Vec<u64> {
        let near = NearPairs::of_pairs(pairs, radius);
        let disks = PeriodicDisks {
            cell: *cell,
            x: x.to_vec(),
            y: y.to_vec(),
            radius: radius.to_vec(),
            kn: 2e4,
        };
        let (mut fx, mut fy) = (vec![0.0; x.len()], vec![0.0; x.len()]);
        add_pair_forces(kernel, &disks, &near, &mut fx, &mut fy);
        fx.iter().chain(&fy).map(|f| f.to_bits()).collect()
    }

    /// Every kernel the CPU has gives the portable kernel's forces, bit for bit, for pairs of
    /// any separation: up to three boxes apart in a sheared box, with reduced coordinates at
    /// exact halves and their neighbours (the rounding's ties), exact zeros, pairs that touch
    /// and pairs that do not, in runs of every length modulo the lanes (the scalar remainder).
    #[test]
    fn every_kernel_gives_the_scalar_forces_for_any_separation() {
        let mut rng = ChaCha8Rng::seed_from_u64(17);
        let mut u = || (rng.next_u64() >> 11) as f64 / (1u64 << 53) as f64;
        // Powers of two, so that the half-box separations are exact halves when reduced.
        let cell = PeriodicBox { lx: 8.0, ly: 4.0, xy: 0.0 };
        let sheared = PeriodicBox { lx: 8.0, ly: 4.0, xy: 1.25 };
        let n = 203;
        let (mut x, mut y, mut radius) = (Vec::new(), Vec::new(), Vec::new());
        for k in 0..n {
            match k % 4 {
                // Half-box multiples and their neighbouring doubles.
                0 => {
                    let half = f64::from((k / 4) as u32 % 7) * 0.5 - 1.5;
                    let nudge = [0.0, 1e-15, -1e-15][k % 3];
                    x.push(half * cell.lx + nudge);
                    y.push(half * cell.ly - nudge);
                }
                // The same position as the disk before: exact zero separations.
                1 => {
                    x.push(x[k - 1]);
                    y.push(y[k - 1] + 0.3);
                }
                _ => {
                    x.push(6.0 * cell.lx * (u() - 0.5));
                    y.push(6.0 * cell.ly * (u() - 0.5));
                }
            }
            // Radii from touching nothing to touching every image.
            radius.push([0.05, 0.7, 3.0][k % 3]);
        }
        let mut pairs = Vec::new();
        for i in 0..n {
            for j in (i + 1..n).step_by(3) {
                pairs.push([i, j]);
            }
        }
        for box_ in [cell, sheared] {
            for count in [pairs.len(), pairs.len() - 1, pairs.len() - 3, 7, 13] {
                let pairs = &pairs[..count];
                let scalar = forces(Kernel::Portable, &box_, &x, &y, &radius, pairs);
                assert!(scalar.iter().any(|&f| f != 0), "some pairs touch");
                for kernel in KERNELS.into_iter().filter(|k| k.is_supported()) {
                    let lanes = forces(kernel, &box_, &x, &y, &radius, pairs);
                    let differ = lanes.iter().zip(&scalar).filter(|(a, b)| a != b).count();
                    assert_eq!(differ, 0, "{kernel:?}, {box_:?}, {count} pairs: {differ} force components differ");
                }
            }
        }
    }

    /// A kernel the CPU lacks falls back to the portable one, so it can be asked for anywhere.
    #[test]
    fn every_kernel_runs_on_any_cpu() {
        let cell = PeriodicBox { lx: 10.0, ly: 10.0, xy: 0.0 };
        let (x, y, radius) = (vec![1.0, 1.9, 9.8], vec![5.0, 5.0, 5.0], vec![0.5; 3]);
        let scalar = forces(Kernel::Portable, &cell, &x, &y, &radius, &[[0, 1], [0, 2], [1, 2]]);
        for kernel in KERNELS {
            assert_eq!(forces(kernel, &cell, &x, &y, &radius, &[[0, 1], [0, 2], [1, 2]]), scalar, "{kernel:?}");
        }
        assert!(Kernel::detect().is_supported() && Kernel::Portable.is_supported());
    }
}
