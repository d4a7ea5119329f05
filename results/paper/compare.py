#!/usr/bin/env python3
"""Regenerate results/paper/COMPARISON.md from the result stores.

COMPARISON.md sets kappa's paper-scale campaign beside the paper's values. Its prose is fixed
here; every number that depends on the data is computed from:

- results/paper/index.json: the status of every job (tasks done, failed, pending; packings);
- results/paper/report/tables/*.csv, written by `kappa report results/paper`: the tables
  (points.csv, wavenumber.csv, trends.csv), the cost (cost.csv, tasks.csv) and the task set
  the prose describes (the tasks done in tasks.csv);
- results/paper/tasks/<id>/result.h5: time steps, steps per period, per-period errors,
  training and stationarity diagnostics, azimuthal profiles, parameters;
- results/paper/packings/<id>/packing.h5: each configuration's moduli (c_d, mu, pressure,
  shear anisotropy) and r_out;
- results/paper-linearity/: the amplitude check (profiles and 2 omega harmonic ratios).

- results/paper/reconcile/tables/reconcile_*.csv, written by `kappa reconcile results/paper
  results/paper-high`: the scale s of c_d that reconciles the paper, and the conventions on
  its axis (results/paper-high holds the same experiment at omega = 8 to 12.7).

Regenerate the report and the reconciliation first (`kappa report results/paper && kappa
reconcile results/paper results/paper-high`), then run, from any directory:

    python3 results/paper/compare.py            # overwrites results/paper/COMPARISON.md
    python3 results/paper/compare.py -o FILE    # writes FILE instead

The output is written to a temporary file beside it and renamed, so an interrupted run leaves
the previous document intact. Needs Python 3, numpy and h5py.
"""

import argparse
import csv
import datetime
import json
import math
import os
import re
import statistics
import sys
import tempfile
from pathlib import Path

import h5py
import numpy as np

# FIRE's iteration cap: kappa's default (crates/sim/src/fire.rs), which the sweep keeps; the
# force tolerance is the packing's `force_tolerance` (in each task's params_json).
FIRE_MAX_ITER = 1_000_000

STORE = Path(__file__).resolve().parent
TABLES = STORE / "report" / "tables"
RECONCILE = STORE / "reconcile" / "tables"
LINEARITY_STORE = STORE.parent / "paper-linearity"

# LAMMPS's speed on this machine for the same drive, particle-steps/s per process: 7.6e6 with
# both cores free, 3.7e6 under the campaign's load (docs/performance.md, `kappa bench
# --compare-lammps`).
LAMMPS_RATE_LOW = 3.7e6
LAMMPS_RATE_HIGH = 7.6e6

# The paper's closed-form fits: omega -> (kappa, gamma0).
PAPER_FITS = {1.90: (1.8, 0.75), 4.44: (4.5, 0.9), 6.34: (6.5, 1.0)}


# The task whose bands the StrongAzimuthal note describes (its two innermost bands hold 83 and
# 137 disks).
AZIMUTHAL_EXAMPLE = (1, 3.8)
# The note's outer region, in chi = r / r_out.
AZIMUTHAL_OUTER_CHI = 0.5
# A box whose simple and pure shear moduli differ by more than this fraction of their mean is
# called strongly anisotropic (the others are below 0.3).
STRONG_ANISOTROPY = 0.5
# Item 2 of the differences describes the frequencies from this one on.
HIGH_OMEGA = 3.8
# A bounded fit's kappa below this sits at the bound kappa = 0 (those fits give about 1e-6).
KAPPA_AT_BOUND = 1e-3

NUMBER_WORDS = ["zero", "one", "two", "three", "four", "five", "six", "seven", "eight",
                "nine", "ten", "eleven", "twelve"]


# ---------------------------------------------------------------------------------------------
# Formatting


def word(n):
    """A small count as a word (as in prose), larger ones as digits."""
    return NUMBER_WORDS[n] if 0 <= n < len(NUMBER_WORDS) else str(n)


def sci(x, digits=1):
    """Scientific notation without the exponent's padding: 9.0e-4, 7e-5."""
    mantissa, exponent = f"{x:.{digits}e}".split("e")
    return f"{mantissa}e{int(exponent)}"


def decade(x):
    """The decade below x, as 1eN: what "of order 1eN" means in the prose."""
    return f"1e{math.floor(math.log10(x))}"


def sig1(x):
    """One significant figure as a plain decimal (0.007, 0.1)."""
    return f"{x:.1g}"


def omega_text(x):
    """A frequency as the sweep file writes it: 1.0, 1.9, 4.44."""
    return f"{x:.1f}" if float(x).is_integer() else f"{x:g}"


def pct(x):
    """A fraction as a percentage: one decimal below 2%, whole numbers above."""
    p = 100 * x
    return f"{p:.1f}" if p < 2 else f"{p:.0f}"


def pct_range(lo, hi):
    """Whole-percent range: "1-2%" (or "1%" when both round alike)."""
    a, b = round(100 * lo), round(100 * hi)
    return f"{a}%" if a == b else f"{a}-{b}%"


def range_text(lo, hi, fmt, sep=" to "):
    a, b = format(lo, fmt), format(hi, fmt)
    return a if a == b else f"{a}{sep}{b}"


def outward_range(lo, hi, decimals=2):
    """lo rounded down, hi rounded up: a range that contains every value."""
    scale = 10 ** decimals
    a = math.floor(lo * scale + 1e-9) / scale
    b = math.ceil(hi * scale - 1e-9) / scale
    return f"{a:.{decimals}f}", f"{b:.{decimals}f}"


def pm(mean, std, fmt=".2f"):
    return f"{mean:{fmt}} ± {std:{fmt}}"


def join_and(items):
    items = list(items)
    return items[0] if len(items) == 1 else ", ".join(items[:-1]) + " and " + items[-1]


def table_row(cells):
    return "| " + " | ".join(cells) + " |"


def utc_date(unix):
    return datetime.datetime.fromtimestamp(unix, datetime.timezone.utc).date().isoformat()


# ---------------------------------------------------------------------------------------------
# Reading the stores


def read_csv(path):
    """Rows of a report table, numbers as floats (empty cells stay strings)."""
    def value(text):
        try:
            return float(text)
        except ValueError:
            return text
    with open(path, newline="") as f:
        return [{k: value(v) for k, v in row.items()} for row in csv.DictReader(f)]


def by_omega_model(rows):
    return {(round(r["omega"], 6), r["model"]): r for r in rows}


def parse_label(label):
    """'seed 5, omega 3.2, protocol.amplitude 0.025' -> {'seed': 5.0, 'omega': 3.2, ...}."""
    out = {}
    for part in label.split(","):
        key, _, value = part.strip().rpartition(" ")
        out[key] = float(value)
    return out


def load_index(store):
    with open(store / "index.json") as f:
        return json.load(f)


def job_counts(index, kind):
    jobs = [v for v in index.values() if v["kind"] == kind]
    status = [v["status"] for v in jobs]
    return {"total": len(jobs), "done": status.count("done"), "failed": status.count("failed"),
            "open": sum(s in ("pending", "running") for s in status)}


