//! The default time step from the Hertz contact time, and the stability check.
//!
//! A Hertz contact of overlap `d` has the tangent stiffness `k = dF/dd = (3/2) K_n sqrt(R_eff d)`;
//! linearized, two disks in contact oscillate at `w = sqrt(k / m_eff)` and the contact lasts
//! half a period, `t_c = pi / w`. The default time step is `t_c / 50` with `t_c` evaluated at the
//! mean overlap, mean `R_eff` and mean `m_eff` of the disk–disk contacts of the state.
//!
//! Stability: velocity Verlet is stable for `dt w_max < 2`. `w_max^2` is bounded above by the
//! Gershgorin bound of `M^(-1/2) K M^(-1/2)`: `max_i [sum_j k_ij (1/m_i + 1/sqrt(m_i m_j)) +
//! sum_walls k_iw / m_i]`. The damping rates (`m_eff gamma_n sqrt(R_eff d)` per contact, `nu`)
//! are bounded the same way and must satisfy `dt eta_max < 2`. A `dt` beyond either is rejected.

use crate::contact::{WallGeometry, disk_wall_geometry, wall_curvature};
use crate::error::{Result, SimError, Wall};
use crate::neighbor::NeighborList;
use crate::params::SimParams;
use crate::state::State;
use serde::{Deserialize, Serialize};

/// Contact-time figures of a state.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ContactTime {
    /// Number of disk–disk contacts used.
    pub contacts: usize,
    /// Mean disk–disk overlap \[length\].
    pub mean_overlap: f64,
    /// Linearized Hertz contact duration `t_c = pi sqrt(m_eff / k)` at the mean overlap \[time\].
    pub t_contact: f64,
    /// Suggested time step `t_c / 50` \[time\].
    pub dt_default: f64,
    /// Largest stable time step `2 / max(w_max, eta_max)` from the Gershgorin bounds \[time\].
    pub dt_limit: f64,
}

/// Ratio of the contact time to the default time step.
pub const STEPS_PER_CONTACT: f64 = 50.0;

/// Contact time, default and largest stable time step of the state `st` under `p`, its
/// contacts found through the neighbour lists `nl` (as last built). With no disk–disk contact
/// the figures use a reference overlap of 1% of the mean radius. (The public form, on a
/// simulation, is [`crate::contact_time`].)
pub(crate) fn contact_time_of(st: &State, p: &SimParams, nl: &NeighborList) -> ContactTime {
    let n = st.len();
    let (mut count, mut sum_d, mut sum_reff, mut sum_meff) = (0usize, 0.0, 0.0, 0.0);
    let mut stiff = vec![0.0f64; n];
    let mut damp = vec![0.0f64; n];
    for i in 0..n {
        for j in nl.row(i) {
            let dx = st.x(i) - st.x(j);
            let dy = st.y(i) - st.y(j);
            let (ri, rj) = (st.radius[i], st.radius[j]);
            let d = ri + rj - (dx * dx + dy * dy).sqrt();
            if d <= 0.0 {
                continue;
            }
            let reff = ri * rj / (ri + rj);
            let (mi, mj) = (st.mass(i), st.mass(j));
            let meff = mi * mj / (mi + mj);
            let k = 1.5 * p.kn * (reff * d).sqrt();
            let c = meff * p.gamma_n * (reff * d).sqrt();
            let w = 1.0 / mi + 1.0 / (mi * mj).sqrt();
            stiff[i] += k * w;
            damp[i] += c * w;
            if i < j {
                count += 1;
                sum_d += d;
                sum_reff += reff;
                sum_meff += meff;
            }
        }
    }
    for (wall, list, radius) in [(Wall::Inner, &nl.inner, st.r_in), (Wall::Outer, &nl.outer, st.r_out)] {
        let rwall = wall_curvature(p.wall_model, wall, radius);
        for &i in list {
            let i = i as usize;
            let ri = st.radius[i];
            if let WallGeometry::Contact { delta, .. } = disk_wall_geometry(wall, st.x(i), st.y(i), ri, radius) {
                let reff = ri * rwall / (rwall + ri);
                let d = ri - delta;
                stiff[i] += 1.5 * p.kn * (reff * d).sqrt() / st.mass(i);
                damp[i] += p.gamma_n * (reff * d).sqrt();
            }
        }
    }
    let w2_max = stiff.iter().copied().fold(0.0, f64::max);
    let eta_max = (0..n).map(|i| damp[i] + p.nu / st.mass(i)).fold(0.0, f64::max);
    let (mean_d, reff, meff) = if count > 0 {
        let c = count as f64;
        (sum_d / c, sum_reff / c, sum_meff / c)
    } else {
        let rmean = st.radius.iter().sum::<f64>() / n as f64;
        let mmean = st.masses().sum::<f64>() / n as f64;
        (0.01 * rmean, 0.5 * rmean, 0.5 * mmean)
    };
    let k = 1.5 * p.kn * (reff * mean_d).sqrt();
    let t_contact = std::f64::consts::PI * (meff / k).sqrt();
    let rate = w2_max.sqrt().max(eta_max);
    let dt_limit = if rate > 0.0 { 2.0 / rate } else { f64::INFINITY };
    ContactTime {
        contacts: count,
        mean_overlap: mean_d,
        t_contact,
        dt_default: t_contact / STEPS_PER_CONTACT,
        dt_limit,
    }
}

/// Rejects a `dt` that is not finite and positive or beyond the stability limit of the state
/// ([`contact_time_of`]).
pub(crate) fn check_time_step_of(st: &State, p: &SimParams, nl: &NeighborList, dt: f64) -> Result<()> {
    if !dt.is_finite() {
        return Err(SimError::NonFinite { name: "dt", value: dt });
    }
    let ct = contact_time_of(st, p, nl);
    if dt <= 0.0 {
        return Err(SimError::BadParam {
            name: "dt",
            value: dt,
            valid: "must be > 0",
        });
    }
    // With no contact at all, a step larger than the contact time at the reference overlap
    // would let disks tunnel into each other.
    let limit = if ct.contacts == 0 { ct.dt_limit.min(ct.t_contact) } else { ct.dt_limit };
    if dt >= limit {
        return Err(SimError::UnstableTimeStep {
            dt,
            limit,
            suggested: ct.dt_default,
            reason: "velocity Verlet needs dt * max(w_max, damping rate) < 2 (Gershgorin bound over contacts)",
        });
    }
    Ok(())
}
