"""kappa.fit against `kappa fit`: the same bits on a measured 20-band profile, the same errors."""

import json
import math
import re

import h5py
import numpy as np
import pytest

import kappa
from conftest import cli_message
from test_theory import PARAMS, largest_pause_of_this_thread

#: seed 0, omega 1.9 of results/paper.
TASK = "30c5e850be05ec9c8b3f56189f4afd8d"


@pytest.fixture(scope="module")
def profile(paper):
    """The task's radial profile at omega with its per-period errors, read with h5py alone."""
    with h5py.File(paper / "tasks" / TASK / "result.h5", "r") as r:
        p = r["profiles"]
        data = {k: p[k][()] for k in ("chi",)}
        data.update({k: p[f"radial/{src}"][()] for k, src in (("f", "f"), ("g", "g"), ("f_err", "f_err_periods"), ("g_err", "g_err_periods"))})
        return data, float(r.attrs["omega"])


def write_csv(path, data, columns):
    rows = [",".join(columns)] + [",".join(repr(float(data[c][i])) for c in columns) for i in range(len(data["chi"]))]
    path.write_text("\n".join(rows) + "\n")


def same(a, b):
    """Equal bits, the command line's JSON `null` standing for NaN."""
    if b is None:
        return a is None or (isinstance(a, float) and math.isnan(a))
    return a == b


def words(kind):
    return re.sub(r"(?<!^)(?=[A-Z])", " ", kind).lower()


CASES = [
    {},
    {"model": "closed"},
    {"free_deltas": True},
    {"free_deltas": True, "free_eps": True, "eps": 0.3},
]


@pytest.mark.parametrize("opts", CASES, ids=["exact", "closed", "free-deltas", "free-eps"])
@pytest.mark.parametrize("errors", [True, False], ids=["errors", "no-errors"])
def test_fit_equals_the_cli_to_the_last_bit(cli, tmp_path, profile, opts, errors):
    data, omega = profile
    columns = ["chi", "f", "g"] + (["f_err", "g_err"] if errors else [])
    csv = tmp_path / "profile.csv"
    write_csv(csv, data, columns)
    args = ["fit", csv, f"--omega={omega!r}", "--json", "--model", opts.get("model", "exact")]
    args += ["--free-deltas"] * opts.get("free_deltas", False) + ["--free-eps"] * opts.get("free_eps", False)
    args += [f"--eps={opts.get('eps', 0.5)!r}"]
    r = cli(*args)
    assert r.returncode == 0, r.stderr
    ref = json.loads(r.stdout)

    errs = {k: data[k] for k in ("f_err", "g_err")} if errors else {}
    got = kappa.fit(data["chi"], data["f"], data["g"], omega, **errs, **opts)
    for key in ("model", "omega", "chi_in", "kappa", "gamma0", "kappa_err", "gamma0_err", "eps", "eps_err", "delta1", "delta2"):
        assert same(getattr(got, key), ref[key]), key
    for key in ("delta1_err", "delta2_err", "deltas", "chi2", "dof", "chi2_dof", "converged", "convergence"):
        assert same(getattr(got, key), ref[key]), key
    for key in ("starts_tried", "starts_evaluated", "iterations"):
        assert getattr(got, key) == ref[key], key
    assert list(got.names) == ref["names"]
    assert all(same(a, b) for a, b in zip(got.covariance.ravel().tolist(), ref["covariance"], strict=True))
    assert [words(f["kind"]) for f in got.flags] == [re.split(r" [{(]", f)[0] for f in ref["flags"]]


def test_fit_recovers_the_parameters_of_a_noise_free_profile():
    chi = np.linspace(PARAMS["chi_in"], 1.0, 21)[:-1] + 0.01
    p = {**PARAMS, "chi_in": chi[0]}
    f, g = kappa.theory("exact", chi, **p)
    r = kappa.fit(chi, f, g, p["omega"])
    assert r.kappa == pytest.approx(1.8, rel=1e-9)
    assert r.gamma0 == pytest.approx(0.75, rel=1e-9)
    assert (r.delta1, r.delta2) == (-f[0], g[0])
    assert r.converged and r.convergence == "converged" and r.flags == ()
    assert r.scaling == "residual" and r.deltas == "first_band"


