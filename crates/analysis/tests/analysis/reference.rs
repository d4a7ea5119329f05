//! Bessel functions and model profiles against SciPy; BVP refinement; closed == exact at eps = 0.

use kappa_analysis::theory::bessel::{j1, y1};
use kappa_analysis::theory::bvp::{self, BvpOptions};
use kappa_analysis::theory::closed::closed_form;
use kappa_analysis::{C64, ModelKind, ModelParams, theory_profile};

use crate::common::{col, read_table};

#[test]
fn bessel_matches_scipy() {
    let (h, rows) = read_table("bessel_reference.csv");
    let c = |name| col(&h, name);
    // Two measures: the relative error |w - w_ref| / |w_ref|, over every argument except those
    // within 1e-6 (relative) of a zero of the function, where any floating-point evaluation
    // loses relative accuracy (the zeros of J1 on the real axis are in the table on purpose);
    // and the error relative to the envelope sqrt(|J1|^2 + |Y1|^2) = |H1| for real arguments,
    // over every argument, zeros included.
    let mut worst_rel = (0.0_f64, String::new());
    let mut worst_env = (0.0_f64, String::new());
    let mut counted = 0;
    for row in &rows {
        let v = |i: usize| row[i].parse::<f64>().unwrap();
        let z = C64::new(v(c("zeta_re")), v(c("zeta_im")));
        let jr = C64::new(v(c("j1_re")), v(c("j1_im")));
        let yr = C64::new(v(c("y1_re")), v(c("y1_im")));
        let jm = C64::new(v(c("j1_mp_re")), v(c("j1_mp_im")));
        let ym = C64::new(v(c("y1_mp_re")), v(c("y1_mp_im")));
        let (j, y) = (j1(z).unwrap(), y1(z).unwrap());
        let envelope = jr.norm().hypot(yr.norm());
        // vs SciPy (the bar), and vs mpmath at 40 digits (which of the two is nearer the truth).
        for (name, got, want) in [("J1", j, jr), ("Y1", y, yr), ("J1 (mpmath)", j, jm), ("Y1 (mpmath)", y, ym)] {
            let diff = (got - want).norm();
            let env = diff / envelope;
            if env > worst_env.0 {
                worst_env = (env, format!("{name}({z}) = {got}, reference {want}"));
            }
            if want.norm() > 1e-6 * envelope {
                counted += 1;
                let rel = diff / want.norm();
                if rel > worst_rel.0 {
                    worst_rel = (rel, format!("{name}({z}) = {got}, reference {want}"));
                }
            }
        }
    }
    println!(
        "Bessel J1/Y1 vs SciPy and mpmath over {} arguments ({counted} values away from zeros): max relative error {:.3e} at {}",
        rows.len(),
        worst_rel.0,
        worst_rel.1
    );
    println!(
        "Bessel J1/Y1 vs SciPy and mpmath, error relative to the envelope (all values): max {:.3e} at {}",
        worst_env.0, worst_env.1
    );
    assert!(rows.len() > 200 && counted > 900);
    assert!(worst_rel.0 < 1e-12, "max relative error {:.3e} at {}", worst_rel.0, worst_rel.1);
    assert!(worst_env.0 < 1e-13, "max envelope-relative error {:.3e} at {}", worst_env.0, worst_env.1);
}

struct Case {
    model: ModelKind,
    params: ModelParams,
    chi: Vec<f64>,
    f: Vec<f64>,
    g: Vec<f64>,
}

fn model_cases() -> Vec<Case> {
    let (h, rows) = read_table("models_reference.csv");
    let c = |name| col(&h, name);
    let mut cases: Vec<Case> = Vec::new();
    for row in &rows {
        let v = |name| row[c(name)].parse::<f64>().unwrap();
        let model: ModelKind = row[c("model")].parse().unwrap();
        let params = ModelParams {
            omega: v("omega"),
            kappa: v("kappa"),
            gamma0: v("gamma0"),
            eps: v("eps"),
            chi_in: v("chi_in"),
            delta1: v("delta1"),
            delta2: v("delta2"),
        };
        match cases.last_mut() {
            Some(last) if (last.model, last.params) == (model, params) => {
                last.chi.push(v("chi"));
                last.f.push(v("f"));
                last.g.push(v("g"));
            }
            _ => cases.push(Case {
                model,
                params,
                chi: vec![v("chi")],
                f: vec![v("f")],
                g: vec![v("g")],
            }),
        }
    }
    cases
}

