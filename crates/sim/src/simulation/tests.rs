//! Tests of the simulator's internals: the drift bound, sweeps of several steps, observed runs,
//! vector wall forces, windows of pair forces and the slabs' ranges.

use super::api::Simulation;
use super::slab::kick_range;
use crate::kernel::Kernel;
use crate::multistep::settings::SweepStats;
use crate::neighbor::{BLOCK, Entries};
use crate::params::{SimParams, WallModel};
use crate::state::State;
use crate::walls::WallLoads;

/// 6000 disks at random in an annulus (overlapping freely), random velocities, two masses.
fn jumble() -> State {
    let mut rng = crate::rng::Rng::new(5);
    let (r_in, r_out) = (4.0, 42.0);
    let (mut x, mut y, mut radius, mut mass) = (Vec::new(), Vec::new(), Vec::new(), Vec::new());
    while x.len() < 6000 {
        let (px, py) = ((2.0 * rng.uniform() - 1.0) * r_out, (2.0 * rng.uniform() - 1.0) * r_out);
        let d = px.hypot(py);
        if d > r_in + 0.8 && d < r_out - 0.8 {
            let big = rng.uniform() < 0.5;
            x.push(px);
            y.push(py);
            radius.push(if big { 0.7 } else { 0.5 });
            mass.push(if big { 1.96 } else { 1.0 });
        }
    }
    let mut s = State::at_rest(x, y, radius, mass, r_in, r_out).unwrap();
    for i in 0..s.len() {
        s.set_velocity(i, [(i % 7) as f64 * 0.01 - 0.03, (i % 5) as f64 * 0.01 - 0.02]);
    }
    s
}

/// The bound on the displacements takes the rebuild decisions of computing them every
/// step (the same builds at the same steps, the same bits), through single steps and the
/// fused drive, with a moving inner wall; and it leaves out most of the computations.
#[test]
fn the_drift_bound_keeps_every_rebuild_step() {
    let p = SimParams {
        dt: 2e-4,
        ..SimParams::default()
    };
    let wall = |s: u64| (4.0 + 0.3 * (s as f64 * 0.004).sin(), 0.3 * 0.004 / 2e-4 * (s as f64 * 0.004).cos());
    let mut sims = [false, true].map(|exact| {
        let mut sim = Simulation::new(jumble(), p.clone()).unwrap();
        sim.nl.exact_every_step = exact;
        sim.setup_forces().unwrap();
        sim
    });
    for s in 1..=400 {
        for sim in &mut sims {
            let (r, v) = wall(s);
            sim.step(r, v).unwrap();
        }
        assert_eq!(sims[0].nl.builds, sims[1].nl.builds, "step {s}");
    }
    for _ in 0..20 {
        for sim in &mut sims {
            sim.run_steps(37, wall).unwrap();
        }
        assert_eq!(sims[0].nl.builds, sims[1].nl.builds, "step {}", sims[0].state.step);
    }
    let bits = |sim: &Simulation| sim.state.pv.iter().flat_map(|d| d.0).map(f64::to_bits).collect::<Vec<_>>();
    assert_eq!(bits(&sims[0]), bits(&sims[1]));
    let [a, b] = [&sims[0].nl, &sims[1].nl];
    assert!(a.builds >= 10, "{} builds", a.builds);
    assert!(3 * a.checks < b.checks, "{} of {} checks", a.checks, b.checks);
}

