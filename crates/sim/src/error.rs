//! Typed errors of the simulator. Every variant says what is wrong and what would be valid.

use std::fmt;

/// Which of the two rigid walls of the annulus.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, serde::Serialize, serde::Deserialize)]
pub enum Wall {
    /// The inner, convex circle of radius `r_in` (the "pulsar"); disks live outside it.
    Inner,
    /// The outer, concave circle of radius `r_out`; disks live inside it.
    Outer,
}

impl fmt::Display for Wall {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Wall::Inner => f.write_str("inner"),
            Wall::Outer => f.write_str("outer"),
        }
    }
}

/// Everything that can go wrong in `kappa-sim`.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum SimError {
    /// The system has no disks.
    #[error("the system has no disks: N must be at least 1")]
    NoDisks,
    /// Per-disk arrays of different lengths.
    #[error("per-disk array `{field}` has {got} entries, expected {expected} (one per disk)")]
    LengthMismatch { field: &'static str, got: usize, expected: usize },
    /// Two disks share an id.
    #[error("disk id {id} appears more than once: ids must be unique")]
    DuplicateId { id: u64 },
    /// A radius that is not a finite positive number.
    #[error("disk id {id}: radius {value} is invalid, it must be finite and > 0")]
    BadRadius { id: u64, value: f64 },
    /// A mass that is not a finite positive number.
    #[error("disk id {id}: mass {value} is invalid, it must be finite and > 0")]
    BadMass { id: u64, value: f64 },
    /// A per-disk value that is NaN or infinite.
    #[error("disk id {id}: {field} = {value} is not finite")]
    NonFiniteDisk { id: u64, field: &'static str, value: f64 },
    /// A scalar (wall radius, parameter, time step) that is NaN or infinite.
    #[error("{name} = {value} is not finite")]
    NonFinite { name: &'static str, value: f64 },
    /// Wall radii that do not make an annulus.
    #[error("walls r_in = {r_in}, r_out = {r_out} do not make an annulus: need 0 < r_in < r_out")]
    BadWalls { r_in: f64, r_out: f64 },
    /// A disk whose centre is on or beyond a wall (LAMMPS would silently stop seeing it).
    #[error(
        "disk id {id} has crossed the {wall} wall: its centre is at distance {distance} from the \
         origin, the wall at radius {wall_radius} (valid: r_in < |x| < r_out)"
    )]
    WallCrossed { id: u64, wall: Wall, distance: f64, wall_radius: f64 },
    /// Two disks at the same position (the contact normal is undefined).
    #[error("disks {id_a} and {id_b} are at the same position: the contact normal is undefined")]
    CoincidentDisks { id_a: u64, id_b: u64 },
    /// An invalid parameter value.
    #[error("parameter `{name}` = {value} is invalid: {valid}")]
    BadParam { name: &'static str, value: f64, valid: &'static str },
    /// A packing fraction no packing of disks can reach.
    #[error(
        "packing fraction phi = {phi} cannot be reached: valid is 0 < phi < {max} \
         (the hexagonal close-packing limit pi/(2 sqrt 3))"
    )]
    UnreachablePhi { phi: f64, max: f64 },
    /// A time step beyond the stability limit of velocity Verlet for this state.
    #[error(
        "time step dt = {dt} is beyond stability for this state: need 0 < dt < {limit} \
         ({reason}); the suggested default is {suggested}"
    )]
    UnstableTimeStep {
        dt: f64,
        limit: f64,
        suggested: f64,
        reason: &'static str,
    },
    /// Random placement could not fit the disks.
    #[error("could not place disk {placed} of {n} without overlap at phi = {phi} after {attempts} attempts")]
    PlacementFailed { placed: usize, n: usize, phi: f64, attempts: u64 },
    /// A rayon thread pool could not be built.
    #[error("could not build a thread pool of {threads} threads: {message}")]
    ThreadPool { threads: usize, message: String },
    /// This CPU cannot run the requested pair kernel.
    #[error("this CPU does not support the {what} pair kernel")]
    Unsupported { what: &'static str },
}

/// Result alias of the crate.
pub type Result<T, E = SimError> = std::result::Result<T, E>;