def flag_kinds(f):
    return [f["flags"][k].attrs["kind"] for k in f["flags"]] if "flags" in f else []


def read_task(path):
    """What the prose needs from one task's result.h5."""
    with h5py.File(path, "r") as f:
        a = f.attrs
        params = json.loads(a["params_json"])
        radial, azimuthal = f["profiles/radial"], f["profiles/azimuthal"]
        return {
            "seed": int(a["seed"]),
            "omega": float(a["omega"]),
            "dt": float(a["dt"]),
            "steps_per_period": int(a["steps_per_period"]),
            "params": params,
            "flags": flag_kinds(f),
            "last_block_move": float(f["diagnostics/training/max_displacement"][-1]),
            "snapshot_max": f["diagnostics/stationarity/max_distance"][:],
            "snapshot_rms": f["diagnostics/stationarity/rms_distance"][:],
            "harmonic_ratio": float(f["diagnostics"].attrs["harmonic_ratio"]),
            "chi": f["profiles/chi"][:],
            "count": f["profiles/count"][:],
            "z": radial["g"][:] + 1j * radial["f"][:],
            "z_err_periods": np.hypot(radial["g_err_periods"][:], radial["f_err_periods"][:]),
            "z_azimuthal": azimuthal["g"][:] + 1j * azimuthal["f"][:],
            "fire_iterations": np.concatenate([f[f"diagnostics/{ph}/fire_iterations"][:] for ph in ("training", "stationarity")]),
            "fire_converged": np.concatenate([f[f"diagnostics/{ph}/fire_converged"][:] for ph in ("training", "stationarity")]),
            "fire_max_force": np.concatenate([f[f"diagnostics/{ph}/fire_max_force"][:] for ph in ("training", "stationarity")]),
            "fire_ftol": float(params["packing"]["force_tolerance"]),
        }


def finished_unix(path):
    with h5py.File(path, "r") as f:
        return float(f.attrs["finished_unix"])


def read_packing(path):
    with h5py.File(path, "r") as f:
        m = f["moduli"].attrs
        return {
            "seed": int(f.attrs["seed"]),
            "r_out": float(f["report"].attrs["r_out"]),
            "c_d": float(m["c_d"]),
            "affine_c_d": float(f["moduli/affine"].attrs["c_d"]) if "affine" in f["moduli"] else math.nan,
            "annulus_c_d": float(f["moduli/annulus"].attrs["c_d"]) if "annulus" in f["moduli"] else math.nan,
            "annulus_c_d_err": float(f["moduli/annulus"].attrs["c_d_err"]) if "annulus" in f["moduli"] else math.nan,
            "annulus_pressure": float(f["moduli/annulus"].attrs["pressure"]) if "annulus" in f["moduli"] else math.nan,
            "affine_mu": float(f["moduli/affine"].attrs["mu"]) if "affine" in f["moduli"] else math.nan,
            "mu": float(m["mu"]),
            "pressure": float(m["pressure"]),
            "shear_anisotropy": float(m["shear_anisotropy"]),
        }


def load_campaign():
    index = load_index(STORE)
    tasks_csv = read_csv(TABLES / "tasks.csv")
    report_done = sorted({r["task_id"] for r in tasks_csv if r["state"] == "done"})
    tasks = [read_task(STORE / "tasks" / tid / "result.h5") for tid in report_done]
    packing_ids = sorted(k for k, v in index.items() if v["kind"] == "packing" and v["status"] == "done")
    packings = [read_packing(STORE / "packings" / pid / "packing.h5") for pid in packing_ids]
    labels = [parse_label(v["label"]) for v in index.values() if v["kind"] == "task"]
    newest = max(finished_unix(STORE / "tasks" / k / "result.h5")
                 for k, v in index.items() if v["kind"] == "task" and v["status"] == "done")
    return {
        "task_counts": job_counts(index, "task"),
        "newest_result": newest,
        "packing_counts": job_counts(index, "packing"),
        "seeds": sorted({int(l["seed"]) for l in labels}),
        "omegas": sorted({l["omega"] for l in labels}),
        "tasks_csv": tasks_csv,
        "tasks": tasks,
        "packings": packings,
        "points": by_omega_model(read_csv(TABLES / "points.csv")),
        "wavenumber": by_omega_model(read_csv(TABLES / "wavenumber.csv")),
        "trends": {(r["quantity"], r["model"]): r for r in read_csv(TABLES / "trends.csv")},
        "trend_rows": read_csv(TABLES / "trends.csv"),
        "cost": read_csv(TABLES / "cost.csv")[0],
        "reconcile": {
            "summary": {r["key"]: r["value"] for r in read_csv(RECONCILE / "reconcile_summary.csv")},
            "paper": read_csv(RECONCILE / "reconcile_paper.csv"),
            "conventions": read_csv(RECONCILE / "reconcile_conventions.csv"),
        },
    }


def load_linearity():
    """The amplitude check: (omega, delta) -> the task's record plus its profile z / delta."""
    index = load_index(LINEARITY_STORE)
    runs = {}
    for tid, job in index.items():
        if job["kind"] != "task" or job["status"] != "done":
            continue
        task = read_task(LINEARITY_STORE / "tasks" / tid / "result.h5")
        delta = task["params"]["protocol"]["amplitude"]
        runs[(task["omega"], delta)] = task | {"z_per_delta": task["z"] / delta}
    return runs


def warn(message):
    print(f"compare.py: {message}", file=sys.stderr)


# ---------------------------------------------------------------------------------------------
# Derived quantities


def campaign_omegas(data):
    return sorted({om for om, _ in data["points"]})


def members(data):
    return int(next(iter(data["points"].values()))["members"])


def is_complete(data):
    return data["task_counts"]["open"] == 0


def box_cd(data):
    """c_d of the periodic boxes: per seed, mean, std, r_out and t_c = r_out / c_d."""
    c = np.array([p["c_d"] for p in data["packings"]])
    r_out = float(np.mean([p["r_out"] for p in data["packings"]]))
    return {
        "by_seed": {p["seed"]: p for p in data["packings"]},
        "values": np.sort(c),
        "mean": float(c.mean()),
        "std": float(c.std(ddof=1)) if len(c) > 1 else 0.0,
        "r_out": r_out,
        "t_c": r_out / float(c.mean()),
    }


def annulus_vs_box(box):
    """The annulus' static c_d (stored per packing, interior fit) over the box's; pressures."""
    packings = [p for p in box["by_seed"].values() if math.isfinite(p["annulus_c_d"])]
    if not packings:
        sys.exit("compare.py: no packing has annulus moduli: run `kappa moduli --add-annulus results/paper`")
    return {
        "ratios": np.array([p["annulus_c_d"] / p["c_d"] for p in packings]),
        "values": np.array([p["annulus_c_d"] for p in packings]),
        "errors": np.array([p["annulus_c_d_err"] for p in packings]),
        "pressure": np.array([p["annulus_pressure"] for p in packings]),
        "box_pressure": float(np.mean([p["pressure"] for p in packings])),
    }


