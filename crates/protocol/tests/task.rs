//! One task end to end on a small packing, and resume from every checkpoint giving the same
//! bits as an uninterrupted run.

use kappa_protocol::{Checkpoint, ProtocolParams, Stepping, TaskEnd, TaskError, TaskRunner, TaskSink, TaskSpec};
use kappa_sim::{FireParams, PackingParams, SimParams, Simulation, State, default_time_step, prepare_packing};

fn packing() -> State {
    let (state, _) = prepare_packing(&PackingParams::new(300, 0.88, 7), &SimParams::default()).unwrap();
    state
}

fn spec(state: &State) -> TaskSpec {
    let mut sim = SimParams::default();
    sim.dt = default_time_step(&Simulation::new(state.clone(), sim.clone()).unwrap());
    TaskSpec {
        task_id: "test-task".into(),
        seed: 7,
        omega: 3.0,
        c_d: 40.0,
        sim,
        protocol: ProtocolParams {
            inflate: 0.3,
            amplitude: 0.02,
            blocks: 2,
            train_cycles: 2,
            measure_cycles: 3,
            transient_cycles: 1,
            samples_per_period: 16,
            stationarity_snapshots: 2,
            ..ProtocolParams::default()
        },
        bands: 6,
        models: vec![kappa_analysis::ModelKind::Exact, kappa_analysis::ModelKind::Closed],
        eps: 0.5,
        fit_eps: false,
        free_deltas: false,
        fire: FireParams {
            ftol: 1e-9,
            ..FireParams::default()
        },
        checkpoint_every: 500,
    }
}

/// Keeps every checkpoint; asks to stop after `stop_after` of them.
struct Recorder {
    checkpoints: Vec<Vec<u8>>,
    stop_after: Option<usize>,
}

impl TaskSink for Recorder {
    fn checkpoint(&mut self, c: &Checkpoint) -> Result<(), TaskError> {
        self.checkpoints.push(c.to_bytes());
        Ok(())
    }
    fn event(&mut self, e: kappa_protocol::TaskEvent) {
        if std::env::var_os("KAPPA_TRACE").is_some() {
            eprintln!("{:?} {e:?}", std::time::Instant::now());
        }
    }
    fn stop_requested(&self) -> bool {
        self.stop_after.is_some_and(|n| self.checkpoints.len() >= n)
    }
}

fn finished(end: TaskEnd) -> kappa_protocol::TaskResult {
    match end {
        TaskEnd::Finished(r) => *r,
        TaskEnd::Interrupted => panic!("interrupted"),
    }
}