/// Runs that advance several steps per sweep over the disks give the bits of single
/// steps: positions, velocities, forces, wall loads and the same builds, re-sorts and
/// checks, for 2 to 8 steps per sweep, on one thread and on two, two masses, a moving inner
/// wall (both wall models), runs of several lengths, every kernel; and so do sweeps that
/// cross a list check and are undone (the prediction that they will not, forced).
#[test]
fn sweeps_of_several_steps_are_single_steps() {
    let p = SimParams {
        dt: 2e-4,
        parallel_min_disks: usize::MAX,
        ..SimParams::default()
    };
    let wall = |s: u64| (4.0 + 0.3 * (s as f64 * 0.004).sin(), 0.3 * 0.004 / 2e-4 * (s as f64 * 0.004).cos());
    let kernels: Vec<Kernel> = [Kernel::Portable, Kernel::Avx2, Kernel::Avx512]
        .into_iter()
        .filter(|k| k.is_supported())
        .collect();
    let bits = |sim: &Simulation| {
        let st = &sim.state;
        let mut b: Vec<u64> = st.pv.iter().flat_map(|d| d.0).map(f64::to_bits).collect();
        b.extend(st.fx.iter().chain(&st.fy).map(|v| v.to_bits()));
        let l = sim.wall_loads();
        b.extend([l.inner.fx, l.inner.fy, l.outer.fx, l.outer.fy].map(f64::to_bits));
        b.extend([st.step, sim.nl.builds, sim.nl.sorts, sim.nl.checks]);
        b
    };
    // (On two threads: two slabs for single steps, the sweeps' steps split in halves of
    // the blocks or, with `rounds`, in rounds.)
    // (`late`: the second thread of a sweep starts when the first is done.)
    // (`middle`: the split's first middle block, which then goes up and back by turns,
    // instead of moving to balance the halves.)
    let run =
        |kernel: Kernel, model: WallModel, threads: usize, per_sweep: usize, forced: bool, early: bool, late: bool, rounds: bool, middle: Option<usize>| {
            let p = SimParams {
                wall_model: model,
                parallel_min_disks: if threads > 1 { 1 } else { usize::MAX },
                ..p.clone()
            };
            let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
            pool.install(|| {
                let mut sim = Simulation::new(jumble(), p).unwrap();
                sim.set_kernel(kernel).unwrap();
                sim.set_steps_per_sweep(per_sweep, 0).unwrap();
                sim.nl.predict_clear = forced;
                sim.nl.early_build = early;
                sim.nl.second_late = late;
                sim.nl.rounds_only = rounds;
                sim.nl.split_middle = middle;
                sim.setup_forces().unwrap();
                for steps in [700, 1, 2, 333, 900] {
                    sim.run_steps(steps, wall).unwrap();
                }
                sim
            })
        };
    let cases = kernels
        .iter()
        .map(|&k| (k, WallModel::Lammps))
        .chain([(Kernel::detect(), WallModel::Geometric)]);
    for (kernel, model) in cases {
        // Single steps with the sweeps' early builds (three runs are long enough), and
        // without: the same state.
        let single = run(kernel, model, 1, 1, false, true, false, false, None);
        let early_builds = 3;
        assert_eq!(
            single.sweep_stats(),
            SweepStats {
                early_builds,
                ..SweepStats::default()
            }
        );
        let plain = run(kernel, model, 1, 1, false, false, false, false, None);
        assert_eq!(plain.sweep_stats(), SweepStats::default());
        // (Disk by disk in id order: the lists were re-sorted at other steps.)
        let by_id = |sim: &Simulation| {
            let st = &sim.state;
            let mut disks: Vec<(u64, [u64; 6])> = (0..st.len())
                .map(|i| {
                    (
                        st.id[i],
                        [st.pv[i].0[0], st.pv[i].0[1], st.pv[i].0[2], st.pv[i].0[3], st.fx[i], st.fy[i]].map(f64::to_bits),
                    )
                })
                .collect();
            disks.sort_unstable();
            let l = sim.wall_loads();
            (disks, [l.inner.fx, l.inner.fy, l.outer.fx, l.outer.fy].map(f64::to_bits), st.step)
        };
        assert!(by_id(&plain) == by_id(&single), "{kernel:?}, {model:?}: the early builds changed bits");
        assert!(plain.nl.builds < single.nl.builds);
        assert!(
            single.nl.builds >= 8 && single.nl.sorts >= 2,
            "{} builds, {} sorts",
            single.nl.builds,
            single.nl.sorts
        );
        let both = [1, 2];
        let threads: &[usize] = if kernel == Kernel::detect() && model == WallModel::Lammps {
            &both
        } else {
            &both[..1]
        };
        // On two threads split and in rounds, also with the second thread late to start
        // (the first then takes the upper halves, or every round), and split at fixed
        // middles (6, 8 and 16 of 24 blocks, and 4 blocks up by turns).
        let variants = threads
            .iter()
            .flat_map(|&t| {
                [
                    (t, 2, false, false, false, None),
                    (t, 3, false, false, false, None),
                    (t, 4, false, false, false, None),
                    (t, 8, false, false, false, None),
                    (t, 4, true, false, false, None),
                    (t, 6, true, false, false, None),
                ]
            })
            .chain(threads.iter().filter(|&&t| t == 2).flat_map(|&t| {
                [
                    (t, 6, false, true, false, None),
                    (t, 3, true, true, false, None),
                    (t, 6, false, false, true, None),
                    (t, 4, true, false, true, None),
                    (t, 6, false, true, true, None),
                    (t, 6, false, false, false, Some(6)),
                    (t, 6, false, false, false, Some(16)),
                    (t, 2, false, false, false, Some(8)),
                ]
            }));
        for (threads, per_sweep, forced, late, rounds, middle) in variants {
            let sim = run(kernel, model, threads, per_sweep, forced, false, late, rounds, middle);
            let SweepStats {
                sweeps,
                steps,
                restarts,
                split_passes,
                ..
            } = sim.sweep_stats();
            assert_eq!(sim.sweep_stats().early_builds, early_builds);
            assert!(sweeps > 50, "{kernel:?} {per_sweep} per sweep: {sweeps} sweeps");
            // (On two threads most sweeps take more than the steps per sweep, split in
            // passes of half of them, or in rounds.)
            if threads == 2 && !forced {
                assert!(steps > sweeps * per_sweep as u64, "{steps} steps in {sweeps} sweeps");
            }
            if threads == 2 && !rounds {
                assert!(split_passes >= 2 * sweeps, "{split_passes} split passes in {sweeps} sweeps");
            } else {
                assert_eq!(split_passes, 0);
            }
            assert!(
                bits(&sim) == bits(&single),
                "{kernel:?}, {model:?}, {threads} thread(s), {per_sweep} steps per sweep, forced {forced}, late {late}, rounds {rounds}, middle {middle:?}: other bits"
            );
            if forced {
                assert!(restarts > 3, "{kernel:?}: {restarts} restarts");
            }
        }
    }
}

