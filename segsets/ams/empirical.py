"""The empirical (conformal) threshold: distribution-free, from the calibration runs."""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike

from segsets.ams._checks import _as_float_array, _check_gamma
from segsets.errors import DimensionError, ParameterError

__all__ = ["conformal_min_windows", "conformal_rank", "empirical_threshold"]


# --------------------------------------------------------------------------- empirical quantile


def conformal_rank(n: int, gamma: float) -> int:
    """``k = ⌈(n + 1)(1 − γ)⌉``, computed exactly (γ read as its exact binary value).

    Examples
    --------
    >>> conformal_rank(99, 0.01), conformal_rank(1000, 0.01)
    (99, 991)
    """
    from fractions import Fraction

    k = Fraction(n + 1) * (1 - Fraction(float(gamma)))
    return int(math.ceil(k))


def conformal_min_windows(gamma: float) -> int:
    """Fewest calibration scores for which :func:`empirical_threshold` exists at γ.

    Examples
    --------
    >>> conformal_min_windows(0.01), conformal_min_windows(0.001)
    (99, 999)
    """
    g = _check_gamma(gamma)
    n = max(1, int(math.floor(1.0 / g)) - 2)
    while conformal_rank(n, g) > n:
        n += 1
    return n


def empirical_threshold(scores: ArrayLike, gamma: float) -> float:
    """Split-conformal threshold: fire on ``χ ≥ α`` with ``P[χ ≥ α] <= γ``, distribution-free.

    With the n calibration scores sorted, ``s_(1) <= … <= s_(n)``, and
    ``k = ⌈(n + 1)(1 − γ)⌉`` (:func:`conformal_rank`), returns the next float above
    ``s_(k)``, so the trigger fires exactly when ``χ > s_(k)``.

    Guarantee (split conformal): if a new score and the n calibration scores are
    **exchangeable** (e.g. i.i.d.) and the score function was fixed without looking at
    the calibration scores (here: μ̂ from *other* runs), then at most ``n − k`` of the
    ``n + 1`` scores can exceed the ``k``-th smallest of the others, so
    ``P[χ_new > s_(k)] <= (n + 1 − k)/(n + 1) <= γ``, with ties too. No Gaussian or
    other distributional assumption. Windows of one run overlap and are dependent, so
    pooled windows are exchangeable only approximately; the held-out table measures what
    that costs.

    Raises
    ------
    ParameterError
        Fewer than :func:`conformal_min_windows` scores (then ``k > n`` and no finite
        threshold has the guarantee); γ outside (0, 1).
    DimensionError
        Scores not a non-empty 1-D finite array.

    Examples
    --------
    >>> a = empirical_threshold(np.arange(1.0, 100.0), 0.01)   # n = 99, k = 99
    >>> bool(a > 99.0 and a - 99.0 < 1e-12)
    True
    """
    g = _check_gamma(gamma)
    s = _as_float_array(scores, "scores")
    if s.ndim != 1 or s.size == 0:
        raise DimensionError(f"scores must be a non-empty 1-D array; got shape {s.shape}")
    n = s.size
    k = conformal_rank(n, g)
    if k > n:
        raise ParameterError(
            f"empirical threshold at γ = {g:g} needs at least {conformal_min_windows(g)} "
            f"calibration windows; got {n} (calibrate with more runs or steps)"
        )
    return float(np.nextafter(np.sort(s)[k - 1], np.inf))
