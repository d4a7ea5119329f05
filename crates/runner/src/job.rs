//! One job of the run: a packing prepared with its moduli, or a protocol task started or
//! resumed from its checkpoint, each under its claim, its end recorded in the index.

use std::time::Instant;

use kappa_protocol::cost::{CostMeter, CostPhase, JobCost, PhaseCost};
use kappa_protocol::{Checkpoint, Outcome, TaskEnd, TaskResult, TaskRunner};
use kappa_sim::{Simulation, default_time_step, prepare_packing};
use kappa_store::h5::Integrity;
use kappa_store::{PackingRecord, StoredResult};
use kappa_sweep::expand::{PackingTask, ProtocolTask};
use kappa_sweep::resolve;

use crate::context::{Ctx, JobClock, RunEvent, describe_holder, entry, label_task};
use crate::persist;
use crate::sink::StoreSink;
use crate::store::{JobKind, JobStatus};

pub enum JobOutcome {
    Done,
    Failed,
    Interrupted,
    Elsewhere,
}

pub fn run_packing(ctx: &Ctx<'_>, p: &PackingTask) -> JobOutcome {
    let label = format!("seed {}", p.seed);
    let claim = match ctx.store.claim(JobKind::Packing, &p.id) {
        Ok(Some(c)) => c,
        Ok(None) => {
            (ctx.on_event)(RunEvent::Waiting {
                id: p.id.clone(),
                holder: describe_holder(ctx.store, JobKind::Packing, &p.id),
            });
            return JobOutcome::Elsewhere;
        }
        Err(e) => return fail_job(ctx, JobKind::Packing, &p.id, &label, e.to_string()),
    };
    // Another runner may have finished it between our check and our claim.
    if persist::packing_path(ctx.store, &p.id).exists() {
        return JobOutcome::Done;
    }
    (ctx.on_event)(RunEvent::Started {
        kind: JobKind::Packing,
        id: p.id.clone(),
        label: label.clone(),
    });
    let _ = ctx.store.record(&p.id, entry(JobKind::Packing, JobStatus::Running, &label, "packing", 0, None));
    ctx.store.log(JobKind::Packing, &p.id, "packing started");
    let clock = JobClock::start();
    // In a pool of `threads_per_task` threads, as a task: the CPU time its cost records is its
    // own, and packings made at once do not share rayon's global pool.
    let threads = ctx.loaded.file.execution.threads_per_task.max(1) as usize;
    let prepare = || -> Result<PackingRecord, String> {
        let mut meter = CostMeter::start(u64::from(p.system.n));
        let sim_params = resolve::sim_params(&p.system);
        let (state, report) = prepare_packing(&resolve::packing_params(p), &sim_params).map_err(|e| e.to_string())?;
        // The report counts FIRE iterations, one force evaluation each (the one more each
        // minimization starts with is not counted).
        meter.minimize(CostPhase::Preparation, report.fire_iterations);
        let dt_max = match p.system.dt {
            Some(dt) => dt,
            None => default_time_step(&Simulation::new(state.clone(), sim_params).map_err(|e| e.to_string())?),
        };
        meter.charge(CostPhase::Preparation);
        let mut units = resolve::units(p).map_err(|e| format!("moduli: {e}"))?;
        if p.units.annulus {
            units.annulus = Some(resolve::annulus_units(p, &state, dt_max).map_err(|e| format!("annulus moduli: {e}"))?);
        }
        meter.charge(CostPhase::Moduli);
        meter.uncounted(CostPhase::Moduli, u64::from(p.units.moduli_n));
        Ok(PackingRecord {
            id: p.id.clone(),
            seed: p.seed,
            state,
            report,
            units,
            dt_max,
            cost: Some(meter.session()),
        })
    };
    let result = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
        let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().map_err(|e| e.to_string())?;
        pool.install(prepare)
    }));
    // The claim is held until the record is in place.
    let _claim = claim;
    match result {
        Ok(Ok(mut rec)) => {
            if let Some(cost) = &mut rec.cost {
                cost.wall_seconds = clock.elapsed();
            }
            let params_json = serde_json::to_string(&(&p.system, &p.packing, &p.units)).expect("serializable");
            let provenance = clock.provenance(&ctx.provenance);
            if let Err(e) = persist::save_packing(ctx.store, &rec, &provenance, &params_json) {
                return fail_job(ctx, JobKind::Packing, &p.id, &label, e.to_string());
            }
            ctx.store
                .log(JobKind::Packing, &p.id, &format!("packing done: c_d {} dt_max {}", rec.units.c_d, rec.dt_max));
            let _ = ctx.store.record(&p.id, entry(JobKind::Packing, JobStatus::Done, &label, "done", 0, None));
            (ctx.on_event)(RunEvent::Finished {
                kind: JobKind::Packing,
                id: p.id.clone(),
                label,
                status: JobStatus::Done,
                message: None,
            });
            JobOutcome::Done
        }
        Ok(Err(msg)) => fail_job(ctx, JobKind::Packing, &p.id, &label, msg),
        Err(panic) => fail_job(ctx, JobKind::Packing, &p.id, &label, panic_message(&panic)),
    }
}

