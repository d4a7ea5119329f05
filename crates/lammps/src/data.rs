//! LAMMPS data files with `atom_style sphere`: reading any such file, writing kappa's states.
//!
//! The `Atoms` lines are `id type diameter density x y z [ix iy iz]`, the optional
//! `Velocities` lines `id vx vy vz [wx wy wz]`. Comments (`#` to the end of a line), blank
//! lines and any atom order are accepted. A disk's radius is half its diameter; LAMMPS's mass
//! would be `4/3 pi r^3 density`, but kappa forces every mass to 1 (docs/physics.md §1), so the density is
//! only carried along.

use std::collections::HashMap;
use std::io::{BufRead, BufReader, BufWriter, Write};
use std::path::Path;

use crate::error::{LammpsError, ParseErrorKind};
use crate::lines::{LineSource, preallocation, strip_comment};
use crate::number::push_g17;

/// An orthogonal simulation box.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BoxBounds {
    /// Lower bounds `xlo, ylo, zlo` \[length\].
    pub lo: [f64; 3],
    /// Upper bounds `xhi, yhi, zhi` \[length\].
    pub hi: [f64; 3],
}

impl Default for BoxBounds {
    /// LAMMPS's default when a data file gives no bounds: -0.5 to 0.5 in every direction.
    fn default() -> Self {
        Self { lo: [-0.5; 3], hi: [0.5; 3] }
    }
}

/// One atom of a `sphere` data file.
#[derive(Debug, Clone, PartialEq)]
pub struct SphereAtom {
    /// Atom id (positive, unique in the file).
    pub id: u64,
    /// Atom type, `1..=atom_types`.
    pub atom_type: u32,
    /// Diameter \[length\] (positive).
    pub diameter: f64,
    /// Density as written in the file \[mass/length^3\]; kappa ignores it (every mass is 1).
    pub density: f64,
    /// Position `x, y, z` \[length\].
    pub position: [f64; 3],
    /// Image flags (zero when the file has none).
    pub image: [i32; 3],
    /// Velocity \[length/time\] (zero without a `Velocities` section).
    pub velocity: [f64; 3],
    /// Angular velocity \[1/time\] (zero without a `Velocities` section or its last 3 columns).
    pub angular_velocity: [f64; 3],
}

impl SphereAtom {
    /// Radius = diameter / 2 \[length\].
    pub fn radius(&self) -> f64 {
        0.5 * self.diameter
    }
}

/// A whole data file, atoms sorted by id.
#[derive(Debug, Clone, PartialEq)]
pub struct DataFile {
    /// The first line of the file.
    pub title: String,
    /// Number of atom types in the header.
    pub atom_types: usize,
    /// The box.
    pub bounds: BoxBounds,
    /// The atoms in increasing id order, whatever the order in the file.
    pub atoms: Vec<SphereAtom>,
    /// Whether the file had a `Velocities` section.
    pub has_velocities: bool,
}

/// Disks in structure-of-arrays form: the exchange type between this crate and a simulator.
///
/// All vectors have the same length; row `i` is one disk. Masses are not carried: kappa's are 1.
/// (A result with forces is a [`crate::DiskTable`]: another set of columns, kept apart.)
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Disks {
    /// Atom ids (positive, unique).
    pub id: Vec<u64>,
    /// Position x \[length\].
    pub x: Vec<f64>,
    /// Position y \[length\].
    pub y: Vec<f64>,
    /// Velocity x \[length/time\].
    pub vx: Vec<f64>,
    /// Velocity y \[length/time\].
    pub vy: Vec<f64>,
    /// Radius \[length\] (positive).
    pub radius: Vec<f64>,
}

impl Disks {
    /// Number of disks.
    pub fn len(&self) -> usize {
        self.id.len()
    }

    /// Whether there are no disks.
    pub fn is_empty(&self) -> bool {
        self.id.is_empty()
    }

