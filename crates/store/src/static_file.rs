//! The parts of `result.h5` that plasticity and the static experiment add: plastic-activity
//! columns beside the training and stationarity rows, and the `/static` group of a static
//! task (`docs/physics.md` §10). Results written before them read as `None`.

use std::path::Path;

use kappa_analysis::{ACTIVITY_QUANTILES, PlasticActivity};

use crate::h5::{H5Error, H5Group};
use crate::layout::{LayoutError, Table, invalid};
use crate::records::{StaticFitRecord, StaticRecord};
use crate::units;

/// Column names of the activity quantiles, in the order of [`ACTIVITY_QUANTILES`].
const QUANTILE_COLUMNS: [&str; 4] = ["moved_q50", "moved_q90", "moved_q99", "moved_q999"];

/// Writes the activity columns of a table of rows (training blocks, stationarity snapshots):
/// `moved` u64 (disks whose move exceeds the threshold), `moved_fraction`, `moved_threshold`
/// \[length\], `moved_max`, `moved_rms` \[length\], `moved_q50` ... `moved_q999` \[length\]
/// (the quantiles of the moves). Written only when every row has an activity.
pub(crate) fn write_activity_columns<'a>(g: &H5Group, rows: impl Iterator<Item = Option<&'a PlasticActivity>>) -> Result<(), H5Error> {
    let Some(rows) = rows.collect::<Option<Vec<_>>>() else {
        return Ok(());
    };
    // `result_file::Columns` does this for the other columns, but result_file.rs imports this
    // file: using it here would put the two files in a circle.
    let column = |name: &str, field: &dyn Fn(&PlasticActivity) -> f64, q| g.write_f64s_in(name, &rows.iter().map(|a| field(a)).collect::<Vec<_>>(), q);
    g.write_u64s_in("moved", &rows.iter().map(|a| a.moved as u64).collect::<Vec<_>>(), &units::MOVED)?;
    column("moved_fraction", &|a| a.fraction, &units::MOVED_FRACTION)?;
    column("moved_threshold", &|a| a.threshold, &units::MOVED_THRESHOLD)?;
    column("moved_max", &|a| a.max, &units::MOVED_MAX)?;
    column("moved_rms", &|a| a.rms, &units::MOVED_RMS)?;
    for (k, name) in QUANTILE_COLUMNS.iter().enumerate() {
        column(name, &|a| a.quantiles[k], &units::MOVED_QUANTILE)?;
    }
    Ok(())
}

/// Reads the activity columns of a table of `rows` rows: `None` per row when the table has
/// none (a result from before they were recorded).
pub(crate) fn read_activity_columns(g: &H5Group, rows: usize, file: &Path) -> Result<Vec<Option<PlasticActivity>>, LayoutError> {
    if !g.has("moved") {
        return Ok(vec![None; rows]);
    }
    // The table checks the activity columns against each other, `moved` against the rows.
    let mut t = Table::new(g, file);
    let moved = t.u64s("moved")?;
    if moved.len() != rows {
        return Err(invalid(
            file,
            format!("{}/moved", g.path()),
            format!("{} rows, the table has {rows}", moved.len()),
        ));
    }
    let (fraction, threshold, max, rms) = (
        t.f64s("moved_fraction")?,
        t.f64s("moved_threshold")?,
        t.f64s("moved_max")?,
        t.f64s("moved_rms")?,
    );
    let q: Vec<Vec<f64>> = QUANTILE_COLUMNS.iter().map(|n| t.f64s(n)).collect::<Result<_, _>>()?;
    Ok((0..rows)
        .map(|i| {
            Some(PlasticActivity {
                threshold: threshold[i],
                moved: moved[i] as usize,
                fraction: fraction[i],
                max: max[i],
                rms: rms[i],
                quantiles: [q[0][i], q[1][i], q[2][i], q[3][i]],
            })
        })
        .collect())
}

