//! FIRE's passes over the disks, two per iteration instead of four, each compiled in the
//! simulation's [`Kernel`]'s instruction set.
//!
//! - [`after_forces`], right after a force evaluation: `max |F|`, the power `F . v` and `F . F`
//!   for the next iteration's decisions, and at the same time the semi-implicit Euler kick
//!   `v' = v + dt F / m` with the `dt` a downhill iteration will take, into a buffer of its own
//!   (`v` stays in the state, for an uphill iteration's correction), with `v' . v'` and the
//!   largest `|v'|^2`. On AVX-512 eight disks at a time, the sums still added disk by disk.
//! - [`mix_and_drift`]: the FIRE mixing `v = (1 - alpha) v' + mix F` and the step `x += dt v`
//!   in one pass when a bound on `|v|` shows that no disk's step reaches `max_step` (so that
//!   the step is `dt`); else the mixing, then the step capped as before ([`mix`], [`drift`]).
//!
//! Every value is computed by the same operations in the same order as by the four passes
//! before (the sums in storage order), so the bits of a minimization are the same.

use crate::kernel::Kernel;
use crate::pass::{multiversion, worst_bits};
use crate::state::PosVel;

/// What [`after_forces`] finds.
#[derive(Debug, Clone, Copy)]
pub(crate) struct AfterForces {
    /// `max_i |F_i|` (NaN when a force is).
    pub fmax: f64,
    /// `F . v`, summed in storage order.
    pub power: f64,
    /// `F . F`, summed in storage order.
    pub ff: f64,
    /// `v' . v'` of the kick, summed in storage order.
    pub vv: f64,
    /// `max_i |v'_i|^2` of the kick (NaN when a velocity is).
    pub v2max: f64,
}

/// An iteration's mixing `v = keep v' + mix F` and step `dt`.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Mixing {
    pub keep: f64,
    pub mix: f64,
    pub dt: f64,
}

/// The masses as the kick takes them: `1 / m` once when every disk has the same (the number
/// each division would give), else the masses, divided per disk.
#[derive(Debug, Clone, Copy)]
pub(crate) enum Masses<'a> {
    Uniform(f64),
    PerDisk(&'a [f64]),
}

/// [`AfterForces`] over the disks so far, in storage order.
#[derive(Debug, Clone, Copy, Default)]
struct Running {
    m2: u64,
    power: f64,
    ff: f64,
    vv: f64,
    w2: u64,
}

impl Running {
    fn figures(self) -> AfterForces {
        AfterForces {
            fmax: f64::from_bits(self.m2).sqrt(),
            power: self.power,
            ff: self.ff,
            vv: self.vv,
            v2max: f64::from_bits(self.w2),
        }
    }
}

/// The disks `from..` of [`after_forces`], one at a time, going on from `r`.
#[inline(always)]
#[allow(clippy::too_many_arguments)]
fn after_forces_from<const UNIFORM: bool>(
    r: &mut Running,
    from: usize,
    pv: &[PosVel],
    fx: &[f64],
    fy: &[f64],
    masses: Masses<'_>,
    dt: f64,
    kick: &mut [[f64; 2]],
) {
    let n = pv.len();
    let (fx, fy, kick) = (&fx[..n], &fy[..n], &mut kick[..n]);
    let (inv_uniform, mass) = match masses {
        Masses::Uniform(inv) => (inv, &[][..]),
        Masses::PerDisk(m) => (0.0, &m[..n]),
    };
    for k in from..n {
        let [_, _, vx, vy] = pv[k].0;
        let (f0, f1) = (fx[k], fy[k]);
        r.m2 = worst_bits(r.m2, f0 * f0 + f1 * f1);
        r.power += f0 * vx + f1 * vy;
        r.ff += f0 * f0 + f1 * f1;
        let inv_m = if UNIFORM { inv_uniform } else { 1.0 / mass[k] };
        let (ux, uy) = (vx + dt * f0 * inv_m, vy + dt * f1 * inv_m);
        kick[k] = [ux, uy];
        r.vv += ux * ux + uy * uy;
        r.w2 = worst_bits(r.w2, ux * ux + uy * uy);
    }
}

