"""The result of :func:`kappa.fit`: kappa-analysis's ``FitResult`` as a frozen dataclass."""

from __future__ import annotations

from dataclasses import dataclass

import re

import numpy as np


def _snake(name):
    """A Rust variant name as the command line's JSON spells it (`MaxIterations` -> `max_iterations`)."""
    return re.sub(r"(?<!^)(?=[A-Z])", "_", name).lower()


def _flag(raw):
    """A fit flag as a dict ``{"kind": ..., **fields}``, as the store's ``/flags/<i>`` groups."""
    if isinstance(raw, str):
        return {"kind": raw}
    ((kind, fields),) = raw.items()
    return {"kind": kind, **fields}


@dataclass(frozen=True)
class FitResult:
    """A fit of the screening theory to a profile (all dimensionless; deltas in units of r_out).

    ``covariance`` is over ``names`` (the free parameters, in that order), the propagated
    noise of fixed ``delta1``, ``delta2`` included; ``covariance_fit_only`` leaves it out.
    ``deltas`` is ``first_band`` or ``free``; ``chi2`` is weighted by ``1 / err^2`` when error
    bars were given, and the covariance is then ``absolute`` (its ``scaling``), else
    ``residual`` (scaled by ``chi2 / dof``); ``convergence`` is ``converged``,
    ``max_iterations`` or ``stalled``, and ``converged`` is true when the best start converged
    and nothing is flagged. ``flags`` are dicts with a ``kind``
    (``KappaNearZero``, ``Gamma0NearZero``, ``KappaAtUpperBound``, ``EpsAtBound``,
    ``SingularCovariance``, ``AmbiguousMinimum``) and the flag's fields.
    """

    model: str
    omega: float
    chi_in: float
    kappa: float
    gamma0: float
    kappa_err: float
    gamma0_err: float
    eps: float
    eps_err: float | None
    delta1: float
    delta2: float
    delta1_err: float
    delta2_err: float
    deltas: str
    names: tuple
    covariance: np.ndarray
    covariance_fit_only: np.ndarray
    chi2: float
    dof: int
    chi2_dof: float
    scaling: str
    convergence: str
    converged: bool
    flags: tuple
    starts_tried: int
    starts_evaluated: int
    iterations: int

    @classmethod
    def from_native(cls, raw):
        """From the dict the native module returns."""
        names = tuple(raw["names"])
        n = len(names)
        params = raw["params"]
        tried, evaluated = raw["starts"]
        return cls(
            model=raw["model"],
            omega=raw["omega"],
            chi_in=params["chi_in"],
            kappa=raw["kappa"],
            gamma0=raw["gamma0"],
            kappa_err=raw["kappa_err"],
            gamma0_err=raw["gamma0_err"],
            eps=params["eps"],
            eps_err=raw["eps_err"],
            delta1=params["delta1"],
            delta2=params["delta2"],
            delta1_err=raw["delta1_err"],
            delta2_err=raw["delta2_err"],
            deltas=raw["deltas"],
            names=names,
            covariance=np.array(raw["covariance"], dtype=np.float64).reshape(n, n),
            covariance_fit_only=np.array(raw["covariance_fit_only"], dtype=np.float64).reshape(n, n),
            chi2=raw["chi2"],
            dof=raw["dof"],
            chi2_dof=raw["chi2_dof"],
            scaling=_snake(raw["scaling"]),
            convergence=_snake(raw["convergence"]),
            converged=raw["converged"],
            flags=tuple(_flag(f) for f in raw["flags"]),
            starts_tried=tried,
            starts_evaluated=evaluated,
            iterations=raw["iterations"],
        )

    def params(self):
        """The model parameters at the optimum, as keyword arguments of :func:`kappa.theory`."""
        return {
            "omega": self.omega,
            "kappa": self.kappa,
            "gamma0": self.gamma0,
            "eps": self.eps,
            "chi_in": self.chi_in,
            "delta1": self.delta1,
            "delta2": self.delta2,
        }
