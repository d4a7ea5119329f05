"""kappa(omega) of a results directory, with a model curve: a notebook session as a script.

    python crates/python/examples/kappa_omega.py [RESULTS] [--out DIR]

Opens RESULTS (default results/paper), plots the fitted kappa(omega) of each model (mean and
spread over configurations) with the store's linear trend, refits one measured profile and
overlays the exact model's curve on it, and writes kappa_omega.png to DIR (default: here).
"""

import argparse
import time
from pathlib import Path

import matplotlib

matplotlib.use("Agg")  # files only, no display
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

import kappa  # noqa: E402

ROOT = Path(__file__).resolve().parents[3]


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("results", nargs="?", default=ROOT / "results" / "paper", type=Path)
    ap.add_argument("--out", default=Path("."), type=Path)
    args = ap.parse_args()

    store = kappa.open_store(args.results)
    tasks, summary, trends = store.tasks, store.summary(), store.trends()
    print(f"{store}: {len(tasks)} tasks, {tasks['status'].eq('done').sum()} done, omega {sorted(tasks['omega'].dropna().unique().tolist())}")

    fig, (left, right) = plt.subplots(1, 2, figsize=(11, 4.2))
    grid = np.linspace(summary["omega"].min(), summary["omega"].max(), 100)
    for (model, points), color in zip(summary.groupby("model"), ("tab:orange", "tab:blue")):
        left.errorbar(points["omega"], points["kappa_mean"], yerr=points["kappa_std"], fmt="o", color=color, capsize=3, label=f"{model} fits")
        trend = trends[(trends["model"] == model) & (trends["quantity"] == "kappa") & (trends["series"] == 0)]
        if len(trend):
            t = trend.iloc[0]
            left.plot(grid, t["intercept"] + t["slope"] * grid, color=color, lw=1, label=f"{model}: {t['intercept']:.2f} {t['slope']:+.3f} omega")
    left.plot(grid, grid, "k:", lw=1, label="kappa = omega (the paper)")
    left.set(xlabel="omega = Omega t_c", ylabel="kappa", title="kappa(omega), mean and spread over configurations")
    left.legend(fontsize=8)

    # One measured profile, refitted as the pipeline fits it (radial, at omega, weighted by
    # the per-period errors), and the exact model's curve at the fitted parameters.
    omega = sorted(tasks["omega"].dropna().unique())[1]
    task_id = tasks[(tasks["omega"] == omega) & (tasks["outcome"] == "completed")].sort_values("seed").index[0]
    p = store.profile(task_id).sel(harmonic=1)
    t0 = time.perf_counter()
    fit = kappa.fit(p.chi, p.radial_f, p.radial_g, omega, p.radial_f_err_periods, p.radial_g_err_periods)
    seconds = time.perf_counter() - t0
    print(f"task {task_id} (seed {tasks.loc[task_id, 'seed']}, omega {omega}): kappa = {fit.kappa:.4f} +- {fit.kappa_err:.4f}, gamma0 = {fit.gamma0:.4f} +- {fit.gamma0_err:.4f}, chi2/dof = {fit.chi2_dof:.3g}, {seconds * 1e3:.0f} ms; stored kappa = {tasks.loc[task_id, 'exact_kappa']:.4f}")
    chi = np.linspace(fit.chi_in, 1.0, 200)
    f, g = kappa.theory("exact", chi, **fit.params())
    right.errorbar(p.chi, p.radial_f, yerr=p.radial_f_err_periods, fmt="o", ms=3, color="tab:blue", label="f measured")
    right.errorbar(p.chi, p.radial_g, yerr=p.radial_g_err_periods, fmt="s", ms=3, color="tab:red", label="g measured")
    right.plot(chi, f, color="tab:blue", lw=1, label="f exact model")
    right.plot(chi, g, color="tab:red", lw=1, label="g exact model")
    right.set(xlabel="chi = r / r_out", ylabel="displacement [r_out]", title=f"profile at omega = {omega}: kappa = {fit.kappa:.2f}, gamma0 = {fit.gamma0:.2f}")
    right.legend(fontsize=8)

    fig.tight_layout()
    args.out.mkdir(parents=True, exist_ok=True)
    out = args.out / "kappa_omega.png"
    fig.savefig(out, dpi=100)
    print(f"wrote {out}")


if __name__ == "__main__":
    main()