/// Max |z - z_ref| / max |z_ref| over a case.
fn profile_error(case: &Case, f: &[f64], g: &[f64]) -> f64 {
    let scale = case.f.iter().zip(&case.g).map(|(f, g)| f.hypot(*g)).fold(0.0, f64::max);
    let diff = f
        .iter()
        .zip(g)
        .zip(case.f.iter().zip(&case.g))
        .map(|((f, g), (fr, gr))| (f - fr).hypot(g - gr))
        .fold(0.0, f64::max);
    diff / scale
}

#[test]
fn model_profiles_match_scipy() {
    let cases = model_cases();
    assert_eq!(cases.len(), 24, "8 parameter sets x 3 models");
    for case in &cases {
        let p = theory_profile(case.model, &case.params, &case.chi).unwrap();
        let err = profile_error(case, &p.f, &p.g);
        let tol = match case.model {
            ModelKind::Elastic | ModelKind::Closed => 1e-11,
            ModelKind::Exact => 1e-8,
        };
        println!(
            "{:>7} omega={} kappa={} gamma0={} eps={} chi_in={}: max rel diff vs SciPy {err:.2e}",
            case.model, case.params.omega, case.params.kappa, case.params.gamma0, case.params.eps, case.params.chi_in
        );
        assert!(err < tol, "{} {:?}: {err:e}", case.model, case.params);
    }
}

#[test]
fn closed_and_exact_differ_for_varying_gamma_and_agree_for_constant() {
    // For the paper's parameters the closed form is an approximation (docs/physics.md §8: typically 8%, up
    // to 30%); report the size of the difference for each reference set.
    let cases = model_cases();
    for pair in cases.chunks(3) {
        let (closed, exact) = (&pair[1], &pair[2]);
        assert_eq!((closed.model, exact.model), (ModelKind::Closed, ModelKind::Exact));
        let d = profile_error(exact, &closed.f, &closed.g);
        println!(
            "closed vs exact, omega={} kappa={} gamma0={} eps={}: max rel diff {d:.3}",
            exact.params.omega, exact.params.kappa, exact.params.gamma0, exact.params.eps
        );
        if exact.params.eps == 0.0 {
            assert!(d < 1e-8, "eps = 0 must agree: {d:e}");
        } else {
            assert!(d > 1e-3, "eps != 0 should not agree: {d:e}");
        }
    }
}

fn paper_params(omega: f64, kappa: f64, gamma0: f64, eps: f64) -> ModelParams {
    ModelParams {
        omega,
        kappa,
        gamma0,
        eps,
        chi_in: 0.12,
        delta1: 0.01,
        delta2: 0.002,
    }
}

#[test]
fn exact_equals_closed_for_constant_gamma() {
    let chi: Vec<f64> = (0..40).map(|k| 0.12 + 0.88 * k as f64 / 39.0).collect();
    let mut worst = 0.0_f64;
    for (omega, kappa, gamma0) in [(1.9, 1.8, 0.75), (4.44, 4.5, 0.9), (6.34, 6.5, 1.0), (2.0, 11.0, 3.0), (6.5, 0.0, 0.2)] {
        let p = paper_params(omega, kappa, gamma0, 0.0);
        let zc = closed_form(&p, &chi).unwrap();
        let ze = bvp::solve(&p, &chi, &BvpOptions::default()).unwrap().z;
        let scale = zc.iter().map(|z| z.norm()).fold(0.0, f64::max);
        let d = zc.iter().zip(&ze).map(|(a, b)| (a - b).norm()).fold(0.0, f64::max) / scale;
        worst = worst.max(d);
    }
    println!("exact BVP vs closed form at eps = 0: max rel diff {worst:.2e}");
    assert!(worst < 1e-9, "{worst:e}");
}

