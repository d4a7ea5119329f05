//! The static limit: the screened profile against the elastic solution, the Bessel equation
//! and tabulated modified Bessel functions; the fit against synthetic profiles of known kappa.

use crate::common::Rng;
use kappa_analysis::statics::StaticBoundary;
use kappa_analysis::{AnalysisError, StaticData, StaticFitOptions, fit_static, static_profile};

const CHI_WALL: f64 = 0.06;
const U_WALL: f64 = 0.01;

fn bands(n: usize) -> Vec<f64> {
    // Band centres between the wall and r_out, as the measurement bins them.
    (0..n).map(|i| CHI_WALL + (1.0 - CHI_WALL) * (i as f64 + 0.5) / n as f64).collect()
}

#[test]
fn static_profile_at_zero_kappa2_is_the_elastic_a_r_plus_b_over_r() {
    let chi = bands(20);
    let elastic: Vec<f64> = chi.iter().map(|c| U_WALL * (c - 1.0 / c) / (CHI_WALL - 1.0 / CHI_WALL)).collect();
    let exact = static_profile(0.0, CHI_WALL, U_WALL, &chi).unwrap();
    let tiny = static_profile(1e-8, CHI_WALL, U_WALL, &chi).unwrap();
    let tiny_anti = static_profile(-1e-8, CHI_WALL, U_WALL, &chi).unwrap();
    for i in 0..chi.len() {
        assert!((exact[i] - elastic[i]).abs() < 1e-15, "band {i}");
        // The screened solution tends to the elastic one continuously from both sides.
        assert!((tiny[i] - elastic[i]).abs() < 1e-9 * U_WALL, "band {i}: {} vs {}", tiny[i], elastic[i]);
        assert!((tiny_anti[i] - elastic[i]).abs() < 1e-9 * U_WALL, "band {i}");
    }
}

#[test]
fn static_profile_meets_the_walls_and_solves_the_screened_bessel_equation() {
    for kappa2 in [25.0, 2.0, -9.0] {
        let u = |c: f64| static_profile(kappa2, CHI_WALL, U_WALL, &[c]).unwrap()[0];
        assert!((u(CHI_WALL) - U_WALL).abs() < 1e-13, "kappa2 {kappa2}: inner wall");
        assert!(u(1.0).abs() < 1e-13, "kappa2 {kappa2}: outer wall");
        // chi^2 u'' + chi u' + (kappa2 chi^2 - 1) u = 0, by central differences.
        let h = 1e-4;
        for c in [0.2, 0.45, 0.8] {
            let (um, u0, up) = (u(c - h), u(c), u(c + h));
            let d1 = (up - um) / (2.0 * h);
            let d2 = (up - 2.0 * u0 + um) / (h * h);
            let residual = c * c * d2 + c * d1 + (kappa2 * c * c - 1.0) * u0;
            let scale = (c * c * d2).abs() + (c * d1).abs() + ((kappa2 * c * c).abs() + 1.0) * u0.abs();
            assert!(residual.abs() < 1e-5 * scale, "kappa2 {kappa2}, chi {c}: residual {residual:e} of {scale:e}");
        }
    }
}

#[test]
fn static_profile_for_negative_kappa2_is_the_modified_bessel_combination() {
    // kappa2 = -4, chi_w = 0.25: the solution is proportional to K1(2) I1(2 chi) - I1(2) K1(2 chi).
    // Tabulated values (Abramowitz & Stegun, table 9.8): I1(0.5), K1(0.5), I1(1), K1(1), I1(2), K1(2).
    let (i1_05, k1_05) = (0.257_894_305_390_896_3, 1.656_441_120_003_301);
    let (i1_1, k1_1) = (0.565_159_103_992_485, 0.601_907_230_197_234_6);
    let (i1_2, k1_2) = (1.590_636_854_637_329, 0.139_865_881_816_522_4);
    let w = |i1: f64, k1: f64| k1_2 * i1 - i1_2 * k1;
    let expected = w(i1_1, k1_1) / w(i1_05, k1_05);
    let u = static_profile(-4.0, 0.25, 1.0, &[0.5]).unwrap()[0];
    assert!((u - expected).abs() < 1e-12, "u(0.5) = {u}, tabulated {expected}");
    // The free-amplitude basis there is I1(x) and (2/pi) K1(x), x = 2 chi.
    let (b1, b2) = kappa_analysis::statics::static_basis(-4.0, &[0.25, 0.5, 1.0]).unwrap();
    let two_over_pi = 2.0 / std::f64::consts::PI;
    for (i, (i1, k1)) in [(i1_05, k1_05), (i1_1, k1_1), (i1_2, k1_2)].into_iter().enumerate() {
        assert!(
            (b1[i] - i1).abs() < 1e-13 && (b2[i] - two_over_pi * k1).abs() < 1e-13,
            "x = {}: {} {}",
            2.0 * [0.25, 0.5, 1.0][i],
            b1[i],
            b2[i]
        );
    }
}

