//! The windows of pair forces a force pass computes into: sized, grown and kept between passes.

use crate::neighbor::ZERO_SLOTS;

/// At least `count` windows of `window` pair forces (two slots each, then
/// [`ZERO_SLOTS`], the first `-0.0`: [`NeighborList::zero_slot`]) in `rings`. Rings are
/// kept when fewer are needed (an evaluation with energy runs one slab, a sweep of several
/// steps runs a window per step), so that alternating passes never allocate.
pub(crate) fn ensure_rings(rings: &mut Vec<Vec<[f64; 2]>>, count: usize, window: usize) {
    if rings.len() < count {
        rings.resize_with(count, Vec::new);
    }
    for ring in &mut rings[..count] {
        resize_window(ring, 2 * window + ZERO_SLOTS, [0.0; 2]);
        ring[2 * window] = [-0.0; 2];
    }
}

/// The pairs a window of [`ensure_rings`] holds.
pub(crate) fn ring_pairs(ring: &[[f64; 2]]) -> usize {
    (ring.len() - ZERO_SLOTS) / 2
}

/// Resizes a window's memory to `len` ([`reserve_window`]).
pub(crate) fn resize_window<T: Clone>(v: &mut Vec<T>, len: usize, fill: T) {
    reserve_window(v, len);
    v.resize(len, fill);
}

/// Makes room for `len` values in a window's memory, growing it by a 32nd more than that
/// (not doubled, as `Vec` would: a window's length changes from build to build).
pub(crate) fn reserve_window<T>(v: &mut Vec<T>, len: usize) {
    if v.capacity() < len {
        v.reserve_exact(len + len / 32 - v.len());
    }
}