def anisotropic_box(box):
    packings = list(box["by_seed"].values())
    strong = [p for p in packings if p["shear_anisotropy"] > STRONG_ANISOTROPY]
    if len(strong) != 1:
        warn(f"{len(strong)} boxes have a shear anisotropy above {STRONG_ANISOTROPY}; "
             "the Units paragraph describes the most anisotropic one only")
    worst = max(packings, key=lambda p: p["shear_anisotropy"])
    others = [p for p in packings if p is not worst]
    return {
        "anisotropy": worst["shear_anisotropy"],
        "mu": worst["mu"],
        "mu_others": float(np.mean([p["mu"] for p in others])),
        "cd_drop": 1 - worst["c_d"] / float(np.mean([p["c_d"] for p in others])),
    }


def wave(data, omega, model="exact"):
    return data["wavenumber"].get((round(omega, 6), model))


def zero_kappa_onset(data):
    """The lowest frequency from which on the exact model's bounded kappa sits at 0 (wavenumber
    table), and the frequency before it."""
    omegas = campaign_omegas(data)
    onset = None
    for om in reversed(omegas):
        row = wave(data, om)
        if row is None or row["kappa_mean"] >= KAPPA_AT_BOUND:
            break
        onset = om
    below = [om for om in omegas if onset is None or om < onset]
    return onset, (below[-1] if below else None)


def paper_q_over_omega(omega):
    kappa, _ = PAPER_FITS[omega]
    return math.hypot(kappa, omega) / omega


def paper_damping(omega):
    return PAPER_FITS[omega][1] * omega


def paper_at(omega):
    """The paper's fit at a measured frequency, if it reports one there."""
    for om in PAPER_FITS:
        if abs(om - omega) < 1e-6:
            return om
    return None


def slope_word(row):
    """grows / falls / flat: the trend's slope against twice its error."""
    if abs(row["slope"]) < 2 * row["slope_err"]:
        return "flat"
    return "grows" if row["slope"] > 0 else "falls"


# ---------------------------------------------------------------------------------------------
# Sections


def section_status(data):
    counts = data["task_counts"]
    newest = utc_date(data["newest_result"])
    if is_complete(data):
        return (f"**Status: the campaign is complete.** On {newest} (the newest result), {counts['done']} of "
                f"{counts['total']} tasks are done ({counts['failed']} failed). The tables below are of\n"
                "all the tasks done (`kappa status results/paper` shows the store; `kappa report results/paper`\n"
                "rebuilds `results/paper/report/`, whose CSV tables these are taken from).\n")
    return (f"**Status: the campaign is still running.** On {newest}, {counts['done']} of "
            f"{counts['total']} tasks are done ({counts['failed']} failed). The tables below are of\n"
            "the tasks done so far and are regenerated as the campaign completes (`kappa status results/paper`\n"
            "shows the progress; `kappa report results/paper` rebuilds `results/paper/report/`, whose CSV\n"
            f"tables these are taken from). Until every frequency has its {word(members(data))} configurations, the numbers\n"
            "are preliminary.\n")


def section_what_was_run(data, box):
    delta = data["tasks"][0]["params"]["protocol"]["amplitude"]
    seeds = data["seeds"]
    seed_text = f"{seeds[0]}-{seeds[-1]}" if seeds == list(range(seeds[0], seeds[-1] + 1)) else ", ".join(map(str, seeds))
    omegas = ", ".join(omega_text(om) for om in data["omegas"])
    return f"""## What was run

`workflows/paper.toml`: N = 10,000 bidisperse Hertz disks (radii 0.5 and 0.7, masses 1),
r0 = 4, K_n = 2e4, gamma_n = 500, nu = 0.9, LAMMPS's wall model, as in the paper. The choices
the paper does not state are justified in the file's comments: phi = 0.88 (r_out = {box['r_out']:.2f}),
Delta = 0.5, delta = {delta:g} (delta / r_out = {sci(delta / box['r_out'])}), B = 10 training blocks of 5 periods, 12
measured periods (2 discarded), 32 samples per period, 20 equal-width bands, 3 stationarity
snapshots; {word(len(seeds))} configurations (seeds {seed_text}) at omega = {omegas}.
"""


def most_common(values):
    """The most frequent value (the smallest among equals)."""
    counts = {v: values.count(v) for v in values}
    return min(counts, key=lambda v: (-counts[v], v))


def section_units(data, box):
    aniso = anisotropic_box(box)
    annulus = annulus_vs_box(box)
    n = len(box["values"])
    so_far = "" if data["packing_counts"]["open"] == 0 else " prepared so far"
    values = ", ".join(f"{c:.2f}" for c in box["values"])
    dts = [t["dt"] for t in data["tasks"]]
    lo_om, hi_om = min(t["omega"] for t in data["tasks"]), max(t["omega"] for t in data["tasks"])
    steps_lo = most_common([t["steps_per_period"] for t in data["tasks"] if t["omega"] == lo_om])
    steps_hi = most_common([t["steps_per_period"] for t in data["tasks"] if t["omega"] == hi_om])
    ratios = annulus["ratios"] - 1
    packings = sorted(box["by_seed"].values(), key=lambda p: p["seed"])
    affine = np.array([p["affine_c_d"] for p in packings])
    ratios_aff = np.array([p["affine_c_d"] / p["c_d"] for p in packings])
    mu_ratios = np.array([p["affine_mu"] / p["mu"] for p in packings])
    if not np.all(np.isfinite(affine)):
        sys.exit("compare.py: a packing has no affine moduli: run `kappa moduli --add-affine results/paper`")
    affine_text = f"{affine.mean():.2f} ± {affine.std(ddof=1):.2f}"
    ratio_text = range_text(ratios_aff.min(), ratios_aff.max(), ".3f")
    ratio_mean, ratio_std = float(ratios_aff.mean()), float(ratios_aff.std(ddof=1))
    mu_ratio_text = range_text(mu_ratios.min(), mu_ratios.max(), ".1f")
    return f"""Units. c_d is measured per configuration in a periodic box of 2000 disks at the same phi
(strain and relax, ±1e-5, each mode checked for linearity): c_d = {box['mean']:.2f} ± {box['std']:.2f} over the {n} configurations{so_far} ({values}), one box has a strongly anisotropic shear response (simple and pure shear moduli differ by {aniso['anisotropy']:.2f} of their mean, mu = {aniso['mu']:.0f} against about {round(aniso['mu_others'], -1):.0f} for the others), which lowers its c_d by about {100 * aniso['cd_drop']:.0f}%; both modes passed the linearity check, so it is presumably the finite box's anisotropy, and averaging over several boxes would be the remedy; so t_c = r_out / c_d = {box['t_c']:.2f}
and Omega = omega / t_c. The time step is 1/50 of the Hertz contact time, lowered so that a
period is a whole number of sampling intervals (dt = {sci(min(dts))} to {sci(max(dts))}; {steps_lo:,} steps per period
at omega = {lo_om:g}, {steps_hi:,} at {hi_om:g}).

An early version of the campaign ran with a broken c_d for seed 0: its moduli box rearranged
under one sign of the strain and gave mu = -322, c_d = 35.4 (19% low). The measurement now
checks that the forward and backward differences of each mode agree within 5% and otherwise
measures again at a tenth of the strain (a regression test pins that box); seed 0 was rerun.
Seed 1's box, measured before the check was added, gives the same bits with it.

The annulus itself agrees with the box: the static method of docs/physics.md §5 (a small extra inflation,
u_r = A r + B / r and the incremental virial stresses per band, without the two wall bands;
stored in every packing by `kappa moduli --add-annulus results/paper`) gives, after the
inflation Delta, c_d = {annulus['values'].mean():.2f} ± {annulus['values'].std(ddof=1):.2f} over the {len(annulus['values'])} configurations (each measured to about
± {np.median(annulus['errors']):.1f}), {pct(ratios.min())}-{pct(ratios.max())}% above its own box. Its pressure, {annulus['pressure'].min():.1f}-{annulus['pressure'].max():.1f}, is above the box's
{annulus['box_pressure']:.1f} at phi = 0.88 (the walls make the bulk denser than the nominal phi); on seeds 0 and 1 a box
compressed to the annulus' pressure agreed with the annulus within 0-1.5%, and u_r fitted
A r + B / r with chi2/dof 0.2-0.6, so the static limit of the theory holds.

The same boxes without relaxation (affine, or Born, moduli: every disk follows the strain;
`kappa moduli --add-affine`, which regenerated each box from its seed and got the stored
relaxed c_d back bit for bit) are stiffer: c_d = {affine_text}, {ratio_text} times the relaxed one
(mean {ratio_mean:.3f} ± {ratio_std:.3f}); the shear modulus is {mu_ratio_text} times the relaxed one, the
non-affine relaxation that a jammed packing's shear response is known for.
"""


