//! The result-store layout: the three HDF5 files round trip exactly (NaN and failed tasks
//! included), refuse newer formats and other kinds, leave nothing behind when a write is cut
//! short, and read in h5py as documented.

use std::collections::BTreeMap;
use std::fs;
use std::path::Path;
use std::process::Command;

use kappa_protocol::cost::{CostPhase, JobCost, PhaseCost};
use kappa_protocol::phase::{Failure, Flag, Outcome};
use kappa_protocol::records::{
    BandSeries, FireSummary, FitRecord, PeriodRecord, ProfileRecord, StationarityRecord, StroboscopicRecord, TaskResult, TrainRecord,
};
use kappa_sim::{ContactStats, FireReport, PackingReport, State, StopReason};
use kappa_store::AggregateTask;
use kappa_store::STORE_FORMAT_VERSION;
use kappa_store::h5::{H5Error, H5Writer};
use kappa_store::paths;
use kappa_store::{LayoutError, PackingRecord, Provenance, StoredResult, UnitsRecord};
use kappa_store::{read_task_result, write_task_result};

/// Debug text distinguishes NaN, infinities and -0.0 and prints every f64 in its shortest
/// round-trip form: equal text means equal values, NaN included.
fn same<T: std::fmt::Debug>(a: &T, b: &T) {
    assert_eq!(format!("{a:?}"), format!("{b:?}"));
}

fn provenance() -> Provenance {
    Provenance {
        kappa_version: "0.1.0".into(),
        git_commit: Some("0123abcd".into()),
        host: "node-7".into(),
        sweep_file: "workflows/demo.toml".into(),
        sweep_text: "version = 1\nname = \"demo\"\n[sweep]\nomega = [1.9, 4.44]\n".into(),
        started_unix: 1_765_000_000.25,
        finished_unix: 1_765_000_123.5,
        wall_seconds: 118.75,
    }
}

fn series(n: usize, scale: f64) -> BandSeries {
    let col = |k: f64| (0..n).map(|i| scale * (k + i as f64 * 0.1)).collect::<Vec<_>>();
    BandSeries {
        c: col(0.01),
        f: col(1.0),
        g: col(-0.5),
        c_err: col(1e-4),
        f_err: col(1e-3),
        g_err: col(2e-3),
        f_err_periods: col(4e-3),
        g_err_periods: col(5e-3),
        rms_residual: col(3e-3),
    }
}

fn fire(i: u64) -> FireSummary {
    FireSummary {
        iterations: 100 + i,
        max_force: 1e-10 * i as f64,
        energy: 0.5 + i as f64,
        converged: i.is_multiple_of(2),
    }
}

fn completed(task_id: &str, omega: f64, kappa_exact: f64, kappa_closed: f64) -> TaskResult {
    let n = 4;
    let mut radial = series(n, 1e-3);
    radial.f[2] = f64::NAN;
    radial.g_err[3] = f64::INFINITY;
    TaskResult {
        task_id: task_id.into(),
        outcome: Outcome::Completed,
        flags: vec![
            Flag::TrainingNotConverged {
                max_displacement: 0.02,
                tolerance: 1e-3,
            },
            Flag::MinimizationNotConverged {
                phase: "train".into(),
                max_force: 3e-4,
            },
            Flag::NotStationary {
                snapshot: 2,
                max_distance: f64::NAN,
                tolerance: 1e-4,
            },
            Flag::ContactLost {
                min_contacts: 3,
                reference_contacts: 20,
            },
            Flag::StrongHarmonic { ratio: 0.31, tolerance: 0.1 },
            Flag::FitNotConverged {
                model: "closed".into(),
                notes: "eps at bound".into(),
            },
            Flag::StrongAzimuthal {
                ratio: f64::NAN,
                tolerance: 0.2,
            },
        ],
        omega,
        omega_phys: omega / 7.5,
        c_d: 4.0 / 3.0,
        t_c: 7.5,
        r_out: 10.0,
        r_in_ref: 3.05,
        dt: 1e-3 / 3.0,
        steps_per_period: 500,
        inflate: Some(fire(0)),
        training: (0..3)
            .map(|b| TrainRecord {
                block: b,
                max_displacement: 0.1 / (b + 1) as f64,
                rms_displacement: 0.03 / (b + 1) as f64,
                activity: Some(activity(b as usize)),
                fire: fire(u64::from(b)),
            })
            .collect(),
        periods: (0..2)
            .map(|p| PeriodRecord {
                period: p,
                min_inner_contacts: 18 + p,
                max_inner_contacts: 22,
                min_inner_force: 1.5,
                max_inner_force: 2.5,
                mean_inner_force: 2.0 + f64::from(p),
            })
            .collect(),
        reference_inner_contacts: 21,
        profiles: Some(ProfileRecord {
            chi: vec![0.35, 0.5, 0.65, 0.8],
            chi_lo: vec![0.3, 0.45, 0.6, 0.75],
            chi_hi: vec![0.45, 0.6, 0.75, 0.9],
            chi_mean: vec![0.36, 0.51, 0.66, 0.81],
            count: vec![40, 55, 70, 85],
            samples: 200,
            periods: 10.0,
            radial,
            radial_2w: series(n, 1e-5),
            azimuthal: series(n, 1e-4),
            azimuthal_2w: series(n, 1e-6),
        }),
        harmonic_ratio: 0.031,
        azimuthal_ratio: f64::NAN,
        stationarity: (0..2)
            .map(|s| StationarityRecord {
                snapshot: s,
                measure_step: 1234 * u64::from(s + 1),
                drive_phase: 1.25 * f64::from(s),
                max_distance: 1e-7,
                rms_distance: 1e-8,
                activity: None,
                fire: fire(7),
            })
            .collect(),
        stroboscopic: (0..3)
            .map(|p| StroboscopicRecord {
                period: p,
                measure_step: 4096 * u64::from(p + 3),
                max_distance: 0.2 * f64::from(p),
                rms_distance: 1e-3 * f64::from(p + 1),
                activity: Some(kappa_analysis::PlasticActivity {
                    threshold: 0.05,
                    moved: p as usize,
                    fraction: 1e-4 * f64::from(p),
                    max: 0.2 * f64::from(p),
                    rms: 1e-3 * f64::from(p + 1),
                    quantiles: [1e-4, 2e-4, 3e-4, 0.1 * f64::from(p)],
                }),
            })
            .collect(),
        fits: vec![
            FitRecord {
                model: "exact".into(),
                kappa: kappa_exact,
                gamma0: 0.1 * omega,
                kappa_err: 0.05,
                gamma0_err: 0.01,
                eps: 1.0,
                delta1: 0.005,
                delta2: -0.001,
                chi_in: 0.305,
                chi2_dof: 1.1,
                dof: 6,
                converged: true,
                notes: vec![],
            },
            FitRecord {
                model: "closed".into(),
                kappa: kappa_closed,
                gamma0: f64::NAN,
                kappa_err: f64::NAN,
                gamma0_err: f64::NAN,
                eps: 1.5,
                delta1: 0.005,
                delta2: 0.0,
                chi_in: 0.305,
                chi2_dof: f64::INFINITY,
                dof: 6,
                converged: false,
                notes: vec!["eps at bound".into(), "singular \"Jacobian\"".into()],
            },
        ],
        particle_steps: 123_456_789_012,
        statics: None,
    }
}

fn activity(moved: usize) -> kappa_analysis::PlasticActivity {
    kappa_analysis::PlasticActivity {
        threshold: 0.05,
        moved,
        fraction: moved as f64 / 9000.0,
        max: 0.3 + moved as f64,
        rms: 0.01,
        quantiles: [1e-4, 1e-3, 0.02, 0.2],
    }
}

fn failed(task_id: &str, omega: f64) -> TaskResult {
    TaskResult {
        task_id: task_id.into(),
        outcome: Outcome::Failed(Failure::Diverged {
            phase: "train".into(),
            message: "NaN velocity of disk 7 at step 1200".into(),
        }),
        flags: vec![],
        omega,
        omega_phys: f64::NAN,
        c_d: 4.0 / 3.0,
        t_c: 7.5,
        r_out: 10.0,
        r_in_ref: 3.05,
        dt: 1e-3,
        steps_per_period: 500,
        inflate: None,
        training: vec![],
        periods: vec![],
        reference_inner_contacts: 0,
        profiles: None,
        harmonic_ratio: f64::NAN,
        azimuthal_ratio: f64::NAN,
        stationarity: vec![],
        stroboscopic: vec![],
        fits: vec![],
        particle_steps: 0,
        statics: None,
    }
}

