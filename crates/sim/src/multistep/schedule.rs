//! The inner wall's schedule of a run, asked of the caller once per step.

/// The inner wall's `(r_in, v_in)` by step, each asked of the caller once, kept from a
/// step on for a restart.
pub(crate) struct WallSchedule {
    /// The step of `values[0]`.
    pub(crate) first: u64,
    pub(crate) values: std::collections::VecDeque<(f64, f64)>,
}

impl WallSchedule {
    /// The wall at `step` (not before the first kept), asking `wall` for the steps up to it
    /// that it was not asked for yet, in order.
    pub(crate) fn get<F: FnMut(u64) -> (f64, f64)>(&mut self, step: u64, wall: &mut F) -> (f64, f64) {
        debug_assert!(step >= self.first);
        while self.first + (self.values.len() as u64) <= step {
            let k = self.first + self.values.len() as u64;
            self.values.push_back(wall(k));
        }
        self.values[(step - self.first) as usize]
    }

    /// Forgets the values before `step`.
    pub(crate) fn keep_from(&mut self, step: u64) {
        while self.first < step && !self.values.is_empty() {
            self.values.pop_front();
            self.first += 1;
        }
        self.first = self.first.max(step);
    }
}
