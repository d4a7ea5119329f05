//! The moduli measurement against the analytic triangular crystal, and its behaviour on an
//! amorphous packing.

use kappa_moduli::cell::CellGrid;
use kappa_moduli::periodic::{Evaluation, PeriodicDisks};
use kappa_moduli::{MeasureParams, TriangularCrystal, affine_moduli, affine_response, measure_moduli, measure_moduli_with_kernel, random_packing};
use kappa_sim::Kernel;

fn rel(a: f64, b: f64) -> f64 {
    (a - b).abs() / b.abs()
}

/// Triangular crystals of 144 disks of radius 0.5 at three compressions.
fn compressed_crystals() -> impl Iterator<Item = TriangularCrystal> {
    [0.995, 0.98, 0.95].into_iter().map(|spacing| TriangularCrystal {
        radius: 0.5,
        spacing,
        nx: 12,
        ny: 12,
        kn: 2e4,
    })
}

#[test]
fn compressed_triangular_crystal_matches_the_analytic_moduli() {
    for crystal in compressed_crystals() {
        let spacing = crystal.spacing;
        let expected = crystal.analytic_moduli();
        let mut disks = crystal.disks().unwrap();
        let got = measure_moduli(&mut disks, &MeasureParams::default()).unwrap();
        println!(
            "a = {spacing}: lambda {:.9} vs {:.9}, mu {:.9} vs {:.9}, P {:.9} vs {:.9}, c_d {:.9} vs {:.9}",
            got.lambda, expected.lambda, got.mu, expected.mu, got.pressure, expected.pressure, got.c_d, expected.c_d
        );
        // Central differences at strain 1e-5 leave an O(1e-7) relative error from the
        // anharmonic terms; the relaxation residual 1e-9 adds less than that.
        assert!(rel(got.lambda, expected.lambda) < 1e-6, "lambda");
        assert!(rel(got.mu, expected.mu) < 1e-6, "mu");
        assert!(rel(got.pressure, expected.pressure) < 1e-9, "pressure");
        assert!(rel(got.c_d, expected.c_d) < 1e-6, "c_d");
        // The pressure terms matter: without them mu would be off by 3F/a relative to F'.
        let no_prestress = 3f64.sqrt() / 4.0 * 1.5 * 2e4 * (0.25f64).sqrt() * (1.0 - spacing).sqrt();
        assert!(rel(got.mu, no_prestress) > 1e-3, "the test distinguishes the pre-stress correction");
    }
}

#[test]
fn amorphous_packing_is_softer_in_shear_than_affine_and_nearly_isotropic() {
    let mut disks = random_packing(400, 0.88, (0.5, 0.7), 2e4, 11).unwrap();
    let params = MeasureParams::default();
    let m = measure_moduli(&mut disks, &params).unwrap();
    println!("{m:?}");
    assert!(m.pressure > 0.0 && m.mu > 0.0 && m.lambda > 0.0);
    // Jammed packings near isostaticity have mu << K (Ohern et al. 2003); above jamming at
    // phi = 0.88 the ratio is still well below 1.
    assert!(m.mu < 0.5 * m.bulk, "mu {} K {}", m.mu, m.bulk);
    assert!(m.shear_anisotropy < 0.5, "finite-size anisotropy {}", m.shear_anisotropy);
}

#[test]
fn bad_parameters_are_rejected() {
    assert!(random_packing(1, 0.88, (0.5, 0.7), 2e4, 1).is_err());
    assert!(random_packing(100, 0.99, (0.5, 0.7), 2e4, 1).is_err());
    assert!(random_packing(100, 0.88, (0.0, 0.7), 2e4, 1).is_err());
    let crystal = TriangularCrystal {
        radius: 0.5,
        spacing: 0.98,
        nx: 12,
        ny: 11,
        kn: 2e4,
    };
    assert!(crystal.disks().is_err());
    let mut disks = TriangularCrystal {
        radius: 0.5,
        spacing: 0.98,
        nx: 12,
        ny: 12,
        kn: 2e4,
    }
    .disks()
    .unwrap();
    let params = MeasureParams {
        strain: 0.5,
        ..MeasureParams::default()
    };
    assert!(measure_moduli(&mut disks, &params).is_err());
    let mut tiny = TriangularCrystal {
        radius: 0.5,
        spacing: 0.98,
        nx: 2,
        ny: 2,
        kn: 2e4,
    }
    .disks()
    .unwrap();
    assert!(matches!(
        measure_moduli(&mut tiny, &MeasureParams::default()),
        Err(kappa_moduli::ModuliError::BoxTooSmall { .. })
    ));
}