const PARAMS: &str = r#"{"id":"t1","packing_id":"p0","seed":3,"omega":1.9,"params":{"system":{"n":500}}}"#;

fn listing(dir: &Path) -> Vec<String> {
    let mut out = Vec::new();
    for e in fs::read_dir(dir).unwrap() {
        let e = e.unwrap();
        let name = e.file_name().to_string_lossy().into_owned();
        if e.file_type().unwrap().is_dir() {
            out.extend(listing(&e.path()).into_iter().map(|n| format!("{name}/{n}")));
        } else {
            out.push(name);
        }
    }
    out.sort();
    out
}

#[test]
fn paths_follow_the_documented_tree() {
    let root = Path::new("/r");
    assert_eq!(paths::task_dir(root, "ab"), Path::new("/r/tasks/ab"));
    assert_eq!(paths::result_path(root, "ab"), Path::new("/r/tasks/ab/result.h5"));
    assert_eq!(paths::packing_dir(root, "cd"), Path::new("/r/packings/cd"));
    assert_eq!(paths::packing_path(root, "cd"), Path::new("/r/packings/cd/packing.h5"));
    assert_eq!(paths::summary_path(root), Path::new("/r/summary.h5"));
}

#[test]
fn task_result_round_trips_exactly() {
    let dir = tempfile::tempdir().unwrap();
    let path = paths::result_path(dir.path(), "t1");
    let result = completed("t1", 1.9, 2.5, f64::NAN);
    kappa_store::write_task_result(&path, &result, &provenance(), PARAMS).unwrap();
    let (back, prov, params) = kappa_store::read_task_result(&path).unwrap();
    same(&back, &result);
    assert_eq!(prov, provenance());
    assert_eq!(params, PARAMS);
    assert_eq!(listing(dir.path()), vec!["tasks/t1/result.h5"]);
}

#[test]
fn stored_result_round_trips_with_its_seed() {
    let dir = tempfile::tempdir().unwrap();
    let path = paths::result_path(dir.path(), "t1");
    let stored = StoredResult {
        result: completed("t1", 4.44, f64::NAN, 1.0),
        provenance: provenance(),
        seed: 17,
        params_json: r#"{"system":{}}"#.into(),
        cost: Some(task_cost()),
    };
    kappa_store::write_stored_result(&path, &stored).unwrap();
    same(&kappa_store::read_stored_result(&path).unwrap(), &stored);
    // Without a seed in the parameters there is none in the file, and no StoredResult.
    kappa_store::write_task_result(&path, &stored.result, &stored.provenance, "{}").unwrap();
    let e = kappa_store::read_stored_result(&path).unwrap_err().to_string();
    assert!(e.contains("seed"), "{e}");
}

#[test]
fn failed_task_round_trips_with_its_reason() {
    let dir = tempfile::tempdir().unwrap();
    let path = paths::result_path(dir.path(), "t2");
    let result = failed("t2", 4.44);
    let prov = Provenance {
        git_commit: None,
        ..provenance()
    };
    kappa_store::write_task_result(&path, &result, &prov, "{}").unwrap();
    let (back, prov_back, params) = kappa_store::read_task_result(&path).unwrap();
    same(&back, &result);
    assert_eq!(back.outcome, result.outcome);
    assert_eq!(prov_back, prov, "an unknown commit stays unknown");
    assert_eq!(params, "{}");
}

fn packing() -> PackingRecord {
    let n = 5;
    let f = |k: f64| (0..n).map(|i| k * (i as f64 + 1.0) / 3.0).collect::<Vec<_>>();
    let mut fx = f(-1e-9);
    fx[1] = -0.0;
    PackingRecord {
        id: "p0".into(),
        seed: 3,
        state: State::from_parts(
            vec![5, 3, 1, 2, 4],
            [f(1.1), f(-0.7), f(1e-12), vec![0.0; n]],
            [fx, f(2e-9), vec![0.5, 0.7, 0.5, 0.7, 0.5], vec![1.0; n]],
            3.0,
            0.0,
            9.876_543_210_123,
            42,
        )
        .unwrap(),
        report: PackingReport {
            n,
            phi: 0.88,
            r_in: 3.0,
            r_out: 9.876_543_210_123,
            seed: u64::MAX - 1,
            compression_steps: 17,
            fire_iterations: 99_999,
            final_fire: FireReport {
                iterations: 321,
                force_evaluations: 400,
                max_force: 9e-13,
                energy: 1.25e-3,
                relative_energy_change: 1e-16,
                reason: StopReason::ForceTolerance,
            },
            contacts: ContactStats {
                disks: n,
                pair_contacts: 7,
                inner_wall_contacts: 2,
                outer_wall_contacts: 3,
                mean_contacts: 4.4,
                rattlers: 1,
                mean_contacts_non_rattlers: 4.75,
                isostaticity: 1.0 / 7.0,
            },
        },
        units: UnitsRecord {
            source: "measured".into(),
            lambda: 1.5,
            mu: 0.7,
            bulk: 2.2,
            pressure: 1e-3,
            density: 0.9,
            c_d: (2.9f64 / 0.9).sqrt(),
            shear_anisotropy: 0.03,
            affine: Some(kappa_moduli::Moduli::from_lame(2.5, 1.9, 1e-3, 0.9, 0.01)),
            affine_added: Some("added later".into()),
            annulus: Some(kappa_moduli::AnnulusSummary {
                inflate: 0.5,
                interior: true,
                lambda: 1.4,
                lambda_err: 0.1,
                mu: 0.6,
                mu_err: 0.05,
                bulk: 2.0,
                bulk_err: 0.1,
                pressure: 1.1e-3,
                density: 0.9,
                c_d: 1.8,
                c_d_err: 0.02,
            }),
        },
        dt_max: 0.0123,
        cost: Some(JobCost {
            sessions: 1,
            wall_seconds: 21.5,
            phases: [
                (CostPhase::Preparation, phase_cost(1.85, 0, Some(17_532), 10_000)),
                (CostPhase::Moduli, phase_cost(19.5, 0, None, 2000)),
            ]
            .into(),
        }),
    }
}

fn phase_cost(wall: f64, particle_steps: u64, force_evaluations: Option<u64>, disks: u64) -> PhaseCost {
    PhaseCost {
        wall_seconds: wall,
        cpu_seconds: wall * 0.75,
        particle_steps,
        force_evaluations,
        disks,
    }
}

/// A resumed task's cost: two sessions, one phase's CPU time unknown.
fn task_cost() -> JobCost {
    let mut measure = phase_cost(40.0, 1_010_000_000, Some(0), 10_000);
    measure.cpu_seconds = f64::NAN;
    JobCost {
        sessions: 2,
        wall_seconds: 75.25,
        phases: [
            (CostPhase::Inflate, phase_cost(3.0, 0, Some(40_000), 10_000)),
            (CostPhase::Train, phase_cost(30.0, 900_000_000, Some(33_000), 10_000)),
            (CostPhase::Measure, measure),
            (CostPhase::Stationarity, phase_cost(2.0, 0, Some(9_900), 10_000)),
            (CostPhase::Fit, phase_cost(0.25, 0, Some(0), 10_000)),
        ]
        .into(),
    }
}

