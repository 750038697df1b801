"""Chernoff-bound Asynchronous Motion Smoothing (AMS): the statistics of Sec. IV.

The letter's Sec. IV was mostly lost in extraction; this module implements the
reconstruction described in ``docs/paper_notes.md``:

* the **deviation** of robot *i* at step *k*,
  ``δ̄_i[k] = ‖ē_i[k] − e_i[1|k−1]‖`` (measured error minus the one-step
  prediction made at *k − 1*) — :func:`deviation`;
* **windows** ``d = [δ̄[k−w+1], …, δ̄[k]]`` (oldest first) of the last *w*
  deviations — :func:`windows`, :func:`stack_windows`;
* their sample **mean and covariance**, estimated offline from nominal runs —
  :func:`estimate_window_stats`;
* the **statistic** ``χ = (d − μ̂)ᵀ M (d − μ̂)`` — :func:`chi_statistic`;
* the **Chernoff threshold**: for ``d − μ̂ ~ N(0, Σ)`` and
  ``0 < ζ < 1/(2 λ_max(MΣ))``,
  ``P[χ ≥ α] ≤ exp(−ζα) / √det(I − 2ζMΣ)``; the threshold
  ``α = min_ζ −(1/ζ) ln(γ √det(I − 2ζMΣ))`` makes that bound equal to γ —
  :func:`chernoff_threshold`;
* the baselines of Table IV: a fixed heuristic threshold on δ̄
  (:data:`HEURISTIC_THRESHOLD`) and a mean-based Hoeffding threshold
  (:func:`hoeffding_threshold`);
* step-by-step **triggers** a simulator can call once per control step
  (:class:`DecentralisedChernoff`, :class:`CentralisedChernoff`,
  :class:`HeuristicTrigger`, :class:`HoeffdingTrigger`, :class:`AlwaysMeasured`);
  ``True`` for robot *i* means "feed the MPC the measured state of robot *i*
  this step", ``False`` means "feed it the prediction ``e_i[1|k−1]``";
* the **feed rule** of every trigger (``rule=``, :data:`AMS_RULES`): ``"paper"`` feeds the
  measurement only when the statistic fires; ``"capped"`` (the default) also feeds it
  whenever a robot has been fed ``max_predicted`` predictions in a row — the paper's rule
  can keep a small offset invisible for ever, the capped one provably cannot
  (``verification/test_ams_convergence_rule.py``);
* the offline **calibration** :func:`calibrate_from_deviations` and its result
  :class:`AMSBounds`, stored as JSON (:mod:`segsets.calibrate` makes the nominal runs);
* the **detection delay** D_t of Table IV, :func:`detection_delay`.

Conventions
-----------
* A window is ordered oldest first. A stacked (centralised) window is
  robot-major: ``[d_1, d_2, …, d_n]`` with each ``d_i`` of length *w*, so a
  block-diagonal weight ``diag(P, …, P)`` lines up with the robots.
* Every trigger fires on ``statistic ≥ threshold`` (the paper: "χ ≥ α generates
  triggers").
* Window-based triggers (Chernoff, Hoeffding) never fire until their window is
  full, i.e. during the first ``w − 1`` updates; their ``last_statistic`` is NaN
  then. A trigger does not clear its window when it fires, so one large
  perturbation keeps the statistic high for up to *w* steps (the persistence the
  paper describes for Fig. 4(c)).
* A covariance with no positive eigenvalue (Σ = 0, or ``MΣ = 0``) is refused by
  :func:`chernoff_threshold` with :class:`~segsets.errors.DimensionError`:
  χ ≡ 0 then, every α > 0 satisfies ``P[χ ≥ α] = 0 ≤ γ`` but α = 0 does not
  (``P[χ ≥ 0] = 1``), so the minimal threshold does not exist.
* Randomness enters only through an ``rng: numpy.random.Generator`` argument;
  nothing in this module draws random numbers itself.

Examples
--------
>>> import numpy as np
>>> thr = chernoff_threshold(np.eye(3), 0.01)
>>> round(thr.alpha, 4)
17.5013
>>> bool(abs(thr.alpha - np.trace(np.linalg.inv(np.eye(3) - 2 * thr.zeta * np.eye(3)))) < 1e-8)
True
"""

from __future__ import annotations

import json
import math
import os
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field, fields, replace
from pathlib import Path
from typing import Any, Protocol, runtime_checkable

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.optimize import brentq, minimize_scalar

from segsets.errors import DimensionError, ParameterError

__all__ = [
    "AMS_RULES",
    "COV_TOL",
    "DEFAULT_AMS_RULE",
    "DEFAULT_MAX_PREDICTED",
    "HEURISTIC_THRESHOLD",
    "IDENTITY_RTOL",
    "THRESHOLD_METHODS",
    "AMSBounds",
    "AlwaysMeasured",
    "CentralisedChernoff",
    "ChernoffThreshold",
    "DecentralisedChernoff",
    "ExactThreshold",
    "HeuristicTrigger",
    "HoeffdingTrigger",
    "Trigger",
    "WindowStats",
    "calibrate_from_deviations",
    "chernoff_tail_bound",
    "chernoff_threshold",
    "chi_statistic",
    "conformal_min_windows",
    "conformal_rank",
    "detection_delay",
    "deviation",
    "empirical_threshold",
    "estimate_window_stats",
    "exact_threshold",
    "hoeffding_threshold",
    "stack_windows",
    "windows",
]

#: The paper's fixed heuristic threshold on δ̄ (Table IV, method of its ref. [9]).
HEURISTIC_THRESHOLD: float = 3.0

#: Feed rules of the triggers (``rule=``). ``"paper"``: feed the measurement only when the
#: statistic reaches its threshold (Sec. IV as reconstructed) — a small lasting offset between
#: a robot's true and predicted error can then stay below the threshold for ever and the robot
#: never re-converges (kept as a test). ``"capped"``: the same, and in addition the measurement
#: is fed whenever a robot has been fed predictions for ``max_predicted`` steps in a row, so no
#: prediction is ever fed more than ``max_predicted`` consecutive steps
#: (``verification/test_ams_convergence_rule.py`` proves what that keeps).
AMS_RULES: tuple[str, ...] = ("capped", "paper")

#: Threshold methods of the Chernoff-statistic triggers (:meth:`AMSBounds.thresholds`).
THRESHOLD_METHODS: tuple[str, ...] = ("chernoff", "exact", "empirical")

#: The default feed rule of every trigger.
DEFAULT_AMS_RULE: str = "capped"

#: Default ``K`` of the capped rule: at most this many predictions in a row per robot.
DEFAULT_MAX_PREDICTED: int = 5

#: Relative tolerance of the symmetry and PSD checks on Σ and M: an entry of
#: ``Σ − Σᵀ`` or a negative eigenvalue up to ``COV_TOL · max|·|`` is accepted as
#: rounding (permissive; the matrix is then symmetrised and clipped to PSD).
COV_TOL: float = 1e-9

#: Relative tolerance of the optimality identity ``α = tr(MΣ(I − 2ζ*MΣ)⁻¹)``
#: checked after the bounded minimisation; beyond it ζ* is refined by root finding.
IDENTITY_RTOL: float = 1e-9

_FORMAT = "segsets.AMSBounds"
_FORMAT_VERSION = 2
_READ_VERSIONS = (1, 2)
#: Fields added by version 2 (optional when reading).
_V2_FIELDS = (
    "alpha_exact",
    "alpha_central_exact",
    "mu_empirical",
    "alpha_empirical",
    "mu_central_empirical",
    "alpha_central_empirical",
    "n_conformal",
    "horizon",
)

FloatArray = NDArray[np.float64]
BoolArray = NDArray[np.bool_]


# --------------------------------------------------------------------------- validation