/// A run that observes each step's wall loads gives, step by step, the loads that single
/// steps leave (both walls, every field), and ends in their bits, on one thread and two,
/// with several steps per sweep asked for (an observed run takes one per sweep).
#[test]
fn observed_runs_report_each_steps_wall_loads_as_single_steps() {
    let wall = |s: u64| (4.0 + 0.3 * (s as f64 * 0.004).sin(), 0.3 * 0.004 / 2e-4 * (s as f64 * 0.004).cos());
    let key = |l: &WallLoads| [l.inner, l.outer].map(|w| (w.contacts, [w.fx, w.fy, w.normal].map(f64::to_bits)));
    let bits = |sim: &Simulation| {
        let st = &sim.state;
        let mut b: Vec<u64> = st.pv.iter().flat_map(|d| d.0).map(f64::to_bits).collect();
        b.extend(st.fx.iter().chain(&st.fy).map(|v| v.to_bits()));
        b.extend([st.step, sim.nl.builds]);
        b
    };
    for threads in [1, 2] {
        let p = SimParams {
            dt: 2e-4,
            parallel_min_disks: if threads > 1 { 1 } else { usize::MAX },
            ..SimParams::default()
        };
        let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
        pool.install(|| {
            let mut single = Simulation::new(jumble(), p.clone()).unwrap();
            single.setup_forces().unwrap();
            let mut expected = Vec::new();
            for s in 1..=600 {
                let (r, v) = wall(s);
                single.step(r, v).unwrap();
                expected.push((s, key(&single.wall_loads())));
            }
            let mut run = Simulation::new(jumble(), p).unwrap();
            run.set_steps_per_sweep(6, 0).unwrap();
            run.setup_forces().unwrap();
            let mut seen = Vec::new();
            for steps in [1, 299, 2, 298] {
                run.run_steps_observed(steps, wall, &mut |step, l| seen.push((step, key(l)))).unwrap();
            }
            assert!(expected.iter().any(|(_, k)| k[0].0 > 0), "the inner wall is touched");
            assert!(seen == expected, "{threads} thread(s): other loads");
            assert!(bits(&run) == bits(&single), "{threads} thread(s): other bits");
            assert_eq!(run.sweep_stats().sweeps, 0);
        });
    }
}