#[test]
fn a_small_task_runs_end_to_end_and_resumes_bit_for_bit() {
    let state = packing();
    let spec = spec(&state);
    let mut all = Recorder {
        checkpoints: Vec::new(),
        stop_after: None,
    };
    let mut runner = TaskRunner::start(spec.clone(), state.clone()).unwrap();
    let result = finished(runner.run(&mut all).unwrap());
    println!("flags {:?}", result.flags);
    println!(
        "dt {} spp {} training {:?}",
        result.dt,
        result.steps_per_period,
        result.training.iter().map(|t| t.max_displacement).collect::<Vec<_>>()
    );
    println!("stationarity {:?}", result.stationarity.iter().map(|s| s.max_distance).collect::<Vec<_>>());
    println!("ratios 2w {} az {}", result.harmonic_ratio, result.azimuthal_ratio);
    for f in &result.fits {
        println!(
            "fit {} kappa {} +- {} gamma0 {} +- {} chi2/dof {} {:?}",
            f.model, f.kappa, f.kappa_err, f.gamma0, f.gamma0_err, f.chi2_dof, f.notes
        );
    }
    assert_eq!(result.outcome, kappa_protocol::Outcome::Completed);
    assert_eq!(result.training.len(), 2);
    assert_eq!(result.stationarity.len(), 2);
    assert_eq!(result.periods.len(), 2, "analysed periods");
    let profiles = result.profiles.as_ref().unwrap();
    assert_eq!(profiles.chi.len(), 6);
    assert_eq!(profiles.samples, 2 * 16);
    // The drive pulls the wall inward first: the innermost band moves with f < 0.
    assert!(profiles.radial.f[0] < 0.0, "f(chi_in) = {}", profiles.radial.f[0]);
    assert!((result.steps_per_period as f64 * result.dt - 2.0 * std::f64::consts::PI / result.omega_phys).abs() < 1e-9);
    assert!(result.dt <= spec.sim.dt);
    assert_eq!(result.fits.len(), 2);
    let n_ckpt = all.checkpoints.len();
    assert!(n_ckpt > 8, "phase boundaries and in-drive checkpoints: {n_ckpt}");
    let reference = postcard::to_stdvec(&result).unwrap();
    // Resume from a spread of checkpoints (first, middle ones, last) through a fresh runner.
    let picks = [0, 1, n_ckpt / 3, n_ckpt / 2, n_ckpt - 2, n_ckpt - 1];
    for &k in &picks {
        let ckpt = Checkpoint::from_bytes(&all.checkpoints[k]).unwrap();
        let mut resumed = TaskRunner::resume(&spec, ckpt).unwrap();
        let mut sink = Recorder {
            checkpoints: Vec::new(),
            stop_after: None,
        };
        let again = finished(resumed.run(&mut sink).unwrap());
        assert_eq!(postcard::to_stdvec(&again).unwrap(), reference, "resumed from checkpoint {k} of {n_ckpt}");
    }
    // A stop request ends the run at a checkpoint; resuming from it completes identically.
    let mut stopper = Recorder {
        checkpoints: Vec::new(),
        stop_after: Some(4),
    };
    let mut runner = TaskRunner::start(spec.clone(), state).unwrap();
    let mut end = runner.run(&mut stopper).unwrap();
    let mut rounds = 0;
    while end == TaskEnd::Interrupted {
        rounds += 1;
        let last = Checkpoint::from_bytes(stopper.checkpoints.last().unwrap()).unwrap();
        stopper.stop_after = Some(stopper.checkpoints.len() + 5);
        let mut r = TaskRunner::resume(&spec, last).unwrap();
        end = r.run(&mut stopper).unwrap();
    }
    assert!(rounds >= 1);
    assert_eq!(postcard::to_stdvec(&finished(end)).unwrap(), reference, "stopped and resumed {rounds} times");
}

#[test]
fn bad_tasks_are_refused_before_any_work() {
    let state = packing();
    let good = spec(&state);
    let mut s = good.clone();
    s.protocol.amplitude = 0.6;
    s.protocol.inflate = 1.0;
    let e = TaskRunner::start(s, state.clone()).err().expect("amplitude larger than a disk radius");
    assert!(e.to_string().contains("smallest disk radius"), "{e}");
    let mut s = good.clone();
    s.omega = 1e4;
    let e = TaskRunner::start(s, state.clone()).err().expect("omega beyond resolution");
    assert!(e.to_string().contains("50 time steps"), "{e}");
    let mut s = good.clone();
    s.protocol.measure_cycles = 0;
    assert!(TaskRunner::start(s, state.clone()).is_err());
    let mut s = good.clone();
    s.protocol.inflate = 40.0;
    assert!(TaskRunner::start(s, state.clone()).is_err());
    let mut s = good.clone();
    s.models = vec![kappa_analysis::ModelKind::Elastic];
    assert!(TaskRunner::start(s, state.clone()).is_err());
    // A checkpoint of another task is refused.
    let mut rec = Recorder {
        checkpoints: Vec::new(),
        stop_after: Some(1),
    };
    let mut r = TaskRunner::start(good.clone(), state).unwrap();
    assert_eq!(r.run(&mut rec).unwrap(), TaskEnd::Interrupted);
    let ckpt = Checkpoint::from_bytes(&rec.checkpoints[0]).unwrap();
    let mut other = good.clone();
    other.omega = 2.0;
    assert!(TaskRunner::resume(&other, ckpt).is_err());
    let mut bytes = rec.checkpoints[0].clone();
    bytes[0] = 9;
    assert!(Checkpoint::from_bytes(&bytes).is_err(), "another checkpoint format is refused");
}

