//! Physics and determinism tests of the simulator (run in release: `cargo test -p kappa-sim --release`).

use kappa_sim::contact::{Coefficients, WallGeometry, disk_wall_geometry, hertz_disk_disk, hertz_disk_wall, wall_curvature};
use kappa_sim::{
    FireParams, ForceMode, Kernel, OscillatingDrive, PackingParams, SimError, SimParams, Simulation, State, StopReason, Wall, WallModel, contact_stats,
    minimize, prepare_packing,
};
use std::sync::OnceLock;

#[path = "support/golden.rs"]
mod golden;

/// One 1000-disk packing at phi = 0.88, shared by the tests of this binary.
fn packing_1000() -> &'static (State, kappa_sim::PackingReport) {
    static P: OnceLock<(State, kappa_sim::PackingReport)> = OnceLock::new();
    P.get_or_init(|| prepare_packing(&PackingParams::new(1000, 0.88, 11), &SimParams::default()).expect("packing"))
}

/// The packing with the inner wall pushed out by 0.15: pressed by both walls, far from
/// equilibrium.
fn pressed_1000() -> State {
    let mut s = packing_1000().0.clone();
    s.r_in += 0.15;
    s
}

fn bits(v: &[f64]) -> Vec<u64> {
    v.iter().map(|x| x.to_bits()).collect()
}

fn assert_same_bits(a: &State, b: &State) {
    let (ra, rb) = (a.sorted_by_id(), b.sorted_by_id());
    assert_eq!(ra.len(), rb.len());
    for (p, q) in ra.iter().zip(&rb) {
        assert_eq!(p.id, q.id);
        for (u, v) in [(p.x, q.x), (p.y, q.y), (p.vx, q.vx), (p.vy, q.vy), (p.fx, q.fx), (p.fy, q.fy)] {
            assert_eq!(u.to_bits(), v.to_bits(), "disk {}: {u} vs {v}", p.id);
        }
    }
}

/// Forces by brute force over all pairs, each disk's sum in id order of the partner, with the
/// same kernels and the same lower-id-first convention: must equal the Verlet-list forces bit
/// for bit.
fn brute_force(s: &State, p: &SimParams) -> Vec<(u64, f64, f64)> {
    let c = Coefficients::from(p);
    let n = s.len();
    let mut order: Vec<usize> = (0..n).collect();
    order.sort_by_key(|&i| s.id[i]);
    let mut out = Vec::new();
    for i in 0..n {
        let (mut fx, mut fy) = (0.0, 0.0);
        for &j in &order {
            if j == i {
                continue;
            }
            let (a, b, sign) = if s.id[i] < s.id[j] { (i, j, 1.0) } else { (j, i, -1.0) };
            let del = [s.x(a) - s.x(b), s.y(a) - s.y(b)];
            let rsq = del[0] * del[0] + del[1] * del[1];
            let radsum = s.radius[a] + s.radius[b];
            if rsq < radsum * radsum {
                let dv = [s.vx(a) - s.vx(b), s.vy(a) - s.vy(b)];
                let ccel = hertz_disk_disk::<true>(del, rsq, dv, s.radius[a], s.radius[b], s.mass(a), s.mass(b), &c);
                if sign > 0.0 {
                    fx += del[0] * ccel;
                    fy += del[1] * ccel;
                } else {
                    fx -= del[0] * ccel;
                    fy -= del[1] * ccel;
                }
            }
        }
        for (wall, radius) in [(Wall::Inner, s.r_in), (Wall::Outer, s.r_out)] {
            if let WallGeometry::Contact { delta, del, .. } = disk_wall_geometry(wall, s.x(i), s.y(i), s.radius[i], radius) {
                let rwall = wall_curvature(WallModel::Lammps, wall, radius);
                let ccel = hertz_disk_wall::<true>(delta, del, [s.vx(i), s.vy(i)], s.radius[i], s.mass(i), rwall, &c);
                fx += del[0] * ccel;
                fy += del[1] * ccel;
            }
        }
        fx -= p.nu * s.vx(i);
        fy -= p.nu * s.vy(i);
        out.push((s.id[i], fx, fy));
    }
    out.sort_by_key(|t| t.0);
    out
}

/// A simulation of `s` with the default force field but no viscous drag, its step-0 forces
/// computed.
fn forces_without_drag(s: State) -> Simulation {
    let p = SimParams {
        nu: 0.0,
        ..SimParams::default()
    };
    let mut sim = Simulation::new(s, p).unwrap();
    sim.setup_forces().unwrap();
    sim
}

#[test]
fn two_disks_and_walls_by_hand() {
    // Disk 1 (R 0.5) touches the inner wall (r_in 4) and disk 2 (R 0.7); disk 3 touches the
    // outer wall (r_out 10).
    let s = State::at_rest(vec![4.4, 5.5, -9.6], vec![0.0, 0.0, 0.0], vec![0.5, 0.7, 0.5], vec![1.0; 3], 4.0, 10.0).unwrap();
    let mut sim = Simulation::new(s, SimParams::default()).unwrap();
    sim.setup_forces().unwrap();
    let f = sim.state().sorted_by_id();
    let kn = 2e4;
    let pair = kn * 0.1 * (0.1 * 0.35 / 1.2f64).sqrt();
    let inner = kn * 0.1 * (0.1 * 0.5 * 8.0 / 8.5f64).sqrt();
    let outer = kn * 0.1 * (0.1 * 0.5 * 20.0 / 19.5f64).sqrt();
    let close = |a: f64, b: f64| (a - b).abs() <= 1e-12 * b.abs().max(1.0);
    assert!(close(f[0].fx, inner - pair), "{} vs {}", f[0].fx, inner - pair);
    assert!(close(f[1].fx, pair), "{}", f[1].fx);
    assert!(close(f[2].fx, outer), "{}", f[2].fx);
    assert!(f[0].fy == 0.0 && f[1].fy == 0.0 && f[2].fy == 0.0);
    let loads = sim.wall_loads();
    assert_eq!((loads.inner.contacts, loads.outer.contacts), (1, 1));
    assert!(close(loads.inner.normal, inner) && close(loads.outer.normal, outer));
    assert!(close(loads.inner.fx, -inner) && close(loads.outer.fx, -outer));
}