    /// Checks equal lengths, positive unique ids, finite values and positive radii.
    pub fn validate(&self) -> Result<(), LammpsError> {
        let bad = |reason: String| LammpsError::InvalidInput { what: "disks", reason };
        let n = self.id.len();
        for (name, len) in [
            ("x", self.x.len()),
            ("y", self.y.len()),
            ("vx", self.vx.len()),
            ("vy", self.vy.len()),
            ("radius", self.radius.len()),
        ] {
            if len != n {
                return Err(bad(format!("{name} has {len} entries but id has {n}")));
            }
        }
        let mut seen: HashMap<u64, usize> = HashMap::with_capacity(n);
        for i in 0..n {
            let id = self.id[i];
            if id == 0 {
                return Err(bad(format!("row {i}: LAMMPS atom ids start at 1, found 0")));
            }
            if let Some(first) = seen.insert(id, i) {
                return Err(bad(format!("id {id} appears at rows {first} and {i}")));
            }
            for (name, v) in [("x", self.x[i]), ("y", self.y[i]), ("vx", self.vx[i]), ("vy", self.vy[i])] {
                if !v.is_finite() {
                    return Err(bad(format!("row {i} (id {id}): {name} = {v}, must be finite")));
                }
            }
            let r = self.radius[i];
            if !(r.is_finite() && r > 0.0) {
                return Err(bad(format!("row {i} (id {id}): radius = {r}, must be positive and finite")));
            }
        }
        Ok(())
    }
}

/// LAMMPS atom types of disks of these radii: the distinct radii numbered in increasing order
/// (type 1 the smallest), as in kappa's data files and trajectories.
pub fn atom_types(radius: &[f64]) -> Vec<u32> {
    let mut radii: Vec<f64> = radius.to_vec();
    radii.sort_by(f64::total_cmp);
    radii.dedup();
    radius
        .iter()
        .map(|r| radii.binary_search_by(|p| p.total_cmp(r)).map_or(0, |t| t as u32 + 1))
        .collect()
}

/// Half the side of the square box around an outer wall of radius `r_out`: `r_out` plus the
/// largest diameter (room for a disk that presses into the outer wall).
pub fn box_half_width(radius: &[f64], r_out: f64) -> f64 {
    r_out + 2.0 * radius.iter().copied().fold(0.0, f64::max)
}

impl DataFile {
    /// Reads a data file from disk.
    pub fn read(path: impl AsRef<Path>) -> Result<Self, LammpsError> {
        let path = path.as_ref();
        let file = std::fs::File::open(path).map_err(|source| LammpsError::Io {
            path: path.to_path_buf(),
            source,
        })?;
        Self::from_reader(BufReader::new(file), path)
    }

    /// Parses a data file held in memory; `name` is used in error messages.
    pub fn parse_str(text: &str, name: impl AsRef<Path>) -> Result<Self, LammpsError> {
        Self::from_reader(text.as_bytes(), name.as_ref())
    }

    /// Parses a data file from any buffered reader; `name` is used in error messages.
    pub fn from_reader(reader: impl BufRead, name: impl AsRef<Path>) -> Result<Self, LammpsError> {
        Parser {
            src: LineSource::new(reader, name.as_ref()),
        }
        .parse()
    }

    /// The disks (radius = diameter / 2), in id order.
    pub fn disks(&self) -> Disks {
        let n = self.atoms.len();
        let mut d = Disks {
            id: Vec::with_capacity(n),
            x: Vec::with_capacity(n),
            y: Vec::with_capacity(n),
            vx: Vec::with_capacity(n),
            vy: Vec::with_capacity(n),
            radius: Vec::with_capacity(n),
        };
        for a in &self.atoms {
            d.id.push(a.id);
            d.x.push(a.position[0]);
            d.y.push(a.position[1]);
            d.vx.push(a.velocity[0]);
            d.vy.push(a.velocity[1]);
            d.radius.push(a.radius());
        }
        d
    }