/// With `fire_round_off`, a force tolerance out of double precision's reach (1e-15 on 300
/// disks, whose forces' round-off is about 1e-12) no longer sends every minimization to FIRE's
/// cap: each stops at the floor, as converged, and the task has no MinimizationNotConverged
/// flag. The spec reaches FIRE through `TaskSpec::fire`, as the sweep resolves it.
#[test]
fn minimizations_stop_at_the_round_off_floor_when_asked() {
    let state = packing();
    let mut spec = spec(&state);
    spec.protocol.fire_round_off = 2.0;
    spec.fire = FireParams {
        ftol: 1e-15,
        round_off_factor: spec.protocol.fire_round_off,
        max_iter: 300_000,
        ..FireParams::default()
    };
    let mut sink = Recorder {
        checkpoints: Vec::new(),
        stop_after: None,
    };
    let result = finished(TaskRunner::start(spec, state).unwrap().run(&mut sink).unwrap());
    assert_eq!(result.outcome, kappa_protocol::Outcome::Completed);
    let fires: Vec<_> = result
        .training
        .iter()
        .map(|t| &t.fire)
        .chain(result.stationarity.iter().map(|s| &s.fire))
        .collect();
    assert_eq!(fires.len(), 4);
    for f in &fires {
        assert!(f.converged && f.iterations < 300_000 && f.max_force > 1e-15 && f.max_force < 1e-10, "{f:?}");
    }
    assert!(
        !result.flags.iter().any(|f| matches!(f, kappa_protocol::Flag::MinimizationNotConverged { .. })),
        "{:?}",
        result.flags
    );
}

/// Keeps every checkpoint, and at every `every`-th step of the drives the step, the phase and
/// the bits of the positions, velocities, forces and wall loads the sink is shown.
struct Watcher {
    every: Option<u64>,
    checkpoints: Vec<Vec<u8>>,
    seen: Vec<(u64, String, Vec<u64>)>,
}

impl TaskSink for Watcher {
    fn checkpoint(&mut self, c: &Checkpoint) -> Result<(), TaskError> {
        self.checkpoints.push(c.to_bytes());
        Ok(())
    }
    fn observe_every(&self) -> Option<u64> {
        self.every
    }
    fn observe(&mut self, phase: &kappa_protocol::Phase, sim: &Simulation) {
        let st = sim.state();
        let mut bits: Vec<u64> = (0..st.len()).flat_map(|i| [st.x(i), st.y(i), st.fx[i], st.fy[i]]).map(f64::to_bits).collect();
        let l = sim.wall_loads();
        bits.extend([l.inner.normal, l.outer.normal].map(f64::to_bits));
        bits.extend([u64::from(l.inner.contacts), u64::from(l.outer.contacts)]);
        self.seen.push((st.step, phase.name().to_owned(), bits));
    }
}

/// A whole task driven one step at a time and in runs of steps on the multi-step engine (one
/// fused pass per step, and sweeps of six steps forced on these 300 disks) gives the same
/// result bit for bit (every number of it: profiles, per-period inner-wall contacts and forces,
/// training and stationarity records, fits), the same checkpoints byte for byte, and shows its
/// sink the same simulator at the steps the sink asks for.
#[test]
fn a_task_driven_in_runs_of_steps_is_the_task_driven_step_by_step() {
    let state = packing();
    let spec = spec(&state);
    let drive = |stepping: Stepping, every: Option<u64>| {
        let mut sink = Watcher {
            every,
            checkpoints: Vec::new(),
            seen: Vec::new(),
        };
        let runner = TaskRunner::start(spec.clone(), state.clone()).unwrap().with_stepping(stepping).unwrap();
        let mut runner = runner;
        let result = finished(runner.run(&mut sink).unwrap());
        (postcard::to_stdvec(&result).unwrap(), sink, result)
    };
    let (single, single_sink, result) = drive(Stepping::Single, Some(1));
    assert_eq!(result.outcome, kappa_protocol::Outcome::Completed);
    assert_eq!(result.periods.len(), 2);
    let drive_steps = result.steps_per_period * u64::from(spec.protocol.blocks * spec.protocol.train_cycles + spec.protocol.measure_cycles);
    assert_eq!(single_sink.seen.len() as u64, drive_steps, "every drive step observed");
    let sweeps = Stepping::Runs {
        steps_per_sweep: 6,
        sweep_min_disks: 0,
    };
    for (stepping, every) in [(Stepping::default(), None), (sweeps, None), (sweeps, Some(7)), (Stepping::default(), Some(50))] {
        let (runs, sink, _) = drive(stepping, every);
        assert!(runs == single, "{stepping:?}, observed every {every:?}: another result");
        assert!(
            sink.checkpoints == single_sink.checkpoints,
            "{stepping:?}, observed every {every:?}: other checkpoints"
        );
        let expected: Vec<_> = single_sink.seen.iter().filter(|s| every.is_some_and(|e| s.0.is_multiple_of(e))).collect();
        assert!(!expected.is_empty() || every.is_none());
        assert!(sink.seen.iter().eq(expected), "{stepping:?}, observed every {every:?}: other observations");
    }
}