#[test]
fn geometric_wall_sees_the_wall_velocity() {
    // Disk at rest on the inner wall that moves outward at 0.3: approach speed 0.3.
    let mut s = State::at_rest(vec![4.4], vec![0.0], vec![0.5], vec![1.0], 4.0, 10.0).unwrap();
    s.v_in = 0.3;
    let p = SimParams {
        wall_model: WallModel::Geometric,
        nu: 0.0,
        ..SimParams::default()
    };
    let mut sim = Simulation::new(s.clone(), p).unwrap();
    sim.setup_forces().unwrap();
    let expected = (2e4 * 0.1 + 500.0 * 0.3) * (0.1 * 0.5 * 4.0 / 4.5f64).sqrt();
    let fx = sim.state().fx[0];
    assert!((fx - expected).abs() < 1e-12 * expected, "{fx} vs {expected}");
    // The LAMMPS model ignores the wall velocity and uses the diameter.
    let sim = forces_without_drag(s);
    let expected = 2e4 * 0.1 * (0.1 * 0.5 * 8.0 / 8.5f64).sqrt();
    assert!((sim.state().fx[0] - expected).abs() < 1e-12 * expected);
}

#[test]
fn newton_third_law_is_exact_per_pair() {
    let s = State::at_rest(vec![6.0, 7.13], vec![1.0, 1.27], vec![0.5, 0.7], vec![1.0, 1.3], 4.0, 20.0).unwrap();
    let mut s = s;
    s.set_velocity(0, [0.3, -0.1]);
    s.set_velocity(1, [-0.2, 0.05]);
    let sim = forces_without_drag(s);
    let st = sim.state();
    assert!(st.fx[0] != 0.0);
    assert_eq!(st.fx[0].to_bits(), (-st.fx[1]).to_bits());
    assert_eq!(st.fy[0].to_bits(), (-st.fy[1]).to_bits());
}

#[test]
fn total_force_balances_the_walls() {
    let mut sim = Simulation::new(pressed_1000(), SimParams::default()).unwrap();
    sim.setup_forces().unwrap();
    let st = sim.state();
    let (sx, sy): (f64, f64) = (st.fx.iter().sum(), st.fy.iter().sum());
    let l = sim.wall_loads();
    // Pair forces cancel: what is left is what the walls exert, minus the loads' reaction.
    let (wx, wy) = (-(l.inner.fx + l.outer.fx), -(l.inner.fy + l.outer.fy));
    let scale = st.max_force();
    assert!(
        (sx - wx).abs() < 1e-10 * scale * 1000.0 && (sy - wy).abs() < 1e-10 * scale * 1000.0,
        "{sx} {wx} {sy} {wy}"
    );
}

#[test]
fn verlet_list_forces_equal_brute_force_bitwise() {
    let p = SimParams::default();
    let drive = OscillatingDrive::from_angular_frequency(4.15, 0.1, 2.0, p.dt, 0).unwrap();
    let mut s = pressed_1000();
    s.r_in = drive.radius(0);
    let mut sim = Simulation::new(s, p.clone()).unwrap();
    sim.setup_forces().unwrap();
    for _ in 0..4 {
        drive.run(&mut sim, 150).unwrap();
        let mut probe = sim.state().clone();
        // Forces at the current positions with the current velocities, both ways.
        let reference = brute_force(&probe, &p);
        let mut fresh = Simulation::new(std::mem::replace(&mut probe, sim.state().clone()), p.clone()).unwrap();
        fresh.setup_forces().unwrap();
        let got: Vec<(u64, f64, f64)> = fresh.state().sorted_by_id().iter().map(|d| (d.id, d.fx, d.fy)).collect();
        for (a, b) in got.iter().zip(&reference) {
            assert_eq!(a.0, b.0);
            assert_eq!((a.1.to_bits(), a.2.to_bits()), (b.1.to_bits(), b.2.to_bits()), "disk {}", a.0);
        }
    }
    assert!(sim.neighbor_stats().0 >= 1);
}

#[test]
fn energy_gradient_is_the_conservative_force() {
    let mut sim = Simulation::new(pressed_1000(), SimParams::default()).unwrap();
    sim.compute_forces(ForceMode::Conservative).unwrap();
    let st0 = sim.state().clone();
    // Disks with contacts at both walls and in the bulk.
    let mut picks: Vec<usize> = Vec::new();
    for i in 0..st0.len() {
        let d = (st0.x(i).powi(2) + st0.y(i).powi(2)).sqrt();
        if (d < st0.r_in + 0.6 && picks.len() < 3) || (d > st0.r_out - 0.6 && picks.len() < 6) || i % 97 == 0 {
            picks.push(i);
        }
    }
    let h = 1e-6;
    let mut worst = 0.0f64;
    for &i in &picks {
        for axis in 0..2 {
            let mut e = [0.0; 2];
            for (k, sign) in [(0, 1.0), (1, -1.0)] {
                let s = sim.state_mut();
                if axis == 0 {
                    s.set_position(i, [st0.x(i) + sign * h, st0.y(i)]);
                } else {
                    s.set_position(i, [st0.x(i), st0.y(i) + sign * h]);
                }
                e[k] = sim.potential_energy().unwrap();
            }
            let s = sim.state_mut();
            s.set_position(i, st0.position(i));
            let fd = -(e[0] - e[1]) / (2.0 * h);
            let f = if axis == 0 { st0.fx[i] } else { st0.fy[i] };
            let err = (fd - f).abs() / f.abs().max(1.0);
            worst = worst.max(err);
        }
    }
    eprintln!("energy gradient vs force: worst relative error {worst:.3e}");
    // Central differences: truncation ~h^2 U''' and round-off ~eps U / h ~ 1e-16 * 1e3 / 1e-6.
    assert!(worst < 1e-5, "worst relative error {worst}");
}

