"""kappa.open_store on results/paper against the command line's `kappa export csv` and the
files themselves; damaged, foreign and newer stores; fields the layout may gain."""

import csv
import json
import shutil

import h5py
import numpy as np
import pytest

import kappa

TASK = "30c5e850be05ec9c8b3f56189f4afd8d"  # seed 0, omega 1.9


@pytest.fixture(scope="module")
def store(paper):
    return kappa.open_store(paper)


@pytest.fixture(scope="module")
def export(cli, paper, tmp_path_factory):
    """`kappa export csv results/paper`: tasks.csv and points.csv as lists of dicts."""
    out = tmp_path_factory.mktemp("export")
    r = cli("export", "csv", paper, "--out", out)
    assert r.returncode == 0, r.stderr
    return {name: list(csv.DictReader((out / f"{name}.csv").open())) for name in ("tasks", "points")}


def test_tasks_has_one_row_per_task_of_the_index(store, paper):
    index = json.loads((paper / "index.json").read_text())
    ids = sorted(k for k, v in index.items() if v["kind"] == "task")
    t = store.tasks
    assert t.index.tolist() == ids and len(ids) == 80
    assert set(t["status"]) == {"done"}
    assert t.loc[TASK, "label"] == "seed 0, omega 1.9"


def test_tasks_equal_the_cli_export(store, export):
    t = store.tasks
    for row in export["tasks"]:
        task = t.loc[row["task_id"]]
        m = row["model"]
        assert int(row["seed"]) == task["seed"] and float(row["omega"]) == task["omega"]
        assert row["outcome"] == task["outcome"]
        for key in ("kappa", "kappa_err", "gamma0", "gamma0_err", "chi2_dof"):
            assert float(row[key]) == task[f"{m}_{key}"], (row["task_id"], m, key)
        assert (row["converged"] == "true") == bool(task[f"{m}_converged"])
        assert float(row["c_d"]) == task["c_d"] and float(row["t_c"]) == task["t_c"]
        assert row["flags"] == ";".join(task["flags"])
        assert task["n_flags"] == len(task["flags"])


def test_tasks_carry_the_resolved_parameters(store):
    t = store.tasks
    assert (t["system.n"] == 10000).all() and (t["analysis.bands"] == 20).all()
    assert t.loc[TASK, "protocol.amplitude"] == 0.05
    assert t.attrs["units"]["omega_phys"] == "1/time"


def test_summary_equals_the_cli_export(store, export):
    s = store.summary().set_index(["model", "omega"])
    assert len(s) == len(export["points"]) == 16
    for row in export["points"]:
        point = s.loc[(row["model"], float(row["omega"]))]
        for key in ("kappa_mean", "kappa_std", "gamma0_mean", "gamma0_std"):
            assert float(row[key]) == point[key], (row["model"], row["omega"], key)
        assert int(row["count"]) == point["kappa_count"]
        mean, ci = point["kappa_mean"], point["kappa_ci95"]
        assert float(row["kappa_ci95_lo"]) == pytest.approx(mean - ci, rel=1e-12)
        assert float(row["kappa_ci95_hi"]) == pytest.approx(mean + ci, rel=1e-12)


def test_trends_are_the_linear_fits_of_the_summary(store):
    tr = store.trends().set_index(["model", "quantity"])
    s = store.summary()
    for model in ("exact", "closed"):
        row = tr.loc[(model, "kappa")]
        assert row["points"] == (s["model"] == model).sum() == 8
        assert np.isfinite(row["intercept"]) and np.isfinite(row["slope"])


