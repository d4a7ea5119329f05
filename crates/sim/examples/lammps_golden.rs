//! Generator of `tests/data/lammps_golden.json`: a small pressed packing run through Debian's
//! `lmp` (29 Sep 2021, GRANULAR), with LAMMPS's step-0 forces and its state after a drive, so
//! that the parity check also runs where LAMMPS is not installed.
//!
//! `cargo run --release -p kappa-sim --example lammps_golden` (needs `lmp` on PATH).

use kappa_sim::{PackingParams, SimParams, prepare_packing};
use std::fmt::Write as _;
use std::process::Command;

#[path = "../tests/support/golden.rs"]
mod golden;
use golden::{Golden, Row};

fn parse_dump(text: &str) -> Vec<(u64, Vec<Row>)> {
    let lines: Vec<&str> = text.lines().collect();
    let mut out = Vec::new();
    let mut i = 0;
    while i < lines.len() {
        if lines[i].starts_with("ITEM: TIMESTEP") {
            let step: u64 = lines[i + 1].trim().parse().expect("timestep");
            let n: usize = lines[i + 3].trim().parse().expect("atom count");
            let mut k = i;
            while !lines[k].starts_with("ITEM: ATOMS") {
                k += 1;
            }
            let rows = lines[k + 1..k + 1 + n]
                .iter()
                .map(|l| {
                    let v: Vec<f64> = l.split_whitespace().map(|w| w.parse().expect("number")).collect();
                    Row {
                        id: v[0] as u64,
                        x: v[1],
                        y: v[2],
                        vx: v[3],
                        vy: v[4],
                        fx: v[5],
                        fy: v[6],
                    }
                })
                .collect();
            out.push((step, rows));
            i = k + 1 + n;
        } else {
            i += 1;
        }
    }
    out
}

fn main() {
    let (n, steps, delta, omega, dt, press) = (200usize, 500u64, 0.1, 2.0 * std::f64::consts::PI / 0.4, 1e-3, 0.08);
    let mut pp = PackingParams::new(n, 0.88, 21);
    pp.ftol_final = 1e-8;
    let (mut state, _) = prepare_packing(&pp, &SimParams::default()).expect("packing");
    state.r_in += press;
    let sorted = state.sorted_by_id();
    let dir = std::env::temp_dir().join(format!("kappa-golden-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("scratch dir");
    let l = state.r_out + 1.0;
    let mut data = format!(
        "kappa golden\n\n{n} atoms\n1 atom types\n\n{} {} xlo xhi\n{} {} ylo yhi\n-0.5 0.5 zlo zhi\n\nAtoms # sphere\n\n",
        -l, l, -l, l
    );
    for d in &sorted {
        writeln!(data, "{} 1 {:.17e} 1 {:.17e} {:.17e} 0", d.id, 2.0 * d.radius, d.x, d.y).expect("write");
    }
    std::fs::write(dir.join("data.lmp"), data).expect("data file");
    let deck = format!(
        "units lj\ndimension 2\natom_style sphere\nboundary f f p\nnewton off\ncomm_modify vel yes\n\
         read_data data.lmp\nset group all mass 1.0\n\
         variable rin0 equal {rin0:.17e}\nvariable delta equal {delta:.17e}\nvariable omega equal {omega:.17e}\n\
         variable period equal 2*PI/v_omega\nvariable rin equal v_rin0-v_delta*sin(2*PI*time/v_period)\n\
         region inner cylinder z 0 0 v_rin INF INF side out units box\n\
         region outer cylinder z 0 0 {rout:.17e} INF INF side in units box\n\
         pair_style gran/hertz/history 2e4 0 500 0 0 0\npair_coeff * *\nneighbor 0.3 bin\ntimestep {dt:.17e}\n\
         fix 1 all wall/gran/region hertz/history 2e4 0 500 0 0 0 region inner\n\
         fix 2 all wall/gran/region hertz/history 2e4 0 500 0 0 0 region outer\n\
         fix 3 all nve/sphere\nfix 4 all viscous 0.9\nfix 5 all enforce2d\n\
         dump 1 all custom {steps} dump.txt id x y vx vy fx fy\ndump_modify 1 format float %.17g sort id\n\
         run {steps}\n",
        rin0 = state.r_in,
        rout = state.r_out
    );
    std::fs::write(dir.join("in.drive"), deck).expect("deck");
    let out = Command::new("lmp")
        .args(["-in", "in.drive", "-log", "log.lammps"])
        .current_dir(&dir)
        .output()
        .expect("run lmp");
    assert!(out.status.success(), "lmp failed: {}", String::from_utf8_lossy(&out.stderr));
    let version = String::from_utf8_lossy(&out.stdout).lines().next().unwrap_or("").to_string();
    let dump = std::fs::read_to_string(dir.join("dump.txt")).expect("dump");
    let mut frames = parse_dump(&dump);
    assert_eq!(frames.len(), 2, "two dump frames");
    let (s1, final_state) = frames.pop().expect("final frame");
    let (s0, step0) = frames.pop().expect("step-0 frame");
    assert_eq!((s0, s1), (0, steps));
    let golden = Golden {
        about: "LAMMPS reference for kappa-sim's parity test; regenerate with `cargo run --release -p kappa-sim --example lammps_golden`".into(),
        lammps: version,
        r_in: state.r_in,
        r_out: state.r_out,
        delta,
        omega,
        dt,
        steps,
        id: sorted.iter().map(|d| d.id).collect(),
        x: sorted.iter().map(|d| d.x).collect(),
        y: sorted.iter().map(|d| d.y).collect(),
        radius: sorted.iter().map(|d| d.radius).collect(),
        step0,
        final_state,
    };
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/lammps_golden.json");
    std::fs::create_dir_all(path.parent().expect("parent")).expect("data dir");
    std::fs::write(&path, serde_json::to_string(&golden).expect("json")).expect("write golden");
    let _ = std::fs::remove_dir_all(&dir);
    eprintln!("wrote {}", path.display());
}
