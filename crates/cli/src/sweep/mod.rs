//! Sweep commands: `check`, `plan`, `run`, `status`, `explain`, `export csv`, `task`,
//! `report`, `clean`; one file each, and `load` for what they share.

mod check;
mod clean;
mod explain;
mod export;
mod load;
mod plan;
mod report;
mod run;
mod status;
mod task;

pub use check::{CheckArgs, check};
pub use clean::{CleanArgs, clean};
pub use explain::{ExplainArgs, explain};
pub use export::{ExportArgs, export};
pub(crate) use load::{load, results_dir, sweeps_at};
pub use plan::{PlanArgs, plan};
pub use report::{ReportArgs, report};
pub use run::{RunArgs, run};
pub use status::{StatusArgs, status};
pub use task::{TaskArgs, task};
