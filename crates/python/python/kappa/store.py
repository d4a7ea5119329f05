"""A kappa results directory, read-only, as pandas and xarray objects.

Read with h5py following the documented layout (README "Result store layout",
``crates/sweep/src/layout.rs``) rather than through kappa's Rust reader: the package then
carries no HDF5 library of its own, so a process that also imports h5py never holds two
libhdf5 builds, and the native module stays the theory and the fits alone. Reading is
defensive: attributes, datasets and groups the layout may gain are kept or ignored, never an
error; an absent optional one reads as NaN. Units are the store's own: a dataset's ``units``
and ``long_name`` attributes, a numeric attribute ``x``'s sibling ``x_units`` (collected into
``attrs["units"]``, not made columns); stores written before files carried them get the same
strings from the table below (kappa-store's ``units.rs``).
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

#: Suffix of the attribute that holds a numeric attribute's unit (``omega_units``).
_UNITS_SUFFIX = "_units"

#: Units of a profile's quantities (README: profiles in units of r_out), for files written
#: before datasets carried ``units``: kappa-store's table (``crates/store/src/units.rs``).
_UNITS = {
    "chi": "r_out",
    "chi_lo": "r_out",
    "chi_hi": "r_out",
    "chi_mean": "r_out",
    "count": "1",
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

#: Root attributes of result.h5 copied into the task table, with their units (kappa-store's
#: table; ``""`` for the non-numeric ``outcome``).
_TASK_ATTRS = {
    "seed": "1",
    "omega": "1",
    "omega_phys": "1/time",
    "outcome": "",
    "c_d": "length/time",
    "t_c": "time",
    "r_out": "length",
    "r_in_ref": "length",
    "dt": "time",
    "steps_per_period": "1",
    "particle_steps": "1",
    "wall_seconds": "s",
}

#: Units of a fit's attributes, for files written before attributes carried ``x_units``.
_FIT_UNITS = {
    "index": "1",
    "kappa": "1/r_out",
    "kappa_err": "1/r_out",
    "gamma0": "1",
    "gamma0_err": "1",
    "eps": "1",
    "delta1": "r_out",
    "delta2": "r_out",
    "chi_in": "r_out",
    "chi2_dof": "1",
    "dof": "1",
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


def _value(v):
    """An HDF5 attribute as a plain Python value; a string array (kappa's lists) as a list."""
    if isinstance(v, np.ndarray):
        return [_scalar(x) for x in v.tolist()]
    return _scalar(v)


def _str_list(v, where):
    """A list of strings: a string array, or the JSON text older files hold it as."""
    v = _value(v)
    if isinstance(v, str):
        v = _json(v, where)
    if not isinstance(v, list):
        raise StoreError(f"{where}: expected a list of strings, found {v!r}")
    return [str(x) for x in v]


def _split_units(attrs):
    """``(values, units)`` of a group's attributes: each ``x_units`` moved to ``units[x]``."""
    values, units = {}, {}
    for k, v in attrs.items():
        if k.endswith(_UNITS_SUFFIX) and k[: -len(_UNITS_SUFFIX)] in attrs:
            units[k[: -len(_UNITS_SUFFIX)]] = _scalar(v)
        else:
            values[k] = _value(v)
    return values, units


def _json(text, where):
    try:
        return json.loads(text)
    except (TypeError, ValueError) as e:
        raise StoreError(f"{where}: not valid JSON ({e})") from None


def _flag_kinds(flags):
    """Kind names of a ``flags_json`` list (``[{"Kind": {...}}, "Kind", ...]``)."""
    return [f if isinstance(f, str) else next(iter(f)) for f in flags]


def _group_attrs(group, prefix, units=None):
    """The attributes of ``group`` and of the groups below it, keyed ``prefix.sub.attr``; their
    units go into ``units`` under the same keys."""
    values, found = _split_units(group.attrs)
    out = {f"{prefix}.{k}": v for k, v in values.items()}
    if units is not None:
        units.update({f"{prefix}.{k}": u for k, u in found.items()})
    for name, sub in group.items():
        if hasattr(sub, "keys"):
            out.update(_group_attrs(sub, f"{prefix}.{name}", units))
    return out


def _labels(dataset, name, long_name=None):
    """``units`` and ``long_name`` of the dataset ``name``: its own attributes, else the
    table's unit and ``long_name`` (for files written before datasets carried them)."""
    a = dataset.attrs if dataset is not None else {}
    units = _scalar(a["units"]) if "units" in a else _UNITS.get(name, "r_out")
    long_name = _scalar(a["long_name"]) if "long_name" in a else (long_name or name)
    return {"units": units, "long_name": long_name}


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
        units = {k: u for k, u in _TASK_ATTRS.items() if u}
        for task_id in self.task_ids():
            entry = index.get(task_id, {})
            row = {"task_id": task_id, "status": entry.get("status"), "label": entry.get("label")}
            path = self.path / "tasks" / task_id / "result.h5"
            if path.is_file():
                row.update(self._task_row(path, units))
            rows.append(row)
        df = pd.DataFrame(rows)
        if df.empty:
            df = pd.DataFrame(columns=["task_id", "status", "label"])
        df = df.set_index("task_id")
        df.attrs["units"] = units
        return df

    def _task_row(self, path, units):
        with self._open(path, "task_result") as f:
            a = f.attrs
            row = {k: _scalar(a[k]) if k in a else math.nan for k in _TASK_ATTRS}
            units.update({k: _scalar(a[f"{k}{_UNITS_SUFFIX}"]) for k in _TASK_ATTRS if f"{k}{_UNITS_SUFFIX}" in a})
            flags = _json(_scalar(a["flags_json"]), f"{path}: attribute flags_json") if "flags_json" in a else []
            row["flags"] = _flag_kinds(flags)
            row["n_flags"] = len(flags)
            fits = f.get("fits")
            for model in fits.keys() if fits is not None else []:
                values, found = _split_units(fits[model].attrs)
                for k, v in values.items():
                    row[f"{model}_{k}"] = _str_list(v, f"{path}: /fits/{model}@notes") if k == "notes" else v
                    if k in _FIT_UNITS or k in found:
                        units[f"{model}_{k}"] = found.get(k, _FIT_UNITS.get(k))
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
        units = {}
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
                        row.update(_group_attrs(group, name, units))
            rows.append(row)
        if not rows:
            return pd.DataFrame(columns=["packing_id", "seed", "dt_max"]).set_index("packing_id")
        df = pd.DataFrame(rows).set_index("packing_id")
        df.attrs["units"] = units
        return df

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
            coords = {"chi": ("chi", chi, _labels(p["chi"], "chi", "band centre, chi = r / r_out")), "harmonic": ("harmonic", [1, 2], {"units": "1", "long_name": "harmonic of omega"})}
            for name, long_name in (("chi_lo", "band inner edge"), ("chi_hi", "band outer edge"), ("chi_mean", "mean reference chi of the band's disks"), ("count", "disks per band")):
                if name in p:
                    coords[name] = ("chi", p[name][()], _labels(p[name], name, long_name))
            data = {}
            for component in ("radial", "azimuthal"):
                groups = [p.get(component), p.get(f"{component}_2w")]
                names = sorted({n for g in groups if g is not None for n, d in g.items() if getattr(d, "shape", None) == chi.shape})
                for q in names:
                    rows = [g[q][()].astype(np.float64) if g is not None and q in g else np.full(chi.shape, np.nan) for g in groups]
                    first = next((g[q] for g in groups if g is not None and q in g), None)
                    labels = _labels(first, q)
                    labels["long_name"] = f"{component}: {labels['long_name']}"
                    data[f"{component}_{q}"] = (("harmonic", "chi"), np.stack(rows), labels)
            attrs = {k: _scalar(v) for k, v in f.attrs.items() if k in _TASK_ATTRS or k == "task_id"}
            attrs.update({f"profiles_{k}": v for k, v in _split_units(p.attrs)[0].items()})
            fits = f.get("fits")
            for model in fits.keys() if fits is not None else []:
                values, _ = _split_units(fits[model].attrs)
                attrs.update({f"{model}_{k}": (_str_list(v, f"{path}: /fits/{model}@notes") if k == "notes" else v) for k, v in values.items()})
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
                        row.update(_split_units(t.attrs)[0])
                        rows.append(row)
        return pd.DataFrame(rows)


def open_store(path):
    """Open the results directory ``path`` (``results/<sweep name>``) read-only."""
    return Store(os.fspath(path))
