"""Orthogonal projection of a set onto coordinates (Fourier–Motzkin), irredundant rows,
and the nearest point of a set.

:meth:`Polytope.project <segsets.polytope.Polytope.project>` chooses between vertex
enumeration and :func:`_fourier_motzkin` by :func:`_auto_projection_method`;
:meth:`Polytope.project_point <segsets.polytope.Polytope.project_point>` uses the closed
form :func:`_project_polygon` in 2-D. :meth:`Polytope.minimal
<segsets.polytope.Polytope.minimal>` keeps the rows :func:`_facet_rows` finds.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import ArrayLike, NDArray

from segsets.errors import DimensionError, ParameterError
from segsets.polytope._solvers import _lp
from segsets.tolerance import GEOM_TOL, RANK_TOL, ROUNDING_TOL, ROUNDING_ULPS

if TYPE_CHECKING:
    from segsets.polytope._value import Polytope

FloatArray = NDArray[np.float64]


def _projection_dims(dims: ArrayLike, n: int) -> NDArray[np.int_]:
    """``dims`` as an index array of distinct coordinates of ``R^n``; else DimensionError."""
    idx = np.asarray(dims, dtype=int).ravel()
    if idx.size == 0 or np.any(idx < 0) or np.any(idx >= n) or len(set(idx)) != idx.size:
        raise DimensionError(
            f"dims: expected distinct coordinates in 0..{n - 1}, got {idx.tolist()}"
        )
    return idx


def _projection_method(P: Polytope, idx: NDArray[np.int_], method: str) -> str:
    """``"vertices"`` or ``"fourier-motzkin"``: ``method``, checked, with ``"auto"`` decided."""
    if method not in ("auto", "vertices", "fourier-motzkin"):
        raise ParameterError(
            f"method: expected 'auto', 'vertices' or 'fourier-motzkin', got {method!r}"
        )
    return _auto_projection_method(P, idx) if method == "auto" else method


def _auto_projection_method(P: Polytope, idx: NDArray[np.int_]) -> str:
    """The faster projection method for ``P`` by the rule in :meth:`Polytope.project`."""
    if P.dim >= 9 and P.n_halfspaces <= 4 * P.dim and "vertices" not in P._cache:
        return "fourier-motzkin"
    return "vertices"


def _dedup_rows(A: FloatArray, b: FloatArray) -> tuple[FloatArray, FloatArray]:
    """Normalise rows, drop zero rows (``0 <= b`` holds on a non-empty set) and duplicates.

    Rows with the same direction (to ROUNDING_TOL) keep only the smallest right-hand side.
    """
    norms = np.linalg.norm(A, axis=1)
    keep = norms > ROUNDING_TOL
    A, b = A[keep] / norms[keep, None], b[keep] / norms[keep]
    if len(A) == 0:
        return A, b
    keys = np.round(A, 12)  # 12 decimals: ROUNDING_TOL
    order = np.lexsort((b, *keys.T[::-1]))  # by direction, then by b ascending
    A, b, keys = A[order], b[order], keys[order]
    first = np.ones(len(A), dtype=bool)
    first[1:] = np.any(keys[1:] != keys[:-1], axis=1)
    return A[first], b[first]


def _remove_redundant(
    A: FloatArray, b: FloatArray, tol: float = GEOM_TOL
) -> tuple[FloatArray, FloatArray]:
    """Drop rows implied by the others: row i goes iff ``max a_i x`` over the rest ``<= b_i + tol``.

    The LP keeps row i relaxed to ``a_i x <= b_i + 1`` so that it stays bounded when the
    remaining rows alone are not; rows found redundant are removed as the scan proceeds.
    """
    m = len(A)
    active = np.ones(m, dtype=bool)
    scale = max(1.0, float(np.abs(b).max())) if m else 1.0
    for i in range(m):
        active[i] = False
        Ai = np.vstack([A[active], A[i]])
        bi = np.concatenate([b[active], [b[i] + 1.0]])
        res = _lp(-A[i], Ai, bi)
        if res is None or -res.fun > b[i] + tol * scale:
            active[i] = True
    return A[active], b[active]


def _fourier_motzkin(
    A: FloatArray, b: FloatArray, idx: NDArray[np.int_]
) -> tuple[FloatArray, FloatArray]:
    """Rows of the projection of the non-empty ``{x : A x <= b}`` onto coordinates ``idx``.

    Eliminates the other coordinates one at a time (the one with the fewest new rows
    ``|pos| · |neg|`` first): each row with a positive coefficient is combined with each
    row with a negative one so that the coordinate cancels; rows with a zero coefficient
    are kept. After each elimination duplicates are removed, then redundant rows by LP.
    The columns of the result are in the order of ``idx``.
    """
    A, b = _remove_redundant(*_dedup_rows(np.asarray(A, float), np.asarray(b, float)))
    cols = list(range(A.shape[1]))
    elim = [c for c in cols if c not in set(idx.tolist())]
    while elim:
        j_best, best = 0, None
        for j, c in enumerate(elim):
            k = cols.index(c)
            cost = int(np.sum(A[:, k] > ROUNDING_TOL)) * int(np.sum(A[:, k] < -ROUNDING_TOL))
            if best is None or cost < best:
                j_best, best = j, cost
        c = elim.pop(j_best)
        k = cols.index(c)
        a = A[:, k]
        pos, neg, zero = a > ROUNDING_TOL, a < -ROUNDING_TOL, np.abs(a) <= ROUNDING_TOL
        Ap, bp = A[pos] / a[pos, None], b[pos] / a[pos]  # x_k <= bp - (rest)
        An, bn = A[neg] / -a[neg, None], b[neg] / -a[neg]  # -x_k <= bn - (rest)
        newA = (Ap[:, None, :] + An[None, :, :]).reshape(-1, A.shape[1])
        newb = (bp[:, None] + bn[None, :]).ravel()
        A = np.delete(np.vstack([A[zero], newA]), k, axis=1)
        b = np.concatenate([b[zero], newb])
        cols.pop(k)
        A, b = _remove_redundant(*_dedup_rows(A, b))
    order = [cols.index(int(c)) for c in idx]
    return A[:, order], b


def _facet_rows(A: FloatArray, b: FloatArray, V: FloatArray, tol: float) -> list[int]:
    """Rows of the full-dimensional ``{x : A x <= b}`` (vertices ``V``) that carry a facet.

    A row is kept when the vertices on it (within ``tol``, relative to the set's size,
    times 10) span an affine hyperplane (rank ``n - 1``), once per facet: rows on the same
    vertices are one facet. :meth:`Polytope.minimal` uses it.
    """
    n = A.shape[1]
    scale = max(1.0, float(np.abs(V).max()))
    slack = b[:, None] - A @ V.T  # (m, k)
    tight = slack <= tol * scale * 10
    keep: list[int] = []
    seen: set[bytes] = set()
    for i in range(A.shape[0]):
        on = V[tight[i]]
        if len(on) < n:
            continue
        if n > 1 and np.linalg.matrix_rank(on[1:] - on[0], tol=RANK_TOL * scale) < n - 1:
            continue
        key = np.packbits(tight[i]).tobytes()
        if key in seen:
            continue
        seen.add(key)
        keep.append(i)
    return keep


# ------------------------------------------------------------- a point onto a set


def _project_polygon(V: FloatArray, p: FloatArray) -> FloatArray:
    """Nearest point to ``p`` on the convex polygon with ccw vertices ``V`` (p outside)."""
    if len(V) == 1:
        return V[0].copy()
    P0 = V
    P1 = np.roll(V, -1, axis=0)
    if len(V) == 2:
        P0, P1 = V[:1], V[1:]
    D = P1 - P0
    L2 = np.einsum("ij,ij->i", D, D)
    t = np.clip(np.einsum("ij,ij->i", p - P0, D) / np.where(L2 > 0, L2, 1.0), 0.0, 1.0)
    Q = P0 + t[:, None] * D
    R = Q - p
    d2 = np.einsum("ij,ij->i", R, R)
    # Near a vertex the squared distance is flat: the foot on an edge and the vertex next
    # to it can tie in floating point while lying 1e-9 apart (found at 400 examples). A
    # foot inside an edge is never farther than that edge's ends, so among (rounding)
    # ties it is the projection.
    m = float(d2.min())
    tie = d2 <= m * (1.0 + ROUNDING_ULPS)
    inner = tie & (t > 0.0) & (t < 1.0)
    k = int(np.argmax(inner)) if inner.any() else int(np.argmin(d2))
    return Q[k]
