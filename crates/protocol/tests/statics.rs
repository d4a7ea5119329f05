//! The static experiment on real packings: a tiny inflation is elastic and agrees with the
//! annulus measurement of `kappa moduli`; a large one rearranges; the experiment is
//! deterministic and refuses settings no run could use.

use kappa_moduli::annulus::{AnnulusParams, Difference, measure_annulus};
use kappa_protocol::{StaticError, StaticParams, run_static};
use kappa_sim::{PackingParams, SimParams, State, prepare_packing};

fn packing(n: usize, seed: u64) -> State {
    prepare_packing(&PackingParams::new(n, 0.88, seed), &SimParams::default()).unwrap().0
}

#[test]
fn tiny_inflation_is_elastic_and_agrees_with_the_annulus_fit() {
    let state = packing(1000, 3);
    let epsilon = 1e-3;
    let p = StaticParams {
        inflate: epsilon,
        bands: 8,
        ..StaticParams::default()
    };
    let out = run_static(&state, &SimParams::default(), &p).unwrap();
    assert_eq!(out.activity.moved, 0, "{:?}", out.activity);
    assert!(out.fit.significance.abs() < 3.0, "kappa^2 = {} +- {}", out.fit.kappa2, out.fit.kappa2_err);

    // The annulus measurement of the same packing (one-sided, same epsilon, same bands) fits
    // u_r = A r + B / r; that curve must describe this profile within its errors.
    let annulus = AnnulusParams {
        epsilon,
        bands: 8,
        difference: Difference::Forward,
        fire: p.fire.clone(),
        ..AnnulusParams::default()
    };
    let m = measure_annulus(&state, &SimParams::default(), &annulus).unwrap();
    let lame = &m.whole.displacement;
    let r_out = state.r_out;
    let chi2: f64 = (0..out.profile.chi.len())
        .map(|k| {
            let r = out.profile.chi[k] * r_out;
            ((out.profile.u[k] - lame.u_r(r) / r_out) / out.profile.err[k]).powi(2)
        })
        .sum();
    let dof = out.profile.chi.len() as f64;
    assert!(
        chi2 < 2.0 * dof + 6.0,
        "the annulus fit's A r + B / r against the static profile: chi2 {chi2} for {dof} bands"
    );
}

#[test]
fn large_inflation_rearranges_the_packing() {
    let state = packing(1000, 3);
    let out = run_static(
        &state,
        &SimParams::default(),
        &StaticParams {
            inflate: 1.0,
            bands: 8,
            ..StaticParams::default()
        },
    )
    .unwrap();
    assert!(out.fire.converged(), "{:?}", out.fire);
    assert!(out.activity.moved > 10, "{:?}", out.activity);
    assert!(out.activity.max > out.activity.threshold);
}

#[test]
fn static_experiment_gives_the_same_bits_twice() {
    let state = packing(400, 5);
    let p = StaticParams {
        inflate: 0.3,
        bands: 6,
        ..StaticParams::default()
    };
    let a = run_static(&state, &SimParams::default(), &p).unwrap();
    let b = run_static(&state, &SimParams::default(), &p).unwrap();
    // Debug prints every f64 in its shortest round-trip form, so equal text is equal bits (and
    // a NaN, such as an untracked energy change, compares equal to itself).
    assert_eq!(format!("{a:?}"), format!("{b:?}"));
}

#[test]
fn static_experiment_refuses_unusable_settings() {
    let state = packing(400, 5);
    for (p, field) in [
        (
            StaticParams {
                inflate: 0.0,
                ..StaticParams::default()
            },
            "inflate",
        ),
        (
            StaticParams {
                inflate: 1e3,
                ..StaticParams::default()
            },
            "inflate",
        ),
        (
            StaticParams {
                inflate: f64::NAN,
                ..StaticParams::default()
            },
            "inflate",
        ),
        (
            StaticParams {
                bands: 3,
                ..StaticParams::default()
            },
            "bands",
        ),
    ] {
        match run_static(&state, &SimParams::default(), &p) {
            Err(StaticError::Invalid { field: f, .. }) => assert_eq!(f, field),
            other => panic!("{field}: {other:?}"),
        }
    }
}

/// An inflation whose final minimization stops at its iteration cap (here a cap of 50) is a
/// result with the MinimizationNotConverged flag, not a failed task; the annulus measurement's
/// `inflate` still refuses it.
#[test]
fn an_unconverged_inflation_is_a_flagged_result_not_a_failure() {
    let state = packing(300, 5);
    let p = StaticParams {
        inflate: 0.2,
        bands: 6,
        fire: kappa_sim::FireParams {
            max_iter: 50,
            ..StaticParams::default().fire
        },
        ..StaticParams::default()
    };
    let r = kappa_protocol::static_result("t", &state, &SimParams::default(), &p, 20.0).unwrap();
    assert!(r.statics.is_some());
    assert!(
        r.flags.iter().any(|f| matches!(f, kappa_protocol::Flag::MinimizationNotConverged { .. })),
        "{:?}",
        r.flags
    );
    assert!(matches!(
        kappa_moduli::annulus::inflate(state, &SimParams::default(), 0.2, &p.fire),
        Err(kappa_moduli::ModuliError::NotRelaxed { .. })
    ));
}
