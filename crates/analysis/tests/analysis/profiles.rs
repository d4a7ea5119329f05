//! The profile path on a synthetic imposed displacement field: known `f`, `g` per band at
//! `omega` and `2 omega`, radial and azimuthal, with noise; and the bad-input errors.

use kappa_analysis::{AnalysisError, BandSpec, Component, Harmonic, IdMap, LockInParams, ProfileBuilder};

use crate::common::Rng;

const R_OUT: f64 = 40.0;
const T_C: f64 = 2.5;
const OMEGA: f64 = 3.0;

// The imposed field, in units of r_out: affine in chi, so a band's average is the value at the
// band's mean chi.
fn a1(chi: f64) -> f64 {
    -0.01 + 0.008 * chi
}
fn b1(chi: f64) -> f64 {
    0.003 - 0.002 * chi
}
fn a2(chi: f64) -> f64 {
    0.0005 * chi
}
const OFFSET: f64 = 0.001;
const AZ_COS: f64 = 0.0007;

struct Disks {
    x: Vec<f64>,
    y: Vec<f64>,
}

fn annulus(rng: &mut Rng, n: usize, chi_lo: f64) -> Disks {
    let (mut x, mut y) = (Vec::new(), Vec::new());
    for _ in 0..n {
        // Uniform in area.
        let r = R_OUT * (chi_lo * chi_lo + (1.0 - chi_lo * chi_lo) * rng.uniform()).sqrt();
        let th = rng.range(0.0, 2.0 * std::f64::consts::PI);
        x.push(r * th.cos());
        y.push(r * th.sin());
    }
    Disks { x, y }
}

fn params(bands: BandSpec) -> LockInParams {
    LockInParams {
        omega: OMEGA,
        t_c: T_C,
        t_origin: 1.0,
        r_out: R_OUT,
        bands,
    }
}

/// Positions at time `t` under the imposed field, with per-disk noise `sigma` [r_out].
fn displaced(d: &Disks, t: f64, rng: &mut Rng, sigma: f64) -> (Vec<f64>, Vec<f64>) {
    let tau = (t - 1.0) / T_C;
    let (s1, c1, s2) = ((OMEGA * tau).sin(), (OMEGA * tau).cos(), (2.0 * OMEGA * tau).sin());
    let mut x = Vec::with_capacity(d.x.len());
    let mut y = Vec::with_capacity(d.x.len());
    for (&x0, &y0) in d.x.iter().zip(&d.y) {
        let r = x0.hypot(y0);
        let chi = r / R_OUT;
        let ur = R_OUT * (OFFSET + a1(chi) * s1 + b1(chi) * c1 + a2(chi) * s2 + sigma * rng.normal());
        let ut = R_OUT * (AZ_COS * c1 + sigma * rng.normal());
        let (cx, sy) = (x0 / r, y0 / r);
        x.push(x0 + ur * cx - ut * sy);
        y.push(y0 + ur * sy + ut * cx);
    }
    (x, y)
}

