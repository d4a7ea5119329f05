//! Fit recovery on synthetic noisy profiles with known parameters, and bad-input handling.

use std::time::Instant;

use kappa_analysis::fit::{CovarianceScaling, DeltaMode, EpsMode, FitOptions, ProfileData, fit_profile};
use kappa_analysis::{ModelKind, ModelParams, theory_profile};

use crate::common::Rng;

/// A synthetic measurement: 20 equal bands from the inner wall to 1, the profile of `model` at
/// the band centres with Gaussian noise of `noise` times the profile's largest |z| on `f` and `g`
/// of every band (the first included, so the fixed boundary values are noisy too).
struct Synthetic {
    truth: ModelParams,
    data: ProfileData,
}

fn synthetic(rng: &mut Rng, model: ModelKind, noise: f64, with_errors: bool) -> Synthetic {
    let bands = 20;
    let chi_wall = rng.range(0.08, 0.18);
    let w = (1.0 - chi_wall) / bands as f64;
    let chi: Vec<f64> = (0..bands).map(|k| chi_wall + (k as f64 + 0.5) * w).collect();
    let truth = ModelParams {
        omega: rng.range(1.5, 6.5),
        kappa: rng.range(1.0, 7.0),
        gamma0: rng.range(0.5, 1.2),
        eps: 0.5,
        chi_in: chi[0],
        delta1: 0.01 * rng.range(0.8, 1.2),
        delta2: 0.01 * rng.range(-0.3, 0.3),
    };
    let p = theory_profile(model, &truth, &chi).unwrap();
    let scale = p.f.iter().zip(&p.g).map(|(f, g)| f.hypot(*g)).fold(0.0, f64::max);
    let sigma = noise * scale;
    let f: Vec<f64> = p.f.iter().map(|v| v + sigma * rng.normal()).collect();
    let g: Vec<f64> = p.g.iter().map(|v| v + sigma * rng.normal()).collect();
    let errs = with_errors.then(|| vec![sigma; bands]);
    Synthetic {
        truth,
        data: ProfileData {
            chi,
            f,
            g,
            f_err: errs.clone(),
            g_err: errs,
        },
    }
}

#[derive(Default)]
struct Pulls {
    kappa: Vec<f64>,
    gamma0: Vec<f64>,
    kappa_rel: Vec<f64>,
    gamma0_rel: Vec<f64>,
    kappa_err_rel: Vec<f64>,
    gamma0_err_rel: Vec<f64>,
    /// Pulls with the Jacobian-only errors (boundary-value noise not propagated).
    kappa_fit_only: Vec<f64>,
    gamma0_fit_only: Vec<f64>,
}

fn mean_std(v: &[f64]) -> (f64, f64) {
    let n = v.len() as f64;
    let m = v.iter().sum::<f64>() / n;
    (m, (v.iter().map(|x| (x - m).powi(2)).sum::<f64>() / (n - 1.0)).sqrt())
}

fn median(v: &[f64]) -> f64 {
    let mut s = v.to_vec();
    s.sort_by(f64::total_cmp);
    s[s.len() / 2]
}

