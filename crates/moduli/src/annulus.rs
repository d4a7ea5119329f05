//! Moduli measured in the annulus itself: a small static extra inflation of the inner wall and
//! the incremental displacement and stress it causes (docs/physics.md §5, second method).
//!
//! # Method
//! From an equilibrium annulus (walls `r_in`, `r_out`, typically just after the protocol's
//! inflation `r_in = r0 + Delta`) the inner wall is moved to `r_in + epsilon` and the disks are
//! minimized again (FIRE, walls in place, conservative forces). The response is binned in
//! radial bands of the *reference* radius `R_i = |x_i^ref|` (material bands: the same disks in
//! both states), of equal width between `r_in` and `r_out`:
//! - `u_r`: the band mean of `u_i . x_i^ref / R_i`, `u_i = x_i - x_i^ref`, over the disks that
//!   are not rattlers (rattlers are held by nothing, so they may sit anywhere in their cage);
//! - the incremental stress `d sigma_rr`, `d sigma_tt`: minus the change of the band's contact
//!   virials (`kappa_sim::disk_virials`, wall contacts included, rotated to the polar frame of
//!   the reference position) over the band's reference area `pi (r_hi^2 - r_lo^2)`. All disks
//!   count here: a reference rattler carries no virial, but it may gain contacts.
//!
//! With [`Difference::Central`] (the default) the wall is moved both ways, to `r_in +/- epsilon`,
//! and the response is half the difference, which cancels the terms of second order in
//! `epsilon`; the half sum measures what does not scale linearly ([`AnnulusModuli::nonlinearity`]).
//!
//! # Sign conventions and the continuum solution
//! Stresses are tension positive, as in `kappa_sim::stress` (`sigma = -(1/A) sum W_i`): a
//! compressed packing has `sigma_rr, sigma_tt < 0` and pressure `P = -(sigma_rr + sigma_tt)/2`.
//! `u_r` is positive outward. In a homogeneous, isotropic 2D solid with Lamé coefficients
//! `lambda`, `mu` (force/length), the axisymmetric static displacement `u_r(r)` solves
//! `d/dr [(1/r) d(r u_r)/dr] = 0`, so `u_r = A r + B / r`, with strains
//! `e_rr = du_r/dr = A - B/r^2`, `e_tt = u_r/r = A + B/r^2`, `tr e = 2 A`, and Hooke's law
//! `sigma = lambda tr(e) I + 2 mu e` gives
//! - `sigma_rr = 2 (lambda + mu) A - 2 mu B / r^2`,
//! - `sigma_tt = 2 (lambda + mu) A + 2 mu B / r^2`,
//!
//! i.e. the mean stress `(sigma_rr + sigma_tt)/2 = 2 K A` with the 2D bulk modulus
//! `K = lambda + mu`, and the deviator `(sigma_tt - sigma_rr)/2 = 2 mu B / r^2`. The walls fix
//! `u_r(r_in) = epsilon`, `u_r(r_out) = 0`: `A = epsilon r_in / (r_in^2 - r_out^2) < 0` and
//! `B = -A r_out^2 > 0`, so inflating compresses (`sigma_rr` more negative) and
//! `tr e = 2A` is tiny next to the deviatoric strain `2B/r^2` except near `r_out`
//! (their ratio is `r^2 / r_out^2`): the shear modulus comes from the inner part of the
//! annulus, the bulk modulus from the outer part.
//!
//! # Fits
//! 1. [`fit_displacement`]: weighted least squares of the band means,
//!    `u_k = A <R>_k + B <1/R>_k` (band means of the disks' own `R`, `1/R`), weights
//!    `1/se_k^2` from the disk-to-disk scatter. `chi2` against `dof = bands - 2` measures how
//!    well `u_r` has the continuum form; it includes the non-affine, spatially correlated part
//!    of the displacement, so errors are scaled by `sqrt(chi2/dof)` when that exceeds 1.
//! 2. [`fit_moduli`]: with `A`, `B` from step 1, the band stresses give `K` and `mu`: the mean
//!    stress is fitted by a constant `2 K A`, the deviator by `2 mu B q_k` with the exact band
//!    average `q_k = <1/r^2> = 2 ln(r_hi/r_lo) / (r_hi^2 - r_lo^2)`. `lambda = K - mu`,
//!    `c_d = sqrt((lambda + 2 mu) / rho)` with `rho` the annulus' areal mass density.
//!
//! The stress that matches the periodic-box method's Birch coefficients (`crate::measure`) is
//! the Cauchy stress of the deformed band, virial over the *current* area. The band's area
//! grows by the factor `1 + 2A` to first order (exactly `2A` for `u_r = A r + B/r` between
//! material radii), so the Cauchy increment is the virial increment per reference area minus
//! `sigma^0 2A`, with `sigma^0` the band's reference stress; [`fit_moduli`] applies this (a
//! correction of order `P/K`, a few percent). Two effects of the pre-stress are left out, both
//! of relative order `|sigma^0| / K`: the anisotropy of the reference stress after inflation
//! and its radial gradient in the incremental equilibrium equation.
//!
//! [`fit_windows`] repeats both steps on consecutive windows of bands (the local `A_w`, `B_w`
//! give the local strains), which shows whether the stiffness varies with `r`, as it must if
//! the pressure does (Hertz contacts stiffen as `P^(1/3)`). Where `A_w` is poorly resolved (near
//! the inner wall) the local `K` has a large error; the error bars say so.

use serde::{Deserialize, Serialize};

use kappa_sim::{FireParams, FireReport, SimError, SimParams, Simulation, State, disk_virials, minimize};

use crate::ModuliError;

/// How the incremental response is formed from the perturbed equilibria.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum Difference {
    /// `r_in + epsilon` minus the reference (one extra minimization).
    Forward,
    /// Half of `(r_in + epsilon) - (r_in - epsilon)` (two minimizations; no second-order term).
    Central,
}

