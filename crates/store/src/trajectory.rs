//! Trajectories as MCAP files (zstd chunks), for Foxglove and the `mcap` Python package, and
//! as LAMMPS text dumps for OVITO ([`TrajectoryFormat`]; the dump writer is
//! `trajectory_dump.rs`).
//!
//! Two channels:
//! - `/scalars` (JSON, schema `kappa.Scalars`): time, inner radius, wall forces and contact
//!   counts, energies, largest force.
//! - `/disks` (JSON, Foxglove's well-known schema `foxglove.SceneUpdate`): one entity per
//!   frame with a flat sphere per disk (diameter as size, colour by species or by radial
//!   displacement) and the two walls as line loops, so that Foxglove's 3D panel shows the
//!   packing breathing.
//!
//! Log times are simulation times with one time unit mapped to one second, so Foxglove plays
//! a run back at one time unit per second.

use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use crate::StoreError;
use crate::atomic::AtomicFile;
pub use crate::trajectory_frame::{Colouring, DiskFrame, Motion};

/// Which trajectory files a task records (`[execution] trajectory` of a sweep file).
///
/// Written as `"none"`, `"mcap"`, `"lammps-dump"` or `"both"`; `true` reads as `"mcap"` and
/// `false` as `"none"`, the meanings they had when the key was a switch for MCAP alone.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum TrajectoryFormat {
    /// No trajectory.
    #[default]
    None,
    /// MCAP (`*.mcap`: Foxglove, the `mcap` Python package).
    Mcap,
    /// LAMMPS `dump custom` text (`*.dump`: OVITO, LAMMPS's `read_dump`).
    LammpsDump,
    /// Both files for every segment.
    Both,
}

impl TrajectoryFormat {
    /// Whether anything is recorded.
    pub fn records(self) -> bool {
        self != Self::None
    }

    /// Whether MCAP files are written.
    pub fn mcap(self) -> bool {
        matches!(self, Self::Mcap | Self::Both)
    }

    /// Whether LAMMPS dumps are written.
    pub fn lammps_dump(self) -> bool {
        matches!(self, Self::LammpsDump | Self::Both)
    }
}

impl<'de> Deserialize<'de> for TrajectoryFormat {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        struct Visitor;
        impl serde::de::Visitor<'_> for Visitor {
            type Value = TrajectoryFormat;
            fn expecting(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
                f.write_str(r#""mcap", "lammps-dump", "both", "none", or true (mcap) / false (none)"#)
            }
            fn visit_bool<E: serde::de::Error>(self, v: bool) -> Result<Self::Value, E> {
                Ok(if v { TrajectoryFormat::Mcap } else { TrajectoryFormat::None })
            }
            fn visit_str<E: serde::de::Error>(self, v: &str) -> Result<Self::Value, E> {
                match v {
                    "none" => Ok(TrajectoryFormat::None),
                    "mcap" => Ok(TrajectoryFormat::Mcap),
                    "lammps-dump" => Ok(TrajectoryFormat::LammpsDump),
                    "both" => Ok(TrajectoryFormat::Both),
                    _ => Err(E::invalid_value(serde::de::Unexpected::Str(v), &self)),
                }
            }
        }
        d.deserialize_any(Visitor)
    }
}

/// One sample of the run's scalar diagnostics.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Scalars {
    /// Time step index.
    pub step: u64,
    /// Simulation time \[time\].
    pub time: f64,
    /// Inner wall radius `r_in` \[length\].
    pub r_in: f64,
    /// Total radial force of the disks on the inner wall, outward positive \[force\].
    pub force_inner: f64,
    /// Total radial force of the disks on the outer wall, outward positive \[force\].
    pub force_outer: f64,
    /// Disks touching the inner wall.
    pub contacts_inner: u32,
    /// Disks touching the outer wall.
    pub contacts_outer: u32,
    /// Kinetic energy \[energy\].
    pub kinetic: f64,
    /// Elastic (Hertz) energy \[energy\].
    pub potential: f64,
    /// Largest force on any disk \[force\].
    pub max_force: f64,
}

