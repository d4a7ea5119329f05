"""A kappa results directory, read-only, as pandas and xarray objects.

Read with h5py following the documented layout (README "Result store layout",
``crates/sweep/src/layout.rs``) rather than through kappa's Rust reader: the package then
carries no HDF5 library of its own, so a process that also imports h5py never holds two
libhdf5 builds, and the native module stays the theory and the fits alone. Reading is
defensive: attributes, datasets and groups the layout may gain are kept or ignored, never an
error; an absent optional one reads as NaN.
"""

import json
import math
import os
from pathlib import Path

import numpy as np

from .errors import StoreError

#: The store format this package reads (`kappa-store.json`'s ``format``, every file's
#: ``kappa_format``); a newer store is refused, as the command line refuses it.
STORE_FORMAT = 1

#: Units of a profile's quantities (README: profiles in units of r_out).
_UNITS = {
    "c": "r_out",
    "f": "r_out",
    "g": "r_out",
    "c_err": "r_out",
    "f_err": "r_out",
    "g_err": "r_out",
    "f_err_periods": "r_out",
    "g_err_periods": "r_out",
    "rms_residual": "r_out",
}

#: Root attributes of result.h5 copied into the task table, with their units.
_TASK_ATTRS = {
    "seed": "",
    "omega": "1 (Omega t_c)",
    "omega_phys": "1/time",
    "outcome": "",
    "c_d": "length/time",
    "t_c": "time",
    "r_out": "length",
    "r_in_ref": "length",
    "dt": "time",
    "steps_per_period": "",
    "particle_steps": "",
    "wall_seconds": "s",
}


def _h5py():
    try:
        import h5py
    except ImportError as e:  # pragma: no cover - a dependency of the package
        raise StoreError(f"reading a store needs h5py ({e}); pip install h5py") from None
    return h5py


def _scalar(v):
    """An HDF5 attribute as a plain Python value (numpy scalars, bytes and bools unwrapped)."""
    if isinstance(v, bytes):
        return v.decode()
    if isinstance(v, np.generic):
        return v.item()
    return v


def _json(text, where):
    try:
        return json.loads(text)
    except (TypeError, ValueError) as e:
        raise StoreError(f"{where}: not valid JSON ({e})") from None


def _flag_kinds(flags):
    """Kind names of a ``flags_json`` list (``[{"Kind": {...}}, "Kind", ...]``)."""
    return [f if isinstance(f, str) else next(iter(f)) for f in flags]


def _group_attrs(group, prefix):
    """The attributes of ``group`` and of the groups below it, keyed ``prefix.sub.attr``."""
    out = {f"{prefix}.{k}": _scalar(v) for k, v in group.attrs.items()}
    for name, sub in group.items():
        if hasattr(sub, "keys"):
            out.update(_group_attrs(sub, f"{prefix}.{name}"))
    return out


