//! One point's fully resolved parameters ([`PointParams`]), the checks of their values and
//! combinations ([`check_point`]), and which of them an axis may vary ([`axis_paths`]).

use kappa_protocol::ProtocolParams;
use serde::{Deserialize, Serialize};

use crate::schema::{Analysis, Experiment, Packing, System, Units};

/// Every parameter of one point except the seed and `omega`, fully resolved.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PointParams {
    /// The material and container.
    pub system: System,
    /// Packing preparation.
    pub packing: Packing,
    /// Units.
    pub units: Units,
    /// Protocol.
    pub protocol: ProtocolParams,
    /// Analysis.
    pub analysis: Analysis,
    /// The experiment (absent from the serialization when dynamic, so that the dynamic
    /// points serialize, and their aggregates are named, as before the static kind existed).
    #[serde(default, skip_serializing_if = "Experiment::is_dynamic")]
    pub experiment: Experiment,
}

/// One problem found by a check, before it is placed in the text.
#[derive(Debug, Clone, PartialEq)]
pub struct Problem {
    /// Dotted key path.
    pub path: String,
    /// What is wrong.
    pub message: String,
    /// What would be valid.
    pub help: Option<String>,
}

pub(crate) fn problem(path: &str, message: impl Into<String>, help: impl Into<String>) -> Problem {
    Problem {
        path: path.to_owned(),
        message: message.into(),
        help: Some(help.into()),
    }
}

fn finite_in(path: &str, v: f64, lo: f64, hi: f64, what: &str, out: &mut Vec<Problem>) {
    if !(v.is_finite() && v > lo && v < hi) {
        let message = if v.is_nan() {
            "NaN is not a number".to_owned()
        } else {
            format!("{v} is out of range")
        };
        out.push(problem(path, message, format!("{what}: a number in ({lo}, {hi})")));
    }
}

/// The unit of a sweep-file key, from the store's one table of units.
fn unit(key: &str) -> &'static str {
    kappa_store::units::units_of(key).unwrap_or("?")
}

/// Checks the values of one fully resolved point (the file's values with axis overrides).
pub fn check_point(p: &PointParams) -> Vec<Problem> {
    let mut out = Vec::new();
    let s = &p.system;
    if !(10..=50_000_000).contains(&s.n) {
        out.push(problem("system.n", format!("{} disks", s.n), "between 10 and 50,000,000 disks"));
    }
    finite_in(
        "system.radius_small",
        s.radius_small,
        0.0,
        1e6,
        &format!("a radius [{}]", unit("system.radius_small")),
        &mut out,
    );
    finite_in(
        "system.radius_large",
        s.radius_large,
        0.0,
        1e6,
        &format!("a radius [{}]", unit("system.radius_large")),
        &mut out,
    );
    if s.radius_small > s.radius_large {
        out.push(problem(
            "system.radius_small",
            format!("{} is larger than radius_large = {}", s.radius_small, s.radius_large),
            "radius_small <= radius_large",
        ));
    }
    finite_in(
        "system.r0",
        s.r0,
        0.0,
        1e9,
        &format!("the initial inner radius [{}]", unit("system.r0")),
        &mut out,
    );
    finite_in("system.mass", s.mass, 0.0, 1e12, "a mass", &mut out);
    finite_in("system.kn", s.kn, 0.0, 1e15, &format!("a stiffness [{}]", unit("system.kn")), &mut out);
    if !(s.gamma_n.is_finite() && s.gamma_n >= 0.0) {
        out.push(problem(
            "system.gamma_n",
            format!("{}", s.gamma_n),
            format!("a damping coefficient >= 0 [{}]", unit("system.gamma_n")),
        ));
    }
    if !(s.nu.is_finite() && s.nu >= 0.0) {
        out.push(problem(
            "system.nu",
            format!("{}", s.nu),
            format!("a viscous coefficient >= 0 [{}]", unit("system.nu")),
        ));
    }
    if let Some(dt) = s.dt {
        finite_in("system.dt", dt, 0.0, 1.0, "a time step [time]; leave it out for the default", &mut out);
    }
    // Jamming of this 50:50 mixture of size ratio 1.4 is near phi = 0.84; the triangular
    // close packing of equal disks, 0.9069 (PHI_MAX), is where the packing preparation stops.
    let phi_max = kappa_sim::PHI_MAX;
    if !(s.phi.is_finite() && s.phi > 0.80 && s.phi < phi_max) {
        let why = if s.phi.is_nan() {
            "not a number (NaN)".to_owned()
        } else if s.phi.is_infinite() {
            "not finite".to_owned()
        } else if s.phi >= phi_max {
            format!("at or above {phi_max:.4}, the triangular close packing: no disk packing reaches it")
        } else {
            "below jamming (about 0.84 for this mixture) the packing is not a solid".to_owned()
        };
        out.push(problem(
            "system.phi",
            format!("packing fraction {}: {why}", s.phi),
            format!("a packing fraction in (0.80, {phi_max:.4}); the paper uses about 0.88"),
        ));
    }
    let k = &p.packing;
    if !(k.start_phi.is_finite() && k.start_phi > 0.0 && k.start_phi <= 0.5) {
        out.push(problem(
            "packing.start_phi",
            format!("{}", k.start_phi),
            "a dilute packing fraction in (0, 0.5] (random placement without overlaps)",
        ));
    }
    finite_in("packing.phi_step", k.phi_step, 0.0, 0.05, "a packing-fraction increment", &mut out);
    finite_in("packing.force_tolerance", k.force_tolerance, 0.0, 1.0, "a force tolerance", &mut out);
    let u = &p.units;
    if let Some(c) = u.c_d.value() {
        finite_in("units.c_d", c, 0.0, 1e12, "a sound speed [length/time]; leave it out to measure it", &mut out);
    }
    if !(100..=1_000_000).contains(&u.moduli_n) {
        out.push(problem("units.moduli_n", format!("{}", u.moduli_n), "between 100 and 1,000,000 disks"));
    }
    finite_in("units.moduli_strain", u.moduli_strain, 0.0, 0.01, "a small strain", &mut out);
    finite_in(
        "units.annulus_inflate",
        u.annulus_inflate,
        0.0,
        10.0,
        "the inner wall's inflation before the annulus measurement [length]",
        &mut out,
    );
    // The drive's settings are checked only where there is a drive; a static inflation needs
    // a positive `inflate` (and the reach below, with no amplitude).
    if p.experiment.is_dynamic() {
        if let Err(e) = p.protocol.validate() {
            out.push(problem(&format!("protocol.{}", e.field), format!("{} is not allowed", e.value), e.expected));
        }
    } else {
        finite_in(
            "protocol.inflate",
            p.protocol.inflate,
            0.0,
            1e9,
            "the static inflation Delta [length]",
            &mut out,
        );
    }
    // Geometry: the inflated, oscillating inner wall must stay well inside the outer one.
    let r_out = kappa_sim::outer_radius(s.n as usize, s.phi, s.radius_small, s.radius_large, s.r0);
    let amplitude = if p.experiment.is_dynamic() { p.protocol.amplitude } else { 0.0 };
    let reach = s.r0 + p.protocol.inflate + amplitude;
    if r_out.is_finite() && reach > r_out - 4.0 * s.radius_large {
        out.push(problem(
            "protocol.inflate",
            format!("r0 + inflate + amplitude = {reach:.4} reaches the outer wall region (r_out = {r_out:.4})"),
            format!(
                "keep r0 + inflate + amplitude below r_out - 4 radius_large = {:.4}",
                r_out - 4.0 * s.radius_large
            ),
        ));
    }
    let a = &p.analysis;
    if !(3..=10_000).contains(&a.bands) {
        out.push(problem("analysis.bands", format!("{} bands", a.bands), "between 3 and 10000 bands"));
    } else if f64::from(s.n) / f64::from(a.bands) < 10.0 {
        out.push(problem(
            "analysis.bands",
            format!("{} bands for {} disks", a.bands, s.n),
            "at least 10 disks per band on average",
        ));
    }
    let fitted = || {
        let names: Vec<String> = kappa_analysis::ModelKind::FITTED.iter().map(|m| format!("\"{m}\"")).collect();
        format!("a list from [{}]", names.join(", "))
    };
    if a.models.is_empty() {
        out.push(problem("analysis.models", "no model", fitted()));
    }
    for m in a.models.iter().filter(|m| !m.is_fitted()) {
        out.push(problem("analysis.models", format!("\"{m}\" is not fitted by tasks"), fitted()));
    }
    let mut m = a.models.clone();
    m.sort();
    m.dedup();
    if m.len() != a.models.len() {
        out.push(problem(
            "analysis.models",
            "a model is listed twice",
            "each of \"exact\", \"closed\" at most once",
        ));
    }
    finite_in("analysis.eps", a.eps, -5.0, 5.0, "the exponent of gamma(chi)", &mut out);
    out
}

