"""Deviations δ̄, their windows d, window mean μ̂ and covariance Σ, and the statistic χ."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import cast

import numpy as np
from numpy.typing import ArrayLike

from segsets.ams._checks import (
    FloatArray,
    _ArrayRecord,
    _as_float_array,
    _check_window_length,
    _readonly,
)
from segsets.errors import DimensionError

__all__ = [
    "WindowStats",
    "chi_statistic",
    "deviation",
    "estimate_window_stats",
    "stack_windows",
    "windows",
]


# --------------------------------------------------------------------------- deviations, windows


def deviation(measured_error: ArrayLike, predicted_error: ArrayLike) -> FloatArray:
    """Deviation ``δ̄ = ‖ē[k] − e[1|k−1]‖`` (Euclidean norm over the last axis).

    Parameters
    ----------
    measured_error, predicted_error : array_like, shape (..., m)
        Measured error ``ē[k]`` and the one-step prediction ``e[1|k−1]`` made at
        the previous step; identical shapes, the error vector on the last axis.
        Leading axes (robots, steps, runs) are kept.

    Returns
    -------
    numpy.ndarray, shape (...)
        Non-negative deviations.

    Raises
    ------
    DimensionError
        Shapes differ, an input is a scalar, or an entry is not finite.

    Examples
    --------
    >>> float(deviation([3.0, 4.0], [0.0, 0.0]))
    5.0
    >>> deviation([[1.0, 1.0], [0.0, 2.0]], [[1.0, 0.0], [0.0, 0.0]])
    array([1., 2.])
    """
    a = _as_float_array(measured_error, "measured_error")
    b = _as_float_array(predicted_error, "predicted_error")
    if a.shape != b.shape:
        raise DimensionError(
            f"measured_error and predicted_error must have the same shape; "
            f"got {a.shape} and {b.shape}"
        )
    if a.ndim == 0:
        raise DimensionError("measured_error must have at least one axis (the error vector)")
    return np.asarray(np.linalg.norm(a - b, axis=-1))


def windows(series: ArrayLike, w: int) -> FloatArray:
    """All length-``w`` sliding windows of a deviation series, oldest sample first.

    Parameters
    ----------
    series : array_like, shape (T,) or (T, n)
        Deviations of one robot, or of *n* robots over the same *T* steps.
    w : int
        Window length, ``1 <= w <= T``.

    Returns
    -------
    numpy.ndarray
        Shape ``(T − w + 1, w)`` for a 1-D series, ``(T − w + 1, n, w)`` for a
        2-D one; window ``j`` holds steps ``j, …, j + w − 1``.

    Raises
    ------
    DimensionError
        ``w`` exceeds the series length T, the series is not 1-D or 2-D, or it
        has a non-finite entry.
    ParameterError
        ``w`` is not an integer >= 1.

    Examples
    --------
    >>> windows([1.0, 2.0, 3.0, 4.0], 3)
    array([[1., 2., 3.],
           [2., 3., 4.]])
    >>> windows([[1.0, 10.0], [2.0, 20.0], [3.0, 30.0]], 2).shape
    (2, 2, 2)
    """
    x = _as_float_array(series, "series")
    w = _check_window_length(w)
    if x.ndim not in (1, 2):
        raise DimensionError(
            f"series must be 1-D (steps,) or 2-D (steps, robots); got shape {x.shape}"
        )
    T = x.shape[0]
    if w > T:
        raise DimensionError(f"w = {w} exceeds the series length {T}")
    v = np.lib.stride_tricks.sliding_window_view(x, w, axis=0)
    return np.ascontiguousarray(v)


def _per_robot_matrix(per_robot_series: ArrayLike | Sequence[ArrayLike], name: str) -> FloatArray:
    if isinstance(per_robot_series, np.ndarray):
        x = _as_float_array(per_robot_series, name)
        if x.ndim == 1:
            x = x[:, None]
        if x.ndim != 2:
            raise DimensionError(f"{name} must be 2-D (steps, robots); got shape {x.shape}")
        return x
    seq = cast("Sequence[ArrayLike]", per_robot_series)
    cols = [_as_float_array(s, f"{name}[{i}]") for i, s in enumerate(seq)]
    if not cols:
        raise DimensionError(f"{name} must hold at least one robot's series")
    for i, c in enumerate(cols):
        if c.ndim != 1:
            raise DimensionError(f"{name}[{i}] must be a 1-D series; got shape {c.shape}")
    lengths = [c.shape[0] for c in cols]
    if len(set(lengths)) != 1:
        raise DimensionError(
            f"{name}: every robot's series must cover the same steps; got lengths {lengths}"
        )
    return np.stack(cols, axis=1)


def stack_windows(per_robot_series: ArrayLike | Sequence[ArrayLike], w: int) -> FloatArray:
    """Time-aligned windows of all robots stacked into ``n·w``-vectors (centralised trigger).

    Parameters
    ----------
    per_robot_series : numpy.ndarray of shape (T, n), or sequence of n 1-D series of length T
        Deviations of *n* robots over the same *T* steps. A NumPy array is read
        as ``(steps, robots)``; a list or tuple as one series per robot (so a
        nested list is never silently transposed).
    w : int
        Window length.

    Returns
    -------
    numpy.ndarray, shape (T − w + 1, n·w)
        Row *j* is ``[d_1, …, d_n]`` (robot-major), every ``d_i`` covering steps
        ``j, …, j + w − 1``.

    Raises
    ------
    DimensionError
        Robots' series differ in length, or as :func:`windows`.

    Examples
    --------
    >>> stack_windows(np.array([[1.0, 10.0], [2.0, 20.0], [3.0, 30.0]]), 2)
    array([[ 1.,  2., 10., 20.],
           [ 2.,  3., 20., 30.]])
    >>> stack_windows([[1.0, 2.0, 3.0], [10.0, 20.0, 30.0]], 2).shape
    (2, 4)
    """
    x = _per_robot_matrix(per_robot_series, "per_robot_series")
    W = windows(x, w)
    return W.reshape(W.shape[0], -1)


# --------------------------------------------------------------------------- window statistics


@dataclass(frozen=True, eq=False)
class WindowStats(_ArrayRecord):
    """Sample mean and covariance of windows of deviations.

    Attributes
    ----------
    mean : numpy.ndarray, shape (d,)
        Sample mean ``μ̂`` (read-only).
    cov : numpy.ndarray, shape (d, d)
        Unbiased sample covariance ``Σ`` (divisor ``n_windows − 1``; read-only, symmetric).
    n_windows : int
        Number of windows used.
    w : int
        Window length.
    robots : int
        Number of robots stacked in one window; ``d = robots · w``.
    """

    mean: FloatArray
    cov: FloatArray
    n_windows: int
    w: int
    robots: int = 1

    def __post_init__(self) -> None:
        object.__setattr__(self, "mean", _readonly(self.mean))
        object.__setattr__(self, "cov", _readonly(self.cov))

    @property
    def dim(self) -> int:
        """Window dimension ``d = robots · w``."""
        return self.robots * self.w


def estimate_window_stats(windows: ArrayLike, *, robots: int = 1) -> WindowStats:
    """Sample mean and unbiased covariance of a set of windows.

    Overlapping windows of one series are dependent; the estimates are still
    consistent for a stationary series, which is how the offline calibration
    uses them.

    Parameters
    ----------
    windows : array_like, shape (N, d) or (N, n, w)
        *N* windows. A 3-D array (as returned by :func:`windows` for a 2-D
        series) is stacked robot-major into ``(N, n·w)``.
    robots : int, keyword-only
        For 2-D input, the number of robots stacked in each row; ``d`` must be a
        multiple of it (ignored for 3-D input, which carries it in its shape).

    Returns
    -------
    WindowStats

    Raises
    ------
    DimensionError
        Fewer than two windows, wrong number of axes, ``d`` not divisible by
        ``robots``, or non-finite entries.
    ParameterError
        ``robots`` not an integer >= 1.

    Examples
    --------
    >>> s = estimate_window_stats([[0.0, 1.0], [2.0, 2.0], [1.0, 3.0]])
    >>> s.mean
    array([1., 2.])
    >>> s.cov
    array([[1. , 0.5],
           [0.5, 1. ]])
    """
    X = _as_float_array(windows, "windows")
    robots = _check_window_length(robots, "robots")
    if X.ndim == 3:
        robots = X.shape[1]
        X = X.reshape(X.shape[0], -1)
    elif X.ndim != 2:
        raise DimensionError(
            f"windows must be 2-D (n_windows, d) or 3-D (n_windows, robots, w); got {X.shape}"
        )
    N, d = X.shape
    if N < 2:
        raise DimensionError(f"need at least 2 windows to estimate a covariance; got {N}")
    if d == 0 or d % robots:
        raise DimensionError(f"window dimension {d} is not a positive multiple of robots={robots}")
    mu = X.mean(axis=0)
    C = X - mu
    S = C.T @ C / (N - 1)
    S = 0.5 * (S + S.T)
    return WindowStats(mean=mu, cov=S, n_windows=N, w=d // robots, robots=robots)


# --------------------------------------------------------------------------- statistic, baselines


def chi_statistic(window: ArrayLike, mu: ArrayLike, *, M: ArrayLike | None = None) -> FloatArray:
    """Quadratic statistic ``χ = (d − μ̂)ᵀ M (d − μ̂)``, vectorised over leading axes.

    Parameters
    ----------
    window : array_like, shape (..., d)
        One window or many (last axis the window).
    mu : array_like, shape (d,) or broadcastable to ``window`` with last axis d
        Mean μ̂ used to centre (the calibration mean, also online); e.g. shape
        ``(n, w)`` against windows ``(N, n, w)`` centres each robot with its own μ̂_i.
    M : array_like, shape (d, d), optional, keyword-only
        Weight; the identity when omitted (M is not checked for PSD here).

    Returns
    -------
    numpy.ndarray, shape (...)

    Raises
    ------
    DimensionError
        Shapes disagree or entries are not finite.

    Examples
    --------
    >>> float(chi_statistic([1.0, 2.0, 3.0], [1.0, 1.0, 1.0]))
    5.0
    >>> chi_statistic([[1.0, 1.0], [2.0, 0.0]], [0.0, 0.0], M=[[2.0, 0.0], [0.0, 1.0]])
    array([3., 8.])
    """
    d = _as_float_array(window, "window")
    m = _as_float_array(mu, "mu")
    if m.ndim < 1 or d.ndim < 1 or d.shape[-1] != m.shape[-1]:
        raise DimensionError(
            f"window and mu must end in axes of the same length; got shapes {d.shape}, {m.shape}"
        )
    try:
        c = d - m
    except ValueError as exc:
        raise DimensionError(f"window {d.shape} and mu {m.shape} do not broadcast") from exc
    if M is None:
        return np.asarray(np.einsum("...i,...i->...", c, c))
    Mm = _as_float_array(M, "M")
    if Mm.shape != (m.shape[-1], m.shape[-1]):
        raise DimensionError(f"M must have shape {(m.shape[-1],) * 2}; got {Mm.shape}")
    return np.asarray(np.einsum("...i,ij,...j->...", c, Mm, c))
