#!/usr/bin/env python3
"""Generate the reference tables used by kappa-analysis tests.

Run from this directory:  python3 gen_reference.py
Writes bessel_reference.csv and models_reference.csv next to itself.

* bessel_reference.csv: J1(zeta), Y1(zeta) for complex zeta from SciPy (AMOS zbesj/zbesy),
  |zeta| up to 100, including arguments within 1e-10 of the real axis and at the real zeros of
  J1; also the same from mpmath at 40 digits (columns *_mp_*), an independent check.
* models_reference.csv: f(chi), g(chi) of the three models of docs/physics.md §8:
  elastic (eq. bessel3), the paper's closed form z = G J1(zeta) + H Y1(zeta), and the exact
  solution of chi^2 z'' + chi z' + (chi^2 [kappa^2 + omega^2 + i gamma(chi) omega] - 1) z = 0,
  gamma(chi) = gamma0 (chi/chi_in)^eps, z(chi_in) = delta2 - i delta1, z(1) = 0, g = Re z,
  f = Im z.  The exact solution here is built from two fundamental solutions started at chi_in
  (a different construction from the Rust solver, which shoots one solution from chi = 1),
  integrated by DOP853 at rtol 1e-13.
* ensemble_reference.csv: Student-t 97.5% quantiles and weighted straight-line fits
  (numpy.polyfit with absolute and residual-scaled covariance).
"""
import csv
import os

import mpmath
import numpy as np
import scipy
from scipy.integrate import solve_ivp
from scipy.special import jv, yv

HERE = os.path.dirname(os.path.abspath(__file__))


def bessel_points():
    pts = []
    res = [0.05, 0.3, 1.0, 1.8411837813406593, 2.5, 3.8317059702075125, 5.0, 7.0155866698156187,
           9.3, 13.0, 17.5, 24.0, 33.3, 47.0, 61.0, 77.7, 89.0, 99.5]
    ims = [0.0, 1e-10, 1e-6, 1e-3, 0.05, 0.3, 1.0, 3.0, 10.0]
    for x in res:
        for y in ims:
            if abs(complex(x, y)) <= 100.0:
                pts.append(complex(x, y))
    # Arguments that the models produce: chi * sqrt(kappa^2 + omega^2 + i gamma omega).
    rng = np.random.default_rng(20261213)
    for _ in range(60):
        chi = rng.uniform(0.08, 1.0)
        kappa = rng.uniform(0.0, 14.0)
        omega = rng.uniform(0.5, 7.0)
        gamma = rng.uniform(0.0, 4.0)
        pts.append(chi * np.sqrt(complex(kappa**2 + omega**2, gamma * omega)))
    # A dense scan along (and just off) the real axis, where the functions oscillate.
    for x in np.linspace(0.05, 100.0, 240):
        for y in (0.0, 1e-12, 1e-4):
            pts.append(complex(x, y))
    # Large arguments and the fourth quadrant for symmetry coverage.
    for _ in range(30):
        r = rng.uniform(10.0, 100.0)
        th = rng.uniform(-0.3, 1.2)
        pts.append(r * np.exp(1j * th))
    return pts


def write_bessel():
    path = os.path.join(HERE, "bessel_reference.csv")
    with open(path, "w", newline="") as fh:
        w = csv.writer(fh)
        fh.write(f"# J1, Y1 of complex argument from scipy {scipy.__version__} (AMOS); gen_reference.py\n")
        w.writerow(["zeta_re", "zeta_im", "j1_re", "j1_im", "y1_re", "y1_im", "j1_mp_re", "j1_mp_im", "y1_mp_re", "y1_mp_im"])
        mpmath.mp.dps = 40
        for z in bessel_points():
            j = jv(1, z)
            y = yv(1, z)
            zm = mpmath.mpc(z.real, z.imag)
            jm = complex(mpmath.besselj(1, zm))
            ym = complex(mpmath.bessely(1, zm))
            w.writerow([repr(float(v)) for v in (z.real, z.imag, j.real, j.imag, y.real, y.imag, jm.real, jm.imag, ym.real, ym.imag)])


def gamma_of(chi, p):
    return p["gamma0"] * (chi / p["chi_in"]) ** p["eps"]


def closed(chi, p):
    d = complex(p["delta2"], -p["delta1"])

    def zeta(c):
        return c * np.sqrt(complex(p["kappa"] ** 2 + p["omega"] ** 2, gamma_of(c, p) * p["omega"]))

    zi, z1 = zeta(p["chi_in"]), zeta(1.0)
    D = jv(1, zi) * yv(1, z1) - jv(1, z1) * yv(1, zi)
    G = d * yv(1, z1) / D
    H = -d * jv(1, z1) / D
    zc = np.array([zeta(c) for c in chi])
    return G * jv(1, zc) + H * yv(1, zc)


def elastic(chi, p):
    q = dict(p)
    q["kappa"] = 0.0
    q["gamma0"] = 0.0
    return closed(chi, q)