/// Settings of the annulus measurement.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct AnnulusParams {
    /// Extra inflation `epsilon` of the inner wall \[length\] (default 1e-3). Must be small
    /// against the disk radii and the overlaps' scale; check linearity with `epsilon/2`, `2 epsilon`.
    pub epsilon: f64,
    /// Number of equal-width radial bands between `r_in` and `r_out` (default 20, >= 3).
    pub bands: usize,
    /// Bands per window of the local fits [`fit_windows`] (default 4, >= 2).
    pub window_bands: usize,
    /// How the response is differenced (default [`Difference::Central`]).
    pub difference: Difference,
    /// FIRE of the reference and perturbed minimizations (default: kappa-sim's, `ftol` 1e-10
    /// \[force\], the packings' tolerance; contact-force increments are about 1e-3 at the default
    /// `epsilon`).
    pub fire: FireParams,
}

impl Default for AnnulusParams {
    fn default() -> Self {
        Self {
            epsilon: 1e-3,
            bands: 20,
            window_bands: 4,
            difference: Difference::Central,
            fire: FireParams::default(),
        }
    }
}

/// The annulus' static moduli in the terms of a periodic box's: the fit without the wall bands
/// when there is one, else the whole annulus' (what a sweep stores and `kappa moduli --json`
/// prints as `annulus`).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct AnnulusSummary {
    /// The inner wall's inflation `Delta` before the measurement \[length\].
    pub inflate: f64,
    /// Whether the interior fit (without the two wall bands) was taken.
    pub interior: bool,
    /// `lambda` and its error \[force/length\].
    pub lambda: f64,
    /// Error of `lambda`.
    pub lambda_err: f64,
    /// `mu` \[force/length\].
    pub mu: f64,
    /// Error of `mu`.
    pub mu_err: f64,
    /// `K = lambda + mu` \[force/length\].
    pub bulk: f64,
    /// Error of `K`.
    pub bulk_err: f64,
    /// Mean pressure of the fitted bands \[force/length\].
    pub pressure: f64,
    /// Areal mass density \[mass/length^2\].
    pub density: f64,
    /// `c_d = sqrt((lambda + 2 mu) / rho)` \[length/time\].
    pub c_d: f64,
    /// Error of `c_d`.
    pub c_d_err: f64,
}

impl AnnulusSummary {
    /// The summary of a measurement made after inflating by `inflate`.
    pub fn of(m: &AnnulusModuli, inflate: f64) -> Self {
        let (interior, f) = match &m.interior {
            Some(f) => (true, f),
            None => (false, &m.whole),
        };
        Self {
            inflate,
            interior,
            lambda: f.lambda,
            lambda_err: f.lambda_err,
            mu: f.mu,
            mu_err: f.mu_err,
            bulk: f.bulk,
            bulk_err: f.bulk_err,
            pressure: f.pressure,
            density: f.density,
            c_d: f.c_d,
            c_d_err: f.c_d_err,
        }
    }
}

/// Inflates `state`'s inner wall by `inflate`, minimizes, and measures the annulus' moduli with
/// the default [`AnnulusParams`] (and `fire`), in as many of the default 20 bands as the
/// annulus holds at one small-disk diameter each (at least 3).
pub fn annulus_summary(state: State, sim: &SimParams, inflate: f64, fire: &FireParams) -> Result<AnnulusSummary, ModuliError> {
    let (inflated, _) = self::inflate(state, sim, inflate, fire)?;
    let defaults = AnnulusParams::default();
    let rmin = inflated.radius.iter().copied().fold(f64::INFINITY, f64::min);
    let fit = ((inflated.r_out - inflated.r_in) / (2.0 * rmin)).floor() as usize;
    let bands = defaults.bands.min(fit).max(3);
    let params = AnnulusParams {
        bands,
        window_bands: defaults.window_bands.min(bands.max(2) / 2).max(2),
        fire: fire.clone(),
        ..defaults
    };
    Ok(AnnulusSummary::of(&measure_annulus(&inflated, sim, &params)?, inflate))
}

/// The incremental response of one radial band `r_lo <= R < r_hi` of reference radii.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Band {
    /// Inner edge \[length\].
    pub r_lo: f64,
    /// Outer edge \[length\].
    pub r_hi: f64,
    /// Mean reference radius `<R>` of the band's non-rattlers \[length\] (band centre if none).
    pub r: f64,
    /// Mean `<1/R>` over the same disks [1/length].
    pub inv_r: f64,
    /// Non-rattlers in the band (the `u_r` average).
    pub count: usize,
    /// All disks whose reference centre is in the band (the stress sums).
    pub disks: usize,
    /// Mean radial displacement `u_r`, outward positive \[length\].
    pub u_r: f64,
    /// Standard error of `u_r` from the disk-to-disk scatter \[length\] (NaN with fewer than 2
    /// disks).
    pub u_r_err: f64,
    /// Mean azimuthal displacement (counter-clockwise positive) \[length\]: a rigid rotation
    /// the frictionless walls allow, not part of the axisymmetric response.
    pub u_t: f64,
    /// Incremental radial stress, virial change per reference band area, tension positive
    /// [force/length].
    pub sigma_rr: f64,
    /// Standard error of `sigma_rr` [force/length].
    pub sigma_rr_err: f64,
    /// Incremental azimuthal stress, as `sigma_rr` [force/length].
    pub sigma_tt: f64,
    /// Standard error of `sigma_tt` [force/length].
    pub sigma_tt_err: f64,
    /// Standard error of the mean `(sigma_rr + sigma_tt)/2` [force/length].
    pub sigma_mean_err: f64,
    /// Standard error of the deviator `(sigma_tt - sigma_rr)/2` [force/length].
    pub sigma_dev_err: f64,
    /// Reference radial stress `sigma^0_rr` of the band, tension positive [force/length].
    pub sigma0_rr: f64,
    /// Reference azimuthal stress `sigma^0_tt` [force/length].
    pub sigma0_tt: f64,
}