/// Largest |E(t) - E(0)| / K(0) over `steps` undamped steps of size `dt`.
fn nve_drift(state: &State, dt: f64, time: f64) -> f64 {
    let p = SimParams {
        gamma_n: 0.0,
        nu: 0.0,
        dt,
        ..SimParams::default()
    };
    let mut sim = Simulation::new(state.clone(), p).unwrap();
    sim.setup_forces().unwrap();
    let r_in = sim.state().r_in;
    let e = |sim: &mut Simulation| sim.state().kinetic_energy() + sim.potential_energy().unwrap();
    let k0 = sim.state().kinetic_energy();
    let e0 = e(&mut sim);
    let steps = (time / dt).round() as u64;
    let mut worst = 0.0f64;
    for k in 0..steps {
        sim.step(r_in, 0.0).unwrap();
        if k % 10 == 9 {
            worst = worst.max((e(&mut sim) - e0).abs());
        }
    }
    worst / k0
}

#[test]
fn undamped_nve_conserves_energy_to_order_dt_squared() {
    // The jammed packing with random velocities of rms 0.05 (kinetic energy ~1% of U).
    let mut s = packing_1000().0.clone();
    let mut rng = kappa_sim::rng::Rng::new(5);
    for i in 0..s.len() {
        let vx = 0.1 * (rng.uniform() - 0.5) * 3f64.sqrt();
        let vy = 0.1 * (rng.uniform() - 0.5) * 3f64.sqrt();
        s.set_velocity(i, [vx, vy]);
    }
    let time = 2.0; // about 40 contact times
    let d1 = nve_drift(&s, 1e-3, time);
    let d2 = nve_drift(&s, 5e-4, time);
    // Velocity Verlet is symplectic: the energy error stays bounded and scales as dt^2; at
    // dt = t_c/50 the relative error (dt w)^2/8-ish ~ 1e-3 of the kinetic energy.
    assert!(d1 < 5e-3, "relative energy error {d1} at dt = 1e-3");
    let ratio = d1 / d2;
    eprintln!("NVE relative energy error: {d1:.3e} at dt 1e-3, {d2:.3e} at dt 5e-4, ratio {ratio:.3}");
    assert!((3.0..5.5).contains(&ratio), "error ratio {ratio} for halving dt (expected ~4): {d1} {d2}");
}

#[test]
fn one_and_two_threads_give_identical_bits() {
    let p = SimParams {
        parallel_min_disks: 1,
        sort_interval: 200,
        ..SimParams::default()
    };
    let run = |threads: usize| {
        let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
        pool.install(|| {
            let s = pressed_1000();
            let drive = OscillatingDrive::from_angular_frequency(s.r_in, 0.15, 3.0, p.dt, 0).unwrap();
            let mut sim = Simulation::new(s, p.clone()).unwrap();
            sim.setup_forces().unwrap();
            drive.run(&mut sim, 2000).unwrap();
            sim.into_state()
        })
    };
    let (a, b) = (run(1), run(2));
    assert_same_bits(&a, &b);
    assert_eq!(
        bits(&a.xs().collect::<Vec<_>>()),
        bits(&b.xs().collect::<Vec<_>>()),
        "storage order must agree too"
    );
}

#[test]
fn resorting_and_rebuild_schedule_do_not_change_bits() {
    let go = |sort_interval: u64, skin: f64| {
        let p = SimParams {
            sort_interval,
            skin,
            ..SimParams::default()
        };
        let s = pressed_1000();
        let drive = OscillatingDrive::from_angular_frequency(s.r_in, 0.15, 3.0, p.dt, 0).unwrap();
        let mut sim = Simulation::new(s, p).unwrap();
        sim.setup_forces().unwrap();
        drive.run(&mut sim, 1000).unwrap();
        sim.into_state()
    };
    let a = go(0, 0.3);
    assert_same_bits(&a, &go(1, 0.3));
    assert_same_bits(&a, &go(50, 0.1));
}

#[test]
fn checkpoint_round_trip_resumes_bitwise() {
    let p = SimParams::default();
    let s = pressed_1000();
    let drive = OscillatingDrive::from_angular_frequency(s.r_in, 0.15, 3.0, p.dt, 0).unwrap();
    let mut sim = Simulation::new(s, p.clone()).unwrap();
    sim.setup_forces().unwrap();
    drive.run(&mut sim, 300).unwrap();
    let json = serde_json::to_string(sim.state()).unwrap();
    let restored: State = serde_json::from_str(&json).unwrap();
    assert_eq!(&restored, sim.state());
    drive.run(&mut sim, 300).unwrap();
    let mut resumed = Simulation::new(restored, p).unwrap();
    drive.run(&mut resumed, 300).unwrap();
    assert_same_bits(sim.state(), resumed.state());
}

#[test]
fn packing_is_jammed_and_fire_converges() {
    let (state, report) = packing_1000();
    let c = report.contacts;
    eprintln!("{report:?}");
    assert!((state.packing_fraction() - 0.88).abs() < 1e-12, "{}", state.packing_fraction());
    assert!(report.final_fire.max_force < 1e-9, "FIRE residual {}", report.final_fire.max_force);
    // Jammed: above isostatic after removing rattlers, a rigid contact network.
    assert!(c.mean_contacts_non_rattlers > 4.0 && c.mean_contacts_non_rattlers < 6.0, "{c:?}");
    assert!(c.isostaticity >= 1.0, "{c:?}");
    assert!(c.rattlers < c.disks / 20, "{c:?}");
    // The stored state really is in equilibrium: a fresh evaluation agrees.
    let mut sim = Simulation::new(state.clone(), SimParams::default()).unwrap();
    sim.setup_forces().unwrap();
    assert!(sim.state().max_force() < 1e-9);
    let again = contact_stats(&mut sim).unwrap();
    assert_eq!(again, c);
    let l = sim.wall_loads();
    assert!(l.inner.contacts > 0 && l.outer.contacts > 0 && l.inner.normal > 0.0 && l.outer.normal > 0.0);
}