def _as_float_array(x: ArrayLike, name: str) -> FloatArray:
    """Return ``x`` as a float64 array, refusing non-numeric (strings, booleans, complex
    numbers: a complex Σ would otherwise lose its imaginary part with only a warning) or
    non-finite input."""
    try:
        raw = np.asarray(x)
    except (TypeError, ValueError) as exc:
        raise DimensionError(f"{name} must be a real numeric array; got {x!r}") from exc
    if np.iscomplexobj(raw):
        raise DimensionError(f"{name} must be real; got a complex array (dtype {raw.dtype})")
    if raw.dtype.kind in "USVb" or (
        raw.dtype.kind == "O"
        and any(isinstance(v, str | bytes | bool | complex) for v in raw.ravel().tolist())
    ):
        raise DimensionError(
            f"{name} must be a real numeric array; got dtype {raw.dtype} ({x!r:.60})"
        )
    try:
        a = np.asarray(raw, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise DimensionError(f"{name} must be a real numeric array; got {x!r}") from exc
    if not np.all(np.isfinite(a)):
        raise DimensionError(f"{name} must be finite; got non-finite entries (NaN or inf)")
    return a


def _check_window_length(w: Any, name: str = "w") -> int:
    if isinstance(w, bool) or not isinstance(w, int | np.integer):
        raise DimensionError(f"{name} must be an integer window length >= 1; got {w!r}")
    if w < 1:
        raise DimensionError(f"{name} must be >= 1; got {w}")
    return int(w)


def _check_gamma(gamma: Any) -> float:
    """γ: a real number (not a string, not a bool) in the open interval (0, 1)."""
    if isinstance(gamma, bool) or not isinstance(gamma, int | float | np.integer | np.floating):
        raise ParameterError(
            f"gamma must be a number in (0, 1); got {gamma!r} ({type(gamma).__name__})"
        )
    g = float(gamma)
    if not 0.0 < g < 1.0:  # NaN fails this comparison too
        raise ParameterError(f"gamma must lie in the open interval (0, 1); got {gamma!r}")
    return g


def _readonly(a: FloatArray) -> FloatArray:
    a = np.array(a, dtype=np.float64, copy=True)
    a.setflags(write=False)
    return a


def _check_tol(tol: Any) -> float:
    """``tol`` of the symmetry/PSD checks: a finite number in [0, 1) (NaN would switch them off)."""
    if isinstance(tol, bool) or not isinstance(tol, int | float | np.integer | np.floating):
        raise ParameterError(f"tol must be a real number in [0, 1); got {tol!r}")
    t = float(tol)
    if not (math.isfinite(t) and 0.0 <= t < 1.0):
        raise ParameterError(
            f"tol must be a finite relative tolerance in [0, 1) (e.g. the default "
            f"COV_TOL = {COV_TOL:g}); got {tol!r}"
        )
    return t


def _symmetric_psd(S: ArrayLike, name: str, d: int | None, tol: float) -> FloatArray:
    """Validate a symmetric PSD matrix (within ``tol``, relative) and return it symmetrised."""
    A = _as_float_array(S, name)
    if A.ndim != 2 or A.shape[0] != A.shape[1] or A.shape[0] == 0:
        raise DimensionError(f"{name} must be a non-empty square matrix; got shape {A.shape}")
    if d is not None and A.shape[0] != d:
        raise DimensionError(f"{name} must have shape ({d}, {d}); got {A.shape}")
    scale = float(np.max(np.abs(A)))
    if scale > 0.0:  # work on A / 2^e (exact) so that A + Aᵀ and the eigensolver cannot overflow
        A = np.ldexp(A, -math.frexp(scale)[1])
    asym = float(np.max(np.abs(A - A.T)))
    s2 = float(np.max(np.abs(A)))
    if asym > tol * s2:
        raise DimensionError(
            f"{name} must be symmetric; max |{name} - {name}.T| = {asym:.3g} "
            f"exceeds {tol:.1g} * max|{name}| = {tol * scale:.3g}"
        )
    A = 0.5 * (A + A.T)
    lam_min = float(np.linalg.eigvalsh(A)[0])
    if lam_min < -tol * s2:
        raise DimensionError(
            f"{name} must be positive semidefinite; its smallest eigenvalue is "
            f"{lam_min * scale / s2 if s2 else lam_min:.6g}"
        )
    if scale > 0.0:
        with np.errstate(over="ignore"):
            A = np.ldexp(A, math.frexp(scale)[1])
        if not np.all(np.isfinite(A)):  # pragma: no cover - A was finite and only rescaled
            raise ParameterError(f"{name}: entries too large for double precision")
    return A


def _sqrt_psd(M: FloatArray) -> FloatArray:
    lam, V = np.linalg.eigh(M)
    return (V * np.sqrt(np.clip(lam, 0.0, None))) @ V.T


def _spectrum(Sigma: ArrayLike, M: ArrayLike | None, tol: Any) -> FloatArray:
    """Eigenvalues (descending, clipped at 0) of ``M^{1/2} Σ M^{1/2}``, i.e. of ``MΣ``.

    Raises ParameterError when ``tol`` is not a finite number in [0, 1), or when an
    eigenvalue overflows double precision (Σ or M too large; rescale the data).
    """
    tol = _check_tol(tol)
    S = _symmetric_psd(Sigma, "Sigma", None, tol)
    if M is not None:
        Mm = _symmetric_psd(M, "M", S.shape[0], tol)
        R = _sqrt_psd(Mm)
        with np.errstate(over="ignore", invalid="ignore"):
            S = R @ S @ R
            S = 0.5 * S + 0.5 * S.T
    with np.errstate(over="ignore", invalid="ignore"):
        e = math.frexp(float(np.max(np.abs(S))) or 1.0)[1] if np.all(np.isfinite(S)) else 0
        lam = (
            np.ldexp(np.linalg.eigvalsh(np.ldexp(S, -e)), e)[::-1]
            if np.all(np.isfinite(S))
            else np.array([np.inf])
        )
    if not np.all(np.isfinite(lam)):
        raise ParameterError(
            "Sigma: an eigenvalue of M Σ exceeds double precision (about "
            "1.8e308); rescale the deviations"
        )
    return np.clip(lam, 0.0, None)


def _finite_alpha(alpha: float) -> float:
    if not math.isfinite(alpha):
        raise ParameterError(
            f"Sigma: the threshold α = {alpha} overflows double precision "
            f"(Σ of magnitude near 1e308); rescale the deviations"
        )
    return alpha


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
        ``w`` is not an integer in ``[1, T]``, the series is not 1-D or 2-D, or it
        has a non-finite entry.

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
    cols = [_as_float_array(s, f"{name}[{i}]") for i, s in enumerate(per_robot_series)]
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


class _ArrayRecord:
    """Mixin: field-wise equality that compares arrays by value (records are not hashable)."""

    __hash__ = None  # type: ignore[assignment]

    def __eq__(self, other: object) -> bool:
        if type(other) is not type(self):
            return NotImplemented
        for f in fields(self):  # type: ignore[arg-type]
            a, b = getattr(self, f.name), getattr(other, f.name)
            if isinstance(a, np.ndarray) or isinstance(b, np.ndarray):
                if not np.array_equal(np.asarray(a), np.asarray(b)):
                    return False
            elif a != b:
                return False
        return True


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


# --------------------------------------------------------------------------- Chernoff threshold


@dataclass(frozen=True, eq=False)
class ChernoffThreshold(_ArrayRecord):
    """Result of :func:`chernoff_threshold`.

    Attributes
    ----------
    alpha : float
        Threshold α: ``exp(−ζα)/√det(I − 2ζMΣ) = γ`` at ``ζ = zeta``, so
        ``P[χ ≥ alpha] ≤ gamma`` for Gaussian windows.
    zeta : float
        Minimiser ζ* in ``(0, 1/(2 λ_max))``.
    gamma : float
        Tail probability γ.
    eigenvalues : numpy.ndarray
        Eigenvalues of ``MΣ`` (those of ``M^{1/2} Σ M^{1/2}``), descending, clipped at 0.
    t : float
        ``ζ* · 2 λ_max`` in ``(0, 1)``: how close ζ* sits to the pole.
    identity_residual : float
        ``|α − tr(MΣ(I − 2ζ*MΣ)⁻¹)| / α`` at the returned ζ*.
    refined : bool
        Whether the bounded minimisation missed :data:`IDENTITY_RTOL` and ζ* was
        refined by root finding on the optimality condition.
    """

    alpha: float
    zeta: float
    gamma: float
    eigenvalues: FloatArray
    t: float
    identity_residual: float
    refined: bool

    def __post_init__(self) -> None:
        object.__setattr__(self, "eigenvalues", _readonly(self.eigenvalues))

    @property
    def lambda_max(self) -> float:
        """Largest eigenvalue of ``MΣ``."""
        return float(self.eigenvalues[0])

    @property
    def trace(self) -> float:
        """``tr(MΣ) = E[χ]``."""
        return float(self.eigenvalues.sum())


def _alpha_of_t(t: float, nu: FloatArray, two_L: float, lam_max: float) -> float:
    """Chernoff objective ``α(ζ)`` with ``ζ = t/(2λ_max)`` and ``ν = λ/λ_max``."""
    if not 0.0 < t < 1.0:
        return math.inf
    return lam_max * (two_L - float(np.sum(np.log1p(-t * nu)))) / t


def _trace_identity(t: float, nu: FloatArray, lam_max: float) -> float:
    """``tr(MΣ(I − 2ζMΣ)⁻¹) = λ_max Σ ν/(1 − tν)``."""
    return lam_max * float(np.sum(nu / (1.0 - t * nu)))


def chernoff_threshold(
    Sigma: ArrayLike, gamma: float, M: ArrayLike | None = None, *, tol: float = COV_TOL
) -> ChernoffThreshold:
    """Chernoff threshold α for the Gaussian quadratic form ``χ = dᵀ M d``, ``d ~ N(0, Σ)``.

    For ``0 < ζ < 1/(2 λ_max(MΣ))`` the moment generating function gives
    ``P[χ ≥ α] ≤ exp(−ζα) / √det(I − 2ζMΣ)``. Setting the bound to γ and
    minimising over ζ,

        α = min_ζ −(1/ζ) ln(γ √det(I − 2ζMΣ)),

    a smooth, unimodal problem whose minimiser satisfies
    ``α = tr(MΣ(I − 2ζ*MΣ)⁻¹)``. The log-determinant is evaluated as
    ``Σ_i log1p(−2ζλ_i)`` over the eigenvalues λ_i of ``M^{1/2} Σ M^{1/2}``; ζ is
    searched as ``ζ = t/(2λ_max)``, ``t ∈ (0, 1)``, by
    ``scipy.optimize.minimize_scalar(method="bounded")``, then the identity is
    checked and, if it misses :data:`IDENTITY_RTOL`, ζ* is refined by a root
    search on it. The returned α is the objective at the returned ζ, so it is a
    valid threshold even if ζ were slightly suboptimal (it errs conservative).

    Parameters
    ----------
    Sigma : array_like, shape (d, d)
        Covariance Σ of the centred window; symmetric PSD within ``tol``.
    gamma : float
        Tail probability γ in (0, 1).
    M : array_like, shape (d, d), optional
        Symmetric PSD weight; the identity when omitted.
    tol : float, keyword-only
        Relative tolerance of the symmetry/PSD checks (:data:`COV_TOL`).

    Returns
    -------
    ChernoffThreshold

    Raises
    ------
    DimensionError
        Σ not square, not symmetric, not PSD or not finite; M of another shape or
        not PSD; γ outside (0, 1); or ``MΣ`` has no positive eigenvalue (χ ≡ 0:
        every α > 0 is valid but none is minimal, so no threshold is returned).

    Examples
    --------
    >>> thr = chernoff_threshold([[1.0]], 0.01)   # χ = z², z ~ N(0, 1)
    >>> round(thr.alpha, 4)
    12.7564
    >>> round(chernoff_threshold([[4.0]], 0.01).alpha / thr.alpha, 12)  # α is 1-homogeneous in Σ
    4.0
    """
    g = _check_gamma(gamma)
    lam = _spectrum(Sigma, M, tol)
    lam_max = float(lam[0])
    if not lam_max > 0.0:
        raise DimensionError(
            "M Σ has no positive eigenvalue (Σ = 0 or M annihilates it): χ ≡ 0, "
            "every α > 0 satisfies the bound and no minimal threshold exists"
        )
    nu = lam / lam_max
    nu[0] = 1.0
    two_L = -2.0 * math.log(g)

    # solved for MΣ/λ_max (α is 1-homogeneous in Σ), scaled back at the end, so that
    # no intermediate overflows for Σ near the double range
    def objective(t: float) -> float:
        return _alpha_of_t(t, nu, two_L, 1.0)

    res = minimize_scalar(
        objective, bounds=(0.0, 1.0), method="bounded", options={"xatol": 1e-13, "maxiter": 1000}
    )
    t = float(res.x)
    alpha = objective(t)
    resid = abs(alpha - _trace_identity(t, nu, 1.0)) / alpha
    refined = False
    if not resid <= IDENTITY_RTOL:
        t_ref = _refine_t(nu, two_L, 1.0, t)
        a_ref = objective(t_ref)
        if a_ref <= alpha * (1.0 + 1e-15):
            t, alpha = t_ref, a_ref
            resid = abs(alpha - _trace_identity(t, nu, 1.0)) / alpha
        refined = True
    with np.errstate(over="ignore"):
        alpha = float(alpha) * lam_max
    return ChernoffThreshold(
        alpha=_finite_alpha(alpha),
        zeta=t / (2.0 * lam_max),
        gamma=g,
        eigenvalues=lam,
        t=t,
        identity_residual=float(resid),
        refined=refined,
    )


def _refine_t(nu: FloatArray, two_L: float, lam_max: float, t0: float) -> float:
    """Root of ``tr(MΣ(I−2ζMΣ)⁻¹) − α(ζ)`` in t, which changes sign once on (0, 1)."""

    def F(t: float) -> float:
        return _trace_identity(t, nu, lam_max) - _alpha_of_t(t, nu, two_L, lam_max)

    lo, hi = min(t0, 0.5), max(t0, 0.5)
    while F(lo) > 0.0:
        lo *= 0.5
    while F(hi) < 0.0:
        hi = 0.5 * (1.0 + hi)
        if hi >= 1.0:  # pragma: no cover - the trace term diverges first
            return t0
    return float(brentq(F, lo, hi, xtol=1e-15, rtol=4 * np.finfo(float).eps, maxiter=500))


def chernoff_tail_bound(
    Sigma: ArrayLike, alpha: float, M: ArrayLike | None = None, *, tol: float = COV_TOL
) -> float:
    """Tightest Chernoff bound ``min_ζ exp(−ζα)/√det(I − 2ζMΣ)`` on ``P[χ ≥ α]``.

    The inverse of :func:`chernoff_threshold`: ``chernoff_tail_bound(Σ,
    chernoff_threshold(Σ, γ).alpha) == γ`` up to rounding. For ``α ≤ tr(MΣ)`` the
    best ζ is 0 and the bound is 1. For ``MΣ = 0`` (χ ≡ 0) it is 0 for α > 0.

    Parameters
    ----------
    Sigma : array_like, shape (d, d)
        Covariance Σ, symmetric PSD.
    alpha : float
        Threshold α.
    M : array_like, shape (d, d), optional
        PSD weight (identity when omitted).
    tol : float, keyword-only
        Relative tolerance of the symmetry/PSD checks.

    Returns
    -------
    float
        A bound in ``[0, 1]``.

    Raises
    ------
    DimensionError
        As :func:`chernoff_threshold`, or α not finite.

    Examples
    --------
    >>> a = chernoff_threshold([[2.0, 0.5], [0.5, 1.0]], 0.05).alpha
    >>> round(chernoff_tail_bound([[2.0, 0.5], [0.5, 1.0]], a), 10)
    0.05
    >>> chernoff_tail_bound([[1.0]], 0.5)
    1.0
    """
    a = float(_as_float_array(alpha, "alpha"))
    lam = _spectrum(Sigma, M, tol)
    lam_max = float(lam[0])
    if not lam_max > 0.0:
        return 0.0 if a > 0.0 else 1.0
    with np.errstate(over="ignore"):
        trace = float(lam.sum())
    if a <= trace:
        return 1.0
    nu = lam / lam_max
    nu[0] = 1.0

    def F(t: float) -> float:  # d/dζ of the log bound, times −1: tr(...) − α
        return _trace_identity(t, nu, lam_max) - a

    hi = 0.5
    while F(hi) < 0.0:
        nxt = 0.5 * (1.0 + hi)
        if nxt >= 1.0:  # α beyond ~1e16 λ_max: any t gives a valid bound, take the last one
            break
        hi = nxt
    if F(hi) < 0.0:
        t = hi
    else:
        t = float(brentq(F, 0.0, hi, xtol=1e-15, rtol=4 * np.finfo(float).eps, maxiter=500))
    zeta = t / (2.0 * lam_max)
    log_bound = -zeta * a - 0.5 * float(np.sum(np.log1p(-t * nu)))
    return float(min(1.0, math.exp(log_bound)))


# --------------------------------------------------------------------------- exact quantile

#: Eigenvalue floor ratio of :func:`exact_threshold`: eigenvalues below ``λ_max / EXACT_KAPPA``
#: are raised to it for the upper bound (χ only grows) and dropped for the lower bound (χ
#: only shrinks), so both series converge with ratio at most ``1 − 1/EXACT_KAPPA``.
EXACT_KAPPA: float = 1e2

#: Ruben series: stop once the neglected mixture mass is below ``EXACT_MASS_RTOL · γ``.
EXACT_MASS_RTOL: float = 1e-4

#: Absolute allowance for floating-point rounding added to every upper tail bound of
#: :func:`exact_threshold` (the χ² survival functions and the series sum are evaluated in
#: double precision with relative error far below this at the γ used here, γ >= 1e-8).
EXACT_FP_MARGIN: float = 1e-12

#: Largest number of Ruben terms :func:`exact_threshold` computes.
EXACT_MAX_TERMS: int = 200_000


@dataclass(frozen=True, eq=False)
class ExactThreshold(_ArrayRecord):
    """Result of :func:`exact_threshold`.

    Attributes
    ----------
    alpha : float
        Threshold with ``P[χ ≥ alpha] <= tail_upper <= gamma`` for ``χ = Σ λ_i z_i²``.
    alpha_lower : float
        The true (1 − γ)-quantile ``q`` satisfies ``alpha_lower <= q <= alpha``.
    gamma : float
    tail_upper : float
        The rigorous upper bound on ``P[χ ≥ alpha]`` (series, floor and rounding allowance).
    eigenvalues : numpy.ndarray
        Eigenvalues of ``MΣ``, descending, clipped at 0.
    terms : int
        Ruben terms used for the upper bound.
    """

    alpha: float
    alpha_lower: float
    gamma: float
    tail_upper: float
    eigenvalues: FloatArray
    terms: int

    def __post_init__(self) -> None:
        object.__setattr__(self, "eigenvalues", _readonly(self.eigenvalues))

    @property
    def rel_gap(self) -> float:
        """``(alpha − alpha_lower) / alpha``: how far above the true quantile α may lie."""
        return (self.alpha - self.alpha_lower) / self.alpha


class _Ruben:
    """Ruben's (1962) mixture ``P[Σ λ_j z_j² <= x] = Σ_k a_k F_{d+2k}(x/β)``, ``β = min λ``.

    With ``g_j = 1 − β/λ_j ∈ [0, 1)``: ``a_0 = Π (β/λ_j)^{1/2}``,
    ``a_k = (1/(2k)) Σ_{m=1}^{k} b_m a_{k−m}``, ``b_m = Σ_j g_j^m`` — the power-series
    coefficients of ``a_0 Π (1 − g_j s)^{−1/2}``, all >= 0 and summing to 1. Since
    ``S_{d+2k}`` (the χ² survival function) grows with k, for K terms and neglected mass
    ``R = 1 − Σ_{k<K} a_k``:
    ``Σ_{k<K} a_k S_{d+2k}(y) + R S_{d+2K}(y) <= P[χ >= x] <= Σ_{k<K} a_k S_{d+2k}(y) + R``.
    """

    def __init__(self, lam: FloatArray, mass_tol: float) -> None:
        from scipy.special import chdtrc

        self._chdtrc = chdtrc
        lam = np.asarray(lam, dtype=float)
        self.beta = float(lam.min())
        self.d = lam.size
        g = 1.0 - self.beta / lam
        g[g < 0.0] = 0.0
        cap = 1024
        a = np.zeros(cap)
        brev = np.zeros(cap)  # b_m stored at index cap − m (reversed), see below
        a[0] = math.exp(0.5 * float(np.sum(np.log(self.beta / lam))))
        gm = np.ones_like(g)
        total = float(a[0])
        k = 0
        while 1.0 - total > mass_tol:
            k += 1
            if k >= EXACT_MAX_TERMS:
                raise ParameterError(
                    f"exact threshold: the Ruben series needs more than {EXACT_MAX_TERMS} "
                    f"terms (eigenvalue spread too large); use threshold='chernoff'"
                )
            if k >= cap:
                a = np.concatenate([a, np.zeros(cap)])
                brev = np.concatenate([np.zeros(cap), brev])
                cap *= 2
            gm = gm * g
            brev[cap - k] = float(gm.sum())
            # a_k = (1/2k) Σ_{m=1}^{k} b_m a_{k−m}: b_k..b_1 sit at brev[cap−k : cap]
            a[k] = float(np.dot(brev[cap - k : cap], a[:k])) / (2 * k)
            total += a[k]
        self.a = a[: k + 1].copy()
        self.rest = max(0.0, 1.0 - math.fsum(self.a))
        self.nu = self.d + 2.0 * np.arange(self.a.size)

    def tail_bounds(self, x: float) -> tuple[float, float]:
        y = x / self.beta
        head = float(np.dot(self.a, self._chdtrc(self.nu, y)))
        nxt = float(self._chdtrc(self.d + 2.0 * self.a.size, y))
        return head + self.rest * nxt, head + self.rest


def exact_threshold(
    Sigma: ArrayLike,
    gamma: float,
    M: ArrayLike | None = None,
    *,
    tol: float = COV_TOL,
    rtol: float = 1e-6,
) -> ExactThreshold:
    """The (1 − γ)-quantile of ``χ = dᵀ M d``, ``d ~ N(0, Σ)``, bracketed with rigorous bounds.

    ``χ = Σ λ_i z_i²`` with λ the eigenvalues of ``MΣ`` and z i.i.d. N(0, 1). Its tail is
    evaluated by **Ruben's chi-square mixture** (Ruben 1962; see :class:`_Ruben`), whose
    partial sums give *two-sided* bounds with an explicit remainder — no quadrature error
    to estimate. Eigenvalues below ``λ_max/EXACT_KAPPA`` are raised to that floor for the
    upper bound (χ grows stochastically, so the tail only grows) and dropped for the lower
    bound. The returned ``alpha`` is the root of the upper bound at
    γ (Brent's method to ``rtol``, then stepped up until the bound is verified at the
    returned point); ``alpha_lower`` likewise for the lower bound, stepped down.

    Guarantee: ``P[χ ≥ alpha] <= tail_upper <= γ`` (up to double-precision evaluation of
    the χ² survival functions, covered by :data:`EXACT_FP_MARGIN`), and the true quantile
    lies in ``[alpha_lower, alpha]``.

    Parameters
    ----------
    Sigma, gamma, M, tol
        As :func:`chernoff_threshold`.
    rtol : float, keyword-only
        Relative accuracy of the two root searches (the series' own gap comes on top;
        :attr:`ExactThreshold.rel_gap` reports the total).

    Returns
    -------
    ExactThreshold

    Raises
    ------
    DimensionError, ParameterError
        As :func:`chernoff_threshold`; ParameterError if the series needs more than
        :data:`EXACT_MAX_TERMS` terms.

    Examples
    --------
    >>> from scipy.stats import chi2
    >>> t = exact_threshold([[1.0]], 0.01)      # z² ~ χ²_1: q = 6.6349
    >>> bool(t.alpha_lower <= chi2.isf(0.01, 1) <= t.alpha), round(t.alpha, 4)
    (True, 6.6349)
    >>> round(chernoff_threshold([[1.0]], 0.01).alpha / t.alpha, 3)   # Chernoff's excess
    1.923
    """
    g = _check_gamma(gamma)
    lam = _spectrum(Sigma, M, _check_tol(tol))
    lam_max = float(lam[0])
    if not lam_max > 0.0:
        raise DimensionError(
            "M Σ has no positive eigenvalue (Σ = 0 or M annihilates it): χ ≡ 0, "
            "every α > 0 satisfies P[χ ≥ α] <= γ and no minimal threshold exists"
        )
    lam_n = lam / lam_max  # solved for MΣ/λ_max, scaled back at the end
    lam_n[0] = 1.0
    floor = 1.0 / EXACT_KAPPA
    up = _Ruben(np.maximum(lam_n, floor), EXACT_MASS_RTOL * g)
    lo = _Ruben(lam_n[lam_n >= floor], EXACT_MASS_RTOL * g)

    def upper(x: float) -> float:
        return up.tail_bounds(x)[1] + EXACT_FP_MARGIN

    def lower(x: float) -> float:
        return lo.tail_bounds(x)[0]

    # bracket: the Chernoff α is an upper bound of the quantile of the floored form
    hi = chernoff_threshold(np.diag(np.maximum(lam_n, floor)), g).alpha
    while upper(hi) > g:
        hi *= 1.5
    # alpha: a point with upper(alpha) <= γ within rtol of the root of upper(x) = γ
    # (upper is decreasing); Brent's method, then stepped up until the bound is verified
    xt = 0.25 * rtol * hi
    if upper(0.0) <= g:  # pragma: no cover - upper(0) = 1 > γ
        alpha = 0.0
    else:
        alpha = float(brentq(lambda x: upper(x) - g, 0.0, hi, xtol=xt, maxiter=200)) + xt
        while upper(alpha) > g:
            alpha += xt
    tail_up = upper(alpha)
    # alpha_lower: a point with lower(alpha_lower) >= γ, so the quantile is >= it
    if lower(alpha) >= g:
        a_lo = alpha
    else:
        a_lo = float(brentq(lambda x: lower(x) - g, 0.0, alpha, xtol=xt, maxiter=200)) - xt
        while a_lo > 0.0 and lower(a_lo) < g:
            a_lo -= xt
        a_lo = max(a_lo, 0.0)
    with np.errstate(over="ignore"):
        alpha, a_lo = float(alpha) * lam_max, float(a_lo) * lam_max
    return ExactThreshold(
        alpha=_finite_alpha(alpha),
        alpha_lower=a_lo,
        gamma=g,
        tail_upper=float(tail_up),
        eigenvalues=lam,
        terms=int(up.a.size),
    )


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
        threshold has the guarantee).
    DimensionError
        Scores not a non-empty 1-D finite array; γ outside (0, 1).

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


