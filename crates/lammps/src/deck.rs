//! An input deck that runs kappa's physics in LAMMPS (syntax of LAMMPS 29 Sep 2021, Debian's).
//!
//! The deck is what `docs/lammps.md` describes: `gran/hertz/history` disks with zero
//! tangential stiffness and friction, two `fix wall/gran/region` on origin-centred cylinders
//! (the inner one `side out` with radius `v_rin`, the outer one `side in`), `fix nve/sphere`,
//! `fix viscous`, `fix enforce2d`, every mass set to 1. The inner radius follows
//! `r_in(t) = r_in0 - delta * sin(2 PI t / period)` with `t = step * dt`, written as LAMMPS
//! evaluates it. Fix order sets the force accumulation order: inner wall, outer wall, viscous.

use std::fmt::Write as _;
use std::path::Path;

use crate::error::LammpsError;
use crate::number::format_g17;

/// What the deck does after setting the system up.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum DeckRun {
    /// `run 0`: one force evaluation; the dump holds step 0 only.
    ForcesOnly,
    /// Drive the inner wall for `steps` steps, dumping every `dump_every` steps (and at step 0).
    Drive {
        /// Number of time steps.
        steps: u64,
        /// Dump interval in steps (positive).
        dump_every: u64,
    },
    /// Drive for `steps` steps without any dump (thermo at the first and last step only), for
    /// timing: the `Loop time` line then measures the physics alone.
    Bench {
        /// Number of time steps.
        steps: u64,
    },
}

/// File name of the data file in an export directory.
pub const EXPORT_DATA_FILE: &str = "state.data";
/// File name of the deck in an export directory.
pub const EXPORT_DECK_FILE: &str = "in.kappa";
/// File name of the dump the exported deck writes.
pub const EXPORT_DUMP_FILE: &str = "traj.dump";

/// Where [`write_export`] put its files.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ExportPaths {
    /// The data file.
    pub data: std::path::PathBuf,
    /// The deck; run it as `lmp -in in.kappa` from its directory.
    pub deck: std::path::PathBuf,
}

/// Writes a data file and a deck that reads it into `dir` (created if missing): the data file
/// under the deck's `data_file` name, the deck as [`EXPORT_DECK_FILE`]. The deck's file names
/// must be plain names (no directories), so the export directory can be moved as a whole.
pub fn write_export(dir: &Path, data: &crate::DataFile, deck: &DeckParams) -> Result<ExportPaths, LammpsError> {
    for (name, f) in [("data_file", &deck.data_file), ("dump_file", &deck.dump_file)] {
        if f.contains(['/', '\\']) {
            return Err(LammpsError::InvalidInput {
                what: "LAMMPS export",
                reason: format!("{name} = {f:?} must be a plain file name inside the export directory"),
            });
        }
    }
    let text = deck.render()?;
    std::fs::create_dir_all(dir).map_err(|source| LammpsError::Io {
        path: dir.to_path_buf(),
        source,
    })?;
    let paths = ExportPaths {
        data: dir.join(&deck.data_file),
        deck: dir.join(EXPORT_DECK_FILE),
    };
    data.write(&paths.data)?;
    std::fs::write(&paths.deck, text).map_err(|source| LammpsError::Io {
        path: paths.deck.clone(),
        source,
    })?;
    Ok(paths)
}

/// The numbers a deck needs: a plain struct, every field explicit.
#[derive(Debug, Clone, PartialEq)]
pub struct DeckParams {
    /// Normal stiffness K_n \[force/length^2\] (kappa's default 2e4; `gran/hertz/history` Kn).
    pub kn: f64,
    /// Normal damping gamma_n \[1/(time length)\] (kappa's default 500; LAMMPS gamma_n).
    pub gamma_n: f64,
    /// Clamp each contact's normal force at zero when damping would make it attractive
    /// (LAMMPS `limit_damping` on the pair style and both wall fixes; kappa's default false,
    /// as LAMMPS's).
    pub limit_damping: bool,
    /// Viscous damping nu \[mass/time\] (kappa's default 0.9; `fix viscous`), 0 for none.
    pub nu: f64,
    /// Time step dt \[time\] (positive).
    pub dt: f64,
    /// Inner wall radius at t = 0, r_in0 \[length\].
    pub r_in0: f64,
    /// Outer wall radius r_out \[length\] (greater than r_in0 + delta).
    pub r_out: f64,
    /// Drive amplitude delta \[length\]: r_in(t) = r_in0 - delta sin(2 pi t / period); 0 for static walls.
    pub delta: f64,
    /// Drive period \[time\] = 2 pi / Omega (positive); see [`DeckParams::period_of`].
    pub period: f64,
    /// Neighbour skin \[length\] (LAMMPS `neighbor SKIN bin`; 0.3 is LAMMPS's lj default).
    pub skin: f64,
    /// Thermo output interval in steps (0: LAMMPS's default, first and last step only).
    pub thermo_every: u64,
    /// The data file to read, as the deck names it (relative to LAMMPS's working directory).
    pub data_file: String,
    /// The dump file to write, as the deck names it.
    pub dump_file: String,
    /// What to run.
    pub run: DeckRun,
}