impl Band {
    /// Reference pressure `-(sigma^0_rr + sigma^0_tt)/2` [force/length].
    pub fn pressure(&self) -> f64 {
        -0.5 * (self.sigma0_rr + self.sigma0_tt)
    }

    /// Band area `pi (r_hi^2 - r_lo^2)` [length^2].
    pub fn area(&self) -> f64 {
        std::f64::consts::PI * (self.r_hi * self.r_hi - self.r_lo * self.r_lo)
    }

    /// Exact area average of `1/r^2` over the band, `2 ln(r_hi/r_lo) / (r_hi^2 - r_lo^2)`
    /// [1/length^2].
    pub fn mean_inv_r2(&self) -> f64 {
        2.0 * (self.r_hi / self.r_lo).ln() / (self.r_hi * self.r_hi - self.r_lo * self.r_lo)
    }
}

/// Fit of `u_r = A r + B / r` to band means.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct LameFit {
    /// `A` \[dimensionless\]: `tr e = 2A`.
    pub a: f64,
    /// Standard error of `A` (scaled by `sqrt(chi2/dof)` when that exceeds 1).
    pub a_err: f64,
    /// `B` [length^2]: the deviatoric strain is `2B/r^2`.
    pub b: f64,
    /// Standard error of `B` [length^2], scaled as `a_err`.
    pub b_err: f64,
    /// Correlation coefficient of the `A`, `B` estimates.
    pub correlation: f64,
    /// `sum ((u_k - model_k) / se_k)^2` over the bands fitted.
    pub chi2: f64,
    /// Degrees of freedom, bands fitted minus 2.
    pub dof: usize,
    /// Root-mean-square residual `u_k - model_k` \[length\].
    pub rms_residual: f64,
}

impl LameFit {
    /// `A r + B / r` \[length\].
    pub fn u_r(&self, r: f64) -> f64 {
        self.a * r + self.b / r
    }
}

/// Moduli from one set of bands.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct AnnulusFit {
    /// First band used (index into [`AnnulusModuli::bands`]).
    pub first_band: usize,
    /// Last band used (inclusive).
    pub last_band: usize,
    /// Inner edge of the first band \[length\].
    pub r_lo: f64,
    /// Outer edge of the last band \[length\].
    pub r_hi: f64,
    /// The displacement fit.
    pub displacement: LameFit,
    /// 2D bulk modulus `K = lambda + mu` [force/length].
    pub bulk: f64,
    /// Standard error of `K` [force/length].
    pub bulk_err: f64,
    /// Shear modulus `mu` [force/length].
    pub mu: f64,
    /// Standard error of `mu` [force/length].
    pub mu_err: f64,
    /// Lamé `lambda = K - mu` [force/length].
    pub lambda: f64,
    /// Standard error of `lambda` [force/length] (the `K`, `mu` errors in quadrature).
    pub lambda_err: f64,
    /// Areal mass density used for `c_d` [mass/length^2].
    pub density: f64,
    /// `c_d = sqrt((lambda + 2 mu) / rho)` [length/time].
    pub c_d: f64,
    /// Standard error of `c_d` [length/time].
    pub c_d_err: f64,
    /// Area-weighted mean reference pressure of the bands [force/length].
    pub pressure: f64,
    /// `chi2` of the mean stress against the constant `2 K A`.
    pub chi2_mean: f64,
    /// `chi2` of the deviator against `2 mu B <1/r^2>`.
    pub chi2_dev: f64,
    /// Degrees of freedom of each stress fit (bands minus 1).
    pub dof_stress: usize,
}

/// Everything the annulus measurement found.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct AnnulusModuli {
    /// Number of disks.
    pub n: usize,
    /// The extra inflation \[length\].
    pub epsilon: f64,
    /// How the response was differenced.
    pub difference: Difference,
    /// Inner wall radius of the reference \[length\].
    pub r_in: f64,
    /// Outer wall radius \[length\].
    pub r_out: f64,
    /// Areal mass density `sum m / (pi (r_out^2 - r_in^2))` [mass/length^2].
    pub density: f64,
    /// Mean reference pressure over the whole annulus (all virials over its area) [force/length].
    pub pressure: f64,
    /// Rattlers of the reference (excluded from the `u_r` averages).
    pub rattlers: usize,
    /// The continuum prediction `A = epsilon r_in / (r_in^2 - r_out^2)` of a homogeneous solid
    /// with these walls \[dimensionless\].
    pub a_walls: f64,
    /// The continuum prediction `B = -A r_out^2` [length^2].
    pub b_walls: f64,
    /// Root-mean-square over non-rattlers of the part of the displacement even in `epsilon`,
    /// `(u(+eps) + u(-eps))/2`, over the rms of the odd part (central difference only; NaN
    /// otherwise): 0 for a linear response.
    pub nonlinearity: f64,
    /// Root-mean-square non-affine displacement: of `u_i . rhat_i - u_fit(R_i)` over the
    /// non-rattlers, relative to `epsilon`.
    pub nonaffine_rms: f64,
    /// Per band, inner to outer.
    pub bands: Vec<Band>,
    /// All bands.
    pub whole: AnnulusFit,
    /// All but the first and last bands (the wall layers); `None` with fewer than 4 bands.
    pub interior: Option<AnnulusFit>,
    /// Consecutive windows of [`AnnulusParams::window_bands`] bands.
    pub windows: Vec<AnnulusFit>,
    /// The reference minimization.
    pub reference_fire: FireReport,
    /// The perturbed minimizations (`+epsilon`, then `-epsilon` for a central difference).
    pub perturbed_fire: Vec<FireReport>,
}

