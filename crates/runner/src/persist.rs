//! Persistence of packings and results: the HDF5 files of `kappa-store`, read and written
//! through the store directory (a damaged or misplaced file is quarantined and its job runs
//! again); checkpoints are postcard files beside them, sealed with their task id and a
//! checksum.

use std::path::{Path, PathBuf};

use kappa_protocol::cost::JobCost;
use kappa_store::h5::{H5Error, Integrity};
use kappa_store::{LayoutError, PackingRecord, Provenance, StoredResult, paths};

use crate::store::{JobKind, Store, StoreError};

/// The packing file's path.
pub fn packing_path(store: &Store, id: &str) -> PathBuf {
    paths::packing_path(store.root(), id)
}

/// The task result's path.
pub fn result_path(store: &Store, id: &str) -> PathBuf {
    paths::result_path(store.root(), id)
}

/// The task checkpoint's path.
pub fn checkpoint_path(store: &Store, id: &str) -> PathBuf {
    store.job_dir(JobKind::Task, id).join("checkpoint.bin")
}

/// The cost of a task's sessions up to its last checkpoint (`cost.json` beside it): what a
/// resumed task adds its new session to. Kept out of the checkpoint, whose bytes a resumed run
/// must reproduce, because timing is not deterministic.
pub fn session_cost_path(store: &Store, id: &str) -> PathBuf {
    store.job_dir(JobKind::Task, id).join("cost.json")
}

/// Writes the cost of a task's sessions so far, atomically.
pub fn save_session_cost(store: &Store, id: &str, cost: &JobCost) -> Result<(), StoreError> {
    let path = session_cost_path(store, id);
    let text = serde_json::to_vec(cost).expect("a cost always serializes");
    kappa_store::write_atomic(&path, &text).map_err(|e| StoreError::Corrupt { path, message: e.to_string() })
}

/// The cost of a task's earlier sessions: `None` when there is none, or when the file cannot
/// be read (a cost only informs: the task is not held up for it, and the reason is returned
/// for its log).
pub fn load_session_cost(store: &Store, id: &str) -> (Option<JobCost>, Option<String>) {
    let path = session_cost_path(store, id);
    match std::fs::read(&path) {
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => (None, None),
        Err(e) => (None, Some(format!("{}: {e}", path.display()))),
        Ok(bytes) => match serde_json::from_slice(&bytes) {
            Ok(cost) => (Some(cost), None),
            Err(e) => (None, Some(format!("{}: {e}", path.display()))),
        },
    }
}

fn layout_err(path: &Path, e: LayoutError) -> StoreError {
    StoreError::Corrupt {
        path: path.to_owned(),
        message: e.to_string(),
    }
}

/// Writes a packing file.
pub fn save_packing(store: &Store, rec: &PackingRecord, provenance: &Provenance, params_json: &str) -> Result<(), StoreError> {
    let path = packing_path(store, &rec.id);
    kappa_store::write_packing(&path, rec, provenance, params_json).map_err(|e| layout_err(&path, e))
}

/// Whether a failure to read a store file means the file is damaged (and is to be set
/// aside and its job redone) rather than unreadable for a reason of its own: a newer
/// format is never touched, and an I/O error (permissions, a full disk) is reported.
fn is_damage(e: &LayoutError) -> bool {
    !matches!(e, LayoutError::H5(H5Error::NewerFormat { .. } | H5Error::Io { .. }))
}

/// Reads a file with `read`, checks what it says it is with `identity`, and on damage
/// (a checksum that fails, a truncated file, another job's file) quarantines it: the
/// job then reads as not done, so that it runs again.
fn load_checked<T>(
    store: &Store,
    id: &str,
    path: &Path,
    read: impl FnOnce(&Path) -> Result<T, LayoutError>,
    identity: impl FnOnce(&T) -> Option<String>,
) -> Result<Option<T>, StoreError> {
    if !path.exists() {
        return Ok(None);
    }
    let reason = match read(path) {
        Ok(v) => match identity(&v) {
            None => return Ok(Some(v)),
            Some(other) => other,
        },
        Err(e) if is_damage(&e) => e.to_string(),
        Err(e) => return Err(layout_err(path, e)),
    };
    store.quarantine(id, path, &reason)?;
    Ok(None)
}