#[test]
fn lock_in_recovers_an_imposed_field() {
    let mut rng = Rng::new(31);
    let disks = annulus(&mut rng, 4000, 0.1);
    let sigma = 0.002;
    let mut b = ProfileBuilder::new(&disks.x, &disks.y, params(BandSpec::Uniform { count: 12, chi_inner: 0.1 })).unwrap();
    let per_period = 24;
    let periods = 3;
    let period = 2.0 * std::f64::consts::PI * T_C / OMEGA;
    let dt = period / per_period as f64;
    // Start at an arbitrary phase of the drive: the phase origin is t_origin, not the first
    // sample.
    let t0 = 1.0 + 5.37 * period;
    // The rows come shuffled, as in a LAMMPS dump, and are put back in order by id.
    let ids: Vec<u64> = (0..disks.x.len() as u64).map(|i| 1000 + 7 * i).collect();
    let map = IdMap::new(&ids).unwrap();
    let mut order: Vec<usize> = (0..ids.len()).collect();
    for i in (1..order.len()).rev() {
        order.swap(i, (rng.next_u64() % (i as u64 + 1)) as usize);
    }
    let (mut ox, mut oy) = (Vec::new(), Vec::new());
    for k in 0..per_period * periods {
        let t = t0 + dt * k as f64;
        let (x, y) = displaced(&disks, t, &mut rng, sigma);
        let sid: Vec<u64> = order.iter().map(|&i| ids[i]).collect();
        let sx: Vec<f64> = order.iter().map(|&i| x[i]).collect();
        let sy: Vec<f64> = order.iter().map(|&i| y[i]).collect();
        map.reorder(&sid, &sx, &sy, &mut ox, &mut oy).unwrap();
        b.add_sample(t, &ox, &oy).unwrap();
    }
    let m = b.finish().unwrap();
    assert_eq!(m.samples, 72);
    assert!((m.periods - 3.0).abs() < 1e-9);
    assert_eq!(m.bands.len(), 12);
    assert_eq!(m.outside, 0);
    let mut worst = 0.0_f64;
    let mut err_ratio = Vec::new();
    for (k, band) in m.bands.iter().enumerate() {
        let c = band.mean_chi;
        let checks = [
            ("radial f", m.get(Component::Radial, Harmonic::Fundamental)[k].f, m.radial[k].f_err, a1(c)),
            ("radial g", m.radial[k].g, m.radial[k].g_err, b1(c)),
            ("radial c", m.radial[k].c, m.radial[k].c_err, OFFSET),
            ("radial 2w f", m.radial_2w[k].f, m.radial_2w[k].f_err, a2(c)),
            ("radial 2w g", m.radial_2w[k].g, m.radial_2w[k].g_err, 0.0),
            ("azimuthal f", m.azimuthal[k].f, m.azimuthal[k].f_err, 0.0),
            ("azimuthal g", m.azimuthal[k].g, m.azimuthal[k].g_err, AZ_COS),
            ("azimuthal 2w g", m.azimuthal_2w[k].g, m.azimuthal_2w[k].g_err, 0.0),
        ];
        // Expected standard error of a sin/cos amplitude: the band mean's noise
        // sigma / sqrt(count), times sqrt(2 / samples).
        let expected = sigma / (band.count as f64).sqrt() * (2.0 / m.samples as f64).sqrt();
        for (name, got, err, want) in checks {
            let pull = (got - want) / err;
            worst = worst.max(pull.abs());
            assert!(pull.abs() < 5.0, "band {k} {name}: {got} vs {want} (err {err})");
        }
        err_ratio.push(m.radial[k].f_err / expected);
    }
    let mean_ratio = err_ratio.iter().sum::<f64>() / err_ratio.len() as f64;
    println!("lock-in on an imposed field: 12 bands x 8 amplitudes, worst |pull| {worst:.2}, reported/expected error {mean_ratio:.3}");
    assert!((0.8..1.25).contains(&mean_ratio), "{mean_ratio}");
    // The measured profile feeds the fit directly.
    let data = m.radial_profile();
    assert_eq!(data.chi.len(), 12);
    assert!((data.chi[0] - (0.1 + 0.075 / 2.0)).abs() < 1e-12);
}

#[test]
fn explicit_edges_and_noise_free_field_are_exact() {
    let mut rng = Rng::new(2);
    let disks = annulus(&mut rng, 500, 0.2);
    let edges = vec![0.2, 0.35, 0.6, 1.0];
    let mut b = ProfileBuilder::new(&disks.x, &disks.y, params(BandSpec::Edges(edges))).unwrap();
    let period = 2.0 * std::f64::consts::PI * T_C / OMEGA;
    for k in 0..10 {
        let t = 1.0 + period * k as f64 / 10.0;
        let (x, y) = displaced(&disks, t, &mut rng, 0.0);
        b.add_sample(t, &x, &y).unwrap();
    }
    let m = b.finish().unwrap();
    for (k, band) in m.bands.iter().enumerate() {
        assert!((m.radial[k].f - a1(band.mean_chi)).abs() < 1e-12);
        assert!((m.radial[k].g - b1(band.mean_chi)).abs() < 1e-12);
        assert!((m.azimuthal[k].g - AZ_COS).abs() < 1e-12);
        assert!(m.radial[k].f_err < 1e-10);
    }
}

fn builder(rng: &mut Rng) -> (Disks, ProfileBuilder) {
    let disks = annulus(rng, 300, 0.1);
    let b = ProfileBuilder::new(&disks.x, &disks.y, params(BandSpec::Uniform { count: 4, chi_inner: 0.1 })).unwrap();
    (disks, b)
}