/// An equilibrium in disk-id order: positions and contact virials.
struct Snapshot {
    id: Vec<u64>,
    x: Vec<f64>,
    y: Vec<f64>,
    wxx: Vec<f64>,
    wxy: Vec<f64>,
    wyy: Vec<f64>,
}

fn sim_error(during: &'static str) -> impl Fn(SimError) -> ModuliError {
    move |source| ModuliError::Simulation { during, source }
}

fn id_order(state: &State) -> Vec<usize> {
    let mut order: Vec<usize> = (0..state.len()).collect();
    order.sort_by_key(|&i| state.id[i]);
    order
}

fn snapshot(sim: &mut Simulation, during: &'static str) -> Result<Snapshot, ModuliError> {
    let w = disk_virials(sim).map_err(sim_error(during))?;
    let st = sim.state();
    let order = id_order(st);
    let pick = |v: &[f64]| order.iter().map(|&i| v[i]).collect::<Vec<f64>>();
    Ok(Snapshot {
        id: order.iter().map(|&i| st.id[i]).collect(),
        x: order.iter().map(|&i| st.x(i)).collect(),
        y: order.iter().map(|&i| st.y(i)).collect(),
        wxx: pick(&w.xx),
        wxy: pick(&w.xy),
        wyy: pick(&w.yy),
    })
}

/// Rattlers in disk-id order: fewer than 3 contacts (walls included) once the other rattlers
/// are removed, repeatedly ([`kappa_sim::Contacts::rattlers`]).
fn rattlers(sim: &mut Simulation) -> Result<Vec<bool>, ModuliError> {
    let (rattler, _) = sim.contacts().map_err(sim_error("finding rattlers"))?.rattlers();
    Ok(id_order(sim.state()).iter().map(|&i| rattler[i]).collect())
}

fn relax(sim: &mut Simulation, fire: &FireParams, label: &'static str) -> Result<FireReport, ModuliError> {
    let report = minimize(sim, fire).map_err(sim_error(label))?;
    if !report.converged() {
        return Err(ModuliError::NotRelaxed {
            strain: label,
            iterations: report.iterations as usize,
            max_force: report.max_force,
            tolerance: fire.ftol,
        });
    }
    Ok(report)
}

/// Inflates the inner wall of `state` by `delta` \[length\] and minimizes, as the protocol's
/// inflation phase does: steps of at most a quarter of the smallest radius, each minimized to
/// a loose tolerance (`min(1e4 ftol, 1e-4)`), the last one to `fire.ftol`. The report is the
/// last minimization's, except `force_evaluations`, which counts every step's. The protocol's
/// driver keeps its own copy of these steps (its `inflate` says why: the records would change).
pub fn inflate(state: State, sim: &SimParams, delta: f64, fire: &FireParams) -> Result<(State, FireReport), ModuliError> {
    let (state, report) = inflate_unchecked(state, sim, delta, fire)?;
    if !report.converged() {
        return Err(ModuliError::NotRelaxed {
            strain: "inflation",
            iterations: report.iterations as usize,
            max_force: report.max_force,
            tolerance: fire.ftol,
        });
    }
    Ok((state, report))
}

/// [`inflate`], with the final minimization's report returned whether or not it converged
/// (the static experiment records a minimization stopped at its iteration cap a hair above
/// the tolerance as a flag, not as a failure).
pub fn inflate_unchecked(state: State, sim: &SimParams, delta: f64, fire: &FireParams) -> Result<(State, FireReport), ModuliError> {
    if !(delta.is_finite() && delta >= 0.0) {
        return Err(invalid("inflate", delta, "a finite length >= 0"));
    }
    let r0 = state.r_in;
    if r0 + delta >= state.r_out {
        return Err(invalid("inflate", delta, "an inflation that leaves r_in + delta < r_out"));
    }
    let rmin = state.radius.iter().copied().fold(f64::INFINITY, f64::min);
    let mut sim = Simulation::new(state, sim.clone()).map_err(sim_error("building the annulus"))?;
    let increments = if delta > 0.0 { (delta / (0.25 * rmin)).ceil().max(1.0) as u32 } else { 1 };
    let loose = FireParams {
        ftol: (fire.ftol * 1e4).min(1e-4),
        ..fire.clone()
    };
    let mut evaluations = 0;
    for k in 1..increments {
        let r = r0 + delta * f64::from(k) / f64::from(increments);
        sim.set_inner_wall(r, 0.0).map_err(sim_error("inflating"))?;
        sim.state().check_inside_walls().map_err(sim_error("inflating"))?;
        evaluations += minimize(&mut sim, &loose).map_err(sim_error("inflating"))?.force_evaluations;
    }
    sim.set_inner_wall(r0 + delta, 0.0).map_err(sim_error("inflating"))?;
    sim.state().check_inside_walls().map_err(sim_error("inflating"))?;
    let mut report = minimize(&mut sim, fire).map_err(sim_error("inflation"))?;
    report.force_evaluations += evaluations;
    Ok((sim.into_state(), report))
}

fn invalid(field: &'static str, value: impl ToString, expected: &str) -> ModuliError {
    ModuliError::InvalidParameter {
        field,
        value: value.to_string(),
        expected: expected.into(),
    }
}

impl AnnulusParams {
    /// Checks the settings against the annulus `state` (walls, radii) before any work.
    pub fn check(&self, state: &State) -> Result<(), ModuliError> {
        check_params(state, self)
    }
}

