//! Streaming reader of LAMMPS `dump custom` text files.
//!
//! A frame is `ITEM: TIMESTEP`, `ITEM: NUMBER OF ATOMS`, `ITEM: BOX BOUNDS ...` and
//! `ITEM: ATOMS <columns>`, optionally preceded by `ITEM: UNITS` and `ITEM: TIME`. The columns
//! may come in any order; `id` and a position (`x`/`y`, or `xu`/`yu`, or scaled `xs`/`ys`) are
//! required, `type radius vx vy fx fy` are read when present, anything else is skipped.
//! [`DumpReader`] yields one [`Frame`] at a time, so a long trajectory is never held whole in
//! memory.
//!
//! kappa's own trajectories carry the wall radii on the box line, after the boundary flags:
//! `ITEM: BOX BOUNDS ff ff pp r_in=4.25 r_out=20.5` ([`Walls`]). That line is the one place
//! every reader tolerates extra words: LAMMPS's `read_dump`/`rerun` look only at the character
//! after `BOX BOUNDS ` (an `x` would mean a triclinic box) and take every other line at a fixed
//! position, and OVITO takes the first three words as periodicity flags, while its format check
//! wants `ITEM: TIMESTEP`, `UNITS` or `TIME` on the first line (so no `#` comment above it).

use std::collections::HashMap;
use std::io::{BufRead, BufReader, Write};
use std::path::Path;

use crate::data::BoxBounds;
use crate::error::{LammpsError, ParseErrorKind};
use crate::lines::{LineSource, preallocation};
use crate::number::push_g17;

/// The two walls of the annulus, centred at the origin.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Walls {
    /// Inner wall radius r_in \[length\].
    pub r_in: f64,
    /// Outer wall radius r_out \[length\].
    pub r_out: f64,
}

/// One frame of a dump, rows in file order.
#[derive(Debug, Clone, PartialEq)]
pub struct Frame {
    /// The time step number.
    pub timestep: u64,
    /// The simulation time, when the dump has `ITEM: TIME` (`dump_modify time yes`).
    pub time: Option<f64>,
    /// The box (lower and upper bounds; tilt factors of a triclinic box are not kept).
    pub bounds: BoxBounds,
    /// The walls, when the box line carries them (kappa's trajectories).
    pub walls: Option<Walls>,
    /// Atom ids.
    pub id: Vec<u64>,
    /// Atom types, when dumped (kappa's: 1 the small disks, 2 the large).
    pub atom_type: Option<Vec<u32>>,
    /// Radii \[length\], when dumped.
    pub radius: Option<Vec<f64>>,
    /// Position x \[length\] (unscaled).
    pub x: Vec<f64>,
    /// Position y \[length\] (unscaled).
    pub y: Vec<f64>,
    /// Velocity x, when dumped.
    pub vx: Option<Vec<f64>>,
    /// Velocity y, when dumped.
    pub vy: Option<Vec<f64>>,
    /// Force x, when dumped.
    pub fx: Option<Vec<f64>>,
    /// Force y, when dumped.
    pub fy: Option<Vec<f64>>,
}

impl Frame {
    /// Number of atoms.
    pub fn len(&self) -> usize {
        self.id.len()
    }

    /// Whether the frame has no atoms.
    pub fn is_empty(&self) -> bool {
        self.id.is_empty()
    }

    /// The frame's positions in the order of `ids` (for example a reference data file's, to
    /// form displacements). The frame must hold exactly those atoms: a missing or an extra id
    /// is an [`LammpsError::IdMismatch`].
    pub fn positions_for(&self, ids: &[u64]) -> Result<(Vec<f64>, Vec<f64>), LammpsError> {
        let mismatch = |reason: String| LammpsError::IdMismatch {
            timestep: self.timestep,
            reason,
        };
        if self.id.len() != ids.len() {
            return Err(mismatch(format!("{} atoms, the reference has {}", self.id.len(), ids.len())));
        }
        if self.id == ids {
            return Ok((self.x.clone(), self.y.clone()));
        }
        let index: HashMap<u64, usize> = self.id.iter().enumerate().map(|(i, &id)| (id, i)).collect();
        let mut x = Vec::with_capacity(ids.len());
        let mut y = Vec::with_capacity(ids.len());
        for &id in ids {
            let Some(&i) = index.get(&id) else {
                return Err(mismatch(format!("atom id {id} of the reference is missing")));
            };
            x.push(self.x[i]);
            y.push(self.y[i]);
        }
        Ok((x, y))
    }

