//! Per-disk passes of the step: the integrator's fused kick–drift and the sum of the pair
//! forces, each compiled three times (portable, AVX2, AVX-512) and run as the simulation's
//! [`Kernel`] says. The operations are the same in every version (auto-vectorized lanes do each
//! disk's arithmetic in the same order, and no multiply–add is contracted), so the bits are too.

use crate::kernel::Kernel;
use crate::neighbor::{Entries, PAD, Padded};
use crate::state::PosVel;

/// Calls `$f` in the version compiled for `$kernel`'s instruction set.
macro_rules! multiversion {
    ($kernel:expr, $portable:path, $avx2:path, $avx512:path, ($($arg:expr),*)) => {
        match $kernel {
            #[cfg(target_arch = "x86_64")]
            // SAFETY: a kernel is selected only where the CPU supports it (`Kernel::is_supported`).
            Kernel::Avx512 => unsafe { $avx512($($arg),*) },
            #[cfg(target_arch = "x86_64")]
            // SAFETY: as above.
            Kernel::Avx2 => unsafe { $avx2($($arg),*) },
            _ => $portable($($arg),*),
        }
    };
}
pub(crate) use multiversion;

/// Integrator step constants: drag `nu` \[mass/time\], `dt` and `dt/2` \[time\], and the
/// mass of every disk when all are equal (then `dt/2 / m` is one number, the same bits).
#[derive(Debug, Clone, Copy)]
pub(crate) struct Step {
    pub nu: f64,
    pub dt: f64,
    pub dtf: f64,
    pub uniform_mass: Option<f64>,
}

/// One chunk of the disks' arrays.
pub(crate) struct DiskChunk<'a> {
    pub pv: &'a mut [PosVel],
    pub fx: &'a mut [f64],
    pub fy: &'a mut [f64],
    /// Per-disk masses, empty when [`Step::uniform_mass`] is set.
    pub m: &'a [f64],
}

/// The larger of `worst` (bits of a value `>= 0` or NaN) and `d2 >= 0` or NaN, as bits: as
/// integers they order like the values, NaN and infinity above every finite value, so an
/// integer max (which vectorizes) also flags non-finite ones, where `f64::max` drops a NaN.
/// For squared drifts, forces and speeds alike.
#[inline(always)]
pub(crate) fn worst_bits(worst: u64, d2: f64) -> u64 {
    worst.max(d2.to_bits() & !(1u64 << 63))
}

/// `FINISH`: drag and final half kick of this step first (`fix viscous`, then `fix nve/sphere`
/// `final_integrate`); then the first half kick and drift of the next step, in the records.
/// Returns the largest squared length of a drift, `(dt vx)^2 + (dt vy)^2` with the products the
/// drift adds, as bits ([`worst_bits`]): what the neighbour list's bound on the displacements
/// since its build grows by ([`crate::neighbor::NeighborList::add_drift`]).
#[inline(always)]
fn kick_drift_body<const FINISH: bool>(c: DiskChunk<'_>, s: Step) -> u64 {
    match s.uniform_mass {
        Some(m) => kick_drift_mass::<FINISH, true>(c, s, s.dtf / m),
        None => kick_drift_mass::<FINISH, false>(c, s, 0.0),
    }
}

/// [`kick_drift_body`] with `dt/2 / m` either `dtfm` for every disk (`UNIFORM`) or per disk.
#[inline(always)]
fn kick_drift_mass<const FINISH: bool, const UNIFORM: bool>(c: DiskChunk<'_>, s: Step, dtfm: f64) -> u64 {
    let len = c.pv.len();
    let (pv, fx, fy) = (&mut c.pv[..len], &mut c.fx[..len], &mut c.fy[..len]);
    let m = if UNIFORM { c.m } else { &c.m[..len] };
    let mut worst = 0u64;
    for k in 0..len {
        let dtfm = if UNIFORM { dtfm } else { s.dtf / m[k] };
        let [mut x, mut y, mut vx, mut vy] = pv[k].0;
        // The force is read once and, with the drag, written once (storing it and loading it
        // back stalls the load on some processors).
        let (mut f0, mut f1) = (fx[k], fy[k]);
        if FINISH {
            f0 -= s.nu * vx;
            f1 -= s.nu * vy;
            vx += dtfm * f0;
            vy += dtfm * f1;
            fx[k] = f0;
            fy[k] = f1;
        }
        vx += dtfm * f0;
        vy += dtfm * f1;
        let (dx, dy) = (s.dt * vx, s.dt * vy);
        x += dx;
        y += dy;
        pv[k] = PosVel([x, y, vx, vy]);
        worst = worst_bits(worst, dx * dx + dy * dy);
    }
    worst
}

