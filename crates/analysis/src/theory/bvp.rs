//! Model (c): the exact solution of the boundary-value problem (docs/physics.md §8)
//! `chi^2 z'' + chi z' + (chi^2 q(chi) - 1) z = 0`, `q = kappa^2 + omega^2 + i gamma(chi) omega`,
//! `z(chi_in) = delta2 - i delta1`, `z(1) = 0`, with `gamma(chi) = gamma0 (chi/chi_in)^eps`.
//!
//! Method. With `s = ln chi` the equation is `z_ss = -a(s) z`, `a = chi^2 q(chi) - 1` (no
//! first-derivative term). One solution `w` with `w(s=0) = 0`, `w_s(0) = 1` spans the solutions
//! that vanish at `chi = 1`, so `z(chi) = d w(chi) / w(chi_in)`: a single shooting, no root
//! finding. `w` is integrated by classical RK4 on a grid whose nodes include every requested
//! `chi`; the grid is refined by halving, each pair of successive grids is Richardson-
//! extrapolated, `E = (16 r_2N - r_N) / 15` (`r = w / w(chi_in)`), and refinement stops when two
//! successive extrapolations differ by less than the tolerance relative to `max |r|`; the newer
//! extrapolation is returned (its error is smaller still, by about 2^5).

use crate::C64;
use crate::error::AnalysisError;
use crate::theory::params::ModelParams;

/// Accuracy controls of the BVP solver.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct BvpOptions {
    /// Relative tolerance on the profile (default 1e-9, a margin under the 1e-8 the analysis
    /// needs; the returned extrapolated value is typically far better).
    pub tol: f64,
    /// Largest total number of RK4 steps before giving up (default 2^22).
    pub max_steps: usize,
}

impl Default for BvpOptions {
    fn default() -> Self {
        Self { tol: 1e-9, max_steps: 1 << 22 }
    }
}

/// A converged BVP solution.
#[derive(Debug, Clone, PartialEq)]
pub struct BvpSolution {
    /// `z(chi)` at the requested points.
    pub z: Vec<C64>,
    /// Relative change between the last two extrapolations (an upper bound, in practice, of the
    /// returned values' error).
    pub error_estimate: f64,
    /// RK4 steps of the finest grid.
    pub steps: usize,
}

/// `a(s) = e^{2s} q(e^s) - 1`, evaluated with two exponentials.
struct Coefficient {
    real: f64,
    imag0: f64,
    eps: f64,
    ln_chi_in: f64,
}

impl Coefficient {
    fn new(p: &ModelParams) -> Self {
        Self {
            real: p.kappa * p.kappa + p.omega * p.omega,
            imag0: p.gamma0 * p.omega,
            eps: p.eps,
            ln_chi_in: p.chi_in.ln(),
        }
    }

    #[inline]
    fn at(&self, s: f64) -> C64 {
        let e2 = (2.0 * s).exp();
        let gam = (self.eps * (s - self.ln_chi_in)).exp();
        C64::new(e2 * self.real - 1.0, e2 * self.imag0 * gam)
    }
}

/// A path from `s = 0` through `nodes` (monotone away from 0), with `base[j]` RK4 steps on
/// segment `j` at the coarsest level.
struct Path {
    nodes: Vec<f64>,
    base: Vec<usize>,
}

impl Path {
    fn new(nodes: Vec<f64>, kmax: f64) -> Self {
        // 0.2 rad of phase per coarsest step: cheap first level; refinement does the rest.
        let mut prev = 0.0;
        let base = nodes
            .iter()
            .map(|&s| {
                // Capped so that a huge wave number cannot overflow the step counts: such a
                // path is refused by `solve` before it is integrated.
                let n = ((s - prev).abs() * kmax / 0.2).ceil().clamp(1.0, 1e15) as usize;
                prev = s;
                n
            })
            .collect();
        Self { nodes, base }
    }

    fn steps(&self, level: u32) -> usize {
        self.base.iter().map(|n| n.saturating_mul(1 << level)).fold(0, usize::saturating_add)
    }

    /// `w` at every node, and max |w| along the way.
    fn integrate(&self, a: &Coefficient, level: u32) -> (Vec<C64>, f64) {
        let mut w = C64::new(0.0, 0.0);
        let mut v = C64::new(1.0, 0.0);
        let mut s = 0.0;
        let mut a0 = a.at(0.0);
        let mut wmax = 0.0_f64;
        let mut out = Vec::with_capacity(self.nodes.len());
        for (&end, &n) in self.nodes.iter().zip(&self.base) {
            let n = n << level;
            let h = (end - s) / n as f64;
            let start = s;
            for k in 0..n {
                let s0 = start + h * k as f64;
                let s1 = if k + 1 == n { end } else { start + h * (k + 1) as f64 };
                let ah = a.at(s0 + 0.5 * h);
                let a1 = a.at(s1);
                let (k1w, k1v) = (v, -a0 * w);
                let (k2w, k2v) = (v + k1v * (0.5 * h), -ah * (w + k1w * (0.5 * h)));
                let (k3w, k3v) = (v + k2v * (0.5 * h), -ah * (w + k2w * (0.5 * h)));
                let (k4w, k4v) = (v + k3v * h, -a1 * (w + k3w * h));
                w += (k1w + (k2w + k3w) * 2.0 + k4w) * (h / 6.0);
                v += (k1v + (k2v + k3v) * 2.0 + k4v) * (h / 6.0);
                a0 = a1;
                wmax = wmax.max(w.norm());
            }
            s = end;
            out.push(w);
        }
        (out, wmax)
    }
}