#[test]
fn fire_minimizes_a_pressed_packing() {
    let mut sim = Simulation::new(pressed_1000(), SimParams::default()).unwrap();
    let u0 = sim.potential_energy().unwrap();
    let r = minimize(
        &mut sim,
        &FireParams {
            ftol: 1e-9,
            ..FireParams::default()
        },
    )
    .unwrap();
    assert!(r.converged() && r.max_force < 1e-9, "{r:?}");
    assert!(r.energy < u0);
    assert!(sim.state().vxs().all(|v| v == 0.0));
    // The energy criterion alone stops it too.
    let mut sim = Simulation::new(pressed_1000(), SimParams::default()).unwrap();
    let r = minimize(
        &mut sim,
        &FireParams {
            ftol: 0.0,
            etol: 1e-10,
            ..FireParams::default()
        },
    )
    .unwrap();
    assert_eq!(r.reason, kappa_sim::StopReason::EnergyTolerance, "{r:?}");
    assert!(r.energy < u0 && r.relative_energy_change < 1e-10);
}

#[test]
fn disk_crossing_a_wall_is_an_error_naming_it() {
    let s = State::at_rest(vec![4.6, 8.0], vec![0.0, 0.0], vec![0.5, 0.5], vec![1.0; 2], 4.0, 10.0).unwrap();
    let mut sim = Simulation::new(s, SimParams::default()).unwrap();
    let v = sim.state().velocity(0);
    sim.state_mut().set_velocity(0, [-1000.0, v[1]]);
    let mut err = None;
    for _ in 0..10 {
        if let Err(e) = sim.step(4.0, 0.0) {
            err = Some(e);
            break;
        }
    }
    match err {
        Some(SimError::WallCrossed { id: 1, wall: Wall::Inner, .. }) => {}
        other => panic!("expected the inner wall crossed by disk 1, got {other:?}"),
    }
    // And a state given with a disk beyond the outer wall is refused.
    let bad = State::at_rest(vec![4.6, 10.5], vec![0.0, 0.0], vec![0.5, 0.5], vec![1.0; 2], 4.0, 10.0);
    assert!(matches!(bad, Err(SimError::WallCrossed { id: 2, wall: Wall::Outer, .. })));
}

#[test]
fn bad_input_is_a_typed_error() {
    let at = |x: Vec<f64>, r: Vec<f64>, m: Vec<f64>, r_in: f64, r_out: f64| {
        let n = x.len();
        State::at_rest(x, vec![0.0; n], r, m, r_in, r_out)
    };
    assert_eq!(at(vec![], vec![], vec![], 4.0, 10.0), Err(SimError::NoDisks));
    assert!(matches!(
        at(vec![6.0], vec![-0.5], vec![1.0], 4.0, 10.0),
        Err(SimError::BadRadius { id: 1, .. })
    ));
    assert!(matches!(at(vec![6.0], vec![0.5], vec![0.0], 4.0, 10.0), Err(SimError::BadMass { id: 1, .. })));
    assert!(matches!(at(vec![6.0], vec![0.5], vec![1.0], 4.0, 4.0), Err(SimError::BadWalls { .. })));
    assert!(matches!(
        at(vec![f64::NAN], vec![0.5], vec![1.0], 4.0, 10.0),
        Err(SimError::NonFiniteDisk { id: 1, field: "x", .. })
    ));
    assert!(matches!(
        at(vec![6.0], vec![0.5], vec![1.0], f64::NAN, 10.0),
        Err(SimError::NonFinite { name: "r_in", .. })
    ));
    for phi in [0.0, -0.1, 0.91, 1.2, f64::NAN] {
        let r = prepare_packing(&PackingParams::new(10, phi, 1), &SimParams::default());
        assert!(matches!(r, Err(SimError::UnreachablePhi { .. })), "phi {phi}: {r:?}");
    }
    assert_eq!(
        prepare_packing(&PackingParams::new(0, 0.8, 1), &SimParams::default()).err(),
        Some(SimError::NoDisks)
    );
    // A time step beyond stability on the pressed packing.
    let r = Simulation::new(
        pressed_1000(),
        SimParams {
            dt: 0.05,
            ..SimParams::default()
        },
    );
    assert!(matches!(r, Err(SimError::UnstableTimeStep { .. })), "{r:?}");
    let r = Simulation::new(
        pressed_1000(),
        SimParams {
            kn: f64::NAN,
            ..SimParams::default()
        },
    );
    assert!(matches!(r, Err(SimError::NonFinite { name: "kn", .. })));
    let mut sim = Simulation::new(pressed_1000(), SimParams::default()).unwrap();
    assert!(matches!(sim.step(f64::NAN, 0.0), Err(SimError::NonFinite { name: "r_in", .. })));
    let r_in = sim.state().r_in;
    sim.step(r_in, 0.0).unwrap();
    let id = sim.state().id[17];
    let v = sim.state().velocity(17);
    sim.state_mut().set_velocity(17, [v[0], f64::NAN]);
    let e = sim.step(r_in, 0.0);
    assert!(matches!(e, Err(SimError::NonFiniteDisk { id: i, .. }) if i == id), "{e:?}");
    assert!(matches!(sim.step(100.0, 0.0), Err(SimError::BadWalls { .. })));
}