    /// Writes the frame as LAMMPS `dump custom` text (`ITEM: TIME` when `time` is set, the
    /// walls on the box line when set; columns `id`, `type` and `radius` when present, `x y`,
    /// then whichever of `vx vy fx fy` are present; floats as `%.17g`): kappa's trajectories
    /// for OVITO and LAMMPS, and synthetic ones for tests of tools that read LAMMPS dumps.
    pub fn write_to(&self, w: &mut impl Write) -> Result<(), LammpsError> {
        let n = self.id.len();
        let cols: Vec<(&str, &Vec<f64>)> = [("vx", &self.vx), ("vy", &self.vy), ("fx", &self.fx), ("fy", &self.fy)]
            .into_iter()
            .filter_map(|(name, c)| c.as_ref().map(|c| (name, c)))
            .collect();
        let short = |len: Option<usize>| len.is_some_and(|l| l != n);
        if self.x.len() != n
            || self.y.len() != n
            || cols.iter().any(|(_, c)| c.len() != n)
            || short(self.atom_type.as_ref().map(Vec::len))
            || short(self.radius.as_ref().map(Vec::len))
        {
            return Err(LammpsError::InvalidInput {
                what: "dump frame",
                reason: format!("every column must have {n} entries, one per id"),
            });
        }
        let mut s = String::with_capacity(64 * (n + 10));
        if let Some(t) = self.time {
            s.push_str("ITEM: TIME\n");
            push_g17(&mut s, t);
            s.push('\n');
        }
        s.push_str(&format!(
            "ITEM: TIMESTEP\n{}\nITEM: NUMBER OF ATOMS\n{n}\nITEM: BOX BOUNDS ff ff pp",
            self.timestep
        ));
        if let Some(walls) = self.walls {
            s.push_str(" r_in=");
            push_g17(&mut s, walls.r_in);
            s.push_str(" r_out=");
            push_g17(&mut s, walls.r_out);
        }
        s.push('\n');
        for k in 0..3 {
            push_g17(&mut s, self.bounds.lo[k]);
            s.push(' ');
            push_g17(&mut s, self.bounds.hi[k]);
            s.push('\n');
        }
        s.push_str("ITEM: ATOMS id");
        if self.atom_type.is_some() {
            s.push_str(" type");
        }
        if self.radius.is_some() {
            s.push_str(" radius");
        }
        s.push_str(" x y");
        for (name, _) in &cols {
            s.push(' ');
            s.push_str(name);
        }
        s.push('\n');
        for i in 0..n {
            s.push_str(&self.id[i].to_string());
            if let Some(t) = &self.atom_type {
                s.push(' ');
                s.push_str(&t[i].to_string());
            }
            let radius = self.radius.as_ref().map(|r| r[i]);
            for v in radius.into_iter().chain([self.x[i], self.y[i]]).chain(cols.iter().map(|(_, c)| c[i])) {
                s.push(' ');
                push_g17(&mut s, v);
            }
            s.push('\n');
        }
        w.write_all(s.as_bytes()).map_err(|source| LammpsError::Io {
            path: "<dump output>".into(),
            source,
        })
    }

    /// Reorders every column by increasing id (ids are unique, checked on reading).
    pub fn sort_by_id(&mut self) {
        if self.id.windows(2).all(|w| w[0] < w[1]) {
            return;
        }
        let mut order: Vec<usize> = (0..self.id.len()).collect();
        order.sort_by_key(|&i| self.id[i]);
        let permute = |v: &mut Vec<f64>| *v = order.iter().map(|&i| v[i]).collect();
        permute(&mut self.x);
        permute(&mut self.y);
        for col in [&mut self.radius, &mut self.vx, &mut self.vy, &mut self.fx, &mut self.fy].into_iter().flatten() {
            permute(col);
        }
        if let Some(t) = &mut self.atom_type {
            *t = order.iter().map(|&i| t[i]).collect();
        }
        self.id = order.iter().map(|&i| self.id[i]).collect();
    }
}