#[test]
fn task_spec_models_serialize_as_the_strings_they_replaced() {
    use kappa_analysis::ModelKind;
    let typed = vec![ModelKind::Exact, ModelKind::Closed];
    let strings = vec!["exact".to_owned(), "closed".to_owned()];
    // Checkpoints (postcard) and stored parameters (JSON) hold the same bytes as before.
    assert_eq!(postcard::to_stdvec(&typed).unwrap(), postcard::to_stdvec(&strings).unwrap());
    assert_eq!(serde_json::to_string(&typed).unwrap(), serde_json::to_string(&strings).unwrap());
    let back: Vec<ModelKind> = postcard::from_bytes(&postcard::to_stdvec(&strings).unwrap()).unwrap();
    assert_eq!(back, typed);
    assert!(
        serde_json::from_str::<ModelKind>("\"bvp\"")
            .unwrap_err()
            .to_string()
            .contains("valid: elastic, closed, exact")
    );
}

/// Keeps every checkpoint and, in the measurement, the positions by disk id at every
/// `every`-th step.
struct Strobes {
    every: u64,
    checkpoints: Vec<Vec<u8>>,
    seen: Vec<(u64, Vec<(f64, f64)>)>,
}

impl TaskSink for Strobes {
    fn checkpoint(&mut self, c: &Checkpoint) -> Result<(), TaskError> {
        self.checkpoints.push(c.to_bytes());
        Ok(())
    }
    fn observe_every(&self) -> Option<u64> {
        Some(self.every)
    }
    fn observe(&mut self, phase: &kappa_protocol::Phase, sim: &Simulation) {
        if *phase == kappa_protocol::Phase::Measure {
            let rows = sim.state().sorted_by_id();
            self.seen.push((sim.state().step, rows.iter().map(|r| (r.x, r.y)).collect()));
        }
    }
}

/// The stroboscopic irreversibility is what it says: for each analysed period, the distances
/// between the configuration at its end and the one a period earlier (seen by a sink at the
/// same steps), over the reference's non-rattlers, with the moves beyond a tenth of the small
/// radius counted; one row per analysed period.
#[test]
fn the_stroboscopic_record_is_the_distance_between_the_configurations_one_period_apart() {
    let state = packing();
    let spec = spec(&state);
    let runner = TaskRunner::start(spec.clone(), state.clone()).unwrap();
    let spp = runner.timing().steps_per_period;
    let mut sink = Strobes {
        every: spp,
        checkpoints: Vec::new(),
        seen: Vec::new(),
    };
    let mut runner = runner;
    let result = finished(runner.run(&mut sink).unwrap());
    assert_eq!(result.outcome, kappa_protocol::Outcome::Completed);
    let analysed = spec.protocol.measure_cycles - spec.protocol.transient_cycles;
    assert_eq!(result.stroboscopic.len(), analysed as usize);
    // The reference's rattlers, from a checkpoint of the measurement.
    let reference = sink
        .checkpoints
        .iter()
        .map(|b| Checkpoint::from_bytes(b).unwrap())
        .find(|c| c.phase == kappa_protocol::Phase::Measure)
        .and_then(|c| c.reference)
        .expect("a checkpoint inside the measurement");
    // The sink sees the measurement at every period's end: the transient's and each analysed one's.
    assert_eq!(sink.seen.len() as u32, spec.protocol.measure_cycles);
    let small = spec_radius_small(&state);
    for (k, record) in result.stroboscopic.iter().enumerate() {
        let (earlier, later) = (
            &sink.seen[k + spec.protocol.transient_cycles as usize - 1].1,
            &sink.seen[k + spec.protocol.transient_cycles as usize].1,
        );
        assert_eq!(record.period, k as u32);
        assert_eq!(record.measure_step, spp * (u64::from(spec.protocol.transient_cycles) + 1 + k as u64));
        let d: Vec<f64> = (0..earlier.len())
            .filter(|&i| !reference.rattler[i])
            .map(|i| ((later[i].0 - earlier[i].0).powi(2) + (later[i].1 - earlier[i].1).powi(2)).sqrt())
            .collect();
        let max = d.iter().copied().fold(0.0f64, f64::max);
        let rms = (d.iter().map(|x| x * x).sum::<f64>() / d.len() as f64).sqrt();
        assert!(max > 0.0, "period {k}: the drive moves the disks between its ends");
        assert!(
            (record.max_distance - max).abs() <= 1e-12 * max,
            "period {k}: max {} against {max}",
            record.max_distance
        );
        assert!(
            (record.rms_distance - rms).abs() <= 1e-12 * rms,
            "period {k}: rms {} against {rms}",
            record.rms_distance
        );
        let activity = record.activity.as_ref().expect("finite distances have an activity");
        assert_eq!(activity.moved, d.iter().filter(|&&x| x > 0.1 * small).count(), "period {k}");
        assert_eq!(activity.threshold, 0.1 * small);
    }
}