#[test]
fn default_time_step_is_a_fiftieth_of_the_contact_time() {
    let sim = Simulation::new(packing_1000().0.clone(), SimParams::default()).unwrap();
    let ct = kappa_sim::contact_time(&sim);
    eprintln!("{ct:?}");
    assert!(ct.contacts > 2000);
    assert!((ct.dt_default - ct.t_contact / 50.0).abs() < 1e-18);
    // The paper's dt = 1e-3 is of that order and stable; the limit is well above the default.
    assert!(ct.dt_default > 2e-4 && ct.dt_default < 5e-3, "{ct:?}");
    assert!(ct.dt_limit > 5.0 * ct.dt_default, "{ct:?}");
}

#[test]
fn drive_radius_follows_lammps_timing() {
    let d = OscillatingDrive::from_angular_frequency(4.0, 0.1, 2.5, 1e-3, 10).unwrap();
    assert_eq!(d.radius(10), 4.0);
    let period = 2.0 * std::f64::consts::PI / 2.5;
    let t = 7.0 * 1e-3;
    assert_eq!(d.radius(17), 4.0 - 0.1 * (2.0 * std::f64::consts::PI * t / period).sin());
    // One step of a simulation moves the wall to the value at the new step count.
    let s = State::at_rest(vec![6.0], vec![0.0], vec![0.5], vec![1.0], 4.0, 10.0).unwrap();
    let mut sim = Simulation::new(s, SimParams::default()).unwrap();
    let d = OscillatingDrive::from_angular_frequency(4.0, 0.1, 2.5, 1e-3, 0).unwrap();
    d.run(&mut sim, 3).unwrap();
    assert_eq!(sim.state().r_in, d.radius(3));
    assert_eq!(sim.state().step, 3);
}

#[test]
fn band_stress_is_compressive_and_the_virial_balances_the_walls() {
    let mut sim = Simulation::new(packing_1000().0.clone(), SimParams::default()).unwrap();
    sim.setup_forces().unwrap();
    let st = sim.state().clone();
    let edges: Vec<f64> = (0..=8).map(|k| st.r_in + (st.r_out - st.r_in) * k as f64 / 8.0).collect();
    let bands = kappa_sim::band_stress(&mut sim, &edges).unwrap();
    assert_eq!(bands.iter().map(|b| b.disks).sum::<usize>(), st.len());
    for b in &bands {
        assert!(b.sigma_rr < 0.0 && b.sigma_tt < 0.0, "{b:?}");
    }
    // Total virial trace equals sum over contacts of del . F: check the per-disk sum against the
    // pressure the walls feel, within the discreteness of the packing (loose).
    // Virial theorem at equilibrium: sum_i x_i . F_i = 0 splits into the contact virial and the
    // walls: sum tr W = r_out L_out - r_in L_in (L the normal loads).
    let w = kappa_sim::disk_virials(&mut sim).unwrap();
    let trace: f64 = w.xx.iter().zip(&w.yy).map(|(a, b)| a + b).sum();
    let l = sim.wall_loads();
    let walls = st.r_out * l.outer.normal - st.r_in * l.inner.normal;
    eprintln!("virial trace {trace:.6e} vs walls {walls:.6e}");
    assert!((trace - walls).abs() < 1e-8 * walls.abs(), "{trace} vs {walls}");
}

#[test]
fn fused_drive_loop_equals_single_steps_bitwise() {
    let p = SimParams {
        sort_interval: 100,
        ..SimParams::default()
    };
    let s = pressed_1000();
    let drive = OscillatingDrive::from_angular_frequency(s.r_in, 0.15, 3.0, p.dt, 0).unwrap();
    let mut a = Simulation::new(s.clone(), p.clone()).unwrap();
    a.setup_forces().unwrap();
    drive.run(&mut a, 700).unwrap();
    let mut b = Simulation::new(s, p).unwrap();
    b.setup_forces().unwrap();
    for _ in 0..700 {
        let next = b.state().step + 1;
        b.step(drive.radius(next), drive.radial_velocity(next)).unwrap();
    }
    assert_same_bits(a.state(), b.state());
    assert_eq!(a.state().r_in.to_bits(), b.state().r_in.to_bits());
}

#[test]
fn potential_energy_leaves_the_forces_alone_even_across_a_resort() {
    let p = SimParams {
        sort_interval: 1,
        ..SimParams::default()
    };
    let s = pressed_1000();
    let mut sim = Simulation::new(s, p).unwrap();
    sim.setup_forces().unwrap();
    let r_in = sim.state().r_in;
    for _ in 0..50 {
        sim.step(r_in, 0.0).unwrap();
    }
    let before = sim.state().sorted_by_id();
    // Editing the state invalidates the lists: the energy evaluation rebuilds and re-sorts.
    let st = sim.state_mut();
    for i in 0..st.len() {
        let [x, y] = st.position(i);
        st.set_position(i, [x * (1.0 + 1e-12), y]);
    }
    let before: Vec<_> = before.iter().map(|d| (d.id, d.fx, d.fy)).collect();
    let u = sim.potential_energy().unwrap();
    assert!(u > 0.0);
    let after = sim.state().sorted_by_id();
    for (a, b) in before.iter().zip(&after) {
        assert_eq!((a.0, a.1.to_bits(), a.2.to_bits()), (b.id, b.fx.to_bits(), b.fy.to_bits()));
    }
    assert!(sim.neighbor_stats().1 >= 2, "the test must cross a re-sort");
}

