//! Content ids: a task is named by a hash of its fully resolved parameters, so editing a
//! sweep file to add a frequency or a seed reuses what is done, and changing a physical
//! parameter does not.

use serde::Serialize;
use sha2::{Digest, Sha256};

/// Version of the result-store format; part of every id, so a new format never mistakes an
/// old result for its own (defined by the store).
pub use kappa_store::STORE_FORMAT_VERSION;

/// The id of a `kind` of task with parameters `params`: the first 16 bytes of
/// `SHA-256("kappa/<format>/<kind>\0" + canonical JSON)`, in hex.
///
/// Canonical JSON here is serde_json's output for kappa's own structs: fields in declaration
/// order, maps as `BTreeMap` (sorted), floats in their shortest round-trip form. A test pins a
/// known id so that an accidental change (a field reordered, a dependency enabling
/// `serde_json/preserve_order`) cannot silently rename every task.
pub fn content_id(kind: &str, params: &impl Serialize) -> String {
    let json = serde_json::to_vec(params).expect("kappa's parameter structs always serialize");
    let mut h = Sha256::new();
    h.update(format!("kappa/{STORE_FORMAT_VERSION}/{kind}\0").as_bytes());
    h.update(&json);
    let digest = h.finalize();
    digest[..16].iter().map(|b| format!("{b:02x}")).collect()
}
