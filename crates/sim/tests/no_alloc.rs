//! The step loop allocates nothing once its scratch has grown: a drive, FIRE iterations and
//! alternating evaluations with and without energy, on one thread and on two (one step per
//! sweep and several), counted by a
//! global allocator (this file is its own test binary, so nothing else runs under it).

use kappa_sim::{FireParams, ForceMode, OscillatingDrive, SimParams, Simulation, bench_packing, minimize};
use std::alloc::{GlobalAlloc, Layout, System};
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};

struct Counting;

static COUNTING: AtomicBool = AtomicBool::new(false);
static ALLOCATIONS: AtomicU64 = AtomicU64::new(0);

// SAFETY: forwards to the system allocator; only counts.
unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        if COUNTING.load(Ordering::Relaxed) {
            ALLOCATIONS.fetch_add(1, Ordering::Relaxed);
        }
        // SAFETY: the caller's contract is the system allocator's.
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        // SAFETY: as above.
        unsafe { System.dealloc(ptr, layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        if COUNTING.load(Ordering::Relaxed) {
            ALLOCATIONS.fetch_add(1, Ordering::Relaxed);
        }
        // SAFETY: as above.
        unsafe { System.realloc(ptr, layout, new_size) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

/// Allocations made by `f`.
fn allocations(f: impl FnOnce()) -> u64 {
    ALLOCATIONS.store(0, Ordering::SeqCst);
    COUNTING.store(true, Ordering::SeqCst);
    f();
    COUNTING.store(false, Ordering::SeqCst);
    ALLOCATIONS.load(Ordering::SeqCst)
}

#[test]
fn the_step_loop_does_not_allocate() {
    let packing = bench_packing(2000, 0.88).unwrap();
    // (One thread and two, one step per sweep and several, the rows of the sums padded as
    // in large windows and not.)
    let runs = [(1, usize::MAX, 1), (1, usize::MAX, 6), (2, 1, 1), (2, 1, 6)];
    for ((threads, parallel_min_disks, per_sweep), padded) in runs.into_iter().flat_map(|r| [(r, false), (r, true)]) {
        let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
        pool.install(|| {
            let p = SimParams {
                parallel_min_disks,
                sort_interval: 500,
                ..SimParams::default()
            };
            let mut sim = Simulation::new(packing.clone(), p.clone()).unwrap();
            sim.set_steps_per_sweep(per_sweep, 0).unwrap();
            if padded {
                sim.set_padded_rows_from(0);
            }
            sim.setup_forces().unwrap();
            let drive = OscillatingDrive::from_angular_frequency(sim.state().r_in, 0.3, 2.0, p.dt, 0).unwrap();
            let fire = FireParams {
                max_iter: 200,
                ..FireParams::default()
            };
            // Warm-up: the lists, windows and records reach their sizes (rebuilds and re-sorts
            // included), then the same work again is counted.
            let work = |sim: &mut Simulation| {
                let (builds, _) = sim.neighbor_stats();
                drive.run(sim, 3000).unwrap();
                for _ in 0..20 {
                    sim.compute_forces(ForceMode::Conservative).unwrap();
                    sim.compute_forces(ForceMode::Dynamic).unwrap();
                }
                minimize(sim, &fire).unwrap();
                sim.neighbor_stats().0 - builds
            };
            // (Twice: this packing's lists still reach new sizes in the first round.)
            work(&mut sim);
            work(&mut sim);
            let mut rebuilds = 0;
            let n = allocations(|| rebuilds = work(&mut sim));
            assert!(rebuilds >= 3, "the counted run rebuilt the lists {rebuilds} times");
            assert_eq!(sim.sweep_stats().sweeps > 0, per_sweep > 1, "{:?} sweeps", sim.sweep_stats());
            assert_eq!(sim.rows_padded(), padded);
            assert_eq!(n, 0, "{threads} thread(s), padded {padded}: {n} allocations in the step loop");
        });
    }
}