/// The box the paper sweep measures for its seed 0 (2000 disks at phi = 0.88, the seed stream
/// of `kappa_sweep::resolve`) rearranges under one sign of the default strain 1e-5: measured at
/// that strain alone it gave mu = -322 and a shear anisotropy of 2.9 (c_d 19% low). The
/// measurement must detect it and measure at a smaller strain.
#[test]
fn a_box_that_rearranges_under_the_default_strain_is_measured_at_a_smaller_one() {
    let mut disks = random_packing(2000, 0.88, (0.5, 0.7), 2e4, 0x4d4f_4455_4c49_0000).unwrap();
    let m = measure_moduli(&mut disks, &MeasureParams::default()).unwrap();
    println!("seed-0 box: {m:?}");
    assert!(m.mu > 0.0, "mu = {}", m.mu);
    assert!(m.shear_anisotropy < 0.5, "shear anisotropy {}", m.shear_anisotropy);
    assert!(m.mu / m.bulk > 0.05 && m.mu / m.bulk < 0.3, "mu / K = {}", m.mu / m.bulk);
}

/// Two boxes' relaxed and affine moduli as measured at 838fd00, before the pair forces were
/// computed in SIMD lanes and FIRE's sums fused: `(n, seed, [lambda, mu, c_d, pressure,
/// shear anisotropy], [affine lambda, affine mu])`, as bits.
const MODULI_BEFORE_THE_LANES: [(usize, u64, [u64; 5], [u64; 2]); 2] = [
    (
        400,
        11,
        [
            0x4091ccf65340ed41,
            0x40660df18bec01ba,
            0x4046329319efaf89,
            0x4042cb84a02805a2,
            0x3fc40c0f8029f816,
        ],
        [0x4088af5bfaf095d6, 0x40865f89fbcb2d36],
    ),
    (
        300,
        5,
        [
            0x4090bcdb4ab6cbbc,
            0x4065487d62ffea0e,
            0x4045976bb67dea53,
            0x403f4090bf443614,
            0x3fd93cbc54eb9404,
        ],
        [0x40870f9b81f70928, 0x4085258f526cd7f4],
    ),
];

/// Stored moduli must stay reproducible (`kappa moduli --add-affine` re-measures and refuses a
/// drift): a whole measurement gives the bits it gave before the lanes, with every pair
/// kernel, the portable one forced whatever the CPU (a kernel it lacks falls back to it).
#[test]
fn a_measurement_gives_the_moduli_bits_of_before_the_lanes_with_every_pair_kernel() {
    for (n, seed, relaxed, affine) in MODULI_BEFORE_THE_LANES {
        for kernel in [Kernel::Portable, Kernel::Avx2, Kernel::Avx512] {
            let mut disks = random_packing(n, 0.88, (0.5, 0.7), 2e4, seed).unwrap();
            let m = measure_moduli_with_kernel(&mut disks, &MeasureParams::default(), kernel).unwrap();
            let a = affine_moduli(&disks).unwrap();
            let got = [m.lambda, m.mu, m.c_d, m.pressure, m.shear_anisotropy].map(f64::to_bits);
            assert_eq!(got, relaxed, "{n} disks, seed {seed}, {kernel:?} (available: {})", kernel.is_supported());
            assert_eq!([a.lambda, a.mu].map(f64::to_bits), affine, "{n} disks, seed {seed}, {kernel:?}: affine");
        }
    }
}