#[test]
fn bad_samples_are_errors() {
    let mut rng = Rng::new(9);
    let period = 2.0 * std::f64::consts::PI * T_C / OMEGA;
    let dt = period / 20.0;

    // Fewer than one period.
    let (d, mut b) = builder(&mut rng);
    for k in 0..10 {
        b.add_sample(dt * k as f64, &d.x, &d.y).unwrap();
    }
    assert!(matches!(b.finish(), Err(AnalysisError::TooFewPeriods { .. })));

    // A non-integer number of periods.
    let (d, mut b) = builder(&mut rng);
    for k in 0..30 {
        b.add_sample(dt * k as f64, &d.x, &d.y).unwrap();
    }
    assert!(matches!(b.finish(), Err(AnalysisError::NotIntegerPeriods { .. })));

    // Uneven sampling.
    let (d, mut b) = builder(&mut rng);
    for k in 0..20 {
        let t = dt * k as f64 + if k == 7 { 0.3 * dt } else { 0.0 };
        b.add_sample(t, &d.x, &d.y).unwrap();
    }
    assert!(matches!(b.finish(), Err(AnalysisError::NonUniformSampling { .. })));

    // Too few samples per period to resolve 2 omega.
    let (d, mut b) = builder(&mut rng);
    for k in 0..8 {
        b.add_sample(period / 4.0 * k as f64, &d.x, &d.y).unwrap();
    }
    assert!(matches!(b.finish(), Err(AnalysisError::TooFewSamplesPerPeriod { .. })));

    // NaN, length mismatch, time going backwards.
    let (d, mut b) = builder(&mut rng);
    let mut x = d.x.clone();
    x[5] = f64::NAN;
    assert!(matches!(b.add_sample(0.0, &x, &d.y), Err(AnalysisError::NonFinite { .. })));
    assert!(matches!(b.add_sample(0.0, &d.x[1..], &d.y), Err(AnalysisError::LengthMismatch { .. })));
    b.add_sample(1.0, &d.x, &d.y).unwrap();
    assert!(matches!(b.add_sample(1.0, &d.x, &d.y), Err(AnalysisError::NonIncreasingTime { .. })));
    assert!(matches!(b.add_sample(f64::NAN, &d.x, &d.y), Err(AnalysisError::NonFinite { .. })));
}

#[test]
fn bad_references_are_errors() {
    let mut rng = Rng::new(4);
    let d = annulus(&mut rng, 200, 0.5);
    // Nothing between chi 0.1 and 0.5: the inner bands are empty.
    let r = ProfileBuilder::new(&d.x, &d.y, params(BandSpec::Uniform { count: 9, chi_inner: 0.1 }));
    assert!(matches!(r, Err(AnalysisError::EmptyBand { band: 0, .. })), "{r:?}");
    let r = ProfileBuilder::new(&d.x, &d.y[1..], params(BandSpec::Uniform { count: 2, chi_inner: 0.5 }));
    assert!(matches!(r, Err(AnalysisError::LengthMismatch { .. })));
    let mut x = d.x.clone();
    x[0] = f64::INFINITY;
    assert!(ProfileBuilder::new(&x, &d.y, params(BandSpec::Uniform { count: 2, chi_inner: 0.5 })).is_err());
    let bad = LockInParams {
        omega: 0.0,
        ..params(BandSpec::Uniform { count: 2, chi_inner: 0.5 })
    };
    assert!(ProfileBuilder::new(&d.x, &d.y, bad).is_err());
    let bad = LockInParams {
        r_out: -1.0,
        ..params(BandSpec::Uniform { count: 2, chi_inner: 0.5 })
    };
    assert!(ProfileBuilder::new(&d.x, &d.y, bad).is_err());
}

#[test]
fn theory_field_through_lock_in_and_fit_recovers_kappa_gamma0() {
    // End to end, signs included: disks displaced by u_r = Re[z(chi) exp(-i omega tau)] with z
    // the exact model's profile (drive r_in = r_in(0) - delta sin(omega tau), so f(chi_in) < 0);
    // the measured profile, fitted with the exact model, returns the parameters. Band averaging
    // of a curved profile shifts the band values by O(dchi^2 f''), hence the percent tolerance.
    use kappa_analysis::{FitOptions, ModelKind, ModelParams, fit_profile, theory_profile};
    let mut rng = Rng::new(17);
    let chi_wall = 0.1;
    let disks = annulus(&mut rng, 20000, chi_wall);
    let bands = 20;
    let w = (1.0 - chi_wall) / bands as f64;
    let truth = ModelParams {
        omega: OMEGA,
        kappa: 3.0,
        gamma0: 0.9,
        eps: 0.5,
        chi_in: chi_wall + 0.5 * w,
        delta1: 0.01,
        delta2: 0.002,
    };
    let chi_disk: Vec<f64> = disks.x.iter().zip(&disks.y).map(|(x, y)| x.hypot(*y) / R_OUT).collect();
    let prof = theory_profile(ModelKind::Exact, &truth, &chi_disk).unwrap();
    let mut b = ProfileBuilder::new(
        &disks.x,
        &disks.y,
        params(BandSpec::Uniform {
            count: bands,
            chi_inner: chi_wall,
        }),
    )
    .unwrap();
    let period = 2.0 * std::f64::consts::PI * T_C / OMEGA;
    for k in 0..40 {
        let t = 1.0 + period * k as f64 / 20.0;
        let tau = (t - 1.0) / T_C;
        let (s, c) = (OMEGA * tau).sin_cos();
        let mut x = Vec::with_capacity(disks.x.len());
        let mut y = Vec::with_capacity(disks.x.len());
        for i in 0..disks.x.len() {
            let ur = R_OUT * (prof.f[i] * s + prof.g[i] * c);
            let r = R_OUT * chi_disk[i];
            x.push(disks.x[i] + ur * disks.x[i] / r);
            y.push(disks.y[i] + ur * disks.y[i] / r);
        }
        b.add_sample(t, &x, &y).unwrap();
    }
    let m = b.finish().unwrap();
    let data = m.radial_profile();
    assert!(data.f[0] < 0.0, "f(chi_in) = -delta1 < 0");
    // No noise: the lock-in errors are round-off, so fit with unit weights.
    let data = kappa_analysis::ProfileData {
        f_err: None,
        g_err: None,
        ..data
    };
    let r = fit_profile(&data, &FitOptions::new(OMEGA)).unwrap();
    println!(
        "theory field -> lock-in -> exact fit: kappa {:.4} (truth 3), gamma0 {:.4} (truth 0.9)",
        r.kappa, r.gamma0
    );
    assert!((r.kappa / truth.kappa - 1.0).abs() < 0.03, "{r:?}");
    assert!((r.gamma0 / truth.gamma0 - 1.0).abs() < 0.05, "{r:?}");
}