/// Richardson extrapolation of two RK4 solutions, the second on a grid twice as fine.
fn extrapolate(coarse: &[Vec<C64>; 2], fine: &[Vec<C64>; 2]) -> [Vec<C64>; 2] {
    [0, 1].map(|k| coarse[k].iter().zip(&fine[k]).map(|(c, f)| (f * 16.0 - c) / 15.0).collect())
}

/// Solves the BVP and returns `z` at each `chi` (each finite and > 0; points outside
/// `[chi_in, 1]` are integrated the same way).
pub fn solve(p: &ModelParams, chi: &[f64], opts: &BvpOptions) -> Result<BvpSolution, AnalysisError> {
    if !(opts.tol > 0.0) {
        return Err(AnalysisError::InvalidParameter {
            name: "tol",
            value: opts.tol,
            reason: "must be > 0",
        });
    }
    let a = Coefficient::new(p);
    let s_in = p.chi_in.ln();
    let mut down: Vec<f64> = chi.iter().map(|c| c.ln()).filter(|&s| s < 0.0).collect();
    down.push(s_in);
    down.sort_by(|x, y| y.total_cmp(x));
    down.dedup();
    let mut up: Vec<f64> = chi.iter().map(|c| c.ln()).filter(|&s| s > 0.0).collect();
    up.sort_by(f64::total_cmp);
    up.dedup();
    // Largest local wave number sqrt|a| over the path (|a| is monotone between nodes for the
    // parameter ranges of interest; the refinement check guards the rest).
    let kmax = down
        .iter()
        .chain(&up)
        .chain(std::iter::once(&0.0))
        .map(|&s| a.at(s).norm().sqrt())
        .fold(1.0, f64::max);
    let paths = [Path::new(down, kmax), Path::new(up, kmax)];
    // The first estimate integrates levels 0 to 2; a wave number that needs more than
    // max_steps for them (kappa of 1e6 and more, which a fit may try) cannot be resolved.
    let first = paths[0].steps(2).saturating_add(paths[1].steps(2));
    if first > opts.max_steps {
        return Err(AnalysisError::BvpNotConverged {
            estimate: f64::NAN,
            tol: opts.tol,
            steps: first,
        });
    }

    let ratios = |level: u32| -> Result<[Vec<C64>; 2], AnalysisError> {
        let (wd, wmax) = paths[0].integrate(&a, level);
        let (wu, _) = paths[1].integrate(&a, level);
        let idx = paths[0].nodes.iter().position(|&s| s == s_in).unwrap_or(0);
        let w_in = wd[idx];
        let relative = w_in.norm() / wmax.max(f64::MIN_POSITIVE);
        if !(relative > 1e-10) {
            return Err(AnalysisError::Resonant { relative });
        }
        Ok([wd.iter().map(|w| w / w_in).collect(), wu.iter().map(|w| w / w_in).collect()])
    };

    // Level L has 2^L times the coarsest steps. E_L = (16 r_{L+1} - r_L) / 15 removes RK4's
    // h^4 error term; the change between successive E_L estimates the error of the older one
    // (the newer one, of order h^5, is more accurate still, by about 2^5).
    let mut r_cur = ratios(1)?;
    let mut e_prev = extrapolate(&ratios(0)?, &r_cur);
    let mut level = 1u32;
    loop {
        let steps = paths[0].steps(level + 1) + paths[1].steps(level + 1);
        let r_next = ratios(level + 1)?;
        let e_next = extrapolate(&r_cur, &r_next);
        let mut diff = 0.0_f64;
        let mut scale = 0.0_f64;
        for (c, f) in e_prev.iter().flatten().zip(e_next.iter().flatten()) {
            diff = diff.max((f - c).norm());
            scale = scale.max(f.norm());
        }
        let estimate = diff / scale;
        // A solution that overflows (a wave number so large that w grows past f64 across the
        // annulus) gives a NaN or infinite estimate that no refinement can cure: fail at once
        // instead of doubling the grid up to max_steps.
        if !estimate.is_finite() {
            return Err(AnalysisError::BvpNotConverged {
                estimate,
                tol: opts.tol,
                steps,
            });
        }
        if estimate <= opts.tol {
            let b = p.boundary();
            let lookup = |s: f64| -> C64 {
                if s == 0.0 {
                    return C64::new(0.0, 0.0);
                }
                let (k, nodes) = if s < 0.0 { (0, &paths[0].nodes) } else { (1, &paths[1].nodes) };
                let j = nodes.iter().position(|&x| x == s).unwrap_or(0);
                b * e_next[k][j]
            };
            let z = chi.iter().map(|c| lookup(c.ln())).collect();
            return Ok(BvpSolution {
                z,
                error_estimate: estimate,
                steps,
            });
        }
        if 2 * steps > opts.max_steps {
            return Err(AnalysisError::BvpNotConverged {
                estimate,
                tol: opts.tol,
                steps,
            });
        }
        r_cur = r_next;
        e_prev = e_next;
        level += 1;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A fit that tried a huge kappa made the coarsest grid `|ds| kmax / 0.2` steps long
    /// (saturating to usize::MAX for kappa ~ 1e300): an integration that never ended. Such a
    /// wave number now fails before anything is integrated.
    #[test]
    fn a_huge_wave_number_fails_at_once_instead_of_integrating_forever() {
        let p = ModelParams {
            omega: 2.0,
            kappa: 1e12,
            gamma0: 0.5,
            eps: 0.5,
            chi_in: 0.2,
            delta1: 1e-3,
            delta2: 0.0,
        };
        match solve(&p, &[0.5, 1.0], &BvpOptions::default()) {
            Err(AnalysisError::BvpNotConverged { estimate, steps, .. }) => {
                assert!(!estimate.is_finite(), "estimate {estimate}");
                assert!(steps > BvpOptions::default().max_steps, "{steps} steps");
            }
            other => panic!("expected a quick failure, got {other:?}"),
        }
    }
}
