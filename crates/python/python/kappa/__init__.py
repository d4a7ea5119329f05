"""kappa from Python: the screening theory, its fits and the result store.

- :func:`theory`: a model's profile ``f(chi)``, ``g(chi)`` (the numbers of ``kappa theory``).
- :func:`fit`: ``(kappa, gamma0)`` fitted to a profile (the numbers of ``kappa fit``).
- :func:`open_store`: a results directory as pandas and xarray objects (read-only, h5py).

Units are those of the command line: profiles and ``chi = r / r_out`` in units of the outer
radius ``r_out``; ``omega = Omega t_c`` is dimensionless. Sign convention: a band moves as
``u = c + f sin(omega tau) + g cos(omega tau)``; the drive gives ``f(chi_in) = -delta1``,
``g(chi_in) = delta2``.
"""

import numpy as np

from . import _kappa
from .errors import ComputationError, InvalidInputError, KappaError, StoreError
from .fitresult import FitResult
from .store import Store, open_store

__version__ = _kappa.__version__
__all__ = [
    "ComputationError",
    "FitResult",
    "InvalidInputError",
    "KappaError",
    "Store",
    "StoreError",
    "fit",
    "open_store",
    "theory",
]


def _floats(name, values, ndim=None):
    """``values`` as a float64 array (a copy only when needed)."""
    try:
        a = np.asarray(values, dtype=np.float64)
    except (TypeError, ValueError) as e:
        raise InvalidInputError(f"{name}: expected numbers, got {values!r} ({e})") from None
    if ndim is not None and a.ndim != ndim:
        raise InvalidInputError(f"{name}: expected a 1-d array of numbers, got shape {a.shape}")
    return a


def theory(model, chi, *, omega, kappa=None, gamma0=None, eps=0.5, chi_in, delta1, delta2):
    """The profile ``(f, g)`` of ``model`` at ``chi``, as ``kappa theory`` computes it.

    ``model`` is ``"elastic"``, ``"closed"`` (the paper's closed form) or ``"exact"`` (the
    boundary-value problem with ``gamma(chi) = gamma0 (chi / chi_in)^eps``). ``chi`` is a
    number or an array of any shape (each value > 0); ``f`` and ``g`` have its shape.
    ``kappa`` and ``gamma0`` (>= 0) are required except by elastic. ``chi_in`` in (0, 1);
    ``delta1 = -f(chi_in)``, ``delta2 = g(chi_in)`` in units of r_out. The GIL is released
    while the model is evaluated.
    """
    c = _floats("chi", chi)
    f, g = _kappa.theory(
        model,
        np.ascontiguousarray(c.ravel()),
        omega=omega,
        kappa=kappa,
        gamma0=gamma0,
        eps=eps,
        chi_in=chi_in,
        delta1=delta1,
        delta2=delta2,
    )
    return f.reshape(c.shape), g.reshape(c.shape)


def fit(chi, f, g, omega, f_err=None, g_err=None, *, model="exact", chi_in=None, free_deltas=False, eps=0.5, free_eps=False):
    """Fit ``kappa`` and ``gamma0`` of ``model`` (``"exact"`` or ``"closed"``) to a profile.

    ``chi``, ``f``, ``g`` (and optionally both ``f_err`` and ``g_err``) are 1-d arrays, one value
    per band, ``chi`` increasing from the innermost band; ``omega`` is the profile's drive
    frequency. As ``kappa fit``: ``delta1 = -f[0]``, ``delta2 = g[0]`` with their noise
    propagated unless ``free_deltas``; ``eps`` held (the start value with ``free_eps``);
    ``chi_in = chi[0]`` unless given (another value needs ``free_deltas``); errors scaled by the
    residuals without error bars. Returns a :class:`FitResult`. The GIL is released while
    fitting.
    """
    arrays = [np.ascontiguousarray(_floats(n, v, 1)) for n, v in (("chi", chi), ("f", f), ("g", g))]
    errs = [None if v is None else np.ascontiguousarray(_floats(n, v, 1)) for n, v in (("f_err", f_err), ("g_err", g_err))]
    raw = _kappa.fit(
        *arrays,
        omega,
        f_err=errs[0],
        g_err=errs[1],
        model=model,
        chi_in=chi_in,
        free_deltas=free_deltas,
        eps=eps,
        free_eps=free_eps,
    )
    return FitResult.from_native(raw)