#[test]
fn affine_moduli_of_the_triangular_crystal_equal_its_analytic_and_relaxed_moduli() {
    for crystal in compressed_crystals() {
        let expected = crystal.analytic_moduli();
        let mut disks = crystal.disks().unwrap();
        let affine = affine_moduli(&disks).unwrap();
        // Every site is a centre of inversion: nothing relaxes, and the Born sums are the
        // analytic lattice sums, to round-off.
        assert!(rel(affine.lambda, expected.lambda) < 1e-12, "lambda {} vs {}", affine.lambda, expected.lambda);
        assert!(rel(affine.mu, expected.mu) < 1e-12, "mu {} vs {}", affine.mu, expected.mu);
        assert!(rel(affine.c_d, expected.c_d) < 1e-12, "c_d");
        assert!(rel(affine.pressure, expected.pressure) < 1e-12, "pressure");
        assert!(affine.shear_anisotropy < 1e-12);
        // The strain-and-relax measurement agrees to its own truncation error (see above).
        let relaxed = measure_moduli(&mut disks, &MeasureParams::default()).unwrap();
        assert!(rel(relaxed.c_d, affine.c_d) < 1e-6, "relaxed {} affine {}", relaxed.c_d, affine.c_d);
        assert!(rel(relaxed.mu, affine.mu) < 1e-6, "relaxed {} affine {}", relaxed.mu, affine.mu);
    }
}

/// The virial stress of `disks` strained by `e` along a mode, without relaxing.
fn affinely_strained_stress(disks: &PeriodicDisks, e: f64, mode: (f64, f64, f64)) -> kappa_moduli::periodic::Stress {
    let mut strained = disks.clone();
    strained.deform(e * mode.0, e * mode.1, e * mode.2);
    let mut ev = Evaluation::default();
    strained.evaluate(&mut CellGrid::default(), &mut ev).unwrap();
    ev.stress
}

#[test]
fn affine_response_of_an_amorphous_box_equals_a_finite_difference_affine_strain() {
    let mut disks = random_packing(400, 0.88, (0.5, 0.7), 2e4, 11).unwrap();
    measure_moduli(&mut disks, &MeasureParams::default()).unwrap();
    let e = 1e-7;
    for mode in [(1.0, 0.0, 1.0), (0.0, 1.0, 0.0), (1.0, 0.0, -1.0), (0.3, -0.7, 0.2)] {
        let born = affine_response(&disks, mode.0, mode.1, mode.2).unwrap();
        let plus = affinely_strained_stress(&disks, e, mode);
        let minus = affinely_strained_stress(&disks, -e, mode);
        let fd = [
            (plus.xx - minus.xx) / (2.0 * e),
            (plus.yy - minus.yy) / (2.0 * e),
            (plus.xy - minus.xy) / (2.0 * e),
        ];
        let scale = born.xx.abs().max(born.yy.abs()).max(born.xy.abs());
        for (got, want) in [born.xx, born.yy, born.xy].into_iter().zip(fd) {
            assert!(
                (got - want).abs() < 1e-6 * scale,
                "mode {mode:?}: Born {got} vs finite difference {want} (scale {scale})"
            );
        }
    }
}

#[test]
fn affine_moduli_of_an_amorphous_packing_exceed_the_relaxed_ones() {
    let mut disks = random_packing(400, 0.88, (0.5, 0.7), 2e4, 11).unwrap();
    let relaxed = measure_moduli(&mut disks, &MeasureParams::default()).unwrap();
    let affine = affine_moduli(&disks).unwrap();
    println!(
        "affine / relaxed: c_d {:.4}, mu {:.4}, K {:.4}",
        affine.c_d / relaxed.c_d,
        affine.mu / relaxed.mu,
        affine.bulk / relaxed.bulk
    );
    assert_eq!(affine.pressure.to_bits(), relaxed.pressure.to_bits(), "the same reference state");
    assert!(affine.mu > relaxed.mu && affine.bulk > relaxed.bulk && affine.c_d > relaxed.c_d);
    // Non-affine relaxation softens shear far more than compression in a jammed packing.
    assert!(affine.mu / relaxed.mu > affine.bulk / relaxed.bulk);
}

// kappa-moduli keeps its own cell grid and FIRE beside kappa-sim's (see the module docs of
// `cell` and `fire`); the tests below hold each stated difference, and that the two FIREs agree
// where both apply.