fn synthetic(kappa2: f64, noise: f64, seed: u64) -> StaticData {
    let chi = bands(20);
    let clean = static_profile(kappa2, CHI_WALL, U_WALL, &chi).unwrap();
    let mut rng = Rng::new(seed);
    let err = vec![noise * U_WALL; chi.len()];
    let u = clean.iter().zip(&err).map(|(c, e)| c + e * rng.normal()).collect();
    StaticData {
        chi,
        u,
        err,
        chi_wall: CHI_WALL,
        u_wall: U_WALL,
    }
}

fn options(boundary: StaticBoundary) -> StaticFitOptions {
    StaticFitOptions {
        boundary,
        ..StaticFitOptions::default()
    }
}

#[test]
fn static_fit_recovers_known_kappa_with_unit_pulls_with_either_boundary() {
    for boundary in [StaticBoundary::Walls, StaticBoundary::Free] {
        for kappa in [3.0_f64, 7.0] {
            let mut pulls = Vec::new();
            for seed in 0..40 {
                let fit = fit_static(&synthetic(kappa * kappa, 0.01, seed), &options(boundary)).unwrap();
                pulls.push((fit.kappa2 - kappa * kappa) / fit.kappa2_err);
            }
            let mean = pulls.iter().sum::<f64>() / pulls.len() as f64;
            let sd = (pulls.iter().map(|p| (p - mean).powi(2)).sum::<f64>() / (pulls.len() - 1) as f64).sqrt();
            assert!(mean.abs() < 0.5, "{boundary:?}, kappa {kappa}: mean pull {mean}");
            assert!((0.7..1.4).contains(&sd), "{boundary:?}, kappa {kappa}: pull spread {sd}");
        }
        // Noiseless: exact.
        let fit = fit_static(&synthetic(16.0, 0.0, 0).with_err(1e-6 * U_WALL), &options(boundary)).unwrap();
        assert!((fit.kappa - 4.0).abs() < 1e-5, "{boundary:?}: kappa {}", fit.kappa);
        assert!(fit.significance > 1e3);
    }
}

#[test]
fn static_fit_of_an_elastic_profile_gives_kappa2_compatible_with_zero() {
    for boundary in [StaticBoundary::Walls, StaticBoundary::Free] {
        let mut beyond_three_sigma = 0;
        for seed in 0..40 {
            let fit = fit_static(&synthetic(0.0, 0.01, seed), &options(boundary)).unwrap();
            if fit.significance.abs() >= 3.0 {
                beyond_three_sigma += 1;
            }
        }
        assert!(
            beyond_three_sigma <= 1,
            "{boundary:?}: {beyond_three_sigma} of 40 elastic profiles read as screened at 3 sigma"
        );
    }
}