fn panic_message(panic: &Box<dyn std::any::Any + Send>) -> String {
    let text = panic
        .downcast_ref::<String>()
        .cloned()
        .or_else(|| panic.downcast_ref::<&str>().map(|s| (*s).to_owned()))
        .unwrap_or_default();
    format!("internal error (panic): {text}")
}

fn fail_job(ctx: &Ctx<'_>, kind: JobKind, id: &str, label: &str, message: String) -> JobOutcome {
    ctx.store.log(kind, id, &format!("failed: {message}"));
    let _ = ctx.store.record(id, entry(kind, JobStatus::Failed, label, "failed", 0, Some(message.clone())));
    (ctx.on_event)(RunEvent::Finished {
        kind,
        id: id.to_owned(),
        label: label.to_owned(),
        status: JobStatus::Failed,
        message: Some(message),
    });
    JobOutcome::Failed
}

pub fn run_task(ctx: &Ctx<'_>, t: &ProtocolTask) -> JobOutcome {
    let label = label_task(t);
    let claim = match ctx.store.claim(JobKind::Task, &t.id) {
        Ok(Some(c)) => c,
        Ok(None) => {
            (ctx.on_event)(RunEvent::Waiting {
                id: t.id.clone(),
                holder: describe_holder(ctx.store, JobKind::Task, &t.id),
            });
            return JobOutcome::Elsewhere;
        }
        Err(e) => return fail_job(ctx, JobKind::Task, &t.id, &label, e.to_string()),
    };
    if persist::result_path(ctx.store, &t.id).exists() {
        return JobOutcome::Done;
    }
    let packing = match persist::load_packing(ctx.store, &t.packing_id) {
        Ok(Some(p)) => p,
        Ok(None) => return fail_job(ctx, JobKind::Task, &t.id, &label, format!("packing {} is missing", t.packing_id)),
        Err(e) => return fail_job(ctx, JobKind::Task, &t.id, &label, e.to_string()),
    };
    (ctx.on_event)(RunEvent::Started {
        kind: JobKind::Task,
        id: t.id.clone(),
        label: label.clone(),
    });
    let clock = JobClock::start();
    let c_d = match resolve::c_d_for(&packing.units, t.params.units.c_d) {
        Ok(c_d) => c_d,
        Err(e) => return fail_job(ctx, JobKind::Task, &t.id, &label, e),
    };
    if !t.params.experiment.is_dynamic() {
        let _claim = claim;
        return run_static_task(ctx, t, &label, &packing, c_d, &clock);
    }
    let spec = resolve::task_spec(t, c_d, packing.dt_max, &ctx.loaded.file.execution);
    let threads = ctx.loaded.file.execution.threads_per_task.max(1) as usize;
    let outcome = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| -> Result<(TaskEnd, JobCost), String> {
        // A checkpoint only saves time: one this kappa cannot resume (another format, another
        // resolved spec, damage) is set aside and the task starts over, which gives the same
        // result, rather than failing the task.
        // A checkpoint whose checksum fails is quarantined (kept for inspection), never resumed.
        let ckpt_path = persist::checkpoint_path(ctx.store, &t.id);
        let resumed = match std::fs::read(&ckpt_path) {
            Ok(bytes) => match persist::open_checkpoint(&t.id, &bytes) {
                Err(why) => {
                    ctx.store.log(JobKind::Task, &t.id, &format!("checkpoint refused ({why}): starting over"));
                    let _ = ctx.store.quarantine_file(&ckpt_path, &why);
                    None
                }
                Ok((payload, integrity)) => match Checkpoint::from_bytes(payload).and_then(|ckpt| {
                    let phase = ckpt.phase.name().to_owned();
                    TaskRunner::resume(&spec, ckpt).map(|r| (r, phase))
                }) {
                    Ok((runner, phase)) => {
                        let unverified = if integrity == Integrity::Unverified {
                            " (written without a checksum: unverified)"
                        } else {
                            ""
                        };
                        ctx.store
                            .log(JobKind::Task, &t.id, &format!("resuming from checkpoint in phase {phase}{unverified}"));
                        Some(runner)
                    }
                    Err(e) => {
                        ctx.store.log(JobKind::Task, &t.id, &format!("checkpoint not resumable ({e}): starting over"));
                        None
                    }
                },
            },
            Err(_) => None,
        };
        // A resumed task's cost adds this session to those before it; a task started over
        // counts from nothing.
        let cost_before = if resumed.is_some() {
            let (before, unreadable) = persist::load_session_cost(ctx.store, &t.id);
            if let Some(why) = unreadable {
                ctx.store.log(
                    JobKind::Task,
                    &t.id,
                    &format!("cost of the earlier sessions not read ({why}): counting this one only"),
                );
            }
            before.unwrap_or_default()
        } else {
            let _ = std::fs::remove_file(persist::session_cost_path(ctx.store, &t.id));
            JobCost::default()
        };
        let mut runner = match resumed {
            Some(runner) => runner,
            None => TaskRunner::start(spec.clone(), packing.state.clone()).map_err(|e| e.to_string())?,
        };
        let mut sink = StoreSink {
            ctx,
            claim: &claim,
            id: t.id.clone(),
            label: label.clone(),
            phase: runner.phase().name().to_owned(),
            last_progress: Instant::now(),
            trajectory: None,
            trajectory_error: None,
            clock: &clock,
            cost_before: cost_before.clone(),
        };
        // Running from now on in the index, not only from its first checkpoint: a first phase
        // can be a long minimization, and `kappa status` would show the task as pending.
        let flags = runner.flags_so_far() as u32;
        let _ = ctx
            .store
            .record(&t.id, entry(JobKind::Task, JobStatus::Running, &label, &sink.phase, flags, None));
        let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().map_err(|e| e.to_string())?;
        let end = pool.install(|| runner.run(&mut sink)).map_err(|e| e.to_string());
        sink.close_segment();
        if let Some(e) = &sink.trajectory_error {
            ctx.store.log(JobKind::Task, &t.id, &format!("trajectory not recorded: {e}"));
        }
        let mut cost = cost_before;
        cost.add(&StoreSink::session_cost(&clock, &runner.cost()));
        end.map(|end| (end, cost))
    }));
    match outcome {
        Ok(Ok((TaskEnd::Finished(result), cost))) => store_task(ctx, t, label, &clock, *result, cost),
        Ok(Ok((TaskEnd::Interrupted, _))) => {
            ctx.store.log(JobKind::Task, &t.id, "interrupted at a checkpoint");
            let _ = ctx
                .store
                .record(&t.id, entry(JobKind::Task, JobStatus::Interrupted, &label, "interrupted", 0, None));
            (ctx.on_event)(RunEvent::Finished {
                kind: JobKind::Task,
                id: t.id.clone(),
                label,
                status: JobStatus::Interrupted,
                message: None,
            });
            JobOutcome::Interrupted
        }
        Ok(Err(msg)) => fail_job(ctx, JobKind::Task, &t.id, &label, msg),
        Err(panic) => fail_job(ctx, JobKind::Task, &t.id, &label, panic_message(&panic)),
    }
}

