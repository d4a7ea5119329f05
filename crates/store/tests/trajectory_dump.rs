//! Trajectory segments as LAMMPS dumps (for OVITO): every value written reads back exactly
//! through kappa-lammps's dump reader, with the wall radii, types by size, and the chosen
//! formats' files only.

use std::collections::BTreeMap;

use kappa_lammps::{DumpReader, Walls};
use kappa_store::{Colouring, DiskFrame, Motion, TrajectoryFormat, TrajectoryWriter};

struct Disks {
    id: Vec<u64>,
    x: Vec<f64>,
    y: Vec<f64>,
    radius: Vec<f64>,
    vx: Vec<f64>,
    vy: Vec<f64>,
    fx: Vec<f64>,
    fy: Vec<f64>,
}

fn disks(n: usize, k: u64) -> Disks {
    let f = |a: f64| (0..n).map(move |i| a * (i as f64 + 1.0) / 3.0 + k as f64 * 1e-3);
    Disks {
        // Ids not in storage order, as after a neighbour-list sort.
        id: (0..n as u64).map(|i| (i * 7) % n as u64 + 1).collect(),
        x: f(0.9).collect(),
        y: f(-0.4).collect(),
        radius: (0..n).map(|i| if i % 3 == 0 { 0.7 } else { 0.5 }).collect(),
        vx: f(1e-3).collect(),
        vy: f(-2e-3).collect(),
        fx: f(0.25).collect(),
        fy: f(-1.0 / 7.0).collect(),
    }
}

fn frame<'a>(d: &'a Disks, step: u64, r_in: f64) -> DiskFrame<'a> {
    DiskFrame {
        time: step as f64 * 1e-3,
        x: &d.x,
        y: &d.y,
        radius: &d.radius,
        r_in,
        r_out: 20.0 + 1.0 / 3.0,
        colouring: Colouring::Species,
        motion: Some(Motion {
            step,
            id: &d.id,
            vx: &d.vx,
            vy: &d.vy,
            fx: &d.fx,
            fy: &d.fy,
        }),
    }
}

#[test]
fn a_dump_segment_reads_back_every_value_and_the_wall_radii() {
    let dir = tempfile::tempdir().unwrap();
    let stem = dir.path().join("000000000000-train");
    let mut w = TrajectoryWriter::create_segment(&stem, &BTreeMap::new(), TrajectoryFormat::LammpsDump).unwrap();
    let n = 11;
    let written: Vec<(u64, f64, Disks)> = (0..3).map(|k| (2000 * k, 4.5 - 0.01 * k as f64, disks(n, k))).collect();
    for (step, r_in, d) in &written {
        w.write_frame(&frame(d, *step, *r_in)).unwrap();
    }
    let dump = stem.with_extension("dump");
    assert!(!dump.exists(), "nothing visible before finish");
    assert_eq!(w.finish().unwrap(), vec![dump.clone()]);
    assert!(!stem.with_extension("mcap").exists(), "no MCAP file for \"lammps-dump\"");
    let text = std::fs::read_to_string(&dump).unwrap();
    assert!(text.starts_with("ITEM: TIME\n"), "OVITO and LAMMPS want an ITEM line first:\n{text}");
    assert!(text.contains("\nITEM: ATOMS id type radius x y vx vy fx fy\n"));
    let frames: Vec<_> = DumpReader::open(&dump).unwrap().map(Result::unwrap).collect();
    assert_eq!(frames.len(), 3);
    for (f, (step, r_in, d)) in frames.iter().zip(&written) {
        assert_eq!(f.timestep, *step);
        assert_eq!(f.time, Some(*step as f64 * 1e-3));
        assert_eq!(
            f.walls,
            Some(Walls {
                r_in: *r_in,
                r_out: 20.0 + 1.0 / 3.0
            })
        );
        // The box holds the outer wall and a disk pressed into it, as kappa's data files.
        assert_eq!(f.bounds.hi, [20.0 + 1.0 / 3.0 + 1.4, 20.0 + 1.0 / 3.0 + 1.4, 0.5]);
        assert_eq!(f.id, d.id);
        assert_eq!((&f.x, &f.y), (&d.x, &d.y));
        assert_eq!(f.radius.as_ref(), Some(&d.radius));
        let types: Vec<u32> = d.radius.iter().map(|&r| if r == 0.5 { 1 } else { 2 }).collect();
        assert_eq!(f.atom_type.as_ref(), Some(&types));
        assert_eq!((f.vx.as_ref(), f.vy.as_ref()), (Some(&d.vx), Some(&d.vy)));
        assert_eq!((f.fx.as_ref(), f.fy.as_ref()), (Some(&d.fx), Some(&d.fy)));
    }
}

#[test]
fn both_writes_an_mcap_and_a_dump_per_segment_and_true_still_means_mcap() {
    let dir = tempfile::tempdir().unwrap();
    let stem = dir.path().join("seg");
    let mut w = TrajectoryWriter::create_segment(&stem, &BTreeMap::new(), TrajectoryFormat::Both).unwrap();
    let d = disks(5, 0);
    w.write_frame(&frame(&d, 0, 4.0)).unwrap();
    let paths = w.finish().unwrap();
    assert_eq!(paths, vec![stem.with_extension("mcap"), stem.with_extension("dump")]);
    assert!(paths.iter().all(|p| p.exists()));
    // A frame without the disks' motion cannot be a LAMMPS dump frame.
    let mut w = TrajectoryWriter::create_segment(dir.path().join("bad"), &BTreeMap::new(), TrajectoryFormat::LammpsDump).unwrap();
    let err = w
        .write_frame(&DiskFrame {
            motion: None,
            ..frame(&d, 0, 4.0)
        })
        .unwrap_err();
    assert!(err.to_string().contains("bad.dump"), "names the file: {err}");
    let parse = |v: &str| serde_json::from_str::<TrajectoryFormat>(v);
    assert_eq!(parse("true").unwrap(), TrajectoryFormat::Mcap);
    assert_eq!(parse("false").unwrap(), TrajectoryFormat::None);
    assert_eq!(parse("\"lammps-dump\"").unwrap(), TrajectoryFormat::LammpsDump);
    assert_eq!(parse("\"both\"").unwrap(), TrajectoryFormat::Both);
    let e = parse("\"ovito\"").unwrap_err().to_string();
    assert!(e.contains("\"mcap\", \"lammps-dump\", \"both\""), "says what is valid: {e}");
}
