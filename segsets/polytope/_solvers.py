"""The solver calls of :mod:`segsets.polytope`: HiGHS LPs and Clarabel's LP and QP.

Every LP of the polytope code goes through :func:`_lp` (HiGHS, via
:func:`scipy.optimize.linprog`); Clarabel gives an interior point for qhull
(:func:`_interior_by_clarabel`) and the nearest point of a set in 3-D and up
(:func:`_project_qp`). :func:`_chebyshev_lp` is the Chebyshev ball's LP.
:mod:`segsets.sets` uses :func:`_lp` for its witness LPs.
No function here knows about :class:`~segsets.polytope.Polytope`: arrays in, arrays out.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import NDArray
from scipy.optimize import linprog

from segsets.errors import SolverError
from segsets.tolerance import FLAT_TOL, LP_TIGHT_TOL, QP_TOL

FloatArray = NDArray[np.float64]


_TIGHT = {"primal_feasibility_tolerance": LP_TIGHT_TOL, "dual_feasibility_tolerance": LP_TIGHT_TOL}


def _lp(
    c: FloatArray,
    A_ub: FloatArray,
    b_ub: FloatArray,
    bounds: Any = None,
    A_eq: FloatArray | None = None,
    b_eq: FloatArray | None = None,
    tight: bool = False,
) -> Any:
    """Solve an LP with HiGHS; return the result, or ``None`` when infeasible.

    ``tight=True`` lowers HiGHS's feasibility tolerances to
    :data:`~segsets.tolerance.LP_TIGHT_TOL` (for witnesses that an exact checker will
    re-verify). Any status other than optimal or infeasible
    (unbounded, iteration limit, numerical trouble) raises :class:`SolverError` with
    HiGHS's own message.
    """
    n = c.shape[0]
    if bounds is None:
        bounds = [(None, None)] * n
    res = linprog(
        c,
        A_ub=A_ub,
        b_ub=b_ub,
        A_eq=A_eq,
        b_eq=b_eq,
        bounds=bounds,
        method="highs",
        options=_TIGHT if tight else None,
    )
    if res.status == 0:
        return res
    if res.status == 2:
        return None
    raise SolverError(f"LP failed (HiGHS status {res.status}): {res.message}")


def _chebyshev_lp(A: FloatArray, b: FloatArray) -> tuple[FloatArray, float] | None:
    """Centre and radius of the largest ball in ``{x : A x <= b}`` (unit rows), or ``None``.

    HiGHS at tight tolerances first, at its defaults when that stalls. The radius returned
    is the one the centre really has (the least slack, rows being unit vectors), capped by
    the LP's, since HiGHS's solution is feasible to a tolerance only. ``None``: empty.
    """
    m, n = A.shape
    c = np.zeros(n + 1)
    c[-1] = -1.0
    A_ub = np.hstack([A, np.ones((m, 1))])
    bounds = [(None, None)] * n + [(0.0, None)]
    try:
        res = _lp(c, A_ub, b, bounds=bounds, tight=True)
    except SolverError:
        # HiGHS can stall at its tightest tolerances (status 4); its default ones
        # do, and the radius below is re-derived from the centre either way.
        res = _lp(c, A_ub, b, bounds=bounds)
    if res is None:
        return None
    x = np.asarray(res.x[:n])
    r = float(np.min(b - A @ x)) if m else 0.0
    return x, max(0.0, min(r, float(res.x[-1])))


def _interior_by_clarabel(A: FloatArray, b: FloatArray) -> FloatArray | None:
    """A point with every slack above FLAT_TOL from Clarabel's solve of the Chebyshev LP.

    Interior-point iterates end near the centre of the optimal face, a good point for
    qhull. Only the returned point is used, after its slacks are recomputed here; any
    status but solved, or a point without clear slack, gives ``None`` (HiGHS decides).
    """
    import clarabel
    from scipy import sparse

    m, n = A.shape
    G = np.zeros((m + 1, n + 1))
    G[:m, :n] = A
    G[:m, n] = 1.0
    G[m, n] = -1.0
    q = np.zeros(n + 1)
    q[n] = -1.0
    settings = clarabel.DefaultSettings()
    settings.verbose = False
    try:
        solver = clarabel.DefaultSolver(
            sparse.csc_matrix((n + 1, n + 1)),
            q,
            sparse.csc_matrix(G),
            np.append(b, 0.0),
            [clarabel.NonnegativeConeT(m + 1)],
            settings,
        )
        sol = solver.solve()
    except Exception:  # pragma: no cover - any Clarabel failure: HiGHS decides
        return None
    if str(sol.status) not in ("Solved", "AlmostSolved"):
        return None
    x = np.asarray(sol.x[:n], dtype=float)
    if not np.isfinite(x).all() or float((b - A @ x).min()) <= FLAT_TOL:
        return None
    return x


def _project_qp(A: FloatArray, b: FloatArray, p: FloatArray) -> FloatArray:
    import clarabel
    from scipy import sparse

    n = p.shape[0]
    settings = clarabel.DefaultSettings()
    settings.verbose = False
    settings.tol_gap_abs = settings.tol_gap_rel = QP_TOL
    settings.tol_feas = QP_TOL
    solver = clarabel.DefaultSolver(
        sparse.identity(n, format="csc"),
        -p,
        sparse.csc_matrix(A),
        b,
        [clarabel.NonnegativeConeT(A.shape[0])],
        settings,
    )
    sol = solver.solve()
    if str(sol.status) not in ("Solved", "AlmostSolved"):
        raise SolverError(f"projection QP failed (Clarabel status {sol.status})")
    return np.asarray(sol.x)
