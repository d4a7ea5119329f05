//! Disk–disk pair kernels over the half list: a portable one and explicit AVX2 and AVX-512
//! ones, chosen at run time by CPU feature detection, all with the same bits.
//!
//! Every kernel does, per pair and lane, the IEEE operations of [`hertz_disk_disk_meff`] in the
//! same order: vector division and square root are correctly rounded like their scalar forms,
//! and no multiply–add of the contact law is ever fused (the intrinsics are separate `mul` and
//! `add`, which LLVM never contracts). The one use of fused multiply–adds is the AVX-512
//! kernel's division by a radius sum known at the list's build, which they compute correctly
//! rounded, the division's bits (the module's `exact_quotients`). A lane that does not touch
//! gets `+0`, as the scalar code's `if`.
//!
//! [`hertz_disk_disk_meff`]: crate::contact::hertz_disk_disk_meff

use crate::contact::{Coefficients, hertz_disk_disk_energy, hertz_disk_disk_meff};
use crate::state::PosVel;
use serde::{Deserialize, Serialize};

/// Pairs are padded to a multiple of this (the widest kernel's lanes).
pub(crate) const PAIR_PAD: usize = 8;

/// Which pair kernel runs (the results are bitwise the same for all).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum Kernel {
    /// Plain Rust, any CPU.
    Portable,
    /// 4 pairs per instruction (x86-64 with AVX2).
    Avx2,
    /// 8 pairs per instruction (x86-64 with AVX-512F).
    Avx512,
}

impl Kernel {
    /// The widest kernel this CPU runs.
    pub fn detect() -> Self {
        #[cfg(target_arch = "x86_64")]
        {
            if std::arch::is_x86_feature_detected!("avx512f") {
                return Kernel::Avx512;
            }
            if std::arch::is_x86_feature_detected!("avx2") {
                return Kernel::Avx2;
            }
        }
        Kernel::Portable
    }

    /// Whether this CPU runs the kernel.
    pub fn is_supported(self) -> bool {
        match self {
            Kernel::Portable => true,
            #[cfg(target_arch = "x86_64")]
            Kernel::Avx2 => std::arch::is_x86_feature_detected!("avx2"),
            #[cfg(target_arch = "x86_64")]
            Kernel::Avx512 => std::arch::is_x86_feature_detected!("avx512f"),
            #[cfg(not(target_arch = "x86_64"))]
            _ => false,
        }
    }

    /// Lower-case name (`portable`, `avx2`, `avx512`).
    pub fn name(self) -> &'static str {
        match self {
            Kernel::Portable => "portable",
            Kernel::Avx2 => "avx2",
            Kernel::Avx512 => "avx512",
        }
    }
}

/// The slot of pair `k`'s force as its `a` (`s = 0`) or its `b` (`s = 1`, the force with its
/// sign bits flipped) feels it. Pairs come in groups of 8 with 16 slots each: the forces of
/// the group's pairs 0, 2, 4, 6, then 1, 3, 5, 7, then the same two runs flipped — the order
/// in which the AVX-512 kernel's unpack leaves them, so it stores them without a permute.
#[inline]
pub(crate) fn slot(k: usize, s: usize) -> usize {
    let t = k & 7;
    2 * (k & !7) + 8 * s + 4 * (t & 1) + (t >> 1)
}

/// The pair `k` and side `s` of slot `e` (the inverse of [`slot`]).
#[inline]
pub(crate) fn pair_of_slot(e: usize) -> (usize, usize) {
    let pos = e & 15;
    (8 * (e >> 4) + ((pos & 3) << 1 | (pos >> 2) & 1), pos >> 3)
}

/// The radii of a packing with at most four distinct ones, by class, and the reciprocals of
/// their sums.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct ClassTable {
    /// The radius of each class \[length\] (the same bits as the state's radii).
    pub radius: [f64; 4],
    /// Per pair of classes `a | b << 2`: `1 / (r_a + r_b)` correctly rounded when the sum's
    /// quotients are exact without a division ([`exact_quotients`]), else 0 (the AVX-512
    /// kernel divides for a group with such a pair) \[1/length\].
    pub recip: [f64; 16],
}

impl ClassTable {
    /// The table of `radius` ([`radius_table`], [`class_reciprocals`]); `None` for more than
    /// four distinct radii.
    pub fn of_radii(radius: &[f64]) -> Option<Self> {
        let radius = radius_table(radius)?;
        Some(ClassTable {
            radius,
            recip: class_reciprocals(&radius),
        })
    }
}

/// Each pair's two radius classes and the classes' table: the kernels look the radii up in a
/// register instead of loading them disk by disk.
#[derive(Debug, Clone, Copy)]
pub(crate) struct RadiusClasses<'a> {
    /// Per pair `k`: the class of its `a` in bits 0–1, of its `b` in bits 2–3.
    pub pair: &'a [u8],
    pub table: ClassTable,
}

/// [`ClassTable::recip`] of the classes' radii; all 0 unless every radius is in `[2^-200,
/// 2^200]`. In that range every quotient the kernel takes for a touching pair is normal, as
/// [`exact_quotients`] requires: its dividend `((r_a + r_b - r) r_a) r_b` is 0 or at least the
/// last place of `r_a + r_b` times `r_a r_b`.
pub(crate) fn class_reciprocals(radius: &[f64; 4]) -> [f64; 16] {
    let sane = radius.iter().all(|r| (2f64.powi(-200)..=2f64.powi(200)).contains(r));
    std::array::from_fn(|c| {
        if sane {
            exact_quotients(radius[c & 3] + radius[c >> 2]).unwrap_or(0.0)
        } else {
            0.0
        }
    })
}

