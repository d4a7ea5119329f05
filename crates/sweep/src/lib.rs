//! Sweep files: a declarative TOML description of an ensemble of tasks, validated with
//! file/line/column errors, resolved to fully explicit parameters, and expanded into the
//! task graph (one packing per seed shared by every frequency of that seed).
//!
//! The layers, as in the rest of kappa: [`schema`] is what the user wrote (serde structs that
//! reject unknown keys, with every default in one place); [`validate`] checks each value and
//! combination against the source text, so errors point at the offending key;
//! [`expand`](mod@expand) turns axes into points and points into [`expand::TaskGraph`] nodes
//! whose ids are content hashes ([`id`]) of their resolved parameters.

pub mod aggregate;
pub mod backfill;
pub mod error;
pub mod expand;
pub mod id;
pub mod layout;
pub mod resolve;
pub mod run;
pub mod schema;
pub mod slurm;
pub mod spans;
pub mod store;
pub mod validate;

pub use error::{SweepError, SweepErrors};
pub use expand::{PackingTask, Point, ProtocolTask, TaskGraph, expand};
pub use schema::SweepFile;
pub use validate::load;