def section_linearity(data):
    runs = load_linearity()
    reference = data["tasks"][0]["params"]["protocol"]["amplitude"]
    omegas = sorted({om for om, _ in runs})
    deltas = sorted({d for _, d in runs})
    others = [d for d in deltas if d != reference]
    seeds = sorted({r["seed"] for r in runs.values()})
    agreements = []
    for om in omegas:
        ref = runs.get((om, reference))
        for d in others:
            run = runs.get((om, d))
            if ref is None or run is None:
                continue
            distance = np.linalg.norm(run["z_per_delta"] - ref["z_per_delta"]) / np.linalg.norm(ref["z_per_delta"])
            agreements.append(f"{100 * distance:.1f}% at omega = {om:g}, delta = {d:g}")
    first = omegas[0]
    harmonics = ", ".join(f"{runs[(first, d)]['harmonic_ratio']:.3f}" for d in deltas if (first, d) in runs)
    at_reference = [r["harmonic_ratio"] for (om, d), r in runs.items() if d == reference]
    lost = sum("ContactLost" in r["flags"] for r in runs.values())
    contact = ("Disks never lose contact with the inner wall (no ContactLost flag)." if lost == 0
               else f"Disks lose contact with the inner wall in {lost} of these tasks (ContactLost flag).")
    seed_text = join_and(str(s) for s in seeds)
    return f"""## The linear regime

`workflows/paper-linearity.toml` (`results/paper-linearity/`) repeats seed {seed_text} at delta = {others[0]:g}
and {join_and(f'{d:g}' for d in others[1:])} at omega = {join_and(f'{om:g}' for om in omegas)}. Divided by delta, the profiles z = g + i f agree: {'; '.join(agreements)} (relative L2 distance from delta = {reference:g}); the differences do not grow with delta. The 2 omega harmonic grows in proportion
to delta (its ratio to the fundamental: {harmonics} at omega = {first:g} for delta = {deltas[0]:g},
{', '.join(f'{d:g}' for d in deltas[1:])}), as a weak quadratic nonlinearity should, and stays at {pct_range(min(at_reference), max(at_reference))} at the chosen
delta = {reference:g}. {contact}
"""


def per_period_error_range(data):
    """The middle half of the per-period errors relative to the band amplitudes, as decades."""
    ratios = np.concatenate([t["z_err_periods"] / np.abs(t["z"]) for t in data["tasks"]])
    ratios = ratios[np.isfinite(ratios) & (ratios > 0)]
    lo, hi = np.percentile(ratios, [25, 75])
    return decade(lo), decade(hi)


def stored_chi2_range(data):
    chi2 = [r["chi2_dof"] for r in data["tasks_csv"]
            if r["state"] == "done" and isinstance(r["chi2_dof"], float) and math.isfinite(r["chi2_dof"])]
    return decade(min(chi2)), decade(max(chi2))


def section_fits(data):
    rows = []
    for om in campaign_omegas(data):
        closed, exact = data["points"][(om, "closed")], data["points"][(om, "exact")]
        paper = paper_at(om)
        rows.append(table_row([
            f"{om:.2f}", f"{int(exact['done'])} of {int(exact['members'])}",
            pm(closed["kappa_mean"], closed["kappa_std"]), pm(exact["kappa_mean"], exact["kappa_std"]),
            pm(closed["gamma0_mean"], closed["gamma0_std"]), pm(exact["gamma0_mean"], exact["gamma0_std"]),
            str(PAPER_FITS[paper][0]) if paper else "", str(PAPER_FITS[paper][1]) if paper else "",
        ]))
    err_lo, err_hi = per_period_error_range(data)
    chi_lo, chi_hi = stored_chi2_range(data)
    return f"""## kappa and gamma0 per frequency

Fits of each configuration's radial profile (`f`, `g` of 20 bands), delta1 and delta2 from
the first band, eps = 0.5, mean ± standard deviation over the configurations done (the paper's
error bars), next to the paper's values (its closed-form fits). These are the fits stored with
each task, weighted by the per-period errors of the band amplitudes:

| ω | configs | κ closed | κ exact | γ₀ closed | γ₀ exact | paper κ | paper γ₀ |
|---|---|---|---|---|---|---|---|
{chr(10).join(rows)}

The per-period errors measure only the temporal noise of one configuration's stationary,
deterministic oscillation ({err_lo} to {err_hi} of the amplitudes), not how far one configuration's
band averages scatter about the ensemble-averaged field that a continuum theory describes, so
these fits have chi2/dof of {chi_lo} to {chi_hi} and their weights are arbitrary. The report therefore
refits every profile with band errors taken from the spread over the configurations at its
frequency ("errors: ensemble (n)"; the report's table "Refits with ensemble errors" and Fig. 8).
It also fits what a profile fixes independently of the frequency unit: every model depends on
kappa and omega only through the wavenumber q = sqrt(kappa^2 + omega^2) and on gamma0 only
through gamma0 omega, so q / omega and kappa^2 = q^2 - omega^2 (with its sign) are reported:
"""


