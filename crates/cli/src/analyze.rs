//! `kappa analyze`: radial profiles (docs/physics.md §7) and fits (docs/physics.md §8) from a LAMMPS `dump custom`
//! trajectory against a reference data file.
//!
//! The dump is read twice, streaming: once for the frame times, to choose the frames (after
//! `--skip-periods`, the last whole number of drive periods), once to fold those frames into
//! the lock-in. Frame times are `timestep * dt` with `--dt`, else the dump's `ITEM: TIME`.

use std::f64::consts::PI;
use std::path::PathBuf;

use clap::Args;
use kappa_analysis::{BandSpec, IdMap, LockInParams, MeasuredProfiles, ProfileBuilder};
use kappa_lammps::{DumpReader, Frame};
use kappa_protocol::records::BandSeries;
use serde::ser::SerializeStruct;
use serde::{Serialize, Serializer};

use crate::exit::{Fail, Failure, failure};
use crate::fit::{FitFlags, FitJson};
use crate::{interop, output, progress};

/// Radial profiles and fits from a LAMMPS `dump custom` trajectory.
///
/// Per band of chi = r / r_out (binned by reference radius), fits
/// u(tau) = c + f sin(omega tau) + g cos(omega tau) to the angle-averaged radial and azimuthal
/// displacements from the
/// reference data file (in units of r_out), at omega and 2 omega, over the last whole number of
/// drive periods in the dump (after --skip-periods); then fits kappa, gamma0 to the radial
/// profile. The drive is taken as r_in(t) = r_in(0) - delta sin(Omega (t - t_origin)), and
/// tau = (t - t_origin) / t_c.
#[derive(Args, Debug)]
pub struct AnalyzeArgs {
    /// LAMMPS `dump custom` text file with columns id, x, y (any order; others ignored).
    #[arg(long, value_name = "DUMP")]
    lammps_dump: PathBuf,
    /// Reference state: a LAMMPS data file (atom_style sphere) with the same atom ids.
    #[arg(long, value_name = "DATA")]
    reference: PathBuf,
    /// Outer wall radius r_out [length]: the length unit of chi and of the profiles.
    #[arg(long, value_name = "R")]
    r_out: f64,
    /// Physical angular frequency Omega of the drive [1/time].
    #[arg(long, value_name = "W")]
    omega_phys: f64,
    /// Time unit t_c = r_out / c_d [time]; omega = Omega t_c.
    #[arg(long, value_name = "T")]
    t_c: f64,
    /// Number of equal-width bands in chi from the inner edge to 1.
    #[arg(long, default_value_t = 10, value_name = "N")]
    bands: usize,
    /// Time step [time]: frame time = timestep * DT (default: the dump's ITEM: TIME).
    #[arg(long, value_name = "DT")]
    dt: Option<f64>,
    /// Inner edge of the first band as a radius [length] (default: the innermost reference disk
    /// centre).
    #[arg(long, value_name = "R")]
    r_in: Option<f64>,
    /// Time at which the drive started [time] (the phase origin of f and g).
    #[arg(long, default_value_t = 0.0, value_name = "T", allow_negative_numbers = true)]
    t_origin: f64,
    /// Drive periods after t_origin to discard as transient.
    #[arg(long, default_value_t = 0.0, value_name = "P")]
    skip_periods: f64,
    /// Profiles only, no fit.
    #[arg(long)]
    no_fit: bool,
    #[command(flatten)]
    fit: FitFlags,
    /// Print JSON.
    #[arg(long)]
    json: bool,
}

/// A band series as `kappa analyze` prints it: the protocol's `BandSeries` (one conversion from
/// the lock-in fits, shared with the task records) without its per-period errors, which a dump's
/// analysis has never printed.
fn residual_columns<S: Serializer>(b: &BandSeries, s: S) -> Result<S::Ok, S::Error> {
    let columns = [
        ("c", &b.c),
        ("f", &b.f),
        ("g", &b.g),
        ("c_err", &b.c_err),
        ("f_err", &b.f_err),
        ("g_err", &b.g_err),
        ("rms_residual", &b.rms_residual),
    ];
    let mut st = s.serialize_struct("Component", columns.len())?;
    for (name, column) in columns {
        st.serialize_field(name, column)?;
    }
    st.end()
}

