//! HDF5 layer: typed round trips, format checks, atomic creation.

use std::fs;
use std::path::Path;

use kappa_store::h5::{DIGEST_ATTR, FORMAT_ATTR, H5Error, H5Reader, H5Writer, Integrity};

const FORMAT: u64 = 3;

fn entries(dir: &Path) -> Vec<String> {
    let mut names: Vec<String> = fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    names.sort();
    names
}

#[test]
fn every_type_round_trips_bit_for_bit() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("a/b/file.h5");
    let w = H5Writer::create(&path, FORMAT).unwrap();
    let root = w.root().unwrap();
    root.set_f64("nan", f64::NAN).unwrap();
    root.set_f64("neg_inf", f64::NEG_INFINITY).unwrap();
    root.set_f64("tiny", f64::MIN_POSITIVE / 3.0).unwrap();
    root.set_u64("big", u64::MAX).unwrap();
    root.set_i64("neg", i64::MIN).unwrap();
    root.set_bool("yes", true).unwrap();
    root.set_bool("no", false).unwrap();
    root.set_str("text", "ω = 1.90, κ ≈ 2").unwrap();
    root.set_str("empty", "").unwrap();
    root.set_json("list", &vec!["a", "b"]).unwrap();
    let g = root.create_group("profiles").unwrap();
    let sub = g.create_group("radial").unwrap();
    assert_eq!(sub.path(), "/profiles/radial");
    let weird = [f64::NAN, -0.0, 1.0 / 3.0, f64::INFINITY, f64::from_bits(0x7ff8_0000_0000_0abc)];
    sub.write_f64s("f", &weird).unwrap();
    sub.write_f64s("none", &[]).unwrap();
    sub.write_u64s("count", &[0, 7, u64::MAX]).unwrap();
    sub.write_i64s("offsets", &[-3, 0, 3]).unwrap();
    sub.write_bools("ok", &[true, false, true]).unwrap();
    assert!(!path.exists(), "nothing at the final path before commit");
    w.commit().unwrap();
    assert_eq!(entries(path.parent().unwrap()), vec!["file.h5".to_string()], "no temporary left");

    let r = H5Reader::open(&path, FORMAT).unwrap();
    assert_eq!(r.format(), FORMAT);
    let root = r.root().unwrap();
    assert!(root.get_f64("nan").unwrap().is_nan());
    assert_eq!(root.get_f64("neg_inf").unwrap(), f64::NEG_INFINITY);
    assert_eq!(root.get_f64("tiny").unwrap().to_bits(), (f64::MIN_POSITIVE / 3.0).to_bits());
    assert_eq!(root.get_u64("big").unwrap(), u64::MAX);
    assert_eq!(root.get_i64("neg").unwrap(), i64::MIN);
    assert!(root.get_bool("yes").unwrap());
    assert!(!root.get_bool("no").unwrap());
    assert_eq!(root.get_str("text").unwrap(), "ω = 1.90, κ ≈ 2");
    assert_eq!(root.get_str("empty").unwrap(), "");
    assert_eq!(root.get_json::<Vec<String>>("list").unwrap(), vec!["a", "b"]);
    assert!(root.has("profiles") && !root.has("fits"));
    assert!(root.has_attr("text") && !root.has_attr("nope"));
    let sub = root.group("profiles").unwrap().group("radial").unwrap();
    let back = sub.read_f64s("f").unwrap();
    assert_eq!(
        back.iter().map(|v| v.to_bits()).collect::<Vec<_>>(),
        weird.iter().map(|v| v.to_bits()).collect::<Vec<_>>()
    );
    assert!(sub.read_f64s("none").unwrap().is_empty());
    assert_eq!(sub.read_u64s("count").unwrap(), vec![0, 7, u64::MAX]);
    assert_eq!(sub.read_i64s("offsets").unwrap(), vec![-3, 0, 3]);
    assert_eq!(sub.read_bools("ok").unwrap(), vec![true, false, true]);
    assert_eq!(sub.member_names().unwrap(), ["count", "f", "none", "offsets", "ok"]);
}

