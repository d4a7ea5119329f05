//! Trajectory segments as LAMMPS `dump custom` text, for OVITO (and LAMMPS's `read_dump`):
//! `id type radius x y vx vy fx fy` per disk, the wall radii on the box line (the format is
//! kappa-lammps's; see its `dump` module for why they sit there).

use std::path::{Path, PathBuf};

use kappa_lammps::{BoxBounds, Frame, Walls};

use crate::StoreError;
use crate::atomic::AtomicFile;
use crate::trajectory_frame::DiskFrame;

/// One dump segment; the file appears at its path only on [`finish`](Self::finish).
pub(crate) struct DumpSegment {
    path: PathBuf,
    file: std::io::BufWriter<AtomicFile>,
}

impl DumpSegment {
    pub(crate) fn create(path: &Path) -> Result<Self, StoreError> {
        Ok(Self {
            path: path.to_owned(),
            file: std::io::BufWriter::new(AtomicFile::create(path)?),
        })
    }

    fn frame_error(&self, message: impl Into<String>) -> StoreError {
        StoreError::Frame {
            path: self.path.clone(),
            message: message.into(),
        }
    }

    /// Appends a frame; it must carry the disks' motion (ids, velocities, forces).
    pub(crate) fn write(&mut self, f: &DiskFrame<'_>) -> Result<(), StoreError> {
        let m = f
            .motion
            .ok_or_else(|| self.frame_error("a LAMMPS dump frame needs the disks' ids, velocities and forces"))?;
        let n = f.x.len();
        if [m.id.len(), m.vx.len(), m.vy.len(), m.fx.len(), m.fy.len()].iter().any(|&l| l != n) {
            return Err(self.frame_error(format!("the motion arrays do not all have the {n} entries of the positions")));
        }
        let h = kappa_lammps::box_half_width(f.radius, f.r_out);
        let frame = Frame {
            timestep: m.step,
            time: Some(f.time),
            bounds: BoxBounds {
                lo: [-h, -h, -0.5],
                hi: [h, h, 0.5],
            },
            walls: Some(Walls { r_in: f.r_in, r_out: f.r_out }),
            id: m.id.to_vec(),
            atom_type: Some(kappa_lammps::atom_types(f.radius)),
            radius: Some(f.radius.to_vec()),
            x: f.x.to_vec(),
            y: f.y.to_vec(),
            vx: Some(m.vx.to_vec()),
            vy: Some(m.vy.to_vec()),
            fx: Some(m.fx.to_vec()),
            fy: Some(m.fy.to_vec()),
        };
        frame.write_to(&mut self.file).map_err(|e| self.frame_error(e.to_string()))
    }

    /// Flushes the file and moves it into place.
    pub(crate) fn finish(self) -> Result<PathBuf, StoreError> {
        let path = self.path.clone();
        let file = self.file.into_inner().map_err(|e| StoreError::Io {
            op: "writing",
            path: path.clone(),
            source: e.into_error(),
        })?;
        file.commit()?;
        Ok(path)
    }
}