#[derive(Serialize)]
struct AnalyzeOutput {
    omega: f64,
    omega_phys: f64,
    t_c: f64,
    r_out: f64,
    frames_in_dump: usize,
    samples: usize,
    periods: f64,
    first_timestep: u64,
    last_timestep: u64,
    outside: usize,
    chi: Vec<f64>,
    band_lo: Vec<f64>,
    band_hi: Vec<f64>,
    band_count: Vec<usize>,
    /// Mean reference chi of the disks in each band.
    band_mean_chi: Vec<f64>,
    /// The radial fundamental (the fitted profile): f, g and their errors per band.
    f: Vec<f64>,
    g: Vec<f64>,
    f_err: Vec<f64>,
    g_err: Vec<f64>,
    #[serde(serialize_with = "residual_columns")]
    radial: BandSeries,
    #[serde(serialize_with = "residual_columns")]
    radial_2w: BandSeries,
    #[serde(serialize_with = "residual_columns")]
    azimuthal: BandSeries,
    #[serde(serialize_with = "residual_columns")]
    azimuthal_2w: BandSeries,
    fit: Option<FitJson>,
    fit_error: Option<String>,
}

fn frames(a: &AnalyzeArgs) -> anyhow::Result<DumpReader<std::io::BufReader<std::fs::File>>> {
    DumpReader::open(&a.lammps_dump).fail(Failure::Input, format!("cannot open the dump {}", a.lammps_dump.display()))
}

fn frame_time(a: &AnalyzeArgs, f: &Frame) -> anyhow::Result<f64> {
    match (a.dt, f.time) {
        (Some(dt), _) => Ok(f.timestep as f64 * dt),
        (None, Some(t)) => Ok(t),
        (None, None) => Err(failure(
            Failure::Usage,
            format!(
                "{}: frame at time step {} has no ITEM: TIME; give the time step with --dt",
                a.lammps_dump.display(),
                f.timestep
            ),
        )),
    }
}

fn read_frame(a: &AnalyzeArgs, f: Option<Result<Frame, kappa_lammps::LammpsError>>) -> anyhow::Result<Option<Frame>> {
    f.transpose().fail(Failure::Input, format!("cannot read the dump {}", a.lammps_dump.display()))
}