    /// A 2D data file for disks inside an outer circle of radius `r_out` centred at the origin.
    ///
    /// The box is the square `[-h, h]^2` with `h = r_out + max diameter` (room for a disk that
    /// presses into the outer wall) and `z` in `[-0.5, 0.5]`; `z = 0`, image flags 0, angular
    /// velocities 0. Atom types number the distinct radii in increasing order (type 1 the
    /// smallest). The density makes LAMMPS's `4/3 pi r^3 density` equal 1, as `write_data` does
    /// for unit masses; decks still `set group all mass 1.0`, which is exact.
    pub fn from_disks(disks: &Disks, r_out: f64, title: &str) -> Result<Self, LammpsError> {
        disks.validate()?;
        if !(r_out.is_finite() && r_out > 0.0) {
            return Err(LammpsError::InvalidInput {
                what: "data file",
                reason: format!("r_out = {r_out}, must be positive and finite"),
            });
        }
        if title.contains('\n') {
            return Err(LammpsError::InvalidInput {
                what: "data file",
                reason: "the title must be a single line".into(),
            });
        }
        let types = atom_types(&disks.radius);
        let h = box_half_width(&disks.radius, r_out);
        let mut atoms: Vec<SphereAtom> = (0..disks.len())
            .map(|i| {
                let r = disks.radius[i];
                SphereAtom {
                    id: disks.id[i],
                    atom_type: types[i],
                    diameter: 2.0 * r,
                    density: 1.0 / (4.0 * std::f64::consts::PI / 3.0 * r * r * r),
                    position: [disks.x[i], disks.y[i], 0.0],
                    image: [0; 3],
                    velocity: [disks.vx[i], disks.vy[i], 0.0],
                    angular_velocity: [0.0; 3],
                }
            })
            .collect();
        atoms.sort_by_key(|a| a.id);
        Ok(Self {
            title: title.to_string(),
            atom_types: types.iter().copied().max().unwrap_or(1) as usize,
            bounds: BoxBounds {
                lo: [-h, -h, -0.5],
                hi: [h, h, 0.5],
            },
            atoms,
            has_velocities: true,
        })
    }

    /// Writes the file; every float with 17 significant digits, so it reads back bit for bit.
    pub fn write(&self, path: impl AsRef<Path>) -> Result<(), LammpsError> {
        let path = path.as_ref();
        let io = |source| LammpsError::Io {
            path: path.to_path_buf(),
            source,
        };
        let file = std::fs::File::create(path).map_err(io)?;
        let mut w = BufWriter::new(file);
        self.write_to(&mut w).map_err(io)?;
        w.flush().map_err(io)
    }

    /// Writes the file to any writer.
    pub fn write_to(&self, w: &mut impl Write) -> std::io::Result<()> {
        let mut s = String::with_capacity(128);
        writeln!(w, "{}", self.title)?;
        writeln!(w)?;
        writeln!(w, "{} atoms", self.atoms.len())?;
        writeln!(w, "{} atom types", self.atom_types)?;
        writeln!(w)?;
        for (k, name) in ["x", "y", "z"].iter().enumerate() {
            s.clear();
            push_g17(&mut s, self.bounds.lo[k]);
            s.push(' ');
            push_g17(&mut s, self.bounds.hi[k]);
            writeln!(w, "{s} {name}lo {name}hi")?;
        }
        writeln!(w)?;
        writeln!(w, "Atoms # sphere")?;
        writeln!(w)?;
        for a in &self.atoms {
            s.clear();
            use std::fmt::Write as _;
            let _ = write!(s, "{} {} ", a.id, a.atom_type);
            for v in [a.diameter, a.density, a.position[0], a.position[1], a.position[2]] {
                push_g17(&mut s, v);
                s.push(' ');
            }
            let _ = write!(s, "{} {} {}", a.image[0], a.image[1], a.image[2]);
            writeln!(w, "{s}")?;
        }
        if self.has_velocities {
            writeln!(w)?;
            writeln!(w, "Velocities")?;
            writeln!(w)?;
            for a in &self.atoms {
                s.clear();
                s.push_str(&a.id.to_string());
                for v in a.velocity.iter().chain(&a.angular_velocity) {
                    s.push(' ');
                    push_g17(&mut s, *v);
                }
                writeln!(w, "{s}")?;
            }
        }
        Ok(())
    }
}

/// Header keywords that count things a `sphere` data file for kappa must not have.
const FORBIDDEN_COUNTS: [&str; 8] = ["bonds", "angles", "dihedrals", "impropers", "ellipsoids", "lines", "triangles", "bodies"];

struct Parser<R> {
    src: LineSource<R>,
}

/// A section header line: its name and the comment after `#`, if any.
struct SectionLine {
    name: String,
    hint: Option<String>,
    line: usize,
}

