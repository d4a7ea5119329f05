//! An equilibrium's positions in disk-id order with its rattlers (the reference every later
//! configuration of a task is measured against), and the configuration a period's end is
//! compared with (the stroboscopic record).

use kappa_analysis::{ACTIVITY_THRESHOLD_RADII, PlasticActivity, plastic_activity};
use kappa_sim::{SimError, Simulation, State};
use serde::{Deserialize, Serialize};

use crate::records::StroboscopicRecord;

/// Positions of an equilibrium, sorted by disk id, with its rattlers marked.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Positions {
    /// Disk ids, increasing.
    pub id: Vec<u64>,
    /// x \[length\].
    pub x: Vec<f64>,
    /// y \[length\].
    pub y: Vec<f64>,
    /// Rattlers of the equilibrium: disks left with fewer than 3 contacts (walls included)
    /// once the other rattlers are removed, repeatedly. They are held by nothing, so a
    /// minimization may leave them anywhere in their cage; distances between equilibria are
    /// taken over the other disks.
    pub rattler: Vec<bool>,
}

impl Positions {
    pub(crate) fn of(sim: &mut Simulation) -> Result<Self, SimError> {
        let contacts = sim.contacts()?;
        let st = sim.state();
        let n = st.len();
        // Rattlers by repeated removal, on storage indices.
        let (rattler, _) = contacts.rattlers();
        let mut order: Vec<usize> = (0..n).collect();
        order.sort_by_key(|&i| st.id[i]);
        Ok(Self {
            id: order.iter().map(|&i| st.id[i]).collect(),
            x: order.iter().map(|&i| st.x(i)).collect(),
            y: order.iter().map(|&i| st.y(i)).collect(),
            rattler: order.iter().map(|&i| rattler[i]).collect(),
        })
    }

    /// Largest and root-mean-square distance of `state`'s disks from these positions, over
    /// the disks that are not rattlers here.
    pub(crate) fn distance(&self, state: &State) -> (f64, f64) {
        let (dx, dy, _) = self.deltas(state);
        self.max_rms(&dx, &dy)
    }

    /// The plastic activity of `state` against these positions, over the disks that are not
    /// rattlers here, counted beyond a tenth of the smallest radius (`None` if there is no
    /// such disk or a position is not finite: the distances above still say it).
    pub(crate) fn activity(&self, state: &State) -> Option<PlasticActivity> {
        let (dx, dy, small) = self.deltas(state);
        self.moves(&dx, &dy, small)
    }

    /// The stroboscopic record of the configuration `(x, y)` (in these positions' order)
    /// against `earlier`, one period before it, over the disks that are not rattlers here;
    /// moves are counted beyond a tenth of `small`.
    pub(crate) fn stroboscopic(&self, earlier: &Strobe, x: &[f64], y: &[f64], small: f64, period: u32, measure_step: u64) -> StroboscopicRecord {
        let dx: Vec<f64> = x.iter().zip(&earlier.x).map(|(a, b)| a - b).collect();
        let dy: Vec<f64> = y.iter().zip(&earlier.y).map(|(a, b)| a - b).collect();
        let (max_distance, rms_distance) = self.max_rms(&dx, &dy);
        StroboscopicRecord {
            period,
            measure_step,
            max_distance,
            rms_distance,
            activity: self.moves(&dx, &dy, small),
        }
    }

    /// `state`'s displacements from these positions, in their order, and its smallest radius.
    fn deltas(&self, state: &State) -> (Vec<f64>, Vec<f64>, f64) {
        let rows = state.sorted_by_id();
        let small = rows.iter().map(|r| r.radius).fold(f64::INFINITY, f64::min);
        let dx = rows.iter().zip(&self.x).map(|(r, x)| r.x - x).collect();
        let dy = rows.iter().zip(&self.y).map(|(r, y)| r.y - y).collect();
        (dx, dy, small)
    }

    /// Largest and root-mean-square length of the displacements `(dx, dy)` of the disks that
    /// are not rattlers here.
    fn max_rms(&self, dx: &[f64], dy: &[f64]) -> (f64, f64) {
        let (mut max, mut sum, mut count) = (0.0f64, 0.0, 0usize);
        for i in (0..dx.len()).filter(|&i| !self.rattler[i]) {
            let d2 = dx[i] * dx[i] + dy[i] * dy[i];
            max = max.max(d2);
            sum += d2;
            count += 1;
        }
        (max.sqrt(), (sum / count.max(1) as f64).sqrt())
    }

    /// The plastic activity of the displacements `(dx, dy)`, rattlers here left out, counted
    /// beyond a tenth of `small`.
    fn moves(&self, dx: &[f64], dy: &[f64], small: f64) -> Option<PlasticActivity> {
        let keep: Vec<bool> = self.rattler.iter().map(|r| !r).collect();
        plastic_activity(dx, dy, Some(&keep), ACTIVITY_THRESHOLD_RADII * small).ok()
    }
}

/// The configuration at the start of the current analysed period, in the reference's order
/// of disk ids: what the next period's end is compared with.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct Strobe {
    /// x \[length\].
    pub x: Vec<f64>,
    /// y \[length\].
    pub y: Vec<f64>,
}
