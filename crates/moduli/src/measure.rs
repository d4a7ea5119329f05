//! The measurement itself: relax, strain both ways, relax, difference the stresses.

use rand_chacha::ChaCha8Rng;
use rand_core::{RngCore, SeedableRng};
use serde::{Deserialize, Serialize};

use crate::ModuliError;
use crate::cell::CellGrid;
use crate::fire::{FireParams, minimize};
use crate::periodic::{Evaluation, PeriodicBox, PeriodicDisks, Stress};
use kappa_sim::Kernel;

/// 2D elastic moduli and the sound speed they give.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Moduli {
    /// Lamé coefficient `lambda` [force/length].
    pub lambda: f64,
    /// Shear modulus `mu = G` [force/length].
    pub mu: f64,
    /// 2D bulk modulus `K = lambda + mu` [force/length].
    pub bulk: f64,
    /// Pressure of the reference state [force/length].
    pub pressure: f64,
    /// Areal mass density `rho` [mass/length^2].
    pub density: f64,
    /// Dilatational speed `c_d = sqrt((lambda + 2 mu) / rho)` [length/time].
    pub c_d: f64,
    /// Relative difference of the simple-shear and pure-shear moduli (0 for an isotropic
    /// material; a measure of finite-size anisotropy).
    pub shear_anisotropy: f64,
}

impl Moduli {
    /// Builds the record from the Lamé coefficients.
    pub fn from_lame(lambda: f64, mu: f64, pressure: f64, density: f64, shear_anisotropy: f64) -> Self {
        Self {
            lambda,
            mu,
            bulk: lambda + mu,
            pressure,
            density,
            c_d: ((lambda + 2.0 * mu) / density).sqrt(),
            shear_anisotropy,
        }
    }

    /// The moduli from the stress responses per unit strain of the three modes (dilation
    /// `exx = eyy`, simple shear `x += g y`, pure shear `exx = -eyy`): `K` from the first, `mu`
    /// the mean of the two shears' (their spread is `shear_anisotropy`).
    pub fn from_modes(dilation: &Stress, simple: &Stress, pure: &Stress, pressure: f64, density: f64) -> Self {
        let bulk = (dilation.xx + dilation.yy) / 4.0;
        // Simple shear x += g y is eps_xy = g/2: d sigma_xy = 2 mu eps_xy = mu g.
        let mu_simple = simple.xy;
        let mu_pure = (pure.xx - pure.yy) / 4.0;
        let mu = 0.5 * (mu_simple + mu_pure);
        Self::from_lame(bulk - mu, mu, pressure, density, (mu_simple - mu_pure).abs() / mu.abs())
    }

    /// The characteristic time `t_c = r_out / c_d` \[time\] of an annulus of outer radius `r_out`.
    pub fn t_c(&self, r_out: f64) -> f64 {
        r_out / self.c_d
    }
}

/// Settings of the measurement.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct MeasureParams {
    /// Strain amplitude `e` (default 1e-5): small enough to stay linear, large enough that the
    /// stress change dwarfs the residual forces.
    pub strain: f64,
    /// FIRE force tolerance \[force\] (default 1e-9): the stress error it leaves, about
    /// `F_res / (a A)`, is some 1e-7 of the stress change of the default strain.
    pub force_tolerance: f64,
    /// FIRE iteration limit per relaxation (default 500 000).
    pub max_iterations: usize,
}

impl Default for MeasureParams {
    fn default() -> Self {
        Self {
            strain: 1e-5,
            force_tolerance: 1e-9,
            max_iterations: 500_000,
        }
    }
}