/// Runs `kappa analyze`.
pub fn run(a: &AnalyzeArgs) -> anyhow::Result<()> {
    for (flag, v) in [("--r-out", a.r_out), ("--omega-phys", a.omega_phys), ("--t-c", a.t_c)] {
        if !(v.is_finite() && v > 0.0) {
            return Err(failure(Failure::Usage, format!("{flag} = {v}: must be finite and > 0")));
        }
    }
    if let Some(dt) = a.dt.filter(|dt| !(dt.is_finite() && *dt > 0.0)) {
        return Err(failure(Failure::Usage, format!("--dt = {dt}: must be finite and > 0")));
    }
    if !(a.skip_periods.is_finite() && a.skip_periods >= 0.0) {
        return Err(failure(Failure::Usage, format!("--skip-periods = {}: must be >= 0", a.skip_periods)));
    }
    let data = interop::read_data(&a.reference)?;
    let reference = data.disks();
    let omega = a.omega_phys * a.t_c;
    let period = 2.0 * PI / a.omega_phys;

    // Pass 1: the frame times.
    let mut times = Vec::new();
    let mut reader = frames(a)?;
    let spin = progress::spinner("reading frame times");
    while let Some(f) = read_frame(a, reader.next())? {
        times.push((f.timestep, frame_time(a, &f)?));
    }
    spin.finish_and_clear();
    let (first, count) = choose_frames(a, &times, period)?;

    let r_min = reference.x.iter().zip(&reference.y).map(|(x, y)| x.hypot(*y)).fold(f64::INFINITY, f64::min);
    let chi_inner = a.r_in.unwrap_or(r_min) / a.r_out;
    let params = LockInParams {
        omega,
        t_c: a.t_c,
        t_origin: a.t_origin,
        r_out: a.r_out,
        bands: BandSpec::Uniform { count: a.bands, chi_inner },
    };
    let mut builder = ProfileBuilder::new(&reference.x, &reference.y, params).fail(
        Failure::Usage,
        format!(
            "cannot bin the reference disks of {} into {} bands from chi = {chi_inner} (check --bands, --r-in, --r-out)",
            a.reference.display(),
            a.bands
        ),
    )?;
    let ids = IdMap::new(&reference.id).fail(Failure::Input, format!("{}: bad atom ids", a.reference.display()))?;

    // Pass 2: the chosen frames into the lock-in.
    let mut reader = frames(a)?;
    let pb = progress::bar(count as u64, "frames");
    let (mut x, mut y) = (Vec::new(), Vec::new());
    let mut k = 0usize;
    while let Some(f) = read_frame(a, reader.next())? {
        if k >= first && k < first + count {
            check_inside(a, &f)?;
            ids.reorder(&f.id, &f.x, &f.y, &mut x, &mut y).fail(
                Failure::Input,
                format!(
                    "{}: frame at time step {} does not hold the reference's atoms",
                    a.lammps_dump.display(),
                    f.timestep
                ),
            )?;
            builder
                .add_sample(times[k].1, &x, &y)
                .fail(Failure::Input, format!("{}: frame at time step {}", a.lammps_dump.display(), f.timestep))?;
            pb.inc(1);
        }
        k += 1;
    }
    pb.finish_and_clear();
    let m = builder
        .finish()
        .fail(Failure::Input, format!("{}: the chosen frames cannot give a lock-in", a.lammps_dump.display()))?;

    let (fit, fit_error) = if a.no_fit {
        (None, None)
    } else {
        match crate::fit::fit(&m.radial_profile(), &a.fit.options(omega, None), "the radial profile") {
            Ok(f) => (Some(f), None),
            Err(e) => {
                eprintln!("warning: no fit: {e:#}");
                (None, Some(format!("{e:#}")))
            }
        }
    };
    let out = render(a, &m, &times, first, count, fit, fit_error);
    if a.json { output::print_json(&out) } else { output::print(&text(&out)) }
}

/// First frame index and count: after `--skip-periods`, the last whole number of periods.
/// Farthest a disk may be from the centre, in units of r_out: every disk of the annulus is
/// inside the outer wall (a little beyond, by an overlap); one far outside is a damaged or a
/// foreign dump, and read as a position it makes absurd profiles (x = 1e300 once gave a band
/// amplitude of 8e294 with error 0).
const MAX_RADIUS: f64 = 2.0;

fn check_inside(a: &AnalyzeArgs, f: &Frame) -> anyhow::Result<()> {
    let far = (0..f.id.len()).find(|&i| !(f.x[i].hypot(f.y[i]) <= MAX_RADIUS * a.r_out));
    match far {
        None => Ok(()),
        Some(i) => Err(failure(
            Failure::Input,
            format!(
                "{}: frame at time step {}: atom {} at ({:?}, {:?}) is outside the annulus (r_out = {}); a disk is never more than {MAX_RADIUS} r_out from the centre",
                a.lammps_dump.display(),
                f.timestep,
                f.id[i],
                f.x[i],
                f.y[i],
                a.r_out
            ),
        )),
    }
}

