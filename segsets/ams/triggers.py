"""Step-by-step AMS triggers, their feed rules, and the detection delay D_t."""

from __future__ import annotations

from typing import Any, Protocol, runtime_checkable

import numpy as np
from numpy.typing import ArrayLike

from segsets.ams._checks import (
    BoolArray,
    FloatArray,
    _as_float_array,
    _check_window_length,
    _readonly,
)
from segsets.ams.windows import chi_statistic
from segsets.errors import DimensionError, ParameterError

__all__ = [
    "AMS_RULES",
    "DEFAULT_AMS_RULE",
    "DEFAULT_MAX_PREDICTED",
    "HEURISTIC_THRESHOLD",
    "AlwaysMeasured",
    "CentralisedChernoff",
    "DecentralisedChernoff",
    "HeuristicTrigger",
    "HoeffdingTrigger",
    "Trigger",
    "detection_delay",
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

#: The default feed rule of every trigger.
DEFAULT_AMS_RULE: str = "capped"

#: Default ``K`` of the capped rule: at most this many predictions in a row per robot.
DEFAULT_MAX_PREDICTED: int = 5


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
        return chi_statistic(window.reshape(-1), self.mu, M=self.M)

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
