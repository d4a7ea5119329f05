//! The annulus method (docs/physics.md §5, second method) on a real packing: `u_r` has the continuum form
//! `A r + B/r`, the response is linear in `epsilon`, and the moduli agree with the periodic-box
//! method (`measure_moduli`) on the same material at the same pressure.
//!
//! The annulus and a periodic box at the same `phi` are not at the same pressure: next to a
//! wall the disk centres are sparser (a disk cannot overlap it), so the bulk of the annulus is
//! denser than `phi` says, and the inflation compresses it further. At N = 1500, `phi = 0.88`,
//! `Delta = 0.5` the annulus is at P = 54.7, a box at `phi = 0.88` at about 32; Hertz moduli
//! grow with pressure, so the comparison dilates the box to the annulus' pressure first.

use std::sync::OnceLock;

use kappa_moduli::{AnnulusModuli, AnnulusParams, MeasureParams, Moduli, inflate, measure_annulus, measure_moduli, random_packing};
use kappa_sim::{FireParams, PackingParams, SimParams, Simulation, State, default_time_step, prepare_packing};

/// A 1500-disk annulus at `phi = 0.88` after the protocol's inflation `Delta = 0.5`.
fn annulus() -> &'static (State, SimParams) {
    static CELL: OnceLock<(State, SimParams)> = OnceLock::new();
    CELL.get_or_init(|| {
        let (state, _) = prepare_packing(&PackingParams::new(1500, 0.88, 3), &SimParams::default()).unwrap();
        let mut sim = SimParams::default();
        sim.dt = default_time_step(&Simulation::new(state.clone(), sim.clone()).unwrap());
        let (state, report) = inflate(state, &sim, 0.5, &FireParams::default()).unwrap();
        assert!(report.converged());
        (state, sim)
    })
}

fn measured(epsilon: f64) -> AnnulusModuli {
    let (state, sim) = annulus();
    let p = AnnulusParams {
        epsilon,
        bands: 10,
        window_bands: 3,
        ..AnnulusParams::default()
    };
    measure_annulus(state, sim, &p).unwrap()
}

fn print(m: &AnnulusModuli) {
    println!(
        "epsilon {}: P {:.2}, nonlinearity {:.2e}, non-affine rms {:.3}",
        m.epsilon, m.pressure, m.nonlinearity, m.nonaffine_rms
    );
    for f in std::iter::once(&m.whole).chain(&m.interior).chain(&m.windows) {
        let d = &f.displacement;
        println!(
            "  r [{:5.1}, {:5.1}]: A {:.4e} B {:.4e} chi2 {:.1}/{}; K {:.0} +- {:.0}, mu {:.0} +- {:.0}, lambda {:.0}, c_d {:.2} +- {:.2}",
            f.r_lo, f.r_hi, d.a, d.b, d.chi2, d.dof, f.bulk, f.bulk_err, f.mu, f.mu_err, f.lambda, f.c_d, f.c_d_err
        );
    }
}

#[test]
fn u_r_has_the_continuum_form_a_r_plus_b_over_r() {
    let m = measured(1e-3);
    print(&m);
    let d = m.whole.displacement;
    // The band means scatter about the fit no more than their disk-to-disk errors say (measured
    // chi2 2.0 for 8 degrees of freedom), and the fit is within 3% of the rms response.
    assert!(d.chi2 < 3.0 * d.dof as f64, "chi2 {} / {}", d.chi2, d.dof);
    let rms_u = (m.bands.iter().map(|b| b.u_r * b.u_r).sum::<f64>() / m.bands.len() as f64).sqrt();
    assert!(d.rms_residual < 0.03 * rms_u, "rms residual {} of {}", d.rms_residual, rms_u);
    // A homogeneous solid between these walls would have A = eps r_in / (r_in^2 - r_out^2),
    // B = -A r_out^2; the packing is close (the wall layers are softer: measured within 7%).
    assert!((d.a / m.a_walls - 1.0).abs() < 0.15, "A {} vs {}", d.a, m.a_walls);
    assert!((d.b / m.b_walls - 1.0).abs() < 0.15, "B {} vs {}", d.b, m.b_walls);
    // The wall moved by epsilon: the fit extrapolates to it.
    assert!((d.u_r(m.r_in) / m.epsilon - 1.0).abs() < 0.1, "u_r(r_in) {}", d.u_r(m.r_in));
    // Inflating compresses: the incremental stresses are negative (tension positive).
    assert!(m.bands.iter().all(|b| b.sigma_rr < 0.0), "sigma_rr < 0 in every band");
    assert!(m.whole.bulk > 0.0 && m.whole.mu > 0.0 && m.whole.lambda > 0.0);
}