#[test]
fn errors_name_the_file_and_the_object() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("file.h5");
    let w = H5Writer::create(&path, FORMAT).unwrap();
    w.root().unwrap().create_group("fits").unwrap().set_f64("kappa", 1.0).unwrap();
    assert!(matches!(w.root().unwrap().set_str("bad", "a\0b"), Err(H5Error::Invalid { .. })));
    assert!(w.root().unwrap().create_group("a/b").is_err(), "names are single components");
    w.commit().unwrap();
    let r = H5Reader::open(&path, FORMAT).unwrap();
    let fits = r.root().unwrap().group("fits").unwrap();
    let e = fits.get_f64("gamma0").unwrap_err();
    let text = e.to_string();
    assert!(text.contains("/fits@gamma0") && text.contains("file.h5"), "{text}");
    let e = r.root().unwrap().group("profiles").unwrap_err().to_string();
    assert!(e.contains("/profiles") && e.contains("file.h5"), "{e}");
    let e = fits.get_json::<Vec<String>>("kappa").unwrap_err().to_string();
    assert!(e.contains("/fits@kappa"), "{e}");
    let missing = H5Reader::open(dir.path().join("missing.h5"), FORMAT).unwrap_err().to_string();
    assert!(missing.contains("missing.h5"), "{missing}");
}

#[test]
fn a_newer_format_is_neither_read_nor_overwritten() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("result.h5");
    let w = H5Writer::create(&path, FORMAT + 1).unwrap();
    w.root().unwrap().set_str("marker", "newer").unwrap();
    w.commit().unwrap();
    match H5Reader::open(&path, FORMAT) {
        Err(H5Error::NewerFormat { found, supported, action, .. }) => {
            assert_eq!((found, supported, action), (FORMAT + 1, FORMAT, "read"));
        }
        other => panic!("expected NewerFormat, got {other:?}"),
    }
    let msg = H5Reader::open(&path, FORMAT).unwrap_err().to_string();
    assert!(msg.contains("newer") && msg.contains("result.h5"), "{msg}");
    assert!(matches!(H5Writer::create(&path, FORMAT), Err(H5Error::NewerFormat { action: "overwrite", .. })));
    // The newer file is untouched, and the same or a newer kappa may replace it.
    let r = H5Reader::open(&path, FORMAT + 1).unwrap();
    assert_eq!(r.root().unwrap().get_str("marker").unwrap(), "newer");
    assert_eq!(r.root().unwrap().get_u64(FORMAT_ATTR).unwrap(), FORMAT + 1);
    drop(r);
    H5Writer::create(&path, FORMAT + 1).unwrap().commit().unwrap();
    assert_eq!(entries(dir.path()), vec!["result.h5".to_string()]);
}

#[test]
fn a_file_without_format_is_not_kappa() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("other.h5");
    let f = hdf5::File::create(&path).unwrap();
    f.create_group("x").unwrap();
    drop(f);
    assert!(matches!(H5Reader::open(&path, FORMAT), Err(H5Error::NotKappa { .. })));
    fs::write(dir.path().join("junk.h5"), b"not hdf5").unwrap();
    assert!(matches!(H5Reader::open(dir.path().join("junk.h5"), FORMAT), Err(H5Error::Hdf5 { .. })));
}

#[test]
fn a_dropped_writer_leaves_nothing_behind() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("result.h5");
    {
        let w = H5Writer::create(&path, FORMAT).unwrap();
        let g = w.root().unwrap().create_group("profiles").unwrap();
        g.write_f64s("chi", &[0.1, 0.2]).unwrap();
        assert_eq!(entries(dir.path()).len(), 1, "only the temporary exists while writing");
        // Dropped here without commit: the write is interrupted.
    }
    assert!(entries(dir.path()).is_empty(), "no file and no temporary: {:?}", entries(dir.path()));

    // An interrupted rewrite keeps the old committed file intact.
    let w = H5Writer::create(&path, FORMAT).unwrap();
    w.root().unwrap().set_str("v", "first").unwrap();
    w.commit().unwrap();
    {
        let w = H5Writer::create(&path, FORMAT).unwrap();
        w.root().unwrap().set_str("v", "second, never committed").unwrap();
    }
    assert_eq!(H5Reader::open(&path, FORMAT).unwrap().root().unwrap().get_str("v").unwrap(), "first");
    assert_eq!(entries(dir.path()), vec!["result.h5".to_string()]);
}

