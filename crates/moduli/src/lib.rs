//! Elastic moduli of a Hertz-disk material, measured, and the units they define.
//!
//! The screening theory is written in the units of the material itself (docs/physics.md §5): lengths in
//! `r_out`, times in `t_c = r_out / c_d`, with the dilatational speed
//! `c_d = sqrt((lambda + 2 mu) / rho)` built from the 2D Lamé coefficients of the packing and
//! its areal mass density `rho`. This crate measures `lambda` and `mu`.
//!
//! # Method
//! A periodic box holds a packing of the same composition and packing fraction as the annulus.
//! It is brought to mechanical equilibrium (FIRE, conservative Hertz forces only, since
//! damping does not act in a static state). Small homogeneous strains are then imposed on the
//! box and on every disk (affine), the disks relax at the fixed strained box (non-affine
//! relaxation, essential in an amorphous packing), and the change of the virial (Cauchy)
//! stress gives the incremental, or Birch, coefficients `d sigma_ij / d eps_kl`:
//! - dilation `eps_xx = eps_yy = e`: `d sigma_xx + d sigma_yy = 4 K e`, `K = lambda + mu`;
//! - simple shear `x += g y` and pure shear `eps_xx = -eps_yy = e`: `d sigma_xy = mu g`,
//!   `d sigma_xx - d sigma_yy = 4 mu e`; `mu` is their mean (isotropy is reported by their
//!   spread).
//!
//! Each strain is applied with both signs and the responses differenced, which cancels the
//! second-order term. In a pre-stressed solid the Birch coefficients are exactly the ones that
//! set the long-wavelength sound speeds, `rho c_L^2 = lambda + 2 mu` and `rho c_T^2 = mu` (shown
//! for the crystal below), so `c_d` comes out right including the pressure terms.
//!
//! # Validation: the compressed triangular crystal
//! Monodisperse disks of radius `R` on a triangular lattice of spacing `a < 2R` touch their six
//! neighbours with overlap `d = 2R - a`. The LAMMPS Hertz law gives a contact force
//! `F = K_n sqrt(R/2) d^(3/2)` and stiffness `F' = dF/dd = (3/2) K_n sqrt(R/2) d^(1/2)`. With
//! three bonds per disk along unit vectors `n_b` at 0, 60 and 120 degrees, area per disk
//! `A = (sqrt 3 / 2) a^2`, and the lattice sums `sum n_i n_j = 3/2 delta_ij`,
//! `sum n_i n_j n_k n_l = 3/8 (delta_ij delta_kl + delta_ik delta_jl + delta_il delta_jk)`, the
//! stress `sigma_ij = -(1/A) sum_b F a n_i n_j` changes under an affine strain `eps` (which is
//! exact here: every site is a centre of inversion, so nothing relaxes) by
//! `d sigma_ij = (P + Q) delta_ij tr eps + 2 (Q - P) eps_ij`, with the pressure
//! `P = 3 F a / (2 A) = sqrt(3) F / a` and `Q = (sqrt 3 / 4) (F' + F / a)`. Hence
//! - `K = lambda + mu = (sqrt 3 / 2) (F' + F / a)`,
//! - `mu = (sqrt 3 / 4) (F' - 3 F / a)`,
//! - `lambda = (sqrt 3 / 4) (F' + 5 F / a)`,
//! - `lambda + 2 mu = (sqrt 3 / 4) (3 F' - F / a)`.
//!
//! The lattice's phonons give the same numbers: at small wave vector `q` along a bond,
//! `m omega^2 = q^2 a^2 sum_b [F' (n.e)^2 - (F / a)(1 - (n.e)^2)] (n.q^)^2` yields
//! `rho c_L^2 = (sqrt 3 / 4)(3 F' - F / a)` and `rho c_T^2 = (sqrt 3 / 4)(F' - 3 F / a)`, with
//! `rho = m / A`. Without pre-stress (`F = 0`) this is the known `lambda = mu = sqrt(3) k / 4`
//! of a triangular spring network. [`crystal::TriangularCrystal::analytic_moduli`] implements
//! these formulas and the tests compare them with the measurement.
//!
//! # The second method: in the annulus
//! [`annulus`] measures the same moduli in the annulus itself, from the static response to a
//! small extra inflation of the inner wall (`u_r = A r + B / r` and the incremental virial
//! stresses per radial band); its module documentation derives the relations and their signs.