fn check_params(state: &State, p: &AnnulusParams) -> Result<(), ModuliError> {
    let gap = state.r_out - state.r_in;
    let rmin = state.radius.iter().copied().fold(f64::INFINITY, f64::min);
    if !(p.epsilon.is_finite() && p.epsilon > 0.0 && p.epsilon <= 0.1 * rmin) {
        return Err(invalid("epsilon", p.epsilon, "a length in (0, 0.1 x the smallest radius]"));
    }
    if p.bands < 3 {
        return Err(invalid("bands", p.bands, "at least 3 bands"));
    }
    if gap.is_nan() || gap <= 0.0 || gap / (p.bands as f64) < 2.0 * rmin {
        return Err(invalid("bands", p.bands, "bands at least one small-disk diameter wide"));
    }
    if p.window_bands < 2 {
        return Err(invalid("window_bands", p.window_bands, "at least 2 bands per window"));
    }
    if state.is_empty() {
        return Err(invalid("state", 0, "at least one disk"));
    }
    Ok(())
}

/// Moves the inner wall to `r_in + s epsilon`, starts the disks from the continuum solution
/// (FIRE is slowest on the long-wavelength mode this is) and minimizes.
fn perturbed(reference: &State, sim: &SimParams, p: &AnnulusParams, sign: f64, label: &'static str) -> Result<(Snapshot, FireReport), ModuliError> {
    let mut state = reference.clone();
    let (r_in, r_out) = (state.r_in, state.r_out);
    let a = sign * p.epsilon * r_in / (r_in * r_in - r_out * r_out);
    let b = -a * r_out * r_out;
    for i in 0..state.len() {
        let [x, y] = state.position(i);
        let r = x.hypot(y);
        let scale = (a * r + b / r) / r;
        state.set_position(i, [x + scale * x, y + scale * y]);
    }
    let mut sim = Simulation::new(state, sim.clone()).map_err(sim_error(label))?;
    sim.set_inner_wall(r_in + sign * p.epsilon, 0.0).map_err(sim_error(label))?;
    let report = relax(&mut sim, &p.fire, label)?;
    Ok((snapshot(&mut sim, label)?, report))
}

/// Polar components `(rr, tt)` of a symmetric tensor at the direction `(c, s)`.
fn polar(c: f64, s: f64, xx: f64, xy: f64, yy: f64) -> (f64, f64) {
    (c * c * xx + 2.0 * c * s * xy + s * s * yy, s * s * xx - 2.0 * c * s * xy + c * c * yy)
}

/// Running sums for a mean and its standard error.
#[derive(Default, Clone, Copy)]
struct Moments {
    n: usize,
    sum: f64,
    sum2: f64,
}

impl Moments {
    fn add(&mut self, v: f64) {
        self.n += 1;
        self.sum += v;
        self.sum2 += v * v;
    }
    fn mean(&self) -> f64 {
        if self.n == 0 { 0.0 } else { self.sum / self.n as f64 }
    }
    /// Standard error of the mean.
    fn sem(&self) -> f64 {
        if self.n < 2 {
            return f64::NAN;
        }
        let n = self.n as f64;
        let var = ((self.sum2 - self.sum * self.sum / n) / (n - 1.0)).max(0.0);
        (var / n).sqrt()
    }
    /// Standard error of the sum (n times that of the mean).
    fn sum_err(&self) -> f64 {
        self.sem() * self.n as f64
    }
}