#[test]
fn per_period_errors_hold_for_correlated_noise() {
    // Band-level noise that is correlated in time (AR(1), rho = 0.8 per sample, 20 samples per
    // period), as band averages of an MD run are: the residual-based errors are too small by
    // about sqrt(S(omega) / sigma^2) = 1.75, the per-period scatter is not.
    let mut rng = Rng::new(123);
    let disks = annulus(&mut rng, 400, 0.1);
    let bands = 4;
    let band_of: Vec<usize> = disks
        .x
        .iter()
        .zip(&disks.y)
        .map(|(x, y)| (((x.hypot(*y) / R_OUT) - 0.1) / 0.225).floor().min(3.0) as usize)
        .collect();
    let period = 2.0 * std::f64::consts::PI * T_C / OMEGA;
    let (per_period, periods) = (20, 10);
    let rho: f64 = 0.8;
    let (mut pull_res, mut pull_per, mut white_ratio) = (Vec::new(), Vec::new(), Vec::new());
    for run in 0..60 {
        let mut b = ProfileBuilder::new(&disks.x, &disks.y, params(BandSpec::Uniform { count: bands, chi_inner: 0.1 })).unwrap();
        let mut ar = vec![0.0; bands];
        let correlated = run % 2 == 0;
        for k in 0..per_period * periods {
            let t = 1.0 + period * k as f64 / per_period as f64;
            for a in ar.iter_mut() {
                *a = rho * *a + (1.0 - rho * rho).sqrt() * 1e-3 * rng.normal();
            }
            let (mut x, mut y) = displaced(&disks, t, &mut rng, if correlated { 0.0 } else { 2e-3 });
            if correlated {
                for i in 0..x.len() {
                    let r = disks.x[i].hypot(disks.y[i]);
                    x[i] += R_OUT * ar[band_of[i]] * disks.x[i] / r;
                    y[i] += R_OUT * ar[band_of[i]] * disks.y[i] / r;
                }
            }
            b.add_sample(t, &x, &y).unwrap();
        }
        let m = b.finish().unwrap();
        for (k, band) in m.bands.iter().enumerate() {
            let fit = &m.radial[k];
            let per = fit.f_err_periods.unwrap();
            if correlated {
                pull_res.push((fit.f - a1(band.mean_chi)) / fit.f_err);
                pull_per.push((fit.f - a1(band.mean_chi)) / per);
            } else {
                white_ratio.push(per / fit.f_err);
            }
        }
        assert!(m.radial_profile_period_errors().is_some());
    }
    let std = |v: &[f64]| (v.iter().map(|x| x * x).sum::<f64>() / v.len() as f64).sqrt();
    let mean = |v: &[f64]| v.iter().sum::<f64>() / v.len() as f64;
    let (sr, sp, wr) = (std(&pull_res), std(&pull_per), mean(&white_ratio));
    println!("correlated noise: pull rms with residual errors {sr:.2}, with per-period errors {sp:.2}; white noise: per-period / residual error {wr:.2}");
    assert!(sr > 1.4, "residual errors should be too small here: {sr}");
    assert!((0.8..1.35).contains(&sp), "per-period errors should be honest: {sp}");
    assert!((0.8..1.2).contains(&wr), "white noise: both estimates agree: {wr}");
}