//!
//! # Layout
//! - [`periodic`]: the periodic, possibly sheared box, its disks, the Hertz contact, forces,
//!   energy and virial stress (their evaluation in `evaluate`); [`cell`]: the box's cell grid
//!   and near-pair list; `pair_forces`: the near pairs' forces, in SIMD lanes where the CPU
//!   has them (the same bits); [`fire`]: FIRE at fixed box.
//! - [`measure`]: the relaxed (strain-and-relax) moduli and the random packing of the box;
//!   [`affine`]: the affine (Born) moduli of the same state; [`crystal`]: the compressed
//!   triangular crystal and its analytic moduli.
//! - [`annulus`]: the static moduli measured in the annulus itself, on kappa-sim's simulator.

pub mod affine;
pub mod annulus;
pub mod cell;
pub mod crystal;
mod evaluate;
pub mod fire;
pub mod measure;
mod near_pairs;
mod pair_forces;
pub mod periodic;

pub use affine::{affine_moduli, affine_response};
pub use annulus::{
    AnnulusFit, AnnulusModuli, AnnulusParams, AnnulusSummary, Band, Difference, LameFit, annulus_summary, fit_displacement, fit_moduli, fit_windows, inflate,
    measure_annulus,
};
pub use crystal::TriangularCrystal;
pub use measure::{MeasureParams, Moduli, measure_moduli, measure_moduli_with_kernel, random_packing};
pub use periodic::{PeriodicBox, PeriodicDisks};

/// Errors of the moduli measurement.
#[derive(Debug, thiserror::Error)]
pub enum ModuliError {
    /// A parameter no measurement can use.
    #[error("moduli parameter `{field}` = {value}: {expected}")]
    InvalidParameter {
        /// The field name.
        field: &'static str,
        /// The rejected value.
        value: String,
        /// What would be valid.
        expected: String,
    },
    /// The minimization did not reach its force tolerance.
    #[error("relaxation at strain {strain:?} stopped after {iterations} iterations with max |F| = {max_force:e} (tolerance {tolerance:e})")]
    NotRelaxed {
        /// The strain being relaxed (`"reference"`, `"dilation+"`, ...).
        strain: &'static str,
        /// FIRE iterations done.
        iterations: usize,
        /// Residual largest force.
        max_force: f64,
        /// Requested tolerance.
        tolerance: f64,
    },
    /// No strain gave a linear response of a mode: its forward and backward differences
    /// disagree by more than 5% (a rearrangement under one sign) or the modulus is not positive.
    #[error(
        "moduli: the {mode} response is not linear down to strain {strain:e} (forward difference {forward:e}, backward {backward:e}): the box rearranges; measure a larger box or another seed"
    )]
    NotLinear {
        /// The strain mode.
        mode: &'static str,
        /// The smallest strain tried.
        strain: f64,
        /// `d(stress combination) / strain` from the positive strain.
        forward: f64,
        /// The same from the negative strain.
        backward: f64,
    },
    /// The annulus simulator failed (a disk crossed a wall, a bad state or force field).
    #[error("annulus moduli, {during}: {source}")]
    Simulation {
        /// What was being done.
        during: &'static str,
        /// The simulator's error.
        source: kappa_sim::SimError,
    },
    /// The box is too small for the cell grid (fewer than 3 cells across).
    #[error("periodic box {width:.3} x {height:.3} is too small for interaction range {range:.3}: need at least 3 cells across")]
    BoxTooSmall {
        /// Box width perpendicular to its second edge.
        width: f64,
        /// Box height.
        height: f64,
        /// Largest contact distance.
        range: f64,
    },
}