/// `RN(1/s)` when, for every `a` with `a` and `a / s` normal, `q0 + (a - q0 s) y` with `q0 =
/// RN(a y)`, `y = RN(1/s)`, the remainder and the sum each one fused multiply–add, is `RN(a /
/// s)`, the correctly rounded quotient; `None` when that is not proven.
///
/// The proof (round to nearest; `delta = s y - 1`, exact, `|delta| <= 2^-53`; `Q = a / s` in
/// `[2^e, 2^(e+1))`, `u = ulp(Q) = 2^(e-52)`; `d = 2^53 |delta|`; `m` the significand of `s`
/// in `[1, 2)`):
/// - `a y = Q (1 + delta)`, so `|Q - q0| < u max(2d, d + 1/2)`, below `u` when `d < 1/2`:
///   `q0` is faithful, and the remainder `a - q0 s` is then exact.
/// - Before its rounding the fused `q0 + (a - q0 s) y` is `v = Q + delta (Q - q0)`.
/// - A rounding boundary (a midpoint between doubles) is never nearer `Q` than `u / (2^53
///   m)`: `a - mid s` is a non-zero multiple of `2^(e-53)` times the last place of `s` (a
///   midpoint has 54 significant bits, so `a = mid s` would need more than 53). A
///   representable `Q` is at least `u / 4` from every boundary.
/// - So `RN(v) = RN(Q)` when `d max(2d, d + 1/2) m < 1`, checked here with a margin.
pub(crate) fn exact_quotients(s: f64) -> Option<f64> {
    if !s.is_normal() || s < 0.0 {
        return None;
    }
    let y = 1.0 / s;
    let d = s.mul_add(y, -1.0).abs() * 2f64.powi(53);
    // The significand, exactly: the exponent field replaced by that of 1.
    let m = f64::from_bits(s.to_bits() & ((1 << 52) - 1) | 1023 << 52);
    (d < 0.5 && d * (2.0 * d).max(d + 0.5) * m < 0.999).then_some(y)
}

/// The distinct radii (by their bits) when there are at most four, in order of first
/// appearance, the rest of the table repeating the first; `None` for more.
pub(crate) fn radius_table(radius: &[f64]) -> Option<[f64; 4]> {
    let first = *radius.first()?;
    let mut t = [first; 4];
    let mut k = 1;
    // Whether `t` holds `r` (against all four: the entries not yet set repeat the first).
    let known = |t: &[f64; 4], r: f64| t.iter().fold(false, |hit, v| hit | (v.to_bits() == r.to_bits()));
    // A chunk is first tested as a whole, with no branch (the radii of a packing alternate
    // at random), and searched radius by radius only when it holds a new one.
    for chunk in radius.chunks(64) {
        if chunk.iter().fold(true, |all, &r| all & known(&t, r)) {
            continue;
        }
        for &r in chunk {
            if !known(&t, r) {
                *t.get_mut(k)? = r;
                k += 1;
            }
        }
    }
    Some(t)
}

/// The class of radius `r` in `table` ([`radius_table`] of radii that include `r`).
#[inline]
pub(crate) fn radius_class(table: &[f64; 4], r: f64) -> u8 {
    let hit = |c: usize| u8::from(table[c].to_bits() == r.to_bits());
    // (The first match: the table's unused entries repeat its first. No branch: the radii of
    // a packing alternate at random.)
    let c = (1 - hit(0)) * (hit(1) + 2 * hit(2) + 3 * hit(3));
    debug_assert_eq!(table[c as usize].to_bits(), r.to_bits());
    c
}

/// `a / s` as the AVX-512 kernel computes it from `y` = [`exact_quotients`]`(s)`: `q0 = a y`,
/// then `q0 + (a - q0 s) y`, each fused product rounded once.
#[cfg(test)]
fn quotient(a: f64, s: f64, y: f64) -> f64 {
    let q0 = a * y;
    (-q0).mul_add(s, a).mul_add(y, q0)
}

/// Effective masses of the pairs.
#[derive(Debug, Clone, Copy)]
pub(crate) enum PairMass<'a> {
    /// Every disk has the same mass: one `m_eff` for all pairs.
    Uniform(f64),
    /// `m_eff` of each pair.
    PerPair(&'a [f64]),
}

/// What the pair kernels read. `rec` points to N + 1 records, the last (index N) far from
/// everything, which padding pairs use; `radius` has N, and a pair's `b` past it reads the
/// last (the far record never touches, whatever its radius). The records are a raw pointer
/// because a force pass that advances the disks block by block writes records while it still
/// reads others: the pass guarantees that no record is read while it is written (see
/// `Simulation::evaluate_contacts`).
#[derive(Debug, Clone, Copy)]
pub(crate) struct PairInputs<'a> {
    pub rec: *const PosVel,
    pub radius: &'a [f64],
    pub pa: &'a [u32],
    pub pb: &'a [u32],
    pub mass: PairMass<'a>,
    pub c: Coefficients,
    /// The radii by class, when the list has them (the portable kernel reads `radius`).
    pub classes: Option<RadiusClasses<'a>>,
}