/// Measures `lambda`, `mu` and `c_d` in the annulus `state` (minimized again first: it is the
/// reference) with the force field `sim` and the settings `p`.
pub fn measure_annulus(state: &State, sim: &SimParams, p: &AnnulusParams) -> Result<AnnulusModuli, ModuliError> {
    check_params(state, p)?;
    let mut ref_sim = Simulation::new(state.clone(), sim.clone()).map_err(sim_error("building the annulus"))?;
    let reference_fire = relax(&mut ref_sim, &p.fire, "annulus reference")?;
    let rattler = rattlers(&mut ref_sim)?;
    let reference = snapshot(&mut ref_sim, "annulus reference")?;
    let ref_state = ref_sim.into_state();

    let mut perturbed_fire = Vec::new();
    let (plus, plus_fire) = perturbed(&ref_state, sim, p, 1.0, "inflation +epsilon")?;
    perturbed_fire.push(plus_fire);
    let minus = match p.difference {
        Difference::Forward => None,
        Difference::Central => {
            let (m, f) = perturbed(&ref_state, sim, p, -1.0, "inflation -epsilon")?;
            perturbed_fire.push(f);
            Some(m)
        }
    };
    for snap in std::iter::once(&plus).chain(minus.as_ref()) {
        if snap.id != reference.id {
            return Err(invalid("state", "ids", "the same disk ids in the reference and perturbed states"));
        }
    }

    let n = reference.id.len();
    let (r_in, r_out) = (ref_state.r_in, ref_state.r_out);
    let nb = p.bands;
    let width = (r_out - r_in) / nb as f64;
    let edge = |k: usize| if k == nb { r_out } else { r_in + width * k as f64 };
    let mut r_m = vec![Moments::default(); nb];
    let mut inv_m = vec![Moments::default(); nb];
    let mut ur_m = vec![Moments::default(); nb];
    let mut ut_m = vec![Moments::default(); nb];
    let mut rr_m = vec![Moments::default(); nb];
    let mut tt_m = vec![Moments::default(); nb];
    let mut mean_m = vec![Moments::default(); nb];
    let mut dev_m = vec![Moments::default(); nb];
    let mut rr0 = vec![0.0; nb];
    let mut tt0 = vec![0.0; nb];
    let (mut disk_r, mut disk_u) = (Vec::with_capacity(n), Vec::with_capacity(n));
    let (mut even2, mut odd2) = (0.0, 0.0);
    let mut trace0 = 0.0;
    for (i, &rattles) in rattler.iter().enumerate() {
        let (x0, y0) = (reference.x[i], reference.y[i]);
        let r = x0.hypot(y0);
        let (c, s) = (x0 / r, y0 / r);
        let k = (((r - r_in) / width).floor().max(0.0) as usize).min(nb - 1);
        let (mut ux, mut uy) = (plus.x[i] - x0, plus.y[i] - y0);
        let (mut dxx, mut dxy, mut dyy) = (plus.wxx[i] - reference.wxx[i], plus.wxy[i] - reference.wxy[i], plus.wyy[i] - reference.wyy[i]);
        if let Some(m) = &minus {
            let (vx, vy) = (m.x[i] - x0, m.y[i] - y0);
            if !rattles {
                even2 += (0.5 * (ux + vx)).powi(2) + (0.5 * (uy + vy)).powi(2);
                odd2 += (0.5 * (ux - vx)).powi(2) + (0.5 * (uy - vy)).powi(2);
            }
            ux = 0.5 * (ux - vx);
            uy = 0.5 * (uy - vy);
            dxx = 0.5 * (plus.wxx[i] - m.wxx[i]);
            dxy = 0.5 * (plus.wxy[i] - m.wxy[i]);
            dyy = 0.5 * (plus.wyy[i] - m.wyy[i]);
        }
        disk_r.push(r);
        disk_u.push(ux * c + uy * s);
        if !rattles {
            r_m[k].add(r);
            inv_m[k].add(1.0 / r);
            ur_m[k].add(ux * c + uy * s);
            ut_m[k].add(-ux * s + uy * c);
        }
        // Stress: minus the virial; the band area divides below.
        let (wrr, wtt) = polar(c, s, dxx, dxy, dyy);
        rr_m[k].add(-wrr);
        tt_m[k].add(-wtt);
        mean_m[k].add(-0.5 * (wrr + wtt));
        dev_m[k].add(-0.5 * (wtt - wrr));
        let (w0rr, w0tt) = polar(c, s, reference.wxx[i], reference.wxy[i], reference.wyy[i]);
        rr0[k] -= w0rr;
        tt0[k] -= w0tt;
        trace0 += reference.wxx[i] + reference.wyy[i];
    }
    let area_total = std::f64::consts::PI * (r_out * r_out - r_in * r_in);
    let mass: f64 = ref_state.masses().sum();
    let density = mass / area_total;
    let bands: Vec<Band> = (0..nb)
        .map(|k| {
            let (lo, hi) = (edge(k), edge(k + 1));
            let area = std::f64::consts::PI * (hi * hi - lo * lo);
            let empty = r_m[k].n == 0;
            Band {
                r_lo: lo,
                r_hi: hi,
                r: if empty { 0.5 * (lo + hi) } else { r_m[k].mean() },
                inv_r: if empty { 2.0 / (lo + hi) } else { inv_m[k].mean() },
                count: ur_m[k].n,
                disks: rr_m[k].n,
                u_r: ur_m[k].mean(),
                u_r_err: ur_m[k].sem(),
                u_t: ut_m[k].mean(),
                sigma_rr: rr_m[k].sum / area,
                sigma_rr_err: rr_m[k].sum_err() / area,
                sigma_tt: tt_m[k].sum / area,
                sigma_tt_err: tt_m[k].sum_err() / area,
                sigma_mean_err: mean_m[k].sum_err() / area,
                sigma_dev_err: dev_m[k].sum_err() / area,
                sigma0_rr: rr0[k] / area,
                sigma0_tt: tt0[k] / area,
            }
        })
        .collect();

    let whole = fit_moduli(&bands, 0, nb - 1, density)?;
    let interior = if nb >= 4 { Some(fit_moduli(&bands, 1, nb - 2, density)?) } else { None };
    let windows = fit_windows(&bands, p.window_bands, density)?;

    // Non-affine part: each disk's u_r against the whole-annulus fit.
    let (mut na, mut na_n) = (0.0, 0usize);
    for ((&r, &u), _) in disk_r.iter().zip(&disk_u).zip(&rattler).filter(|(_, rat)| !**rat) {
        let d = u - whole.displacement.u_r(r);
        na += d * d;
        na_n += 1;
    }
    let a_walls = p.epsilon * r_in / (r_in * r_in - r_out * r_out);
    Ok(AnnulusModuli {
        n,
        epsilon: p.epsilon,
        difference: p.difference,
        r_in,
        r_out,
        density,
        pressure: 0.5 * trace0 / area_total,
        rattlers: rattler.iter().filter(|&&r| r).count(),
        a_walls,
        b_walls: -a_walls * r_out * r_out,
        nonlinearity: if minus.is_some() && odd2 > 0.0 { (even2 / odd2).sqrt() } else { f64::NAN },
        nonaffine_rms: (na / na_n.max(1) as f64).sqrt() / p.epsilon,
        bands,
        whole,
        interior,
        windows,
        reference_fire,
        perturbed_fire,
    })
}

/// Weighted least squares of `u_k = A <R>_k + B <1/R>_k` over `bands` with standard errors
/// `u_r_err`; bands with fewer than 2 non-rattlers (no error estimate) are skipped.
pub fn fit_displacement(bands: &[Band]) -> Result<LameFit, ModuliError> {
    let used: Vec<&Band> = bands.iter().filter(|b| b.count >= 2 && b.u_r_err.is_finite() && b.u_r_err > 0.0).collect();
    if used.len() < 2 {
        return Err(invalid("bands", used.len(), "at least 2 bands with 2 or more non-rattlers each"));
    }
    let (mut srr, mut sri, mut sii, mut sur, mut sui) = (0.0, 0.0, 0.0, 0.0, 0.0);
    for b in &used {
        let w = 1.0 / (b.u_r_err * b.u_r_err);
        srr += w * b.r * b.r;
        sri += w * b.r * b.inv_r;
        sii += w * b.inv_r * b.inv_r;
        sur += w * b.u_r * b.r;
        sui += w * b.u_r * b.inv_r;
    }
    let det = srr * sii - sri * sri;
    if !(det.is_finite() && det > 0.0) {
        return Err(invalid("bands", used.len(), "bands at distinct radii (the fit of A r + B/r is singular)"));
    }
    let a = (sur * sii - sui * sri) / det;
    let b = (sui * srr - sur * sri) / det;
    let (mut chi2, mut res2) = (0.0, 0.0);
    for band in &used {
        let res = band.u_r - (a * band.r + b * band.inv_r);
        chi2 += (res / band.u_r_err).powi(2);
        res2 += res * res;
    }
    let dof = used.len() - 2;
    let scale = if dof > 0 { (chi2 / dof as f64).max(1.0).sqrt() } else { 1.0 };
    Ok(LameFit {
        a,
        a_err: scale * (sii / det).sqrt(),
        b,
        b_err: scale * (srr / det).sqrt(),
        correlation: -sri / (srr * sii).sqrt(),
        chi2,
        dof,
        rms_residual: (res2 / used.len() as f64).sqrt(),
    })
}