def section_wavenumber(data):
    rows = []
    for om in campaign_omegas(data):
        exact, closed = wave(data, om, "exact"), wave(data, om, "closed")
        if exact is None or closed is None:
            continue
        paper = paper_at(om)
        rows.append(table_row([
            f"{om:.2f}", exact["weights"],
            pm(closed["kappa_mean"], closed["kappa_std"]), pm(closed["gamma0_mean"], closed["gamma0_std"]),
            pm(exact["kappa_mean"], exact["kappa_std"]), pm(exact["gamma0_mean"], exact["gamma0_std"]),
            f"{exact['bounded_chi2_dof_mean']:.1f}",
            pm(exact["q_over_omega_mean"], exact["q_over_omega_std"], ".3f"),
            pm(exact["kappa2_mean"], exact["kappa2_std"]),
            pm(exact["damping_mean"], exact["damping_std"]),
            f"{exact['chi2_dof_mean']:.2f}",
            f"{paper_q_over_omega(paper):.2f}" if paper else "",
            f"{paper_damping(paper):.2f}" if paper else "",
        ]))
    header = ("| ω | errors (configs) | κ closed | γ₀ closed | κ exact | γ₀ exact | χ²/dof exact, κ ≥ 0 "
              "| q/ω exact | κ² exact | γ₀ω exact | χ²/dof exact, κ² free | paper q/ω | paper γ₀ω |")
    return f"""
{header}
|---|---|---|---|---|---|---|---|---|---|---|---|---|
{chr(10).join(rows)}
"""


def section_trends(data):
    lines = []
    for r in data["trend_rows"]:
        lines.append(f"- {r['quantity']} ({r['model']}) = "
                     f"({r['intercept']:.3f} ± {r['intercept_err']:.3f}) + ({r['slope']:.3f} ± {r['slope_err']:.3f}) ω "
                     f"over {int(r['points'])} frequencies")
    return f"""
Linear trends of the per-frequency means (the stored fits; weighted):

{chr(10).join(lines)}
"""


def azimuthal_example(data):
    """Band ratios of the task the StrongAzimuthal note describes."""
    seed, omega = AZIMUTHAL_EXAMPLE
    matches = [t for t in data["tasks"] if t["seed"] == seed and abs(t["omega"] - omega) < 1e-6]
    if not matches:
        warn(f"the StrongAzimuthal example (seed {seed}, omega {omega:g}) is not done; using another task")
        matches = sorted(data["tasks"], key=lambda t: (abs(t["omega"] - omega), t["seed"]))
    task = matches[0]
    radial, azimuthal = np.abs(task["z"]), np.abs(task["z_azimuthal"])
    inner = azimuthal[:2] / radial[:2]
    outer = azimuthal[task["chi"] > AZIMUTHAL_OUTER_CHI] / radial[0]
    return {"inner": inner, "counts": task["count"][:2], "outer": float(outer.mean())}


def fire_summary(data):
    """The minimizations stopped by the iteration cap: how many, their residuals, their cost."""
    its = np.concatenate([t["fire_iterations"] for t in data["tasks"]]).astype(float)
    conv = np.concatenate([t["fire_converged"] for t in data["tasks"]]).astype(bool)
    force = np.concatenate([t["fire_max_force"] for t in data["tasks"]])
    capped = its >= FIRE_MAX_ITER
    others = int((~conv & ~capped).sum())
    return {
        "others": f" ({others} more stopped unconverged before the cap)" if others else "",
        "runs": len(its),
        "capped": int(capped.sum()),
        "low": float(force[capped].min()) if capped.any() else float("nan"),
        "high": float(force[capped].max()) if capped.any() else float("nan"),
        "share": 100 * its[capped].sum() / its.sum(),
        "max_iter": FIRE_MAX_ITER,
        "ftol": data["tasks"][0]["fire_ftol"],
    }


def section_flags(data):
    rows = []
    for om in campaign_omegas(data):
        p = data["points"][(om, "exact")]
        rows.append(table_row([f"{om:.2f}", p["flags"], f"{p['harmonic_ratio']:.3f}", f"{p['azimuthal_ratio']:.3f}"]))
    protocol = data["tasks"][0]["params"]["protocol"]
    stationarity_tol = protocol["stationarity_tolerance"]
    trained = [t["last_block_move"] for t in data["tasks"] if "TrainingNotConverged" not in t["flags"]]
    snap_max = np.concatenate([t["snapshot_max"] for t in data["tasks"]])
    snap_rms = np.concatenate([t["snapshot_rms"] for t in data["tasks"]])
    moved = snap_max > stationarity_tol
    returned = snap_max[~moved].max()
    away = f"{sig1(snap_max[moved].min())}-{sig1(snap_max[moved].max())}"
    rms = f"{sci(snap_rms[moved].min(), 0)} to {sci(snap_rms[moved].max(), 0)}"
    example = azimuthal_example(data)
    inner = f"{round(100 * example['inner'].min())}-{round(100 * example['inner'].max())}%"
    counts = f"{example['counts'][0]} and {example['counts'][1]}"
    harmonic = [data["points"][(om, "exact")]["harmonic_ratio"] for om in campaign_omegas(data)]
    lost = sum("ContactLost" in data["points"][(om, "exact")]["flags"] for om in campaign_omegas(data))
    fire = fire_summary(data)
    contact = ("No task lost contact with the inner wall" if lost == 0
               else "Some tasks lost contact with the inner wall (ContactLost in the table)")
    return f"""
## Flags

| ω | flags (tasks) | 2ω/ω | azimuthal/radial |
|---|---|---|---|
{chr(10).join(rows)}

- **NotStationary** (stationarity tolerance {sci(stationarity_tol, 0)}): the training converges well (the last
  blocks move the equilibrium by {sci(min(trained), 0)} to {sci(max(trained), 0)}), and most snapshots minimize back to the
  reference within {sci(returned, 0)}, but at some phases of the drive the minimization lands in a
  neighbouring minimum {away} away (rms {rms} over the disks): a local rearrangement
  reachable from the driven state, which the paper's criterion counts as a failure.
- **StrongAzimuthal** (azimuthal / radial amplitude above {protocol['azimuthal_tolerance']:g}): the angle-averaged azimuthal
  displacement is {inner} of the radial one in the two innermost bands ({counts} disks) and
  falls to about {100 * example['outer']:.0f}% beyond chi = {AZIMUTHAL_OUTER_CHI:g}, as disorder noise of a signed average over n disks
  (~1/sqrt(n)) should; the ratio of the whole profiles' norms is dominated by those two bands.
- **MinimizationNotConverged**: {fire['capped']} of the {fire['runs']} minimizations (training blocks and
  stationarity snapshots) stopped at FIRE's cap of {fire['max_iter']:,} iterations with max |F| between
  {sci(fire['low'], 1)} and {sci(fire['high'], 1)}, above ftol = {sci(fire['ftol'], 0)}{fire['others']}; they used {fire['share']:.0f}% of all FIRE iterations.
  These residuals are at the round-off floor of the forces: a contact's force changes by
  1.5 K_n sqrt(R_eff) delta^(1/2) (about 3e3 at the typical overlap 0.03) times the spacing of
  doubles at the disks' positions (1.4e-14 at |x| = 65), about 4e-11 per contact; a disk's sum
  of five such errors is about 1e-10, and the largest of 10,000 a few times that. A packing of
  2000 disks (|x| < 30), inflated and minimized for 1e6 iterations, levels off at 2-5e-11, as the
  estimate says; before that, the slow case is a disk held by two nearly vanishing overlaps (Hertzian
  stiffness vanishes with the overlap, so it converges only polynomially). The states are
  minima to within round-off: ftol = 1e-10 is at the limit of double precision at N = 10,000.
  A sweep can now stop its minimizations at that floor (`[protocol] fire_round_off = 2`); this
  campaign runs without it, as it started.
- **FitNotConverged** marks the stored fits whose kappa is compatible with 0 (the fitter's
  KappaNearZero) or did not converge; the values are kept and shown.
- {contact}, and the 2 omega harmonic stays at {pct_range(min(harmonic), max(harmonic))}.
"""


