"""The exceptions of the kappa package.

Every one is a ``KappaError``; the message is the one the ``kappa`` command line prints for
the same failure (its ``error:`` and ``caused by:`` lines joined by ``": "``).
"""


class KappaError(Exception):
    """Any failure of kappa."""


class InvalidInputError(KappaError, ValueError):
    """A value out of range or an unusable array (the command line's exit code 2 or 3)."""


class ComputationError(KappaError, RuntimeError):
    """The computation itself failed: a resonant boundary-value problem, no fit start (exit code 4)."""


class StoreError(KappaError, OSError):
    """A result store that cannot be read: missing, not a kappa store, of a newer format, or damaged."""