/// The AVX-512 wall forces (`crate::walls`) are the scalar loop's, bit for bit: the forces
/// and both walls' loads, for both wall models, with and without damping and the damping
/// limit, a moving inner wall, equal and unequal masses, candidates touching and apart;
/// and a disk across a wall is the scalar loop's error.
#[test]
fn vector_wall_forces_are_the_scalar_loops() {
    if !Kernel::Avx512.is_supported() {
        return;
    }
    let (r_in, r_out) = (4.0, 12.0);
    let mut rng = crate::rng::Rng::new(3);
    let (mut x, mut y, mut radius) = (Vec::new(), Vec::new(), Vec::new());
    for k in 0..150 {
        let a = k as f64 * 0.7;
        let r = if k % 2 == 0 { 0.5 } else { 0.7 };
        // Alternately by the inner and the outer wall, from 0.8 r inside the wall's reach
        // to 1.2 r (apart).
        let gap = r * (0.8 + 0.4 * rng.uniform());
        let d = if k % 4 < 2 { r_in + gap } else { r_out - gap };
        x.push(d * a.cos());
        y.push(d * a.sin());
        radius.push(r);
    }
    let n = x.len();
    for masses in [vec![1.37; n], (0..n).map(|k| [1.3, 0.77, 2.9][k % 3]).collect()] {
        let mut state = State::at_rest(x.clone(), y.clone(), radius.clone(), masses, r_in, r_out).unwrap();
        for i in 0..n {
            state.set_velocity(i, [rng.uniform() - 0.5, rng.uniform() - 0.5]);
        }
        for (model, limit_damping) in [(WallModel::Lammps, false), (WallModel::Geometric, false), (WallModel::Geometric, true)] {
            let p = SimParams {
                wall_model: model,
                limit_damping,
                dt: 1e-4,
                ..SimParams::default()
            };
            let run = |kernel: Kernel, damped: bool| {
                let mut sim = Simulation::new(state.clone(), p.clone()).unwrap();
                sim.set_kernel(kernel).unwrap();
                sim.set_inner_wall(r_in, 0.3).unwrap();
                if damped {
                    sim.setup_forces().unwrap();
                } else {
                    sim.compute_conservative(false).unwrap();
                }
                let l = sim.wall_loads();
                let loads = [l.inner, l.outer].map(|w| (w.contacts, [w.fx, w.fy, w.normal].map(f64::to_bits)));
                let f: Vec<u64> = sim.state.fx.iter().chain(&sim.state.fy).map(|v| v.to_bits()).collect();
                (loads, f)
            };
            for damped in [true, false] {
                let scalar = run(Kernel::Portable, damped);
                assert!(scalar.0[0].0 > 10 && scalar.0[1].0 > 10, "{:?}", scalar.0);
                assert_eq!(run(Kernel::Avx512, damped), scalar, "{model:?} limit {limit_damping} damped {damped}");
            }
        }
    }
    // A disk across the outer wall: the same error either way.
    let two = State::at_rest(vec![5.0, 11.9], vec![0.0, 0.0], vec![0.5; 2], vec![1.0; 2], r_in, r_out).unwrap();
    let errors: Vec<String> = [Kernel::Portable, Kernel::Avx512]
        .into_iter()
        .map(|k| {
            let mut sim = Simulation::new(two.clone(), SimParams::default()).unwrap();
            sim.set_kernel(k).unwrap();
            sim.state_mut().set_position(1, [12.1, 0.0]);
            format!("{:?}", sim.setup_forces().unwrap_err())
        })
        .collect();
    assert_eq!(errors[0], errors[1]);
    assert!(errors[0].contains("WallCrossed"), "{}", errors[0]);
}

/// Disks too far apart for any pair: the forces and the energy are zero, and a drive runs.
#[test]
fn a_state_without_pairs_has_zero_energy() {
    let x: Vec<f64> = (0..40).map(|k| 8.0 * ((k as f64) * 0.157).cos()).collect();
    let y: Vec<f64> = (0..40).map(|k| 8.0 * ((k as f64) * 0.157).sin()).collect();
    let state = State::at_rest(x, y, vec![0.1; 40], vec![1.0; 40], 2.0, 12.0).unwrap();
    let mut sim = Simulation::new(state, SimParams::default()).unwrap();
    assert_eq!(sim.nl.pairs, 0);
    assert_eq!(sim.potential_energy().unwrap(), 0.0);
    sim.setup_forces().unwrap();
    sim.run_steps(10, |_| (2.0, 0.0)).unwrap();
    assert!(sim.state.fx.iter().chain(&sim.state.fy).all(|&f| f == 0.0));
}