# --------------------------------------------------------------------------- statistic, baselines


def chi_statistic(window: ArrayLike, mu: ArrayLike, M: ArrayLike | None = None) -> FloatArray:
    """Quadratic statistic ``χ = (d − μ̂)ᵀ M (d − μ̂)``, vectorised over leading axes.

    Parameters
    ----------
    window : array_like, shape (..., d)
        One window or many (last axis the window).
    mu : array_like, shape (d,) or broadcastable to ``window`` with last axis d
        Mean μ̂ used to centre (the calibration mean, also online); e.g. shape
        ``(n, w)`` against windows ``(N, n, w)`` centres each robot with its own μ̂_i.
    M : array_like, shape (d, d), optional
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


def hoeffding_threshold(
    mu: ArrayLike, a: ArrayLike, b: ArrayLike, gamma: float, w: int
) -> FloatArray:
    """Mean-based Hoeffding threshold ``μ̂ + (b − a) √(ln(1/γ)/(2w))``.

    Hoeffding's inequality for the mean of *w* independent samples in ``[a, b]``
    gives ``P[mean − μ ≥ t] ≤ exp(−2wt²/(b − a)²)``; the threshold sets that to γ.
    Consecutive deviations are correlated, so for them this is a heuristic
    baseline (Table IV), not a guarantee.

    Parameters
    ----------
    mu : array_like
        Mean deviation μ̂ (per robot, or a scalar).
    a, b : array_like
        Range ``[a, b]`` of the observed deviations, ``a ≤ b``; broadcast with ``mu``.
    gamma : float
        Tail probability in (0, 1).
    w : int
        Window length (number of samples averaged).

    Returns
    -------
    numpy.ndarray
        Threshold(s) on the window mean, broadcast shape of ``mu, a, b``.

    Raises
    ------
    DimensionError
        ``a > b`` somewhere, γ outside (0, 1), ``w < 1``, non-finite entries, or
        shapes that do not broadcast.

    Examples
    --------
    >>> round(float(hoeffding_threshold(1.0, 0.0, 2.0, 0.01, 3)), 4)  # 1 + 2 sqrt(ln 100 / 6)
    2.7522
    """
    g = _check_gamma(gamma)
    w = _check_window_length(w)
    m = _as_float_array(mu, "mu")
    lo = _as_float_array(a, "a")
    hi = _as_float_array(b, "b")
    try:
        m, lo, hi = np.broadcast_arrays(m, lo, hi)
    except ValueError as exc:
        raise DimensionError(
            f"mu, a, b must broadcast; got shapes {m.shape}, {lo.shape}, {hi.shape}"
        ) from exc
    if np.any(lo > hi):
        raise DimensionError("the deviation range must satisfy a <= b")
    return np.asarray(m + (hi - lo) * math.sqrt(-math.log(g) / (2.0 * w)))


# --------------------------------------------------------------------------- triggers


@runtime_checkable
class Trigger(Protocol):
    """What a simulator calls once per control step.

    ``update(deviations_k)`` takes ``δ̄_i[k]`` for every robot (shape
    ``(n_robots,)``) and returns a bool array of that shape: ``True`` for robot
    *i* means "feed the MPC the measured state of robot *i* this step",
    ``False`` "feed it the prediction ``e_i[1|k−1]``". ``last_statistic`` holds
    the statistic computed by the last update (for plotting χ against α), and
    ``reset()`` empties any window.
    """

    last_statistic: FloatArray

    def update(self, deviations_k: ArrayLike) -> BoolArray:  # pragma: no cover - protocol
        """Consume one step of deviations, return which robots trigger."""
        ...

    def reset(self) -> None:  # pragma: no cover - protocol
        """Forget every deviation seen."""
        ...


class _Ring:
    """Fixed-size ring buffer of the last ``w`` deviation vectors (one column per step)."""

    def __init__(self, n: int, w: int) -> None:
        self.n, self.w = n, w
        self._data = np.zeros((n, w))
        self._head = 0
        self._count = 0

    def push(self, x: FloatArray) -> None:
        self._data[:, self._head] = x
        self._head = (self._head + 1) % self.w
        self._count = min(self._count + 1, self.w)

    @property
    def full(self) -> bool:
        return self._count == self.w

    def ordered(self) -> FloatArray:
        """Contents ``(n, count)``, oldest first."""
        if self.full:
            return np.roll(self._data, -self._head, axis=1)
        return self._data[:, : self._count].copy()

    def clear(self) -> None:
        self._data[:] = 0.0
        self._head = 0
        self._count = 0


def _check_step(deviations_k: ArrayLike, n: int | None) -> FloatArray:
    x = _as_float_array(deviations_k, "deviations_k")
    if x.ndim != 1 or (n is not None and x.shape[0] != n):
        want = f"({n},)" if n is not None else "(n_robots,)"
        raise DimensionError(f"deviations_k must have shape {want}; got {x.shape}")
    return x


def _check_rule(rule: Any, max_predicted: Any) -> tuple[str, int]:
    """Validate ``rule`` and ``max_predicted`` of a trigger (ParameterError naming the argument)."""
    if not isinstance(rule, str) or rule not in AMS_RULES:
        raise ParameterError(f"rule must be one of {', '.join(map(repr, AMS_RULES))}; got {rule!r}")
    if isinstance(max_predicted, bool) or not isinstance(max_predicted, int | np.integer):
        raise ParameterError(f"max_predicted must be an integer >= 0; got {max_predicted!r}")
    if max_predicted < 0:
        raise ParameterError(f"max_predicted must be >= 0; got {max_predicted}")
    return rule, int(max_predicted)


class _FeedCap:
    """The capped rule's counter: consecutive predicted feeds per robot.

    ``apply(fire)`` returns ``fire | (run >= K)`` under ``rule="capped"`` (``fire`` under
    ``"paper"``), records which robots were fed only because of the cap in
    ``last_forced``, and advances the counters: 0 for a robot fed its measurement, +1 for
    one fed its prediction. Hence under ``"capped"`` no robot is fed a prediction in more
    than ``K`` consecutive updates, whatever the statistic does.
    """

    def __init__(self, n: int, rule: str, max_predicted: int) -> None:
        self.rule, self.max_predicted = rule, max_predicted
        self._run = np.zeros(n, dtype=np.int64)
        self.last_forced: BoolArray = np.zeros(n, dtype=bool)

    def apply(self, fire: BoolArray) -> BoolArray:
        fire = np.asarray(fire, dtype=bool)
        if self.rule == "capped":
            forced = (self._run >= self.max_predicted) & ~fire
            fire = fire | forced
        else:
            forced = np.zeros_like(fire)
        self.last_forced = forced
        self._run = np.where(fire, 0, self._run + 1)
        return fire

    def reset(self) -> None:
        self._run[:] = 0
        self.last_forced = np.zeros_like(self.last_forced)


class _WindowTrigger:
    """Shared ring-buffer handling of the window-based triggers."""

    def __init__(
        self,
        n: int,
        w: int,
        *,
        rule: str = DEFAULT_AMS_RULE,
        max_predicted: int = DEFAULT_MAX_PREDICTED,
    ) -> None:
        rule, K = _check_rule(rule, max_predicted)
        self._n = n
        self._w = w
        self._ring = _Ring(n, w)
        self._cap = _FeedCap(n, rule, K)
        self.last_statistic: FloatArray = np.full(self._stat_shape(), np.nan)

    @property
    def rule(self) -> str:
        """Feed rule, ``"capped"`` or ``"paper"`` (see :data:`AMS_RULES`)."""
        return self._cap.rule

    @property
    def max_predicted(self) -> int:
        """``K`` of the capped rule (unused under ``"paper"``)."""
        return self._cap.max_predicted

    @property
    def last_forced(self) -> BoolArray:
        """Robots fed their measurement at the last update only because of the cap."""
        return self._cap.last_forced

    def _stat_shape(self) -> tuple[int, ...]:
        return (self._n,)

    @property
    def n_robots(self) -> int:
        """Number of robots the trigger watches."""
        return self._n

    @property
    def w(self) -> int:
        """Window length."""
        return self._w

    @property
    def window(self) -> FloatArray | None:
        """Current window ``(n_robots, w)``, oldest first, or None until it is full."""
        return self._ring.ordered() if self._ring.full else None

    def reset(self) -> None:
        """Empty the window and the cap's counters; the next ``w − 1`` updates cannot fire
        on the statistic."""
        self._ring.clear()
        self._cap.reset()
        self.last_statistic = np.full(self._stat_shape(), np.nan)

    def update(self, deviations_k: ArrayLike) -> BoolArray:
        """Push ``δ̄[k]`` (shape ``(n_robots,)``) and return which robots are fed their
        measurement.

        The statistic cannot fire, and ``last_statistic`` is NaN, until the window is
        full; under ``rule="capped"`` the cap still applies then.
        """
        x = _check_step(deviations_k, self._n)
        self._ring.push(x)
        if not self._ring.full:
            self.last_statistic = np.full(self._stat_shape(), np.nan)
            return self._cap.apply(np.zeros(self._n, dtype=bool))
        stat = self._statistic(self._ring.ordered())
        self.last_statistic = stat
        return self._cap.apply(self._fire(stat))

    def _statistic(self, window: FloatArray) -> FloatArray:  # pragma: no cover - abstract
        raise NotImplementedError

    def _fire(self, stat: FloatArray) -> BoolArray:  # pragma: no cover - abstract
        raise NotImplementedError


def _per_robot_weights(M: ArrayLike | None, n: int, w: int) -> FloatArray | None:
    if M is None:
        return None
    Mm = _as_float_array(M, "M")
    if Mm.shape == (w, w):
        Mm = np.broadcast_to(Mm, (n, w, w))
    if Mm.shape != (n, w, w):
        raise DimensionError(f"M must have shape ({w}, {w}) or ({n}, {w}, {w}); got {Mm.shape}")
    return _readonly(Mm)


class DecentralisedChernoff(_WindowTrigger):
    """Sec. IV-A: robot *i* triggers itself when ``χ_i ≥ α_i``.

    ``χ_i = (d_i − μ̂_i)ᵀ M_i (d_i − μ̂_i)`` over robot *i*'s own last *w*
    deviations. Does not fire before *w* updates.

    Parameters
    ----------
    alpha : array_like, shape (n,)
        Per-robot thresholds α_i (positive).
    mu : array_like, shape (n, w)
        Per-robot window means μ̂_i.
    w : int
        Window length.
    M : array_like, shape (w, w) or (n, w, w), optional, keyword-only
        Weights (identity when omitted).
    rule : {"capped", "paper"}, keyword-only
        Feed rule (:data:`AMS_RULES`); default :data:`DEFAULT_AMS_RULE`.
    max_predicted : int, keyword-only
        ``K`` of the capped rule (:data:`DEFAULT_MAX_PREDICTED`).

    Examples
    --------
    >>> trig = DecentralisedChernoff([1.0, 1.0], [[0.0, 0.0], [0.0, 0.0]], 2)
    >>> trig.update([0.1, 0.9]).tolist()   # window not full yet
    [False, False]
    >>> trig.update([0.1, 0.9]).tolist()   # χ = [0.02, 1.62]
    [False, True]
    >>> trig.last_statistic
    array([0.02, 1.62])
    """

    def __init__(
        self,
        alpha: ArrayLike,
        mu: ArrayLike,
        w: int,
        *,
        M: ArrayLike | None = None,
        rule: str = DEFAULT_AMS_RULE,
        max_predicted: int = DEFAULT_MAX_PREDICTED,
    ):
        w = _check_window_length(w)
        a = _as_float_array(alpha, "alpha")
        if a.ndim != 1 or a.size == 0:
            raise DimensionError(f"alpha must have shape (n_robots,); got {a.shape}")
        if np.any(a <= 0.0):
            raise DimensionError("alpha must be positive for every robot")
        m = _as_float_array(mu, "mu")
        if m.shape != (a.shape[0], w):
            raise DimensionError(f"mu must have shape ({a.shape[0]}, {w}); got {m.shape}")
        self.alpha = _readonly(a)
        self.mu = _readonly(m)
        self.M = _per_robot_weights(M, a.shape[0], w)
        super().__init__(a.shape[0], w, rule=rule, max_predicted=max_predicted)

    def _statistic(self, window: FloatArray) -> FloatArray:
        c = window - self.mu
        if self.M is None:
            return np.einsum("ij,ij->i", c, c)
        return np.einsum("ij,ijk,ik->i", c, self.M, c)

    def _fire(self, stat: FloatArray) -> BoolArray:
        return stat >= self.alpha


class CentralisedChernoff(_WindowTrigger):
    """Sec. IV-B: one χ over the stacked window of all robots; all trigger together.

    ``χ = (d − μ̂)ᵀ M (d − μ̂)`` with ``d = [d_1, …, d_n]`` robot-major (as
    :func:`stack_windows`). ``last_statistic`` is a 0-d array. Does not fire
    before *w* updates.

    Parameters
    ----------
    alpha : float
        Threshold α (positive).
    mu : array_like, shape (n·w,)
        Stacked window mean.
    w : int
        Window length; ``n = len(mu) / w``.
    M : array_like, shape (n·w, n·w), optional, keyword-only
        Weight (identity when omitted).
    rule : {"capped", "paper"}, keyword-only
        Feed rule (:data:`AMS_RULES`); default :data:`DEFAULT_AMS_RULE`.
    max_predicted : int, keyword-only
        ``K`` of the capped rule (:data:`DEFAULT_MAX_PREDICTED`).

    Examples
    --------
    >>> trig = CentralisedChernoff(1.0, [0.0, 0.0, 0.0, 0.0], 2)
    >>> trig.update([0.5, 0.0]).tolist(), trig.update([0.5, 0.5]).tolist()
    ([False, False], [False, False])
    >>> trig.update([0.5, 0.5]).tolist()   # χ = 4 · 0.25
    [True, True]
    """

    def __init__(
        self,
        alpha: float,
        mu: ArrayLike,
        w: int,
        *,
        M: ArrayLike | None = None,
        rule: str = DEFAULT_AMS_RULE,
        max_predicted: int = DEFAULT_MAX_PREDICTED,
    ):
        w = _check_window_length(w)
        a = float(_as_float_array(alpha, "alpha"))
        if not a > 0.0:
            raise DimensionError(f"alpha must be positive; got {a}")
        m = _as_float_array(mu, "mu")
        if m.ndim != 1 or m.size == 0 or m.size % w:
            raise DimensionError(
                f"mu must be a stacked vector of length n_robots * w (w = {w}); got {m.shape}"
            )
        d = m.size
        self.alpha = a
        self.mu = _readonly(m)
        if M is not None:
            Mm = _as_float_array(M, "M")
            if Mm.shape != (d, d):
                raise DimensionError(f"M must have shape ({d}, {d}); got {Mm.shape}")
            self.M: FloatArray | None = _readonly(Mm)
        else:
            self.M = None
        super().__init__(d // w, w, rule=rule, max_predicted=max_predicted)

    def _stat_shape(self) -> tuple[int, ...]:
        return ()

    def _statistic(self, window: FloatArray) -> FloatArray:
        return chi_statistic(window.reshape(-1), self.mu, self.M)

    def _fire(self, stat: FloatArray) -> BoolArray:
        return np.full(self._n, bool(stat >= self.alpha))


class HoeffdingTrigger(_WindowTrigger):
    """Baseline: robot *i* triggers when the mean of its last *w* deviations ≥ its threshold.

    Thresholds come from :func:`hoeffding_threshold`. Does not fire before *w*
    updates; ``last_statistic`` is the window mean.

    Parameters
    ----------
    thresholds : array_like, shape (n,)
        Per-robot thresholds on the window mean.
    w : int
        Window length.
    rule : {"capped", "paper"}, keyword-only
        Feed rule (:data:`AMS_RULES`); default :data:`DEFAULT_AMS_RULE`.
    max_predicted : int, keyword-only
        ``K`` of the capped rule (:data:`DEFAULT_MAX_PREDICTED`).

    Examples
    --------
    >>> trig = HoeffdingTrigger([1.0], 2)
    >>> [trig.update([x]).item() for x in (0.5, 0.9, 1.5, 0.1)]  # means -, 0.7, 1.2, 0.8
    [False, False, True, False]
    """

    def __init__(
        self,
        thresholds: ArrayLike,
        w: int,
        *,
        rule: str = DEFAULT_AMS_RULE,
        max_predicted: int = DEFAULT_MAX_PREDICTED,
    ):
        w = _check_window_length(w)
        t = _as_float_array(thresholds, "thresholds")
        if t.ndim != 1 or t.size == 0:
            raise DimensionError(f"thresholds must have shape (n_robots,); got {t.shape}")
        self.thresholds = _readonly(t)
        super().__init__(t.shape[0], w, rule=rule, max_predicted=max_predicted)

    def _statistic(self, window: FloatArray) -> FloatArray:
        return window.mean(axis=1)

    def _fire(self, stat: FloatArray) -> BoolArray:
        return stat >= self.thresholds


class HeuristicTrigger:
    """Baseline of the paper's ref. [9]: robot *i* triggers when ``δ̄_i[k] ≥ threshold``.

    No window: it can fire from the first update. The number of robots is fixed
    by the first update unless given.

    Parameters
    ----------
    threshold : float, keyword-only
        Fixed threshold on δ̄ (default :data:`HEURISTIC_THRESHOLD` = 3).
    n_robots : int, optional, keyword-only
        Number of robots; inferred from the first update when omitted.
    rule : {"capped", "paper"}, keyword-only
        Feed rule (:data:`AMS_RULES`); default :data:`DEFAULT_AMS_RULE`.
    max_predicted : int, keyword-only
        ``K`` of the capped rule (:data:`DEFAULT_MAX_PREDICTED`).

    Examples
    --------
    >>> trig = HeuristicTrigger()
    >>> trig.update([0.5, 3.0, 4.0]).tolist()
    [False, True, True]
    """

    def __init__(
        self,
        *,
        threshold: float = HEURISTIC_THRESHOLD,
        n_robots: int | None = None,
        rule: str = DEFAULT_AMS_RULE,
        max_predicted: int = DEFAULT_MAX_PREDICTED,
    ):
        th = float(_as_float_array(threshold, "threshold"))
        self.threshold = th
        self.rule, self.max_predicted = _check_rule(rule, max_predicted)
        self._n0 = None if n_robots is None else _check_window_length(n_robots, "n_robots")
        self._n = self._n0
        self._cap: _FeedCap | None = None
        self.last_statistic: FloatArray = np.full((self._n or 0,), np.nan)

    @property
    def n_robots(self) -> int | None:
        """Number of robots (None before the first update when not given)."""
        return self._n

    @property
    def last_forced(self) -> BoolArray:
        """Robots fed their measurement at the last update only because of the cap."""
        return self._cap.last_forced if self._cap is not None else np.zeros(self._n or 0, bool)

    def update(self, deviations_k: ArrayLike) -> BoolArray:
        """Return ``δ̄[k] ≥ threshold`` per robot."""
        x = _check_step(deviations_k, self._n)
        self._n = x.shape[0]
        if self._cap is None:
            self._cap = _FeedCap(self._n, self.rule, self.max_predicted)
        self.last_statistic = x.copy()
        return self._cap.apply(x >= self.threshold)

    def reset(self) -> None:
        """Forget the last statistic, the cap's counters (and an inferred robot count)."""
        self._n = self._n0
        self._cap = None
        self.last_statistic = np.full((self._n or 0,), np.nan)