// SAFETY: the records behind `rec` are only read, and only where no thread writes them at the
// same time (the force pass's contract above); everything else is shared references.
unsafe impl Sync for PairInputs<'_> {}

/// Forces (and energies) of pairs `base..base + out.len() / 2`; returns whether a touching
/// pair has coincident centres. Pair `base + t` writes its force `f` (on its `a`) to
/// `out[slot(t, 0)]` and `-f` (sign bits flipped, exactly the force on its `b`) to
/// `out[slot(t, 1)]` ([`slot`]), so that the sums only add. `base` and `out.len() / 2` are
/// multiples of [`PAIR_PAD`].
#[inline]
pub(crate) fn pair_forces<const DAMPED: bool, const ENERGY: bool>(
    kernel: Kernel,
    p: &PairInputs<'_>,
    base: usize,
    out: &mut [[f64; 2]],
    en: &mut [f64],
) -> bool {
    debug_assert!(out.len().is_multiple_of(2 * PAIR_PAD) && (!ENERGY || 2 * en.len() == out.len()));
    debug_assert!(base + out.len() / 2 <= p.pa.len() && p.pa.len() == p.pb.len());
    debug_assert!(base.is_multiple_of(PAIR_PAD));
    match kernel {
        #[cfg(target_arch = "x86_64")]
        // SAFETY: a Kernel other than Portable is only selected where the CPU supports it
        // (`Simulation::set_kernel` checks), and the indices are in bounds (checked at build).
        Kernel::Avx512 => unsafe { x86::pairs_avx512::<DAMPED, ENERGY>(p, base, out, en) },
        #[cfg(target_arch = "x86_64")]
        // SAFETY: as above.
        Kernel::Avx2 => unsafe { x86::pairs_avx2::<DAMPED, ENERGY>(p, base, out, en) },
        _ => pairs_portable::<DAMPED, ENERGY>(p, base, out, en),
    }
}

/// The reference kernel: one pair at a time, the scalar contact law.
fn pairs_portable<const DAMPED: bool, const ENERGY: bool>(p: &PairInputs<'_>, base: usize, out: &mut [[f64; 2]], en: &mut [f64]) -> bool {
    let mut bad = false;
    for t in 0..out.len() / 2 {
        let k = base + t;
        let (a, b) = (p.pa[k] as usize, p.pb[k] as usize);
        debug_assert!(a < p.radius.len() && b <= p.radius.len());
        // SAFETY: indices are at most N (the list's build), and `rec` holds N + 1 records.
        let (ra, rb) = unsafe { ((*p.rec.add(a)).0, (*p.rec.add(b)).0) };
        let (ri, rj) = (p.radius[a], p.radius[b.min(p.radius.len() - 1)]);
        let del = [ra[0] - rb[0], ra[1] - rb[1]];
        let rsq = del[0] * del[0] + del[1] * del[1];
        let radsum = ri + rj;
        let touching = rsq < radsum * radsum;
        let meff = match p.mass {
            PairMass::Uniform(m) => m,
            PairMass::PerPair(m) => m[k],
        };
        let ccel = hertz_disk_disk_meff::<DAMPED>(del, rsq, [ra[2] - rb[2], ra[3] - rb[3]], ri, rj, meff, &p.c);
        let f = if touching { [del[0] * ccel, del[1] * ccel] } else { [0.0, 0.0] };
        out[slot(t, 0)] = f;
        out[slot(t, 1)] = [-f[0], -f[1]];
        if ENERGY {
            en[t] = if touching {
                hertz_disk_disk_energy(radsum - rsq.sqrt(), ri, rj, p.c.kn)
            } else {
                0.0
            };
        }
        bad |= touching & (rsq == 0.0);
    }
    bad
}

#[cfg(target_arch = "x86_64")]
pub(crate) use x86::transpose8;

#[cfg(target_arch = "x86_64")]
mod x86 {
    use super::{PairInputs, PairMass};
    use std::arch::x86_64::*;