/// Two disks of radius 0.5 at x = 0.2 and x = 9.9 (y = 5): 9.7 apart directly, 0.3 apart
/// through the periodic boundary of a 10 x 10 box.
const ACROSS_THE_BOUNDARY: [(f64, f64); 2] = [(0.2, 5.0), (9.9, 5.0)];

#[test]
fn the_box_grid_pairs_disks_across_the_periodic_boundary_where_the_annulus_list_sees_none() {
    let (x, y): (Vec<f64>, Vec<f64>) = ACROSS_THE_BOUNDARY.into_iter().unzip();
    // A sheared box: the tilt moves the images in x but not across the x faces.
    let cell = kappa_moduli::periodic::PeriodicBox { lx: 10.0, ly: 10.0, xy: 1.5 };
    let disks = PeriodicDisks {
        cell,
        x: x.clone(),
        y: y.clone(),
        radius: vec![0.5; 2],
        kn: 2e4,
    };
    let mut grid = CellGrid::default();
    assert_eq!(
        grid.near_pairs(&disks, 1.0).unwrap().pairs().collect::<Vec<_>>(),
        [[0, 1]],
        "the minimum image is listed"
    );
    let mut ev = Evaluation::default();
    disks.evaluate(&mut grid, &mut ev).unwrap();
    assert_eq!(ev.contacts, [1, 1]);
    assert!(ev.energy > 0.0);

    // kappa-sim's list is the annulus's: the same two disks between walls far from them do not
    // touch, so it cannot stand in for the box's grid.
    let (x, y) = (x.iter().map(|x| x + 5.0).collect(), y.iter().map(|y| y + 5.0).collect());
    let state = kappa_sim::state::State::at_rest(x, y, vec![0.5; 2], vec![1.0; 2], 1.0, 20.0).unwrap();
    let mut sim = kappa_sim::Simulation::new(state, kappa_sim::SimParams::default()).unwrap();
    sim.setup_forces().unwrap();
    assert_eq!(sim.potential_energy().unwrap(), 0.0);
    assert_eq!(sim.state().max_force(), 0.0);
}

#[test]
fn both_fires_remove_the_overlap_of_an_isolated_pair() {
    // Radii 0.5 and 0.7 at 1.1 apart: an overlap of 0.1, far from any wall or image.
    let (radius, separation) = (vec![0.5, 0.7], 1.1);
    let contact = 1.2;
    let tolerance = 1e-10;

    let cell = kappa_moduli::periodic::PeriodicBox { lx: 20.0, ly: 20.0, xy: 0.0 };
    let mut disks = PeriodicDisks {
        cell,
        x: vec![9.0, 9.0 + separation],
        y: vec![10.0; 2],
        radius: radius.clone(),
        kn: 2e4,
    };
    let params = kappa_moduli::fire::FireParams::for_stiffness(tolerance, 1_000_000, 2e4);
    let (mut grid, mut ev) = (CellGrid::default(), Evaluation::default());
    let report = kappa_moduli::fire::minimize(&mut disks, &params, &mut grid, &mut ev).unwrap();
    assert!(report.converged, "{report:?}");
    let in_box = cell.minimum_image(disks.x[1] - disks.x[0], disks.y[1] - disks.y[0]);

    let state = kappa_sim::state::State::at_rest(vec![10.0, 10.0 + separation], vec![0.0; 2], radius, vec![1.0; 2], 1.0, 30.0).unwrap();
    let mut sim = kappa_sim::Simulation::new(state, kappa_sim::SimParams::default()).unwrap();
    let fire = kappa_sim::FireParams {
        ftol: tolerance,
        ..Default::default()
    };
    let sim_report = kappa_sim::minimize(&mut sim, &fire).unwrap();
    assert!(sim_report.converged(), "{sim_report:?}");
    let s = sim.state();
    let in_annulus = (s.x(1) - s.x(0), s.y(1) - s.y(0));

    // Both end with the forces below the tolerance, so with an overlap of at most
    // (F / (K_n sqrt(R_eff)))^(2/3), about 1e-9 here.
    for (what, (dx, dy)) in [("box", in_box), ("annulus", in_annulus)] {
        let d = dx.hypot(dy);
        assert!(d > contact - 1e-8, "{what}: the pair is still {d} apart, overlapping by {}", contact - d);
    }
}