/// Which quantity a dump column holds.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Column {
    Id,
    Type,
    Radius,
    X,
    Y,
    Xs,
    Ys,
    Vx,
    Vy,
    Fx,
    Fy,
    Other,
}

/// Iterator over the frames of a dump file; stops after the first error.
pub struct DumpReader<R> {
    src: LineSource<R>,
    done: bool,
}

impl DumpReader<BufReader<std::fs::File>> {
    /// Opens a dump file.
    pub fn open(path: impl AsRef<Path>) -> Result<Self, LammpsError> {
        let path = path.as_ref();
        let file = std::fs::File::open(path).map_err(|source| LammpsError::Io {
            path: path.to_path_buf(),
            source,
        })?;
        Ok(Self::new(BufReader::new(file), path))
    }
}

impl<R: BufRead> DumpReader<R> {
    /// Reads from any buffered reader; `name` is used in error messages.
    pub fn new(reader: R, name: impl AsRef<Path>) -> Self {
        Self {
            src: LineSource::new(reader, name.as_ref()),
            done: false,
        }
    }

    /// Advances to the next non-blank line, `Ok(false)` at the end of the file.
    fn next_nonblank(&mut self) -> Result<bool, LammpsError> {
        while self.src.advance()? {
            if !self.src.buf.trim().is_empty() {
                return Ok(true);
            }
        }
        Ok(false)
    }

    /// The next line, which must exist: `what` says what was expected if the file ends.
    fn require_line(&mut self, what: &'static str, expected: usize, found: usize) -> Result<(), LammpsError> {
        if self.src.advance()? {
            Ok(())
        } else {
            Err(self.src.err(ParseErrorKind::Truncated { what, expected, found }))
        }
    }

    /// The item name of the current line, which must be `ITEM: ...`.
    fn item(&self) -> Result<String, LammpsError> {
        match self.src.buf.trim().strip_prefix("ITEM:") {
            Some(rest) => Ok(rest.trim().to_string()),
            None => Err(self.src.err(ParseErrorKind::Unexpected {
                expected: "an `ITEM:` line",
                found: self.src.buf.trim().to_string(),
            })),
        }
    }

    fn expect_item(&mut self, name: &'static str, expected: &'static str) -> Result<String, LammpsError> {
        if !self.next_nonblank()? {
            return Err(self.src.err(ParseErrorKind::Truncated {
                what: "a dump frame",
                expected: 1,
                found: 0,
            }));
        }
        let item = self.item()?;
        if item.starts_with(name) {
            Ok(item)
        } else {
            Err(self.src.err(ParseErrorKind::Unexpected {
                expected,
                found: self.src.buf.trim().to_string(),
            }))
        }
    }

    /// The walls named after the box's boundary flags (`r_in=R r_out=R`), if both are there.
    fn walls(&self, rest: &str) -> Result<Option<Walls>, LammpsError> {
        let (mut r_in, mut r_out) = (None, None);
        for word in rest.split_whitespace() {
            if let Some(v) = word.strip_prefix("r_in=") {
                r_in = Some(self.src.float(v, "r_in")?);
            } else if let Some(v) = word.strip_prefix("r_out=") {
                r_out = Some(self.src.float(v, "r_out")?);
            }
        }
        Ok(r_in.zip(r_out).map(|(r_in, r_out)| Walls { r_in, r_out }))
    }

