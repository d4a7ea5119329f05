//! Packing preparation: seeded random placement in the annulus at a dilute packing fraction,
//! minimization, then compression of the outer wall in small steps to the target `phi` with a
//! minimization after each, ending in a jammed packing in mechanical equilibrium.
//!
//! The schedule (defaults): random sequential placement without overlap at `phi = 0.4`
//! (positions uniform in the square, rejected outside the annulus: no trigonometry, portable
//! bits); one affine radial compression to `phi = 0.8`, below jamming; then steps of 0.01, each an
//! affine radial map of the disks from `(r_in, r_out)` to `(r_in, r_out')` followed by FIRE to
//! `max |F| < 1e-2` or 1000 iterations; finally FIRE to `max |F| < 1e-10` in rounds of at most
//! 5000 iterations. Between rounds, a disk held by one or two contacts of overlap below `1e-4 R`
//! is moved along its force out of contact: Hertz contacts have zero stiffness at zero overlap,
//! so FIRE alone approaches the equilibrium of such a caged rattler only as a power law.

use crate::error::{Result, SimError};
use crate::fire::{FireParams, FireReport, minimize};
use crate::params::SimParams;
use crate::rng::Rng;
use crate::simulation::Simulation;
use crate::state::State;
use serde::{Deserialize, Serialize};

/// Hexagonal close packing of equal disks, `pi / (2 sqrt 3)`: no packing fraction at or above it
/// is accepted.
pub const PHI_MAX: f64 = 0.906_899_682_117_108_9;

/// How to prepare a packing.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PackingParams {
    /// Number of disks N (paper 10_000).
    pub n: usize,
    /// Target packing fraction phi (paper 0.88); fixes `r_out` by [`outer_radius`].
    pub phi: f64,
    /// Seed of the placement RNG.
    pub seed: u64,
    /// Inner wall radius r0 \[length\] (default 4).
    pub r_in: f64,
    /// Small radius a \[length\] (default 0.5); half the disks.
    pub radius_small: f64,
    /// Large radius b \[length\] (default 0.7); the other half.
    pub radius_large: f64,
    /// Disk mass m \[mass\] (default 1).
    pub mass: f64,
    /// Packing fraction of the random placement (default 0.4).
    pub phi_start: f64,
    /// Packing fraction reached by the first compression step, in one go (default 0.8: below
    /// jamming, where the minimization only removes the overlaps the step made).
    pub phi_jump: f64,
    /// Packing-fraction increment of each later compression step (default 0.01).
    pub phi_step: f64,
    /// Force tolerance of the minimizations during compression \[force\] (default 1e-2).
    pub ftol_compress: f64,
    /// Force tolerance of the final minimization \[force\] (default 1e-10).
    pub ftol_final: f64,
    /// Iteration cap of each minimization during compression (default 1000): they need not
    /// converge, the final one does.
    pub compress_max_iter: u64,
    /// Iteration cap of the final minimization (default 1_000_000).
    pub final_max_iter: u64,
    /// FIRE initial step \[time\] (default 0: the simulation's `dt`); FIRE may grow it tenfold.
    pub fire_dt: f64,
}

impl PackingParams {
    /// Paper defaults for `n`, `phi`, `seed`.
    pub fn new(n: usize, phi: f64, seed: u64) -> Self {
        Self {
            n,
            phi,
            seed,
            r_in: 4.0,
            radius_small: 0.5,
            radius_large: 0.7,
            mass: 1.0,
            phi_start: 0.4,
            phi_jump: 0.8,
            phi_step: 0.01,
            ftol_compress: 1e-2,
            ftol_final: 1e-10,
            compress_max_iter: 1000,
            final_max_iter: 1_000_000,
            fire_dt: 0.0,
        }
    }

