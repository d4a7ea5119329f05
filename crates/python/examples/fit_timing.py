"""A 20-band fit from Python against the same fit by `kappa fit`, less the command's start.

    python crates/python/examples/fit_timing.py [--repeats 15] [--kappa target/release/kappa]

Fits the radial profile of results/paper's seed 0 at omega 1.9 (20 bands, per-period errors)
with the exact and the closed model, alternating: kappa.fit in this process, `kappa fit
profile.csv --json` as a command, and `kappa version` for the command's start (process,
loading, exit). Prints medians; measured in one run, so that the machine's load is shared.
"""

import argparse
import statistics
import subprocess
import tempfile
import time
from pathlib import Path

import kappa

ROOT = Path(__file__).resolve().parents[3]
TASK = "30c5e850be05ec9c8b3f56189f4afd8d"


def seconds(work):
    t0 = time.perf_counter()
    work()
    return time.perf_counter() - t0


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=15)
    ap.add_argument("--kappa", type=Path, default=ROOT / "target" / "release" / "kappa")
    args = ap.parse_args()

    p = kappa.open_store(ROOT / "results" / "paper").profile(TASK).sel(harmonic=1)
    data = [p.chi.values, p.radial_f.values, p.radial_g.values, p.radial_f_err_periods.values, p.radial_g_err_periods.values]
    with tempfile.TemporaryDirectory() as tmp:
        csv = Path(tmp) / "profile.csv"
        rows = ["chi,f,g,f_err,g_err"] + [",".join(repr(float(c[i])) for c in data) for i in range(len(data[0]))]
        csv.write_text("\n".join(rows) + "\n")
        for model in ("exact", "closed"):
            cmd = [str(args.kappa), "fit", str(csv), "--omega", "1.9", "--model", model, "--json"]
            py, cli, start = [], [], []
            for _ in range(args.repeats):
                py.append(seconds(lambda: kappa.fit(*data[:3], 1.9, *data[3:], model=model)))
                cli.append(seconds(lambda: subprocess.run(cmd, check=True, capture_output=True)))
                start.append(seconds(lambda: subprocess.run([str(args.kappa), "version"], check=True, capture_output=True)))
            m = {k: statistics.median(v) * 1e3 for k, v in (("py", py), ("cli", cli), ("start", start))}
            net = m["cli"] - m["start"]
            print(f"{model}: Python {m['py']:.1f} ms, kappa fit {m['cli']:.1f} ms - start {m['start']:.1f} ms = {net:.1f} ms; Python / (CLI - start) = {m['py'] / net:.3f} (medians of {args.repeats})")


if __name__ == "__main__":
    main()