class AlwaysMeasured:
    """No AMS: every robot is fed its measured state at every step.

    Examples
    --------
    >>> AlwaysMeasured().update([0.0, 7.0]).tolist()
    [True, True]
    """

    def __init__(self) -> None:
        self.last_statistic: FloatArray = np.full((0,), np.nan)

    def update(self, deviations_k: ArrayLike) -> BoolArray:
        """Return all True (``last_statistic`` is the deviations themselves)."""
        x = _check_step(deviations_k, None)
        self.last_statistic = x.copy()
        return np.ones(x.shape[0], dtype=bool)

    def reset(self) -> None:
        """Nothing to forget."""
        self.last_statistic = np.full((0,), np.nan)


# --------------------------------------------------------------------------- detection


def detection_delay(fired: ArrayLike, step: int) -> int | None:
    """Detection delay ``D_t``: steps from an event at ``step`` to the first trigger at or after it.

    ``D_t = min{k ≥ step : fired[k]} − step``, or None when nothing fires from ``step``
    on. With :func:`segsets.sim.simulate`'s timing a relocation at step *k* happens before
    that step's measurement, so ``D_t = 0`` means "detected in the very step of the
    perturbation" (the measured state is fed at once).

    Parameters
    ----------
    fired : array_like of bool, shape (T,)
        Per step, whether the robot was triggered (fed its measurement).
    step : int
        Step of the event, ``0 <= step < T``.

    Returns
    -------
    int or None

    Raises
    ------
    DimensionError
        ``fired`` is not 1-D, or ``step`` is outside ``[0, T)``.

    Examples
    --------
    >>> detection_delay([False, False, False, True, True], 1)
    2
    >>> detection_delay([True, False, False], 1) is None
    True
    """
    f = np.asarray(fired, dtype=bool)
    if f.ndim != 1:
        raise DimensionError(f"fired must be 1-D (steps,); got shape {f.shape}")
    if isinstance(step, bool) or not isinstance(step, int | np.integer) or not 0 <= step < f.size:
        raise DimensionError(f"step must be an integer in [0, {f.size}); got {step!r}")
    hit = np.flatnonzero(f[int(step) :])
    return int(hit[0]) if hit.size else None


