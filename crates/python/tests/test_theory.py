"""kappa.theory against `kappa theory`: the same bits, the same errors."""

import json
import sys
import threading
import time

import numpy as np
import pytest

import kappa
from conftest import cli_message

PARAMS = {"omega": 1.9, "kappa": 1.8, "gamma0": 0.75, "eps": 0.5, "chi_in": 0.2, "delta1": 0.002, "delta2": 0.0005}


def cli_theory(cli, model, chi, **p):
    args = ["theory", "--model", model, "--format", "json", "--chi", ",".join(repr(float(c)) for c in chi)]
    for k, v in p.items():
        args.append(f"--{k.replace('_', '-')}={v!r}")
    r = cli(*args)
    assert r.returncode == 0, r.stderr
    return json.loads(r.stdout)


@pytest.mark.parametrize("model", ["elastic", "closed", "exact"])
def test_theory_equals_the_cli_to_the_last_bit(cli, model):
    chi = np.linspace(0.2, 1.0, 41)
    ref = cli_theory(cli, model, chi, **PARAMS)
    f, g = kappa.theory(model, chi, **PARAMS)
    assert ref["chi"] == chi.tolist()
    # JSON floats are shortest round-trip decimals: equal lists are equal bits.
    assert f.tolist() == ref["f"]
    assert g.tolist() == ref["g"]


def test_theory_meets_the_boundary_conditions():
    f, g = kappa.theory("exact", [0.2, 1.0], **PARAMS)
    assert f[0] == pytest.approx(-PARAMS["delta1"], abs=1e-15)
    assert g[0] == pytest.approx(PARAMS["delta2"], abs=1e-15)
    assert abs(f[1]) < 1e-15 and abs(g[1]) < 1e-15


def test_theory_keeps_the_shape_of_chi():
    grid = np.linspace(0.2, 1.0, 12).reshape(3, 4)
    f, g = kappa.theory("closed", grid, **PARAMS)
    assert f.shape == g.shape == (3, 4)
    f1, g1 = kappa.theory("closed", grid.ravel(), **PARAMS)
    assert np.array_equal(f.ravel(), f1) and np.array_equal(g.ravel(), g1)
    f0, g0 = kappa.theory("closed", 0.5, **PARAMS)
    assert f0.shape == () and g0.shape == ()


def test_theory_takes_numpy_scalars_lists_and_other_dtypes():
    chi = np.linspace(0.2, 1.0, 9)
    f, g = kappa.theory("exact", chi, **PARAMS)
    numpy_params = {k: np.float64(v) for k, v in PARAMS.items()}
    numpy_params["omega"] = np.array(PARAMS["omega"])  # a 0-d array
    for c in (chi.tolist(), chi[::-1][::-1], np.asarray(chi, dtype=np.longdouble)):
        f2, g2 = kappa.theory("exact", c, **numpy_params)
        assert np.array_equal(f, f2) and np.array_equal(g, g2)
    # float32 values are widened exactly, as the command line parses their decimal repr.
    f3, _ = kappa.theory("exact", chi, **{**PARAMS, "gamma0": np.float32(0.75)})
    assert np.array_equal(f, f3)
    f4, _ = kappa.theory("elastic", chi, omega=np.int64(2), chi_in=0.2, delta1=0.002, delta2=0.0005)
    f5, _ = kappa.theory("elastic", chi, omega=2.0, chi_in=0.2, delta1=0.002, delta2=0.0005)
    assert np.array_equal(f4, f5)


def test_elastic_ignores_kappa_and_gamma0():
    chi = np.linspace(0.2, 1.0, 5)
    a = kappa.theory("elastic", chi, omega=1.9, chi_in=0.2, delta1=0.002, delta2=0.0005)
    b = kappa.theory("elastic", chi, **PARAMS)
    assert np.array_equal(a[0], b[0]) and np.array_equal(a[1], b[1])


def test_theory_bad_parameter_raises_the_cli_message(cli):
    bad = {**PARAMS, "omega": -1.0}
    r = cli("theory", "--model", "exact", "--chi", "0.5", *(f"--{k.replace('_', '-')}={v!r}" for k, v in bad.items()))
    assert r.returncode == 2
    with pytest.raises(kappa.InvalidInputError) as e:
        kappa.theory("exact", [0.5], **bad)
    assert str(e.value) == cli_message(r.stderr)
    assert str(e.value) == "cannot evaluate the exact model: invalid parameter `omega` = -1: must be finite and > 0"
    assert isinstance(e.value, ValueError)


@pytest.mark.parametrize("name,value", [("chi_in", 1.5), ("kappa", -0.1), ("gamma0", float("nan")), ("delta1", float("inf"))])
def test_theory_out_of_range_values_name_the_parameter(name, value):
    with pytest.raises(kappa.InvalidInputError, match=f"invalid parameter `{name}`"):
        kappa.theory("exact", [0.5], **{**PARAMS, name: value})