fn choose_frames(a: &AnalyzeArgs, times: &[(u64, f64)], period: f64) -> anyhow::Result<(usize, usize)> {
    let name = a.lammps_dump.display();
    let start_t = a.t_origin + a.skip_periods * period;
    let start = times.iter().position(|(_, t)| *t >= start_t - 1e-9 * period).unwrap_or(times.len());
    let usable = &times[start..];
    if usable.len() < 2 {
        return Err(failure(
            Failure::Input,
            format!(
                "{name}: {} frames, {} of them after the skipped {} periods; at least one whole period of frames is needed",
                times.len(),
                usable.len(),
                a.skip_periods
            ),
        ));
    }
    let ds = usable[1].1 - usable[0].1;
    if !(ds > 0.0) {
        return Err(failure(
            Failure::Input,
            format!(
                "{name}: frame times must increase (time step {} at t = {}, then {} at t = {})",
                usable[0].0, usable[0].1, usable[1].0, usable[1].1
            ),
        ));
    }
    let per_period = period / ds;
    let whole = (per_period - per_period.round()).abs() <= 1e-6 * per_period;
    if !whole {
        return Err(failure(
            Failure::Input,
            format!(
                "{name}: frames every {ds} time units do not divide the drive period {period} ({per_period:.6} frames per period); dump at an interval that divides it"
            ),
        ));
    }
    let per_period = per_period.round() as usize;
    let periods = usable.len() / per_period;
    if periods == 0 {
        return Err(failure(
            Failure::Input,
            format!(
                "{name}: {} usable frames, {} per period: less than one whole drive period",
                usable.len(),
                per_period
            ),
        ));
    }
    let count = periods * per_period;
    Ok((start + usable.len() - count, count))
}

fn render(
    a: &AnalyzeArgs,
    m: &MeasuredProfiles,
    times: &[(u64, f64)],
    first: usize,
    count: usize,
    fit: Option<FitJson>,
    fit_error: Option<String>,
) -> AnalyzeOutput {
    AnalyzeOutput {
        omega: m.omega,
        omega_phys: a.omega_phys,
        t_c: a.t_c,
        r_out: a.r_out,
        frames_in_dump: times.len(),
        samples: m.samples,
        periods: m.periods,
        first_timestep: times[first].0,
        last_timestep: times[first + count - 1].0,
        outside: m.outside,
        chi: m.chi(),
        band_lo: m.bands.iter().map(|b| b.lo).collect(),
        band_hi: m.bands.iter().map(|b| b.hi).collect(),
        band_count: m.bands.iter().map(|b| b.count).collect(),
        band_mean_chi: m.bands.iter().map(|b| b.mean_chi).collect(),
        f: m.radial.iter().map(|b| b.f).collect(),
        g: m.radial.iter().map(|b| b.g).collect(),
        f_err: m.radial.iter().map(|b| b.f_err).collect(),
        g_err: m.radial.iter().map(|b| b.g_err).collect(),
        radial: BandSeries::from_fits(&m.radial),
        radial_2w: BandSeries::from_fits(&m.radial_2w),
        azimuthal: BandSeries::from_fits(&m.azimuthal),
        azimuthal_2w: BandSeries::from_fits(&m.azimuthal_2w),
        fit,
        fit_error,
    }
}

fn text(o: &AnalyzeOutput) -> String {
    let mut s = format!(
        "omega = {} (Omega = {}, t_c = {}), {} samples over {} periods (time steps {}..={} of {} frames); {} disks outside the bands\n\
         profiles in units of r_out = {}; |2w| and |az| are the radial 2 omega and azimuthal omega amplitudes\n\
         {:>9} {:>6} {:>13} {:>10} {:>13} {:>10} {:>10} {:>10}\n",
        o.omega,
        o.omega_phys,
        o.t_c,
        o.samples,
        o.periods,
        o.first_timestep,
        o.last_timestep,
        o.frames_in_dump,
        o.outside,
        o.r_out,
        "chi",
        "disks",
        "f",
        "f_err",
        "g",
        "g_err",
        "|2w|",
        "|az|"
    );
    for k in 0..o.chi.len() {
        s.push_str(&format!(
            "{:>9.5} {:>6} {:>13.6e} {:>10.3e} {:>13.6e} {:>10.3e} {:>10.3e} {:>10.3e}\n",
            o.chi[k],
            o.band_count[k],
            o.f[k],
            o.f_err[k],
            o.g[k],
            o.g_err[k],
            o.radial_2w.f[k].hypot(o.radial_2w.g[k]),
            o.azimuthal.f[k].hypot(o.azimuthal.g[k]),
        ));
    }
    if let Some(f) = &o.fit {
        s.push_str(&f.text());
    }
    s
}