# --------------------------------------------------------------------------- calibration


@dataclass(frozen=True, eq=False)
class AMSBounds(_ArrayRecord):
    """Offline calibration of every AMS trigger from nominal deviation runs.

    Attributes
    ----------
    gamma : float
        Tail probability γ.
    w : int
        Window length.
    alpha : numpy.ndarray, shape (n,)
        Decentralised Chernoff thresholds α_i.
    mu : numpy.ndarray, shape (n, w)
        Per-robot window means μ̂_i.
    Sigma : numpy.ndarray, shape (n, w, w)
        Per-robot window covariances Σ_i.
    alpha_central : float
        Centralised Chernoff threshold α.
    mu_central : numpy.ndarray, shape (n·w,)
        Stacked (robot-major) window mean.
    Sigma_central : numpy.ndarray, shape (n·w, n·w)
        Stacked window covariance.
    hoeffding : numpy.ndarray, shape (n,)
        Hoeffding thresholds on the window mean.
    hoeffding_range : numpy.ndarray, shape (n, 2)
        Observed deviation range ``[a_i, b_i]`` per robot.
    mean_deviation : numpy.ndarray, shape (n,)
        Mean deviation per robot (the μ̂ of the Hoeffding threshold).
    n_windows : int
        Windows per robot used (summed over runs).
    n_runs : int
        Number of nominal runs.
    seed : int or None
        Seed of the generator that produced the nominal runs, recorded for
        provenance only (calibration itself is deterministic).
    notes : str
        Free text.
    provenance : mapping, optional
        How the nominal data set was produced (scenario, robot ids, noise level,
        horizon, number of runs and steps, seeds, …), as written by
        :func:`segsets.calibrate.calibrate`. Any JSON object; stored read-only as
        its JSON round trip, so equality survives :meth:`to_json` /
        :meth:`from_json`. Empty when the bounds come straight from
        :func:`calibrate_from_deviations`.
    alpha_exact : numpy.ndarray, shape (n,), optional
        Per-robot Gaussian (1 − γ)-quantiles of χ_i (:func:`exact_threshold`).
    alpha_central_exact : float, optional
        The same for the stacked window.
    mu_empirical, alpha_empirical : numpy.ndarray, shapes (n, w) and (n,), optional
        Split-conformal per-robot μ̂ and threshold (:func:`empirical_threshold`); None
        when the calibration had too few windows for γ.
    mu_central_empirical, alpha_central_empirical : optional
        The same for the stacked window.
    n_conformal : int, optional
        Windows per robot in the conformal half of the runs.
    horizon : int, optional
        MPC horizon N of the calibration runs (None if unknown).

    Files of format version 1 (before the exact and empirical thresholds) are still read:
    the exact thresholds are then computed from Σ on reading, the empirical ones stay
    None, and ``horizon`` comes from ``provenance["horizon"]``.
    """

    gamma: float
    w: int
    alpha: FloatArray
    mu: FloatArray
    Sigma: FloatArray
    alpha_central: float
    mu_central: FloatArray
    Sigma_central: FloatArray
    hoeffding: FloatArray
    hoeffding_range: FloatArray
    mean_deviation: FloatArray
    n_windows: int
    n_runs: int
    seed: int | None = None
    notes: str = field(default="")
    provenance: Mapping[str, Any] = field(default_factory=dict)
    alpha_exact: FloatArray | None = None
    alpha_central_exact: float | None = None
    mu_empirical: FloatArray | None = None
    alpha_empirical: FloatArray | None = None
    mu_central_empirical: FloatArray | None = None
    alpha_central_empirical: float | None = None
    n_conformal: int | None = None
    horizon: int | None = None

    def __post_init__(self) -> None:
        _check_gamma(self.gamma)
        object.__setattr__(self, "gamma", float(self.gamma))
        w = _check_window_length(self.w, "w")
        arrays = {}
        for name in (
            "alpha",
            "mu",
            "Sigma",
            "mu_central",
            "Sigma_central",
            "hoeffding",
            "hoeffding_range",
            "mean_deviation",
        ):
            arrays[name] = _as_float_array(getattr(self, name), name)
        n = arrays["alpha"].shape[0] if arrays["alpha"].ndim == 1 else -1
        if n < 1:
            raise DimensionError(f"alpha must have shape (n_robots,); got {arrays['alpha'].shape}")
        expected = {
            "mu": (n, w),
            "Sigma": (n, w, w),
            "mu_central": (n * w,),
            "Sigma_central": (n * w, n * w),
            "hoeffding": (n,),
            "hoeffding_range": (n, 2),
            "mean_deviation": (n,),
        }
        for name, shape in expected.items():
            if arrays[name].shape != shape:
                raise DimensionError(
                    f"{name} must have shape {shape} (n_robots={n}, w={w}); "
                    f"got {arrays[name].shape}"
                )
        if np.any(arrays["alpha"] <= 0.0):
            raise DimensionError("alpha must be positive for every robot")
        ac = float(_as_float_array(self.alpha_central, "alpha_central"))
        if not ac > 0.0:
            raise DimensionError(f"alpha_central must be positive; got {ac}")
        for i in range(n):
            _symmetric_psd(arrays["Sigma"][i], f"Sigma[{i}]", w, COV_TOL)
        _symmetric_psd(arrays["Sigma_central"], "Sigma_central", n * w, COV_TOL)
        if np.any(arrays["hoeffding_range"][:, 0] > arrays["hoeffding_range"][:, 1]):
            raise DimensionError("hoeffding_range rows must be [a, b] with a <= b")
        for key in ("n_windows", "n_runs"):
            v = getattr(self, key)
            if isinstance(v, bool) or not isinstance(v, int | np.integer) or v < 1:
                raise DimensionError(f"{key} must be a positive integer; got {v!r}")
            object.__setattr__(self, key, int(v))
        if self.seed is not None and (
            isinstance(self.seed, bool) or not isinstance(self.seed, int | np.integer)
        ):
            raise DimensionError(f"seed must be an integer or None; got {self.seed!r}")
        if not isinstance(self.notes, str):
            raise DimensionError(f"notes must be a string; got {type(self.notes).__name__}")
        object.__setattr__(self, "provenance", _json_mapping(self.provenance, "provenance"))
        optional = {
            "alpha_exact": (n,),
            "mu_empirical": (n, w),
            "alpha_empirical": (n,),
            "mu_central_empirical": (n * w,),
        }
        for name, shape in optional.items():
            v = getattr(self, name)
            if v is None:
                continue
            a = _as_float_array(v, name)
            if a.shape != shape:
                raise DimensionError(
                    f"{name} must have shape {shape} (n_robots={n}, w={w}); got {a.shape}"
                )
            if name.startswith("alpha") and np.any(a <= 0.0):
                raise DimensionError(f"{name} must be positive for every robot")
            object.__setattr__(self, name, _readonly(a))
        for name in ("alpha_central_exact", "alpha_central_empirical"):
            v = getattr(self, name)
            if v is not None:
                a = float(_as_float_array(v, name))
                if not a > 0.0:
                    raise DimensionError(f"{name} must be positive; got {a}")
                object.__setattr__(self, name, a)
        emp = [
            self.mu_empirical,
            self.alpha_empirical,
            self.mu_central_empirical,
            self.alpha_central_empirical,
        ]
        if any(v is None for v in emp) and any(v is not None for v in emp):
            raise DimensionError(
                "mu_empirical, alpha_empirical, mu_central_empirical and "
                "alpha_central_empirical must be given together or not at all"
            )
        if (self.alpha_exact is None) != (self.alpha_central_exact is None):
            raise DimensionError("alpha_exact and alpha_central_exact must be given together")
        for key in ("n_conformal", "horizon"):
            v = getattr(self, key)
            if v is not None:
                if isinstance(v, bool) or not isinstance(v, int | np.integer) or v < 0:
                    raise DimensionError(f"{key} must be a non-negative integer or None; got {v!r}")
                object.__setattr__(self, key, int(v))
        object.__setattr__(self, "w", w)
        object.__setattr__(self, "alpha_central", ac)
        for name, arr in arrays.items():
            object.__setattr__(self, name, _readonly(arr))

    @property
    def n_robots(self) -> int:
        """Number of robots."""
        return int(self.alpha.shape[0])

    def decentralised_trigger(
        self,
        *,
        threshold: str = "chernoff",
        rule: str = DEFAULT_AMS_RULE,
        max_predicted: int = DEFAULT_MAX_PREDICTED,
    ) -> DecentralisedChernoff:
        """A fresh :class:`DecentralisedChernoff` with these α_i (of ``threshold``), μ̂_i, w."""
        alpha, mu = self.thresholds(threshold, central=False)
        return DecentralisedChernoff(alpha, mu, self.w, rule=rule, max_predicted=max_predicted)

    def centralised_trigger(
        self,
        *,
        threshold: str = "chernoff",
        rule: str = DEFAULT_AMS_RULE,
        max_predicted: int = DEFAULT_MAX_PREDICTED,
    ) -> CentralisedChernoff:
        """A fresh :class:`CentralisedChernoff` with this α (of ``threshold``), stacked μ̂, w."""
        alpha, mu = self.thresholds(threshold, central=True)
        return CentralisedChernoff(alpha, mu, self.w, rule=rule, max_predicted=max_predicted)

    def hoeffding_trigger(
        self, *, rule: str = DEFAULT_AMS_RULE, max_predicted: int = DEFAULT_MAX_PREDICTED
    ) -> HoeffdingTrigger:
        """A fresh :class:`HoeffdingTrigger` with these thresholds and w."""
        return HoeffdingTrigger(self.hoeffding, self.w, rule=rule, max_predicted=max_predicted)

    def trigger(
        self,
        kind: str,
        *,
        threshold: str = "chernoff",
        rule: str = DEFAULT_AMS_RULE,
        max_predicted: int = DEFAULT_MAX_PREDICTED,
    ) -> Any:
        """A fresh trigger of ``kind`` ("decentralised", "centralised" or "hoeffding")."""
        if kind == "decentralised":
            return self.decentralised_trigger(
                threshold=threshold, rule=rule, max_predicted=max_predicted
            )
        if kind == "centralised":
            return self.centralised_trigger(
                threshold=threshold, rule=rule, max_predicted=max_predicted
            )
        if kind == "hoeffding":
            return self.hoeffding_trigger(rule=rule, max_predicted=max_predicted)
        raise ParameterError(
            f"kind must be 'decentralised', 'centralised' or 'hoeffding'; got {kind!r}"
        )

    def thresholds(
        self, threshold: str = "chernoff", *, central: bool = False
    ) -> tuple[Any, FloatArray]:
        """``(α, μ̂)`` of one threshold method, per robot or (``central``) stacked.

        Raises
        ------
        ParameterError
            ``threshold`` is not one of :data:`THRESHOLD_METHODS`.
        """
        if threshold == "chernoff":
            return (self.alpha_central, self.mu_central) if central else (self.alpha, self.mu)
        if threshold == "exact":
            if self.alpha_exact is None:
                raise ParameterError("threshold 'exact': these bounds carry no exact quantile")
            return (
                (self.alpha_central_exact, self.mu_central)
                if central
                else (self.alpha_exact, self.mu)
            )
        if threshold == "empirical":
            if self.alpha_empirical is None:
                need = conformal_min_windows(self.gamma)
                raise ParameterError(
                    f"threshold 'empirical': at γ = {self.gamma:g} the split-conformal "
                    f"threshold needs at least {need} windows in the conformal half of the "
                    f"calibration runs; these bounds had {self.n_conformal or 0} (calibrate "
                    f"with more runs or steps)"
                )
            return (
                (self.alpha_central_empirical, self.mu_central_empirical)
                if central
                else (self.alpha_empirical, self.mu_empirical)
            )
        raise ParameterError(
            f"threshold must be one of {', '.join(map(repr, THRESHOLD_METHODS))}; got {threshold!r}"
        )

    def to_dict(self) -> dict[str, Any]:
        """Plain JSON-ready dictionary (arrays as nested lists)."""
        out: dict[str, Any] = {"format": _FORMAT, "version": _FORMAT_VERSION}
        for f in fields(self):
            v = getattr(self, f.name)
            if isinstance(v, np.ndarray):
                v = v.tolist()
            elif isinstance(v, Mapping):
                v = json.loads(json.dumps(dict(v)))
            out[f.name] = v
        return out

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> AMSBounds:
        """Inverse of :meth:`to_dict`, validating every field."""
        if not isinstance(data, dict):
            raise DimensionError(f"AMS bounds must be a JSON object; got {type(data).__name__}")
        if data.get("format") != _FORMAT:
            raise DimensionError(f"format must be {_FORMAT!r}; got {data.get('format')!r}")
        if data.get("version") not in _READ_VERSIONS:
            raise DimensionError(
                f"version must be one of {list(_READ_VERSIONS)}; got {data.get('version')!r}"
            )
        names = [f.name for f in fields(cls)]
        optional = ("seed", "notes", "provenance", *_V2_FIELDS)
        required = [f.name for f in fields(cls) if f.name not in optional]
        missing = [k for k in required if k not in data]
        if missing:
            raise DimensionError(f"AMS bounds are missing field(s): {', '.join(missing)}")
        unknown = sorted(set(data) - set(names) - {"format", "version"})
        if unknown:
            raise DimensionError(f"AMS bounds have unknown field(s): {', '.join(unknown)}")
        kwargs = {k: data[k] for k in names if k in data}
        for key in ("w", "n_windows", "n_runs", "n_conformal", "horizon"):
            v = kwargs.get(key)
            if isinstance(v, float) and v.is_integer():
                raise DimensionError(f"{key} must be an integer; got {v!r}")
        if data["version"] == 1:
            # version 1 (before #14): no exact or empirical thresholds, horizon in provenance
            out = cls(**kwargs)
            g = out.gamma
            ex = [exact_threshold(S, g).alpha for S in out.Sigma]
            hz = out.provenance.get("horizon")
            return replace(
                out,
                alpha_exact=np.array(ex),
                alpha_central_exact=exact_threshold(out.Sigma_central, g).alpha,
                horizon=hz if isinstance(hz, int) else None,
            )
        return cls(**kwargs)

    def to_json(self, path: str | os.PathLike[str]) -> None:
        """Write the bounds as JSON, atomically (temporary file in the same folder, then replace).

        Examples
        --------
        >>> import tempfile, pathlib
        >>> rng = np.random.default_rng(0)
        >>> b = calibrate_from_deviations([rng.normal(1.0, 0.1, (50, 2))], 0.01, 3)
        >>> with tempfile.TemporaryDirectory() as d:
        ...     p = pathlib.Path(d) / "ams.json"
        ...     b.to_json(p)
        ...     AMSBounds.from_json(p) == b
        True
        """
        p = Path(path)
        text = json.dumps(self.to_dict(), indent=2, allow_nan=False)
        from segsets._io import atomic_write

        atomic_write(p, lambda fh: fh.write((text + "\n").encode("utf-8")))

    @classmethod
    def from_json(cls, path: str | os.PathLike[str]) -> AMSBounds:
        """Read bounds written by :meth:`to_json`, validating every field.

        Raises
        ------
        DimensionError
            The file is not valid JSON, or a field is missing, unknown, of the
            wrong shape or out of range (the message names the field).
        """
        try:
            data = json.loads(Path(path).read_text(encoding="utf-8"))
        except json.JSONDecodeError as exc:
            raise DimensionError(f"{path}: not valid JSON ({exc})") from exc
        return cls.from_dict(data)