fn largest_stiffness(disks: &PeriodicDisks, grid: &mut CellGrid, ev: &mut Evaluation) -> Result<f64, ModuliError> {
    // Contact stiffness F' = (3/2) K_n sqrt(R_eff d): bound it by the largest contact count
    // times the stiffest contact, estimated from the current overlaps.
    disks.evaluate(grid, ev)?;
    let rmax = disks.radius.iter().copied().fold(0.0, f64::max);
    let zmax = ev.contacts.iter().copied().max().unwrap_or(0).max(1) as f64;
    let fmax = crate::fire::max_force(ev);
    // d from the largest force on one contact: F = K_n sqrt(R_eff) d^(3/2).
    let reff = rmax / 2.0;
    let d = (fmax.max(disks.kn * 1e-6) / (disks.kn * reff.sqrt())).powf(2.0 / 3.0).min(rmax);
    Ok(zmax * 1.5 * disks.kn * (reff * d).sqrt())
}

/// Relaxes `disks` to the force tolerance, or says where it stopped.
fn relax(disks: &mut PeriodicDisks, params: &MeasureParams, label: &'static str, grid: &mut CellGrid, ev: &mut Evaluation) -> Result<Stress, ModuliError> {
    let k = largest_stiffness(disks, grid, ev)?;
    let fire = FireParams::for_stiffness(params.force_tolerance, params.max_iterations, k);
    let report = minimize(disks, &fire, grid, ev)?;
    if !report.converged {
        return Err(ModuliError::NotRelaxed {
            strain: label,
            iterations: report.iterations,
            max_force: report.max_force,
            tolerance: params.force_tolerance,
        });
    }
    Ok(ev.stress)
}

/// Largest relative difference of the forward and backward differences of a mode accepted as
/// a linear response.
const LINEARITY_TOLERANCE: f64 = 0.05;

/// Strains tried per mode, as fractions of [`MeasureParams::strain`].
const STRAIN_REDUCTIONS: [f64; 3] = [1.0, 0.1, 0.01];

/// A strain mode of the measurement and the stress combination it probes.
#[derive(Debug, Clone, Copy)]
enum Mode {
    /// `exx = eyy = e`: `d(sxx + syy) = 4 K e`.
    Dilation,
    /// `x += e y`: `d sxy = mu e`.
    SimpleShear,
    /// `exx = -eyy = e`: `d(sxx - syy) = 4 mu e`.
    PureShear,
}

impl Mode {
    fn labels(self) -> (&'static str, &'static str) {
        match self {
            Self::Dilation => ("dilation+", "dilation-"),
            Self::SimpleShear => ("simple shear+", "simple shear-"),
            Self::PureShear => ("pure shear+", "pure shear-"),
        }
    }

    fn name(self) -> &'static str {
        match self {
            Self::Dilation => "dilation",
            Self::SimpleShear => "simple shear",
            Self::PureShear => "pure shear",
        }
    }

    /// The probed combination of `a - b`.
    fn project(self, a: &Stress, b: &Stress) -> f64 {
        match self {
            Self::Dilation => (a.xx - b.xx) + (a.yy - b.yy),
            Self::SimpleShear => a.xy - b.xy,
            Self::PureShear => (a.xx - b.xx) - (a.yy - b.yy),
        }
    }
}

/// Measures `lambda`, `mu` of the material in `disks` (relaxed in place first), with the
/// widest pair [`Kernel`] of this CPU.
pub fn measure_moduli(disks: &mut PeriodicDisks, params: &MeasureParams) -> Result<Moduli, ModuliError> {
    measure_moduli_with_kernel(disks, params, Kernel::detect())
}