impl<R: BufRead> Parser<R> {
    fn parse(mut self) -> Result<DataFile, LammpsError> {
        if !self.src.advance()? {
            return Err(self.src.err_at(0, ParseErrorKind::MissingHeader("N atoms")));
        }
        let title = self.src.buf.trim_end().to_string();

        let mut natoms: Option<usize> = None;
        let mut ntypes: Option<usize> = None;
        let mut bounds = BoxBounds::default();
        let mut section = loop {
            if !self.src.advance()? {
                break None;
            }
            let content = strip_comment(&self.src.buf).trim();
            if content.is_empty() {
                continue;
            }
            if starts_section(content) {
                break Some(self.section_line());
            }
            let tokens: Vec<&str> = content.split_whitespace().collect();
            match tokens.as_slice() {
                [n, "atoms"] => natoms = Some(self.src.atom_count(n, "atom count")?),
                [n, "atom", "types"] => ntypes = Some(self.src.int(n, "atom type count")?),
                [lo, hi, lo_name, hi_name] if lo_name.ends_with("lo") && hi_name.ends_with("hi") => {
                    let k = match (*lo_name, *hi_name) {
                        ("xlo", "xhi") => 0,
                        ("ylo", "yhi") => 1,
                        ("zlo", "zhi") => 2,
                        _ => return Err(self.unexpected_header(content)),
                    };
                    bounds.lo[k] = self.src.float(lo, "box lower bound")?;
                    bounds.hi[k] = self.src.float(hi, "box upper bound")?;
                }
                [_, _, _, "xy", "xz", "yz"] => {
                    return Err(self.src.err(ParseErrorKind::Unsupported("a triclinic box".into())));
                }
                [n, what] | [n, what, "types"] if FORBIDDEN_COUNTS.contains(what) => {
                    let count: usize = self.src.int(n, "count")?;
                    if count != 0 {
                        return Err(self
                            .src
                            .err(ParseErrorKind::Unsupported(format!("{count} {what} (atom_style sphere has none)"))));
                    }
                }
                // `extra bond per atom` and friends reserve memory only.
                [_, "extra", ..] => {}
                _ => return Err(self.unexpected_header(content)),
            }
        };

        let last_header_line = self.src.line_no;
        let natoms = natoms.ok_or_else(|| self.src.err_at(last_header_line, ParseErrorKind::MissingHeader("N atoms")))?;
        let ntypes = ntypes.ok_or_else(|| self.src.err_at(last_header_line, ParseErrorKind::MissingHeader("N atom types")))?;

        let mut atoms: Option<Vec<SphereAtom>> = None;
        let mut atom_lines: HashMap<u64, (usize, usize)> = HashMap::new();
        let mut has_velocities = false;
        while let Some(sec) = section {
            match sec.name.as_str() {
                "Atoms" => {
                    if atoms.is_some() {
                        return Err(self.src.err_at(sec.line, ParseErrorKind::DuplicateSection(sec.name)));
                    }
                    if let Some(hint) = &sec.hint
                        && hint != "sphere"
                    {
                        return Err(self.src.err_at(sec.line, ParseErrorKind::AtomStyle(hint.clone())));
                    }
                    atoms = Some(self.read_atoms(natoms, ntypes, &mut atom_lines)?);
                }
                "Velocities" => {
                    if has_velocities {
                        return Err(self.src.err_at(sec.line, ParseErrorKind::DuplicateSection(sec.name)));
                    }
                    let Some(atoms) = atoms.as_mut() else {
                        return Err(self.src.err_at(
                            sec.line,
                            ParseErrorKind::Unexpected {
                                expected: "the Atoms section before Velocities",
                                found: sec.name,
                            },
                        ));
                    };
                    self.read_velocities(natoms, atoms, &atom_lines)?;
                    has_velocities = true;
                }
                "Masses" | "Pair Coeffs" | "Atom Type Labels" => self.skip_lines(ntypes, "a per-type section")?,
                "PairIJ Coeffs" => self.skip_lines(ntypes * (ntypes + 1) / 2, "PairIJ Coeffs")?,
                other => {
                    return Err(self.src.err_at(sec.line, ParseErrorKind::Unsupported(format!("section `{other}`"))));
                }
            }
            section = self.next_section()?;
        }

        let Some(mut atoms) = atoms else {
            return Err(self.src.err(ParseErrorKind::MissingSection("Atoms")));
        };
        atoms.sort_by_key(|a| a.id);
        Ok(DataFile {
            title,
            atom_types: ntypes,
            bounds,
            atoms,
            has_velocities,
        })
    }