/// Runs `count` synthetic fits and returns the pulls `(estimate - truth) / reported error`.
fn recovery(label: &str, seed: u64, count: usize, model: ModelKind, with_errors: bool) -> Pulls {
    let mut rng = Rng::new(seed);
    let mut pulls = Pulls::default();
    let mut not_converged = 0;
    let start = Instant::now();
    for _ in 0..count {
        let s = synthetic(&mut rng, model, 0.02, with_errors);
        let mut opts = FitOptions::new(s.truth.omega);
        opts.model = model;
        let r = fit_profile(&s.data, &opts).unwrap();
        if !r.converged() {
            not_converged += 1;
        }
        let pk = (r.kappa - s.truth.kappa) / r.kappa_err;
        if pk.abs() > 4.0 || !r.converged() {
            println!(
                "  outlier: truth {:?}\n    fit kappa {} +- {} gamma0 {} +- {} chi2/dof {} {:?} {:?} starts {:?}",
                s.truth, r.kappa, r.kappa_err, r.gamma0, r.gamma0_err, r.chi2_dof, r.convergence, r.flags, r.starts
            );
        }
        pulls.kappa.push((r.kappa - s.truth.kappa) / r.kappa_err);
        pulls.gamma0.push((r.gamma0 - s.truth.gamma0) / r.gamma0_err);
        pulls.kappa_fit_only.push((r.kappa - s.truth.kappa) / r.covariance_fit_only[0].sqrt());
        pulls.gamma0_fit_only.push((r.gamma0 - s.truth.gamma0) / r.covariance_fit_only[3].sqrt());
        pulls.kappa_rel.push(r.kappa / s.truth.kappa - 1.0);
        pulls.gamma0_rel.push(r.gamma0 / s.truth.gamma0 - 1.0);
        pulls.kappa_err_rel.push(r.kappa_err / s.truth.kappa);
        pulls.gamma0_err_rel.push(r.gamma0_err / s.truth.gamma0);
    }
    let (km, ks) = mean_std(&pulls.kappa);
    let (gm, gs) = mean_std(&pulls.gamma0);
    let (kb, kss) = mean_std(&pulls.kappa_rel);
    let (gb, gss) = mean_std(&pulls.gamma0_rel);
    println!(
        "fit recovery, {label}: {count} fits in {:.1} s, {not_converged} not converged/flagged",
        start.elapsed().as_secs_f64()
    );
    println!("  param   | mean rel. bias | rel. spread (std) | median reported rel. err | mean pull | pull std");
    println!(
        "  kappa   | {kb:+14.4} | {kss:17.4} | {:24.4} | {km:+9.3} | {ks:8.3}",
        median(&pulls.kappa_err_rel)
    );
    println!(
        "  gamma0  | {gb:+14.4} | {gss:17.4} | {:24.4} | {gm:+9.3} | {gs:8.3}",
        median(&pulls.gamma0_err_rel)
    );
    println!(
        "  pull std with Jacobian-only errors (boundary noise not propagated): kappa {:.3}, gamma0 {:.3}",
        mean_std(&pulls.kappa_fit_only).1,
        mean_std(&pulls.gamma0_fit_only).1
    );
    pulls
}

fn check_pulls(p: &Pulls, n: usize) {
    // Unbiased within the reported errors: the mean pull within 4 standard errors of 0;
    // errors honest: the pull spread in [0.7, 1.4].
    let lim = 4.0 / (n as f64).sqrt();
    for (name, v) in [("kappa", &p.kappa), ("gamma0", &p.gamma0)] {
        assert!(v.iter().all(|x| x.is_finite()), "{name}: non-finite pull");
        let (m, s) = mean_std(v);
        assert!(m.abs() < lim, "{name}: mean pull {m:.3} beyond {lim:.3}");
        assert!((0.7..=1.4).contains(&s), "{name}: pull std {s:.3} outside [0.7, 1.4]");
    }
}

#[test]
fn exact_model_fit_recovery_100_profiles() {
    // The default model; 2% noise, errors given (absolute scaling), deltas from the first band.
    let p = recovery("exact model (default), 2% noise, errors given", 20_261_213, 100, ModelKind::Exact, true);
    check_pulls(&p, 100);
    // Without propagating the first band's noise the errors are too small.
    assert!(mean_std(&p.kappa_fit_only).1 > mean_std(&p.kappa).1);
}

#[test]
fn closed_model_fit_recovery() {
    let p = recovery("closed model, 2% noise, errors given", 99, 50, ModelKind::Closed, true);
    check_pulls(&p, 50);
}

#[test]
fn closed_model_fit_recovery_without_error_bars() {
    let p = recovery("closed model, 2% noise, no errors (residual scaling)", 77, 50, ModelKind::Closed, false);
    check_pulls(&p, 50);
}

#[test]
fn free_deltas_and_free_eps_recover_the_truth() {
    let mut rng = Rng::new(5);
    let mut pk = Vec::new();
    let mut pe = Vec::new();
    for _ in 0..20 {
        let s = synthetic(&mut rng, ModelKind::Exact, 0.02, true);
        let mut opts = FitOptions::new(s.truth.omega);
        opts.deltas = DeltaMode::Free;
        opts.eps = EpsMode::Free(0.3);
        let r = fit_profile(&s.data, &opts).unwrap();
        assert_eq!(r.names, vec!["kappa", "gamma0", "eps", "delta1", "delta2"]);
        assert_eq!(r.covariance.len(), 25);
        assert!(r.eps_err.is_some());
        pk.push((r.kappa - s.truth.kappa) / r.kappa_err);
        pe.push((r.params.eps - s.truth.eps) / r.eps_err.unwrap());
        assert!(((r.params.delta1 - s.truth.delta1) / r.delta1_err).abs() < 5.0);
    }
    let (km, ks) = mean_std(&pk);
    let (em, es) = mean_std(&pe);
    println!("free deltas and eps, 20 exact-model fits: kappa pull {km:+.2} +- {ks:.2}, eps pull {em:+.2} +- {es:.2}");
    assert!(km.abs() < 1.0 && (0.5..2.0).contains(&ks));
    assert!(em.abs() < 1.0 && (0.5..2.0).contains(&es));
}

