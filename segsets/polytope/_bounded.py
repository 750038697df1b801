"""Boundedness proofs for ``{x : A x <= b}``, from the rows alone (any ``b``).

:func:`_bounded_certificate` is a cheap sufficient test (no LP, one n×n inverse);
:func:`_is_bounded_rows` decides by Stiemke's alternative (one LP).
:meth:`Polytope.from_halfspaces <segsets.polytope.Polytope.from_halfspaces>` tries the
certificate, then the dual hull of vertex enumeration, then the LP.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from segsets.polytope._solvers import _lp
from segsets.tolerance import GRAM_COND_MAX, PROOF_MARGIN

FloatArray = NDArray[np.float64]


def _bounded_certificate(A: FloatArray) -> bool:
    """``True`` when a cheap certificate proves ``{x : A x <= b}`` bounded (any ``b``).

    In the plane: the rows' directions leave no angular gap of π or more. Otherwise:

    ``y = 1 − A A⁺ 1`` is the projection of the ones vector onto the null space of ``Aᵀ``.
    If ``d`` were a direction of recession (``A d <= 0``, ``‖d‖ = 1``), then
    ``(Aᵀy)·d = Σ y_i a_i·d <= −y_min ‖A d‖₁ <= −y_min σ_min(A)``, so
    ``y_min σ_min > ‖Aᵀ y‖`` rules every such ``d`` out (σ_min bounded below by
    ``‖(AᵀA)⁻¹‖_F^{-1/2}``). The test asks for that with a
    margin (twice the residual, plus ``PROOF_MARGIN ‖y‖∞``, so a set bounded only through rows
    tilted by ~1e-14 goes to the LP); ``False`` means "not proved": ask the Stiemke LP.
    No LP, no hull: one n×n inverse.
    """
    m, n = A.shape
    if m <= n:
        return False
    if n == 2:
        # in the plane: bounded iff the rows' directions leave no gap of π or more (then
        # every direction d is within π/2 of some row a_i, and a_i·d > 0)
        ang = np.arctan2(A[:, 1], A[:, 0])
        ang.sort()
        gap = max(float((ang[1:] - ang[:-1]).max()), 2.0 * np.pi - float(ang[-1] - ang[0]))
        return gap < np.pi - PROOF_MARGIN
    G = A.T @ A
    try:
        Gi = np.linalg.inv(G)
    except np.linalg.LinAlgError:
        return False
    # σ_min(A)² = 1/‖G⁻¹‖₂ >= 1/‖G⁻¹‖_F; rank-deficient (or nearly): the LP decides
    with np.errstate(over="ignore", invalid="ignore"):
        gi = float(np.sqrt((Gi * Gi).sum()))
    if not np.isfinite(gi) or gi * float(np.trace(G)) > GRAM_COND_MAX:
        return False
    y = 1.0 - A @ (Gi @ A.sum(axis=0))  # 1 minus the least-squares fit of A z = 1
    resid = float(np.linalg.norm(A.T @ y))
    return float(y.min()) / np.sqrt(gi) > 2.0 * resid + PROOF_MARGIN * float(abs(y).max())


def _is_bounded_rows(A: FloatArray) -> bool:
    """Bounded iff rank A = n and some y >= 1 has Aᵀ y = 0 (Stiemke's alternative)."""
    m, n = A.shape
    if m <= n or np.linalg.matrix_rank(A) < n:
        return False
    res = _lp(
        np.zeros(m),
        np.zeros((1, m)),
        np.zeros(1),
        bounds=[(1.0, None)] * m,
        A_eq=A.T,
        b_eq=np.zeros(n),
    )
    return res is not None