    fn unexpected_header(&self, content: &str) -> LammpsError {
        self.src.err(ParseErrorKind::Unexpected {
            expected: "a header line (`N atoms`, `N atom types`, `lo hi xlo xhi`, ...) or a section name",
            found: content.to_string(),
        })
    }

    fn section_line(&self) -> SectionLine {
        let raw = self.src.buf.as_str();
        let (content, hint) = match raw.split_once('#') {
            Some((c, h)) => (c, Some(h.trim().to_string()).filter(|h| !h.is_empty())),
            None => (raw, None),
        };
        SectionLine {
            name: content.split_whitespace().collect::<Vec<_>>().join(" "),
            hint,
            line: self.src.line_no,
        }
    }

    /// After a section's lines: the next section line, or `None` at the end of the file.
    fn next_section(&mut self) -> Result<Option<SectionLine>, LammpsError> {
        while self.src.advance()? {
            let content = strip_comment(&self.src.buf).trim();
            if content.is_empty() {
                continue;
            }
            if starts_section(content) {
                return Ok(Some(self.section_line()));
            }
            return Err(self.src.err(ParseErrorKind::Unexpected {
                expected: "a section name (the previous section has all its lines)",
                found: content.to_string(),
            }));
        }
        Ok(None)
    }

    /// Moves to the next non-blank line of a section of `expected` lines, `found` read so far.
    fn next_data_line(&mut self, what: &'static str, expected: usize, found: usize) -> Result<(), LammpsError> {
        loop {
            if !self.src.advance()? {
                return Err(self.src.err(ParseErrorKind::Truncated { what, expected, found }));
            }
            let content = strip_comment(&self.src.buf).trim();
            if content.is_empty() {
                continue;
            }
            if starts_section(content) {
                return Err(self.src.err(ParseErrorKind::CountMismatch { what, expected, found }));
            }
            return Ok(());
        }
    }

    fn skip_lines(&mut self, n: usize, what: &'static str) -> Result<(), LammpsError> {
        for k in 0..n {
            self.next_data_line(what, n, k)?;
        }
        Ok(())
    }

    fn read_atoms(&mut self, natoms: usize, ntypes: usize, lines: &mut HashMap<u64, (usize, usize)>) -> Result<Vec<SphereAtom>, LammpsError> {
        let mut atoms = Vec::with_capacity(preallocation(natoms));
        for k in 0..natoms {
            self.next_data_line("the Atoms section", natoms, k)?;
            let src = &self.src;
            let tokens: Vec<&str> = strip_comment(&src.buf).split_whitespace().collect();
            if tokens.len() != 7 && tokens.len() != 10 {
                return Err(src.err(ParseErrorKind::ColumnCount {
                    what: "Atoms line (id type diameter density x y z [ix iy iz])",
                    expected: "7 or 10".into(),
                    found: tokens.len(),
                }));
            }
            let id = src.atom_id(tokens[0])?;
            let t: i64 = src.int(tokens[1], "atom type")?;
            if t < 1 || t as u64 > ntypes as u64 {
                return Err(src.err(ParseErrorKind::BadType { found: t, types: ntypes }));
            }
            let diameter = src.float(tokens[2], "diameter")?;
            if diameter <= 0.0 {
                return Err(src.err(ParseErrorKind::NotPositive {
                    field: "diameter",
                    value: diameter,
                }));
            }
            let density = src.float(tokens[3], "density")?;
            let position = [src.float(tokens[4], "x")?, src.float(tokens[5], "y")?, src.float(tokens[6], "z")?];
            let image = if tokens.len() == 10 {
                [
                    src.int(tokens[7], "image flag ix")?,
                    src.int(tokens[8], "image flag iy")?,
                    src.int(tokens[9], "image flag iz")?,
                ]
            } else {
                [0; 3]
            };
            if let Some(&(_, first_line)) = lines.get(&id) {
                return Err(src.err(ParseErrorKind::DuplicateId { id, first_line }));
            }
            lines.insert(id, (atoms.len(), src.line_no));
            atoms.push(SphereAtom {
                id,
                atom_type: t as u32,
                diameter,
                density,
                position,
                image,
                velocity: [0.0; 3],
                angular_velocity: [0.0; 3],
            });
        }
        Ok(atoms)
    }