impl DeckParams {
    /// The drive period for an angular frequency Omega \[1/time\]: 2 pi / Omega.
    pub fn period_of(omega: f64) -> f64 {
        2.0 * std::f64::consts::PI / omega
    }

    /// Checks every number, so LAMMPS never sees a deck it would reject or misread.
    pub fn validate(&self) -> Result<(), LammpsError> {
        let bad = |reason: String| Err(LammpsError::InvalidInput { what: "input deck", reason });
        for (name, v) in [
            ("kn", self.kn),
            ("dt", self.dt),
            ("r_in0", self.r_in0),
            ("r_out", self.r_out),
            ("period", self.period),
        ] {
            if !(v.is_finite() && v > 0.0) {
                return bad(format!("{name} = {v}, must be positive and finite"));
            }
        }
        for (name, v) in [("gamma_n", self.gamma_n), ("nu", self.nu), ("skin", self.skin)] {
            if !(v.is_finite() && v >= 0.0) {
                return bad(format!("{name} = {v}, must be non-negative and finite"));
            }
        }
        if !self.delta.is_finite() {
            return bad(format!("delta = {}, must be finite", self.delta));
        }
        if self.r_in0 + self.delta.abs() >= self.r_out || self.r_in0 - self.delta.abs() <= 0.0 {
            return bad(format!(
                "r_in0 = {}, delta = {}, r_out = {}: need 0 < r_in0 - |delta| and r_in0 + |delta| < r_out",
                self.r_in0, self.delta, self.r_out
            ));
        }
        if let DeckRun::Drive { dump_every: 0, .. } = self.run {
            return bad("dump_every = 0, must be at least 1".into());
        }
        for (name, f) in [("data_file", &self.data_file), ("dump_file", &self.dump_file)] {
            if f.is_empty() || f.contains(char::is_whitespace) || f.contains(['#', '$', '"', '\'']) {
                return bad(format!("{name} = {f:?}: must be non-empty, without spaces, quotes, # or $"));
            }
        }
        Ok(())
    }

    /// The deck's text.
    pub fn render(&self) -> Result<String, LammpsError> {
        self.validate()?;
        let g = format_g17;
        let (kn, gn) = (g(self.kn), g(self.gamma_n));
        let limit = if self.limit_damping { " limit_damping" } else { "" };
        let hertz = format!("hertz/history {kn} 0 {gn} 0 0 0{limit}");
        let (steps, dump_every) = match self.run {
            DeckRun::ForcesOnly => (0, Some(1)),
            DeckRun::Drive { steps, dump_every } => (steps, Some(dump_every)),
            DeckRun::Bench { steps } => (steps, None),
        };
        let mut d = String::new();
        let mut line = |s: &str| {
            d.push_str(s);
            d.push('\n');
        };
        line("# kappa: Hertzian disks in an annulus with an oscillating inner wall (LAMMPS 29 Sep 2021 syntax).");
        line("# Tangential stiffness, tangential damping and friction are zero: the contacts are purely normal.");
        line("units lj");
        line("dimension 2");
        line("atom_style sphere");
        line("boundary f f p");
        line("newton off");
        line("comm_modify vel yes");
        line(&format!("read_data {}", self.data_file));
        line("# LAMMPS derives masses from 3D densities; kappa's disks all have mass 1.");
        line("set group all mass 1.0");
        line(&format!("neighbor {} bin", g(self.skin)));
        line("neigh_modify delay 0 every 1 check yes");
        line(&format!("pair_style gran/{hertz}"));
        line("pair_coeff * *");
        line(&format!(
            "variable rin equal \"({})-({})*sin(2*PI*time/({}))\"",
            g(self.r_in0),
            g(self.delta),
            g(self.period)
        ));
        line("region inner cylinder z 0 0 v_rin INF INF side out");
        line(&format!("region outer cylinder z 0 0 {} INF INF side in", g(self.r_out)));
        line("# Fix order is the force accumulation order: inner wall, outer wall, viscous.");
        line(&format!("fix wall_in all wall/gran/region {hertz} region inner"));
        line(&format!("fix wall_out all wall/gran/region {hertz} region outer"));
        line("fix nve all nve/sphere");
        if self.nu > 0.0 {
            line(&format!("fix visc all viscous {}", g(self.nu)));
        }
        line("fix e2d all enforce2d");
        line(&format!("timestep {}", g(self.dt)));
        line("thermo_style custom step atoms ke v_rin");
        line("thermo_modify lost error norm no");
        if self.thermo_every > 0 && dump_every.is_some() {
            line(&format!("thermo {}", self.thermo_every));
        }
        if let Some(every) = dump_every {
            line(&format!("dump traj all custom {every} {} id x y vx vy fx fy", self.dump_file));
            line("dump_modify traj format float %.17g sort id");
        }
        let _ = writeln!(d, "run {steps}");
        Ok(d)
    }