    /// Four pairs per step. `m_eff gamma_n` is `(meff * gamma_n)` as the scalar code's first
    /// product, `0.4 K_n` likewise for the energy.
    #[target_feature(enable = "avx2")]
    pub(super) unsafe fn pairs_avx2<const DAMPED: bool, const ENERGY: bool>(p: &PairInputs<'_>, base: usize, out: &mut [[f64; 2]], en: &mut [f64]) -> bool {
        let c = p.c;
        let rec = p.rec as *const f64;
        let rad = p.radius.as_ptr();
        let one = _mm256_set1_pd(1.0);
        let zero = _mm256_setzero_pd();
        let kn = _mm256_set1_pd(c.kn);
        let gamma = _mm256_set1_pd(c.gamma_n);
        let kn04 = _mm256_set1_pd(0.4 * c.kn);
        let sign = _mm256_set1_pd(-0.0);
        let last = _mm_set1_epi32(p.radius.len() as i32 - 1);
        let classes = p.classes.map(|c| {
            let t = c.table.radius;
            (c.pair.as_ptr(), _mm256_castpd_si256(_mm256_setr_pd(t[0], t[1], t[2], t[3])))
        });
        let mut bad = zero;
        let mut g = 0;
        while 2 * g < out.len() {
            let k = base + g;
            // SAFETY (whole body): k + 3 < pa.len() (out.len() is a multiple of 4, checked by
            // the caller), every index is < rec.len() == radius.len() (the list's build).
            unsafe {
                let a = [
                    *p.pa.get_unchecked(k),
                    *p.pa.get_unchecked(k + 1),
                    *p.pa.get_unchecked(k + 2),
                    *p.pa.get_unchecked(k + 3),
                ];
                let b = [
                    *p.pb.get_unchecked(k),
                    *p.pb.get_unchecked(k + 1),
                    *p.pb.get_unchecked(k + 2),
                    *p.pb.get_unchecked(k + 3),
                ];
                // Each pair's record difference `a - b` = [dx, dy, dvx, dvy] (the scalar code's
                // subtractions), then one transpose.
                let ld = |t: usize| _mm256_sub_pd(_mm256_load_pd(rec.add(4 * a[t] as usize)), _mm256_load_pd(rec.add(4 * b[t] as usize)));
                let (d0, d1, w0, w1) = transpose4(ld(0), ld(1), ld(2), ld(3));
                let (ri, rj) = match classes {
                    // Lane l's 32-bit halves 2c, 2c + 1 of the table (`permutevar8x32` reads
                    // the low 3 bits: a's class is the byte's low bits, times 2).
                    Some((cls, table)) => {
                        let c = _mm256_cvtepu8_epi64(_mm_cvtsi32_si128((cls.add(k) as *const i32).read_unaligned()));
                        let look = |lo: __m256i| {
                            let idx = _mm256_or_si256(lo, _mm256_slli_epi64::<32>(_mm256_add_epi64(lo, _mm256_set1_epi64x(1))));
                            _mm256_castsi256_pd(_mm256_permutevar8x32_epi32(table, idx))
                        };
                        (look(_mm256_slli_epi64::<1>(c)), look(_mm256_slli_epi64::<1>(_mm256_srli_epi64::<2>(c))))
                    }
                    None => {
                        let ia = _mm_loadu_si128(p.pa.as_ptr().add(k) as *const __m128i);
                        let ib = _mm_min_epu32(_mm_loadu_si128(p.pb.as_ptr().add(k) as *const __m128i), last);
                        (_mm256_i32gather_pd::<8>(rad, ia), _mm256_i32gather_pd::<8>(rad, ib))
                    }
                };
                let rsq = _mm256_add_pd(_mm256_mul_pd(d0, d0), _mm256_mul_pd(d1, d1));
                let radsum = _mm256_add_pd(ri, rj);
                let touch = _mm256_cmp_pd::<_CMP_LT_OQ>(rsq, _mm256_mul_pd(radsum, radsum));
                let o = (out.as_mut_ptr().add(2 * (g & !7)) as *mut f64).add(4 * ((g >> 2) & 1));
                // No pair of these touches (the list puts the pairs apart at its build
                // together): the forces are +0 without the divisions and square roots.
                let (fx, fy, e) = if _mm256_movemask_pd(touch) == 0 {
                    (zero, zero, zero)
                } else {
                    let r = _mm256_sqrt_pd(rsq);
                    let rinv = _mm256_div_pd(one, r);
                    let damp = if DAMPED {
                        let rsqinv = _mm256_div_pd(one, rsq);
                        let vnnr = _mm256_add_pd(_mm256_mul_pd(w0, d0), _mm256_mul_pd(w1, d1));
                        let mg = match p.mass {
                            PairMass::Uniform(m) => _mm256_set1_pd(m * c.gamma_n),
                            PairMass::PerPair(m) => _mm256_mul_pd(_mm256_loadu_pd(m.as_ptr().add(k)), gamma),
                        };
                        _mm256_mul_pd(_mm256_mul_pd(mg, vnnr), rsqinv)
                    } else {
                        zero
                    };
                    let overlap = _mm256_sub_pd(radsum, r);
                    let mut ccel = _mm256_sub_pd(_mm256_mul_pd(_mm256_mul_pd(kn, overlap), rinv), damp);
                    let poly = _mm256_sqrt_pd(_mm256_div_pd(_mm256_mul_pd(_mm256_mul_pd(overlap, ri), rj), radsum));
                    ccel = _mm256_mul_pd(ccel, poly);
                    if c.limit_damping {
                        ccel = _mm256_blendv_pd(ccel, zero, _mm256_cmp_pd::<_CMP_LT_OQ>(ccel, zero));
                    }
                    let fx = _mm256_and_pd(touch, _mm256_mul_pd(d0, ccel));
                    let fy = _mm256_and_pd(touch, _mm256_mul_pd(d1, ccel));
                    let e = if ENERGY {
                        _mm256_and_pd(touch, _mm256_mul_pd(_mm256_mul_pd(_mm256_mul_pd(kn04, overlap), overlap), poly))
                    } else {
                        zero
                    };
                    (fx, fy, e)
                };
                // Pairs h, h + 2 and h + 1, h + 3 of this half h = 4 (g / 4 % 2) of a group of
                // 8, in their places of the group's slots (`slot`): [0, 2, 4, 6], [1, 3, 5, 7],
                // then the same flipped.
                let lo = _mm256_unpacklo_pd(fx, fy); // fx0 fy0 | fx2 fy2
                let hi = _mm256_unpackhi_pd(fx, fy); // fx1 fy1 | fx3 fy3
                let (nlo, nhi) = (_mm256_xor_pd(lo, sign), _mm256_xor_pd(hi, sign));
                _mm256_storeu_pd(o, lo);
                _mm256_storeu_pd(o.add(8), hi);
                _mm256_storeu_pd(o.add(16), nlo);
                _mm256_storeu_pd(o.add(24), nhi);
                if ENERGY {
                    _mm256_storeu_pd(en.as_mut_ptr().add(g), e);
                }
                bad = _mm256_or_pd(bad, _mm256_and_pd(touch, _mm256_cmp_pd::<_CMP_EQ_OQ>(rsq, zero)));
            }
            g += 4;
        }
        _mm256_movemask_pd(bad) != 0
    }

