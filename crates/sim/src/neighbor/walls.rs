//! The wall candidates of a build: the disks that may touch either wall before the next
//! rebuild.

use crate::state::State;

/// The wall candidates of a build (storage indices, each wall's sorted by id, and all of
/// them in storage order as indices into `inner` followed by `outer`) and its reference
/// positions.
pub(super) struct WallLists {
    pub(super) inner: Vec<u32>,
    pub(super) outer: Vec<u32>,
    pub(super) by_index: Vec<u32>,
    pub(super) x0: Vec<f64>,
    pub(super) y0: Vec<f64>,
}

impl WallLists {
    /// From the state, for a list of skin `skin`.
    pub(super) fn fill(&mut self, state: &State, skin: f64) {
        self.inner.clear();
        self.outer.clear();
        for i in 0..state.len() {
            let [x, y, _, _] = state.pv[i].0;
            let dist = (x * x + y * y).sqrt();
            let reach = state.radius[i] + skin;
            if dist < state.r_in + reach {
                self.inner.push(i as u32);
            }
            if dist > state.r_out - reach {
                self.outer.push(i as u32);
            }
        }
        let ids = &state.id;
        self.inner.sort_unstable_by_key(|&i| ids[i as usize]);
        self.outer.sort_unstable_by_key(|&i| ids[i as usize]);
        self.by_index.clear();
        self.by_index.extend(0..(self.inner.len() + self.outer.len()) as u32);
        let (inner, outer) = (&self.inner, &self.outer);
        self.by_index.sort_unstable_by_key(|&c| (wall_candidate(inner, outer, c), c));
        self.x0.clear();
        self.x0.extend(state.xs());
        self.y0.clear();
        self.y0.extend(state.ys());
    }
}

/// The storage index of wall candidate `c` of `inner` followed by `outer`.
pub(crate) fn wall_candidate(inner: &[u32], outer: &[u32], c: u32) -> u32 {
    let c = c as usize;
    if c < inner.len() { inner[c] } else { outer[c - inner.len()] }
}