fn kick_drift_portable<const FINISH: bool>(c: DiskChunk<'_>, s: Step) -> u64 {
    kick_drift_body::<FINISH>(c, s)
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
fn kick_drift_avx2<const FINISH: bool>(c: DiskChunk<'_>, s: Step) -> u64 {
    kick_drift_body::<FINISH>(c, s)
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f")]
fn kick_drift_avx512<const FINISH: bool>(c: DiskChunk<'_>, s: Step) -> u64 {
    kick_drift_body::<FINISH>(c, s)
}

/// [`kick_drift_body`] in `kernel`'s instruction set.
pub(crate) fn kick_drift<const FINISH: bool>(kernel: Kernel, c: DiskChunk<'_>, s: Step) -> u64 {
    multiversion!(
        kernel,
        kick_drift_portable::<FINISH>,
        kick_drift_avx2::<FINISH>,
        kick_drift_avx512::<FINISH>,
        (c, s)
    )
}

/// Where the pair forces on disks `first..` are: row `i` of the incidence is
/// `off[i]..off[i+1]`; an entry `e` is the slot `pf[e & mask]` (a window of the pair forces,
/// or all of them when `mask` is all ones; a narrow entry is the slot itself) that holds its
/// pair's force as this disk feels it: pair `k`'s slots are `slot(k, 0)` (the force on its
/// `a`) and `slot(k, 1)` (the same with the sign bits flipped, on its `b`), see
/// [`crate::kernel::slot`] and [`crate::kernel::pair_forces`].
#[derive(Debug, Clone, Copy)]
pub(crate) struct PairSums<'a> {
    pub off: &'a [u32],
    pub inc: Entries<'a>,
    pub pf: &'a [[f64; 2]],
}

/// A row entry of either width: its slot in the window of pair forces.
trait Entry: Copy {
    fn slot(self, mask: u32) -> usize;
}

impl Entry for u32 {
    #[inline(always)]
    fn slot(self, mask: u32) -> usize {
        (self & mask) as usize
    }
}

impl Entry for u16 {
    #[inline(always)]
    fn slot(self, _: u32) -> usize {
        self as usize
    }
}

/// [`PairSums`] with the entries of one width.
#[derive(Clone, Copy)]
struct Sums<'a, E> {
    off: &'a [u32],
    inc: &'a [E],
    mask: u32,
    pf: &'a [[f64; 2]],
}

