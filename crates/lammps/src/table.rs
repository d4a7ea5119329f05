//! kappa's per-disk text output: one line per disk, sorted by id, `id x y vx vy fx fy`,
//! tab-separated, every float as C's `%.17g` (exact round trip, and byte-comparable with a
//! LAMMPS dump written with `dump_modify format float %.17g`). No header line.

use std::io::{BufRead, BufReader, Write};
use std::path::Path;

use crate::dump::Frame;
use crate::error::{LammpsError, ParseErrorKind};
use crate::lines::{LineSource, strip_comment};
use crate::number::push_g17;

/// Per-disk positions, velocities and forces, structure of arrays.
///
/// Kept apart from [`crate::Disks`] on purpose: a table is a result (forces, no radii), read
/// from and compared with a LAMMPS dump; `Disks` is a state to export (radii, no forces).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct DiskTable {
    /// Atom ids.
    pub id: Vec<u64>,
    /// Position x \[length\].
    pub x: Vec<f64>,
    /// Position y \[length\].
    pub y: Vec<f64>,
    /// Velocity x \[length/time\].
    pub vx: Vec<f64>,
    /// Velocity y \[length/time\].
    pub vy: Vec<f64>,
    /// Force x \[force\].
    pub fx: Vec<f64>,
    /// Force y \[force\].
    pub fy: Vec<f64>,
}

impl DiskTable {
    /// Number of rows.
    pub fn len(&self) -> usize {
        self.id.len()
    }

    /// Whether the table is empty.
    pub fn is_empty(&self) -> bool {
        self.id.is_empty()
    }

    /// The table of a dump frame that has all of `vx vy fx fy`, rows sorted by id;
    /// `None` when a column is missing.
    pub fn from_frame(frame: &Frame) -> Option<Self> {
        let mut f = frame.clone();
        f.sort_by_id();
        Some(Self {
            id: f.id,
            x: f.x,
            y: f.y,
            vx: f.vx?,
            vy: f.vy?,
            fx: f.fx?,
            fy: f.fy?,
        })
    }

    fn check_lengths(&self) -> Result<(), LammpsError> {
        let n = self.id.len();
        for (name, len) in [
            ("x", self.x.len()),
            ("y", self.y.len()),
            ("vx", self.vx.len()),
            ("vy", self.vy.len()),
            ("fx", self.fx.len()),
            ("fy", self.fy.len()),
        ] {
            if len != n {
                return Err(LammpsError::InvalidInput {
                    what: "disk table",
                    reason: format!("{name} has {len} entries but id has {n}"),
                });
            }
        }
        Ok(())
    }

    /// Writes the table, rows in increasing id order whatever their order here.
    pub fn write_to(&self, w: &mut impl Write) -> Result<(), LammpsError> {
        self.check_lengths()?;
        let mut order: Vec<usize> = (0..self.len()).collect();
        order.sort_by_key(|&i| self.id[i]);
        if let Some(w2) = order.windows(2).find(|w2| self.id[w2[0]] == self.id[w2[1]]) {
            return Err(LammpsError::InvalidInput {
                what: "disk table",
                reason: format!("id {} appears twice", self.id[w2[0]]),
            });
        }
        let io = |source| LammpsError::Io {
            path: "<disk table output>".into(),
            source,
        };
        let mut line = String::with_capacity(160);
        for i in order {
            line.clear();
            line.push_str(&self.id[i].to_string());
            for v in [self.x[i], self.y[i], self.vx[i], self.vy[i], self.fx[i], self.fy[i]] {
                line.push('\t');
                push_g17(&mut line, v);
            }
            line.push('\n');
            w.write_all(line.as_bytes()).map_err(io)?;
        }
        Ok(())
    }

    /// Writes the table to a file.
    pub fn write(&self, path: impl AsRef<Path>) -> Result<(), LammpsError> {
        let path = path.as_ref();
        let io = |source| LammpsError::Io {
            path: path.to_path_buf(),
            source,
        };
        let mut w = std::io::BufWriter::new(std::fs::File::create(path).map_err(io)?);
        self.write_to(&mut w).map_err(|e| match e {
            LammpsError::Io { source, .. } => io(source),
            other => other,
        })?;
        w.flush().map_err(io)
    }

    /// Reads a table from a file.
    pub fn read(path: impl AsRef<Path>) -> Result<Self, LammpsError> {
        let path = path.as_ref();
        let file = std::fs::File::open(path).map_err(|source| LammpsError::Io {
            path: path.to_path_buf(),
            source,
        })?;
        Self::from_reader(BufReader::new(file), path)
    }