    fn read_velocities(&mut self, natoms: usize, atoms: &mut [SphereAtom], lines: &HashMap<u64, (usize, usize)>) -> Result<(), LammpsError> {
        let mut seen: HashMap<u64, usize> = HashMap::with_capacity(preallocation(natoms));
        for k in 0..natoms {
            self.next_data_line("the Velocities section", natoms, k)?;
            let src = &self.src;
            let tokens: Vec<&str> = strip_comment(&src.buf).split_whitespace().collect();
            if tokens.len() != 4 && tokens.len() != 7 {
                return Err(src.err(ParseErrorKind::ColumnCount {
                    what: "Velocities line (id vx vy vz [wx wy wz])",
                    expected: "4 or 7".into(),
                    found: tokens.len(),
                }));
            }
            let id = src.atom_id(tokens[0])?;
            let Some(&(index, _)) = lines.get(&id) else {
                return Err(src.err(ParseErrorKind::UnknownId { what: "Velocities", id }));
            };
            if let Some(first_line) = seen.insert(id, src.line_no) {
                return Err(src.err(ParseErrorKind::DuplicateId { id, first_line }));
            }
            let a = &mut atoms[index];
            a.velocity = [src.float(tokens[1], "vx")?, src.float(tokens[2], "vy")?, src.float(tokens[3], "vz")?];
            if tokens.len() == 7 {
                a.angular_velocity = [src.float(tokens[4], "wx")?, src.float(tokens[5], "wy")?, src.float(tokens[6], "wz")?];
            }
        }
        Ok(())
    }
}

/// Section names start with a capital letter; header lines with a number.
fn starts_section(content: &str) -> bool {
    content.starts_with(|c: char| c.is_ascii_uppercase())
}

#[cfg(test)]
mod tests {
    use super::*;

    const GOOD: &str = "\
LAMMPS data file via write_data, version 29 Sep 2021, timestep = 30000

3 atoms
2 atom types

-25 25 xlo xhi
-25 25 ylo yhi
-0.5 0.5 zlo zhi

Atoms # sphere

3 2 1.4 0.6960128706642655 -5.057933779952106 -19.93663249840679 0 0 0 0
1 1 1 1.9098593171027443 -0.416204364373826 -20.763688815414504 0 0 0 0
2 1 1 1.9098593171027443 0.5823112552539627 -20.742417870983296 0   # a comment

Velocities

2 0.5 -0.25 0
1 0.0004520152560086832 2.2630915690737643e-05 0 0 0 0
3 -1e-3 2 0 0 0 0.5
";

    fn parse(text: &str) -> Result<DataFile, LammpsError> {
        DataFile::parse_str(text, "test.data")
    }

    fn parse_err(text: &str) -> (usize, ParseErrorKind) {
        match parse(text) {
            Err(LammpsError::Parse { line, kind, path }) => {
                assert_eq!(path, Path::new("test.data"));
                (line, kind)
            }
            other => panic!("expected a parse error, got {other:?}"),
        }
    }

    #[test]
    fn reads_write_data_output_in_any_order() {
        let d = parse(GOOD).unwrap();
        assert_eq!(d.atom_types, 2);
        assert_eq!(
            d.bounds,
            BoxBounds {
                lo: [-25.0, -25.0, -0.5],
                hi: [25.0, 25.0, 0.5]
            }
        );
        assert_eq!(d.atoms.iter().map(|a| a.id).collect::<Vec<_>>(), [1, 2, 3]);
        let a3 = &d.atoms[2];
        assert_eq!((a3.atom_type, a3.radius(), a3.density), (2, 0.7, 0.6960128706642655));
        assert_eq!(a3.velocity, [-1e-3, 2.0, 0.0]);
        assert_eq!(a3.angular_velocity, [0.0, 0.0, 0.5]);
        assert_eq!(d.atoms[1].position, [0.5823112552539627, -20.742417870983296, 0.0]);
        assert_eq!(d.atoms[1].image, [0; 3]);
        assert_eq!(d.atoms[1].velocity, [0.5, -0.25, 0.0]);
        assert!(d.has_velocities);
        let disks = d.disks();
        assert_eq!(disks.radius, [0.5, 0.5, 0.7]);
        assert_eq!(disks.vx[0], 0.0004520152560086832);
    }

    #[test]
    fn velocities_are_optional() {
        let text = GOOD.split("Velocities").next().unwrap();
        let d = parse(text).unwrap();
        assert!(!d.has_velocities);
        assert!(d.atoms.iter().all(|a| a.velocity == [0.0; 3]));
    }