#[inline(always)]
fn after_forces_any(pv: &[PosVel], fx: &[f64], fy: &[f64], masses: Masses<'_>, dt: f64, kick: &mut [[f64; 2]]) -> AfterForces {
    let mut r = Running::default();
    match masses {
        Masses::Uniform(_) => after_forces_from::<true>(&mut r, 0, pv, fx, fy, masses, dt, kick),
        Masses::PerDisk(_) => after_forces_from::<false>(&mut r, 0, pv, fx, fy, masses, dt, kick),
    }
    r.figures()
}

fn after_forces_portable(pv: &[PosVel], fx: &[f64], fy: &[f64], masses: Masses<'_>, dt: f64, kick: &mut [[f64; 2]]) -> AfterForces {
    after_forces_any(pv, fx, fy, masses, dt, kick)
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
fn after_forces_avx2(pv: &[PosVel], fx: &[f64], fy: &[f64], masses: Masses<'_>, dt: f64, kick: &mut [[f64; 2]]) -> AfterForces {
    after_forces_any(pv, fx, fy, masses, dt, kick)
}

/// [`after_forces`] eight disks at a time: each disk's products, kick and squares on 512-bit
/// vectors (the same operations lane by lane), the maxima over the lanes (an integer max, in
/// any order), and the three sums added lane by lane in storage order; the last disks one at
/// a time.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f")]
fn after_forces_avx512(pv: &[PosVel], fx: &[f64], fy: &[f64], masses: Masses<'_>, dt: f64, kick: &mut [[f64; 2]]) -> AfterForces {
    use std::arch::x86_64::*;
    let n = pv.len();
    let (fx, fy, kick) = (&fx[..n], &fy[..n], &mut kick[..n]);
    let mass = match masses {
        Masses::Uniform(_) => &[][..],
        Masses::PerDisk(m) => &m[..n],
    };
    let whole = n / 8 * 8;
    let mut r = Running::default();
    let rec = pv.as_ptr() as *const f64;
    let out = kick.as_mut_ptr() as *mut f64;
    let idx = |i: [i64; 8]| _mm512_setr_epi64(i[0], i[1], i[2], i[3], i[4], i[5], i[6], i[7]);
    // Two disks' records per vector: [vx, vy] of four disks, then the four of the next four.
    let (columns, low, high) = (
        idx([2, 6, 10, 14, 3, 7, 11, 15]),
        idx([0, 1, 2, 3, 8, 9, 10, 11]),
        idx([4, 5, 6, 7, 12, 13, 14, 15]),
    );
    let (pairs_lo, pairs_hi) = (idx([0, 1, 8, 9, 2, 3, 10, 11]), idx([4, 5, 12, 13, 6, 7, 14, 15]));
    let magnitude = _mm512_set1_epi64(i64::MAX);
    let (mut m2, mut w2) = (_mm512_setzero_si512(), _mm512_setzero_si512());
    let dtv = _mm512_set1_pd(dt);
    let uniform = match masses {
        Masses::Uniform(inv) => _mm512_set1_pd(inv),
        Masses::PerDisk(_) => _mm512_setzero_pd(),
    };
    let (mut p, mut q, mut w) = ([0.0f64; 8], [0.0f64; 8], [0.0f64; 8]);
    let mut k = 0;
    while k < whole {
        // SAFETY: disks k..k + 8 are inside pv, fx, fy, kick and (per disk) the masses.
        unsafe {
            let ld = |o: usize| _mm512_loadu_pd(rec.add(4 * k + o));
            let ab = _mm512_permutex2var_pd(ld(0), columns, ld(8));
            let cd = _mm512_permutex2var_pd(ld(16), columns, ld(24));
            let (vx, vy) = (_mm512_permutex2var_pd(ab, low, cd), _mm512_permutex2var_pd(ab, high, cd));
            let (f0, f1) = (_mm512_loadu_pd(fx.as_ptr().add(k)), _mm512_loadu_pd(fy.as_ptr().add(k)));
            let inv_m = if mass.is_empty() {
                uniform
            } else {
                _mm512_div_pd(_mm512_set1_pd(1.0), _mm512_loadu_pd(mass.as_ptr().add(k)))
            };
            let power = _mm512_add_pd(_mm512_mul_pd(f0, vx), _mm512_mul_pd(f1, vy));
            let ff = _mm512_add_pd(_mm512_mul_pd(f0, f0), _mm512_mul_pd(f1, f1));
            let ux = _mm512_add_pd(vx, _mm512_mul_pd(_mm512_mul_pd(dtv, f0), inv_m));
            let uy = _mm512_add_pd(vy, _mm512_mul_pd(_mm512_mul_pd(dtv, f1), inv_m));
            let vv = _mm512_add_pd(_mm512_mul_pd(ux, ux), _mm512_mul_pd(uy, uy));
            let (lo, hi) = (_mm512_unpacklo_pd(ux, uy), _mm512_unpackhi_pd(ux, uy));
            _mm512_storeu_pd(out.add(2 * k), _mm512_permutex2var_pd(lo, pairs_lo, hi));
            _mm512_storeu_pd(out.add(2 * k + 8), _mm512_permutex2var_pd(lo, pairs_hi, hi));
            m2 = _mm512_max_epu64(m2, _mm512_and_si512(_mm512_castpd_si512(ff), magnitude));
            w2 = _mm512_max_epu64(w2, _mm512_and_si512(_mm512_castpd_si512(vv), magnitude));
            _mm512_storeu_pd(p.as_mut_ptr(), power);
            _mm512_storeu_pd(q.as_mut_ptr(), ff);
            _mm512_storeu_pd(w.as_mut_ptr(), vv);
        }
        for t in 0..8 {
            r.power += p[t];
            r.ff += q[t];
            r.vv += w[t];
        }
        k += 8;
    }
    let (mut lanes_m2, mut lanes_w2) = ([0u64; 8], [0u64; 8]);
    // SAFETY: eight u64 lanes each.
    unsafe {
        _mm512_storeu_si512(lanes_m2.as_mut_ptr() as *mut __m512i, m2);
        _mm512_storeu_si512(lanes_w2.as_mut_ptr() as *mut __m512i, w2);
    }
    r.m2 = lanes_m2.into_iter().fold(0, u64::max);
    r.w2 = lanes_w2.into_iter().fold(0, u64::max);
    match masses {
        Masses::Uniform(_) => after_forces_from::<true>(&mut r, whole, pv, fx, fy, masses, dt, kick),
        Masses::PerDisk(_) => after_forces_from::<false>(&mut r, whole, pv, fx, fy, masses, dt, kick),
    }
    r.figures()
}

/// The figures of the forces just evaluated, and the kick `v' = v + dt F / m` of every disk
/// into `kick` (one entry per disk).
pub(crate) fn after_forces(kernel: Kernel, pv: &[PosVel], fx: &[f64], fy: &[f64], masses: Masses<'_>, dt: f64, kick: &mut [[f64; 2]]) -> AfterForces {
    multiversion!(
        kernel,
        after_forces_portable,
        after_forces_avx2,
        after_forces_avx512,
        (pv, fx, fy, masses, dt, kick)
    )
}

#[inline(always)]
fn mix_and_drift_body(pv: &mut [PosVel], fx: &[f64], fy: &[f64], kick: &[[f64; 2]], m: Mixing) -> u64 {
    let n = pv.len();
    let (fx, fy, kick) = (&fx[..n], &fy[..n], &kick[..n]);
    let Mixing { keep, mix, dt } = m;
    let mut worst = 0u64;
    for k in 0..n {
        let [x, y, _, _] = pv[k].0;
        let [ux, uy] = kick[k];
        let (vx, vy) = (keep * ux + mix * fx[k], keep * uy + mix * fy[k]);
        let (dx, dy) = (dt * vx, dt * vy);
        pv[k] = PosVel([x + dx, y + dy, vx, vy]);
        worst = worst_bits(worst, dx * dx + dy * dy);
    }
    worst
}

fn mix_and_drift_portable(pv: &mut [PosVel], fx: &[f64], fy: &[f64], kick: &[[f64; 2]], m: Mixing) -> u64 {
    mix_and_drift_body(pv, fx, fy, kick, m)
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
fn mix_and_drift_avx2(pv: &mut [PosVel], fx: &[f64], fy: &[f64], kick: &[[f64; 2]], m: Mixing) -> u64 {
    mix_and_drift_body(pv, fx, fy, kick, m)
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f")]
fn mix_and_drift_avx512(pv: &mut [PosVel], fx: &[f64], fy: &[f64], kick: &[[f64; 2]], m: Mixing) -> u64 {
    mix_and_drift_body(pv, fx, fy, kick, m)
}

/// `v = keep v' + mix F` and `x += dt v` for every disk, in one pass; returns the bits of the
/// largest squared displacement.
pub(crate) fn mix_and_drift(kernel: Kernel, pv: &mut [PosVel], fx: &[f64], fy: &[f64], kick: &[[f64; 2]], m: Mixing) -> u64 {
    multiversion!(kernel, mix_and_drift_portable, mix_and_drift_avx2, mix_and_drift_avx512, (pv, fx, fy, kick, m))
}

/// `v = keep v' + mix F` for every disk; returns the bits of the largest `|v|^2`.
pub(crate) fn mix(pv: &mut [PosVel], fx: &[f64], fy: &[f64], kick: &[[f64; 2]], keep: f64, mix: f64) -> u64 {
    let n = pv.len();
    let (fx, fy, kick) = (&fx[..n], &fy[..n], &kick[..n]);
    let mut v2max = 0u64;
    for k in 0..n {
        let [ux, uy] = kick[k];
        let d = &mut pv[k].0;
        d[2] = keep * ux + mix * fx[k];
        d[3] = keep * uy + mix * fy[k];
        v2max = worst_bits(v2max, d[2] * d[2] + d[3] * d[3]);
    }
    v2max
}

/// `x += dtx v` for every disk; returns the bits of the largest squared displacement.
pub(crate) fn drift(pv: &mut [PosVel], dtx: f64) -> u64 {
    let mut worst = 0u64;
    for d in pv {
        let d = &mut d.0;
        let (dx, dy) = (dtx * d[2], dtx * d[3]);
        d[0] += dx;
        d[1] += dy;
        worst = worst_bits(worst, dx * dx + dy * dy);
    }
    worst
}

/// An uphill iteration's inertia correction `x -= dt v / 2`, then `v = 0`; returns the bits of
/// the largest squared correction.
pub(crate) fn uphill(pv: &mut [PosVel], dt: f64) -> u64 {
    let mut worst = 0u64;
    for d in pv {
        let d = &mut d.0;
        let (dx, dy) = (0.5 * dt * d[2], 0.5 * dt * d[3]);
        d[0] -= dx;
        d[1] -= dy;
        d[2] = 0.0;
        d[3] = 0.0;
        worst = worst_bits(worst, dx * dx + dy * dy);
    }
    worst
}

/// Whether `|v_i| dt < max_step` for every disk after the mixing `v = keep v' + mix F`, by
/// `|v_i| <= |keep| |v'|_max + mix |F|_max` with a margin of 1e-9 for the rounding of either
/// side (a NaN anywhere gives false): then the capped step of the two-pass path is `dt`.
pub(crate) fn step_is_uncapped(keep: f64, v2max: f64, mix: f64, fmax: f64, dt: f64, max_step: f64) -> bool {
    let bound = (keep.abs() * v2max.sqrt() + mix.abs() * fmax) * (1.0 + 1e-9);
    bound * dt < max_step * (1.0 - 1e-9)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The bound is an upper bound: whenever it says the step is uncapped, the two-pass path's
    /// largest `|v| dt` is under `max_step`, over mixes of random kicks and forces near the cap.
    #[test]
    fn an_uncapped_step_by_the_bound_is_uncapped_by_the_two_pass_path() {
        let mut rng = crate::rng::Rng::new(11);
        let mut agreed = 0;
        for round in 0..2000 {
            let n = 1 + round % 7;
            let kick: Vec<[f64; 2]> = (0..n).map(|_| [rng.uniform() - 0.5, rng.uniform() - 0.5]).collect();
            let fx: Vec<f64> = (0..n).map(|_| rng.uniform() - 0.5).collect();
            let fy: Vec<f64> = (0..n).map(|_| rng.uniform() - 0.5).collect();
            let (alpha, mixing, dt) = (rng.uniform(), rng.uniform(), 0.01);
            let v2max_kick = kick.iter().map(|[a, b]| a * a + b * b).fold(0.0, f64::max);
            let fmax = fx.iter().zip(&fy).map(|(a, b)| (a * a + b * b).sqrt()).fold(0.0, f64::max);
            let mut pv = vec![PosVel::default(); n];
            let v2max = f64::from_bits(mix(&mut pv, &fx, &fy, &kick, 1.0 - alpha, mixing));
            // A cap just above the bound's own estimate, so that the bound is tested where it is tight.
            let max_step = ((1.0 - alpha) * v2max_kick.sqrt() + mixing * fmax) * dt * (0.999 + 0.002 * rng.uniform());
            if step_is_uncapped(1.0 - alpha, v2max_kick, mixing, fmax, dt, max_step) {
                agreed += 1;
                assert!(v2max.sqrt() * dt <= max_step, "round {round}");
            }
        }
        assert!(agreed > 500, "the bound was tight in only {agreed} rounds");
    }

    /// Every kernel's pass after the forces gives the portable one's figures and kicks, bit for
    /// bit, at every length (whole vectors and the disks after them), with equal masses and
    /// masses per disk, and flags a NaN force in `max |F|`.
    #[test]
    fn the_pass_after_the_forces_gives_the_same_bits_on_every_kernel() {
        let mut rng = crate::rng::Rng::new(17);
        let bits = |a: AfterForces| [a.fmax.to_bits(), a.power.to_bits(), a.ff.to_bits(), a.vv.to_bits(), a.v2max.to_bits()];
        for n in 0..41 {
            let pv: Vec<PosVel> = (0..n)
                .map(|_| PosVel([rng.uniform() * 60.0, rng.uniform() * 60.0, rng.uniform() - 0.5, rng.uniform() - 0.5]))
                .collect();
            let mut fx: Vec<f64> = (0..n).map(|_| (rng.uniform() - 0.5) * 1e3).collect();
            let fy: Vec<f64> = (0..n).map(|_| (rng.uniform() - 0.5) * 1e-3).collect();
            let mass: Vec<f64> = (0..n).map(|_| 0.5 + rng.uniform()).collect();
            // A NaN force among the whole vectors (n = 23) and among the disks after them (37).
            let nan = match n {
                23 => Some(5),
                37 => Some(33),
                _ => None,
            };
            if let Some(k) = nan {
                fx[k] = f64::NAN;
            }
            for masses in [Masses::Uniform(1.0 / 0.7), Masses::PerDisk(&mass)] {
                let mut kick0 = vec![[0.0; 2]; n];
                let want = after_forces(Kernel::Portable, &pv, &fx, &fy, masses, 0.013, &mut kick0);
                assert_eq!(nan.is_some(), want.fmax.is_nan());
                for kernel in [Kernel::Avx2, Kernel::Avx512].into_iter().filter(|k| k.is_supported()) {
                    let mut kick = vec![[f64::NAN; 2]; n];
                    let got = after_forces(kernel, &pv, &fx, &fy, masses, 0.013, &mut kick);
                    assert_eq!(bits(got), bits(want), "{kernel:?}, {n} disks");
                    let kb = |k: &[[f64; 2]]| k.iter().flat_map(|u| u.map(f64::to_bits)).collect::<Vec<_>>();
                    assert_eq!(kb(&kick), kb(&kick0), "{kernel:?}, {n} disks");
                }
            }
        }
    }

    /// One pass of mixing and drift gives the bits of the mixing then the drift at `dt`.
    #[test]
    fn mix_and_drift_in_one_pass_is_mix_then_drift() {
        let mut rng = crate::rng::Rng::new(5);
        let n = 37;
        let pv0: Vec<PosVel> = (0..n)
            .map(|_| PosVel([rng.uniform() * 60.0, rng.uniform() * 60.0, rng.uniform(), rng.uniform()]))
            .collect();
        let kick: Vec<[f64; 2]> = (0..n).map(|_| [rng.uniform() - 0.5, rng.uniform() - 0.5]).collect();
        let fx: Vec<f64> = (0..n).map(|_| rng.uniform() - 0.5).collect();
        let fy: Vec<f64> = (0..n).map(|_| rng.uniform() - 0.5).collect();
        for kernel in [Kernel::Portable, Kernel::Avx2, Kernel::Avx512].into_iter().filter(|k| k.is_supported()) {
            let (mut a, mut b) = (pv0.clone(), pv0.clone());
            let wa = mix_and_drift(
                kernel,
                &mut a,
                &fx,
                &fy,
                &kick,
                Mixing {
                    keep: 0.7,
                    mix: 0.3,
                    dt: 0.013,
                },
            );
            mix(&mut b, &fx, &fy, &kick, 0.7, 0.3);
            let wb = drift(&mut b, 0.013);
            assert_eq!((wa, a), (wb, b), "{kernel:?}");
        }
    }
}