#[test]
fn closed_form_fitted_to_exact_data_underestimates_gamma0() {
    // docs/physics.md §8: the closed form is not exact for chi-dependent gamma; fitted to exact-model data
    // it returns a gamma0 well below the truth while kappa stays close.
    let mut rng = Rng::new(11);
    let (mut kr, mut gr) = (Vec::new(), Vec::new());
    for _ in 0..20 {
        let s = synthetic(&mut rng, ModelKind::Exact, 0.0, true);
        let data = ProfileData {
            f_err: None,
            g_err: None,
            ..s.data
        };
        let mut opts = FitOptions::new(s.truth.omega);
        opts.model = ModelKind::Closed;
        let r = fit_profile(&data, &opts).unwrap();
        kr.push(r.kappa / s.truth.kappa);
        gr.push(r.gamma0 / s.truth.gamma0);
    }
    let (km, ks) = mean_std(&kr);
    let (gm, gs) = mean_std(&gr);
    println!("closed-form fit to exact-model data (20 profiles): kappa ratio {km:.3} +- {ks:.3}, gamma0 ratio {gm:.3} +- {gs:.3}");
    assert!(gm < 0.95, "gamma0 ratio {gm}");
}

#[test]
fn noise_free_fit_is_exact() {
    let mut rng = Rng::new(3);
    for model in [ModelKind::Closed, ModelKind::Exact] {
        let s = synthetic(&mut rng, model, 0.0, false);
        let mut opts = FitOptions::new(s.truth.omega);
        opts.model = model;
        let r = fit_profile(&s.data, &opts).unwrap();
        assert!(r.converged(), "{r:?}");
        assert!((r.kappa / s.truth.kappa - 1.0).abs() < 1e-6, "{model}: {} vs {}", r.kappa, s.truth.kappa);
        assert!((r.gamma0 / s.truth.gamma0 - 1.0).abs() < 1e-6, "{model}: {} vs {}", r.gamma0, s.truth.gamma0);
    }
}

#[test]
fn bad_fit_input_is_an_error() {
    let mut rng = Rng::new(8);
    let s = synthetic(&mut rng, ModelKind::Closed, 0.02, true);
    let opts = FitOptions::new(s.truth.omega);
    let mut d = s.data.clone();
    d.f[3] = f64::NAN;
    assert!(fit_profile(&d, &opts).is_err());
    let mut d = s.data.clone();
    d.g.pop();
    assert!(fit_profile(&d, &opts).is_err());
    let mut d = s.data.clone();
    d.chi.swap(2, 3);
    assert!(fit_profile(&d, &opts).is_err());
    let mut d = s.data.clone();
    d.f_err.as_mut().unwrap()[0] = 0.0;
    assert!(fit_profile(&d, &opts).is_err());
    let d = ProfileData { g_err: None, ..s.data.clone() };
    assert!(fit_profile(&d, &opts).is_err());
    let d = ProfileData {
        chi: s.data.chi[..2].to_vec(),
        f: s.data.f[..2].to_vec(),
        g: s.data.g[..2].to_vec(),
        f_err: None,
        g_err: None,
    };
    assert!(fit_profile(&d, &opts).is_err(), "one band after the boundary: 2 residuals for 2 parameters");
    assert!(
        fit_profile(
            &s.data,
            &FitOptions {
                model: ModelKind::Elastic,
                ..opts.clone()
            }
        )
        .is_err()
    );
    assert!(fit_profile(&s.data, &FitOptions { omega: -1.0, ..opts.clone() }).is_err());
    assert!(
        fit_profile(
            &s.data,
            &FitOptions {
                chi_in: Some(0.05),
                ..opts.clone()
            }
        )
        .is_err(),
        "chi_in off the first band with fixed deltas"
    );
    let free = FitOptions {
        chi_in: Some(s.data.chi[0] * 0.9),
        deltas: DeltaMode::Free,
        scaling: Some(CovarianceScaling::Residual),
        ..opts.clone()
    };
    assert!(fit_profile(&s.data, &free).is_ok(), "another chi_in is fine with free deltas");
}

