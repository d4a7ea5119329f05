"""The store's conventions as netCDF-4 readers see them: xarray (through h5netcdf) opens a
result's groups with named dimensions and the store's units, the values h5py reads; the
package's fallback units for older files are the ones the store writes."""

import h5py
import numpy as np
import xarray as xr

import kappa
from conftest import require
from kappa import store as store_module


def a_result(root):
    return next(p for p in sorted((root / "tasks").glob("*/result.h5")))


def test_xarray_opens_a_result_with_named_dimensions_units_and_the_h5py_values(smoke_store):
    require("h5netcdf")
    path = a_result(smoke_store)
    profiles = xr.open_dataset(path, engine="h5netcdf", group="profiles")
    radial = xr.open_dataset(path, engine="h5netcdf", group="profiles/radial")
    training = xr.open_dataset(path, engine="h5netcdf", group="diagnostics/training")
    for ds in (profiles, radial, training):
        assert not [d for d in ds.sizes if str(d).startswith("phony_dim")], ds
    assert profiles["count"].dims == ("chi",) and profiles["chi"].attrs["units"] == "r_out"
    assert radial["f"].dims == ("chi",) and radial["f_err_periods"].dims == ("chi",)
    assert radial["f"].attrs["units"] == "r_out" and radial["f"].attrs["long_name"] == "lock-in sine amplitude f"
    assert training["max_displacement"].dims == ("block",) and training["max_displacement"].attrs["units"] == "length"
    assert profiles.attrs["samples_units"] == "1"
    with h5py.File(path, "r") as f:
        assert np.array_equal(profiles["chi"].values, f["profiles/chi"][()])
        assert np.array_equal(profiles["count"].values, f["profiles/count"][()])
        for q in ("c", "f", "g", "f_err", "g_err_periods", "rms_residual"):
            assert np.array_equal(radial[q].values, f[f"profiles/radial/{q}"][()], equal_nan=True), q
        assert np.array_equal(training["block"].values, f["diagnostics/training/block"][()])


def test_xarray_opens_the_summary_table_and_a_packing_with_named_dimensions(smoke_store):
    require("h5netcdf")
    table = xr.open_dataset(smoke_store / "summary.h5", engine="h5netcdf", group="table/exact")
    assert table["kappa_mean"].dims == ("omega",) and table["kappa_mean"].attrs["units"] == "1/r_out"
    packing = next((smoke_store / "packings").glob("*/packing.h5"))
    state = xr.open_dataset(packing, engine="h5netcdf", group="state")
    assert state["x"].dims == ("id",) and state["x"].attrs["units"] == "length" and state["vx"].attrs["units"] == "length/time"
    with h5py.File(packing, "r") as f:
        assert np.array_equal(state["radius"].values, f["state/radius"][()])


def test_the_packages_fallback_units_are_those_the_store_writes(smoke_store):
    with h5py.File(a_result(smoke_store), "r") as f:
        for name in ("chi", "chi_lo", "chi_hi", "chi_mean", "count"):
            assert f["profiles"][name].attrs["units"] == store_module._UNITS[name], name
        for name, d in f["profiles/radial"].items():
            assert d.attrs["units"] == store_module._UNITS[name], name
        for k, u in store_module._TASK_ATTRS.items():
            if u:
                assert f.attrs[f"{k}_units"] == u, k
        for k, u in store_module._FIT_UNITS.items():
            assert f["fits/exact"].attrs[f"{k}_units"] == u, k


def test_lists_read_as_lists_from_new_and_old_stores(smoke_store, paper):
    for root in (smoke_store, paper):
        t = kappa.open_store(root).tasks
        notes = t["exact_notes"].dropna()
        assert len(notes) and all(isinstance(n, list) for n in notes), notes
        assert t.attrs["units"]["exact_kappa"] == "1/r_out" and t.attrs["units"]["omega"] == "1"
        assert not [c for c in t.columns if c.endswith("_units")]