/// Regression: a process spawned while a file was being written inherited HDF5's exclusive
/// lock on it, and opening the committed file failed with "unable to lock file, errno = 11"
/// until that process exited (seen when the h5py test ran beside a round trip).
#[test]
fn a_process_spawned_during_a_write_does_not_lock_readers_out() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("result.h5");
    let w = H5Writer::create(&path, FORMAT).unwrap();
    w.root().unwrap().write_f64s("x", &[1.0, 2.0]).unwrap();
    let mut child = match std::process::Command::new("sleep").arg("3").spawn() {
        Ok(c) => c,
        Err(e) => {
            eprintln!("skipped: cannot spawn `sleep`: {e}");
            return;
        }
    };
    w.commit().unwrap();
    let opened = H5Reader::open(&path, FORMAT).map(|r| r.root().unwrap().read_f64s("x").unwrap());
    let _ = child.kill();
    let _ = child.wait();
    assert_eq!(opened.unwrap(), vec![1.0, 2.0]);
}

/// A file with a value of every type kappa writes, committed at `path`.
fn write_sample(path: &Path) {
    let w = H5Writer::create(path, FORMAT).unwrap();
    let root = w.root().unwrap();
    root.set_str("task_id", "abc").unwrap();
    root.set_u64("seed", 7).unwrap();
    root.set_bool("ok", true).unwrap();
    let g = root.create_group("fits").unwrap();
    g.set_f64("kappa", 0.97).unwrap();
    g.write_f64s("profile", &[1.0, 2.0, 0.973_251_234_567_89]).unwrap();
    g.write_i64s("offsets", &[-1, 2]).unwrap();
    g.write_bools("flags", &[true, false]).unwrap();
    w.commit().unwrap();
}

#[test]
fn a_committed_file_verifies_against_its_checksum() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("result.h5");
    write_sample(&path);
    let r = H5Reader::open(&path, FORMAT).unwrap();
    assert!(r.root().unwrap().has_attr(DIGEST_ATTR));
    assert_eq!(r.verify().unwrap(), Integrity::Verified);
}

/// A flipped bit in a stored value (here the last byte of one f64 of a dataset) used to be
/// read as the truth; the checksum now refuses it, naming the file.
#[test]
fn a_flipped_bit_in_a_value_fails_the_checksum() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("result.h5");
    write_sample(&path);
    let mut bytes = fs::read(&path).unwrap();
    let needle = 0.973_251_234_567_89f64.to_le_bytes();
    let at = bytes.windows(8).position(|w| w == needle).expect("the value is stored raw");
    bytes[at] ^= 0x01;
    fs::write(&path, &bytes).unwrap();
    let r = H5Reader::open(&path, FORMAT).unwrap();
    match r.verify() {
        Err(e @ H5Error::Checksum { .. }) => assert!(e.to_string().contains("result.h5"), "{e}"),
        other => panic!("expected a checksum error, got {other:?}"),
    }
}

#[test]
fn a_file_without_a_checksum_reads_as_unverified() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("old.h5");
    let f = hdf5::File::create(&path).unwrap();
    f.new_attr::<u64>().shape(()).create(FORMAT_ATTR).unwrap().write_scalar(&FORMAT).unwrap();
    drop(f);
    let r = H5Reader::open(&path, FORMAT).unwrap();
    assert_eq!(r.verify().unwrap(), Integrity::Unverified);
}