/// [`measure_moduli`] with the pair forces computed by `kernel`: the same bits whichever (a
/// kernel this CPU lacks falls back to the portable one); tests compare them.
pub fn measure_moduli_with_kernel(disks: &mut PeriodicDisks, params: &MeasureParams, kernel: Kernel) -> Result<Moduli, ModuliError> {
    let e = params.strain;
    if !(e.is_finite() && e > 0.0 && e < 0.01) {
        return Err(ModuliError::InvalidParameter {
            field: "strain",
            value: e.to_string(),
            expected: "a number in (0, 0.01)".into(),
        });
    }
    let mut grid = CellGrid::with_kernel(kernel);
    let mut ev = Evaluation::default();
    let reference = relax(disks, params, "reference", &mut grid, &mut ev)?;
    // Each mode is strained both ways and relaxed. A rearrangement under one sign (a plastic
    // event: likely at strains of 1e-5 in a few thousand disks) makes the forward and backward
    // differences disagree and can even make a modulus negative; such a response is measured
    // again at a tenth of the strain, and refused if no strain gives a linear one.
    let mut response = |exx: f64, exy: f64, eyy: f64, mode: Mode| -> Result<Stress, ModuliError> {
        let mut last = (0.0, 0.0, e);
        for reduction in STRAIN_REDUCTIONS {
            let ek = e * reduction;
            let mut s = [Stress::default(); 2];
            for (k, (sign, label)) in [(1.0, mode.labels().0), (-1.0, mode.labels().1)].into_iter().enumerate() {
                let mut strained = disks.clone();
                strained.deform(sign * ek * exx, sign * ek * exy, sign * ek * eyy);
                s[k] = relax(&mut strained, params, label, &mut grid, &mut ev)?;
            }
            let central = Stress {
                xx: (s[0].xx - s[1].xx) / (2.0 * ek),
                yy: (s[0].yy - s[1].yy) / (2.0 * ek),
                xy: (s[0].xy - s[1].xy) / (2.0 * ek),
            };
            let forward = mode.project(&s[0], &reference) / ek;
            let backward = mode.project(&reference, &s[1]) / ek;
            let c = mode.project(&central, &Stress::default());
            if c > 0.0 && (forward - backward).abs() <= LINEARITY_TOLERANCE * c {
                return Ok(central);
            }
            last = (forward, backward, ek);
        }
        Err(ModuliError::NotLinear {
            mode: mode.name(),
            strain: last.2,
            forward: last.0,
            backward: last.1,
        })
    };
    let dilation = response(1.0, 0.0, 1.0, Mode::Dilation)?;
    let simple = response(0.0, 1.0, 0.0, Mode::SimpleShear)?;
    let pure = response(1.0, 0.0, -1.0, Mode::PureShear)?;
    Ok(Moduli::from_modes(&dilation, &simple, &pure, reference.pressure(), disks.density()))
}

/// A random bidisperse packing in a square periodic box: `n` disks, half of radius `radii.0`
/// and half `radii.1` (the first `n/2` small), at packing fraction `phi`, not yet relaxed.
pub fn random_packing(n: usize, phi: f64, radii: (f64, f64), kn: f64, seed: u64) -> Result<PeriodicDisks, ModuliError> {
    if n < 2 {
        return Err(ModuliError::InvalidParameter {
            field: "n",
            value: n.to_string(),
            expected: "at least 2 disks".into(),
        });
    }
    if !(phi > 0.0 && phi < 0.95) {
        return Err(ModuliError::InvalidParameter {
            field: "phi",
            value: phi.to_string(),
            expected: "a packing fraction in (0, 0.95)".into(),
        });
    }
    if !(radii.0 > 0.0 && radii.1 > 0.0 && radii.0.is_finite() && radii.1.is_finite()) {
        return Err(ModuliError::InvalidParameter {
            field: "radii",
            value: format!("{radii:?}"),
            expected: "two finite radii > 0".into(),
        });
    }
    let radius: Vec<f64> = (0..n).map(|i| if i < n / 2 { radii.0 } else { radii.1 }).collect();
    let area: f64 = radius.iter().map(|r| std::f64::consts::PI * r * r).sum::<f64>() / phi;
    let side = area.sqrt();
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut unit = || (rng.next_u64() >> 11) as f64 / (1u64 << 53) as f64;
    let (mut x, mut y) = (Vec::with_capacity(n), Vec::with_capacity(n));
    for _ in 0..n {
        x.push(side * unit());
        y.push(side * unit());
    }
    Ok(PeriodicDisks {
        cell: PeriodicBox { lx: side, ly: side, xy: 0.0 },
        x,
        y,
        radius,
        kn,
    })
}