    /// Checks every field.
    pub fn validate(&self) -> Result<()> {
        if self.n == 0 {
            return Err(SimError::NoDisks);
        }
        if !(self.phi.is_finite() && self.phi > 0.0 && self.phi < PHI_MAX) {
            return Err(SimError::UnreachablePhi { phi: self.phi, max: PHI_MAX });
        }
        for (name, value) in [
            ("r_in", self.r_in),
            ("radius_small", self.radius_small),
            ("radius_large", self.radius_large),
            ("mass", self.mass),
            ("phi_step", self.phi_step),
            ("ftol_compress", self.ftol_compress),
            ("ftol_final", self.ftol_final),
        ] {
            if !value.is_finite() {
                return Err(SimError::NonFinite { name, value });
            }
            if value <= 0.0 {
                return Err(SimError::BadParam {
                    name,
                    value,
                    valid: "must be > 0",
                });
            }
        }
        if !(self.phi_start > 0.0 && self.phi_start <= 0.5) {
            return Err(SimError::BadParam {
                name: "phi_start",
                value: self.phi_start,
                valid: "0 < phi_start <= 0.5 (random placement)",
            });
        }
        Ok(())
    }
}

/// `r_out = sqrt((a^2 + b^2) N / (2 phi) + r0^2)` (docs/physics.md §1).
pub fn outer_radius(n: usize, phi: f64, a: f64, b: f64, r0: f64) -> f64 {
    ((a * a + b * b) * n as f64 / (2.0 * phi) + r0 * r0).sqrt()
}

/// Contact statistics of a configuration.
///
/// Rattlers are found iteratively: a disk with fewer than 3 contacts (d + 1 in two dimensions,
/// counting wall contacts and contacts with disks not yet removed) is a rattler and removed; this
/// repeats until no disk is removed. The mean contact number is then the mean, over the other
/// disks, of their contacts with each other and with the walls.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ContactStats {
    pub disks: usize,
    /// Disk–disk contacts.
    pub pair_contacts: usize,
    /// Disks touching the inner / outer wall.
    pub inner_wall_contacts: usize,
    pub outer_wall_contacts: usize,
    /// Mean contacts per disk over all disks (each wall contact counted once).
    pub mean_contacts: f64,
    /// Number of rattlers.
    pub rattlers: usize,
    /// Mean contacts per disk over the non-rattlers, among non-rattlers and walls.
    pub mean_contacts_non_rattlers: f64,
    /// Contacts among non-rattlers (pairs plus wall contacts) over the `2 N_nr - 1` degrees of
    /// freedom they must block (the packing may rotate freely): >= 1 for a rigid packing.
    pub isostaticity: f64,
}

/// Contact statistics of the simulation's current positions.
pub fn contact_stats(sim: &mut Simulation) -> Result<ContactStats> {
    let c = sim.contacts()?;
    let n = c.per_disk.len();
    let (rattler, count) = c.rattlers();
    let n_r = rattler.iter().filter(|&&r| r).count();
    let n_nr = n - n_r;
    let total: u64 = c.per_disk.iter().map(|&k| k as u64).sum();
    let nr_sum: u64 = (0..n).filter(|&i| !rattler[i]).map(|i| count[i] as u64).sum();
    let nr_wall: u64 = (0..n).filter(|&i| !rattler[i]).map(|i| c.wall[i] as u64).sum();
    let nr_pairs = (nr_sum - nr_wall) / 2;
    let (inner, outer) = {
        let st = sim.state();
        let mut inner = 0;
        let mut outer = 0;
        for i in 0..n {
            if c.wall[i] > 0 {
                let d = (st.x(i) * st.x(i) + st.y(i) * st.y(i)).sqrt();
                if d - st.r_in < st.r_out - d { inner += 1 } else { outer += 1 }
            }
        }
        (inner, outer)
    };
    Ok(ContactStats {
        disks: n,
        pair_contacts: c.pairs.len(),
        inner_wall_contacts: inner,
        outer_wall_contacts: outer,
        mean_contacts: total as f64 / n as f64,
        rattlers: n_r,
        mean_contacts_non_rattlers: if n_nr > 0 { nr_sum as f64 / n_nr as f64 } else { 0.0 },
        isostaticity: if n_nr > 0 { (nr_pairs + nr_wall) as f64 / (2 * n_nr - 1) as f64 } else { 0.0 },
    })
}

