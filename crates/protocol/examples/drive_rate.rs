//! The drive rate a task gets against `kappa bench`'s on the same packing and thread count:
//! a 10,000-disk packing at phi = 0.88, the paper's protocol (one training block of one cycle,
//! a measurement of three periods at omega = 6.34), its measurement timed from the driver's
//! events, driven in runs of steps (the default) and one step at a time, and the bench's drive
//! on the same packing; thread CPU seconds, medians over the repeats, ratios of one run.
//!
//! `cargo run --release -p kappa-protocol --example drive_rate -- [N] [REPEATS]`

use std::time::Instant;

use kappa_protocol::{Checkpoint, Phase, ProtocolParams, Stepping, TaskError, TaskEvent, TaskRunner, TaskSink, TaskSpec};
use kappa_sim::bench::thread_cpu_seconds;
use kappa_sim::{FireParams, Kernel, PackingParams, SimParams, Simulation, bench_state_with, default_time_step, prepare_packing};

/// Times the measurement: thread CPU and wall seconds from its start to the next phase.
#[derive(Default)]
struct MeasureClock {
    start: Option<(f64, Instant)>,
    cpu: f64,
    wall: f64,
}

impl TaskSink for MeasureClock {
    fn checkpoint(&mut self, _: &Checkpoint) -> Result<(), TaskError> {
        Ok(())
    }
    fn event(&mut self, e: TaskEvent) {
        if let TaskEvent::PhaseStarted { phase, .. } = e {
            if let Some((c0, t0)) = self.start.take() {
                self.cpu = thread_cpu_seconds() - c0;
                self.wall = t0.elapsed().as_secs_f64();
            }
            if phase == Phase::Measure {
                self.start = Some((thread_cpu_seconds(), Instant::now()));
            }
        }
    }
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

fn main() {
    let mut args = std::env::args().skip(1);
    let n: usize = args.next().and_then(|s| s.parse().ok()).unwrap_or(10_000);
    let repeats: usize = args.next().and_then(|s| s.parse().ok()).unwrap_or(3);
    let (packing, _) = prepare_packing(&PackingParams::new(n, 0.88, 0), &SimParams::default()).expect("packing");
    let mut sim = SimParams::default();
    sim.dt = default_time_step(&Simulation::new(packing.clone(), sim.clone()).expect("simulation"));
    let spec = TaskSpec {
        task_id: "drive-rate".into(),
        seed: 0,
        omega: 6.34,
        c_d: 43.6,
        sim: sim.clone(),
        protocol: ProtocolParams {
            inflate: 0.5,
            amplitude: 0.05,
            blocks: 1,
            train_cycles: 1,
            measure_cycles: 3,
            transient_cycles: 1,
            samples_per_period: 32,
            stationarity_snapshots: 1,
            ..ProtocolParams::default()
        },
        bands: 20,
        models: vec![kappa_analysis::ModelKind::Closed],
        eps: 0.5,
        fit_eps: false,
        free_deltas: false,
        fire: FireParams {
            ftol: 1e-9,
            ..FireParams::default()
        },
        checkpoint_every: 100_000,
    };
    let pool = rayon::ThreadPoolBuilder::new().num_threads(1).build().expect("pool");
    let (mut bench, mut runs, mut single) = (Vec::new(), Vec::new(), Vec::new());
    for _ in 0..repeats {
        let b = pool
            .install(|| bench_state_with(packing.clone(), sim.clone(), 2000, 1, Kernel::detect()))
            .expect("bench");
        bench.push(n as f64 * b.steps as f64 / b.cpu_seconds);
        for (stepping, out) in [(Stepping::default(), &mut runs), (Stepping::Single, &mut single)] {
            let mut clock = MeasureClock::default();
            let mut runner = TaskRunner::start(spec.clone(), packing.clone())
                .expect("task")
                .with_stepping(stepping)
                .expect("stepping");
            let steps = runner.timing().steps_per_period * u64::from(spec.protocol.measure_cycles);
            pool.install(|| runner.run(&mut clock)).expect("run");
            out.push(n as f64 * steps as f64 / clock.cpu);
            eprintln!("{stepping:?}: measurement {steps} steps, {:.3} s CPU, {:.3} s wall", clock.cpu, clock.wall);
        }
        eprintln!(
            "bench {:.4e}, runs {:.4e}, single {:.4e} particle-steps/s",
            bench.last().unwrap(),
            runs.last().unwrap(),
            single.last().unwrap()
        );
    }
    let ratio = |a: &[f64], b: &[f64]| median(a.iter().zip(b).map(|(x, y)| x / y).collect());
    println!(
        "N = {n}, 1 thread, {repeats} repeats, medians of particle-steps per CPU second: bench {:.4e}, task measurement in runs {:.4e} ({:.3} of the bench), one step at a time {:.4e} ({:.3}); runs / single {:.3}",
        median(bench.clone()),
        median(runs.clone()),
        ratio(&runs, &bench),
        median(single.clone()),
        ratio(&single, &bench),
        ratio(&runs, &single)
    );
}