    /// Writes the deck to `path`.
    pub fn write(&self, path: impl AsRef<Path>) -> Result<(), LammpsError> {
        let path = path.as_ref();
        std::fs::write(path, self.render()?).map_err(|source| LammpsError::Io {
            path: path.to_path_buf(),
            source,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    pub(crate) fn params() -> DeckParams {
        DeckParams {
            kn: 2e4,
            gamma_n: 500.0,
            limit_damping: false,
            nu: 0.9,
            dt: 1e-3,
            r_in0: 4.0,
            r_out: 21.25,
            delta: 0.1,
            period: DeckParams::period_of(2.0),
            skin: 0.3,
            thermo_every: 100,
            data_file: "state.data".into(),
            dump_file: "traj.dump".into(),
            run: DeckRun::Drive { steps: 1000, dump_every: 500 },
        }
    }

    #[test]
    fn renders_the_physics() {
        let d = params().render().unwrap();
        for line in [
            "pair_style gran/hertz/history 20000 0 500 0 0 0",
            "variable rin equal \"(4)-(0.10000000000000001)*sin(2*PI*time/(3.1415926535897931))\"",
            "region inner cylinder z 0 0 v_rin INF INF side out",
            "region outer cylinder z 0 0 21.25 INF INF side in",
            "fix wall_in all wall/gran/region hertz/history 20000 0 500 0 0 0 region inner",
            "fix visc all viscous 0.90000000000000002",
            "timestep 0.001",
            "dump traj all custom 500 traj.dump id x y vx vy fx fy",
            "dump_modify traj format float %.17g sort id",
            "run 1000",
        ] {
            assert!(d.lines().any(|l| l == line), "missing `{line}` in\n{d}");
        }
        let wall_in = d.find("fix wall_in").unwrap();
        let wall_out = d.find("fix wall_out").unwrap();
        let visc = d.find("fix visc").unwrap();
        assert!(wall_in < wall_out && wall_out < visc, "fix order sets the force order");
        let f = DeckParams {
            run: DeckRun::ForcesOnly,
            ..params()
        }
        .render()
        .unwrap();
        assert!(f.ends_with("run 0\n") && f.contains("custom 1 traj.dump"));
        let b = DeckParams {
            run: DeckRun::Bench { steps: 5000 },
            ..params()
        }
        .render()
        .unwrap();
        assert!(b.ends_with("run 5000\n") && !b.contains("dump") && !b.contains("\nthermo 100"));
    }

    #[test]
    fn refuses_bad_numbers() {
        for p in [
            DeckParams { dt: 0.0, ..params() },
            DeckParams { kn: f64::NAN, ..params() },
            DeckParams { delta: 17.5, ..params() },
            DeckParams { nu: -1.0, ..params() },
            DeckParams {
                data_file: "a b".into(),
                ..params()
            },
            DeckParams {
                run: DeckRun::Drive { steps: 10, dump_every: 0 },
                ..params()
            },
        ] {
            assert!(matches!(p.render(), Err(LammpsError::InvalidInput { .. })), "{p:?}");
        }
    }
}