/// The sum of the pair forces on each disk of `first..first + fx.len()`, in the order of its
/// incidence row (the id order of its partners), from `+0`: the forces of the partners of lower
/// id negated (their sign bits flipped, as LAMMPS's `f[j] -= fx`: the kernel wrote them so),
/// then the others.
#[inline(always)]
fn pair_sums_body<E: Entry>(p: Sums<'_, E>, first: usize, fx: &mut [f64], fy: &mut [f64]) {
    let len = fx.len().min(fy.len());
    debug_assert!(first + len < p.off.len());
    debug_assert!(p.inc.iter().all(|&e| e.slot(p.mask) < p.pf.len()));
    // SAFETY (every access below): every masked entry indexes a slot inside `pf` (the list's
    // build and the window's size; asserted in debug builds), and the offsets are
    // nondecreasing and at most inc.len(), for the rows first..first + len + 1.
    let add = |s: &mut [f64; 2], e: E| unsafe {
        let f = p.pf.get_unchecked(e.slot(p.mask));
        s[0] += f[0];
        s[1] += f[1];
    };
    // Four rows side by side (four independent add chains, one loop exit for all over their
    // common length, then each row's rest), then two; each row's own sum keeps its order.
    let mut k = 0;
    while k + 3 < len {
        let i = first + k;
        let o = [
            p.off[i] as usize,
            p.off[i + 1] as usize,
            p.off[i + 2] as usize,
            p.off[i + 3] as usize,
            p.off[i + 4] as usize,
        ];
        let common = (o[1] - o[0]).min(o[2] - o[1]).min(o[3] - o[2]).min(o[4] - o[3]);
        let (mut s0, mut s1, mut s2, mut s3) = ([0.0f64; 2], [0.0f64; 2], [0.0f64; 2], [0.0f64; 2]);
        unsafe {
            for t in 0..common {
                add(&mut s0, *p.inc.get_unchecked(o[0] + t));
                add(&mut s1, *p.inc.get_unchecked(o[1] + t));
                add(&mut s2, *p.inc.get_unchecked(o[2] + t));
                add(&mut s3, *p.inc.get_unchecked(o[3] + t));
            }
            for &e in p.inc.get_unchecked(o[0] + common..o[1]) {
                add(&mut s0, e);
            }
            for &e in p.inc.get_unchecked(o[1] + common..o[2]) {
                add(&mut s1, e);
            }
            for &e in p.inc.get_unchecked(o[2] + common..o[3]) {
                add(&mut s2, e);
            }
            for &e in p.inc.get_unchecked(o[3] + common..o[4]) {
                add(&mut s3, e);
            }
        }
        [fx[k], fy[k]] = s0;
        [fx[k + 1], fy[k + 1]] = s1;
        [fx[k + 2], fy[k + 2]] = s2;
        [fx[k + 3], fy[k + 3]] = s3;
        k += 4;
    }
    while k + 1 < len {
        let i = first + k;
        let (a, m, b) = (p.off[i] as usize, p.off[i + 1] as usize, p.off[i + 2] as usize);
        let common = (m - a).min(b - m);
        let (mut s0, mut s1) = ([0.0f64; 2], [0.0f64; 2]);
        unsafe {
            for t in 0..common {
                add(&mut s0, *p.inc.get_unchecked(a + t));
                add(&mut s1, *p.inc.get_unchecked(m + t));
            }
            for &e in p.inc.get_unchecked(a + common..m) {
                add(&mut s0, e);
            }
            for &e in p.inc.get_unchecked(m + common..b) {
                add(&mut s1, e);
            }
        }
        [fx[k], fy[k]] = s0;
        [fx[k + 1], fy[k + 1]] = s1;
        k += 2;
    }
    if k < len {
        let i = first + k;
        let (a, b) = (p.off[i] as usize, p.off[i + 1] as usize);
        let mut s0 = [0.0f64; 2];
        unsafe {
            for &e in p.inc.get_unchecked(a..b) {
                add(&mut s0, e);
            }
        }
        [fx[k], fy[k]] = s0;
    }
}