/// Writes a static task's `/static` group: attributes `inflate` \[length\] (the inflation
/// `Delta`), `rattlers` u64; datasets `chi` (band positions, `r / r_out`), `u` and `u_err`
/// (band-mean radial displacement and its standard error) \[r_out\], `band_counts` u64;
/// subgroups `fit` (amplitudes free) and `walls_fit` (tied to the walls' values) with
/// attributes `kappa2` \[1/r_out^2\], `kappa2_err`, `kappa` \[1/r_out\], `chi2`, `dof` u64,
/// `chi2_elastic`, `dof_elastic` u64, `scaled` bool; subgroup `activity` with attributes
/// `moved` u64, `fraction`, `threshold`, `max`, `rms` \[length\] and `quantiles` (dataset, at
/// the fractions of the dataset `quantile_levels`) \[length\].
pub(crate) fn write_static(g: &H5Group, s: &StaticRecord) -> Result<(), H5Error> {
    g.set_f64_in("inflate", s.inflate, &units::INFLATE)?;
    g.set_u64_in("rattlers", s.rattlers, &units::RATTLERS)?;
    g.write_f64s_in("chi", &s.chi, &units::CHI)?;
    g.write_f64s_in("u", &s.u, &units::STATIC_U)?;
    g.write_f64s_in("u_err", &s.u_err, &units::STATIC_U_ERR)?;
    g.write_u64s_in("band_counts", &s.band_counts, &units::BAND_COUNT)?;
    g.make_scale("chi")?;
    g.attach_scale_to_all("chi", &[])?;
    write_static_fit(&g.create_group("fit")?, &s.fit)?;
    write_static_fit(&g.create_group("walls_fit")?, &s.walls_fit)?;
    let a = g.create_group("activity")?;
    a.set_u64_in("moved", s.activity.moved as u64, &units::MOVED)?;
    a.set_f64_in("fraction", s.activity.fraction, &units::MOVED_FRACTION)?;
    a.set_f64_in("threshold", s.activity.threshold, &units::MOVED_THRESHOLD)?;
    a.set_f64_in("max", s.activity.max, &units::MOVED_MAX)?;
    a.set_f64_in("rms", s.activity.rms, &units::MOVED_RMS)?;
    a.write_f64s_in("quantiles", &s.activity.quantiles, &units::MOVED_QUANTILE)?;
    a.write_f64s_in("quantile_levels", &ACTIVITY_QUANTILES, &units::QUANTILE_LEVEL)
}

fn write_static_fit(g: &H5Group, f: &StaticFitRecord) -> Result<(), H5Error> {
    g.set_f64_in("kappa2", f.kappa2, &units::KAPPA2)?;
    g.set_f64_in("kappa2_err", f.kappa2_err, &units::KAPPA2_ERR)?;
    g.set_f64_in("kappa", f.kappa, &units::KAPPA)?;
    g.set_f64_in("chi2", f.chi2, &units::CHI2)?;
    g.set_u64_in("dof", f.dof, &units::DOF)?;
    g.set_f64_in("chi2_elastic", f.chi2_elastic, &units::CHI2_ELASTIC)?;
    g.set_u64_in("dof_elastic", f.dof_elastic, &units::DOF_ELASTIC)?;
    g.set_bool("scaled", f.scaled)
}

fn read_static_fit(g: &H5Group) -> Result<StaticFitRecord, H5Error> {
    Ok(StaticFitRecord {
        kappa2: g.get_f64("kappa2")?,
        kappa2_err: g.get_f64("kappa2_err")?,
        kappa: g.get_f64("kappa")?,
        chi2: g.get_f64("chi2")?,
        dof: g.get_u64("dof")?,
        chi2_elastic: g.get_f64("chi2_elastic")?,
        dof_elastic: g.get_u64("dof_elastic")?,
        scaled: g.get_bool("scaled")?,
    })
}

/// Reads the `/static` group of `root`, if the result has one.
pub(crate) fn read_static(root: &H5Group, file: &Path) -> Result<Option<StaticRecord>, LayoutError> {
    if !root.has("static") {
        return Ok(None);
    }
    let g = root.group("static")?;
    let a = g.group("activity")?;
    let q = a.read_f64s("quantiles")?;
    let quantiles: [f64; 4] = q
        .as_slice()
        .try_into()
        .map_err(|_| invalid(file, "/static/activity/quantiles", format!("{} values, expected 4", q.len())))?;
    let record = StaticRecord {
        inflate: g.get_f64("inflate")?,
        chi: g.read_f64s("chi")?,
        u: g.read_f64s("u")?,
        u_err: g.read_f64s("u_err")?,
        band_counts: g.read_u64s("band_counts")?,
        fit: read_static_fit(&g.group("fit")?)?,
        walls_fit: read_static_fit(&g.group("walls_fit")?)?,
        activity: PlasticActivity {
            threshold: a.get_f64("threshold")?,
            moved: a.get_usize("moved")?,
            fraction: a.get_f64("fraction")?,
            max: a.get_f64("max")?,
            rms: a.get_f64("rms")?,
            quantiles,
        },
        rattlers: g.get_u64("rattlers")?,
    };
    let n = record.chi.len();
    if record.u.len() != n || record.u_err.len() != n || record.band_counts.len() != n {
        return Err(invalid(file, "/static", "chi, u, u_err and band_counts differ in length"));
    }
    Ok(Some(record))
}
