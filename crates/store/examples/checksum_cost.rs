//! What the `content_sha256` checksum costs: a stored `result.h5` and `packing.h5` are read
//! once and written again `reps` times into a scratch directory; each write is timed whole
//! (its commit computes the checksum), and the checksum alone is timed as a reader computes
//! it again (`H5Reader::verify`, the file's open subtracted). CPU time of this thread
//! (`CLOCK_THREAD_CPUTIME_ID`; libhdf5 runs in it), medians over the repetitions.
//!
//! `cargo run --release -p kappa-store --example checksum_cost -- RESULT.h5 PACKING.h5 [REPS]`

use std::path::Path;

use kappa_store::h5::H5Reader;
use kappa_store::{STORE_FORMAT_VERSION, read_packing, read_stored_result, write_packing, write_stored_result};

/// CPU time this thread has run \[s\].
fn cpu() -> f64 {
    let mut t = libc::timespec { tv_sec: 0, tv_nsec: 0 };
    // SAFETY: `t` is a valid timespec for the call to fill.
    let status = unsafe { libc::clock_gettime(libc::CLOCK_THREAD_CPUTIME_ID, &mut t) };
    assert_eq!(status, 0, "clock_gettime");
    t.tv_sec as f64 + t.tv_nsec as f64 * 1e-9
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

/// Medians of (the whole write, the open of the written file, open and checksum) over `reps`.
fn measure(reps: usize, write: impl Fn(&Path), dir: &Path, name: &str) -> (f64, f64, f64) {
    let (mut whole, mut opened, mut verified) = (Vec::new(), Vec::new(), Vec::new());
    for k in 0..reps {
        let path = dir.join(format!("{k}")).join(name);
        let t = cpu();
        write(&path);
        whole.push(cpu() - t);
        let t = cpu();
        let r = H5Reader::open(&path, u64::from(STORE_FORMAT_VERSION)).expect("opens");
        opened.push(cpu() - t);
        drop(r);
        let t = cpu();
        let r = H5Reader::open(&path, u64::from(STORE_FORMAT_VERSION)).expect("opens");
        r.verify().expect("verifies");
        verified.push(cpu() - t);
    }
    (median(whole), median(opened), median(verified))
}

fn report(what: &str, bytes: u64, (whole, opened, verified): (f64, f64, f64)) {
    let digest = verified - opened;
    println!(
        "{what} ({:.0} kB): write {:.2} ms, of which the checksum {:.2} ms ({:.0}%); without it {:.2} ms; \
         a reader's open {:.2} ms and verify {:.2} ms",
        bytes as f64 / 1e3,
        whole * 1e3,
        digest * 1e3,
        100.0 * digest / whole,
        (whole - digest) * 1e3,
        opened * 1e3,
        digest * 1e3
    );
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let (result, packing) = (Path::new(&args[1]), Path::new(&args[2]));
    let reps: usize = args.get(3).map_or(21, |r| r.parse().expect("a number of repetitions"));
    let dir = tempfile::tempdir().expect("a scratch directory");
    let stored = read_stored_result(result).expect("a result file");
    let (rec, provenance, params) = read_packing(packing).expect("a packing file");
    println!("{} disks; {reps} repetitions", rec.state.len());
    let r = measure(reps, |p| write_stored_result(p, &stored).expect("written"), dir.path(), "result.h5");
    report("result.h5", std::fs::metadata(result).map_or(0, |m| m.len()), r);
    let p = measure(
        reps,
        |p| write_packing(p, &rec, &provenance, &params).expect("written"),
        dir.path(),
        "packing.h5",
    );
    report("packing.h5", std::fs::metadata(packing).map_or(0, |m| m.len()), p);
}