const SCALARS_SCHEMA: &str = r#"{
  "title": "kappa.Scalars",
  "description": "Scalar diagnostics of an annulus of Hertz disks (LAMMPS lj units)",
  "type": "object",
  "properties": {
    "step": {"type": "integer", "description": "time step index"},
    "time": {"type": "number", "description": "simulation time"},
    "r_in": {"type": "number", "description": "inner wall radius"},
    "force_inner": {"type": "number", "description": "radial force on the inner wall, outward positive"},
    "force_outer": {"type": "number", "description": "radial force on the outer wall, outward positive"},
    "contacts_inner": {"type": "integer", "description": "disks touching the inner wall"},
    "contacts_outer": {"type": "integer", "description": "disks touching the outer wall"},
    "kinetic": {"type": "number", "description": "kinetic energy"},
    "potential": {"type": "number", "description": "Hertz elastic energy"},
    "max_force": {"type": "number", "description": "largest force on a disk"}
  },
  "required": ["step", "time", "r_in", "force_inner", "force_outer", "contacts_inner", "contacts_outer", "kinetic", "potential", "max_force"]
}"#;

/// The subset of Foxglove's `foxglove.SceneUpdate` that kappa writes, as a JSON schema.
const SCENE_SCHEMA: &str = r##"{
  "title": "foxglove.SceneUpdate",
  "description": "An update to the entities displayed in a 3D scene",
  "$defs": {
    "time": {"type": "object", "properties": {"sec": {"type": "integer", "minimum": 0}, "nsec": {"type": "integer", "minimum": 0, "maximum": 999999999}}},
    "vector3": {"type": "object", "properties": {"x": {"type": "number"}, "y": {"type": "number"}, "z": {"type": "number"}}},
    "quaternion": {"type": "object", "properties": {"x": {"type": "number"}, "y": {"type": "number"}, "z": {"type": "number"}, "w": {"type": "number"}}},
    "pose": {"type": "object", "properties": {"position": {"$ref": "#/$defs/vector3"}, "orientation": {"$ref": "#/$defs/quaternion"}}},
    "color": {"type": "object", "properties": {"r": {"type": "number"}, "g": {"type": "number"}, "b": {"type": "number"}, "a": {"type": "number"}}},
    "sphere": {"type": "object", "properties": {"pose": {"$ref": "#/$defs/pose"}, "size": {"$ref": "#/$defs/vector3"}, "color": {"$ref": "#/$defs/color"}}},
    "line": {"type": "object", "properties": {
      "type": {"type": "integer", "description": "0 line strip, 1 line loop, 2 line list"},
      "pose": {"$ref": "#/$defs/pose"}, "thickness": {"type": "number"}, "scale_invariant": {"type": "boolean"},
      "points": {"type": "array", "items": {"$ref": "#/$defs/vector3"}}, "color": {"$ref": "#/$defs/color"},
      "colors": {"type": "array", "items": {"$ref": "#/$defs/color"}}, "indices": {"type": "array", "items": {"type": "integer"}}}},
    "entity": {"type": "object", "properties": {
      "timestamp": {"$ref": "#/$defs/time"}, "frame_id": {"type": "string"}, "id": {"type": "string"},
      "lifetime": {"$ref": "#/$defs/time"}, "frame_locked": {"type": "boolean"},
      "metadata": {"type": "array", "items": {"type": "object", "properties": {"key": {"type": "string"}, "value": {"type": "string"}}}},
      "arrows": {"type": "array"}, "cubes": {"type": "array"},
      "spheres": {"type": "array", "items": {"$ref": "#/$defs/sphere"}},
      "cylinders": {"type": "array"}, "lines": {"type": "array", "items": {"$ref": "#/$defs/line"}},
      "triangles": {"type": "array"}, "texts": {"type": "array"}, "models": {"type": "array"}}}
  },
  "type": "object",
  "properties": {
    "deletions": {"type": "array"},
    "entities": {"type": "array", "items": {"$ref": "#/$defs/entity"}}
  }
}"##;

/// Writes one trajectory segment, in MCAP, as a LAMMPS dump, or both; the files appear at
/// their paths only on [`finish`](Self::finish).
pub struct TrajectoryWriter {
    mcap: Option<McapSegment>,
    dump: Option<crate::trajectory_dump::DumpSegment>,
}

/// One MCAP segment.
struct McapSegment {
    path: PathBuf,
    writer: mcap::Writer<AtomicFile>,
    scalars: u16,
    disks: u16,
    scalar_seq: u32,
    frame_seq: u32,
    buf: String,
}