/// `K`, `mu`, `lambda`, `c_d` from bands `first..=last`: the displacement fit on those bands,
/// then the Cauchy stress increments (virial per reference area minus `sigma^0 2A`) fitted by
/// `(sigma_rr + sigma_tt)/2 = 2 K A` and `(sigma_tt - sigma_rr)/2 = 2 mu B <1/r^2>`, weights
/// from the bands' standard errors. `density` [mass/length^2] gives `c_d`.
pub fn fit_moduli(bands: &[Band], first: usize, last: usize, density: f64) -> Result<AnnulusFit, ModuliError> {
    if first > last || last >= bands.len() {
        return Err(invalid(
            "bands",
            format!("{first}..={last} of {}", bands.len()),
            "a non-empty range of the bands",
        ));
    }
    if !(density.is_finite() && density > 0.0) {
        return Err(invalid("density", density, "a finite areal density > 0"));
    }
    let sel = &bands[first..=last];
    let disp = fit_displacement(sel)?;
    let (a, b) = (disp.a, disp.b);
    let used: Vec<&Band> = sel
        .iter()
        .filter(|b| b.disks >= 2 && b.sigma_mean_err.is_finite() && b.sigma_mean_err > 0.0 && b.sigma_dev_err.is_finite() && b.sigma_dev_err > 0.0)
        .collect();
    if used.is_empty() {
        return Err(invalid("bands", 0, "at least one band with 2 or more disks and a stress error estimate"));
    }
    // Mean stress: weighted mean of h_k = 2 K A; deviator: d_k = beta q_k with beta = 2 mu B.
    let (mut sw, mut swh, mut swq2, mut swdq) = (0.0, 0.0, 0.0, 0.0);
    let (mut area, mut p_area) = (0.0, 0.0);
    let mut hd = Vec::with_capacity(used.len());
    for band in &used {
        let h = 0.5 * (band.sigma_rr + band.sigma_tt) - 0.5 * (band.sigma0_rr + band.sigma0_tt) * 2.0 * a;
        let d = 0.5 * (band.sigma_tt - band.sigma_rr) - 0.5 * (band.sigma0_tt - band.sigma0_rr) * 2.0 * a;
        let q = band.mean_inv_r2();
        let wh = 1.0 / band.sigma_mean_err.powi(2);
        let wd = 1.0 / band.sigma_dev_err.powi(2);
        sw += wh;
        swh += wh * h;
        swq2 += wd * q * q;
        swdq += wd * d * q;
        area += band.area();
        p_area += band.area() * band.pressure();
        hd.push((h, d, q, wh, wd));
    }
    let alpha = swh / sw;
    let beta = swdq / swq2;
    let (mut chi2_mean, mut chi2_dev) = (0.0, 0.0);
    for &(h, d, q, wh, wd) in &hd {
        chi2_mean += wh * (h - alpha) * (h - alpha);
        chi2_dev += wd * (d - beta * q) * (d - beta * q);
    }
    let dof = used.len() - 1;
    let scale = |chi2: f64| if dof > 0 { (chi2 / dof as f64).max(1.0).sqrt() } else { 1.0 };
    let alpha_err = scale(chi2_mean) / sw.sqrt();
    let beta_err = scale(chi2_dev) / swq2.sqrt();
    let bulk = alpha / (2.0 * a);
    let mu = beta / (2.0 * b);
    let rel = |x: f64, dx: f64| if x != 0.0 { dx / x.abs() } else { f64::INFINITY };
    let bulk_err = bulk.abs() * rel(alpha, alpha_err).hypot(rel(a, disp.a_err));
    let mu_err = mu.abs() * rel(beta, beta_err).hypot(rel(b, disp.b_err));
    let lambda = bulk - mu;
    let modulus = bulk + mu;
    let c_d = if modulus > 0.0 { (modulus / density).sqrt() } else { f64::NAN };
    Ok(AnnulusFit {
        first_band: first,
        last_band: last,
        r_lo: sel[0].r_lo,
        r_hi: sel[sel.len() - 1].r_hi,
        displacement: disp,
        bulk,
        bulk_err,
        mu,
        mu_err,
        lambda,
        lambda_err: bulk_err.hypot(mu_err),
        density,
        c_d,
        c_d_err: 0.5 * c_d * bulk_err.hypot(mu_err) / modulus.abs(),
        pressure: p_area / area,
        chi2_mean,
        chi2_dev,
        dof_stress: dof,
    })
}