/// The parameters a static experiment uses besides `[system]`, `[packing]` and `[units]`:
/// the only `[protocol]` and `[analysis]` axes a static sweep may have.
pub const STATIC_PARAMETERS: [&str; 4] = ["protocol.inflate", "protocol.fire_round_off", "protocol.fire_plateau_checks", "analysis.bands"];

/// Whether a static experiment's result depends on the parameter at `path`.
pub fn used_by_static(path: &str) -> bool {
    path.starts_with("system.") || path.starts_with("packing.") || path.starts_with("units.") || STATIC_PARAMETERS.contains(&path)
}

/// The parameters that an axis may vary: every numeric (or optional numeric) field of
/// `[system]`, `[packing]`, `[units]`, `[protocol]` and `[analysis]`.
pub fn axis_paths() -> Vec<String> {
    let defaults = PointParams {
        system: System::default(),
        packing: Packing::default(),
        units: Units::default(),
        protocol: ProtocolParams::default(),
        analysis: Analysis::default(),
        experiment: Experiment::default(),
    };
    let v = serde_json::to_value(defaults).expect("serializable");
    let mut out = Vec::new();
    if let serde_json::Value::Object(sections) = v {
        for (section, fields) in sections {
            if let serde_json::Value::Object(fields) = fields {
                for (k, val) in fields {
                    if val.is_number() || val.is_null() {
                        out.push(format!("{section}.{k}"));
                    }
                }
            }
        }
    }
    out
}

/// `Ok` when `name` is an axis path, else the help text naming the nearest valid one.
pub fn check_axis_path(name: &str) -> Result<(), String> {
    let paths = axis_paths();
    if paths.iter().any(|p| p == name) {
        return Ok(());
    }
    if name == "omega" || name == "seeds" {
        return Err(format!("`{name}` has its own key in [sweep]"));
    }
    let nearest = paths.iter().min_by_key(|p| strsim::damerau_levenshtein(name, p));
    Err(match nearest {
        Some(n) if strsim::damerau_levenshtein(name, n) <= 4 => format!("did you mean `{n}`? axes may be any of: {}", paths.join(", ")),
        _ => format!("axes may be any of: {}", paths.join(", ")),
    })
}
