//! Where a results directory keeps each file: the directory and file names, defined once.
//!
//! ```text
//! <results>/
//!   tasks/<task_id>/result.h5        one protocol task: TaskResult + provenance + parameters
//!   packings/<packing_id>/packing.h5 one prepared packing: State, PackingReport, moduli
//!   summary.h5                        per omega point: kappa, gamma0 statistics; the trends
//! ```

use std::path::{Path, PathBuf};

/// Directory of the per-task results, under the results root.
pub const TASKS_DIR: &str = "tasks";
/// Directory of the prepared packings, under the results root.
pub const PACKINGS_DIR: &str = "packings";
/// File name of a task's result, in its task directory.
pub const RESULT_FILE: &str = "result.h5";
/// File name of a prepared packing, in its packing directory.
pub const PACKING_FILE: &str = "packing.h5";
/// File name of the summary, in the results root.
pub const SUMMARY_FILE: &str = "summary.h5";

/// `kind` root attribute of `result.h5`.
pub const KIND_TASK_RESULT: &str = "task_result";
/// `kind` root attribute of `packing.h5`.
pub const KIND_PACKING: &str = "packing";
/// `kind` root attribute of `summary.h5`.
pub const KIND_SUMMARY: &str = "summary";

/// `<root>/tasks/<id>`: the directory of protocol task `id` (its result, log, checkpoints).
pub fn task_dir(root: impl AsRef<Path>, id: &str) -> PathBuf {
    root.as_ref().join(TASKS_DIR).join(id)
}

/// `<root>/packings/<id>`: the directory of packing `id`.
pub fn packing_dir(root: impl AsRef<Path>, id: &str) -> PathBuf {
    root.as_ref().join(PACKINGS_DIR).join(id)
}

/// `<root>/tasks/<id>/result.h5`: the result of protocol task `id`.
pub fn result_path(root: impl AsRef<Path>, id: &str) -> PathBuf {
    task_dir(root, id).join(RESULT_FILE)
}

/// `<root>/packings/<id>/packing.h5`: packing `id`, its preparation report and moduli.
pub fn packing_path(root: impl AsRef<Path>, id: &str) -> PathBuf {
    packing_dir(root, id).join(PACKING_FILE)
}

/// `<root>/summary.h5`: the per-omega statistics and trends.
pub fn summary_path(root: impl AsRef<Path>) -> PathBuf {
    root.as_ref().join(SUMMARY_FILE)
}