fn spec_radius_small(state: &State) -> f64 {
    state.radius.iter().copied().fold(f64::INFINITY, f64::min)
}

/// Keeps every checkpoint and the session cost handed over after each; asks to stop after
/// `stop_after` checkpoints.
struct CostRecorder {
    checkpoints: usize,
    stop_after: Option<usize>,
    last_checkpoint: Option<Vec<u8>>,
    costs: Vec<kappa_protocol::JobCost>,
}

impl TaskSink for CostRecorder {
    fn checkpoint(&mut self, c: &Checkpoint) -> Result<(), TaskError> {
        self.checkpoints += 1;
        self.last_checkpoint = Some(c.to_bytes());
        Ok(())
    }
    fn stop_requested(&self) -> bool {
        self.stop_after.is_some_and(|n| self.checkpoints >= n)
    }
    fn cost(&mut self, session: &kappa_protocol::JobCost) {
        self.costs.push(session.clone());
    }
}

/// A task's cost per phase: the drive's disk-steps in train and measure (the protocol's steps
/// times the disks), FIRE's evaluations in every minimizing phase, the two adding up to the
/// result's `particle_steps`; the sink is handed the session's cost after every checkpoint;
/// and a task stopped and resumed three times or more has, summed over its sessions, the counts
/// of the task that ran through (each session counts from its checkpoint to its last one).
#[test]
fn a_task_cost_per_phase_adds_up_to_its_particle_steps_and_over_resumed_sessions_to_one_run() {
    use kappa_protocol::CostPhase;
    let state = packing();
    let spec = spec(&state);
    let n = state.len() as u64;
    let mut sink = CostRecorder {
        checkpoints: 0,
        stop_after: None,
        last_checkpoint: None,
        costs: Vec::new(),
    };
    let mut runner = TaskRunner::start(spec.clone(), state.clone()).unwrap();
    let result = finished(runner.run(&mut sink).unwrap());
    let whole = runner.cost();
    assert_eq!(sink.costs.len(), sink.checkpoints, "one cost per checkpoint");
    assert_eq!(whole.sessions, 1);
    let phases: Vec<CostPhase> = whole.phases.keys().copied().collect();
    assert_eq!(phases, CostPhase::ALL[2..7], "inflate, train, measure, stationarity, fit");
    let p = &spec.protocol;
    let spp = result.steps_per_period;
    assert_eq!(whole.phases[&CostPhase::Train].particle_steps, u64::from(p.blocks * p.train_cycles) * spp * n);
    assert_eq!(whole.phases[&CostPhase::Measure].particle_steps, u64::from(p.measure_cycles) * spp * n);
    assert_eq!(whole.phases[&CostPhase::Measure].force_evaluations, Some(0));
    assert!(whole.phases[&CostPhase::Inflate].force_evaluations.unwrap() > 0);
    assert_eq!(whole.particle_steps() + whole.force_evaluations() * n, result.particle_steps);
    assert_eq!(whole.work(), result.particle_steps);
    assert!(whole.phases.values().all(|c| c.wall_seconds >= 0.0 && c.disks == n));

    let mut sink = CostRecorder {
        checkpoints: 0,
        stop_after: Some(3),
        last_checkpoint: None,
        costs: Vec::new(),
    };
    let mut runner = TaskRunner::start(spec.clone(), state).unwrap();
    let mut summed = kappa_protocol::JobCost::default();
    let mut sessions = 0;
    while runner.run(&mut sink).unwrap() == TaskEnd::Interrupted {
        // What a runner keeps of an interrupted session: its cost at its last checkpoint.
        summed.add(sink.costs.last().unwrap());
        sessions += 1;
        sink.stop_after = Some(sink.checkpoints + 4);
        let ckpt = Checkpoint::from_bytes(sink.last_checkpoint.as_ref().unwrap()).unwrap();
        runner = TaskRunner::resume(&spec, ckpt).unwrap();
    }
    summed.add(&runner.cost());
    assert!(sessions >= 3, "{sessions} interruptions");
    assert_eq!(summed.sessions, sessions + 1);
    assert_eq!(summed.counts(), whole.counts());
}