/// The windowed evaluation (pair forces computed block by block into a small ring, the
/// narrow entries) gives the bits of holding every pair force at once (wide entries), with
/// and without damping and energy, on one and two threads.
#[test]
fn windowed_pair_forces_match_the_whole_list() {
    let p = SimParams {
        parallel_min_disks: 1,
        dt: 2e-4,
        ..SimParams::default()
    };
    for threads in [1, 2] {
        let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
        pool.install(|| {
            let mut sim = Simulation::new(jumble(), p.clone()).unwrap();
            sim.set_padded_rows_from(0);
            sim.rebuild_neighbors();
            let whole = sim.nl.pair_a.len().div_ceil(BLOCK) * BLOCK;
            assert!(sim.nl.window < whole / 4, "window {} of {whole}", sim.nl.window);
            assert_ne!(sim.nl.ring_mask(), u32::MAX);
            let mut got = Vec::new();
            // Padded entries (as built), then unpadded narrow ones, then the whole list.
            for form in 0..3 {
                match form {
                    0 => assert!(matches!(sim.nl.entries(), Entries::Padded(_))),
                    1 => {
                        sim.nl.use_unpadded_entries();
                        assert!(matches!(sim.nl.entries(), Entries::Narrow(_)));
                    }
                    _ => {
                        sim.nl.use_whole_list();
                        assert_eq!(sim.nl.ring_mask(), u32::MAX);
                    }
                }
                sim.evaluate_contacts::<true, false>(None).unwrap();
                let damped = (sim.state.fx.clone(), sim.state.fy.clone());
                sim.evaluate_contacts::<false, true>(None).unwrap();
                let elastic = (sim.state.fx.clone(), sim.state.fy.clone(), sim.pair_energy);
                got.push((damped, elastic));
            }
            let bits = |v: &[f64]| v.iter().map(|f| f.to_bits()).collect::<Vec<_>>();
            let (d0, e0) = &got[0];
            assert!(d0.0.iter().any(|&f| f != 0.0));
            assert!(e0.2 > 0.0);
            for (d1, e1) in &got[1..] {
                assert_eq!(bits(&d0.0), bits(&d1.0));
                assert_eq!(bits(&d0.1), bits(&d1.1));
                assert_eq!(bits(&e0.0), bits(&e1.0));
                assert_eq!(bits(&e0.1), bits(&e1.1));
                assert_eq!(e0.2.to_bits(), e1.2.to_bits());
            }
        });
    }
}

/// A slab advances during the pass only disks that no other slab's pairs read: for 2 to 5
/// slabs of a jumbled state (and of it re-sorted), the disks read by the pairs each slab
/// computes (as `fused_slab` does, padding included) are outside every other slab's
/// [`kick_range`], and once sorted the ranges leave out little.
#[test]
fn kick_ranges_avoid_every_record_another_slab_reads() {
    for sort_interval in [0, 1] {
        let p = SimParams {
            sort_interval,
            dt: 2e-4,
            ..SimParams::default()
        };
        let sim = Simulation::new(jumble(), p).unwrap();
        let (nl, n) = (&sim.nl, sim.state.len());
        let np = nl.pair_a.len();
        for slabs in 2..=5 {
            let slab_disks = nl.blocks.len().div_ceil(slabs) * BLOCK;
            let mut kept = 0;
            for s in 0..slabs {
                let slab = (s * slab_disks).min(n)..((s + 1) * slab_disks).min(n);
                let mine = &nl.blocks[slab.start / BLOCK..slab.end.div_ceil(BLOCK)];
                let Some(lo) = mine.iter().filter(|b| b[1] > b[0]).map(|b| b[0] as usize).min() else {
                    continue;
                };
                let hi = mine.iter().map(|b| b[1] as usize).max().unwrap();
                let pairs = lo / BLOCK * BLOCK..(hi.div_ceil(BLOCK) * BLOCK).min(np);
                for t in (0..slabs).filter(|&t| t != s) {
                    let kick = kick_range(nl, n, slab_disks, slabs, t);
                    for k in pairs.clone() {
                        for d in [nl.pair_a[k] as usize, nl.pair_b[k] as usize] {
                            assert!(!kick.contains(&d), "{slabs} slabs: slab {s} reads disk {d} that slab {t} advances ({kick:?})");
                        }
                    }
                }
            }
            for t in 0..slabs {
                kept += kick_range(nl, n, slab_disks, slabs, t).len();
            }
            // (Unsorted, a disk's partners are anywhere in storage and little is kept.)
            if sort_interval > 0 {
                assert!(kept > n * 2 / 3, "{slabs} slabs advance only {kept} of {n} disks in the pass");
            }
        }
    }
}