def exact(chi, p):
    w = p["omega"]

    def q(c):
        return complex(p["kappa"] ** 2 + w**2, gamma_of(c, p) * w)

    def rhs(c, y):
        z = complex(y[0], y[1])
        dz = complex(y[2], y[3])
        d2 = -dz / c - (q(c) - 1.0 / c**2) * z
        return [dz.real, dz.imag, d2.real, d2.imag]

    lo = min(min(chi), p["chi_in"])
    hi = max(max(chi), 1.0)
    opts = dict(method="DOP853", rtol=1e-13, atol=1e-16, dense_output=True)

    def fundamental(y0):
        up = solve_ivp(rhs, (p["chi_in"], hi), y0, **opts)
        dn = solve_ivp(rhs, (p["chi_in"], lo), y0, **opts) if lo < p["chi_in"] else None

        def ev(c):
            s = dn.sol(c) if (c < p["chi_in"] and dn is not None) else up.sol(c)
            return complex(s[0], s[1])

        return ev

    w1 = fundamental([1.0, 0.0, 0.0, 0.0])
    w2 = fundamental([0.0, 0.0, 1.0, 0.0])
    d = complex(p["delta2"], -p["delta1"])
    a = -w1(1.0) / w2(1.0)
    return np.array([d * (w1(c) + a * w2(c)) for c in chi])


CASES = [
    # the paper's fits (Fig. compare1) and the range of the sweep
    dict(omega=1.90, kappa=1.8, gamma0=0.75, eps=0.5, chi_in=0.12, delta1=0.01, delta2=0.002),
    dict(omega=4.44, kappa=4.5, gamma0=0.9, eps=0.5, chi_in=0.12, delta1=0.01, delta2=-0.003),
    dict(omega=6.34, kappa=6.5, gamma0=1.0, eps=0.5, chi_in=0.12, delta1=0.008, delta2=0.004),
    dict(omega=1.5, kappa=7.0, gamma0=1.0, eps=0.5, chi_in=0.1, delta1=0.3, delta2=0.0),
    dict(omega=5.0, kappa=3.0, gamma0=1.2, eps=0.5, chi_in=0.2, delta1=0.3, delta2=0.1),
    dict(omega=3.0, kappa=2.0, gamma0=0.5, eps=0.0, chi_in=0.15, delta1=0.02, delta2=0.01),
    dict(omega=2.5, kappa=10.0, gamma0=2.0, eps=1.0, chi_in=0.1, delta1=0.05, delta2=-0.02),
    dict(omega=6.5, kappa=12.0, gamma0=0.6, eps=0.5, chi_in=0.18, delta1=0.01, delta2=0.01),
]


def write_models():
    path = os.path.join(HERE, "models_reference.csv")
    with open(path, "w", newline="") as fh:
        fh.write(f"# f, g of the elastic, closed and exact models from scipy {scipy.__version__}; gen_reference.py\n")
        w = csv.writer(fh)
        w.writerow(["case", "model", "omega", "kappa", "gamma0", "eps", "chi_in", "delta1", "delta2", "chi", "f", "g"])
        for k, p in enumerate(CASES):
            chi = np.concatenate([np.linspace(p["chi_in"], 1.0, 13), [0.5 * (p["chi_in"] + 1.0) + 0.013]])
            for name, fn in (("elastic", elastic), ("closed", closed), ("exact", exact)):
                z = fn(chi, p)
                for c, zz in zip(chi, z):
                    w.writerow([k, name, p["omega"], p["kappa"], p["gamma0"], p["eps"], p["chi_in"],
                                p["delta1"], p["delta2"], repr(float(c)), repr(float(zz.imag)), repr(float(zz.real))])


def write_ensemble():
    """Student-t quantiles and weighted linear fits (numpy.polyfit) for the ensemble statistics."""
    from scipy.stats import t as student_t

    path = os.path.join(HERE, "ensemble_reference.csv")
    with open(path, "w", newline="") as fh:
        fh.write(f"# Student-t quantiles and weighted line fits from scipy {scipy.__version__} / numpy {np.__version__}; gen_reference.py\n")
        w = csv.writer(fh)
        w.writerow(["kind", "key", "value"])
        for dof in (1, 2, 3, 5, 9, 10, 29):
            w.writerow(["t975", dof, repr(float(student_t.ppf(0.975, dof)))])
        omega = np.array([1.5, 1.9, 2.5, 3.2, 4.44, 5.0, 6.34])
        kappa = np.array([1.41, 1.83, 2.49, 3.31, 4.52, 4.95, 6.47])
        sigma = np.array([0.10, 0.12, 0.15, 0.2, 0.25, 0.22, 0.3])
        w.writerow(["data_x", "", " ".join(repr(float(v)) for v in omega)])
        w.writerow(["data_y", "", " ".join(repr(float(v)) for v in kappa)])
        w.writerow(["data_sigma", "", " ".join(repr(float(v)) for v in sigma)])
        for name, cov in (("absolute", "unscaled"), ("residual", True)):
            p, c = np.polyfit(omega, kappa, 1, w=1.0 / sigma, cov=cov)
            w.writerow([name, "slope", repr(float(p[0]))])
            w.writerow([name, "intercept", repr(float(p[1]))])
            w.writerow([name, "slope_err", repr(float(np.sqrt(c[0, 0])))])
            w.writerow([name, "intercept_err", repr(float(np.sqrt(c[1, 1])))])
            w.writerow([name, "covariance", repr(float(c[0, 1]))])


if __name__ == "__main__":
    write_bessel()
    write_models()
    write_ensemble()