    /// Four rows `[x, y, vx, vy]` (record differences) to the four columns.
    #[inline]
    #[target_feature(enable = "avx2")]
    fn transpose4(r0: __m256d, r1: __m256d, r2: __m256d, r3: __m256d) -> (__m256d, __m256d, __m256d, __m256d) {
        let t0 = _mm256_unpacklo_pd(r0, r1);
        let t1 = _mm256_unpackhi_pd(r0, r1);
        let t2 = _mm256_unpacklo_pd(r2, r3);
        let t3 = _mm256_unpackhi_pd(r2, r3);
        (
            _mm256_permute2f128_pd::<0x20>(t0, t2),
            _mm256_permute2f128_pd::<0x20>(t1, t3),
            _mm256_permute2f128_pd::<0x31>(t0, t2),
            _mm256_permute2f128_pd::<0x31>(t1, t3),
        )
    }

    /// Eight pairs per step: the AVX2 kernel's operations on 512-bit vectors.
    #[target_feature(enable = "avx512f")]
    pub(super) unsafe fn pairs_avx512<const DAMPED: bool, const ENERGY: bool>(p: &PairInputs<'_>, base: usize, out: &mut [[f64; 2]], en: &mut [f64]) -> bool {
        let c = p.c;
        let rec = p.rec as *const f64;
        let rad = p.radius.as_ptr();
        let one = _mm512_set1_pd(1.0);
        let zero = _mm512_setzero_pd();
        let kn = _mm512_set1_pd(c.kn);
        let gamma = _mm512_set1_pd(c.gamma_n);
        let kn04 = _mm512_set1_pd(0.4 * c.kn);
        let sign = _mm512_set1_epi64(i64::MIN);
        let last = p.radius.len() - 1;
        // The classes' radii, and their sums' reciprocals in two registers (lo, hi).
        let classes = p.classes.map(|c| {
            let (t, y) = (c.table.radius, c.table.recip);
            let table = _mm512_setr_pd(t[0], t[1], t[2], t[3], t[0], t[1], t[2], t[3]);
            let lo = _mm512_setr_pd(y[0], y[1], y[2], y[3], y[4], y[5], y[6], y[7]);
            let hi = _mm512_setr_pd(y[8], y[9], y[10], y[11], y[12], y[13], y[14], y[15]);
            (c.pair.as_ptr(), table, lo, hi)
        });
        let mut bad: __mmask8 = 0;
        let mut g = 0;
        while 2 * g < out.len() {
            let k = base + g;
            // SAFETY (whole body): as in the AVX2 kernel, with 8 pairs.
            unsafe {
                // Each pair's record difference `a - b` = [dx, dy, dvx, dvy] (the scalar code's
                // subtractions), then one transpose.
                let ld = |s: &[u32], t: usize| _mm256_load_pd(rec.add(4 * *s.get_unchecked(k + t) as usize));
                let (d0, d1, w0, w1) = transpose8(std::array::from_fn(|t| _mm256_sub_pd(ld(p.pa, t), ld(p.pb, t))));
                // The radii one by one (cheaper than two gathers on some processors), the
                // padding pairs' `b` (the far record, index N) reading the last disk's.
                let radii = |s: &[u32], clamp: usize| {
                    let r = |t: usize| rad.add((*s.get_unchecked(k + t) as usize).min(clamp));
                    let q = |t: usize| _mm_loadh_pd(_mm_load_sd(r(t)), r(t + 1));
                    let lo = _mm256_insertf128_pd::<1>(_mm256_castpd128_pd256(q(0)), q(2));
                    let hi = _mm256_insertf128_pd::<1>(_mm256_castpd128_pd256(q(4)), q(6));
                    _mm512_insertf64x4::<1>(_mm512_castpd256_pd512(lo), hi)
                };
                let (ri, rj, cls) = match classes {
                    // (`permutexvar` reads the low 3 bits of each index: a's class, and b's
                    // lowest bit, which picks the same radius in the table's upper half.)
                    Some((cls, table, ..)) => {
                        let c = _mm512_cvtepu8_epi64(_mm_loadl_epi64(cls.add(k) as *const __m128i));
                        (_mm512_permutexvar_pd(c, table), _mm512_permutexvar_pd(_mm512_srli_epi64::<2>(c), table), c)
                    }
                    None => (radii(p.pa, usize::MAX), radii(p.pb, last), _mm512_setzero_si512()),
                };
                let rsq = _mm512_add_pd(_mm512_mul_pd(d0, d0), _mm512_mul_pd(d1, d1));
                let radsum = _mm512_add_pd(ri, rj);
                let touch = _mm512_cmp_pd_mask::<_CMP_LT_OQ>(rsq, _mm512_mul_pd(radsum, radsum));
                let o = out.as_mut_ptr().add(2 * g) as *mut f64;
                // No pair of the group touches (the list puts the pairs apart at its build
                // together): the forces are +0 without the divisions and square roots.
                let (fx, fy, e) = if touch == 0 {
                    (zero, zero, zero)
                } else {
                    let r = _mm512_sqrt_pd(rsq);
                    let rinv = _mm512_div_pd(one, r);
                    let damp = if DAMPED {
                        let rsqinv = _mm512_div_pd(one, rsq);
                        let vnnr = _mm512_add_pd(_mm512_mul_pd(w0, d0), _mm512_mul_pd(w1, d1));
                        let mg = match p.mass {
                            PairMass::Uniform(m) => _mm512_set1_pd(m * c.gamma_n),
                            PairMass::PerPair(m) => _mm512_mul_pd(_mm512_loadu_pd(m.as_ptr().add(k)), gamma),
                        };
                        _mm512_mul_pd(_mm512_mul_pd(mg, vnnr), rsqinv)
                    } else {
                        zero
                    };
                    let overlap = _mm512_sub_pd(radsum, r);
                    let mut ccel = _mm512_sub_pd(_mm512_mul_pd(_mm512_mul_pd(kn, overlap), rinv), damp);
                    let num = _mm512_mul_pd(_mm512_mul_pd(overlap, ri), rj);
                    // `num / radsum` without a division where the pair's classes allow it
                    // (`exact_quotients`; their reciprocal is 0 where they do not).
                    let y = match classes {
                        Some((_, _, lo, hi)) => _mm512_permutex2var_pd(lo, cls, hi),
                        None => zero,
                    };
                    let quot = if touch & _mm512_cmp_pd_mask::<_CMP_EQ_OQ>(y, zero) == 0 {
                        let q0 = _mm512_mul_pd(num, y);
                        _mm512_fmadd_pd(_mm512_fnmadd_pd(q0, radsum, num), y, q0)
                    } else {
                        _mm512_div_pd(num, radsum)
                    };
                    let poly = _mm512_sqrt_pd(quot);
                    ccel = _mm512_mul_pd(ccel, poly);
                    if c.limit_damping {
                        ccel = _mm512_mask_mov_pd(ccel, _mm512_cmp_pd_mask::<_CMP_LT_OQ>(ccel, zero), zero);
                    }
                    let fx = _mm512_maskz_mov_pd(touch, _mm512_mul_pd(d0, ccel));
                    let fy = _mm512_maskz_mov_pd(touch, _mm512_mul_pd(d1, ccel));
                    let e = if ENERGY {
                        _mm512_maskz_mov_pd(touch, _mm512_mul_pd(_mm512_mul_pd(_mm512_mul_pd(kn04, overlap), overlap), poly))
                    } else {
                        zero
                    };
                    (fx, fy, e)
                };
                // The group's slots (`slot`): pairs [0, 2, 4, 6], [1, 3, 5, 7], then flipped.
                let lo = _mm512_unpacklo_pd(fx, fy); // fx0 fy0 fx2 fy2 | fx4 fy4 fx6 fy6
                let hi = _mm512_unpackhi_pd(fx, fy); // fx1 fy1 fx3 fy3 | fx5 fy5 fx7 fy7
                // (`vxorpd` on 512 bits is AVX-512DQ; the integer xor is AVX-512F.)
                let neg = |v: __m512d| _mm512_castsi512_pd(_mm512_xor_si512(_mm512_castpd_si512(v), sign));
                _mm512_storeu_pd(o, lo);
                _mm512_storeu_pd(o.add(8), hi);
                _mm512_storeu_pd(o.add(16), neg(lo));
                _mm512_storeu_pd(o.add(24), neg(hi));
                if ENERGY {
                    _mm512_storeu_pd(en.as_mut_ptr().add(g), e);
                }
                bad |= touch & _mm512_cmp_pd_mask::<_CMP_EQ_OQ>(rsq, zero);
            }
            g += 8;
        }
        bad != 0
    }

