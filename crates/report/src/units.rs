//! A report in another unit of time: every stored profile relabelled and refitted, the store
//! untouched.
//!
//! Profiles are stored in `chi = r / r_out`; only the label `omega = Omega t_c` of a profile
//! depends on which `c_d` sets `t_c = r_out / c_d`. Under another sound speed `c_d'` a task
//! driven at `Omega` has `omega' = omega c_d / c_d'`. All members of a point (one nominal
//! `omega`, several configurations) take one factor, the mean of theirs, so that the
//! ensemble is still one frequency; for a fixed scale it is exact, for the affine unit the
//! configurations' factors differ by their spread of `c_d^aff / c_d` (reported).

use std::collections::BTreeMap;
use std::path::Path;
use std::str::FromStr;

use kappa_analysis::fit_model;
use kappa_store::StoredResult;
use kappa_store::plan::PlannedTask;
use kappa_store::records::{FitRecord, Flag};
use kappa_store::{UnitsRecord, paths::packing_path, read_packing};

use crate::error::ReportError;
use crate::store::{StoreContents, TaskState};

/// The unit of time a report is written in.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum ReportUnits {
    /// The relaxed moduli's `c_d` of each packing (what a default sweep drives with).
    Relaxed,
    /// The affine moduli's `c_d` of each packing.
    Affine,
    /// The annulus' own static `c_d` of each packing (stored when its sweep had `[units]
    /// annulus = true`).
    Annulus,
    /// `s` times the `c_d` each task was driven with: `omega' = omega / s`.
    Scale(f64),
}

impl FromStr for ReportUnits {
    type Err = String;

    fn from_str(s: &str) -> Result<Self, String> {
        let expected = "expected `relaxed`, `affine`, `annulus` or `scale:S` (S > 0, the ratio of the unit's c_d to the c_d each task was driven with)";
        match s {
            "relaxed" => Ok(Self::Relaxed),
            "affine" => Ok(Self::Affine),
            "annulus" => Ok(Self::Annulus),
            _ => match s.strip_prefix("scale:").map(str::parse::<f64>) {
                Some(Ok(v)) if v.is_finite() && v > 0.0 => Ok(Self::Scale(v)),
                _ => Err(format!("`{s}`: {expected}")),
            },
        }
    }
}

impl ReportUnits {
    /// Its name on the command line (`relaxed`, `affine`, `scale:1.41`).
    pub fn name(self) -> String {
        match self {
            Self::Relaxed => "relaxed".into(),
            Self::Affine => "affine".into(),
            Self::Annulus => "annulus".into(),
            Self::Scale(s) => format!("scale:{s}"),
        }
    }

    /// One line for the report's status.
    pub fn describe(self) -> String {
        match self {
            Self::Relaxed => "c_d from each packing's relaxed moduli".into(),
            Self::Affine => "c_d from each packing's affine (Born) moduli".into(),
            Self::Annulus => "c_d from each packing's static moduli in the annulus itself".into(),
            Self::Scale(s) => format!("c_d = {s} times the c_d each task was driven with (ω = ω_stored / {s})"),
        }
    }

    /// The fixed ratio of this unit's `c_d` to the tasks' own (1 for a convention, whose
    /// ratio is each packing's).
    fn scale(self) -> f64 {
        match self {
            Self::Scale(s) => s,
            _ => 1.0,
        }
    }

    /// The `c_d` this unit takes from a packing's moduli (`None` when the packing does not
    /// hold it, and for a fixed scale, which takes none).
    fn c_d_of(self, u: &UnitsRecord) -> Option<f64> {
        match self {
            Self::Relaxed => u.relaxed_c_d(),
            Self::Affine => u.affine_c_d(),
            Self::Annulus => u.annulus_c_d(),
            Self::Scale(_) => None,
        }
    }
}

/// How one point was relabelled.
#[derive(Debug, Clone, PartialEq)]
pub struct PointRelabel {
    /// The stored `omega`.
    pub stored_omega: f64,
    /// The factor `omega' / omega` (the mean of the members').
    pub factor: f64,
    /// The members' factors' standard deviation (0 for one member or a fixed scale).
    pub factor_std: f64,
    /// Members with a result.
    pub members: usize,
}

/// What [`relabel`] did.
#[derive(Debug, Clone, PartialEq)]
pub struct Relabel {
    /// The unit.
    pub units: ReportUnits,
    /// Per point, in the store's point order.
    pub points: Vec<PointRelabel>,
}

impl Relabel {
    /// A sentence for the report's status line.
    pub fn sentence(&self) -> String {
        let factors: Vec<f64> = self.points.iter().map(|p| p.factor).collect();
        let lo = factors.iter().copied().fold(f64::INFINITY, f64::min);
        let hi = factors.iter().copied().fold(f64::NEG_INFINITY, f64::max);
        let spread = self.points.iter().map(|p| p.factor_std).fold(0.0, f64::max);
        let range = if (hi - lo).abs() < 1e-12 {
            format!("{lo:.4}")
        } else {
            format!("{lo:.4}-{hi:.4}")
        };
        format!(
            " Unit: {} (`--units {}`): every profile relabelled ω' = {range} ω and refitted (the configurations' own factors spread by at most {spread:.4}); the store is unchanged.",
            self.units.describe(),
            self.units.name()
        )
    }
}