#[test]
fn response_is_linear_in_epsilon() {
    let ms: Vec<AnnulusModuli> = [5e-4, 1e-3, 2e-3].into_iter().map(measured).collect();
    for m in &ms {
        print(m);
    }
    let base = &ms[1];
    assert!(base.nonlinearity < 0.02, "even part {}", base.nonlinearity);
    for m in [&ms[0], &ms[2]] {
        let s = m.epsilon / base.epsilon;
        let (d, d0) = (m.whole.displacement, base.whole.displacement);
        // Measured: A/eps and B/eps agree to 0.2%, K and mu to 1.5%.
        assert!((d.a / (s * d0.a) - 1.0).abs() < 0.01, "A {} vs {}", d.a, s * d0.a);
        assert!((d.b / (s * d0.b) - 1.0).abs() < 0.01, "B {} vs {}", d.b, s * d0.b);
        assert!((m.whole.bulk / base.whole.bulk - 1.0).abs() < 0.03, "K {} vs {}", m.whole.bulk, base.whole.bulk);
        assert!((m.whole.mu / base.whole.mu - 1.0).abs() < 0.05, "mu {} vs {}", m.whole.mu, base.whole.mu);
        for (b, b0) in m.bands.iter().zip(&base.bands) {
            assert!(
                (b.u_r / (s * b0.u_r) - 1.0).abs() < 0.05,
                "band at r = {}: u_r {} vs {}",
                b.r,
                b.u_r,
                s * b0.u_r
            );
        }
    }
}

/// The box method at the pressure `target`: an 800-disk box at `phi = 0.88`, then dilated by
/// the strain its own bulk modulus says reaches `target`, and measured again.
fn box_at_pressure(target: f64) -> (Moduli, Moduli) {
    // Strain 1e-4 and force tolerance 1e-8 give the default's moduli within 2% at 500 disks
    // (measured), in a sixth of the time.
    let mp = MeasureParams {
        strain: 1e-4,
        force_tolerance: 1e-8,
        ..MeasureParams::default()
    };
    let mut disks = random_packing(800, 0.88, (0.5, 0.7), 2e4, 7).unwrap();
    let at_phi = measure_moduli(&mut disks, &mp).unwrap();
    let e = -(target - at_phi.pressure) / (2.0 * at_phi.bulk);
    disks.deform(e, 0.0, e);
    (at_phi, measure_moduli(&mut disks, &mp).unwrap())
}

#[test]
fn moduli_agree_with_the_periodic_box_at_the_same_pressure() {
    let m = measured(1e-3);
    print(&m);
    let f = m.interior.expect("10 bands have an interior");
    let (at_phi, matched) = box_at_pressure(f.pressure);
    println!("box at phi 0.88: {at_phi:?}\nbox at the annulus' pressure: {matched:?}");
    // The dilation lands within 10% of the target (K grows along the way).
    assert!((matched.pressure / f.pressure - 1.0).abs() < 0.1, "P {} vs {}", matched.pressure, f.pressure);
    // Measured: annulus (interior) K 1472 +- 126, mu 205 +- 43, c_d 46.9 +- 1.9 at P = 54.7;
    // box (seed 7) K 1590, mu 239, c_d 48.7 at P = 57.7. The box's shear modulus alone varies
    // by +-25% from seed to seed at 800 disks and differs by up to 25% between simple and pure
    // shear, so the tolerances are: K within 20%, mu within a factor 1.6, c_d within 10%, and
    // each within 3 combined standard errors (the box's taken as 10% for K, 25% for mu).
    let within = |a: f64, a_err: f64, b: f64, b_rel: f64| (a - b).abs() < 3.0 * a_err.hypot(b_rel * b);
    assert!((f.bulk / matched.bulk - 1.0).abs() < 0.2, "K {} vs box {}", f.bulk, matched.bulk);
    assert!(
        within(f.bulk, f.bulk_err, matched.bulk, 0.1),
        "K {} +- {} vs box {}",
        f.bulk,
        f.bulk_err,
        matched.bulk
    );
    assert!(f.mu / matched.mu < 1.6 && matched.mu / f.mu < 1.6, "mu {} vs box {}", f.mu, matched.mu);
    assert!(within(f.mu, f.mu_err, matched.mu, 0.25), "mu {} +- {} vs box {}", f.mu, f.mu_err, matched.mu);
    assert!((f.c_d / matched.c_d - 1.0).abs() < 0.1, "c_d {} vs box {}", f.c_d, matched.c_d);
    // And the pressure matters: the box at phi = 0.88 is softer than the annulus.
    assert!(at_phi.bulk < f.bulk && at_phi.pressure < 0.7 * f.pressure, "box at phi: {at_phi:?}");
}

#[test]
fn bad_settings_are_errors() {
    let (state, sim) = annulus();
    for p in [
        AnnulusParams {
            epsilon: 0.0,
            ..AnnulusParams::default()
        },
        AnnulusParams {
            epsilon: f64::NAN,
            ..AnnulusParams::default()
        },
        AnnulusParams {
            epsilon: 1.0,
            ..AnnulusParams::default()
        },
        AnnulusParams {
            bands: 2,
            ..AnnulusParams::default()
        },
        AnnulusParams {
            bands: 1000,
            ..AnnulusParams::default()
        },
        AnnulusParams {
            window_bands: 1,
            ..AnnulusParams::default()
        },
    ] {
        assert!(measure_annulus(state, sim, &p).is_err(), "{p:?}");
    }
    assert!(inflate(state.clone(), sim, -1.0, &FireParams::default()).is_err());
    assert!(inflate(state.clone(), sim, 1e6, &FireParams::default()).is_err());
}