def section_differences(data, box):
    omegas = campaign_omegas(data)
    paper_omegas = sorted(PAPER_FITS)
    lowest_paper = paper_omegas[0]
    from_paper = [om for om in omegas if om >= lowest_paper - 1e-9]
    onset, before_onset = zero_kappa_onset(data)
    if onset is None or onset <= lowest_paper:
        sys.exit("compare.py: the exact model's kappa is no longer 0 at the highest frequencies, or 0 "
                 "from the paper's lowest frequency on; items 1-3 of the differences need rewriting")
    # "vanishes above omega ≈ 3": between the last frequency with kappa > 0 and the first without.
    about_onset = round((onset + before_onset) / 2, 1)
    screened = [om for om in from_paper if om < onset]
    at_bound = [om for om in omegas if om >= onset]
    high = [om for om in omegas if om >= HIGH_OMEGA - 1e-9]
    annulus = annulus_vs_box(box)
    lowest = omegas[0]

    def values(model, key, oms):
        return [wave(data, om, model)[key] for om in oms if wave(data, om, model) is not None]

    # 1. the wavenumber against the paper's
    paper_q = [paper_q_over_omega(om) for om in paper_omegas]
    q_exact = outward_range(min(values("exact", "q_over_omega_mean", from_paper)), max(values("exact", "q_over_omega_mean", from_paper)))
    q_closed = outward_range(min(values("closed", "q_over_omega_mean", from_paper)), max(values("closed", "q_over_omega_mean", from_paper)))
    kappa_max = max(values("exact", "kappa_mean", screened) + values("closed", "kappa_mean", screened))
    factors = [math.sqrt(2) / q for q in values("exact", "q_over_omega_mean", from_paper) + values("closed", "q_over_omega_mean", from_paper)]
    agree = (annulus["ratios"] - 1).max()

    # 2. high frequencies
    q_high = values("exact", "q_over_omega_mean", high)
    q_high_lo, q_high_hi = outward_range(min(q_high), max(q_high))
    spread = values("exact", "q_over_omega_std", high)
    kappa2_first, kappa2_last = wave(data, high[0])["kappa2_mean"], wave(data, high[-1])["kappa2_mean"]
    longer = float(np.mean([1 / q - 1 for q in q_high]))
    q_annulus = float(np.mean(q_high)) * float(annulus["ratios"].mean())
    bounded = values("exact", "bounded_chi2_dof_mean", at_bound)
    free = values("exact", "chi2_dof_mean", at_bound)

    # 3. the lowest frequency
    low_exact, low_closed = wave(data, lowest, "exact"), wave(data, lowest, "closed")
    points_exact = [data["points"][(om, "exact")] for om in omegas]
    sitting = [p for p in points_exact if p["kappa_mean"] < KAPPA_AT_BOUND]
    sitting_spread = decade(statistics.median(p["kappa_std"] for p in sitting)) if sitting else "0"
    kappa_closed_trend = data["trends"][("kappa", "closed")]
    kappa_exact_trend = data["trends"][("kappa", "exact")]
    kappa_slope = "negative" if kappa_closed_trend["slope"] < 0 else "positive"
    exact_slope = "negative" if kappa_exact_trend["slope"] < 0 else "positive"
    slope_words = (f"Both linear trends of kappa have {exact_slope} slopes" if exact_slope == kappa_slope
                   else f"The linear trends of kappa have {exact_slope} and {kappa_slope} slopes")
    slopes = (f"{kappa_exact_trend['slope']:.2f} ± {kappa_exact_trend['slope_err']:.2f} (exact) and "
              f"{kappa_closed_trend['slope']:.2f} ± {kappa_closed_trend['slope_err']:.2f} (closed form)")

    # 4. damping
    damping = [wave(data, om)["damping_mean"] for om in paper_omegas]
    damping_ratio = [d / paper_damping(om) for d, om in zip(damping, paper_omegas)]
    ratio_text = range_text(min(damping_ratio), max(damping_ratio), ".1f")
    gamma_closed = [data["points"][(om, "closed")]["gamma0_mean"] for om in omegas]
    gamma_exact = [data["points"][(om, "exact")]["gamma0_mean"] for om in omegas]
    gamma_trend_exact = data["trends"][("gamma0", "exact")]
    gamma_trend_closed = data["trends"][("gamma0", "closed")]
    exact_trend_word = {"grows": "grows with omega", "falls": "falls with omega",
                        "flat": "is flat in omega"}[slope_word(gamma_trend_exact)]
    closed_trend_word = {"grows": "grows", "falls": "falls", "flat": "is flat"}[slope_word(gamma_trend_closed)]
    system = data["tasks"][0]["params"]["system"]
    drag = system["nu"] * box["t_c"] / system["mass"]

    # 5. fit quality
    ensemble_sizes = sorted({int(re.search(r"\((\d+)\)", wave(data, om)["weights"]).group(1))
                             for om in omegas if wave(data, om) is not None})
    baseline = [(n - 1) / n for n in ensemble_sizes]
    free_all = values("exact", "chi2_dof_mean", omegas)
    factor = round(max(free_all) / min(baseline))

    return f"""
## Where the results differ from the paper's, and why

1. **No screening of the size the paper reports, for omega ≥ {lowest_paper:g}.** The paper's fits give
   kappa ≈ {', '.join(f'{PAPER_FITS[om][0]:g}' for om in paper_omegas)} at omega = {', '.join(f'{om:.2f}' for om in paper_omegas)}, i.e. kappa ≈ omega, a profile whose
   wavenumber is q ≈ {np.mean(paper_q):.1f} omega. Here, with the exact model and ensemble errors, q / omega is
   between {q_exact[0]} and {q_exact[1]} for every omega from {from_paper[0]:g} to {from_paper[-1]:g} (the closed form: {q_closed[0]} to {q_closed[1]}):
   the measured profiles oscillate as a damped elastic wave at the measured c_d. The bounded
   fits therefore give kappa of at most about {kappa_max:.1f} at omega = {screened[0]:g} to {screened[-1]:g} and kappa = 0 from
   omega = {onset:g} on. To read kappa ≈ omega out of these profiles, c_d would have to be {min(factors):.1f} to
   {max(factors):.1f} times the measured one (the last column of the report's table, for omega ≥ {lowest_paper:g}); the
   box and the annulus, two independent measurements, agree on c_d within {pct(agree)}%. The paper does
   not say how its c_d was obtained or at which phi, Delta and delta it ran. Moduli taken
   without relaxation (affine), which overestimate a jammed packing's, give a larger c_d, but
   not large enough: see "Which unit of time reproduces the paper" below.
2. **Slightly stiffer than c_d at high frequency.** From omega = {high[0]:g} on, q / omega = {q_high_lo} to
   {q_high_hi} with a spread of {range_text(min(spread), max(spread), '.2f')} over configurations, so kappa^2 = q^2 - omega^2 is
   significantly negative (about {kappa2_first:.0f} at {high[0]:g} to {kappa2_last:.0f} at {high[-1]:g}): the profile is about {100 * longer:.0f}% longer than
   the elastic wave at the box's c_d. The annulus' own static c_d is {pct(annulus['ratios'].min() - 1)} to {pct(annulus['ratios'].max() - 1)}% above the box's
   (its pressure is higher, see Units); with it, q / omega would be about {q_annulus:.2f}. The bounded
   fits cannot represent kappa^2 < 0 and sit at kappa = 0, which is why their chi2/dof is {min(bounded):.0f} to
   {max(bounded):.0f} above omega = {about_onset:g} while the fits with kappa^2 free stay at {range_text(min(free), max(free), '.1f')}.
3. **At the lowest frequency kappa is not 0.** At omega = {lowest:g}, q / omega = {pm(low_exact['q_over_omega_mean'], low_exact['q_over_omega_std'])} (exact)
   and {pm(low_closed['q_over_omega_mean'], low_closed['q_over_omega_std'])} (closed form, whose kappa ≈ {low_closed['kappa_mean']:.2f} even exceeds omega there): the
   paper's "kappa -> 0 as omega -> 0" is not seen; kappa is largest at the lowest frequency
   and vanishes above omega ≈ {about_onset:g}. At omega = {lowest:g} the annulus holds only {lowest / (2 * math.pi):.2f} of a wavelength, so
   the profile is nearly the static one and its wavenumber is the least well determined.
   {slope_words}, {slopes} per unit omega,
   though a straight line is a poor description of a kappa that falls to the bound and stays
   there: {word(len(sitting))} of the exact model's {word(len(points_exact))} points sit at kappa = 0 with a spread of
   {sitting_spread} (the trend's weights leave such spreads out of their floor, so these points
   weigh as a typical one).
4. **The damping is about {ratio_text} of the paper's.** gamma0 depends on the frequency unit as kappa
   does (at fixed gamma0 omega it scales with c_d), so the unit-free comparison is gamma0 omega:
   about {', '.join(f'{d:.2f}' for d in damping)} here at omega = {', '.join(f'{om:g}' for om in paper_omegas)} (exact model) against {', '.join(f'{paper_damping(om):.1f}' for om in paper_omegas)} from the paper's fits, {ratio_text} of them. gamma0
   itself: {min(gamma_closed):.2f} to {max(gamma_closed):.2f} (closed form; paper {', '.join(str(PAPER_FITS[om][1]) for om in paper_omegas)}) and {min(gamma_exact):.2f} to {max(gamma_exact):.2f} (exact model, which
   {exact_trend_word}, slope about {gamma_trend_exact['slope']:.2f} ± {gamma_trend_exact['slope_err']:.2f}; the closed form's {closed_trend_word}).
   For scale, the drag alone (nu = {system['nu']:g} per disk) would be a uniform gamma = nu t_c / m = {drag:.2f}.
5. **Fit quality.** With ensemble errors a model that reproduces the ensemble mean has
   chi2/dof ≈ (n - 1)/n ({range_text(min(baseline), max(baseline), '.2f')} for the {range_text(min(ensemble_sizes), max(ensemble_sizes), 'd')} configurations done): the fits with
   kappa^2 free reach {range_text(min(free_all), max(free_all), '.1f')}, within a factor of about {word(factor)} of that baseline (the second
   table); the spreads of a few configurations are themselves
   uncertain, so read these as relative.
"""