def test_profile_is_a_dataset_with_dims_units_and_the_file_values(store, paper):
    ds = store.profile(TASK)
    assert ds.sizes == {"harmonic": 2, "chi": 20}
    assert ds["harmonic"].values.tolist() == [1, 2]
    assert ds["radial_f"].dims == ("harmonic", "chi")
    # results/paper predates units in the files: the package gives the store's table's strings.
    assert ds["radial_f"].attrs["units"] == "r_out" and ds["chi"].attrs["units"] == "r_out"
    assert ds["count"].attrs["units"] == "1"
    with h5py.File(paper / "tasks" / TASK / "result.h5", "r") as r:
        assert np.array_equal(ds["chi"].values, r["profiles/chi"][()])
        for comp in ("radial", "azimuthal"):
            for q in ("c", "f", "g", "f_err", "g_err", "rms_residual"):
                assert np.array_equal(ds[f"{comp}_{q}"].sel(harmonic=1).values, r[f"profiles/{comp}/{q}"][()])
                assert np.array_equal(ds[f"{comp}_{q}"].sel(harmonic=2).values, r[f"profiles/{comp}_2w/{q}"][()])
        assert ds.attrs["exact_kappa"] == r["fits/exact"].attrs["kappa"]
    assert ds.attrs["task_id"] == TASK and ds.attrs["omega"] == 1.9


def test_a_stored_profile_refits_to_its_stored_fit(store):
    """The pipeline fits the radial profile with its per-period errors; kappa.fit on what the
    store holds gives the store's numbers (a change of the fits since results/paper was run
    also fails this)."""
    ds = store.profile(TASK)
    p = ds.sel(harmonic=1)
    for model in ("exact", "closed"):
        r = kappa.fit(p.chi, p.radial_f, p.radial_g, ds.attrs["omega"], p.radial_f_err_periods, p.radial_g_err_periods, model=model)
        assert r.kappa == pytest.approx(ds.attrs[f"{model}_kappa"], rel=1e-9)
        assert r.gamma0 == pytest.approx(ds.attrs[f"{model}_gamma0"], rel=1e-9)
        assert r.chi2_dof == pytest.approx(ds.attrs[f"{model}_chi2_dof"], rel=1e-9)


@pytest.fixture
def small(paper, tmp_path):
    """A copy of results/paper with two tasks and the summary."""
    root = tmp_path / "small"
    (root / "tasks").mkdir(parents=True)
    for name in ("kappa-store.json", "summary.h5"):
        shutil.copy(paper / name, root / name)
    index = json.loads((paper / "index.json").read_text())
    keep = [TASK, "02a0b7be2013b4f5b8ed8a1225944870"]
    (root / "index.json").write_text(json.dumps({k: index[k] for k in keep}))
    for k in keep:
        shutil.copytree(paper / "tasks" / k, root / "tasks" / k)
    return root


def test_fields_the_layout_may_gain_are_tolerated(small):
    path = small / "tasks" / TASK / "result.h5"
    with h5py.File(path, "r+") as f:
        f.attrs["checksum"] = "sha256:0123"
        f["fits/exact"].attrs["kappa_ci95"] = 0.1
        f.create_group("moduli").attrs["lambda_affine"] = 2.5
        f["profiles/radial"].create_dataset("f_err_bootstrap", data=np.full(20, 1e-6))
        f["profiles/radial"].create_dataset("per_sample", data=np.zeros((20, 3)))
    with h5py.File(small / "summary.h5", "r+") as f:
        f.attrs["checksum"] = "sha256:4567"
    s = kappa.open_store(small)
    assert len(s.tasks) == 2 and s.tasks.loc[TASK, "exact_kappa_ci95"] == 0.1
    ds = s.profile(TASK)
    assert np.all(ds["radial_f_err_bootstrap"].sel(harmonic=1).values == 1e-6)
    assert np.isnan(ds["radial_f_err_bootstrap"].sel(harmonic=2).values).all()
    assert "radial_per_sample" not in ds
    assert len(s.summary()) == 16


def test_a_task_without_a_result_is_listed_with_its_status(small):
    index = json.loads((small / "index.json").read_text())
    index["ffff0000ffff0000ffff0000ffff0000"] = {"kind": "task", "status": "running", "label": "seed 9, omega 9"}
    (small / "index.json").write_text(json.dumps(index))
    s = kappa.open_store(small)
    row = s.tasks.loc["ffff0000ffff0000ffff0000ffff0000"]
    assert row["status"] == "running" and np.isnan(row["omega"])
    with pytest.raises(kappa.StoreError, match="has no result yet"):
        s.profile("ffff0000ffff0000ffff0000ffff0000")


