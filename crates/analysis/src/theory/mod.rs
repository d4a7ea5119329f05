//! The screening theory of docs/physics.md §8: complex Bessel functions and the three profile models.

pub mod bessel;
pub mod bvp;
pub mod closed;
pub mod model;
pub mod params;

pub use model::{ModelKind, ModelParams, TheoryProfile, model_z, theory_profile};
