//! Slurm's view: what `squeue` and `sacct` say is queued, running or ended.

use std::collections::BTreeMap;
use std::process::Command;

use crate::error::SlurmError;
use crate::manifest::Submissions;

/// A job state as Slurm reports it (`squeue %T`, `sacct State`), reduced to what matters here.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum SlurmState {
    /// Waiting (PENDING, REQUEUED, SUSPENDED, ...), with Slurm's reason.
    Queued(String),
    /// RUNNING, CONFIGURING, COMPLETING.
    Running,
    /// Ended (from `sacct`): COMPLETED, FAILED, CANCELLED, TIMEOUT, OUT_OF_MEMORY, ...; with
    /// the exit code.
    Ended {
        /// Slurm's state name.
        state: String,
        /// `exit:signal`.
        exit_code: String,
    },
}

impl SlurmState {
    /// Queued or running: Slurm still owns it, so it must not be submitted again.
    pub fn is_live(&self) -> bool {
        matches!(self, SlurmState::Queued(_) | SlurmState::Running)
    }

    fn from_squeue(state: &str, reason: &str) -> Self {
        match state {
            "RUNNING" | "CONFIGURING" | "COMPLETING" | "STAGE_OUT" | "SIGNALING" => SlurmState::Running,
            _ => SlurmState::Queued(if reason.is_empty() || reason == "None" {
                state.to_owned()
            } else {
                format!("{state} ({reason})")
            }),
        }
    }
}

impl std::fmt::Display for SlurmState {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            SlurmState::Queued(r) => f.write_str(r),
            SlurmState::Running => f.write_str("RUNNING"),
            SlurmState::Ended { state, exit_code } => write!(f, "{state}, exit code {exit_code}"),
        }
    }
}

/// Where a Slurm state is known: (array job id, element index; `None` for a plain job).
pub type SlurmKey = (String, Option<u32>);

pub(crate) fn run_command(program: &str, args: &[String]) -> Result<String, SlurmError> {
    let command = format!("{program} {}", args.join(" "));
    let out = Command::new(program).args(args).output().map_err(|e| SlurmError::Command {
        command: command.clone(),
        message: e.to_string(),
    })?;
    if !out.status.success() {
        let mut message = String::from_utf8_lossy(&out.stderr).trim().to_owned();
        if message.is_empty() {
            message = format!("exit status {}", out.status);
        }
        return Err(SlurmError::Command { command, message });
    }
    Ok(String::from_utf8_lossy(&out.stdout).into_owned())
}

/// Parses `squeue -h -r -o '%F|%K|%T|%r'` output.
pub fn parse_squeue(text: &str) -> BTreeMap<SlurmKey, SlurmState> {
    let mut out = BTreeMap::new();
    for line in text.lines() {
        let f: Vec<&str> = line.trim().split('|').collect();
        if f.len() < 3 {
            continue;
        }
        let index = f[1].parse::<u32>().ok();
        out.insert((f[0].to_owned(), index), SlurmState::from_squeue(f[2], f.get(3).copied().unwrap_or("")));
    }
    out
}

/// The current user's queued and running jobs, one entry per array element.
pub fn squeue() -> Result<BTreeMap<SlurmKey, SlurmState>, SlurmError> {
    let args: Vec<String> = ["-h", "-r", "--me", "-o", "%F|%K|%T|%r"].iter().map(|s| (*s).to_owned()).collect();
    Ok(parse_squeue(&run_command("squeue", &args)?))
}

/// Parses `sacct -n -P -X -o JobID,State,ExitCode` output.
pub fn parse_sacct(text: &str) -> BTreeMap<SlurmKey, SlurmState> {
    let mut out = BTreeMap::new();
    for line in text.lines() {
        let f: Vec<&str> = line.trim().split('|').collect();
        if f.len() < 3 {
            continue;
        }
        let (job, index) = match f[0].split_once('_') {
            Some((j, i)) => match i.parse::<u32>() {
                Ok(i) => (j.to_owned(), Some(i)),
                // `123_[0-5%2]`: the pending rest of an array; squeue reports those.
                Err(_) => continue,
            },
            None => (f[0].to_owned(), None),
        };
        // "CANCELLED by 0" -> "CANCELLED".
        let state = f[1].split_whitespace().next().unwrap_or("").to_owned();
        let st = match state.as_str() {
            "PENDING" | "REQUEUED" | "SUSPENDED" => SlurmState::Queued(state.clone()),
            "RUNNING" | "COMPLETING" => SlurmState::Running,
            _ => SlurmState::Ended {
                state,
                exit_code: f[2].to_owned(),
            },
        };
        out.insert((job, index), st);
    }
    out
}

/// The accounting view of some jobs; `None` when the cluster keeps no accounting.
pub fn sacct(jobs: &[String]) -> Option<BTreeMap<SlurmKey, SlurmState>> {
    if jobs.is_empty() {
        return Some(BTreeMap::new());
    }
    let args = vec![
        "-n".into(),
        "-P".into(),
        "-X".into(),
        "-o".into(),
        "JobID,State,ExitCode".into(),
        "-j".into(),
        jobs.join(","),
    ];
    run_command("sacct", &args).ok().map(|t| parse_sacct(&t))
}

/// Which store jobs Slurm still owns: content id -> (array job id, index), for every recorded
/// element that `squeue` lists as queued or running (the newest submission wins).
pub fn live_jobs(subs: &Submissions, queue: &BTreeMap<SlurmKey, SlurmState>) -> BTreeMap<String, (String, u32)> {
    let mut out = BTreeMap::new();
    for sub in &subs.submissions {
        for a in &sub.arrays {
            for (i, id) in &a.elements {
                if queue.get(&(a.slurm_job.clone(), Some(*i))).is_some_and(SlurmState::is_live) {
                    out.insert(id.clone(), (a.slurm_job.clone(), *i));
                }
            }
        }
    }
    out
}