class Store:
    """A results directory (``kappa run``'s ``results/<sweep>``), read-only.

    ``tasks`` is a DataFrame with one row per task; ``profile(task_id)`` an xarray Dataset of
    one task's radial and azimuthal profiles; ``summary()`` and ``trends()`` DataFrames of
    ``summary.h5``; ``packings()`` a DataFrame of the prepared packings and their moduli.
    """

    def __init__(self, path):
        self.path = Path(path)
        marker = self.path / "kappa-store.json"
        if not self.path.is_dir():
            raise StoreError(f"{self.path}: no such directory (give a results directory such as results/paper)")
        if not marker.is_file():
            raise StoreError(f"{self.path}: not a kappa results directory (no kappa-store.json)")
        meta = _json(marker.read_text(), str(marker))
        fmt = meta.get("format") if isinstance(meta, dict) else None
        if not isinstance(fmt, int):
            raise StoreError(f"{marker}: field `format` is {fmt!r}; expected an integer (this kappa reads format {STORE_FORMAT})")
        if fmt > STORE_FORMAT:
            raise StoreError(f"{marker}: store format {fmt} is newer than this kappa's {STORE_FORMAT}; install a newer kappa")
        self.format = fmt
        self._tasks = None

    def __repr__(self):
        return f"kappa.Store({str(self.path)!r})"

    # --- files -----------------------------------------------------------------------------

    def _open(self, path, kind):
        """``path`` opened read-only, its ``kappa_format`` and ``kind`` checked."""
        h5py = _h5py()
        try:
            f = h5py.File(path, "r")
        except OSError as e:
            raise StoreError(f"{path}: cannot open as HDF5 ({e})") from None
        fmt = _scalar(f.attrs.get("kappa_format", 0))
        found = _scalar(f.attrs.get("kind", ""))
        if not isinstance(fmt, int) or fmt > STORE_FORMAT:
            f.close()
            raise StoreError(f"{path}: kappa_format {fmt!r} is not one this kappa reads (up to {STORE_FORMAT})")
        if found != kind:
            f.close()
            raise StoreError(f"{path}: a `{found}` file, not a `{kind}` file")
        return f

    def _open_summary(self):
        path = self.path / "summary.h5"
        if not path.is_file():
            raise StoreError(f"{path}: no summary (kappa run writes it when the sweep's tasks are done)")
        return self._open(path, "summary")

    def _index(self):
        index = self.path / "index.json"
        if not index.is_file():
            return {}
        data = _json(index.read_text(), str(index))
        return data if isinstance(data, dict) else {}

    def task_ids(self):
        """The ids of every task with a directory or an index entry, sorted."""
        ids = {k for k, v in self._index().items() if isinstance(v, dict) and v.get("kind") == "task"}
        tasks = self.path / "tasks"
        if tasks.is_dir():
            ids.update(p.name for p in tasks.iterdir() if p.is_dir())
        return sorted(ids)

    def _result_path(self, task_id):
        path = self.path / "tasks" / str(task_id) / "result.h5"
        if not path.is_file():
            known = self.task_ids()
            if str(task_id) not in known:
                hint = f"{len(known)} tasks, e.g. {known[0]}" if known else "no tasks"
                raise StoreError(f"{self.path}: no task `{task_id}` (the store has {hint}; see Store.tasks)")
            raise StoreError(f"{path}: task `{task_id}` has no result yet (not finished)")
        return path

    # --- tables ----------------------------------------------------------------------------

    @property
    def tasks(self):
        """One row per task (index ``task_id``): status, label, the root attributes of its
        result (seed, omega, omega_phys [1/time], c_d [length/time], t_c [time], r_out, r_in_ref
        [length], dt [time], ...), ``flags`` (kind names) and ``n_flags``, each fitted model's
        ``<model>_kappa``, ``<model>_kappa_err``, ``<model>_gamma0``, ... (the ``/fits/<model>``
        attributes), and the resolved parameters as ``system.n``, ``protocol.amplitude``, ...
        Read once, then cached."""
        if self._tasks is None:
            self._tasks = self._read_tasks()
        return self._tasks

    def _read_tasks(self):
        import pandas as pd

        index = self._index()
        rows = []
        for task_id in self.task_ids():
            entry = index.get(task_id, {})
            row = {"task_id": task_id, "status": entry.get("status"), "label": entry.get("label")}
            path = self.path / "tasks" / task_id / "result.h5"
            if path.is_file():
                row.update(self._task_row(path))
            rows.append(row)
        df = pd.DataFrame(rows)
        if df.empty:
            df = pd.DataFrame(columns=["task_id", "status", "label"])
        df = df.set_index("task_id")
        df.attrs["units"] = {k: u for k, u in _TASK_ATTRS.items() if u}
        return df

    def _task_row(self, path):
        with self._open(path, "task_result") as f:
            a = f.attrs
            row = {k: _scalar(a[k]) if k in a else math.nan for k in _TASK_ATTRS}
            flags = _json(_scalar(a["flags_json"]), f"{path}: attribute flags_json") if "flags_json" in a else []
            row["flags"] = _flag_kinds(flags)
            row["n_flags"] = len(flags)
            fits = f.get("fits")
            for model in fits.keys() if fits is not None else []:
                for k, v in fits[model].attrs.items():
                    row[f"{model}_{k}"] = _scalar(v)
            if "params_json" in a:
                params = _json(_scalar(a["params_json"]), f"{path}: attribute params_json")
                for table, values in params.items():
                    if isinstance(values, dict):
                        for k, v in values.items():
                            row[f"{table}.{k}"] = v
        return row

    def packings(self):
        """One row per prepared packing (index ``packing_id``): ``seed``, ``dt_max`` [time], and
        every attribute of its groups but ``/state`` under the group's path:
        ``moduli.c_d`` [length/time], ``moduli.lambda``, ``moduli.mu``, ``moduli.bulk``,
        ``moduli.pressure`` [force/length], ``moduli.density`` [mass/length^2],
        ``moduli.source``, ``report.contacts.mean_contacts``, ``report.final_fire.max_force``,
        ... (whatever the file holds, new fields included)."""
        import pandas as pd

        rows = []
        root = self.path / "packings"
        for d in sorted(root.iterdir()) if root.is_dir() else []:
            path = d / "packing.h5"
            if not path.is_file():
                continue
            with self._open(path, "packing") as f:
                row = {"packing_id": _scalar(f.attrs.get("packing_id", d.name))}
                row.update({k: _scalar(f.attrs[k]) if k in f.attrs else math.nan for k in ("seed", "dt_max")})
                for name, group in f.items():
                    if name != "state" and hasattr(group, "attrs") and hasattr(group, "keys"):
                        row.update(_group_attrs(group, name))
            rows.append(row)
        if not rows:
            return pd.DataFrame(columns=["packing_id", "seed", "dt_max"]).set_index("packing_id")
        return pd.DataFrame(rows).set_index("packing_id")

    def profile(self, task_id):
        """The profiles of task ``task_id`` as an xarray Dataset.

        Dims ``harmonic`` (1: the drive frequency omega, 2: 2 omega) and ``chi`` (band centres,
        ``r / r_out``); coords ``chi_lo``, ``chi_hi``, ``chi_mean`` and ``count`` (disks per
        band); variables ``radial_<q>`` and ``azimuthal_<q>`` for each lock-in quantity ``q``
        of the band fits ``u = c + f sin(omega tau) + g cos(omega tau)`` (``c``, ``f``, ``g``,
        their ``_err``, ``rms_residual``, in units of r_out). Attrs: the task's id, seed,
        omega, ..., and each fit's ``<model>_kappa``, ``<model>_gamma0``, ...
        """
        import xarray as xr

        path = self._result_path(task_id)
        with self._open(path, "task_result") as f:
            if "profiles" not in f or "chi" not in f["profiles"]:
                raise StoreError(f"{path}: no /profiles/chi (a failed task has no profile)")
            p = f["profiles"]
            chi = p["chi"][()]
            coords = {"chi": ("chi", chi, {"units": "1 (r / r_out)", "long_name": "band centre"}), "harmonic": ("harmonic", [1, 2], {"units": "omega"})}
            for name, long_name in (("chi_lo", "band inner edge"), ("chi_hi", "band outer edge"), ("chi_mean", "mean chi of the band's disks")):
                if name in p:
                    coords[name] = ("chi", p[name][()], {"units": "1 (r / r_out)", "long_name": long_name})
            if "count" in p:
                coords["count"] = ("chi", p["count"][()], {"units": "disks", "long_name": "disks per band"})
            data = {}
            for component in ("radial", "azimuthal"):
                groups = [p.get(component), p.get(f"{component}_2w")]
                names = sorted({n for g in groups if g is not None for n, d in g.items() if getattr(d, "shape", None) == chi.shape})
                for q in names:
                    rows = [g[q][()].astype(np.float64) if g is not None and q in g else np.full(chi.shape, np.nan) for g in groups]
                    attrs = {"units": _UNITS.get(q, "r_out"), "long_name": f"{component} lock-in {q}"}
                    data[f"{component}_{q}"] = (("harmonic", "chi"), np.stack(rows), attrs)
            attrs = {k: _scalar(v) for k, v in f.attrs.items() if k in _TASK_ATTRS or k == "task_id"}
            attrs.update({f"profiles_{k}": _scalar(v) for k, v in p.attrs.items()})
            fits = f.get("fits")
            for model in fits.keys() if fits is not None else []:
                attrs.update({f"{model}_{k}": _scalar(v) for k, v in fits[model].attrs.items()})
        return xr.Dataset(data, coords=coords, attrs=attrs)

    def summary(self):
        """``summary.h5``'s statistics, one row per (model, omega point): ``model``, ``omega``,
        ``kappa_mean``, ``kappa_std`` (over configurations), ``kappa_ci95``, ``kappa_count``
        and the same for ``gamma0`` (the ``/table/<model>`` columns, further axes included),
        sorted by model and omega."""
        import pandas as pd

        frames = []
        with self._open_summary() as f:
            table = f.get("table")
            for model in table.keys() if table is not None else []:
                cols = {k: d[()] for k, d in table[model].items() if getattr(d, "ndim", None) == 1}
                df = pd.DataFrame(cols)
                df.insert(0, "model", model)
                if "omega" in df:
                    df.insert(1, "omega", df.pop("omega"))
                frames.append(df)
        if not frames:
            return pd.DataFrame(columns=["model", "omega"])
        out = pd.concat(frames, ignore_index=True)
        return out.sort_values(["model", "omega"], kind="stable").reset_index(drop=True)

    def trends(self):
        """The linear trends ``y = intercept + slope omega`` of the means, one row per
        (series, model, quantity): ``intercept``, ``slope``, their ``_err``, ``covariance``,
        ``chi2``, ``dof``, ``points``, ``weighted``, ``note`` (``/trends/<i>/<model>/<q>``)."""
        import pandas as pd

        rows = []
        with self._open_summary() as f:
            trends = f.get("trends")
            for series in trends.keys() if trends is not None else []:
                for model, group in trends[series].items():
                    if model == "axes":
                        continue
                    for quantity, t in group.items():
                        row = {"series": int(series) if series.isdigit() else series, "model": model, "quantity": quantity}
                        row.update({k: _scalar(v) for k, v in t.attrs.items()})
                        rows.append(row)
        return pd.DataFrame(rows)


def open_store(path):
    """Open the results directory ``path`` (``results/<sweep name>``) read-only."""
    return Store(os.fspath(path))