    #[test]
    fn skips_masses_and_pair_coeffs() {
        let text = GOOD.replace("Atoms # sphere", "Masses\n\n1 1.0\n2 1.0\n\nPair Coeffs # x\n\n1 1\n2 2\n\nAtoms");
        assert_eq!(parse(&text).unwrap().atoms.len(), 3);
    }

    #[test]
    fn round_trips_bit_for_bit() {
        let disks = Disks {
            id: vec![7, 2, 5],
            x: vec![0.1, -1.0 / 3.0, 1e-300],
            y: vec![std::f64::consts::PI, 2.0, -0.0],
            vx: vec![1e-17, 0.0, -5.5],
            vy: vec![3.0, f64::MIN_POSITIVE, 1e10],
            radius: vec![0.5, 0.7, 0.5],
        };
        let d = DataFile::from_disks(&disks, 10.0, "kappa test").unwrap();
        assert_eq!(d.atom_types, 2);
        assert_eq!(d.bounds.hi, [11.4, 11.4, 0.5]);
        let mut buf = Vec::new();
        d.write_to(&mut buf).unwrap();
        let back = DataFile::from_reader(buf.as_slice(), "mem").unwrap();
        assert_eq!(back, d);
        let bd = back.disks();
        for (i, id) in [2u64, 5, 7].iter().enumerate() {
            let j = disks.id.iter().position(|x| x == id).unwrap();
            assert_eq!(bd.id[i], *id);
            assert_eq!(bd.x[i].to_bits(), disks.x[j].to_bits());
            assert_eq!(bd.y[i].to_bits(), disks.y[j].to_bits());
            assert_eq!(bd.vx[i].to_bits(), disks.vx[j].to_bits());
            assert_eq!(bd.vy[i].to_bits(), disks.vy[j].to_bits());
            assert_eq!(bd.radius[i].to_bits(), disks.radius[j].to_bits());
        }
        assert_eq!(back.atoms.iter().map(|a| a.atom_type).collect::<Vec<_>>(), [2, 1, 1]);
    }

    #[test]
    fn writer_rejects_bad_disks() {
        let mut disks = Disks {
            id: vec![1, 2],
            x: vec![0.0, 1.0],
            y: vec![0.0, 1.0],
            vx: vec![0.0; 2],
            vy: vec![0.0; 2],
            radius: vec![0.5, 0.5],
        };
        assert!(DataFile::from_disks(&disks, 5.0, "t").is_ok());
        disks.id[1] = 1;
        assert!(matches!(DataFile::from_disks(&disks, 5.0, "t"), Err(LammpsError::InvalidInput { .. })));
        disks.id[1] = 2;
        disks.x[0] = f64::NAN;
        assert!(matches!(DataFile::from_disks(&disks, 5.0, "t"), Err(LammpsError::InvalidInput { .. })));
        disks.x[0] = 0.0;
        disks.radius[0] = 0.0;
        assert!(DataFile::from_disks(&disks, 5.0, "t").is_err());
        disks.radius[0] = 0.5;
        disks.vy.pop();
        assert!(DataFile::from_disks(&disks, 5.0, "t").is_err());
    }

    #[test]
    fn truncated_atoms_section() {
        let text: String = GOOD.lines().take(13).map(|l| format!("{l}\n")).collect();
        assert_eq!(
            parse_err(&text),
            (
                13,
                ParseErrorKind::Truncated {
                    what: "the Atoms section",
                    expected: 3,
                    found: 2
                }
            )
        );
    }

    #[test]
    fn truncated_velocities_section() {
        let text: String = GOOD.lines().take(19).map(|l| format!("{l}\n")).collect();
        assert_eq!(
            parse_err(&text),
            (
                19,
                ParseErrorKind::Truncated {
                    what: "the Velocities section",
                    expected: 3,
                    found: 2
                }
            )
        );
    }

    #[test]
    fn section_cut_short_by_the_next_one() {
        let text = GOOD.replace("2 1 1 1.9098593171027443 0.5823112552539627 -20.742417870983296 0   # a comment\n", "");
        assert_eq!(
            parse_err(&text),
            (
                15,
                ParseErrorKind::CountMismatch {
                    what: "the Atoms section",
                    expected: 3,
                    found: 2
                }
            )
        );
    }