/// A result or packing stored before costs were kept (no `/cost`) reads as having no cost,
/// not as an error; a stored cost reads back as written, attribute by attribute and with its
/// totals, and can be read alone.
#[test]
fn a_cost_round_trips_and_a_file_without_one_reads_as_no_cost() {
    let dir = tempfile::tempdir().unwrap();
    let path = paths::result_path(dir.path(), "t1");
    let mut stored = StoredResult {
        result: completed("t1", 4.44, 1.0, 1.0),
        provenance: provenance(),
        seed: 17,
        params_json: "{}".into(),
        cost: None,
    };
    kappa_store::write_stored_result(&path, &stored).unwrap();
    assert_eq!(kappa_store::read_stored_result(&path).unwrap().cost, None);
    assert_eq!(kappa_store::read_cost_of(&path).unwrap(), None);
    stored.cost = Some(task_cost());
    kappa_store::write_stored_result(&path, &stored).unwrap();
    same(&kappa_store::read_cost_of(&path).unwrap(), &stored.cost);
    let reader = kappa_store::h5::H5Reader::open(&path, u64::from(STORE_FORMAT_VERSION)).unwrap();
    let g = reader.root().unwrap().group("cost").unwrap();
    assert_eq!(g.get_u64("sessions").unwrap(), 2);
    assert_eq!(g.get_u64("particle_steps").unwrap(), 1_910_000_000);
    assert_eq!(g.get_u64("force_evaluations").unwrap(), 82_900);
    assert!(g.get_f64("cpu_seconds").unwrap().is_nan(), "a phase's unknown CPU time makes the total unknown");
    assert_eq!(g.get_str("wall_seconds_units").unwrap(), "s");
    let packing_path = paths::packing_path(dir.path(), "p0");
    let mut p = packing();
    p.cost = None;
    kappa_store::write_packing(&packing_path, &p, &provenance(), "{}").unwrap();
    assert_eq!(kappa_store::read_packing(&packing_path).unwrap().0.cost, None);
    let moduli = kappa_store::h5::H5Reader::open(&packing_path, u64::from(STORE_FORMAT_VERSION)).unwrap();
    assert!(!moduli.root().unwrap().has("cost"));
}

