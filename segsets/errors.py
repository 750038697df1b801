"""The exception tree of segsets.

Every public function raises one of these at its boundary, with a message that
names the argument, what was expected and what was given. The CLI turns them into
one line on stderr and exit status 2 — except :class:`RunFailedError` (a run that started
from good input and then failed, e.g. a lost cluster), which exits 1 with a line saying how
to resume.
"""

from __future__ import annotations

__all__ = [
    "DimensionError",
    "EmptySetError",
    "InfeasibleError",
    "ParameterError",
    "RunFailedError",
    "SegsetsError",
    "SolverError",
    "UnboundedSetError",
]


class SegsetsError(Exception):
    """Base class of every error raised on purpose by segsets."""


class DimensionError(SegsetsError, ValueError):
    """An argument has the wrong shape, dimension, or a non-finite entry."""


class ParameterError(SegsetsError, ValueError):
    """A scalar parameter is outside its admissible range (γ ∉ (0, 1), r_min <= 0, ...)."""


class EmptySetError(SegsetsError, ValueError):
    """A set that must be non-empty is empty."""


class UnboundedSetError(SegsetsError, ValueError):
    """A set that must be bounded is not."""


class InfeasibleError(SegsetsError, ValueError):
    """A problem (a start, a horizon, a target) admits no feasible solution."""


class SolverError(SegsetsError, RuntimeError):
    """A numerical solver failed or returned a status other than optimal."""


class RunFailedError(SegsetsError, RuntimeError):
    """A run that began from valid input failed on the way (a lost scheduler, a dead worker).

    Bad input exits 2 at the CLI; this exits 1, so a script can tell "fix the input" from
    "run it again". The message should say how to resume.
    """

    exit_status = 1