class _FrozenDict(dict):  # type: ignore[type-arg]
    """A dict that refuses changes after construction (and pickles as one)."""

    def _refuse(self, *args: Any, **kwargs: Any) -> None:
        raise TypeError("AMSBounds.provenance is read-only")

    __setitem__ = __delitem__ = clear = pop = popitem = setdefault = update = _refuse  # type: ignore[assignment]
    __ior__ = _refuse  # type: ignore[assignment]

    def __reduce__(self) -> tuple[Any, ...]:
        return (_FrozenDict, (dict(self),))


def _json_mapping(value: Any, name: str) -> Mapping[str, Any]:
    """A read-only copy of a JSON object (its ``json`` round trip), refusing anything else."""
    if not isinstance(value, Mapping):
        raise DimensionError(f"{name} must be a JSON object (mapping); got {type(value).__name__}")
    try:
        data = json.loads(json.dumps(dict(value), allow_nan=False))
    except (TypeError, ValueError) as exc:
        raise DimensionError(f"{name} must hold only finite JSON values ({exc})") from exc
    return _FrozenDict(data)


def _as_runs(per_robot_series_list: Sequence[ArrayLike]) -> list[FloatArray]:
    if isinstance(per_robot_series_list, np.ndarray):
        raise DimensionError(
            "per_robot_series_list must be a list of runs (each steps x robots); "
            "wrap a single run as [run]"
        )
    runs = []
    for r, run in enumerate(per_robot_series_list):
        x = _as_float_array(run, f"run {r}")
        if x.ndim == 1:
            x = x[:, None]
        if x.ndim != 2:
            raise DimensionError(f"run {r} must be 2-D (steps, robots); got shape {x.shape}")
        runs.append(x)
    if not runs:
        raise DimensionError("per_robot_series_list must hold at least one run")
    n = {x.shape[1] for x in runs}
    if len(n) != 1:
        raise DimensionError(f"every run must have the same number of robots; got {sorted(n)}")
    return runs