#[test]
fn bvp_converges_under_refinement() {
    // Tightening the tolerance must move the answer by less than the looser tolerance, and the
    // Richardson estimates must shrink at RK4's rate.
    let chi: Vec<f64> = (0..25).map(|k| 0.1 + 0.9 * k as f64 / 24.0).collect();
    for (omega, kappa, gamma0, eps) in [(1.9, 1.8, 0.75, 0.5), (6.34, 6.5, 1.0, 0.5), (6.5, 12.0, 1.2, 1.0), (3.0, 0.5, 4.0, 0.5)] {
        let p = ModelParams {
            chi_in: 0.1,
            ..paper_params(omega, kappa, gamma0, eps)
        };
        let loose = bvp::solve(
            &p,
            &chi,
            &BvpOptions {
                tol: 1e-8,
                ..Default::default()
            },
        )
        .unwrap();
        let tight = bvp::solve(
            &p,
            &chi,
            &BvpOptions {
                tol: 1e-13,
                ..Default::default()
            },
        )
        .unwrap();
        let scale = tight.z.iter().map(|z| z.norm()).fold(0.0, f64::max);
        let d = loose.z.iter().zip(&tight.z).map(|(a, b)| (a - b).norm()).fold(0.0, f64::max) / scale;
        println!(
            "BVP omega={omega} kappa={kappa} gamma0={gamma0} eps={eps}: tol 1e-8 -> {} steps (estimate {:.1e}); tol 1e-13 -> {} steps; actual diff {d:.2e}",
            loose.steps, loose.error_estimate, tight.steps
        );
        assert!(d < 1e-8, "{d:e}");
        assert!(loose.error_estimate <= 1e-8 && tight.error_estimate <= 1e-13);
        assert!(tight.steps > loose.steps);
    }
}

#[test]
fn bad_parameters_are_errors() {
    let p = paper_params(2.0, 1.0, 1.0, 0.5);
    assert!(theory_profile(ModelKind::Closed, &ModelParams { omega: f64::NAN, ..p }, &[0.5]).is_err());
    assert!(theory_profile(ModelKind::Closed, &ModelParams { chi_in: 1.2, ..p }, &[0.5]).is_err());
    assert!(theory_profile(ModelKind::Exact, &ModelParams { kappa: -1.0, ..p }, &[0.5]).is_err());
    assert!(theory_profile(ModelKind::Exact, &p, &[0.0]).is_err());
    assert!(theory_profile(ModelKind::Exact, &p, &[f64::NAN]).is_err());
    assert!("bogus".parse::<ModelKind>().is_err());
    // Elastic at a resonance of the annulus: no profile, an error rather than a huge number.
    // J1(w chi_in) Y1(w) - J1(w) Y1(w chi_in) = 0 near w = 3.5 for chi_in = 0.12; find it.
    let mut lo = 3.0;
    let mut hi = 4.0;
    let d = |w: f64| {
        let q = ModelParams { omega: w, ..p };
        let (a, b) = (C64::new(w * q.chi_in, 0.0), C64::new(w, 0.0));
        (j1(a).unwrap() * y1(b).unwrap() - j1(b).unwrap() * y1(a).unwrap()).re
    };
    assert!(d(lo) * d(hi) < 0.0, "bracket");
    for _ in 0..200 {
        let mid = 0.5 * (lo + hi);
        if d(lo) * d(mid) <= 0.0 { hi = mid } else { lo = mid }
    }
    let res = theory_profile(ModelKind::Elastic, &ModelParams { omega: lo, ..p }, &[0.5]);
    assert!(res.is_err(), "{res:?}");
}

#[test]
fn exact_model_outside_the_annulus_and_at_the_walls() {
    // Points below chi_in and above 1 are integrated the same way; z(1) = 0 and
    // z(chi_in) = delta2 - i delta1 exactly.
    let p = paper_params(3.0, 2.0, 0.8, 0.0);
    let chi = [0.09, 0.12, 0.5, 1.0, 1.1];
    let zc = closed_form(&p, &chi).unwrap();
    let ze = bvp::solve(&p, &chi, &BvpOptions::default()).unwrap().z;
    for (a, b) in zc.iter().zip(&ze) {
        assert!((a - b).norm() < 1e-9 * p.boundary().norm(), "{a} vs {b}");
    }
    assert_eq!(ze[3], C64::new(0.0, 0.0));
    assert!((ze[1] - p.boundary()).norm() < 1e-14);
}
