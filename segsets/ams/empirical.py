"""Distribution-free thresholds from the calibration runs, and the check of any threshold.

Two conformal rules live here:

* :func:`empirical_threshold` — split conformal, ``k = ⌈(n + 1)(1 − γ)⌉``. Its guarantee
  ``P[χ_new > s_(k)] <= γ`` is **marginal**: an average over calibration sets, for scores
  exchangeable with the new one. A single calibration set's rate scatters around γ, and
  overlapping windows of one run are not exchangeable; on the paper's scenario it gave
  1.1–3.7 γ on held-out runs (issue #14). Kept as a documented building block.
* :func:`pac_threshold` — **training-conditional** (PAC): the smallest order statistic
  ``s_(k)`` whose Binomial tail gives ``P[false-trigger rate of s_(k) <= γ] >= 1 − δ``
  over the draw of the calibration scores. This is what :class:`~segsets.ams.AMSBounds`
  calls ``"empirical"``; it is computed from :func:`block_windows` (one window every
  ``w + 1`` steps, so no two calibration windows share a deviation or an adjacent one).

Guarantee of :func:`pac_threshold` (Vovk 2012, "Conditional validity of inductive
conformal predictors", Prop. 2a). Let the n calibration scores be independent draws from
the distribution F of the score the trigger will see (the score function — here μ̂ — fixed
without them), and fire on ``χ > s_(k)``. The false-trigger rate is ``1 − F(s_(k))``, and
``F(s_(k))`` is stochastically at least the k-th smallest of n uniforms, so
``P[1 − F(s_(k)) > γ] <= P[Bin(n, 1 − γ) >= k] <= δ`` by the choice of k (:func:`pac_rank`).
No distributional assumption, ties included. Independent but not identically distributed
scores (blocks at different times of a run) keep it for the time-averaged rate when the
test windows are spread over the same times (Hoeffding 1956: a Poisson-binomial count is
more concentrated than the binomial of the same mean, for tails beyond the mean + 1).
With ``(1 − γ)^n > δ`` no k works: the threshold is refused, and
:func:`pac_smallest_gamma` says which γ these n scores support.

:func:`check_threshold` applies the same argument to *any* threshold, e.g. the exact
Gaussian quantile: if at most ``n − k`` calibration scores reach α then ``α > s_(k)``, so
on the same 1 − δ event its false-trigger rate is <= γ too (the rate only falls as α rises)."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from segsets.ams._checks import FloatArray, _as_float_array, _check_gamma, _check_window_length
from segsets.ams.windows import windows
from segsets.errors import DimensionError, ParameterError

__all__ = [
    "DEFAULT_DELTA",
    "ThresholdCheck",
    "block_windows",
    "check_threshold",
    "conformal_min_windows",
    "conformal_rank",
    "empirical_threshold",
    "pac_min_scores",
    "pac_rank",
    "pac_smallest_gamma",
    "pac_threshold",
]

#: Default δ of the training-conditional threshold: the guarantee "false-trigger rate <= γ"
#: holds with probability at least 1 − δ over the calibration runs.
DEFAULT_DELTA: float = 0.05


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


# --------------------------------------------------------------------------- training-conditional


def _check_delta(delta: object) -> float:
    """δ: a real number in (0, 1)."""
    if isinstance(delta, bool) or not isinstance(delta, int | float | np.integer | np.floating):
        raise ParameterError(f"delta must be a number in (0, 1); got {delta!r}")
    d = float(delta)
    if not 0.0 < d < 1.0:
        raise ParameterError(f"delta must lie in the open interval (0, 1); got {delta!r}")
    return d


def _binom_tail(n: int, q: float, k: int) -> float:
    """``P[Bin(n, q) >= k]``."""
    from scipy.stats import binom

    return float(binom.sf(k - 1, n, q))


def pac_rank(n: int, gamma: float, *, delta: float = DEFAULT_DELTA) -> int | None:
    """Smallest ``k <= n`` with ``P[Bin(n, 1 − γ) >= k] <= δ``; None when there is none.

    Parameters
    ----------
    n : int
        Number of calibration scores (>= 1).
    gamma : float
        Target false-trigger rate γ in (0, 1).
    delta : float
        Allowed probability δ in (0, 1) that the rate exceeds γ.

    Examples
    --------
    >>> pac_rank(300, 0.01), pac_rank(1000, 0.01), pac_rank(100, 0.01) is None
    (300, 996, True)
    """
    g, d = _check_gamma(gamma), _check_delta(delta)
    n = _check_window_length(n, "n")
    q = 1.0 - g
    if _binom_tail(n, q, n) > d:  # even k = n: (1 − γ)^n > δ
        return None
    from scipy.stats import binom

    k = max(1, min(n, int(binom.ppf(1.0 - d, n, q)) + 1))
    while k < n and _binom_tail(n, q, k) > d:
        k += 1
    while k > 1 and _binom_tail(n, q, k - 1) <= d:
        k -= 1
    return k


def pac_min_scores(gamma: float, *, delta: float = DEFAULT_DELTA) -> int:
    """Fewest calibration scores for which :func:`pac_threshold` exists: ``(1 − γ)^n <= δ``.

    Examples
    --------
    >>> pac_min_scores(0.01), pac_min_scores(0.001), pac_min_scores(0.01, delta=0.1)
    (299, 2995, 230)
    """
    g, d = _check_gamma(gamma), _check_delta(delta)
    n = max(1, int(math.floor(math.log(d) / math.log1p(-g))) - 1)
    while (1.0 - g) ** n > d:
        n += 1
    return n


def pac_smallest_gamma(n: int, *, delta: float = DEFAULT_DELTA) -> float:
    """Smallest γ that n calibration scores support at δ: ``1 − δ^{1/n}`` (rounded up).

    Examples
    --------
    >>> round(pac_smallest_gamma(450), 5), round(pac_smallest_gamma(299), 5)
    (0.00664, 0.00997)
    """
    d = _check_delta(delta)
    n = _check_window_length(n, "n")
    g = -math.expm1(math.log(d) / n)
    while (1.0 - g) ** n > d:
        g = float(np.nextafter(g, 1.0))
    return g


def block_windows(series: ArrayLike, w: int) -> FloatArray:
    """Windows of one run spaced ``w + 1`` steps apart: steps ``j(w+1), …, j(w+1) + w − 1``.

    No two of them share a deviation, and one step separates consecutive ones (a deviation
    δ̄[k] holds the noise of steps k and k − 1, so adjacent windows would share one). These
    are the calibration units of :func:`pac_threshold`.

    Parameters
    ----------
    series : array_like, shape (T,) or (T, n)
        Deviations of one run.
    w : int
        Window length.

    Examples
    --------
    >>> block_windows(np.arange(10.0), 3)
    array([[0., 1., 2.],
           [4., 5., 6.]])
    """
    return np.ascontiguousarray(windows(series, w)[:: _check_window_length(w) + 1])


def pac_threshold(scores: ArrayLike, gamma: float, *, delta: float = DEFAULT_DELTA) -> float:
    """Training-conditional threshold: fire on ``χ ≥ α`` with rate <= γ w.p. >= 1 − δ.

    Returns the next float above ``s_(k)``, ``k =`` :func:`pac_rank` ``(n, γ, δ)``, so the
    trigger fires exactly when ``χ > s_(k)``. Guarantee and assumptions: the module
    docstring (independent scores distributed as the score the trigger will see).

    Parameters
    ----------
    scores : array_like, shape (n,)
        Calibration scores, independent of the score function.
    gamma : float
        Target false-trigger rate γ in (0, 1).
    delta : float, keyword-only
        δ in (0, 1) (:data:`DEFAULT_DELTA`).

    Raises
    ------
    ParameterError
        Fewer than :func:`pac_min_scores` scores (the message says the smallest γ they
        support); γ or δ outside (0, 1).
    DimensionError
        Scores not a non-empty 1-D finite array.

    Examples
    --------
    >>> a = pac_threshold(np.arange(1.0, 301.0), 0.01)   # n = 300: k = n, the maximum
    >>> bool(300.0 < a < 300.0 + 1e-12)
    True
    """
    g, d = _check_gamma(gamma), _check_delta(delta)
    s = _as_float_array(scores, "scores")
    if s.ndim != 1 or s.size == 0:
        raise DimensionError(f"scores must be a non-empty 1-D array; got shape {s.shape}")
    k = pac_rank(s.size, g, delta=d)
    if k is None:
        raise ParameterError(
            f"empirical threshold at γ = {g:g}, δ = {d:g} needs at least "
            f"{pac_min_scores(g, delta=d)} independent calibration windows; got {s.size} (they "
            f"support γ >= {pac_smallest_gamma(s.size, delta=d):.3g}; calibrate with more runs)"
        )
    return float(np.nextafter(np.sort(s)[k - 1], np.inf))


@dataclass(frozen=True)
class ThresholdCheck:
    """Result of :func:`check_threshold`.

    Attributes
    ----------
    n : int
        Calibration scores.
    exceedances : int
        Scores ``>= alpha``.
    allowed : int or None
        ``n − k`` (:func:`pac_rank`): the most exceedances that still verify α; None when
        n is too small for γ at δ.
    verified : bool
        ``exceedances <= allowed``: then ``alpha > s_(k)`` and the rate is <= γ on the
        1 − δ event of :func:`pac_threshold`.
    """

    n: int
    exceedances: int
    allowed: int | None
    verified: bool


def check_threshold(
    scores: ArrayLike, alpha: float, gamma: float, *, delta: float = DEFAULT_DELTA
) -> ThresholdCheck:
    """Check a threshold α (of any origin, e.g. the Gaussian quantile) on calibration scores.

    Parameters
    ----------
    scores : array_like, shape (n,)
        Independent calibration scores of the statistic the threshold is used with.
    alpha : float
        The threshold (fire on ``χ >= alpha``).
    gamma : float
        The false-trigger rate α claims.
    delta : float, keyword-only
        δ of the check.

    Examples
    --------
    >>> check_threshold(np.arange(300.0), 299.5, 0.01).verified      # above every score
    True
    >>> check_threshold(np.arange(300.0), 299.0, 0.01)               # one reaches it
    ThresholdCheck(n=300, exceedances=1, allowed=0, verified=False)
    """
    g, d = _check_gamma(gamma), _check_delta(delta)
    s = _as_float_array(scores, "scores")
    if s.ndim != 1 or s.size == 0:
        raise DimensionError(f"scores must be a non-empty 1-D array; got shape {s.shape}")
    a = float(_as_float_array(alpha, "alpha"))
    k = pac_rank(s.size, g, delta=d)
    exc = int(np.sum(s >= a))
    allowed = None if k is None else s.size - k
    return ThresholdCheck(
        n=int(s.size),
        exceedances=exc,
        allowed=allowed,
        verified=allowed is not None and exc <= allowed,
    )