def calibrate_from_deviations(
    per_robot_series_list: Sequence[ArrayLike],
    gamma: float,
    w: int,
    seed: int | None = None,
    *,
    notes: str = "",
    provenance: Mapping[str, Any] | None = None,
    horizon: int | None = None,
) -> AMSBounds:
    """Calibrate every AMS trigger from nominal deviation runs.

    Windows are built within each run, never across two runs, then pooled. Per
    robot: window mean μ̂_i, covariance Σ_i and ``α_i = chernoff_threshold(Σ_i,
    γ)``; centralised: the same over the robot-major stacked windows; Hoeffding:
    the mean deviation and the observed range ``[min, max]`` of each robot.

    Parameters
    ----------
    per_robot_series_list : sequence of array_like, each shape (T_r, n)
        Nominal runs: deviations δ̄ of *n* robots over ``T_r`` steps (a 1-D run
        counts as one robot). Every run needs ``T_r ≥ w``.
    gamma : float
        Tail probability γ in (0, 1).
    w : int
        Window length.
    seed : int, optional
        Seed that generated the runs, recorded in the result for provenance.
    notes : str, keyword-only
        Free text stored with the bounds.
    provenance : mapping, optional, keyword-only
        JSON object describing how the runs were produced (stored as
        :attr:`AMSBounds.provenance`).
    horizon : int, optional, keyword-only
        MPC horizon N of the runs (default ``provenance["horizon"]``); a simulation refuses
        bounds calibrated at another N.

    Thresholds
    ----------
    Three per robot and for the stacked window (:meth:`AMSBounds.thresholds`):
    ``chernoff`` (:func:`chernoff_threshold`, the paper's), ``exact`` (the Gaussian
    (1 − γ)-quantile of the same Σ, :func:`exact_threshold`), and ``empirical``
    (:func:`empirical_threshold`: split conformal, μ̂ from runs 0, 2, 4, … and the scores
    from runs 1, 3, 5, …; ``None`` with fewer than two runs or fewer conformal windows
    than :func:`conformal_min_windows` needs).

    Returns
    -------
    AMSBounds

    Raises
    ------
    DimensionError
        No run, runs with different robot counts, a run shorter than ``w``, fewer
        than two windows in all, non-finite data, or a robot whose windows have
        zero covariance (then no Chernoff threshold exists).

    Examples
    --------
    >>> rng = np.random.default_rng(1)
    >>> runs = [np.abs(rng.normal(0.0, 0.2, (40, 3))) for _ in range(5)]
    >>> b = calibrate_from_deviations(runs, 0.01, 3, seed=1)
    >>> b.alpha.shape, b.mu.shape, b.Sigma_central.shape, b.n_windows
    ((3,), (3, 3), (9, 9), 190)
    """
    g = _check_gamma(gamma)
    w = _check_window_length(w)
    runs = _as_runs(per_robot_series_list)
    for r, x in enumerate(runs):
        if x.shape[0] < w:
            raise DimensionError(f"run {r} has {x.shape[0]} steps, fewer than w = {w}")
    W = np.concatenate([windows(x, w) for x in runs], axis=0)  # (N, n, w)
    N, n, _ = W.shape
    if N < 2:
        raise DimensionError(f"need at least 2 windows in all; got {N}")
    per_robot = []
    for i in range(n):
        st = estimate_window_stats(W[:, i, :])
        try:
            thr = chernoff_threshold(st.cov, g)
        except DimensionError as exc:
            raise DimensionError(f"robot {i}: {exc}") from exc
        per_robot.append((st, thr))
    central = estimate_window_stats(W)
    try:
        thr_c = chernoff_threshold(central.cov, g)
    except DimensionError as exc:
        raise DimensionError(f"centralised window: {exc}") from exc
    allx = np.concatenate(runs, axis=0)
    lo, hi, mean = allx.min(axis=0), allx.max(axis=0), allx.mean(axis=0)
    ex = [exact_threshold(st.cov, g).alpha for st, _ in per_robot]
    ex_c = exact_threshold(central.cov, g).alpha
    emp = _split_conformal(runs, g, w)
    pv = {} if provenance is None else provenance
    hz = horizon if horizon is not None or not isinstance(pv, Mapping) else pv.get("horizon")
    return AMSBounds(
        gamma=g,
        w=w,
        alpha=np.array([t.alpha for _, t in per_robot]),
        mu=np.stack([s.mean for s, _ in per_robot]),
        Sigma=np.stack([s.cov for s, _ in per_robot]),
        alpha_central=thr_c.alpha,
        mu_central=central.mean,
        Sigma_central=central.cov,
        hoeffding=hoeffding_threshold(mean, lo, hi, g, w),
        hoeffding_range=np.stack([lo, hi], axis=1),
        mean_deviation=mean,
        n_windows=N,
        n_runs=len(runs),
        seed=seed,
        notes=notes,
        provenance=pv,
        alpha_exact=np.array(ex),
        alpha_central_exact=ex_c,
        horizon=hz if isinstance(hz, int | np.integer) and not isinstance(hz, bool) else None,
        **emp,
    )


