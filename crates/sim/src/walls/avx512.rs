//! The disk–wall forces of one wall's candidates, 8 at a time with AVX-512: per lane the IEEE
//! operations of [`disk_wall_geometry`] and [`hertz_disk_wall`] in their order (no fused
//! multiply–add), so the same bits as the scalar loop, whose divisions and square roots the
//! vector unit takes 8 at a time.
//!
//! [`disk_wall_geometry`]: crate::contact::disk_wall_geometry
//! [`hertz_disk_wall`]: crate::contact::hertz_disk_wall

use super::load::WallLoad;
use super::side::WallSide;
use crate::contact::Coefficients;
use crate::error::Wall;
use crate::state::State;

/// The forces on the disks `candidates` from `side`, pushed to `out` in order (`None` apart)
/// and added to `load`, as the scalar loop of `Simulation::wall_forces` does; `false`, with
/// `out` and `load` as they were, when a candidate has crossed the wall (the scalar loop then
/// names it).
///
/// # Safety
/// The CPU has AVX-512F; the candidates index the state's disks.
#[target_feature(enable = "avx512f")]
pub(crate) unsafe fn wall_forces_avx512<const DAMPED: bool>(
    st: &State,
    candidates: &[u32],
    side: WallSide,
    c: &Coefficients,
    out: &mut Vec<Option<[f64; 2]>>,
    load: &mut WallLoad,
) -> bool {
    use std::arch::x86_64::*;
    let start = out.len();
    let mut sum = *load;
    let set = _mm512_set1_pd;
    let (rw, rwall, one, zero) = (set(side.radius), set(side.rwall), set(1.0), _mm512_setzero_pd());
    let (kn, gamma) = (set(c.kn), set(c.gamma_n));
    for group in candidates.chunks(8) {
        // The group's disks in columns; lanes past its end repeat its first disk (not kept).
        let disk = |t: usize| group[if t < group.len() { t } else { 0 }] as usize;
        // SAFETY: the records are 32-byte aligned `[x, y, vx, vy]`.
        let (x, y, vx, vy) = crate::kernel::transpose8(std::array::from_fn(|t| unsafe { _mm256_load_pd(st.pv[disk(t)].0.as_ptr()) }));
        let column = |v: &dyn Fn(usize) -> f64| _mm512_setr_pd(v(0), v(1), v(2), v(3), v(4), v(5), v(6), v(7));
        let ri = column(&|t| st.radius[disk(t)]);
        let m = match st.uniform_mass() {
            Some(m) => set(m),
            None => column(&|t| st.mass(disk(t))),
        };
        let r = _mm512_sqrt_pd(_mm512_add_pd(_mm512_mul_pd(x, x), _mm512_mul_pd(y, y)));
        let (crossed, delta) = match side.wall {
            Wall::Inner => (_mm512_cmp_pd_mask::<_CMP_LE_OQ>(r, rw), _mm512_sub_pd(r, rw)),
            Wall::Outer => (_mm512_cmp_pd_mask::<_CMP_GE_OQ>(r, rw), _mm512_sub_pd(rw, r)),
        };
        let valid: u8 = if group.len() == 8 { 0xff } else { (1 << group.len()) - 1 };
        if crossed & valid != 0 {
            out.truncate(start);
            return false;
        }
        let contact = _mm512_cmp_pd_mask::<_CMP_LT_OQ>(delta, ri) & valid;
        if contact == 0 {
            out.extend(std::iter::repeat_n(None, group.len()));
            continue;
        }
        let s = _mm512_sub_pd(one, _mm512_div_pd(rw, r));
        let (del0, del1) = (_mm512_mul_pd(x, s), _mm512_mul_pd(y, s));
        let (rhat0, rhat1) = (_mm512_div_pd(x, r), _mm512_div_pd(y, r));
        let (vw0, vw1) = match side.moving {
            Some(v) => (_mm512_mul_pd(set(v), rhat0), _mm512_mul_pd(set(v), rhat1)),
            None => (zero, zero),
        };
        let (vr0, vr1) = (_mm512_sub_pd(vx, vw0), _mm512_sub_pd(vy, vw1));
        // `hertz_disk_wall`.
        let rsq = _mm512_mul_pd(delta, delta);
        let rr = _mm512_sqrt_pd(rsq);
        let rinv = _mm512_div_pd(one, rr);
        let damp = if DAMPED {
            let rsqinv = _mm512_div_pd(one, rsq);
            let vnnr = _mm512_add_pd(_mm512_mul_pd(vr0, del0), _mm512_mul_pd(vr1, del1));
            _mm512_mul_pd(_mm512_mul_pd(_mm512_mul_pd(m, gamma), vnnr), rsqinv)
        } else {
            zero
        };
        let gap = _mm512_sub_pd(ri, rr);
        let mut ccel = _mm512_sub_pd(_mm512_mul_pd(_mm512_mul_pd(kn, gap), rinv), damp);
        let poly = _mm512_sqrt_pd(_mm512_div_pd(_mm512_mul_pd(_mm512_mul_pd(gap, ri), rwall), _mm512_add_pd(rwall, ri)));
        ccel = _mm512_mul_pd(ccel, poly);
        if c.limit_damping {
            ccel = _mm512_mask_mov_pd(ccel, _mm512_cmp_pd_mask::<_CMP_LT_OQ>(ccel, zero), zero);
        }
        let (fw0, fw1) = (_mm512_mul_pd(del0, ccel), _mm512_mul_pd(del1, ccel));
        let radial = _mm512_add_pd(_mm512_mul_pd(fw0, rhat0), _mm512_mul_pd(fw1, rhat1));
        let mut lanes = [[0.0f64; 8]; 3];
        for (l, v) in lanes.iter_mut().zip([fw0, fw1, radial]) {
            // SAFETY: eight lanes to eight values.
            unsafe { _mm512_storeu_pd(l.as_mut_ptr(), v) };
        }
        let [fx, fy, radial] = &lanes;
        for (t, ((&fwx, &fwy), &radial)) in fx.iter().zip(fy).zip(radial).enumerate().take(group.len()) {
            if contact >> t & 1 == 0 {
                out.push(None);
                continue;
            }
            out.push(Some([fwx, fwy]));
            sum.add_contact(side.wall, [fwx, fwy], radial);
        }
    }
    *load = sum;
    true
}