    #[test]
    fn wrong_column_count() {
        let text = GOOD.replace("-20.763688815414504 0 0 0 0", "-20.763688815414504 0 0 0");
        let (line, kind) = parse_err(&text);
        assert_eq!(line, 13);
        assert!(matches!(kind, ParseErrorKind::ColumnCount { found: 9, .. }), "{kind:?}");
    }

    #[test]
    fn bad_number_names_its_line_and_field() {
        let text = GOOD.replace("0.5823112552539627", "0.58x");
        assert_eq!(
            parse_err(&text),
            (
                14,
                ParseErrorKind::BadNumber {
                    field: "x",
                    text: "0.58x".into()
                }
            )
        );
        let e = parse(&text).unwrap_err().to_string();
        assert_eq!(e, "test.data:14: expected a number for x, found `0.58x`");
    }

    #[test]
    fn nan_is_rejected() {
        let text = GOOD.replace("0.5 -0.25 0", "NaN -0.25 0");
        assert_eq!(
            parse_err(&text),
            (
                18,
                ParseErrorKind::NotFinite {
                    field: "vx",
                    text: "NaN".into()
                }
            )
        );
    }

    #[test]
    fn duplicate_ids() {
        let text = GOOD.replace("\n2 1 1 1.9", "\n1 1 1 1.9");
        assert_eq!(parse_err(&text), (14, ParseErrorKind::DuplicateId { id: 1, first_line: 13 }));
        let text = GOOD.replace("\n2 0.5 -0.25 0", "\n1 0.5 -0.25 0");
        assert_eq!(parse_err(&text), (19, ParseErrorKind::DuplicateId { id: 1, first_line: 18 }));
    }

    #[test]
    fn missing_pieces() {
        let no_atoms: String = GOOD.lines().take(8).map(|l| format!("{l}\n")).collect();
        assert_eq!(parse_err(&no_atoms), (8, ParseErrorKind::MissingSection("Atoms")));
        let text = GOOD.replace("3 atoms\n", "");
        assert_eq!(parse_err(&text).1, ParseErrorKind::MissingHeader("N atoms"));
        let text = GOOD.replace("2 atom types\n", "");
        assert_eq!(parse_err(&text).1, ParseErrorKind::MissingHeader("N atom types"));
        assert_eq!(parse_err("").1, ParseErrorKind::MissingHeader("N atoms"));
    }

    #[test]
    fn other_atom_styles_and_sections_are_refused() {
        let text = GOOD.replace("Atoms # sphere", "Atoms # atomic");
        assert_eq!(parse_err(&text), (10, ParseErrorKind::AtomStyle("atomic".into())));
        let text = GOOD.replace("Velocities", "Bonds");
        assert!(matches!(parse_err(&text), (16, ParseErrorKind::Unsupported(_))));
        let text = GOOD.replace("2 atom types", "2 atom types\n4 bonds");
        assert!(matches!(parse_err(&text), (5, ParseErrorKind::Unsupported(_))));
        let text = GOOD.replace("\n3 2 1.4", "\n3 3 1.4");
        assert_eq!(parse_err(&text), (12, ParseErrorKind::BadType { found: 3, types: 2 }));
        let text = GOOD.replace("\n2 0.5 -0.25 0", "\n9 0.5 -0.25 0");
        assert_eq!(parse_err(&text), (18, ParseErrorKind::UnknownId { what: "Velocities", id: 9 }));
        let text = GOOD.replace("\n3 2 1.4", "\n3 2 -1.4");
        assert_eq!(
            parse_err(&text),
            (
                12,
                ParseErrorKind::NotPositive {
                    field: "diameter",
                    value: -1.4
                }
            )
        );
        let text = GOOD.replace("\n3 2 1.4", "\n0 2 1.4");
        assert_eq!(parse_err(&text), (12, ParseErrorKind::BadId("0".into())));
    }

    /// "99999999999999 atoms" used to abort on the allocation of the Atoms section.
    #[test]
    fn a_huge_atom_count_is_refused_at_its_header_line() {
        let text = GOOD.replace("3 atoms", "99999999999999 atoms");
        assert_eq!(
            parse_err(&text),
            (
                3,
                ParseErrorKind::TooMany {
                    field: "atom count",
                    found: 99_999_999_999_999,
                    limit: 50_000_000
                }
            )
        );
    }
}