    /// Eight rows `[x, y, vx, vy]` (record differences, or records) to four columns.
    #[inline]
    #[target_feature(enable = "avx512f")]
    pub(crate) fn transpose8(rows: [__m256d; 8]) -> (__m512d, __m512d, __m512d, __m512d) {
        // Pair rows t and t + 4 in one register: [x_t y_t vx_t vy_t | x_t+4 ...].
        let q = |t: usize| _mm512_insertf64x4::<1>(_mm512_castpd256_pd512(rows[t]), rows[t + 4]);
        let (q0, q1, q2, q3) = (q(0), q(1), q(2), q(3));
        let t0 = _mm512_unpacklo_pd(q0, q1); // x0 x1 vx0 vx1 | x4 x5 vx4 vx5
        let t1 = _mm512_unpackhi_pd(q0, q1); // y0 y1 vy0 vy1 | y4 y5 vy4 vy5
        let t2 = _mm512_unpacklo_pd(q2, q3); // x2 x3 vx2 vx3 | x6 x7 vx6 vx7
        let t3 = _mm512_unpackhi_pd(q2, q3);
        // Gather the 128-bit lanes: x = t0.l0 t2.l0 t0.l2 t2.l2, vx = t0.l1 t2.l1 t0.l3 t2.l3.
        let ix = _mm512_setr_epi64(0, 1, 8, 9, 4, 5, 12, 13);
        let iv = _mm512_setr_epi64(2, 3, 10, 11, 6, 7, 14, 15);
        (
            _mm512_permutex2var_pd(t0, ix, t2),
            _mm512_permutex2var_pd(t1, ix, t3),
            _mm512_permutex2var_pd(t0, iv, t2),
            _mm512_permutex2var_pd(t1, iv, t3),
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::params::SimParams;
    use crate::state::FAR;

    /// Slots number the pairs' two sides one to one, group by group, and invert.
    #[test]
    fn slots_are_a_bijection_within_each_group() {
        for g in 0..4 {
            let mut seen = [false; 16];
            for t in 0..8 {
                for s in 0..2 {
                    let e = slot(8 * g + t, s);
                    assert_eq!(e / 16, g, "pair {} side {s}", 8 * g + t);
                    assert!(!std::mem::replace(&mut seen[e % 16], true));
                    assert_eq!(pair_of_slot(e), (8 * g + t, s));
                }
            }
        }
        // The AVX-512 unpack order: even pairs, odd pairs, then the flipped ones.
        let order: Vec<usize> = (0..16).map(|e| pair_of_slot(e).0).collect();
        assert_eq!(order, [0, 2, 4, 6, 1, 3, 5, 7, 0, 2, 4, 6, 1, 3, 5, 7]);
    }

    /// The quotient without a division is the division's, bit for bit, for each divisor that
    /// [`exact_quotients`] accepts (the bench packing's radius sums and random ones, in several
    /// binades): random dividends, and the hard cases, dividends whose quotient lies next to
    /// a rounding boundary (a midpoint between two doubles).
    #[test]
    fn quotients_without_a_division_are_correctly_rounded() {
        let mut rng = crate::rng::Rng::new(5);
        let mut divisors = vec![1.0, 1.05, 1.1, 1.12, 1.17, 1.32, 0.5 + 0.5, 0.5 + 0.7, 0.7 + 0.7];
        divisors.extend((0..60).map(|k| (1.0 + rng.uniform()) * 2f64.powi(k % 7 - 3)));
        let mut checked = 0;
        for s in divisors {
            let Some(y) = exact_quotients(s) else { continue };
            for t in 0..3000 {
                let q = (1.0 + rng.uniform()) * 2f64.powi(t % 61 - 30);
                // `a = RN(mid s)` for the midpoint `mid = q + ulp(q) / 2` (one rounding: the
                // half ulp times `s` is exact), and its neighbours.
                let half = (f64::from_bits(q.to_bits() + 1) - q) / 2.0;
                let a = q.mul_add(s, half * s);
                for a in [a, a.next_up(), a.next_down(), q * (0.5 + rng.uniform())] {
                    assert_eq!(quotient(a, s, y).to_bits(), (a / s).to_bits(), "{a:e} / {s:e}");
                    checked += 1;
                }
            }
        }
        assert!(checked > 400_000, "{checked}");
        // A power of two is exact; 1.25, whose reciprocal is half an ulp of `1/s` off, is not
        // proven (`d = 1/2`).
        assert_eq!(exact_quotients(2.0), Some(0.5));
        assert_eq!(exact_quotients(1.25), None);
        assert_eq!(exact_quotients(-1.2), None);
        // The bench packing's radii: every sum without a division; radii out of range: none.
        let y = class_reciprocals(&[0.5, 0.7, 0.5, 0.5]);
        assert_eq!([y[0], y[1], y[4], y[5]], [1.0, 1.0 / 1.2, 1.0 / 1.2, 1.0 / 1.4]);
        assert_eq!(class_reciprocals(&[0.5, 1e-70, 0.5, 0.5]), [0.0; 16]);
    }

    /// The table holds up to four radii by their bits, and each radius's class names it.
    #[test]
    fn radius_classes_name_the_radii() {
        assert_eq!(radius_table(&[]), None);
        let t = radius_table(&[0.7, 0.5, 0.7, 0.5]).unwrap();
        assert_eq!(t, [0.7, 0.5, 0.7, 0.7]);
        assert_eq!((radius_class(&t, 0.7), radius_class(&t, 0.5)), (0, 1));
        let r = [1.0, 2.0, 3.0, 4.0, 4.0, 1.0];
        let t = radius_table(&r).unwrap();
        for x in r {
            assert_eq!(t[radius_class(&t, x) as usize].to_bits(), x.to_bits());
        }
        assert_eq!(radius_table(&[1.0, 2.0, 3.0, 4.0, 5.0]), None);
        // Equal values with other bits are other radii.
        let t = radius_table(&[0.0, -0.0]).unwrap();
        assert_eq!([t[0].to_bits(), t[1].to_bits()], [0.0f64.to_bits(), (-0.0f64).to_bits()]);
    }

    /// All kernels give the bits of the scalar contact law, for touching, non-touching,
    /// coincident, equal- and unequal-mass pairs, with and without damping, energy and the
    /// damping limit.
    #[test]
    fn kernels_agree_bitwise() {
        let mut rng = crate::rng::Rng::new(17);
        let n = 120;
        let mut u = || rng.uniform();
        let mut rec: Vec<PosVel> = (0..n).map(|_| PosVel([6.0 * u(), 6.0 * u(), u() - 0.5, u() - 0.5])).collect();
        // A coincident pair.
        rec[7] = rec[3];
        rec.push(FAR);
        let masses: Vec<f64> = (0..n).map(|_| 0.5 + u()).collect();
        let poly: Vec<f64> = (0..n).map(|k| if k % 3 == 0 { 0.5 } else { 0.5 + 0.4 * u() }).collect();
        let four: Vec<f64> = (0..n).map(|k| [0.5, 0.55, 0.7, 0.62][k % 4]).collect();
        // Any radii (the kernels load them), and four (they look them up by class).
        for radius in [poly, four] {
            let (mut pa, mut pb) = (Vec::new(), Vec::new());
            for a in 0..n as u32 {
                for b in a + 1..n as u32 {
                    pa.push(a);
                    pb.push(b);
                }
            }
            while !pa.len().is_multiple_of(PAIR_PAD) {
                pa.push(0);
                pb.push(n as u32);
            }
            let meff: Vec<f64> = pa
                .iter()
                .zip(&pb)
                .map(|(&a, &b)| crate::contact::effective_mass(masses[a as usize], masses[(b as usize).min(n - 1)]))
                .collect();
            let np = pa.len();
            let classes = ClassTable::of_radii(&radius);
            assert_eq!(classes.is_some(), radius[1..4] == [0.55, 0.7, 0.62]);
            let pair_class: Vec<u8> = match &classes {
                Some(t) => pa
                    .iter()
                    .zip(&pb)
                    .map(|(&a, &b)| radius_class(&t.radius, radius[a as usize]) | radius_class(&t.radius, radius[(b as usize).min(n - 1)]) << 2)
                    .collect(),
                None => Vec::new(),
            };
            for limit_damping in [false, true] {
                let c = Coefficients {
                    limit_damping,
                    ..Coefficients::from(&SimParams::default())
                };
                for mass in [PairMass::Uniform(0.5), PairMass::PerPair(&meff)] {
                    let p = PairInputs {
                        rec: rec.as_ptr(),
                        radius: &radius,
                        pa: &pa,
                        pb: &pb,
                        mass,
                        c,
                        classes: classes.map(|table| RadiusClasses { pair: &pair_class, table }),
                    };
                    let run = |k: Kernel, damped: bool| {
                        let (mut f, mut e) = (vec![[0.0; 2]; 2 * np], vec![0.0; np]);
                        let bad = if damped {
                            pair_forces::<true, true>(k, &p, 0, &mut f, &mut e)
                        } else {
                            pair_forces::<false, true>(k, &p, 0, &mut f, &mut e)
                        };
                        let mut f2 = vec![[0.0; 2]; 2 * np];
                        let bad2 = if damped {
                            pair_forces::<true, false>(k, &p, 0, &mut f2, &mut [])
                        } else {
                            pair_forces::<false, false>(k, &p, 0, &mut f2, &mut [])
                        };
                        assert_eq!(bad, bad2);
                        let bits: Vec<u64> = f.iter().flatten().chain(&e).chain(f2.iter().flatten()).map(|v| v.to_bits()).collect();
                        (bad, bits)
                    };
                    for damped in [false, true] {
                        let reference = run(Kernel::Portable, damped);
                        assert!(reference.0, "the coincident pair is flagged");
                        assert!(reference.1.iter().filter(|&&b| b != 0).count() > 100);
                        for k in [Kernel::Avx2, Kernel::Avx512] {
                            if k.is_supported() {
                                assert_eq!(run(k, damped), reference, "{k:?} damped {damped} limit {limit_damping}");
                            }
                        }
                    }
                    // The portable kernel is the scalar law of the contact module.
                    let mut f = vec![[0.0; 2]; 2 * np];
                    pair_forces::<true, false>(Kernel::Portable, &p, 0, &mut f, &mut []);
                    for k in 0..np {
                        // The second slot is the first with its sign bits flipped.
                        let flipped = f[slot(k, 0)].map(|v| f64::from_bits(v.to_bits() ^ (1 << 63)));
                        assert_eq!(f[slot(k, 1)].map(f64::to_bits), flipped.map(f64::to_bits));
                        let (a, b) = (pa[k] as usize, pb[k] as usize);
                        let del = [rec[a].0[0] - rec[b].0[0], rec[a].0[1] - rec[b].0[1]];
                        let rsq = del[0] * del[0] + del[1] * del[1];
                        // Padding pairs' `b` is the far record, with the last disk's radius.
                        let (ra, rb) = (radius[a], radius[b.min(n - 1)]);
                        if rsq < (ra + rb).powi(2) {
                            let m = match mass {
                                PairMass::Uniform(m) => m,
                                PairMass::PerPair(m) => m[k],
                            };
                            let dv = [rec[a].0[2] - rec[b].0[2], rec[a].0[3] - rec[b].0[3]];
                            let ccel = hertz_disk_disk_meff::<true>(del, rsq, dv, ra, rb, m, &c);
                            assert_eq!(f[slot(k, 0)][0].to_bits(), (del[0] * ccel).to_bits());
                            assert_eq!(f[slot(k, 0)][1].to_bits(), (del[1] * ccel).to_bits());
                        } else {
                            assert_eq!(f[slot(k, 0)].map(f64::to_bits), [0, 0]);
                        }
                    }
                }
            }
        }
    }
}