/// Stores a finished static task's result and records its end. The static experiment runs
/// in one session on this thread: its cost is the clock's, its force evaluations the result's
/// disk-steps per disk (a static task's disk-steps are its minimization's force evaluations).
fn finish_task(ctx: &Ctx<'_>, t: &ProtocolTask, label: String, clock: &JobClock, result: TaskResult) -> JobOutcome {
    let disks = u64::from(t.params.system.n).max(1);
    let phase = PhaseCost {
        wall_seconds: clock.elapsed(),
        cpu_seconds: clock.cpu_elapsed(),
        particle_steps: 0,
        force_evaluations: Some(result.particle_steps / disks),
        disks,
    };
    let cost = JobCost {
        sessions: 1,
        wall_seconds: phase.wall_seconds,
        phases: [(CostPhase::Static, phase)].into(),
    };
    store_task(ctx, t, label, clock, result, cost)
}

/// Stores a finished task's result with its cost and records its end.
fn store_task(ctx: &Ctx<'_>, t: &ProtocolTask, label: String, clock: &JobClock, result: TaskResult, cost: JobCost) -> JobOutcome {
    let failed = match &result.outcome {
        Outcome::Failed(f) => Some(format!("{f:?}")),
        Outcome::Completed => None,
    };
    let params_json = serde_json::to_string(&t.params).expect("serializable");
    let stored = StoredResult {
        result,
        provenance: clock.provenance(&ctx.provenance),
        seed: t.seed,
        params_json,
        cost: Some(cost),
    };
    if let Err(e) = persist::save_result(ctx.store, &t.id, &stored) {
        return fail_job(ctx, JobKind::Task, &t.id, &label, e.to_string());
    }
    let _ = std::fs::remove_file(persist::checkpoint_path(ctx.store, &t.id));
    let _ = std::fs::remove_file(persist::session_cost_path(ctx.store, &t.id));
    let flags = stored.result.flags.len() as u32;
    let status = if failed.is_some() { JobStatus::Failed } else { JobStatus::Done };
    ctx.store
        .log(JobKind::Task, &t.id, &format!("finished: {status:?} {}", failed.clone().unwrap_or_default()));
    let _ = ctx.store.record(&t.id, entry(JobKind::Task, status, &label, "done", flags, failed.clone()));
    (ctx.on_event)(RunEvent::Finished {
        kind: JobKind::Task,
        id: t.id.clone(),
        label,
        status,
        message: failed.clone(),
    });
    if failed.is_some() { JobOutcome::Failed } else { JobOutcome::Done }
}

/// Runs a static task (one inflation and its minimization: no checkpoint, it is short) and
/// stores its result.
fn run_static_task(ctx: &Ctx<'_>, t: &ProtocolTask, label: &str, packing: &PackingRecord, c_d: f64, clock: &JobClock) -> JobOutcome {
    let _ = ctx.store.record(&t.id, entry(JobKind::Task, JobStatus::Running, label, "static", 0, None));
    let (sim, params) = resolve::static_params(t, packing.dt_max);
    let outcome = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
        kappa_protocol::static_result(&t.id, &packing.state, &sim, &params, c_d).map_err(|e| e.to_string())
    }));
    match outcome {
        Ok(Ok(result)) => finish_task(ctx, t, label.to_owned(), clock, result),
        Ok(Err(msg)) => fail_job(ctx, JobKind::Task, &t.id, label, msg),
        Err(panic) => fail_job(ctx, JobKind::Task, &t.id, label, panic_message(&panic)),
    }
}