def _split_conformal(runs: list[FloatArray], gamma: float, w: int) -> dict[str, Any]:
    """Empirical thresholds: μ̂ from the even-numbered runs, conformal scores from the odd.

    Returns the AMSBounds keyword arguments (the empirical ones ``None`` when there are
    fewer than two runs, or too few conformal windows for γ), always with ``n_conformal``.
    """
    none = {
        "mu_empirical": None,
        "alpha_empirical": None,
        "mu_central_empirical": None,
        "alpha_central_empirical": None,
    }
    fit = [x for r, x in enumerate(runs) if r % 2 == 0]
    cal = [x for r, x in enumerate(runs) if r % 2 == 1]
    if not cal:
        return {**none, "n_conformal": 0}
    Wf = np.concatenate([windows(x, w) for x in fit], axis=0)  # (Nf, n, w)
    Wc = np.concatenate([windows(x, w) for x in cal], axis=0)
    Nc, n, _ = Wc.shape
    if conformal_rank(Nc, gamma) > Nc:
        return {**none, "n_conformal": int(Nc)}
    mu = Wf.mean(axis=0)  # (n, w)
    scores = np.einsum("kij,kij->ki", Wc - mu, Wc - mu)  # (Nc, n)
    alpha = np.array([empirical_threshold(scores[:, i], gamma) for i in range(n)])
    mu_c = mu.reshape(-1)
    sc = np.einsum("ki,ki->k", Wc.reshape(Nc, -1) - mu_c, Wc.reshape(Nc, -1) - mu_c)
    return {
        "mu_empirical": mu,
        "alpha_empirical": alpha,
        "mu_central_empirical": mu_c,
        "alpha_central_empirical": empirical_threshold(sc, gamma),
        "n_conformal": int(Nc),
    }