#[test]
fn packing_round_trips_bit_for_bit() {
    let dir = tempfile::tempdir().unwrap();
    let path = paths::packing_path(dir.path(), "p0");
    let p = packing();
    kappa_store::write_packing(&path, &p, &provenance(), r#"{"seed":3}"#).unwrap();
    let (back, prov, params) = kappa_store::read_packing(&path).unwrap();
    assert_eq!(back, p);
    let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
    let (x, xb) = (p.state.xs().collect::<Vec<_>>(), back.state.xs().collect::<Vec<_>>());
    let (vx, vxb) = (p.state.vxs().collect::<Vec<_>>(), back.state.vxs().collect::<Vec<_>>());
    for (a, b) in [(&xb, &x), (&back.state.fx, &p.state.fx), (&vxb, &vx)] {
        assert_eq!(bits(a), bits(b));
    }
    assert_eq!(prov, provenance());
    assert_eq!(params, r#"{"seed":3}"#);

    // An overridden c_d has NaN moduli.
    let mut o = packing();
    o.units = UnitsRecord {
        source: "override".into(),
        lambda: f64::NAN,
        mu: f64::NAN,
        bulk: f64::NAN,
        pressure: f64::NAN,
        density: f64::NAN,
        c_d: 1.0,
        shear_anisotropy: f64::NAN,
        affine: None,
        affine_added: None,
        annulus: None,
    };
    o.report.final_fire.reason = StopReason::Stalled;
    kappa_store::write_packing(&path, &o, &provenance(), "{}").unwrap();
    same(&kappa_store::read_packing(&path).unwrap().0, &o);
}

fn aggregate(id: &str, omega: f64, members: &[&str]) -> AggregateTask {
    AggregateTask {
        id: id.into(),
        omega,
        axes: BTreeMap::new(),
        members: members.iter().map(|m| m.to_string()).collect(),
    }
}

/// Three omega points, three seeds each: kappa = 1 + 0.5 omega + noise that averages out.
fn sweep_results() -> Vec<(AggregateTask, Vec<TaskResult>)> {
    let omegas = [1.9, 4.44, 6.34];
    let noise = [-0.1, 0.0, 0.1];
    omegas
        .iter()
        .enumerate()
        .map(|(i, &w)| {
            let ids: Vec<String> = (0..3).map(|s| format!("t{i}{s}")).collect();
            let results: Vec<TaskResult> = (0..3)
                .map(|s| {
                    let k = 1.0 + 0.5 * w + noise[s];
                    // The closed model failed on one seed (NaN), and one task of the last
                    // point failed outright.
                    if i == 2 && s == 2 {
                        failed(&ids[s], w)
                    } else {
                        completed(&ids[s], w, k, if s == 0 { f64::NAN } else { 2.0 * k })
                    }
                })
                .collect();
            let refs: Vec<&str> = ids.iter().map(String::as_str).collect();
            (aggregate(&format!("a{i}"), w, &refs), results)
        })
        .collect()
}

#[test]
fn summary_statistics_and_trends_round_trip() {
    let dir = tempfile::tempdir().unwrap();
    let path = paths::summary_path(dir.path());
    let input = sweep_results();
    let written = kappa_store::write_summary(&path, &input, &provenance()).unwrap();
    let (back, prov) = kappa_store::read_summary(&path).unwrap();
    same(&back, &written);
    assert_eq!(prov, provenance());

    let a0 = &written.points[0];
    assert_eq!(a0.id, "a0");
    assert_eq!(a0.member_ids, vec!["t00", "t01", "t02"]);
    assert_eq!((a0.members, a0.done, a0.done_ids.len()), (3, 3, 3));
    assert_eq!(a0.flags["ContactLost"], 3);
    let exact = &a0.models["exact"];
    assert_eq!(exact.chi2_dof, 1.1);
    assert_eq!(exact.kappa.count, 3);
    assert!((exact.kappa.mean - (1.0 + 0.5 * 1.9)).abs() < 1e-12);
    assert!((exact.kappa.std - 0.1).abs() < 1e-12);
    // t_{0.975, 2} = 4.302652729749464 (scipy.stats.t.ppf).
    assert!((exact.kappa.ci95 - 4.302_652_729_749_464 * 0.1 / 3f64.sqrt()).abs() < 1e-9);
    let closed = &a0.models["closed"];
    assert_eq!(closed.kappa.count, 2, "the NaN fit is left out");
    assert_eq!(closed.gamma0.count, 0);
    assert!(closed.gamma0.mean.is_nan());

    let a2 = &written.points[2];
    assert_eq!(a2.failed_ids, vec!["t22"]);
    assert_eq!(a2.done_ids, vec!["t20", "t21"]);
    let exact2 = &a2.models["exact"];
    assert_eq!(exact2.kappa.count, 2);

    let t = written.trends.iter().find(|t| t.model == "exact").unwrap();
    assert!(t.axes.is_empty());
    assert_eq!(t.kappa.points, 3);
    assert!(t.kappa.weighted);
    assert!(t.kappa.note.is_empty());
    // The last point's mean is 1 + 0.5 w - 0.05: not exactly on the line, but close.
    assert!((t.kappa.slope - 0.5).abs() < 0.05, "{:?}", t.kappa);
    let tc = written.trends.iter().find(|t| t.model == "closed").unwrap();
    assert!(
        tc.gamma0.slope.is_nan() && !tc.gamma0.note.is_empty(),
        "no gamma0 values, no trend: {:?}",
        tc.gamma0
    );
}

#[test]
fn a_newer_format_is_refused_and_not_overwritten() {
    let dir = tempfile::tempdir().unwrap();
    let path = paths::result_path(dir.path(), "t1");
    let w = H5Writer::create(&path, u64::from(STORE_FORMAT_VERSION) + 1).unwrap();
    w.root().unwrap().set_str("kind", "task_result").unwrap();
    w.commit().unwrap();
    let e = kappa_store::read_task_result(&path).unwrap_err();
    assert!(matches!(e, LayoutError::H5(H5Error::NewerFormat { .. })), "{e:?}");
    let text = e.to_string();
    assert!(text.contains("newer") && text.contains("result.h5"), "{text}");
    let e = kappa_store::write_task_result(&path, &failed("t1", 1.0), &provenance(), "{}").unwrap_err();
    assert!(matches!(e, LayoutError::H5(H5Error::NewerFormat { action: "overwrite", .. })), "{e:?}");
    assert!(matches!(kappa_store::read_summary(&path), Err(LayoutError::H5(H5Error::NewerFormat { .. }))));
}

#[test]
fn a_file_of_another_kind_is_refused() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("result.h5");
    kappa_store::write_task_result(&path, &failed("t1", 1.0), &provenance(), "{}").unwrap();
    match kappa_store::read_packing(&path) {
        Err(LayoutError::WrongKind { expected, found, .. }) => assert_eq!((expected, found.as_str()), ("packing", "task_result")),
        other => panic!("expected WrongKind, got {other:?}"),
    }
}

#[test]
fn an_interrupted_write_leaves_no_file_and_no_temporary() {
    let dir = tempfile::tempdir().unwrap();
    let path = paths::result_path(dir.path(), "t1");
    // A model name HDF5 cannot hold fails the write half-way, after the profiles are written.
    let mut bad = completed("t1", 1.9, 2.5, 3.0);
    bad.fits[1].model = "closed/form".into();
    let e = kappa_store::write_task_result(&path, &bad, &provenance(), PARAMS).unwrap_err();
    assert!(e.to_string().contains("closed/form"), "{e}");
    assert!(listing(dir.path()).is_empty(), "left behind: {:?}", listing(dir.path()));

    // A failed rewrite keeps the committed file as it was.
    let good = completed("t1", 1.9, 2.5, 3.0);
    kappa_store::write_task_result(&path, &good, &provenance(), PARAMS).unwrap();
    assert!(kappa_store::write_task_result(&path, &bad, &provenance(), PARAMS).is_err());
    same(&kappa_store::read_task_result(&path).unwrap().0, &good);
    assert_eq!(listing(dir.path()), vec!["tasks/t1/result.h5"]);
}

fn python_has_h5py() -> bool {
    Command::new("python3")
        .args(["-c", "import h5py, numpy"])
        .output()
        .map(|o| o.status.success())
        .unwrap_or(false)
}

/// Whether python3 has h5py; without it a test is skipped, unless `KAPPA_REQUIRE_TOOLS=1`.
fn h5py_or_skip() -> bool {
    if python_has_h5py() {
        return true;
    }
    assert!(
        std::env::var("KAPPA_REQUIRE_TOOLS").as_deref() != Ok("1"),
        "python3 `h5py` package missing (tests/setup.sh installs it)"
    );
    eprintln!("skipped: python3 `h5py` package not installed");
    false
}

/// Reads the documented objects with h5py and checks their values against what was written.
const H5PY_CHECK: &str = r#"
import json, math, sys
import h5py, numpy as np

result_path, summary_path = sys.argv[1], sys.argv[2]
with h5py.File(result_path, "r") as f:
    a = f.attrs
    assert int(a["kappa_format"]) >= 1
    assert a["kind"] == "task_result", a["kind"]
    assert a["task_id"] == "t1"
    assert a["outcome"] == "completed"
    assert json.loads(a["outcome_json"]) == "Completed"
    flags = json.loads(a["flags_json"])
    assert "ContactLost" in flags[3], flags
    assert int(f["flags"].attrs["count"]) == 7
    assert f["flags/3"].attrs["kind"] == "ContactLost"
    assert int(f["flags/3"].attrs["min_contacts"]) == 3
    assert math.isnan(f["flags/2"].attrs["max_distance"])
    assert float(a["omega"]) == 1.9
    assert abs(float(a["omega_phys"]) - 1.9 / 7.5) < 1e-15
    for k in ["c_d", "t_c", "r_out", "r_in_ref", "dt", "started_unix", "finished_unix", "wall_seconds"]:
        assert isinstance(a[k], (float, np.floating)), k
    assert int(a["steps_per_period"]) == 500
    assert int(a["seed"]) == 3
    assert int(a["particle_steps"]) == 123456789012
    assert a["host"] == "node-7" and a["git_commit"] == "0123abcd"
    assert "omega = [1.9, 4.44]" in a["sweep_text"]
    assert json.loads(a["params_json"])["seed"] == 3

    p = f["profiles"]
    chi = p["chi"][()]
    assert chi.dtype == np.float64 and chi.shape == (4,)
    assert np.allclose(chi, [0.35, 0.5, 0.65, 0.8])
    assert p["count"].dtype == np.uint64 and list(p["count"][()]) == [40, 55, 70, 85]
    assert int(p.attrs["samples"]) == 200
    for part in ["radial", "radial_2w", "azimuthal", "azimuthal_2w"]:
        for ds in ["c", "f", "g", "c_err", "f_err", "g_err", "rms_residual"]:
            assert p[part][ds].shape == (4,), (part, ds)
    f_rad = p["radial/f"][()]
    assert math.isnan(f_rad[2]) and abs(f_rad[0] - 1e-3) < 1e-18
    assert np.isinf(p["radial/g_err"][3])

    ex = f["fits/exact"].attrs
    assert float(ex["kappa"]) == 2.5 and int(ex["dof"]) == 6 and int(ex["index"]) == 0
    assert ex["converged"] == True and isinstance(ex["converged"], (bool, np.bool_))
    cl = f["fits/closed"].attrs
    assert math.isnan(cl["gamma0"]) and cl["converged"] == False
    assert list(cl["notes"]) == ["eps at bound", 'singular "Jacobian"']
    for k in ["kappa", "gamma0", "kappa_err", "gamma0_err", "eps", "delta1", "delta2", "chi_in", "chi2_dof"]:
        assert k in ex, k

    d = f["diagnostics"]
    assert float(d.attrs["harmonic_ratio"]) == 0.031 and math.isnan(d.attrs["azimuthal_ratio"])
    assert int(d.attrs["reference_inner_contacts"]) == 21
    assert int(d["inflate"].attrs["iterations"]) == 100
    t = d["training"]
    assert list(t["block"][()]) == [0, 1, 2]
    assert np.allclose(t["max_displacement"][()], [0.1, 0.05, 0.1 / 3])
    assert list(t["fire_iterations"][()]) == [100, 101, 102]
    assert t["fire_converged"].dtype == np.bool_ and list(t["fire_converged"][()]) == [True, False, True]
    assert list(t["rms_displacement"].shape) == [3] and t["fire_max_force"].shape == (3,)
    per = d["periods"]
    assert list(per["min_inner_contacts"][()]) == [18, 19]
    assert np.allclose(per["mean_inner_force"][()], [2.0, 3.0])
    st = d["stationarity"]
    assert list(st["measure_step"][()]) == [1234, 2468]
    assert np.allclose(st["drive_phase"][()], [0.0, 1.25])

with h5py.File(summary_path, "r") as f:
    assert f.attrs["kind"] == "summary"
    ids = list(f.attrs["aggregate_ids"])
    assert ids == ["a0", "a1", "a2"], ids
    assert list(f.attrs["models"]) == ["closed", "exact"]
    # kappa(omega) from the per-aggregate groups ...
    rows = sorted((float(f["aggregates"][i].attrs["omega"]), f["aggregates"][i]["exact"]) for i in ids)
    omega = [w for w, _ in rows]
    kappa = [float(g.attrs["kappa_mean"]) for _, g in rows]
    assert omega == [1.9, 4.44, 6.34]
    assert np.allclose(kappa, [1.95, 3.22, 4.17 - 0.05]), kappa
    g0 = f["aggregates/a0/exact"].attrs
    assert int(g0["kappa_count"]) == 3 and abs(float(g0["kappa_std"]) - 0.1) < 1e-12
    assert abs(float(g0["kappa_ci95"]) - 4.302652729749464 * 0.1 / math.sqrt(3)) < 1e-9
    assert list(f["aggregates/a2"].attrs["failed"]) == ["t22"]
    assert list(f["aggregates/a0"].attrs["members"]) == ["t00", "t01", "t02"]
    assert list(f["aggregates/a0"].attrs["completed"]) == ["t00", "t01", "t02"]
    assert int(f["aggregates/a0/closed"].attrs["gamma0_count"]) == 0
    # ... and from the table.
    tab = f["table/exact"]
    assert np.allclose(tab["omega"][()], [1.9, 4.44, 6.34])
    assert np.allclose(tab["kappa_mean"][()], kappa)
    assert list(tab["kappa_count"][()]) == [3, 3, 2]
    for k in ["kappa_std", "kappa_ci95", "gamma0_mean", "gamma0_std", "gamma0_ci95", "gamma0_count"]:
        assert tab[k].shape == (3,), k
    tr = f["trends/0/exact/kappa"].attrs
    assert abs(float(tr["slope"]) - 0.5) < 0.05 and int(tr["points"]) == 3 and tr["weighted"] == True
    assert tr["note"] == ""
    for k in ["intercept", "intercept_err", "slope_err", "covariance", "chi2", "dof"]:
        assert k in tr, k
    assert math.isnan(f["trends/0/closed/gamma0"].attrs["slope"])
print("ok")
"#;

#[test]
fn h5py_reads_the_documented_layout() {
    if !h5py_or_skip() {
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let result = paths::result_path(dir.path(), "t1");
    let stored = StoredResult {
        result: completed("t1", 1.9, 2.5, f64::NAN),
        provenance: provenance(),
        seed: 3,
        params_json: PARAMS.into(),
        cost: None,
    };
    kappa_store::write_stored_result(&result, &stored).unwrap();
    let summary = paths::summary_path(dir.path());
    kappa_store::write_summary(&summary, &sweep_results(), &provenance()).unwrap();
    let out = Command::new("python3").arg("-c").arg(H5PY_CHECK).arg(&result).arg(&summary).output().unwrap();
    assert!(
        out.status.success(),
        "h5py check failed:\nstdout: {}\nstderr: {}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
    assert_eq!(String::from_utf8_lossy(&out.stdout).trim(), "ok");
}

#[test]
fn summary_with_further_axes_failures_and_missing_results() {
    let dir = tempfile::tempdir().unwrap();
    let path = paths::summary_path(dir.path());
    let mut input = Vec::new();
    for (p, phi) in [0.86, 0.88].into_iter().enumerate() {
        for (i, w) in [1.0, 2.0, 3.0, 4.0].into_iter().enumerate() {
            let ids: Vec<String> = (0..2).map(|s| format!("t{p}{i}{s}")).collect();
            let mut agg = aggregate(&format!("a{p}{i}"), w, &[&ids[0], &ids[1], "never-run"]);
            agg.axes.insert("system.phi".into(), phi);
            let results = vec![completed(&ids[1], w, 2.0 + phi * w, 1.0), completed(&ids[0], w, 2.2 + phi * w, 1.0)];
            input.push((agg, results));
        }
    }
    // A point whose tasks all failed.
    let mut agg = aggregate("dead", 5.0, &["x0", "x1"]);
    agg.axes.insert("system.phi".into(), 0.9);
    input.push((agg, vec![failed("x0", 5.0), failed("x1", 5.0)]));
    let written = kappa_store::write_summary(&path, &input, &provenance()).unwrap();
    let (back, _) = kappa_store::read_summary(&path).unwrap();
    same(&back, &written);

    let a = &written.points[0];
    assert_eq!(a.done_ids, vec!["t000", "t001"], "member order, not the order given");
    assert_eq!(a.member_ids.len(), 3);
    assert!(a.failed_ids.is_empty(), "a member without a result is neither completed nor failed");
    assert_eq!(a.axes["system.phi"], 0.86);
    let dead = written.points.last().unwrap();
    assert_eq!(dead.failed_ids, vec!["x0", "x1"]);
    assert!(dead.models.is_empty(), "nothing completed, no statistics");

    // One series per value of the further axis, each with its own slope.
    let series: Vec<_> = written.trends.iter().filter(|t| t.model == "exact").collect();
    assert_eq!(series.len(), 3);
    for (t, phi) in series.iter().zip([0.86, 0.88]) {
        assert_eq!(t.axes["system.phi"], phi);
        assert!((t.kappa.slope - phi).abs() < 1e-9, "{:?}", t.kappa);
        assert_eq!(t.kappa.points, 4);
    }
    assert_eq!(series[2].kappa.points, 0);
    assert!(!series[2].kappa.note.is_empty());
}

/// The README's "Reading results with h5py" example, verbatim: it must run on a store.
const README_EXAMPLE: &str = r#"
import json

import h5py
import numpy as np

# kappa(omega): one row per omega point, statistics over the configurations.
with h5py.File("results/summary.h5", "r") as f:
    table = f["table/exact"]                      # or "table/closed"
    order = np.argsort(table["omega"][()])
    omega = table["omega"][()][order]
    kappa = table["kappa_mean"][()][order]
    ci95 = table["kappa_ci95"][()][order]        # half-width of the 95% interval
    n = table["kappa_count"][()][order]
    for w, k, ci, m in zip(omega, kappa, ci95, n):
        print(f"omega = {w:5.2f}   kappa = {k:.3f} ± {ci:.3f}   ({m} configurations)")
    trend = f["trends/0/exact/kappa"].attrs      # series 0: the only one without extra axes
    print(f"kappa(omega) = {trend['intercept']:.3f} + {trend['slope']:.3f} omega")
    # A task behind the first omega point.
    first = f.attrs["aggregate_ids"][0]           # lists are string arrays
    task_id = f["aggregates"][first].attrs["completed"][0]

# Its radial profile: u(chi, t) = c + f sin(Omega t) + g cos(Omega t), in units of r_out.
with h5py.File(f"results/tasks/{task_id}/result.h5", "r") as r:
    print("task", r.attrs["task_id"], "omega", r.attrs["omega"], r.attrs["outcome"])
    print("flags:", [next(iter(flag)) for flag in json.loads(r.attrs["flags_json"])])
    chi = r["profiles/chi"][()]
    f_, g_ = r["profiles/radial/f"][()], r["profiles/radial/g"][()]
    f_err = r["profiles/radial/f_err"][()]
    for x, a, b, e in zip(chi, f_, g_, f_err):
        print(f"chi = {x:.3f}   f = {a: .3e} ± {e:.1e}   g = {b: .3e}")
    fit = r["fits/exact"].attrs
    print(f"fit: kappa = {fit['kappa']:.3f} ± {fit['kappa_err']:.3f}, gamma0 = {fit['gamma0']:.3f}")
"#;

#[test]
fn the_readme_h5py_example_runs() {
    if !h5py_or_skip() {
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let root = dir.path().join("results");
    let input = sweep_results();
    for (_, results) in &input {
        for r in results {
            let stored = StoredResult {
                result: r.clone(),
                provenance: provenance(),
                seed: 0,
                params_json: "{}".into(),
                cost: None,
            };
            kappa_store::write_stored_result(paths::result_path(&root, &r.task_id), &stored).unwrap();
        }
    }
    kappa_store::write_summary(paths::summary_path(&root), &input, &provenance()).unwrap();
    let out = Command::new("python3").arg("-c").arg(README_EXAMPLE).current_dir(dir.path()).output().unwrap();
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "README example failed:\nstdout: {stdout}\nstderr: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(stdout.contains("omega =  1.90   kappa = 1.950 ±"), "{stdout}");
    assert!(stdout.contains("kappa(omega) = "), "{stdout}");
    assert!(stdout.contains("task t00 omega 1.9 completed"), "{stdout}");
    assert!(stdout.contains("'ContactLost'"), "{stdout}");
    assert!(stdout.contains("fit: kappa = 1.850"), "{stdout}");
}

/// One point per `(omega, kappas)`: a configuration per exact-model kappa (closed-model kappa
/// `1 + omega`), task ids `t<point><configuration>`, aggregate ids `a<point>`.
fn ensemble(values: &[(f64, &[f64])]) -> Vec<(AggregateTask, Vec<TaskResult>)> {
    values
        .iter()
        .enumerate()
        .map(|(i, (w, ks))| {
            let ids: Vec<String> = (0..ks.len()).map(|s| format!("t{i}{s}")).collect();
            let refs: Vec<&str> = ids.iter().map(String::as_str).collect();
            let results = ks.iter().zip(&ids).map(|(k, id)| completed(id, *w, *k, 1.0 + *w)).collect();
            (aggregate(&format!("a{i}"), *w, &refs), results)
        })
        .collect()
}

/// The conventions of the one ensemble summary (`kappa_store::summary`), pinned on a
/// hand-computed example and read back from `summary.h5`: mean and sample std (divisor
/// n - 1) per point, the Student-t 95% half-width, and the trend of the means weighted by
/// `1 / sem^2`, each std floored at the series' median std (a point of one configuration
/// gets that median).
#[test]
fn summary_conventions_on_a_hand_computed_example() {
    // exact-model kappa per configuration at omega = 1, 2, 3, 4 (omega = 3 has one).
    let values: [(f64, &[f64]); 4] = [(1.0, &[2.0, 2.2, 2.4]), (2.0, &[2.9, 3.1]), (3.0, &[4.1]), (4.0, &[4.8, 5.2])];
    let input = ensemble(&values);
    let dir = tempfile::tempdir().unwrap();
    let path = paths::summary_path(dir.path());
    let written = kappa_store::write_summary(&path, &input, &provenance()).unwrap();
    let (s, _) = kappa_store::read_summary(&path).unwrap();
    same(&s, &written);

    let close = |a: f64, b: f64| (a - b).abs() <= 1e-12 * b.abs().max(1.0);
    // t_{0.975, nu} in closed form: nu = 1, tan(pi (p - 1/2)); nu = 2, (2p - 1) / sqrt(2 p (1 - p)).
    let t1 = (std::f64::consts::PI * 0.475).tan();
    let t2 = 0.95 / (2.0 * 0.975 * 0.025f64).sqrt();
    assert!(close(t1, 12.706_204_736_174_707) && close(t2, 4.302_652_729_749_464));
    // (mean, std, ci95 half-width, count) by hand.
    let want = [
        (2.2, 0.2, t2 * 0.2 / 3f64.sqrt(), 3),
        (3.0, 0.02f64.sqrt(), t1 * 0.1, 2),
        (4.1, f64::NAN, f64::NAN, 1),
        (5.0, 0.08f64.sqrt(), t1 * 0.2, 2),
    ];
    for (p, (mean, std, ci95, count)) in s.points.iter().zip(want) {
        let k = &p.models["exact"].kappa;
        assert_eq!(k.count, count, "{p:?}");
        assert!(close(k.mean, mean), "{k:?}");
        if count == 1 {
            assert!(k.std.is_nan() && k.ci95.is_nan() && k.ci95_lo.is_nan(), "one configuration, no spread: {k:?}");
        } else {
            // The quantile is statrs' numerical inverse: good to 1e-9, not to the last bit.
            let near = |a: f64, b: f64| (a - b).abs() <= 1e-9 * b.abs();
            assert!(close(k.std, std) && near(k.ci95, ci95), "{k:?}");
            assert!(near(k.ci95_lo, mean - ci95) && near(k.ci95_hi, mean + ci95), "{k:?}");
            assert!(close(k.ci95_hi - k.mean, k.ci95) && close(k.mean - k.ci95_lo, k.ci95), "symmetric: {k:?}");
            assert!(close(k.sem(), std / (count as f64).sqrt()), "{k:?}");
        }
    }

    // Median std 0.2 (of 0.2, 0.141, 0.283): sigma = 0.2/sqrt(3), 0.2/sqrt(2) (floored),
    // 0.2 (one configuration), 0.283/sqrt(2) = 0.2; weights 1/sigma^2 = 75, 50, 25, 25.
    // Weighted means: omega 2, kappa 3.1; S_xx = 75 + 0 + 25 + 100 = 200,
    // S_xy = 75 (-1)(-0.9) + 0 + 25 (1)(1.0) + 25 (2)(1.9) = 187.5:
    // slope 187.5 / 200 = 0.9375, intercept 3.1 - 2 0.9375 = 1.225.
    // Residuals 0.0375, -0.1, 0.0625, 0.025: chi2 = 0.71875, dof 2, scale chi2/dof = 0.359375;
    // var(slope) = scale / S_xx, var(intercept) = scale (1/175 + 2^2/200), cov = -scale 2/200
    // (numpy.polyfit(x, y, 1, w=1/sigma, cov=True) agrees).
    let scale: f64 = 0.71875 / 2.0;
    let t = &s.plain_trend("exact").unwrap().kappa;
    assert!(t.weighted && t.is_fitted() && t.points == 4 && t.dof == 2, "{t:?}");
    assert!(close(t.slope, 0.9375) && close(t.intercept, 1.225), "{t:?}");
    assert!(close(t.chi2, 0.71875), "{t:?}");
    assert!(close(t.slope_err, (scale / 200.0).sqrt()), "{t:?}");
    assert!(close(t.intercept_err, (scale * (1.0 / 175.0 + 4.0 / 200.0)).sqrt()), "{t:?}");
    assert!(close(t.covariance, -scale * 2.0 / 200.0), "{t:?}");
    assert!(
        close(t.slope_err, 0.042_389_562_394_533_09) && close(t.intercept_err, 0.096_130_491_669_248_71),
        "numpy: {t:?}"
    );

    // closed-model kappa = 1 + omega in every configuration (exact in binary): no spread
    // anywhere, so no weights, and the line through the points.
    let c = &s.plain_trend("closed").unwrap().kappa;
    assert_eq!(s.points[0].models["closed"].kappa.std, 0.0);
    assert!(!c.weighted && c.is_fitted() && c.points == 4, "{c:?}");
    assert!(close(c.slope, 1.0) && close(c.intercept, 1.0) && c.slope_err.abs() < 1e-12, "{c:?}");
}

/// Points whose fits all stopped at one bound agree to round-off; their spreads must not set
/// the weights' floor (they would get all the weight, and the line through the bound would
/// come with an error of zero). Two points have spread 0.2, two spread 1e-7: the floor is the
/// median of the non-degenerate spreads, 0.2, every point gets sigma = 0.2 / sqrt(3), and the
/// trend is the unweighted line through the means 1.2, 0.7, 1e-7, 1e-7 at omega = 1, 2, 3, 4:
/// slope (-1.5 (1.2) - 0.5 (0.7) + 0.5 (1e-7) + 1.5 (1e-7)) / 5 = -0.43 + 4e-8. (With the
/// floor at the median of all four spreads, 0.1, the pinned points would weigh four times as
/// much.)
#[test]
fn spreads_at_a_bound_do_not_set_the_trend_weights() {
    let values: [(f64, &[f64]); 4] = [
        (1.0, &[1.0, 1.2, 1.4]),
        (2.0, &[0.5, 0.7, 0.9]),
        (3.0, &[0.0, 1e-7, 2e-7]),
        (4.0, &[0.0, 1e-7, 2e-7]),
    ];
    let input = ensemble(&values);
    let refs: Vec<(&AggregateTask, Vec<&TaskResult>)> = input.iter().map(|(a, rs)| (a, rs.iter().collect())).collect();
    let s = kappa_store::summarize_points(&refs);
    let t = &s.plain_trend("exact").unwrap().kappa;
    assert!(t.weighted && t.is_fitted() && t.points == 4, "{t:?}");
    let slope = (-1.5 * 1.2 - 0.5 * 0.7 + 0.5 * 1e-7 + 1.5 * 1e-7) / 5.0;
    let intercept = (1.2 + 0.7 + 2e-7) / 4.0 - 2.5 * slope;
    assert!((t.slope - slope).abs() < 1e-12 && (t.intercept - intercept).abs() < 1e-12, "{t:?}");
    assert!(t.slope_err > 0.05, "a real error bar, not the pinned points' round-off: {t:?}");
}

fn static_record() -> kappa_protocol::StaticRecord {
    let fit = |k2: f64| kappa_protocol::StaticFitRecord {
        kappa2: k2,
        kappa2_err: 0.3,
        kappa: k2.signum() * k2.abs().sqrt(),
        chi2: 12.5,
        dof: 17,
        chi2_elastic: 14.0,
        dof_elastic: 18,
        scaled: false,
    };
    kappa_protocol::StaticRecord {
        inflate: 0.5,
        chi: vec![0.3, 0.5, 0.7, 0.9],
        u: vec![0.02, 0.01, 0.004, 0.001],
        u_err: vec![1e-4, 2e-4, 3e-4, f64::NAN],
        band_counts: vec![400, 500, 600, 700],
        fit: fit(-1.5),
        walls_fit: fit(4.0),
        activity: activity(12),
        rattlers: 31,
    }
}

/// A static task's result: its `/static` group (profile, both fits, activity) reads back as
/// written, and a dynamic result has none.
#[test]
fn static_result_round_trips_its_profile_fits_and_activity() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("result.h5");
    let mut result = failed("static-task", 0.0);
    result.outcome = Outcome::Completed;
    result.statics = Some(static_record());
    write_task_result(&path, &result, &provenance(), "{}").unwrap();
    let (back, _, _) = read_task_result(&path).unwrap();
    let (a, b) = (result.statics.as_ref().unwrap(), back.statics.as_ref().unwrap());
    assert_eq!(a.chi, b.chi);
    assert_eq!(a.u, b.u);
    assert!(b.u_err[3].is_nan() && a.u_err[..3] == b.u_err[..3]);
    assert_eq!(
        (&a.band_counts, &a.fit, &a.walls_fit, &a.activity, a.rattlers),
        (&b.band_counts, &b.fit, &b.walls_fit, &b.activity, b.rattlers)
    );
    assert_eq!(a.inflate, b.inflate);
    let dynamic = dir.path().join("dynamic.h5");
    write_task_result(&dynamic, &failed("dynamic-task", 2.0), &provenance(), "{}").unwrap();
    assert!(read_task_result(&dynamic).unwrap().0.statics.is_none());
}

/// A result written before plastic activity was recorded (the committed paper campaign) reads
/// with no activity in its training and stationarity rows, and no static group.
#[test]
fn results_from_before_plastic_activity_read_without_it() {
    let tasks = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../results/paper/tasks");
    let dir = std::fs::read_dir(&tasks)
        .unwrap()
        .flatten()
        .find(|e| e.path().join("result.h5").exists())
        .unwrap();
    let (r, _, _) = read_task_result(dir.path().join("result.h5")).unwrap();
    assert!(!r.training.is_empty(), "the paper's tasks were trained");
    assert!(r.training.iter().all(|t| t.activity.is_none()));
    assert!(r.stationarity.iter().all(|s| s.activity.is_none()));
    assert!(r.statics.is_none());
}

/// Every object of a kappa file, read with kappa's own reader: `(path, is a dataset, its
/// attribute names)`, groups before their members.
fn walk(path: &Path) -> Vec<(String, bool, Vec<String>)> {
    fn visit(g: &kappa_store::h5::H5Group, out: &mut Vec<(String, bool, Vec<String>)>) {
        out.push((g.path().to_owned(), false, g.attr_names().unwrap()));
        let datasets = g.dataset_names().unwrap();
        for name in g.member_names().unwrap() {
            let child = if g.path() == "/" {
                format!("/{name}")
            } else {
                format!("{}/{name}", g.path())
            };
            if datasets.contains(&name) {
                out.push((child, true, g.dataset_attr_names(&name).unwrap()));
            } else {
                visit(&g.group(&name).unwrap(), out);
            }
        }
    }
    let r = kappa_store::h5::H5Reader::open(path, u64::from(STORE_FORMAT_VERSION)).unwrap();
    let mut out = Vec::new();
    visit(&r.root().unwrap(), &mut out);
    out
}

/// A result with every flag and profile, a packing with affine and annulus moduli, and a
/// summary, written into `dir`: every kind of object the store writes.
fn full_store(dir: &Path) -> [std::path::PathBuf; 3] {
    let result = paths::result_path(dir, "t1");
    // Every optional part present: the activity of every row, and a static group.
    let mut r = completed("t1", 1.9, 2.5, f64::NAN);
    r.stationarity.iter_mut().for_each(|s| s.activity = Some(activity(2)));
    r.statics = Some(static_record());
    let stored = StoredResult {
        result: r,
        provenance: provenance(),
        seed: 3,
        params_json: PARAMS.into(),
        cost: Some(task_cost()),
    };
    kappa_store::write_stored_result(&result, &stored).unwrap();
    let packing_path = paths::packing_path(dir, "p0");
    kappa_store::write_packing(&packing_path, &packing(), &provenance(), "{}").unwrap();
    let summary = paths::summary_path(dir);
    kappa_store::write_summary(&summary, &sweep_results(), &provenance()).unwrap();
    [result, packing_path, summary]
}

/// The group of `object` in the file at `path` and the object's last name.
fn parent_of(path: &Path, object: &str) -> (kappa_store::h5::H5Reader, String, String) {
    let r = kappa_store::h5::H5Reader::open(path, u64::from(STORE_FORMAT_VERSION)).unwrap();
    let (parent, name) = object.rsplit_once('/').unwrap();
    (r, if parent.is_empty() { "/".into() } else { parent.to_owned() }, name.to_owned())
}

fn open_group(r: &kappa_store::h5::H5Reader, path: &str) -> kappa_store::h5::H5Group {
    path.split('/').filter(|p| !p.is_empty()).fold(r.root().unwrap(), |g, p| g.group(p).unwrap())
}

#[test]
fn every_dataset_has_units_and_a_long_name_and_every_numeric_attribute_its_units() {
    let dir = tempfile::tempdir().unwrap();
    let known: Vec<&str> = kappa_store::units::ALL.iter().map(|q| q.units).collect();
    let (mut datasets, mut numbers) = (0, 0);
    for file in full_store(dir.path()) {
        let reader = kappa_store::h5::H5Reader::open(&file, u64::from(STORE_FORMAT_VERSION)).unwrap();
        for (object, is_dataset, attrs) in walk(&file) {
            if is_dataset {
                let (_r, parent, name) = parent_of(&file, &object);
                let g = open_group(&reader, &parent);
                let units = g
                    .dataset_attr_str(&name, "units")
                    .unwrap_or_else(|e| panic!("{object} in {}: {e}", file.display()));
                assert!(known.contains(&units.as_str()), "{object}: unit `{units}` is not the table's");
                assert!(!g.dataset_attr_str(&name, "long_name").unwrap().is_empty(), "{object}");
                datasets += 1;
                continue;
            }
            let g = open_group(&reader, &object);
            for a in &attrs {
                if a == "kappa_format" || !g.attr_is_number(a).unwrap() {
                    continue;
                }
                let units = g
                    .get_str(&format!("{a}_units"))
                    .unwrap_or_else(|e| panic!("{object}@{a} in {}: {e}", file.display()));
                assert!(known.contains(&units.as_str()), "{object}@{a}: unit `{units}` is not the table's");
                numbers += 1;
            }
        }
    }
    // The walk saw the objects: profiles, tables, state columns; root, fit, moduli figures.
    assert!(datasets > 60 && numbers > 150, "{datasets} datasets, {numbers} numeric attributes");
}

#[test]
fn profiles_tables_and_disks_carry_their_row_coordinate_as_a_dimension_scale() {
    let dir = tempfile::tempdir().unwrap();
    let [result, packing_path, summary] = full_store(dir.path());
    let expect = [
        (
            &result,
            "/profiles",
            "chi",
            vec![
                "/profiles/chi_lo",
                "/profiles/count",
                "/profiles/radial/f",
                "/profiles/azimuthal_2w/rms_residual",
            ],
        ),
        (&result, "/diagnostics/training", "block", vec!["/diagnostics/training/fire_converged"]),
        (&result, "/diagnostics/periods", "period", vec!["/diagnostics/periods/mean_inner_force"]),
        (&result, "/diagnostics/stationarity", "snapshot", vec!["/diagnostics/stationarity/drive_phase"]),
        (&packing_path, "/state", "id", vec!["/state/x", "/state/mass"]),
        (&summary, "/table/exact", "omega", vec!["/table/exact/kappa_mean", "/table/exact/gamma0_count"]),
    ];
    for (file, group, scale, users) in expect {
        let objects = walk(file);
        let attrs = |path: &str| objects.iter().find(|(p, _, _)| p == path).unwrap_or_else(|| panic!("no {path}")).2.clone();
        let scale_attrs = attrs(&format!("{group}/{scale}"));
        assert!(
            scale_attrs.contains(&"CLASS".into()) && scale_attrs.contains(&"REFERENCE_LIST".into()),
            "{group}/{scale}: {scale_attrs:?}"
        );
        for user in users {
            assert!(attrs(user).contains(&"DIMENSION_LIST".into()), "{user} has no dimension scale");
        }
    }
    // The checksum covers the attachments and still verifies.
    for file in [&result, &packing_path, &summary] {
        let r = kappa_store::h5::H5Reader::open(file, u64::from(STORE_FORMAT_VERSION)).unwrap();
        assert_eq!(r.verify().unwrap(), kappa_store::h5::Integrity::Verified);
    }
}

#[test]
fn lists_are_string_arrays_and_notes_one_type_everywhere() {
    let dir = tempfile::tempdir().unwrap();
    let [result, _, summary] = full_store(dir.path());
    let r = kappa_store::h5::H5Reader::open(&summary, u64::from(STORE_FORMAT_VERSION)).unwrap();
    let root = r.root().unwrap();
    for a in ["aggregate_ids", "models", "axes"] {
        assert!(!root.attr_is_scalar(a).unwrap(), "/@{a} is a scalar");
    }
    let a0 = open_group(&r, "/aggregates/a0");
    for a in ["members", "completed", "failed"] {
        assert!(!a0.attr_is_scalar(a).unwrap(), "/aggregates/a0@{a} is a scalar");
    }
    assert_eq!(a0.get_strs("failed").unwrap(), Vec::<String>::new());
    let r = kappa_store::h5::H5Reader::open(&result, u64::from(STORE_FORMAT_VERSION)).unwrap();
    let fit = open_group(&r, "/fits/closed");
    assert_eq!(fit.get_strs("notes").unwrap(), ["eps at bound", "singular \"Jacobian\""]);
    let flags = open_group(&r, "/flags");
    let with_notes: Vec<_> = (0..flags.get_u64("count").unwrap())
        .map(|i| flags.group(&i.to_string()).unwrap())
        .filter(|g| g.has_attr("notes"))
        .collect();
    assert!(!with_notes.is_empty());
    for g in with_notes {
        assert!(!g.attr_is_scalar("notes").unwrap(), "{}@notes is a scalar", g.path());
    }
}

/// `results/paper`, committed, written before units, dimension scales and string arrays.
fn committed_paper() -> std::path::PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../results/paper")
}

#[test]
fn committed_stores_of_the_older_format_still_read() {
    let root = committed_paper();
    let summary = paths::summary_path(&root);
    // The file really is of the older layout: its lists are JSON strings.
    let r = kappa_store::h5::H5Reader::open(&summary, u64::from(STORE_FORMAT_VERSION)).unwrap();
    assert!(r.root().unwrap().attr_is_scalar("aggregate_ids").unwrap());
    drop(r);
    let (s, _) = kappa_store::read_summary(&summary).unwrap();
    assert_eq!(s.points.len(), 8);
    assert!(
        s.points
            .iter()
            .all(|p| p.member_ids.len() == 10 && p.done_ids.len() == 10 && p.failed_ids.is_empty())
    );
    assert!(!s.trends.is_empty());
    let task = &s.points[0].done_ids[0];
    let stored = kappa_store::read_stored_result(paths::result_path(&root, task)).unwrap();
    assert_eq!(&stored.result.task_id, task);
    assert!(stored.result.profiles.is_some() && !stored.result.fits.is_empty());
    let packing_id = serde_json::from_str::<serde_json::Value>(&stored.params_json).unwrap()["packing_id"]
        .as_str()
        .map(str::to_owned);
    let packing_id = packing_id.unwrap_or_else(|| {
        fs::read_dir(root.join("packings"))
            .unwrap()
            .next()
            .unwrap()
            .unwrap()
            .file_name()
            .into_string()
            .unwrap()
    });
    let (p, _, _) = kappa_store::read_packing(paths::packing_path(&root, &packing_id)).unwrap();
    assert_eq!(p.state.id.len(), 10_000);
}

/// The README's store section as `(file name, object pattern, documented names)`, one per
/// table row: names are the backticked identifiers of the row's content (`<axis>`: any).
fn readme_layout() -> Vec<(String, String, Vec<String>)> {
    let readme = fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join("../../README.md")).unwrap();
    let start = readme.find("## Result store layout").expect("README has a store section");
    let section = &readme[start..];
    let section = &section[..section[3..].find("\n## ").map_or(section.len(), |e| e + 3)];
    let ticked = |text: &str| -> Vec<String> { text.split('`').skip(1).step_by(2).map(str::to_owned).collect() };
    let mut file = String::new();
    let mut rows = Vec::new();
    for line in section.lines() {
        if let Some(name) = line.strip_prefix("**`").and_then(|l| l.split('`').next()) {
            file = name.rsplit('/').next().unwrap().to_owned();
        }
        let cells: Vec<&str> = line.split('|').collect();
        if file.is_empty() || cells.len() != 4 || !cells[1].trim().starts_with('`') {
            continue;
        }
        let names = ticked(cells[2])
            .into_iter()
            .filter(|n| n.starts_with('<') || (!n.is_empty() && n.chars().all(|c| c.is_ascii_alphanumeric() || c == '_')))
            .collect();
        rows.push((file.clone(), ticked(cells[1])[0].clone(), names));
    }
    rows
}

/// Whether the object path `path` matches the README's pattern (`<model>`: any name,
/// `{a,b}`: one of them).
fn matches_pattern(pattern: &str, path: &str) -> bool {
    let (p, o): (Vec<&str>, Vec<&str>) = (pattern.split('/').collect(), path.split('/').collect());
    p.len() == o.len()
        && p.iter().zip(&o).all(|(p, o)| match p.strip_prefix('{').and_then(|p| p.strip_suffix('}')) {
            Some(alternatives) => alternatives.split(',').any(|a| a == *o),
            None => p.starts_with('<') || p == o,
        })
        || (pattern == "/" && path == "/")
}

#[test]
fn the_readme_store_section_lists_every_group_attribute_and_dataset_of_the_files() {
    let rows = readme_layout();
    let dir = tempfile::tempdir().unwrap();
    let files = full_store(dir.path());
    for name in ["result.h5", "packing.h5", "summary.h5"] {
        let file = files.iter().find(|f| f.ends_with(name)).unwrap();
        let rows: Vec<_> = rows.iter().filter(|(f, _, _)| f == name).collect();
        assert!(rows.len() > 5, "README documents {name} in {} rows", rows.len());
        let objects = walk(file);
        let groups: Vec<&(String, bool, Vec<String>)> = objects.iter().filter(|(_, d, _)| !d).collect();
        // What each group holds: attributes (units siblings aside) and members.
        let held = |group: &str| -> Vec<String> {
            let (_, _, attrs) = groups.iter().find(|(p, _, _)| p == group).unwrap();
            let prefix = if group == "/" { "/".to_owned() } else { format!("{group}/") };
            let members = objects
                .iter()
                .filter_map(|(p, _, _)| p.strip_prefix(&prefix).filter(|rest| !rest.is_empty() && !rest.contains('/')));
            attrs
                .iter()
                .filter(|a| !a.strip_suffix("_units").is_some_and(|base| attrs.iter().any(|b| b == base)))
                .map(String::as_str)
                .chain(members)
                .map(str::to_owned)
                .collect()
        };
        for (path, _, _) in &groups {
            let documented: Vec<&(String, String, Vec<String>)> = rows.iter().copied().filter(|(_, p, _)| matches_pattern(p, path)).collect();
            assert!(!documented.is_empty(), "{name}: the README has no row for group {path}");
            let any = documented.iter().any(|(_, _, names)| names.iter().any(|n| n.starts_with('<')));
            for member in held(path) {
                let child = if path == "/" { format!("/{member}") } else { format!("{path}/{member}") };
                let in_row = documented.iter().any(|(_, _, names)| names.contains(&member));
                let own_row = groups.iter().any(|(p, _, _)| *p == child) && rows.iter().any(|(_, p, _)| matches_pattern(p, &child));
                assert!(in_row || own_row || any, "{name}: {child} is not in the README's row for {path}");
            }
        }
        for (_, pattern, names) in &rows {
            let instances: Vec<&String> = groups.iter().map(|(p, _, _)| p).filter(|p| matches_pattern(pattern, p)).collect();
            assert!(!instances.is_empty(), "{name}: the README's {pattern} is not in the file");
            let all: Vec<String> = instances.iter().flat_map(|p| held(p)).collect();
            for n in names.iter().filter(|n| !n.starts_with('<')) {
                assert!(all.contains(n), "{name}: the README lists `{n}` in {pattern}, the file has {all:?}");
            }
        }
    }
}