/// The one constructor of a result (the driver's start and the static experiment build on it):
/// completed, nothing recorded, the frame's numbers unknown until set.
#[test]
fn a_new_task_result_is_completed_with_nothing_recorded_and_its_frame_unset() {
    let r = kappa_protocol::TaskResult::new("t");
    assert_eq!(
        (r.task_id.as_str(), &r.outcome, r.particle_steps, r.steps_per_period),
        ("t", &kappa_protocol::Outcome::Completed, 0, 0)
    );
    assert!(r.flags.is_empty() && r.training.is_empty() && r.periods.is_empty() && r.stationarity.is_empty());
    assert!(r.stroboscopic.is_empty() && r.fits.is_empty() && r.profiles.is_none() && r.statics.is_none() && r.inflate.is_none());
    assert!([r.omega, r.omega_phys, r.c_d, r.t_c, r.r_out, r.r_in_ref, r.dt].iter().all(|x| x.is_nan()));
}

/// With `share_inflation` the tasks of one packing start training from one inflated state at
/// every omega (without it the inflations differ: their FIRE steps with each task's `dt`); the
/// first task computes it and the next ones reuse it (no force evaluations in their cost, the
/// same in their results), and a task gives the same bits whether it computed or reused it.
#[test]
fn tasks_sharing_a_packings_inflation_start_from_one_state_and_give_the_same_bits_computed_or_reused() {
    use kappa_protocol::CostPhase;
    // A packing of this test alone: the shared inflations are the process's.
    let (state, _) = prepare_packing(&PackingParams::new(300, 0.88, 11), &SimParams::default()).unwrap();
    let run = |share: bool, omega: f64| {
        let mut spec = spec(&state);
        (spec.omega, spec.protocol.share_inflation) = (omega, share);
        let mut sink = Recorder {
            checkpoints: Vec::new(),
            stop_after: None,
        };
        let mut runner = TaskRunner::start(spec, state.clone()).unwrap();
        let result = finished(runner.run(&mut sink).unwrap());
        let inflated = Checkpoint::from_bytes(&sink.checkpoints[0]).unwrap();
        assert_eq!(inflated.phase, kappa_protocol::Phase::Train { block: 0 });
        let cost = runner.cost();
        let evaluations = cost.phases[&CostPhase::Inflate].force_evaluations.unwrap_or(0);
        // The work done: all of the result's count when the task computed its inflation.
        let reused = result.particle_steps - cost.work();
        (result, inflated, (evaluations, reused))
    };
    let (own3, own3_ckpt, _) = run(false, 3.0);
    let (_, own5_ckpt, _) = run(false, 5.0);
    assert_ne!(own3_ckpt.state, own5_ckpt.state, "each task's own inflation");
    let (first, first_ckpt, (first_evaluations, first_reused)) = run(true, 3.0);
    let (other, other_ckpt, (other_evaluations, other_reused)) = run(true, 5.0);
    let (again, _, (again_evaluations, _)) = run(true, 3.0);
    assert!(first_evaluations > 0 && other_evaluations == 0 && again_evaluations == 0);
    assert_eq!((first_reused, other_reused), (0, first_evaluations * state.len() as u64));
    assert_eq!(first_ckpt.state, other_ckpt.state, "one inflated state at both omega");
    assert_eq!(first_ckpt.reference, other_ckpt.reference);
    assert_eq!(first.inflate, other.inflate);
    assert_ne!(first_ckpt.state, own3_ckpt.state, "the shared inflation steps with the packing's dt");
    assert_eq!(
        postcard::to_stdvec(&first).unwrap(),
        postcard::to_stdvec(&again).unwrap(),
        "computed or reused, the same bits"
    );
    assert_eq!(own3.outcome, first.outcome);
}