/// LAMMPS's numbers for a 200-disk pressed packing (`tests/data/lammps_golden.json`, made by
/// `examples/lammps_golden.rs` with Debian's `lmp`): step-0 forces and the state after 500
/// drive steps.
#[test]
fn matches_the_lammps_golden_file() {
    let text = std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/tests/data/lammps_golden.json")).unwrap();
    let g: golden::Golden = serde_json::from_str(&text).unwrap();
    let n = g.id.len();
    let state = State::from_arrays(
        g.id.clone(),
        g.x.clone(),
        g.y.clone(),
        vec![0.0; n],
        vec![0.0; n],
        g.radius.clone(),
        vec![1.0; n],
        g.r_in,
        g.r_out,
    )
    .unwrap();
    let params = SimParams {
        dt: g.dt,
        ..SimParams::default()
    };
    let mut sim = Simulation::new(state, params).unwrap();
    sim.setup_forces().unwrap();
    let ours = sim.state().sorted_by_id();
    let fmax = g.step0.iter().map(|r| r.fx.abs().max(r.fy.abs())).fold(0.0, f64::max);
    let df = ours
        .iter()
        .zip(&g.step0)
        .map(|(a, b)| {
            assert_eq!(a.id, b.id);
            (a.fx - b.fx).abs().max((a.fy - b.fy).abs())
        })
        .fold(0.0, f64::max);
    eprintln!("golden step 0: max |dF| = {df:.3e} of max |F| = {fmax:.3e}");
    assert!(df <= 1e-12 * fmax, "step-0 forces: {df} vs {fmax}");
    let drive = OscillatingDrive::from_angular_frequency(g.r_in, g.delta, g.omega, g.dt, 0).unwrap();
    drive.run(&mut sim, g.steps).unwrap();
    let ours = sim.state().sorted_by_id();
    let (mut dx, mut dv, mut df) = (0.0f64, 0.0f64, 0.0f64);
    for (a, b) in ours.iter().zip(&g.final_state) {
        assert_eq!(a.id, b.id);
        dx = dx.max((a.x - b.x).abs()).max((a.y - b.y).abs());
        dv = dv.max((a.vx - b.vx).abs()).max((a.vy - b.vy).abs());
        df = df.max((a.fx - b.fx).abs()).max((a.fy - b.fy).abs());
    }
    eprintln!("golden after {} steps: max |dx| = {dx:.3e}, |dv| = {dv:.3e}, |dF| = {df:.3e}", g.steps);
    assert!(dx < 1e-11 && dv < 1e-10, "dx {dx}, dv {dv}");
}

#[test]
fn geometric_and_lammps_wall_models_differ_by_a_few_percent() {
    let run = |model: WallModel| {
        let p = SimParams {
            wall_model: model,
            ..SimParams::default()
        };
        let s = pressed_1000();
        let drive = OscillatingDrive::from_angular_frequency(s.r_in, 0.05, 3.0, p.dt, 0).unwrap();
        let mut sim = Simulation::new(s, p).unwrap();
        sim.setup_forces().unwrap();
        let l0 = sim.wall_loads();
        drive.run(&mut sim, 500).unwrap();
        (l0, sim.wall_loads())
    };
    let (lam0, lam) = run(WallModel::Lammps);
    let (geo0, geo) = run(WallModel::Geometric);
    // At rest only the curvature differs: R_eff with +-r instead of +-2r, about 3% in force.
    for (a, b) in [(lam0.inner.normal, geo0.inner.normal), (lam0.outer.normal, geo0.outer.normal)] {
        let rel = (a - b).abs() / a;
        assert!(rel > 1e-4 && rel < 0.1, "relative difference {rel}");
    }
    assert!(lam.inner.contacts > 0 && geo.inner.contacts > 0);
    assert!(lam.inner.normal != geo.inner.normal);
}

#[test]
fn a_huge_nearly_empty_annulus_is_handled() {
    let s = State::at_rest(vec![4.6, 5.0e5], vec![0.0, 0.0], vec![0.5, 0.5], vec![1.0; 2], 4.0, 1.0e6).unwrap();
    let mut sim = Simulation::new(s, SimParams::default()).unwrap();
    sim.setup_forces().unwrap();
    assert!(sim.memory_bytes() < 1 << 20);
    assert!(sim.state().fx.iter().all(|&f| f == 0.0));
}

#[test]
fn packing_is_the_same_on_one_and_two_threads() {
    let p = SimParams {
        parallel_min_disks: 1,
        ..SimParams::default()
    };
    let make = |threads: usize| {
        let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
        pool.install(|| prepare_packing(&PackingParams::new(300, 0.86, 4), &p).unwrap())
    };
    let (a, ra) = make(1);
    let (b, rb) = make(2);
    assert_same_bits(&a, &b);
    // Debug text: the reports may hold NaN (an untracked energy change), which is never ==.
    assert_eq!(format!("{ra:?}"), format!("{rb:?}"));
}

/// FNV-1a over the bits of every disk's id, position, velocity and force, in id order (the
/// storage order is not part of the result), then the walls and the step count.
fn state_hash(s: &State) -> u64 {
    let mut h = 0xcbf2_9ce4_8422_2325u64;
    let mut eat = |w: u64| {
        for b in w.to_le_bytes() {
            h ^= u64::from(b);
            h = h.wrapping_mul(0x0100_0000_01b3);
        }
    };
    for d in s.sorted_by_id() {
        eat(d.id);
        for v in [d.x, d.y, d.vx, d.vy, d.fx, d.fy] {
            eat(v.to_bits());
        }
    }
    for v in [s.r_in, s.v_in, s.r_out] {
        eat(v.to_bits());
    }
    eat(s.step);
    h
}

/// FNV-1a of a list of words.
fn words_hash(words: &[u64]) -> u64 {
    let mut h = 0xcbf2_9ce4_8422_2325u64;
    for w in words {
        for b in w.to_le_bytes() {
            h ^= u64::from(b);
            h = h.wrapping_mul(0x0100_0000_01b3);
        }
    }
    h
}