fn log_time(time: f64) -> u64 {
    // One simulation time unit = one second; negative or non-finite times clamp to 0.
    if time.is_finite() && time > 0.0 { (time * 1e9).round() as u64 } else { 0 }
}

impl TrajectoryWriter {
    /// Starts an MCAP segment at `path`, with `metadata` (task id, parameters) as an MCAP
    /// metadata record named `kappa`.
    pub fn create(path: impl AsRef<Path>, metadata: &BTreeMap<String, String>) -> Result<Self, StoreError> {
        Ok(Self {
            mcap: Some(McapSegment::create(path.as_ref(), metadata)?),
            dump: None,
        })
    }

    /// Starts a segment in `format`: `<stem>.mcap` (with `metadata`) and/or `<stem>.dump`.
    pub fn create_segment(stem: impl AsRef<Path>, metadata: &BTreeMap<String, String>, format: TrajectoryFormat) -> Result<Self, StoreError> {
        let stem = stem.as_ref();
        let with = |ext: &str| PathBuf::from(format!("{}.{ext}", stem.display()));
        Ok(Self {
            mcap: format.mcap().then(|| McapSegment::create(&with("mcap"), metadata)).transpose()?,
            dump: format
                .lammps_dump()
                .then(|| crate::trajectory_dump::DumpSegment::create(&with("dump")))
                .transpose()?,
        })
    }

    /// Appends a scalar sample (MCAP only: a dump holds disks).
    pub fn write_scalars(&mut self, s: &Scalars) -> Result<(), StoreError> {
        self.mcap.as_mut().map_or(Ok(()), |m| m.write_scalars(s))
    }

    /// Appends a frame of disks to every file of the segment.
    pub fn write_frame(&mut self, f: &DiskFrame<'_>) -> Result<(), StoreError> {
        if let Some(m) = &mut self.mcap {
            m.write_frame(f)?;
        }
        if let Some(d) = &mut self.dump {
            d.write(f)?;
        }
        Ok(())
    }

    /// Closes the segment's files and moves them into place; returns their paths.
    pub fn finish(self) -> Result<Vec<PathBuf>, StoreError> {
        let mut paths = Vec::new();
        if let Some(m) = self.mcap {
            paths.push(m.finish()?);
        }
        if let Some(d) = self.dump {
            paths.push(d.finish()?);
        }
        Ok(paths)
    }
}

impl McapSegment {
    fn create(path: &Path, metadata: &BTreeMap<String, String>) -> Result<Self, StoreError> {
        let path = path.to_owned();
        let file = AtomicFile::create(&path)?;
        let mcap_err = |source| StoreError::Mcap { path: path.clone(), source };
        let options = mcap::WriteOptions::new().compression(Some(mcap::Compression::Zstd)).profile("");
        let mut writer = options.create(file).map_err(mcap_err)?;
        let scalar_schema = writer.add_schema("kappa.Scalars", "jsonschema", SCALARS_SCHEMA.as_bytes()).map_err(mcap_err)?;
        let scene_schema = writer
            .add_schema("foxglove.SceneUpdate", "jsonschema", SCENE_SCHEMA.as_bytes())
            .map_err(mcap_err)?;
        let none = BTreeMap::new();
        let scalars = writer.add_channel(scalar_schema, "/scalars", "json", &none).map_err(mcap_err)?;
        let disks = writer.add_channel(scene_schema, "/disks", "json", &none).map_err(mcap_err)?;
        writer
            .write_metadata(&mcap::records::Metadata {
                name: "kappa".into(),
                metadata: metadata.clone(),
            })
            .map_err(mcap_err)?;
        Ok(Self {
            path,
            writer,
            scalars,
            disks,
            scalar_seq: 0,
            frame_seq: 0,
            buf: String::new(),
        })
    }

    fn write_scalars(&mut self, s: &Scalars) -> Result<(), StoreError> {
        let data = serde_json::to_vec(s).map_err(|e| StoreError::Frame {
            path: self.path.clone(),
            message: e.to_string(),
        })?;
        let t = log_time(s.time);
        let header = mcap::records::MessageHeader {
            channel_id: self.scalars,
            sequence: self.scalar_seq,
            log_time: t,
            publish_time: t,
        };
        self.scalar_seq += 1;
        self.writer.write_to_known_channel(&header, &data).map_err(|source| StoreError::Mcap {
            path: self.path.clone(),
            source,
        })
    }

