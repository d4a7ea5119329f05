//! The checksum of a file's content: a SHA-256 over every group, dataset and attribute in a
//! canonical order (object paths sorted; each value with its type and length).

use std::path::Path;

use hdf5::types::VarLenUnicode;

use super::error::H5Error;
use super::scales;

/// Name of the root attribute holding the checksum of a file's content (hex SHA-256).
pub const DIGEST_ATTR: &str = "content_sha256";

/// The attributes HDF5's dimension-scale API keeps on datasets: they hold file addresses and
/// fixed-length strings, so the checksum covers what they mean instead (which datasets are
/// scales, by what name, and which scale each dimension has), not their bytes.
const SCALE_ATTRS: [&str; 4] = ["CLASS", "NAME", "DIMENSION_LIST", "REFERENCE_LIST"];

/// The hex SHA-256 of a file's content: every object under `/` in sorted order, each value
/// tagged with its path, type and length, `content_sha256` itself left out.
pub(super) fn content_digest(file: &hdf5::File, path: &Path) -> Result<String, H5Error> {
    use sha2::{Digest, Sha256};
    let mut h = Sha256::new();
    let group = file.group("/").map_err(|source| H5Error::Hdf5 {
        op: "opening group",
        file: path.to_owned(),
        object: "/".into(),
        source,
    })?;
    digest_group(&mut h, &group, "/", path)?;
    Ok(h.finalize().iter().map(|b| format!("{b:02x}")).collect())
}

fn digest_group(h: &mut sha2::Sha256, group: &hdf5::Group, object: &str, file: &Path) -> Result<(), H5Error> {
    let err = |op: &'static str, object: String| {
        let file = file.to_owned();
        move |source| H5Error::Hdf5 { op, file, object, source }
    };
    feed(h, b"group", object.as_bytes());
    let mut attrs = group.attr_names().map_err(err("listing attributes of", object.to_owned()))?;
    attrs.sort();
    for name in attrs.iter().filter(|n| !(object == "/" && n.as_str() == DIGEST_ATTR)) {
        let at = format!("{object}@{name}");
        let attr = group.attr(name).map_err(err("opening attribute", at.clone()))?;
        digest_container(h, &attr, &at, file)?;
    }
    let mut members = group.member_names().map_err(err("listing members of", object.to_owned()))?;
    members.sort();
    for name in &members {
        let child = if object == "/" { format!("/{name}") } else { format!("{object}/{name}") };
        match group.loc_type_by_name(name).map_err(err("inspecting", child.clone()))? {
            hdf5::LocationType::Group => {
                let g = group.group(name).map_err(err("opening group", child.clone()))?;
                digest_group(h, &g, &child, file)?;
            }
            hdf5::LocationType::Dataset => {
                let ds = group.dataset(name).map_err(err("opening dataset", child.clone()))?;
                digest_container(h, &ds, &child, file)?;
                digest_dataset_attrs(h, &ds, &child, file)?;
            }
            other => {
                return Err(H5Error::Invalid {
                    file: file.to_owned(),
                    object: child,
                    message: format!("a {other:?} has no place in a kappa file"),
                });
            }
        }
    }
    Ok(())
}

/// A dataset's attributes (`units`, `long_name`; files written before datasets had
/// attributes feed nothing here, so their checksums hold), and its dimension scales by
/// meaning ([`SCALE_ATTRS`]).
fn digest_dataset_attrs(h: &mut sha2::Sha256, ds: &hdf5::Dataset, object: &str, file: &Path) -> Result<(), H5Error> {
    let err = |op: &'static str, object: String| {
        let file = file.to_owned();
        move |source| H5Error::Hdf5 { op, file, object, source }
    };
    let mut attrs = ds.attr_names().map_err(err("listing attributes of", object.to_owned()))?;
    attrs.sort();
    let mut scaled = false;
    for name in &attrs {
        if SCALE_ATTRS.contains(&name.as_str()) {
            scaled = true;
            continue;
        }
        let at = format!("{object}@{name}");
        let attr = ds.attr(name).map_err(err("opening attribute", at.clone()))?;
        digest_container(h, &attr, &at, file)?;
    }
    if scaled {
        feed(h, b"dimension_scales", scales::describe(ds.id(), ds.ndim()).as_bytes());
    }
    Ok(())
}

/// Feeds a tag and a length-prefixed byte string (so that no two sequences of values hash
/// alike by running into each other).
fn feed(h: &mut sha2::Sha256, tag: &[u8], bytes: &[u8]) {
    use sha2::Digest;
    h.update((tag.len() as u64).to_le_bytes());
    h.update(tag);
    h.update((bytes.len() as u64).to_le_bytes());
    h.update(bytes);
}

/// One attribute or dataset: its path, then its values by type (the types kappa writes).
fn digest_container(h: &mut sha2::Sha256, c: &hdf5::Container, object: &str, file: &Path) -> Result<(), H5Error> {
    use hdf5::types::{FloatSize, IntSize, TypeDescriptor as TD};
    let err = |op: &'static str| {
        let (file, object) = (file.to_owned(), object.to_owned());
        move |source| H5Error::Hdf5 { op, file, object, source }
    };
    feed(h, b"object", object.as_bytes());
    let shape: Vec<u8> = c.shape().iter().flat_map(|d| (*d as u64).to_le_bytes()).collect();
    feed(h, b"shape", &shape);
    let td = c.dtype().and_then(|t| t.to_descriptor()).map_err(err("reading the type of"))?;
    if c.size() == 0 {
        feed(h, format!("{td}").as_bytes(), &[]);
        return Ok(());
    }
    let bytes: Vec<u8> = match td {
        TD::Float(FloatSize::U8) => c
            .read_raw::<f64>()
            .map_err(err("reading"))?
            .iter()
            .flat_map(|v| v.to_bits().to_le_bytes())
            .collect(),
        TD::Unsigned(IntSize::U8) => c.read_raw::<u64>().map_err(err("reading"))?.iter().flat_map(|v| v.to_le_bytes()).collect(),
        TD::Integer(IntSize::U8) => c.read_raw::<i64>().map_err(err("reading"))?.iter().flat_map(|v| v.to_le_bytes()).collect(),
        TD::Boolean => c.read_raw::<bool>().map_err(err("reading"))?.iter().map(|&v| u8::from(v)).collect(),
        TD::VarLenUnicode => {
            let mut out = Vec::new();
            for v in c.read_raw::<VarLenUnicode>().map_err(err("reading"))? {
                out.extend((v.len() as u64).to_le_bytes());
                out.extend(v.as_bytes());
            }
            out
        }
        other => {
            return Err(H5Error::Invalid {
                file: file.to_owned(),
                object: object.to_owned(),
                message: format!("type {other} is not one kappa writes"),
            });
        }
    };
    feed(h, format!("{td}").as_bytes(), &bytes);
    Ok(())
}