/// What packing preparation did.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PackingReport {
    pub n: usize,
    pub phi: f64,
    pub r_in: f64,
    pub r_out: f64,
    pub seed: u64,
    /// Number of compression steps (each followed by a minimization).
    pub compression_steps: usize,
    /// FIRE iterations summed over all minimizations.
    pub fire_iterations: u64,
    /// The final minimization.
    pub final_fire: FireReport,
    pub contacts: ContactStats,
}

/// Random sequential placement of `n` disks, 50:50 small and large (alternating in id order),
/// without overlap, at packing fraction `phi_start` with the given inner radius.
fn random_placement(p: &PackingParams, phi0: f64) -> Result<State> {
    let n = p.n;
    let r_out = outer_radius(n, phi0, p.radius_small, p.radius_large, p.r_in);
    let rmax = p.radius_small.max(p.radius_large);
    let cell = 2.0 * rmax;
    let nc = ((2.0 * r_out / cell).ceil() as usize).max(1);
    let mut grid: Vec<Vec<u32>> = vec![Vec::new(); nc * nc];
    let mut rng = Rng::new(p.seed);
    let (mut x, mut y, mut radius) = (Vec::with_capacity(n), Vec::with_capacity(n), Vec::with_capacity(n));
    let max_attempts = 10_000u64 * n as u64;
    let mut attempts = 0u64;
    for k in 0..n {
        let r = if k % 2 == 0 { p.radius_small } else { p.radius_large };
        loop {
            attempts += 1;
            if attempts > max_attempts {
                return Err(SimError::PlacementFailed {
                    placed: k,
                    n,
                    phi: phi0,
                    attempts,
                });
            }
            // Uniform in the square, rejected outside the annulus: no trigonometry, so the same
            // bits on every platform.
            let px = (2.0 * rng.uniform() - 1.0) * r_out;
            let py = (2.0 * rng.uniform() - 1.0) * r_out;
            let d = (px * px + py * py).sqrt();
            if d <= p.r_in + r || d >= r_out - r {
                continue;
            }
            let cx = (((px + r_out) / cell) as usize).min(nc - 1);
            let cy = (((py + r_out) / cell) as usize).min(nc - 1);
            let mut free = true;
            'scan: for gy in cy.saturating_sub(1)..=(cy + 1).min(nc - 1) {
                for gx in cx.saturating_sub(1)..=(cx + 1).min(nc - 1) {
                    for &j in &grid[gy * nc + gx] {
                        let j = j as usize;
                        let (dx, dy) = (px - x[j], py - y[j]);
                        let s = r + radius[j];
                        if dx * dx + dy * dy < s * s {
                            free = false;
                            break 'scan;
                        }
                    }
                }
            }
            if free {
                grid[cy * nc + cx].push(k as u32);
                x.push(px);
                y.push(py);
                radius.push(r);
                break;
            }
        }
    }
    State::at_rest(x, y, radius, vec![p.mass; n], p.r_in, r_out)
}

/// Maps every disk's radial coordinate affinely from `(r_in, r_old)` to `(r_in, r_new)` and
/// moves the outer wall to `r_new`.
fn compress_affine(st: &mut State, r_new: f64) {
    let r_in = st.r_in;
    let s = (r_new - r_in) / (st.r_out - r_in);
    for i in 0..st.len() {
        let [x, y] = st.position(i);
        let d = (x * x + y * y).sqrt();
        let k = (r_in + (d - r_in) * s) / d;
        st.set_position(i, [x * k, y * k]);
    }
    st.r_out = r_new;
}