/// [`fit_moduli`] on consecutive windows of `window_bands` bands, inner to outer; a remainder
/// of fewer than `window_bands` bands joins the last window.
pub fn fit_windows(bands: &[Band], window_bands: usize, density: f64) -> Result<Vec<AnnulusFit>, ModuliError> {
    if window_bands < 2 {
        return Err(invalid("window_bands", window_bands, "at least 2 bands per window"));
    }
    let count = bands.len() / window_bands;
    (0..count)
        .map(|w| {
            let first = w * window_bands;
            let last = if w + 1 == count { bands.len() - 1 } else { first + window_bands - 1 };
            fit_moduli(bands, first, last, density)
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Bands carrying the exact continuum response of a solid with `lambda`, `mu` to
    /// `u_r = A r + B/r`, with a reference pre-stress `-P` and `noise` relative scatter.
    fn synthetic(lambda: f64, mu: f64, a: f64, b: f64, pressure: f64, noise: f64) -> Vec<Band> {
        let (r_in, r_out, nb) = (4.5, 30.0, 12);
        let w = (r_out - r_in) / nb as f64;
        // Deterministic pseudo-noise, alternating in sign.
        let jitter = |k: usize, j: usize| noise * (((k * 7 + j * 3) % 5) as f64 - 2.0) / 2.0;
        (0..nb)
            .map(|k| {
                let (lo, hi) = (r_in + w * k as f64, r_in + w * (k + 1) as f64);
                let r = 0.5 * (lo + hi);
                let q = 2.0 * (hi / lo).ln() / (hi * hi - lo * lo);
                let k2 = 2.0 * (lambda + mu) * a;
                // Cauchy increments, then back to virial per reference area: + sigma0 2A.
                let s0 = -pressure;
                let rr = k2 - 2.0 * mu * b * q + s0 * 2.0 * a;
                let tt = k2 + 2.0 * mu * b * q + s0 * 2.0 * a;
                let u = a * r + b / r;
                let err = 1e-3 * (rr.abs() + tt.abs());
                Band {
                    r_lo: lo,
                    r_hi: hi,
                    r,
                    inv_r: 1.0 / r,
                    count: 100,
                    disks: 100,
                    u_r: u * (1.0 + jitter(k, 0)),
                    u_r_err: 1e-3 * u.abs().max(1e-12),
                    u_t: 0.0,
                    sigma_rr: rr * (1.0 + jitter(k, 1)),
                    sigma_rr_err: err,
                    sigma_tt: tt * (1.0 + jitter(k, 2)),
                    sigma_tt_err: err,
                    sigma_mean_err: err,
                    sigma_dev_err: err,
                    sigma0_rr: s0,
                    sigma0_tt: s0,
                }
            })
            .collect()
    }

    #[test]
    fn exact_continuum_field_gives_back_its_moduli() {
        let (lambda, mu, pressure) = (1100.0, 160.0, 32.0);
        let (r_in, r_out, eps) = (4.5f64, 30.0f64, 1e-3);
        let a = eps * r_in / (r_in * r_in - r_out * r_out);
        let b = -a * r_out * r_out;
        let bands = synthetic(lambda, mu, a, b, pressure, 0.0);
        let fit = fit_moduli(&bands, 0, bands.len() - 1, 0.75).unwrap();
        let d = fit.displacement;
        assert!((d.a - a).abs() < 1e-12 * a.abs() && (d.b - b).abs() < 1e-12 * b.abs(), "{d:?}");
        assert!(d.chi2 < 1e-12, "{}", d.chi2);
        assert!((fit.bulk - (lambda + mu)).abs() < 1e-9 * (lambda + mu), "K {}", fit.bulk);
        assert!((fit.mu - mu).abs() < 1e-9 * mu, "mu {}", fit.mu);
        assert!((fit.lambda - lambda).abs() < 1e-9 * lambda, "lambda {}", fit.lambda);
        let c_d = ((lambda + 2.0 * mu) / 0.75f64).sqrt();
        assert!((fit.c_d - c_d).abs() < 1e-9 * c_d);
        assert!((fit.pressure - pressure).abs() < 1e-12 * pressure);
        // Without the area correction K would be off by about P/(2K): the test sees it.
        let mut raw = bands.clone();
        for band in &mut raw {
            band.sigma0_rr = 0.0;
            band.sigma0_tt = 0.0;
        }
        let uncorrected = fit_moduli(&raw, 0, raw.len() - 1, 0.75).unwrap();
        assert!((uncorrected.bulk - fit.bulk).abs() > 0.01 * fit.bulk, "{} vs {}", uncorrected.bulk, fit.bulk);
    }

    #[test]
    fn noisy_field_is_fitted_within_its_errors() {
        let (lambda, mu) = (1100.0, 160.0);
        let (r_in, r_out, eps) = (4.5f64, 30.0f64, 1e-3);
        let a = eps * r_in / (r_in * r_in - r_out * r_out);
        let b = -a * r_out * r_out;
        let bands = synthetic(lambda, mu, a, b, 0.0, 0.01);
        let fit = fit_moduli(&bands, 0, bands.len() - 1, 0.75).unwrap();
        assert!(fit.displacement.chi2 > 1.0, "noise is seen");
        for (got, want, err) in [(fit.bulk, lambda + mu, fit.bulk_err), (fit.mu, mu, fit.mu_err)] {
            assert!(err > 0.0 && err < 0.2 * want, "error {err} of {want}");
            assert!((got - want).abs() < 4.0 * err, "{got} vs {want} +- {err}");
        }
        let windows = fit_windows(&bands, 4, 0.75).unwrap();
        assert_eq!(windows.len(), 3);
        assert_eq!((windows[2].first_band, windows[2].last_band), (8, 11));
        let windows = fit_windows(&bands, 5, 0.75).unwrap();
        assert_eq!((windows.len(), windows[1].last_band), (2, 11));
    }

    #[test]
    fn degenerate_inputs_are_errors_not_panics() {
        let bands = synthetic(1100.0, 160.0, -1e-5, 1e-2, 0.0, 0.0);
        assert!(fit_moduli(&bands, 3, 2, 0.75).is_err());
        assert!(fit_moduli(&bands, 0, 99, 0.75).is_err());
        assert!(fit_moduli(&bands, 0, 5, f64::NAN).is_err());
        assert!(fit_displacement(&bands[..1]).is_err());
        assert!(fit_windows(&bands, 1, 0.75).is_err());
        let mut empty = bands.clone();
        for b in &mut empty {
            b.count = 0;
        }
        assert!(fit_displacement(&empty).is_err());
    }
}