def section_reconcile(data):
    rec = data["reconcile"]
    summary = rec["summary"]
    s_best, lo, hi = summary["s_best"], summary["s_lo"], summary["s_hi"]
    chi2, dof = summary["chi2_best"], int(summary["dof"])
    affine = next(r for r in rec["conventions"] if r["convention"].startswith("affine"))
    rows = []
    for r in rec["paper"]:
        kappa = f"{r['kappa']:.2f}" if isinstance(r["kappa"], float) and math.isfinite(r["kappa"]) else "0 (κ² < 0)"
        rows.append(table_row([r["unit"], f"{r['omega_paper']:.2f}", kappa, f"{r['gamma0']:.2f}",
                               f"{r['paper_kappa']:g}", f"{r['paper_gamma0']:g}",
                               "yes" if r["extrapolated"] in (True, "true") else "no"]))
    conv_rows = []
    for r in rec["conventions"]:
        on = 1.0 <= r["s"] <= 2.0
        spread = f" ± {r['s_std']:.3f}" if isinstance(r["s_std"], float) and math.isfinite(r["s_std"]) else ""
        chi = f"{r['chi2']:.1f}" if on and isinstance(r["chi2"], float) and math.isfinite(r["chi2"]) else ""
        conv_rows.append(table_row([r["convention"], f"{r['s']:.3f}{spread}", "yes" if on else "no", chi]))
    best_rows = [r for r in rec["paper"] if "best" in r["unit"]]
    aff_rows = [r for r in rec["paper"] if "affine" in r["unit"]]
    kfmt = lambda r: f"{r['kappa']:.1f}" if isinstance(r["kappa"], float) and math.isfinite(r["kappa"]) else "0"
    kb = ", ".join(kfmt(r) for r in best_rows)
    gb = ", ".join(f"{r['gamma0']:.2f}" for r in best_rows)
    ka = ", ".join(kfmt(r) for r in aff_rows)
    ga = ", ".join(f"{r['gamma0']:.2f}" for r in aff_rows)
    n_meas = int(summary["measured_frequencies"])
    # The 95% quantile of chi2 with 5 degrees of freedom.
    chi2_95 = {5: 11.07}[dof]
    fit_word = (f"No single scale reproduces both kappa and gamma0 at all three frequencies within the assumed "
                f"uncertainty (chi2 = {chi2:.1f} > {chi2_95}, the 95% point for {dof} degrees of freedom)." if chi2 > chi2_95 else
                f"At s* all six figures agree with the paper's within the assumed uncertainty (chi2 = {chi2:.1f} ≤ {chi2_95}, "
                f"the 95% point for {dof} degrees of freedom).")
    high = load_index(STORE.parent / "paper-high")
    high_tasks = [v for v in high.values() if v["kind"] == "task"]
    high_done, high_total = sum(v["status"] == "done" for v in high_tasks), len(high_tasks)
    lost = 0
    for tid, v in high.items():
        if v["kind"] == "task" and v["status"] == "done":
            with h5py.File(STORE.parent / "paper-high" / "tasks" / tid / "result.h5", "r") as f:
                lost += any("ContactLost" in flag for flag in json.loads(f.attrs["flags_json"]))
    lost_word = "no task there lost contact with the inner wall" if lost == 0 else f"{word(lost)} of its tasks lost contact with the inner wall"
    high_word = (f"results/paper-high is complete ({high_total} tasks, {word(len({v['label'].split(',')[0] for v in high_tasks}))} configurations); "
                 f"{lost_word}." if high_done == high_total else
                 f"results/paper-high has {high_done} of its {high_total} tasks done; its frequencies' errors come from "
                 "the configurations done so far (none for a single one), so s* will move as it completes.")
    return f"""
## Which unit of time reproduces the paper

Every model depends on kappa and omega only through q^2 = kappa^2 + omega^2 and on gamma0 only
through gamma0 omega, so a profile fixes q and gamma0 omega whatever c_d is; only the label
omega = Omega r_out / c_d depends on it. If the paper's c_d was s times the relaxed one used
here, its omega is kappa's omega / s, and the same profiles read kappa = sqrt(q^2 - (omega/s)^2),
gamma0 = gamma0 omega / (omega / s). `kappa reconcile results/paper results/paper-high` scans s over
[1, 2] with the {n_meas} measured frequencies (omega = {summary['omega_min']:g} to {summary['omega_max']:g}; results/paper-high
runs the same experiment at omega = 8 to 12.7, so that the paper's 6.34 is measured, not
extrapolated, up to s = 2), comparing the paper's q and gamma0 omega at its three frequencies
(taken with a {100 * summary['paper_relative_error']:.0f}% uncertainty, assumed: the paper gives none in numbers) with the
ensemble means and their standard errors:

- **The best scale is s* = {s_best:.3f}** (the interval where chi2 ≤ chi2_min + 1: {lo:.3f} to {hi:.3f}), with
  chi2 = {chi2:.1f} for {dof} degrees of freedom: with a c_d {100 * (s_best - 1):.0f}% above the relaxed one these
  profiles come closest to the paper's fits, kappa = {kb} at omega = 1.90, 4.44, 6.34 (paper 1.8,
  4.5, 6.5) and gamma0 = {gb} (paper 0.75, 0.9, 1.0).
- **The affine moduli fall short of it**: s = {affine['s']:.3f} ± {affine['s_std']:.3f} over the configurations gives
  kappa = {ka} and gamma0 = {ga} at the paper's frequencies (chi2 = {affine['chi2']:.1f}).
- {fit_word}
- {high_word}

| unit | omega (paper's) | kappa | gamma0 | paper kappa | paper gamma0 | extrapolated |
|---|---|---|---|---|---|---|
{chr(10).join(rows)}

Where the known conventions fall (s = their c_d over the relaxed one):

| convention | s | on [1, 2] | chi2 there |
|---|---|---|---|
{chr(10).join(conv_rows)}

The report's Fig. 9 (`results/paper/reconcile/figures/fig9_reconciling_scale.svg`) shows the scan
and kappa(omega), gamma0(omega) in the units s = 1, affine and s*.
"""