/// Reads a packing file, if present and sound (see [`load_result`]).
pub fn load_packing(store: &Store, id: &str) -> Result<Option<PackingRecord>, StoreError> {
    let path = packing_path(store, id);
    load_checked(
        store,
        id,
        &path,
        |p| kappa_store::read_packing(p).map(|(rec, _, _)| rec),
        |rec| (rec.id != id).then(|| format!("it holds packing {} (seed {}), not {id}", rec.id, rec.seed)),
    )
}

/// Writes a task result file.
pub fn save_result(store: &Store, id: &str, rec: &StoredResult) -> Result<(), StoreError> {
    let path = result_path(store, id);
    kappa_store::write_stored_result(&path, rec).map_err(|e| layout_err(&path, e))
}

/// Reads a task result file, if present and sound: its checksum holds (or it predates
/// checksums) and it is the result of task `id`. A damaged or misplaced file is moved to
/// `quarantine/` (a store notice says so) and reads as absent, so the task runs again.
pub fn load_result(store: &Store, id: &str) -> Result<Option<StoredResult>, StoreError> {
    let path = result_path(store, id);
    load_checked(
        store,
        id,
        &path,
        |p| kappa_store::read_stored_result(p),
        |r| (r.result.task_id != id).then(|| format!("it holds the result of task {} (omega {}), not of {id}", r.result.task_id, r.result.omega)),
    )
}

/// Magic opening a checkpoint file that carries its task id and checksum.
const CHECKPOINT_MAGIC: &[u8; 24] = b"kappa checkpoint sha256\n";

fn checkpoint_digest(id: &str, payload: &[u8]) -> [u8; 32] {
    use sha2::{Digest, Sha256};
    let mut h = Sha256::new();
    h.update((id.len() as u64).to_le_bytes());
    h.update(id.as_bytes());
    h.update(payload);
    h.finalize().into()
}

/// A checkpoint's bytes as stored: the magic, the SHA-256 of the task id and the payload,
/// the id's length (u32 LE) and the id, then the payload.
pub fn seal_checkpoint(id: &str, payload: &[u8]) -> Vec<u8> {
    let mut out = Vec::with_capacity(payload.len() + 64 + id.len());
    out.extend_from_slice(CHECKPOINT_MAGIC);
    out.extend_from_slice(&checkpoint_digest(id, payload));
    out.extend_from_slice(&(id.len() as u32).to_le_bytes());
    out.extend_from_slice(id.as_bytes());
    out.extend_from_slice(payload);
    out
}

/// The payload of a stored checkpoint of task `id`, its checksum and id checked; a
/// checkpoint from before checksums (no magic) is returned as it is, unverified.
pub fn open_checkpoint<'a>(id: &str, bytes: &'a [u8]) -> Result<(&'a [u8], Integrity), String> {
    let Some(rest) = bytes.strip_prefix(CHECKPOINT_MAGIC.as_slice()) else {
        return Ok((bytes, Integrity::Unverified));
    };
    let truncated = || "truncated checkpoint".to_owned();
    let (digest, rest) = rest.split_at_checked(32).ok_or_else(truncated)?;
    let (len, rest) = rest.split_at_checked(4).ok_or_else(truncated)?;
    let len = u32::from_le_bytes(len.try_into().expect("4 bytes")) as usize;
    let (stored_id, payload) = rest.split_at_checked(len).ok_or_else(truncated)?;
    if stored_id != id.as_bytes() {
        return Err(format!("the checkpoint of task {}, not of {id}", String::from_utf8_lossy(stored_id)));
    }
    if digest != checkpoint_digest(id, payload) {
        return Err("its content does not match its checksum (damaged)".into());
    }
    Ok((payload, Integrity::Verified))
}