#[test]
fn bounds_are_flagged() {
    use kappa_analysis::FitFlag;
    let chi: Vec<f64> = (0..20).map(|k| 0.1 + 0.045 * (k as f64 + 0.5)).collect();
    // A fixed +-1e-4 (1% of delta1) alternating perturbation stands in for noise.
    let fit = |truth: ModelParams, opts: FitOptions| {
        let p = theory_profile(ModelKind::Exact, &truth, &chi).unwrap();
        let wiggle = |k: usize| if k.is_multiple_of(2) { 1e-4 } else { -1e-4 };
        let f = p.f.iter().enumerate().map(|(k, v)| v + wiggle(k)).collect();
        let g = p.g.iter().enumerate().map(|(k, v)| v - wiggle(k / 2)).collect();
        fit_profile(
            &ProfileData {
                chi: chi.clone(),
                f,
                g,
                f_err: None,
                g_err: None,
            },
            &opts,
        )
        .unwrap()
    };
    let base = ModelParams {
        omega: 3.0,
        kappa: 6.0,
        gamma0: 0.8,
        eps: 0.5,
        chi_in: chi[0],
        delta1: 0.01,
        delta2: 0.002,
    };
    // The truth beyond the cap: the fit stops at the cap and says so.
    let r = fit(
        base,
        FitOptions {
            kappa_max: Some(4.0),
            ..FitOptions::new(3.0)
        },
    );
    assert!(r.flags.contains(&FitFlag::KappaAtUpperBound), "{:?}", r.flags);
    assert!(!r.converged());
    // An elastic-like truth: kappa = 0 is an ordinary minimum of kappa = |u|, flagged because
    // the linearized error is meaningless there.
    let r = fit(ModelParams { kappa: 0.0, ..base }, FitOptions::new(3.0));
    println!(
        "kappa = 0 truth: kappa {} +- {}, gamma0 {} +- {}, {:?}",
        r.kappa, r.kappa_err, r.gamma0, r.gamma0_err, r.flags
    );
    assert!(r.kappa < 4.0 * r.kappa_err, "{} +- {}", r.kappa, r.kappa_err);
    assert!(r.flags.contains(&FitFlag::KappaNearZero), "{:?}", r.flags);
    assert!(((r.gamma0 - 0.8) / r.gamma0_err).abs() < 4.0);
}

#[test]
fn multi_start_escapes_the_spurious_minima_a_single_start_falls_into() {
    // The profiles oscillate: from a single start on the wrong side, Levenberg–Marquardt stops
    // in a spurious minimum (here kappa 9.3 for a true 1.8; 0 for a true 10); the start grid
    // finds the true one.
    let chi: Vec<f64> = (0..20).map(|k| 0.1 + 0.045 * (k as f64 + 0.5)).collect();
    for (omega, kappa, gamma0, k0, g0) in [(1.9, 1.8, 0.75, 9.1, 1.0), (2.0, 10.0, 1.0, 0.25, 0.3)] {
        let truth = ModelParams {
            omega,
            kappa,
            gamma0,
            eps: 0.5,
            chi_in: chi[0],
            delta1: 0.01,
            delta2: 0.002,
        };
        let p = theory_profile(ModelKind::Exact, &truth, &chi).unwrap();
        let data = ProfileData {
            chi: chi.clone(),
            f: p.f,
            g: p.g,
            f_err: None,
            g_err: None,
        };
        let single = FitOptions {
            kappa_starts: vec![k0],
            gamma0_starts: vec![g0],
            ..FitOptions::new(omega)
        };
        let one = fit_profile(&data, &single).unwrap();
        let all = fit_profile(&data, &FitOptions::new(omega)).unwrap();
        println!(
            "truth kappa {kappa}: single start {k0} -> {:.3} (chi2 {:.2e}); grid -> {:.4} (chi2 {:.2e})",
            one.kappa, one.chi2, all.kappa, all.chi2
        );
        assert!((one.kappa / kappa - 1.0).abs() > 0.2, "the single start was meant to fail: {}", one.kappa);
        assert!(one.chi2 > 1e6 * all.chi2);
        assert!((all.kappa / kappa - 1.0).abs() < 1e-5, "grid: {} vs {kappa}", all.kappa);
        assert!(all.converged(), "{:?}", all.flags);
    }
}
