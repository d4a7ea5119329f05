//! Sweep files: a declarative TOML description of an ensemble of tasks, validated with
//! file/line/column errors, resolved to fully explicit parameters, and expanded into the
//! task graph (one packing per seed shared by every frequency of that seed).
//!
//! The layers, as in the rest of kappa: [`schema`] is what the user wrote (serde structs that
//! reject unknown keys, with every default in one place); [`validate`] checks each value and
//! combination against the source text ([`spans`], [`loaded`]), so errors point at the
//! offending key ([`error`]; a point's own checks are [`point`]'s); [`expand`](mod@expand) turns axes into points and points into
//! [`expand::TaskGraph`] nodes whose ids are content hashes ([`id`]) of their resolved
//! parameters; [`resolve`] turns those parameters into the simulator's, the moduli
//! measurement's and the protocol's own structs; [`stability`] holds each time step to the
//! bound the run will, on small probe packings. Running the graph is `kappa-runner`'s.

pub mod error;
pub mod expand;
pub mod id;
pub mod loaded;
pub mod point;
pub mod resolve;
pub mod schema;
pub mod spans;
pub mod stability;
pub mod validate;

pub use error::{SweepError, SweepErrors};
pub use expand::{PackingTask, Point, ProtocolTask, TaskGraph, expand};
pub use schema::SweepFile;
pub use validate::load;
