//! The frequency-unit-free fit: `q = sqrt(kappa^2 + omega^2)` and `gamma0 omega` are what a
//! profile fixes, and `kappa^2 = q^2 - omega^2` keeps its sign.

use kappa_analysis::fit::{FitOptions, ProfileData};
use kappa_analysis::{ModelKind, ModelParams, fit_profile, fit_wavenumber, theory_profile};

/// A noiseless 20-band profile of `model` at `(omega, kappa, gamma0)`, with unit error bars of
/// 1e-3 of its scale (so chi^2 / dof measures the misfit).
fn profile(model: ModelKind, omega: f64, kappa: f64, gamma0: f64) -> ProfileData {
    let chi_wall = 0.07;
    let w = (1.0 - chi_wall) / 20.0;
    let chi: Vec<f64> = (0..20).map(|k| chi_wall + (k as f64 + 0.5) * w).collect();
    let p = ModelParams {
        omega,
        kappa,
        gamma0,
        eps: 0.5,
        chi_in: chi[0],
        delta1: 7.7e-4,
        delta2: 1.0e-4,
    };
    let t = theory_profile(model, &p, &chi).unwrap();
    let errs = vec![1e-6; chi.len()];
    ProfileData {
        chi,
        f: t.f,
        g: t.g,
        f_err: Some(errs.clone()),
        g_err: Some(errs),
    }
}

#[test]
fn recovers_q_and_damping_of_a_screened_profile() {
    for model in [ModelKind::Exact, ModelKind::Closed] {
        let (omega, kappa, gamma0) = (4.44, 2.0, 0.9);
        let data = profile(model, omega, kappa, gamma0);
        let mut opts = FitOptions::new(omega);
        opts.model = model;
        let w = fit_wavenumber(&data, &opts).unwrap();
        let q = (kappa * kappa + omega * omega).sqrt();
        println!(
            "{model:?}: q {} (truth {q}), kappa2 {} (4), damping {} ({}), chi2/dof {}",
            w.q,
            w.kappa2,
            w.damping,
            gamma0 * omega,
            w.chi2_dof
        );
        assert!(w.converged(), "{:?}", w.reference.flags);
        assert!((w.q / q - 1.0).abs() < 1e-6, "q {} vs {q}", w.q);
        assert!((w.kappa2 - kappa * kappa).abs() < 1e-4, "kappa2 {}", w.kappa2);
        assert!((w.damping / (gamma0 * omega) - 1.0).abs() < 1e-6, "damping {}", w.damping);
        assert!(w.chi2_dof < 1e-6, "a noiseless profile fits exactly: {}", w.chi2_dof);
        // The same numbers as the ordinary fit where kappa > 0.
        let r = fit_profile(&data, &opts).unwrap();
        assert!((r.kappa.powi(2) - w.kappa2).abs() < 1e-4);
        assert!((r.gamma0 * omega - w.damping).abs() < 1e-5);
        assert!((w.kappa_at_cd_scale(1.0) - r.kappa).abs() < 1e-5);
    }
}

#[test]
fn a_profile_longer_than_the_elastic_wave_has_negative_kappa2() {
    // Made at omega = 3.5 without screening, analysed as if omega were 4.44 (a c_d
    // underestimated by 4.44 / 3.5): q = 3.5, kappa^2 = 3.5^2 - 4.44^2 = -7.46.
    let data = profile(ModelKind::Exact, 3.5, 0.0, 0.8);
    let opts = FitOptions::new(4.44);
    let w = fit_wavenumber(&data, &opts).unwrap();
    println!("q {} kappa2 {} damping {} chi2/dof {}", w.q, w.kappa2, w.damping, w.chi2_dof);
    assert!(w.converged(), "{:?}", w.reference.flags);
    assert!((w.q - 3.5).abs() < 1e-6, "q {}", w.q);
    assert!((w.kappa2 - (3.5f64.powi(2) - 4.44f64.powi(2))).abs() < 1e-4, "kappa2 {}", w.kappa2);
    assert!((w.damping - 0.8 * 3.5).abs() < 1e-5, "damping {}", w.damping);
    assert!(w.chi2_dof < 1e-6);
    // The bounded fit cannot represent it: kappa at 0 and a misfit of thousands of sigmas.
    let r = fit_profile(&data, &opts).unwrap();
    assert!(r.kappa < 0.1 && r.chi2_dof > 100.0, "kappa {} chi2/dof {}", r.kappa, r.chi2_dof);
    // With c_d taken 4.44 / 3.5 times larger the same q is unscreened.
    assert!(w.kappa_at_cd_scale(4.44 / 3.5) < 1e-2);
    assert!(w.kappa_at_cd_scale(1.0).is_nan());
}

#[test]
fn wavenumber_errors_are_honest_on_noisy_profiles() {
    let mut rng = crate::common::Rng::new(11);
    let (mut pq, mut pd) = (Vec::new(), Vec::new());
    for _ in 0..40 {
        let omega = rng.range(1.5, 6.5);
        let kappa = rng.range(0.0, 3.0);
        let gamma0 = rng.range(0.5, 1.2);
        let mut data = profile(ModelKind::Exact, omega, kappa, gamma0);
        let scale = data.f.iter().zip(&data.g).map(|(f, g)| f.hypot(*g)).fold(0.0, f64::max);
        let sigma = 0.02 * scale;
        for v in data.f.iter_mut().chain(data.g.iter_mut()) {
            *v += sigma * rng.normal();
        }
        data.f_err = Some(vec![sigma; 20]);
        data.g_err = Some(vec![sigma; 20]);
        let w = fit_wavenumber(&data, &FitOptions::new(omega)).unwrap();
        let q = (kappa * kappa + omega * omega).sqrt();
        pq.push((w.q - q) / w.q_err);
        pd.push((w.damping - gamma0 * omega) / w.damping_err);
    }
    let std = |v: &[f64]| (v.iter().map(|x| x * x).sum::<f64>() / v.len() as f64).sqrt();
    println!("pull rms: q {:.3}, damping {:.3}", std(&pq), std(&pd));
    assert!((0.6..1.6).contains(&std(&pq)), "q pulls {pq:?}");
    assert!((0.6..1.6).contains(&std(&pd)), "damping pulls {pd:?}");
}