/// Moves every disk with one or two contacts, all of overlap below `1e-4 R`, along its force
/// until it touches nothing (at most 0.1 away); returns how many moved. Stored forces are stale
/// afterwards.
fn free_weak_rattlers(sim: &mut Simulation) -> Result<usize> {
    sim.compute_forces(crate::simulation::ForceMode::Conservative)?;
    let contacts = sim.contacts()?;
    let mut moved = 0;
    let n = sim.state.len();
    for i in 0..n {
        let k = contacts.per_disk[i];
        if k == 0 || k > 2 {
            continue;
        }
        let st = &sim.state;
        let (fx, fy) = (st.fx[i], st.fy[i]);
        let f = (fx * fx + fy * fy).sqrt();
        if f == 0.0 {
            continue;
        }
        let ri = st.radius[i];
        let row: Vec<usize> = sim.nl.row(i).collect();
        // Largest overlap of disk i at position (x, y), walls included (negative: free).
        let overlap_at = |x: f64, y: f64| {
            let mut worst = f64::NEG_INFINITY;
            for &j in &row {
                let d = ri + st.radius[j] - ((x - st.x(j)).powi(2) + (y - st.y(j)).powi(2)).sqrt();
                worst = worst.max(d);
            }
            let r = (x * x + y * y).sqrt();
            worst.max(ri - (r - st.r_in)).max(ri - (st.r_out - r))
        };
        if overlap_at(st.x(i), st.y(i)) > 1e-4 * ri {
            continue;
        }
        let (ux, uy) = (fx / f, fy / f);
        let mut s = 1e-7;
        while s <= 0.1 {
            let (x, y) = (st.x(i) + s * ux, st.y(i) + s * uy);
            if overlap_at(x, y) < 0.0 {
                sim.state.set_position(i, [x, y]);
                moved += 1;
                break;
            }
            s *= 2.0;
        }
    }
    sim.nl.invalidate();
    Ok(moved)
}

/// Prepares a jammed packing: random placement at `phi_start`, minimization, then compression
/// steps to `phi`, minimizing after each. `sim_params` gives the force field (only its elastic
/// part acts in minimization) and the time step FIRE starts from.
pub fn prepare_packing(p: &PackingParams, sim_params: &SimParams) -> Result<(State, PackingReport)> {
    p.validate()?;
    sim_params.validate()?;
    let phi0 = p.phi_start.min(p.phi);
    let start = random_placement(p, phi0)?;
    let mut sim = Simulation::new(start, sim_params.clone())?;
    let mut fire = FireParams {
        ftol: p.ftol_compress,
        dt_init: p.fire_dt,
        max_iter: p.compress_max_iter,
        ..FireParams::default()
    };
    let mut iterations = minimize(&mut sim, &fire)?.iterations;
    let target = p.phi;
    let mut phi = phi0;
    let mut steps = 0usize;
    let mut first = true;
    while phi < target {
        phi = if first && p.phi_jump > phi {
            p.phi_jump.min(target)
        } else {
            (phi + p.phi_step).min(target)
        };
        first = false;
        let r_new = outer_radius(p.n, phi, p.radius_small, p.radius_large, p.r_in);
        compress_affine(sim.state_mut(), r_new);
        let rep = minimize(&mut sim, &fire)?;
        iterations += rep.iterations;
        steps += 1;
    }
    // Final minimization in stages: a disk caged by fewer than 3 barely overlapping contacts
    // feels a vanishing force of vanishing stiffness (Hertz), and FIRE only creeps towards its
    // equilibrium; such disks are moved out of contact between the stages.
    // Rounds of at most 5000 iterations each, freeing such disks in between; then without cap.
    fire.ftol = p.ftol_final;
    let mut budget = p.final_max_iter;
    let mut round = 0;
    let final_fire = loop {
        fire.max_iter = if round < 7 { budget.min(5000) } else { budget };
        let rep = minimize(&mut sim, &fire)?;
        iterations += rep.iterations;
        budget = budget.saturating_sub(rep.iterations);
        if rep.converged() || budget == 0 || round == 7 {
            break rep;
        }
        free_weak_rattlers(&mut sim)?;
        round += 1;
    };
    sim.state_mut().step = 0;
    let contacts = contact_stats(&mut sim)?;
    let state = sim.into_state();
    let report = PackingReport {
        n: p.n,
        phi: target,
        r_in: state.r_in,
        r_out: state.r_out,
        seed: p.seed,
        compression_steps: steps,
        fire_iterations: iterations,
        final_fire,
        contacts,
    };
    Ok((state, report))
}
