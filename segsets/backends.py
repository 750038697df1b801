"""The QP backends of the finite-time MPC, by name (no solver is imported here).

Kept apart from :mod:`segsets.mpc` so that reading a formation file (``[mpc] solver``)
does not import cvxpy.

``"clarabel"``
    Clarabel's interior-point method on the compiled cvxpy data (the fast path, or
    ``problem.solve``); the reference, and the fallback of the others.
``"daqp"``
    DAQP's dual active-set method on the same condensed QP with the same exact
    reductions, warm-started from the shifted previous plan; whatever DAQP does not solve
    (an infeasible problem included) is solved again by Clarabel, so the status of a
    solve is always Clarabel's verdict when it is not ``optimal``.
``"auto"``
    DAQP for QPs of at most ``segsets.mpc.DAQP_AUTO_MAX_VARS`` variables where it builds
    and passes its check against Clarabel (there it measured about 3× faster), else
    Clarabel (at N = 50 it was no faster).
"""

from __future__ import annotations

from typing import Any

from segsets.errors import ParameterError

__all__ = ["DEFAULT_SOLVER", "SOLVERS", "check_solver"]

#: The names accepted by ``FiniteTimeMPC(solver=...)`` and ``[mpc] solver``.
SOLVERS: tuple[str, ...] = ("auto", "clarabel", "daqp")

#: The default backend.
DEFAULT_SOLVER: str = "clarabel"


def check_solver(solver: Any, *, name: str = "solver") -> str:
    """``solver`` if it is one of :data:`SOLVERS`, else a ParameterError naming ``name``.

    Examples
    --------
    >>> check_solver("daqp")
    'daqp'
    >>> check_solver("osqp")
    Traceback (most recent call last):
        ...
    segsets.errors.ParameterError: solver: expected one of 'auto', 'clarabel', 'daqp', got 'osqp'
    """
    if not isinstance(solver, str) or solver not in SOLVERS:
        raise ParameterError(
            f"{name}: expected one of {', '.join(map(repr, SOLVERS))}, got {solver!r}"
        )
    return solver