    /// Reads a table; `name` is used in error messages. Blank lines and `#` comments are
    /// skipped; ids must increase strictly; NaN and infinities are errors.
    pub fn from_reader(reader: impl BufRead, name: impl AsRef<Path>) -> Result<Self, LammpsError> {
        let mut src = LineSource::new(reader, name.as_ref());
        let mut t = Self::default();
        const NAMES: [&str; 6] = ["x", "y", "vx", "vy", "fx", "fy"];
        while src.advance()? {
            let content = strip_comment(&src.buf);
            let tokens: Vec<&str> = content.split_whitespace().collect();
            if tokens.is_empty() {
                continue;
            }
            if tokens.len() != 7 {
                return Err(src.err(ParseErrorKind::ColumnCount {
                    what: "disk line (id x y vx vy fx fy)",
                    expected: "7".into(),
                    found: tokens.len(),
                }));
            }
            let id = src.atom_id(tokens[0])?;
            if let Some(&previous) = t.id.last()
                && id <= previous
            {
                return Err(src.err(ParseErrorKind::NotSorted { id, previous }));
            }
            let mut v = [0.0; 6];
            for k in 0..6 {
                v[k] = src.float(tokens[k + 1], NAMES[k])?;
            }
            t.id.push(id);
            for (col, val) in [&mut t.x, &mut t.y, &mut t.vx, &mut t.vy, &mut t.fx, &mut t.fy].into_iter().zip(v) {
                col.push(val);
            }
        }
        Ok(t)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sample() -> DiskTable {
        DiskTable {
            id: vec![3, 1, 2],
            x: vec![0.1, -1.0 / 3.0, 1e-300],
            y: vec![1e22, 2.0, -0.0],
            vx: vec![1e-17, 0.0, -5.5],
            vy: vec![3.0, 5e-324, 1e10],
            fx: vec![1.0, 2.0, 3.0],
            fy: vec![-1.0, -2.0, 123456.789],
        }
    }

    #[test]
    fn round_trips_sorted_and_exact() {
        let t = sample();
        let mut buf = Vec::new();
        t.write_to(&mut buf).unwrap();
        let text = String::from_utf8(buf.clone()).unwrap();
        let first = text.lines().next().unwrap();
        assert_eq!(first, "1\t-0.33333333333333331\t2\t0\t4.9406564584124654e-324\t2\t-2");
        let back = DiskTable::from_reader(buf.as_slice(), "mem").unwrap();
        assert_eq!(back.id, [1, 2, 3]);
        let j = [1usize, 2, 0];
        for i in 0..3 {
            for (a, b) in [
                (&back.x, &t.x),
                (&back.y, &t.y),
                (&back.vx, &t.vx),
                (&back.vy, &t.vy),
                (&back.fx, &t.fx),
                (&back.fy, &t.fy),
            ] {
                assert_eq!(a[i].to_bits(), b[j[i]].to_bits());
            }
        }
    }

    #[test]
    fn malformed_tables() {
        let err = |text: &str| match DiskTable::from_reader(text.as_bytes(), "t.tsv") {
            Err(LammpsError::Parse { line, kind, .. }) => (line, kind),
            other => panic!("{other:?}"),
        };
        assert!(matches!(err("1\t0\t0\t0\t0\t0\n"), (1, ParseErrorKind::ColumnCount { found: 6, .. })));
        assert_eq!(
            err("1 0 0 0 0 0 0\n\n2 0 0 0 x 0 0\n"),
            (3, ParseErrorKind::BadNumber { field: "vy", text: "x".into() })
        );
        assert_eq!(err("2 0 0 0 0 0 0\n1 0 0 0 0 0 0\n"), (2, ParseErrorKind::NotSorted { id: 1, previous: 2 }));
        assert_eq!(
            err("1 0 0 0 0 inf 0\n"),
            (
                1,
                ParseErrorKind::NotFinite {
                    field: "fx",
                    text: "inf".into()
                }
            )
        );
        let mut t = sample();
        t.id[0] = 1;
        assert!(matches!(t.write_to(&mut Vec::new()), Err(LammpsError::InvalidInput { .. })));
        t.fy.pop();
        assert!(matches!(t.write_to(&mut Vec::new()), Err(LammpsError::InvalidInput { .. })));
    }
}