#[test]
fn free_amplitudes_keep_a_wrong_wall_value_from_reading_as_screening() {
    // An elastic profile (A r + B / r) whose value at the wall is 15% short of the wall's
    // displacement, as a band average next to a wall is: tied to the walls it gives
    // a biased kappa^2 and a rejected fit; with free amplitudes it is elastic, and the fit
    // returns A and B.
    let chi = bands(20);
    let short = static_profile(0.0, CHI_WALL, 0.85 * U_WALL, &chi).unwrap();
    let data = StaticData {
        chi: chi.clone(),
        u: short,
        err: vec![1e-3 * U_WALL; 20],
        chi_wall: CHI_WALL,
        u_wall: U_WALL,
    };
    let walls = fit_static(&data, &options(StaticBoundary::Walls)).unwrap();
    assert!(
        walls.kappa2.abs() > 1.0 && walls.chi2 > 100.0 * walls.dof as f64,
        "tied to the walls: {walls:?}"
    );
    let free = fit_static(&data, &options(StaticBoundary::Free)).unwrap();
    assert!(free.significance.abs() < 1e-3 && free.kappa2.abs() < 1e-6, "free: {free:?}");
    assert!(free.chi2_elastic < 1e-12, "free elastic chi2 {}", free.chi2_elastic);
    // At kappa2 = 0 the amplitudes are A and B of u = A chi + B / chi: B = -A (u(1) = 0).
    let a = 0.85 * U_WALL / (CHI_WALL - 1.0 / CHI_WALL);
    let (c1, c2) = free.amplitudes.unwrap();
    let (b1, b2) = kappa_analysis::statics::static_basis(free.kappa2, &chi).unwrap();
    for i in 0..chi.len() {
        let c = chi[i];
        assert!((c1 * b1[i] + c2 * b2[i] - a * (c - 1.0 / c)).abs() < 1e-6 * U_WALL, "chi {c}");
    }
}

#[test]
fn static_fit_rejects_bad_input_with_the_field_named() {
    let good = synthetic(4.0, 0.01, 1);
    let mut short = good.clone();
    short.err.pop();
    assert!(matches!(
        fit_static(&short, &StaticFitOptions::default()),
        Err(AnalysisError::LengthMismatch { what: "err", .. })
    ));
    let mut zero = good.clone();
    zero.err[3] = 0.0;
    assert!(matches!(
        fit_static(&zero, &StaticFitOptions::default()),
        Err(AnalysisError::NonPositiveError { index: 3, .. })
    ));
    let mut inside = good.clone();
    inside.chi_wall = inside.chi[0];
    assert!(matches!(
        fit_static(&inside, &StaticFitOptions::default()),
        Err(AnalysisError::InvalidBands { .. })
    ));
    let mut nan = good;
    nan.u[2] = f64::NAN;
    assert!(matches!(
        fit_static(&nan, &StaticFitOptions::default()),
        Err(AnalysisError::NonFinite { what: "u", index: 2 })
    ));
}

trait WithErr {
    fn with_err(self, e: f64) -> Self;
}

impl WithErr for StaticData {
    fn with_err(mut self, e: f64) -> Self {
        self.err.iter_mut().for_each(|x| *x = e);
        self
    }
}

#[test]
fn static_bands_average_the_radial_part_and_ignore_the_azimuthal() {
    // Disks uniform in an annulus r in (4, 60), displaced by u = c r rhat + w r thetahat: the band
    // mean of u_r / r_out is c times the band's mean chi, whatever the rotation w.
    let (r_out, c, w) = (60.0, 1e-3, 5e-3);
    let mut rng = Rng::new(7);
    let (mut rx, mut ry, mut x, mut y) = (vec![], vec![], vec![], vec![]);
    for _ in 0..5000 {
        let r = (16.0 + rng.uniform() * (r_out * r_out - 16.0)).sqrt();
        let t = rng.uniform() * std::f64::consts::TAU;
        let (px, py) = (r * t.cos(), r * t.sin());
        rx.push(px);
        ry.push(py);
        x.push(px + c * px - w * py);
        y.push(py + c * py + w * px);
    }
    let skip: Vec<bool> = (0..5000).map(|i| i % 100 != 0).collect();
    let (data, counts) = kappa_analysis::static_bands(&rx, &ry, &x, &y, Some(&skip), r_out, (4.0, 0.5), 12).unwrap();
    assert_eq!(counts.iter().sum::<usize>(), 4950);
    assert!((data.chi_wall - 4.0 / 60.0).abs() < 1e-15 && (data.u_wall - 0.5 / 60.0).abs() < 1e-15);
    for b in 0..12 {
        assert!((data.u[b] - c * data.chi[b]).abs() < 1e-12, "band {b}: {} vs {}", data.u[b], c * data.chi[b]);
        assert!(data.chi[b] > data.chi_wall + (1.0 - data.chi_wall) * b as f64 / 12.0);
    }
    // Too many bands for the disks: a band is empty, and the error says which.
    assert!(matches!(
        kappa_analysis::static_bands(&rx[..3], &ry[..3], &x[..3], &y[..3], None, r_out, (4.0, 0.5), 12),
        Err(AnalysisError::EmptyBand { .. })
    ));
}