    fn read_frame(&mut self) -> Result<Option<Frame>, LammpsError> {
        if !self.next_nonblank()? {
            return Ok(None);
        }
        let mut item = self.item()?;
        let mut time = None;
        // Optional items before TIMESTEP (dump_modify units yes / time yes).
        while item == "UNITS" || item == "TIME" {
            self.require_line("an ITEM: UNITS or ITEM: TIME value", 1, 0)?;
            if item == "TIME" {
                time = Some(self.src.float(self.src.buf.trim(), "time")?);
            }
            item = self.expect_item("", "an `ITEM:` line")?;
        }
        if item != "TIMESTEP" {
            return Err(self.src.err(ParseErrorKind::Unexpected {
                expected: "`ITEM: TIMESTEP`",
                found: self.src.buf.trim().to_string(),
            }));
        }
        self.require_line("ITEM: TIMESTEP", 1, 0)?;
        let timestep: u64 = self.src.int(self.src.buf.trim(), "time step")?;

        self.expect_item("NUMBER OF ATOMS", "`ITEM: NUMBER OF ATOMS`")?;
        self.require_line("ITEM: NUMBER OF ATOMS", 1, 0)?;
        let n = self.src.atom_count(self.src.buf.trim(), "atom count")?;

        let box_item = self.expect_item("BOX BOUNDS", "`ITEM: BOX BOUNDS`")?;
        let walls = self.walls(&box_item["BOX BOUNDS".len()..])?;
        let mut bounds = BoxBounds::default();
        for k in 0..3 {
            self.require_line("ITEM: BOX BOUNDS", 3, k)?;
            let tokens: Vec<&str> = self.src.buf.split_whitespace().collect();
            if tokens.len() != 2 && tokens.len() != 3 {
                return Err(self.src.err(ParseErrorKind::ColumnCount {
                    what: "box bounds line (lo hi [tilt])",
                    expected: "2 or 3".into(),
                    found: tokens.len(),
                }));
            }
            bounds.lo[k] = self.src.float(tokens[0], "box lower bound")?;
            bounds.hi[k] = self.src.float(tokens[1], "box upper bound")?;
        }

        let item = self.expect_item("ATOMS", "`ITEM: ATOMS <columns>`")?;
        let names: Vec<&str> = item["ATOMS".len()..].split_whitespace().collect();
        let columns: Vec<Column> = names
            .iter()
            .map(|c| match *c {
                "id" => Column::Id,
                "type" => Column::Type,
                "radius" => Column::Radius,
                "x" | "xu" => Column::X,
                "y" | "yu" => Column::Y,
                "xs" | "xsu" => Column::Xs,
                "ys" | "ysu" => Column::Ys,
                "vx" => Column::Vx,
                "vy" => Column::Vy,
                "fx" => Column::Fx,
                "fy" => Column::Fy,
                _ => Column::Other,
            })
            .collect();
        let has = |c: Column| columns.contains(&c);
        if !has(Column::Id) {
            return Err(self.src.err(ParseErrorKind::MissingColumn("id")));
        }
        if !has(Column::X) && !has(Column::Xs) {
            return Err(self.src.err(ParseErrorKind::MissingColumn("x")));
        }
        if !has(Column::Y) && !has(Column::Ys) {
            return Err(self.src.err(ParseErrorKind::MissingColumn("y")));
        }
        let cap = preallocation(n);
        let opt = |c: Column| has(c).then(|| Vec::with_capacity(cap));
        let mut frame = Frame {
            timestep,
            time,
            bounds,
            walls,
            id: Vec::with_capacity(cap),
            atom_type: has(Column::Type).then(|| Vec::with_capacity(cap)),
            radius: opt(Column::Radius),
            x: Vec::with_capacity(cap),
            y: Vec::with_capacity(cap),
            vx: opt(Column::Vx),
            vy: opt(Column::Vy),
            fx: opt(Column::Fx),
            fy: opt(Column::Fy),
        };
        let (lx, ly) = (bounds.hi[0] - bounds.lo[0], bounds.hi[1] - bounds.lo[1]);
        let mut first_line: HashMap<u64, usize> = HashMap::with_capacity(cap);
        for k in 0..n {
            self.require_line("ITEM: ATOMS", n, k)?;
            let src = &self.src;
            let mut count = 0;
            for (token, col) in src.buf.split_whitespace().zip(columns.iter().chain(std::iter::repeat(&Column::Other))) {
                count += 1;
                match col {
                    Column::Id => {
                        let id = src.atom_id(token)?;
                        if let Some(first) = first_line.insert(id, src.line_no) {
                            return Err(src.err(ParseErrorKind::DuplicateId { id, first_line: first }));
                        }
                        frame.id.push(id);
                    }
                    Column::Type => {
                        let t = src.int(token, "type")?;
                        frame.atom_type.as_mut().expect("column present").push(t);
                    }
                    Column::Radius => frame.radius.as_mut().expect("column present").push(src.float(token, "radius")?),
                    Column::X => frame.x.push(src.float(token, "x")?),
                    Column::Y => frame.y.push(src.float(token, "y")?),
                    Column::Xs => frame.x.push(bounds.lo[0] + src.float(token, "xs")? * lx),
                    Column::Ys => frame.y.push(bounds.lo[1] + src.float(token, "ys")? * ly),
                    Column::Vx => frame.vx.as_mut().expect("column present").push(src.float(token, "vx")?),
                    Column::Vy => frame.vy.as_mut().expect("column present").push(src.float(token, "vy")?),
                    Column::Fx => frame.fx.as_mut().expect("column present").push(src.float(token, "fx")?),
                    Column::Fy => frame.fy.as_mut().expect("column present").push(src.float(token, "fy")?),
                    Column::Other => {}
                }
            }
            if count != columns.len() {
                return Err(src.err(ParseErrorKind::ColumnCount {
                    what: "dump atom line (as many as ITEM: ATOMS names)",
                    expected: columns.len().to_string(),
                    found: count,
                }));
            }
        }
        Ok(Some(frame))
    }
}