def test_unknown_task_names_the_store_and_what_exists(store):
    with pytest.raises(kappa.StoreError, match=r"no task `nope` \(the store has 80 tasks, e.g. 02a0b7be"):
        store.profile("nope")


def test_not_a_store_or_missing_raises_store_error(tmp_path):
    with pytest.raises(kappa.StoreError, match="no such directory"):
        kappa.open_store(tmp_path / "absent")
    with pytest.raises(kappa.StoreError, match=r"not a kappa results directory \(no kappa-store.json\)"):
        kappa.open_store(tmp_path)
    (tmp_path / "kappa-store.json").write_text("{not json")
    with pytest.raises(kappa.StoreError, match="kappa-store.json: not valid JSON"):
        kappa.open_store(tmp_path)
    (tmp_path / "kappa-store.json").write_text('{"format": "one"}')
    with pytest.raises(kappa.StoreError, match=r"field `format` is 'one'; expected an integer"):
        kappa.open_store(tmp_path)


def test_a_newer_store_is_refused(small):
    (small / "kappa-store.json").write_text('{"format": 2, "created_by": "kappa 9"}')
    with pytest.raises(kappa.StoreError, match="store format 2 is newer than this kappa's 1"):
        kappa.open_store(small)


def test_a_newer_or_foreign_file_is_refused(small):
    path = small / "tasks" / TASK / "result.h5"
    with h5py.File(path, "r+") as f:
        f.attrs["kappa_format"] = np.uint64(2)
    with pytest.raises(kappa.StoreError, match="kappa_format 2 is not one this kappa reads"):
        kappa.open_store(small).profile(TASK)
    shutil.copy(small / "summary.h5", path)
    with pytest.raises(kappa.StoreError, match="a `summary` file, not a `task_result` file"):
        kappa.open_store(small).profile(TASK)


def test_a_damaged_result_names_the_file(small):
    path = small / "tasks" / TASK / "result.h5"
    path.write_bytes(b"not hdf5")
    with pytest.raises(kappa.StoreError, match=f"{path}: cannot open as HDF5"):
        kappa.open_store(small).tasks


def test_a_failed_task_without_profiles_says_so(small):
    path = small / "tasks" / TASK / "result.h5"
    with h5py.File(path, "r+") as f:
        del f["profiles"]
    with pytest.raises(kappa.StoreError, match="no /profiles/chi"):
        kappa.open_store(small).profile(TASK)


def test_a_store_without_summary_says_how_to_get_one(small):
    (small / "summary.h5").unlink()
    with pytest.raises(kappa.StoreError, match="no summary"):
        kappa.open_store(small).summary()


def test_packings_hold_the_c_d_every_task_of_their_seed_used(store, paper):
    pk = store.packings()
    assert len(pk) == len(list((paper / "packings").iterdir())) == 10
    assert sorted(pk["seed"]) == list(range(10))
    assert set(pk["moduli.source"]) == {"measured"}
    by_seed = pk.set_index("seed")["moduli.c_d"]
    t = store.tasks
    assert (t["c_d"] == t["seed"].map(by_seed)).all()
    assert (pk["report.contacts.disks"] == 10000).all()


def test_moduli_fields_the_layout_may_gain_are_read(paper, tmp_path):
    root = tmp_path / "s"
    root.mkdir()
    shutil.copy(paper / "kappa-store.json", root)
    src = next((paper / "packings").iterdir())
    shutil.copytree(src, root / "packings" / src.name)
    with h5py.File(root / "packings" / src.name / "packing.h5", "r+") as f:
        f["moduli"].attrs["lambda_affine"] = 1500.0
        f["moduli"].create_group("future").attrs["mu"] = 200.0
        f.attrs["checksum"] = "sha256:89ab"
    pk = kappa.open_store(root).packings()
    assert pk.loc[src.name, "moduli.lambda_affine"] == 1500.0
    assert pk.loc[src.name, "moduli.future.mu"] == 200.0
    # The groups the layout has gained since: the box's affine moduli, the annulus' own.
    assert pk.loc[src.name, "moduli.affine.c_d"] > pk.loc[src.name, "moduli.c_d"]
    assert pk.loc[src.name, "moduli.annulus.c_d"] > 0