/// The bits of a drive, FIRE minimizations (force and energy criteria) and a packing are
/// pinned: optimisations of the force pass, the neighbour lists or the kernels must leave every
/// one unchanged (a campaign in progress resumes with whatever code is current). The hashes were
/// computed with the code of commit 095afdb. The drive is the same for every variant; FIRE's
/// reductions and the energy run in storage order, which the re-sort schedule (interval, and the
/// skin through the rebuild times and the cell size) fixes, so those are pinned per variant.
#[test]
fn pinned_bits_of_drive_fire_and_packing() {
    const DRIVE: u64 = 0xcc62_2635_e23f_61bc;
    // (threads, parallel_min_disks, sort_interval, skin, hash of the energy, wall loads and FIRE results)
    let variants: [(usize, usize, u64, f64, u64); 6] = [
        (1, usize::MAX, 1000, 0.3, 0x1996_bf76_a81b_7b2c),
        (1, 1, 1000, 0.3, 0x1996_bf76_a81b_7b2c),
        (2, 1, 1000, 0.3, 0x1996_bf76_a81b_7b2c),
        (2, 1, 37, 0.3, 0x9a87_625a_1c68_6277),
        (1, usize::MAX, 1, 0.1, 0x0490_3758_4800_d114),
        (2, 1, 250, 0.6, 0x74bc_e8c5_cd0c_2ef8),
    ];
    let kernels: Vec<Kernel> = [Kernel::Portable, Kernel::Avx2, Kernel::Avx512]
        .into_iter()
        .filter(|k| k.is_supported())
        .collect();
    let mut failures = Vec::new();
    let runs = variants.iter().enumerate().flat_map(|(v, &t)| {
        // Every kernel on the default variant and on one more; the detected one elsewhere.
        let ks: Vec<Kernel> = if v == 0 || v == 4 { kernels.clone() } else { vec![Kernel::detect()] };
        // On one thread, also with several steps per sweep (from any number of disks).
        let sweeps: &[usize] = if t.0 == 1 { &[1, 6] } else { &[1] };
        // And with the rows of the pair sums padded (by default only in large windows).
        ks.into_iter()
            .flat_map(move |k| sweeps.iter().flat_map(move |&per_sweep| [false, true].map(|padded| (t, k, per_sweep, padded))))
    });
    let mut padded_runs = 0;
    for ((threads, parallel_min_disks, sort_interval, skin, expected), kernel, per_sweep, padded) in runs {
        let p = SimParams {
            parallel_min_disks,
            sort_interval,
            skin,
            ..SimParams::default()
        };
        let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
        let (drive, words, was_padded) = pool.install(|| {
            let s = pressed_1000();
            let drive = OscillatingDrive::from_angular_frequency(s.r_in, 0.15, 3.0, p.dt, 0).unwrap();
            let mut sim = Simulation::new(s, p.clone()).unwrap();
            sim.set_kernel(kernel).unwrap();
            sim.set_steps_per_sweep(per_sweep, 0).unwrap();
            if padded {
                sim.set_padded_rows_from(0);
            }
            sim.setup_forces().unwrap();
            drive.run(&mut sim, 2500).unwrap();
            let was_padded = sim.rows_padded();
            assert_eq!(sim.sweep_stats().sweeps > 0, per_sweep > 1, "{:?} sweeps", sim.sweep_stats());
            let drive = state_hash(sim.state());
            let u = sim.potential_energy().unwrap();
            let l = sim.wall_loads();
            let mut w: Vec<u64> = [u, l.inner.fx, l.inner.fy, l.inner.normal, l.outer.fx, l.outer.fy, l.outer.normal]
                .map(f64::to_bits)
                .to_vec();
            w.extend([u64::from(l.inner.contacts), u64::from(l.outer.contacts)]);
            let r = minimize(&mut sim, &FireParams::default()).unwrap();
            w.extend([
                state_hash(sim.state()),
                r.iterations,
                r.force_evaluations,
                r.energy.to_bits(),
                r.max_force.to_bits(),
            ]);
            let mut sim = Simulation::new(pressed_1000(), p.clone()).unwrap();
            sim.set_kernel(kernel).unwrap();
            if padded {
                sim.set_padded_rows_from(0);
            }
            let e = FireParams {
                ftol: 0.0,
                etol: 1e-12,
                ..FireParams::default()
            };
            let r = minimize(&mut sim, &e).unwrap();
            w.extend([state_hash(sim.state()), r.iterations, r.energy.to_bits(), r.relative_energy_change.to_bits()]);
            (drive, w, was_padded)
        });
        assert!(!was_padded || padded, "padded by default in a small window");
        padded_runs += usize::from(was_padded);
        let got = words_hash(&words);
        eprintln!(
            "({threads}, {parallel_min_disks}, {sort_interval}, {skin}) {kernel:?}, {per_sweep} per sweep, padded {was_padded}: drive {drive:#x}, rest {got:#x} {words:x?}"
        );
        if drive != DRIVE || got != expected {
            failures.push((threads, parallel_min_disks, sort_interval, skin, kernel, per_sweep, padded));
        }
    }
    assert!(failures.is_empty(), "bits changed for {failures:?}");
    // (Rows are padded where they have at least 4 entries on average, as all of these do.)
    assert!(padded_runs >= 10, "{padded_runs} padded runs");
}

/// A packing's bits are pinned too (hash of the state and of the report), on one and two threads.
#[test]
fn pinned_bits_of_a_packing() {
    const PACKING: u64 = 0xb91e_cf57_ea22_bf6c;
    for threads in [1, 2] {
        let p = SimParams {
            parallel_min_disks: 1,
            ..SimParams::default()
        };
        let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
        let (s, r) = pool.install(|| prepare_packing(&PackingParams::new(400, 0.88, 21), &p).unwrap());
        let f = &r.final_fire;
        let words = [
            state_hash(&s),
            r.fire_iterations,
            r.compression_steps as u64,
            f.iterations,
            f.force_evaluations,
            f.energy.to_bits(),
            f.max_force.to_bits(),
            r.contacts.pair_contacts as u64,
            r.contacts.rattlers as u64,
        ];
        let got = words_hash(&words);
        eprintln!("packing on {threads} thread(s): {got:#x} {words:x?}");
        assert_eq!(got, PACKING, "packing bits changed on {threads} thread(s)");
    }
}

