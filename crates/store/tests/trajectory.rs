//! A trajectory written by kappa is read back by the official `mcap` Python package.

use std::collections::BTreeMap;
use std::process::Command;

use kappa_store::{Colouring, DiskFrame, Scalars, TrajectoryWriter};

fn python_has_mcap() -> bool {
    Command::new("python3")
        .args(["-c", "import mcap.reader"])
        .output()
        .map(|o| o.status.success())
        .unwrap_or(false)
}

#[test]
fn python_mcap_reads_back_counts_schemas_and_values() {
    if !python_has_mcap() {
        assert!(
            std::env::var("KAPPA_REQUIRE_TOOLS").as_deref() != Ok("1"),
            "python3 `mcap` package missing (tests/setup.sh installs it)"
        );
        eprintln!("skipped: python3 `mcap` package not installed");
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("traj.mcap");
    let mut meta = BTreeMap::new();
    meta.insert("task".to_owned(), "abc123".to_owned());
    let mut w = TrajectoryWriter::create(&path, &meta).unwrap();
    assert!(!path.exists(), "nothing visible before finish");
    let n = 50;
    let x: Vec<f64> = (0..n).map(|i| 5.0 + 0.3 * i as f64).collect();
    let y: Vec<f64> = (0..n).map(|i| 0.1 * i as f64).collect();
    let radius: Vec<f64> = (0..n).map(|i| if i % 2 == 0 { 0.5 } else { 0.7 }).collect();
    let disp: Vec<f64> = (0..n).map(|i| (i as f64 - 25.0) * 1e-3).collect();
    for k in 0..7u64 {
        let t = 0.25 * k as f64;
        w.write_scalars(&Scalars {
            step: 250 * k,
            time: t,
            r_in: 4.5 - 0.05 * t.sin(),
            force_inner: 12.5,
            force_outer: -3.0,
            contacts_inner: 20,
            contacts_outer: 90,
            kinetic: 1e-3,
            potential: 2.0,
            max_force: 0.5,
        })
        .unwrap();
        if k % 2 == 0 {
            let colouring = if k == 0 {
                Colouring::Species
            } else {
                Colouring::Signed { values: &disp, scale: 0.02 }
            };
            w.write_frame(&DiskFrame {
                time: t,
                x: &x,
                y: &y,
                radius: &radius,
                r_in: 4.5,
                r_out: 20.0,
                colouring,
                motion: None,
            })
            .unwrap();
        }
    }
    let bad = w.write_frame(&DiskFrame {
        time: 2.0,
        x: &x,
        y: &y[..3],
        radius: &radius,
        r_in: 4.5,
        r_out: 20.0,
        colouring: Colouring::Species,
        motion: None,
    });
    assert!(bad.is_err(), "mismatched arrays are an error");
    w.finish().unwrap();
    let script = r#"
import json, sys
from mcap.reader import make_reader
counts, schemas, last = {}, {}, {}
with open(sys.argv[1], "rb") as f:
    reader = make_reader(f)
    for schema, channel, message in reader.iter_messages():
        counts[channel.topic] = counts.get(channel.topic, 0) + 1
        schemas[channel.topic] = (schema.name, schema.encoding, channel.message_encoding)
        last[channel.topic] = json.loads(message.data)
        json.loads(schema.data)
    meta = {m.name: dict(m.metadata) for m in reader.iter_metadata()}
    summary = reader.get_summary()
    compression = sorted({c.compression for c in summary.chunk_indexes})
scene = last["/disks"]["entities"][0]
print(json.dumps({"counts": counts, "schemas": schemas, "meta": meta, "compression": compression,
                  "spheres": len(scene["spheres"]), "lines": len(scene["lines"]),
                  "first_x": scene["spheres"][0]["pose"]["position"]["x"],
                  "last_step": last["/scalars"]["step"]}))
"#;
    let out = Command::new("python3").arg("-c").arg(script).arg(&path).output().unwrap();
    assert!(out.status.success(), "python failed: {}", String::from_utf8_lossy(&out.stderr));
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(v["counts"]["/scalars"], 7);
    assert_eq!(v["counts"]["/disks"], 4);
    assert_eq!(v["schemas"]["/disks"][0], "foxglove.SceneUpdate");
    assert_eq!(v["schemas"]["/disks"][1], "jsonschema");
    assert_eq!(v["schemas"]["/disks"][2], "json");
    assert_eq!(v["schemas"]["/scalars"][0], "kappa.Scalars");
    assert_eq!(v["meta"]["kappa"]["task"], "abc123");
    assert_eq!(v["compression"], serde_json::json!(["zstd"]));
    assert_eq!(v["spheres"], n);
    assert_eq!(v["lines"], 2);
    assert_eq!(v["first_x"], 5.0);
    assert_eq!(v["last_step"], 1500);
}