    fn write_frame(&mut self, f: &DiskFrame<'_>) -> Result<(), StoreError> {
        let n = f.x.len();
        if f.y.len() != n || f.radius.len() != n {
            return Err(StoreError::Frame {
                path: self.path.clone(),
                message: format!("frame arrays differ in length: x {n}, y {}, radius {}", f.y.len(), f.radius.len()),
            });
        }
        if let Colouring::Signed { values, .. } = f.colouring
            && values.len() != n
        {
            return Err(StoreError::Frame {
                path: self.path.clone(),
                message: format!("{} colour values for {n} disks", values.len()),
            });
        }
        let t = log_time(f.time);
        let (sec, nsec) = (t / 1_000_000_000, t % 1_000_000_000);
        let mean_r = if n > 0 { f.radius.iter().sum::<f64>() / n as f64 } else { 0.0 };
        let b = &mut self.buf;
        b.clear();
        let _ = write!(
            b,
            r#"{{"deletions":[],"entities":[{{"timestamp":{{"sec":{sec},"nsec":{nsec}}},"frame_id":"annulus","id":"packing","lifetime":{{"sec":0,"nsec":0}},"frame_locked":false,"metadata":[],"arrows":[],"cubes":[],"cylinders":[],"triangles":[],"texts":[],"models":[],"spheres":["#
        );
        for i in 0..n {
            let (r, g, bl) = match f.colouring {
                Colouring::Species => {
                    if f.radius[i] < mean_r {
                        (0.20, 0.45, 0.85)
                    } else {
                        (0.95, 0.55, 0.15)
                    }
                }
                Colouring::Signed { values, scale } => diverging(values[i] / scale),
            };
            let d = 2.0 * f.radius[i];
            if i > 0 {
                b.push(',');
            }
            let _ = write!(
                b,
                r#"{{"pose":{{"position":{{"x":{},"y":{},"z":0}},"orientation":{{"x":0,"y":0,"z":0,"w":1}}}},"size":{{"x":{d},"y":{d},"z":{}}},"color":{{"r":{r:.3},"g":{g:.3},"b":{bl:.3},"a":1}}}}"#,
                f.x[i],
                f.y[i],
                0.1 * d
            );
        }
        b.push_str(r#"],"lines":["#);
        for (k, radius) in [f.r_in, f.r_out].into_iter().enumerate() {
            if k > 0 {
                b.push(',');
            }
            b.push_str(r#"{"type":1,"pose":{"position":{"x":0,"y":0,"z":0},"orientation":{"x":0,"y":0,"z":0,"w":1}},"thickness":0.15,"scale_invariant":false,"color":{"r":0.1,"g":0.1,"b":0.1,"a":1},"colors":[],"indices":[],"points":["#);
            const SEGMENTS: usize = 180;
            for s in 0..SEGMENTS {
                let a = 2.0 * std::f64::consts::PI * s as f64 / SEGMENTS as f64;
                if s > 0 {
                    b.push(',');
                }
                let _ = write!(b, r#"{{"x":{},"y":{},"z":0}}"#, radius * a.cos(), radius * a.sin());
            }
            b.push_str("]}");
        }
        b.push_str("]}]}");
        let header = mcap::records::MessageHeader {
            channel_id: self.disks,
            sequence: self.frame_seq,
            log_time: t,
            publish_time: t,
        };
        self.frame_seq += 1;
        self.writer
            .write_to_known_channel(&header, self.buf.as_bytes())
            .map_err(|source| StoreError::Mcap {
                path: self.path.clone(),
                source,
            })
    }

    /// Closes the MCAP file (summary, indexes) and moves it into place.
    fn finish(mut self) -> Result<PathBuf, StoreError> {
        self.writer.finish().map_err(|source| StoreError::Mcap {
            path: self.path.clone(),
            source,
        })?;
        let file = self.writer.into_inner();
        file.commit()?;
        Ok(self.path)
    }
}

/// Blue (-1) through white (0) to red (+1).
fn diverging(v: f64) -> (f64, f64, f64) {
    let v = if v.is_finite() { v.clamp(-1.0, 1.0) } else { 0.0 };
    if v < 0.0 { (1.0 + v, 1.0 + v, 1.0) } else { (1.0, 1.0 - v, 1.0 - v) }
}