impl<R: BufRead> Iterator for DumpReader<R> {
    type Item = Result<Frame, LammpsError>;

    fn next(&mut self) -> Option<Self::Item> {
        if self.done {
            return None;
        }
        match self.read_frame() {
            Ok(Some(frame)) => Some(Ok(frame)),
            Ok(None) => {
                self.done = true;
                None
            }
            Err(e) => {
                self.done = true;
                Some(Err(e))
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const TWO_FRAMES: &str = "\
ITEM: TIMESTEP
0
ITEM: NUMBER OF ATOMS
2
ITEM: BOX BOUNDS ff ff pp
-2.5000000000000000e+01 2.5000000000000000e+01
-2.5e+01 2.5e+01
-0.5 0.5
ITEM: ATOMS fy id y x vx vy fx type
0.25 2 -1.5 1.5 0.1 0.2 0.3 1
-0.25 1 2.5 -3.5 1e-3 2e-3 3e-3 2
ITEM: TIMESTEP
1000
ITEM: NUMBER OF ATOMS
2
ITEM: BOX BOUNDS ff ff pp
-25 25
-25 25
-0.5 0.5
ITEM: ATOMS id x y vx vy fx fy type
1 -3.25 2.5 0 0 0 0 2
2 1.5 -1.5 0 0 0 0 1
";

    fn frames(text: &str) -> Vec<Result<Frame, LammpsError>> {
        DumpReader::new(text.as_bytes(), "test.dump").collect()
    }

    fn err_of(text: &str) -> (usize, ParseErrorKind) {
        match frames(text).pop() {
            Some(Err(LammpsError::Parse { line, kind, .. })) => (line, kind),
            other => panic!("expected a parse error, got {other:?}"),
        }
    }

    #[test]
    fn reads_frames_with_any_column_order() {
        let fs: Vec<Frame> = frames(TWO_FRAMES).into_iter().map(Result::unwrap).collect();
        assert_eq!(fs.len(), 2);
        let mut f = fs[0].clone();
        assert_eq!(f.timestep, 0);
        assert_eq!(f.bounds.lo, [-25.0, -25.0, -0.5]);
        assert_eq!(f.id, [2, 1]);
        f.sort_by_id();
        assert_eq!(f.id, [1, 2]);
        assert_eq!(f.x, [-3.5, 1.5]);
        assert_eq!(f.y, [2.5, -1.5]);
        assert_eq!(f.vx.as_deref(), Some(&[1e-3, 0.1][..]));
        assert_eq!(f.fy.as_deref(), Some(&[-0.25, 0.25][..]));
        assert_eq!(fs[1].timestep, 1000);
        assert_eq!(fs[1].x, [-3.25, 1.5]);
    }

    #[test]
    fn written_frames_read_back_exactly() {
        let mut f = frames(TWO_FRAMES).remove(0).unwrap();
        f.time = Some(0.1);
        f.x[0] = 1.0 / 3.0;
        let mut g = f.clone();
        g.timestep = 7;
        g.fx = None;
        g.fy = None;
        let mut buf = Vec::new();
        f.write_to(&mut buf).unwrap();
        g.write_to(&mut buf).unwrap();
        let back: Vec<Frame> = DumpReader::new(buf.as_slice(), "mem").map(Result::unwrap).collect();
        assert_eq!(back, vec![f.clone(), g]);
        f.vx.as_mut().unwrap().pop();
        assert!(matches!(f.write_to(&mut Vec::new()), Err(LammpsError::InvalidInput { .. })));
    }

    /// kappa's trajectory frames: types, radii and the walls come back exactly, and the walls
    /// ride on the box line after the three boundary flags, where LAMMPS and OVITO ignore them.
    #[test]
    fn types_radii_and_walls_read_back_exactly() {
        let mut f = frames(TWO_FRAMES).remove(0).unwrap();
        f.atom_type = Some(vec![2, 1]);
        f.radius = Some(vec![0.7, 0.5]);
        f.walls = Some(Walls {
            r_in: 4.0 + 1.0 / 3.0,
            r_out: 25.0,
        });
        f.time = Some(0.5);
        let mut buf = Vec::new();
        f.write_to(&mut buf).unwrap();
        let text = String::from_utf8(buf.clone()).unwrap();
        let lines: Vec<&str> = text.lines().collect();
        assert_eq!(lines[0..2], ["ITEM: TIME", "0.5"]);
        assert_eq!(lines[6], "ITEM: BOX BOUNDS ff ff pp r_in=4.333333333333333 r_out=25");
        assert_eq!(lines[10], "ITEM: ATOMS id type radius x y vx vy fx fy");
        let back: Vec<Frame> = DumpReader::new(buf.as_slice(), "mem").map(Result::unwrap).collect();
        assert_eq!(back, vec![f.clone()]);
        // A box line without walls reads as none; a bad wall radius is refused at its line.
        assert_eq!(frames(TWO_FRAMES)[0].as_ref().unwrap().walls, None);
        let bad = text.replace("r_in=4.333333333333333", "r_in=four");
        assert!(matches!(err_of(&bad), (7, ParseErrorKind::BadNumber { field: "r_in", .. })));
        f.radius.as_mut().unwrap().pop();
        assert!(matches!(f.write_to(&mut Vec::new()), Err(LammpsError::InvalidInput { .. })));
    }

    #[test]
    fn positions_in_reference_order() {
        let f = frames(TWO_FRAMES).remove(0).unwrap();
        assert_eq!(f.positions_for(&[1, 2]).unwrap(), (vec![-3.5, 1.5], vec![2.5, -1.5]));
        assert_eq!(f.positions_for(&[2, 1]).unwrap(), (vec![1.5, -3.5], vec![-1.5, 2.5]));
        assert!(matches!(f.positions_for(&[1, 3]), Err(LammpsError::IdMismatch { timestep: 0, .. })));
        assert!(matches!(f.positions_for(&[1]), Err(LammpsError::IdMismatch { .. })));
    }

    #[test]
    fn optional_columns_scaled_positions_and_time() {
        let text = "ITEM: UNITS\nlj\nITEM: TIME\n0.5\nITEM: TIMESTEP\n500\nITEM: NUMBER OF ATOMS\n1\n\
                    ITEM: BOX BOUNDS ff ff pp\n-10 10\n0 4\n-0.5 0.5\nITEM: ATOMS id xs ys\n7 0.25 0.5\n";
        let f = frames(text).pop().unwrap().unwrap();
        assert_eq!((f.timestep, f.time), (500, Some(0.5)));
        assert_eq!((f.x[0], f.y[0]), (-5.0, 2.0));
        assert!(f.vx.is_none() && f.fx.is_none());
    }

    #[test]
    fn truncated_frame() {
        let text: String = TWO_FRAMES.lines().take(21).map(|l| format!("{l}\n")).collect();
        let fs = frames(&text);
        assert!(fs[0].is_ok());
        assert!(matches!(
            fs[1],
            Err(LammpsError::Parse {
                line: 21,
                kind: ParseErrorKind::Truncated {
                    what: "ITEM: ATOMS",
                    expected: 2,
                    found: 1
                },
                ..
            })
        ));
        let text: String = TWO_FRAMES.lines().take(14).map(|l| format!("{l}\n")).collect();
        assert_eq!(
            err_of(&text),
            (
                14,
                ParseErrorKind::Truncated {
                    what: "ITEM: NUMBER OF ATOMS",
                    expected: 1,
                    found: 0
                }
            )
        );
    }

    #[test]
    fn wrong_column_count_and_bad_number() {
        let text = TWO_FRAMES.replace("0.25 2 -1.5 1.5 0.1 0.2 0.3 1", "0.25 2 -1.5 1.5 0.1 0.2 0.3");
        assert_eq!(
            err_of(&text),
            (
                10,
                ParseErrorKind::ColumnCount {
                    what: "dump atom line (as many as ITEM: ATOMS names)",
                    expected: "8".into(),
                    found: 7
                }
            )
        );
        let text = TWO_FRAMES.replace("1 -3.25 2.5", "1 -3.2.5 2.5");
        assert_eq!(
            err_of(&text),
            (
                21,
                ParseErrorKind::BadNumber {
                    field: "x",
                    text: "-3.2.5".into()
                }
            )
        );
        let text = TWO_FRAMES.replace("1 -3.25 2.5", "1 nan 2.5");
        assert_eq!(
            err_of(&text),
            (
                21,
                ParseErrorKind::NotFinite {
                    field: "x",
                    text: "nan".into()
                }
            )
        );
    }

    #[test]
    fn missing_columns_duplicates_and_garbage() {
        let text = TWO_FRAMES.replace("ITEM: ATOMS fy id y x", "ITEM: ATOMS fy id y q");
        assert_eq!(err_of(&text), (9, ParseErrorKind::MissingColumn("x")));
        let text = TWO_FRAMES.replace("-0.25 1 2.5", "-0.25 2 2.5");
        assert_eq!(err_of(&text), (11, ParseErrorKind::DuplicateId { id: 2, first_line: 10 }));
        let text = TWO_FRAMES.replace(
            "ITEM: NUMBER OF ATOMS\n2\nITEM: BOX BOUNDS ff ff pp\n-25",
            "ITEM: NUMBER OF ATOMS\n2\nITEM: BOX\n-25",
        );
        assert!(matches!(err_of(&text), (16, ParseErrorKind::Unexpected { .. })));
        assert!(frames("").is_empty());
        assert!(matches!(err_of("hello\n"), (1, ParseErrorKind::Unexpected { .. })));
    }

    /// `NUMBER OF ATOMS` of 1e18 used to abort on the allocation; now it is refused at its
    /// line, and a count within the limit that the file does not live up to is a truncation.
    #[test]
    fn huge_atom_counts_are_refused_before_any_allocation() {
        let text = TWO_FRAMES.replacen("ITEM: NUMBER OF ATOMS\n2", "ITEM: NUMBER OF ATOMS\n1000000000000000000", 1);
        assert_eq!(
            err_of(&text),
            (
                4,
                ParseErrorKind::TooMany {
                    field: "atom count",
                    found: 1_000_000_000_000_000_000,
                    limit: 50_000_000
                }
            )
        );
        let text = TWO_FRAMES.replacen("ITEM: NUMBER OF ATOMS\n2", "ITEM: NUMBER OF ATOMS\n49999999", 1);
        assert!(matches!(frames(&text)[0], Err(LammpsError::Parse { line: 12.., .. })), "{:?}", frames(&text)[0]);
    }
}