def test_fit_result_errors_are_the_roots_of_the_covariance(profile):
    data, omega = profile
    r = kappa.fit(data["chi"], data["f"], data["g"], omega, data["f_err"], data["g_err"], free_deltas=True)
    assert r.names == ("kappa", "gamma0", "delta1", "delta2")
    assert r.covariance.shape == (4, 4) and np.allclose(r.covariance, r.covariance.T, rtol=1e-9, atol=0)
    errs = np.sqrt(np.diag(r.covariance))
    assert errs.tolist() == pytest.approx([r.kappa_err, r.gamma0_err, r.delta1_err, r.delta2_err], rel=1e-12)
    assert r.scaling == "absolute" and r.dof == 2 * len(data["chi"]) - 4
    params = r.params()
    f, g = kappa.theory("exact", data["chi"], **params)
    resid = np.concatenate([(f - data["f"]) / data["f_err"], (g - data["g"]) / data["g_err"]])
    assert float(resid @ resid) == pytest.approx(r.chi2, rel=1e-9)


def test_fit_takes_lists_and_float32_arrays(profile):
    data, omega = profile
    ref = kappa.fit(data["chi"], data["f"], data["g"], omega)
    got = kappa.fit(data["chi"].tolist(), list(data["f"]), tuple(data["g"]), np.float64(omega))
    assert (got.kappa, got.gamma0, got.chi2) == (ref.kappa, ref.gamma0, ref.chi2)
    f32 = {k: data[k].astype(np.float32) for k in ("chi", "f", "g")}
    a = kappa.fit(f32["chi"], f32["f"], f32["g"], np.float32(omega))
    b = kappa.fit(*(f32[k].astype(np.float64) for k in ("chi", "f", "g")), float(np.float32(omega)))
    assert (a.kappa, a.gamma0) == (b.kappa, b.gamma0)


def test_fit_too_few_bands_raises_the_cli_message(cli, tmp_path, profile):
    data, omega = profile
    short = {k: v[:2] for k, v in data.items()}
    csv = tmp_path / "short.csv"
    write_csv(csv, short, ["chi", "f", "g"])
    r = cli("fit", csv, f"--omega={omega!r}")
    assert r.returncode == 4
    with pytest.raises(kappa.InvalidInputError) as e:
        kappa.fit(short["chi"], short["f"], short["g"], omega)
    # The command line names the file, Python "the profile".
    assert str(e.value) == cli_message(r.stderr).replace(str(csv), "the profile")
    assert str(e.value) == "cannot fit the profile: 2 residuals for 2 free parameters: no degrees of freedom left"


BAD = [
    ({"f": [1.0, 2.0]}, kappa.InvalidInputError, r"length mismatch in chi vs f: expected 20, got 2"),
    ({"g_err": None}, kappa.InvalidInputError, r"give both error columns or neither"),
    ({"f_nan": True}, kappa.InvalidInputError, r"non-finite value in f at index 3"),
    ({"f_err_zero": True}, kappa.InvalidInputError, r"error bar f_err\[5\] = 0 must be positive"),
    ({"reversed": True}, kappa.InvalidInputError, r"chi must increase strictly"),
    ({"model": "elastic"}, kappa.InvalidInputError, r"the elastic model has no parameter to fit"),
    ({"model": "bessel"}, kappa.InvalidInputError, r"unknown model `bessel`"),
    ({"omega": 0.0}, kappa.InvalidInputError, r"invalid parameter `omega` = 0"),
    ({"chi_in": 0.05}, kappa.InvalidInputError, r"chi_in must be the first band's chi"),
    ({"chi_2d": True}, kappa.InvalidInputError, r"chi: expected a 1-d array of numbers, got shape \(4, 5\)"),
]


@pytest.mark.parametrize("change,error,message", BAD, ids=[m.split(" ")[0] + str(i) for i, (_, _, m) in enumerate(BAD)])
def test_fit_bad_inputs_raise_clear_errors(profile, change, error, message):
    data, omega = profile
    args = {k: np.array(v) for k, v in data.items()}
    kw = {"omega": omega}
    for k, v in change.items():
        if k in ("f", "g_err"):
            args[k] = v
        elif k == "f_nan":
            args["f"][3] = np.nan
        elif k == "f_err_zero":
            args["f_err"][5] = 0.0
        elif k == "reversed":
            args = {k2: v2[::-1] for k2, v2 in args.items()}
        elif k == "chi_2d":
            args["chi"] = args["chi"].reshape(4, 5)
        else:
            kw[k] = v
    omega = kw.pop("omega")
    with pytest.raises(error, match=message):
        kappa.fit(args["chi"], args["f"], args["g"], omega, args["f_err"], args["g_err"], **kw)


def test_fit_releases_the_gil(profile):
    data, omega = profile
    work = lambda: kappa.fit(data["chi"], data["f"], data["g"], omega, free_deltas=True, free_eps=True)  # noqa: E731
    seconds, pause = largest_pause_of_this_thread(work)
    assert seconds > 0.1, f"the fit took {seconds:.3f} s: too short to tell"
    assert pause < seconds / 4, f"this thread paused {pause:.3f} s of the fit's {seconds:.3f} s: the GIL was held"