fn pair_sums_portable<E: Entry>(p: Sums<'_, E>, first: usize, fx: &mut [f64], fy: &mut [f64]) {
    pair_sums_body(p, first, fx, fy)
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
fn pair_sums_avx2<E: Entry>(p: Sums<'_, E>, first: usize, fx: &mut [f64], fy: &mut [f64]) {
    pair_sums_body(p, first, fx, fy)
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f")]
fn pair_sums_avx512<E: Entry>(p: Sums<'_, E>, first: usize, fx: &mut [f64], fy: &mut [f64]) {
    pair_sums_body(p, first, fx, fy)
}

/// The sums of [`pair_sums_body`] from a padded incidence ([`Padded`]): four rows side by
/// side through their [`PAD`] entries, a fixed number of adds with no loop exit that depends
/// on the row (the padding adds `-0.0`: `x + -0.0` is `x`, so the bits stay), then each row's
/// entries past the [`PAD`]th in order. With rows a window's length apart in storage (large
/// N), the slots the sums load are in L2, and a mispredicted exit each few entries had kept
/// the processor from loading ahead.
#[inline(always)]
fn padded_sums_body(p: Padded<'_>, pf: &[[f64; 2]], first: usize, fx: &mut [f64], fy: &mut [f64]) {
    let len = fx.len().min(fy.len());
    debug_assert!(first + len < p.off.len() && p.pad.len() >= PAD * (first + len));
    debug_assert!(p.pad.iter().chain(p.overflow).all(|&e| (e as usize) < pf.len()));
    // SAFETY (every access below): every entry indexes a slot inside `pf` (the list's build,
    // the window's size and its zero slot; asserted in debug builds), the padded rows
    // `first..first + len` are in `pad`, and their entries past the PADth in `overflow`.
    let add = |s: &mut [f64; 2], e: u16| unsafe {
        let f = pf.get_unchecked(e as usize);
        s[0] += f[0];
        s[1] += f[1];
    };
    let mut ovf = p.overflow_of(first);
    let mut rest = |s: &mut [f64; 2], i: usize| {
        let l = (p.off[i + 1] - p.off[i]) as usize;
        if l > PAD {
            for t in 0..l - PAD {
                add(s, unsafe { *p.overflow.get_unchecked(ovf + t) });
            }
            ovf += l - PAD;
        }
    };
    let mut k = 0;
    while k + 3 < len {
        let i = first + k;
        let mut s = [[0.0f64; 2]; 4];
        for t in 0..PAD {
            for (r, s) in s.iter_mut().enumerate() {
                add(s, unsafe { *p.pad.get_unchecked(PAD * (i + r) + t) });
            }
        }
        for (r, s) in s.iter_mut().enumerate() {
            rest(s, i + r);
            [fx[k + r], fy[k + r]] = *s;
        }
        k += 4;
    }
    while k < len {
        let i = first + k;
        let mut s = [0.0f64; 2];
        for t in 0..PAD {
            add(&mut s, unsafe { *p.pad.get_unchecked(PAD * i + t) });
        }
        rest(&mut s, i);
        [fx[k], fy[k]] = s;
        k += 1;
    }
}

fn padded_sums_portable(p: Padded<'_>, pf: &[[f64; 2]], first: usize, fx: &mut [f64], fy: &mut [f64]) {
    padded_sums_body(p, pf, first, fx, fy)
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
fn padded_sums_avx2(p: Padded<'_>, pf: &[[f64; 2]], first: usize, fx: &mut [f64], fy: &mut [f64]) {
    padded_sums_body(p, pf, first, fx, fy)
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f")]
fn padded_sums_avx512(p: Padded<'_>, pf: &[[f64; 2]], first: usize, fx: &mut [f64], fy: &mut [f64]) {
    padded_sums_body(p, pf, first, fx, fy)
}

/// [`pair_sums_body`] in `kernel`'s instruction set.
pub(crate) fn pair_sums(kernel: Kernel, p: PairSums<'_>, first: usize, fx: &mut [f64], fy: &mut [f64]) {
    let (off, pf) = (p.off, p.pf);
    match p.inc {
        Entries::Padded(pad) => multiversion!(kernel, padded_sums_portable, padded_sums_avx2, padded_sums_avx512, (pad, pf, first, fx, fy)),
        Entries::Wide { inc, mask } => {
            let p = Sums { off, inc, mask, pf };
            multiversion!(kernel, pair_sums_portable, pair_sums_avx2, pair_sums_avx512, (p, first, fx, fy))
        }
        Entries::Narrow(inc) => {
            let p = Sums { off, inc, mask: 0, pf };
            multiversion!(kernel, pair_sums_portable, pair_sums_avx2, pair_sums_avx512, (p, first, fx, fy))
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Asserts that `pair_sums` gives rows `first..first + len` of `p` each row's sum of
    /// `pf` over `slots(i)` in order, from `+0`, bit for bit.
    fn assert_rows_summed_in_order(kernel: Kernel, p: PairSums<'_>, first: usize, len: usize, slots: impl Fn(usize) -> Vec<usize>) {
        let (mut fx, mut fy) = (vec![f64::NAN; len], vec![f64::NAN; len]);
        pair_sums(kernel, p, first, &mut fx, &mut fy);
        for k in 0..len {
            let i = first + k;
            let (mut sx, mut sy) = (0.0f64, 0.0f64);
            for e in slots(i) {
                sx += p.pf[e][0];
                sy += p.pf[e][1];
            }
            assert_eq!((fx[k].to_bits(), fy[k].to_bits()), (sx.to_bits(), sy.to_bits()), "{kernel:?} row {i}");
        }
    }

    /// Padded rows give each row's sum in its own order, bit for bit, in every instruction
    /// set: rows of 0 to 13 entries (those past the 8th from the overflow), over several
    /// blocks (each with its own overflow start), from the first row of any block and from
    /// rows inside one, with slots of both signs and zeros of both signs.
    #[test]
    fn padded_sums_are_each_rows_sum_in_order() {
        use crate::neighbor::BLOCK;
        let mut rng = crate::rng::Rng::new(12);
        let rows = 2 * BLOCK + 37;
        let slots = 200usize;
        let mut pf: Vec<[f64; 2]> = (0..slots).map(|_| [rng.uniform() - 0.5, 1e-3 * (rng.uniform() - 0.5)]).collect();
        pf[3] = [0.0, -0.0];
        pf[4] = [-0.0, 0.0];
        pf.push([-0.0, -0.0]);
        let zero = slots as u16;
        let (mut off, mut inc) = (vec![0u32], Vec::new());
        let (mut pad, mut overflow, mut overflow_start) = (Vec::new(), Vec::new(), Vec::new());
        for i in 0..rows {
            if i % BLOCK == 0 {
                overflow_start.push(overflow.len() as u32);
            }
            let len = (rng.uniform() * 14.0) as usize;
            let row: Vec<u16> = (0..len).map(|_| (rng.uniform() * slots as f64) as u16).collect();
            inc.extend_from_slice(&row);
            off.push(inc.len() as u32);
            pad.extend((0..PAD).map(|t| row.get(t).copied().unwrap_or(zero)));
            overflow.extend(row.iter().skip(PAD));
        }
        assert!(off.windows(2).any(|w| w[1] - w[0] > PAD as u32) && off.windows(2).any(|w| w[1] == w[0]));
        let p = PairSums {
            off: &off,
            inc: Entries::Padded(Padded {
                off: &off,
                pad: &pad,
                overflow: &overflow,
                overflow_start: &overflow_start,
            }),
            pf: &pf,
        };
        for kernel in [Kernel::Portable, Kernel::Avx2, Kernel::Avx512] {
            if !kernel.is_supported() {
                continue;
            }
            for (first, len) in [(0, BLOCK), (BLOCK, BLOCK), (2 * BLOCK, 37), (5, 3), (BLOCK + 9, 30), (0, 1)] {
                assert_rows_summed_in_order(kernel, p, first, len, |i| {
                    inc[off[i] as usize..off[i + 1] as usize].iter().map(|&e| e as usize).collect()
                });
            }
        }
    }

    /// Rows summed four or two at a time (and the last alone when their number is odd) give
    /// each row's sum in its own order, in every instruction set, from any first row, with wide
    /// (masked) and narrow entries.
    #[test]
    fn pair_sums_are_each_rows_sum_in_order() {
        let mut rng = crate::rng::Rng::new(11);
        let rows = 41;
        let mut off = vec![0u32];
        for _ in 0..rows {
            let len = (rng.uniform() * 11.0) as u32;
            off.push(off.last().unwrap() + len);
        }
        let slots = 64usize;
        let pf: Vec<[f64; 2]> = (0..slots).map(|_| [rng.uniform() - 0.5, 1e-3 * (rng.uniform() - 0.5)]).collect();
        let inc: Vec<u32> = (0..*off.last().unwrap()).map(|_| (rng.uniform() * 1e6) as u32).collect();
        let mask = (slots - 1) as u32;
        let narrow: Vec<u16> = inc.iter().map(|&e| (e & mask) as u16).collect();
        let wide = PairSums {
            off: &off,
            inc: Entries::Wide { inc: &inc, mask },
            pf: &pf,
        };
        let narrow = PairSums {
            inc: Entries::Narrow(&narrow),
            ..wide
        };
        for (kernel, p) in [Kernel::Portable, Kernel::Avx2, Kernel::Avx512]
            .into_iter()
            .flat_map(|k| [(k, wide), (k, narrow)])
        {
            if !kernel.is_supported() {
                continue;
            }
            // (Four rows at a time, then two, then one: every remainder.)
            for (first, len) in [(0, rows), (3, 1), (5, 2), (1, 3), (7, 9), (2, 6), (11, 7), (0, 40)] {
                assert_rows_summed_in_order(kernel, p, first, len, |i| {
                    inc[off[i] as usize..off[i + 1] as usize].iter().map(|&e| (e & mask) as usize).collect()
                });
            }
        }
    }
}
