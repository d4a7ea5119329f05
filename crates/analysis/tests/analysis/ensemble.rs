//! Ensemble statistics against SciPy / numpy (tests/data/ensemble_reference.csv).

use kappa_analysis::{WeightScaling, summarize, weighted_linear_fit};

use crate::common::read_table;

fn close(a: f64, b: f64, rel: f64) -> bool {
    (a - b).abs() <= rel * b.abs().max(1e-300)
}

#[test]
fn student_t_and_line_fits_match_scipy() {
    let (_, rows) = read_table("ensemble_reference.csv");
    let get = |kind: &str, key: &str| rows.iter().find(|r| r[0] == kind && r[1] == key).map(|r| r[2].clone()).unwrap();
    let vec = |kind: &str| get(kind, "").split(' ').map(|v| v.parse::<f64>().unwrap()).collect::<Vec<_>>();
    for dof in [1usize, 2, 3, 5, 9, 10, 29] {
        // A sample of n = dof + 1 values: its interval half-width over sem is t_{0.975, dof}.
        let values: Vec<f64> = (0..=dof).map(|k| (k as f64).sin()).collect();
        let s = summarize(&values).unwrap();
        let want: f64 = get("t975", &dof.to_string()).parse().unwrap();
        assert!(close(s.t_quantile, want, 1e-10), "dof {dof}: {} vs {want}", s.t_quantile);
        assert!(close((s.ci95_hi - s.mean) / s.sem, want, 1e-10));
    }
    let (x, y, sigma) = (vec("data_x"), vec("data_y"), vec("data_sigma"));
    for (name, scaling) in [("absolute", WeightScaling::Absolute), ("residual", WeightScaling::Residual)] {
        let f = weighted_linear_fit(&x, &y, Some(&sigma), scaling).unwrap();
        let want = |key: &str| get(name, key).parse::<f64>().unwrap();
        assert!(close(f.slope, want("slope"), 1e-12), "{name} slope");
        assert!(close(f.intercept, want("intercept"), 1e-11), "{name} intercept");
        assert!(
            close(f.slope_err, want("slope_err"), 1e-10),
            "{name} slope_err {} vs {}",
            f.slope_err,
            want("slope_err")
        );
        assert!(close(f.intercept_err, want("intercept_err"), 1e-10), "{name} intercept_err");
        assert!(close(f.covariance, want("covariance"), 1e-10), "{name} covariance");
        assert!(f.slope_ci95.0 < f.slope && f.slope < f.slope_ci95.1);
    }
}

#[test]
fn bad_ensemble_input_is_an_error() {
    assert!(
        weighted_linear_fit(&[1.0, 2.0], &[1.0, 2.0], None, WeightScaling::Residual).is_err(),
        "no dof left"
    );
    assert!(
        weighted_linear_fit(&[1.0, 2.0, 3.0], &[1.0, 2.0, 3.0], None, WeightScaling::Absolute).is_err(),
        "absolute needs sigma"
    );
    assert!(
        weighted_linear_fit(&[1.0, 1.0, 1.0], &[1.0, 2.0, 3.0], None, WeightScaling::Residual).is_err(),
        "all x equal"
    );
    assert!(weighted_linear_fit(&[1.0, 2.0, 3.0], &[1.0, 2.0, 3.0], Some(&[1.0, 0.0, 1.0]), WeightScaling::Absolute).is_err());
    assert!(weighted_linear_fit(&[1.0, 2.0, 3.0], &[1.0, f64::NAN, 3.0], None, WeightScaling::Residual).is_err());
}

/// The report's regime map and refit tables used to keep their own mean-and-spread types;
/// `Stat` is the one now: of the finite values, with the standard error and a significance.
#[test]
fn stat_of_finite_values_gives_mean_sem_and_significance() {
    let s: kappa_analysis::Stat = [1.0, 2.0, 3.0, f64::NAN].into_iter().collect();
    assert_eq!((s.count, s.mean, s.std), (3, 2.0, 1.0));
    assert!((s.sem() - 1.0 / 3f64.sqrt()).abs() < 1e-15);
    assert!((s.significance(1.0) - 3f64.sqrt()).abs() < 1e-12);
    let one = kappa_analysis::Stat::of(&[4.0]);
    assert!(one.std.is_nan() && one.significance(0.0).is_nan());
    // From its moments, the same interval as from the values.
    let m = kappa_analysis::Stat::from_moments(s.count, s.mean, s.std);
    assert!((m.ci95 - s.ci95).abs() < 1e-15 && m.ci95_lo == s.mean - m.ci95, "{m:?} vs {s:?}");
    assert!(kappa_analysis::Stat::from_moments(1, 2.0, f64::NAN).ci95.is_nan());
}