/// A 2000-disk packing (seed 2) with its inner wall pushed out by Delta = 0.5 sqrt(N / 1e4) and
/// relaxed to max |F| < 1e-9.
fn inflated_2000() -> Simulation {
    let p = SimParams {
        parallel_min_disks: usize::MAX,
        ..SimParams::default()
    };
    let (s, _) = prepare_packing(&PackingParams::new(2000, 0.88, 2), &p).unwrap();
    let mut sim = Simulation::new(s, p).unwrap();
    let r0 = sim.state().r_in;
    sim.set_inner_wall(r0 + 0.5 * 0.2f64.sqrt(), 0.0).unwrap();
    // The same call as `fire_minimizes_a_pressed_packing`'s: one API, used twice.
    let r = minimize(
        &mut sim,
        &FireParams {
            ftol: 1e-9,
            ..FireParams::default()
        },
    )
    .unwrap();
    assert!(r.converged(), "{r:?}");
    sim
}

/// The forces' round-off estimate against the forces' actual response to moving every
/// coordinate by -1, 0 or +1 unit in the last place (at random): the largest change of a
/// disk's force is of the estimate's size.
#[test]
fn force_round_off_matches_one_ulp_perturbations() {
    let mut sim = inflated_2000();
    let estimate = sim.force_round_off().unwrap();
    assert!(estimate > 1e-12 && estimate < 1e-9, "{estimate:e}");
    sim.compute_forces(ForceMode::Conservative).unwrap();
    let by_id = |s: &State| {
        let mut v: Vec<(u64, f64, f64)> = (0..s.len()).map(|i| (s.id[i], s.fx[i], s.fy[i])).collect();
        v.sort_by_key(|t| t.0);
        v
    };
    let reference = by_id(sim.state());
    let mut rng = kappa_sim::rng::Rng::new(9);
    let mut largest = 0.0f64;
    for _ in 0..4 {
        let mut moved = Simulation::new(sim.state().clone(), sim.params().clone()).unwrap();
        let st = moved.state_mut();
        // Every x, then every y, by -1, 0 or +1 ulp.
        let mut nudge = |v: f64| {
            let u = rng.uniform();
            if u < 1.0 / 3.0 {
                v.next_down()
            } else if u < 2.0 / 3.0 {
                v
            } else {
                v.next_up()
            }
        };
        for axis in 0..2 {
            for i in 0..st.len() {
                let mut p = st.position(i);
                p[axis] = nudge(p[axis]);
                st.set_position(i, p);
            }
        }
        moved.compute_forces(ForceMode::Conservative).unwrap();
        for (a, b) in reference.iter().zip(by_id(moved.state())) {
            assert_eq!(a.0, b.0);
            largest = largest.max((a.1 - b.1).hypot(a.2 - b.2));
        }
    }
    let ratio = largest / estimate;
    eprintln!("largest change {largest:e}, estimate {estimate:e}, ratio {ratio:.2}");
    assert!((0.3..5.0).contains(&ratio), "largest change {largest:e}, estimate {estimate:e}");
}

/// With `round_off_factor`, FIRE stops at the forces' round-off instead of hovering there to
/// `max_iter` when ftol is out of reach; without it the same run ends at the cap.
#[test]
fn fire_stops_at_the_round_off_floor() {
    let mut sim = inflated_2000();
    let mut capped = sim.clone();
    let out_of_reach = FireParams {
        ftol: 1e-14,
        max_iter: 400_000,
        round_off_factor: 2.0,
        ..FireParams::default()
    };
    let r = minimize(&mut sim, &out_of_reach).unwrap();
    let floor = sim.force_round_off().unwrap();
    eprintln!("{r:?}, floor {floor:e}");
    assert_eq!(r.reason, StopReason::RoundOff, "{r:?}");
    assert!(
        r.converged() && r.iterations < 400_000 && r.iterations.is_multiple_of(kappa_sim::ROUND_OFF_CHECK),
        "{r:?}"
    );
    assert!(r.max_force < 2.0 * floor && r.max_force > 1e-14, "{r:?}, floor {floor:e}");
    let off = FireParams {
        round_off_factor: 0.0,
        max_iter: 20_000,
        ..out_of_reach
    };
    let r = minimize(&mut capped, &off).unwrap();
    assert_eq!(r.reason, StopReason::MaxIterations, "{r:?}");
}

/// With `plateau_checks`, FIRE stops on a plateau near the forces' round-off that its
/// round-off factor does not reach (0.1 of the round-off is out of reach), at a round-off
/// check, under `PLATEAU_WINDOW` times the round-off; without it the same run goes on to its
/// cap.
#[test]
fn fire_stops_on_a_plateau_near_the_round_off_floor() {
    let mut sim = inflated_2000();
    let mut capped = sim.clone();
    let plateau = FireParams {
        ftol: 1e-14,
        max_iter: 400_000,
        round_off_factor: 0.1,
        plateau_checks: 3,
        ..FireParams::default()
    };
    let r = minimize(&mut sim, &plateau).unwrap();
    let floor = sim.force_round_off().unwrap();
    eprintln!("{r:?}, floor {floor:e}");
    assert_eq!(r.reason, StopReason::Plateau, "{r:?}");
    assert!(
        r.converged() && r.iterations < 400_000 && r.iterations.is_multiple_of(kappa_sim::ROUND_OFF_CHECK),
        "{r:?}"
    );
    assert!(r.max_force < kappa_sim::PLATEAU_WINDOW * floor, "{r:?}, floor {floor:e}");
    let off = FireParams {
        plateau_checks: 0,
        max_iter: r.iterations + 5 * kappa_sim::ROUND_OFF_CHECK,
        ..plateau
    };
    let r = minimize(&mut capped, &off).unwrap();
    assert_eq!(r.reason, StopReason::MaxIterations, "{r:?}");
}