def section_cost(data):
    cost = data["cost"]
    steps, wall = cost["particle_steps"], cost["task_wall_seconds"]
    lead = "In all" if is_complete(data) else "So far"
    n_disks = int(data["tasks"][0]["params"]["system"]["n"])
    fire_evals = sum(float(np.sum(t["fire_iterations"])) for t in data["tasks"])
    minimizing = n_disks * fire_evals
    capped = fire_summary(data)["share"]
    text = (f"{lead}: {int(cost['tasks'])} tasks, {steps:.2e} particle-steps (N times the drive steps plus N times "
            f"the minimizations' force evaluations: about {steps - minimizing:.1e} of driving and {minimizing:.1e} of "
            f"minimizing, {capped:.0f}% of the latter in the minimizations stopped by FIRE's cap, see Flags), "
            f"{wall / 3600:.2f} h of task wall time "
            "(two tasks at a time on this machine's two cores, sharing them with builds), "
            f"i.e. {steps / wall:.2e} particle-steps/s per task. "
            f"LAMMPS on this machine runs the same drive at {sci(LAMMPS_RATE_LOW)} to {sci(LAMMPS_RATE_HIGH)} particle-steps/s per process "
            "(`kappa bench --compare-lammps`, docs/performance.md): the same particle-steps would take it "
            f"{steps / LAMMPS_RATE_HIGH / 3600:.1f} to {steps / LAMMPS_RATE_LOW / 3600:.1f} h per process, "
            "and more, since its minimizers do not act on granular walls and damped dynamics, the "
            "substitute, took 24 times FIRE's force evaluations in `kappa bench --fire` without reaching "
            "the tolerance.")
    if not is_complete(data):
        # Each frequency's mean cost per task, times the configurations the sweep has there.
        per_omega = {}
        for r in data["tasks_csv"]:
            if r["state"] == "done" and r["model"] == "exact":
                per_omega.setdefault(round(r["omega"], 6), []).append(r["particle_steps"])
        total = sum(np.mean(v) * data["points"][(om, "exact")]["members"] for om, v in per_omega.items())
        text += (f" Extrapolated from the tasks done per frequency, the whole campaign is about {total:.1e} particle-steps, "
                 f"{total / LAMMPS_RATE_HIGH / 3600:.0f} to {total / LAMMPS_RATE_LOW / 3600:.0f} h of LAMMPS on one process "
                 "at its measured speed here.")
    return f"""
## Cost

{text}
"""


def render(data):
    box = box_cd(data)
    return "\n".join([
        "# The paper's experiment at its own scale: kappa's results beside the paper's\n",
        section_status(data),
        section_what_was_run(data, box),
        section_units(data, box),
        section_linearity(data),
        section_fits(data) + section_wavenumber(data) + section_trends(data) + section_flags(data)
        + section_differences(data, box) + section_reconcile(data) + section_cost(data),
    ])


def write_atomically(path, text):
    path = Path(path)
    mode = path.stat().st_mode & 0o777 if path.exists() else 0o644
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        os.chmod(tmp, mode)  # mkstemp's 0600 would otherwise replace the document's mode
        with os.fdopen(fd, "w", encoding="utf-8") as f:
            f.write(text)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException:
        os.unlink(tmp)
        raise


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("-o", "--output", default=STORE / "COMPARISON.md", help="file to write (default: %(default)s)")
    args = parser.parse_args()
    data = load_campaign()
    report_done = len(data["tasks"])
    if report_done != data["task_counts"]["done"]:
        warn(f"the report's tables hold {report_done} tasks, index.json has {data['task_counts']['done']} done; "
             "run `kappa report results/paper` first to bring the tables up to date")
    write_atomically(args.output, render(data))


if __name__ == "__main__":
    main()