@pytest.mark.parametrize("model", ["closed", "exact"])
def test_theory_requires_kappa_and_gamma0_as_the_cli(cli, model):
    r = cli("theory", "--model", model, "--omega", "1.9", "--gamma0", "0.75", "--chi-in", "0.2", "--delta1", "0.002", "--delta2", "0.0005", "--chi", "0.5")
    assert r.returncode == 2
    with pytest.raises(kappa.InvalidInputError) as e:
        kappa.theory(model, [0.5], omega=1.9, gamma0=0.75, chi_in=0.2, delta1=0.002, delta2=0.0005)
    # The command line names its flag (`--kappa`), Python its argument (`kappa`).
    assert "--" + str(e.value) == cli_message(r.stderr)


def test_theory_unknown_model_lists_the_valid_ones():
    with pytest.raises(kappa.InvalidInputError, match=r"unknown model `bessel` \(valid: elastic, closed, exact\)"):
        kappa.theory("bessel", [0.5], **PARAMS)


@pytest.mark.parametrize("chi", [[0.5, 0.0], [-0.3], [0.5, float("nan")]])
def test_theory_rejects_chi_that_is_not_positive(chi):
    with pytest.raises(kappa.InvalidInputError, match=r"chi \(must be finite and > 0\) at index"):
        kappa.theory("exact", chi, **PARAMS)


def test_theory_rejects_what_is_not_numbers():
    with pytest.raises(kappa.InvalidInputError, match="chi: expected numbers"):
        kappa.theory("exact", ["a", "b"], **PARAMS)
    with pytest.raises(TypeError):
        kappa.theory("exact", [0.5], **{**PARAMS, "omega": "fast"})


def largest_pause_of_this_thread(work):
    """Runs `work` in another thread while this one counts; returns (work's duration, the
    longest this thread went without running). Holding the GIL through `work` makes the two
    about equal; releasing it keeps the pause at the interpreter's switch interval."""
    done = threading.Event()
    span = {}

    def run():
        t0 = time.perf_counter()
        work()
        span["seconds"] = time.perf_counter() - t0
        done.set()

    worker = threading.Thread(target=run)
    last = time.perf_counter()
    pause = 0.0
    worker.start()
    while not done.is_set():
        now = time.perf_counter()
        pause = max(pause, now - last)
        last = now
    worker.join()
    return span["seconds"], pause


def test_theory_releases_the_gil():
    chi = np.linspace(0.2, 1.0, 40_000)
    seconds, pause = largest_pause_of_this_thread(lambda: kappa.theory("exact", chi, **PARAMS))
    assert seconds > 20 * sys.getswitchinterval(), f"the call took {seconds:.3f} s: too short to tell"
    assert pause < seconds / 4, f"this thread paused {pause:.3f} s of the call's {seconds:.3f} s: the GIL was held"


def elastic_resonance(chi_in):
    """The first omega where the elastic annulus resonates (the profile's denominator vanishes),
    by bisection on the sign change of f(0.5) through its pole; the first omega at which the
    model reports the resonance."""
    p = {"chi_in": chi_in, "delta1": 1.0, "delta2": 0.0}

    def f(w):
        return float(kappa.theory("elastic", 0.5, omega=w, **p)[0])

    grid = np.arange(1.0, 6.0, 0.01)
    values = [f(w) for w in grid]
    k = next(k for k in range(len(grid) - 1) if values[k] * values[k + 1] < 0 and min(abs(values[k]), abs(values[k + 1])) > 1)
    lo, hi = grid[k], grid[k + 1]
    for _ in range(200):
        mid = 0.5 * (lo + hi)
        try:
            v = f(mid)
        except kappa.ComputationError:
            return float(mid)
        lo, hi = (mid, hi) if v * f(lo) > 0 else (lo, mid)
    pytest.fail(f"no resonance reported in [{lo}, {hi}]")


def test_a_resonant_annulus_raises_computation_error_with_the_cli_message(cli):
    omega = elastic_resonance(0.2)
    # Elastic modes of an annulus with chi_in = 0.2 sit near omega = pi / (1 - chi_in) = 3.9 and above.
    assert 3.9 < omega < 4.5
    for model in ("elastic", "exact"):
        with pytest.raises(kappa.ComputationError) as e:
            kappa.theory(model, [0.5], omega=omega, kappa=0.0, gamma0=0.0, chi_in=0.2, delta1=1.0, delta2=0.0)
        assert str(e.value).startswith(f"cannot evaluate the {model} model: boundary-value problem is resonant")
        assert isinstance(e.value, RuntimeError) and not isinstance(e.value, ValueError)
        r = cli("theory", "--model", model, f"--omega={omega!r}", "--kappa=0", "--gamma0=0", "--chi-in=0.2", "--delta1=1", "--delta2=0", "--chi=0.5")
        assert r.returncode == 4
        assert str(e.value) == cli_message(r.stderr)