/// Relabels and refits every task of `store` (read from `results_dir`) in `units`.
pub fn relabel(store: &mut StoreContents, results_dir: &Path, units: ReportUnits) -> Result<Relabel, ReportError> {
    let err = |message: String| ReportError::Store {
        path: results_dir.to_owned(),
        message,
    };
    let mut packings: BTreeMap<String, UnitsRecord> = BTreeMap::new();
    if !matches!(units, ReportUnits::Scale(_)) {
        for p in &store.graph.packings {
            let path = packing_path(results_dir, &p.id);
            if path.is_file() {
                let (rec, _, _) = read_packing(&path).map_err(|e| err(format!("{}: {e}", path.display())))?;
                packings.insert(p.id.clone(), rec.units);
            }
        }
    }
    // The factor of each task with a result.
    let mut factor_of: BTreeMap<String, f64> = BTreeMap::new();
    for t in &store.tasks {
        let Some(r) = t.result() else { continue };
        let used = r.result.c_d;
        let new = match units {
            ReportUnits::Scale(_) => units.scale() * used,
            _ => {
                let u = packings.get(&t.task.packing_id).ok_or_else(|| {
                    err(format!(
                        "task {} ({}): its packing {} is not in the store",
                        t.task.id,
                        t.label(),
                        t.task.packing_id
                    ))
                })?;
                units.c_d_of(u).ok_or_else(|| {
                    err(format!(
                        "task {} ({}): packing {} holds no {} moduli ({})",
                        t.task.id,
                        t.label(),
                        t.task.packing_id,
                        units.name(),
                        match units {
                            ReportUnits::Annulus => "a sweep measures them with `[units] annulus = true`".to_owned(),
                            _ => format!(
                                "stored before they were measured: `kappa moduli --add-affine {}` adds them",
                                results_dir.display()
                            ),
                        }
                    ))
                })?
            }
        };
        factor_of.insert(t.task.id.clone(), used / new);
    }
    let mut points = Vec::new();
    let mut new_omega: BTreeMap<String, (f64, f64)> = BTreeMap::new();
    for agg in &mut store.graph.aggregates {
        let f: Vec<f64> = agg.members.iter().filter_map(|id| factor_of.get(id).copied()).collect();
        let (factor, factor_std) = match units {
            ReportUnits::Scale(s) => (1.0 / s, 0.0),
            _ if f.is_empty() => (1.0, 0.0),
            _ => {
                let mean = f.iter().sum::<f64>() / f.len() as f64;
                let var = f.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (f.len().max(2) - 1) as f64;
                (mean, if f.len() > 1 { var.sqrt() } else { 0.0 })
            }
        };
        points.push(PointRelabel {
            stored_omega: agg.omega,
            factor,
            factor_std,
            members: f.len(),
        });
        let omega = agg.omega * factor;
        for id in &agg.members {
            new_omega.insert(id.clone(), (omega, factor));
        }
        agg.omega = omega;
    }
    for t in &mut store.graph.tasks {
        if let Some(&(w, _)) = new_omega.get(&t.id) {
            t.omega = w;
        }
    }
    let mut results: BTreeMap<String, StoredResult> = BTreeMap::new();
    for entry in &mut store.tasks {
        let Some(&(omega, factor)) = new_omega.get(&entry.task.id) else { continue };
        entry.task.omega = omega;
        let task = entry.task.clone();
        if let TaskState::Done(r) | TaskState::Failed(r) = &mut entry.state {
            refit(&task, r, omega, factor);
            results.insert(task.id.clone(), (**r).clone());
        }
    }
    store.summary = store.graph.summarize(&results);
    Ok(Relabel { units, points })
}

/// `r` relabelled to `omega = factor omega_stored` with its fits (and their flags) redone
/// there.
fn refit(task: &PlannedTask, r: &mut StoredResult, omega: f64, factor: f64) {
    let res = &mut r.result;
    let c_d = res.c_d / factor;
    res.c_d = c_d;
    res.t_c = res.r_out / c_d;
    res.omega = omega;
    let Some(profiles) = &res.profiles else { return };
    if res.fits.is_empty() {
        return;
    }
    let data = profiles.radial_data();
    // A fit of a model this kappa does not know is kept as stored.
    let fits: Vec<FitRecord> = res
        .fits
        .iter()
        .map(|f| match f.model.parse() {
            Ok(model) => fit_model(&data, model, omega, &task.fit),
            Err(_) => f.clone(),
        })
        .collect();
    res.flags.retain(|f| !matches!(f, Flag::FitNotConverged { .. }));
    for f in &fits {
        if !f.converged {
            res.flags.push(Flag::FitNotConverged {
                model: f.model.clone(),
                notes: f.notes.join("; "),
            });
        }
    }
    res.fits = fits;
}
